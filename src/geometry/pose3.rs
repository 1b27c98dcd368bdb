//! Spatial rigid transforms SE(3), as nalgebra isometries. TUM trajectory files store these.

use super::Pose2;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

/// A rigid transform in 3-D (`a_from_b` by the crate's naming rule).
pub type Pose3 = Isometry3<f64>;

/// Lifts a floor pose into 3-D: z = 0, rotation about +z by the heading.
pub fn pose3_from_pose2(p: &Pose2) -> Pose3 {
    Isometry3::from_parts(
        Translation3::new(p.x, p.y, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), p.heading),
    )
}

/// Projects a 3-D pose onto the floor: x, y and the heading of its x axis in the x-y plane.
pub fn pose2_from_pose3(p: &Pose3) -> Pose2 {
    let x_axis = p.rotation * Vector3::x();
    Pose2::new(p.translation.x, p.translation.y, x_axis.y.atan2(x_axis.x))
}

/// Builds a pose from TUM's `tx ty tz qx qy qz qw`, normalising the quaternion.
/// Returns `None` when the quaternion is zero or not finite.
pub fn pose3_from_tum(t: [f64; 3], q_xyzw: [f64; 4]) -> Option<Pose3> {
    let q = Quaternion::new(q_xyzw[3], q_xyzw[0], q_xyzw[1], q_xyzw[2]);
    let n = q.norm();
    if !n.is_finite() || n < 1e-9 || t.iter().any(|v| !v.is_finite()) {
        return None;
    }
    Some(Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_quaternion(q),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose2_round_trips_through_3d() {
        for k in -20..20 {
            let p = Pose2::new(k as f64 * 0.3, -0.7 * k as f64, k as f64 * 0.41);
            let q = pose2_from_pose3(&pose3_from_pose2(&p));
            assert!((p.x - q.x).abs() < 1e-12 && (p.y - q.y).abs() < 1e-12);
            assert!(crate::geometry::angle_diff(p.heading, q.heading).abs() < 1e-12);
        }
    }

    #[test]
    fn composition_matches_between_2d_and_3d() {
        let a = Pose2::new(1.0, 2.0, 0.5);
        let b = Pose2::new(-0.3, 0.8, 2.9);
        let ab3 = pose3_from_pose2(&a) * pose3_from_pose2(&b);
        let ab = pose2_from_pose3(&ab3);
        let expect = a * b;
        assert!((ab.x - expect.x).abs() < 1e-12 && (ab.y - expect.y).abs() < 1e-12);
        assert!(crate::geometry::angle_diff(ab.heading, expect.heading).abs() < 1e-12);
    }

    #[test]
    fn tum_rejects_degenerate_quaternions() {
        assert!(pose3_from_tum([0.0; 3], [0.0; 4]).is_none());
        assert!(pose3_from_tum([f64::NAN, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]).is_none());
        let p = pose3_from_tum([1.0, 2.0, 3.0], [0.0, 0.0, 0.0, 2.0]).unwrap();
        assert!((p.rotation.angle()).abs() < 1e-12);
    }
}
