//! The observation vector (SPEC section 8): its layout and how it is built.
//!
//! This is the one place that defines the order, size and normalisation of the observation.
//! Every entry is a float32 in [0, 1]:
//!
//! | part | dims | value | in configs |
//! |---|---|---|---|
//! | `base_position` | 2 | x/9, y/6 of the agent | all |
//! | `base_heading` | 2 | (sin yaw + 1)/2, (cos yaw + 1)/2 | all |
//! | `neck_joints` | 2 | pan_n, tilt_n | all |
//! | `neck_history` | 2 | pan_n, tilt_n of the previous step (0.5, 0.5 at start) | History |
//! | `phase` | 1 | (sin(2 pi t / 10 s) + 1)/2, t = k dt | Demonstration |
//! | `action_history` | 2 | the previous action a in [0, 1] (0.5, 0.5 at start) | History |
//! | `ball` | 3 | p_x/9, p_y/6, confidence of the world-model ball | all |
//! | `robots` | 3 x 3 | p_x/9, p_y/6, confidence of each world-model robot (slot order) | all |

use std::f64::consts::TAU;

use serde::{Deserialize, Serialize};

use crate::camera::BasePose;
use crate::field::{FIELD_LENGTH_M, FIELD_WIDTH_M, NUM_OBSERVED_ROBOTS};
use crate::maps::MapConfig;
use crate::world_model::{Estimate, WorldModel};

/// How the action-history observation encodes the previous action.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ActionHistoryEncoding {
    /// The action a in [0, 1] (the thesis).
    Unit,
    /// (a + 1) / 2 applied to the already mapped action, range [0.5, 1] (reference code).
    ReferenceDoubleMapped,
}

/// Optional observation parts (SPEC section 8); base position, heading, neck joints and the
/// world-model estimates are always present.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ObservationConfig {
    /// Neck joints of the previous step (History configurations). Default false.
    pub neck_history: bool,
    /// Phase of the demonstration sine (Demonstration configurations). Default false.
    pub phase: bool,
    /// The previous action (History configurations). Default false.
    pub action_history: bool,
    /// Encoding of the action history. Default `unit` (reference: `reference_double_mapped`).
    pub action_history_encoding: ActionHistoryEncoding,
    /// Period of the phase sine, seconds. Default 10 (in phase with the demonstration).
    pub phase_period_s: f64,
    /// The feature maps.
    pub maps: MapConfig,
}

impl Default for ObservationConfig {
    fn default() -> Self {
        ObservationConfig {
            neck_history: false,
            phase: false,
            action_history: false,
            action_history_encoding: ActionHistoryEncoding::Unit,
            phase_period_s: 10.0,
            maps: MapConfig::default(),
        }
    }
}

/// One part of the observation vector.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObsPart {
    /// Agent position, normalised.
    BasePosition,
    /// Agent heading as shifted sine and cosine.
    BaseHeading,
    /// Current neck joints, normalised.
    NeckJoints,
    /// Neck joints of the previous step.
    NeckHistory,
    /// Phase of the demonstration sine.
    Phase,
    /// The previous action.
    ActionHistory,
    /// World-model ball estimate.
    Ball,
    /// World-model robot estimates.
    Robots,
}

impl ObsPart {
    /// The part's name on the wire and in model metadata.
    pub fn name(self) -> &'static str {
        match self {
            ObsPart::BasePosition => "base_position",
            ObsPart::BaseHeading => "base_heading",
            ObsPart::NeckJoints => "neck_joints",
            ObsPart::NeckHistory => "neck_history",
            ObsPart::Phase => "phase",
            ObsPart::ActionHistory => "action_history",
            ObsPart::Ball => "ball",
            ObsPart::Robots => "robots",
        }
    }

    /// Number of float entries.
    pub fn dims(self) -> usize {
        match self {
            ObsPart::Phase => 1,
            ObsPart::Ball => 3,
            ObsPart::Robots => 3 * NUM_OBSERVED_ROBOTS,
            _ => 2,
        }
    }
}

/// The parts of one configuration's observation, in order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ObservationLayout {
    parts: Vec<ObsPart>,
    dim: usize,
    /// Whether `parts` has `NeckHistory`, `Phase` and `ActionHistory` (in that order, between
    /// `NeckJoints` and `Ball`).
    optional: Optional,
}

/// The optional parts of a layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Optional {
    neck_history: bool,
    phase: bool,
    action_history: bool,
}

impl ObservationLayout {
    /// The layout a configuration implies.
    pub fn new(cfg: &ObservationConfig) -> Self {
        let optional = |on: bool, part: ObsPart| on.then_some(part);
        let parts: Vec<ObsPart> = [
            Some(ObsPart::BasePosition),
            Some(ObsPart::BaseHeading),
            Some(ObsPart::NeckJoints),
            optional(cfg.neck_history, ObsPart::NeckHistory),
            optional(cfg.phase, ObsPart::Phase),
            optional(cfg.action_history, ObsPart::ActionHistory),
            Some(ObsPart::Ball),
            Some(ObsPart::Robots),
        ]
        .into_iter()
        .flatten()
        .collect();
        let dim = parts.iter().map(|p| p.dims()).sum();
        let optional = Optional {
            neck_history: cfg.neck_history,
            phase: cfg.phase,
            action_history: cfg.action_history,
        };
        ObservationLayout { parts, dim, optional }
    }

    /// The parts in order.
    pub fn parts(&self) -> &[ObsPart] {
        &self.parts
    }

    /// Total number of entries.
    pub fn dim(&self) -> usize {
        self.dim
    }
}

/// Everything the observation is built from, for one step.
#[derive(Clone, Copy, Debug)]
pub struct ObservationInputs<'a> {
    /// The agent's (noisy) base pose.
    pub agent: &'a BasePose,
    /// `agent.yaw_rad.sin_cos()` (the env has it from the camera pose's base frame).
    pub heading_sin_cos: (f64, f64),
    /// Current neck joints, normalised (pan_n, tilt_n).
    pub neck_n: (f64, f64),
    /// Neck joints of the previous step, normalised.
    pub previous_neck_n: (f64, f64),
    /// Time since the episode start, seconds (t = k dt).
    pub t_s: f64,
    /// The previous action mapped to [0, 1] (first two components).
    pub previous_action: [f64; 2],
    /// The world model.
    pub world_model: &'a WorldModel,
}

fn estimate_entries(e: &Estimate) -> [f64; 3] {
    [
        e.position_m.x / FIELD_LENGTH_M,
        e.position_m.y / FIELD_WIDTH_M,
        e.confidence,
    ]
}

impl ObservationLayout {
    /// Writes the observation into `out` (length [`dim`](Self::dim)), part by part in the order
    /// of [`parts`](Self::parts), straight-line: each part converts a fixed-size array.
    pub fn write(&self, cfg: &ObservationConfig, inputs: &ObservationInputs, out: &mut [f32]) {
        debug_assert_eq!(out.len(), self.dim);
        let mut rest = out;
        let agent = inputs.agent;
        put(&mut rest, [agent.x_m / FIELD_LENGTH_M, agent.y_m / FIELD_WIDTH_M]);
        let (sin, cos) = inputs.heading_sin_cos;
        put(&mut rest, [(sin + 1.0) / 2.0, (cos + 1.0) / 2.0]);
        put(&mut rest, [inputs.neck_n.0, inputs.neck_n.1]);
        if self.optional.neck_history {
            put(&mut rest, [inputs.previous_neck_n.0, inputs.previous_neck_n.1]);
        }
        if self.optional.phase {
            put(
                &mut rest,
                [((TAU * inputs.t_s / cfg.phase_period_s).sin() + 1.0) / 2.0],
            );
        }
        if self.optional.action_history {
            put(
                &mut rest,
                inputs.previous_action.map(|a| {
                    let a = a.clamp(0.0, 1.0);
                    match cfg.action_history_encoding {
                        ActionHistoryEncoding::Unit => a,
                        ActionHistoryEncoding::ReferenceDoubleMapped => (a + 1.0) / 2.0,
                    }
                }),
            );
        }
        put(&mut rest, estimate_entries(&inputs.world_model.ball));
        for robot in &inputs.world_model.robots {
            put(&mut rest, estimate_entries(robot));
        }
        debug_assert!(rest.is_empty());
    }
}

/// Writes `values` as float32 at the front of `out` and moves `out` past them.
#[inline]
fn put<const N: usize>(out: &mut &mut [f32], values: [f64; N]) {
    let (head, rest) = std::mem::take(out).split_at_mut(N);
    for (o, v) in head.iter_mut().zip(values) {
        *o = v as f32;
    }
    *out = rest;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layout(neck_history: bool, phase: bool, action_history: bool) -> ObservationLayout {
        ObservationLayout::new(&ObservationConfig {
            neck_history,
            phase,
            action_history,
            ..Default::default()
        })
    }

    #[test]
    fn sizes_match_the_thesis() {
        assert_eq!(layout(false, false, false).dim(), 18, "Base");
        assert_eq!(layout(false, true, false).dim(), 19, "Demonstration");
        assert_eq!(layout(true, false, true).dim(), 22, "History");
    }

    #[test]
    fn entries_are_written_in_order_and_normalised() {
        let cfg = ObservationConfig {
            neck_history: true,
            phase: true,
            action_history: true,
            ..Default::default()
        };
        let layout = ObservationLayout::new(&cfg);
        let mut wm = WorldModel::default();
        wm.ball.update(0.01, Some(nalgebra::Vector2::new(4.5, 3.0)));
        let agent = BasePose {
            x_m: 9.0,
            y_m: 1.5,
            yaw_rad: std::f64::consts::FRAC_PI_2,
            ..Default::default()
        };
        let inputs = ObservationInputs {
            agent: &agent,
            heading_sin_cos: agent.yaw_rad.sin_cos(),
            neck_n: (0.25, 1.0),
            previous_neck_n: (0.5, 0.5),
            t_s: 2.5,
            previous_action: [0.0, 1.0],
            world_model: &wm,
        };
        let mut out = vec![f32::NAN; layout.dim()];
        layout.write(&cfg, &inputs, &mut out);
        let expected = [
            1.0, 0.25, 1.0, 0.5, 0.25, 1.0, 0.5, 0.5, 1.0, 0.0, 1.0, 0.5, 0.5, 1.0, 0.0, 0.0, 0.0,
        ];
        for (i, e) in expected.iter().enumerate() {
            assert!((out[i] - e).abs() < 1e-6, "entry {i}: {} != {e}", out[i]);
        }
        assert!(out.iter().all(|v| (0.0..=1.0).contains(v)));
    }
}
