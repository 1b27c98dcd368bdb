//! One decision of the predictive law (`controller = "predictive"`): the map's and the side
//! memory's cells near the walker gathered, the user's path and, when it is not clear, the
//! candidate brake pairs predicted over the horizon and their swept footprints tested. Four rooms: a
//! clear walk (one prediction), a post ahead to one side (a turn clears it), a wall right
//! ahead in a 0.9 m passage (nothing clears: every candidate is predicted), and a walker drifting
//! toward one wall of a 0.92 m pinch (nothing keeps the margin, the turns are predicted twice).

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector2;
use rollator::config::{Calibration, MapConfig, PredictiveConfig};
use rollator::control::predictive::Predictive;
use rollator::control::{BrakeDuties, Motion};
use rollator::geometry::Pose2;
use rollator::map::{OccupancyGrid, ViewRegion};
use std::f64::consts::PI;

fn grid_of(points: &[Vector2<f64>]) -> OccupancyGrid {
    let mut g = OccupancyGrid::new(&MapConfig::default(), Vector2::zeros()).expect("default map");
    let view = ViewRegion {
        camera: Pose2::IDENTITY,
        half_fov_rad: PI,
        min_range_m: 0.0,
        max_range_m: 8.0,
    };
    for _ in 0..3 {
        g.insert(&Pose2::IDENTITY, points, &view);
    }
    g
}

fn line(a: Vector2<f64>, b: Vector2<f64>) -> Vec<Vector2<f64>> {
    let n = ((b - a).norm() / 0.01).ceil() as usize;
    (0..=n)
        .map(|i| a + (b - a) * (i as f64 / n as f64))
        .collect()
}

fn bench(c: &mut Criterion) {
    let cal = Calibration::builtin();
    let motion = Motion {
        speed_m_per_s: 1.0,
        yaw_rate_rad_per_s: 0.05,
    };
    // Side walls of a 1.6 m wide hall, 4 m long, and furniture beyond reach.
    let mut hall = line(Vector2::new(-1.0, 0.8), Vector2::new(3.0, 0.8));
    hall.extend(line(Vector2::new(-1.0, -0.8), Vector2::new(3.0, -0.8)));
    let mut post = hall.clone();
    post.extend(line(Vector2::new(1.55, -0.3), Vector2::new(1.65, -0.2)));
    let mut dead_end = line(Vector2::new(-1.0, 0.45), Vector2::new(1.2, 0.45));
    dead_end.extend(line(Vector2::new(-1.0, -0.45), Vector2::new(1.2, -0.45)));
    dead_end.extend(line(Vector2::new(1.2, -0.45), Vector2::new(1.2, 0.45)));
    // A 0.92 m pinch (the thesis course's), the walker 1 cm left of centre heading 3.4 degrees
    // left: no candidate can keep the margin, so every one is predicted, and those that turn
    // without touching twice (the user holding their turn, and letting the brake turn them).
    let mut pinch = line(Vector2::new(-1.0, 0.46), Vector2::new(3.0, 0.46));
    pinch.extend(line(Vector2::new(-1.0, -0.46), Vector2::new(3.0, -0.46)));
    // One candidate's prediction alone (30 steps of the simulator's integrator).
    let law = Predictive::new(&PredictiveConfig::default(), 0.05, &cal).expect("law");
    let hands = law.handle_forces(&motion, &BrakeDuties::RELEASED);
    let duties = BrakeDuties {
        left: 0.35,
        right: 0.0,
    };
    let mut path = Vec::new();
    c.bench_function("predictive: one prediction over the horizon", |b| {
        b.iter(|| law.predict(&motion, hands, &BrakeDuties::RELEASED, &duties, &mut path))
    });
    let centred = Pose2::IDENTITY;
    for (name, points, pose) in [
        ("clear hall", hall, centred),
        ("post ahead-right", post, centred),
        ("dead end", dead_end, centred),
        ("pinch, drifting left", pinch, Pose2::new(0.0, 0.01, 0.06)),
    ] {
        let grid = grid_of(&points);
        let mut law = Predictive::new(&PredictiveConfig::default(), 0.05, &cal).expect("law");
        let plan = law.plan(&grid, &pose, &motion, &BrakeDuties::RELEASED, 0.0);
        println!(
            "{name}: {:?}, {:?}, {} obstacle cells",
            plan.reason, plan.duties, plan.obstacles
        );
        let mut t = 0.0;
        c.bench_function(&format!("predictive decision, {name}"), |b| {
            b.iter(|| {
                t += 1.0 / 30.0;
                law.plan(&grid, &pose, &motion, &BrakeDuties::RELEASED, t)
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
