//! Rear-wheel / floor contact: normal load, longitudinal creep, traction limit and skidding.
//!
//! A braked wheel passes its brake force `B = T / r_wheel` to the floor through the contact patch.
//! Rubber (or the hard plastic of rollator wheels) transmits a longitudinal force only by
//! deforming, so the rim turns slightly slower than the ground passes: with the ground speed `u` of
//! the contact point and the rim speed `omega_w r_wheel`, the slip ratio is
//! `s = (u - omega_w r_wheel) / u` (braking: `0 <= s <= 1`). Below the traction limit we use the
//! linear (brush-model, small-slip) law `B = k N s`, i.e.
//!
//! `s = B / (k N)`,  `k` = normalised longitudinal slip stiffness (force per unit slip per newton
//! of load), `N` = the wheel's normal load.
//!
//! The creep zone ends at `B = mu_s N`, i.e. at `s_peak = mu_s / k`. A brake force beyond it cannot
//! be transmitted: the wheel skids, locks (`s = 1`: a particle brake whose torque exceeds what the
//! floor can return decelerates the wheel until it stops turning) and the floor force drops to the
//! kinetic `mu_k N`. It stays skidding while the brake force exceeds `mu_k N` (hysteresis between
//! static and kinetic friction) and recovers when the brake force falls below it or the wheel's
//! ground speed reaches zero.
//!
//! Rolling resistance is a loss in the deforming tyre and bearings at the contact, not a torque
//! through the wheel, so it neither creeps nor uses up traction here.
//!
//! Lateral: no lateral traction limit is modelled. The rear axle never slides sideways (the
//! nonholonomic constraint, eq. 5.4, holds exactly); only longitudinal slip is simulated.
//!
//! # Presets (no measurements in the thesis; chosen and justified here)
//! The thesis reports (ch. 6, Figs. 6.1/6.2) that with one brake at 60% the encoder path bent
//! clearly toward the braked wheel on the dusty lab floor, and much less after cleaning floor and
//! wheels with alcohol. Per wheel the 60% brake force is `(0.068 + 0.6 * 3.876) / 0.102 = 23.4 N`
//! on a normal load of about `31.5 * 9.81 * 0.65 / 2 = 100 N`, i.e. `B / N = 0.23`.
//! - [`FloorCondition::CLEAN`]: `mu_s = 0.6`, `mu_k = 0.5` (hard rubber on clean vinyl / linoleum,
//!   dry), `k = 20` (solid small tyres are stiff: 1% creep at 0.2 g of braking). 60% brake: 1.2% creep.
//! - [`FloorCondition::DUSTY`]: `mu_s = 0.35`, `mu_k = 0.3` (fine dust rolls and shears between
//!   tread and floor, roughly halving the friction), `k = 5` (the dust layer is a soft, shearing
//!   interlayer, so creep is four times larger). 60% brake: 4.7% creep.
//!
//! Over a 5 m straight push the heading error of dead reckoning is `(s_braked - s_free) 5 m / 0.64 m`:
//! about 20 degrees dusty and 5 degrees clean. Neither preset skids at 60% (skidding starts near
//! 100% brake on dusty floors: `mu_s N = 35 N < 3.944 / 0.102 = 38.7 N`, never on clean floors).

use thiserror::Error;

/// How the floor and the rear tyres grip each other.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloorCondition {
    /// Static friction coefficient: the traction limit `mu_s N`.
    pub mu_static: f64,
    /// Kinetic friction coefficient while a wheel skids; at most `mu_static`.
    pub mu_kinetic: f64,
    /// Normalised longitudinal slip stiffness `k`: creep `s = B / (k N)`.
    pub creep_stiffness: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum FloorError {
    #[error("floor: {name} must be a positive finite number, found {value}")]
    NotPositive { name: &'static str, value: f64 },
    #[error("floor: mu_kinetic ({kinetic}) must not exceed mu_static ({static_})")]
    KineticAboveStatic { kinetic: f64, static_: f64 },
}

/// The contact state of one wheel for a given brake force.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Traction {
    /// Force the floor returns against the wheel's motion (N, >= 0): the brake force or, skidding, `mu_k N`.
    pub force_n: f64,
    /// Slip ratio `s` while moving: 0 rolling freely, 1 locked.
    pub slip_ratio: f64,
    pub skidding: bool,
}

impl FloorCondition {
    pub const CLEAN: FloorCondition = FloorCondition {
        mu_static: 0.6,
        mu_kinetic: 0.5,
        creep_stiffness: 20.0,
    };
    pub const DUSTY: FloorCondition = FloorCondition {
        mu_static: 0.35,
        mu_kinetic: 0.3,
        creep_stiffness: 5.0,
    };

    pub fn clean() -> Self {
        Self::CLEAN
    }

    pub fn dusty() -> Self {
        Self::DUSTY
    }

    pub fn validate(&self) -> Result<(), FloorError> {
        for (name, value) in [
            ("mu_static", self.mu_static),
            ("mu_kinetic", self.mu_kinetic),
            ("creep_stiffness", self.creep_stiffness),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(FloorError::NotPositive { name, value });
            }
        }
        if self.mu_kinetic > self.mu_static {
            return Err(FloorError::KineticAboveStatic {
                kinetic: self.mu_kinetic,
                static_: self.mu_static,
            });
        }
        Ok(())
    }

    /// Slip ratio at which the traction limit is reached (end of the creep zone).
    pub fn peak_slip(&self) -> f64 {
        (self.mu_static / self.creep_stiffness).min(1.0)
    }

    /// What the floor makes of a brake force `brake_n` (>= 0) on a wheel with normal load
    /// `normal_n`, given whether the wheel was skidding before.
    pub fn traction(&self, brake_n: f64, normal_n: f64, was_skidding: bool) -> Traction {
        let brake_n = brake_n.max(0.0);
        let limit = if was_skidding {
            self.mu_kinetic
        } else {
            self.mu_static
        } * normal_n;
        if brake_n > limit {
            Traction {
                force_n: self.mu_kinetic * normal_n,
                slip_ratio: 1.0,
                skidding: true,
            }
        } else {
            Traction {
                force_n: brake_n,
                slip_ratio: (brake_n / (self.creep_stiffness * normal_n)).min(1.0),
                skidding: false,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_validate_and_dust_creeps_more_with_less_grip() {
        let (c, d) = (FloorCondition::clean(), FloorCondition::dusty());
        c.validate().unwrap();
        d.validate().unwrap();
        assert!(d.mu_static < c.mu_static && d.creep_stiffness < c.creep_stiffness);
        let bad = FloorCondition {
            mu_kinetic: 0.7,
            ..c
        };
        assert!(matches!(
            bad.validate(),
            Err(FloorError::KineticAboveStatic { .. })
        ));
    }

    #[test]
    fn creep_is_linear_then_the_wheel_skids_with_hysteresis() {
        let f = FloorCondition::dusty();
        let n = 100.0;
        let t = f.traction(20.0, n, false);
        assert!(!t.skidding && t.force_n == 20.0 && (t.slip_ratio - 0.04).abs() < 1e-15);
        let t = f.traction(36.0, n, false);
        assert!(t.skidding && (t.force_n - 30.0).abs() < 1e-12 && t.slip_ratio == 1.0);
        // Between mu_k N and mu_s N: keeps skidding if it was, grips if it was not.
        assert!(f.traction(32.0, n, true).skidding);
        assert!(!f.traction(32.0, n, false).skidding);
        assert!(!f.traction(29.0, n, true).skidding);
        assert!((f.peak_slip() - 0.07).abs() < 1e-15);
    }
}
