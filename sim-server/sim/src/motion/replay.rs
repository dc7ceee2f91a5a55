//! One episode's replay of a recorded game: a cursor into a shared [`GameLog`]'s tracks.
//!
//! Episode rule: a log drawn uniformly from the loaded ones, then `NUM_ROBOTS` distinct robots
//! drawn uniformly among the log's (a partial Fisher-Yates shuffle; the first drawn is the
//! agent), then a start grid point drawn uniformly such that the whole window
//! `[start, start + episode_steps]` (episode_steps + 1 grid points) lies in the log's common
//! span. Stepping never draws.

use nalgebra::Vector2;
use rand::Rng;
use std::sync::Arc;

use super::{GameLog, GameLogError, GameLogErrorKind, Pose2};
use crate::field::NUM_ROBOTS;
use crate::rng::SimRng;

/// A cursor playing one window of one log.
#[derive(Clone, Debug)]
pub(super) struct Replay {
    log: Arc<GameLog>,
    robots: [usize; NUM_ROBOTS],
    start_step: usize,
    offset_steps: usize,
    window_steps: usize,
}

impl Replay {
    /// Draws an episode (see the module doc). `logs` must not be empty.
    /// Draws, in order: the log index, the NUM_ROBOTS robot picks, the start grid point.
    pub(super) fn new(
        logs: &[Arc<GameLog>],
        episode_steps: u32,
        dt_s: f64,
        rng: &mut SimRng,
    ) -> Result<Self, GameLogError> {
        let log = Arc::clone(&logs[rng.random_range(0..logs.len())]);
        if (log.dt_s() - dt_s).abs() > 1e-12 {
            let kind = GameLogErrorKind::TimeStepMismatch {
                log_dt_s: log.dt_s(),
                dt_s,
            };
            return Err(GameLogError::new(log.path(), kind));
        }
        let robots = pick_robots(log.robot_names().len(), rng);
        let window_steps = episode_steps as usize;
        let needed_steps = window_steps + 1;
        let available_steps = log.duration_steps();
        if available_steps < needed_steps {
            let kind = GameLogErrorKind::TooShort {
                available_steps,
                needed_steps,
            };
            return Err(GameLogError::new(log.path(), kind));
        }
        let start_step = rng.random_range(0..=available_steps - needed_steps);
        Ok(Self {
            log,
            robots,
            start_step,
            offset_steps: 0,
            window_steps,
        })
    }

    /// The poses at the cursor: the ball, and the picked robots (index 0 is the agent).
    pub(super) fn current(&self) -> (Vector2<f64>, [Pose2; NUM_ROBOTS]) {
        let step = self.start_step + self.offset_steps;
        let robots = self.robots.map(|robot| self.log.robot_pose(robot, step));
        (self.log.ball_position_m(step), robots)
    }

    /// Moves the cursor one grid point on (it stays at the window's end once there) and
    /// returns the poses there.
    pub(super) fn step(&mut self) -> (Vector2<f64>, [Pose2; NUM_ROBOTS]) {
        self.offset_steps = (self.offset_steps + 1).min(self.window_steps);
        self.current()
    }
}

/// NUM_ROBOTS distinct indices below `available` (at least NUM_ROBOTS, as `GameLog::load`
/// guarantees), uniformly: the first NUM_ROBOTS places of a partial Fisher-Yates shuffle.
fn pick_robots(available: usize, rng: &mut SimRng) -> [usize; NUM_ROBOTS] {
    let mut order: Vec<usize> = (0..available).collect();
    for i in 0..NUM_ROBOTS {
        let j = rng.random_range(i..available);
        order.swap(i, j);
    }
    std::array::from_fn(|i| order[i])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::test_logs::{assert_names, linear_log};
    use rand::SeedableRng;

    const DT_S: f64 = 0.1;

    /// The linear log of `frames` frames with `robots` robots, loaded.
    fn log(robots: u32, frames: u32) -> Arc<GameLog> {
        let dir = tempfile::tempdir().unwrap();
        Arc::new(GameLog::load(&linear_log(dir.path(), robots, frames), DT_S).unwrap())
    }

    /// Reads back (robot index, grid point) from a pose of the linear log.
    fn decode(pose: Pose2) -> (usize, usize) {
        (
            (pose.position_m.x - 0.5).round() as usize,
            ((pose.position_m.y - 0.1) / 0.001).round() as usize,
        )
    }

    #[test]
    fn every_window_lies_inside_the_log() {
        let logs = [log(4, 150)];
        let mut starts = std::collections::BTreeSet::new();
        for seed in 0..1_000 {
            let mut replay = Replay::new(&logs, 100, DT_S, &mut SimRng::seed_from_u64(seed)).unwrap();
            let (_, first) = replay.current();
            let start = decode(first[0]).1;
            let last = (0..100).map(|_| replay.step()).last().unwrap();
            assert_eq!(decode(last.1[0]).1, start + 100);
            assert!(start + 100 < 150);
            starts.insert(start);
        }
        assert_eq!(starts.len(), 50, "every start in [0, 49] is drawn");
    }

    #[test]
    fn robots_are_distinct_and_every_one_gets_picked() {
        let logs = [log(6, 20)];
        let mut agents = std::collections::BTreeSet::new();
        for seed in 0..200 {
            let replay = Replay::new(&logs, 10, DT_S, &mut SimRng::seed_from_u64(seed)).unwrap();
            let mut picked = replay.current().1.map(|p| decode(p).0);
            agents.insert(picked[0]);
            picked.sort_unstable();
            assert!(picked.windows(2).all(|w| w[0] != w[1]), "{picked:?}");
            assert!(picked.iter().all(|&r| r < 6));
        }
        assert_eq!(agents.len(), 6, "every robot can be the agent");
    }

    #[test]
    fn the_cursor_moves_one_grid_point_per_step_and_holds_at_the_end() {
        let logs = [log(4, 30)];
        let mut replay = Replay::new(&logs, 29, DT_S, &mut SimRng::seed_from_u64(1)).unwrap();
        let (ball_m, robots) = replay.current();
        assert_eq!(decode(robots[0]).1, 0, "a 29-step episode fills the 30-point log");
        assert!((ball_m - Vector2::new(4.5, 0.1)).norm() < 1e-9);
        assert!((robots[0].yaw_rad - 1.0).abs() < 1e-9);
        for k in 1..=29 {
            assert_eq!(decode(replay.step().1[1]).1, k);
        }
        assert_eq!(replay.step(), replay.current());
        assert_eq!(decode(replay.current().1[2]).1, 29);
    }

    #[test]
    fn the_same_seed_replays_the_same_episode() {
        let logs = [log(5, 60), log(7, 60)];
        let run = |seed| {
            let mut replay = Replay::new(&logs, 20, DT_S, &mut SimRng::seed_from_u64(seed)).unwrap();
            (0..20).map(|_| replay.step()).collect::<Vec<_>>()
        };
        assert_eq!(run(3), run(3));
        assert!((0..20).any(|seed| run(seed) != run(3)));
    }

    #[test]
    fn a_log_shorter_than_an_episode_is_an_error_naming_it() {
        let logs = [log(4, 50)];
        let err = Replay::new(&logs, 50, DT_S, &mut SimRng::seed_from_u64(0)).unwrap_err();
        let kind = err.kind();
        assert!(
            matches!(
                kind,
                GameLogErrorKind::TooShort {
                    available_steps: 50,
                    needed_steps: 51
                }
            ),
            "{kind:?}"
        );
        assert_eq!(err.path(), logs[0].path());
        assert_names(&err, logs[0].path());
        let err = Replay::new(&logs, 10, 0.05, &mut SimRng::seed_from_u64(0)).unwrap_err();
        assert!(
            matches!(err.kind(), GameLogErrorKind::TimeStepMismatch { .. }),
            "{err:?}"
        );
    }
}
