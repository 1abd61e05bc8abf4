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
//! over the root mean square of the same rank among as many draws of a standard normal's
//! `|z|` (unbiased in `s²` at every count; robust to the few readings the filter still let
//! through). A sustained change of width starts the trend again. The readings' own share of it is the
//! median of their `u²` (the same window); the excess, `s² − median(u²)` where positive, is
//! added in quadrature to every reading's width uncertainty (and so to its centre's, as half
//! of it). On sources that no lossy codec touched it is not applied: there the stated `u` is
//! what the fit shows, and a bead's real change from frame to frame is not an error.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

/// Accepted readings of the bead the trend line goes through (about a second of video): a
/// codec's error carried over several frames is scatter about it, where a line through fewer
/// follows that error (9: 10 of 18 video recordings within 90 to 98 % at ±2u, 30: 14).
pub const TREND_READINGS: usize = 30;
/// Fewest readings for a trend line (a line through fewer has too little spread to judge by).
pub const MIN_TREND_READINGS: usize = 4;
/// Residuals the scatter is taken over: the recording's latest (about a second of video).
pub const SCALE_RESIDUALS: usize = 30;
/// Fewest residuals before there is an excess.
pub const MIN_SCALE_RESIDUALS: usize = 3;
/// The quantile of `|r|` the scatter is read at.
pub const SCALE_QUANTILE: f64 = 0.8;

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
        abs_r.sort_by(f64::total_cmp);
        u2.sort_by(f64::total_cmp);
        let rank = scale_rank(abs_r.len());
        let s2 = abs_r[rank].powi(2) / half_normal_order_square(abs_r.len(), rank);
        let own = crate::base::stats::quantile(&u2, 0.5);
        (s2 - own).max(0.0).sqrt()
    }

    /// A reading the filter accepted when it came (`u_px` its stated uncertainty, without this
    /// term): its residual from the trend joins the scatter, and the reading joins the trend.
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

    /// A new bead, or a sustained change of the bead's width (a step the filter took as the
    /// new normal, which a line through the readings before it would count as scatter): the
    /// trend starts again (the recording's residuals stay: the codec's error is the
    /// recording's).
    pub fn restart_trend(&mut self) {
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
        // Times from the oldest reading's: readings all at one time give a spread of exactly 0
        // (about their mean in absolute time it would be a rounding error's).
        let t0 = self.trend[0].time_s;
        let t_mean = self.trend.iter().map(|r| r.time_s - t0).sum::<f64>() / nf;
        // A time from the trend's mean time.
        let centred = |t: f64| t - t0 - t_mean;
        let w_mean = self.trend.iter().map(|r| r.width_px).sum::<f64>() / nf;
        let stt: f64 = self.trend.iter().map(|r| centred(r.time_s).powi(2)).sum();
        if stt.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return None;
        }
        let slope = self.trend.iter().map(|r| centred(r.time_s) * (r.width_px - w_mean)).sum::<f64>() / stt;
        let dt = centred(time_s);
        let predicted = w_mean + slope * dt;
        let spread = (1.0 + 1.0 / nf + dt * dt / stt).sqrt();
        Some((width_px - predicted) / spread)
    }
}

/// The rank (0-based, ascending) of the [`SCALE_QUANTILE`]-quantile among `n` values:
/// `⌊q·(n − 1)⌋`.
fn scale_rank(n: usize) -> usize {
    ((SCALE_QUANTILE * n.saturating_sub(1) as f64).floor() as usize).min(n.saturating_sub(1))
}

/// `E[Y₍ₖ₊₁₎²]`: the mean square of the value of 0-based rank `rank` among `n` draws of a
/// standard normal's `|z|`, so that that value squared over it is an unbiased estimate of
/// the variance at every `n` (the quantile's normal value alone is biased low by a few
/// values: by 57 % at 3 of them, 5 % at 30). Tabulated once for `n` up to
/// [`SCALE_RESIDUALS`], by the midpoint rule on the order statistic's density.
fn half_normal_order_square(n: usize, rank: usize) -> f64 {
    static TABLE: std::sync::OnceLock<Vec<f64>> = std::sync::OnceLock::new();
    let table = TABLE.get_or_init(|| (0..=SCALE_RESIDUALS).map(|n| order_square(n, scale_rank(n))).collect());
    match table.get(n) {
        Some(&v) if scale_rank(n) == rank => v,
        _ => order_square(n, rank),
    }
}

/// [`half_normal_order_square`] computed: `∫ y²·f₍ₖ₊₁₎(y) dy` over `0..8` with
/// `f₍ⱼ₎(y) = n!/((j − 1)!(n − j)!)·G^(j−1)·(1 − G)^(n−j)·g`, `G(y) = erf(y/√2)`,
/// `g(y) = 2φ(y)`; 1 for no values.
fn order_square(n: usize, rank: usize) -> f64 {
    use crate::base::special::{erf, normal_density};
    if n == 0 {
        return 1.0;
    }
    let j = rank + 1;
    let ln_factorial = |m: usize| (1..=m).map(|i| (i as f64).ln()).sum::<f64>();
    let ln_c = ln_factorial(n) - ln_factorial(j - 1) - ln_factorial(n - j);
    const STEPS: usize = 1600;
    const TOP: f64 = 8.0;
    let dy = TOP / STEPS as f64;
    (0..STEPS)
        .map(|i| {
            let y = (i as f64 + 0.5) * dy;
            let g = erf(y / std::f64::consts::SQRT_2).clamp(0.0, 1.0);
            let ln_f = ln_c + (j - 1) as f64 * g.ln() + (n - j) as f64 * (1.0 - g).ln();
            let f = if ln_f.is_finite() { ln_f.exp() } else { 0.0 };
            y * y * f * 2.0 * normal_density(y) * dy
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::rng::Rng;

    /// A standard normal draw by Box–Muller (`Rng::normal`'s sum of four uniforms has no
    /// tails beyond 3.5, and the scatter is read in the tail).
    fn gauss(rng: &mut Rng) -> f64 {
        let (u1, u2) = (rng.uniform().max(f64::MIN_POSITIVE), rng.uniform());
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    /// Readings at 30 frames/s of a bead whose width ramps by `slope_px_per_s`, with white
    /// noise of `noise_px`, each stating `stated_px`: the excess after `frames` of them.
    fn excess(seed: u64, frames: usize, slope_px_per_s: f64, noise_px: f64, stated_px: f64) -> f64 {
        let mut rng = Rng::new(seed);
        let mut s = ReadingScatter::default();
        for i in 0..frames {
            let t = i as f64 / 30.0;
            s.accept(t, 60.0 + slope_px_per_s * t + noise_px * gauss(&mut rng), stated_px);
        }
        s.excess_u_px()
    }

    /// White scatter beyond the stated uncertainties (0.1 to 0.2 px, varying from reading to
    /// reading) is found: over 200 recordings of 120 readings, the mean of the excess squared
    /// within 5 % of the truth's and 70 % of them within 30 % (measured 153: the 0.8-quantile
    /// of 30 residuals has a relative standard error of about 16 %, which the subtraction of
    /// the stated share makes about 25 % of the excess); a ramp (a trend) adds nothing. The
    /// stated share matters here: left in, the excess would read 25 % high.
    #[test]
    fn the_excess_is_the_scatter_beyond_the_stated_uncertainty() {
        let noise: f64 = 0.25;
        let mut square_sum = 0.0;
        let mut within = 0;
        let mut truth2_sum = 0.0;
        for seed in 1..=200 {
            let (flat, median_u2) = excess_varying(seed, 0.0, noise);
            let (ramp, _) = excess_varying(seed, 10.0, noise);
            assert!((ramp - flat).abs() < 1e-9, "seed {seed}: ramp {ramp}, flat {flat}");
            let truth2 = noise * noise - median_u2;
            square_sum += flat * flat;
            truth2_sum += truth2;
            within += usize::from((flat / truth2.sqrt() - 1.0).abs() < 0.3);
        }
        let ratio = square_sum / truth2_sum;
        assert!((ratio - 1.0).abs() < 0.05, "mean square ratio {ratio}");
        assert!(within >= 140, "{within} of 200 within 30 %");
    }

    /// Readings of total scatter `noise_px` (a ramp of `slope_px_per_s`) whose stated
    /// uncertainties run from 0.1 to 0.2 px: the excess after 120, and the median of the last
    /// 30 stated squares.
    fn excess_varying(seed: u64, slope_px_per_s: f64, noise_px: f64) -> (f64, f64) {
        let mut rng = Rng::new(seed);
        let mut s = ReadingScatter::default();
        for i in 0..120 {
            let t = i as f64 / 30.0;
            let stated = 0.1 + 0.1 * ((i * 7) % 11) as f64 / 10.0;
            s.accept(t, 60.0 + slope_px_per_s * t + noise_px * gauss(&mut rng), stated);
        }
        let mut u2: Vec<f64> = s.residuals.iter().map(|r| r.u_px * r.u_px).collect();
        u2.sort_by(f64::total_cmp);
        (s.excess_u_px(), crate::base::stats::quantile(&u2, 0.5))
    }

    /// The order statistic's mean square makes the scatter unbiased at every count: over 20 000
    /// draws of `n` standard normals, the mean of the rank's value squared over it is within
    /// 2 % of 1 for `n` of 3, 4, 10 and 30; it matches a naive Monte Carlo of the same rank.
    #[test]
    fn the_scatter_is_unbiased_at_few_residuals() {
        let mut rng = Rng::new(7);
        for n in [3, 4, 10, 30] {
            let rank = scale_rank(n);
            let norm = half_normal_order_square(n, rank);
            let mut sum = 0.0;
            for _ in 0..20_000 {
                let mut v: Vec<f64> = (0..n).map(|_| gauss(&mut rng).abs()).collect();
                v.sort_by(f64::total_cmp);
                sum += v[rank].powi(2);
            }
            let mean = sum / 20_000.0;
            assert!((mean / norm - 1.0).abs() < 0.02, "n {n}: Monte Carlo {mean} vs {norm}");
        }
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

    /// Too few readings give no excess; a restart (a new bead, a step) starts the trend again
    /// but keeps the recording's residuals.
    #[test]
    fn a_restart_clears_the_trend_not_the_scatter() {
        let mut s = ReadingScatter::default();
        for i in 0..(MIN_TREND_READINGS + MIN_SCALE_RESIDUALS - 1) {
            s.accept(i as f64, 60.0 + if i % 2 == 0 { 1.0 } else { -1.0 }, 0.01);
        }
        assert_eq!(s.excess_u_px(), 0.0, "one residual short");
        s.accept(10.0, 61.0, 0.01);
        let before = s.excess_u_px();
        assert!(before > 0.5, "{before}");
        s.restart_trend();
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

    /// Readings all at one time (a burst of duplicated timestamps, at a time far from 0) give
    /// no residual: their spread in time is exactly 0, not a rounding error's.
    #[test]
    fn readings_at_one_time_give_no_residual() {
        let mut s = ReadingScatter::default();
        let t = 1_769_373_184.93;
        for w in [60.0, 60.4, 59.7, 60.2, 59.9] {
            s.trend.push_back(Reading { time_s: t, width_px: w });
        }
        assert_eq!(s.residual(t + 0.033, 60.0), None);
    }

    /// A resumed run carries the scatter on: its state through JSON (as `RunState` keeps it)
    /// gives the same excess now and after more readings.
    #[test]
    fn the_scatter_resumes_from_its_saved_state() {
        let mut rng = Rng::new(3);
        let mut s = ReadingScatter::default();
        let feed = |s: &mut ReadingScatter, from: usize, to: usize, rng: &mut Rng| {
            for i in from..to {
                s.accept(i as f64 / 30.0, 60.0 + 0.3 * gauss(rng), 0.1);
            }
        };
        feed(&mut s, 0, 50, &mut rng);
        let mut resumed: ReadingScatter = serde_json::from_str(&serde_json::to_string(&s).unwrap()).unwrap();
        assert!(s.excess_u_px() > 0.0);
        assert_eq!(resumed.excess_u_px(), s.excess_u_px());
        let mut rng2 = Rng::new(4);
        let mut rng3 = Rng::new(4);
        feed(&mut s, 50, 80, &mut rng2);
        feed(&mut resumed, 50, 80, &mut rng3);
        assert_eq!(resumed.excess_u_px(), s.excess_u_px());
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
