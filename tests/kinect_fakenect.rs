//! The Kinect driver end to end through fakenect: a shipped recording written as a fakenect dump
//! and played back through fakenect's libfreenect. Skips when libfreenect-bin is missing.
#![cfg(feature = "kinect")]

mod skip;

use rollator::dataset::Dataset;
use rollator::hw::kinect::{
    fakenect::write_dump, Kinect, KinectError, KinectFrame, KinectOptions, DISPARITY_A,
    RAW_MAX_VALID,
};
use std::path::Path;
use std::time::Duration;

const FAKENECT: &str = "/usr/lib/x86_64-linux-gnu/fakenect/libfreenect.so";

#[test]
fn corner_dusty_through_fakenect() {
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
    let stats = write_dump(ds.samples(rollator::dataset::ReadOptions::default()), &dump).unwrap();
    assert_eq!(stats.depth, ds.depth_index().len());
    assert_eq!(stats.rgb, ds.rgb_index().len());
    assert_eq!(stats.accel, ds.accelerometer().len());
    println!("dump: {stats:?}");

    // fakenect reads FAKENECT_PATH in its first freenect_process_events (and exits if unset).
    std::env::set_var("FAKENECT_PATH", &dump);
    let options = KinectOptions {
        capacity: 1024,
        accel_period: Some(Duration::from_millis(50)),
        ..KinectOptions::default()
    };
    let mut kinect = Kinect::open(Some(Path::new(FAKENECT)), 0, options).unwrap();
    kinect.start().unwrap();
    let mut order = Vec::new();
    let mut depths = Vec::new();
    let mut rgbs = Vec::new();
    let mut accels = Vec::new();
    let mut stalls = 0;
    loop {
        match kinect.next_frame(Duration::from_secs(2)) {
            Ok(KinectFrame::Depth(f, s)) => {
                order.push('d');
                depths.push((f, s));
            }
            Ok(KinectFrame::Rgb(f, s)) => {
                order.push('r');
                rgbs.push((f, s));
            }
            Ok(KinectFrame::Accel(a, _)) => accels.push(a),
            Err(KinectError::DeviceGone { .. }) => break, // fakenect 0.5.3: end of the dump
            Err(KinectError::Stalled { .. }) => {
                stalls += 1;
                assert!(stalls < 50, "stalled for good");
            }
            Err(e) => panic!("{e}"),
        }
    }
    assert_eq!(kinect.dropped(), 0);
    println!(
        "played: {} depth, {} rgb, {} accel, {stalls} stall reports",
        depths.len(),
        rgbs.len(),
        accels.len()
    );
    assert_eq!(depths.len(), ds.depth_index().len());
    assert_eq!(rgbs.len(), ds.rgb_index().len());
    // Same order as the recording: its depth and rgb streams merged by time (depth first on ties).
    let mut expected = Vec::new();
    let (ds_d, ds_r) = (ds.depth_stamps(), ds.rgb_stamps());
    let (mut i, mut j) = (0, 0);
    while i < ds_d.len() || j < ds_r.len() {
        if j >= ds_r.len() || (i < ds_d.len() && ds_d[i] <= ds_r[j]) {
            expected.push('d');
            i += 1;
        } else {
            expected.push('r');
            j += 1;
        }
    }
    assert_eq!(order, expected);

    // Device timestamps increase; host times are monotonic.
    for w in depths.windows(2) {
        assert!(w[1].1.device > w[0].1.device);
        assert!(w[1].1.host_s >= w[0].1.host_s);
    }

    for (k, (f, _)) in rgbs.iter().enumerate() {
        let orig = ds.load_rgb(k).unwrap();
        assert!(f.image.data == orig.image.data, "rgb frame {k} differs");
    }

    let half_step = DISPARITY_A.abs() / 2.0 + 1e-6;
    let far = rollator::hw::kinect::raw_to_metres(RAW_MAX_VALID);
    let (mut max_rel, mut max_abs, mut compared, mut zeros) = (0.0f64, 0.0f64, 0u64, 0u64);
    for (k, (f, _)) in depths.iter().enumerate() {
        let orig = ds.load_depth(k).unwrap();
        for (&z, &got) in orig.image.metres.iter().zip(&f.image.metres) {
            if z == 0.0 {
                assert_eq!(got, 0.0, "frame {k}: a missing return came back as {got}");
                zeros += 1;
                continue;
            }
            assert!(got > 0.0, "frame {k}: depth {z} lost");
            if z < 0.31 || z > far {
                continue; // clamped by design
            }
            let (z, got) = (f64::from(z), f64::from(got));
            assert!(
                (1.0 / got - 1.0 / z).abs() <= half_step,
                "frame {k}: {z} -> {got}"
            );
            max_rel = max_rel.max((got - z).abs() / z);
            max_abs = max_abs.max((got - z).abs());
            compared += 1;
        }
    }
    println!(
        "depth: {compared} pixels compared, {zeros} zeros kept, max error {max_abs:.4} m ({:.3} %)",
        max_rel * 100.0
    );

    assert!(!accels.is_empty());
    for a in &accels {
        let f = a.specific_force;
        assert!((f.norm() - 9.81).abs() < 0.5, "{f:?}");
        assert!(f.y < -9.0, "{f:?}");
    }
    let first = ds.accelerometer()[0].specific_force;
    let got = accels[0].specific_force;
    // One count is 9.80665 / 819 m/s^2.
    println!("accel: recorded {first:?}, played {got:?}");
    drop(kinect);
}
