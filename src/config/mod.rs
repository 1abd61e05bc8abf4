//! The TOML config: `[camera]`, `[roi]` and `[measure]` are required, every other table has
//! defaults. Unknown keys are errors that name the key; values are range-checked after
//! parsing and errors name the dotted key. `docs/config.md` documents every key.

use std::path::Path;

use serde::{Deserialize, Serialize};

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

mod error;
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
            message: e.to_string().trim_end().to_string(),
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
        ];
        for (table, checked) in tables {
            checked.map_err(|bad| ConfigError::invalid(path, table, bad))?;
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
            message: format!("[ekf]: {}", e.to_string().trim_end()),
        })?,
        None => EkfParams::default(),
    };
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
}
