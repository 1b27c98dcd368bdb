//! `rollator experiment ...`: the thesis's experiments, closed loop in the simulator.

use crate::cli::args::{named, use_known_tags, ConfigArg, FloorArg};
use anyhow::{Context, Result};
use rollator::config::{LoadedConfig, LocalizerKind};
use rollator::experiment::corner::{CornerPlan, CornerTrial};
use rollator::experiment::course::{CoursePlan, CourseTrial, Mode, Walkers};
use rollator::experiment::localization::LocalizationTrial;
use rollator::experiment::shard::{self, RunHeader, Shard};
use rollator::sim::population::ComplianceClass;
use rollator::sim::simulator::Floor;
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct ExperimentArgs {
    #[command(subcommand)]
    pub which: Which,
}

/// What every experiment takes: threads, the output directory, the configuration.
#[derive(Debug, clap::Args)]
pub struct Common {
    /// Worker threads (0 = one per core).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    #[arg(long, default_value = "out/experiments")]
    pub out: PathBuf,
    #[command(flatten)]
    pub config: ConfigArg,
}

/// How a sweep is split over processes or machines (`rollator::experiment::shard`).
#[derive(Debug, clap::Args)]
pub struct Sharding {
    /// Run only shard K of N (K counted from 0): the trials whose index i has i % N == K. It
    /// writes only its trials file (STEM.shard-K-of-N.jsonl); `rollator experiment merge` makes
    /// the report from all N, exactly as one unsharded run writes it.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<Shard>,
    /// Print the run's trials as a job list (index, what each runs) and exit; shard K of N
    /// runs the listed trials with i % N == K (with N the number of trials, trial i alone).
    #[arg(long)]
    pub list: bool,
}

#[derive(Debug, clap::Subcommand)]
pub enum Which {
    /// The corner tests (thesis ch. 6.3): closed loop sweeping D, D_phi, d_max; open loop sweeping d_max.
    Corner {
        /// Trials per value (seeds first-seed.., the same for every value); the thesis ran 6.
        #[arg(long, default_value_t = 6)]
        trials: u64,
        /// Seed of the first trial of every value.
        #[arg(long, default_value_t = 1)]
        first_seed: u64,
        #[command(flatten)]
        sharding: Sharding,
        #[command(flatten)]
        common: Common,
    },
    /// The obstacle course (thesis ch. 6.4): manual, open loop, closed loop (and the thesis's
    /// variants), three simulated impaired users, collisions by category.
    Course {
        /// Trials per mode: 10 is the thesis's protocol; use 100 or more for a powered comparison.
        #[arg(long, default_value_t = 10)]
        trials: usize,
        /// Seed of the first trial of every mode (trial i of a mode: seed first-seed + i and,
        /// without --population, user i % 3).
        #[arg(long, default_value_t = 1)]
        first_seed: u64,
        /// Name of this protocol in the output files.
        #[arg(long, default_value = "thesis")]
        label: String,
        /// The users' brake compliance (0 = keep steering for the route while braked, 1 = let
        /// the brakes steer); the impaired profile's 0.8 when not given, or the population's.
        #[arg(long)]
        compliance: Option<f64>,
        /// A new person every trial, drawn from the goggles population (the thesis's subjects)
        /// with this brake compliance class: low Beta(2, 6), middle Beta(6, 6), high Beta(6, 2).
        /// Without it, the three fixed users impaired-A/B/C.
        #[arg(long, value_enum)]
        population: Option<ComplianceClass>,
        /// The course: obstacle-course (passages of 1.2 m and more) or thesis-course (pinches of
        /// the thesis's 0.9 m on straight stretches).
        #[arg(long, default_value = "obstacle-course", value_parser = ["obstacle-course", "thesis-course"])]
        world: String,
        /// The floor (dusty: braked wheels slip more, and dead reckoning drifts).
        #[arg(long, value_enum, default_value = "clean")]
        floor: FloorArg,
        /// The localizer every mode runs with (as named in rollator.toml).
        #[arg(long, default_value = "dead-reckoning", value_parser = named::<LocalizerKind>("localizer"))]
        localizer: LocalizerKind,
        /// The modes to run after manual, comma separated; all when not given.
        #[arg(long, value_delimiter = ',', value_parser = named::<Mode>("mode"))]
        modes: Vec<Mode>,
        /// FastSLAM on a known tag map: `surveyed` (the world's tags, 1 cm) or a tags.toml;
        /// mapping from scratch every trial when not given.
        #[arg(long)]
        tags: Option<String>,
        #[command(flatten)]
        sharding: Sharding,
        #[command(flatten)]
        common: Common,
    },
    /// Merge the trials files of a sharded sweep (`--shard K/N`, every K) into its report: the
    /// shards are checked to be of one run, complete and disjoint, and the tables, tests and
    /// pictures come out byte for byte as one unsharded run writes them.
    Merge {
        /// Trials files (*.jsonl), or directories holding them.
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        /// Where the report goes (default: the first input directory, or the first file's).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// The localization sweeps (issue 14): every localizer on seeded walks of the obstacle course
    /// in mapping mode, dead reckoning driving and the others as shadows on the same frames.
    /// Writes localization.md (median, worst and every seed, the targets checked),
    /// localization.json, what it cost (localization.timing.md, .timing.json) and the worst
    /// seed's maps side by side.
    Localization {
        /// Which sweep: a (no braking, clean and dusty floors, 90 s), b (open-loop braking on
        /// dead reckoning, dusty floor, 180 s) or both.
        #[arg(long, value_enum, default_value = "both")]
        sweep: SweepArg,
        /// Walks per sweep and floor.
        #[arg(long, default_value_t = 20)]
        seeds: u64,
        /// Seed of the first walk (walk i uses first-seed + i).
        #[arg(long, default_value_t = 1)]
        first_seed: u64,
        /// Simulated seconds of every walk, instead of each sweep's own (90 s, 180 s).
        #[arg(long)]
        duration: Option<f64>,
        /// The localizers to compare, comma separated; every one when not given (dead
        /// reckoning always runs: it drives, and the ratios are to it).
        #[arg(long, value_delimiter = ',', value_parser = named::<LocalizerKind>("localizer"))]
        localizers: Vec<LocalizerKind>,
        /// Depth rendered and perceived at every k-th row and column (default: the trials' 4;
        /// 1 is the shipped perception's full resolution).
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..=16))]
        decimation: Option<u32>,
        #[command(flatten)]
        sharding: Sharding,
        #[command(flatten)]
        common: Common,
    },
}

/// `--sweep` of `experiment localization`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SweepArg {
    A,
    B,
    Both,
}

impl Common {
    /// The configuration, and how the markdown names it: `--config` on the command line when it
    /// was given, and which configuration the trials ran with.
    fn load(&self) -> Result<(LoadedConfig, String, String)> {
        let (loaded, origin) = self.config.load()?;
        let flag = self
            .config
            .config
            .as_ref()
            .map_or(String::new(), |p| format!(" --config {}", p.display()));
        Ok((loaded, flag, format!(", configuration {origin}")))
    }
}

pub fn run_experiment(args: &ExperimentArgs) -> Result<()> {
    match &args.which {
        Which::Localization {
            sweep,
            seeds,
            first_seed,
            duration,
            localizers,
            decimation,
            sharding,
            common,
        } => run_localization(
            *sweep,
            *seeds,
            *first_seed,
            (*duration, *decimation),
            localizers,
            sharding,
            common,
        ),
        Which::Corner {
            trials,
            first_seed,
            sharding,
            common,
        } => {
            let plan = CornerPlan {
                trials_per_value: *trials,
                first_seed: *first_seed,
            };
            if sharding.list {
                print!("{}", plan.job_list());
                return Ok(());
            }
            let (loaded, flag, used) = common.load()?;
            let Common { threads, out, .. } = common;
            std::fs::create_dir_all(out)
                .with_context(|| format!("{}: cannot create", out.display()))?;
            let shard = sharding.shard.unwrap_or(Shard::WHOLE);
            let bar = trials_bar("corner");
            let lines = rollator::experiment::corner::run(
                &loaded.run,
                &loaded.calibration,
                &plan,
                shard,
                *threads,
                &crate::cli::Bar(bar.clone()),
            )?;
            bar.finish_and_clear();
            let last = first_seed + trials.saturating_sub(1);
            let header = RunHeader {
                experiment: "corner".into(),
                stem: "corner".into(),
                trials: plan.trial_count(),
                command: format!(
                    "# Corner tests\n\nCommand: `rollator experiment corner --trials {trials}{}{flag}` (tester user, corner-push world, clean floor, seeds {first_seed}..={last}{used}).",
                    if *first_seed == 1 { String::new() } else { format!(" --first-seed {first_seed}") },
                ),
                plan: serde_json::to_value(plan)?,
                setup: shard::setup_fingerprint(&loaded.run, &loaded.calibration),
                version: env!("CARGO_PKG_VERSION").into(),
                shard,
            };
            write_run(out, &header, &lines, write_corner)
        }
        Which::Course {
            trials,
            first_seed,
            label,
            compliance,
            population,
            world,
            floor,
            localizer,
            modes,
            tags,
            sharding,
            common,
        } => {
            let (loaded, flag, used) = common.load()?;
            let Common { threads, out, .. } = common;
            let kind = *localizer;
            let modes = if modes.is_empty() {
                Mode::ALL[1..].to_vec()
            } else {
                modes.clone()
            };
            let mut base = loaded.run.clone();
            base.localizer.kind = kind;
            let mut calibration = loaded.calibration.clone();
            if let Some(t) = tags {
                use_known_tags(t, world, &mut base, &mut calibration)?;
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
            let floor = Floor::from(*floor);
            let walkers = population.map_or(Walkers::Fixed, Walkers::Population);
            let protocol = rollator::experiment::course::Protocol {
                label: label.clone(),
                world: world.clone(),
                walkers,
                trials_per_mode: *trials,
                first_seed: *first_seed,
                compliance: *compliance,
                floor,
                modes: modes.clone(),
            };
            if sharding.list {
                print!("{}", protocol.job_list());
                return Ok(());
            }
            let shard = sharding.shard.unwrap_or(Shard::WHOLE);
            let lines = rollator::experiment::course::run(
                &base,
                &calibration,
                &protocol,
                shard,
                *threads,
                &crate::cli::Bar(bar.clone()),
            )?;
            bar.finish_and_clear();
            let command = format!(
                "# Obstacle course, {label} protocol\n\nCommand: `rollator experiment course --trials {trials} --first-seed {first_seed} --label {label}{}{}{}{}{}{}{flag}` ({world}, {}; brake compliance {}; trial i: seed {first_seed} + i, {} floor, {}, 150 s limit{used}).",
                if world == "obstacle-course" { String::new() } else { format!(" --world {world}") },
                population.map_or(String::new(), |c| format!(" --population {}", c.name())),
                compliance.map_or(String::new(), |c| format!(" --compliance {c}")),
                if floor == Floor::Dusty { " --floor dusty" } else { "" },
                if kind == LocalizerKind::DeadReckoning { String::new() } else { format!(" --localizer {}{}", kind.name(), tags.as_ref().map_or(String::new(), |t| format!(" --tags {t}"))) },
                if modes.len() + 1 == Mode::ALL.len() { String::new() } else { format!(" --modes {}", modes.iter().map(|m| m.file_name()).collect::<Vec<_>>().join(",")) },
                walkers.describe(),
                compliance.map_or(
                    if population.is_some() { "drawn per person".to_string() } else { "0.8 (the profile's)".to_string() },
                    |c| c.to_string()
                ),
                if floor == Floor::Dusty { "dusty" } else { "clean" },
                kind.name(),
            );
            let header = RunHeader {
                experiment: "course".into(),
                stem: format!("course-{label}"),
                trials: protocol.trial_count(),
                command,
                plan: serde_json::to_value(protocol.plan())?,
                setup: shard::setup_fingerprint(&base, &calibration),
                version: env!("CARGO_PKG_VERSION").into(),
                shard,
            };
            write_run(out, &header, &lines, write_course)
        }
        Which::Merge { inputs, out } => merge(inputs, out.as_deref()),
    }
}

/// What a sweep leaves: a shard its trials file; the whole run (or a merge) its report.
fn write_run<T: shard::TrialLine>(
    out: &Path,
    header: &RunHeader,
    lines: &[T],
    report: fn(&Path, &RunHeader, &[T]) -> Result<()>,
) -> Result<()> {
    if header.shard.is_whole() {
        return report(out, header, lines);
    }
    let file = shard::write_trials(out, header, lines)?;
    println!(
        "shard {} of {}: {} of the run's {} trials, wrote {}\nwhen every shard has run: rollator experiment merge DIR...",
        header.shard,
        header.stem,
        lines.len(),
        header.trials,
        file.display()
    );
    Ok(())
}

/// `rollator experiment merge`: the shards' report, as the unsharded run writes it.
fn merge(inputs: &[PathBuf], out: Option<&Path>) -> Result<()> {
    let files = shard::trials_files(inputs)?;
    let first = files
        .first()
        .context("no trials files given")?
        .to_path_buf();
    let header = shard::read_header(&first)?;
    let out = match out {
        Some(o) => o.to_path_buf(),
        None if inputs[0].is_dir() => inputs[0].clone(),
        None => first.parent().map_or(PathBuf::from("."), Path::to_path_buf),
    };
    std::fs::create_dir_all(&out).with_context(|| format!("{}: cannot create", out.display()))?;
    match header.experiment.as_str() {
        "course" => {
            let (header, trials) = shard::merge::<CourseTrial>(&files)?;
            write_course(&out, &header, &trials)
        }
        "corner" => {
            let (header, trials) = shard::merge::<CornerTrial>(&files)?;
            write_corner(&out, &header, &trials)
        }
        "localization" => {
            let (header, trials) = shard::merge::<LocalizationTrial>(&files)?;
            write_localization(&out, &header, &trials)
        }
        other => anyhow::bail!(
            "{}: a run of experiment `{other}`, which cannot be merged (expected course, corner or localization)",
            first.display()
        ),
    }
}

/// The course's report: STEM.md, .json, .trials.csv, .trials.jsonl and a picture per mode.
fn write_course(out: &Path, header: &RunHeader, trials: &[CourseTrial]) -> Result<()> {
    let plan: CoursePlan = serde_json::from_value(header.plan.clone())
        .with_context(|| format!("{}: the run's plan", header.stem))?;
    let report = rollator::experiment::course::report(&plan, trials)?;
    rollator::experiment::course::draw(out, &plan, trials)?;
    let stem = &header.stem;
    let text = format!("{}\n\n{}", header.command, report.markdown);
    std::fs::write(out.join(format!("{stem}.md")), &text)?;
    crate::cli::timing::write_json(&out.join(format!("{stem}.json")), &report.rows)?;
    std::fs::write(
        out.join(format!("{stem}.trials.csv")),
        &report.per_trial_csv,
    )?;
    shard::write_trials(out, header, trials)?;
    println!("{text}");
    println!(
        "wrote {}: {stem}.md, .json, .trials.csv and .trials.jsonl (a line per trial), {stem}-<mode>.png",
        out.display()
    );
    Ok(())
}

/// The corner tests' report: corner.md, .json, .trials.jsonl and a picture per sweep.
fn write_corner(out: &Path, header: &RunHeader, trials: &[CornerTrial]) -> Result<()> {
    let plan: CornerPlan = serde_json::from_value(header.plan.clone())
        .with_context(|| format!("{}: the run's plan", header.stem))?;
    let (rows, md) = rollator::experiment::corner::report(&plan, trials, out)?;
    let text = format!("{}\n\n{md}", header.command);
    std::fs::write(out.join("corner.md"), &text)?;
    crate::cli::timing::write_json(&out.join("corner.json"), &rows)?;
    shard::write_trials(out, header, trials)?;
    println!("{text}");
    println!(
        "wrote {}: corner.md, corner.json, corner.trials.jsonl (a line per trial), corner-<sweep>.png",
        out.display()
    );
    Ok(())
}

/// `rollator experiment localization`.
fn run_localization(
    sweep: SweepArg,
    seeds: u64,
    first_seed: u64,
    (duration, decimation): (Option<f64>, Option<u32>),
    localizers: &[LocalizerKind],
    sharding: &Sharding,
    common: &Common,
) -> Result<()> {
    use rollator::experiment::localization::{run, Plan, Sweep};
    let plan = Plan {
        sweeps: match sweep {
            SweepArg::A => vec![Sweep::A],
            SweepArg::B => vec![Sweep::B],
            SweepArg::Both => vec![Sweep::A, Sweep::B],
        },
        seeds,
        first_seed,
        duration_s: duration,
        localizers: if localizers.is_empty() {
            LocalizerKind::ALL.to_vec()
        } else {
            localizers.to_vec()
        },
        decimation,
    };
    if sharding.list {
        print!("{}", plan.job_list());
        return Ok(());
    }
    let (loaded, flag, used) = common.load()?;
    let Common { threads, out, .. } = common;
    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create", out.display()))?;
    let command = format!(
        "# Localization sweeps\n\nCommand: `rollator experiment localization --sweep {} --seeds {seeds} --first-seed {first_seed}{}{}{}{flag}` (localizers {}{used}; trial settings: depth decimation {}, RGB at most 10 Hz, tags handed to the next frame).",
        match sweep {
            SweepArg::A => "a",
            SweepArg::B => "b",
            SweepArg::Both => "both",
        },
        duration.map_or(String::new(), |d| format!(" --duration {d}")),
        decimation.map_or(String::new(), |d| format!(" --decimation {d}")),
        if localizers.is_empty() {
            String::new()
        } else {
            format!(
                " --localizers {}",
                localizers.iter().map(|k| k.name()).collect::<Vec<_>>().join(",")
            )
        },
        plan.kinds().iter().map(|k| k.name()).collect::<Vec<_>>().join(", "),
        decimation.unwrap_or(rollator::runs::closed_loop::TRIAL_DECIMATION),
    );
    let bar = crate::cli::bar_with(
        "localization walks [{bar:40}] {pos}/{len} x 0.1 s simulated ({elapsed}, eta {eta})",
    );
    let shard = sharding.shard.unwrap_or(Shard::WHOLE);
    let lines = run(
        &loaded.run,
        &loaded.calibration,
        &plan,
        shard,
        *threads,
        &crate::cli::Bar(bar.clone()),
    )?;
    bar.finish_and_clear();
    let header = RunHeader {
        experiment: "localization".into(),
        stem: "localization".into(),
        trials: plan.trial_count(),
        command,
        plan: serde_json::to_value(&plan)?,
        setup: shard::setup_fingerprint(&loaded.run, &loaded.calibration),
        version: env!("CARGO_PKG_VERSION").into(),
        shard,
    };
    write_run(out, &header, &lines, write_localization)
}

/// The localization sweeps' report: localization.md, .json, .timing.md, .trials.jsonl and the
/// worst seed's maps per case.
fn write_localization(out: &Path, header: &RunHeader, trials: &[LocalizationTrial]) -> Result<()> {
    let plan: rollator::experiment::localization::Plan =
        serde_json::from_value(header.plan.clone())
            .with_context(|| format!("{}: the run's plan", header.stem))?;
    let report = rollator::experiment::localization::report(&plan, &header.command, trials, out)?;
    shard::write_trials(out, header, trials)?;
    print!("{}", std::fs::read_to_string(out.join("localization.md"))?);
    println!(
        "wrote {}: localization.md, localization.json, localization.timing.md (what it cost), localization.trials.jsonl (a line per walk), {}",
        out.display(),
        report
            .cases
            .iter()
            .map(|c| c.picture.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}

/// A progress bar counting finished trials.
fn trials_bar(what: &str) -> indicatif::ProgressBar {
    crate::cli::bar_with(&format!(
        "{what} trials [{{bar:40}}] {{pos}}/{{len}} ({{elapsed}}, eta {{eta}})"
    ))
}
