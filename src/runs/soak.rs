//! The fault soak: simulated walks through the walker's own loop ([`crate::deploy::run`], the
//! recorder included) with a fault injected every 5-15 s ([`crate::sim::inject`]), each checked:
//! the brakes released within the fault's bound and kept released while it lasts (braking going
//! on, for the recorder's full disk), braking back within [`RESUME_BOUND_S`] of it clearing,
//! every sample the loop received in the recording (but those the recorder had to drop, counted,
//! while its disk was full), and the recording valid and replayable.

use crate::config::{Calibration, RunConfig};
use crate::dataset::{validate, Dataset, DatasetConfig, DatasetError, DatasetWriter, Stream};
use crate::deploy::{DeployError, DeployOptions};
use crate::pipeline::{
    Fault, Flow, Handoff, Observer, Pipeline, PipelineError, StepView, TagStage,
};
use crate::progress::Progress;
use crate::sensors::Sample;
use crate::sensors::Time;
use crate::sim::inject::{
    Delivered, DiskGate, Episode, FaultKind, FaultSchedule, Injector, InjectorSettings,
};
use crate::sim::simulator::{SimError, SimSettings, Simulator};
use crate::sim::source::{SimSource, SLICE_S};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Braking must be back this soon after a fault clears, s.
pub const RESUME_BOUND_S: f64 = 1.0;

/// The longest single walk of a soak, s (a walk also ends when its user arrives).
pub const MAX_WALK_S: f64 = 600.0;

#[derive(Debug, thiserror::Error)]
pub enum SoakError {
    #[error("simulator: {0}")]
    Sim(#[from] SimError),
    #[error("pipeline: {0}")]
    Pipeline(#[from] PipelineError),
    #[error("tag detector: {0}")]
    Tags(#[from] crate::landmarks::LandmarkError),
    #[error("recording: {0}")]
    Record(#[from] DatasetError),
    #[error("the walk: {0}")]
    Deploy(#[from] DeployError),
    #[error("{0}: {1}")]
    Io(PathBuf, std::io::Error),
}

/// What a soak runs.
#[derive(Debug, Clone)]
pub struct SoakSettings {
    /// Simulated time in all, s (walks one after another, each a new seed).
    pub duration_s: f64,
    pub seed: u64,
    /// The walk's world, floor and user, as for `rollator deploy --simulate`.
    pub walk: SimSettings,
    /// Each walk is recorded into `dir/walk-K`, removed once checked unless `keep_recordings`.
    pub dir: PathBuf,
    pub keep_recordings: bool,
}

/// One fault kind's figures.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct FaultRow {
    pub kind: String,
    pub injected: u64,
    /// Struck while a brake was on.
    pub while_braking: u64,
    /// Both brakes released within `release_bound_s` of the fault (and, for a fault that lasts,
    /// kept released from then to its end).
    pub released_in_time: u64,
    pub worst_release_s: f64,
    pub release_bound_s: f64,
    /// The longest a brake was on while a fault lasted, s (within the release bound: the board's
    /// watchdog for a cut link, the staleness limit for a blind camera).
    pub worst_braking_during_s: f64,
    /// Braking back (a fault-free step whose command reached the brakes) within
    /// [`RESUME_BOUND_S`] of the fault clearing.
    pub resumed: u64,
    pub worst_resume_s: f64,
    /// Faults whose walk ended before braking could be back (not counted either way).
    pub walk_ended: u64,
}

/// What a soak found; [`SoakReport::passed`] when `problems` is empty.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct SoakReport {
    pub simulated_s: f64,
    pub walks: u64,
    pub frames: u64,
    pub rows: Vec<FaultRow>,
    /// Samples the loop received, and those in the recordings (all streams).
    pub samples_received: u64,
    pub samples_recorded: u64,
    /// Received, not recorded, and neither a misstamped frame the loop refused to keep nor a
    /// sample dropped (and counted) while the recorder's disk was full.
    pub samples_lost: u64,
    /// Dropped by the recorder, counted, while its disk was full (the queue holds about 2 s).
    pub samples_dropped_disk_full: u64,
    /// Times the recorder's writes failed and it waited for its disk.
    pub record_stalls: u64,
    /// The latest a recorder dropped a sample after its disk had cleared, s of simulated time
    /// (the recorder notices within a millisecond of wall time, which the simulator runs through
    /// several times faster, then writes its first held sample).
    pub worst_record_drop_after_disk_s: f64,
    pub misstamped_frames: u64,
    pub recordings_valid: u64,
    pub recordings_replayed: u64,
    pub link_losses: u64,
    pub board_watchdog_releases: u64,
    pub pipeline_watchdog_releases: u64,
    pub commands_lost_on_the_link: u64,
    /// Every failed check, one line each.
    pub problems: Vec<String>,
}

impl SoakReport {
    pub fn passed(&self) -> bool {
        self.problems.is_empty()
    }

    /// The table per fault kind, markdown.
    pub fn markdown(&self) -> String {
        let mut s = String::from(
            "| fault | injected | while braking | released in time | worst release | bound | longest braking during it | resumed | worst resume | walk ended |\n|---|---|---|---|---|---|---|---|---|---|\n",
        );
        for r in &self.rows {
            if r.kind == FaultKind::DiskFull.name() {
                s += &format!(
                    "| {} | {} | {} | not released: braking goes on | | | {:.0} ms | {} | {:.0} ms | {} |\n",
                    r.kind,
                    r.injected,
                    r.while_braking,
                    1e3 * r.worst_braking_during_s,
                    r.resumed,
                    1e3 * r.worst_resume_s,
                    r.walk_ended
                );
                continue;
            }
            s += &format!(
                "| {} | {} | {} | {} | {:.0} ms | {:.0} ms | {:.0} ms | {} | {:.0} ms | {} |\n",
                r.kind,
                r.injected,
                r.while_braking,
                r.released_in_time,
                1e3 * r.worst_release_s,
                1e3 * r.release_bound_s,
                1e3 * r.worst_braking_during_s,
                r.resumed,
                1e3 * r.worst_resume_s,
                r.walk_ended
            );
        }
        s += &format!(
            "\n{:.0} s simulated in {} walks, {} frames; samples received {}, recorded {}, lost {} ({} misstamped frames refused, as they must be; {} dropped and counted while the recorder's disk was full, in {} stalls, the last at most {:.0} ms after the disk cleared); recordings valid {}/{}, replayed {}/{}; link losses {}, board watchdog releases {}, pipeline watchdog releases {}, commands lost on a cut link {}.\n",
            self.simulated_s,
            self.walks,
            self.frames,
            self.samples_received,
            self.samples_recorded,
            self.samples_lost,
            self.misstamped_frames,
            self.samples_dropped_disk_full,
            self.record_stalls,
            1e3 * self.worst_record_drop_after_disk_s,
            self.recordings_valid,
            self.walks,
            self.recordings_replayed,
            self.walks,
            self.link_losses,
            self.board_watchdog_releases,
            self.pipeline_watchdog_releases,
            self.commands_lost_on_the_link,
        );
        if self.problems.is_empty() {
            s += "\nEvery check passed.\n";
        } else {
            s += &format!("\n{} checks failed:\n", self.problems.len());
            for p in &self.problems {
                s += &format!("- {p}\n");
            }
        }
        s
    }
}

/// The release bound of a fault kind, s: the faulty frame's own step for a spoiled frame, the
/// next frame's for a spoiled encoder report, the staleness limit for a stall or a blind camera, the board's
/// watchdog for a cut link, at once for a reset board; each plus two simulator slices (a step
/// runs when its slice has been read).
pub fn release_bound_s(kind: FaultKind, config: &RunConfig, calibration: &Calibration) -> f64 {
    let frame = 1.0 / calibration.kinect.frame_rate_hz;
    let slack = 2.0 * SLICE_S;
    slack
        + match kind {
            FaultKind::KinectStall => config.control.stale_after_s,
            FaultKind::NanFrame | FaultKind::FutureFrame | FaultKind::BackwardsFrame => 0.0,
            // The first blind frame comes at most a frame after the onset, and the limit is
            // passed at the first frame beyond it.
            FaultKind::Blind => config.control.stale_after_s + 2.0 * frame,
            FaultKind::EncoderJump | FaultKind::CounterReset => frame,
            FaultKind::LinkCut => crate::hw::protocol::WATCHDOG_TIMEOUT_S,
            FaultKind::BoardReset => 0.0,
            // Not released: braking goes on while the recorder waits for its disk.
            FaultKind::DiskFull => 0.0,
        }
}

/// Runs the soak; `progress` counts simulated seconds.
pub fn soak(
    config: &RunConfig,
    calibration: &Calibration,
    settings: &SoakSettings,
    progress: &dyn Progress,
) -> Result<SoakReport, SoakError> {
    progress.set_length(settings.duration_s.ceil() as u64);
    let mut report = SoakReport::default();
    let mut episodes: Vec<(Episode, Outcome)> = Vec::new();
    let mut schedule = FaultSchedule::new(settings.seed);
    let mut k = 0u64;
    while report.simulated_s < settings.duration_s - 1.0 {
        let walk = soak_walk(k, config, calibration, settings, &mut schedule, &mut report)?;
        progress.inc(walk.simulated_s.round() as u64);
        report.simulated_s += walk.simulated_s;
        episodes.extend(walk.episodes);
        k += 1;
    }
    report.walks = k;
    report.rows = tabulate(&episodes, config, calibration, &mut report.problems);
    Ok(report)
}

/// How an episode ended for the loop.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Outcome {
    /// Braking was back this long after the fault cleared.
    Resumed(f64),
    NotResumed,
    WalkEnded,
}

struct WalkResult {
    simulated_s: f64,
    episodes: Vec<(Episode, Outcome)>,
}

/// One walk: simulated, faulted, recorded, checked, replayed.
fn soak_walk(
    k: u64,
    config: &RunConfig,
    calibration: &Calibration,
    settings: &SoakSettings,
    schedule: &mut FaultSchedule,
    report: &mut SoakReport,
) -> Result<WalkResult, SoakError> {
    let mut sim_settings = settings.walk.clone();
    sim_settings.seed = settings.seed.wrapping_add(k);
    sim_settings.duration_s = (settings.duration_s - report.simulated_s).min(MAX_WALK_S);
    let sim = Simulator::new(sim_settings, calibration)?;
    let start = sim.walker().pose();
    let mut pipeline = Pipeline::new(config, calibration, start)?;
    let tags = TagStage::for_config(config, calibration, Handoff::NextFrame)?;
    let injector_settings = InjectorSettings::new(
        settings.seed,
        calibration.encoders.counter_bits,
        crate::hw::protocol::WATCHDOG_TIMEOUT_S,
    );
    let disk = DiskGate::new();
    let mut io = Injector::with_schedule(SimSource::new(sim), injector_settings, schedule.clone())
        .with_disk(disk.clone());
    let dir = settings.dir.join(format!("walk-{k}"));
    if dir.exists() {
        std::fs::remove_dir_all(&dir).map_err(|e| SoakError::Io(dir.clone(), e))?;
    }
    let mut writer = DatasetWriter::create(
        &dir,
        &DatasetConfig {
            name: format!("rollator soak, walk {k}"),
            ..DatasetConfig::default()
        },
    )?
    .with_storage(disk.storage());
    let mut steps = StepLog::default();
    let summary = crate::deploy::run(
        &mut io,
        &mut pipeline,
        DeployOptions {
            brake: true,
            record: Some(&mut writer),
            tags,
            status: &mut |_| {},
            observers: vec![&mut steps],
        },
    )?;
    writer.finish()?;
    *schedule = io.schedule();
    let end = io.simulator().time();
    let name = format!("walk {k} (seed {})", settings.seed.wrapping_add(k));
    if let Some(why) = &summary.walk.ended_by {
        report
            .problems
            .push(format!("{name}: the walk ended early: {why}"));
    }
    let delivered = io.delivered();
    report.frames += summary.walk.frames;
    report.link_losses += summary.walk.link_losses;
    report.board_watchdog_releases += delivered.board_watchdog_releases;
    report.pipeline_watchdog_releases += summary.walk.releases_by_watchdog;
    report.commands_lost_on_the_link += delivered.commands_lost;
    report.record_stalls += summary.record_stalls;
    let disk_full: Vec<(Time, Time)> = io
        .episodes()
        .iter()
        .filter(|e| e.kind == FaultKind::DiskFull)
        .map(|e| (e.start, e.end))
        .collect();
    for e in io.episodes().iter().filter(|e| !e.kind.releases()) {
        let held = steps.held_within(e);
        if held > 0 {
            report.problems.push(format!(
                "{name}: {} at {:.2} s: {held} steps did not brake normally while it lasted",
                e.kind.name(),
                e.start
            ));
        }
    }
    check_drops(&name, &summary.record_dropped_spans, &disk_full, report);
    let received = Received {
        samples: &steps.samples,
        dropped: &summary.record_dropped_spans,
        counted_drops: summary.record_dropped,
    };
    check_recording(
        &name,
        &dir,
        &delivered,
        &received,
        config,
        calibration,
        report,
    );
    if !settings.keep_recordings {
        std::fs::remove_dir_all(&dir).map_err(|e| SoakError::Io(dir.clone(), e))?;
    }
    let episodes = io
        .episodes()
        .iter()
        .map(|e| (e.clone(), steps.outcome(e, end)))
        .collect();
    Ok(WalkResult {
        simulated_s: end,
        episodes,
    })
}

/// What the loop received in one walk, for [`check_recording`].
struct Received<'a> {
    /// Every sample the loop's observers were handed, in order: its stream and stamp.
    samples: &'a [(Stream, i64)],
    /// The runs of samples the loop dropped from the recording (first and last stamp).
    dropped: &'a [(Time, Time)],
    /// Samples and commands the loop counted as dropped from the recording.
    counted_drops: u64,
}

fn micros(t: Time) -> i64 {
    (t * 1e6).round() as i64
}

/// The stamps the recording holds, by stream, sorted.
fn recorded_stamps(dataset: &Dataset) -> BTreeMap<Stream, Vec<i64>> {
    let mut m: BTreeMap<Stream, Vec<i64>> = BTreeMap::new();
    let mut put = |s: Stream, ts: Vec<Time>| {
        let mut v: Vec<i64> = ts.into_iter().map(micros).collect();
        v.sort_unstable();
        m.insert(s, v);
    };
    put(Stream::Depth, dataset.depth_stamps());
    put(Stream::Rgb, dataset.rgb_stamps());
    put(
        Stream::Accelerometer,
        dataset.accelerometer().iter().map(|a| a.t).collect(),
    );
    put(
        Stream::Encoders,
        dataset.encoder_readings().iter().map(|r| r.t).collect(),
    );
    put(
        Stream::Velocity,
        dataset.velocities().iter().map(|v| v.t).collect(),
    );
    put(
        Stream::Landmarks,
        dataset.landmarks().iter().map(|l| l.t).collect(),
    );
    put(
        Stream::GroundTruth,
        dataset
            .ground_truth()
            .map(|g| g.stamps.clone())
            .unwrap_or_default(),
    );
    m
}

/// Every sample the loop received is in the recording, but for the misstamped frames it must
/// refuse and what the recorder dropped, counted, while its disk was full; the recording passes
/// `dataset check`, and it replays frame for frame.
fn check_recording(
    name: &str,
    dir: &std::path::Path,
    delivered: &Delivered,
    received: &Received<'_>,
    config: &RunConfig,
    calibration: &Calibration,
    report: &mut SoakReport,
) {
    report.samples_received += received.samples.len() as u64;
    report.misstamped_frames += delivered.misstamped_depth;
    if let Err(e) = validate(dir) {
        report
            .problems
            .push(format!("{name}: the recording is not valid: {e}"));
        return;
    }
    report.recordings_valid += 1;
    let dataset = match Dataset::open(dir) {
        Ok(d) => d,
        Err(e) => {
            report.problems.push(format!("{name}: {e}"));
            return;
        }
    };
    let recorded = recorded_stamps(&dataset);
    report.samples_recorded += recorded.values().map(|v| v.len() as u64).sum::<u64>();
    let mut newest: BTreeMap<Stream, i64> = BTreeMap::new();
    let (mut refused, mut dropped, mut lost) = (0u64, 0u64, Vec::new());
    for &(stream, us) in received.samples {
        // A stamp not after its stream's newest is one the recorder must refuse (equal ones are
        // allowed only for the landmarks of one image).
        let in_order = newest
            .get(&stream)
            .is_none_or(|&n| us > n || (stream == Stream::Landmarks && us == n));
        if !in_order {
            refused += 1;
            continue;
        }
        newest.insert(stream, us);
        let kept = recorded
            .get(&stream)
            .is_some_and(|v| v.binary_search(&us).is_ok());
        if kept {
            continue;
        }
        let within = |&(a, b): &(Time, Time)| us >= micros(a) && us <= micros(b);
        if received.dropped.iter().any(within) {
            dropped += 1;
        } else {
            lost.push((stream, us as f64 * 1e-6));
        }
    }
    report.samples_dropped_disk_full += dropped;
    report.samples_lost += lost.len() as u64;
    if refused > delivered.misstamped_depth {
        report.problems.push(format!(
            "{name}: {refused} samples out of order reached the recorder, {} misstamped frames injected",
            delivered.misstamped_depth
        ));
    }
    if let Some(&(stream, t)) = lost.first() {
        report.problems.push(format!(
            "{name}: {} samples received are not in the recording, the first in {} at {t:.3} s",
            lost.len(),
            stream.file_name()
        ));
    }
    if dropped > received.counted_drops {
        report.problems.push(format!(
            "{name}: {dropped} samples missing where the loop dropped, {} drops counted",
            received.counted_drops
        ));
    }
    match super::replay::replay(&dataset, config, calibration, &crate::progress::Silent) {
        Ok(replay) if replay.summary.frames == dataset.len(Stream::Depth) as u64 => {
            report.recordings_replayed += 1;
        }
        Ok(replay) => report.problems.push(format!(
            "{name}: the replay stepped {} of {} recorded frames",
            replay.summary.frames,
            dataset.len(Stream::Depth)
        )),
        Err(e) => report
            .problems
            .push(format!("{name}: the recording does not replay: {e}")),
    }
}

/// Every run of drops from the recording started while the recorder's disk was full (with its
/// first sample stamped at most a simulator slice before the disk filled), and ended within
/// [`RESUME_BOUND_S`] of it clearing.
fn check_drops(
    name: &str,
    dropped: &[(Time, Time)],
    disk_full: &[(Time, Time)],
    report: &mut SoakReport,
) {
    // The simulator is read a slice at a time, and the fault strikes when a slice is read: the
    // samples of that slice stamped before it are handed on after it.
    let early = micros(SLICE_S);
    for &(first, last) in dropped {
        let Some(&(_, cleared)) = disk_full
            .iter()
            .find(|&&(a, b)| micros(first) >= micros(a) - early && micros(first) <= micros(b))
        else {
            report.problems.push(format!(
                "{name}: samples from {first:.3} s to {last:.3} s dropped from the recording with the disk not full"
            ));
            continue;
        };
        let after = last - cleared;
        report.worst_record_drop_after_disk_s = report.worst_record_drop_after_disk_s.max(after);
        if after > RESUME_BOUND_S {
            report.problems.push(format!(
                "{name}: the recording dropped samples until {last:.3} s, {:.0} ms after the disk cleared",
                1e3 * after
            ));
        }
    }
}

/// The stream a sample is recorded in.
fn stream_of(sample: &Sample) -> Stream {
    match sample {
        Sample::Encoder(_) => Stream::Encoders,
        Sample::Velocity(_) => Stream::Velocity,
        Sample::Accel(_) => Stream::Accelerometer,
        Sample::Depth(_) => Stream::Depth,
        Sample::Rgb(_) => Stream::Rgb,
        Sample::Landmark(_) => Stream::Landmarks,
        Sample::GroundTruth(_) => Stream::GroundTruth,
    }
}

/// Each step: its frame's time, when it ran, and whether it was a normal one (the pipeline's own
/// command sent, and no fault but the scene's).
#[derive(Debug, Default)]
struct StepLog {
    steps: Vec<(Time, Time, bool)>,
    /// Every sample handed to the observers (and so to the recorder): stream and stamp in µs.
    samples: Vec<(Stream, i64)>,
}

impl Observer for StepLog {
    fn sample(&mut self, sample: &Sample) -> Flow {
        self.samples.push((stream_of(sample), micros(sample.t())));
        Flow::Continue
    }

    fn step(&mut self, step: &StepView<'_>) -> Flow {
        // A blind step after a fault is the scene's (a walker that rolled up to a wall, nearer
        // than the Kinect's minimum range): the loop is acting on its frames again.
        let scene = matches!(step.report.fault, None | Some(Fault::Blind { .. }));
        let normal = scene && !step.held_released;
        self.steps.push((step.input.depth.t, step.now, normal));
        Flow::Continue
    }
}

impl StepLog {
    /// Steps of frames within `e` that did not run normally.
    fn held_within(&self, e: &Episode) -> usize {
        self.steps
            .iter()
            .filter(|(frame_t, _, normal)| !normal && *frame_t >= e.start && *frame_t <= e.end)
            .count()
    }

    /// When braking was back after `e`: the first normal step of a frame after the fault.
    fn outcome(&self, e: &Episode, walk_end: Time) -> Outcome {
        let back = self
            .steps
            .iter()
            .find(|(frame_t, now, normal)| *normal && *frame_t > e.end && *now >= e.end);
        match back {
            Some((_, now, _)) if now - e.end <= RESUME_BOUND_S => Outcome::Resumed(now - e.end),
            _ if e.end + RESUME_BOUND_S > walk_end => Outcome::WalkEnded,
            _ => Outcome::NotResumed,
        }
    }
}

/// The table per kind, every failed check pushed onto `problems`.
fn tabulate(
    episodes: &[(Episode, Outcome)],
    config: &RunConfig,
    calibration: &Calibration,
    problems: &mut Vec<String>,
) -> Vec<FaultRow> {
    let mut rows: BTreeMap<FaultKind, FaultRow> = FaultKind::ALL
        .iter()
        .map(|&k| {
            (
                k,
                FaultRow {
                    kind: k.name().to_string(),
                    release_bound_s: release_bound_s(k, config, calibration),
                    ..FaultRow::default()
                },
            )
        })
        .collect();
    for (e, outcome) in episodes {
        let Some(row) = rows.get_mut(&e.kind) else {
            continue;
        };
        row.injected += 1;
        row.while_braking += e.braking_at_start as u64;
        let at = format!("{} at {:.2} s", e.kind.name(), e.start);
        match e.released_at {
            _ if !e.kind.releases() => {}
            Some(t) => {
                let latency = t - e.start;
                row.worst_release_s = row.worst_release_s.max(latency);
                if latency <= row.release_bound_s + 1e-9 {
                    row.released_in_time += 1;
                } else {
                    problems.push(format!(
                        "{at}: released after {:.0} ms (bound {:.0} ms)",
                        1e3 * latency,
                        1e3 * row.release_bound_s
                    ));
                }
            }
            None => problems.push(format!("{at}: the brakes were never released")),
        }
        row.worst_braking_during_s = row.worst_braking_during_s.max(e.engaged_during_s);
        match *outcome {
            Outcome::Resumed(s) => {
                row.resumed += 1;
                row.worst_resume_s = row.worst_resume_s.max(s);
            }
            Outcome::WalkEnded => row.walk_ended += 1,
            Outcome::NotResumed => problems.push(format!(
                "{at}: braking not back within {RESUME_BOUND_S} s of the fault clearing"
            )),
        }
    }
    rows.into_values().collect()
}
