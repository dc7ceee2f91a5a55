//! From a [`RobotState`] message to the simulation's [`RobotSnapshot`], refusing what the
//! policy must never see: non-finite numbers, confidences outside [0, 1], a robot count other
//! than the trained one. Positions outside the field are clipped onto it, as the simulation
//! clips its noisy positions.

use lookout_sim::BasePose;
use lookout_sim::{clip_to_field, NUM_OBSERVED_ROBOTS};
use lookout_sim::RobotSnapshot;
use lookout_sim::{Estimate, WorldModel};
use nalgebra::Vector2;

use crate::node::messages::{ObjectEstimate, RobotState};

/// Why a robot state was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum InputError {
    /// A field is NaN or infinite.
    #[error("robot state field `{0}` is not a finite number")]
    NotFinite(&'static str),
    /// A confidence lies outside [0, 1].
    #[error("robot state confidence `{field}` = {value} is outside [0, 1]")]
    Confidence {
        /// Which estimate.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// The world model lists another number of robots than the policy observes.
    #[error("robot state lists {got} robot estimates, the policy observes {NUM_OBSERVED_ROBOTS}")]
    RobotCount {
        /// How many arrived.
        got: usize,
    },
}

fn finite(field: &'static str, value: f64) -> Result<f64, InputError> {
    value
        .is_finite()
        .then_some(value)
        .ok_or(InputError::NotFinite(field))
}

fn estimate(field: &'static str, e: &ObjectEstimate) -> Result<Estimate, InputError> {
    let position = Vector2::new(finite(field, e.x_m)?, finite(field, e.y_m)?);
    let confidence = finite(field, e.confidence)?;
    if !(0.0..=1.0).contains(&confidence) {
        return Err(InputError::Confidence {
            field,
            value: confidence,
        });
    }
    Ok(Estimate::reported(clip_to_field(position), confidence))
}

/// The snapshot of a valid state.
pub fn snapshot(state: &RobotState) -> Result<RobotSnapshot, InputError> {
    const ROBOT_FIELDS: [&str; NUM_OBSERVED_ROBOTS] = ["robots[0]", "robots[1]", "robots[2]"];
    let robots: [ObjectEstimate; NUM_OBSERVED_ROBOTS] =
        state
            .robots
            .as_slice()
            .try_into()
            .map_err(|_| InputError::RobotCount {
                got: state.robots.len(),
            })?;
    finite("stamp_s", state.stamp_s)?;
    let b = &state.base;
    let position = clip_to_field(Vector2::new(
        finite("base.x_m", b.x_m)?,
        finite("base.y_m", b.y_m)?,
    ));
    let mut world_model = WorldModel {
        ball: estimate("ball", &state.ball)?,
        ..WorldModel::default()
    };
    for ((slot, e), field) in world_model.robots.iter_mut().zip(&robots).zip(ROBOT_FIELDS) {
        *slot = estimate(field, e)?;
    }
    Ok(RobotSnapshot {
        agent: BasePose {
            x_m: position.x,
            y_m: position.y,
            roll_rad: finite("base.roll_rad", b.roll_rad)?,
            pitch_rad: finite("base.pitch_rad", b.pitch_rad)?,
            yaw_rad: finite("base.yaw_rad", b.yaw_rad)?,
        },
        neck_pan_rad: finite("neck_pan_rad", state.neck_pan_rad)?,
        neck_tilt_rad: finite("neck_tilt_rad", state.neck_tilt_rad)?,
        world_model,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::node::messages::LocalisedPose;

    fn state() -> RobotState {
        let e = ObjectEstimate {
            x_m: 1.0,
            y_m: 2.0,
            confidence: 0.5,
        };
        RobotState {
            stamp_s: 1.0,
            base: LocalisedPose {
                x_m: 4.5,
                y_m: 3.0,
                yaw_rad: 0.5,
                roll_rad: 0.0,
                pitch_rad: 0.0,
            },
            neck_pan_rad: 0.1,
            neck_tilt_rad: 0.2,
            ball: e,
            robots: vec![e; 3],
        }
    }

    #[test]
    fn a_valid_state_becomes_a_snapshot() {
        let s = snapshot(&state()).unwrap();
        assert_eq!((s.agent.x_m, s.agent.yaw_rad, s.neck_tilt_rad), (4.5, 0.5, 0.2));
        assert_eq!(s.world_model.robots[2].position_m, Vector2::new(1.0, 2.0));
        assert_eq!(s.world_model.ball.confidence, 0.5);
    }

    #[test]
    fn garbage_is_refused_and_off_field_positions_clipped() {
        let mut s = state();
        s.base.yaw_rad = f64::NAN;
        assert_eq!(snapshot(&s), Err(InputError::NotFinite("base.yaw_rad")));
        let mut s = state();
        s.robots[1].confidence = 1.5;
        assert!(matches!(
            snapshot(&s),
            Err(InputError::Confidence {
                field: "robots[1]",
                ..
            })
        ));
        let mut s = state();
        s.robots.pop();
        assert_eq!(snapshot(&s), Err(InputError::RobotCount { got: 2 }));
        let mut s = state();
        s.ball.x_m = 9.4;
        s.base.y_m = -0.2;
        let snap = snapshot(&s).unwrap();
        assert_eq!((snap.world_model.ball.position_m.x, snap.agent.y_m), (9.0, 0.0));
    }
}
