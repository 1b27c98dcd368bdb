//! The pipeline run open loop over a recording: the commands it would have sent, logged, and
//! compared with the ones recorded (if the recording braked).

use crate::pipeline::{FaultCounts, FrameInput, Pipeline, PipelineError};
use crate::config::{Calibration, RunConfig};
use crate::dataset::{Dataset, DatasetError, ReadOptions, Record};
use crate::geometry::{pose2_from_pose3, Pose2};
use crate::sensors::{
    AccelSample, BrakeCommand, DepthFrame, EncoderReading, LandmarkObservation, RgbFrame, Time,
};
use serde::Serialize;
use std::io::Write;
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
    #[error("{file}: {message}")]
    Write { file: String, message: String },
    #[error("{0}: holds no depth frames, so there is nothing to brake on")]
    NoDepth(String),
}

/// What a replay found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplaySummary {
    pub dataset: String,
    pub controller: String,
    pub localizer: String,
    pub frames: u64,
    pub braking_frames: u64,
    pub faults: FaultCounts,
    /// Recorded commands compared (matched by time), and how many differ by more than one PWM step.
    pub recorded_compared: usize,
    pub recorded_differing: usize,
}

/// The replay's outputs besides the summary.
pub struct Replay {
    pub pipeline: Pipeline,
    pub commands: Vec<BrakeCommand>,
    /// Rear-axle path as the pipeline estimated it, at each frame.
    pub estimate: Vec<(Time, Pose2)>,
    /// Ground truth, if recorded.
    pub truth: Vec<(Time, Pose2)>,
    pub summary: ReplaySummary,
}

/// Replays `dataset` through the pipeline of `config` (the walker of `calibration`).
pub fn replay(
    dataset: &Dataset,
    config: &RunConfig,
    calibration: &Calibration,
    progress: &dyn crate::progress::Progress,
) -> Result<Replay, ReplayError> {
    if dataset.depth_index().is_empty() {
        return Err(ReplayError::NoDepth(dataset.dir().display().to_string()));
    }
    // Start where the walker's ground truth starts, if it was recorded for the walker's body.
    let start = crate::eval::report::walker_ground_truth(dataset)
        .ok()
        .and_then(|t| t.poses.first())
        .map(pose2_from_pose3)
        .unwrap_or_default();
    let mut pipeline = Pipeline::new(config, calibration, start)?;
    // Colour frames only for a localizer that looks for tags; recorded landmarks always.
    let options = ReadOptions {
        rgb: config.localizer.kind.uses_landmarks(),
        landmarks: true,
        brakes: false,
        ..ReadOptions::default()
    };
    progress.set_length(dataset.depth_index().len() as u64);
    let mut encoders: Vec<EncoderReading> = Vec::new();
    let mut accel: Option<AccelSample> = None;
    let mut pending: Option<DepthFrame> = None;
    let mut rgb: Option<RgbFrame> = None;
    let mut landmarks: Vec<LandmarkObservation> = Vec::new();
    let mut commands = Vec::new();
    let mut estimate = Vec::new();
    let mut truth = Vec::new();
    let mut braking = 0u64;
    let mut run_step = |frame: DepthFrame,
                        encoders: &mut Vec<EncoderReading>,
                        accel: &Option<AccelSample>,
                        rgb: &mut Option<RgbFrame>,
                        landmarks: &mut Vec<LandmarkObservation>,
                        pipeline: &mut Pipeline| {
        let report = pipeline.step(&FrameInput {
            now: frame.t,
            depth: &frame,
            encoders,
            accel: accel.as_ref(),
            rgb: rgb.as_ref(),
            landmarks,
        });
        encoders.clear();
        landmarks.clear();
        // A colour frame is used once.
        *rgb = None;
        if report.command.left.max(report.command.right) > 0.05 {
            braking += 1;
        }
        commands.push(report.command);
        estimate.push((frame.t, report.pose));
        progress.inc(1);
    };
    for record in dataset.records_with(options) {
        let record = record?;
        // A frame is processed once the accelerometer sample of its instant (or anything later)
        // has been read, as the walker would.
        if let Some(f) = &pending {
            let same_accel = matches!(&record, Record::Accel(a) if a.t == f.t);
            if same_accel || record.t() > f.t {
                if let Record::Accel(a) = &record {
                    if a.t == f.t {
                        accel = Some(*a);
                    }
                }
                let f = pending.take().unwrap_or_else(|| unreachable!());
                run_step(
                    f,
                    &mut encoders,
                    &accel,
                    &mut rgb,
                    &mut landmarks,
                    &mut pipeline,
                );
            }
        }
        match record {
            Record::Encoder(r) => encoders.push(r),
            Record::Accel(a) => accel = Some(a),
            Record::Depth(f) => pending = Some(f),
            Record::Rgb(f) => rgb = Some(f),
            Record::Landmark(l) => landmarks.push(l),
            Record::GroundTruth(g) => truth.push((g.t, pose2_from_pose3(&g.pose))),
            _ => {}
        }
    }
    if let Some(f) = pending.take() {
        run_step(
            f,
            &mut encoders,
            &accel,
            &mut rgb,
            &mut landmarks,
            &mut pipeline,
        );
    }
    let steps = dataset.config().brake_pwm_steps as f64;
    let (compared, differing) = compare(&commands, dataset.brake_commands(), steps);
    let summary = ReplaySummary {
        dataset: dataset.dir().display().to_string(),
        controller: config.control.controller.name().into(),
        localizer: pipeline.localizer().name().into(),
        frames: pipeline.steps(),
        braking_frames: braking,
        faults: pipeline.faults(),
        recorded_compared: compared,
        recorded_differing: differing,
    };
    Ok(Replay {
        pipeline,
        commands,
        estimate,
        truth,
        summary,
    })
}

/// Pairs replayed and recorded commands at the same instant (within 0.5 ms) and counts those
/// more than one PWM step apart.
fn compare(replayed: &[BrakeCommand], recorded: &[BrakeCommand], steps: f64) -> (usize, usize) {
    let (mut compared, mut differing) = (0, 0);
    let mut j = 0;
    for c in replayed {
        while j < recorded.len() && recorded[j].t < c.t - 5e-4 {
            j += 1;
        }
        if let Some(r) = recorded.get(j) {
            if (r.t - c.t).abs() <= 5e-4 {
                compared += 1;
                let step = |d: f64| (d * steps).round();
                if (step(c.left) - step(r.left)).abs() > 1.0
                    || (step(c.right) - step(r.right)).abs() > 1.0
                {
                    differing += 1;
                }
            }
        }
    }
    (compared, differing)
}

/// Writes the replayed commands in the dataset's `brakes.txt` format (PWM counts).
pub fn write_commands(
    file: &Path,
    commands: &[BrakeCommand],
    steps: u32,
) -> Result<(), ReplayError> {
    let err = |e: std::io::Error| ReplayError::Write {
        file: file.display().to_string(),
        message: e.to_string(),
    };
    let mut f = std::io::BufWriter::new(std::fs::File::create(file).map_err(err)?);
    writeln!(
        f,
        "# brake commands of a replay: timestamp left_pwm right_pwm (full scale {steps})"
    )
    .map_err(err)?;
    for c in commands {
        let pwm = |d: f64| (d.clamp(0.0, 1.0) * steps as f64).round() as u32;
        writeln!(f, "{:.6} {} {}", c.t, pwm(c.left), pwm(c.right)).map_err(err)?;
    }
    f.flush().map_err(err)
}
