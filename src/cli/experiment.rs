//! `rollator experiment ...`: the thesis's experiments, closed loop in the simulator.

use anyhow::{Context, Result};
use rollator::config::LoadedConfig;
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
            let bar = indicatif::ProgressBar::new(0);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "corner trials [{bar:40}] {pos}/{len} ({elapsed}, eta {eta})",
                )
                .expect("valid template")
                .progress_chars("=> "),
            );
            let (rows, md) = rollator::experiment::corner::run(
                &loaded.run,
                &loaded.calibration,
                *trials,
                *threads,
                out,
                &bar,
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
    }
}
