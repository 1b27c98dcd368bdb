//! `rollator calibrate landmark-noise`: the tag range and bearing noise ([landmarks]) by maximum
//! likelihood from tags seen from known poses.

use super::toml_keys::{round_sig, set_keys};
use crate::cli::args::ConfigArg;
use anyhow::{anyhow, bail, Result};
use rollator::calibrate::landmark_noise::{fit, sightings, LandmarkNoiseFit, LandmarkNoiseOptions};
use rollator::config::{load_toml, LoadedConfig, TagMap};
use rollator::dataset::Dataset;
use rollator::eval::report::walker_ground_truth;
use rollator::landmarks::{MeasurementNoise, TagFrontEnd};
use rollator::progress::Progress;
use rollator::sensors::LandmarkObservation;
use rollator::sim::world::World;
use std::path::PathBuf;

/// The smallest range (m) or bearing (rad) sigma intercept written.
const MIN_INTERCEPT: f64 = 1e-4;

#[derive(Debug, clap::Args)]
pub struct LandmarkNoiseArgs {
    /// A recording with rear-axle ground truth and landmarks.txt, or RGB frames (the tags are
    /// then detected with [landmarks] and the dataset's Kinect calibration).
    #[arg(long)]
    pub dataset: PathBuf,
    /// The true tag positions (tags.toml); otherwise [calibration] tags, or the simulated
    /// world's tags for a simulated recording.
    #[arg(long, value_name = "FILE")]
    pub tags: Option<PathBuf>,
    #[command(flatten)]
    pub config: ConfigArg,
    /// Detect tags in every Nth RGB frame only (detection is the slow part).
    #[arg(long, default_value_t = 1)]
    pub every: usize,
    /// Update [landmarks] of this rollator.toml in place (comments kept).
    #[arg(long, value_name = "FILE")]
    pub write: Option<PathBuf>,
    /// Print the fit as JSON.
    #[arg(long)]
    pub json: bool,
}

/// The true tags: `--tags`, the configuration's map, or the simulated world's.
fn true_tags(
    args: &LandmarkNoiseArgs,
    dataset: &Dataset,
    config: &LoadedConfig,
) -> Result<(TagMap, String)> {
    if let Some(f) = &args.tags {
        return Ok((
            load_toml(f).map_err(|e| anyhow!("{e}"))?,
            f.display().to_string(),
        ));
    }
    if let Some(world) = dataset
        .config()
        .simulation
        .as_ref()
        .and_then(|s| s.get("world"))
        .and_then(|w| w.as_str())
    {
        let w = World::load(world)?;
        return Ok((w.surveyed_tags(0.0), format!("the simulated world {world}")));
    }
    if let Some(t) = &config.calibration.tags {
        return Ok((t.clone(), "[calibration] tags".into()));
    }
    bail!(
        "{}: no true tag positions: pass --tags FILE (a tags.toml), or set [calibration] tags",
        dataset.dir().display()
    )
}

/// The dataset's tag observations: landmarks.txt, or the tags detected in its RGB frames.
fn observations(
    args: &LandmarkNoiseArgs,
    dataset: &Dataset,
    config: &LoadedConfig,
) -> Result<(Vec<LandmarkObservation>, String)> {
    if !dataset.landmarks().is_empty() {
        return Ok((dataset.landmarks().to_vec(), "landmarks.txt".into()));
    }
    if dataset.rgb_index().is_empty() {
        bail!(
            "{}: no tag observations: neither landmarks.txt nor RGB frames",
            dataset.dir().display()
        );
    }
    let calibration = crate::cli::run::dataset_calibration(dataset, config.calibration.clone())?;
    let mut front = TagFrontEnd::new(&config.run.landmarks, &calibration.kinect)?;
    let pairs = dataset.associate_rgb_depth(0.02);
    let depth_of: std::collections::HashMap<usize, usize> = pairs.into_iter().collect();
    let every = args.every.max(1);
    let frames: Vec<usize> = (0..dataset.rgb_index().len()).step_by(every).collect();
    let bar = crate::cli::bar_with("detecting tags [{bar:40}] {pos}/{len} frames ({elapsed})");
    let progress = crate::cli::Bar(bar.clone());
    progress.set_length(frames.len() as u64);
    let mut out = Vec::new();
    for i in frames {
        progress.inc(1);
        let rgb = dataset.load_rgb(i)?;
        let depth = match depth_of.get(&i) {
            Some(&j) => Some(dataset.load_depth(j)?),
            None => None,
        };
        out.extend(front.observe(&rgb, depth.as_ref()).observations);
    }
    bar.finish_and_clear();
    Ok((
        out,
        format!(
            "detected in {} RGB frames (every {every})",
            dataset.rgb_index().len().div_ceil(every)
        ),
    ))
}

pub fn run(args: &LandmarkNoiseArgs) -> Result<()> {
    let (config, _) = args.config.load()?;
    let dataset = Dataset::open(&args.dataset)?;
    let name = dataset.dir().display().to_string();
    let truth = walker_ground_truth(&dataset)?;
    let (tags, tags_from) = true_tags(args, &dataset, &config)?;
    let (obs, obs_from) = observations(args, &dataset, &config)?;
    let options = LandmarkNoiseOptions::default();
    let (s, skipped) = sightings(&obs, truth, &tags, &options);
    let result = fit(&s, skipped, &options, &name)?;
    let current = MeasurementNoise::from_config(&config.run.landmarks);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&result)?);
    } else {
        println!("{name}: observations {obs_from}; true tags from {tags_from}");
        print_fit(&result, &current);
        if args.write.is_none() {
            println!("\n[landmarks]");
            for p in &result.parameters {
                println!("{} = {:?}", p.name, round_sig(p.value));
            }
        }
    }
    if let Some(file) = &args.write {
        // The intercepts must be positive in [landmarks] (a filter must not trust a near tag
        // absolutely): a fit on the boundary is written as the floor.
        let values: Vec<(&str, f64)> = result
            .parameters
            .iter()
            .map(|p| match p.name {
                "range_sigma_m" | "bearing_sigma_rad" if p.value < MIN_INTERCEPT => {
                    if !args.json {
                        println!(
                            "{} fitted at {:.1e}: written as {MIN_INTERCEPT:e} ([landmarks] needs it positive)",
                            p.name, p.value
                        );
                    }
                    (p.name, MIN_INTERCEPT)
                }
                _ => (p.name, p.value),
            })
            .collect();
        set_keys(file, &["landmarks"], &values).map_err(|e| anyhow!("{e:#}"))?;
        if !args.json {
            println!("wrote 4 keys of [landmarks] to {}", file.display());
        }
    }
    Ok(())
}

fn print_fit(f: &LandmarkNoiseFit, current: &MeasurementNoise) {
    println!(
        "{} observations of {} tags at {:.2}-{:.2} m ({})",
        f.observations, f.tags, f.min_range_m, f.max_range_m, f.skipped
    );
    println!(
        "{:<22} {:>10} {:>10} {:>25} {:>11}",
        "parameter", "fitted", "sd", "95% interval (profile)", "configured"
    );
    let cur = [
        current.range_sigma_m,
        current.range_sigma_per_m,
        current.bearing_sigma_rad,
        current.bearing_sigma_per_m,
    ];
    for (p, c) in f.parameters.iter().zip(cur) {
        println!(
            "{:<22} {:>10.5} {:>10} {:>25} {:>11.5}",
            p.name,
            p.value,
            p.sd.map_or("-".into(), |s| format!("{s:.5}")),
            format!("[{:.5}, {:.5}]", p.lower, p.upper),
            c
        );
    }
    let r = &f.residuals;
    println!(
        "mean range residual {:+.4} m (se {:.4}{}), slope on range {:+.4} m/m; mean bearing residual {:+.5} rad (se {:.5}{}); rms {:.4} m, {:.5} rad",
        r.mean_range_m,
        r.mean_range_se_m,
        if r.range_biased() { ", a bias: check the Kinect's mount height/offset or the depth scale" } else { "" },
        r.range_scale,
        r.mean_bearing_rad,
        r.mean_bearing_se_rad,
        if r.bearing_biased() { ", a bias: check the mount's yaw or a timing offset" } else { "" },
        r.rms_range_m,
        r.rms_bearing_rad
    );
}
