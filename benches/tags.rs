//! AprilTag detection on a simulated 640x480 Kinect frame of the demo room (its tags at 1.5-3 m),
//! one thread, at quad decimation 1 and 2; and the whole front-end (grey conversion, detection
//! with pose, screening, depth refinement) at the defaults. The frame budget is 33 ms.
//!
//! `tags_walk`: the front-end over 130 colour frames along the obstacle course's route (every
//! 0.25 m of its first 33 m), searching the whole frame every frame, or the regions where the
//! tags mapped so far should appear (pose estimate off by 0.04 m and 1 degree, its stated
//! uncertainty, as FastSLAM's relative spread; the floors added) with the whole frame every 30 frames. The figure is the median over the walk
//! divided by its 130 frames.

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{Matrix3, Vector2, Vector3};
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rollator::config::{load_toml, KinectCalibration, LandmarkConfig};
use rollator::geometry::Pose2;
use rollator::landmarks::{rgb_to_gray, TagDetector, TagForecast, TagFrontEnd};
use rollator::sensors::{DepthFrame, RgbFrame};
use rollator::sim::kinect::{test_scenes, KinectRenderer, RenderOptions};
use rollator::sim::world::World;
use std::hint::black_box;
use std::path::Path;

fn tags(c: &mut Criterion) {
    let calib: KinectCalibration =
        load_toml(&Path::new(env!("CARGO_MANIFEST_DIR")).join("calibration/kinect.toml"))
            .expect("calibration/kinect.toml");
    let renderer = KinectRenderer::new(&calib, RenderOptions::default()).expect("default options");
    let scene = test_scenes::demo_room();
    let cam = renderer.world_from_camera(&Pose2::new(0.0, 0.0, 0.0));
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let rgb = renderer.render_rgb(&scene, &renderer.world_from_rgb_camera(&cam), &mut rng);
    let depth = renderer.render_depth(&scene, &cam, &mut rng);
    let gray = rgb_to_gray(&rgb).expect("a 640x480 frame");
    let view = gray.view().expect("a 640x480 frame");

    let mut group = c.benchmark_group("tags_640x480");
    group.sample_size(20);
    for decimation in [1.0, 2.0] {
        let config = LandmarkConfig {
            decimation,
            ..LandmarkConfig::default()
        };
        let mut det = TagDetector::new(&config).expect("default config");
        let n = det.detect_with_pose(&view, Some(&calib.rgb)).len();
        eprintln!("decimate {decimation}: {n} tags in the frame");
        group.bench_function(format!("detect_with_pose_decimate_{decimation}"), |b| {
            b.iter(|| black_box(det.detect_with_pose(&view, Some(&calib.rgb))))
        });
    }
    let rgb = RgbFrame { t: 0.0, image: rgb };
    let depth = DepthFrame {
        t: 0.0,
        image: depth,
    };
    let mut fe = TagFrontEnd::new(&LandmarkConfig::default(), &calib).expect("default config");
    eprintln!(
        "front-end: {} observations",
        fe.observe(&rgb, Some(&depth)).observations.len()
    );
    group.bench_function("front_end_observe_defaults", |b| {
        b.iter(|| black_box(fe.observe(&rgb, Some(&depth))))
    });
    group.bench_function("rgb_to_gray", |b| {
        b.iter(|| black_box(rgb_to_gray(&rgb.image)))
    });
    group.finish();
}

/// Frames along the route of `world` every `step_m`, heading along it, up to `n`.
fn walk(world: &World, step_m: f64, n: usize) -> Vec<Pose2> {
    let route = world.route();
    let mut points = vec![route.start.translation()];
    points.extend(route.waypoints.iter().copied());
    let mut poses = Vec::new();
    for pair in points.windows(2) {
        let d = pair[1] - pair[0];
        let steps = (d.norm() / step_m).floor() as usize;
        for i in 0..steps {
            let p = pair[0] + d * (i as f64 / steps as f64);
            poses.push(Pose2::new(p.x, p.y, d.y.atan2(d.x)));
        }
    }
    poses.truncate(n);
    poses
}

fn walk_bench(c: &mut Criterion) {
    let calib: KinectCalibration =
        load_toml(&Path::new(env!("CARGO_MANIFEST_DIR")).join("calibration/kinect.toml"))
            .expect("calibration/kinect.toml");
    let renderer = KinectRenderer::new(&calib, RenderOptions::default()).expect("default options");
    let world = World::builtin("obstacle-course").expect("a built-in world");
    let map = world.surveyed_tags(0.02);
    let config = LandmarkConfig::default();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let sd = [0.04, 0.04, 1f64.to_radians()];
    let pose_cov = Matrix3::from_diagonal(&Vector3::from(sd.map(|s| s * s)));
    // The frames, and each frame's forecasts: the tags found before it (a mapping filter's map)
    // seen from a pose estimate off by the stated uncertainty.
    let mut whole = TagFrontEnd::new(&config, &calib).expect("default config");
    let mut mapped = std::collections::BTreeSet::new();
    let mut frames = Vec::new();
    for (k, truth) in walk(&world, 0.25, 130).iter().enumerate() {
        let cam = renderer.world_from_camera(truth);
        let rgb = RgbFrame {
            // At the trials' colour rate (10 Hz).
            t: k as f64 / 10.0,
            image: renderer.render_rgb(&world, &renderer.world_from_rgb_camera(&cam), &mut rng),
        };
        let e = Vector3::from_fn(|i, _| sd[i] * rng.sample::<f64, _>(StandardNormal));
        let estimate = Pose2::new(truth.x + e.x, truth.y + e.y, truth.heading + e.z);
        let forecasts: Vec<TagForecast> = map
            .tag
            .iter()
            .filter(|t| mapped.contains(&t.id))
            .map(|t| {
                TagForecast::from_map(
                    &estimate,
                    &pose_cov,
                    t.id,
                    &Vector2::from(t.position_m),
                    &t.covariance(),
                    &config.regions,
                )
            })
            .collect();
        mapped.extend(whole.observe(&rgb, None).observations.iter().map(|o| o.id));
        frames.push((rgb, forecasts));
    }
    let run = |regions: bool| {
        let mut fe = TagFrontEnd::new(&config, &calib).expect("default config");
        let mut n = 0;
        for (rgb, forecasts) in &frames {
            let f = regions.then_some(forecasts.as_slice());
            n += fe.observe_forecast(rgb, None, f).observations.len();
        }
        (n, *fe.search_counts())
    };
    for regions in [false, true] {
        let (n, s) = run(regions);
        eprintln!(
            "regions {regions}: {n} observations over {} frames; {s:?}",
            frames.len()
        );
    }
    let mut group = c.benchmark_group("tags_walk");
    group.sample_size(10);
    for (name, regions) in [
        ("whole_frame_every_frame", false),
        ("predicted_regions", true),
    ] {
        group.bench_function(format!("obstacle_course_130_frames_{name}"), |b| {
            b.iter_batched(
                || TagFrontEnd::new(&config, &calib).expect("default config"),
                |mut fe| {
                    for (rgb, forecasts) in &frames {
                        let f = regions.then_some(forecasts.as_slice());
                        black_box(fe.observe_forecast(rgb, None, f));
                    }
                    fe
                },
                criterion::BatchSize::PerIteration,
            )
        });
    }
    group.finish();
}

criterion_group!(benches, tags, walk_bench);
criterion_main!(benches);
