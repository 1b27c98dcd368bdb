//! Same seed, same bits: a seeded closed-loop run and a replay of the shipped recording write
//! exactly the commands and collisions they wrote before the loops were made one (issue 13;
//! the hashes were recorded with that day's main), and a run with the tag detector on its own
//! thread is as reproducible as one without; and `simulate`, `run`, `eval` twice and `experiment
//! corner|course` on one thread and two write the same bits in every file but the wall-clock ones
//! (issue 16).

use sha2::{Digest, Sha256};
use std::path::Path;
use std::process::Command;

fn rollator(args: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_rollator"))
        .args(args)
        // The repository's own rollator.toml is the built-in; run where nothing else is found.
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "rollator {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn sha256(file: &Path) -> String {
    let bytes = std::fs::read(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    sha256_bytes(&bytes)
}

fn sha256_bytes(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

#[test]
fn a_seeded_closed_loop_run_writes_the_recorded_commands_and_collisions() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    rollator(&[
        "run",
        "--world",
        "obstacle-course",
        "--controller",
        "open-loop",
        "--seed",
        "7",
        "--duration",
        "30",
        "--depth-decimation",
        "4",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(
        sha256(&out.join("brakes.txt")),
        "c8dd4268936fb4c5dded7623622487d8b40bb4f2837406d92aeee6ff4ba29a99"
    );
    // The walk, and so both files, changed on 2026-12-23 when users began to back off straight
    // and give room after a bump (issue 15 item 1); the hashes are of that walk, identical in the
    // test and release profiles. collisions.txt has gained columns (issue 15: what each contact
    // counted as): its first four columns under the old header are what is hashed.
    assert_eq!(
        sha256_bytes(old_collisions_format(&out.join("collisions.txt")).as_bytes()),
        "293a3e932680ca77ae58dea8c3119e4d3cfbf47167339c6e5342446dd4f6846b"
    );
}

/// collisions.txt as it was written before issue 15: two header lines and `timestamp category x y`.
fn old_collisions_format(file: &Path) -> String {
    let text = std::fs::read_to_string(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    let mut old = String::from(
        "# collisions of the walker with the world (one line per contact event)\n\
         # timestamp category x y   (category: front | side | wheel; x y of the rear-axle midpoint, m)\n",
    );
    for line in text.lines().filter(|l| !l.starts_with('#')) {
        let fields: Vec<&str> = line.split_whitespace().collect();
        assert_eq!(fields.len(), 11, "{line}");
        old.push_str(&fields[..4].join(" "));
        old.push('\n');
    }
    old
}

#[test]
fn a_replay_of_the_shipped_recording_writes_the_recorded_commands() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("replay");
    rollator(&[
        "replay",
        "--dataset",
        "datasets/corner-dusty",
        // The thesis's law, which the recorded commands are (the shipped default is now the
        // predictive law).
        "--controller",
        "open-loop",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(
        sha256(&out.join("brakes.txt")),
        "b0cca429c2dae24ea60120c8c3fbeb6c5c847c150cbe06f00b85261e730185f8"
    );
}

#[test]
fn a_run_with_the_tag_detector_on_its_thread_is_reproducible() {
    use rollator::config::{ControllerKind, LoadedConfig, LocalizerKind};
    use rollator::runs::closed_loop::{fast_trial_settings, run_closed_loop};
    use rollator::sim::simulator::{Floor, SimSettings};
    use rollator::sim::user::UserProfile;
    let loaded = LoadedConfig::builtin();
    let run = || {
        let mut config = loaded.run.clone();
        config.control.controller = ControllerKind::ClosedLoop;
        config.localizer.kind = LocalizerKind::FastSlam2;
        let mut settings = SimSettings::new(
            "obstacle-course",
            Floor::Clean,
            UserProfile::impaired(),
            3,
            5.0,
        );
        // Colour frames at 10 Hz, so the detector has tags to find.
        fast_trial_settings(&mut settings, &mut config);
        assert!(settings.render_rgb);
        let r = run_closed_loop(
            settings,
            &config,
            &loaded.calibration,
            None,
            &rollator::progress::Silent,
        )
        .unwrap();
        let tags = r.tags.expect("the detector ran");
        (r.track, tags)
    };
    let (a, tags) = run();
    let (b, _) = run();
    assert!(tags.accepted > 0, "no tag was used: {tags:?}");
    assert_eq!(a.len(), b.len());
    for (p, q) in a.iter().zip(&b) {
        assert_eq!(
            (p.estimate, p.command),
            (q.estimate, q.command),
            "at {} s",
            p.t
        );
    }
}

/// Every file under `dir` (relative path and bytes), but the wall-clock files (`*.timing.json`,
/// `*.timing.md`) and the wall-clock fields of the trials files' lines (`*.jsonl`, split off as
/// the JSON files' are): what a run measured about this machine is never the same twice.
fn results_under(dir: &Path) -> Vec<(String, Vec<u8>)> {
    fn walk(root: &Path, dir: &Path, out: &mut Vec<(String, Vec<u8>)>) {
        let mut entries: Vec<_> = std::fs::read_dir(dir)
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .map(|e| e.unwrap().path())
            .collect();
        entries.sort();
        for p in entries {
            if p.is_dir() {
                walk(root, &p, out);
            } else if !p.to_string_lossy().contains(".timing.") {
                let rel = p.strip_prefix(root).unwrap().to_string_lossy().into_owned();
                let bytes = std::fs::read(&p).unwrap();
                let bytes = if rel.ends_with(".jsonl") {
                    let text = String::from_utf8(bytes).unwrap();
                    let results: Vec<String> = text
                        .lines()
                        .map(|l| {
                            let value: serde_json::Value = serde_json::from_str(l).unwrap();
                            rollator::runs::wall_clock::split(value).0.to_string()
                        })
                        .collect();
                    results.join("\n").into_bytes()
                } else {
                    bytes
                };
                out.push((rel, bytes));
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out
}

/// Runs `args` + `first` with `--out A` and `args` + `second` with `--out B`, and asserts both
/// wrote the same files (among them `expect`) with the same bytes.
fn same_bits_twice(args: &[&str], first: &[&str], second: &[&str], expect: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let mut first_args = args.to_vec();
    first_args.extend(first);
    first_args.extend(["--out", a.to_str().unwrap()]);
    rollator(&first_args);
    let mut second_args = args.to_vec();
    second_args.extend(second);
    second_args.extend(["--out", b.to_str().unwrap()]);
    rollator(&second_args);
    let (ra, rb) = (results_under(&a), results_under(&b));
    let names = |r: &[(String, Vec<u8>)]| r.iter().map(|f| f.0.clone()).collect::<Vec<_>>();
    assert_eq!(names(&ra), names(&rb), "{args:?}: different files");
    for want in expect {
        assert!(
            names(&ra).iter().any(|n| n == want),
            "{args:?}: no {want} in {:?}",
            names(&ra)
        );
    }
    for ((name, x), (_, y)) in ra.iter().zip(&rb) {
        assert!(
            x == y,
            "{args:?} with {first:?}, then {second:?}: {name} differs"
        );
    }
}

#[test]
fn simulate_twice_writes_the_same_bits() {
    same_bits_twice(
        &[
            "simulate",
            "--world",
            "obstacle-course",
            "--floor",
            "dusty",
            "--seed",
            "5",
            "--duration",
            "3",
            "--frame-rate",
            "10",
        ],
        &[],
        &[],
        &[
            "encoders.txt",
            "groundtruth.txt",
            "depth.txt",
            "rgb.txt",
            "dataset.toml",
        ],
    );
}

#[test]
fn a_closed_loop_run_twice_writes_the_same_bits() {
    same_bits_twice(
        &[
            "run",
            "--world",
            "obstacle-course",
            "--floor",
            "dusty",
            "--controller",
            "open-loop",
            "--localizer",
            "scan-matching",
            "--seed",
            "5",
            "--duration",
            "6",
            "--frame-rate",
            "10",
            "--depth-decimation",
            "4",
        ],
        &[],
        &[],
        &[
            "brakes.txt",
            "collisions.txt",
            "summary.json",
            "map.png",
            "timeline.png",
        ],
    );
}

#[test]
fn eval_twice_writes_the_same_bits() {
    same_bits_twice(
        &[
            "eval",
            "--dataset",
            "datasets/corner-dusty",
            "--localizer",
            "all",
        ],
        &[],
        &[],
        &[
            "metrics.json",
            "fastslam2.tum",
            "trajectory.png",
            "error.png",
        ],
    );
}

#[test]
fn the_corner_experiment_writes_the_same_bits_on_one_thread_and_two() {
    same_bits_twice(
        &["experiment", "corner", "--trials", "1"],
        &["--threads", "1"],
        &["--threads", "2"],
        &["corner.md", "corner.json"],
    );
}

#[test]
fn the_course_experiment_writes_the_same_bits_on_one_thread_and_two() {
    same_bits_twice(
        &[
            "experiment",
            "course",
            "--trials",
            "3",
            "--modes",
            "open-loop,closed-loop",
        ],
        &["--threads", "1"],
        &["--threads", "2"],
        &["course-thesis.md", "course-thesis.json"],
    );
}

#[test]
fn the_localization_experiment_writes_the_same_bits_on_one_thread_and_two() {
    same_bits_twice(
        &[
            "experiment",
            "localization",
            "--sweep",
            "b",
            "--seeds",
            "2",
            "--duration",
            "8",
            "--localizers",
            "fastslam2,scan-matching",
        ],
        &["--threads", "1"],
        &["--threads", "2"],
        &["localization.md", "localization.json"],
    );
}
