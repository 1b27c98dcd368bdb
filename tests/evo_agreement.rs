//! Agreement with evo on the TUM fr1/xyz files in `shared/data/evo/` (see its PROVENANCE.txt).
//!
//! Expected values come from evo 1.38.1 (`pip install evo`, Python 3.11, numpy 2.4), each command
//! run in the data folder; the statistics were read at full precision from `stats.json` in the
//! `--save_results` zip, and `matched` is the length of its `error_array.npy` (associated poses
//! for evo_ape, pose pairs for evo_rpe). All evo defaults apply otherwise (t_max_diff 0.01 s,
//! trans_part, delta 1 frame, consecutive pairs, delta_tol 0.1, pairs from the estimate).
//!
//! The data folder sits beside the crate (`../shared/data/evo` from the manifest directory,
//! also in CI's clone); when it is missing the tests print why and pass without checking.

mod skip;

use rollator::dataset::{read_tum_trajectory, Trajectory};
use rollator::eval::{
    ape, rpe, Alignment, ApeOptions, DeltaUnit, ErrorStats, RpeOptions, RpeRelation,
};
use std::path::PathBuf;
use std::process::Command;

const GT: &str = "freiburg1_xyz-groundtruth.txt";
const EST: &str = "freiburg1_xyz-rgbdslam.txt";
const DRIFT: &str = "freiburg1_xyz-rgbdslam_drift.txt";

/// Metres for translations, degrees for angles: both are compared to this.
const TOL: f64 = 1e-6;

enum Metric {
    Ape,
    /// evo_ape with reference and estimate swapped (the estimate file given as reference).
    ApeSwapped,
    Rpe,
}

enum Options {
    Ape(ApeOptions),
    Rpe(RpeOptions),
}

struct Expected {
    rmse: f64,
    mean: f64,
    median: f64,
    std: f64,
    min: f64,
    max: f64,
    sse: f64,
    matched: usize,
}

struct Case {
    name: &'static str,
    metric: Metric,
    estimate: &'static str,
    options: Options,
    /// The same options for `rollator ate|rpe`.
    cli: &'static [&'static str],
    expected: Expected,
}

fn data_dir() -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/evo");
    if dir.join(GT).is_file() {
        Some(dir)
    } else {
        skip::skip(&format!(
            "evo test data not found at {} (expected a copy of shared/ beside the crate)",
            dir.display()
        ));
        None
    }
}

fn check(name: &str, how: &str, got: &ErrorStats, want: &Expected) {
    let pairs = [
        ("rmse", got.rmse, want.rmse),
        ("mean", got.mean, want.mean),
        ("median", got.median, want.median),
        ("std", got.std, want.std),
        ("min", got.min, want.min),
        ("max", got.max, want.max),
        ("sse", got.sse, want.sse),
    ];
    for (key, g, w) in pairs {
        assert!(
            (g - w).abs() <= TOL,
            "{name} ({how}): {key} = {g}, evo says {w}"
        );
    }
    assert_eq!(got.matched, want.matched, "{name} ({how}): matched");
}

#[test]
fn library_agrees_with_evo() {
    let Some(dir) = data_dir() else { return };
    let load = |f: &str| -> Trajectory { read_tum_trajectory(&dir.join(f)).unwrap() };
    let gt = load(GT);
    for case in cases() {
        let est = load(case.estimate);
        let stats = match (&case.metric, &case.options) {
            (Metric::Ape, Options::Ape(o)) => ape(&gt, &est, o),
            (Metric::ApeSwapped, Options::Ape(o)) => ape(&est, &gt, o),
            (Metric::Rpe, Options::Rpe(o)) => rpe(&gt, &est, o),
            _ => unreachable!("case {} mixes metric and options", case.name),
        }
        .unwrap_or_else(|e| panic!("{}: {e}", case.name));
        check(case.name, "library", &stats, &case.expected);
    }
}

#[test]
fn cli_agrees_with_evo() {
    let Some(dir) = data_dir() else { return };
    for case in cases() {
        let (sub, reference, estimate) = match case.metric {
            Metric::Ape => ("ate", GT, case.estimate),
            Metric::ApeSwapped => ("ate", case.estimate, GT),
            Metric::Rpe => ("rpe", GT, case.estimate),
        };
        let out = Command::new(env!("CARGO_BIN_EXE_rollator"))
            .arg(sub)
            .arg(dir.join(reference))
            .arg(dir.join(estimate))
            .args(case.cli)
            .arg("--json")
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}: {}",
            case.name,
            String::from_utf8_lossy(&out.stderr)
        );
        let stdout = String::from_utf8(out.stdout).unwrap();
        assert_eq!(stdout.lines().count(), 1, "{}: one JSON line", case.name);
        let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
        let obj = v.as_object().unwrap();
        let mut keys: Vec<&str> = obj.keys().map(|k| k.as_str()).collect();
        keys.sort_unstable();
        assert_eq!(
            keys,
            ["matched", "max", "mean", "median", "min", "rmse", "sse", "std"]
        );
        let f = |k: &str| obj[k].as_f64().unwrap();
        let got = ErrorStats {
            rmse: f("rmse"),
            mean: f("mean"),
            median: f("median"),
            std: f("std"),
            min: f("min"),
            max: f("max"),
            sse: f("sse"),
            matched: obj["matched"].as_u64().unwrap() as usize,
        };
        check(case.name, "cli", &got, &case.expected);
    }
}

#[test]
fn cli_reports_bad_input_without_panicking() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty.txt");
    std::fs::write(&empty, "# nothing\n").unwrap();
    let bad = dir.path().join("bad.txt");
    std::fs::write(&bad, "1 0 0 0 0 0 0 1\n2 0 0 0 0 0 1\n").unwrap();
    let far = dir.path().join("far.txt");
    std::fs::write(&far, "1000 0 0 0 0 0 0 1\n1001 1 0 0 0 0 0 1\n").unwrap();
    let two = dir.path().join("two.txt");
    std::fs::write(&two, "1 0 0 0 0 0 0 1\n2 1 0 0 0 0 0 1\n").unwrap();
    let run = |args: &[&std::path::Path], extra: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_rollator"))
            .args(args)
            .args(extra)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(1), "{args:?} {extra:?}");
        String::from_utf8(out.stderr).unwrap()
    };
    let sub = |s: &'static str| std::path::Path::new(s);
    let e = run(&[sub("ate"), &two, &empty], &[]);
    assert!(e.contains("empty.txt") && e.contains("no poses"), "{e}");
    let e = run(&[sub("rpe"), &bad, &two], &[]);
    assert!(e.contains("bad.txt:2:"), "{e}");
    let e = run(&[sub("ate"), &two, &far], &[]);
    assert!(e.contains("no matching timestamps"), "{e}");
    let e = run(&[sub("ate"), &two, &two], &["--align", "se3"]);
    assert!(e.contains("at least 3"), "{e}");
    let e = run(&[sub("rpe"), &two, &two], &["--delta", "5"]);
    assert!(e.contains("no pose pairs"), "{e}");
    let e = run(&[sub("ate"), &two, &dir.path().join("missing.txt")], &[]);
    assert!(e.contains("missing.txt"), "{e}");
}

fn cases() -> Vec<Case> {
    vec![
        // `evo_ape tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt --save_results ape_plain.zip --no_warnings` (m)
        Case {
            name: "ape_plain",
            metric: Metric::Ape,
            estimate: EST,
            options: Options::Ape(ApeOptions {
                ..ApeOptions::default()
            }),
            cli: &[],
            expected: Expected {
                rmse: 0.020079418378506592,
                mean: 0.01806251843069654,
                median: 0.016517756173282168,
                std: 0.008770887660884508,
                min: 0.0012561023047507462,
                max: 0.04328943388403233,
                sse: 0.31649868829899996,
                matched: 785,
            },
        },
        // `evo_ape tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt -a --save_results ape_a.zip --no_warnings` (m)
        Case {
            name: "ape_a",
            metric: Metric::Ape,
            estimate: EST,
            options: Options::Ape(ApeOptions {
                alignment: Alignment::Se3,
                ..ApeOptions::default()
            }),
            cli: &["--align", "se3"],
            expected: Expected {
                rmse: 0.013470088849733695,
                mean: 0.012024498709110232,
                median: 0.011183186775061079,
                std: 0.006070809205890624,
                min: 0.0009550461813178077,
                max: 0.03475954589500904,
                sse: 0.14243298549148023,
                matched: 785,
            },
        },
        // `evo_ape tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt -as --save_results ape_as.zip --no_warnings` (m)
        Case {
            name: "ape_as",
            metric: Metric::Ape,
            estimate: EST,
            options: Options::Ape(ApeOptions {
                alignment: Alignment::Sim3,
                ..ApeOptions::default()
            }),
            cli: &["--align", "sim3"],
            expected: Expected {
                rmse: 0.013389384904168217,
                mean: 0.011986889624888907,
                median: 0.011133899090810867,
                std: 0.005965744315062322,
                min: 0.000732706705229504,
                max: 0.03484614485226119,
                sse: 0.14073136806789466,
                matched: 785,
            },
        },
        // `evo_ape tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam_drift.txt -a --save_results ape_drift_a.zip --no_warnings` (m)
        Case {
            name: "ape_drift_a",
            metric: Metric::Ape,
            estimate: DRIFT,
            options: Options::Ape(ApeOptions {
                alignment: Alignment::Se3,
                ..ApeOptions::default()
            }),
            cli: &["--align", "se3"],
            expected: Expected {
                rmse: 0.013470118951368277,
                mean: 0.01202451606220223,
                median: 0.011183137957357257,
                std: 0.006070841624836825,
                min: 0.0009555203012451527,
                max: 0.034759897174092724,
                sse: 0.1424336220827485,
                matched: 785,
            },
        },
        // `evo_ape tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam_drift.txt --save_results ape_drift_plain.zip --no_warnings` (m)
        Case {
            name: "ape_drift_plain",
            metric: Metric::Ape,
            estimate: DRIFT,
            options: Options::Ape(ApeOptions {
                ..ApeOptions::default()
            }),
            cli: &[],
            expected: Expected {
                rmse: 0.1341854204892675,
                mean: 0.12298561737556277,
                median: 0.12653056052590608,
                std: 0.053668100307661386,
                min: 0.0012561023047507462,
                max: 0.249332053412713,
                sse: 14.134495751427,
                matched: 785,
            },
        },
        // `evo_ape tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt -a --t_max_diff 0.003 --save_results ape_maxdiff.zip --no_warnings` (m)
        Case {
            name: "ape_maxdiff",
            metric: Metric::Ape,
            estimate: EST,
            options: Options::Ape(ApeOptions {
                alignment: Alignment::Se3,
                max_diff: 0.003,
                ..ApeOptions::default()
            }),
            cli: &["--align", "se3", "--max-diff", "0.003"],
            expected: Expected {
                rmse: 0.012786903954034581,
                mean: 0.011422961265331957,
                median: 0.010752452187415827,
                std: 0.005746378743211326,
                min: 0.0012112610877969342,
                max: 0.033296015904914135,
                sse: 0.07750132863388026,
                matched: 474,
            },
        },
        // `evo_ape tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt -a --t_offset 0.02 --save_results ape_offset.zip --no_warnings` (m)
        Case {
            name: "ape_offset",
            metric: Metric::Ape,
            estimate: EST,
            options: Options::Ape(ApeOptions {
                alignment: Alignment::Se3,
                offset: 0.02,
                ..ApeOptions::default()
            }),
            cli: &["--align", "se3", "--offset", "0.02"],
            expected: Expected {
                rmse: 0.014212142939274095,
                mean: 0.012841582827223051,
                median: 0.011595095161844841,
                std: 0.006089232908825911,
                min: 0.0016569241798607092,
                max: 0.03866354755858666,
                sse: 0.15855823043719142,
                matched: 785,
            },
        },
        // `evo_ape tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt --t_offset -0.015 --t_max_diff 0.02 --save_results ape_offset_neg.zip --no_warnings` (m)
        Case {
            name: "ape_offset_neg",
            metric: Metric::Ape,
            estimate: EST,
            options: Options::Ape(ApeOptions {
                offset: -0.015,
                max_diff: 0.02,
                ..ApeOptions::default()
            }),
            cli: &["--offset", "-0.015", "--max-diff", "0.02"],
            expected: Expected {
                rmse: 0.021263339263413998,
                mean: 0.019404816929186542,
                median: 0.017625527938470883,
                std: 0.008693829799104583,
                min: 0.0017776653228321713,
                max: 0.0459067114156526,
                sse: 0.35537386295200013,
                matched: 786,
            },
        },
        // `evo_ape tum freiburg1_xyz-rgbdslam.txt freiburg1_xyz-groundtruth.txt -a --t_offset 0.02 --save_results ape_swapped.zip --no_warnings` (m)
        Case {
            name: "ape_swapped",
            metric: Metric::ApeSwapped,
            estimate: EST,
            options: Options::Ape(ApeOptions {
                alignment: Alignment::Se3,
                offset: 0.02,
                ..ApeOptions::default()
            }),
            cli: &["--align", "se3", "--offset", "0.02"],
            expected: Expected {
                rmse: 0.015718527987506326,
                mean: 0.0138601460035385,
                median: 0.012148889388454827,
                std: 0.007414072757574979,
                min: 0.0005427501985510882,
                max: 0.038073129594063754,
                sse: 0.1939516158438055,
                matched: 785,
            },
        },
        // `evo_rpe tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt --save_results rpe_default.zip --no_warnings` (m)
        Case {
            name: "rpe_default",
            metric: Metric::Rpe,
            estimate: EST,
            options: Options::Rpe(RpeOptions {
                ..RpeOptions::default()
            }),
            cli: &[],
            expected: Expected {
                rmse: 0.0057643708489283196,
                mean: 0.004815609470203964,
                median: 0.004138857799364448,
                std: 0.0031682608343468967,
                min: 0.00017106115346223795,
                max: 0.020865814532329833,
                sse: 0.02605072948663608,
                matched: 784,
            },
        },
        // `evo_rpe tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt --delta 1 --delta_unit f --save_results rpe_f1.zip --no_warnings` (m)
        Case {
            name: "rpe_f1",
            metric: Metric::Rpe,
            estimate: EST,
            options: Options::Rpe(RpeOptions {
                delta: 1.0,
                unit: DeltaUnit::Frames,
                ..RpeOptions::default()
            }),
            cli: &["--delta", "1", "--unit", "frames"],
            expected: Expected {
                rmse: 0.0057643708489283196,
                mean: 0.004815609470203964,
                median: 0.004138857799364448,
                std: 0.0031682608343468967,
                min: 0.00017106115346223795,
                max: 0.020865814532329833,
                sse: 0.02605072948663608,
                matched: 784,
            },
        },
        // `evo_rpe tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt --delta 10 --save_results rpe_f10.zip --no_warnings` (m)
        Case {
            name: "rpe_f10",
            metric: Metric::Rpe,
            estimate: EST,
            options: Options::Rpe(RpeOptions {
                delta: 10.0,
                ..RpeOptions::default()
            }),
            cli: &["--delta", "10"],
            expected: Expected {
                rmse: 0.014610132023888814,
                mean: 0.012477076968475893,
                median: 0.01198123406069973,
                std: 0.007601217539196592,
                min: 0.0010349715017425696,
                max: 0.04315386173025512,
                sse: 0.016649564704925995,
                matched: 78,
            },
        },
        // `evo_rpe tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt --delta 10 --all_pairs --save_results rpe_f10_all.zip --no_warnings` (m)
        Case {
            name: "rpe_f10_all",
            metric: Metric::Rpe,
            estimate: EST,
            options: Options::Rpe(RpeOptions {
                delta: 10.0,
                all_pairs: true,
                ..RpeOptions::default()
            }),
            cli: &["--delta", "10", "--all-pairs"],
            expected: Expected {
                rmse: 0.014040675998645391,
                mean: 0.012023417812303877,
                median: 0.010939370434006718,
                std: 0.007251069342497739,
                min: 0.0003677461322003541,
                max: 0.048023289418413516,
                sse: 0.15278395143667597,
                matched: 775,
            },
        },
        // `evo_rpe tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt --all_pairs --save_results rpe_all.zip --no_warnings` (m)
        Case {
            name: "rpe_all",
            metric: Metric::Rpe,
            estimate: EST,
            options: Options::Rpe(RpeOptions {
                all_pairs: true,
                ..RpeOptions::default()
            }),
            cli: &["--all-pairs"],
            expected: Expected {
                rmse: 0.0057643708489283196,
                mean: 0.004815609470203964,
                median: 0.004138857799364448,
                std: 0.0031682608343468967,
                min: 0.00017106115346223795,
                max: 0.020865814532329833,
                sse: 0.02605072948663608,
                matched: 784,
            },
        },
        // `evo_rpe tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt --delta 0.5 --delta_unit m --save_results rpe_m05.zip --no_warnings` (m)
        Case {
            name: "rpe_m05",
            metric: Metric::Rpe,
            estimate: EST,
            options: Options::Rpe(RpeOptions {
                delta: 0.5,
                unit: DeltaUnit::Metres,
                ..RpeOptions::default()
            }),
            cli: &["--delta", "0.5", "--unit", "m"],
            expected: Expected {
                rmse: 0.024082163184780864,
                mean: 0.02258047779477844,
                median: 0.022975397758791517,
                std: 0.008370938192217913,
                min: 0.0046187198816563845,
                max: 0.03411456190509985,
                sse: 0.00985915992219305,
                matched: 17,
            },
        },
        // `evo_rpe tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt --delta 0.5 --delta_unit m --all_pairs --save_results rpe_m05_all.zip --no_warnings` (m)
        Case {
            name: "rpe_m05_all",
            metric: Metric::Rpe,
            estimate: EST,
            options: Options::Rpe(RpeOptions {
                delta: 0.5,
                unit: DeltaUnit::Metres,
                all_pairs: true,
                ..RpeOptions::default()
            }),
            cli: &["--delta", "0.5", "--unit", "m", "--all-pairs"],
            expected: Expected {
                rmse: 0.024810984195724677,
                mean: 0.02237105588401724,
                median: 0.02155032437995567,
                std: 0.01072943593087154,
                min: 0.001112224334018876,
                max: 0.053936854996186855,
                sse: 0.42906270092206833,
                matched: 697,
            },
        },
        // `evo_rpe tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt -r angle_deg --save_results rpe_angle.zip --no_warnings` (deg)
        Case {
            name: "rpe_angle",
            metric: Metric::Rpe,
            estimate: EST,
            options: Options::Rpe(RpeOptions {
                relation: RpeRelation::AngleDeg,
                ..RpeOptions::default()
            }),
            cli: &["--relation", "angle-deg"],
            expected: Expected {
                rmse: 0.35361316104479856,
                mean: 0.3003065811400405,
                median: 0.262138999669449,
                std: 0.186703575188251,
                min: 0.016937143523711364,
                max: 1.6332960623334578,
                sse: 98.0331378486502,
                matched: 784,
            },
        },
        // `evo_rpe tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt -r angle_deg --delta 10 --save_results rpe_angle_f10.zip --no_warnings` (deg)
        Case {
            name: "rpe_angle_f10",
            metric: Metric::Rpe,
            estimate: EST,
            options: Options::Rpe(RpeOptions {
                relation: RpeRelation::AngleDeg,
                delta: 10.0,
                ..RpeOptions::default()
            }),
            cli: &["--relation", "angle-deg", "--delta", "10"],
            expected: Expected {
                rmse: 0.7015713582109033,
                mean: 0.6287920052513383,
                median: 0.5967202092589023,
                std: 0.3111639194924321,
                min: 0.060135804037286744,
                max: 1.593852916721274,
                sse: 38.39178491162755,
                matched: 78,
            },
        },
        // `evo_rpe tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt -r angle_deg --delta 0.5 --delta_unit m --save_results rpe_angle_m05.zip --no_warnings` (deg)
        Case {
            name: "rpe_angle_m05",
            metric: Metric::Rpe,
            estimate: EST,
            options: Options::Rpe(RpeOptions {
                relation: RpeRelation::AngleDeg,
                delta: 0.5,
                unit: DeltaUnit::Metres,
                ..RpeOptions::default()
            }),
            cli: &["--relation", "angle-deg", "--delta", "0.5", "--unit", "m"],
            expected: Expected {
                rmse: 0.909862286462742,
                mean: 0.8597772169525464,
                median: 0.7733993776850331,
                std: 0.29771213871211694,
                min: 0.4897545488820218,
                max: 1.450724105405168,
                sse: 14.073439465562549,
                matched: 17,
            },
        },
        // `evo_rpe tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt -a --save_results rpe_a.zip --no_warnings` (m)
        Case {
            name: "rpe_a",
            metric: Metric::Rpe,
            estimate: EST,
            options: Options::Rpe(RpeOptions {
                alignment: Alignment::Se3,
                ..RpeOptions::default()
            }),
            cli: &["--align", "se3"],
            expected: Expected {
                rmse: 0.005764370848928318,
                mean: 0.004815609470203963,
                median: 0.0041388577993644255,
                std: 0.003168260834346895,
                min: 0.00017106115346215636,
                max: 0.020865814532330103,
                sse: 0.02605072948663607,
                matched: 784,
            },
        },
        // `evo_rpe tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt -as --delta 10 --save_results rpe_as_f10.zip --no_warnings` (m)
        Case {
            name: "rpe_as_f10",
            metric: Metric::Rpe,
            estimate: EST,
            options: Options::Rpe(RpeOptions {
                alignment: Alignment::Sim3,
                delta: 10.0,
                ..RpeOptions::default()
            }),
            cli: &["--align", "sim3", "--delta", "10"],
            expected: Expected {
                rmse: 0.014635713150242745,
                mean: 0.012439116047975457,
                median: 0.011636528292054658,
                std: 0.00771184098391479,
                min: 0.0009622384346592576,
                max: 0.043801495151149956,
                sse: 0.016707919754462695,
                matched: 78,
            },
        },
        // `evo_rpe tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt --t_max_diff 0.003 --save_results rpe_maxdiff.zip --no_warnings` (m)
        Case {
            name: "rpe_maxdiff",
            metric: Metric::Rpe,
            estimate: EST,
            options: Options::Rpe(RpeOptions {
                max_diff: 0.003,
                ..RpeOptions::default()
            }),
            cli: &["--max-diff", "0.003"],
            expected: Expected {
                rmse: 0.006790333338742535,
                mean: 0.0055256851700346415,
                median: 0.004517367412723809,
                std: 0.003946571962209427,
                min: 0.0001920445226976919,
                max: 0.025776276007467278,
                sse: 0.021809380500635734,
                matched: 473,
            },
        },
        // `evo_rpe tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt --t_offset 0.02 --save_results rpe_offset.zip --no_warnings` (m)
        Case {
            name: "rpe_offset",
            metric: Metric::Rpe,
            estimate: EST,
            options: Options::Rpe(RpeOptions {
                offset: 0.02,
                ..RpeOptions::default()
            }),
            cli: &["--offset", "0.02"],
            expected: Expected {
                rmse: 0.005802800497125663,
                mean: 0.0048506289906935125,
                median: 0.004075128141283059,
                std: 0.0031849477239172213,
                min: 0.0001097701783326682,
                max: 0.021135884239614874,
                sse: 0.026399234989802407,
                matched: 784,
            },
        },
        // `evo_rpe tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam_drift.txt --delta 10 --save_results rpe_drift_f10.zip --no_warnings` (m)
        Case {
            name: "rpe_drift_f10",
            metric: Metric::Rpe,
            estimate: DRIFT,
            options: Options::Rpe(RpeOptions {
                delta: 10.0,
                ..RpeOptions::default()
            }),
            cli: &["--delta", "10"],
            expected: Expected {
                rmse: 0.014610204865928473,
                mean: 0.012477149967223933,
                median: 0.011981155107012306,
                std: 0.007601237722884596,
                min: 0.0010352509549263636,
                max: 0.04315450502853489,
                sse: 0.0166497307255032,
                matched: 78,
            },
        },
        // `evo_rpe tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam_drift.txt -r angle_deg --delta 5 --all_pairs --save_results rpe_drift_angle_all.zip --no_warnings` (deg)
        Case {
            name: "rpe_drift_angle_all",
            metric: Metric::Rpe,
            estimate: DRIFT,
            options: Options::Rpe(RpeOptions {
                relation: RpeRelation::AngleDeg,
                delta: 5.0,
                all_pairs: true,
                ..RpeOptions::default()
            }),
            cli: &["--relation", "angle-deg", "--delta", "5", "--all-pairs"],
            expected: Expected {
                rmse: 0.5695189507367341,
                mean: 0.4932649952920644,
                median: 0.4449154651838195,
                std: 0.2846778524363815,
                min: 0.030357031484971105,
                max: 1.878986419491492,
                sse: 252.994431493651,
                matched: 780,
            },
        },
        // `evo_rpe tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam_drift.txt --delta 0.5 --delta_unit m -a --save_results rpe_drift_m05_a.zip --no_warnings` (m)
        Case {
            name: "rpe_drift_m05_a",
            metric: Metric::Rpe,
            estimate: DRIFT,
            options: Options::Rpe(RpeOptions {
                delta: 0.5,
                unit: DeltaUnit::Metres,
                alignment: Alignment::Se3,
                ..RpeOptions::default()
            }),
            cli: &["--delta", "0.5", "--unit", "m", "--align", "se3"],
            expected: Expected {
                rmse: 0.02408233119973446,
                mean: 0.022580627574162654,
                median: 0.022975908426404134,
                std: 0.008371017523017688,
                min: 0.004618349073132336,
                max: 0.034114987311738725,
                sse: 0.009859297492232966,
                matched: 17,
            },
        },
    ]
}
