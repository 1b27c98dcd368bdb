//! `rollator run` (the pipeline closed loop in the simulator) and `rollator replay` (the pipeline
//! open loop over a recording).

use crate::cli::args::{named, use_known_tags, ConfigArg, WalkArgs, WithConfig};
use anyhow::{anyhow, bail, Context, Result};
use rollator::config::{Calibration, ConfigOrigin, ControllerKind, LocalizerKind, RunConfig};
use rollator::dataset::Dataset;
use rollator::eval::ErrorStats;
use rollator::runs::closed_loop::{run_closed_loop_with_shadows, ClosedLoopRun, ClosedLoopSummary};
use rollator::runs::evaluate::DRAGGED_TOLERANCE_M;
use rollator::runs::record::Recording;
use rollator::runs::replay::{replay, write_commands};
use rollator::runs::{write_dragged_picture, write_map_picture, DraggedScene, MapScene};
use rollator::sim::simulator::Simulator;
use std::path::{Path, PathBuf};

/// The longest walk of `rollator run` when no `--duration` is given, s.
const RUN_DURATION_S: &str = "180";

#[derive(Debug, clap::Args)]
#[command(mut_arg("duration", |a| a.default_value(RUN_DURATION_S)))]
pub struct RunArgs {
    #[command(flatten)]
    pub walk: WalkArgs,
    /// The braking controller; the configuration's [control] controller when not given.
    #[arg(long, value_enum)]
    pub controller: Option<ControllerKind>,
    /// The localizer; the configuration's [localizer] kind when not given.
    #[arg(long, value_parser = named::<LocalizerKind>("localizer"))]
    pub localizer: Option<LocalizerKind>,
    /// Depth frames per second (the Kinect's 30 by default).
    #[arg(long)]
    pub frame_rate: Option<f64>,
    /// Also render and record RGB images (always on for a localizer on AprilTags).
    #[arg(long)]
    pub rgb: bool,
    /// Render and perceive only every k-th depth row and column (the fast trials use 4).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=64))]
    pub depth_decimation: u32,
    #[command(flatten)]
    pub config: ConfigArg,
    /// The directory to write: the recorded dataset (with brakes.txt), collisions.txt, pictures.
    #[arg(long)]
    pub out: PathBuf,
    /// Do not record the sensor streams (only the summary, collisions and pictures).
    #[arg(long)]
    pub no_record: bool,
    /// Replace what is already in the output directory.
    #[arg(long)]
    pub overwrite: bool,
    /// Also run these localizers on the same frames without letting them brake (comma
    /// separated), and score every localizer's path and map against the truth.
    #[arg(long, value_delimiter = ',', value_parser = named::<LocalizerKind>("localizer"))]
    pub shadow: Vec<LocalizerKind>,
    /// FastSLAM on a known tag map: `surveyed` (the world's tags, 1 cm) or a tags.toml.
    #[arg(long)]
    pub tags: Option<String>,
}

/// The run configuration of `--config` (or the one found, or the built-in) with the command
/// line's overrides, and where it came from.
pub fn run_config(
    config: &ConfigArg,
    controller: Option<ControllerKind>,
    localizer: Option<LocalizerKind>,
) -> Result<(RunConfig, Calibration, ConfigOrigin)> {
    let (loaded, origin) = config.load()?;
    let mut run = loaded.run;
    if let Some(c) = controller {
        run.control.controller = c;
    }
    if let Some(k) = localizer {
        run.localizer.kind = k;
    }
    Ok((run, loaded.calibration, origin))
}

/// A progress bar over simulated time (in tenths of a second).
pub fn progress_bar(what: &str) -> indicatif::ProgressBar {
    crate::cli::bar_with(&format!(
        "{what} [{{bar:40}}] {{pos}}/{{len}} x 0.1 s ({{elapsed}})"
    ))
}

pub fn run_run(args: &RunArgs) -> Result<()> {
    let (mut config, mut calibration, origin) =
        run_config(&args.config, args.controller, args.localizer)?;
    let mut settings = args.walk.settings(
        RUN_DURATION_S.parse()?,
        args.frame_rate.unwrap_or(calibration.kinect.frame_rate_hz),
    )?;
    // A localizer on AprilTags, braking or shadow, needs the colour frames.
    settings.render_rgb = args.rgb
        || config.localizer.kind.uses_landmarks()
        || args.shadow.iter().any(|k| k.uses_landmarks());
    settings.render_depth = true;
    settings.depth_decimation = args.depth_decimation;
    if let Some(t) = &args.tags {
        use_known_tags(t, &args.walk.world, &mut config, &mut calibration)?;
    }
    let shadows = &args.shadow;
    prepare_out(&args.out, args.overwrite)?;
    let bar = progress_bar("running");
    let label = format!(", {} braking", config.control.controller.name());
    let run = if args.no_record {
        run_closed_loop_with_shadows(
            settings,
            &config,
            &calibration,
            None,
            shadows,
            &crate::cli::Bar(bar.clone()),
        )?
    } else {
        let sim = Simulator::new(settings.clone(), &calibration)?;
        let mut rec = Recording::create(&sim, &calibration, &args.out, args.overwrite, &label)?;
        drop(sim);
        let run = run_closed_loop_with_shadows(
            settings,
            &config,
            &calibration,
            Some(&mut rec),
            shadows,
            &crate::cli::Bar(bar.clone()),
        )?;
        rec.finish(&run.sim)?;
        run
    };
    bar.finish_and_clear();
    if args.no_record {
        rollator::runs::record::write_collisions(&args.out.join("collisions.txt"), &run.contacts)?;
    }
    write_run_outputs(&args.out, &run, &origin)?;
    print_summary(&run.summary);
    if let (Some(tags), Some(d)) = (&run.tags, &run.detection) {
        print_tag_search(tags, d);
    }
    if !run.shadows.is_empty() {
        compare_localizers(&args.out, &run)?;
    }
    println!(
        "wrote {}: {}summary.json, collisions.txt, map.png (the pipeline's map at the end), timeline.png (speed, heading rate, duties, distance ahead and collisions over time){}",
        args.out.display(),
        if args.no_record {
            ""
        } else {
            "the dataset (brakes.txt: the commands sent), path.png, "
        },
        if run.strongest.is_some() {
            ", map-braking.png (at the strongest braking)"
        } else {
            ""
        }
    );
    Ok(())
}

/// Every localizer of a run with shadows against the truth: position RMSE over the frames and the
/// dragged share of its map, printed and drawn (`map-dragged-<localizer>.png`).
fn compare_localizers(out: &Path, run: &ClosedLoopRun) -> Result<()> {
    let world = run.sim.world();
    let occupancy = world.occupancy(
        rollator::sim::world::occupancy::DEFAULT_CELL_M,
        rollator::sim::world::occupancy::DEFAULT_BAND,
    )?;
    let field = occupancy.distance_field();
    let distance = |p: nalgebra::Vector2<f64>| field.distance_to_nearest_occupied(p.x, p.y);
    let truth_cells = occupancy.occupied_centres();
    let mut all = vec![(&run.pipeline, &run.track, "braking")];
    for s in &run.shadows {
        all.push((&s.pipeline, &s.track, "shadow"));
    }
    println!(
        "{:<16} {:>8} {:>9} {:>10}",
        "localizer", "role", "ATE [m]", "dragged %"
    );
    for (pipeline, track, role) in all {
        let name = pipeline.localizer().name();
        let errors: Vec<f64> = track
            .iter()
            .map(|p| (p.estimate.translation() - p.truth.translation()).norm())
            .collect();
        let ate = if errors.is_empty() {
            0.0
        } else {
            ErrorStats::from_errors(&errors)?.rmse
        };
        let q = rollator::eval::map_quality::map_quality(
            pipeline.grid(),
            distance,
            DRAGGED_TOLERANCE_M,
        );
        println!(
            "{name:<16} {role:>8} {ate:>9.3} {:>10.1}",
            100.0 * q.dragged_fraction
        );
        let estimate: Vec<(f64, f64)> =
            track.iter().map(|p| (p.estimate.x, p.estimate.y)).collect();
        let truth: Vec<(f64, f64)> = track.iter().map(|p| (p.truth.x, p.truth.y)).collect();
        let title = format!(
            "{name} ({role}): ATE {ate:.2} m, {:.1} % of the map's occupied cells dragged (red)",
            100.0 * q.dragged_fraction
        );
        write_dragged_picture(
            &out.join(format!("map-dragged-{name}.png")),
            &DraggedScene {
                title: &title,
                grid: pipeline.grid(),
                truth_cells: &truth_cells,
                distance_to_truth: &distance,
                tolerance_m: DRAGGED_TOLERANCE_M,
                estimate: &estimate,
                truth: &truth,
            },
        )?;
    }
    println!("wrote {}/map-dragged-<localizer>.png", out.display());
    Ok(())
}

fn prepare_out(out: &Path, overwrite: bool) -> Result<()> {
    if out.join("summary.json").exists() && !overwrite {
        bail!(
            "{}: holds a run already (summary.json); pass --overwrite to replace it",
            out.display()
        );
    }
    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create", out.display()))
}

/// summary.json and the map pictures of a closed-loop run.
pub fn write_run_outputs(out: &Path, run: &ClosedLoopRun, config: &ConfigOrigin) -> Result<()> {
    crate::cli::timing::write_json(
        &out.join("summary.json"),
        &WithConfig {
            inner: &run.summary,
            config,
        },
    )?;
    let truth: Vec<(f64, f64)> = run.track.iter().map(|p| (p.truth.x, p.truth.y)).collect();
    let estimate: Vec<(f64, f64)> = run
        .track
        .iter()
        .map(|p| (p.estimate.x, p.estimate.y))
        .collect();
    let s = &run.summary;
    let title = format!(
        "{}: {} braking, {} user, seed {} ({} collision events)",
        s.world,
        s.controller,
        s.user,
        s.seed,
        s.collisions()
    );
    let last = run.track.last().map(|p| p.estimate).unwrap_or_default();
    write_map_picture(
        &out.join("map.png"),
        &MapScene {
            title: &title,
            grid: run.pipeline.grid(),
            pose: last,
            view: run.pipeline.view(),
            space: run.pipeline.open_space(),
            estimate: &estimate,
            truth: &truth,
            collisions: &run.collisions,
        },
    )?;
    let moments: Vec<_> = run.track.iter().map(|p| p.moment).collect();
    rollator::runs::timeline::plot_timeline(
        &out.join("timeline.png"),
        &title,
        &moments,
        &run.collisions,
    )?;
    if let Some(snap) = &run.strongest {
        let c = snap.report.command;
        let d = snap.report.decision;
        let title = format!(
            "{} at t = {:.1} s: brakes L {:.0}% R {:.0}%, obstacle {} ahead, turn {}",
            s.controller,
            c.t,
            100.0 * c.left,
            100.0 * c.right,
            d.and_then(|d| d.front_distance_m)
                .map_or("none".to_string(), |m| format!("{m:.2} m")),
            d.map_or("-", |d| d.side.name())
        );
        let n = snap.track_len.min(estimate.len());
        write_map_picture(
            &out.join("map-braking.png"),
            &MapScene {
                title: &title,
                grid: &snap.grid,
                pose: snap.report.pose,
                view: run.pipeline.view(),
                space: &snap.space,
                estimate: &estimate[..n],
                truth: &truth[..n],
                collisions: &[],
            },
        )?;
    }
    Ok(())
}

pub fn print_summary(s: &ClosedLoopSummary) {
    println!(
        "{} braking, {} user on {} (seed {}), {} localizer: {:.1} s, {:.1} m, route {}",
        s.controller,
        s.user,
        s.world,
        s.seed,
        s.localizer,
        s.duration_s,
        s.distance_m,
        if s.route_completed {
            "completed"
        } else {
            "not completed"
        }
    );
    println!(
        "  collisions: {} front, {} side, {} wheel events ({} in all); {} scrapes; {} raw contacts",
        s.collisions_front,
        s.collisions_side,
        s.collisions_wheel,
        s.collisions(),
        s.scrapes,
        s.contacts
    );
    println!(
        "  {} frames, {} braking; fail-safe releases {}; pipeline step {:.2} ms mean, {:.2} ms max; {:.1}x real time",
        s.steps, s.braking_steps, s.faults.total(), s.step_ms_mean, s.step_ms_max, s.real_time_factor
    );
}

/// One line on the tag detector: what it accepted and how it searched the colour frames.
pub fn print_tag_search(
    tags: &rollator::landmarks::RejectionCounts,
    d: &rollator::pipeline::DetectionStats,
) {
    let s = &d.search;
    let per_region = s.region_pixels as f64 / s.region_frames.max(1) as f64;
    println!(
        "  tags: {} accepted, {} rejected in {} colour frames: {} searched whole, {} in predicted regions ({:.0} px each), {} with no mapped tag in view; {} lost; detector {:.2} ms a frame",
        tags.accepted,
        tags.rejected(),
        d.used,
        s.whole_frames,
        s.region_frames,
        per_region,
        s.idle_frames,
        s.lost,
        1e3 * d.detect_seconds / d.used.max(1) as f64
    );
}

#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// The recording to replay. The walker's calibration is the recording's own (its
    /// calibration/ directory) when it has one, else the configuration's.
    #[arg(long)]
    pub dataset: PathBuf,
    /// The braking controller; the configuration's [control] controller when not given.
    #[arg(long, value_enum)]
    pub controller: Option<ControllerKind>,
    /// The localizer; the configuration's [localizer] kind when not given.
    #[arg(long, value_parser = named::<LocalizerKind>("localizer"))]
    pub localizer: Option<LocalizerKind>,
    #[command(flatten)]
    pub config: ConfigArg,
    /// Where to write brakes.txt (the commands), summary.json and map.png.
    #[arg(long)]
    pub out: PathBuf,
}

/// The walker's calibration recorded with a dataset (or `fallback` when it has none); the tag
/// map is the installation's, from `fallback` (the run configuration's).
pub fn dataset_calibration(dataset: &Dataset, fallback: Calibration) -> Result<Calibration> {
    Ok(match dataset.calibration_dir() {
        Some(dir) => Calibration {
            tags: fallback.tags.clone(),
            ..Calibration::load(
                &rollator::config::CalibrationFiles {
                    walker: dir.join("walker.toml"),
                    encoders: dir.join("encoders.toml"),
                    kinect: dir.join("kinect.toml"),
                    brakes: dir.join("brakes.toml"),
                    tags: None,
                },
                Path::new(""),
            )
            .map_err(|e| anyhow!("{}", rollator::config::ConfigErrors(e)))?
        },
        None => fallback,
    })
}

pub fn run_replay(args: &ReplayArgs) -> Result<()> {
    let (config, fallback, origin) = run_config(&args.config, args.controller, args.localizer)?;
    let dataset = Dataset::open(&args.dataset)?;
    let calibration = dataset_calibration(&dataset, fallback)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("{}: cannot create", args.out.display()))?;
    let bar = crate::cli::bar_with("replaying [{bar:40}] {pos}/{len} frames ({elapsed})");
    let r = replay(
        &dataset,
        &config,
        &calibration,
        &crate::cli::Bar(bar.clone()),
    )?;
    bar.finish_and_clear();
    write_commands(
        &args.out.join("brakes.txt"),
        &r.commands,
        dataset.config().brake_pwm_steps,
    )?;
    crate::cli::timing::write_json(
        &args.out.join("summary.json"),
        &WithConfig {
            inner: &r.summary,
            config: &origin,
        },
    )?;
    let estimate: Vec<(f64, f64)> = r.estimate.iter().map(|(_, p)| (p.x, p.y)).collect();
    let truth: Vec<(f64, f64)> = r.truth.iter().map(|(_, p)| (p.x, p.y)).collect();
    let title = format!(
        "replay of {}: {} braking",
        args.dataset.display(),
        r.summary.controller
    );
    write_map_picture(
        &args.out.join("map.png"),
        &MapScene {
            title: &title,
            grid: r.pipeline.grid(),
            pose: r.estimate.last().map(|(_, p)| *p).unwrap_or_default(),
            view: r.pipeline.view(),
            space: r.pipeline.open_space(),
            estimate: &estimate,
            truth: &truth,
            collisions: &[],
        },
    )?;
    rollator::runs::timeline::plot_timeline(
        &args.out.join("timeline.png"),
        &title,
        &r.moments,
        &[],
    )?;
    let s = &r.summary;
    println!(
        "replayed {}: {} frames, {} braking ({} controller, {} localizer), fail-safe releases {}",
        s.dataset,
        s.frames,
        s.braking_frames,
        s.controller,
        s.localizer,
        s.faults.total()
    );
    if s.recorded_compared > 0 {
        println!(
            "  against the recorded commands: {} compared, {} differ by more than one PWM step",
            s.recorded_compared, s.recorded_differing
        );
    }
    println!(
        "wrote {}: brakes.txt, summary.json, map.png, timeline.png (speed, heading rate, duties, distance ahead over time)",
        args.out.display()
    );
    Ok(())
}
