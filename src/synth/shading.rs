//! The bead's shading, shared by both synthetic renderers: the image-space scene
//! ([`super::SynthScene`], positions in frame px) and the ray-cast robot deposition
//! ([`super::deposition::DepositionScene`], positions on the substrate in mm).
//!
//! Brightness is in working units, the 8-bit gray level of the visible camera (the infrared
//! camera's 14-bit counts are made from it by [`nit_counts`]). Over a textured substrate
//! `S(a, b) = 35 + 4·sin(a·f_a)·cos(b·f_b)` a bead point `off` from its centerline, of half
//! width `h`, covers the background with the weight `e = Φ((h − |off|)/σ)` (a step blurred by
//! the optics). The current bead glows with its heat, `190·g·exp(−behind/L)` at `behind` from
//! the pool (`L` the cooling length, `g` the afterglow once the arc is off), shaped by a dome
//! `1 − 0.1·min(r², 1)` (`r = off/h`). The arc's glare falls off as `A/(1 + ρ²/ρ₀²)` around
//! the pool. The sensor adds read plus shot noise, `(1.5 + 0.24·√v)·N(0, 1)`.
//!
//! Each function keeps the order of its arithmetic: the renderers' outputs are compared byte
//! for byte with earlier recordings.

use crate::base::rng::Rng;
use crate::base::special::blurred_step;

/// The substrate's mean level, working units.
pub const SUBSTRATE_LEVEL: f64 = 35.0;
/// Amplitude of the substrate's texture around its mean, working units.
pub const TEXTURE_AMPLITUDE: f64 = 4.0;
/// Substrate texture frequencies across and along the frame, rad/px.
pub const TEXTURE_RAD_PER_PX: [f64; 2] = [0.05, 0.031];
/// Substrate texture frequencies along base x and y, rad/mm (about [`TEXTURE_RAD_PER_PX`] at
/// the Xiris' 55 µm per pixel).
pub const TEXTURE_RAD_PER_MM: [f64; 2] = [0.9, 0.55];
/// The bead's glow at the pool, working units.
pub const HOT_GLOW: f64 = 190.0;
/// Distance behind the pool over which the bead's glow falls by 1/e, mm.
pub const COOLING_LENGTH_MM: f64 = 27.7;
/// How much darker the current bead's edges are than its crest, a share of its glow.
pub const DOME_FALLOFF: f64 = 0.1;
/// How much darker an earlier layer's bead is between crests than on them, a share.
pub const UNDER_DOME_FALLOFF: f64 = 0.6;
/// The share of the light left when the arc is off: no reflected arc light, only the beads'
/// own glow.
pub const ARC_OFF_LIGHT: f64 = 0.12;
/// The bead's glow right after the arc goes off, a share of [`HOT_GLOW`]; it then fades with a
/// time constant of 1 s ([`afterglow`]).
pub const AFTERGLOW_LEVEL: f64 = 0.3;
/// A cooled bead on the visible camera, over the substrate, working units: it still reflects
/// arc light.
pub const COOL_GLOW_VISIBLE: f64 = 25.0;
/// A cooled bead on the infrared camera, over the substrate, working units: its emission,
/// ∝ T⁴, has fallen almost to the substrate's.
pub const COOL_GLOW_INFRARED: f64 = 8.0;
/// The last bead of a robot layer, still warm (the W2 contrast), over the substrate, working
/// units.
pub const WARM_GLOW_VISIBLE: f64 = 55.0;
/// Radius of the arc glare's core around the pool, mm.
pub const GLARE_RADIUS_MM: f64 = 2.8;
/// Glare at the pool of a short-circuit flash, working units: it saturates most of the frame.
pub const FLASH_GLARE: f64 = 16000.0;
/// Glare at the pool of the image-space scene's arc at full CMT flicker, working units.
pub const FLICKERING_GLARE: f64 = 400.0;
/// Glare at the pool of the robot deposition's arc (no flicker), working units.
pub const STEADY_GLARE: f64 = 300.0;
/// Sensor read noise, standard deviation, working units.
pub const READ_NOISE: f64 = 1.5;
/// Sensor shot noise: its standard deviation over the square root of the level.
pub const SHOT_NOISE_GAIN: f64 = 0.24;
/// The infrared camera's dark level, counts.
pub const NIT_DARK_COUNTS: f64 = 800.0;
/// The infrared camera's counts per working unit.
pub const NIT_COUNTS_PER_UNIT: f64 = 60.0;
/// The infrared camera's full scale, counts (14 bits).
pub const NIT_FULL_SCALE: f64 = 16383.0;

/// The shading of one renderer, all lengths in the unit its positions are in (frame px for
/// the image-space scene, substrate mm for the ray caster).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BeadShading {
    /// Substrate texture frequencies along the two position axes, rad per length unit.
    pub texture_rad: [f64; 2],
    /// The optics' blur of an edge, standard deviation σ, length unit.
    pub edge_blur: f64,
    /// The cooling length `L` ([`COOLING_LENGTH_MM`]), length unit.
    pub cooling_length: f64,
    /// The glare's core radius `ρ₀` ([`GLARE_RADIUS_MM`]), length unit.
    pub glare_radius: f64,
}

impl BeadShading {
    /// Shading in frame pixels, for a camera of `mm_per_px` on the substrate whose optics blur
    /// an edge by `edge_blur_px`.
    pub fn in_pixels(mm_per_px: f64, edge_blur_px: f64) -> Self {
        BeadShading {
            texture_rad: TEXTURE_RAD_PER_PX,
            edge_blur: edge_blur_px,
            cooling_length: COOLING_LENGTH_MM / mm_per_px,
            glare_radius: GLARE_RADIUS_MM / mm_per_px,
        }
    }

    /// Shading on the substrate in mm, for a camera of `mm_per_px` whose optics blur an edge
    /// by `edge_blur_px`.
    pub fn on_substrate(mm_per_px: f64, edge_blur_px: f64) -> Self {
        BeadShading {
            texture_rad: TEXTURE_RAD_PER_MM,
            edge_blur: edge_blur_px * mm_per_px,
            cooling_length: COOLING_LENGTH_MM,
            glare_radius: GLARE_RADIUS_MM,
        }
    }

    /// The bare substrate at position `(a, b)`, working units (before the light level).
    pub fn substrate(&self, a: f64, b: f64) -> f64 {
        SUBSTRATE_LEVEL + TEXTURE_AMPLITUDE * ((a * self.texture_rad[0]).sin() * (b * self.texture_rad[1]).cos())
    }

    /// The weight (0 to 1) with which a bead of half width `half` covers a point `off` from its
    /// centerline: 0.5 on the true edge.
    pub fn coverage(&self, half: f64, off: f64) -> f64 {
        blurred_step((half - off.abs()) / self.edge_blur)
    }

    /// The current bead's glow `behind` the pool (≥ 0), with `afterglow` of it left
    /// (1 with the arc on), working units.
    pub fn hot_glow(&self, behind: f64, afterglow: f64) -> f64 {
        HOT_GLOW * afterglow * (-behind / self.cooling_length).exp()
    }

    /// The arc's glare of amplitude `amplitude` at `(dx, dy)` from the pool, working units.
    pub fn glare(&self, amplitude: f64, dx: f64, dy: f64) -> f64 {
        amplitude / (1.0 + (dx * dx + dy * dy) / (self.glare_radius * self.glare_radius))
    }
}

/// A bead's dome: its brightness across it, 1 on the centerline, `1 − falloff` at and beyond
/// the edges; `r` is the offset over the half width.
pub fn dome(r: f64, falloff: f64) -> f64 {
    1.0 - falloff * (r * r).min(1.0)
}

/// A rounded bead's brightness across it, a share of its glow: the dome times
/// `(1 − k) + k·√(1 − r²)` (`k` = `rounding`, 0 the dome alone, 1 a half-round cap whose
/// brightness falls to the substrate's at the toes), 0 beyond the toes (`|r| > 1`).
pub fn rounded_shape(r: f64, rounding: f64) -> f64 {
    if r.abs() > 1.0 {
        return 0.0;
    }
    dome(r, DOME_FALLOFF) * ((1.0 - rounding) + rounding * (1.0 - r * r).max(0.0).sqrt())
}

/// Nodes of the quadrature in [`blurred_rounded_shape`].
const ROUNDED_NODES: usize = 48;
/// Beyond this many σ from a toe the optics' blur is left out.
const ROUNDED_REACH_SIGMA: f64 = 5.0;

/// [`rounded_shape`] of a bead of half width `half`, seen through optics of blur `sigma` (a
/// Gaussian across the edge), at `u` inside the nearer toe (negative outside; `u`, `half` and
/// `sigma` in one unit): `∫ shape(t)·G_σ(u − t) dt` over the bead, `t` from the toe. Taken
/// as `t = τ²` so that the `√t` onset at the toe integrates smoothly.
pub fn blurred_rounded_shape(u: f64, half: f64, sigma: f64, rounding: f64) -> f64 {
    let reach = ROUNDED_REACH_SIGMA * sigma;
    let shape_at = |t: f64| rounded_shape(1.0 - t / half, rounding);
    if u <= -reach {
        return 0.0;
    }
    if u >= reach && u + reach <= 2.0 * half {
        return shape_at(u);
    }
    let tau_min = (u - reach).max(0.0).sqrt();
    let tau_max = (u + reach).min(2.0 * half).max(0.0).sqrt();
    let d_tau = (tau_max - tau_min) / ROUNDED_NODES as f64;
    let norm = 1.0 / (sigma * (2.0 * std::f64::consts::PI).sqrt());
    let mut sum = 0.0;
    for i in 0..ROUNDED_NODES {
        let tau = tau_min + (i as f64 + 0.5) * d_tau;
        let t = tau * tau;
        let z = (u - t) / sigma;
        sum += shape_at(t) * (-0.5 * z * z).exp() * 2.0 * tau;
    }
    sum * d_tau * norm
}

/// The current bead's level: `base` (the substrate under it) plus its `glow` shaped by the
/// dome at `r` (offset over half width), working units.
pub fn bead_level(base: f64, glow: f64, r: f64) -> f64 {
    base + glow * dome(r, DOME_FALLOFF)
}

/// `level` laid over `background` with the coverage weight `e` (0 to 1).
pub fn cover(background: f64, level: f64, e: f64) -> f64 {
    background * (1.0 - e) + level * e
}

/// The light level: 1 with the arc on, [`ARC_OFF_LIGHT`] without it.
pub fn light_level(arc_on: bool) -> f64 {
    if arc_on {
        1.0
    } else {
        ARC_OFF_LIGHT
    }
}

/// The share of the bead's glow left `off_s` seconds after the arc went off (with the arc on
/// the share is 1).
pub fn afterglow(off_s: f64) -> f64 {
    AFTERGLOW_LEVEL * (-off_s).exp()
}

/// `v` with the sensor's read and shot noise added, one normal draw from `rng`.
pub fn sensor_noise(v: f64, rng: &mut Rng) -> f64 {
    v + (READ_NOISE + SHOT_NOISE_GAIN * v.max(0.0).sqrt()) * rng.normal()
}

/// A working level as the visible camera's 8-bit gray.
pub fn gray8(v: f64) -> u8 {
    v.round().clamp(0.0, 255.0) as u8
}

/// A working level as the infrared camera's 14-bit counts.
pub fn nit_counts(v: f64) -> u16 {
    (NIT_DARK_COUNTS + NIT_COUNTS_PER_UNIT * v).round().clamp(0.0, NIT_FULL_SCALE) as u16
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_true_edge_is_half_covered() {
        // Φ comes from an erf good to 1.5·10⁻⁷.
        let s = BeadShading::in_pixels(0.05, 0.7);
        assert!((s.coverage(10.0, 10.0) - 0.5).abs() < 1e-6);
        assert!((s.coverage(10.0, -10.0) - 0.5).abs() < 1e-6);
        assert!(s.coverage(10.0, 0.0) > 0.999 && s.coverage(10.0, 20.0) < 0.001);
    }

    #[test]
    fn a_rounded_bead_meets_the_substrate_at_its_toe() {
        // Sharp: nothing beyond the toe, the cap's √ onset inside it.
        assert_eq!(rounded_shape(1.0 + 1e-9, 1.0), 0.0);
        assert!(rounded_shape(1.0 - 1e-9, 1.0) < 1e-3 && rounded_shape(0.9, 1.0) > 0.39);
        assert_eq!(rounded_shape(0.5, 0.0), dome(0.5, DOME_FALLOFF));
        // Blurred: a flat profile is half up on the toe (as the coverage is; a little more, as
        // the dome rises inside the toe), and a blur only spreads the profile around the toe.
        let flat_on_toe = blurred_rounded_shape(0.0, 60.0, 1.5, 0.0);
        assert!((flat_on_toe - 0.5 * dome(1.0, DOME_FALLOFF)).abs() < 5e-3, "{flat_on_toe}");
        for (u, sigma) in [(3.0, 0.5), (-2.0, 1.5), (0.5, 3.0)] {
            // A fine midpoint sum of the same convolution, in t directly.
            let n = 200_000;
            let (lo, hi) = (0.0, u + 8.0 * sigma);
            let dt = (hi - lo) / n as f64;
            let direct: f64 = (0..n)
                .map(|i| {
                    let t = lo + (i as f64 + 0.5) * dt;
                    let z = (u - t) / sigma;
                    rounded_shape(1.0 - t / 60.0, 1.0) * (-0.5 * z * z).exp()
                })
                .sum::<f64>()
                * dt
                / (sigma * (2.0 * std::f64::consts::PI).sqrt());
            let got = blurred_rounded_shape(u, 60.0, sigma, 1.0);
            assert!((got - direct).abs() < 2e-3, "u {u} σ {sigma}: {got} vs {direct}");
        }
    }

    #[test]
    fn both_units_describe_the_same_glow() {
        let gsd = 0.055;
        let (px, mm) = (BeadShading::in_pixels(gsd, 0.7), BeadShading::on_substrate(gsd, 0.7));
        let behind_mm = 10.0;
        assert!((px.hot_glow(behind_mm / gsd, 1.0) - mm.hot_glow(behind_mm, 1.0)).abs() < 1e-9);
        assert!((px.glare(300.0, 1.0 / gsd, 0.0) - mm.glare(300.0, 1.0, 0.0)).abs() < 1e-9);
        assert!((px.edge_blur * gsd - mm.edge_blur).abs() < 1e-15);
    }

    #[test]
    fn the_afterglow_fades_from_its_level() {
        assert_eq!(afterglow(0.0), AFTERGLOW_LEVEL);
        assert!((afterglow(1.0) - AFTERGLOW_LEVEL / std::f64::consts::E).abs() < 1e-12);
    }

    #[test]
    fn levels_quantise_to_each_camera() {
        assert_eq!((gray8(-3.0), gray8(12.4), gray8(300.0)), (0, 12, 255));
        assert_eq!((nit_counts(-20.0), nit_counts(1.0), nit_counts(1e6)), (0, 860, 16383));
    }

    #[test]
    fn noise_grows_with_the_level() {
        let spread = |v: f64| {
            let mut rng = Rng::new(7);
            let d: Vec<f64> = (0..4000).map(|_| sensor_noise(v, &mut rng) - v).collect();
            (d.iter().map(|e| e * e).sum::<f64>() / d.len() as f64).sqrt()
        };
        assert!((spread(0.0) - READ_NOISE).abs() < 0.1, "{}", spread(0.0));
        assert!((spread(100.0) - (READ_NOISE + 10.0 * SHOT_NOISE_GAIN)).abs() < 0.2, "{}", spread(100.0));
    }
}
