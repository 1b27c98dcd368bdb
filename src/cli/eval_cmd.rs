//! `rollator eval`: runs localizers over a recorded dataset and reports their drift.

use crate::cli::args::{named, ConfigArg, LocalizerChoice, WithConfig};
use crate::cli::traj::AlignArg;
use anyhow::{Context, Result};
use nalgebra::Vector2;
use rollator::config::LocalizerKind;
use rollator::dataset::Dataset;
use rollator::eval::report::{
    metrics, metrics_table, odometry_source, plot_errors_over_time, plot_runs, resolve_odometry,
    run_localizer, walker_ground_truth, EvalOptions, OdometrySource,
};
use rollator::landmarks::MeasurementNoise;
use rollator::localize::{build_localizer, LocalizerSetup};
use rollator::runs::evaluate::{localizer_run, DRAGGED_TOLERANCE_M};
use rollator::runs::{write_dragged_picture, DraggedScene};
use rollator::sim::world::OccupancyTruth;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct EvalArgs {
    /// The recorded dataset (a directory with encoders.txt or velocity.txt and rear-axle ground
    /// truth).
    #[arg(long)]
    pub dataset: PathBuf,
    #[command(flatten)]
    pub config: ConfigArg,
    /// Localizer to run, or `all`; the configuration's [localizer] kind when not given.
    #[arg(long, value_parser = named::<LocalizerChoice>("localizer"))]
    pub localizer: Option<LocalizerChoice>,
    /// Output directory; DATASET/eval when not given.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Alignment before the ATE (the localizer starts at the true pose, so none is needed).
    #[arg(long, value_enum, default_value = "none")]
    pub align: AlignArg,
    /// Print the metrics as JSON on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
}

pub fn run_eval(args: &EvalArgs) -> Result<()> {
    let (config, origin) = args.config.load()?;
    let kinds: Vec<LocalizerKind> = args
        .localizer
        .map_or(vec![config.run.localizer.kind], LocalizerChoice::kinds);
    let dataset = Dataset::open(&args.dataset)?;
    let gt = walker_ground_truth(&dataset)?;
    let (odometry, source) = resolve_odometry(&dataset, &config.calibration)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| args.dataset.join("eval"));
    std::fs::create_dir_all(&out)
        .with_context(|| format!("{}: cannot create the output directory", out.display()))?;
    let e = &config.run.evaluation;
    let opts = EvalOptions {
        alignment: args.align.into(),
        max_diff: e.max_time_diff_s,
        offset: e.time_offset_s,
        rpe_delta_m: e.rpe_delta_m,
    };
    // With depth frames, each localizer runs inside the pipeline (it needs the frames' points
    // and tags, and its map can be scored); without, over the encoders and landmarks.txt.
    let through_pipeline = !dataset.depth_index().is_empty();
    let calibration = crate::cli::run::dataset_calibration(&dataset, config.calibration.clone())?;
    let truth = match dataset.dir().join("occupancy.txt") {
        f if f.exists() => Some(OccupancyTruth::read_text(&f)?),
        _ => None,
    };
    let field = truth.as_ref().map(|t| t.distance_field());
    let distance = |p: Vector2<f64>| {
        field
            .as_ref()
            .and_then(|f| f.distance_to_nearest_occupied(p.x, p.y))
    };
    let truth_cells = truth
        .as_ref()
        .map(|t| t.occupied_centres())
        .unwrap_or_default();
    let true_path: Vec<(f64, f64)> = gt
        .poses
        .iter()
        .map(|p| (p.translation.x, p.translation.y))
        .collect();
    let mut runs = Vec::new();
    let mut rows = Vec::new();
    let mut maps = Vec::new();
    for kind in kinds {
        let unit = if through_pipeline {
            "frames"
        } else if odometry_source(&dataset) == Some(OdometrySource::Velocity) {
            "velocity intervals"
        } else {
            "readings"
        };
        let bar = crate::cli::bar_with(&format!("{{msg:>16}} [{{bar:40}}] {{pos}}/{{len}} {unit}"))
            .with_message(kind.name());
        let run = if through_pipeline {
            let scored = field
                .is_some()
                .then_some(&distance as &dyn Fn(Vector2<f64>) -> Option<f64>);
            let (run, pipeline) = localizer_run(
                &dataset,
                &config.run,
                &calibration,
                kind,
                scored,
                &crate::cli::Bar(bar.clone()),
            )?;
            if truth.is_some() {
                let file = out.join(format!("map-{}.png", kind.name()));
                let estimate: Vec<(f64, f64)> = run
                    .estimate
                    .poses
                    .iter()
                    .map(|p| (p.translation.x, p.translation.y))
                    .collect();
                let title = format!(
                    "{}: map as built, {:.1} % of occupied cells dragged (red)",
                    kind.name(),
                    100.0 * run.map.map_or(0.0, |m| m.dragged_fraction)
                );
                write_dragged_picture(
                    &file,
                    &DraggedScene {
                        title: &title,
                        grid: pipeline.grid(),
                        truth_cells: &truth_cells,
                        distance_to_truth: &distance,
                        tolerance_m: DRAGGED_TOLERANCE_M,
                        estimate: &estimate,
                        truth: &true_path,
                    },
                )?;
                maps.push(file);
            }
            run
        } else {
            let setup = LocalizerSetup {
                tags: config.calibration.tags.as_ref(),
                measurement: MeasurementNoise::from_config(&config.run.landmarks),
                ..LocalizerSetup::new(&config.run.localizer, &odometry, config.run.seed)
            };
            let mut localizer = build_localizer(kind, &setup)?;
            run_localizer(
                &dataset,
                localizer.as_mut(),
                &odometry,
                &crate::cli::Bar(bar.clone()),
            )?
        };
        bar.finish_and_clear();
        let tum = out.join(format!("{}.tum", kind.name()));
        rollator::dataset::write_tum_trajectory(
            &tum,
            &run.estimate,
            &format!(
                "{} estimate of {} (rear-axle midpoint)",
                kind.name(),
                args.dataset.display()
            ),
        )?;
        rows.push(metrics(gt, &run, &opts)?);
        runs.push(run);
    }
    // Said, never silently used: a ground truth that does not cover an estimate, odometry gaps.
    for m in &rows {
        let c = &m.coverage;
        if c.partial() {
            eprintln!(
                "warning: the ground truth covers {:.0} % of {}'s estimate ({:.1}-{:.1} s of {:.1}-{:.1} s): every metric is over that span only",
                100.0 * c.fraction,
                m.localizer,
                c.evaluated_start_s,
                c.evaluated_end_s,
                c.estimate_start_s,
                c.estimate_end_s
            );
        }
    }
    for m in &rows {
        let c = &m.coverage;
        if c.ends_early() {
            eprintln!(
                "warning: {}'s estimate ends at {:.1} s, the ground truth goes on to {:.1} s (the odometry stopped): the rest of the walk is not evaluated",
                m.localizer, c.estimate_end_s, c.truth_end_s
            );
        }
    }
    let gaps = rollator::eval::report::odometry_gaps(&dataset);
    if gaps.count > 0 {
        eprintln!(
            "warning: the odometry has {} gap{} over {:.2} s (longest {:.2} s, {:.2} s in all): each is one long increment",
            gaps.count,
            if gaps.count == 1 { "" } else { "s" },
            gaps.threshold_s,
            gaps.longest_s,
            gaps.total_s
        );
    }
    // Each row names the configuration it was made with.
    let rows_written: Vec<WithConfig<_>> = rows
        .iter()
        .map(|inner| WithConfig {
            inner,
            config: &origin,
        })
        .collect();
    let value = if rows.len() == 1 && args.localizer != Some(LocalizerChoice::All) {
        serde_json::to_value(&rows_written[0])?
    } else {
        serde_json::to_value(&rows_written)?
    };
    let json = serde_json::to_string_pretty(&value)?;
    // The file without the wall-clock fields (those go to metrics.timing.json); stdout gets all.
    let metrics_file = out.join("metrics.json");
    crate::cli::timing::write_json(&metrics_file, &value)?;
    let plot_file = out.join("trajectory.png");
    let title = format!(
        "{}: estimate vs ground truth",
        dataset
            .config()
            .name
            .clone()
            .if_empty(&args.dataset.display().to_string())
    );
    plot_runs(&plot_file, &title, gt, &runs)?;
    let error_file = out.join("error.png");
    plot_errors_over_time(
        &error_file,
        &format!("{title}: error over time (unaligned)"),
        gt,
        &runs,
        opts.offset,
    )?;
    if args.json {
        println!("{json}");
    } else {
        // The pipeline reads the encoders only.
        let used = if through_pipeline {
            Some(OdometrySource::Encoders)
        } else {
            odometry_source(&dataset)
        };
        let odometry_used = match used {
            Some(OdometrySource::Encoders) => format!(
                "{} encoder readings, calibration from {source}",
                dataset.encoder_readings().len()
            ),
            Some(OdometrySource::Velocity) => format!(
                "{} velocity samples (velocity.txt), track {} m from {source}",
                dataset.velocities().len(),
                odometry.track_m
            ),
            None => "no odometry".to_string(),
        };
        println!("dataset   {} ({odometry_used})", args.dataset.display());
        print!("{}", metrics_table(&rows));
        if through_pipeline {
            println!(
                "          each localizer ran in the pipeline over {} depth frames; an update is a frame",
                dataset.depth_index().len()
            );
        }
        for m in &maps {
            println!("map       {}", m.display());
        }
        println!(
            "wrote     {}, {}, {}, {} (every localizer's error over time)",
            out.join("<localizer>.tum").display(),
            metrics_file.display(),
            plot_file.display(),
            error_file.display()
        );
    }
    Ok(())
}

trait IfEmpty {
    fn if_empty(self, other: &str) -> String;
}

impl IfEmpty for String {
    fn if_empty(self, other: &str) -> String {
        if self.is_empty() {
            other.to_string()
        } else {
            self
        }
    }
}
