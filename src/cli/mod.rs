//! The `rollator` command line: parse, call the library, report.

pub mod config_cmd;
pub mod dataset;
pub mod traj;
