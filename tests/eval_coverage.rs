//! `rollator eval` says what it evaluates: a ground truth that ends before the estimate restricts
//! every metric to the covered span, in metrics.json and in a warning; odometry gaps are counted.

use std::path::Path;
use std::process::Command;

/// The shipped kinematic loop (21 s, encoders at 100 Hz) with its ground truth cut at 1010 s and
/// the encoders silent from 1005.0 to 1006.2 s.
fn cut_dataset(dir: &Path) {
    cut(dir, &|t| t <= 1010.0 + 1e-9, &|t| {
        !(t > 1005.0 + 1e-9 && t < 1006.2 - 1e-9)
    });
}

/// The kinematic loop with the lines of each stream kept where `gt` and `enc` say.
fn cut(dir: &Path, gt: &dyn Fn(f64) -> bool, enc: &dyn Fn(f64) -> bool) {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/kinematic-loop");
    std::fs::copy(src.join("dataset.toml"), dir.join("dataset.toml")).unwrap();
    let keep = |file: &str, keep: &dyn Fn(f64) -> bool| {
        let text = std::fs::read_to_string(src.join(file)).unwrap();
        let kept: String = text
            .lines()
            .filter(|l| {
                l.starts_with('#')
                    || l.split_whitespace()
                        .next()
                        .and_then(|t| t.parse::<f64>().ok())
                        .is_some_and(keep)
            })
            .map(|l| format!("{l}\n"))
            .collect();
        std::fs::write(dir.join(file), kept).unwrap();
    };
    keep("groundtruth.txt", gt);
    keep("encoders.txt", enc);
}

fn eval(ds: &Path, out: &Path) -> (serde_json::Value, String) {
    let run = Command::new(env!("CARGO_BIN_EXE_rollator"))
        .args(["eval", "--dataset"])
        .arg(ds)
        .args(["--localizer", "dead-reckoning", "--out"])
        .arg(out)
        .current_dir(ds.parent().unwrap())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr).to_string();
    assert!(run.status.success(), "{stderr}");
    let m = serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap());
    (m.unwrap(), stderr)
}

#[test]
fn eval_says_when_the_odometry_stops_before_the_ground_truth() {
    let tmp = tempfile::tempdir().unwrap();
    let ds = tmp.path().join("short");
    std::fs::create_dir_all(&ds).unwrap();
    cut(&ds, &|_| true, &|t| t <= 1012.0 + 1e-9);
    let (m, stderr) = eval(&ds, &tmp.path().join("eval"));
    let c = &m["coverage"];
    assert!(
        (c["estimate_end_s"].as_f64().unwrap() - 1012.0).abs() < 0.011,
        "{c}"
    );
    assert!(c["truth_end_s"].as_f64().unwrap() > 1021.0, "{c}");
    assert!(
        stderr.contains("estimate ends at 1012.0 s, the ground truth goes on to 1021.2 s"),
        "{stderr}"
    );
    // The whole loop, for comparison: no warning of either kind.
    let full = Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/kinematic-loop");
    let (_, stderr) = eval(&full, &tmp.path().join("full"));
    assert!(!stderr.contains("warning"), "{stderr}");
}

#[test]
fn eval_restricts_the_metrics_to_the_covered_span_and_says_so() {
    let tmp = tempfile::tempdir().unwrap();
    let ds = tmp.path().join("cut");
    std::fs::create_dir_all(&ds).unwrap();
    cut_dataset(&ds);
    let out = tmp.path().join("eval");
    let run = Command::new(env!("CARGO_BIN_EXE_rollator"))
        .args(["eval", "--dataset"])
        .arg(&ds)
        .args(["--localizer", "dead-reckoning", "--out"])
        .arg(&out)
        .current_dir(tmp.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    let c = &m["coverage"];
    let f = c["fraction"].as_f64().unwrap();
    // 10 s of truth over a 21.17 s estimate.
    assert!((f - 10.0 / 21.17).abs() < 0.01, "{c}");
    assert!(
        (c["evaluated_end_s"].as_f64().unwrap() - 1010.0).abs() < 0.011,
        "{c}"
    );
    assert!(c["estimate_end_s"].as_f64().unwrap() > 1021.0, "{c}");
    assert!(stderr.contains("the ground truth covers 47 %"), "{stderr}");
    // The distance is the truth's over the covered span only: the cut file's path length.
    let gt = std::fs::read_to_string(ds.join("groundtruth.txt")).unwrap();
    let xy: Vec<(f64, f64)> = gt
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            let v: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
            (v[1], v[2])
        })
        .collect();
    let length: f64 = xy
        .windows(2)
        .map(|w| (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1))
        .sum();
    let d = m["distance"].as_f64().unwrap();
    assert!((d - length).abs() < 0.01, "{d} vs the cut truth's {length}");
    // The 1.2 s without encoder readings.
    assert!(
        stderr.contains("the odometry has 1 gap over") && stderr.contains("longest 1.20 s"),
        "{stderr}"
    );
}

#[test]
fn gaps_are_intervals_well_over_the_usual_one() {
    use rollator::eval::report::gaps;
    let mut t: Vec<f64> = (0..100).map(|k| k as f64 * 0.01).collect();
    t.extend((0..50).map(|k| 2.0 + k as f64 * 0.01));
    t.extend((0..50).map(|k| 3.0 + k as f64 * 0.01));
    let g = gaps(&t);
    assert_eq!(g.count, 2, "{g:?}");
    assert!((g.longest_s - 1.01).abs() < 1e-9, "{g:?}");
    assert!((g.total_s - (1.01 + 0.51)).abs() < 1e-9, "{g:?}");
    // Evenly spaced: none.
    assert_eq!(gaps(&t[..100]).count, 0);
    assert_eq!(gaps(&[]).count, 0);
}
