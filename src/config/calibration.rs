//! `[calibration]`: the width correction that `beadscope calibrate` fits against reference
//! widths (macrograph cuts, a gauge), applied by `measure` to every frame's width before the
//! measurement filter:
//!
//! `width_mm = scale · width_mm_uncalibrated + offset_mm`
//!
//! with the standard uncertainties `scale_u` and `offset_u_mm` of the fit. Every key is
//! optional; the defaults are the identity (scale 1, offset 0, both exact).
//!
//! [`write_table`] adds or replaces the table in a config file's text without touching the
//! rest of it (comments and layout kept).

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::ConfigError;
use crate::base::check::{require, Invalid};

/// The width correction, `width_mm = scale · raw + offset_mm`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WidthCalibration {
    /// Multiplies the uncalibrated width (1: none), dimensionless, 0 to 10 exclusive of 0.
    pub scale: f64,
    /// Added after the scale, mm (0: none), −100 to 100.
    pub offset_mm: f64,
    /// Standard uncertainty of `scale`, 0 or more.
    pub scale_u: f64,
    /// Standard uncertainty of `offset_mm`, mm, 0 or more.
    pub offset_u_mm: f64,
}

impl Default for WidthCalibration {
    /// The identity: widths as the camera model gives them.
    fn default() -> Self {
        WidthCalibration { scale: 1.0, offset_mm: 0.0, scale_u: 0.0, offset_u_mm: 0.0 }
    }
}

impl WidthCalibration {
    /// Whether it leaves every width as it is.
    pub fn is_identity(&self) -> bool {
        self.scale == 1.0 && self.offset_mm == 0.0
    }

    /// The calibrated width of an uncalibrated one, mm.
    pub fn apply(&self, raw_mm: f64) -> f64 {
        self.scale * raw_mm + self.offset_mm
    }

    /// The uncalibrated width of a calibrated one, mm (the inverse of [`Self::apply`]).
    pub fn invert(&self, calibrated_mm: f64) -> f64 {
        (calibrated_mm - self.offset_mm) / self.scale
    }

    /// Checks what the ranges cannot: a scale of 0 would lose every width.
    ///
    /// # Errors
    /// [`Invalid`] naming the key.
    pub fn validate(&self) -> Result<(), Invalid> {
        require(self.scale > 0.0, "scale", self.scale, "must be positive")?;
        require(self.scale_u >= 0.0, "scale_u", self.scale_u, "must not be negative")?;
        require(self.offset_u_mm >= 0.0, "offset_u_mm", self.offset_u_mm, "must not be negative")
    }

    /// The table as TOML text, `[calibration]` header first, values at full precision (they
    /// read back to the same numbers).
    pub fn to_table(&self) -> String {
        format!(
            "[calibration]\nscale = {:?}\noffset_mm = {:?}\nscale_u = {:?}\noffset_u_mm = {:?}\n",
            self.scale, self.offset_mm, self.scale_u, self.offset_u_mm
        )
    }
}

/// The keys under which a run's manifest (`run.json` `options`) records the calibration it
/// applied, in the order of [`WidthCalibration::to_options`].
pub const OPTION_KEYS: [&str; 4] =
    ["calibration.scale", "calibration.offset_mm", "calibration.scale_u", "calibration.offset_u_mm"];

impl WidthCalibration {
    /// The calibration as a manifest's options (full precision), or nothing for the identity.
    pub fn to_options(&self) -> Vec<(String, String)> {
        if self.is_identity() {
            return Vec::new();
        }
        let values = [self.scale, self.offset_mm, self.scale_u, self.offset_u_mm];
        OPTION_KEYS.iter().zip(values).map(|(k, v)| (k.to_string(), format!("{v:?}"))).collect()
    }

    /// The calibration a run's manifest options record (the identity when they record none).
    ///
    /// # Errors
    /// [`Invalid`] naming the option that is not a finite number, or a calibration that is
    /// not valid.
    pub fn from_options(options: &std::collections::BTreeMap<String, String>) -> Result<Self, Invalid> {
        let mut values = [1.0, 0.0, 0.0, 0.0];
        for (key, value) in OPTION_KEYS.iter().zip(values.iter_mut()) {
            if let Some(text) = options.get(*key) {
                *value = text
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| Invalid::new(key, text, "must be a finite number"))?;
            }
        }
        let [scale, offset_mm, scale_u, offset_u_mm] = values;
        let c = WidthCalibration { scale, offset_mm, scale_u, offset_u_mm };
        c.validate()?;
        Ok(c)
    }

    /// `measure`'s summary line: `calibrated: scale 1.0310 ± 0.0012, offset -0.021 ± 0.006 mm`.
    pub fn summary(&self) -> String {
        format!(
            "calibrated: scale {:.5} ± {:.5}, offset {:+.4} ± {:.4} mm",
            self.scale, self.scale_u, self.offset_mm, self.offset_u_mm
        )
    }
}

/// Whether a line (its comment aside) opens a table or an array of tables, and which.
fn table_header(line: &str) -> Option<&str> {
    let code = line.split('#').next().unwrap_or("").trim();
    let inner = code.strip_prefix('[')?.strip_suffix(']')?;
    Some(inner.trim_start_matches('[').trim_end_matches(']').trim())
}

/// `text` with its `[calibration]` table replaced by `calibration` (or the table appended when
/// there is none). Every other line is kept as it is, comments included; the old table's
/// lines from its header up to the next table go, blank lines and comments just before the
/// next table staying with it.
pub fn write_table(text: &str, calibration: &WidthCalibration) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let Some(start) = lines.iter().position(|l| table_header(l) == Some("calibration")) else {
        let mut out = text.to_string();
        if !out.is_empty() && !out.ends_with('\n') {
            out.push('\n');
        }
        if !out.is_empty() {
            out.push('\n');
        }
        out.push_str(&calibration.to_table());
        return out;
    };
    let next = lines[start + 1..].iter().position(|l| table_header(l).is_some()).map_or(lines.len(), |k| start + 1 + k);
    // Blank and comment lines just before the next table belong to it.
    let mut end = next;
    if next < lines.len() {
        while end > start + 1 && {
            let t = lines[end - 1].trim();
            t.is_empty() || t.starts_with('#')
        } {
            end -= 1;
        }
    }
    let mut out = String::new();
    for l in &lines[..start] {
        out.push_str(l);
        out.push('\n');
    }
    out.push_str(&calibration.to_table());
    for l in &lines[end..] {
        out.push_str(l);
        out.push('\n');
    }
    out
}

/// Adds or replaces the `[calibration]` table of the config file `path` (see [`write_table`]),
/// atomically: the new text goes to a temporary file beside it, which is renamed over it. The
/// result must still be a valid config.
///
/// # Errors
/// [`ConfigError::Read`] or [`ConfigError::Write`] naming the file; [`ConfigError::Parse`] or
/// [`ConfigError::Invalid`] when the file with the new table is not a valid config (the file
/// is then left as it was).
pub fn write_into(path: &Path, calibration: &WidthCalibration) -> Result<(), ConfigError> {
    let text =
        std::fs::read_to_string(path).map_err(|source| ConfigError::Read { path: path.to_path_buf(), source })?;
    let new = write_table(&text, calibration);
    super::Config::parse(&new, path)?;
    let name = path.file_name().map_or_else(|| "config".into(), |n| n.to_string_lossy().into_owned());
    let tmp = path.with_file_name(format!(".{name}.calibrate.tmp"));
    let write_err = |source| ConfigError::Write { path: path.to_path_buf(), source };
    std::fs::write(&tmp, new).map_err(write_err)?;
    std::fs::rename(&tmp, path).map_err(|source| {
        let _ = std::fs::remove_file(&tmp);
        write_err(source)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const CAL: WidthCalibration =
        WidthCalibration { scale: 1.03, offset_mm: -0.025, scale_u: 0.001, offset_u_mm: 0.004 };

    #[test]
    fn appended_when_missing_and_read_back() {
        let text = "# my camera\n[camera]\ndistance_mm = 285.0 # measured\n";
        let out = write_table(text, &CAL);
        assert!(out.starts_with(text), "{out}");
        let table: toml::Table = toml::from_str(&out).unwrap();
        let back: WidthCalibration = table["calibration"].clone().try_into().unwrap();
        assert_eq!(back, CAL);
    }

    #[test]
    fn replaced_in_place_keeping_the_rest() {
        let text = "[camera]\ndistance_mm = 285.0\n\n[calibration]\nscale = 2.0 # old\noffset_mm = 1.0\n\n# the filter\n[filter]\nwarmup = 3\n";
        let out = write_table(text, &CAL);
        assert!(!out.contains("scale = 2.0"), "{out}");
        assert!(out.contains("[camera]\ndistance_mm = 285.0\n\n[calibration]\nscale = 1.03\n"), "{out}");
        assert!(out.ends_with("offset_u_mm = 0.004\n\n# the filter\n[filter]\nwarmup = 3\n"), "{out}");
        assert_eq!(out.matches("[calibration]").count(), 1);
        // Writing again changes nothing.
        assert_eq!(write_table(&out, &CAL), out);
    }

    #[test]
    fn a_table_at_the_end_is_replaced_whole() {
        let out = write_table("[camera]\n[calibration]\nscale = 2.0\n", &CAL);
        assert_eq!(out, format!("[camera]\n{}", CAL.to_table()));
    }

    #[test]
    fn options_read_back() {
        let map: std::collections::BTreeMap<String, String> = CAL.to_options().into_iter().collect();
        assert_eq!(WidthCalibration::from_options(&map).unwrap(), CAL);
        assert_eq!(WidthCalibration::from_options(&Default::default()).unwrap(), WidthCalibration::default());
        let mut bad = map.clone();
        bad.insert("calibration.scale".into(), "NaN".into());
        assert_eq!(WidthCalibration::from_options(&bad).unwrap_err().key, "calibration.scale");
    }

    #[test]
    fn apply_and_invert_are_inverse() {
        for raw in [0.5, 6.24, 12.0] {
            assert!((CAL.invert(CAL.apply(raw)) - raw).abs() < 1e-12);
        }
        assert!(WidthCalibration::default().is_identity());
        assert!(!CAL.is_identity());
    }
}
