//! `rollator demo`, `simulate` and `world` through the binary.

mod common;
use common::{ok, rollator, root};

/// `reproduce` simulates the shipped recording again, exactly, and evaluates it.
#[test]
fn reproduce_gives_the_shipped_recording_again() {
    let dir = tempfile::tempdir().unwrap();
    let out = ok(&rollator(&[
        "reproduce",
        "--out",
        dir.path().to_str().unwrap(),
    ]));
    assert!(out.contains("identical, every file"), "{out}");
    assert!(out.contains("dead-reckoning"), "{out}");
    for f in [
        "recording/path.png",
        "eval/trajectory.png",
        "eval/metrics.json",
        "recording/depth.txt",
    ] {
        assert!(dir.path().join(f).is_file(), "{f} missing");
    }
    // The shipped recording stays within its size budget.
    let mut total = 0;
    let mut stack = vec![root().join("datasets")];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(d).unwrap() {
            let e = e.unwrap();
            if e.path().is_dir() {
                if e.file_name() != "eval" {
                    stack.push(e.path());
                }
            } else {
                total += e.metadata().unwrap().len();
            }
        }
    }
    assert!(total < 25_000_000, "datasets/ holds {total} bytes");
}

/// A shipped recording that no longer matches what the simulator makes fails `reproduce`, and
/// the failure names the files: here one depth image and the accelerometer log, spoiled in a copy.
#[test]
fn reproduce_fails_and_names_the_files_when_the_recording_differs() {
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("corner-dusty");
    copy_tree(&root().join("datasets/corner-dusty"), &copy);
    let depth_list = std::fs::read_to_string(copy.join("depth.txt")).unwrap();
    let image = depth_list
        .lines()
        .find(|l| !l.starts_with('#'))
        .and_then(|l| l.split_whitespace().nth(1))
        .expect("a depth image")
        .to_string();
    let mut bytes = std::fs::read(copy.join(&image)).unwrap();
    let last = bytes.len() - 20;
    bytes[last] ^= 0x01;
    std::fs::write(copy.join(&image), bytes).unwrap();
    let mut accel = std::fs::read_to_string(copy.join("accelerometer.txt")).unwrap();
    accel.push_str("99.0 0 -9.81 0\n");
    std::fs::write(copy.join("accelerometer.txt"), accel).unwrap();
    let out = rollator(&[
        "reproduce",
        "--dataset",
        copy.to_str().unwrap(),
        "--out",
        dir.path().join("out").to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stdout}");
    assert!(stdout.contains("DIFFERENT in 2 files"), "{stdout}");
    for f in [image.as_str(), "accelerometer.txt"] {
        assert!(stdout.contains(f), "{f} not named: {stdout}");
    }
    assert!(stderr.contains("2 files differ"), "{stderr}");
}

fn copy_tree(from: &std::path::Path, to: &std::path::Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.path().is_dir() {
            copy_tree(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

#[test]
fn simulate_reproduces_a_run_from_its_settings_and_reports_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    let b = dir.path().join("b");
    let a_s = a.to_str().unwrap();
    let out = ok(&rollator(&[
        "simulate",
        "--world",
        "hallway",
        "--user",
        "blind",
        "--floor",
        "dusty",
        "--seed",
        "3",
        "--duration",
        "1.0",
        "--frame-rate",
        "2",
        "--out",
        a_s,
    ]));
    assert!(out.contains("collisions:"), "{out}");
    let settings = a.join("dataset.toml");
    ok(&rollator(&[
        "simulate",
        "--settings",
        settings.to_str().unwrap(),
        "--out",
        b.to_str().unwrap(),
    ]));
    for f in [
        "encoders.txt",
        "groundtruth.txt",
        "depth.txt",
        "accelerometer.txt",
    ] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f}"
        );
    }
    // Unknown user, unknown world, a bad user file: clear errors.
    let e = rollator(&[
        "simulate",
        "--user",
        "drunk",
        "--out",
        dir.path().join("c").to_str().unwrap(),
    ]);
    assert!(!e.status.success());
    assert!(String::from_utf8_lossy(&e.stderr).contains("unknown user `drunk`"));
    let e = rollator(&[
        "simulate",
        "--world",
        "moon",
        "--out",
        dir.path().join("c").to_str().unwrap(),
    ]);
    assert!(!e.status.success());
    assert!(
        String::from_utf8_lossy(&e.stderr).contains("moon"),
        "{}",
        String::from_utf8_lossy(&e.stderr)
    );
    let user = dir.path().join("user.toml");
    std::fs::write(&user, "name = \"x\"\npreferred_speed_m_per_s = 9.0\n").unwrap();
    let e = rollator(&[
        "simulate",
        "--user",
        user.to_str().unwrap(),
        "--out",
        dir.path().join("c").to_str().unwrap(),
    ]);
    assert!(!e.status.success());
    let msg = String::from_utf8_lossy(&e.stderr);
    assert!(
        msg.contains("user.toml") && msg.contains("missing field"),
        "{msg}"
    );
    // Recording into an existing dataset needs --overwrite and leaves it intact otherwise.
    let before = std::fs::read(a.join("encoders.txt")).unwrap();
    let e = rollator(&[
        "simulate",
        "--world",
        "corner",
        "--duration",
        "0.5",
        "--out",
        a_s,
    ]);
    assert!(!e.status.success());
    assert_eq!(std::fs::read(a.join("encoders.txt")).unwrap(), before);
}

/// `--depth-decimation K` records full-size depth frames rendered on every K-th row and column,
/// stores K in the settings (so `--settings` reproduces it) and refuses K outside 1..=64.
#[test]
fn simulate_with_depth_decimation() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    ok(&rollator(&[
        "simulate",
        "--world",
        "obstacle-course",
        "--duration",
        "0.5",
        "--frame-rate",
        "4",
        "--no-rgb",
        "--depth-decimation",
        "4",
        "--out",
        a.to_str().unwrap(),
    ]));
    let toml = std::fs::read_to_string(a.join("dataset.toml")).unwrap();
    assert!(toml.contains("depth_decimation = 4"), "{toml}");
    assert!(toml.contains("depth at decimation 4"), "{toml}");
    let ds = rollator::dataset::Dataset::open(&a).unwrap();
    assert_eq!(ds.depth_index().len(), 2);
    let frame = ds.load_depth(0).unwrap();
    let img = &frame.image;
    assert_eq!((img.width, img.height), (640, 480));
    let mut on_grid = 0;
    for (i, &z) in img.metres.iter().enumerate() {
        if (i % 640) % 4 == 0 && (i / 640) % 4 == 0 {
            on_grid += (z > 0.0) as usize;
        } else {
            assert_eq!(z, 0.0, "pixel {i} is off the grid");
        }
    }
    assert!(on_grid > 5000, "{on_grid} returns on the grid");
    let b = dir.path().join("b");
    ok(&rollator(&[
        "simulate",
        "--settings",
        a.join("dataset.toml").to_str().unwrap(),
        "--out",
        b.to_str().unwrap(),
    ]));
    for f in ["depth.txt", "encoders.txt"] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f}"
        );
    }
    let name = &ds.depth_index()[0].name;
    assert_eq!(
        std::fs::read(a.join(name)).unwrap(),
        std::fs::read(b.join(name)).unwrap()
    );
    for k in ["0", "65", "x"] {
        let e = rollator(&[
            "simulate",
            "--depth-decimation",
            k,
            "--out",
            dir.path().join("c").to_str().unwrap(),
        ]);
        assert!(!e.status.success());
        let msg = String::from_utf8_lossy(&e.stderr);
        assert!(msg.contains("--depth-decimation"), "{msg}");
        assert!(!dir.path().join("c").exists());
    }
}

#[test]
fn world_export_writes_the_true_occupancy() {
    let dir = tempfile::tempdir().unwrap();
    let out = ok(&rollator(&[
        "world",
        "export",
        "obstacle-course",
        "--out",
        dir.path().to_str().unwrap(),
    ]));
    assert!(out.contains("occupied"), "{out}");
    for f in ["occupancy.png", "occupancy.occ", "plan.png"] {
        assert!(dir.path().join(f).is_file(), "{f}");
    }
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "name = \"b\"\n[floor]\n[[wall]]\nfrom = [0.0, 0.0]\nto = [0.0, 0.0]\nthickness = 0.1\nheight = 2.0\n[route]\nstart = [1.0, 1.0, 0.0]\nwaypoints = [[2.0, 1.0]]\n").unwrap();
    let e = rollator(&["world", "check", bad.to_str().unwrap()]);
    assert!(!e.status.success());
    let msg = String::from_utf8_lossy(&e.stderr);
    assert!(msg.contains("bad.toml:") && msg.contains("wall"), "{msg}");
}
