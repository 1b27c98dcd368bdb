//! Planar rigid transforms SE(2): the walker's pose on the floor.

use super::{angle_diff, wrap_angle};
use nalgebra::{Matrix2, Matrix2x3, Matrix3, Vector2};
use std::ops::Mul;

/// A planar pose: position in metres and heading in radians (counter-clockwise from +x),
/// read as the transform `world_from_body`. The heading is always kept wrapped to (-pi, pi].
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Pose2 {
    pub x: f64,
    pub y: f64,
    pub heading: f64,
}

impl Pose2 {
    pub const IDENTITY: Pose2 = Pose2 {
        x: 0.0,
        y: 0.0,
        heading: 0.0,
    };

    pub fn new(x: f64, y: f64, heading: f64) -> Self {
        Pose2 {
            x,
            y,
            heading: wrap_angle(heading),
        }
    }

    pub fn translation(&self) -> Vector2<f64> {
        Vector2::new(self.x, self.y)
    }

    /// `self * other`: the pose `other`, given relative to `self`, expressed in `self`'s parent frame.
    pub fn compose(&self, other: &Pose2) -> Pose2 {
        let (s, c) = self.heading.sin_cos();
        Pose2::new(
            self.x + c * other.x - s * other.y,
            self.y + s * other.x + c * other.y,
            self.heading + other.heading,
        )
    }

    /// The inverse transform (`body_from_world` for a `world_from_body` pose).
    pub fn inverse(&self) -> Pose2 {
        let (s, c) = self.heading.sin_cos();
        Pose2::new(
            -c * self.x - s * self.y,
            s * self.x - c * self.y,
            -self.heading,
        )
    }

    /// `self^-1 * other`: where `other` is, seen from `self`.
    pub fn relative_to(&self, other: &Pose2) -> Pose2 {
        self.inverse().compose(other)
    }

    /// Maps a point given in this pose's body frame into the parent frame.
    pub fn transform_point(&self, p: Vector2<f64>) -> Vector2<f64> {
        let (s, c) = self.heading.sin_cos();
        Vector2::new(self.x + c * p.x - s * p.y, self.y + s * p.x + c * p.y)
    }

    /// Maps a point given in the parent frame into this pose's body frame.
    pub fn inverse_transform_point(&self, p: Vector2<f64>) -> Vector2<f64> {
        let (s, c) = self.heading.sin_cos();
        let d = p - self.translation();
        Vector2::new(c * d.x + s * d.y, -s * d.x + c * d.y)
    }

    /// [`Self::inverse_transform_point`] with uncertainty, linearised: the body-frame point and
    /// its covariance when this pose has covariance `pose_cov` (x, y, heading) and the point
    /// `point_cov`, the two independent.
    pub fn inverse_transform_point_with_covariance(
        &self,
        p: Vector2<f64>,
        pose_cov: &Matrix3<f64>,
        point_cov: &Matrix2<f64>,
    ) -> (Vector2<f64>, Matrix2<f64>) {
        let q = self.inverse_transform_point(p);
        let (s, c) = self.heading.sin_cos();
        // q = R^T (p - t): d q / d t = -R^T, d q / d heading = (q.y, -q.x), d q / d p = R^T.
        let rt = Matrix2::new(c, s, -s, c);
        let j = Matrix2x3::new(-c, -s, q.y, s, -c, -q.x);
        let cov = j * pose_cov * j.transpose() + rt * point_cov * rt.transpose();
        (q, 0.5 * (cov + cov.transpose()))
    }

    /// Interpolates between two poses: translation linearly, heading along the shorter arc.
    /// `t = 0` gives `self`, `t = 1` gives `other`.
    pub fn interpolate(&self, other: &Pose2, t: f64) -> Pose2 {
        Pose2::new(
            self.x + t * (other.x - self.x),
            self.y + t * (other.y - self.y),
            self.heading + t * angle_diff(other.heading, self.heading),
        )
    }

    /// The homogeneous 3x3 matrix of the transform.
    pub fn to_matrix(&self) -> Matrix3<f64> {
        let (s, c) = self.heading.sin_cos();
        Matrix3::new(c, -s, self.x, s, c, self.y, 0.0, 0.0, 1.0)
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.heading.is_finite()
    }
}

impl Mul for Pose2 {
    type Output = Pose2;
    fn mul(self, rhs: Pose2) -> Pose2 {
        self.compose(&rhs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_pose(rng: &mut ChaCha8Rng) -> Pose2 {
        Pose2::new(
            rng.random_range(-10.0..10.0),
            rng.random_range(-10.0..10.0),
            rng.random_range(-4.0..4.0),
        )
    }

    fn close(a: &Pose2, b: &Pose2) -> bool {
        (a.x - b.x).abs() < 1e-9
            && (a.y - b.y).abs() < 1e-9
            && angle_diff(a.heading, b.heading).abs() < 1e-9
    }

    #[test]
    fn group_laws_hold_on_random_poses() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..1000 {
            let (a, b, c) = (
                random_pose(&mut rng),
                random_pose(&mut rng),
                random_pose(&mut rng),
            );
            assert!(close(&(a * Pose2::IDENTITY), &a));
            assert!(close(&(Pose2::IDENTITY * a), &a));
            assert!(close(&(a * a.inverse()), &Pose2::IDENTITY));
            assert!(close(&(a.inverse() * a), &Pose2::IDENTITY));
            assert!(close(&((a * b) * c), &(a * (b * c))));
            assert!(close(&(a * a.relative_to(&b)), &b));
            // Composition agrees with the homogeneous matrices.
            let m = a.to_matrix() * b.to_matrix();
            let ab = a * b;
            assert!((m - ab.to_matrix()).abs().max() < 1e-9);
        }
    }

    #[test]
    fn points_round_trip() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        for _ in 0..100 {
            let a = random_pose(&mut rng);
            let p = Vector2::new(rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0));
            let q = a.inverse_transform_point(a.transform_point(p));
            assert!((p - q).norm() < 1e-9);
            assert!((a.inverse().transform_point(p) - a.inverse_transform_point(p)).norm() < 1e-9);
        }
    }

    #[test]
    fn point_ahead_of_a_left_facing_pose_is_to_the_left() {
        let p = Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2);
        let q = p.transform_point(Vector2::new(1.0, 0.0));
        assert!((q - Vector2::new(1.0, 3.0)).norm() < 1e-12);
    }

    #[test]
    fn interpolation_takes_the_short_way_round() {
        let a = Pose2::new(0.0, 0.0, 3.0);
        let b = Pose2::new(2.0, 4.0, -3.0);
        let m = a.interpolate(&b, 0.5);
        assert!((m.x - 1.0).abs() < 1e-12 && (m.y - 2.0).abs() < 1e-12);
        assert!(
            (m.heading.abs() - std::f64::consts::PI).abs() < 1e-9,
            "{}",
            m.heading
        );
        assert!(close(&a.interpolate(&b, 0.0), &a));
        assert!(close(&a.interpolate(&b, 1.0), &b));
    }
}
