//! Absolute trajectory error: distance between associated positions after alignment
//! (evo_ape with its default pose relation `trans_part`).

use super::align::{estimate_alignment, Alignment};
use super::{associate, ErrorStats, EvalError};
use crate::dataset::Trajectory;
use nalgebra::Vector3;

/// Options of [`ape`]; the defaults are evo_ape's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ApeOptions {
    pub alignment: Alignment,
    /// Largest accepted stamp difference for association, in seconds (evo: 0.01).
    pub max_diff: f64,
    /// Added to the estimate's stamps before association, in seconds.
    pub offset: f64,
}

impl Default for ApeOptions {
    fn default() -> Self {
        ApeOptions {
            alignment: Alignment::None,
            max_diff: 0.01,
            offset: 0.0,
        }
    }
}

/// Per-pose translation errors in metres, one per associated pose, in time order.
pub fn ape_errors(
    reference: &Trajectory,
    estimate: &Trajectory,
    options: &ApeOptions,
) -> Result<Vec<f64>, EvalError> {
    let (r, e) = associate(reference, estimate, options.max_diff, options.offset)?;
    let pr: Vec<Vector3<f64>> = r.poses.iter().map(|p| p.translation.vector).collect();
    let pe: Vec<Vector3<f64>> = e.poses.iter().map(|p| p.translation.vector).collect();
    let s = estimate_alignment(&pr, &pe, options.alignment)?;
    Ok(pr
        .iter()
        .zip(&pe)
        .map(|(r, e)| (s.apply_point(e) - r).norm())
        .collect())
}

/// The translational ATE statistics (metres); `matched` is the number of associated poses.
pub fn ape(
    reference: &Trajectory,
    estimate: &Trajectory,
    options: &ApeOptions,
) -> Result<ErrorStats, EvalError> {
    ErrorStats::from_errors(&ape_errors(reference, estimate, options)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Pose3;
    use nalgebra::{Translation3, UnitQuaternion};

    /// A wavy 3-D path with turning orientation, 100 Hz.
    pub(crate) fn wavy(n: usize) -> Trajectory {
        let mut t = Trajectory::default();
        for k in 0..n {
            let s = k as f64 * 0.01;
            t.push(
                100.0 + s,
                Pose3::from_parts(
                    Translation3::new(s.cos() * 3.0, (2.0 * s).sin(), 0.3 * (0.7 * s).sin()),
                    UnitQuaternion::from_euler_angles(0.1 * s.sin(), 0.2 * s.cos(), s),
                ),
            );
        }
        t
    }

    fn transformed(t: &Trajectory, g: &Pose3, noise: f64) -> Trajectory {
        Trajectory {
            stamps: t.stamps.clone(),
            poses: t
                .poses
                .iter()
                .enumerate()
                .map(|(k, p)| {
                    let wobble = Translation3::new(
                        noise * (k as f64).sin(),
                        noise * (k as f64 * 1.3).cos(),
                        0.0,
                    );
                    g * wobble * p
                })
                .collect(),
        }
    }

    #[test]
    fn self_alignment_gives_zero_error() {
        let t = wavy(500);
        for alignment in [
            Alignment::None,
            Alignment::Se2,
            Alignment::Se3,
            Alignment::Sim3,
        ] {
            let s = ape(
                &t,
                &t,
                &ApeOptions {
                    alignment,
                    ..Default::default()
                },
            )
            .unwrap();
            assert!(s.max < 1e-9, "{alignment}: {s:?}");
            assert_eq!(s.matched, 500);
        }
    }

    #[test]
    fn se3_aligned_ate_ignores_a_rigid_transform_of_the_estimate() {
        let gt = wavy(800);
        let est = transformed(&gt, &Pose3::identity(), 0.02);
        let g = Pose3::from_parts(
            Translation3::new(4.0, -2.0, 1.5),
            UnitQuaternion::from_euler_angles(0.4, -0.3, 2.0),
        );
        let moved = transformed(&est, &g, 0.0);
        let opts = ApeOptions {
            alignment: Alignment::Se3,
            ..Default::default()
        };
        let a = ape(&gt, &est, &opts).unwrap();
        let b = ape(&gt, &moved, &opts).unwrap();
        assert!(a.rmse > 1e-3);
        assert!((a.rmse - b.rmse).abs() < 1e-9 && (a.median - b.median).abs() < 1e-9);
        // Unaligned, the transform shows up in full.
        let c = ape(&gt, &moved, &ApeOptions::default()).unwrap();
        assert!(c.rmse > 1.0);
    }

    #[test]
    fn se2_alignment_removes_a_planar_transform() {
        let gt = wavy(300);
        let g = Pose3::from_parts(
            Translation3::new(1.0, 2.0, 0.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, -1.2),
        );
        let moved = transformed(&gt, &g, 0.0);
        let opts = ApeOptions {
            alignment: Alignment::Se2,
            ..Default::default()
        };
        assert!(ape(&gt, &moved, &opts).unwrap().max < 1e-9);
    }

    #[test]
    fn bad_input_is_an_error() {
        let t = wavy(2);
        let opts = ApeOptions {
            alignment: Alignment::Se3,
            ..Default::default()
        };
        assert!(matches!(
            ape(&t, &t, &opts),
            Err(EvalError::TooFewPoses { .. })
        ));
        assert!(matches!(
            ape(&t, &Trajectory::default(), &ApeOptions::default()),
            Err(EvalError::Empty("estimate"))
        ));
        let mut line = Trajectory::default();
        for k in 0..10 {
            line.push(k as f64, Pose3::translation(k as f64, 0.0, 0.0));
        }
        assert!(matches!(
            ape(&line, &line, &opts),
            Err(EvalError::Degenerate { .. })
        ));
    }
}
