//! KISS-ICP's adaptive correspondence distance: three times the RMS of how far past matches
//! landed from the encoders' predictions, a rotation counted as the arc it sweeps at the map's
//! range. A walker whose encoders have been good searches a small neighbourhood (few false
//! correspondences); one whose wheels have been skidding searches wider.

use crate::geometry::Pose2;

#[derive(Debug, Clone)]
pub struct AdaptiveThreshold {
    initial: f64,
    min: f64,
    max: f64,
    range: f64,
    sum_sq: f64,
    samples: u64,
}

impl AdaptiveThreshold {
    /// `initial` until the first update; then within `[min, max]`; rotations weighted at `range`.
    pub fn new(initial: f64, min: f64, max: f64, range: f64) -> Self {
        AdaptiveThreshold {
            initial,
            min,
            max: max.max(min),
            range,
            sum_sq: 0.0,
            samples: 0,
        }
    }

    /// Records one match's deviation from its prediction (`prediction^-1 * match`).
    pub fn update(&mut self, deviation: &Pose2) {
        if !deviation.is_finite() {
            return;
        }
        let d = 2.0 * self.range * (0.5 * deviation.heading.abs()).sin()
            + deviation.translation().norm();
        self.sum_sq += d * d;
        self.samples += 1;
    }

    /// The correspondence distance for the next frame.
    pub fn value(&self) -> f64 {
        let v = if self.samples == 0 {
            self.initial
        } else {
            3.0 * (self.sum_sq / self.samples as f64).sqrt()
        };
        v.clamp(self.min, self.max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_threshold_follows_the_deviations_within_its_bounds() {
        let mut t = AdaptiveThreshold::new(0.2, 0.05, 0.3, 8.0);
        assert_eq!(t.value(), 0.2);
        t.update(&Pose2::new(0.03, 0.04, 0.0));
        assert!((t.value() - 0.15).abs() < 1e-12);
        t.update(&Pose2::new(0.0, 0.0, 0.0));
        assert!((t.value() - 3.0 * (0.0025f64 / 2.0).sqrt()).abs() < 1e-12);
        for _ in 0..100 {
            t.update(&Pose2::IDENTITY);
        }
        assert_eq!(t.value(), 0.05);
        t.update(&Pose2::new(0.0, 0.0, 1.0));
        assert_eq!(t.value(), 0.3);
        t.update(&Pose2::new(f64::NAN, 0.0, 0.0));
        assert_eq!(t.value(), 0.3);
    }
}
