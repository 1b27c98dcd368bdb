//! `rollator deploy`'s loop on the real device drivers with faithful stand-ins: the Kinect driver
//! playing a recording through fakenect's libfreenect, the board driver talking the protocol over
//! a pseudo-terminal to a simulated board. Skips when libfreenect-bin is missing.
#![cfg(all(feature = "kinect", unix))]

mod skip;

use rollator::config::LoadedConfig;
use rollator::dataset::Dataset;
use rollator::deploy::devices::DeviceWalker;
use rollator::deploy::{run, DeployOptions};
use rollator::hw::kinect::{fakenect::write_dump, Kinect, KinectOptions};
use rollator::hw::sim_board::{board_at_path, board_on_pty, stop};
use rollator::pipeline::Pipeline;
use std::path::Path;
use std::sync::atomic::Ordering;
use std::time::Duration;

const FAKENECT: &str = "/usr/lib/x86_64-linux-gnu/fakenect/libfreenect.so";
/// One walk at a time: each replays in real time and wants the machine to itself.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

#[test]
fn deploy_over_fakenect_and_a_pty_board_acts_on_every_frame_and_ends_released() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    if !Path::new(FAKENECT).exists() {
        skip::skip(&format!(
            "{FAKENECT} missing (apt-get install libfreenect-dev libfreenect-bin)"
        ));
        return;
    }
    let ds = Dataset::open(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/datasets/corner-dusty"
    ))
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let dump = dir.path().join("dump");
    write_dump(ds.samples(rollator::dataset::ReadOptions::default()), &dump).unwrap();
    std::env::set_var("FAKENECT_PATH", &dump);
    let mut kinect = Kinect::open(
        Some(Path::new(FAKENECT)),
        0,
        KinectOptions {
            capacity: 64,
            ..KinectOptions::default()
        },
    )
    .unwrap();
    kinect.start().unwrap();

    // The board on the far end of a pty; its wheels turn slowly (one count per 10 ms each).
    let (board, board_state) = board_on_pty(5).unwrap();
    let turning = board_state.clone();
    let wheels = std::thread::spawn(move || {
        for _ in 0..1500 {
            turning.left_count.fetch_add(1, Ordering::Relaxed);
            turning.right_count.fetch_add(1, Ordering::Relaxed);
            std::thread::sleep(Duration::from_millis(10));
        }
    });

    let loaded = LoadedConfig::builtin();
    let mut pipeline = Pipeline::new(&loaded.run, &loaded.calibration, Default::default()).unwrap();
    let mut io = DeviceWalker::new(kinect, board);
    let mut rec = rollator::dataset::DatasetWriter::create(
        dir.path().join("walk"),
        &rollator::dataset::DatasetConfig::default(),
    )
    .unwrap();
    let mut status = |_: &str| {};
    let s = run(
        &mut io,
        &mut pipeline,
        DeployOptions {
            brake: true,
            record: Some(&mut rec),
            tags: None,
            status: &mut status,
            observers: Vec::new(),
        },
    )
    .unwrap();
    let stats = rec.finish().unwrap();
    println!("{s:?}; recorded {stats:?}");
    // Every frame of the recording reached the pipeline; the walk ended when the dump did.
    assert_eq!(s.walk.frames as usize, ds.depth_index().len(), "{s:?}");
    // Everything that came in was recorded, in order.
    assert_eq!((s.record_dropped, s.record_refused), (0, 0), "{s:?}");
    assert!(
        s.walk
            .ended_by
            .as_deref()
            .is_some_and(|e| e.contains("Kinect")),
        "{s:?}"
    );
    assert!(
        stats.encoders > 100,
        "the board's reports were recorded: {stats:?}"
    );
    // Frame arrival to brake command on the wire is measured for every frame (the figure itself
    // comes from benches/deploy_latency.rs, not from a timed test).
    assert!(
        s.walk.latency_ms_median > 0.0 && s.walk.latency_ms_max >= s.walk.latency_ms_median,
        "{s:?}"
    );
    // The walk ended with the brakes released on the board.
    std::thread::sleep(Duration::from_millis(30));
    assert_eq!(board_state.pwm(), (0, 0));
    stop(&board_state);
    let _ = wheels.join();
}

/// `rollator deploy` as a user runs it on the walker, with the Kinect replaced by fakenect
/// playing the shipped recording and the board by a simulated one on a pty opened by its path.
#[cfg(all(feature = "serial", target_os = "linux"))]
#[test]
fn the_deploy_command_runs_on_the_devices_and_records_the_walk() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    if !Path::new(FAKENECT).exists() {
        skip::skip(&format!(
            "{FAKENECT} missing (apt-get install libfreenect-dev libfreenect-bin)"
        ));
        return;
    }
    let ds = Dataset::open(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/datasets/corner-dusty"
    ))
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let dump = dir.path().join("dump");
    write_dump(ds.samples(rollator::dataset::ReadOptions::default()), &dump).unwrap();
    let (board, path, slave) = board_at_path().unwrap();
    let walk = dir.path().join("walk");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_rollator"))
        .args([
            "deploy",
            "--board",
            path.to_str().unwrap(),
            "--freenect-library",
            FAKENECT,
        ])
        .arg("--record")
        .arg(&walk)
        .env("FAKENECT_PATH", &dump)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // It says how the walk went and why it ended (the dump ran out: "the Kinect is gone").
    assert!(
        stdout.contains("frames") && stdout.contains("latency"),
        "{stdout}"
    );
    assert!(
        stdout.contains("ended early") && stdout.contains("Kinect"),
        "{stdout}"
    );
    assert!(
        stdout.contains("board:") && stdout.contains("rejected"),
        "{stdout}"
    );
    // The walk is a dataset that reads back, with the frames and the commands sent.
    let rec = Dataset::open(&walk).unwrap();
    assert!(
        rec.depth_index().len() >= 70,
        "{} frames",
        rec.depth_index().len()
    );
    let brakes = std::fs::read_to_string(walk.join("brakes.txt")).unwrap();
    assert!(brakes.lines().filter(|l| !l.starts_with('#')).count() >= 70);
    // And the brakes ended released on the board.
    std::thread::sleep(Duration::from_millis(30));
    assert_eq!(board.pwm(), (0, 0));
    stop(&board);
    drop(slave);
}
