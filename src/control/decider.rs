//! The map-to-brakes half of a pipeline step (thesis Fig. 4.1) with the state it keeps between
//! frames: the side chosen last, the open space, and the duties on the brakes, which the next
//! frame's handle-force estimate and the closed loop must account for.

use super::actuator::{BrakeDuties, Pwm};
use super::controller::BrakeController;
use super::decision::{
    front_distance, open_space, side_blocked, ArcSettings, Corridor, Decision, OpenSpace,
    SideChooser, SideStrip, UserIntent,
};
use super::predictive::{Plan, Predictive};
use super::Motion;
use crate::config::{Calibration, ControlConfig, ControllerKind};
use crate::geometry::Pose2;
use crate::map::OccupancyGrid;
use crate::sensors::Time;

/// Decides (distance ahead, open side) and commands the brakes, one frame at a time.
#[derive(Debug)]
pub struct Decider {
    corridor: Corridor,
    strip: SideStrip,
    arc: ArcSettings,
    chooser: SideChooser,
    intent: UserIntent,
    space: OpenSpace,
    controller: BrakeController,
    /// The board's PWM resolution.
    pwm: Pwm,
    /// What is on the brakes now.
    applied: BrakeDuties,
    /// The predictive law (`controller = "predictive"`) and its last plan, which `command`
    /// sends instead of the controller's.
    predictive: Option<Predictive>,
    plan: Option<Plan>,
}

impl Decider {
    /// The decisions and controller of `control` for the walker, brakes and depth camera of
    /// `calibration`, brakes released.
    pub fn new(control: &ControlConfig, calibration: &Calibration) -> Self {
        let controller = BrakeController::new(control, &calibration.walker, &calibration.brakes);
        Self::with_controller(control, calibration, controller)
    }

    /// As [`Decider::new`], with a controller built elsewhere (another [`super::BrakeLaw`]).
    pub fn with_controller(
        control: &ControlConfig,
        calibration: &Calibration,
        controller: BrakeController,
    ) -> Self {
        let c = control;
        let frame = &calibration.walker.frame;
        let depth = &calibration.kinect.depth;
        let corridor = Corridor {
            front_m: frame.length_m - frame.rear_overhang_m,
            half_width_m: 0.5 * frame.width_m,
            length_m: c.seen_empty_range_m.max(c.d_max_m),
        };
        let strip = SideStrip {
            rear_m: -(frame.rear_overhang_m + 0.05),
            front_m: frame.length_m - frame.rear_overhang_m,
            half_width_m: 0.5 * frame.width_m + frame.rear_wheel_protrusion_m,
            clearance_m: c.side_clearance_m,
        };
        let arc = ArcSettings {
            half_width_rad: c.arc_half_width_deg.to_radians(),
            sub_arc_rad: c.sub_arc_deg.to_radians(),
            range_m: c.seen_empty_range_m,
            min_range_m: depth.min_range_m,
        };
        Decider {
            corridor,
            strip,
            arc,
            chooser: SideChooser::new(c.side_hysteresis),
            intent: UserIntent {
                min_difference_n: c.intent_min_difference_n,
                weight: c.intent_weight,
            },
            space: OpenSpace::default(),
            controller,
            pwm: Pwm::new(calibration.brakes.pwm_steps),
            applied: BrakeDuties::RELEASED,
            predictive: (c.controller == ControllerKind::Predictive)
                .then(|| Predictive::new(&c.predictive, c.min_speed_m_per_s, calibration))
                .flatten(),
            plan: None,
        }
    }

    /// The decisions for the walker at `pose` with its camera at `camera` (both world frame):
    /// the distance ahead, the open space, and the side to turn to, tipped by the user's intent
    /// from the handle forces under the applied duties (eq. 5.11). The predictive law, when
    /// configured, plans its duties here too (at time `t`).
    pub fn decide(
        &mut self,
        grid: &OccupancyGrid,
        pose: &Pose2,
        camera: &Pose2,
        motion: &Motion,
        t: Time,
    ) -> Decision {
        if let Some(p) = self.predictive.as_mut() {
            self.plan = Some(p.plan(grid, pose, motion, &self.applied, t));
        }
        let front = front_distance(grid, pose, &self.corridor);
        open_space(grid, camera, &self.arc, &mut self.space);
        let hands = self.controller.handle_forces(motion, &self.applied);
        let side = self
            .chooser
            .choose_with_intent(&self.space, self.intent.of(&hands));
        Decision {
            front_distance_m: front,
            side,
            side_blocked: side_blocked(grid, pose, side, &self.strip),
        }
    }

    /// The duties to send for `decision`: the controller's, in whole PWM steps. They are what
    /// is applied from now on.
    pub fn command(&mut self, decision: &Decision, motion: &Motion) -> BrakeDuties {
        let duties = match (&self.predictive, &self.plan) {
            (Some(_), Some(plan)) => plan.duties,
            (Some(_), None) => BrakeDuties::RELEASED,
            (None, _) => self.controller.command(decision, motion, &self.applied),
        };
        let duties = self.pwm.quantize_duties(&duties);
        self.applied = duties;
        duties
    }

    /// Both brakes released (a fault, the watchdog).
    pub fn release(&mut self) {
        self.applied = BrakeDuties::RELEASED;
        self.plan = None;
        if let Some(p) = self.predictive.as_mut() {
            p.forget_prediction();
        }
    }

    /// The predictive law's last plan (`controller = "predictive"`).
    pub fn plan(&self) -> Option<&Plan> {
        self.plan.as_ref()
    }

    /// The predictive law, when configured.
    pub fn predictive(&self) -> Option<&Predictive> {
        self.predictive.as_ref()
    }

    /// For a decider that watches but does not drive the brakes: the duties actually applied.
    pub fn assume_applied(&mut self, duties: BrakeDuties) {
        self.applied = duties;
    }

    /// The duties on the brakes now.
    pub fn applied(&self) -> BrakeDuties {
        self.applied
    }

    /// Whether a brake is on.
    pub fn engaged(&self) -> bool {
        self.applied != BrakeDuties::RELEASED
    }

    pub fn open_space(&self) -> &OpenSpace {
        &self.space
    }

    pub fn controller(&self) -> &BrakeController {
        &self.controller
    }

    pub fn pwm(&self) -> Pwm {
        self.pwm
    }

    pub fn corridor(&self) -> &Corridor {
        &self.corridor
    }
}
