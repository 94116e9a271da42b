//! The MPS weight function and the reference densities of the ideal lattice.

/// The PNU-MPS weight function (the paper, Water 2019, 11(3), 462, eq. 3; Lee et al. 2011):
///
/// $$ w(r) = (1 - r/r_e)^3 (1 + r/r_e)^3 = (1 - (r/r_e)^2)^3, \quad r < r_e, $$
///
/// and zero beyond. It is finite at `r = 0` (w = 1), unlike the original MPS kernel.
/// Takes the squared distance, so that inner loops need no square root.
#[inline]
pub fn weight_sq(r2: f64, re2: f64) -> f64 {
    if r2 >= re2 {
        0.0
    } else {
        let a = 1.0 - r2 / re2;
        a * a * a
    }
}

/// [`weight_sq`] with a plain distance.
#[inline]
pub fn weight(r: f64, re: f64) -> f64 {
    weight_sq(r * r, re * re)
}

/// The number density of a particle in the top row of a perfect square lattice filling
/// the half plane below it: `sum w(|r_j|)` over the lattice points `(a, b) != 0` with
/// `b <= 0`, for the radius `radius_over_l0` (in units of `l0`; the weight depends only on
/// `r / re`).
pub fn half_plane_number_density(radius_over_l0: f64) -> f64 {
    let reach = radius_over_l0.ceil() as i64;
    let re2 = radius_over_l0 * radius_over_l0;
    let mut n = 0.0;
    for j in -reach..=0 {
        for i in -reach..=reach {
            if i != 0 || j != 0 {
                n += weight_sq((i * i + j * j) as f64, re2);
            }
        }
    }
    n
}

/// The number density of a particle of a perfect hexagonal (triangular) lattice with the
/// square lattice's particles per area, one per `l0^2` (spacing `l0 sqrt(2 / sqrt 3)`,
/// about 1.0746 l0), for the radius `radius_over_l0`: `n = 2.4725` at `re = 2.1 l0`, 1.3%
/// below the square lattice's `n0`. Water in an MPS run rearranges from the initial square
/// lattice into a disordered, locally hexagonal packing within a fraction of a second
/// (docs/hydrostatic.md, section 4), and this is the number density that packing has at
/// the nominal particles per area: the reference of
/// [`crate::params::ReferenceDensity::Relaxed`].
pub fn hexagonal_number_density(radius_over_l0: f64) -> f64 {
    let a = (2.0 / 3f64.sqrt()).sqrt();
    let reach = (radius_over_l0 / a).ceil() as i64 + 1;
    let re2 = radius_over_l0 * radius_over_l0;
    let mut n = 0.0;
    for j in -reach..=reach {
        for i in -reach..=reach {
            if i == 0 && j == 0 {
                continue;
            }
            // Lattice vectors a (1, 0) and a (1/2, sqrt(3)/2).
            let x = a * (i as f64 + 0.5 * j as f64);
            let y = a * (0.75f64.sqrt() * j as f64);
            n += weight_sq(x * x + y * y, re2);
        }
    }
    n
}

/// Reference constants of one interaction radius, summed over a perfect, infinite square
/// lattice of spacing `l0` (METHOD.md section 1), not over the real initial particles.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LatticeConstants {
    /// The interaction radius `re` in metres.
    pub radius: f64,
    /// Reference number density `n0 = sum_{j != 0} w(|r_j|)`.
    pub number_density: f64,
    /// Laplacian parameter `lambda = sum |r_j|^2 w / sum w` (eq. 7), in square metres.
    pub lambda: f64,
    /// Number of lattice neighbours within the radius, `N0`.
    pub neighbour_count: usize,
}

impl LatticeConstants {
    /// The constants for radius `radius_over_l0 * l0` on a lattice of spacing `l0`.
    pub fn new(radius_over_l0: f64, l0: f64) -> LatticeConstants {
        let reach = radius_over_l0.ceil() as i64;
        let (mut n0, mut second_moment, mut count) = (0.0, 0.0, 0usize);
        for i in -reach..=reach {
            for j in -reach..=reach {
                if i == 0 && j == 0 {
                    continue;
                }
                let r2 = (i * i + j * j) as f64;
                let w = weight_sq(r2, radius_over_l0 * radius_over_l0);
                if w > 0.0 {
                    n0 += w;
                    second_moment += r2 * w;
                    count += 1;
                }
            }
        }
        LatticeConstants {
            radius: radius_over_l0 * l0,
            number_density: n0,
            lambda: second_moment / n0 * l0 * l0,
            neighbour_count: count,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_plane_number_density_sums_the_lower_half_lattice() {
        // re = 2.1 l0: 3 neighbours at l0 (left, right, below), 2 at sqrt(2) l0 (below),
        // 3 at 2 l0 (left, right, below); sqrt(5) l0 lies beyond the radius.
        let w = |r: f64| weight(r, 2.1);
        let expected = 3.0 * w(1.0) + 2.0 * w(2f64.sqrt()) + 3.0 * w(2.0);
        assert!((half_plane_number_density(2.1) - expected).abs() < 1e-15);
        let n0 = LatticeConstants::new(2.1, 1.0).number_density;
        assert!(half_plane_number_density(2.1) > 0.5 * n0);
        assert!(half_plane_number_density(2.1) < n0);
    }

    fn check(radius: f64, n0: f64, lambda: f64, count: usize) {
        let l0 = 0.01;
        let c = LatticeConstants::new(radius, l0);
        assert_eq!(c.neighbour_count, count);
        assert!(
            (c.number_density - n0).abs() < 5e-6,
            "n0 = {}",
            c.number_density
        );
        assert!(
            (c.lambda / (l0 * l0) - lambda).abs() < 5e-6,
            "lambda = {}",
            c.lambda / (l0 * l0)
        );
    }

    #[test]
    fn lattice_constants_match_method_section_1() {
        check(2.1, 2.50534, 1.26442, 12);
        check(3.1, 6.56174, 2.22619, 28);
    }

    #[test]
    fn weight_is_one_at_zero_and_vanishes_at_radius() {
        assert_eq!(weight(0.0, 1.0), 1.0);
        assert_eq!(weight(1.0, 1.0), 0.0);
        assert_eq!(weight(1.5, 1.0), 0.0);
        // (1 - 0.25)^3
        assert!((weight(0.5, 1.0) - 0.421875).abs() < 1e-15);
    }

    #[test]
    fn the_hexagonal_lattice_of_equal_area_is_sparser_in_the_kernel_sense() {
        // Six neighbours at a = sqrt(2/sqrt 3) and six at sqrt(3) a (1.861 l0); 2 a
        // (2.149 l0) lies beyond re = 2.1 l0.
        let a = (2.0 / 3f64.sqrt()).sqrt();
        let w = |r: f64| weight(r, 2.1);
        let expected = 6.0 * w(a) + 6.0 * w(3f64.sqrt() * a);
        let hex = hexagonal_number_density(2.1);
        assert!((hex - expected).abs() < 1e-14, "{hex} against {expected}");
        assert!((hex - 2.4725).abs() < 5e-5, "{hex}");
        let n0 = LatticeConstants::new(2.1, 1.0).number_density;
        assert!(hex < n0 && hex > 0.98 * n0);
        // At the Laplacian's radius too the hexagonal packing is the sparser.
        assert!(hexagonal_number_density(3.1) < LatticeConstants::new(3.1, 1.0).number_density);
    }
}
