//! The localizers from the command line: all four evaluated on a recording with one table and
//! JSON, a tag map learned and saved, then used for localization on the known map.

mod common;

use common::{ok, rollator, root};

fn json(out: &std::process::Output) -> serde_json::Value {
    serde_json::from_str(&ok(out)).expect("valid JSON on stdout")
}

#[test]
fn eval_all_runs_every_localizer_in_the_pipeline_and_scores_their_maps() {
    let out = tempfile::tempdir().unwrap();
    let o = out.path().to_str().unwrap();
    let v = json(&rollator(&[
        "eval",
        "--dataset",
        "datasets/corner-dusty",
        "--localizer",
        "all",
        "--json",
        "--out",
        o,
    ]));
    let rows = v.as_array().expect("an array");
    let names: Vec<&str> = rows
        .iter()
        .map(|r| r["localizer"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "dead-reckoning",
            "histogram-pf",
            "fastslam1",
            "fastslam2",
            "scan-matching"
        ]
    );
    for r in rows {
        let d = r["dragged_fraction"]
            .as_f64()
            .expect("the recording has true occupancy");
        assert!((0.0..=1.0).contains(&d), "{r}");
        assert!(r["ate_rmse"].as_f64().unwrap() < 0.5, "{r}");
        assert_eq!(
            r["updates"].as_u64(),
            Some(80),
            "one update per depth frame: {r}"
        );
    }
    // The FastSLAMs saw the corner's tags in the colour frames.
    for r in &rows[2..4] {
        assert!(
            r["counts"]["observations_used"].as_u64().unwrap() > 10,
            "{r}"
        );
        assert!(r["counts"]["new_landmarks"].as_u64().unwrap() >= 2, "{r}");
    }
    for name in names {
        assert!(out.path().join(format!("map-{name}.png")).exists());
        assert!(out.path().join(format!("{name}.tum")).exists());
    }
    assert!(out.path().join("trajectory.png").exists());
    // The table names every localizer and the dragged share.
    let table = ok(&rollator(&[
        "eval",
        "--dataset",
        "datasets/corner-dusty",
        "--localizer",
        "fastslam2",
        "--out",
        o,
    ]));
    assert!(
        table.contains("fastslam2") && table.contains("dragged %"),
        "{table}"
    );
}

#[test]
fn a_saved_tag_map_is_used_for_localization_on_the_known_map() {
    let out = tempfile::tempdir().unwrap();
    let tags = out.path().join("tags.toml");
    let t = tags.to_str().unwrap();
    let text = ok(&rollator(&[
        "map",
        "save",
        "--dataset",
        "datasets/corner-dusty",
        "--out",
        t,
    ]));
    assert!(text.contains("wrote"), "{text}");
    let map: rollator::config::TagMap =
        rollator::config::load_toml(&tags).expect("map save writes a valid tags.toml");
    assert!(map.tag.len() >= 2, "{map:?}");
    // The learned tags sit where the world has them (the corner world's file), within 10 cm.
    let world = rollator::sim::world::World::builtin("corner").unwrap();
    let truth = world.surveyed_tags(0.0);
    for tag in &map.tag {
        let t = truth
            .tag
            .iter()
            .find(|s| s.id == tag.id)
            .expect("a real tag id");
        let d = ((tag.position_m[0] - t.position_m[0]).powi(2)
            + (tag.position_m[1] - t.position_m[1]).powi(2))
        .sqrt();
        assert!(d < 0.1, "tag {} is {d} m off", tag.id);
        assert!(tag.observations > 0 && tag.covariance_m2[0] > 0.0);
    }
    // Not overwritten without --overwrite.
    let again = rollator(&[
        "map",
        "save",
        "--dataset",
        "datasets/corner-dusty",
        "--out",
        t,
    ]);
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("--overwrite"));
    // Localization on that map: a configuration naming it, mode = "localization".
    let config = out.path().join("rollator.toml");
    let shipped = std::fs::read_to_string(root().join("rollator.toml")).unwrap();
    let cal = root().join("calibration");
    let text = shipped
        .replace(
            "walker = \"calibration/walker.toml\"",
            &format!(
                "walker = \"{}/walker.toml\"\ntags = \"{}\"",
                cal.display(),
                tags.display()
            ),
        )
        .replace("\"calibration/", &format!("\"{}/", cal.display()))
        .replace("mode = \"mapping\"", "mode = \"localization\"");
    assert!(text.contains("mode = \"localization\""));
    std::fs::write(&config, text).unwrap();
    let v = json(&rollator(&[
        "eval",
        "--dataset",
        "datasets/corner-dusty",
        "--config",
        config.to_str().unwrap(),
        "--localizer",
        "fastslam2",
        "--json",
        "--out",
        out.path().join("eval").to_str().unwrap(),
    ]));
    assert_eq!(v["counts"]["new_landmarks"].as_u64(), Some(0), "{v}");
    assert!(
        v["counts"]["observations_used"].as_u64().unwrap() > 10,
        "{v}"
    );
    assert!(v["ate_rmse"].as_f64().unwrap() < 0.1, "{v}");
    // Without the map, localization mode is refused with the fix in the message.
    let bad = out.path().join("nomap.toml");
    std::fs::write(
        &bad,
        shipped
            .replace("\"calibration/", &format!("\"{}/", cal.display()))
            .replace("mode = \"mapping\"", "mode = \"localization\""),
    )
    .unwrap();
    let r = rollator(&[
        "eval",
        "--dataset",
        "datasets/corner-dusty",
        "--config",
        bad.to_str().unwrap(),
        "--localizer",
        "fastslam2",
        "--out",
        out.path().join("eval2").to_str().unwrap(),
    ]);
    assert!(!r.status.success());
    let e = String::from_utf8_lossy(&r.stderr);
    assert!(e.contains("tags") && e.contains("map save"), "{e}");
}

#[test]
fn map_save_refuses_a_localizer_without_landmarks() {
    let out = tempfile::tempdir().unwrap();
    let r = rollator(&[
        "map",
        "save",
        "--dataset",
        "datasets/corner-dusty",
        "--localizer",
        "dead-reckoning",
        "--out",
        out.path().join("t.toml").to_str().unwrap(),
    ]);
    assert!(!r.status.success());
    assert!(String::from_utf8_lossy(&r.stderr).contains("fastslam"));
}

#[test]
fn run_with_a_shadow_scores_both_localizers_on_one_walk() {
    let out = tempfile::tempdir().unwrap();
    let text = ok(&rollator(&[
        "run",
        "--world",
        "corner",
        "--floor",
        "dusty",
        "--duration",
        "6",
        "--frame-rate",
        "10",
        "--depth-decimation",
        "4",
        "--shadow",
        "fastslam2",
        "--tags",
        "surveyed",
        "--no-record",
        "--out",
        out.path().to_str().unwrap(),
    ]));
    let rows: Vec<&str> = text
        .lines()
        .filter(|l| l.starts_with("dead-reckoning") || l.starts_with("fastslam2"))
        .collect();
    assert_eq!(rows.len(), 2, "{text}");
    assert!(
        rows[0].contains("braking") && rows[1].contains("shadow"),
        "{text}"
    );
    for name in ["dead-reckoning", "fastslam2"] {
        assert!(out.path().join(format!("map-dragged-{name}.png")).exists());
    }
    let bad = rollator(&[
        "run",
        "--shadow",
        "nonsense",
        "--no-record",
        "--out",
        out.path().join("x").to_str().unwrap(),
    ]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("fastslam2"));
}
