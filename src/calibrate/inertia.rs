//! Moment of inertia from a bifilar pendulum (thesis ch. 6.1, eq. 6.1 with the right cable
//! offset).
//!
//! The walker hangs level from two vertical cables of length `L`, each at distance `b` from the
//! vertical axis through the centre of mass (`b` = half the distance between the cables). Turned by
//! `theta`, each cable's lower end moves on an arc `b theta` and the walker rises by
//! `z = L - sqrt(L^2 - 4 b^2 sin^2(theta/2)) ~ b^2 theta^2 / (2 L)`; the potential `m g z` makes
//! a harmonic oscillator with `omega^2 = m g b^2 / (I L)`, hence
//!
//! ```text
//! I = m g T^2 b^2 / (4 pi^2 L)
//! ```
//!
//! The thesis put the full spacing in for `b`, which makes its 8.69 kg m^2 four times too large.
//! The pendulum measures the inertia about the axis through the centre of mass; walker.toml wants
//! it about the rear-axle midpoint, which adds `m d^2` for a centre of mass `d` away from it
//! (`axis_offset_m`, zero when the centre of mass is taken on the axle as in the thesis).

use super::lm::{levenberg_marquardt, t_quantile_975, FitStatus, LmError, LmOptions, Problem};
use crate::geometry::GRAVITY_M_PER_S2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::Serialize;
use std::f64::consts::PI;
use std::path::Path;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum InertiaError {
    #[error("inertia: {name} must be {expected}, found {value}")]
    InvalidParameter {
        name: &'static str,
        expected: &'static str,
        value: f64,
    },
    #[error("inertia: no periods given")]
    NoPeriods,
    #[error("{file}:{line}: {message}")]
    Recording {
        file: String,
        line: usize,
        message: String,
    },
    #[error("{file}: {message}")]
    RecordingFile { file: String, message: String },
    #[error("oscillation: {found} samples, at least {need} needed")]
    TooFewSamples { found: usize, need: usize },
    #[error("oscillation: sample {index} is not finite")]
    NotFinite { index: usize },
    #[error(
        "oscillation: time goes backwards (or repeats) at sample {index}: {t} s after {previous} s"
    )]
    TimeNotIncreasing { index: usize, t: f64, previous: f64 },
    #[error("oscillation: {0}")]
    NoOscillation(String),
    #[error("oscillation fit: {0}")]
    Fit(#[from] LmError),
}

/// Eq. 6.1 with `b` the distance of each cable from the axis.
pub fn bifilar_inertia(mass_kg: f64, period_s: f64, cable_offset_m: f64, length_m: f64) -> f64 {
    mass_kg * GRAVITY_M_PER_S2 * period_s.powi(2) * cable_offset_m.powi(2)
        / (4.0 * PI * PI * length_m)
}

/// The measured pendulum and the stated errors of each measurement (one standard deviation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PendulumSetup {
    pub mass_kg: f64,
    pub cable_length_m: f64,
    /// Distance between the two cables (each hangs half of it from the axis).
    pub cable_spacing_m: f64,
    pub mass_error_kg: f64,
    pub length_error_m: f64,
    pub spacing_error_m: f64,
    /// Error of each period not visible in their spread (stopwatch reaction, counting) (s).
    pub period_error_s: f64,
    /// Distance from the centre of mass to the axis walker.toml wants (the rear-axle midpoint).
    pub axis_offset_m: f64,
}

impl PendulumSetup {
    /// Thesis ch. 6.1: 31.5 kg, 0.65 m cables 0.445 m apart, with modest default errors.
    pub fn thesis() -> Self {
        PendulumSetup {
            mass_kg: 31.5,
            cable_length_m: 0.65,
            cable_spacing_m: 0.445,
            mass_error_kg: DEFAULT_MASS_ERROR_KG,
            length_error_m: DEFAULT_LENGTH_ERROR_M,
            spacing_error_m: DEFAULT_SPACING_ERROR_M,
            period_error_s: DEFAULT_PERIOD_ERROR_S,
            axis_offset_m: 0.0,
        }
    }

    fn validate(&self) -> Result<(), InertiaError> {
        for (name, v) in [
            ("mass", self.mass_kg),
            ("cable length", self.cable_length_m),
            ("cable spacing", self.cable_spacing_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(InertiaError::InvalidParameter {
                    name,
                    expected: "positive and finite",
                    value: v,
                });
            }
        }
        for (name, v) in [
            ("mass error", self.mass_error_kg),
            ("length error", self.length_error_m),
            ("spacing error", self.spacing_error_m),
            ("period error", self.period_error_s),
            ("axis offset", self.axis_offset_m),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(InertiaError::InvalidParameter {
                    name,
                    expected: "non-negative and finite",
                    value: v,
                });
            }
        }
        if self.cable_spacing_m >= 2.0 * self.cable_length_m {
            return Err(InertiaError::InvalidParameter {
                name: "cable spacing",
                expected: "less than twice the cable length",
                value: self.cable_spacing_m,
            });
        }
        Ok(())
    }
}

pub const DEFAULT_MASS_ERROR_KG: f64 = 0.1;
pub const DEFAULT_LENGTH_ERROR_M: f64 = 0.005;
pub const DEFAULT_SPACING_ERROR_M: f64 = 0.005;
pub const DEFAULT_PERIOD_ERROR_S: f64 = 0.02;

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PeriodInertia {
    pub period_s: f64,
    /// With b = spacing / 2 (right).
    pub inertia: f64,
    /// With b = spacing, as eq. 6.1 was applied in the thesis (4x too large).
    pub thesis_inertia: f64,
}

/// Shares of the variance of the result.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ErrorBudget {
    /// Relative standard deviations (dimensionless) of each contribution to I.
    pub periods_spread: f64,
    pub period_error: f64,
    pub mass: f64,
    pub length: f64,
    pub spacing: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InertiaEstimate {
    /// About the requested axis (kg m^2).
    pub inertia: f64,
    pub inertia_std: f64,
    pub ci95: (f64, f64),
    /// Effective degrees of freedom (Welch-Satterthwaite) of the interval.
    pub dof: f64,
    /// About the axis through the centre of mass (the pendulum's).
    pub inertia_centre_of_mass: f64,
    pub mean_period_s: f64,
    pub per_period: Vec<PeriodInertia>,
    /// The mean of eq. 6.1 with b = full spacing (what Table 6.1 lists).
    pub thesis_inertia: f64,
    pub budget: ErrorBudget,
}

/// The inertia from measured periods: the mean of the per-period values, with the spread's
/// standard error and the stated measurement errors propagated through `I ~ m T^2 b^2 / L`.
pub fn from_periods(
    setup: &PendulumSetup,
    periods: &[f64],
    period_dof: Option<f64>,
) -> Result<InertiaEstimate, InertiaError> {
    setup.validate()?;
    if periods.is_empty() {
        return Err(InertiaError::NoPeriods);
    }
    for &p in periods {
        if !(p.is_finite() && p > 0.0) {
            return Err(InertiaError::InvalidParameter {
                name: "period",
                expected: "positive and finite (s)",
                value: p,
            });
        }
    }
    let b = 0.5 * setup.cable_spacing_m;
    let per: Vec<PeriodInertia> = periods
        .iter()
        .map(|&t| PeriodInertia {
            period_s: t,
            inertia: bifilar_inertia(setup.mass_kg, t, b, setup.cable_length_m),
            thesis_inertia: bifilar_inertia(
                setup.mass_kg,
                t,
                setup.cable_spacing_m,
                setup.cable_length_m,
            ),
        })
        .collect();
    let n = per.len() as f64;
    let mean_i = per.iter().map(|p| p.inertia).sum::<f64>() / n;
    let thesis = per.iter().map(|p| p.thesis_inertia).sum::<f64>() / n;
    let mean_t = periods.iter().sum::<f64>() / n;
    let spread = if per.len() > 1 {
        let var = per
            .iter()
            .map(|p| (p.inertia - mean_i).powi(2))
            .sum::<f64>()
            / (n - 1.0);
        (var / n).sqrt() / mean_i
    } else {
        0.0
    };
    let budget = ErrorBudget {
        periods_spread: spread,
        period_error: 2.0 * setup.period_error_s / mean_t / n.sqrt(),
        mass: setup.mass_error_kg / setup.mass_kg,
        length: setup.length_error_m / setup.cable_length_m,
        // b = spacing / 2: the relative error is the spacing's.
        spacing: 2.0 * setup.spacing_error_m / setup.cable_spacing_m,
    };
    let parts = [
        (budget.periods_spread, period_dof.unwrap_or(n - 1.0)),
        (budget.period_error, f64::INFINITY),
        (budget.mass, f64::INFINITY),
        (budget.length, f64::INFINITY),
        (budget.spacing, f64::INFINITY),
    ];
    let rel2: f64 = parts.iter().map(|(r, _)| r * r).sum();
    let denom: f64 = parts
        .iter()
        .filter(|(r, d)| *r > 0.0 && d.is_finite() && *d > 0.0)
        .map(|(r, d)| r.powi(4) / d)
        .sum();
    let dof = if denom > 0.0 {
        rel2 * rel2 / denom
    } else {
        f64::INFINITY
    };
    let offset = setup.mass_kg * setup.axis_offset_m.powi(2);
    let inertia = mean_i + offset;
    let std = mean_i * rel2.sqrt();
    let t = if dof.is_finite() {
        t_quantile_975(dof)
    } else {
        1.959_964
    };
    Ok(InertiaEstimate {
        inertia,
        inertia_std: std,
        ci95: (inertia - t * std, inertia + t * std),
        dof,
        inertia_centre_of_mass: mean_i,
        mean_period_s: mean_t,
        per_period: per,
        thesis_inertia: thesis,
        budget,
    })
}

/// A damped sinusoid `A e^{-sigma t} cos(omega_d t + phase) + offset` fitted to a recorded yaw
/// angle (or yaw rate: the same period).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct OscillationFit {
    /// The undamped period `2 pi / sqrt(omega_d^2 + sigma^2)`: what eq. 6.1 needs.
    pub period_s: f64,
    pub period_std_s: f64,
    /// The observed (damped) period `2 pi / omega_d`.
    pub damped_period_s: f64,
    /// Amplitude decay rate sigma (1/s).
    pub decay_rate: f64,
    pub amplitude: f64,
    pub samples: usize,
    pub dof: usize,
    pub rms_residual: f64,
    pub status: FitStatus,
}

/// Reads a recording: `time value` per line, `#` comments and blank lines ignored.
pub fn read_recording(path: &Path) -> Result<(Vec<f64>, Vec<f64>), InertiaError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| InertiaError::RecordingFile {
        file: file.clone(),
        message: format!("cannot read: {e}"),
    })?;
    let (mut t, mut y) = (Vec::new(), Vec::new());
    for (i, line) in text.lines().enumerate() {
        let l = line.trim();
        if l.is_empty() || l.starts_with('#') {
            continue;
        }
        let err = |message: String| InertiaError::Recording {
            file: file.clone(),
            line: i + 1,
            message,
        };
        let f: Vec<&str> = l.split_whitespace().collect();
        if f.len() != 2 {
            return Err(err(format!(
                "expected 2 fields (time value), found {}",
                f.len()
            )));
        }
        let parse = |s: &str| -> Result<f64, InertiaError> {
            let v: f64 = s
                .parse()
                .map_err(|_| err(format!("`{s}` is not a number")))?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(err(format!("`{s}` is not finite")))
            }
        };
        let (ti, yi) = (parse(f[0])?, parse(f[1])?);
        if let Some(&prev) = t.last() {
            if ti <= prev {
                return Err(err(format!(
                    "time {ti} s does not increase (previous {prev} s)"
                )));
            }
        }
        t.push(ti);
        y.push(yi);
    }
    if t.is_empty() {
        return Err(InertiaError::RecordingFile {
            file,
            message: "holds no samples".into(),
        });
    }
    Ok((t, y))
}

/// Fits the damped sinusoid. Start values: the period from the zero crossings, amplitude and
/// phase by linear least squares at that frequency.
pub fn fit_oscillation(t: &[f64], y: &[f64]) -> Result<OscillationFit, InertiaError> {
    if t.len() < 20 || y.len() != t.len() {
        return Err(InertiaError::TooFewSamples {
            found: t.len().min(y.len()),
            need: 20,
        });
    }
    for i in 0..t.len() {
        if !(t[i].is_finite() && y[i].is_finite()) {
            return Err(InertiaError::NotFinite { index: i });
        }
        if i > 0 && t[i] <= t[i - 1] {
            return Err(InertiaError::TimeNotIncreasing {
                index: i,
                t: t[i],
                previous: t[i - 1],
            });
        }
    }
    let n = t.len();
    let mean = y.iter().sum::<f64>() / n as f64;
    let amp = y.iter().map(|v| (v - mean).abs()).fold(0.0, f64::max);
    if amp == 0.0 {
        return Err(InertiaError::NoOscillation("the signal is constant".into()));
    }
    // Zero crossings with hysteresis (a tenth of the amplitude) so noise does not count.
    let h = 0.1 * amp;
    let mut crossings = Vec::new();
    let mut state = 0i8;
    for i in 0..n {
        let d = y[i] - mean;
        let s = if d > h {
            1
        } else if d < -h {
            -1
        } else {
            0
        };
        if s != 0 && s != state {
            if state != 0 {
                crossings.push(t[i]);
            }
            state = s;
        }
    }
    if crossings.len() < 3 {
        return Err(InertiaError::NoOscillation(format!(
            "{} half swings found, at least 3 needed (record 2 or more full periods)",
            crossings.len()
        )));
    }
    let half = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    let w0 = PI / half;
    // a cos + b sin + c at w0.
    let m = nalgebra::DMatrix::from_fn(n, 3, |i, j| match j {
        0 => (w0 * (t[i] - t[0])).cos(),
        1 => (w0 * (t[i] - t[0])).sin(),
        _ => 1.0,
    });
    let rhs = nalgebra::DVector::from_column_slice(y);
    let sol = (m.transpose() * &m)
        .lu()
        .solve(&(m.transpose() * rhs))
        .ok_or_else(|| InertiaError::NoOscillation("cannot fit a sinusoid".into()))?;
    let a0 = (sol[0] * sol[0] + sol[1] * sol[1]).sqrt();
    let ph0 = (-sol[1]).atan2(sol[0]);
    let t0 = t[0];
    let res = |p: &[f64]| -> Vec<f64> {
        t.iter()
            .zip(y)
            .map(|(t, y)| {
                let tau = t - t0;
                p[0] * (-p[1] * tau).exp() * (p[2] * tau + p[3]).cos() + p[4] - y
            })
            .collect()
    };
    let fit = levenberg_marquardt(
        &Problem {
            residuals: &res,
            jacobian: None,
        },
        &[a0, 0.0, w0, ph0, sol[2]],
        &LmOptions::default(),
    )?;
    let (sigma, wd) = (fit.params[1], fit.params[2].abs());
    let wn = (wd * wd + sigma * sigma).sqrt();
    let period = 2.0 * PI / wn;
    // Delta method: dT/dwd = -2 pi wd / wn^3, dT/dsigma = -2 pi sigma / wn^3.
    let period_std = match &fit.covariance {
        Some(c) => {
            let g = [-2.0 * PI * sigma / wn.powi(3), -2.0 * PI * wd / wn.powi(3)];
            let v =
                g[0] * g[0] * c[(1, 1)] + 2.0 * g[0] * g[1] * c[(1, 2)] + g[1] * g[1] * c[(2, 2)];
            v.max(0.0).sqrt()
        }
        None => f64::INFINITY,
    };
    Ok(OscillationFit {
        period_s: period,
        period_std_s: period_std,
        damped_period_s: 2.0 * PI / wd,
        decay_rate: sigma,
        amplitude: fit.params[0].abs(),
        samples: n,
        dof: fit.dof,
        rms_residual: (fit.sum_of_squares / n as f64).sqrt(),
        status: fit.status,
    })
}

/// The inertia from a recorded oscillation: the fitted period, its standard error as the
/// "spread" part of the budget, and the stated errors of mass, length and spacing (the stated
/// period error is not used: the fit measures the period).
pub fn from_recording(
    setup: &PendulumSetup,
    t: &[f64],
    y: &[f64],
) -> Result<(InertiaEstimate, OscillationFit), InertiaError> {
    setup.validate()?;
    let osc = fit_oscillation(t, y)?;
    if osc.status != FitStatus::Converged || !osc.period_std_s.is_finite() {
        return Err(InertiaError::NoOscillation(format!(
            "the damped-sinusoid fit is {:?}: no usable period",
            osc.status
        )));
    }
    let mut s = *setup;
    s.period_error_s = 0.0;
    let mut est = from_periods(&s, &[osc.period_s], None)?;
    // The period's own uncertainty from the fit, with its degrees of freedom.
    est.budget.periods_spread = 2.0 * osc.period_std_s / osc.period_s;
    let b = &est.budget;
    let parts = [b.periods_spread, b.mass, b.length, b.spacing];
    let rel2: f64 = parts.iter().map(|r| r * r).sum();
    let dof = if b.periods_spread > 0.0 {
        rel2 * rel2 / (b.periods_spread.powi(4) / osc.dof as f64)
    } else {
        f64::INFINITY
    };
    let std = est.inertia_centre_of_mass * rel2.sqrt();
    let tq = if dof.is_finite() {
        t_quantile_975(dof)
    } else {
        1.959_964
    };
    est.inertia_std = std;
    est.dof = dof;
    est.ci95 = (est.inertia - tq * std, est.inertia + tq * std);
    Ok((est, osc))
}

/// A simulated bifilar pendulum: the exact two-cable geometry (the body rises by
/// `L - sqrt(L^2 - 4 b^2 sin^2(theta/2))` as it turns), light viscous damping, integrated with
/// RK4 at 0.1 ms; the yaw angle recorded at `rate_hz` with Gaussian noise (seeded).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BifilarSim {
    pub inertia_kg_m2: f64,
    pub mass_kg: f64,
    pub cable_length_m: f64,
    /// Distance of each cable from the axis.
    pub cable_offset_m: f64,
    pub amplitude_rad: f64,
    /// Viscous yaw damping (N m s/rad), air and cable twist.
    pub damping_n_m_s: f64,
    pub duration_s: f64,
    pub rate_hz: f64,
    pub noise_rad: f64,
}

pub fn simulate_bifilar(sim: &BifilarSim, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let (ii, m, l, b, c) = (
        sim.inertia_kg_m2,
        sim.mass_kg,
        sim.cable_length_m,
        sim.cable_offset_m,
        sim.damping_n_m_s,
    );
    let g = GRAVITY_M_PER_S2;
    let accel = |th: f64, w: f64| -> f64 {
        let q = (l * l - 2.0 * b * b * (1.0 - th.cos())).max(1e-12);
        let sq = q.sqrt();
        let z1 = b * b * th.sin() / sq;
        let z2 = b * b * th.cos() / sq - b.powi(4) * th.sin().powi(2) / (q * sq);
        -(m * z1 * z2 * w * w + m * g * z1 + c * w) / (ii + m * z1 * z1)
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, sim.noise_rad.max(0.0)).expect("finite sd");
    let h = 1e-4;
    let per_sample = ((1.0 / sim.rate_hz) / h).round().max(1.0) as usize;
    let samples = (sim.duration_s * sim.rate_hz) as usize;
    let (mut th, mut w) = (sim.amplitude_rad, 0.0);
    let (mut ts, mut ys) = (Vec::with_capacity(samples), Vec::with_capacity(samples));
    for k in 0..samples {
        ts.push(k as f64 * per_sample as f64 * h);
        ys.push(th + noise.sample(&mut rng));
        for _ in 0..per_sample {
            let (k1t, k1w) = (w, accel(th, w));
            let (k2t, k2w) = (
                w + 0.5 * h * k1w,
                accel(th + 0.5 * h * k1t, w + 0.5 * h * k1w),
            );
            let (k3t, k3w) = (
                w + 0.5 * h * k2w,
                accel(th + 0.5 * h * k2t, w + 0.5 * h * k2w),
            );
            let (k4t, k4w) = (w + h * k3w, accel(th + h * k3t, w + h * k3w));
            th += h / 6.0 * (k1t + 2.0 * k2t + 2.0 * k3t + k4t);
            w += h / 6.0 * (k1w + 2.0 * k2w + 2.0 * k3w + k4w);
        }
    }
    (ts, ys)
}

/// Writes a recording in the format [`read_recording`] reads.
pub fn write_recording(path: &Path, t: &[f64], y: &[f64], header: &str) -> std::io::Result<()> {
    let mut s = String::new();
    for l in header.lines() {
        s.push_str("# ");
        s.push_str(l);
        s.push('\n');
    }
    s.push_str("# time_s yaw_rad\n");
    for (t, y) in t.iter().zip(y) {
        s.push_str(&format!("{t:.4} {y:.6}\n"));
    }
    std::fs::write(path, s)
}

#[cfg(test)]
mod tests {
    use super::*;

    const THESIS_PERIODS: [f64; 3] = [20.0 / 11.0, 2.0, 20.0 / 10.5];

    #[test]
    fn eq_6_1_as_printed_reproduces_table_6_1() {
        // Table 6.1: 7.88, 9.54, 8.65 kg m^2 with b = 0.445 m (the full spacing).
        for (t, expected) in THESIS_PERIODS.iter().zip([7.88, 9.54, 8.65]) {
            let i = bifilar_inertia(31.5, *t, 0.445, 0.65);
            assert!((i - expected).abs() < 0.006, "{t}: {i}");
        }
        let est = from_periods(&PendulumSetup::thesis(), &THESIS_PERIODS, None).unwrap();
        assert!((est.thesis_inertia - 8.69).abs() < 0.01);
        for p in &est.per_period {
            assert!((p.inertia * 4.0 - p.thesis_inertia).abs() < 1e-12);
        }
        // The right offset (b = 0.2225 m): a quarter, 1.97 / 2.39 / 2.16, mean 2.17.
        assert!((est.inertia - 2.17).abs() < 0.01, "{}", est.inertia);
        assert!(est.ci95.0 < 2.17 && 2.17 < est.ci95.1);
        // Uncertainty: the spread of three periods dominates (sd of the three / sqrt 3 ~ 5%).
        assert!(est.budget.periods_spread > est.budget.mass);
        assert!(
            est.inertia_std > 0.05 && est.inertia_std < 0.3,
            "{}",
            est.inertia_std
        );
    }

    #[test]
    fn the_error_budget_propagates_each_measurement() {
        let s = PendulumSetup {
            mass_kg: 20.0,
            cable_length_m: 1.0,
            cable_spacing_m: 0.5,
            mass_error_kg: 0.2,
            length_error_m: 0.0,
            spacing_error_m: 0.0,
            period_error_s: 0.0,
            axis_offset_m: 0.0,
        };
        let e = from_periods(&s, &[2.0], None).unwrap();
        // 1% mass error -> 1% inertia error; nothing else contributes.
        assert!((e.inertia_std / e.inertia - 0.01).abs() < 1e-12);
        let s2 = PendulumSetup {
            mass_error_kg: 0.0,
            spacing_error_m: 0.005,
            ..s
        };
        // 1% spacing error -> 2% (b squared).
        let e = from_periods(&s2, &[2.0], None).unwrap();
        assert!((e.inertia_std / e.inertia - 0.02).abs() < 1e-12);
        // Axis offset: parallel axes.
        let s3 = PendulumSetup {
            axis_offset_m: 0.1,
            ..s
        };
        let e3 = from_periods(&s3, &[2.0], None).unwrap();
        assert!((e3.inertia - e3.inertia_centre_of_mass - 20.0 * 0.01).abs() < 1e-12);
    }

    #[test]
    fn bad_pendulum_inputs_are_errors() {
        let s = PendulumSetup::thesis();
        assert!(matches!(
            from_periods(&s, &[], None),
            Err(InertiaError::NoPeriods)
        ));
        assert!(from_periods(&s, &[f64::NAN], None).is_err());
        assert!(from_periods(&s, &[-1.0], None).is_err());
        let bad = PendulumSetup {
            cable_length_m: 0.0,
            ..s
        };
        assert!(from_periods(&bad, &[2.0], None).is_err());
        let t: Vec<f64> = (0..100).map(|i| i as f64 * 0.01).collect();
        assert!(matches!(
            fit_oscillation(&t, &vec![0.0; 100]),
            Err(InertiaError::NoOscillation(_))
        ));
        assert!(matches!(
            fit_oscillation(&t[..5], &t[..5]),
            Err(InertiaError::TooFewSamples { .. })
        ));
        // A ramp never oscillates.
        assert!(matches!(
            fit_oscillation(&t, &t),
            Err(InertiaError::NoOscillation(_))
        ));
    }

    #[test]
    fn a_simulated_pendulum_is_recovered_through_its_recording() {
        let truth = 2.17;
        let sim = BifilarSim {
            inertia_kg_m2: truth,
            mass_kg: 31.5,
            cable_length_m: 0.65,
            cable_offset_m: 0.2225,
            amplitude_rad: 0.1,
            damping_n_m_s: 0.02,
            duration_s: 20.0,
            rate_hz: 100.0,
            noise_rad: 0.002,
        };
        let (t, y) = simulate_bifilar(&sim, 7);
        let osc = fit_oscillation(&t, &y).unwrap();
        // Small-angle period sqrt(I L / (m g b^2)) * 2 pi; the finite amplitude lengthens it a
        // little (order theta^2 / 16).
        let t_small =
            2.0 * PI * (truth * 0.65 / (31.5 * GRAVITY_M_PER_S2 * 0.2225f64.powi(2))).sqrt();
        assert!(
            (osc.period_s / t_small - 1.0).abs() < 2e-3,
            "{} {}",
            osc.period_s,
            t_small
        );
        let setup = PendulumSetup {
            mass_kg: 31.5,
            cable_length_m: 0.65,
            cable_spacing_m: 0.445,
            mass_error_kg: 0.05,
            length_error_m: 0.002,
            spacing_error_m: 0.002,
            period_error_s: 0.0,
            axis_offset_m: 0.0,
        };
        let (est, _) = from_recording(&setup, &t, &y).unwrap();
        assert!(est.ci95.0 < truth && truth < est.ci95.1, "{est:?}");
        assert!((est.inertia - truth).abs() < 0.01, "{}", est.inertia);
    }
}
