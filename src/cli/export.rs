//! `rollator export`: writes recorded datasets in other tools' formats.

use crate::cli::args::{named, ConfigArg};
use anyhow::{Context, Result};
use rollator::config::{ControllerKind, LocalizerKind};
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
    /// An MCAP file for Foxglove: the recording (truth, depth and colour images, brake commands,
    /// landmarks, collisions) and its replay through the pipeline (estimated pose, obstacle
    /// points, the map, the commands it sends), on the recording's clock.
    Mcap(McapArgs),
}

#[derive(Debug, clap::Args)]
#[group(id = "source", required = true, multiple = false)]
pub struct McapArgs {
    /// A recorded dataset directory.
    #[arg(long, group = "source")]
    pub dataset: Option<PathBuf>,
    /// A `rollator run` directory (a recording with its collisions.txt and summary.json).
    #[arg(long, group = "source")]
    pub run: Option<PathBuf>,
    /// The braking controller of the replay; the configuration's when not given.
    #[arg(long, value_enum)]
    pub controller: Option<ControllerKind>,
    /// The localizer of the replay; the configuration's when not given.
    #[arg(long, value_parser = named::<LocalizerKind>("localizer"))]
    pub localizer: Option<LocalizerKind>,
    /// Seconds between two snapshots of the map.
    #[arg(long, default_value_t = 1.0)]
    pub map_period: f64,
    #[command(flatten)]
    pub config: ConfigArg,
    /// The MCAP file to write.
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run_export(args: &ExportArgs) -> Result<()> {
    match &args.command {
        ExportCommand::Fakenect { dataset, out } => fakenect(dataset, out),
        ExportCommand::Mcap(a) => mcap(a),
    }
}

fn mcap(args: &McapArgs) -> Result<()> {
    use rollator::dataset::Dataset;
    let dir = match (&args.dataset, &args.run) {
        (Some(d), None) => d.clone(),
        (None, Some(r)) => {
            anyhow::ensure!(
                r.join("summary.json").is_file() && r.join("dataset.toml").is_file(),
                "{}: not a recorded `rollator run` directory (expected its dataset.toml and summary.json; a run with --no-record leaves no recording)",
                r.display()
            );
            r.clone()
        }
        _ => unreachable!("clap requires exactly one of --dataset and --run"),
    };
    anyhow::ensure!(
        args.map_period.is_finite() && args.map_period > 0.0,
        "--map-period {}: expected a positive number of seconds",
        args.map_period
    );
    let (config, fallback, _) =
        crate::cli::run::run_config(&args.config, args.controller, args.localizer)?;
    let dataset = Dataset::open(&dir).with_context(|| format!("opening {}", dir.display()))?;
    let calibration = crate::cli::run::dataset_calibration(&dataset, fallback)?;
    let pipeline = rollator::pipeline::Pipeline::new(
        &config,
        &calibration,
        rollator::runs::replay::replay_start(&dataset),
    )?;
    let tags = rollator::pipeline::TagStage::for_config(
        &config,
        &calibration,
        rollator::pipeline::Handoff::NextFrame,
    )?;
    let bar = crate::cli::bar_with("exporting [{bar:40}] {pos}/{len} frames ({elapsed})");
    let clock = std::time::Instant::now();
    let s = rollator::runs::mcap_export::export_mcap(
        &dataset,
        pipeline,
        tags,
        config.control.controller.name(),
        args.map_period,
        &args.out,
        &crate::cli::Bar(bar.clone()),
    )?;
    bar.finish_and_clear();
    println!(
        "wrote {}: {:.1} MB, {:.2}-{:.2} s, in {:.1} s",
        args.out.display(),
        s.bytes as f64 / 1e6,
        s.start_s,
        s.end_s,
        clock.elapsed().as_secs_f64()
    );
    for (topic, n) in &s.messages {
        println!("  {topic:<18} {n} messages");
    }
    println!(
        "open it in Foxglove: File > Open local file (docs/EXPERIMENTS.md, \"Runs in Foxglove\")"
    );
    Ok(())
}

#[cfg(feature = "kinect")]
fn fakenect(dataset: &std::path::Path, out: &std::path::Path) -> Result<()> {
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
fn fakenect(dataset: &std::path::Path, out: &std::path::Path) -> Result<()> {
    anyhow::bail!(
        "cannot export {} to {}: this rollator was built without the `kinect` feature (cargo build --features kinect)",
        dataset.display(),
        out.display()
    )
}
