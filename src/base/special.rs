//! Special functions: the error function, the Gaussian-blurred step `Φ` and its density `φ`.

/// A step blurred by a Gaussian at `z` standard deviations inside the edge: `Φ(z)`, exactly
/// 0 or 1 beyond 5 σ.
pub fn blurred_step(z: f64) -> f64 {
    if z > 5.0 {
        1.0
    } else if z < -5.0 {
        0.0
    } else {
        0.5 * (1.0 + erf(z / std::f64::consts::SQRT_2))
    }
}

/// The standard normal density `φ(z)`, the derivative of [`blurred_step`] (up to its
/// approximation).
pub fn normal_density(z: f64) -> f64 {
    (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt()
}

/// `erf` (Abramowitz–Stegun 7.1.26, |error| < 1.5·10⁻⁷).
pub fn erf(x: f64) -> f64 {
    let t = 1.0 / (1.0 + 0.3275911 * x.abs());
    let y = 1.0
        - (((((1.061405429 * t - 1.453152027) * t) + 1.421413741) * t - 0.284496736) * t + 0.254829592)
            * t
            * (-x * x).exp();
    if x >= 0.0 {
        y
    } else {
        -y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn erf_matches_known_values() {
        for (x, e) in [(0.0, 0.0), (0.5, 0.520_499_877_8), (1.0, 0.842_700_792_9), (2.0, 0.995_322_265_0)] {
            assert!((erf(x) - e).abs() < 2e-7, "erf({x}) = {}", erf(x));
            assert!((erf(-x) + e).abs() < 2e-7);
        }
        assert_eq!(blurred_step(6.0), 1.0);
        assert_eq!(blurred_step(-6.0), 0.0);
        assert!((blurred_step(0.0) - 0.5).abs() < 1e-7);
    }
}
