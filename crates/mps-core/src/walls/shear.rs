//! Bed shear stress on the water next to a wall: a wall function for thin films.
//!
//! A mirror wall's no-slip image puts the wall's shear into the viscous term as a
//! velocity jump over half a particle spacing: with molecular viscosity at `l0` = 5 mm it is
//! negligible (a run-up sheet one particle thick slides up a slope unhindered), and with
//! the SPS closure reading the same image it is strong and grows as `l0` shrinks. Neither
//! is the bed's stress. This module models that stress from the flow the particles resolve
//! (a layer of depth `h` moving at the mean speed `U` relative to the wall) and applies it
//! to the particles of the layer next to the wall; the viscous and SPS terms then see the
//! free-slip image (see [`crate::params::WallShear`]).
//!
//! The stress over density is the larger of two laws of the same layer:
//!
//! - the laminar film (Nusselt's parabolic profile, zero shear at the free surface):
//!   `tau / rho = 3 nu U / h`;
//! - the depth-averaged log law of a turbulent layer (Keulegan 1938, "Laws of turbulent
//!   flow in open channels", J. Res. Natl. Bur. Stand. 21, 707-741), with the smooth-to-rough
//!   roughness length of Christoffersen & Jonsson (1985, Ocean Eng. 12(5), 387-423):
//!   `U / u* = (1 / kappa) ln(h / (e z0))`, `z0 = k_s / 30 + nu / (9 u*)`,
//!   `tau / rho = u*^2`, `kappa` = 0.41, `k_s` the Nikuradse roughness of the wall (0 for a
//!   hydraulically smooth laboratory flume). Where the layer is so thin that the logarithm
//!   falls below one (`h < e^2 z0`), it is held at one (`u* = kappa U`).
//!
//! Both vanish with `U`, so still water feels none. The stress acts on the wall length `L`
//! that one particle of the layer next to the wall covers (`l0` in a lattice film, more
//! where the particles of a thinning sheet spread out), on its mass `rho l0^2` per unit
//! width: `du_t / dt = -(tau / rho) L / l0^2` along the wall, so that the force per unit
//! wall area is `tau` whatever `l0`. It is applied implicitly in the predictor to the
//! start of the step's velocity, `U' = U / (1 + dt (tau / rho) L / (l0^2 U))`, so that a
//! step never reverses the flow it slows, whatever the stress, and still water, whose
//! predicted velocity carries gravity along a side wall until pressure balances it, feels
//! none.
//!
//! The layer next to the wall is the fluid particles whose centres are within `l0` of the
//! wall line (the first lattice layer sits at `l0 / 2`). The depth `h` at a particle is its
//! column's area per wall length: the top of the contiguous column of fluid particles
//! above its foot point (within `0.75 l0` of the normal through it, gaps below `1.5 l0`)
//! plus `l0 / 2`, times `l0 / L`, read from its neighbour list. A string of single
//! particles `k l0` apart is a film `l0 / k` deep. The column is capped near the search
//! radius (about `3.6 l0`): the deep water's stress, which is small, is overestimated at
//! most by the log law's weak growth as `h` falls, while the thin films that the stress
//! matters for are read whole.

use rayon::prelude::*;

use crate::geometry::{nearest_feature, Feature};
use crate::operators::Neighbourhood;
use crate::particles::ParticleKind;
use crate::walls::MirrorWall;
use crate::Vec2;

/// von Kármán's constant.
pub const KARMAN: f64 = 0.41;

/// Half-width of the column above a particle's foot point that its layer depth is read
/// from, over `l0`.
const COLUMN_HALF_WIDTH_OVER_L0: f64 = 0.75;

/// Largest gap between particles of one column over `l0`: a drop above a gap does not
/// deepen the layer.
const COLUMN_GAP_OVER_L0: f64 = 1.5;

/// Bed shear stress over density, m^2/s^2, on a layer of depth `depth` (m) moving at the
/// mean speed `speed` (m/s) over a wall of Nikuradse roughness `roughness` (m), with
/// kinematic viscosity `nu` (m^2/s): the larger of the laminar film's `3 nu U / h` and the
/// depth-averaged log law's `u*^2` (module documentation).
pub fn bed_stress(speed: f64, depth: f64, roughness: f64, nu: f64) -> f64 {
    let speed = speed.abs();
    if speed == 0.0 || depth <= 0.0 {
        return 0.0;
    }
    let laminar = 3.0 * nu * speed / depth;
    let u_star = log_law_friction_velocity(speed, depth, roughness, nu);
    laminar.max(u_star * u_star)
}

/// `u*` of the depth-averaged log law, `u* ln(h / (e z0(u*))) = kappa U` with the
/// logarithm held at one or more: its left side grows with `u*`, so bisection on
/// `(0, kappa U]` finds the one root.
fn log_law_friction_velocity(speed: f64, depth: f64, roughness: f64, nu: f64) -> f64 {
    let target = KARMAN * speed;
    let residual = |u: f64| {
        let z0 = roughness / 30.0 + if nu > 0.0 { nu / (9.0 * u) } else { 0.0 };
        let log = if z0 > 0.0 {
            (depth / (std::f64::consts::E * z0)).ln().max(1.0)
        } else {
            f64::INFINITY
        };
        u * log - target
    };
    let (mut lo, mut hi) = (0.0, target);
    if residual(hi) <= 0.0 {
        return hi;
    }
    // 60 halvings take the bracket below 1e-18 of `kappa U`: the root to the last bits.
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if residual(mid) > 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The wall a particle of the layer next to it sees: its distance, the unit normal into
/// the fluid and the wall's velocity at the foot point. `None` beyond `band` (or beyond an
/// open end, or behind the wall).
fn nearest_wall(walls: &[MirrorWall], r: Vec2, band: f64) -> Option<(f64, Vec2, Vec2)> {
    let mut best: Option<(f64, Vec2, Vec2)> = None;
    for wall in walls {
        let line = &wall.polyline;
        let Some((feature, d)) = nearest_feature(line, r) else {
            continue;
        };
        if !(d > 0.0 && d < band) || best.is_some_and(|(bd, _, _)| d >= bd) {
            continue;
        }
        let (normal, velocity) = match feature {
            Feature::Segment(k) => wall.segment_normal_and_velocity(k),
            Feature::Vertex(v) => {
                let (a, b) = wall.segments_at(v);
                // Nearest to a vertex, the wall is the circle about it: its normal points
                // from the vertex to the particle.
                ((r - line[v]) / d, wall.corner_motion(a, b).0)
            }
        };
        best = Some((d, normal, velocity));
    }
    best
}

/// The water a particle of the layer next to the wall stands for.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Layer {
    /// Mean depth over the wall length the particle covers, m.
    depth: f64,
    /// That length along the wall, m.
    length: f64,
}

/// The layer above particle `i`, whose foot point lies `distance` below it along
/// `normal`. Its column is the contiguous run of fluid neighbours above the foot point
/// (within `0.75 l0` of the normal, gaps below `1.5 l0`); the wall length it covers is
/// the mean of the gaps along the wall to its nearest neighbours on either side in the
/// same layer (within `l0 / 2` of its distance from the wall), each at most `reach`,
/// and at least `l0`. The mean depth is the column's area over that length,
/// `(column top + l0 / 2) l0 / length`: a lattice film reads its thickness, a string of
/// single particles `k l0` apart reads `l0 / k`.
fn layer_of(
    i: usize,
    distance: f64,
    normal: Vec2,
    hood: Neighbourhood,
    l0: f64,
    column: &mut Vec<f64>,
) -> Layer {
    let r = hood.position[i];
    let reach = hood.lists.radius();
    let (mut ahead, mut behind) = (reach, reach);
    column.clear();
    for &j in hood.lists.of(i) {
        let j = j as usize;
        if j == i || hood.kind[j] != ParticleKind::Fluid {
            continue;
        }
        let d = hood.position[j] - r;
        let up = d.dot(&normal);
        let along = d - normal * up;
        let across = along.norm();
        if up > 0.0 && across < COLUMN_HALF_WIDTH_OVER_L0 * l0 {
            column.push(distance + up);
        }
        if up.abs() < 0.5 * l0 {
            // The tangent's sign is arbitrary; either side is kept apart by it.
            let s = along.dot(&Vec2::new(normal.y, -normal.x));
            if s > 0.0 {
                ahead = ahead.min(s);
            } else {
                behind = behind.min(-s);
            }
        }
    }
    column.sort_by(f64::total_cmp);
    let mut top = distance;
    for &z in column.iter() {
        if z - top > COLUMN_GAP_OVER_L0 * l0 {
            break;
        }
        top = top.max(z);
    }
    let length = (0.5 * (ahead + behind)).clamp(l0, reach.max(l0));
    Layer {
        depth: (top + 0.5 * l0) * l0 / length,
        length,
    }
}

/// What [`apply`] needs besides the particles.
#[derive(Clone, Copy, Debug)]
pub struct BedFriction<'a> {
    /// The walls: mirror walls, or the resting lines of fixed-particle walls.
    pub walls: &'a [MirrorWall],
    /// Nikuradse roughness `k_s` of every wall, m.
    pub roughness: f64,
    /// Kinematic viscosity, m^2/s.
    pub viscosity: f64,
    /// Particle spacing `l0`, m.
    pub particle_size: f64,
    /// The step, s.
    pub dt: f64,
}

/// Slows the tangential velocity, relative to the wall, of every fluid particle within
/// `l0` of a wall by the bed's stress (module documentation), implicitly over `dt`.
/// `hood` is the start of the step's positions, kinds and lists;
/// `velocity` is changed in place for the listed `fluid` particles only. Each particle's
/// change depends on its own neighbourhood alone, so the result does not depend on the
/// threads. Returns the number of particles slowed.
pub fn apply(
    friction: &BedFriction,
    fluid: &[u32],
    hood: Neighbourhood,
    velocity: &mut [Vec2],
) -> usize {
    let l0 = friction.particle_size;
    let changes: Vec<(u32, Vec2)> = fluid
        .par_iter()
        .map_init(Vec::new, |column, &i| {
            let iu = i as usize;
            let r = hood.position[iu];
            let (distance, normal, wall_velocity) = nearest_wall(friction.walls, r, l0)?;
            let relative = velocity[iu] - wall_velocity;
            let tangential = relative - normal * relative.dot(&normal);
            let speed = tangential.norm();
            if speed == 0.0 {
                return None;
            }
            let layer = layer_of(iu, distance, normal, hood, l0, column);
            let stress = bed_stress(speed, layer.depth, friction.roughness, friction.viscosity);
            // The stress over the wall length the particle covers, on its mass rho l0^2.
            let rate = friction.dt * stress * layer.length / (l0 * l0 * speed);
            Some((i, velocity[iu] - tangential * (rate / (1.0 + rate))))
        })
        .flatten()
        .collect();
    for &(i, u) in &changes {
        velocity[i as usize] = u;
    }
    changes.len()
}

#[cfg(test)]
mod tests {
    use super::*;

    const NU: f64 = 1e-6;

    #[test]
    fn still_water_feels_no_stress() {
        assert_eq!(bed_stress(0.0, 0.01, 0.0, NU), 0.0);
        assert_eq!(bed_stress(0.0, 0.01, 1e-3, NU), 0.0);
    }

    #[test]
    fn the_stress_is_the_larger_of_the_laminar_and_the_log_law() {
        // A slow, thin film is laminar: 3 nu U / h.
        let (u, h) = (0.001, 0.002);
        assert!((bed_stress(u, h, 0.0, NU) - 3.0 * NU * u / h).abs() < 1e-15);
        // A fast, deeper layer over a smooth bed follows the log law: the root satisfies
        // U / u* = ln(h / (e z0)) / kappa with z0 = nu / (9 u*).
        let (u, h) = (0.5, 0.02);
        let tau = bed_stress(u, h, 0.0, NU);
        let u_star = tau.sqrt();
        let z0 = NU / (9.0 * u_star);
        let law = u_star / KARMAN * (h / (std::f64::consts::E * z0)).ln();
        assert!((law - u).abs() < 1e-9 * u, "{law} vs {u}");
        assert!(tau > 3.0 * NU * u / h);
        // Rough: z0 = k_s / 30 (+ the viscous part), more stress than smooth.
        assert!(bed_stress(u, h, 1e-3, NU) > tau);
        // A layer thinner than e^2 z0 holds the logarithm at one: u* = kappa U.
        let rough = bed_stress(u, 1e-4, 0.03, NU);
        assert!((rough - (KARMAN * u).powi(2)).abs() < 1e-12, "{rough}");
    }

    #[test]
    fn thinner_and_faster_layers_feel_more_stress() {
        let a = bed_stress(0.3, 0.004, 0.0, NU);
        assert!(bed_stress(0.3, 0.002, 0.0, NU) > a);
        assert!(bed_stress(0.6, 0.004, 0.0, NU) > a);
        // The turbulent drag coefficient tau / U^2 falls slowly as the layer deepens.
        let cf = |h: f64| bed_stress(0.3, h, 0.0, NU) / 0.09;
        assert!(cf(0.1) < cf(0.01) && cf(0.01) < 2.0 * cf(0.1));
    }

    fn hood<'a>(
        position: &'a [Vec2],
        kind: &'a [ParticleKind],
        lists: &'a crate::neighbours::NeighbourLists,
    ) -> Neighbourhood<'a> {
        Neighbourhood {
            position,
            kind,
            lists,
        }
    }

    /// A film `layers` particles thick on a 1:4 incline, moving up it at `speed`.
    fn film_on_incline(l0: f64, layers: usize, speed: f64) -> (MirrorWall, Vec<Vec2>, Vec<Vec2>) {
        let t = Vec2::new(4.0, 1.0).normalize();
        let n = Vec2::new(-t.y, t.x);
        let wall = MirrorWall::fixed(vec![Vec2::zeros(), t * 2.0]);
        let mut position = Vec::new();
        for k in 0..60 {
            for m in 0..layers {
                position.push(t * (0.5 + k as f64 * l0) + n * ((m as f64 + 0.5) * l0));
            }
        }
        let velocity = vec![t * speed; position.len()];
        (wall, position, velocity)
    }

    fn lists_of(position: &[Vec2], l0: f64) -> crate::neighbours::NeighbourLists {
        let mut lists = crate::neighbours::NeighbourLists::new();
        lists.build(position, 3.1 * l0, |_| true).unwrap();
        lists
    }

    /// The wall function of one wall in clean water.
    fn friction(wall: &MirrorWall, roughness: f64, l0: f64, dt: f64) -> BedFriction<'_> {
        BedFriction {
            walls: std::slice::from_ref(wall),
            roughness,
            viscosity: NU,
            particle_size: l0,
            dt,
        }
    }

    /// [`apply`] to every particle, all of them fluid; the number slowed.
    fn apply_to_all(
        friction: &BedFriction,
        position: &[Vec2],
        lists: &crate::neighbours::NeighbourLists,
        velocity: &mut [Vec2],
    ) -> usize {
        let kind = vec![ParticleKind::Fluid; position.len()];
        let fluid: Vec<u32> = (0..position.len() as u32).collect();
        apply(friction, &fluid, hood(position, &kind, lists), velocity)
    }

    #[test]
    fn a_film_on_an_incline_decelerates_at_the_rate_the_model_predicts() {
        for (l0, layers) in [(0.005, 1), (0.0025, 2), (0.002, 3)] {
            let (wall, position, mut velocity) = film_on_incline(l0, layers, 0.4);
            let friction = friction(&wall, 0.0, l0, 1e-6);
            let before = velocity.clone();
            let slowed = apply_to_all(
                &friction,
                &position,
                &lists_of(&position, l0),
                &mut velocity,
            );
            // Only the layer next to the wall is slowed: one particle in `layers`.
            assert_eq!(slowed, 60);
            let depth = layers as f64 * l0;
            let predicted = bed_stress(0.4, depth, 0.0, NU) / l0;
            let t = Vec2::new(4.0, 1.0).normalize();
            // Away from the film's ends (where the column is whole), the first layer
            // decelerates at tau / (rho l0), along the wall, nothing across it.
            for k in 5..55 {
                let i = k * layers;
                let du = (velocity[i] - before[i]) / friction.dt;
                let along = du.dot(&t);
                assert!(
                    (along + predicted).abs() < 1e-6 * predicted,
                    "l0 {l0}: {along} vs {predicted}"
                );
                assert!((du - t * along).norm() < 1e-9 * predicted);
                for m in 1..layers {
                    assert_eq!(velocity[i + m], before[i + m]);
                }
            }
            // The force per unit width on the film, (rho l0^2) du/dt per particle over
            // 60 particles l0 apart, is the stress times the wall length whatever l0.
            let force: f64 = (5..55)
                .map(|k| {
                    (before[k * layers] - velocity[k * layers]).dot(&t) / friction.dt * l0 * l0
                })
                .sum();
            let tau = bed_stress(0.4, depth, 0.0, NU);
            assert!((force - tau * 50.0 * l0).abs() < 1e-6 * force, "{force}");
        }
    }

    #[test]
    fn a_large_stress_slows_a_particle_without_reversing_it() {
        let (wall, position, mut velocity) = film_on_incline(0.005, 1, 2.0);
        let friction = friction(&wall, 0.05, 0.005, 10.0);
        apply_to_all(
            &friction,
            &position,
            &lists_of(&position, 0.005),
            &mut velocity,
        );
        let t = Vec2::new(4.0, 1.0).normalize();
        for u in &velocity {
            let along = u.dot(&t);
            assert!(along > 0.0 && along < 2.0 * 0.01, "{along}");
        }
    }

    #[test]
    fn a_moving_wall_slows_the_flow_relative_to_itself() {
        // A film moving with the wall feels nothing.
        let (mut wall, position, mut velocity) = film_on_incline(0.005, 1, 0.3);
        let t = Vec2::new(4.0, 1.0).normalize();
        wall.velocity[0] = t * 0.3;
        let friction = friction(&wall, 0.0, 0.005, 1e-3);
        let before = velocity.clone();
        let slowed = apply_to_all(
            &friction,
            &position,
            &lists_of(&position, 0.005),
            &mut velocity,
        );
        assert_eq!(slowed, 0);
        assert_eq!(velocity, before);
    }

    #[test]
    fn a_string_of_single_particles_is_a_thin_film_and_feels_its_stress() {
        // Particles 4 l0 apart along the incline: a film l0 / 4 deep, each particle
        // covering 4 l0 of wall.
        let l0 = 0.005;
        let t = Vec2::new(4.0, 1.0).normalize();
        let n = Vec2::new(-t.y, t.x);
        let wall = MirrorWall::fixed(vec![Vec2::zeros(), t * 2.0]);
        let position: Vec<Vec2> = (0..40)
            .map(|k| t * (0.5 + 4.0 * l0 * k as f64) + n * (0.5 * l0))
            .collect();
        let mut velocity = vec![t * 0.8; position.len()];
        let kind = vec![ParticleKind::Fluid; position.len()];
        let mut lists = crate::neighbours::NeighbourLists::new();
        lists.build(&position, 4.5 * l0, |_| true).unwrap();
        let mut column = Vec::new();
        let layer = layer_of(
            10,
            0.5 * l0,
            n,
            hood(&position, &kind, &lists),
            l0,
            &mut column,
        );
        assert!((layer.length - 4.0 * l0).abs() < 1e-12, "{layer:?}");
        assert!((layer.depth - 0.25 * l0).abs() < 1e-12, "{layer:?}");
        let friction = friction(&wall, 0.0, l0, 1e-7);
        apply_to_all(&friction, &position, &lists, &mut velocity);
        let expected = bed_stress(0.8, 0.25 * l0, 0.0, NU) * 4.0 * l0 / (l0 * l0);
        let along = (0.8 - velocity[10].dot(&t)) / friction.dt;
        assert!(
            (along - expected).abs() < 1e-5 * expected,
            "{along} vs {expected}"
        );
    }

    #[test]
    fn a_drop_above_a_gap_does_not_deepen_the_layer() {
        let l0 = 0.005;
        let (_, mut position, _) = film_on_incline(l0, 1, 0.0);
        let t = Vec2::new(4.0, 1.0).normalize();
        let n = Vec2::new(-t.y, t.x);
        // The depth of the 20th particle's layer.
        let depth = |position: &[Vec2]| {
            let kind = vec![ParticleKind::Fluid; position.len()];
            let lists = lists_of(position, l0);
            let mut column = Vec::new();
            layer_of(
                20,
                0.5 * l0,
                n,
                hood(position, &kind, &lists),
                l0,
                &mut column,
            )
            .depth
        };
        // A drop 2.5 l0 above the 20th particle: beyond the gap limit.
        position.push(position[20] + n * (2.5 * l0));
        let h = depth(&position);
        assert!((h - l0).abs() < 1e-12, "{h}");
        // Within the gap limit (1.2 l0 above), it counts.
        let last = position.len() - 1;
        position[last] = position[20] + n * (1.2 * l0);
        let h = depth(&position);
        assert!((h - 2.2 * l0).abs() < 1e-12, "{h}");
    }
}
