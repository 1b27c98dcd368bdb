//! `rollator export mcap`: the file reads back with the mcap crate, with the expected channels
//! and schemas, a message per recorded sample and replayed frame, in time order.

mod common;

use base64::Engine;
use common::{ok, rollator};
use std::collections::BTreeMap;
use std::path::Path;

/// Every message of the file: (topic, log time, JSON), checking they come in time order and
/// that every channel has its Foxglove (or rollator) schema in JSON Schema.
fn read_back(file: &Path) -> Vec<(String, u64, serde_json::Value)> {
    let bytes = std::fs::read(file).unwrap();
    let summary = mcap::read::Summary::read(&bytes).unwrap().unwrap();
    let schemas: BTreeMap<String, String> = summary
        .channels
        .values()
        .map(|c| {
            let s = c.schema.as_ref().unwrap();
            assert_eq!(s.encoding, "jsonschema", "{}", c.topic);
            assert_eq!(c.message_encoding, "json", "{}", c.topic);
            let def: serde_json::Value = serde_json::from_slice(&s.data).unwrap();
            assert_eq!(def["type"], "object", "{}", c.topic);
            (c.topic.clone(), s.name.clone())
        })
        .collect();
    for (topic, schema) in [
        ("/walker/truth", "foxglove.PoseInFrame"),
        ("/walker/estimate", "foxglove.PoseInFrame"),
        ("/kinect/depth", "foxglove.RawImage"),
        ("/kinect/rgb", "foxglove.RawImage"),
        ("/obstacles", "foxglove.PointCloud"),
        ("/map", "foxglove.Grid"),
        ("/brakes/recorded", "rollator.BrakeCommand"),
        ("/brakes/replayed", "rollator.BrakeCommand"),
        ("/landmarks", "rollator.LandmarkObservation"),
        ("/collisions", "foxglove.Log"),
    ] {
        assert_eq!(
            schemas.get(topic).map(String::as_str),
            Some(schema),
            "{topic}"
        );
    }
    let mut last = 0;
    let messages: Vec<_> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            assert!(m.log_time >= last, "{} out of time order", m.channel.topic);
            last = m.log_time;
            let json: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            (m.channel.topic.clone(), m.log_time, json)
        })
        .collect();
    let stats = summary.stats.unwrap();
    assert_eq!(stats.message_count, messages.len() as u64);
    messages
}

fn count(messages: &[(String, u64, serde_json::Value)], topic: &str) -> usize {
    messages.iter().filter(|m| m.0 == topic).count()
}

/// Data lines of a dataset file.
fn lines(file: &Path) -> usize {
    std::fs::read_to_string(file)
        .unwrap()
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
        .count()
}

#[test]
fn the_shipped_corner_recording_exports_every_stream_in_time_order() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("corner.mcap");
    let out = ok(&rollator(&[
        "export",
        "mcap",
        "--dataset",
        "datasets/corner-dusty",
        "--out",
        file.to_str().unwrap(),
    ]));
    assert!(out.contains("/kinect/depth"), "{out}");
    let messages = read_back(&file);
    let ds = common::root().join("datasets/corner-dusty");
    let frames = lines(&ds.join("depth.txt"));
    assert_eq!(count(&messages, "/kinect/depth"), frames);
    assert_eq!(count(&messages, "/kinect/rgb"), lines(&ds.join("rgb.txt")));
    assert_eq!(
        count(&messages, "/walker/truth"),
        lines(&ds.join("groundtruth.txt"))
    );
    // A replayed frame each: the estimate and the command; the map once a second of 8.
    assert_eq!(count(&messages, "/walker/estimate"), frames);
    assert_eq!(count(&messages, "/brakes/replayed"), frames);
    assert_eq!(count(&messages, "/map"), 8);
    assert!(count(&messages, "/obstacles") >= frames - 2);
    // The depth image is the recording's, in millimetres, 16UC1.
    let (_, t, depth) = messages.iter().find(|m| m.0 == "/kinect/depth").unwrap();
    assert_eq!(*t, 0);
    assert_eq!(depth["encoding"], "16UC1");
    let (w, h) = (
        depth["width"].as_u64().unwrap() as usize,
        depth["height"].as_u64().unwrap() as usize,
    );
    let data = base64::engine::general_purpose::STANDARD
        .decode(depth["data"].as_str().unwrap())
        .unwrap();
    assert_eq!(data.len(), 2 * w * h);
    let recorded = rollator::dataset::Dataset::open(&ds)
        .unwrap()
        .load_depth(0)
        .unwrap();
    let i = (h / 2) * w + w / 2;
    let mm = u16::from_le_bytes([data[2 * i], data[2 * i + 1]]);
    assert_eq!(
        f64::from(mm),
        (f64::from(recorded.image.metres[i]) * 1000.0).round()
    );
    // The map is a grid of one byte a cell, square, as wide as the pipeline's window.
    let (_, _, map) = messages.iter().find(|m| m.0 == "/map").unwrap();
    let n = map["column_count"].as_u64().unwrap() as usize;
    let cells = base64::engine::general_purpose::STANDARD
        .decode(map["data"].as_str().unwrap())
        .unwrap();
    assert_eq!(cells.len(), n * n);
}

#[test]
fn a_simulated_run_exports_its_collisions_as_warnings_at_their_times() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    // Seed 3 on the thesis course meets a table leg with a rear wheel within 8 s.
    ok(&rollator(&[
        "run",
        "--world",
        "thesis-course",
        "--controller",
        "predictive",
        "--seed",
        "3",
        "--duration",
        "9",
        "--out",
        run.to_str().unwrap(),
    ]));
    let events: Vec<f64> = std::fs::read_to_string(run.join("collisions.txt"))
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#'))
        .filter(|l| l.split_whitespace().nth(9) == Some("event"))
        .map(|l| l.split_whitespace().next().unwrap().parse().unwrap())
        .collect();
    assert!(!events.is_empty(), "the run should collide");
    let file = dir.path().join("run.mcap");
    ok(&rollator(&[
        "export",
        "mcap",
        "--run",
        run.to_str().unwrap(),
        "--out",
        file.to_str().unwrap(),
    ]));
    let messages = read_back(&file);
    let logged: Vec<u64> = messages
        .iter()
        .filter(|m| m.0 == "/collisions")
        .map(|m| {
            assert_eq!(m.2["level"], 3);
            m.1
        })
        .collect();
    let expected: Vec<u64> = events.iter().map(|t| (t * 1e9).round() as u64).collect();
    assert_eq!(logged, expected);
    // The commands the walker sent are there, as recorded, beside the replay's.
    assert_eq!(
        count(&messages, "/brakes/recorded"),
        lines(&run.join("brakes.txt"))
    );
    assert!(count(&messages, "/brakes/replayed") > 100);

    // Not a run directory: said so, nothing written.
    let out = rollator(&[
        "export",
        "mcap",
        "--run",
        dir.path().to_str().unwrap(),
        "--out",
        dir.path().join("x.mcap").to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("not a recorded `rollator run` directory")
    );
    assert!(!dir.path().join("x.mcap").exists());
}

/// Copies a directory tree (the shipped recording, to damage a copy of it).
fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_tree(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), &target).unwrap();
        }
    }
}

#[test]
fn an_export_that_fails_half_way_leaves_no_file_and_an_older_one_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let ds = dir.path().join("corner");
    copy_tree(&common::root().join("datasets/corner-dusty"), &ds);
    // A colour frame near the end cut short: the export fails there, after most of the file
    // has been written.
    let rgb: Vec<String> = std::fs::read_to_string(ds.join("rgb.txt"))
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| l.split_whitespace().nth(1).unwrap().to_string())
        .collect();
    let victim = ds.join(&rgb[rgb.len() - 5]);
    let bytes = std::fs::read(&victim).unwrap();
    std::fs::write(&victim, &bytes[..bytes.len() / 3]).unwrap();
    let out = dir.path().join("walk.mcap");
    std::fs::write(&out, b"an older export").unwrap();
    let run = rollator(&[
        "export",
        "mcap",
        "--dataset",
        ds.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!run.status.success());
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(stderr.contains(&rgb[rgb.len() - 5]), "{stderr}");
    assert_eq!(std::fs::read(&out).unwrap(), b"an older export");
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(
        left.len(),
        2,
        "only the dataset and the older file: {left:?}"
    );
}
