//! The real walker as a [`SampleSource`] and [`CommandSink`]: the Kinect (libfreenect) and the board (the serial link).
//! Samples are stamped on one clock, the time they reach the laptop, so that the pipeline's
//! staleness rule measures what matters: how old a frame is when it is acted on.

use crate::hw::board::{Board, BoardError, BoardEvent};
use crate::hw::kinect::{Kinect, KinectError, KinectFrame};
use crate::sensors::{BrakeCommand, CommandSink, Sample, SampleSource, SourceError};

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

pub struct DeviceWalker {
    kinect: Kinect,
    board: Board,
    epoch: Instant,
    pending: VecDeque<Sample>,
    arrived: Option<Instant>,
    board_clock: BoardClock,
    stop: Option<Arc<AtomicBool>>,
    stop_at_s: Option<f64>,
    /// The board link is lost and the loop has been told (once per loss).
    link_lost: bool,
    /// Error codes the board sent (its watchdog released the brakes, ...), newest last.
    pub board_errors: Vec<u8>,
}

impl DeviceWalker {
    /// The Kinect must be started already.
    pub fn new(kinect: Kinect, board: Board) -> Self {
        DeviceWalker {
            kinect,
            board,
            epoch: Instant::now(),
            pending: VecDeque::new(),
            arrived: None,
            board_clock: BoardClock::default(),
            stop: None,
            stop_at_s: None,
            link_lost: false,
            board_errors: Vec::new(),
        }
    }

    /// The walk ends when `flag` is set (Ctrl-C) or after `duration_s`.
    pub fn stop_when(mut self, flag: Option<Arc<AtomicBool>>, duration_s: Option<f64>) -> Self {
        self.stop = flag;
        self.stop_at_s = duration_s;
        self
    }

    pub fn board(&self) -> &Board {
        &self.board
    }

    pub fn kinect(&self) -> &Kinect {
        &self.kinect
    }
}

impl SampleSource for DeviceWalker {
    fn next_sample(&mut self, timeout_s: f64) -> Result<Option<Sample>, SourceError> {
        // The board's reports first: they are small and the odometry must precede the frame.
        loop {
            match self.board.poll(Duration::ZERO) {
                Ok(Some(BoardEvent::Encoders {
                    mut reading,
                    board_time_us,
                })) => {
                    // The board's clock spaces the reports exactly; their arrival on ours
                    // (the link's clock moved to ours) anchors them.
                    let arrival = reading.t + self.now() - self.board.now();
                    reading.t = self.board_clock.stamp(board_time_us, arrival);
                    self.pending.push_back(Sample::Encoder(reading));
                    self.link_lost = false;
                }
                Ok(Some(BoardEvent::Error { code })) => self.board_errors.push(code),
                Ok(Some(BoardEvent::Heartbeat)) => {}
                Ok(None) => break,
                // Told once; meanwhile the Kinect's frames go on being read (and recorded).
                Err(BoardError::LinkLost { .. }) if self.link_lost => break,
                Err(BoardError::LinkLost { since_s }) => {
                    self.link_lost = true;
                    return Err(SourceError::LinkLost {
                        device: "board",
                        since_s,
                    });
                }
                Err(e) => {
                    return Err(SourceError::DeviceGone {
                        device: "board",
                        reason: e.to_string(),
                    })
                }
            }
        }
        self.arrived = None;
        if let Some(s) = self.pending.pop_front() {
            return Ok(Some(s));
        }
        // Short waits, so the board's reports are not held back behind a frame that is late.
        let wait = Duration::from_secs_f64(timeout_s.clamp(0.0, 0.01));
        let frame = self.kinect.next_frame(wait);
        // The frame's callback time, on our clock and as an instant.
        let (t, arrived) = match &frame {
            Ok(f) => {
                let queued = (self.kinect.now_s() - f.stamp().host_s).max(0.0);
                let now = Instant::now();
                (
                    self.now() - queued,
                    now.checked_sub(Duration::from_secs_f64(queued))
                        .unwrap_or(now),
                )
            }
            Err(_) => (self.now(), Instant::now()),
        };
        self.arrived = Some(arrived);
        match frame {
            Ok(KinectFrame::Depth(mut f, _)) => {
                f.t = t;
                Ok(Some(Sample::Depth(f)))
            }
            Ok(KinectFrame::Rgb(mut f, _)) => {
                f.t = t;
                Ok(Some(Sample::Rgb(f)))
            }
            Ok(KinectFrame::Accel(mut a, _)) => {
                a.t = t;
                Ok(Some(Sample::Accel(a)))
            }
            Err(KinectError::Timeout { .. }) => Ok(None),
            Err(e) => Err(SourceError::DeviceGone {
                device: "Kinect",
                reason: e.to_string(),
            }),
        }
    }

    fn now(&self) -> f64 {
        self.epoch.elapsed().as_secs_f64()
    }

    fn finished(&self) -> bool {
        self.stop
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
            || self.stop_at_s.is_some_and(|d| self.now() >= d)
    }

    fn arrived(&self) -> Option<Instant> {
        self.arrived
    }
}

impl CommandSink for DeviceWalker {
    fn send_brakes(&mut self, command: &BrakeCommand) -> Result<(), SourceError> {
        self.board
            .send_brakes(command)
            .map_err(|e| SourceError::DeviceGone {
                device: "board",
                reason: e.to_string(),
            })
    }
}

/// Maps the board's microsecond clock (32 bits, wrapping every 71.6 minutes) onto the laptop's.
///
/// A report's arrival is its board time plus the clocks' offset plus a transport delay that is
/// never negative, so the smallest `arrival - board time` seen is the best offset estimate
/// (bursts of reports that waited in a buffer only ever look later). The estimate may rise by
/// [`BoardClock::DRIFT`] of the elapsed board time, so that a board whose clock runs slow (an
/// Uno's ceramic resonator is good to about 0.5%) is followed.
#[derive(Debug, Clone, Default)]
pub struct BoardClock {
    last_us: Option<u32>,
    wraps: u64,
    last_board_s: f64,
    offset_s: Option<f64>,
}

impl BoardClock {
    pub const DRIFT: f64 = 0.01;

    /// The report's time on the laptop's clock.
    pub fn stamp(&mut self, board_time_us: u32, arrival_s: f64) -> f64 {
        if let Some(last) = self.last_us {
            if board_time_us < last && last - board_time_us > u32::MAX / 2 {
                self.wraps += 1;
            }
        }
        self.last_us = Some(board_time_us);
        let board_s = (self.wraps * (1u64 << 32) + board_time_us as u64) as f64 * 1e-6;
        let seen = arrival_s - board_s;
        let offset = match self.offset_s {
            None => seen,
            Some(o) => {
                let allowed = o + Self::DRIFT * (board_s - self.last_board_s).max(0.0);
                seen.min(allowed)
            }
        };
        self.offset_s = Some(offset);
        self.last_board_s = board_s;
        board_s + offset
    }
}

#[cfg(test)]
mod tests {
    use super::BoardClock;

    #[test]
    fn a_burst_of_late_reports_keeps_the_board_spacing() {
        let mut c = BoardClock::default();
        // Reports every 10 ms, 2 ms in transit; then five held up and delivered together.
        let mut stamps = Vec::new();
        for k in 0..10u32 {
            stamps.push(c.stamp(1_000_000 + 10_000 * k, 5.0 + 0.002 + 0.01 * k as f64));
        }
        for k in 10..15u32 {
            stamps.push(c.stamp(1_000_000 + 10_000 * k, 5.0 + 0.2));
        }
        // The spacing stays the board's, up to the drift the offset may follow (1%).
        for w in stamps.windows(2) {
            assert!(
                (w[1] - w[0] - 0.01).abs() <= 0.01 * BoardClock::DRIFT + 1e-9,
                "{w:?}"
            );
        }
        assert!(
            stamps[14] < 5.16,
            "the burst is not stamped at its late arrival: {stamps:?}"
        );
        assert!((stamps[0] - 5.002).abs() < 1e-9);
    }

    #[test]
    fn the_wrap_of_the_board_clock_is_followed_and_a_slow_clock_is_tracked() {
        let mut c = BoardClock::default();
        let a = c.stamp(u32::MAX - 4_999, 10.0);
        let b = c.stamp(5_000, 10.01);
        assert!((b - a - 0.01).abs() < 1e-6, "{a} {b}");
        // A board clock 0.5% slow: the stamps stay within a few ms of the arrivals.
        let mut c = BoardClock::default();
        for k in 0..6000u32 {
            let host = 0.01 * k as f64;
            let board_us = (host * 0.995 * 1e6) as u32;
            let t = c.stamp(board_us, host + 0.001);
            assert!((t - host - 0.001).abs() < 0.012, "{k}: {t} vs {host}");
        }
    }
}
