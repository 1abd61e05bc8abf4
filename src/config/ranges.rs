//! The valid range of every numeric key, and the checks across keys that bound what a value
//! sizes (the Hough accumulator, the sub-pixel edge samples). `docs/config.md`, "Valid
//! ranges", lists the same table; a test keeps the two equal.
//!
//! The ranges are checked on the whole config as TOML (defaults included), before each
//! table's own checks, so a NaN, an infinity or a value far out of range is refused under its
//! own key, whatever key a table would check first.

use crate::base::check::Invalid;

/// One end of a range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Bound {
    /// The value itself is allowed.
    Closed(f64),
    /// Only values strictly beyond it are allowed.
    Open(f64),
}

/// The range of one numeric key (every element, for an array).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KeyRange {
    /// Dotted key, e.g. `hough.rho_resolution_px`; the rows of `[[robot.dh]]` are `robot.dh.a_mm`.
    pub key: &'static str,
    /// Lowest value.
    pub low: Bound,
    /// Highest value.
    pub high: Bound,
    /// Whole numbers only.
    pub integer: bool,
}

const fn r(key: &'static str, low: Bound, high: Bound) -> KeyRange {
    KeyRange { key, low, high, integer: false }
}

const fn int(key: &'static str, low: f64, high: f64) -> KeyRange {
    KeyRange { key, low: Bound::Closed(low), high: Bound::Closed(high), integer: true }
}

use Bound::{Closed as C, Open as O};

/// Every numeric key of the config and its range, in the order of `docs/config.md`.
pub const RANGES: &[KeyRange] = &[
    r("camera.focal_length_mm", O(0.0), C(10_000.0)),
    r("camera.pixel_size_um", O(0.0), C(1_000.0)),
    r("camera.distance_mm", O(0.0), C(100_000.0)),
    r("camera.principal_point_px", C(-100_000.0), C(100_000.0)),
    int("roi.x", 0.0, 100_000.0),
    int("roi.y", 0.0, 100_000.0),
    int("roi.width", 8.0, 100_000.0),
    int("roi.height", 8.0, 100_000.0),
    r("measure.c0_px", C(0.0), C(200_000.0)),
    r("measure.travel_direction_deg", C(-360.0), C(360.0)),
    r("measure.max_saturated_fraction", C(0.0), C(1.0)),
    r("measure.min_local_contrast", C(0.0), C(1.0)),
    r("measure.faint_edge_ratio", C(0.0), C(1.0)),
    r("measure.local_half_length_px", O(0.0), C(1_000.0)),
    r("gray.percentile", C(0.0), C(100.0)),
    r("gray.linear_range", C(0.0), C(65_535.0)),
    int("gray.saturation_level", 1.0, 65_535.0),
    int("gaussian.kernel_size", 1.0, 31.0),
    r("gaussian.sigma_px", C(0.0), C(100.0)),
    r("threshold.factor", O(0.0), C(100.0)),
    r("threshold.band_half_width_px", O(0.0), C(100_000.0)),
    r("canny.low_threshold", C(0.0), C(100_000.0)),
    r("canny.high_threshold", C(0.0), C(100_000.0)),
    r("hough.rho_resolution_px", C(0.01), C(1_000.0)),
    r("hough.theta_resolution_deg", C(0.001), C(90.0)),
    int("hough.vote_threshold", 0.0, 1_000_000.0),
    r("hough.vote_fraction", O(0.0), C(1.0)),
    r("hough.theta_window_deg", O(0.0), C(90.0)),
    int("hough.max_lines", 1.0, 10_000.0),
    r("lines.angle_tolerance_deg", O(0.0), C(90.0)),
    r("lines.merge_rho_px", C(0.0), C(100_000.0)),
    r("lines.merge_theta_deg", C(0.0), C(90.0)),
    r("width.min_width_px", C(0.0), C(100_000.0)),
    r("width.max_width_px", C(0.0), C(300_000.0)),
    r("width.support_half_length_px", C(0.0), C(100_000.0)),
    r("width.min_support", C(0.0), C(1.0)),
    r("subpixel.half_length_mm", O(0.0), C(1_000.0)),
    r("subpixel.step_px", C(0.01), C(1_000.0)),
    r("subpixel.search_px", C(1.0), C(50.0)),
    r("subpixel.max_residual_px", O(0.0), C(1_000.0)),
    int("subpixel.min_points", 0.0, 100_000.0),
    r("subpixel.model_u_px", C(0.0), C(1_000.0)),
    r("subpixel.unrefined_u_px", O(0.0), C(1_000.0)),
    r("subpixel.outside_px", O(0.0), C(10_000.0)),
    r("subpixel.inside_px", O(0.0), C(10_000.0)),
    r("subpixel.outside_share", O(0.0), C(2.0)),
    r("subpixel.inside_share", O(0.0), C(1.0)),
    r("subpixel.reach_share", C(0.0), C(0.5)),
    r("subpixel.slope_outside_share", O(0.0), C(2.0)),
    int("filter.queue_size", 1.0, 100_000.0),
    int("filter.sfilter_size", 1.0, 100_000.0),
    r("filter.outlier_tolerance_mm", O(0.0), C(1_000.0)),
    int("filter.warmup", 1.0, 100_000.0),
    r("filter.warmup_tolerance_mm", O(0.0), C(1_000.0)),
    r("filter.low_pass_alpha", O(0.0), C(1.0)),
    r("filter.min_uncertainty_mm", O(0.0), C(1_000.0)),
    r("joints.clock_offset_s", C(-1_000_000.0), C(1_000_000.0)),
    r("joints.max_gap_s", O(0.0), C(1_000_000.0)),
    r("robot.dh.a_mm", C(-100_000.0), C(100_000.0)),
    r("robot.dh.alpha_deg", C(-360.0), C(360.0)),
    r("robot.dh.d_mm", C(-100_000.0), C(100_000.0)),
    r("robot.dh.theta_offset_deg", C(-360.0), C(360.0)),
    r("robot.dh.theta_sign", C(-1.0), C(1.0)),
    r("hand_eye.translation_mm", C(-100_000.0), C(100_000.0)),
    r("hand_eye.rpy_deg", C(-360.0), C(360.0)),
    r("tcp.translation_mm", C(-100_000.0), C(100_000.0)),
    r("tcp.rpy_deg", C(-360.0), C(360.0)),
    r("substrate.point_mm", C(-1_000_000.0), C(1_000_000.0)),
    r("substrate.normal", C(-1_000_000.0), C(1_000_000.0)),
    r("placement.velocity_window_s", O(0.0), C(10_000.0)),
    r("placement.path_window_s", O(0.0), C(1_000_000.0)),
    r("placement.max_path_distance_mm", O(0.0), C(1_000_000.0)),
    r("ekf.process_covariance", C(-1_000_000.0), C(1_000_000.0)),
    r("ekf.measurement_covariance", C(-1_000_000.0), C(1_000_000.0)),
    r("ekf.stick_out_mm", O(0.0), C(10_000.0)),
    r("layer.arc_on_level", C(0.0), C(255.0)),
    r("layer.min_off_s", C(0.0), C(1_000_000.0)),
    r("layer.transient_s", C(0.0), C(1_000_000.0)),
    r("layer.neighbour_contrast", O(0.0), O(1.0)),
    r("layer.min_speed_mm_s", C(0.0), C(100_000.0)),
    r("layer.max_heading_off_deg", C(0.0), C(180.0)),
    r("layer.w2_min_step", O(0.0), O(1.0)),
    r("layer.w2_weak_step", O(0.0), O(1.0)),
    r("calibration.scale", O(0.0), C(10.0)),
    r("calibration.offset_mm", C(-100.0), C(100.0)),
    r("calibration.scale_u", C(0.0), C(10.0)),
    r("calibration.offset_u_mm", C(0.0), C(100.0)),
    r("spec.width_nominal_mm", O(0.0), C(10_000.0)),
    r("spec.width_tolerance_mm", C(0.0), C(10_000.0)),
    r("spec.max_width_rate", O(0.0), C(1_000.0)),
    r("spec.max_deviation_mm", O(0.0), C(10_000.0)),
    r("spec.min_valid_share", C(0.0), C(1.0)),
    r("spec.min_length_mm", C(0.0), C(1_000_000.0)),
    int("spec.min_frames", 1.0, 1_000_000.0),
];

/// Most cells of one Hough accumulator (4 bytes each, one per decoding worker): 128 MiB.
pub const MAX_HOUGH_CELLS: f64 = 32.0 * 1024.0 * 1024.0;

/// Most edge samples on each side of the measuring line (sub-pixel refinement).
pub const MAX_EDGE_SAMPLES: f64 = 100_000.0;

impl KeyRange {
    /// Whether `v` lies in the range.
    pub fn contains(&self, v: f64) -> bool {
        let low = match self.low {
            C(l) => v >= l,
            O(l) => v > l,
        };
        let high = match self.high {
            C(h) => v <= h,
            O(h) => v < h,
        };
        low && high && (!self.integer || v.fract() == 0.0)
    }

    /// The range as the docs write it: `0 to 1`, `above 0, at most 10000`, `whole, 1 to 31`.
    pub fn text(&self) -> String {
        let (lo, hi) = (self.low, self.high);
        let body = match (lo, hi) {
            (C(l), C(h)) => format!("{} to {}", num(l), num(h)),
            (O(l), C(h)) => format!("above {}, at most {}", num(l), num(h)),
            (C(l), O(h)) => format!("at least {}, below {}", num(l), num(h)),
            (O(l), O(h)) => format!("between {} and {}, both excluded", num(l), num(h)),
        };
        if self.integer {
            format!("whole, {body}")
        } else {
            body
        }
    }
}

fn num(v: f64) -> String {
    format!("{v}")
}

/// Checks every numeric leaf of `value` (a whole config as TOML) against [`RANGES`].
///
/// # Errors
/// [`Invalid`] with the dotted key (arrays of tables as `robot.dh[2].a_mm`), the value and
/// the range.
pub fn check_ranges(value: &toml::Value) -> Result<(), Invalid> {
    let toml::Value::Table(tables) = value else { return Ok(()) };
    for (table, body) in tables {
        let toml::Value::Table(keys) = body else { continue };
        for (key, v) in keys {
            check_leaf(&format!("{table}.{key}"), &format!("{table}.{key}"), v)?;
        }
    }
    Ok(())
}

/// `shown` is the key in the message; `range_key` the key in [`RANGES`].
fn check_leaf(shown: &str, range_key: &str, v: &toml::Value) -> Result<(), Invalid> {
    match v {
        toml::Value::Integer(i) => check_number(shown, range_key, *i as f64, &i.to_string()),
        toml::Value::Float(f) => check_number(shown, range_key, *f, &f.to_string()),
        toml::Value::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                match item {
                    toml::Value::Table(t) => {
                        for (k, v) in t {
                            check_leaf(&format!("{shown}[{i}].{k}"), &format!("{range_key}.{k}"), v)?;
                        }
                    }
                    other => check_leaf(&format!("{shown}[{i}]"), range_key, other)?,
                }
            }
            Ok(())
        }
        _ => Ok(()),
    }
}

fn check_number(shown: &str, range_key: &str, v: f64, written: &str) -> Result<(), Invalid> {
    match RANGES.iter().find(|r| r.key == range_key) {
        Some(range) if range.contains(v) => Ok(()),
        Some(range) => Err(Invalid::new(shown, written, &format!("must be {}", range.text()))),
        None => Err(Invalid::new(shown, written, "is a number the config has no range for")),
    }
}

/// The closest of `candidates` to `typo` (edit distance at most half its length, or 3), for
/// "did you mean …".
pub fn nearest<'a>(typo: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let limit = (typo.chars().count() / 2).max(3);
    candidates
        .into_iter()
        .map(|c| (edit_distance(typo, c), c))
        .filter(|(d, _)| *d <= limit)
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

/// Levenshtein distance over characters.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != *cb);
            cur[j + 1] = sub.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

/// A TOML parser's message for an unknown key (``unknown field `x`, expected one of `a`, `b` ``)
/// with the nearest valid key suggested; other messages as they are.
pub fn suggest_key(message: &str) -> String {
    let Some(rest) = message.split("unknown field `").nth(1) else { return message.to_string() };
    let Some((typo, tail)) = rest.split_once('`') else { return message.to_string() };
    let expected: Vec<&str> = tail.split('`').skip(1).step_by(2).collect();
    match nearest(typo, expected) {
        Some(best) => format!("{message}; did you mean `{best}`?"),
        None => message.to_string(),
    }
}

/// The docs' table of ranges: one `| key | range |` row per key.
pub fn ranges_markdown() -> String {
    let mut out = String::from("| key | valid range |\n|---|---|\n");
    for r in RANGES {
        out.push_str(&format!("| `{}` | {} |\n", r.key, r.text()));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_hold_and_refuse() {
        let k = RANGES.iter().find(|r| r.key == "layer.arc_on_level").unwrap();
        assert!(k.contains(0.0) && k.contains(255.0));
        for bad in [-1.0, 256.0, 1e9, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert!(!k.contains(bad), "{bad}");
        }
        let open = RANGES.iter().find(|r| r.key == "layer.w2_min_step").unwrap();
        assert!(!open.contains(0.0) && !open.contains(1.0) && open.contains(0.5));
        let whole = RANGES.iter().find(|r| r.key == "gaussian.kernel_size").unwrap();
        assert!(!whole.contains(2.5) && whole.contains(3.0));
        assert_eq!(whole.text(), "whole, 1 to 31");
    }

    #[test]
    fn keys_are_unique() {
        for (i, a) in RANGES.iter().enumerate() {
            assert!(RANGES[i + 1..].iter().all(|b| b.key != a.key), "{} twice", a.key);
        }
    }

    #[test]
    fn leaves_are_named_with_their_index() {
        let v: toml::Value = toml::from_str("[robot]\n[[robot.dh]]\na_mm = 1.0\n[[robot.dh]]\na_mm = 1e300\n").unwrap();
        let e = check_ranges(&v).unwrap_err();
        assert_eq!(e.key, "robot.dh[1].a_mm");
        let v: toml::Value = toml::from_str("[gray]\npercentile = [0.5, nan]\n").unwrap();
        assert_eq!(check_ranges(&v).unwrap_err().key, "gray.percentile[1]");
        let v: toml::Value = toml::from_str("[gray]\nnew_key = 3\n").unwrap();
        assert!(check_ranges(&v).unwrap_err().reason.contains("no range"));
    }

    #[test]
    fn typos_get_the_nearest_key() {
        assert_eq!(nearest("kernel_sise", ["kernel_size", "sigma_px"]), Some("kernel_size"));
        assert_eq!(nearest("vote_treshold", ["vote_threshold", "vote_fraction"]), Some("vote_threshold"));
        assert_eq!(nearest("zzzz", ["kernel_size", "sigma_px"]), None);
        let m = suggest_key("unknown field `sigma`, expected `kernel_size` or `sigma_px`");
        assert!(m.ends_with("did you mean `sigma_px`?"), "{m}");
        assert_eq!(suggest_key("expected a number"), "expected a number");
    }
}
