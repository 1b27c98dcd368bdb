//! Pairing two timestamp streams by TUM's `associate.py` rule.

/// TUM's default: stamps further apart than 20 ms are not the same instant.
pub const DEFAULT_MAX_DIFFERENCE: f64 = 0.02;

/// Pairs `first[i]` with `second[j]` as TUM's `associate.py` does: candidates are the pairs with
/// `|first[i] - (second[j] + offset)| < max_difference`; they are taken greedily from the smallest
/// difference up (ties by first index, then second), each index used at most once. The result is
/// sorted by the first index.
///
/// Only candidates inside the window are generated (a binary search per element of `first` in
/// the sorted `second`), so long streams cost O((n + m) log m + k log k) for k candidates, not
/// O(n m). Neither input needs to be sorted; non-finite stamps pair with nothing.
pub fn associate(
    first: &[f64],
    second: &[f64],
    max_difference: f64,
    offset: f64,
) -> Vec<(usize, usize)> {
    if max_difference.is_nan() || max_difference <= 0.0 || !offset.is_finite() {
        return Vec::new();
    }
    let mut shifted: Vec<(f64, usize)> = second
        .iter()
        .enumerate()
        .filter(|(_, b)| b.is_finite())
        .map(|(j, &b)| (b + offset, j))
        .collect();
    shifted.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
    let mut candidates: Vec<(f64, usize, usize)> = Vec::new();
    for (i, &a) in first.iter().enumerate() {
        if !a.is_finite() {
            continue;
        }
        let start = shifted.partition_point(|&(b, _)| b <= a - max_difference);
        for &(b, j) in &shifted[start..] {
            if b >= a + max_difference {
                break;
            }
            let d = (a - b).abs();
            if d < max_difference {
                candidates.push((d, i, j));
            }
        }
    }
    candidates.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
    let mut used_first = vec![false; first.len()];
    let mut used_second = vec![false; second.len()];
    let mut out = Vec::new();
    for (_, i, j) in candidates {
        if !used_first[i] && !used_second[j] {
            used_first[i] = true;
            used_second[j] = true;
            out.push((i, j));
        }
    }
    out.sort_unstable();
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rule written the obvious way, all n*m pairs: the reference for the fast one.
    fn brute(a: &[f64], b: &[f64], max: f64, off: f64) -> Vec<(usize, usize)> {
        let mut c = Vec::new();
        for (i, x) in a.iter().enumerate() {
            for (j, y) in b.iter().enumerate() {
                let d = (x - (y + off)).abs();
                if d < max {
                    c.push((d, i, j));
                }
            }
        }
        c.sort_by(|x, y| x.partial_cmp(y).unwrap());
        let (mut ua, mut ub) = (vec![false; a.len()], vec![false; b.len()]);
        let mut out = Vec::new();
        for (_, i, j) in c {
            if !ua[i] && !ub[j] {
                ua[i] = true;
                ub[j] = true;
                out.push((i, j));
            }
        }
        out.sort();
        out
    }

    #[test]
    fn pairs_nearest_within_the_window() {
        let a = [1.0, 2.0, 3.0];
        let b = [1.005, 2.05, 2.99];
        assert_eq!(associate(&a, &b, 0.02, 0.0), vec![(0, 0), (2, 2)]);
        assert_eq!(associate(&a, &b, 0.1, 0.0), vec![(0, 0), (1, 1), (2, 2)]);
    }

    #[test]
    fn each_index_is_used_once_closest_first() {
        // Both 1.00 and 1.01 are within reach of 1.008; the closer one (1.01) gets it, and 1.00
        // stays unpaired rather than taking a second partner.
        let a = [1.00, 1.01];
        let b = [1.008];
        assert_eq!(associate(&a, &b, 0.02, 0.0), vec![(1, 0)]);
        // Greedy, not nearest-neighbour per element: a[0] loses b[0] to a[1] and takes b[1].
        let a = [0.0, 0.011];
        let b = [0.010, -0.009];
        assert_eq!(associate(&a, &b, 0.02, 0.0), vec![(0, 1), (1, 0)]);
    }

    #[test]
    fn offset_shifts_the_second_stream() {
        let a = [10.0, 11.0];
        let b = [9.5, 10.5];
        assert!(associate(&a, &b, 0.02, 0.0).is_empty());
        assert_eq!(associate(&a, &b, 0.02, 0.5), vec![(0, 0), (1, 1)]);
        // b - 0.5 = [9.0, 10.0]: only a[0] finds a partner, b[1].
        assert_eq!(associate(&a, &b, 0.02, -0.5), vec![(0, 1)]);
        assert_eq!(associate(&[11.0], &b, 0.02, 1.5), vec![(0, 0)]);
    }

    #[test]
    fn the_window_is_open() {
        assert!(associate(&[1.0], &[1.25], 0.25, 0.0).is_empty());
        assert_eq!(associate(&[1.0], &[1.2499], 0.25, 0.0), vec![(0, 0)]);
    }

    #[test]
    fn degenerate_inputs_pair_nothing() {
        assert!(associate(&[], &[1.0], 0.02, 0.0).is_empty());
        assert!(associate(&[1.0], &[1.0], f64::NAN, 0.0).is_empty());
        assert!(associate(&[1.0], &[1.0], 0.0, 0.0).is_empty());
        assert_eq!(
            associate(&[f64::NAN, 1.0], &[1.0, f64::INFINITY], 0.02, 0.0),
            vec![(1, 0)]
        );
    }

    #[test]
    fn agrees_with_all_pairs_on_jittered_streams() {
        // 30 Hz against 33 Hz with deterministic jitter, unsorted second stream.
        let a: Vec<f64> = (0..300).map(|k| k as f64 / 30.0).collect();
        let mut b: Vec<f64> = (0..330)
            .map(|k| k as f64 / 33.0 + 0.004 * ((k * 7919 % 13) as f64 / 13.0 - 0.5))
            .collect();
        b.reverse();
        for (max, off) in [(0.02, 0.0), (0.01, 0.003), (0.05, -0.02)] {
            assert_eq!(associate(&a, &b, max, off), brute(&a, &b, max, off));
        }
    }
}
