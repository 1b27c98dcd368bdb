//! The brakes as the controllers see them: force at the floor, torque at the wheel and PWM duty
//! on the board, converted in one place (F = T / r_wheel, the torque curve of brakes.toml, the
//! board's PWM steps) so no law or caller redoes the conversion its own way.

use super::decision::Side;
use crate::config::BrakeCalibration;

/// Forces of the two brakes at the floor (N, resisting forward motion).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BrakeForces {
    pub left_n: f64,
    pub right_n: f64,
}

/// Brake duties for the two rear wheels (0 = released, 1 = full).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BrakeDuties {
    pub left: f64,
    pub right: f64,
}

impl BrakeDuties {
    pub const RELEASED: BrakeDuties = BrakeDuties {
        left: 0.0,
        right: 0.0,
    };

    /// `level` on the brake of `side`, the other released.
    pub fn on(side: Side, level: f64) -> BrakeDuties {
        match side {
            Side::Left => BrakeDuties {
                left: level,
                right: 0.0,
            },
            Side::Right => BrakeDuties {
                left: 0.0,
                right: level,
            },
        }
    }
}

/// Brake force at the floor <-> brake torque <-> PWM duty, through the wheel radius and the
/// brakes' torque curve (brakes.toml).
#[derive(Debug, Clone, PartialEq)]
pub struct BrakeActuator {
    wheel_radius_m: f64,
    brakes: BrakeCalibration,
}

impl BrakeActuator {
    pub fn new(wheel_radius_m: f64, brakes: BrakeCalibration) -> Self {
        BrakeActuator {
            wheel_radius_m,
            brakes,
        }
    }

    /// The force a brake applies at the floor at `duty`: F = T(duty) / r_wheel.
    pub fn force_for_duty(&self, duty: f64) -> f64 {
        self.brakes.torque_for_duty(duty) / self.wheel_radius_m
    }

    /// The smallest duty whose force is at least `force_n` (0 at or below the drag).
    pub fn duty_for_force(&self, force_n: f64) -> f64 {
        self.brakes
            .duty_for_torque(force_n * self.wheel_radius_m)
            .clamp(0.0, 1.0)
    }

    /// Both brakes' forces at these duties.
    pub fn forces(&self, duties: &BrakeDuties) -> BrakeForces {
        BrakeForces {
            left_n: self.force_for_duty(duties.left),
            right_n: self.force_for_duty(duties.right),
        }
    }

    /// Both brakes' duties for these forces.
    pub fn duties(&self, forces: &BrakeForces) -> BrakeDuties {
        BrakeDuties {
            left: self.duty_for_force(forces.left_n),
            right: self.duty_for_force(forces.right_n),
        }
    }

    /// The drag of an unpowered brake, as a force at the floor.
    pub fn min_force_n(&self) -> f64 {
        self.force_for_duty(0.0)
    }

    /// The force at full current.
    pub fn max_force_n(&self) -> f64 {
        self.force_for_duty(1.0)
    }
}

/// The board's PWM resolution: duties are sent in whole steps of 1 / `steps`, so what is applied
/// (and what the closed loop must account for) is the rounded duty, not the computed one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pwm {
    steps: f64,
}

impl Pwm {
    /// `steps` PWM steps for full duty (brakes.toml `pwm_steps`; 0 is taken as 1).
    pub fn new(steps: u32) -> Self {
        Pwm {
            steps: steps.max(1) as f64,
        }
    }

    pub fn steps(&self) -> f64 {
        self.steps
    }

    /// `duty` rounded to the nearest whole step.
    pub fn quantize(&self, duty: f64) -> f64 {
        (duty * self.steps).round() / self.steps
    }

    /// Both duties rounded to whole steps.
    pub fn quantize_duties(&self, duties: &BrakeDuties) -> BrakeDuties {
        BrakeDuties {
            left: self.quantize(duties.left),
            right: self.quantize(duties.right),
        }
    }
}
