//! The `rollator` command line: parse, call the library, report.

pub mod dataset;
pub mod traj;
