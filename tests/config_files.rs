//! The shipped calibration and run configuration load, and every kind of mistake in them is reported
//! by file, line and key, both by the library and by `rollator config check`.

use rollator::config::{
    load_toml, parse_toml, BrakeCalibration, EncoderCalibration, KinectCalibration, LoadedConfig,
    RunConfig, WalkerCalibration,
};
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn text(rel: &str) -> String {
    std::fs::read_to_string(root().join(rel)).unwrap()
}

#[test]
fn shipped_files_load() {
    let c = LoadedConfig::load(&root().join("rollator.toml")).unwrap();
    assert_eq!(c.calibration.walker.mass.mass_kg, 31.5);
    assert_eq!(c.calibration.encoders.counts_per_revolution, 256.0);
    assert_eq!(c.calibration.kinect.mount.height_m, 0.495);
    assert_eq!(c.calibration.kinect.mount.ahead_of_rear_axle_m, 0.41);
    assert!((c.calibration.brakes.torque_for_duty(1.0) - 3.944).abs() < 1e-12);
    assert_eq!(c.run.control.d_min_m, 0.5);
    assert_eq!(c.run.control.d_max_m, 1.25);
    // The compiled-in defaults are the same files.
    assert_eq!(LoadedConfig::builtin().calibration, c.calibration);
    assert_eq!(LoadedConfig::builtin().run, c.run);
}

/// Replaces the first line starting with `key =` by `key = value`.
fn with_value(src: &str, key: &str, value: &str) -> (String, usize) {
    let mut line_no = 0;
    let out: Vec<String> = src
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if line_no == 0 && l.trim_start().starts_with(&format!("{key} ")) {
                line_no = i + 1;
                format!("{key} = {value}")
            } else {
                l.to_string()
            }
        })
        .collect();
    assert!(line_no > 0, "{key} not found");
    (out.join("\n"), line_no)
}

fn expect_problem<T: serde::de::DeserializeOwned + rollator::config::Validate + std::fmt::Debug>(
    file: &str,
    key: &str,
    value: &str,
    full_key: &str,
    expected: &str,
) {
    let (src, line) = with_value(&text(file), key, value);
    let err = parse_toml::<T>(Path::new(file), &src).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.starts_with(&format!("{file}:{line}: key `{full_key}`")),
        "{msg}"
    );
    assert!(msg.contains(expected), "{msg}");
}

#[test]
fn out_of_range_values_are_named() {
    expect_problem::<WalkerCalibration>(
        "calibration/walker.toml",
        "mass_kg",
        "0.0",
        "mass.mass_kg",
        "positive",
    );
    expect_problem::<WalkerCalibration>(
        "calibration/walker.toml",
        "inertia_kg_m2",
        "-2.0",
        "mass.inertia_kg_m2",
        "positive",
    );
    expect_problem::<EncoderCalibration>(
        "calibration/encoders.toml",
        "sign_left",
        "2",
        "sign_left",
        "1 or -1",
    );
    expect_problem::<EncoderCalibration>(
        "calibration/encoders.toml",
        "counter_bits",
        "70",
        "counter_bits",
        "[2, 64]",
    );
    expect_problem::<KinectCalibration>(
        "calibration/kinect.toml",
        "max_range_m",
        "0.5",
        "depth.max_range_m",
        "greater than",
    );
    expect_problem::<BrakeCalibration>(
        "calibration/brakes.toml",
        "response_time_s",
        "2.0",
        "response_time_s",
        "[0, 1]",
    );
    // A problem between two keys is reported on the second one, at its own line.
    let (src, _) = with_value(
        &text("calibration/brakes.toml"),
        "curve_duty",
        "[0.0, 0.5, 1.0]",
    );
    let e = parse_toml::<BrakeCalibration>(Path::new("brakes.toml"), &src)
        .unwrap_err()
        .to_string();
    let torque_line = src
        .lines()
        .position(|l| l.starts_with("curve_torque_n_m"))
        .unwrap()
        + 1;
    assert!(
        e.starts_with(&format!(
            "brakes.toml:{torque_line}: key `curve_torque_n_m`: expected as many points"
        )),
        "{e}"
    );
    expect_problem::<RunConfig>(
        "rollator.toml",
        "d_max_m",
        "0.4",
        "control.d_max_m",
        "greater than `control.d_min_m`",
    );
    expect_problem::<RunConfig>(
        "rollator.toml",
        "occupied_ratio",
        "1.5",
        "map.occupied_ratio",
        "[0, 1]",
    );
    expect_problem::<RunConfig>(
        "rollator.toml",
        "encoder_fraction",
        "1.5",
        "localizer.fastslam.encoder_fraction",
        "[0, 1]",
    );
}

/// `[control.predictive]`: nonsense refused with file, line and key.
#[test]
fn predictive_settings_out_of_range_are_named() {
    for (key, value, expected) in [
        ("horizon_s", "0.0", "[0.1, 5]"),
        ("horizon_s", "-1.5", "[0.1, 5]"),
        // 1.5 m/s over 3 s is 4.5 m, with the footprint past half the 10 m window.
        ("horizon_s", "3.0", "fits in half of [map] window_m (5 m)"),
        ("time_step_s", "0.0", "[0.005, horizon_s (1 s)]"),
        ("time_step_s", "2.0", "[0.005, horizon_s (1 s)]"),
        ("brake_levels", "[]", "1 to 12 duties, each in [0, 1]"),
        (
            "brake_levels",
            "[0.0, 1.5]",
            "1 to 12 duties, each in [0, 1]",
        ),
        ("footprint_margin_m", "-0.05", "[0, 0.5]"),
        ("footprint_margin_m", "3.0", "[0, 0.5]"),
        ("side_memory_s", "-1.0", "[0, 60]"),
        ("max_speed_m_per_s", "0.0", "[0.1, 3]"),
        ("contact_speed_drop_m_per_s", "0.0", "a positive number"),
        ("contact_release_s", "-0.5", "[0, 10]"),
        ("intent_time_constant_s", "0.0", "[0.01, 10]"),
    ] {
        expect_problem::<RunConfig>(
            "rollator.toml",
            key,
            value,
            &format!("control.predictive.{key}"),
            expected,
        );
    }
    // The shipped defaults are the library's.
    let c = LoadedConfig::load(&root().join("rollator.toml")).unwrap();
    assert_eq!(
        c.run.control.predictive,
        rollator::config::PredictiveConfig::default()
    );
    // A smaller map window makes the shipped horizon too long for it.
    let (src, _) = with_value(&text("rollator.toml"), "window_m", "4.0");
    let e = parse_toml::<RunConfig>(Path::new("rollator.toml"), &src)
        .unwrap_err()
        .to_string();
    let line = src
        .lines()
        .position(|l| l.starts_with("horizon_s"))
        .unwrap()
        + 1;
    assert!(
        e.starts_with(&format!(
            "rollator.toml:{line}: key `control.predictive.horizon_s`: expected a horizon whose reach"
        )),
        "{e}"
    );
}

#[test]
fn unknown_keys_and_names_are_rejected() {
    let src =
        text("calibration/walker.toml").replace("mass_kg = 31.5", "mass_kg = 31.5\nmass_lb = 69.4");
    let e = parse_toml::<WalkerCalibration>(Path::new("walker.toml"), &src)
        .unwrap_err()
        .to_string();
    assert!(e.contains("mass_lb") && e.contains("unknown field"), "{e}");
    let (src, line) = with_value(&text("rollator.toml"), "kind", "\"kalman\"");
    let e = parse_toml::<RunConfig>(Path::new("rollator.toml"), &src)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with(&format!("rollator.toml:{line}: key `localizer.kind`")),
        "{e}"
    );
    assert!(
        e.contains("dead-reckoning"),
        "the message lists what is expected: {e}"
    );
}

#[test]
fn a_missing_calibration_file_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let run = text("rollator.toml").replace("calibration/kinect.toml", "calibration/no-such.toml");
    std::fs::write(dir.path().join("rollator.toml"), run).unwrap();
    let e = LoadedConfig::load(&dir.path().join("rollator.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("no-such.toml: cannot read"), "{e}");
    assert!(
        e.contains("walker.toml: cannot read"),
        "every missing file is listed: {e}"
    );
}

#[test]
fn config_check_reports_problems_and_exits_non_zero() {
    let bin = env!("CARGO_BIN_EXE_rollator");
    let ok = Command::new(bin)
        .current_dir(root())
        .args(["config", "check", "rollator.toml"])
        .output()
        .unwrap();
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    for f in ["walker", "encoders", "kinect", "brakes"] {
        let out = Command::new(bin)
            .current_dir(root())
            .args(["config", "check", &format!("calibration/{f}.toml")])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{f}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let dir = tempfile::tempdir().unwrap();
    let (bad, line) = with_value(
        &text("calibration/encoders.toml"),
        "counts_per_revolution",
        "-256.0",
    );
    let f = dir.path().join("encoders.toml");
    std::fs::write(&f, bad).unwrap();
    let out = Command::new(bin)
        .args(["config", "check"])
        .arg(&f)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains(&format!("encoders.toml:{line}: key `counts_per_revolution`: expected a positive number, found -256")),
        "{stderr}"
    );
    // Loading the same file through the library agrees.
    assert!(load_toml::<EncoderCalibration>(&f).is_err());
}
