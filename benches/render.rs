//! Depth + RGB of the demo room (floor, three walls, two boxes, four tags) at 640x480, one core.

use criterion::{criterion_group, criterion_main, Criterion};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rollator::config::{load_toml, KinectCalibration};
use rollator::geometry::Pose2;
use rollator::sim::kinect::{test_scenes, KinectRenderer, RenderOptions};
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

criterion_group!(benches, render);
criterion_main!(benches);
