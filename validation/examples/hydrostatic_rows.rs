//! Diagnostic of the hydrostatic tank (docs/hydrostatic.md): at a few times, the
//! compaction (`top`: mean sinking of the column tops, in l0; `box`: change of particles
//! per area in the bulk; `n/n0-1`: bulk number density; `topdrop`: mean displacement of the
//! top row's particles, in l0), the bottom wall layer's pressure error and, per starting
//! row (0 = bottom), the mean pressure error of all / of the middle-half particles, in
//! units of `rho g l0`.
//!
//! `cargo run --release -p validation --example hydrostatic_rows -- [refined|mirror|pnu] [end]`
//!
//! Optional overrides (environment): `DELTA` (staggered face offset over l0), `GAMMA`,
//! `NOSCALE` (drop the `1 - gamma` factor), `COLL` (collision distance over l0), `DT`,
//! `L0` (particle size; dt = 0.1 s/m times l0, overridden by `DT`). Rows are of 0.01 m.
use mps_core::{ParticleKind, Vec2};
use validation::cases::hydrostatic::{compaction, exact_pressure, Setup, Variant};
use validation::runner::run;
use validation::Tier;

fn main() {
    let which = std::env::args().nth(1).unwrap_or("refined".into());
    let end: f64 = std::env::args()
        .nth(2)
        .map(|s| s.parse().unwrap())
        .unwrap_or(1.0);
    let variant = match which.as_str() {
        "refined" => Variant::Refined,
        "mirror" => Variant::RefinedMirror,
        _ => Variant::PnuMps,
    };
    let mut setup = Setup::of(Tier::Standard);
    setup.end_time = end;
    if let Ok(l) = std::env::var("L0") {
        // dt in proportion to l0, as the run-up cases scale it (1 ms at 0.01 m).
        setup.particle_size = l.parse().unwrap();
        setup.dt = 0.1 * setup.particle_size;
    }
    let l0 = setup.particle_size;
    let mut sim = variant.scene(setup).unwrap().build().unwrap();
    if let Ok(d) = std::env::var("DELTA") {
        sim.params.divergence = mps_core::params::DivergenceModel::Staggered {
            offset_over_l0: d.parse().unwrap(),
        };
    }
    if std::env::var("NOSCALE").is_ok() {
        sim.params.source.scale_divergence_by_one_minus_gamma = false;
    }
    if let Ok(g) = std::env::var("GAMMA") {
        sim.params.source.gamma = g.parse().unwrap();
    }
    if let Ok(c) = std::env::var("COLL") {
        if let Some(m) = sim.params.collision.as_mut() {
            m.distance_over_l0 = c.parse().unwrap();
        }
    }
    if let Ok(d) = std::env::var("DT") {
        sim.params.time_step = mps_core::params::TimeStep::Fixed {
            dt: d.parse().unwrap(),
        };
    }
    let mut state = sim.state.clone();
    let mut solver = sim.solver().unwrap();
    let start: Vec<Vec2> = state.particles.position.clone();
    let unit = 1000.0 * 9.81 * l0;
    let times = [0.002, 0.01, 0.05, 0.2, 0.5, 1.0, 2.0, 3.0];
    let mut next = 0;
    run(&mut solver, &mut state, end, |s, _| {
        if next < times.len() && s.time >= times[next] - 1e-9 {
            next += 1;
            let p = &s.particles;
            let mut rows = vec![(0.0, 0usize); 40];
            let mut centre = vec![(0.0, 0usize); 40];
            let mut wall = (0.0, 0usize);
            for i in 0..p.len() {
                if p.kind[i] == ParticleKind::Fluid {
                    let r = ((start[i].y / 0.01) as usize).min(39);
                    let e = (p.pressure[i] - exact_pressure(p.position[i].y)) / unit;
                    rows[r].0 += e;
                    rows[r].1 += 1;
                    if (start[i].x - 0.2).abs() < 0.1 {
                        centre[r].0 += e;
                        centre[r].1 += 1;
                    }
                } else if p.kind[i] == ParticleKind::Wall
                    && p.position[i].y < 0.0
                    && (p.position[i].x - 0.2).abs() < 0.1
                {
                    wall.0 += (p.pressure[i] - exact_pressure(p.position[i].y)) / unit;
                    wall.1 += 1;
                }
            }
            let (mut nsum, mut nc, mut top) = (0.0, 0usize, 0.0);
            for i in p.indices_of(ParticleKind::Fluid) {
                if p.position[i].y < 0.3 {
                    nsum += p.number_density[i];
                    nc += 1;
                }
                if start[i].y > 0.4 - l0 {
                    top += (p.position[i].y - start[i].y) / l0 / (0.4 / l0).round();
                }
            }
            let (packing, column_drop) = compaction(s, &start, l0);
            print!("top {:+.3} box {:+.4} ", -column_drop, packing);
            print!(
                "n/n0-1 {:+.5} topdrop {:+.3} ",
                nsum / nc as f64 / 2.50534 - 1.0,
                top
            );
            let f = |v: &(f64, usize)| v.0 / v.1.max(1) as f64;
            print!("t={:.3} wall {:+.3} | ", s.time, f(&wall));
            for r in [0, 1, 2, 3, 5, 10, 20, 30, 35, 37, 38, 39] {
                print!("{r}:{:+.3}/{:+.3} ", f(&rows[r]), f(&centre[r]));
            }
            println!();
        }
    })
    .unwrap();
}
