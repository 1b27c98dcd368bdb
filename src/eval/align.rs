//! Least-squares alignment of an estimated trajectory onto a reference (Umeyama 1991).
//!
//! Estimates live in their own world frame (a SLAM map, the odometry start), so the absolute
//! error is only meaningful after removing the unknown frame change. evo's `-a` is SE(3) Umeyama
//! without scale, `-as` Sim(3); [`Alignment::Se2`] is the walker's case: rotation about z and an
//! x-y shift only, because the floor plane and gravity direction are known.

use super::{check_trajectory, EvalError};
use crate::dataset::Trajectory;
use crate::geometry::Pose3;
use nalgebra::{Matrix2, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use std::fmt;
use std::str::FromStr;

/// Which transform is estimated to bring the estimate onto the reference.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Alignment {
    /// Compare as recorded.
    #[default]
    None,
    /// Rotation about z plus x-y translation (ground-plane trajectories); z is left untouched.
    Se2,
    /// Rotation and translation (evo `-a`).
    Se3,
    /// Rotation, translation and uniform scale (evo `-as`), for monocular estimates.
    Sim3,
}

impl Alignment {
    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Alignment::None => "none",
            Alignment::Se2 => "se2",
            Alignment::Se3 => "se3",
            Alignment::Sim3 => "sim3",
        }
    }

    /// Fewest associated poses accepted: three, the least that can fix a 3-D rotation
    /// (SE(2) could do with two, but one rule is easier to reason about).
    pub const MIN_POSES: usize = 3;
}

impl fmt::Display for Alignment {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Alignment {
    type Err = EvalError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "none" => Ok(Alignment::None),
            "se2" => Ok(Alignment::Se2),
            "se3" => Ok(Alignment::Se3),
            "sim3" => Ok(Alignment::Sim3),
            _ => Err(EvalError::InvalidParameter(format!(
                "unknown alignment `{s}` (expected none, se2, se3 or sim3)"
            ))),
        }
    }
}

/// A similarity transform `x -> scale * rotation * x + translation` (scale 1 for rigid ones).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Similarity {
    pub rotation: Rotation3<f64>,
    pub translation: Vector3<f64>,
    pub scale: f64,
}

impl Similarity {
    pub fn identity() -> Self {
        Similarity {
            rotation: Rotation3::identity(),
            translation: Vector3::zeros(),
            scale: 1.0,
        }
    }

    /// Maps a point.
    pub fn apply_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * (p * self.scale) + self.translation
    }

    /// Maps a pose as evo does: its translation is scaled, then the rigid part is applied on
    /// the left; the orientation is only rotated (a scale has no meaning for it).
    pub fn apply_pose(&self, p: &Pose3) -> Pose3 {
        let t = self.apply_point(&p.translation.vector);
        let r = UnitQuaternion::from_rotation_matrix(&self.rotation) * p.rotation;
        Pose3::from_parts(Translation3::from(t), r)
    }
}

/// Relative threshold under which a singular value of the cross-covariance counts as zero.
/// evo uses machine epsilon in absolute terms, which depends on the trajectory's size in metres;
/// a relative threshold gives the same answer for real data and still catches collinear sets.
const RANK_TOL: f64 = 1e-12;

/// Umeyama's closed form: the similarity (or, without `with_scale`, the rigid transform)
/// minimising `sum |target_i - (c R source_i + t)|^2`.
///
/// Fails when fewer than three points are given or the points do not determine the rotation
/// (all coincident or collinear): the cross-covariance then has rank below 2.
pub fn umeyama(
    source: &[Vector3<f64>],
    target: &[Vector3<f64>],
    with_scale: bool,
) -> Result<Similarity, EvalError> {
    let alignment = if with_scale {
        Alignment::Sim3
    } else {
        Alignment::Se3
    };
    check_points(alignment, source, target)?;
    let n = source.len() as f64;
    let mean_x = source.iter().sum::<Vector3<f64>>() / n;
    let mean_y = target.iter().sum::<Vector3<f64>>() / n;
    let mut cov = Matrix3::zeros();
    let mut sigma_x = 0.0;
    for (x, y) in source.iter().zip(target) {
        let dx = x - mean_x;
        cov += (y - mean_y) * dx.transpose();
        sigma_x += dx.norm_squared();
    }
    cov /= n;
    sigma_x /= n;
    let svd = cov.svd(true, true);
    let (u, v_t) = match (svd.u, svd.v_t) {
        (Some(u), Some(v_t)) => (u, v_t),
        _ => return Err(degenerate(alignment, "SVD did not converge")),
    };
    let d = svd.singular_values;
    if !d.iter().all(|s| s.is_finite()) {
        return Err(degenerate(alignment, "positions are not finite"));
    }
    let mut sorted = [d[0], d[1], d[2]];
    sorted.sort_by(|a, b| b.total_cmp(a));
    if sorted[0] <= f64::EPSILON * f64::EPSILON || sorted[1] <= RANK_TOL * sorted[0] {
        return Err(degenerate(
            alignment,
            "the positions are coincident or collinear, so the rotation is undetermined",
        ));
    }
    // Kabsch: flip the axis of the smallest singular value if U V^T would be a reflection.
    let mut s = Vector3::new(1.0, 1.0, 1.0);
    if u.determinant() * v_t.determinant() < 0.0 {
        s[d.imin()] = -1.0;
    }
    let r = u * Matrix3::from_diagonal(&s) * v_t;
    let c = if with_scale {
        d.component_mul(&s).sum() / sigma_x
    } else {
        1.0
    };
    let rotation = Rotation3::from_matrix_unchecked(r);
    Ok(Similarity {
        rotation,
        translation: mean_y - rotation * mean_x * c,
        scale: c,
    })
}

/// The planar variant: rotation about z and x-y translation fitted to the x-y coordinates
/// only. z is ignored for the fit and the returned transform has zero z translation, so the
/// estimate's heights are kept and still count in the error. Collinear positions are fine in
/// the plane (a line fixes the heading); only coincident ones are rejected.
pub fn umeyama_se2(
    source: &[Vector3<f64>],
    target: &[Vector3<f64>],
) -> Result<Similarity, EvalError> {
    let alignment = Alignment::Se2;
    check_points(alignment, source, target)?;
    let n = source.len() as f64;
    let mean_x = source
        .iter()
        .map(|p| p.xy())
        .sum::<nalgebra::Vector2<f64>>()
        / n;
    let mean_y = target
        .iter()
        .map(|p| p.xy())
        .sum::<nalgebra::Vector2<f64>>()
        / n;
    let mut cov = Matrix2::zeros();
    for (x, y) in source.iter().zip(target) {
        cov += (y.xy() - mean_y) * (x.xy() - mean_x).transpose();
    }
    cov /= n;
    let svd = cov.svd(true, true);
    let (u, v_t) = match (svd.u, svd.v_t) {
        (Some(u), Some(v_t)) => (u, v_t),
        _ => return Err(degenerate(alignment, "SVD did not converge")),
    };
    let d = svd.singular_values;
    if !d.iter().all(|s| s.is_finite()) {
        return Err(degenerate(alignment, "positions are not finite"));
    }
    if d.max() <= f64::EPSILON * f64::EPSILON {
        return Err(degenerate(
            alignment,
            "the positions coincide in the x-y plane, so the heading is undetermined",
        ));
    }
    let mut s = nalgebra::Vector2::new(1.0, 1.0);
    if u.determinant() * v_t.determinant() < 0.0 {
        s[d.imin()] = -1.0;
    }
    let r2 = u * Matrix2::from_diagonal(&s) * v_t;
    let yaw = r2[(1, 0)].atan2(r2[(0, 0)]);
    let rotation = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw);
    let t2 = mean_y - r2 * mean_x;
    Ok(Similarity {
        rotation,
        translation: Vector3::new(t2.x, t2.y, 0.0),
        scale: 1.0,
    })
}

/// Checks sizes and finiteness before the SVD (whose iteration need not end on NaN input).
fn check_points(
    alignment: Alignment,
    source: &[Vector3<f64>],
    target: &[Vector3<f64>],
) -> Result<(), EvalError> {
    if source.len() != target.len() {
        return Err(EvalError::LengthMismatch {
            reference: target.len(),
            estimate: source.len(),
        });
    }
    if source.len() < Alignment::MIN_POSES {
        return Err(EvalError::TooFewPoses {
            alignment,
            needed: Alignment::MIN_POSES,
            found: source.len(),
        });
    }
    if source
        .iter()
        .chain(target)
        .any(|p| !p.iter().all(|v| v.is_finite()))
    {
        return Err(degenerate(alignment, "positions are not finite"));
    }
    Ok(())
}

fn degenerate(alignment: Alignment, reason: &str) -> EvalError {
    EvalError::Degenerate {
        alignment,
        reason: reason.into(),
    }
}

/// Estimates the `alignment` transform from the positions of two associated trajectories
/// (pose `k` of one belongs to pose `k` of the other). `Alignment::None` gives the identity.
pub fn estimate_alignment(
    reference: &[Vector3<f64>],
    estimate: &[Vector3<f64>],
    alignment: Alignment,
) -> Result<Similarity, EvalError> {
    match alignment {
        Alignment::None => Ok(Similarity::identity()),
        Alignment::Se2 => umeyama_se2(estimate, reference),
        Alignment::Se3 => umeyama(estimate, reference, false),
        Alignment::Sim3 => umeyama(estimate, reference, true),
    }
}

/// Aligns an associated `estimate` onto `reference`, returning the moved estimate and the
/// transform used.
pub fn align_trajectory(
    estimate: &Trajectory,
    reference: &Trajectory,
    alignment: Alignment,
) -> Result<(Trajectory, Similarity), EvalError> {
    check_trajectory(reference, "reference")?;
    check_trajectory(estimate, "estimate")?;
    let positions = |t: &Trajectory| -> Vec<Vector3<f64>> {
        t.poses.iter().map(|p| p.translation.vector).collect()
    };
    let s = estimate_alignment(&positions(reference), &positions(estimate), alignment)?;
    let moved = Trajectory {
        stamps: estimate.stamps.clone(),
        poses: estimate.poses.iter().map(|p| s.apply_pose(p)).collect(),
    };
    Ok((moved, s))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Frobenius distance of two rotations (precise near zero, unlike an `acos` angle).
    fn rot_diff(a: &Rotation3<f64>, b: &Rotation3<f64>) -> f64 {
        (a.matrix() - b.matrix()).norm()
    }

    fn random_points(rng: &mut ChaCha8Rng, n: usize) -> Vec<Vector3<f64>> {
        (0..n)
            .map(|_| {
                Vector3::new(
                    rng.random_range(-5.0..5.0),
                    rng.random_range(-5.0..5.0),
                    rng.random_range(-1.0..1.0),
                )
            })
            .collect()
    }

    fn random_rotation(rng: &mut ChaCha8Rng) -> Rotation3<f64> {
        let axis = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        Rotation3::new(axis.normalize() * rng.random_range(-3.0..3.0))
    }

    #[test]
    fn recovers_known_se3_and_sim3() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for trial in 0..20 {
            let truth = Similarity {
                rotation: random_rotation(&mut rng),
                translation: Vector3::new(
                    rng.random_range(-10.0..10.0),
                    rng.random_range(-10.0..10.0),
                    rng.random_range(-10.0..10.0),
                ),
                scale: if trial % 2 == 0 {
                    1.0
                } else {
                    rng.random_range(0.2..5.0)
                },
            };
            let x = random_points(&mut rng, 3 + trial);
            let y: Vec<_> = x.iter().map(|p| truth.apply_point(p)).collect();
            let got = umeyama(&x, &y, trial % 2 == 1).unwrap();
            assert!(rot_diff(&got.rotation, &truth.rotation) < 1e-9, "{trial}");
            assert!(
                (got.translation - truth.translation).norm() < 1e-9,
                "{trial}"
            );
            assert!((got.scale - truth.scale).abs() < 1e-9, "{trial}");
        }
    }

    #[test]
    fn recovers_known_se2_and_keeps_z() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for trial in 0..20 {
            let yaw = rng.random_range(-3.1..3.1);
            let truth = Similarity {
                rotation: Rotation3::from_axis_angle(&Vector3::z_axis(), yaw),
                translation: Vector3::new(
                    rng.random_range(-9.0..9.0),
                    rng.random_range(-9.0..9.0),
                    0.0,
                ),
                scale: 1.0,
            };
            let x = random_points(&mut rng, 3 + trial);
            let y: Vec<_> = x.iter().map(|p| truth.apply_point(p)).collect();
            let got = umeyama_se2(&x, &y).unwrap();
            assert!(rot_diff(&got.rotation, &truth.rotation) < 1e-9);
            assert!((got.translation - truth.translation).norm() < 1e-9);
            // A z offset is not absorbed by the planar alignment.
            let lifted: Vec<_> = y.iter().map(|p| p + Vector3::new(0.0, 0.0, 0.5)).collect();
            let got = umeyama_se2(&x, &lifted).unwrap();
            assert!(got.translation.z == 0.0 && rot_diff(&got.rotation, &truth.rotation) < 1e-9);
        }
        // Collinear points determine a planar heading.
        let line: Vec<_> = (0..5).map(|k| Vector3::new(k as f64, 0.0, 0.0)).collect();
        let rot = Rotation3::from_axis_angle(&Vector3::z_axis(), 0.7);
        let moved: Vec<_> = line.iter().map(|p| rot * p).collect();
        let got = umeyama_se2(&line, &moved).unwrap();
        assert!(rot_diff(&got.rotation, &rot) < 1e-12);
    }

    #[test]
    fn degenerate_sets_are_errors() {
        let line: Vec<_> = (0..10)
            .map(|k| Vector3::new(k as f64, 2.0 * k as f64, 1.0))
            .collect();
        for scale in [false, true] {
            assert!(matches!(
                umeyama(&line, &line, scale),
                Err(EvalError::Degenerate { .. })
            ));
        }
        let same = vec![Vector3::new(1.0, 2.0, 3.0); 5];
        assert!(matches!(
            umeyama(&same, &same, true),
            Err(EvalError::Degenerate { .. })
        ));
        assert!(matches!(
            umeyama_se2(&same, &same),
            Err(EvalError::Degenerate { .. })
        ));
        let two = &line[..2];
        assert!(matches!(
            umeyama(two, two, false),
            Err(EvalError::TooFewPoses { found: 2, .. })
        ));
        assert!(umeyama(&line[..3], &line[..4], false).is_err());
        let nan = vec![Vector3::new(f64::NAN, 0.0, 0.0); 4];
        assert!(umeyama(&nan, &nan, false).is_err());
        assert!(umeyama_se2(&nan, &nan).is_err());
    }

    #[test]
    fn names_round_trip() {
        for a in [
            Alignment::None,
            Alignment::Se2,
            Alignment::Se3,
            Alignment::Sim3,
        ] {
            assert_eq!(a.name().parse::<Alignment>().unwrap(), a);
        }
        assert!("se4".parse::<Alignment>().is_err());
    }
}
