//! `rollator import`: converts other recorders' formats into recorded datasets.

use anyhow::Result;
use rollator::import::optiodom;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct ImportArgs {
    #[command(subcommand)]
    pub command: ImportCommand,
}

#[derive(Debug, clap::Subcommand)]
pub enum ImportCommand {
    /// One run of the OptiOdom dataset (a differential-drive robot's wheel ticks with OptiTrack ground truth).
    Optiodom {
        /// The run's CSV (`<session>_run-NN.csv`).
        run_csv: PathBuf,
        /// The session's metadata CSV (`<session>_metadata.csv`).
        #[arg(long)]
        metadata: PathBuf,
        /// The dataset directory to write.
        #[arg(long)]
        out: PathBuf,
        /// Replace a dataset already in the output directory.
        #[arg(long)]
        overwrite: bool,
    },
}

pub fn run_import(args: &ImportArgs) -> Result<()> {
    let ImportCommand::Optiodom {
        run_csv,
        metadata,
        out,
        overwrite,
    } = &args.command;
    let run = optiodom::read_run(run_csv, metadata)?;
    let stats = optiodom::write_dataset(&run, out, *overwrite)?;
    println!(
        "wrote {}: {} encoder readings, {} ground-truth poses ({:.1} m), {:.1} counts per wheel revolution",
        out.display(),
        stats.encoders,
        stats.ground_truth,
        run.ground_truth.path_length(),
        run.odometry.counts_per_revolution
    );
    Ok(())
}
