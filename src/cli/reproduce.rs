//! `rollator reproduce`: simulates the shipped corner recording again from the settings stored in
//! its dataset.toml, checks it is the same recording, and evaluates dead reckoning on it.

use crate::cli::args::ConfigArg;
use crate::cli::eval_cmd::{run_eval, EvalArgs};
use crate::cli::simulate::settings_from_dataset_toml;
use crate::cli::traj::AlignArg;
use anyhow::{bail, Context, Result};
use rollator::runs::record::record;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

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
    // The shipped recording is what this simulator makes from those settings: every file of it,
    // images and all, but for the path picture (a drawing of groundtruth.txt).
    let differences = compare_recordings(&args.dataset, &recording)?;
    if differences.is_empty() {
        println!(
            "compared  with {}: identical, every file",
            args.dataset.display()
        );
    } else {
        println!(
            "compared  with {}: DIFFERENT in {} files (the simulator or the calibration changed since it was recorded):",
            args.dataset.display(),
            differences.len()
        );
        for d in differences.iter().take(10) {
            println!("          {d}");
        }
        if differences.len() > 10 {
            println!("          ... and {} more", differences.len() - 10);
        }
    }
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
    if !differences.is_empty() {
        bail!(
            "the fresh recording {} is not {}: {} files differ (first: {})",
            recording.display(),
            args.dataset.display(),
            differences.len(),
            differences[0]
        );
    }
    Ok(())
}

/// Files left out of the comparison: drawings of the data, not data.
const NOT_COMPARED: &[&str] = &["path.png"];

/// Every file that differs between two recordings (relative path and how), sorted.
fn compare_recordings(shipped: &Path, fresh: &Path) -> Result<Vec<String>> {
    let (a, b) = (files_under(shipped)?, files_under(fresh)?);
    let mut differences = Vec::new();
    for f in a.union(&b) {
        if NOT_COMPARED.iter().any(|n| Path::new(n) == f) {
            continue;
        }
        let shown = f.display();
        match (a.contains(f), b.contains(f)) {
            (true, false) => differences.push(format!("{shown}: missing from the fresh recording")),
            (false, true) => differences.push(format!("{shown}: not in {}", shipped.display())),
            _ => {
                let read = |root: &Path| {
                    let p = root.join(f);
                    std::fs::read(&p).with_context(|| format!("reading {}", p.display()))
                };
                if read(shipped)? != read(fresh)? {
                    differences.push(format!("{shown}: contents differ"));
                }
            }
        }
    }
    Ok(differences)
}

/// The relative paths of every file under `root`.
fn files_under(root: &Path) -> Result<BTreeSet<PathBuf>> {
    let mut files = BTreeSet::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        let entries =
            std::fs::read_dir(&dir).with_context(|| format!("listing {}", dir.display()))?;
        for e in entries {
            let path = e
                .with_context(|| format!("listing {}", dir.display()))?
                .path();
            if path.is_dir() {
                stack.push(path);
            } else if let Ok(relative) = path.strip_prefix(root) {
                files.insert(relative.to_path_buf());
            }
        }
    }
    Ok(files)
}
