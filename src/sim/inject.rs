//! Faults injected between the simulated walker and the loop, for the fault soak: the Kinect
//! stalls or sends a corrupt frame, a frame is stamped wrong, an encoder counter jumps or starts
//! over, the board's link is cut, the board resets, the recorder's disk fills up ([`DiskGate`]).
//!
//! [`Injector`] wraps a [`SimSource`] and stands in for the board as well: commands cross a link
//! that can be cut, and the board's own watchdog releases both brakes when no command has reached
//! it for its timeout (docs/PROTOCOL.md), all in simulated time. It keeps every fault it injected
//! as an [`Episode`] with when the brakes were released, so a caller can check each against its
//! bound, and counts every sample it handed on, so a caller can check the recording lost none.

mod disk;

pub use disk::DiskGate;

use super::encoders::wrap_counter;
use super::source::{SimSource, SLICE_S};
use crate::geometry::Pose2;
use crate::sensors::{BrakeCommand, CommandSink, Sample, SampleSource, SourceError, Time};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// What goes wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum FaultKind {
    /// No depth, colour or accelerometer sample for 0.5-3 s.
    KinectStall,
    /// One depth frame with NaN pixels.
    NanFrame,
    /// Depth frames with no return at any pixel for 0.5-2 s (a covered lens).
    Blind,
    /// One depth frame stamped 2 s ahead.
    FutureFrame,
    /// One depth frame stamped before the previous one.
    BackwardsFrame,
    /// One encoder report 5,000 counts off on the left wheel.
    EncoderJump,
    /// Both encoder counters start over from 0 (the board keeps running).
    CounterReset,
    /// The link is cut both ways for 0.3-3 s.
    LinkCut,
    /// The board resets: brakes released at once, silent for a second, counters from 0.
    BoardReset,
    /// The recorder's disk is full for 0.5-3 s (only with a [`DiskGate`]): braking goes on.
    DiskFull,
}

impl FaultKind {
    pub const ALL: [FaultKind; 10] = [
        FaultKind::KinectStall,
        FaultKind::NanFrame,
        FaultKind::Blind,
        FaultKind::FutureFrame,
        FaultKind::BackwardsFrame,
        FaultKind::EncoderJump,
        FaultKind::CounterReset,
        FaultKind::LinkCut,
        FaultKind::BoardReset,
        FaultKind::DiskFull,
    ];

    pub fn name(self) -> &'static str {
        match self {
            FaultKind::KinectStall => "Kinect stall",
            FaultKind::NanFrame => "NaN frame",
            FaultKind::Blind => "Kinect blind",
            FaultKind::FutureFrame => "future-stamped frame",
            FaultKind::BackwardsFrame => "backwards-stamped frame",
            FaultKind::EncoderJump => "encoder jump",
            FaultKind::CounterReset => "encoder counter reset",
            FaultKind::LinkCut => "board link cut",
            FaultKind::BoardReset => "board reset",
            FaultKind::DiskFull => "recorder disk full",
        }
    }

    /// Whether the brakes must release for it (all but a full disk, which only the recorder
    /// sees).
    pub fn releases(self) -> bool {
        self != FaultKind::DiskFull
    }

    /// Whether the fault spoils one depth frame (the next one after its onset).
    fn spoils_a_frame(self) -> bool {
        matches!(
            self,
            FaultKind::NanFrame | FaultKind::FutureFrame | FaultKind::BackwardsFrame
        )
    }
}

/// How the injector runs.
#[derive(Debug, Clone, PartialEq)]
pub struct InjectorSettings {
    pub seed: u64,
    /// A fault every this many seconds (uniform between the two), counted from the previous
    /// fault's end.
    pub gap_s: (f64, f64),
    /// Once a fault is due, it waits up to this long for a brake to be on, so that most faults
    /// strike a braking walker (the case that matters).
    pub wait_for_braking_s: f64,
    /// The board's watchdog: no command for this long releases both brakes.
    pub board_watchdog_s: f64,
    /// The host notices a silent link after this long without an encoder report.
    pub host_link_timeout_s: f64,
    /// The encoder counters' width (they wrap).
    pub counter_bits: u32,
    /// How long a reset board is silent.
    pub reboot_s: f64,
    /// The kinds to inject (each once per round, in a random order).
    pub kinds: Vec<FaultKind>,
}

impl InjectorSettings {
    pub fn new(seed: u64, counter_bits: u32, watchdog_s: f64) -> Self {
        InjectorSettings {
            seed,
            gap_s: (5.0, 15.0),
            wait_for_braking_s: 5.0,
            board_watchdog_s: watchdog_s,
            host_link_timeout_s: watchdog_s,
            counter_bits,
            reboot_s: 1.0,
            kinds: FaultKind::ALL.to_vec(),
        }
    }
}

/// One injected fault and what the brakes did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Episode {
    pub kind: FaultKind,
    /// When it struck (for a spoiled frame: the frame's true time).
    pub start: Time,
    /// When it cleared (= `start` for a one-sample fault).
    pub end: Time,
    /// A brake was on when it struck.
    pub braking_at_start: bool,
    /// When both brakes were released: the first time at or after `start` for a one-sample
    /// fault; for a fault that lasts, the time from which they stayed released to its end.
    pub released_at: Option<Time>,
    /// Seconds a brake was on while the fault lasted (the loop may go on braking for a while:
    /// within the staleness limit a blind frame is a frame with no points).
    pub engaged_during_s: f64,
}

/// Samples handed on, by stream, and what was done to them.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Delivered {
    pub depth: u64,
    pub rgb: u64,
    pub accel: u64,
    pub encoders: u64,
    pub ground_truth: u64,
    pub other: u64,
    /// Depth frames handed on stamped in the future or backwards (a loop refuses to keep them).
    pub misstamped_depth: u64,
    /// Commands that never reached the board (link cut, board resetting).
    pub commands_lost: u64,
    /// Times the board's own watchdog released the brakes.
    pub board_watchdog_releases: u64,
}

/// A fault in progress.
#[derive(Debug, Clone, Copy)]
struct Active {
    kind: FaultKind,
    /// Index into `episodes`.
    episode: usize,
    /// When the fault clears (window faults), or `None` while a one-sample fault waits for its
    /// sample.
    until: Option<Time>,
}

/// Which fault comes next and when: every kind once per round, in a random order. A soak of
/// many walks hands it from one walk's injector to the next, so the rounds run on.
#[derive(Debug, Clone)]
pub struct FaultSchedule {
    rng: ChaCha8Rng,
    /// Kinds still to come in this round.
    round: Vec<FaultKind>,
}

impl FaultSchedule {
    pub fn new(seed: u64) -> Self {
        FaultSchedule {
            rng: ChaCha8Rng::seed_from_u64(seed),
            round: Vec::new(),
        }
    }
}

/// The simulated walker with faults: see the module's documentation.
pub struct Injector {
    inner: SimSource,
    settings: InjectorSettings,
    schedule: FaultSchedule,
    due_at: Time,
    active: Option<Active>,
    episodes: Vec<Episode>,
    delivered: Delivered,
    /// Subtracted from the simulated counters (a counter that started over).
    counter_offset: (i64, i64),
    /// The newest true counts seen.
    raw_counts: (i64, i64),
    /// The link carries nothing stamped in this span (from, until).
    link_down: Option<(Time, Time)>,
    /// Counters start over when a reset board comes back.
    reset_pending: bool,
    /// When a command last reached the board.
    heard_at: Time,
    last_encoder_delivered: Time,
    link_loss_reported: bool,
    last_depth_t: Option<Time>,
    /// The sample read when a link loss was reported, handed on next.
    held: Option<Sample>,
    /// The recorder's disk, when the soak can fill it.
    disk: Option<DiskGate>,
}

impl Injector {
    pub fn new(inner: SimSource, settings: InjectorSettings) -> Self {
        let schedule = FaultSchedule::new(settings.seed);
        Self::with_schedule(inner, settings, schedule)
    }

    /// An injector whose faults continue `schedule` (the previous walk's).
    pub fn with_schedule(
        inner: SimSource,
        settings: InjectorSettings,
        mut schedule: FaultSchedule,
    ) -> Self {
        let due_at = schedule
            .rng
            .random_range(settings.gap_s.0..=settings.gap_s.1);
        Injector {
            inner,
            schedule,
            due_at,
            active: None,
            episodes: Vec::new(),
            delivered: Delivered::default(),
            counter_offset: (0, 0),
            raw_counts: (0, 0),
            link_down: None,
            reset_pending: false,
            heard_at: 0.0,
            last_encoder_delivered: 0.0,
            link_loss_reported: false,
            last_depth_t: None,
            held: None,
            disk: None,
            settings,
        }
    }

    /// Lets the injector fill `disk` (the recorder's) with [`FaultKind::DiskFull`] faults;
    /// without it that kind is skipped.
    pub fn with_disk(mut self, disk: DiskGate) -> Self {
        self.disk = Some(disk);
        self
    }

    pub fn simulator(&self) -> &super::simulator::Simulator {
        self.inner.simulator()
    }

    pub fn into_source(self) -> SimSource {
        self.inner
    }

    /// The schedule as it stands, for the next walk's injector.
    pub fn schedule(&self) -> FaultSchedule {
        self.schedule.clone()
    }

    pub fn episodes(&self) -> &[Episode] {
        &self.episodes
    }

    pub fn delivered(&self) -> Delivered {
        self.delivered
    }

    fn now(&self) -> Time {
        self.inner.now()
    }

    fn braking(&self) -> bool {
        let a = self.inner.applied();
        a.left > 0.0 || a.right > 0.0
    }

    /// Whether the link is down at `t`.
    fn link_down_at(&self, t: Time) -> bool {
        self.link_down
            .is_some_and(|(from, until)| t >= from && t < until)
    }

    /// The board's own action: both brakes off (its watchdog, its reset).
    fn board_releases(&mut self) {
        let now = self.now();
        // The simulated board is always there; only the host's link to it is cut.
        let _ = self.inner.send_brakes(&BrakeCommand::released(now));
        self.note_brakes();
    }

    /// After any change of the brakes: the newest episode learns when they were released (a
    /// one-sample fault is released by the step of its sample, after the sample has cleared it),
    /// or, while it lasts, that they are on again.
    fn note_brakes(&mut self) {
        let now = self.now();
        let braking = self.braking();
        let lasting = self.active.is_some_and(|a| a.until.is_some());
        if let Some(e) = self.episodes.last_mut() {
            if e.released_at.is_none() && !braking {
                e.released_at = Some(now);
            } else if braking && lasting {
                e.released_at = None;
            }
        }
    }

    /// Brake time within open windows: called once per slice.
    fn watch(&mut self, dt: f64) {
        let braking = self.braking();
        if let Some(a) = self.active {
            let e = &mut self.episodes[a.episode];
            if braking && a.until.is_some() {
                e.engaged_during_s += dt;
            }
        }
    }

    /// The board's watchdog, the link coming back, the fault schedule.
    fn tick(&mut self) {
        let now = self.now();
        if now - self.heard_at > self.settings.board_watchdog_s && self.braking() {
            self.delivered.board_watchdog_releases += 1;
            self.board_releases();
        }
        // A reset board comes back counting from 0 (the span stays: samples of this slice
        // stamped before its end were still lost).
        if self.reset_pending && self.link_down.is_some_and(|(_, until)| now >= until) {
            self.reset_pending = false;
            self.counter_offset = self.raw_counts;
        }
        if let Some(a) = self.active {
            if a.until.is_some_and(|u| now >= u) {
                if a.kind == FaultKind::DiskFull {
                    self.set_disk_full(false);
                }
                self.active = None;
                self.due_at = now + self.gap();
            }
            return;
        }
        let waited_enough = now >= self.due_at + self.settings.wait_for_braking_s;
        if now >= self.due_at && (self.braking() || waited_enough) {
            self.strike();
        }
    }

    fn gap(&mut self) -> f64 {
        let (a, b) = self.settings.gap_s;
        self.schedule.rng.random_range(a..=b)
    }

    fn set_disk_full(&self, full: bool) {
        if let Some(d) = &self.disk {
            d.set_full(full);
        }
    }

    fn next_kind(&mut self) -> FaultKind {
        let has_disk = self.disk.is_some();
        let s = &mut self.schedule;
        if s.round.is_empty() {
            s.round = self.settings.kinds.clone();
            s.round.retain(|&k| has_disk || k != FaultKind::DiskFull);
            s.round.shuffle(&mut s.rng);
        }
        s.round.pop().unwrap_or(FaultKind::KinectStall)
    }

    fn strike(&mut self) {
        let kind = self.next_kind();
        let now = self.now();
        let until = match kind {
            FaultKind::KinectStall => Some(now + self.schedule.rng.random_range(0.5..=3.0)),
            FaultKind::Blind => Some(now + self.schedule.rng.random_range(0.5..=2.0)),
            FaultKind::LinkCut => Some(now + self.schedule.rng.random_range(0.3..=3.0)),
            FaultKind::BoardReset => Some(now + self.settings.reboot_s),
            FaultKind::DiskFull => {
                self.set_disk_full(true);
                Some(now + self.schedule.rng.random_range(0.5..=3.0))
            }
            FaultKind::CounterReset => {
                self.counter_offset = self.raw_counts;
                Some(now)
            }
            // The next encoder report or depth frame.
            _ => None,
        };
        if let (FaultKind::LinkCut | FaultKind::BoardReset, Some(u)) = (kind, until) {
            self.link_down = Some((now, u));
        }
        self.episodes.push(Episode {
            kind,
            start: now,
            end: until.unwrap_or(now),
            braking_at_start: self.braking(),
            released_at: None,
            engaged_during_s: 0.0,
        });
        self.active = Some(Active {
            kind,
            episode: self.episodes.len() - 1,
            until,
        });
        if kind == FaultKind::BoardReset {
            self.reset_pending = true;
            self.board_releases();
        }
        self.note_brakes();
    }

    /// A one-sample fault has had its sample, stamped `t`: it struck then, and clears.
    fn cleared_at(&mut self, t: Time) {
        let (now, braking) = (self.now(), self.braking());
        if let Some(a) = self.active.take() {
            let e = &mut self.episodes[a.episode];
            e.start = t;
            e.end = t;
            e.braking_at_start = braking;
            e.released_at = (!braking).then_some(now);
        }
        self.due_at = now + self.gap();
    }

    /// The sample as the loop receives it, or `None` when the fault swallows it.
    fn spoil(&mut self, sample: Sample) -> Option<Sample> {
        let kind = self.active.map(|a| a.kind);
        let stalled = kind == Some(FaultKind::KinectStall);
        match sample {
            Sample::Depth(_) | Sample::Rgb(_) | Sample::Accel(_) if stalled => None,
            Sample::Depth(mut f) if kind == Some(FaultKind::Blind) => {
                f.image.metres.fill(0.0);
                self.last_depth_t = Some(f.t);
                Some(Sample::Depth(f))
            }
            Sample::Encoder(mut r) => {
                self.raw_counts = (r.left, r.right);
                if self.link_down_at(r.t) {
                    return None;
                }
                let bits = self.settings.counter_bits;
                r.left = wrap_counter(r.left.wrapping_sub(self.counter_offset.0), bits);
                r.right = wrap_counter(r.right.wrapping_sub(self.counter_offset.1), bits);
                if kind == Some(FaultKind::EncoderJump) {
                    r.left = wrap_counter(r.left.wrapping_add(5_000), bits);
                    self.cleared_at(r.t);
                }
                self.last_encoder_delivered = r.t;
                self.link_loss_reported = false;
                Some(Sample::Encoder(r))
            }
            Sample::Depth(mut f) if kind.is_some_and(FaultKind::spoils_a_frame) => {
                let true_t = f.t;
                match kind {
                    Some(FaultKind::NanFrame) => {
                        for v in f.image.metres.iter_mut().step_by(7) {
                            *v = f32::NAN;
                        }
                    }
                    Some(FaultKind::FutureFrame) => f.t += 2.0,
                    _ => f.t = self.last_depth_t.unwrap_or(f.t) - 0.1,
                }
                if matches!(
                    kind,
                    Some(FaultKind::FutureFrame | FaultKind::BackwardsFrame)
                ) {
                    self.delivered.misstamped_depth += 1;
                } else {
                    self.last_depth_t = Some(true_t);
                }
                self.cleared_at(true_t);
                Some(Sample::Depth(f))
            }
            Sample::Depth(f) => {
                self.last_depth_t = Some(f.t);
                Some(Sample::Depth(f))
            }
            other => Some(other),
        }
    }

    fn count(&mut self, s: &Sample) {
        let d = &mut self.delivered;
        match s {
            Sample::Depth(_) => d.depth += 1,
            Sample::Rgb(_) => d.rgb += 1,
            Sample::Accel(_) => d.accel += 1,
            Sample::Encoder(_) => d.encoders += 1,
            Sample::GroundTruth(_) => d.ground_truth += 1,
            _ => d.other += 1,
        }
    }
}

impl SampleSource for Injector {
    fn next_sample(&mut self, timeout_s: f64) -> Result<Option<Sample>, SourceError> {
        if let Some(s) = self.held.take() {
            return Ok(Some(s));
        }
        loop {
            let before = self.now();
            let next = self.inner.next_sample(timeout_s)?;
            let advanced = self.now() - before;
            if advanced > 0.0 {
                self.watch(advanced.min(SLICE_S));
            }
            self.tick();
            let now = self.now();
            if self.link_down_at(now)
                && now - self.last_encoder_delivered > self.settings.host_link_timeout_s
                && !self.link_loss_reported
            {
                self.link_loss_reported = true;
                // The sample read is not lost with the report: it comes next.
                if let Some(s) = next.and_then(|s| self.spoil(s)) {
                    self.count(&s);
                    self.held = Some(s);
                }
                return Err(SourceError::LinkLost {
                    device: "board",
                    since_s: now - self.last_encoder_delivered,
                });
            }
            let Some(sample) = next else {
                return Ok(None);
            };
            if let Some(s) = self.spoil(sample) {
                self.count(&s);
                return Ok(Some(s));
            }
        }
    }

    fn now(&self) -> Time {
        self.inner.now()
    }

    fn finished(&self) -> bool {
        let finished = self.held.is_none() && self.inner.finished();
        if finished {
            // A fault never outlasts its walk: the disk is cleared for the recorder's last writes.
            self.set_disk_full(false);
        }
        finished
    }

    fn real_time(&self) -> bool {
        false
    }

    fn truth(&self) -> Option<Pose2> {
        self.inner.truth()
    }
}

impl CommandSink for Injector {
    fn send_brakes(&mut self, command: &BrakeCommand) -> Result<(), SourceError> {
        if self.link_down_at(self.now()) {
            self.delivered.commands_lost += 1;
            return Ok(());
        }
        self.heard_at = self.now();
        self.inner.send_brakes(command)?;
        self.note_brakes();
        Ok(())
    }
}

#[cfg(test)]
mod tests;
