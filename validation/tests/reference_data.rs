//! The project's reference tables (`reference-data/`) against the formulas the cases use:
//! a reader sees every reference value in those files, and these tests hold the two
//! together.

use mps_core::wavemaker::{PaddleMotion, TanhPaddle};
use validation::analytic::{su_mirie_runup, synolakis_runup};

fn table(text: &str) -> Vec<Vec<String>> {
    let mut reader = csv::Reader::from_reader(text.as_bytes());
    reader
        .records()
        .map(|r| r.unwrap().iter().map(str::to_string).collect())
        .collect()
}

fn num(s: &str) -> f64 {
    s.parse()
        .unwrap_or_else(|_| panic!("`{s}` is not a number"))
}

#[test]
fn su_mirie_table_matches_the_formula() {
    let rows = table(include_str!("../../reference-data/su_mirie_1980_runup.csv"));
    assert_eq!(rows.len(), 6);
    for r in rows {
        let (eps, want) = (num(&r[0]), num(&r[1]));
        assert!((su_mirie_runup(eps) - want).abs() < 1e-4, "H/h = {eps}");
    }
}

#[test]
fn synolakis_table_matches_the_law_and_the_slope_case() {
    let rows = table(include_str!(
        "../../reference-data/synolakis_1987_runup_law.csv"
    ));
    assert_eq!(rows.len(), 12);
    for r in rows {
        let (deg, eps, want) = (num(&r[0]), num(&r[1]), num(&r[2]));
        assert!(
            (synolakis_runup(eps, deg.to_radians()) - want).abs() < 1e-4,
            "{deg} deg, H/h = {eps}"
        );
        // The case runs exactly these heights on these slopes.
        let slope = validation::cases::runup_slope::SLOPES
            .iter()
            .find(|s| s.degrees == deg)
            .unwrap_or_else(|| panic!("no {deg} degree slope in the case"));
        assert!(slope.heights.contains(&eps), "{deg} deg: H/h = {eps}");
    }
}

#[test]
fn table_2_paddles_start_at_rest_and_make_their_stroke() {
    let rows = table(include_str!(
        "../../reference-data/paper_table2_tanh_paddle.csv"
    ));
    assert_eq!(rows.len(), 2);
    for r in rows {
        let paddle = TanhPaddle {
            a1: num(&r[3]),
            a2: num(&r[4]),
            a3: num(&r[5]),
            a4: num(&r[6]),
        };
        // S_p(0) = A1 (tanh(-A3) + 1) with A4 = -A1: at rest at the start to 1e-7 m; the
        // stroke 2 A1 (cm) by the end.
        let start = paddle.at(0.0);
        assert!(
            start.position.abs() < 1e-7 && start.velocity.abs() < 1e-6,
            "{r:?}"
        );
        let end = paddle.at(20.0);
        assert!(
            (end.position - 2.0 * paddle.a1 / 100.0).abs() < 1e-6,
            "{r:?}"
        );
    }
}
