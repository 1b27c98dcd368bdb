//! OptiOdom (Sousa et al., J Intell Robot Syst 2022): a differential-drive robot's wheel ticks per
//! 50 ms cycle with OptiTrack ground truth, one CSV per run and a metadata CSV per session.
//!
//! Run CSV rows: `time_s, x_gt_m, y_gt_m, theta_gt_rad (unwrapped), odoR_ticks, odoL_ticks`, the ticks
//! counted during the cycle that ends at `time_s`. Metadata rows: a label then values, e.g.
//! `ngear,43.7`, `encRes,64` (ticks per motor revolution), `Li,0.2` (wheel base), `Di,0.084,0.084`
//! (wheel diameters; taken in the run file's column order, right then left).

use crate::config::OdometryCalibration;
use crate::dataset::Trajectory;
use crate::geometry::{pose3_from_pose2, Pose2};
use crate::sensors::EncoderReading;
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    #[error("{file}: {message}")]
    File { file: String, message: String },
    #[error("{file}:{line}: {message}")]
    Line {
        file: String,
        line: usize,
        message: String,
    },
}

/// One run, converted: cumulative counts, ground truth of the axle midpoint, and the robot's odometry.
#[derive(Debug, Clone)]
pub struct ImportedRun {
    pub odometry: OdometryCalibration,
    pub encoders: Vec<EncoderReading>,
    pub ground_truth: Trajectory,
    /// Counts per wheel revolution as the metadata gives them: gear ratio times encoder resolution.
    pub notes: String,
}

fn read(file: &Path) -> Result<String, ImportError> {
    let text = std::fs::read_to_string(file).map_err(|e| ImportError::File {
        file: file.display().to_string(),
        message: format!("cannot read: {e}"),
    })?;
    Ok(text.trim_start_matches('\u{feff}').to_string())
}

/// Parses the session metadata into the robot's odometry calibration.
pub fn parse_metadata(file: &Path, text: &str) -> Result<OdometryCalibration, ImportError> {
    let name = file.display().to_string();
    let mut gear = None;
    let mut resolution = None;
    let mut base = None;
    let mut diameters = None;
    for (i, raw) in text.lines().enumerate() {
        let cells: Vec<&str> = raw.split(',').map(str::trim).collect();
        let nums: Result<Vec<f64>, _> = cells[1..]
            .iter()
            .filter(|c| !c.is_empty())
            .map(|c| c.parse::<f64>())
            .collect();
        let bad = |what: &str| ImportError::Line {
            file: name.clone(),
            line: i + 1,
            message: format!("{what} is not a number"),
        };
        let value = |label: &str| -> Result<f64, ImportError> {
            let v = nums.clone().map_err(|_| bad(label))?;
            v.first()
                .copied()
                .filter(|x| x.is_finite() && *x > 0.0)
                .ok_or_else(|| ImportError::Line {
                    file: name.clone(),
                    line: i + 1,
                    message: format!("{label} needs a positive value"),
                })
        };
        match cells[0] {
            "ngear" => gear = Some(value("ngear")?),
            "encRes" => resolution = Some(value("encRes")?),
            "Li" => base = Some(value("Li")?),
            "Di" => {
                let v = nums.clone().map_err(|_| bad("Di"))?;
                if v.len() != 2 || v.iter().any(|d| !(d.is_finite() && *d > 0.0)) {
                    return Err(ImportError::Line {
                        file: name.clone(),
                        line: i + 1,
                        message: format!(
                            "Di needs two positive wheel diameters, found {}",
                            v.len()
                        ),
                    });
                }
                diameters = Some((v[0], v[1]));
            }
            _ => {}
        }
    }
    let missing = |what: &str| ImportError::File {
        file: name.clone(),
        message: format!("no `{what}` row"),
    };
    let (gear, resolution) = (
        gear.ok_or_else(|| missing("ngear"))?,
        resolution.ok_or_else(|| missing("encRes"))?,
    );
    let base = base.ok_or_else(|| missing("Li"))?;
    let (d_right, d_left) = diameters.ok_or_else(|| missing("Di"))?;
    Ok(OdometryCalibration {
        counts_per_revolution: gear * resolution,
        wheel_diameter_left_m: d_left,
        wheel_diameter_right_m: d_right,
        track_m: base,
        sign_left: 1,
        sign_right: 1,
        counter_bits: 64,
        max_wheel_speed_m_per_s: 2.0,
    })
}

/// Parses one run CSV with its session's odometry calibration.
pub fn parse_run(
    file: &Path,
    text: &str,
    odometry: OdometryCalibration,
) -> Result<ImportedRun, ImportError> {
    let name = file.display().to_string();
    let mut encoders = Vec::new();
    let mut ground_truth = Trajectory::default();
    let (mut left, mut right) = (0i64, 0i64);
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() {
            continue;
        }
        let err = |message: String| ImportError::Line {
            file: name.clone(),
            line: i + 1,
            message,
        };
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        if cells.len() != 6 {
            return Err(err(format!(
                "expected 6 columns `time, x, y, theta, ticks_right, ticks_left`, found {}",
                cells.len()
            )));
        }
        let mut v = [0.0; 4];
        for k in 0..4 {
            v[k] = cells[k]
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    err(format!(
                        "column {} `{}` is not a finite number",
                        k + 1,
                        cells[k]
                    ))
                })?;
        }
        let ticks = |k: usize| {
            cells[k].parse::<i64>().map_err(|_| {
                err(format!(
                    "column {} `{}` is not an integer tick count",
                    k + 1,
                    cells[k]
                ))
            })
        };
        let (tr, tl) = (ticks(4)?, ticks(5)?);
        let t = v[0];
        if let Some(&last) = ground_truth.stamps.last() {
            if t <= last {
                return Err(err(format!("time {t} does not increase (previous {last})")));
            }
        }
        right += tr;
        left += tl;
        encoders.push(EncoderReading { t, left, right });
        ground_truth.push(t, pose3_from_pose2(&Pose2::new(v[1], v[2], v[3])));
    }
    if encoders.len() < 2 {
        return Err(ImportError::File {
            file: name,
            message: "fewer than two rows".into(),
        });
    }
    let notes = format!(
        "Imported from OptiOdom run {} (differential-drive robot, OptiTrack ground truth, 20 Hz). \
         Counts per wheel revolution = gear ratio x encoder resolution.",
        file.file_name().and_then(|n| n.to_str()).unwrap_or("?")
    );
    Ok(ImportedRun {
        odometry,
        encoders,
        ground_truth,
        notes,
    })
}

/// Reads a run and its session metadata from disk.
pub fn read_run(run_csv: &Path, metadata_csv: &Path) -> Result<ImportedRun, ImportError> {
    let odometry = parse_metadata(metadata_csv, &read(metadata_csv)?)?;
    parse_run(run_csv, &read(run_csv)?, odometry)
}

/// Writes an imported run as a recorded dataset (`encoders.txt`, `groundtruth.txt`, `dataset.toml`
/// with the robot's odometry calibration).
pub fn write_dataset(
    run: &ImportedRun,
    dir: &Path,
    overwrite: bool,
) -> Result<crate::dataset::WriteStats, crate::dataset::DatasetError> {
    use crate::dataset::{DatasetConfig, DatasetWriter, GroundTruthBody, WriterOptions};
    use crate::sensors::GroundTruthPose;
    let config = DatasetConfig {
        name: "OptiOdom run".into(),
        notes: run.notes.clone(),
        groundtruth_body: GroundTruthBody::RearAxle,
        odometry: Some(run.odometry.clone()),
        ..DatasetConfig::default()
    };
    let mut w = DatasetWriter::create_with(dir, &config, WriterOptions { overwrite })?;
    for r in &run.encoders {
        w.write_encoder(r)?;
    }
    for (t, pose) in run.ground_truth.stamps.iter().zip(&run.ground_truth.poses) {
        w.write_ground_truth(&GroundTruthPose { t: *t, pose: *pose })?;
    }
    w.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    const META: &str =
        "type,diff,,\nngear,43.7,,\nencRes,64,,\nLi,0.2,,\nDi,0.084,0.085,,\nN,6,,\n";

    #[test]
    fn metadata_gives_fractional_counts_per_revolution() {
        let o = parse_metadata(Path::new("m.csv"), META).unwrap();
        assert!((o.counts_per_revolution - 2796.8).abs() < 1e-9);
        assert_eq!(
            (o.wheel_diameter_right_m, o.wheel_diameter_left_m),
            (0.084, 0.085)
        );
        assert_eq!(o.track_m, 0.2);
    }

    #[test]
    fn ticks_accumulate_into_counts() {
        let o = parse_metadata(Path::new("m.csv"), META).unwrap();
        let run = parse_run(
            Path::new("r.csv"),
            "0,0,0,0,0,0\n0.05,0.01,0,0,13,34\n0.1,0.02,0,0.1,-3,5\n",
            o,
        )
        .unwrap();
        let last = run.encoders.last().unwrap();
        assert_eq!((last.left, last.right), (39, 10));
        assert_eq!(run.ground_truth.len(), 3);
    }

    #[test]
    fn bad_rows_name_file_and_line() {
        let o = parse_metadata(Path::new("m.csv"), META).unwrap();
        let e = parse_run(
            Path::new("r.csv"),
            "0,0,0,0,0,0\n0.05,0.01,0,0,1.5,3\n",
            o.clone(),
        )
        .unwrap_err();
        assert!(e.to_string().starts_with("r.csv:2: column 5 `1.5`"), "{e}");
        let e = parse_run(
            Path::new("r.csv"),
            "0,0,0,0,0,0\n0,0.01,0,0,1,3\n",
            o.clone(),
        )
        .unwrap_err();
        assert!(
            e.to_string()
                .starts_with("r.csv:2: time 0 does not increase"),
            "{e}"
        );
        let e = parse_run(Path::new("r.csv"), "0,0,0,0,0\n", o).unwrap_err();
        assert!(
            e.to_string().starts_with("r.csv:1: expected 6 columns"),
            "{e}"
        );
        let e = parse_metadata(Path::new("m.csv"), "ngear,43.7\nencRes,64\nLi,0.2\n").unwrap_err();
        assert_eq!(e.to_string(), "m.csv: no `Di` row");
        let e = parse_metadata(Path::new("m.csv"), "ngear,x\n").unwrap_err();
        assert!(
            e.to_string().starts_with("m.csv:1: ngear is not a number"),
            "{e}"
        );
    }
}
