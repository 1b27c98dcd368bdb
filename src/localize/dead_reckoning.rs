//! Dead reckoning from the rear-wheel encoders (thesis eqs. 4.9/4.10, corrected).
//!
//! The thesis advances the position along the heading at the *end* of each interval and prints
//! `pi r_wheel` where the diameter belongs. Here each interval is integrated as an arc of constant
//! curvature: the chord points along the *midpoint* heading and has length `ds * sinc(dphi / 2)`,
//! which is exact for a constant-curvature arc and reduces to the midpoint rule for small turns.

use super::{Localizer, OdometryDelta, PoseEstimate};
use crate::config::DeadReckoningConfig;
use crate::geometry::Pose2;
use nalgebra::{Matrix2, Matrix3, Matrix3x2};

/// Integrates wheel travel into a pose and propagates a first-order covariance.
#[derive(Debug, Clone)]
pub struct DeadReckoning {
    track_m: f64,
    config: DeadReckoningConfig,
    t: f64,
    pose: Pose2,
    covariance: Matrix3<f64>,
    updates: u64,
}

impl DeadReckoning {
    pub fn new(track_m: f64, config: DeadReckoningConfig) -> Self {
        DeadReckoning {
            track_m,
            config,
            t: 0.0,
            pose: Pose2::IDENTITY,
            covariance: Matrix3::zeros(),
            updates: 0,
        }
    }

    pub fn updates(&self) -> u64 {
        self.updates
    }
}

/// The pose after travelling `left`/`right` metres on wheels `track` apart from `pose`.
pub fn integrate_arc(pose: &Pose2, left: f64, right: f64, track: f64) -> Pose2 {
    let ds = 0.5 * (left + right);
    let dphi = (right - left) / track;
    let half = 0.5 * dphi;
    let chord = if half.abs() < 1e-9 {
        ds
    } else {
        ds * half.sin() / half
    };
    let mid = pose.heading + half;
    Pose2::new(
        pose.x + chord * mid.cos(),
        pose.y + chord * mid.sin(),
        pose.heading + dphi,
    )
}

impl Localizer for DeadReckoning {
    fn name(&self) -> &'static str {
        "dead-reckoning"
    }

    fn reset(&mut self, pose: Pose2, t: f64) {
        self.pose = pose;
        self.t = t;
        self.covariance = Matrix3::zeros();
    }

    fn predict(&mut self, odometry: &OdometryDelta) {
        let (l, r, b) = (odometry.left_m, odometry.right_m, self.track_m);
        if !(l.is_finite() && r.is_finite()) {
            return;
        }
        let ds = 0.5 * (l + r);
        let mid = self.pose.heading + 0.5 * (r - l) / b;
        let (s, c) = mid.sin_cos();
        // Jacobians of the midpoint step with respect to the state and to the two wheel travels.
        let f = Matrix3::new(1.0, 0.0, -ds * s, 0.0, 1.0, ds * c, 0.0, 0.0, 1.0);
        let g = Matrix3x2::new(
            0.5 * c + ds * s / (2.0 * b),
            0.5 * c - ds * s / (2.0 * b),
            0.5 * s - ds * c / (2.0 * b),
            0.5 * s + ds * c / (2.0 * b),
            -1.0 / b,
            1.0 / b,
        );
        let k2 = self.config.wheel_sigma_per_sqrt_m.powi(2);
        let q = Matrix2::new(k2 * l.abs(), 0.0, 0.0, k2 * r.abs());
        self.covariance = f * self.covariance * f.transpose() + g * q * g.transpose();
        self.covariance = 0.5 * (self.covariance + self.covariance.transpose());
        self.pose = integrate_arc(&self.pose, l, r, b);
        self.t = odometry.t;
        self.updates += 1;
    }

    fn estimate(&self) -> PoseEstimate {
        PoseEstimate {
            t: self.t,
            pose: self.pose,
            covariance: self.covariance,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn dr() -> DeadReckoning {
        DeadReckoning::new(0.64, DeadReckoningConfig::default())
    }

    fn step(d: &mut DeadReckoning, l: f64, r: f64) {
        let t = d.estimate().t + 0.01;
        d.predict(&OdometryDelta {
            t,
            dt: 0.01,
            left_m: l,
            right_m: r,
            ..Default::default()
        });
    }

    #[test]
    fn equal_wheels_drive_straight() {
        let mut d = dr();
        for _ in 0..100 {
            step(&mut d, 0.01, 0.01);
        }
        let p = d.estimate().pose;
        assert!((p.x - 1.0).abs() < 1e-12 && p.y.abs() < 1e-12 && p.heading.abs() < 1e-12);
    }

    #[test]
    fn a_constant_curvature_arc_is_integrated_exactly() {
        // Right wheel faster: a left turn of radius R about (0, R).
        let (b, radius) = (0.64, 1.5);
        let dphi = 0.05;
        let (l, r) = ((radius - b / 2.0) * dphi, (radius + b / 2.0) * dphi);
        let mut d = dr();
        let n = 40;
        for _ in 0..n {
            step(&mut d, l, r);
        }
        let phi = n as f64 * dphi;
        let p = d.estimate().pose;
        assert!((p.x - radius * phi.sin()).abs() < 1e-12, "{p:?}");
        assert!((p.y - radius * (1.0 - phi.cos())).abs() < 1e-12, "{p:?}");
        assert!((p.heading - phi).abs() < 1e-12);
    }

    #[test]
    fn the_arc_does_not_depend_on_how_it_is_sliced() {
        let mut coarse = dr();
        let mut fine = dr();
        step(&mut coarse, 0.3, 0.7);
        for _ in 0..1000 {
            step(&mut fine, 0.0003, 0.0007);
        }
        let (a, b) = (coarse.estimate().pose, fine.estimate().pose);
        assert!((a.x - b.x).abs() < 1e-10 && (a.y - b.y).abs() < 1e-10);
    }

    #[test]
    fn mirrored_wheels_give_a_mirrored_path() {
        let (mut a, mut b) = (dr(), dr());
        for k in 0..200 {
            let (l, r) = (0.01 + 0.002 * (k as f64 * 0.1).sin(), 0.012);
            step(&mut a, l, r);
            step(&mut b, r, l);
        }
        let (pa, pb) = (a.estimate().pose, b.estimate().pose);
        assert!(
            (pa.x - pb.x).abs() < 1e-12
                && (pa.y + pb.y).abs() < 1e-12
                && (pa.heading + pb.heading).abs() < 1e-12
        );
    }

    #[test]
    fn spinning_on_the_spot_turns_without_moving() {
        let mut d = dr();
        let quarter = PI / 2.0 * 0.32;
        step(&mut d, -quarter, quarter);
        let p = d.estimate().pose;
        assert!(p.x.abs() < 1e-12 && p.y.abs() < 1e-12 && (p.heading - PI / 2.0).abs() < 1e-12);
    }

    #[test]
    fn covariance_stays_symmetric_positive_and_grows_with_travel() {
        let mut d = dr();
        let mut last_trace = 0.0;
        for k in 0..500 {
            step(&mut d, 0.01, 0.01 + 0.001 * (k as f64 * 0.05).cos());
            let c = d.estimate().covariance;
            assert!((c - c.transpose()).abs().max() < 1e-15);
            let eig = c.symmetric_eigenvalues();
            assert!(eig.iter().all(|&e| e > -1e-15), "{eig}");
            assert!(c.trace() >= last_trace);
            last_trace = c.trace();
        }
        // A straight run's lateral uncertainty grows faster than its longitudinal one (heading error).
        assert!(last_trace > 0.0);
    }

    #[test]
    fn non_finite_travel_is_ignored() {
        let mut d = dr();
        step(&mut d, f64::NAN, 0.01);
        assert_eq!(d.updates(), 0);
        assert_eq!(d.estimate().pose, Pose2::IDENTITY);
    }
}
