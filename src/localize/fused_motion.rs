//! The walker's motion between two frames from both sources: the encoders' increment and the
//! scan match's.
//!
//! With a brake on, a wheel may skid (`brake_slip_var_per_m`: at full duty 0.4 m^2 per metre
//! walked, so a 0.1 m step gives that wheel a 0.2 m standard deviation). A walker on two rear
//! wheels skids along a wheel, never sideways (the simulator's and the thesis's model: only
//! longitudinal slip), so the true motion is the encoders' arc with each wheel's travel
//! corrected: two numbers, not three. The match estimates that correction under the wheels'
//! prior (the braked wheel's wide, the free one's tight), by least squares in wheel space; what
//! no correction explains (a sideways step, a turn neither wheel's slip can make) is the match's
//! own error. Beyond a chi-square gate on it the direction of the match carrying most of the
//! disagreement is dropped, and if the rest still disagrees the match is refused. Fusing in pose
//! space instead let every match error in, in all three directions: over the 20 walks of Sweep B
//! (180 s, open-loop braking) scan matching beat dead reckoning on 11 in pose space and on 16 in
//! wheel space, and FastSLAM 2.0's median ATE fell from 0.17 to 0.09 of dead reckoning's
//! (docs/LOCALIZATION.md).
//!
//! With no brake on, an unbraked wheel on the walker's floors barely slips (0.14 % in travel,
//! measured by `calibrate motion-noise`), while a scan match can lock onto the wrong wall in a
//! brisk turn: a match beyond the gate is refused and the encoders' increment kept. And where they
//! agree with no brake on, the encoders' increment is kept as well (`fuse_unbraked = false`, the
//! default): their error there is mostly the counts' quantisation, which cancels from one frame to
//! the next, so fusing it as white noise would let every match error in and let them accumulate.

use super::motion_model::{Increment, MotionModel};
use super::scan_match::{FallbackReason, MatchQuality, MatchStatus, ScanIncrement, ScanMatcher};
use super::{LocalizerCounts, OdometryDelta};
use crate::config::{FusionConfig, ScanMatchingConfig};
use crate::geometry::{angle_diff, Pose2};
use nalgebra::{Matrix2, Matrix3, Matrix3x2, Vector2, Vector3};

/// Where a fused increment came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotionSource {
    /// No usable scan match: the encoders' increment unchanged.
    Encoders,
    /// Both: on a braked interval the wheels' travel corrected by the match; with no brake on
    /// (`fuse_unbraked` only) information-weighted.
    Fused,
    /// They disagreed beyond the gate (on a braked interval: the match asks for a motion no
    /// wheel slip explains): the encoders' increment unchanged.
    ScanRefused,
    /// They agreed with no brake on: the encoders' increment unchanged (the match only checked
    /// it), unless `fuse_unbraked` is set.
    EncodersUnbraked,
}

/// One frame's fused motion.
#[derive(Debug, Clone, PartialEq)]
pub struct Fused {
    /// The motion (relative pose + covariance), usable wherever an encoder [`Increment`] is.
    pub increment: Increment,
    pub source: MotionSource,
    /// The disagreement's chi-square (3 degrees of freedom unbraked, 1 on a braked interval;
    /// fewer on a partial match).
    pub chi2: f64,
}

/// Accumulates encoder increments between frames and fuses them with the frame's scan match.
#[derive(Debug, Clone)]
pub struct FusedMotion {
    model: MotionModel,
    config: FusionConfig,
    encoder: Increment,
}

impl FusedMotion {
    pub fn new(model: MotionModel, config: FusionConfig) -> Self {
        FusedMotion {
            model,
            config,
            encoder: Increment::default(),
        }
    }

    /// Adds one encoder increment (non-finite travel is ignored, as by [`Increment::add`]).
    pub fn add(&mut self, d: &OdometryDelta) {
        self.encoder.add(d, &self.model);
    }

    /// The encoders' motion since the last [`FusedMotion::take`].
    pub fn encoder(&self) -> &Increment {
        &self.encoder
    }

    /// Drops the accumulated encoder motion.
    pub fn clear(&mut self) {
        self.encoder = Increment::default();
    }

    /// The motion since the last call, fused with `scan` (if any), and starts over.
    pub fn take(&mut self, scan: Option<&ScanIncrement>) -> Fused {
        let out = fuse(&self.encoder, scan, &self.config, self.model.track_m);
        self.encoder = Increment::default();
        out
    }
}

fn vector(p: &Pose2) -> Vector3<f64> {
    Vector3::new(p.x, p.y, p.heading)
}

/// Fuses an encoder increment with a scan increment from the same start pose: on a braked
/// interval in wheel space ([`fuse_braked`]); otherwise the encoders' increment, checked by the
/// match (and fused with it by information only with `fuse_unbraked`).
pub fn fuse(
    encoder: &Increment,
    scan: Option<&ScanIncrement>,
    config: &FusionConfig,
    track_m: f64,
) -> Fused {
    let alone = Fused {
        increment: encoder.clone(),
        source: MotionSource::Encoders,
        chi2: 0.0,
    };
    let Some(scan) = scan else {
        return alone;
    };
    let i_s = scan.information;
    if !scan.relative.is_finite() || !i_s.iter().all(|v| v.is_finite()) {
        return alone;
    }
    if encoder.braked_m > 0.0 {
        return fuse_braked(encoder, scan, config, track_m).unwrap_or(alone);
    }
    let floor = Matrix3::from_diagonal(&Vector3::new(
        config.min_encoder_sigma_m.powi(2),
        config.min_encoder_sigma_m.powi(2),
        config.min_encoder_sigma_rad.powi(2),
    ));
    let Some(i_e) = (encoder.covariance + floor).try_inverse() else {
        return alone;
    };
    let (xe, xs) = (vector(&encoder.relative), vector(&scan.relative));
    let d = Vector3::new(xs.x - xe.x, xs.y - xe.y, angle_diff(xs.z, xe.z));
    // Chi-square of the difference: d^T (P_e + P_s)^-1 d, in information form so that a
    // partial match (singular I_s) counts only its constrained directions.
    let Some(p) = (i_s + i_e).try_inverse() else {
        return alone;
    };
    let chi2 = (d.transpose() * i_s * p * i_e * d)[0];
    if !chi2.is_finite() {
        return alone;
    }
    if chi2 > config.gate_chi2 || !config.fuse_unbraked {
        let source = if chi2 > config.gate_chi2 {
            MotionSource::ScanRefused
        } else {
            MotionSource::EncodersUnbraked
        };
        return Fused {
            source,
            chi2,
            ..alone
        };
    }
    let x = xe + p * i_s * d;
    if !x.iter().all(|v| v.is_finite()) {
        return alone;
    }
    let mut increment = encoder.clone();
    increment.relative = Pose2::new(x.x, x.y, x.z);
    increment.covariance = 0.5 * (p + p.transpose());
    increment.steps = increment.steps.max(1);
    Fused {
        increment,
        source: MotionSource::Fused,
        chi2,
    }
}

/// A braked interval's motion from both sources in the only directions a walker on two rear
/// wheels can move: the sim and the real walker skid along each wheel, never sideways, so the
/// true motion is the encoders' arc with each wheel's travel corrected (`delta`, 2-D). The scan
/// match estimates that correction under the wheels' prior (the braked wheel's slip wide, the
/// free wheel's tight); whatever of the match no correction explains (sideways motion, a turn the
/// wheels cannot make) is the match's own error. Beyond the gate the match's worst direction is
/// dropped; if what is left still asks for more than the wheels allow, the match is refused.
fn fuse_braked(
    encoder: &Increment,
    scan: &ScanIncrement,
    config: &FusionConfig,
    track_m: f64,
) -> Option<Fused> {
    let b = track_m;
    if !(b > 0.0 && b.is_finite()) {
        return None;
    }
    let floor = Matrix2::identity() * config.min_encoder_sigma_m.powi(2);
    let w_inv = (encoder.wheel_covariance + floor).try_inverse()?;
    // d(end pose)/d(extra travel of each wheel), the extra spread along the arc: translation
    // along the mid heading, and the heading change swinging the second half's travel.
    let e = encoder.relative;
    let ds = 0.5 * (encoder.wheels_m.x + encoder.wheels_m.y);
    let (sm, cm) = (0.5 * e.heading).sin_cos();
    let swing = Vector2::new(-sm, cm) * (0.5 * ds / b);
    let along = Vector2::new(cm, sm) * 0.5;
    let col_l = along - swing;
    let col_r = along + swing;
    let j = Matrix3x2::new(col_l.x, col_r.x, col_l.y, col_r.y, -1.0 / b, 1.0 / b);
    let (xe, xs) = (vector(&e), vector(&scan.relative));
    let d = Vector3::new(xs.x - xe.x, xs.y - xe.y, angle_diff(xs.z, xe.z));
    let mut i_s = scan.information;
    let fit = |i_s: &Matrix3<f64>| -> Option<(Matrix2<f64>, Vector2<f64>, f64)> {
        let a_inv = (j.transpose() * i_s * j + w_inv).try_inverse()?;
        let delta = a_inv * j.transpose() * i_s * d;
        let r = d - j * delta;
        let chi2 = (r.transpose() * i_s * r)[0] + (delta.transpose() * w_inv * delta)[0];
        (chi2.is_finite() && delta.iter().all(|v| v.is_finite())).then_some((a_inv, delta, chi2))
    };
    let (mut a_inv, mut delta, mut chi2) = fit(&i_s)?;
    // One direction of the match far off what the wheels allow (a frame sliding along a wall,
    // most often) does not make the others wrong: drop the direction that carries most of the
    // disagreement and fit again. Refusing the whole match would hand the frame's skid, all of
    // it, to the encoders.
    if chi2 > config.gate_chi2 {
        let r = d - j * delta;
        let e = i_s.symmetric_eigen();
        let worst = (0..3)
            .max_by(|&a, &b| {
                let c = |k: usize| e.eigenvalues[k] * e.eigenvectors.column(k).dot(&r).powi(2);
                c(a).total_cmp(&c(b))
            })
            .unwrap_or(0);
        let u = e.eigenvectors.column(worst).into_owned();
        i_s -= e.eigenvalues[worst] * u * u.transpose();
        (a_inv, delta, chi2) = fit(&i_s)?;
    }
    if chi2 > config.gate_chi2 {
        return Some(Fused {
            increment: encoder.clone(),
            source: MotionSource::ScanRefused,
            chi2,
        });
    }
    let x = xe + j * delta;
    let mut increment = encoder.clone();
    increment.relative = Pose2::new(x.x, x.y, x.z);
    let p = j * a_inv * j.transpose();
    increment.covariance = 0.5 * (p + p.transpose());
    increment.wheels_m += delta;
    increment.wheel_covariance = 0.5 * (a_inv + a_inv.transpose());
    increment.steps = increment.steps.max(1);
    Some(Fused {
        increment,
        source: MotionSource::Fused,
        chi2,
    })
}

/// The filters' motion source: the encoders fused with each frame's scan match, the matcher's
/// local map kept in an odometry frame of its own (the filters' corrections never move it, so a
/// landmark update cannot tear the local map). Yields one fused [`Increment`] per frame.
#[derive(Debug, Clone)]
pub struct ScanOdometry {
    matcher: ScanMatcher,
    motion: FusedMotion,
    /// Where the fused increments have taken the walker in the odometry frame.
    pose: Pose2,
    /// The last encoder increment, to carry the prediction from the last reading to the frame's
    /// instant.
    last_step: Option<OdometryDelta>,
    track_m: f64,
}

/// Frames further than this from the last encoder reading are not extrapolated to (s).
const MAX_EXTRAPOLATION_S: f64 = 0.1;

/// What one frame's scan odometry did, for the filter's counters.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanOdometryFrame {
    pub fused: Fused,
    pub status: MatchStatus,
    pub quality: MatchQuality,
    pub non_finite: usize,
}

impl ScanOdometryFrame {
    /// Adds the frame to `counts` (non-finite points, degenerate matches, fallbacks other than
    /// the first frame's empty map, disagreements with the encoders); returns whether the match
    /// was used, in full or in part.
    pub fn count(&self, counts: &mut LocalizerCounts) -> bool {
        counts.non_finite_points += self.non_finite as u64;
        if self.fused.source == MotionSource::ScanRefused {
            counts.disagreements += 1;
        }
        match self.status {
            MatchStatus::Matched => true,
            MatchStatus::Partial { .. } => {
                counts.degenerate += 1;
                true
            }
            MatchStatus::Fallback(FallbackReason::EmptyMap) => false,
            MatchStatus::Fallback(_) => {
                counts.fallbacks += 1;
                false
            }
        }
    }
}

impl ScanOdometry {
    pub fn new(scan: ScanMatchingConfig, fusion: FusionConfig, model: MotionModel) -> Self {
        ScanOdometry {
            matcher: ScanMatcher::new(scan),
            track_m: model.track_m,
            motion: FusedMotion::new(model, fusion),
            pose: Pose2::IDENTITY,
            last_step: None,
        }
    }

    /// Forgets the map and the motion since the last frame.
    pub fn reset(&mut self) {
        self.matcher.reset();
        self.motion.clear();
        self.pose = Pose2::IDENTITY;
        self.last_step = None;
    }

    /// Adds one encoder increment.
    pub fn add(&mut self, d: &OdometryDelta) {
        self.motion.add(d);
        if d.left_m.is_finite() && d.right_m.is_finite() && d.t.is_finite() {
            self.last_step = Some(*d);
        }
    }

    /// The encoders' motion since the last frame.
    pub fn encoder(&self) -> &Increment {
        self.motion.encoder()
    }

    /// The local map the frames are registered against (odometry frame).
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
        let p = super::integrate_arc(&Pose2::IDENTITY, d.left_m * s, d.right_m * s, self.track_m);
        if p.is_finite() {
            p
        } else {
            Pose2::IDENTITY
        }
    }

    /// Registers a frame's obstacle points (walker frame, taken at `t`), fuses the match with the
    /// encoders' motion since the last frame, maps the frame, and returns that motion. The points
    /// are registered and mapped at the frame's instant; the motion returned ends at the last
    /// encoder reading (the rest of the way comes with the next readings).
    pub fn frame(&mut self, points: &[nalgebra::Vector2<f64>], t: f64) -> ScanOdometryFrame {
        let lead = self.extrapolation(t);
        let predicted = self.pose * self.motion.encoder().relative * lead;
        let mut report = self.matcher.register(points, &predicted);
        report.pose = report.pose * lead.inverse();
        let scan = report.increment_from(&self.pose);
        let fused = self.motion.take(scan.as_ref());
        let next = self.pose * fused.increment.relative;
        if next.is_finite() {
            self.pose = next;
        }
        self.matcher.commit(&(self.pose * lead));
        ScanOdometryFrame {
            fused,
            status: report.status,
            quality: report.quality,
            non_finite: report.non_finite,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::MotionNoiseConfig;

    fn model() -> MotionModel {
        MotionModel::new(MotionNoiseConfig::default(), 0.64)
    }

    fn walk(brake_left: f64) -> Increment {
        // 0.1 m straight in ten encoder steps.
        let m = model();
        let mut inc = Increment::default();
        for k in 0..10 {
            inc.add(
                &OdometryDelta {
                    t: 0.01 * k as f64,
                    dt: 0.01,
                    left_m: 0.01,
                    right_m: 0.01,
                    brake_left,
                    brake_right: 0.0,
                },
                &m,
            );
        }
        inc
    }

    fn scan(x: f64, y: f64, h: f64, sigma_m: f64, sigma_rad: f64) -> ScanIncrement {
        ScanIncrement {
            relative: Pose2::new(x, y, h),
            information: Matrix3::from_diagonal(&Vector3::new(
                sigma_m.powi(-2),
                sigma_m.powi(-2),
                sigma_rad.powi(-2),
            )),
        }
    }

    #[test]
    fn without_a_scan_the_encoders_pass_unchanged() {
        let enc = walk(0.0);
        let f = fuse(&enc, None, &FusionConfig::default(), 0.64);
        assert_eq!(f.increment, enc);
        assert_eq!(f.source, MotionSource::Encoders);
    }

    #[test]
    fn agreeing_sources_average_by_information() {
        // Equal information in x: the fused x is the midpoint, its variance halved.
        let enc = walk(0.0);
        let cfg = FusionConfig {
            min_encoder_sigma_m: 1e-9,
            min_encoder_sigma_rad: 1e-9,
            fuse_unbraked: true,
            ..Default::default()
        };
        let var_x = enc.covariance[(0, 0)];
        let s = scan(0.1 + var_x.sqrt(), 0.0, 0.0, var_x.sqrt(), 1.0);
        let f = fuse(&enc, Some(&s), &cfg, 0.64);
        assert_eq!(f.source, MotionSource::Fused);
        assert!((f.increment.relative.x - (0.1 + 0.5 * var_x.sqrt())).abs() < 1e-6);
        assert!((f.increment.covariance[(0, 0)] - 0.5 * var_x).abs() < 0.01 * var_x);
        // Information only adds: no variance grows.
        for i in 0..3 {
            assert!(f.increment.covariance[(i, i)] <= enc.covariance[(i, i)] + 1e-15);
        }
    }

    #[test]
    fn agreeing_sources_with_no_brake_on_keep_the_encoders_unless_told_to_fuse() {
        let enc = walk(0.0);
        let var_x = enc.covariance[(0, 0)];
        let s = scan(0.1 + var_x.sqrt(), 0.0, 0.0, var_x.sqrt(), 1.0);
        let cfg = FusionConfig {
            min_encoder_sigma_m: 1e-9,
            min_encoder_sigma_rad: 1e-9,
            ..Default::default()
        };
        let f = fuse(&enc, Some(&s), &cfg, 0.64);
        assert_eq!(f.source, MotionSource::EncodersUnbraked);
        assert_eq!(f.increment, enc);
        // The check is still made: a one-sigma difference in x of two equal sources.
        assert!((f.chi2 - 0.5).abs() < 0.01, "chi2 {}", f.chi2);
        // A braked walk with the same disagreement is fused.
        let braked = walk(0.1);
        let f = fuse(&braked, Some(&s), &cfg, 0.64);
        assert_eq!(f.source, MotionSource::Fused);
        assert_ne!(f.increment.relative, braked.relative);
    }

    /// Where a walker goes whose wheels travel (left, right) on one arc of the test track.
    fn arc(left: f64, right: f64) -> Pose2 {
        crate::localize::integrate_arc(&Pose2::IDENTITY, left, right, 0.64)
    }

    #[test]
    fn a_braked_wheels_skid_is_measured_by_the_match_in_wheel_space() {
        // The left wheel, braked at full duty, counted 0.1 m but went 0.132 m: the walker turned
        // 0.05 rad to the right while its encoders say straight on. A 1 cm, 1 mrad match of that
        // arc is taken nearly as is, and the correction lands on the left wheel.
        let enc = walk(1.0);
        let truth = arc(0.132, 0.1);
        let s = scan(truth.x, truth.y, truth.heading, 0.01, 0.001);
        let f = fuse(&enc, Some(&s), &FusionConfig::default(), 0.64);
        assert_eq!(f.source, MotionSource::Fused, "chi2 {}", f.chi2);
        let r = f.increment.relative;
        assert!(
            (r.heading - truth.heading).abs() < 0.001,
            "{r:?} vs {truth:?}"
        );
        assert!(
            (r.x - truth.x).abs() < 0.002 && (r.y - truth.y).abs() < 0.002,
            "{r:?} vs {truth:?}"
        );
        let w = f.increment.wheels_m;
        assert!(
            (w.x - 0.132).abs() < 0.002 && (w.y - 0.1).abs() < 1e-3,
            "{w}"
        );
        // The fused motion is no more uncertain than the match in heading, and far surer than
        // the encoders alone.
        assert!(f.increment.covariance[(2, 2)] < 0.001f64.powi(2));
        assert!(f.increment.covariance[(2, 2)] < 0.01 * enc.covariance[(2, 2)]);
    }

    #[test]
    fn a_braked_match_no_wheel_slip_explains_is_cut_down_or_refused() {
        // A match 4 cm to the side of the encoders' straight line, no turn: the walker cannot
        // step sideways, whatever its braked wheel did. That direction is dropped; the rest
        // agrees with the encoders, and the motion stays theirs.
        let enc = walk(0.1);
        assert!(enc.braked_m > 0.09);
        let s = scan(0.1, 0.04, 0.0, 0.002, 0.002);
        let f = fuse(&enc, Some(&s), &FusionConfig::default(), 0.64);
        assert_eq!(f.source, MotionSource::Fused);
        let r = f.increment.relative;
        assert!(r.y.abs() < 1e-3 && r.heading.abs() < 2e-3, "{r:?}");
        // Sideways and 3 cm short of the free wheel's count as well: no single direction explains
        // it, and the free wheel's count is sure. Refused.
        let s = scan(0.07, 0.04, 0.0, 0.002, 0.002);
        let f = fuse(&enc, Some(&s), &FusionConfig::default(), 0.64);
        assert_eq!(f.source, MotionSource::ScanRefused);
        assert!(f.chi2 > FusionConfig::default().gate_chi2);
        assert_eq!(f.increment, enc);
        // A skid of the braked wheel the same match size would be taken: a 0.06 rad turn to the
        // right from the left wheel going 0.038 m further.
        let truth = arc(0.138, 0.1);
        let s = scan(truth.x, truth.y, truth.heading, 0.002, 0.002);
        let f = fuse(&enc, Some(&s), &FusionConfig::default(), 0.64);
        assert_eq!(f.source, MotionSource::Fused, "chi2 {}", f.chi2);
        assert!((f.increment.relative.heading - truth.heading).abs() < 0.003);
        // No brake on: a turn of the same size is the match's fault (a wrong wall in a turn).
        let enc = walk(0.0);
        assert_eq!(enc.braked_m, 0.0);
        let f = fuse(&enc, Some(&s), &FusionConfig::default(), 0.64);
        assert_eq!(f.source, MotionSource::ScanRefused);
        assert!(f.chi2 > FusionConfig::default().gate_chi2);
        assert_eq!(f.increment, enc);
    }

    #[test]
    fn a_partial_match_on_a_braked_interval_still_fixes_the_skid() {
        // The scan constrains y and heading only (a wall along x): its heading fixes the braked
        // left wheel's travel, and x follows from that wheel's arc, not from the scan's 0.5 m.
        let enc = walk(1.0);
        let truth = arc(0.13, 0.1);
        let mut s = scan(0.5, truth.y, truth.heading, 0.002, 0.001);
        s.information[(0, 0)] = 0.0;
        let f = fuse(&enc, Some(&s), &FusionConfig::default(), 0.64);
        assert_eq!(f.source, MotionSource::Fused, "chi2 {}", f.chi2);
        let r = f.increment.relative;
        assert!((r.x - truth.x).abs() < 2e-3, "{r:?} vs {truth:?}");
        assert!(
            (r.heading - truth.heading).abs() < 2e-3,
            "{r:?} vs {truth:?}"
        );
    }

    #[test]
    fn bad_scan_numbers_leave_the_encoders() {
        let enc = walk(0.0);
        let mut s = scan(0.1, 0.0, 0.0, 0.01, 0.01);
        s.information[(1, 1)] = f64::NAN;
        assert_eq!(
            fuse(&enc, Some(&s), &FusionConfig::default(), 0.64).source,
            MotionSource::Encoders
        );
        let s = scan(f64::INFINITY, 0.0, 0.0, 0.01, 0.01);
        assert_eq!(
            fuse(&enc, Some(&s), &FusionConfig::default(), 0.64).source,
            MotionSource::Encoders
        );
    }
}
