//! Which run configuration the commands use: `--config FILE`, else `./rollator.toml` in the
//! current directory, else the built-in copy; and the files a run writes say which it was.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The binary run in `dir`.
fn rollator_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rollator"))
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap()
}

fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout.clone()).unwrap()
}

/// A short walk toward the corner world's wall (open-loop braking brakes within 5 s).
fn short_run(dir: &Path, out: &str) -> serde_json::Value {
    ok(&rollator_in(
        dir,
        &[
            "run",
            "--world",
            "corner",
            "--duration",
            "5",
            "--depth-decimation",
            "4",
            "--out",
            out,
        ],
    ));
    serde_json::from_str(&std::fs::read_to_string(dir.join(out).join("summary.json")).unwrap())
        .unwrap()
}

/// The brake lines of a brakes.txt with a non-zero duty on either side.
fn braking_lines(file: &Path) -> usize {
    let text = std::fs::read_to_string(file).unwrap();
    let lines: Vec<&str> = text.lines().filter(|l| !l.starts_with('#')).collect();
    assert!(
        lines.len() > 100,
        "{}: {} commands",
        file.display(),
        lines.len()
    );
    lines
        .iter()
        .filter(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            assert_eq!(f.len(), 3, "{l}");
            f[1] != "0" || f[2] != "0"
        })
        .count()
}

fn same_file(a: &str, b: &Path) -> bool {
    std::fs::canonicalize(a).unwrap() == std::fs::canonicalize(b).unwrap()
}

#[test]
fn run_uses_the_rollator_toml_of_the_current_directory_else_the_builtin() {
    // A directory with its own rollator.toml (controller none) and the calibration it names,
    // relative to it.
    let walker = tempfile::tempdir().unwrap();
    let shipped = std::fs::read_to_string(root().join("rollator.toml")).unwrap();
    let line = shipped
        .lines()
        .find(|l| l.starts_with("controller ="))
        .expect("the shipped rollator.toml names its controller");
    std::fs::write(
        walker.path().join("rollator.toml"),
        shipped.replace(line, "controller = \"none\""),
    )
    .unwrap();
    std::fs::create_dir(walker.path().join("calibration")).unwrap();
    for f in ["walker", "encoders", "kinect", "brakes"] {
        std::fs::copy(
            root().join(format!("calibration/{f}.toml")),
            walker.path().join(format!("calibration/{f}.toml")),
        )
        .unwrap();
    }
    let s = short_run(walker.path(), "found");
    assert_eq!(s["controller"], "none", "{s}");
    assert!(
        same_file(
            s["config"].as_str().unwrap(),
            &walker.path().join("rollator.toml")
        ),
        "{s}"
    );
    assert_eq!(braking_lines(&walker.path().join("found/brakes.txt")), 0);

    // Without one, the built-in configuration (predictive braking) is used and recorded.
    let bare = tempfile::tempdir().unwrap();
    let s = short_run(bare.path(), "builtin");
    assert_eq!(s["controller"], "predictive", "{s}");
    assert_eq!(s["config"], "built-in", "{s}");
    // (The user turns at the corner with room to spare, so the predictive law rightly does not
    // brake in this walk: what is recorded is the controller's name, asserted above.)

    // A broken rollator.toml in the directory is reported, not passed over.
    std::fs::write(
        bare.path().join("rollator.toml"),
        shipped.replace(line, "controller = \"sometimes\""),
    )
    .unwrap();
    let out = rollator_in(bare.path(), &["run", "--duration", "1", "--out", "x"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("rollator.toml:") && err.contains("control.controller"),
        "{err}"
    );
}

/// Every command that reads a run configuration takes `--config` and reports a bad one by file.
#[test]
fn every_command_reading_a_configuration_takes_config() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no-such.toml");
    let m = missing.to_str().unwrap();
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    let commands: Vec<Vec<&str>> = vec![
        vec!["run", "--out", o],
        vec!["replay", "--dataset", "datasets/corner-dusty", "--out", o],
        vec!["eval", "--dataset", "datasets/kinematic-loop", "--out", o],
        vec![
            "map",
            "save",
            "--dataset",
            "datasets/corner-dusty",
            "--out",
            o,
        ],
        vec!["deploy", "--simulate", "--duration", "1"],
        vec!["record", "--simulate", "--duration", "1"],
        vec!["simulate", "--out", o],
        vec!["experiment", "corner", "--out", o],
        vec!["experiment", "course", "--out", o],
        vec!["demo", "--out", o],
        vec!["reproduce", "--out", o],
        vec!["calibrate", "tags", "datasets/corner-dusty", "--out", o],
    ];
    for args in commands {
        let mut all = args.clone();
        all.extend(["--config", m]);
        let r = rollator_in(&root(), &all);
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(!r.status.success(), "{args:?} ran");
        assert!(
            err.contains(&format!("{m}: cannot read")),
            "{args:?}: {err}"
        );
    }
    assert!(!out.exists());
}
