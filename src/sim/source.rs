//! The simulator as a walker: [`SampleSource`] and [`CommandSink`] over the simulated walker,
//! room, user and Kinect, so that the loop that runs on the devices runs here unchanged.
//!
//! The simulator advances in time slices of [`SLICE_S`] and hands out each slice's samples in time
//! order, then a pause (`Ok(None)`): the loop acts on a slice's frame once the slice is read, so
//! a frame's brake command takes effect at most one slice after it was captured (the real
//! walker's latency is a few milliseconds). Faults can be injected to exercise the fail-safe.

use super::simulator::{SimError, Simulator};
use crate::geometry::Pose2;
use crate::sensors::{BrakeCommand, CommandSink, Sample, SampleSource, SourceError, Time};
use std::collections::VecDeque;

/// How far the simulator advances per slice.
pub const SLICE_S: f64 = 0.005;

/// Faults to inject, by simulated time.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Faults {
    /// From this time on no depth or colour frame arrives (the Kinect stalls).
    pub frames_stop_at: Option<f64>,
    /// At this time the board disappears: every call fails.
    pub device_gone_at: Option<f64>,
}

pub struct SimSource {
    sim: Simulator,
    queue: VecDeque<Sample>,
    scratch: Vec<Sample>,
    faults: Faults,
    slice_end: f64,
    /// The current slice has been handed out and its pause returned.
    paused: bool,
    /// The last command that reached the simulated brakes.
    applied: BrakeCommand,
    sent: u64,
    /// The last command the host tried to send, whether or not it reached the brakes.
    last_attempted: Option<BrakeCommand>,
}

impl SimSource {
    pub fn new(sim: Simulator) -> Self {
        Self::with_faults(sim, Faults::default())
    }

    pub fn with_faults(sim: Simulator, faults: Faults) -> Self {
        SimSource {
            sim,
            queue: VecDeque::new(),
            scratch: Vec::new(),
            faults,
            slice_end: 0.0,
            paused: true,
            applied: BrakeCommand::default(),
            sent: 0,
            last_attempted: None,
        }
    }

    pub fn simulator(&self) -> &Simulator {
        &self.sim
    }

    pub fn into_simulator(self) -> Simulator {
        self.sim
    }

    /// The command the simulated brakes hold now.
    pub fn applied(&self) -> BrakeCommand {
        self.applied
    }

    /// Commands that reached the brakes.
    pub fn commands_sent(&self) -> u64 {
        self.sent
    }

    /// The last command the host tried to send, reached or not (a gone board hears nothing).
    pub fn last_attempted(&self) -> Option<BrakeCommand> {
        self.last_attempted
    }

    fn gone(&self) -> Result<(), SourceError> {
        match self.faults.device_gone_at {
            Some(t) if self.sim.time() >= t => Err(SourceError::DeviceGone {
                device: "board",
                reason: format!("no answer since t = {t} s (injected)"),
            }),
            _ => Ok(()),
        }
    }

    fn advance_slice(&mut self) -> Result<(), SimError> {
        self.slice_end += SLICE_S;
        self.sim.advance(self.slice_end, &mut self.scratch)?;
        let quiet = self
            .faults
            .frames_stop_at
            .is_some_and(|t| self.sim.time() >= t);
        for s in self.scratch.drain(..) {
            if quiet && matches!(s, Sample::Depth(_) | Sample::Rgb(_)) {
                continue;
            }
            self.queue.push_back(s);
        }
        Ok(())
    }
}

impl SampleSource for SimSource {
    fn next_sample(&mut self, _timeout_s: f64) -> Result<Option<Sample>, SourceError> {
        self.gone()?;
        if let Some(s) = self.queue.pop_front() {
            return Ok(Some(s));
        }
        if !self.paused {
            // The slice is read: the loop acts on it before the simulator moves on.
            self.paused = true;
            return Ok(None);
        }
        if self.sim.finished() {
            return Ok(None);
        }
        self.advance_slice()
            .map_err(|e| SourceError::Other(format!("simulator: {e}")))?;
        self.paused = false;
        match self.queue.pop_front() {
            Some(s) => Ok(Some(s)),
            None => {
                self.paused = true;
                Ok(None)
            }
        }
    }

    fn now(&self) -> Time {
        self.sim.time()
    }

    fn finished(&self) -> bool {
        self.sim.finished() && self.queue.is_empty()
    }

    fn real_time(&self) -> bool {
        false
    }

    fn truth(&self) -> Option<Pose2> {
        Some(self.sim.walker().pose())
    }
}

impl CommandSink for SimSource {
    fn send_brakes(&mut self, command: &BrakeCommand) -> Result<(), SourceError> {
        self.last_attempted = Some(*command);
        self.gone()?;
        self.sim.set_brake_command(*command);
        self.applied = *command;
        self.sent += 1;
        Ok(())
    }
}
