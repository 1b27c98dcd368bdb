//! Recorded datasets: a TUM RGB-D compatible directory plus the walker's own streams.
//! See `datasets/README.md` for the format.

mod error;
pub mod tum;

pub use error::DatasetError;
pub use tum::{
    parse_tum_trajectory, read_tum_trajectory, tum_line, write_tum_trajectory, Trajectory,
};
