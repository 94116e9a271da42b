//! Times a fresh neighbour build against updates from candidate lists with skins of 0.25
//! to 1 `l0` (`model.neighbour_skin_over_l0`), over a settled tank whose fluid particles
//! take a random walk between calls (STEP `l0` at most per coordinate and call), and
//! counts the candidate rebuilds. Timings are this machine's, not assertions.
//! `cargo run --release -p mps-benches --example neighbour_reuse [-- SIDE CALLS STEP]`
use std::time::Instant;

use mps_benches::{settled_tank, Variant};
use mps_core::neighbours::NeighbourLists;
use mps_core::params::Preconditioner;
use mps_core::{ParticleKind, Vec2};

fn main() {
    let mut args = std::env::args().skip(1);
    let side: usize = args.next().map_or(200, |s| s.parse().unwrap());
    let calls: usize = args.next().map_or(200, |s| s.parse().unwrap());
    let step_over_l0: f64 = args.next().map_or(0.05, |s| s.parse().unwrap());
    let (solver, state) = settled_tank(side, Variant::Refined, Preconditioner::Amg, 2);
    let radius = solver.neighbour_lists().radius();
    let l0 = solver.params().particle_size;
    let p = &state.particles;
    let n = p.len();
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut rnd = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut frames = Vec::with_capacity(calls);
    let mut pos = p.position.clone();
    for _ in 0..calls {
        for i in 0..n {
            if p.kind[i] == ParticleKind::Fluid {
                pos[i] += Vec2::new(rnd(), rnd()) * (2.0 * step_over_l0 * l0);
            }
        }
        frames.push(pos.clone());
    }
    let kind = &p.kind;
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut l = NeighbourLists::new();
            let t = Instant::now();
            for f in &frames {
                l.build(f, radius, |i| kind[i].is_target()).unwrap();
            }
            let fresh = t.elapsed().as_secs_f64() / calls as f64;
            println!(
                "{n} particles, {threads} threads: fresh {:.2} ms",
                fresh * 1e3
            );
            for skin in [0.25, 0.5, 0.75, 1.0] {
                let mut l = NeighbourLists::new();
                let t = Instant::now();
                for f in &frames {
                    l.update(f, n, radius, skin * l0, |i| kind[i].is_target())
                        .unwrap();
                }
                let dt = t.elapsed().as_secs_f64() / calls as f64;
                let c = l.reuse_counts();
                println!(
                    "  skin {skin} l0: {:.2} ms ({:.2} of fresh), {} candidate builds in {}",
                    dt * 1e3,
                    dt / fresh,
                    c.candidate_builds,
                    c.updates
                );
            }
        });
    }
}
