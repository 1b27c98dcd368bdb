//! The odometry motion model the particle filters share.
//!
//! Encoder increments arrive at the encoder rate (100 Hz); the filters correct at the frame rate or
//! slower. Between corrections the increments are composed exactly (constant-curvature arcs, as
//! dead reckoning does) into one relative pose with a first-order covariance, and each particle then
//! draws its motion once from that. Drawing per encoder increment would cost 10x more for the same
//! distribution to first order.
//!
//! Noise per increment, with `ds` the axle midpoint's travel and `dphi` the turn: travel variance
//! `alpha_3 |ds| + alpha_4 |dphi|`, heading variance `alpha_1 |dphi| + alpha_2 |ds|` (Thrun et
//! al.'s four parameters, linear in the increment so the result does not depend on the encoder
//! rate), plus on each braked wheel a travel variance `beta * duty^2 * travel`, where `travel` is
//! the faster wheel's: a braked wheel creeps and skids (it can lock and read nothing while the
//! walker moves on), so its encoder under-reads by an amount that grows steeply with the duty.
//! In the simulator on a dusty floor a fully braked wheel's true travel exceeded its encoder's by
//! 0.62 m per metre walked (second moment 0.40 m^2/m), at duty 0.5 by 0.04 m per metre.

use super::dead_reckoning::integrate_arc;
use super::OdometryDelta;
use crate::config::MotionNoiseConfig;
use crate::geometry::Pose2;
use nalgebra::{Matrix2, Matrix3, Matrix3x2, Vector2, Vector3};
use rand::Rng;
use rand_distr::StandardNormal;

/// Turns wheel travel into a noisy relative motion.
#[derive(Debug, Clone)]
pub struct MotionModel {
    pub noise: MotionNoiseConfig,
    pub track_m: f64,
}

/// The motion since the filter last moved its particles, in the frame of the pose it started at.
#[derive(Debug, Clone, PartialEq)]
pub struct Increment {
    pub relative: Pose2,
    /// Covariance of (x, y, heading) of `relative`.
    pub covariance: Matrix3<f64>,
    /// Total |travel| and |turn| accumulated (for "update only after a minimum motion").
    pub travel_m: f64,
    pub turn_rad: f64,
    /// Time of the last increment added.
    pub t: f64,
    pub steps: u32,
    /// Travel (|ds|) while a brake was on (duty above [`BRAKED_DUTY`]): only then may the
    /// encoders be overruled by a scan match that disagrees with them.
    pub braked_m: f64,
    /// Each wheel's counted travel (left, right), summed.
    pub wheels_m: Vector2<f64>,
    /// Covariance of the wheels' true travel about `wheels_m` (slip included), summed: the
    /// motion's uncertainty in the two directions a rear-wheel-driven walker can move.
    pub wheel_covariance: Matrix2<f64>,
}

/// A brake duty above this makes an increment "braked" (the wheel may skid).
pub const BRAKED_DUTY: f64 = 0.05;

impl Default for Increment {
    fn default() -> Self {
        Increment {
            relative: Pose2::IDENTITY,
            covariance: Matrix3::zeros(),
            travel_m: 0.0,
            turn_rad: 0.0,
            t: 0.0,
            steps: 0,
            braked_m: 0.0,
            wheels_m: Vector2::zeros(),
            wheel_covariance: Matrix2::zeros(),
        }
    }
}

impl MotionModel {
    pub fn new(noise: MotionNoiseConfig, track_m: f64) -> Self {
        MotionModel { noise, track_m }
    }

    /// Covariance of (travel, turn) for one encoder increment.
    pub fn increment_covariance(&self, d: &OdometryDelta) -> Matrix2<f64> {
        let n = &self.noise;
        let b = self.track_m;
        let ds = 0.5 * (d.left_m + d.right_m);
        let dphi = (d.right_m - d.left_m) / b;
        let var_s = n.travel_var_per_m * ds.abs() + n.travel_var_per_rad * dphi.abs();
        let var_phi = n.rot_var_per_rad * dphi.abs() + n.rot_var_per_m * ds.abs();
        let slip = self.slip_variance(d);
        let (slip_l, slip_r) = (slip.x, slip.y);
        // (travel, turn) = J (left, right).
        let j = Matrix2::new(0.5, 0.5, -1.0 / b, 1.0 / b);
        Matrix2::new(var_s, 0.0, 0.0, var_phi)
            + j * Matrix2::new(slip_l, 0.0, 0.0, slip_r) * j.transpose()
    }

    /// The braked-wheel slip variance of each wheel (left, right) over one encoder increment.
    pub fn slip_variance(&self, d: &OdometryDelta) -> Vector2<f64> {
        let duty = |x: f64| {
            if x.is_finite() {
                x.clamp(0.0, 1.0)
            } else {
                1.0
            }
        };
        // A braked wheel skids: it can lock and read nothing while the walker moves on, so its
        // slip grows with how far the walker went (the faster wheel), not with its own count.
        let travel = d.left_m.abs().max(d.right_m.abs());
        let k = self.noise.brake_slip_var_per_m * travel;
        Vector2::new(
            k * duty(d.brake_left).powi(2),
            k * duty(d.brake_right).powi(2),
        )
    }

    /// A (travel, turn) covariance of [`MotionModel::increment_covariance`] in wheel space: of
    /// the (left, right) true travel.
    pub fn in_wheel_space(&self, q: &Matrix2<f64>) -> Matrix2<f64> {
        let b = self.track_m;
        // (left, right) = K (travel, turn).
        let k = Matrix2::new(1.0, -0.5 * b, 1.0, 0.5 * b);
        let w = k * q * k.transpose();
        0.5 * (w + w.transpose())
    }
}

impl Increment {
    pub fn is_empty(&self) -> bool {
        self.steps == 0
    }

    /// Composes one encoder increment onto the accumulated motion. Non-finite travel is ignored.
    pub fn add(&mut self, d: &OdometryDelta, model: &MotionModel) {
        if !(d.left_m.is_finite() && d.right_m.is_finite()) {
            return;
        }
        let b = model.track_m;
        let ds = 0.5 * (d.left_m + d.right_m);
        let dphi = (d.right_m - d.left_m) / b;
        let p = self.relative;
        let mid = p.heading + 0.5 * dphi;
        let (s, c) = mid.sin_cos();
        let f = Matrix3::new(1.0, 0.0, -ds * s, 0.0, 1.0, ds * c, 0.0, 0.0, 1.0);
        let g = Matrix3x2::new(c, -0.5 * ds * s, s, 0.5 * ds * c, 0.0, 1.0);
        let q = model.increment_covariance(d);
        let cov = f * self.covariance * f.transpose() + g * q * g.transpose();
        self.covariance = 0.5 * (cov + cov.transpose());
        self.relative = integrate_arc(&p, d.left_m, d.right_m, b);
        self.travel_m += ds.abs();
        self.turn_rad += dphi.abs();
        self.wheels_m += Vector2::new(d.left_m, d.right_m);
        self.wheel_covariance += model.in_wheel_space(&q);
        let braked = |x: f64| !x.is_finite() || x > BRAKED_DUTY;
        if braked(d.brake_left) || braked(d.brake_right) {
            self.braked_m += ds.abs();
        }
        self.t = d.t;
        self.steps += 1;
    }

    /// Appends `other` (a motion from where `self` ends) to `self`, with first-order covariance
    /// propagation: the two are independent, `other`'s covariance is rotated into `self`'s start
    /// frame, and `self`'s heading error swings `other`'s translation.
    pub fn compose(&mut self, other: &Increment) {
        let a = self.relative;
        let b = other.relative;
        let (s, c) = a.heading.sin_cos();
        let ja = Matrix3::new(
            1.0,
            0.0,
            -s * b.x - c * b.y,
            0.0,
            1.0,
            c * b.x - s * b.y,
            0.0,
            0.0,
            1.0,
        );
        let jb = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
        let cov = ja * self.covariance * ja.transpose() + jb * other.covariance * jb.transpose();
        self.covariance = 0.5 * (cov + cov.transpose());
        self.relative = a * b;
        self.travel_m += other.travel_m;
        self.turn_rad += other.turn_rad;
        self.braked_m += other.braked_m;
        self.wheels_m += other.wheels_m;
        self.wheel_covariance += other.wheel_covariance;
        if other.steps > 0 {
            self.t = other.t;
        }
        self.steps += other.steps;
    }

    /// Where the motion takes a walker at `pose`: the mean pose and its covariance in the world
    /// frame (the increment's covariance rotated by the start heading).
    pub fn predict(&self, pose: &Pose2) -> (Pose2, Matrix3<f64>) {
        let (s, c) = pose.heading.sin_cos();
        let r = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
        (*pose * self.relative, r * self.covariance * r.transpose())
    }

    /// A sampler drawing this increment's noise (factorised once for all particles).
    pub fn sampler(&self) -> IncrementSampler {
        IncrementSampler {
            relative: self.relative,
            sqrt_cov: symmetric_sqrt(&self.covariance),
        }
    }
}

/// Draws noisy copies of one increment.
#[derive(Debug, Clone)]
pub struct IncrementSampler {
    relative: Pose2,
    sqrt_cov: Matrix3<f64>,
}

impl IncrementSampler {
    /// `pose` moved by one draw of the increment.
    pub fn sample<R: Rng + ?Sized>(&self, pose: &Pose2, rng: &mut R) -> Pose2 {
        let e = self.sqrt_cov * standard_normal3(rng);
        let r = self.relative;
        *pose * Pose2::new(r.x + e.x, r.y + e.y, r.heading + e.z)
    }
}

/// Three independent standard normal draws.
pub fn standard_normal3<R: Rng + ?Sized>(rng: &mut R) -> Vector3<f64> {
    Vector3::new(
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
    )
}

/// A factor `L` with `L L^T = m` for drawing `L z`: the Cholesky factor where `m` is positive
/// definite (a few multiplications); where it is only semi-definite (a wheel-driven walker's
/// motion has no sideways noise of its own, so its covariance is often singular or nearly so)
/// the Cholesky factor with the zero pivots' columns dropped; failing both, [`symmetric_sqrt`]
/// (an eigen decomposition, about ten times the cost).
pub fn draw_factor(m: &Matrix3<f64>) -> Matrix3<f64> {
    let sym = 0.5 * (m + m.transpose());
    match sym.cholesky() {
        Some(c) if c.l_dirty().iter().all(|v| v.is_finite()) => c.unpack(),
        _ => semidefinite_cholesky(&sym).unwrap_or_else(|| symmetric_sqrt(m)),
    }
}

/// The lower-triangular `L` with `L L^T = a` for a symmetric positive semi-definite `a`: a pivot
/// at round-off level (1e-12 of the largest diagonal) counts as zero and its column is left
/// zero. `None` when `a` is not finite or `L L^T` does not give `a` back to 1e-9 of its scale
/// (not semi-definite).
fn semidefinite_cholesky(a: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    if !a.iter().all(|v| v.is_finite()) {
        return None;
    }
    let scale = a[(0, 0)].max(a[(1, 1)]).max(a[(2, 2)]);
    if scale <= 0.0 {
        return None;
    }
    let mut l = Matrix3::zeros();
    for j in 0..3 {
        let pivot = a[(j, j)] - (0..j).map(|k| l[(j, k)] * l[(j, k)]).sum::<f64>();
        if pivot <= 1e-12 * scale {
            continue;
        }
        let root = pivot.sqrt();
        l[(j, j)] = root;
        for i in j + 1..3 {
            let s = a[(i, j)] - (0..j).map(|k| l[(i, k)] * l[(j, k)]).sum::<f64>();
            l[(i, j)] = s / root;
        }
    }
    ((l * l.transpose() - a).abs().max() <= 1e-9 * scale).then_some(l)
}

/// A square root `L` with `L L^T = m` of a symmetric positive semi-definite matrix, through its
/// eigen-decomposition, so a singular covariance (zero noise in some direction) still works.
/// Negative eigenvalues from round-off count as zero.
pub fn symmetric_sqrt(m: &Matrix3<f64>) -> Matrix3<f64> {
    if m.iter().all(|v| *v == 0.0) {
        return Matrix3::zeros();
    }
    let sym = 0.5 * (m + m.transpose());
    if !sym.iter().all(|v| v.is_finite()) {
        return Matrix3::zeros();
    }
    let e = sym.symmetric_eigen();
    let d = Matrix3::from_diagonal(&e.eigenvalues.map(|l| l.max(0.0).sqrt()));
    e.eigenvectors * d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_draw_factor_reproduces_its_covariance_and_takes_singular_ones() {
        let a = Matrix3::new(0.04, 0.01, 0.002, 0.01, 0.09, -0.003, 0.002, -0.003, 0.01);
        let l = draw_factor(&a);
        assert!((l * l.transpose() - a).abs().max() < 1e-15);
        // Positive semi-definite but singular (a partial scan match): the eigen square root.
        let v = Vector3::new(1.0, 2.0, 0.5);
        let singular = v * v.transpose() * 0.01;
        let l = draw_factor(&singular);
        assert!((l * l.transpose() - singular).abs().max() < 1e-12);
        assert_eq!(draw_factor(&Matrix3::zeros()), Matrix3::zeros());
    }

    /// The semi-definite Cholesky factor (no eigen decomposition) on the singular and nearly
    /// singular covariances a walker's motion makes, and its refusal of what is not one.
    #[test]
    fn singular_covariances_are_factored_without_an_eigen_decomposition() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..1000 {
            // Rank 1 and 2 (each column a random direction), and rank 3 at 1e-14 in one direction.
            let mut a = Matrix3::zeros();
            let rank = rng.random_range(1..=3);
            for r in 0..rank {
                let v = Vector3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                );
                let size = if r == 2 {
                    1e-14
                } else {
                    rng.random_range(1e-6..1e-2)
                };
                a += v * v.transpose() * size;
            }
            let l = semidefinite_cholesky(&a).expect("semi-definite");
            let scale = a.diagonal().max();
            assert!((l * l.transpose() - a).abs().max() <= 1e-9 * scale, "{a}");
            assert!(l[(0, 1)] == 0.0 && l[(0, 2)] == 0.0 && l[(1, 2)] == 0.0);
            let d = draw_factor(&a);
            assert!((d * d.transpose() - a).abs().max() <= 1e-9 * scale, "{a}");
        }
        let indefinite = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0);
        assert_eq!(semidefinite_cholesky(&indefinite), None);
        assert_eq!(
            semidefinite_cholesky(&(Matrix3::identity() * f64::NAN)),
            None
        );
    }
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn model() -> MotionModel {
        MotionModel::new(MotionNoiseConfig::default(), 0.64)
    }

    fn delta(l: f64, r: f64, brake_left: f64, brake_right: f64) -> OdometryDelta {
        OdometryDelta {
            t: 0.0,
            dt: 0.01,
            left_m: l,
            right_m: r,
            brake_left,
            brake_right,
        }
    }

    #[test]
    fn the_mean_is_dead_reckoning() {
        let m = model();
        let mut inc = Increment::default();
        let mut dr = Pose2::IDENTITY;
        for k in 0..300 {
            let (l, r) = (0.01, 0.01 + 0.003 * (k as f64 * 0.02).sin());
            inc.add(&delta(l, r, 0.0, 0.0), &m);
            dr = integrate_arc(&dr, l, r, 0.64);
        }
        let start = Pose2::new(1.0, -2.0, 0.7);
        let (mean, _) = inc.predict(&start);
        let expect = start * dr;
        assert!((mean.x - expect.x).abs() < 1e-12 && (mean.y - expect.y).abs() < 1e-12);
        assert!((mean.heading - expect.heading).abs() < 1e-12);
    }

    #[test]
    fn variance_does_not_depend_on_the_encoder_rate() {
        // The same 1 m straight run in 10 and in 1000 increments: the same travel variance.
        let m = model();
        let (mut coarse, mut fine) = (Increment::default(), Increment::default());
        for _ in 0..10 {
            coarse.add(&delta(0.1, 0.1, 0.0, 0.0), &m);
        }
        for _ in 0..1000 {
            fine.add(&delta(0.001, 0.001, 0.0, 0.0), &m);
        }
        let (a, b) = (coarse.covariance[(0, 0)], fine.covariance[(0, 0)]);
        assert!((a - b).abs() < 1e-3 * a, "{a} vs {b}");
        let alpha = MotionNoiseConfig::default();
        let a3 = alpha.travel_var_per_m;
        assert!((a - a3).abs() < 1e-3 * a3, "travel variance after 1 m: {a}");
        // Heading variance after 1 m straight: alpha_2 * 1 m.
        assert!((coarse.covariance[(2, 2)] - alpha.rot_var_per_m).abs() < 1e-12);
    }

    #[test]
    fn a_braked_wheel_adds_noise_on_that_wheel_only() {
        let m = model();
        let free = m.increment_covariance(&delta(0.01, 0.01, 0.0, 0.0));
        let left = m.increment_covariance(&delta(0.01, 0.01, 1.0, 0.0));
        let right = m.increment_covariance(&delta(0.01, 0.01, 0.0, 1.0));
        assert!(left[(1, 1)] > free[(1, 1)] && left[(0, 0)] > free[(0, 0)]);
        // Mirror: the same variances, the travel-turn correlation of opposite sign.
        assert!((left[(0, 0)] - right[(0, 0)]).abs() < 1e-15);
        assert!((left[(1, 1)] - right[(1, 1)]).abs() < 1e-15);
        assert!(left[(0, 1)] < 0.0 && right[(0, 1)] > 0.0 && free[(0, 1)] == 0.0);
        // A NaN duty counts as fully braked (the cautious reading), never as NaN noise.
        let nan = m.increment_covariance(&delta(0.01, 0.01, f64::NAN, 0.0));
        assert_eq!(nan, left);
    }

    #[test]
    fn a_locked_wheel_still_slips() {
        // The left wheel braked to a stop reads nothing while the right one rolls on.
        let m = model();
        let locked = m.increment_covariance(&delta(0.0, 0.01, 1.0, 0.0));
        let free = m.increment_covariance(&delta(0.0, 0.01, 0.0, 0.0));
        assert!(locked[(1, 1)] > free[(1, 1)] + 1e-6, "{locked} vs {free}");
        // Half the duty, a quarter of the slip variance.
        let half = m.increment_covariance(&delta(0.0, 0.01, 0.5, 0.0));
        let ratio = (half[(1, 1)] - free[(1, 1)]) / (locked[(1, 1)] - free[(1, 1)]);
        assert!((ratio - 0.25).abs() < 1e-9, "{ratio}");
    }

    #[test]
    fn samples_have_the_predicted_mean_and_covariance() {
        let m = model();
        let mut inc = Increment::default();
        for _ in 0..100 {
            inc.add(&delta(0.01, 0.012, 0.5, 0.0), &m);
        }
        let start = Pose2::new(0.5, 0.5, 2.0);
        let (mean, cov) = inc.predict(&start);
        let sampler = inc.sampler();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let n = 40_000;
        let draws: Vec<Pose2> = (0..n).map(|_| sampler.sample(&start, &mut rng)).collect();
        let mut mu = Vector3::zeros();
        for p in &draws {
            mu += Vector3::new(
                p.x,
                p.y,
                crate::geometry::angle_diff(p.heading, mean.heading),
            );
        }
        mu /= n as f64;
        let mut c = Matrix3::zeros();
        for p in &draws {
            let e = Vector3::new(
                p.x - mean.x,
                p.y - mean.y,
                crate::geometry::angle_diff(p.heading, mean.heading),
            );
            c += e * e.transpose();
        }
        c /= n as f64;
        assert!(
            (mu.x - mean.x).abs() < 3e-3 && (mu.y - mean.y).abs() < 3e-3,
            "{mu}"
        );
        // First order: agreement within sampling error plus the linearisation's second order.
        for i in 0..3 {
            let rel = (c[(i, i)] - cov[(i, i)]).abs() / cov[(i, i)];
            assert!(
                rel < 0.08,
                "variance {i}: sampled {} predicted {}",
                c[(i, i)],
                cov[(i, i)]
            );
        }
    }

    #[test]
    fn composing_two_increments_is_adding_their_encoder_steps() {
        // The steps of one run split in two halves, composed: the same mean and covariance
        // (the propagation is the same first-order rule, applied in a different grouping).
        let m = model();
        let steps: Vec<_> = (0..200)
            .map(|k| delta(0.01, 0.011 + 0.004 * (k as f64 * 0.05).sin(), 0.3, 0.0))
            .collect();
        let mut whole = Increment::default();
        let (mut first, mut second) = (Increment::default(), Increment::default());
        for (k, d) in steps.iter().enumerate() {
            let d = OdometryDelta { t: k as f64, ..*d };
            whole.add(&d, &m);
            if k < 100 {
                first.add(&d, &m);
            } else {
                second.add(&d, &m);
            }
        }
        first.compose(&second);
        let (a, b) = (first.relative, whole.relative);
        assert!((a.x - b.x).abs() < 1e-12 && (a.y - b.y).abs() < 1e-12);
        assert!((a.heading - b.heading).abs() < 1e-12);
        let rel = (first.covariance - whole.covariance).abs().max() / whole.covariance.abs().max();
        assert!(rel < 0.02, "{} vs {}", first.covariance, whole.covariance);
        assert_eq!(first.steps, 200);
        assert_eq!(first.t, 199.0);
        assert!((first.travel_m - whole.travel_m).abs() < 1e-12);
        // Composing an empty increment changes nothing.
        let before = first.clone();
        first.compose(&Increment::default());
        assert_eq!(first, before);
    }

    #[test]
    fn zero_noise_samples_exactly() {
        let noise = MotionNoiseConfig {
            rot_var_per_rad: 0.0,
            rot_var_per_m: 0.0,
            travel_var_per_m: 0.0,
            travel_var_per_rad: 0.0,
            brake_slip_var_per_m: 0.0,
        };
        let m = MotionModel::new(noise, 0.64);
        let mut inc = Increment::default();
        inc.add(&delta(0.3, 0.5, 1.0, 0.0), &m);
        let s = inc.sampler();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let p = s.sample(&Pose2::IDENTITY, &mut rng);
        assert_eq!(p, inc.relative);
    }
}
