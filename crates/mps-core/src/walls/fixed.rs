//! Fixed-particle walls (PNU-MPS; the paper's Fig. 2a): a wall layer and dummy layers of
//! lattice particles behind the wall line, at rest or moving with the wall, which take
//! part in the operators as particles (METHOD.md section 5).

use crate::geometry::{bounds, lattice_point, lattice_range, signed_distance};
use crate::Vec2;

/// Particles of a fixed-particle wall (PNU-MPS; the paper's Fig. 2a).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FixedWall {
    /// The wall layer: lattice points behind the wall line closer than `l0` to it.
    pub wall: Vec<Vec2>,
    /// The dummy layers behind it.
    pub dummy: Vec<Vec2>,
}

/// Builds a fixed-particle wall along an open polyline, with the fluid on the left of the
/// direction of travel (so a tank's walls run down the left side, along the bed, and up
/// the right side). Every lattice point on the solid side within `layers * l0` of the line
/// becomes a wall particle (distance below `l0`) or a dummy; a sloped wall becomes the
/// lattice staircase of the paper's Fig. 2a, and corners are filled without gaps or
/// doubled points because all points come from one lattice. Points beyond the open ends
/// of the polyline are left out, so a wall ends at its last vertex.
pub fn fixed_particle_wall(polyline: &[Vec2], l0: f64, layers: usize) -> FixedWall {
    assert!(l0 > 0.0, "particle size must be positive, got {l0}");
    let mut out = FixedWall::default();
    if polyline.len() < 2 {
        return out;
    }
    let reach = layers as f64 * l0;
    let (lo, hi) = bounds(polyline);
    let margin = Vec2::new(reach, reach);
    let (lo, hi) = (lo - margin, hi + margin);
    for j in lattice_range(lo.y, hi.y, l0) {
        for i in lattice_range(lo.x, hi.x, l0) {
            let p = lattice_point(i, j, l0);
            if let Some(d) = signed_distance(polyline, p) {
                // Solid side is negative; a point on the line counts as solid.
                if d <= 0.0 && -d < reach - 1e-9 * l0 {
                    if -d < l0 {
                        out.wall.push(p);
                    } else {
                        out.dummy.push(p);
                    }
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::tests::tank;

    #[test]
    fn tank_wall_has_four_layers_and_filled_corners() {
        let l0 = 0.01;
        let w = fixed_particle_wall(&tank(0.1, 0.05), l0, 4);
        // Bed: 10 + 4 + 4 columns of 4 rows; side walls: 5 rows of 4 on each side; each
        // outer corner loses the 3 points farther than 4 l0 from the corner vertex.
        assert_eq!(w.wall.len() + w.dummy.len(), 18 * 4 + 2 * 5 * 4 - 2 * 3);
        let all: Vec<Vec2> = w.wall.iter().chain(&w.dummy).copied().collect();
        // No duplicates.
        for (a, p) in all.iter().enumerate() {
            for q in &all[a + 1..] {
                assert!((p - q).norm() > 0.5 * l0);
            }
        }
        // The corner behind both walls is there, and the wall layer is the first layer.
        let has = |x: f64, y: f64| all.iter().any(|p| (p - Vec2::new(x, y)).norm() < 1e-9);
        assert!(has(-0.025, -0.025) && has(-0.035, -0.015) && has(0.105, -0.035));
        assert!(!has(-0.035, -0.035));
        assert!(w.wall.iter().all(|p| p.x < 0.0 || p.y < 0.0 || p.x > 0.1));
        assert!(w
            .wall
            .iter()
            .any(|p| (p - Vec2::new(-0.005, -0.005)).norm() < 1e-9));
        assert!(w
            .dummy
            .iter()
            .any(|p| (p - Vec2::new(-0.015, 0.025)).norm() < 1e-9));
        // Nothing above the top of the walls, nothing inside the tank.
        assert!(all.iter().all(|p| p.y < 0.05));
        assert!(all.iter().all(|p| !(p.x > 0.0 && p.x < 0.1 && p.y > 0.0)));
    }

    #[test]
    fn closed_box_wall_has_all_four_corners() {
        let l0 = 0.01;
        let line = [
            Vec2::new(0.0, 0.05),
            Vec2::zeros(),
            Vec2::new(0.05, 0.0),
            Vec2::new(0.05, 0.05),
            Vec2::new(0.0, 0.05),
        ];
        let w = fixed_particle_wall(&line, l0, 4);
        // A ring 4 deep around a 5 x 5 box: 13 x 13 - 5 x 5, less 3 points at each corner.
        assert_eq!(w.wall.len() + w.dummy.len(), 13 * 13 - 25 - 4 * 3);
        assert_eq!(w.wall.len(), 4 * 5 + 4);
    }

    #[test]
    fn slope_wall_is_a_staircase_behind_the_line() {
        let l0 = 0.01;
        // Bed then a 45 degree slope rising to the right.
        let line = [
            Vec2::new(0.0, 0.0),
            Vec2::new(0.1, 0.0),
            Vec2::new(0.2, 0.1),
        ];
        let w = fixed_particle_wall(&line, l0, 4);
        for p in w.wall.iter().chain(&w.dummy) {
            assert!(signed_distance(&line, *p).unwrap() <= 0.0);
        }
        // Every lattice column above the slope's foot has a wall particle within l0 of the line.
        for i in 10..20 {
            let x = (i as f64 + 0.5) * l0;
            assert!(w.wall.iter().any(|p| (p.x - x).abs() < 1e-9), "column {x}");
        }
    }
}
