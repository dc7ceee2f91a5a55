//! The ball of a game scene: it rolls with constant deceleration after a kick; over a line it
//! stays where it left the field for `out_of_play_s`, then is put back (SPEC section 12.2):
//! over a touch line `put_back_inside_m` inside at the same x; over a goal line, inside the goal
//! mouth (a goal) on the centre spot, elsewhere `put_back_inside_m` inside at the same y.

use nalgebra::Vector2;

use super::GameSceneConfig;
use crate::field::{clip_to_field, FIELD_LENGTH_M, FIELD_WIDTH_M};

/// The centre spot, m.
const CENTRE_M: Vector2<f64> = Vector2::new(FIELD_LENGTH_M / 2.0, FIELD_WIDTH_M / 2.0);

/// The ball's state.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct GameBall {
    position_m: Vector2<f64>,
    velocity_m_s: Vector2<f64>,
    /// While out of play: the steps left and where the ball is put back.
    out_of_play: Option<(u32, Vector2<f64>)>,
}

impl GameBall {
    /// At rest on the centre spot.
    pub(super) fn at_centre() -> Self {
        Self {
            position_m: CENTRE_M,
            velocity_m_s: Vector2::zeros(),
            out_of_play: None,
        }
    }

    /// The position, m (on the field, also while out of play: where it left the field).
    pub(super) fn position_m(&self) -> Vector2<f64> {
        self.position_m
    }

    /// Whether the ball is in play.
    pub(super) fn in_play(&self) -> bool {
        self.out_of_play.is_none()
    }

    /// A kick: the ball's new velocity, m/s.
    pub(super) fn kick(&mut self, velocity_m_s: Vector2<f64>) {
        self.velocity_m_s = velocity_m_s;
    }

    /// One step: rolls (or waits out of play, then is put back).
    pub(super) fn step(&mut self, cfg: &GameSceneConfig, dt_s: f64) {
        if let Some((steps, put_back_m)) = &mut self.out_of_play {
            *steps = steps.saturating_sub(1);
            if *steps == 0 {
                self.position_m = *put_back_m;
                self.out_of_play = None;
            }
            return;
        }
        let speed_m_s = self.velocity_m_s.norm();
        if speed_m_s == 0.0 {
            return;
        }
        let slower_m_s = (speed_m_s - cfg.ball_deceleration_m_s2 * dt_s).max(0.0);
        // The mean velocity over the step, so a ball stops after exactly v^2 / (2 a) metres.
        let mean_m_s = 0.5 * (speed_m_s + slower_m_s);
        let next_m = self.position_m + self.velocity_m_s * (mean_m_s / speed_m_s * dt_s);
        self.velocity_m_s *= slower_m_s / speed_m_s;
        match put_back_point(cfg, next_m) {
            None => self.position_m = next_m,
            Some(put_back_m) => {
                self.position_m = clip_to_field(next_m);
                self.velocity_m_s = Vector2::zeros();
                let steps = (cfg.out_of_play_s / dt_s).round() as u32;
                self.out_of_play = Some((steps, put_back_m));
                if steps == 0 {
                    self.position_m = put_back_m;
                    self.out_of_play = None;
                }
            }
        }
    }
}

/// Where a ball at `p_m` is put back, `None` while it is on the field.
fn put_back_point(cfg: &GameSceneConfig, p_m: Vector2<f64>) -> Option<Vector2<f64>> {
    let inside = cfg.put_back_inside_m;
    if p_m.x < 0.0 || p_m.x > FIELD_LENGTH_M {
        let in_goal_mouth = (p_m.y - CENTRE_M.y).abs() <= 0.5 * cfg.goal_width_m;
        if in_goal_mouth {
            return Some(CENTRE_M);
        }
        let x_m = if p_m.x < 0.0 { inside } else { FIELD_LENGTH_M - inside };
        return Some(Vector2::new(x_m, p_m.y.clamp(0.0, FIELD_WIDTH_M)));
    }
    if p_m.y < 0.0 || p_m.y > FIELD_WIDTH_M {
        let y_m = if p_m.y < 0.0 { inside } else { FIELD_WIDTH_M - inside };
        return Some(Vector2::new(p_m.x, y_m));
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_kicked_ball_rolls_v_squared_over_2a() {
        let cfg = GameSceneConfig::spec();
        let mut ball = GameBall::at_centre();
        ball.position_m = Vector2::new(1.0, 3.0);
        ball.kick(Vector2::new(3.0, 0.0));
        for _ in 0..100 {
            ball.step(&cfg, 0.1);
        }
        assert!((ball.position_m.x - (1.0 + 9.0 / 1.2)).abs() < 1e-9, "{}", ball.position_m);
        assert!(ball.in_play());
    }

    #[test]
    fn out_balls_wait_3_s_and_are_put_back_by_the_rules() {
        let cfg = GameSceneConfig::spec();
        let put_back = |from: Vector2<f64>, velocity: Vector2<f64>| {
            let mut ball = GameBall::at_centre();
            ball.position_m = from;
            ball.kick(velocity);
            let mut out_steps = 0;
            for _ in 0..200 {
                ball.step(&cfg, 0.1);
                out_steps += usize::from(!ball.in_play());
                assert!(crate::field::is_inside_field(ball.position_m));
            }
            (ball.position_m, out_steps)
        };
        let (touch, steps) = put_back(Vector2::new(3.0, 5.5), Vector2::new(0.0, 2.0));
        assert_eq!((touch, steps), (Vector2::new(3.0, 5.0), 30));
        let (goal, _) = put_back(Vector2::new(8.5, 3.5), Vector2::new(2.0, 0.0));
        assert_eq!(goal, CENTRE_M, "a goal: back to the centre spot");
        let (goal_line, _) = put_back(Vector2::new(0.5, 0.5), Vector2::new(-2.0, 0.0));
        assert_eq!(goal_line, Vector2::new(1.0, 0.5), "beside the goal: 1 m inside, same y");
    }
}
