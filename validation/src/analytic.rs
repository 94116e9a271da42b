//! Analytic references: solitary waves, run-up laws, hydrostatics.

/// First-order (Boussinesq) solitary wave of height `height` on depth `depth`:
/// `eta = H sech^2(k (x - c t))`, `k = sqrt(3 H / (4 h^3))`, `c = sqrt(g (h + H))`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolitaryFirstOrder {
    /// Height `H`, metres.
    pub height: f64,
    /// Wave number `k`, 1/m.
    pub wave_number: f64,
    /// Celerity `c`, m/s.
    pub celerity: f64,
}

impl SolitaryFirstOrder {
    /// For depth `h`, height `H`, gravity `g`.
    pub fn new(depth: f64, height: f64, gravity: f64) -> SolitaryFirstOrder {
        SolitaryFirstOrder {
            height,
            wave_number: (3.0 * height / (4.0 * depth.powi(3))).sqrt(),
            celerity: (gravity * (depth + height)).sqrt(),
        }
    }

    /// Surface elevation at distance `xi` from the crest.
    pub fn elevation(&self, xi: f64) -> f64 {
        self.height / (self.wave_number * xi).cosh().powi(2)
    }
}

/// Third-order solitary wave (Grimshaw 1971, as written by Fenton 1972; METHOD.md
/// section 8): with `eps = H/h`, `alpha h = sqrt(3 eps / 4) (1 - 5 eps/8 + 71 eps^2/128)`,
/// `c^2 = g h (1 + eps - eps^2/20 - 3 eps^3/70)`, `s = sech(alpha xi / h)`,
/// `q = tanh(alpha xi / h)`:
/// `eta / h = eps s^2 - (3/4) eps^2 s^2 q^2 + eps^3 ((5/8) s^2 q^2 - (101/80) s^4 q^2)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolitaryThirdOrder {
    /// Depth `h`, metres.
    pub depth: f64,
    /// `eps = H / h`.
    pub eps: f64,
    /// `alpha`, 1/m.
    pub alpha: f64,
    /// Celerity `c`, m/s.
    pub celerity: f64,
}

impl SolitaryThirdOrder {
    /// For depth `h`, height `H`, gravity `g`.
    pub fn new(depth: f64, height: f64, gravity: f64) -> SolitaryThirdOrder {
        let e = height / depth;
        let alpha = (0.75 * e).sqrt() * (1.0 - 5.0 * e / 8.0 + 71.0 * e * e / 128.0) / depth;
        let c2 = gravity * depth * (1.0 + e - e * e / 20.0 - 3.0 * e.powi(3) / 70.0);
        SolitaryThirdOrder {
            depth,
            eps: e,
            alpha,
            celerity: c2.sqrt(),
        }
    }

    /// Surface elevation at distance `xi` from the crest.
    pub fn elevation(&self, xi: f64) -> f64 {
        let a = self.alpha * xi;
        let (s, q) = (1.0 / a.cosh(), a.tanh());
        let (s2, q2, e) = (s * s, q * q, self.eps);
        self.depth
            * (e * s2 - 0.75 * e * e * s2 * q2
                + e.powi(3) * (0.625 * s2 * q2 - 101.0 / 80.0 * s2 * s2 * q2))
    }
}

/// Maximum run-up of a solitary wave on a vertical wall, third order in `eps = H/h`
/// (Su & Mirie 1980; the first two terms are Byatt-Smith 1971):
/// `R / h = 2 eps + eps^2 / 2 + (3/4) eps^3`.
pub fn su_mirie_runup(eps: f64) -> f64 {
    2.0 * eps + 0.5 * eps * eps + 0.75 * eps.powi(3)
}

/// Synolakis (1987) run-up law on a plane slope of angle `theta` (radians), for
/// non-breaking waves: `R / h = 2.831 sqrt(cot theta) (H/h)^(5/4)`.
pub fn synolakis_runup(eps: f64, theta: f64) -> f64 {
    2.831 * (1.0 / theta.tan()).sqrt() * eps.powf(1.25)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn su_mirie_matches_validation_md_section_3() {
        let want = [0.2058, 0.426, 0.6653, 0.928, 1.2188, 1.542];
        for (k, w) in want.iter().enumerate() {
            let e = 0.1 * (k + 1) as f64;
            assert!(
                (su_mirie_runup(e) - w).abs() < 5e-4,
                "eps {e}: {}",
                su_mirie_runup(e)
            );
        }
    }

    #[test]
    fn synolakis_law_matches_validation_md_section_4() {
        let want = [0.0669, 0.1592, 0.3786, 0.6286, 0.9006, 1.1903];
        for (e, w) in [0.05, 0.1, 0.2, 0.3, 0.4, 0.5].iter().zip(want) {
            let r = synolakis_runup(*e, std::f64::consts::FRAC_PI_4);
            assert!((r - w).abs() < 5e-4, "eps {e}: {r}");
        }
        // 26 degrees: R/h = 4.054 (H/h)^1.25.
        let r = synolakis_runup(0.3, 26f64.to_radians());
        assert!((r - 4.054 * 0.3f64.powf(1.25)).abs() < 2e-3 * r, "{r}");
    }

    #[test]
    fn solitary_waves_peak_at_their_height_and_agree_at_small_amplitude() {
        let (h, g) = (0.1, 9.81);
        let one = SolitaryFirstOrder::new(h, 0.03, g);
        let three = SolitaryThirdOrder::new(h, 0.03, g);
        assert!((one.elevation(0.0) - 0.03).abs() < 1e-15);
        assert!((three.elevation(0.0) - 0.03).abs() < 1e-15);
        assert!(three.elevation(0.3) < three.elevation(0.1));
        let (a, b) = (
            SolitaryFirstOrder::new(h, 0.001, g),
            SolitaryThirdOrder::new(h, 0.001, g),
        );
        for xi in [0.0, 0.1, 0.3, 0.6] {
            assert!(
                (a.elevation(xi) - b.elevation(xi)).abs() < 0.02 * 0.001,
                "xi {xi}"
            );
        }
        assert!((a.celerity - b.celerity).abs() < 1e-3);
    }
}
