//! # mps-core: the refined PNU-MPS particle solver in two dimensions
//!
//! A moving particle semi-implicit (MPS) solver for free-surface water waves, after
//! *Numerical Simulation of 2-D Solitary Wave Run-Up over Various Slopes Using a
//! Particle-Based Method*, Water 2019, 11(3), 462, doi:10.3390/w11030462 (author names
//! unconfirmed; cited by title), and the PNU-MPS method of
//! Lee, Park, Kim & Hwang (2011). The crate does no file I/O and knows no paper test:
//! it turns particles and parameters into time steps.
//!
//! Modules, in dependency order:
//! - [`kernel`]: the weight function (eq. 3) and the ideal-lattice constants n0, lambda.
//! - [`particles`]: the particle state as plain struct-of-arrays data.
//! - [`geometry`]: filling polygons with a lattice, distances to wall lines.
//! - [`neighbours`]: the cell-linked list and deterministic neighbour lists.
//! - [`params`]: model switches, numerical parameters and their named presets.
//! - [`operators`]: number density, Laplacian, gradients, divergences (eq. 4-11).
//! - [`free_surface`]: the free-surface test (eq. 15-16).
//! - [`collision`]: the anti-clustering collision model.
//! - [`shifting`]: Fickian particle shifting (an option beyond the paper).
//! - [`walls`]: the wall model: mirror-ghost and fixed-particle walls, keeping particles
//!   off them, and the bed's shear stress on the water next to them (a wall function for
//!   thin films; an option beyond the paper).
//! - [`pressure`]: the pressure Poisson equation (eq. 8) and its preconditioned conjugate-gradient
//!   solve (Jacobi, IC(0) or algebraic multigrid).
//! - [`solver`]: the two-stage time step that strings the stages together.
//! - [`wavemaker`]: paddle motions: Goring piston, fitted tanh, measured trajectory.

pub mod collision;
pub mod free_surface;
pub mod geometry;
pub mod kernel;
pub mod neighbours;
pub mod operators;
pub mod params;
pub mod particles;
pub mod pressure;
pub mod shifting;
pub mod solver;
pub mod walls;
pub mod wavemaker;

/// A 2D vector in metres (positions) or metres per second (velocities).
pub type Vec2 = nalgebra::Vector2<f64>;
/// A 2x2 matrix (corrective matrices).
pub type Mat2 = nalgebra::Matrix2<f64>;

/// Number of space dimensions, `d` in the paper's formulas.
pub const DIM: usize = 2;

pub use params::{Params, Physics};
pub use particles::{ParticleKind, Particles};
pub use solver::{Solver, StepError, StepReport};

/// `data` cut into the pieces of consecutive blocks of `block` items, item `i`'s entries
/// starting at `bounds[i]` (`bounds` has one more entry than there are items, and starts
/// at 0): each piece with its first item, for filling in parallel.
pub(crate) fn pieces<'a, T>(
    mut data: &'a mut [T],
    bounds: &[usize],
    block: usize,
) -> Vec<(usize, &'a mut [T])> {
    let n = bounds.len() - 1;
    let mut out = Vec::with_capacity(n.div_ceil(block));
    for first in (0..n).step_by(block) {
        let last = (first + block).min(n);
        let (head, tail) = data.split_at_mut(bounds[last] - bounds[first]);
        out.push((first, head));
        data = tail;
    }
    out
}

/// A rayon pool of `threads` workers, for the tests that compare thread counts.
#[cfg(test)]
pub(crate) fn test_pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}
