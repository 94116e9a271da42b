//! The anti-clustering collision model (Lee et al. 2011; METHOD.md section 3, stage 3).

use crate::neighbours::NeighbourLists;
use crate::params::CollisionModel;
use crate::particles::{ParticleKind, Particles};
use crate::Vec2;
use rayon::prelude::*;

/// For every fluid pair closer than `distance_over_l0 * l0` that is approaching, removes
/// `(1 + e) m_j / (m_i + m_j)` of the approach velocity along the line of centres (equal
/// masses, and a ghost, which mirrors a fluid particle: half; a wall or dummy partner
/// counts as infinitely heavy: all of it), and
/// moves the particle by the velocity change times `dt`. All changes are computed from
/// the velocities before the collision stage, so the result does not depend on the order
/// of the pairs or the number of threads. Returns the number of colliding pairs seen from
/// fluid particles.
pub fn collide(
    model: &CollisionModel,
    l0: f64,
    dt: f64,
    lists: &NeighbourLists,
    particles: &mut Particles,
    scratch: &mut Vec<Vec2>,
) -> usize {
    let Particles {
        position,
        velocity,
        kind,
        ..
    } = particles;
    let limit2 = (model.distance_over_l0 * l0).powi(2);
    let e = model.restitution;
    scratch.clear();
    scratch.resize(position.len(), Vec2::zeros());
    let (pos, vel) = (&*position, &*velocity);
    let kind = &*kind;
    let hits: usize = scratch
        .par_iter_mut()
        .enumerate()
        .filter(|(i, _)| kind[*i] == ParticleKind::Fluid)
        .map(|(i, dv)| {
            let mut hits = 0;
            for &j in lists.of(i) {
                let j = j as usize;
                let r = pos[j] - pos[i];
                let r2 = r.norm_squared();
                if r2 >= limit2 || r2 == 0.0 {
                    continue;
                }
                let unit = r / r2.sqrt();
                let approach = (vel[i] - vel[j]).dot(&unit);
                if approach > 0.0 {
                    // A ghost mirrors a fluid particle of equal mass; its approach speed
                    // towards its own source is twice the normal speed towards the wall,
                    // so half of it is exactly a bounce off the wall.
                    let share = match kind[j] {
                        ParticleKind::Fluid | ParticleKind::Ghost => 0.5,
                        ParticleKind::Wall | ParticleKind::Dummy => 1.0,
                    };
                    *dv -= unit * ((1.0 + e) * share * approach);
                    hits += 1;
                }
            }
            hits
        })
        .sum();
    position
        .par_iter_mut()
        .zip(velocity.par_iter_mut())
        .zip(scratch.par_iter())
        .for_each(|((x, v), dv)| {
            *v += dv;
            *x += dv * dt;
        });
    hits
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn approaching_pair_loses_approach_velocity_and_conserves_momentum() {
        let l0 = 0.01;
        let mut p = Particles::new();
        p.extend(
            ParticleKind::Fluid,
            [Vec2::new(0.0, 0.0), Vec2::new(0.004, 0.0)],
        );
        p.velocity = vec![Vec2::new(1.0, 0.0), Vec2::new(-1.0, 0.0)];
        let mut l = NeighbourLists::new();
        l.build(&p.position, 0.031, |_| true).unwrap();
        let model = CollisionModel {
            distance_over_l0: 0.5,
            restitution: 0.2,
        };
        let hits = collide(&model, l0, 1e-3, &l, &mut p, &mut Vec::new());
        let vel = &p.velocity;
        assert_eq!(hits, 2);
        // Approach speed 2: each removes (1 + 0.2) / 2 * 2 = 1.2, so they separate at 0.2 each.
        assert!((vel[0].x + 0.2).abs() < 1e-12 && (vel[1].x - 0.2).abs() < 1e-12);
        assert!((vel[0] + vel[1]).norm() < 1e-12);
    }

    #[test]
    fn separating_or_distant_pairs_are_left_alone_and_walls_are_heavy() {
        let l0 = 0.01;
        let mut p = Particles::new();
        p.extend(
            ParticleKind::Fluid,
            [Vec2::new(0.0, 0.0), Vec2::new(0.004, 0.0)],
        );
        p.push(ParticleKind::Wall, Vec2::new(0.0, -0.004));
        p.velocity = vec![Vec2::new(-1.0, -1.0), Vec2::new(1.0, 0.0), Vec2::zeros()];
        let mut l = NeighbourLists::new();
        l.build(&p.position, 0.031, |_| true).unwrap();
        let model = CollisionModel {
            distance_over_l0: 0.5,
            restitution: 0.0,
        };
        collide(&model, l0, 1e-3, &l, &mut p, &mut Vec::new());
        let vel = &p.velocity;
        // Particle 0 separates from 1 in x, but hits the wall below: its normal velocity goes.
        assert!(
            (vel[0] - Vec2::new(-1.0, 0.0)).norm() < 1e-12,
            "{:?}",
            vel[0]
        );
        assert_eq!(vel[2], Vec2::zeros());
    }
}
