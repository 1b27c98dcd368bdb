//! Importance weights in log space, effective sample size, low-variance resampling and the
//! weighted pose estimate, shared by the particle filters.
//!
//! Weights are kept as logarithms normalised so that their exponentials sum to one: a product of
//! hundreds of small likelihoods never underflows to zero, and the weights stay comparable.

use super::motion_model::Increment;
use crate::geometry::{angle_diff, circular_mean, Pose2};
use nalgebra::{Matrix3, Vector3};
use rand::Rng;

/// Normalises log weights in place (log-sum-exp). Returns `false`, leaving the weights uniform,
/// when none is finite: every particle was ruled out, the filter has collapsed.
pub fn normalize_log_weights(log_w: &mut [f64]) -> bool {
    let max = log_w
        .iter()
        .copied()
        .filter(|w| w.is_finite())
        .fold(f64::NEG_INFINITY, f64::max);
    if !max.is_finite() {
        let uniform = -(log_w.len().max(1) as f64).ln();
        log_w.fill(uniform);
        return false;
    }
    let sum: f64 = log_w
        .iter()
        .map(|w| if w.is_finite() { (w - max).exp() } else { 0.0 })
        .sum();
    let log_sum = max + sum.ln();
    for w in log_w.iter_mut() {
        *w = if w.is_finite() {
            *w - log_sum
        } else {
            f64::NEG_INFINITY
        };
    }
    true
}

/// `1 / sum w_i^2` of normalised log weights: N for equal weights, 1 when one particle has all.
pub fn effective_sample_size(log_w: &[f64]) -> f64 {
    let s: f64 = log_w.iter().map(|w| (2.0 * w).exp()).sum();
    if s > 0.0 {
        1.0 / s
    } else {
        0.0
    }
}

/// Resamples `particles` systematically when the effective sample size drops below `fraction` of
/// their number, then sets the weights uniform. Returns whether it resampled.
pub fn resample_below<T: Clone, R: Rng + ?Sized>(
    particles: &mut Vec<T>,
    log_w: &mut [f64],
    fraction: f64,
    rng: &mut R,
    parents: &mut Vec<usize>,
) -> bool {
    let n = particles.len() as f64;
    if effective_sample_size(log_w) >= fraction * n {
        return false;
    }
    systematic_resample(log_w, rng, parents);
    let next: Vec<T> = parents.iter().map(|&k| particles[k].clone()).collect();
    *particles = next;
    log_w.fill(-n.ln());
    true
}

/// Systematic (low-variance) resampling: one random offset, N evenly spaced pointers into the
/// cumulative weights. Returns the index of the parent of each new particle, in order.
pub fn systematic_resample<R: Rng + ?Sized>(log_w: &[f64], rng: &mut R, parents: &mut Vec<usize>) {
    let n = log_w.len();
    parents.clear();
    if n == 0 {
        return;
    }
    let step = 1.0 / n as f64;
    let mut u = rng.random::<f64>() * step;
    let mut cumulative = log_w[0].exp();
    let mut i = 0;
    for _ in 0..n {
        while u > cumulative && i + 1 < n {
            i += 1;
            cumulative += log_w[i].exp();
        }
        parents.push(i);
        u += step;
    }
}

/// The weighted mean pose (heading as a circular mean) and the weighted covariance about it.
pub fn weighted_pose(
    poses: impl Iterator<Item = Pose2> + Clone,
    log_w: &[f64],
) -> (Pose2, Matrix3<f64>) {
    let (mut x, mut y) = (0.0, 0.0);
    for (p, w) in poses.clone().zip(log_w) {
        let w = w.exp();
        x += w * p.x;
        y += w * p.y;
    }
    let heading = circular_mean(poses.clone().zip(log_w).map(|(p, w)| (p.heading, w.exp())))
        .unwrap_or_else(|| poses.clone().next().map_or(0.0, |p| p.heading));
    let mean = Pose2::new(x, y, heading);
    let mut cov = Matrix3::zeros();
    for (p, w) in poses.zip(log_w) {
        let e = Vector3::new(p.x - x, p.y - y, angle_diff(p.heading, heading));
        cov += w.exp() * e * e.transpose();
    }
    (mean, 0.5 * (cov + cov.transpose()))
}

/// The estimate of particles that have yet to draw the motion `pending`: each is moved by the
/// motion's mean, so that their heading spread swings it (after a blind stretch that is most of
/// the lateral uncertainty, which moving only their mean leaves out), then their weighted pose is
/// taken and the motion's own covariance, at the mean start heading, added.
pub fn weighted_pose_after(
    poses: impl Iterator<Item = Pose2> + Clone,
    log_w: &[f64],
    pending: &Increment,
) -> (Pose2, Matrix3<f64>) {
    let relative = pending.relative;
    let (pose, cov) = weighted_pose(poses.map(move |p| p * relative), log_w);
    let start = Pose2::new(0.0, 0.0, pose.heading - relative.heading);
    let (_, motion_cov) = pending.predict(&start);
    (pose, cov + motion_cov)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use std::f64::consts::PI;

    #[test]
    fn normalised_weights_sum_to_one_even_when_tiny() {
        let mut w = vec![-1000.0, -1001.0, -1002.0, f64::NEG_INFINITY];
        assert!(normalize_log_weights(&mut w));
        let sum: f64 = w.iter().map(|v| v.exp()).sum();
        assert!((sum - 1.0).abs() < 1e-12);
        assert!((w[0] - w[1] - 1.0).abs() < 1e-12);
        assert_eq!(w[3], f64::NEG_INFINITY);
    }

    #[test]
    fn all_ruled_out_is_reported_and_left_uniform() {
        let mut w = vec![
            f64::NEG_INFINITY,
            f64::NAN,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        assert!(!normalize_log_weights(&mut w));
        assert!(w.iter().all(|v| (v.exp() - 0.25).abs() < 1e-12));
        assert!((effective_sample_size(&w) - 4.0).abs() < 1e-9);
    }

    #[test]
    fn ess_limits() {
        let mut one = vec![0.0, f64::NEG_INFINITY, f64::NEG_INFINITY];
        normalize_log_weights(&mut one);
        assert!((effective_sample_size(&one) - 1.0).abs() < 1e-12);
        let mut even = vec![-3.0; 10];
        normalize_log_weights(&mut even);
        assert!((effective_sample_size(&even) - 10.0).abs() < 1e-9);
    }

    #[test]
    fn systematic_resampling_keeps_expected_counts() {
        // Weights 0.5, 0.25, 0.125, 0.125 with 8 particles: each copied exactly 4, 2, 1, 1 times
        // (systematic resampling's count is within one of N w, and exact for multiples of 1/N).
        let mut w: Vec<f64> = [0.5f64, 0.25, 0.125, 0.125]
            .iter()
            .map(|v| v.ln())
            .collect();
        normalize_log_weights(&mut w);
        let mut log_w = Vec::new();
        for v in &w {
            log_w.push(*v);
        }
        // Eight particles: the four above, each twice, weights halved.
        let eight: Vec<f64> = log_w.iter().flat_map(|v| [v - 2f64.ln(); 2]).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut parents = Vec::new();
        for _ in 0..50 {
            systematic_resample(&eight, &mut rng, &mut parents);
            assert_eq!(parents.len(), 8);
            let mut counts = [0usize; 4];
            for p in &parents {
                counts[p / 2] += 1;
            }
            assert_eq!(counts, [4, 2, 1, 1]);
            assert!(parents.windows(2).all(|w| w[0] <= w[1]));
        }
    }

    #[test]
    fn heading_mean_is_circular() {
        let poses = [
            Pose2::new(0.0, 0.0, PI - 0.1),
            Pose2::new(2.0, 0.0, -PI + 0.1),
        ];
        let mut w = vec![0.0, 0.0];
        normalize_log_weights(&mut w);
        let (mean, cov) = weighted_pose(poses.iter().copied(), &w);
        assert!((mean.heading.abs() - PI).abs() < 1e-9, "{}", mean.heading);
        assert!((mean.x - 1.0).abs() < 1e-12);
        assert!((cov[(2, 2)] - 0.01).abs() < 1e-9);
        assert!((cov[(0, 0)] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn pending_motion_is_swung_by_each_particles_heading() {
        // Two particles at the origin, headings +-0.1 rad, yet to move 2 m straight ahead with no
        // noise of its own: they end at (2 cos 0.1, +-2 sin 0.1), so the estimate's lateral
        // variance is (2 sin 0.1)^2, not the zero that moving their mean pose would give.
        let poses = [Pose2::new(0.0, 0.0, 0.1), Pose2::new(0.0, 0.0, -0.1)];
        let mut w = vec![0.0, 0.0];
        normalize_log_weights(&mut w);
        let pending = Increment {
            relative: Pose2::new(2.0, 0.0, 0.0),
            ..Increment::default()
        };
        let (mean, cov) = weighted_pose_after(poses.iter().copied(), &w, &pending);
        assert!((mean.x - 2.0 * 0.1f64.cos()).abs() < 1e-12, "{mean:?}");
        assert!(
            mean.y.abs() < 1e-12 && mean.heading.abs() < 1e-12,
            "{mean:?}"
        );
        assert!(
            (cov[(1, 1)] - (2.0 * 0.1f64.sin()).powi(2)).abs() < 1e-12,
            "{cov}"
        );
        assert!((cov[(2, 2)] - 0.01).abs() < 1e-12, "{cov}");

        // The motion's own covariance is added, rotated into the world at the mean start heading.
        let turned = [Pose2::new(0.0, 0.0, PI / 2.0)];
        let w = vec![0.0];
        let mut noisy = pending;
        noisy.covariance = Matrix3::from_diagonal(&Vector3::new(0.04, 0.0, 0.0));
        let (mean, cov) = weighted_pose_after(turned.iter().copied(), &w, &noisy);
        assert!(
            (mean.y - 2.0).abs() < 1e-12 && mean.x.abs() < 1e-12,
            "{mean:?}"
        );
        assert!(
            (cov[(1, 1)] - 0.04).abs() < 1e-12 && cov[(0, 0)].abs() < 1e-12,
            "{cov}"
        );
    }
}
