//! # validation: every test of the paper as a case
//!
//! A case turns a scene file (`validation/scenes/*.toml`, read by `mps-scene`) into runs and runs into metrics, checks against stated
//! tolerances, tables and figure specifications ([`report::CaseReport`]). It never draws
//! and never writes files: `xtask` runs the cases, writes their outputs, draws the
//! figures and snapshot-asserts the metrics.
//!
//! Modules, in dependency order:
//! - [`tier`]: the smoke, standard and paper tiers.
//! - [`report`]: what a case returns: metrics, checks, tables, figures.
//! - [`analytic`]: solitary waves, run-up laws.
//! - [`probes`], [`runner`]: re-exported from `mps-scene` (measurements on particle sets;
//!   the time loop with timing and solver statistics).
//! - [`checkpoints`]: runs that write checkpoints into a case's store and continue from
//!   them.
//! - [`cases`]: one module per paper test, and the registry of cases.

pub mod analytic;
pub mod cases;
pub mod checkpoints;
pub mod report;
pub mod series;
pub mod tier;

pub use mps_scene::{probes, runner};
pub use report::CaseReport;
pub use tier::Tier;
