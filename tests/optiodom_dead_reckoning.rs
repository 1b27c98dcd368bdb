//! Dead reckoning on a real differential-drive robot's encoders (OptiOdom, `../shared/data/optiodom`)
//! against its OptiTrack ground truth.

mod skip;

use rollator::config::DeadReckoningConfig;
use rollator::geometry::{angle_diff, pose2_from_pose3};
use rollator::import::optiodom::read_run;
use rollator::localize::{DeadReckoning, Localizer, Odometer};
use std::path::PathBuf;

fn shared() -> Option<PathBuf> {
    let p = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../shared/data/optiodom"
    ));
    if p.is_dir() {
        Some(p)
    } else {
        skip::skip(&format!("{} is not there", p.display()));
        None
    }
}

/// Final (position error, heading error, path length, total turning) of dead reckoning over one run.
fn final_error(session: &str, id: &str, run: u32) -> (f64, f64, f64, f64) {
    let dir = shared().unwrap().join(session).join(id);
    let run = read_run(
        &dir.join(format!("{id}_run-{run:02}.csv")),
        &dir.join(format!("{id}_metadata.csv")),
    )
    .unwrap();
    let mut odo = Odometer::new(run.odometry.clone());
    let mut dr = DeadReckoning::new(run.odometry.track_m, DeadReckoningConfig::default());
    let start = pose2_from_pose3(&run.ground_truth.poses[0]);
    dr.reset(start, run.encoders[0].t);
    for r in &run.encoders {
        if let Ok(Some(d)) = odo.update(r) {
            dr.predict(&d);
        }
    }
    assert_eq!(odo.rejections().jumps, 0);
    let est = dr.estimate().pose;
    let gt = pose2_from_pose3(run.ground_truth.poses.last().unwrap());
    let pos = (est.translation() - gt.translation()).norm();
    let headings: Vec<f64> = run
        .ground_truth
        .poses
        .iter()
        .map(|p| pose2_from_pose3(p).heading)
        .collect();
    let turned: f64 = headings
        .windows(2)
        .map(|w| angle_diff(w[1], w[0]).abs())
        .sum();
    (
        pos,
        angle_diff(est.heading, gt.heading).abs(),
        run.ground_truth.path_length(),
        turned,
    )
}

/// With the robot's nominal (uncalibrated) wheel base and diameters, dead reckoning drifts by its
/// systematic odometry error: measured 0.18-1.66 % of the distance in position and 0.1-1.3 % of the
/// total turning in heading over these ten runs (the circular runs turn about 12.5 rad, so a 1.3 %
/// wheel-base error alone gives 9 degrees). OptiOdom's own calibration corrects errors of this size.
/// The bounds (2 % of the distance, 2 % of the turning plus 2 degrees) leave room above the worst run
/// while still failing for a wrong count scale, a swapped wheel, a wrong sign or end-heading bugs.
#[test]
fn dead_reckoning_ends_near_the_optitrack_ground_truth() {
    if shared().is_none() {
        return;
    }
    for (session, id, runs) in [("circular", "231220200134", 6), ("free", "030120210006", 4)] {
        for run in 1..=runs {
            let (pos, head, dist, turned) = final_error(session, id, run);
            println!(
                "{session} run {run}: {pos:.3} m, {:.2} deg after {dist:.1} m and {turned:.1} rad ({:.2}%)",
                head.to_degrees(),
                100.0 * pos / dist
            );
            assert!(dist > 9.0, "{session} run {run}: the run is {dist} m long");
            assert!(
                pos < 0.02 * dist,
                "{session} run {run}: {pos} m after {dist} m"
            );
            assert!(
                head < 0.02 * turned + 2f64.to_radians(),
                "{session} run {run}: {head} rad after turning {turned}"
            );
        }
    }
}
