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
    /// The last encoder increment, to carry the prediction from the last reading to the frame's
    /// instant.
    last_step: Option<OdometryDelta>,
    track_m: f64,
}

/// Frames further than this from the last encoder reading are not extrapolated to (s).
const MAX_EXTRAPOLATION_S: f64 = 0.1;

impl ScanMatching {
    pub fn new(config: ScanMatchingConfig, fusion: FusionConfig, model: MotionModel) -> Self {
        ScanMatching {
            matcher: ScanMatcher::new(config),
            motion: FusedMotion::new(model.clone(), fusion),
            start: Pose2::IDENTITY,
            path: Increment::default(),
            pose: Pose2::IDENTITY,
            t: 0.0,
            counts: LocalizerCounts::default(),
            last: None,
            last_step: None,
            track_m: model.track_m,
        }
    }

    /// The last frame's registration.
    pub fn last_match(&self) -> Option<&ScanMatchReport> {
        self.last.as_ref()
    }

    pub fn matcher(&self) -> &ScanMatcher {
        &self.matcher
    }

    /// The motion from the last encoder reading to `t` at the last reading's rate (identity when
    /// unknown or too far): at 100 Hz encoders and 30 Hz frames a frame comes up to 10 ms after
    /// the last reading, 7 mrad at a brisk turn, and a map built from poses that lag in a turn is
    /// itself turned.
    fn extrapolation(&self, t: f64) -> Pose2 {
        let Some(d) = self.last_step else {
            return Pose2::IDENTITY;
        };
        let lead = t - d.t;
        if !(lead.is_finite() && d.dt > 0.0) || lead.abs() > MAX_EXTRAPOLATION_S {
            return Pose2::IDENTITY;
        }
        let s = lead / d.dt;
        let p = crate::localize::integrate_arc(
            &Pose2::IDENTITY,
            d.left_m * s,
            d.right_m * s,
            self.track_m,
        );
        if p.is_finite() {
            p
        } else {
            Pose2::IDENTITY
        }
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
        self.last_step = None;
    }

    fn predict(&mut self, odometry: &OdometryDelta) {
        self.motion.add(odometry);
        if odometry.left_m.is_finite() && odometry.right_m.is_finite() && odometry.t.is_finite() {
            self.last_step = Some(*odometry);
        }
        if odometry.t.is_finite() {
            self.t = self.t.max(odometry.t);
        }
    }

    fn correct(&mut self, observations: &Observations<'_>) -> CorrectionReport {
        // The points are of the frame's instant: registered and placed there, but the state
        // stays at the last encoder reading (the rest of the way comes with the next readings).
        let lead = self.extrapolation(observations.t);
        let predicted = self.pose * self.motion.encoder().relative * lead;
        let mut report = self
            .matcher
            .register(observations.obstacle_points, &predicted);
        report.pose = report.pose * lead.inverse();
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
        if matches!(
            fused.source,
            MotionSource::ScanOverruled | MotionSource::ScanRefused
        ) {
            self.counts.disagreements += 1;
        }
        self.path.compose(&fused.increment);
        self.pose = self.start * self.path.relative;
        self.matcher.commit(&(self.pose * lead));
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
