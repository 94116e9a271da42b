//! Runs a solver over a time span and records what a validation report needs: wall
//! time, particle-steps per second, pressure-solver iterations.

use std::ops::ControlFlow;
use std::time::Instant;

use mps_core::solver::{StageTimes, State};
use mps_core::{ParticleKind, Solver, StepError, StepReport};
use serde::{Deserialize, Serialize};

/// Cost and solver statistics of one run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RunStats {
    /// Fluid particles.
    pub fluid_particles: usize,
    /// All particles (fluid, wall, dummy).
    pub total_particles: usize,
    /// Time step in seconds (the last one, for a fixed step the only one).
    pub dt: f64,
    /// Steps taken.
    pub steps: u64,
    /// Wall-clock time of the time loop, seconds.
    pub wall_time_s: f64,
    /// Fluid particles times steps per wall-clock second.
    pub particle_steps_per_s: f64,
    /// Mean conjugate-gradient iterations per step.
    pub mean_ppe_iterations: f64,
    /// Largest conjugate-gradient iterations in a step.
    pub max_ppe_iterations: usize,
    /// Share of wall time per stage: neighbours, predictor, operators, assembly, solve,
    /// correction.
    pub stage_share: [f64; 6],
}

/// Why a run stopped early.
#[derive(Clone, Debug, PartialEq)]
pub struct RunError {
    /// Simulated time of the failed step.
    pub time: f64,
    /// Step number of the failed step.
    pub step: u64,
    /// What failed.
    pub error: StepError,
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "step {} (t = {:.5} s): {}",
            self.step, self.time, self.error
        )
    }
}

impl std::error::Error for RunError {}

/// Whether a schedule of one event every `period` seconds falls due at the step that
/// ended at `time` after `dt` seconds: when the step's span `(time - dt, time]` holds a
/// multiple of `period`. The spans of successive steps tile the time axis whatever the
/// step's length, so a fixed or a Courant step meets each multiple exactly once, at the
/// first step at or past it (a millionth of the period absorbs the sum of the steps'
/// rounding). A `period` of zero or less is due at every step.
pub fn due(period: f64, time: f64, dt: f64) -> bool {
    if period <= 0.0 {
        return true;
    }
    let tick = |t: f64| (t / period + 1e-6).floor();
    tick(time) > tick(time - dt)
}

/// Number of worker threads for runs: `MPS_THREADS` if set, else every core.
pub fn threads() -> usize {
    std::env::var("MPS_THREADS")
        .ok()
        .and_then(|s| s.parse().ok())
        .filter(|&n| n > 0)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

/// Steps `state` until `end_time`, calling `observe` after every step (stage 8: probes).
/// The time loop runs inside a thread pool of [`threads`] workers, so that the parallel
/// loops of a step run on a worker and do not hand work across threads at every call.
pub fn run(
    solver: &mut Solver,
    state: &mut State,
    end_time: f64,
    observe: impl FnMut(&State, &StepReport) + Send,
) -> Result<RunStats, RunError> {
    run_with_threads(threads(), solver, state, end_time, observe)
}

/// [`run`] on a pool of `threads` workers.
pub fn run_with_threads(
    threads: usize,
    solver: &mut Solver,
    state: &mut State,
    end_time: f64,
    observe: impl FnMut(&State, &StepReport) + Send,
) -> Result<RunStats, RunError> {
    run_prepared_with_threads(threads, solver, state, end_time, |_, _| {}, observe)
}

/// [`run`] with `prepare(state, t_end_of_step)` called before every step, which positions
/// moving walls (a wave paddle) for the end of the step.
pub fn run_prepared(
    solver: &mut Solver,
    state: &mut State,
    end_time: f64,
    prepare: impl FnMut(&mut State, f64) + Send,
    observe: impl FnMut(&State, &StepReport) + Send,
) -> Result<RunStats, RunError> {
    run_prepared_with_threads(threads(), solver, state, end_time, prepare, observe)
}

/// [`run_prepared`] on a pool of `threads` workers.
pub fn run_prepared_with_threads(
    threads: usize,
    solver: &mut Solver,
    state: &mut State,
    end_time: f64,
    prepare: impl FnMut(&mut State, f64) + Send,
    observe: impl FnMut(&State, &StepReport) + Send,
) -> Result<RunStats, RunError> {
    pool(threads).install(|| run_in_pool(solver, state, end_time, prepare, observe))
}

/// The loop under every runner: before each step `prepare(state, t_end_of_step)` positions
/// moving walls, after each `observe(state, report)` records probes and may stop the run
/// early by returning [`ControlFlow::Break`] (a user's Ctrl-C, a checkpoint-and-quit).
/// Runs on the calling thread's rayon pool.
pub fn run_controlled(
    solver: &mut Solver,
    state: &mut State,
    end_time: f64,
    mut prepare: impl FnMut(&mut State, f64),
    mut observe: impl FnMut(&State, &StepReport) -> ControlFlow<()>,
) -> Result<RunStats, RunError> {
    let fluid = state.particles.count(ParticleKind::Fluid);
    let start_steps = state.steps;
    let before = solver.stage_times();
    let (mut iters, mut max_iters, mut dt) = (0usize, 0usize, 0.0);
    let t0 = Instant::now();
    // Stop half a step early so that rounding does not add a step.
    while state.time < end_time - 0.5 * last_dt(solver, dt) {
        let next = state.time + solver.next_dt(&state.particles);
        prepare(state, next);
        let report = solver.step(state).map_err(|error| RunError {
            time: state.time,
            step: state.steps + 1,
            error,
        })?;
        iters += report.pressure.iterations;
        max_iters = max_iters.max(report.pressure.iterations);
        dt = report.dt;
        if observe(state, &report).is_break() {
            break;
        }
    }
    let wall = t0.elapsed().as_secs_f64();
    let steps = state.steps - start_steps;
    let after = solver.stage_times();
    Ok(RunStats {
        fluid_particles: fluid,
        total_particles: state.particles.len(),
        dt,
        steps,
        wall_time_s: wall,
        particle_steps_per_s: if wall > 0.0 {
            fluid as f64 * steps as f64 / wall
        } else {
            0.0
        },
        mean_ppe_iterations: if steps > 0 {
            iters as f64 / steps as f64
        } else {
            0.0
        },
        max_ppe_iterations: max_iters,
        stage_share: shares(before, after),
    })
}

fn run_in_pool(
    solver: &mut Solver,
    state: &mut State,
    end_time: f64,
    prepare: impl FnMut(&mut State, f64),
    mut observe: impl FnMut(&State, &StepReport),
) -> Result<RunStats, RunError> {
    run_controlled(solver, state, end_time, prepare, |s, r| {
        observe(s, r);
        ControlFlow::Continue(())
    })
}

/// A rayon pool of `threads` workers (0: every core).
pub fn pool(threads: usize) -> rayon::ThreadPool {
    let mut builder = rayon::ThreadPoolBuilder::new();
    if threads > 0 {
        builder = builder.num_threads(threads);
    }
    builder.build().expect("a thread pool can be built")
}

fn last_dt(solver: &Solver, dt: f64) -> f64 {
    match solver.params().time_step {
        mps_core::params::TimeStep::Fixed { dt } => dt,
        mps_core::params::TimeStep::Courant { .. } => dt,
    }
}

fn shares(a: StageTimes, b: StageTimes) -> [f64; 6] {
    let d = [
        (b.neighbours - a.neighbours).as_secs_f64(),
        (b.predictor - a.predictor).as_secs_f64(),
        (b.operators - a.operators).as_secs_f64(),
        (b.assembly - a.assembly).as_secs_f64(),
        (b.solve - a.solve).as_secs_f64(),
        (b.correction - a.correction).as_secs_f64(),
    ];
    let total: f64 = d.iter().sum();
    if total > 0.0 {
        d.map(|x| x / total)
    } else {
        [0.0; 6]
    }
}

#[cfg(test)]
mod tests {
    use super::due;

    #[test]
    fn a_schedule_falls_due_once_per_period_at_the_first_step_past_it() {
        // A fixed step: every hundredth step.
        let (dt, mut t, mut hits) = (1e-3, 0.0, Vec::new());
        for k in 1..=1000u64 {
            t += dt;
            if due(0.1, t, dt) {
                hits.push(k);
            }
        }
        assert_eq!(hits, (1..=10).map(|n| 100 * n).collect::<Vec<u64>>());
        // Steps of 0.3-1.1 times a tenth of the period, in an irregular pattern (a
        // Courant step): one event per period, each within one step past its time.
        let (period, mut t, mut at) = (0.01, 0.0, Vec::new());
        for k in 0..2000u64 {
            let dt = 1e-3 * (0.3 + 0.8 * ((k * 7919 % 101) as f64 / 100.0));
            t += dt;
            if due(period, t, dt) {
                at.push(t);
            }
        }
        assert_eq!(at.len(), (t / period).floor() as usize);
        for (n, s) in at.iter().enumerate() {
            let nominal = (n + 1) as f64 * period;
            assert!(*s >= nominal - 1e-12 && *s < nominal + 1.1e-3, "{n}: {s}");
        }
        // No period: every step.
        assert!(due(0.0, 0.0123, dt));
    }
}
