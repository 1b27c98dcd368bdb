//! FastSLAM 1.0 and 2.0 on range-bearing landmarks with known data association (tag ids).
//!
//! Each particle is a pose and a map of 2x2 EKFs, one per landmark (Montemerlo et al. 2002/2003;
//! thesis Appendix A). Per correction, with the motion accumulated since the last one:
//!
//! - **1.0** draws each particle's pose from the motion model, updates every observed
//!   landmark's EKF from that pose, and weights the particle by the innovation likelihood
//!   `N(z; h(x, mu), H_m Sigma H_m^T + R)`.
//! - **2.0** first folds the observations of already-mapped landmarks into the pose: starting
//!   from the motion prediction `N(x_bar, P)`, each observation is an EKF update of the pose
//!   with noise `H_m Sigma H_m^T + R`; the pose is then **drawn** from that proposal, the landmarks
//!   are updated from the drawn pose, and the weight is the marginal likelihood
//!   `N(z; h(x_bar, mu), H_x P H_x^T + H_m Sigma H_m^T + R)` (sequentially per observation).
//!
//! Every valid observation in a frame is used (the thesis used only the first). A landmark not yet
//! mapped is placed by the inverse measurement model (mapping mode) or, on a known map, counted
//! and ignored. An observation whose Mahalanobis distance exceeds the gate for *every* particle
//! is rejected and counted: no pose hypothesis explains it (a moved tag, a misdetection). Weights
//! are log weights; systematic resampling runs when the effective sample size drops below the
//! configured fraction. Landmark maps are persistent tries shared between particles.
//!
//! **Lost and found**: when tags the particles have mapped are in view but every observation of
//! them is gated for `relocalize_after_gated_frames` frames running, no particle is near the
//! truth any more (a long blind stretch on biased odometry). A fraction of the particles is then
//! re-drawn from those observations, each from its own map (sensor resetting / Mixture MCL,
//! Lenser and Veloso 2000, Thrun et al. 2001), and counted in `relocalizations`.
//!
//! **The motion**: by default each frame's encoder increment fused with a scan match
//! ([`ScanOdometry`]), so a skidding braked wheel does not carry the particles off. A scan match
//! can be confident and wrong (a wall taken for its neighbour), so `encoder_fraction` of the
//! particles is moved by the encoders alone: a mixture motion model, from which the tags pick
//! whichever component was right.

mod landmark_map;

pub use landmark_map::{LandmarkEstimate, LandmarkMap};

use super::fused_motion::ScanOdometry;
use super::motion_model::{draw_factor, standard_normal3, symmetric_sqrt, Increment, MotionModel};
use super::particles::{normalize_log_weights, resample_below, weighted_pose_after};
use super::range_bearing;
use super::{
    CorrectionReport, Localizer, LocalizerCounts, Observations, OdometryDelta, PoseEstimate,
    WalkerLandmark,
};
use crate::config::{FastSlamConfig, TagMap};
use crate::geometry::Pose2;
use crate::landmarks::MeasurementNoise;
use crate::sensors::LandmarkObservation;
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FastSlamVersion {
    One,
    Two,
}

#[derive(Debug, Clone)]
struct Particle {
    pose: Pose2,
    map: LandmarkMap,
}

/// Accumulated motion is flushed into the particles after this much travel or turn even without
/// observations, so the linearised motion covariance stays a good description of the spread.
const FLUSH_TRAVEL_M: f64 = 1.0;
const FLUSH_TURN_RAD: f64 = 0.5;

/// Gauss-Newton iterations of FastSLAM 2.0's pose update per observation.
const ITERATIONS: usize = 3;
/// A Gauss-Newton step smaller than this (metres, radians) ends the proposal's iterations.
const SETTLED: f64 = 1e-6;

/// One frame's observations that survived validation, as measurement vectors.
#[derive(Debug, Clone, Copy)]
struct Measurement {
    id: u32,
    z: Vector2<f64>,
    r: Matrix2<f64>,
}

pub struct FastSlam {
    version: FastSlamVersion,
    config: FastSlamConfig,
    motion: MotionModel,
    noise: MeasurementNoise,
    /// Localization mode: the known map every particle starts from and keeps (never updated).
    known: Option<LandmarkMap>,
    particles: Vec<Particle>,
    log_w: Vec<f64>,
    pending: Increment,
    /// With the fused source: the encoders' own motion over the same frames, which moves the
    /// particles of the defensive share (`encoder_fraction`).
    pending_encoders: Increment,
    /// The motion source when it is the fused one (encoders + scan match); `None`: encoders.
    front: Option<ScanOdometry>,
    rng: ChaCha8Rng,
    counts: LocalizerCounts,
    t: f64,
    parents: Vec<usize>,
    /// Frames in a row in which mapped tags were seen and every observation of them gated.
    gated_frames: u32,
    /// Test-only cripple: FastSLAM 2.0 drawing its poses from the motion model alone.
    #[cfg(test)]
    motion_proposal: bool,
}

impl FastSlam {
    pub fn new(
        version: FastSlamVersion,
        config: FastSlamConfig,
        motion: MotionModel,
        noise: MeasurementNoise,
        known: Option<&TagMap>,
        seed: u64,
    ) -> Self {
        let known = known.map(|tags| {
            let mut m = LandmarkMap::default();
            for t in &tags.tag {
                m.insert(
                    t.id,
                    LandmarkEstimate {
                        mean: Vector2::new(t.position_m[0], t.position_m[1]),
                        covariance: t.covariance(),
                        observations: t.observations,
                    },
                );
            }
            m
        });
        let n = config.particles.max(1);
        let mut f = FastSlam {
            version,
            config,
            motion,
            noise,
            known,
            particles: Vec::with_capacity(n),
            log_w: Vec::with_capacity(n),
            pending: Increment::default(),
            pending_encoders: Increment::default(),
            front: None,
            // A stream of its own: other consumers of the run's seed do not shift it.
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0xFA57_51A3),
            counts: LocalizerCounts::default(),
            t: 0.0,
            parents: Vec::with_capacity(n),
            gated_frames: 0,
            #[cfg(test)]
            motion_proposal: false,
        };
        f.reset(Pose2::IDENTITY, 0.0);
        f
    }

    /// Predicts with the encoders fused with each frame's scan match instead of the encoders
    /// alone: at every frame the fused increment joins the pending motion.
    pub fn with_scan_odometry(mut self, front: ScanOdometry) -> Self {
        self.front = Some(front);
        self
    }

    /// The pending motion plus, with the fused source, the encoders since its last frame.
    fn motion_so_far(&self) -> std::borrow::Cow<'_, Increment> {
        match &self.front {
            Some(front) if !front.encoder().is_empty() => {
                let mut total = self.pending.clone();
                total.compose(front.encoder());
                std::borrow::Cow::Owned(total)
            }
            _ => std::borrow::Cow::Borrowed(&self.pending),
        }
    }

    /// The fused source's frame: its motion joins the pending motion; counted.
    fn scan_odometry_frame(&mut self, points: &[Vector2<f64>], t: f64) {
        let Some(front) = self.front.as_mut() else {
            return;
        };
        let encoders = front.encoder().clone();
        let frame = front.frame(points, t);
        self.pending_encoders.compose(&encoders);
        frame.count(&mut self.counts);
        if !frame.fused.increment.is_empty() {
            self.pending.compose(&frame.fused.increment);
        }
        if self.pending.travel_m > FLUSH_TRAVEL_M || self.pending.turn_rad > FLUSH_TURN_RAD {
            self.flush_motion();
        }
    }

    pub fn particle_count(&self) -> usize {
        self.particles.len()
    }

    /// Normalised log weights (for tests and diagnostics).
    pub fn log_weights(&self) -> &[f64] {
        &self.log_w
    }

    /// Each particle's pose and landmark map.
    pub fn particle(&self, i: usize) -> Option<(Pose2, &LandmarkMap)> {
        self.particles.get(i).map(|p| (p.pose, &p.map))
    }

    fn best(&self) -> usize {
        let mut best = 0;
        for (i, w) in self.log_w.iter().enumerate() {
            if *w > self.log_w[best] {
                best = i;
            }
        }
        best
    }

    /// Keeps the valid observations of a frame, counting the rest: non-finite or non-positive
    /// ranges, non-finite bearings, ids seen twice in the frame (ambiguous: all copies dropped),
    /// and (localization mode) ids not in the known map.
    fn validate(&mut self, landmarks: &[LandmarkObservation]) -> Vec<Measurement> {
        let mut out: Vec<Measurement> = Vec::with_capacity(landmarks.len());
        let mut ids: Vec<u32> = landmarks.iter().map(|l| l.id).collect();
        ids.sort_unstable();
        for l in landmarks {
            let copies = ids.iter().filter(|&&id| id == l.id).count();
            if copies > 1 {
                self.counts.duplicate_ids += 1;
                continue;
            }
            if !(l.range.is_finite() && l.range > 0.0 && l.bearing.is_finite()) {
                self.counts.bad_measurements += 1;
                continue;
            }
            if let Some(known) = &self.known {
                if known.get(l.id).is_none() {
                    self.counts.unknown_ids += 1;
                    continue;
                }
            }
            out.push(Measurement {
                id: l.id,
                z: Vector2::new(l.range, l.bearing),
                r: self.noise.covariance(l.range),
            });
        }
        out
    }

    /// Whether particle `i` is one of the defensive share moved by the encoders alone: with the
    /// fused source, `encoder_fraction` of the indices, evenly spread. A scan match locked onto
    /// the wrong wall is confident and wrong; were every particle drawn from it, no particle
    /// would be left near the truth for the tags to pick out (a mixture proposal, as Mixture MCL
    /// mixes in its sensor draws).
    fn moved_by_encoders(&self, i: usize) -> bool {
        if self.front.is_none() {
            return false;
        }
        let n = self.particles.len();
        let k = (self.config.encoder_fraction * n as f64).round() as usize;
        (i + 1) * k / n > i * k / n
    }

    /// The pending motion that moves particle `i`.
    fn increment_of(&self, i: usize) -> &Increment {
        if self.moved_by_encoders(i) {
            &self.pending_encoders
        } else {
            &self.pending
        }
    }

    fn clear_motion(&mut self) {
        self.pending = Increment::default();
        self.pending_encoders = Increment::default();
    }

    /// Moves every particle by one draw of its pending motion (no observation to inform it).
    fn flush_motion(&mut self) {
        if self.pending.is_empty() {
            return;
        }
        let fused = self.pending.sampler();
        let encoders = self.pending_encoders.sampler();
        for i in 0..self.particles.len() {
            let sampler = if self.moved_by_encoders(i) {
                &encoders
            } else {
                &fused
            };
            self.particles[i].pose = sampler.sample(&self.particles[i].pose, &mut self.rng);
        }
        self.clear_motion();
    }

    /// Splits `valid` into the observations some particle explains within the gate and the rest.
    fn gate(
        &self,
        valid: &[Measurement],
        with_motion: bool,
    ) -> (Vec<Measurement>, Vec<Measurement>) {
        valid
            .iter()
            .copied()
            .partition(|m| self.passes_gate(m, with_motion))
    }

    /// Whether some particle explains `m` within the gate, its landmark known to all particles.
    /// With `with_motion`, the pose uncertainty of the pending motion counts (FastSLAM 2.0).
    fn passes_gate(&self, m: &Measurement, with_motion: bool) -> bool {
        self.particles.iter().enumerate().any(|(i, p)| {
            let Some(lm) = p.map.get(m.id) else {
                return true;
            };
            let (pose, p_cov) = if with_motion {
                self.increment_of(i).predict(&p.pose)
            } else {
                (p.pose, Matrix3::zeros())
            };
            let Some((hx, hm)) = range_bearing::jacobians(&pose, &lm.mean) else {
                return false;
            };
            let s = hx * p_cov * hx.transpose() + hm * lm.covariance * hm.transpose() + m.r;
            let nu = range_bearing::innovation(&m.z, &range_bearing::predict(&pose, &lm.mean));
            mahalanobis_sq(&nu, &s).is_some_and(|d2| d2 <= self.config.gate_chi2)
        })
    }

    fn update_landmarks(&mut self, i: usize, measurements: &[Measurement]) -> f64 {
        let mapping = self.known.is_none();
        let mut log_like = 0.0;
        for m in measurements {
            let p = &mut self.particles[i];
            match p.map.get(m.id).copied() {
                None if mapping => {
                    let (mean, g) = range_bearing::inverse(&p.pose, &m.z);
                    let cov = symmetrize(g * m.r * g.transpose());
                    p.map.insert(
                        m.id,
                        LandmarkEstimate {
                            mean,
                            covariance: cov,
                            observations: 1,
                        },
                    );
                }
                None => {}
                Some(lm) => {
                    let Some((_, hm)) = range_bearing::jacobians(&p.pose, &lm.mean) else {
                        log_like = f64::NEG_INFINITY;
                        continue;
                    };
                    let s = hm * lm.covariance * hm.transpose() + m.r;
                    let nu =
                        range_bearing::innovation(&m.z, &range_bearing::predict(&p.pose, &lm.mean));
                    if self.version == FastSlamVersion::One {
                        log_like += gaussian_log_density(&nu, &s);
                    }
                    if mapping {
                        if let Some(s_inv) = s.try_inverse() {
                            let k = lm.covariance * hm.transpose() * s_inv;
                            let ikh = Matrix2::identity() - k * hm;
                            let cov =
                                ikh * lm.covariance * ikh.transpose() + k * m.r * k.transpose();
                            p.map.insert(
                                m.id,
                                LandmarkEstimate {
                                    mean: lm.mean + k * nu,
                                    covariance: symmetrize(cov),
                                    observations: lm.observations + 1,
                                },
                            );
                        }
                    }
                }
            }
        }
        log_like
    }

    /// FastSLAM 2.0's pose step for particle `i`: the proposal from the pending motion and the
    /// observations of mapped landmarks, the draw from it, and the log marginal likelihood.
    fn sample_proposal(&mut self, i: usize, measurements: &[Measurement]) -> f64 {
        let (mut mean, mut cov) = self.increment_of(i).predict(&self.particles[i].pose);
        let mut log_like = 0.0;
        for m in measurements {
            let Some(lm) = self.particles[i].map.get(m.id) else {
                continue;
            };
            let Some((hx, hm)) = range_bearing::jacobians(&mean, &lm.mean) else {
                log_like = f64::NEG_INFINITY;
                continue;
            };
            // The weight: the measurement's likelihood linearised at the prediction.
            let s_m = hm * lm.covariance * hm.transpose() + m.r;
            let l = hx * cov * hx.transpose() + s_m;
            let nu = range_bearing::innovation(&m.z, &range_bearing::predict(&mean, &lm.mean));
            log_like += gaussian_log_density(&nu, &l);
            #[cfg(test)]
            if self.motion_proposal {
                continue;
            }
            // The pose update, iterated (Gauss-Newton) while it moves: after a long stretch
            // without tags the motion spread is wide (a braked wheel may have skidded), and one
            // linearisation at the prediction puts the mean off the measurement's circle. The
            // first linearisation is the weight's.
            let prior = mean;
            let mut x = prior;
            let mut gain = None;
            let mut at_prior = Some((hx, s_m, l, nu));
            for _ in 0..ITERATIONS {
                let (hx, s_m, l, nu) = match at_prior.take() {
                    Some(first) => first,
                    None => {
                        let Some((hx, hm)) = range_bearing::jacobians(&x, &lm.mean) else {
                            break;
                        };
                        let s_m = hm * lm.covariance * hm.transpose() + m.r;
                        let l = hx * cov * hx.transpose() + s_m;
                        let nu =
                            range_bearing::innovation(&m.z, &range_bearing::predict(&x, &lm.mean));
                        (hx, s_m, l, nu)
                    }
                };
                let Some(l_inv) = l.try_inverse() else {
                    break;
                };
                let k = cov * hx.transpose() * l_inv;
                let offset = Vector3::new(
                    prior.x - x.x,
                    prior.y - x.y,
                    crate::geometry::angle_diff(prior.heading, x.heading),
                );
                let dx = k * (nu - hx * offset);
                let next = Pose2::new(prior.x + dx.x, prior.y + dx.y, prior.heading + dx.z);
                let moved = (next.x - x.x)
                    .abs()
                    .max((next.y - x.y).abs())
                    .max((next.heading - x.heading).abs());
                x = next;
                gain = Some((k, hx, s_m));
                if moved < SETTLED {
                    break;
                }
            }
            let Some((k, hx, s_m)) = gain else {
                continue;
            };
            mean = x;
            let ikh = Matrix3::identity() - k * hx;
            cov = symmetrize3(ikh * cov * ikh.transpose() + k * s_m * k.transpose());
        }
        // Draw the pose from the proposal: this is what makes it FastSLAM 2.0.
        let e = draw_factor(&cov) * standard_normal3(&mut self.rng);
        self.particles[i].pose = Pose2::new(mean.x + e.x, mean.y + e.y, mean.heading + e.z);
        log_like
    }

    /// Lost: re-draws `relocalize_fraction` of the particles (evenly spread over the indices)
    /// from the gated observations of tags in each particle's own map (sensor resetting,
    /// Mixture MCL: Lenser and Veloso 2000, Thrun et al. 2001). The weights start over uniform;
    /// this frame's update then weighs old and new particles alike.
    fn relocalize(&mut self, gated: &[Measurement]) {
        self.flush_motion();
        let n = self.particles.len();
        let k = ((self.config.relocalize_fraction * n as f64).round() as usize).min(n);
        if k == 0 {
            return;
        }
        for j in 0..k {
            let i = j * n / k;
            if let Some(pose) = self.pose_from_observations(i, gated) {
                self.particles[i].pose = pose;
            }
        }
        self.log_w.fill(-(n as f64).ln());
        self.counts.relocalizations += 1;
    }

    /// A pose drawn for particle `i` from its observations of landmarks in its own map: the
    /// pose that best explains them (Gauss-Newton from a pose placed by the nearest tag, its
    /// heading from a pair of tags), drawn with that fit's covariance. With a single tag the pose
    /// lies on a circle about it: the heading is then held near the particle's own by a prior of
    /// `relocalize_heading_sigma_rad`.
    fn pose_from_observations(&mut self, i: usize, gated: &[Measurement]) -> Option<Pose2> {
        let map = &self.particles[i].map;
        let mapped: Vec<(Measurement, LandmarkEstimate)> = gated
            .iter()
            .filter_map(|m| map.get(m.id).map(|lm| (*m, *lm)))
            .collect();
        let prior = self.particles[i].pose.heading;
        let point = |m: &Measurement| m.z.x * Vector2::new(m.z.y.cos(), m.z.y.sin());
        let a = (0..mapped.len()).min_by(|&i, &j| mapped[i].0.z.x.total_cmp(&mapped[j].0.z.x))?;
        let (pa, ma) = (point(&mapped[a].0), mapped[a].1.mean);
        let far = (0..mapped.len()).filter(|&j| j != a).max_by(|&i, &j| {
            let d = |k: usize| (point(&mapped[k].0) - pa).norm();
            d(i).total_cmp(&d(j))
        });
        let theta = match far {
            Some(b) => {
                let (dw, dv) = (mapped[b].1.mean - ma, point(&mapped[b].0) - pa);
                dw.y.atan2(dw.x) - dv.y.atan2(dv.x)
            }
            None => prior,
        };
        let (s, c) = theta.sin_cos();
        let p = ma - Vector2::new(c * pa.x - s * pa.y, s * pa.x + c * pa.y);
        let mut x = Pose2::new(p.x, p.y, theta);
        let heading_info = if mapped.len() == 1 {
            self.config.relocalize_heading_sigma_rad.max(1e-6).powi(-2)
        } else {
            0.0
        };
        let mut info = Matrix3::zeros();
        for _ in 0..10 {
            info = Matrix3::zeros();
            let mut g = Vector3::zeros();
            for (m, lm) in &mapped {
                let (hx, hm) = range_bearing::jacobians(&x, &lm.mean)?;
                let s_inv = (hm * lm.covariance * hm.transpose() + m.r).try_inverse()?;
                let nu = range_bearing::innovation(&m.z, &range_bearing::predict(&x, &lm.mean));
                info += hx.transpose() * s_inv * hx;
                g += hx.transpose() * s_inv * nu;
            }
            info[(2, 2)] += heading_info;
            g.z += heading_info * crate::geometry::angle_diff(prior, x.heading);
            let dx = info.try_inverse()? * g;
            x = Pose2::new(x.x + dx.x, x.y + dx.y, x.heading + dx.z);
            if dx.norm() < 1e-9 {
                break;
            }
        }
        let e = symmetric_sqrt(&info.try_inverse()?) * standard_normal3(&mut self.rng);
        let pose = Pose2::new(
            x.x + e.x,
            x.y + e.y,
            crate::geometry::wrap_angle(x.heading + e.z),
        );
        pose.is_finite().then_some(pose)
    }

    fn resample_if_needed(&mut self) {
        // Pointer copies: a particle's landmark map is shared with its siblings.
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

impl Localizer for FastSlam {
    fn name(&self) -> &'static str {
        match self.version {
            FastSlamVersion::One => "fastslam1",
            FastSlamVersion::Two => "fastslam2",
        }
    }

    fn reset(&mut self, pose: Pose2, t: f64) {
        let n = self.config.particles.max(1);
        let map = self.known.clone().unwrap_or_default();
        self.particles = vec![Particle { pose, map }; n];
        self.log_w = vec![-(n as f64).ln(); n];
        self.clear_motion();
        if let Some(front) = self.front.as_mut() {
            front.reset();
        }
        self.t = t;
        self.gated_frames = 0;
    }

    fn predict(&mut self, odometry: &OdometryDelta) {
        if odometry.t.is_finite() {
            self.t = self.t.max(odometry.t);
        }
        if let Some(front) = self.front.as_mut() {
            // Held until the frame, when the scan match joins it.
            front.add(odometry);
            return;
        }
        self.pending.add(odometry, &self.motion);
        if self.pending.travel_m > FLUSH_TRAVEL_M || self.pending.turn_rad > FLUSH_TURN_RAD {
            self.flush_motion();
        }
    }

    fn correct(&mut self, observations: &Observations<'_>) -> CorrectionReport {
        self.scan_odometry_frame(observations.obstacle_points, observations.t);
        let valid = self.validate(observations.landmarks);
        let mut report = CorrectionReport {
            used: 0,
            rejected: (observations.landmarks.len() - valid.len()) as u32,
        };
        if valid.is_empty() {
            return report;
        }
        // 1.0 gates and weights at the drawn poses, 2.0 at the predicted ones with their spread.
        let with_motion = self.version == FastSlamVersion::Two;
        if !with_motion {
            self.flush_motion();
        }
        let (mut used, mut gated) = self.gate(&valid, with_motion);
        // Lost: tags it has mapped in view, and none of them explained, frame after frame.
        let mapped = |ms: &[Measurement], f: &Self| {
            ms.iter()
                .filter(|m| f.particles[0].map.get(m.id).is_some())
                .count()
        };
        let (mapped_used, mapped_gated) = (mapped(&used, self), mapped(&gated, self));
        if mapped_gated > 0 && mapped_used == 0 {
            self.gated_frames += 1;
        } else if mapped_used > 0 {
            self.gated_frames = 0;
        }
        let after = self.config.relocalize_after_gated_frames;
        if after > 0 && self.gated_frames >= after {
            self.gated_frames = 0;
            self.relocalize(&gated);
            (used, gated) = self.gate(&valid, with_motion);
        }
        self.counts.gated += gated.len() as u64;
        report.rejected += gated.len() as u32;
        if used.is_empty() {
            return report;
        }
        let new = used
            .iter()
            .filter(|m| self.particles[0].map.get(m.id).is_none())
            .count() as u64;
        match self.version {
            FastSlamVersion::One => {
                for i in 0..self.particles.len() {
                    self.log_w[i] += self.update_landmarks(i, &used);
                }
            }
            FastSlamVersion::Two => {
                for i in 0..self.particles.len() {
                    let like = self.sample_proposal(i, &used);
                    self.update_landmarks(i, &used);
                    self.log_w[i] += like;
                }
                self.clear_motion();
            }
        }
        if self.known.is_none() {
            self.counts.new_landmarks += new;
        }
        if !normalize_log_weights(&mut self.log_w) {
            // Every particle ruled out (a likelihood went NaN or to zero everywhere): the weights
            // are left uniform, the particles where they are; counted.
            self.counts.recoveries += 1;
        }
        self.resample_if_needed();
        self.counts.updates += 1;
        self.counts.observations_used += used.len() as u64;
        if observations.t.is_finite() {
            self.t = self.t.max(observations.t);
        }
        report.used = used.len() as u32;
        report
    }

    /// The weighted mean and covariance of the particles moved by the motion not yet drawn. Each
    /// particle is moved by the motion's mean, so the particles' heading spread swings the
    /// motion's translation (after a blind stretch it is most of the lateral uncertainty); the
    /// motion's own noise is added, rotated into the world at the mean's starting heading.
    fn estimate(&self) -> PoseEstimate {
        let (pose, covariance) = weighted_pose_after(
            self.particles.iter().map(|p| p.pose),
            &self.log_w,
            &self.motion_so_far(),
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

    fn landmarks(&self) -> Vec<(u32, LandmarkEstimate)> {
        self.particles[self.best()].map.iter()
    }

    fn keeps_landmarks(&self) -> bool {
        true
    }

    /// Each landmark of the best particle's map relative to each particle that holds it (moved
    /// by the motion not yet drawn), as a weighted mixture: map and pose drift together in a
    /// particle, so this spread is what the walker sees, not the pose's and the map's added.
    fn landmarks_from_walker(&self) -> Vec<WalkerLandmark> {
        let pending = self.motion_so_far();
        let weights: Vec<f64> = self.log_w.iter().map(|l| l.exp()).collect();
        let mut seen: Vec<(f64, Vector2<f64>, Matrix2<f64>)> = Vec::new();
        self.particles[self.best()]
            .map
            .iter()
            .into_iter()
            .filter_map(|(id, _)| {
                seen.clear();
                for (p, &w) in self.particles.iter().zip(&weights) {
                    let Some(l) = p.map.get(id) else { continue };
                    let (before, cov) = p.pose.inverse_transform_point_with_covariance(
                        l.mean,
                        &Matrix3::zeros(),
                        &l.covariance,
                    );
                    let (r, c) = pending.relative.inverse_transform_point_with_covariance(
                        before,
                        &pending.covariance,
                        &cov,
                    );
                    seen.push((w, r, c));
                }
                let total: f64 = seen.iter().map(|s| s.0).sum();
                // Also a NaN total.
                if total.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
                    return None;
                }
                let mean = seen.iter().map(|(w, r, _)| r * *w).sum::<Vector2<f64>>() / total;
                let covariance = seen
                    .iter()
                    .map(|(w, r, c)| (c + (r - mean) * (r - mean).transpose()) * *w)
                    .sum::<Matrix2<f64>>()
                    / total;
                Some(WalkerLandmark {
                    id,
                    mean,
                    covariance,
                })
            })
            .collect()
    }
}

fn symmetrize(m: Matrix2<f64>) -> Matrix2<f64> {
    0.5 * (m + m.transpose())
}

fn symmetrize3(m: Matrix3<f64>) -> Matrix3<f64> {
    0.5 * (m + m.transpose())
}

/// `nu^T S^-1 nu`, `None` when `S` is singular or the result is not finite.
fn mahalanobis_sq(nu: &Vector2<f64>, s: &Matrix2<f64>) -> Option<f64> {
    let d2 = (nu.transpose() * s.try_inverse()? * nu)[(0, 0)];
    d2.is_finite().then_some(d2)
}

/// `log N(nu; 0, S)`; minus infinity when `S` is singular.
fn gaussian_log_density(nu: &Vector2<f64>, s: &Matrix2<f64>) -> f64 {
    let det = s.determinant();
    match mahalanobis_sq(nu, s) {
        Some(d2) if det > 0.0 => -0.5 * d2 - 0.5 * (4.0 * PI * PI * det).ln(),
        _ => f64::NEG_INFINITY,
    }
}

#[cfg(test)]
mod scenario_tests;
#[cfg(test)]
mod tests;
