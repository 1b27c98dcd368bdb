//! ATE on 20,000 poses (association + alignment + statistics): the budget is 20 ms. And what
//! `rollator ate` does with two TUM files besides starting: read both texts, then the ATE.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use nalgebra::{Translation3, UnitQuaternion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rollator::dataset::{parse_tum_as_recorded, Trajectory};
use rollator::eval::{ape, Alignment, ApeOptions};
use rollator::geometry::Pose3;
use std::fmt::Write;
use std::path::Path;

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

/// TUM texts the size of fr2/desk's ground truth (21,000 poses at 100 Hz, written with 4
/// decimals as TUM writes them) and of a SLAM estimate of it (2,900 poses, 6-7 decimals).
fn tum_texts() -> (String, String) {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let t0 = 1_311_868_164.363_2;
    let pose = |s: f64| {
        let t = [
            1.2 * (0.05 * s).sin() + 0.3 * (0.31 * s).sin(),
            0.8 * (0.04 * s).cos() - 0.8,
            0.1 * (0.2 * s).sin(),
        ];
        let q = UnitQuaternion::from_euler_angles(
            0.03 * (0.07 * s).cos(),
            0.05 * (0.1 * s).sin(),
            0.5 * (0.03 * s).sin(),
        );
        (t, [q.i, q.j, q.k, q.w])
    };
    let mut gt = String::from("# ground truth trajectory\n# timestamp tx ty tz qx qy qz qw\n");
    for i in 0..21_000 {
        let s = i as f64 * 0.01 + rng.random_range(-0.0005..0.0005);
        let (t, q) = pose(s);
        writeln!(
            gt,
            "{:.4} {:.4} {:.4} {:.4} {:.4} {:.4} {:.4} {:.4}",
            t0 + s,
            t[0],
            t[1],
            t[2],
            q[0],
            q[1],
            q[2],
            q[3]
        )
        .unwrap();
    }
    let mut est = String::new();
    for i in 0..2_900 {
        let s = 0.5 + i as f64 * (209.0 / 2900.0);
        let (t, q) = pose(s);
        let e = [
            rng.random_range(-0.03..0.03),
            rng.random_range(-0.03..0.03),
            rng.random_range(-0.01..0.01),
        ];
        writeln!(
            est,
            "{:.6} {:.7} {:.7} {:.7} {:.7} {:.7} {:.7} {:.7}",
            t0 + s,
            t[0] + e[0],
            t[1] + e[1],
            t[2] + e[2],
            q[0],
            q[1],
            q[2],
            q[3]
        )
        .unwrap();
    }
    (gt, est)
}

/// `rollator ate GT EST --align se3` after reading the files: parse both texts, then the ATE.
fn bench_files(c: &mut Criterion) {
    let (gt_text, est_text) = tum_texts();
    let options = ApeOptions {
        alignment: Alignment::Se3,
        ..ApeOptions::default()
    };
    let ate = || {
        let (gt, _) = parse_tum_as_recorded(Path::new("gt.txt"), black_box(&gt_text)).unwrap();
        let (est, _) = parse_tum_as_recorded(Path::new("est.txt"), black_box(&est_text)).unwrap();
        ape(&gt, &est, &options).unwrap()
    };
    assert_eq!(ate().matched, 2_900);
    c.bench_function("ate_tum_texts_21000_2900_se3", |b| b.iter(ate));
    c.bench_function("parse_tum_21000", |b| {
        b.iter(|| parse_tum_as_recorded(Path::new("gt.txt"), black_box(&gt_text)).unwrap())
    });
}

criterion_group!(benches, bench, bench_files);
criterion_main!(benches);
