//! The open-loop controller (thesis eq. 5.13): the brake on the turning side at a level set by
//! the obstacle's distance alone, with no model of the walker or the user.

use super::actuator::{BrakeDuties, BrakeForces};
use super::controller::BrakeLaw;
use super::decision::Side;
use super::Motion;

/// Eq. 5.13: the open-loop brake level (0..1) for an obstacle at `distance_m`: none beyond
/// d_max, full at or below d_min, linear in between.
pub fn open_loop_level(distance_m: f64, d_min_m: f64, d_max_m: f64) -> f64 {
    if !distance_m.is_finite() || distance_m >= d_max_m {
        0.0
    } else if distance_m <= d_min_m {
        1.0
    } else {
        (d_max_m - distance_m) / (d_max_m - d_min_m)
    }
}

/// Eq. 5.13 as a [`BrakeLaw`]: [`open_loop_level`] on the turning side's brake.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OpenLoopLaw {
    pub d_min_m: f64,
    pub d_max_m: f64,
}

impl BrakeLaw for OpenLoopLaw {
    fn name(&self) -> &'static str {
        "open-loop"
    }

    fn duties(
        &self,
        distance_m: f64,
        side: Side,
        _motion: &Motion,
        _applied: &BrakeForces,
    ) -> BrakeDuties {
        BrakeDuties::on(
            side,
            open_loop_level(distance_m, self.d_min_m, self.d_max_m),
        )
    }
}
