//! Runs of the braking pipeline, above it: closed loop around the simulator, open loop over a
//! recording, localizers evaluated over a recording, a simulated walk recorded as a dataset, the
//! pictures of their maps, and calibration measurements simulated for the fits. The pipeline itself knows none of these; they meet it through
//! [`crate::sensors`] and [`crate::pipeline::drive`].

pub mod calibration;
pub mod closed_loop;
pub mod evaluate;
pub mod mcap_export;
mod picture;
pub mod record;
pub mod replay;
pub mod soak;
pub mod timeline;
pub mod wall_clock;

pub use picture::{write_dragged_picture, write_map_picture, DraggedScene, MapScene};
