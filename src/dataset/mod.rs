//! Recorded datasets: a TUM RGB-D compatible directory plus the walker's own streams.
//! See `datasets/README.md` for the format.
//!
//! [`Dataset::open`] reads and checks every text file up front (they are small) and decodes
//! images only as [`Dataset::records`] yields them; [`DatasetWriter`] writes the same layout;
//! [`validate`] additionally checks every image header; [`associate`] pairs streams by time.

mod associate;
mod config;
mod error;
mod image;
mod reader;
mod source;
mod storage;
mod text;
pub mod tum;
mod validate;
mod writer;

pub use associate::{associate, DEFAULT_MAX_DIFFERENCE};
pub use config::{
    DatasetConfig, GroundTruthBody, ImageSize, DATASET_TOML, DEFAULT_BRAKE_PWM_STEPS,
    DEFAULT_GROUNDTRUTH, TUM_DEPTH_SCALE,
};
pub use error::DatasetError;
pub use image::{decode_depth, decode_rgb, read_png_header, PngHeader};
pub use reader::{Dataset, DepthRef, ReadOptions, Record, Records, RgbRef, Stream, StreamSummary};
pub use source::DatasetSource;
pub use storage::{FileSystem, Storage};
pub use text::ImageEntry;
pub use tum::{
    parse_tum_as_recorded, parse_tum_trajectory, read_tum_as_recorded, read_tum_trajectory,
    tum_line, write_tum_trajectory, StampOrder, Trajectory,
};
pub use validate::{validate, ValidationReport};
pub use writer::{DatasetWriter, WriteStats, WriterOptions};

#[cfg(test)]
mod tests;
