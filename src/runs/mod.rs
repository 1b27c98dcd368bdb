//! Runs of the braking pipeline, above it: closed loop around the simulator, open loop over a
//! recording, localizers evaluated over a recording, a simulated walk recorded as a dataset, and
//! the pictures of their maps. The pipeline itself knows none of these; they meet it through
//! [`crate::sensors`] and [`crate::pipeline::drive`].

pub mod closed_loop;
pub mod evaluate;
mod picture;
pub mod record;
pub mod replay;

pub use picture::{write_dragged_picture, write_map_picture, DraggedScene, MapScene};
