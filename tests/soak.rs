//! The CI's fault soak: five simulated minutes of the obstacle course through the walker's own
//! loop (recorder included), a fault every 5-15 s (issue 16). Every fault is checked by the soak
//! itself (release within its bound, kept released, braking back, nothing lost from the
//! recording but what a full disk made the recorder drop, counted, the recording valid and
//! replayable); this test asserts they all passed and that every kind was struck, most while
//! braking. The hour is `rollator soak --duration 3600`
//! (docs/RELIABILITY.md).

use rollator::config::{ControllerKind, LoadedConfig};
use rollator::runs::closed_loop::fast_trial_settings;
use rollator::runs::soak::{soak, SoakSettings};
use rollator::sim::simulator::{Floor, SimSettings};
use rollator::sim::user::UserProfile;

#[test]
fn five_simulated_minutes_of_faults_release_in_time_resume_and_lose_no_sample() {
    let loaded = LoadedConfig::builtin();
    let mut config = loaded.run.clone();
    // The thesis's braking, which brakes often: most faults strike a braking walker.
    config.control.controller = ControllerKind::OpenLoop;
    let mut walk = SimSettings::new(
        "obstacle-course",
        Floor::Dusty,
        UserProfile::impaired(),
        0,
        300.0,
    );
    // Depth at the perception's decimation and no colour, as `rollator soak` runs by default.
    fast_trial_settings(&mut walk, &mut config);
    let dir = tempfile::tempdir().unwrap();
    let settings = SoakSettings {
        duration_s: 300.0,
        seed: 11,
        walk,
        dir: dir.path().to_path_buf(),
        keep_recordings: false,
    };
    let report = soak(
        &config,
        &loaded.calibration,
        &settings,
        &rollator::progress::Silent,
    )
    .unwrap();
    let table = report.markdown();
    assert!(report.passed(), "{table}");
    assert!(report.simulated_s >= 299.0, "{table}");
    let injected: u64 = report.rows.iter().map(|r| r.injected).sum();
    let braking: u64 = report.rows.iter().map(|r| r.while_braking).sum();
    assert!(injected >= 18, "{table}");
    assert!(
        2 * braking >= injected,
        "most faults should strike while braking: {table}"
    );
    for r in &report.rows {
        assert!(r.injected >= 2, "{}: {table}", r.kind);
    }
    assert_eq!(report.samples_lost, 0, "{table}");
    assert_eq!(report.recordings_replayed, report.walks, "{table}");
    assert!(report.link_losses >= 4, "{table}");
    // The recorder's disk filled at least twice; the walk braked on through it.
    let disk = report
        .rows
        .iter()
        .find(|r| r.kind == "recorder disk full")
        .expect("a row for the full disk");
    assert!(report.record_stalls >= disk.injected, "{table}");
    assert!(disk.worst_braking_during_s > 0.2, "{table}");
    // Nothing left behind but what the caller asked for.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}
