//! Occupancy-grid update: one frame of obstacle points into the 10 m x 10 m, 5 cm window with
//! bearing-binned visibility.

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector2;
use rollator::config::MapConfig;
use rollator::geometry::Pose2;
use rollator::map::{OccupancyGrid, ViewRegion};

fn bench(c: &mut Criterion) {
    let mut grid =
        OccupancyGrid::new(&MapConfig::default(), Vector2::zeros()).expect("default map");
    let view = ViewRegion {
        camera: Pose2::new(0.41, 0.0, 0.0),
        half_fov_rad: 0.5,
        min_range_m: 0.8,
        max_range_m: 4.0,
    };
    // A wall 2.5 m ahead and a table edge at 1.5 m: 20,000 points, as a full-resolution frame gives.
    let mut points = Vec::new();
    for k in 0..10_000 {
        let y = -1.2 + 2.4 * k as f64 / 10_000.0;
        points.push(Vector2::new(2.91, y));
        points.push(Vector2::new(1.91, 0.3 * y));
    }
    let mut t = 0.0;
    c.bench_function("grid insert, 20,000 points, 10 m window", |b| {
        b.iter(|| {
            t += 0.01;
            grid.insert(&Pose2::new(t % 1.0, 0.0, 0.0), &points, &view);
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
