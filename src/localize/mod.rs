//! Localization behind one trait, chosen in `rollator.toml` (`[localizer] kind = ...`).
//!
//! A localizer owns no I/O and no clock: it is given odometry increments and observations, and
//! read for its estimate. That keeps every localizer replayable, testable and benchable.

mod dead_reckoning;
mod odometry;

pub use dead_reckoning::{integrate_arc, DeadReckoning};
pub use odometry::{Odometer, OdometryDelta, OdometryRejection, OdometryRejections};

use crate::config::{LocalizerConfig, LocalizerKind, OdometryCalibration};
use crate::geometry::Pose2;
use crate::sensors::{LandmarkObservation, Time};
use nalgebra::{Matrix3, Vector2};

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
}

/// What a correction did, for counters and logs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CorrectionReport {
    pub used: u32,
    pub rejected: u32,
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
}

/// Builds the localizer of `kind` with its parameters from `config`.
/// `seed` seeds the localizer's own random stream (filters; unused by dead reckoning).
pub fn build_localizer(
    kind: LocalizerKind,
    config: &LocalizerConfig,
    odometry: &OdometryCalibration,
    _seed: u64,
) -> Box<dyn Localizer> {
    match kind {
        LocalizerKind::DeadReckoning => Box::new(DeadReckoning::new(
            odometry.track_m,
            config.dead_reckoning.clone(),
        )),
    }
}
