//! Exact small-count statistics for collision totals: Poisson confidence intervals and the
//! conditional binomial test of two Poisson counts (the test under which the thesis's 25 vs 14
//! collisions in 10 trials each gives p = 0.11).

/// ln(k!) by summation (counts here are small; exact enough to 1e-12 relative).
fn ln_factorial(k: u64) -> f64 {
    (2..=k).map(|i| (i as f64).ln()).sum()
}

/// P(X <= k) for X ~ Poisson(lambda).
pub fn poisson_cdf(k: u64, lambda: f64) -> f64 {
    if lambda <= 0.0 {
        return 1.0;
    }
    let mut sum = 0.0;
    for i in 0..=k {
        sum += (i as f64 * lambda.ln() - lambda - ln_factorial(i)).exp();
    }
    sum.min(1.0)
}

/// The exact (Garwood) two-sided confidence interval of a Poisson mean from one count.
pub fn poisson_interval(count: u64, confidence: f64) -> (f64, f64) {
    let alpha = 1.0 - confidence;
    // Upper: P(X <= count; upper) = alpha / 2. Lower: P(X >= count; lower) = alpha / 2.
    let solve = |target: f64, k: u64| -> f64 {
        let (mut lo, mut hi) = (0.0, 10.0 * (k as f64 + 10.0));
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if poisson_cdf(k, mid) > target {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    };
    let upper = solve(alpha / 2.0, count);
    let lower = if count == 0 {
        0.0
    } else {
        solve(1.0 - alpha / 2.0, count - 1)
    };
    (lower, upper)
}

/// Two-sided exact p-value that two Poisson counts `a` (over `exposure_a` trials) and `b` (over
/// `exposure_b`) have the same rate: conditional on the total, `a` is binomial with
/// p = exposure_a / (exposure_a + exposure_b); twice the smaller tail, capped at 1.
pub fn poisson_rate_test(a: u64, exposure_a: f64, b: u64, exposure_b: f64) -> f64 {
    let n = a + b;
    if n == 0 {
        return 1.0;
    }
    let p = exposure_a / (exposure_a + exposure_b);
    let ln_pmf = |i: u64| {
        ln_factorial(n) - ln_factorial(i) - ln_factorial(n - i)
            + i as f64 * p.ln()
            + (n - i) as f64 * (1.0 - p).ln()
    };
    let lower: f64 = (0..=a).map(|i| ln_pmf(i).exp()).sum();
    let upper: f64 = (a..=n).map(|i| ln_pmf(i).exp()).sum();
    (2.0 * lower.min(upper)).min(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_thesis_comparison_is_not_significant() {
        // 25 collisions manual vs 14 open loop, 10 trials each: p = 2 P(Bin(39, 1/2) <= 14) = 0.109.
        let p = poisson_rate_test(14, 10.0, 25, 10.0);
        assert!((p - 0.1085).abs() < 0.002, "{p}");
        // Symmetric in the order of the two.
        assert!((poisson_rate_test(25, 10.0, 14, 10.0) - p).abs() < 1e-12);
        // Equal counts: no evidence at all.
        assert!((poisson_rate_test(20, 10.0, 20, 10.0) - 1.0).abs() < 1e-12);
        // A large difference over many trials is significant.
        assert!(poisson_rate_test(250, 100.0, 140, 100.0) < 1e-6);
    }

    #[test]
    fn poisson_intervals_match_the_tables() {
        // Garwood's exact 95% limits: 0 -> [0, 3.689], 1 -> [0.0253, 5.572], 10 -> [4.795, 18.39].
        let close = |a: f64, b: f64| (a - b).abs() < 2e-3;
        let (l, u) = poisson_interval(0, 0.95);
        assert!(l == 0.0 && close(u, 3.689), "{l} {u}");
        let (l, u) = poisson_interval(1, 0.95);
        assert!(close(l, 0.0253) && close(u, 5.572), "{l} {u}");
        let (l, u) = poisson_interval(10, 0.95);
        assert!(close(l, 4.795) && close(u, 18.39), "{l} {u}");
        // The CDF sums to one in the limit and is monotone in lambda.
        assert!((poisson_cdf(200, 10.0) - 1.0).abs() < 1e-12);
        assert!(poisson_cdf(5, 3.0) > poisson_cdf(5, 4.0));
    }
}
