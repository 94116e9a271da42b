//! Still water over a sloped bed, in both wall treatments: the pressure must be
//! hydrostatic, `p = rho g (eta - y)`, along the slope and in the corners (bed and side
//! wall, bed and slope toe), with neither a gap nor a doubled layer of wall or ghosts.

use mps_core::params::{Params, TimeStep, WallModel};
use mps_core::{ParticleKind, Physics, Solver, Vec2};
use validation::runner::run;
use validation::scenes::{Basin, WallKind};

const L0: f64 = 0.01;
const DEPTH: f64 = 0.1;
const RHO_G: f64 = 1000.0 * 9.81;

/// Left wall, flat bed to x = 0.2, a 45 degree slope to (0.4, 0.2).
fn basin() -> Basin {
    Basin {
        walls: vec![
            Vec2::new(0.0, 0.2),
            Vec2::zeros(),
            Vec2::new(0.2, 0.0),
            Vec2::new(0.4, 0.2),
        ],
        depth: DEPTH,
        particle_size: L0,
    }
}

/// A named part of the basin and the test of whether a point is in it.
type Region = (&'static str, fn(Vec2) -> bool);

/// Runs 0.5 s of still water and returns, per region, the RMS of (p - exact) / (rho g h)
/// over the fluid particles within 2 l0 of the walls (not on the free surface).
fn near_wall_errors(walls: WallKind) -> Vec<(&'static str, f64, usize)> {
    let mut state = basin().build(walls).unwrap();
    let ts = TimeStep::Fixed { dt: 1e-3 };
    let mut params = Params::refined_2019(L0, ts);
    if walls == WallKind::Mirror {
        params.walls = WallModel::MirrorGhosts { no_slip: true };
    }
    let physics = Physics {
        density: 1000.0,
        gravity: Vec2::new(0.0, -9.81),
        kinematic_viscosity: 1e-6,
    };
    let mut solver = Solver::new(params, physics).unwrap();
    run(&mut solver, &mut state, 0.5, |_, _| {}).unwrap();
    let line = basin().walls;
    let p = &state.particles;
    let regions: [Region; 4] = [
        ("left corner", |x: Vec2| x.x < 0.03 && x.y < 0.03),
        ("toe corner", |x: Vec2| {
            (x - Vec2::new(0.2, 0.0)).norm() < 0.04
        }),
        ("slope", |x: Vec2| x.x > 0.23 && x.y > 0.02),
        ("bed", |x: Vec2| x.x > 0.05 && x.x < 0.17),
    ];
    regions
        .iter()
        .map(|(name, inside)| {
            let (mut sq, mut n) = (0.0, 0usize);
            for i in p.indices_of(ParticleKind::Fluid) {
                let x = p.position[i];
                let d = mps_core::geometry::signed_distance(&line, x).unwrap_or(f64::INFINITY);
                if d < 2.0 * L0 && inside(x) && !p.free_surface[i] {
                    sq += ((p.pressure[i] - RHO_G * (DEPTH - x.y)) / (RHO_G * DEPTH)).powi(2);
                    n += 1;
                }
            }
            (*name, (sq / n.max(1) as f64).sqrt(), n)
        })
        .collect()
}

fn check(walls: WallKind, tolerance: f64) {
    for (region, rms, n) in near_wall_errors(walls) {
        assert!(n >= 3, "{walls:?} {region}: only {n} particles measured");
        assert!(
            rms < tolerance,
            "{walls:?} {region}: RMS pressure error {rms:.4} of rho g h over {n} particles"
        );
    }
}

// Tolerance: 10% of rho g h. The free-surface particles hold p = 0 at and below the top
// particle row, which alone puts the pressure about 0.75 l0 / h = 7.5% low at this depth
// (the hydrostatic case measures that offset), so this bounds what walls and corners add.
#[test]
fn still_water_on_a_slope_is_hydrostatic_with_moving_particle_walls() {
    check(WallKind::Mirror, 0.10);
}

#[test]
fn still_water_on_a_slope_is_hydrostatic_with_fixed_particle_walls() {
    check(WallKind::FixedParticles, 0.10);
}

#[test]
fn errors_are_reported_per_region() {
    // Prints the figures so that a failing run shows them all; asserts they are finite.
    for walls in [WallKind::Mirror, WallKind::FixedParticles] {
        for (region, rms, n) in near_wall_errors(walls) {
            println!("{walls:?} {region}: rms {rms:.4} over {n}");
            assert!(rms.is_finite());
        }
    }
}
