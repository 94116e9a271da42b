//! Shared set-ups of the criterion benchmarks and the step profile: hydrostatic tanks of
//! a given number of fluid particles, settled for a few steps so that the pressure solve
//! starts warm, as it does in a run.

use mps_core::params::{Params, Preconditioner, TimeStep};
use mps_core::solver::State;
use mps_core::{Physics, Solver, Vec2};
use validation::scenes::Tank;

/// Particle size of the benchmark tanks, metres.
pub const L0: f64 = 0.01;
/// Time step of the benchmark tanks, seconds.
pub const DT: f64 = 1e-3;

/// Which solver variant to benchmark.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variant {
    /// PNU-MPS (Lee et al. 2011).
    PnuMps,
    /// Refined PNU-MPS (Jeong et al. 2019).
    Refined,
}

/// A square tank of `side x side` fluid particles, settled for `settle` steps, with the
/// given preconditioner.
pub fn settled_tank(
    side: usize,
    variant: Variant,
    preconditioner: Preconditioner,
    settle: usize,
) -> (Solver, State) {
    let width = side as f64 * L0;
    let tank = Tank {
        width,
        depth: width,
        wall_height: width + 4.0 * L0,
        particle_size: L0,
    };
    let mut state = tank.build().expect("benchmark tank is valid");
    let ts = TimeStep::Fixed { dt: DT };
    let mut params = match variant {
        Variant::PnuMps => Params::pnu_mps_2011(L0, ts),
        Variant::Refined => Params::refined_2019(L0, ts),
    };
    params.pressure_solver.preconditioner = preconditioner;
    let physics = Physics {
        density: 1000.0,
        gravity: Vec2::new(0.0, -9.81),
        kinematic_viscosity: 1e-6,
    };
    let mut solver = Solver::new(params, physics).expect("benchmark parameters are valid");
    for _ in 0..settle {
        solver.step(&mut state).expect("benchmark tank steps");
    }
    (solver, state)
}
