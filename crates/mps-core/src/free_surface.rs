//! Free-surface detection (the paper's eq. 15-16).

use crate::params::FreeSurfaceRule;
use crate::particles::ParticleKind;

/// Flags free-surface particles: particle `i` (fluid or wall) is on the surface when
/// `n_i < beta1 n0` and (or, if `require_both` is false, or for a wall particle with
/// `walls_by_either_test`) `N_i < beta2 N0`, where `n_i`
/// and `N_i` count neighbours of every kind within the number-density radius. Dummies
/// are never flagged. Surface particles become Dirichlet rows (`p = 0`) of the pressure
/// equation; a wall particle above the water is flagged too, which is what keeps it out
/// of the system. Returns the number of flagged particles.
pub fn detect(
    rule: &FreeSurfaceRule,
    n0: f64,
    big_n0: usize,
    kind: &[ParticleKind],
    density: &[f64],
    count: &[u32],
    out: &mut [bool],
) -> usize {
    let dens_limit = rule.density_ratio * n0;
    let count_limit = rule.count_ratio * big_n0 as f64;
    let mut flagged = 0;
    for i in 0..kind.len() {
        let low_density = density[i] < dens_limit;
        let few = (count[i] as f64) < count_limit;
        let both =
            rule.require_both && !(rule.walls_by_either_test && kind[i] == ParticleKind::Wall);
        let surface = kind[i].is_target()
            && if both {
                low_density && few
            } else {
                low_density || few
            };
        out[i] = surface;
        flagged += usize::from(surface);
    }
    flagged
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn and_rule_needs_both_tests() {
        let rule = FreeSurfaceRule {
            density_ratio: 0.91,
            count_ratio: 0.86,
            require_both: true,
            walls_by_either_test: false,
            ghost_floor_over_l0: None,
        };
        let n0 = 2.5;
        let kind = [
            ParticleKind::Fluid,
            ParticleKind::Fluid,
            ParticleKind::Wall,
            ParticleKind::Dummy,
        ];
        // Low density but a full count: interior particle with a density dip, not surface.
        let density = [2.0, 2.0, 1.0, 0.0];
        let count = [12, 7, 5, 0];
        let mut out = [false; 4];
        assert_eq!(detect(&rule, n0, 12, &kind, &density, &count, &mut out), 2);
        assert_eq!(out, [false, true, true, false]);
        let or = FreeSurfaceRule {
            require_both: false,
            ..rule
        };
        detect(&or, n0, 12, &kind, &density, &count, &mut out);
        assert_eq!(out, [true, true, true, false]);
    }

    #[test]
    fn walls_can_be_flagged_by_either_test() {
        let rule = FreeSurfaceRule {
            density_ratio: 0.91,
            count_ratio: 0.86,
            require_both: true,
            walls_by_either_test: true,
            ghost_floor_over_l0: None,
        };
        // A waterline wall particle: low density, 11 neighbours; and a fluid particle alike.
        let kind = [ParticleKind::Wall, ParticleKind::Fluid];
        let (density, count) = ([2.0, 2.0], [11, 11]);
        let mut out = [false; 2];
        assert_eq!(detect(&rule, 2.5, 12, &kind, &density, &count, &mut out), 1);
        assert_eq!(out, [true, false]);
        let and = FreeSurfaceRule {
            walls_by_either_test: false,
            ghost_floor_over_l0: None,
            ..rule
        };
        assert_eq!(detect(&and, 2.5, 12, &kind, &density, &count, &mut out), 0);
    }
}
