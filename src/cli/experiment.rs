//! `rollator experiment ...`: the thesis's experiments, closed loop in the simulator.

use anyhow::{Context, Result};
use rollator::config::LoadedConfig;
use rollator::config::LocalizerKind;
use rollator::experiment::course::Mode;
use rollator::sim::simulator::Floor;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct ExperimentArgs {
    #[command(subcommand)]
    pub which: Which,
}

#[derive(Debug, clap::Subcommand)]
pub enum Which {
    /// The corner tests (thesis ch. 6.3): closed loop sweeping D, D_phi, d_max; open loop sweeping d_max.
    Corner {
        /// Trials (seeds 1..=N) per value; the thesis ran 6.
        #[arg(long, default_value_t = 6)]
        trials: u64,
        /// Worker threads (0 = one per core).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        #[arg(long, default_value = "out/experiments")]
        out: PathBuf,
    },
    /// The obstacle course (thesis ch. 6.4): manual, open loop, closed loop (and the thesis's
    /// variants), three simulated impaired users, collisions by category.
    Course {
        /// Trials per mode: 10 is the thesis's protocol; use 100 or more for a powered comparison.
        #[arg(long, default_value_t = 10)]
        trials: usize,
        /// Seed of the first trial (trial i uses first-seed + i and user i % 3).
        #[arg(long, default_value_t = 1)]
        first_seed: u64,
        /// Name of this protocol in the output files.
        #[arg(long, default_value = "thesis")]
        label: String,
        /// The users' brake compliance (0 = keep steering for the route while braked, 1 = let
        /// the brakes steer); the impaired profile's 0.8 when not given.
        #[arg(long)]
        compliance: Option<f64>,
        /// The floor (dusty: braked wheels slip more, and dead reckoning drifts).
        #[arg(long, value_enum, default_value = "clean")]
        floor: crate::cli::simulate::FloorArg,
        /// The localizer every mode runs with (as named in rollator.toml).
        #[arg(long, default_value = "dead-reckoning")]
        localizer: String,
        /// The modes to run after manual, comma separated (open-loop, closed-loop,
        /// closed-loop-thesis-bug, open-loop-side-clearance, closed-loop-user-intent); all when
        /// not given.
        #[arg(long, value_delimiter = ',')]
        modes: Vec<String>,
        /// FastSLAM on a known tag map: `surveyed` (the world's tags, 1 cm) or a tags.toml;
        /// mapping from scratch every trial when not given.
        #[arg(long)]
        tags: Option<String>,
        #[arg(long, default_value_t = 0)]
        threads: usize,
        #[arg(long, default_value = "out/experiments")]
        out: PathBuf,
    },
}

pub fn run_experiment(args: &ExperimentArgs) -> Result<()> {
    let loaded = LoadedConfig::builtin();
    match &args.which {
        Which::Corner {
            trials,
            threads,
            out,
        } => {
            std::fs::create_dir_all(out)
                .with_context(|| format!("{}: cannot create", out.display()))?;
            let bar = trials_bar("corner");
            let (rows, md) = rollator::experiment::corner::run(
                &loaded.run,
                &loaded.calibration,
                *trials,
                *threads,
                out,
                &crate::cli::Bar(bar.clone()),
            )?;
            bar.finish_and_clear();
            let text = format!(
                "# Corner tests\n\nCommand: `rollator experiment corner --trials {trials}` (tester user, corner-push world, clean floor, seeds 1..={trials}).\n\n{md}"
            );
            std::fs::write(out.join("corner.md"), &text)?;
            std::fs::write(
                out.join("corner.json"),
                serde_json::to_string_pretty(&rows)? + "\n",
            )?;
            println!("{text}");
            println!(
                "wrote {}: corner.md, corner.json, corner-<sweep>.png",
                out.display()
            );
            Ok(())
        }
        Which::Course {
            trials,
            first_seed,
            label,
            compliance,
            floor,
            localizer,
            modes,
            tags,
            threads,
            out,
        } => {
            let kind = LocalizerKind::from_name(localizer).ok_or_else(|| {
                let known: Vec<_> = LocalizerKind::ALL.iter().map(|k| k.name()).collect();
                anyhow::anyhow!(
                    "--localizer {localizer}: expected one of {}",
                    known.join(", ")
                )
            })?;
            let modes = if modes.is_empty() {
                Mode::ALL[1..].to_vec()
            } else {
                modes
                    .iter()
                    .map(|m| {
                        Mode::from_file_name(m).ok_or_else(|| {
                            let known: Vec<_> = Mode::ALL.iter().map(|m| m.file_name()).collect();
                            anyhow::anyhow!(
                                "--modes: unknown mode `{m}`: expected {}",
                                known.join(", ")
                            )
                        })
                    })
                    .collect::<Result<Vec<_>>>()?
            };
            let mut base = loaded.run.clone();
            base.localizer.kind = kind;
            let mut calibration = loaded.calibration.clone();
            if let Some(t) = tags {
                calibration.tags = Some(match t.as_str() {
                    "surveyed" => {
                        rollator::sim::world::World::builtin("obstacle-course")?.surveyed_tags(0.01)
                    }
                    file => rollator::config::load_toml(std::path::Path::new(file))
                        .map_err(|e| anyhow::anyhow!("{e}"))?,
                });
                base.localizer.fastslam.mode = rollator::config::FastSlamMode::Localization;
            }
            std::fs::create_dir_all(out)
                .with_context(|| format!("{}: cannot create", out.display()))?;
            let bar = trials_bar("course");
            if let Some(c) = compliance {
                anyhow::ensure!(
                    (0.0..=1.0).contains(c),
                    "--compliance {c}: expected a number in [0, 1] (0 = keeps steering, 1 = lets the brakes steer)"
                );
            }
            let floor = match floor {
                crate::cli::simulate::FloorArg::Clean => Floor::Clean,
                crate::cli::simulate::FloorArg::Dusty => Floor::Dusty,
            };
            let protocol = rollator::experiment::course::Protocol {
                label: label.clone(),
                trials_per_mode: *trials,
                first_seed: *first_seed,
                compliance: *compliance,
                floor,
                modes: modes.clone(),
            };
            let (rows, md) = rollator::experiment::course::run(
                &base,
                &calibration,
                &protocol,
                *threads,
                out,
                &crate::cli::Bar(bar.clone()),
            )?;
            bar.finish_and_clear();
            let text = format!(
                "# Obstacle course, {label} protocol\n\nCommand: `rollator experiment course --trials {trials} --first-seed {first_seed} --label {label}{}{}{}{}` (users impaired-A/B/C, brake compliance {}, trial i: user i % 3, seed {first_seed} + i, {} floor, {}, 150 s limit).\n\n{md}",
                compliance.map_or(String::new(), |c| format!(" --compliance {c}")),
                if floor == Floor::Dusty { " --floor dusty" } else { "" },
                if kind == LocalizerKind::DeadReckoning { String::new() } else { format!(" --localizer {}{}", kind.name(), tags.as_ref().map_or(String::new(), |t| format!(" --tags {t}"))) },
                if modes.len() + 1 == Mode::ALL.len() { String::new() } else { format!(" --modes {}", modes.iter().map(|m| m.file_name()).collect::<Vec<_>>().join(",")) },
                compliance.map_or("0.8 (the profile's)".to_string(), |c| c.to_string()),
                if floor == Floor::Dusty { "dusty" } else { "clean" },
                kind.name(),
            );
            std::fs::write(out.join(format!("course-{label}.md")), &text)?;
            std::fs::write(
                out.join(format!("course-{label}.json")),
                serde_json::to_string_pretty(&rows)? + "\n",
            )?;
            println!("{text}");
            println!(
                "wrote {}: course-{label}.md, .json, course-{label}-<mode>.png",
                out.display()
            );
            Ok(())
        }
    }
}

/// A progress bar counting finished trials.
fn trials_bar(what: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template(&format!(
            "{what} trials [{{bar:40}}] {{pos}}/{{len}} ({{elapsed}}, eta {{eta}})"
        ))
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar
}
