//! Round-off ensembles of every shipped scene (`validation/scenes/`): each scene at a coarse
//! size, under five perturbation seeds (`particles.perturb`: every initial fluid particle
//! moved by 1e-9 l0), must run to its end (or a stated cap) without failing; its probes'
//! maxima across the seeds are printed with their spread. And each scene's still water,
//! the same scene with its walls held (no paddle stroke) for a second, is measured for
//! its largest speed against `sqrt(g h)`.
//!
//! The sizes are the coarsest at which the scenes are run elsewhere in the tests (0.02 m
//! for the tanks and beaches, 0.04 m for the composite flume, as its smoke tier), so that
//! the ensembles cost about a minute of a core; `dt` scales with `l0` as in the scenes.

use mps_core::{ParticleKind, Vec2};
use mps_scene::Simulation;
use validation::runner::{run_prepared_with_threads, run_with_threads};

/// (name, scene text, particle size, end time cap in s).
const SCENES: &[(&str, &str, f64, f64)] = &[
    (
        "hydrostatic",
        include_str!("../scenes/hydrostatic.toml"),
        0.02,
        3.0,
    ),
    (
        "solitary_profile",
        include_str!("../scenes/solitary_profile.toml"),
        0.02,
        1.9,
    ),
    (
        "runup_vertical_wall",
        include_str!("../scenes/runup_vertical_wall.toml"),
        0.02,
        3.0,
    ),
    (
        "runup_slope_45",
        include_str!("../scenes/runup_slope_45.toml"),
        0.02,
        3.2,
    ),
    (
        "runup_slope_26",
        include_str!("../scenes/runup_slope_26.toml"),
        0.02,
        3.2,
    ),
    (
        "beach_1_20",
        include_str!("../scenes/beach_1_20.toml"),
        0.02,
        6.0,
    ),
    (
        "composite_beach_b",
        include_str!("../scenes/composite_beach_b.toml"),
        0.04,
        8.0,
    ),
    (
        "composite_beach_c",
        include_str!("../scenes/composite_beach_c.toml"),
        0.04,
        8.0,
    ),
];

const SEEDS: [u64; 5] = [1, 2, 3, 4, 5];

/// The scene at `size`, `dt` scaled with it, ending at `end` at the latest, perturbed by
/// `seed`.
fn coarse(text: &str, size: f64, end: f64, seed: Option<u64>) -> Simulation {
    let mut scene = mps_scene::Scene::from_toml(text).unwrap();
    let ratio = size / scene.particles.size;
    scene.particles.size = size;
    scene.particles.perturb = seed;
    if let Some(dt) = &mut scene.time.dt {
        *dt *= ratio;
    }
    scene.time.end = scene.time.end.min(end);
    if let Some(domain) = &mut scene.domain {
        // A domain edge half a spacing below the bed at the scene's size.
        domain.min[1] = domain.min[1].min(-0.5 * size);
    }
    scene.build().unwrap()
}

/// Each probe column's maximum over the run (NaN where it never read water).
fn run_seed(text: &str, size: f64, end: f64, seed: u64) -> Result<Vec<f64>, String> {
    let sim = coarse(text, size, end, Some(seed));
    let mut state = sim.state.clone();
    let mut solver = sim.solver().unwrap();
    let mut maxima = vec![f64::NAN; sim.columns().len()];
    run_prepared_with_threads(
        1,
        &mut solver,
        &mut state,
        sim.end_time,
        |s, t| sim.prepare(s, t),
        |s, _| {
            for (m, v) in maxima.iter_mut().zip(sim.measure(&s.particles)) {
                if v.is_finite() {
                    *m = if m.is_nan() { v } else { m.max(v) };
                }
            }
        },
    )
    .map_err(|e| e.to_string())?;
    Ok(maxima)
}

#[test]
fn every_shipped_scene_survives_five_perturbations() {
    let mut failures = Vec::new();
    for &(name, text, size, end) in SCENES {
        let columns = coarse(text, size, end, None).columns();
        let mut runs = Vec::new();
        for seed in SEEDS {
            match run_seed(text, size, end, seed) {
                Ok(m) => runs.push(m),
                Err(e) => failures.push(format!("{name} (l0 = {size} m), seed {seed}: {e}")),
            }
        }
        // The spread of each probe's maximum: (largest - smallest) / |mean|.
        for (k, column) in columns.iter().enumerate() {
            let v: Vec<f64> = runs
                .iter()
                .map(|m| m[k])
                .filter(|v| v.is_finite())
                .collect();
            if v.is_empty() {
                continue;
            }
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            let (lo, hi) = v
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                    (a.min(x), b.max(x))
                });
            eprintln!(
                "round-off: {name} l0 = {size} m, {column}: max {mean:.4} over {} seeds, spread {:.2}%",
                v.len(),
                100.0 * (hi - lo) / mean.abs().max(f64::MIN_POSITIVE)
            );
        }
    }
    assert!(
        failures.is_empty(),
        "perturbed runs failed:\n{}",
        failures.join("\n")
    );
}

/// The largest fluid speed in one second of a scene's still water (walls held where they
/// are at t = 0), after `settle` seconds of settling, over `sqrt(g h)`; and where.
fn still_water(text: &str, size: f64, settle: Option<f64>) -> (f64, Vec2) {
    let mut scene = mps_scene::Scene::from_toml(text).unwrap();
    scene.particles.settle = settle;
    let sim = coarse(&scene.to_toml(), size, 1.0, None);
    let bed = sim
        .scene
        .walls
        .iter()
        .flat_map(|w| w.points.iter().map(|p| p[1]))
        .fold(f64::INFINITY, f64::min);
    // The water's top: the still level, or the top of the particle layer plus l0/2.
    let top = sim.still_level.unwrap_or_else(|| {
        let p = &sim.state.particles;
        p.indices_of(ParticleKind::Fluid)
            .map(|i| p.position[i].y)
            .fold(f64::NEG_INFINITY, f64::max)
            + 0.5 * size
    });
    let depth = top - bed;
    let mut state = sim.state.clone();
    let mut solver = sim.solver().unwrap();
    let mut fastest = (0.0f64, Vec2::zeros());
    run_with_threads(1, &mut solver, &mut state, sim.end_time, |s, _| {
        let p = &s.particles;
        for i in p.indices_of(ParticleKind::Fluid) {
            let v = p.velocity[i].norm();
            if v > fastest.0 {
                fastest = (v, p.position[i]);
            }
        }
    })
    .unwrap();
    (fastest.0 / (9.81 * depth).sqrt(), fastest.1)
}

/// Flat-bedded tanks, whose lattice fills the water: their still water must stay still.
/// Where a slope meets the bed the lattice leaves a gap at the toe and the particles above
/// it fall in (docs/walls-and-shorelines.md, section 6): reported, with and without
/// `particles.settle`, not bound.
const STILL_BOUND_OVER_SQRT_GH: f64 = 0.05;

#[test]
fn the_still_water_of_every_shipped_scene() {
    let mut moving = Vec::new();
    for &(name, text, size, _) in SCENES {
        let (speed, at) = still_water(text, size, None);
        let (settled, settled_at) = still_water(text, size, Some(1.0));
        eprintln!(
            "still water: {name} l0 = {size} m, fastest {speed:.3} sqrt(g h) at ({:.3}, {:.3}); \
             after settling 1 s {settled:.3} at ({:.3}, {:.3})",
            at.x, at.y, settled_at.x, settled_at.y
        );
        let flat = matches!(
            name,
            "hydrostatic" | "solitary_profile" | "runup_vertical_wall"
        );
        if flat && speed > STILL_BOUND_OVER_SQRT_GH {
            moving.push(format!(
                "{name}: {speed:.3} sqrt(g h) at ({:.3}, {:.3})",
                at.x, at.y
            ));
        }
    }
    assert!(
        moving.is_empty(),
        "still water moved faster than {STILL_BOUND_OVER_SQRT_GH} sqrt(g h):\n{}",
        moving.join("\n")
    );
}
