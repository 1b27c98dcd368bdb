//! The walker's main loop, the same for the real walker and the simulator: samples from a
//! [`WalkerIo`] go through the pipeline, and its brake commands go back out. Everything that came
//! in and went out can be recorded as a dataset, so any walk can be replayed and evaluated later.
//!
//! The loop owns the fail-safe at the device boundary:
//! - a source error releases both brakes and ends the walk;
//! - a stretch without frames releases them through the pipeline's watchdog;
//! - leaving the loop, for any reason, sends a release.

#[cfg(feature = "kinect")]
pub mod devices;
pub mod simulated;

use crate::dataset::{DatasetError, DatasetWriter};
use crate::pipeline::{FrameInput, Pipeline};
use crate::sensors::{AccelSample, BrakeCommand, DepthFrame, EncoderReading, RgbFrame};
use serde::Serialize;
use std::time::Instant;

/// One sample from the walker's sensors.
#[derive(Debug, Clone, PartialEq)]
pub enum Sample {
    Encoder(EncoderReading),
    Accel(AccelSample),
    Depth(DepthFrame),
    Rgb(RgbFrame),
}

#[derive(Debug, thiserror::Error)]
pub enum IoError {
    #[error("the {device} is gone: {reason}")]
    DeviceGone {
        device: &'static str,
        reason: String,
    },
    #[error("{0}")]
    Other(String),
}

/// The walker's devices: sensors in, brake commands out, on one clock (seconds).
pub trait WalkerIo {
    /// The next sample, waiting at most `timeout_s`; `Ok(None)` when none came in time.
    fn next_sample(&mut self, timeout_s: f64) -> Result<Option<Sample>, IoError>;
    /// Sends a brake command to the board.
    fn send_brakes(&mut self, command: &BrakeCommand) -> Result<(), IoError>;
    /// Now, on the samples' clock.
    fn now(&self) -> f64;
    /// Whether the walk is over (a simulated walk's end; a real walker runs until stopped).
    fn finished(&self) -> bool {
        false
    }
    /// When the sample last returned by `next_sample` reached the laptop, if known (the latency
    /// is measured from then); `None`: when it was returned.
    fn arrived(&self) -> Option<Instant> {
        None
    }
    /// Whether the samples come at the world's pace (the devices), so that a recorder that falls
    /// behind must lose samples rather than hold the walker up; a simulator waits instead.
    fn real_time(&self) -> bool {
        true
    }
}

#[derive(Debug, thiserror::Error)]
pub enum DeployError {
    #[error(transparent)]
    Io(#[from] IoError),
    #[error("recording: {0}")]
    Record(#[from] DatasetError),
}

/// What a walk did.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct DeploySummary {
    pub frames: u64,
    pub braking_frames: u64,
    pub releases_by_watchdog: u64,
    /// Wall-clock time from a depth frame's arrival at the laptop (for the Kinect: its callback)
    /// to its brake command being written to the board, ms.
    pub latency_ms_median: f64,
    pub latency_ms_mean: f64,
    pub latency_ms_max: f64,
    /// Samples and commands left out of the recording because the recorder fell behind.
    pub record_dropped: u64,
    /// Samples the recording refused (time going backwards, values out of range), counted.
    pub record_refused: u64,
    /// Why the walk ended early, if it did (a device error).
    pub ended_by: Option<String>,
}

/// How the loop runs.
pub struct DeployOptions<'a> {
    /// Send the pipeline's commands (`false`: record only, the brakes always released).
    pub brake: bool,
    /// Records every sample and every command sent.
    pub record: Option<&'a mut DatasetWriter>,
    /// Called about once a second with a one-line status.
    pub status: &'a mut dyn FnMut(&str),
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
        status,
    } = options;
    std::thread::scope(|scope| {
        let recorder = record.map(|rec| {
            let (tx, rx) = std::sync::mpsc::sync_channel::<Recorded>(RECORD_QUEUE);
            // A sample the writer refuses (time going backwards, a NaN) is counted and left
            // out; any other error (the disk) ends the recording and the walk.
            let handle = scope.spawn(move || -> Result<u64, DatasetError> {
                let mut refused = 0;
                for item in rx {
                    let written = match item {
                        Recorded::Sample(s) => record_sample(rec, &s),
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
        let mut summary = DeploySummary::default();
        let walked = walk(io, pipeline, brake, tx, status, &mut summary);
        let recorded = match handle {
            Some(h) => h.join().unwrap_or_else(|_| {
                Err(DatasetError::file(
                    "recording",
                    "the recorder thread panicked",
                ))
            }),
            None => Ok(0),
        };
        walked?;
        summary.record_refused = recorded?;
        Ok(summary)
    })
}

/// The loop itself; the recorder (if any) gets every sample and command through `tx`.
fn walk(
    io: &mut dyn WalkerIo,
    pipeline: &mut Pipeline,
    brake: bool,
    tx: Option<std::sync::mpsc::SyncSender<Recorded>>,
    status: &mut dyn FnMut(&str),
    summary: &mut DeploySummary,
) -> Result<(), DeployError> {
    let mut encoders: Vec<EncoderReading> = Vec::new();
    let mut accel: Option<AccelSample> = None;
    let mut rgb: Option<RgbFrame> = None;
    let mut latencies: Vec<f64> = Vec::new();
    let mut last_status = Instant::now();
    let mut frames_since_status = 0u64;
    let mut last_command = BrakeCommand::released(io.now());
    // Hands an item to the recorder; `false` when the recorder has stopped (its error is
    // returned when it is joined).
    let real_time = io.real_time();
    let to_recorder = |item: Recorded, summary: &mut DeploySummary| -> bool {
        let Some(tx) = &tx else { return true };
        if !real_time {
            return tx.send(item).is_ok();
        }
        match tx.try_send(item) {
            Ok(()) => true,
            Err(std::sync::mpsc::TrySendError::Full(_)) => {
                summary.record_dropped += 1;
                true
            }
            Err(std::sync::mpsc::TrySendError::Disconnected(_)) => false,
        }
    };
    let result: Result<(), DeployError> = loop {
        if io.finished() {
            break Ok(());
        }
        let sample = match io.next_sample(0.05) {
            Ok(s) => s,
            Err(e) => {
                // A device gone ends the walk (brakes released below); it is reported, not fatal.
                summary.ended_by = Some(e.to_string());
                break Ok(());
            }
        };
        // When the sample reached the laptop (a frame may have waited in the driver's queue).
        let arrived = io.arrived().unwrap_or_else(Instant::now);
        let mut recorder_alive = true;
        match sample {
            Some(Sample::Encoder(r)) => {
                encoders.push(r);
                recorder_alive = to_recorder(Recorded::Sample(Sample::Encoder(r)), summary);
            }
            Some(Sample::Accel(a)) => {
                accel = Some(a);
                recorder_alive = to_recorder(Recorded::Sample(Sample::Accel(a)), summary);
            }
            Some(Sample::Rgb(f)) => {
                if tx.is_some() {
                    recorder_alive = to_recorder(Recorded::Sample(Sample::Rgb(f.clone())), summary);
                }
                rgb = Some(f);
            }
            Some(Sample::Depth(depth)) => {
                let upto = encoders.partition_point(|r| r.t <= depth.t);
                let report = pipeline.step(&FrameInput {
                    now: io.now(),
                    depth: &depth,
                    encoders: &encoders[..upto],
                    accel: accel.as_ref(),
                    rgb: rgb.as_ref().filter(|f| f.t <= depth.t),
                    landmarks: &[],
                });
                encoders.drain(..upto);
                if rgb.as_ref().is_some_and(|f| f.t <= depth.t) {
                    rgb = None;
                }
                // Stamped when sent (the recording's brakes.txt is in sending order; a frame may
                // have waited in the driver's queue behind a watchdog release).
                let command = if brake {
                    BrakeCommand {
                        t: io.now(),
                        ..report.command
                    }
                } else {
                    BrakeCommand::released(io.now())
                };
                if let Err(e) = io.send_brakes(&command) {
                    summary.ended_by = Some(e.to_string());
                    break Ok(());
                }
                latencies.push(arrived.elapsed().as_secs_f64() * 1e3);
                recorder_alive = to_recorder(Recorded::Brake(command), summary)
                    && to_recorder(Recorded::Sample(Sample::Depth(depth)), summary);
                summary.frames += 1;
                frames_since_status += 1;
                if command.left.max(command.right) > 0.05 {
                    summary.braking_frames += 1;
                }
                last_command = command;
            }
            None => {}
        }
        if !recorder_alive {
            break Ok(());
        }
        if let Some(release) = pipeline.watchdog(io.now()) {
            summary.releases_by_watchdog += 1;
            if let Err(e) = io.send_brakes(&release) {
                summary.ended_by = Some(e.to_string());
                break Ok(());
            }
            if !to_recorder(Recorded::Brake(release), summary) {
                break Ok(());
            }
            last_command = release;
        }
        let since = last_status.elapsed().as_secs_f64();
        if since >= 1.0 {
            let pose = pipeline.localizer().estimate().pose;
            status(&format!(
                "t {:7.1} s | {:4.1} frames/s | latency {:5.2} ms | brakes L {:3.0}% R {:3.0}% | {} at ({:.2}, {:.2}, {:.0} deg)",
                io.now(),
                frames_since_status as f64 / since,
                latencies.last().copied().unwrap_or(0.0),
                100.0 * last_command.left,
                100.0 * last_command.right,
                pipeline.localizer().name(),
                pose.x,
                pose.y,
                pose.heading.to_degrees()
            ));
            last_status = Instant::now();
            frames_since_status = 0;
        }
    };
    // Whatever ended the walk, the brakes end released.
    let release = BrakeCommand::released(io.now());
    if io.send_brakes(&release).is_ok() {
        to_recorder(Recorded::Brake(release), summary);
    }
    latencies.sort_by(f64::total_cmp);
    summary.latency_ms_median = latencies.get(latencies.len() / 2).copied().unwrap_or(0.0);
    summary.latency_ms_max = latencies.last().copied().unwrap_or(0.0);
    if !latencies.is_empty() {
        summary.latency_ms_mean = latencies.iter().sum::<f64>() / latencies.len() as f64;
    }
    result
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

fn record_sample(rec: &mut DatasetWriter, s: &Sample) -> Result<(), DatasetError> {
    match s {
        Sample::Encoder(r) => rec.write_encoder(r),
        Sample::Accel(a) => rec.write_accel(a),
        Sample::Depth(f) => rec.write_depth(f).map(|_| ()),
        Sample::Rgb(f) => rec.write_rgb(f),
    }
}

#[cfg(test)]
mod tests;
