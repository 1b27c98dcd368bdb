//! The walker's body as the world can touch it, and collision events as the thesis counted them
//! (Table 6.3: front, side, rear wheel), one event per continuous contact.

use crate::config::{KinectCalibration, WalkerCalibration};
use nalgebra::Vector2;
use serde::Serialize;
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, PartialOrd, Ord)]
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

/// Where a part touches the world, in the walker frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Touch {
    pub part: BodyPart,
    pub point: Vector2<f64>,
}

/// Classifies a set of simultaneous touches: a rear wheel wins (it is what catches a table leg
/// as the walker turns), then the front zone, else the side.
pub fn classify(touches: &[Touch], front_x: f64) -> Option<CollisionCategory> {
    if touches.is_empty() {
        return None;
    }
    if touches
        .iter()
        .any(|t| matches!(t.part, BodyPart::RearWheelLeft | BodyPart::RearWheelRight))
    {
        return Some(CollisionCategory::Wheel);
    }
    // The front zone: the last 10 cm of the frame and the castors, which lead the walker.
    let front = touches.iter().any(|t| {
        matches!(
            t.part,
            BodyPart::FrontCastorLeft | BodyPart::FrontCastorRight | BodyPart::Kinect
        ) || t.point.x >= front_x - 0.10
    });
    Some(if front {
        CollisionCategory::Front
    } else {
        CollisionCategory::Side
    })
}

/// One collision: when it started and where the walker was.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CollisionEvent {
    pub t: f64,
    pub category: CollisionCategory,
    pub x: f64,
    pub y: f64,
}

/// Turns per-step contact into events: a contact that continues (or breaks for less than the
/// debounce time, as a scraping wheel does) is one event.
#[derive(Debug, Clone)]
pub struct CollisionTracker {
    front_x: f64,
    debounce_s: f64,
    in_contact: bool,
    last_contact_t: f64,
    events: Vec<CollisionEvent>,
}

impl CollisionTracker {
    pub fn new(front_x: f64) -> Self {
        CollisionTracker {
            front_x,
            debounce_s: 0.3,
            in_contact: false,
            last_contact_t: f64::NEG_INFINITY,
            events: Vec::new(),
        }
    }

    /// Feeds one physics step's touches at time `t` with the walker at world point `(x, y)`.
    /// Returns the new event, if this step starts one.
    pub fn update(&mut self, t: f64, x: f64, y: f64, touches: &[Touch]) -> Option<CollisionEvent> {
        if touches.is_empty() {
            if self.in_contact && t - self.last_contact_t > self.debounce_s {
                self.in_contact = false;
            }
            return None;
        }
        self.last_contact_t = t;
        if self.in_contact {
            return None;
        }
        self.in_contact = true;
        let category = classify(touches, self.front_x)?;
        let e = CollisionEvent { t, category, x, y };
        self.events.push(e);
        Some(e)
    }

    pub fn events(&self) -> &[CollisionEvent] {
        &self.events
    }

    /// True while a contact (or its debounce) lasts.
    pub fn in_contact(&self) -> bool {
        self.in_contact
    }

    /// Event counts by category: (front, side, wheel).
    pub fn counts(&self) -> (usize, usize, usize) {
        let n = |c| self.events.iter().filter(|e| e.category == c).count();
        (
            n(CollisionCategory::Front),
            n(CollisionCategory::Side),
            n(CollisionCategory::Wheel),
        )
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

    #[test]
    fn one_continuous_contact_is_one_event() {
        let mut tr = CollisionTracker::new(0.7);
        let touch = [Touch {
            part: BodyPart::Frame,
            point: Vector2::new(0.69, 0.0),
        }];
        let mut n = 0;
        for k in 0..1000 {
            let t = k as f64 * 0.001;
            // Contact for 0.5 s with a 0.1 s gap in the middle (scraping), then free, then again.
            let touching = (t < 0.2) || (0.3..0.5).contains(&t) || t > 0.9;
            if tr
                .update(t, 0.0, 0.0, if touching { &touch } else { &[] })
                .is_some()
            {
                n += 1;
            }
        }
        assert_eq!(n, 2);
        assert_eq!(tr.counts(), (2, 0, 0));
    }
}
