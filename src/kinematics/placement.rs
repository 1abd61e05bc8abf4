//! Bead placement in the robot's frame (sections 5.1.2 and 6.2.1, eq. 5.4 to 5.7).
//!
//! For a frame at time `t`: the joints `q(t)` from the log, the flange pose `T_06 = FK(q)`,
//! the camera pose `T_C = T_06·T_6C` (eq. 5.6, `T_6C` the `[hand_eye]` transform) and the
//! torch tip `T_06·T_6T` (`[tcp]`). A frame pixel `p` is placed on the substrate along its
//! viewing ray `T_C·(s·K⁻¹·p̃)`: at `s = z_c`, the camera-to-substrate distance (eq. 5.5, 5.7,
//! a camera orthogonal to the substrate), or where the ray meets the substrate plane of
//! `[substrate]` when one is given (a tilted camera).
//!
//! The travel direction in the image comes from the robot: the bead under C0 was laid when
//! the TCP passed that point, so the TCP path's tangent there (the direction of the TCP
//! velocity at that time) is projected into the image, frame by frame. Where the TCP has not
//! passed near C0's point, the current TCP velocity is used.
//!
//! Frames: the robot base frame (mm), `tool0` (ROS-Industrial, z out of the flange) and the
//! camera frame {C} (x along +u, y along +v, z along the optical axis).

use nalgebra::{Isometry3, Point3, Unit, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::base::check::{self, Invalid};
use crate::base::grid::PointPx;
use crate::kinematics::joints::{JointLog, JointReason};
use crate::kinematics::robot::{SerialChain, TransformParams};
use crate::kinematics::{PlannedPathError, RobotError};
use crate::vision::camera::PinholeCamera;
use crate::vision::Reason;

/// The `[substrate]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SubstrateParams {
    /// A point of the substrate surface in the base frame, mm. Without it, pixels are placed
    /// at the camera's `distance_mm` along its optical axis (a camera orthogonal to the substrate).
    pub point_mm: Option<[f64; 3]>,
    /// The substrate's normal in the base frame (need not be unit length); its side is "up"
    /// for the sign of `deviation_mm`.
    pub normal: [f64; 3],
}

impl SubstrateParams {
    /// Range checks that the types cannot express; keys within the table.
    ///
    /// # Errors
    /// [`Invalid`] naming the first bad key.
    pub fn validate(&self) -> Result<(), Invalid> {
        let n = self.normal;
        let ok = n.iter().all(|v| v.is_finite()) && n.iter().map(|v| v * v).sum::<f64>() > 1e-18;
        check::require(ok, "normal", format!("{n:?}"), "must be a finite, non-zero vector")?;
        if let Some(p) = self.point_mm {
            check::finite("point_mm", &p, format!("{p:?}"))?;
        }
        Ok(())
    }
}

impl Default for SubstrateParams {
    fn default() -> Self {
        SubstrateParams { point_mm: None, normal: [0.0, 0.0, 1.0] }
    }
}

/// The `[placement]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlacementParams {
    /// The TCP velocity is the TCP's displacement over this interval around the frame, s.
    pub velocity_window_s: f64,
    /// How far back and ahead in time the TCP path is searched for the point under C0, s.
    pub path_window_s: f64,
    /// The TCP path counts as passing C0's point within this distance, mm.
    pub max_path_distance_mm: f64,
}

impl PlacementParams {
    /// Range checks that the types cannot express; keys within the table.
    ///
    /// # Errors
    /// [`Invalid`] naming the first bad key.
    pub fn validate(&self) -> Result<(), Invalid> {
        check::positive("velocity_window_s", self.velocity_window_s)?;
        check::positive("path_window_s", self.path_window_s)?;
        check::positive("max_path_distance_mm", self.max_path_distance_mm)?;
        Ok(())
    }
}

impl Default for PlacementParams {
    fn default() -> Self {
        PlacementParams { velocity_window_s: 0.04, path_window_s: 60.0, max_path_distance_mm: 5.0 }
    }
}

/// Everything that places one recording's frames.
#[derive(Clone, Debug)]
pub struct PlacementModel {
    chain: SerialChain,
    joints: JointLog,
    camera: PinholeCamera,
    hand_eye: Isometry3<f64>,
    tcp: Isometry3<f64>,
    plane: Option<(Point3<f64>, Unit<Vector3<f64>>)>,
    up: Unit<Vector3<f64>>,
    params: PlacementParams,
    tcp_path: Polyline,
    c0_px: PointPx,
}

/// The robot's state at one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameKinematics {
    /// Joints, rad.
    pub q_rad: Vec<f64>,
    /// Camera pose `T_C` in the base frame, mm.
    pub camera_pose: Isometry3<f64>,
    /// Torch tip, base frame, mm.
    pub tcp_mm: Point3<f64>,
    /// TCP velocity, mm/s (`None` when the log does not reach both sides of the window).
    pub tcp_velocity_mm_s: Option<Vector3<f64>>,
    /// Yoshikawa's manipulability (m, rad).
    pub manipulability: f64,
    /// Travel direction in the image, rad (`None`: the torch stands still).
    pub travel_direction_rad: Option<f64>,
    /// The tool frame's orientation in the base frame (`T_06·T_6T`'s rotation).
    pub tool_rotation: UnitQuaternion<f64>,
}

/// A polyline of points with times, mm and s.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Polyline {
    /// Vertices.
    pub points: Vec<Point3<f64>>,
    /// Time of each vertex (frame clock), s; empty for a planned path without times.
    pub times_s: Vec<f64>,
}

/// The nearest point of a polyline.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Nearest {
    /// The point, mm.
    pub point: Point3<f64>,
    /// Unit direction of its segment.
    pub direction: Unit<Vector3<f64>>,
    /// Distance to it, mm.
    pub distance_mm: f64,
    /// Index of the segment's first vertex.
    pub segment: usize,
}

impl Polyline {
    /// A polyline through `points`, dropping vertices closer than `min_spacing_mm` to the
    /// last one kept.
    pub fn thinned(points: impl IntoIterator<Item = (f64, Point3<f64>)>, min_spacing_mm: f64) -> Polyline {
        let mut out = Polyline::default();
        for (t, p) in points {
            if out.points.last().is_none_or(|q| (p - q).norm() >= min_spacing_mm) {
                out.points.push(p);
                out.times_s.push(t);
            }
        }
        out
    }

    /// The nearest point to `p` on segments whose vertices' times lie in `time_window`
    /// (every segment when the polyline has no times or the window is `None`).
    pub fn nearest(&self, p: &Point3<f64>, time_window: Option<(f64, f64)>) -> Option<Nearest> {
        let n = self.points.len();
        if n < 2 {
            return None;
        }
        let (lo, hi) = match (time_window, self.times_s.len() == n) {
            (Some((a, b)), true) => {
                let lo = self.times_s.partition_point(|&t| t < a).saturating_sub(1);
                let hi = self.times_s.partition_point(|&t| t <= b).min(n - 1);
                (lo, hi)
            }
            _ => (0, n - 1),
        };
        let mut best: Option<Nearest> = None;
        for i in lo..hi {
            let (a, b) = (self.points[i], self.points[i + 1]);
            let ab = b - a;
            let len2 = ab.norm_squared();
            if len2 <= 0.0 {
                continue;
            }
            let s = ((p - a).dot(&ab) / len2).clamp(0.0, 1.0);
            let q = a + ab * s;
            let d = (p - q).norm();
            if best.is_none_or(|b| d < b.distance_mm) {
                best = Some(Nearest { point: q, direction: Unit::new_normalize(ab), distance_mm: d, segment: i });
            }
        }
        best
    }

    /// Signed distance of `p` from the polyline across its direction, in the plane normal to
    /// `up`: positive to the left looking along the path from the `up` side, mm.
    pub fn deviation_mm(
        &self,
        p: &Point3<f64>,
        up: &Unit<Vector3<f64>>,
        time_window: Option<(f64, f64)>,
    ) -> Option<f64> {
        let (r, d) = self.offset_mm(p, up, time_window)?;
        let side = d.cross(&r).dot(up);
        Some(r.norm().copysign(side))
    }

    /// The offset of `p` from the polyline in the plane normal to `up` (from the nearest point
    /// to `p`, mm), and the polyline's direction there.
    pub fn offset_mm(
        &self,
        p: &Point3<f64>,
        up: &Unit<Vector3<f64>>,
        time_window: Option<(f64, f64)>,
    ) -> Option<(Vector3<f64>, Vector3<f64>)> {
        let near = self.nearest(p, time_window)?;
        let r = p - near.point;
        // Drop the out-of-plane part.
        Some((r - up.into_inner() * r.dot(up), near.direction.into_inner()))
    }

    /// Reads a planned path: CSV with `x_mm,y_mm` and optionally `z_mm` (base frame).
    ///
    /// # Errors
    /// [`PlannedPathError`] naming the file, and the row and column of a bad cell.
    pub fn read_csv(path: &std::path::Path) -> Result<Polyline, PlannedPathError> {
        Self::from_table(crate::base::table::Table::open(path, "path")?, path)
    }

    /// [`Polyline::read_csv`] from any reader; `path` only names the source in errors.
    ///
    /// # Errors
    /// As [`Polyline::read_csv`].
    pub fn read_csv_from(
        reader: impl std::io::Read + 'static,
        path: &std::path::Path,
    ) -> Result<Polyline, PlannedPathError> {
        Self::from_table(crate::base::table::Table::from_reader(reader, path)?, path)
    }

    /// The planned path of an open table.
    fn from_table(mut table: crate::base::table::Table, path: &std::path::Path) -> Result<Polyline, PlannedPathError> {
        let (Some(cx), Some(cy)) = (table.column("x_mm"), table.column("y_mm")) else {
            return Err(PlannedPathError::Columns { path: path.to_path_buf(), has: table.header() });
        };
        let cz = table.column("z_mm");
        let mut points = Vec::new();
        table.for_each_row(|row| -> Result<(), PlannedPathError> {
            let z = match cz {
                Some(c) => row.required(c, "z_mm")?,
                None => 0.0,
            };
            points.push(Point3::new(row.required(cx, "x_mm")?, row.required(cy, "y_mm")?, z));
            Ok(())
        })?;
        if points.len() < 2 {
            return Err(PlannedPathError::TooFewPoints { path: path.to_path_buf() });
        }
        Ok(Polyline { points, times_s: Vec::new() })
    }
}

impl PlacementModel {
    /// The joint log the frames are placed with.
    pub fn joints(&self) -> &JointLog {
        &self.joints
    }

    /// Sets up placement for a recording: `c0_px` is C0 in frame pixels, `camera` the pinhole
    /// model of the frames.
    ///
    /// # Errors
    /// [`RobotError`] if the log's joints do not fit the chain.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        chain: SerialChain,
        joints: JointLog,
        camera: PinholeCamera,
        hand_eye: &TransformParams,
        tcp: &TransformParams,
        substrate: &crate::kinematics::placement::SubstrateParams,
        params: &PlacementParams,
        c0_px: PointPx,
    ) -> Result<PlacementModel, RobotError> {
        if joints.dof() != chain.dof() {
            return Err(RobotError::JointCount { model: chain.name.clone(), expected: chain.dof(), got: joints.dof() });
        }
        let up = Unit::new_normalize(Vector3::from(substrate.normal));
        let plane = substrate.point_mm.map(|p| (Point3::from(p), up));
        let tcp_iso = tcp.isometry();
        let mut path = Vec::new();
        for (t, q) in joints.samples() {
            let p = chain.pose(q)? * tcp_iso;
            path.push((joints.frame_time(t), Point3::from(p.translation.vector)));
        }
        Ok(PlacementModel {
            tcp_path: Polyline::thinned(path, 0.1),
            chain,
            joints,
            camera,
            hand_eye: hand_eye.isometry(),
            tcp: tcp_iso,
            plane,
            up,
            params: params.clone(),
            c0_px,
        })
    }

    /// The TCP path over the whole log (thinned to 0.1 mm), frame clock.
    pub fn tcp_path(&self) -> &Polyline {
        &self.tcp_path
    }

    /// The substrate's "up" direction.
    pub fn up(&self) -> Unit<Vector3<f64>> {
        self.up
    }

    /// The time window in which the TCP path is searched around frame time `t`.
    pub fn path_window(&self, t: f64) -> (f64, f64) {
        (t - self.params.path_window_s, t + self.params.path_window_s)
    }

    fn tcp_at(&self, t: f64) -> Option<Point3<f64>> {
        let q = self.joints.at(t).ok()?;
        let p = self.chain.pose(&q).ok()? * self.tcp;
        Some(Point3::from(p.translation.vector))
    }

    /// The robot's state at frame time `t`.
    ///
    /// # Errors
    /// The [`JointReason`] when the log has no joints for `t`.
    pub fn kinematics(&self, t: f64) -> Result<FrameKinematics, JointReason> {
        let q = self.joints.at(t)?;
        let flange = self.chain.pose(&q).map_err(|_| JointReason::Nan)?;
        let manipulability = self.chain.manipulability(&q).map_err(|_| JointReason::Nan)?;
        let camera_pose = flange * self.hand_eye;
        let tool = flange * self.tcp;
        let tcp_mm = Point3::from(tool.translation.vector);
        let h = self.params.velocity_window_s / 2.0;
        let velocity = [(t - h, t + h), (t, t + 2.0 * h), (t - 2.0 * h, t)]
            .into_iter()
            .find_map(|(a, b)| Some((self.tcp_at(b)? - self.tcp_at(a)?) / (b - a)));
        let mut kin = FrameKinematics {
            q_rad: q,
            camera_pose,
            tcp_mm,
            tcp_velocity_mm_s: velocity,
            manipulability,
            travel_direction_rad: None,
            tool_rotation: tool.rotation,
        };
        kin.travel_direction_rad = self.travel_direction(&kin, t);
        Ok(kin)
    }

    /// The substrate point seen at frame pixel `p` (base frame, mm).
    pub fn locate(&self, kin: &FrameKinematics, p: PointPx) -> Option<Point3<f64>> {
        match self.plane {
            None => Some(kin.camera_pose * Point3::from(self.camera.ray(p) * self.camera.distance_mm)),
            Some((p0, n)) => self.camera.onto_plane(&kin.camera_pose, p, &p0, &n),
        }
    }

    /// The substrate distance between two frame pixels when a substrate plane is given (a
    /// tilted camera, where one scale for the whole image does not hold), mm; `None` without
    /// a plane, where the camera model's scale is exact.
    pub fn distance_on_plane_mm(&self, kin: &FrameKinematics, a: PointPx, b: PointPx) -> Option<f64> {
        self.plane?;
        Some((self.locate(kin, a)? - self.locate(kin, b)?).norm())
    }

    /// The frame pixel of a base-frame point.
    pub fn project(&self, kin: &FrameKinematics, p: &Point3<f64>) -> Option<PointPx> {
        self.camera.project(&kin.camera_pose.inverse_transform_point(p))
    }

    /// The image direction of travel at C0, rad (0 = +u, π/2 = +v).
    fn travel_direction(&self, kin: &FrameKinematics, t: f64) -> Option<f64> {
        let p0 = self.locate(kin, self.c0_px)?;
        let tangent = match self.tcp_path.nearest(&p0, Some(self.path_window(t))) {
            Some(n) if n.distance_mm <= self.params.max_path_distance_mm => n.direction.into_inner(),
            _ => {
                let v = kin.tcp_velocity_mm_s?;
                if v.norm() < 1e-6 {
                    return None;
                }
                v.normalize()
            }
        };
        let a = self.project(kin, &p0)?;
        let b = self.project(kin, &(p0 + tangent))?;
        let (du, dv) = (b.x - a.x, b.y - a.y);
        (du.hypot(dv) > 1e-9).then(|| dv.atan2(du))
    }
}

/// One row of `placement.csv`. Column names and order are a contract (`docs/csv.md`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlacementRow {
    /// 0-based frame index.
    pub frame: usize,
    /// Capture time, s.
    pub time_s: f64,
    /// 1 if the width row is valid and the centerline point could be placed.
    pub valid: u8,
    /// Centerline point C on the substrate, base frame, mm.
    pub x_mm: Option<f64>,
    /// See `x_mm`.
    pub y_mm: Option<f64>,
    /// See `x_mm`.
    pub z_mm: Option<f64>,
    /// Torch tip, base frame, mm.
    pub tcp_x_mm: Option<f64>,
    /// See `tcp_x_mm`.
    pub tcp_y_mm: Option<f64>,
    /// See `tcp_x_mm`.
    pub tcp_z_mm: Option<f64>,
    /// TCP speed (eq. 2.1), mm/s.
    pub travel_speed_mm_s: Option<f64>,
    /// Yoshikawa's manipulability, m and rad.
    pub manipulability: Option<f64>,
    /// Why the row is not valid, or `new_normal` from its width row; empty for a plain valid row.
    pub reason: Option<PlacementReason>,
    /// Signed lateral deviation of C from the planned (or TCP) path, mm, + to the left.
    pub deviation_mm: Option<f64>,
    /// Travel direction used in the image, degrees (0 = +u, 90 = +v).
    pub travel_direction_deg: Option<f64>,
    /// EKF estimate of the placement (`measure --ekf`), base frame, mm; empty without it.
    pub est_x_mm: Option<f64>,
    /// See `est_x_mm`.
    pub est_y_mm: Option<f64>,
    /// Standard uncertainty of C across the bead on the substrate, mm (the width row's
    /// `center_u_px` at its own px-to-mm scale); the EKF's measurement noise unless `Ŵ` is set.
    #[serde(default)]
    pub center_u_mm: Option<f64>,
    /// The lateral correction that would bring C onto the path, mm: `−deviation_mm`, across
    /// the travel direction in the substrate plane, + to the left looking along the path from
    /// the substrate's `normal` side (move the bead that way); empty where `deviation_mm` is.
    #[serde(default)]
    pub correction_mm: Option<f64>,
    /// Standard uncertainty of `correction_mm`, mm: C's own across the bead (`center_u_mm`).
    #[serde(default)]
    pub correction_u_mm: Option<f64>,
    /// `width_filtered_mm − [spec] width_nominal_mm`, mm; empty without a nominal width or a
    /// filtered width.
    #[serde(default)]
    pub width_error_mm: Option<f64>,
    /// `correction_mm` as a vector in the tool frame (the TCP's axes, `[tcp]`), its x
    /// component, mm: what a controller adds to the torch's position in tool coordinates.
    #[serde(default)]
    pub correction_tool_x_mm: Option<f64>,
    /// See `correction_tool_x_mm`: its y component, mm.
    #[serde(default)]
    pub correction_tool_y_mm: Option<f64>,
}

/// The `reason` column of `placement.csv`, typed until the row is written.
#[derive(Clone, Debug, PartialEq)]
pub enum PlacementReason {
    /// The frame's joints cannot be had from the log.
    Joints(JointReason),
    /// The frame's width row is not valid (its reason), or is `new_normal`.
    Width(Reason),
    /// The width row is not valid and says no reason.
    NotValid,
    /// The width row has no centerline point.
    NoCenter,
    /// C's viewing ray does not meet the substrate plane in front of the camera.
    RayMissesSubstrate,
}

impl PlacementReason {
    /// The text written to `placement.csv`: the joint or width reason's own code, or
    /// `not_valid`, `no_center`, `ray_misses_substrate`.
    pub fn code(&self) -> String {
        match self {
            PlacementReason::Joints(r) => r.code(),
            PlacementReason::Width(r) => r.code(),
            PlacementReason::NotValid => "not_valid".into(),
            PlacementReason::NoCenter => "no_center".into(),
            PlacementReason::RayMissesSubstrate => "ray_misses_substrate".into(),
        }
    }

    /// The reason whose [`PlacementReason::code`] is `text`; `None` for other text.
    pub fn from_code(text: &str) -> Option<PlacementReason> {
        match text {
            "not_valid" => Some(PlacementReason::NotValid),
            "no_center" => Some(PlacementReason::NoCenter),
            "ray_misses_substrate" => Some(PlacementReason::RayMissesSubstrate),
            _ => JointReason::from_code(text)
                .map(PlacementReason::Joints)
                .or_else(|| Reason::from_code(text).map(PlacementReason::Width)),
        }
    }
}

crate::base::code::serde_via_code!(PlacementReason);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deviation_is_signed_left_positive() {
        let path = Polyline {
            points: vec![Point3::new(0.0, 0.0, 0.0), Point3::new(10.0, 0.0, 0.0), Point3::new(20.0, 0.0, 0.0)],
            times_s: vec![],
        };
        let up = Vector3::z_axis();
        assert!((path.deviation_mm(&Point3::new(5.0, 0.7, 3.0), &up, None).unwrap() - 0.7).abs() < 1e-12);
        assert!((path.deviation_mm(&Point3::new(15.0, -0.2, 0.0), &up, None).unwrap() + 0.2).abs() < 1e-12);
    }

    #[test]
    fn thinning_and_windowed_search() {
        let pts = (0..1000).map(|i| (i as f64 * 0.01, Point3::new(i as f64 * 0.01, 0.0, 0.0)));
        let line = Polyline::thinned(pts, 0.1);
        // Every kept vertex at least 0.1 mm from the last; rounding of the 0.01 steps drops a few more.
        assert!(line.points.windows(2).all(|w| (w[1] - w[0]).norm() >= 0.1));
        assert!((90..=101).contains(&line.points.len()), "{}", line.points.len());
        let near = line.nearest(&Point3::new(3.05, 1.0, 0.0), Some((2.0, 4.0))).unwrap();
        assert!((near.distance_mm - 1.0).abs() < 1e-9);
        // Outside the window the nearest is the window's end.
        let far = line.nearest(&Point3::new(8.0, 0.0, 0.0), Some((2.0, 4.0))).unwrap();
        assert!(far.distance_mm > 3.5, "{}", far.distance_mm);
    }
}
