//! Relative pose error: how well the estimate reproduces the motion between two of its poses,
//! independent of drift accumulated before them (evo_rpe).

use super::align::{align_trajectory, Alignment};
use super::{associate, ErrorStats, EvalError};
use crate::dataset::Trajectory;
use crate::geometry::Pose3;
use std::fmt;

/// The unit of the RPE delta between the two poses of a pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DeltaUnit {
    /// Index distance (evo `-u f`, the default).
    #[default]
    Frames,
    /// Travelled path length in metres (evo `-u m`).
    Metres,
    /// Elapsed time in seconds. evo has no such unit; the rule copies its path rule with the
    /// stamp differences in place of the step lengths.
    Seconds,
}

impl fmt::Display for DeltaUnit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            DeltaUnit::Frames => "frames",
            DeltaUnit::Metres => "m",
            DeltaUnit::Seconds => "s",
        })
    }
}

/// Which part of the relative error pose is reported.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RpeRelation {
    /// Norm of its translation, metres (evo `-r trans_part`, the default).
    #[default]
    Translation,
    /// Its rotation angle, degrees (evo `-r angle_deg`).
    AngleDeg,
}

/// Options of [`rpe`]; the defaults are evo_rpe's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RpeOptions {
    /// Applied to the whole estimate before the pairs are formed (evo aligns only when asked).
    pub alignment: Alignment,
    pub delta: f64,
    pub unit: DeltaUnit,
    /// Every pose starts a pair (else pairs are consecutive and do not overlap).
    pub all_pairs: bool,
    pub relation: RpeRelation,
    /// Relative tolerance on the delta in all-pairs mode for metres and seconds (evo: 0.1).
    pub delta_tol: f64,
    /// Largest accepted stamp difference for association, in seconds (evo: 0.01).
    pub max_diff: f64,
    /// Added to the estimate's stamps before association, in seconds.
    pub offset: f64,
}

impl Default for RpeOptions {
    fn default() -> Self {
        RpeOptions {
            alignment: Alignment::None,
            delta: 1.0,
            unit: DeltaUnit::Frames,
            all_pairs: false,
            relation: RpeRelation::Translation,
            delta_tol: 0.1,
            max_diff: 0.01,
            offset: 0.0,
        }
    }
}

/// First index of `values[lo..]` (an ascending sequence) at which `|v - delta|` is smallest,
/// exactly as `numpy.argmin(abs(values[lo..] - delta))` picks it (first minimum), found by
/// bisection instead of a scan.
fn nearest_to(values: &[f64], lo: usize, delta: f64) -> Option<usize> {
    let v = &values[lo..];
    if v.is_empty() {
        return None;
    }
    let err = |k: usize| (v[k] - delta).abs();
    // Below `delta` the error does not increase with k, from `delta` on it does not decrease.
    let hi = v.partition_point(|&x| x - delta < 0.0);
    let below = hi.checked_sub(1).map(|last| {
        let m = err(last);
        // The first of a run of equal errors is what argmin returns.
        v[..=last].partition_point(|&x| (x - delta).abs() > m)
    });
    let best = match (below, (hi < v.len()).then_some(hi)) {
        (Some(b), Some(a)) => {
            if err(b) <= err(a) {
                b
            } else {
                a
            }
        }
        (Some(b), None) => b,
        (None, Some(a)) => a,
        (None, None) => return None,
    };
    Some(best + lo)
}

/// All-pairs rule of evo's `filter_pairs_by_path`, on any ascending "distance" sequence: each
/// `i` is paired with the later index whose distance from `i` is closest to `delta`, if within
/// `tol`.
fn all_pairs_by_accumulated(acc: &[f64], delta: f64, tol: f64) -> Vec<(usize, usize)> {
    let mut pairs = Vec::new();
    for i in 0..acc.len().saturating_sub(1) {
        let from_here: Vec<f64> = acc[i + 1..].iter().map(|d| d - acc[i]).collect();
        if let Some(k) = nearest_to(&from_here, 0, delta) {
            if (from_here[k] - delta).abs() <= tol {
                pairs.push((i, i + 1 + k));
            }
        }
    }
    pairs
}

/// Consecutive rule of evo's `filter_pairs_by_path`: a pose closes a pair once the steps
/// summed since the last kept pose reach `delta`.
fn consecutive_by_steps(steps: impl Iterator<Item = f64>, delta: f64) -> Vec<(usize, usize)> {
    let mut ids = vec![0];
    let mut current = 0.0;
    for (k, step) in steps.enumerate() {
        current += step;
        if current >= delta {
            ids.push(k + 1);
            current = 0.0;
        }
    }
    ids.windows(2).map(|w| (w[0], w[1])).collect()
}

/// Index pairs `(i, j)`, `i < j`, of `trajectory` whose distance is `delta` in `unit`, chosen as
/// evo's `id_pairs_from_delta` chooses them (`rel_tol` times `delta` is the all-pairs tolerance).
pub fn pose_pairs(
    trajectory: &Trajectory,
    delta: f64,
    unit: DeltaUnit,
    rel_tol: f64,
    all_pairs: bool,
) -> Result<Vec<(usize, usize)>, EvalError> {
    if !(delta.is_finite() && delta > 0.0) {
        return Err(EvalError::InvalidParameter(format!(
            "delta must be a positive number, got {delta}"
        )));
    }
    if !(rel_tol.is_finite() && rel_tol >= 0.0) {
        return Err(EvalError::InvalidParameter(format!(
            "delta tolerance must be >= 0, got {rel_tol}"
        )));
    }
    let n = trajectory.len();
    let pairs = match unit {
        DeltaUnit::Frames => {
            if delta.fract() != 0.0 || delta > usize::MAX as f64 {
                return Err(EvalError::InvalidParameter(format!(
                    "delta must be a whole number of frames, got {delta}"
                )));
            }
            let d = delta as usize;
            if all_pairs {
                (0..n.saturating_sub(d)).map(|i| (i, i + d)).collect()
            } else {
                let ids: Vec<usize> = (0..n).step_by(d).collect();
                ids.windows(2).map(|w| (w[0], w[1])).collect()
            }
        }
        DeltaUnit::Metres => {
            let p = &trajectory.poses;
            let steps = p
                .windows(2)
                .map(|w| (w[1].translation.vector - w[0].translation.vector).norm());
            if all_pairs {
                let mut acc = Vec::with_capacity(n);
                acc.push(0.0);
                for s in steps {
                    acc.push(acc[acc.len() - 1] + s);
                }
                all_pairs_by_accumulated(&acc, delta, delta * rel_tol)
            } else {
                consecutive_by_steps(steps, delta)
            }
        }
        DeltaUnit::Seconds => {
            let t = &trajectory.stamps;
            if all_pairs {
                let acc: Vec<f64> = t.iter().map(|s| s - t[0]).collect();
                all_pairs_by_accumulated(&acc, delta, delta * rel_tol)
            } else {
                consecutive_by_steps(t.windows(2).map(|w| w[1] - w[0]), delta)
            }
        }
    };
    if pairs.is_empty() {
        return Err(EvalError::NoPairs {
            delta,
            unit,
            poses: n,
        });
    }
    Ok(pairs)
}

/// The relative error pose of one pair, TUM RGB-D / evo definition:
/// `E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j)` with `Q` the reference and `P` the estimate.
pub fn relative_error(q_i: &Pose3, q_j: &Pose3, p_i: &Pose3, p_j: &Pose3) -> Pose3 {
    (q_i.inv_mul(q_j)).inv_mul(&p_i.inv_mul(p_j))
}

/// Rotation angle of a unit quaternion in radians, via `atan2` so that small angles keep
/// their precision (`acos` of a value near 1 does not).
fn rotation_angle(q: &nalgebra::UnitQuaternion<f64>) -> f64 {
    2.0 * q.imag().norm().atan2(q.scalar().abs())
}

/// One RPE value per pose pair (metres or degrees), pairs taken from the estimate as in evo.
pub fn rpe_errors(
    reference: &Trajectory,
    estimate: &Trajectory,
    options: &RpeOptions,
) -> Result<Vec<f64>, EvalError> {
    let (r, e) = associate(reference, estimate, options.max_diff, options.offset)?;
    let e = match options.alignment {
        Alignment::None => e,
        a => align_trajectory(&e, &r, a)?.0,
    };
    let pairs = pose_pairs(
        &e,
        options.delta,
        options.unit,
        options.delta_tol,
        options.all_pairs,
    )?;
    Ok(pairs
        .iter()
        .map(|&(i, j)| {
            let err = relative_error(&r.poses[i], &r.poses[j], &e.poses[i], &e.poses[j]);
            match options.relation {
                RpeRelation::Translation => err.translation.vector.norm(),
                RpeRelation::AngleDeg => rotation_angle(&err.rotation).to_degrees(),
            }
        })
        .collect())
}

/// The RPE statistics; `matched` is the number of pose pairs.
pub fn rpe(
    reference: &Trajectory,
    estimate: &Trajectory,
    options: &RpeOptions,
) -> Result<ErrorStats, EvalError> {
    ErrorStats::from_errors(&rpe_errors(reference, estimate, options)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn wavy(n: usize) -> Trajectory {
        let mut t = Trajectory::default();
        for k in 0..n {
            let s = k as f64 * 0.02;
            t.push(
                5.0 + s,
                Pose3::from_parts(
                    Translation3::new(2.0 * s.cos(), (1.5 * s).sin(), 0.2 * s),
                    UnitQuaternion::from_euler_angles(0.1 * s.sin(), 0.05 * s, s),
                ),
            );
        }
        t
    }

    #[test]
    fn rigidly_moved_estimate_has_zero_rpe() {
        let gt = wavy(400);
        let g = Pose3::from_parts(
            Translation3::new(3.0, -1.0, 0.5),
            UnitQuaternion::from_euler_angles(0.3, 0.2, -2.5),
        );
        let est = Trajectory {
            stamps: gt.stamps.clone(),
            poses: gt.poses.iter().map(|p| g * p).collect(),
        };
        for unit in [DeltaUnit::Frames, DeltaUnit::Metres, DeltaUnit::Seconds] {
            for relation in [RpeRelation::Translation, RpeRelation::AngleDeg] {
                for all_pairs in [false, true] {
                    let delta = if unit == DeltaUnit::Frames { 7.0 } else { 0.5 };
                    let o = RpeOptions {
                        delta,
                        unit,
                        relation,
                        all_pairs,
                        ..Default::default()
                    };
                    let s = rpe(&gt, &est, &o).unwrap();
                    assert!(s.max < 1e-9, "{unit} {relation:?} {all_pairs}: {s:?}");
                    assert!(s.matched > 10);
                }
            }
        }
    }

    #[test]
    fn a_known_step_error_is_measured() {
        let gt = wavy(50);
        let mut est = gt.clone();
        // An extra 0.1 m and 2 deg yaw in the motion from pose 20 to 21, nothing elsewhere.
        let jump = Pose3::from_parts(
            Translation3::new(0.1, 0.0, 0.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 2f64.to_radians()),
        );
        for k in 21..50 {
            est.poses[k] = gt.poses[21] * jump * gt.poses[21].inv_mul(&gt.poses[k]);
        }
        let e = rpe_errors(&gt, &est, &RpeOptions::default()).unwrap();
        assert_eq!(e.len(), 49);
        assert!((e[20] - 0.1).abs() < 1e-12);
        assert!(e.iter().enumerate().all(|(k, v)| k == 20 || *v < 1e-9));
        let o = RpeOptions {
            relation: RpeRelation::AngleDeg,
            ..Default::default()
        };
        let a = rpe_errors(&gt, &est, &o).unwrap();
        assert!((a[20] - 2.0).abs() < 1e-9);
    }

    #[test]
    fn frame_pairs_follow_evo() {
        let t = wavy(10);
        assert_eq!(
            pose_pairs(&t, 3.0, DeltaUnit::Frames, 0.1, false).unwrap(),
            [(0, 3), (3, 6), (6, 9)]
        );
        assert_eq!(
            pose_pairs(&t, 8.0, DeltaUnit::Frames, 0.1, true).unwrap(),
            [(0, 8), (1, 9)]
        );
        assert!(pose_pairs(&t, 1.5, DeltaUnit::Frames, 0.1, false).is_err());
        assert!(matches!(
            pose_pairs(&t, 10.0, DeltaUnit::Frames, 0.1, true),
            Err(EvalError::NoPairs { .. })
        ));
        assert!(pose_pairs(&t, 0.0, DeltaUnit::Metres, 0.1, false).is_err());
    }

    #[test]
    fn path_and_time_pairs_follow_evo() {
        // Positions along x: steps 1, 1, 0 (standing still), 0.5, 2.
        let xs = [0.0, 1.0, 2.0, 2.0, 2.5, 4.5];
        let mut t = Trajectory::default();
        for (k, x) in xs.iter().enumerate() {
            t.push(k as f64 * 0.5, Pose3::translation(*x, 0.0, 0.0));
        }
        assert_eq!(
            pose_pairs(&t, 1.5, DeltaUnit::Metres, 0.1, false).unwrap(),
            [(0, 2), (2, 5)]
        );
        // All pairs, 2 m +- 0.2: from 0 both index 2 and 3 are at 2 m, numpy takes the first.
        assert_eq!(
            pose_pairs(&t, 2.0, DeltaUnit::Metres, 0.1, true).unwrap(),
            [(0, 2), (4, 5)]
        );
        assert_eq!(
            pose_pairs(&t, 1.0, DeltaUnit::Seconds, 0.1, false).unwrap(),
            [(0, 2), (2, 4)]
        );
        assert_eq!(
            pose_pairs(&t, 2.0, DeltaUnit::Seconds, 0.1, true).unwrap(),
            [(0, 4), (1, 5)]
        );
    }

    #[test]
    fn nearest_matches_a_linear_argmin() {
        let v: [f64; 7] = [0.0, 0.5, 0.5, 0.9, 1.1, 1.1, 3.0];
        for delta in [-1.0f64, 0.0, 0.4, 0.5, 0.7, 1.0, 1.1, 2.0, 5.0] {
            for lo in 0..v.len() {
                let linear = (lo..v.len())
                    .min_by(|&a, &b| (v[a] - delta).abs().total_cmp(&(v[b] - delta).abs()))
                    .unwrap();
                assert_eq!(nearest_to(&v, lo, delta), Some(linear), "{delta} {lo}");
            }
        }
    }
}
