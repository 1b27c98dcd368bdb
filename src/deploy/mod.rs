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
use crate::sensors::{BrakeCommand, Sample, Time, WalkerIo};
use serde::Serialize;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};
use std::time::{Duration, Instant};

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
    /// Times the recorder's writes started failing (a full disk) and it held what came while it
    /// retried; the walk went on braking.
    pub record_stalls: u64,
    /// The last write error, if the recorder stalled.
    pub record_error: Option<String>,
    /// Each run of samples dropped from the recording: the first and last stamp.
    pub record_dropped_spans: Vec<(Time, Time)>,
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

impl Recorded {
    /// A sample's stamp (a command's is its frame's, which may be older than the samples
    /// around it).
    fn sample_t(&self) -> Option<Time> {
        match self {
            Recorded::Sample(s) => Some(s.t()),
            Recorded::Brake(_) => None,
        }
    }
}

/// Runs the walk until the walker is finished or a device fails (then `ended_by` says which);
/// an error only when the recorder thread panicked.
///
/// The recording is written on its own thread, so that encoding images never delays a brake
/// command; if it falls more than [`RECORD_QUEUE`] samples behind a real-time source, samples are
/// left out of the recording and counted (`record_dropped`) rather than holding the walker up (a
/// simulator is waited for instead). A write that fails (a full disk) is retried while the walk
/// goes on; what comes meanwhile waits in the queue, and what it cannot hold is dropped and
/// counted, so the recording keeps everything before the failure and everything after it.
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
    let stalled = AtomicBool::new(false);
    let walk_over = AtomicBool::new(false);
    std::thread::scope(|scope| {
        let recorder = record.map(|rec| {
            let (tx, rx) = std::sync::mpsc::sync_channel::<Recorded>(RECORD_QUEUE);
            let flags = (&stalled, &walk_over);
            (tx, scope.spawn(move || record_all(rec, rx, flags)))
        });
        let (tx, handle) = match recorder {
            Some((tx, h)) => (Some(tx), Some(h)),
            None => (None, None),
        };
        let mut queue = RecorderQueue {
            tx,
            real_time,
            stalled: &stalled,
            dropped: 0,
            dropped_spans: Vec::new(),
            dropping: false,
        };
        let mut line = StatusLine::new(status, &stalled);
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
        walk_over.store(true, Ordering::SeqCst);
        let dropped = queue.dropped;
        let dropped_spans = std::mem::take(&mut queue.dropped_spans);
        drop(queue);
        let tally = match handle {
            Some(h) => h
                .join()
                .map_err(|_| DatasetError::file("recording", "the recorder thread panicked"))?,
            None => RecorderTally::default(),
        };
        Ok(DeploySummary {
            walk,
            record_dropped: dropped + tally.given_up,
            record_refused: tally.refused,
            record_stalls: tally.stalls,
            record_error: tally.last_error,
            record_dropped_spans: dropped_spans,
        })
    })
}

/// How long the recorder waits between attempts at a write that failed (a full disk).
pub const RECORD_RETRY_S: f64 = 0.001;

/// After the walk, how long the recorder goes on trying to write what it still holds while its
/// writes fail, s; then the rest is counted as dropped.
pub const RECORD_GIVE_UP_S: f64 = 2.0;

/// What the recorder thread did.
#[derive(Debug, Default)]
struct RecorderTally {
    refused: u64,
    stalls: u64,
    given_up: u64,
    last_error: Option<String>,
}

/// The recorder thread: writes every item in order. A sample the writer refuses (time going
/// backwards, a NaN) is counted and left out. A write that fails on the disk is tried again
/// until it succeeds, the recorder marked `stalled` meanwhile so that the loop drops (and counts)
/// what the queue cannot hold instead of waiting; the walker never stops for its recording.
/// Once `walk_over`, a disk that stays failed for [`RECORD_GIVE_UP_S`] ends the attempts.
fn record_all(
    rec: &mut DatasetWriter,
    rx: Receiver<Recorded>,
    (stalled, walk_over): (&AtomicBool, &AtomicBool),
) -> RecorderTally {
    let mut tally = RecorderTally::default();
    let mut failing_since: Option<Instant> = None;
    for item in rx {
        loop {
            let written = match &item {
                Recorded::Sample(s) => rec.write_sample(s),
                Recorded::Brake(c) => rec.write_brake(c),
            };
            match written {
                Ok(()) => {
                    failing_since = None;
                    stalled.store(false, Ordering::SeqCst);
                    break;
                }
                Err(DatasetError::NotIncreasing { .. } | DatasetError::BadSample { .. }) => {
                    tally.refused += 1;
                    break;
                }
                Err(e) => {
                    if failing_since.is_none() {
                        tally.stalls += 1;
                        stalled.store(true, Ordering::SeqCst);
                    }
                    tally.last_error = Some(e.to_string());
                    let since = *failing_since.get_or_insert_with(Instant::now);
                    if walk_over.load(Ordering::SeqCst)
                        && since.elapsed().as_secs_f64() > RECORD_GIVE_UP_S
                    {
                        tally.given_up += 1;
                        break;
                    }
                    std::thread::sleep(Duration::from_secs_f64(RECORD_RETRY_S));
                }
            }
        }
    }
    tally
}

/// Hands every sample and command to the recorder thread. From a real-time source, or while
/// the recorder is stalled on its disk, what the queue cannot hold is dropped and counted; from
/// a simulator otherwise the loop waits for room. Stops the walk if the recorder has gone.
struct RecorderQueue<'a> {
    tx: Option<SyncSender<Recorded>>,
    real_time: bool,
    stalled: &'a AtomicBool,
    dropped: u64,
    /// Runs of dropped items: first and last stamp.
    dropped_spans: Vec<(Time, Time)>,
    /// The previous sample was dropped (the next drop extends its span).
    dropping: bool,
}

impl RecorderQueue<'_> {
    fn send(&mut self, item: Recorded) -> Flow {
        let Some(tx) = &self.tx else {
            return Flow::Continue;
        };
        let mut item = item;
        loop {
            let t = item.sample_t();
            match tx.try_send(item) {
                Ok(()) => {
                    self.dropping = false;
                    return Flow::Continue;
                }
                Err(TrySendError::Full(back)) => {
                    if self.real_time || self.stalled.load(Ordering::SeqCst) {
                        self.dropped += 1;
                        if let Some(t) = t {
                            match self.dropped_spans.last_mut() {
                                Some(span) if self.dropping => {
                                    span.0 = span.0.min(t);
                                    span.1 = span.1.max(t);
                                }
                                _ => self.dropped_spans.push((t, t)),
                            }
                            self.dropping = true;
                        }
                        return Flow::Continue;
                    }
                    item = back;
                    std::thread::sleep(Duration::from_micros(100));
                }
                Err(TrySendError::Disconnected(_)) => return Flow::Stop,
            }
        }
    }
}

impl Observer for RecorderQueue<'_> {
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
    recorder_stalled: &'a AtomicBool,
    since: Instant,
    frames: u64,
}

impl<'a> StatusLine<'a> {
    fn new(status: &'a mut dyn FnMut(&str), recorder_stalled: &'a AtomicBool) -> Self {
        StatusLine {
            status,
            recorder_stalled,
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
                "t {:7.1} s | {:4.1} frames/s | latency {:5.2} ms | brakes L {:3.0}% R {:3.0}% | {} at ({:.2}, {:.2}, {:.0} deg){}",
                step.now,
                self.frames as f64 / since,
                step.latency_ms,
                100.0 * c.left,
                100.0 * c.right,
                localizer.name(),
                pose.x,
                pose.y,
                pose.heading.to_degrees(),
                if self.recorder_stalled.load(Ordering::SeqCst) {
                    " | recording stalled (disk), retrying"
                } else {
                    ""
                }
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
