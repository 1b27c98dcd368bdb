//! The walker's main loop on the devices: [`crate::pipeline::drive`] with the recording on its
//! own thread and a status line. The same loop runs against the simulator
//! ([`crate::sim::source::SimSource`]) for `rollator deploy --simulate`.
//!
//! The fail-safe at the device boundary is the loop's: a device error releases both brakes and
//! ends the walk, a stretch without frames releases them through the pipeline's watchdog, and
//! leaving the loop, for any reason, sends a release.

#[cfg(feature = "kinect")]
pub mod devices;

use crate::dataset::{DatasetError, DatasetWriter};
use crate::pipeline::{
    drive, DriveOptions, DriveSummary, Flow, Observer, Pipeline, StepView, TagStage,
};
use crate::sensors::{BrakeCommand, Sample, WalkerIo};
use serde::Serialize;
use std::sync::mpsc::{SyncSender, TrySendError};
use std::time::Instant;

#[derive(Debug, thiserror::Error)]
pub enum DeployError {
    #[error("recording: {0}")]
    Record(#[from] DatasetError),
}

/// What a walk did.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct DeploySummary {
    #[serde(flatten)]
    pub walk: DriveSummary,
    /// Samples and commands left out of the recording because the recorder fell behind.
    pub record_dropped: u64,
    /// Samples the recording refused (time going backwards, values out of range), counted.
    pub record_refused: u64,
}

/// How the loop runs.
pub struct DeployOptions<'a> {
    /// Send the pipeline's commands (`false`: record only, the brakes always released).
    pub brake: bool,
    /// Records every sample and every command sent.
    pub record: Option<&'a mut DatasetWriter>,
    /// The tag detector, when the localizer uses landmarks.
    pub tags: Option<TagStage>,
    /// Called about once a second with a one-line status.
    pub status: &'a mut dyn FnMut(&str),
    /// More observers of the walk (a soak's checks), told after the status line and recorder.
    pub observers: Vec<&'a mut dyn Observer>,
}

/// Samples the recorder thread may hold before the loop drops from the recording (3 s of depth,
/// RGB and encoders at the Kinect's rate).
pub const RECORD_QUEUE: usize = 512;

/// What goes to the recorder thread.
enum Recorded {
    Sample(Sample),
    Brake(BrakeCommand),
}

/// Runs the walk until the walker is finished or a device fails (then `ended_by` says which);
/// an error only when the recording fails.
///
/// The recording is written on its own thread, so that encoding images never delays a brake
/// command; if it falls more than [`RECORD_QUEUE`] samples behind a real-time source, samples are
/// left out of the recording and counted (`record_dropped`) rather than holding the walker up (a
/// simulator is waited for instead).
pub fn run(
    io: &mut dyn WalkerIo,
    pipeline: &mut Pipeline,
    options: DeployOptions<'_>,
) -> Result<DeploySummary, DeployError> {
    let DeployOptions {
        brake,
        record,
        tags,
        status,
        observers: extra,
    } = options;
    let real_time = io.real_time();
    std::thread::scope(|scope| {
        let recorder = record.map(|rec| {
            let (tx, rx) = std::sync::mpsc::sync_channel::<Recorded>(RECORD_QUEUE);
            // A sample the writer refuses (time going backwards, a NaN) is counted and left
            // out; any other error (the disk) ends the recording and the walk.
            let handle = scope.spawn(move || -> Result<u64, DatasetError> {
                let mut refused = 0;
                for item in rx {
                    let written = match item {
                        Recorded::Sample(s) => rec.write_sample(&s),
                        Recorded::Brake(c) => rec.write_brake(&c),
                    };
                    match written {
                        Ok(()) => {}
                        Err(
                            DatasetError::NotIncreasing { .. } | DatasetError::BadSample { .. },
                        ) => refused += 1,
                        Err(e) => return Err(e),
                    }
                }
                Ok(refused)
            });
            (tx, handle)
        });
        let (tx, handle) = match recorder {
            Some((tx, h)) => (Some(tx), Some(h)),
            None => (None, None),
        };
        let mut queue = RecorderQueue {
            tx,
            real_time,
            dropped: 0,
        };
        let mut line = StatusLine::new(status);
        let mut observers: Vec<&mut dyn Observer> = vec![&mut line];
        if queue.tx.is_some() {
            observers.push(&mut queue);
        }
        for o in extra {
            observers.push(o);
        }
        let walk = drive(
            io,
            pipeline,
            DriveOptions {
                brake,
                tags,
                observers,
                release_at_end: true,
            },
        );
        let dropped = queue.dropped;
        drop(queue);
        let recorded = match handle {
            Some(h) => h.join().unwrap_or_else(|_| {
                Err(DatasetError::file(
                    "recording",
                    "the recorder thread panicked",
                ))
            }),
            None => Ok(0),
        };
        Ok(DeploySummary {
            walk,
            record_dropped: dropped,
            record_refused: recorded?,
        })
    })
}

/// Hands every sample and command to the recorder thread; stops the walk when the recorder has
/// stopped (its error is returned when it is joined).
struct RecorderQueue {
    tx: Option<SyncSender<Recorded>>,
    real_time: bool,
    dropped: u64,
}

impl RecorderQueue {
    fn send(&mut self, item: Recorded) -> Flow {
        let Some(tx) = &self.tx else {
            return Flow::Continue;
        };
        if !self.real_time {
            return if tx.send(item).is_ok() {
                Flow::Continue
            } else {
                Flow::Stop
            };
        }
        match tx.try_send(item) {
            Ok(()) => Flow::Continue,
            Err(TrySendError::Full(_)) => {
                self.dropped += 1;
                Flow::Continue
            }
            Err(TrySendError::Disconnected(_)) => Flow::Stop,
        }
    }
}

impl Observer for RecorderQueue {
    fn sample(&mut self, sample: &Sample) -> Flow {
        self.send(Recorded::Sample(sample.clone()))
    }
    fn command(&mut self, command: &BrakeCommand) -> Flow {
        self.send(Recorded::Brake(*command))
    }
}

/// A one-line status about once a second.
struct StatusLine<'a> {
    status: &'a mut dyn FnMut(&str),
    since: Instant,
    frames: u64,
}

impl<'a> StatusLine<'a> {
    fn new(status: &'a mut dyn FnMut(&str)) -> Self {
        StatusLine {
            status,
            since: Instant::now(),
            frames: 0,
        }
    }
}

impl Observer for StatusLine<'_> {
    fn step(&mut self, step: &StepView<'_>) -> Flow {
        self.frames += 1;
        let since = self.since.elapsed().as_secs_f64();
        if since >= 1.0 {
            let localizer = step.pipeline.localizer();
            let pose = localizer.estimate().pose;
            let c = step.command;
            (self.status)(&format!(
                "t {:7.1} s | {:4.1} frames/s | latency {:5.2} ms | brakes L {:3.0}% R {:3.0}% | {} at ({:.2}, {:.2}, {:.0} deg)",
                step.now,
                self.frames as f64 / since,
                step.latency_ms,
                100.0 * c.left,
                100.0 * c.right,
                localizer.name(),
                pose.x,
                pose.y,
                pose.heading.to_degrees()
            ));
            self.since = Instant::now();
            self.frames = 0;
        }
        Flow::Continue
    }
}

/// Keeps freed memory in the process for the rest of the walk, so that the buffers of one frame
/// are not handed back to the kernel and page-faulted in afresh for the next: a depth frame is
/// 1.2 MB, 30 times a second, and faulting it in took about 1.3 ms of every frame's latency. The
/// walk's memory is bounded, so holding on to its peak costs nothing. Process-wide (glibc's
/// `mallopt`); `false` where it is not available or was refused.
pub fn keep_freed_memory() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // Never trim the heaps, keep 64 MB spare at their top, and serve even large blocks
        // from them (no mmap per block).
        const KEEP: libc::c_int = 64 << 20;
        // SAFETY: mallopt only sets allocator parameters; it is safe to call at any time.
        unsafe {
            libc::mallopt(libc::M_TRIM_THRESHOLD, libc::c_int::MAX) == 1
                && libc::mallopt(libc::M_TOP_PAD, KEEP) == 1
                && libc::mallopt(libc::M_MMAP_THRESHOLD, KEEP) == 1
        }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        false
    }
}

#[cfg(test)]
mod tests;
