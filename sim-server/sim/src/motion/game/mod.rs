//! Game scenes (SPEC section 12.2), the motion source `game`: two teams of two play on the
//! 9 m x 6 m field, so the robots gather around the ball and the ball goes where kicks send it.
//!
//! Robots 0 (the agent) and 1 attack the goal at x = 9, robots 2 and 3 the goal at x = 0. Per
//! team the standing robot nearest the ball is the striker: it walks to the ball, waits, and
//! kicks towards the opponent goal centre; the other walks to a support point behind the ball
//! and faces the ball when there. Robots fall now and then and lie still; a ball over a line is
//! out of play for a while and put back as SPEC 12.2 says. Every parameter is in
//! [`GameSceneConfig`].
//!
//! # Layout
//! - `player`: one robot's walking, turning, falling and kick timing.
//! - `ball`: the rolling ball and the out-of-play rules.
//!
//! # Draw order (from the episode's stream)
//! - [`GameScene::new`]: for each robot `0..NUM_ROBOTS`: x, y, speed factor.
//! - [`GameScene::step`]: for each robot in index order: if standing, the fall Bernoulli and on
//!   a fall its duration; then per robot in index order, a striker that reaches the ball draws
//!   its wait, and one whose wait ends draws the kick's direction normal and speed.

mod ball;
mod player;
#[cfg(test)]
mod tests;

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use super::Pose2;
use crate::field::{FIELD_LENGTH_M, FIELD_WIDTH_M, NUM_ROBOTS};
use crate::rng::SimRng;
use crate::validate::{non_negative, positive, probability, require, Invalid};
use ball::GameBall;
use player::{Player, TurnStep};

/// Parameters of the game scenes (SPEC section 12.2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GameSceneConfig {
    /// Walking speed, m/s, scaled per robot by a factor drawn once per episode. Default 0.25.
    pub walk_speed_m_s: f64,
    /// Lower bound of the uniform per-robot speed factor. Default 0.8.
    pub walk_speed_factor_min: f64,
    /// Upper bound of the uniform per-robot speed factor. Default 1.2.
    pub walk_speed_factor_max: f64,
    /// Largest turning rate, rad/s. Default 0.6.
    pub max_turn_rate_rad_s: f64,
    /// Distance to the ball from which a striker waits to kick, m. Default 0.15.
    pub kick_reach_m: f64,
    /// Lower bound of the uniform wait before a kick, s. Default 1.
    pub kick_wait_min_s: f64,
    /// Upper bound of the uniform wait before a kick, s. Default 3.
    pub kick_wait_max_s: f64,
    /// Standard deviation of the kick direction about the goal centre, degrees. Default 15.
    pub kick_direction_sigma_deg: f64,
    /// Lower bound of the uniform kick speed, m/s. Default 1.5.
    pub kick_speed_min_m_s: f64,
    /// Upper bound of the uniform kick speed, m/s. Default 3.5.
    pub kick_speed_max_m_s: f64,
    /// Rolling deceleration of the ball, m/s^2. Default 0.6.
    pub ball_deceleration_m_s2: f64,
    /// Distance of a supporter's point behind the ball towards its own goal, m. Default 1.5.
    pub support_behind_m: f64,
    /// Sideways offset of a supporter's point towards its side of the field, m. Default 1.
    pub support_side_m: f64,
    /// Distance from its point at which a supporter stops and faces the ball, m. Default 0.2.
    pub support_arrive_m: f64,
    /// Probability per step that a standing robot falls. Default 0.002.
    pub fall_probability: f64,
    /// Lower bound of the uniform time a fallen robot lies still, s. Default 5.
    pub fall_min_s: f64,
    /// Upper bound of the uniform time a fallen robot lies still, s. Default 10.
    pub fall_max_s: f64,
    /// Time a ball over a line stays out of play before it is put back, s. Default 3.
    pub out_of_play_s: f64,
    /// How far inside the line an out ball is put back, m. Default 1.
    pub put_back_inside_m: f64,
    /// Width of the goal mouth, centred on the goal line, m. Default 2.6 (RoboCup KidSize).
    pub goal_width_m: f64,
    /// Margin from the field edge and the centre line of the initial robot positions, m.
    /// Default 0.5.
    pub start_margin_m: f64,
}

impl GameSceneConfig {
    /// SPEC section 12.2: KidSize walking (0.25 m/s, 0.6 rad/s), a wait of 1 to 3 s before each
    /// kick, kicks of 1.5 to 3.5 m/s that roll 2 to 10 m, falls about every 50 s per robot.
    pub fn spec() -> Self {
        Self {
            walk_speed_m_s: 0.25,
            walk_speed_factor_min: 0.8,
            walk_speed_factor_max: 1.2,
            max_turn_rate_rad_s: 0.6,
            kick_reach_m: 0.15,
            kick_wait_min_s: 1.0,
            kick_wait_max_s: 3.0,
            kick_direction_sigma_deg: 15.0,
            kick_speed_min_m_s: 1.5,
            kick_speed_max_m_s: 3.5,
            ball_deceleration_m_s2: 0.6,
            support_behind_m: 1.5,
            support_side_m: 1.0,
            support_arrive_m: 0.2,
            fall_probability: 0.002,
            fall_min_s: 5.0,
            fall_max_s: 10.0,
            out_of_play_s: 3.0,
            put_back_inside_m: 1.0,
            goal_width_m: 2.6,
            start_margin_m: 0.5,
        }
    }

    /// Checks every parameter's range; on error returns the key (e.g. `kick_speed_max_m_s`)
    /// and what is wrong.
    pub fn validate(&self) -> Result<(), Invalid> {
        positive("walk_speed_m_s", self.walk_speed_m_s)?;
        positive("walk_speed_factor_min", self.walk_speed_factor_min)?;
        ordered("walk_speed_factor_min", self.walk_speed_factor_min, "walk_speed_factor_max", self.walk_speed_factor_max)?;
        positive("max_turn_rate_rad_s", self.max_turn_rate_rad_s)?;
        positive("kick_reach_m", self.kick_reach_m)?;
        non_negative("kick_wait_min_s", self.kick_wait_min_s)?;
        ordered("kick_wait_min_s", self.kick_wait_min_s, "kick_wait_max_s", self.kick_wait_max_s)?;
        non_negative("kick_direction_sigma_deg", self.kick_direction_sigma_deg)?;
        non_negative("kick_speed_min_m_s", self.kick_speed_min_m_s)?;
        ordered("kick_speed_min_m_s", self.kick_speed_min_m_s, "kick_speed_max_m_s", self.kick_speed_max_m_s)?;
        positive("ball_deceleration_m_s2", self.ball_deceleration_m_s2)?;
        non_negative("support_behind_m", self.support_behind_m)?;
        non_negative("support_side_m", self.support_side_m)?;
        positive("support_arrive_m", self.support_arrive_m)?;
        probability("fall_probability", self.fall_probability)?;
        non_negative("fall_min_s", self.fall_min_s)?;
        ordered("fall_min_s", self.fall_min_s, "fall_max_s", self.fall_max_s)?;
        non_negative("out_of_play_s", self.out_of_play_s)?;
        let inside_ok = (0.0..=FIELD_WIDTH_M / 2.0).contains(&self.put_back_inside_m);
        require(inside_ok, "put_back_inside_m", "must be in [0, 3] m")?;
        let goal_ok = self.goal_width_m > 0.0 && self.goal_width_m <= FIELD_WIDTH_M;
        require(goal_ok, "goal_width_m", "must be in (0, 6] m")?;
        let margin_ok = (0.0..FIELD_WIDTH_M / 4.0).contains(&self.start_margin_m);
        require(margin_ok, "start_margin_m", "must be in [0, 1.5) m")
    }
}

/// `lo <= hi`, both finite, else an error naming `hi_key`.
fn ordered(lo_key: &str, lo: f64, hi_key: &str, hi: f64) -> Result<(), Invalid> {
    require(lo.is_finite() && hi.is_finite() && lo <= hi, hi_key, &format!("must be finite and at least {lo_key}"))
}

impl Default for GameSceneConfig {
    fn default() -> Self {
        Self::spec()
    }
}

/// The goal centre a team attacks.
fn attacked_goal_m(team: usize) -> Vector2<f64> {
    Vector2::new(if team == 0 { FIELD_LENGTH_M } else { 0.0 }, FIELD_WIDTH_M / 2.0)
}

/// The team of robot `robot`: 0 (robots 0 and 1, attacking x = 9) or 1.
fn team_of(robot: usize) -> usize {
    robot / 2
}

/// A kick, for the statistics of a game.
#[cfg(test)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Kick {
    /// The kicking robot.
    pub robot: usize,
    /// Where the ball was kicked from, m.
    pub from_m: Vector2<f64>,
    /// The ball's velocity after the kick, m/s.
    pub velocity_m_s: Vector2<f64>,
}

/// One game scene.
#[derive(Clone, Debug)]
pub(crate) struct GameScene {
    ball: GameBall,
    players: [Player; NUM_ROBOTS],
    /// The largest turn of one step.
    turn: TurnStep,
    /// The kick of the last step, if any (kept for the tests' statistics).
    #[cfg(test)]
    last_kick: Option<Kick>,
}

impl GameScene {
    /// Kick-off: each team in its own half, facing the goal it attacks, the ball at rest on
    /// the centre spot; steps will be `dt_s` seconds.
    pub(crate) fn new(cfg: &GameSceneConfig, dt_s: f64, rng: &mut SimRng) -> Self {
        let players = std::array::from_fn(|robot| Player::kick_off(cfg, team_of(robot), rng));
        Self {
            ball: GameBall::at_centre(),
            players,
            turn: TurnStep::new(cfg, dt_s),
            #[cfg(test)]
            last_kick: None,
        }
    }

    /// One step of `dt_s` seconds (the `dt_s` of [`GameScene::new`]); returns the ball position
    /// and the robot poses.
    pub(crate) fn step(&mut self, cfg: &GameSceneConfig, dt_s: f64, rng: &mut SimRng) -> (Vector2<f64>, [Pose2; NUM_ROBOTS]) {
        for player in &mut self.players {
            player.maybe_fall(cfg, dt_s, rng);
        }
        let ball_m = self.ball.position_m();
        let strikers = [0, 1].map(|team| self.striker(team, ball_m));
        #[cfg(test)]
        {
            self.last_kick = None;
        }
        for (robot, player) in self.players.iter_mut().enumerate() {
            let team = team_of(robot);
            if strikers[team] == Some(robot) {
                let goal_m = attacked_goal_m(team);
                if let Some(velocity_m_s) = player.strike(cfg, &self.turn, dt_s, ball_m, self.ball.in_play(), goal_m, rng) {
                    self.ball.kick(velocity_m_s);
                    #[cfg(test)]
                    {
                        self.last_kick = Some(Kick { robot, from_m: ball_m, velocity_m_s });
                    }
                }
            } else {
                player.support(cfg, &self.turn, dt_s, ball_m, team);
            }
        }
        self.ball.step(cfg, dt_s);
        self.current()
    }

    /// The standing robot of `team` nearest the ball (the lower index on a tie), if any.
    fn striker(&self, team: usize, ball_m: Vector2<f64>) -> Option<usize> {
        (2 * team..2 * team + 2)
            .filter(|&robot| !self.players[robot].is_fallen())
            .min_by(|&a, &b| {
                let d = |r: usize| (self.players[r].pose.position_m - ball_m).norm_squared();
                d(a).total_cmp(&d(b))
            })
    }

    /// The current ball position and robot poses.
    pub(crate) fn current(&self) -> (Vector2<f64>, [Pose2; NUM_ROBOTS]) {
        (self.ball.position_m(), self.players.each_ref().map(|p| p.pose))
    }

    /// The kick of the last step, if any.
    #[cfg(test)]
    pub(crate) fn last_kick(&self) -> Option<Kick> {
        self.last_kick
    }

    /// Whether the ball is in play (not waiting to be put back).
    #[cfg(test)]
    pub(crate) fn ball_in_play(&self) -> bool {
        self.ball.in_play()
    }
}
