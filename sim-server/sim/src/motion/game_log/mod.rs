//! Recorded Webots games (SPEC section 3): parses a web log (`<name>.x3d` + `<name>.json`) once
//! into ball and robot tracks on the simulation's time grid, which episodes then replay.
//!
//! Rules, in order:
//! 1. Objects: the ball is the first `Transform` named `robocup soccer ball`; robots are the
//!    `Transform`s whose name contains `player` (first one of each name), in document order.
//!    An object starts at its x3d `translation` / `rotation` (X3D defaults when absent).
//! 2. Samples: an object gets a sample at the first frame, at every frame that updates it, and at
//!    the last frame. A pose updates only the fields it lists. Since an unlisted object did not
//!    move, an update after a gap also adds a sample of the held pose at the previous frame.
//! 3. Samples with |x| >= 4.5 m or |y| >= 3 m (log frame, centre origin) are dropped; robots
//!    with no sample left are left out.
//! 4. Heading = yaw of the axis-angle rotation, unwrapped across samples (so it is interpolated
//!    the short way round the circle).
//! 5. The tracks cover the log's *common span*: from the latest first sample to the earliest
//!    last sample over the ball and every robot. Grid point k is at span start + k * dt, and
//!    positions are interpolated linearly and shifted by (+4.5, +3) m to the field frame.
//!
//! # Layout
//! - `parse`: rules 1 and 2, the scene's objects and their samples.
//! - `track`: rules 3 to 5, the common span's grid and the interpolated tracks.
//! - `error`: [`GameLogError`] and [`GameLogErrorKind`].

mod error;
mod parse;
#[cfg(test)]
mod tests;
mod track;

pub use error::{GameLogError, GameLogErrorKind};

use nalgebra::Vector2;
use std::path::{Path, PathBuf};

use super::Pose2;
use crate::field::NUM_ROBOTS;
use parse::{parse_scene, record_samples, Sample};
use track::{on_field_unwrapped, Grid, Track};
use GameLogErrorKind as Kind;

/// A recorded game, interpolated to a fixed time grid (see the module doc for the rules).
#[derive(Clone, Debug, PartialEq)]
pub struct GameLog {
    path: PathBuf,
    dt_s: f64,
    robot_names: Vec<String>,
    ball_m: Vec<Vector2<f64>>,
    robots: Vec<Track>,
}

impl GameLog {
    /// The two files of the log at `base` (a base path, or either file): `[x3d, json]`.
    pub fn files(base: &Path) -> [PathBuf; 2] {
        let path = strip_log_extension(base);
        [with_suffix(&path, ".x3d"), with_suffix(&path, ".json")]
    }

    /// Loads `<base>.x3d` and `<base>.json` for a time step of `dt_s` seconds. `base` may also
    /// name either file.
    ///
    /// # Panics
    /// If `dt_s` is not a positive finite number.
    pub fn load(base: &Path, dt_s: f64) -> Result<GameLog, GameLogError> {
        assert!(
            dt_s.is_finite() && dt_s > 0.0,
            "time step must be positive, got {dt_s}"
        );
        let path = strip_log_extension(base);
        let [x3d_path, json_path] = Self::files(base);
        let (robot_names, objects) = parse_scene(&x3d_path, &read(&x3d_path)?)?;
        let samples = record_samples(&json_path, &read(&json_path)?, objects)?;
        let mut samples = samples.into_iter().map(on_field_unwrapped);
        let ball_samples = samples.next().filter(|s| !s.is_empty());
        let ball_samples = ball_samples.ok_or_else(|| GameLogError::new(&x3d_path, Kind::NoBall))?;
        let (robot_names, robot_samples): (Vec<String>, Vec<Vec<Sample>>) = robot_names
            .into_iter()
            .zip(samples)
            .filter(|(_, s)| !s.is_empty())
            .unzip();
        if robot_names.len() < NUM_ROBOTS {
            let kind = Kind::TooFewRobots {
                found: robot_names.len(),
                needed: NUM_ROBOTS,
            };
            return Err(GameLogError::new(&x3d_path, kind));
        }
        let grid = Grid::common_span(std::iter::once(&ball_samples).chain(&robot_samples), dt_s);
        let ball_m = grid.interpolate(&ball_samples).position_m;
        let robots = robot_samples.iter().map(|s| grid.interpolate(s)).collect();
        Ok(GameLog {
            path,
            dt_s,
            robot_names,
            ball_m,
            robots,
        })
    }

    /// Grid points in the common span (an episode of n steps needs n + 1).
    pub fn duration_steps(&self) -> usize {
        self.ball_m.len()
    }

    /// The usable robots' names, in x3d document order; robot index i is `robot_names()[i]`.
    pub fn robot_names(&self) -> &[String] {
        &self.robot_names
    }

    /// The log's base path (without extension).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The time step the log was interpolated to, s.
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// The ball at grid point `step`, field frame, m.
    pub(super) fn ball_position_m(&self, step: usize) -> Vector2<f64> {
        self.ball_m[step]
    }

    /// Robot `robot`'s pose at grid point `step`, field frame.
    pub(super) fn robot_pose(&self, robot: usize, step: usize) -> Pose2 {
        let track = &self.robots[robot];
        Pose2 {
            position_m: track.position_m[step],
            yaw_rad: track.yaw_rad[step],
        }
    }
}

fn strip_log_extension(base: &Path) -> PathBuf {
    match base.extension().and_then(|e| e.to_str()) {
        Some("x3d" | "json") => base.with_extension(""),
        _ => base.to_path_buf(),
    }
}

/// `base` with `suffix` appended to its last component (`game` + `.x3d`).
pub(super) fn with_suffix(base: &Path, suffix: &str) -> PathBuf {
    let mut name = base.as_os_str().to_owned();
    name.push(suffix);
    PathBuf::from(name)
}

fn read(path: &Path) -> Result<String, GameLogError> {
    std::fs::read_to_string(path).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => GameLogError::new(path, Kind::MissingFile),
        _ => GameLogError::new(path, Kind::Read(e)),
    })
}
