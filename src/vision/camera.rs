//! The pinhole camera (section 4.2.1, Table 5.1) and the pixel-to-millimetre conversion of
//! step 10.
//!
//! Intrinsics `K = [f/ρ_w 0 u₀; 0 f/ρ_h v₀; 0 0 1]` with focal length `f` and square pixels of
//! pitch `ρ_w = ρ_h`. A pixel `p = [u, v]` at the known lens-to-substrate distance `z_c` is
//! back-projected to the camera frame {C} by `P_C = z_c · K⁻¹ · p̃`, `p̃ = [u, v, 1]ᵀ`
//! (eq. 4.14, 5.5). The camera frame has `x` along +u, `y` along +v and `z` along the optical
//! axis, in millimetres. A width in pixels becomes millimetres as `|P_C(P2) − P_C(P1)|`.

use nalgebra::{Isometry3, Matrix3, Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::base::check::{self, Invalid};
use crate::base::grid::PointPx;

/// The `[camera]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraParams {
    /// Lens focal length `f`, mm.
    pub focal_length_mm: f64,
    /// Pixel pitch `ρ_w = ρ_h`, µm.
    pub pixel_size_um: f64,
    /// Lens to substrate along the optical axis `z_c`, mm.
    pub distance_mm: f64,
    /// Principal point `[u₀, v₀]`, px. Default: the image centre.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub principal_point_px: Option<[f64; 2]>,
}

impl CameraParams {
    /// Range checks that the types cannot express; keys within the table.
    ///
    /// # Errors
    /// [`Invalid`] naming the first bad key.
    pub fn validate(&self) -> Result<(), Invalid> {
        check::positive("focal_length_mm", self.focal_length_mm)?;
        check::positive("pixel_size_um", self.pixel_size_um)?;
        check::positive("distance_mm", self.distance_mm)?;
        if let Some(pp) = self.principal_point_px {
            check::finite("principal_point_px", &pp, format!("{pp:?}"))?;
        }
        Ok(())
    }
}

impl CameraParams {
    /// The Xiris XVC-1000 of the dissertation's second experiment (Table 5.1): 35 mm lens,
    /// 6.8 µm pixels, 285 mm from the substrate (1280×1024 frames).
    pub const XIRIS: CameraParams =
        CameraParams { focal_length_mm: 35.0, pixel_size_um: 6.8, distance_mm: 285.0, principal_point_px: None };
    /// The NIT Tachyon 16k infrared camera (Table 5.1): 32 mm lens, 50 µm pixels, 285 mm from
    /// the substrate (128×128 frames).
    pub const NIT: CameraParams =
        CameraParams { focal_length_mm: 32.0, pixel_size_um: 50.0, distance_mm: 285.0, principal_point_px: None };
}

impl Default for CameraParams {
    /// The Xiris camera ([`CameraParams::XIRIS`]).
    fn default() -> Self {
        CameraParams::XIRIS
    }
}

/// A calibrated pinhole camera looking at the substrate from a known distance.
#[derive(Clone, Debug, PartialEq)]
pub struct PinholeCamera {
    /// Intrinsic matrix `K`, px.
    pub k: Matrix3<f64>,
    /// `K⁻¹`.
    pub k_inv: Matrix3<f64>,
    /// Lens-to-substrate distance `z_c`, mm.
    pub distance_mm: f64,
}

impl PinholeCamera {
    /// The camera of `params` for `frame_width × frame_height` frames.
    pub fn new(params: &CameraParams, frame_width: u32, frame_height: u32) -> Self {
        let f_px = params.focal_length_mm / (params.pixel_size_um * 1e-3);
        let [u0, v0] = params.principal_point_px.unwrap_or([frame_width as f64 / 2.0, frame_height as f64 / 2.0]);
        let k = Matrix3::new(f_px, 0.0, u0, 0.0, f_px, v0, 0.0, 0.0, 1.0);
        let k_inv = Matrix3::new(1.0 / f_px, 0.0, -u0 / f_px, 0.0, 1.0 / f_px, -v0 / f_px, 0.0, 0.0, 1.0);
        PinholeCamera { k, k_inv, distance_mm: params.distance_mm }
    }

    /// `P_C = z_c · K⁻¹ · [u, v, 1]ᵀ` (eq. 5.5): the substrate point seen at frame pixel `p`, mm in {C}.
    pub fn back_project(&self, p_px: PointPx) -> Point3<f64> {
        Point3::from(self.k_inv * Vector3::new(p_px.x, p_px.y, 1.0) * self.distance_mm)
    }

    /// The viewing ray of frame pixel `p`, `K⁻¹·[u, v, 1]ᵀ` in {C} (z component 1).
    pub fn ray(&self, p_px: PointPx) -> Vector3<f64> {
        self.k_inv * Vector3::new(p_px.x, p_px.y, 1.0)
    }

    /// Where the ray of frame pixel `p` of this camera at `pose` (its frame {C} in the world)
    /// meets the plane through `point` with normal `normal`, world mm; `None` when the ray is
    /// parallel to the plane or meets it behind the camera.
    pub fn onto_plane(
        &self,
        pose: &Isometry3<f64>,
        p: PointPx,
        point: &Point3<f64>,
        normal: &Vector3<f64>,
    ) -> Option<Point3<f64>> {
        let origin = Point3::from(pose.translation.vector);
        let dir = pose.rotation * self.ray(p);
        let denom = dir.dot(normal);
        if denom.abs() < 1e-12 {
            return None;
        }
        let s = (point - origin).dot(normal) / denom;
        (s > 0.0).then(|| origin + dir * s)
    }

    /// The frame pixel of a point in {C}, mm; `None` behind the camera.
    pub fn project(&self, p_c: &Point3<f64>) -> Option<PointPx> {
        if p_c.z.is_nan() || p_c.z <= 1e-9 {
            return None;
        }
        let h = self.k * (p_c.coords / p_c.z);
        Some(PointPx::new(h.x, h.y))
    }

    /// Substrate distance between two frame pixels, mm.
    pub fn distance_between_mm(&self, a_px: PointPx, b_px: PointPx) -> f64 {
        (self.back_project(a_px) - self.back_project(b_px)).norm()
    }

    /// Millimetres per pixel on the substrate, `ρ·z_c / f`.
    pub fn mm_per_px(&self) -> f64 {
        self.distance_mm / self.k[(0, 0)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn xiris_second_experiment_scale() {
        // 35 mm lens, 6.8 µm pixels, 285 mm: 6.8e-3 × 285 / 35 = 0.05537 mm/px.
        let cam = PinholeCamera::new(
            &CameraParams { focal_length_mm: 35.0, pixel_size_um: 6.8, distance_mm: 285.0, principal_point_px: None },
            1280,
            1024,
        );
        assert!((cam.mm_per_px() - 0.055371).abs() < 1e-5);
        let p = cam.back_project(PointPx::new(640.0, 512.0));
        assert!(p.x.abs() < 1e-12 && p.y.abs() < 1e-12 && (p.z - 285.0).abs() < 1e-12);
        let w = cam.distance_between_mm(PointPx::new(600.0, 300.0), PointPx::new(700.0, 300.0));
        assert!((w - 100.0 * 0.055371).abs() < 1e-3);
        // K · K⁻¹ = I
        assert!((cam.k * cam.k_inv - Matrix3::identity()).norm() < 1e-12);
        // Projection inverts back-projection.
        let q = cam.project(&cam.back_project(PointPx::new(123.4, 987.6))).unwrap();
        assert!((q.x - 123.4).abs() < 1e-9 && (q.y - 987.6).abs() < 1e-9);
        assert_eq!(cam.project(&Point3::new(1.0, 1.0, -5.0)), None);
    }
}
