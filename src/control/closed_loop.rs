//! The closed-loop braking law (thesis ch. 5.3.2), from the walker's steady-state equations of
//! motion, corrected as parameters.md derives.
//!
//! In steady state (5.2 and the body-frame 5.3 with their accelerations zero):
//!   D v        = S - B,                 S = F_hL + F_hR,  B = F_bL + F_bR
//!   D_phi w    = r_b (alpha H - Db),    H = F_hR - F_hL,  Db = F_bR - F_bL
//! so the handle forces follow from the measured v, w and the applied brake forces (5.11), and a
//! desired curvature k = w / v = 1 / R fixes a ratio the brakes can meet. With g = k D_phi / (D r_b)
//! (dimensionless) the curvature condition is  alpha H - Db = g (S - B).
//! Holding the brake opposite the turn at its minimum F_min (least total braking, 5.15) and solving
//! for the brake on the turning side gives, for a left turn (k > 0),
//!   F_bL = (g S + (1 - g) F_min - alpha H) / (1 + g)
//! and for a right turn (k < 0, |g| used)
//!   F_bR = (|g| S + (1 - |g|) F_min + alpha H) / (1 + |g|),
//! both with a denominator that never vanishes. The first is the thesis's positive-R line of 5.17
//! term by term; the thesis's negative-R line, fed the unsigned R its code uses, has the
//! denominator D_phi - R D r_b, which crosses zero inside the braking band and makes right turns
//! bang-bang. That behaviour is kept behind [`ClosedLoop::thesis_unsigned_radius`] for the
//! experiment that measures it.

use super::actuator::{BrakeActuator, BrakeDuties, BrakeForces};
use super::controller::BrakeLaw;
use super::decision::Side;
use super::Motion;

/// The user's forward push on each handle (N) as the closed-loop law estimates it from the measured
/// motion and the applied brakes (eq. 5.11). The simulated user's actual push, the dynamics'
/// input, is [`crate::sim::AppliedHandleForces`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EstimatedHandleForces {
    pub left_n: f64,
    pub right_n: f64,
}

/// The closed-loop law's model and limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosedLoop {
    /// The model's D and D_phi: tuned gains, not necessarily the walker's physics.
    pub linear_damping_n_s_per_m: f64,
    pub angular_damping_n_m_s_per_rad: f64,
    /// r_b, half the rear contact track.
    pub brake_lever_m: f64,
    /// alpha = r_h / r_b.
    pub alpha: f64,
    /// The brakes' force range at the floor (drag to full current).
    pub min_force_n: f64,
    pub max_force_n: f64,
    /// Desired turning radius = obstacle distance + this.
    pub radius_margin_m: f64,
    /// Reproduce the thesis's code: the unsigned radius in the negative-R branch of 5.17.
    pub thesis_unsigned_radius: bool,
}

impl ClosedLoop {
    /// Eq. 5.11: the handle forces that explain the measured motion under the applied brakes.
    pub fn handle_forces(&self, motion: &Motion, brakes: &BrakeForces) -> EstimatedHandleForces {
        let (d, dphi, rb, a) = self.model();
        let sum = d * motion.speed_m_per_s + brakes.left_n + brakes.right_n;
        let diff = (dphi * motion.yaw_rate_rad_per_s / rb + (brakes.right_n - brakes.left_n)) / a;
        EstimatedHandleForces {
            left_n: 0.5 * (sum - diff),
            right_n: 0.5 * (sum + diff),
        }
    }

    /// The brake forces that turn the walker onto `curvature` (1/m, left positive) with the least
    /// total braking, for the given handle forces, clamped to the brakes' range.
    pub fn brakes_for_curvature(
        &self,
        curvature: f64,
        hands: &EstimatedHandleForces,
    ) -> BrakeForces {
        let (d, dphi, rb, a) = self.model();
        let (fmin, fmax) = (self.min_force_n, self.max_force_n);
        let clamp = |f: f64| {
            if f.is_finite() {
                f.clamp(fmin, fmax)
            } else {
                fmax
            }
        };
        let s = hands.left_n + hands.right_n;
        let h = hands.right_n - hands.left_n;
        if curvature >= 0.0 {
            let g = curvature * dphi / (d * rb);
            let left = (g * s + (1.0 - g) * fmin - a * h) / (1.0 + g);
            BrakeForces {
                left_n: clamp(left),
                right_n: fmin,
            }
        } else if self.thesis_unsigned_radius {
            // The thesis's code: R > 0 in the negative-R line of 5.17.
            let rd = (1.0 / curvature).abs() * d * rb;
            let right = (rd + dphi) / (rd - dphi) * fmin
                + (dphi - a * rd) / (dphi - rd) * hands.right_n
                + (dphi + a * rd) / (dphi - rd) * hands.left_n;
            BrakeForces {
                left_n: fmin,
                right_n: clamp(right),
            }
        } else {
            let g = -curvature * dphi / (d * rb);
            let right = (g * s + (1.0 - g) * fmin + a * h) / (1.0 + g);
            BrakeForces {
                left_n: fmin,
                right_n: clamp(right),
            }
        }
    }

    /// One control step: brake forces that turn toward `side` on a radius of the obstacle
    /// distance plus the margin.
    pub fn brakes(
        &self,
        distance_m: f64,
        side: Side,
        motion: &Motion,
        applied: &BrakeForces,
    ) -> BrakeForces {
        let hands = self.handle_forces(motion, applied);
        let radius = distance_m.max(0.0) + self.radius_margin_m;
        let curvature = side.sign() / radius.max(1e-3);
        self.brakes_for_curvature(curvature, &hands)
    }

    /// The curvature (1/m, left positive) the model predicts in steady state for these forces:
    /// eq. 5.9 as w / v. `None` when the model's walker would not move forward.
    pub fn steady_curvature(
        &self,
        hands: &EstimatedHandleForces,
        brakes: &BrakeForces,
    ) -> Option<f64> {
        let (d, dphi, rb, a) = self.model();
        let v = (hands.left_n + hands.right_n - brakes.left_n - brakes.right_n) / d;
        let w = rb * (a * (hands.right_n - hands.left_n) - (brakes.right_n - brakes.left_n)) / dphi;
        (v > 0.0).then_some(w / v)
    }

    fn model(&self) -> (f64, f64, f64, f64) {
        (
            self.linear_damping_n_s_per_m,
            self.angular_damping_n_m_s_per_rad,
            self.brake_lever_m,
            self.alpha,
        )
    }
}

/// Eq. 5.17 as a [`BrakeLaw`]: the applied duties' forces give the handle forces (5.11), the
/// law the brake forces (5.15, 5.17), the actuator their duties.
#[derive(Debug, Clone, PartialEq)]
pub struct ClosedLoopLaw {
    pub model: ClosedLoop,
    pub actuator: BrakeActuator,
}

impl BrakeLaw for ClosedLoopLaw {
    fn name(&self) -> &'static str {
        "closed-loop"
    }

    fn duties(
        &self,
        distance_m: f64,
        side: Side,
        motion: &Motion,
        applied: &BrakeForces,
    ) -> BrakeDuties {
        let f = self.model.brakes(distance_m, side, motion, applied);
        self.actuator.duties(&f)
    }
}
