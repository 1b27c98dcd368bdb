//! `rollator export`: writes recorded datasets in other tools' formats.

use anyhow::Result;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct ExportArgs {
    #[command(subcommand)]
    pub command: ExportCommand,
}

#[derive(Debug, clap::Subcommand)]
pub enum ExportCommand {
    /// A libfreenect fakenect dump (INDEX.txt, d-*.pgm, r-*.ppm, a-*.dump) to play a recording
    /// through the real Kinect driver: `FAKENECT_PATH=DUMP`. Needs `--features kinect`.
    Fakenect {
        /// The recorded dataset directory.
        #[arg(long)]
        dataset: PathBuf,
        /// The dump directory to write (must not hold an INDEX.txt yet).
        #[arg(long)]
        out: PathBuf,
    },
}

#[cfg(feature = "kinect")]
pub fn run_export(args: &ExportArgs) -> Result<()> {
    use anyhow::Context;
    let ExportCommand::Fakenect { dataset, out } = &args.command;
    let ds = rollator::dataset::Dataset::open(dataset)
        .with_context(|| format!("opening {}", dataset.display()))?;
    let s = rollator::hw::kinect::fakenect::write_dump(
        ds.samples(rollator::dataset::ReadOptions::default()),
        out,
    )?;
    println!(
        "wrote {}: {} depth, {} rgb, {} accelerometer records over {:.2} s; {} depth pixels without a return, {} clamped",
        out.display(),
        s.depth,
        s.rgb,
        s.accel,
        s.duration_s,
        s.no_return_px,
        s.clamped_px
    );
    Ok(())
}

#[cfg(not(feature = "kinect"))]
pub fn run_export(args: &ExportArgs) -> Result<()> {
    let ExportCommand::Fakenect { dataset, out } = &args.command;
    anyhow::bail!(
        "cannot export {} to {}: this rollator was built without the `kinect` feature (cargo build --features kinect)",
        dataset.display(),
        out.display()
    )
}
