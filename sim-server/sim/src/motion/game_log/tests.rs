//! Tests of [`GameLog::load`]: the rules of the `game_log` module doc on handmade logs, and the
//! errors.

use std::f64::consts::{PI, TAU};
use std::path::{Path, PathBuf};

use super::*;
use crate::motion::test_logs::{assert_names, frame, pose, robot_nodes, write_log, BALL};

const DT_S: f64 = 0.1;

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
    assert_names(&err, &file);
    err.kind
}

#[test]
fn a_missing_file_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let err = GameLog::load(&dir.path().join("nothing"), DT_S).unwrap_err();
    assert!(matches!(err.kind(), Kind::MissingFile));
    assert_names(&err, &dir.path().join("nothing.x3d"));
    let base = handmade_log(dir.path());
    std::fs::remove_file(with_suffix(&base, ".json")).unwrap();
    let err = GameLog::load(&base, DT_S).unwrap_err();
    assert_names(&err, &with_suffix(&base, ".json"));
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
    assert_names(&err, &with_suffix(&base, ".json"));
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
