//! Gravity for the floor estimate, cleaned of the walker's own acceleration.
//!
//! The Kinect's accelerometer measures specific force: gravity plus whatever the walker does.
//! Braking at 1.2 m/s^2 tilts that vector by 7 degrees, which lifts the floor 0.4 m into the
//! obstacle band at 3 m: the map would fill with phantom obstacles exactly when the brakes act.
//! So the walker's acceleration, known from the encoders (dv/dt forward, v w sideways), is
//! subtracted in the camera frame, and what remains is low-passed (the mount's tilt changes
//! slowly; its noise and the residue of bumps do not). The filter starts from the mount's
//! nominal gravity, so the first frames, while the walker starts moving and the acceleration
//! estimate lags, trust the mount rather than a single reading.

use crate::control::Motion;
use crate::geometry::{Pose3, GRAVITY_M_PER_S2};
use crate::perception::{MAX_ACCEL_NORM, MIN_ACCEL_NORM};

/// A single reading further than this from the current estimate is a jolt, not a tilt.
const MAX_STEP_TILT_RAD: f64 = 0.15;
use crate::sensors::{AccelSample, Time};
use nalgebra::{UnitQuaternion, Vector3};

#[derive(Debug, Clone)]
pub struct GravityFilter {
    camera_from_walker: UnitQuaternion<f64>,
    time_constant_s: f64,
    smoothed: Option<Vector3<f64>>,
    last: Option<(Time, f64)>,
    rejected: u64,
}

impl GravityFilter {
    pub fn new(walker_from_camera_nominal: &Pose3, time_constant_s: f64) -> Self {
        let camera_from_walker = walker_from_camera_nominal.rotation.inverse();
        GravityFilter {
            camera_from_walker,
            time_constant_s,
            smoothed: Some(camera_from_walker * Vector3::new(0.0, 0.0, GRAVITY_M_PER_S2)),
            last: None,
            rejected: 0,
        }
    }

    /// Readings left out as jolts (norm far from g, or far off the current estimate).
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// The latest cleaned, smoothed specific force.
    pub fn current(&self) -> Option<AccelSample> {
        match (self.smoothed, self.last) {
            (Some(f), Some((t, _))) => Some(AccelSample {
                t,
                specific_force: f,
            }),
            _ => None,
        }
    }

    /// Feeds one reading with the walker's motion at its time; returns the cleaned, smoothed
    /// specific force, or `None` for a reading that is not finite or not after the previous one.
    pub fn update(&mut self, sample: &AccelSample, motion: &Motion) -> Option<AccelSample> {
        let f = sample.specific_force;
        if !(sample.t.is_finite() && f.iter().all(|c| c.is_finite())) {
            return None;
        }
        let v = motion.speed_m_per_s;
        let (forward, dt) = match self.last {
            Some((t0, _)) if sample.t <= t0 => return None,
            Some((t0, v0)) if v.is_finite() => ((v - v0) / (sample.t - t0), sample.t - t0),
            Some((t0, _)) => (0.0, sample.t - t0),
            None => (0.0, 0.0),
        };
        self.last = Some((sample.t, if v.is_finite() { v } else { 0.0 }));
        let sideways = if v.is_finite() && motion.yaw_rate_rad_per_s.is_finite() {
            v * motion.yaw_rate_rad_per_s
        } else {
            0.0
        };
        let walker_accel = Vector3::new(forward, sideways, 0.0);
        let cleaned = f - self.camera_from_walker * walker_accel;
        // A bump (or a collision stopping the walker dead) is not gravity: such a reading is
        // left out instead of being smoothed in, where it would tilt the floor for seconds.
        let n = cleaned.norm();
        let current = self.smoothed.unwrap_or(cleaned);
        let off_axis = cleaned.angle(&current);
        if !(MIN_ACCEL_NORM..=MAX_ACCEL_NORM).contains(&n) || off_axis > MAX_STEP_TILT_RAD {
            self.rejected += 1;
            return None;
        }
        let smoothed = match self.smoothed {
            None => cleaned,
            Some(s) => {
                let k = (dt / self.time_constant_s.max(1e-6)).min(1.0);
                s + (cleaned - s) * k
            }
        };
        self.smoothed = Some(smoothed);
        Some(AccelSample {
            t: sample.t,
            specific_force: smoothed,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Calibration;
    use crate::perception::FloorEstimate;

    #[test]
    fn braking_does_not_tilt_the_floor() {
        let cal = Calibration::builtin();
        let mount = cal.kinect.mount.walker_from_camera();
        let mut g = GravityFilter::new(&mount, 0.5);
        // Gravity plus a steady 1.5 m/s^2 deceleration, as the camera feels it.
        let decel = Vector3::new(-1.5, 0.0, 0.0);
        let f_walker = decel + Vector3::new(0.0, 0.0, GRAVITY_M_PER_S2);
        let f_camera = mount.rotation.inverse() * f_walker;
        let mut out = None;
        for k in 0..30 {
            let t = k as f64 / 30.0;
            let motion = Motion {
                speed_m_per_s: 1.2 - 1.5 * t,
                yaw_rate_rad_per_s: 0.0,
            };
            out = g.update(
                &AccelSample {
                    t,
                    specific_force: f_camera,
                },
                &motion,
            );
        }
        let cleaned = FloorEstimate::from_gravity(&mount, Some(&out.unwrap().specific_force));
        let raw = FloorEstimate::from_gravity(&mount, Some(&f_camera));
        let tilt = |e: &FloorEstimate| e.walker_from_camera.rotation.angle_to(&mount.rotation);
        assert!(
            tilt(&cleaned) < 0.2f64.to_radians(),
            "{}",
            tilt(&cleaned).to_degrees()
        );
        // Without the correction the floor would tilt by atan(1.5 / 9.81) = 8.7 degrees.
        assert!(
            (tilt(&raw).to_degrees() - 8.69).abs() < 0.1,
            "{}",
            tilt(&raw).to_degrees()
        );
        // A collision's jolt is left out, and the estimate is unchanged by it.
        let before = g.current().unwrap().specific_force;
        let rejected_before = g.rejected();
        let jolt = AccelSample {
            t: 1.05,
            specific_force: f_camera + Vector3::new(300.0, 0.0, 0.0),
        };
        assert!(g.update(&jolt, &Motion::default()).is_none());
        let tilted = AccelSample {
            t: 1.1,
            specific_force: mount.rotation.inverse()
                * (UnitQuaternion::from_euler_angles(0.0, 0.3, 0.0) * Vector3::new(0.0, 0.0, 9.8)),
        };
        assert!(g.update(&tilted, &Motion::default()).is_none());
        assert_eq!(g.current().unwrap().specific_force, before);
        assert_eq!(g.rejected(), rejected_before + 2);
        // Bad readings are skipped, not smoothed in.
        let bad = AccelSample {
            t: 2.0,
            specific_force: Vector3::new(f64::NAN, 0.0, 9.8),
        };
        assert!(g.update(&bad, &Motion::default()).is_none());
        let old = AccelSample {
            t: 0.5,
            specific_force: f_camera,
        };
        assert!(g.update(&old, &Motion::default()).is_none());
    }
}
