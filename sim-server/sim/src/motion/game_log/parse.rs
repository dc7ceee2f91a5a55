//! Rules 1 and 2 of the [`game_log`](super) module doc: the objects of the x3d scene, and their
//! pose samples from the JSON frames (log frame, centre origin).

use nalgebra::Vector2;
use serde::Deserialize;
use std::collections::HashMap;
use std::path::Path;

use super::{GameLogError, GameLogErrorKind as Kind};

pub(super) const BALL_NAME: &str = "robocup soccer ball";
const ROBOT_NAME_PART: &str = "player";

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
pub(super) struct Recorder {
    id: u64,
    translation_m: [f64; 3],
    rotation: [f64; 4],
    last_frame: usize,
    samples: Vec<Sample>,
}

/// A pose at a time, log frame.
#[derive(Clone, Copy)]
pub(super) struct Sample {
    pub(super) t_s: f64,
    pub(super) xy_m: Vector2<f64>,
    pub(super) yaw_rad: f64,
}

/// Rule 1: the robots' names, and the recorders of the ball (index 0) and the robots (in name
/// order).
pub(super) fn parse_scene(path: &Path, text: &str) -> Result<(Vec<String>, Vec<Recorder>), GameLogError> {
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

/// Rule 2: parses the JSON file at `path` (its `text`) and returns every object's samples from
/// its frames, in the order of `objects`.
pub(super) fn record_samples(
    path: &Path,
    text: &str,
    mut objects: Vec<Recorder>,
) -> Result<Vec<Vec<Sample>>, GameLogError> {
    let log: LogJson = serde_json::from_str(text).map_err(|e| GameLogError::new(path, Kind::Json(e)))?;
    let frames = &log.frames;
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
    Ok(objects.into_iter().map(|o| o.samples).collect())
}
