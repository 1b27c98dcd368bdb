//! One Kinect frame of rays (640 x 480) cast into the obstacle course from two walker poses.
//! Budget: the renderer casts about 600,000 rays per frame (depth + RGB) within 33 ms on one core,
//! i.e. well under 50 ns per ray.

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use nalgebra::{Point3, Vector3};
use rollator::config::Calibration;
use rollator::geometry::{pose3_from_pose2, Pose2};
use rollator::sim::scene::Scene;
use rollator::sim::world::World;

/// Unit ray directions (world frame) of every depth pixel, and the camera centre.
fn fan(pose: Pose2) -> (Point3<f64>, Vec<Vector3<f64>>) {
    let cal = Calibration::builtin();
    let k = &cal.kinect.depth.intrinsics;
    let world_from_camera = pose3_from_pose2(&pose) * cal.kinect.mount.walker_from_camera();
    let origin = world_from_camera * Point3::origin();
    let mut dirs = Vec::with_capacity((k.width_px * k.height_px) as usize);
    for v in 0..k.height_px {
        for u in 0..k.width_px {
            let d = Vector3::new(
                (u as f64 - k.cx_px) / k.fx_px,
                (v as f64 - k.cy_px) / k.fy_px,
                1.0,
            );
            dirs.push(world_from_camera.rotation * d.normalize());
        }
    }
    (origin, dirs)
}

fn bench(c: &mut Criterion) {
    let world = World::builtin("obstacle-course").expect("built-in world");
    let mut g = c.benchmark_group("raycast");
    for (name, pose) in [
        // At the door, looking up the west lane along the wall (long rays).
        ("door", world.route().start),
        // In the inner lane, looking along the island and its chairs toward the ring.
        ("inner-lane", Pose2::new(2.75, 2.65, 0.0)),
    ] {
        let (origin, dirs) = fan(pose);
        g.throughput(Throughput::Elements(dirs.len() as u64));
        g.bench_function(format!("640x480-{name}"), |b| {
            b.iter(|| {
                let mut sum = 0.0;
                for d in &dirs {
                    if let Some(h) = world.raycast(&origin, d, 10.0) {
                        sum += h.distance;
                    }
                }
                black_box(sum)
            })
        });
        // The same rays an image column at a time through `Scene::raycast_batch` (a level
        // camera's column is one vertical plane: the coherent path).
        let (w, h) = (640, dirs.len() / 640);
        let columns: Vec<Vec<Vector3<f64>>> = (0..w)
            .map(|u| (0..h).map(|v| dirs[v * w + u]).collect())
            .collect();
        let mut out = vec![None; h];
        g.bench_function(format!("640x480-{name}-columns"), |b| {
            b.iter(|| {
                let mut sum = 0.0;
                for col in &columns {
                    world.raycast_batch(&origin, col, 10.0, &mut out);
                    sum += out.iter().flatten().map(|h| h.distance).sum::<f64>();
                }
                black_box(sum)
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
