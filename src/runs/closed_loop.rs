//! The pipeline closed around the simulator: the simulated Kinect and encoders feed it, its
//! brake commands act on the simulated brakes, and the simulated user feels them.

use crate::pipeline::{FaultCounts, FrameInput, Pipeline, PipelineError, StepReport};
use crate::config::{Calibration, RunConfig};
use crate::geometry::Pose2;
use crate::sensors::{AccelSample, BrakeCommand, DepthFrame};
use crate::sim::contact::{CollisionCategory, CollisionEvent};
use crate::runs::record::{RecordError, Recording};
use crate::sim::simulator::{SimError, SimSample, SimSettings, Simulator};
use serde::Serialize;
use std::time::Instant;

#[derive(Debug, thiserror::Error)]
pub enum ClosedLoopError {
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
    #[error(transparent)]
    Record(#[from] RecordError),
    #[error("a closed-loop run needs the simulated depth camera (render_depth is off)")]
    NoDepth,
}

/// How often the loop hands the simulator's samples to the pipeline: the latency from a frame
/// to its brake command is at most this (the real walker's is a few milliseconds).
pub const SLICE_S: f64 = 0.005;

/// The run's outcome, for summaries and experiments.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClosedLoopSummary {
    pub world: String,
    pub user: String,
    pub controller: String,
    pub localizer: String,
    pub seed: u64,
    pub duration_s: f64,
    pub route_completed: bool,
    pub distance_m: f64,
    pub collisions_front: usize,
    pub collisions_side: usize,
    pub collisions_wheel: usize,
    pub steps: u64,
    /// Steps with a brake above 5% duty.
    pub braking_steps: u64,
    pub faults: FaultCounts,
    /// Wall-clock time of the pipeline steps.
    pub step_ms_mean: f64,
    pub step_ms_max: f64,
    /// Simulated seconds per wall-clock second.
    pub real_time_factor: f64,
}

impl ClosedLoopSummary {
    pub fn collisions(&self) -> usize {
        self.collisions_front + self.collisions_side + self.collisions_wheel
    }
}

/// A pose along the run: the truth and the localizer's estimate at one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackPoint {
    pub t: f64,
    pub truth: Pose2,
    pub estimate: Pose2,
    pub command: BrakeCommand,
}

/// Everything a closed-loop run leaves: the simulator (collisions, world), the pipeline (map,
/// last decisions), the per-frame track and the summary.
pub struct ClosedLoopRun {
    pub sim: Simulator,
    pub pipeline: Pipeline,
    pub track: Vec<TrackPoint>,
    pub collisions: Vec<CollisionEvent>,
    pub summary: ClosedLoopSummary,
    /// The moment of the strongest braking (for the map picture), if any braked.
    pub strongest: Option<Snapshot>,
    /// Pipelines run alongside with other localizers on the same sensor data (their commands
    /// are not sent): for comparing localizers on one run.
    pub shadows: Vec<ShadowRun>,
}

/// A pipeline that saw every frame of a run but did not drive the brakes.
pub struct ShadowRun {
    pub pipeline: Pipeline,
    /// Truth and this pipeline's estimate at each frame (its `command` is what it would have sent).
    pub track: Vec<TrackPoint>,
}

/// The pipeline's state at one step, kept for a picture.
#[derive(Debug, Clone)]
pub struct Snapshot {
    pub report: StepReport,
    pub grid: crate::map::OccupancyGrid,
    pub space: crate::control::OpenSpace,
    /// How many track points (frames) precede it.
    pub track_len: usize,
}

/// Runs `settings` closed loop with the pipeline of `config`, optionally recording everything
/// (sensor streams and brake commands) into `recording`'s dataset.
pub fn run_closed_loop(
    settings: SimSettings,
    config: &RunConfig,
    calibration: &Calibration,
    recording: Option<&mut Recording>,
    progress: &dyn crate::progress::Progress,
) -> Result<ClosedLoopRun, ClosedLoopError> {
    run_closed_loop_with_shadows(settings, config, calibration, recording, &[], progress)
}

/// [`run_closed_loop`], with a shadow pipeline per localizer in `shadows`: each sees the same
/// frames and encoder readings and is told the brakes actually applied, but sends nothing.
pub fn run_closed_loop_with_shadows(
    settings: SimSettings,
    config: &RunConfig,
    calibration: &Calibration,
    mut recording: Option<&mut Recording>,
    shadows: &[crate::config::LocalizerKind],
    progress: &dyn crate::progress::Progress,
) -> Result<ClosedLoopRun, ClosedLoopError> {
    if !settings.render_depth {
        return Err(ClosedLoopError::NoDepth);
    }
    let mut sim = Simulator::new(settings, calibration)?;
    let start = sim.walker().pose();
    let mut shadow_runs = Vec::new();
    for kind in shadows {
        let mut c = config.clone();
        c.localizer.kind = *kind;
        shadow_runs.push(ShadowRun {
            pipeline: Pipeline::new(&c, calibration, start)?,
            track: Vec::new(),
        });
    }
    run_with(
        &mut sim,
        config,
        calibration,
        &mut recording,
        &mut shadow_runs,
        progress,
    )
    .map(|(pipeline, track, summary, strongest)| ClosedLoopRun {
        collisions: sim.collisions().to_vec(),
        sim,
        pipeline,
        track,
        summary,
        strongest,
        shadows: shadow_runs,
    })
}

type Outcome = (
    Pipeline,
    Vec<TrackPoint>,
    ClosedLoopSummary,
    Option<Snapshot>,
);

fn run_with(
    sim: &mut Simulator,
    config: &RunConfig,
    calibration: &Calibration,
    recording: &mut Option<&mut Recording>,
    shadows: &mut [ShadowRun],
    progress: &dyn crate::progress::Progress,
) -> Result<Outcome, ClosedLoopError> {
    let wall = Instant::now();
    let start = sim.walker().pose();
    let mut pipeline = Pipeline::new(config, calibration, start)?;
    let duration = sim.settings().duration_s;
    progress.set_length((duration * 10.0).ceil() as u64);
    let mut samples = Vec::new();
    let mut encoders = Vec::new();
    let mut accel: Option<AccelSample> = None;
    let mut frame: Option<DepthFrame> = None;
    let mut rgb: Option<crate::sensors::RgbFrame> = None;
    let mut track = Vec::new();
    let mut distance = 0.0;
    let mut last_truth: Option<Pose2> = None;
    let (mut step_total, mut step_max, mut braking_steps) = (0.0f64, 0.0f64, 0u64);
    let mut strongest: Option<Snapshot> = None;
    let mut slice_end = 0.0;
    while !sim.finished() {
        slice_end += SLICE_S;
        sim.advance(slice_end, &mut samples)?;
        for s in samples.drain(..) {
            if let Some(rec) = recording.as_deref_mut() {
                rec.write(&s)?;
            }
            match s {
                SimSample::Encoder(r) => encoders.push(r),
                SimSample::Accel(a) => accel = Some(a),
                SimSample::Depth(f) => frame = Some(f),
                SimSample::GroundTruth(g) => {
                    let p = crate::geometry::pose2_from_pose3(&g.pose);
                    if let Some(l) = last_truth {
                        distance += (p.translation() - l.translation()).norm();
                    }
                    last_truth = Some(p);
                }
                // Colour frames go to the tag front-end, if the localizer uses landmarks.
                SimSample::Rgb(f) => rgb = Some(f),
                SimSample::Collision(_) => {}
            }
        }
        let command = if let Some(depth) = frame.take() {
            // Readings up to the frame's instant go with it; later ones wait for the next frame
            // (so a replay of the recording groups them identically).
            let upto =
                encoders.partition_point(|r: &crate::sensors::EncoderReading| r.t <= depth.t);
            let input = FrameInput {
                now: sim.time(),
                depth: &depth,
                encoders: &encoders[..upto],
                accel: accel.as_ref(),
                rgb: rgb.as_ref().filter(|f| f.t <= depth.t),
                landmarks: &[],
            };
            let t0 = Instant::now();
            let report = pipeline.step(&input);
            let ms = t0.elapsed().as_secs_f64() * 1e3;
            for shadow in shadows.iter_mut() {
                let r = shadow.pipeline.step(&input);
                shadow.pipeline.assume_applied(&report.command);
                shadow.track.push(TrackPoint {
                    t: depth.t,
                    truth: sim.walker().pose(),
                    estimate: r.pose,
                    command: r.command,
                });
            }
            if rgb.as_ref().is_some_and(|f| f.t <= depth.t) {
                rgb = None;
            }
            step_total += ms;
            step_max = step_max.max(ms);
            encoders.drain(..upto);
            let c = report.command;
            let level = c.left.max(c.right);
            if level > 0.05 {
                braking_steps += 1;
            }
            let strongest_level = strongest
                .as_ref()
                .map_or(0.05, |s| s.report.command.left.max(s.report.command.right));
            if level > strongest_level {
                strongest = Some(Snapshot {
                    report: report.clone(),
                    grid: pipeline.grid().clone(),
                    space: pipeline.open_space().clone(),
                    track_len: track.len(),
                });
            }
            track.push(TrackPoint {
                t: depth.t,
                truth: sim.walker().pose(),
                estimate: report.pose,
                command: c,
            });
            Some(c)
        } else {
            let released = pipeline.watchdog(sim.time());
            if let Some(c) = &released {
                for shadow in shadows.iter_mut() {
                    shadow.pipeline.assume_applied(c);
                }
            }
            released
        };
        if let Some(c) = command {
            sim.set_brake_command(c);
            if let Some(rec) = recording.as_deref_mut() {
                rec.write_brake(&c)?;
            }
        }
        progress.set_position((sim.time() * 10.0) as u64);
    }
    let mut summary = ClosedLoopSummary {
        world: sim.settings().world.clone(),
        user: sim.settings().user.name.clone(),
        controller: config.control.controller.name().into(),
        localizer: pipeline.localizer().name().into(),
        seed: sim.settings().seed,
        duration_s: sim.time(),
        route_completed: sim.user().phase() == crate::sim::user::UserPhase::Arrived,
        distance_m: distance,
        collisions_front: 0,
        collisions_side: 0,
        collisions_wheel: 0,
        steps: pipeline.steps(),
        braking_steps,
        faults: pipeline.faults(),
        step_ms_mean: if pipeline.steps() > 0 {
            step_total / pipeline.steps() as f64
        } else {
            0.0
        },
        step_ms_max: step_max,
        real_time_factor: sim.time() / wall.elapsed().as_secs_f64().max(1e-9),
    };
    for e in sim.collisions() {
        match e.category {
            CollisionCategory::Front => summary.collisions_front += 1,
            CollisionCategory::Side => summary.collisions_side += 1,
            CollisionCategory::Wheel => summary.collisions_wheel += 1,
        }
    }
    Ok((pipeline, track, summary, strongest))
}

/// The depth decimation trials run at: the simulator renders only the pixels the perception
/// reads (every 4th row and column, 19,200 of them; the thesis's code kept every 10th).
pub const TRIAL_DECIMATION: u32 = 4;

/// Settings for many fast trials: no RGB unless the localizer looks for tags (then at most
/// 10 Hz), depth rendered and perceived at [`TRIAL_DECIMATION`].
pub fn fast_trial_settings(settings: &mut SimSettings, config: &mut RunConfig) {
    settings.render_rgb = config.localizer.kind.uses_landmarks();
    settings.rgb_rate_hz = settings.rgb_rate_hz.min(10.0).min(settings.frame_rate_hz);
    settings.render_depth = true;
    settings.depth_decimation = TRIAL_DECIMATION;
    config.perception.decimation = TRIAL_DECIMATION;
}
