//! Action spaces (SPEC section 7) and the neck joint actuation that follows them.
//!
//! The policy outputs x in [-1, 1]^n, mapped to a = (x + 1) / 2. Position, Velocity and Pattern
//! give normalised joint targets (pan_n 0.5 = straight ahead, tilt_n 0 = horizontal); Absolute
//! gives a field point to look at, resolved to joint angles after the motion step, from the
//! agent's current pose. Targets then pass the joint range rule and the joint motion model:
//! instant, speed-limited (the thesis) or time-optimal under speed and acceleration limits
//! (the `game` profile, [`crate::dynamics`]).

use nalgebra::Vector2;

use serde::{Deserialize, Serialize};

use crate::camera::{JointLimits, LookAtMode};
use crate::dynamics::{advance, HeadConfig, JointDynamics, JointState};
use crate::field::{FIELD_LENGTH_M, FIELD_WIDTH_M};
use crate::wave::{wave, WaveTable};

/// How the policy's action maps to neck joint targets (SPEC section 7).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ActionKind {
    /// Normalised joint positions, 2 dims.
    Position,
    /// Normalised joint velocities, 2 dims (at most 0.05 per step).
    Velocity,
    /// Amplitudes and offsets of a sine scan pattern, 4 dims.
    Pattern,
    /// A field point to look at, 2 dims.
    Absolute,
}

impl ActionKind {
    /// Number of action dimensions, each in [-1, 1].
    pub fn dims(self) -> usize {
        match self {
            ActionKind::Pattern => 4,
            _ => 2,
        }
    }
}

/// Which action component drives the tilt joint of the Velocity action.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum VelocityTiltInput {
    /// Tilt follows a1 (the thesis).
    Own,
    /// Tilt follows a0 like the pan (the reference code's behaviour).
    Pan,
}

/// Action space parameters.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ActionConfig {
    /// The action space. Default: `pattern`.
    pub kind: ActionKind,
    /// Velocity action: the input of the tilt joint. Default `own` (reference: `pan`).
    pub velocity_tilt_input: VelocityTiltInput,
    /// Absolute action: how an unreachable look-at target is handled. Default
    /// `nearest_reachable` (reference: `reference_relative`).
    pub look_at: LookAtMode,
    /// Pattern action: period of the pan sine, seconds. Default 4.
    pub pattern_pan_period_s: f64,
    /// Pattern action: period of the tilt sine, seconds. Default 8 (half the pan frequency).
    pub pattern_tilt_period_s: f64,
}

impl Default for ActionConfig {
    fn default() -> Self {
        ActionConfig {
            kind: ActionKind::Pattern,
            velocity_tilt_input: VelocityTiltInput::Own,
            look_at: LookAtMode::NearestReachable,
            pattern_pan_period_s: 4.0,
            pattern_tilt_period_s: 8.0,
        }
    }
}

/// What happens to a joint target outside the joint range.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum OutOfRangeTarget {
    /// Clipped to the range (the thesis).
    Clip,
    /// Ignored: the joint keeps its value on that axis (reference code).
    Ignore,
}

/// How joints reach their targets.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum JointMotion {
    /// At most `max_speed_rad_s` (the URDF limit), with no acceleration limit (the thesis).
    SpeedLimited,
    /// Instantly (reference code).
    Instant,
    /// The time-optimal profile under `max_speed_rad_s` and `head.max_acceleration_rad_s2`
    /// (SPEC section 12.5, the `game` profile).
    TimeOptimal,
}

/// Neck joint actuation.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct JointConfig {
    /// Out-of-range targets. Default `clip` (reference: `ignore`).
    pub out_of_range_target: OutOfRangeTarget,
    /// Joint motion model. Default `speed_limited` (reference: `instant`, game: `time_optimal`).
    pub motion: JointMotion,
    /// Joint velocity limit, rad/s. Default 8.17 (Wolfgang-OP URDF).
    pub max_speed_rad_s: f64,
}

impl Default for JointConfig {
    fn default() -> Self {
        JointConfig {
            out_of_range_target: OutOfRangeTarget::Clip,
            motion: JointMotion::SpeedLimited,
            max_speed_rad_s: 8.17,
        }
    }
}

/// Lower bound of every policy output component: the action space is
/// `Box(ACTION_LOW, ACTION_HIGH, (kind.dims(),))`.
pub const ACTION_LOW: f32 = -1.0;
/// Upper bound of every policy output component; see [`ACTION_LOW`].
pub const ACTION_HIGH: f32 = 1.0;

/// Maps one policy output component from [-1, 1] to [0, 1] (not clipped).
#[inline]
pub fn unit_action(x: f32) -> f64 {
    (f64::from(x) + 1.0) / 2.0
}

/// What an action asks the neck to do this step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum JointTarget {
    /// Normalised joint targets; may lie outside [0, 1] (the range rule decides).
    Normalised {
        /// Pan target, normalised.
        pan_n: f64,
        /// Tilt target, normalised.
        tilt_n: f64,
    },
    /// Look at this ground point (field frame, metres).
    LookAt(Vector2<f64>),
}

/// The Pattern action's pan and tilt waves at every step of an episode, tabulated (shared by
/// the envs of one configuration, [`WaveTable`]).
#[derive(Clone, Debug)]
pub struct PatternWaves {
    pan: WaveTable,
    tilt: WaveTable,
}

impl PatternWaves {
    /// The waves of `cfg` at step `dt_s` for episodes of `episode_steps` steps.
    pub fn new(cfg: &ActionConfig, dt_s: f64, episode_steps: u32) -> Self {
        PatternWaves {
            pan: WaveTable::shared(cfg.pattern_pan_period_s, dt_s, episode_steps),
            tilt: WaveTable::shared(cfg.pattern_tilt_period_s, dt_s, episode_steps),
        }
    }
}

/// The joint target of action `x` at step `k` (SPEC step 1); `current` is the normalised
/// (pan_n, tilt_n) before the step. `x` has exactly `kind.dims()` components. `waves` are the
/// Pattern action's tabulated waves of this `cfg` and `dt_s`, if at hand (else computed).
pub fn joint_target(
    cfg: &ActionConfig,
    waves: Option<&PatternWaves>,
    x: &[f32],
    k: u32,
    dt_s: f64,
    current: (f64, f64),
) -> JointTarget {
    let a = |i: usize| unit_action(x[i]);
    match cfg.kind {
        ActionKind::Position => JointTarget::Normalised {
            pan_n: a(0),
            tilt_n: a(1),
        },
        ActionKind::Velocity => {
            let tilt_input = match cfg.velocity_tilt_input {
                VelocityTiltInput::Own => a(1),
                VelocityTiltInput::Pan => a(0),
            };
            JointTarget::Normalised {
                pan_n: current.0 + (a(0) - 0.5) * dt_s,
                tilt_n: current.1 + (tilt_input - 0.5) * dt_s,
            }
        }
        ActionKind::Pattern => {
            let (pan_wave, tilt_wave) = match waves {
                Some(w) => (w.pan.at(k), w.tilt.at(k)),
                None => {
                    let t_s = f64::from(k) * dt_s;
                    (
                        wave(cfg.pattern_pan_period_s, t_s),
                        wave(cfg.pattern_tilt_period_s, t_s),
                    )
                }
            };
            JointTarget::Normalised {
                pan_n: (pan_wave * a(0) + a(1) - 0.5).clamp(0.0, 1.0),
                tilt_n: (tilt_wave * a(2) + a(3) - 0.5).clamp(0.0, 1.0),
            }
        }
        ActionKind::Absolute => {
            JointTarget::LookAt(Vector2::new(a(0) * FIELD_LENGTH_M, a(1) * FIELD_WIDTH_M))
        }
    }
}

/// Applies the range rule to one normalised target: clipped, or ignored (keep `current_n`).
#[inline]
fn in_range(rule: OutOfRangeTarget, target_n: f64, current_n: f64) -> f64 {
    match rule {
        OutOfRangeTarget::Clip => target_n.clamp(0.0, 1.0),
        OutOfRangeTarget::Ignore if (0.0..=1.0).contains(&target_n) => target_n,
        OutOfRangeTarget::Ignore => current_n,
    }
}

/// Moves one joint from `current_rad` towards `target_rad` by at most `max_step_rad`.
#[inline]
fn approach(current_rad: f64, target_rad: f64, max_step_rad: f64) -> f64 {
    current_rad + (target_rad - current_rad).clamp(-max_step_rad, max_step_rad)
}

/// Per-joint speed caps `[pan, tilt]`, rad/s, that a head behaviour asks for below the joints'
/// own limit (a servo's profile velocity). Instant joints ignore them.
pub type SpeedCap = [f64; 2];

/// No cap: the joints' own limits.
pub const NO_SPEED_CAP: SpeedCap = [f64::INFINITY; 2];

/// How the joints move, from the configuration.
#[derive(Clone, Copy, Debug)]
enum Actuation {
    Instant,
    SpeedLimited { max_speed_rad_s: f64, max_step_rad: f64 },
    TimeOptimal { pan: JointDynamics, tilt: JointDynamics },
}

/// Neck joint state in radians, with the actuation rules of one configuration.
#[derive(Clone, Copy, Debug)]
pub struct Neck {
    limits: JointLimits,
    rule: OutOfRangeTarget,
    actuation: Actuation,
    dt_s: f64,
    /// Pan angle, radians, positive = left.
    pub pan_rad: f64,
    /// Tilt angle, radians, positive = down.
    pub tilt_rad: f64,
    /// Pan and tilt velocity at the end of the last step, rad/s (the mean over the step for
    /// instant and speed-limited joints).
    velocity_rad_s: [f64; 2],
    /// The last target (pan, tilt), radians, inside the range.
    target_rad: (f64, f64),
}

impl Neck {
    /// A neck at rest at pan 0 (straight ahead) and tilt 0 (horizontal), as the reference
    /// starts.
    pub fn new(limits: JointLimits, cfg: &JointConfig, head: &HeadConfig, dt_s: f64) -> Self {
        let dynamics = |min_rad, max_rad| JointDynamics {
            max_speed_rad_s: cfg.max_speed_rad_s,
            max_acceleration_rad_s2: head.max_acceleration_rad_s2,
            min_rad,
            max_rad,
        };
        let actuation = match cfg.motion {
            JointMotion::Instant => Actuation::Instant,
            JointMotion::SpeedLimited => Actuation::SpeedLimited {
                max_speed_rad_s: cfg.max_speed_rad_s,
                max_step_rad: cfg.max_speed_rad_s * dt_s,
            },
            JointMotion::TimeOptimal => Actuation::TimeOptimal {
                pan: dynamics(limits.pan_min_rad, limits.pan_max_rad),
                tilt: dynamics(limits.tilt_min_rad, limits.tilt_max_rad),
            },
        };
        Neck {
            limits,
            rule: cfg.out_of_range_target,
            actuation,
            dt_s,
            pan_rad: 0.0,
            tilt_rad: 0.0,
            velocity_rad_s: [0.0; 2],
            target_rad: (0.0, 0.0),
        }
    }

    /// Normalised (pan_n, tilt_n) in [0, 1] (clamped: the joints stay in range, but the
    /// radian round trip can leave a rounding residue of 1e-16 outside it).
    pub fn normalised(&self) -> (f64, f64) {
        self.limits.joints_n((self.pan_rad, self.tilt_rad))
    }

    /// What the Velocity action changes, normalised: the last target. Joints without an
    /// acceleration limit reach it within the step (the Velocity action moves it at most 0.05
    /// per step, which takes 1.6 rad/s on the pan: true unless a head behaviour caps them
    /// lower, and only the Position-action baselines cap), so for them it is the joints'
    /// position, as the thesis has it.
    pub fn velocity_base_n(&self) -> (f64, f64) {
        match self.actuation {
            Actuation::TimeOptimal { .. } => self.limits.joints_n(self.target_rad),
            _ => self.normalised(),
        }
    }

    /// Pan and tilt velocity at the end of the last step, rad/s.
    pub fn velocity_rad_s(&self) -> [f64; 2] {
        self.velocity_rad_s
    }

    /// The camera's angular speed from the joints, rad/s: the norm of the joint velocities.
    pub fn speed_rad_s(&self) -> f64 {
        self.velocity_rad_s[0].hypot(self.velocity_rad_s[1])
    }

    /// Moves towards normalised targets under the range rule and the motion model for one
    /// step.
    pub fn drive_normalised(&mut self, pan_n: f64, tilt_n: f64, cap: SpeedCap) {
        let (cur_pan_n, cur_tilt_n) = self.normalised();
        let pan_rad = self.limits.pan_rad(in_range(self.rule, pan_n, cur_pan_n));
        let tilt_rad = self.limits.tilt_rad(in_range(self.rule, tilt_n, cur_tilt_n));
        self.drive_rad(pan_rad, tilt_rad, cap);
    }

    /// Moves towards joint angles already inside the range under the motion model for one
    /// step.
    pub fn drive_rad(&mut self, pan_rad: f64, tilt_rad: f64, cap: SpeedCap) {
        let before = (self.pan_rad, self.tilt_rad);
        self.target_rad = (pan_rad, tilt_rad);
        match self.actuation {
            Actuation::Instant => {
                self.pan_rad = approach(self.pan_rad, pan_rad, f64::INFINITY);
                self.tilt_rad = approach(self.tilt_rad, tilt_rad, f64::INFINITY);
            }
            Actuation::SpeedLimited { max_speed_rad_s, max_step_rad } => {
                let step = |cap_rad_s: f64| if cap_rad_s < max_speed_rad_s { cap_rad_s * self.dt_s } else { max_step_rad };
                self.pan_rad = approach(self.pan_rad, pan_rad, step(cap[0]));
                self.tilt_rad = approach(self.tilt_rad, tilt_rad, step(cap[1]));
            }
            Actuation::TimeOptimal { pan, tilt } => {
                let pan_state = JointState { position_rad: self.pan_rad, velocity_rad_s: self.velocity_rad_s[0] };
                let tilt_state = JointState { position_rad: self.tilt_rad, velocity_rad_s: self.velocity_rad_s[1] };
                let pan_state = advance(pan_state, pan_rad, self.dt_s, &pan, cap[0]);
                let tilt_state = advance(tilt_state, tilt_rad, self.dt_s, &tilt, cap[1]);
                self.pan_rad = pan_state.position_rad;
                self.tilt_rad = tilt_state.position_rad;
                self.velocity_rad_s = [pan_state.velocity_rad_s, tilt_state.velocity_rad_s];
                return;
            }
        }
        self.velocity_rad_s = [(self.pan_rad - before.0) / self.dt_s, (self.tilt_rad - before.1) / self.dt_s];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::CameraConfig;

    fn neck(cfg: &JointConfig) -> Neck {
        Neck::new(JointLimits::from_config(&CameraConfig::default()), cfg, &HeadConfig::default(), 0.1)
    }

    fn pattern_pan(k: u32) -> f64 {
        let cfg = ActionConfig {
            kind: ActionKind::Pattern,
            ..ActionConfig::default()
        };
        match joint_target(&cfg, None, &[1.0, 0.0, 1.0, 0.0], k, 0.1, (0.5, 0.0)) {
            JointTarget::Normalised { pan_n, .. } => pan_n,
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn tabulated_pattern_waves_give_the_computed_targets_bit_for_bit() {
        let cfg = ActionConfig {
            kind: ActionKind::Pattern,
            ..ActionConfig::default()
        };
        let waves = PatternWaves::new(&cfg, 0.1, 400);
        let x = [0.3, -0.2, 0.9, 0.1];
        for k in [0, 1, 17, 399, 400, 401, 5000] {
            let tabulated = joint_target(&cfg, Some(&waves), &x, k, 0.1, (0.5, 0.0));
            assert_eq!(tabulated, joint_target(&cfg, None, &x, k, 0.1, (0.5, 0.0)), "k = {k}");
        }
    }

    #[test]
    fn pattern_pan_repeats_every_4_s_and_tilt_every_8_s() {
        let cfg = ActionConfig {
            kind: ActionKind::Pattern,
            ..ActionConfig::default()
        };
        let target = |k| match joint_target(&cfg, None, &[1.0, 0.0, 1.0, 0.0], k, 0.1, (0.5, 0.0)) {
            JointTarget::Normalised { pan_n, tilt_n } => (pan_n, tilt_n),
            other => panic!("{other:?}"),
        };
        for k in 0..100 {
            assert!(
                (target(k).0 - target(k + 40).0).abs() < 1e-9,
                "pan period 4 s at k={k}"
            );
            assert!(
                (target(k).1 - target(k + 80).1).abs() < 1e-9,
                "tilt period 8 s at k={k}"
            );
        }
        assert!((target(10).0 - 1.0).abs() < 1e-9, "pan peaks at t = 1 s");
        assert!((target(20).1 - 1.0).abs() < 1e-9, "tilt peaks at t = 2 s");
        assert!(
            (target(10).0 - target(30).0).abs() > 0.9,
            "half a pan period apart"
        );
        assert!((pattern_pan(0) - 0.5).abs() < 1e-9);
    }

    #[test]
    fn velocity_moves_at_most_005_per_step_and_reference_tilt_follows_pan() {
        let cfg = ActionConfig {
            kind: ActionKind::Velocity,
            ..ActionConfig::default()
        };
        assert_eq!(
            joint_target(&cfg, None, &[1.0, -1.0], 0, 0.1, (0.5, 0.5)),
            JointTarget::Normalised {
                pan_n: 0.55,
                tilt_n: 0.45
            }
        );
        let reference = ActionConfig {
            velocity_tilt_input: VelocityTiltInput::Pan,
            ..cfg
        };
        assert_eq!(
            joint_target(&reference, None, &[1.0, -1.0], 0, 0.1, (0.5, 0.5)),
            JointTarget::Normalised {
                pan_n: 0.55,
                tilt_n: 0.55
            }
        );
    }

    #[test]
    fn absolute_maps_to_field_points() {
        let cfg = ActionConfig {
            kind: ActionKind::Absolute,
            ..ActionConfig::default()
        };
        assert_eq!(
            joint_target(&cfg, None, &[1.0, -1.0], 0, 0.1, (0.5, 0.0)),
            JointTarget::LookAt(Vector2::new(9.0, 0.0))
        );
    }

    #[test]
    fn joints_obey_the_speed_limit_and_the_range_rule() {
        let mut n = neck(&JointConfig::default());
        n.drive_normalised(1.0, 1.0, NO_SPEED_CAP);
        assert!(
            (n.pan_rad - 0.817).abs() < 1e-12,
            "one step moves 8.17 rad/s * 0.1 s"
        );
        assert!((n.tilt_rad - 0.817).abs() < 1e-12, "60 deg takes two steps");
        n.drive_normalised(2.0, -1.0, NO_SPEED_CAP);
        assert!(
            (n.pan_rad - 90f64.to_radians()).abs() < 1e-12,
            "clipped to +90 deg"
        );
        assert!(n.tilt_rad.abs() < 1e-12, "clipped to 0 deg");

        let reference = JointConfig {
            out_of_range_target: OutOfRangeTarget::Ignore,
            motion: JointMotion::Instant,
            ..JointConfig::default()
        };
        let mut r = neck(&reference);
        r.drive_normalised(1.0, 0.5, NO_SPEED_CAP);
        assert!((r.pan_rad - 90f64.to_radians()).abs() < 1e-12, "instant");
        r.drive_normalised(1.2, 0.25, [0.1, 0.1]);
        assert!(
            (r.pan_rad - 90f64.to_radians()).abs() < 1e-12,
            "out of range ignored on pan"
        );
        assert!(
            (r.tilt_rad - 15f64.to_radians()).abs() < 1e-12,
            "tilt still moves, instantly: a speed cap does not apply"
        );
    }

    #[test]
    fn a_speed_cap_slows_speed_limited_joints() {
        let mut n = neck(&JointConfig::default());
        n.drive_normalised(1.0, 1.0, [3.0, 20.0]);
        assert!((n.pan_rad - 0.3).abs() < 1e-12, "capped at 3 rad/s: {}", n.pan_rad);
        assert!((n.tilt_rad - 0.817).abs() < 1e-12, "a cap above the limit does nothing");
        assert!((n.velocity_rad_s()[0] - 3.0).abs() < 1e-12);
    }

    #[test]
    fn time_optimal_joints_accelerate_and_velocity_changes_the_target() {
        let cfg = JointConfig { motion: JointMotion::TimeOptimal, ..JointConfig::default() };
        let mut n = neck(&cfg);
        n.drive_normalised(1.0, 0.5, NO_SPEED_CAP);
        // From rest at 14 rad/s^2 for 0.1 s: 1.4 rad/s, 0.07 rad.
        assert!((n.pan_rad - 0.07).abs() < 1e-12 && (n.velocity_rad_s()[0] - 1.4).abs() < 1e-12);
        assert!(n.speed_rad_s() > 1.4, "tilt moves too");
        let limits = JointLimits::from_config(&CameraConfig::default());
        assert_eq!(n.velocity_base_n(), (1.0, 0.5), "the target, not the joints");
        assert!((n.normalised().0 - limits.pan_n(0.07)).abs() < 1e-12);
    }
}
