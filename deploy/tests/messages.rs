//! The head-behaviour node's messages on the wire: their bytes equal
//! `deploy/tests/golden/<name>.bin` (`LOOKOUT_BLESS=1 cargo test -p lookout-deploy --test deploy
//! messages` rewrites them), decode back to their values, and every truncation, trailing bytes
//! and a payload of another kind are refused by name.

use std::path::PathBuf;

use lookout_deploy::{GoalStatus, LocalisedPose, NeckGoal, ObjectEstimate, RobotState};
use lookout_proto::{decode, encode, peek_header, DecodeError, Goodbye, Message, MessageKind};

fn golden_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("golden")
}

fn blessing() -> bool {
    std::env::var_os("LOOKOUT_BLESS").is_some_and(|v| v == "1")
}

fn robot_state() -> RobotState {
    let estimate = |x_m, y_m, confidence| ObjectEstimate { x_m, y_m, confidence };
    RobotState {
        stamp_s: 1000.25,
        base: LocalisedPose {
            x_m: 4.5,
            y_m: 3.0,
            yaw_rad: 0.5,
            roll_rad: 0.0,
            pitch_rad: -0.125,
        },
        neck_pan_rad: 0.25,
        neck_tilt_rad: 0.75,
        ball: estimate(1.5, 2.5, 0.875),
        robots: vec![
            estimate(6.0, 1.0, 1.0),
            estimate(2.0, 5.0, 0.5),
            estimate(0.0, 0.0, 0.0),
        ],
    }
}

fn neck_goal() -> NeckGoal {
    NeckGoal {
        stamp_s: 1000.5,
        state_stamp_s: 1000.25,
        pan_rad: 0.5,
        tilt_rad: -0.25,
        status: GoalStatus::Active,
    }
}

/// Checks `message` against its golden file `name.bin` (or writes it when blessing) and its
/// row in the README; returns the golden bytes.
fn golden<M: Message + PartialEq + std::fmt::Debug>(name: &str, message: &M) -> Vec<u8> {
    let path = golden_dir().join(format!("{name}.bin"));
    let bytes = encode(message);
    if blessing() {
        std::fs::write(&path, &bytes).unwrap_or_else(|e| panic!("writing {}: {e}", path.display()));
    }
    let golden = std::fs::read(&path).unwrap_or_else(|e| panic!("reading {} ({e})", path.display()));
    assert_eq!(
        golden, bytes,
        "encoding changed for {name}: if intended, bump PROTOCOL_VERSION, rerun with LOOKOUT_BLESS=1 \
         and update deploy/tests/golden/README.md"
    );
    assert_eq!(
        decode::<M>(&golden).as_ref(),
        Ok(message),
        "{name} decodes to its value"
    );
    let readme = std::fs::read_to_string(golden_dir().join("README.md")).expect("the golden README");
    assert!(
        readme
            .lines()
            .any(|line| line.contains(&format!("`{name}.bin`"))
                && line.contains(&format!("| {} |", golden.len()))),
        "README.md has no row for {name}.bin with size {}",
        golden.len()
    );
    golden
}

#[test]
fn the_messages_match_their_golden_files() {
    let state = golden("robot_state", &robot_state());
    assert_eq!(peek_header(&state).map(|h| h.kind), Ok(MessageKind::NodeInput));
    let goal = golden("neck_goal", &neck_goal());
    assert_eq!(peek_header(&goal).map(|h| h.kind), Ok(MessageKind::NodeOutput));
}

#[test]
fn every_truncation_and_trailing_bytes_are_refused() {
    fn refused<M: Message + std::fmt::Debug>(bytes: &[u8]) {
        for cut in 0..bytes.len() {
            assert_eq!(
                decode::<M>(&bytes[..cut]).unwrap_err(),
                DecodeError::Truncated,
                "cut at {cut}"
            );
        }
        let mut longer = bytes.to_vec();
        longer.extend_from_slice(&[0, 0]);
        assert_eq!(
            decode::<M>(&longer).unwrap_err(),
            DecodeError::TrailingBytes { extra: 2 }
        );
    }
    refused::<RobotState>(&encode(&robot_state()));
    refused::<NeckGoal>(&encode(&neck_goal()));
}

#[test]
fn another_kind_is_refused_by_name() {
    let goal = encode(&neck_goal());
    assert_eq!(
        decode::<RobotState>(&goal),
        Err(DecodeError::WrongKind {
            expected: MessageKind::NodeInput,
            found: MessageKind::NodeOutput
        })
    );
    let bye = encode(&Goodbye {
        worker_id: "w".into(),
        reason: "bye".into(),
    });
    assert!(matches!(
        decode::<NeckGoal>(&bye),
        Err(DecodeError::WrongKind { .. })
    ));
}
