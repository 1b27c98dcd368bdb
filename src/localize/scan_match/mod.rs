//! 2-D scan matching on the depth stream, in the manner of KISS-ICP (Vizzo et al. 2023): each
//! frame's obstacle points, voxel-downsampled, are registered against a voxelised local map by
//! point-to-point ICP with a Geman-McClure kernel (Besl & McKay 1992), seeded by the encoders'
//! prediction, with a correspondence distance adapted to how far the matches have been from the
//! predictions, then a few point-to-line steps on the map's local normals (which point-to-point
//! cannot resolve below the map's point spacing, a few centimetres). The map keeps a few points per voxel within `max_range_m` of the walker.
//!
//! Every frame gets a [`MatchQuality`]. A frame that says nothing (too few points, too few
//! inliers, no structure in any direction, a diverged ICP) is a [`MatchStatus::Fallback`]: the
//! encoders alone move the walker. A frame constrained in some directions only (a single straight
//! wall: nothing along it; an arc at one range: nothing in heading) is [`MatchStatus::Partial`]:
//! its information is kept in the constrained directions only, the encoders decide the others.
//!
//! [`ScanMatcher::register`] does not change the map: the caller decides the pose the frame is
//! placed at ([`ScanMatcher::commit`]), usually after fusing the match with the encoders.

mod icp;
mod localizer;
mod threshold;
mod voxel_map;

pub use icp::HEADING_SCALE_M;
pub use localizer::ScanMatching;
pub use threshold::AdaptiveThreshold;
pub use voxel_map::VoxelMap;

use crate::config::ScanMatchingConfig;
use crate::geometry::Pose2;
use nalgebra::{Matrix3, Vector2};
use voxel_map::{downsample, KeyMap};

/// Point-to-line steps after the point-to-point iterations.
const POLISH_STEPS: usize = 3;

/// Why a frame was not matched.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FallbackReason {
    /// The local map is empty (the first frame, or after a reset).
    EmptyMap,
    /// Fewer usable points than `min_points` (none at all, one, NaNs only ...).
    TooFewPoints,
    /// Too few points found a map point within the threshold.
    TooFewInliers,
    /// No direction of the pose is constrained (no line in the scene).
    NoStructure,
    /// ICP failed (singular system, non-finite step).
    Diverged,
}

/// What a frame's match is good for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MatchStatus {
    /// Constrained in every direction.
    Matched,
    /// Constrained in some directions only: `unconstrained` of the three (x, y, heading) eigen
    /// directions of the information are left to the encoders.
    Partial {
        unconstrained: u8,
    },
    Fallback(FallbackReason),
}

/// How good a frame's match is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MatchQuality {
    /// Downsampled, finite, in-range points registered.
    pub points: usize,
    /// Points that found a map point within the threshold at the final pose.
    pub inliers: usize,
    pub inlier_fraction: f64,
    /// RMS of the inliers' point-to-point residuals (m).
    pub rms_residual_m: f64,
    pub iterations: u32,
    pub converged: bool,
    /// The correspondence distance used (m).
    pub threshold_m: f64,
    /// Ratio of the largest to the smallest eigenvalue of the point-to-line Hessian (heading in
    /// [`HEADING_SCALE_M`] units; infinite when singular).
    pub condition: f64,
    /// Its smallest eigenvalue per inlier (the degeneracy test's number).
    pub min_eigenvalue: f64,
    /// Covariance of the matched pose (x, y, heading, world axes, about the walker): the inverse
    /// Hessian scaled by the residual variance. `None` when some direction is unconstrained.
    pub covariance: Option<Matrix3<f64>>,
    /// The match's information (inverse covariance) in the constrained directions only (zero in
    /// the others); same axes as `covariance`.
    pub information: Matrix3<f64>,
}

impl Default for MatchQuality {
    fn default() -> Self {
        MatchQuality {
            points: 0,
            inliers: 0,
            inlier_fraction: 0.0,
            rms_residual_m: 0.0,
            iterations: 0,
            converged: false,
            threshold_m: 0.0,
            condition: f64::INFINITY,
            min_eigenvalue: 0.0,
            covariance: None,
            information: Matrix3::zeros(),
        }
    }
}

/// One frame's registration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanMatchReport {
    pub status: MatchStatus,
    /// The matched world pose (the prediction when falling back).
    pub pose: Pose2,
    pub predicted: Pose2,
    pub quality: MatchQuality,
    /// Input points skipped because a coordinate was not finite.
    pub non_finite: usize,
}

impl ScanMatchReport {
    pub fn is_fallback(&self) -> bool {
        matches!(self.status, MatchStatus::Fallback(_))
    }

    /// The match as a motion from `start` (a world pose): the relative pose in `start`'s frame and
    /// its information (x, y, heading of the relative pose; zero in unconstrained directions).
    /// `None` on a fallback.
    pub fn increment_from(&self, start: &Pose2) -> Option<ScanIncrement> {
        if self.is_fallback() {
            return None;
        }
        let (s, c) = start.heading.sin_cos();
        // A world-axes perturbation about the walker is R(start) times one in start's axes.
        let r = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
        let information = r.transpose() * self.quality.information * r;
        Some(ScanIncrement {
            relative: start.relative_to(&self.pose),
            information: 0.5 * (information + information.transpose()),
        })
    }
}

/// A scan match as a relative motion with its information (see [`ScanMatchReport::increment_from`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanIncrement {
    pub relative: Pose2,
    pub information: Matrix3<f64>,
}

/// Registers frames against its local map.
#[derive(Debug, Clone)]
pub struct ScanMatcher {
    config: ScanMatchingConfig,
    map: VoxelMap,
    threshold: AdaptiveThreshold,
    /// The last frame's downsampled points (walker frame), for [`ScanMatcher::commit`].
    frame: Vec<Vector2<f64>>,
    filtered: Vec<Vector2<f64>>,
    seen: KeyMap<()>,
    /// Normals of map points, valid until the map next changes.
    normals: icp::NormalCache,
}

impl ScanMatcher {
    pub fn new(config: ScanMatchingConfig) -> Self {
        ScanMatcher {
            map: VoxelMap::new(config.voxel_m, config.max_points_per_voxel),
            threshold: AdaptiveThreshold::new(
                config.initial_threshold_m,
                config.min_threshold_m,
                2.0 * config.voxel_m,
                config.max_range_m,
            ),
            config,
            frame: Vec::new(),
            filtered: Vec::new(),
            seen: KeyMap::default(),
            normals: icp::NormalCache::default(),
        }
    }

    pub fn config(&self) -> &ScanMatchingConfig {
        &self.config
    }

    /// Forgets the map and the threshold's history.
    pub fn reset(&mut self) {
        *self = ScanMatcher::new(self.config.clone());
    }

    pub fn map(&self) -> &VoxelMap {
        &self.map
    }

    /// Registers `points` (walker frame, metres) against the map, starting from `predicted` (the
    /// world pose the encoders suggest). Non-finite points and points beyond `max_range_m` are
    /// skipped; never panics. The map is unchanged until [`ScanMatcher::commit`].
    pub fn register(&mut self, points: &[Vector2<f64>], predicted: &Pose2) -> ScanMatchReport {
        let c = &self.config;
        let r2 = c.max_range_m * c.max_range_m;
        let mut non_finite = 0;
        self.filtered.clear();
        for p in points {
            if !(p.x.is_finite() && p.y.is_finite()) {
                non_finite += 1;
            } else if p.norm_squared() <= r2 {
                self.filtered.push(*p);
            }
        }
        downsample(
            &self.filtered,
            0.5 * c.voxel_m,
            &mut self.seen,
            &mut self.frame,
        );
        let threshold = self.threshold.value();
        let mut report = ScanMatchReport {
            status: MatchStatus::Fallback(FallbackReason::EmptyMap),
            pose: *predicted,
            predicted: *predicted,
            quality: MatchQuality {
                points: self.frame.len(),
                threshold_m: threshold,
                ..MatchQuality::default()
            },
            non_finite,
        };
        let fallback = |mut r: ScanMatchReport, why| {
            r.status = MatchStatus::Fallback(why);
            r.pose = r.predicted;
            r
        };
        if !predicted.is_finite() {
            return fallback(report, FallbackReason::Diverged);
        }
        if self.frame.len() < c.min_points {
            return fallback(report, FallbackReason::TooFewPoints);
        }
        if self.map.is_empty() {
            return fallback(report, FallbackReason::EmptyMap);
        }
        let kernel = c.kernel_fraction * threshold;
        let Some(result) = icp::register(
            &self.map,
            &self.frame,
            *predicted,
            threshold,
            kernel,
            c.icp_iterations,
            c.convergence_m,
        ) else {
            return fallback(report, FallbackReason::TooFewInliers);
        };
        if !result.pose.is_finite() {
            return fallback(report, FallbackReason::Diverged);
        }
        // Point-to-point converges from afar but stops within the map's point spacing of the
        // truth; a few point-to-line steps (in the constrained directions) finish the job.
        let mut pose = result.pose;
        let radius = 1.5 * c.voxel_m;
        let mut fit = icp::line_fit(
            &self.map,
            &self.frame,
            &pose,
            threshold,
            kernel,
            radius,
            &mut self.normals,
        );
        for _ in 0..POLISH_STEPS {
            let Some(step) = icp::constrained_step(&fit, c.degeneracy_threshold) else {
                break;
            };
            pose = Pose2::new(pose.x + step.x, pose.y + step.y, pose.heading + step.z);
            fit = icp::line_fit(
                &self.map,
                &self.frame,
                &pose,
                threshold,
                kernel,
                radius,
                &mut self.normals,
            );
            if step.xy().norm() + (step.z * HEADING_SCALE_M).abs() < c.convergence_m {
                break;
            }
        }
        if !pose.is_finite() {
            return fallback(report, FallbackReason::Diverged);
        }
        let q = &mut report.quality;
        q.inliers = fit.inliers;
        q.inlier_fraction = fit.inliers as f64 / self.frame.len() as f64;
        q.rms_residual_m = fit.rms_m;
        q.iterations = result.iterations;
        q.converged = result.converged;
        if q.inlier_fraction < c.min_inlier_fraction || fit.inliers < c.min_points {
            return fallback(report, FallbackReason::TooFewInliers);
        }
        let Some(info) = Information::of(&fit, c) else {
            return fallback(report, FallbackReason::NoStructure);
        };
        let q = &mut report.quality;
        q.condition = info.condition;
        q.min_eigenvalue = info.min_eigenvalue;
        q.covariance = info.covariance;
        q.information = info.information;
        report.pose = pose;
        report.status = match info.unconstrained {
            0 => MatchStatus::Matched,
            3 => return fallback(report, FallbackReason::NoStructure),
            n => MatchStatus::Partial { unconstrained: n },
        };
        if report.status == MatchStatus::Matched {
            self.threshold.update(&predicted.relative_to(&pose));
        }
        report
    }

    /// Places the last registered frame in the map at world pose `pose` and drops the map beyond
    /// `max_range_m` of it. A non-finite pose is ignored.
    pub fn commit(&mut self, pose: &Pose2) {
        if !pose.is_finite() {
            return;
        }
        let p = *pose;
        self.normals.clear();
        self.map
            .insert(self.frame.iter().map(|q| p.transform_point(*q)));
        self.map
            .remove_far(pose.translation(), self.config.max_range_m);
    }
}

/// The point-to-line information of a fit, split into constrained and unconstrained directions.
struct Information {
    condition: f64,
    min_eigenvalue: f64,
    covariance: Option<Matrix3<f64>>,
    information: Matrix3<f64>,
    unconstrained: u8,
}

impl Information {
    fn of(fit: &icp::LineFit, c: &ScanMatchingConfig) -> Option<Self> {
        if fit.weight.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
            || !fit.hessian.iter().all(|v| v.is_finite())
        {
            return None;
        }
        // Heading in metres at HEADING_SCALE_M, per unit weight.
        let d = Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, 1.0, 1.0 / HEADING_SCALE_M));
        let scaled = d * fit.hessian * d / fit.weight;
        let e = scaled.symmetric_eigen();
        let (min, max) = e
            .eigenvalues
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(lo, hi), v| {
                (lo.min(*v), hi.max(*v))
            });
        let var = fit.normal_var.max(c.min_residual_sigma_m.powi(2));
        // The information of `independent_points` points at most, per their weight.
        let points = fit.weight.min(c.independent_points);
        let mut kept = Matrix3::zeros();
        let mut cov = Matrix3::zeros();
        let mut unconstrained = 0u8;
        for k in 0..3 {
            let u = e.eigenvectors.column(k);
            let l = e.eigenvalues[k];
            if l >= c.degeneracy_threshold {
                kept += (points * l / var) * u * u.transpose();
                cov += (var / (points * l)) * u * u.transpose();
            } else {
                unconstrained += 1;
            }
        }
        // Back to radians: scaled = D H D, so the information is D^-1 kept D^-1.
        let dinv = Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, 1.0, HEADING_SCALE_M));
        let information = dinv * kept * dinv;
        Some(Information {
            condition: if min > 0.0 { max / min } else { f64::INFINITY },
            min_eigenvalue: min.max(0.0),
            covariance: (unconstrained == 0).then(|| d * cov * d),
            information: 0.5 * (information + information.transpose()),
            unconstrained,
        })
    }
}

#[cfg(test)]
mod tests;
