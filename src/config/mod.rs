//! The TOML config: `[camera]`, `[roi]` and `[measure]` are required, every other table has
//! defaults. Unknown keys are errors that name the key; values are range-checked after
//! parsing and errors name the dotted key. `docs/config.md` documents every key.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::estimation::ekf::{check_covariance, EkfParams};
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

    /// Range checks that types cannot express.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] naming the first bad key.
    pub fn validate(&self, path: &Path) -> Result<(), ConfigError> {
        let bad = |key: &str, value: String, reason: &str| -> Result<(), ConfigError> {
            Err(ConfigError::Invalid {
                path: path.to_path_buf(),
                key: key.to_string(),
                value,
                reason: reason.to_string(),
            })
        };
        let positive = |key: &str, v: f64| {
            if v > 0.0 && v.is_finite() {
                Ok(())
            } else {
                bad(key, v.to_string(), "must be a positive number")
            }
        };
        positive("camera.focal_length_mm", self.camera.focal_length_mm)?;
        positive("camera.pixel_size_um", self.camera.pixel_size_um)?;
        positive("camera.distance_mm", self.camera.distance_mm)?;
        if let Some(pp) = self.camera.principal_point_px {
            if !pp.iter().all(|v| v.is_finite()) {
                bad("camera.principal_point_px", format!("{pp:?}"), "must be finite")?;
            }
        }
        if !self.measure.c0_px.iter().all(|v| v.is_finite()) {
            bad("measure.c0_px", format!("{:?}", self.measure.c0_px), "must be finite")?;
        }
        if !self.measure.travel_direction_deg.is_finite() {
            bad("measure.travel_direction_deg", self.measure.travel_direction_deg.to_string(), "must be finite")?;
        }
        if !(0.0..=1.0).contains(&self.measure.max_saturated_fraction) {
            bad(
                "measure.max_saturated_fraction",
                self.measure.max_saturated_fraction.to_string(),
                "must be between 0 and 1",
            )?;
        }
        let [lo, hi] = self.gray.percentile;
        if !(0.0 <= lo && lo < hi && hi <= 100.0) {
            bad("gray.percentile", format!("[{lo}, {hi}]"), "must be [low, high] with 0 ≤ low < high ≤ 100")?;
        }
        let [lo, hi] = self.gray.linear_range;
        if !(lo < hi && lo.is_finite() && hi.is_finite()) {
            bad("gray.linear_range", format!("[{lo}, {hi}]"), "must be [black, white] with black < white")?;
        }
        let k = self.gaussian.kernel_size;
        if k.is_multiple_of(2) || k > 31 {
            bad("gaussian.kernel_size", k.to_string(), "must be odd, 1 to 31")?;
        }
        if !(self.gaussian.sigma_px >= 0.0 && self.gaussian.sigma_px.is_finite()) {
            bad("gaussian.sigma_px", self.gaussian.sigma_px.to_string(), "must be 0 or positive")?;
        }
        if let Some(f) = self.threshold.factor {
            positive("threshold.factor", f)?;
        }
        positive("threshold.band_half_width_px", self.threshold.band_half_width_px)?;
        if !(self.canny.low_threshold >= 0.0 && self.canny.high_threshold >= 0.0) {
            bad("canny.low_threshold", self.canny.low_threshold.to_string(), "thresholds must be 0 or positive")?;
        }
        positive("hough.rho_resolution_px", self.hough.rho_resolution_px)?;
        positive("hough.theta_resolution_deg", self.hough.theta_resolution_deg)?;
        if !(self.hough.theta_window_deg > 0.0 && self.hough.theta_window_deg <= 90.0) {
            bad("hough.theta_window_deg", self.hough.theta_window_deg.to_string(), "must be in (0, 90]")?;
        }
        if !(self.hough.vote_fraction > 0.0 && self.hough.vote_fraction <= 1.0) {
            bad("hough.vote_fraction", self.hough.vote_fraction.to_string(), "must be in (0, 1]")?;
        }
        if self.hough.max_lines == 0 {
            bad("hough.max_lines", "0".into(), "must be at least 1")?;
        }
        if !(self.lines.angle_tolerance_deg > 0.0 && self.lines.angle_tolerance_deg <= 90.0) {
            bad("lines.angle_tolerance_deg", self.lines.angle_tolerance_deg.to_string(), "must be in (0, 90]")?;
        }
        if !(self.lines.merge_rho_px >= 0.0 && self.lines.merge_theta_deg >= 0.0) {
            bad("lines.merge_rho_px", self.lines.merge_rho_px.to_string(), "merge thresholds must be 0 or positive")?;
        }
        if !(self.width.min_width_px >= 0.0 && self.width.max_width_px >= 0.0) {
            bad("width.min_width_px", self.width.min_width_px.to_string(), "widths must be 0 or positive")?;
        }
        positive("subpixel.half_length_mm", self.subpixel.half_length_mm)?;
        positive("subpixel.step_px", self.subpixel.step_px)?;
        if !(self.subpixel.search_px >= 1.0 && self.subpixel.search_px <= 50.0) {
            bad("subpixel.search_px", self.subpixel.search_px.to_string(), "must be 1 to 50")?;
        }
        positive("subpixel.max_residual_px", self.subpixel.max_residual_px)?;
        if !(self.joints.clock_offset_s.is_finite()) {
            bad("joints.clock_offset_s", self.joints.clock_offset_s.to_string(), "must be finite")?;
        }
        positive("joints.max_gap_s", self.joints.max_gap_s)?;
        for (key, t) in [("hand_eye", &self.hand_eye), ("tcp", &self.tcp)] {
            if !t.translation_mm.iter().chain(&t.rpy_deg).all(|v| v.is_finite()) {
                bad(
                    &format!("{key}.translation_mm"),
                    format!("{:?} {:?}", t.translation_mm, t.rpy_deg),
                    "must be finite",
                )?;
            }
        }
        let n = self.substrate.normal;
        if !(n.iter().all(|v| v.is_finite()) && n.iter().map(|v| v * v).sum::<f64>() > 1e-18) {
            bad("substrate.normal", format!("{n:?}"), "must be a finite, non-zero vector")?;
        }
        if let Some(p) = self.substrate.point_mm {
            if !p.iter().all(|v| v.is_finite()) {
                bad("substrate.point_mm", format!("{p:?}"), "must be finite")?;
            }
        }
        positive("placement.velocity_window_s", self.placement.velocity_window_s)?;
        positive("placement.path_window_s", self.placement.path_window_s)?;
        positive("placement.max_path_distance_mm", self.placement.max_path_distance_mm)?;
        for (i, r) in self.robot.dh.iter().enumerate() {
            if ![r.a_mm, r.alpha_deg, r.d_mm, r.theta_offset_deg, r.theta_sign].iter().all(|v| v.is_finite()) {
                bad(&format!("robot.dh[{i}]"), format!("{r:?}"), "must be finite")?;
            }
        }
        check_ekf(&self.ekf, path)?;
        if !(self.layer.arc_on_level.is_finite() && self.layer.arc_on_level >= 0.0) {
            bad("layer.arc_on_level", self.layer.arc_on_level.to_string(), "must be 0 or positive")?;
        }
        if !(self.layer.min_off_s >= 0.0 && self.layer.transient_s >= 0.0) {
            bad("layer.min_off_s", self.layer.min_off_s.to_string(), "times must be 0 or positive")?;
        }
        for (key, v) in
            [("layer.neighbour_contrast", self.layer.neighbour_contrast), ("layer.w2_min_step", self.layer.w2_min_step)]
        {
            if !(v > 0.0 && v < 1.0) {
                bad(key, v.to_string(), "must be between 0 and 1")?;
            }
        }
        if self.filter.queue_size == 0 {
            bad("filter.queue_size", "0".into(), "must be at least 1")?;
        }
        if self.filter.sfilter_size == 0 {
            bad("filter.sfilter_size", "0".into(), "must be at least 1")?;
        }
        positive("filter.outlier_tolerance_mm", self.filter.outlier_tolerance_mm)?;
        if !(self.filter.low_pass_alpha > 0.0 && self.filter.low_pass_alpha <= 1.0) {
            bad("filter.low_pass_alpha", self.filter.low_pass_alpha.to_string(), "must be in (0, 1]")?;
        }
        Ok(())
    }
}

/// Checks the `[ekf]` covariances, naming the key.
///
/// # Errors
/// [`ConfigError::Covariance`] for a covariance that is not symmetric positive definite.
pub fn check_ekf(ekf: &EkfParams, path: &Path) -> Result<(), ConfigError> {
    for (key, m) in [
        ("ekf.process_covariance", &ekf.process_covariance),
        ("ekf.measurement_covariance", &ekf.measurement_covariance),
    ] {
        check_covariance(m).map_err(|source| ConfigError::Covariance {
            path: path.to_path_buf(),
            key,
            value: format!("{m:?}"),
            source,
        })?;
    }
    Ok(())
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
    check_ekf(&ekf, path)?;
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
