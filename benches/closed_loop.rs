//! A closed-loop obstacle-course trial: simulator (walker, user, Kinect depth at 30 Hz rendered at
//! the trials' decimation 4) with the braking pipeline in the loop. The figure to compare with
//! real time is simulated seconds per wall-clock second: 10 s / the median.
//!
//! `with RGB and tags`: the same with FastSLAM 2.0 mapping on the AprilTags, so the colour
//! camera is rendered (10 Hz, full resolution) and its tags detected on the detector's thread.

use criterion::{criterion_group, criterion_main, Criterion};
use rollator::config::{ControllerKind, LoadedConfig, LocalizerKind};
use rollator::runs::closed_loop::{fast_trial_settings, run_closed_loop};
use rollator::sim::simulator::{Floor, SimSettings};
use rollator::sim::user::UserProfile;

/// The first 10 simulated seconds of an obstacle-course trial with `config` as edited by `edit`.
fn trial(loaded: &LoadedConfig, edit: impl Fn(&mut rollator::config::RunConfig)) -> u64 {
    let mut settings = SimSettings::new(
        "obstacle-course",
        Floor::Clean,
        UserProfile::impaired(),
        1,
        10.0,
    );
    let mut config = loaded.run.clone();
    edit(&mut config);
    fast_trial_settings(&mut settings, &mut config);
    let bar = rollator::progress::Silent;
    run_closed_loop(settings, &config, &loaded.calibration, None, &bar)
        .expect("trial")
        .summary
        .steps
}

fn bench(c: &mut Criterion) {
    let loaded = LoadedConfig::builtin();
    let mut group = c.benchmark_group("closed loop");
    group.sample_size(10);
    for controller in [ControllerKind::OpenLoop, ControllerKind::ClosedLoop] {
        let name = format!(
            "obstacle course, first 10 simulated s, {}",
            controller.name()
        );
        group.bench_function(&name, |b| {
            b.iter(|| trial(&loaded, |c| c.control.controller = controller))
        });
    }
    for regions in [false, true] {
        let name = format!(
            "obstacle course, first 10 simulated s, open loop, fastslam2 with RGB and tags, regions {regions}"
        );
        group.bench_function(&name, |b| {
            b.iter(|| {
                trial(&loaded, |c| {
                    c.control.controller = ControllerKind::OpenLoop;
                    c.localizer.kind = LocalizerKind::FastSlam2;
                    c.landmarks.regions.enabled = regions;
                })
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
