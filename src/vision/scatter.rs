//! The readings' own scatter on a lossy source (step 11's rows).
//!
//! A lossy codec moves an edge by an amount the frame's own fit cannot see (what is shared
//! along the edge is taken up by its line) and that differs from frame to frame, with runs
//! where the encoder carried a block over. [`codec`](crate::vision::codec) sizes it from its
//! trace at the block boundaries, but that trace counts late in a recording, and the error it
//! stands for is a different multiple of it from one recording to the next. What the error
//! does show is the readings' scatter beyond their stated uncertainties.
//!
//! [`ReadingScatter`] keeps a bead's last [`TREND_READINGS`] readings that the filter accepted
//! and predicts the next one from the straight line through them (by time: a wire-feed ramp
//! is a trend, not scatter). Each accepted reading's residual from that prediction, divided
//! by the prediction's own spread `√(1 + 1/n + (t − t̄)²/Sₜₜ)` (so that with independent
//! readings it has the readings' standard deviation), joins the last [`SCALE_RESIDUALS`]
//! residuals of the recording. Their scatter `s` is the [`SCALE_QUANTILE`]-quantile of `|r|`
//! over that quantile of a standard normal's `|z|` (robust to the few readings the filter
//! still let through and to a step's first frames). The readings' own share of it is the
//! median of their `u²` (the same window); the excess, `s² − median(u²)` where positive, is
//! added in quadrature to every reading's width uncertainty (and so to its centre's, as half
//! of it). On sources that no lossy codec touched it is not applied: there the stated `u` is
//! what the fit shows, and a bead's real change from frame to frame is not an error.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

/// Accepted readings of the bead the trend line goes through.
pub const TREND_READINGS: usize = 9;
/// Fewest readings for a trend line (a line through fewer has too little spread to judge by).
pub const MIN_TREND_READINGS: usize = 4;
/// Residuals the scatter is taken over: the recording's latest (about a second of video).
pub const SCALE_RESIDUALS: usize = 30;
/// Fewest residuals before there is an excess.
pub const MIN_SCALE_RESIDUALS: usize = 3;
/// The quantile of `|r|` the scatter is read at.
pub const SCALE_QUANTILE: f64 = 0.8;
/// The [`SCALE_QUANTILE`]-quantile of a standard normal's `|z|` (`Φ⁻¹(0.9)`).
const NORMAL_ABS_QUANTILE: f64 = 1.281_551_565_544_600_5;

/// One reading of the trend: its time, s, and width, px.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
struct Reading {
    time_s: f64,
    width_px: f64,
}

/// A residual from the trend (scaled to a reading's spread) and that reading's stated
/// uncertainty, px.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
struct Residual {
    r_px: f64,
    u_px: f64,
}

/// The bead's trend and the recording's latest residuals from it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ReadingScatter {
    /// The bead's latest accepted readings, oldest first.
    trend: VecDeque<Reading>,
    /// The recording's latest residuals, oldest first.
    residuals: VecDeque<Residual>,
}

impl ReadingScatter {
    /// The standard uncertainty each reading's width lacks, px: the latest readings' scatter
    /// about their bead's trend beyond their own stated uncertainties (0 until there are
    /// [`MIN_SCALE_RESIDUALS`] residuals, or where the scatter is no larger).
    pub fn excess_u_px(&self) -> f64 {
        if self.residuals.len() < MIN_SCALE_RESIDUALS {
            return 0.0;
        }
        let mut abs_r: Vec<f64> = self.residuals.iter().map(|r| r.r_px.abs()).collect();
        let mut u2: Vec<f64> = self.residuals.iter().map(|r| r.u_px * r.u_px).collect();
        let s = quantile(&mut abs_r, SCALE_QUANTILE) / NORMAL_ABS_QUANTILE;
        let own = quantile(&mut u2, 0.5);
        (s * s - own).max(0.0).sqrt()
    }

    /// A reading the filter accepted (`u_px` its stated uncertainty, without this term): its
    /// residual from the trend joins the scatter, and the reading joins the trend.
    pub fn accept(&mut self, time_s: f64, width_px: f64, u_px: f64) {
        if !(time_s.is_finite() && width_px.is_finite() && u_px.is_finite()) {
            return;
        }
        if let Some(r_px) = self.residual(time_s, width_px) {
            self.residuals.push_back(Residual { r_px, u_px });
            if self.residuals.len() > SCALE_RESIDUALS {
                self.residuals.pop_front();
            }
        }
        self.trend.push_back(Reading { time_s, width_px });
        if self.trend.len() > TREND_READINGS {
            self.trend.pop_front();
        }
    }

    /// A new bead: its trend starts again (the recording's residuals stay: the codec's error
    /// is the recording's).
    pub fn restart_bead(&mut self) {
        self.trend.clear();
    }

    /// `width_px` at `time_s` less the trend line's prediction, over the prediction's spread
    /// in readings' standard deviations; `None` with too few readings or all at one time.
    fn residual(&self, time_s: f64, width_px: f64) -> Option<f64> {
        let n = self.trend.len();
        if n < MIN_TREND_READINGS {
            return None;
        }
        let nf = n as f64;
        let t_mean = self.trend.iter().map(|r| r.time_s).sum::<f64>() / nf;
        let w_mean = self.trend.iter().map(|r| r.width_px).sum::<f64>() / nf;
        let stt: f64 = self.trend.iter().map(|r| (r.time_s - t_mean).powi(2)).sum();
        if stt.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return None;
        }
        let slope = self.trend.iter().map(|r| (r.time_s - t_mean) * (r.width_px - w_mean)).sum::<f64>() / stt;
        let dt = time_s - t_mean;
        let predicted = w_mean + slope * dt;
        let spread = (1.0 + 1.0 / nf + dt * dt / stt).sqrt();
        Some((width_px - predicted) / spread)
    }
}

/// The `q`-quantile of `values` (the nearest rank below, as the index `⌊q·(n − 1)⌋`), which
/// it sorts; 0 for none.
fn quantile(values: &mut [f64], q: f64) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    values.sort_by(f64::total_cmp);
    values[((q * (values.len() - 1) as f64).floor() as usize).min(values.len() - 1)]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::rng::Rng;

    /// Readings at 30 frames/s of a bead whose width ramps by `slope_px_per_s`, with white
    /// noise of `noise_px`, each stating `stated_px`: the excess after `frames` of them.
    fn excess(seed: u64, frames: usize, slope_px_per_s: f64, noise_px: f64, stated_px: f64) -> f64 {
        let mut rng = Rng::new(seed);
        let mut s = ReadingScatter::default();
        for i in 0..frames {
            let t = i as f64 / 30.0;
            s.accept(t, 60.0 + slope_px_per_s * t + noise_px * rng.normal(), stated_px);
        }
        s.excess_u_px()
    }

    /// White scatter beyond the stated uncertainty is found: over 200 recordings of 120
    /// readings, the mean within 5 % and 90 % of them within 30 % (the 0.8-quantile of 30
    /// residuals has a relative standard error of about 16 %); a ramp (a trend) adds nothing.
    #[test]
    fn the_excess_is_the_scatter_beyond_the_stated_uncertainty() {
        let (stated, noise): (f64, f64) = (0.05, 0.2);
        let truth = (noise * noise - stated * stated).sqrt();
        let ratios: Vec<f64> = (1..=200)
            .map(|seed| {
                let flat = excess(seed, 120, 0.0, noise, stated);
                let ramp = excess(seed, 120, 10.0, noise, stated);
                assert!((ramp - flat).abs() < 1e-9, "seed {seed}: ramp {ramp}, flat {flat}");
                flat / truth
            })
            .collect();
        let mean = ratios.iter().sum::<f64>() / 200.0;
        let within = ratios.iter().filter(|r| (*r - 1.0).abs() < 0.3).count();
        assert!((mean - 1.0).abs() < 0.05, "mean ratio {mean}");
        assert!(within >= 180, "{within} of 200 within 30 %");
    }

    /// Readings that scatter no more than they state get a small excess: over 200
    /// recordings, none on at least a third of them, and the excess's mean square under a
    /// fifth of their variance (their uncertainty grows by under 10 %).
    #[test]
    fn honest_readings_get_little() {
        let excesses: Vec<f64> = (1..=200).map(|seed| excess(seed, 120, 0.0, 0.1, 0.1)).collect();
        let none = excesses.iter().filter(|&&e| e == 0.0).count();
        let mean_square = excesses.iter().map(|e| e * e).sum::<f64>() / 200.0;
        assert!(none >= 67, "{none} of 200 without an excess");
        assert!(mean_square < 0.2 * 0.01, "mean square {mean_square} px²");
    }

    /// Too few readings give no excess; a new bead starts its trend again but keeps the
    /// recording's residuals.
    #[test]
    fn a_new_bead_restarts_the_trend_not_the_scatter() {
        let mut s = ReadingScatter::default();
        for i in 0..(MIN_TREND_READINGS + MIN_SCALE_RESIDUALS - 1) {
            s.accept(i as f64, 60.0 + if i % 2 == 0 { 1.0 } else { -1.0 }, 0.01);
        }
        assert_eq!(s.excess_u_px(), 0.0, "one residual short");
        s.accept(10.0, 61.0, 0.01);
        let before = s.excess_u_px();
        assert!(before > 0.5, "{before}");
        s.restart_bead();
        // The new bead, 20 px wider: no residual until its own trend has readings.
        for i in 0..MIN_TREND_READINGS {
            s.accept(20.0 + i as f64, 80.0, 0.01);
        }
        assert_eq!(s.excess_u_px(), before);
        // Non-finite readings are not taken.
        s.accept(f64::NAN, 80.0, 0.01);
        s.accept(30.0, f64::INFINITY, 0.01);
        assert_eq!(s.trend.len(), MIN_TREND_READINGS);
    }

    /// The residual is the prediction's error over its spread: a line through the trend,
    /// compared with a naive least-squares fit.
    #[test]
    fn the_residual_is_the_line_fits_prediction_error() {
        let mut s = ReadingScatter::default();
        let points = [(0.0, 10.0), (1.0, 11.5), (2.0, 11.0), (3.0, 13.0), (4.0, 13.5)];
        for &(t, w) in &points {
            s.trend.push_back(Reading { time_s: t, width_px: w });
        }
        // Naive: slope and intercept by the normal equations.
        let n = points.len() as f64;
        let (st, sw, stt, stw) =
            points.iter().fold((0.0, 0.0, 0.0, 0.0), |(a, b, c, d), &(t, w)| (a + t, b + w, c + t * t, d + t * w));
        let slope = (n * stw - st * sw) / (n * stt - st * st);
        let intercept = (sw - slope * st) / n;
        let t = 6.0;
        let centred_stt = stt - st * st / n;
        let spread = (1.0 + 1.0 / n + (t - st / n).powi(2) / centred_stt).sqrt();
        let want = (15.0 - (intercept + slope * t)) / spread;
        assert!((s.residual(t, 15.0).unwrap() - want).abs() < 1e-12);
    }
}
