//! The configured controller: the guards every braking law shares (brake only while moving
//! forward toward an obstacle inside d_max, never toward a blocked side) and the [`BrakeLaw`]
//! behind them, chosen by `[control] controller`. A new law is a new `BrakeLaw`.

use super::actuator::{BrakeActuator, BrakeDuties, BrakeForces};
use super::closed_loop::{ClosedLoop, ClosedLoopLaw, EstimatedHandleForces};
use super::decision::{Decision, Side};
use super::open_loop::OpenLoopLaw;
use super::Motion;
use crate::config::{BrakeCalibration, ControlConfig, ControllerKind, WalkerCalibration};

/// A braking law: the duties for an obstacle ahead. Called by [`BrakeController::command`] only
/// once its guards have passed: the walker moves forward, the obstacle is `distance_m` ahead and
/// nearer than d_max, and the turning `side` is not blocked.
pub trait BrakeLaw: std::fmt::Debug + Send + Sync {
    /// The name used in rollator.toml and on the command line.
    fn name(&self) -> &'static str;

    /// The duties to turn toward `side`. `applied` are the forces of the duties on the brakes
    /// now (what the measured `motion` happened under).
    fn duties(
        &self,
        distance_m: f64,
        side: Side,
        motion: &Motion,
        applied: &BrakeForces,
    ) -> BrakeDuties;
}

/// The manual baseline (`none`): never brakes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Released;

impl BrakeLaw for Released {
    fn name(&self) -> &'static str {
        "none"
    }

    fn duties(&self, _: f64, _: Side, _: &Motion, _: &BrakeForces) -> BrakeDuties {
        BrakeDuties::RELEASED
    }
}

/// The configured controller: the shared guards around one [`BrakeLaw`].
#[derive(Debug)]
pub struct BrakeController {
    kind: ControllerKind,
    d_max_m: f64,
    min_speed_m_per_s: f64,
    /// The walker model of eq. 5.11, for the handle forces whatever the law.
    model: ClosedLoop,
    actuator: BrakeActuator,
    law: Box<dyn BrakeLaw>,
}

impl BrakeController {
    /// The controller `config.controller` names.
    pub fn new(
        config: &ControlConfig,
        walker: &WalkerCalibration,
        brakes: &BrakeCalibration,
    ) -> Self {
        let actuator = BrakeActuator::new(walker.rear_wheel_radius_m(), brakes.clone());
        let model = walker_model(config, walker, &actuator);
        let law: Box<dyn BrakeLaw> = match config.controller {
            // The predictive law needs the map and its own state between frames, so the
            // `Decider` runs it (`control::predictive`); it has no use for this slot.
            ControllerKind::None | ControllerKind::Predictive => Box::new(Released),
            ControllerKind::OpenLoop => Box::new(OpenLoopLaw {
                d_min_m: config.d_min_m,
                d_max_m: config.d_max_m,
            }),
            ControllerKind::ClosedLoop => Box::new(ClosedLoopLaw {
                model,
                actuator: actuator.clone(),
            }),
        };
        Self::assemble(config, model, actuator, law)
    }

    /// The guards and walker model of `config` around any law (`config.controller` is then only
    /// reported by [`BrakeController::kind`]).
    pub fn with_law(
        config: &ControlConfig,
        walker: &WalkerCalibration,
        brakes: &BrakeCalibration,
        law: Box<dyn BrakeLaw>,
    ) -> Self {
        let actuator = BrakeActuator::new(walker.rear_wheel_radius_m(), brakes.clone());
        let model = walker_model(config, walker, &actuator);
        Self::assemble(config, model, actuator, law)
    }

    fn assemble(
        config: &ControlConfig,
        model: ClosedLoop,
        actuator: BrakeActuator,
        law: Box<dyn BrakeLaw>,
    ) -> Self {
        BrakeController {
            kind: config.controller,
            d_max_m: config.d_max_m,
            min_speed_m_per_s: config.min_speed_m_per_s,
            model,
            actuator,
            law,
        }
    }

    pub fn kind(&self) -> ControllerKind {
        self.kind
    }

    pub fn law(&self) -> &dyn BrakeLaw {
        self.law.as_ref()
    }

    /// The walker model (eq. 5.11, 5.17) with this configuration's gains and brakes.
    pub fn model(&self) -> &ClosedLoop {
        &self.model
    }

    pub fn actuator(&self) -> &BrakeActuator {
        &self.actuator
    }

    /// Eq. 5.11: the user's handle forces that explain the measured motion under the `applied`
    /// duties.
    pub fn handle_forces(&self, motion: &Motion, applied: &BrakeDuties) -> EstimatedHandleForces {
        self.model
            .handle_forces(motion, &self.actuator.forces(applied))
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
        if !moving_forward || !near || decision.side_blocked {
            return BrakeDuties::RELEASED;
        }
        let applied = self.actuator.forces(applied);
        self.law.duties(distance, decision.side, motion, &applied)
    }
}

/// The walker model of eq. 5.11 and 5.17: `config`'s gains, the walker's lever arms, the brakes'
/// force range.
fn walker_model(
    config: &ControlConfig,
    walker: &WalkerCalibration,
    actuator: &BrakeActuator,
) -> ClosedLoop {
    ClosedLoop {
        linear_damping_n_s_per_m: config.model_linear_damping_n_s_per_m,
        angular_damping_n_m_s_per_rad: config.model_angular_damping_n_m_s_per_rad,
        brake_lever_m: walker.handles.brake_lever_m,
        alpha: walker.handles.alpha,
        min_force_n: actuator.min_force_n(),
        max_force_n: actuator.max_force_n(),
        radius_margin_m: config.radius_margin_m,
        thesis_unsigned_radius: config.thesis_unsigned_radius,
    }
}
