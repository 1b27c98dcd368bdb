//! The two magnetic particle brakes (Placid B35, thesis ch. 3.3) as torque sources with a
//! first-order response.
//!
//! The coil current, hence the torque, follows a command with a first-order lag of time constant
//! `tau = response_time_s` (35 ms unforced, 20 ms forced): `T' = (T_target - T) / tau`. Over a step
//! `dt` with a constant target this integrates exactly to
//! `T(t + dt) = T_target + (T(t) - T_target) exp(-dt / tau)`,
//! so a step reaches `1 - 1/e = 63.2%` of its height after one time constant whatever `dt` is.
//! The new torque is a convex combination of the old one and the target, both at or above the drag
//! torque, so the torque never drops below the drag (0.068 N m at 0%).
//!
//! Hysteresis (datasheet: "slight") is a play operator of total width `hysteresis_n_m` on the
//! target: rising current gives up to `h / 2` less torque than the static curve, falling current up
//! to `h / 2` more; with `h = 0` (the shipped file) the target is the curve itself.
//!
//! The torque here is what the brake *could* exert; how much of it reaches the floor, and in which
//! direction, is decided by the wheel's motion and traction (`sim::walker`, `sim::floor`): a brake
//! only ever resists the wheel's rotation.

use crate::config::BrakeCalibration;

/// One brake: its actual torque and the hysteresis state of its target.
#[derive(Debug, Clone, PartialEq)]
pub struct BrakeSim {
    calibration: BrakeCalibration,
    torque_n_m: f64,
    target_n_m: f64,
}

impl BrakeSim {
    /// A released brake: torque at the drag value.
    pub fn new(calibration: &BrakeCalibration) -> Self {
        let drag = calibration.drag_torque_n_m();
        BrakeSim {
            calibration: calibration.clone(),
            torque_n_m: drag,
            target_n_m: drag,
        }
    }

    /// The torque the brake exerts now (N m).
    pub fn torque_n_m(&self) -> f64 {
        self.torque_n_m
    }

    /// The torque it is heading for (the curve at the commanded duty, after hysteresis).
    pub fn target_n_m(&self) -> f64 {
        self.target_n_m
    }

    pub fn drag_torque_n_m(&self) -> f64 {
        self.calibration.drag_torque_n_m()
    }

    pub fn calibration(&self) -> &BrakeCalibration {
        &self.calibration
    }

    /// Releases the brake at once (torque back to drag), e.g. when the simulation restarts.
    pub fn reset(&mut self) {
        let drag = self.drag_torque_n_m();
        self.torque_n_m = drag;
        self.target_n_m = drag;
    }

    /// Advances by `dt` seconds with `duty` (0..1; outside or not finite counts as released or
    /// full, see [`BrakeCalibration::torque_for_duty`]) and returns the new torque.
    pub fn step(&mut self, dt: f64, duty: f64) -> f64 {
        let c = &self.calibration;
        let drag = c.drag_torque_n_m();
        let top = c.max_torque_n_m.max(drag);
        let duty = if duty.is_finite() {
            duty.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let curve = c.torque_for_duty(duty);
        let h = 0.5 * c.hysteresis_n_m.max(0.0);
        self.target_n_m = self
            .target_n_m
            .max(curve - h)
            .min(curve + h)
            .max(drag)
            .min(top);
        let tau = c.response_time_s;
        if tau > 0.0 && dt.is_finite() {
            let a = (-dt / tau).exp();
            self.torque_n_m = self.target_n_m + (self.torque_n_m - self.target_n_m) * a;
        } else {
            self.torque_n_m = self.target_n_m;
        }
        self.torque_n_m = self.torque_n_m.max(drag);
        self.torque_n_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cal(hysteresis: f64) -> BrakeCalibration {
        BrakeCalibration {
            curve_duty: vec![0.0, 1.0],
            curve_torque_n_m: vec![0.068, 3.944],
            max_torque_n_m: 3.95,
            response_time_s: 0.035,
            hysteresis_n_m: hysteresis,
            pwm_steps: 255,
        }
    }

    #[test]
    fn a_step_reaches_63_percent_in_one_time_constant() {
        for dt in [0.001f64, 0.0005, 0.007] {
            let mut b = BrakeSim::new(&cal(0.0));
            let (t0, t1) = (0.068, 3.944);
            let n = (0.035 / dt).round() as usize;
            for _ in 0..n {
                b.step(dt, 1.0);
            }
            let frac = (b.torque_n_m() - t0) / (t1 - t0);
            let expected = 1.0 - (-(n as f64 * dt) / 0.035).exp();
            assert!((frac - expected).abs() < 1e-12, "{dt}: {frac}");
            assert!((expected - (1.0 - (-1.0f64).exp())).abs() < 1e-9);
        }
    }

    #[test]
    fn the_torque_never_drops_below_drag_and_settles_on_the_curve() {
        let mut b = BrakeSim::new(&cal(0.0));
        for k in 0..2000 {
            let duty = if (k / 100) % 2 == 0 { 0.6 } else { 0.0 };
            let t = b.step(0.001, duty);
            assert!((0.068..=3.95).contains(&t));
        }
        for _ in 0..1000 {
            b.step(0.001, 0.6);
        }
        assert!((b.torque_n_m() - cal(0.0).torque_for_duty(0.6)).abs() < 1e-9);
        for _ in 0..1000 {
            b.step(0.001, f64::NAN);
        }
        assert!((b.torque_n_m() - 0.068).abs() < 1e-9);
    }

    #[test]
    fn hysteresis_lowers_the_rising_branch_and_raises_the_falling_one() {
        let c = cal(0.2);
        let mut b = BrakeSim::new(&c);
        for _ in 0..1000 {
            b.step(0.001, 0.5);
        }
        let rising = b.torque_n_m();
        for _ in 0..1000 {
            b.step(0.001, 1.0);
        }
        for _ in 0..1000 {
            b.step(0.001, 0.5);
        }
        let falling = b.torque_n_m();
        let curve = c.torque_for_duty(0.5);
        assert!((rising - (curve - 0.1)).abs() < 1e-9, "{rising}");
        assert!((falling - (curve + 0.1)).abs() < 1e-9, "{falling}");
    }
}
