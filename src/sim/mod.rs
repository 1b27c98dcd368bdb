//! Simulation: stand-ins for the walker, the room and the user.
//!
//! - `kinematic`: a walker that follows a route of straight lines and arcs exactly, with encoders
//!   that count its wheels' rotation with quantisation and a little noise.
//! - `walker`, `brakes`, `floor`, `encoders`: the walker's dynamics under handle forces and brake
//!   commands, with wheel-floor creep and skidding and quantised encoders (`docs/DYNAMICS.md`).
//! - `user`: the simulated user; `contact`: the walker's body parts and collision events.
//! - `scene`: the ray-casting seam between the world and the Kinect renderer; `world`: rooms,
//!   ray casting, collision queries, true occupancy.

pub mod brakes;
pub mod contact;
pub mod encoders;
pub mod floor;
pub mod inject;
pub mod kinect;
pub mod kinematic;
pub mod population;
pub mod scene;
pub mod simulator;
pub mod source;
pub mod user;
pub mod walker;
pub mod world;

pub use brakes::BrakeSim;
pub use encoders::{EncoderSim, EncoderSimError};
pub use floor::{FloorCondition, FloorError, Traction};
pub use walker::{
    AppliedHandleForces, DynamicsError, DynamicsParams, SteadyState, WalkerSim, WalkerState,
    WalkerStepReport, WheelReport, WheelState, DEFAULT_MAX_STEP_S,
};
