//! The brake-curve fit (`rollator calibrate brakes`) on sweeps of the simulated brake (a
//! dynamometer in simulation) and on the thesis code's own pairs: what it recovers, how honest its
//! intervals are, and its errors.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rollator::calibrate::brakes::*;
use rollator::config::BrakeCalibration;
use rollator::sim::brakes::BrakeSim;

fn truth(hysteresis: f64) -> BrakeCalibration {
    BrakeCalibration {
        curve_duty: vec![0.0, 1.0],
        curve_torque_n_m: vec![0.068, 0.068 + 0.0152 * 255.0],
        max_torque_n_m: 3.95,
        response_time_s: 0.035,
        hysteresis_n_m: hysteresis,
        pwm_steps: 255,
    }
}

/// A dynamometer in simulation: the simulated brake swept up from released to full and back
/// in 10% steps, each held 0.5 s (14 time constants) and read `reads` times with noise.
fn sweep(cal: &BrakeCalibration, noise_sd: f64, reads: usize, seed: u64) -> Vec<BrakePoint> {
    let mut brake = BrakeSim::new(cal);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, noise_sd).unwrap();
    let mut out = Vec::new();
    let up = (0..=10).map(|k| (k as f64 / 10.0, Branch::Rising));
    let down = (0..10).rev().map(|k| (k as f64 / 10.0, Branch::Falling));
    for (duty, branch) in up.chain(down) {
        for _ in 0..50 {
            brake.step(0.01, duty);
        }
        for _ in 0..reads {
            out.push(BrakePoint {
                duty,
                torque_n_m: brake.torque_n_m() + noise.sample(&mut rng),
                branch,
            });
        }
    }
    out
}

#[test]
fn the_thesis_code_line_is_recovered_from_its_own_pairs() {
    // torque = 0.068 + 0.0152 * pwm (thesis code), read at every 15th PWM step.
    let text: String = (0..=17)
        .map(|k| {
            let pwm = 15 * k;
            format!("{pwm} {}\n", 0.068 + 0.0152 * pwm as f64)
        })
        .collect();
    let fit = fit(&read_pairs(&text, "thesis", Some(255)).unwrap()).unwrap();
    assert!((fit.drag_n_m.value - 0.068).abs() < 1e-9);
    assert!((fit.slope_n_m.value - 0.0152 * 255.0).abs() < 1e-9);
    assert!(fit.hysteresis_n_m.is_none());
    assert!(fit.residual_sd_n_m < 1e-9);
}

#[test]
fn a_simulated_sweep_recovers_drag_slope_and_hysteresis_within_the_intervals() {
    let cal = truth(0.12);
    let fit = fit(&sweep(&cal, 0.02, 3, 7)).unwrap();
    let slope_true = cal.curve_torque_n_m[1] - cal.curve_torque_n_m[0];
    let h = fit.hysteresis_n_m.unwrap();
    assert!(
        (fit.drag_n_m.value - 0.068).abs() <= fit.drag_n_m.ci95,
        "{fit:?}"
    );
    assert!(
        (fit.slope_n_m.value - slope_true).abs() <= fit.slope_n_m.ci95,
        "{fit:?}"
    );
    assert!((h.value - 0.12).abs() <= h.ci95, "{fit:?}");
    assert!(h.ci95 < 0.03, "the intervals are informative: {h:?}");
    // The written calibration drives the simulator like the truth.
    let written = calibration(&fit, &cal);
    for duty in [0.0, 0.3, 0.77, 1.0] {
        let (a, b) = (written.torque_for_duty(duty), cal.torque_for_duty(duty));
        assert!((a - b).abs() < 0.03, "{duty}: {a} vs {b}");
    }
}

#[test]
fn the_95_percent_intervals_cover_the_truth_about_95_percent_of_the_time() {
    let cal = truth(0.1);
    let slope_true = cal.curve_torque_n_m[1] - cal.curve_torque_n_m[0];
    let trials = 300;
    let mut covered = [0usize; 3];
    for seed in 0..trials {
        let fit = fit(&sweep(&cal, 0.03, 1, seed)).unwrap();
        let h = fit.hysteresis_n_m.unwrap();
        covered[0] += ((fit.drag_n_m.value - 0.068).abs() <= fit.drag_n_m.ci95) as usize;
        covered[1] += ((fit.slope_n_m.value - slope_true).abs() <= fit.slope_n_m.ci95) as usize;
        covered[2] += ((h.value - 0.1).abs() <= h.ci95) as usize;
    }
    for c in covered {
        let rate = c as f64 / trials as f64;
        // Binomial sd at 95% over 300 trials is 1.3%: 90-99% is a four-sigma band.
        assert!((0.90..=0.99).contains(&rate), "coverage {rate}");
    }
}

#[test]
fn mirrored_labels_flip_the_sign_of_the_hysteresis_only() {
    // Points at 0% carry no branch here, so that the two labellings are exact mirrors.
    let pts: Vec<BrakePoint> = sweep(&truth(0.12), 0.01, 1, 0)
        .into_iter()
        .map(|p| BrakePoint {
            branch: if p.duty == 0.0 {
                Branch::Unknown
            } else {
                p.branch
            },
            ..p
        })
        .collect();
    let flipped: Vec<BrakePoint> = pts
        .iter()
        .map(|p| BrakePoint {
            branch: match p.branch {
                Branch::Rising => Branch::Falling,
                Branch::Falling => Branch::Rising,
                b => b,
            },
            ..*p
        })
        .collect();
    let (a, b) = (fit(&pts).unwrap(), fit(&flipped).unwrap());
    let (ha, hb) = (a.hysteresis_n_m.unwrap(), b.hysteresis_n_m.unwrap());
    assert!((ha.value + hb.value).abs() < 1e-9, "{ha:?} {hb:?}");
    assert!((a.slope_n_m.value - b.slope_n_m.value).abs() < 1e-9);
}

#[test]
fn bad_input_is_a_clear_error() {
    let e = read_pairs("0 0.07\n128 x\n", "pairs.txt", Some(255)).unwrap_err();
    assert!(e.to_string().contains("pairs.txt line 2"), "{e}");
    assert!(read_pairs("300 1.0\n", "p", Some(255)).is_err());
    assert!(read_pairs("0.5 -1.0\n", "p", None).is_err());
    assert!(read_pairs("0.5 NaN\n", "p", None).is_err());
    assert!(read_pairs("0.5 1.0 sideways\n", "p", None).is_err());
    assert!(read_pairs("0.5\n", "p", None).is_err());
    let two = read_pairs("0 0.068\n255 3.95\n", "datasheet", Some(255)).unwrap();
    assert_eq!(
        fit(&two),
        Err(BrakeCalError::TooFewPoints { needed: 3, got: 2 })
    );
    let flat = read_pairs("0.5 1\n0.5 1.1\n0.5 0.9\n", "p", None).unwrap();
    assert!(matches!(fit(&flat), Err(BrakeCalError::OneDuty { .. })));
    let zeros = read_pairs("0 0\n0.5 0\n1 0\n", "p", None).unwrap();
    assert!(matches!(fit(&zeros), Err(BrakeCalError::NoSlope { .. })));
    assert!(read_pairs("", "p", None).unwrap().is_empty());
    assert!(matches!(fit(&[]), Err(BrakeCalError::TooFewPoints { .. })));
}
