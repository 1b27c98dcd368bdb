//! Scripted walks in a synthetic landmark world: exact poses at the encoder rate, odometry and
//! range-bearing observations drawn from stated noise models. Fast enough for many seeds, and the
//! noise is known exactly, which is what the consistency tests need (a simulated walk's odometry
//! error is not drawn from the motion model).

use super::*;
use crate::config::{DeadReckoningConfig, FastSlamMode, MappedTag, MotionNoiseConfig};
use crate::localize::{integrate_arc, DeadReckoning, Localizer, Observations, OdometryDelta};
use crate::sensors::LandmarkObservation;
use rand::Rng;
use rand_distr::StandardNormal;

const TRACK: f64 = 0.64;
const DT: f64 = 0.01;
/// Observations every this many encoder steps (10 Hz).
const FRAME_EVERY: usize = 10;
const MAX_RANGE_M: f64 = 5.0;
const HALF_FOV_RAD: f64 = 0.5;

/// One true encoder step: travel and turn of the axle midpoint.
#[derive(Clone, Copy)]
struct Step {
    ds: f64,
    dphi: f64,
    /// Whether the camera sees anything during this step (false: blind).
    sees: bool,
}

fn straight(seconds: f64, speed: f64, sees: bool) -> Vec<Step> {
    let n = (seconds / DT).round() as usize;
    vec![
        Step {
            ds: speed * DT,
            dphi: 0.0,
            sees
        };
        n
    ]
}

/// A constant-curvature arc turning `angle` in `seconds` on a radius `radius`.
fn arc(seconds: f64, radius: f64, angle: f64, sees: bool) -> Vec<Step> {
    let n = (seconds / DT).round() as usize;
    let dphi = angle / n as f64;
    vec![
        Step {
            ds: radius * dphi.abs(),
            dphi,
            sees
        };
        n
    ]
}

fn wheels(ds: f64, dphi: f64) -> (f64, f64) {
    (ds - 0.5 * TRACK * dphi, ds + 0.5 * TRACK * dphi)
}

fn normal<R: Rng>(rng: &mut R) -> f64 {
    rng.sample(StandardNormal)
}

/// The tags within range and field of view of `pose`, range and bearing drawn from `noise`.
fn observe<R: Rng>(
    pose: &Pose2,
    t: f64,
    tags: &[(u32, Vector2<f64>)],
    noise: &MeasurementNoise,
    rng: &mut R,
) -> Vec<LandmarkObservation> {
    let mut out = Vec::new();
    for (id, m) in tags {
        let z = range_bearing::predict(pose, m);
        if z.x > MAX_RANGE_M || z.y.abs() > HALF_FOV_RAD {
            continue;
        }
        let (sr, sb) = noise.sigmas(z.x);
        out.push(LandmarkObservation {
            t,
            id: *id,
            range: z.x + sr * normal(rng),
            bearing: z.y + sb * normal(rng),
        });
    }
    out
}

/// Tags on the four walls of a 10 x 8 m room around the origin, every 1 m.
fn room() -> Vec<(u32, Vector2<f64>)> {
    let mut v = Vec::new();
    let mut id = 0;
    for k in -3..=3 {
        let y = k as f64;
        v.push((id, Vector2::new(5.0, y)));
        v.push((id + 1, Vector2::new(-5.0, y)));
        id += 2;
    }
    for k in -4..=4 {
        let x = k as f64;
        v.push((id, Vector2::new(x, 4.0)));
        v.push((id + 1, Vector2::new(x, -4.0)));
        id += 2;
    }
    v
}

fn tag_map(tags: &[(u32, Vector2<f64>)]) -> TagMap {
    TagMap {
        source: "synthetic".into(),
        tag: tags
            .iter()
            .map(|(id, m)| MappedTag {
                id: *id,
                position_m: [m.x, m.y],
                covariance_m2: [1e-8, 0.0, 1e-8],
                observations: 0,
            })
            .collect(),
    }
}

/// The pose error (x, y, heading) of `estimate` against `truth`.
fn error(estimate: &Pose2, truth: &Pose2) -> Vector3<f64> {
    Vector3::new(
        estimate.x - truth.x,
        estimate.y - truth.y,
        crate::geometry::angle_diff(estimate.heading, truth.heading),
    )
}

/// What a localizer reports at each frame, and the truth there.
struct Trace {
    t: Vec<f64>,
    truth: Vec<Pose2>,
    estimate: Vec<PoseEstimate>,
    /// Tags observed at the frame.
    seen: Vec<usize>,
}

/// Drives `localizer` along `script` from `start`. `measure` turns a true step into the measured
/// wheel travels (the odometry's error model).
fn drive<R: Rng>(
    localizer: &mut dyn Localizer,
    script: &[Step],
    start: Pose2,
    tags: &[(u32, Vector2<f64>)],
    noise: &MeasurementNoise,
    rng: &mut R,
    mut measure: impl FnMut(&Step, &mut R) -> (f64, f64),
) -> Trace {
    localizer.reset(start, 0.0);
    let mut truth = start;
    let mut trace = Trace {
        t: Vec::new(),
        truth: Vec::new(),
        estimate: Vec::new(),
        seen: Vec::new(),
    };
    for (k, step) in script.iter().enumerate() {
        let t = (k + 1) as f64 * DT;
        let (l, r) = wheels(step.ds, step.dphi);
        truth = integrate_arc(&truth, l, r, TRACK);
        let (ml, mr) = measure(step, rng);
        localizer.predict(&OdometryDelta {
            t,
            dt: DT,
            left_m: ml,
            right_m: mr,
            brake_left: 0.0,
            brake_right: 0.0,
        });
        if (k + 1) % FRAME_EVERY == 0 {
            let obs = if step.sees {
                observe(&truth, t, tags, noise, rng)
            } else {
                Vec::new()
            };
            localizer.correct(&Observations {
                t,
                landmarks: &obs,
                ..Default::default()
            });
            trace.t.push(t);
            trace.truth.push(truth);
            trace.estimate.push(localizer.estimate());
            trace.seen.push(obs.len());
        }
    }
    trace
}

/// Odometry drawn from the motion model's own noise (travel and turn of each step).
fn motion_model_odometry(
    noise: &MotionNoiseConfig,
) -> impl FnMut(&Step, &mut ChaCha8Rng) -> (f64, f64) + '_ {
    move |s, rng| {
        let var_s = noise.travel_var_per_m * s.ds.abs() + noise.travel_var_per_rad * s.dphi.abs();
        let var_phi = noise.rot_var_per_rad * s.dphi.abs() + noise.rot_var_per_m * s.ds.abs();
        wheels(
            s.ds + var_s.sqrt() * normal(rng),
            s.dphi + var_phi.sqrt() * normal(rng),
        )
    }
}

/// The true steps drawn around `plan`, which the odometry then reports exactly: truth = measured
/// plus noise at the *measured* step's variance, which is what the motion model assumes. (Drawing
/// the odometry around the truth instead gives the model a wrong input on straights: there the
/// measured |turn| is the noise itself, and the model's heading variance, linear in it, comes out
/// about 3.5 times the generator's at this test's noise.)
fn truth_around_odometry<R: Rng>(
    plan: &[Step],
    noise: &MotionNoiseConfig,
    rng: &mut R,
) -> Vec<Step> {
    plan.iter()
        .map(|s| {
            let var_s =
                noise.travel_var_per_m * s.ds.abs() + noise.travel_var_per_rad * s.dphi.abs();
            let var_phi = noise.rot_var_per_rad * s.dphi.abs() + noise.rot_var_per_m * s.ds.abs();
            Step {
                ds: s.ds + var_s.sqrt() * normal(rng),
                dphi: s.dphi + var_phi.sqrt() * normal(rng),
                sees: s.sees,
            }
        })
        .collect()
}

/// The chi-square quantile (Wilson-Hilferty), good to a fraction of a percent at 100+ dof.
fn chi2_quantile(dof: f64, z: f64) -> f64 {
    let a = 2.0 / (9.0 * dof);
    dof * (1.0 - a + z * a.sqrt()).powi(3)
}

fn nees(e: &Vector3<f64>, p: &Matrix3<f64>) -> f64 {
    (e.transpose() * p.try_inverse().expect("an invertible covariance") * e)[(0, 0)]
}

/// A 20 s walk with turns both ways, tags in view most of the time.
fn tour() -> Vec<Step> {
    let mut s = straight(4.0, 0.4, true);
    s.extend(arc(4.0, 1.0, 1.5, true));
    s.extend(straight(4.0, 0.4, true));
    s.extend(arc(4.0, 0.8, -2.0, true));
    s.extend(straight(4.0, 0.5, true));
    s
}

/// Asserts the average NEES of `runs` 3-dof errors lies in its chi-square 95% interval.
fn assert_consistent(name: &str, values: &[f64]) {
    let n = values.len() as f64;
    let sum: f64 = values.iter().sum();
    let (lo, hi) = (chi2_quantile(3.0 * n, -1.96), chi2_quantile(3.0 * n, 1.96));
    assert!(
        (lo..=hi).contains(&sum),
        "{name}: average NEES {:.2} over {n} runs, 95% interval [{:.2}, {:.2}]",
        sum / n,
        lo / n,
        hi / n
    );
}

const RUNS: u64 = 60;

/// Odometry noise for the consistency tests: that of a walker whose wheels slip somewhat (the
/// shipped defaults before they were fitted to the simulator's near-perfect free-rolling wheels).
fn nees_motion() -> MotionNoiseConfig {
    MotionNoiseConfig {
        rot_var_per_rad: 0.004,
        rot_var_per_m: 0.0004,
        travel_var_per_m: 0.0004,
        travel_var_per_rad: 0.0001,
        brake_slip_var_per_m: 0.0,
    }
}
/// Where the tour starts: facing the tags of the wall at x = 5 m, 4 m ahead.
const TOUR_START: Pose2 = Pose2 {
    x: 1.0,
    y: -1.5,
    heading: 0.0,
};

#[test]
fn dead_reckoning_is_consistent_with_its_wheel_noise() {
    let config = DeadReckoningConfig::default();
    let k = config.wheel_sigma_per_sqrt_m;
    let tags = room();
    let noise = MeasurementNoise::default();
    let mut values = Vec::new();
    for seed in 0..RUNS {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut dr = DeadReckoning::new(TRACK, config.clone());
        let trace = drive(
            &mut dr,
            &tour(),
            TOUR_START,
            &tags,
            &noise,
            &mut rng,
            |s, rng| {
                let (l, r) = wheels(s.ds, s.dphi);
                (
                    l + k * l.abs().sqrt() * normal(rng),
                    r + k * r.abs().sqrt() * normal(rng),
                )
            },
        );
        let last = trace.estimate.len() - 1;
        let e = error(&trace.estimate[last].pose, &trace.truth[last]);
        values.push(nees(&e, &trace.estimate[last].covariance));
    }
    assert_consistent("dead reckoning", &values);
}

/// FastSLAM on the known map of the room, the truth drawn around the odometry by its motion model.
fn localization_nees(version: FastSlamVersion) -> Vec<f64> {
    localization_nees_with(version, FastSlamConfig::default().particles, RUNS)
}

fn localization_nees_with(version: FastSlamVersion, particles: usize, runs: u64) -> Vec<f64> {
    localization_nees_in(version, particles, runs, room())
}

fn localization_nees_in(
    version: FastSlamVersion,
    particles: usize,
    runs: u64,
    tags: Vec<(u32, Vector2<f64>)>,
) -> Vec<f64> {
    let map = tag_map(&tags);
    let noise = MeasurementNoise::default();
    let motion = nees_motion();
    let mut values = Vec::new();
    for seed in 0..runs {
        let mut rng = ChaCha8Rng::seed_from_u64(100 + seed);
        let mut f = FastSlam::new(
            version,
            FastSlamConfig {
                mode: FastSlamMode::Localization,
                particles,
                ..FastSlamConfig::default()
            },
            MotionModel::new(motion.clone(), TRACK),
            noise,
            Some(&map),
            seed,
        );
        let plan = tour();
        let truth = truth_around_odometry(&plan, &motion, &mut rng);
        let mut odometry = plan.iter();
        let trace = drive(
            &mut f,
            &truth,
            TOUR_START,
            &tags,
            &noise,
            &mut rng,
            |_, _| {
                let s = odometry.next().expect("one odometry step per true step");
                wheels(s.ds, s.dphi)
            },
        );
        let last = trace.estimate.len() - 1;
        let e = error(&trace.estimate[last].pose, &trace.truth[last]);
        values.push(nees(&e, &trace.estimate[last].covariance));
        assert_eq!(f.counts().relocalizations, 0, "seed {seed}");
    }
    values
}

/// Asserts the average NEES of `runs` 3-dof errors is under its chi-square 95% upper bound.
fn assert_not_overconfident(name: &str, values: &[f64]) {
    let n = values.len() as f64;
    let sum: f64 = values.iter().sum();
    let hi = chi2_quantile(3.0 * n, 1.96);
    assert!(
        sum <= hi,
        "{name}: average NEES {:.2} over {n} runs, above the 95% bound {:.2}",
        sum / n,
        hi / n
    );
}

// The tour ends with 5 s seeing no tag, so the last estimate carries 2 m of motion not yet drawn.
// Until the estimate moved every particle by it (`FastSlam::estimate`), the particles' heading
// spread did not swing that motion, and a few runs in 60 sat at NEES 30-75 (average 4.60 for 1.0,
// 4.18 for 2.0). After that fix the averages came out 2.2-2.9, below the interval: the odometry
// was drawn around the truth, so on straights the model's heading variance (linear in the
// *measured* |turn|, there the noise itself) was about 3.5 times the generator's. The truth is now
// drawn around the odometry at the measured step's variance (`truth_around_odometry`), which is
// what the model assumes, and the averages over five sets of 60 runs (data seeds from 100, 5000,
// 9000, 20000, 31000) are 3.23, 3.19, 3.02, 3.51, 3.23 for 1.0 and 3.42, 3.27, 3.13, 3.42, 3.26
// for 2.0, inside [2.41, 3.65].
#[test]
fn fastslam1_on_a_known_map_is_not_overconfident() {
    assert_not_overconfident("fastslam1", &localization_nees(FastSlamVersion::One));
}

#[test]
fn fastslam2_on_a_known_map_is_not_overconfident() {
    assert_not_overconfident("fastslam2", &localization_nees(FastSlamVersion::Two));
}

#[test]
fn fastslam1_on_a_known_map_is_consistent() {
    assert_consistent("fastslam1", &localization_nees(FastSlamVersion::One));
}

#[test]
fn fastslam2_on_a_known_map_is_consistent() {
    assert_consistent("fastslam2", &localization_nees(FastSlamVersion::Two));
}

/// RMS position error over a walk with few particles, precise tags and poor odometry.
fn proposal_error(version: FastSlamVersion, motion_proposal: bool, seed: u64) -> f64 {
    let tags = room();
    let map = tag_map(&tags);
    let precise = MeasurementNoise {
        range_sigma_m: 0.005,
        range_sigma_per_m: 0.0,
        bearing_sigma_rad: 0.002,
        bearing_sigma_per_m: 0.0,
    };
    let poor = MotionNoiseConfig {
        rot_var_per_rad: 0.05,
        rot_var_per_m: 0.02,
        travel_var_per_m: 0.02,
        travel_var_per_rad: 0.005,
        brake_slip_var_per_m: 0.0,
    };
    let mut f = FastSlam::new(
        version,
        FastSlamConfig {
            particles: 8,
            mode: FastSlamMode::Localization,
            ..FastSlamConfig::default()
        },
        MotionModel::new(poor.clone(), TRACK),
        precise,
        Some(&map),
        seed,
    );
    f.motion_proposal = motion_proposal;
    let mut rng = ChaCha8Rng::seed_from_u64(200 + seed);
    let trace = drive(
        &mut f,
        &tour(),
        TOUR_START,
        &tags,
        &precise,
        &mut rng,
        motion_model_odometry(&poor),
    );
    // Where tags fix the pose (two or more in view).
    let fixed: Vec<f64> = (0..trace.t.len())
        .filter(|&i| trace.seen[i] >= 2)
        .map(|i| {
            (trace.estimate[i].pose.translation() - trace.truth[i].translation()).norm_squared()
        })
        .collect();
    assert!(
        fixed.len() > 100,
        "tags in view at {} frames only",
        fixed.len()
    );
    (fixed.iter().sum::<f64>() / fixed.len() as f64).sqrt()
}

#[test]
fn fastslam2_samples_its_proposal() {
    let seeds = 0..20;
    let mean = |version, cripple| {
        seeds
            .clone()
            .map(|s| proposal_error(version, cripple, s))
            .sum::<f64>()
            / 20.0
    };
    let two = mean(FastSlamVersion::Two, false);
    let one = mean(FastSlamVersion::One, false);
    let from_motion = mean(FastSlamVersion::Two, true);
    // The precise tags fix the pose to millimetres; 8 particles drawn from the motion model
    // (spread of centimetres per frame) cannot get near that, a proposal drawn from the
    // measurements can.
    assert!(
        two < 0.3 * from_motion && two < 0.3 * one,
        "rms error: 2.0 {two:.4} m, 2.0 drawing from the motion model {from_motion:.4} m, 1.0 {one:.4} m"
    );
}

/// A walk that maps the tags ahead, then 40 s blind while circling once to the left (the
/// odometry reading 20% more turn than there was: 72 degrees off at the end), then tags in view
/// again. Returns the seconds from the tags' return to the first frame from which the estimate
/// stays within 0.3 m and 0.15 rad of the truth to the end, if any.
fn blind_turn(
    version: FastSlamVersion,
    config: FastSlamConfig,
    seed: u64,
) -> (Option<f64>, FastSlam) {
    let tags = room();
    let noise = MeasurementNoise::default();
    let mut f = FastSlam::new(
        version,
        config,
        MotionModel::new(crate::localize::test_room::slipping_robot_noise(), TRACK),
        noise,
        None,
        seed,
    );
    let mut script = straight(10.0, 0.2, true);
    script.extend(arc(40.0, 0.6, 2.0 * std::f64::consts::PI, false));
    script.extend(straight(20.0, 0.1, true));
    let back = 50.0;
    let mut rng = ChaCha8Rng::seed_from_u64(300 + seed);
    let trace = drive(
        &mut f,
        &script,
        Pose2::new(-1.0, 0.0, 0.0),
        &tags,
        &noise,
        &mut rng,
        |s, _| wheels(s.ds, 1.2 * s.dphi),
    );
    let ok = |i: usize| {
        let e = error(&trace.estimate[i].pose, &trace.truth[i]);
        e.xy().norm() < 0.3 && e.z.abs() < 0.15
    };
    let n = trace.t.len();
    let mut found = None;
    for i in (0..n).rev() {
        if trace.t[i] <= back || !ok(i) {
            break;
        }
        found = Some(trace.t[i] - back);
    }
    // Lost at the tags' return: the odometry's heading is far off.
    let at_back = trace.t.iter().position(|t| *t > back).unwrap();
    let e = error(&trace.estimate[at_back].pose, &trace.truth[at_back]);
    assert!(e.z.abs() > 0.5, "seed {seed}: not lost at all ({e})");
    (found, f)
}

#[test]
fn after_a_blind_turn_on_biased_odometry_fastslam_relocalizes_within_10_s() {
    for version in [FastSlamVersion::One, FastSlamVersion::Two] {
        for seed in 0..10 {
            let (found, f) = blind_turn(version, FastSlamConfig::default(), seed);
            let counts = f.counts();
            assert!(
                found.is_some_and(|s| s <= 10.0),
                "{version:?} seed {seed}: relocalized after {found:?} s, {counts:?}"
            );
            assert!(counts.relocalizations >= 1, "{counts:?}");
        }
    }
}

#[test]
fn without_relocalization_the_blind_turn_stays_lost() {
    // The same walks with relocalization off: every observation is gated to the end. This is
    // what the test above would see if the mechanism did nothing.
    for version in [FastSlamVersion::One, FastSlamVersion::Two] {
        for seed in 0..3 {
            let config = FastSlamConfig {
                relocalize_after_gated_frames: 0,
                ..FastSlamConfig::default()
            };
            let (found, f) = blind_turn(version, config, seed);
            assert_eq!(found, None, "{version:?} seed {seed}");
            assert_eq!(f.counts().relocalizations, 0);
            assert!(f.counts().gated > 50, "{:?}", f.counts());
        }
    }
}
