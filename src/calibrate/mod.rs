//! Calibration from recordings: the numbers in `calibration/` measured, with uncertainties,
//! instead of taken on trust (thesis ch. 6.1-6.2, corrected as in parameters.md).
//!
//! - [`lm`]: Levenberg-Marquardt least squares with the parameters' covariance, shared by the fits.
//! - [`damping`]: viscous and Coulomb terms from coast-downs (corrected eq. 6.2).
//! - [`steady_state`]: D and D_phi from driven runs at known force and brake torques (eqs. 5.7/5.9).
//! - [`inertia`]: the bifilar pendulum (eq. 6.1 with the right cable offset).
//! - [`brakes`]: the PWM -> torque curve of the magnetic particle brakes.
//! - [`tag_survey`]: the tag map (tags.toml) from mapping runs, merged.
//! - [`motion_noise`], [`landmark_noise`]: the filters' noise models by maximum likelihood.
//! - `intrinsics` (feature `opencv`): camera intrinsics from board images with OpenCV.

pub mod brakes;
pub mod damping;
pub mod inertia;
#[cfg(feature = "opencv")]
pub mod intrinsics;
pub mod landmark_noise;
pub mod lm;
pub mod ml;
pub mod motion_noise;
pub mod steady_state;
pub mod tag_survey;
