//! The brakes' PWM -> torque curve from measured pairs (`rollator calibrate brakes`).
//!
//! A magnetic particle brake's torque is close to linear in coil current, with a drag at zero
//! current and a slight hysteresis: less torque while the current rises than while it falls
//! (thesis ch. 3.3). The model, the same as the simulator's (`sim::brakes`):
//!
//! `T = drag + slope * duty + s * h / 2`, with `s = -1` on the rising branch, `+1` on the falling
//! one, `0` when the branch is not known, and `h` the hysteresis width.
//!
//! It is linear in `(drag, slope, h)`, so ordinary least squares gives the answer and its
//! covariance `s^2 (X^T X)^-1` exactly; the 95% intervals use Student's t. Two points of a sweep
//! are not on the branch their label suggests, and are fitted as what they are: a rising point at
//! duty 0 (starting released) is the drag itself, and the top of a sweep belongs to the rising
//! branch until the current has come down (label it `up`).

use crate::calibrate::lm::t_quantile_975;
use crate::config::BrakeCalibration;
use nalgebra::{DMatrix, DVector};

/// Which way the current was going when a pair was measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Branch {
    Rising,
    Falling,
    Unknown,
}

/// One measured pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BrakePoint {
    /// PWM duty, 0 = off, 1 = full.
    pub duty: f64,
    pub torque_n_m: f64,
    pub branch: Branch,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum BrakeCalError {
    #[error("{source_name} line {line}: {message}")]
    Parse {
        source_name: String,
        line: usize,
        message: String,
    },
    #[error("{needed} measured pairs at distinct duties are needed for this fit, got {got}")]
    TooFewPoints { needed: usize, got: usize },
    #[error(
        "all pairs are at one duty ({duty}): the slope cannot be found; measure across 0-100%"
    )]
    OneDuty { duty: f64 },
    #[error("the torque does not grow with the duty (slope {slope:.4} N m per 100%): wrong columns, or the brake is not powered")]
    NoSlope { slope: f64 },
}

/// A value and its uncertainty.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Estimate {
    pub value: f64,
    pub std: f64,
    /// Half-width of the 95% confidence interval.
    pub ci95: f64,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BrakeFit {
    /// Torque at 0% (N m).
    pub drag_n_m: Estimate,
    /// Torque gained from 0% to 100% duty (N m).
    pub slope_n_m: Estimate,
    /// Falling minus rising branch (N m); `None` when the pairs carry no branch labels.
    pub hysteresis_n_m: Option<Estimate>,
    /// Standard deviation of the residuals (N m).
    pub residual_sd_n_m: f64,
    pub points: usize,
    pub dof: usize,
    /// Largest |residual| / residual sd: a large value points at a bad pair.
    pub worst_residual_sigma: f64,
}

impl BrakeFit {
    /// The torque the fit predicts on the static curve.
    pub fn torque_for_duty(&self, duty: f64) -> f64 {
        self.drag_n_m.value + self.slope_n_m.value * duty
    }
}

/// Reads pairs, one per line: `pwm torque_n_m [up|down]` (or the duty in 0..1 with
/// `pwm_steps = None`), separated by spaces, tabs or commas; `#` starts a comment.
pub fn read_pairs(
    text: &str,
    source_name: &str,
    pwm_steps: Option<u32>,
) -> Result<Vec<BrakePoint>, BrakeCalError> {
    let mut points = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let err = |message: String| BrakeCalError::Parse {
            source_name: source_name.to_string(),
            line: i + 1,
            message,
        };
        let fields: Vec<&str> = line
            .split(|c: char| c == ',' || c.is_whitespace())
            .filter(|f| !f.is_empty())
            .collect();
        if !(2..=3).contains(&fields.len()) {
            return Err(err(format!(
                "expected `{} torque_n_m [up|down]`, got {} fields",
                if pwm_steps.is_some() { "pwm" } else { "duty" },
                fields.len()
            )));
        }
        let number = |f: &str, what: &str| -> Result<f64, BrakeCalError> {
            f.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| err(format!("{what} `{f}` is not a finite number")))
        };
        let x = number(fields[0], "the first column")?;
        let duty = match pwm_steps {
            Some(steps) => {
                if !(0.0..=steps as f64).contains(&x) {
                    return Err(err(format!("PWM {x} is outside 0..{steps}")));
                }
                x / steps as f64
            }
            None => {
                if !(0.0..=1.0).contains(&x) {
                    return Err(err(format!("duty {x} is outside 0..1")));
                }
                x
            }
        };
        let torque_n_m = number(fields[1], "the torque")?;
        if torque_n_m < 0.0 {
            return Err(err(format!(
                "a brake torque cannot be negative ({torque_n_m})"
            )));
        }
        let branch = match fields.get(2).map(|s| s.to_ascii_lowercase()) {
            None => Branch::Unknown,
            Some(s) if s == "up" || s == "rising" => Branch::Rising,
            Some(s) if s == "down" || s == "falling" => Branch::Falling,
            Some(s) => return Err(err(format!("branch `{s}`: expected up or down"))),
        };
        points.push(BrakePoint {
            duty,
            torque_n_m,
            branch,
        });
    }
    Ok(points)
}

/// Fits the curve (with the hysteresis when both branches are labelled).
pub fn fit(points: &[BrakePoint]) -> Result<BrakeFit, BrakeCalError> {
    let labelled = points.iter().any(|p| p.branch == Branch::Rising)
        && points.iter().any(|p| p.branch == Branch::Falling);
    let params = if labelled { 3 } else { 2 };
    // One more point than parameters, so that the scatter (hence the uncertainty) is measured.
    if points.len() < params + 1 {
        return Err(BrakeCalError::TooFewPoints {
            needed: params + 1,
            got: points.len(),
        });
    }
    let (lo, hi) = points.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| {
        (lo.min(p.duty), hi.max(p.duty))
    });
    if hi - lo < 1e-9 {
        return Err(BrakeCalError::OneDuty { duty: lo });
    }
    let n = points.len();
    let x = DMatrix::from_fn(n, params, |i, j| {
        let p = &points[i];
        match j {
            0 => 1.0,
            1 => p.duty,
            _ => match p.branch {
                Branch::Rising if p.duty > 0.0 => -0.5,
                Branch::Falling => 0.5,
                _ => 0.0,
            },
        }
    });
    let y = DVector::from_iterator(n, points.iter().map(|p| p.torque_n_m));
    let xtx = x.transpose() * &x;
    let Some(inv) = xtx.clone().try_inverse() else {
        return Err(BrakeCalError::TooFewPoints {
            needed: params + 1,
            got: n,
        });
    };
    let beta = &inv * x.transpose() * &y;
    let residuals = &y - &x * &beta;
    let dof = n - params;
    let s2 = residuals.norm_squared() / dof as f64;
    let t = t_quantile_975(dof as f64);
    let estimate = |j: usize| {
        let std = (s2 * inv[(j, j)]).max(0.0).sqrt();
        Estimate {
            value: beta[j],
            std,
            ci95: t * std,
        }
    };
    let slope = estimate(1);
    if slope.value <= 0.0 {
        return Err(BrakeCalError::NoSlope { slope: slope.value });
    }
    let sd = s2.sqrt();
    let worst = residuals.iter().fold(0.0f64, |m, r| m.max(r.abs()));
    Ok(BrakeFit {
        drag_n_m: estimate(0),
        slope_n_m: slope,
        hysteresis_n_m: labelled.then(|| estimate(2)),
        residual_sd_n_m: sd,
        points: n,
        dof,
        worst_residual_sigma: if sd > 0.0 { worst / sd } else { 0.0 },
    })
}

/// `base` with the fitted curve (and hysteresis, when fitted); the rating, the response time and
/// the PWM resolution are kept.
pub fn calibration(fit: &BrakeFit, base: &BrakeCalibration) -> BrakeCalibration {
    let drag = fit.drag_n_m.value.max(0.0);
    BrakeCalibration {
        curve_duty: vec![0.0, 1.0],
        curve_torque_n_m: vec![drag, drag + fit.slope_n_m.value],
        hysteresis_n_m: fit
            .hysteresis_n_m
            .map_or(base.hysteresis_n_m, |h| h.value.max(0.0)),
        ..base.clone()
    }
}
