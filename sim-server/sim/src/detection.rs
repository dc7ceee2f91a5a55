//! The detection model of the `game` profile (SPEC section 12.1): what a real camera reports
//! of the objects inside its field of view.
//!
//! With the model off (the thesis and reference profiles) an object inside the field of view is
//! detected exactly at its noisy pose and nothing is drawn. With it on, an object inside the
//! field of view (SPEC section 4) is detected with probability
//! `p = p_max * ramp(s; size_zero_px -> 0, size_full_px -> 1) * (1 - ramp(b / s; blur_zero ->
//! 0, blur_full -> 1))`, where `ramp` is linear and clamped, `s = fx * D / range` is the
//! object's apparent size in pixels (D its size, range the distance from the optical centre to
//! its ground point) and `b = w * exposure_s * fx` the motion blur in pixels of a camera turning
//! at `w = |(d pan, d tilt)| / dt` rad/s this step. A detection lies at the noisy pose plus
//! `N(0, sigma^2)` per ground axis, `sigma = position_sigma_m + position_sigma_per_m * range`,
//! clipped to the field. Each step a phantom ball detection appears with probability
//! `false_positive_probability` at a uniformly random field point inside the field of view
//! (none when the view misses the field); the world model takes it as the ball unless the real
//! ball was detected in the same step.
//!
//! # Draw order (from the env's stream, each step)
//! For the ball, then each observed robot in slot order, when inside the field of view: one
//! uniform (detected?), and on a detection two normals (x, y). Then one uniform (phantom?) and on
//! a phantom up to [`PHANTOM_TRIES`] pairs of uniforms (rejection sampling of the field point).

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
    /// Ball diameter for the apparent size, metres. Default 0.14.
    pub ball_size_m: f64,
    /// Robot width for the apparent size, metres. Default 0.30.
    pub robot_size_m: f64,
    /// Apparent size at and below which nothing is detected, pixels. Default 8.
    pub size_zero_px: f64,
    /// Apparent size from which size no longer lowers the probability, pixels. Default 20.
    pub size_full_px: f64,
    /// Exposure time for the motion blur, seconds. Default 0.010.
    pub exposure_s: f64,
    /// Blur-to-size ratio b / s up to which blur does not lower the probability. Default 0.25.
    pub blur_ratio_zero: f64,
    /// Blur-to-size ratio b / s from which nothing is detected. Default 1.0.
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
    /// SPEC section 12.1: a 1920 px camera that misses objects under about 8 px, blurs at speed
    /// (10 ms exposure), places detections with range-scaled noise and sees a phantom ball
    /// about every 33 s.
    pub fn game() -> Self {
        Self {
            enabled: true,
            ball_size_m: 0.14,
            robot_size_m: 0.30,
            size_zero_px: 8.0,
            size_full_px: 20.0,
            exposure_s: 0.010,
            blur_ratio_zero: 0.25,
            blur_ratio_full: 1.0,
            ball_max_probability: 0.98,
            robot_max_probability: 0.95,
            position_sigma_m: 0.05,
            position_sigma_per_m: 0.05,
            false_positive_probability: 0.003,
        }
    }

    /// Checks every field; on failure returns the offending key and what is wrong.
    pub fn validate(&self) -> Result<(), Invalid> {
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
    /// Focal length, pixels.
    fx: f64,
}

impl Detector {
    /// The model of `cfg` for a camera with focal length `fx` pixels.
    pub fn new(cfg: &DetectionConfig, fx: f64) -> Self {
        Self { cfg: cfg.clone(), fx }
    }

    /// Apparent size, pixels, of an object at `range_m` metres.
    pub fn apparent_size_px(&self, class: ObjectClass, range_m: f64) -> f64 {
        let size_m = match class {
            ObjectClass::Ball => self.cfg.ball_size_m,
            ObjectClass::Robot => self.cfg.robot_size_m,
        };
        self.fx * size_m / range_m
    }

    /// Motion blur, pixels, of a camera turning at `angular_speed_rad_s`.
    pub fn blur_px(&self, angular_speed_rad_s: f64) -> f64 {
        angular_speed_rad_s * self.cfg.exposure_s * self.fx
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

    /// The detection of an object in view at ground point `p_m` (its noisy pose), if any.
    pub fn detect(
        &self,
        pose: &CameraPose,
        class: ObjectClass,
        p_m: Vector2<f64>,
        angular_speed_rad_s: f64,
        rng: &mut SimRng,
    ) -> Option<Vector2<f64>> {
        let range_m = (Vector3::new(p_m.x, p_m.y, 0.0) - pose.optical_centre_m()).norm();
        if !chance(rng, self.probability(class, range_m, angular_speed_rad_s)) {
            return None;
        }
        let sigma_m = self.position_sigma_m(range_m);
        Some(clip_to_field(p_m + Vector2::new(normal(rng), normal(rng)) * sigma_m))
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
        let camera = Camera::new(&CameraConfig::default());
        (Detector::new(&DetectionConfig::game(), camera.intrinsics().fx), camera)
    }

    /// The range at which an object of `class` appears `size_px` pixels large.
    fn range_for(d: &Detector, class: ObjectClass, size_px: f64) -> f64 {
        d.apparent_size_px(class, 1.0) / size_px
    }

    #[test]
    fn size_ramp_from_8_to_20_px() {
        let (d, _) = detector();
        let ball = ObjectClass::Ball;
        assert!((d.apparent_size_px(ball, 3.0) - 63.98).abs() < 0.01, "64 px at 3 m");
        assert_eq!(d.probability(ball, range_for(&d, ball, 8.0), 0.0), 0.0);
        assert_eq!(d.probability(ball, range_for(&d, ball, 7.0), 0.0), 0.0);
        assert!((d.probability(ball, range_for(&d, ball, 14.0), 0.0) - 0.49).abs() < 1e-12);
        assert!((d.probability(ball, range_for(&d, ball, 11.0), 0.0) - 0.98 * 0.25).abs() < 1e-12);
        assert!((d.probability(ball, range_for(&d, ball, 20.0), 0.0) - 0.98).abs() < 1e-12);
        let robot = ObjectClass::Robot;
        assert!((d.probability(robot, range_for(&d, robot, 17.0), 0.0) - 0.95 * 0.75).abs() < 1e-12);
        assert!((d.probability(robot, 2.0, 0.0) - 0.95).abs() < 1e-12);
        // A ball 8 px large is 24 m away, a robot 51 m: on this field size matters for the
        // ball beyond 9.6 m (20 px) only.
        assert!(range_for(&d, ball, 20.0) > 9.5);
    }

    #[test]
    fn blur_ramp_from_a_quarter_to_the_whole_size() {
        let (d, _) = detector();
        let ball = ObjectClass::Ball;
        let range_m = range_for(&d, ball, 40.0);
        // b / s = w * exposure * fx / 40 px.
        let speed_for = |ratio: f64| ratio * 40.0 / (0.010 * d.fx);
        assert!((d.probability(ball, range_m, speed_for(0.25)) - 0.98).abs() < 1e-12);
        assert!((d.probability(ball, range_m, speed_for(0.625)) - 0.49).abs() < 1e-12);
        assert!((d.probability(ball, range_m, speed_for(0.8125)) - 0.98 * 0.25).abs() < 1e-12);
        assert!(d.probability(ball, range_m, speed_for(1.0)) < 1e-12);
        assert_eq!(d.probability(ball, range_m, speed_for(2.0)), 0.0);
    }

    #[test]
    fn at_3_m_a_ball_is_seen_at_1_rad_s_and_lost_at_the_joint_limit() {
        let (d, _) = detector();
        let ball = ObjectClass::Ball;
        assert!((d.blur_px(1.0) - 13.71).abs() < 0.01, "14 px at 1 rad/s");
        assert!((d.blur_px(8.17) - 112.0).abs() < 0.1, "112 px at 8.17 rad/s");
        assert!((d.probability(ball, 3.0, 1.0) - 0.98).abs() < 1e-12);
        assert_eq!(d.probability(ball, 3.0, 8.17), 0.0);
        // Robots (30 cm) are lost at the limit too, up to 8 m.
        assert_eq!(d.probability(ObjectClass::Robot, 8.0, 8.17), 0.0);
    }

    #[test]
    fn detections_scatter_with_the_range_scaled_sigma() {
        let (d, camera) = detector();
        let base = BasePose { x_m: 1.0, y_m: 3.0, ..BasePose::default() };
        let pose = camera.pose(&base, 0.0, 0.25);
        let target = Vector2::new(5.0, 3.0);
        assert!(pose.is_visible(target));
        let range_m = (Vector3::new(5.0, 3.0, 0.0) - pose.optical_centre_m()).norm();
        let sigma_m = d.position_sigma_m(range_m);
        assert!((sigma_m - (0.05 + 0.05 * range_m)).abs() < 1e-15 && (sigma_m - 0.25).abs() < 0.01);
        let mut rng = episode_rng(3, 0, 0);
        let hits: Vec<Vector2<f64>> = (0..20_000)
            .filter_map(|_| d.detect(&pose, ObjectClass::Ball, target, 0.0, &mut rng))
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
        assert_eq!(bad(|c| c.blur_ratio_full = 0.1), "blur_ratio_full");
    }
}
