//! One module per paper test, and the registry that `xtask` and the smoke tests use.

use crate::report::CaseReport;
use crate::tier::Tier;

pub mod hydrostatic;
pub mod runup_vertical_wall;
pub mod solitary_profile;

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
    /// Runs the case at a tier.
    pub run: fn(Tier) -> Result<CaseReport, CaseError>,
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
}];

/// A case by name.
pub fn find(name: &str) -> Option<&'static Case> {
    CASES.iter().find(|c| c.name == name)
}
