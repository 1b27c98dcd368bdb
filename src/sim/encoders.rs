//! Simulated rear-wheel encoders: each wheel's accumulated rotation angle becomes a quantised,
//! signed, wrapping counter sampled at the board's rate.
//!
//! An optical quadrature encoder with `c` counts per revolution has its edges at fixed shaft angles
//! `2 pi j / c`; the counter value at angle `theta` (0 at the start) is the number of edges passed,
//! `floor(theta c / (2 pi))`. The board's counter runs the other way when the encoder is mounted
//! mirrored (`sign = -1`), and wraps modulo `2^counter_bits` (values reported in `[0, 2^bits)`,
//! or as two's complement `i64` for 64 bits), which [`crate::localize::Odometer`] unwraps.
//!
//! The encoder sees the wheel's rotation, not the ground it travels over: a creeping or skidding
//! wheel (see `sim::floor`) under-reports. No noise beyond the quantisation.
//!
//! Sampling: readings at `t_0 + k / rate` exactly, `t_0` the time of the first update; the angles at
//! a sample time between two simulator steps are interpolated linearly (the wheel's speed is
//! constant within a step of the integrator).

use crate::config::EncoderCalibration;
use crate::sensors::{EncoderReading, Time};
use std::f64::consts::TAU;
use thiserror::Error;

#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum EncoderSimError {
    #[error("encoder sim: {name} must be positive and finite, found {value}")]
    NotPositive { name: &'static str, value: f64 },
    #[error("encoder sim: counter_bits must be in [2, 64], found {0}")]
    CounterBits(u32),
    #[error("encoder sim: sign must be 1 or -1, found {0}")]
    Sign(i8),
    #[error("encoder sim: time {t} s is before the previous update at {previous} s")]
    TimeWentBack { t: Time, previous: Time },
    #[error("encoder sim: time or angle not finite at t = {t} s")]
    NotFinite { t: Time },
}

const SAMPLE_TOLERANCE_S: f64 = 1e-9;

/// Both rear-wheel encoders and the board's sampling.
#[derive(Debug, Clone)]
pub struct EncoderSim {
    calibration: EncoderCalibration,
    rate_hz: f64,
    start: Option<Time>,
    next_index: u64,
    last: Option<(Time, [f64; 2])>,
}

impl EncoderSim {
    /// Encoders sampled at the calibration's `sample_rate_hz`.
    pub fn new(calibration: &EncoderCalibration) -> Result<Self, EncoderSimError> {
        Self::with_rate(calibration, calibration.sample_rate_hz)
    }

    /// Encoders sampled at `rate_hz` instead.
    pub fn with_rate(
        calibration: &EncoderCalibration,
        rate_hz: f64,
    ) -> Result<Self, EncoderSimError> {
        for (name, value) in [
            ("counts_per_revolution", calibration.counts_per_revolution),
            ("sample rate", rate_hz),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(EncoderSimError::NotPositive { name, value });
            }
        }
        if !(2..=64).contains(&calibration.counter_bits) {
            return Err(EncoderSimError::CounterBits(calibration.counter_bits));
        }
        for s in [calibration.sign_left, calibration.sign_right] {
            if s != 1 && s != -1 {
                return Err(EncoderSimError::Sign(s));
            }
        }
        Ok(EncoderSim {
            calibration: calibration.clone(),
            rate_hz,
            start: None,
            next_index: 0,
            last: None,
        })
    }

    pub fn rate_hz(&self) -> f64 {
        self.rate_hz
    }

    pub fn calibration(&self) -> &EncoderCalibration {
        &self.calibration
    }

    /// The raw counter of one encoder at wheel angle `angle_rad` (forward positive) with `sign`:
    /// `sign * floor(angle c / 2 pi)`, wrapped at the counter width.
    pub fn count(&self, angle_rad: f64, sign: i8) -> i64 {
        let edges = (angle_rad / TAU * self.calibration.counts_per_revolution).floor();
        // Saturating float-to-int cast; 2^63 counts is 10^16 m of travel.
        let signed = (edges as i64).wrapping_mul(sign as i64);
        wrap_counter(signed, self.calibration.counter_bits)
    }

    /// The reading the board would report at `t` for these wheel angles.
    pub fn reading(&self, t: Time, left_angle_rad: f64, right_angle_rad: f64) -> EncoderReading {
        EncoderReading {
            t,
            left: self.count(left_angle_rad, self.calibration.sign_left),
            right: self.count(right_angle_rad, self.calibration.sign_right),
        }
    }

    /// Feeds the wheel angles at simulator time `t` and appends every reading due up to `t`
    /// (the first update emits one at once). Returns how many were appended.
    pub fn update(
        &mut self,
        t: Time,
        left_angle_rad: f64,
        right_angle_rad: f64,
        out: &mut Vec<EncoderReading>,
    ) -> Result<usize, EncoderSimError> {
        if !(t.is_finite() && left_angle_rad.is_finite() && right_angle_rad.is_finite()) {
            return Err(EncoderSimError::NotFinite { t });
        }
        let now = [left_angle_rad, right_angle_rad];
        let start = *self.start.get_or_insert(t);
        let (t_prev, prev) = match self.last {
            Some((tp, _)) if t < tp => {
                return Err(EncoderSimError::TimeWentBack { t, previous: tp });
            }
            Some(last) => last,
            None => (t, now),
        };
        let mut n = 0;
        loop {
            let tk = start + self.next_index as f64 / self.rate_hz;
            // A sample due within a nanosecond counts as due now: the simulator's clock sums its
            // steps and may land a hair before a sample time.
            if tk > t + SAMPLE_TOLERANCE_S {
                break;
            }
            let angles = if t > t_prev {
                let f = ((tk - t_prev) / (t - t_prev)).clamp(0.0, 1.0);
                [
                    prev[0] + f * (now[0] - prev[0]),
                    prev[1] + f * (now[1] - prev[1]),
                ]
            } else {
                now
            };
            out.push(self.reading(tk, angles[0], angles[1]));
            self.next_index += 1;
            n += 1;
        }
        self.last = Some((t, now));
        Ok(n)
    }
}

/// `value` modulo `2^bits` in `[0, 2^bits)`; for 64 bits the two's complement `i64` itself.
pub fn wrap_counter(value: i64, bits: u32) -> i64 {
    if bits >= 64 {
        value
    } else {
        (value as i128).rem_euclid(1i128 << bits) as i64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::OdometryCalibration;
    use std::f64::consts::PI;

    fn cal(bits: u32, sign_right: i8) -> EncoderCalibration {
        EncoderCalibration {
            counts_per_revolution: 256.0,
            sign_left: 1,
            sign_right,
            counter_bits: bits,
            sample_rate_hz: 100.0,
            max_wheel_speed_m_per_s: 3.0,
        }
    }

    #[test]
    fn counts_are_the_floor_of_the_angle_in_counts_with_the_sign() {
        let e = EncoderSim::new(&cal(32, -1)).unwrap();
        let per = TAU / 256.0;
        assert_eq!(e.count(0.0, 1), 0);
        assert_eq!(e.count(0.999 * per, 1), 0);
        assert_eq!(e.count(1.001 * per, 1), 1);
        assert_eq!(e.count(2.0 * PI, 1), 256);
        assert_eq!(e.count(-0.001 * per, 1), (1i64 << 32) - 1);
        // Mirrored encoder: counts down as the wheel rolls forward.
        assert_eq!(e.count(10.5 * per, -1), (1i64 << 32) - 10);
        for k in 0..1000 {
            let a = k as f64 * 0.0137 - 3.0;
            let expected = wrap_counter((a / TAU * 256.0).floor() as i64, 32);
            assert_eq!(e.count(a, 1), expected);
        }
    }

    #[test]
    fn counters_wrap_at_the_width_and_the_odometer_unwraps_them() {
        let e = EncoderSim::new(&cal(8, 1)).unwrap();
        let per = TAU / 256.0;
        assert_eq!(e.count(255.5 * per, 1), 255);
        assert_eq!(e.count(256.5 * per, 1), 0);
        assert_eq!(e.count(300.5 * per, 1), 44);
        assert_eq!(wrap_counter(-1, 64), -1);
        assert_eq!(wrap_counter(-1, 63), i64::MAX);
        let odo = OdometryCalibration {
            counts_per_revolution: 256.0,
            wheel_diameter_left_m: 0.204,
            wheel_diameter_right_m: 0.204,
            track_m: 0.64,
            sign_left: 1,
            sign_right: 1,
            counter_bits: 8,
            max_wheel_speed_m_per_s: 3.0,
        };
        assert_eq!(
            odo.count_delta(e.count(250.5 * per, 1), e.count(260.5 * per, 1)),
            10
        );
    }

    #[test]
    fn readings_come_at_the_rate_with_interpolated_angles() {
        let mut e = EncoderSim::with_rate(&cal(32, 1), 50.0).unwrap();
        let mut out = Vec::new();
        // Wheel turning at one count per millisecond, stepped at 3 ms.
        let per = TAU / 256.0;
        let mut t = 0.0;
        for k in 0..=100 {
            t = k as f64 * 0.003;
            let a = t * 1000.0 * per + 0.5 * per;
            e.update(t, a, -a, &mut out).unwrap();
        }
        assert_eq!(out.len(), (t * 50.0).floor() as usize + 1);
        for (k, r) in out.iter().enumerate() {
            assert!((r.t - k as f64 / 50.0).abs() < 1e-12);
            assert_eq!(r.left, (r.t * 1000.0 + 0.5 + 1e-9).floor() as i64);
        }
        assert!(matches!(
            e.update(0.1, 0.0, 0.0, &mut out),
            Err(EncoderSimError::TimeWentBack { .. })
        ));
        assert!(EncoderSim::with_rate(&cal(32, 1), 0.0).is_err());
        assert!(EncoderSim::new(&cal(1, 1)).is_err());
    }
}
