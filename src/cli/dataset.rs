//! `rollator dataset check DIR` and `rollator dataset info DIR`.

use anyhow::Context;
use rollator::dataset::{validate, Dataset, StreamSummary, DEFAULT_MAX_DIFFERENCE};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct DatasetArgs {
    #[command(subcommand)]
    pub command: DatasetCommand,
}

#[derive(Debug, clap::Subcommand)]
pub enum DatasetCommand {
    /// Fully validate a dataset: every text file and every image header (size, bit depth).
    Check {
        /// The dataset directory.
        dir: PathBuf,
    },
    /// Show the streams of a dataset: counts, time spans, rates.
    Info {
        /// The dataset directory.
        dir: PathBuf,
    },
}

pub fn run_dataset(args: &DatasetArgs) -> anyhow::Result<()> {
    match &args.command {
        DatasetCommand::Check { dir } => {
            let report =
                validate(dir).with_context(|| format!("{} is not valid", dir.display()))?;
            println!("{}: valid", dir.display());
            print_streams(&report.streams);
            if let Some((a, b)) = report.time_span {
                println!("time span: {a:.6} .. {b:.6} ({:.3} s)", b - a);
            }
            for (name, size) in [("rgb", report.rgb_size), ("depth", report.depth_size)] {
                if let Some(s) = size {
                    println!("{name} images: {}x{}", s.width, s.height);
                }
            }
            println!("image headers checked: {}", report.images_checked);
            Ok(())
        }
        DatasetCommand::Info { dir } => {
            let ds = Dataset::open(dir)?;
            let c = ds.config();
            println!("{}", dir.display());
            if ds.has_config_file() {
                if !c.name.is_empty() {
                    println!("name: {}", c.name);
                }
                if !c.notes.is_empty() {
                    println!("notes: {}", c.notes.trim());
                }
            } else {
                println!("no dataset.toml (plain TUM sequence: defaults)");
            }
            println!(
                "depth scale: {} units/m; ground truth of: {:?}; odometry calibration: {}",
                c.depth_scale,
                c.groundtruth_body,
                if c.odometry.is_some() { "yes" } else { "no" }
            );
            print_streams(&ds.summary());
            if let Some((a, b)) = ds.time_span() {
                println!("time span: {a:.6} .. {b:.6} ({:.3} s)", b - a);
            }
            if !ds.rgb_index().is_empty() && !ds.depth_index().is_empty() {
                let pairs = ds.associate_rgb_depth(DEFAULT_MAX_DIFFERENCE);
                println!(
                    "rgb-depth pairs within {} s: {} of {} rgb / {} depth",
                    DEFAULT_MAX_DIFFERENCE,
                    pairs.len(),
                    ds.rgb_index().len(),
                    ds.depth_index().len()
                );
            }
            Ok(())
        }
    }
}

fn print_streams(streams: &[StreamSummary]) {
    println!(
        "{:<14} {:>8} {:>12} {:>10}  file",
        "stream", "count", "duration s", "rate Hz"
    );
    for s in streams {
        let rate = s
            .rate_hz()
            .map_or_else(|| "-".to_string(), |r| format!("{r:.2}"));
        let file = s.file.file_name().map_or_else(
            || s.file.display().to_string(),
            |f| f.to_string_lossy().into(),
        );
        println!(
            "{:<14} {:>8} {:>12.3} {:>10}  {file}",
            s.stream.name(),
            s.count,
            s.duration(),
            rate
        );
    }
}
