//! The Absolute action: joint angles that look at a ground point (SPEC sections 7 and 11).
//!
//! [`LookAtMode::NearestReachable`] solves the chain in closed form, offsets included, so the
//! target lands exactly on the image centre (to rounding) whenever the joints can reach it:
//!
//! 1. The target is moved into the torso frame relative to the pan joint (the base's roll and
//!    pitch are undone exactly).
//! 2. Pan: the optical centre sits `d` to the left of the pan axis whatever the joints (pan
//!    link y; 0 on both chains, the URDF's composed offsets cancel, see `chain.rs`; the solve
//!    keeps `d` general), and the line of sight runs along
//!    the pan link's x-z plane. The target at range `rho` and bearing `phi` about the pan axis
//!    lies in that plane, in front, for `pan = phi - asin(d / rho)`.
//! 3. Tilt: in the pan link's x-z plane, relative to the tilt joint, the target at range `r`
//!    and elevation `psi` is on the line of sight (optical offset `o_z` below the tilt link's
//!    x axis) for `tilt = asin(o_z / r) - psi`.
//!
//! Unreachable targets: the pan is wrapped into [-pi, pi) and clipped to the range first (a
//! target behind ends on the nearer pan limit; a target within `d` of the pan axis, under the
//! robot, takes the pan that brings it closest to the sight plane). Step 3 then runs for the
//! clipped pan, which puts the target on the image's middle row when the tilt allows it, and
//! the tilt is clipped (targets too close under the robot end at the lower tilt limit).

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};

use super::chain::BasePose;
use super::Camera;

/// How [`Camera::look_at`] turns a target into joint angles.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum LookAtMode {
    /// The exact joints for the target, clipped to the range when unreachable (default).
    #[default]
    NearestReachable,
    /// The reference code: one relative correction from the current joints, an axis whose
    /// result is out of range is not moved.
    ReferenceRelative,
}

impl Camera {
    /// Absolute action: joint angles `(pan_rad, tilt_rad)` that put ground point `target_m`
    /// (field frame, metres) at the image centre, clipped to the joint range when it cannot be
    /// reached (default), or, with [`LookAtMode::ReferenceRelative`], the reference code's
    /// behaviour: one relative correction from the current joints (alpha = atan2(x, z), beta =
    /// atan2(y, sqrt(x^2 + z^2)) of the target in the optical frame; tilt += beta, pan -= alpha
    /// wrapped into [-pi, pi) as Python's `%` does; an axis whose result is outside the range is
    /// not moved).
    pub fn look_at(
        &self,
        base: &BasePose,
        target_m: Vector2<f64>,
        current_pan_rad: f64,
        current_tilt_rad: f64,
        mode: LookAtMode,
    ) -> (f64, f64) {
        match mode {
            LookAtMode::NearestReachable => self.look_at_nearest(base, target_m, current_pan_rad),
            LookAtMode::ReferenceRelative => {
                self.look_at_relative(base, target_m, current_pan_rad, current_tilt_rad)
            }
        }
    }

    /// Closed-form solve of the chain (module doc), clipped to the range.
    fn look_at_nearest(&self, base: &BasePose, target_m: Vector2<f64>, pan_rad: f64) -> (f64, f64) {
        let target_base = base.point_in_base(Vector3::new(target_m.x, target_m.y, 0.0));
        let from_pan_joint = target_base - self.chain.base_to_pan_m;
        let pan = aim_pan(from_pan_joint, self.chain.lateral_offset_m()).unwrap_or(pan_rad);
        let pan = self.limits.clamp_pan_rad(pan);
        let (sp, cp) = pan.sin_cos();
        let from_tilt_joint = Vector2::new(cp * from_pan_joint.x + sp * from_pan_joint.y, from_pan_joint.z)
            - self.chain.pan_to_tilt_m.xz();
        let tilt = aim_tilt(from_tilt_joint, self.chain.tilt_to_optical_m.z);
        (pan, self.limits.clamp_tilt_rad(tilt))
    }

    /// The reference code's one-step relative correction.
    fn look_at_relative(
        &self,
        base: &BasePose,
        target_m: Vector2<f64>,
        pan_rad: f64,
        tilt_rad: f64,
    ) -> (f64, f64) {
        let pose = self.pose(base, pan_rad, tilt_rad);
        let p = pose.to_optical(Vector3::new(target_m.x, target_m.y, 0.0));
        let alpha = p.x.atan2(p.z);
        let beta = p.y.atan2((p.x * p.x + p.z * p.z).sqrt());
        let new_pan = wrap_angle(pan_rad - alpha);
        let new_tilt = tilt_rad + beta;
        (
            if self.limits.contains_pan_rad(new_pan) {
                new_pan
            } else {
                pan_rad
            },
            if self.limits.contains_tilt_rad(new_tilt) {
                new_tilt
            } else {
                tilt_rad
            },
        )
    }
}

/// Pan (radians, in [-pi, pi)) that brings `from_pan_joint` (torso frame, metres) into the sight
/// plane offset `lateral_m` to the left of the pan axis, in front; when the point is within
/// `lateral_m` of the axis, the pan that brings it closest. `None` for a point on the axis.
fn aim_pan(from_pan_joint: Vector3<f64>, lateral_m: f64) -> Option<f64> {
    let range_m = from_pan_joint.xy().norm();
    if range_m < 1e-9 {
        return None;
    }
    let bearing = from_pan_joint.y.atan2(from_pan_joint.x);
    Some(wrap_angle(
        bearing - (lateral_m / range_m).clamp(-1.0, 1.0).asin(),
    ))
}

/// Tilt (radians, positive down) that puts `from_tilt_joint` (pan link x, z, metres) on the line
/// of sight, which runs along the tilt link's x axis offset `optical_z_m` along its z.
fn aim_tilt(from_tilt_joint: Vector2<f64>, optical_z_m: f64) -> f64 {
    let elevation = from_tilt_joint.y.atan2(from_tilt_joint.x);
    let ratio = (optical_z_m / from_tilt_joint.norm()).clamp(-1.0, 1.0);
    ratio.asin() - elevation
}

/// An angle wrapped into [-pi, pi), as the reference's `(a + pi) % tau - pi`.
fn wrap_angle(angle_rad: f64) -> f64 {
    (angle_rad + PI).rem_euclid(TAU) - PI
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{base_at, camera, CHAINS};
    use super::super::CameraChain;
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    const CENTRE_PX: Vector2<f64> = Vector2::new(960.0, 540.0);

    fn pixel_of(cam: &Camera, base: &BasePose, joints: (f64, f64), target: Vector2<f64>) -> Vector2<f64> {
        let pose = cam.pose(base, joints.0, joints.1);
        pose.project(Vector3::new(target.x, target.y, 0.0))
            .expect("target in front")
    }

    #[test]
    fn reachable_targets_land_on_the_image_centre() {
        let bases = [
            base_at(4.5, 3.0),
            BasePose {
                x_m: 2.0,
                y_m: 1.0,
                roll_rad: 0.03,
                pitch_rad: -0.04,
                yaw_rad: 0.8,
            },
        ];
        for chain in CHAINS {
            let cam = camera(chain);
            for base in bases {
                for bearing_deg in [-75.0, -30.0, 0.0, 20.0, 70.0] {
                    for range_m in [1.0, 2.5, 6.0] {
                        let heading = base.yaw_rad + f64::to_radians(bearing_deg);
                        let target = Vector2::new(base.x_m, base.y_m)
                            + Vector2::new(heading.cos(), heading.sin()) * range_m;
                        let joints = cam.look_at(&base, target, 0.0, 0.0, LookAtMode::NearestReachable);
                        assert!(cam.limits().contains_pan_rad(joints.0));
                        assert!(cam.limits().contains_tilt_rad(joints.1));
                        let error = (pixel_of(&cam, &base, joints, target) - CENTRE_PX).norm();
                        assert!(
                            error < 1e-6,
                            "{chain:?} {bearing_deg} deg {range_m} m: {error} px"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn a_target_behind_is_clipped_to_the_pan_range() {
        let base = base_at(4.5, 3.0);
        for chain in CHAINS {
            let cam = camera(chain);
            let behind = Vector2::new(2.5, 3.0);
            let (pan, tilt) = cam.look_at(&base, behind, 0.0, 0.0, LookAtMode::NearestReachable);
            assert!((pan.abs() - FRAC_PI_2).abs() < 1e-12, "{chain:?}: pan {pan}");
            assert!(cam.limits().contains_tilt_rad(tilt));
            // Behind on the left: pan stops at +90 deg, the target stays on the middle row.
            let back_left = Vector2::new(4.5 - 1.0, 3.0 + 2.75);
            let joints = cam.look_at(&base, back_left, 0.0, 0.0, LookAtMode::NearestReachable);
            assert_eq!(joints.0, FRAC_PI_2);
            let pixel = pixel_of(&cam, &base, joints, back_left);
            assert!(
                (pixel.y - 540.0).abs() < 1e-6 && pixel.x < 960.0,
                "{chain:?}: {pixel}"
            );
        }
    }

    #[test]
    fn a_target_under_the_robot_is_clipped_to_the_tilt_range() {
        let base = base_at(4.5, 3.0);
        for chain in CHAINS {
            let cam = camera(chain);
            let under = Vector2::new(4.6, 3.0);
            let (_, tilt) = cam.look_at(&base, under, 0.2, 0.0, LookAtMode::NearestReachable);
            assert_eq!(tilt, cam.limits().tilt_max_rad, "{chain:?}");
        }
        let point = camera(CameraChain::PointCamera);
        let straight_down = point.look_at(
            &base,
            Vector2::new(4.5, 3.0),
            0.2,
            0.0,
            LookAtMode::NearestReachable,
        );
        assert_eq!(straight_down.0, 0.2, "no bearing: the pan stays");
    }

    #[test]
    fn reference_mode_applies_one_relative_correction() {
        let base = BasePose {
            x_m: 3.0,
            y_m: 2.0,
            yaw_rad: 0.3,
            ..BasePose::default()
        };
        let target = Vector2::new(5.0, 3.5);
        for chain in CHAINS {
            let cam = camera(chain);
            let (pan0, tilt0) = (-0.2, 0.1);
            let p = cam
                .pose(&base, pan0, tilt0)
                .to_optical(Vector3::new(target.x, target.y, 0.0));
            let alpha = f64::atan2(p.x, p.z);
            let beta = f64::atan2(p.y, (p.x * p.x + p.z * p.z).sqrt());
            let got = cam.look_at(&base, target, pan0, tilt0, LookAtMode::ReferenceRelative);
            assert_eq!(got, ((pan0 - alpha + PI).rem_euclid(TAU) - PI, tilt0 + beta));
        }
    }

    #[test]
    fn reference_mode_leaves_an_out_of_range_axis_alone() {
        let base = base_at(4.5, 3.0);
        let cam = camera(CameraChain::PointCamera);
        let mode = LookAtMode::ReferenceRelative;
        // Needs about 76 deg of tilt: tilt stays, pan (0 -> 0) is in range.
        let (pan, tilt) = cam.look_at(&base, Vector2::new(4.675, 3.0), 0.0, 0.5, mode);
        assert_eq!((pan, tilt), (0.0, 0.5));
        // Behind the robot: pan would leave the range and stays; tilt still corrects.
        let (pan, tilt) = cam.look_at(&base, Vector2::new(1.5, 3.1), 0.3, 0.2, mode);
        assert_eq!(pan, 0.3);
        assert_ne!(tilt, 0.2);
    }

    #[test]
    fn wrap_matches_python_modulo() {
        assert_eq!(wrap_angle(PI), -PI);
        assert!((wrap_angle(3.0 * PI / 2.0) + FRAC_PI_2).abs() < 1e-12);
        assert!((wrap_angle(-0.5) + 0.5).abs() < 1e-15);
    }
}
