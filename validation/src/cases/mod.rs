//! One module per paper test, and the registry that `xtask` and the smoke tests use.

use crate::report::CaseReport;
use crate::tier::Tier;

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

/// 64-bit FNV-1a of a text (keys results by the scene they ran).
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
}, Case {
    name: solitary_profile::NAME,
    summary: "Solitary wave profile (paper Fig. 8): Goring piston, H/h = 0.3, against third-order theory",
    run: solitary_profile::run,
}, Case {
    name: runup_vertical_wall::NAME,
    summary: "Solitary-wave run-up on a vertical wall (paper Figs. 6, 7, 9): R/h against Su & Mirie, convergence in l0",
    run: runup_vertical_wall::run,
}, Case {
    name: runup_slope::NAME,
    summary: "Solitary-wave run-up on 45 and 26 degree slopes (paper Figs. 10, 11): R/h against Synolakis's law, both run-up measures, round-off ensembles",
    run: runup_slope::run,
}, Case {
    name: wall_treatment::NAME,
    summary: "Fixed- versus moving-particle walls on a 26 degree slope, H/h = 0.35 (paper Fig. 12): both run-ups, their ratio, the law",
    run: wall_treatment::run,
}, Case {
    name: shoreline::NAME,
    summary: "A solitary wave breaking on a 1:20 beach with a shoreline, both wall treatments: runs through run-up and run-down",
    run: shoreline::run,
}];

/// A case by name.
pub fn find(name: &str) -> Option<&'static Case> {
    CASES.iter().find(|c| c.name == name)
}
