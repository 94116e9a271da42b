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

#[cfg(test)]
mod tests {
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
