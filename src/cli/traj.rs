//! `rollator ate` and `rollator rpe`: evo_ape / evo_rpe compatible metrics of TUM trajectory files.

use anyhow::Context;
use rollator::dataset::{read_tum_as_recorded, Trajectory};
use rollator::eval::{
    ape, rpe, Alignment, ApeOptions, DeltaUnit, ErrorStats, RpeOptions, RpeRelation,
};
use std::path::{Path, PathBuf};

/// `--align` values (the library's [`Alignment`], with clap's help and completion).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum AlignArg {
    /// Compare as recorded.
    None,
    /// Rotation about z and x-y translation (walker on the floor).
    Se2,
    /// Rigid Umeyama alignment (evo -a).
    Se3,
    /// Rigid plus scale (evo -as).
    Sim3,
}

impl From<AlignArg> for Alignment {
    fn from(a: AlignArg) -> Self {
        match a {
            AlignArg::None => Alignment::None,
            AlignArg::Se2 => Alignment::Se2,
            AlignArg::Se3 => Alignment::Se3,
            AlignArg::Sim3 => Alignment::Sim3,
        }
    }
}

/// `--unit` values of the RPE delta.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum UnitArg {
    /// Index distance between the poses (evo -u f).
    Frames,
    /// Travelled path length in metres (evo -u m).
    M,
    /// Elapsed time in seconds (no evo equivalent; follows evo's path rule).
    S,
}

/// `--relation` values of the RPE.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RelationArg {
    /// Translation norm of the relative error, metres (evo -r trans_part).
    Trans,
    /// Rotation angle of the relative error, degrees (evo -r angle_deg).
    AngleDeg,
}

/// Absolute trajectory error (translation) between two TUM trajectory files.
#[derive(Debug, clap::Args)]
pub struct AteArgs {
    /// Reference (ground truth) trajectory, TUM format.
    pub gt: PathBuf,
    /// Estimated trajectory, TUM format.
    pub est: PathBuf,
    /// Transform fitted to the estimate before comparing.
    #[arg(long, value_enum, default_value_t = AlignArg::None)]
    pub align: AlignArg,
    /// Largest stamp difference for associating poses, seconds.
    #[arg(long, default_value_t = 0.01)]
    pub max_diff: f64,
    /// Added to the estimate's stamps before associating, seconds.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub offset: f64,
    /// Print one JSON object (rmse, mean, median, std, min, max, sse, matched) instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Relative pose error between two TUM trajectory files.
#[derive(Debug, clap::Args)]
pub struct RpeArgs {
    /// Reference (ground truth) trajectory, TUM format.
    pub gt: PathBuf,
    /// Estimated trajectory, TUM format.
    pub est: PathBuf,
    /// Transform fitted to the estimate before forming the pairs.
    #[arg(long, value_enum, default_value_t = AlignArg::None)]
    pub align: AlignArg,
    /// Distance between the two poses of a pair, in `--unit`.
    #[arg(long, default_value_t = 1.0)]
    pub delta: f64,
    /// Unit of `--delta`.
    #[arg(long, value_enum, default_value_t = UnitArg::Frames)]
    pub unit: UnitArg,
    /// Start a pair at every pose instead of chaining non-overlapping pairs.
    #[arg(long)]
    pub all_pairs: bool,
    /// Relative tolerance on the delta for metres and seconds with --all-pairs.
    #[arg(long, default_value_t = 0.1)]
    pub delta_tol: f64,
    /// Which part of the relative error is reported.
    #[arg(long, value_enum, default_value_t = RelationArg::Trans)]
    pub relation: RelationArg,
    /// Largest stamp difference for associating poses, seconds.
    #[arg(long, default_value_t = 0.01)]
    pub max_diff: f64,
    /// Added to the estimate's stamps before associating, seconds.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub offset: f64,
    /// Print one JSON object (rmse, mean, median, std, min, max, sse, matched) instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// A trajectory in file order, as evo reads it; repeated or backward timestamps are said.
fn load(path: &Path) -> anyhow::Result<Trajectory> {
    let (t, order) = read_tum_as_recorded(path)?;
    if t.is_empty() {
        anyhow::bail!("{}: no poses in the file", path.display());
    }
    if let Some(line) = order.first_line {
        eprintln!(
            "note: {}: {} timestamps repeat the previous one and {} go back (first at line {line}); read in file order, as evo reads them",
            path.display(),
            order.repeated,
            order.backwards
        );
    }
    Ok(t)
}

fn print(
    stats: &ErrorStats,
    json: bool,
    title: &str,
    unit: &str,
    count: &str,
) -> anyhow::Result<()> {
    if json {
        println!("{}", serde_json::to_string(stats)?);
        return Ok(());
    }
    println!("{title}");
    for (name, v) in [
        ("rmse", stats.rmse),
        ("mean", stats.mean),
        ("median", stats.median),
        ("std", stats.std),
        ("min", stats.min),
        ("max", stats.max),
    ] {
        println!("  {name:<8}{v:>12.6} {unit}");
    }
    println!("  {count:<8}{:>12}", stats.matched);
    Ok(())
}

pub fn run_ate(args: &AteArgs) -> anyhow::Result<()> {
    let gt = load(&args.gt)?;
    let est = load(&args.est)?;
    let options = ApeOptions {
        alignment: args.align.into(),
        max_diff: args.max_diff,
        offset: args.offset,
    };
    let stats = ape(&gt, &est, &options).with_context(|| {
        format!(
            "ATE of {} against {}",
            args.est.display(),
            args.gt.display()
        )
    })?;
    let title = format!("ATE, translation (m), alignment {}", options.alignment);
    print(&stats, args.json, &title, "m", "matched")
}

pub fn run_rpe(args: &RpeArgs) -> anyhow::Result<()> {
    let gt = load(&args.gt)?;
    let est = load(&args.est)?;
    let options = RpeOptions {
        alignment: args.align.into(),
        delta: args.delta,
        unit: match args.unit {
            UnitArg::Frames => DeltaUnit::Frames,
            UnitArg::M => DeltaUnit::Metres,
            UnitArg::S => DeltaUnit::Seconds,
        },
        all_pairs: args.all_pairs,
        relation: match args.relation {
            RelationArg::Trans => RpeRelation::Translation,
            RelationArg::AngleDeg => RpeRelation::AngleDeg,
        },
        delta_tol: args.delta_tol,
        max_diff: args.max_diff,
        offset: args.offset,
    };
    let stats = rpe(&gt, &est, &options).with_context(|| {
        format!(
            "RPE of {} against {}",
            args.est.display(),
            args.gt.display()
        )
    })?;
    let (what, unit) = match options.relation {
        RpeRelation::Translation => ("translation (m)", "m"),
        RpeRelation::AngleDeg => ("rotation angle (deg)", "deg"),
    };
    let title = format!(
        "RPE, {what}, delta {} {}, {} pairs, alignment {}",
        options.delta,
        options.unit,
        if options.all_pairs {
            "all"
        } else {
            "consecutive"
        },
        options.alignment
    );
    print(&stats, args.json, &title, unit, "pairs")
}
