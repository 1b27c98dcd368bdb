//! From the map to brake commands (thesis ch. 5.2-5.3), one file per part of Fig. 4.1's last
//! stage, so each equation is found by its file's name:
//! - `decision`: what the map says (distance ahead, open side, side blocked, user intent);
//! - `controller`: the [`BrakeLaw`] trait and the guards all laws share;
//! - `open_loop`: eq. 5.13; `closed_loop`: eq. 5.11, 5.15 and 5.17;
//! - `actuator`: the brakes' force, torque and PWM duty kept apart (F = T / r_wheel at the floor);
//! - `decider`: the decisions and the controller with their state between frames;
//! - `predictive`: the dynamic-window law (`controller = "predictive"`), which predicts the
//!   walker's motion for candidate brake pairs with the simulator's own dynamics.

mod actuator;
mod closed_loop;
mod controller;
mod decider;
mod decision;
mod open_loop;
pub mod predictive;

pub use actuator::{BrakeActuator, BrakeDuties, BrakeForces, Pwm};
pub use closed_loop::{ClosedLoop, ClosedLoopLaw, EstimatedHandleForces};
pub use controller::{BrakeController, BrakeLaw, Released};
pub use decider::Decider;
pub use decision::{
    front_distance, open_space, side_blocked, ArcSettings, Corridor, Decision, OpenSpace, Side,
    SideChooser, SideStrip, SubArc, UserIntent,
};
pub use open_loop::{open_loop_level, OpenLoopLaw};

/// Measured motion of the walker (from the encoders).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motion {
    /// Forward speed of the rear-axle midpoint.
    pub speed_m_per_s: f64,
    /// Yaw rate, counter-clockwise positive.
    pub yaw_rate_rad_per_s: f64,
}

#[cfg(test)]
mod tests;
