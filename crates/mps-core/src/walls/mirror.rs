//! Moving-particle (mirror-ghost) walls (the paper's Fig. 2b; METHOD.md section 5).
//!
//! A wall is a polyline with the fluid on its left, moving rigidly with a velocity and an
//! acceleration. Every fluid particle `j` within reach of a segment (its foot point on
//! that segment) gets a ghost mirrored across the segment,
//! `r_g = r_j - 2 ((r_j - x_w) . n) n`, and every fluid particle near a concave corner
//! (one the fluid sees from inside, such as bed and side wall) gets a ghost reflected
//! through the corner point, which fills the wedge behind the corner that neither
//! segment's mirror reaches. A ghost is kept only where it lies behind the wall and the
//! feature that made it (a segment, or a corner) is the ghost's nearest feature of the
//! polyline: the regions of the features do not overlap, so no place behind the wall is
//! covered twice, and across the segments and the corner wedges none is left out.
//!
//! Ghost velocity: normal component `2 V_n - u_n`; tangential `2 V_t - u_t` (no-slip,
//! the paper's choice) or `u_t` (free slip); through a corner `2 V - u`. A no-slip wall
//! gives its ghosts both images: the no-slip one for the viscous term, the free-slip one
//! for every other operator (see [`NoSlipScope`]: the no-slip image is not
//! divergence-free). Ghost pressure:
//! `p_g = p_j + rho (g - a_w) . (r_g - r_j)`, the hydrostatic adjustment. Reflections
//! and point reflections are isometries, which keeps the pressure matrix symmetric.

use crate::geometry::{nearest_feature as nearest, Feature};
use crate::params::NoSlipScope;
use crate::Vec2;
use rayon::prelude::*;

/// A moving-particle wall: a polyline (fluid on the left of the direction of travel)
/// with each segment's current velocity and acceleration, so that a wave paddle can be
/// one segment of a tank whose bed is at rest. Moving walls are positioned by the caller
/// for the end of the step before each step.
#[derive(Clone, Debug, PartialEq)]
pub struct MirrorWall {
    /// Vertices, in metres; a polyline whose last point equals its first is closed.
    pub polyline: Vec<Vec2>,
    /// Velocity of each segment, m/s (one per segment).
    pub velocity: Vec<Vec2>,
    /// Acceleration of each segment, m/s^2 (one per segment).
    pub acceleration: Vec<Vec2>,
}

impl MirrorWall {
    /// A wall at rest.
    pub fn fixed(polyline: Vec<Vec2>) -> MirrorWall {
        let segments = polyline.len().saturating_sub(1);
        MirrorWall {
            polyline,
            velocity: vec![Vec2::zeros(); segments],
            acceleration: vec![Vec2::zeros(); segments],
        }
    }

    /// Velocity and acceleration of a corner between segments `a` and `b`: the vectors
    /// whose components along the two segment normals are those of the two segments
    /// (for a piston over a bed at rest: the piston's velocity).
    pub(crate) fn corner_motion(&self, a: usize, b: usize) -> (Vec2, Vec2) {
        let normal = |k: usize| {
            let d = self.polyline[k + 1] - self.polyline[k];
            Vec2::new(-d.y, d.x).normalize()
        };
        let (n1, n2) = (normal(a), normal(b));
        let m = crate::Mat2::new(n1.x, n1.y, n2.x, n2.y);
        let solve = |v1: Vec2, v2: Vec2| match m.try_inverse() {
            Some(inv) => inv * Vec2::new(v1.dot(&n1), v2.dot(&n2)),
            None => 0.5 * (v1 + v2),
        };
        (
            solve(self.velocity[a], self.velocity[b]),
            solve(self.acceleration[a], self.acceleration[b]),
        )
    }

    /// The unit normal into the fluid (the left of the direction of travel) of segment `k`,
    /// and its velocity.
    pub(crate) fn segment_normal_and_velocity(&self, k: usize) -> (Vec2, Vec2) {
        let ab = self.polyline[k + 1] - self.polyline[k];
        (Vec2::new(-ab.y, ab.x).normalize(), self.velocity[k])
    }

    /// The segments before and after vertex `v` (the last and the first at the joint of a
    /// closed polyline; an open end's one segment twice).
    pub(crate) fn segments_at(&self, v: usize) -> (usize, usize) {
        let segments = self.polyline.len() - 1;
        if v == 0 {
            (segments - 1, 0)
        } else {
            (v - 1, v.min(segments - 1))
        }
    }

    /// Checks that the wall is usable, naming what is wrong.
    pub fn validate(&self) -> Result<(), String> {
        if self.polyline.len() < 2 {
            return Err(format!(
                "a wall needs at least 2 vertices, got {}",
                self.polyline.len()
            ));
        }
        for (k, p) in self.polyline.iter().enumerate() {
            if !(p.x.is_finite() && p.y.is_finite()) {
                return Err(format!("wall vertex {k} is not finite: {p:?}"));
            }
        }
        for k in 0..self.polyline.len() - 1 {
            if (self.polyline[k + 1] - self.polyline[k]).norm() == 0.0 {
                return Err(format!("wall segment {k} has zero length"));
            }
        }
        let segments = self.polyline.len() - 1;
        if self.velocity.len() != segments || self.acceleration.len() != segments {
            return Err(format!(
                "a wall of {segments} segments has {} velocities and {} accelerations",
                self.velocity.len(),
                self.acceleration.len()
            ));
        }
        Ok(())
    }
}

/// Ghost particles of one stage, in the order they were made (wall by wall, fluid
/// particle by particle), so the set is deterministic.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Ghosts {
    /// Positions.
    pub position: Vec<Vec2>,
    /// Velocities (already reflected) that the operators see: the free-slip image, or
    /// the no-slip one with [`NoSlipScope::AllOperators`].
    pub velocity: Vec<Vec2>,
    /// Velocities the viscous term sees: the no-slip image on a no-slip wall.
    pub viscous_velocity: Vec<Vec2>,
    /// Index of the fluid particle each ghost mirrors.
    pub source: Vec<u32>,
    /// `p_g - p_source`, the hydrostatic adjustment, Pa.
    pub pressure_offset: Vec<f64>,
}

impl Ghosts {
    /// Number of ghosts.
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// Moves the ghosts of `other` to the end of these.
    fn append(&mut self, mut other: Ghosts) {
        self.position.append(&mut other.position);
        self.velocity.append(&mut other.velocity);
        self.viscous_velocity.append(&mut other.viscous_velocity);
        self.source.append(&mut other.source);
        self.pressure_offset.append(&mut other.pressure_offset);
    }

    fn clear(&mut self) {
        self.position.clear();
        self.velocity.clear();
        self.viscous_velocity.clear();
        self.source.clear();
        self.pressure_offset.clear();
    }
}

/// Whether the polyline turns left at interior vertex `v` (a concave corner seen from
/// the fluid, which is on the left).
fn concave(polyline: &[Vec2], v: usize, closed: bool) -> bool {
    let n = polyline.len();
    let (prev, next) = match v {
        0 if closed => (polyline[n - 2], polyline[1]),
        0 => return false,
        v if v == n - 1 => return false,
        v => (polyline[v - 1], polyline[v + 1]),
    };
    let (d1, d2) = (polyline[v] - prev, next - polyline[v]);
    d1.x * d2.y - d1.y * d2.x > 0.0
}

/// Fluid particles per parallel task of [`make_ghosts`] and [`keep_off_walls`].
const BLOCK: usize = 512;

/// How [`make_ghosts`] mirrors the fluid: within `reach` of the walls (the largest
/// interaction radius), with the hydrostatic adjustment of `gravity` and `density`, and
/// the image velocity that the wall model asks for (`no_slip`, in the operators of
/// `scope`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GhostRule {
    /// How far from a wall a fluid particle is mirrored, m.
    pub reach: f64,
    /// Gravity, m/s^2 (the ghosts' hydrostatic pressure offset).
    pub gravity: Vec2,
    /// Fluid density, kg/m^3.
    pub density: f64,
    /// Whether the viscous term sees the no-slip image (else the free-slip one).
    pub no_slip: bool,
    /// Which operators see the no-slip image when `no_slip` is set.
    pub scope: NoSlipScope,
}

impl GhostRule {
    /// Whether every operator, not only the viscous term, sees the no-slip image.
    fn no_slip_everywhere(&self) -> bool {
        self.no_slip && self.scope == NoSlipScope::AllOperators
    }
}

/// Makes the ghosts of `fluid` particles (given by index into `position` and `velocity`)
/// as `rule` says.
/// Blocks of particles run in parallel and are joined in order: the ghosts come wall by
/// wall, particle by particle, whatever the threads.
pub fn make_ghosts(
    walls: &[MirrorWall],
    fluid: &[u32],
    position: &[Vec2],
    velocity: &[Vec2],
    rule: &GhostRule,
    out: &mut Ghosts,
) {
    let GhostRule {
        gravity, density, ..
    } = *rule;
    let images = Images {
        reach: rule.reach,
        no_slip: rule.no_slip,
        everywhere: rule.no_slip_everywhere(),
    };
    out.clear();
    for wall in walls {
        let block = |particles: &[u32], out: &mut Ghosts| {
            for &j in particles {
                let (r, u) = (position[j as usize], velocity[j as usize]);
                let mut push = |g: Vec2, ug: Vec2, viscous: Vec2, accel: Vec2| {
                    out.position.push(g);
                    out.velocity.push(ug);
                    out.viscous_velocity.push(viscous);
                    out.source.push(j);
                    out.pressure_offset
                        .push((density * (gravity - accel)).dot(&(g - r)));
                };
                ghosts_of(wall, r, u, images, &mut push);
            }
        };
        if fluid.len() <= BLOCK {
            block(fluid, out);
            continue;
        }
        let parts: Vec<Ghosts> = fluid
            .par_chunks(BLOCK)
            .map(|particles| {
                let mut part = Ghosts::default();
                block(particles, &mut part);
                part
            })
            .collect();
        for part in parts {
            out.append(part);
        }
    }
}

/// What [`ghosts_of`] needs of a [`GhostRule`], decided once per call of [`make_ghosts`]:
/// the reach, and which image the viscous term and the other operators see.
#[derive(Clone, Copy)]
struct Images {
    reach: f64,
    no_slip: bool,
    everywhere: bool,
}

/// The ghosts of one fluid particle at `r` with velocity `u` across `wall`, each given to
/// `push(position, velocity, viscous velocity, wall acceleration)`: segments first, then
/// concave corners.
fn ghosts_of(
    wall: &MirrorWall,
    r: Vec2,
    u: Vec2,
    images: Images,
    push: &mut impl FnMut(Vec2, Vec2, Vec2, Vec2),
) {
    let Images {
        reach,
        no_slip,
        everywhere,
    } = images;
    let line = &wall.polyline;
    let closed = line.len() > 3 && line[0] == line[line.len() - 1];
    let segments = line.len() - 1;
    for k in 0..segments {
        let (a, b) = (line[k], line[k + 1]);
        let ab = b - a;
        let t = (r - a).dot(&ab) / ab.norm_squared();
        if !(0.0..=1.0).contains(&t) {
            continue;
        }
        let n = Vec2::new(-ab.y, ab.x).normalize();
        let d = (r - a).dot(&n);
        if !(d > 0.0 && d < reach) {
            continue;
        }
        let g = r - n * (2.0 * d);
        if !matches!(nearest(line, g), Some((Feature::Segment(s), sd)) if s == k && sd < 0.0) {
            continue;
        }
        let vw = wall.velocity[k];
        let (un, vn) = (n * u.dot(&n), n * vw.dot(&n));
        let (ut, vt) = (u - un, vw - vn);
        let normal = vn * 2.0 - un;
        let (slip, stick) = (normal + ut, normal + vt * 2.0 - ut);
        let viscous = if no_slip { stick } else { slip };
        let seen = if everywhere { stick } else { slip };
        push(g, seen, viscous, wall.acceleration[k]);
    }
    for v in 0..line.len() {
        if (closed && v == line.len() - 1) || !concave(line, v, closed) {
            continue;
        }
        let c = line[v];
        if (r - c).norm() >= reach {
            continue;
        }
        let g = c * 2.0 - r;
        if matches!(nearest(line, g), Some((Feature::Vertex(w), sd)) if w == v && sd < 0.0) {
            let (before, after) = if v == 0 {
                (segments - 1, 0)
            } else {
                (v - 1, v)
            };
            let (vc, ac) = wall.corner_motion(before, after);
            push(g, vc * 2.0 - u, vc * 2.0 - u, ac);
        }
    }
}

/// The last-resort guard against wall penetration in thin run-up sheets (METHOD.md
/// section 10): a fluid particle closer to a moving-particle wall than `min_distance`
/// (or behind it, within `reach`) is put back at `min_distance` along the wall normal,
/// and its velocity towards the wall, relative to the wall, is removed. Mirror ghosts
/// push back only through pressure, which a particle at the tip of a sheet, with p = 0
/// on both sides, does not feel. Returns the number of particles moved.
pub fn keep_off_walls(
    walls: &[MirrorWall],
    fluid: &[u32],
    position: &mut [Vec2],
    velocity: &mut [Vec2],
    min_distance: f64,
    reach: f64,
) -> usize {
    // A particle's correction depends on no other's: each is taken through the walls in
    // turn, blocks of particles in parallel where `fluid` is ascending (then the blocks own
    // disjoint ranges of the arrays).
    let one = |r: &mut Vec2, u: &mut Vec2| {
        walls
            .iter()
            .filter(|wall| put_back(wall, r, u, min_distance, reach))
            .count()
    };
    let ascending = fluid.windows(2).all(|w| w[0] < w[1]);
    if fluid.len() <= BLOCK || !ascending {
        return fluid
            .iter()
            .map(|&j| {
                let j = j as usize;
                one(&mut position[j], &mut velocity[j])
            })
            .sum();
    }
    let mut pieces = Vec::with_capacity(fluid.len().div_ceil(BLOCK));
    let (mut position, mut velocity, mut first) = (position, velocity, 0usize);
    for particles in fluid.chunks(BLOCK) {
        let end = *particles.last().expect("chunks are not empty") as usize + 1;
        let (p, rest_p) = std::mem::take(&mut position).split_at_mut(end - first);
        let (v, rest_v) = std::mem::take(&mut velocity).split_at_mut(end - first);
        pieces.push((particles, first, p, v));
        (position, velocity, first) = (rest_p, rest_v, end);
    }
    pieces
        .into_par_iter()
        .map(|(particles, first, p, v)| {
            particles
                .iter()
                .map(|&j| {
                    let k = j as usize - first;
                    one(&mut p[k], &mut v[k])
                })
                .sum::<usize>()
        })
        .sum()
}

/// [`keep_off_walls`] for one particle and one wall: whether it was put back.
fn put_back(wall: &MirrorWall, r: &mut Vec2, u: &mut Vec2, min_distance: f64, reach: f64) -> bool {
    let line = &wall.polyline;
    let Some((feature, d)) = nearest(line, *r) else {
        return false;
    };
    if d >= min_distance || d <= -reach {
        return false;
    }
    let (normal, v_wall) = match feature {
        Feature::Segment(k) => wall.segment_normal_and_velocity(k),
        Feature::Vertex(v) => {
            let (a, b) = wall.segments_at(v);
            let n = |k: usize| {
                let ab = line[k + 1] - line[k];
                Vec2::new(-ab.y, ab.x).normalize()
            };
            ((n(a) + n(b)).normalize(), wall.corner_motion(a, b).0)
        }
    };
    *r += normal * (min_distance - d);
    let approach = (*u - v_wall).dot(&normal);
    if approach < 0.0 {
        *u -= normal * approach;
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The ghost rule of water (1000 kg/m^3) at `reach`, under `gravity`.
    fn rule(reach: f64, gravity: Vec2, no_slip: bool, scope: NoSlipScope) -> GhostRule {
        GhostRule {
            reach,
            gravity,
            density: 1000.0,
            no_slip,
            scope,
        }
    }

    fn tank() -> MirrorWall {
        MirrorWall::fixed(vec![
            Vec2::new(0.0, 1.0),
            Vec2::zeros(),
            Vec2::new(1.0, 0.0),
            Vec2::new(1.0, 1.0),
        ])
    }

    fn lattice(l0: f64, w: f64, h: f64) -> Vec<Vec2> {
        let mut v = Vec::new();
        let (nx, ny) = ((w / l0).round() as i64, (h / l0).round() as i64);
        for j in 0..ny {
            for i in 0..nx {
                v.push(Vec2::new((i as f64 + 0.5) * l0, (j as f64 + 0.5) * l0));
            }
        }
        v
    }

    /// Ghosts and put-backs of a lattice large enough for several parallel blocks, with
    /// every other particle fluid and the lattice shifted half a spacing into the walls:
    /// the same on 1 and 2 threads, and (put-backs) the same as one particle at a time.
    #[test]
    fn ghosts_and_put_backs_do_not_depend_on_the_threads() {
        let l0 = 0.01;
        let shift = Vec2::new(-0.5 * l0, -0.5 * l0);
        let pos: Vec<Vec2> = lattice(l0, 1.0, 0.5).iter().map(|p| p + shift).collect();
        let fluid: Vec<u32> = (0..pos.len() as u32).step_by(2).collect();
        assert!(fluid.len() > 4 * BLOCK);
        let vel: Vec<Vec2> = (0..pos.len())
            .map(|i| Vec2::new((i % 7) as f64 * 0.1 - 0.3, (i % 5) as f64 * 0.1 - 0.2))
            .collect();
        let run = |threads: usize| {
            let pool = crate::test_pool(threads);
            pool.install(|| {
                let mut g = Ghosts::default();
                make_ghosts(
                    &[tank()],
                    &fluid,
                    &pos,
                    &vel,
                    &rule(0.031, Vec2::new(0.0, -9.81), true, NoSlipScope::Viscous),
                    &mut g,
                );
                let (mut p, mut v) = (pos.clone(), vel.clone());
                let moved = keep_off_walls(&[tank()], &fluid, &mut p, &mut v, 0.0025, 0.031);
                (g, p, v, moved)
            })
        };
        let (one, two) = (run(1), run(2));
        assert!(
            one.0.len() > 200 && one.3 > 50,
            "walls reached: {} {}",
            one.0.len(),
            one.3
        );
        assert_eq!(one, two);
        // Descending indices take the one-at-a-time path.
        let (mut p, mut v) = (pos.clone(), vel.clone());
        let reversed: Vec<u32> = fluid.iter().rev().copied().collect();
        let moved = keep_off_walls(&[tank()], &reversed, &mut p, &mut v, 0.0025, 0.031);
        assert_eq!((p, v, moved), (one.1, one.2, one.3));
    }

    #[test]
    fn ghosts_of_a_lattice_in_a_tank_continue_the_lattice_without_gaps_or_doubles() {
        let l0 = 0.1;
        let pos = lattice(l0, 1.0, 0.5);
        let fluid: Vec<u32> = (0..pos.len() as u32).collect();
        let vel = vec![Vec2::new(0.3, -0.2); pos.len()];
        let mut g = Ghosts::default();
        make_ghosts(
            &[tank()],
            &fluid,
            &pos,
            &vel,
            &rule(0.31, Vec2::new(0.0, -9.81), true, NoSlipScope::Viscous),
            &mut g,
        );
        // Every lattice point behind the walls within 0.31 of the fluid below y = 0.5,
        // exactly once: 3 rows under the bed (10 + 3 + 3 wide) and 3 columns on each side.
        for p in &g.position {
            let snapped = Vec2::new(
                ((p.x / l0) - 0.5).round() + 0.5,
                ((p.y / l0) - 0.5).round() + 0.5,
            ) * l0;
            assert!((p - snapped).norm() < 1e-12, "ghost off the lattice: {p:?}");
        }
        for (a, p) in g.position.iter().enumerate() {
            for q in &g.position[a + 1..] {
                assert!((p - q).norm() > 1e-9, "doubled ghost at {p:?}");
            }
        }
        let has = |x: f64, y: f64| {
            g.position
                .iter()
                .any(|p| (p - Vec2::new(x, y)).norm() < 1e-9)
        };
        assert!(
            has(-0.05, -0.05)
                && has(-0.15, -0.15)
                && has(1.05, -0.15)
                && has(0.55, -0.25)
                && has(-0.15, 0.45)
        );
        assert!(!has(-0.35, 0.05) && !has(0.55, -0.35) && !has(-0.25, -0.25));
        // Velocities below the bed: the viscous term sees the no-slip reflection, every
        // other operator the free-slip one (NoSlipScope::Viscous); in the corner both see
        // the point reflection.
        let k = g
            .position
            .iter()
            .position(|p| (p - Vec2::new(0.55, -0.05)).norm() < 1e-9)
            .unwrap();
        assert!((g.viscous_velocity[k] - Vec2::new(-0.3, 0.2)).norm() < 1e-12);
        assert!((g.velocity[k] - Vec2::new(0.3, 0.2)).norm() < 1e-12);
        // Hydrostatic adjustment: a ghost 0.1 below its source carries rho g 0.1 more.
        assert!((g.pressure_offset[k] - 1000.0 * 9.81 * 0.1).abs() < 1e-9);
        let c = g
            .position
            .iter()
            .position(|p| (p - Vec2::new(-0.05, -0.05)).norm() < 1e-9)
            .unwrap();
        assert!((g.velocity[c] - Vec2::new(-0.3, 0.2)).norm() < 1e-12);
        assert!((g.viscous_velocity[c] - Vec2::new(-0.3, 0.2)).norm() < 1e-12);
    }

    #[test]
    fn no_slip_in_every_operator_reverses_the_tangential_velocity_seen() {
        let pos = vec![Vec2::new(0.5, 0.05)];
        let mut g = Ghosts::default();
        make_ghosts(
            &[tank()],
            &[0],
            &pos,
            &[Vec2::new(0.3, -0.2)],
            &rule(0.31, Vec2::zeros(), true, NoSlipScope::AllOperators),
            &mut g,
        );
        assert_eq!(g.len(), 1);
        assert!((g.velocity[0] - Vec2::new(-0.3, 0.2)).norm() < 1e-12);
        assert_eq!(g.velocity, g.viscous_velocity);
    }

    #[test]
    fn a_piston_corner_moves_with_the_piston() {
        // Piston (segment 0) moving right over a bed at rest (segment 1).
        let mut wall = MirrorWall::fixed(vec![
            Vec2::new(0.0, 1.0),
            Vec2::zeros(),
            Vec2::new(2.0, 0.0),
        ]);
        wall.velocity[0] = Vec2::new(0.4, 0.0);
        wall.acceleration[0] = Vec2::new(1.0, 0.0);
        wall.validate().unwrap();
        let (v, a) = wall.corner_motion(0, 1);
        assert!(
            (v - Vec2::new(0.4, 0.0)).norm() < 1e-12 && (a - Vec2::new(1.0, 0.0)).norm() < 1e-12
        );
        let pos = vec![Vec2::new(0.05, 0.05)];
        let mut g = Ghosts::default();
        make_ghosts(
            &[wall.clone()],
            &[0],
            &pos,
            &[Vec2::new(0.1, 0.0)],
            &rule(0.31, Vec2::new(0.0, -9.81), true, NoSlipScope::Viscous),
            &mut g,
        );
        // Mirror in the piston, mirror in the bed, and the corner's point reflection.
        assert_eq!(g.len(), 3);
        let c = g
            .position
            .iter()
            .position(|p| (p - Vec2::new(-0.05, -0.05)).norm() < 1e-12)
            .unwrap();
        assert!((g.velocity[c] - Vec2::new(0.7, 0.0)).norm() < 1e-12);
        wall.velocity.pop();
        assert!(wall.validate().unwrap_err().contains("velocities"));
    }

    #[test]
    fn particles_at_or_behind_a_wall_are_put_back_and_stopped() {
        // Going up x = 1, the fluid (on the left) is at x < 1.
        let wall = MirrorWall::fixed(vec![Vec2::new(1.0, 0.0), Vec2::new(1.0, 1.0)]);
        let mut pos = vec![
            Vec2::new(1.001, 0.5),
            Vec2::new(0.999, 0.5),
            Vec2::new(0.9, 0.5),
        ];
        let mut vel = vec![
            Vec2::new(0.3, 0.1),
            Vec2::new(-0.2, 0.1),
            Vec2::new(0.5, 0.0),
        ];
        let n = keep_off_walls(&[wall], &[0, 1, 2], &mut pos, &mut vel, 0.0025, 0.031);
        assert_eq!(n, 2);
        assert!(
            (pos[0] - Vec2::new(0.9975, 0.5)).norm() < 1e-12
                && (pos[1] - Vec2::new(0.9975, 0.5)).norm() < 1e-12
        );
        assert!(
            (vel[0] - Vec2::new(0.0, 0.1)).norm() < 1e-12,
            "{:?}",
            vel[0]
        );
        // Moving away from the wall already: left alone.
        assert!((vel[1] - Vec2::new(-0.2, 0.1)).norm() < 1e-12);
        assert_eq!(pos[2], Vec2::new(0.9, 0.5));
    }

    #[test]
    fn free_slip_keeps_the_tangential_velocity() {
        let pos = vec![Vec2::new(0.5, 0.05)];
        let mut g = Ghosts::default();
        make_ghosts(
            &[tank()],
            &[0],
            &pos,
            &[Vec2::new(0.3, -0.2)],
            &rule(0.31, Vec2::zeros(), false, NoSlipScope::Viscous),
            &mut g,
        );
        assert_eq!(g.len(), 1);
        assert!((g.velocity[0] - Vec2::new(0.3, 0.2)).norm() < 1e-12);
        assert_eq!(g.velocity, g.viscous_velocity);
    }

    #[test]
    fn a_moving_wall_reflects_relative_velocity_and_loads_the_ghost_pressure() {
        let mut wall = MirrorWall::fixed(vec![Vec2::new(0.0, 1.0), Vec2::new(0.0, 0.0)]);
        wall.velocity = vec![Vec2::new(0.5, 0.0)];
        wall.acceleration = vec![Vec2::new(2.0, 0.0)];
        let pos = vec![Vec2::new(0.1, 0.5)];
        let mut g = Ghosts::default();
        make_ghosts(
            &[wall],
            &[0],
            &pos,
            &[Vec2::new(0.0, 0.0)],
            &rule(0.31, Vec2::new(0.0, -9.81), true, NoSlipScope::Viscous),
            &mut g,
        );
        assert_eq!(g.len(), 1);
        // Normal: 2 V_n - u_n = 1.0; the ghost sits at x = -0.1.
        assert!((g.velocity[0] - Vec2::new(1.0, 0.0)).norm() < 1e-12);
        // rho (g - a) . (r_g - r_j) = 1000 * (-2) * (-0.2) = 400 Pa.
        assert!((g.pressure_offset[0] - 400.0).abs() < 1e-9);
    }

    #[test]
    fn slope_corners_neither_double_nor_leave_out_the_wall_band() {
        // Bed, 45-degree slope (concave at its foot), then a flat crest (convex).
        let line = vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(1.5, 0.5),
            Vec2::new(2.5, 0.5),
        ];
        let wall = MirrorWall::fixed(line.clone());
        let l0 = 0.05;
        let mut pos = Vec::new();
        for j in 0..30 {
            for i in 0..50 {
                let p = Vec2::new((i as f64 + 0.5) * l0, (j as f64 + 0.5) * l0);
                if matches!(nearest(&line, p), Some((_, d)) if d > 0.0) {
                    pos.push(p);
                }
            }
        }
        let fluid: Vec<u32> = (0..pos.len() as u32).collect();
        let vel = vec![Vec2::zeros(); pos.len()];
        let mut g = Ghosts::default();
        make_ghosts(
            &[wall],
            &fluid,
            &pos,
            &vel,
            &rule(3.1 * l0, Vec2::zeros(), true, NoSlipScope::Viscous),
            &mut g,
        );
        // No two ghosts closer than a third of a spacing (no doubled layer), all behind the wall.
        for (a, p) in g.position.iter().enumerate() {
            assert!(nearest(&line, *p).unwrap().1 < 0.0);
            for q in &g.position[a + 1..] {
                assert!((p - q).norm() > l0 / 3.0, "ghosts crowd at {p:?} and {q:?}");
            }
        }
        // The band behind the wall is covered: every point 0.4 l0 behind the line, along its
        // whole length, has a ghost within one spacing.
        let mut s = 0.02;
        while s < 2.48 {
            let (p, n) = if s < 1.0 {
                (Vec2::new(s, 0.0), Vec2::new(0.0, 1.0))
            } else if s < 1.5 {
                (Vec2::new(s, s - 1.0), Vec2::new(-1.0, 1.0).normalize())
            } else {
                (Vec2::new(s, 0.5), Vec2::new(0.0, 1.0))
            };
            let probe = p - n * (0.4 * l0);
            let d = g
                .position
                .iter()
                .map(|q| (q - probe).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(
                d < l0,
                "gap behind the wall near {probe:?}: nearest ghost {d}"
            );
            s += 0.01;
        }
    }
}
