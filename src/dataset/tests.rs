//! Round trips through the writer and reader, and every error path of the reader.

use super::*;
use crate::config::OdometryCalibration;
use crate::geometry::{pose3_from_pose2, Pose2};
use crate::sensors::*;
use nalgebra::Vector3;
use std::path::Path;

fn odometry() -> OdometryCalibration {
    OdometryCalibration {
        counts_per_revolution: 256.0,
        wheel_diameter_left_m: 0.204,
        wheel_diameter_right_m: 0.204,
        track_m: 0.64,
        sign_left: 1,
        sign_right: -1,
        counter_bits: 16,
        max_wheel_speed_m_per_s: 3.0,
    }
}

fn depth_image(w: usize, h: usize, k: usize) -> DepthImage {
    let mut d = DepthImage::new(w, h);
    for (i, m) in d.metres.iter_mut().enumerate() {
        *m = match (i + k) % 7 {
            0 => 0.0,
            1 => f32::NAN,
            r => 0.5 + 0.37 * r as f32 + 0.001 * k as f32,
        };
    }
    d
}

fn rgb_image(w: usize, h: usize, k: usize) -> RgbImage {
    let mut im = RgbImage::new(w, h);
    for (i, b) in im.data.iter_mut().enumerate() {
        *b = ((i * 31 + k * 17) % 256) as u8;
    }
    im
}

fn config() -> DatasetConfig {
    let mut sim = toml::Table::new();
    sim.insert("seed".into(), toml::Value::Integer(42));
    DatasetConfig {
        name: "corridor".into(),
        notes: "synthetic test".into(),
        groundtruth_body: GroundTruthBody::RearAxle,
        odometry: Some(odometry()),
        images: Some(ImageSize {
            width: 8,
            height: 6,
        }),
        simulation: Some(toml::Value::Table(sim)),
        ..DatasetConfig::default()
    }
}

/// Writes two frames and a little of every other stream; returns what was written.
fn write_sample(dir: &Path) -> (Vec<Record>, WriteStats) {
    let mut w = DatasetWriter::create(dir, &config()).unwrap();
    let mut recs = Vec::new();
    for k in 0..4 {
        let t = 100.0 + 0.01 * k as f64;
        // Wraps at 16 bits: 65530 + 4 k (mod 65536).
        let e = EncoderReading {
            t,
            left: (65530 + 4 * k as i64) % 65536,
            right: 1000 - 3 * k as i64,
        };
        w.write_encoder(&e).unwrap();
        recs.push(Record::Sample(Sample::Encoder(e)));
    }
    // Awkward decimals and a negative turn rate, to check they come back bit for bit.
    for (k, (v, omega)) in [(0.5, -0.1), (0.123456789, 0.3), (-0.2, 1e-7)]
        .into_iter()
        .enumerate()
    {
        let s = VelocitySample {
            t: 100.0 + 0.01 * k as f64,
            v_m_per_s: v,
            omega_rad_per_s: omega,
        };
        w.write_velocity(&s).unwrap();
        recs.push(Record::Sample(Sample::Velocity(s)));
    }
    for k in 0..2 {
        let t = 100.0 + 0.02 * k as f64;
        let d = DepthFrame {
            t,
            image: depth_image(8, 6, k),
        };
        let n = w.write_depth(&d).unwrap();
        assert!(n > 0);
        recs.push(Record::Sample(Sample::Depth(d)));
        let r = RgbFrame {
            t: t + 0.005,
            image: rgb_image(8, 6, k),
        };
        w.write_rgb(&r).unwrap();
        recs.push(Record::Sample(Sample::Rgb(r)));
    }
    let a = AccelSample {
        t: 100.001,
        specific_force: Vector3::new(0.1, -9.81, 0.25),
    };
    w.write_accel(&a).unwrap();
    recs.push(Record::Sample(Sample::Accel(a)));
    let b = BrakeCommand {
        t: 100.01,
        left: 0.2,
        right: 1.0,
    };
    w.write_brake(&b).unwrap();
    recs.push(Record::Brake(b));
    for (id, range) in [(3, 1.5), (7, 2.25)] {
        let o = LandmarkObservation {
            t: 100.02,
            id,
            range,
            bearing: -0.3,
        };
        w.write_landmark(&o).unwrap();
        recs.push(Record::Sample(Sample::Landmark(o)));
    }
    let g = GroundTruthPose {
        t: 100.0,
        pose: pose3_from_pose2(&Pose2::new(1.0, 2.0, 0.5)),
    };
    w.write_ground_truth(&g).unwrap();
    recs.push(Record::Sample(Sample::GroundTruth(g)));
    let stats = w.finish().unwrap();
    (recs, stats)
}

#[test]
fn round_trip_every_stream() {
    let dir = tempfile::tempdir().unwrap();
    let (written, stats) = write_sample(dir.path());
    assert_eq!(stats.depth, 2);
    assert_eq!(stats.rgb, 2);
    assert_eq!(stats.encoders, 4);
    assert_eq!(stats.velocity, 3);
    let per_frame = 48usize.div_ceil(7) * 2;
    assert!(
        stats.depth_no_data_pixels as usize >= per_frame,
        "{stats:?}"
    );

    let ds = Dataset::open(dir.path()).unwrap();
    assert!(ds.has_config_file());
    assert_eq!(ds.config(), &config());
    assert_eq!(
        ds.config().simulation.as_ref().unwrap()["seed"].as_integer(),
        Some(42)
    );
    assert_eq!(ds.encoder_readings().len(), 4);
    assert_eq!(ds.velocities().len(), 3);
    assert_eq!(ds.velocities()[1].v_m_per_s, 0.123456789);
    assert_eq!(ds.velocities()[0].omega_rad_per_s, -0.1);
    assert_eq!(ds.rgb_index()[1].name, "rgb/100.025000.png");
    assert_eq!(ds.depth_index()[0].name, "depth/100.000000.png");
    let gt = ds.ground_truth().unwrap();
    assert_eq!(gt.len(), 1);

    let read: Vec<Record> = ds.records().map(|r| r.unwrap()).collect();
    assert_eq!(read.len(), written.len());
    // In time order, ties in Stream order.
    for w in read.windows(2) {
        assert!(
            w[0].t() < w[1].t() || (w[0].t() == w[1].t() && w[0].stream() <= w[1].stream()),
            "{:?} before {:?}",
            (w[0].t(), w[0].stream()),
            (w[1].t(), w[1].stream())
        );
    }
    // At t = 100.0: encoder, velocity (odometry first), depth, ground truth.
    let at100: Vec<Stream> = read
        .iter()
        .filter(|r| r.t() == 100.0)
        .map(|r| r.stream())
        .collect();
    assert_eq!(
        at100,
        [
            Stream::Encoders,
            Stream::Velocity,
            Stream::Depth,
            Stream::GroundTruth
        ]
    );

    for w in &written {
        assert!(
            read.iter()
                .any(|r| r.stream() == w.stream() && (r.t() - w.t()).abs() < 1e-9 && same(r, w)),
            "{:?} at {} not read back",
            w.stream(),
            w.t()
        );
    }
}

/// Equal up to the precision of the file format.
fn same(a: &Record, b: &Record) -> bool {
    match (a, b) {
        (Record::Sample(Sample::Depth(x)), Record::Sample(Sample::Depth(y))) => {
            x.image.width == y.image.width
                && x.image.metres.iter().zip(&y.image.metres).all(|(p, q)| {
                    if q.is_nan() || *q == 0.0 {
                        *p == 0.0
                    } else {
                        (p - q).abs() <= 0.5 / 5000.0 + 1e-6
                    }
                })
        }
        (Record::Sample(Sample::Rgb(x)), Record::Sample(Sample::Rgb(y))) => x.image == y.image,
        (Record::Sample(Sample::Encoder(x)), Record::Sample(Sample::Encoder(y))) => x == y,
        (Record::Sample(Sample::Velocity(x)), Record::Sample(Sample::Velocity(y))) => x == y,
        (Record::Sample(Sample::Accel(x)), Record::Sample(Sample::Accel(y))) => {
            x.specific_force == y.specific_force
        }
        (Record::Brake(x), Record::Brake(y)) => {
            (x.left - y.left).abs() <= 0.5 / 255.0 && (x.right - y.right).abs() <= 0.5 / 255.0
        }
        (Record::Sample(Sample::Landmark(x)), Record::Sample(Sample::Landmark(y))) => {
            x.id == y.id && x.range == y.range && x.bearing == y.bearing
        }
        (Record::Sample(Sample::GroundTruth(x)), Record::Sample(Sample::GroundTruth(y))) => {
            (x.pose.translation.vector - y.pose.translation.vector).norm() < 1e-8
                && x.pose.rotation.angle_to(&y.pose.rotation) < 1e-8
        }
        _ => false,
    }
}

#[test]
fn streaming_without_images_yields_references_that_load() {
    let dir = tempfile::tempdir().unwrap();
    write_sample(dir.path());
    let ds = Dataset::open(dir.path()).unwrap();
    let recs: Vec<Record> = ds
        .records_with(ReadOptions::without_images())
        .map(|r| r.unwrap())
        .collect();
    let depth_ref = recs
        .iter()
        .find_map(|r| match r {
            Record::DepthRef(d) => Some(d.clone()),
            _ => None,
        })
        .unwrap();
    assert!(!recs.iter().any(|r| matches!(
        r,
        Record::Sample(Sample::Depth(_)) | Record::Sample(Sample::Rgb(_))
    )));
    assert_eq!(depth_ref.load().unwrap(), ds.load_depth(0).unwrap());
    let only_enc = ReadOptions {
        velocity: false,
        rgb: false,
        depth: false,
        accelerometer: false,
        brakes: false,
        landmarks: false,
        ground_truth: false,
        ..ReadOptions::default()
    };
    let it = ds.records_with(only_enc);
    assert_eq!(it.size_hint(), (4, Some(4)));
    assert!(it
        .map(|r| r.unwrap())
        .all(|r| r.stream() == Stream::Encoders));
    assert!(ds.load_rgb(5).unwrap_err().to_string().contains("rgb.txt"));
}

#[test]
fn validate_reports_streams_and_sizes() {
    let dir = tempfile::tempdir().unwrap();
    write_sample(dir.path());
    let r = validate(dir.path()).unwrap();
    assert_eq!(r.images_checked, 4);
    assert_eq!(
        r.depth_size,
        Some(ImageSize {
            width: 8,
            height: 6
        })
    );
    assert_eq!(r.time_span, Some((100.0, 100.03)));
    let enc = r
        .streams
        .iter()
        .find(|s| s.stream == Stream::Encoders)
        .unwrap();
    assert_eq!(enc.count, 4);
    assert!((enc.rate_hz().unwrap() - 100.0).abs() < 1e-6);
    let vel = r
        .streams
        .iter()
        .find(|s| s.stream == Stream::Velocity)
        .unwrap();
    assert_eq!(vel.count, 3);
    assert_eq!(vel.file.file_name().unwrap(), "velocity.txt");
    assert_eq!((vel.first, vel.last), (Some(100.0), Some(100.02)));
    // Listed right after the encoders.
    let order: Vec<Stream> = r.streams.iter().map(|s| s.stream).collect();
    let at = |s| order.iter().position(|&x| x == s).unwrap();
    assert_eq!(at(Stream::Velocity), at(Stream::Encoders) + 1);
}

#[test]
fn writer_rejects_bad_samples_and_keeps_the_rest() {
    let dir = tempfile::tempdir().unwrap();
    let mut w = DatasetWriter::create(dir.path(), &config()).unwrap();
    let enc = |t, left| EncoderReading { t, left, right: 0 };
    w.write_encoder(&enc(1.0, 5)).unwrap();
    let e = w.write_encoder(&enc(1.0, 6)).unwrap_err();
    assert!(matches!(e, DatasetError::NotIncreasing { .. }), "{e}");
    assert!(e.to_string().contains("encoders.txt"), "{e}");
    assert!(w.write_encoder(&enc(0.5, 6)).is_err());
    assert!(w.write_encoder(&enc(f64::NAN, 6)).is_err());
    w.write_encoder(&enc(1.1, 7)).unwrap();

    let a = |t, x| AccelSample {
        t,
        specific_force: Vector3::new(x, 0.0, 0.0),
    };
    let e = w.write_accel(&a(1.0, f64::NAN)).unwrap_err();
    assert!(matches!(e, DatasetError::BadSample { .. }), "{e}");
    // The rejected sample did not consume its timestamp.
    w.write_accel(&a(1.0, 0.5)).unwrap();

    let b = |t, l| BrakeCommand {
        t,
        left: l,
        right: 0.0,
    };
    assert!(w.write_brake(&b(1.0, 1.5)).is_err());
    assert!(w.write_brake(&b(1.0, f64::NAN)).is_err());
    w.write_brake(&b(1.0, 0.5)).unwrap();

    let v = |t, v_m_per_s, omega_rad_per_s| VelocitySample {
        t,
        v_m_per_s,
        omega_rad_per_s,
    };
    w.write_velocity(&v(1.0, 0.5, 0.1)).unwrap();
    let e = w.write_velocity(&v(1.0, 0.5, 0.1)).unwrap_err();
    assert!(matches!(e, DatasetError::NotIncreasing { .. }), "{e}");
    assert!(e.to_string().contains("velocity.txt"), "{e}");
    let e = w.write_velocity(&v(1.1, f64::NAN, 0.1)).unwrap_err();
    assert!(matches!(e, DatasetError::BadSample { .. }), "{e}");
    assert!(w.write_velocity(&v(1.1, 0.5, f64::INFINITY)).is_err());
    assert!(w.write_velocity(&v(f64::NAN, 0.5, 0.1)).is_err());
    w.write_velocity(&v(1.1, -0.25, -0.5)).unwrap();

    let o = |t, id, range| LandmarkObservation {
        t,
        id,
        range,
        bearing: 0.0,
    };
    assert!(w.write_landmark(&o(1.0, 1, -1.0)).is_err());
    assert!(w.write_landmark(&o(1.0, 1, f64::NAN)).is_err());
    w.write_landmark(&o(1.0, 1, 1.0)).unwrap();
    w.write_landmark(&o(1.0, 2, 1.0)).unwrap();
    assert!(w.write_landmark(&o(0.9, 3, 1.0)).is_err());

    let mut d = DepthFrame {
        t: 1.0,
        image: depth_image(8, 6, 0),
    };
    d.image.metres[5] = 20.0; // 100000 units: does not fit 16 bits
    let e = w.write_depth(&d).unwrap_err();
    assert!(e.to_string().contains("does not fit"), "{e}");
    d.image.metres[5] = f32::INFINITY;
    assert!(w.write_depth(&d).is_err());
    d.image.metres[5] = -1.0;
    assert!(w.write_depth(&d).is_err());
    let wrong = DepthFrame {
        t: 1.0,
        image: depth_image(4, 6, 0),
    };
    let e = w.write_depth(&wrong).unwrap_err();
    assert!(e.to_string().contains("expected 8x6"), "{e}");
    assert!(!dir.path().join("depth/1.000000.png").exists());
    d.image.metres[5] = 1.0;
    w.write_depth(&d).unwrap();
    // Dropped without finish: drop flushes.
    drop(w);

    let ds = Dataset::open(dir.path()).unwrap();
    assert_eq!(ds.encoder_readings(), &[enc(1.0, 5), enc(1.1, 7)]);
    assert_eq!(ds.accelerometer().len(), 1);
    assert_eq!(ds.velocities(), &[v(1.0, 0.5, 0.1), v(1.1, -0.25, -0.5)]);
    assert_eq!(ds.brake_commands().len(), 1);
    assert_eq!(ds.landmarks().len(), 2);
    assert_eq!(ds.depth_index().len(), 1);
}

#[test]
fn writer_refuses_an_existing_dataset_unless_told() {
    let dir = tempfile::tempdir().unwrap();
    write_sample(dir.path());
    let e = DatasetWriter::create(dir.path(), &config()).err().unwrap();
    assert!(e.to_string().contains("already holds a dataset"), "{e}");
    std::fs::write(dir.path().join("keep.me"), "x").unwrap();
    let w = DatasetWriter::create_with(
        dir.path(),
        &DatasetConfig::default(),
        WriterOptions { overwrite: true },
    )
    .unwrap();
    drop(w);
    assert!(dir.path().join("keep.me").exists());
    assert!(!dir.path().join("encoders.txt").exists());
    assert!(!dir.path().join("rgb").exists());
    // A non-empty directory that holds no dataset is fine.
    let other = tempfile::tempdir().unwrap();
    std::fs::write(other.path().join("notes.md"), "x").unwrap();
    DatasetWriter::create(other.path(), &config()).unwrap();
}

#[test]
fn simulation_may_be_a_string() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = DatasetConfig {
        simulation: Some(toml::Value::String("seed=1 room=corridor".into())),
        ..config()
    };
    let mut w = DatasetWriter::create(dir.path(), &cfg).unwrap();
    w.write_encoder(&EncoderReading {
        t: 0.0,
        left: 0,
        right: 0,
    })
    .unwrap();
    w.finish().unwrap();
    assert_eq!(Dataset::open(dir.path()).unwrap().config(), &cfg);
}

// ---- Reader error paths: every message names the file and the line. ----

fn ds_with(files: &[(&str, &str)]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for (name, text) in files {
        let p = dir.path().join(name);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, text).unwrap();
    }
    dir
}

/// The error of opening, as text relative to the dataset directory.
fn open_err(dir: &tempfile::TempDir) -> String {
    let e = Dataset::open(dir.path()).unwrap_err().to_string();
    e.replace(&format!("{}/", dir.path().display()), "")
}

const ODO_TOML: &str = "[odometry]\ncounts_per_revolution = 256.0\nwheel_diameter_left_m = 0.204\n\
    wheel_diameter_right_m = 0.204\ntrack_m = 0.64\nsign_left = 1\nsign_right = 1\n\
    counter_bits = 16\nmax_wheel_speed_m_per_s = 3.0\n";

#[test]
fn missing_image_names_index_file_and_line() {
    let d = ds_with(&[("rgb.txt", "# c\n1.0 rgb/1.png\n")]);
    assert_eq!(
        open_err(&d).split(" (").next().unwrap(),
        "rgb.txt:2: image `rgb/1.png` does not exist"
    );
}

#[test]
fn malformed_lines_name_file_and_line() {
    let d = ds_with(&[("encoders.txt", "1.0 5 6\n2.0 7\n")]);
    assert_eq!(
        open_err(&d),
        "encoders.txt:2: expected 3 fields `timestamp left_count right_count`, found 2"
    );
    let d = ds_with(&[("encoders.txt", "1.0 5 6.5\n")]);
    assert!(open_err(&d).starts_with("encoders.txt:1: field 3 (right_count) `6.5`"));
    let d = ds_with(&[("accelerometer.txt", "#\n#\n1.0 0 x 9.8\n")]);
    assert_eq!(
        open_err(&d),
        "accelerometer.txt:3: field 3 (ay) `x` is not a number"
    );
    let d = ds_with(&[("accelerometer.txt", "1.0 0 NaN 9.8\n")]);
    assert_eq!(
        open_err(&d),
        "accelerometer.txt:1: field 3 (ay) `NaN` is not finite"
    );
    let d = ds_with(&[("depth.txt", "nan depth/1.png\n")]);
    assert!(open_err(&d).starts_with("depth.txt:1: field 1 (timestamp)"));
    let d = ds_with(&[("groundtruth.txt", "1 0 0 0 0 0 0 1\n2 0 0\n")]);
    assert!(open_err(&d).starts_with("groundtruth.txt:2: expected 8 fields"));
}

#[test]
fn non_monotonic_timestamps_name_both_stamps() {
    let d = ds_with(&[
        ("rgb/1.png", ""),
        ("rgb/2.png", ""),
        ("rgb.txt", "1.5 rgb/1.png\n1.25 rgb/2.png\n"),
    ]);
    assert_eq!(
        open_err(&d),
        "rgb.txt:2: timestamp 1.25 does not increase (previous 1.5 at line 1)"
    );
    let d = ds_with(&[("brakes.txt", "1.0 0 0\n1.0 0 0\n")]);
    assert!(open_err(&d).starts_with("brakes.txt:2: timestamp 1.0 does not increase"));
    // Landmarks of one image share a timestamp, but time must not go back.
    let d = ds_with(&[("landmarks.txt", "1.0 1 2.0 0.1\n1.0 2 2.0 0.1\n0.5 1 2 0\n")]);
    assert_eq!(
        open_err(&d),
        "landmarks.txt:3: timestamp 0.5 does not go forward (previous 1.0 at line 2)"
    );
    let d = ds_with(&[("landmarks.txt", "1.0 1 2.0 0.1\n1.0 1 2.0 0.1\n")]);
    assert!(open_err(&d).starts_with("landmarks.txt:2: landmark 1 appears twice"));
}

#[test]
fn velocity_problems_name_file_and_line() {
    let d = ds_with(&[(
        "velocity.txt",
        "# timestamp v omega\n1.0 0.5 0.1\n1.1 0.5\n",
    )]);
    assert_eq!(
        open_err(&d),
        "velocity.txt:3: expected 3 fields `timestamp v omega`, found 2"
    );
    let d = ds_with(&[("velocity.txt", "1.0 0.5 0.1 7\n")]);
    assert_eq!(
        open_err(&d),
        "velocity.txt:1: expected 3 fields `timestamp v omega`, found 4"
    );
    let d = ds_with(&[("velocity.txt", "1.0 0.5 0.1\n\n1.1 fast 0.1\n")]);
    assert_eq!(
        open_err(&d),
        "velocity.txt:3: field 2 (v) `fast` is not a number"
    );
    let d = ds_with(&[("velocity.txt", "1.0 0.5 NaN\n")]);
    assert_eq!(
        open_err(&d),
        "velocity.txt:1: field 3 (omega) `NaN` is not finite"
    );
    let d = ds_with(&[("velocity.txt", "1.0 inf 0\n")]);
    assert_eq!(
        open_err(&d),
        "velocity.txt:1: field 2 (v) `inf` is not finite"
    );
    let d = ds_with(&[("velocity.txt", "1.0 0.5 0\n1.0 0.5 0\n")]);
    assert_eq!(
        open_err(&d),
        "velocity.txt:2: timestamp 1.0 does not increase (previous 1.0 at line 1)"
    );
    let d = ds_with(&[("velocity.txt", "1.0 0.5 0\n2.0 0.5 0\n1.5 0.5 0\n")]);
    assert_eq!(
        open_err(&d),
        "velocity.txt:3: timestamp 1.5 does not increase (previous 2.0 at line 2)"
    );
    // velocity.txt alone is a dataset.
    let d = ds_with(&[("velocity.txt", "1.0 0.5 -0.25\n2.0 0 0\n")]);
    let ds = Dataset::open(d.path()).unwrap();
    assert_eq!(
        ds.velocities()[0],
        VelocitySample {
            t: 1.0,
            v_m_per_s: 0.5,
            omega_rad_per_s: -0.25
        }
    );
    assert_eq!(ds.len(Stream::Velocity), 2);
}

#[test]
fn encoder_jumps_name_the_line() {
    // 0.0025 m per count; 3 m/s over 0.01 s is 12 counts.
    let enc = "0.00 65530 0\n0.01 4 10\n0.02 14 20\n0.03 40 30\n";
    let d = ds_with(&[("encoders.txt", enc)]);
    Dataset::open(d.path()).unwrap(); // no calibration: no jump check
    let d = ds_with(&[("encoders.txt", enc), ("dataset.toml", ODO_TOML)]);
    let e = open_err(&d);
    assert!(
        e.starts_with("encoders.txt:4: left encoder jumps by 26 counts"),
        "{e}"
    );
    // The wrap from 65530 to 4 (10 counts) is motion, not a jump.
    let d = ds_with(&[
        ("encoders.txt", "0.00 65530 0\n0.01 4 10\n"),
        ("dataset.toml", ODO_TOML),
    ]);
    Dataset::open(d.path()).unwrap();
}

#[test]
fn brake_and_landmark_ranges_name_the_line() {
    let d = ds_with(&[("brakes.txt", "1.0 0 255\n2.0 256 0\n")]);
    assert_eq!(
        open_err(&d),
        "brakes.txt:2: field 2 (left_pwm) 256 is out of range 0..=255"
    );
    let d = ds_with(&[("brakes.txt", "1.0 0 -1\n")]);
    assert!(open_err(&d).starts_with("brakes.txt:1: field 3 (right_pwm) `-1`"));
    let d = ds_with(&[
        ("brakes.txt", "1.0 0 1000\n"),
        ("dataset.toml", "brake_pwm_steps = 1000\n"),
    ]);
    let ds = Dataset::open(d.path()).unwrap();
    assert_eq!(ds.brake_commands()[0].right, 1.0);
    let d = ds_with(&[("landmarks.txt", "1.0 1 -0.5 0.1\n")]);
    assert_eq!(
        open_err(&d),
        "landmarks.txt:1: field 3 (range) -0.5 is negative"
    );
    let d = ds_with(&[("landmarks.txt", "\n1.0 1 nan 0.1\n")]);
    assert_eq!(
        open_err(&d),
        "landmarks.txt:2: field 3 (range) `nan` is not finite"
    );
}

#[test]
fn configuration_problems_name_file_line_and_key() {
    let d = ds_with(&[
        ("encoders.txt", "1 0 0\n"),
        ("dataset.toml", "name = \"x\"\ndepth_scael = 1\n"),
    ]);
    let e = open_err(&d);
    assert!(e.starts_with("dataset.toml:2"), "{e}");
    assert!(e.contains("depth_scael"), "{e}");
    let d = ds_with(&[
        ("encoders.txt", "1 0 0\n"),
        ("dataset.toml", "\ncalibration = \"calib\"\n"),
    ]);
    assert_eq!(
        open_err(&d),
        "dataset.toml:2: key `calibration`: directory `calib` does not exist"
    );
    let d = ds_with(&[
        ("encoders.txt", "1 0 0\n"),
        ("calib/walker.toml", ""),
        ("dataset.toml", "calibration = \"calib\"\n"),
    ]);
    let ds = Dataset::open(d.path()).unwrap();
    assert_eq!(ds.calibration_dir().unwrap(), d.path().join("calib"));
    let d = ds_with(&[
        ("encoders.txt", "1 0 0\n"),
        ("dataset.toml", "groundtruth = \"gt.txt\"\n"),
    ]);
    assert!(open_err(&d).starts_with("gt.txt: cannot read"));
}

#[test]
fn unreadable_and_empty_directories_are_named() {
    let d = ds_with(&[]);
    std::fs::create_dir(d.path().join("encoders.txt")).unwrap();
    assert!(open_err(&d).starts_with("encoders.txt: cannot read"));
    let d = ds_with(&[("readme.md", "")]);
    assert!(open_err(&d).contains("holds no dataset"));
    let e = Dataset::open("/nonexistent/ds").unwrap_err().to_string();
    assert!(e.starts_with("/nonexistent/ds: is not a directory"), "{e}");
}

fn write_raw_png(path: &Path, w: u32, h: u32, color: png::ColorType, depth: png::BitDepth) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    let f = std::fs::File::create(path).unwrap();
    let mut enc = png::Encoder::new(f, w, h);
    enc.set_color(color);
    enc.set_depth(depth);
    let bytes_per_px = color.samples()
        * if depth == png::BitDepth::Sixteen {
            2
        } else {
            1
        };
    let data: Vec<u8> = (0..(w * h) as usize * bytes_per_px)
        .map(|i| (i % 251) as u8)
        .collect();
    enc.write_header().unwrap().write_image_data(&data).unwrap();
}

#[test]
fn images_of_the_wrong_kind_or_size_name_the_image() {
    use png::{BitDepth, ColorType};
    let d = ds_with(&[("depth.txt", "1.0 depth/1.png\n2.0 depth/2.png\n")]);
    write_raw_png(
        &d.path().join("depth/1.png"),
        8,
        6,
        ColorType::Grayscale,
        BitDepth::Sixteen,
    );
    write_raw_png(
        &d.path().join("depth/2.png"),
        8,
        6,
        ColorType::Grayscale,
        BitDepth::Eight,
    );
    let ds = Dataset::open(d.path()).unwrap();
    let e = ds.check_images().unwrap_err().to_string();
    assert!(e.contains("depth/2.png: depth images must be 16-bit grayscale PNG, found 8-bit grayscale (listed at "), "{e}");
    assert!(e.ends_with("depth.txt:2)"), "{e}");
    let e = ds.load_depth(1).unwrap_err().to_string();
    assert!(
        e.contains("depth/2.png: depth images must be 16-bit"),
        "{e}"
    );
    // Iteration reports the bad image and goes on.
    let recs: Vec<_> = ds.records().collect();
    assert!(recs[0].is_ok() && recs[1].is_err());

    // Size differing from the first image of the stream.
    write_raw_png(
        &d.path().join("depth/2.png"),
        8,
        5,
        ColorType::Grayscale,
        BitDepth::Sixteen,
    );
    let e = validate(d.path()).unwrap_err().to_string();
    assert!(
        e.contains("depth/2.png: image is 8x5, expected 8x6 like the first image"),
        "{e}"
    );
    // Size differing from dataset.toml.
    std::fs::write(
        d.path().join("dataset.toml"),
        "[images]\nwidth = 640\nheight = 480\n",
    )
    .unwrap();
    let e = validate(d.path()).unwrap_err().to_string();
    assert!(
        e.contains("depth/1.png: image is 8x6, expected 640x480 (dataset.toml [images])"),
        "{e}"
    );
    let e = Dataset::open(d.path())
        .unwrap()
        .load_depth(0)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("depth/1.png: image is 8x6, expected 640x480"),
        "{e}"
    );

    // 16-bit colour is refused; not a PNG at all is named too.
    let d = ds_with(&[
        ("rgb.txt", "1.0 rgb/1.png\n2.0 rgb/2.png\n"),
        ("rgb/2.png", "GIF89a...."),
    ]);
    write_raw_png(
        &d.path().join("rgb/1.png"),
        4,
        4,
        ColorType::Rgb,
        BitDepth::Sixteen,
    );
    let ds = Dataset::open(d.path()).unwrap();
    let e = ds.load_rgb(0).unwrap_err().to_string();
    assert!(
        e.contains("rgb/1.png: rgb images must be 8-bit, found 16-bit RGB"),
        "{e}"
    );
    assert!(ds
        .check_images()
        .unwrap_err()
        .to_string()
        .contains("rgb.txt:1)"));
    write_raw_png(
        &d.path().join("rgb/1.png"),
        4,
        4,
        ColorType::Rgb,
        BitDepth::Eight,
    );
    let e = ds.check_images().unwrap_err().to_string();
    assert!(e.contains("rgb/2.png: not a PNG file"), "{e}");
    assert!(e.ends_with("rgb.txt:2)"), "{e}");
}

#[test]
fn rgba_and_gray_convert_to_rgb() {
    use png::{BitDepth, ColorType};
    let d = ds_with(&[("rgb.txt", "1 rgb/a.png\n2 rgb/g.png\n3 rgb/ga.png\n")]);
    write_raw_png(
        &d.path().join("rgb/a.png"),
        3,
        2,
        ColorType::Rgba,
        BitDepth::Eight,
    );
    write_raw_png(
        &d.path().join("rgb/g.png"),
        3,
        2,
        ColorType::Grayscale,
        BitDepth::Eight,
    );
    write_raw_png(
        &d.path().join("rgb/ga.png"),
        3,
        2,
        ColorType::GrayscaleAlpha,
        BitDepth::Eight,
    );
    let ds = Dataset::open(d.path()).unwrap();
    let a = ds.load_rgb(0).unwrap().image;
    assert_eq!((a.width, a.height, a.data.len()), (3, 2, 18));
    assert_eq!(&a.data[..6], &[0, 1, 2, 4, 5, 6]);
    let g = ds.load_rgb(1).unwrap().image;
    assert_eq!(&g.data[..6], &[0, 0, 0, 1, 1, 1]);
    let ga = ds.load_rgb(2).unwrap().image;
    assert_eq!(&ga.data[..6], &[0, 0, 0, 2, 2, 2]);
    validate(d.path()).unwrap();
}
