//! Depth + RGB of the demo room (floor, three walls, two boxes, four tags) at 640x480, one core,
//! and of the built-in obstacle course from its route start (the 33 ms frame budget), at full
//! resolution and at depth decimation 4 (what closed-loop trials render).

use criterion::{criterion_group, criterion_main, Criterion};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rollator::config::Calibration;
use rollator::config::{load_toml, KinectCalibration};
use rollator::geometry::Pose2;
use rollator::sim::kinect::{test_scenes, KinectRenderer, RenderOptions};
use rollator::sim::world::World;
use std::hint::black_box;
use std::path::Path;

fn render(c: &mut Criterion) {
    let calib: KinectCalibration =
        load_toml(&Path::new(env!("CARGO_MANIFEST_DIR")).join("calibration/kinect.toml"))
            .expect("calibration/kinect.toml");
    let renderer = KinectRenderer::new(&calib, RenderOptions::default()).expect("default options");
    let scene = test_scenes::demo_room();
    let cam = renderer.world_from_camera(&Pose2::new(0.0, 0.0, 0.0));
    let rgb_cam = renderer.world_from_rgb_camera(&cam);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut group = c.benchmark_group("kinect_640x480");
    group.sample_size(20);
    group.bench_function("depth", |b| {
        b.iter(|| black_box(renderer.render_depth(&scene, &cam, &mut rng)))
    });
    group.bench_function("rgb", |b| {
        b.iter(|| black_box(renderer.render_rgb(&scene, &rgb_cam, &mut rng)))
    });
    group.bench_function("depth_and_rgb", |b| {
        b.iter(|| {
            let d = renderer.render_depth(&scene, &cam, &mut rng);
            let c = renderer.render_rgb(&scene, &rgb_cam, &mut rng);
            black_box((d, c))
        })
    });
    // The renderer's own cost: one plane, almost nothing for the scene to do.
    let wall = test_scenes::ShapeScene::wall_at_x(3.0);
    group.bench_function("depth_and_rgb_one_wall", |b| {
        b.iter(|| {
            let d = renderer.render_depth(&wall, &cam, &mut rng);
            let c = renderer.render_rgb(&wall, &rgb_cam, &mut rng);
            black_box((d, c))
        })
    });
    group.finish();
}

/// The real workload: the obstacle course through the built-in calibration's level Kinect,
/// from the route's start (looking up the lane along the wall, long rays) and from a pose a few
/// metres along the route.
fn obstacle_course(c: &mut Criterion) {
    let world = World::builtin("obstacle-course").expect("built-in world");
    let renderer = KinectRenderer::new(&Calibration::builtin().kinect, RenderOptions::default())
        .expect("default options");
    let start = world.route().start;
    let along = {
        let w = world.route().waypoints[0];
        let d = (w - start.translation()).normalize() * 3.0;
        Pose2::new(start.x + d.x, start.y + d.y, d.y.atan2(d.x))
    };
    // Only the pixels a perception at decimation 4 reads (every 4th row and column).
    let mut decimated = RenderOptions::default();
    decimated.depth.decimation = 4;
    let renderer_k4 =
        KinectRenderer::new(&Calibration::builtin().kinect, decimated).expect("decimation 4");
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut group = c.benchmark_group("obstacle_course_640x480");
    group.sample_size(20);
    for (name, pose) in [("start", start), ("along", along)] {
        let cam = renderer.world_from_camera(&pose);
        let rgb_cam = renderer.world_from_rgb_camera(&cam);
        group.bench_function(format!("obstacle-course depth {name}"), |b| {
            b.iter(|| black_box(renderer.render_depth(&world, &cam, &mut rng)))
        });
        group.bench_function(format!("obstacle-course depth decimation 4 {name}"), |b| {
            b.iter(|| black_box(renderer_k4.render_depth(&world, &cam, &mut rng)))
        });
        group.bench_function(format!("obstacle-course depth+rgb {name}"), |b| {
            b.iter(|| {
                let d = renderer.render_depth(&world, &cam, &mut rng);
                let c = renderer.render_rgb(&world, &rgb_cam, &mut rng);
                black_box((d, c))
            })
        });
    }
    group.finish();
}

criterion_group!(benches, render, obstacle_course);
criterion_main!(benches);
