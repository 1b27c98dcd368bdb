//! `kind = "scan-matching"`: the encoders' motion fused with each frame's scan match
//! ([`ScanOdometry`], the same front end the filters predict with), integrated from the start
//! pose. No global map and no loop closure: its error still grows, but with the distance the walls
//! leave unconstrained rather than with the wheels' slip.

use super::ScanMatcher;
use crate::config::{FusionConfig, ScanMatchingConfig};
use crate::geometry::Pose2;
use crate::localize::fused_motion::ScanOdometry;
use crate::localize::motion_model::{Increment, MotionModel};
use crate::localize::{
    CorrectionReport, Localizer, LocalizerCounts, Observations, OdometryDelta, PoseEstimate,
};

pub struct ScanMatching {
    odometry: ScanOdometry,
    start: Pose2,
    /// The fused motion from `start` to the last frame.
    path: Increment,
    t: f64,
    counts: LocalizerCounts,
}

impl ScanMatching {
    pub fn new(config: ScanMatchingConfig, fusion: FusionConfig, model: MotionModel) -> Self {
        ScanMatching {
            odometry: ScanOdometry::new(config, fusion, model),
            start: Pose2::IDENTITY,
            path: Increment::default(),
            t: 0.0,
            counts: LocalizerCounts::default(),
        }
    }

    /// The local map (in the odometry frame, which starts at the start pose).
    pub fn matcher(&self) -> &ScanMatcher {
        self.odometry.matcher()
    }
}

impl Localizer for ScanMatching {
    fn name(&self) -> &'static str {
        "scan-matching"
    }

    fn reset(&mut self, pose: Pose2, t: f64) {
        self.odometry.reset();
        self.start = pose;
        self.path = Increment::default();
        self.t = t;
    }

    fn predict(&mut self, odometry: &OdometryDelta) {
        self.odometry.add(odometry);
        if odometry.t.is_finite() {
            self.t = self.t.max(odometry.t);
        }
    }

    fn correct(&mut self, observations: &Observations<'_>) -> CorrectionReport {
        let frame = self
            .odometry
            .frame(observations.obstacle_points, observations.t);
        if frame.count(&mut self.counts) {
            self.counts.updates += 1;
        }
        self.path.compose(&frame.fused.increment);
        let q = frame.quality;
        CorrectionReport {
            used: q.inliers as u32,
            rejected: (q.points - q.inliers.min(q.points)) as u32 + frame.non_finite as u32,
        }
    }

    fn estimate(&self) -> PoseEstimate {
        let mut total = self.path.clone();
        total.compose(self.odometry.encoder());
        let (pose, covariance) = total.predict(&self.start);
        PoseEstimate {
            t: self.t,
            pose,
            covariance,
        }
    }

    fn counts(&self) -> LocalizerCounts {
        self.counts
    }
}
