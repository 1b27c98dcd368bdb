//! `rollator eval --localizer all` on a landmark dataset without images (UTIAS MR.CLAM style):
//! `landmarks.txt` plus odometry as velocities (`velocity.txt`) or encoder counts, written in the
//! test with the dataset writer. FastSLAM must beat dead reckoning on a miscalibrated odometry.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rollator::config::OdometryCalibration;
use rollator::dataset::{DatasetConfig, DatasetWriter, GroundTruthBody};
use rollator::geometry::{angle_diff, pose3_from_pose2, Pose2};
use rollator::sensors::{EncoderReading, GroundTruthPose, LandmarkObservation, VelocitySample};
use std::path::Path;
use std::process::Command;

const T0: f64 = 1000.0;
const DT: f64 = 0.02;
const SPEED: f64 = 0.5;
/// Every 5th odometry sample (10 Hz) the detector reports what it sees.
const OBSERVE_EVERY: usize = 5;
const MAX_RANGE_M: f64 = 4.0;
const HALF_FOV_RAD: f64 = 30.0 * std::f64::consts::PI / 180.0;

/// Twelve landmarks on the walls of a 6.5 m x 6.5 m room around the loop.
const LANDMARKS: [(f64, f64); 12] = [
    (4.75, -0.25),
    (4.75, 2.25),
    (4.75, 4.75),
    (4.0, 5.5),
    (1.5, 5.5),
    (-1.0, 5.5),
    (-1.75, 4.75),
    (-1.75, 2.25),
    (-1.75, -0.25),
    (-1.0, -1.0),
    (1.5, -1.0),
    (4.0, -1.0),
];

/// The true commands, one per odometry interval: two laps of a rounded square, each side a 3 m
/// straight and a 90 degree left turn of 2.5 s (radius 0.80 m), all at 0.5 m/s.
fn true_commands() -> Vec<(f64, f64)> {
    let straight = (3.0 / SPEED / DT).round() as usize;
    let turn_s = 2.5;
    let turn = (turn_s / DT).round() as usize;
    let omega = std::f64::consts::FRAC_PI_2 / turn_s;
    let mut out = Vec::new();
    for _ in 0..2 * 4 {
        out.extend(std::iter::repeat_n((SPEED, 0.0), straight));
        out.extend(std::iter::repeat_n((SPEED, omega), turn));
    }
    out
}

/// The exact pose after holding `v`, `omega` for `dt` (closed form of the arc).
fn advance(p: Pose2, v: f64, omega: f64, dt: f64) -> Pose2 {
    if omega.abs() < 1e-12 {
        return Pose2::new(
            p.x + v * dt * p.heading.cos(),
            p.y + v * dt * p.heading.sin(),
            p.heading,
        );
    }
    let r = v / omega;
    let h = p.heading + omega * dt;
    Pose2::new(
        p.x + r * (h.sin() - p.heading.sin()),
        p.y - r * (h.cos() - p.heading.cos()),
        h,
    )
}

/// The true pose at every odometry stamp: `T0 + k DT`, k = 0..=commands.
fn true_poses(commands: &[(f64, f64)]) -> Vec<Pose2> {
    let mut p = Pose2::new(0.0, 0.0, 0.0);
    let mut out = vec![p];
    for &(v, omega) in commands {
        p = advance(p, v, omega, DT);
        out.push(p);
    }
    out
}

/// Writes ground truth and landmark observations (noise: 2 cm + 2 %/m in range, 0.01 rad in
/// bearing), and lets `odometry` write its stream; returns the number of observations.
fn write_dataset(
    dir: &Path,
    config: &DatasetConfig,
    rng: &mut ChaCha8Rng,
    odometry: impl FnOnce(&mut DatasetWriter, &[(f64, f64)], &[Pose2], &mut ChaCha8Rng),
) -> usize {
    let commands = true_commands();
    let poses = true_poses(&commands);
    let mut w = DatasetWriter::create(dir, config).unwrap();
    odometry(&mut w, &commands, &poses, rng);
    let unit = Normal::new(0.0, 1.0).unwrap();
    let mut seen = 0;
    for (k, p) in poses.iter().enumerate() {
        let t = T0 + k as f64 * DT;
        w.write_ground_truth(&GroundTruthPose {
            t,
            pose: pose3_from_pose2(p),
        })
        .unwrap();
        if k % OBSERVE_EVERY != 0 {
            continue;
        }
        for (id, &(lx, ly)) in LANDMARKS.iter().enumerate() {
            let (dx, dy) = (lx - p.x, ly - p.y);
            let range = dx.hypot(dy);
            let bearing = angle_diff(dy.atan2(dx), p.heading);
            if range > MAX_RANGE_M || bearing.abs() > HALF_FOV_RAD {
                continue;
            }
            let range_sigma = 0.02 + 0.02 * range;
            w.write_landmark(&LandmarkObservation {
                t,
                id: id as u32,
                range: (range + range_sigma * unit.sample(rng)).max(0.0),
                bearing: bearing + 0.01 * unit.sample(rng),
            })
            .unwrap();
            seen += 1;
        }
    }
    w.finish().unwrap();
    seen
}

fn config(odometry: Option<OdometryCalibration>) -> DatasetConfig {
    DatasetConfig {
        name: "landmark loop".into(),
        groundtruth_body: GroundTruthBody::RearAxle,
        odometry,
        ..DatasetConfig::default()
    }
}

/// The shipped configuration with a motion model wide enough for odometry that is a few percent
/// off (the variances shipped before they were fitted to the simulator's well-calibrated wheels,
/// 16 times the fitted ones). The filters' motion noise has to cover what the encoders get wrong:
/// on a miscalibrated walker that is the bias `rollator calibrate motion-noise` reports, and the
/// shipped values, fitted to unbiased wheels, are 6 standard deviations short of a 2 % wheel.
fn wide_motion_noise_config(dir: &Path) -> std::path::PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("rollator.toml")).unwrap();
    let calibration = format!("\"{}/calibration/", root.display());
    let mut out = String::new();
    for line in text.lines() {
        let key = line.split('=').next().unwrap_or("").trim();
        let line = match key {
            "rot_var_per_rad" => "rot_var_per_rad = 0.004".to_string(),
            "rot_var_per_m" => "rot_var_per_m = 0.0004".to_string(),
            "travel_var_per_m" => "travel_var_per_m = 0.0004".to_string(),
            "travel_var_per_rad" => "travel_var_per_rad = 0.0001".to_string(),
            _ => line.replace("\"calibration/", &calibration),
        };
        out.push_str(&line);
        out.push('\n');
    }
    let file = dir.join("wide-motion-noise.toml");
    std::fs::write(&file, out).unwrap();
    file
}

/// Runs `rollator eval --localizer all --json` (with `config` when given) and returns
/// (localizer, ATE, observations used).
fn eval_all(dataset: &Path, out: &Path, config: Option<&Path>) -> Vec<(String, f64, u64)> {
    let mut command = Command::new(env!("CARGO_BIN_EXE_rollator"));
    command.args(["eval", "--dataset"]).arg(dataset);
    if let Some(config) = config {
        command.arg("--config").arg(config);
    }
    let run = command
        .args(["--localizer", "all", "--json", "--out"])
        .arg(out)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    let rows = json.as_array().expect("a JSON array for --localizer all");
    rows.iter()
        .map(|m| {
            (
                m["localizer"].as_str().unwrap().to_string(),
                m["ate_rmse"].as_f64().unwrap(),
                m["counts"]["observations_used"].as_u64().unwrap(),
            )
        })
        .collect()
}

/// FastSLAM 1.0 and 2.0 each under a third of dead reckoning's ATE, having used landmarks.
fn assert_fastslam_beats_dead_reckoning(rows: &[(String, f64, u64)]) {
    let names: Vec<&str> = rows.iter().map(|r| r.0.as_str()).collect();
    assert_eq!(
        names,
        [
            "dead-reckoning",
            "histogram-pf",
            "fastslam1",
            "fastslam2",
            "scan-matching"
        ]
    );
    let ate = |name: &str| rows.iter().find(|r| r.0 == name).unwrap();
    let dr = ate("dead-reckoning").1;
    eprintln!("ATE [m]: {rows:?}");
    assert!(dr > 0.5, "the bias should make dead reckoning drift: {dr}");
    for name in ["fastslam1", "fastslam2"] {
        let (_, a, used) = ate(name);
        assert!(*a < dr / 3.0, "{name} ATE {a} m vs dead reckoning {dr} m");
        assert!(*used > 0, "{name} used no landmarks");
    }
}

#[test]
fn fastslam_from_landmarks_and_biased_velocity_odometry() {
    let dir = tempfile::tempdir().unwrap();
    let ds = dir.path().join("ds");
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let seen = write_dataset(&ds, &config(None), &mut rng, |w, commands, _, rng| {
        // A gyro reading 0.03 rad/s too far counter-clockwise, and a little white noise.
        let omega_noise = Normal::new(0.03, 0.005).unwrap();
        for (k, &(v, omega)) in commands.iter().chain([&(0.0, 0.0)]).enumerate() {
            w.write_velocity(&VelocitySample {
                t: T0 + k as f64 * DT,
                v_m_per_s: v * (1.0 + 0.005 * rng.random_range(-1.0..1.0)),
                omega_rad_per_s: omega + omega_noise.sample(rng),
            })
            .unwrap();
        }
    });
    assert!(seen > 500, "only {seen} observations");
    let config = wide_motion_noise_config(dir.path());
    let rows = eval_all(&ds, &dir.path().join("eval"), Some(&config));
    assert_fastslam_beats_dead_reckoning(&rows);
    // Dead reckoning consumed every velocity interval.
    let metrics: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("eval/metrics.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(
        metrics[0]["updates"].as_u64().unwrap(),
        true_commands().len() as u64
    );

    // The table names the odometry used.
    let table = Command::new(env!("CARGO_BIN_EXE_rollator"))
        .args(["eval", "--dataset"])
        .arg(&ds)
        .args(["--localizer", "dead-reckoning", "--out"])
        .arg(dir.path().join("table"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&table.stdout);
    assert!(
        text.contains(&format!(
            "{} velocity samples (velocity.txt)",
            true_commands().len() + 1
        )),
        "{text}"
    );
}

#[test]
fn fastslam_from_landmarks_and_miscalibrated_encoders() {
    let odo = OdometryCalibration {
        counts_per_revolution: 1024.0,
        wheel_diameter_left_m: 0.204,
        wheel_diameter_right_m: 0.204,
        track_m: 0.64,
        sign_left: 1,
        sign_right: 1,
        counter_bits: 32,
        max_wheel_speed_m_per_s: 3.0,
    };
    let dir = tempfile::tempdir().unwrap();
    let ds = dir.path().join("ds");
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let mpc = std::f64::consts::PI * 0.204 / 1024.0;
    write_dataset(&ds, &config(Some(odo)), &mut rng, |w, commands, _, _| {
        // The right wheel is 2 % larger than calibrated: its counts fall short, the encoders
        // report a steady clockwise turn (about -0.015 rad/s at 0.5 m/s).
        let (mut left, mut right) = (0.0, 0.0);
        for (k, step) in std::iter::once(None)
            .chain(commands.iter().map(Some))
            .enumerate()
        {
            if let Some(&(v, omega)) = step {
                left += (v - omega * 0.32) * DT;
                right += (v + omega * 0.32) * DT;
            }
            w.write_encoder(&EncoderReading {
                t: T0 + k as f64 * DT,
                left: (left / mpc).round() as i64,
                right: (right / mpc / 1.02).round() as i64,
            })
            .unwrap();
        }
    });
    let config = wide_motion_noise_config(dir.path());
    let rows = eval_all(&ds, &dir.path().join("eval"), Some(&config));
    assert_fastslam_beats_dead_reckoning(&rows);
}

#[test]
fn without_odometry_eval_says_both_streams_are_missing() {
    let dir = tempfile::tempdir().unwrap();
    let ds = dir.path().join("ds");
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    write_dataset(&ds, &config(None), &mut rng, |_, _, _, _| {});
    let run = Command::new(env!("CARGO_BIN_EXE_rollator"))
        .args(["eval", "--dataset"])
        .arg(&ds)
        .args(["--localizer", "fastslam2", "--out"])
        .arg(dir.path().join("eval"))
        .output()
        .unwrap();
    assert!(!run.status.success());
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(
        err.contains("has no odometry: encoders.txt and velocity.txt are both missing"),
        "{err}"
    );
}
