//! `rollator reproduce`: simulates the shipped corner recording again from the settings stored in
//! its dataset.toml, checks it is the same recording, and evaluates dead reckoning on it.

use crate::cli::args::ConfigArg;
use crate::cli::eval_cmd::{run_eval, EvalArgs};
use crate::cli::simulate::settings_from_dataset_toml;
use crate::cli::traj::AlignArg;
use anyhow::{Context, Result};
use rollator::runs::record::record;
use std::path::PathBuf;

/// The shipped recording the demo reproduces.
pub const SHIPPED: &str = "datasets/corner-dusty";

#[derive(Debug, clap::Args)]
pub struct ReproduceArgs {
    /// Where to write the fresh recording and its evaluation.
    #[arg(long, default_value = "out/reproduce")]
    pub out: PathBuf,
    /// The recording whose [simulation] settings are replayed.
    #[arg(long, default_value = SHIPPED)]
    pub dataset: PathBuf,
    #[command(flatten)]
    pub config: ConfigArg,
}

pub fn run_reproduce(args: &ReproduceArgs) -> Result<()> {
    let settings = settings_from_dataset_toml(&args.dataset.join("dataset.toml"))?;
    let (config, _) = args.config.load()?;
    println!(
        "simulating {} with the {} user on the {} floor (seed {}), depth at {} Hz, RGB at {} Hz",
        settings.world,
        settings.user.name,
        match settings.floor {
            rollator::sim::simulator::Floor::Clean => "clean",
            rollator::sim::simulator::Floor::Dusty => "dusty",
        },
        settings.seed,
        settings.frame_rate_hz,
        settings.rgb_rate_hz
    );
    let bar = crate::cli::run::progress_bar("simulating");
    let recording = args.out.join("recording");
    let summary = record(
        &settings,
        &config.calibration,
        &recording,
        true,
        &crate::cli::Bar(bar.clone()),
    )?;
    bar.finish_and_clear();
    println!(
        "recorded  {}: {:.1} s, {:.1} m, {} depth + {} RGB frames; collision events {} front, {} side, {} wheel; {} scrapes; {} raw contacts",
        recording.display(),
        summary.duration_s,
        summary.distance_m,
        summary.depth_frames,
        summary.rgb_frames,
        summary.collisions_front,
        summary.collisions_side,
        summary.collisions_wheel,
        summary.scrapes,
        summary.contacts
    );
    // The shipped recording is what this simulator makes from those settings.
    let same = [
        "encoders.txt",
        "groundtruth.txt",
        "depth.txt",
        "rgb.txt",
        "collisions.txt",
    ]
    .iter()
    .all(|f| {
        let a = std::fs::read(args.dataset.join(f));
        let b = std::fs::read(recording.join(f));
        matches!((a, b), (Ok(a), Ok(b)) if a == b)
    });
    println!(
        "compared  with {}: {}",
        args.dataset.display(),
        if same {
            "identical streams"
        } else {
            "DIFFERENT (the simulator or the calibration changed since it was recorded)"
        }
    );
    run_eval(&EvalArgs {
        dataset: recording.clone(),
        config: args.config.clone(),
        localizer: None,
        out: Some(args.out.join("eval")),
        align: AlignArg::None,
        json: false,
    })
    .context("evaluating the recording")?;
    println!(
        "pictures  {}, {}",
        recording.join("path.png").display(),
        args.out.join("eval/trajectory.png").display()
    );
    Ok(())
}
