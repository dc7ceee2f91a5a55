//! The scene of an env's current step, for the renderer: what a picture shows of a
//! [`SoccerEnv`](crate::env::SoccerEnv), built from its public [`EnvView`] (so the env never
//! imports the painter).

use nalgebra::Vector2;

use super::scene::{BallMark, EstimateMark, RobotMark, Scene, ViewHistory};
use crate::camera::BasePose;
use crate::env::EnvView;
use crate::field::NUM_OBSERVED_ROBOTS;

impl EnvView<'_> {
    /// Calls `draw` with the top-down scene of this step (the view history overlaid when kept).
    pub fn with_scene<R>(&self, caption: Option<&str>, draw: impl FnOnce(&Scene) -> R) -> R {
        let (poses, slot_robot, robot_visible) = (self.robots(), self.slot_robot(), self.robot_visible());
        let mark = |pose: &BasePose, visible: bool| RobotMark {
            position_m: Vector2::new(pose.x_m, pose.y_m),
            yaw_rad: pose.yaw_rad,
            visible,
        };
        let robots: [RobotMark; NUM_OBSERVED_ROBOTS] =
            std::array::from_fn(|slot| mark(&poses[slot_robot[slot]], robot_visible[slot]));
        let wm = self.world_model();
        let estimate = |e: &crate::world_model::Estimate| EstimateMark {
            position_m: e.position_m,
            confidence: e.confidence,
        };
        let estimates = [
            estimate(&wm.ball),
            estimate(&wm.robots[0]),
            estimate(&wm.robots[1]),
            estimate(&wm.robots[2]),
        ];
        let view_history = self.maps().map(|m| ViewHistory {
            cells: m.view_history(),
            rows: m.grid().rows,
            cols: m.grid().cols,
        });
        draw(&Scene {
            agent: mark(&poses[0], true),
            robots: &robots,
            ball: BallMark {
                position_m: self.ball_m(),
                visible: self.ball_visible(),
            },
            fov_polygon_m: self.camera_pose().fov_polygon(),
            estimates: &estimates,
            view_history,
            caption,
        })
    }

    /// A caption with the step and the world-model confidences.
    pub fn caption(&self) -> String {
        let wm = self.world_model();
        format!(
            "step {}  ball {:.2}  robots {:.2}",
            self.step_index(),
            wm.ball.confidence,
            wm.mean_robot_confidence()
        )
    }
}
