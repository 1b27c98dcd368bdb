//! A deterministic kinematic recording: ground truth that follows a route exactly, and encoder
//! counts from the wheels' travel with a small scale error, random slip noise and quantisation.
//! No dynamics, no sensors but the encoders: the dynamics simulator replaces it.

use crate::config::OdometryCalibration;
use crate::dataset::Trajectory;
use crate::geometry::{pose3_from_pose2, Pose2};
use crate::sensors::EncoderReading;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// One piece of a route, driven by the axle midpoint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Segment {
    Straight {
        length_m: f64,
    },
    /// `angle_rad` > 0 turns left (counter-clockwise).
    Arc {
        radius_m: f64,
        angle_rad: f64,
    },
}

impl Segment {
    fn length(&self) -> f64 {
        match *self {
            Segment::Straight { length_m } => length_m,
            Segment::Arc {
                radius_m,
                angle_rad,
            } => radius_m * angle_rad.abs(),
        }
    }
    fn curvature(&self) -> f64 {
        match *self {
            Segment::Straight { .. } => 0.0,
            Segment::Arc {
                radius_m,
                angle_rad,
            } => angle_rad.signum() / radius_m,
        }
    }
}

/// Everything that determines a kinematic recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KinematicSpec {
    pub route: Vec<Segment>,
    pub cruise_speed_m_per_s: f64,
    pub acceleration_m_per_s2: f64,
    /// Encoder and ground-truth sample rate.
    pub rate_hz: f64,
    /// Relative error of each wheel's effective diameter (counts per metre of floor too high if > 0).
    pub scale_error_left: f64,
    pub scale_error_right: f64,
    /// Random slip: standard deviation of each wheel's counted travel per sqrt(metre).
    pub slip_sigma_per_sqrt_m: f64,
    pub seed: u64,
    /// Timestamp of the first sample (TUM-like datasets use Unix time).
    pub start_time_s: f64,
}

impl KinematicSpec {
    /// A rounded 3 m x 2 m loop followed by an S-bend, at 1 m/s: the built-in default.
    pub fn default_loop() -> Self {
        use std::f64::consts::FRAC_PI_2;
        let corner = Segment::Arc {
            radius_m: 0.8,
            angle_rad: FRAC_PI_2,
        };
        KinematicSpec {
            route: vec![
                Segment::Straight { length_m: 3.0 },
                corner,
                Segment::Straight { length_m: 2.0 },
                corner,
                Segment::Straight { length_m: 3.0 },
                corner,
                Segment::Straight { length_m: 2.0 },
                corner,
                Segment::Arc {
                    radius_m: 1.0,
                    angle_rad: -FRAC_PI_2,
                },
                Segment::Arc {
                    radius_m: 1.0,
                    angle_rad: FRAC_PI_2,
                },
                Segment::Straight { length_m: 1.0 },
            ],
            cruise_speed_m_per_s: 1.0,
            acceleration_m_per_s2: 0.5,
            rate_hz: 100.0,
            scale_error_left: 0.004,
            scale_error_right: -0.003,
            slip_sigma_per_sqrt_m: 0.002,
            seed: 1,
            start_time_s: 1000.0,
        }
    }

    pub fn route_length(&self) -> f64 {
        self.route.iter().map(Segment::length).sum()
    }

    /// Distance along the route after `t` seconds of a trapezoidal speed profile (from rest to rest).
    fn distance_at(&self, t: f64) -> f64 {
        let (v, a, total) = (
            self.cruise_speed_m_per_s,
            self.acceleration_m_per_s2,
            self.route_length(),
        );
        let ramp_t = v / a;
        let ramp_d = 0.5 * a * ramp_t * ramp_t;
        if 2.0 * ramp_d >= total {
            // Never reaches cruise speed: accelerate to the middle, then brake.
            let half_t = (total / a).sqrt();
            return if t <= half_t {
                0.5 * a * t * t
            } else {
                let tb = (2.0 * half_t - t).max(0.0);
                total - 0.5 * a * tb * tb
            };
        }
        let cruise_t = (total - 2.0 * ramp_d) / v;
        if t <= ramp_t {
            0.5 * a * t * t
        } else if t <= ramp_t + cruise_t {
            ramp_d + v * (t - ramp_t)
        } else {
            let tb = (2.0 * ramp_t + cruise_t - t).max(0.0);
            total - 0.5 * a * tb * tb
        }
    }

    fn duration(&self) -> f64 {
        let (v, a, total) = (
            self.cruise_speed_m_per_s,
            self.acceleration_m_per_s2,
            self.route_length(),
        );
        let ramp_d = v * v / (2.0 * a);
        if 2.0 * ramp_d >= total {
            2.0 * (total / a).sqrt()
        } else {
            2.0 * v / a + (total - 2.0 * ramp_d) / v
        }
    }

    /// The pose and the unwrapped heading after `s` metres along the route.
    fn pose_at(&self, s: f64) -> (Pose2, f64) {
        let mut pose = Pose2::IDENTITY;
        let mut heading = 0.0;
        let mut left = s;
        for seg in &self.route {
            let l = seg.length().min(left);
            let k = seg.curvature();
            let step = if k == 0.0 {
                Pose2::new(l, 0.0, 0.0)
            } else {
                let dphi = k * l;
                Pose2::new(dphi.sin() / k, (1.0 - dphi.cos()) / k, dphi)
            };
            pose = pose * step;
            heading += k * l;
            left -= l;
            if left <= 0.0 {
                break;
            }
        }
        (pose, heading)
    }
}

/// The generated streams.
#[derive(Debug, Clone, PartialEq)]
pub struct KinematicRecording {
    pub encoders: Vec<EncoderReading>,
    /// The rear-axle midpoint's true pose.
    pub ground_truth: Trajectory,
}

/// Generates a recording. Deterministic: the same spec (with its seed) gives the same numbers.
pub fn generate(spec: &KinematicSpec, odometry: &OdometryCalibration) -> KinematicRecording {
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let unit = Normal::new(0.0, 1.0).expect("unit normal");
    let half_track = odometry.track_m / 2.0;
    let n = (spec.duration() * spec.rate_hz).ceil() as usize + 1;
    let mut rec = KinematicRecording {
        encoders: Vec::with_capacity(n),
        ground_truth: Trajectory::default(),
    };
    let (mut counted_left, mut counted_right) = (0.0, 0.0);
    let (mut last_left, mut last_right) = (0.0, 0.0);
    for i in 0..n {
        let t = i as f64 / spec.rate_hz;
        let s = spec.distance_at(t);
        let (pose, heading) = spec.pose_at(s);
        // Each wheel's floor travel along a path of curvature k: s -/+ (b/2) * heading.
        let (left, right) = (s - half_track * heading, s + half_track * heading);
        let (dl, dr) = (left - last_left, right - last_right);
        (last_left, last_right) = (left, right);
        let slip = |d: f64, rng: &mut ChaCha8Rng| {
            spec.slip_sigma_per_sqrt_m * d.abs().sqrt() * unit.sample(rng)
        };
        counted_left += dl * (1.0 + spec.scale_error_left) + slip(dl, &mut rng);
        counted_right += dr * (1.0 + spec.scale_error_right) + slip(dr, &mut rng);
        let counts = |m: f64, per: f64, sign: i8| (m / per).floor() as i64 * sign as i64;
        rec.encoders.push(EncoderReading {
            t: spec.start_time_s + t,
            left: counts(
                counted_left,
                odometry.metres_per_count_left(),
                odometry.sign_left,
            ),
            right: counts(
                counted_right,
                odometry.metres_per_count_right(),
                odometry.sign_right,
            ),
        });
        rec.ground_truth
            .push(spec.start_time_s + t, pose3_from_pose2(&pose));
    }
    rec
}

/// Writes a kinematic recording as a dataset: `encoders.txt`, `groundtruth.txt` (rear axle) and a
/// `dataset.toml` that carries the odometry calibration and the exact spec, so it can be regenerated.
pub fn write_dataset(
    dir: &std::path::Path,
    spec: &KinematicSpec,
    odometry: &OdometryCalibration,
    overwrite: bool,
) -> Result<crate::dataset::WriteStats, crate::dataset::DatasetError> {
    use crate::dataset::{DatasetConfig, DatasetWriter, GroundTruthBody, WriterOptions};
    use crate::sensors::GroundTruthPose;
    let rec = generate(spec, odometry);
    let simulation = toml::Value::try_from(spec).map_err(|e| {
        crate::dataset::DatasetError::file(
            dir.join("dataset.toml"),
            format!("cannot store the spec: {e}"),
        )
    })?;
    let config = DatasetConfig {
        name: "kinematic loop".into(),
        notes: format!(
            "Generated by `rollator generate kinematic --seed {}`: a walker following a {:.1} m route of lines and \
             arcs exactly, encoders with a scale error, slip noise and quantisation. No images.",
            spec.seed,
            spec.route_length()
        ),
        groundtruth_body: GroundTruthBody::RearAxle,
        odometry: Some(odometry.clone()),
        simulation: Some(simulation),
        ..DatasetConfig::default()
    };
    let mut w = DatasetWriter::create_with(dir, &config, WriterOptions { overwrite })?;
    for r in &rec.encoders {
        w.write_encoder(r)?;
    }
    for (t, pose) in rec.ground_truth.stamps.iter().zip(&rec.ground_truth.poses) {
        w.write_ground_truth(&GroundTruthPose { t: *t, pose: *pose })?;
    }
    w.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::DeadReckoningConfig;
    use crate::geometry::pose2_from_pose3;
    use crate::localize::{DeadReckoning, Localizer, Odometer};

    fn odometry() -> OdometryCalibration {
        let c = crate::config::Calibration::builtin();
        OdometryCalibration::from_walker(&c.walker, &c.encoders)
    }

    fn noiseless(mut spec: KinematicSpec) -> KinematicSpec {
        spec.scale_error_left = 0.0;
        spec.scale_error_right = 0.0;
        spec.slip_sigma_per_sqrt_m = 0.0;
        spec
    }

    #[test]
    fn the_loop_closes_and_ends_at_rest() {
        let spec = KinematicSpec::default_loop();
        let (p, heading) = spec.pose_at(spec.route_length() - 1.0 - std::f64::consts::PI);
        // After the four corners the walker is back at the start, facing the way it started.
        assert!(p.x.abs() < 1e-9 && p.y.abs() < 1e-9, "{p:?}");
        assert!((heading - 2.0 * std::f64::consts::PI).abs() < 1e-9);
        assert!((spec.distance_at(spec.duration()) - spec.route_length()).abs() < 1e-9);
        assert!((spec.distance_at(spec.duration() - 0.01) - spec.route_length()).abs() < 1e-4);
    }

    #[test]
    fn same_seed_same_recording_other_seed_other_noise() {
        let spec = KinematicSpec::default_loop();
        let a = generate(&spec, &odometry());
        assert_eq!(a, generate(&spec, &odometry()));
        let mut other = spec.clone();
        other.seed = 2;
        assert_ne!(a.encoders, generate(&other, &odometry()).encoders);
    }

    #[test]
    fn without_noise_dead_reckoning_follows_the_truth_to_quantisation() {
        let spec = noiseless(KinematicSpec::default_loop());
        let o = odometry();
        let rec = generate(&spec, &o);
        let mut odo = Odometer::new(o.clone());
        let mut dr = DeadReckoning::new(o.track_m, DeadReckoningConfig::default());
        let mut worst: f64 = 0.0;
        for (r, gt) in rec.encoders.iter().zip(&rec.ground_truth.poses) {
            if let Some(d) = odo.update(r).unwrap() {
                dr.predict(&d);
            }
            worst = worst.max(
                (dr.estimate().pose.translation() - pose2_from_pose3(gt).translation()).norm(),
            );
        }
        // One count is 2.5 mm; a count of heading error over 20 m grows to a few centimetres at most.
        assert!(worst < 0.05, "{worst}");
        assert!(worst > 0.0);
    }

    #[test]
    fn noise_makes_dead_reckoning_drift() {
        let spec = KinematicSpec::default_loop();
        let o = odometry();
        let rec = generate(&spec, &o);
        let mut odo = Odometer::new(o.clone());
        let mut dr = DeadReckoning::new(o.track_m, DeadReckoningConfig::default());
        for r in &rec.encoders {
            if let Some(d) = odo.update(r).unwrap() {
                dr.predict(&d);
            }
        }
        let end = pose2_from_pose3(rec.ground_truth.poses.last().unwrap());
        let err = (dr.estimate().pose.translation() - end.translation()).norm();
        assert!(err > 0.05 && err < 1.5, "{err}");
    }
}
