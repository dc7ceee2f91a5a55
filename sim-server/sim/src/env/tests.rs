//! The detection model inside the env (SPEC section 12.1): the world model, the reward's
//! visibility terms and the blur take what the step actually did.

use std::sync::Arc;

use nalgebra::{Vector2, Vector3};

use super::*;
use crate::baselines::BaselineKind;
use crate::config::Profile;
use crate::detection::Detector;

/// The game profile's `position_base` with `edit` applied, `steps` steps per episode.
fn game_config(steps: u32, edit: impl FnOnce(&mut EnvConfig)) -> Arc<EnvConfig> {
    let mut cfg = EnvConfig::preset("position_base", Profile::Game).unwrap();
    cfg.episode_steps = steps;
    edit(&mut cfg);
    cfg.validate().unwrap();
    Arc::new(cfg)
}

/// Plays one episode of `env` with the random baseline seeded `seed`; `on_step` sees the
/// action, the neck (pan, tilt) in radians before the step, the outcome and the env after it.
fn play_random(env: &mut SoccerEnv, seed: u64, mut on_step: impl FnMut(&[f32; 2], (f64, f64), f64, &SoccerEnv)) {
    let mut policy = BaselineKind::Random.policy(episode_rng(seed, 0, 0));
    let mut obs = vec![0.0; env.layout().dim()];
    let mut action = [0.0f32; 2];
    loop {
        policy.act(&env.view(), &mut action);
        let before = env.view().neck_rad();
        let outcome = env.step(&action, ObservationOut { vec: &mut obs, maps: None });
        on_step(&action, before, outcome.reward, env);
        if outcome.done() {
            break;
        }
    }
}

/// Range, metres, from the optical centre of `pose` to the ground point `p_m`.
fn range_m(pose: &CameraPose, p_m: Vector2<f64>) -> f64 {
    (Vector3::new(p_m.x, p_m.y, 0.0) - pose.optical_centre_m()).norm()
}

#[test]
fn the_world_model_and_the_reward_take_objects_from_detections_only() {
    // Nothing is ever detected: objects in view must not raise a confidence or earn reward.
    let cfg = game_config(2000, |c| {
        c.detection.ball_max_probability = 0.0;
        c.detection.robot_max_probability = 0.0;
        c.detection.false_positive_probability = 0.0;
    });
    let mut env = SoccerEnv::new(cfg, Arc::from(vec![]), 3, 0).unwrap();
    let (mut ball_in_view, mut robots_in_view) = (0, 0);
    play_random(&mut env, 3, |_, _, reward, env| {
        let ep = &env.episode;
        ball_in_view += usize::from(ep.ball_visible);
        robots_in_view += ep.robot_visible.iter().filter(|&&v| v).count();
        assert!(!ep.ball_detected && ep.robot_detected == [false; NUM_OBSERVED_ROBOTS]);
        assert_eq!(ep.world_model.ball.confidence, 0.0, "ball confidence without a detection");
        assert!(ep.world_model.robots.iter().all(|e| e.confidence == 0.0), "robot confidence without a detection");
        assert_eq!(reward, 0.0, "the visibility terms count detections");
    });
    assert!(ball_in_view > 100 && robots_in_view > 300, "in view: ball {ball_in_view}, robots {robots_in_view} steps");
    let summary = env.episode_summary();
    assert!(summary.ball_visible_fraction > 0.05 && summary.mean_robot_confidence == 0.0);
    assert_eq!((summary.ball_localised_fraction, summary.robots_localised_fraction), (0.0, 0.0));
}

#[test]
fn blur_follows_the_joint_velocity_at_the_frame_and_each_robot_keeps_its_own_estimate() {
    // The random head often asks for more than the joints can do: the blur must come from the
    // joints' velocity at the frame (the end of the step), not from the commanded jump, nor be
    // absent. Detections are compared with the probabilities each
    // hypothesis implies (4 sigma).
    // A longer exposure than the Wolfgang's, so that the random head's jitter blurs often.
    let cfg = game_config(4000, |c| {
        c.detection.false_positive_probability = 0.0;
        c.detection.exposure_s = 0.010;
    });
    let detector = Detector::new(&cfg.detection);
    let limits = Camera::new(&cfg.camera).limits();
    // (detections, then per hypothesis [at the frame, commanded, still]: sum p, sum p (1 - p)).
    let mut detected = 0.0;
    let mut expected = [(0.0, 0.0); 3];
    let mut add = |class: ObjectClass, range_m: f64, speeds: [f64; 3], hit: bool| {
        detected += f64::from(u8::from(hit));
        for (e, w) in expected.iter_mut().zip(speeds) {
            let p = detector.probability(class, range_m, w);
            *e = (e.0 + p, e.1 + p * (1.0 - p));
        }
    };
    for game in 0..3 {
        let mut env = SoccerEnv::new(Arc::clone(&cfg), Arc::from(vec![]), 11, game).unwrap();
        play_random(&mut env, 11 + game, |action, before, _, env| {
            let ep = &env.episode;
            let [pan_rad_s, tilt_rad_s] = ep.neck.velocity_rad_s();
            let at_frame = pan_rad_s.hypot(tilt_rad_s);
            let (pan_target, tilt_target) = (limits.pan_rad(unit_action(action[0])), limits.tilt_rad(unit_action(action[1])));
            let commanded = (pan_target - before.0).hypot(tilt_target - before.1) / cfg.dt_s;
            assert!(pan_rad_s.abs() <= 8.17 + 1e-9 && tilt_rad_s.abs() <= 8.17 + 1e-9);
            let speeds = [at_frame, commanded, 0.0];
            let pose = &ep.camera_pose;
            if ep.ball_visible {
                add(ObjectClass::Ball, range_m(pose, ep.ball_m), speeds, ep.ball_detected);
            }
            for (slot, &robot) in ep.slot_robot.iter().enumerate() {
                let p_m = Vector2::new(ep.robots[robot].x_m, ep.robots[robot].y_m);
                if ep.robot_visible[slot] {
                    add(ObjectClass::Robot, range_m(pose, p_m), speeds, ep.robot_detected[slot]);
                }
                if ep.robot_detected[slot] {
                    let estimate = &ep.world_model.robots[slot];
                    let sigma_m = detector.position_sigma_m(range_m(pose, p_m));
                    assert_eq!(estimate.confidence, 1.0);
                    assert!((estimate.position_m - p_m).norm() < 6.0 * sigma_m, "slot {slot}'s detection is its own robot's");
                } else {
                    assert!(ep.world_model.robots[slot].confidence < 1.0);
                }
            }
        });
    }
    let z = |(sum_p, var): (f64, f64)| (detected - sum_p) / var.sqrt();
    let [at_frame, commanded, still] = expected.map(z);
    assert!(at_frame.abs() < 4.0, "joint velocity at the frame: z = {at_frame:.1} ({detected} detections, {:.0} expected)", expected[0].0);
    assert!(commanded > 10.0, "the commanded jump would blur more: z = {commanded:.1}");
    assert!(still < -10.0, "a still camera would detect more: z = {still:.1}");
}

#[test]
fn the_joint_velocity_is_env_state_that_a_reset_clears() {
    let cfg = game_config(50, |_| {});
    let mut env = SoccerEnv::new(cfg, Arc::from(vec![]), 2, 0).unwrap();
    let mut obs = vec![0.0; env.layout().dim()];
    env.reset(ObservationOut { vec: &mut obs, maps: None }).unwrap();
    assert_eq!(env.view().neck_velocity_rad_s(), [0.0, 0.0]);
    env.step(&[1.0, 1.0], ObservationOut { vec: &mut obs, maps: None });
    // From rest, 0.1 s at 14 rad/s^2 on both joints.
    let [pan, tilt] = env.view().neck_velocity_rad_s();
    assert!((pan - 1.4).abs() < 1e-12 && (tilt - 1.4).abs() < 1e-12, "{pan} {tilt}");
    env.step(&[1.0, 1.0], ObservationOut { vec: &mut obs, maps: None });
    assert!((env.view().neck_velocity_rad_s()[0] - 2.8).abs() < 1e-12);
    env.reset(ObservationOut { vec: &mut obs, maps: None }).unwrap();
    assert_eq!(env.view().neck_velocity_rad_s(), [0.0, 0.0]);
    assert_eq!(env.view().neck_rad(), (0.0, 0.0));
}

#[test]
fn a_phantom_is_taken_as_the_ball_but_earns_nothing_and_is_not_localised() {
    let cfg = game_config(1000, |c| {
        c.detection.ball_max_probability = 0.0;
        c.detection.robot_max_probability = 0.0;
        c.detection.false_positive_probability = 1.0;
    });
    let mut env = SoccerEnv::new(cfg, Arc::from(vec![]), 5, 0).unwrap();
    let mut phantom_steps = 0;
    play_random(&mut env, 5, |_, _, reward, env| {
        let ep = &env.episode;
        let ball = &ep.world_model.ball;
        if ball.confidence == 1.0 {
            phantom_steps += 1;
            assert!(ep.camera_pose.is_visible(ball.position_m), "a phantom lies in view");
        }
        assert!(!ep.ball_detected && reward == 0.0, "a phantom is not a detection of the ball");
    });
    assert!(phantom_steps > 900, "a phantom almost every step: {phantom_steps} of 1000");
    let summary = env.episode_summary();
    assert!(summary.mean_ball_confidence > 0.9);
    assert!(summary.ball_localised_fraction < 0.2, "phantoms are rarely within 0.5 m of the ball");
}
