//! A solitary wave on a plane beach with a shoreline (issue #10, section 4), in both wall
//! treatments: it must run through run-up and run-down to the end, with no failed
//! pressure solve and no particle through a wall. Before session 5 such a beach stopped
//! the run: with mirror walls at the still-water shoreline, where the wedge of water
//! thins to a particle or two that the slope's ghosts make look interior (a stranded
//! cluster, a singular pressure equation); with fixed-particle walls when a particle fell
//! between the lattice points of the slope's staircase and out below the bed.

use mps_core::{ParticleKind, Vec2};
use mps_scene::format::WallTreatment;
use mps_scene::Scene;
use validation::runner::run_prepared;

/// h = 0.1 m, a Goring piston (H/h = 0.3), 0.5 m of flat bed, then a 1:20 beach rising to
/// 0.2 m above the bed; l0 = 0.01 m, 6 s (the run-up peaks near 4 s; the water then runs
/// back down the beach).
const BEACH: &str = r#"
name = "beach"
[particles]
size = 0.01
[time]
end = 6.0
dt = 1.0e-3
[[wall]]
points = [[0.0, 0.3], [0.0, 0.0], [0.5, 0.0], [4.5, 0.2]]
motion = { vertices = [0, 1], paddle = { kind = "goring_piston", height = 0.03, depth = 0.1 } }
[[fluid]]
kind = "still_water"
level = 0.1
"#;

/// Runs the beach; returns the highest point the connected water reached on the beach
/// above the still level, and the number of particles behind the beach line at the end.
fn run_beach(walls: WallTreatment) -> (f64, usize, f64) {
    let mut scene = Scene::from_toml(BEACH).unwrap();
    scene.model.walls = walls;
    let sim = scene.build().unwrap();
    let mut state = sim.state.clone();
    let mut solver = sim.solver().unwrap();
    let beach = [Vec2::new(0.5, 0.0), Vec2::new(4.5, 0.2)];
    let l0 = 0.01;
    let mut runup = f64::NEG_INFINITY;
    let mut max_speed: f64 = 0.0;
    run_prepared(
        &mut solver,
        &mut state,
        sim.end_time,
        |s, t| sim.prepare(s, t),
        |s, report| {
            max_speed = max_speed.max(report.max_speed);
            if s.steps % 20 == 0 {
                if let Some(tip) =
                    validation::probes::runup_tip(&s.particles, &beach, 1.5 * l0, 1.5 * l0, 0.05)
                {
                    runup = runup.max(tip + 0.5 * l0 - 0.1);
                }
            }
        },
    )
    .unwrap_or_else(|e| panic!("{walls:?}: {e}"));
    let p = &state.particles;
    let behind = p
        .indices_of(ParticleKind::Fluid)
        .filter(|&i| {
            let x = p.position[i];
            x.x > 0.5 && x.y < (x.x - 0.5) / 20.0 - 1e-9
        })
        .count();
    (runup, behind, max_speed)
}

#[test]
fn a_solitary_wave_runs_up_and_down_a_beach_in_both_wall_treatments() {
    for walls in [WallTreatment::Mirror, WallTreatment::FixedParticles] {
        let (runup, behind, max_speed) = run_beach(walls);
        eprintln!(
            "{walls:?}: run-up {runup:.4} m, {behind} particles behind the beach, \
             fastest particle {max_speed:.2} m/s"
        );
        assert_eq!(behind, 0, "{walls:?}: particles behind the beach line");
        // The wave reached the beach and climbed it by more than a particle. At H/h = 0.3
        // a 1:20 beach breaks the wave (the non-breaking limit is 0.818 20^(-10/9) =
        // 0.029), and at 3 particles per wave height the run-up is crude (session 5:
        // 0.031 m with mirror walls, 0.016 m with the staircase): only that it ran up is
        // asserted.
        assert!(runup > 0.01, "{walls:?}: run-up {runup} m");
        // No particle thrown off: the crest moves at sqrt(g (h + H)) = 1.13 m/s, and the
        // bore and the run-up tongue of a breaking wave at about twice that.
        assert!(
            max_speed < 3.0,
            "{walls:?}: a particle reached {max_speed} m/s"
        );
    }
}
