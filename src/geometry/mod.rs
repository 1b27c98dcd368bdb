//! Poses and the small amount of Lie-group algebra the rest of the crate needs.
//!
//! Conventions (see README): world frame x forward at start, y left, z up, heading counter-clockwise.
//! A transform named `a_from_b` maps coordinates expressed in frame `b` into frame `a`, so
//! `a_from_c = a_from_b * b_from_c`.

mod pose2;
mod pose3;

pub use pose2::Pose2;
pub use pose3::{pose2_from_pose3, pose3_from_pose2, pose3_from_tum, Pose3};

use std::f64::consts::PI;

/// Standard gravity, m/s^2 (the CGPM's conventional value). The one value of `g` in the crate:
/// the simulator's normal loads and accelerometer, the floor estimate, the calibrations.
pub const GRAVITY_M_PER_S2: f64 = 9.80665;

/// Wraps an angle into (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    // Most angles are already wrapped: no division for them.
    if a > -PI && a <= PI {
        return a;
    }
    if !a.is_finite() {
        return a;
    }
    let mut w = a.rem_euclid(2.0 * PI); // [0, 2pi)
    if w > PI {
        w -= 2.0 * PI;
    }
    w
}

/// The signed smallest rotation that takes angle `from` to angle `to`, in (-pi, pi].
pub fn angle_diff(to: f64, from: f64) -> f64 {
    wrap_angle(to - from)
}

/// Circular mean of weighted angles: the direction of the summed unit vectors.
/// Returns `None` when the weights are empty or the vectors cancel out.
pub fn circular_mean(angles_and_weights: impl IntoIterator<Item = (f64, f64)>) -> Option<f64> {
    let (mut s, mut c) = (0.0, 0.0);
    for (a, w) in angles_and_weights {
        s += w * a.sin();
        c += w * a.cos();
    }
    if s.hypot(c) < 1e-12 {
        None
    } else {
        Some(s.atan2(c))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_angle_stays_in_half_open_interval() {
        for k in -50..50 {
            let a = k as f64 * 0.37;
            let w = wrap_angle(a);
            assert!(w > -PI && w <= PI, "{a} -> {w}");
            assert!(
                ((a - w) / (2.0 * PI)).fract().abs() < 1e-9
                    || ((a - w) / (2.0 * PI)).fract().abs() > 1.0 - 1e-9
            );
        }
        assert_eq!(wrap_angle(PI), PI);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-15);
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
    }

    #[test]
    fn circular_mean_handles_the_wrap() {
        let m = circular_mean([(PI - 0.1, 1.0), (-PI + 0.1, 1.0)]).unwrap();
        assert!((m.abs() - PI).abs() < 1e-12, "{m}");
        let m = circular_mean([(0.1, 1.0), (-0.1, 1.0)]).unwrap();
        assert!(m.abs() < 1e-12);
        assert!(circular_mean([(0.0, 1.0), (PI, 1.0)]).is_none());
        assert!(circular_mean(std::iter::empty()).is_none());
    }

    #[test]
    fn angle_diff_is_shortest() {
        assert!((angle_diff(-PI + 0.1, PI - 0.1) - 0.2).abs() < 1e-12);
        assert!((angle_diff(0.5, 0.2) - 0.3).abs() < 1e-12);
    }
}
