//! Step 3 of Figure 5.2: Gaussian smoothing.
//!
//! Separable convolution with `g(i) ∝ exp(−i² / 2σ²)`, `i ∈ [−k/2, k/2]`, normalised to 1, in
//! `f32` throughout (imageproc's blur truncates to the input type between its passes). The
//! border is mirrored without repeating the edge pixel (`…cb|abc…`, OpenCV's
//! `BORDER_REFLECT_101`), and `σ ≤ 0` takes OpenCV's default for the kernel size:
//! its fixed binomial kernels up to 7 taps, else `σ = 0.3·((k − 1)/2 − 1) + 0.8`.

use serde::{Deserialize, Serialize};

use crate::base::check::{self, Invalid};
use crate::base::grid::Plane;
use crate::base::simd::kernel;

/// The `[gaussian]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GaussianParams {
    /// Kernel size, px: odd, 1 (no smoothing) to 31.
    pub kernel_size: usize,
    /// Standard deviation, px; 0 takes OpenCV's default for the kernel size.
    pub sigma_px: f64,
}

impl GaussianParams {
    /// Range checks that the types cannot express; keys within the table.
    ///
    /// # Errors
    /// [`Invalid`] naming the first bad key.
    pub fn validate(&self) -> Result<(), Invalid> {
        let k = self.kernel_size;
        check::require(!k.is_multiple_of(2) && k <= 31, "kernel_size", k, "must be odd, 1 to 31")?;
        let sigma = self.sigma_px;
        check::require(sigma >= 0.0 && sigma.is_finite(), "sigma_px", sigma, "must be 0 or positive")?;
        Ok(())
    }
}

impl Default for GaussianParams {
    fn default() -> Self {
        GaussianParams { kernel_size: 5, sigma_px: 1.0 }
    }
}

/// The least spacing [`GaussianParams::noise_inflation`] sums over, px (a finer one would only
/// count more terms of the same correlation).
pub const LEAST_SPACING_PX: f64 = 0.01;

impl GaussianParams {
    /// The normalised 1-D kernel, `kernel_size` taps.
    pub fn kernel(&self) -> Vec<f32> {
        let k = self.kernel_size.max(1) | 1;
        // OpenCV's fixed small kernels for σ ≤ 0 (getGaussianKernel).
        if self.sigma_px <= 0.0 {
            match k {
                1 => return vec![1.0],
                3 => return vec![0.25, 0.5, 0.25],
                5 => return vec![0.0625, 0.25, 0.375, 0.25, 0.0625],
                7 => return vec![0.03125, 0.109375, 0.21875, 0.28125, 0.21875, 0.109375, 0.03125],
                _ => {}
            }
        }
        let sigma = if self.sigma_px > 0.0 { self.sigma_px } else { 0.3 * ((k as f64 - 1.0) * 0.5 - 1.0) + 0.8 };
        let half = (k / 2) as f64;
        let taps: Vec<f64> = (0..k)
            .map(|i| {
                let d = i as f64 - half;
                (-d * d / (2.0 * sigma * sigma)).exp()
            })
            .collect();
        let sum: f64 = taps.iter().sum();
        taps.iter().map(|t| (t / sum) as f32).collect()
    }

    /// How much the blur's own correlation inflates the variance of a mean of values read
    /// `spacing_px` apart along a line through white noise blurred by this kernel:
    /// `1 + 2·Σₖ ρ(k·spacing)`, `ρ(d) = Σⱼ wⱼ·wⱼ₊d / Σⱼ wⱼ²` the kernel's autocorrelation at
    /// integer `d` (linear between them, 0 beyond the kernel). 1 for a single tap (no blur) or
    /// a spacing of 0 or less or NaN (no such mean); a spacing below [`LEAST_SPACING_PX`] is
    /// taken as it.
    pub fn noise_inflation(&self, spacing_px: f64) -> f64 {
        let w: Vec<f64> = self.kernel().iter().map(|&t| f64::from(t)).collect();
        if spacing_px.is_nan() || spacing_px <= 0.0 || w.len() < 2 {
            return 1.0;
        }
        let spacing_px = spacing_px.max(LEAST_SPACING_PX);
        let energy: f64 = w.iter().map(|t| t * t).sum();
        let rho_at = |lag: usize| -> f64 { w.iter().zip(w.iter().skip(lag)).map(|(a, b)| a * b).sum::<f64>() / energy };
        let rho = |d: f64| -> f64 {
            let lag = d.floor() as usize;
            let f = d - lag as f64;
            rho_at(lag) * (1.0 - f) + rho_at(lag + 1) * f
        };
        let reach = w.len() as f64;
        let terms = (reach / spacing_px).ceil() as usize;
        1.0 + 2.0 * (1..=terms).map(|k| rho(k as f64 * spacing_px)).sum::<f64>()
    }
}

/// Index into `0..n` with the border mirrored (reflect-101).
#[inline]
pub(crate) fn reflect101(i: isize, n: usize) -> usize {
    let n = n as isize;
    if n == 1 {
        return 0;
    }
    let period = 2 * (n - 1);
    let mut j = i.rem_euclid(period);
    if j >= n {
        j = period - j;
    }
    j as usize
}

kernel! {
    /// `out[x] = Σₜ kₜ · rows[t][x]`. The kernel is symmetric, so taps are paired
    /// (`k₀(r₀ + r₄) + k₁(r₁ + r₃) + k₂r₂`), and 3 and 5 taps are unrolled into one pass.
    fn vertical_pass(kernel: &[f32], rows: &[&[f32]], out: &mut [f32]) {
        let w = out.len();
        match *rows {
            [r0, r1, r2] => {
                let (k0, k1) = (kernel[0], kernel[1]);
                for (x, o) in out.iter_mut().enumerate() {
                    *o = k0 * (r0[x] + r2[x]) + k1 * r1[x];
                }
            }
            [r0, r1, r2, r3, r4] => {
                let (r0, r1, r2, r3, r4) = (&r0[..w], &r1[..w], &r2[..w], &r3[..w], &r4[..w]);
                let (k0, k1, k2) = (kernel[0], kernel[1], kernel[2]);
                for x in 0..w {
                    out[x] = k0 * (r0[x] + r4[x]) + k1 * (r1[x] + r3[x]) + k2 * r2[x];
                }
            }
            _ => {
                out.fill(0.0);
                for (&k, row) in kernel.iter().zip(rows) {
                    for (o, &p) in out.iter_mut().zip(row.iter()) {
                        *o += k * p;
                    }
                }
            }
        }
    }
}

kernel! {
    /// `out[x] = Σₜ kₜ · padded[x + t]`, unrolled like `vertical_pass`.
    fn horizontal_pass(kernel: &[f32], padded: &[f32], out: &mut [f32]) {
        let w = out.len();
        match kernel.len() {
            3 => {
                let (k0, k1) = (kernel[0], kernel[1]);
                let (a, b, c) = (&padded[..w], &padded[1..w + 1], &padded[2..w + 2]);
                for x in 0..w {
                    out[x] = k0 * (a[x] + c[x]) + k1 * b[x];
                }
            }
            5 => {
                let (k0, k1, k2) = (kernel[0], kernel[1], kernel[2]);
                let (a, b, c, d, e) =
                    (&padded[..w], &padded[1..w + 1], &padded[2..w + 2], &padded[3..w + 3], &padded[4..w + 4]);
                for x in 0..w {
                    out[x] = k0 * (a[x] + e[x]) + k1 * (b[x] + d[x]) + k2 * c[x];
                }
            }
            _ => {
                out.fill(0.0);
                for (t, &k) in kernel.iter().enumerate() {
                    for (o, &p) in out.iter_mut().zip(&padded[t..t + w]) {
                        *o += k * p;
                    }
                }
            }
        }
    }
}

/// One output row of the blur at a time, so the intermediate is a single row that stays in L1
/// (shared by [`gaussian_blur`] and [`crate::vision::threshold::smooth_and_threshold`]):
/// 1. vertical pass of the source rows around `y` into `column_sums` (padded by `half`);
/// 2. mirror its ends (the vertical pass is per column, so this equals mirroring first);
/// 3. horizontal pass into the output row.
pub(crate) struct RowBlur {
    kernel: Vec<f32>,
    column_sums: Vec<f32>,
}

impl RowBlur {
    /// A blur of rows `width` wide.
    pub(crate) fn new(params: &GaussianParams, width: usize) -> Self {
        let kernel = params.kernel();
        let half = kernel.len() / 2;
        RowBlur { kernel, column_sums: vec![0f32; width + 2 * half] }
    }

    /// Whether the kernel is a single tap (no smoothing).
    pub(crate) fn is_identity(&self) -> bool {
        self.kernel.len() == 1
    }

    /// Row `y` of the blurred `src` into `out` (`src.width` values).
    pub(crate) fn blur_row(&mut self, src: &Plane, y: usize, out: &mut [f32]) {
        let (w, h) = (src.width, src.height);
        let half = self.kernel.len() / 2;
        let k = self.kernel.len();
        let mut rows: [&[f32]; 31] = [&[]; 31];
        for (t, r) in rows.iter_mut().take(k).enumerate() {
            *r = src.row(reflect101(y as isize + t as isize - half as isize, h));
        }
        vertical_pass(&self.kernel, &rows[..k], &mut self.column_sums[half..half + w]);
        for i in 0..half {
            self.column_sums[i] = self.column_sums[half + reflect101(i as isize - half as isize, w)];
            self.column_sums[half + w + i] = self.column_sums[half + reflect101((w + i) as isize, w)];
        }
        horizontal_pass(&self.kernel, &self.column_sums, out);
    }
}

/// Smooths `src` with the Gaussian of `params` (Figure 5.2, step 3).
pub fn gaussian_blur(src: &Plane, params: &GaussianParams) -> Plane {
    gaussian_blur_reusing(src, params, Vec::new())
}

/// [`gaussian_blur`] building its output in `buf`, the storage of an earlier plane.
pub fn gaussian_blur_reusing(src: &Plane, params: &GaussianParams, buf: Vec<f32>) -> Plane {
    let (w, h) = (src.width, src.height);
    let mut data = buf;
    if w == 0 || h == 0 || params.kernel().len() == 1 {
        data.clear();
        data.extend_from_slice(&src.data);
        return Plane { width: w, height: h, data };
    }
    // Every value is overwritten below: a reused buffer of the right size is not cleared.
    data.resize(w * h, 0.0);

    let mut blur = RowBlur::new(params, w);
    for y in 0..h {
        blur.blur_row(src, y, &mut data[y * w..(y + 1) * w]);
    }
    Plane { width: w, height: h, data }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Direct 2-D convolution with the outer-product kernel: the naive reference.
    fn naive_blur(src: &Plane, params: &GaussianParams) -> Plane {
        let k = params.kernel();
        let half = (k.len() / 2) as isize;
        let mut out = Plane::new(src.width, src.height);
        for y in 0..src.height {
            for x in 0..src.width {
                let mut acc = 0f64;
                for (j, &kj) in k.iter().enumerate() {
                    for (i, &ki) in k.iter().enumerate() {
                        let sx = reflect101(x as isize + i as isize - half, src.width);
                        let sy = reflect101(y as isize + j as isize - half, src.height);
                        acc += (ki * kj) as f64 * src.at(sx, sy) as f64;
                    }
                }
                out.data[y * src.width + x] = acc as f32;
            }
        }
        out
    }

    #[test]
    fn kernel_sums_to_one_and_matches_opencv_default_sigma() {
        let p = GaussianParams { kernel_size: 5, sigma_px: 0.0 };
        let k = p.kernel();
        assert!((k.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        // OpenCV getGaussianKernel(5, 0) = [0.0625, 0.25, 0.375, 0.25, 0.0625].
        for (a, b) in k.iter().zip([0.0625, 0.25, 0.375, 0.25, 0.0625]) {
            assert!((a - b).abs() < 1e-6, "{k:?}");
        }
    }

    /// The inflation against the naive reference: white noise blurred by the kernel, the
    /// variance of means of `n` = 40 values `spacing` apart along its rows against a single
    /// value's, over 560 to 1 190 overlapping windows. Within 10 %: the windows' sampling
    /// error is a few per cent, and the mean over a finite `n` reads 2.6 % (5 taps) to about
    /// 6 % (9 taps) below the infinite sum; measured 1.007, 1.048, 0.969 and 1.004 of it.
    #[test]
    fn the_noise_inflation_matches_blurred_white_noise() {
        let (w, h, n) = (400usize, 300usize, 40usize);
        let mut rng = crate::base::rng::Rng::new(11);
        let noise = Plane::from_vec(w, h, (0..w * h).map(|_| rng.gaussian() as f32).collect()).unwrap();
        for (params, spacing) in [
            (GaussianParams { kernel_size: 5, sigma_px: 1.0 }, 1usize),
            (GaussianParams { kernel_size: 5, sigma_px: 1.0 }, 2),
            (GaussianParams { kernel_size: 9, sigma_px: 2.0 }, 1),
            (GaussianParams { kernel_size: 5, sigma_px: 0.0 }, 1),
        ] {
            let blurred = gaussian_blur(&noise, &params);
            let (mut singles, mut means) = (Vec::new(), Vec::new());
            for y in (10..h - 10).step_by(4) {
                for x0 in (10..w - 10 - n * spacing).step_by(n * spacing / 2 + 1) {
                    let values: Vec<f64> = (0..n).map(|k| f64::from(blurred.at(x0 + k * spacing, y))).collect();
                    singles.push(values[0]);
                    means.push(values.iter().sum::<f64>() / n as f64);
                }
            }
            let var = |v: &[f64]| crate::base::stats::mean_std(v).1.expect("two values or more").powi(2);
            let measured = var(&means) * n as f64 / var(&singles);
            let inflation = params.noise_inflation(spacing as f64);
            assert!(
                (measured / inflation - 1.0).abs() < 0.1,
                "{params:?} spacing {spacing}: {measured} vs {inflation}"
            );
        }
        let one_tap = GaussianParams { kernel_size: 1, sigma_px: 1.0 };
        assert_eq!(one_tap.noise_inflation(1.0), 1.0);
        assert_eq!(one_tap.noise_inflation(0.25), 1.0);
        let p = GaussianParams::default();
        assert_eq!(p.noise_inflation(0.0), 1.0);
        assert_eq!(p.noise_inflation(f64::NAN), 1.0);
        assert_eq!(p.noise_inflation(f64::INFINITY), 1.0);
        // A spacing far below a pixel is summed at the least spacing (finite, no endless sum).
        assert_eq!(p.noise_inflation(1e-300), p.noise_inflation(LEAST_SPACING_PX));
    }

    #[test]
    fn reflect101_mirrors_without_repeating_the_edge() {
        let idx: Vec<usize> = (-3..8).map(|i| reflect101(i, 5)).collect();
        assert_eq!(idx, vec![3, 2, 1, 0, 1, 2, 3, 4, 3, 2, 1]);
    }

    #[test]
    fn blurred_step_keeps_its_half_level_at_the_edge() {
        // A step from 0 to 200 between columns 9 and 10: symmetric smoothing keeps the
        // 100 level exactly half-way between them, so edge positions are not biased.
        let w = 20;
        let src = Plane::from_vec(w, 8, (0..w * 8).map(|i| if i % w >= 10 { 200.0 } else { 0.0 }).collect()).unwrap();
        let out = gaussian_blur(&src, &GaussianParams::default());
        let a = out.at(9, 4);
        let b = out.at(10, 4);
        assert!(((a + b) / 2.0 - 100.0).abs() < 1e-3, "{a} {b}");
    }

    /// The AVX2 copies of the kernels against the portable ones.
    #[cfg(target_arch = "x86_64")]
    mod avx2 {
        use super::super::*;
        use proptest::prelude::*;

        /// `n` pseudo-random intensities 0 to 256 with fractions, as a blurred plane holds.
        fn random_row(n: usize, seed: u64) -> Vec<f32> {
            let mut s = seed;
            (0..n)
                .map(|_| {
                    s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                    (s >> 40) as f32 / 65536.0
                })
                .collect()
        }

        fn bits(v: &[f32]) -> Vec<u32> {
            v.iter().map(|v| v.to_bits()).collect()
        }

        proptest! {
            /// Both passes bit for bit, for every kernel size (the unrolled 3 and 5 taps and
            /// the general loop).
            #[test]
            fn passes_equal_portable(w in 1usize..100, k in 0usize..5, sigma in 0.0f64..3.0, seed in any::<u64>()) {
                if !crate::base::simd::cpu_has_avx2() {
                    eprintln!("AVX2 side skipped: this CPU lacks AVX2");
                    return Ok(());
                }
                let kernel = GaussianParams { kernel_size: 2 * k + 1, sigma_px: sigma }.kernel();
                let rows: Vec<Vec<f32>> = (0..kernel.len() as u64).map(|t| random_row(w, seed ^ t)).collect();
                let rows: Vec<&[f32]> = rows.iter().map(|r| r.as_slice()).collect();
                let padded = random_row(w + kernel.len() - 1, seed);
                let (mut portable, mut avx2) = (vec![0f32; w], vec![0f32; w]);
                vertical_pass::portable(&kernel, &rows, &mut portable);
                // SAFETY: the CPU has the features the AVX2 copy is compiled for (checked above).
                unsafe { vertical_pass::avx2(&kernel, &rows, &mut avx2) };
                prop_assert_eq!(bits(&portable), bits(&avx2));
                horizontal_pass::portable(&kernel, &padded, &mut portable);
                // SAFETY: as above.
                unsafe { horizontal_pass::avx2(&kernel, &padded, &mut avx2) };
                prop_assert_eq!(bits(&portable), bits(&avx2));
            }
        }
    }

    proptest! {
        #[test]
        fn separable_blur_equals_naive_2d(w in 1usize..24, h in 1usize..24, k in 0usize..4, sigma in 0.0f64..3.0, seed in any::<u64>()) {
            let params = GaussianParams { kernel_size: 2 * k + 1, sigma_px: sigma };
            let mut s = seed;
            let data = (0..w * h).map(|_| { s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); (s >> 56) as f32 }).collect();
            let src = Plane::from_vec(w, h, data).unwrap();
            let fast = gaussian_blur(&src, &params);
            let slow = naive_blur(&src, &params);
            for (a, b) in fast.data.iter().zip(&slow.data) {
                prop_assert!((a - b).abs() < 1e-3, "{} vs {}", a, b);
            }
        }
    }
}
