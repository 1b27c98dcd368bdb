//! The braking pipeline's step on rendered frames of the corner world: braking, the manual
//! baseline, the fail-safe on bad input and the watchdog.

use rand::SeedableRng;
use rollator::config::{Calibration, ControllerKind, LoadedConfig, RunConfig};
use rollator::geometry::Pose2;
use rollator::pipeline::{Fault, FaultCounts, FrameInput, Pipeline, StepReport};
use rollator::sensors::DepthImage;
use rollator::sensors::{DepthFrame, EncoderReading};
use rollator::sim::kinect::{KinectRenderer, RenderOptions};
use rollator::sim::world::World;

/// The corner world, the walker 2.8 m short of the front wall (its front 1.5 m from it), the
/// side wall 1 m to its right: the left is open.
const START: Pose2 = Pose2 {
    x: 2.3,
    y: 0.0,
    heading: 0.0,
};

fn config(controller: ControllerKind) -> (RunConfig, Calibration) {
    let loaded = LoadedConfig::builtin();
    let mut run = loaded.run.clone();
    run.control.controller = controller;
    (run, loaded.calibration)
}

/// Depth frames of the corner world as the walker drives straight at 1 m/s from `START`.
struct Drive {
    world: World,
    renderer: KinectRenderer,
    rng: rand_chacha::ChaCha8Rng,
    metres_per_count: f64,
    t: f64,
    pose: Pose2,
    count: i64,
}

impl Drive {
    fn new(cal: &Calibration) -> Self {
        let odo = rollator::config::OdometryCalibration::from_walker(&cal.walker, &cal.encoders);
        Drive {
            world: World::builtin("corner").unwrap(),
            renderer: KinectRenderer::new(&cal.kinect, RenderOptions::noiseless()).unwrap(),
            rng: rand_chacha::ChaCha8Rng::seed_from_u64(1),
            metres_per_count: odo.metres_per_count_left(),
            t: 0.0,
            pose: START,
            count: 0,
        }
    }

    /// Advances 1/30 s at 1 m/s: the encoder readings on the way and the frame at the end.
    fn next(&mut self) -> (Vec<EncoderReading>, DepthFrame) {
        let mut readings = Vec::new();
        for _ in 0..3 {
            self.t += 1.0 / 90.0;
            self.pose.x += 1.0 / 90.0;
            self.count = ((self.pose.x - START.x) / self.metres_per_count).round() as i64;
            readings.push(EncoderReading {
                t: self.t,
                left: self.count,
                right: self.count,
            });
        }
        let camera = self.renderer.world_from_camera(&self.pose);
        let image = self
            .renderer
            .render_depth(&self.world, &camera, &mut self.rng);
        (readings, DepthFrame { t: self.t, image })
    }
}

fn step(p: &mut Pipeline, enc: &[EncoderReading], frame: &DepthFrame) -> StepReport {
    p.step(&FrameInput::depth(frame.t + 0.01, frame, enc, None))
}

/// A pipeline driven until it brakes; returns it with the drive (for more frames).
fn braking(controller: ControllerKind) -> (Pipeline, Drive, StepReport) {
    let (run, cal) = config(controller);
    let mut p = Pipeline::new(&run, &cal, START).unwrap();
    let mut d = Drive::new(&cal);
    // First reading establishes the counters.
    p.step(&FrameInput {
        now: 0.0,
        depth: &DepthFrame {
            t: 0.0,
            image: DepthImage::new(640, 480),
        },
        encoders: &[EncoderReading {
            t: 0.0,
            left: 0,
            right: 0,
        }],
        accel: None,
        landmarks: &[],
    });
    for _ in 0..40 {
        let (enc, frame) = d.next();
        let r = step(&mut p, &enc, &frame);
        if r.command.left.max(r.command.right) > 0.0 {
            return (p, d, r);
        }
    }
    panic!("never braked");
}

#[test]
fn a_wall_ahead_brakes_the_open_side_as_the_walker_closes_in() {
    for controller in [ControllerKind::OpenLoop, ControllerKind::ClosedLoop] {
        let (mut p, mut d, first) = braking(controller);
        let dec = first.decision.expect("decided");
        // The side wall is on the right: turn left, brake the left wheel.
        assert_eq!(dec.side, rollator::control::Side::Left, "{controller:?}");
        assert!(first.command.left > 0.0 && first.command.right == 0.0);
        // Walker front to wall face (x = 5.0): 5.0 - x - 0.695, and braking starts inside d_max.
        let d_true = 5.0 - d.pose.x - 0.695;
        let got = dec.front_distance_m.unwrap();
        assert!((got - d_true).abs() < 0.08, "{got} vs {d_true}");
        assert!(got < 1.25 + 0.05);
        // Closer in, the open loop brakes harder.
        let mut last = first.command.left;
        for _ in 0..6 {
            let (enc, frame) = d.next();
            let r = step(&mut p, &enc, &frame);
            assert!(r.fault.is_none(), "{:?}", r.fault);
            if controller == ControllerKind::OpenLoop {
                assert!(r.command.left >= last, "{} < {last}", r.command.left);
            }
            last = r.command.left;
        }
        assert_eq!(
            p.faults().total(),
            1,
            "only the frame before any motion: {:?}",
            p.faults()
        );
    }
}

#[test]
fn the_manual_baseline_never_brakes() {
    let (run, cal) = config(ControllerKind::None);
    let mut p = Pipeline::new(&run, &cal, START).unwrap();
    let mut d = Drive::new(&cal);
    for _ in 0..60 {
        let (enc, frame) = d.next();
        let r = step(&mut p, &enc, &frame);
        assert_eq!((r.command.left, r.command.right), (0.0, 0.0));
    }
}

/// Each bad input, arriving while a brake is engaged, releases both brakes and is counted; the
/// next good frames brake again.
#[test]
fn every_bad_input_releases_both_brakes_is_counted_and_braking_resumes() {
    type Spoil = fn(&mut Vec<EncoderReading>, &mut DepthFrame, &mut f64);
    type Counter = fn(&FaultCounts) -> u64;
    let cases: Vec<(&str, Spoil, Counter)> = vec![
        ("stale", |_, _, now| *now += 0.3, |f| f.stale_frame),
        (
            "stamped in the future",
            |_, f, now| *now = f.t - 0.5,
            |f| f.future_frame,
        ),
        (
            "stamped in the future, far",
            |_, f, _| f.t += 1e6,
            |f| f.future_frame,
        ),
        (
            "nan depth",
            |_, f, _| f.image.metres[1000] = f32::NAN,
            |f| f.non_finite_depth,
        ),
        (
            "inf depth",
            |_, f, _| f.image.metres[5] = f32::INFINITY,
            |f| f.non_finite_depth,
        ),
        (
            "wrong size",
            |_, f, _| f.image = DepthImage::new(320, 240),
            |f| f.invalid_frame,
        ),
        (
            "frame time backwards",
            |_, f, _| f.t -= 1.0,
            |f| f.time_backwards,
        ),
        (
            "frame time nan",
            |_, f, _| f.t = f64::NAN,
            |f| f.invalid_frame,
        ),
        (
            "encoder jump",
            |e, _, _| e[1].left += 100_000,
            |f| f.encoder,
        ),
        (
            "encoder time backwards",
            |e, _, _| e[2].t -= 1.0,
            |f| f.encoder,
        ),
        (
            "encoder nan time",
            |e, _, _| e[0].t = f64::NAN,
            |f| f.encoder,
        ),
    ];
    for (name, spoil, counter) in cases {
        let (mut p, mut d, _) = braking(ControllerKind::OpenLoop);
        let before = counter(&p.faults());
        let (mut enc, mut frame) = d.next();
        let mut now = frame.t + 0.01;
        spoil(&mut enc, &mut frame, &mut now);
        let r = p.step(&FrameInput {
            now,
            depth: &frame,
            encoders: &enc,
            accel: None,
            landmarks: &[],
        });
        assert_eq!((r.command.left, r.command.right), (0.0, 0.0), "{name}");
        assert!(r.fault.is_some(), "{name}");
        assert_eq!(counter(&p.faults()), before + 1, "{name}: {:?}", p.faults());
        // The fault has cleared: the next good frame is used and brakes again.
        let total = p.faults().total();
        let (enc, frame) = d.next();
        let r = step(&mut p, &enc, &frame);
        assert_eq!(r.fault, None, "{name}: the frame after the fault");
        assert!(
            r.command.left > 0.0,
            "{name}: braking resumed: {:?}",
            r.command
        );
        assert_eq!(p.faults().total(), total, "{name}");
    }
}

/// A frame with no return at any pixel is a frame with no points (a wall closer than the
/// Kinect's minimum range looks like that); blind for longer than the staleness limit is as stale
/// as no frame, so the brakes release, counted; the first frame with returns brakes again.
#[test]
fn a_blind_camera_releases_the_brakes_after_the_staleness_limit() {
    let (mut p, mut d, r) = braking(ControllerKind::OpenLoop);
    assert!(r.command.left > 0.0);
    let mut first = None;
    for k in 0..10 {
        let (enc, mut frame) = d.next();
        frame.image.metres.fill(0.0);
        let since = frame.t - *first.get_or_insert(frame.t);
        let r = step(&mut p, &enc, &frame);
        if k <= 5 {
            assert_eq!(r.fault, None, "blank for {since:.3} s");
        } else if k >= 7 {
            assert!(
                matches!(r.fault, Some(Fault::Blind { .. })),
                "blank for {since:.3} s: {:?}",
                r.fault
            );
            assert_eq!((r.command.left, r.command.right), (0.0, 0.0));
        }
    }
    assert_eq!(p.faults().blind, 3);
    let (enc, frame) = d.next();
    let r = step(&mut p, &enc, &frame);
    assert_eq!(r.fault, None);
    assert!(r.command.left > 0.0, "braking again: {:?}", r.command);
}

/// The staleness limit is 200 ms: a frame 199 ms old is used, one 201 ms old releases; a frame
/// stamped up to the tolerance after the step's time is used, one beyond it releases.
#[test]
fn the_stale_and_future_limits_are_where_they_are_stated() {
    let cases = [
        (0.199, true),
        (0.201, false),
        (-0.049, true),
        (-0.051, false),
    ];
    for (age, used) in cases {
        let (mut p, mut d, _) = braking(ControllerKind::OpenLoop);
        let (enc, frame) = d.next();
        let r = p.step(&FrameInput {
            now: frame.t + age,
            depth: &frame,
            encoders: &enc,
            accel: None,
            landmarks: &[],
        });
        assert_eq!(r.fault.is_none(), used, "age {age} s: {:?}", r.fault);
        assert_eq!(r.command.left > 0.0, used, "age {age} s: {:?}", r.command);
    }
}

#[test]
fn a_frame_that_never_comes_releases_the_brakes_through_the_watchdog() {
    let (mut p, d, r) = braking(ControllerKind::OpenLoop);
    assert!(r.command.left > 0.0);
    let last = d.t + 0.01;
    assert_eq!(p.watchdog(last + 0.1), None, "within the limit");
    let release = p.watchdog(last + 0.25).expect("released");
    assert_eq!((release.left, release.right), (0.0, 0.0));
    assert_eq!(p.faults().watchdog, 1);
    // Released once: nothing more to do while no brake is on.
    assert_eq!(p.watchdog(last + 0.5), None);
}

#[test]
fn brake_duties_come_in_whole_pwm_steps() {
    let (mut p, mut d, _) = braking(ControllerKind::ClosedLoop);
    for _ in 0..5 {
        let (enc, frame) = d.next();
        let r = step(&mut p, &enc, &frame);
        for duty in [r.command.left, r.command.right] {
            let steps = duty * 255.0;
            assert!((steps - steps.round()).abs() < 1e-9, "{duty}");
        }
    }
}
