//! D and D_phi from driven runs (thesis ch. 6.2, second method, corrected): the walker pushed by
//! a known constant force (the thesis's drive wheel between the rear wheels: the same force at
//! both handles) with both brakes at fixed settings, until its speed and turn rate settle.
//!
//! In equilibrium, with both rear wheels rolling forward (eqs. 5.7/5.9 corrected, as in
//! `WalkerSim::steady_state`):
//!
//! ```text
//! D v         = F_L + F_R - F_bL - F_bR - F_rolling
//! D_phi omega = r_b [alpha (F_R - F_L) - (F_bR - F_bL)]
//! ```
//!
//! with the brake forces at the floor `F_b = T / r_wheel` (the thesis's code used `T r_b`, mixing
//! forces and torques). Each run gives one `(v, omega)`; `D` (and the rolling resistance, unless
//! fixed) and `D_phi` follow by least squares across runs, residuals in the measured speeds.
//!
//! # The steady speeds of one run
//! From a constant force the speed approaches its equilibrium exponentially,
//! `v(t) = v_ss + (v_1 - v_ss) e^{-D t / m}` (both wheels rolling, so the Coulomb terms are
//! constant): the distance `s(t) = s0 + v_ss t + (v_1 - v_ss)(1 - e^{-k t}) / k` is fitted to the
//! encoder travel from 1 s after the walker starts moving, so a run need not be fully settled
//! (m/D is about 8 s). When it is settled (k undetermined), a straight line through the second
//! half of the window gives `v_ss`. The same for the heading and `omega_ss`.

use super::damping::{windowed_rate, DampingError, Estimate, WheelTrace};
use super::lm::{levenberg_marquardt, FitStatus, LmError, LmOptions, Problem};
use crate::config::{parse_toml_with, BrakeCalibration, ConfigError, Validate, Validator};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum SteadyError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Trace(#[from] DampingError),
    #[error("{run}: {message}")]
    Run { run: String, message: String },
    #[error("{what}: {source}")]
    Fit {
        what: String,
        #[source]
        source: LmError,
    },
    #[error("steady state: {0}")]
    TooFewRuns(String),
    #[error("simulation: {0}")]
    Simulation(String),
}

/// One run of the run list (`runs.toml`, `[[run]]` tables).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    /// The recorded dataset directory, relative to the run list.
    pub dataset: PathBuf,
    /// Total forward force of the drive (N), split equally between the handles.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub force_n: Option<f64>,
    /// Or each handle's force (N), both given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub left_force_n: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub right_force_n: Option<f64>,
    /// Brake command as PWM (0..=pwm_steps of brakes.toml), converted by the brake curve ...
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub left_pwm: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub right_pwm: Option<u32>,
    /// ... or as a measured torque (N m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub left_torque_n_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub right_torque_n_m: Option<f64>,
    /// The part of the recording to use, [from, to] in the recording's seconds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub window_s: Option<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub notes: Option<String>,
}

/// `runs.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunList {
    pub run: Vec<RunSpec>,
}

impl Validate for RunList {
    fn validate(&self, v: &mut Validator) {
        v.check(!self.run.is_empty(), "run", "at least one [[run]]", 0);
        for (i, r) in self.run.iter().enumerate() {
            v.section(&format!("run[{i}]"), |v| {
                match (r.force_n, r.left_force_n, r.right_force_n) {
                    (Some(f), None, None) => {
                        v.check(f.is_finite(), "force_n", "a finite force (N)", f)
                    }
                    (None, Some(l), Some(rr)) => {
                        v.check(l.is_finite(), "left_force_n", "a finite force (N)", l);
                        v.check(rr.is_finite(), "right_force_n", "a finite force (N)", rr);
                    }
                    _ => v.check(
                        false,
                        "force_n",
                        "either force_n, or both left_force_n and right_force_n",
                        "another combination",
                    ),
                }
                for (side, pwm, torque) in [
                    ("left", r.left_pwm, r.left_torque_n_m),
                    ("right", r.right_pwm, r.right_torque_n_m),
                ] {
                    match (pwm, torque) {
                        (Some(_), None) => {}
                        (None, Some(t)) => {
                            v.non_negative(&format!("{side}_torque_n_m"), t);
                        }
                        _ => v.check(
                            false,
                            &format!("{side}_pwm"),
                            &format!("exactly one of {side}_pwm and {side}_torque_n_m"),
                            if pwm.is_some() { "both" } else { "neither" },
                        ),
                    }
                }
                if let Some([a, b]) = r.window_s {
                    v.check(
                        a.is_finite() && b.is_finite() && b > a,
                        "window_s",
                        "[from, to] with to > from",
                        format!("[{a}, {b}]"),
                    );
                }
            });
        }
    }
}

/// `run[2].force_n` -> the line of `force_n` after the third `[[run]]`.
fn line_of_run_key(text: &str, key: &str) -> Option<usize> {
    let rest = key.strip_prefix("run[")?;
    let (idx, field) = rest.split_once(']')?;
    let idx: usize = idx.parse().ok()?;
    let field = field.trim_start_matches('.');
    let mut seen = 0usize;
    let mut start = None;
    for (i, l) in text.lines().enumerate() {
        if l.trim() == "[[run]]" {
            if seen == idx {
                start = Some(i);
            } else if start.is_some() {
                break;
            }
            seen += 1;
            continue;
        }
        if let Some(s) = start {
            if field.is_empty() {
                return Some(s + 1);
            }
            if let Some((k, _)) = l.split_once('=') {
                if k.trim() == field {
                    return Some(i + 1);
                }
            }
        }
    }
    start.map(|s| s + 1)
}

impl RunList {
    pub fn parse(file: &Path, text: &str) -> Result<RunList, ConfigError> {
        parse_toml_with(file, text, line_of_run_key)
    }

    pub fn load(file: &Path) -> Result<RunList, ConfigError> {
        let text = std::fs::read_to_string(file).map_err(|e| {
            ConfigError::single(file, "", None, format!("cannot read the file: {e}"))
        })?;
        Self::parse(file, &text)
    }
}

/// A run with its forces resolved: handle forces (N), brake torques (N m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RunForces {
    pub left_force_n: f64,
    pub right_force_n: f64,
    pub left_brake_torque_n_m: f64,
    pub right_brake_torque_n_m: f64,
}

impl RunSpec {
    /// Forces and torques, PWM through the brake curve. `file` and `index` name the run in errors.
    pub fn forces(
        &self,
        file: &Path,
        text: &str,
        index: usize,
        brakes: &BrakeCalibration,
    ) -> Result<RunForces, ConfigError> {
        let (l, r) = match (self.force_n, self.left_force_n, self.right_force_n) {
            (Some(f), _, _) => (0.5 * f, 0.5 * f),
            (None, Some(l), Some(r)) => (l, r),
            _ => {
                let key = format!("run[{index}].force_n");
                return Err(ConfigError::single(
                    file,
                    &key,
                    line_of_run_key(text, &key),
                    "missing: give force_n, or left_force_n and right_force_n",
                ));
            }
        };
        let torque = |side: &str, pwm: Option<u32>, t: Option<f64>| -> Result<f64, ConfigError> {
            match (pwm, t) {
                (_, Some(t)) => Ok(t),
                (Some(p), None) => {
                    if p > brakes.pwm_steps {
                        let key = format!("run[{index}].{side}_pwm");
                        return Err(ConfigError::single(
                            file,
                            &key,
                            line_of_run_key(text, &key),
                            format!(
                                "expected a PWM in 0..={} (brakes.toml pwm_steps), found {p}",
                                brakes.pwm_steps
                            ),
                        ));
                    }
                    Ok(brakes.torque_for_duty(p as f64 / brakes.pwm_steps as f64))
                }
                (None, None) => {
                    let key = format!("run[{index}].{side}_pwm");
                    Err(ConfigError::single(
                        file,
                        &key,
                        line_of_run_key(text, &key),
                        format!("missing: give {side}_pwm or {side}_torque_n_m"),
                    ))
                }
            }
        };
        Ok(RunForces {
            left_force_n: l,
            right_force_n: r,
            left_brake_torque_n_m: torque("left", self.left_pwm, self.left_torque_n_m)?,
            right_brake_torque_n_m: torque("right", self.right_pwm, self.right_torque_n_m)?,
        })
    }
}

/// The settled speeds of one run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SteadySpeeds {
    pub v_m_per_s: Estimate,
    pub omega_rad_per_s: Estimate,
    pub t_from: f64,
    pub t_to: f64,
    /// "exponential approach" or "straight line (settled)", for v and for omega.
    pub v_method: &'static str,
    pub omega_method: &'static str,
    /// Time constant of the approach of v (s), when it was determined: m / D.
    pub time_constant_s: Option<f64>,
}

const MOVING_M_PER_S: f64 = 0.03;

/// The steady speed of one signal (distance or heading) over `[t_from, t_to]`.
fn steady_rate(
    what: &str,
    t: &[f64],
    y: &[f64],
) -> Result<(Estimate, &'static str, Option<f64>), SteadyError> {
    let n = t.len();
    if n < 20 {
        return Err(SteadyError::Run {
            run: what.into(),
            message: format!("{n} samples in the steady window, at least 20 needed"),
        });
    }
    let fit_err = |e| SteadyError::Fit {
        what: what.into(),
        source: e,
    };
    let t0 = t[0];
    let v = windowed_rate(t, y, 0.5);
    let v_end = v[n - 1];
    let v_start = v[0];
    let dur = t[n - 1] - t0;
    let res = |p: &[f64]| -> Vec<f64> {
        t.iter()
            .zip(y)
            .map(|(t, y)| {
                let tau = t - t0;
                let k = p[3];
                let g = if (k * tau).abs() < 1e-8 {
                    tau * (1.0 - 0.5 * k * tau)
                } else {
                    -(-k * tau).exp_m1() / k
                };
                p[0] + p[1] * tau + (p[2] - p[1]) * g - y
            })
            .collect()
    };
    let mut best = None;
    for k0 in [0.5 / dur, 3.0 / dur] {
        let f = levenberg_marquardt(
            &Problem {
                residuals: &res,
                jacobian: None,
            },
            &[y[0], v_end, v_start, k0],
            &LmOptions::default(),
        )
        .map_err(fit_err)?;
        if best
            .as_ref()
            .is_none_or(|b: &super::lm::LmFit| f.sum_of_squares < b.sum_of_squares)
        {
            best = Some(f);
        }
    }
    let f = best.expect("two starts").corrected_for_autocorrelation();
    let k = f.params[3];
    let k_ok = f.status == FitStatus::Converged
        && f.ci95[3].0 > 0.0
        && k * dur > 0.2
        && f.std_errors[1].is_finite();
    if k_ok {
        return Ok((
            Estimate::from_fit(&f, 1, 1.0),
            "exponential approach",
            Some(1.0 / k),
        ));
    }
    // Settled (or no exponential to be seen): a straight line through the second half.
    let half = n / 2;
    let (ts, ys) = (&t[half..], &y[half..]);
    let res = |p: &[f64]| -> Vec<f64> {
        ts.iter()
            .zip(ys)
            .map(|(t, y)| p[0] + p[1] * (t - ts[0]) - y)
            .collect()
    };
    let f = levenberg_marquardt(
        &Problem {
            residuals: &res,
            jacobian: None,
        },
        &[ys[0], v_end],
        &LmOptions::default(),
    )
    .map_err(fit_err)?
    .corrected_for_autocorrelation();
    Ok((
        Estimate::from_fit(&f, 1, 1.0),
        "straight line (settled)",
        None,
    ))
}

/// The settled v and omega of one run: from 1 s after the walker starts moving to the end of the
/// motion (or the given window).
pub fn steady_speeds(
    what: &str,
    trace: &WheelTrace,
    track_m: f64,
    window: Option<(f64, f64)>,
) -> Result<SteadySpeeds, SteadyError> {
    let t = &trace.t;
    let dist = trace.distance();
    let head = trace.heading(track_m);
    let (a, b) = match window {
        Some(w) => w,
        None => {
            let v = windowed_rate(t, &dist, 0.1);
            let w = windowed_rate(t, &head, 0.1);
            let moving: Vec<usize> = (0..t.len())
                .filter(|&i| v[i].abs().max(0.5 * track_m * w[i].abs()) > MOVING_M_PER_S)
                .collect();
            let (Some(&first), Some(&last)) = (moving.first(), moving.last()) else {
                return Err(SteadyError::Run {
                    run: what.into(),
                    message: format!(
                        "the walker never moves (no wheel faster than {MOVING_M_PER_S} m/s)"
                    ),
                });
            };
            (t[first] + 1.0, t[last] - 0.2)
        }
    };
    let idx: Vec<usize> = (0..t.len()).filter(|&i| t[i] >= a && t[i] <= b).collect();
    if idx.len() < 20 || b - a < 2.0 {
        return Err(SteadyError::Run {
            run: what.into(),
            message: format!(
                "the steady window {a:.2}-{b:.2} s holds {} samples; at least 2 s and 20 samples are needed",
                idx.len()
            ),
        });
    }
    let ts: Vec<f64> = idx.iter().map(|&i| t[i]).collect();
    let ds: Vec<f64> = idx.iter().map(|&i| dist[i]).collect();
    let hs: Vec<f64> = idx.iter().map(|&i| head[i]).collect();
    let (v, vm, tau) = steady_rate(&format!("{what} (speed)"), &ts, &ds)?;
    let (w, wm, _) = steady_rate(&format!("{what} (turn rate)"), &ts, &hs)?;
    if v.value <= MOVING_M_PER_S {
        return Err(SteadyError::Run {
            run: what.into(),
            message: format!(
                "the steady speed {:.4} m/s is not forward motion: the force does not overcome the brakes",
                v.value
            ),
        });
    }
    Ok(SteadySpeeds {
        v_m_per_s: v,
        omega_rad_per_s: w,
        t_from: a,
        t_to: b,
        v_method: vm,
        omega_method: wm,
        time_constant_s: tau,
    })
}

/// The walker's geometry the equations need.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SteadyGeometry {
    pub brake_lever_m: f64,
    pub alpha: f64,
    pub wheel_radius_m: f64,
}

/// One run's inputs and measured equilibrium.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunResult {
    pub label: String,
    pub forces: RunForces,
    /// `T / r_wheel` per side (N).
    pub left_brake_force_n: f64,
    pub right_brake_force_n: f64,
    /// `F_L + F_R - F_bL - F_bR` (N).
    pub net_force_n: f64,
    /// `r_b [alpha (F_R - F_L) - (F_bR - F_bL)]` (N m).
    pub moment_n_m: f64,
    pub speeds: SteadySpeeds,
    /// What the fitted D, F_rolling, D_phi predict.
    pub predicted_v_m_per_s: f64,
    pub predicted_omega_rad_per_s: Option<f64>,
    /// Both wheels roll forward (|R| > r_b): the equations hold.
    pub used_for_d_phi: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SteadyReport {
    pub runs: Vec<RunResult>,
    pub geometry: SteadyGeometry,
    /// D (N s/m).
    pub linear_damping: Estimate,
    /// Rolling resistance (N): fitted, or the fixed value with zero uncertainty.
    pub rolling_friction: Estimate,
    pub rolling_fitted: bool,
    pub linear_status: FitStatus,
    /// D_phi (N m s/rad), when at least two runs turn.
    pub angular_damping: Option<Estimate>,
    pub angular_status: Option<FitStatus>,
    pub notes: Vec<String>,
}

/// Solves the equilibria of all runs for D (and F_rolling unless `fixed_rolling_n`) and D_phi.
pub fn fit_steady_state(
    runs: &[(String, RunForces, SteadySpeeds)],
    geometry: &SteadyGeometry,
    fixed_rolling_n: Option<f64>,
) -> Result<SteadyReport, SteadyError> {
    let g = geometry;
    let mut notes = Vec::new();
    let net: Vec<(f64, f64, f64, f64)> = runs
        .iter()
        .map(|(_, f, _)| {
            let bl = f.left_brake_torque_n_m / g.wheel_radius_m;
            let br = f.right_brake_torque_n_m / g.wheel_radius_m;
            let net = f.left_force_n + f.right_force_n - bl - br;
            let moment =
                g.brake_lever_m * (g.alpha * (f.right_force_n - f.left_force_n) - (br - bl));
            (bl, br, net, moment)
        })
        .collect();
    let need = if fixed_rolling_n.is_some() { 2 } else { 3 };
    if runs.len() < need {
        return Err(SteadyError::TooFewRuns(format!(
            "{} runs; at least {need} are needed to fit D{} with an uncertainty",
            runs.len(),
            if fixed_rolling_n.is_some() {
                ""
            } else {
                " and the rolling resistance"
            }
        )));
    }
    let v: Vec<f64> = runs.iter().map(|r| r.2.v_m_per_s.value).collect();
    // v_i = (net_i - F_r) / D.
    let res_lin = |p: &[f64]| -> Vec<f64> {
        let fr = fixed_rolling_n.unwrap_or_else(|| p[1]);
        net.iter()
            .zip(&v)
            .map(|(n, v)| (n.2 - fr) / p[0] - v)
            .collect()
    };
    // Start: ordinary least squares of net = D v + F_r.
    let n = v.len() as f64;
    let (mv, mf) = (
        v.iter().sum::<f64>() / n,
        net.iter().map(|x| x.2).sum::<f64>() / n,
    );
    let svv: f64 = v.iter().map(|x| (x - mv).powi(2)).sum();
    let svf: f64 = v.iter().zip(&net).map(|(x, f)| (x - mv) * (f.2 - mf)).sum();
    let (d0, fr0) = match fixed_rolling_n {
        Some(fr) => (
            (v.iter().zip(&net).map(|(x, f)| x * (f.2 - fr)).sum::<f64>()
                / v.iter().map(|x| x * x).sum::<f64>())
            .max(1e-3),
            fr,
        ),
        None if svv > 0.0 => {
            let d = (svf / svv).max(1e-3);
            (d, mf - d * mv)
        }
        None => (1.0, 0.0),
    };
    let p0: Vec<f64> = if fixed_rolling_n.is_some() {
        vec![d0]
    } else {
        vec![d0, fr0]
    };
    let lin = levenberg_marquardt(
        &Problem {
            residuals: &res_lin,
            jacobian: None,
        },
        &p0,
        &LmOptions::default(),
    )
    .map_err(|e| SteadyError::Fit {
        what: "D across runs".into(),
        source: e,
    })?;
    if lin.status == FitStatus::IllConditioned {
        notes.push(
            "D and the rolling resistance cannot be told apart: vary the force or the brakes between runs, or fix the rolling resistance (--rolling-friction)".into(),
        );
    }
    let d = Estimate::from_fit(&lin, 0, 1.0);
    let rolling = match fixed_rolling_n {
        Some(fr) => Estimate {
            value: fr,
            std: 0.0,
            ci95: (fr, fr),
        },
        None => Estimate::from_fit(&lin, 1, 1.0),
    };
    // D_phi: only runs that turn and keep both wheels rolling forward.
    let usable: Vec<bool> = runs
        .iter()
        .zip(&net)
        .map(|((_, _, s), n)| {
            let w = s.omega_rad_per_s.value;
            let vv = s.v_m_per_s.value;
            n.3.abs() > 1e-6 && vv - g.brake_lever_m * w.abs() > MOVING_M_PER_S
        })
        .collect();
    let turning: Vec<usize> = (0..runs.len()).filter(|&i| usable[i]).collect();
    let (angular, angular_status) = if turning.len() >= 2 {
        let res = |p: &[f64]| -> Vec<f64> {
            turning
                .iter()
                .map(|&i| net[i].3 / p[0] - runs[i].2.omega_rad_per_s.value)
                .collect()
        };
        let num: f64 = turning
            .iter()
            .map(|&i| net[i].3 * runs[i].2.omega_rad_per_s.value)
            .sum();
        let den: f64 = turning
            .iter()
            .map(|&i| runs[i].2.omega_rad_per_s.value.powi(2))
            .sum();
        let f = levenberg_marquardt(
            &Problem {
                residuals: &res,
                jacobian: None,
            },
            &[(num / den.max(1e-300)).max(1e-3)],
            &LmOptions::default(),
        )
        .map_err(|e| SteadyError::Fit {
            what: "D_phi across runs".into(),
            source: e,
        })?;
        (Some(Estimate::from_fit(&f, 0, 1.0)), Some(f.status))
    } else {
        notes.push(format!(
            "D_phi needs at least two runs that turn (unequal brakes or handle forces) with both wheels rolling forward; {} found",
            turning.len()
        ));
        (None, None)
    };
    let results = runs
        .iter()
        .zip(&net)
        .enumerate()
        .map(|(i, ((label, f, s), n))| RunResult {
            label: label.clone(),
            forces: *f,
            left_brake_force_n: n.0,
            right_brake_force_n: n.1,
            net_force_n: n.2,
            moment_n_m: n.3,
            speeds: *s,
            predicted_v_m_per_s: (n.2 - rolling.value) / d.value,
            predicted_omega_rad_per_s: angular.map(|a| n.3 / a.value),
            used_for_d_phi: usable[i],
        })
        .collect();
    Ok(SteadyReport {
        runs: results,
        geometry: *geometry,
        linear_damping: d,
        rolling_friction: rolling,
        rolling_fitted: fixed_rolling_n.is_none(),
        linear_status: lin.status,
        angular_damping: angular,
        angular_status,
        notes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn speeds(v: f64, w: f64) -> SteadySpeeds {
        let e = |x: f64| Estimate {
            value: x,
            std: 0.001,
            ci95: (x - 0.002, x + 0.002),
        };
        SteadySpeeds {
            v_m_per_s: e(v),
            omega_rad_per_s: e(w),
            t_from: 0.0,
            t_to: 10.0,
            v_method: "test",
            omega_method: "test",
            time_constant_s: None,
        }
    }

    fn forces(f: f64, tl: f64, tr: f64) -> RunForces {
        RunForces {
            left_force_n: 0.5 * f,
            right_force_n: 0.5 * f,
            left_brake_torque_n_m: tl,
            right_brake_torque_n_m: tr,
        }
    }

    const G: SteadyGeometry = SteadyGeometry {
        brake_lever_m: 0.32,
        alpha: 0.71875,
        wheel_radius_m: 0.102,
    };

    /// Exact equilibria of chosen D, F_r, D_phi come back exactly (computed by hand here).
    #[test]
    fn exact_equilibria_are_solved() {
        let (d, fr, dphi) = (5.0, 4.0, 3.0);
        let cases = [
            (20.0, 0.1, 0.1),
            (30.0, 0.1, 1.0),
            (25.0, 0.8, 0.1),
            (40.0, 0.5, 0.5),
        ];
        let runs: Vec<_> = cases
            .iter()
            .enumerate()
            .map(|(i, &(f, tl, tr))| {
                let net = f - (tl + tr) / 0.102;
                let m = 0.32 * (-(tr - tl) / 0.102);
                (
                    format!("r{i}"),
                    forces(f, tl, tr),
                    speeds((net - fr) / d, m / dphi),
                )
            })
            .collect();
        let rep = fit_steady_state(&runs, &G, None).unwrap();
        assert!(
            (rep.linear_damping.value - d).abs() < 1e-6,
            "{:?}",
            rep.linear_damping
        );
        assert!((rep.rolling_friction.value - fr).abs() < 1e-5);
        let a = rep.angular_damping.unwrap();
        assert!((a.value - dphi).abs() < 1e-6);
        // Mirrored brakes give the same D_phi.
        let mirrored: Vec<_> = runs
            .iter()
            .map(|(l, f, s)| {
                let mut f = *f;
                std::mem::swap(&mut f.left_brake_torque_n_m, &mut f.right_brake_torque_n_m);
                let mut s = *s;
                s.omega_rad_per_s.value = -s.omega_rad_per_s.value;
                (l.clone(), f, s)
            })
            .collect();
        let m = fit_steady_state(&mirrored, &G, None).unwrap();
        assert!((m.angular_damping.unwrap().value - dphi).abs() < 1e-6);
        // Fixed rolling resistance: D alone.
        let f = fit_steady_state(&runs[..2], &G, Some(fr)).unwrap();
        assert!((f.linear_damping.value - d).abs() < 1e-6);
    }

    #[test]
    fn too_few_or_uninformative_runs_are_reported() {
        let r = vec![("a".to_string(), forces(20.0, 0.1, 0.1), speeds(2.0, 0.0))];
        assert!(matches!(
            fit_steady_state(&r, &G, None),
            Err(SteadyError::TooFewRuns(_))
        ));
        // All symmetric: no D_phi, said so.
        let r: Vec<_> = [20.0, 30.0, 40.0]
            .iter()
            .map(|&f| {
                (
                    "s".to_string(),
                    forces(f, 0.1, 0.1),
                    speeds((f - 6.0) / 5.0, 0.0),
                )
            })
            .collect();
        let rep = fit_steady_state(&r, &G, None).unwrap();
        assert!(rep.angular_damping.is_none());
        assert!(rep.notes.iter().any(|n| n.contains("D_phi")));
    }

    #[test]
    fn the_run_list_names_file_and_key_in_errors() {
        let p = Path::new("runs.toml");
        let ok = "[[run]]\ndataset = \"a\"\nforce_n = 20.0\nleft_pwm = 0\nright_pwm = 51\n";
        let l = RunList::parse(p, ok).unwrap();
        assert_eq!(l.run.len(), 1);
        let both = format!("{ok}[[run]]\ndataset = \"b\"\nforce_n = 20.0\nleft_pwm = 0\nleft_torque_n_m = 1.0\nright_pwm = 0\n");
        let e = RunList::parse(p, &both).unwrap_err().to_string();
        assert!(
            e.contains("runs.toml:9") && e.contains("run[1].left_pwm"),
            "{e}"
        );
        let unknown = "[[run]]\ndataset = \"a\"\nforce = 20.0\n";
        let e = RunList::parse(p, unknown).unwrap_err().to_string();
        assert!(e.contains("runs.toml") && e.contains("force"), "{e}");
        let b = BrakeCalibration {
            curve_duty: vec![0.0, 1.0],
            curve_torque_n_m: vec![0.068, 3.944],
            max_torque_n_m: 3.95,
            response_time_s: 0.035,
            hysteresis_n_m: 0.0,
            pwm_steps: 255,
        };
        let over = "[[run]]\ndataset = \"a\"\nforce_n = 20.0\nleft_pwm = 300\nright_pwm = 0\n";
        let l = RunList::parse(p, over).unwrap();
        let e = l.run[0].forces(p, over, 0, &b).unwrap_err().to_string();
        assert!(e.contains("runs.toml:4") && e.contains("left_pwm"), "{e}");
        let f = l.run[0].clone();
        let ok = RunSpec {
            left_pwm: Some(255),
            ..f
        };
        let fr = ok.forces(p, "", 0, &b).unwrap();
        assert!((fr.left_brake_torque_n_m - 3.944).abs() < 1e-9);
        assert_eq!(fr.left_force_n, 10.0);
    }
}
