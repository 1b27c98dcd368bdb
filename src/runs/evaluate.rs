//! A localizer evaluated the way it runs on the walker: a recording replayed through the whole
//! pipeline with that localizer, so the filters see the frames' obstacle points and tags, place
//! the frames in the map, and the map can be compared with the truth.

use super::replay::{replay, replay_pipeline, Replay, ReplayError};
use crate::config::{Calibration, LocalizerKind, RunConfig};
use crate::dataset::{Dataset, Trajectory};
use crate::eval::map_quality::map_quality;
use crate::eval::report::LocalizerRun;
use crate::geometry::pose3_from_pose2;
use crate::pipeline::Pipeline;
use crate::progress::Progress;
use nalgebra::Vector2;

/// Occupied cells farther than this from any true obstacle count as dragged.
pub const DRAGGED_TOLERANCE_M: f64 = 0.10;

/// Replays `dataset` through the pipeline of `config` with localizer `kind`. With the true
/// occupancy (`distance_to_truth`, metres from a world point to the nearest true obstacle), the
/// run's final map is scored.
pub fn localizer_run(
    dataset: &Dataset,
    config: &RunConfig,
    calibration: &Calibration,
    kind: LocalizerKind,
    distance_to_truth: Option<&dyn Fn(Vector2<f64>) -> Option<f64>>,
    progress: &dyn crate::progress::Progress,
) -> Result<(LocalizerRun, Pipeline), ReplayError> {
    let mut config = config.clone();
    config.localizer.kind = kind;
    let r = replay(dataset, &config, calibration, progress)?;
    Ok(scored(r, distance_to_truth))
}

/// A pipeline of the caller's own (any localizer: [`Pipeline::with_localizer`]) replayed over
/// `dataset`, scored as [`localizer_run`] scores the built-in ones.
pub fn pipeline_run(
    dataset: &Dataset,
    pipeline: Pipeline,
    tags: Option<crate::pipeline::TagStage>,
    distance_to_truth: Option<&dyn Fn(Vector2<f64>) -> Option<f64>>,
    progress: &dyn Progress,
) -> Result<(LocalizerRun, Pipeline), ReplayError> {
    let r = replay_pipeline(dataset, pipeline, tags, "none", progress)?;
    Ok(scored(r, distance_to_truth))
}

fn scored(
    r: Replay,
    distance_to_truth: Option<&dyn Fn(Vector2<f64>) -> Option<f64>>,
) -> (LocalizerRun, Pipeline) {
    let mut estimate = Trajectory::default();
    for (t, p) in &r.estimate {
        if *t > *estimate.stamps.last().unwrap_or(&f64::MIN) {
            estimate.push(*t, pose3_from_pose2(p));
        }
    }
    let p = r.pipeline;
    let map = distance_to_truth.map(|d| map_quality(p.grid(), d, DRAGGED_TOLERANCE_M));
    let run = LocalizerRun {
        name: p.localizer().name().to_string(),
        estimate,
        updates: p.steps(),
        seconds: p.localizer_seconds(),
        rejections: p.odometer().rejections(),
        counts: p.localizer().counts(),
        map,
    };
    (run, p)
}
