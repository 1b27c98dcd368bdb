//! Library use in a few lines: open a recorded dataset, run dead reckoning over its encoders, and
//! compare with the ground truth.
//!
//!     cargo run --example dead_reckoning -- datasets/kinematic-loop

use rollator::config::LoadedConfig;
use rollator::dataset::Dataset;
use rollator::eval::report::{
    metrics, resolve_odometry, run_localizer, walker_ground_truth, EvalOptions,
};
use rollator::localize::{build_localizer, LocalizerSetup};

fn main() -> anyhow::Result<()> {
    let dir = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "datasets/kinematic-loop".into());
    let dataset = Dataset::open(&dir)?;
    let config = LoadedConfig::builtin();
    let (odometry, _) = resolve_odometry(&dataset, &config.calibration)?;
    let mut localizer = build_localizer(
        config.run.localizer.kind,
        &LocalizerSetup::new(&config.run.localizer, &odometry, 0),
    )?;
    let run = run_localizer(
        &dataset,
        localizer.as_mut(),
        &odometry,
        &rollator::progress::Silent,
    )?;
    let m = metrics(
        walker_ground_truth(&dataset)?,
        &run,
        &EvalOptions::default(),
    )?;
    println!(
        "{}: ATE {:.3} m, final error {:.3} m after {:.1} m ({:.2} %)",
        m.localizer, m.ate_rmse, m.final_position_error, m.distance, m.drift_percent
    );
    Ok(())
}
