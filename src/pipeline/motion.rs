//! Speed and yaw rate from the encoders, averaged over a short window: one 10 ms encoder interval
//! holds only a few counts, too coarse for the closed loop's handle-force estimate.

use crate::control::Motion;
use crate::localize::OdometryDelta;
use std::collections::VecDeque;

#[derive(Debug, Clone)]
pub struct MotionEstimator {
    window_s: f64,
    /// (dt, distance, rotation) of the recent increments, oldest first.
    recent: VecDeque<(f64, f64, f64)>,
    span_s: f64,
}

impl MotionEstimator {
    pub fn new(window_s: f64) -> Self {
        MotionEstimator {
            window_s,
            recent: VecDeque::new(),
            span_s: 0.0,
        }
    }

    pub fn add(&mut self, delta: &OdometryDelta, track_m: f64) {
        if !(delta.dt > 0.0 && delta.left_m.is_finite() && delta.right_m.is_finite()) {
            return;
        }
        self.recent
            .push_back((delta.dt, delta.distance(), delta.rotation(track_m)));
        self.span_s += delta.dt;
        while self.recent.len() > 1 {
            let oldest = self.recent[0].0;
            if self.span_s - oldest < self.window_s {
                break;
            }
            self.span_s -= oldest;
            self.recent.pop_front();
        }
    }

    /// True once any motion increment has been seen.
    pub fn is_known(&self) -> bool {
        self.span_s > 0.0
    }

    /// Mean speed and yaw rate over the window (zero before any increment).
    pub fn motion(&self) -> Motion {
        if self.span_s <= 0.0 {
            return Motion::default();
        }
        let (s, r) = self
            .recent
            .iter()
            .fold((0.0, 0.0), |(s, r), &(_, ds, dr)| (s + ds, r + dr));
        Motion {
            speed_m_per_s: s / self.span_s,
            yaw_rate_rad_per_s: r / self.span_s,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn delta(dt: f64, left_m: f64, right_m: f64) -> OdometryDelta {
        OdometryDelta {
            t: 0.0,
            dt,
            left_m,
            right_m,
            ..OdometryDelta::default()
        }
    }

    #[test]
    fn speed_and_yaw_rate_are_window_means() {
        let mut m = MotionEstimator::new(0.1);
        assert!(!m.is_known());
        assert_eq!(m.motion(), Motion::default());
        // 1 m/s on the left, 1.2 m/s on the right, 10 ms steps, track 0.64 m:
        // v = 1.1 m/s, w = 0.2 / 0.64 = 0.3125 rad/s.
        for _ in 0..30 {
            m.add(&delta(0.01, 0.010, 0.012), 0.64);
        }
        let got = m.motion();
        assert!((got.speed_m_per_s - 1.1).abs() < 1e-9, "{got:?}");
        assert!((got.yaw_rate_rad_per_s - 0.3125).abs() < 1e-9);
        // The window (at least 0.1 s, one increment more at most) forgets: after 0.12 s of
        // standing still the speed is zero.
        for _ in 0..12 {
            m.add(&delta(0.01, 0.0, 0.0), 0.64);
        }
        assert!(m.motion().speed_m_per_s.abs() < 1e-9, "{:?}", m.motion());
        // Non-finite increments are ignored.
        m.add(&delta(0.01, f64::NAN, 0.0), 0.64);
        assert!(m.motion().speed_m_per_s.is_finite());
    }
}
