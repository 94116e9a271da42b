//! Time series against measurement: interpolation, peaks and the skill scores of the
//! composite-beach case (VALIDATION.md section 6).

/// Linear interpolation of `(t, v)` samples (increasing `t`) at `at`; `None` outside the
/// samples or where a bracketing sample is not finite.
pub fn interpolate(samples: &[(f64, f64)], at: f64) -> Option<f64> {
    let k = samples.partition_point(|s| s.0 <= at);
    if k == 0 {
        return None;
    }
    if k == samples.len() {
        let last = samples[k - 1];
        return (last.0 == at && last.1.is_finite()).then_some(last.1);
    }
    let (a, b) = (samples[k - 1], samples[k]);
    if a.0 == at {
        return a.1.is_finite().then_some(a.1);
    }
    if !(a.1.is_finite() && b.1.is_finite()) {
        return None;
    }
    let s = (at - a.0) / (b.0 - a.0);
    Some(a.1 + s * (b.1 - a.1))
}

/// Whether the samples hold `value` at three or more consecutive samples: a record
/// clipped at its gauge's range.
pub fn clipped_at(samples: &[(f64, f64)], value: f64) -> bool {
    samples.windows(3).any(|w| w.iter().all(|s| s.1 == value))
}

/// The highest sample within `[from, to]` and its time, refined by the parabola through
/// it and its two neighbours (equal spacing assumed; the sample itself where a
/// neighbour lies outside the window, so that a window's edge is not a peak, or the
/// parabola is not concave). `None` when no finite sample lies there.
pub fn peak(samples: &[(f64, f64)], from: f64, to: f64) -> Option<(f64, f64)> {
    // The first of equal maxima (a clipped record's plateau starts there).
    let k = (0..samples.len())
        .filter(|&i| samples[i].0 >= from && samples[i].0 <= to && samples[i].1.is_finite())
        .fold(None, |best: Option<usize>, i| match best {
            Some(b) if samples[b].1 >= samples[i].1 => Some(b),
            _ => Some(i),
        })?;
    let (t, v) = samples[k];
    if k == 0 || k + 1 >= samples.len() || samples[k - 1].0 < from || samples[k + 1].0 > to {
        return Some((t, v));
    }
    let (l, r) = (samples[k - 1].1, samples[k + 1].1);
    let curvature = l - 2.0 * v + r;
    if !(l.is_finite() && r.is_finite()) || curvature >= 0.0 {
        return Some((t, v));
    }
    let h = 0.5 * (samples[k + 1].0 - samples[k - 1].0);
    let shift = 0.5 * (l - r) / curvature;
    Some((t + shift * h, v - 0.25 * (l - r) * shift))
}

/// Pairs of (model, measured) over the measured samples within `[from, to]`, the model
/// interpolated at each measured time; measured samples the model does not cover are
/// left out.
pub fn paired(
    model: &[(f64, f64)],
    measured: &[(f64, f64)],
    from: f64,
    to: f64,
) -> Vec<(f64, f64)> {
    measured
        .iter()
        .filter(|m| m.0 >= from && m.0 <= to && m.1.is_finite())
        .filter_map(|m| interpolate(model, m.0).map(|s| (s, m.1)))
        .collect()
}

/// Root-mean-square of `model - measured` over the pairs, divided by `scale`.
pub fn normalised_rms(pairs: &[(f64, f64)], scale: f64) -> f64 {
    if pairs.is_empty() {
        return f64::NAN;
    }
    let sum: f64 = pairs.iter().map(|(s, m)| (s - m) * (s - m)).sum();
    (sum / pairs.len() as f64).sqrt() / scale
}

/// Willmott's (1981) index of agreement, `d = 1 - sum (s - m)^2 / sum (|s - mbar| +
/// |m - mbar|)^2` with `mbar` the measured mean: 1 for a perfect match, 0 for none.
pub fn willmott(pairs: &[(f64, f64)]) -> f64 {
    if pairs.is_empty() {
        return f64::NAN;
    }
    let mean = pairs.iter().map(|p| p.1).sum::<f64>() / pairs.len() as f64;
    let (mut num, mut den) = (0.0, 0.0);
    for &(s, m) in pairs {
        num += (s - m) * (s - m);
        den += ((s - mean).abs() + (m - mean).abs()).powi(2);
    }
    if den == 0.0 {
        return if num == 0.0 { 1.0 } else { 0.0 };
    }
    1.0 - num / den
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sampled(f: impl Fn(f64) -> f64, dt: f64, n: usize) -> Vec<(f64, f64)> {
        (0..n).map(|k| (k as f64 * dt, f(k as f64 * dt))).collect()
    }

    #[test]
    fn interpolation_is_linear_and_stays_inside() {
        let s = vec![(0.0, 1.0), (1.0, 3.0), (2.0, f64::NAN)];
        assert_eq!(interpolate(&s, 0.25), Some(1.5));
        assert_eq!(interpolate(&s, 1.0), Some(3.0));
        assert_eq!(interpolate(&s, -0.1), None);
        assert_eq!(interpolate(&s, 1.5), None);
        assert_eq!(interpolate(&s, 2.5), None);
    }

    #[test]
    fn a_parabolic_peak_between_samples_is_found_exactly() {
        // v = 2 - (t - 0.537)^2 sampled every 0.05 s.
        let s = sampled(|t| 2.0 - (t - 0.537).powi(2), 0.05, 30);
        let (t, v) = peak(&s, 0.0, 1.0).unwrap();
        assert!(
            (t - 0.537).abs() < 1e-12 && (v - 2.0).abs() < 1e-12,
            "{t} {v}"
        );
        // A window that holds only the rising flank gives its last sample.
        assert_eq!(peak(&s, 0.0, 0.31).unwrap().0, s[6].0);
        assert!(peak(&s, 5.0, 6.0).is_none());
    }

    #[test]
    fn skill_scores_of_a_perfect_and_a_shifted_match() {
        let m = sampled(|t| (-(t - 1.0).powi(2) / 0.04).exp(), 0.05, 41);
        let same = paired(&m, &m, 0.0, 2.0);
        assert_eq!(normalised_rms(&same, 1.0), 0.0);
        assert_eq!(willmott(&same), 1.0);
        let late = sampled(|t| (-(t - 1.1).powi(2) / 0.04).exp(), 0.01, 201);
        let pairs = paired(&late, &m, 0.0, 2.0);
        let d = willmott(&pairs);
        assert!(d > 0.5 && d < 0.99, "{d}");
        assert!(normalised_rms(&pairs, 1.0) > 0.05);
        // A model that is a constant at the measured mean scores 0.
        let mean = m.iter().map(|p| p.1).sum::<f64>() / m.len() as f64;
        let flat: Vec<(f64, f64)> = m.iter().map(|p| (mean, p.1)).collect();
        assert!(willmott(&flat).abs() < 1e-12);
    }
}
