//! The walker's motion between two frames from both sources: the encoders' increment and the
//! scan match's, fused by their information (a one-step information filter on the relative pose).
//!
//! The encoders' covariance comes from the [`MotionModel`]; a braked wheel inflates it steeply
//! (`brake_slip_var_per_m`: at full duty 0.4 m^2 per metre walked, so a 0.1 m step gives that
//! wheel a 0.2 m standard deviation), so on braked frames the fused motion is, in effect, the
//! scan match's. Where the two disagree beyond a chi-square gate even so, the braking decides who
//! is wrong. With a brake on, a wheel may skid: the encoders' covariance is inflated until the
//! difference is a one-sigma one (chi-square at most 1, the most likely scale for one
//! discrepant direction), so the scan match is taken, within a fraction of its own standard
//! deviation, in every direction it constrains; the encoders keep the rest. With no brake on, an
//! unbraked wheel on the walker's floors barely slips (0.14 % in travel, measured by `calibrate
//! motion-noise`), while a scan match can lock onto the wrong wall in a brisk turn: the match is
//! refused and the encoders' increment kept. And where they agree with no brake on, the encoders'
//! increment is kept as well (`fuse_unbraked = false`, the default): their error there is mostly
//! the counts' quantisation, which cancels from one frame to the next, so fusing it as white
//! noise would let every match error in and let them accumulate.

use super::motion_model::{Increment, MotionModel};
use super::scan_match::{FallbackReason, MatchQuality, MatchStatus, ScanIncrement, ScanMatcher};
use super::{LocalizerCounts, OdometryDelta};
use crate::config::{FusionConfig, ScanMatchingConfig};
use crate::geometry::{angle_diff, Pose2};
use nalgebra::{Matrix3, Vector3};

/// Inflation steps of the encoders' covariance on a disagreement (factor 2 each: up to 2^30).
const MAX_INFLATIONS: u32 = 30;

/// Where a fused increment came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotionSource {
    /// No usable scan match: the encoders' increment unchanged.
    Encoders,
    /// Both, information-weighted.
    Fused,
    /// They disagreed beyond the gate on a braked interval: the scan match where it constrains.
    ScanOverruled,
    /// They disagreed beyond the gate with no brake on: the encoders' increment unchanged.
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
    /// The disagreement's chi-square (3 degrees of freedom, fewer on a partial match).
    pub chi2: f64,
    /// What the encoders' covariance was multiplied by to agree (1 when it did).
    pub inflation: f64,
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
        let out = fuse(&self.encoder, scan, &self.config);
        self.encoder = Increment::default();
        out
    }
}

fn vector(p: &Pose2) -> Vector3<f64> {
    Vector3::new(p.x, p.y, p.heading)
}

/// Fuses an encoder increment with a scan increment from the same start pose.
pub fn fuse(encoder: &Increment, scan: Option<&ScanIncrement>, config: &FusionConfig) -> Fused {
    let alone = Fused {
        increment: encoder.clone(),
        source: MotionSource::Encoders,
        chi2: 0.0,
        inflation: 1.0,
    };
    let Some(scan) = scan else {
        return alone;
    };
    let i_s = scan.information;
    if !scan.relative.is_finite() || !i_s.iter().all(|v| v.is_finite()) {
        return alone;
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
    let chi2_at = |k: f64| -> Option<(f64, Matrix3<f64>)> {
        let i_ek = i_e / k;
        let p = (i_s + i_ek).try_inverse()?;
        let c = (d.transpose() * i_s * p * i_ek * d)[0];
        Some((c, p))
    };
    let Some((chi2, mut p)) = chi2_at(1.0) else {
        return alone;
    };
    let mut k = 1.0;
    let mut source = MotionSource::Fused;
    if encoder.braked_m <= 0.0 && (chi2 > config.gate_chi2 || !config.fuse_unbraked) {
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
    if chi2 > config.gate_chi2 {
        source = MotionSource::ScanOverruled;
        for _ in 0..MAX_INFLATIONS {
            k *= 2.0;
            match chi2_at(k) {
                Some((c, pk)) => {
                    p = pk;
                    if c <= 1.0 {
                        break;
                    }
                }
                None => return alone,
            }
        }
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
        source,
        chi2,
        inflation: k,
    }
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
        if matches!(
            self.fused.source,
            MotionSource::ScanOverruled | MotionSource::ScanRefused
        ) {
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
        let f = fuse(&enc, None, &FusionConfig::default());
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
        let f = fuse(&enc, Some(&s), &cfg);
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
        let f = fuse(&enc, Some(&s), &cfg);
        assert_eq!(f.source, MotionSource::EncodersUnbraked);
        assert_eq!(f.increment, enc);
        // The check is still made: a one-sigma difference in x of two equal sources.
        assert!((f.chi2 - 0.5).abs() < 0.01, "chi2 {}", f.chi2);
        // A braked walk with the same disagreement is fused.
        let braked = walk(0.1);
        let f = fuse(&braked, Some(&s), &cfg);
        assert_eq!(f.source, MotionSource::Fused);
        assert_ne!(f.increment.relative, braked.relative);
    }

    #[test]
    fn a_braked_wheel_leaves_the_motion_to_the_scan_match() {
        // The model's braked-wheel slip makes the encoders' heading a poor guess: a 1 cm, 1 mrad
        // scan match is taken nearly as is, without any disagreement.
        let enc = walk(1.0);
        let free = walk(0.0);
        assert!(enc.covariance[(2, 2)] > 100.0 * free.covariance[(2, 2)]);
        let s = scan(0.13, 0.01, -0.08, 0.01, 0.001);
        let f = fuse(&enc, Some(&s), &FusionConfig::default());
        assert_eq!(f.source, MotionSource::Fused, "chi2 {}", f.chi2);
        let r = f.increment.relative;
        assert!((r.heading + 0.08).abs() < 0.001, "{r:?}");
        assert!(
            (r.x - 0.13).abs() < 0.01 && (r.y - 0.01).abs() < 0.01,
            "{r:?}"
        );
    }

    #[test]
    fn a_disagreement_beyond_the_gate_takes_the_scan_match_only_with_a_brake_on() {
        // A lightly braked left wheel (duty 0.1): the encoders say 0.1 m straight, the scan saw a
        // 0.3 rad turn (the wheel skidded): the scan match wins.
        let enc = walk(0.1);
        assert!(enc.braked_m > 0.09);
        let s = scan(0.1, 0.0, 0.3, 0.002, 0.002);
        let f = fuse(&enc, Some(&s), &FusionConfig::default());
        assert_eq!(f.source, MotionSource::ScanOverruled);
        assert!(f.chi2 > FusionConfig::default().gate_chi2);
        assert!(f.inflation > 1.0);
        assert!((f.increment.relative.heading - 0.3).abs() < 0.01);
        // No brake on: the same disagreement is the match's fault (a wrong wall in a turn).
        let enc = walk(0.0);
        assert_eq!(enc.braked_m, 0.0);
        let f = fuse(&enc, Some(&s), &FusionConfig::default());
        assert_eq!(f.source, MotionSource::ScanRefused);
        assert!(f.chi2 > FusionConfig::default().gate_chi2);
        assert_eq!(f.increment, enc);
    }

    #[test]
    fn a_partial_match_leaves_its_free_direction_to_the_encoders() {
        // The scan constrains y and heading only (a wall along x): x stays the encoders' but
        // for what its correlation with the braked wheel's heading moves (lightly braked, so
        // the disagreeing match may overrule them where it constrains). The scan's 0.5 m is
        // not taken.
        let enc = walk(0.1);
        let mut s = scan(0.5, 0.02, 0.01, 0.002, 0.002);
        s.information[(0, 0)] = 0.0;
        let f = fuse(&enc, Some(&s), &FusionConfig::default());
        let r = f.increment.relative;
        assert!((r.x - enc.relative.x).abs() < 5e-3, "{r:?}");
        assert!(
            (r.y - 0.02).abs() < 2e-3 && (r.heading - 0.01).abs() < 2e-3,
            "{r:?}"
        );
    }

    #[test]
    fn bad_scan_numbers_leave_the_encoders() {
        let enc = walk(0.0);
        let mut s = scan(0.1, 0.0, 0.0, 0.01, 0.01);
        s.information[(1, 1)] = f64::NAN;
        assert_eq!(
            fuse(&enc, Some(&s), &FusionConfig::default()).source,
            MotionSource::Encoders
        );
        let s = scan(f64::INFINITY, 0.0, 0.0, 0.01, 0.01);
        assert_eq!(
            fuse(&enc, Some(&s), &FusionConfig::default()).source,
            MotionSource::Encoders
        );
    }
}
