//! `rollator simulate`: records a simulated run (walker, room, user, Kinect) as a dataset.

use crate::cli::args::{ConfigArg, WalkArgs};
use anyhow::{Context, Result};
use rollator::config::Validate;
use rollator::runs::record::record;
use rollator::sim::kinect::MAX_DEPTH_DECIMATION;
use rollator::sim::simulator::SimSettings;
use std::path::{Path, PathBuf};

/// The longest walk of `rollator simulate` when no `--duration` is given, s.
const SIMULATE_DURATION_S: &str = "60";

#[derive(Debug, clap::Args)]
#[command(mut_arg("world", |a| a.default_value("corner")))]
#[command(mut_arg("duration", |a| a.default_value(SIMULATE_DURATION_S)))]
pub struct SimulateArgs {
    #[command(flatten)]
    pub walk: WalkArgs,
    /// Depth / RGB frames per second (the Kinect's 30 by default).
    #[arg(long)]
    pub frame_rate: Option<f64>,
    /// RGB frames per second (at most the frame rate; the frame rate by default).
    #[arg(long)]
    pub rgb_rate: Option<f64>,
    /// RGB sensor noise (standard deviation per channel, linear light; the renderer's 0.012 by default).
    #[arg(long)]
    pub rgb_noise: Option<f64>,
    /// Record no RGB images.
    #[arg(long)]
    pub no_rgb: bool,
    /// Record no depth images.
    #[arg(long)]
    pub no_depth: bool,
    /// Render only every K-th depth row and column, starting at the first (1..=64; 1, the
    /// default, renders every pixel). Frames stay 640x480 with the other pixels 0 (no return).
    /// For closed-loop trials whose perception decimates by the same K: nearly K^2 times cheaper.
    #[arg(long, value_name = "K", value_parser = clap::value_parser!(u32).range(1..=MAX_DEPTH_DECIMATION as i64))]
    pub depth_decimation: Option<u32>,
    /// Reproduce a recording: take every setting from this dataset.toml's [simulation] table.
    #[arg(long, conflicts_with_all = ["world", "user", "seed", "duration", "frame_rate", "rgb_rate", "rgb_noise", "depth_decimation"])]
    pub settings: Option<PathBuf>,
    #[command(flatten)]
    pub config: ConfigArg,
    /// The dataset directory to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace a dataset already in the output directory.
    #[arg(long)]
    pub overwrite: bool,
}

/// The [simulation] table of a recording's dataset.toml.
pub fn settings_from_dataset_toml(path: &Path) -> Result<SimSettings> {
    #[derive(serde::Deserialize)]
    struct Only {
        simulation: Option<toml::Value>,
    }
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let only: Only =
        toml::from_str(&text).with_context(|| format!("{}: not a dataset.toml", path.display()))?;
    let table = only
        .simulation
        .with_context(|| format!("{}: has no [simulation] table", path.display()))?;
    let settings: SimSettings = table
        .try_into()
        .with_context(|| format!("{}: key `simulation`", path.display()))?;
    let mut v = rollator::config::Validator::new();
    v.section("simulation", |v| {
        v.section("user", |v| settings.user.validate(v))
    });
    v.finish(path, &text)?;
    Ok(settings)
}

pub fn run_simulate(args: &SimulateArgs) -> Result<()> {
    let (config, _) = args.config.load()?;
    let settings = match &args.settings {
        Some(p) => settings_from_dataset_toml(p)?,
        None => {
            let mut s = args.walk.settings(
                SIMULATE_DURATION_S.parse()?,
                args.frame_rate
                    .unwrap_or(config.calibration.kinect.frame_rate_hz),
            )?;
            if let Some(r) = args.rgb_rate {
                s.rgb_rate_hz = r;
            }
            if let Some(n) = args.rgb_noise {
                s.rgb_noise_sigma = n;
            }
            if let Some(k) = args.depth_decimation {
                s.depth_decimation = k;
            }
            s.render_rgb = !args.no_rgb;
            s.render_depth = !args.no_depth;
            s
        }
    };
    let bar = crate::cli::run::progress_bar("simulating");
    let summary = record(
        &settings,
        &config.calibration,
        &args.out,
        args.overwrite,
        &crate::cli::Bar(bar.clone()),
    )?;
    bar.finish_and_clear();
    println!(
        "wrote {}: {:.1} s, {:.1} m walked{}, {} depth + {} RGB frames, {} encoder readings",
        args.out.display(),
        summary.duration_s,
        summary.distance_m,
        if summary.route_completed {
            ", route completed"
        } else {
            ", route not completed"
        },
        summary.depth_frames,
        summary.rgb_frames,
        summary.encoder_readings
    );
    println!(
        "collisions: {} front, {} side, {} wheel events; {} scrapes; {} raw contacts (collisions.txt)",
        summary.collisions_front,
        summary.collisions_side,
        summary.collisions_wheel,
        summary.scrapes,
        summary.contacts
    );
    Ok(())
}
