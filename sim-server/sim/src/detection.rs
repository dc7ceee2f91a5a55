//! The detection model of the `game` profile (SPEC section 12.1, revised to the Wolfgang's own
//! camera and detector): what a real camera reports of the objects inside its field of view.
//!
//! With the model off (the thesis and reference profiles) an object inside the field of view is
//! detected exactly at its noisy pose and nothing is drawn. With it on, an object inside the
//! field of view (SPEC section 4) is detected with probability
//! `p = p_max * ramp(s; size_zero_px -> 0, size_full_px -> 1) * (1 - ramp(r; blur_ratio_zero ->
//! 0, blur_ratio_full -> 1))`, where `ramp` is linear and clamped, `s = fx_det * D / range` is
//! the object's apparent size in pixels at the detector's input (`fx_det` the detector's focal
//! length, D the object's size, range the distance from the optical centre to its ground point)
//! and `r = b / s = w * exposure_s * range / D` the motion blur as a fraction of the object
//! (`b = w * exposure_s * fx_det` pixels; `fx_det` cancels), with `w` the camera's angular speed
//! from the joint velocities at the frame (SPEC section 12.5). A detection is cast onto the
//! ground with the camera pose at the frame time plus the pose-timing error (when
//! `head.pose_timing_sigma_s` > 0: the pose of the joints turned by their velocity times a
//! `N(0, sigma^2)` delay; a ray then at or above the horizon is no detection), then lies there
//! plus `N(0, sigma^2)` per ground axis, `sigma = position_sigma_m + position_sigma_per_m *
//! range`, clipped to the field. Each step a phantom ball detection appears with probability
//! `false_positive_probability` at a uniformly random field point inside the field of view
//! (none when the view misses the field); the world model takes it as the ball unless the real
//! ball was detected in the same step.
//!
//! # Draw order (from the env's stream, each step)
//! With pose timing on, one normal (the frame's delay). Then for the ball, then each observed
//! robot in slot order, when inside the field of view: one uniform (detected?), and on a
//! detection (still on the ground after the pose-timing error) two normals (x, y). Then one
//! uniform (phantom?) and on a phantom up to [`PHANTOM_TRIES`] pairs of uniforms (rejection
//! sampling of the field point).

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::camera::CameraPose;
use crate::field::{clip_to_field, FIELD_LENGTH_M, FIELD_WIDTH_M};
use crate::rng::{chance, normal, uniform, SimRng};
use crate::validate::{non_negative, positive, probability, require, Invalid};

/// Field points tried for a phantom detection before giving up (the view barely touches the
/// field). Each try draws two uniforms.
pub const PHANTOM_TRIES: usize = 32;

/// Detection model parameters (SPEC section 12.1). `Default` is the model switched off with
/// the SPEC's values; [`DetectionConfig::game`] switches it on.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct DetectionConfig {
    /// Whether detections follow this model; off, everything in view is detected at its noisy
    /// pose. Default false (the `game` profile: true).
    pub enabled: bool,
    /// Focal length at the detector's input, pixels: the Wolfgang's Basler camera (fx about
    /// 334 px at binning 4, 512 x 384) scaled to the YOEO detector's 416 x 416 input. The
    /// render camera of SPEC section 4 keeps its own 1920 x 1080. Default 271.
    pub focal_length_px: f64,
    /// Ball diameter for the apparent size, metres. Default 0.153 (bitbots soccer_ipm).
    pub ball_size_m: f64,
    /// Robot width for the apparent size, metres. Default 0.30.
    pub robot_size_m: f64,
    /// Apparent size at and below which nothing is detected, pixels. Default 8 (an estimate).
    pub size_zero_px: f64,
    /// Apparent size from which size no longer lowers the probability, pixels. Default 20 (an
    /// estimate).
    pub size_full_px: f64,
    /// Exposure time for the motion blur, seconds. Default 0.003 (the Wolfgang's fixed 3000 us).
    pub exposure_s: f64,
    /// Blur-to-size ratio r = b / s up to which blur does not lower the probability. Default
    /// 0.10 (the fit to COCO-C motion-blur recall).
    pub blur_ratio_zero: f64,
    /// Blur-to-size ratio r from which nothing is detected. Default 0.60.
    pub blur_ratio_full: f64,
    /// Detection probability of a large, sharp ball. Default 0.98.
    pub ball_max_probability: f64,
    /// Detection probability of a large, sharp robot. Default 0.95.
    pub robot_max_probability: f64,
    /// Position noise sigma per ground axis at zero range, metres. Default 0.05.
    pub position_sigma_m: f64,
    /// Growth of the position noise sigma with range, metres per metre. Default 0.05.
    pub position_sigma_per_m: f64,
    /// Probability per step of a phantom ball detection. Default 0.003.
    pub false_positive_probability: f64,
}

impl Default for DetectionConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            ..Self::game()
        }
    }
}

impl DetectionConfig {
    /// SPEC section 12.1: the Wolfgang's camera and detector, which miss the ball beyond about
    /// 5.2 m (8 px), blur at speed (3 ms exposure), place detections with range-scaled noise and
    /// see a phantom ball about every 33 s.
    pub fn game() -> Self {
        Self {
            enabled: true,
            focal_length_px: 271.0,
            ball_size_m: 0.153,
            robot_size_m: 0.30,
            size_zero_px: 8.0,
            size_full_px: 20.0,
            exposure_s: 0.003,
            blur_ratio_zero: 0.10,
            blur_ratio_full: 0.60,
            ball_max_probability: 0.98,
            robot_max_probability: 0.95,
            position_sigma_m: 0.05,
            position_sigma_per_m: 0.05,
            false_positive_probability: 0.003,
        }
    }

    /// Checks every field; on failure returns the offending key and what is wrong.
    pub fn validate(&self) -> Result<(), Invalid> {
        positive("focal_length_px", self.focal_length_px)?;
        positive("ball_size_m", self.ball_size_m)?;
        positive("robot_size_m", self.robot_size_m)?;
        non_negative("size_zero_px", self.size_zero_px)?;
        require(
            self.size_full_px > self.size_zero_px,
            "size_full_px",
            "must exceed size_zero_px",
        )?;
        non_negative("exposure_s", self.exposure_s)?;
        non_negative("blur_ratio_zero", self.blur_ratio_zero)?;
        require(
            self.blur_ratio_full > self.blur_ratio_zero,
            "blur_ratio_full",
            "must exceed blur_ratio_zero",
        )?;
        probability("ball_max_probability", self.ball_max_probability)?;
        probability("robot_max_probability", self.robot_max_probability)?;
        non_negative("position_sigma_m", self.position_sigma_m)?;
        non_negative("position_sigma_per_m", self.position_sigma_per_m)?;
        probability("false_positive_probability", self.false_positive_probability)
    }
}

/// What is being detected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObjectClass {
    /// The ball.
    Ball,
    /// A robot.
    Robot,
}

/// `0` at and below `zero`, `1` at and above `full`, linear between.
fn ramp(x: f64, zero: f64, full: f64) -> f64 {
    ((x - zero) / (full - zero)).clamp(0.0, 1.0)
}

/// The detection model of one env, built once (enabled) from its configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct Detector {
    cfg: DetectionConfig,
}

impl Detector {
    /// The model of `cfg`.
    pub fn new(cfg: &DetectionConfig) -> Self {
        Self { cfg: cfg.clone() }
    }

    /// Apparent size, pixels, of an object at `range_m` metres.
    pub fn apparent_size_px(&self, class: ObjectClass, range_m: f64) -> f64 {
        let size_m = match class {
            ObjectClass::Ball => self.cfg.ball_size_m,
            ObjectClass::Robot => self.cfg.robot_size_m,
        };
        self.cfg.focal_length_px * size_m / range_m
    }

    /// Motion blur, pixels at the detector's input, of a camera turning at
    /// `angular_speed_rad_s`.
    pub fn blur_px(&self, angular_speed_rad_s: f64) -> f64 {
        angular_speed_rad_s * self.cfg.exposure_s * self.cfg.focal_length_px
    }

    /// The probability that an object in view at `range_m` is detected while the camera turns
    /// at `angular_speed_rad_s`.
    pub fn probability(&self, class: ObjectClass, range_m: f64, angular_speed_rad_s: f64) -> f64 {
        let c = &self.cfg;
        let size_px = self.apparent_size_px(class, range_m);
        let p_max = match class {
            ObjectClass::Ball => c.ball_max_probability,
            ObjectClass::Robot => c.robot_max_probability,
        };
        let blur_ratio = self.blur_px(angular_speed_rad_s) / size_px;
        p_max
            * ramp(size_px, c.size_zero_px, c.size_full_px)
            * (1.0 - ramp(blur_ratio, c.blur_ratio_zero, c.blur_ratio_full))
    }

    /// Position noise sigma per ground axis, metres, at `range_m`.
    pub fn position_sigma_m(&self, range_m: f64) -> f64 {
        self.cfg.position_sigma_m + self.cfg.position_sigma_per_m * range_m
    }

    /// The detection of an object in view at ground point `p_m` (its noisy pose), if any:
    /// seen by the camera at `pose`, cast onto the ground with `timing_pose` (the pose the
    /// joint states give at the frame's timestamp; `None`: `pose` itself).
    pub fn detect(
        &self,
        pose: &CameraPose,
        timing_pose: Option<&CameraPose>,
        class: ObjectClass,
        p_m: Vector2<f64>,
        angular_speed_rad_s: f64,
        rng: &mut SimRng,
    ) -> Option<Vector2<f64>> {
        let p_field = Vector3::new(p_m.x, p_m.y, 0.0);
        let range_m = (p_field - pose.optical_centre_m()).norm();
        if !chance(rng, self.probability(class, range_m, angular_speed_rad_s)) {
            return None;
        }
        let cast_m = match timing_pose {
            None => p_m,
            Some(timing) => timing.cast_optical(pose.to_optical(p_field))?,
        };
        let sigma_m = self.position_sigma_m(range_m);
        Some(clip_to_field(cast_m + Vector2::new(normal(rng), normal(rng)) * sigma_m))
    }

    /// This step's phantom ball detection, if any: a uniformly random field point inside the
    /// field of view (rejection sampling over the footprint's bounding box on the field).
    pub fn false_positive(&self, pose: &CameraPose, rng: &mut SimRng) -> Option<Vector2<f64>> {
        if !chance(rng, self.cfg.false_positive_probability) {
            return None;
        }
        let footprint = pose.fov_polygon();
        let lo = footprint.iter().fold(Vector2::repeat(f64::INFINITY), |a, p| a.inf(p));
        let hi = footprint.iter().fold(Vector2::repeat(f64::NEG_INFINITY), |a, p| a.sup(p));
        let lo = lo.sup(&Vector2::zeros());
        let hi = hi.inf(&Vector2::new(FIELD_LENGTH_M, FIELD_WIDTH_M));
        if lo.x >= hi.x || lo.y >= hi.y {
            return None;
        }
        (0..PHANTOM_TRIES)
            .map(|_| Vector2::new(uniform(rng, lo.x, hi.x), uniform(rng, lo.y, hi.y)))
            .find(|&p| pose.is_visible(p))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{BasePose, Camera, CameraConfig};
    use crate::rng::episode_rng;

    fn detector() -> (Detector, Camera) {
        (Detector::new(&DetectionConfig::game()), Camera::new(&CameraConfig::default()))
    }

    /// The range at which an object of `class` appears `size_px` pixels large.
    fn range_for(d: &Detector, class: ObjectClass, size_px: f64) -> f64 {
        d.apparent_size_px(class, 1.0) / size_px
    }

    #[test]
    fn the_specs_worked_examples() {
        let (d, _) = detector();
        // The ball at 3 m, the camera turning at 3 rad/s: s = 13.8 px, r = 0.18, p = 0.40.
        let ball = ObjectClass::Ball;
        assert!((d.apparent_size_px(ball, 3.0) - 13.82).abs() < 0.01);
        assert!((d.blur_px(3.0) / d.apparent_size_px(ball, 3.0) - 0.176).abs() < 1e-3);
        let p = d.probability(ball, 3.0, 3.0);
        assert!((p - 0.98 * 0.485 * 0.847).abs() < 1e-3 && (p - 0.40).abs() < 5e-3, "{p}");
        // A robot at 1 m at 6.6 rad/s: r = 0.07, below the ramp: p = 0.95.
        let robot = ObjectClass::Robot;
        assert!((d.blur_px(6.6) / d.apparent_size_px(robot, 1.0) - 0.066).abs() < 1e-3);
        assert!((d.probability(robot, 1.0, 6.6) - 0.95).abs() < 1e-12);
    }

    #[test]
    fn size_ramp_from_8_to_20_px_at_the_detectors_focal_length() {
        let (d, _) = detector();
        let ball = ObjectClass::Ball;
        // The ball spans 20 px at 2.07 m and 8 px at 5.18 m.
        assert!((range_for(&d, ball, 20.0) - 2.073).abs() < 1e-3);
        assert!((range_for(&d, ball, 8.0) - 5.183).abs() < 1e-3);
        assert_eq!(d.probability(ball, range_for(&d, ball, 8.0), 0.0), 0.0);
        assert_eq!(d.probability(ball, range_for(&d, ball, 7.0), 0.0), 0.0);
        assert!((d.probability(ball, range_for(&d, ball, 14.0), 0.0) - 0.49).abs() < 1e-12);
        assert!((d.probability(ball, range_for(&d, ball, 11.0), 0.0) - 0.98 * 0.25).abs() < 1e-12);
        assert!((d.probability(ball, range_for(&d, ball, 20.0), 0.0) - 0.98).abs() < 1e-12);
        let robot = ObjectClass::Robot;
        assert!((d.probability(robot, range_for(&d, robot, 17.0), 0.0) - 0.95 * 0.75).abs() < 1e-12);
        // A robot is 20 px large up to 4.07 m and lost beyond 10.2 m.
        assert!((d.probability(robot, 4.0, 0.0) - 0.95).abs() < 1e-12);
        assert_eq!(d.probability(robot, 10.2, 0.0), 0.0);
    }

    #[test]
    fn blur_ramp_from_a_tenth_to_six_tenths_of_the_size() {
        let (d, _) = detector();
        let ball = ObjectClass::Ball;
        let range_m = range_for(&d, ball, 40.0);
        // r = w * exposure * range / D, whatever the focal length.
        let speed_for = |ratio: f64| ratio * 0.153 / (0.003 * range_m);
        assert!((d.probability(ball, range_m, speed_for(0.10)) - 0.98).abs() < 1e-12);
        assert!((d.probability(ball, range_m, speed_for(0.35)) - 0.49).abs() < 1e-12);
        assert!((d.probability(ball, range_m, speed_for(0.475)) - 0.98 * 0.25).abs() < 1e-12);
        assert!(d.probability(ball, range_m, speed_for(0.60)) < 1e-12);
        assert_eq!(d.probability(ball, range_m, speed_for(1.2)), 0.0);
    }

    #[test]
    fn a_turning_camera_loses_far_objects_first() {
        let (d, _) = detector();
        let ball = ObjectClass::Ball;
        // At 1 m the ball is sharp enough at 5 rad/s (r = 0.098); at 2 m it is half lost at
        // 6.6 rad/s; at the joint limit nothing beyond 3.8 m is seen.
        assert!((d.probability(ball, 1.0, 5.0) - 0.98).abs() < 1e-12);
        let r = 6.6 * 0.003 * 2.0 / 0.153;
        assert!((d.probability(ball, 2.0, 6.6) - 0.98 * (1.0 - (r - 0.1) / 0.5)).abs() < 1e-12);
        assert_eq!(d.probability(ball, 3.8, 8.17), 0.0);
        assert_eq!(d.probability(ObjectClass::Robot, 7.5, 8.17), 0.0);
    }

    #[test]
    fn detections_scatter_with_the_range_scaled_sigma() {
        let (d, camera) = detector();
        let base = BasePose { x_m: 1.0, y_m: 3.0, ..BasePose::default() };
        let pose = camera.pose(&base, 0.0, 0.25);
        let target = Vector2::new(2.5, 3.0);
        assert!(pose.is_visible(target));
        let range_m = (Vector3::new(target.x, target.y, 0.0) - pose.optical_centre_m()).norm();
        let sigma_m = d.position_sigma_m(range_m);
        assert!((sigma_m - (0.05 + 0.05 * range_m)).abs() < 1e-15 && (sigma_m - 0.13).abs() < 0.01);
        let mut rng = episode_rng(3, 0, 0);
        let hits: Vec<Vector2<f64>> = (0..20_000)
            .filter_map(|_| d.detect(&pose, None, ObjectClass::Ball, target, 0.0, &mut rng))
            .collect();
        let rate = hits.len() as f64 / 20_000.0;
        assert!((rate - 0.98).abs() < 0.005, "detection rate {rate}");
        let n = hits.len() as f64;
        let mean = hits.iter().sum::<Vector2<f64>>() / n;
        let var = hits.iter().map(|h| (h - mean).component_mul(&(h - mean))).sum::<Vector2<f64>>() / n;
        assert!((mean - target).norm() < 0.01, "unbiased: {mean}");
        for axis_sigma in [var.x.sqrt(), var.y.sqrt()] {
            assert!((axis_sigma / sigma_m - 1.0).abs() < 0.03, "{axis_sigma} vs {sigma_m}");
        }
    }

    #[test]
    fn the_pose_timing_error_turns_the_bearing() {
        let exact = DetectionConfig {
            ball_max_probability: 1.0,
            position_sigma_m: 0.0,
            position_sigma_per_m: 0.0,
            ..DetectionConfig::game()
        };
        let (d, camera) = (Detector::new(&exact), Camera::new(&CameraConfig::default()));
        let base = BasePose { x_m: 1.0, y_m: 3.0, ..BasePose::default() };
        let pose = camera.pose(&base, 0.0, 0.3);
        let target = Vector2::new(2.5, 3.0);
        let mut rng = episode_rng(5, 0, 0);
        let same = d.detect(&pose, Some(&pose), ObjectClass::Ball, target, 0.0, &mut rng).unwrap();
        assert!((same - target).norm() < 1e-12, "no error: the object itself");
        // The joint states say the head was turned 16 mrad further left (8.2 rad/s x 2 ms):
        // the ball is placed 16 mrad further left as seen from the robot.
        let turned = camera.pose(&base, 0.016, 0.3);
        let cast = d.detect(&pose, Some(&turned), ObjectClass::Ball, target, 0.0, &mut rng).unwrap();
        let bearing = |p: Vector2<f64>| (p.y - base.y_m).atan2(p.x - base.x_m);
        assert!((bearing(cast) - bearing(target) - 0.016).abs() < 2e-3, "{cast}");
        // Turned up past the horizon, the ray misses the ground: no detection.
        let skyward = camera.pose(&base, 0.0, -0.2);
        assert_eq!(d.detect(&pose, Some(&skyward), ObjectClass::Ball, target, 0.0, &mut rng), None);
    }

    #[test]
    fn phantoms_appear_at_the_configured_rate_inside_the_view() {
        let (d, camera) = detector();
        let base = BasePose { x_m: 2.0, y_m: 3.0, yaw_rad: 0.3, ..BasePose::default() };
        let pose = camera.pose(&base, 0.2, 0.4);
        let mut rng = episode_rng(11, 0, 0);
        let steps = 200_000;
        let phantoms: Vec<Vector2<f64>> = (0..steps).filter_map(|_| d.false_positive(&pose, &mut rng)).collect();
        // Binomial(200000, 0.003): mean 600, sigma 24.4; 4 sigma.
        let count = phantoms.len() as f64;
        assert!((count - 600.0).abs() < 4.0 * 24.4, "{count} phantoms in {steps} steps");
        assert!(phantoms.iter().all(|&p| pose.is_visible(p) && crate::field::is_inside_field(p)));
        // Looking off the field from its edge: no phantom ever.
        let outward = BasePose { x_m: 0.0, y_m: 3.0, yaw_rad: std::f64::consts::PI, ..BasePose::default() };
        let off_field = camera.pose(&outward, 0.0, 0.5);
        assert!((0..20_000).all(|_| d.false_positive(&off_field, &mut rng).is_none()));
    }

    #[test]
    fn validate_names_the_bad_key() {
        let bad = |edit: fn(&mut DetectionConfig)| {
            let mut cfg = DetectionConfig::game();
            edit(&mut cfg);
            cfg.validate().unwrap_err().0
        };
        assert_eq!(DetectionConfig::game().validate(), Ok(()));
        assert!(!DetectionConfig::default().enabled);
        assert_eq!(bad(|c| c.size_full_px = 4.0), "size_full_px");
        assert_eq!(bad(|c| c.false_positive_probability = 1.5), "false_positive_probability");
        assert_eq!(bad(|c| c.ball_size_m = 0.0), "ball_size_m");
        assert_eq!(bad(|c| c.focal_length_px = -271.0), "focal_length_px");
        assert_eq!(bad(|c| c.blur_ratio_full = 0.05), "blur_ratio_full");
    }
}
