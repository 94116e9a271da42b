//! `mps run`'s checkpoints: [`mps_scene::checkpoint`] with the run's outputs as its
//! bookkeeping (frames written, snapshot index, timing), so that a restart continues the
//! run's files as well as its state.

use crate::vtk::Frame;

pub use mps_scene::checkpoint::fnv1a;

/// What a run has written so far, so a restarted run continues its outputs.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Bookkeeping {
    /// Frames of the collection written so far.
    pub frames: Vec<Frame>,
    /// Index of the next snapshot file.
    pub next_snapshot: u64,
    /// Wall-clock seconds spent in the time loop so far.
    pub wall_time_s: f64,
    /// Steps and CG iterations so far, for the summary.
    pub ppe_iterations: u64,
    /// Largest CG iterations of a step so far.
    pub max_ppe_iterations: u64,
}

/// A checkpoint of `mps run`.
pub type Checkpoint = mps_scene::checkpoint::Checkpoint<Bookkeeping>;
