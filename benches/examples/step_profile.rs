//! Prints, per tank size, thread count and preconditioner: time per refined step,
//! particle-steps per second, mean conjugate-gradient iterations, the share of each stage,
//! and resident memory per particle. Timings are measurements of this machine, not
//! assertions.
//!
//! `cargo run --release -p mps-benches --example step_profile [-- STEPS]`

use std::time::Instant;

use mps_benches::{settled_tank_skinned, Variant};
use mps_core::params::Preconditioner;
use mps_core::ParticleKind;

fn rss_kib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .map(|l| l.split_whitespace().nth(1).unwrap().parse().unwrap())
        })
        .unwrap_or(f64::NAN)
}

fn main() {
    let steps: usize = std::env::args()
        .nth(1)
        .map_or(20, |s| s.parse().expect("STEPS is a number"));
    println!("| fluid particles | threads | preconditioner | ms/step | particle-steps/s | mean CG its | neighbours | predictor | operators | assembly | solve | correction | RSS B/particle |");
    println!("|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    // `PROFILE_SIDES=200 PROFILE_PRECONDITIONERS=amg PROFILE_THREADS=2` narrows the sweep
    // (e.g. for a peak-memory reading).
    let sides: Vec<usize> = std::env::var("PROFILE_SIDES")
        .map(|s| {
            s.split(',')
                .map(|v| v.parse().expect("PROFILE_SIDES is a list of numbers"))
                .collect()
        })
        .unwrap_or_else(|_| vec![40, 100, 200, 400]);
    let preconditioners: Vec<Preconditioner> = std::env::var("PROFILE_PRECONDITIONERS")
        .unwrap_or_else(|_| "jacobi,ic,amg".into())
        .split(',')
        .map(|s| match s {
            "jacobi" => Preconditioner::Jacobi,
            "ic" => Preconditioner::IncompleteCholesky,
            "amg" => Preconditioner::Amg,
            other => panic!("PROFILE_PRECONDITIONERS: unknown {other:?} (jacobi, ic, amg)"),
        })
        .collect();
    let thread_counts: Vec<usize> = std::env::var("PROFILE_THREADS")
        .map(|s| {
            s.split(',')
                .map(|v| v.parse().expect("PROFILE_THREADS is a list of numbers"))
                .collect()
        })
        .unwrap_or_else(|_| vec![1, 2]);
    // `PROFILE_AMG_STEPS=10`: one AMG hierarchy serves ten steps
    // (`model.amg_hierarchy_steps`; default 1, set up every step).
    let hierarchy_steps: usize = std::env::var("PROFILE_AMG_STEPS")
        .map_or(1, |s| s.parse().expect("PROFILE_AMG_STEPS is a number"));
    // `PROFILE_SKIN=1`: neighbour lists from candidates with a skin of one `l0`
    // (`model.neighbour_skin_over_l0`; default 0, a fresh search every time).
    let skin: f64 =
        std::env::var("PROFILE_SKIN").map_or(0.0, |s| s.parse().expect("PROFILE_SKIN is a number"));
    for &side in &sides {
        for &preconditioner in &preconditioners {
            for &threads in &thread_counts {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                let before = rss_kib();
                let (mut solver, mut state) = pool.install(|| {
                    settled_tank_skinned(
                        side,
                        Variant::Refined,
                        preconditioner,
                        hierarchy_steps,
                        skin,
                        20,
                    )
                });
                let t0 = solver.stage_times();
                let start = Instant::now();
                let mut iters = 0;
                pool.install(|| {
                    for _ in 0..steps {
                        iters += solver.step(&mut state).unwrap().pressure.iterations;
                    }
                });
                let wall = start.elapsed().as_secs_f64();
                let after = rss_kib();
                let t1 = solver.stage_times();
                let d = [
                    (t1.neighbours - t0.neighbours).as_secs_f64(),
                    (t1.predictor - t0.predictor).as_secs_f64(),
                    (t1.operators - t0.operators).as_secs_f64(),
                    (t1.assembly - t0.assembly).as_secs_f64(),
                    (t1.solve - t0.solve).as_secs_f64(),
                    (t1.correction - t0.correction).as_secs_f64(),
                ];
                let total: f64 = d.iter().sum();
                let fluid = state.particles.count(ParticleKind::Fluid);
                let all = state.particles.len();
                print!(
                    "| {fluid} | {threads} | {preconditioner:?} | {:.2} | {:.0} | {:.1} |",
                    1e3 * wall / steps as f64,
                    fluid as f64 * steps as f64 / wall,
                    iters as f64 / steps as f64
                );
                for x in d {
                    print!(" {:.0}% |", 100.0 * x / total);
                }
                println!(" {:.0} |", (after - before).max(0.0) * 1024.0 / all as f64);
                drop(solver);
                drop(state);
            }
        }
    }
}
