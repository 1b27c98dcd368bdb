//! The braking pipeline closed around the simulator, and replayed over its own recording.

mod common;

use common::{ok, rollator};
use rollator::config::{ControllerKind, LoadedConfig};
use rollator::runs::closed_loop::run_closed_loop;
use rollator::sim::simulator::{Floor, SimSettings};
use rollator::sim::user::UserProfile;

fn corner_run(
    controller: ControllerKind,
    seed: u64,
) -> rollator::runs::closed_loop::ClosedLoopSummary {
    let loaded = LoadedConfig::builtin();
    let mut config = loaded.run.clone();
    config.control.controller = controller;
    let mut settings = SimSettings::new(
        "corner-push",
        Floor::Clean,
        UserProfile::tester(),
        seed,
        15.0,
    );
    settings.render_rgb = false;
    let bar = rollator::progress::Silent;
    run_closed_loop(settings, &config, &loaded.calibration, None, &bar)
        .unwrap()
        .summary
}

#[test]
fn open_loop_braking_keeps_the_user_off_the_wall_the_manual_walk_hits() {
    // The experimenter pushes for the corner and turns late: unbraked, the walker meets the wall.
    let manual = corner_run(ControllerKind::None, 1);
    assert!(manual.collisions_front >= 1, "{manual:?}");
    assert_eq!(manual.braking_steps, 0);
    // The same person and seed with open-loop braking: turned in time, no contact, route done.
    let open = corner_run(ControllerKind::OpenLoop, 1);
    assert_eq!((open.collisions(), open.contacts), (0, 0), "{open:?}");
    assert!(open.route_completed, "{open:?}");
    assert!(open.braking_steps > 10, "{open:?}");
    // Nothing went wrong on the way: no fail-safe release after the first, motionless frame.
    assert!(open.faults.total() <= 1, "{:?}", open.faults);
}

#[test]
fn a_replay_of_a_recorded_run_sends_the_commands_the_run_sent() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let run_s = run.to_str().unwrap();
    let out = ok(&rollator(&[
        "run",
        "--world",
        "corner-push",
        "--user",
        "tester",
        "--controller",
        "closed-loop",
        "--seed",
        "1",
        "--duration",
        "7",
        "--frame-rate",
        "15",
        "--out",
        run_s,
    ]));
    assert!(out.contains("closed-loop braking"), "{out}");
    for f in [
        "dataset.toml",
        "brakes.txt",
        "encoders.txt",
        "depth.txt",
        "collisions.txt",
        "summary.json",
        "map.png",
        "map-braking.png",
        "path.png",
        "timeline.png",
    ] {
        assert!(run.join(f).is_file(), "{f} missing");
    }
    let recorded = std::fs::read_to_string(run.join("brakes.txt")).unwrap();
    let braked = recorded
        .lines()
        .filter(|l| !l.starts_with('#'))
        .filter(|l| l.split_whitespace().skip(1).any(|v| v != "0"))
        .count();
    assert!(braked > 5, "the run should have braked: {recorded}");
    // The recording passes the dataset checks.
    ok(&rollator(&["dataset", "check", run_s]));
    let replayed = dir.path().join("replay");
    let out = ok(&rollator(&[
        "replay",
        "--dataset",
        run_s,
        "--controller",
        "closed-loop",
        "--out",
        replayed.to_str().unwrap(),
    ]));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(replayed.join("summary.json")).unwrap())
            .unwrap();
    let compared = summary["recorded_compared"].as_u64().unwrap();
    assert!(compared >= 100, "{out}");
    assert_eq!(summary["recorded_differing"].as_u64(), Some(0), "{out}");
    for f in ["brakes.txt", "map.png", "timeline.png"] {
        assert!(replayed.join(f).is_file(), "{f} missing");
    }
    // A different controller over the same recording sends different commands.
    let other = dir.path().join("replay-none");
    ok(&rollator(&[
        "replay",
        "--dataset",
        run_s,
        "--controller",
        "none",
        "--out",
        other.to_str().unwrap(),
    ]));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(other.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(s["braking_frames"].as_u64(), Some(0));
    assert!(s["recorded_differing"].as_u64().unwrap() > 5);
}

#[test]
fn run_and_replay_report_bad_arguments_clearly() {
    let out = rollator(&["run", "--localizer", "magic", "--out", "/tmp/never"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("unknown localizer `magic`") && err.contains("dead-reckoning"),
        "{err}"
    );
    // A recording without depth frames cannot be replayed through a depth pipeline.
    let dir = tempfile::tempdir().unwrap();
    let out = rollator(&[
        "replay",
        "--dataset",
        "datasets/kinematic-loop",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("kinematic-loop/depth.txt: lists no depth frames"),
        "{err}"
    );
}

/// The README's main command: three walks of the obstacle course, summaries and pictures.
#[test]
fn demo_walks_the_course_three_ways_and_draws_them() {
    let dir = tempfile::tempdir().unwrap();
    let out = ok(&rollator(&[
        "demo",
        "--duration",
        "20",
        "--out",
        dir.path().to_str().unwrap(),
    ]));
    for c in ["none", "open-loop", "predictive"] {
        assert!(
            out.contains(&format!("{c} braking, impaired user on obstacle-course")),
            "{out}"
        );
        let s: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join(c).join("summary.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(s["controller"].as_str(), Some(c));
        assert!(s["steps"].as_u64().unwrap() > 500, "{s}");
        assert!(dir.path().join(c).join("map.png").is_file());
    }
    assert!(dir.path().join("paths.png").is_file());
    assert!(
        out.contains("against manual: open loop ") && out.contains(", predictive "),
        "the reduction is printed: {out}"
    );
}

/// The experiments' commands run end to end (one trial per value or mode here; the documented
/// runs use the thesis's counts and more).
#[test]
fn experiment_commands_write_their_tables_and_pictures() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let out = ok(&rollator(&[
        "experiment",
        "corner",
        "--trials",
        "1",
        "--out",
        d,
    ]));
    assert!(out.contains("| closed-loop-D_phi |"), "{out}");
    for sweep in [
        "manual",
        "closed-loop-D",
        "closed-loop-D_phi",
        "closed-loop-d_max",
        "open-loop-d_max",
    ] {
        assert!(
            dir.path().join(format!("corner-{sweep}.png")).is_file(),
            "{sweep}"
        );
    }
    let out = ok(&rollator(&[
        "experiment",
        "course",
        "--trials",
        "1",
        "--label",
        "smoke",
        "--out",
        d,
    ]));
    let table = std::fs::read_to_string(dir.path().join("course-smoke.md")).unwrap();
    assert_eq!(
        table
            .lines()
            .filter(|l| l.starts_with("| ") && !l.starts_with("| mode"))
            .count(),
        7,
        "{table}"
    );
    assert!(out.contains("thesis's unsigned R"), "{out}");
    assert!(table.contains("| predictive |"), "{table}");
    let rows: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("course-smoke.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(rows.as_array().unwrap().len(), 7);
    assert!(dir.path().join("course-smoke-manual.png").is_file());
    let out = rollator(&["experiment", "course", "--trials", "x", "--out", d]);
    assert!(!out.status.success());
}

/// The predictive law on the obstacle course against the manual baseline: the course's three
/// simulated impaired users, a dozen seeds, the same walks with and without the law (a paired
/// design, as `experiment course`). It must have fewer collision events than manual and never
/// trap a user: every walk reaches the end, and no stretch of 15 s stays within 0.5 m.
#[test]
fn the_predictive_law_has_fewer_collisions_than_manual_and_no_stuck_walks() {
    use rollator::experiment::{course, run_trials, Trial, TrialResult};
    let loaded = LoadedConfig::builtin();
    let users = course::users();
    let trials_of = |controller: ControllerKind| -> Vec<Trial> {
        (0..12)
            .map(|i| {
                let mut config = loaded.run.clone();
                config.control.controller = controller;
                Trial {
                    world: "obstacle-course".into(),
                    user: users[i % 3].clone(),
                    floor: Floor::Clean,
                    seed: 1 + i as u64,
                    duration_s: 150.0,
                    config,
                }
            })
            .collect()
    };
    let mut all = trials_of(ControllerKind::None);
    all.extend(trials_of(ControllerKind::Predictive));
    let results: Vec<TrialResult> =
        run_trials(&all, &loaded.calibration, 0, &rollator::progress::Silent)
            .into_iter()
            .map(|r| r.unwrap())
            .collect();
    let (manual, predictive) = results.split_at(12);
    let events = |rs: &[TrialResult]| rs.iter().map(|r| r.summary.collisions()).sum::<usize>();
    let (m, p) = (events(manual), events(predictive));
    let braked: u64 = predictive.iter().map(|r| r.summary.braking_steps).sum();
    eprintln!(
        "12 trials: manual {m} collision events, predictive {p}; predictive braked {braked} steps; \
         durations manual {:?} predictive {:?}",
        manual
            .iter()
            .map(|r| r.summary.duration_s.round())
            .collect::<Vec<_>>(),
        predictive
            .iter()
            .map(|r| r.summary.duration_s.round())
            .collect::<Vec<_>>()
    );
    assert!(braked > 0, "the law never braked");
    assert!(p < m, "predictive {p} collision events, manual {m}");
    for r in predictive {
        let s = &r.summary;
        assert!(s.route_completed, "seed {} did not finish: {s:?}", s.seed);
        // No long stall: from every point of the walk the walker is 0.5 m away within 15 s.
        for (i, &(t0, x0, y0)) in r.path.iter().enumerate() {
            let end = r.path.last().unwrap().0;
            if t0 + 15.0 > end {
                break;
            }
            let moved = r.path[i..]
                .iter()
                .take_while(|p| p.0 <= t0 + 15.0)
                .any(|p| (p.1 - x0).hypot(p.2 - y0) > 0.5);
            assert!(moved, "seed {}: stalled 15 s from t = {t0:.1} s", s.seed);
        }
    }
}

/// The predictive law's footprint holds every part of the simulated walker (plan view): what
/// the simulator can bump, the prediction sees.
#[test]
fn the_predictive_footprint_covers_every_simulated_body_part() {
    use nalgebra::Vector2;
    use rollator::control::predictive::Footprint;
    let cal = rollator::config::Calibration::builtin();
    let fp = Footprint::from_walker(&cal.walker);
    let parts = rollator::sim::contact::body_parts(&cal.walker, &cal.kinect);
    assert!(parts.len() >= 5);
    for p in parts {
        for (sx, sy) in [(-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)] {
            let corner = p.centre + Vector2::new(sx * p.half_length, sy * p.half_width);
            assert!(
                fp.clearance(corner) <= 1e-9,
                "{:?} corner {corner:?}",
                p.part
            );
        }
    }
    // The rear wheels are what the frame alone misses.
    let frame = Footprint::frame_only(&cal.walker);
    let wheel_face = Vector2::new(0.0, 0.5 * cal.walker.frame.width_m + 0.06);
    assert!(frame.clearance(wheel_face) > 0.05 && fp.clearance(wheel_face) < 0.0);
}
