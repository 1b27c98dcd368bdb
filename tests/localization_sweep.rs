//! `rollator experiment localization`: short sweeps end to end, their table against their JSON,
//! and a seed's numbers reproduced whatever the thread count.

mod common;

use common::{ok, rollator};
use rollator::config::{LoadedConfig, LocalizerKind};
use rollator::experiment::localization::{report, run, Plan, Report, Sweep, WalkResult};
use rollator::experiment::shard::Shard;
use serde_json::Value;

/// Median (mean of the middle two for an even count) and maximum, computed here on their own.
fn median_and_max(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let n = v.len();
    let median = if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    };
    (median, v[n - 1])
}

/// The summary row of `localizer` in the markdown section of `case` ("## Sweep B, dusty floor").
fn summary_row(md: &str, case: &str, localizer: &str) -> Vec<String> {
    let section = md.split(case).nth(1).expect("the case's section");
    let line = section
        .lines()
        .find(|l| l.starts_with(&format!("| {localizer} |")))
        .expect("the localizer's row");
    line.trim_matches('|')
        .split('|')
        .map(|c| c.trim().to_string())
        .collect()
}

#[test]
fn a_short_sweep_writes_a_table_that_agrees_with_its_json() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let out = ok(&rollator(&[
        "experiment",
        "localization",
        "--sweep",
        "b",
        "--seeds",
        "2",
        "--first-seed",
        "3",
        "--duration",
        "12",
        "--localizers",
        "fastslam2,histogram-pf",
        "--threads",
        "2",
        "--out",
        d,
    ]));
    assert!(out.contains("## Sweep B, dusty floor"), "{out}");
    let md = std::fs::read_to_string(dir.path().join("localization.md")).unwrap();
    let json: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("localization.json")).unwrap(),
    )
    .unwrap();
    // What it cost is apart, so that the results are the same bits on every run.
    assert!(!md.contains("wall") && !md.contains("time median"), "{md}");
    let text = std::fs::read_to_string(dir.path().join("localization.json")).unwrap();
    assert!(!text.contains("wall_s") && !text.contains("localizer_s"));
    let timing: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("localization.timing.json")).unwrap(),
    )
    .unwrap();
    assert!(timing["cases"][0]["walks"][0]["wall_s"].as_f64().unwrap() > 0.0);
    let cost = std::fs::read_to_string(dir.path().join("localization.timing.md")).unwrap();
    assert!(cost.contains("| fastslam2 |"), "{cost}");
    let cases = json["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 1);
    let case = &cases[0];
    assert_eq!(case["name"], "B-dusty");
    assert_eq!(case["controller"], "open-loop");
    let walks = case["walks"].as_array().unwrap();
    let seeds: Vec<u64> = walks.iter().map(|w| w["seed"].as_u64().unwrap()).collect();
    assert_eq!(seeds, vec![3, 4]);
    assert!(dir.path().join(case["picture"].as_str().unwrap()).is_file());
    for name in ["dead-reckoning", "histogram-pf", "fastslam2"] {
        let per_seed = |key: &str| -> Vec<f64> {
            walks
                .iter()
                .map(|w| {
                    let r = w["localizers"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .find(|r| r["localizer"] == name)
                        .unwrap_or_else(|| panic!("{name} on every walk"));
                    r[key].as_f64().unwrap()
                })
                .collect()
        };
        let ate = per_seed("ate_m");
        let dr = {
            let walks_dr: Vec<f64> = walks
                .iter()
                .map(|w| w["localizers"][0]["ate_m"].as_f64().unwrap())
                .collect();
            assert_eq!(walks[0]["localizers"][0]["localizer"], "dead-reckoning");
            walks_dr
        };
        assert!(ate.iter().all(|a| a.is_finite() && *a >= 0.0), "{ate:?}");
        // The ratio is to dead reckoning on the same walk.
        for ((a, d), r) in ate.iter().zip(&dr).zip(per_seed("ratio_to_dr")) {
            assert!((a / d - r).abs() < 1e-9, "{a} {d} {r}");
        }
        let (ate_median, ate_worst) = median_and_max(ate.clone());
        let (drag_median, drag_worst) = median_and_max(per_seed("dragged_fraction"));
        // The JSON's summary from its own per-seed values.
        let s = case["summaries"]
            .as_array()
            .unwrap()
            .iter()
            .find(|s| s["localizer"] == name)
            .unwrap();
        assert!((s["ate_median_m"].as_f64().unwrap() - ate_median).abs() < 1e-12);
        assert!((s["ate_worst_m"].as_f64().unwrap() - ate_worst).abs() < 1e-12);
        // The table's numbers, as printed (3 decimals for metres, 1 for percent).
        let row = summary_row(&md, "## Sweep B, dusty floor", name);
        assert_eq!(row[1], format!("{ate_median:.3}"), "{row:?}");
        assert_eq!(row[2], format!("{ate_worst:.3}"), "{row:?}");
        assert_eq!(row[7], format!("{:.1}", 100.0 * drag_median), "{row:?}");
        assert_eq!(row[8], format!("{:.1}", 100.0 * drag_worst), "{row:?}");
        // Every seed has its row with this localizer's ATE in it.
        for (seed, a) in seeds.iter().zip(&ate) {
            let line = md
                .lines()
                .find(|l| l.starts_with(&format!("| {seed} |")))
                .unwrap();
            assert!(line.contains(&format!("{a:.3} (x")), "{line}");
        }
        // The targets: dead reckoning has none, the others theirs, as a column.
        let targets = &row[10];
        match name {
            "dead-reckoning" => assert_eq!(targets, "-"),
            "fastslam2" => assert!(targets.contains("ATE <= DR/3 every seed"), "{targets}"),
            _ => assert!(targets.contains("ATE < DR every seed"), "{targets}"),
        }
        assert!(
            targets == "-" || targets.contains("PASS") || targets.contains("FAIL"),
            "{targets}"
        );
    }
}

/// Everything but the wall-clock times.
fn numbers(w: &WalkResult) -> WalkResult {
    let mut w = w.clone();
    w.wall_s = 0.0;
    for r in &mut w.localizers {
        r.localizer_s = 0.0;
    }
    w
}

fn sweep(first_seed: u64, seeds: u64, threads: usize) -> Report {
    let loaded = LoadedConfig::builtin();
    let dir = tempfile::tempdir().unwrap();
    let plan = Plan {
        sweeps: vec![Sweep::B],
        seeds,
        first_seed,
        duration_s: Some(8.0),
        localizers: vec![LocalizerKind::FastSlam1, LocalizerKind::HistogramPf],
        decimation: None,
    };
    let lines = run(
        &loaded.run,
        &loaded.calibration,
        &plan,
        Shard::WHOLE,
        threads,
        &rollator::progress::Silent,
    )
    .unwrap();
    report(&plan, "# test", &lines, dir.path()).unwrap()
}

#[test]
fn a_seed_gives_the_same_numbers_alone_or_beside_others_on_any_thread_count() {
    let one_thread = sweep(1, 2, 1);
    let two_threads = sweep(1, 2, 2);
    let alone = sweep(2, 1, 1);
    let (a, b) = (&one_thread.cases[0].walks, &two_threads.cases[0].walks);
    assert_eq!(a.len(), 2);
    for (x, y) in a.iter().zip(b) {
        assert_eq!(numbers(x), numbers(y));
    }
    assert_eq!(numbers(&a[1]), numbers(&alone.cases[0].walks[0]));
    // Different seeds are different walks.
    assert_ne!(a[0].localizers[0].ate_m, a[1].localizers[0].ate_m);
    assert_eq!(
        a[0].localizers
            .iter()
            .map(|r| r.localizer.as_str())
            .collect::<Vec<_>>(),
        vec!["dead-reckoning", "histogram-pf", "fastslam1"]
    );
}
