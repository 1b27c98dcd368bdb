//! The odometry motion model's noise ([`crate::config::MotionNoiseConfig`]) fitted by maximum
//! likelihood from a recording with ground truth (`rollator calibrate motion-noise`).
//!
//! The run is cut into windows of about `window_s` of continuous encoder increments. For each,
//! the odometry's relative pose (the increments composed as [`Increment::add`] does) is compared
//! with the true relative pose (ground truth interpolated at the window's ends): the error of
//! the chord's length (start to end position) and of the heading change (heading alone for a
//! chord under `min_chord_m`, a pivot). Under the model it is zero-mean Gaussian with covariance
//! `Sigma(theta) = Sigma_0 + sum_k theta_k C_k`: the first-order propagation of [`Increment`] is
//! linear in the five parameters, so each `C_k` is the propagation with parameter k at 1 and the
//! others at 0, projected on (chord, heading). `Sigma_0` is the encoders' quantisation (a count's
//! fraction at both ends). The full (x, y, heading) error is not used: its covariance is nearly
//! singular across the path, where the first-order model misses second-order terms (travel
//! noise times heading noise) badly at realistic noise; a test over many seeds showed its
//! intervals covering the truth 71% of the time instead of 95%.
//! Non-overlapping windows are independent under the model (its noise is a random walk), so the
//! log-likelihood is a sum over windows, maximised over `theta >= 0` by Fisher scoring with an
//! active set and a backtracking line search. Standard deviations come from the observed Fisher
//! information; 95% intervals from the profile likelihood (where it drops by 1.92, chi-square
//! with one degree of freedom), which stays honest near the `theta = 0` boundary.
//!
//! The model has no mean: a calibration error (wheel diameters, track) makes a deterministic
//! error that grows with the square of the window's travel, which the fit would take for noise.
//! [`Bias`] reports it; a fit whose values change with the window length is fitting bias.

use super::ml::{maximise, profile_interval, standard_deviations, Derivatives, LogLikelihood};
use crate::config::MotionNoiseConfig;
use crate::dataset::Trajectory;
use crate::eval::report::interpolate_pose;
use crate::geometry::{angle_diff, pose2_from_pose3, Pose2};
use crate::localize::{Increment, MotionModel, OdometryDelta};
use crate::sensors::BrakeCommand;
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use serde::Serialize;

/// The five parameters, in the order of [`to_array`] and of `[localizer.motion]`.
pub const PARAMETERS: [&str; 5] = [
    "rot_var_per_rad",
    "rot_var_per_m",
    "travel_var_per_m",
    "travel_var_per_rad",
    "brake_slip_var_per_m",
];

/// The parameters as an array in [`PARAMETERS`] order.
pub fn to_array(n: &MotionNoiseConfig) -> [f64; 5] {
    [
        n.rot_var_per_rad,
        n.rot_var_per_m,
        n.travel_var_per_m,
        n.travel_var_per_rad,
        n.brake_slip_var_per_m,
    ]
}

/// The inverse of [`to_array`].
pub fn from_array(a: [f64; 5]) -> MotionNoiseConfig {
    MotionNoiseConfig {
        rot_var_per_rad: a[0],
        rot_var_per_m: a[1],
        travel_var_per_m: a[2],
        travel_var_per_rad: a[3],
        brake_slip_var_per_m: a[4],
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MotionNoiseError {
    #[error("{dataset}: too little motion to fit: {windows} windows moved (at least {needed} needed, each at least {min_travel_m} m or {min_turn_rad} rad in {window_s} s)")]
    TooLittleMotion {
        dataset: String,
        windows: usize,
        needed: usize,
        min_travel_m: f64,
        min_turn_rad: f64,
        window_s: f64,
    },
    #[error("{dataset}: no ground truth covers the odometry")]
    NoGroundTruth { dataset: String },
    #[error("{dataset}: the likelihood could not be maximised ({message})")]
    NoFit { dataset: String, message: String },
    #[error("invalid option {name} = {value}: {expected}")]
    BadOption {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
}

/// How the run is cut into windows.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionNoiseOptions {
    /// Target window length, s (a window ends at the first increment at or past it).
    pub window_s: f64,
    /// A window that moved less than this and turned less than `min_turn_rad` is skipped.
    pub min_travel_m: f64,
    pub min_turn_rad: f64,
    /// A window whose chord (start to end) is shorter than this is compared on its heading only.
    pub min_chord_m: f64,
    /// Fewer moving windows than this: too little motion, an error.
    pub min_windows: usize,
    /// Travel of one encoder count, m (0: no quantisation term).
    pub metres_per_count: f64,
    /// Values of parameters the data cannot determine (e.g. the brake term with no braking).
    pub fallback: MotionNoiseConfig,
}

impl Default for MotionNoiseOptions {
    fn default() -> Self {
        MotionNoiseOptions {
            window_s: 1.0,
            min_travel_m: 0.05,
            min_turn_rad: 0.05,
            min_chord_m: 0.2,
            min_windows: 20,
            metres_per_count: 0.0,
            fallback: MotionNoiseConfig::default(),
        }
    }
}

/// One window's comparison.
#[derive(Debug, Clone, PartialEq)]
pub struct Window {
    pub t0: f64,
    pub t1: f64,
    /// True minus odometry relative pose (x, y, heading), in the window's start frame.
    pub error: Vector3<f64>,
    pub odometry: Pose2,
    pub truth: Pose2,
    /// Covariance per unit of each parameter, [`PARAMETERS`] order.
    pub parts: [Matrix3<f64>; 5],
    pub travel_m: f64,
    pub turn_rad: f64,
    /// Signed travel and turn.
    pub ds_m: f64,
    pub dphi_rad: f64,
    /// Sum over increments of duty^2 times the faster wheel's travel, both wheels, m.
    pub braked_m: f64,
    /// The same, right wheel's minus left wheel's.
    pub braked_signed_m: f64,
}

/// Each delta with the brake duty in force at its start (zero-order hold of the commands).
pub fn with_brakes(deltas: &mut [OdometryDelta], commands: &[BrakeCommand]) {
    let mut k = 0;
    let mut duty = (0.0, 0.0);
    for d in deltas {
        let start = d.t - d.dt;
        while k < commands.len() && commands[k].t <= start {
            duty = (commands[k].left, commands[k].right);
            k += 1;
        }
        d.brake_left = duty.0;
        d.brake_right = duty.1;
    }
}

fn unit_models(track_m: f64) -> [MotionModel; 5] {
    std::array::from_fn(|k| {
        let mut a = [0.0; 5];
        a[k] = 1.0;
        MotionModel::new(from_array(a), track_m)
    })
}

/// Cuts the deltas into windows and compares each with the ground truth (walker frame). A gap
/// (a delta not starting where the previous ended: a rejected reading) ends a window; windows
/// the ground truth does not cover, or that hardly moved, are left out. Returns the windows and
/// the number skipped for not moving.
pub fn windows(
    deltas: &[OdometryDelta],
    truth: &Trajectory,
    track_m: f64,
    options: &MotionNoiseOptions,
) -> (Vec<Window>, usize) {
    let units = unit_models(track_m);
    let mut out = Vec::new();
    let mut still = 0;
    let mut i = 0;
    while i < deltas.len() {
        let t0 = deltas[i].t - deltas[i].dt;
        let mut incs: [Increment; 5] = Default::default();
        let mut braked = 0.0;
        let mut braked_signed = 0.0;
        let mut ds = 0.0;
        let mut j = i;
        while j < deltas.len() {
            let d = &deltas[j];
            if j > i && (d.t - d.dt - deltas[j - 1].t).abs() > 1e-6 {
                break;
            }
            for (inc, m) in incs.iter_mut().zip(&units) {
                inc.add(d, m);
            }
            let travel = d.left_m.abs().max(d.right_m.abs());
            if travel.is_finite() {
                ds += d.distance();
                let duty = |x: f64| {
                    if x.is_finite() {
                        x.clamp(0.0, 1.0)
                    } else {
                        1.0
                    }
                };
                let (l, r) = (duty(d.brake_left).powi(2), duty(d.brake_right).powi(2));
                braked += (l + r) * travel;
                braked_signed += (r - l) * travel;
            }
            j += 1;
            if d.t - t0 >= options.window_s - 1e-9 {
                break;
            }
        }
        let t1 = deltas[j - 1].t;
        i = j;
        let inc = &incs[0];
        if inc.travel_m < options.min_travel_m && inc.turn_rad < options.min_turn_rad {
            still += 1;
            continue;
        }
        let (Some(a), Some(b)) = (interpolate_pose(truth, t0), interpolate_pose(truth, t1)) else {
            continue;
        };
        let truth_rel = pose2_from_pose3(&a).relative_to(&pose2_from_pose3(&b));
        let o = inc.relative;
        let error = Vector3::new(
            truth_rel.x - o.x,
            truth_rel.y - o.y,
            angle_diff(truth_rel.heading, o.heading),
        );
        if !error.iter().all(|v| v.is_finite()) {
            continue;
        }
        out.push(Window {
            t0,
            t1,
            error,
            odometry: o,
            truth: truth_rel,
            parts: std::array::from_fn(|k| incs[k].covariance),
            travel_m: inc.travel_m,
            turn_rad: inc.turn_rad,
            ds_m: ds,
            dphi_rad: o.heading,
            braked_m: braked,
            braked_signed_m: braked_signed,
        });
    }
    (out, still)
}

/// One parameter's estimate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ParameterFit {
    pub name: &'static str,
    pub value: f64,
    /// Standard deviation from the observed Fisher information (`None` at the boundary or when
    /// the information is not positive there).
    pub sd: Option<f64>,
    /// The 95% profile-likelihood interval.
    pub lower: f64,
    pub upper: f64,
    /// False when the data carry no information on it (no braking for the slip term): `value`
    /// is then the fallback and the interval spans it only.
    pub determined: bool,
}

/// The deterministic part of the errors, which the zero-mean model cannot represent.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Bias {
    /// Mean window error (x m, y m, heading rad).
    pub mean_error: [f64; 3],
    /// True over odometry travel, minus 1 (least squares of the along-track error).
    pub travel_scale: f64,
    /// Heading error per metre of signed travel (rad/m): wheel diameters that differ.
    pub heading_per_m: f64,
    /// Heading error per radian of signed turn: a track width that is off.
    pub heading_per_rad: f64,
    /// Heading error per metre braked (duty^2-weighted, right minus left): a braked wheel's
    /// encoder under-reading on average, not only at random.
    pub heading_per_braked_m: f64,
    /// Share of the errors' normalised square (under the fit) that these four terms explain:
    /// near 0 for pure noise, towards 1 when the odometry is mis-calibrated.
    pub explained: f64,
    /// The drop in that normalised square from removing the four terms: chi-square with 4
    /// degrees of freedom when there is no bias.
    pub chi2: f64,
}

/// The fit's result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MotionNoiseFit {
    /// In [`PARAMETERS`] order.
    pub parameters: Vec<ParameterFit>,
    pub windows: usize,
    /// Windows left out for hardly moving.
    pub still_windows: usize,
    pub window_s: f64,
    pub travel_m: f64,
    pub turn_rad: f64,
    /// Braked travel, duty^2-weighted, m.
    pub braked_m: f64,
    pub log_likelihood: f64,
    pub iterations: usize,
    pub bias: Bias,
}

impl MotionNoiseFit {
    /// The fitted values as a `[localizer.motion]` table.
    pub fn noise(&self) -> MotionNoiseConfig {
        from_array(std::array::from_fn(|k| self.parameters[k].value))
    }

    /// True when the bias is beyond chance (chi-square(4) above its 99.9% quantile).
    pub fn bias_significant(&self) -> bool {
        self.bias.chi2 > 18.467
    }

    /// True when the bias is significant and explains more than a quarter of the errors: fix
    /// the odometry calibration first, the fitted variances then depend on the window length.
    pub fn bias_dominates(&self) -> bool {
        self.bias_significant() && self.bias.explained > 0.25
    }
}

/// What the likelihood compares per window: the chord's length (start to end position) and the
/// heading change, or the heading change alone when the chord is shorter than `min_chord_m`.
/// Not the full (x, y, heading): its covariance is nearly singular across the path (lateral
/// error follows from heading error), and there the first-order model misses the second-order
/// terms (travel noise times heading noise) by a large factor at realistic noise. The chord
/// length and the heading change are nearly linear in the noise (the heading exactly).
struct Reduced {
    error: DVector<f64>,
    parts: [DMatrix<f64>; 5],
    sigma0: DMatrix<f64>,
    /// Rows of the map from (x, y, heading): for the bias' predictions.
    map: DMatrix<f64>,
}

fn reduce(w: &Window, sigma0: &Matrix3<f64>, min_chord_m: f64) -> Reduced {
    let chord = w.odometry.x.hypot(w.odometry.y);
    let dh = w.error.z;
    let (map, error) = if chord >= min_chord_m {
        let (ux, uy) = (w.odometry.x / chord, w.odometry.y / chord);
        (
            DMatrix::from_row_slice(2, 3, &[ux, uy, 0.0, 0.0, 0.0, 1.0]),
            DVector::from_vec(vec![w.truth.x.hypot(w.truth.y) - chord, dh]),
        )
    } else {
        (
            DMatrix::from_row_slice(1, 3, &[0.0, 0.0, 1.0]),
            DVector::from_vec(vec![dh]),
        )
    };
    let project = |m: &Matrix3<f64>| {
        let m = DMatrix::from_fn(3, 3, |i, j| m[(i, j)]);
        &map * m * map.transpose()
    };
    Reduced {
        error,
        parts: std::array::from_fn(|k| project(&w.parts[k])),
        sigma0: project(sigma0),
        map,
    }
}

/// The Gaussian log-likelihood of the windows' errors as a function of the parameters.
struct Likelihood {
    windows: Vec<Reduced>,
}

impl Likelihood {
    fn sigma(&self, w: &Reduced, theta: &[f64]) -> DMatrix<f64> {
        let mut s = w.sigma0.clone();
        for (c, t) in w.parts.iter().zip(theta) {
            s += c * *t;
        }
        s
    }
}

impl LogLikelihood for Likelihood {
    fn value(&self, theta: &[f64]) -> f64 {
        let mut l = 0.0;
        for w in &self.windows {
            let Some(ch) = self.sigma(w, theta).cholesky() else {
                return f64::NEG_INFINITY;
            };
            let det = ch.l().diagonal().iter().map(|d| d * d).product::<f64>();
            l -= 0.5 * (det.ln() + w.error.dot(&ch.solve(&w.error)));
        }
        if l.is_finite() {
            l
        } else {
            f64::NEG_INFINITY
        }
    }

    fn derivatives(&self, theta: &[f64]) -> Option<Derivatives> {
        let mut d = Derivatives {
            score: DVector::zeros(5),
            expected: DMatrix::zeros(5, 5),
            observed: DMatrix::zeros(5, 5),
        };
        for w in &self.windows {
            let s_inv = self.sigma(w, theta).try_inverse()?;
            let a = &s_inv * &w.error;
            let m: Vec<DMatrix<f64>> = w.parts.iter().map(|c| &s_inv * c).collect();
            let ca: Vec<DVector<f64>> = w.parts.iter().map(|c| c * &a).collect();
            for k in 0..5 {
                d.score[k] += 0.5 * (a.dot(&ca[k]) - m[k].trace());
                for l in 0..5 {
                    let tr = (&m[k] * &m[l]).trace();
                    d.expected[(k, l)] += 0.5 * tr;
                    d.observed[(k, l)] += ca[k].dot(&(&s_inv * &ca[l])) - 0.5 * tr;
                }
            }
        }
        Some(d)
    }
}

/// Fits the parameters to `windows` (from [`windows`]). `dataset` names the recording in errors.
pub fn fit(
    windows: &[Window],
    still_windows: usize,
    options: &MotionNoiseOptions,
    track_m: f64,
    dataset: &str,
) -> Result<MotionNoiseFit, MotionNoiseError> {
    check_options(options)?;
    if windows.len() < options.min_windows {
        return Err(MotionNoiseError::TooLittleMotion {
            dataset: dataset.to_string(),
            windows: windows.len(),
            needed: options.min_windows,
            min_travel_m: options.min_travel_m,
            min_turn_rad: options.min_turn_rad,
            window_s: options.window_s,
        });
    }
    // A count's fraction at each end of the window, on each wheel (uniform, variance q^2/12).
    let q2 = options.metres_per_count.powi(2) / 6.0;
    let sigma0 = Matrix3::from_diagonal(&Vector3::new(
        0.5 * q2 + 1e-12,
        0.5 * q2 + 1e-12,
        2.0 * q2 / (track_m * track_m) + 1e-12,
    ));
    let lik = Likelihood {
        windows: windows
            .iter()
            .map(|w| reduce(w, &sigma0, options.min_chord_m))
            .collect(),
    };
    // A parameter the compared quantities do not depend on (the brake term without braking, the
    // travel terms when every chord is too short) is not determined.
    let excited: [bool; 5] = std::array::from_fn(|k| {
        lik.windows.iter().map(|w| w.parts[k].trace()).sum::<f64>() > 1e-12
    });

    let fallback = to_array(&options.fallback);
    let start: [f64; 5] = std::array::from_fn(|k| {
        if excited[k] {
            fallback[k].max(1e-6)
        } else {
            fallback[k]
        }
    });
    let (theta, l, iterations) = maximise(&lik, &start, &excited);
    if !l.is_finite() {
        return Err(MotionNoiseError::NoFit {
            dataset: dataset.to_string(),
            message: "the likelihood is not finite at any point tried".into(),
        });
    }
    let sd = standard_deviations(&lik, &theta, &excited);
    let mut parameters = Vec::new();
    for k in 0..5 {
        let (lower, upper) = if excited[k] {
            profile_interval(&lik, &theta, l, &excited, k, sd[k])
        } else {
            (theta[k], theta[k])
        };
        parameters.push(ParameterFit {
            name: PARAMETERS[k],
            value: theta[k],
            sd: sd[k],
            lower,
            upper,
            determined: excited[k],
        });
    }
    Ok(MotionNoiseFit {
        parameters,
        windows: windows.len(),
        still_windows,
        window_s: options.window_s,
        travel_m: windows.iter().map(|w| w.travel_m).sum(),
        turn_rad: windows.iter().map(|w| w.turn_rad).sum(),
        braked_m: windows.iter().map(|w| w.braked_m).sum(),
        log_likelihood: l,
        iterations,
        bias: bias(windows, &lik, &theta),
    })
}

fn check_options(o: &MotionNoiseOptions) -> Result<(), MotionNoiseError> {
    let bad = |name, value, expected| {
        Err(MotionNoiseError::BadOption {
            name,
            value,
            expected,
        })
    };
    if !(o.window_s.is_finite() && o.window_s > 0.0) {
        return bad("window_s", o.window_s, "a positive number of seconds");
    }
    if !(o.metres_per_count.is_finite() && o.metres_per_count >= 0.0) {
        return bad("metres_per_count", o.metres_per_count, "0 or more");
    }
    if !(o.min_travel_m >= 0.0 && o.min_turn_rad >= 0.0) {
        return bad("min_travel_m", o.min_travel_m, "0 or more");
    }
    Ok(())
}

fn bias(ws: &[Window], lik: &Likelihood, theta: &[f64]) -> Bias {
    let n = ws.len().max(1) as f64;
    let mut mean = [0.0; 3];
    for w in ws {
        for (m, e) in mean.iter_mut().zip(w.error.iter()) {
            *m += e / n;
        }
    }
    // Generalised least squares of the errors on five deterministic terms, weighted by the fit.
    let regressors = |w: &Window| {
        DMatrix::from_row_slice(
            3,
            5,
            &[
                w.odometry.x,
                0.0,
                0.0,
                0.0,
                0.0, //
                w.odometry.y,
                0.0,
                0.0,
                0.0,
                0.0, //
                0.0,
                w.ds_m,
                w.dphi_rad,
                w.braked_signed_m,
                0.0,
            ],
        )
    };
    let mut a = DMatrix::zeros(5, 5);
    let mut b = DVector::zeros(5);
    let mut raw = 0.0;
    let mut inverses = Vec::new();
    for (w, red) in ws.iter().zip(&lik.windows) {
        let s_inv = lik
            .sigma(red, theta)
            .try_inverse()
            .unwrap_or_else(|| DMatrix::zeros(red.error.len(), red.error.len()));
        let x = &red.map * regressors(w);
        a += x.transpose() * &s_inv * &x;
        b += x.transpose() * &s_inv * &red.error;
        raw += red.error.dot(&(&s_inv * &red.error));
        inverses.push((x, s_inv));
    }
    // The unused fifth column keeps the matrix square; a tiny ridge keeps it invertible.
    for i in 0..5 {
        a[(i, i)] += 1e-12 * (1.0 + a[(i, i)]);
    }
    let h = a
        .try_inverse()
        .map(|ai| ai * &b)
        .unwrap_or(DVector::zeros(5));
    let mut rest = 0.0;
    for ((x, s_inv), red) in inverses.iter().zip(&lik.windows) {
        let r = &red.error - x * &h;
        rest += r.dot(&(s_inv * &r));
    }
    Bias {
        mean_error: mean,
        travel_scale: h[0],
        heading_per_m: h[1],
        heading_per_rad: h[2],
        heading_per_braked_m: h[3],
        explained: if raw > 0.0 {
            (1.0 - rest / raw).max(0.0)
        } else {
            0.0
        },
        chi2: (raw - rest).max(0.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::pose3_from_pose2;
    use crate::localize::integrate_arc;

    fn delta(t: f64, l: f64, r: f64) -> OdometryDelta {
        OdometryDelta {
            t,
            dt: 0.01,
            left_m: l,
            right_m: r,
            brake_left: 0.0,
            brake_right: 0.0,
        }
    }

    #[test]
    fn brakes_hold_from_their_command_on() {
        let mut d: Vec<OdometryDelta> = (1..=4)
            .map(|k| delta(k as f64 * 0.01, 0.01, 0.01))
            .collect();
        let c = |t, left| BrakeCommand {
            t,
            left,
            right: 0.0,
        };
        with_brakes(&mut d, &[c(0.01, 0.5), c(0.025, 1.0)]);
        let duty: Vec<f64> = d.iter().map(|d| d.brake_left).collect();
        // Deltas start at 0, 0.01, 0.02, 0.03: the command in force at each start.
        assert_eq!(duty, vec![0.0, 0.5, 0.5, 1.0]);
    }

    #[test]
    fn the_covariance_is_linear_in_the_parameters_and_a_gap_ends_a_window() {
        let theta = [0.003, 0.0005, 0.0002, 0.0004, 0.2];
        let model = MotionModel::new(from_array(theta), 0.64);
        let mut deltas = Vec::new();
        let mut truth = Trajectory::default();
        let mut pose = Pose2::IDENTITY;
        truth.push(0.0, pose3_from_pose2(&pose));
        let mut inc = Increment::default();
        for k in 1..=200 {
            let mut d = delta(k as f64 * 0.01, 0.008, 0.012);
            d.brake_left = 0.7;
            if k == 151 {
                // A rejected reading: this delta starts later than the previous one ended.
                d.dt = 0.005;
            }
            if k <= 100 {
                inc.add(&d, &model);
            }
            pose = integrate_arc(&pose, d.left_m, d.right_m, 0.64);
            truth.push(d.t, pose3_from_pose2(&pose));
            deltas.push(d);
        }
        let options = MotionNoiseOptions::default();
        let (w, still) = windows(&deltas, &truth, 0.64, &options);
        assert_eq!(still, 0);
        // 0-1 s, 1-1.5 s (cut by the gap), 1.505-2 s.
        let spans: Vec<(f64, f64)> = w.iter().map(|w| (w.t0, w.t1)).collect();
        assert_eq!(w.len(), 3, "{spans:?}");
        assert!(
            (w[1].t1 - 1.5).abs() < 1e-9 && (w[2].t0 - 1.505).abs() < 1e-9,
            "{spans:?}"
        );
        let mut sigma = Matrix3::zeros();
        for (c, t) in w[0].parts.iter().zip(theta) {
            sigma += c * t;
        }
        assert!((sigma - inc.covariance).norm() < 1e-12 * inc.covariance.norm());
        // The truth is the odometry here: zero error.
        assert!(w[0].error.norm() < 1e-9, "{}", w[0].error);
    }
}
