//! Summary statistics shared by the filter, the layer summaries, the evaluations and the fits.

/// Mean (none when empty) and sample standard deviation (none below two values).
pub fn mean_std(values: &[f64]) -> (Option<f64>, Option<f64>) {
    let n = values.len();
    if n == 0 {
        return (None, None);
    }
    let m = values.iter().sum::<f64>() / n as f64;
    let sd = (n > 1).then(|| (values.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt());
    (Some(m), sd)
}

/// How much the correlation of neighbouring `residuals` (in order along what was fitted)
/// inflates the variance of a fitted quantity: `(1 + r₁)/(1 − r₁)`, `r₁` their lag-1
/// autocorrelation clamped to 0 to 0.95 (1 when they are all equal or fewer than two).
pub fn correlation_inflation(residuals: impl Iterator<Item = f64> + Clone) -> f64 {
    let (n, sum) = residuals.clone().fold((0usize, 0.0), |(n, s), r| (n + 1, s + r));
    if n < 2 {
        return 1.0;
    }
    let mean = sum / n as f64;
    let var: f64 = residuals.clone().map(|r| (r - mean).powi(2)).sum();
    if var <= 0.0 {
        return 1.0;
    }
    let cov: f64 = residuals.clone().zip(residuals.skip(1)).map(|(a, b)| (a - mean) * (b - mean)).sum();
    let r1 = (cov / var).clamp(0.0, 0.95);
    (1.0 + r1) / (1.0 - r1)
}

/// Linear-interpolated quantile of sorted values; NaN when empty.
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let pos = q.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let i = pos.floor() as usize;
    let f = pos - i as f64;
    if i + 1 < sorted.len() {
        sorted[i] * (1.0 - f) + sorted[i + 1] * f
    } else {
        sorted[i]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn correlated_residuals_inflate_and_alternating_ones_do_not() {
        // Alternating signs: r₁ = −1 clamped to 0. A slow sine: r₁ near 1, clamped to 0.95.
        assert_eq!(correlation_inflation([1.0, -1.0, 1.0, -1.0, 1.0, -1.0].into_iter()), 1.0);
        let smooth: Vec<f64> = (0..200).map(|i| (f64::from(i) * 0.01).sin()).collect();
        assert!((correlation_inflation(smooth.iter().copied()) - 39.0).abs() < 1e-9);
        assert_eq!(correlation_inflation([2.0, 2.0, 2.0].into_iter()), 1.0);
        assert_eq!(correlation_inflation(std::iter::once(1.0)), 1.0);
        // The naive reference on a short series: r₁ = Σ(rᵢ − r̄)(rᵢ₊₁ − r̄) / Σ(rᵢ − r̄)².
        let r = [0.3, 0.5, 0.4, 0.1, -0.2, -0.4, -0.1, 0.2];
        let m = r.iter().sum::<f64>() / 8.0;
        let r1 =
            r.windows(2).map(|w| (w[0] - m) * (w[1] - m)).sum::<f64>() / r.iter().map(|v| (v - m).powi(2)).sum::<f64>();
        assert!((correlation_inflation(r.into_iter()) - (1.0 + r1) / (1.0 - r1)).abs() < 1e-12);
    }
}
