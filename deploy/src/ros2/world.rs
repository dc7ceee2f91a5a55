//! The world model of SPEC section 5, kept by the node from the detections it receives: the
//! policy was trained on its confidences, which a team's ball filter does not publish.
//!
//! Each object (the ball, the observed robots in slot order) keeps its last-seen position and
//! stamp; its confidence at time t is `max(1 - decay * (t - t_seen), 0)` (0 before the first
//! sighting), the simulation's linear decay counted in time instead of steps, so frames that
//! come faster or slower than the control period decay it by the time that passed. A frame's
//! detections refresh what they saw: the ball (the one the profile picked), and each robot
//! detection one slot, found by [`Association`](crate::ros2::interface::Association): its
//! identity's slot when it has one, else the nearest slot's last-seen position within the gate
//! (nearest pairs first), else the stalest free slot (the lowest confidence, then the lowest
//! index). Positions are clipped onto the field, as the simulation clips its detections.

use lookout_sim::{clip_to_field, Estimate, WorldModel, NUM_OBSERVED_ROBOTS};
use nalgebra::Vector2;

/// One robot detection in the field frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotDetection {
    /// Position, field frame, m.
    pub position_m: Vector2<f64>,
    /// The slot its identity names, when it has one.
    pub slot: Option<usize>,
}

/// What one camera frame detected, in the field frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameDetections {
    /// The ball, when one was detected.
    pub ball: Option<Vector2<f64>>,
    /// The robots.
    pub robots: Vec<RobotDetection>,
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Track {
    seen_ns: Option<i64>,
    position_m: Vector2<f64>,
}

impl Track {
    fn confidence(&self, decay_per_s: f64, at_ns: i64) -> f64 {
        self.seen_ns.map_or(0.0, |seen| {
            let age_s = (at_ns - seen) as f64 * 1e-9;
            (1.0 - decay_per_s * age_s).clamp(0.0, 1.0)
        })
    }

    fn see(&mut self, at_ns: i64, position_m: Vector2<f64>) {
        self.seen_ns = Some(at_ns);
        self.position_m = clip_to_field(position_m);
    }
}

/// The ball and robot estimates built from detections.
#[derive(Clone, Debug)]
pub struct DetectionWorldModel {
    decay_per_s: f64,
    gate_m: f64,
    ball: Track,
    robots: [Track; NUM_OBSERVED_ROBOTS],
}

impl DetectionWorldModel {
    /// An empty model decaying at `decay_per_s` (1/s), joining robot detections within `gate_m`.
    pub fn new(decay_per_s: f64, gate_m: f64) -> Self {
        DetectionWorldModel {
            decay_per_s,
            gate_m,
            ball: Track::default(),
            robots: [Track::default(); NUM_OBSERVED_ROBOTS],
        }
    }

    /// Takes the detections of the frame stamped `at_ns`.
    pub fn update(&mut self, at_ns: i64, frame: &FrameDetections) {
        if let Some(ball) = frame.ball {
            self.ball.see(at_ns, ball);
        }
        for (slot, position_m) in self.associate(at_ns, &frame.robots) {
            self.robots[slot].see(at_ns, position_m);
        }
    }

    /// (slot, position) for each robot detection that found a slot.
    fn associate(&self, at_ns: i64, detections: &[RobotDetection]) -> Vec<(usize, Vector2<f64>)> {
        let mut taken = [false; NUM_OBSERVED_ROBOTS];
        let mut out = Vec::new();
        let mut open: Vec<&RobotDetection> = Vec::new();
        for d in detections {
            match d.slot {
                Some(slot) if slot < NUM_OBSERVED_ROBOTS && !taken[slot] => {
                    taken[slot] = true;
                    out.push((slot, d.position_m));
                }
                _ => open.push(d),
            }
        }
        // Nearest (detection, seen slot) pairs within the gate, closest first.
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (i, d) in open.iter().enumerate() {
            for (slot, track) in self.robots.iter().enumerate() {
                let distance = (track.position_m - clip_to_field(d.position_m)).norm();
                if !taken[slot] && track.seen_ns.is_some() && distance <= self.gate_m {
                    pairs.push((distance, i, slot));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut placed = vec![false; open.len()];
        for (_, i, slot) in pairs {
            if !placed[i] && !taken[slot] {
                placed[i] = true;
                taken[slot] = true;
                out.push((slot, open[i].position_m));
            }
        }
        let unplaced: Vec<usize> = (0..open.len()).filter(|i| !placed[*i]).collect();
        for i in unplaced {
            let stalest = (0..NUM_OBSERVED_ROBOTS)
                .filter(|s| !taken[*s])
                .min_by(|a, b| self.robot_confidence(*a, at_ns).total_cmp(&self.robot_confidence(*b, at_ns)));
            let Some(slot) = stalest else { break };
            taken[slot] = true;
            out.push((slot, open[i].position_m));
        }
        out
    }

    fn robot_confidence(&self, slot: usize, at_ns: i64) -> f64 {
        self.robots[slot].confidence(self.decay_per_s, at_ns)
    }

    /// The estimates at `at_ns`, as the observation reads them.
    pub fn at(&self, at_ns: i64) -> WorldModel {
        let estimate = |t: &Track| Estimate::reported(t.position_m, t.confidence(self.decay_per_s, at_ns));
        let mut model = WorldModel {
            ball: estimate(&self.ball),
            ..WorldModel::default()
        };
        for (slot, track) in model.robots.iter_mut().zip(&self.robots) {
            *slot = estimate(track);
        }
        model
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: i64 = 1_000_000_000;

    fn robot(x: f64, y: f64, slot: Option<usize>) -> RobotDetection {
        RobotDetection {
            position_m: Vector2::new(x, y),
            slot,
        }
    }

    #[test]
    fn confidence_decays_linearly_in_time_like_the_simulation() {
        let mut wm = DetectionWorldModel::new(0.1, 1.0);
        assert_eq!(wm.at(0).ball.confidence, 0.0, "never seen");
        wm.update(10 * S, &FrameDetections { ball: Some(Vector2::new(3.0, 2.0)), robots: vec![] });
        assert_eq!(wm.at(10 * S).ball.confidence, 1.0);
        let mut sim = Estimate::default();
        sim.update(0.1 * 0.1, Some(Vector2::new(3.0, 2.0)));
        for step in 1..=110_i64 {
            sim.update(0.1 * 0.1, None);
            let ours = wm.at(10 * S + step * S / 10).ball.confidence;
            assert!((ours - sim.confidence).abs() < 1e-12, "step {step}: {ours} vs {}", sim.confidence);
        }
        wm.update(30 * S, &FrameDetections { ball: Some(Vector2::new(9.5, -1.0)), robots: vec![] });
        assert_eq!(wm.at(30 * S).ball.position_m, Vector2::new(9.0, 0.0), "clipped onto the field");
    }

    #[test]
    fn robots_keep_their_slots_by_identity_then_by_position() {
        let mut wm = DetectionWorldModel::new(0.1, 1.0);
        wm.update(S, &FrameDetections { ball: None, robots: vec![robot(1.0, 1.0, Some(2)), robot(5.0, 5.0, None)] });
        let m = wm.at(S);
        assert_eq!(m.robots[2].position_m, Vector2::new(1.0, 1.0));
        assert_eq!(m.robots[0].position_m, Vector2::new(5.0, 5.0), "a new robot takes the stalest free slot");
        // The unidentified robot moved 0.3 m: it stays in slot 0; a far one takes slot 1.
        wm.update(2 * S, &FrameDetections { ball: None, robots: vec![robot(8.0, 1.0, None), robot(5.3, 5.0, None)] });
        let m = wm.at(2 * S);
        assert_eq!(m.robots[0].position_m, Vector2::new(5.3, 5.0));
        assert_eq!(m.robots[1].position_m, Vector2::new(8.0, 1.0));
        assert!((m.robots[2].confidence - 0.9).abs() < 1e-12);
        // Four detections for three slots: one is left out, none is lost twice.
        let four = (0..4).map(|i| robot(f64::from(i), 3.0, None)).collect();
        wm.update(3 * S, &FrameDetections { ball: None, robots: four });
        assert!(wm.at(3 * S).robots.iter().all(|e| e.confidence == 1.0));
    }
}
