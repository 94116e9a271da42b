//! Every validation case at the smoke tier, with its tolerances and its metrics snapshot
//! (the same `validation/snapshots/<case>__smoke.snap` that `cargo xtask validate --tier
//! smoke` asserts). Each case is its own test, named after it.

use validation::cases::{find, CaseError, Context};
use validation::{CaseReport, Tier};

fn check(case: &str) {
    let c = find(case).unwrap_or_else(|| panic!("case {case} is not registered"));
    let report: CaseReport =
        (c.run)(&Context::new(Tier::Smoke)).unwrap_or_else(|e: CaseError| panic!("{e}"));
    let failures: Vec<String> = report
        .failures()
        .iter()
        .map(|f| {
            format!(
                "{} = {} misses {} ({})",
                f.metric, f.value, f.limit, f.source
            )
        })
        .collect();
    assert!(
        failures.is_empty(),
        "{case} at the smoke tier:\n{}",
        failures.join("\n")
    );
    assert!(!report.checks.is_empty(), "{case} asserts no tolerance");
    let mut settings = insta::Settings::clone_current();
    settings.set_snapshot_path(concat!(env!("CARGO_MANIFEST_DIR"), "/snapshots"));
    settings.set_prepend_module_to_snapshot(false);
    settings.set_omit_expression(true);
    settings
        .bind(|| insta::assert_json_snapshot!(format!("{case}__smoke"), report.snapshot_json()));
}

#[test]
fn hydrostatic() {
    check("hydrostatic");
}

#[test]
fn solitary_profile() {
    check("solitary_profile");
}

#[test]
fn runup_vertical_wall() {
    check("runup_vertical_wall");
}

#[test]
fn every_registered_case_has_a_smoke_test_here() {
    let source = include_str!("smoke.rs");
    for c in validation::cases::CASES {
        assert!(
            source.contains(&format!("fn {}()", c.name)),
            "case {} has no smoke test",
            c.name
        );
    }
}

#[test]
fn ablation() {
    check("ablation");
}

#[test]
fn runup_slope() {
    check("runup_slope");
}

#[test]
fn wall_treatment() {
    check("wall_treatment");
}

#[test]
fn shoreline() {
    check("shoreline");
}

#[test]
fn composite_beach() {
    use validation::cases::composite_beach::{reference_dir, Measured, Wave};
    // Without the measured data the case is not run, and says so: it fails rather than
    // passes, and this test holds it to that (loudly) instead of skipping.
    if Measured::load(&reference_dir(), Wave::B).is_err() {
        let e = (find("composite_beach").unwrap().run)(&Context::new(Tier::Smoke))
            .expect_err("the case must not pass without its data");
        assert!(e.message.contains("NOT RUN"), "{e}");
        eprintln!(
            "WARNING: composite_beach NOT RUN: no measured data in {} (set MPS_REFERENCE_DATA)",
            reference_dir().display()
        );
        return;
    }
    check("composite_beach");
}
