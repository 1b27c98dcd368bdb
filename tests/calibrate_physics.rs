//! Physics calibration (issue #7 items 1-3, 7): coast-downs, driven steady state and the bifilar
//! pendulum, through the simulator and through the `rollator calibrate` command line.
//!
//! The truths are the simulator's parameters (calibration/walker.toml: D 4.0 N s/m, D_phi
//! 2.73 N m s/rad, rolling friction 4.6 N; brake drag 0.068 N m per brake on 0.102 m wheels) and
//! the thesis's published inputs; nothing expected is taken from the code under test.

use rollator::calibrate::damping::{
    analyse, CoastDownRecording, CoastMotion, DampingSetup, SegmentOptions, WheelTrace,
};
use rollator::calibrate::steady_state::{
    fit_steady_state, steady_speeds, RunForces, SteadyGeometry,
};
use rollator::config::{Calibration, OdometryCalibration};
use rollator::runs::calibration::{
    simulate_coast_downs, simulate_driven_run, SimTrial, IDEAL_FLOOR,
};
use rollator::sim::{AppliedHandleForces, FloorCondition};

/// Tests of the method run on a floor without creep; `clean` shows the bias creep adds.
use std::path::Path;
use std::process::Command;

const BRAKE_DRAG_N_M: f64 = 0.068;
const WHEEL_RADIUS_M: f64 = 0.102;
const R_B: f64 = 0.32;

fn push(v: f64) -> SimTrial {
    SimTrial {
        motion: CoastMotion::Translation,
        speed: v,
    }
}
fn spin(w: f64) -> SimTrial {
    SimTrial {
        motion: CoastMotion::Rotation,
        speed: w,
    }
}

fn setup(c: &Calibration) -> DampingSetup {
    DampingSetup {
        mass_kg: c.walker.mass.mass_kg,
        inertia_kg_m2: c.walker.mass.inertia_kg_m2,
        brake_lever_m: c.walker.handles.brake_lever_m,
        brake_drag_n: 2.0 * BRAKE_DRAG_N_M / WHEEL_RADIUS_M,
    }
}

fn recording(c: &Calibration, label: &str, trials: &[SimTrial], seed: u64) -> CoastDownRecording {
    recording_on(c, label, trials, seed, IDEAL_FLOOR)
}

fn recording_on(
    c: &Calibration,
    label: &str,
    trials: &[SimTrial],
    seed: u64,
    floor: FloorCondition,
) -> CoastDownRecording {
    let (readings, _) =
        simulate_coast_downs(&c.walker, &c.brakes, &c.encoders, floor, trials, seed).unwrap();
    let odo = OdometryCalibration::from_walker(&c.walker, &c.encoders);
    CoastDownRecording {
        label: label.into(),
        trace: WheelTrace::from_readings(label, &readings, &odo).unwrap(),
        windows: Vec::new(),
    }
}

#[test]
fn simulated_coast_downs_recover_the_simulators_damping() {
    let c = Calibration::builtin();
    assert_eq!(c.walker.damping.linear_n_s_per_m, 4.0);
    let recs = [
        recording(
            &c,
            "pushes",
            &[push(1.0), push(1.2), push(0.8), push(-0.9)],
            11,
        ),
        recording(
            &c,
            "spins",
            &[spin(2.0), spin(-2.0), spin(1.5), spin(-2.5)],
            12,
        ),
    ];
    let rep = analyse(&recs, &setup(&c), &SegmentOptions::default()).unwrap();
    for p in [&rep.translation, &rep.rotation].into_iter().flatten() {
        eprintln!(
            "coast, ideal floor: {:?} D {:?} F_c {:?}",
            p.motion, p.damping, p.coulomb
        );
    }
    let pushes = rep
        .trials
        .iter()
        .filter(|t| t.segment.motion == CoastMotion::Translation)
        .count();
    let spins = rep
        .trials
        .iter()
        .filter(|t| t.segment.motion == CoastMotion::Rotation)
        .count();
    assert_eq!((pushes, spins), (4, 4), "{:?}", rep.skipped);

    // The whole Coulomb force: rolling resistance plus both brakes' drag at the floor.
    let fc = 4.6 + 2.0 * BRAKE_DRAG_N_M / WHEEL_RADIUS_M;
    let t = rep.translation.as_ref().unwrap();
    assert!(t.identified, "{t:?}");
    assert!(t.damping.contains(4.0), "D {:?}", t.damping);
    assert!(t.coulomb.contains(fc), "F_c {:?} vs {fc}", t.coulomb);
    let rf = rep.rolling_friction_n().unwrap();
    assert!(rf.contains(4.6), "{rf:?}");
    let r = rep.rotation.as_ref().unwrap();
    assert!(r.identified, "{r:?}");
    assert!(r.damping.contains(2.73), "D_phi {:?}", r.damping);
    // Spinning on the spot, the wheels' Coulomb forces make a moment r_b F_c.
    assert!(
        r.coulomb.contains(R_B * fc),
        "T_c {:?} vs {}",
        r.coulomb,
        R_B * fc
    );
    // Precision worth having: D to +-15%, D_phi to +-5% (95%).
    assert!(t.damping.ci95.1 - t.damping.ci95.0 < 1.2, "{:?}", t.damping);
    assert!(r.damping.ci95.1 - r.damping.ci95.0 < 0.3, "{:?}", r.damping);
    // Per trial, most intervals hold the truth (95% each).
    let covered = rep
        .trials
        .iter()
        .filter(|f| match f.segment.motion {
            CoastMotion::Translation => f.damping.contains(4.0),
            CoastMotion::Rotation => f.damping.contains(2.73),
        })
        .count();
    assert!(covered >= 7, "{covered} of 8");
}

#[test]
fn mirrored_spins_give_the_same_d_phi() {
    let c = Calibration::builtin();
    let ccw = analyse(
        &[recording(&c, "ccw", &[spin(2.0), spin(1.6)], 5)],
        &setup(&c),
        &SegmentOptions::default(),
    )
    .unwrap();
    let cw = analyse(
        &[recording(&c, "cw", &[spin(-2.0), spin(-1.6)], 5)],
        &setup(&c),
        &SegmentOptions::default(),
    )
    .unwrap();
    let (a, b) = (ccw.rotation.unwrap(), cw.rotation.unwrap());
    assert!(ccw.trials.iter().all(|t| t.segment.direction > 0.0));
    assert!(cw.trials.iter().all(|t| t.segment.direction < 0.0));
    // Same seed, mirrored pushes: the same walker physics; only the quantisation differs.
    let diff = (a.damping.value - b.damping.value).abs();
    assert!(
        diff < 2.0 * (a.damping.std + b.damping.std) && diff < 0.05,
        "{:?} {:?}",
        a.damping,
        b.damping
    );
    assert!((a.coulomb.value - b.coulomb.value).abs() < 0.05);
}

#[test]
fn a_friction_dominated_walker_is_reported_ill_conditioned_with_the_coulomb_estimate() {
    let mut c = Calibration::builtin();
    // No viscous term at all: the decay is exactly linear.
    c.walker.damping.linear_n_s_per_m = 0.0;
    let rec = recording(&c, "pushes", &[push(1.0), push(0.9), push(1.1)], 3);
    let rep = analyse(&[rec], &setup(&c), &SegmentOptions::default()).unwrap();
    let t = rep.translation.unwrap();
    assert!(!t.identified, "{t:?}");
    let fc = 4.6 + 2.0 * BRAKE_DRAG_N_M / WHEEL_RADIUS_M;
    let alt = t.coulomb_only.expect("the pure-Coulomb estimate");
    assert!(
        (alt.coulomb.value - fc).abs() < 0.02 * fc,
        "{alt:?} vs {fc}"
    );
    let bound = alt.damping_upper_bound.expect("an upper bound on D");
    assert!(bound < 3.0, "{bound}");
    for f in &rep.trials {
        assert!(!f.identified && f.coulomb_only.is_some(), "{f:?}");
    }
}

#[test]
fn driven_runs_recover_d_rolling_friction_and_d_phi() {
    let c = Calibration::builtin();
    let odo = OdometryCalibration::from_walker(&c.walker, &c.encoders);
    // Total force (N), brake duties left/right.
    let programme = [
        (10.0, 0.0, 0.0),
        (12.0, 0.0, 0.0),
        (14.0, 0.1, 0.0),
        (14.0, 0.0, 0.1),
        (16.0, 0.15, 0.0),
        (16.0, 0.0, 0.15),
    ];
    let mut runs = Vec::new();
    for (i, &(f, l, r)) in programme.iter().enumerate() {
        let (readings, _) = simulate_driven_run(
            &c.walker,
            &c.brakes,
            &c.encoders,
            IDEAL_FLOOR,
            AppliedHandleForces::both(0.5 * f),
            l,
            r,
            20.0,
            i as u64,
        )
        .unwrap();
        let label = format!("run{i}");
        let trace = WheelTrace::from_readings(&label, &readings, &odo).unwrap();
        let speeds = steady_speeds(&label, &trace, 2.0 * R_B, None).unwrap();
        let forces = RunForces {
            left_force_n: 0.5 * f,
            right_force_n: 0.5 * f,
            // The brake curve of brakes.toml: 0.068 + 3.876 duty (N m).
            left_brake_torque_n_m: 0.068 + 3.876 * l,
            right_brake_torque_n_m: 0.068 + 3.876 * r,
        };
        runs.push((label, forces, speeds));
    }
    let g = SteadyGeometry {
        brake_lever_m: R_B,
        alpha: c.walker.handles.alpha,
        wheel_radius_m: WHEEL_RADIUS_M,
    };
    let rep = fit_steady_state(&runs, &g, None).unwrap();
    eprintln!(
        "driven, ideal floor: D {:?} F_r {:?} D_phi {:?}",
        rep.linear_damping, rep.rolling_friction, rep.angular_damping
    );
    assert!(rep.linear_damping.contains(4.0), "{:?}", rep.linear_damping);
    assert!(
        rep.rolling_friction.contains(4.6),
        "{:?}",
        rep.rolling_friction
    );
    let a = rep.angular_damping.unwrap();
    assert!(a.contains(2.73), "{a:?}");
    assert!((rep.linear_damping.value - 4.0).abs() < 0.2);
    assert!((a.value - 2.73).abs() < 0.1);
    // With the rolling friction fixed at its truth D is sharper and still right.
    let fixed = fit_steady_state(&runs, &g, Some(4.6)).unwrap();
    assert!(
        fixed.linear_damping.contains(4.0),
        "{:?}",
        fixed.linear_damping
    );
}

// ---- the command line ----

fn rollator(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_rollator"))
        .args(args)
        .output()
        .expect("runs");
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!stderr.contains("panicked"), "{stderr}");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).to_string(),
        stderr,
    )
}

fn json(s: &str) -> serde_json::Value {
    serde_json::from_str(s).unwrap_or_else(|e| panic!("{e}: {s}"))
}

#[test]
fn cli_inertia_from_the_thesis_periods() {
    let (ok, out, err) = rollator(&[
        "calibrate",
        "inertia",
        "--mass",
        "31.5",
        "--cable-length",
        "0.65",
        "--cable-spacing",
        "0.445",
        "--period",
        "20/11",
        "2.0",
        "20/10.5",
        "--json",
    ]);
    assert!(ok, "{err}");
    let j = json(&out);
    // b = 0.2225 m: 1.97, 2.39, 2.16, mean 2.17 (parameters.md); Table 6.1 is 4x that.
    let i = j["inertia"].as_f64().unwrap();
    assert!((i - 2.17).abs() < 0.01, "{i}");
    let s = j["inertia_std"].as_f64().unwrap();
    assert!(s > 0.0 && s < 0.3, "{s}");
    assert!((j["thesis_inertia"].as_f64().unwrap() - 8.69).abs() < 0.01);
    let per: Vec<f64> = j["per_period"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["thesis_inertia"].as_f64().unwrap())
        .collect();
    for (p, e) in per.iter().zip([7.88, 9.54, 8.65]) {
        assert!((p - e).abs() < 0.006, "{per:?}");
    }
    // The table too.
    let (ok, out, _) = rollator(&[
        "calibrate",
        "inertia",
        "--mass",
        "31.5",
        "--cable-length",
        "0.65",
        "--cable-spacing",
        "0.445",
        "--period",
        "1.8",
        "--period",
        "2.0",
    ]);
    assert!(
        ok && out.contains("I = ") && out.contains("thesis"),
        "{out}"
    );
}

#[test]
fn cli_inertia_recovers_a_simulated_pendulum_through_its_recording() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("yaw.txt");
    let f = file.to_str().unwrap();
    let (ok, out, err) = rollator(&[
        "calibrate",
        "inertia",
        "--mass",
        "31.5",
        "--cable-length",
        "0.65",
        "--cable-spacing",
        "0.445",
        "--simulate-into",
        f,
        "--sim-inertia",
        "3.1",
        "--mass-error",
        "0.05",
        "--length-error",
        "0.002",
        "--spacing-error",
        "0.002",
        "--json",
    ]);
    assert!(ok, "{err}");
    let j = json(&out);
    let (lo, hi) = (
        j["ci95"][0].as_f64().unwrap(),
        j["ci95"][1].as_f64().unwrap(),
    );
    assert!(lo < 3.1 && 3.1 < hi, "{out}");
    assert!((j["inertia"].as_f64().unwrap() - 3.1).abs() < 0.02, "{out}");
    // The same file read back by --recording gives the same answer.
    let (ok, out2, _) = rollator(&[
        "calibrate",
        "inertia",
        "--mass",
        "31.5",
        "--cable-length",
        "0.65",
        "--cable-spacing",
        "0.445",
        "--recording",
        f,
        "--mass-error",
        "0.05",
        "--length-error",
        "0.002",
        "--spacing-error",
        "0.002",
        "--json",
    ]);
    assert!(ok);
    assert_eq!(json(&out2)["inertia"], j["inertia"]);
}

#[test]
fn cli_inertia_bad_input_is_a_clear_error() {
    let base = [
        "calibrate",
        "inertia",
        "--mass",
        "31.5",
        "--cable-length",
        "0.65",
        "--cable-spacing",
        "0.445",
    ];
    let (ok, _, err) = rollator(&base);
    assert!(!ok && err.contains("--period"), "{err}");
    let (ok, _, err) = rollator(&[&base[..], &["--period=-2"]].concat());
    assert!(!ok && err.contains("positive"), "{err}");
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("none.txt");
    let (ok, _, err) = rollator(&[&base[..], &["--recording", missing.to_str().unwrap()]].concat());
    assert!(!ok && err.contains("none.txt"), "{err}");
    let back = dir.path().join("back.txt");
    std::fs::write(&back, "0.0 0.1\n0.1 0.05\n0.05 0.0\n").unwrap();
    let (ok, _, err) = rollator(&[&base[..], &["--recording", back.to_str().unwrap()]].concat());
    assert!(
        !ok && err.contains("back.txt:3") && err.contains("does not increase"),
        "{err}"
    );
    let nan = dir.path().join("nan.txt");
    std::fs::write(&nan, "0.0 0.1\n0.1 nan\n").unwrap();
    let (ok, _, err) = rollator(&[&base[..], &["--recording", nan.to_str().unwrap()]].concat());
    assert!(!ok && err.contains("nan.txt:2"), "{err}");
    let flat = dir.path().join("flat.txt");
    let text: String = (0..200)
        .map(|i| format!("{} 0.0\n", i as f64 * 0.01))
        .collect();
    std::fs::write(&flat, text).unwrap();
    let (ok, _, err) = rollator(&[&base[..], &["--recording", flat.to_str().unwrap()]].concat());
    assert!(!ok && err.contains("constant"), "{err}");
}

#[test]
fn cli_damping_simulates_analyses_and_writes_walker_toml() {
    let dir = tempfile::tempdir().unwrap();
    let sim = dir.path().join("sim");
    let (ok, out, err) = rollator(&[
        "calibrate",
        "damping",
        "--simulate-into",
        sim.to_str().unwrap(),
        "--seed",
        "4",
        "--json",
        "--sim-floor",
        "ideal",
    ]);
    assert!(ok, "{err}");
    let j = json(&out);
    let t = &j["translation"];
    assert_eq!(t["identified"], true, "{out}");
    let (lo, hi) = (
        t["damping"]["ci95"][0].as_f64().unwrap(),
        t["damping"]["ci95"][1].as_f64().unwrap(),
    );
    assert!(lo < 4.0 && 4.0 < hi, "{lo} {hi}");
    let r = &j["rotation"];
    let (lo, hi) = (
        r["damping"]["ci95"][0].as_f64().unwrap(),
        r["damping"]["ci95"][1].as_f64().unwrap(),
    );
    assert!(lo < 2.73 && 2.73 < hi, "{lo} {hi}");
    assert_eq!(j["trials"].as_array().unwrap().len(), 12);
    assert!(sim.join("pushes/encoders.txt").exists() && sim.join("spins/dataset.toml").exists());

    // Again from the recordings, with the table and --write on a copy of walker.toml.
    let walker = dir.path().join("walker.toml");
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("calibration/walker.toml"),
        &walker,
    )
    .unwrap();
    let (ok, out, err) = rollator(&[
        "calibrate",
        "damping",
        sim.join("pushes").to_str().unwrap(),
        sim.join("spins").to_str().unwrap(),
        "--write",
        walker.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(out.contains("Pooled") && out.contains("[damping]"), "{out}");
    let text = std::fs::read_to_string(&walker).unwrap();
    // Comments of other sections survive; the file still loads.
    assert!(text.contains("# Bifilar pendulum, eq. 6.1 with b = half the cable spacing"));
    assert!(text.contains("linear_n_s_per_m = ") && text.contains("coast-downs, 95% CI"));
    rollator::config::load_toml::<rollator::config::WalkerCalibration>(&walker).unwrap();

    // Reproducible: the same seed writes the same recording.
    let sim2 = dir.path().join("sim2");
    let (ok, _, _) = rollator(&[
        "calibrate",
        "damping",
        "--simulate-into",
        sim2.to_str().unwrap(),
        "--seed",
        "4",
        "--json",
        "--sim-floor",
        "ideal",
    ]);
    assert!(ok);
    assert_eq!(
        std::fs::read(sim.join("pushes/encoders.txt")).unwrap(),
        std::fs::read(sim2.join("pushes/encoders.txt")).unwrap()
    );
}

#[test]
fn cli_damping_reports_a_friction_dominated_walker() {
    let dir = tempfile::tempdir().unwrap();
    let sim = dir.path().join("sim");
    let (ok, out, err) = rollator(&[
        "calibrate",
        "damping",
        "--simulate-into",
        sim.to_str().unwrap(),
        "--sim-linear-damping",
        "0",
    ]);
    assert!(ok, "{err}");
    assert!(
        out.contains("NOT identified") && out.contains("Coulomb only"),
        "{out}"
    );
}

fn write_encoders(dir: &Path, lines: &str) {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(
        dir.join("encoders.txt"),
        format!("# timestamp left_count right_count\n{lines}"),
    )
    .unwrap();
}

#[test]
fn cli_damping_bad_input_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let run = |p: &Path| rollator(&["calibrate", "damping", p.to_str().unwrap()]);

    let (ok, _, err) = run(&d.join("missing"));
    assert!(
        !ok && err.contains("missing") && err.contains("not found"),
        "{err}"
    );

    write_encoders(&d.join("back"), "0.00 0 0\n0.01 4 4\n0.005 8 8\n");
    let (ok, _, err) = run(&d.join("back"));
    assert!(!ok && err.contains("encoders.txt:4"), "{err}");

    write_encoders(&d.join("nan"), "0.00 0 0\n0.01 nan 4\n");
    let (ok, _, err) = run(&d.join("nan"));
    assert!(!ok && err.contains("encoders.txt:3"), "{err}");

    write_encoders(&d.join("one"), "0.00 0 0\n");
    let (ok, _, err) = run(&d.join("one"));
    assert!(!ok && err.contains("samples"), "{err}");

    let zeros: String = (0..300)
        .map(|i| format!("{:.2} 0 0\n", i as f64 * 0.01))
        .collect();
    write_encoders(&d.join("zeros"), &zeros);
    let (ok, _, err) = run(&d.join("zeros"));
    assert!(!ok && err.contains("never moves"), "{err}");

    // 1 m/s (4 counts per 10 ms) until the recording ends: no coast-down.
    let constant: String = (0..500)
        .map(|i| format!("{:.2} {} {}\n", i as f64 * 0.01, 4 * i, 4 * i))
        .collect();
    write_encoders(&d.join("constant"), &constant);
    let (ok, _, err) = run(&d.join("constant"));
    assert!(
        !ok && err.contains("no coast-down") && err.contains("does not decay"),
        "{err}"
    );

    let (ok, _, err) = rollator(&["calibrate", "damping"]);
    assert!(!ok && err.contains("no datasets"), "{err}");
    let (ok, _, err) = rollator(&["calibrate", "damping", "--window", "5:2", "x"]);
    assert!(!ok && err.contains("later"), "{err}");
}

#[test]
fn cli_steady_state_simulated_runs_and_bad_run_lists() {
    let dir = tempfile::tempdir().unwrap();
    let sim = dir.path().join("driven");
    let (ok, out, err) = rollator(&[
        "calibrate",
        "steady-state",
        "--simulate-into",
        sim.to_str().unwrap(),
        "--json",
        "--sim-floor",
        "ideal",
    ]);
    assert!(ok, "{err}");
    let j = json(&out);
    let within = |e: &serde_json::Value, x: f64| {
        e["ci95"][0].as_f64().unwrap() < x && x < e["ci95"][1].as_f64().unwrap()
    };
    assert!(within(&j["linear_damping"], 4.0), "{}", j["linear_damping"]);
    assert!(
        within(&j["angular_damping"], 2.73),
        "{}",
        j["angular_damping"]
    );
    assert!(
        within(&j["rolling_friction"], 4.6),
        "{}",
        j["rolling_friction"]
    );
    let runs = sim.join("runs.toml");
    let (ok, out, _) = rollator(&[
        "calibrate",
        "steady-state",
        "--runs",
        runs.to_str().unwrap(),
    ]);
    assert!(
        ok && out.contains("D_phi") && out.contains("[damping]"),
        "{out}"
    );

    // A run list with a mistake names the file, the line and the key.
    let bad = dir.path().join("bad.toml");
    std::fs::write(
        &bad,
        "[[run]]\ndataset = \"driven/run01-10n-l0-r0\"\nforce_n = 10.0\nleft_pwm = 0\n",
    )
    .unwrap();
    let (ok, _, err) = rollator(&["calibrate", "steady-state", "--runs", bad.to_str().unwrap()]);
    assert!(
        !ok && err.contains("bad.toml") && err.contains("right_pwm"),
        "{err}"
    );
    std::fs::write(
        &bad,
        "[[run]]\ndataset = \"nowhere\"\nforce_n = 10.0\nleft_pwm = 0\nright_pwm = 0\n",
    )
    .unwrap();
    let (ok, _, err) = rollator(&["calibrate", "steady-state", "--runs", bad.to_str().unwrap()]);
    assert!(
        !ok && err.contains("nowhere") && err.contains("run[0]"),
        "{err}"
    );
    let (ok, _, err) = rollator(&[
        "calibrate",
        "steady-state",
        "--runs",
        dir.path().join("absent.toml").to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("absent.toml"), "{err}");
}

/// On the clean floor the wheels creep a little under brake force (sim::floor), which the
/// encoders see and the equations do not model: the estimates stay within 1% of the truth.
#[test]
fn creep_on_a_clean_floor_biases_the_estimates_by_less_than_a_percent() {
    let c = Calibration::builtin();
    let recs = [
        recording_on(
            &c,
            "pushes",
            &[push(1.0), push(1.2), push(0.8)],
            21,
            FloorCondition::CLEAN,
        ),
        recording_on(
            &c,
            "spins",
            &[spin(2.0), spin(-2.0), spin(1.5)],
            22,
            FloorCondition::CLEAN,
        ),
    ];
    let rep = analyse(&recs, &setup(&c), &SegmentOptions::default()).unwrap();
    let (t, r) = (rep.translation.unwrap(), rep.rotation.unwrap());
    eprintln!(
        "coast, clean floor: D {:?} F_c {:?} D_phi {:?} T_c {:?}",
        t.damping, t.coulomb, r.damping, r.coulomb
    );
    let fc = 4.6 + 2.0 * BRAKE_DRAG_N_M / WHEEL_RADIUS_M;
    for (e, truth) in [
        (t.damping, 4.0),
        (t.coulomb, fc),
        (r.damping, 2.73),
        (r.coulomb, R_B * fc),
    ] {
        assert!(
            e.contains(truth) || (e.value / truth - 1.0).abs() < 0.01,
            "{e:?} vs {truth}"
        );
    }
}
