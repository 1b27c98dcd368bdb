//! From the map to brake commands (thesis ch. 5.2-5.3): the decisions (how far is the obstacle
//! ahead, which side is open) and the controllers (`none`, `open-loop`, `closed-loop`), with the
//! brakes' force, torque and PWM duty kept apart (F = T / r_wheel at the floor).

mod decision;
mod laws;

pub use decision::{
    front_distance, open_space, side_blocked, ArcSettings, Corridor, OpenSpace, Side, SideChooser,
    SideStrip, SubArc, UserIntent,
};
pub use laws::{open_loop_level, BrakeForces, ClosedLoop, HandleForces, Motion};

use crate::config::{BrakeCalibration, ControlConfig, ControllerKind, WalkerCalibration};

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

    /// The drag of an unpowered brake, as a force at the floor.
    pub fn min_force_n(&self) -> f64 {
        self.force_for_duty(0.0)
    }

    /// The force at full current.
    pub fn max_force_n(&self) -> f64 {
        self.force_for_duty(1.0)
    }
}

/// What the decisions found this frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    /// Walker front to the nearest obstacle in the corridor, `None` if clear.
    pub front_distance_m: Option<f64>,
    pub side: Side,
    /// An obstacle right beside the walker on the turning side: turning now would sweep the
    /// rear wheel and the frame into it, so the brakes wait.
    pub side_blocked: bool,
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

    fn on(side: Side, level: f64) -> BrakeDuties {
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

/// The configured controller.
#[derive(Debug, Clone)]
pub struct BrakeController {
    kind: ControllerKind,
    d_min_m: f64,
    d_max_m: f64,
    min_speed_m_per_s: f64,
    law: ClosedLoop,
    actuator: BrakeActuator,
}

impl BrakeController {
    pub fn new(
        config: &ControlConfig,
        walker: &WalkerCalibration,
        brakes: &BrakeCalibration,
    ) -> Self {
        let actuator = BrakeActuator::new(walker.rear_wheel_radius_m(), brakes.clone());
        let law = ClosedLoop {
            linear_damping_n_s_per_m: config.model_linear_damping_n_s_per_m,
            angular_damping_n_m_s_per_rad: config.model_angular_damping_n_m_s_per_rad,
            brake_lever_m: walker.handles.brake_lever_m,
            alpha: walker.handles.alpha,
            min_force_n: actuator.min_force_n(),
            max_force_n: actuator.max_force_n(),
            radius_margin_m: config.radius_margin_m,
            thesis_unsigned_radius: config.thesis_unsigned_radius,
        };
        BrakeController {
            kind: config.controller,
            d_min_m: config.d_min_m,
            d_max_m: config.d_max_m,
            min_speed_m_per_s: config.min_speed_m_per_s,
            law,
            actuator,
        }
    }

    pub fn kind(&self) -> ControllerKind {
        self.kind
    }

    pub fn law(&self) -> &ClosedLoop {
        &self.law
    }

    pub fn actuator(&self) -> &BrakeActuator {
        &self.actuator
    }

    /// The duties for this frame. `applied` are the duties currently on the brakes (the closed
    /// loop needs their forces to estimate the handle forces). Brakes act only while the walker
    /// moves forward: standing, or backing up, they are released.
    pub fn command(
        &self,
        decision: &Decision,
        motion: &Motion,
        applied: &BrakeDuties,
    ) -> BrakeDuties {
        let Some(distance) = decision.front_distance_m else {
            return BrakeDuties::RELEASED;
        };
        let moving_forward =
            motion.speed_m_per_s > self.min_speed_m_per_s && motion.yaw_rate_rad_per_s.is_finite();
        let near = distance < self.d_max_m;
        if self.kind == ControllerKind::None || !moving_forward || !near || decision.side_blocked {
            return BrakeDuties::RELEASED;
        }
        match self.kind {
            ControllerKind::None => BrakeDuties::RELEASED,
            ControllerKind::OpenLoop => BrakeDuties::on(
                decision.side,
                open_loop_level(distance, self.d_min_m, self.d_max_m),
            ),
            ControllerKind::ClosedLoop => {
                let a = &self.actuator;
                let applied = BrakeForces {
                    left_n: a.force_for_duty(applied.left),
                    right_n: a.force_for_duty(applied.right),
                };
                let f = self.law.brakes(distance, decision.side, motion, &applied);
                BrakeDuties {
                    left: a.duty_for_force(f.left_n),
                    right: a.duty_for_force(f.right_n),
                }
            }
        }
    }
}

#[cfg(test)]
mod tests;
