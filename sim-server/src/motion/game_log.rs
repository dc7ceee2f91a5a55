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

use nalgebra::Vector2;
use serde::Deserialize;
use std::collections::HashMap;
use std::f64::consts::{PI, TAU};
use std::path::{Path, PathBuf};

use super::Pose2;
use crate::field::{FIELD_LENGTH_M, FIELD_WIDTH_M, NUM_ROBOTS};
use GameLogErrorKind as Kind;

const BALL_NAME: &str = "robocup soccer ball";
const ROBOT_NAME_PART: &str = "player";
/// The log frame has its origin at the field centre.
const CENTRE_M: Vector2<f64> = Vector2::new(FIELD_LENGTH_M / 2.0, FIELD_WIDTH_M / 2.0);

/// Why a game log cannot be used: the file concerned and what is wrong with it.
#[derive(Debug, thiserror::Error)]
#[error("game log `{}`: {kind}", path.display())]
pub struct GameLogError {
    path: PathBuf,
    kind: GameLogErrorKind,
}

impl GameLogError {
    pub(super) fn new(path: &Path, kind: GameLogErrorKind) -> Self {
        Self {
            path: path.to_path_buf(),
            kind,
        }
    }

    /// The file concerned (the base path for errors about the whole log).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// What is wrong.
    pub fn kind(&self) -> &GameLogErrorKind {
        &self.kind
    }
}

/// What is wrong with a game log file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum GameLogErrorKind {
    /// A file of the pair does not exist.
    #[error("no such file (a game log is a pair `<name>.x3d` + `<name>.json`; pass `<name>`)")]
    MissingFile,
    /// A file exists but cannot be read.
    #[error("cannot read it: {0}")]
    Read(std::io::Error),
    /// The x3d file is not well-formed XML.
    #[error("not valid XML: {0}")]
    Xml(roxmltree::Error),
    /// The JSON file is not JSON of the web-log shape.
    #[error("not a Webots web-log JSON (`{{\"frames\": [{{\"time\": ms, \"poses\": [..]}}]}}`): {0}")]
    Json(serde_json::Error),
    /// A `Transform`'s `id` attribute is not a letter followed by a number.
    #[error("Transform `{name}` has id `{id}`; expected a letter and a number, e.g. `n123`")]
    BadNodeId {
        /// The node's name.
        name: String,
        /// The id attribute as found.
        id: String,
    },
    /// A translation or rotation does not hold the expected count of finite numbers.
    #[error("object {id} has {field} `{value}`; expected {expected} space-separated numbers")]
    MalformedPose {
        /// The object id.
        id: u64,
        /// `translation` or `rotation`.
        field: &'static str,
        /// The value as found.
        value: String,
        /// How many numbers the field needs.
        expected: usize,
    },
    /// Frame times are not finite and strictly increasing.
    #[error("frame {index} has time {time_ms} ms; frame times must increase strictly")]
    BadFrameTime {
        /// The frame's index.
        index: usize,
        /// The frame's time, ms.
        time_ms: f64,
    },
    /// No ball node, or the ball is never on the field.
    #[error("no Transform named `{BALL_NAME}` with an on-field pose")]
    NoBall,
    /// Fewer robots with an on-field pose than an episode needs.
    #[error(
        "{found} robots (Transforms named `.. player ..`) with an on-field pose; \
         an episode needs {needed}"
    )]
    TooFewRobots {
        /// Usable robots found.
        found: usize,
        /// Robots an episode needs.
        needed: usize,
    },
    /// The log's common span holds fewer grid points than an episode needs.
    #[error(
        "{available_steps} grid points where the ball and all robots are on the field; \
         an episode needs {needed_steps}"
    )]
    TooShort {
        /// Grid points in the common span.
        available_steps: usize,
        /// Grid points an episode needs (its steps + 1).
        needed_steps: usize,
    },
    /// The log was loaded for another time step than the episode runs at.
    #[error(
        "loaded for a {log_dt_s} s step, but the episode runs at {dt_s} s; \
         load it with the episode's step"
    )]
    TimeStepMismatch {
        /// The step the log was loaded for, s.
        log_dt_s: f64,
        /// The episode's step, s.
        dt_s: f64,
    },
}

/// A recorded game, interpolated to a fixed time grid (see the module doc for the rules).
#[derive(Clone, Debug, PartialEq)]
pub struct GameLog {
    path: PathBuf,
    dt_s: f64,
    robot_names: Vec<String>,
    ball_m: Vec<Vector2<f64>>,
    robots: Vec<Track>,
}

#[derive(Clone, Debug, PartialEq)]
struct Track {
    position_m: Vec<Vector2<f64>>,
    yaw_rad: Vec<f64>,
}

impl GameLog {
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
        let (x3d_path, json_path) = (with_suffix(&path, ".x3d"), with_suffix(&path, ".json"));
        let (robot_names, mut objects) = parse_scene(&x3d_path, &read(&x3d_path)?)?;
        let log: LogJson = serde_json::from_str(&read(&json_path)?)
            .map_err(|e| GameLogError::new(&json_path, Kind::Json(e)))?;
        record_samples(&log.frames, &mut objects, &json_path)?;
        let mut samples = objects.into_iter().map(|o| on_field_unwrapped(o.samples));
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

fn with_suffix(base: &Path, suffix: &str) -> PathBuf {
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

#[derive(Deserialize)]
struct LogJson {
    frames: Vec<FrameJson>,
}

#[derive(Deserialize)]
struct FrameJson {
    time: f64,
    #[serde(default)]
    poses: Vec<PoseJson>,
}

#[derive(Deserialize)]
struct PoseJson {
    id: u64,
    translation: Option<String>,
    rotation: Option<String>,
}

/// One object while samples are recorded: its id, current pose and samples so far.
struct Recorder {
    id: u64,
    translation_m: [f64; 3],
    rotation: [f64; 4],
    last_frame: usize,
    samples: Vec<Sample>,
}

/// A pose at a time, log frame.
#[derive(Clone, Copy)]
struct Sample {
    t_s: f64,
    xy_m: Vector2<f64>,
    yaw_rad: f64,
}

/// Rule 1 of the module doc: the robots' names, and the recorders of the ball (index 0) and
/// the robots (in name order).
fn parse_scene(path: &Path, text: &str) -> Result<(Vec<String>, Vec<Recorder>), GameLogError> {
    let options = roxmltree::ParsingOptions {
        allow_dtd: true,
        ..Default::default()
    };
    let doc = roxmltree::Document::parse_with_options(text, options)
        .map_err(|e| GameLogError::new(path, Kind::Xml(e)))?;
    let transforms: Vec<(&str, roxmltree::Node)> = doc
        .descendants()
        .filter(|n| n.has_tag_name("Transform"))
        .map(|n| (n.attribute("name").unwrap_or(""), n))
        .collect();
    let ball = transforms.iter().find(|(name, _)| *name == BALL_NAME);
    let (_, ball) = ball.ok_or_else(|| GameLogError::new(path, Kind::NoBall))?;
    let mut robot_names: Vec<String> = Vec::new();
    let mut objects = vec![recorder(path, ball)?];
    for (name, node) in transforms
        .iter()
        .filter(|(name, _)| name.contains(ROBOT_NAME_PART))
    {
        if !robot_names.iter().any(|r| r == name) {
            robot_names.push((*name).to_owned());
            objects.push(recorder(path, node)?);
        }
    }
    Ok((robot_names, objects))
}

fn recorder(path: &Path, node: &roxmltree::Node) -> Result<Recorder, GameLogError> {
    let id_text = node.attribute("id").unwrap_or("");
    let id = id_text
        .get(1..)
        .and_then(|digits| digits.parse().ok())
        .ok_or_else(|| {
            let name = node.attribute("name").unwrap_or("").to_owned();
            GameLogError::new(
                path,
                Kind::BadNodeId {
                    name,
                    id: id_text.to_owned(),
                },
            )
        })?;
    let (translation_m, rotation) = ([0.0; 3], [0.0, 0.0, 1.0, 0.0]);
    let mut rec = Recorder {
        id,
        translation_m,
        rotation,
        last_frame: 0,
        samples: Vec::new(),
    };
    rec.update(path, node.attribute("translation"), node.attribute("rotation"))?;
    Ok(rec)
}

impl Recorder {
    fn update(
        &mut self,
        path: &Path,
        translation: Option<&str>,
        rotation: Option<&str>,
    ) -> Result<(), GameLogError> {
        if let Some(text) = translation {
            self.translation_m = parse_numbers(path, self.id, "translation", text)?;
        }
        if let Some(text) = rotation {
            self.rotation = parse_numbers(path, self.id, "rotation", text)?;
        }
        Ok(())
    }

    fn sample(&self, t_s: f64) -> Sample {
        let xy_m = Vector2::new(self.translation_m[0], self.translation_m[1]);
        Sample {
            t_s,
            xy_m,
            yaw_rad: yaw_of_axis_angle(self.rotation),
        }
    }

    /// Applies a pose of frame `frame` at `t_s`; the frame before was at `prev_t_s`.
    fn apply(
        &mut self,
        path: &Path,
        frame: usize,
        t_s: f64,
        prev_t_s: f64,
        pose: &PoseJson,
    ) -> Result<(), GameLogError> {
        if self.last_frame + 1 < frame {
            self.samples.push(self.sample(prev_t_s));
        }
        if self.last_frame == frame {
            self.samples.pop();
        }
        self.update(path, pose.translation.as_deref(), pose.rotation.as_deref())?;
        self.samples.push(self.sample(t_s));
        self.last_frame = frame;
        Ok(())
    }
}

fn parse_numbers<const N: usize>(
    path: &Path,
    id: u64,
    field: &'static str,
    text: &str,
) -> Result<[f64; N], GameLogError> {
    let malformed = || {
        let kind = Kind::MalformedPose {
            id,
            field,
            value: text.to_owned(),
            expected: N,
        };
        GameLogError::new(path, kind)
    };
    let numbers: Vec<f64> = text.split_whitespace().map_while(|w| w.parse().ok()).collect();
    let finite = numbers.iter().all(|v: &f64| v.is_finite());
    let count_ok = numbers.len() == text.split_whitespace().count();
    numbers
        .try_into()
        .ok()
        .filter(|_| finite && count_ok)
        .ok_or_else(malformed)
}

/// Yaw (the heading of the rotated x axis) of an axis-angle rotation; a zero axis is the
/// identity.
fn yaw_of_axis_angle([ax, ay, az, angle_rad]: [f64; 4]) -> f64 {
    let norm = (ax * ax + ay * ay + az * az).sqrt();
    if norm == 0.0 {
        return 0.0;
    }
    let (x, y, z) = (ax / norm, ay / norm, az / norm);
    let (s, c) = angle_rad.sin_cos();
    (z * s + x * y * (1.0 - c)).atan2(c + x * x * (1.0 - c))
}

/// Rule 2 of the module doc: fills every recorder's samples from the frames.
fn record_samples(frames: &[FrameJson], objects: &mut [Recorder], path: &Path) -> Result<(), GameLogError> {
    let index_of: HashMap<u64, usize> = objects.iter().enumerate().map(|(i, o)| (o.id, i)).collect();
    let mut prev_t_s = f64::NEG_INFINITY;
    for (index, frame) in frames.iter().enumerate() {
        let t_s = frame.time / 1000.0;
        if !t_s.is_finite() || t_s <= prev_t_s {
            let kind = Kind::BadFrameTime {
                index,
                time_ms: frame.time,
            };
            return Err(GameLogError::new(path, kind));
        }
        if index == 0 {
            objects.iter_mut().for_each(|o| o.samples.push(o.sample(t_s)));
        }
        for pose in &frame.poses {
            if let Some(&i) = index_of.get(&pose.id) {
                objects[i].apply(path, index, t_s, prev_t_s, pose)?;
            }
        }
        prev_t_s = t_s;
    }
    let last = frames.len().saturating_sub(1);
    for object in objects.iter_mut().filter(|o| o.last_frame < last) {
        object.samples.push(object.sample(prev_t_s));
    }
    Ok(())
}

/// Rules 3 and 4 of the module doc.
fn on_field_unwrapped(samples: Vec<Sample>) -> Vec<Sample> {
    let is_on_field = |s: &Sample| s.xy_m.x.abs() < CENTRE_M.x && s.xy_m.y.abs() < CENTRE_M.y;
    let mut kept: Vec<Sample> = samples.into_iter().filter(is_on_field).collect();
    for i in 1..kept.len() {
        let step_rad = (kept[i].yaw_rad - kept[i - 1].yaw_rad + PI).rem_euclid(TAU) - PI;
        kept[i].yaw_rad = kept[i - 1].yaw_rad + step_rad;
    }
    kept
}

/// The time grid of a log's common span.
struct Grid {
    start_s: f64,
    dt_s: f64,
    points: usize,
}

impl Grid {
    /// Rule 5 of the module doc; every series must be non-empty.
    fn common_span<'a>(series: impl Iterator<Item = &'a Vec<Sample>> + Clone, dt_s: f64) -> Grid {
        let start_s = series.clone().map(|s| s[0].t_s).fold(f64::NEG_INFINITY, f64::max);
        let end_s = series.map(|s| s[s.len() - 1].t_s).fold(f64::INFINITY, f64::min);
        let span_steps = ((end_s - start_s) / dt_s + 1e-9).floor();
        let points = if span_steps >= 0.0 {
            span_steps as usize + 1
        } else {
            0
        };
        Grid {
            start_s,
            dt_s,
            points,
        }
    }

    /// `samples` (which cover the span) linearly interpolated at every grid point and shifted
    /// to the field frame.
    fn interpolate(&self, samples: &[Sample]) -> Track {
        let mut track = Track {
            position_m: Vec::with_capacity(self.points),
            yaw_rad: Vec::with_capacity(self.points),
        };
        let mut j = 0;
        for k in 0..self.points {
            let t_s = self.start_s + k as f64 * self.dt_s;
            while j + 1 < samples.len() && samples[j + 1].t_s <= t_s {
                j += 1;
            }
            let a = samples[j];
            let f = samples
                .get(j + 1)
                .map_or(0.0, |b| ((t_s - a.t_s) / (b.t_s - a.t_s)).max(0.0));
            let b = samples.get(j + 1).unwrap_or(&a);
            track.position_m.push(a.xy_m.lerp(&b.xy_m, f) + CENTRE_M);
            track.yaw_rad.push(a.yaw_rad + f * (b.yaw_rad - a.yaw_rad));
        }
        track
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;

    const DT_S: f64 = 0.1;
    const BALL: &str = r#"<Transform id="n10" name="robocup soccer ball"/>"#;

    /// Writes `<dir>/<name>.x3d` with the given Transforms and `<dir>/<name>.json` with the
    /// given frames; returns the base path.
    pub(in crate::motion) fn write_log(
        dir: &Path,
        name: &str,
        transforms: &str,
        frames: &[String],
    ) -> PathBuf {
        let base = dir.join(name);
        let doctype = r#"<!DOCTYPE X3D PUBLIC "ISO//Web3D//DTD X3D 3.0//EN" "x3d-3.0.dtd">"#;
        let x3d = format!("<?xml version=\"1.0\"?>\n{doctype}\n<X3D><Scene>{transforms}</Scene></X3D>");
        std::fs::write(with_suffix(&base, ".x3d"), x3d).unwrap();
        let json = format!(r#"{{"basicTimeStep": 8, "frames": [{}]}}"#, frames.join(","));
        std::fs::write(with_suffix(&base, ".json"), json).unwrap();
        base
    }

    fn frame(time_ms: u32, poses: &[String]) -> String {
        format!(r#"{{"time": {time_ms}, "poses": [{}]}}"#, poses.join(","))
    }

    fn pose(id: u32, translation: Option<&str>, rotation: Option<&str>) -> String {
        let mut fields = vec![format!(r#""id": {id}"#)];
        fields.extend(translation.map(|t| format!(r#""translation": "{t}""#)));
        fields.extend(rotation.map(|r| format!(r#""rotation": "{r}""#)));
        format!("{{{}}}", fields.join(", "))
    }

    fn robot_nodes(names: &[&str]) -> String {
        let node = |(i, name)| format!(r#"<Transform id="n{}" name="{name}"/>"#, 20 + i);
        names.iter().enumerate().map(node).collect()
    }

    /// `frames` frames 100 ms apart with a ball and `robots` robots whose poses tell what they
    /// are: robot i is at field x = 0.5 + i, and every object's field y is 0.1 + 0.001 * frame.
    pub(in crate::motion) fn linear_log(dir: &Path, robots: u32, frames: u32) -> PathBuf {
        let names: Vec<String> = (0..robots).map(|i| format!("red player {i}")).collect();
        let transforms =
            BALL.to_owned() + &robot_nodes(&names.iter().map(String::as_str).collect::<Vec<_>>());
        let frame_k = |k: u32| {
            let y = -2.9 + 0.001 * f64::from(k);
            let robot = |i: u32| {
                pose(
                    20 + i,
                    Some(&format!("{} {y} 0.4", f64::from(i) - 4.0)),
                    Some("0 0 1 1"),
                )
            };
            let ball = pose(10, Some(&format!("0 {y} 0.07")), None);
            frame(
                100 * k,
                &std::iter::once(ball)
                    .chain((0..robots).map(robot))
                    .collect::<Vec<_>>(),
            )
        };
        write_log(
            dir,
            "linear",
            &transforms,
            &(0..frames).map(frame_k).collect::<Vec<_>>(),
        )
    }

    /// Four robots, a nested duplicate name and a referee, frames 0.2 s apart over 1 s. Ball:
    /// x = -2 + 0.01 * frame. Robot 0: listed only in frame 5. Robot 1: rotation only in
    /// frame 0. Robot 2: off the field in frames 1 (|y| = 3) and 3 (x = 5). Robot 3: turns
    /// from yaw 3 to -3 rad in frame 1.
    fn handmade_log(dir: &Path) -> PathBuf {
        let transforms = BALL.to_owned()
            + r#"<Transform id="n20" name="red player 1" translation="0 0 0.4">"#
            + r#"<Transform id="n30" name="red player 1"/></Transform>"#
            + r#"<Transform id="n21" name="red player 2"/><Transform id="n22" name="blue player 1"/>"#
            + r#"<Transform id="n23" name="blue player 2" translation="-1 -1 0.4"/>"#
            + r#"<Transform id="n99" name="referee"/>"#;
        let r2 = [
            "1 0 0.4",
            "1.5 -3 0.4",
            "2 0 0.4",
            "5 0 0.4",
            "3 0 0.4",
            "3.5 0 0.4",
        ];
        let frames: Vec<String> = (0..6u32)
            .map(|i| {
                let f = f64::from(i);
                let mut poses = vec![
                    pose(10, Some(&format!("{} 1 0.07", -2.0 + 0.01 * f)), None),
                    pose(
                        21,
                        Some(&format!("{} 1 0.4", 1.0 + 0.1 * f)),
                        (i == 0).then_some("0 0 1 0.5"),
                    ),
                    pose(22, Some(r2[i as usize]), None),
                    pose(99, Some("9 9 9"), None),
                ];
                poses.extend(match i {
                    0 => Some(pose(23, None, Some("0 0 1 3.0"))),
                    1 => Some(pose(23, None, Some("0 0 -1 3.0"))),
                    5 => Some(pose(20, Some("1 0 0.4"), None)),
                    _ => None,
                });
                frame(200 * i, &poses)
            })
            .collect();
        write_log(dir, "handmade", &transforms, &frames)
    }

    fn assert_close(actual: f64, expected: f64) {
        assert!((actual - expected).abs() < 1e-9, "{actual} != {expected}");
    }

    fn loaded_handmade() -> GameLog {
        let dir = tempfile::tempdir().unwrap();
        GameLog::load(&handmade_log(dir.path()), DT_S).unwrap()
    }

    #[test]
    fn robots_are_the_player_nodes_in_document_order() {
        let log = loaded_handmade();
        let names = ["red player 1", "red player 2", "blue player 1", "blue player 2"];
        assert_eq!(log.robot_names(), names);
        assert_eq!(log.duration_steps(), 11);
    }

    #[test]
    fn the_ball_is_interpolated_to_the_grid_and_shifted_to_the_corner_origin() {
        let log = loaded_handmade();
        assert_close(log.ball_position_m(0).x, 2.5);
        assert_close(log.ball_position_m(1).x, 2.505);
        assert_close(log.ball_position_m(10).x, 2.55);
        assert_close(log.ball_position_m(7).y, 4.0);
    }

    #[test]
    fn an_unlisted_object_holds_its_pose_until_its_next_update() {
        let log = loaded_handmade();
        assert_close(log.robot_pose(0, 8).position_m.x, 4.5);
        assert_close(log.robot_pose(0, 9).position_m.x, 5.0);
        assert_close(log.robot_pose(0, 10).position_m.x, 5.5);
        assert_close(log.robot_pose(0, 3).position_m.y, 3.0);
    }

    #[test]
    fn a_pose_without_rotation_keeps_the_last_heading() {
        let log = loaded_handmade();
        (0..11).for_each(|k| assert_close(log.robot_pose(1, k).yaw_rad, 0.5));
        assert_close(log.robot_pose(1, 3).position_m.x, 5.65);
    }

    #[test]
    fn off_field_samples_are_dropped_and_bridged() {
        let log = loaded_handmade();
        let at = |k| log.robot_pose(2, k).position_m;
        assert_close(at(2).x, 6.0);
        assert_close(at(2).y, 3.0);
        assert_close(at(5).x, 6.75);
        assert_close(at(6).x, 7.0);
    }

    #[test]
    fn heading_is_the_axis_angle_yaw_interpolated_the_short_way() {
        let log = loaded_handmade();
        let yaw = |k| log.robot_pose(3, k).yaw_rad;
        assert_close(yaw(0), 3.0);
        assert_close(yaw(1).rem_euclid(TAU), PI);
        assert_close(yaw(2).rem_euclid(TAU), TAU - 3.0);
        assert_close(yaw(10).rem_euclid(TAU), TAU - 3.0);
        assert_close(log.robot_pose(3, 4).position_m.x, 3.5);
    }

    #[test]
    fn the_tracks_cover_only_the_span_where_every_object_is_on_the_field() {
        let dir = tempfile::tempdir().unwrap();
        let transforms = BALL.to_owned() + &robot_nodes(&["a player", "b player", "c player", "d player"]);
        let d_at = |i: u32| pose(23, Some(&format!("0 {} 0", 7.0 - f64::from(i))), None);
        let frames: Vec<String> = (0..11).map(|i| frame(100 * i, &[d_at(i)])).collect();
        let log = GameLog::load(&write_log(dir.path(), "late", &transforms, &frames), DT_S).unwrap();
        assert_eq!(
            log.duration_steps(),
            5,
            "robot d is on the field from 0.5 s to 0.9 s"
        );
        assert_close(log.robot_pose(3, 0).position_m.y, 5.0);
        assert_close(log.robot_pose(3, 4).position_m.y, 1.0);
    }

    #[test]
    fn either_file_or_the_base_path_loads_the_pair() {
        let dir = tempfile::tempdir().unwrap();
        let base = handmade_log(dir.path());
        let from_base = GameLog::load(&base, DT_S).unwrap();
        for suffix in [".x3d", ".json"] {
            let log = GameLog::load(&with_suffix(&base, suffix), DT_S).unwrap();
            assert_eq!(log, from_base);
            assert_eq!(log.path(), base);
        }
    }

    /// Loads a log that must fail; checks that the message names the file `<base><suffix>`.
    fn load_error(transforms: &str, frames: &[String], suffix: &str) -> GameLogErrorKind {
        let dir = tempfile::tempdir().unwrap();
        let file = with_suffix(&write_log(dir.path(), "bad", transforms, frames), suffix);
        let err = GameLog::load(&file, DT_S).unwrap_err();
        assert_eq!(err.path(), file);
        assert!(err.to_string().contains(&file.display().to_string()), "{err}");
        err.kind
    }

    #[test]
    fn a_missing_file_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let err = GameLog::load(&dir.path().join("nothing"), DT_S).unwrap_err();
        assert!(matches!(err.kind(), Kind::MissingFile));
        assert!(
            err.to_string()
                .contains(&format!("{}.x3d", dir.path().join("nothing").display())),
            "{err}"
        );
        let base = handmade_log(dir.path());
        std::fs::remove_file(with_suffix(&base, ".json")).unwrap();
        let err = GameLog::load(&base, DT_S).unwrap_err();
        assert!(
            err.to_string().contains(&format!("{}.json", base.display())),
            "{err}"
        );
    }

    #[test]
    fn corrupt_json_is_reported_with_its_path() {
        let dir = tempfile::tempdir().unwrap();
        let base = handmade_log(dir.path());
        std::fs::write(
            with_suffix(&base, ".json"),
            r#"{"frames": [{"time": 0, "poses": ["#,
        )
        .unwrap();
        let err = GameLog::load(&base, DT_S).unwrap_err();
        assert!(matches!(err.kind(), Kind::Json(_)));
        assert!(
            err.to_string().contains(&format!("{}.json", base.display())),
            "{err}"
        );
    }

    #[test]
    fn three_robots_are_too_few() {
        let transforms = BALL.to_owned() + &robot_nodes(&["a player", "b player", "c player"]);
        let kind = load_error(&transforms, &[frame(0, &[])], ".x3d");
        assert!(
            matches!(kind, Kind::TooFewRobots { found: 3, needed: 4 }),
            "{kind:?}"
        );
        assert!(kind.to_string().starts_with("3 robots"), "{kind}");
    }

    #[test]
    fn a_log_without_a_ball_is_rejected() {
        let kind = load_error(&robot_nodes(&["a player"; 4]), &[frame(0, &[])], ".x3d");
        assert!(matches!(kind, Kind::NoBall), "{kind:?}");
    }

    #[test]
    fn malformed_pose_fields_ids_and_times_are_rejected() {
        let kind = load_error(BALL, &[frame(0, &[pose(10, Some("1 2"), None)])], ".json");
        assert!(
            matches!(
                kind,
                Kind::MalformedPose {
                    id: 10,
                    field: "translation",
                    expected: 3,
                    ..
                }
            ),
            "{kind:?}"
        );
        let kind = load_error(BALL, &[frame(0, &[pose(10, None, Some("0 0 1 x"))])], ".json");
        assert!(
            matches!(
                kind,
                Kind::MalformedPose {
                    field: "rotation",
                    ..
                }
            ),
            "{kind:?}"
        );
        let kind = load_error(
            r#"<Transform id="ball" name="robocup soccer ball"/>"#,
            &[],
            ".x3d",
        );
        assert!(matches!(kind, Kind::BadNodeId { .. }), "{kind:?}");
        let kind = load_error(BALL, &[frame(100, &[]), frame(100, &[])], ".json");
        assert!(matches!(kind, Kind::BadFrameTime { index: 1, .. }), "{kind:?}");
        let kind = load_error("<X3D>", &[], ".x3d");
        assert!(matches!(kind, Kind::Xml(_)), "{kind:?}");
    }
}
