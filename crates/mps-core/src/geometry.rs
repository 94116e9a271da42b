//! Initial particle arrangements: a square lattice filling fluid regions, and
//! fixed-particle walls (a wall layer plus dummy layers) along polylines.
//!
//! All arrangements share one lattice, the points `((i + 1/2) l0, (j + 1/2) l0)`, so fluid
//! and walls built separately neither overlap nor leave gaps: a wall along `x = 0` puts its
//! first layer at `x = -l0/2`, one spacing from the first fluid column at `x = +l0/2`.

use crate::Vec2;

/// Lattice points `((i + 1/2) l0, (j + 1/2) l0)` inside a closed polygon (crossing-number
/// test; the last vertex connects to the first). Points come row by row from the bottom,
/// left to right in each row, so the order is deterministic.
pub fn fill_polygon(polygon: &[Vec2], l0: f64) -> Vec<Vec2> {
    assert!(l0 > 0.0, "particle size must be positive, got {l0}");
    if polygon.len() < 3 {
        return Vec::new();
    }
    let (lo, hi) = bounds(polygon);
    let mut points = Vec::new();
    for j in lattice_range(lo.y, hi.y, l0) {
        for i in lattice_range(lo.x, hi.x, l0) {
            let p = lattice_point(i, j, l0);
            if contains(polygon, p) {
                points.push(p);
            }
        }
    }
    points
}

/// The arrangement of a fluid region's initial particles, one per `l0^2` in either.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Lattice {
    /// The square lattice `((i + 1/2) l0, (j + 1/2) l0)` (the paper's).
    #[default]
    Square,
    /// A hexagonal (triangular) lattice of the same particles per area: spacing
    /// `a = l0 sqrt(2 / sqrt 3)` (1.0746 l0) along rows `a sqrt(3) / 2` (0.9306 l0) apart,
    /// every other row shifted by `a / 2`; the lowest row at `l0 / 2`, as the square
    /// lattice's. The packing MPS water rearranges into (docs/recommended-model.md).
    Hexagonal,
}

/// Points of `lattice` inside a polygon ([`fill_polygon`] for the square lattice).
pub fn fill_polygon_on(polygon: &[Vec2], l0: f64, lattice: Lattice) -> Vec<Vec2> {
    match lattice {
        Lattice::Square => fill_polygon(polygon, l0),
        Lattice::Hexagonal => {
            assert!(l0 > 0.0, "particle size must be positive, got {l0}");
            if polygon.len() < 3 {
                return Vec::new();
            }
            let (lo, hi) = bounds(polygon);
            let (a, h) = hexagonal_spacing(l0);
            let mut points = Vec::new();
            // One lattice for the whole plane (anchored at the square lattice's first point,
            // (l0/2, l0/2)), so that regions share it.
            let rows =
                ((lo.y - 0.5 * l0) / h).floor() as i64..=((hi.y - 0.5 * l0) / h).ceil() as i64;
            for j in rows {
                for i in ((lo.x - 0.5 * l0) / a).floor() as i64 - 1
                    ..=((hi.x - 0.5 * l0) / a).ceil() as i64 + 1
                {
                    let p = hexagonal_point(i, j, l0);
                    if contains(polygon, p) {
                        points.push(p);
                    }
                }
            }
            points
        }
    }
}

/// The hexagonal lattice's spacing along a row and between rows, for one particle per
/// `l0^2`.
pub fn hexagonal_spacing(l0: f64) -> (f64, f64) {
    let a = l0 * (2.0 / 3f64.sqrt()).sqrt();
    (a, 0.5 * 3f64.sqrt() * a)
}

/// Point `(i, j)` of the hexagonal lattice: row `j` at `l0/2 + j h`, shifted by `a/2` when
/// `j` is odd.
pub fn hexagonal_point(i: i64, j: i64, l0: f64) -> Vec2 {
    let (a, h) = hexagonal_spacing(l0);
    let shift = if j.rem_euclid(2) == 1 { 0.5 * a } else { 0.0 };
    Vec2::new(0.5 * l0 + shift + i as f64 * a, 0.5 * l0 + j as f64 * h)
}

/// The lattice site `(i, j)` of a point of `lattice` (which fill regions share: two
/// regions holding the same site overlap).
pub fn lattice_site(p: Vec2, l0: f64, lattice: Lattice) -> (i64, i64) {
    match lattice {
        Lattice::Square => ((p.x / l0).floor() as i64, (p.y / l0).floor() as i64),
        Lattice::Hexagonal => {
            let (a, h) = hexagonal_spacing(l0);
            let j = ((p.y - 0.5 * l0) / h).round() as i64;
            let shift = if j.rem_euclid(2) == 1 { 0.5 * a } else { 0.0 };
            (((p.x - 0.5 * l0 - shift) / a).round() as i64, j)
        }
    }
}

/// Points of `lattice` inside the axis-aligned rectangle `[min, max]`.
pub fn fill_rectangle_on(min: Vec2, max: Vec2, l0: f64, lattice: Lattice) -> Vec<Vec2> {
    fill_polygon_on(
        &[min, Vec2::new(max.x, min.y), max, Vec2::new(min.x, max.y)],
        l0,
        lattice,
    )
}

/// Lattice points inside the axis-aligned rectangle `[min, max]`.
pub fn fill_rectangle(min: Vec2, max: Vec2, l0: f64) -> Vec<Vec2> {
    fill_polygon(
        &[min, Vec2::new(max.x, min.y), max, Vec2::new(min.x, max.y)],
        l0,
    )
}

/// Signed distance from `p` to an open polyline: positive on the left of the direction of
/// travel (the fluid side), negative on the right. At an interior vertex the side is
/// taken from the sum of the two adjacent left normals (the pseudo-normal, exact in 2D).
/// `None` when the nearest point is an end of the polyline and `p` lies beyond that end.
/// A polyline whose last point equals its first is closed: its joint is an interior vertex.
pub fn signed_distance(polyline: &[Vec2], p: Vec2) -> Option<f64> {
    nearest_feature(polyline, p).map(|(_, d)| d)
}

/// The nearest feature of a polyline to a point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Feature {
    /// Inside segment `k`.
    Segment(usize),
    /// Vertex `k`.
    Vertex(usize),
}

/// Nearest feature and signed distance (positive on the fluid side, the left of the
/// direction of travel); `None` beyond an open end. At an interior vertex the side comes
/// from the sum of the two adjacent left normals (the pseudo-normal, exact in 2D); a
/// polyline whose last point equals its first is closed and has no ends.
pub(crate) fn nearest_feature(polyline: &[Vec2], p: Vec2) -> Option<(Feature, f64)> {
    let last = polyline.len() - 2;
    let closed = polyline.len() > 3 && polyline[0] == polyline[last + 1];
    let mut best = (f64::INFINITY, 0usize, 0.0f64);
    for k in 0..=last {
        let (a, b) = (polyline[k], polyline[k + 1]);
        let ab = b - a;
        let t = (p - a).dot(&ab) / ab.norm_squared();
        let d2 = (p - (a + ab * t.clamp(0.0, 1.0))).norm_squared();
        if d2 < best.0 - 1e-24 {
            best = (d2, k, t);
        }
    }
    let (d2, k, t) = best;
    let left = |k: usize| {
        let ab = polyline[k + 1] - polyline[k];
        Vec2::new(-ab.y, ab.x).normalize()
    };
    let wrap = |v: usize| if closed && v == last + 1 { 0 } else { v };
    let (feature, foot, normal) = if (0.0..=1.0).contains(&t) {
        (
            Feature::Segment(k),
            polyline[k] + (polyline[k + 1] - polyline[k]) * t,
            left(k),
        )
    } else {
        let v = if t < 0.0 { k } else { k + 1 };
        let v = wrap(v);
        let (before, after) = match (v, closed) {
            (0, false) => return None,
            (0, true) => (last, 0),
            (v, _) if v == last + 1 => return None,
            (v, _) => (v - 1, v),
        };
        (Feature::Vertex(v), polyline[v], left(before) + left(after))
    };
    let side = (p - foot).dot(&normal);
    Some((feature, if side < 0.0 { -d2.sqrt() } else { d2.sqrt() }))
}

/// Whether `p` is inside the closed polygon (crossing-number test).
pub fn contains(polygon: &[Vec2], p: Vec2) -> bool {
    let mut inside = false;
    let n = polygon.len();
    let mut j = n - 1;
    for i in 0..n {
        let (a, b) = (polygon[i], polygon[j]);
        if (a.y > p.y) != (b.y > p.y) {
            let x = a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x);
            if p.x < x {
                inside = !inside;
            }
        }
        j = i;
    }
    inside
}

/// Lower and upper corners of the points' bounding box (infinite corners for no points).
pub fn bounds(points: &[Vec2]) -> (Vec2, Vec2) {
    let mut lo = Vec2::repeat(f64::INFINITY);
    let mut hi = Vec2::repeat(f64::NEG_INFINITY);
    for p in points {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    (lo, hi)
}

pub(crate) fn lattice_range(lo: f64, hi: f64, l0: f64) -> std::ops::RangeInclusive<i64> {
    ((lo / l0 - 0.5).floor() as i64)..=((hi / l0 - 0.5).ceil() as i64)
}

pub(crate) fn lattice_point(i: i64, j: i64, l0: f64) -> Vec2 {
    Vec2::new((i as f64 + 0.5) * l0, (j as f64 + 0.5) * l0)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A tank's wall line: down the left side, along the bed, up the right side.
    pub(crate) fn tank(width: f64, height: f64) -> Vec<Vec2> {
        vec![
            Vec2::new(0.0, height),
            Vec2::new(0.0, 0.0),
            Vec2::new(width, 0.0),
            Vec2::new(width, height),
        ]
    }

    #[test]
    fn rectangle_fill_counts_the_lattice() {
        let pts = fill_rectangle(Vec2::new(0.0, 0.0), Vec2::new(0.4, 0.4), 0.01);
        assert_eq!(pts.len(), 1600);
        assert!((pts[0] - Vec2::new(0.005, 0.005)).norm() < 1e-12);
    }

    #[test]
    fn triangle_fill_keeps_points_inside() {
        let tri = [
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(0.0, 1.0),
        ];
        let pts = fill_polygon(&tri, 0.1);
        // Points (i + 1/2, j + 1/2) / 10 with i + j + 1 < 10: 45 of them.
        assert_eq!(pts.len(), 45);
        assert!(pts.iter().all(|p| p.x + p.y < 1.0));
    }

    #[test]
    fn signed_distance_sides_and_ends() {
        let line = tank(1.0, 1.0);
        assert!((signed_distance(&line, Vec2::new(0.5, 0.2)).unwrap() - 0.2).abs() < 1e-12);
        assert!((signed_distance(&line, Vec2::new(0.5, -0.2)).unwrap() + 0.2).abs() < 1e-12);
        let corner = signed_distance(&line, Vec2::new(-0.3, -0.4)).unwrap();
        assert!((corner + 0.5).abs() < 1e-12);
        assert!(signed_distance(&line, Vec2::new(-0.1, 1.2)).is_none());
    }

    #[test]
    fn the_hexagonal_fill_has_the_square_fills_particles_per_area() {
        let l0 = 0.01;
        let (lo, hi) = (Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.5));
        let square = fill_rectangle_on(lo, hi, l0, Lattice::Square);
        let hex = fill_rectangle_on(lo, hi, l0, Lattice::Hexagonal);
        assert_eq!(square.len(), 5000);
        // Within the boundary rows' and columns' share (about a row and a column).
        let diff = (hex.len() as f64 - square.len() as f64).abs() / square.len() as f64;
        assert!(diff < 0.02, "{} against {}", hex.len(), square.len());
        // Every point has six neighbours at the spacing, none closer.
        let a = l0 * (2.0 / 3f64.sqrt()).sqrt();
        let mid = hex
            .iter()
            .copied()
            .min_by(|p, q| {
                (p - Vec2::new(0.5, 0.25))
                    .norm()
                    .total_cmp(&(q - Vec2::new(0.5, 0.25)).norm())
            })
            .unwrap();
        let near: Vec<f64> = hex
            .iter()
            .map(|q| (q - mid).norm())
            .filter(|&d| d > 0.0 && d < 1.5 * a)
            .collect();
        assert_eq!(near.len(), 6);
        assert!(near.iter().all(|d| (d - a).abs() < 1e-12));
        // The lowest row stands l0/2 above the bed, as the square lattice's.
        let lowest = hex.iter().map(|p| p.y).fold(f64::INFINITY, f64::min);
        assert!((lowest - 0.5 * l0).abs() < 1e-12);
    }
}
