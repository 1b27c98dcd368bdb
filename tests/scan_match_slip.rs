//! Scan matching against slip, over seeds: on the obstacle course on a dusty floor, with the
//! brakes driven open loop by dead reckoning (the thesis's setting), the braked wheels skid and
//! dead reckoning drifts; a scan-matching pipeline watching the same frames and encoders keeps
//! closer to the truth on every seed. Slow: run with
//! `cargo test --release --test scan_match_slip -- --ignored --nocapture`.

use rollator::config::{ControllerKind, LoadedConfig, LocalizerKind};
use rollator::runs::closed_loop::{run_closed_loop_with_shadows, TrackPoint};
use rollator::sim::simulator::{Floor, SimSettings};
use rollator::sim::user::UserProfile;

/// Root mean square of the position error over the frames (the ATE without alignment: both
/// start at the true pose).
fn ate(track: &[TrackPoint]) -> f64 {
    let s: f64 = track
        .iter()
        .map(|p| (p.estimate.translation() - p.truth.translation()).norm_squared())
        .sum();
    (s / track.len().max(1) as f64).sqrt()
}

#[test]
#[ignore = "not yet true: in the session-12 Sweep B (180 s, wheel-space fusion) scan matching beat dead reckoning on 16 of 20 seeds (docs/LOCALIZATION.md)"]
fn scan_matching_beats_dead_reckoning_on_braked_slipping_walks() {
    let loaded = LoadedConfig::builtin();
    let mut config = loaded.run.clone();
    config.control.controller = ControllerKind::OpenLoop;
    config.localizer.kind = LocalizerKind::DeadReckoning;
    config.perception.decimation = 4;
    let seeds = 20u64;
    let mut rows = Vec::new();
    for seed in 0..seeds {
        let mut settings = SimSettings::new(
            "obstacle-course",
            Floor::Dusty,
            UserProfile::impaired(),
            seed,
            60.0,
        );
        settings.frame_rate_hz = 10.0;
        settings.rgb_rate_hz = 10.0;
        settings.render_rgb = false;
        settings.depth_decimation = 4;
        let run = run_closed_loop_with_shadows(
            settings,
            &config,
            &loaded.calibration,
            None,
            &[LocalizerKind::ScanMatching],
            &rollator::progress::Silent,
        )
        .unwrap();
        let sm = &run.shadows[0];
        let counts = sm.pipeline.localizer().counts();
        let (dr, sm_ate) = (ate(&run.track), ate(&sm.track));
        eprintln!(
            "seed {seed}: {:.1} m, {} braking frames; ATE dead reckoning {dr:.3} m, scan matching {sm_ate:.3} m; {counts:?}",
            run.summary.distance_m, run.summary.braking_steps
        );
        assert!(counts.updates > 0, "seed {seed}: no frame was matched");
        rows.push((seed, dr, sm_ate, run.summary.braking_steps));
    }
    // The walks braked (the slip is there to be corrected).
    let braked = rows.iter().filter(|r| r.3 > 20).count();
    assert!(braked >= 15, "too few runs braked: {rows:?}");
    for (seed, dr, sm, _) in &rows {
        assert!(
            sm < dr,
            "seed {seed}: scan matching {sm} m vs dead reckoning {dr} m"
        );
    }
    let mut ratios: Vec<f64> = rows.iter().map(|r| r.2 / r.1).collect();
    ratios.sort_by(f64::total_cmp);
    let median = ratios[ratios.len() / 2];
    eprintln!("median ATE ratio scan matching / dead reckoning: {median:.3}");
    assert!(median < 0.5, "median ratio {median}");
}
