//! Viscous and Coulomb damping from coast-downs: the walker pushed (or spun) and released with the
//! brakes off, recorded by the rear-wheel encoders (thesis ch. 6.2, corrected as in
//! `parameters.md`).
//!
//! # Model
//! Released, the walker obeys `m v' = -D v - F_c sign(v)` until it stops, and stays stopped:
//! Coulomb friction (rolling resistance plus the brakes' drag) resists motion and never reverses it
//! (the thesis's eq. 6.2 had a constant force in a linear ODE, which drives the walker backwards
//! after it stops). With `k = D/m`, `c = F_c/m`:
//!
//! ```text
//! v(t) = (v0 + c/k) e^{-k t} - c/k          until t_stop = ln(1 + k v0 / c) / k, then 0
//! s(t) = s0 + v0 E1(t) - c E2(t),  E1 = (1 - e^{-kt}) / k,  E2 = (t - E1) / k
//! ```
//! Rotation is the same with `I`, `D_phi`, `T_c`. In the simulator (and on a symmetric walker)
//! this is exact per regime: while both wheels roll the same way (`|v| > r_b |omega|`, a push) the
//! wheels' Coulomb forces add up along x and cancel in yaw; while they roll opposite ways (a spin
//! on the spot) they cancel along x and add up in yaw, `T_c = r_b F_c`.
//!
//! # Fitting positions, not speeds
//! The encoders measure travelled distance in 2.5 mm steps; differencing them at 100 Hz gives
//! speeds quantised to 0.25 m/s. The fit therefore matches the integrated model `s(t)` to the
//! measured distance (or heading), whose quantisation error is small and nearly independent from
//! sample to sample, so the least-squares covariance is honest. Speeds (over a 0.1 s window) are
//! only used to find the coast-downs.

use super::lm::{
    levenberg_marquardt, trial_stats, FitStatus, LmError, LmFit, LmOptions, Problem, TrialStats,
};
use crate::config::OdometryCalibration;
use crate::sensors::EncoderReading;
use serde::Serialize;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum DampingError {
    #[error("{what}: {found} samples, at least {need} needed")]
    TooFewSamples {
        what: String,
        found: usize,
        need: usize,
    },
    #[error("{what}: sample {index} is not finite")]
    NotFinite { what: String, index: usize },
    #[error(
        "{what}: time goes backwards (or repeats) at sample {index}: {t} s after {previous} s"
    )]
    TimeNotIncreasing {
        what: String,
        index: usize,
        t: f64,
        previous: f64,
    },
    #[error("{what}: the walker never moves (no speed above {threshold} m/s at the wheels)")]
    NoMotion { what: String, threshold: f64 },
    #[error("{what}: no coast-down: {reason}")]
    NoDecay { what: String, reason: String },
    #[error("{what}: {name} must be {expected}, found {value}")]
    InvalidParameter {
        what: String,
        name: &'static str,
        expected: &'static str,
        value: f64,
    },
    #[error("{what}: {source}")]
    Fit {
        what: String,
        #[source]
        source: LmError,
    },
    #[error("simulation: {0}")]
    Simulation(String),
}

/// Each rear wheel's cumulative ground travel (m, forward positive) against time.
#[derive(Debug, Clone, PartialEq)]
pub struct WheelTrace {
    pub t: Vec<f64>,
    pub left_m: Vec<f64>,
    pub right_m: Vec<f64>,
    /// Travel per encoder count (m); 0 for unquantised distances.
    pub left_quantum_m: f64,
    pub right_quantum_m: f64,
}

impl WheelTrace {
    /// From raw readings: counter deltas unwrapped, signs applied, times checked.
    pub fn from_readings(
        what: &str,
        readings: &[EncoderReading],
        odo: &OdometryCalibration,
    ) -> Result<Self, DampingError> {
        if readings.len() < 2 {
            return Err(DampingError::TooFewSamples {
                what: what.into(),
                found: readings.len(),
                need: 2,
            });
        }
        let (ml, mr) = (odo.metres_per_count_left(), odo.metres_per_count_right());
        let mut tr = WheelTrace {
            t: Vec::with_capacity(readings.len()),
            left_m: Vec::with_capacity(readings.len()),
            right_m: Vec::with_capacity(readings.len()),
            left_quantum_m: ml,
            right_quantum_m: mr,
        };
        let (mut cl, mut cr) = (0i64, 0i64);
        for (i, r) in readings.iter().enumerate() {
            if !r.t.is_finite() {
                return Err(DampingError::NotFinite {
                    what: what.into(),
                    index: i,
                });
            }
            if i > 0 {
                let p = &readings[i - 1];
                if r.t <= p.t {
                    return Err(DampingError::TimeNotIncreasing {
                        what: what.into(),
                        index: i,
                        t: r.t,
                        previous: p.t,
                    });
                }
                cl += odo.count_delta(p.left, r.left) * odo.sign_left as i64;
                cr += odo.count_delta(p.right, r.right) * odo.sign_right as i64;
            }
            tr.t.push(r.t);
            tr.left_m.push(cl as f64 * ml);
            tr.right_m.push(cr as f64 * mr);
        }
        Ok(tr)
    }

    /// From times and per-wheel distances already in metres (checked), not quantised.
    pub fn from_distances(
        what: &str,
        t: Vec<f64>,
        left_m: Vec<f64>,
        right_m: Vec<f64>,
    ) -> Result<Self, DampingError> {
        if t.len() != left_m.len() || t.len() != right_m.len() {
            return Err(DampingError::TooFewSamples {
                what: format!("{what} (columns of unequal length)"),
                found: t.len().min(left_m.len()).min(right_m.len()),
                need: t.len().max(left_m.len()).max(right_m.len()),
            });
        }
        if t.len() < 2 {
            return Err(DampingError::TooFewSamples {
                what: what.into(),
                found: t.len(),
                need: 2,
            });
        }
        for i in 0..t.len() {
            if !(t[i].is_finite() && left_m[i].is_finite() && right_m[i].is_finite()) {
                return Err(DampingError::NotFinite {
                    what: what.into(),
                    index: i,
                });
            }
            if i > 0 && t[i] <= t[i - 1] {
                return Err(DampingError::TimeNotIncreasing {
                    what: what.into(),
                    index: i,
                    t: t[i],
                    previous: t[i - 1],
                });
            }
        }
        Ok(WheelTrace {
            t,
            left_m,
            right_m,
            left_quantum_m: 0.0,
            right_quantum_m: 0.0,
        })
    }

    /// Distance travelled by the axle midpoint (m).
    pub fn distance(&self) -> Vec<f64> {
        self.left_m
            .iter()
            .zip(&self.right_m)
            .map(|(l, r)| 0.5 * (l + r))
            .collect()
    }

    /// Heading change (rad, CCW) for the contact track `track_m`.
    pub fn heading(&self, track_m: f64) -> Vec<f64> {
        self.left_m
            .iter()
            .zip(&self.right_m)
            .map(|(l, r)| (r - l) / track_m)
            .collect()
    }
}

/// The derivative of `y(t)` over a centred window of `window_s`, at every sample.
pub fn windowed_rate(t: &[f64], y: &[f64], window_s: f64) -> Vec<f64> {
    let n = t.len();
    let (mut a, mut b) = (0usize, 0usize);
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        while t[a] < t[i] - 0.5 * window_s {
            a += 1;
        }
        while b + 1 < n && t[b + 1] <= t[i] + 0.5 * window_s {
            b += 1;
        }
        let (i0, i1) = if b > a {
            (a, b)
        } else if i + 1 < n {
            (i, i + 1)
        } else {
            (i - 1, i)
        };
        out.push((y[i1] - y[i0]) / (t[i1] - t[i0]));
    }
    out
}

/// Which motion a coast-down is (not the encoders' measured [`crate::control::Motion`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum CoastMotion {
    /// A straight push: both wheels roll the same way; fits D and F_c with the mass.
    Translation,
    /// A spin on the spot: the wheels roll opposite ways; fits D_phi and T_c with the inertia.
    Rotation,
}

/// A coast-down found in (or given for) a recording.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Segment {
    pub motion: CoastMotion,
    /// Sign of the motion (+1 forward / counter-clockwise).
    pub direction: f64,
    pub t_start: f64,
    pub t_end: f64,
    /// Largest wheel speed in the segment (m/s, or rad/s for a spin).
    pub peak_speed: f64,
}

/// How coast-downs are found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentOptions {
    /// A wheel faster than this is moving (m/s).
    pub moving_threshold_m_per_s: f64,
    /// Window of the speed estimate (s).
    pub speed_window_s: f64,
    /// The fit starts this long after the speed peak (the hand leaving the handle).
    pub release_delay_s: f64,
    /// Samples at rest kept after the stop (s): they pin down the stopping time.
    pub after_stop_s: f64,
    /// A run shorter than this is not a coast-down (s).
    pub min_duration_s: f64,
}

impl Default for SegmentOptions {
    fn default() -> Self {
        SegmentOptions {
            moving_threshold_m_per_s: 0.03,
            speed_window_s: 0.1,
            release_delay_s: 0.1,
            after_stop_s: 0.3,
            min_duration_s: 0.4,
        }
    }
}

/// The coast-downs of a recording: every stretch of motion from its speed peak to the stop
/// (plus `after_stop_s`), classified by whether the wheels roll the same way (push) or opposite
/// ways (spin) at the peak. Also returns the stretches that were skipped, with the reason.
pub fn find_coast_downs(
    what: &str,
    trace: &WheelTrace,
    brake_lever_m: f64,
    options: &SegmentOptions,
) -> Result<(Vec<Segment>, Vec<String>), DampingError> {
    let t = &trace.t;
    let track = 2.0 * brake_lever_m;
    let v = windowed_rate(t, &trace.distance(), options.speed_window_s);
    let w = windowed_rate(t, &trace.heading(track), options.speed_window_s);
    let wheel = |i: usize| v[i].abs().max(brake_lever_m * w[i].abs());
    let moving: Vec<bool> = (0..t.len())
        .map(|i| wheel(i) > options.moving_threshold_m_per_s)
        .collect();
    if !moving.iter().any(|m| *m) {
        return Err(DampingError::NoMotion {
            what: what.into(),
            threshold: options.moving_threshold_m_per_s,
        });
    }
    // Runs of motion; gaps shorter than the speed window are bridged.
    let mut runs: Vec<(usize, usize)> = Vec::new();
    let mut i = 0;
    while i < t.len() {
        if !moving[i] {
            i += 1;
            continue;
        }
        let start = i;
        let mut end = i;
        while i < t.len() {
            if moving[i] {
                end = i;
            } else if t[i] - t[end] > options.speed_window_s {
                break;
            }
            i += 1;
        }
        runs.push((start, end));
    }
    let mut segments = Vec::new();
    let mut skipped = Vec::new();
    for (k, &(a, b)) in runs.iter().enumerate() {
        if t[b] - t[a] < options.min_duration_s {
            skipped.push(format!(
                "{:.2}-{:.2} s: motion too short ({:.2} s)",
                t[a],
                t[b],
                t[b] - t[a]
            ));
            continue;
        }
        let peak = (a..=b)
            .max_by(|&x, &y| wheel(x).total_cmp(&wheel(y)))
            .unwrap_or(a);
        let motion = if v[peak].abs() >= brake_lever_m * w[peak].abs() {
            CoastMotion::Translation
        } else {
            CoastMotion::Rotation
        };
        let q = |i: usize| match motion {
            CoastMotion::Translation => v[i],
            CoastMotion::Rotation => w[i],
        };
        let peak_speed = q(peak).abs();
        let direction = q(peak).signum();
        let t_start = t[peak] + options.release_delay_s;
        let next = runs.get(k + 1).map(|r| t[r.0]).unwrap_or(f64::INFINITY);
        let t_end = (t[b] + options.after_stop_s).min(next).min(t[t.len() - 1]);
        // Decay check: the speed at the end of the run must be well below the peak.
        let end_speed = q(b).abs();
        let stopped = b + 1 < t.len();
        if !stopped && end_speed > 0.5 * peak_speed {
            skipped.push(format!(
                "{:.2}-{:.2} s: the speed does not decay (peak {:.3}, at the end {:.3})",
                t[a], t[b], peak_speed, end_speed
            ));
            continue;
        }
        if t_end - t_start < options.min_duration_s {
            skipped.push(format!(
                "{:.2}-{:.2} s: too little left after the speed peak",
                t[a], t[b]
            ));
            continue;
        }
        segments.push(Segment {
            motion,
            direction,
            t_start,
            t_end,
            peak_speed,
        });
    }
    if segments.is_empty() {
        return Err(DampingError::NoDecay {
            what: what.into(),
            reason: if skipped.is_empty() {
                "no stretch of motion".into()
            } else {
                skipped.join("; ")
            },
        });
    }
    Ok((segments, skipped))
}

/// A segment given as a time window by the user: its motion and direction come from the data.
pub fn segment_in_window(
    what: &str,
    trace: &WheelTrace,
    brake_lever_m: f64,
    t0: f64,
    t1: f64,
    options: &SegmentOptions,
) -> Result<Segment, DampingError> {
    let t = &trace.t;
    let idx: Vec<usize> = (0..t.len()).filter(|&i| t[i] >= t0 && t[i] <= t1).collect();
    if idx.len() < 10 {
        return Err(DampingError::TooFewSamples {
            what: format!("{what}, window {t0}-{t1} s"),
            found: idx.len(),
            need: 10,
        });
    }
    let v = windowed_rate(t, &trace.distance(), options.speed_window_s);
    let w = windowed_rate(
        t,
        &trace.heading(2.0 * brake_lever_m),
        options.speed_window_s,
    );
    let i0 = idx[0];
    let motion = if v[i0].abs() >= brake_lever_m * w[i0].abs() {
        CoastMotion::Translation
    } else {
        CoastMotion::Rotation
    };
    let q = |i: usize| match motion {
        CoastMotion::Translation => v[i],
        CoastMotion::Rotation => w[i],
    };
    Ok(Segment {
        motion,
        direction: if q(i0) < 0.0 { -1.0 } else { 1.0 },
        t_start: t0,
        t_end: t1,
        peak_speed: q(i0).abs(),
    })
}

/// `(1 - e^{-y}) / y`, stable at 0.
fn phi1(y: f64) -> f64 {
    if y.abs() < 1e-6 {
        1.0 - 0.5 * y + y * y / 6.0
    } else {
        -(-y).exp_m1() / y
    }
}

/// `(y - 1 + e^{-y}) / y^2`, stable at 0.
fn phi2(y: f64) -> f64 {
    if y.abs() < 1e-3 {
        0.5 - y / 6.0 + y * y / 24.0 - y * y * y / 120.0
    } else {
        (y + (-y).exp_m1()) / (y * y)
    }
}

/// Time to stop from `v0 > 0`; infinite when it never does.
pub fn stop_time(v0: f64, k: f64, c: f64) -> f64 {
    if v0 <= 0.0 {
        return 0.0;
    }
    if c <= 0.0 {
        return f64::INFINITY;
    }
    let x = k * v0 / c;
    if x <= -1.0 {
        return f64::INFINITY;
    }
    let g = if x.abs() < 1e-8 {
        1.0 - 0.5 * x
    } else {
        x.ln_1p() / x
    };
    v0 / c * g
}

/// Distance covered `tau` after release from `v0 > 0` with decay rate `k` and Coulomb
/// deceleration `c` (the walker stays where it stopped).
pub fn coast_distance(tau: f64, v0: f64, k: f64, c: f64) -> f64 {
    let tau = tau.max(0.0).min(stop_time(v0, k, c));
    v0 * tau * phi1(k * tau) - c * tau * tau * phi2(k * tau)
}

/// Speed `tau` after release (0 after the stop).
pub fn coast_speed(tau: f64, v0: f64, k: f64, c: f64) -> f64 {
    if tau >= stop_time(v0, k, c) {
        return 0.0;
    }
    let e = (-k * tau).exp();
    v0 * e - c * tau * phi1(k * tau)
}

/// An estimate with its standard error and 95% interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Estimate {
    pub value: f64,
    pub std: f64,
    pub ci95: (f64, f64),
}

impl Estimate {
    pub fn from_fit(fit: &LmFit, k: usize, scale: f64) -> Self {
        let (lo, hi) = fit.ci95[k];
        let (lo, hi) = if scale >= 0.0 { (lo, hi) } else { (hi, lo) };
        Estimate {
            value: fit.params[k] * scale,
            std: fit.std_errors[k] * scale.abs(),
            ci95: (lo * scale, hi * scale),
        }
    }
    pub fn contains(&self, x: f64) -> bool {
        self.ci95.0 <= x && x <= self.ci95.1
    }
}

/// The pure-Coulomb alternative when the viscous term cannot be identified: constant
/// deceleration `a`, `F_c = m a`, and the largest D the data allow.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CoulombOnly {
    /// Deceleration (m/s^2 or rad/s^2).
    pub deceleration: Estimate,
    /// `m a` (N) or `I a` (N m).
    pub coulomb: Estimate,
    /// Upper 95% limit of D (or D_phi) from the full fit; `None` when it has none.
    pub damping_upper_bound: Option<f64>,
    pub rms_residual: f64,
}

/// One coast-down fitted.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CoastFit {
    pub label: String,
    pub segment: Segment,
    pub samples: usize,
    /// Mass (kg) or inertia (kg m^2) the rates were multiplied by.
    pub inertia: f64,
    /// Speed at the start of the fit (m/s or rad/s, in the motion's direction).
    pub initial_speed: Estimate,
    /// k = D/m (1/s).
    pub decay_rate: Estimate,
    /// c = F_c/m (m/s^2 or rad/s^2).
    pub coulomb_deceleration: Estimate,
    /// D (N s/m) or D_phi (N m s/rad).
    pub damping: Estimate,
    /// F_c (N) or T_c (N m).
    pub coulomb: Estimate,
    /// The viscous term is determined by the data (positive at 95%, within +-30% standard error).
    pub identified: bool,
    pub verdict: String,
    pub status: FitStatus,
    pub iterations: usize,
    pub condition: f64,
    /// Correlation between k and c.
    pub correlation_k_c: Option<f64>,
    pub rms_residual: f64,
    /// Covariance widening for correlated residuals (quantisation at low speed).
    pub variance_inflation: f64,
    pub coulomb_only: Option<CoulombOnly>,
}

/// A coast-down's observations, in the motion's units (m, or rad for a spin) and flipped to move
/// in the positive direction: one series per wheel (each with its own offset in the fit).
///
/// Quantised encoder travel is not used sample by sample: a sample whose count did not change
/// says little, and the quantisation error of a slow, smooth motion is one drifting sawtooth,
/// not independent noise. Instead each sample at which a wheel's count changed is an
/// observation: the wheel has just crossed an edge, so its true position lies within
/// `delta = min(q, v dt)` past the edge (`q` the quantum, `v dt` how far it moves in a sample,
/// estimated as `q dt / (time since the previous change)`); the observation is the middle of that
/// interval with standard deviation `delta / sqrt(12)`. Errors of different crossings are
/// nearly independent, which keeps the fit's covariance honest. Unquantised data (quantum 0)
/// use every sample with unit weight.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CoastData {
    /// Time since the segment's start (s).
    pub t: Vec<f64>,
    pub y: Vec<f64>,
    pub sigma: Vec<f64>,
    /// Which series (wheel) each observation belongs to.
    pub series: Vec<usize>,
    pub series_count: usize,
    /// Per observation: the edge position, the sample interval and the direction of the change
    /// (0 for unquantised data), and each series' quantum.
    edge: Vec<f64>,
    dt: Vec<f64>,
    dir: Vec<f64>,
    quantum: Vec<f64>,
}

impl CoastData {
    /// From each wheel's travel `y` (already in the motion's units, increasing) with its quantum
    /// (0: not quantised). `t` from the segment's start.
    pub fn from_series(t: &[f64], series: &[(&[f64], f64)]) -> CoastData {
        let mut d = CoastData {
            series_count: series.len(),
            quantum: series.iter().map(|(_, q)| q.abs()).collect(),
            ..CoastData::default()
        };
        for (w, (y, q)) in series.iter().enumerate() {
            let q = q.abs();
            if q == 0.0 {
                for i in 0..t.len() {
                    d.t.push(t[i]);
                    d.y.push(y[i]);
                    d.sigma.push(1.0);
                    d.series.push(w);
                    d.edge.push(y[i]);
                    d.dt.push(0.0);
                    d.dir.push(0.0);
                }
                continue;
            }
            let mut last_change: Option<f64> = None;
            for i in 1..t.len() {
                if y[i] == y[i - 1] {
                    continue;
                }
                let dt = t[i] - t[i - 1];
                let frac = match last_change {
                    Some(tc) => (dt / (t[i] - tc)).min(1.0),
                    None => 1.0,
                };
                // Several counts in one sample: anywhere within the last quantum.
                let frac = if (y[i] - y[i - 1]).abs() > 1.5 * q {
                    1.0
                } else {
                    frac
                };
                let delta = (q * frac).max(0.05 * q);
                let dir = (y[i] - y[i - 1]).signum();
                d.t.push(t[i]);
                d.y.push(y[i] + dir * 0.5 * delta);
                d.sigma.push(delta / 12f64.sqrt());
                d.series.push(w);
                d.edge.push(y[i]);
                d.dt.push(if (y[i] - y[i - 1]).abs() > 1.5 * q {
                    f64::INFINITY
                } else {
                    dt
                });
                d.dir.push(dir);
                last_change = Some(t[i]);
            }
        }
        d
    }

    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Recomputes each observation's interval `min(q, |v| dt)` with the speed `v(t)` of a fitted
    /// model (the first pass estimates it from the time between changes, which lags behind a
    /// decelerating walker).
    pub fn reweight(&mut self, speed: impl Fn(f64) -> f64) {
        for i in 0..self.t.len() {
            if self.dir[i] == 0.0 {
                continue;
            }
            let q = self.quantum[self.series[i]];
            let delta = (speed(self.t[i]).abs() * self.dt[i]).min(q).max(0.05 * q);
            self.y[i] = self.edge[i] + self.dir[i] * 0.5 * delta;
            self.sigma[i] = delta / 12f64.sqrt();
        }
    }

    fn retain(&mut self, keep: &[bool]) {
        fn f<T: Copy>(v: &[T], keep: &[bool]) -> Vec<T> {
            v.iter()
                .zip(keep)
                .filter(|(_, k)| **k)
                .map(|(x, _)| *x)
                .collect()
        }
        self.t = f(&self.t, keep);
        self.y = f(&self.y, keep);
        self.sigma = f(&self.sigma, keep);
        self.series = f(&self.series, keep);
        self.edge = f(&self.edge, keep);
        self.dt = f(&self.dt, keep);
        self.dir = f(&self.dir, keep);
    }

    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
}

/// The observations of a segment from a trace: per wheel for a push (`y = travel`) or a spin
/// (`y = +-travel / r_b`, the heading), flipped by the segment's direction.
pub fn segment_data(trace: &WheelTrace, seg: &Segment, brake_lever_m: f64) -> CoastData {
    let idx: Vec<usize> = (0..trace.t.len())
        .filter(|&i| trace.t[i] >= seg.t_start && trace.t[i] <= seg.t_end)
        .collect();
    // One sample before the window so the first change inside it is seen.
    let first = idx.first().map(|&i| i.saturating_sub(1)).unwrap_or(0);
    let range: Vec<usize> = if idx.is_empty() {
        Vec::new()
    } else {
        (first..=idx[idx.len() - 1]).collect()
    };
    let t: Vec<f64> = range.iter().map(|&i| trace.t[i] - seg.t_start).collect();
    let (gl, gr, scale) = match seg.motion {
        CoastMotion::Translation => (1.0, 1.0, 1.0),
        CoastMotion::Rotation => (-1.0, 1.0, 1.0 / brake_lever_m),
    };
    let f = seg.direction * scale;
    let yl: Vec<f64> = range.iter().map(|&i| f * gl * trace.left_m[i]).collect();
    let yr: Vec<f64> = range.iter().map(|&i| f * gr * trace.right_m[i]).collect();
    let mut d = CoastData::from_series(
        &t,
        &[
            (&yl, trace.left_quantum_m * scale),
            (&yr, trace.right_quantum_m * scale),
        ],
    );
    // Keep only what lies inside the window (the sample before it only served as reference).
    let keep: Vec<bool> = d.t.iter().map(|&x| x >= 0.0).collect();
    d.retain(&keep);
    d
}

const MIN_SAMPLES: usize = 10;

fn check_data(what: &str, d: &CoastData) -> Result<(), DampingError> {
    if d.len() < MIN_SAMPLES {
        return Err(DampingError::TooFewSamples {
            what: what.into(),
            found: d.len(),
            need: MIN_SAMPLES,
        });
    }
    for i in 0..d.len() {
        if !(d.t[i].is_finite() && d.y[i].is_finite() && d.sigma[i] > 0.0) {
            return Err(DampingError::NotFinite {
                what: what.into(),
                index: i,
            });
        }
    }
    Ok(())
}

fn check_series(what: &str, t: &[f64], y: &[f64]) -> Result<(), DampingError> {
    if t.len() < MIN_SAMPLES || y.len() != t.len() {
        return Err(DampingError::TooFewSamples {
            what: what.into(),
            found: t.len().min(y.len()),
            need: MIN_SAMPLES,
        });
    }
    for i in 0..t.len() {
        if !(t[i].is_finite() && y[i].is_finite()) {
            return Err(DampingError::NotFinite {
                what: what.into(),
                index: i,
            });
        }
        if i > 0 && t[i] <= t[i - 1] {
            return Err(DampingError::TimeNotIncreasing {
                what: what.into(),
                index: i,
                t: t[i],
                previous: t[i - 1],
            });
        }
    }
    Ok(())
}

/// Start values per series (offset) and shared (v0, mean deceleration) from the first series.
fn initial_guess(d: &CoastData) -> (Vec<f64>, f64, f64) {
    let mut offsets = vec![0.0; d.series_count];
    let mut seen = vec![false; d.series_count];
    for i in 0..d.len() {
        if !seen[d.series[i]] {
            seen[d.series[i]] = true;
            offsets[d.series[i]] = d.y[i] - 0.0;
        }
    }
    let (t0, y0): (Vec<f64>, Vec<f64>) = (0..d.len())
        .filter(|&i| d.series[i] == d.series[0])
        .map(|i| (d.t[i], d.y[i]))
        .unzip();
    let span_t = t0[t0.len() - 1] - t0[0];
    // Speed over the first tenth, and the time the series stops changing.
    let j = (t0.len() / 10).max(1).min(t0.len() - 1);
    let v0 = ((y0[j] - y0[0]) / (t0[j] - t0[0]).max(1e-6)).max(1e-6);
    for o in &mut offsets {
        *o -= v0 * t0[0];
    }
    let a = v0 / span_t.max(1e-3);
    (offsets, v0, a)
}

fn coast_residuals(d: &CoastData, p: &[f64], k: f64, c: f64) -> Vec<f64> {
    let nw = d.series_count;
    (0..d.len())
        .map(|i| (p[d.series[i]] + coast_distance(d.t[i], p[nw], k, c) - d.y[i]) / d.sigma[i])
        .collect()
}

/// Fits one coast-down given as a single unquantised series `y(t)` (`t` from the release,
/// moving in the positive direction), scaled by `inertia` (the mass or the moment of inertia).
pub fn fit_coast_down(
    label: &str,
    segment: Segment,
    t: &[f64],
    y: &[f64],
    inertia: f64,
) -> Result<CoastFit, DampingError> {
    check_series(label, t, y)?;
    fit_coast_data(
        label,
        segment,
        &CoastData::from_series(t, &[(y, 0.0)]),
        inertia,
    )
}

/// Fits `y_w(t) = offset_w + coast_distance(t, v0, k, c)` to the observations of every series.
pub fn fit_coast_data(
    label: &str,
    segment: Segment,
    d: &CoastData,
    inertia: f64,
) -> Result<CoastFit, DampingError> {
    if !(inertia.is_finite() && inertia > 0.0) {
        return Err(DampingError::InvalidParameter {
            what: label.into(),
            name: "mass or inertia",
            expected: "positive and finite",
            value: inertia,
        });
    }
    if d.is_empty() || d.y.iter().all(|v| *v == d.y[0]) {
        return Err(DampingError::NoDecay {
            what: label.into(),
            reason: "the signal is constant (all-zero or the wheels never turn)".into(),
        });
    }
    check_data(label, d)?;
    let first = fit_coast_pass(label, segment, d, inertia)?;
    if d.dir.iter().all(|x| *x == 0.0) {
        return Ok(first);
    }
    // Second pass: the observation intervals from the first fit's speeds.
    let mut d2 = d.clone();
    let (v0, k, c) = (
        first.initial_speed.value,
        first.decay_rate.value,
        first.coulomb_deceleration.value,
    );
    d2.reweight(|t| coast_speed(t, v0, k, c));
    fit_coast_pass(label, segment, &d2, inertia)
}

fn fit_coast_pass(
    label: &str,
    segment: Segment,
    d: &CoastData,
    inertia: f64,
) -> Result<CoastFit, DampingError> {
    let nw = d.series_count;
    let (offsets, v0, a) = initial_guess(d);
    let dur = d.t.iter().cloned().fold(0.0, f64::max).max(1e-3);
    let res = |p: &[f64]| coast_residuals(d, p, p[nw + 1], p[nw + 2]);
    let problem = Problem {
        residuals: &res,
        jacobian: None,
    };
    let opts = LmOptions::default();
    let fit_err = |e| DampingError::Fit {
        what: label.into(),
        source: e,
    };
    let mut best: Option<LmFit> = None;
    for (k0, c0) in [(0.01 / dur, a), (1.0 / dur, 0.5 * a), (3.0 / dur, 0.05 * a)] {
        let mut p0 = offsets.clone();
        p0.extend([v0, k0, c0]);
        let f = levenberg_marquardt(&problem, &p0, &opts).map_err(fit_err)?;
        if best
            .as_ref()
            .is_none_or(|b| f.sum_of_squares < b.sum_of_squares)
        {
            best = Some(f);
        }
    }
    let fit = best.expect("three starts").corrected_for_autocorrelation();
    let (iv, ik, ic) = (nw, nw + 1, nw + 2);
    // Decay check on the fitted curve: the model must actually slow down over the window.
    let v_end = coast_speed(dur, fit.params[iv], fit.params[ik], fit.params[ic]);
    if fit.params[iv].is_nan() || fit.params[iv] <= 0.0 || v_end > 0.7 * fit.params[iv] {
        return Err(DampingError::NoDecay {
            what: label.into(),
            reason: format!(
                "the speed falls only from {:.3} to {:.3} over {:.2} s",
                fit.params[iv], v_end, dur
            ),
        });
    }
    let k = Estimate::from_fit(&fit, ik, 1.0);
    let identified =
        fit.status == FitStatus::Converged && k.ci95.0 > 0.0 && k.std < 0.3 * k.value.abs();
    let rms = (fit.sum_of_squares / fit.observations as f64).sqrt();
    let unit = match segment.motion {
        CoastMotion::Translation => "D",
        CoastMotion::Rotation => "D_phi",
    };
    let verdict = if identified {
        "viscous and Coulomb terms identified".to_string()
    } else if fit.status == FitStatus::IllConditioned {
        format!("ill-conditioned: the decay is linear (Coulomb friction dominates), {unit} cannot be told apart from the friction")
    } else if fit.status == FitStatus::NotConverged {
        "the fit did not converge".to_string()
    } else {
        format!("{unit} not identified: its 95% interval reaches zero or it is known to worse than +-30%; friction dominates")
    };
    let coulomb_only = if identified {
        None
    } else {
        Some(fit_coulomb_only(label, d, inertia, &fit)?)
    };
    Ok(CoastFit {
        label: label.into(),
        segment,
        samples: d.len(),
        inertia,
        initial_speed: Estimate::from_fit(&fit, iv, 1.0),
        decay_rate: k,
        coulomb_deceleration: Estimate::from_fit(&fit, ic, 1.0),
        damping: Estimate::from_fit(&fit, ik, inertia),
        coulomb: Estimate::from_fit(&fit, ic, inertia),
        identified,
        verdict,
        status: fit.status,
        iterations: fit.iterations,
        condition: fit.condition,
        correlation_k_c: fit.correlation.as_ref().map(|c| c[(ik, ic)]),
        rms_residual: rms,
        variance_inflation: fit.variance_inflation,
        coulomb_only,
    })
}

/// Constant deceleration: `y = offset + v0 t - a t^2 / 2` until `v0 / a`, then constant.
fn fit_coulomb_only(
    label: &str,
    d: &CoastData,
    inertia: f64,
    full: &LmFit,
) -> Result<CoulombOnly, DampingError> {
    let nw = d.series_count;
    let (offsets, v0, a) = initial_guess(d);
    let res = |p: &[f64]| coast_residuals(d, p, 0.0, p[nw + 1]);
    let mut p0 = offsets;
    p0.extend([v0, a]);
    let fit = levenberg_marquardt(
        &Problem {
            residuals: &res,
            jacobian: None,
        },
        &p0,
        &LmOptions::default(),
    )
    .map_err(|e| DampingError::Fit {
        what: format!("{label} (Coulomb only)"),
        source: e,
    })?
    .corrected_for_autocorrelation();
    let upper = full.ci95[nw + 1].1;
    Ok(CoulombOnly {
        deceleration: Estimate::from_fit(&fit, nw + 1, 1.0),
        coulomb: Estimate::from_fit(&fit, nw + 1, inertia),
        damping_upper_bound: (full.status != FitStatus::IllConditioned && upper.is_finite())
            .then(|| (upper * inertia).max(0.0)),
        rms_residual: (fit.sum_of_squares / fit.observations as f64).sqrt(),
    })
}

/// All trials of one motion fitted together: one `k`, `c`, each trial its own `s0`, `v0`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PooledFit {
    pub motion: CoastMotion,
    pub trials: usize,
    pub samples: usize,
    pub inertia: f64,
    pub decay_rate: Estimate,
    pub coulomb_deceleration: Estimate,
    pub damping: Estimate,
    pub coulomb: Estimate,
    pub identified: bool,
    pub status: FitStatus,
    pub condition: f64,
    pub rms_residual: f64,
    /// Mean, sd and 95% interval of the per-trial D (or D_phi), as Table 6.2 summarises.
    pub per_trial_damping: Option<TrialStats>,
    /// The same for the per-trial Coulomb term.
    pub per_trial_coulomb: Option<TrialStats>,
    /// Pure-Coulomb deceleration pooled, when the viscous term is not identified.
    pub coulomb_only: Option<CoulombOnly>,
}

/// One coast-down's data for pooling.
pub struct TrialData<'a> {
    pub data: &'a CoastData,
    pub fit: &'a CoastFit,
}

pub fn fit_pooled(
    motion: CoastMotion,
    trials: &[TrialData<'_>],
    inertia: f64,
) -> Result<PooledFit, DampingError> {
    let what = match motion {
        CoastMotion::Translation => "pooled pushes",
        CoastMotion::Rotation => "pooled spins",
    };
    if trials.is_empty() {
        return Err(DampingError::TooFewSamples {
            what: what.into(),
            found: 0,
            need: 1,
        });
    }
    let n = trials.len();
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let k0 = median(trials.iter().map(|d| d.fit.decay_rate.value).collect());
    let c0 = median(
        trials
            .iter()
            .map(|d| d.fit.coulomb_deceleration.value)
            .collect(),
    );
    // Per trial: its series' offsets then its v0; the shared k and c last.
    let mut p0 = Vec::new();
    let mut start = Vec::with_capacity(n);
    for d in trials {
        start.push(p0.len());
        let (offsets, _, _) = initial_guess(d.data);
        p0.extend(offsets);
        p0.push(d.fit.initial_speed.value);
    }
    let shared = p0.len();
    p0.push(k0);
    p0.push(c0);
    let model = |p: &[f64], k: f64, c: f64| -> Vec<f64> {
        let mut r = Vec::new();
        for (i, d) in trials.iter().enumerate() {
            r.extend(coast_residuals(d.data, &p[start[i]..], k, c));
        }
        r
    };
    let full = |p: &[f64]| model(p, p[shared], p[shared + 1]);
    let coulomb_model = |p: &[f64]| model(p, 0.0, p[shared]);
    let fit = levenberg_marquardt(
        &Problem {
            residuals: &full,
            jacobian: None,
        },
        &p0,
        &LmOptions::default(),
    )
    .map_err(|e| DampingError::Fit {
        what: what.into(),
        source: e,
    })?
    .corrected_for_autocorrelation();
    let k = Estimate::from_fit(&fit, shared, 1.0);
    let identified =
        fit.status == FitStatus::Converged && k.ci95.0 > 0.0 && k.std < 0.3 * k.value.abs();
    let coulomb_only = if identified {
        None
    } else {
        let mut q0: Vec<f64> = p0[..shared].to_vec();
        q0.push(
            trials
                .iter()
                .map(|d| d.fit.coulomb_deceleration.value)
                .sum::<f64>()
                / n as f64,
        );
        let f = levenberg_marquardt(
            &Problem {
                residuals: &coulomb_model,
                jacobian: None,
            },
            &q0,
            &LmOptions::default(),
        )
        .map_err(|e| DampingError::Fit {
            what: format!("{what} (Coulomb only)"),
            source: e,
        })?
        .corrected_for_autocorrelation();
        let upper = fit.ci95[shared].1;
        Some(CoulombOnly {
            deceleration: Estimate::from_fit(&f, shared, 1.0),
            coulomb: Estimate::from_fit(&f, shared, inertia),
            damping_upper_bound: (fit.status != FitStatus::IllConditioned && upper.is_finite())
                .then(|| (upper * inertia).max(0.0)),
            rms_residual: (f.sum_of_squares / f.observations as f64).sqrt(),
        })
    };
    let per_d: Vec<f64> = trials.iter().map(|d| d.fit.damping.value).collect();
    let per_c: Vec<f64> = trials.iter().map(|d| d.fit.coulomb.value).collect();
    Ok(PooledFit {
        motion,
        trials: n,
        samples: fit.observations,
        inertia,
        decay_rate: k,
        coulomb_deceleration: Estimate::from_fit(&fit, shared + 1, 1.0),
        damping: Estimate::from_fit(&fit, shared, inertia),
        coulomb: Estimate::from_fit(&fit, shared + 1, inertia),
        identified,
        status: fit.status,
        condition: fit.condition,
        rms_residual: (fit.sum_of_squares / fit.observations as f64).sqrt(),
        per_trial_damping: trial_stats(&per_d),
        per_trial_coulomb: trial_stats(&per_c),
        coulomb_only,
    })
}

/// Everything `calibrate damping` found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DampingReport {
    pub mass_kg: f64,
    pub inertia_kg_m2: f64,
    pub brake_lever_m: f64,
    /// Both brakes' drag at 0% as a force at the floor, `2 T_drag / r_wheel` (N): part of F_c.
    pub brake_drag_n: f64,
    pub trials: Vec<CoastFit>,
    pub skipped: Vec<String>,
    pub translation: Option<PooledFit>,
    pub rotation: Option<PooledFit>,
}

impl DampingReport {
    /// Rolling resistance of the walker without the brakes' drag (what walker.toml's
    /// `rolling_friction_n` holds): from the pushes, identified or Coulomb-only.
    pub fn rolling_friction_n(&self) -> Option<Estimate> {
        let p = self.translation.as_ref()?;
        let c = match (&p.coulomb_only, p.identified) {
            (_, true) => p.coulomb,
            (Some(c), false) => c.coulomb,
            (None, false) => return None,
        };
        Some(Estimate {
            value: c.value - self.brake_drag_n,
            std: c.std,
            ci95: (c.ci95.0 - self.brake_drag_n, c.ci95.1 - self.brake_drag_n),
        })
    }
}

/// One coast-down recording to analyse: a label, its wheel trace and optional user windows.
pub struct CoastDownRecording {
    pub label: String,
    pub trace: WheelTrace,
    pub windows: Vec<(f64, f64)>,
}

/// The physical constants the analysis needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DampingSetup {
    pub mass_kg: f64,
    pub inertia_kg_m2: f64,
    pub brake_lever_m: f64,
    pub brake_drag_n: f64,
}

/// Segments every recording (or uses its windows), fits each coast-down and pools by motion.
pub fn analyse(
    recordings: &[CoastDownRecording],
    setup: &DampingSetup,
    options: &SegmentOptions,
) -> Result<DampingReport, DampingError> {
    for (name, value) in [
        ("mass_kg", setup.mass_kg),
        ("inertia_kg_m2", setup.inertia_kg_m2),
        ("brake_lever_m", setup.brake_lever_m),
    ] {
        if !(value.is_finite() && value > 0.0) {
            return Err(DampingError::InvalidParameter {
                what: "damping".into(),
                name,
                expected: "positive and finite",
                value,
            });
        }
    }
    let mut fits = Vec::new();
    let mut datas = Vec::new();
    let mut skipped = Vec::new();
    for rec in recordings {
        let segments = if rec.windows.is_empty() {
            let (s, sk) = find_coast_downs(&rec.label, &rec.trace, setup.brake_lever_m, options)?;
            skipped.extend(sk.into_iter().map(|s| format!("{}: {s}", rec.label)));
            s
        } else {
            rec.windows
                .iter()
                .map(|&(a, b)| {
                    segment_in_window(&rec.label, &rec.trace, setup.brake_lever_m, a, b, options)
                })
                .collect::<Result<_, _>>()?
        };
        for (i, seg) in segments.into_iter().enumerate() {
            let label = format!(
                "{} #{} ({} {:.2}-{:.2} s)",
                rec.label,
                i + 1,
                match seg.motion {
                    CoastMotion::Translation => "push",
                    CoastMotion::Rotation => "spin",
                },
                seg.t_start,
                seg.t_end
            );
            let mut data = segment_data(&rec.trace, &seg, setup.brake_lever_m);
            let inertia = match seg.motion {
                CoastMotion::Translation => setup.mass_kg,
                CoastMotion::Rotation => setup.inertia_kg_m2,
            };
            match fit_coast_data(&label, seg, &data, inertia) {
                Ok(f) => {
                    let (v0, k, c) = (
                        f.initial_speed.value,
                        f.decay_rate.value,
                        f.coulomb_deceleration.value,
                    );
                    data.reweight(|t| coast_speed(t, v0, k, c));
                    fits.push(f);
                    datas.push(data);
                }
                // With automatic segmentation a bad stretch is skipped, not fatal.
                Err(e @ DampingError::NoDecay { .. }) if rec.windows.is_empty() => {
                    skipped.push(e.to_string())
                }
                Err(e) => return Err(e),
            }
        }
    }
    if fits.is_empty() {
        return Err(DampingError::NoDecay {
            what: "damping".into(),
            reason: format!("no usable coast-down ({})", skipped.join("; ")),
        });
    }
    let pool = |motion: CoastMotion, inertia: f64| -> Result<Option<PooledFit>, DampingError> {
        let trials: Vec<TrialData> = fits
            .iter()
            .zip(&datas)
            .filter(|(f, _)| f.segment.motion == motion)
            .map(|(f, d)| TrialData { data: d, fit: f })
            .collect();
        if trials.is_empty() {
            Ok(None)
        } else {
            fit_pooled(motion, &trials, inertia).map(Some)
        }
    };
    let translation = pool(CoastMotion::Translation, setup.mass_kg)?;
    let rotation = pool(CoastMotion::Rotation, setup.inertia_kg_m2)?;
    Ok(DampingReport {
        mass_kg: setup.mass_kg,
        inertia_kg_m2: setup.inertia_kg_m2,
        brake_lever_m: setup.brake_lever_m,
        brake_drag_n: setup.brake_drag_n,
        trials: fits,
        skipped,
        translation,
        rotation,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn the_closed_form_matches_the_ode() {
        // m v' = -D v - F_c integrated finely, against coast_distance / coast_speed / stop_time.
        let (v0, k, c) = (1.2, 0.3, 0.2);
        let (mut v, mut s, mut t) = (v0, 0.0, 0.0);
        let h = 1e-5;
        while v > 0.0 {
            let a = -k * v - c;
            s += v * h + 0.5 * a * h * h;
            v += a * h;
            t += h;
        }
        assert!(
            (stop_time(v0, k, c) - t).abs() < 1e-4,
            "{}",
            stop_time(v0, k, c)
        );
        assert!((coast_distance(100.0, v0, k, c) - s).abs() < 1e-5);
        assert_eq!(coast_speed(t + 0.1, v0, k, c), 0.0);
        // k -> 0: constant deceleration.
        assert!((coast_distance(1.0, 1.0, 1e-12, 0.5) - 0.75).abs() < 1e-9);
        assert!((stop_time(1.0, 0.0, 0.5) - 2.0).abs() < 1e-12);
        // c = 0: pure exponential, never stops.
        assert!(stop_time(1.0, 0.5, 0.0).is_infinite());
        assert!((coast_distance(2.0, 1.0, 0.5, 0.0) - 2.0 * (1.0 - (-1.0f64).exp())).abs() < 1e-12);
    }

    fn synthetic(v0: f64, k: f64, c: f64, dt: f64, quantum: f64) -> (Vec<f64>, Vec<f64>) {
        let ts: Vec<f64> = (0..((stop_time(v0, k, c) + 0.5) / dt) as usize)
            .map(|i| i as f64 * dt)
            .collect();
        let ys = ts
            .iter()
            .map(|t| (coast_distance(*t, v0, k, c) / quantum + 0.37).floor() * quantum)
            .collect();
        (ts, ys)
    }

    fn seg(motion: CoastMotion) -> Segment {
        Segment {
            motion,
            direction: 1.0,
            t_start: 0.0,
            t_end: 1.0,
            peak_speed: 1.0,
        }
    }

    /// Two wheels quantised at 2.5 mm with their own phases.
    fn two_wheels(v0: f64, k: f64, c: f64, phases: (f64, f64)) -> CoastData {
        let dt = 0.01;
        let q = 0.0025;
        let n = ((stop_time(v0, k, c) + 0.4) / dt) as usize;
        let t: Vec<f64> = (0..n).map(|i| i as f64 * dt).collect();
        let wheel = |ph: f64| -> Vec<f64> {
            t.iter()
                .map(|t| (coast_distance(*t, v0, k, c) / q + ph).floor() * q)
                .collect()
        };
        let (l, r) = (wheel(phases.0), wheel(phases.1));
        CoastData::from_series(&t, &[(&l, q), (&r, q)])
    }

    #[test]
    fn a_quantised_coast_down_gives_back_its_parameters() {
        let d = two_wheels(1.03, 0.127, 0.188, (0.37, 0.81));
        let f = fit_coast_data("test", seg(CoastMotion::Translation), &d, 31.5).unwrap();
        assert!(f.identified, "{f:?}");
        assert!(f.decay_rate.contains(0.127), "{:?}", f.decay_rate);
        assert!(
            f.coulomb_deceleration.contains(0.188),
            "{:?}",
            f.coulomb_deceleration
        );
        assert!((f.damping.value - 31.5 * 0.127).abs() < 0.5);
    }

    /// Many quantised coast-downs (random quantiser phase, start speed, sample jitter): the 95%
    /// intervals of k and c hold the truth in most of them.
    #[test]
    fn coast_down_intervals_are_honest_under_quantisation() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let (k, c) = (0.127, 0.188);
        let (mut hit_k, mut hit_c) = (0, 0);
        let trials = 60;
        for _ in 0..trials {
            let v0: f64 = rng.random_range(0.7..1.3);
            let phases = (rng.random_range(0.0..1.0), rng.random_range(0.0..1.0));
            let d = two_wheels(v0, k, c, phases);
            let f = fit_coast_data("mc", seg(CoastMotion::Translation), &d, 31.5).unwrap();
            hit_k += f.decay_rate.contains(k) as usize;
            hit_c += f.coulomb_deceleration.contains(c) as usize;
        }
        assert!(hit_k >= trials * 85 / 100, "k covered {hit_k} of {trials}");
        assert!(hit_c >= trials * 85 / 100, "c covered {hit_c} of {trials}");
    }

    #[test]
    fn scaling_mass_and_time_behaves_as_physics_says() {
        let (t, y) = synthetic(1.0, 0.2, 0.15, 0.01, 0.0025);
        let a = fit_coast_down("a", seg(CoastMotion::Translation), &t, &y, 30.0).unwrap();
        // Twice the mass, same motion: D and F_c double, the rates do not change.
        let b = fit_coast_down("b", seg(CoastMotion::Translation), &t, &y, 60.0).unwrap();
        assert!((b.damping.value - 2.0 * a.damping.value).abs() < 1e-6 * a.damping.value);
        assert!((b.coulomb.value - 2.0 * a.coulomb.value).abs() < 1e-6 * a.coulomb.value);
        assert!((b.decay_rate.value - a.decay_rate.value).abs() < 1e-9);
        // The same distances recorded at half speed (time stretched by 2): k halves, c quarters.
        let t2: Vec<f64> = t.iter().map(|t| 2.0 * t).collect();
        let s = fit_coast_down("s", seg(CoastMotion::Translation), &t2, &y, 30.0).unwrap();
        assert!((s.decay_rate.value - 0.5 * a.decay_rate.value).abs() < 1e-4 * a.decay_rate.value);
        assert!(
            (s.coulomb_deceleration.value - 0.25 * a.coulomb_deceleration.value).abs()
                < 1e-4 * a.coulomb_deceleration.value
        );
    }

    #[test]
    fn friction_dominated_coast_downs_are_not_identified() {
        // D/m = 0.0005 1/s: over 5 s the decay is linear to within a fraction of a count.
        let d = two_wheels(1.0, 0.0005, 0.2, (0.2, 0.7));
        let f = fit_coast_data("f", seg(CoastMotion::Translation), &d, 31.5).unwrap();
        assert!(!f.identified, "{f:?}");
        let c = f.coulomb_only.expect("the alternative estimate");
        assert!(c.deceleration.contains(0.2) || (c.deceleration.value - 0.2).abs() < 0.002);
        assert!((c.coulomb.value - 31.5 * 0.2).abs() < 0.1, "{c:?}");
        if let Some(u) = c.damping_upper_bound {
            assert!((0.0..2.0).contains(&u), "{u}");
        }
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        let s = seg(CoastMotion::Translation);
        let t: Vec<f64> = (0..5).map(|i| i as f64).collect();
        assert!(matches!(
            fit_coast_down("x", s, &t, &t, 1.0),
            Err(DampingError::TooFewSamples { .. })
        ));
        let t: Vec<f64> = (0..50).map(|i| i as f64 * 0.01).collect();
        let zeros = vec![0.0; 50];
        assert!(matches!(
            fit_coast_down("x", s, &t, &zeros, 1.0),
            Err(DampingError::NoDecay { .. })
        ));
        // Constant speed: moves, never slows down.
        let y: Vec<f64> = t.iter().map(|t| 0.8 * t).collect();
        assert!(matches!(
            fit_coast_down("x", s, &t, &y, 1.0),
            Err(DampingError::NoDecay { .. })
        ));
        let mut bad = y.clone();
        bad[7] = f64::NAN;
        assert!(matches!(
            fit_coast_down("x", s, &t, &bad, 1.0),
            Err(DampingError::NotFinite { index: 7, .. })
        ));
        let mut back = t.clone();
        back[9] = back[8] - 0.001;
        assert!(matches!(
            fit_coast_down("x", s, &back, &y, 1.0),
            Err(DampingError::TimeNotIncreasing { index: 9, .. })
        ));
        assert!(matches!(
            fit_coast_down("x", s, &t, &y, 0.0),
            Err(DampingError::InvalidParameter { .. })
        ));
        // A trace that never moves.
        let tr = WheelTrace::from_distances("still", t.clone(), zeros.clone(), zeros).unwrap();
        assert!(matches!(
            find_coast_downs("still", &tr, 0.32, &SegmentOptions::default()),
            Err(DampingError::NoMotion { .. })
        ));
    }
}
