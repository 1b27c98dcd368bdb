//! `rollator demo`: the README's main job. A vision-impaired user walks the obstacle course three
//! times, with the same seed: unbraked (the manual baseline), with the thesis's open-loop braking
//! and with the predictive law, the braking pipeline closed around the simulator. Prints a summary, writes pictures.

use crate::cli::args::{user_profile, ConfigArg};
use crate::cli::run::{print_summary, write_run_outputs};
use anyhow::{Context, Result};
use rollator::config::ControllerKind;
use rollator::experiment::{run_trials_whole, Trial};
use rollator::progress::Progress;
use rollator::runs::closed_loop::ClosedLoopRun;
use rollator::sim::simulator::Floor;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Where to write each run's summary and pictures, and the comparison.
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
    /// The user (the thesis's goggled users by default).
    #[arg(long, default_value = "impaired")]
    pub user: String,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Longest simulated time of each walk (the route takes about 90 s).
    #[arg(long, default_value_t = 150.0)]
    pub duration: f64,
    #[command(flatten)]
    pub config: ConfigArg,
}

const CONTROLLERS: [ControllerKind; 3] = [
    ControllerKind::None,
    ControllerKind::OpenLoop,
    ControllerKind::Predictive,
];

pub fn run_demo(args: &DemoArgs) -> Result<()> {
    let (loaded, origin) = args.config.load()?;
    let user = user_profile(&args.user)?;
    println!(
        "the obstacle course, {} user, seed {}: manual, the thesis's open-loop and predictive braking ({}), simulated side by side",
        user.name, args.seed, loaded.run.localizer.kind.name()
    );
    let trials: Vec<Trial> = CONTROLLERS
        .iter()
        .map(|&controller| {
            let mut config = loaded.run.clone();
            config.control.controller = controller;
            Trial {
                world: "obstacle-course".into(),
                user: user.clone(),
                floor: Floor::Clean,
                seed: args.seed,
                duration_s: args.duration,
                config,
            }
        })
        .collect();
    let multi = indicatif::MultiProgress::new();
    let bars: Vec<crate::cli::Bar> = CONTROLLERS
        .iter()
        .map(|c| {
            crate::cli::Bar(multi.add(crate::cli::run::progress_bar(&format!("{:>11}", c.name()))))
        })
        .collect();
    let progress: Vec<&dyn Progress> = bars.iter().map(|b| b as &dyn Progress).collect();
    // The three walks side by side.
    let runs = run_trials_whole(&trials, &loaded.calibration, trials.len(), &progress);
    for b in &bars {
        b.0.finish_and_clear();
    }
    let mut done = Vec::new();
    for (controller, run) in CONTROLLERS.iter().zip(runs) {
        let run = run?;
        let dir = args.out.join(controller.name());
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("{}: cannot create", dir.display()))?;
        rollator::runs::record::write_collisions(&dir.join("collisions.txt"), &run.contacts)?;
        write_run_outputs(&dir, &run, &origin)?;
        print_summary(&run.summary);
        done.push(run);
    }
    let paths = args.out.join("paths.png");
    plot_paths(&paths, &done)?;
    let counted = |s: &rollator::runs::closed_loop::ClosedLoopSummary| {
        format!(
            "{} ({} scrapes, {} raw contacts)",
            s.collisions(),
            s.scrapes,
            s.contacts
        )
    };
    println!(
        "collision events: manual {}, open loop {}, predictive {} (one walk each; docs/EXPERIMENTS.md has many)",
        counted(&done[0].summary),
        counted(&done[1].summary),
        counted(&done[2].summary)
    );
    let manual = done[0].summary.collisions();
    println!(
        "against manual: open loop {}, predictive {}",
        change(manual, done[1].summary.collisions()),
        change(manual, done[2].summary.collisions())
    );
    println!(
        "pictures  {} (the three walks over the room), {}/<controller>/map.png and map-braking.png (the pipeline's own map)",
        paths.display(),
        args.out.display()
    );
    Ok(())
}

/// A mode's collision events against manual's, as a reduction or an increase.
fn change(manual: usize, mode: usize) -> String {
    if manual == 0 {
        return format!("{mode} events where manual had none");
    }
    let pct = 100.0 * (manual as f64 - mode as f64) / manual as f64;
    if mode <= manual {
        format!("{} fewer events ({pct:.0}% reduction)", manual - mode)
    } else {
        format!("{} more events ({:.0}% increase)", mode - manual, -pct)
    }
}

/// The three true paths over the room's true occupancy, collisions marked.
fn plot_paths(file: &std::path::Path, runs: &[ClosedLoopRun]) -> Result<()> {
    use rollator::plot::{plot_map, Marker, Series, PALETTE};
    let Some(first) = runs.first() else {
        return Ok(());
    };
    let truth = first.sim.world().occupancy(0.05, (0.05, 2.0))?;
    let occupied = truth.occupied_centres();
    let paths: Vec<Vec<(f64, f64)>> = runs
        .iter()
        .map(|r| r.track.iter().map(|p| (p.truth.x, p.truth.y)).collect())
        .collect();
    let names: Vec<String> = runs
        .iter()
        .map(|r| {
            format!(
                "{} ({} collision events)",
                r.summary.controller,
                r.summary.collisions()
            )
        })
        .collect();
    let series: Vec<Series> = paths
        .iter()
        .zip(&names)
        .enumerate()
        .map(|(i, (p, n))| Series {
            name: n,
            points: p,
            color: PALETTE[i % PALETTE.len()],
            width: 2,
        })
        .collect();
    let markers: Vec<Marker> = runs
        .iter()
        .enumerate()
        .flat_map(|(i, r)| {
            r.collisions.iter().map(move |e| Marker {
                x: e.x,
                y: e.y,
                color: PALETTE[i % PALETTE.len()],
            })
        })
        .collect();
    let s = &first.summary;
    let title = format!(
        "obstacle course, {} user, seed {}: true paths, collisions as crosses",
        s.user, s.seed
    );
    plot_map(file, &title, &occupied, truth.cell_m, &series, &markers)?;
    Ok(())
}
