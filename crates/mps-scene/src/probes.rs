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
