//! One full braking-pipeline step on a full-resolution 640x480 depth frame: point cloud, height
//! band, dead reckoning, grid update with visibility, decisions and the controller.
//! The frame is the simulated Kinect's view down the obstacle course's first passage; then the
//! shipped recording's frames in order, with and without merging a column's returns.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use rand::SeedableRng;
use rollator::config::{ControllerKind, LoadedConfig};
use rollator::dataset::Dataset;
use rollator::geometry::Pose2;
use rollator::pipeline::{FrameInput, Pipeline};
use rollator::sensors::{DepthFrame, EncoderReading};
use rollator::sim::kinect::{KinectRenderer, RenderOptions};
use rollator::sim::world::World;
use std::time::{Duration, Instant};

fn bench(c: &mut Criterion) {
    let loaded = LoadedConfig::builtin();
    let world = World::builtin("obstacle-course").expect("built-in world");
    let renderer = KinectRenderer::new(&loaded.calibration.kinect, RenderOptions::default())
        .expect("renderer");
    let start = Pose2::new(0.72, 0.7, std::f64::consts::FRAC_PI_2);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let image = renderer.render_depth(&world, &renderer.world_from_camera(&start), &mut rng);
    let valid = image.metres.iter().filter(|d| **d > 0.0).count();
    for controller in [ControllerKind::OpenLoop, ControllerKind::ClosedLoop] {
        let mut config = loaded.run.clone();
        config.control.controller = controller;
        let mut pipeline = Pipeline::new(&config, &loaded.calibration, start).expect("pipeline");
        let mut frame = DepthFrame {
            t: 0.0,
            image: image.clone(),
        };
        let mut count = 0i64;
        let mut t = 0.0;
        let mut first = true;
        let name = format!(
            "pipeline step, 640x480 frame ({valid} valid pixels), {}",
            controller.name()
        );
        c.bench_function(&name, |b| {
            b.iter(|| {
                // Walking at 1 m/s: 13 counts of 2.5 mm per 33 ms frame.
                t += 1.0 / 30.0;
                count += 13;
                frame.t = t;
                let readings = [EncoderReading {
                    t,
                    left: if first { 0 } else { count },
                    right: if first { 0 } else { count },
                }];
                first = false;
                pipeline.step(&FrameInput::depth(t, &frame, &readings, None))
            })
        });
    }
}

/// The shipped recording's 80 frames in order (a walk into a corner, walls filling the view at
/// the end): one iteration is one step; a fresh pipeline at the start of every pass.
fn recorded(c: &mut Criterion) {
    let ds = Dataset::open(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/datasets/corner-dusty"
    ))
    .expect("the shipped recording");
    let frames: Vec<DepthFrame> = (0..ds.depth_index().len())
        .map(|i| ds.load_depth(i).expect("a depth frame"))
        .collect();
    let encoders = ds.encoder_readings();
    let loaded = LoadedConfig::builtin();
    for merge_m in [loaded.run.perception.merge_m, 0.0] {
        let mut config = loaded.run.clone();
        config.perception.merge_m = merge_m;
        let name = format!("pipeline step, datasets/corner-dusty, merge_m {merge_m}");
        let mut pipeline = Pipeline::new(&config, &loaded.calibration, Pose2::default()).unwrap();
        let (mut next, mut done) = (0usize, 0usize);
        c.bench_function(&name, |b| {
            b.iter_custom(|iters| {
                let mut spent = Duration::ZERO;
                for _ in 0..iters {
                    if next == frames.len() {
                        pipeline =
                            Pipeline::new(&config, &loaded.calibration, Pose2::default()).unwrap();
                        (next, done) = (0, 0);
                    }
                    let frame = &frames[next];
                    let upto = encoders.partition_point(|r| r.t <= frame.t);
                    let input = FrameInput::depth(frame.t, frame, &encoders[done..upto], None);
                    let clock = Instant::now();
                    black_box(pipeline.step(&input));
                    spent += clock.elapsed();
                    (next, done) = (next + 1, upto);
                }
                spent
            })
        });
    }
}

criterion_group!(benches, bench, recorded);
criterion_main!(benches);
