//! Where every object's true pose comes from, episode by episode (SPEC sections 2 and 3):
//! procedural generators by default, or replays of recorded Webots games. The poses are
//! noise-free; the environment adds observation noise itself.
//!
//! # Draw order
//! Every draw comes from the episode's [`SimRng`], in this fixed order, so the same stream
//! gives the same episode bit for bit.
//! - Generators, [`EpisodeMotion::new`]: ball x, y; then for each robot `0..NUM_ROBOTS`:
//!   x, y, yaw.
//! - Generators, [`EpisodeMotion::step`]: the ball (the kick Bernoulli only while
//!   |v| <= `kick_max_speed_m_s`, then n1, n2 on a kick); then for each robot `0..NUM_ROBOTS`:
//!   walk Bernoulli, n1, n2 on a walk, stop Bernoulli, turn Bernoulli, n on a turn, stop
//!   Bernoulli.
//! - Game scenes (`source = "game"`): see `game/mod.rs`.
//! - Replay, [`EpisodeMotion::new`]: the log index, the `NUM_ROBOTS` robot picks, the window
//!   start (see `replay.rs`); [`EpisodeMotion::step`] draws nothing.

mod ball;
mod game;
mod game_log;
mod heading;
mod push_back;
mod replay;
mod robot;
#[cfg(test)]
mod test_logs;

pub use ball::BallGeneratorConfig;
pub use game::GameSceneConfig;
pub use game_log::{GameLog, GameLogError, GameLogErrorKind};
pub use heading::HeadingTurnConfig;
pub use robot::RobotWalkConfig;

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::sync::Arc;

use crate::field::{FIELD_WIDTH_M, NUM_ROBOTS};
use crate::rng::SimRng;
use crate::validate::{non_negative, probability, require, Invalid};
use ball::BallGenerator;
use game::GameScene;
use heading::HeadingTurn;
use replay::Replay;
use robot::RobotWalk;

/// What moves the objects when no game log is replayed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MotionSource {
    /// Independent random walks for the ball and every robot (SPEC section 2, the thesis).
    #[default]
    Generators,
    /// Game scenes: two teams playing the ball (SPEC section 12.2, the `game` profile).
    Game,
}

/// Where the episode's motion comes from, and the generators' parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotionConfig {
    /// Webots web logs to replay, as base paths (`<name>` for `<name>.x3d` + `<name>.json`);
    /// empty = `source`. Default empty.
    pub game_logs: Vec<PathBuf>,
    /// The motion source without game logs. Default `generators` (the `game` profile: `game`).
    pub source: MotionSource,
    /// The game scenes of `source = "game"`. Default [`GameSceneConfig::spec`].
    pub game: GameSceneConfig,
    /// The ball generator. Default [`BallGeneratorConfig::thesis`].
    pub ball: BallGeneratorConfig,
    /// The robot position generator. Default [`RobotWalkConfig::thesis`].
    pub robot: RobotWalkConfig,
    /// The robot heading generator. Default [`HeadingTurnConfig::thesis`].
    pub heading: HeadingTurnConfig,
}

impl MotionConfig {
    /// The thesis' generators; no recorded games, since none can be downloaded here.
    pub fn thesis() -> Self {
        Self {
            game_logs: Vec::new(),
            source: MotionSource::Generators,
            game: GameSceneConfig::spec(),
            ball: BallGeneratorConfig::thesis(),
            robot: RobotWalkConfig::thesis(),
            heading: HeadingTurnConfig::thesis(),
        }
    }

    /// Checks every parameter's range. On error returns the key path (e.g.
    /// `ball.kick_probability`) and what is wrong. Log files are checked when loaded.
    pub fn validate(&self) -> Result<(), Invalid> {
        let (b, r, h) = (&self.ball, &self.robot, &self.heading);
        probability("ball.kick_probability", b.kick_probability)?;
        non_negative("ball.kick_speed_sigma_m_s", b.kick_speed_sigma_m_s)?;
        non_negative("ball.kick_max_speed_m_s", b.kick_max_speed_m_s)?;
        require(
            (0.0..=1.0).contains(&b.friction),
            "ball.friction",
            "must be in [0, 1]",
        )?;
        non_negative("ball.push_back_speed_m_s", b.push_back_speed_m_s)?;
        probability("robot.walk_probability", r.walk_probability)?;
        non_negative("robot.walk_speed_sigma_m_s", r.walk_speed_sigma_m_s)?;
        probability("robot.stop_probability", r.stop_probability)?;
        let finite_velocity = r.initial_velocity_m_s.iter().all(|v| v.is_finite());
        require(finite_velocity, "robot.initial_velocity_m_s", "must be finite")?;
        let y_ok = (0.0..=FIELD_WIDTH_M).contains(&r.initial_y_min_m);
        require(
            y_ok,
            "robot.initial_y_min_m",
            "must be in [0, 6] m (the field width)",
        )?;
        non_negative("robot.push_back_speed_m_s", r.push_back_speed_m_s)?;
        probability("heading.turn_probability", h.turn_probability)?;
        non_negative("heading.yaw_rate_sigma_rad_s", h.yaw_rate_sigma_rad_s)?;
        probability("heading.stop_probability", h.stop_probability)?;
        self.game
            .validate()
            .map_err(|(key, problem)| (format!("game.{key}"), problem))
    }

    /// Loads every configured game log for a time step of `dt_s` seconds, to share (via
    /// [`Arc`]) between the environments that pass them to [`EpisodeMotion::new`].
    pub fn load_game_logs(&self, dt_s: f64) -> Result<Vec<Arc<GameLog>>, GameLogError> {
        self.game_logs
            .iter()
            .map(|base| GameLog::load(base, dt_s).map(Arc::new))
            .collect()
    }
}

impl Default for MotionConfig {
    fn default() -> Self {
        Self::thesis()
    }
}

/// A ground pose in the field frame (corner origin, see `field.rs`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose2 {
    /// Position on the ground, m.
    pub position_m: Vector2<f64>,
    /// Heading, rad, counter-clockwise from +x; continuous, not reduced to a range.
    pub yaw_rad: f64,
}

/// The motion of one episode: a ball source and NUM_ROBOTS robot sources (index 0 is the agent).
#[derive(Clone, Debug)]
pub struct EpisodeMotion {
    sources: Sources,
}

#[derive(Clone, Debug)]
enum Sources {
    Generators(Box<Generators>),
    Game(Box<GameScene>),
    Replay(Replay),
}

#[derive(Clone, Debug)]
struct Generators {
    ball: BallGenerator,
    robots: [(RobotWalk, HeadingTurn); NUM_ROBOTS],
}

impl EpisodeMotion {
    /// Draws a fresh episode: the generators' initial states when `logs` is empty, else a
    /// random log, a random window of `episode_steps` steps inside its common span and a random
    /// choice of NUM_ROBOTS distinct robots. `logs` are the loaded `cfg.game_logs`
    /// ([`MotionConfig::load_game_logs`]). Fails when the drawn log is shorter than the
    /// episode or was loaded for another `dt_s`.
    pub fn new(
        cfg: &MotionConfig,
        logs: &[Arc<GameLog>],
        episode_steps: u32,
        dt_s: f64,
        rng: &mut SimRng,
    ) -> Result<Self, GameLogError> {
        debug_assert_eq!(
            logs.is_empty(),
            cfg.game_logs.is_empty(),
            "pass the loaded cfg.game_logs"
        );
        let sources = if logs.is_empty() {
            match cfg.source {
                MotionSource::Generators => Sources::Generators(Box::new(Generators::new(cfg, rng))),
                MotionSource::Game => Sources::Game(Box::new(GameScene::new(&cfg.game, dt_s, rng))),
            }
        } else {
            Sources::Replay(Replay::new(logs, episode_steps, dt_s, rng)?)
        };
        Ok(Self { sources })
    }

    /// Advances every source one step and returns the true ball position and robot poses.
    /// Does not allocate.
    pub fn step(
        &mut self,
        cfg: &MotionConfig,
        dt_s: f64,
        rng: &mut SimRng,
    ) -> (Vector2<f64>, [Pose2; NUM_ROBOTS]) {
        match &mut self.sources {
            Sources::Generators(generators) => generators.step(cfg, dt_s, rng),
            Sources::Game(scene) => scene.step(&cfg.game, dt_s, rng),
            Sources::Replay(replay) => replay.step(),
        }
    }

    /// The current true poses without stepping (right after `new`: the initial state).
    pub fn current(&self) -> (Vector2<f64>, [Pose2; NUM_ROBOTS]) {
        match &self.sources {
            Sources::Generators(generators) => generators.current(),
            Sources::Game(scene) => scene.current(),
            Sources::Replay(replay) => replay.current(),
        }
    }
}

impl Generators {
    fn new(cfg: &MotionConfig, rng: &mut SimRng) -> Self {
        let ball = BallGenerator::new(rng);
        let robots: Vec<_> = (0..NUM_ROBOTS)
            .map(|_| (RobotWalk::new(&cfg.robot, rng), HeadingTurn::new(rng)))
            .collect();
        let robots = robots
            .try_into()
            .unwrap_or_else(|_| unreachable!("NUM_ROBOTS robots were made"));
        Self { ball, robots }
    }

    fn step(
        &mut self,
        cfg: &MotionConfig,
        dt_s: f64,
        rng: &mut SimRng,
    ) -> (Vector2<f64>, [Pose2; NUM_ROBOTS]) {
        let ball_m = self.ball.step(&cfg.ball, dt_s, rng);
        let mut poses = [Pose2 {
            position_m: Vector2::zeros(),
            yaw_rad: 0.0,
        }; NUM_ROBOTS];
        for (pose, (walk, heading)) in poses.iter_mut().zip(&mut self.robots) {
            *pose = Pose2 {
                position_m: walk.step(&cfg.robot, dt_s, rng),
                yaw_rad: heading.step(&cfg.heading, dt_s, rng),
            };
        }
        (ball_m, poses)
    }

    fn current(&self) -> (Vector2<f64>, [Pose2; NUM_ROBOTS]) {
        let pose = |(walk, heading): &(RobotWalk, HeadingTurn)| Pose2 {
            position_m: walk.position_m(),
            yaw_rad: heading.yaw_rad(),
        };
        (self.ball.position_m(), self.robots.each_ref().map(pose))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::is_inside_field;
    use rand::SeedableRng;
    use std::path::Path;

    const DT_S: f64 = 0.1;

    fn generated(seed: u64) -> EpisodeMotion {
        EpisodeMotion::new(
            &MotionConfig::thesis(),
            &[],
            4000,
            DT_S,
            &mut SimRng::seed_from_u64(seed),
        )
        .unwrap()
    }

    fn run(seed: u64, steps: usize) -> Vec<(Vector2<f64>, [Pose2; NUM_ROBOTS])> {
        let cfg = MotionConfig::thesis();
        let mut rng = SimRng::seed_from_u64(seed);
        let mut motion = EpisodeMotion::new(&cfg, &[], 4000, DT_S, &mut rng).unwrap();
        let first = motion.current();
        std::iter::once(first)
            .chain((0..steps).map(|_| motion.step(&cfg, DT_S, &mut rng)))
            .collect()
    }

    #[test]
    fn the_same_stream_gives_the_same_episode_bit_for_bit() {
        assert_eq!(run(42, 4000), run(42, 4000));
        assert_ne!(run(42, 10), run(43, 10));
    }

    #[test]
    fn the_initial_state_is_on_the_field_and_current_follows_step() {
        let cfg = MotionConfig::thesis();
        let mut rng = SimRng::seed_from_u64(6);
        let mut motion = EpisodeMotion::new(&cfg, &[], 4000, DT_S, &mut rng).unwrap();
        let (ball_m, robots) = motion.current();
        assert!(is_inside_field(ball_m) && robots.iter().all(|r| is_inside_field(r.position_m)));
        assert_eq!(
            motion.current(),
            generated(6).current(),
            "current() does not draw"
        );
        let stepped = motion.step(&cfg, DT_S, &mut rng);
        assert_ne!(stepped.1, robots, "the initial walk velocity moves the robots");
        assert_eq!(motion.current(), stepped);
    }

    #[test]
    fn the_robots_are_independent() {
        let (_, robots) = generated(1).current();
        for (i, a) in robots.iter().enumerate() {
            assert!(robots[i + 1..]
                .iter()
                .all(|b| b.position_m != a.position_m && b.yaw_rad != a.yaw_rad));
        }
    }

    #[test]
    fn defaults_are_the_thesis_values_and_valid() {
        let cfg = MotionConfig::default();
        assert_eq!(cfg, MotionConfig::thesis());
        assert_eq!(cfg.validate(), Ok(()));
        assert!(cfg.game_logs.is_empty());
        assert_eq!(
            (
                cfg.ball.kick_probability,
                cfg.robot.walk_probability,
                cfg.heading.turn_probability
            ),
            (0.01, 0.1, 0.1)
        );
        assert_eq!(cfg.robot.initial_y_min_m, 0.0);
    }

    #[test]
    fn validate_names_the_offending_key() {
        let bad = |edit: fn(&mut MotionConfig)| {
            let mut cfg = MotionConfig::thesis();
            edit(&mut cfg);
            cfg.validate().unwrap_err().0
        };
        assert_eq!(bad(|c| c.ball.kick_probability = 1.5), "ball.kick_probability");
        assert_eq!(bad(|c| c.game.kick_wait_max_s = 0.5), "game.kick_wait_max_s");
        assert_eq!(bad(|c| c.ball.friction = -0.1), "ball.friction");
        assert_eq!(
            bad(|c| c.robot.walk_speed_sigma_m_s = f64::NAN),
            "robot.walk_speed_sigma_m_s"
        );
        assert_eq!(bad(|c| c.robot.initial_y_min_m = 6.5), "robot.initial_y_min_m");
        assert_eq!(
            bad(|c| c.heading.stop_probability = -0.01),
            "heading.stop_probability"
        );
        assert_eq!(
            bad(|c| c.heading.yaw_rate_sigma_rad_s = -1.0),
            "heading.yaw_rate_sigma_rad_s"
        );
    }

    #[test]
    fn partial_configs_fill_in_defaults_and_typos_are_rejected() {
        let cfg: MotionConfig = serde_json::from_str(r#"{"ball": {"friction": 0.5}}"#).unwrap();
        assert_eq!(
            cfg.ball,
            BallGeneratorConfig {
                friction: 0.5,
                ..BallGeneratorConfig::thesis()
            }
        );
        assert_eq!(cfg.robot, RobotWalkConfig::thesis());
        assert!(serde_json::from_str::<MotionConfig>(r#"{"ball": {"frcition": 0.5}}"#).is_err());
        assert!(serde_json::from_str::<MotionConfig>(r#"{"game_log": []}"#).is_err());
    }

    #[test]
    fn configured_game_logs_are_replayed() {
        let dir = tempfile::tempdir().unwrap();
        let base = test_logs::linear_log(dir.path(), 4, 40);
        let cfg = MotionConfig {
            game_logs: vec![base],
            ..MotionConfig::thesis()
        };
        let logs = cfg.load_game_logs(DT_S).unwrap();
        let mut rng = SimRng::seed_from_u64(0);
        let mut motion = EpisodeMotion::new(&cfg, &logs, 39, DT_S, &mut rng).unwrap();
        let (ball_m, robots) = motion.current();
        assert!(
            (ball_m - Vector2::new(4.5, 0.1)).norm() < 1e-9,
            "the 39-step window starts at the log's start"
        );
        let mut xs_m: Vec<f64> = robots.iter().map(|r| r.position_m.x).collect();
        xs_m.sort_by(f64::total_cmp);
        assert!(
            xs_m.iter()
                .zip([0.5, 1.5, 2.5, 3.5])
                .all(|(x, want)| (x - want).abs() < 1e-9),
            "{xs_m:?}"
        );
        let (next_ball_m, _) = motion.step(&cfg, DT_S, &mut rng);
        assert!((next_ball_m.y - 0.101).abs() < 1e-9);
    }

    #[test]
    fn the_game_source_plays_a_game_and_recorded_games_still_replace_it() {
        let cfg = MotionConfig {
            source: MotionSource::Game,
            ..MotionConfig::thesis()
        };
        let cfg_back: MotionConfig = serde_json::from_str(r#"{"source": "game"}"#).unwrap();
        assert_eq!(cfg_back, cfg);
        let mut rng = SimRng::seed_from_u64(3);
        let motion = EpisodeMotion::new(&cfg, &[], 4000, DT_S, &mut rng).unwrap();
        assert_eq!(motion.current().0, Vector2::new(4.5, 3.0), "kick-off on the centre spot");
        let dir = tempfile::tempdir().unwrap();
        let replayed = MotionConfig {
            game_logs: vec![test_logs::linear_log(dir.path(), 4, 40)],
            ..cfg
        };
        let logs = replayed.load_game_logs(DT_S).unwrap();
        let motion = EpisodeMotion::new(&replayed, &logs, 39, DT_S, &mut rng).unwrap();
        assert!(matches!(motion.sources, Sources::Replay(_)));
    }

    #[test]
    fn a_missing_configured_log_is_named() {
        let cfg = MotionConfig {
            game_logs: vec![PathBuf::from("/nonexistent/game")],
            ..MotionConfig::thesis()
        };
        let err = cfg.load_game_logs(DT_S).unwrap_err();
        test_logs::assert_names(&err, Path::new("/nonexistent/game.x3d"));
    }
}
