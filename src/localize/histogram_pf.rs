//! The histogram-matching particle filter, redone as a Rao-Blackwellised filter with a
//! scan-matched proposal (Grisetti, Stachniss and Burgard 2007).
//!
//! The thesis's filter (Appendix A) weighted 2-D pose particles by how well each frame's obstacle
//! points fit *one* map built from the filter's own estimate. That map moves with the estimate, so
//! the weights chase their own error: measured on a 90 s walk without braking, it ended 18 m off
//! where the encoders alone ended 2 cm off.
//!
//! Here every particle is a pose **and its own local map** (a voxel map of the points it placed),
//! so a hypothesis is judged against what it built itself. Per update, for each particle:
//!
//! 1. the encoders' motion since the last update predicts its pose;
//! 2. the frame is registered against its map from there (point-to-point ICP, [`ScanMatcher`]);
//! 3. the encoder motion and the match are fused by their covariances ([`fuse`]): the proposal is
//!    that Gaussian, so where a braked wheel slipped the match moves the particle and where the
//!    scene has no structure the encoders do;
//! 4. its pose is drawn from the proposal and the frame added to its map at that pose;
//! 5. its weight grows by the proposal's normaliser: how well the two sources agree (the
//!    Gaussian `N(scan - encoders; 0, P_e + P_s)`) times how well the frame fits its map at the
//!    match (inlier residuals, outliers at the threshold), counted as at most
//!    `independent_points` points (neighbouring pixels are far from independent).
//!
//! Systematic resampling when the effective sample size drops below the configured fraction
//! copies maps with their particles. Few particles are needed: the proposal is already sharp.
//! When every weight collapses (not finite) the weights are reset, counted in `recoveries`.

use super::fused_motion::{fuse, MotionSource};
use super::motion_model::{Increment, MotionModel};
use super::particles::{normalize_log_weights, resample_below, weighted_pose_after};
use super::scan_match::{FallbackReason, MatchStatus, ScanMatcher};
use super::{
    CorrectionReport, Localizer, LocalizerCounts, Observations, OdometryDelta, PoseEstimate,
};
use crate::config::{FusionConfig, HistogramPfConfig, ScanMatchingConfig};
use crate::geometry::Pose2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[derive(Debug, Clone)]
struct Particle {
    pose: Pose2,
    matcher: ScanMatcher,
}

pub struct HistogramPf {
    config: HistogramPfConfig,
    scan: ScanMatchingConfig,
    fusion: FusionConfig,
    motion: MotionModel,
    particles: Vec<Particle>,
    log_w: Vec<f64>,
    pending: Increment,
    rng: ChaCha8Rng,
    counts: LocalizerCounts,
    t: f64,
    parents: Vec<usize>,
}

impl HistogramPf {
    pub fn new(
        config: HistogramPfConfig,
        scan: ScanMatchingConfig,
        fusion: FusionConfig,
        motion: MotionModel,
        seed: u64,
    ) -> Self {
        let mut f = HistogramPf {
            config,
            scan,
            fusion,
            motion,
            particles: Vec::new(),
            log_w: Vec::new(),
            pending: Increment::default(),
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x4157_0C2A),
            counts: LocalizerCounts::default(),
            t: 0.0,
            parents: Vec::new(),
        };
        f.reset(Pose2::IDENTITY, 0.0);
        f
    }

    pub fn log_weights(&self) -> &[f64] {
        &self.log_w
    }

    /// Each particle's pose.
    pub fn poses(&self) -> Vec<Pose2> {
        self.particles.iter().map(|p| p.pose).collect()
    }

    /// The log of how well a frame fits a particle's map at its match: inliers by their RMS
    /// residual, outliers at the correspondence threshold, scaled to `independent_points`.
    fn fit_log_likelihood(&self, q: &super::scan_match::MatchQuality) -> f64 {
        if q.points == 0 {
            return 0.0;
        }
        let sigma = self.scan.min_residual_sigma_m.max(1e-3);
        let inlier = -0.5 * (q.rms_residual_m / sigma).powi(2);
        let outlier = -0.5 * (q.threshold_m / sigma).powi(2);
        let f = q.inlier_fraction.clamp(0.0, 1.0);
        let n = self.config.independent_points.min(q.points as f64);
        n * (f * inlier + (1.0 - f) * outlier)
    }

    fn resample_if_needed(&mut self) {
        if resample_below(
            &mut self.particles,
            &mut self.log_w,
            self.config.resample_below_ess_fraction,
            &mut self.rng,
            &mut self.parents,
        ) {
            self.counts.resamples += 1;
        }
    }
}

impl Localizer for HistogramPf {
    fn name(&self) -> &'static str {
        "histogram-pf"
    }

    fn reset(&mut self, pose: Pose2, t: f64) {
        let n = self.config.particles.max(1);
        let p = Particle {
            pose,
            matcher: ScanMatcher::new(self.scan.clone()),
        };
        self.particles = vec![p; n];
        self.log_w = vec![-(n as f64).ln(); n];
        self.pending = Increment::default();
        self.t = t;
    }

    fn predict(&mut self, odometry: &OdometryDelta) {
        self.pending.add(odometry, &self.motion);
        if odometry.t.is_finite() {
            self.t = self.t.max(odometry.t);
        }
    }

    fn correct(&mut self, observations: &Observations<'_>) -> CorrectionReport {
        let c = &self.config;
        let first = self.particles[0].matcher.map().is_empty();
        if !first
            && self.pending.travel_m < c.min_travel_m
            && self.pending.turn_rad < c.min_turn_rad
        {
            return CorrectionReport::default();
        }
        let points = observations.obstacle_points;
        let pending = std::mem::take(&mut self.pending);
        let mut matched = 0u32;
        let mut fell_back = 0u32;
        let mut non_finite = 0u64;
        for i in 0..self.particles.len() {
            let start = self.particles[i].pose;
            let (predicted, _) = pending.predict(&start);
            let report = self.particles[i].matcher.register(points, &predicted);
            if i == 0 {
                non_finite = report.non_finite as u64;
            }
            let scan = report.increment_from(&start);
            let fused = fuse(&pending, scan.as_ref(), &self.fusion, self.motion.track_m);
            let mut proposal = fused.increment.clone();
            proposal.covariance *= self.config.proposal_spread.powi(2);
            let pose = proposal.sampler().sample(&start, &mut self.rng);
            self.particles[i].pose = pose;
            self.particles[i].matcher.commit(&pose);
            match report.status {
                MatchStatus::Matched | MatchStatus::Partial { .. } => {
                    matched += 1;
                    let agree = if fused.source == MotionSource::Encoders {
                        0.0
                    } else {
                        -0.5 * fused.chi2
                    };
                    self.log_w[i] += agree + self.fit_log_likelihood(&report.quality);
                }
                MatchStatus::Fallback(FallbackReason::EmptyMap) => {}
                MatchStatus::Fallback(_) => fell_back += 1,
            }
        }
        self.counts.non_finite_points += non_finite;
        if matched == 0 {
            if fell_back > 0 {
                self.counts.fallbacks += 1;
            }
            return CorrectionReport::default();
        }
        if !normalize_log_weights(&mut self.log_w) {
            let n = self.particles.len() as f64;
            self.log_w.fill(-n.ln());
            self.counts.recoveries += 1;
        }
        self.resample_if_needed();
        self.counts.updates += 1;
        CorrectionReport {
            used: matched,
            rejected: fell_back,
        }
    }

    fn estimate(&self) -> PoseEstimate {
        let (pose, covariance) = weighted_pose_after(
            self.particles.iter().map(|p| p.pose),
            &self.log_w,
            &self.pending,
        );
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

#[cfg(test)]
mod tests;
