//! `rollator eval`, `generate kinematic` and `import optiodom` end to end, through the binary.

mod skip;

use std::path::Path;

mod common;
use common::{ok, rollator, root};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn the_shipped_kinematic_dataset_is_what_the_generator_makes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("k");
    ok(&rollator(&["generate", "kinematic", "--out", s(&out)]));
    for f in ["dataset.toml", "encoders.txt", "groundtruth.txt"] {
        let shipped = std::fs::read(root().join("datasets/kinematic-loop").join(f)).unwrap();
        let fresh = std::fs::read(out.join(f)).unwrap();
        assert!(
            shipped == fresh,
            "datasets/kinematic-loop/{f} differs from a fresh `rollator generate kinematic`"
        );
    }
    // Writing again into the same place needs --overwrite, and keeps the data when refused.
    let again = rollator(&["generate", "kinematic", "--out", s(&out), "--seed", "5"]);
    assert!(!again.status.success());
    assert_eq!(
        std::fs::read(out.join("encoders.txt")).unwrap(),
        std::fs::read(root().join("datasets/kinematic-loop/encoders.txt")).unwrap()
    );
    ok(&rollator(&[
        "generate",
        "kinematic",
        "--out",
        s(&out),
        "--seed",
        "5",
        "--overwrite",
    ]));
    assert_ne!(
        std::fs::read(out.join("encoders.txt")).unwrap(),
        std::fs::read(root().join("datasets/kinematic-loop/encoders.txt")).unwrap()
    );
}

#[test]
fn eval_writes_estimate_metrics_and_plot_and_agrees_with_ate() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("eval");
    let stdout = ok(&rollator(&[
        "eval",
        "--dataset",
        "datasets/kinematic-loop",
        "--out",
        s(&out),
        "--json",
    ]));
    let m: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    for key in [
        "localizer",
        "ate_rmse",
        "rpe_trans_per_m",
        "drift_percent",
        "final_position_error",
        "final_heading_error",
        "distance",
        "updates",
        "seconds_per_update",
    ] {
        assert!(m.get(key).is_some(), "metrics lack `{key}`: {m}");
    }
    assert_eq!(m["localizer"], "dead-reckoning");
    // The file is stdout's metrics without the wall-clock time, which goes to its own file.
    let read = |f: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(out.join(f)).unwrap()).unwrap()
    };
    let mut results = m.as_object().unwrap().clone();
    let per_update = results.remove("seconds_per_update").unwrap();
    assert_eq!(read("metrics.json"), serde_json::Value::Object(results));
    assert_eq!(
        read("metrics.timing.json"),
        serde_json::json!({ "seconds_per_update": per_update })
    );
    for f in ["trajectory.png", "error.png"] {
        assert_eq!(&std::fs::read(out.join(f)).unwrap()[1..4], b"PNG", "{f}");
    }
    // The encoders carry a scale error: dead reckoning drifts, but stays on the route's scale.
    let ate = m["ate_rmse"].as_f64().unwrap();
    assert!(ate > 0.05 && ate < 1.0, "{ate}");
    assert!(
        (m["distance"].as_f64().unwrap() - 19.17).abs() < 0.05,
        "{m}"
    );
    let drift = m["drift_percent"].as_f64().unwrap();
    let fin = m["final_position_error"].as_f64().unwrap();
    assert!((drift - 100.0 * fin / m["distance"].as_f64().unwrap()).abs() < 1e-9);
    // The written estimate gives the same ATE through `rollator ate`.
    let est = out.join("dead-reckoning.tum");
    let ate_cli = ok(&rollator(&[
        "ate",
        "datasets/kinematic-loop/groundtruth.txt",
        s(&est),
        "--max-diff",
        "0.02",
        "--json",
    ]));
    let a: serde_json::Value = serde_json::from_str(&ate_cli).unwrap();
    assert!(
        (a["rmse"].as_f64().unwrap() - ate).abs() < 1e-9,
        "{a} vs {m}"
    );
    // The human table names the localizer and the output files.
    let table = ok(&rollator(&[
        "eval",
        "--dataset",
        "datasets/kinematic-loop",
        "--out",
        s(&out),
    ]));
    assert!(
        table.contains("dead-reckoning") && table.contains("metrics.json"),
        "{table}"
    );
    // `all` gives an array of the same objects.
    let all = ok(&rollator(&[
        "eval",
        "--dataset",
        "datasets/kinematic-loop",
        "--out",
        s(&out),
        "--localizer",
        "all",
        "--json",
    ]));
    let mut all: serde_json::Value = serde_json::from_str(&all).unwrap();
    let first = all.as_array_mut().unwrap()[0].as_object_mut().unwrap();
    // Everything but the wall-clock time per update is deterministic.
    first.remove("seconds_per_update");
    let mut m = m.as_object().unwrap().clone();
    m.remove("seconds_per_update");
    assert_eq!(*first, m);
}

#[test]
fn eval_explains_what_it_cannot_do() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("eval");
    let bad = rollator(&[
        "eval",
        "--dataset",
        "datasets/kinematic-loop",
        "--out",
        s(&out),
        "--localizer",
        "kalman",
    ]);
    assert!(!bad.status.success());
    let e = String::from_utf8_lossy(&bad.stderr);
    assert!(
        e.contains("unknown localizer `kalman`") && e.contains("dead-reckoning"),
        "{e}"
    );
    // A dataset without ground truth.
    let k = dir.path().join("k");
    ok(&rollator(&["generate", "kinematic", "--out", s(&k)]));
    std::fs::remove_file(k.join("groundtruth.txt")).unwrap();
    let e = rollator(&["eval", "--dataset", s(&k), "--out", s(&out)]);
    assert!(!e.status.success());
    assert!(
        String::from_utf8_lossy(&e.stderr).contains("has no ground truth"),
        "{}",
        String::from_utf8_lossy(&e.stderr)
    );
    // A malformed encoder line is named by file and line.
    let regenerate = || {
        ok(&rollator(&[
            "generate",
            "kinematic",
            "--out",
            s(&k),
            "--overwrite",
        ]))
    };
    regenerate();
    let enc = std::fs::read_to_string(k.join("encoders.txt")).unwrap();
    let mut lines: Vec<&str> = enc.lines().collect();
    let n = lines.iter().position(|l| !l.starts_with('#')).unwrap() + 10;
    lines[n] = "1000.1 12 x";
    std::fs::write(k.join("encoders.txt"), lines.join("\n")).unwrap();
    let e = rollator(&["eval", "--dataset", s(&k), "--out", s(&out)]);
    let msg = String::from_utf8_lossy(&e.stderr);
    assert!(!e.status.success());
    assert!(msg.contains(&format!("encoders.txt:{}", n + 1)), "{msg}");
    // So is a ground-truth position too large to be one (its square overflows).
    regenerate();
    let gt = std::fs::read_to_string(k.join("groundtruth.txt")).unwrap();
    let mut lines: Vec<String> = gt.lines().map(str::to_string).collect();
    let n = lines.iter().position(|l| !l.starts_with('#')).unwrap() + 25;
    let mut fields: Vec<&str> = lines[n].split_whitespace().collect();
    fields[1] = "1e300";
    lines[n] = fields.join(" ");
    std::fs::write(k.join("groundtruth.txt"), lines.join("\n")).unwrap();
    let e = rollator(&["eval", "--dataset", s(&k), "--out", s(&out)]);
    let msg = String::from_utf8_lossy(&e.stderr);
    assert!(!e.status.success());
    assert!(msg.contains(&format!("groundtruth.txt:{}", n + 1)), "{msg}");
    assert!(msg.contains("1e300"), "{msg}");
}

#[test]
fn eval_on_camera_ground_truth_says_why_not() {
    let tum = root().join("../shared/data/tum_fr2_desk");
    if !tum.is_dir() {
        skip::skip(&format!("{} is not there", tum.display()));
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let e = rollator(&[
        "eval",
        "--dataset",
        s(&tum),
        "--out",
        s(&dir.path().join("e")),
    ]);
    assert!(!e.status.success());
    let msg = String::from_utf8_lossy(&e.stderr);
    assert!(msg.contains("ground truth"), "{msg}");
}

/// A real robot's run through `import optiodom` and `eval`: the reported ATE is that of dead
/// reckoning against OptiTrack, and the final error matches the direct computation's 8.5 cm.
#[test]
fn imported_optiodom_run_is_evaluated() {
    let session = root().join("../shared/data/optiodom/circular/231220200134");
    if !session.is_dir() {
        skip::skip(&format!("{} is not there", session.display()));
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let ds = dir.path().join("run1");
    let imported = ok(&rollator(&[
        "import",
        "optiodom",
        s(&session.join("231220200134_run-01.csv")),
        "--metadata",
        s(&session.join("231220200134_metadata.csv")),
        "--out",
        s(&ds),
    ]));
    assert!(
        imported.contains("2796.8 counts per wheel revolution"),
        "{imported}"
    );
    ok(&rollator(&["dataset", "check", s(&ds)]));
    let m: serde_json::Value = serde_json::from_str(&ok(&rollator(&[
        "eval",
        "--dataset",
        s(&ds),
        "--out",
        s(&dir.path().join("e")),
        "--json",
    ])))
    .unwrap();
    let (ate, fin, dist) = (
        m["ate_rmse"].as_f64().unwrap(),
        m["final_position_error"].as_f64().unwrap(),
        m["distance"].as_f64().unwrap(),
    );
    println!("optiodom circular run 1: ATE {ate:.3} m, final {fin:.3} m over {dist:.2} m");
    assert!((fin - 0.085).abs() < 0.005, "{m}");
    assert!(ate > 0.01 && ate < 0.2, "{m}");
    assert!(dist > 9.0 && dist < 10.5, "{m}");
    // Every one of the run file's 2067 rows is a pose of both trajectories.
    assert_eq!(m["matched"].as_u64().unwrap(), 2067);
}
