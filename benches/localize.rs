//! Localizer updates: FastSLAM 2.0 (100 particles, 3 observations) with 20 and with 10,000 mapped
//! landmarks, FastSLAM 1.0 likewise, and the histogram particle filter (500 particles) on a real
//! obstacle-course frame matched against the map built from it.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use nalgebra::Vector2;
use rand::SeedableRng;
use rollator::config::{FastSlamConfig, HistogramPfConfig, LoadedConfig, MotionNoiseConfig};
use rollator::geometry::Pose2;
use rollator::landmarks::MeasurementNoise;
use rollator::localize::{
    FastSlam, FastSlamVersion, HistogramPf, Localizer, MotionModel, Observations, OdometryDelta,
};
use rollator::map::{OccupancyGrid, ViewRegion};
use rollator::perception::ObstacleExtractor;
use rollator::sensors::LandmarkObservation;
use rollator::sim::kinect::{KinectRenderer, RenderOptions};
use rollator::sim::world::World;

/// 1 cm forward or back with the left brake on: motion noise, but the walker stays put, so the
/// benchmarked observations stay consistent (a gated observation would cost nothing).
fn step(t: f64, k: usize) -> OdometryDelta {
    let d = if k.is_multiple_of(2) { 0.01 } else { -0.01 };
    OdometryDelta {
        t,
        dt: 0.01,
        left_m: d,
        right_m: d,
        brake_left: 0.3,
        brake_right: 0.0,
    }
}

fn seen_again(t: f64) -> Vec<LandmarkObservation> {
    [3u32, 7, 11]
        .iter()
        .map(|&k| LandmarkObservation {
            t,
            id: k,
            range: 1.0 + 0.01 * k as f64,
            bearing: (k as f64 * 0.7).sin() * 0.5,
        })
        .collect()
}

/// A FastSLAM filter holding `n` landmarks in every particle (ids 0..n on a spiral around the
/// walker), mapped through ordinary corrections.
fn mapped(version: FastSlamVersion, n: u32) -> FastSlam {
    let mut f = FastSlam::new(
        version,
        FastSlamConfig::default(),
        MotionModel::new(MotionNoiseConfig::default(), 0.64),
        MeasurementNoise::default(),
        None,
        1,
    );
    let mut id = 0;
    let mut t = 0.0;
    while id < n {
        let batch: Vec<LandmarkObservation> = (id..(id + 100).min(n))
            .map(|k| LandmarkObservation {
                t,
                id: k,
                range: 1.0 + 0.01 * k as f64,
                bearing: (k as f64 * 0.7).sin() * 0.5,
            })
            .collect();
        f.correct(&Observations {
            t,
            landmarks: &batch,
            ..Default::default()
        });
        id += 100.min(n - id);
        t += 0.1;
    }
    f
}

fn fastslam(c: &mut Criterion) {
    let mut group = c.benchmark_group("fastslam update, 100 particles, 3 observations");
    for version in [FastSlamVersion::Two, FastSlamVersion::One] {
        for n in [20u32, 10_000] {
            let mut f = mapped(version, n);
            let mut t = 100.0;
            let check = f.correct(&Observations {
                t,
                landmarks: &seen_again(t),
                ..Default::default()
            });
            assert_eq!(check.used, 3, "the benchmarked observations must be used");
            let label = format!("{version:?} {n} landmarks");
            group.bench_with_input(BenchmarkId::from_parameter(label), &n, |b, _| {
                b.iter(|| {
                    // One frame: 4 encoder increments, then the tags 3, 7 and 11 seen again.
                    for k in 0..4 {
                        t += 0.01;
                        f.predict(&step(t, k));
                    }
                    let r = f.correct(&Observations {
                        t,
                        landmarks: &seen_again(t),
                        ..Default::default()
                    });
                    debug_assert_eq!(r.used, 3);
                    r
                })
            });
        }
    }
    group.finish();
    // The observations were used throughout, not gated.
    let mut f = mapped(FastSlamVersion::Two, 20);
    let mut t = 0.0;
    for _ in 0..1000 {
        for k in 0..4 {
            t += 0.01;
            f.predict(&step(t, k));
        }
        let r = f.correct(&Observations {
            t,
            landmarks: &seen_again(t),
            ..Default::default()
        });
        assert_eq!(r.used, 3);
    }
}

fn histogram_pf(c: &mut Criterion) {
    let loaded = LoadedConfig::builtin();
    let world = World::builtin("obstacle-course").expect("built-in world");
    let renderer = KinectRenderer::new(&loaded.calibration.kinect, RenderOptions::default())
        .expect("renderer");
    let start = Pose2::new(0.72, 0.7, std::f64::consts::FRAC_PI_2);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let image = renderer.render_depth(&world, &renderer.world_from_camera(&start), &mut rng);
    let mut extractor =
        ObstacleExtractor::from_calibration(&loaded.calibration.kinect, &loaded.run.perception)
            .expect("extractor");
    let points: Vec<Vector2<f64>> = extractor
        .extract(&image, None)
        .expect("scan")
        .points
        .to_vec();
    let mount = &loaded.calibration.kinect.mount;
    let view = ViewRegion {
        camera: Pose2::new(mount.ahead_of_rear_axle_m, mount.left_of_centre_m, 0.0),
        half_fov_rad: 0.5,
        min_range_m: 0.8,
        max_range_m: 4.0,
    };
    let mut grid = OccupancyGrid::new(&loaded.run.map, start.translation()).expect("grid");
    for _ in 0..3 {
        grid.insert(&start, &points, &view);
    }
    let config = HistogramPfConfig::default();
    let particles = config.particles;
    let mut pf = HistogramPf::new(
        config,
        loaded.run.localizer.scan_matching.clone(),
        loaded.run.localizer.fusion.clone(),
        MotionModel::new(MotionNoiseConfig::default(), 0.64),
        1,
    );
    pf.reset(start, 0.0);
    let mut t = 0.0;
    let name = format!(
        "histogram pf update, {particles} particles, frame of {} points",
        points.len()
    );
    c.bench_function(&name, |b| {
        b.iter(|| {
            // Back and forth 6 cm so the minimum motion is met and the map still fits.
            for _ in 0..6 {
                t += 0.01;
                let d = if (t * 100.0) as i64 % 12 < 6 {
                    0.01
                } else {
                    -0.01
                };
                pf.predict(&OdometryDelta {
                    t,
                    dt: 0.01,
                    left_m: d,
                    right_m: d,
                    ..Default::default()
                });
            }
            pf.correct(&Observations {
                t,
                obstacle_points: &points,
                map: Some(&grid),
                ..Default::default()
            })
        })
    });
}

/// The shipped 8 s corner recording (depth and RGB at 10 Hz) replayed through the whole pipeline
/// with FastSLAM 2.0 mapping its tags: decoding, perception, tag detection, the filter, the map.
fn replay_fastslam2(c: &mut Criterion) {
    let loaded = LoadedConfig::builtin();
    let dataset = rollator::dataset::Dataset::open(std::path::Path::new("datasets/corner-dusty"))
        .expect("the shipped recording");
    let mut config = loaded.run.clone();
    config.localizer.kind = rollator::config::LocalizerKind::FastSlam2;
    let seconds = dataset.depth_index().len() as f64 / 10.0;
    let mut group = c.benchmark_group("replay");
    group.sample_size(10);
    group.bench_function(
        format!("corner-dusty ({seconds} s of data), fastslam2 mapping"),
        |b| {
            b.iter(|| {
                let r = rollator::runs::replay::replay(
                    &dataset,
                    &config,
                    &loaded.calibration,
                    &rollator::progress::Silent,
                )
                .expect("replay");
                assert!(r.pipeline.localizer().counts().observations_used > 0);
                r.summary.frames
            })
        },
    );
    group.finish();
}

criterion_group!(benches, fastslam, histogram_pf, replay_fastslam2);
criterion_main!(benches);
