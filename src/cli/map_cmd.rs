//! `rollator map save`: learn the AprilTag map from a recording with FastSLAM (mapping mode) and
//! write it as `tags.toml`, for localization on a known map.

use crate::cli::args::{named, ConfigArg};
use anyhow::{bail, Context, Result};
use rollator::config::{FastSlamMode, LoadedConfig, LocalizerKind, MappedTag, TagMap};
use rollator::dataset::Dataset;
use rollator::eval::report::{resolve_odometry, run_localizer};
use rollator::landmarks::MeasurementNoise;
use rollator::localize::{build_localizer, LandmarkEstimate, LocalizerSetup};
use rollator::runs::replay::replay;
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct MapArgs {
    #[command(subcommand)]
    pub command: MapCommand,
}

#[derive(Debug, clap::Subcommand)]
pub enum MapCommand {
    /// Map the tags of a recording with FastSLAM and write them with their uncertainties.
    Save {
        /// The recorded dataset (RGB frames, or landmarks.txt, with odometry).
        #[arg(long)]
        dataset: PathBuf,
        #[command(flatten)]
        config: ConfigArg,
        /// fastslam1 or fastslam2.
        #[arg(long, default_value = "fastslam2", value_parser = named::<LocalizerKind>("localizer"))]
        localizer: LocalizerKind,
        /// Where to write the map.
        #[arg(long, default_value = "calibration/tags.toml")]
        out: PathBuf,
        /// Replace an existing map file.
        #[arg(long)]
        overwrite: bool,
    },
}

pub fn run_map(args: &MapArgs) -> Result<()> {
    match &args.command {
        MapCommand::Save {
            dataset,
            config,
            localizer,
            out,
            overwrite,
        } => save(dataset, config, *localizer, out, *overwrite),
    }
}

fn save(
    dir: &Path,
    config: &ConfigArg,
    localizer: LocalizerKind,
    out: &Path,
    overwrite: bool,
) -> Result<()> {
    let kind = mapping_kind(localizer)?;
    if out.exists() && !overwrite {
        bail!(
            "{}: already exists; pass --overwrite to replace it",
            out.display()
        );
    }
    let (loaded, _) = config.load()?;
    let map = learn_map(dir, &loaded, kind)?;
    write_map(out, &map, "rollator map save")?;
    print_map(&map);
    println!("wrote {} ({} tags)", out.display(), map.tag.len());
    Ok(())
}

/// The localizer, when it maps tags.
pub fn mapping_kind(localizer: LocalizerKind) -> Result<LocalizerKind> {
    if !localizer.uses_landmarks() {
        bail!(
            "`{}` does not map landmarks: expected fastslam1 or fastslam2",
            localizer.name()
        );
    }
    Ok(localizer)
}

/// The tags of a recording, learned by FastSLAM in mapping mode (its most likely particle).
pub fn learn_map(dir: &Path, loaded: &LoadedConfig, kind: LocalizerKind) -> Result<TagMap> {
    let mut run = loaded.run.clone();
    run.localizer.kind = kind;
    run.localizer.fastslam.mode = FastSlamMode::Mapping;
    let dataset = Dataset::open(dir)?;
    let bar = crate::cli::run::progress_bar("mapping");
    let landmarks: Vec<(u32, LandmarkEstimate)> = if !dataset.depth_index().is_empty() {
        let calibration =
            crate::cli::run::dataset_calibration(&dataset, loaded.calibration.clone())?;
        let r = replay(&dataset, &run, &calibration, &crate::cli::Bar(bar.clone()))?;
        r.pipeline.localizer().landmarks()
    } else {
        let (odometry, _) = resolve_odometry(&dataset, &loaded.calibration)?;
        let setup = LocalizerSetup {
            measurement: MeasurementNoise::from_config(&run.landmarks),
            ..LocalizerSetup::new(&run.localizer, &odometry, run.seed)
        };
        let mut l = build_localizer(kind, &setup)?;
        run_localizer(
            &dataset,
            l.as_mut(),
            &odometry,
            &crate::cli::Bar(bar.clone()),
        )?;
        l.landmarks()
    };
    bar.finish_and_clear();
    if landmarks.is_empty() {
        bail!(
            "{}: no landmark was seen, so there is no map to write (are there tags in view, and RGB frames or landmarks.txt?)",
            dir.display()
        );
    }
    Ok(TagMap {
        source: format!(
            "{} over {} (most likely particle)",
            kind.name(),
            dir.display()
        ),
        tag: landmarks
            .iter()
            .map(|(id, l)| MappedTag {
                id: *id,
                position_m: [l.mean.x, l.mean.y],
                covariance_m2: [
                    l.covariance[(0, 0)],
                    l.covariance[(0, 1)],
                    l.covariance[(1, 1)],
                ],
                observations: l.observations,
            })
            .collect(),
    })
}

/// Writes a tag map with a header saying what it is and how to use it.
pub fn write_map(out: &Path, map: &TagMap, by: &str) -> Result<()> {
    let text = format!(
        "# AprilTag map (world frame: x forward at the start, y left; metres). Written by `{by}`.\n\
         # Use it for localization on a known map: [calibration] tags = \"...\" and [localizer.fastslam] mode = \"localization\".\n{}",
        toml::to_string(map).context("serialising the tag map")?
    );
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("{}: cannot create the directory", parent.display()))?;
    }
    std::fs::write(out, text).with_context(|| format!("{}: cannot write", out.display()))
}

/// The map as a table.
pub fn print_map(map: &TagMap) {
    println!(
        "{:>4} {:>9} {:>9} {:>9} {:>6}",
        "id", "x [m]", "y [m]", "sd [m]", "seen"
    );
    for t in &map.tag {
        let sd = (0.5 * (t.covariance_m2[0] + t.covariance_m2[2])).sqrt();
        println!(
            "{:>4} {:>9.3} {:>9.3} {:>9.3} {:>6}",
            t.id, t.position_m[0], t.position_m[1], sd, t.observations
        );
    }
}
