//! Maximum likelihood over non-negative parameters, shared by the noise fits: Fisher scoring
//! with an active set (a parameter on the zero boundary that the score pushes outwards stays
//! there) and a backtracking line search, standard deviations from the observed information,
//! and 95% intervals from the profile likelihood.

use nalgebra::{DMatrix, DVector};

/// Half the chi-square(1) 95% quantile: the profile log-likelihood drop at a 95% bound.
pub const PROFILE_DROP: f64 = 0.5 * 3.841_458_820_694_124;

/// Score, expected and observed Fisher information at one point.
pub struct Derivatives {
    pub score: DVector<f64>,
    pub expected: DMatrix<f64>,
    pub observed: DMatrix<f64>,
}

/// A log-likelihood of parameters that must be >= 0.
pub trait LogLikelihood {
    /// `-inf` where the model is not defined (a singular covariance).
    fn value(&self, theta: &[f64]) -> f64;
    fn derivatives(&self, theta: &[f64]) -> Option<Derivatives>;
}

/// Maximises over the `free` parameters (the others stay as in `theta`), keeping each >= 0.
/// Returns the maximum, its log-likelihood and the iterations taken.
pub fn maximise(lik: &dyn LogLikelihood, theta: &[f64], free: &[bool]) -> (Vec<f64>, f64, usize) {
    let mut theta = theta.to_vec();
    let mut l = lik.value(&theta);
    let mut iterations = 0;
    for _ in 0..300 {
        iterations += 1;
        let Some(d) = lik.derivatives(&theta) else {
            break;
        };
        let act: Vec<usize> = (0..theta.len())
            .filter(|&k| free[k] && !(theta[k] <= 0.0 && d.score[k] <= 0.0))
            .collect();
        if act.is_empty() {
            break;
        }
        let n = act.len();
        let mut info = DMatrix::from_fn(n, n, |i, j| d.expected[(act[i], act[j])]);
        let ridge = 1e-12 * info.trace().max(1e-300);
        for i in 0..n {
            info[(i, i)] += ridge;
        }
        let g = DVector::from_fn(n, |i, _| d.score[act[i]]);
        let Some(step) = info.cholesky().map(|c| c.solve(&g)) else {
            break;
        };
        let mut s = 1.0;
        let mut improved = false;
        for _ in 0..40 {
            let mut trial = theta.clone();
            for (i, &k) in act.iter().enumerate() {
                trial[k] = (theta[k] + s * step[i]).max(0.0);
            }
            let lt = lik.value(&trial);
            if lt > l {
                improved = lt - l > 1e-10 * (1.0 + lt.abs());
                theta = trial;
                l = lt;
                break;
            }
            s *= 0.5;
        }
        if !improved {
            break;
        }
    }
    (theta, l, iterations)
}

/// Standard deviations from the observed information over the free parameters off the
/// boundary; `None` for the others, or where the information is not positive definite.
pub fn standard_deviations(
    lik: &dyn LogLikelihood,
    theta: &[f64],
    free: &[bool],
) -> Vec<Option<f64>> {
    let mut out = vec![None; theta.len()];
    let Some(d) = lik.derivatives(theta) else {
        return out;
    };
    let act: Vec<usize> = (0..theta.len())
        .filter(|&k| free[k] && theta[k] > 0.0)
        .collect();
    let n = act.len();
    let j = DMatrix::from_fn(n, n, |a, b| d.observed[(act[a], act[b])]);
    if let Some(c) = j.cholesky() {
        let cov = c.inverse();
        for (i, &k) in act.iter().enumerate() {
            out[k] = Some(cov[(i, i)].max(0.0).sqrt());
        }
    }
    out
}

/// The 95% profile-likelihood interval of parameter `k` around the maximum `theta` (with
/// log-likelihood `best`): where the maximum over the other free parameters, `k` held fixed,
/// drops by [`PROFILE_DROP`]. The lower bound is 0 when the drop is not reached there; the
/// upper is infinite when it is not reached at all. `sd` sizes the first step outwards.
pub fn profile_interval(
    lik: &dyn LogLikelihood,
    theta: &[f64],
    best: f64,
    free: &[bool],
    k: usize,
    sd: Option<f64>,
) -> (f64, f64) {
    let v = theta[k];
    let mut others = free.to_vec();
    others[k] = false;
    let inside = |x: f64| {
        let mut t = theta.to_vec();
        t[k] = x;
        best - maximise(lik, &t, &others).1 < PROFILE_DROP
    };
    // `a` inside, `b` outside: the crossing between them.
    let bisect = |mut a: f64, mut b: f64| {
        for _ in 0..60 {
            let mid = 0.5 * (a + b);
            if inside(mid) {
                a = mid;
            } else {
                b = mid;
            }
            if (b - a).abs() <= 1e-4 * a.abs().max(b.abs()) {
                break;
            }
        }
        0.5 * (a + b)
    };
    let lower = if v <= 0.0 || inside(0.0) {
        0.0
    } else {
        bisect(v, 0.0)
    };
    let mut step = sd.unwrap_or(0.0).max(0.1 * v).max(1e-12);
    let mut n = 0;
    while inside(v + step) {
        step *= 2.0;
        n += 1;
        if n > 60 {
            return (lower, f64::INFINITY);
        }
    }
    (lower, bisect(v, v + step))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// n draws of N(0, s) summarised by their sum of squares: the ML of s is the mean square.
    struct Variance {
        n: f64,
        ss: f64,
    }

    impl LogLikelihood for Variance {
        fn value(&self, t: &[f64]) -> f64 {
            if t[0] <= 0.0 {
                return f64::NEG_INFINITY;
            }
            -0.5 * (self.n * t[0].ln() + self.ss / t[0])
        }
        fn derivatives(&self, t: &[f64]) -> Option<Derivatives> {
            let s = t[0];
            Some(Derivatives {
                score: DVector::from_element(1, 0.5 * (self.ss / (s * s) - self.n / s)),
                expected: DMatrix::from_element(1, 1, 0.5 * self.n / (s * s)),
                observed: DMatrix::from_element(1, 1, self.ss / s.powi(3) - 0.5 * self.n / (s * s)),
            })
        }
    }

    #[test]
    fn finds_the_mean_square_and_a_chi_square_interval() {
        let lik = Variance { n: 50.0, ss: 100.0 };
        let (t, l, _) = maximise(&lik, &[0.3], &[true]);
        assert!((t[0] - 2.0).abs() < 1e-6, "{t:?}");
        let sd = standard_deviations(&lik, &t, &[true])[0].unwrap();
        // Observed information at the maximum: n / (2 s^2).
        assert!((sd - (2.0 * 4.0 / 50.0f64).sqrt()).abs() < 1e-6);
        let (lo, hi) = profile_interval(&lik, &t, l, &[true], 0, Some(sd));
        // The profile bounds solve n/2 (ln(s/s_hat) + s_hat/s - 1) = 1.92.
        for b in [lo, hi] {
            let drop = 25.0 * ((b / 2.0).ln() + 2.0 / b - 1.0);
            assert!((drop - PROFILE_DROP).abs() < 1e-3, "{b}: {drop}");
        }
        assert!(
            lo < 2.0 && hi > 2.0 && hi - 2.0 > 2.0 - lo,
            "skewed upwards: {lo} {hi}"
        );
    }
}
