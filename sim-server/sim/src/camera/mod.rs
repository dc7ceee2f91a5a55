//! The agent's head camera: configuration, joint range, intrinsics and kinematics (SPEC section 4).
//!
//! A [`Camera`] is built once per env from a [`CameraConfig`]. Each step, [`Camera::pose`] runs
//! the forward kinematics for the robot's [`BasePose`] and the neck joints, and the resulting
//! [`CameraPose`] answers projection, visibility and field-of-view queries.
//! [`Camera::look_at`] solves the Absolute action (SPEC section 7).
//!
//! Frames: the field frame is the one of `crate::field`. `base_footprint` lies on the ground
//! under the robot, x forward, y left, z up. The optical frame has x right, y down and z forward
//! (the ROS `camera_optical_frame`). Pan turns about the base z axis, positive to the left; tilt
//! turns about the pan link's y axis, positive looking down.
//!
//! # Layout
//! - `chain`: the two kinematic chains, [`BasePose`], [`CameraPose`] and [`Camera::pose`].
//! - `look_at`: [`LookAtMode`] and [`Camera::look_at`].
//!
//! ```
//! use lookout_sim::{BasePose, Camera, CameraConfig};
//! use nalgebra::Vector2;
//!
//! let camera = Camera::new(&CameraConfig::default());
//! let robot = BasePose { x_m: 4.5, y_m: 3.0, ..BasePose::default() };
//! let pose = camera.pose(&robot, 0.0, 30_f64.to_radians());
//! assert!(pose.is_visible(Vector2::new(6.0, 3.0)));
//! assert!(!pose.is_visible(Vector2::new(2.0, 3.0)));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::validate::{require, Invalid};

mod chain;
mod look_at;
#[cfg(test)]
mod test_support;

pub use chain::{BaseFrame, BasePose, CameraPose};
pub use look_at::LookAtMode;

use chain::{ChainOffsets, URDF_HEAD_HEIGHT_M};

/// Which kinematic chain carries the camera.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum CameraChain {
    /// The Wolfgang-OP URDF neck with its joint and camera offsets (thesis, default).
    #[default]
    WolfgangUrdf,
    /// A point camera turning about its own optical centre, no offsets (reference code).
    PointCamera,
}

/// Camera and neck parameters.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct CameraConfig {
    /// Image width, pixels. Default 1920.
    pub width_px: u32,
    /// Image height, pixels. Default 1080.
    pub height_px: u32,
    /// Horizontal field of view, degrees. Default 70.
    pub horizontal_fov_deg: f64,
    /// Kinematic chain. Default `wolfgang_urdf` (the `reference` profile uses `point_camera`).
    pub chain: CameraChain,
    /// Optical centre height above the ground at zero joint angles, metres. Default 0.70.
    /// With the URDF chain it sets the torso height; with the point camera it is its height.
    pub camera_height_m: f64,
    /// Ray parameter (optical z = 1) at which field-of-view corner rays at or above the horizon
    /// are cut, metres along optical z. Default 1000.
    pub horizon_ray_scale: f64,
    /// Lower pan limit, degrees, positive = left. Default -90.
    pub pan_min_deg: f64,
    /// Upper pan limit, degrees, positive = left. Default 90.
    pub pan_max_deg: f64,
    /// Lower tilt limit, degrees, positive = down. Default 0 (horizontal).
    pub tilt_min_deg: f64,
    /// Upper tilt limit, degrees, positive = down. Default 60.
    pub tilt_max_deg: f64,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self::thesis()
    }
}

impl CameraConfig {
    /// The thesis' camera: a 1920 x 1080 image with 70 deg horizontal FOV on the Wolfgang-OP
    /// neck, pan +-90 deg, tilt 0..60 deg down, optical centre 0.70 m up as in the reference
    /// code; corner rays above the horizon are cut at the reference's ray parameter of 1000.
    pub fn thesis() -> Self {
        Self {
            width_px: 1920,
            height_px: 1080,
            horizontal_fov_deg: 70.0,
            chain: CameraChain::WolfgangUrdf,
            camera_height_m: 0.70,
            horizon_ray_scale: 1000.0,
            pan_min_deg: -90.0,
            pan_max_deg: 90.0,
            tilt_min_deg: 0.0,
            tilt_max_deg: 60.0,
        }
    }

    /// The reference implementation's camera: the thesis values on a point camera
    /// (SPEC section 11).
    pub fn reference() -> Self {
        Self {
            chain: CameraChain::PointCamera,
            ..Self::thesis()
        }
    }

    /// Checks every field; on failure returns the offending key and what is wrong with it.
    pub fn validate(&self) -> Result<(), Invalid> {
        require(self.width_px > 0, "width_px", "must be at least 1 pixel")?;
        require(self.height_px > 0, "height_px", "must be at least 1 pixel")?;
        let fov_ok = self.horizontal_fov_deg > 0.0 && self.horizontal_fov_deg < 180.0;
        require(fov_ok, "horizontal_fov_deg", "must be in (0, 180) degrees")?;
        let height_ok = self.camera_height_m.is_finite() && self.camera_height_m > 0.0;
        require(
            height_ok,
            "camera_height_m",
            "must be a positive number of metres",
        )?;
        let urdf_ok = self.chain != CameraChain::WolfgangUrdf || self.camera_height_m > URDF_HEAD_HEIGHT_M;
        let urdf_msg = format!("must exceed {URDF_HEAD_HEIGHT_M} m (the head) with wolfgang_urdf");
        require(urdf_ok, "camera_height_m", &urdf_msg)?;
        let scale_ok = self.horizon_ray_scale.is_finite() && self.horizon_ray_scale > 0.0;
        require(scale_ok, "horizon_ray_scale", "must be a positive number")?;
        check_range(
            self.pan_min_deg,
            self.pan_max_deg,
            180.0,
            ("pan_min_deg", "pan_max_deg"),
        )?;
        check_range(
            self.tilt_min_deg,
            self.tilt_max_deg,
            90.0,
            ("tilt_min_deg", "tilt_max_deg"),
        )
    }
}

/// `Ok` when `ok`, else the key and problem.
/// A joint range `min < max` inside [-bound, bound] degrees.
fn check_range(min: f64, max: f64, bound: f64, keys: (&str, &str)) -> Result<(), Invalid> {
    let within = format!("must be in [-{bound}, {bound}] degrees");
    require((-bound..=bound).contains(&min), keys.0, &within)?;
    require((-bound..=bound).contains(&max), keys.1, &within)?;
    require(min < max, keys.1, &format!("must exceed {}", keys.0))
}

/// Neck joint range in radians, with the linear maps to and from normalised [0, 1] values
/// (`pan_n = (pan - min) / (max - min)`, likewise tilt). The maps do not clip.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits {
    /// Lower pan limit, radians (positive = left).
    pub pan_min_rad: f64,
    /// Upper pan limit, radians.
    pub pan_max_rad: f64,
    /// Lower tilt limit, radians (positive = down).
    pub tilt_min_rad: f64,
    /// Upper tilt limit, radians.
    pub tilt_max_rad: f64,
}

impl JointLimits {
    /// The range of `cfg`, converted to radians.
    pub fn from_config(cfg: &CameraConfig) -> Self {
        Self {
            pan_min_rad: cfg.pan_min_deg.to_radians(),
            pan_max_rad: cfg.pan_max_deg.to_radians(),
            tilt_min_rad: cfg.tilt_min_deg.to_radians(),
            tilt_max_rad: cfg.tilt_max_deg.to_radians(),
        }
    }

    /// Pan angle, radians, of a normalised pan.
    pub fn pan_rad(&self, pan_n: f64) -> f64 {
        self.pan_min_rad + pan_n * (self.pan_max_rad - self.pan_min_rad)
    }

    /// Tilt angle, radians, of a normalised tilt.
    pub fn tilt_rad(&self, tilt_n: f64) -> f64 {
        self.tilt_min_rad + tilt_n * (self.tilt_max_rad - self.tilt_min_rad)
    }

    /// Normalised pan of a pan angle in radians.
    pub fn pan_n(&self, pan_rad: f64) -> f64 {
        (pan_rad - self.pan_min_rad) / (self.pan_max_rad - self.pan_min_rad)
    }

    /// Normalised tilt of a tilt angle in radians.
    pub fn tilt_n(&self, tilt_rad: f64) -> f64 {
        (tilt_rad - self.tilt_min_rad) / (self.tilt_max_rad - self.tilt_min_rad)
    }

    /// Normalised (pan_n, tilt_n) of joint angles `(pan_rad, tilt_rad)`, clamped into [0, 1]
    /// (angles inside the range can leave a rounding residue of 1e-16 outside it).
    pub fn joints_n(&self, (pan_rad, tilt_rad): (f64, f64)) -> (f64, f64) {
        (self.pan_n(pan_rad).clamp(0.0, 1.0), self.tilt_n(tilt_rad).clamp(0.0, 1.0))
    }

    /// A pan angle, radians, clipped into the range.
    pub fn clamp_pan_rad(&self, pan_rad: f64) -> f64 {
        pan_rad.clamp(self.pan_min_rad, self.pan_max_rad)
    }

    /// A tilt angle, radians, clipped into the range.
    pub fn clamp_tilt_rad(&self, tilt_rad: f64) -> f64 {
        tilt_rad.clamp(self.tilt_min_rad, self.tilt_max_rad)
    }

    /// Whether a pan angle, radians, lies in the closed range.
    pub fn contains_pan_rad(&self, pan_rad: f64) -> bool {
        (self.pan_min_rad..=self.pan_max_rad).contains(&pan_rad)
    }

    /// Whether a tilt angle, radians, lies in the closed range.
    pub fn contains_tilt_rad(&self, tilt_rad: f64) -> bool {
        (self.tilt_min_rad..=self.tilt_max_rad).contains(&tilt_rad)
    }
}

/// Pinhole intrinsics, all in pixels: focal lengths, principal point and image size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    /// Horizontal focal length, pixels (1371.02 by default).
    pub fx: f64,
    /// Vertical focal length, pixels (square pixels: equal to `fx`).
    pub fy: f64,
    /// Principal point u, pixels (image centre).
    pub cx: f64,
    /// Principal point v, pixels (image centre).
    pub cy: f64,
    /// Image width, pixels.
    pub width_px: f64,
    /// Image height, pixels.
    pub height_px: f64,
}

impl Intrinsics {
    /// `fx = fy = 0.5 * width / tan(hfov / 2)`, principal point at the image centre.
    pub fn from_config(cfg: &CameraConfig) -> Self {
        let width_px = f64::from(cfg.width_px);
        let height_px = f64::from(cfg.height_px);
        let f = 0.5 * width_px / (0.5 * cfg.horizontal_fov_deg.to_radians()).tan();
        Self {
            fx: f,
            fy: f,
            cx: 0.5 * width_px,
            cy: 0.5 * height_px,
            width_px,
            height_px,
        }
    }

    /// Pixel (u, v) of a point in the optical frame; not finite when its z is 0.
    pub fn pixel(&self, p_optical: Vector3<f64>) -> Vector2<f64> {
        Vector2::new(
            self.fx * p_optical.x / p_optical.z + self.cx,
            self.fy * p_optical.y / p_optical.z + self.cy,
        )
    }

    /// Optical-frame ray through a pixel, scaled to optical z = 1.
    pub fn ray(&self, pixel: Vector2<f64>) -> Vector3<f64> {
        Vector3::new((pixel.x - self.cx) / self.fx, (pixel.y - self.cy) / self.fy, 1.0)
    }

    /// SPEC image test: 0 < u <= width and 0 < v <= height.
    pub fn contains(&self, pixel: Vector2<f64>) -> bool {
        0.0 < pixel.x && pixel.x <= self.width_px && 0.0 < pixel.y && pixel.y <= self.height_px
    }
}

/// Camera model: intrinsics, joint range and the chain's fixed transforms, built once per env.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    intrinsics: Intrinsics,
    limits: JointLimits,
    chain: ChainOffsets,
    horizon_ray_scale: f64,
}

impl Camera {
    /// Builds the model of `cfg`, which should have passed [`CameraConfig::validate`].
    pub fn new(cfg: &CameraConfig) -> Self {
        Self {
            intrinsics: Intrinsics::from_config(cfg),
            limits: JointLimits::from_config(cfg),
            chain: ChainOffsets::new(cfg.chain, cfg.camera_height_m),
            horizon_ray_scale: cfg.horizon_ray_scale,
        }
    }

    /// The neck joint range.
    pub fn limits(&self) -> JointLimits {
        self.limits
    }

    /// The pinhole intrinsics.
    pub fn intrinsics(&self) -> Intrinsics {
        self.intrinsics
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_the_thesis_camera_and_reference_a_point_camera() {
        let cfg = CameraConfig::default();
        assert_eq!(cfg, CameraConfig::thesis());
        assert_eq!(cfg.chain, CameraChain::WolfgangUrdf);
        assert_eq!(CameraConfig::reference().chain, CameraChain::PointCamera);
        assert_eq!(cfg.validate(), Ok(()));
        assert_eq!(CameraConfig::reference().validate(), Ok(()));
    }

    #[test]
    fn intrinsics_follow_the_spec() {
        let k = Intrinsics::from_config(&CameraConfig::default());
        assert!((k.fx - 1371.02).abs() < 0.01, "fx = {}", k.fx);
        assert_eq!((k.fy, k.cx, k.cy), (k.fx, 960.0, 540.0));
        let v_fov_deg = 2.0 * (k.cy / k.fy).atan().to_degrees();
        assert!((v_fov_deg - 43.0).abs() < 0.01, "vertical fov {v_fov_deg}");
        assert!(k.contains(Vector2::new(1920.0, 1080.0)));
        assert!(!k.contains(Vector2::new(0.0, 540.0)));
    }

    #[test]
    fn serde_fills_defaults_and_rejects_unknown_keys() {
        let cfg: CameraConfig = serde_json::from_str(r#"{"chain": "point_camera"}"#).unwrap();
        assert_eq!(cfg, CameraConfig::reference());
        assert!(serde_json::from_str::<CameraConfig>(r#"{"fov": 70}"#).is_err());
    }

    #[test]
    fn validate_names_the_bad_key() {
        let key = |cfg: CameraConfig| cfg.validate().unwrap_err().0;
        let base = CameraConfig::default();
        assert_eq!(
            key(CameraConfig {
                horizontal_fov_deg: 180.0,
                ..base
            }),
            "horizontal_fov_deg"
        );
        assert_eq!(key(CameraConfig { width_px: 0, ..base }), "width_px");
        assert_eq!(
            key(CameraConfig {
                camera_height_m: 0.1,
                ..base
            }),
            "camera_height_m"
        );
        assert_eq!(
            key(CameraConfig {
                tilt_max_deg: -5.0,
                ..base
            }),
            "tilt_max_deg"
        );
        assert_eq!(
            key(CameraConfig {
                pan_min_deg: f64::NAN,
                ..base
            }),
            "pan_min_deg"
        );
        assert_eq!(
            key(CameraConfig {
                horizon_ray_scale: 0.0,
                ..base
            }),
            "horizon_ray_scale"
        );
        let point = CameraConfig {
            camera_height_m: 0.1,
            ..CameraConfig::reference()
        };
        assert_eq!(point.validate(), Ok(()));
    }

    #[test]
    fn joint_normalisation_round_trips() {
        let limits = JointLimits::from_config(&CameraConfig::default());
        assert_eq!(limits.pan_rad(0.5), 0.0);
        assert!((limits.tilt_rad(1.0) - 60_f64.to_radians()).abs() < 1e-12);
        for n in [0.0, 0.25, 0.5, 1.0] {
            assert!((limits.pan_n(limits.pan_rad(n)) - n).abs() < 1e-12);
            assert!((limits.tilt_n(limits.tilt_rad(n)) - n).abs() < 1e-12);
        }
        assert_eq!(limits.clamp_pan_rad(3.0), limits.pan_max_rad);
        assert!(!limits.contains_tilt_rad(-0.01));
    }
}
