//! The one loop: samples from a source go through the pipeline, its brake commands go to the sink.
//! The devices (`rollator deploy`), the simulator (`run`, `deploy --simulate`, experiments) and a
//! recording (`replay`, `eval`) all run here; what only some runs need (ground truth, shadow
//! localizers, map snapshots, recording, a status line) is an [`Observer`].
//!
//! The fail-safe at the device boundary:
//! - a source or sink error releases both brakes and ends the walk (`ended_by` says why);
//! - a stretch without frames releases them through the pipeline's watchdog;
//! - a lost board link ([`SourceError::LinkLost`]) releases them and holds them released until
//!   the board reports again (the walk goes on: a cable that comes back resumes braking);
//! - a sample stamped in the future (a clock fault) is stepped, so the pipeline refuses it, but
//!   never handed to the observers, so it cannot poison a recording's time order;
//! - leaving the loop on an error sends a release, and so does leaving it at the end when
//!   [`DriveOptions::release_at_end`] says so (the walker always does).

use super::assemble::FrameAssembler;
use super::tags::{DetectionStats, Handoff, TagStage};
use super::FUTURE_TOLERANCE_S;
use super::{FrameInput, Pipeline, StepReport};
use crate::landmarks::RejectionCounts;
use crate::sensors::{BrakeCommand, Sample, SourceError, Time, WalkerIo};
use std::time::Instant;

/// Whether an observer lets the walk go on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    Continue,
    /// End the walk (the brakes are released); the observer keeps its reason.
    Stop,
}

/// One frame's step, as observers see it.
pub struct StepView<'a> {
    /// Now on the source's clock, when the step ran.
    pub now: Time,
    pub input: &'a FrameInput<'a>,
    pub report: &'a StepReport,
    /// The command sent (released when not braking).
    pub command: &'a BrakeCommand,
    /// The loop sent a release instead of the pipeline's command: a walk that records only, or
    /// a lost board link.
    pub held_released: bool,
    pub pipeline: &'a Pipeline,
    /// The walker's true pose, where the source knows it.
    pub truth: Option<crate::geometry::Pose2>,
    /// Wall-clock ms of the pipeline step, and from the frame's arrival to its command sent.
    pub step_ms: f64,
    pub latency_ms: f64,
}

/// What a run needs besides the brakes: every hook has a default that does nothing.
pub trait Observer {
    /// Every sample the source gave, after any step it completed.
    fn sample(&mut self, _sample: &Sample) -> Flow {
        Flow::Continue
    }
    /// Every frame stepped, after its command was sent.
    fn step(&mut self, _step: &StepView<'_>) -> Flow {
        Flow::Continue
    }
    /// Every command sent: a frame's, a watchdog release, the final release.
    fn command(&mut self, _command: &BrakeCommand) -> Flow {
        Flow::Continue
    }
}

/// How the loop runs.
pub struct DriveOptions<'a> {
    /// Send the pipeline's commands (`false`: the brakes stay released, as `rollator record`).
    pub brake: bool,
    /// The tag detector, when a localizer uses landmarks.
    pub tags: Option<TagStage>,
    pub observers: Vec<&'a mut dyn Observer>,
    /// Send a release when the source is finished, not only when the walk ends on an error (the
    /// walker itself does; a finished simulation or recording has nothing left to brake).
    pub release_at_end: bool,
}

impl<'a> DriveOptions<'a> {
    pub fn braking() -> Self {
        DriveOptions {
            brake: true,
            tags: None,
            observers: Vec::new(),
            release_at_end: false,
        }
    }
}

/// What a walk did.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct DriveSummary {
    pub frames: u64,
    /// Frames whose command had a brake above 5% duty.
    pub braking_frames: u64,
    pub releases_by_watchdog: u64,
    /// Times the board link was lost (each released the brakes until the board reported again).
    pub link_losses: u64,
    /// Samples stamped more than [`FUTURE_TOLERANCE_S`] ahead of the loop's clock: stepped (the
    /// pipeline refuses such frames) but not handed to the observers (nor recorded).
    pub future_samples: u64,
    /// Wall-clock time of the pipeline steps, ms.
    pub step_ms_mean: f64,
    pub step_ms_max: f64,
    /// Wall-clock time from a depth frame's arrival (for the Kinect: its callback) to its brake
    /// command written, ms.
    pub latency_ms_median: f64,
    pub latency_ms_mean: f64,
    pub latency_ms_max: f64,
    /// Why the walk ended early, if it did (a device error, an observer stopping it).
    pub ended_by: Option<String>,
    /// The tag detector's counts and timing, when it ran.
    pub tags: Option<RejectionCounts>,
    #[serde(skip)]
    pub detection: Option<DetectionStats>,
}

/// Why the walk ended early: a device's error or an observer stopping it.
type Ended = Result<(), String>;

const STOPPED: &str = "stopped by an observer";

/// Runs the walk until the source is finished, a device fails or an observer stops it.
pub fn drive(
    io: &mut dyn WalkerIo,
    pipeline: &mut Pipeline,
    options: DriveOptions<'_>,
) -> DriveSummary {
    let release_at_end = options.release_at_end;
    let mut walk = Walk {
        real_time: io.real_time(),
        io,
        brake: options.brake,
        tags: options.tags,
        observers: options.observers,
        summary: DriveSummary::default(),
        latencies: Vec::new(),
        step_total_ms: 0.0,
        link_down: false,
    };
    let mut assembler = FrameAssembler::new(walk.real_time);
    let ended = walk.run(pipeline, &mut assembler);
    // Whatever ended the walk, the brakes end released (a finished simulation or recording has
    // nothing left to brake).
    if ended.is_err() || release_at_end {
        let release = BrakeCommand::released(walk.io.now());
        if walk.io.send_brakes(&release).is_ok() {
            notify(&mut walk.observers, |o| o.command(&release));
        }
        pipeline.release_brakes();
    }
    walk.summary.ended_by = ended.err();
    walk.finish()
}

/// The loop's state between samples.
struct Walk<'a, 'o> {
    io: &'a mut dyn WalkerIo,
    real_time: bool,
    brake: bool,
    tags: Option<TagStage>,
    observers: Vec<&'o mut dyn Observer>,
    summary: DriveSummary,
    latencies: Vec<f64>,
    step_total_ms: f64,
    /// The board link is lost: commands go out released until the board reports again.
    link_down: bool,
}

impl Walk<'_, '_> {
    /// Sample by sample until the source is finished (`Ok`) or the walk must end (`Err`).
    fn run(&mut self, pipeline: &mut Pipeline, assembler: &mut FrameAssembler) -> Ended {
        loop {
            let finished = self.io.finished();
            let mut next = if finished {
                None
            } else {
                match self.io.next_sample(0.05) {
                    Ok(next) => next,
                    Err(SourceError::LinkLost { .. }) => {
                        self.lose_link(pipeline)?;
                        None
                    }
                    Err(e) => return Err(e.to_string()),
                }
            };
            let arrived = self.io.arrived().unwrap_or_else(Instant::now);
            if next.is_none() {
                // The source paused or ended: a held frame is complete.
                assembler.flush();
            }
            // The assembler may hand the sample back to be pushed again after a step: it is
            // told to the observers once.
            let mut told = false;
            loop {
                if let Some(s) = next.take() {
                    if !told {
                        told = true;
                        if matches!(s, Sample::Encoder(_)) {
                            // The board reports again: its link is back.
                            self.link_down = false;
                        }
                        if !matches!(s, Sample::Depth(_)) && self.tell_sample(&s) {
                            return Err(STOPPED.into());
                        }
                    }
                    next = assembler.push(s);
                }
                if assembler.has_ready() {
                    self.step_frame(pipeline, assembler, arrived)?;
                }
                if next.is_none() {
                    break;
                }
            }
            if let Some(release) = pipeline.watchdog(self.io.now()) {
                self.summary.releases_by_watchdog += 1;
                self.io.send_brakes(&release).map_err(|e| e.to_string())?;
                if notify(&mut self.observers, |o| o.command(&release)) {
                    return Err(STOPPED.into());
                }
            }
            if finished {
                return Ok(());
            }
        }
    }

    /// Steps the assembler's ready frame: its tags to or from the detector, the pipeline, the
    /// command sent, the observers told.
    fn step_frame(
        &mut self,
        pipeline: &mut Pipeline,
        assembler: &mut FrameAssembler,
        arrived: Instant,
    ) -> Ended {
        // A deterministic source's frame is complete when it is stepped: its latency is the step
        // and the send (what the loop waited for before is the source's pace).
        let arrived = if self.real_time {
            arrived
        } else {
            Instant::now()
        };
        // The colour frame goes to the detector: before the step when its tags are used by this
        // very frame, else after it.
        let mut rgb = assembler.take_ready_rgb();
        let mut detected = Vec::new();
        if let Some(stage) = self.tags.as_mut() {
            if stage.handoff() == Handoff::SameFrame {
                if let Some((rgb, depth)) = rgb.take() {
                    stage.submit(rgb, depth, arrived, Some(pipeline.localizer()));
                }
            }
            detected = stage.take();
        }
        let rgb = rgb.map(|(rgb, _)| rgb);
        let now = self.io.now();
        let Some((stepped, depth)) = assembler.step_ready(now, &detected, |input| {
            self.step(pipeline, input, now, arrived)
        }) else {
            return Ok(());
        };
        let stop = stepped?;
        if let (Some(stage), Some(rgb)) = (self.tags.as_mut(), rgb) {
            stage.submit(rgb, &depth, arrived, Some(pipeline.localizer()));
        }
        let depth = Sample::Depth(depth);
        if stop | self.tell_sample(&depth) {
            return Err(STOPPED.into());
        }
        Ok(())
    }

    /// One pipeline step and its command; `Ok(true)` when an observer stops the walk.
    fn step(
        &mut self,
        pipeline: &mut Pipeline,
        input: &FrameInput<'_>,
        now: Time,
        arrived: Instant,
    ) -> Result<bool, String> {
        let clock = Instant::now();
        let report = pipeline.step(input);
        let step_ms = clock.elapsed().as_secs_f64() * 1e3;
        // A real-time walker stamps a command when it is sent (a frame may have waited in the
        // driver's queue); a deterministic run at the frame's instant.
        let t = if self.real_time {
            self.io.now()
        } else {
            report.command.t
        };
        let held_released = !self.brake || self.link_down;
        let command = if !held_released {
            BrakeCommand {
                t,
                ..report.command
            }
        } else {
            BrakeCommand::released(t)
        };
        self.io.send_brakes(&command).map_err(|e| e.to_string())?;
        if self.link_down {
            // What the pipeline decided never reached the wheels.
            pipeline.release_brakes();
        }
        let latency_ms = arrived.elapsed().as_secs_f64() * 1e3;
        self.latencies.push(latency_ms);
        self.step_total_ms += step_ms;
        let s = &mut self.summary;
        s.step_ms_max = s.step_ms_max.max(step_ms);
        s.frames += 1;
        if command.left.max(command.right) > 0.05 {
            s.braking_frames += 1;
        }
        let view = StepView {
            now,
            input,
            report: &report,
            command: &command,
            held_released,
            pipeline,
            truth: self.io.truth(),
            step_ms,
            latency_ms,
        };
        Ok(notify(&mut self.observers, |o| o.step(&view))
            | notify(&mut self.observers, |o| o.command(&command)))
    }

    /// The board link is lost: a release (in case the board still hears), counted once per loss;
    /// the brakes stay released until the board reports again.
    fn lose_link(&mut self, pipeline: &mut Pipeline) -> Ended {
        if self.link_down {
            return Ok(());
        }
        self.link_down = true;
        self.summary.link_losses += 1;
        pipeline.release_brakes();
        let release = BrakeCommand::released(self.io.now());
        if self.io.send_brakes(&release).is_ok()
            && notify(&mut self.observers, |o| o.command(&release))
        {
            return Err(STOPPED.into());
        }
        Ok(())
    }

    /// Hands a sample to the observers, unless it is stamped in the future (counted instead);
    /// `true` when one of them stops the walk.
    fn tell_sample(&mut self, sample: &Sample) -> bool {
        if sample.t() > self.io.now() + FUTURE_TOLERANCE_S {
            self.summary.future_samples += 1;
            return false;
        }
        notify(&mut self.observers, |o| o.sample(sample))
    }

    /// The summary with its timing statistics and the detector's counts.
    fn finish(mut self) -> DriveSummary {
        let s = &mut self.summary;
        if s.frames > 0 {
            s.step_ms_mean = self.step_total_ms / s.frames as f64;
        }
        let l = &mut self.latencies;
        l.sort_by(f64::total_cmp);
        s.latency_ms_median = l.get(l.len() / 2).copied().unwrap_or(0.0);
        s.latency_ms_max = l.last().copied().unwrap_or(0.0);
        if !l.is_empty() {
            s.latency_ms_mean = l.iter().sum::<f64>() / l.len() as f64;
        }
        if let Some(stage) = &self.tags {
            s.tags = Some(stage.counts());
            s.detection = Some(stage.stats().clone());
        }
        self.summary
    }
}

/// Tells every observer; `true` when one of them stops the walk.
fn notify(
    observers: &mut [&mut dyn Observer],
    mut f: impl FnMut(&mut dyn Observer) -> Flow,
) -> bool {
    let mut stop = false;
    for o in observers.iter_mut() {
        stop |= f(&mut **o) == Flow::Stop;
    }
    stop
}
