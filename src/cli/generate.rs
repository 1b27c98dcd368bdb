//! `rollator generate`: synthetic recordings.

use anyhow::Result;
use rollator::config::{Calibration, OdometryCalibration};
use rollator::sim::kinematic::{write_dataset, KinematicSpec};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct GenerateArgs {
    #[command(subcommand)]
    pub command: GenerateCommand,
}

#[derive(Debug, clap::Subcommand)]
pub enum GenerateCommand {
    /// A walker following a loop of lines and arcs exactly, with quantised, slightly noisy encoders
    /// (the recording in datasets/kinematic-loop).
    Kinematic {
        /// The dataset directory to write.
        #[arg(long)]
        out: PathBuf,
        /// Seed of the encoder noise.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Replace a dataset already in the output directory.
        #[arg(long)]
        overwrite: bool,
    },
}

pub fn run_generate(args: &GenerateArgs) -> Result<()> {
    let GenerateCommand::Kinematic {
        out,
        seed,
        overwrite,
    } = &args.command;
    let calibration = Calibration::builtin();
    let odometry = OdometryCalibration::from_walker(&calibration.walker, &calibration.encoders);
    let spec = KinematicSpec {
        seed: *seed,
        ..KinematicSpec::default_loop()
    };
    let stats = write_dataset(out, &spec, &odometry, *overwrite)?;
    println!(
        "wrote {}: {} encoder readings and {} ground-truth poses over {:.1} m",
        out.display(),
        stats.encoders,
        stats.ground_truth,
        spec.route_length()
    );
    Ok(())
}
