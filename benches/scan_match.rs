//! One frame's scan match (`ScanMatcher::register`) on a simulated obstacle-course frame, at
//! perception decimation 1 and 4: the map is built from the frames at two poses behind, the
//! registered frame is 5 cm and 1 degree on, predicted 3 cm and half a degree off. Every
//! iteration starts from the same matcher (a clone made outside the timing).

use criterion::{criterion_group, criterion_main, BatchSize, BenchmarkId, Criterion};
use nalgebra::Vector2;
use rand::SeedableRng;
use rollator::config::{LoadedConfig, ScanMatchingConfig};
use rollator::geometry::Pose2;
use rollator::localize::{MatchStatus, ScanMatcher};
use rollator::perception::ObstacleExtractor;
use rollator::sim::kinect::{KinectRenderer, RenderOptions};
use rollator::sim::world::World;

fn scan_match(c: &mut Criterion) {
    let loaded = LoadedConfig::builtin();
    let world = World::builtin("obstacle-course").expect("built-in world");
    let renderer = KinectRenderer::new(&loaded.calibration.kinect, RenderOptions::default())
        .expect("renderer");
    let start = Pose2::new(0.72, 0.7, std::f64::consts::FRAC_PI_2);
    let poses = [
        start,
        start * Pose2::new(0.05, 0.0, 0.0),
        start * Pose2::new(0.1, 0.01, 0.0175),
    ];
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let images: Vec<_> = poses
        .iter()
        .map(|p| renderer.render_depth(&world, &renderer.world_from_camera(p), &mut rng))
        .collect();
    let mut group = c.benchmark_group("scan match, one frame");
    for decimation in [1u32, 4] {
        let mut perception = loaded.run.perception.clone();
        perception.decimation = decimation;
        let mut extractor =
            ObstacleExtractor::from_calibration(&loaded.calibration.kinect, &perception)
                .expect("extractor");
        let scans: Vec<Vec<Vector2<f64>>> = images
            .iter()
            .map(|im| extractor.extract(im, None).expect("scan").points.to_vec())
            .collect();
        let mut m = ScanMatcher::new(ScanMatchingConfig::default());
        for (p, s) in poses.iter().zip(&scans).take(2) {
            m.register(s, p);
            m.commit(p);
        }
        let predicted = poses[2] * Pose2::new(0.03, 0.0, 0.009);
        let check = m.register(&scans[2], &predicted);
        assert!(
            !matches!(check.status, MatchStatus::Fallback(_)),
            "the benchmarked frame must match: {check:?}"
        );
        let label = format!("decimation {decimation}, {} points", scans[2].len());
        // Each iteration registers on a fresh copy, as the walker registers each frame once
        // against a map its last commit changed: no state (adaptive threshold, cached normals)
        // carries from one iteration to the next.
        group.bench_with_input(BenchmarkId::from_parameter(label), &decimation, |b, _| {
            b.iter_batched(
                || m.clone(),
                |mut m| {
                    let report = m.register(&scans[2], &predicted);
                    (m, report)
                },
                BatchSize::LargeInput,
            )
        });
    }
    group.finish();
}

criterion_group!(benches, scan_match);
criterion_main!(benches);
