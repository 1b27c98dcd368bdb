//! The range-bearing noise of tag observations ([`crate::landmarks::MeasurementNoise`]: sigma =
//! a + b * range, for range and for bearing) fitted by maximum likelihood from tags seen from
//! known poses (`rollator calibrate landmark-noise`).
//!
//! Each observation is compared with the range and bearing the true tag position gives from the
//! ground-truth pose at its time. The residuals are, under the model the filters assume,
//! independent zero-mean Gaussians with sigma linear in the true range; range and bearing are two
//! separate two-parameter fits (see [`super::ml`]). The model has no mean: a mean residual
//! (reported in [`Residuals`]) points at an extrinsic error (the camera's mount) or a timing
//! offset, and the fit would take it for noise. Residuals beyond a gate (a tag mistaken for
//! another, a detection gone wrong) are counted and left out.

use super::ml::{maximise, profile_interval, standard_deviations, Derivatives, LogLikelihood};
use crate::config::TagMap;
use crate::dataset::Trajectory;
use crate::eval::report::interpolate_pose;
use crate::geometry::{angle_diff, pose2_from_pose3};
use crate::landmarks::MeasurementNoise;
use crate::sensors::LandmarkObservation;
use nalgebra::{DMatrix, DVector, Vector2};
use serde::Serialize;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LandmarkNoiseError {
    #[error("{dataset}: {count} usable tag observations, at least {needed} needed ({skipped})")]
    TooFewObservations {
        dataset: String,
        count: usize,
        needed: usize,
        skipped: String,
    },
    #[error("{dataset}: the likelihood could not be maximised ({message})")]
    NoFit { dataset: String, message: String },
}

/// Which observations are used.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandmarkNoiseOptions {
    /// A residual beyond these is an outlier (counted, left out).
    pub max_range_residual_m: f64,
    pub max_bearing_residual_rad: f64,
    /// Fewer usable observations: an error.
    pub min_observations: usize,
}

impl Default for LandmarkNoiseOptions {
    fn default() -> Self {
        LandmarkNoiseOptions {
            max_range_residual_m: 0.5,
            max_bearing_residual_rad: 0.2,
            min_observations: 30,
        }
    }
}

/// One observation with what it should have been.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Sighting {
    pub t: f64,
    pub id: u32,
    pub range: f64,
    pub bearing: f64,
    pub true_range: f64,
    pub true_bearing: f64,
}

impl Sighting {
    pub fn range_residual(&self) -> f64 {
        self.range - self.true_range
    }
    pub fn bearing_residual(&self) -> f64 {
        angle_diff(self.bearing, self.true_bearing)
    }
}

/// Observations left out, by cause.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct Skipped {
    /// The id is not in the tag map.
    pub unknown_tag: usize,
    /// No ground truth at the observation's time.
    pub no_truth: usize,
    /// Not finite, or at range 0 or less.
    pub invalid: usize,
    /// Beyond the residual gate.
    pub outliers: usize,
}

impl std::fmt::Display for Skipped {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "left out: {} of unknown tags, {} without ground truth, {} invalid, {} outliers",
            self.unknown_tag, self.no_truth, self.invalid, self.outliers
        )
    }
}

/// Pairs each observation with the true range and bearing from the ground-truth pose (walker
/// frame, interpolated) to the mapped tag.
pub fn sightings(
    observations: &[LandmarkObservation],
    truth: &Trajectory,
    tags: &TagMap,
    options: &LandmarkNoiseOptions,
) -> (Vec<Sighting>, Skipped) {
    let mut skipped = Skipped::default();
    let mut out = Vec::new();
    for o in observations {
        if !(o.t.is_finite() && o.range.is_finite() && o.bearing.is_finite() && o.range > 0.0) {
            skipped.invalid += 1;
            continue;
        }
        let Some(tag) = tags.tag.iter().find(|t| t.id == o.id) else {
            skipped.unknown_tag += 1;
            continue;
        };
        let Some(pose) = interpolate_pose(truth, o.t) else {
            skipped.no_truth += 1;
            continue;
        };
        let p = pose2_from_pose3(&pose)
            .inverse_transform_point(Vector2::new(tag.position_m[0], tag.position_m[1]));
        let s = Sighting {
            t: o.t,
            id: o.id,
            range: o.range,
            bearing: o.bearing,
            true_range: p.norm(),
            true_bearing: p.y.atan2(p.x),
        };
        if s.range_residual().abs() > options.max_range_residual_m
            || s.bearing_residual().abs() > options.max_bearing_residual_rad
        {
            skipped.outliers += 1;
            continue;
        }
        out.push(s);
    }
    (out, skipped)
}

/// One parameter's estimate (see [`super::motion_noise::ParameterFit`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ParameterFit {
    pub name: &'static str,
    pub value: f64,
    pub sd: Option<f64>,
    pub lower: f64,
    pub upper: f64,
}

/// Mean residuals and how far they are from zero.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Residuals {
    pub mean_range_m: f64,
    /// Standard error of the mean.
    pub mean_range_se_m: f64,
    pub mean_bearing_rad: f64,
    pub mean_bearing_se_rad: f64,
    /// Slope of the range residual on the true range (a depth scale error), per metre.
    pub range_scale: f64,
    pub rms_range_m: f64,
    pub rms_bearing_rad: f64,
}

impl Residuals {
    /// A mean more than 3 standard errors from 0 (and so a bias, not chance).
    pub fn range_biased(&self) -> bool {
        self.mean_range_m.abs() > 3.0 * self.mean_range_se_m
    }
    pub fn bearing_biased(&self) -> bool {
        self.mean_bearing_rad.abs() > 3.0 * self.mean_bearing_se_rad
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LandmarkNoiseFit {
    /// range_sigma_m, range_sigma_per_m, bearing_sigma_rad, bearing_sigma_per_m.
    pub parameters: Vec<ParameterFit>,
    pub observations: usize,
    pub tags: usize,
    pub min_range_m: f64,
    pub max_range_m: f64,
    pub skipped: Skipped,
    pub residuals: Residuals,
}

impl LandmarkNoiseFit {
    pub fn noise(&self) -> MeasurementNoise {
        MeasurementNoise {
            range_sigma_m: self.parameters[0].value,
            range_sigma_per_m: self.parameters[1].value,
            bearing_sigma_rad: self.parameters[2].value,
            bearing_sigma_per_m: self.parameters[3].value,
        }
    }
}

/// Residuals `e` with sigma `theta[0] + theta[1] * x`, x the true range.
struct LinearSigma {
    x: Vec<f64>,
    e: Vec<f64>,
}

impl LinearSigma {
    fn sigma(&self, theta: &[f64], i: usize) -> f64 {
        theta[0] + theta[1] * self.x[i]
    }
}

impl LogLikelihood for LinearSigma {
    fn value(&self, theta: &[f64]) -> f64 {
        let mut l = 0.0;
        for i in 0..self.e.len() {
            let s = self.sigma(theta, i);
            if s.is_nan() || s <= 0.0 {
                return f64::NEG_INFINITY;
            }
            l -= s.ln() + 0.5 * (self.e[i] / s).powi(2);
        }
        l
    }

    fn derivatives(&self, theta: &[f64]) -> Option<Derivatives> {
        let mut d = Derivatives {
            score: DVector::zeros(2),
            expected: DMatrix::zeros(2, 2),
            observed: DMatrix::zeros(2, 2),
        };
        for i in 0..self.e.len() {
            let s = self.sigma(theta, i);
            if s.is_nan() || s <= 0.0 {
                return None;
            }
            let z2 = (self.e[i] / s).powi(2);
            let g = [1.0, self.x[i]];
            for k in 0..2 {
                d.score[k] += (z2 - 1.0) / s * g[k];
                for l in 0..2 {
                    d.expected[(k, l)] += 2.0 / (s * s) * g[k] * g[l];
                    d.observed[(k, l)] += (3.0 * z2 - 1.0) / (s * s) * g[k] * g[l];
                }
            }
        }
        Some(d)
    }
}

fn fit_sigma(
    x: &[f64],
    e: &[f64],
    names: [&'static str; 2],
    dataset: &str,
) -> Result<Vec<ParameterFit>, LandmarkNoiseError> {
    let lik = LinearSigma {
        x: x.to_vec(),
        e: e.to_vec(),
    };
    let rms = (e.iter().map(|v| v * v).sum::<f64>() / e.len() as f64).sqrt();
    let start = [rms.max(1e-9), 0.0];
    let free = [true, true];
    let (theta, l, _) = maximise(&lik, &start, &free);
    if !l.is_finite() {
        return Err(LandmarkNoiseError::NoFit {
            dataset: dataset.to_string(),
            message: format!("{}: every residual is 0", names[0]),
        });
    }
    let sd = standard_deviations(&lik, &theta, &free);
    Ok((0..2)
        .map(|k| {
            let (lower, upper) = profile_interval(&lik, &theta, l, &free, k, sd[k]);
            ParameterFit {
                name: names[k],
                value: theta[k],
                sd: sd[k],
                lower,
                upper,
            }
        })
        .collect())
}

/// Fits the four parameters to `sightings` (from [`sightings`]).
pub fn fit(
    sightings: &[Sighting],
    skipped: Skipped,
    options: &LandmarkNoiseOptions,
    dataset: &str,
) -> Result<LandmarkNoiseFit, LandmarkNoiseError> {
    let n = sightings.len();
    if n < options.min_observations.max(3) {
        return Err(LandmarkNoiseError::TooFewObservations {
            dataset: dataset.to_string(),
            count: n,
            needed: options.min_observations.max(3),
            skipped: skipped.to_string(),
        });
    }
    let x: Vec<f64> = sightings.iter().map(|s| s.true_range).collect();
    let er: Vec<f64> = sightings.iter().map(Sighting::range_residual).collect();
    let eb: Vec<f64> = sightings.iter().map(Sighting::bearing_residual).collect();
    let mut parameters = fit_sigma(&x, &er, ["range_sigma_m", "range_sigma_per_m"], dataset)?;
    parameters.extend(fit_sigma(
        &x,
        &eb,
        ["bearing_sigma_rad", "bearing_sigma_per_m"],
        dataset,
    )?);
    let mut ids: Vec<u32> = sightings.iter().map(|s| s.id).collect();
    ids.sort_unstable();
    ids.dedup();
    Ok(LandmarkNoiseFit {
        parameters,
        observations: n,
        tags: ids.len(),
        min_range_m: x.iter().copied().fold(f64::INFINITY, f64::min),
        max_range_m: x.iter().copied().fold(0.0, f64::max),
        skipped,
        residuals: residuals(&x, &er, &eb),
    })
}

fn residuals(x: &[f64], er: &[f64], eb: &[f64]) -> Residuals {
    let n = er.len() as f64;
    let mean = |v: &[f64]| v.iter().sum::<f64>() / n;
    let se =
        |v: &[f64], m: f64| (v.iter().map(|e| (e - m).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt();
    let rms = |v: &[f64]| (v.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
    let (mr, mb) = (mean(er), mean(eb));
    let mx = mean(x);
    let sxx: f64 = x.iter().map(|v| (v - mx).powi(2)).sum();
    let sxy: f64 = x.iter().zip(er).map(|(v, e)| (v - mx) * (e - mr)).sum();
    Residuals {
        mean_range_m: mr,
        mean_range_se_m: se(er, mr),
        mean_bearing_rad: mb,
        mean_bearing_se_rad: se(eb, mb),
        range_scale: if sxx > 0.0 { sxy / sxx } else { 0.0 },
        rms_range_m: rms(er),
        rms_bearing_rad: rms(eb),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::MappedTag;
    use crate::geometry::{pose3_from_pose2, Pose2};

    #[test]
    fn sightings_compare_with_the_tag_seen_from_the_true_pose() {
        let mut truth = Trajectory::default();
        truth.push(
            0.0,
            pose3_from_pose2(&Pose2::new(1.0, 1.0, std::f64::consts::FRAC_PI_2)),
        );
        truth.push(
            1.0,
            pose3_from_pose2(&Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2)),
        );
        let tags = TagMap {
            source: String::new(),
            tag: vec![MappedTag {
                id: 4,
                position_m: [0.0, 4.0],
                covariance_m2: [0.0; 3],
                observations: 0,
            }],
        };
        let obs = |t, id, range, bearing| LandmarkObservation {
            t,
            id,
            range,
            bearing,
        };
        let (s, skipped) = sightings(
            &[
                // At t = 0.5 the walker is at (1, 1.5) facing +y: the tag 2.5 ahead, 1 to its left.
                obs(0.5, 4, 2.7, 0.38),
                obs(0.5, 9, 2.0, 0.0),
                obs(2.0, 4, 2.0, 0.0),
                obs(0.5, 4, 0.0, 0.0),
                obs(0.5, 4, 5.0, 0.0),
            ],
            &truth,
            &tags,
            &LandmarkNoiseOptions::default(),
        );
        assert_eq!(s.len(), 1);
        assert!((s[0].true_range - 2.5f64.hypot(1.0)).abs() < 1e-9);
        assert!((s[0].true_bearing - (1.0f64).atan2(2.5)).abs() < 1e-9);
        assert_eq!(
            skipped,
            Skipped {
                unknown_tag: 1,
                no_truth: 1,
                invalid: 1,
                outliers: 1
            }
        );
    }

    #[test]
    fn too_few_observations_name_the_dataset() {
        let e = fit(
            &[],
            Skipped::default(),
            &LandmarkNoiseOptions::default(),
            "/rec/x",
        )
        .unwrap_err();
        assert!(e.to_string().contains("/rec/x"), "{e}");
    }
}
