//! Figures of MPS runs and validation cases, as SVG: line charts and particle field
//! panels ([`chart`]), one frame of an `mps run` output folder ([`render`]) and a run's
//! probe series ([`probes`]). `mps plot` and `mps render` draw a user's run with it, and
//! `cargo xtask validate` every case's figures.

pub mod chart;
pub mod probes;
pub mod render;
