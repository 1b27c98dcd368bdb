//! Obstacle extraction speed on a full-resolution 640x480 frame (floor, a table and a wall),
//! at full resolution and at the thesis's decimation of 10; at full resolution also without
//! merging each column's returns.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use nalgebra::Vector3;
use rollator::config::{CameraMount, DepthCamera, PerceptionConfig, PinholeIntrinsics};
use rollator::geometry::GRAVITY_M_PER_S2;
use rollator::perception::ObstacleExtractor;
use rollator::sensors::{AccelSample, DepthImage};

fn camera() -> DepthCamera {
    DepthCamera {
        intrinsics: PinholeIntrinsics {
            width_px: 640,
            height_px: 480,
            fx_px: 585.0,
            fy_px: 585.0,
            cx_px: 319.5,
            cy_px: 239.5,
        },
        min_range_m: 0.8,
        max_range_m: 4.0,
    }
}

/// A camera pitched 5 degrees down over a floor with a wall 3 m ahead and a table at 0.74 m,
/// with a few holes (no return) so that every branch of the loop runs.
fn scene(mount: &CameraMount) -> (DepthImage, AccelSample) {
    let pose = mount.walker_from_camera();
    let o = pose.translation.vector;
    let mut img = DepthImage::new(640, 480);
    for v in 0..480 {
        for u in 0..640 {
            let r = pose.rotation
                * Vector3::new((u as f64 - 319.5) / 585.0, (v as f64 - 239.5) / 585.0, 1.0);
            let mut t = f64::INFINITY;
            if r.z < 0.0 {
                t = t.min(-o.z / r.z);
            }
            if r.x > 0.0 {
                t = t.min((3.4 - o.x) / r.x);
            }
            let s = (0.74 - o.z) / r.z;
            let p = o + s * r;
            if s > 0.0 && (1.5..2.5).contains(&p.x) && p.y.abs() < 0.6 {
                t = t.min(s);
            }
            if t.is_finite() && (u * 7 + v * 13) % 50 != 0 {
                img.metres[v * 640 + u] = t as f32;
            }
        }
    }
    let accel = AccelSample {
        t: 0.0,
        specific_force: pose.rotation.inverse() * Vector3::new(0.0, 0.0, GRAVITY_M_PER_S2),
    };
    (img, accel)
}

fn bench(c: &mut Criterion) {
    let mount = CameraMount {
        height_m: 0.495,
        ahead_of_rear_axle_m: 0.41,
        left_of_centre_m: 0.0,
        pitch_down_rad: 5f64.to_radians(),
        yaw_left_rad: 0.0,
        roll_rad: 0.0,
    };
    let (img, accel) = scene(&mount);
    let level = CameraMount {
        pitch_down_rad: 0.0,
        ..mount
    };
    for (decimation, merge_m) in [(1, 0.02), (1, 0.0), (10, 0.02)] {
        let config = PerceptionConfig {
            decimation,
            merge_m,
            ..PerceptionConfig::default()
        };
        let mut ex =
            ObstacleExtractor::new(&camera(), level.walker_from_camera(), &config).unwrap();
        let name = format!("extract 640x480 decimation {decimation}, merge_m {merge_m}");
        c.bench_function(&name, |b| {
            b.iter(|| {
                let s = ex.extract(black_box(&img), Some(&accel)).unwrap();
                black_box(s.points.len())
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
