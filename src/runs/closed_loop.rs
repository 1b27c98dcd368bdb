//! The pipeline closed around the simulator: the simulated Kinect and encoders feed it through
//! the one loop ([`crate::pipeline::drive`]), its brake commands act on the simulated brakes, and
//! the simulated user feels them. What only a simulated run keeps (the true path, shadow
//! localizers, the map at the strongest braking, the recording) is observed beside the loop.

use crate::config::{Calibration, LocalizerKind, RunConfig};
use crate::geometry::Pose2;
use crate::pipeline::{
    drive, DriveOptions, FaultCounts, Flow, Handoff, Observer, Pipeline, PipelineError, StepReport,
    StepView, TagStage,
};
use crate::progress::Progress;
use crate::runs::record::{RecordError, Recording};
use crate::runs::timeline::Moment;
use crate::sensors::{BrakeCommand, Sample};
use crate::sim::contact::{CollisionEvent, ContactRecord};
use crate::sim::simulator::{SimError, SimSettings, Simulator};
use crate::sim::source::SimSource;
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
    #[error("tag detector: {0}")]
    Tags(#[from] crate::landmarks::LandmarkError),
    #[error("the simulated walk stopped: {0}")]
    Stopped(String),
    #[error("a closed-loop run needs the simulated depth camera (render_depth is off)")]
    NoDepth,
}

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
    /// Collision events as the thesis counted them, by category (`sim::contact::EventRules`).
    pub collisions_front: usize,
    pub collisions_side: usize,
    pub collisions_wheel: usize,
    /// Episodes of contact that never impeded the walk.
    pub scrapes: usize,
    /// Raw contacts (the lines of collisions.txt).
    pub contacts: usize,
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
    /// Collision events, all categories.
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
    /// Why the predictive law chose that command (other controllers: none).
    pub reason: Option<crate::control::predictive::Reason>,
    /// The frame as the pipeline saw it: measured motion, duties, what lies ahead.
    pub moment: crate::runs::timeline::Moment,
}

/// Everything a closed-loop run leaves: the simulator (collisions, world), the pipeline (map,
/// last decisions), the per-frame track and the summary.
pub struct ClosedLoopRun {
    pub sim: Simulator,
    pub pipeline: Pipeline,
    pub track: Vec<TrackPoint>,
    /// The collision events.
    pub collisions: Vec<CollisionEvent>,
    /// Every raw contact (what collisions.txt lists).
    pub contacts: Vec<ContactRecord>,
    pub summary: ClosedLoopSummary,
    /// The moment of the strongest braking (for the map picture), if any braked.
    pub strongest: Option<Snapshot>,
    /// Pipelines run alongside with other localizers on the same sensor data (their commands
    /// are not sent): for comparing localizers on one run.
    pub shadows: Vec<ShadowRun>,
    /// The tag detector's counts, when it ran.
    pub tags: Option<crate::landmarks::RejectionCounts>,
    /// How the tag detector searched its frames and what it cost, when it ran.
    pub detection: Option<crate::pipeline::DetectionStats>,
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
    progress: &dyn Progress,
) -> Result<ClosedLoopRun, ClosedLoopError> {
    run_closed_loop_with_shadows(settings, config, calibration, recording, &[], progress)
}

/// [`run_closed_loop`], with a shadow pipeline per localizer in `shadows`: each sees the same
/// frames and encoder readings and is told the brakes actually applied, but sends nothing.
pub fn run_closed_loop_with_shadows(
    settings: SimSettings,
    config: &RunConfig,
    calibration: &Calibration,
    recording: Option<&mut Recording>,
    shadows: &[LocalizerKind],
    progress: &dyn Progress,
) -> Result<ClosedLoopRun, ClosedLoopError> {
    if !settings.render_depth {
        return Err(ClosedLoopError::NoDepth);
    }
    let duration = settings.duration_s;
    let sim = Simulator::new(settings, calibration)?;
    let start = sim.walker().pose();
    let mut pipeline = Pipeline::new(config, calibration, start)?;
    let mut others = Shadows(Vec::new());
    for kind in shadows {
        let mut c = config.clone();
        c.localizer.kind = *kind;
        others.0.push(ShadowRun {
            pipeline: Pipeline::new(&c, calibration, start)?,
            track: Vec::new(),
        });
    }
    let wants_tags =
        config.localizer.kind.uses_landmarks() || shadows.iter().any(|k| k.uses_landmarks());
    let tags = if wants_tags {
        Some(TagStage::start(
            &config.landmarks,
            &calibration.kinect,
            Handoff::NextFrame,
        )?)
    } else {
        None
    };
    progress.set_length((duration * 10.0).ceil() as u64);
    let mut io = SimSource::new(sim);
    let mut watch = Watch {
        progress: Some(progress),
        ..Watch::default()
    };
    let wall = Instant::now();
    let mut observers: Vec<&mut dyn Observer> = vec![&mut watch, &mut others];
    let mut recording = recording;
    if let Some(rec) = recording.as_deref_mut() {
        observers.push(rec);
    }
    let walk = drive(
        &mut io,
        &mut pipeline,
        DriveOptions {
            brake: true,
            tags,
            observers,
            release_at_end: false,
        },
    );
    if let Some(e) = recording.and_then(Recording::take_error) {
        return Err(e.into());
    }
    if let Some(why) = walk.ended_by {
        return Err(ClosedLoopError::Stopped(why));
    }
    let sim = io.into_simulator();
    let tally = sim.contact_tally();
    let summary = ClosedLoopSummary {
        world: sim.settings().world.clone(),
        user: sim.settings().user.name.clone(),
        controller: config.control.controller.name().into(),
        localizer: pipeline.localizer().name().into(),
        seed: sim.settings().seed,
        duration_s: sim.time(),
        route_completed: sim.user().phase() == crate::sim::user::UserPhase::Arrived,
        distance_m: watch.distance,
        collisions_front: tally.front,
        collisions_side: tally.side,
        collisions_wheel: tally.wheel,
        scrapes: tally.scrapes,
        contacts: tally.contacts,
        steps: pipeline.steps(),
        braking_steps: walk.braking_frames,
        faults: pipeline.faults(),
        step_ms_mean: walk.step_ms_mean,
        step_ms_max: walk.step_ms_max,
        real_time_factor: sim.time() / wall.elapsed().as_secs_f64().max(1e-9),
    };
    Ok(ClosedLoopRun {
        collisions: sim.collisions().to_vec(),
        contacts: sim.contacts().to_vec(),
        sim,
        pipeline,
        track: watch.track,
        summary,
        strongest: watch.strongest,
        shadows: others.0,
        tags: walk.tags,
        detection: walk.detection,
    })
}

/// What a simulated run keeps beside the loop: the track of truth and estimate, the distance
/// walked, the map at the strongest braking, the progress.
#[derive(Default)]
struct Watch<'a> {
    progress: Option<&'a dyn Progress>,
    track: Vec<TrackPoint>,
    distance: f64,
    last_truth: Option<Pose2>,
    strongest: Option<Snapshot>,
}

impl Observer for Watch<'_> {
    fn sample(&mut self, sample: &Sample) -> Flow {
        if let Sample::GroundTruth(g) = sample {
            let p = crate::geometry::pose2_from_pose3(&g.pose);
            if let Some(l) = self.last_truth {
                self.distance += (p.translation() - l.translation()).norm();
            }
            self.last_truth = Some(p);
        }
        Flow::Continue
    }

    fn step(&mut self, step: &StepView<'_>) -> Flow {
        let c = *step.command;
        let level = c.left.max(c.right);
        let strongest_level = self
            .strongest
            .as_ref()
            .map_or(0.05, |s| s.report.command.left.max(s.report.command.right));
        if level > strongest_level {
            self.strongest = Some(Snapshot {
                report: step.report.clone(),
                grid: step.pipeline.grid().clone(),
                space: step.pipeline.open_space().clone(),
                track_len: self.track.len(),
            });
        }
        self.track.push(TrackPoint {
            t: step.input.depth.t,
            truth: step.truth.unwrap_or_default(),
            estimate: step.report.pose,
            command: c,
            reason: step.pipeline.decider().plan().map(|p| p.reason),
            moment: Moment {
                left: c.left,
                right: c.right,
                ..Moment::of_step(step.input.depth.t, step.report)
            },
        });
        if let Some(p) = self.progress {
            p.set_position((step.now * 10.0) as u64);
        }
        Flow::Continue
    }
}

/// Shadow pipelines: each steps on the same input and is told the brakes actually applied.
struct Shadows(Vec<ShadowRun>);

impl Observer for Shadows {
    fn step(&mut self, step: &StepView<'_>) -> Flow {
        for shadow in &mut self.0 {
            let r = shadow.pipeline.step(step.input);
            shadow.pipeline.assume_applied(step.command);
            shadow.track.push(TrackPoint {
                t: step.input.depth.t,
                truth: step.truth.unwrap_or_default(),
                estimate: r.pose,
                command: r.command,
                reason: shadow.pipeline.decider().plan().map(|p| p.reason),
                moment: Moment::of_step(step.input.depth.t, &r),
            });
        }
        Flow::Continue
    }

    fn command(&mut self, command: &BrakeCommand) -> Flow {
        for shadow in &mut self.0 {
            shadow.pipeline.assume_applied(command);
        }
        Flow::Continue
    }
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
