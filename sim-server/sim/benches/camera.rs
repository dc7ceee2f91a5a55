//! Camera hot paths: forward kinematics, visibility of the four observed objects, and the
//! projected field of view, on the default (Wolfgang-OP URDF) chain with a swaying base.

use criterion::{criterion_group, criterion_main, Criterion};
use lookout_sim::{BasePose, Camera, CameraConfig};
use nalgebra::Vector2;
use std::hint::black_box;

fn camera_benches(c: &mut Criterion) {
    let camera = Camera::new(&CameraConfig::default());
    let base = BasePose {
        x_m: 4.5,
        y_m: 3.0,
        roll_rad: 0.01,
        pitch_rad: -0.02,
        yaw_rad: 0.7,
    };
    let (pan_rad, tilt_rad) = (0.4, 0.5);
    let objects = [
        Vector2::new(6.0, 4.0),
        Vector2::new(1.0, 1.0),
        Vector2::new(5.0, 5.5),
        Vector2::new(8.0, 3.0),
    ];
    c.bench_function("camera/pose", |b| {
        b.iter(|| camera.pose(black_box(&base), black_box(pan_rad), black_box(tilt_rad)))
    });
    let pose = camera.pose(&base, pan_rad, tilt_rad);
    c.bench_function("camera/is_visible_x4", |b| {
        b.iter(|| black_box(&objects).map(|p| black_box(&pose).is_visible(p)))
    });
    c.bench_function("camera/fov_polygon", |b| {
        b.iter(|| black_box(&pose).fov_polygon())
    });
}

criterion_group!(benches, camera_benches);
criterion_main!(benches);
