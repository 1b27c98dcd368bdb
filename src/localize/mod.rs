//! Localization behind one trait, chosen in `rollator.toml` (`[localizer] kind = ...`).
//!
//! A localizer owns no I/O and no clock: it is given odometry increments and observations, and
//! read for its estimate. That keeps every localizer replayable, testable and benchable.
//!
//! - `dead-reckoning`: the odometry alone (encoders, or velocities via [`velocity_deltas`]).
//! - `histogram-pf`: particles, each a pose with its own local map, drawn from the encoders fused
//!   with a scan match against that map (Grisetti et al. 2007).
//! - `fastslam1` / `fastslam2`: particles with a 2x2 EKF per AprilTag landmark (Montemerlo et al.).
//! - `scan-matching`: each frame's obstacle points registered against a local map (KISS-ICP style),
//!   fused with the encoders ([`FusedMotion`], the motion source the filters can share).

mod dead_reckoning;
mod fastslam;
pub mod fused_motion;
mod histogram_pf;
mod motion_model;
mod odometry;
mod particles;
pub mod range_bearing;
pub mod scan_match;
#[cfg(test)]
mod test_room;
mod velocity;

pub use dead_reckoning::{integrate_arc, DeadReckoning};
pub use fastslam::{FastSlam, FastSlamVersion, LandmarkEstimate, LandmarkMap};
pub use fused_motion::{Fused, FusedMotion, MotionSource, ScanOdometry, ScanOdometryFrame};
pub use histogram_pf::HistogramPf;
pub use motion_model::{symmetric_sqrt, Increment, IncrementSampler, MotionModel};
pub use odometry::{Odometer, OdometryDelta, OdometryRejection, OdometryRejections};
pub use particles::{
    effective_sample_size, normalize_log_weights, systematic_resample, weighted_pose,
};
pub use scan_match::{
    FallbackReason, MatchQuality, MatchStatus, ScanIncrement, ScanMatchReport, ScanMatcher,
    ScanMatching,
};
pub use velocity::{velocity_deltas, VelocityDeltas, MAX_VELOCITY_INTERVAL_S};

use crate::config::{
    FastSlamMode, FastSlamMotion, LocalizerConfig, LocalizerKind, OdometryCalibration, TagMap,
};
use crate::geometry::Pose2;
use crate::landmarks::MeasurementNoise;
use crate::map::OccupancyGrid;
use crate::sensors::{LandmarkObservation, Time};
use nalgebra::{Matrix2, Matrix3, Vector2};

/// A pose with its uncertainty. Covariance order: x, y, heading (m^2, m^2 rad, rad^2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseEstimate {
    pub t: Time,
    pub pose: Pose2,
    pub covariance: Matrix3<f64>,
}

/// What a frame offers a localizer for correction, all in the walker frame.
#[derive(Debug, Clone, Copy, Default)]
pub struct Observations<'a> {
    pub t: Time,
    /// 2-D obstacle points from the depth frame (walker frame, metres).
    pub obstacle_points: &'a [Vector2<f64>],
    /// Landmarks (AprilTags) seen in the frame.
    pub landmarks: &'a [LandmarkObservation],
    /// The occupancy map built so far (before this frame), for scan matching.
    pub map: Option<&'a OccupancyGrid>,
}

/// What a correction did, for counters and logs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CorrectionReport {
    pub used: u32,
    pub rejected: u32,
}

/// What a localizer has done and refused so far, by cause (zero where it does not apply).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub struct LocalizerCounts {
    /// Corrections that moved and weighted the particles.
    pub updates: u64,
    /// Landmark observations used to weight and to update landmarks.
    pub observations_used: u64,
    /// Landmarks added to the map (mapping mode).
    pub new_landmarks: u64,
    /// Observations no particle could explain within the Mahalanobis gate (a moved tag, a
    /// misdetection).
    pub gated: u64,
    /// Observations of tags not in the known map (localization mode).
    pub unknown_ids: u64,
    /// Observations dropped because their id appeared more than once in one frame.
    pub duplicate_ids: u64,
    /// Observations with a range or bearing that is not finite, or a range not above zero.
    pub bad_measurements: u64,
    pub resamples: u64,
    /// Times every weight collapsed: the histogram PF re-seeds around the last estimate,
    /// FastSLAM leaves the weights uniform.
    pub recoveries: u64,
    /// Frames whose scan match was refused (too few points or inliers, no structure, diverged):
    /// the encoders alone moved the walker.
    pub fallbacks: u64,
    /// Frames matched in some directions only (a single wall): the encoders filled the others.
    pub degenerate: u64,
    /// Frames where encoders and scan match disagreed beyond the fusion gate (the scan match
    /// taken on a braked interval, refused otherwise).
    pub disagreements: u64,
    /// Obstacle points skipped because a coordinate was not finite.
    pub non_finite_points: u64,
    /// Times FastSLAM found itself lost (mapped tags in view, every observation of them gated
    /// for `relocalize_after_gated_frames` frames) and re-drew particles from those observations.
    pub relocalizations: u64,
}

/// The seam every localizer plugs into.
pub trait Localizer: Send {
    /// The name used in `rollator.toml` and in evaluation output.
    fn name(&self) -> &'static str;
    /// Starts over at a known pose.
    fn reset(&mut self, pose: Pose2, t: Time);
    /// Moves the estimate by one odometry increment.
    fn predict(&mut self, odometry: &OdometryDelta);
    /// Corrects the estimate with a frame's observations. Dead reckoning ignores them.
    fn correct(&mut self, _observations: &Observations<'_>) -> CorrectionReport {
        CorrectionReport::default()
    }
    /// The current estimate.
    fn estimate(&self) -> PoseEstimate;
    /// Counters of what was used and refused.
    fn counts(&self) -> LocalizerCounts {
        LocalizerCounts::default()
    }
    /// The landmark map of the most likely particle, by id (empty without landmarks).
    fn landmarks(&self) -> Vec<(u32, LandmarkEstimate)> {
        Vec::new()
    }
    /// Whether it keeps a landmark map ([`Self::landmarks`]; empty when nothing is mapped yet).
    /// The tag detector searches only where a map says tags are, so without one it searches
    /// every colour frame whole.
    fn keeps_landmarks(&self) -> bool {
        false
    }
    /// The mapped landmarks as the walker should see them: each one's position in the walker
    /// frame, mean and covariance (what the tag detector searches around). By default from
    /// [`Self::estimate`] and [`Self::landmarks`], their errors taken as independent; a filter
    /// whose map and pose err together (SLAM) gives the spread of the landmark relative to the
    /// pose, far smaller than the two added.
    fn landmarks_from_walker(&self) -> Vec<WalkerLandmark> {
        let e = self.estimate();
        self.landmarks()
            .into_iter()
            .map(|(id, l)| {
                let (mean, covariance) = e.pose.inverse_transform_point_with_covariance(
                    l.mean,
                    &e.covariance,
                    &l.covariance,
                );
                WalkerLandmark {
                    id,
                    mean,
                    covariance,
                }
            })
            .collect()
    }
}

/// A mapped landmark in the walker frame (x forward, y left, metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WalkerLandmark {
    pub id: u32,
    pub mean: Vector2<f64>,
    pub covariance: Matrix2<f64>,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LocalizeError {
    #[error("[localizer.fastslam] mode = \"localization\" needs a tag map: set `tags = \"calibration/tags.toml\"` in [calibration] (`rollator map save` writes one)")]
    NoTagMap,
}

/// Everything a localizer is built from.
#[derive(Debug, Clone, Copy)]
pub struct LocalizerSetup<'a> {
    pub config: &'a LocalizerConfig,
    pub odometry: &'a OdometryCalibration,
    /// Noise of a landmark's range and bearing.
    pub measurement: MeasurementNoise,
    /// The surveyed tag map (`[calibration] tags`), for FastSLAM's localization mode.
    pub tags: Option<&'a TagMap>,
    /// Seeds the localizer's own random stream (filters; unused by dead reckoning).
    pub seed: u64,
}

impl<'a> LocalizerSetup<'a> {
    /// A setup with the default measurement noise and no tag map.
    pub fn new(config: &'a LocalizerConfig, odometry: &'a OdometryCalibration, seed: u64) -> Self {
        LocalizerSetup {
            config,
            odometry,
            measurement: MeasurementNoise::default(),
            tags: None,
            seed,
        }
    }
}

/// Builds the localizer of `kind` with its parameters from the setup.
pub fn build_localizer(
    kind: LocalizerKind,
    setup: &LocalizerSetup<'_>,
) -> Result<Box<dyn Localizer>, LocalizeError> {
    let c = setup.config;
    let motion = MotionModel::new(c.motion.clone(), setup.odometry.track_m);
    Ok(match kind {
        LocalizerKind::DeadReckoning => Box::new(DeadReckoning::new(
            setup.odometry.track_m,
            c.dead_reckoning.clone(),
        )),
        LocalizerKind::HistogramPf => Box::new(HistogramPf::new(
            c.histogram_pf.clone(),
            c.scan_matching.clone(),
            c.fusion.clone(),
            motion,
            setup.seed,
        )),
        LocalizerKind::FastSlam1 | LocalizerKind::FastSlam2 => {
            let version = if kind == LocalizerKind::FastSlam1 {
                FastSlamVersion::One
            } else {
                FastSlamVersion::Two
            };
            let known = match c.fastslam.mode {
                FastSlamMode::Mapping => None,
                FastSlamMode::Localization => Some(setup.tags.ok_or(LocalizeError::NoTagMap)?),
            };
            let fused = (c.fastslam.motion == FastSlamMotion::Fused).then(|| {
                ScanOdometry::new(c.scan_matching.clone(), c.fusion.clone(), motion.clone())
            });
            let slam = FastSlam::new(
                version,
                c.fastslam.clone(),
                motion,
                setup.measurement,
                known,
                setup.seed,
            );
            Box::new(match fused {
                Some(front) => slam.with_scan_odometry(front),
                None => slam,
            })
        }
        LocalizerKind::ScanMatching => Box::new(ScanMatching::new(
            c.scan_matching.clone(),
            c.fusion.clone(),
            motion,
        )),
    })
}
