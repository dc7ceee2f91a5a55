//! Inference latency per step of the 64-64 MLP policy (`tests/fixtures/position_history.onnx`)
//! with tract at batch 1 (target: at most 20 us), and one whole control step of the node:
//! observation from a snapshot, policy, neck goal.

use criterion::{criterion_group, criterion_main, Criterion};
use lookout_deploy::{EnvSpecLike, Policy};
use lookout_sim::BasePose;
use lookout_sim::ObservationOut;
use lookout_sim::Profile;
use lookout_sim::WorldModel;
use lookout_sim::{HeadBridge, RobotSnapshot};

const MODEL: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/fixtures/position_history.onnx"
);

fn policy(c: &mut Criterion) {
    let spec = EnvSpecLike::for_preset("position_history", Profile::Thesis).unwrap();
    let mut policy = Policy::load(MODEL, &spec).unwrap();
    let obs: Vec<f32> = (0..spec.obs_dim()).map(|i| (i as f32 * 0.37) % 1.0).collect();
    c.bench_function("policy_act_mlp_64x64", |b| {
        b.iter(|| policy.act(std::hint::black_box(&obs)).unwrap()[0])
    });

    let mut bridge = HeadBridge::new(spec.config());
    let snapshot = RobotSnapshot {
        agent: BasePose {
            x_m: 4.0,
            y_m: 2.0,
            yaw_rad: 0.5,
            ..BasePose::default()
        },
        neck_pan_rad: 0.2,
        neck_tilt_rad: 0.4,
        world_model: WorldModel::default(),
    };
    let mut obs = vec![0.0; spec.obs_dim()];
    c.bench_function("node_step_observe_act_goal", |b| {
        b.iter(|| {
            bridge.observe(
                &snapshot,
                ObservationOut {
                    vec: &mut obs,
                    maps: None,
                },
            );
            let action = policy.act(&obs).unwrap();
            let goal = bridge.neck_goal_rad(&snapshot, action);
            bridge.record_action(action);
            goal
        })
    });
}

criterion_group!(benches, policy);
criterion_main!(benches);
