//! Forward kinematics field -> `camera_optical_frame`, and the per-step [`CameraPose`].
//!
//! Both chains share one shape: field -> `base_footprint` (x, y, `R = Rz(yaw) Ry(pitch)
//! Rx(roll)`) -> translation to the pan joint -> `Rz(pan)` -> translation to the tilt joint ->
//! `Ry(tilt)` -> translation to the optical centre -> the fixed optical rotation (optical z =
//! link x, optical x = -link y, optical y = -link z). Every translation is given in a frame
//! aligned with the torso at zero joints (x forward, y left, z up) that turns with the joints
//! before it. They differ in the translations (SPEC section 4):
//!
//! - **Wolfgang-OP URDF**: the URDF's joint origins carry rotations (HeadPan rpy (-pi, 0, 0),
//!   axis (0, 0, -1); HeadTilt rpy (-pi/2, 0, 0), axis (0, 0, 1); optical frame rpy (pi,
//!   -pi/2, 0)), so their xyz values are composed through them: base_footprint -> pan joint
//!   (-0.0095, 0, h + 0.2345), pan joint -> tilt joint (0.036, -0.0235, 0.024), tilt joint ->
//!   optical centre (0.0432, 0.0235, 0.08). At zero joints the optical centre is (0.0697, 0,
//!   h + 0.3385): no lateral offset. The torso height h is `camera_height_m - 0.3385`, so the
//!   optical centre is `camera_height_m` above the ground at zero joints: h = 0.3615 m with the
//!   default 0.70 m (the reference's camera height). URDF HeadTilt = -(tilt down). The URDF's
//!   `camera` link (0.0437, 0.0795, -0.0235) lies 0.5 mm from the optical frame and adds
//!   nothing. The test `urdf_composition_matches_the_chain` composes the URDF's own xyz/rpy/axis
//!   values with 4x4 transforms and checks this chain against it.
//! - **Point camera**: the pan joint at `camera_height_m` above `base_footprint`, no other
//!   offsets, so pan and tilt turn about the optical centre.

use nalgebra::{Matrix3, Vector2, Vector3};

use super::{Camera, CameraChain, Intrinsics};

/// Wolfgang-OP: torso -> pan joint, torso frame, metres (URDF HeadPan xyz).
const HEAD_PAN_ORIGIN_M: [f64; 3] = [-0.0095, 0.0, 0.2345];
/// Wolfgang-OP: pan joint -> tilt joint in the torso-aligned frame turned by pan, metres (URDF
/// HeadTilt xyz (0.036, 0.0235, -0.024) through the HeadPan rpy (-pi, 0, 0)).
const HEAD_TILT_ORIGIN_M: [f64; 3] = [0.036, -0.0235, 0.024];
/// Wolfgang-OP: tilt joint -> optical centre in the torso-aligned frame turned by pan and tilt,
/// metres (URDF optical xyz (0.0432, 0.08, -0.0235) through both joint rpys, Rx(pi / 2)).
const OPTICAL_ORIGIN_M: [f64; 3] = [0.0432, 0.0235, 0.08];
/// Height of the optical centre above the torso at zero joints, metres (0.3385).
pub(super) const URDF_HEAD_HEIGHT_M: f64 = HEAD_PAN_ORIGIN_M[2] + HEAD_TILT_ORIGIN_M[2] + OPTICAL_ORIGIN_M[2];

/// The fixed translations of a chain, each in its parent frame, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct ChainOffsets {
    /// `base_footprint` -> pan joint, base frame.
    pub(super) base_to_pan_m: Vector3<f64>,
    /// Pan joint -> tilt joint, pan link frame.
    pub(super) pan_to_tilt_m: Vector3<f64>,
    /// Tilt joint -> optical centre, tilt link frame.
    pub(super) tilt_to_optical_m: Vector3<f64>,
}

impl ChainOffsets {
    /// The offsets of `chain` with the optical centre `camera_height_m` up at zero joints.
    pub(super) fn new(chain: CameraChain, camera_height_m: f64) -> Self {
        match chain {
            CameraChain::WolfgangUrdf => {
                let torso_height_m = camera_height_m - URDF_HEAD_HEIGHT_M;
                Self {
                    base_to_pan_m: Vector3::from(HEAD_PAN_ORIGIN_M) + Vector3::z() * torso_height_m,
                    pan_to_tilt_m: Vector3::from(HEAD_TILT_ORIGIN_M),
                    tilt_to_optical_m: Vector3::from(OPTICAL_ORIGIN_M),
                }
            }
            CameraChain::PointCamera => Self {
                base_to_pan_m: Vector3::z() * camera_height_m,
                pan_to_tilt_m: Vector3::zeros(),
                tilt_to_optical_m: Vector3::zeros(),
            },
        }
    }

    /// Offset of the optical centre to the left of the pan axis (pan link y), metres; the
    /// tilt joint does not change it (0 on both chains: the URDF's -0.0235 and +0.0235 cancel).
    pub(super) fn lateral_offset_m(&self) -> f64 {
        self.pan_to_tilt_m.y + self.tilt_to_optical_m.y
    }
}

/// The robot's `base_footprint` pose in the field frame (on the z = 0 plane), with the small
/// roll/pitch sway of the noise model.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BasePose {
    /// Position x, metres.
    pub x_m: f64,
    /// Position y, metres.
    pub y_m: f64,
    /// Roll about the base x axis, radians.
    pub roll_rad: f64,
    /// Pitch about the base y axis, radians.
    pub pitch_rad: f64,
    /// Heading about the field z axis, radians (0 = facing +x).
    pub yaw_rad: f64,
}

/// A base pose's frame, computed once per pose: its axes, its origin, and the sine and cosine
/// of its yaw that the axes are built from (the observation's heading entries use them too).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BaseFrame {
    /// The field-frame directions of the base x, y and z axes.
    axes: [Vector3<f64>; 3],
    /// The origin of `base_footprint` in the field frame, metres.
    origin_m: Vector3<f64>,
    /// `yaw_rad.sin_cos()`.
    heading_sin_cos: (f64, f64),
}

impl BaseFrame {
    /// `(sin yaw, cos yaw)` of the base, as `f64::sin_cos` gives them.
    pub fn heading_sin_cos(&self) -> (f64, f64) {
        self.heading_sin_cos
    }
}

impl BasePose {
    /// The field-frame directions of the base x, y and z axes: the columns of
    /// `Rz(yaw) Ry(pitch) Rx(roll)`.
    pub(super) fn axes(&self) -> [Vector3<f64>; 3] {
        self.frame().axes
    }

    /// The base's frame: three `sin_cos`.
    pub fn frame(&self) -> BaseFrame {
        let (sr, cr) = self.roll_rad.sin_cos();
        let (sp, cp) = self.pitch_rad.sin_cos();
        let (sy, cy) = self.yaw_rad.sin_cos();
        BaseFrame {
            axes: [
                Vector3::new(cy * cp, sy * cp, -sp),
                Vector3::new(cy * sp * sr - sy * cr, sy * sp * sr + cy * cr, cp * sr),
                Vector3::new(cy * sp * cr + sy * sr, sy * sp * cr - cy * sr, cp * cr),
            ],
            origin_m: self.origin_m(),
            heading_sin_cos: (sy, cy),
        }
    }

    /// The origin of `base_footprint` in the field frame, metres.
    pub(super) fn origin_m(&self) -> Vector3<f64> {
        Vector3::new(self.x_m, self.y_m, 0.0)
    }

    /// A field-frame point expressed in `base_footprint`, metres.
    pub(super) fn point_in_base(&self, p_field_m: Vector3<f64>) -> Vector3<f64> {
        let d = p_field_m - self.origin_m();
        let [x, y, z] = self.axes();
        Vector3::new(x.dot(&d), y.dot(&d), z.dot(&d))
    }
}

/// `a * v.x + b * v.y + c * v.z`: a vector given in the frame with axes a, b, c.
fn in_frame(axes: [&Vector3<f64>; 3], v: &Vector3<f64>) -> Vector3<f64> {
    axes[0] * v.x + axes[1] * v.y + axes[2] * v.z
}

impl Camera {
    /// Full forward kinematics field -> `camera_optical_frame` for this base pose and joint
    /// angles (radians). Five `sin_cos`, a few 3-vector operations, no allocation.
    pub fn pose(&self, base: &BasePose, pan_rad: f64, tilt_rad: f64) -> CameraPose {
        self.pose_in(&base.frame(), pan_rad, tilt_rad)
    }

    /// The pose on a base frame already computed ([`BasePose::frame`]): two `sin_cos`.
    pub fn pose_in(&self, frame: &BaseFrame, pan_rad: f64, tilt_rad: f64) -> CameraPose {
        self.pose_on(&frame.axes, frame.origin_m, pan_rad, tilt_rad)
    }

    /// The poses at joint angles `(pan_rad, tilt_rad)` and at the same angles turned by
    /// `(d_pan_rad, d_tilt_rad)`, on one base frame: four `sin_cos`.
    pub fn pose_and_turned(
        &self,
        frame: &BaseFrame,
        (pan_rad, tilt_rad): (f64, f64),
        (d_pan_rad, d_tilt_rad): (f64, f64),
    ) -> (CameraPose, CameraPose) {
        (
            self.pose_in(frame, pan_rad, tilt_rad),
            self.pose_in(frame, pan_rad + d_pan_rad, tilt_rad + d_tilt_rad),
        )
    }

    /// The pose on a base with field-frame `axes` (of [`BasePose::axes`]) at `origin_m`.
    fn pose_on(&self, axes: &[Vector3<f64>; 3], origin_m: Vector3<f64>, pan_rad: f64, tilt_rad: f64) -> CameraPose {
        let [base_x, base_y, base_z] = *axes;
        let (sp, cp) = pan_rad.sin_cos();
        let pan_x = base_x * cp + base_y * sp;
        let pan_y = base_y * cp - base_x * sp;
        let (st, ct) = tilt_rad.sin_cos();
        let link_x = pan_x * ct - base_z * st;
        let link_z = pan_x * st + base_z * ct;
        let offsets = &self.chain;
        let centre_m = origin_m
            + in_frame([&base_x, &base_y, &base_z], &offsets.base_to_pan_m)
            + in_frame([&pan_x, &pan_y, &base_z], &offsets.pan_to_tilt_m)
            + in_frame([&link_x, &pan_y, &link_z], &offsets.tilt_to_optical_m);
        let optical_from_field =
            Matrix3::from_rows(&[-pan_y.transpose(), -link_z.transpose(), link_x.transpose()]);
        CameraPose {
            optical_from_field,
            centre_m,
            intrinsics: self.intrinsics,
            horizon_ray_scale: self.horizon_ray_scale,
        }
    }
}

/// Pose of the optical frame (x right, y down, z forward) for one step, with the intrinsics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraPose {
    /// Rotation field -> optical; its rows are the optical axes in the field frame.
    optical_from_field: Matrix3<f64>,
    /// Optical centre in the field frame, metres.
    centre_m: Vector3<f64>,
    intrinsics: Intrinsics,
    /// See `CameraConfig::horizon_ray_scale`.
    horizon_ray_scale: f64,
}

impl CameraPose {
    /// A field point (metres) in the optical frame (metres).
    pub fn to_optical(&self, p_field: Vector3<f64>) -> Vector3<f64> {
        self.optical_from_field * (p_field - self.centre_m)
    }

    /// Pixel (u, v) of a field point, `None` when behind the camera (optical z < 0); not
    /// finite when z = 0.
    pub fn project(&self, p_field: Vector3<f64>) -> Option<Vector2<f64>> {
        let p = self.to_optical(p_field);
        (p.z >= 0.0).then(|| self.intrinsics.pixel(p))
    }

    /// SPEC visibility of a ground point (metres): optical z >= 0 and 0 < u <= width and
    /// 0 < v <= height (so z = 0 is never visible).
    pub fn is_visible(&self, p_ground_m: Vector2<f64>) -> bool {
        self.project(Vector3::new(p_ground_m.x, p_ground_m.y, 0.0))
            .is_some_and(|pixel| self.intrinsics.contains(pixel))
    }

    /// Ground footprint of the image, field frame, metres: the corners (w, 0), (w, h), (0, h),
    /// (0, 0) cast onto z = 0. As in the reference, the point is `centre + t * ray` with the
    /// ray's optical z = 1, and a ray at or above the horizon (t <= 0, or t not finite) gets
    /// `t = horizon_ray_scale`.
    pub fn fov_polygon(&self) -> [Vector2<f64>; 4] {
        let (w, h) = (self.intrinsics.width_px, self.intrinsics.height_px);
        [
            Vector2::new(w, 0.0),
            Vector2::new(w, h),
            Vector2::new(0.0, h),
            Vector2::zeros(),
        ]
        .map(|corner| self.ground_point(corner))
    }

    /// Where the ray through `pixel` meets the ground, cut at the horizon scale.
    fn ground_point(&self, pixel: Vector2<f64>) -> Vector2<f64> {
        let ray = self.optical_from_field.tr_mul(&self.intrinsics.ray(pixel));
        let t = -self.centre_m.z / ray.z;
        let t = if t > 0.0 && t.is_finite() {
            t
        } else {
            self.horizon_ray_scale
        };
        (self.centre_m + ray * t).xy()
    }

    /// Where the direction `q_optical` (optical frame, e.g. another pose's
    /// [`to_optical`](Self::to_optical) of a point) meets the ground from this pose's centre;
    /// `None` at or above the horizon.
    pub fn cast_optical(&self, q_optical: Vector3<f64>) -> Option<Vector2<f64>> {
        let ray = self.optical_from_field.tr_mul(&q_optical);
        let t = -self.centre_m.z / ray.z;
        (t > 0.0 && t.is_finite()).then(|| (self.centre_m + ray * t).xy())
    }

    /// The optical centre in the field frame, metres.
    pub fn optical_centre_m(&self) -> Vector3<f64> {
        self.centre_m
    }

    /// The viewing direction (optical z) in the field frame, a unit vector.
    pub fn optical_axis(&self) -> Vector3<f64> {
        self.optical_from_field.row(2).transpose()
    }

    /// The intrinsics this pose projects with.
    pub fn intrinsics(&self) -> Intrinsics {
        self.intrinsics
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{base_at, camera, CHAINS};
    use super::*;
    use nalgebra::{Matrix4, Rotation3, Unit};
    use std::f64::consts::FRAC_PI_2;

    fn swaying_bases() -> [BasePose; 3] {
        [
            BasePose::default(),
            BasePose {
                x_m: 4.5,
                y_m: 3.0,
                yaw_rad: 2.0,
                ..BasePose::default()
            },
            BasePose {
                x_m: 1.0,
                y_m: 5.0,
                roll_rad: 0.03,
                pitch_rad: -0.02,
                yaw_rad: -2.5,
            },
        ]
    }

    #[test]
    fn base_axes_match_nalgebra_euler_angles() {
        let base = swaying_bases()[2];
        let r = Rotation3::from_euler_angles(base.roll_rad, base.pitch_rad, base.yaw_rad);
        for (i, axis) in base.axes().iter().enumerate() {
            assert!((axis - r.matrix().column(i)).norm() < 1e-12);
        }
    }

    #[test]
    fn optical_centre_is_at_camera_height_at_zero_joints() {
        for chain in CHAINS {
            let pose = camera(chain).pose(&BasePose::default(), 0.0, 0.0);
            assert!((pose.optical_centre_m().z - 0.70).abs() < 1e-12, "{chain:?}");
            assert!((pose.optical_axis() - Vector3::x()).norm() < 1e-12);
        }
        let urdf = camera(CameraChain::WolfgangUrdf).chain;
        assert!((urdf.base_to_pan_m.z - HEAD_PAN_ORIGIN_M[2] - 0.3615).abs() < 1e-12, "h = 0.3615 m");
        assert!(urdf.lateral_offset_m().abs() < 1e-15, "no lateral offset");
    }

    /// A URDF origin (xyz, rpy with R = Rz(y) Ry(p) Rx(r)) as a 4x4 transform.
    fn urdf_origin(xyz: [f64; 3], rpy: [f64; 3]) -> Matrix4<f64> {
        let r = Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]);
        let mut t = r.to_homogeneous();
        t.fixed_view_mut::<3, 1>(0, 3).copy_from(&Vector3::from(xyz));
        t
    }

    /// A revolute joint about `axis` (in the joint frame) by `angle_rad`, as a 4x4 transform.
    fn urdf_joint(axis: [f64; 3], angle_rad: f64) -> Matrix4<f64> {
        Rotation3::from_axis_angle(&Unit::new_normalize(Vector3::from(axis)), angle_rad).to_homogeneous()
    }

    /// SPEC section 4: the Wolfgang-OP URDF's own joint origins and axes, composed generically
    /// (field -> base_footprint -> torso at h = 0.3615 m -> HeadPan -> HeadTilt -> optical
    /// frame), give the simulation's optical pose to 1e-9 at every (pan, tilt).
    #[test]
    fn urdf_composition_matches_the_chain() {
        use std::f64::consts::PI;
        let cam = camera(CameraChain::WolfgangUrdf);
        for base in swaying_bases() {
            let field_to_base = urdf_origin([base.x_m, base.y_m, 0.0], [base.roll_rad, base.pitch_rad, base.yaw_rad]);
            let base_to_torso = urdf_origin([0.0, 0.0, 0.3615], [0.0, 0.0, 0.0]);
            for (pan_deg, tilt_deg) in [(0.0, 0.0), (30.0, 10.0), (-90.0, 60.0), (90.0, 45.0), (-17.0, 3.0)] {
                let (pan_rad, tilt_rad) = (f64::to_radians(pan_deg), f64::to_radians(tilt_deg));
                let head_pan = urdf_origin([-0.0095, 0.0, 0.2345], [-PI, 0.0, 0.0]) * urdf_joint([0.0, 0.0, -1.0], pan_rad);
                // URDF HeadTilt = -(tilt down).
                let head_tilt =
                    urdf_origin([0.036, 0.0235, -0.024], [-PI / 2.0, 0.0, 0.0]) * urdf_joint([0.0, 0.0, 1.0], -tilt_rad);
                let optical = urdf_origin([0.0432, 0.08, -0.0235], [PI, -PI / 2.0, 0.0]);
                let t = field_to_base * base_to_torso * head_pan * head_tilt * optical;
                let pose = cam.pose(&base, pan_rad, tilt_rad);
                let centre: Vector3<f64> = t.fixed_view::<3, 1>(0, 3).into();
                let field_from_optical: Matrix3<f64> = t.fixed_view::<3, 3>(0, 0).into();
                assert!((pose.optical_centre_m() - centre).norm() < 1e-9, "{pan_deg} {tilt_deg}: {centre}");
                let rotation_error = (pose.optical_from_field - field_from_optical.transpose()).abs().max();
                assert!(rotation_error < 1e-9, "{pan_deg} {tilt_deg}: {rotation_error}");
            }
        }
        let at_zero = cam.pose(&BasePose::default(), 0.0, 0.0).optical_centre_m();
        assert!((at_zero - Vector3::new(0.0697, 0.0, 0.70)).norm() < 1e-12, "{at_zero}");
    }

    #[test]
    fn points_on_the_optical_axis_project_to_the_image_centre() {
        for chain in CHAINS {
            let cam = camera(chain);
            for base in swaying_bases() {
                for (pan_deg, tilt_deg) in [(0.0, 0.0), (45.0, 30.0), (-80.0, 60.0), (10.0, 5.0)] {
                    let pose = cam.pose(&base, f64::to_radians(pan_deg), f64::to_radians(tilt_deg));
                    let p = pose.optical_centre_m() + pose.optical_axis() * 3.0;
                    let pixel = pose.project(p).unwrap();
                    assert!((pixel - Vector2::new(960.0, 540.0)).norm() < 1e-9, "{pixel}");
                    assert!((pose.optical_axis().norm() - 1.0).abs() < 1e-12);
                }
            }
        }
    }

    #[test]
    fn footprint_at_tilt_60_matches_the_analytic_fov() {
        let tilt = 60_f64.to_radians();
        let pose = camera(CameraChain::PointCamera).pose(&BasePose::default(), 0.0, tilt);
        let half_v = (35_f64.to_radians().tan() * 1080.0 / 1920.0).atan();
        let (near, far) = (tilt + half_v, tilt - half_v);
        let near_m = 0.7 / near.tan();
        let far_m = 0.7 / far.tan();
        let half_width = |angle: f64| 35_f64.to_radians().tan() * 0.7 * half_v.cos() / angle.sin();
        let expected = [
            Vector2::new(far_m, -half_width(far)),
            Vector2::new(near_m, -half_width(near)),
            Vector2::new(near_m, half_width(near)),
            Vector2::new(far_m, half_width(far)),
        ];
        for (got, want) in pose.fov_polygon().iter().zip(expected) {
            assert!((got - want).norm() < 1e-9, "{got} vs {want}");
        }
    }

    #[test]
    fn footprint_at_tilt_0_cuts_the_far_corners_at_the_horizon_scale() {
        let base = base_at(2.0, 3.0);
        let pose = camera(CameraChain::PointCamera).pose(&base, 0.0, 0.0);
        let tan_h = 35_f64.to_radians().tan();
        let near_m = 0.7 * 1920.0 / (1080.0 * tan_h);
        let expected = [
            Vector2::new(2.0 + 1000.0, 3.0 - 1000.0 * tan_h),
            Vector2::new(2.0 + near_m, 3.0 - near_m * tan_h),
            Vector2::new(2.0 + near_m, 3.0 + near_m * tan_h),
            Vector2::new(2.0 + 1000.0, 3.0 + 1000.0 * tan_h),
        ];
        for (got, want) in pose.fov_polygon().iter().zip(expected) {
            assert!((got - want).norm() < 1e-6, "{got} vs {want}");
        }
    }

    /// Crossing-number test, and whether `p` is within 1 mm of an edge.
    fn in_polygon(poly: &[Vector2<f64>; 4], p: Vector2<f64>) -> (bool, bool) {
        let mut inside = false;
        let mut near_edge = false;
        for i in 0..4 {
            let (a, b) = (poly[i], poly[(i + 1) % 4]);
            if (a.y > p.y) != (b.y > p.y) && p.x < a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y) {
                inside = !inside;
            }
            let t = ((p - a).dot(&(b - a)) / (b - a).norm_squared()).clamp(0.0, 1.0);
            near_edge |= (a + (b - a) * t - p).norm() < 1e-3;
        }
        (inside, near_edge)
    }

    #[test]
    fn visibility_agrees_with_the_footprint_on_a_grid() {
        let flat = BasePose {
            x_m: 4.0,
            y_m: 3.0,
            yaw_rad: 0.4,
            ..BasePose::default()
        };
        let swaying = BasePose {
            roll_rad: 0.02,
            pitch_rad: -0.03,
            ..flat
        };
        let cases = [
            (flat, 0.0, 0.0),
            (flat, 0.5, 60.0),
            (swaying, -1.2, 35.0),
            (swaying, 0.0, 45.0),
        ];
        for chain in CHAINS {
            for (base, pan_rad, tilt_deg) in cases {
                let pose = camera(chain).pose(&base, pan_rad, f64::to_radians(tilt_deg));
                let poly = pose.fov_polygon();
                let mut seen = 0;
                for i in 0..=150 {
                    for j in 0..=100 {
                        let p = Vector2::new(-2.0 + 0.1 * f64::from(i), -2.0 + 0.1 * f64::from(j));
                        let (inside, near_edge) = in_polygon(&poly, p);
                        assert!(near_edge || inside == pose.is_visible(p), "{chain:?} {p}");
                        seen += usize::from(inside);
                    }
                }
                assert!(seen > 20, "{chain:?}: footprint too small ({seen} cells)");
            }
        }
    }

    #[test]
    fn positive_pan_looks_left() {
        for chain in CHAINS {
            let cam = camera(chain);
            let base = base_at(4.5, 3.0);
            let left = Vector2::new(4.5, 5.0);
            let tilt = 30_f64.to_radians();
            assert!(!cam.pose(&base, 0.0, tilt).is_visible(left));
            assert!(cam.pose(&base, FRAC_PI_2, tilt).is_visible(left));
            assert!(!cam.pose(&base, -FRAC_PI_2, tilt).is_visible(left));
        }
    }

    #[test]
    fn behind_the_camera_is_neither_projected_nor_visible() {
        let pose = camera(CameraChain::WolfgangUrdf).pose(&BasePose::default(), 0.0, 0.3);
        assert_eq!(pose.project(Vector3::new(-2.0, 0.0, 0.0)), None);
        assert!(!pose.is_visible(Vector2::new(-2.0, 0.0)));
    }

    fn assert_copy<T: Copy>() {}

    #[test]
    fn pose_is_a_deterministic_copy_value() {
        assert_copy::<CameraPose>();
        assert_copy::<Camera>();
        assert_copy::<BasePose>();
        let cam = camera(CameraChain::WolfgangUrdf);
        let base = swaying_bases()[2];
        assert_eq!(cam.pose(&base, 0.3, 0.4), cam.pose(&base, 0.3, 0.4));
    }
}
