//! rollator: an intelligent walker from an ordinary rollator.
//!
//! A forward Kinect maps the room, rear-wheel encoders track motion, and two magnetic particle
//! brakes steer the user around obstacles. This crate holds every part: the calibration and
//! configuration ([`config`]), the data that flows ([`sensors`]), recorded datasets ([`dataset`]),
//! obstacle extraction from depth ([`perception`]), the occupancy grid ([`map`]), AprilTag
//! bitmaps ([`landmarks`]), localization ([`localize`]), drift evaluation ([`eval`]), importers
//! ([`import`]), plots ([`plot`]) and the simulator of walker, room, user and Kinect ([`sim`]).
//!
//! Units are SI throughout. World frame: x forward at start, y left, z up, heading
//! counter-clockwise. Camera frames: z forward, x right, y down. A transform `a_from_b` maps
//! coordinates in frame `b` to frame `a`.

pub mod calibrate;
pub mod config;
pub mod control;
pub mod dataset;
pub mod deploy;
pub mod dynamics;
pub mod eval;
pub mod experiment;
pub mod geometry;
pub mod hw;
pub mod import;
pub mod landmarks;
pub mod localize;
pub mod map;
pub mod perception;
pub mod pipeline;
pub mod plot;
pub mod progress;
pub mod runs;
pub mod sensors;
pub mod sim;
