//! One robot of a game scene: kick-off position, walking and turning (facing where it walks,
//! at most the turning rate), falling, and the striker's and supporter's behaviour.

use nalgebra::Vector2;

use super::{attacked_goal_m, GameSceneConfig, Pose2};
use crate::field::{clip_to_field, FIELD_LENGTH_M, FIELD_WIDTH_M};
use crate::rng::{chance, normal, uniform, SimRng};

/// The largest turn of one step, with its sine and cosine (computed once per episode, so a
/// step turns without trigonometry beyond one `atan2`, and without that when the turn is
/// certainly larger than one step).
#[derive(Clone, Copy, Debug)]
pub(super) struct TurnStep {
    rad: f64,
    sin: f64,
    cos: f64,
    /// `tan(rad)` enlarged by 1e-9 (relative), far beyond the rounding of `atan2` and of the
    /// test's product; infinite when `rad` is 1.5 or more (no shortcut then).
    beyond_tan: f64,
}

impl TurnStep {
    /// The turn of one `dt_s` step at `cfg.max_turn_rate_rad_s`.
    pub(super) fn new(cfg: &GameSceneConfig, dt_s: f64) -> Self {
        let rad = cfg.max_turn_rate_rad_s * dt_s;
        let (sin, cos) = rad.sin_cos();
        let beyond_tan = if rad < 1.5 {
            rad.tan() * (1.0 + 1e-9)
        } else {
            f64::INFINITY
        };
        Self {
            rad,
            sin,
            cos,
            beyond_tan,
        }
    }

    /// Whether the angle `atan2(cross, dot)` between a heading and a direction (`cross` and
    /// `dot` their cross and dot products) certainly exceeds `rad` in magnitude: beyond
    /// `atan(beyond_tan)` in front, or at least a right angle behind (while `rad < 1.5`).
    fn certainly_beyond(&self, cross: f64, dot: f64) -> bool {
        if dot > 0.0 {
            cross.abs() > dot * self.beyond_tan
        } else {
            self.beyond_tan.is_finite()
        }
    }
}

/// The state of one robot.
#[derive(Clone, Debug)]
pub(super) struct Player {
    /// The true pose.
    pub(super) pose: Pose2,
    /// The unit vector of `pose.yaw_rad`, kept with it.
    heading: Vector2<f64>,
    /// Walking speed, m/s (the configured speed times this robot's factor).
    speed_m_s: f64,
    /// Steps the robot still lies on the ground (0: standing).
    fallen_steps: u32,
    /// Steps a striker at the ball still waits before it kicks (`None`: not waiting).
    wait_steps: Option<u32>,
}

/// Whole steps in `duration_s` (at least 1 for a positive duration).
fn steps_of(duration_s: f64, dt_s: f64) -> u32 {
    (duration_s / dt_s).round().max(1.0) as u32
}

impl Player {
    /// A robot of `team` somewhere in its own half, facing the goal it attacks. Draws x, y and
    /// the speed factor.
    pub(super) fn kick_off(cfg: &GameSceneConfig, team: usize, rng: &mut SimRng) -> Self {
        let margin = cfg.start_margin_m;
        let half = FIELD_LENGTH_M / 2.0;
        let (x_lo, x_hi) = if team == 0 { (margin, half - margin) } else { (half + margin, FIELD_LENGTH_M - margin) };
        let x_m = uniform(rng, x_lo, x_hi);
        let y_m = uniform(rng, margin, FIELD_WIDTH_M - margin);
        let factor = uniform(rng, cfg.walk_speed_factor_min, cfg.walk_speed_factor_max);
        let goal = attacked_goal_m(team);
        let forward = if goal.x > x_m { 1.0 } else { -1.0 };
        Self {
            pose: Pose2 {
                position_m: Vector2::new(x_m, y_m),
                yaw_rad: if forward > 0.0 { 0.0 } else { std::f64::consts::PI },
            },
            heading: Vector2::new(forward, 0.0),
            speed_m_s: cfg.walk_speed_m_s * factor,
            fallen_steps: 0,
            wait_steps: None,
        }
    }

    /// Whether the robot lies on the ground.
    pub(super) fn is_fallen(&self) -> bool {
        self.fallen_steps > 0
    }

    /// A fallen robot lies one step longer; a standing one falls with the configured
    /// probability (then for a uniform duration). Draws the Bernoulli when standing and the
    /// duration on a fall.
    pub(super) fn maybe_fall(&mut self, cfg: &GameSceneConfig, dt_s: f64, rng: &mut SimRng) {
        if self.is_fallen() {
            self.fallen_steps -= 1;
        } else if chance(rng, cfg.fall_probability) {
            self.fallen_steps = steps_of(uniform(rng, cfg.fall_min_s, cfg.fall_max_s), dt_s);
            self.wait_steps = None;
        }
    }

    /// Turns towards the direction of `towards` (non-zero) by at most one [`TurnStep`].
    fn turn_towards(&mut self, turn: &TurnStep, towards: Vector2<f64>) {
        let h = self.heading;
        let (cross, dot) = (h.x * towards.y - h.y * towards.x, h.dot(&towards));
        let error_rad = (!turn.certainly_beyond(cross, dot)).then(|| cross.atan2(dot));
        match error_rad {
            Some(error_rad) if error_rad.abs() <= turn.rad => {
                self.heading = towards.normalize();
                self.pose.yaw_rad += error_rad;
            }
            _ => {
                // `atan2(cross, dot)` has the sign of `cross` (zeros included): a turn certainly
                // beyond one step needs no more.
                let side = error_rad.unwrap_or(cross);
                let sin = turn.sin.copysign(side);
                let rotated = Vector2::new(h.x * turn.cos - h.y * sin, h.x * sin + h.y * turn.cos);
                self.heading = rotated.normalize();
                self.pose.yaw_rad += turn.rad.copysign(side);
            }
        }
    }

    /// Walks one step towards `target_m`: turns towards it, then moves along its heading at
    /// the walking speed scaled by how well it faces the target (not backwards, never past the
    /// target), staying on the field.
    fn walk_to(&mut self, turn: &TurnStep, dt_s: f64, target_m: Vector2<f64>) {
        let to_target = target_m - self.pose.position_m;
        let distance_m = to_target.norm();
        if distance_m < 1e-9 {
            return;
        }
        self.turn_towards(turn, to_target);
        let facing = self.heading.dot(&to_target) / distance_m;
        let step_m = (self.speed_m_s * dt_s * facing.max(0.0)).min(distance_m);
        self.pose.position_m = clip_to_field(self.pose.position_m + self.heading * step_m);
    }

    /// The striker of its team: walks to the ball; within reach of a ball in play it waits
    /// (drawing the wait on arrival), facing the ball, and when the wait is over kicks towards
    /// `goal_m`: returns the ball's new velocity (draws the direction normal and the speed).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn strike(
        &mut self,
        cfg: &GameSceneConfig,
        turn: &TurnStep,
        dt_s: f64,
        ball_m: Vector2<f64>,
        ball_in_play: bool,
        goal_m: Vector2<f64>,
        rng: &mut SimRng,
    ) -> Option<Vector2<f64>> {
        if self.is_fallen() {
            return None;
        }
        let to_ball = ball_m - self.pose.position_m;
        if !ball_in_play || to_ball.norm() > cfg.kick_reach_m {
            self.wait_steps = None;
            self.walk_to(turn, dt_s, ball_m);
            return None;
        }
        if to_ball.norm_squared() > 0.0 {
            self.turn_towards(turn, to_ball);
        }
        let wait = self
            .wait_steps
            .get_or_insert_with(|| steps_of(uniform(rng, cfg.kick_wait_min_s, cfg.kick_wait_max_s), dt_s));
        *wait -= 1;
        if *wait > 0 {
            return None;
        }
        self.wait_steps = None;
        let to_goal = goal_m - ball_m;
        let direction_rad = to_goal.y.atan2(to_goal.x) + normal(rng) * cfg.kick_direction_sigma_deg.to_radians();
        let speed_m_s = uniform(rng, cfg.kick_speed_min_m_s, cfg.kick_speed_max_m_s);
        Some(Vector2::new(direction_rad.cos(), direction_rad.sin()) * speed_m_s)
    }

    /// The supporter of `team`: walks to the point `support_behind_m` behind the ball towards
    /// its own goal, offset `support_side_m` towards the side of the field it is on; there, it
    /// faces the ball.
    pub(super) fn support(&mut self, cfg: &GameSceneConfig, turn: &TurnStep, dt_s: f64, ball_m: Vector2<f64>, team: usize) {
        if self.is_fallen() {
            return;
        }
        self.wait_steps = None;
        let towards_own_goal = if team == 0 { -1.0 } else { 1.0 };
        let side = if self.pose.position_m.y >= FIELD_WIDTH_M / 2.0 { 1.0 } else { -1.0 };
        let point_m = clip_to_field(ball_m + Vector2::new(towards_own_goal * cfg.support_behind_m, side * cfg.support_side_m));
        let to_ball = ball_m - self.pose.position_m;
        if (point_m - self.pose.position_m).norm() > cfg.support_arrive_m {
            self.walk_to(turn, dt_s, point_m);
        } else if to_ball.norm_squared() > 0.0 {
            self.turn_towards(turn, to_ball);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::episode_rng;

    const DT_S: f64 = 0.1;

    fn turn() -> TurnStep {
        TurnStep::new(&GameSceneConfig::spec(), DT_S)
    }

    /// `angle_rad` wrapped into [-pi, pi).
    fn wrap(angle_rad: f64) -> f64 {
        (angle_rad + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
    }

    fn player_at(x_m: f64, y_m: f64, yaw_rad: f64) -> Player {
        Player {
            pose: Pose2 { position_m: Vector2::new(x_m, y_m), yaw_rad },
            heading: Vector2::new(yaw_rad.cos(), yaw_rad.sin()),
            speed_m_s: 0.25,
            fallen_steps: 0,
            wait_steps: None,
        }
    }

    #[test]
    fn a_turn_certainly_beyond_one_step_is_beyond_it_by_atan2_too() {
        let turn = turn();
        let mut rng = episode_rng(1, 2, 3);
        let mut beyond = 0;
        for _ in 0..1_000_000 {
            let angle_rad = uniform(&mut rng, -3.2, 3.2) * uniform(&mut rng, 0.0, 1.0).powi(4);
            let (cross, dot) = (angle_rad.sin() * 2.5, angle_rad.cos() * 2.5);
            if turn.certainly_beyond(cross, dot) {
                beyond += 1;
                assert!(cross.atan2(dot).abs() > turn.rad, "{cross} {dot}");
            }
        }
        assert!(beyond > 100_000, "the shortcut is taken: {beyond}");
    }

    #[test]
    fn walking_turns_at_most_the_rate_and_faces_where_it_walks() {
        let mut p = player_at(2.0, 3.0, std::f64::consts::PI);
        p.walk_to(&turn(), DT_S, Vector2::new(5.0, 3.0));
        assert!(((p.pose.yaw_rad - std::f64::consts::PI).abs() - 0.06).abs() < 1e-12, "turns 0.06 rad per step");
        assert_eq!(p.pose.position_m, Vector2::new(2.0, 3.0), "does not walk backwards");
        let far = Vector2::new(8.5, 3.0);
        for _ in 0..100 {
            p.walk_to(&turn(), DT_S, far);
        }
        let to_far = far - p.pose.position_m;
        assert!(wrap(p.pose.yaw_rad - to_far.y.atan2(to_far.x)).abs() < 1e-6, "faces the target");
        assert!(p.pose.position_m.x > 3.0, "and walks towards it: {}", p.pose.position_m);
        let mut straight = player_at(2.0, 3.0, 0.0);
        straight.walk_to(&turn(), DT_S, Vector2::new(5.0, 3.0));
        assert!((straight.pose.position_m.x - 2.025).abs() < 1e-12, "0.25 m/s");
    }

    #[test]
    fn a_striker_waits_then_kicks_towards_the_goal() {
        let cfg = GameSceneConfig { kick_direction_sigma_deg: 0.0, ..GameSceneConfig::spec() };
        let mut rng = episode_rng(0, 0, 0);
        let mut p = player_at(4.4, 3.0, 0.0);
        let ball = Vector2::new(4.5, 3.0);
        let goal = Vector2::new(9.0, 3.0);
        let steps = (1..=40).find(|_| p.strike(&cfg, &turn(), DT_S, ball, true, goal, &mut rng).is_some());
        let steps = steps.expect("kicks within 3 s");
        assert!((10..=30).contains(&steps), "waits 1 to 3 s: {steps} steps");
        let mut p = player_at(4.4, 3.0, 0.0);
        let kick = (0..40).find_map(|_| p.strike(&cfg, &turn(), DT_S, ball, true, goal, &mut rng)).unwrap();
        assert!(kick.y.abs() < 1e-12 && (1.5..=3.5).contains(&kick.x), "{kick}");
        assert_eq!(p.strike(&cfg, &turn(), DT_S, ball, false, goal, &mut rng), None, "no kick out of play");
    }

    #[test]
    fn a_supporter_stands_behind_the_ball_on_its_side() {
        let cfg = GameSceneConfig::spec();
        let mut p = player_at(1.0, 5.0, 0.0);
        for _ in 0..600 {
            p.support(&cfg, &turn(), DT_S, Vector2::new(5.0, 3.0), 0);
        }
        assert!((p.pose.position_m - Vector2::new(3.5, 4.0)).norm() <= cfg.support_arrive_m + 1e-9);
        let to_ball = Vector2::new(5.0, 3.0) - p.pose.position_m;
        assert!(wrap(p.pose.yaw_rad - to_ball.y.atan2(to_ball.x)).abs() < 1e-6, "faces the ball");
    }
}
