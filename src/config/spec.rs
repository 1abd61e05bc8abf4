//! `[spec]`: the tolerances a part is judged by. Every key is optional: a spec checks what it
//! names, and a config without the table checks nothing. `measure` and `watch` find the
//! out-of-spec segments of each bead (`defects.csv`, alarms), `check` gives the verdict.
//!
//! The key names are a contract (scripts and cell programs write them):
//! `width_nominal_mm`, `width_tolerance_mm`, `max_width_rate`, `max_deviation_mm`,
//! `min_valid_share`, `min_length_mm`, `min_frames`.

use serde::{Deserialize, Serialize};

use super::ConfigError;
use crate::base::check::{require, Invalid};

/// The spec of a part's beads.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SpecParams {
    /// Nominal bead width, mm.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub width_nominal_mm: Option<f64>,
    /// A width is in spec while `|width − width_nominal_mm| ≤ width_tolerance_mm`, mm.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub width_tolerance_mm: Option<f64>,
    /// Most change of width along the bead, mm of width per mm of travel.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_width_rate: Option<f64>,
    /// Most `|deviation|` of the centerline from the path (with joints), mm.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_deviation_mm: Option<f64>,
    /// Least share of a bead's frames (from its first valid frame to its last) that are valid,
    /// 0 to 1; with it, a stretch of unmeasured frames inside a bead is a defect.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_valid_share: Option<f64>,
    /// How long a violation must last to count, mm of travel (where the run has travel
    /// distances).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_length_mm: Option<f64>,
    /// How long a violation must last to count, frames (and where there are no distances).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_frames: Option<usize>,
}

/// The contract's key names, in the order of `docs/config.md`.
pub const KEYS: [&str; 7] = [
    "width_nominal_mm",
    "width_tolerance_mm",
    "max_width_rate",
    "max_deviation_mm",
    "min_valid_share",
    "min_length_mm",
    "min_frames",
];

impl SpecParams {
    /// Whether it checks nothing (no key given).
    pub fn is_empty(&self) -> bool {
        *self == SpecParams::default()
    }

    /// The width band `(low, high)`, mm, when both the nominal and the tolerance are given.
    pub fn width_band_mm(&self) -> Option<(f64, f64)> {
        let (n, t) = (self.width_nominal_mm?, self.width_tolerance_mm?);
        Some((n - t, n + t))
    }

    /// Checks what the ranges cannot: a tolerance needs its nominal and the other way round.
    ///
    /// # Errors
    /// [`Invalid`] naming the key.
    pub fn validate(&self) -> Result<(), Invalid> {
        match (self.width_nominal_mm, self.width_tolerance_mm) {
            (Some(_), None) | (None, Some(_)) => {
                let (key, value) = match self.width_nominal_mm {
                    Some(v) => ("width_nominal_mm", v),
                    None => ("width_tolerance_mm", self.width_tolerance_mm.unwrap_or_default()),
                };
                require(false, key, value, "needs both width_nominal_mm and width_tolerance_mm (the band)")
            }
            _ => Ok(()),
        }
    }

    /// The table as TOML text, `[spec]` header first, only the keys given.
    pub fn to_table(&self) -> String {
        let mut text = String::from("[spec]\n");
        text.push_str(&toml::to_string(self).unwrap_or_default());
        text
    }

    /// Reads a spec file: a TOML file holding a `[spec]` table (other tables, such as a whole
    /// config's, are ignored), checked as the config checks it.
    ///
    /// # Errors
    /// [`ConfigError`] naming the file and the key; a file without `[spec]` is an error.
    pub fn load(path: &std::path::Path) -> Result<SpecParams, ConfigError> {
        let text =
            std::fs::read_to_string(path).map_err(|source| ConfigError::Read { path: path.to_path_buf(), source })?;
        SpecParams::parse(&text, path)
    }

    /// [`SpecParams::load`] on text; `path` is only used in messages.
    ///
    /// # Errors
    /// See [`SpecParams::load`].
    pub fn parse(text: &str, path: &std::path::Path) -> Result<SpecParams, ConfigError> {
        #[derive(Deserialize)]
        struct File {
            spec: Option<toml::Value>,
        }
        let parse_error = |message: String| ConfigError::Parse { path: path.to_path_buf(), message };
        let file: File = toml::from_str(text).map_err(|e| parse_error(e.to_string().trim_end().to_string()))?;
        let Some(table) = file.spec else {
            return Err(parse_error("no [spec] table (keys: ".to_string() + &KEYS.join(", ") + ")"));
        };
        let spec: SpecParams = table
            .clone()
            .try_into()
            .map_err(|e: toml::de::Error| parse_error(super::ranges::suggest_key(&format!("[spec]: {e}"))))?;
        let whole = toml::Value::Table(toml::map::Map::from_iter([("spec".to_string(), table)]));
        let invalid = |bad: Invalid| ConfigError::Invalid {
            path: path.to_path_buf(),
            key: bad.key,
            value: bad.value,
            reason: bad.reason,
        };
        super::ranges::check_ranges(&whole).map_err(invalid)?;
        spec.validate().map_err(|bad| ConfigError::invalid(path, "spec", bad))?;
        Ok(spec)
    }

    /// The keys under which a run's manifest (`run.json` `options`) records the spec it
    /// applied (`spec.KEY` → value, full precision), only those given.
    pub fn to_options(&self) -> Vec<(String, String)> {
        let mut out = Vec::new();
        let mut put = |key: &str, v: Option<String>| {
            if let Some(v) = v {
                out.push((format!("spec.{key}"), v));
            }
        };
        let f = |v: Option<f64>| v.map(|v| format!("{v:?}"));
        put("width_nominal_mm", f(self.width_nominal_mm));
        put("width_tolerance_mm", f(self.width_tolerance_mm));
        put("max_width_rate", f(self.max_width_rate));
        put("max_deviation_mm", f(self.max_deviation_mm));
        put("min_valid_share", f(self.min_valid_share));
        put("min_length_mm", f(self.min_length_mm));
        put("min_frames", self.min_frames.map(|n| n.to_string()));
        out
    }

    /// The spec a manifest's options record ([`SpecParams::to_options`]); `None` when a value
    /// does not read back.
    pub fn from_options(options: &std::collections::BTreeMap<String, String>) -> Option<SpecParams> {
        let mut spec = SpecParams::default();
        for (key, value) in options {
            let Some(key) = key.strip_prefix("spec.") else { continue };
            let f = || value.parse::<f64>().ok();
            match key {
                "width_nominal_mm" => spec.width_nominal_mm = Some(f()?),
                "width_tolerance_mm" => spec.width_tolerance_mm = Some(f()?),
                "max_width_rate" => spec.max_width_rate = Some(f()?),
                "max_deviation_mm" => spec.max_deviation_mm = Some(f()?),
                "min_valid_share" => spec.min_valid_share = Some(f()?),
                "min_length_mm" => spec.min_length_mm = Some(f()?),
                "min_frames" => spec.min_frames = Some(value.parse().ok()?),
                _ => return None,
            }
        }
        Some(spec)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn a_spec_file_reads_back_through_its_table_and_the_manifest() {
        let text = "[spec]\nwidth_nominal_mm = 6.5\nwidth_tolerance_mm = 0.3\nmin_frames = 3\n";
        let spec = SpecParams::parse(text, Path::new("s.toml")).unwrap();
        assert_eq!(spec.width_band_mm(), Some((6.2, 6.8)));
        assert_eq!(SpecParams::parse(&spec.to_table(), Path::new("s.toml")).unwrap(), spec);
        let options = spec.to_options();
        assert_eq!(options.len(), 3);
        let back = SpecParams::from_options(&options.into_iter().collect()).unwrap();
        assert_eq!(back, spec);
    }

    #[test]
    fn bad_spec_files_name_the_key() {
        let err = |text: &str| SpecParams::parse(text, Path::new("s.toml")).unwrap_err().to_string();
        assert!(err("[camera]\n").contains("no [spec] table"), "{}", err("[camera]\n"));
        let typo = err("[spec]\nwidth_tolerence_mm = 0.2\n");
        assert!(typo.contains("width_tolerence_mm") && typo.contains("width_tolerance_mm"), "{typo}");
        let range = err("[spec]\nwidth_nominal_mm = 6.5\nwidth_tolerance_mm = -1\n");
        assert!(range.contains("spec.width_tolerance_mm"), "{range}");
        let alone = err("[spec]\nwidth_nominal_mm = 6.5\n");
        assert!(alone.contains("spec.width_nominal_mm") && alone.contains("band"), "{alone}");
        assert!(err("[spec]\nmin_valid_share = 1.5\n").contains("spec.min_valid_share"));
        assert!(err("[spec]\nmin_frames = 2.5\n").contains("min_frames"));
    }
}
