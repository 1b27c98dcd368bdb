//! Summary statistics of an error sequence, defined as evo (numpy) defines them.

use super::EvalError;

/// Statistics of a sequence of errors, with evo's statistics keys plus `matched`.
///
/// `std` is the population standard deviation (numpy's default `ddof = 0`, which evo uses) and
/// `median` averages the two middle values for an even count, as `numpy.median` does.
/// `matched` is the number of error values: associated poses for the ATE, pose pairs for the RPE.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ErrorStats {
    pub rmse: f64,
    pub mean: f64,
    pub median: f64,
    pub std: f64,
    pub min: f64,
    pub max: f64,
    pub sse: f64,
    pub matched: usize,
}

impl ErrorStats {
    /// Computes the statistics; an empty or non-finite sequence is an error rather than NaN.
    pub fn from_errors(errors: &[f64]) -> Result<ErrorStats, EvalError> {
        if errors.is_empty() {
            return Err(EvalError::NoErrors);
        }
        if errors.iter().any(|e| !e.is_finite()) {
            return Err(EvalError::InvalidParameter(
                "an error value is not finite".into(),
            ));
        }
        let n = errors.len() as f64;
        let sum: f64 = errors.iter().sum();
        let sse: f64 = errors.iter().map(|e| e * e).sum();
        let mean = sum / n;
        let var = errors.iter().map(|e| (e - mean) * (e - mean)).sum::<f64>() / n;
        let min = errors.iter().copied().fold(f64::INFINITY, f64::min);
        let max = errors.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Ok(ErrorStats {
            rmse: (sse / n).sqrt(),
            mean,
            median: median(errors),
            std: var.sqrt(),
            min,
            max,
            sse,
            matched: errors.len(),
        })
    }
}

/// numpy's median in O(n) by selection instead of a full sort (the ATE must stay fast).
fn median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    let mid = v.len() / 2;
    let (lower, upper, _) = v.select_nth_unstable_by(mid, f64::total_cmp);
    let upper = *upper;
    if values.len() % 2 == 1 {
        upper
    } else {
        let lower_max = lower.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (lower_max + upper) / 2.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_numpy_on_small_samples() {
        // numpy: rmse sqrt(7.5), mean 2.5, median 2.5, std sqrt(1.25)
        let s = ErrorStats::from_errors(&[4.0, 1.0, 3.0, 2.0]).unwrap();
        assert_eq!(s.median, 2.5);
        assert_eq!(s.mean, 2.5);
        assert!((s.std - 1.25f64.sqrt()).abs() < 1e-15);
        assert!((s.rmse - 7.5f64.sqrt()).abs() < 1e-15);
        assert_eq!((s.min, s.max, s.sse, s.matched), (1.0, 4.0, 30.0, 4));
        let s = ErrorStats::from_errors(&[5.0, 1.0, 3.0]).unwrap();
        assert_eq!(s.median, 3.0);
        let s = ErrorStats::from_errors(&[2.0]).unwrap();
        assert_eq!((s.median, s.std), (2.0, 0.0));
    }

    #[test]
    fn empty_or_nan_is_an_error() {
        assert_eq!(ErrorStats::from_errors(&[]), Err(EvalError::NoErrors));
        assert!(ErrorStats::from_errors(&[1.0, f64::NAN]).is_err());
    }

    #[test]
    fn serializes_with_evo_keys() {
        let s = ErrorStats::from_errors(&[1.0, 2.0]).unwrap();
        let v: serde_json::Value = serde_json::to_value(s).unwrap();
        let mut keys: Vec<_> = v.as_object().unwrap().keys().cloned().collect();
        keys.sort();
        assert_eq!(
            keys,
            ["matched", "max", "mean", "median", "min", "rmse", "sse", "std"]
        );
    }
}
