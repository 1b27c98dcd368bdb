//! The `rollator` command line: parse, call the library, report.

pub mod config_cmd;
pub mod dataset;
pub mod demo;
pub mod reproduce;
pub mod eval_cmd;
pub mod generate;
pub mod import_cmd;
pub mod run;
pub mod simulate;
pub mod traj;
pub mod world;
