//! A simulated walker user: pushes both handles to follow a route at a preferred speed, sees
//! obstacles as well as their vision allows (how far, how late, how noisily), and yields to the
//! brakes the way a walker user does (a braked side turns them; they follow it rather than fight it).
//!
//! The user's only outputs are the two handle forces, like a person's.

use crate::config::{Validate, Validator};
use crate::geometry::{angle_diff, Pose2};
use nalgebra::Vector2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::f64::consts::PI;

/// The parameters of a user, as in a `--user FILE.toml` (every key required, see the built-in profiles).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UserProfile {
    pub name: String,
    /// Walking speed the user aims for on open ground.
    pub preferred_speed_m_per_s: f64,
    /// Relative spread of the preferred speed and the gains between simulated individuals.
    pub variation: f64,
    /// How far the user sees obstacles (0 = blind).
    pub vision_range_m: f64,
    /// How late an obstacle is acted on after it comes into view.
    pub reaction_delay_s: f64,
    /// Standard deviation of the perceived distance, relative to the distance.
    pub perception_noise: f64,
    /// Field of view of the user's obstacle vision, full angle.
    pub vision_fov_deg: f64,
    /// How strongly the user steers away from seen obstacles (rad of heading per unit of threat).
    pub avoidance_gain: f64,
    /// How readily the user follows the brakes' turn instead of steering back (0 = fights, 1 = follows).
    pub brake_compliance: f64,
    /// Force gain of the speed control, N per m/s of speed error.
    pub push_gain_n_per_m_per_s: f64,
    /// Largest forward push on both handles together.
    pub max_push_n: f64,
    /// Steering: handle force difference per radian of heading error, and per rad/s of yaw rate.
    pub steer_gain_n_per_rad: f64,
    pub steer_damping_n_s_per_rad: f64,
    /// How far ahead along the route the user aims.
    pub lookahead_m: f64,
    /// How far, sideways, the route the user remembers strays from the real one (amplitude of a
    /// smooth random offset along the path). Sight corrects it; without sight it stays.
    pub route_memory_error_m: f64,
    /// Half the width of the corridor ahead the user checks for things in the way. The default,
    /// 0.15 m, is well inside the walker's front (0.69 m): keeping clear of what is beside the path
    /// is left to route following. The goggles population guards the frame's width, 0.3 m; no one
    /// guards the rear wheels, which stick out 6.5 cm beyond it, behind the user's hands.
    #[serde(
        default = "default_guard_half_width_m",
        skip_serializing_if = "is_default_guard_half_width_m"
    )]
    pub guard_half_width_m: f64,
    /// The shorter wavelength of the remembered route's sideways error (the longer is 4 m). The
    /// default, 1.7 m, swings the heading by about 10 degrees at 0.12 m of error; a person who
    /// misremembers where a passage is drifts more slowly.
    #[serde(
        default = "default_route_memory_wavelength_m",
        skip_serializing_if = "is_default_route_memory_wavelength_m"
    )]
    pub route_memory_wavelength_m: f64,
}

fn default_route_memory_wavelength_m() -> f64 {
    1.7
}

fn default_guard_half_width_m() -> f64 {
    0.15
}

// Keys at their defaults are not written, so recordings of the profiles made before the keys
// existed read and reproduce byte for byte.
fn is_default_guard_half_width_m(v: &f64) -> bool {
    *v == default_guard_half_width_m()
}

fn is_default_route_memory_wavelength_m(v: &f64) -> bool {
    *v == default_route_memory_wavelength_m()
}

impl UserProfile {
    /// Fully sighted: sees 4 m ahead, reacts in 0.3 s.
    pub fn sighted() -> Self {
        UserProfile {
            name: "sighted".into(),
            preferred_speed_m_per_s: 1.0,
            variation: 0.1,
            vision_range_m: 4.0,
            reaction_delay_s: 0.3,
            perception_noise: 0.03,
            vision_fov_deg: 120.0,
            avoidance_gain: 0.3,
            brake_compliance: 0.8,
            push_gain_n_per_m_per_s: 60.0,
            max_push_n: 60.0,
            steer_gain_n_per_rad: 80.0,
            steer_damping_n_s_per_rad: 30.0,
            lookahead_m: 0.7,
            route_memory_error_m: 0.0,
            guard_half_width_m: default_guard_half_width_m(),
            route_memory_wavelength_m: default_route_memory_wavelength_m(),
        }
    }

    /// The thesis's vision-impairing goggles: blurred, narrow and short sight, late reactions.
    pub fn impaired() -> Self {
        UserProfile {
            name: "impaired".into(),
            vision_range_m: 0.9,
            reaction_delay_s: 0.8,
            perception_noise: 0.25,
            vision_fov_deg: 60.0,
            route_memory_error_m: 0.12,
            ..Self::sighted()
        }
    }

    /// No useful vision at all: follows the route from memory.
    pub fn blind() -> Self {
        UserProfile {
            name: "blind".into(),
            preferred_speed_m_per_s: 0.9,
            vision_range_m: 0.0,
            reaction_delay_s: 1.0,
            perception_noise: 0.0,
            vision_fov_deg: 0.0,
            avoidance_gain: 0.0,
            route_memory_error_m: 0.2,
            ..Self::sighted()
        }
    }

    /// The thesis's experimenter in the corner tests (ch. 6.3): pushes steadily at about
    /// 1 m/s (it kept 0.9-1.2 m/s), does not look out for the wall, and lets the brakes steer.
    pub fn tester() -> Self {
        UserProfile {
            name: "tester".into(),
            preferred_speed_m_per_s: 1.05,
            variation: 0.05,
            vision_range_m: 0.0,
            reaction_delay_s: 0.5,
            perception_noise: 0.0,
            vision_fov_deg: 0.0,
            avoidance_gain: 0.0,
            brake_compliance: 1.0,
            route_memory_error_m: 0.0,
            ..Self::sighted()
        }
    }

    /// A built-in profile by name, or `None`.
    pub fn builtin(name: &str) -> Option<Self> {
        match name {
            "tester" => Some(Self::tester()),
            "sighted" => Some(Self::sighted()),
            "impaired" => Some(Self::impaired()),
            "blind" => Some(Self::blind()),
            _ => None,
        }
    }

    /// This profile as one individual: speed and gains drawn around the profile's values.
    pub fn individual(&self, rng: &mut ChaCha8Rng) -> Self {
        let mut p = self.clone();
        let spread = self.variation.clamp(0.0, 0.5);
        let mut vary = |x: f64| x * (1.0 + spread * rng.random_range(-1.0..1.0));
        p.preferred_speed_m_per_s = vary(p.preferred_speed_m_per_s);
        p.push_gain_n_per_m_per_s = vary(p.push_gain_n_per_m_per_s);
        p.steer_gain_n_per_rad = vary(p.steer_gain_n_per_rad);
        p.vision_range_m = vary(p.vision_range_m);
        p.reaction_delay_s = vary(p.reaction_delay_s);
        p
    }
}

impl Validate for UserProfile {
    fn validate(&self, v: &mut Validator) {
        v.within(
            "preferred_speed_m_per_s",
            self.preferred_speed_m_per_s,
            0.1,
            2.5,
        );
        v.within("variation", self.variation, 0.0, 0.5);
        v.within("vision_range_m", self.vision_range_m, 0.0, 20.0);
        v.within("reaction_delay_s", self.reaction_delay_s, 0.0, 5.0);
        v.within("perception_noise", self.perception_noise, 0.0, 2.0);
        v.within("vision_fov_deg", self.vision_fov_deg, 0.0, 360.0);
        v.within("avoidance_gain", self.avoidance_gain, 0.0, 10.0);
        v.within("brake_compliance", self.brake_compliance, 0.0, 1.0);
        v.positive("push_gain_n_per_m_per_s", self.push_gain_n_per_m_per_s);
        v.positive("max_push_n", self.max_push_n);
        v.non_negative("steer_gain_n_per_rad", self.steer_gain_n_per_rad);
        v.non_negative("steer_damping_n_s_per_rad", self.steer_damping_n_s_per_rad);
        v.within("lookahead_m", self.lookahead_m, 0.1, 5.0);
        v.within("route_memory_error_m", self.route_memory_error_m, 0.0, 1.0);
        v.within("guard_half_width_m", self.guard_half_width_m, 0.0, 1.0);
        v.within(
            "route_memory_wavelength_m",
            self.route_memory_wavelength_m,
            0.5,
            50.0,
        );
    }
}

/// What the user can know of the room: the free distance along a horizontal line from a point
/// (any obstacle at a height that matters to a walker), `None` if nothing within `max`.
pub trait ObstacleSense {
    fn free_distance(&self, origin: Vector2<f64>, direction: Vector2<f64>, max: f64)
        -> Option<f64>;
}

/// The handle forces a user applies, N, positive pushing forward.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct UserPush {
    pub left_n: f64,
    pub right_n: f64,
}

/// What the user feels of the walker at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UserFeel {
    pub t: f64,
    /// Where the walker is (the user walks with it, so they know it well enough).
    pub pose: Pose2,
    pub speed: f64,
    pub yaw_rate: f64,
    /// Brake duty felt on each handle.
    pub brake_left: f64,
    pub brake_right: f64,
    /// The walker is touching something.
    pub in_contact: bool,
    /// Where the walker last touched something, walker frame (x forward from the rear axle, y
    /// left): a person feels which side they bumped.
    pub contact_at: Option<Vector2<f64>>,
}

/// Where the user is in their walk.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UserPhase {
    Walking,
    /// Backing off after bumping into something, turning away from it.
    BackingOff,
    /// Turning, nearly on the spot, back toward the route before walking on.
    Reorienting,
    /// The last waypoint is reached.
    Arrived,
}

/// A simulated user following a route.
#[derive(Debug, Clone)]
pub struct SimUser {
    profile: UserProfile,
    route: Vec<Vector2<f64>>,
    /// Index of the route segment being walked (from waypoint k to k + 1).
    segment: usize,
    phase: UserPhase,
    back_off_until: f64,
    back_off_turn: f64,
    /// Which of the back-off's ways out (`WAYS_OUT`) is being tried, and since when: one that
    /// leaves the walker stuck in the contact for `PINNED_S` gives way to the next.
    way_out: usize,
    way_out_started: f64,
    reorient_until: f64,
    /// Room given to what was bumped: the aim is moved this far to the side away from it (m, left
    /// positive), less and less over `GIVE_ROOM_FOR_M` of walking.
    room: f64,
    room_left_m: f64,
    last_pos: Option<Vector2<f64>>,
    /// Perceived avoidance headings, delayed by the reaction time.
    seen: VecDeque<(f64, f64)>,
    rng: ChaCha8Rng,
    noise: Normal<f64>,
    last_look: f64,
    /// The user's learned push for holding their speed (integral of the speed error), N.
    learned_push: f64,
    last_t: f64,
    /// The avoidance heading offset acted on, smoothed.
    avoid: f64,
}

/// Distance of the user's eyes' reference point ahead of the rear axle (between the handles' front).
const EYES_AHEAD_M: f64 = 0.6;
/// Within this distance of the last waypoint the user has arrived.
const ARRIVAL_M: f64 = 0.3;
/// Turns of the route within this distance ahead make the user slow down.
const SLOW_FOR_TURNS_WITHIN_M: f64 = 1.2;
/// Time constant of turning away from something seen.
const AVOID_SMOOTHING_S: f64 = 0.3;
/// Time between two looks at the room.
const LOOK_PERIOD_S: f64 = 0.05;
/// Candidate directions per look, spread over +-`MAX_OFFSET_RAD` about the route's direction.
const CANDIDATES: usize = 13;
const MAX_OFFSET_RAD: f64 = 1.0;
/// How far ahead a direction must look clear.
const NEEDED_CLEARANCE_M: f64 = 0.8;
/// After a bump: how long the user pulls the walker back (about 0.15-0.25 m at their push), the
/// longest they then turn toward the route before walking on, how far they then keep to the side
/// away from what they bumped, and by how much more with every bump on that side (at most
/// `GIVE_ROOM_MAX_M`): a person who bumped a thing knows it is there.
const BACK_OFF_S: f64 = 0.8;
/// Backing off that has not moved the walker this long, in contact, means it is pinned.
const PINNED_S: f64 = 0.3;
const REORIENT_MAX_S: f64 = 2.0;
const REORIENTED_RAD: f64 = 0.15;
const GIVE_ROOM_FOR_M: f64 = 2.0;
const GIVE_ROOM_M: f64 = 0.08;
const GIVE_ROOM_MAX_M: f64 = 0.3;
/// A touch this far off the centre line is on a side; nearer, it is ahead.
const SIDE_TOUCH_M: f64 = 0.1;
/// Ways out of a contact, tried in turn while each leaves the walker stuck in it: (push, forward
/// positive; turn, away from the touch positive). Backing straight comes first (index 1): a turn
/// while backing swings the front, in a tight place, into what is on the other side. Then pushing on, steering away (a rear wheel caught on what it was passing);
/// straight on; toward the touch (a wheel caught behind its axle, which turning away presses in).
const WAYS_OUT: [(f64, f64); 5] = [
    (-1.0, 1.0),
    (-1.0, 0.0),
    (1.0, 1.0),
    (1.0, 0.0),
    (1.0, -1.0),
];

/// The route as a user remembers it: each point moved sideways by a smooth random offset along
/// the path (two sinusoids of random phase, wavelengths 4 m and `short_wavelength` m).
fn remembered_route(
    route: &[Vector2<f64>],
    amplitude: f64,
    short_wavelength: f64,
    rng: &mut ChaCha8Rng,
) -> Vec<Vector2<f64>> {
    let phases: [f64; 2] = [
        rng.random_range(0.0..2.0 * PI),
        rng.random_range(0.0..2.0 * PI),
    ];
    if amplitude <= 0.0 || route.len() < 3 {
        return route.to_vec();
    }
    let mut s = 0.0;
    let mut out = Vec::with_capacity(route.len());
    for i in 0..route.len() {
        if i > 0 {
            s += (route[i] - route[i - 1]).norm();
        }
        // The first and last points are where the user starts and ends: they know those.
        if i == 0 || i + 1 == route.len() {
            out.push(route[i]);
            continue;
        }
        let t = route[i + 1] - route[i - 1];
        let n = t.norm();
        if n < 1e-9 {
            out.push(route[i]);
            continue;
        }
        let normal = Vector2::new(-t.y, t.x) / n;
        // Fade in over the first metre so the start pose is on the remembered route.
        let fade = s.min(1.0);
        let offset = amplitude
            * fade
            * (0.6 * (2.0 * PI * s / 4.0 + phases[0]).sin()
                + 0.4 * (2.0 * PI * s / short_wavelength + phases[1]).sin());
        out.push(route[i] + offset * normal);
    }
    out
}

impl SimUser {
    /// A user walking `route` (waypoints, world frame), the first point being where they start.
    pub fn new(profile: UserProfile, route: Vec<Vector2<f64>>, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let profile = profile.individual(&mut rng);
        let route = remembered_route(
            &route,
            profile.route_memory_error_m,
            profile.route_memory_wavelength_m,
            &mut rng,
        );
        SimUser {
            profile,
            route,
            segment: 0,
            phase: UserPhase::Walking,
            back_off_until: 0.0,
            back_off_turn: 0.0,
            way_out: 0,
            way_out_started: 0.0,
            reorient_until: 0.0,
            room: 0.0,
            room_left_m: 0.0,
            last_pos: None,
            seen: VecDeque::new(),
            rng,
            noise: Normal::new(0.0, 1.0).expect("unit normal"),
            last_look: f64::NEG_INFINITY,
            learned_push: 0.0,
            last_t: f64::NAN,
            avoid: 0.0,
        }
    }

    pub fn profile(&self) -> &UserProfile {
        &self.profile
    }

    pub fn phase(&self) -> UserPhase {
        self.phase
    }

    /// Fraction of the route's segments completed.
    pub fn progress(&self) -> f64 {
        if self.route.len() < 2 {
            return 1.0;
        }
        self.segment as f64 / (self.route.len() - 1) as f64
    }

    /// Moves the walked segment on past the walker's projection; false once the route is done.
    fn advance_route(&mut self, p: Vector2<f64>) -> bool {
        while self.segment + 1 < self.route.len() {
            let (a, b) = (self.route[self.segment], self.route[self.segment + 1]);
            let ab = b - a;
            let s = (p - a).dot(&ab) / ab.norm_squared().max(1e-12);
            let last = self.segment + 2 == self.route.len();
            if s >= 1.0 || (last && (p - b).norm() < ARRIVAL_M) {
                self.segment += 1;
            } else {
                break;
            }
        }
        self.segment + 1 < self.route.len()
    }

    /// The point `distance` metres along the route past the walker's projection onto it.
    fn point_along(&self, p: Vector2<f64>, distance: f64) -> Vector2<f64> {
        let (a, b) = (self.route[self.segment], self.route[self.segment + 1]);
        let ab = b - a;
        let s = ((p - a).dot(&ab) / ab.norm_squared().max(1e-12)).clamp(0.0, 1.0);
        let mut remaining = distance;
        let mut here = a + s * ab;
        let mut k = self.segment;
        loop {
            let end = self.route[k + 1];
            let d = (end - here).norm();
            if d >= remaining || k + 2 >= self.route.len() {
                return if d > 1e-9 {
                    here + (end - here) * (remaining.min(d) / d)
                } else {
                    end
                };
            }
            remaining -= d;
            here = end;
            k += 1;
        }
    }

    /// How far the route runs on (within `limit`) before turning by more than 0.3 rad, measured
    /// from the walker's front.
    fn straight_ahead(&self, p: Vector2<f64>, limit: f64) -> f64 {
        let step = 0.1;
        let start = self.point_along(p, EYES_AHEAD_M);
        let first = self.point_along(p, EYES_AHEAD_M + step) - start;
        if first.norm() < 1e-6 {
            return 0.0;
        }
        let h0 = first.y.atan2(first.x);
        let mut d = step;
        while d < limit {
            let a = self.point_along(p, EYES_AHEAD_M + d);
            let b = self.point_along(p, EYES_AHEAD_M + d + step);
            let v = b - a;
            if v.norm() < 1e-6 {
                return d;
            }
            if angle_diff(v.y.atan2(v.x), h0).abs() > 0.3 {
                return d;
            }
            d += step;
        }
        limit
    }

    /// How much the route turns over the next `distance` metres (rad, absolute).
    fn turn_ahead(&self, p: Vector2<f64>, distance: f64) -> f64 {
        let steps = 6;
        let pts: Vec<Vector2<f64>> = (0..=steps)
            .map(|i| self.point_along(p, 0.05 + distance * i as f64 / steps as f64))
            .collect();
        let mut total = 0.0;
        let mut last: Option<f64> = None;
        for w in pts.windows(2) {
            let d = w[1] - w[0];
            if d.norm() < 1e-6 {
                continue;
            }
            let h = d.y.atan2(d.x);
            if let Some(l) = last {
                total += angle_diff(h, l).abs();
            }
            last = Some(h);
        }
        total
    }

    /// Looks at the room along candidate directions around `wanted` (the way the route goes) and
    /// returns the heading offset the user would take: the smallest turn whose corridor, as wide
    /// as the walker, looks clear for the distance that matters. Offsets are limited to what the
    /// user can see (their field of view about the walker's heading).
    fn look(
        &mut self,
        pose: &Pose2,
        wanted: f64,
        straight_m: f64,
        world: &dyn ObstacleSense,
    ) -> f64 {
        let range = self.profile.vision_range_m;
        if range <= 0.0 || self.profile.vision_fov_deg <= 0.0 {
            return 0.0;
        }
        let eyes = pose.transform_point(Vector2::new(EYES_AHEAD_M, 0.0));
        let half_fov = 0.5 * self.profile.vision_fov_deg.to_radians();
        // What lies beyond the route's next turn is not in the way.
        let need = range.min(NEEDED_CLEARANCE_M).min(straight_m.max(0.3));
        let mut best = (f64::INFINITY, 0.0);
        for k in 0..CANDIDATES {
            let offset =
                -MAX_OFFSET_RAD + 2.0 * MAX_OFFSET_RAD * k as f64 / (CANDIDATES - 1) as f64;
            let heading = wanted + offset;
            if angle_diff(heading, pose.heading).abs() > half_fov {
                continue;
            }
            let dir = Vector2::new(heading.cos(), heading.sin());
            let side = Vector2::new(-dir.y, dir.x);
            let mut free = range;
            let half = self.profile.guard_half_width_m;
            for lateral in [-half, 0.0, half] {
                if let Some(d) = world.free_distance(eyes + lateral * side, dir, range) {
                    let seen = d
                        * (1.0 + self.profile.perception_noise * self.noise.sample(&mut self.rng));
                    free = free.min(seen.max(0.0));
                }
            }
            let blocked = ((need - free) / need).max(0.0);
            let cost = offset.abs() / MAX_OFFSET_RAD + 4.0 * blocked;
            if cost < best.0 {
                best = (cost, offset);
            }
        }
        (self.profile.avoidance_gain * best.1).clamp(-MAX_OFFSET_RAD, MAX_OFFSET_RAD)
    }

    /// What was seen one reaction time ago (the newest look at least that old).
    fn delayed_avoidance(&mut self, now: f64) -> f64 {
        let cutoff = now - self.profile.reaction_delay_s;
        while self.seen.len() >= 2 && self.seen[1].0 <= cutoff {
            self.seen.pop_front();
        }
        match self.seen.front() {
            Some(&(t, a)) if t <= cutoff => a,
            _ => 0.0,
        }
    }

    /// A bump: pull back and turn away from where it was felt (a touch ahead: toward the route, or
    /// either way if the route is straight on), then give it room.
    fn start_back_off(&mut self, feel: &UserFeel) {
        self.phase = UserPhase::BackingOff;
        self.back_off_until = feel.t + BACK_OFF_S;
        // Backing straight first (`WAYS_OUT`).
        self.way_out = 1;
        self.way_out_started = feel.t;
        let side = feel.contact_at.map_or(0.0, |c| c.y);
        self.back_off_turn = if side.abs() >= SIDE_TOUCH_M {
            // A positive turn yaws the walker left: away from a touch on the right.
            -side.signum()
        } else {
            let here = feel.pose.translation();
            let aim = self.point_along(here, self.profile.lookahead_m) - here;
            let towards = angle_diff(aim.y.atan2(aim.x), feel.pose.heading);
            if towards.abs() > 0.05 {
                towards.signum()
            } else if self.rng.random_bool(0.5) {
                1.0
            } else {
                -1.0
            }
        };
        if side.abs() >= SIDE_TOUCH_M {
            let away = -side.signum();
            let before = if self.room_left_m > 0.0 && self.room * away > 0.0 {
                self.room.abs() * self.room_left_m / GIVE_ROOM_FOR_M
            } else {
                0.0
            };
            self.room = away * (before + GIVE_ROOM_M).min(GIVE_ROOM_MAX_M);
            self.room_left_m = GIVE_ROOM_FOR_M;
        }
    }

    /// The user's handle forces at this instant.
    pub fn push(&mut self, feel: &UserFeel, world: &dyn ObstacleSense) -> UserPush {
        let here = feel.pose.translation();
        if let Some(last) = self.last_pos.replace(here) {
            self.room_left_m = (self.room_left_m - (here - last).norm()).max(0.0);
        }
        if feel.in_contact && matches!(self.phase, UserPhase::Walking | UserPhase::Reorienting) {
            self.start_back_off(feel);
        }
        if self.phase == UserPhase::BackingOff {
            if feel.t >= self.back_off_until {
                self.phase = UserPhase::Reorienting;
                self.reorient_until = feel.t + REORIENT_MAX_S;
            } else {
                // Pinned: pulling back only presses the walker on (a rear wheel caught on what it
                // was passing), or the way tried wedges it further: the next way out.
                if feel.in_contact
                    && feel.speed.abs() < 0.02
                    && feel.t - self.way_out_started >= PINNED_S
                {
                    self.way_out = (self.way_out + 1) % WAYS_OUT.len();
                    self.way_out_started = feel.t;
                    self.back_off_until = self.back_off_until.max(feel.t + BACK_OFF_S - PINNED_S);
                }
                let p = &self.profile;
                let (push, swing) = WAYS_OUT[self.way_out];
                let back = push * 0.3 * p.max_push_n;
                let turn = swing * 0.3 * p.steer_gain_n_per_rad * self.back_off_turn;
                return UserPush {
                    left_n: 0.5 * (back - turn),
                    right_n: 0.5 * (back + turn),
                };
            }
        }
        if !self.advance_route(here) {
            self.phase = UserPhase::Arrived;
            // Hold the walker back to a stop.
            let p = &self.profile;
            let f = (-p.push_gain_n_per_m_per_s * feel.speed).clamp(-p.max_push_n, p.max_push_n);
            return UserPush {
                left_n: 0.5 * f,
                right_n: 0.5 * f,
            };
        }
        let mut aim = self.point_along(here, self.profile.lookahead_m);
        if self.room_left_m > 0.0 {
            // Keep to the side away from what was bumped, less and less as the walk goes on.
            let left = Vector2::new(-feel.pose.heading.sin(), feel.pose.heading.cos());
            aim += left * (self.room * self.room_left_m / GIVE_ROOM_FOR_M);
        }
        let to_aim = aim - here;
        let route_heading = to_aim.y.atan2(to_aim.x);
        if feel.t - self.last_look >= LOOK_PERIOD_S {
            self.last_look = feel.t;
            let straight = self.straight_ahead(here, NEEDED_CLEARANCE_M);
            let avoid = self.look(&feel.pose, route_heading, straight, world);
            self.seen.push_back((feel.t, avoid));
        }
        // People turn away smoothly, not in jumps from one look to the next.
        let seen_avoid = self.delayed_avoidance(feel.t);
        let dt_avoid = if self.last_t.is_finite() {
            (feel.t - self.last_t).clamp(0.0, 0.1)
        } else {
            0.0
        };
        self.avoid += (seen_avoid - self.avoid) * (dt_avoid / AVOID_SMOOTHING_S).min(1.0);
        let avoid = self.avoid;
        let turn_ahead = self.turn_ahead(here, SLOW_FOR_TURNS_WITHIN_M);
        let p = &self.profile;
        let wanted = route_heading + avoid;
        let error = angle_diff(wanted, feel.pose.heading);
        // Pure pursuit: the yaw rate that arcs onto the aim point, and a heading loop around it.
        let yaw_rate_wanted = 2.0 * feel.speed.max(0.0) * error.sin() / p.lookahead_m;
        // Asymmetric braking is felt as the walker turning; a compliant user lets it.
        let asym = (feel.brake_left - feel.brake_right).abs();
        let follow = 1.0 - p.brake_compliance * (asym / 0.3).min(1.0);
        let steer = follow
            * (p.steer_gain_n_per_rad * error + p.steer_damping_n_s_per_rad * yaw_rate_wanted)
            - p.steer_damping_n_s_per_rad * feel.yaw_rate;
        // Slow down for turns ahead and for what is seen in the way.
        let mut target = p.preferred_speed_m_per_s
            * (1.0 - 0.6 * (turn_ahead / (PI / 2.0)).min(1.0))
            * (1.0 - 0.5 * (error.abs() / (PI / 2.0)).min(1.0))
            * (1.0 - 0.5 * avoid.abs().min(1.0));
        if self.phase == UserPhase::Reorienting {
            if error.abs() < REORIENTED_RAD || feel.t >= self.reorient_until {
                self.phase = UserPhase::Walking;
            } else {
                // Nearly on the spot: a creep while the heading comes round.
                target = target.min(0.15);
            }
        }
        // Proportional push plus what the user has learned it takes to keep going (integral action,
        // limited to what they can give), so the walker's friction is overcome without a model of it.
        let dt = if self.last_t.is_finite() {
            (feel.t - self.last_t).clamp(0.0, 0.1)
        } else {
            0.0
        };
        self.last_t = feel.t;
        let error_v = target - feel.speed;
        self.learned_push = (self.learned_push + 0.5 * p.push_gain_n_per_m_per_s * error_v * dt)
            .clamp(0.0, 0.5 * p.max_push_n);
        let forward = (p.push_gain_n_per_m_per_s * error_v + self.learned_push)
            .clamp(-p.max_push_n, p.max_push_n);
        let steer = steer.clamp(-p.max_push_n, p.max_push_n);
        UserPush {
            left_n: 0.5 * (forward - steer),
            right_n: 0.5 * (forward + steer),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Empty;
    impl ObstacleSense for Empty {
        fn free_distance(&self, _: Vector2<f64>, _: Vector2<f64>, _: f64) -> Option<f64> {
            None
        }
    }

    /// A wall across the way at x = `x`.
    struct WallAhead(f64);
    impl ObstacleSense for WallAhead {
        fn free_distance(&self, o: Vector2<f64>, d: Vector2<f64>, max: f64) -> Option<f64> {
            (d.x > 1e-9)
                .then(|| (self.0 - o.x) / d.x)
                .filter(|s| *s >= 0.0 && *s <= max)
        }
    }

    /// A post (a table leg, a chair) of half-width `1` straight ahead at x = `0`, on the centre line.
    struct PostAhead(f64, f64);
    impl ObstacleSense for PostAhead {
        fn free_distance(&self, o: Vector2<f64>, d: Vector2<f64>, max: f64) -> Option<f64> {
            let s = (self.0 - o.x) / d.x;
            (d.x > 1e-9 && s >= 0.0 && s <= max && (o.y + s * d.y).abs() <= self.1).then_some(s)
        }
    }

    fn feel(t: f64, pose: Pose2) -> UserFeel {
        UserFeel {
            t,
            pose,
            speed: 0.5,
            yaw_rate: 0.0,
            brake_left: 0.0,
            brake_right: 0.0,
            in_contact: false,
            contact_at: None,
        }
    }

    fn straight_route() -> Vec<Vector2<f64>> {
        vec![Vector2::new(0.0, 0.0), Vector2::new(10.0, 0.0)]
    }

    #[test]
    fn a_user_on_course_pushes_evenly_and_steers_back_to_the_route() {
        let mut u = SimUser::new(UserProfile::sighted(), straight_route(), 1);
        let f = u.push(&feel(0.0, Pose2::new(1.0, 0.0, 0.0)), &Empty);
        assert!(
            (f.left_n - f.right_n).abs() < 1e-9 && f.left_n > 0.0,
            "{f:?}"
        );
        // Off to the left of the route: steer right (more push on the left handle).
        let f = u.push(&feel(0.1, Pose2::new(2.0, 0.5, 0.0)), &Empty);
        assert!(f.left_n > f.right_n, "{f:?}");
        let f = u.push(&feel(0.2, Pose2::new(3.0, -0.5, 0.0)), &Empty);
        assert!(f.right_n > f.left_n, "{f:?}");
    }

    #[test]
    fn profiles_differ_in_what_they_see() {
        let pose = Pose2::new(1.0, 0.1, 0.0);
        let mut sighted = SimUser::new(UserProfile::sighted(), straight_route(), 3);
        let mut blind = SimUser::new(UserProfile::blind(), straight_route(), 3);
        let mut impaired = SimUser::new(UserProfile::impaired(), straight_route(), 3);
        // A post 0.6 m ahead of the walker's front: the sighted user turns away, the blind one does not.
        let near = PostAhead(2.2, 0.1);
        let turn = sighted.look(&pose, 0.0, 5.0, &near);
        assert!(turn.abs() > 0.05, "{turn}");
        assert_eq!(blind.look(&pose, 0.0, 5.0, &near), 0.0);
        // 2 m ahead: clear enough for anyone; and beyond the goggles' 0.9 m in any case.
        let far = WallAhead(3.6);
        assert_eq!(sighted.look(&pose, 0.0, 5.0, &far), 0.0);
        assert_eq!(impaired.look(&pose, 0.0, 5.0, &far), 0.0);
        // Nothing at all: straight on.
        assert_eq!(sighted.look(&pose, 0.0, 5.0, &Empty), 0.0);
    }

    #[test]
    fn a_compliant_user_lets_the_brakes_turn_them() {
        let mut u = SimUser::new(UserProfile::sighted(), straight_route(), 1);
        let off = Pose2::new(2.0, 0.0, 0.4);
        let free = u.push(&feel(0.0, off), &Empty);
        let mut braked = feel(0.0, off);
        braked.brake_left = 0.6;
        let mut u2 = SimUser::new(UserProfile::sighted(), straight_route(), 1);
        let yielding = u2.push(&braked, &Empty);
        assert!(
            (yielding.left_n - yielding.right_n).abs() < 0.5 * (free.left_n - free.right_n).abs()
        );
    }

    #[test]
    fn arrival_and_contact_change_the_phase() {
        let mut u = SimUser::new(UserProfile::sighted(), straight_route(), 1);
        let mut f = feel(0.0, Pose2::new(5.0, 0.0, 0.0));
        f.in_contact = true;
        let back = u.push(&f, &Empty);
        assert_eq!(u.phase(), UserPhase::BackingOff);
        assert!(back.left_n + back.right_n < 0.0);
        let f = feel(2.0, Pose2::new(9.9, 0.0, 0.0));
        u.push(&f, &Empty);
        assert_eq!(u.phase(), UserPhase::Arrived);
        assert_eq!(u.progress(), 1.0);
    }

    #[test]
    fn after_a_bump_the_user_backs_off_straight_turns_back_and_gives_it_room() {
        for (side, away) in [(0.4, -1.0), (-0.4, 1.0)] {
            let mut u = SimUser::new(UserProfile::sighted(), straight_route(), 1);
            let pose = Pose2::new(3.0, 0.0, 0.0);
            let mut f = feel(0.0, pose);
            f.in_contact = true;
            f.contact_at = Some(Vector2::new(0.0, side));
            let back = u.push(&f, &Empty);
            assert_eq!(u.phase(), UserPhase::BackingOff);
            assert!(back.left_n + back.right_n < 0.0, "pulls back: {back:?}");
            // Straight back: a turn would swing the wheels into what they touch.
            assert!((back.right_n - back.left_n).abs() < 1e-9, "{back:?}");
            // Backed off, out of contact, turned a little: it turns back toward the route (the
            // yaw torque, right handle minus left, toward the route).
            let turned = Pose2::new(2.8, 0.0, -0.4 * side.signum());
            u.push(&feel(0.5, turned), &Empty);
            assert_eq!(u.phase(), UserPhase::BackingOff);
            let mut creep = feel(BACK_OFF_S + 0.01, turned);
            creep.speed = 0.0;
            let f = u.push(&creep, &Empty);
            assert_eq!(u.phase(), UserPhase::Reorienting);
            assert!(
                (f.right_n - f.left_n) * side > 0.0,
                "steers back toward the route: {f:?}"
            );
            // Heading back on the route: walking on, aiming to the side away from the bump.
            let on = feel(BACK_OFF_S + 0.5, Pose2::new(2.8, 0.0, 0.0));
            let f = u.push(&on, &Empty);
            assert_eq!(u.phase(), UserPhase::Walking);
            assert!((f.right_n - f.left_n) * away > 0.0, "gives room: {f:?}");
            // 2 m on, the room given is gone: on the route, straight on.
            let later = feel(BACK_OFF_S + 3.0, Pose2::new(4.9, 0.0, 0.0));
            let f = u.push(&later, &Empty);
            assert!((f.right_n - f.left_n).abs() < 1e-9, "{f:?}");
        }
    }

    /// The walker at `pose`, standing, touching something at `touch` (walker frame).
    fn stopped_against(t: f64, pose: Pose2, touch: Vector2<f64>) -> UserFeel {
        let mut f = feel(t, pose);
        f.in_contact = true;
        f.contact_at = Some(touch);
        f.speed = 0.0;
        f
    }

    #[test]
    fn a_pinned_walker_is_pushed_on_steering_away_and_bumps_add_up_to_more_room() {
        let mut u = SimUser::new(UserProfile::sighted(), straight_route(), 1);
        let pose = Pose2::new(3.0, 0.0, 0.0);
        let mut f = stopped_against(0.0, pose, Vector2::new(0.0, 0.4));
        u.push(&f, &Empty);
        // Still touching and not moving after PINNED_S of pulling back: push on, turning right
        // (away from the touch on the left).
        f.t = PINNED_S + 0.01;
        let out = u.push(&f, &Empty);
        assert!(out.left_n + out.right_n > 0.0, "{out:?}");
        assert!(out.right_n < out.left_n, "{out:?}");
        let room_after_one = u.room;
        // A second bump on the same side, soon after: more room, up to the limit.
        for k in 0..6 {
            let mut again = feel(2.0 + 2.0 * k as f64, pose);
            again.in_contact = true;
            again.contact_at = Some(Vector2::new(0.1, 0.39));
            u.phase = UserPhase::Walking;
            u.push(&again, &Empty);
        }
        assert!(
            room_after_one < 0.0 && u.room < room_after_one,
            "{room_after_one} {}",
            u.room
        );
        assert!((u.room + GIVE_ROOM_MAX_M).abs() < 1e-12, "{}", u.room);
    }

    #[test]
    fn a_walker_wedged_every_way_is_tried_every_way_out_in_turn() {
        // A touch on the left; the walker moves for nothing the user does.
        let mut u = SimUser::new(UserProfile::sighted(), straight_route(), 1);
        let pose = Pose2::new(3.0, 0.0, 0.0);
        let mut f = stopped_against(0.0, pose, Vector2::new(0.1, 0.4));
        // (push sign, turn sign: + yaws left) of each way out, a touch on the left.
        let mut seen = Vec::new();
        let mut t = 0.0;
        while t < 6.0 * PINNED_S {
            f.t = t;
            let p = u.push(&f, &Empty);
            assert_eq!(
                u.phase(),
                UserPhase::BackingOff,
                "stays at it while stuck, {t}"
            );
            let way = (
                (p.left_n + p.right_n).signum(),
                if (p.right_n - p.left_n).abs() < 1e-9 {
                    0.0
                } else {
                    (p.right_n - p.left_n).signum()
                },
            );
            if seen.last() != Some(&way) {
                seen.push(way);
            }
            t += 0.01;
        }
        // Back straight; on steering right (away); straight on; left (toward the touch); back
        // swinging right; and round again.
        assert_eq!(
            seen,
            vec![
                (-1.0, 0.0),
                (1.0, -1.0),
                (1.0, 0.0),
                (1.0, 1.0),
                (-1.0, -1.0),
                (-1.0, 0.0)
            ]
        );
    }

    #[test]
    fn a_bump_straight_ahead_turns_the_user_toward_the_route_once_backed_off() {
        let route = vec![
            Vector2::new(0.0, 0.0),
            Vector2::new(3.0, 0.0),
            Vector2::new(3.0, 5.0),
        ];
        let mut u = SimUser::new(UserProfile::sighted(), route, 2);
        // Facing the wall past the corner, the route going left.
        let at = Pose2::new(2.9, 0.0, 0.0);
        let mut f = feel(0.0, at);
        f.in_contact = true;
        f.contact_at = Some(Vector2::new(0.69, 0.0));
        u.push(&f, &Empty);
        let mut creep = feel(BACK_OFF_S + 0.01, Pose2::new(2.7, 0.0, 0.0));
        creep.speed = 0.0;
        let turn = u.push(&creep, &Empty);
        assert_eq!(u.phase(), UserPhase::Reorienting);
        assert!(turn.right_n > turn.left_n, "turns left: {turn:?}");
    }

    #[test]
    fn same_seed_same_individual() {
        let a = SimUser::new(UserProfile::impaired(), straight_route(), 9);
        let b = SimUser::new(UserProfile::impaired(), straight_route(), 9);
        let c = SimUser::new(UserProfile::impaired(), straight_route(), 10);
        assert_eq!(a.profile(), b.profile());
        assert_ne!(a.profile(), c.profile());
        assert!((a.profile().preferred_speed_m_per_s - 1.0).abs() <= 0.1 + 1e-12);
    }
}
