//! `rollator soak`: the fault soak (simulated walks through the deploy loop with injected faults),
//! a table per fault kind; exits non-zero when a check fails.

use crate::cli::args::{ConfigArg, WalkArgs};
use anyhow::{bail, Context, Result};
use rollator::runs::closed_loop::fast_trial_settings;
use rollator::runs::soak::{soak, SoakSettings};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
#[command(mut_arg("duration", |a| a.help("Simulated time in all, s (walks one after another, each the next seed)").default_value("300")))]
pub struct SoakArgs {
    #[command(flatten)]
    pub walk: WalkArgs,
    #[command(flatten)]
    pub config: ConfigArg,
    /// Where the table (soak.md, soak.json) and, while each is checked, the recordings go.
    #[arg(long, default_value = "soak-out")]
    pub out: PathBuf,
    /// Keep every walk's recording (walk-K/) instead of removing it once checked.
    #[arg(long)]
    pub keep_recordings: bool,
    /// Render and record colour at 10 Hz too, as `deploy --simulate --record` does (about four
    /// times slower; the faults are in depth, encoders and the board link).
    #[arg(long)]
    pub rgb: bool,
}

pub fn run_soak(args: &SoakArgs) -> Result<()> {
    let (loaded, _) = args.config.load()?;
    let mut config = loaded.run.clone();
    let calibration = &loaded.calibration;
    let duration = args.walk.duration.unwrap_or(300.0);
    if !(duration.is_finite() && duration >= 1.0) {
        bail!("--duration must be at least 1 s, found {duration}");
    }
    let mut walk = args
        .walk
        .settings(duration, calibration.kinect.frame_rate_hz)?;
    // As fast as the closed-loop trials: depth at the perception's decimation, colour only
    // when asked for (or when the localizer looks for tags).
    fast_trial_settings(&mut walk, &mut config);
    walk.render_rgb |= args.rgb;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("{}: cannot create", args.out.display()))?;
    let settings = SoakSettings {
        duration_s: duration,
        seed: args.walk.seed,
        walk,
        dir: args.out.clone(),
        keep_recordings: args.keep_recordings,
    };
    let bar = crate::cli::bar_with("soak [{bar:40}] {pos}/{len} s simulated ({elapsed})");
    let report = soak(
        &config,
        calibration,
        &settings,
        &crate::cli::Bar(bar.clone()),
    )?;
    bar.finish_and_clear();
    let md = report.markdown();
    std::fs::write(args.out.join("soak.md"), &md)
        .with_context(|| format!("{}: cannot write", args.out.join("soak.md").display()))?;
    crate::cli::timing::write_json(&args.out.join("soak.json"), &report)?;
    print!("{md}");
    println!("written: {}/soak.md, soak.json", args.out.display());
    if !report.passed() {
        bail!(
            "{} soak checks failed (listed above)",
            report.problems.len()
        );
    }
    Ok(())
}
