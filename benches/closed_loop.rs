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
            b.iter(|| {
                let mut settings = SimSettings::new(
                    "obstacle-course",
                    Floor::Clean,
                    UserProfile::impaired(),
                    1,
                    10.0,
                );
                let mut config = loaded.run.clone();
                config.control.controller = controller;
                fast_trial_settings(&mut settings, &mut config);
                let bar = rollator::progress::Silent;
                run_closed_loop(settings, &config, &loaded.calibration, None, &bar)
                    .expect("trial")
                    .summary
                    .steps
            })
        });
    }
    for regions in [false, true] {
        let name = format!(
            "obstacle course, first 10 simulated s, open loop, fastslam2 with RGB and tags, regions {regions}"
        );
        group.bench_function(&name, |b| {
            b.iter(|| {
                let mut settings = SimSettings::new(
                    "obstacle-course",
                    Floor::Clean,
                    UserProfile::impaired(),
                    1,
                    10.0,
                );
                let mut config = loaded.run.clone();
                config.control.controller = ControllerKind::OpenLoop;
                config.localizer.kind = LocalizerKind::FastSlam2;
                config.landmarks.regions.enabled = regions;
                fast_trial_settings(&mut settings, &mut config);
                let bar = rollator::progress::Silent;
                run_closed_loop(settings, &config, &loaded.calibration, None, &bar)
                    .expect("trial")
                    .summary
                    .steps
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
