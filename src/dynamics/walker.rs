//! The walker's planar dynamics with brakes, wheel-floor contact and slip (thesis ch. 5.1,
//! eqs. 5.2-5.4, corrected; derivations in `docs/DYNAMICS.md`).
//!
//! # Model
//! Rear-axle midpoint model, centre of mass on the axle (as in the thesis). Generalised velocities:
//! body-frame forward speed `v` and yaw rate `omega`; the rear axle does not slide sideways, so
//! `x' = v cos(phi)`, `y' = v sin(phi)` satisfy eq. 5.4 identically (eq. 5.3 integrated x and y
//! separately and would let the walker skid).
//!
//! Forces along the walker's x axis: the handle pushes `F_hL`, `F_hR` at `y = +-r_h = +-alpha r_b`
//! and one contact force `F_L`, `F_R` per rear wheel at `y = +-r_b` (left positive). A force `F`
//! along +x at lateral offset `y` has the yaw moment `-y F`, so
//!
//! ```text
//! m v'     = F_hL + F_hR + F_L + F_R - D v
//! I omega' = r_b [alpha (F_hR - F_hL) + (F_R - F_L)] - D_phi omega
//! ```
//!
//! For both wheels rolling forward `F_i = -(B_i + rho)` (brake force `B_i = T_i / r_wheel`, rolling
//! resistance `rho` per wheel) and these are eqs. 5.2/5.3 along the body axis: braking the right
//! wheel (`F_R < 0`) gives a negative (clockwise) moment: the walker turns right.
//!
//! # Contact forces: Coulomb friction per wheel
//! Each wheel's contact point moves at `u_L = v - r_b omega`, `u_R = v + r_b omega` (the same
//! `r_b` as the lever, so the contact forces' power is `F_L u_L + F_R u_R`). Rolling resistance and
//! the brake oppose `u_i` with magnitude `R_i = rho + B_i` while it is non-zero and, at `u_i = 0`,
//! hold the wheel with any force up to `R_i` (stiction). They never drive the walker and never
//! reverse a wheel: an inner wheel turning backwards (`|R| < r_b`) is braked forwards.
//!
//! # Integration (fixed step `h <= max_step_s`, 1 ms by default)
//! Over a step the viscous part is integrated exactly with the forces held constant (exponential
//! Euler): `v+ = e_v v + c_v F`, `e_v = exp(-D h / m)`, `c_v = (1 - e_v) / D` (`h / m` for `D = 0`),
//! likewise `omega` with `I`, `D_phi`. The Coulomb forces are implicit (Moreau time stepping): with
//! the free end-of-step wheel speeds `u_f` (no contact forces) and `W = J C J^T`
//! (`C = diag(c_v, c_w)`, `J` the map to wheel speeds), the end speeds are `u = u_f + W F`, and
//! `F` solves, per wheel, "`u_i = 0` and `|F_i| <= R_i`" or "`F_i = -R_i sign(u_i)`". This is the
//! optimality condition of the strictly convex box QP `min 1/2 F'WF + F'u_f, |F_i| <= R_i`, hence
//! unique; it is solved exactly by enumerating the 9 stick/slide-sign cases. A resisting force
//! therefore clamps a speed at zero instead of overshooting, a stopped walker with forces inside the
//! limits stays exactly at rest, and the kinetic energy cannot grow without handle forces (proof in
//! `docs/DYNAMICS.md`). The pose follows the end-of-step velocities along an exact arc.

use super::brakes::BrakeSim;
use super::floor::{FloorCondition, FloorError, Traction};
use crate::config::{BrakeCalibration, WalkerCalibration};
use crate::geometry::{Pose2, GRAVITY_M_PER_S2};
use crate::sensors::{BrakeCommand, Time};
use thiserror::Error;

/// Default integrator step: 1 kHz.
pub const DEFAULT_MAX_STEP_S: f64 = 1e-3;

#[derive(Debug, Clone, PartialEq, Error)]
pub enum DynamicsError {
    #[error("walker dynamics: {name} must be {expected}, found {value}")]
    InvalidParameter {
        name: &'static str,
        expected: &'static str,
        value: f64,
    },
    #[error("walker dynamics: brake calibration: {0}")]
    InvalidBrakes(String),
    #[error(transparent)]
    Floor(#[from] FloorError),
    #[error("walker dynamics: time step must be positive and finite, found {0}")]
    InvalidStep(f64),
    #[error("walker dynamics: {0} is not finite")]
    NotFinite(&'static str),
}

/// The (simulated) user's forward push on each handle along the walker's x axis (N), the
/// dynamics' input; negative pulls back. The controller's estimate of it from the motion is
/// [`crate::control::EstimatedHandleForces`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AppliedHandleForces {
    pub left_n: f64,
    pub right_n: f64,
}

impl AppliedHandleForces {
    pub fn new(left_n: f64, right_n: f64) -> Self {
        AppliedHandleForces { left_n, right_n }
    }
    /// The same push on both handles.
    pub fn both(f: f64) -> Self {
        AppliedHandleForces::new(f, f)
    }
    pub fn mirrored(&self) -> Self {
        AppliedHandleForces::new(self.right_n, self.left_n)
    }
}

/// The physical parameters of the simulated walker, taken from `walker.toml` (the true plant; the
/// controller's own D and D_phi are separate settings).
#[derive(Debug, Clone, PartialEq)]
pub struct DynamicsParams {
    pub mass_kg: f64,
    /// About the vertical axis through the rear-axle midpoint.
    pub inertia_kg_m2: f64,
    /// D (N s/m).
    pub linear_damping_n_s_per_m: f64,
    /// D_phi (N m s/rad).
    pub angular_damping_n_m_s_per_rad: f64,
    /// Coulomb rolling resistance of the whole walker (N), applied half at each rear contact point.
    pub rolling_friction_n: f64,
    /// r_b: lateral offset of each rear contact point from the centre line (m).
    pub brake_lever_m: f64,
    /// alpha = r_h / r_b.
    pub alpha: f64,
    pub wheel_radius_m: f64,
    /// Share of the weight on the two rear wheels together.
    pub rear_load_fraction: f64,
    /// The integrator never steps further than this (s).
    pub max_step_s: f64,
}

impl DynamicsParams {
    pub fn from_calibration(walker: &WalkerCalibration) -> Self {
        DynamicsParams {
            mass_kg: walker.mass.mass_kg,
            inertia_kg_m2: walker.mass.inertia_kg_m2,
            linear_damping_n_s_per_m: walker.damping.linear_n_s_per_m,
            angular_damping_n_m_s_per_rad: walker.damping.angular_n_m_s_per_rad,
            rolling_friction_n: walker.damping.rolling_friction_n,
            brake_lever_m: walker.handles.brake_lever_m,
            alpha: walker.handles.alpha,
            wheel_radius_m: walker.rear_wheel_radius_m(),
            rear_load_fraction: walker.mass.rear_load_fraction,
            max_step_s: DEFAULT_MAX_STEP_S,
        }
    }

    /// Normal load on each rear wheel (N), the rear share split equally.
    pub fn wheel_normal_load_n(&self) -> f64 {
        0.5 * self.rear_load_fraction * self.mass_kg * GRAVITY_M_PER_S2
    }

    /// Rolling resistance per rear wheel (N).
    pub fn rolling_per_wheel_n(&self) -> f64 {
        0.5 * self.rolling_friction_n
    }

    /// The handle forces that hold the walker at speed `v_m_per_s` and yaw rate
    /// `omega_rad_per_s` under brake forces `brake_left_n`, `brake_right_n` at the floor, both
    /// wheels rolling forward: the steady state of the equations of motion above solved for the
    /// push (eq. 5.11 with this walker's D, D_phi and rolling resistance),
    ///   F_hL + F_hR = D v + B_L + B_R + 2 rho,
    ///   F_hR - F_hL = (D_phi omega / r_b + B_R - B_L) / alpha.
    /// [`WalkerSim::steady_state`] is its inverse. With alpha = 0 the handles cannot turn the
    /// walker and the difference is taken as 0.
    pub fn steady_handle_forces(
        &self,
        v_m_per_s: f64,
        omega_rad_per_s: f64,
        brake_left_n: f64,
        brake_right_n: f64,
    ) -> AppliedHandleForces {
        let sum = self.linear_damping_n_s_per_m * v_m_per_s
            + brake_left_n
            + brake_right_n
            + self.rolling_friction_n;
        let diff = if self.alpha > 0.0 {
            (self.angular_damping_n_m_s_per_rad * omega_rad_per_s / self.brake_lever_m
                + brake_right_n
                - brake_left_n)
                / self.alpha
        } else {
            0.0
        };
        AppliedHandleForces::new(0.5 * (sum - diff), 0.5 * (sum + diff))
    }

    fn validate(&self) -> Result<(), DynamicsError> {
        let positive = [
            ("mass_kg", self.mass_kg),
            ("inertia_kg_m2", self.inertia_kg_m2),
            ("brake_lever_m", self.brake_lever_m),
            ("wheel_radius_m", self.wheel_radius_m),
            ("rear_load_fraction", self.rear_load_fraction),
            ("max_step_s", self.max_step_s),
        ];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(DynamicsError::InvalidParameter {
                    name,
                    expected: "positive and finite",
                    value,
                });
            }
        }
        let non_negative = [
            ("linear_damping_n_s_per_m", self.linear_damping_n_s_per_m),
            (
                "angular_damping_n_m_s_per_rad",
                self.angular_damping_n_m_s_per_rad,
            ),
            ("rolling_friction_n", self.rolling_friction_n),
            ("alpha", self.alpha),
        ];
        for (name, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(DynamicsError::InvalidParameter {
                    name,
                    expected: "non-negative and finite",
                    value,
                });
            }
        }
        if self.rear_load_fraction > 1.0 {
            return Err(DynamicsError::InvalidParameter {
                name: "rear_load_fraction",
                expected: "at most 1",
                value: self.rear_load_fraction,
            });
        }
        Ok(())
    }
}

/// One rear wheel's state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelState {
    /// Accumulated rotation (rad, forward positive): what the encoder counts.
    pub angle_rad: f64,
    /// Speed of the contact point over the floor (m/s).
    pub ground_speed_m_per_s: f64,
    /// Rim speed `omega_wheel r_wheel` (m/s); slower than the ground speed while the wheel creeps.
    pub rim_speed_m_per_s: f64,
    /// The brake's actual torque (N m).
    pub brake_torque_n_m: f64,
    pub skidding: bool,
}

/// Everything that evolves.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WalkerState {
    pub t: Time,
    /// Rear-axle midpoint in the world (m).
    pub x_m: f64,
    pub y_m: f64,
    /// Heading (rad, counter-clockwise), continuous (not wrapped).
    pub heading_rad: f64,
    /// Body-frame forward speed (m/s).
    pub v_m_per_s: f64,
    /// Yaw rate (rad/s, counter-clockwise).
    pub omega_rad_per_s: f64,
    pub left: WheelState,
    pub right: WheelState,
}

impl WalkerState {
    /// The pose with the heading wrapped to (-pi, pi].
    pub fn pose(&self) -> Pose2 {
        Pose2::new(self.x_m, self.y_m, self.heading_rad)
    }
    /// World-frame velocity of the axle midpoint.
    pub fn world_velocity(&self) -> (f64, f64) {
        let (s, c) = self.heading_rad.sin_cos();
        (self.v_m_per_s * c, self.v_m_per_s * s)
    }
}

/// What one wheel's contact did during the (last sub-)step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelReport {
    pub normal_load_n: f64,
    pub brake_torque_n_m: f64,
    /// What the brake asks of the floor, `T / r_wheel` (N).
    pub brake_demand_n: f64,
    /// Force along the walker's +x the floor exerted on the wheel (N): rolling resistance plus the
    /// transmitted brake force, always against the wheel's ground motion.
    pub contact_force_n: f64,
    pub ground_speed_m_per_s: f64,
    pub rim_speed_m_per_s: f64,
    pub slip_ratio: f64,
    pub skidding: bool,
    /// The wheel's contact point is at rest (held by stiction).
    pub stuck: bool,
}

/// What a call of [`WalkerSim::step`] did (contact values from its last sub-step); not to be
/// confused with [`crate::pipeline::StepReport`], what one pipeline step did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WalkerStepReport {
    pub t: Time,
    pub substeps: u32,
    pub handles: AppliedHandleForces,
    pub left: WheelReport,
    pub right: WheelReport,
    /// Net force along the walker's x (N) and net yaw moment (N m), damping included.
    pub net_force_n: f64,
    pub net_moment_n_m: f64,
}

/// The equilibrium under constant handle forces and brake torques (both wheels rolling forward).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteadyState {
    pub v_m_per_s: f64,
    pub omega_rad_per_s: f64,
    /// Signed turning radius v / omega (positive left; infinite straight ahead), eq. 5.9 corrected.
    pub radius_m: f64,
    /// omega / v (1/m).
    pub curvature_per_m: f64,
}

/// The simulated walker: dynamics, both brakes, the floor contact.
#[derive(Debug, Clone)]
pub struct WalkerSim {
    params: DynamicsParams,
    floor: FloorCondition,
    brakes: [BrakeSim; 2],
    state: WalkerState,
    guide_rail: bool,
}

/// One step's per-wheel outcome of the contact solve.
#[derive(Debug, Clone, Copy)]
struct Contact {
    force: [f64; 2],
    stuck: [bool; 2],
}

impl WalkerSim {
    /// A walker at rest at the origin, heading +x, brakes released.
    pub fn new(
        walker: &WalkerCalibration,
        brakes: &BrakeCalibration,
        floor: FloorCondition,
    ) -> Result<Self, DynamicsError> {
        Self::with_params(DynamicsParams::from_calibration(walker), brakes, floor)
    }

    pub fn with_params(
        params: DynamicsParams,
        brakes: &BrakeCalibration,
        floor: FloorCondition,
    ) -> Result<Self, DynamicsError> {
        params.validate()?;
        floor.validate()?;
        let (d, t) = (&brakes.curve_duty, &brakes.curve_torque_n_m);
        if d.len() < 2 || d.len() != t.len() {
            return Err(DynamicsError::InvalidBrakes(format!(
                "curve needs at least two (duty, torque) points of equal count, found {} and {}",
                d.len(),
                t.len()
            )));
        }
        if !t.iter().chain(d).all(|x| x.is_finite()) || t[0] < 0.0 {
            return Err(DynamicsError::InvalidBrakes(
                "curve values must be finite, torques >= 0".into(),
            ));
        }
        if !(brakes.response_time_s.is_finite() && brakes.response_time_s >= 0.0) {
            return Err(DynamicsError::InvalidBrakes(format!(
                "response_time_s must be >= 0, found {}",
                brakes.response_time_s
            )));
        }
        let b = BrakeSim::new(brakes);
        let mut state = WalkerState::default();
        state.left.brake_torque_n_m = b.torque_n_m();
        state.right.brake_torque_n_m = b.torque_n_m();
        Ok(WalkerSim {
            params,
            floor,
            brakes: [b.clone(), b],
            state,
            guide_rail: false,
        })
    }

    pub fn params(&self) -> &DynamicsParams {
        &self.params
    }

    pub fn floor(&self) -> FloorCondition {
        self.floor
    }

    pub fn set_floor(&mut self, floor: FloorCondition) -> Result<(), DynamicsError> {
        floor.validate()?;
        self.floor = floor;
        Ok(())
    }

    pub fn state(&self) -> &WalkerState {
        &self.state
    }

    /// Direct access for the integrator (collisions, resets). Keep `omega` at 0 on a guide rail.
    pub fn state_mut(&mut self) -> &mut WalkerState {
        &mut self.state
    }

    pub fn set_pose(&mut self, pose: Pose2) {
        self.state.x_m = pose.x;
        self.state.y_m = pose.y;
        self.state.heading_rad = pose.heading;
    }

    /// Sets the velocities (e.g. after a collision impulse); `omega` is ignored on a guide rail.
    pub fn set_velocity(&mut self, v_m_per_s: f64, omega_rad_per_s: f64) {
        self.state.v_m_per_s = v_m_per_s;
        self.state.omega_rad_per_s = if self.guide_rail {
            0.0
        } else {
            omega_rad_per_s
        };
        self.update_wheel_speeds_after_reset();
    }

    /// Stops the walker dead (a wall).
    pub fn stop(&mut self) {
        self.set_velocity(0.0, 0.0);
    }

    /// A guide rail forces the walker along its current heading: `omega = 0`, heading fixed, the
    /// rail takes whatever yaw moment the forces produce (the thesis's slip test, Figs. 6.1/6.2).
    pub fn set_guide_rail(&mut self, on: bool) {
        self.guide_rail = on;
        if on {
            self.state.omega_rad_per_s = 0.0;
            self.update_wheel_speeds_after_reset();
        }
    }

    pub fn guide_rail(&self) -> bool {
        self.guide_rail
    }

    /// `1/2 m v^2 + 1/2 I omega^2` (J); the wheels' own spin energy is neglected.
    pub fn kinetic_energy(&self) -> f64 {
        let p = &self.params;
        0.5 * p.mass_kg * self.state.v_m_per_s.powi(2)
            + 0.5 * p.inertia_kg_m2 * self.state.omega_rad_per_s.powi(2)
    }

    /// Sets both brakes as if `brakes` had been applied long enough to settle (torque on the
    /// curve, no lag left): a prediction starts from the duties on the brakes now.
    pub fn settle_brakes(&mut self, brakes: &BrakeCommand) {
        for (b, duty) in self.brakes.iter_mut().zip([brakes.left, brakes.right]) {
            b.reset();
            // exp(-1e3 s / tau) is 0: the torque lands on the target.
            b.step(1e3, duty);
        }
        self.state.left.brake_torque_n_m = self.brakes[0].torque_n_m();
        self.state.right.brake_torque_n_m = self.brakes[1].torque_n_m();
    }

    /// The brakes' actual torques (N m), left and right.
    pub fn brake_torques_n_m(&self) -> (f64, f64) {
        (self.brakes[0].torque_n_m(), self.brakes[1].torque_n_m())
    }

    fn update_wheel_speeds_after_reset(&mut self) {
        let r = self.params.brake_lever_m;
        let s = &mut self.state;
        s.left.ground_speed_m_per_s = s.v_m_per_s - r * s.omega_rad_per_s;
        s.right.ground_speed_m_per_s = s.v_m_per_s + r * s.omega_rad_per_s;
        s.left.rim_speed_m_per_s = s.left.ground_speed_m_per_s;
        s.right.rim_speed_m_per_s = s.right.ground_speed_m_per_s;
    }

    /// The equilibrium (eqs. 5.7/5.9 corrected) for constant handle forces and brake duties, with
    /// both wheels rolling forward and the brake forces as the floor transmits them. `None` when
    /// there is no such equilibrium (D or D_phi zero, the walker would not move forward, or the inner
    /// wheel would stop or roll backwards, `|R| <= r_b`).
    pub fn steady_state(
        &self,
        handles: AppliedHandleForces,
        brakes: &BrakeCommand,
    ) -> Option<SteadyState> {
        let p = &self.params;
        if p.linear_damping_n_s_per_m <= 0.0 || p.angular_damping_n_m_s_per_rad <= 0.0 {
            return None;
        }
        let n = p.wheel_normal_load_n();
        let cal = self.brakes[0].calibration();
        let b = |duty: f64| {
            let t = cal
                .torque_for_duty(duty)
                .min(cal.max_torque_n_m.max(cal.drag_torque_n_m()));
            self.floor.traction(t / p.wheel_radius_m, n, false).force_n
        };
        let (bl, br) = (b(brakes.left), b(brakes.right));
        let rho = p.rolling_per_wheel_n();
        let r = p.brake_lever_m;
        let v =
            (handles.left_n + handles.right_n - bl - br - 2.0 * rho) / p.linear_damping_n_s_per_m;
        let omega = r * (p.alpha * (handles.right_n - handles.left_n) - (br - bl))
            / p.angular_damping_n_m_s_per_rad;
        if !(v - r * omega > 0.0 && v + r * omega > 0.0) {
            return None;
        }
        Some(SteadyState {
            v_m_per_s: v,
            omega_rad_per_s: omega,
            radius_m: if omega == 0.0 {
                f64::INFINITY
            } else {
                v / omega
            },
            curvature_per_m: omega / v,
        })
    }

    /// Advances by `dt` seconds in `ceil(dt / max_step_s)` equal sub-steps with the handle forces and
    /// brake duties held constant.
    pub fn step(
        &mut self,
        dt: f64,
        handles: AppliedHandleForces,
        brakes: &BrakeCommand,
    ) -> Result<WalkerStepReport, DynamicsError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(DynamicsError::InvalidStep(dt));
        }
        if !(handles.left_n.is_finite() && handles.right_n.is_finite()) {
            return Err(DynamicsError::NotFinite("handle force"));
        }
        let n = (dt / self.params.max_step_s).ceil().max(1.0);
        if n > u32::MAX as f64 {
            return Err(DynamicsError::InvalidStep(dt));
        }
        let n = n as u32;
        let h = dt / n as f64;
        let t0 = self.state.t;
        let mut report = WalkerStepReport::default();
        for k in 0..n {
            report = self.substep(h, handles, brakes);
            // Times from the start of the call: no drift from repeated addition of h.
            self.state.t = t0 + h * (k + 1) as f64;
        }
        self.state.t = t0 + dt;
        report.t = self.state.t;
        report.substeps = n;
        Ok(report)
    }

    fn substep(
        &mut self,
        h: f64,
        handles: AppliedHandleForces,
        cmd: &BrakeCommand,
    ) -> WalkerStepReport {
        let p = &self.params;
        let r = p.brake_lever_m;
        let normal = p.wheel_normal_load_n();
        let rho = p.rolling_per_wheel_n();

        // Brakes, then what the floor can pass on of them.
        let torque = [
            self.brakes[0].step(h, cmd.left),
            self.brakes[1].step(h, cmd.right),
        ];
        let s = self.state;
        let u0 = [
            s.v_m_per_s - r * s.omega_rad_per_s,
            s.v_m_per_s + r * s.omega_rad_per_s,
        ];
        let was_skidding = [s.left.skidding, s.right.skidding];
        let mut traction = [Traction::default(); 2];
        let mut limit = [0.0; 2];
        for i in 0..2 {
            let demand = torque[i] / p.wheel_radius_m;
            traction[i] = self.floor.traction(demand, normal, was_skidding[i]);
            let brake = if u0[i] == 0.0 && traction[i].skidding {
                // A wheel at rest can be held up to the static limit.
                demand.min(self.floor.mu_static * normal)
            } else {
                traction[i].force_n
            };
            limit[i] = rho + brake;
        }

        // Viscous part exactly over the step, forces held constant.
        let (ev, cv) = decay(p.linear_damping_n_s_per_m, p.mass_kg, h);
        let (ew, cw) = decay(p.angular_damping_n_m_s_per_rad, p.inertia_kg_m2, h);
        let push = handles.left_n + handles.right_n;
        let twist = r * p.alpha * (handles.right_n - handles.left_n);
        let vf = ev * s.v_m_per_s + cv * push;
        let (v1, w1, contact) = if self.guide_rail {
            let total = limit[0] + limit[1];
            if vf.abs() <= cv * total {
                let share = |l: f64| {
                    if total > 0.0 {
                        -vf / cv * l / total
                    } else {
                        0.0
                    }
                };
                (
                    0.0,
                    0.0,
                    Contact {
                        force: [share(limit[0]), share(limit[1])],
                        stuck: [true, true],
                    },
                )
            } else {
                let sg = vf.signum();
                (
                    vf - sg * cv * total,
                    0.0,
                    Contact {
                        force: [-sg * limit[0], -sg * limit[1]],
                        stuck: [false, false],
                    },
                )
            }
        } else {
            let wf = ew * s.omega_rad_per_s + cw * twist;
            let uf = [vf - r * wf, vf + r * wf];
            let pp = cv + r * r * cw;
            let qq = cv - r * r * cw;
            let c = solve_contact(uf, pp, qq, limit);
            let (v1, w1) = match c.stuck {
                [false, false] => (
                    vf + cv * (c.force[0] + c.force[1]),
                    wf + cw * r * (c.force[1] - c.force[0]),
                ),
                _ => {
                    // Through the wheel speeds, so a stuck wheel is exactly at rest.
                    let ul = if c.stuck[0] {
                        0.0
                    } else {
                        uf[0] + (pp * c.force[0] + qq * c.force[1])
                    };
                    let ur = if c.stuck[1] {
                        0.0
                    } else {
                        uf[1] + (qq * c.force[0] + pp * c.force[1])
                    };
                    (0.5 * (ul + ur), (ur - ul) / (2.0 * r))
                }
            };
            (v1, w1, c)
        };

        // Wheels: ground speed, creep, rotation.
        let u1 = [v1 - r * w1, v1 + r * w1];
        let mut wheels = [WheelReport::default(); 2];
        let mut ws = [s.left, s.right];
        for i in 0..2 {
            let stuck = contact.stuck[i] || u1[i] == 0.0;
            let (slip, skidding) = if stuck {
                (0.0, false)
            } else {
                (traction[i].slip_ratio, traction[i].skidding)
            };
            let rim = u1[i] * (1.0 - slip);
            ws[i].angle_rad += rim * h / p.wheel_radius_m;
            ws[i].ground_speed_m_per_s = u1[i];
            ws[i].rim_speed_m_per_s = rim;
            ws[i].brake_torque_n_m = torque[i];
            ws[i].skidding = skidding;
            wheels[i] = WheelReport {
                normal_load_n: normal,
                brake_torque_n_m: torque[i],
                brake_demand_n: torque[i] / p.wheel_radius_m,
                contact_force_n: contact.force[i],
                ground_speed_m_per_s: u1[i],
                rim_speed_m_per_s: rim,
                slip_ratio: slip,
                skidding,
                stuck,
            };
        }

        // Pose along the arc of the end-of-step velocities: x' = v cos(phi), y' = v sin(phi).
        let half = 0.5 * w1 * h;
        let chord = if half == 0.0 {
            v1 * h
        } else {
            v1 * h * (half.sin() / half)
        };
        let mid = s.heading_rad + half;
        let st = &mut self.state;
        st.x_m += chord * mid.cos();
        st.y_m += chord * mid.sin();
        st.heading_rad += w1 * h;
        st.v_m_per_s = v1;
        st.omega_rad_per_s = w1;
        st.left = ws[0];
        st.right = ws[1];

        let f = contact.force;
        WalkerStepReport {
            t: st.t,
            substeps: 1,
            handles,
            left: wheels[0],
            right: wheels[1],
            net_force_n: push + f[0] + f[1] - p.linear_damping_n_s_per_m * v1,
            net_moment_n_m: twist + r * (f[1] - f[0]) - p.angular_damping_n_m_s_per_rad * w1,
        }
    }
}

/// Exact response of `M x' = F - D x` over `h` with `F` constant: `x(h) = e x(0) + c F`.
fn decay(damping: f64, inertia: f64, h: f64) -> (f64, f64) {
    let k = damping * h / inertia;
    if damping > 0.0 && k > 1e-12 {
        let one_minus_e = -(-k).exp_m1();
        (1.0 - one_minus_e, one_minus_e / damping)
    } else {
        // Series of (1 - e^-k) / k for tiny k.
        (1.0 - k, h / inertia * (1.0 - 0.5 * k))
    }
}

/// Implicit Coulomb friction at two wheels: end speeds `u = uf + W F`, `W = [[p, q], [q, p]]`
/// symmetric positive definite; each wheel either stuck (`u_i = 0`, `|F_i| <= lim_i`) or sliding
/// (`F_i = -lim_i sign(u_i)`). The unique solution of the box QP, by enumeration.
fn solve_contact(uf: [f64; 2], p: f64, q: f64, lim: [f64; 2]) -> Contact {
    let sign_of = |x: f64| if x < 0.0 { -1.0 } else { 1.0 };
    let s0 = [sign_of(uf[0]), sign_of(uf[1])];
    // Candidate k: 0-3 both sliding (the signs of the free speeds first, the usual case),
    // 4-7 one wheel stuck and the other sliding either way, 8 both stuck.
    let candidate = |k: usize| -> (f64, Contact) {
        match k {
            0..=3 => {
                let (a, b) = [(1.0, 1.0), (-1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)][k];
                let sg = [s0[0] * a, s0[1] * b];
                let f = [-sg[0] * lim[0], -sg[1] * lim[1]];
                // Parenthesised so that swapping the wheels swaps the results bit for bit.
                let u = [uf[0] + (p * f[0] + q * f[1]), uf[1] + (q * f[0] + p * f[1])];
                let viol = (-sg[0] * u[0]).max(0.0) + (-sg[1] * u[1]).max(0.0);
                let c = Contact {
                    force: f,
                    stuck: [false, false],
                };
                (viol, c)
            }
            4..=7 => {
                let stuck = (k - 4) / 2;
                let other = 1 - stuck;
                let sg = if k.is_multiple_of(2) { 1.0 } else { -1.0 };
                let fo = -sg * lim[other];
                let fs = -(uf[stuck] + q * fo) / p;
                let uo = uf[other] + (q * fs + p * fo);
                let viol = (fs.abs() - lim[stuck]).max(0.0) + (-sg * uo).max(0.0);
                let mut c = Contact {
                    force: [0.0; 2],
                    stuck: [false; 2],
                };
                c.force[stuck] = fs;
                c.force[other] = fo;
                c.stuck[stuck] = true;
                (viol, c)
            }
            _ => {
                let det = p * p - q * q;
                let f = [
                    -(p * uf[0] - q * uf[1]) / det,
                    -(p * uf[1] - q * uf[0]) / det,
                ];
                let viol = (f[0].abs() - lim[0]).max(0.0) + (f[1].abs() - lim[1]).max(0.0);
                let c = Contact {
                    force: f,
                    stuck: [true, true],
                };
                (viol, c)
            }
        }
    };
    let mut best = candidate(0);
    if best.0 == 0.0 {
        return best.1;
    }
    for k in 1..9 {
        let c = candidate(k);
        if c.0 == 0.0 {
            return c.1;
        }
        if c.0 < best.0 {
            best = c;
        }
    }
    best.1
}
