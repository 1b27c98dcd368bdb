//! What localization is for: on a dusty floor the braked wheels slip, dead reckoning drags the
//! obstacles across the map, and FastSLAM 2.0 on the tags on the walls keeps the map in place.
//!
//! One seeded closed-loop run on the obstacle course (open-loop braking driven by dead
//! reckoning, as the thesis ran it), with a FastSLAM 2.0 pipeline watching the same frames and
//! encoders (localization on the surveyed tag map). Both are scored against the truth.

use nalgebra::Vector2;
use rollator::config::{
    Calibration, ControllerKind, FastSlamMode, LoadedConfig, LocalizerKind, RunConfig,
};
use rollator::eval::map_quality::map_quality;
use rollator::runs::closed_loop::{run_closed_loop_with_shadows, TrackPoint};
use rollator::runs::evaluate::DRAGGED_TOLERANCE_M;
use rollator::sim::simulator::{Floor, SimSettings};
use rollator::sim::user::UserProfile;
use rollator::sim::world::{occupancy, World};

fn rms(track: &[TrackPoint]) -> f64 {
    let s: f64 = track
        .iter()
        .map(|p| (p.estimate.translation() - p.truth.translation()).norm_squared())
        .sum();
    (s / track.len().max(1) as f64).sqrt()
}

fn setup() -> (SimSettings, RunConfig, Calibration) {
    let loaded = LoadedConfig::builtin();
    let world = World::builtin("obstacle-course").unwrap();
    let mut calibration = loaded.calibration.clone();
    calibration.tags = Some(world.surveyed_tags(0.01));
    let mut config = loaded.run.clone();
    config.control.controller = ControllerKind::OpenLoop;
    config.localizer.kind = LocalizerKind::DeadReckoning;
    config.localizer.fastslam.mode = FastSlamMode::Localization;
    config.perception.decimation = 4;
    let mut settings = SimSettings::new(
        "obstacle-course",
        Floor::Dusty,
        UserProfile::impaired(),
        1,
        90.0,
    );
    settings.frame_rate_hz = 10.0;
    settings.rgb_rate_hz = 10.0;
    settings.render_rgb = true;
    settings.depth_decimation = 4;
    (settings, config, calibration)
}

#[test]
fn fastslam2_on_the_wall_tags_undoes_what_slip_does_to_dead_reckoning_and_its_map() {
    let (settings, config, calibration) = setup();
    let run = run_closed_loop_with_shadows(
        settings,
        &config,
        &calibration,
        None,
        &[LocalizerKind::FastSlam2],
        &rollator::progress::Silent,
    )
    .unwrap();
    let world = World::builtin("obstacle-course").unwrap();
    let truth = world
        .occupancy(occupancy::DEFAULT_CELL_M, occupancy::DEFAULT_BAND)
        .unwrap()
        .distance_field();
    let distance = |p: Vector2<f64>| truth.distance_to_nearest_occupied(p.x, p.y);
    let fs2 = &run.shadows[0];
    let (ate_dr, ate_fs2) = (rms(&run.track), rms(&fs2.track));
    let drag_dr = map_quality(run.pipeline.grid(), distance, DRAGGED_TOLERANCE_M);
    let drag_fs2 = map_quality(fs2.pipeline.grid(), distance, DRAGGED_TOLERANCE_M);
    let counts = fs2.pipeline.localizer().counts();
    eprintln!(
        "{:.0} s, {:.1} m, {} braking frames: ATE dead reckoning {ate_dr:.3} m, fastslam2 {ate_fs2:.3} m; \
         dragged {:.1} % vs {:.1} %; {counts:?}",
        run.summary.duration_s,
        run.summary.distance_m,
        run.summary.braking_steps,
        100.0 * drag_dr.dragged_fraction,
        100.0 * drag_fs2.dragged_fraction
    );
    // The run braked and slipped enough to matter.
    assert!(run.summary.braking_steps > 50, "{:?}", run.summary);
    assert!(
        ate_dr > 0.2,
        "dead reckoning barely drifted ({ate_dr} m): nothing to correct"
    );
    assert!(counts.observations_used > 100, "{counts:?}");
    assert!(
        ate_fs2 < ate_dr / 3.0,
        "ATE {ate_fs2} vs dead reckoning {ate_dr}"
    );
    assert!(
        drag_fs2.dragged_fraction < drag_dr.dragged_fraction / 3.0,
        "dragged {drag_fs2:?} vs dead reckoning {drag_dr:?}"
    );
    // The shadow never braked: the run is dead reckoning's.
    assert_eq!(run.summary.localizer, "dead-reckoning");
}
