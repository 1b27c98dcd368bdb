//! The braking pipeline, one step per depth frame:
//! depth -> obstacle points in the height band -> placed by the localizer's pose -> occupancy
//! grid -> distance ahead and the open side -> brake duties, with a fail-safe around all of it.
//!
//! The pipeline owns no clock and no device: it is fed encoder readings as they come and one
//! depth frame per step (with the newest accelerometer sample), and returns the brake command to
//! send. The same code runs over a recording, in the simulator and on the walker.

mod assemble;
pub mod drive;
mod gravity;
mod late_landmarks;
mod motion;
pub mod tags;

pub use assemble::FrameAssembler;
pub use drive::{drive, DriveOptions, DriveSummary, Flow, Observer, StepView};
pub use gravity::GravityFilter;
pub use motion::MotionEstimator;
pub use tags::{tag_forecasts, DetectionStats, Handoff, TagStage};

use crate::config::{Calibration, RunConfig};
use crate::control::{BrakeController, BrakeDuties, Decider, Decision, Motion, OpenSpace};
use crate::geometry::Pose2;
use crate::landmarks::MeasurementNoise;
use crate::localize::{
    build_localizer, Localizer, LocalizerSetup, Observations, Odometer, OdometryRejection,
};
use crate::map::{GridError, OccupancyGrid, ViewRegion};
use crate::perception::{ObstacleExtractor, ObstacleScan as Scan, PerceptionError};
use crate::sensors::{
    AccelSample, BrakeCommand, DepthFrame, EncoderReading, LandmarkObservation, Time,
};
use nalgebra::Vector2;
use std::borrow::Cow;

#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error("perception settings: {0}")]
    Perception(#[from] PerceptionError),
    #[error("map settings: {0}")]
    Map(#[from] GridError),
    #[error("localizer: {0}")]
    Localizer(#[from] crate::localize::LocalizeError),
    #[error("landmark front-end: {0}")]
    Landmarks(#[from] crate::landmarks::LandmarkError),
}

/// How far after the step's time a frame may be stamped: the device clock is mapped onto the
/// host's with a few milliseconds of jitter, never more than a frame period (33 ms) ahead.
pub const FUTURE_TOLERANCE_S: f64 = 0.05;

/// Why a step released both brakes instead of braking.
#[derive(Debug, Clone, PartialEq)]
pub enum Fault {
    /// The frame is older than the staleness limit when processed.
    StaleFrame { age_s: f64 },
    /// The frame is stamped more than [`FUTURE_TOLERANCE_S`] after the step's time (a clock
    /// fault). Accepting it would make every later frame "time backwards" until the clock caught
    /// up, so it is rejected and does not become the previous frame.
    FutureFrame { ahead_s: f64 },
    /// The frame's time is not after the previous frame's.
    TimeBackwards { t: Time, previous: Time },
    /// The frame does not fit the calibrated camera.
    InvalidFrame(String),
    /// The frame holds NaN or infinite depths (a corrupted frame; no return is 0).
    NonFiniteDepth { pixels: usize },
    /// No pixel has had a return for longer than the staleness limit: the camera is blind (a
    /// covered lens, a failed projector, or a wall closer than its minimum range). One blank
    /// frame is a frame with no points; a blind stretch is as stale as no frames at all.
    Blind { for_s: f64 },
    /// An encoder reading since the last step was rejected (jump, time backwards, NaN).
    Encoder(OdometryRejection),
    /// No encoder motion yet, so the speed is unknown.
    NoOdometry,
    /// The localizer's pose is not finite.
    PoseNotFinite,
}

impl Fault {
    pub fn name(&self) -> &'static str {
        match self {
            Fault::StaleFrame { .. } => "stale frame",
            Fault::FutureFrame { .. } => "future frame",
            Fault::TimeBackwards { .. } => "time backwards",
            Fault::InvalidFrame(_) => "invalid frame",
            Fault::NonFiniteDepth { .. } => "non-finite depth",
            Fault::Blind { .. } => "blind",
            Fault::Encoder(_) => "encoder",
            Fault::NoOdometry => "no odometry",
            Fault::PoseNotFinite => "pose not finite",
        }
    }
}

/// How many steps released the brakes, by cause (plus watchdog releases).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct FaultCounts {
    pub stale_frame: u64,
    pub future_frame: u64,
    pub time_backwards: u64,
    pub invalid_frame: u64,
    pub non_finite_depth: u64,
    pub blind: u64,
    pub encoder: u64,
    pub no_odometry: u64,
    pub pose_not_finite: u64,
    /// Releases because no frame arrived in time (see [`Pipeline::watchdog`]).
    pub watchdog: u64,
}

impl FaultCounts {
    fn count(&mut self, f: &Fault) {
        let c = match f {
            Fault::StaleFrame { .. } => &mut self.stale_frame,
            Fault::FutureFrame { .. } => &mut self.future_frame,
            Fault::TimeBackwards { .. } => &mut self.time_backwards,
            Fault::InvalidFrame(_) => &mut self.invalid_frame,
            Fault::NonFiniteDepth { .. } => &mut self.non_finite_depth,
            Fault::Blind { .. } => &mut self.blind,
            Fault::Encoder(_) => &mut self.encoder,
            Fault::NoOdometry => &mut self.no_odometry,
            Fault::PoseNotFinite => &mut self.pose_not_finite,
        };
        *c += 1;
    }

    pub fn total(&self) -> u64 {
        self.stale_frame
            + self.future_frame
            + self.time_backwards
            + self.invalid_frame
            + self.non_finite_depth
            + self.blind
            + self.encoder
            + self.no_odometry
            + self.pose_not_finite
            + self.watchdog
    }
}

/// One step's input: a depth frame, the encoder readings that arrived since the previous step,
/// the newest accelerometer sample, the time the step runs at (for staleness), and the landmark
/// observations made since the previous step (the tag detector's, a recording's `landmarks.txt`).
#[derive(Debug, Clone, Copy)]
pub struct FrameInput<'a> {
    pub now: Time,
    pub depth: &'a DepthFrame,
    pub encoders: &'a [EncoderReading],
    pub accel: Option<&'a AccelSample>,
    pub landmarks: &'a [LandmarkObservation],
}

impl<'a> FrameInput<'a> {
    /// A depth frame with its encoder readings and accelerometer sample, nothing else.
    pub fn depth(
        now: Time,
        depth: &'a DepthFrame,
        encoders: &'a [EncoderReading],
        accel: Option<&'a AccelSample>,
    ) -> Self {
        FrameInput {
            now,
            depth,
            encoders,
            accel,
            landmarks: &[],
        }
    }
}

/// What one step did.
#[derive(Debug, Clone, PartialEq)]
pub struct StepReport {
    pub command: BrakeCommand,
    /// The pose the frame was placed with.
    pub pose: Pose2,
    pub motion: Motion,
    /// The decisions, when the step got that far.
    pub decision: Option<Decision>,
    /// Obstacle points the frame gave.
    pub points: usize,
    /// Landmark observations the localizer used.
    pub landmarks_used: u32,
    /// Set when the step released the brakes for safety.
    pub fault: Option<Fault>,
}

impl StepReport {
    /// A step that released the brakes (what a step reports until it gets further).
    fn released(t: Time, pose: Pose2, motion: Motion) -> Self {
        StepReport {
            command: BrakeCommand::released(t),
            pose,
            motion,
            decision: None,
            points: 0,
            landmarks_used: 0,
            fault: None,
        }
    }
}

/// The braking pipeline with its state: localizer, map, side choice and the brakes' last command.
pub struct Pipeline {
    extractor: ObstacleExtractor,
    odometer: Odometer,
    localizer: Box<dyn Localizer>,
    grid: OccupancyGrid,
    view: ViewRegion,
    /// The decisions and the controller, with the duties on the brakes.
    decider: Decider,
    motion: MotionEstimator,
    gravity: GravityFilter,
    stale_after_s: f64,
    last_frame_t: Option<Time>,
    last_command_t: Option<Time>,
    /// The first of the frames in a row with no return at any pixel.
    blank_since: Option<Time>,
    faults: FaultCounts,
    steps: u64,
    /// Wall-clock seconds spent in the localizer (predict and correct).
    localizer_seconds: f64,
    /// The estimate at recent frames, to bring late landmarks forward.
    history: late_landmarks::PoseHistory,
    /// A replay's brakes: the duties the recording applied, which the motion model must see
    /// (not the ones this pipeline commands, which never reached the wheels).
    recorded_brakes: Option<RecordedBrakes>,
}

/// The duties a recording applied, looked up by time in order.
#[derive(Debug, Clone, Default)]
struct RecordedBrakes {
    commands: Vec<BrakeCommand>,
    next: usize,
    current: BrakeDuties,
}

impl RecordedBrakes {
    /// The duties on the brakes at `t` (the last command at or before it; released before any).
    fn at(&mut self, t: Time) -> BrakeDuties {
        while self.next < self.commands.len() && self.commands[self.next].t <= t {
            let c = self.commands[self.next];
            self.current = BrakeDuties {
                left: c.left,
                right: c.right,
            };
            self.next += 1;
        }
        self.current
    }
}

impl Pipeline {
    /// Builds the pipeline of `config` for the walker of `calibration`, starting at `start`.
    pub fn new(
        config: &RunConfig,
        calibration: &Calibration,
        start: Pose2,
    ) -> Result<Self, PipelineError> {
        let odometry = crate::config::OdometryCalibration::from_walker(
            &calibration.walker,
            &calibration.encoders,
        );
        let setup = LocalizerSetup {
            tags: calibration.tags.as_ref(),
            measurement: MeasurementNoise::from_config(&config.landmarks),
            ..LocalizerSetup::new(&config.localizer, &odometry, config.seed)
        };
        let localizer = build_localizer(config.localizer.kind, &setup)?;
        Self::with_localizer(config, calibration, start, localizer)
    }

    /// The pipeline of `config` with a localizer of the caller's own (any [`Localizer`]; the
    /// configured `[localizer]` is not used), reset to `start`.
    pub fn with_localizer(
        config: &RunConfig,
        calibration: &Calibration,
        start: Pose2,
        mut localizer: Box<dyn Localizer>,
    ) -> Result<Self, PipelineError> {
        let extractor =
            ObstacleExtractor::from_calibration(&calibration.kinect, &config.perception)?;
        let odometry = crate::config::OdometryCalibration::from_walker(
            &calibration.walker,
            &calibration.encoders,
        );
        localizer.reset(start, 0.0);
        let grid = OccupancyGrid::new(&config.map, start.translation())?;
        let mount = &calibration.kinect.mount;
        let depth = &calibration.kinect.depth;
        let view = ViewRegion {
            camera: Pose2::new(
                mount.ahead_of_rear_axle_m,
                mount.left_of_centre_m,
                mount.yaw_left_rad,
            ),
            half_fov_rad: 0.5 * depth.intrinsics.horizontal_fov_rad(),
            min_range_m: depth.min_range_m,
            max_range_m: depth.max_range_m,
        };
        let c = &config.control;
        Ok(Pipeline {
            extractor,
            odometer: Odometer::new(odometry),
            localizer,
            grid,
            view,
            decider: Decider::new(c, calibration),
            motion: MotionEstimator::new(0.1),
            gravity: GravityFilter::new(&calibration.kinect.mount.walker_from_camera(), 1.0),
            stale_after_s: c.stale_after_s,
            last_frame_t: None,
            last_command_t: None,
            blank_since: None,
            faults: FaultCounts::default(),
            steps: 0,
            localizer_seconds: 0.0,
            history: late_landmarks::PoseHistory::default(),
            recorded_brakes: None,
        })
    }

    /// One step, as the thesis's Fig. 4.1: perceive, localize, map, decide, command. Never
    /// panics on sensor data: anything invalid releases both brakes and is counted in
    /// [`Pipeline::faults`].
    pub fn step(&mut self, input: &FrameInput<'_>) -> StepReport {
        self.steps += 1;
        let odometry = self.feed_encoders(input.encoders);
        let motion = self.motion.motion();
        let mut report =
            StepReport::released(input.depth.t, self.localizer.estimate().pose, motion);
        if let Err(fault) = self.guard(input, odometry) {
            return self.release(report, fault, input.now);
        }
        let landmarks = self.landmarks_now(input);
        let scan = match perceive(&mut self.extractor, &mut self.gravity, input, &motion) {
            Ok(scan) => scan,
            Err(fault) => return self.release(report, fault, input.now),
        };
        let c = &scan.counts;
        if c.sampled > 0 && c.no_return == c.sampled {
            let since = *self.blank_since.get_or_insert(input.depth.t);
            if input.depth.t - since > self.stale_after_s {
                let fault = Fault::Blind {
                    for_s: input.depth.t - since,
                };
                return self.release(report, fault, input.now);
            }
        } else {
            self.blank_since = None;
        }
        let clock = std::time::Instant::now();
        let pose = localize(
            self.localizer.as_mut(),
            &self.grid,
            input.depth.t,
            scan,
            &landmarks,
            &mut report,
        );
        self.localizer_seconds += clock.elapsed().as_secs_f64();
        let pose = match pose {
            Ok(pose) => pose,
            Err(fault) => return self.release(report, fault, input.now),
        };
        self.history.push(input.depth.t, pose);
        self.grid.insert(&pose, &scan.points, &self.view);
        let decision = self.decider.decide(
            &self.grid,
            &pose,
            &self.camera_pose(&pose),
            &motion,
            input.depth.t,
        );
        let duties = self.decider.command(&decision, &motion);
        self.last_command_t = Some(input.now);
        report.decision = Some(decision);
        report.command.left = duties.left;
        report.command.right = duties.right;
        report
    }

    /// The step's landmarks in the walker frame of this frame: those of earlier frames (the tag
    /// detector's, handed on a frame later) moved by the motion estimated since.
    fn landmarks_now<'i>(&self, input: &FrameInput<'i>) -> Cow<'i, [LandmarkObservation]> {
        let t = input.depth.t;
        if input.landmarks.iter().all(|o| o.t >= t) {
            return Cow::Borrowed(input.landmarks);
        }
        let predicted = self.localizer.estimate().pose;
        Cow::Owned(self.history.bring_forward(input.landmarks, t, &predicted))
    }

    /// For a replay: the wheels had the recorded `commands` (none: released throughout), so the
    /// motion model sees those duties, not this pipeline's commands, which the recording never
    /// applied (a walk recorded without braking replayed with a braking controller would
    /// otherwise count every imagined brake as a skidding wheel).
    pub fn use_recorded_brakes(&mut self, commands: &[BrakeCommand]) {
        self.recorded_brakes = Some(RecordedBrakes {
            commands: commands.to_vec(),
            ..RecordedBrakes::default()
        });
    }

    /// For a pipeline that watches but does not drive the brakes: the duties actually applied,
    /// which the motion model needs (a braked wheel slips).
    pub fn assume_applied(&mut self, command: &BrakeCommand) {
        self.decider.assume_applied(BrakeDuties {
            left: command.left,
            right: command.right,
        });
    }

    /// The brakes were released outside the pipeline (the loop's final release).
    pub fn release_brakes(&mut self) {
        self.decider.release();
    }

    /// Call between frames: when no frame has been processed for longer than the staleness
    /// limit while a brake is on, returns the release command to send (counted once per stall).
    pub fn watchdog(&mut self, now: Time) -> Option<BrakeCommand> {
        let engaged = self.decider.engaged();
        let late = self
            .last_command_t
            .is_none_or(|t| (now - t).is_nan() || now - t > self.stale_after_s);
        if engaged && late {
            self.decider.release();
            self.faults.watchdog += 1;
            return Some(BrakeCommand {
                t: now,
                left: 0.0,
                right: 0.0,
            });
        }
        None
    }

    /// Feeds encoder readings to the odometer, the motion estimate and the localizer. Returns the
    /// first rejection, if any.
    fn feed_encoders(&mut self, readings: &[EncoderReading]) -> Option<OdometryRejection> {
        let mut first = None;
        for r in readings {
            match self.odometer.update(r) {
                Ok(Some(mut delta)) => {
                    let applied = match self.recorded_brakes.as_mut() {
                        Some(r) => r.at(delta.t),
                        None => self.decider.applied(),
                    };
                    delta.brake_left = applied.left;
                    delta.brake_right = applied.right;
                    self.motion.add(&delta, self.odometer.calibration().track_m);
                    let clock = std::time::Instant::now();
                    self.localizer.predict(&delta);
                    self.localizer_seconds += clock.elapsed().as_secs_f64();
                }
                Ok(None) => {}
                Err(e) => {
                    first.get_or_insert(e);
                }
            }
        }
        first
    }

    /// The fail-safe's checks before a frame is used: its time, its age, the encoders.
    fn guard(
        &mut self,
        input: &FrameInput<'_>,
        encoder: Option<OdometryRejection>,
    ) -> Result<(), Fault> {
        let t = input.depth.t;
        if !t.is_finite() || !input.now.is_finite() {
            return Err(Fault::InvalidFrame(format!(
                "frame time {t} s at {} s",
                input.now
            )));
        }
        let age = input.now - t;
        if age < -FUTURE_TOLERANCE_S {
            return Err(Fault::FutureFrame { ahead_s: -age });
        }
        if let Some(previous) = self.last_frame_t {
            if t <= previous {
                return Err(Fault::TimeBackwards { t, previous });
            }
        }
        if age.is_nan() || age > self.stale_after_s {
            return Err(Fault::StaleFrame { age_s: age });
        }
        if let Some(e) = encoder {
            return Err(Fault::Encoder(e));
        }
        if !self.motion.is_known() {
            return Err(Fault::NoOdometry);
        }
        self.last_frame_t = Some(t);
        Ok(())
    }

    fn release(&mut self, mut report: StepReport, fault: Fault, now: Time) -> StepReport {
        self.faults.count(&fault);
        self.decider.release();
        self.last_command_t = Some(now);
        report.command.left = 0.0;
        report.command.right = 0.0;
        report.fault = Some(fault);
        report
    }

    pub fn faults(&self) -> FaultCounts {
        self.faults
    }

    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Wall-clock seconds spent in the localizer so far (for evaluation, never for decisions).
    pub fn localizer_seconds(&self) -> f64 {
        self.localizer_seconds
    }

    /// The obstacle points (walker frame) of the last frame perceived: this step's when its
    /// report counts points, an earlier frame's when the step stopped before perception.
    pub fn last_points(&self) -> &[nalgebra::Vector2<f64>] {
        &self.extractor.last_scan().points
    }

    pub fn grid(&self) -> &OccupancyGrid {
        &self.grid
    }

    pub fn open_space(&self) -> &OpenSpace {
        self.decider.open_space()
    }

    pub fn view(&self) -> &ViewRegion {
        &self.view
    }

    pub fn localizer(&self) -> &dyn Localizer {
        self.localizer.as_ref()
    }

    pub fn odometer(&self) -> &Odometer {
        &self.odometer
    }

    pub fn controller(&self) -> &BrakeController {
        self.decider.controller()
    }

    pub fn decider(&self) -> &Decider {
        &self.decider
    }

    /// The camera's pose on the floor for a walker pose.
    pub fn camera_pose(&self, pose: &Pose2) -> Pose2 {
        *pose * self.view.camera
    }

    /// The view wedge's outline (world frame) for a walker pose, for pictures.
    pub fn view_outline(&self, pose: &Pose2) -> Vec<Vector2<f64>> {
        let cam = self.camera_pose(pose);
        let v = &self.view;
        let mut pts = Vec::new();
        let n = 12;
        for (r, sweep) in [(v.min_range_m, false), (v.max_range_m, true)] {
            for i in 0..=n {
                let k = if sweep { i } else { n - i };
                let a = -v.half_fov_rad + 2.0 * v.half_fov_rad * k as f64 / n as f64;
                pts.push(cam.transform_point(Vector2::new(a.cos(), a.sin()) * r));
            }
        }
        pts.push(pts[0]);
        pts
    }
}

/// Depth -> obstacle points in the height band (walker frame), the floor from gravity.
fn perceive<'e>(
    extractor: &'e mut ObstacleExtractor,
    gravity: &mut GravityFilter,
    input: &FrameInput<'_>,
    motion: &Motion,
) -> Result<&'e Scan, Fault> {
    let gravity = input
        .accel
        .and_then(|a| gravity.update(a, motion))
        .or_else(|| gravity.current());
    let scan = extractor
        .extract(&input.depth.image, gravity.as_ref())
        .map_err(|e| Fault::InvalidFrame(e.to_string()))?;
    if scan.counts.invalid > 0 {
        return Err(Fault::NonFiniteDepth {
            pixels: scan.counts.invalid,
        });
    }
    Ok(scan)
}

/// The localizer corrects its pose with the frame's points and landmarks; the frame is then
/// placed in the map by that pose.
fn localize(
    localizer: &mut dyn Localizer,
    grid: &OccupancyGrid,
    t: Time,
    scan: &Scan,
    landmarks: &[LandmarkObservation],
    report: &mut StepReport,
) -> Result<Pose2, Fault> {
    report.points = scan.points.len();
    let correction = localizer.correct(&Observations {
        t,
        obstacle_points: &scan.points,
        landmarks,
        map: Some(grid),
    });
    report.landmarks_used = correction.used;
    let pose = localizer.estimate().pose;
    report.pose = pose;
    if !pose.is_finite() {
        return Err(Fault::PoseNotFinite);
    }
    Ok(pose)
}
