//! Hot-path benchmarks: one env step (with and without maps), the view-history map update,
//! and a 64-env vector step on one thread.

use std::hint::black_box;
use std::sync::Arc;

use criterion::{criterion_group, criterion_main, Criterion};
use lookout_sim::config::MapConfig;
use lookout_sim::{EnvConfig, Profile};
use lookout_sim::{ObservationOut, SoccerEnv};
use lookout_sim::FeatureMaps;
use lookout_sim::VecEnv;
use nalgebra::Vector2;

fn env_step(c: &mut Criterion, preset: &str) {
    let cfg = Arc::new(EnvConfig::preset(preset, Profile::Thesis).unwrap());
    let mut env = SoccerEnv::new(cfg, Arc::from(vec![]), 0, 0).unwrap();
    let mut obs = vec![0.0; env.layout().dim()];
    let mut maps = vec![0; env.map_len()];
    let action = vec![0.3f32; env.action_dim()];
    c.bench_function(&format!("env_step/{preset}"), |b| {
        b.iter(|| {
            let out = ObservationOut {
                vec: &mut obs,
                maps: (!maps.is_empty()).then_some(&mut maps[..]),
            };
            if env.step(black_box(&action), out).done() {
                let out = ObservationOut {
                    vec: &mut obs,
                    maps: (!maps.is_empty()).then_some(&mut maps[..]),
                };
                env.reset(out).unwrap();
            }
        })
    });
}

fn steps(c: &mut Criterion) {
    env_step(c, "pattern_base");
    env_step(c, "position_history");
    env_step(c, "absolute_base");
    env_step(c, "pattern_base_maps");
}

fn map_update(c: &mut Criterion) {
    let mut maps = FeatureMaps::new(&MapConfig {
        enabled: true,
        ..MapConfig::default()
    });
    let fov = [
        Vector2::new(3.0, 2.0),
        Vector2::new(7.5, 0.5),
        Vector2::new(8.5, 5.5),
        Vector2::new(3.2, 4.0),
    ];
    c.bench_function("view_history_update", |b| {
        b.iter(|| maps.update_view(black_box(&fov)))
    });
}

fn vector_step(c: &mut Criterion) {
    let cfg = Arc::new(EnvConfig::preset("pattern_base", Profile::Thesis).unwrap());
    let pool = Arc::new(rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap());
    let indices: Vec<u64> = (0..64).collect();
    let mut v = VecEnv::new(cfg, 0, &indices)
        .unwrap()
        .with_thread_pool(Arc::clone(&pool));
    let actions = vec![0.1f32; 64 * 4];
    c.bench_function("vec_env_step/pattern_base/64_envs/1_thread", |b| {
        b.iter(|| pool.install(|| v.step(&actions).unwrap()))
    });
}

criterion_group!(benches, steps, map_update, vector_step);
criterion_main!(benches);
