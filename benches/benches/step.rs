//! Criterion benchmarks: one full refined time step with each preconditioner, and the
//! pressure solve alone (assembly plus conjugate gradient), on hydrostatic tanks of about
//! 1.6k, 10k, 40k and 160k fluid particles, on 1 and 2 threads; and one neighbour search
//! over the same tanks.
//!
//! `cargo bench -p mps-benches` runs them; `cargo run --release -p mps-benches --example
//! step_profile` prints iterations, stage shares and memory beside the timings.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use mps_benches::{settled_tank, settled_tank_with, Variant};
use mps_core::neighbours::NeighbourLists;
use mps_core::params::Preconditioner;
use mps_core::pressure;
use mps_core::ParticleKind;

const SIDES: [usize; 4] = [40, 100, 200, 400];
const PRECONDITIONERS: [Preconditioner; 3] = [
    Preconditioner::Jacobi,
    Preconditioner::IncompleteCholesky,
    Preconditioner::Amg,
];

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

fn step(c: &mut Criterion) {
    let mut g = c.benchmark_group("step_refined");
    g.sample_size(10);
    for side in SIDES {
        // `Amg/k10`: one hierarchy serves ten steps (`model.amg_hierarchy_steps`).
        for (preconditioner, k) in [
            (Preconditioner::IncompleteCholesky, 1),
            (Preconditioner::Amg, 1),
            (Preconditioner::Amg, 10),
        ] {
            for threads in [1, 2] {
                let pool = pool(threads);
                let (mut solver, state) = pool
                    .install(|| settled_tank_with(side, Variant::Refined, preconditioner, k, 20));
                let fluid = state.particles.count(ParticleKind::Fluid);
                g.throughput(Throughput::Elements(fluid as u64));
                let name = match k {
                    1 => format!("{preconditioner:?}/threads{threads}"),
                    k => format!("{preconditioner:?}/k{k}/threads{threads}"),
                };
                g.bench_with_input(BenchmarkId::new(name, fluid), &fluid, |b, _| {
                    let mut s = state.clone();
                    b.iter(|| pool.install(|| solver.step(&mut s).unwrap()));
                });
            }
        }
    }
    g.finish();
}

fn ppe(c: &mut Criterion) {
    let mut g = c.benchmark_group("ppe_solve");
    g.sample_size(10);
    for side in SIDES {
        for preconditioner in PRECONDITIONERS {
            let pool = pool(2);
            let (solver, state) =
                pool.install(|| settled_tank(side, Variant::Refined, preconditioner, 20));
            let fluid = state.particles.count(ParticleKind::Fluid);
            let params = solver.params().pressure_solver;
            g.throughput(Throughput::Elements(fluid as u64));
            g.bench_with_input(
                BenchmarkId::new(format!("{preconditioner:?}"), fluid),
                &fluid,
                |b, _| {
                    b.iter(|| {
                        pool.install(|| {
                            let system = solver.last_pressure_system(&state.particles).unwrap();
                            let mut p = state.particles.pressure.clone();
                            pressure::solve(&system, &params, &mut p).unwrap()
                        })
                    });
                },
            );
        }
    }
    g.finish();
}

/// The neighbour search alone: one build of the lists over a settled tank's particles
/// (fluid and fixed wall particles) at the solver's search radius, and one update from
/// candidates with a skin of `l0`.
fn neighbours(c: &mut Criterion) {
    let mut g = c.benchmark_group("neighbour_search");
    g.sample_size(20);
    for side in SIDES {
        let (solver, state) = settled_tank(side, Variant::Refined, Preconditioner::Amg, 2);
        let radius = solver.neighbour_lists().radius();
        let kind = &state.particles.kind;
        let fluid = state.particles.count(ParticleKind::Fluid);
        g.throughput(Throughput::Elements(fluid as u64));
        for threads in [1, 2] {
            let pool = pool(threads);
            let mut lists = NeighbourLists::new();
            g.bench_with_input(
                BenchmarkId::new(format!("threads{threads}"), fluid),
                &fluid,
                |b, _| {
                    b.iter(|| {
                        pool.install(|| {
                            lists
                                .build(&state.particles.position, radius, |i| kind[i].is_target())
                                .unwrap()
                        })
                    });
                },
            );
            // `model.neighbour_skin_over_l0 = 1`: the lists filtered from candidates built
            // once (the particles do not move here, so this is the filter alone; the
            // `neighbour_reuse` example times rebuilds in a moving set).
            let l0 = solver.params().particle_size;
            let mut lists = NeighbourLists::new();
            g.bench_with_input(
                BenchmarkId::new(format!("skin1/threads{threads}"), fluid),
                &fluid,
                |b, _| {
                    b.iter(|| {
                        pool.install(|| {
                            let p = &state.particles;
                            lists
                                .update(&p.position, p.len(), radius, l0, |i| kind[i].is_target())
                                .unwrap()
                        })
                    });
                },
            );
        }
    }
    g.finish();
}

criterion_group!(benches, step, ppe, neighbours);
criterion_main!(benches);
