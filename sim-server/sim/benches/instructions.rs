//! Instruction-count benchmarks (iai-callgrind: each benchmark runs once under valgrind's
//! callgrind, which counts the instructions of the benchmark function alone, setup excluded).
//! Unlike the wall-clock benches beside it (`step.rs`, `camera.rs`), a count does not move with
//! the load of a shared host, so a change of a few percent shows.
//!
//! Every benchmark does `CALLS` units of work, so its count divided by `CALLS` is the cost of
//! one: an env step (a 64-env vector step on the calling thread, as `lookout-worker bench
//! --threads 1` steps them, counted per env), a camera pose, a detection, a world-model
//! update (ball and three robots), or a view-history map update. `make bench-instructions`
//! runs them and compares with `benches/instructions_baseline.txt`.

use std::hint::black_box;
use std::sync::Arc;

use iai_callgrind::{library_benchmark, library_benchmark_group, main};
use lookout_sim::config::{DetectionConfig, MapConfig};
use lookout_sim::{
    episode_rng, uniform, BasePose, Camera, CameraConfig, CameraPose, Detector, EnvConfig, FeatureMaps,
    ObjectClass, Profile, SimRng, VecEnv, WorldModel,
};
use nalgebra::Vector2;

/// Units of work per benchmark: env steps, poses, detections, updates.
const CALLS: usize = 1024;
/// Envs of the vector env; `CALLS / ENVS` vector steps.
const ENVS: usize = 64;
/// Steps taken in the setup before counting, so the world model is past its empty start.
const WARM_STEPS: usize = 200;

/// A vector env of `preset` under `profile`, warmed up, with its actions.
struct Stepping {
    envs: VecEnv,
    actions: Vec<f32>,
}

fn stepping(preset: &str, profile: Profile) -> Stepping {
    let cfg = Arc::new(EnvConfig::preset(preset, profile).unwrap());
    let indices: Vec<u64> = (0..ENVS as u64).collect();
    let mut envs = VecEnv::new(cfg, 0, &indices)
        .unwrap()
        .with_parallel_min_envs(usize::MAX);
    let actions: Vec<f32> = (0..ENVS * envs.action_dim())
        .map(|i| (i as f32 * 0.7).sin())
        .collect();
    for _ in 0..WARM_STEPS {
        envs.step(&actions).unwrap();
    }
    Stepping { envs, actions }
}

#[library_benchmark]
#[bench::thesis_pattern_base(stepping("pattern_base", Profile::Thesis))]
#[bench::reference_pattern_base(stepping("pattern_base", Profile::Reference))]
#[bench::game_pattern_base(stepping("pattern_base", Profile::Game))]
#[bench::thesis_pattern_base_maps(stepping("pattern_base_maps", Profile::Thesis))]
#[bench::reference_pattern_base_maps(stepping("pattern_base_maps", Profile::Reference))]
#[bench::game_pattern_base_maps(stepping("pattern_base_maps", Profile::Game))]
#[bench::game_absolute_history(stepping("absolute_history", Profile::Game))]
fn env_step(mut s: Stepping) -> Stepping {
    for _ in 0..CALLS / ENVS {
        s.envs.step(black_box(&s.actions)).unwrap();
    }
    s
}

/// Random base poses with sway and joint angles in range, as the env draws them (the bounds
/// are rounded, not `TAU` and `FRAC_PI_2`: they are the recorded baseline's inputs).
#[allow(clippy::approx_constant)]
fn poses_and_joints() -> Vec<(BasePose, f64, f64)> {
    let mut rng = episode_rng(1, 2, 3);
    (0..CALLS)
        .map(|_| {
            let base = BasePose {
                x_m: uniform(&mut rng, 0.0, 9.0),
                y_m: uniform(&mut rng, 0.0, 6.0),
                roll_rad: uniform(&mut rng, -0.03, 0.03),
                pitch_rad: uniform(&mut rng, -0.03, 0.03),
                yaw_rad: uniform(&mut rng, 0.0, 6.28),
            };
            (base, uniform(&mut rng, -1.57, 1.57), uniform(&mut rng, 0.0, 1.04))
        })
        .collect()
}

fn pose_inputs() -> (Camera, Vec<(BasePose, f64, f64)>) {
    (Camera::new(&CameraConfig::thesis()), poses_and_joints())
}

#[library_benchmark]
#[bench::urdf(pose_inputs())]
fn camera_pose((camera, inputs): (Camera, Vec<(BasePose, f64, f64)>)) -> f64 {
    inputs
        .iter()
        .map(|(base, pan_rad, tilt_rad)| {
            camera
                .pose(black_box(base), *pan_rad, *tilt_rad)
                .optical_centre_m()
                .x
        })
        .sum()
}

/// The game profile's detector, poses, an object in front of each camera and a stream.
struct Detecting {
    detector: Detector,
    poses: Vec<(CameraPose, Vector2<f64>)>,
    rng: SimRng,
}

fn detecting() -> Detecting {
    let camera = Camera::new(&CameraConfig::thesis());
    let poses = poses_and_joints()
        .iter()
        .map(|(base, pan_rad, tilt_rad)| {
            let pose = camera.pose(base, *pan_rad, *tilt_rad);
            let ahead_m = (pose.optical_centre_m() + pose.optical_axis() * 2.0).xy();
            (pose, ahead_m)
        })
        .collect();
    Detecting {
        detector: Detector::new(&DetectionConfig::game()),
        poses,
        rng: episode_rng(4, 5, 6),
    }
}

#[library_benchmark]
#[bench::game(detecting())]
fn detection(mut d: Detecting) -> usize {
    let Detecting { detector, poses, rng } = &mut d;
    poses
        .iter()
        .filter_map(|(pose, p_m)| detector.detect(pose, None, ObjectClass::Robot, black_box(*p_m), 1.0, rng))
        .count()
}

/// Sightings of the ball and three robots per update: seen in one step of three.
fn sightings() -> (WorldModel, Vec<[Option<Vector2<f64>>; 4]>) {
    let seen = |i: usize, j: usize| ((i + j) % 3 == 0).then(|| Vector2::new(i as f64 * 0.01, j as f64));
    (
        WorldModel::default(),
        (0..CALLS).map(|i| [0, 1, 2, 3].map(|j| seen(i, j))).collect(),
    )
}

#[library_benchmark]
#[bench::ball_and_robots(sightings())]
fn world_model_update((mut wm, seen): (WorldModel, Vec<[Option<Vector2<f64>>; 4]>)) -> WorldModel {
    for [ball, robots @ ..] in &seen {
        wm.ball.update(0.01, black_box(*ball));
        for (estimate, robot) in wm.robots.iter_mut().zip(robots) {
            estimate.update(0.01, black_box(*robot));
        }
    }
    wm
}

/// The thesis' view history and the field-of-view footprints of random poses.
fn footprints() -> (FeatureMaps, Vec<[Vector2<f64>; 4]>) {
    let maps = FeatureMaps::new(&MapConfig {
        enabled: true,
        ..MapConfig::default()
    });
    let (camera, inputs) = pose_inputs();
    let fovs = inputs
        .iter()
        .map(|(b, pan, tilt)| camera.pose(b, *pan, *tilt).fov_polygon())
        .collect();
    (maps, fovs)
}

#[library_benchmark]
#[bench::thesis(footprints())]
fn map_update((mut maps, fovs): (FeatureMaps, Vec<[Vector2<f64>; 4]>)) -> FeatureMaps {
    for fov in &fovs {
        maps.update_view(black_box(fov));
    }
    maps
}

library_benchmark_group!(name = step; benchmarks = env_step);
library_benchmark_group!(
    name = components;
    benchmarks = camera_pose, detection, world_model_update, map_update
);
main!(library_benchmark_groups = step, components);
