//! Simulation: stand-ins for the walker, the room and the user.
//!
//! For now a kinematic generator: a walker that follows a route of straight lines and arcs
//! exactly, with encoders that count its wheels' rotation with quantisation and a little noise.

pub mod kinect;
pub mod kinematic;
pub mod scene;
