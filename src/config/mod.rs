//! The TOML config: `[camera]`, `[roi]` and `[measure]` are required, every other table has
//! defaults. Unknown keys are errors that name the key; values are range-checked after
//! parsing and errors name the dotted key. `docs/config.md` documents every key.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::base::check::Invalid;

use crate::estimation::ekf::EkfParams;
use crate::kinematics::joints::JointParams;
use crate::kinematics::placement::{PlacementParams, SubstrateParams};
use crate::kinematics::robot::{RobotParams, TransformParams};
use crate::vision::camera::CameraParams;
use crate::vision::canny::CannyParams;
use crate::vision::filter::FilterParams;
use crate::vision::gaussian::GaussianParams;
use crate::vision::gray::GrayParams;
use crate::vision::hough::HoughParams;
use crate::vision::line_filter::LineFilterParams;
use crate::vision::pipeline::{MeasureParams, PipelineParams};
use crate::vision::roi::RoiParams;
use crate::vision::subpixel::SubpixelParams;
use crate::vision::threshold::ThresholdParams;
use crate::vision::width::WidthParams;

/// The commented default config that `beadscope config` prints.
pub const DEFAULT_CONFIG_TOML: &str = include_str!("default_config.toml");

pub mod calibration;
mod error;
pub mod ranges;
pub mod spec;
pub use error::ConfigError;

/// A whole config file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Camera model.
    pub camera: CameraParams,
    /// Region of interest.
    pub roi: RoiParams,
    /// Measuring line and bead polarity.
    pub measure: MeasureParams,
    /// Gray conversion.
    #[serde(default)]
    pub gray: GrayParams,
    /// Gaussian smoothing.
    #[serde(default)]
    pub gaussian: GaussianParams,
    /// Adaptive threshold.
    #[serde(default)]
    pub threshold: ThresholdParams,
    /// Canny edges.
    #[serde(default)]
    pub canny: CannyParams,
    /// Hough lines.
    #[serde(default)]
    pub hough: HoughParams,
    /// Line filtering.
    #[serde(default)]
    pub lines: LineFilterParams,
    /// Width and centerline.
    #[serde(default)]
    pub width: WidthParams,
    /// Sub-pixel refinement.
    #[serde(default)]
    pub subpixel: SubpixelParams,
    /// Measurement filter.
    #[serde(default)]
    pub filter: FilterParams,
    /// Joint log layout, unit and synchronisation.
    #[serde(default)]
    pub joints: JointParams,
    /// The arm: preset, URDF or DH table.
    #[serde(default)]
    pub robot: RobotParams,
    /// Flange (`tool0`) to camera transform `T_6C`.
    #[serde(default)]
    pub hand_eye: TransformParams,
    /// Flange (`tool0`) to torch tip (TCP) transform.
    #[serde(default)]
    pub tcp: TransformParams,
    /// The substrate plane.
    #[serde(default)]
    pub substrate: SubstrateParams,
    /// Placement settings.
    #[serde(default)]
    pub placement: PlacementParams,
    /// The placement EKF (`measure --ekf`, `ekf`).
    #[serde(default)]
    pub ekf: EkfParams,
    /// Beads of a layer recording.
    #[serde(default)]
    pub layer: crate::layer::beads::LayerParams,
    /// The width correction fitted by `beadscope calibrate` (default: none).
    #[serde(default)]
    pub calibration: calibration::WidthCalibration,
    /// The tolerances the part is judged by (default: none, nothing checked).
    #[serde(default, skip_serializing_if = "spec::SpecParams::is_empty")]
    pub spec: spec::SpecParams,
}

impl Default for Config {
    /// The config of [`DEFAULT_CONFIG_TOML`]: the Xiris camera of the second experiment.
    fn default() -> Self {
        Config {
            camera: CameraParams::default(),
            roi: RoiParams::default(),
            measure: MeasureParams::default(),
            gray: GrayParams::default(),
            gaussian: GaussianParams::default(),
            threshold: ThresholdParams::default(),
            canny: CannyParams::default(),
            hough: HoughParams::default(),
            lines: LineFilterParams::default(),
            width: WidthParams::default(),
            subpixel: SubpixelParams::default(),
            filter: FilterParams::default(),
            joints: JointParams::default(),
            robot: RobotParams::default(),
            hand_eye: TransformParams::default(),
            tcp: TransformParams::default(),
            substrate: SubstrateParams::default(),
            placement: PlacementParams::default(),
            ekf: EkfParams::default(),
            layer: crate::layer::beads::LayerParams::default(),
            calibration: calibration::WidthCalibration::default(),
            spec: spec::SpecParams::default(),
        }
    }
}

impl Config {
    /// Reads and checks a config file.
    ///
    /// # Errors
    /// [`ConfigError`] naming the file and the key.
    pub fn load(path: &Path) -> Result<Config, ConfigError> {
        let text =
            std::fs::read_to_string(path).map_err(|source| ConfigError::Read { path: path.to_path_buf(), source })?;
        Config::parse(&text, path)
    }

    /// Parses and checks config text; `path` is only used in messages.
    ///
    /// # Errors
    /// [`ConfigError::Parse`] for syntax, unknown or missing keys and wrong types;
    /// [`ConfigError::Invalid`] for values out of range.
    pub fn parse(text: &str, path: &Path) -> Result<Config, ConfigError> {
        let config: Config = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: path.to_path_buf(),
            message: ranges::suggest_key(e.to_string().trim_end()),
        })?;
        config.validate(path)?;
        Ok(config)
    }

    /// The params of steps 1 to 10, from `[camera]`, `[roi]`, `[measure]`, each stage's table
    /// and the W2 settings of `[layer]`.
    pub fn pipeline_params(&self) -> PipelineParams {
        PipelineParams {
            camera: self.camera.clone(),
            roi: self.roi,
            measure: self.measure.clone(),
            gray: self.gray.clone(),
            gaussian: self.gaussian.clone(),
            threshold: self.threshold.clone(),
            canny: self.canny.clone(),
            hough: self.hough.clone(),
            lines: self.lines.clone(),
            width: self.width.clone(),
            subpixel: self.subpixel.clone(),
            arc_on_level: self.layer.arc_on_level,
            previous_bead_side: self.layer.previous_bead_side,
            w2: self.layer.w2(),
        }
    }

    /// The config as TOML (every key, no comments).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// Range checks that types cannot express: each table checks its own keys, in the order
    /// of the file's reference (`docs/config.md`).
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] naming the first bad key.
    pub fn validate(&self, path: &Path) -> Result<(), ConfigError> {
        let invalid = |bad: Invalid| ConfigError::Invalid {
            path: path.to_path_buf(),
            key: bad.key,
            value: bad.value,
            reason: bad.reason,
        };
        // Every numeric key against its documented range first, so that each bad value is
        // named under its own key; then what one key bounds for another.
        let whole = toml::Value::try_from(self)
            .map_err(|e| ConfigError::Parse { path: path.to_path_buf(), message: e.to_string() })?;
        ranges::check_ranges(&whole).map_err(invalid)?;
        self.check_across_keys().map_err(invalid)?;
        let tables = [
            ("camera", self.camera.validate()),
            ("measure", self.measure.validate()),
            ("gray", self.gray.validate()),
            ("gaussian", self.gaussian.validate()),
            ("threshold", self.threshold.validate()),
            ("canny", self.canny.validate()),
            ("hough", self.hough.validate()),
            ("lines", self.lines.validate()),
            ("width", self.width.validate()),
            ("subpixel", self.subpixel.validate()),
            ("joints", self.joints.validate()),
            ("hand_eye", self.hand_eye.validate()),
            ("tcp", self.tcp.validate()),
            ("substrate", self.substrate.validate()),
            ("placement", self.placement.validate()),
            ("robot", self.robot.validate()),
            ("ekf", self.ekf.validate()),
            ("layer", self.layer.validate()),
            ("filter", self.filter.validate()),
            ("calibration", self.calibration.validate()),
            ("spec", self.spec.validate()),
        ];
        for (table, checked) in tables {
            checked.map_err(|bad| ConfigError::invalid(path, table, bad))?;
        }
        Ok(())
    }
}

impl Config {
    /// Checks between keys: widths in order, and the sizes that values set (the Hough
    /// accumulator, the sub-pixel edge samples) within [`ranges::MAX_HOUGH_CELLS`] and
    /// [`ranges::MAX_EDGE_SAMPLES`]. Keys are dotted.
    fn check_across_keys(&self) -> Result<(), Invalid> {
        let w = &self.width;
        if w.max_width_px > 0.0 && w.min_width_px > w.max_width_px {
            return Err(Invalid::new(
                "width.min_width_px",
                w.min_width_px,
                &format!("must not exceed width.max_width_px = {}", w.max_width_px),
            ));
        }
        let h = &self.hough;
        let angles = (2.0 * h.theta_window_deg / h.theta_resolution_deg).floor() + 3.0;
        let rhos = (2.0 * (f64::from(self.roi.width) + f64::from(self.roi.height)) + 1.0) / h.rho_resolution_px + 2.0;
        let cells = angles * rhos;
        if cells > ranges::MAX_HOUGH_CELLS {
            // Name the resolution further below its default.
            let (key, value) = if h.rho_resolution_px / 1.0 <= h.theta_resolution_deg / 0.5 {
                ("hough.rho_resolution_px", h.rho_resolution_px)
            } else {
                ("hough.theta_resolution_deg", h.theta_resolution_deg)
            };
            return Err(Invalid::new(
                key,
                value,
                &format!(
                    "the Hough accumulator would hold {cells:.0} cells for this ROI and θ window, over the \
                     {} allowed (128 MiB per worker): raise hough.rho_resolution_px or \
                     hough.theta_resolution_deg, or narrow roi or hough.theta_window_deg",
                    ranges::MAX_HOUGH_CELLS
                ),
            ));
        }
        let c = &self.camera;
        let mm_per_px = c.pixel_size_um * 1e-3 * c.distance_mm / c.focal_length_mm;
        let samples = self.subpixel.half_length_mm / mm_per_px / self.subpixel.step_px;
        if self.subpixel.enabled && samples > ranges::MAX_EDGE_SAMPLES {
            return Err(Invalid::new(
                "subpixel.step_px",
                self.subpixel.step_px,
                &format!(
                    "subpixel.half_length_mm = {} takes {samples:.0} edge samples a side at this step, over the {} \
                     allowed: raise step_px or shorten half_length_mm",
                    self.subpixel.half_length_mm,
                    ranges::MAX_EDGE_SAMPLES
                ),
            ));
        }
        Ok(())
    }
}

/// The `[ekf]` table of a file that may hold only that table (`beadscope ekf --config`), or a
/// whole config.
///
/// # Errors
/// [`ConfigError`] naming the file and the key.
pub fn load_ekf(path: &Path) -> Result<EkfParams, ConfigError> {
    let text =
        std::fs::read_to_string(path).map_err(|source| ConfigError::Read { path: path.to_path_buf(), source })?;
    let parse_err = |e: toml::de::Error| ConfigError::Parse {
        path: path.to_path_buf(),
        message: e.to_string().trim_end().to_string(),
    };
    let table: toml::Table = toml::from_str(&text).map_err(parse_err)?;
    let ekf: EkfParams = match table.get("ekf") {
        Some(v) => v.clone().try_into().map_err(|e: toml::de::Error| ConfigError::Parse {
            path: path.to_path_buf(),
            message: format!("[ekf]: {}", ranges::suggest_key(e.to_string().trim_end())),
        })?,
        None => EkfParams::default(),
    };
    let mut whole = toml::Table::new();
    whole.insert(
        "ekf".into(),
        toml::Value::try_from(&ekf)
            .map_err(|e| ConfigError::Parse { path: path.to_path_buf(), message: e.to_string() })?,
    );
    ranges::check_ranges(&toml::Value::Table(whole)).map_err(|bad| ConfigError::Invalid {
        path: path.to_path_buf(),
        key: bad.key,
        value: bad.value,
        reason: bad.reason,
    })?;
    ekf.validate().map_err(|bad| ConfigError::invalid(path, "ekf", bad))?;
    Ok(ekf)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn printed_default_parses_to_default() {
        let c = Config::parse(DEFAULT_CONFIG_TOML, Path::new("default.toml")).unwrap();
        assert_eq!(c, Config::default());
    }

    #[test]
    fn every_key_is_documented() {
        let doc = include_str!("../../docs/config.md");
        let table: toml::Table = toml::from_str(DEFAULT_CONFIG_TOML).unwrap();
        // Keys the default leaves commented out.
        let mut keys: Vec<(String, String)> = vec![
            ("camera".into(), "principal_point_px".into()),
            ("gray".into(), "saturation_level".into()),
            ("threshold".into(), "factor".into()),
            ("hough".into(), "vote_threshold".into()),
            ("joints".into(), "unit".into()),
            ("robot".into(), "preset".into()),
            ("robot".into(), "urdf".into()),
            ("robot".into(), "base_link".into()),
            ("robot".into(), "tip_link".into()),
            ("robot".into(), "dh".into()),
            ("substrate".into(), "point_mm".into()),
        ];
        keys.extend(spec::KEYS.iter().map(|k| ("spec".to_string(), k.to_string())));
        for (section, value) in &table {
            for key in value.as_table().unwrap().keys() {
                keys.push((section.clone(), key.clone()));
            }
        }
        for (section, key) in keys {
            let start =
                doc.find(&format!("## `[{section}]`")).unwrap_or_else(|| panic!("docs/config.md has no [{section}]"));
            let body = &doc[start..];
            let end = body[3..].find("\n## ").map_or(body.len(), |e| e + 3);
            assert!(body[..end].contains(&format!("| `{key}` |")), "docs/config.md does not document {section}.{key}");
        }
    }

    #[test]
    fn minimal_config_has_defaults() {
        let text = "[camera]\nfocal_length_mm = 32.0\npixel_size_um = 50.0\ndistance_mm = 285.0\n[roi]\nx = 0\ny = 0\nwidth = 64\nheight = 64\n[measure]\nc0_px = [32.0, 32.0]\ntravel_direction_deg = 90.0\n";
        let c = Config::parse(text, Path::new("m.toml")).unwrap();
        assert_eq!(c.gaussian, GaussianParams::default());
        assert_eq!(c.measure.polarity, crate::vision::threshold::Polarity::Bright);
    }

    #[test]
    fn unknown_key_is_named() {
        let text = DEFAULT_CONFIG_TOML.replace("kernel_size = 5", "kernel_sise = 5");
        let e = Config::parse(&text, Path::new("x.toml")).unwrap_err().to_string();
        assert!(e.contains("kernel_sise") && e.contains("x.toml"), "{e}");
    }

    #[test]
    fn wrong_type_is_named() {
        let text = DEFAULT_CONFIG_TOML.replace("distance_mm = 285.0", "distance_mm = \"far\"");
        let e = Config::parse(&text, Path::new("x.toml")).unwrap_err().to_string();
        assert!(e.contains("distance_mm"), "{e}");
    }

    #[test]
    fn out_of_range_value_is_named() {
        let text = DEFAULT_CONFIG_TOML.replace("kernel_size = 5", "kernel_size = 4");
        let e = Config::parse(&text, Path::new("x.toml")).unwrap_err().to_string();
        assert!(e.contains("gaussian.kernel_size") && e.contains('4'), "{e}");
    }

    /// A config that sets every optional key too, so that every numeric leaf is serialised.
    fn every_key() -> String {
        DEFAULT_CONFIG_TOML
            .replace("[gray]\n", "[gray]\nsaturation_level = 4095\n")
            .replace("[threshold]", "[threshold]\nfactor = 1.3\n#")
            .replace("[hough]\n", "[hough]\nvote_threshold = 40\n")
            .replace("distance_mm = 285.0", "distance_mm = 285.0\nprincipal_point_px = [640.0, 512.0]")
            .replace("[substrate]\n", "[substrate]\npoint_mm = [0.0, 0.0, 0.0]\n")
            .replace(
                "[robot]",
                "[[robot.dh]]\na_mm = 0.0\nalpha_deg = 90.0\nd_mm = 400.0\ntheta_offset_deg = 0.0\ntheta_sign = 1.0\n[robot_was]",
            )
            .replace("[robot_was]", "#")
            .replace("stick_out_mm = 50.0", "stick_out_mm = 50.0\nmeasurement_covariance = [[0.04, 0.0, 0.0], [0.0, 0.04, 0.0], [0.0, 0.0, 0.002]]")
            + "\n[spec]\nwidth_nominal_mm = 6.5\nwidth_tolerance_mm = 0.3\nmax_width_rate = 0.2\nmax_deviation_mm = 0.5\nmin_valid_share = 0.9\nmin_length_mm = 1.0\nmin_frames = 3\n"
    }

    /// Every numeric leaf of `v` as a dotted key without indices.
    fn numeric_keys(prefix: &str, v: &toml::Value, out: &mut Vec<String>) {
        match v {
            toml::Value::Integer(_) | toml::Value::Float(_) => out.push(prefix.to_string()),
            toml::Value::Array(items) => items.iter().for_each(|i| numeric_keys(prefix, i, out)),
            toml::Value::Table(t) => {
                for (k, v) in t {
                    let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                    numeric_keys(&key, v, out);
                }
            }
            _ => {}
        }
    }

    #[test]
    fn every_numeric_key_has_a_documented_range() {
        let c = Config::parse(&every_key(), Path::new("all.toml")).unwrap();
        let mut keys = Vec::new();
        numeric_keys("", &toml::Value::try_from(&c).unwrap(), &mut keys);
        for key in ["gray.saturation_level", "robot.dh.a_mm", "ekf.measurement_covariance", "hough.vote_threshold"] {
            assert!(keys.iter().any(|k| k == key), "{key} not set by the test config");
        }
        for key in &keys {
            assert!(ranges::RANGES.iter().any(|r| r.key == key), "{key} has no range");
        }
        for r in ranges::RANGES {
            assert!(keys.iter().any(|k| k == r.key), "{} is in RANGES but not a key", r.key);
        }
        let doc = include_str!("../../docs/config.md");
        let table = ranges::ranges_markdown();
        assert!(
            doc.contains(&table),
            "docs/config.md's \"Valid ranges\" differs from RANGES; it should read:\n{table}"
        );
    }

    /// The message of `key = value` written into the every-key config.
    fn refused(key: &str, value: &str) -> String {
        let (table, name) = key.split_once('.').unwrap();
        let text = every_key();
        let mut out = String::new();
        let mut in_table = false;
        let mut done = false;
        for line in text.lines() {
            let head = line.split('#').next().unwrap().trim();
            if head.starts_with('[') {
                in_table = head == format!("[{table}]");
            }
            if in_table && !done && head.split('=').next().unwrap().trim() == name {
                out.push_str(&format!("{name} = {value}\n"));
                done = true;
                continue;
            }
            out.push_str(line);
            out.push('\n');
        }
        assert!(done, "{key} not in the config");
        Config::parse(&out, Path::new("bad.toml")).unwrap_err().to_string()
    }

    #[test]
    fn each_bad_value_is_named_under_its_own_key() {
        for (key, value) in [
            ("canny.high_threshold", "nan"),
            ("canny.low_threshold", "inf"),
            ("width.max_width_px", "nan"),
            ("width.min_width_px", "inf"),
            ("lines.merge_theta_deg", "nan"),
            ("lines.merge_rho_px", "-inf"),
            ("layer.min_speed_mm_s", "nan"),
            ("layer.max_heading_off_deg", "nan"),
            ("width.min_support", "nan"),
            ("measure.travel_direction_deg", "1e308"),
            ("layer.arc_on_level", "1e9"),
            ("hough.rho_resolution_px", "1e-6"),
            ("hough.theta_resolution_deg", "1e-9"),
            ("gaussian.kernel_size", "99"),
            ("filter.queue_size", "0"),
            ("joints.max_gap_s", "nan"),
            ("camera.distance_mm", "inf"),
        ] {
            let e = refused(key, value);
            assert!(e.contains(&format!("`{key}`")) && e.contains("bad.toml"), "{key} = {value}: {e}");
        }
    }

    #[test]
    fn sizes_set_by_values_are_bounded() {
        let fine = every_key().replace("rho_resolution_px = 1.0", "rho_resolution_px = 0.01");
        assert!(Config::parse(&fine, Path::new("h.toml")).is_ok());
        let text = fine.replace("theta_resolution_deg = 0.5", "theta_resolution_deg = 0.01");
        let e = Config::parse(&text, Path::new("h.toml")).unwrap_err().to_string();
        assert!(e.contains("`hough.rho_resolution_px`") && e.contains("accumulator"), "{e}");
        let text = every_key().replace("theta_resolution_deg = 0.5", "theta_resolution_deg = 0.001");
        let text = text.replace("rho_resolution_px = 1.0", "rho_resolution_px = 0.5");
        let e = Config::parse(&text, Path::new("h.toml")).unwrap_err().to_string();
        assert!(e.contains("`hough.theta_resolution_deg`") && e.contains("accumulator"), "{e}");
        let text = every_key()
            .replace("step_px = 1.0", "step_px = 0.01")
            .replace("half_length_mm = 1.0", "half_length_mm = 100.0");
        let e = Config::parse(&text, Path::new("s.toml")).unwrap_err().to_string();
        assert!(e.contains("`subpixel.step_px`") && e.contains("edge samples"), "{e}");
        assert!(Config::parse(&every_key().replace("max_width_px = 0.0", "max_width_px = 20.0"), Path::new("w.toml"))
            .is_ok());
        let text = every_key()
            .replace("max_width_px = 0.0", "max_width_px = 20.0")
            .replace("min_width_px = 3.0", "min_width_px = 30.0");
        let e = Config::parse(&text, Path::new("w.toml")).unwrap_err().to_string();
        assert!(e.contains("`width.min_width_px`") && e.contains("max_width_px"), "{e}");
    }

    #[test]
    fn typo_gets_the_nearest_key() {
        let text = DEFAULT_CONFIG_TOML.replace("kernel_size = 5", "kernel_sise = 5");
        let e = Config::parse(&text, Path::new("x.toml")).unwrap_err().to_string();
        assert!(e.contains("did you mean `kernel_size`?"), "{e}");
        let text = DEFAULT_CONFIG_TOML.replace("[gaussian]", "[gausian]");
        let e = Config::parse(&text, Path::new("x.toml")).unwrap_err().to_string();
        assert!(e.contains("did you mean `gaussian`?"), "{e}");
    }
}
