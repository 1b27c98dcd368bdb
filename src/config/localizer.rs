//! `[localizer]` of rollator.toml: which localizer runs, and each one's parameters side by side,
//! so swapping is one line (`kind = ...`).

use super::load::Validator;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct LocalizerConfig {
    #[serde(default)]
    pub kind: LocalizerKind,
    #[serde(default)]
    pub dead_reckoning: DeadReckoningConfig,
    /// The odometry motion model the particle filters share.
    #[serde(default)]
    pub motion: MotionNoiseConfig,
    #[serde(default)]
    pub histogram_pf: HistogramPfConfig,
    /// FastSLAM 1.0 and 2.0 share these.
    #[serde(default)]
    pub fastslam: FastSlamConfig,
    #[serde(default)]
    pub scan_matching: ScanMatchingConfig,
    /// How encoder and scan-match increments are fused (scan matching, and the filters using it).
    #[serde(default)]
    pub fusion: FusionConfig,
}

/// Which localizer runs; the names are rollator.toml's and the command line's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum LocalizerKind {
    /// The encoders integrated (thesis ch. 3).
    #[default]
    DeadReckoning,
    /// Particles each with its own local map, moved by the encoders fused with a scan match.
    HistogramPf,
    /// FastSLAM 1.0 on AprilTag landmarks.
    #[serde(rename = "fastslam1")]
    #[value(name = "fastslam1")]
    FastSlam1,
    /// FastSLAM 2.0 on AprilTag landmarks.
    #[serde(rename = "fastslam2")]
    #[value(name = "fastslam2")]
    FastSlam2,
    /// The depth frames' obstacle points registered against a local map (KISS-ICP style), fused
    /// with the encoders.
    ScanMatching,
}

impl LocalizerKind {
    pub const ALL: &'static [LocalizerKind] = &[
        LocalizerKind::DeadReckoning,
        LocalizerKind::HistogramPf,
        LocalizerKind::FastSlam1,
        LocalizerKind::FastSlam2,
        LocalizerKind::ScanMatching,
    ];

    /// The name used in rollator.toml and on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            LocalizerKind::DeadReckoning => "dead-reckoning",
            LocalizerKind::HistogramPf => "histogram-pf",
            LocalizerKind::FastSlam1 => "fastslam1",
            LocalizerKind::FastSlam2 => "fastslam2",
            LocalizerKind::ScanMatching => "scan-matching",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.iter().copied().find(|k| k.name() == name)
    }

    /// Whether the localizer corrects itself with AprilTag landmarks (so RGB frames are needed).
    pub fn uses_landmarks(&self) -> bool {
        matches!(self, LocalizerKind::FastSlam1 | LocalizerKind::FastSlam2)
    }
}

/// Dead reckoning's error model, used only for the covariance it reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DeadReckoningConfig {
    /// Standard deviation of each wheel's travel error per square-root metre travelled.
    pub wheel_sigma_per_sqrt_m: f64,
}

impl Default for DeadReckoningConfig {
    fn default() -> Self {
        DeadReckoningConfig {
            wheel_sigma_per_sqrt_m: 0.02,
        }
    }
}

/// The four-parameter odometry noise (Thrun et al.'s alpha_1..alpha_4) plus slip on a braked wheel.
///
/// Variances grow *linearly* with each increment (a random walk), not with its square as in the
/// textbook: with the square, the noise would vanish as the encoder rate rises, and the same walk
/// recorded at 100 Hz would look ten times more certain than at 10 Hz.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotionNoiseConfig {
    /// alpha_1: heading variance per radian turned (rad^2 / rad).
    pub rot_var_per_rad: f64,
    /// alpha_2: heading variance per metre travelled (rad^2 / m).
    pub rot_var_per_m: f64,
    /// alpha_3: travel variance per metre travelled (m^2 / m).
    pub travel_var_per_m: f64,
    /// alpha_4: travel variance per radian turned (m^2 / rad).
    pub travel_var_per_rad: f64,
    /// A braked wheel's extra travel variance per metre the walker travels at full duty
    /// (m^2 / m), scaled by the duty squared: a braked wheel creeps and skids (it may lock and
    /// read nothing), its encoder then under-reads.
    pub brake_slip_var_per_m: f64,
}

impl Default for MotionNoiseConfig {
    fn default() -> Self {
        MotionNoiseConfig {
            // Near `calibrate motion-noise`'s fit to the simulator's free-rolling wheels (90 s
            // walks without braking, 1 s windows: travel 1.0e-7 clean, 1.5e-6 dusty per metre,
            // the other three 0 to 1.7e-7), with a little room for each. The earlier 10-100x
            // margins spread the particles so wide that every mapping filter drifted 4-10 cm on
            // walks where the encoders drifted 0.7-2 cm.
            rot_var_per_rad: 0.00001,
            rot_var_per_m: 0.000001,
            travel_var_per_m: 0.000002,
            travel_var_per_rad: 0.0000001,
            brake_slip_var_per_m: 0.4,
        }
    }
}

/// The histogram-matching particle filter (thesis Appendix A, redone).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HistogramPfConfig {
    /// Particles, each a pose with its own local map (few are needed: the proposal is sharp).
    pub particles: usize,
    /// Resample when the effective sample size drops below this fraction of the particles.
    pub resample_below_ess_fraction: f64,
    /// Update only after the walker has moved this far or turned this much since the last update.
    pub min_travel_m: f64,
    pub min_turn_rad: f64,
    /// A frame's points come from neighbouring pixels on a few surfaces, far from independent:
    /// its fit to a particle's map counts as at most this many independent points, so that one
    /// frame cannot make a single particle take all the weight.
    pub independent_points: f64,
    /// The particles are drawn with this many standard deviations of the fused motion's spread.
    /// That spread is deliberately wide (it is what fusing with the encoders needs); the match's
    /// own precision is far tighter, and drawing at full width walks every map away (measured).
    pub proposal_spread: f64,
}

impl Default for HistogramPfConfig {
    fn default() -> Self {
        HistogramPfConfig {
            particles: 20,
            resample_below_ess_fraction: 0.5,
            min_travel_m: 0.05,
            min_turn_rad: 0.05,
            independent_points: 5.0,
            proposal_spread: 0.1,
        }
    }
}

/// Mapping (start with no landmarks) or localization on a surveyed tag map.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum FastSlamMode {
    #[default]
    Mapping,
    /// Landmarks from `[calibration] tags`, held fixed; ids not in it are counted and ignored.
    Localization,
}

/// What moves FastSLAM's particles between landmark updates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum FastSlamMotion {
    /// The encoders alone, through the motion model.
    Encoders,
    /// The encoders fused with each frame's scan match (`[localizer.scan_matching]`,
    /// `[localizer.fusion]`): where a braked wheel skids, the walls say how the walker moved.
    #[default]
    Fused,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FastSlamConfig {
    pub particles: usize,
    pub mode: FastSlamMode,
    pub resample_below_ess_fraction: f64,
    /// Mahalanobis gate (chi-square, 2 degrees of freedom): 13.8 rejects 1 in 1000 consistent
    /// observations. An observation no particle can explain within it is rejected and counted.
    pub gate_chi2: f64,
    /// Lost: mapped tags in view but every observation of them gated for this many frames in a
    /// row; then some particles are re-drawn from those observations (0 = never).
    pub relocalize_after_gated_frames: u32,
    /// The fraction of the particles re-drawn when lost (Mixture MCL; 1 = all).
    pub relocalize_fraction: f64,
    /// With one mapped tag in view the pose lies on a circle around it: the heading is drawn
    /// this far (standard deviation) about the particle's own, the position follows from it.
    pub relocalize_heading_sigma_rad: f64,
    /// The prediction: `fused` (encoders and scan match) or `encoders`.
    pub motion: FastSlamMotion,
    /// With `fused` motion, this share of the particles is moved by the encoders alone, so a
    /// confident but wrong scan match cannot carry every particle away from the truth.
    pub encoder_fraction: f64,
}

impl Default for FastSlamConfig {
    fn default() -> Self {
        FastSlamConfig {
            particles: 100,
            mode: FastSlamMode::Mapping,
            resample_below_ess_fraction: 0.5,
            gate_chi2: 13.8,
            relocalize_after_gated_frames: 5,
            relocalize_fraction: 0.5,
            relocalize_heading_sigma_rad: 0.5,
            motion: FastSlamMotion::Fused,
            encoder_fraction: 0.1,
        }
    }
}

/// Scan matching on the depth frames' obstacle points (KISS-ICP, Vizzo et al. 2023, in 2-D).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScanMatchingConfig {
    /// Side of the local map's voxels; frames are downsampled at half of it.
    pub voxel_m: f64,
    /// Points a map voxel keeps.
    pub max_points_per_voxel: usize,
    /// Points farther than this from the walker are ignored, and map voxels farther are dropped.
    pub max_range_m: f64,
    pub icp_iterations: u32,
    /// ICP stops when its step is below this (metres; a radian counts as a metre).
    pub convergence_m: f64,
    /// The correspondence distance before any frame was matched; then three times the RMS
    /// deviation of the matches from the encoders' predictions (KISS-ICP's adaptive threshold),
    /// kept within [min_threshold_m, 2 voxel_m].
    pub initial_threshold_m: f64,
    pub min_threshold_m: f64,
    /// The Geman-McClure kernel's scale as a fraction of the correspondence distance.
    pub kernel_fraction: f64,
    /// Fewer downsampled points than this: the frame is not matched (encoders alone).
    pub min_points: usize,
    /// Fewer of the points than this fraction within the threshold: the match is refused.
    pub min_inlier_fraction: f64,
    /// A direction of the pose whose point-to-line information per inlier is below this (a
    /// radian counts as a metre) is unconstrained: along a straight wall, the encoders decide.
    pub degeneracy_threshold: f64,
    /// Floor of the residuals' standard deviation along the normals (the depth noise).
    pub min_residual_sigma_m: f64,
    /// A frame's points are far from independent (neighbouring pixels, one surface): its
    /// information counts as at most this many points.
    pub independent_points: f64,
}

impl Default for ScanMatchingConfig {
    fn default() -> Self {
        ScanMatchingConfig {
            voxel_m: 0.1,
            max_points_per_voxel: 20,
            max_range_m: 8.0,
            icp_iterations: 20,
            convergence_m: 1e-4,
            initial_threshold_m: 0.2,
            min_threshold_m: 0.1,
            kernel_fraction: 0.33,
            min_points: 20,
            min_inlier_fraction: 0.3,
            degeneracy_threshold: 0.02,
            min_residual_sigma_m: 0.01,
            independent_points: 50.0,
        }
    }
}

/// Fusing the encoders' increment with the scan match's between two frames.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FusionConfig {
    /// Chi-square gate (3 degrees of freedom) on the two increments' difference: beyond it they
    /// disagree (a braked wheel skidding) and the scan match is taken where it constrains.
    pub gate_chi2: f64,
    /// Floors of the encoders' increment standard deviation (a walker at rest can still slide).
    pub min_encoder_sigma_m: f64,
    pub min_encoder_sigma_rad: f64,
    /// Fuse on unbraked intervals too. Off by default: there the encoders' error is mostly the
    /// counts' quantisation, which does not accumulate, while every fused-in match error does
    /// (on 90 s walks without braking, fusing drifted 0.04-0.1 m where the encoders drifted 0.007).
    pub fuse_unbraked: bool,
}

impl Default for FusionConfig {
    fn default() -> Self {
        FusionConfig {
            gate_chi2: 11.34,
            min_encoder_sigma_m: 0.0003,
            min_encoder_sigma_rad: 0.0005,
            fuse_unbraked: false,
        }
    }
}

impl LocalizerConfig {
    pub fn validate(&self, v: &mut Validator) {
        v.section("dead_reckoning", |v| {
            v.non_negative(
                "wheel_sigma_per_sqrt_m",
                self.dead_reckoning.wheel_sigma_per_sqrt_m,
            )
        });
        v.section("motion", |v| {
            let m = &self.motion;
            v.non_negative("rot_var_per_rad", m.rot_var_per_rad);
            v.non_negative("rot_var_per_m", m.rot_var_per_m);
            v.non_negative("travel_var_per_m", m.travel_var_per_m);
            v.non_negative("travel_var_per_rad", m.travel_var_per_rad);
            v.non_negative("brake_slip_var_per_m", m.brake_slip_var_per_m);
        });
        let particles = |v: &mut Validator, n: usize| {
            v.check(
                (1..=100_000).contains(&n),
                "particles",
                "an integer in [1, 100000]",
                n,
            )
        };
        v.section("histogram_pf", |v| {
            let p = &self.histogram_pf;
            particles(v, p.particles);
            v.within(
                "resample_below_ess_fraction",
                p.resample_below_ess_fraction,
                0.0,
                1.0,
            );
            v.non_negative("min_travel_m", p.min_travel_m);
            v.non_negative("min_turn_rad", p.min_turn_rad);
            v.positive("independent_points", p.independent_points);
            v.non_negative("proposal_spread", p.proposal_spread);
        });
        v.section("fastslam", |v| {
            let f = &self.fastslam;
            particles(v, f.particles);
            v.within(
                "resample_below_ess_fraction",
                f.resample_below_ess_fraction,
                0.0,
                1.0,
            );
            v.positive("gate_chi2", f.gate_chi2);
            v.within("relocalize_fraction", f.relocalize_fraction, 0.0, 1.0);
            v.within("encoder_fraction", f.encoder_fraction, 0.0, 1.0);
            v.non_negative(
                "relocalize_heading_sigma_rad",
                f.relocalize_heading_sigma_rad,
            );
        });
        v.section("scan_matching", |v| {
            let s = &self.scan_matching;
            v.positive("voxel_m", s.voxel_m);
            v.check(
                (1..=100).contains(&s.max_points_per_voxel),
                "max_points_per_voxel",
                "an integer in [1, 100]",
                s.max_points_per_voxel,
            );
            v.positive("max_range_m", s.max_range_m);
            v.check(
                (1..=1000).contains(&s.icp_iterations),
                "icp_iterations",
                "an integer in [1, 1000]",
                s.icp_iterations,
            );
            v.positive("convergence_m", s.convergence_m);
            v.positive("initial_threshold_m", s.initial_threshold_m);
            v.positive("min_threshold_m", s.min_threshold_m);
            v.within("kernel_fraction", s.kernel_fraction, 1e-3, 10.0);
            v.check(s.min_points >= 3, "min_points", "at least 3", s.min_points);
            v.within("min_inlier_fraction", s.min_inlier_fraction, 0.0, 1.0);
            v.non_negative("degeneracy_threshold", s.degeneracy_threshold);
            v.positive("min_residual_sigma_m", s.min_residual_sigma_m);
            v.positive("independent_points", s.independent_points);
        });
        v.section("fusion", |v| {
            let f = &self.fusion;
            v.positive("gate_chi2", f.gate_chi2);
            v.positive("min_encoder_sigma_m", f.min_encoder_sigma_m);
            v.positive("min_encoder_sigma_rad", f.min_encoder_sigma_rad);
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::ControllerKind;
    use clap::ValueEnum;

    #[test]
    fn the_command_line_names_are_the_configuration_names() {
        for k in LocalizerKind::ALL {
            assert_eq!(k.to_possible_value().unwrap().get_name(), k.name());
            assert_eq!(LocalizerKind::from_str(k.name(), false), Ok(*k));
        }
        assert_eq!(LocalizerKind::value_variants(), LocalizerKind::ALL);
        for c in ControllerKind::value_variants() {
            assert_eq!(c.to_possible_value().unwrap().get_name(), c.name());
        }
    }
}
