//! `rollator config check FILE`: reports every problem of a configuration or calibration file.

use anyhow::{bail, Result};
use rollator::config::{
    load_toml, BrakeCalibration, EncoderCalibration, KinectCalibration, LoadedConfig,
    OdometryCalibration, WalkerCalibration,
};
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct ConfigArgs {
    #[command(subcommand)]
    pub command: ConfigCommand,
}

#[derive(Debug, clap::Subcommand)]
pub enum ConfigCommand {
    /// Checks a file: rollator.toml (and every calibration file it names), or one calibration file.
    Check {
        /// The file to check.
        file: PathBuf,
        /// What the file is; by default guessed from its name (walker.toml, encoders.toml,
        /// kinect.toml, brakes.toml, odometry.toml; anything else is a run configuration).
        #[arg(long, value_enum)]
        kind: Option<ConfigKind>,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ConfigKind {
    Run,
    Walker,
    Encoders,
    Kinect,
    Brakes,
    Odometry,
}

fn guess_kind(file: &Path) -> ConfigKind {
    match file.file_name().and_then(|n| n.to_str()) {
        Some("walker.toml") => ConfigKind::Walker,
        Some("encoders.toml") => ConfigKind::Encoders,
        Some("kinect.toml") => ConfigKind::Kinect,
        Some("brakes.toml") => ConfigKind::Brakes,
        Some("odometry.toml") => ConfigKind::Odometry,
        _ => ConfigKind::Run,
    }
}

pub fn run_config(args: &ConfigArgs) -> Result<()> {
    let ConfigCommand::Check { file, kind } = &args.command;
    let kind = kind.unwrap_or_else(|| guess_kind(file));
    let outcome: Result<String, String> = match kind {
        ConfigKind::Run => LoadedConfig::load(file)
            .map(|c| {
                format!(
                    "run configuration with localizer `{}`, controller `{}`, and 4 calibration files",
                    c.run.localizer.kind.name(),
                    c.run.control.controller.name()
                )
            })
            .map_err(|e| e.to_string()),
        ConfigKind::Walker => load_toml::<WalkerCalibration>(file).map(|_| "walker calibration".into()).map_err(|e| e.to_string()),
        ConfigKind::Encoders => {
            load_toml::<EncoderCalibration>(file).map(|_| "encoder calibration".into()).map_err(|e| e.to_string())
        }
        ConfigKind::Kinect => load_toml::<KinectCalibration>(file).map(|_| "Kinect calibration".into()).map_err(|e| e.to_string()),
        ConfigKind::Brakes => load_toml::<BrakeCalibration>(file).map(|_| "brake calibration".into()).map_err(|e| e.to_string()),
        ConfigKind::Odometry => {
            load_toml::<OdometryCalibration>(file).map(|_| "odometry calibration".into()).map_err(|e| e.to_string())
        }
    };
    match outcome {
        Ok(what) => {
            println!("{}: ok ({what})", file.display());
            Ok(())
        }
        Err(problems) => {
            eprintln!("{problems}");
            bail!("{} has problems", file.display())
        }
    }
}
