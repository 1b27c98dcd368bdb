use super::*;
use crate::config::{ControllerKind, LoadedConfig};
use crate::pipeline::{drive, DriveOptions, Flow, Observer};
use crate::sensors::SampleSource;
use crate::sim::simulator::{Floor, SimSettings, Simulator};
use crate::sim::source::{Faults, SimSource};
use crate::sim::user::UserProfile;

/// The thesis's corner test walker pushed at the wall: the open loop brakes.
fn walker(faults: Faults, duration_s: f64) -> (SimSource, Pipeline) {
    let loaded = LoadedConfig::builtin();
    let mut config = loaded.run.clone();
    config.control.controller = ControllerKind::OpenLoop;
    config.perception.decimation = 4;
    let mut settings = SimSettings::new(
        "corner-push",
        Floor::Clean,
        UserProfile::tester(),
        1,
        duration_s,
    );
    settings.render_rgb = false;
    settings.depth_decimation = 4;
    settings.frame_rate_hz = 30.0;
    let sim = Simulator::new(settings, &loaded.calibration).unwrap();
    let start = sim.walker().pose();
    let pipeline = Pipeline::new(&config, &loaded.calibration, start).unwrap();
    (SimSource::with_faults(sim, faults), pipeline)
}

/// The obstacle course with the impaired user and the open loop, which brakes often.
fn course_walker(duration_s: f64) -> (SimSource, Pipeline) {
    let loaded = LoadedConfig::builtin();
    let mut config = loaded.run.clone();
    config.control.controller = ControllerKind::OpenLoop;
    let mut settings = SimSettings::new(
        "obstacle-course",
        Floor::Dusty,
        UserProfile::impaired(),
        2,
        duration_s,
    );
    crate::runs::closed_loop::fast_trial_settings(&mut settings, &mut config);
    let sim = Simulator::new(settings, &loaded.calibration).unwrap();
    let start = sim.walker().pose();
    let pipeline = Pipeline::new(&config, &loaded.calibration, start).unwrap();
    (SimSource::new(sim), pipeline)
}

/// The walker's loop without tags or a status line.
fn walk<'a>(
    io: &mut dyn WalkerIo,
    pipeline: &mut Pipeline,
    brake: bool,
    record: Option<&'a mut DatasetWriter>,
    observers: Vec<&'a mut dyn Observer>,
) -> DeploySummary {
    let mut status = |_: &str| {};
    // Reborrowed for this run: the options tie every borrow to the local status line.
    let observers = observers
        .into_iter()
        .map(|o| -> &mut dyn Observer { o })
        .collect();
    run(
        io,
        pipeline,
        DeployOptions {
            brake,
            record,
            tags: None,
            status: &mut status,
            observers,
        },
    )
    .unwrap()
}

#[test]
fn a_simulated_walk_brakes_and_ends_released() {
    let (mut io, mut pipeline) = walker(Faults::default(), 12.0);
    let s = walk(&mut io, &mut pipeline, true, None, Vec::new());
    assert!(s.walk.frames > 200, "{s:?}");
    assert!(
        s.walk.braking_frames > 10,
        "the corner walk should brake: {s:?}"
    );
    assert!(s.walk.ended_by.is_none());
    assert_eq!(io.applied().left.max(io.applied().right), 0.0);
    assert!(
        s.walk.latency_ms_median > 0.0 && s.walk.latency_ms_median < 50.0,
        "{s:?}"
    );
}

#[test]
fn record_only_never_brakes_and_records_every_frame() {
    let (mut io, mut pipeline) = walker(Faults::default(), 4.0);
    let dir = tempfile::tempdir().unwrap();
    let mut rec =
        DatasetWriter::create(dir.path(), &crate::dataset::DatasetConfig::default()).unwrap();
    let s = walk(&mut io, &mut pipeline, false, Some(&mut rec), Vec::new());
    let stats = rec.finish().unwrap();
    assert_eq!(s.walk.braking_frames, 0);
    assert_eq!(stats.depth as u64, s.walk.frames, "{stats:?}");
    let ds = crate::dataset::Dataset::open(dir.path()).unwrap();
    assert_eq!(ds.depth_index().len() as u64, s.walk.frames);
    assert!(ds
        .brake_commands()
        .iter()
        .all(|b| b.left == 0.0 && b.right == 0.0));
}

#[test]
fn when_the_kinect_stalls_the_brakes_release_within_the_staleness_limit() {
    // Brakes engage against the wall from about 3 s; the frames stop at 5 s.
    let stop = 5.0;
    let (mut io, mut pipeline) = walker(
        Faults {
            frames_stop_at: Some(stop),
            ..Faults::default()
        },
        7.0,
    );
    /// Every command sent, with the simulated time it was sent at.
    struct Sent<'a>(&'a mut Vec<(f64, BrakeCommand)>, f64);
    impl Observer for Sent<'_> {
        fn sample(&mut self, sample: &Sample) -> Flow {
            self.1 = self.1.max(sample.t());
            Flow::Continue
        }
        fn command(&mut self, c: &BrakeCommand) -> Flow {
            self.0.push((self.1.max(c.t), *c));
            Flow::Continue
        }
    }
    let mut sent = Vec::new();
    let mut log = Sent(&mut sent, 0.0);
    let options = DriveOptions {
        observers: vec![&mut log],
        ..DriveOptions::braking()
    };
    drive(&mut io, &mut pipeline, options);
    let level = |c: &BrakeCommand| c.left.max(c.right);
    let engaged_before = sent.iter().any(|(t, c)| *t < stop && level(c) > 0.05);
    let released_at = sent
        .iter()
        .find(|(t, c)| *t >= stop && level(c) == 0.0)
        .map(|(t, _)| *t);
    assert!(
        engaged_before,
        "the walk should have been braking when the Kinect stalled"
    );
    let t = released_at.expect("the brakes were never released");
    assert!(
        t - stop <= 0.2 + 0.01,
        "released {:.3} s after the stall",
        t - stop
    );
    assert_eq!(pipeline.faults().watchdog, 1);
}

#[test]
fn a_device_that_disappears_ends_the_walk_with_the_error_and_the_brakes_released() {
    let (mut io, mut pipeline) = walker(
        Faults {
            device_gone_at: Some(4.0),
            ..Faults::default()
        },
        8.0,
    );
    let s = walk(&mut io, &mut pipeline, true, None, Vec::new());
    let e = s.walk.ended_by.expect("the walk says why it ended");
    assert!(e.contains("board is gone"), "{e}");
    // The release could not reach a board that is gone; the simulated brakes keep the last
    // command that did reach them, which the board's own 150 ms watchdog then releases
    // (firmware, tested in simavr). What the host must do: stop at the fault, say why, and
    // still try to release on its way out, in case the board hears.
    assert!(io.now() >= 4.0 && io.now() < 4.1, "{}", io.now());
    let last = io.last_attempted().expect("the host sent commands");
    assert_eq!(
        (last.left, last.right),
        (0.0, 0.0),
        "its last try: {last:?}"
    );
    let applied = io.applied();
    assert!(
        applied.left > 0.0 || applied.right > 0.0,
        "the walk was braking when the board went: {applied:?}"
    );
}

/// Through the walker's loop: a cut link and a reset board release the brakes (the board's
/// watchdog, the reset), the loop hears of each loss once and goes on, and braking is back as
/// soon as the board reports again.
#[test]
fn a_lost_board_link_releases_the_brakes_and_braking_resumes_when_it_is_back() {
    use crate::sim::inject::{FaultKind, Injector, InjectorSettings};
    let (io, mut pipeline) = course_walker(40.0);
    let bits = LoadedConfig::builtin().calibration.encoders.counter_bits;
    let mut s = InjectorSettings::new(7, bits, crate::hw::protocol::WATCHDOG_TIMEOUT_S);
    s.kinds = vec![FaultKind::LinkCut, FaultKind::BoardReset];
    s.gap_s = (2.0, 3.0);
    let mut io = Injector::new(io, s);
    /// (frame time, a normal step: no fault and the pipeline's own command sent)
    struct Steps(Vec<(f64, bool)>);
    impl Observer for Steps {
        fn step(&mut self, v: &crate::pipeline::StepView<'_>) -> Flow {
            self.0.push((
                v.input.depth.t,
                v.report.fault.is_none() && !v.held_released,
            ));
            Flow::Continue
        }
    }
    let mut steps = Steps(Vec::new());
    let summary = walk(&mut io, &mut pipeline, true, None, vec![&mut steps]);
    assert!(summary.walk.ended_by.is_none(), "{summary:?}");
    let episodes = io.episodes();
    let braking = episodes.iter().filter(|e| e.braking_at_start).count();
    assert!(episodes.len() >= 6 && braking >= 3, "{episodes:?}");
    assert_eq!(summary.walk.link_losses as usize, episodes.len());
    for e in episodes {
        let released = e.released_at.expect("released") - e.start;
        assert!(released <= 0.15 + 0.011, "{e:?}");
        assert!(e.engaged_during_s <= 0.15 + 0.011, "{e:?}");
        let back = steps
            .0
            .iter()
            .find(|(t, normal)| *normal && *t > e.end)
            .map(|(t, _)| t - e.end);
        // Back within 0.2 s, unless the walk was over by then (the user arrived).
        let last = steps.0.last().map_or(0.0, |s| s.0);
        assert!(
            back.is_some_and(|b| b < 0.2) || (back.is_none() && e.end + 0.2 > last),
            "{e:?}: back after {back:?} (last frame {last})"
        );
        // Nothing the loop commanded while the link was down counts as applied.
        assert!(
            !steps
                .0
                .iter()
                .any(|(t, normal)| *t > e.start + 0.16 && *t < e.end && *normal),
            "{e:?}: {:?}",
            steps
                .0
                .iter()
                .filter(|(t, _)| *t > e.start - 0.1 && *t < e.end + 0.1)
                .collect::<Vec<_>>()
        );
    }
    assert!(summary.walk.braking_frames > 50, "{summary:?}");
}

/// Through the walker's loop with its recorder: the disk fills up for 2.5 s while the walker
/// brakes against the wall. The walk goes on braking, the recorder waits and retries, and the
/// recording holds every sample from before the disk filled and after it cleared; what it had to
/// drop meanwhile is counted.
#[test]
fn a_full_disk_never_stops_the_braking_and_the_recording_keeps_before_and_after() {
    use crate::dataset::{Dataset, DatasetConfig};
    use crate::sim::inject::DiskGate;
    let (full_from, full_until) = (4.0, 6.5);
    let (mut io, mut pipeline) = walker(Faults::default(), 9.0);
    let dir = tempfile::tempdir().unwrap();
    let disk = DiskGate::new();
    let mut rec = DatasetWriter::create(dir.path(), &DatasetConfig::default())
        .unwrap()
        .with_storage(disk.storage());
    /// Fills the disk by the simulated clock; logs every encoder report and braking step.
    struct Filler {
        disk: DiskGate,
        span: (f64, f64),
        encoders: Vec<f64>,
        braking_while_full: u64,
    }
    impl Observer for Filler {
        fn sample(&mut self, sample: &Sample) -> Flow {
            let t = sample.t();
            self.disk.set_full(t >= self.span.0 && t < self.span.1);
            if let Sample::Encoder(r) = sample {
                self.encoders.push(r.t);
            }
            Flow::Continue
        }
        fn step(&mut self, v: &StepView<'_>) -> Flow {
            let (c, t) = (v.command, v.input.depth.t);
            if t >= self.span.0 && t < self.span.1 && c.left.max(c.right) > 0.0 {
                self.braking_while_full += 1;
            }
            Flow::Continue
        }
    }
    let mut filler = Filler {
        disk: disk.clone(),
        span: (full_from, full_until),
        encoders: Vec::new(),
        braking_while_full: 0,
    };
    let s = walk(
        &mut io,
        &mut pipeline,
        true,
        Some(&mut rec),
        vec![&mut filler],
    );
    rec.finish().unwrap();
    assert!(s.walk.ended_by.is_none(), "{s:?}");
    assert!(s.record_stalls >= 1, "{s:?}");
    assert!(
        s.record_error
            .as_deref()
            .is_some_and(|e| e.contains("no space left")),
        "{s:?}"
    );
    assert!(
        filler.braking_while_full > 20,
        "the walker must go on braking: {}",
        filler.braking_while_full
    );
    let ds = Dataset::open(dir.path()).unwrap();
    let recorded: Vec<f64> = ds.encoder_readings().iter().map(|r| r.t).collect();
    let missing: Vec<f64> = filler
        .encoders
        .iter()
        .copied()
        .filter(|t| !recorded.iter().any(|r| (r - t).abs() < 1e-6))
        .collect();
    // What is missing was dropped, in runs that began while the disk was full.
    let spans = &s.record_dropped_spans;
    assert!(
        missing
            .iter()
            .all(|&t| spans.iter().any(|&(a, b)| t >= a - 1e-9 && t <= b + 1e-9)),
        "missing outside what was dropped: {missing:?} {spans:?}"
    );
    assert!(
        spans
            .iter()
            .all(|&(a, b)| a >= full_from - 1e-9 && a < full_until && b < full_until + 1.0),
        "{spans:?}"
    );
    assert!(missing.len() as u64 <= s.record_dropped, "{s:?}");
    assert!(recorded.iter().any(|&t| t > full_until + 1.0));
    crate::dataset::validate(dir.path()).unwrap();
}

/// A sample the frame assembler hands back (one later than a frame still waiting for its
/// accelerometer reading, as after a backwards-stamped frame) is pushed again after the step;
/// the observers, the recorder among them, are told it once.
#[test]
fn observers_are_told_each_sample_once_even_when_the_assembler_hands_it_back() {
    use crate::sim::inject::{FaultKind, Injector, InjectorSettings};
    let (io, mut pipeline) = course_walker(40.0);
    let bits = LoadedConfig::builtin().calibration.encoders.counter_bits;
    let mut s = InjectorSettings::new(3, bits, crate::hw::protocol::WATCHDOG_TIMEOUT_S);
    s.kinds = vec![FaultKind::BackwardsFrame];
    s.gap_s = (1.0, 2.0);
    s.wait_for_braking_s = 0.0;
    let mut io = Injector::new(io, s);
    #[derive(Default)]
    struct Told(std::collections::HashMap<(u8, i64), u32>);
    impl Observer for Told {
        fn sample(&mut self, sample: &Sample) -> Flow {
            let kind = match sample {
                Sample::Depth(_) => 0,
                Sample::Rgb(_) => 1,
                Sample::Accel(_) => 2,
                Sample::Encoder(_) => 3,
                _ => 4,
            };
            let key = (kind, (sample.t() * 1e6).round() as i64);
            *self.0.entry(key).or_default() += 1;
            Flow::Continue
        }
    }
    let mut told = Told::default();
    drive(
        &mut io,
        &mut pipeline,
        DriveOptions {
            observers: vec![&mut told],
            ..DriveOptions::braking()
        },
    );
    let backwards = io.episodes().len();
    assert!(backwards >= 10, "{backwards}");
    let twice: Vec<_> = told.0.iter().filter(|(_, &n)| n > 1).collect();
    // A backwards frame may share its stamp with an earlier frame only by chance; no other
    // sample may be told twice.
    assert!(
        twice.iter().all(|((kind, _), _)| *kind == 0),
        "told more than once: {twice:?}"
    );
}
