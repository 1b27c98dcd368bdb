//! The pipeline run open loop over a recording, through the one loop: the commands it would have
//! sent, logged, and compared with the ones recorded (if the recording braked).

use crate::config::{Calibration, RunConfig};
use crate::dataset::{Dataset, DatasetError, DatasetSource, ReadOptions};
use crate::geometry::{pose2_from_pose3, Pose2};
use crate::pipeline::{
    drive, DriveOptions, FaultCounts, Flow, Handoff, Observer, Pipeline, PipelineError, StepView,
    TagStage,
};
use crate::progress::Progress;
use crate::sensors::{BrakeCommand, CommandLog, Paired, Sample, Time};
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
    #[error("tag detector: {0}")]
    Tags(#[from] crate::landmarks::LandmarkError),
    #[error("{0}: lists no depth frames (the file is missing or empty), so there is nothing to brake on")]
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
    /// Every frame as the pipeline saw it (for the plot over time), the commands as sent.
    pub moments: Vec<crate::runs::timeline::Moment>,
    pub summary: ReplaySummary,
    /// The tag detector's counts, when it ran.
    pub tags: Option<crate::landmarks::RejectionCounts>,
}

/// Replays `dataset` through the pipeline of `config` (the walker of `calibration`), starting
/// where the walker's ground truth starts (if it was recorded for the walker's body).
pub fn replay(
    dataset: &Dataset,
    config: &RunConfig,
    calibration: &Calibration,
    progress: &dyn Progress,
) -> Result<Replay, ReplayError> {
    let pipeline = Pipeline::new(config, calibration, replay_start(dataset))?;
    let tags = TagStage::for_config(config, calibration, Handoff::NextFrame)?;
    replay_pipeline(
        dataset,
        pipeline,
        tags,
        config.control.controller.name(),
        progress,
    )
}

/// Where a replay starts: the first pose of the walker's ground truth, else the origin.
pub fn replay_start(dataset: &Dataset) -> Pose2 {
    crate::eval::report::walker_ground_truth(dataset)
        .ok()
        .and_then(|t| t.poses.first().map(pose2_from_pose3))
        .unwrap_or_default()
}

/// Replays `dataset` through a pipeline built by the caller (any localizer), with the tag
/// detector `tags` if the localizer uses landmarks; `controller` names the braking law for the
/// summary.
pub fn replay_pipeline(
    dataset: &Dataset,
    pipeline: Pipeline,
    tags: Option<TagStage>,
    controller: &str,
    progress: &dyn Progress,
) -> Result<Replay, ReplayError> {
    replay_observed(
        dataset,
        pipeline,
        tags,
        controller,
        progress,
        &mut Unobserved,
    )
}

/// No one watching.
struct Unobserved;
impl Observer for Unobserved {}

/// [`replay_pipeline`] with `observer` seeing every sample and step as well.
pub fn replay_observed(
    dataset: &Dataset,
    mut pipeline: Pipeline,
    tags: Option<TagStage>,
    controller: &str,
    progress: &dyn Progress,
    observer: &mut dyn Observer,
) -> Result<Replay, ReplayError> {
    if dataset.depth_index().is_empty() {
        let index = dataset.stream_file(crate::dataset::Stream::Depth);
        return Err(ReplayError::NoDepth(index.display().to_string()));
    }
    // Colour frames only for a localizer that looks for tags; recorded landmarks always.
    let options = ReadOptions {
        rgb: tags.is_some(),
        landmarks: true,
        brakes: false,
        ..ReadOptions::default()
    };
    pipeline.use_recorded_brakes(dataset.brake_commands());
    progress.set_length(dataset.depth_index().len() as u64);
    let mut io = Paired {
        source: DatasetSource::new(dataset, options),
        sink: CommandLog::default(),
    };
    let mut path = Paths {
        progress,
        estimate: Vec::new(),
        truth: Vec::new(),
        moments: Vec::new(),
        braking: 0,
    };
    let walk = drive(
        &mut io,
        &mut pipeline,
        DriveOptions {
            brake: true,
            tags,
            observers: vec![&mut path, observer],
            release_at_end: false,
        },
    );
    if let Some(e) = io.source.take_error() {
        return Err(e.into());
    }
    let commands = io.sink.commands;
    let steps = dataset.config().brake_pwm_steps as f64;
    let (compared, differing) = compare(&commands, dataset.brake_commands(), steps);
    let summary = ReplaySummary {
        dataset: dataset.dir().display().to_string(),
        controller: controller.into(),
        localizer: pipeline.localizer().name().into(),
        frames: pipeline.steps(),
        braking_frames: path.braking,
        faults: pipeline.faults(),
        recorded_compared: compared,
        recorded_differing: differing,
    };
    Ok(Replay {
        pipeline,
        commands,
        estimate: path.estimate,
        truth: path.truth,
        moments: path.moments,
        summary,
        tags: walk.tags,
    })
}

/// The estimated and true paths of a replay, and its progress.
struct Paths<'a> {
    progress: &'a dyn Progress,
    estimate: Vec<(Time, Pose2)>,
    truth: Vec<(Time, Pose2)>,
    moments: Vec<crate::runs::timeline::Moment>,
    braking: u64,
}

impl Observer for Paths<'_> {
    fn sample(&mut self, sample: &Sample) -> Flow {
        if let Sample::GroundTruth(g) = sample {
            self.truth.push((g.t, pose2_from_pose3(&g.pose)));
        }
        Flow::Continue
    }

    fn step(&mut self, step: &StepView<'_>) -> Flow {
        if step.command.left.max(step.command.right) > 0.05 {
            self.braking += 1;
        }
        self.estimate.push((step.input.depth.t, step.report.pose));
        self.moments.push(crate::runs::timeline::Moment {
            left: step.command.left,
            right: step.command.right,
            ..crate::runs::timeline::Moment::of_step(step.input.depth.t, step.report)
        });
        self.progress.inc(1);
        Flow::Continue
    }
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
