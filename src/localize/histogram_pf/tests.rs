use super::*;
use crate::config::{FusionConfig, MotionNoiseConfig, ScanMatchingConfig};
use crate::localize::test_room::{scan, walk, TRACK};
use nalgebra::Vector2;

fn pf(seed: u64) -> HistogramPf {
    HistogramPf::new(
        HistogramPfConfig::default(),
        ScanMatchingConfig::default(),
        FusionConfig::default(),
        MotionModel::new(MotionNoiseConfig::default(), TRACK),
        seed,
    )
}

#[test]
fn matching_its_own_maps_corrects_a_slipping_wheel_on_every_seed() {
    for seed in 0..8 {
        let mut f = pf(seed);
        let w = walk(&mut f, 0.05);
        assert!(
            w.dr_error > 0.3,
            "the slip should hurt dead reckoning: {}",
            w.dr_error
        );
        assert!(
            w.pf_error < w.dr_error / 5.0,
            "seed {seed}: pf {} vs dead reckoning {}",
            w.pf_error,
            w.dr_error
        );
        assert!(f.counts().updates > 50, "{:?}", f.counts());
        assert_eq!(f.counts().recoveries, 0);
    }
}

#[test]
fn without_slip_it_stays_with_the_encoders() {
    // Exact encoders: the filter may do no worse than the bound for walks without
    // braking, max(1.5 x dead reckoning's ATE, 0.05 m).
    for seed in 0..4 {
        let mut f = pf(seed);
        let w = walk(&mut f, 0.0);
        assert!(w.dr_error < 1e-9, "{}", w.dr_error);
        assert!(w.pf_error < 0.05, "seed {seed}: {}", w.pf_error);
    }
}

#[test]
fn same_seed_same_path() {
    let (mut a, mut b, mut c) = (pf(3), pf(3), pf(4));
    let (wa, wb, wc) = (walk(&mut a, 0.05), walk(&mut b, 0.05), walk(&mut c, 0.05));
    assert_eq!(wa.pf_error, wb.pf_error);
    assert_ne!(wa.pf_error, wc.pf_error);
}

fn step(f: &mut HistogramPf, t: f64, d: f64) {
    f.predict(&OdometryDelta {
        t,
        dt: 0.01,
        left_m: d,
        right_m: d,
        ..Default::default()
    });
}

#[test]
fn no_update_before_the_minimum_motion() {
    let mut f = pf(2);
    let pose = Pose2::new(-0.5, -0.6, 0.0);
    f.reset(pose, 0.0);
    let pts = scan(&pose);
    // The first frame starts every particle's map.
    f.correct(&Observations {
        t: 0.0,
        obstacle_points: &pts,
        ..Default::default()
    });
    step(&mut f, 0.01, 0.01);
    let obs = Observations {
        t: 0.01,
        obstacle_points: &pts,
        ..Default::default()
    };
    assert_eq!(f.correct(&obs), CorrectionReport::default());
    assert_eq!(f.counts().updates, 0);
    // The estimate still follows the odometry.
    assert!((f.estimate().pose.x - (pose.x + 0.01)).abs() < 1e-12);
}

#[test]
fn a_frame_no_map_explains_is_left_to_the_encoders_and_counted() {
    let mut f = pf(5);
    let pose = Pose2::new(-0.5, -0.6, 0.0);
    f.reset(pose, 0.0);
    f.correct(&Observations {
        t: 0.0,
        obstacle_points: &scan(&pose),
        ..Default::default()
    });
    for k in 1..=10 {
        step(&mut f, 0.01 * k as f64, 0.01);
    }
    // Points where nothing was ever seen (3 m behind the walker): no inliers anywhere.
    let stray: Vec<Vector2<f64>> = (0..50)
        .map(|k| Vector2::new(-3.0, -1.0 + 0.04 * k as f64))
        .collect();
    let report = f.correct(&Observations {
        t: 0.1,
        obstacle_points: &stray,
        ..Default::default()
    });
    assert_eq!(report.used, 0, "{report:?}");
    assert_eq!(f.counts().fallbacks, 1);
    assert_eq!(f.counts().updates, 0);
    let e = f.estimate().pose;
    assert!(
        (e.x - (pose.x + 0.1)).abs() < 0.02 && (e.y - pose.y).abs() < 0.02,
        "{e:?}"
    );
    let sum: f64 = f.log_weights().iter().map(|w| w.exp()).sum();
    assert!((sum - 1.0).abs() < 1e-9);
}

#[test]
fn nan_and_empty_frames_change_nothing_but_the_motion() {
    let mut f = pf(6);
    for k in 1..=10 {
        step(&mut f, 0.01 * k as f64, 0.01);
    }
    let nan = [Vector2::new(f64::NAN, 1.0); 20];
    f.correct(&Observations {
        t: 0.1,
        obstacle_points: &nan,
        ..Default::default()
    });
    for k in 11..=20 {
        step(&mut f, 0.01 * k as f64, 0.01);
    }
    f.correct(&Observations {
        t: 0.2,
        obstacle_points: &[],
        ..Default::default()
    });
    let e = f.estimate();
    assert!(e.pose.is_finite() && (e.pose.x - 0.2).abs() < 0.05, "{e:?}");
    assert_eq!(f.counts().updates, 0);
    assert_eq!(f.counts().non_finite_points, 20);
}
