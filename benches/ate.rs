//! ATE on 20,000 poses (association + alignment + statistics): the budget is 20 ms.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use nalgebra::{Translation3, UnitQuaternion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rollator::dataset::Trajectory;
use rollator::eval::{ape, Alignment, ApeOptions};
use rollator::geometry::Pose3;

const N: usize = 20_000;

/// A 30 Hz walk-like reference and a noisy estimate in another frame, with stamps jittered by
/// up to 3 ms so that association has real work to do.
fn trajectories() -> (Trajectory, Trajectory) {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let frame = Pose3::from_parts(
        Translation3::new(2.0, -1.0, 0.3),
        UnitQuaternion::from_euler_angles(0.05, -0.02, 1.1),
    );
    let (mut gt, mut est) = (Trajectory::default(), Trajectory::default());
    for k in 0..N {
        let t = k as f64 / 30.0;
        let p = Pose3::from_parts(
            Translation3::new(
                0.5 * t.cos() * 10.0,
                (0.1 * t).sin() * 8.0,
                0.02 * (0.3 * t).sin(),
            ),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 0.1 * t),
        );
        gt.push(t, p);
        let noise = Translation3::new(
            rng.random_range(-0.02..0.02),
            rng.random_range(-0.02..0.02),
            rng.random_range(-0.01..0.01),
        );
        est.push(t + rng.random_range(-0.003..0.003), frame * noise * p);
    }
    (gt, est)
}

fn bench(c: &mut Criterion) {
    let (gt, est) = trajectories();
    for alignment in [Alignment::None, Alignment::Se3, Alignment::Sim3] {
        let options = ApeOptions {
            alignment,
            ..ApeOptions::default()
        };
        assert_eq!(ape(&gt, &est, &options).unwrap().matched, N);
        c.bench_function(&format!("ate_20000_{alignment}"), |b| {
            b.iter(|| ape(black_box(&gt), black_box(&est), &options).unwrap())
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
