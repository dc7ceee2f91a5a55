//! Head dynamics of the `game` profile (SPEC section 12.5): each neck joint follows its target
//! with the time-optimal profile under a velocity and an acceleration limit, in closed form, and
//! the camera frame's timestamp error against the joint states (pose timing).
//!
//! # The profile
//! Seen from the target, a joint at error `y = x - target` moving at `v` brakes at the full
//! acceleration `A` exactly when it lies on the switching curve `y + v |v| / (2 A) = 0`. Off
//! the curve it accelerates at `A` towards it, cruising at the velocity limit `V` when it
//! reaches `V` first, then brakes along the curve and stops at the target: at most three
//! phases of constant acceleration (`-A`, `0`, `+A` in the frame mirrored so that the first
//! phase accelerates towards negative `y`). [`advance`] evaluates that plan at the end of the
//! step, exactly, with no substeps. A joint at rest, or moving towards its target slowly enough
//! to stop there, never passes it; one too fast to stop brakes past it and comes back.
//!
//! # The joint range
//! Only the first phase can leave the range: it is where a joint moving away from its target,
//! or too fast to stop at it, brakes. Where it reaches a joint limit the joint stops there
//! (velocity 0, as a servo at its end stop) and the rest of the step is planned anew from rest.
//!
//! # A speed cap below the joint's limit
//! A head behaviour may ask for less than the joint's speed (the Bit-Bots head mover looks at
//! the ball at 6 rad/s and searches at 3 rad/s). A joint faster than its cap first brakes at
//! `A` down to the cap, then follows the profile under the cap.

use serde::{Deserialize, Serialize};

use crate::validate::{non_negative, positive, Invalid};

/// Head dynamics parameters (SPEC section 12.5). The acceleration limit applies to
/// `joints.motion = "time_optimal"` (the `game` profile); the pose-timing error to the detection
/// model.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct HeadConfig {
    /// Joint acceleration limit of the time-optimal profile, rad/s^2. Default 14 (the Bit-Bots
    /// head mover's `max_acceleration_pan` / `max_acceleration_tilt`).
    pub max_acceleration_rad_s2: f64,
    /// Standard deviation of the camera frame's timestamp against the joint states, seconds:
    /// a detection is cast onto the ground with the camera pose this much off in time. 0 turns
    /// it off. Default 0 (the `game` profile: 0.002, an order-of-magnitude estimate).
    pub pose_timing_sigma_s: f64,
}

impl Default for HeadConfig {
    fn default() -> Self {
        Self {
            max_acceleration_rad_s2: 14.0,
            pose_timing_sigma_s: 0.0,
        }
    }
}

impl HeadConfig {
    /// SPEC section 12.5: the Wolfgang head's acceleration limit and a 2 ms frame timestamp
    /// error.
    pub fn game() -> Self {
        Self {
            pose_timing_sigma_s: 0.002,
            ..Self::default()
        }
    }

    /// Checks every field; on failure returns the offending key and what is wrong.
    pub fn validate(&self) -> Result<(), Invalid> {
        positive("max_acceleration_rad_s2", self.max_acceleration_rad_s2)?;
        non_negative("pose_timing_sigma_s", self.pose_timing_sigma_s)
    }
}

/// Position and velocity of one joint.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointState {
    /// Angle, radians.
    pub position_rad: f64,
    /// Angular velocity, rad/s.
    pub velocity_rad_s: f64,
}

/// The limits one joint moves under.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointDynamics {
    /// Velocity limit, rad/s (> 0).
    pub max_speed_rad_s: f64,
    /// Acceleration limit, rad/s^2 (> 0).
    pub max_acceleration_rad_s2: f64,
    /// Lower end of the joint range, radians.
    pub min_rad: f64,
    /// Upper end of the joint range, radians.
    pub max_rad: f64,
}

/// Plans tried within one step: the first, and one after each joint-limit stop (a joint stops at
/// a limit at most once per step: from rest there it moves towards a target inside the range).
const MAX_PLANS: usize = 3;

/// The state of a joint `duration_s` after `state`, driven time-optimally towards `target_rad`
/// (inside the range) under `dynamics` and a speed cap `cap_rad_s` (use `f64::INFINITY` for
/// none; a cap of 0 or below brakes the joint to rest and holds it there).
pub fn advance(state: JointState, target_rad: f64, duration_s: f64, dynamics: &JointDynamics, cap_rad_s: f64) -> JointState {
    let speed_rad_s = dynamics.max_speed_rad_s.min(cap_rad_s).max(0.0);
    let accel = dynamics.max_acceleration_rad_s2;
    let (mut state, mut left_s) = brake_to_speed(state, speed_rad_s, duration_s, dynamics);
    if speed_rad_s == 0.0 {
        return state;
    }
    for _ in 0..MAX_PLANS {
        if left_s <= 0.0 {
            break;
        }
        let plan = Plan::new(state.position_rad - target_rad, state.velocity_rad_s, speed_rad_s, accel);
        match plan.limit_stop(target_rad, dynamics) {
            Some((stop_s, at_rad)) if stop_s < left_s => {
                state = JointState { position_rad: at_rad, velocity_rad_s: 0.0 };
                left_s -= stop_s;
            }
            _ => return plan.at(left_s, target_rad),
        }
    }
    state
}

/// A joint faster than `speed_rad_s` brakes at the full acceleration down to it (at most
/// `duration_s`, and stopping at a joint limit it reaches on the way); returns the state and
/// the time left.
fn brake_to_speed(state: JointState, speed_rad_s: f64, duration_s: f64, dynamics: &JointDynamics) -> (JointState, f64) {
    let speed = state.velocity_rad_s.abs();
    let excess = speed - speed_rad_s;
    if excess <= 0.0 {
        return (state, duration_s);
    }
    let accel = dynamics.max_acceleration_rad_s2;
    let direction = state.velocity_rad_s.signum();
    let limit_rad = if direction > 0.0 { dynamics.max_rad } else { dynamics.min_rad };
    let room = (limit_rad - state.position_rad).abs();
    let t = (excess / accel).min(duration_s);
    let travelled = speed * t - 0.5 * accel * t * t;
    if travelled >= room {
        let hit_s = (speed - (speed * speed - 2.0 * accel * room).max(0.0).sqrt()) / accel;
        return (JointState { position_rad: limit_rad, velocity_rad_s: 0.0 }, duration_s - hit_s);
    }
    let braked = JointState {
        position_rad: state.position_rad + direction * travelled,
        velocity_rad_s: direction * (speed - accel * t),
    };
    (braked, duration_s - t)
}

/// The time-optimal plan from one state, in the mirrored frame where its first phase
/// accelerates at `-accel`: `(y, v)` is the error and velocity there, `sign` maps back.
#[derive(Clone, Copy, Debug)]
struct Plan {
    sign: f64,
    y: f64,
    v: f64,
    accel: f64,
    /// Speed at the end of the first phase (the peak), > 0 unless at rest on the target.
    peak: f64,
    /// Durations of the three phases, seconds.
    accel_s: f64,
    cruise_s: f64,
    brake_s: f64,
}

impl Plan {
    fn new(y: f64, v: f64, speed: f64, accel: f64) -> Self {
        let switching = y + v * v.abs() / (2.0 * accel);
        let sign = if switching > 0.0 || (switching == 0.0 && v < 0.0) { 1.0 } else { -1.0 };
        let (y, v) = (sign * y, sign * v);
        // Under constant acceleration -accel, y + v^2 / (2 accel) is invariant: its value
        // fixes the speed at which the first phase meets the braking curve y = v^2 / (2 accel).
        let energy = y + v * v / (2.0 * accel);
        let peak = (accel * energy).max(0.0).sqrt().min(speed);
        let cruise_s = if peak > 0.0 { ((energy - peak * peak / accel) / peak).max(0.0) } else { 0.0 };
        Plan {
            sign,
            y,
            v,
            accel,
            peak,
            accel_s: ((v + peak) / accel).max(0.0),
            cruise_s,
            brake_s: peak / accel,
        }
    }

    /// Where the first phase reaches a joint limit, if it does: the time and the limit. Only
    /// a joint moving away from the target in the mirrored frame (v > 0) can: it reverses at
    /// `y + v^2 / (2 accel)`.
    fn limit_stop(&self, target_rad: f64, dynamics: &JointDynamics) -> Option<(f64, f64)> {
        let (limit_rad, room) = if self.sign > 0.0 {
            (dynamics.max_rad, dynamics.max_rad - target_rad)
        } else {
            (dynamics.min_rad, target_rad - dynamics.min_rad)
        };
        let reversal = self.y + self.v * self.v / (2.0 * self.accel);
        if self.v <= 0.0 || reversal <= room {
            return None;
        }
        let discriminant = (self.v * self.v - 2.0 * self.accel * (room - self.y)).max(0.0);
        let t = ((self.v - discriminant.sqrt()) / self.accel).max(0.0);
        Some((t, limit_rad))
    }

    /// The state `t` seconds into the plan (at rest on the target after its end).
    fn at(&self, t: f64, target_rad: f64) -> JointState {
        let (y, v) = self.mirrored_at(t);
        JointState {
            position_rad: target_rad + self.sign * y,
            velocity_rad_s: self.sign * v,
        }
    }

    fn mirrored_at(&self, t: f64) -> (f64, f64) {
        let a = self.accel;
        if t < self.accel_s {
            return (self.y + self.v * t - 0.5 * a * t * t, self.v - a * t);
        }
        let brake_from = self.peak * self.peak / (2.0 * a);
        let t = t - self.accel_s;
        if t < self.cruise_s {
            return (brake_from + self.peak * (self.cruise_s - t), -self.peak);
        }
        let t = t - self.cruise_s;
        if t < self.brake_s {
            let remaining_s = self.brake_s - t;
            return (0.5 * a * remaining_s * remaining_s, -a * remaining_s);
        }
        (0.0, 0.0)
    }
}

#[cfg(test)]
mod tests {
    use std::f64::consts::{FRAC_PI_2, PI};

    use super::*;

    const WOLFGANG: JointDynamics = JointDynamics {
        max_speed_rad_s: 8.17,
        max_acceleration_rad_s2: 14.0,
        min_rad: -FRAC_PI_2,
        max_rad: FRAC_PI_2,
    };

    /// Integrates `advance` in steps of `dt_s` until the joint rests on `target_rad`; returns
    /// the time taken, the peak speed and every state.
    fn run(from: JointState, target_rad: f64, dt_s: f64, cap: f64) -> (f64, f64, Vec<JointState>) {
        let (mut state, mut t, mut peak, mut states) = (from, 0.0, 0.0f64, vec![from]);
        while state != (JointState { position_rad: target_rad, velocity_rad_s: 0.0 }) {
            state = advance(state, target_rad, dt_s, &WOLFGANG, cap);
            t += dt_s;
            peak = peak.max(state.velocity_rad_s.abs());
            states.push(state);
            assert!(t < 10.0, "never arrived: {state:?}");
        }
        (t, peak, states)
    }

    #[test]
    fn a_full_pan_sweep_from_rest_takes_0_947_s_and_peaks_at_6_63_rad_s() {
        let rest = JointState { position_rad: -FRAC_PI_2, velocity_rad_s: 0.0 };
        let arrived = JointState { position_rad: FRAC_PI_2, velocity_rad_s: 0.0 };
        let expected_s = 2.0 * (PI / 14.0).sqrt();
        assert!((expected_s - 0.947).abs() < 5e-4);
        let sweep = |t: f64| advance(rest, FRAC_PI_2, t, &WOLFGANG, f64::INFINITY);
        assert_eq!(sweep(expected_s + 1e-9), arrived);
        let almost = sweep(expected_s - 1e-6);
        assert!(almost.velocity_rad_s > 0.0 && FRAC_PI_2 - almost.position_rad < 1e-10, "{almost:?}");
        // Halfway, the joint is at the middle of the range at its peak speed, sqrt(14 pi).
        let mid = sweep(expected_s / 2.0);
        assert!(mid.position_rad.abs() < 1e-9 && (mid.velocity_rad_s - (14.0 * PI).sqrt()).abs() < 1e-9, "{mid:?}");
        assert!(((14.0 * PI).sqrt() - 6.63).abs() < 5e-3);
        for dt_s in [0.1, 0.002] {
            let (t, peak, _) = run(rest, FRAC_PI_2, dt_s, f64::INFINITY);
            assert!(t >= expected_s && t < expected_s + dt_s + 1e-9, "dt {dt_s}: at rest after {t} s");
            assert!(peak <= (14.0 * PI).sqrt() + 1e-9, "peak {peak}");
        }
    }

    #[test]
    fn fifty_2_ms_substeps_equal_one_0_1_s_step_to_1e_9() {
        let mut rng = crate::rng::episode_rng(1, 2, 3);
        for case in 0..2000 {
            let from = JointState {
                position_rad: crate::rng::uniform(&mut rng, -FRAC_PI_2, FRAC_PI_2),
                velocity_rad_s: crate::rng::uniform(&mut rng, -8.17, 8.17),
            };
            let target_rad = crate::rng::uniform(&mut rng, -FRAC_PI_2, FRAC_PI_2);
            let cap = if case % 3 == 0 { 3.0 } else { f64::INFINITY };
            let whole = advance(from, target_rad, 0.1, &WOLFGANG, cap);
            let substeps = (0..50).fold(from, |s, _| advance(s, target_rad, 0.002, &WOLFGANG, cap));
            let close = (whole.position_rad - substeps.position_rad).abs() < 1e-9
                && (whole.velocity_rad_s - substeps.velocity_rad_s).abs() < 1e-9;
            assert!(close, "case {case}: {from:?} -> {target_rad}: {whole:?} vs {substeps:?}");
        }
    }

    #[test]
    fn a_reversal_at_full_speed_takes_0_58_s_to_stop() {
        let full = JointState { position_rad: -1.0, velocity_rad_s: 8.17 };
        let stop_s: f64 = 8.17 / 14.0;
        assert!((stop_s - 0.5836).abs() < 1e-4);
        // Asked to go back where it came from, it brakes at 14 rad/s^2 and is at rest after
        // 8.17 / 14 s, 8.17^2 / 28 = 2.38 rad further on (limits out of reach here).
        let wide = JointDynamics { min_rad: -10.0, max_rad: 10.0, ..WOLFGANG };
        let stopped = advance(full, -2.0, stop_s, &wide, f64::INFINITY);
        assert!(stopped.velocity_rad_s.abs() < 1e-9, "{stopped:?}");
        assert!((stopped.position_rad - (-1.0 + 8.17 * 8.17 / 28.0)).abs() < 1e-9, "{stopped:?}");
        let braking = advance(full, -2.0, 0.1, &wide, f64::INFINITY);
        assert!((braking.velocity_rad_s - (8.17 - 1.4)).abs() < 1e-9, "{braking:?}");
    }

    #[test]
    fn velocity_acceleration_and_range_stay_within_the_limits() {
        let targets = [1.5, -1.5, 0.3, 0.31, -1.2, 1.57, 1.57, -0.2, 0.9, -1.57];
        let sequence = || targets.iter().cycle().take(400).enumerate().map(|(k, &t)| if k % 7 == 3 { -t } else { t });
        // Without end stops in reach, every step changes the velocity by at most 14 * 0.1.
        let wide = JointDynamics { min_rad: -10.0, max_rad: 10.0, ..WOLFGANG };
        let mut state = JointState::default();
        for (k, target) in sequence().enumerate() {
            let next = advance(state, target, 0.1, &wide, f64::INFINITY);
            assert!(next.velocity_rad_s.abs() <= 8.17 + 1e-12, "{next:?}");
            let dv = next.velocity_rad_s - state.velocity_rad_s;
            assert!(dv.abs() <= 1.4 + 1e-9, "step {k}: dv {dv}");
            state = next;
        }
        // With the Wolfgang's end stops the joint never leaves its range.
        let mut state = JointState::default();
        for (k, target) in sequence().enumerate() {
            state = advance(state, target, 0.1, &WOLFGANG, f64::INFINITY);
            assert!(state.position_rad.abs() <= FRAC_PI_2 && state.velocity_rad_s.abs() <= 8.17, "step {k}: {state:?}");
        }
    }

    #[test]
    fn a_long_move_cruises_at_the_velocity_limit() {
        let wide = JointDynamics { min_rad: -10.0, max_rad: 10.0, ..WOLFGANG };
        let mut state = JointState { position_rad: -5.0, velocity_rad_s: 0.0 };
        let mut peak = 0.0f64;
        for _ in 0..30 {
            state = advance(state, 5.0, 0.1, &wide, f64::INFINITY);
            peak = peak.max(state.velocity_rad_s);
        }
        assert_eq!(peak, 8.17);
        assert_eq!(state, JointState { position_rad: 5.0, velocity_rad_s: 0.0 });
        // Accelerate 8.17/14 s, brake as long, cruise the rest of 10 rad.
        let expected_s = 8.17 / 14.0 + 10.0 / 8.17;
        let at = advance(JointState { position_rad: -5.0, velocity_rad_s: 0.0 }, 5.0, expected_s, &wide, f64::INFINITY);
        assert!((at.position_rad - 5.0).abs() < 1e-9 && at.velocity_rad_s.abs() < 1e-9, "{at:?}");
    }

    #[test]
    fn a_joint_that_would_overshoot_the_range_stops_at_the_end_stop() {
        let fast = JointState { position_rad: 1.4, velocity_rad_s: 8.0 };
        let next = advance(fast, 0.0, 0.1, &WOLFGANG, f64::INFINITY);
        // Braking at 14 from 8 rad/s needs 2.3 rad; the end stop is 0.17 rad away.
        assert!(next.velocity_rad_s <= 0.0, "{next:?}: stopped, then heading back");
        let hit_s = (8.0 - (64.0 - 28.0 * (FRAC_PI_2 - 1.4)).sqrt()) / 14.0;
        let after = 0.1 - hit_s;
        let expected = JointState { position_rad: FRAC_PI_2 - 7.0 * after * after, velocity_rad_s: -14.0 * after };
        assert!((next.position_rad - expected.position_rad).abs() < 1e-9, "{next:?} vs {expected:?}");
        assert!((next.velocity_rad_s - expected.velocity_rad_s).abs() < 1e-9, "{next:?} vs {expected:?}");
    }

    #[test]
    fn a_speed_cap_limits_the_cruise_and_a_faster_joint_brakes_down_to_it() {
        let (_, peak, _) = run(JointState { position_rad: -FRAC_PI_2, velocity_rad_s: 0.0 }, FRAC_PI_2, 0.1, 3.0);
        assert_eq!(peak, 3.0);
        let fast = JointState { position_rad: -1.0, velocity_rad_s: 6.0 };
        let next = advance(fast, 1.5, 0.1, &WOLFGANG, 3.0);
        assert!((next.velocity_rad_s - 4.6).abs() < 1e-9, "brakes at 14 rad/s^2: {next:?}");
        let (t, _, _) = run(fast, 1.5, 0.1, 3.0);
        assert!(t < 1.5, "arrives: {t}");
    }

    #[test]
    fn a_zero_or_negative_cap_brakes_to_rest_and_holds() {
        let rest = JointState { position_rad: 0.0, velocity_rad_s: 0.0 };
        assert_eq!(advance(rest, 1.0, 0.1, &WOLFGANG, 0.0), rest, "no speed: no move");
        assert_eq!(advance(rest, 1.0, 0.1, &WOLFGANG, -3.0), rest);
        let moving = JointState { position_rad: 0.0, velocity_rad_s: 1.0 };
        let held = advance(moving, 0.0, 0.1, &WOLFGANG, 0.0);
        // Brakes from 1 rad/s at 14 rad/s^2: at rest after 1/14 s, 1/28 rad on.
        assert_eq!(held.velocity_rad_s, 0.0);
        assert!((held.position_rad - 1.0 / 28.0).abs() < 1e-12, "{held:?}");
    }

    #[test]
    fn validate_names_the_bad_key() {
        assert_eq!(HeadConfig::game().validate(), Ok(()));
        let bad = HeadConfig { max_acceleration_rad_s2: 0.0, ..HeadConfig::game() };
        assert_eq!(bad.validate().unwrap_err().0, "max_acceleration_rad_s2");
        let bad = HeadConfig { pose_timing_sigma_s: -1.0, ..HeadConfig::game() };
        assert_eq!(bad.validate().unwrap_err().0, "pose_timing_sigma_s");
    }
}
