//! The RoboCup KidSize 9 m x 6 m field layout as tiny-skia paths in field metres.
//!
//! Dimensions follow the RoboCup Humanoid KidSize rules: goal area 1 m x 3 m, penalty area
//! 2 m x 5 m, penalty marks 1.5 m from the goal line, centre circle 1.5 m in diameter, goals
//! 2.6 m wide and 0.6 m deep (behind the goal line, outside the field rectangle).

use tiny_skia::{Path, PathBuilder, Rect};

use crate::field::{FIELD_LENGTH_M, FIELD_WIDTH_M};

/// Width of the painted field lines, metres (KidSize rules: 5 cm).
pub(super) const LINE_WIDTH_M: f32 = 0.05;
/// Depth of a goal behind the goal line, metres.
const GOAL_DEPTH_M: f32 = 0.6;

const LENGTH_M: f32 = FIELD_LENGTH_M as f32;
const WIDTH_M: f32 = FIELD_WIDTH_M as f32;
const CENTRE_CIRCLE_RADIUS_M: f32 = 0.75;
const GOAL_AREA_DEPTH_M: f32 = 1.0;
const GOAL_AREA_WIDTH_M: f32 = 3.0;
const PENALTY_AREA_DEPTH_M: f32 = 2.0;
const PENALTY_AREA_WIDTH_M: f32 = 5.0;
const PENALTY_MARK_DISTANCE_M: f32 = 1.5;
const GOAL_WIDTH_M: f32 = 2.6;
/// Radius of the dots drawn for the penalty and centre marks, metres.
const MARK_RADIUS_M: f32 = 0.06;

/// The static parts of the field, built once per renderer.
pub(super) struct FieldPaths {
    /// Outline, halfway line, centre circle, goal and penalty areas (to stroke).
    pub(super) lines: Path,
    /// Centre mark and both penalty marks (to fill).
    pub(super) marks: Path,
    /// Both goals as rectangles behind the goal lines (to fill and stroke).
    pub(super) goals: Path,
}

impl FieldPaths {
    /// Builds the field layout.
    pub(super) fn new() -> Self {
        Self {
            lines: lines(),
            marks: marks(),
            goals: goals(),
        }
    }
}

fn lines() -> Path {
    let mut pb = PathBuilder::new();
    pb.push_rect(rect(0.0, 0.0, LENGTH_M, WIDTH_M));
    pb.move_to(LENGTH_M / 2.0, 0.0);
    pb.line_to(LENGTH_M / 2.0, WIDTH_M);
    pb.push_circle(LENGTH_M / 2.0, WIDTH_M / 2.0, CENTRE_CIRCLE_RADIUS_M);
    for (depth_m, width_m) in [
        (GOAL_AREA_DEPTH_M, GOAL_AREA_WIDTH_M),
        (PENALTY_AREA_DEPTH_M, PENALTY_AREA_WIDTH_M),
    ] {
        let bottom_m = (WIDTH_M - width_m) / 2.0;
        pb.push_rect(rect(0.0, bottom_m, depth_m, width_m));
        pb.push_rect(rect(LENGTH_M - depth_m, bottom_m, depth_m, width_m));
    }
    pb.finish().expect("the field lines are a non-empty path")
}

fn marks() -> Path {
    let mut pb = PathBuilder::new();
    for x_m in [
        PENALTY_MARK_DISTANCE_M,
        LENGTH_M / 2.0,
        LENGTH_M - PENALTY_MARK_DISTANCE_M,
    ] {
        pb.push_circle(x_m, WIDTH_M / 2.0, MARK_RADIUS_M);
    }
    pb.finish().expect("the field marks are a non-empty path")
}

fn goals() -> Path {
    let mut pb = PathBuilder::new();
    let bottom_m = (WIDTH_M - GOAL_WIDTH_M) / 2.0;
    pb.push_rect(rect(-GOAL_DEPTH_M, bottom_m, GOAL_DEPTH_M, GOAL_WIDTH_M));
    pb.push_rect(rect(LENGTH_M, bottom_m, GOAL_DEPTH_M, GOAL_WIDTH_M));
    pb.finish().expect("the goals are a non-empty path")
}

fn rect(x_m: f32, y_m: f32, w_m: f32, h_m: f32) -> Rect {
    Rect::from_xywh(x_m, y_m, w_m, h_m).expect("field rectangles have a positive size")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_spans_the_field_and_the_goals() {
        let paths = FieldPaths::new();
        let lines = paths.lines.bounds();
        assert_eq!(
            (lines.left(), lines.top(), lines.right(), lines.bottom()),
            (0.0, 0.0, 9.0, 6.0)
        );
        let goals = paths.goals.bounds();
        assert_eq!((goals.left(), goals.right()), (-GOAL_DEPTH_M, 9.0 + GOAL_DEPTH_M));
        assert!((goals.top() - 1.7).abs() < 1e-6 && (goals.bottom() - 4.3).abs() < 1e-6);
    }
}
