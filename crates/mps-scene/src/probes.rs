//! Measurements on particle sets.

use mps_core::kernel::weight_sq;
use mps_core::{ParticleKind, Particles, Vec2};

/// Kernel-weighted average of a per-particle quantity over the fluid particles within
/// `radius` of `point`: `sum_j f_j w(|x - r_j|) / sum_j w(|x - r_j|)`, with the MPS kernel.
/// `None` when no fluid particle is within reach.
pub fn kernel_average(
    p: &Particles,
    point: Vec2,
    radius: f64,
    f: impl Fn(usize) -> f64,
) -> Option<f64> {
    let r2max = radius * radius;
    let (mut num, mut den) = (0.0, 0.0);
    for i in 0..p.len() {
        if p.kind[i] != ParticleKind::Fluid {
            continue;
        }
        let w = weight_sq((p.position[i] - point).norm_squared(), r2max);
        if w > 0.0 {
            num += w * f(i);
            den += w;
        }
    }
    (den > 0.0).then(|| num / den)
}

/// How [`wall_pressure`] reads a wall's pressure: from the fluid particles within
/// `radius`, each corrected to the wall point by the hydrostatic `density` and `gravity`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WallReading {
    /// Kernel radius, m.
    pub radius: f64,
    /// Fluid density, kg/m^3.
    pub density: f64,
    /// Gravity, m/s^2.
    pub gravity: Vec2,
}

/// Pressure at a point `wall` on a wall, from the fluid particles within `radius` of it
/// (Adami, Hu & Adams 2012, J. Comput. Phys. 231, 7057-7075, eq. 27, for a wall at rest):
/// `p_w = sum_j (p_j + rho g . (x_w - x_j)) w_j / sum_j w_j` with the MPS kernel, so that
/// a wall point below the lowest particles reads the pressure the water column puts there
/// and a point above the water reads nothing; never below zero (the water does not pull on
/// a wall). `None` when no fluid particle is within reach (a dry wall).
pub fn wall_pressure(p: &Particles, wall: Vec2, reading: WallReading) -> Option<f64> {
    let WallReading {
        radius,
        density,
        gravity,
    } = reading;
    kernel_average(p, wall, radius, |i| {
        p.pressure[i] + density * gravity.dot(&(wall - p.position[i]))
    })
    .map(|pw| pw.max(0.0))
}

/// Force per unit width (N/m) that the water's pressure exerts on the wall polyline
/// `line` (fluid on its left), and its moment about `about` (N m/m, counter-clockwise
/// positive): `F = sum p_w n ds`, `M = sum (x_w - about) x p_w n ds`, with `n` the
/// normal from the water into the wall and [`wall_pressure`] at the midpoints of pieces
/// at most `spacing` long (the midpoint rule). Dry points add nothing.
pub fn wall_force(
    p: &Particles,
    line: &[Vec2],
    about: Vec2,
    spacing: f64,
    reading: WallReading,
) -> (Vec2, f64) {
    let (mut force, mut moment) = (Vec2::zeros(), 0.0);
    for pair in line.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        let length = (b - a).norm();
        if length == 0.0 {
            continue;
        }
        let pieces = (length / spacing).ceil().max(1.0) as usize;
        let ds = length / pieces as f64;
        let t = (b - a) / length;
        // The fluid is on the left of a -> b: the wall's side is on the right.
        let into_wall = Vec2::new(t.y, -t.x);
        for k in 0..pieces {
            let x = a + t * ((k as f64 + 0.5) * ds);
            if let Some(pw) = wall_pressure(p, x, reading) {
                let f = into_wall * (pw * ds);
                let arm = x - about;
                force += f;
                moment += arm.x * f.y - arm.y * f.x;
            }
        }
    }
    (force, moment)
}

/// Wave-gauge elevation at `x` (METHOD.md section 9): the highest fluid particle in the
/// strip `|x_i - x| < l0 / 2`, plus `l0 / 2`, minus the still level (the top of the
/// initial particle layer plus `l0 / 2`). `None` when the strip is empty.
pub fn surface_elevation(p: &Particles, x: f64, l0: f64, still_level: f64) -> Option<f64> {
    surface_elevation_in(p, x, 0.5 * l0, l0, still_level)
}

/// [`surface_elevation`] over the strip `|x_i - x| < half_width` (a strip wider than
/// `l0` misses the top particle less often where the particles have left their lattice:
/// at `l0/2` a 5-layer flume's gauge dipped by 1-2.5 l0 when the strip held no
/// top-layer particle).
pub fn surface_elevation_in(
    p: &Particles,
    x: f64,
    half_width: f64,
    l0: f64,
    still_level: f64,
) -> Option<f64> {
    let mut top: Option<f64> = None;
    for i in 0..p.len() {
        if p.kind[i] == ParticleKind::Fluid && (p.position[i].x - x).abs() < half_width {
            let y = p.position[i].y;
            top = Some(top.map_or(y, |t| t.max(y)));
        }
    }
    top.map(|t| t + 0.5 * l0 - still_level)
}

/// The depth of water over `x` by volume: every fluid particle's area `l0^2` spread in x
/// by a triangular weight of half-width `half_width` (`(1 - |x_i - x| / b) / b`), summed.
/// On a lattice of spacing `l0` and a half-width of a whole number of spacings it is the
/// lattice's depth exactly, wherever `x` falls between columns; a particle that moves up
/// or down does not change it, one that moves sideways changes it by a fraction of l0.
pub fn column_depth(p: &Particles, x: f64, half_width: f64, l0: f64) -> f64 {
    let mut sum = 0.0;
    for i in 0..p.len() {
        if p.kind[i] == ParticleKind::Fluid {
            let d = (p.position[i].x - x).abs();
            if d < half_width {
                sum += 1.0 - d / half_width;
            }
        }
    }
    sum * l0 * l0 / half_width
}

/// Smoothing length of the kernel that [`fluid_fraction`] reads the water with, over l0.
/// On a square lattice at 1.3 l0 the fraction inside the water is 1 within 0.7% and its
/// half crossing lies within 0.006 l0 of the lattice's top (top row + l0/2) wherever x
/// falls between columns, while one particle alone reaches 0.33 and two side by side
/// 0.39 at most: a drop does not read as water.
pub const FRACTION_SMOOTHING_OVER_L0: f64 = 1.3;

/// The 2-D Wendland C2 kernel of smoothing length `h` (support `2h`, unit integral) at
/// squared distance `r2`.
fn wendland(r2: f64, h: f64) -> f64 {
    let q = r2.sqrt() / h;
    if q >= 2.0 {
        return 0.0;
    }
    let a = 1.0 - 0.5 * q;
    7.0 / (4.0 * std::f64::consts::PI * h * h) * a * a * a * a * (1.0 + 2.0 * q)
}

/// The fluid fraction at `point`: every particle of `near` (fluid positions) taken as an
/// area `l0^2` spread by a Wendland C2 kernel of smoothing length
/// [`FRACTION_SMOOTHING_OVER_L0`] `l0`, summed. About 1 inside the water (more where the
/// particles pack closer than the lattice), 0 outside, 1/2 at a plane surface.
pub fn fluid_fraction(near: &[Vec2], point: Vec2, l0: f64) -> f64 {
    let h = FRACTION_SMOOTHING_OVER_L0 * l0;
    l0 * l0
        * near
            .iter()
            .map(|&r| wendland((r - point).norm_squared(), h))
            .sum::<f64>()
}

/// Free-surface level over `x`, metres: the highest height at which the fluid fraction
/// ([`fluid_fraction`]) crosses 1/2 on the vertical through each of the points `x + k
/// l0/2` within `half_width` of `x` (one point, `x` itself, for a strip narrower than
/// l0), averaged over the points where water is found. A particle moving between rows
/// moves it by a fraction of l0, not a whole one; a drop or a string of particles does not
/// count (their fraction stays below 1/2). `None` when no point has water over it.
pub fn surface_level(p: &Particles, x: f64, half_width: f64, l0: f64) -> Option<f64> {
    let support = 2.0 * FRACTION_SMOOTHING_OVER_L0 * l0;
    let strip: Vec<Vec2> = p
        .indices_of(ParticleKind::Fluid)
        .map(|i| p.position[i])
        .filter(|r| (r.x - x).abs() < half_width + support)
        .collect();
    let spacing = 0.5 * l0;
    let k_max = (half_width / spacing + 1e-9).floor() as i64;
    let (mut sum, mut wet) = (0.0, 0usize);
    for k in -k_max..=k_max {
        let xs = x + k as f64 * spacing;
        let near: Vec<Vec2> = strip
            .iter()
            .copied()
            .filter(|r| (r.x - xs).abs() < support)
            .collect();
        if let Some(level) = half_crossing(&near, xs, l0) {
            sum += level;
            wet += 1;
        }
    }
    (wet > 0).then(|| sum / wet as f64)
}

/// The highest `y` on the vertical through `x` where the fluid fraction of `near` is 1/2:
/// down from above the highest particle's reach in steps of l0/4 to the first height at
/// or above 1/2, then bisection to 1e-6 l0.
fn half_crossing(near: &[Vec2], x: f64, l0: f64) -> Option<f64> {
    if near.is_empty() {
        return None;
    }
    let support = 2.0 * FRACTION_SMOOTHING_OVER_L0 * l0;
    let (lowest, highest) = near
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), r| {
            (lo.min(r.y), hi.max(r.y))
        });
    let at = |y: f64| fluid_fraction(near, Vec2::new(x, y), l0);
    let step = 0.25 * l0;
    let mut above = highest + support;
    let mut below = above - step;
    while at(below) < 0.5 {
        if below < lowest - support {
            return None;
        }
        above = below;
        below -= step;
    }
    while above - below > 1e-6 * l0 {
        let mid = 0.5 * (above + below);
        if at(mid) >= 0.5 {
            below = mid;
        } else {
            above = mid;
        }
    }
    Some(0.5 * (above + below))
}

/// Run-up tip (METHOD.md section 9): the highest fluid particle within `band` of the
/// wall polyline (on either side of it, whichever way the polyline runs) that is still
/// connected to the main body, through chains of particles
/// closer than `link` to each other, where the main body is every fluid particle below
/// `body_below`. Splash (drops or sheets cut off from the water) does not count. Returns
/// the tip's height, `None` when no connected particle is near the wall.
pub fn runup_tip(
    p: &Particles,
    wall: &[Vec2],
    band: f64,
    link: f64,
    body_below: f64,
) -> Option<f64> {
    connected_near_wall(p, wall, band, link, body_below)?
        .iter()
        .map(|x| x.y)
        .reduce(f64::max)
}

/// Film run-up (docs/runup-measures.md): the height of the highest fluid particle near the
/// wall, connected to the water body as in [`runup_tip`], that has at least two other such
/// particles within two and a half spacings below it along the wall: the top of a
/// continuous film at least one particle thick (particles at most 1.25 l0 apart along it), where a laboratory run-up gauge (a wire or a film of finite
/// thickness) still reads water. A single particle ahead of the sheet, or a sparse string
/// of them, does not move it. `along` is the wall's upward direction per segment, taken
/// from the polyline; heights are the particles' `y`. `None` when no particle qualifies.
pub fn runup_film(
    p: &Particles,
    wall: &[Vec2],
    band: f64,
    link: f64,
    body_below: f64,
    l0: f64,
) -> Option<f64> {
    film_of(
        &connected_near_wall(p, wall, band, link, body_below)?,
        wall,
        l0,
    )
}

/// [`runup_tip`] and [`runup_film`] from one search for the connected water: `(tip, film)`.
pub fn runup_tip_and_film(
    p: &Particles,
    wall: &[Vec2],
    band: f64,
    link: f64,
    body_below: f64,
    l0: f64,
) -> (Option<f64>, Option<f64>) {
    match connected_near_wall(p, wall, band, link, body_below) {
        Some(near) => (
            near.iter().map(|x| x.y).reduce(f64::max),
            film_of(&near, wall, l0),
        ),
        None => (None, None),
    }
}

/// Which run-up measure a probe reads (docs/runup-measures.md).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RunupMeasure {
    /// [`runup_tip`], plus `l0 / 2`.
    Tip,
    /// [`runup_film`], plus `l0 / 2`.
    Film,
    /// [`runup_layer`].
    Layer(LayerRule),
    /// [`runup_smooth_layer`].
    SmoothLayer(LayerRule),
}

/// The rule of the layer run-up measure ([`runup_layer`]), in metres so that it reads the
/// same at every particle size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LayerRule {
    /// The least water depth normal to the wall, averaged over a strip, that counts as
    /// wet, metres.
    pub min_thickness: f64,
    /// The strip's length along the wall, metres. Particles whose near edge lies within
    /// half of it of the wall count; a dry stretch longer than half of it (beyond one particle's length) ends
    /// the wetted band.
    pub strip: f64,
}

impl LayerRule {
    /// The defaults: a layer of 2 mm over a strip of 2 cm (docs/runup-measures.md).
    pub const DEFAULT: LayerRule = LayerRule {
        min_thickness: 0.002,
        strip: 0.02,
    };

    /// How far from the wall line a particle's centre may lie and count, m: its near edge
    /// within half the strip.
    pub fn reach(&self, l0: f64) -> f64 {
        0.5 * (self.strip + l0)
    }
}

/// Layer run-up (docs/runup-measures.md): the height reached by the water where the layer
/// on the wall is at least `rule.min_thickness` deep, over the band of such places that is
/// continuous from the water body: the highest of the band's particles, plus `l0 / 2`
/// (as the tip and film measures, so that still water reads its level).
///
/// Every fluid particle whose near edge lies within `rule.strip / 2` of the wall line (its
/// centre within `(rule.strip + l0) / 2`, so that the first layer counts at every size and
/// on a fixed-particle wall's staircase; on either side,
/// whichever way the line runs), its foot point on the line inside the line's ends,
/// stands for a layer `l0^2 / strip` deep over a strip of the wall. A particle is wet when
/// the particles whose feet lie within `rule.strip` below its own (itself included) make
/// at least `min_thickness`: `count l0^2 / strip >= min_thickness`. Going up the wall from
/// its lowest wet particle, the band goes on while the next wet particle's foot lies within
/// `l0 + rule.strip / 2` of the band's top: a dry stretch longer than half the strip
/// beyond a particle's own length ends it (a drop, a sheet cut off). A sparse string of particles thinner than the threshold never counts.
/// `None` when no particle is wet.
pub fn runup_layer(p: &Particles, wall: &[Vec2], l0: f64, rule: LayerRule) -> Option<f64> {
    let reach = rule.reach(l0);
    let total: f64 = wall.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    let rising = wall[wall.len() - 1].y >= wall[0].y;
    // (arc length from the lower end, height) of each particle near the wall.
    let mut feet: Vec<(f64, f64)> = p
        .indices_of(ParticleKind::Fluid)
        .map(|i| p.position[i])
        .filter(
            |x| matches!(mps_core::geometry::signed_distance(wall, *x), Some(d) if d.abs() < reach),
        )
        .filter_map(|x| arc_length(wall, x).map(|s| (if rising { s } else { total - s }, x.y)))
        .collect();
    feet.sort_by(|a, b| a.0.total_cmp(&b.0));
    let needed = (rule.min_thickness * rule.strip / (l0 * l0))
        .ceil()
        .max(1.0) as usize;
    // The band's top arc length and its highest particle.
    let mut band: Option<(f64, f64)> = None;
    let mut first = 0;
    for (k, &(s, y)) in feet.iter().enumerate() {
        while feet[first].0 <= s - rule.strip {
            first += 1;
        }
        if k + 1 - first < needed {
            continue;
        }
        match band {
            Some((top, _)) if s - top > l0 + 0.5 * rule.strip => break,
            Some((_, high)) => band = Some((s, high.max(y))),
            None => band = Some((s, y)),
        }
    }
    band.map(|(_, high)| high + 0.5 * l0)
}

/// Smooth layer run-up (docs/runup-measures.md, "Smooth layer"): the layer measure read
/// from a depth field that moves continuously with the particles, so that a particle's
/// step moves the reading by a fraction of its length, not a whole one.
///
/// The water's depth normal to the wall at arc length `s` is
/// `t(s) = sum_i phi_i l0^2 K(s - s_i)`, over the fluid particles whose feet `s_i` lie
/// on the line: `K` a triangle of half-width `l0` and unit area (on a lattice along the
/// wall the triangles sum to `1 / l0`, so `t` is the lattice's depth exactly), `phi_i` the
/// particle's weight by its distance from the wall: 1 within `rule.reach(l0) - l0 / 2`,
/// falling linearly to 0 at `rule.reach(l0) + l0 / 2` (the depth is counted up to the
/// reach, the layer measure's). A point is wet where both `t` and its mean over the strip
/// below it (`rule.strip` long) are at least `rule.min_thickness`. Going up the wall from
/// its lowest wet point, the band bridges dry stretches no longer than half the strip (as
/// the layer measure); the reading is the band's top (where the depth crosses the
/// threshold, interpolated on a grid of `l0 / 8`) less `l0 / 2`, the triangles' reach
/// beyond a particle's own length, as the height of the wall point there. A sheet of depth
/// `D` reads its top edge less `l0 min_thickness / D`; still water on a vertical wall
/// reads its level less `0.16 l0` (2 mm over the reach of 12.5 mm at l0 = 5 mm); a still
/// wedge on a slope reads, within a particle size and closer at every finer one, the
/// height where it is `min_thickness` deep (`min_thickness cos(angle)` below its
/// shoreline). `None` when nothing is wet.
pub fn runup_smooth_layer(p: &Particles, wall: &[Vec2], l0: f64, rule: LayerRule) -> Option<f64> {
    let reach = rule.reach(l0);
    let total: f64 = wall.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    let rising = wall[wall.len() - 1].y >= wall[0].y;
    let h = l0 / 8.0;
    let nodes = (total / h).ceil() as usize + 1;
    let mut depth = vec![0.0; nodes];
    for x in p.indices_of(ParticleKind::Fluid).map(|i| p.position[i]) {
        let Some(d) = mps_core::geometry::signed_distance(wall, x) else {
            continue;
        };
        let weight = ((reach + 0.5 * l0 - d.abs()) / l0).clamp(0.0, 1.0);
        if weight == 0.0 {
            continue;
        }
        let Some(s) = arc_length(wall, x) else {
            continue;
        };
        let s = if rising { s } else { total - s };
        let first = ((s - l0) / h).ceil().max(0.0) as usize;
        let last = (((s + l0) / h).floor() as usize).min(nodes - 1);
        for (k, t) in depth.iter_mut().enumerate().take(last + 1).skip(first) {
            *t += weight * l0 * (1.0 - (k as f64 * h - s).abs() / l0).max(0.0);
        }
    }
    // The strip's mean below each node (trapezoids; over the line's start where the strip
    // would begin below it).
    let mut integral = vec![0.0; nodes];
    for k in 1..nodes {
        integral[k] = integral[k - 1] + 0.5 * h * (depth[k - 1] + depth[k]);
    }
    let back = ((rule.strip / h).round() as usize).max(1);
    let wet: Vec<f64> = (0..nodes)
        .map(|k| {
            let from = k.saturating_sub(back);
            let mean = if k == from {
                depth[k]
            } else {
                (integral[k] - integral[from]) / ((k - from) as f64 * h)
            };
            depth[k].min(mean) - rule.min_thickness
        })
        .collect();
    let mut top: Option<usize> = None;
    for (k, &w) in wet.iter().enumerate() {
        if w < 0.0 {
            continue;
        }
        if top.is_some_and(|t| (k - t) as f64 * h > 0.5 * rule.strip + h) {
            break;
        }
        top = Some(k);
    }
    let top = top?;
    let edge = match wet.get(top + 1) {
        Some(&below) => top as f64 * h + h * wet[top] / (wet[top] - below),
        None => total,
    };
    let s = (edge - 0.5 * l0).clamp(0.0, total);
    Some(point_at_arc_length(wall, if rising { s } else { total - s }).y)
}

/// The point of `wall` at arc length `s` from its first point.
fn point_at_arc_length(wall: &[Vec2], s: f64) -> Vec2 {
    let mut start = 0.0;
    for w in wall.windows(2) {
        let len = (w[1] - w[0]).norm();
        if len > 0.0 && s <= start + len {
            return w[0] + (w[1] - w[0]) * ((s - start) / len).clamp(0.0, 1.0);
        }
        start += len;
    }
    wall[wall.len() - 1]
}

/// The film measure over the connected particles near the wall.
fn film_of(near: &[Vec2], wall: &[Vec2], l0: f64) -> Option<f64> {
    // Arc length along the wall of each particle's foot point.
    let mut feet: Vec<(f64, f64)> = near
        .iter()
        .filter_map(|x| arc_length(wall, *x).map(|s| (s, x.y)))
        .collect();
    // Measured from the wall's lower end.
    let rising = wall[wall.len() - 1].y >= wall[0].y;
    if !rising {
        let total: f64 = wall.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
        feet.iter_mut().for_each(|f| f.0 = total - f.0);
    }
    feet.sort_by(|a, b| b.0.total_cmp(&a.0));
    let window = 2.5 * l0;
    for (k, &(s, y)) in feet.iter().enumerate() {
        let below = feet[k + 1..]
            .iter()
            .take_while(|f| f.0 >= s - window)
            .count();
        if below >= 2 {
            return Some(y);
        }
    }
    None
}

/// Arc length along `wall` of the foot point of `x` on its nearest segment.
fn arc_length(wall: &[Vec2], x: Vec2) -> Option<f64> {
    let mut best: Option<(f64, f64)> = None;
    let mut start = 0.0;
    for w in wall.windows(2) {
        let ab = w[1] - w[0];
        let len = ab.norm();
        if len > 0.0 {
            let t = ((x - w[0]).dot(&ab) / (len * len)).clamp(0.0, 1.0);
            let d = (w[0] + ab * t - x).norm();
            if best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, start + t * len));
            }
        }
        start += len;
    }
    best.map(|(_, s)| s)
}

/// The fluid particles within `band` of the wall that are connected to the water body
/// (every fluid particle below `body_below`) through chains of particles closer than
/// `link`. `None` when the neighbour search fails.
fn connected_near_wall(
    p: &Particles,
    wall: &[Vec2],
    band: f64,
    link: f64,
    body_below: f64,
) -> Option<Vec<Vec2>> {
    let fluid: Vec<usize> = p.indices_of(ParticleKind::Fluid).collect();
    let positions: Vec<Vec2> = fluid.iter().map(|&i| p.position[i]).collect();
    let mut lists = mps_core::neighbours::NeighbourLists::new();
    lists.build(&positions, link, |_| true).ok()?;
    let mut seen: Vec<bool> = positions.iter().map(|x| x.y < body_below).collect();
    let mut stack: Vec<usize> = (0..positions.len()).filter(|&k| seen[k]).collect();
    while let Some(k) = stack.pop() {
        for &j in lists.of(k) {
            let j = j as usize;
            if !seen[j] {
                seen[j] = true;
                stack.push(j);
            }
        }
    }
    Some(
        positions
            .iter()
            .zip(&seen)
            .filter(|(x, &s)| {
                s && matches!(mps_core::geometry::signed_distance(wall, **x), Some(d) if d.abs() < band)
            })
            .map(|(x, _)| *x)
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    /// A lattice of water `width` wide and `depth` deep on a bed at y = 0 against a wall
    /// at x = 0, each particle at the pressure `pressure(y)`.
    fn water_column(
        l0: f64,
        width: f64,
        depth: f64,
        pressure: impl Fn(f64) -> f64,
    ) -> super::Particles {
        use super::*;
        let mut p = Particles::new();
        let (nx, ny) = ((width / l0).round() as usize, (depth / l0).round() as usize);
        for i in 0..nx {
            for j in 0..ny {
                let x = Vec2::new((i as f64 + 0.5) * l0, (j as f64 + 0.5) * l0);
                p.push(ParticleKind::Fluid, x);
                let k = p.len() - 1;
                p.pressure[k] = pressure(x.y);
            }
        }
        p
    }

    #[test]
    fn column_depth_is_the_lattice_depth_wherever_the_gauge_stands() {
        use super::*;
        let (l0, depth) = (0.01, 0.1);
        let p = water_column(l0, 0.5, depth, |_| 0.0);
        for k in 0..20 {
            let x = 0.2 + 0.0007 * k as f64;
            for half_width in [l0, 2.0 * l0, 3.0 * l0] {
                let h = column_depth(&p, x, half_width, l0);
                assert!(
                    (h - depth).abs() < 1e-12,
                    "{h} at x = {x}, b = {half_width}"
                );
            }
        }
        // A particle that jumps a row up leaves the depth as it was; one more particle on
        // top over the gauge raises it by a fraction of l0.
        let mut q = p.clone();
        let top = (0..q.len())
            .max_by(|&a, &b| q.position[a].y.total_cmp(&q.position[b].y))
            .unwrap();
        q.position[top].y += l0;
        assert!((column_depth(&q, 0.25, 2.0 * l0, l0) - depth).abs() < 1e-12);
        q.push(ParticleKind::Fluid, Vec2::new(0.25, depth + 0.5 * l0));
        let raised = column_depth(&q, 0.25, 2.0 * l0, l0) - depth;
        assert!((raised - 0.5 * l0).abs() < 1e-12, "{raised}");
    }

    #[test]
    fn surface_level_reads_a_lattice_at_its_top_wherever_the_gauge_stands() {
        use super::*;
        for l0 in [0.02, 0.005] {
            let depth = 0.1;
            let p = water_column(l0, 0.5, depth, |_| 0.0);
            for k in 0..20 {
                let x = 0.2 + 0.037 * l0 * k as f64;
                for half_width in [0.0, l0, 0.02] {
                    let level = surface_level(&p, x, half_width, l0).unwrap();
                    assert!(
                        (level - depth).abs() < 0.01 * l0,
                        "l0 = {l0}: {level} at x = {x}, b = {half_width}"
                    );
                }
            }
            // No water: no level.
            assert_eq!(surface_level(&p, 0.7, l0, l0), None);
        }
    }

    #[test]
    fn surface_level_moves_a_fraction_of_l0_with_a_particle_and_ignores_a_drop() {
        use super::*;
        let (l0, depth) = (0.01, 0.1);
        let p = water_column(l0, 0.5, depth, |_| 0.0);
        let over = |q: &Particles| surface_level(q, 0.25, l0, l0).unwrap() - depth;
        // The top particle over the gauge jumps a row up: the top-particle gauge reads a
        // whole l0, this one a fraction.
        let mut q = p.clone();
        let top = (0..q.len())
            .filter(|&i| (q.position[i].x - 0.255).abs() < 1e-9)
            .max_by(|&a, &b| q.position[a].y.total_cmp(&q.position[b].y))
            .unwrap();
        q.position[top].y += l0;
        let jump = over(&q);
        assert!(jump.abs() < 0.3 * l0, "{jump}");
        // A drop three spacings above the water, alone or with a neighbour, is not water.
        for drop in [vec![0.25], vec![0.25, 0.25 + l0]] {
            let mut q = p.clone();
            for x in drop {
                q.push(ParticleKind::Fluid, Vec2::new(x, depth + 3.0 * l0));
            }
            assert!(over(&q).abs() < 0.01 * l0, "{}", over(&q));
        }
        // A column packed 2% closer in y, the same particles: its top falls by 2% of the
        // depth (it is the water's top that the gauge reads), and the denser water moves
        // the crossing by less than 0.05 l0 beyond that.
        let mut q = p.clone();
        for r in &mut q.position {
            r.y *= 0.98;
        }
        let packed = over(&q) + 0.02 * (depth - 0.5 * l0);
        assert!(packed.abs() < 0.05 * l0, "{packed}");
        // A hump of one row over three columns reads one l0 higher above its middle.
        let mut q = p.clone();
        for x in [0.245, 0.255, 0.265] {
            q.push(ParticleKind::Fluid, Vec2::new(x, depth + 0.5 * l0));
        }
        let hump = surface_level(&q, 0.255, 0.0, l0).unwrap() - depth;
        assert!(hump > 0.5 * l0 && hump < 1.1 * l0, "{hump}");
    }

    #[test]
    fn wall_force_of_a_hydrostatic_column_is_rho_g_h_squared_over_two() {
        use super::*;
        let (l0, depth, rho, g) = (0.01, 0.3, 1000.0, 9.81);
        let gravity = Vec2::new(0.0, -g);
        let p = water_column(l0, 0.2, depth, |y| rho * g * (depth - y));
        // The wall runs down, the water on its left (to +x).
        let wall = [Vec2::new(0.0, 0.5), Vec2::new(0.0, 0.0)];
        let (f, m) = wall_force(
            &p,
            &wall,
            wall[1],
            0.5 * l0,
            WallReading {
                radius: 2.1 * l0,
                density: rho,
                gravity,
            },
        );
        // The extrapolation is exact for a hydrostatic field and the pieces end at the
        // surface: the force is exact to round-off, the moment (a quadratic integrand) to
        // the midpoint rule's rho g h ds^2 / 12.
        let ds = 0.5 * l0;
        let force = 0.5 * rho * g * depth * depth;
        let moment = rho * g * depth.powi(3) / 6.0 + rho * g * depth * ds * ds / 12.0;
        assert!((f.x + force).abs() < 1e-9 * force, "{f:?} against -{force}");
        assert!(f.y.abs() < 1e-9 * force, "{f:?}");
        assert!((m - moment).abs() < 1e-9 * moment, "{m} against {moment}");
        // The bed under the column carries its weight, rho g h per metre of bed, pushing
        // down (its line runs left to right, the water above it).
        let bed = [Vec2::new(0.0, 0.0), Vec2::new(0.2, 0.0)];
        let (f, _) = wall_force(
            &p,
            &bed,
            bed[0],
            0.5 * l0,
            WallReading {
                radius: 2.1 * l0,
                density: rho,
                gravity,
            },
        );
        let weight = rho * g * depth * 0.2;
        assert!(
            (f.y + weight).abs() < 1e-9 * weight && f.x.abs() < 1e-9 * weight,
            "{f:?}"
        );
        // A wall that no water reaches feels nothing; a wall point above the water reads
        // zero, not a suction.
        let dry = [Vec2::new(-0.5, 0.5), Vec2::new(-0.5, 0.0)];
        assert_eq!(
            wall_force(
                &p,
                &dry,
                dry[1],
                0.5 * l0,
                WallReading {
                    radius: 2.1 * l0,
                    density: rho,
                    gravity
                }
            ),
            (Vec2::zeros(), 0.0)
        );
        assert_eq!(
            wall_pressure(
                &p,
                Vec2::new(0.0, depth + l0),
                WallReading {
                    radius: 2.1 * l0,
                    density: rho,
                    gravity
                }
            ),
            Some(0.0)
        );
    }

    #[test]
    fn wall_force_with_the_surface_particles_at_zero_pressure_loses_about_l0_over_h() {
        use super::*;
        // MPS's free-surface condition: zero pressure at the top particles' centres, l0/2
        // below the surface; the rest hydrostatic from there. The force is then that of a
        // column l0/2 shallower, -l0/h relative to first order.
        let (l0, depth, rho, g) = (0.005, 0.4, 1000.0, 9.81);
        let p = water_column(l0, 0.1, depth, |y| {
            rho * g * (depth - 0.5 * l0 - y).max(0.0)
        });
        let wall = [Vec2::new(0.0, 0.8), Vec2::new(0.0, 0.0)];
        let (f, _) = wall_force(
            &p,
            &wall,
            wall[1],
            0.5 * l0,
            WallReading {
                radius: 2.1 * l0,
                density: rho,
                gravity: Vec2::new(0.0, -g),
            },
        );
        let error = -f.x / (0.5 * rho * g * depth * depth) - 1.0;
        let shallower = (1.0 - 0.5 * l0 / depth).powi(2) - 1.0;
        assert!(
            (error - shallower).abs() < 1e-3,
            "{error} against {shallower}"
        );
    }

    #[test]
    fn runup_tip_ignores_splash_and_particles_away_from_the_wall() {
        use super::*;
        let l0 = 0.01;
        let wall = [
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(1.0, 1.0),
        ];
        let mut p = Particles::new();
        // A body of water, a sheet climbing the wall to y = 0.205, a detached drop higher up
        // at the wall, and a tall column away from the wall.
        for i in 0..50 {
            for j in 0..10 {
                p.push(
                    ParticleKind::Fluid,
                    Vec2::new(0.5 + (i as f64 + 0.5) * l0, (j as f64 + 0.5) * l0),
                );
            }
        }
        for j in 10..21 {
            p.push(ParticleKind::Fluid, Vec2::new(0.995, (j as f64 + 0.5) * l0));
        }
        p.push(ParticleKind::Fluid, Vec2::new(0.995, 0.4));
        for j in 10..40 {
            p.push(ParticleKind::Fluid, Vec2::new(0.7, (j as f64 + 0.5) * l0));
        }
        let tip = runup_tip(&p, &wall, 1.5 * l0, 1.5 * l0, 0.05).unwrap();
        assert!((tip - 0.205).abs() < 1e-12, "{tip}");
        // The band lies on both sides of the line, whichever way the line runs: the
        // column away from the wall does not count with the line reversed either.
        let reversed: Vec<Vec2> = wall.iter().rev().copied().collect();
        let tip = runup_tip(&p, &reversed, 1.5 * l0, 1.5 * l0, 0.05).unwrap();
        assert!((tip - 0.205).abs() < 1e-12, "{tip}");
    }

    #[test]
    fn film_runup_ignores_a_particle_ahead_of_the_sheet() {
        use super::*;
        let l0 = 0.01;
        // A 1:2 slope from (0, 0) up to (1, 0.5); a sheet one particle thick along it,
        // from the water body up to arc length 0.3 m, then one particle 3 l0 farther up.
        let slope = [Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.5)];
        let (t, n) = (
            Vec2::new(2.0, 1.0) / 5f64.sqrt(),
            Vec2::new(-1.0, 2.0) / 5f64.sqrt(),
        );
        let mut p = Particles::new();
        for k in 0..=30 {
            p.push(ParticleKind::Fluid, t * (k as f64 * l0) + n * (0.5 * l0));
        }
        p.push(ParticleKind::Fluid, t * (0.33) + n * (0.5 * l0));
        let top_of_sheet = (t * 0.3 + n * (0.5 * l0)).y;
        let film = runup_film(&p, &slope, 1.5 * l0, 1.5 * l0, 0.01, l0).unwrap();
        assert!(
            (film - top_of_sheet).abs() < 1e-12,
            "{film} vs {top_of_sheet}"
        );
        // The lone particle is 3 l0 ahead, beyond the links: the tip measure also stops
        // at the sheet; joined to it (2 l0 ahead, within the links) it counts as the tip
        // but not as film.
        p.position[31] = t * 0.32 + n * (0.5 * l0);
        let tip = runup_tip(&p, &slope, 1.5 * l0, 2.5 * l0, 0.01).unwrap();
        assert!((tip - p.position[31].y).abs() < 1e-12);
        let film = runup_film(&p, &slope, 1.5 * l0, 2.5 * l0, 0.01, l0).unwrap();
        assert!((film - top_of_sheet).abs() < 1e-12, "{film}");
        // On a vertical wall run downwards (as the run-up cases give it) too.
        let wall = [Vec2::new(1.0, 1.0), Vec2::new(1.0, 0.0)];
        let mut q = Particles::new();
        for j in 0..20 {
            q.push(ParticleKind::Fluid, Vec2::new(0.995, (j as f64 + 0.5) * l0));
        }
        q.push(ParticleKind::Fluid, Vec2::new(0.995, 0.215));
        let film = runup_film(&q, &wall, 1.5 * l0, 2.5 * l0, 0.05, l0).unwrap();
        assert!((film - 0.195).abs() < 1e-12, "{film}");
        assert!((runup_tip(&q, &wall, 1.5 * l0, 2.5 * l0, 0.05).unwrap() - 0.215).abs() < 1e-12);
    }

    /// A 1:2 slope from the origin, its unit tangent and normal, and the point at arc
    /// length `s` and distance `d` from it.
    fn slope() -> ([Vec2; 2], impl Fn(f64, f64) -> Vec2) {
        let t = Vec2::new(2.0, 1.0) / 5f64.sqrt();
        let n = Vec2::new(-1.0, 2.0) / 5f64.sqrt();
        (
            [Vec2::new(0.0, 0.0), Vec2::new(2.0, 1.0)],
            move |s: f64, d: f64| t * s + n * d,
        )
    }

    /// Still water at y = 0.3 over the 1:2 slope, its particles off the slope.
    fn still_wedge(l0: f64) -> Particles {
        let (line, _) = slope();
        let polygon = [
            Vec2::new(-0.2, -0.1),
            Vec2::new(0.6, 0.3),
            Vec2::new(-0.2, 0.3),
        ];
        let mut p = Particles::new();
        for x in mps_core::geometry::fill_polygon(&polygon, l0) {
            if mps_core::geometry::signed_distance(&line, x).is_none_or(|d| d > 0.25 * l0) {
                p.push(ParticleKind::Fluid, x);
            }
        }
        p
    }

    /// A sheet two particles thick along the slope to arc length 0.5 m, and a drop 4
    /// particles long and 2 thick resting on the slope from arc length `from`.
    fn sheet_with_drop(l0: f64, from: f64) -> Particles {
        let (_, at) = slope();
        let mut q = sheet(l0, 2, 0.5);
        for k in 0..4 {
            for m in 0..2 {
                q.push(
                    ParticleKind::Fluid,
                    at(from + k as f64 * l0, (m as f64 + 0.5) * l0),
                );
            }
        }
        q
    }

    /// A sheet `layers` particles thick along the slope from arc length 0 to `end`.
    fn sheet(l0: f64, layers: usize, end: f64) -> Particles {
        let (_, at) = slope();
        let mut p = Particles::new();
        let mut k = 0;
        while k as f64 * l0 <= end + 1e-12 {
            for m in 0..layers {
                p.push(
                    ParticleKind::Fluid,
                    at(k as f64 * l0, (m as f64 + 0.5) * l0),
                );
            }
            k += 1;
        }
        p
    }

    #[test]
    fn layer_runup_reads_the_top_of_a_sheet_at_every_particle_size() {
        let (line, at) = slope();
        for l0 in [0.01, 0.005, 0.0025] {
            // Three layers: the highest particle whose near edge lies within half the
            // strip (9 mm, so that no layer sits on the limit) of the slope: the layer m,
            // centre (m - 1/2) l0 off, counts while m l0 < 9 mm + l0.
            let rule = LayerRule {
                strip: 0.018,
                ..LayerRule::DEFAULT
            };
            let p = sheet(l0, 3, 0.5);
            let layers_within = ((0.009 / l0 + 1.0).ceil() as usize - 1).min(3);
            let expected = at(0.5, (layers_within as f64 - 0.5) * l0).y + 0.5 * l0;
            let r = runup_layer(&p, &line, l0, rule).unwrap();
            assert!((r - expected).abs() < 1e-9, "l0 {l0}: {r} vs {expected}");
            // The line given downwards reads the same.
            let down = [line[1], line[0]];
            let r = runup_layer(&p, &down, l0, rule).unwrap();
            assert!((r - expected).abs() < 1e-9, "l0 {l0}: {r}");
        }
    }

    #[test]
    fn layer_runup_ignores_a_sparse_string_and_detached_drops() {
        let (line, at) = slope();
        let l0 = 0.005;
        let top = at(0.5, 1.5 * l0).y + 0.5 * l0;
        // A string of single particles 5 l0 apart ahead of the sheet: 1 mm of water on
        // average, below the 2 mm threshold.
        let mut p = sheet(l0, 2, 0.5);
        for k in 1..=20 {
            p.push(ParticleKind::Fluid, at(0.5 + 5.0 * l0 * k as f64, 0.5 * l0));
        }
        let r = runup_layer(&p, &line, l0, LayerRule::DEFAULT).unwrap();
        assert!((r - top).abs() < 1e-9, "{r}");
        // A thick drop resting on the slope 5 cm above the sheet is splash: a dry stretch
        // longer than half the strip separates it.
        let with_drop = |from: f64| sheet_with_drop(l0, from);
        let mut q = with_drop(0.55);
        // And a drop flying 3 cm off the slope, beyond the reach, right above the sheet.
        for k in 0..4 {
            q.push(ParticleKind::Fluid, at(0.45 + k as f64 * l0, 0.03));
        }
        let r = runup_layer(&q, &line, l0, LayerRule::DEFAULT).unwrap();
        assert!((r - top).abs() < 1e-9, "{r}");
        // The same drop 8 mm above the sheet's top is part of the band.
        let c = with_drop(0.508);
        let r = runup_layer(&c, &line, l0, LayerRule::DEFAULT).unwrap();
        assert!(
            (r - (at(0.508 + 3.0 * l0, 1.5 * l0).y + 0.5 * l0)).abs() < 1e-9,
            "{r}"
        );
        // Nothing wet: no reading.
        let mut lone = Particles::new();
        lone.push(ParticleKind::Fluid, at(0.3, 0.5 * l0));
        assert!(runup_layer(&lone, &line, l0, LayerRule::DEFAULT).is_none());
    }

    #[test]
    fn layer_runup_of_a_still_wedge_is_its_shoreline_at_every_particle_size() {
        // Still water at y = 0.3 over the 1:2 slope: the shoreline is at y = 0.3.
        let (line, _) = slope();
        let mut readings = Vec::new();
        for l0 in [0.005, 0.0025] {
            let p = still_wedge(l0);
            // Still water reads its level, the top row's centres plus l0 / 2.
            let r = runup_layer(&p, &line, l0, LayerRule::DEFAULT).unwrap();
            assert!((r - 0.3).abs() < 1e-9, "l0 {l0}: {r}");
            readings.push(r);
        }
        assert!((readings[0] - readings[1]).abs() < 1e-9, "{readings:?}");
    }

    /// Still water `depth` deep against a vertical wall at x = 0 (the line given
    /// downwards, as the run-up cases give it), 0.1 m wide, at particle size `l0`.
    fn against_a_wall(l0: f64, depth: f64) -> (Particles, [Vec2; 2]) {
        let mut p = Particles::new();
        for i in 0..(0.1 / l0).round() as usize {
            for j in 0..(depth / l0).round() as usize {
                let x = Vec2::new((i as f64 + 0.5) * l0, (j as f64 + 0.5) * l0);
                p.push(ParticleKind::Fluid, x);
            }
        }
        (p, [Vec2::new(0.0, 0.3), Vec2::new(0.0, 0.0)])
    }

    /// The depth the smooth layer counts in one row of a lattice against a wall: each
    /// particle's weight by its distance from the wall.
    fn row_depth(l0: f64, rule: LayerRule) -> f64 {
        let reach = rule.reach(l0);
        (0..100)
            .map(|i| l0 * ((reach + 0.5 * l0 - (i as f64 + 0.5) * l0) / l0).clamp(0.0, 1.0))
            .sum()
    }

    #[test]
    fn smooth_layer_reads_still_water_on_a_wall_at_its_level_less_a_fraction_of_l0() {
        let rule = LayerRule::DEFAULT;
        for l0 in [0.01, 0.005, 0.0025] {
            let (p, wall) = against_a_wall(l0, 0.1);
            let r = runup_smooth_layer(&p, &wall, l0, rule).unwrap();
            let expected = 0.1 - l0 * rule.min_thickness / row_depth(l0, rule);
            assert!((r - expected).abs() < 1e-9, "l0 {l0}: {r} vs {expected}");
            assert!(0.1 - r < 0.2 * l0, "l0 {l0}: {r}");
        }
    }

    #[test]
    fn smooth_layer_moves_continuously_with_a_particle() {
        // The particle at the top of the water next to the wall climbs a particle size in
        // steps of l0 / 20: the reading rises with it by at most each step, never a jump,
        // where the layer measure jumps by a particle size at once.
        let l0 = 0.005;
        let (mut p, wall) = against_a_wall(l0, 0.1);
        let top = (0..p.len())
            .filter(|&i| p.position[i].x < l0)
            .max_by(|&a, &b| p.position[a].y.total_cmp(&p.position[b].y))
            .unwrap();
        let start = p.position[top].y;
        let mut last = runup_smooth_layer(&p, &wall, l0, LayerRule::DEFAULT).unwrap();
        let mut rose = 0.0;
        for k in 1..=20 {
            p.position[top].y = start + l0 * k as f64 / 20.0;
            let r = runup_smooth_layer(&p, &wall, l0, LayerRule::DEFAULT).unwrap();
            assert!(r >= last - 1e-12, "step {k}: {r} below {last}");
            assert!(r - last <= l0 / 20.0 + 1e-12, "step {k}: {r} after {last}");
            rose += r - last;
            last = r;
        }
        assert!(
            rose > 0.1 * l0,
            "the reading followed the particle by {rose}"
        );
    }

    #[test]
    fn smooth_layer_reads_a_sheet_and_ignores_a_sparse_string_and_detached_drops() {
        let (line, at) = slope();
        let rule = LayerRule::DEFAULT;
        let l0 = 0.005;
        // Two layers (10 mm deep, both within the reach): the top edge at 0.5 + l0 / 2
        // less l0 min_thickness / depth.
        let top_of = |edge: f64| at(edge - l0 * rule.min_thickness / (2.0 * l0), 0.0).y;
        let sheet_top = top_of(0.5 + 0.5 * l0);
        let r = runup_smooth_layer(&sheet(l0, 2, 0.5), &line, l0, rule).unwrap();
        assert!((r - sheet_top).abs() < 1e-9, "{r} vs {sheet_top}");
        // Given downwards, the same.
        let down = [line[1], line[0]];
        let r = runup_smooth_layer(&sheet(l0, 2, 0.5), &down, l0, rule).unwrap();
        assert!((r - sheet_top).abs() < 1e-9, "{r} vs {sheet_top}");
        // A string of single particles 5 l0 apart ahead of it: 1.25 mm of water over the
        // strip, below the threshold.
        let mut p = sheet(l0, 2, 0.5);
        for k in 1..=20 {
            p.push(ParticleKind::Fluid, at(0.5 + 5.0 * l0 * k as f64, 0.5 * l0));
        }
        let r = runup_smooth_layer(&p, &line, l0, rule).unwrap();
        assert!((r - sheet_top).abs() < 1e-9, "{r}");
        let with_drop = |from: f64| sheet_with_drop(l0, from);
        // A drop resting 5 cm above the sheet is splash, and one flying 3 cm off the
        // slope, beyond the reach, is not on it.
        let mut q = with_drop(0.55);
        for k in 0..4 {
            q.push(ParticleKind::Fluid, at(0.45 + k as f64 * l0, 0.03));
        }
        let r = runup_smooth_layer(&q, &line, l0, rule).unwrap();
        assert!((r - sheet_top).abs() < 1e-9, "{r}");
        // The same drop 8 mm above the sheet's top is part of the band.
        let r = runup_smooth_layer(&with_drop(0.508), &line, l0, rule).unwrap();
        let drop_top = top_of(0.508 + 3.5 * l0);
        assert!((r - drop_top).abs() < 1e-9, "{r} vs {drop_top}");
        // Nothing wet: no reading.
        let mut lone = Particles::new();
        lone.push(ParticleKind::Fluid, at(0.3, 0.5 * l0));
        assert!(runup_smooth_layer(&lone, &line, l0, rule).is_none());
    }

    #[test]
    fn smooth_layer_of_a_still_wedge_converges_to_where_it_is_min_thickness_deep() {
        // Still water at y = 0.3 over the 1:2 slope: 2 mm deep (normal to the slope) at
        // y = 0.3 - 0.002 cos(26.6 deg).
        let (line, _) = slope();
        let rule = LayerRule::DEFAULT;
        let expected = 0.3 - rule.min_thickness * 2.0 / 5f64.sqrt();
        let mut readings = Vec::new();
        for l0 in [0.005, 0.0025, 0.00125] {
            let p = still_wedge(l0);
            let r = runup_smooth_layer(&p, &line, l0, rule).unwrap();
            // Within a particle size (0.7, 0.5 and 0.7 l0 below: the lattice's first layer
            // stands off the slope, and the reading's l0 / 2 is taken along it), closer
            // at every finer size.
            assert!(
                (r - expected).abs() < 0.75 * l0,
                "l0 {l0}: {r} vs {expected}"
            );
            readings.push(r);
        }
        assert!(readings.windows(2).all(|w| w[1] > w[0]), "{readings:?}");
    }

    #[test]
    fn gauge_reads_the_top_particle_plus_half_a_spacing() {
        use super::*;
        let mut p = Particles::new();
        for (x, y) in [(0.105, 0.095), (0.105, 0.105), (0.115, 0.125), (0.2, 0.3)] {
            p.push(ParticleKind::Fluid, Vec2::new(x, y));
        }
        let eta = surface_elevation(&p, 0.1, 0.01, 0.1).unwrap();
        assert!((eta - 0.01).abs() < 1e-12, "{eta}");
        assert!(surface_elevation(&p, 0.5, 0.01, 0.1).is_none());
    }

    use super::*;

    #[test]
    fn kernel_average_reproduces_a_linear_field_on_a_symmetric_set() {
        let mut p = Particles::new();
        for j in -3..=3 {
            for i in -3..=3 {
                p.push(
                    ParticleKind::Fluid,
                    Vec2::new(i as f64 * 0.01, j as f64 * 0.01),
                );
            }
        }
        p.push(ParticleKind::Wall, Vec2::new(0.0, 0.0));
        let f = |i: usize| 2.0 + 3.0 * p.position[i].x - p.position[i].y;
        let v = kernel_average(&p, Vec2::zeros(), 0.021, f).unwrap();
        assert!((v - 2.0).abs() < 1e-12);
        assert!(kernel_average(&p, Vec2::new(5.0, 5.0), 0.021, f).is_none());
    }
}
