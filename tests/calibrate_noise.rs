//! The noise fits of `rollator calibrate motion-noise` / `landmark-noise` on synthetic data drawn
//! from the models with known parameters: over many seeds the 95% intervals cover the truth
//! about 95% of the time, and the estimates converge as the data grow. Slow in debug builds:
//! run with `cargo test --release --test calibrate_noise`.

use nalgebra::{Matrix2, Vector2};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rollator::calibrate::landmark_noise::{self, LandmarkNoiseOptions, Sighting, Skipped};
use rollator::calibrate::motion_noise::{self, to_array, MotionNoiseOptions};
use rollator::config::MotionNoiseConfig;
use rollator::dataset::Trajectory;
use rollator::geometry::{pose3_from_pose2, Pose2};
use rollator::localize::{integrate_arc, MotionModel, OdometryDelta};

const TRACK: f64 = 0.64;

fn truth_noise() -> MotionNoiseConfig {
    MotionNoiseConfig {
        rot_var_per_rad: 0.002,
        rot_var_per_m: 0.0002,
        travel_var_per_m: 0.0004,
        travel_var_per_rad: 0.0001,
        brake_slip_var_per_m: 0.05,
    }
}

/// A walk of `seconds` at 100 Hz: speed and turn rate changing every second or so (some pivots,
/// some stops), one brake or the other on now and then; the true motion drawn per increment from
/// the model's (travel, turn) covariance.
fn synthetic_walk(
    seed: u64,
    seconds: f64,
    noise: &MotionNoiseConfig,
) -> (Vec<OdometryDelta>, Trajectory) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let model = MotionModel::new(noise.clone(), TRACK);
    let dt = 0.01;
    let mut pose = Pose2::new(0.0, 0.0, 0.0);
    let mut truth = Trajectory::default();
    truth.push(0.0, pose3_from_pose2(&pose));
    let mut deltas = Vec::new();
    let (mut v, mut w, mut duty) = (0.5, 0.0, (0.0, 0.0));
    let steps = (seconds / dt).round() as usize;
    for k in 1..=steps {
        if k % 100 == 0 {
            v = match rng.random_range(0..10) {
                0 => 0.0,
                1 => 0.05,
                _ => rng.random_range(0.2..1.0),
            };
            w = rng.random_range(-0.8..0.8);
            duty = match rng.random_range(0..4) {
                0 => (rng.random_range(0.2..1.0), 0.0),
                1 => (0.0, rng.random_range(0.2..1.0)),
                _ => (0.0, 0.0),
            };
        }
        let (l, r) = ((v - 0.5 * w * TRACK) * dt, (v + 0.5 * w * TRACK) * dt);
        let d = OdometryDelta {
            t: k as f64 * dt,
            dt,
            left_m: l,
            right_m: r,
            brake_left: duty.0,
            brake_right: duty.1,
        };
        let q = model.increment_covariance(&d);
        let e = sqrt2(&q) * Vector2::new(rng.sample(StandardNormal), rng.sample(StandardNormal));
        let (ds, dphi) = (d.distance() + e.x, d.rotation(TRACK) + e.y);
        pose = integrate_arc(
            &pose,
            ds - 0.5 * TRACK * dphi,
            ds + 0.5 * TRACK * dphi,
            TRACK,
        );
        truth.push(d.t, pose3_from_pose2(&pose));
        deltas.push(d);
    }
    (deltas, truth)
}

fn sqrt2(q: &Matrix2<f64>) -> Matrix2<f64> {
    let e = q.symmetric_eigen();
    e.eigenvectors * Matrix2::from_diagonal(&e.eigenvalues.map(|l| l.max(0.0).sqrt()))
}

fn fit_walk(seed: u64, seconds: f64) -> motion_noise::MotionNoiseFit {
    let (deltas, truth) = synthetic_walk(seed, seconds, &truth_noise());
    let options = MotionNoiseOptions::default();
    let (w, still) = motion_noise::windows(&deltas, &truth, TRACK, &options);
    motion_noise::fit(&w, still, &options, TRACK, "synthetic").expect("a fit")
}

#[test]
fn motion_noise_intervals_cover_the_truth_about_95_percent_of_the_time() {
    let truth = to_array(&truth_noise());
    let seeds = 100;
    let mut covered = [0; 5];
    for seed in 0..seeds {
        let f = fit_walk(seed, 240.0);
        for k in 0..5 {
            let p = &f.parameters[k];
            assert!(p.determined, "{}", p.name);
            if p.lower <= truth[k] && truth[k] <= p.upper {
                covered[k] += 1;
            }
        }
    }
    // Binomial(100, 0.95): P(X < 88) is 0.15%.
    for (name, c) in motion_noise::PARAMETERS.iter().zip(covered) {
        assert!(c >= 88, "{name}: truth inside {c} of {seeds} intervals");
    }
}

#[test]
fn motion_noise_converges_to_the_truth_as_the_walk_grows() {
    let truth = to_array(&truth_noise());
    let error = |seconds: f64| -> [f64; 5] {
        let mut e = [0.0; 5];
        for seed in 0..8 {
            let f = fit_walk(1000 + seed, seconds);
            for k in 0..5 {
                e[k] += (f.parameters[k].value / truth[k] - 1.0).abs() / 8.0;
            }
        }
        e
    };
    let (short, long) = (error(60.0), error(960.0));
    for k in 0..5 {
        // 16x the data: a quarter of the error expected; at least half asked.
        assert!(
            long[k] < 0.5 * short[k] && long[k] < 0.35,
            "{}: mean relative error {:.3} at 60 s, {:.3} at 960 s",
            motion_noise::PARAMETERS[k],
            short[k],
            long[k]
        );
    }
}

#[test]
fn motion_noise_reports_a_calibration_bias_and_no_brake_term_without_braking() {
    // The encoders read 3% short on both wheels: a deterministic error the noise cannot explain.
    let mut noise = truth_noise();
    noise.brake_slip_var_per_m = 0.0;
    let (mut deltas, truth) = synthetic_walk(7, 240.0, &noise);
    for d in &mut deltas {
        d.left_m *= 0.97;
        d.right_m *= 0.97;
        d.brake_left = 0.0;
        d.brake_right = 0.0;
    }
    let options = MotionNoiseOptions::default();
    let (w, still) = motion_noise::windows(&deltas, &truth, TRACK, &options);
    let f = motion_noise::fit(&w, still, &options, TRACK, "biased").unwrap();
    assert!(
        (f.bias.travel_scale - 0.03).abs() < 0.01,
        "travel scale {}",
        f.bias.travel_scale
    );
    assert!(f.bias_dominates(), "{:?}", f.bias);
    let brake = &f.parameters[4];
    assert!(!brake.determined);
    assert_eq!(brake.value, options.fallback.brake_slip_var_per_m);
    // Unbiased, the same walk's errors are mostly noise.
    let (deltas, truth) = synthetic_walk(7, 240.0, &noise);
    let (w, still) = motion_noise::windows(&deltas, &truth, TRACK, &options);
    let f = motion_noise::fit(&w, still, &options, TRACK, "unbiased").unwrap();
    assert!(!f.bias_significant(), "{:?}", f.bias);
}

#[test]
fn standing_still_is_too_little_motion() {
    let mut noise = truth_noise();
    noise.brake_slip_var_per_m = 0.0;
    let (mut deltas, truth) = synthetic_walk(3, 60.0, &noise);
    for d in &mut deltas {
        d.left_m *= 1e-3;
        d.right_m *= 1e-3;
    }
    let options = MotionNoiseOptions::default();
    let (w, still) = motion_noise::windows(&deltas, &truth, TRACK, &options);
    let e = motion_noise::fit(&w, still, &options, TRACK, "/data/parked").unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("/data/parked") && text.contains("too little motion"),
        "{text}"
    );
}

/// Observations of tags from 0.5 to 6 m, residuals drawn from the noise model.
fn synthetic_sightings(seed: u64, n: usize, p: [f64; 4]) -> Vec<Sighting> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|i| {
            let r: f64 = rng.random_range(0.5..6.0);
            let b: f64 = rng.random_range(-0.5..0.5);
            let er: f64 = rng.sample(StandardNormal);
            let eb: f64 = rng.sample(StandardNormal);
            Sighting {
                t: i as f64,
                id: (i % 7) as u32,
                range: r + (p[0] + p[1] * r) * er,
                bearing: b + (p[2] + p[3] * r) * eb,
                true_range: r,
                true_bearing: b,
            }
        })
        .collect()
}

const LANDMARK_TRUTH: [f64; 4] = [0.02, 0.01, 0.005, 0.002];

#[test]
fn landmark_noise_intervals_cover_the_truth_about_95_percent_of_the_time() {
    let options = LandmarkNoiseOptions::default();
    let mut covered = [0; 4];
    let seeds = 200;
    for seed in 0..seeds {
        let s = synthetic_sightings(seed, 300, LANDMARK_TRUTH);
        let f = landmark_noise::fit(&s, Skipped::default(), &options, "synthetic").unwrap();
        for k in 0..4 {
            let p = &f.parameters[k];
            if p.lower <= LANDMARK_TRUTH[k] && LANDMARK_TRUTH[k] <= p.upper {
                covered[k] += 1;
            }
        }
    }
    // Binomial(200, 0.95): P(X < 180) is 0.12%.
    for (k, c) in covered.iter().enumerate() {
        assert!(
            *c >= 180,
            "parameter {k}: truth inside {c} of {seeds} intervals"
        );
    }
}

#[test]
fn landmark_noise_converges_and_sees_a_range_bias() {
    let options = LandmarkNoiseOptions::default();
    let err = |n: usize| -> [f64; 4] {
        let mut e = [0.0; 4];
        for seed in 0..8 {
            let s = synthetic_sightings(500 + seed, n, LANDMARK_TRUTH);
            let f = landmark_noise::fit(&s, Skipped::default(), &options, "synthetic").unwrap();
            for k in 0..4 {
                e[k] += (f.parameters[k].value / LANDMARK_TRUTH[k] - 1.0).abs() / 8.0;
            }
        }
        e
    };
    let (small, large) = (err(100), err(6400));
    for k in 0..4 {
        assert!(
            large[k] < 0.4 * small[k] && large[k] < 0.15,
            "parameter {k}: {:.3} with 100 observations, {:.3} with 6400",
            small[k],
            large[k]
        );
    }
    // A 5 cm range offset (the camera mounted further back than calibrated): reported as a bias.
    let mut s = synthetic_sightings(9, 2000, LANDMARK_TRUTH);
    for x in &mut s {
        x.range += 0.05;
    }
    let f = landmark_noise::fit(&s, Skipped::default(), &options, "offset").unwrap();
    assert!(f.residuals.range_biased() && !f.residuals.bearing_biased());
    assert!(
        (f.residuals.mean_range_m - 0.05).abs() < 0.005,
        "{:?}",
        f.residuals
    );
}
