//! Calibration measurements simulated through the walker simulator, for the fits in
//! [`crate::calibrate`] to recover known parameters: coast-downs (damping) and driven runs (steady
//! state). The fits themselves know nothing of the simulator.

use crate::calibrate::damping::{CoastMotion, DampingError};
use crate::calibrate::steady_state::SteadyError;
use crate::config::{BrakeCalibration, EncoderCalibration, WalkerCalibration};
use crate::sensors::{BrakeCommand, EncoderReading};
use crate::sim::{AppliedHandleForces, EncoderSim, FloorCondition, WalkerSim};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// A floor without creep (clean floor's friction, practically rigid tyres): isolates the
/// fitting from the small bias wheel creep adds to what the encoders see.
pub const IDEAL_FLOOR: FloorCondition = FloorCondition {
    mu_static: 0.6,
    mu_kinetic: 0.5,
    creep_stiffness: 1e9,
};

/// The simulated floor by name: `ideal` (no creep), `clean`, `dusty`.
pub fn floor_by_name(name: &str) -> Option<FloorCondition> {
    match name {
        "ideal" => Some(IDEAL_FLOOR),
        "clean" => Some(FloorCondition::CLEAN),
        "dusty" => Some(FloorCondition::DUSTY),
        _ => None,
    }
}

/// One simulated trial: push (or twist) the handles until the walker reaches about `speed`, then
/// let go and wait until it has stopped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimTrial {
    pub motion: CoastMotion,
    /// Target speed at release (m/s for a push, rad/s for a spin), signed.
    pub speed: f64,
}

/// Simulated coast-downs through the real simulator: the walker ([`WalkerSim`], brakes at 0
/// duty so only their drag acts, the floor's traction and creep) and the encoders
/// ([`EncoderSim`], quantised). Seeded: the push durations and the exact release speeds vary.
/// Returns the encoder readings and the (all-zero) brake commands.
pub fn simulate_coast_downs(
    walker: &WalkerCalibration,
    brakes: &BrakeCalibration,
    encoders: &EncoderCalibration,
    floor: FloorCondition,
    trials: &[SimTrial],
    seed: u64,
) -> Result<(Vec<EncoderReading>, Vec<BrakeCommand>), DampingError> {
    let serr = |e: String| DampingError::Simulation(e);
    let mut sim = WalkerSim::new(walker, brakes, floor).map_err(|e| serr(e.to_string()))?;
    let mut enc = EncoderSim::new(encoders).map_err(|e| serr(e.to_string()))?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let dt = 0.005;
    let mut readings = Vec::new();
    let mut commands = Vec::new();
    let cmd = BrakeCommand::released(0.0);
    let p = sim.params().clone();
    let mut t = 0.0;
    let mut record = |sim: &mut WalkerSim,
                      f: AppliedHandleForces,
                      dur: f64,
                      t: &mut f64,
                      readings: &mut Vec<EncoderReading>,
                      commands: &mut Vec<BrakeCommand>|
     -> Result<(), DampingError> {
        let steps = (dur / dt).round().max(1.0) as usize;
        for _ in 0..steps {
            sim.step(dt, f, &cmd).map_err(|e| serr(e.to_string()))?;
            *t += dt;
            let s = sim.state();
            enc.update(s.t, s.left.angle_rad, s.right.angle_rad, readings)
                .map_err(|e| serr(e.to_string()))?;
            // A brake command every 0.1 s, as the board would log it.
            let tb = (*t * 10.0).round() / 10.0;
            if (tb - *t).abs() < 0.5 * dt && commands.last().is_none_or(|c| c.t < tb - 1e-9) {
                commands.push(BrakeCommand::released(tb));
            }
        }
        Ok(())
    };
    // At rest first.
    record(
        &mut sim,
        AppliedHandleForces::default(),
        1.0,
        &mut t,
        &mut readings,
        &mut commands,
    )?;
    for tr in trials {
        let push_s = rng.random_range(0.6..1.0);
        let target = tr.speed * rng.random_range(0.9..1.1);
        // Force that reaches the target speed in push_s with friction and damping accounted for
        // (constant force on a first-order system from rest).
        let (m, d, fc) = match tr.motion {
            CoastMotion::Translation => (
                p.mass_kg,
                p.linear_damping_n_s_per_m,
                p.rolling_friction_n + 2.0 * brakes.drag_torque_n_m() / p.wheel_radius_m,
            ),
            CoastMotion::Rotation => (
                p.inertia_kg_m2,
                p.angular_damping_n_m_s_per_rad,
                p.brake_lever_m
                    * (p.rolling_friction_n + 2.0 * brakes.drag_torque_n_m() / p.wheel_radius_m),
            ),
        };
        let gain = if d > 0.0 {
            (1.0 - (-d * push_s / m).exp()) / d
        } else {
            push_s / m
        };
        let drive = target.abs() / gain + fc;
        let f = match tr.motion {
            CoastMotion::Translation => AppliedHandleForces::both(0.5 * drive * target.signum()),
            CoastMotion::Rotation => {
                // Opposite pushes: moment r_b alpha (F_R - F_L) = drive.
                let each = drive / (2.0 * p.brake_lever_m * p.alpha.max(1e-6));
                AppliedHandleForces::new(-each * target.signum(), each * target.signum())
            }
        };
        record(&mut sim, f, push_s, &mut t, &mut readings, &mut commands)?;
        // Coast until stopped, then rest.
        let mut waited = 0.0;
        while waited < 30.0 {
            record(
                &mut sim,
                AppliedHandleForces::default(),
                0.1,
                &mut t,
                &mut readings,
                &mut commands,
            )?;
            waited += 0.1;
            let s = sim.state();
            if s.v_m_per_s == 0.0 && s.omega_rad_per_s == 0.0 {
                break;
            }
        }
        record(
            &mut sim,
            AppliedHandleForces::default(),
            1.5,
            &mut t,
            &mut readings,
            &mut commands,
        )?;
    }
    Ok((readings, commands))
}

/// A simulated driven run: constant handle forces (with a seeded 2% ripple every 0.1 s, as a
/// motor would give) and brake duties held for `duration_s`, through [`WalkerSim`] and
/// [`EncoderSim`]. Returns the encoder readings and brake commands.
#[allow(clippy::too_many_arguments)]
pub fn simulate_driven_run(
    walker: &WalkerCalibration,
    brakes: &BrakeCalibration,
    encoders: &EncoderCalibration,
    floor: FloorCondition,
    handles: AppliedHandleForces,
    left_duty: f64,
    right_duty: f64,
    duration_s: f64,
    seed: u64,
) -> Result<(Vec<EncoderReading>, Vec<BrakeCommand>), SteadyError> {
    let serr = |e: String| SteadyError::Simulation(e);
    let mut sim = WalkerSim::new(walker, brakes, floor).map_err(|e| serr(e.to_string()))?;
    let mut enc = EncoderSim::new(encoders).map_err(|e| serr(e.to_string()))?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let ripple = Normal::new(0.0, 0.02).expect("valid");
    let mut readings = Vec::new();
    let mut commands = Vec::new();
    let dt = 0.005;
    let mut t = 0.0;
    // Half a second at rest, brakes set, then the drive on.
    let steps = ((duration_s + 0.5) / dt).round() as usize;
    let mut factor = 1.0;
    for k in 0..steps {
        let cmd = BrakeCommand {
            t,
            left: left_duty,
            right: right_duty,
        };
        if k % 20 == 0 {
            factor = 1.0 + ripple.sample(&mut rng);
            commands.push(cmd);
        }
        let f = if t < 0.5 {
            AppliedHandleForces::default()
        } else {
            AppliedHandleForces::new(handles.left_n * factor, handles.right_n * factor)
        };
        sim.step(dt, f, &cmd).map_err(|e| serr(e.to_string()))?;
        t += dt;
        let s = sim.state();
        enc.update(s.t, s.left.angle_rad, s.right.angle_rad, &mut readings)
            .map_err(|e| serr(e.to_string()))?;
    }
    Ok((readings, commands))
}
