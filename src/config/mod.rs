//! Configuration and calibration: serde schemas, range checks, and errors that name file, line and key.

mod calibration;
mod discover;
mod landmarks;
mod load;
mod localizer;
mod run;
mod tags;

pub use calibration::*;
pub use discover::{ConfigOrigin, CONFIG_FILE_NAME};
pub use landmarks::{LandmarkConfig, RegionConfig, TAG_FAMILIES};
pub use load::{
    line_of_key, load_toml, parse_toml, parse_toml_with, ConfigError, Problem, Validate, Validator,
};
pub use localizer::*;
pub use run::*;
pub use tags::{MappedTag, TagMap};
