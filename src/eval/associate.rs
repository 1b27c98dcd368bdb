//! Time association of two trajectories, reproducing evo's `sync.associate_trajectories`
//! (`nearest_time` method) decision for decision.

use super::{check_trajectory, EvalError};
use crate::dataset::Trajectory;

/// Indices of the best matching stamps: for each `stamps_1[i]` (in order) the nearest stamp of
/// `stamps_2 + offset_2`, kept when the absolute difference is at most `max_diff` seconds.
///
/// Mirrors evo's `matching_time_indices`: the offset is added to `stamps_2` *before* searching
/// (so rounding is identical), ties go to the earlier stamp (numpy `argmin` takes the first
/// minimum), and several `stamps_1` may match the same `stamps_2`. Sorted `stamps_2` are
/// searched by bisection (O(n log m)); unsorted ones fall back to evo's linear scan.
pub fn matching_time_indices(
    stamps_1: &[f64],
    stamps_2: &[f64],
    max_diff: f64,
    offset_2: f64,
) -> (Vec<usize>, Vec<usize>) {
    let mut idx_1 = Vec::with_capacity(stamps_1.len().min(stamps_2.len()));
    let mut idx_2 = Vec::with_capacity(idx_1.capacity());
    if stamps_2.is_empty() {
        return (idx_1, idx_2);
    }
    let s2: Vec<f64> = stamps_2.iter().map(|s| s + offset_2).collect();
    let sorted = s2.windows(2).all(|w| w[1] - w[0] >= 0.0);
    if !sorted {
        for (i, &t) in stamps_1.iter().enumerate() {
            let mut best = 0;
            let mut best_diff = f64::INFINITY;
            for (j, &s) in s2.iter().enumerate() {
                let d = (s - t).abs();
                if d < best_diff {
                    best = j;
                    best_diff = d;
                }
            }
            if best_diff <= max_diff {
                idx_1.push(i);
                idx_2.push(best);
            }
        }
        return (idx_1, idx_2);
    }
    let first = s2[0];
    let last = s2[s2.len() - 1];
    for (i, &t) in stamps_1.iter().enumerate() {
        if t < first - max_diff || t > last + max_diff {
            continue;
        }
        // numpy.searchsorted(side="right"): first index whose stamp is greater than t.
        let j = s2.partition_point(|&s| s <= t).min(s2.len() - 1);
        let diff_ub = s2[j] - t;
        let diff_lb = if j > 0 { t - s2[j - 1] } else { f64::INFINITY };
        let best = if diff_ub <= max_diff && diff_ub < diff_lb {
            j
        } else if diff_lb <= max_diff && diff_lb <= diff_ub {
            j - 1
        } else {
            continue;
        };
        idx_1.push(i);
        idx_2.push(best);
    }
    (idx_1, idx_2)
}

/// Keeps the poses at `ids`, in that order.
fn reduce(t: &Trajectory, ids: &[usize]) -> Trajectory {
    Trajectory {
        stamps: ids.iter().map(|&i| t.stamps[i]).collect(),
        poses: ids.iter().map(|&i| t.poses[i]).collect(),
    }
}

/// Associates `estimate` with `reference` by time, returning `(reference, estimate)` reduced to
/// the matched poses (same length, pose `k` of one belongs to pose `k` of the other). Each keeps
/// its own stamps.
///
/// evo's rule: `offset` (seconds) is added to the estimate's stamps. The search starts from the
/// trajectory with fewer poses so none of its poses is lost; the estimate counts as the shorter
/// one unless the reference has strictly fewer poses. When the estimate is the shorter one, the
/// reference's stamps are shifted by `-offset` instead. `max_diff` is the largest accepted
/// absolute stamp difference (evo's default is 0.01 s).
pub fn associate(
    reference: &Trajectory,
    estimate: &Trajectory,
    max_diff: f64,
    offset: f64,
) -> Result<(Trajectory, Trajectory), EvalError> {
    check_trajectory(reference, "reference")?;
    check_trajectory(estimate, "estimate")?;
    if !(max_diff >= 0.0 && max_diff.is_finite()) {
        return Err(EvalError::InvalidParameter(format!(
            "max. time difference must be a finite number >= 0 s, got {max_diff}"
        )));
    }
    if !offset.is_finite() {
        return Err(EvalError::InvalidParameter(format!(
            "time offset must be finite, got {offset}"
        )));
    }
    let estimate_longer = estimate.len() > reference.len();
    let (ref_ids, est_ids) = if estimate_longer {
        matching_time_indices(&reference.stamps, &estimate.stamps, max_diff, offset)
    } else {
        let (e, r) = matching_time_indices(&estimate.stamps, &reference.stamps, max_diff, -offset);
        (r, e)
    };
    if ref_ids.is_empty() {
        return Err(EvalError::NoMatches {
            reference: reference.len(),
            estimate: estimate.len(),
            max_diff,
            offset,
        });
    }
    Ok((reduce(reference, &ref_ids), reduce(estimate, &est_ids)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Pose3;
    use nalgebra::Translation3;

    fn traj(stamps: &[f64]) -> Trajectory {
        let mut t = Trajectory::default();
        for (k, &s) in stamps.iter().enumerate() {
            t.push(
                s,
                Pose3::from_parts(Translation3::new(k as f64, 0.0, 0.0), Default::default()),
            );
        }
        t
    }

    /// Index of each pose in its source trajectory (x was set to the index).
    fn ids(t: &Trajectory) -> Vec<usize> {
        t.poses.iter().map(|p| p.translation.x as usize).collect()
    }

    #[test]
    fn nearest_within_max_diff() {
        let r = traj(&[0.0, 0.1, 0.2, 0.3, 0.4]);
        let e = traj(&[0.104, 0.196, 0.35]);
        let (rr, ee) = associate(&r, &e, 0.01, 0.0).unwrap();
        // 0.35 is 0.05 from its neighbours: excluded by max_diff.
        assert_eq!((ids(&rr), ids(&ee)), (vec![1, 2], vec![0, 1]));
        assert_eq!(rr.stamps, vec![0.1, 0.2]);
        assert_eq!(ee.stamps, vec![0.104, 0.196]);
        let (rr, ee) = associate(&r, &e, 0.06, 0.0).unwrap();
        // Tie at 0.35 between 0.3 and 0.4 (up to rounding): whichever is nearer in f64, else the first.
        assert_eq!(ids(&ee), vec![0, 1, 2]);
        assert_eq!(ids(&rr)[..2], [1, 2]);
    }

    #[test]
    fn exact_tie_takes_the_earlier_stamp() {
        let (a, b) = matching_time_indices(&[1.5], &[1.0, 2.0], 1.0, 0.0);
        assert_eq!((a, b), (vec![0], vec![0]));
        let (a, b) = matching_time_indices(&[1.5], &[1.0, 2.0, 3.0], 1.0, 0.0);
        assert_eq!((a, b), (vec![0], vec![0]));
        // The unsorted fallback agrees (first minimum).
        let (a, b) = matching_time_indices(&[1.5], &[3.0, 1.0, 2.0], 1.0, 0.0);
        assert_eq!((a, b), (vec![0], vec![1]));
    }

    #[test]
    fn offset_is_added_to_the_estimate() {
        let r = traj(&[10.0, 11.0, 12.0, 13.0]);
        let e = traj(&[0.5, 1.5, 2.5]);
        // Estimate shorter: reference stamps are shifted by -offset, same outcome.
        let (rr, ee) = associate(&r, &e, 0.01, 10.5).unwrap();
        assert_eq!((ids(&rr), ids(&ee)), (vec![1, 2, 3], vec![0, 1, 2]));
        // Reference shorter: the estimate is searched, with +offset.
        let e_long = traj(&[0.5, 1.5, 2.5, 3.5, 4.5]);
        let (rr, ee) = associate(&r, &e_long, 0.01, 9.5).unwrap();
        assert_eq!((ids(&rr), ids(&ee)), (vec![0, 1, 2, 3], vec![0, 1, 2, 3]));
        assert!(associate(&r, &e, 0.01, 0.0).is_err());
    }

    #[test]
    fn the_shorter_trajectory_is_kept_whole() {
        // A dense reference and a sparse estimate: each estimate stamp finds one partner, and
        // a reference stamp may serve two estimate stamps (evo allows duplicates).
        let r = traj(&[0.0, 1.0, 2.0, 3.0]);
        let e = traj(&[0.9, 1.1, 2.95]);
        let (rr, ee) = associate(&r, &e, 0.2, 0.0).unwrap();
        assert_eq!((ids(&rr), ids(&ee)), (vec![1, 1, 3], vec![0, 1, 2]));
        // Swapped roles: now the reference (3 poses) is the shorter, searched against 4 poses.
        let (rr, ee) = associate(&e, &r, 0.2, 0.0).unwrap();
        assert_eq!((ids(&rr), ids(&ee)), (vec![0, 1, 2], vec![1, 1, 3]));
        // Equal lengths: evo searches from the estimate.
        let r3 = traj(&[0.0, 1.0, 2.0]);
        let e3 = traj(&[0.95, 1.05, 5.0]);
        let (rr, ee) = associate(&r3, &e3, 0.1, 0.0).unwrap();
        assert_eq!((ids(&rr), ids(&ee)), (vec![1, 1], vec![0, 1]));
    }

    #[test]
    fn errors_instead_of_empty_results() {
        let r = traj(&[0.0, 1.0]);
        assert_eq!(
            associate(&r, &Trajectory::default(), 0.01, 0.0),
            Err(EvalError::Empty("estimate"))
        );
        assert!(matches!(
            associate(&r, &traj(&[5.0]), 0.01, 0.0),
            Err(EvalError::NoMatches { .. })
        ));
        assert!(associate(&r, &r, -1.0, 0.0).is_err());
        assert!(associate(&r, &r, f64::NAN, 0.0).is_err());
        assert!(associate(&r, &traj(&[f64::NAN]), 0.01, 0.0).is_err());
    }
}
