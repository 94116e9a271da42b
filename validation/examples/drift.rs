//! Scratch: where do particles drift in the hydrostatic tank?
use mps_core::params::{Params, TimeStep};
use mps_core::{ParticleKind, Physics, Solver, Vec2};
use validation::runner::run;
use validation::scenes::Tank;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let refined = a[1] == "refined";
    let dt: f64 = a[2].parse().unwrap();
    let end: f64 = a[3].parse().unwrap();
    let gamma: f64 = a.get(4).map(|s| s.parse().unwrap()).unwrap_or(0.01);
    let l0 = 0.01;
    let mut st = Tank {
        width: 0.4,
        depth: 0.4,
        wall_height: 0.44,
        particle_size: l0,
    }
    .build()
    .unwrap();
    let ts = TimeStep::Fixed { dt };
    let mut p = if refined {
        Params::refined_2019(l0, ts)
    } else {
        Params::pnu_mps_2011(l0, ts)
    };
    p.source.gamma = gamma;
    if std::env::var("OWN").is_ok() {
        if let mps_core::params::GradientModel::Corrected {
            ref mut reference, ..
        } = p.gradient
        {
            *reference = mps_core::params::GradientReference::OwnPressure;
        }
        if let mps_core::params::GradientModel::Original { ref mut reference } = p.gradient {
            *reference = mps_core::params::GradientReference::OwnPressure;
        }
    }
    if std::env::var("NOCOLL").is_ok() {
        p.collision = None;
    }
    if std::env::var("OR").is_ok() {
        p.free_surface.require_both = false;
    }
    if let Ok(t) = std::env::var("TOL") {
        p.pressure_solver.relative_tolerance = t.parse().unwrap();
    }
    if std::env::var("NOCLIP").is_ok() {
        p.clip_negative_pressure = false;
    }
    if std::env::var("START").is_ok() {
        p.source.density_deviation_at = mps_core::params::DensityDeviationAt::StartOfStep;
    }
    if std::env::var("JACOBI").is_ok() {
        p.pressure_solver.preconditioner = mps_core::params::Preconditioner::Jacobi;
    }
    let mut s = Solver::new(
        p,
        Physics {
            density: 1000.0,
            gravity: Vec2::new(0.0, -9.81),
            kinematic_viscosity: 1e-6,
        },
    )
    .unwrap();
    let start = st.particles.position.clone();
    let mut t_next = 0.0;
    let mut p1 = Vec::new();
    let stats = run(&mut s, &mut st, end, |s, r| {
        if s.time > end - 1.0 {
            let p = &s.particles;
            let a = validation::probes::kernel_average(p, Vec2::new(0.2, 0.005), 0.021, |i| {
                p.pressure[i]
            })
            .unwrap();
            let b = validation::probes::kernel_average(p, Vec2::new(0.2, 0.005), 0.021, |i| {
                9810.0 * (0.4 - p.position[i].y)
            })
            .unwrap();
            p1.push((a, b));
        }
        if s.time >= t_next {
            t_next += end / 10.0;
            let p = &s.particles;
            let fl: Vec<usize> = p.indices_of(ParticleKind::Fluid).collect();
            let vmax = fl.iter().map(|&i| p.velocity[i].norm()).fold(0.0, f64::max);
            let vmean = fl.iter().map(|&i| p.velocity[i].norm()).sum::<f64>() / fl.len() as f64;
            let top = fl.iter().map(|&i| p.position[i].y).fold(0.0, f64::max);
            let im = fl
                .iter()
                .copied()
                .max_by(|&a, &b| {
                    p.velocity[a]
                        .norm()
                        .partial_cmp(&p.velocity[b].norm())
                        .unwrap()
                })
                .unwrap();
            if false {
                println!(
                    "   fastest {} at ({:.4},{:.4}) v=({:.4},{:.4}) p={:.1} fs={} n={:.3} N={}",
                    im,
                    p.position[im].x,
                    p.position[im].y,
                    p.velocity[im].x,
                    p.velocity[im].y,
                    p.pressure[im],
                    p.free_surface[im],
                    p.number_density[im],
                    p.neighbour_count[im]
                );
            }
            println!(
                "t={:.2} vmax={vmax:.4} vmean={vmean:.5} top={top:.4} fs={} coll={} it={}",
                s.time, r.free_surface, r.collisions, r.pressure.iterations
            );
        }
    })
    .unwrap();
    let p = &st.particles;
    let mut d: Vec<(f64, usize)> = p
        .indices_of(ParticleKind::Fluid)
        .map(|i| ((p.position[i] - start[i]).norm() / l0, i))
        .collect();
    d.sort_by(|a, b| b.0.partial_cmp(&a.0).unwrap());
    for &(dd, i) in d.iter().take(8) {
        println!(
            "drift {dd:.2} l0: start ({:.3},{:.3}) end ({:.3},{:.3}) p={:.0}",
            start[i].x, start[i].y, p.position[i].x, p.position[i].y, p.pressure[i]
        );
    }
    let mean = d.iter().map(|x| x.0).sum::<f64>() / d.len() as f64;
    let ma = p1.iter().map(|x| x.0).sum::<f64>() / p1.len() as f64;
    let mb = p1.iter().map(|x| x.1).sum::<f64>() / p1.len() as f64;
    let sd = (p1.iter().map(|x| (x.0 - ma).powi(2)).sum::<f64>() / p1.len() as f64).sqrt();
    println!("p1 err {:.4} osc {:.4}", (ma - mb) / mb, sd / mb);
    let mut rows = vec![(0.0, 0.0, 0usize); 45];
    for i in p.indices_of(ParticleKind::Fluid) {
        let x = p.position[i];
        if x.x > 0.1 && x.x < 0.3 {
            let r = ((x.y / l0).floor() as usize).min(44);
            rows[r].0 += (p.pressure[i] - 9810.0 * (0.4 - x.y)) / 98.1;
            rows[r].1 += x.y;
            rows[r].2 += 1;
        }
    }
    for (k, r) in rows.iter().enumerate() {
        if r.2 > 0 && (k % 4 == 0 || k > 36) {
            println!(
                "row {k}: y={:.4} err/(rho g l0)={:.3}",
                r.1 / r.2 as f64,
                r.0 / r.2 as f64
            );
        }
    }
    println!(
        "mean drift {mean:.3} l0; wall {:.1}s; mean its {:.1}",
        stats.wall_time_s, stats.mean_ppe_iterations
    );
}
