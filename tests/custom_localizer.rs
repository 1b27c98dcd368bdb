//! The example's own localizer runs in the loop over a shipped recording, through the library
//! API only, and tracks the walk as well as the built-in dead reckoning does.

#[path = "../examples/custom_localizer.rs"]
mod example;

use rollator::config::LoadedConfig;
use rollator::dataset::Dataset;
use rollator::eval::report::{metrics, walker_ground_truth, EvalOptions};
use rollator::runs::evaluate::localizer_run;

#[test]
fn a_custom_localizer_runs_in_the_pipeline_and_tracks_the_walk() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/datasets/corner-dusty");
    let dataset = Dataset::open(dir).unwrap();
    let config = LoadedConfig::builtin();
    let mine = example::evaluate(&dataset, &config).unwrap();
    assert_eq!(mine.localizer, "arc-odometry");
    // Every depth frame was a step of the loop.
    assert_eq!(mine.updates, dataset.depth_index().len() as u64);
    let (builtin, _) = localizer_run(
        &dataset,
        &config.run,
        &config.calibration,
        rollator::config::LocalizerKind::DeadReckoning,
        None,
        &rollator::progress::Silent,
    )
    .unwrap();
    let builtin = metrics(
        walker_ground_truth(&dataset).unwrap(),
        &builtin,
        &EvalOptions::default(),
    )
    .unwrap();
    // The walk is 5.4 m: an arc integrator of the same encoders lands within a centimetre or two
    // of the truth, as dead reckoning does.
    assert!(mine.distance > 5.0, "{mine:?}");
    assert!(mine.ate_rmse < 0.02, "{mine:?}");
    assert!(
        (mine.ate_rmse - builtin.ate_rmse).abs() < 0.01,
        "arc {:.4} m vs dead reckoning {:.4} m",
        mine.ate_rmse,
        builtin.ate_rmse
    );
}
