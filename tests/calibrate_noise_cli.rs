//! `rollator calibrate motion-noise` and `landmark-noise` from the command line: on simulated
//! recordings they run, print intervals, and `--write` leaves a configuration that loads with
//! the new values and its comments; bad datasets are clear errors naming the dataset.

use std::path::Path;
use std::process::{Command, Output};

fn rollator(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rollator"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("the rollator binary runs")
}

fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn shipped_config_copy(dir: &Path) -> std::path::PathBuf {
    let file = dir.join("rollator.toml");
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("rollator.toml"),
        &file,
    )
    .unwrap();
    file
}

fn load(file: &Path) -> rollator::config::RunConfig {
    rollator::config::load_toml(file).expect("the written configuration loads")
}

#[test]
fn motion_noise_on_a_simulated_walk_writes_a_config_that_loads() {
    let dir = tempfile::tempdir().unwrap();
    let walk = dir.path().join("walk");
    ok(&rollator(&[
        "simulate",
        "--world",
        "obstacle-course",
        "--floor",
        "dusty",
        "--duration",
        "20",
        "--no-rgb",
        "--frame-rate",
        "5",
        "--depth-decimation",
        "8",
        "--out",
        walk.to_str().unwrap(),
    ]));
    let config = shipped_config_copy(dir.path());
    let before = std::fs::read_to_string(&config).unwrap();
    let text = ok(&rollator(&[
        "calibrate",
        "motion-noise",
        "--dataset",
        walk.to_str().unwrap(),
        "--window",
        "0.5",
        "--write",
        config.to_str().unwrap(),
        "--json",
    ]));
    let report: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    let params = report["fit"]["parameters"].as_array().unwrap();
    let written = load(&config);
    let m = &written.localizer.motion;
    let shipped = rollator::config::MotionNoiseConfig::default();
    for p in params {
        let name = p["name"].as_str().unwrap();
        let v = p["value"].as_f64().unwrap();
        let (lo, hi) = (p["lower"].as_f64().unwrap(), p["upper"].as_f64().unwrap());
        assert!(lo <= v && v <= hi, "{name}: {v} outside [{lo}, {hi}]");
        let got = match name {
            "rot_var_per_rad" => m.rot_var_per_rad,
            "rot_var_per_m" => m.rot_var_per_m,
            "travel_var_per_m" => m.travel_var_per_m,
            "travel_var_per_rad" => m.travel_var_per_rad,
            _ => m.brake_slip_var_per_m,
        };
        if p["determined"].as_bool().unwrap() {
            assert!(
                (got - v).abs() <= 1e-3 * v.abs() + 1e-15,
                "{name}: wrote {got}, fitted {v}"
            );
        } else {
            // No braking in a simulated walk: the brake term is left as it was.
            assert_eq!(name, "brake_slip_var_per_m");
            assert_eq!(got, shipped.brake_slip_var_per_m);
        }
    }
    // The simulator's encoders are far better than the shipped guess: the travel term changed.
    assert_ne!(m.travel_var_per_m, shipped.travel_var_per_m);
    let after = std::fs::read_to_string(&config).unwrap();
    assert!(after.contains("# alpha_3: travel variance per metre travelled"));
    assert_eq!(before.lines().count(), after.lines().count());
    // Comment lines above a rewritten key stay too.
    for line in before.lines().filter(|l| l.trim_start().starts_with('#')) {
        assert!(after.contains(line), "lost: {line}");
    }
    // Everything outside [localizer.motion] is untouched.
    let other = |s: &str| {
        s.lines()
            .filter(|l| !l.contains("_var_per_"))
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(other(&before), other(&after));

    // The table and the snippet, without --write.
    let table = ok(&rollator(&[
        "calibrate",
        "motion-noise",
        "--dataset",
        walk.to_str().unwrap(),
    ]));
    assert!(
        table.contains("95% interval") && table.contains("[localizer.motion]"),
        "{table}"
    );
}

#[test]
fn landmark_noise_on_the_shipped_corner_recording() {
    let dir = tempfile::tempdir().unwrap();
    let config = shipped_config_copy(dir.path());
    let table = ok(&rollator(&[
        "calibrate",
        "landmark-noise",
        "--dataset",
        "datasets/corner-dusty",
        "--every",
        "2",
        "--write",
        config.to_str().unwrap(),
    ]));
    assert!(
        table.contains("95% interval") && table.contains("mean range residual"),
        "{table}"
    );
    let written = load(&config).landmarks;
    let shipped = rollator::config::LandmarkConfig::default();
    // The renderer's tags are sharper than the shipped sigmas assume.
    assert!(
        written.bearing_sigma_per_m < shipped.bearing_sigma_per_m,
        "{written:?}"
    );
    assert!(written.range_sigma_per_m + written.range_sigma_m > 0.0);
    assert_eq!(written.family, shipped.family);
}

#[test]
fn datasets_without_ground_truth_or_motion_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let ds = dir.path().join("nogt");
    std::fs::create_dir(&ds).unwrap();
    std::fs::write(ds.join("encoders.txt"), "0.00 0 0\n0.01 1 1\n").unwrap();
    let out = rollator(&[
        "calibrate",
        "motion-noise",
        "--dataset",
        ds.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("nogt") && err.contains("ground truth"),
        "{err}"
    );
    let out = rollator(&[
        "calibrate",
        "landmark-noise",
        "--dataset",
        ds.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("nogt") && err.contains("ground truth"),
        "{err}"
    );

    // Ground truth but standing still: too little motion.
    let still = dir.path().join("still");
    std::fs::create_dir(&still).unwrap();
    std::fs::write(
        still.join("dataset.toml"),
        "groundtruth_body = \"rear-axle\"\n",
    )
    .unwrap();
    let mut enc = String::new();
    let mut gt = String::new();
    for k in 0..3000 {
        let t = k as f64 * 0.01;
        enc.push_str(&format!("{t:.2} 0 0\n"));
        gt.push_str(&format!("{t:.2} 0 0 0 0 0 0 1\n"));
    }
    std::fs::write(still.join("encoders.txt"), enc).unwrap();
    std::fs::write(still.join("groundtruth.txt"), gt).unwrap();
    let out = rollator(&[
        "calibrate",
        "motion-noise",
        "--dataset",
        still.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("still") && err.contains("too little motion"),
        "{err}"
    );
}
