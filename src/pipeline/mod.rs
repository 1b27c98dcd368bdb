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
mod motion;
pub mod tags;

pub use assemble::FrameAssembler;
pub use drive::{drive, DriveOptions, DriveSummary, Flow, Observer, StepView};
pub use gravity::GravityFilter;
pub use motion::MotionEstimator;
pub use tags::{DetectionStats, Handoff, TagStage};

use crate::config::{Calibration, RunConfig};
use crate::control::{
    front_distance, open_space, side_blocked, ArcSettings, BrakeController, BrakeDuties, Corridor,
    Decision, Motion, OpenSpace, SideChooser, SideStrip, UserIntent,
};
use crate::geometry::Pose2;
use crate::landmarks::MeasurementNoise;
use crate::localize::{
    build_localizer, Localizer, LocalizerSetup, Observations, Odometer, OdometryRejection,
};
use crate::map::{GridError, OccupancyGrid, ViewRegion};
use crate::perception::{ObstacleExtractor, PerceptionError};
use crate::sensors::{
    AccelSample, BrakeCommand, DepthFrame, EncoderReading, LandmarkObservation, Time,
};
use nalgebra::Vector2;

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

/// Why a step released both brakes instead of braking.
#[derive(Debug, Clone, PartialEq)]
pub enum Fault {
    /// The frame is older than the staleness limit when processed.
    StaleFrame { age_s: f64 },
    /// The frame's time is not after the previous frame's.
    TimeBackwards { t: Time, previous: Time },
    /// The frame does not fit the calibrated camera.
    InvalidFrame(String),
    /// The frame holds NaN or infinite depths (a corrupted frame; no return is 0).
    NonFiniteDepth { pixels: usize },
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
            Fault::TimeBackwards { .. } => "time backwards",
            Fault::InvalidFrame(_) => "invalid frame",
            Fault::NonFiniteDepth { .. } => "non-finite depth",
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
    pub time_backwards: u64,
    pub invalid_frame: u64,
    pub non_finite_depth: u64,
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
            Fault::TimeBackwards { .. } => &mut self.time_backwards,
            Fault::InvalidFrame(_) => &mut self.invalid_frame,
            Fault::NonFiniteDepth { .. } => &mut self.non_finite_depth,
            Fault::Encoder(_) => &mut self.encoder,
            Fault::NoOdometry => &mut self.no_odometry,
            Fault::PoseNotFinite => &mut self.pose_not_finite,
        };
        *c += 1;
    }

    pub fn total(&self) -> u64 {
        self.stale_frame
            + self.time_backwards
            + self.invalid_frame
            + self.non_finite_depth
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

/// The braking pipeline with its state: localizer, map, side choice and the brakes' last command.
pub struct Pipeline {
    extractor: ObstacleExtractor,
    odometer: Odometer,
    localizer: Box<dyn Localizer>,
    grid: OccupancyGrid,
    view: ViewRegion,
    corridor: Corridor,
    strip: SideStrip,
    arc: ArcSettings,
    chooser: SideChooser,
    intent: UserIntent,
    controller: BrakeController,
    motion: MotionEstimator,
    gravity: GravityFilter,
    space: OpenSpace,
    applied: BrakeDuties,
    stale_after_s: f64,
    pwm_steps: f64,
    last_frame_t: Option<Time>,
    last_command_t: Option<Time>,
    faults: FaultCounts,
    steps: u64,
    /// Wall-clock seconds spent in the localizer (predict and correct).
    localizer_seconds: f64,
}

impl Pipeline {
    /// Builds the pipeline of `config` for the walker of `calibration`, starting at `start`.
    pub fn new(
        config: &RunConfig,
        calibration: &Calibration,
        start: Pose2,
    ) -> Result<Self, PipelineError> {
        let extractor =
            ObstacleExtractor::from_calibration(&calibration.kinect, &config.perception)?;
        let odometry = crate::config::OdometryCalibration::from_walker(
            &calibration.walker,
            &calibration.encoders,
        );
        let setup = LocalizerSetup {
            tags: calibration.tags.as_ref(),
            measurement: MeasurementNoise::from_config(&config.landmarks),
            ..LocalizerSetup::new(&config.localizer, &odometry, config.seed)
        };
        let mut localizer = build_localizer(config.localizer.kind, &setup)?;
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
        let frame = &calibration.walker.frame;
        let corridor = Corridor {
            front_m: frame.length_m - frame.rear_overhang_m,
            half_width_m: 0.5 * frame.width_m,
            length_m: c.seen_empty_range_m.max(c.d_max_m),
        };
        let strip = SideStrip {
            rear_m: -(frame.rear_overhang_m + 0.05),
            front_m: frame.length_m - frame.rear_overhang_m,
            half_width_m: 0.5 * frame.width_m + frame.rear_wheel_protrusion_m,
            clearance_m: c.side_clearance_m,
        };
        let arc = ArcSettings {
            half_width_rad: c.arc_half_width_deg.to_radians(),
            sub_arc_rad: c.sub_arc_deg.to_radians(),
            range_m: c.seen_empty_range_m,
            min_range_m: depth.min_range_m,
        };
        Ok(Pipeline {
            extractor,
            odometer: Odometer::new(odometry),
            localizer,
            grid,
            view,
            corridor,
            strip,
            arc,
            chooser: SideChooser::new(c.side_hysteresis),
            intent: UserIntent {
                min_difference_n: c.intent_min_difference_n,
                weight: c.intent_weight,
            },
            controller: BrakeController::new(c, &calibration.walker, &calibration.brakes),
            motion: MotionEstimator::new(0.1),
            gravity: GravityFilter::new(&calibration.kinect.mount.walker_from_camera(), 1.0),
            space: OpenSpace::default(),
            applied: BrakeDuties::RELEASED,
            stale_after_s: c.stale_after_s,
            pwm_steps: calibration.brakes.pwm_steps.max(1) as f64,
            last_frame_t: None,
            last_command_t: None,
            faults: FaultCounts::default(),
            steps: 0,
            localizer_seconds: 0.0,
        })
    }

    /// One step: the frame through perception, localization, the map, the decisions and the
    /// controller. Never panics on sensor data: anything invalid releases both brakes and is
    /// counted in [`Pipeline::faults`].
    pub fn step(&mut self, input: &FrameInput<'_>) -> StepReport {
        self.steps += 1;
        let t = input.depth.t;
        let encoder_fault = self.feed_encoders(input.encoders);
        let motion = self.motion.motion();
        let pose = self.localizer.estimate().pose;
        let mut report = StepReport {
            command: BrakeCommand {
                t,
                left: 0.0,
                right: 0.0,
            },
            pose,
            motion,
            decision: None,
            points: 0,
            landmarks_used: 0,
            fault: None,
        };
        if let Err(fault) = self.check_frame(input, encoder_fault) {
            return self.release(report, fault, input.now);
        }
        self.last_frame_t = Some(t);
        // Depth -> obstacle points in the height band (walker frame), the floor from gravity.
        let gravity = input
            .accel
            .and_then(|a| self.gravity.update(a, &motion))
            .or_else(|| self.gravity.current());
        let scan = match self.extractor.extract(&input.depth.image, gravity.as_ref()) {
            Ok(scan) => scan,
            Err(e) => return self.release(report, Fault::InvalidFrame(e.to_string()), input.now),
        };
        if scan.counts.invalid > 0 {
            let fault = Fault::NonFiniteDepth {
                pixels: scan.counts.invalid,
            };
            return self.release(report, fault, input.now);
        }
        report.points = scan.points.len();
        // The localizer corrects its pose with the frame, which is then placed in the map by it.
        let clock = std::time::Instant::now();
        let correction = self.localizer.correct(&Observations {
            t,
            obstacle_points: &scan.points,
            landmarks: input.landmarks,
            map: Some(&self.grid),
        });
        self.localizer_seconds += clock.elapsed().as_secs_f64();
        report.landmarks_used = correction.used;
        let pose = self.localizer.estimate().pose;
        report.pose = pose;
        if !pose.is_finite() {
            return self.release(report, Fault::PoseNotFinite, input.now);
        }
        self.grid.insert(&pose, &scan.points, &self.view);
        // Distance ahead and the open side.
        let camera = pose * self.view.camera;
        let front = front_distance(&self.grid, &pose, &self.corridor);
        open_space(&self.grid, &camera, &self.arc, &mut self.space);
        let hands = self.handle_forces(&motion);
        let side = self
            .chooser
            .choose_with_intent(&self.space, self.intent.of(&hands));
        let decision = Decision {
            front_distance_m: front,
            side,
            side_blocked: side_blocked(&self.grid, &pose, side, &self.strip),
        };
        report.decision = Some(decision);
        // Brake duties for that decision.
        // The board's PWM resolution: what is applied is what the closed loop must account for.
        let duties = self.controller.command(&decision, &motion, &self.applied);
        let quantize = |d: f64| (d * self.pwm_steps).round() / self.pwm_steps;
        let duties = BrakeDuties {
            left: quantize(duties.left),
            right: quantize(duties.right),
        };
        self.applied = duties;
        self.last_command_t = Some(input.now);
        report.command.left = duties.left;
        report.command.right = duties.right;
        report
    }

    /// The user's handle forces explaining the measured motion under the applied brakes (eq. 5.11).
    fn handle_forces(&self, motion: &Motion) -> crate::control::HandleForces {
        let a = self.controller.actuator();
        let applied = crate::control::BrakeForces {
            left_n: a.force_for_duty(self.applied.left),
            right_n: a.force_for_duty(self.applied.right),
        };
        self.controller.law().handle_forces(motion, &applied)
    }

    /// For a pipeline that watches but does not drive the brakes: the duties actually applied,
    /// which the motion model needs (a braked wheel slips).
    pub fn assume_applied(&mut self, command: &BrakeCommand) {
        self.applied = BrakeDuties {
            left: command.left,
            right: command.right,
        };
    }

    /// The brakes were released outside the pipeline (the loop's final release).
    pub fn release_brakes(&mut self) {
        self.applied = BrakeDuties::RELEASED;
    }

    /// Call between frames: when no frame has been processed for longer than the staleness
    /// limit while a brake is on, returns the release command to send (counted once per stall).
    pub fn watchdog(&mut self, now: Time) -> Option<BrakeCommand> {
        let engaged = self.applied != BrakeDuties::RELEASED;
        let late = self
            .last_command_t
            .is_none_or(|t| (now - t).is_nan() || now - t > self.stale_after_s);
        if engaged && late {
            self.applied = BrakeDuties::RELEASED;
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
                    delta.brake_left = self.applied.left;
                    delta.brake_right = self.applied.right;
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

    fn check_frame(
        &self,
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
        if let Some(previous) = self.last_frame_t {
            if t <= previous {
                return Err(Fault::TimeBackwards { t, previous });
            }
        }
        let age = input.now - t;
        if age.is_nan() || age > self.stale_after_s {
            return Err(Fault::StaleFrame { age_s: age });
        }
        if let Some(e) = encoder {
            return Err(Fault::Encoder(e));
        }
        if !self.motion.is_known() {
            return Err(Fault::NoOdometry);
        }
        Ok(())
    }

    fn release(&mut self, mut report: StepReport, fault: Fault, now: Time) -> StepReport {
        self.faults.count(&fault);
        self.applied = BrakeDuties::RELEASED;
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

    pub fn grid(&self) -> &OccupancyGrid {
        &self.grid
    }

    pub fn open_space(&self) -> &OpenSpace {
        &self.space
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
        &self.controller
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

#[cfg(test)]
mod tests;
