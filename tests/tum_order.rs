//! `rollator ate` and `rpe` read TUM files as evo reads them: in file order, a timestamp repeated
//! or going back included (files from other people's tools do both), and give evo's numbers.
//!
//! The files are made from `shared/data/evo/` (TUM fr1/xyz, see its PROVENANCE.txt): the ground
//! truth with line 301's stamp repeated on an extra line (its x 2 mm off), as TUM's fr2/desk
//! ground truth repeats one; the drifting estimate with lines 10-11, 60-61, ... swapped, so its
//! stamps go back 16 times. Expected values: evo 1.38.1 (`pip install evo`) through its Python
//! API at full precision (`sync.associate_trajectories`, max_diff 0.01; `metrics.APE`
//! translation part, unaligned and `align(correct_scale=False)`; `metrics.RPE` delta 1 frame);
//! `evo_ape tum gt est [-a]` and `evo_rpe tum gt est` print the same to 6 decimals.

mod skip;

use std::path::{Path, PathBuf};
use std::process::Command;

fn data_dir() -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/evo");
    dir.join("freiburg1_xyz-groundtruth.txt")
        .exists()
        .then_some(dir)
}

fn poses(file: &Path) -> Vec<String> {
    std::fs::read_to_string(file)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| format!("{l}\n"))
        .collect()
}

fn make_files(data: &Path, out: &Path) -> (PathBuf, PathBuf) {
    let gt = poses(&data.join("freiburg1_xyz-groundtruth.txt"));
    let mut repeated: Vec<&str> = gt[300].split_whitespace().collect();
    let x = format!("{}", repeated[1].parse::<f64>().unwrap() + 0.002);
    repeated[1] = &x;
    let mut gt2 = gt[..301].to_vec();
    gt2.push(repeated.join(" ") + "\n");
    gt2.extend_from_slice(&gt[301..]);
    let mut est = poses(&data.join("freiburg1_xyz-rgbdslam_drift.txt"));
    let mut k = 10;
    while k + 1 < est.len() {
        est.swap(k, k + 1);
        k += 50;
    }
    let (g, e) = (out.join("gt_repeat.txt"), out.join("est_back.txt"));
    std::fs::write(&g, gt2.concat()).unwrap();
    std::fs::write(&e, est.concat()).unwrap();
    (g, e)
}

fn rollator(args: &[&str]) -> (serde_json::Value, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_rollator"))
        .args(args)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "rollator {args:?}: {stderr}");
    (serde_json::from_slice(&out.stdout).unwrap(), stderr)
}

#[test]
fn repeated_and_backward_stamps_give_evos_numbers() {
    let Some(data) = data_dir() else {
        skip::skip("../shared/data/evo is missing, evo agreement on unordered files not checked");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let (gt, est) = make_files(&data, dir.path());
    let (gt, est) = (gt.to_str().unwrap(), est.to_str().unwrap());
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1e-3);
    let (ate, notes) = rollator(&["ate", gt, est, "--json"]);
    assert!(
        close(ate["rmse"].as_f64().unwrap(), 0.1341854204892675),
        "{ate}"
    );
    assert_eq!(ate["matched"], 785);
    assert!(
        notes.contains("1 timestamps repeat the previous one and 0 go back (first at line 302)")
            && notes
                .contains("0 timestamps repeat the previous one and 16 go back (first at line 12)"),
        "{notes}"
    );
    let (aligned, _) = rollator(&["ate", gt, est, "--align", "se3", "--json"]);
    assert!(
        close(aligned["rmse"].as_f64().unwrap(), 0.013470118951368276),
        "{aligned}"
    );
    let (rpe, _) = rollator(&["rpe", gt, est, "--json"]);
    assert!(
        close(rpe["rmse"].as_f64().unwrap(), 0.005867085238495223),
        "{rpe}"
    );
}

#[test]
fn a_recorded_datasets_ground_truth_must_still_increase() {
    let text = "1.0 0 0 0 0 0 0 1\n1.0 0 0 0 0 0 0 1\n";
    let strict = rollator::dataset::parse_tum_trajectory(Path::new("gt.txt"), text);
    assert!(strict.unwrap_err().to_string().contains("gt.txt:2"));
    let (t, order) = rollator::dataset::parse_tum_as_recorded(Path::new("gt.txt"), text).unwrap();
    assert_eq!(
        (
            t.stamps.len(),
            order.repeated,
            order.backwards,
            order.first_line
        ),
        (2, 1, 0, Some(2))
    );
}
