//! Test fixtures shared by the motion tests: Webots web logs (`<name>.x3d` + `<name>.json`)
//! written to a directory, and a check that an error names a file.

use std::path::{Path, PathBuf};

use super::game_log::with_suffix;
use super::GameLogError;

/// The ball's Transform, id 10.
pub(super) const BALL: &str = r#"<Transform id="n10" name="robocup soccer ball"/>"#;

/// Writes `<dir>/<name>.x3d` with the given Transforms and `<dir>/<name>.json` with the
/// given frames; returns the base path.
pub(super) fn write_log(dir: &Path, name: &str, transforms: &str, frames: &[String]) -> PathBuf {
    let base = dir.join(name);
    let doctype = r#"<!DOCTYPE X3D PUBLIC "ISO//Web3D//DTD X3D 3.0//EN" "x3d-3.0.dtd">"#;
    let x3d = format!("<?xml version=\"1.0\"?>\n{doctype}\n<X3D><Scene>{transforms}</Scene></X3D>");
    std::fs::write(with_suffix(&base, ".x3d"), x3d).unwrap();
    let json = format!(r#"{{"basicTimeStep": 8, "frames": [{}]}}"#, frames.join(","));
    std::fs::write(with_suffix(&base, ".json"), json).unwrap();
    base
}

/// A JSON frame at `time_ms` with the given poses.
pub(super) fn frame(time_ms: u32, poses: &[String]) -> String {
    format!(r#"{{"time": {time_ms}, "poses": [{}]}}"#, poses.join(","))
}

/// A JSON pose of object `id`, with the fields given.
pub(super) fn pose(id: u32, translation: Option<&str>, rotation: Option<&str>) -> String {
    let mut fields = vec![format!(r#""id": {id}"#)];
    fields.extend(translation.map(|t| format!(r#""translation": "{t}""#)));
    fields.extend(rotation.map(|r| format!(r#""rotation": "{r}""#)));
    format!("{{{}}}", fields.join(", "))
}

/// Transforms named `names`, with ids 20, 21, ...
pub(super) fn robot_nodes(names: &[&str]) -> String {
    let node = |(i, name)| format!(r#"<Transform id="n{}" name="{name}"/>"#, 20 + i);
    names.iter().enumerate().map(node).collect()
}

/// `frames` frames 100 ms apart with a ball and `robots` robots whose poses tell what they
/// are: robot i is at field x = 0.5 + i, and every object's field y is 0.1 + 0.001 * frame.
pub(super) fn linear_log(dir: &Path, robots: u32, frames: u32) -> PathBuf {
    let names: Vec<String> = (0..robots).map(|i| format!("red player {i}")).collect();
    let transforms = BALL.to_owned() + &robot_nodes(&names.iter().map(String::as_str).collect::<Vec<_>>());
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

/// Checks that `err`'s message names `file`.
pub(super) fn assert_names(err: &GameLogError, file: &Path) {
    assert!(err.to_string().contains(&file.display().to_string()), "{err}");
}
