//! The walker's body as the world can touch it, and collision events as the thesis counted them:
//! "an event in which contact with the environment significantly altered or impeded the movement
//! of the user", in Table 6.3's categories (front, side, rear wheel). Every continuous contact is
//! kept as a raw contact; one that slows or turns the walker past [`EventRules`] is an event, the
//! rest are scrapes, and repeated contacts with one obstacle in one episode are one event.

use crate::config::{KinectCalibration, WalkerCalibration};
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use std::fmt;

/// A part of the walker that can touch the world.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BodyPart {
    /// The frame tubes and the handles, from the lowest cross bar up to the handles.
    Frame,
    RearWheelLeft,
    RearWheelRight,
    FrontCastorLeft,
    FrontCastorRight,
    Kinect,
}

/// A part as a vertical prism in the walker frame (rear-axle midpoint on the floor, x forward, y left).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PartShape {
    pub part: BodyPart,
    pub centre: Vector2<f64>,
    pub half_length: f64,
    pub half_width: f64,
    pub z_min: f64,
    pub z_max: f64,
}

/// Lowest frame tube above the floor: below it only the wheels can touch anything.
const FRAME_BOTTOM_M: f64 = 0.15;
/// Width of a rear wheel's tyre.
const REAR_TYRE_M: f64 = 0.05;

/// The walker's parts from its calibration.
pub fn body_parts(walker: &WalkerCalibration, kinect: &KinectCalibration) -> Vec<PartShape> {
    let f = &walker.frame;
    let w = &walker.wheels;
    let front = f.length_m - f.rear_overhang_m;
    let frame = PartShape {
        part: BodyPart::Frame,
        centre: Vector2::new(0.5 * (front - f.rear_overhang_m), 0.0),
        half_length: 0.5 * f.length_m,
        half_width: 0.5 * f.width_m,
        z_min: FRAME_BOTTOM_M,
        z_max: walker.handles.height_m,
    };
    let r = 0.5 * w.rear_wheel_diameter_m;
    // The rear wheels stick out beyond the frame by the protrusion.
    let wheel_y = 0.5 * f.width_m + f.rear_wheel_protrusion_m - 0.5 * REAR_TYRE_M;
    let rear = |part, side: f64| PartShape {
        part,
        centre: Vector2::new(0.0, side * wheel_y),
        half_length: r,
        half_width: 0.5 * REAR_TYRE_M,
        z_min: 0.0,
        z_max: 2.0 * r,
    };
    let c = 0.5 * w.front_castor_diameter_m;
    let castor = |part, side: f64| PartShape {
        part,
        centre: Vector2::new(w.wheelbase_m, side * 0.5 * w.front_track_m),
        half_length: c,
        half_width: 0.02,
        z_min: 0.0,
        z_max: 2.0 * c,
    };
    let m = &kinect.mount;
    vec![
        frame,
        rear(BodyPart::RearWheelLeft, 1.0),
        rear(BodyPart::RearWheelRight, -1.0),
        castor(BodyPart::FrontCastorLeft, 1.0),
        castor(BodyPart::FrontCastorRight, -1.0),
        PartShape {
            part: BodyPart::Kinect,
            centre: Vector2::new(m.ahead_of_rear_axle_m, m.left_of_centre_m),
            half_length: 0.035,
            half_width: 0.14,
            z_min: m.height_m - 0.035,
            z_max: m.height_m + 0.035,
        },
    ]
}

/// The thesis's collision categories (Table 6.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "lowercase")]
pub enum CollisionCategory {
    /// The front of the walker ran into something.
    Front,
    /// The frame's side brushed something.
    Side,
    /// A rear wheel caught something (83% of the thesis's collisions).
    Wheel,
}

impl fmt::Display for CollisionCategory {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            CollisionCategory::Front => "front",
            CollisionCategory::Side => "side",
            CollisionCategory::Wheel => "wheel",
        })
    }
}

/// Where a part touches the world, in the walker frame, and which solid it touches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Touch {
    pub part: BodyPart,
    pub point: Vector2<f64>,
    /// Index into the world's solids: which obstacle.
    pub solid: usize,
}

/// Classifies a set of simultaneous touches: a rear wheel wins (it is what catches a table leg
/// as the walker turns), then the front zone, else the side.
pub fn classify(touches: &[Touch], front_x: f64) -> Option<CollisionCategory> {
    classify_touch(touches, front_x).map(|(c, _)| c)
}

/// [`classify`], with the index of the touch that decided the category (its solid is the
/// obstacle the contact is counted against).
fn classify_touch(touches: &[Touch], front_x: f64) -> Option<(CollisionCategory, usize)> {
    if touches.is_empty() {
        return None;
    }
    if let Some(i) = touches
        .iter()
        .position(|t| matches!(t.part, BodyPart::RearWheelLeft | BodyPart::RearWheelRight))
    {
        return Some((CollisionCategory::Wheel, i));
    }
    // The front zone: the last 10 cm of the frame and the castors, which lead the walker.
    let front = touches.iter().position(|t| {
        matches!(
            t.part,
            BodyPart::FrontCastorLeft | BodyPart::FrontCastorRight | BodyPart::Kinect
        ) || t.point.x >= front_x - 0.10
    });
    Some(match front {
        Some(i) => (CollisionCategory::Front, i),
        None => (CollisionCategory::Side, 0),
    })
}

/// The walker's true motion at one instant, as the contact classifier reads it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion {
    /// Heading (rad), continuous (not wrapped), so that a change is a difference.
    pub heading: f64,
    /// Body-frame forward speed (m/s, negative backwards).
    pub speed: f64,
    /// Yaw rate (rad/s).
    pub yaw_rate: f64,
}

/// Below this speed before a contact the walker was not walking: a contact made creeping or
/// standing cannot impede a walk (a tenth of a senior's walking pace, about 1 m/s).
pub const MOVING_SPEED_M_PER_S: f64 = 0.1;
/// A contact that takes away more than half the speed impeded the walk; a stop (which the
/// simulator's contact always makes) is included.
pub const SPEED_DROP_FRACTION: f64 = 0.5;
/// A contact that turns the walker by more than this beyond the turn it was making altered its
/// path; a user's own corrections within half a second are a few degrees.
pub const HEADING_CHANGE_RAD: f64 = 15.0 * std::f64::consts::PI / 180.0;
/// How long after a contact starts (or until it ends, if later) its effect is looked for: the
/// user's reaction (the simulated one backs off for 0.8 s) starts within it.
pub const EFFECT_WINDOW_S: f64 = 0.5;
/// Out of contact with an obstacle this long, the user got away from it: a new contact is a new
/// episode. A user who bumps, backs off and tries again is still at the same obstacle.
pub const EPISODE_GAP_S: f64 = 3.0;
/// This far (rear-axle midpoint) from where an episode began, about the walker's length, the
/// walker meets another part of the obstacle: a new episode.
pub const EPISODE_DISTANCE_M: f64 = 1.0;
/// Breaks in contact shorter than this (a scraping wheel) do not end the contact.
pub const DEBOUNCE_S: f64 = 0.3;

/// When a contact is a collision event, and when repeated contacts are one event.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EventRules {
    pub moving_speed_m_per_s: f64,
    pub speed_drop_fraction: f64,
    pub heading_change_rad: f64,
    pub window_s: f64,
    pub episode_gap_s: f64,
    pub episode_distance_m: f64,
    pub debounce_s: f64,
}

impl Default for EventRules {
    fn default() -> Self {
        EventRules {
            moving_speed_m_per_s: MOVING_SPEED_M_PER_S,
            speed_drop_fraction: SPEED_DROP_FRACTION,
            heading_change_rad: HEADING_CHANGE_RAD,
            window_s: EFFECT_WINDOW_S,
            episode_gap_s: EPISODE_GAP_S,
            episode_distance_m: EPISODE_DISTANCE_M,
            debounce_s: DEBOUNCE_S,
        }
    }
}

impl EventRules {
    /// True when a contact with these measurements significantly altered or impeded the walk.
    pub fn qualifies(&self, c: &ContactRecord) -> bool {
        let v0 = c.speed_before.abs();
        let slowed =
            v0 >= self.moving_speed_m_per_s && -c.speed_change > self.speed_drop_fraction * v0;
        slowed || c.heading_change.abs() > self.heading_change_rad
    }
}

/// What a raw contact counted as.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ContactClass {
    /// It impeded the walk and was the first such contact of its episode: the counted event.
    Event,
    /// It impeded the walk, but its episode already has its event.
    Repeat,
    /// It did not impede the walk (so far, while its window is open).
    Scrape,
}

impl fmt::Display for ContactClass {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ContactClass::Event => "event",
            ContactClass::Repeat => "repeat",
            ContactClass::Scrape => "scrape",
        })
    }
}

/// One continuous contact with the world (a raw contact), with the walker's motion around it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ContactRecord {
    /// When it started (s).
    pub t: f64,
    pub category: CollisionCategory,
    /// The rear-axle midpoint when it started (m).
    pub x: f64,
    pub y: f64,
    /// The obstacle: the solid of the touch that decided the category.
    pub solid: usize,
    /// Speed (m/s) and yaw rate (rad/s) just before it.
    pub speed_before: f64,
    pub yaw_rate_before: f64,
    /// The lowest speed in the direction of travel within the window, minus the speed before
    /// (m/s; negative: slowed).
    pub speed_change: f64,
    /// The largest heading change within the window beyond the turn at the yaw rate before (rad).
    pub heading_change: f64,
    pub class: ContactClass,
    /// Index of its episode (repeated contacts with one obstacle).
    pub episode: usize,
    #[serde(skip)]
    heading_before: f64,
    #[serde(skip)]
    measuring: bool,
}

/// One collision event as the thesis counted them: the first contact of an episode that
/// impeded the walk.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CollisionEvent {
    pub t: f64,
    pub category: CollisionCategory,
    pub x: f64,
    pub y: f64,
    pub solid: usize,
    pub episode: usize,
}

/// Repeated contacts with one obstacle.
#[derive(Debug, Clone, Copy)]
struct Episode {
    solid: usize,
    origin: (f64, f64),
    last_contact_t: f64,
    has_event: bool,
}

/// Counts: events by category, scrapes (episodes without an event) and raw contacts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct ContactTally {
    pub front: usize,
    pub side: usize,
    pub wheel: usize,
    pub scrapes: usize,
    pub contacts: usize,
}

impl ContactTally {
    pub fn events(&self) -> usize {
        self.front + self.side + self.wheel
    }
}

/// Turns per-step contact into raw contacts (a contact that continues, or breaks for less than
/// the debounce time, is one) and those into events by [`EventRules`].
#[derive(Debug, Clone)]
pub struct CollisionTracker {
    front_x: f64,
    rules: EventRules,
    in_contact: bool,
    last_contact_t: f64,
    last_motion: Option<Motion>,
    contacts: Vec<ContactRecord>,
    episodes: Vec<Episode>,
    events: Vec<CollisionEvent>,
}

impl CollisionTracker {
    pub fn new(front_x: f64) -> Self {
        Self::with_rules(front_x, EventRules::default())
    }

    pub fn with_rules(front_x: f64, rules: EventRules) -> Self {
        CollisionTracker {
            front_x,
            rules,
            in_contact: false,
            last_contact_t: f64::NEG_INFINITY,
            last_motion: None,
            contacts: Vec::new(),
            episodes: Vec::new(),
            events: Vec::new(),
        }
    }

    /// Feeds one physics step ending at time `t`: the walker at world point `(x, y)` (where it
    /// met the world), its true `motion` after the step, and the step's touches. The motion fed
    /// with the step before is the motion "before" a contact. Returns the event counted at this
    /// step, if any.
    pub fn update(
        &mut self,
        t: f64,
        x: f64,
        y: f64,
        motion: &Motion,
        touches: &[Touch],
    ) -> Option<CollisionEvent> {
        let before = self.last_motion.replace(*motion).unwrap_or(*motion);
        if touches.is_empty() {
            if self.in_contact && t - self.last_contact_t > self.rules.debounce_s {
                self.in_contact = false;
            }
        } else {
            self.last_contact_t = t;
            if !self.in_contact {
                self.in_contact = true;
                if let Some((category, i)) = classify_touch(touches, self.front_x) {
                    self.start_contact(t, x, y, category, touches[i].solid, &before);
                }
            }
            for touch in touches {
                if let Some(e) = self
                    .episodes
                    .iter_mut()
                    .rev()
                    .find(|e| e.solid == touch.solid)
                {
                    e.last_contact_t = t;
                }
            }
        }
        self.measure(t, motion)
    }

    fn start_contact(
        &mut self,
        t: f64,
        x: f64,
        y: f64,
        category: CollisionCategory,
        solid: usize,
        before: &Motion,
    ) {
        let r = &self.rules;
        // The latest episode with this obstacle goes on unless the walker got away from it.
        let open = self
            .episodes
            .iter()
            .rposition(|e| e.solid == solid)
            .filter(|&k| {
                let e = &self.episodes[k];
                t - e.last_contact_t < r.episode_gap_s
                    && (x - e.origin.0).hypot(y - e.origin.1) < r.episode_distance_m
            });
        let episode = open.unwrap_or_else(|| {
            self.episodes.push(Episode {
                solid,
                origin: (x, y),
                last_contact_t: t,
                has_event: false,
            });
            self.episodes.len() - 1
        });
        self.contacts.push(ContactRecord {
            t,
            category,
            x,
            y,
            solid,
            speed_before: before.speed,
            yaw_rate_before: before.yaw_rate,
            // Set by the first measurement, in the same step.
            speed_change: f64::INFINITY,
            heading_change: 0.0,
            class: ContactClass::Scrape,
            episode,
            heading_before: before.heading,
            measuring: true,
        });
    }

    /// Updates the open windows with the motion after the step, counting any event they find.
    fn measure(&mut self, t: f64, motion: &Motion) -> Option<CollisionEvent> {
        let rules = self.rules;
        let latest = self.contacts.len().checked_sub(1);
        let in_contact = self.in_contact;
        let mut counted = None;
        for (k, c) in self.contacts.iter_mut().enumerate().rev() {
            if !c.measuring {
                // Windows close in the order the contacts started.
                break;
            }
            let dir = if c.speed_before < 0.0 { -1.0 } else { 1.0 };
            c.speed_change = c
                .speed_change
                .min(dir * motion.speed - c.speed_before.abs());
            // The turn it was making, carried on over the window at most (a contact held for
            // minutes must not extrapolate it for minutes), and compared as an angle.
            let expected = c.heading_before + c.yaw_rate_before * (t - c.t).min(rules.window_s);
            let turned = crate::geometry::angle_diff(motion.heading, expected);
            if turned.abs() > c.heading_change.abs() {
                c.heading_change = turned;
            }
            if c.class == ContactClass::Scrape && rules.qualifies(c) {
                let e = &mut self.episodes[c.episode];
                if e.has_event {
                    c.class = ContactClass::Repeat;
                } else {
                    e.has_event = true;
                    c.class = ContactClass::Event;
                    let event = CollisionEvent {
                        t: c.t,
                        category: c.category,
                        x: c.x,
                        y: c.y,
                        solid: c.solid,
                        episode: c.episode,
                    };
                    self.events.push(event);
                    counted = Some(event);
                }
            }
            let lasting = Some(k) == latest && in_contact;
            if t - c.t >= rules.window_s && !lasting {
                c.measuring = false;
            }
        }
        counted
    }

    /// The events, in the order they were counted.
    pub fn events(&self) -> &[CollisionEvent] {
        &self.events
    }

    /// Every raw contact, in time order.
    pub fn contacts(&self) -> &[ContactRecord] {
        &self.contacts
    }

    /// True while a contact (or its debounce) lasts.
    pub fn in_contact(&self) -> bool {
        self.in_contact
    }

    /// Event counts by category: (front, side, wheel).
    pub fn counts(&self) -> (usize, usize, usize) {
        let t = self.tally();
        (t.front, t.side, t.wheel)
    }

    /// Events by category, scrapes and raw contacts so far.
    pub fn tally(&self) -> ContactTally {
        let n = |c| self.events.iter().filter(|e| e.category == c).count();
        ContactTally {
            front: n(CollisionCategory::Front),
            side: n(CollisionCategory::Side),
            wheel: n(CollisionCategory::Wheel),
            scrapes: self.episodes.iter().filter(|e| !e.has_event).count(),
            contacts: self.contacts.len(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Calibration;

    #[test]
    fn parts_follow_the_calibration() {
        let c = Calibration::builtin();
        let parts = body_parts(&c.walker, &c.kinect);
        let wheel = parts
            .iter()
            .find(|p| p.part == BodyPart::RearWheelLeft)
            .unwrap();
        // Outer edge of the left wheel: half the frame width plus the protrusion.
        assert!((wheel.centre.y + wheel.half_width - (0.345 + 0.065)).abs() < 1e-12);
        let frame = parts.iter().find(|p| p.part == BodyPart::Frame).unwrap();
        assert!((frame.centre.x + frame.half_length - 0.695).abs() < 1e-12);
        assert!(
            frame.z_max > 0.76,
            "a table lip at 0.72-0.76 m must hit the frame"
        );
        let kinect = parts.iter().find(|p| p.part == BodyPart::Kinect).unwrap();
        assert!((kinect.centre.x - 0.41).abs() < 1e-12);
    }

    #[test]
    fn classification_follows_table_6_3() {
        let t = |part, x, y| Touch {
            part,
            point: Vector2::new(x, y),
            solid: 0,
        };
        assert_eq!(classify(&[], 0.7), None);
        assert_eq!(
            classify(&[t(BodyPart::Frame, 0.69, 0.0)], 0.7),
            Some(CollisionCategory::Front)
        );
        assert_eq!(
            classify(&[t(BodyPart::Frame, 0.3, 0.34)], 0.7),
            Some(CollisionCategory::Side)
        );
        assert_eq!(
            classify(
                &[
                    t(BodyPart::Frame, 0.69, 0.0),
                    t(BodyPart::RearWheelRight, 0.0, -0.4)
                ],
                0.7
            ),
            Some(CollisionCategory::Wheel)
        );
        assert_eq!(
            classify(&[t(BodyPart::FrontCastorLeft, 0.6, 0.2)], 0.7),
            Some(CollisionCategory::Front)
        );
    }

    const DT: f64 = 0.001;
    const FRONT: BodyPart = BodyPart::Frame;

    /// A touch of `solid` by `part` (the frame's nose for `Frame`).
    fn touch(part: BodyPart, solid: usize) -> Touch {
        Touch {
            part,
            point: Vector2::new(if part == BodyPart::Frame { 0.69 } else { 0.0 }, 0.0),
            solid,
        }
    }

    /// Steps a tracker over `seconds` at 1 kHz; `at(t)` gives the walker's position, motion
    /// and what it touches at the end of the step ending at `t`.
    fn drive(
        seconds: f64,
        at: impl Fn(f64) -> ((f64, f64), Motion, Option<Touch>),
    ) -> CollisionTracker {
        let mut tr = CollisionTracker::new(0.7);
        let n = (seconds / DT).round() as usize;
        for k in 1..=n {
            let t = k as f64 * DT;
            let ((x, y), m, touching) = at(t);
            let touches: Vec<Touch> = touching.into_iter().collect();
            tr.update(t, x, y, &m, &touches);
        }
        tr
    }

    fn moving(speed: f64, heading: f64, yaw_rate: f64) -> Motion {
        Motion {
            heading,
            speed,
            yaw_rate,
        }
    }

    /// True for the `width` seconds after each whole second from 1 s.
    fn each_second(t: f64, width: f64) -> bool {
        t >= 1.0 && t.fract() < width
    }

    #[test]
    fn one_continuous_contact_is_one_raw_contact() {
        // Contact for 0.5 s with a 0.1 s gap in the middle (scraping), then free, then again.
        let tr = drive(1.0, |t| {
            let touching = (t < 0.2) || (0.3..0.5).contains(&t) || t > 0.9;
            (
                (0.0, 0.0),
                moving(0.0, 0.0, 0.0),
                touching.then(|| touch(FRONT, 0)),
            )
        });
        assert_eq!(tr.contacts().len(), 2);
        assert_eq!(tr.tally().contacts, 2);
    }

    #[test]
    fn brushing_a_wall_every_second_without_slowing_is_scrapes() {
        // 20 s along a wall at 0.5 m/s, touching it for 50 ms each second, speed and heading
        // unchanged: 20 raw contacts, no event. Episodes restart every metre (two seconds).
        let tr = drive(20.5, |t| {
            (
                (0.5 * t, 0.0),
                moving(0.5, 0.0, 0.0),
                each_second(t, 0.05).then(|| touch(BodyPart::Frame, 4)),
            )
        });
        let tally = tr.tally();
        assert_eq!(tally.contacts, 20);
        assert_eq!(tally.events(), 0, "{tally:?}");
        assert_eq!(tally.scrapes, 10, "{tally:?}");
        assert!(tr
            .contacts()
            .iter()
            .all(|c| c.class == ContactClass::Scrape && c.speed_change.abs() < 1e-9));
    }

    #[test]
    fn a_frontal_stop_is_one_event() {
        let tr = drive(2.0, |t| {
            if t < 1.0 {
                ((t, 0.0), moving(1.0, 0.0, 0.0), None)
            } else {
                (
                    (1.0, 0.0),
                    moving(0.0, 0.0, 0.0),
                    (t < 1.2).then(|| touch(FRONT, 2)),
                )
            }
        });
        assert_eq!(tr.counts(), (1, 0, 0));
        assert_eq!(tr.tally().scrapes, 0);
        let c = tr.contacts()[0];
        assert_eq!(c.class, ContactClass::Event);
        assert_eq!(c.solid, 2);
        assert!((c.speed_before - 1.0).abs() < 1e-12 && (c.speed_change + 1.0).abs() < 1e-12);
        assert_eq!(tr.events()[0].t, c.t);
    }

    #[test]
    fn ten_bumps_into_one_obstacle_in_one_episode_are_one_event() {
        // The user walks into the wall at 0.6 m/s, is stopped, backs off and tries again every
        // second, all within 20 cm of the first bump.
        let tr = drive(10.9, |t| {
            let bumping = each_second(t, 0.05);
            let speed = if bumping { 0.0 } else { 0.6 };
            (
                (2.0 + 0.02 * t.fract(), 0.0),
                moving(speed, 0.0, 0.0),
                bumping.then(|| touch(FRONT, 5)),
            )
        });
        let tally = tr.tally();
        assert_eq!(tally.contacts, 10);
        assert_eq!((tally.events(), tally.scrapes), (1, 0), "{tally:?}");
        let classes: Vec<ContactClass> = tr.contacts().iter().map(|c| c.class).collect();
        assert_eq!(classes[0], ContactClass::Event);
        assert!(classes[1..].iter().all(|c| *c == ContactClass::Repeat));
    }

    #[test]
    fn two_obstacles_are_two_events() {
        let tr = drive(2.9, |t| {
            let bumping = each_second(t, 0.05);
            let solid = if t < 2.0 { 1 } else { 7 };
            let speed = if bumping { 0.0 } else { 0.6 };
            (
                (2.0, 0.0),
                moving(speed, 0.0, 0.0),
                bumping.then(|| touch(FRONT, solid)),
            )
        });
        assert_eq!(tr.tally().events(), 2);
        assert_eq!(tr.tally().contacts, 2);
        assert_ne!(tr.events()[0].episode, tr.events()[1].episode);
    }

    #[test]
    fn an_episode_ends_after_a_gap_or_a_metre() {
        let stop_at = |bumps: &'static [f64], place: fn(f64) -> f64| {
            drive(10.0, move |t| {
                let bumping = bumps.iter().any(|b| (*b..b + 0.05).contains(&t));
                let speed = if bumping { 0.0 } else { 0.6 };
                (
                    (place(t), 0.0),
                    moving(speed, 0.0, 0.0),
                    bumping.then(|| touch(FRONT, 3)),
                )
            })
        };
        // The same place, 2.5 s apart: one episode; 4 s apart (out of contact 3.95 s): two.
        assert_eq!(stop_at(&[1.0, 3.5], |_| 2.0).tally().events(), 1);
        assert_eq!(stop_at(&[1.0, 5.0], |_| 2.0).tally().events(), 2);
        // 1 s apart, but the second 1.2 m along the obstacle: two.
        assert_eq!(stop_at(&[1.0, 2.0], |t| 1.2 * t).tally().events(), 2);
        assert_eq!(stop_at(&[1.0, 2.0], |t| 0.5 * t).tally().events(), 1);
    }

    #[test]
    fn a_long_contact_measures_its_turn_over_the_window_only() {
        // Turning at 0.7 rad/s into a wall that then holds the walker still for 10 s: the turn it
        // was making is carried on for the 0.5 s window, not for the 10 s (that read 7 rad).
        let held = drive(12.0, |t| {
            let h = 0.7 * t.min(1.0);
            let speed = if t < 1.0 { 0.5 } else { 0.0 };
            (
                (0.5 * t.min(1.0), 0.0),
                moving(speed, h, if t < 1.0 { 0.7 } else { 0.0 }),
                (1.0..11.0).contains(&t).then(|| touch(FRONT, 0)),
            )
        });
        let c = &held.contacts()[0];
        assert!(
            (c.heading_change + 0.7 * EFFECT_WINDOW_S).abs() < 0.02,
            "{}",
            c.heading_change
        );
        // Headings either side of +-pi are a small turn, not a whole one.
        let across = drive(2.0, |t| {
            let h = std::f64::consts::PI - 0.05 + if t > 1.05 { 0.1 } else { 0.0 };
            (
                (0.5 * t, 0.0),
                moving(0.5, crate::geometry::wrap_angle(h), 0.0),
                (1.0..1.1).contains(&t).then(|| touch(FRONT, 0)),
            )
        });
        assert!((across.contacts()[0].heading_change - 0.1).abs() < 1e-6);
    }

    #[test]
    fn a_turn_beyond_the_turn_being_made_is_an_event() {
        // Walking on at 0.5 m/s, the contact swings the walker by 30 degrees in 0.3 s.
        let swung = drive(2.0, |t| {
            let turned = (t - 1.0).clamp(0.0, 0.3) / 0.3 * 30f64.to_radians();
            (
                (0.5 * t, 0.0),
                moving(0.5, turned, 0.0),
                (1.0..1.1).contains(&t).then(|| touch(FRONT, 0)),
            )
        });
        assert_eq!(swung.tally().events(), 1);
        assert!((swung.contacts()[0].heading_change - 30f64.to_radians()).abs() < 1e-6);
        // Already turning at 1 rad/s and turning on as before (29 degrees in the window, all of it
        // the turn it was making): a scrape.
        let turning = drive(2.0, |t| {
            (
                (0.5 * t, 0.0),
                moving(0.5, t, 1.0),
                (1.0..1.1).contains(&t).then(|| touch(FRONT, 0)),
            )
        });
        assert_eq!(
            turning.tally(),
            ContactTally {
                scrapes: 1,
                contacts: 1,
                ..Default::default()
            }
        );
    }

    #[test]
    fn stopping_a_walker_that_was_creeping_is_a_scrape() {
        let tr = drive(2.0, |t| {
            let touching = (1.0..1.1).contains(&t);
            let speed = if t < 1.0 { 0.05 } else { 0.0 };
            (
                (1.0, 0.0),
                moving(speed, 0.0, 0.0),
                touching.then(|| touch(FRONT, 0)),
            )
        });
        assert_eq!(tr.tally().events(), 0);
        assert_eq!(tr.tally().scrapes, 1);
    }

    #[test]
    fn a_wheel_then_the_frame_on_one_obstacle_is_one_wheel_event() {
        // The first impeding contact decides the category.
        let tr = drive(2.9, |t| {
            let bumping = each_second(t, 0.05);
            let part = if t < 2.0 {
                BodyPart::RearWheelLeft
            } else {
                FRONT
            };
            let speed = if bumping { 0.0 } else { 0.6 };
            (
                (2.0, 0.0),
                moving(speed, 0.0, 0.0),
                bumping.then(|| touch(part, 9)),
            )
        });
        assert_eq!(tr.counts(), (0, 0, 1));
        assert_eq!(tr.contacts()[1].category, CollisionCategory::Front);
        assert_eq!(tr.contacts()[1].class, ContactClass::Repeat);
    }
}
