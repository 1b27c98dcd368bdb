//! The predictive braking law (`controller = "predictive"`): a dynamic window over brake pairs.
//!
//! The thesis's laws brake by the distance to the nearest obstacle straight ahead and turn toward
//! the side with more open space, whatever the user is doing and whatever the turn sweeps. This
//! law asks instead what the walker *will do* under each brake pair, and brakes only as much as it
//! takes to keep the walker's whole outline clear:
//!
//! 1. **The user's push.** The handle forces that hold the measured speed and yaw rate under the
//!    duties on the brakes now (eq. 5.11, with the walker's own D, D_phi and rolling resistance,
//!    [`DynamicsParams::steady_handle_forces`]). Their sum is taken every frame. Their difference
//!    (the user's turn) is read only while the brakes are symmetric and held while a brake turns the
//!    walker: under a braked turn the user's hands resist the yaw the brake makes, and that
//!    resistance would read as an intent to turn the other way ([`TurnIntent`]).
//! 2. **Prediction.** For each candidate pair of duties (every pair of `brake_levels`) the walker
//!    is stepped over `horizon_s` with that push held, by the simulator's own integrator
//!    ([`WalkerSim`], the same Coulomb contact, brake lag and damping), starting from the measured
//!    motion and the brakes' present torques. Holding the push is the dynamic window's "constant
//!    control over a short horizon" (Fox, Burgard and Thrun 1997); here the controls are brakes.
//!    A candidate that turns the walker is predicted a second time with the push's difference
//!    gone: a user who lets the brake turn them (a compliant one) stops pushing their own turn,
//!    and the law cannot tell which user it has, so the candidate must keep clear both ways.
//! 3. **Swept footprint.** Each predicted pose places the walker's outline, rear wheels included
//!    ([`Footprint`]), and its distance to every obstacle cell near the walker is measured: the map's
//!    occupied cells and those remembered from the last few seconds beside the walker, which the
//!    camera no longer sees ([`SideMemory`]). A candidate is clear when that distance never falls
//!    below the margin, or, already inside the margin (a narrow passage), never gets closer than
//!    now by more than half a cell (the map's resolution).
//! 4. **Least braking.** The brakes are released when the released candidate (the user's own path)
//!    is clear. Otherwise the clear candidate with the least total duty is taken (ties: the one
//!    nearest the present duties, so the side does not chatter). When none is clear, the one that
//!    meets something latest, then with the least braking: at worst this is both brakes on, Nav2's
//!    collision monitor's stop zone (footprint polygons with slow-down and stop zones), reached
//!    only when no turn clears.
//! 5. **Release rules.** No braking while the walker stands or backs away (below
//!    `[control] min_speed_m_per_s`): a brake can only resist, and a user backing off must not be
//!    held. A contact (the measured speed falls well below what last frame's prediction said,
//!    which no brake can do in one frame) releases both brakes for `contact_release_s`, so the
//!    user can back off and try again.

mod footprint;
mod memory;

pub use footprint::{Footprint, Rect};
pub use memory::SideMemory;

use super::actuator::{BrakeActuator, BrakeDuties};
use super::Motion;
use crate::config::{Calibration, PredictiveConfig};
use crate::dynamics::{AppliedHandleForces, DynamicsParams, FloorCondition, WalkerSim};
use crate::geometry::Pose2;
use crate::map::OccupancyGrid;
use crate::sensors::{BrakeCommand, Time};
use nalgebra::Vector2;

/// Duties differing by less than this count as symmetric (no brake turns the walker).
const SYMMETRIC_DUTY: f64 = 0.02;

/// A predicted walker this slow has stopped: its path ends there.
const STOPPED_M_PER_S: f64 = 0.02;

/// One predicted instant: the walker's pose relative to where it is now (`now_from_walker`)
/// and its forward speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PredictedState {
    pub t_s: f64,
    pub now_from_walker: Pose2,
    pub speed_m_per_s: f64,
}

/// How a candidate's swept footprint fared.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    pub duties: BrakeDuties,
    /// True when the footprint keeps the required clearance over the whole horizon.
    pub clear: bool,
    /// The least clearance met (up to the first contact, if any) among obstacles within the
    /// required clearance of the footprint, m; infinite with none that near.
    pub min_clearance_m: f64,
    /// When the footprint first touched something, s from now.
    pub first_contact_s: Option<f64>,
}

impl Outcome {
    /// The worse of two predictions of one candidate: clear only when both are, the least
    /// clearance, the earlier contact.
    fn or_worse(self, other: Outcome) -> Outcome {
        Outcome {
            duties: self.duties,
            clear: self.clear && other.clear,
            min_clearance_m: self.min_clearance_m.min(other.min_clearance_m),
            first_contact_s: match (self.first_contact_s, other.first_contact_s) {
                (Some(a), Some(b)) => Some(a.min(b)),
                (a, b) => a.or(b),
            },
        }
    }
}

/// Why the law chose what it chose.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reason {
    /// Standing or backing away: never braked.
    NotMovingForward,
    /// Within `contact_release_s` of a detected contact.
    AfterContact,
    /// The pose or the motion is not finite.
    Invalid,
    /// The user's own path (brakes released) keeps clear.
    UserPathClear,
    /// The least braking that keeps the footprint clear, or, where no candidate keeps the margin
    /// (a passage narrower than the walker and two margins), within half a cell of the clearance
    /// the best one keeps.
    Clearing,
    /// The user's own path touches nothing and keeps within half a cell of the best clearance
    /// any braking would: braking would not buy enough room to be worth it.
    NoBetter,
    /// Every candidate touches something: the one that touches latest.
    Unavoidable,
}

/// One frame's decision.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub duties: BrakeDuties,
    pub reason: Reason,
    /// The released candidate's outcome and the chosen one's (when predicted).
    pub user_path: Option<Outcome>,
    pub chosen: Option<Outcome>,
    /// Obstacle cells tested (map and memory).
    pub obstacles: usize,
    /// The clearance required of every candidate this frame, m.
    pub required_clearance_m: f64,
}

impl Plan {
    fn released(reason: Reason) -> Self {
        Plan {
            duties: BrakeDuties::RELEASED,
            reason,
            user_path: None,
            chosen: None,
            obstacles: 0,
            required_clearance_m: 0.0,
        }
    }
}

/// The user's turn from the handle forces, read only while no brake turns the walker.
///
/// Under a braked turn the measured yaw is the brake's turn less what the user's hands resist of
/// it; eq. 5.11 then reports the resistance as a push for the other side (the confound that keeps
/// `[control] intent_weight` at 0 by default). Reading the difference only under symmetric duties
/// and holding it otherwise keeps the intent the user showed before the brakes acted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TurnIntent {
    time_constant_s: f64,
    /// F_hR - F_hL, filtered (N).
    difference_n: Option<f64>,
    last_t: Option<Time>,
}

impl TurnIntent {
    pub fn new(time_constant_s: f64) -> Self {
        TurnIntent {
            time_constant_s,
            difference_n: None,
            last_t: None,
        }
    }

    /// Takes this frame's estimate `difference_n` (F_hR - F_hL) when `symmetric`, and returns
    /// the intent to predict with.
    pub fn update(&mut self, t: Time, difference_n: f64, symmetric: bool) -> f64 {
        let dt = self.last_t.map_or(0.0, |l| (t - l).max(0.0));
        self.last_t = Some(t);
        if symmetric && difference_n.is_finite() {
            self.difference_n = Some(match self.difference_n {
                None => difference_n,
                Some(d) => {
                    let a = 1.0 - (-dt / self.time_constant_s).exp();
                    d + a * (difference_n - d)
                }
            });
        }
        self.difference_n.unwrap_or(0.0)
    }

    pub fn reset(&mut self) {
        self.difference_n = None;
        self.last_t = None;
    }
}

/// The predictive law with its state between frames.
#[derive(Debug, Clone)]
pub struct Predictive {
    settings: PredictiveConfig,
    min_speed_m_per_s: f64,
    params: DynamicsParams,
    /// The walker's dynamics stepping at the prediction's time step, brakes released, at rest.
    template: WalkerSim,
    actuator: BrakeActuator,
    footprint: Footprint,
    /// Candidate duties, least total braking first.
    candidates: Vec<BrakeDuties>,
    memory: SideMemory,
    intent: TurnIntent,
    /// Released until then, after a contact.
    released_until: Option<Time>,
    /// Since that contact the walker has stood or backed away.
    backed_off: bool,
    /// Last frame's time and the chosen candidate's prediction, for contact detection.
    last: Option<(Time, Vec<PredictedState>)>,
    /// Scratch: obstacle points in the walker frame, and predictions.
    obstacles: Vec<Vector2<f64>>,
    path: Vec<PredictedState>,
    best_path: Vec<PredictedState>,
    let_go_path: Vec<PredictedState>,
    paths: Vec<Vec<PredictedState>>,
}

impl Predictive {
    /// The law of `settings` for the walker and brakes of `calibration`, braking only above
    /// `min_speed_m_per_s`. `None` when the calibration's dynamics are invalid.
    pub fn new(
        settings: &PredictiveConfig,
        min_speed_m_per_s: f64,
        calibration: &Calibration,
    ) -> Option<Self> {
        let mut params = DynamicsParams::from_calibration(&calibration.walker);
        params.max_step_s = settings.time_step_s;
        let template =
            WalkerSim::with_params(params.clone(), &calibration.brakes, FloorCondition::clean())
                .ok()?;
        let actuator = BrakeActuator::new(
            calibration.walker.rear_wheel_radius_m(),
            calibration.brakes.clone(),
        );
        Some(Predictive {
            settings: settings.clone(),
            min_speed_m_per_s,
            params,
            template,
            actuator,
            footprint: Footprint::from_walker(&calibration.walker),
            candidates: candidates(&settings.brake_levels),
            memory: SideMemory::new(),
            intent: TurnIntent::new(settings.intent_time_constant_s),
            released_until: None,
            backed_off: false,
            last: None,
            obstacles: Vec::new(),
            path: Vec::new(),
            best_path: Vec::new(),
            let_go_path: Vec::new(),
            paths: Vec::new(),
        })
    }

    /// Replaces the footprint (experiments: what the rear wheels add).
    pub fn set_footprint(&mut self, footprint: Footprint) {
        self.footprint = footprint;
    }

    pub fn footprint(&self) -> &Footprint {
        &self.footprint
    }

    pub fn settings(&self) -> &PredictiveConfig {
        &self.settings
    }

    /// The candidates in the order they are tried (least total duty first).
    pub fn candidates(&self) -> &[BrakeDuties] {
        &self.candidates
    }

    pub fn memory(&self) -> &SideMemory {
        &self.memory
    }

    /// Forgets the last prediction (the brakes were released from outside: a fault).
    pub fn forget_prediction(&mut self) {
        self.last = None;
    }

    /// The handle forces (eq. 5.11, this walker's physics) that explain `motion` under
    /// `applied`.
    pub fn handle_forces(&self, motion: &Motion, applied: &BrakeDuties) -> AppliedHandleForces {
        let f = self.actuator.forces(applied);
        self.params.steady_handle_forces(
            motion.speed_m_per_s,
            motion.yaw_rate_rad_per_s,
            f.left_n,
            f.right_n,
        )
    }

    /// The walker's motion over the horizon from `motion` under `hands` held and `duties`, the
    /// brakes starting at the `applied` duties' torques, into `out` (one state per time step,
    /// the first at one step from now).
    pub fn predict(
        &self,
        motion: &Motion,
        hands: AppliedHandleForces,
        applied: &BrakeDuties,
        duties: &BrakeDuties,
        out: &mut Vec<PredictedState>,
    ) {
        self.predict_over(motion, hands, applied, duties, 0.0, out);
    }

    /// [`Predictive::predict`], continued past the horizon until the walker has covered
    /// `distance_m` or stopped (at most three horizons): a braked candidate is tested over the
    /// floor the user's own path covers, so slowing down counts only where it stops the walker
    /// short of something, not because it puts the meeting beyond the horizon.
    pub fn predict_over(
        &self,
        motion: &Motion,
        hands: AppliedHandleForces,
        applied: &BrakeDuties,
        duties: &BrakeDuties,
        distance_m: f64,
        out: &mut Vec<PredictedState>,
    ) {
        out.clear();
        let mut sim = self.template.clone();
        sim.settle_brakes(&BrakeCommand {
            t: 0.0,
            left: applied.left,
            right: applied.right,
        });
        sim.set_velocity(motion.speed_m_per_s, motion.yaw_rate_rad_per_s);
        let cmd = BrakeCommand {
            t: 0.0,
            left: duties.left,
            right: duties.right,
        };
        let dt = self.settings.time_step_s;
        let n = (self.settings.horizon_s / dt).round().max(1.0) as usize;
        let mut covered = 0.0;
        for k in 1..=3 * n {
            if k > n && (covered >= distance_m || sim.state().v_m_per_s <= STOPPED_M_PER_S) {
                break;
            }
            if sim.step(dt, hands, &cmd).is_err() {
                break;
            }
            let s = sim.state();
            covered += s.v_m_per_s.abs() * dt;
            out.push(PredictedState {
                t_s: k as f64 * dt,
                now_from_walker: Pose2::new(s.x_m, s.y_m, s.heading_rad),
                speed_m_per_s: s.v_m_per_s,
            });
        }
    }

    /// How the footprint along `path` fares against `obstacles` (walker frame now): its least
    /// clearance over the horizon (obstacles farther than `required_m` from it are not measured),
    /// clear when that stays at or above `required_m`, and when it first touches something.
    pub fn evaluate(
        &self,
        duties: &BrakeDuties,
        path: &[PredictedState],
        obstacles: &[Vector2<f64>],
        required_m: f64,
    ) -> Outcome {
        let fp = &self.footprint;
        // A point farther than this from the footprint's circle is farther than `required_m`
        // from the footprint: it cannot make a candidate fail (the clearance reported is then
        // the least among the nearer points, infinite if there are none).
        let far = fp.radius() + required_m.max(0.0);
        let far2 = far * far;
        let mut min = f64::INFINITY;
        for s in path {
            let walker_from_now = s.now_from_walker.inverse();
            let centre = s.now_from_walker.transform_point(fp.centre());
            let mut step_min = f64::INFINITY;
            for &p in obstacles {
                if (p - centre).norm_squared() > far2 {
                    continue;
                }
                if let Some(c) = fp.clearance_within(walker_from_now.transform_point(p), required_m)
                {
                    step_min = step_min.min(c);
                }
            }
            min = min.min(step_min);
            if step_min <= 0.0 {
                return Outcome {
                    duties: *duties,
                    clear: false,
                    min_clearance_m: min,
                    first_contact_s: Some(s.t_s),
                };
            }
        }
        Outcome {
            duties: *duties,
            clear: min >= required_m,
            min_clearance_m: min,
            first_contact_s: None,
        }
    }

    /// The obstacle points this frame tests, in the walker frame at `pose`: the map's occupied
    /// cells near the walker and the remembered ones, after refreshing the memory at `t`.
    fn gather_obstacles(&mut self, grid: &OccupancyGrid, pose: &Pose2, t: Time) {
        let reach = self.settings.reach_m();
        self.memory
            .refresh(grid, pose, reach, t, self.settings.side_memory_s);
        self.obstacles.clear();
        let walker_from_world = pose.inverse();
        self.obstacles.extend(
            self.memory
                .points()
                .map(|p| walker_from_world.transform_point(p)),
        );
    }

    /// True when the measured speed is far below what last frame's prediction gave for now: the
    /// walker was stopped by something (a brake cannot do that within one frame).
    fn contact(&self, t: Time, motion: &Motion) -> bool {
        let Some((t0, path)) = &self.last else {
            return false;
        };
        let dt = t - t0;
        if dt.is_nan() || dt <= 0.0 {
            return false;
        }
        // The predicted speed at t, interpolated (before the first step: the first step's).
        let step = self.settings.time_step_s;
        let k = dt / step;
        let Some(v) = (if k <= 1.0 {
            path.first().map(|s| s.speed_m_per_s)
        } else {
            let i = (k.floor() as usize).min(path.len());
            if i >= path.len() {
                None
            } else {
                let a = &path[i - 1];
                let b = &path[i];
                let f = (dt - a.t_s) / step;
                Some(a.speed_m_per_s + f * (b.speed_m_per_s - a.speed_m_per_s))
            }
        }) else {
            return false;
        };
        v > self.min_speed_m_per_s
            && v - motion.speed_m_per_s > self.settings.contact_speed_drop_m_per_s
    }

    /// This frame's duties for the walker at `pose` (world) moving by `motion`, with `applied`
    /// on the brakes, at time `t`.
    pub fn plan(
        &mut self,
        grid: &OccupancyGrid,
        pose: &Pose2,
        motion: &Motion,
        applied: &BrakeDuties,
        t: Time,
    ) -> Plan {
        // The memory keeps up whatever the brakes do.
        if pose.is_finite() && t.is_finite() {
            self.gather_obstacles(grid, pose, t);
        }
        let measured = self.handle_forces(motion, applied);
        let symmetric = (applied.left - applied.right).abs() < SYMMETRIC_DUTY;
        let intent = self
            .intent
            .update(t, measured.right_n - measured.left_n, symmetric);
        if !(pose.is_finite()
            && t.is_finite()
            && motion.speed_m_per_s.is_finite()
            && motion.yaw_rate_rad_per_s.is_finite())
        {
            self.last = None;
            return Plan::released(Reason::Invalid);
        }
        if self.contact(t, motion) {
            self.released_until = Some(t + self.settings.contact_release_s);
            self.backed_off = false;
        }
        if self.released_until.is_some_and(|u| t < u) {
            if motion.speed_m_per_s <= self.min_speed_m_per_s {
                self.backed_off = true;
            } else if self.backed_off {
                // Backed off and pushing on again: the release has served; a bump repeated
                // from here would be one the law could have prevented.
                self.released_until = None;
            }
            if self.released_until.is_some() {
                self.last = None;
                return Plan::released(Reason::AfterContact);
            }
        }
        if motion.speed_m_per_s <= self.min_speed_m_per_s {
            self.last = None;
            return Plan::released(Reason::NotMovingForward);
        }
        let sum = measured.left_n + measured.right_n;
        let hands = AppliedHandleForces::new(0.5 * (sum - intent), 0.5 * (sum + intent));
        let let_go = AppliedHandleForces::new(0.5 * sum, 0.5 * sum);
        let mut let_go_path = std::mem::take(&mut self.let_go_path);
        let obstacles = std::mem::take(&mut self.obstacles);
        let margin = self.settings.footprint_margin_m;
        // What the map can tell apart: clearances closer than this are one.
        let tolerance = 0.5 * grid.cell_m();
        let mut path = std::mem::take(&mut self.path);
        let mut best_path = std::mem::take(&mut self.best_path);
        self.predict(motion, hands, applied, &BrakeDuties::RELEASED, &mut path);
        let user = self.evaluate(&BrakeDuties::RELEASED, &path, &obstacles, margin);
        let dt = self.settings.time_step_s;
        let user_distance: f64 = path.iter().map(|s| s.speed_m_per_s.abs() * dt).sum();
        let mut plan = Plan {
            duties: BrakeDuties::RELEASED,
            reason: Reason::UserPathClear,
            user_path: Some(user),
            chosen: Some(user),
            obstacles: obstacles.len(),
            required_clearance_m: margin,
        };
        if user.clear {
            std::mem::swap(&mut path, &mut best_path);
        } else {
            // Candidates by total duty, least first, until one keeps the margin (none with less
            // braking can then be chosen over it); each with its predicted path.
            let mut tried: Vec<Outcome> = vec![user];
            let mut paths = std::mem::take(&mut self.paths);
            paths.resize_with(1, Vec::new);
            paths[0].clone_from(&path);
            let mut i = 0;
            while i < self.candidates.len() {
                let total = self.candidates[i].left + self.candidates[i].right;
                let mut j = i;
                while j < self.candidates.len()
                    && (self.candidates[j].left + self.candidates[j].right - total).abs() < 1e-9
                {
                    j += 1;
                }
                let mut any_clear = false;
                for c in i..j {
                    let duties = self.candidates[c];
                    if duties == BrakeDuties::RELEASED {
                        continue;
                    }
                    self.predict_over(motion, hands, applied, &duties, user_distance, &mut path);
                    let mut o = self.evaluate(&duties, &path, &obstacles, margin);
                    if o.first_contact_s.is_none()
                        && (duties.left - duties.right).abs() >= SYMMETRIC_DUTY
                    {
                        // A user who lets the brake turn them stops pushing their own turn: the
                        // candidate must keep clear that way too.
                        self.predict_over(
                            motion,
                            let_go,
                            applied,
                            &duties,
                            user_distance,
                            &mut let_go_path,
                        );
                        o = o.or_worse(self.evaluate(&duties, &let_go_path, &obstacles, margin));
                    }
                    any_clear |= o.clear;
                    if paths.len() <= tried.len() {
                        paths.push(Vec::new());
                    }
                    paths[tried.len()].clone_from(&path);
                    tried.push(o);
                }
                if any_clear {
                    break;
                }
                i = j;
            }
            let (chosen, reason) = choose(&tried, applied, margin, tolerance);
            best_path.clone_from(&paths[chosen]);
            self.paths = paths;
            let o = tried[chosen];
            plan.duties = o.duties;
            plan.reason = reason;
            plan.chosen = Some(o);
        }
        self.obstacles = obstacles;
        self.path = path;
        self.let_go_path = let_go_path;
        self.last = Some((t, best_path.clone()));
        self.best_path = best_path;
        plan
    }
}

/// Which of `tried` (the user's own path first, then candidates by total duty, least first) to
/// take. Among those touching nothing, the least braking whose clearance, counted up to `margin`,
/// is within `tolerance` of the best: braking only for room the map can tell apart. The user's
/// own path wins that tie (`NoBetter`). When everything touches something, the one touching
/// latest, then the least braking.
fn choose(
    tried: &[Outcome],
    applied: &BrakeDuties,
    margin: f64,
    tolerance: f64,
) -> (usize, Reason) {
    let room = |o: &Outcome| o.min_clearance_m.min(margin);
    let best_room = tried
        .iter()
        .filter(|o| o.first_contact_s.is_none())
        .map(room)
        .fold(f64::NEG_INFINITY, f64::max);
    if best_room.is_finite() {
        let enough = |o: &Outcome| o.first_contact_s.is_none() && room(o) >= best_room - tolerance;
        if enough(&tried[0]) {
            return (0, Reason::NoBetter);
        }
        let total = |o: &Outcome| o.duties.left + o.duties.right;
        let mut pick: Option<usize> = None;
        for (k, o) in tried.iter().enumerate().skip(1) {
            if !enough(o) {
                continue;
            }
            let better = pick.is_none_or(|p| {
                let b = &tried[p];
                total(o) < total(b) - 1e-9
                    || ((total(o) - total(b)).abs() < 1e-9
                        && distance(&o.duties, applied) < distance(&b.duties, applied))
            });
            if better {
                pick = Some(k);
            }
        }
        if let Some(k) = pick {
            return (k, Reason::Clearing);
        }
    }
    let at = |o: &Outcome| o.first_contact_s.unwrap_or(f64::INFINITY);
    let mut pick = 0;
    for (k, o) in tried.iter().enumerate().skip(1) {
        if at(o) > at(&tried[pick]) + 1e-9 {
            pick = k;
        }
    }
    (pick, Reason::Unavoidable)
}

fn distance(a: &BrakeDuties, b: &BrakeDuties) -> f64 {
    (a.left - b.left).abs() + (a.right - b.right).abs()
}

/// Every pair of `levels` (and both released), least total duty first, then the more even
/// pair (a slowdown before a pivot), then left before right.
fn candidates(levels: &[f64]) -> Vec<BrakeDuties> {
    let mut levels: Vec<f64> = levels
        .iter()
        .copied()
        .filter(|l| l.is_finite())
        .map(|l| l.clamp(0.0, 1.0))
        .collect();
    levels.push(0.0);
    levels.sort_by(f64::total_cmp);
    levels.dedup();
    let mut out = Vec::with_capacity(levels.len() * levels.len());
    for &l in &levels {
        for &r in &levels {
            out.push(BrakeDuties { left: l, right: r });
        }
    }
    out.sort_by(|a, b| {
        (a.left + a.right)
            .total_cmp(&(b.left + b.right))
            .then(
                (a.left - a.right)
                    .abs()
                    .total_cmp(&(b.left - b.right).abs()),
            )
            .then(b.left.total_cmp(&a.left))
    });
    out
}

#[cfg(test)]
mod tests;
