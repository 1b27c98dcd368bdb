//! `kind = "scan-matching"`: the encoders' motion fused with each frame's scan match, integrated
//! from the start pose. No global map and no loop closure: its error still grows, but with the
//! distance the walls leave unconstrained rather than with the wheels' slip.

use super::{FallbackReason, MatchStatus, ScanMatchReport, ScanMatcher};
use crate::config::{FusionConfig, ScanMatchingConfig};
use crate::geometry::Pose2;
use crate::localize::fused_motion::{FusedMotion, MotionSource};
use crate::localize::motion_model::{Increment, MotionModel};
use crate::localize::{
    CorrectionReport, Localizer, LocalizerCounts, Observations, OdometryDelta, PoseEstimate,
};

pub struct ScanMatching {
    matcher: ScanMatcher,
    motion: FusedMotion,
    start: Pose2,
    /// The fused motion from `start` to the last frame.
    path: Increment,
    /// `start * path.relative`.
    pose: Pose2,
    t: f64,
    counts: LocalizerCounts,
    last: Option<ScanMatchReport>,
}

impl ScanMatching {
    pub fn new(config: ScanMatchingConfig, fusion: FusionConfig, model: MotionModel) -> Self {
        ScanMatching {
            matcher: ScanMatcher::new(config),
            motion: FusedMotion::new(model, fusion),
            start: Pose2::IDENTITY,
            path: Increment::default(),
            pose: Pose2::IDENTITY,
            t: 0.0,
            counts: LocalizerCounts::default(),
            last: None,
        }
    }

    /// The last frame's registration.
    pub fn last_match(&self) -> Option<&ScanMatchReport> {
        self.last.as_ref()
    }

    pub fn matcher(&self) -> &ScanMatcher {
        &self.matcher
    }
}

impl Localizer for ScanMatching {
    fn name(&self) -> &'static str {
        "scan-matching"
    }

    fn reset(&mut self, pose: Pose2, t: f64) {
        self.matcher.reset();
        self.motion.clear();
        self.start = pose;
        self.path = Increment::default();
        self.pose = pose;
        self.t = t;
        self.last = None;
    }

    fn predict(&mut self, odometry: &OdometryDelta) {
        self.motion.add(odometry);
        if odometry.t.is_finite() {
            self.t = self.t.max(odometry.t);
        }
    }

    fn correct(&mut self, observations: &Observations<'_>) -> CorrectionReport {
        let predicted = self.pose * self.motion.encoder().relative;
        let report = self
            .matcher
            .register(observations.obstacle_points, &predicted);
        let c = &mut self.counts;
        c.non_finite_points += report.non_finite as u64;
        match report.status {
            MatchStatus::Matched => c.updates += 1,
            MatchStatus::Partial { .. } => {
                c.updates += 1;
                c.degenerate += 1;
            }
            MatchStatus::Fallback(FallbackReason::EmptyMap) => {}
            MatchStatus::Fallback(_) => c.fallbacks += 1,
        }
        let scan = report.increment_from(&self.pose);
        let fused = self.motion.take(scan.as_ref());
        if fused.source == MotionSource::ScanOverruled {
            self.counts.disagreements += 1;
        }
        self.path.compose(&fused.increment);
        self.pose = self.start * self.path.relative;
        self.matcher.commit(&self.pose);
        let q = report.quality;
        self.last = Some(report);
        CorrectionReport {
            used: q.inliers as u32,
            rejected: (q.points - q.inliers.min(q.points)) as u32 + report.non_finite as u32,
        }
    }

    fn estimate(&self) -> PoseEstimate {
        let mut total = self.path.clone();
        total.compose(self.motion.encoder());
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
