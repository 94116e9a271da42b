//! One module per paper test, and the registry that `xtask` and the smoke tests use.

use crate::report::CaseReport;
use crate::tier::Tier;

pub mod ablation;
pub mod composite_beach;
pub mod hydrostatic;
pub mod runup;
pub mod runup_slope;
pub mod runup_vertical_wall;
pub mod shoreline;
pub mod solitary_profile;
pub mod wall_treatment;

/// Why a case could not produce a report.
#[derive(Clone, Debug, PartialEq)]
pub struct CaseError {
    /// Case name.
    pub case: &'static str,
    /// What went wrong (a failed run names the step, the time and what failed).
    pub message: String,
}

impl std::fmt::Display for CaseError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "case {}: {}", self.case, self.message)
    }
}

impl std::error::Error for CaseError {}

/// A registered case.
#[derive(Clone, Copy, Debug)]
pub struct Case {
    /// Name on the command line and in output paths.
    pub name: &'static str,
    /// One line on what it tests.
    pub summary: &'static str,
    /// Runs the case.
    pub run: fn(&Context) -> Result<CaseReport, CaseError>,
    /// Whether `cargo xtask validate` runs it when no case is named (the ablation runs
    /// only when asked for: `--ablation`, or by name).
    pub in_default_suite: bool,
}

/// Results of a case's finished runs, kept between attempts, so that an interrupted
/// long case (the paper tier runs for hours) resumes without redoing them. `xtask`
/// backs it with files in the case's output folder (cleared unless `--resume`); tests
/// and quick runs pass none. Values are JSON; a key names the run and the scene it ran.
pub trait RunStore: Sync {
    /// The stored result under `key`, if any.
    fn load(&self, key: &str) -> Option<serde_json::Value>;
    /// Stores a result (best effort: a failure to store only costs a rerun).
    fn save(&self, key: &str, value: &serde_json::Value);
}

/// What a case runs with: the tier, and where finished runs are kept.
#[derive(Clone, Copy)]
pub struct Context<'a> {
    /// The tier.
    pub tier: Tier,
    /// Results of finished runs, if kept.
    pub store: Option<&'a dyn RunStore>,
}

impl Context<'static> {
    /// A context with no store.
    pub fn new(tier: Tier) -> Context<'static> {
        Context { tier, store: None }
    }
}

/// One run of a schedule: its store key, a label for progress lines and what it costs
/// (the costliest start first, so that the longest run sets the wall time).
pub struct Scheduled<'a, S> {
    /// The run.
    pub spec: &'a S,
    /// Key in the [`RunStore`].
    pub key: String,
    /// Label in progress lines.
    pub label: String,
    /// Relative cost; runs start in decreasing cost (ties in list order).
    pub cost: f64,
}

/// Runs every spec, several at a time: the thread budget ([`crate::runner::threads`])
/// is split into concurrent runs of one solver thread each (on 2 cores two single-thread
/// runs make 1.5 times the progress of one run on two threads, whose CG is sequential).
/// Results come back in the order of `list`; each run is deterministic whatever its
/// thread count. Runs found in `store` are taken from it, and each run that finishes is
/// saved there. `run(spec, threads)` runs one; `done(result)` is its progress line.
/// Returns the results, the number of concurrent runs and the threads of each.
pub fn run_concurrently<S: Sync, R: serde::Serialize + serde::de::DeserializeOwned + Send>(
    case: &str,
    list: &[Scheduled<'_, S>],
    store: Option<&dyn RunStore>,
    run: impl Fn(&S, usize) -> Result<R, String> + Sync,
    done: impl Fn(&R) -> String + Sync,
) -> (Vec<Result<R, String>>, usize, usize) {
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Mutex;
    let budget = crate::runner::threads();
    let concurrent = budget.min(list.len()).max(1);
    let per_run = (budget / concurrent).max(1);
    let mut order: Vec<usize> = (0..list.len()).collect();
    order.sort_by(|&a, &b| list[b].cost.total_cmp(&list[a].cost).then(a.cmp(&b)));
    let next = AtomicUsize::new(0);
    let slots: Vec<Mutex<Option<Result<R, String>>>> =
        list.iter().map(|_| Mutex::new(None)).collect();
    let put = |i: usize, r: Result<R, String>| {
        *slots[i]
            .lock()
            .expect("no worker panics while holding a slot") = Some(r);
    };
    std::thread::scope(|scope| {
        for _ in 0..concurrent {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::SeqCst);
                let Some(&i) = order.get(k) else { break };
                let item = &list[i];
                if let Some(r) = store
                    .and_then(|s| s.load(&item.key))
                    .and_then(|v| serde_json::from_value::<R>(v).ok())
                {
                    eprintln!("[{case}] {}: resumed from the stored run", item.label);
                    put(i, Ok(r));
                    continue;
                }
                let r = run(item.spec, per_run);
                if let (Some(store), Ok(r)) = (store, &r) {
                    store.save(
                        &item.key,
                        &serde_json::to_value(r).expect("a run result serialises"),
                    );
                }
                // Progress for long tiers (the harness passes a case's stderr through).
                match &r {
                    Ok(r) => eprintln!(
                        "[{case}] {}: {} ({} of {})",
                        item.label,
                        done(r),
                        k + 1,
                        list.len()
                    ),
                    Err(e) => eprintln!("[{case}] {} failed: {e}", item.label),
                }
                put(i, r);
            });
        }
    });
    let results = slots
        .into_iter()
        .map(|m| {
            m.into_inner()
                .expect("no worker panicked")
                .expect("every run was taken by a worker")
        })
        .collect();
    (results, concurrent, per_run)
}

/// Runs `run(item, threads)` for every item of `list`, several at a time, as
/// [`run_concurrently`] does (the thread budget split into concurrent single-thread runs,
/// items taken in list order), for short runs whose results need no store. Results come
/// back in the order of `list`.
pub fn map_concurrently<S: Sync, R: Send>(
    list: &[S],
    run: impl Fn(&S, usize) -> R + Sync,
) -> Vec<R> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Mutex;
    let budget = crate::runner::threads();
    let concurrent = budget.min(list.len()).max(1);
    let per_run = (budget / concurrent).max(1);
    let next = AtomicUsize::new(0);
    let slots: Vec<Mutex<Option<R>>> = list.iter().map(|_| Mutex::new(None)).collect();
    std::thread::scope(|scope| {
        for _ in 0..concurrent {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::SeqCst);
                let Some(item) = list.get(k) else { break };
                let r = run(item, per_run);
                *slots[k]
                    .lock()
                    .expect("no worker panics while holding a slot") = Some(r);
            });
        }
    });
    slots
        .into_iter()
        .map(|m| {
            m.into_inner()
                .expect("no worker panicked")
                .expect("every item was taken by a worker")
        })
        .collect()
}

/// 64-bit FNV-1a of a scene's content (keys results by the scene they ran): the scene is
/// parsed and written back in its canonical form first, so that comments, layout and the
/// order of keys do not discard stored runs; a text that does not parse is hashed as it is.
pub fn scene_hash(text: &str) -> u64 {
    match text.parse::<toml::Table>() {
        Ok(table) => fnv1a(&table.to_string()),
        Err(_) => fnv1a(text),
    }
}

/// 64-bit FNV-1a of a text.
pub fn fnv1a(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Every case, in the paper's order. A new case is one module plus one line here.
pub const CASES: &[Case] = &[Case {
    name: hydrostatic::NAME,
    summary: "Hydrostatic tank (paper 3.1, Figs. 3-5): still-water pressure of PNU-MPS and refined",
    run: hydrostatic::run,
    in_default_suite: true,
}, Case {
    name: solitary_profile::NAME,
    summary: "Solitary wave profile (paper Fig. 8): Goring piston, H/h = 0.3, against third-order theory",
    run: solitary_profile::run,
    in_default_suite: true,
}, Case {
    name: runup_vertical_wall::NAME,
    summary: "Solitary-wave run-up on a vertical wall (paper Figs. 6, 7, 9): R/h against Su & Mirie, convergence in l0",
    run: runup_vertical_wall::run,
    in_default_suite: true,
}, Case {
    name: runup_slope::NAME,
    summary: "Solitary-wave run-up on 45 and 26 degree slopes (paper Figs. 10, 11): R/h against Synolakis's law, both run-up measures, round-off ensembles",
    run: runup_slope::run,
    in_default_suite: true,
}, Case {
    name: wall_treatment::NAME,
    summary: "Fixed- versus moving-particle walls on a 26 degree slope, H/h = 0.35 (paper Fig. 12): both run-ups, their ratio, the law",
    run: wall_treatment::run,
    in_default_suite: true,
}, Case {
    name: shoreline::NAME,
    summary: "A solitary wave breaking on a 1:20 beach with a shoreline, both wall treatments: runs through run-up and run-down",
    run: shoreline::run,
    in_default_suite: true,
}, Case {
    name: composite_beach::NAME,
    summary: "Composite beach (paper 3.3, Figs. 14-17; Briggs et al. cases B and C): seven gauges against measurement, wall run-up, breaking, SPS",
    run: composite_beach::run,
    in_default_suite: true,
}, Case {
    name: ablation::NAME,
    summary: "Ablation: from refined_2019, each refinement off alone on the suite's scenes, with each scene's key errors and wall time (`--ablation`)",
    run: ablation::run,
    in_default_suite: false,
}];

/// A case by name.
pub fn find(name: &str) -> Option<&'static Case> {
    CASES.iter().find(|c| c.name == name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scene_hash_ignores_comments_and_layout_but_not_values() {
        let scene = "# a tank\nname = \"t\"\n[particles]\nsize = 0.01 # metres\n";
        let reworded = "name = \"t\"   # renamed comment\n\n[particles]\n  size = 0.01\n";
        let changed = "name = \"t\"\n[particles]\nsize = 0.005\n";
        assert_eq!(scene_hash(scene), scene_hash(reworded));
        assert_ne!(scene_hash(scene), scene_hash(changed));
        // Every shipped scene parses, so none falls back to its raw text.
        for text in [
            runup_vertical_wall::SCENE,
            hydrostatic::SCENE,
            shoreline::SCENE,
        ] {
            assert!(text.parse::<toml::Table>().is_ok());
        }
    }
}
