//! `rollator calibrate tags`: the tag map from mapping runs (recordings mapped with FastSLAM, or
//! tags.toml files), merged into one tags.toml.

use crate::cli::args::{named, ConfigArg};
use crate::cli::map_cmd::{learn_map, mapping_kind, print_map, write_map};
use anyhow::{anyhow, bail, Result};
use rollator::calibrate::tag_survey::{merge, MergeOptions, SurveyRun};
use rollator::config::{load_toml, LocalizerKind, TagMap};
use serde_json::json;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct TagsArgs {
    /// Mapping runs: recorded datasets (mapped with FastSLAM here) or tags.toml files (from
    /// `rollator map save`, or a tape survey). The first one's frame is the merged map's.
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// Where to write the merged map.
    #[arg(long, default_value = "calibration/tags.toml")]
    pub out: PathBuf,
    /// Replace an existing map file.
    #[arg(long)]
    pub overwrite: bool,
    /// Do not move runs onto the first (they started from exactly the same spot).
    #[arg(long)]
    pub no_align: bool,
    #[command(flatten)]
    pub config: ConfigArg,
    /// fastslam1 or fastslam2, for mapping recordings.
    #[arg(long, default_value = "fastslam2", value_parser = named::<LocalizerKind>("localizer"))]
    pub localizer: LocalizerKind,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: &TagsArgs) -> Result<()> {
    if args.out.exists() && !args.overwrite {
        bail!(
            "{}: already exists; pass --overwrite to replace it",
            args.out.display()
        );
    }
    let kind = mapping_kind(args.localizer)?;
    let (loaded, _) = args.config.load()?;
    let mut runs = Vec::new();
    for path in &args.runs {
        let map: TagMap = if path.is_dir() {
            learn_map(path, &loaded, kind)?
        } else if path.is_file() {
            load_toml(path).map_err(|e| anyhow!("{e}"))?
        } else {
            bail!("{}: no such recording or tags.toml", path.display());
        };
        runs.push(SurveyRun {
            name: path.display().to_string(),
            map,
        });
    }
    let options = MergeOptions {
        align: !args.no_align,
        ..MergeOptions::default()
    };
    let survey = merge(&runs, options)?;
    write_map(&args.out, &survey.map, "rollator calibrate tags")?;
    if args.json {
        let tags: Vec<_> = survey
            .map
            .tag
            .iter()
            .zip(&survey.runs_per_tag)
            .map(|(t, runs)| {
                json!({"id": t.id, "position_m": t.position_m, "covariance_m2": t.covariance_m2,
                       "observations": t.observations, "runs": runs})
            })
            .collect();
        println!(
            "{}",
            serde_json::to_string_pretty(&json!({
                "out": args.out,
                "tags": tags,
                "alignments": survey.alignments,
                "rejections": survey.rejections,
            }))?
        );
        return Ok(());
    }
    for a in &survey.alignments {
        if a.moved {
            println!(
                "{}: moved onto the map by {:+.1} deg, ({:+.3}, {:+.3}) m over {} shared tags, residual {:.3} m rms",
                a.run,
                a.rotation_rad.to_degrees(),
                a.translation_m[0],
                a.translation_m[1],
                a.shared_tags,
                a.rms_m
            );
        } else {
            println!(
                "{}: not moved ({} shared tag(s)){}",
                a.run,
                a.shared_tags,
                if a.shared_tags >= 2 {
                    ""
                } else {
                    ": it is assumed to share the first run's start"
                }
            );
        }
    }
    for r in &survey.rejections {
        println!(
            "{}: tag {} rejected, {:.2} m from the others (chi2 {:.1}): moved, or misdetected",
            r.run, r.id, r.distance_m, r.chi2
        );
    }
    print_map(&survey.map);
    println!(
        "wrote {} ({} tags from {} runs, {} rejected)",
        args.out.display(),
        survey.map.tag.len(),
        runs.len(),
        survey.rejections.len()
    );
    Ok(())
}
