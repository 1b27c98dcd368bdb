use super::*;
use crate::config::{MappedTag, MotionNoiseConfig};
use crate::localize::{integrate_arc, range_bearing, Localizer, Observations, OdometryDelta};
use crate::sensors::LandmarkObservation;
use rand::Rng;
use rand_distr::StandardNormal;

const TRACK: f64 = 0.64;

fn zero_motion_noise() -> MotionNoiseConfig {
    MotionNoiseConfig {
        rot_var_per_rad: 0.0,
        rot_var_per_m: 0.0,
        travel_var_per_m: 0.0,
        travel_var_per_rad: 0.0,
        brake_slip_var_per_m: 0.0,
    }
}

fn filter(version: FastSlamVersion, noise: MotionNoiseConfig, seed: u64) -> FastSlam {
    FastSlam::new(
        version,
        FastSlamConfig::default(),
        MotionModel::new(noise, TRACK),
        MeasurementNoise::default(),
        None,
        seed,
    )
}

/// Tags on the walls of a 10 x 7 m room, like the obstacle course.
fn room_landmarks() -> Vec<(u32, Vector2<f64>)> {
    let mut v = Vec::new();
    let mut id = 0;
    for k in 0..5 {
        v.push((id, Vector2::new(1.0 + 2.0 * k as f64, -1.0)));
        id += 1;
        v.push((id, Vector2::new(1.0 + 2.0 * k as f64, 6.0)));
        id += 1;
    }
    for y in [0.5, 2.5, 4.5] {
        v.push((id, Vector2::new(10.5, y)));
        id += 1;
        v.push((id, Vector2::new(-0.5, y)));
        id += 1;
    }
    v
}

/// The true wheel travels of a rounded-rectangle loop, 10 ms steps.
fn loop_wheels() -> Vec<(f64, f64)> {
    let mut w = Vec::new();
    for lap in 0..2 {
        let _ = lap;
        for (straight, turn) in [(8.0, true), (4.0, true), (8.0, true), (4.0, true)] {
            for _ in 0..(straight / 0.01) as usize {
                w.push((0.01, 0.01));
            }
            if turn {
                // A quarter turn left on a 0.8 m radius.
                let (r_in, r_out) = (0.8 - TRACK / 2.0, 0.8 + TRACK / 2.0);
                let n = 126;
                let dphi = std::f64::consts::FRAC_PI_2 / n as f64;
                for _ in 0..n {
                    w.push((r_in * dphi, r_out * dphi));
                }
            }
        }
    }
    w
}

/// Range-bearing observations of the landmarks within 4 m and 30 deg of the heading.
fn observe<R: Rng>(
    pose: &Pose2,
    t: f64,
    landmarks: &[(u32, Vector2<f64>)],
    noise: Option<(&MeasurementNoise, &mut R)>,
) -> Vec<LandmarkObservation> {
    let mut out = Vec::new();
    let mut noise = noise;
    for (id, m) in landmarks {
        let z = range_bearing::predict(pose, m);
        if z.x > 4.0 || z.y.abs() > 0.52 {
            continue;
        }
        let (mut r, mut b) = (z.x, z.y);
        if let Some((n, rng)) = noise.as_mut() {
            let c = n.covariance(z.x);
            r += c[(0, 0)].sqrt() * rng.sample::<f64, _>(StandardNormal);
            b += c[(1, 1)].sqrt() * rng.sample::<f64, _>(StandardNormal);
        }
        out.push(LandmarkObservation {
            t,
            id: *id,
            range: r,
            bearing: b,
        });
    }
    out
}

struct Walk {
    truth: Vec<Pose2>,
    estimate: Vec<Pose2>,
    dead_reckoning: Vec<Pose2>,
}

/// Drives `f` around the loop: odometry from the measured wheels (the left one under-reading by
/// `slip` while "braked" on the straights), a frame of observations every 10 steps.
fn walk(f: &mut FastSlam, slip: f64, measurement_noise: bool, seed: u64) -> Walk {
    walk_with(f, slip, measurement_noise, seed, |_, _| {})
}

/// [`walk`], calling `after_frame` with the filter and the true pose after each frame.
fn walk_with(
    f: &mut FastSlam,
    slip: f64,
    measurement_noise: bool,
    seed: u64,
    mut after_frame: impl FnMut(&FastSlam, &Pose2),
) -> Walk {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let lms = room_landmarks();
    let noise = MeasurementNoise::default();
    let start = Pose2::new(1.0, 0.0, 0.0);
    f.reset(start, 0.0);
    let (mut truth, mut dr) = (start, start);
    let mut w = Walk {
        truth: Vec::new(),
        estimate: Vec::new(),
        dead_reckoning: Vec::new(),
    };
    for (k, (l, r)) in loop_wheels().into_iter().enumerate() {
        let t = (k + 1) as f64 * 0.01;
        truth = integrate_arc(&truth, l, r, TRACK);
        let braked = l == r;
        let measured_l = if braked { l * (1.0 - slip) } else { l };
        dr = integrate_arc(&dr, measured_l, r, TRACK);
        f.predict(&OdometryDelta {
            t,
            dt: 0.01,
            left_m: measured_l,
            right_m: r,
            brake_left: if braked { 0.6 } else { 0.0 },
            brake_right: 0.0,
        });
        if k % 10 == 9 {
            let obs = if measurement_noise {
                observe(&truth, t, &lms, Some((&noise, &mut rng)))
            } else {
                observe::<ChaCha8Rng>(&truth, t, &lms, None)
            };
            f.correct(&Observations {
                t,
                landmarks: &obs,
                ..Default::default()
            });
            check_invariants(f);
            after_frame(f, &truth);
            w.truth.push(truth);
            w.estimate.push(f.estimate().pose);
            w.dead_reckoning.push(dr);
        }
    }
    w
}

fn check_invariants(f: &FastSlam) {
    let sum: f64 = f.log_weights().iter().map(|w| w.exp()).sum();
    assert!((sum - 1.0).abs() < 1e-9, "weights sum to {sum}");
    for i in 0..f.particle_count() {
        let (pose, map) = f.particle(i).unwrap();
        assert!(pose.is_finite());
        for (id, lm) in map.iter() {
            let c = lm.covariance;
            assert!(
                (c[(0, 1)] - c[(1, 0)]).abs() < 1e-12,
                "landmark {id} not symmetric"
            );
            assert!(
                c[(0, 0)] > 0.0 && c.determinant() > 0.0,
                "landmark {id} covariance not positive definite: {c}"
            );
        }
    }
    let e = f.estimate().covariance;
    assert!((e - e.transpose()).abs().max() < 1e-12);
}

fn rms(a: &[Pose2], b: &[Pose2]) -> f64 {
    let s: f64 = a
        .iter()
        .zip(b)
        .map(|(p, q)| (p.translation() - q.translation()).norm_squared())
        .sum();
    (s / a.len() as f64).sqrt()
}

#[test]
fn zero_motion_noise_and_perfect_measurements_reproduce_the_true_path() {
    for version in [FastSlamVersion::One, FastSlamVersion::Two] {
        let mut f = filter(version, zero_motion_noise(), 1);
        let w = walk(&mut f, 0.0, false, 1);
        for (e, t) in w.estimate.iter().zip(&w.truth) {
            assert!(
                (e.translation() - t.translation()).norm() < 1e-9
                    && crate::geometry::angle_diff(e.heading, t.heading).abs() < 1e-9,
                "{version:?}: {e:?} vs {t:?}"
            );
        }
        // The landmarks it mapped sit where they are.
        let truth = room_landmarks();
        let mapped = f.landmarks();
        assert!(mapped.len() >= 10, "{version:?} mapped {}", mapped.len());
        for (id, lm) in mapped {
            let (_, m) = truth.iter().find(|(i, _)| *i == id).unwrap();
            assert!((lm.mean - m).norm() < 1e-9, "{version:?} landmark {id}");
        }
        assert_eq!(f.counts().gated, 0);
    }
}

/// A 4 % slip on the straights of a room loop with tags on the walls, 20 seeds per version:
/// FastSLAM's error is a small fraction of dead reckoning's at the median, and no seed loses
/// itself. (A particle filter has a tail: on one seed in twenty FastSLAM 2.0 ends near half
/// of dead reckoning's error.)
/// What the tag detector is told to look for: the mapped landmarks in view relative to the
/// walker. Over seeds of walks with and without slip, the true relative positions lie within
/// the stated spread with the detector's floors added (the normalised error's tail beyond
/// chi-square's 99.7 % is small), and that spread is a small fraction of the pose's and the
/// map's covariances added, which ignore that the two drift together.
#[test]
fn landmarks_from_the_walker_state_the_spread_of_the_map_relative_to_the_pose() {
    let lms = room_landmarks();
    let floors = crate::config::RegionConfig::default();
    for slip in [0.0, 0.05] {
        let (mut n, mut relative_trace, mut added_trace) = (0usize, 0.0, 0.0);
        let (mut beyond, mut beyond_floored) = (0usize, 0usize);
        for seed in 0..8 {
            let mut f = filter(FastSlamVersion::Two, MotionNoiseConfig::default(), seed);
            walk_with(&mut f, slip, true, seed, |f, truth| {
                let e = f.estimate();
                let best: std::collections::HashMap<u32, LandmarkEstimate> =
                    f.landmarks().into_iter().collect();
                for l in f.landmarks_from_walker() {
                    let true_xy = lms.iter().find(|(id, _)| *id == l.id).unwrap().1;
                    let seen = truth.inverse_transform_point(true_xy);
                    // Those in view (as `observe` sees them).
                    if seen.norm() > 4.0 || seen.y.atan2(seen.x).abs() > 0.52 {
                        continue;
                    }
                    let d = seen - l.mean;
                    let nees =
                        |c: &Matrix2<f64>| (d.transpose() * c.try_inverse().unwrap() * d)[(0, 0)];
                    n += 1;
                    beyond += (nees(&l.covariance) > 11.62) as usize;
                    let floored =
                        crate::landmarks::TagForecast::new(l.id, l.mean, l.covariance, &floors);
                    beyond_floored += (nees(&floored.covariance) > 11.62) as usize;
                    relative_trace += l.covariance.trace();
                    let m = &best[&l.id];
                    let (_, added) = e.pose.inverse_transform_point_with_covariance(
                        m.mean,
                        &e.covariance,
                        &m.covariance,
                    );
                    added_trace += added.trace();
                }
            });
        }
        let tail = |k: usize| k as f64 / n as f64;
        println!(
            "slip {slip}: {n} landmark-frames in view; beyond 99.7 %: {:.2} % ({:.2} % with the floors); mean trace {:.5} m^2 relative, {:.5} added",
            100.0 * tail(beyond),
            100.0 * tail(beyond_floored),
            relative_trace / n as f64,
            added_trace / n as f64
        );
        assert!(n > 3000, "{n}");
        assert!(
            tail(beyond_floored) < 0.01,
            "slip {slip}: {}",
            tail(beyond_floored)
        );
        assert!(
            relative_trace < 0.05 * added_trace,
            "{relative_trace} vs {added_trace}"
        );
    }
}

#[test]
fn slip_is_corrected_by_the_landmarks() {
    for version in [FastSlamVersion::One, FastSlamVersion::Two] {
        let mut ratios = Vec::new();
        for seed in 0..20 {
            let mut f = filter(
                version,
                crate::localize::test_room::slipping_robot_noise(),
                seed,
            );
            let w = walk(&mut f, 0.04, true, seed);
            let (slam, dr) = (rms(&w.estimate, &w.truth), rms(&w.dead_reckoning, &w.truth));
            assert!(dr > 0.5, "the slip should hurt dead reckoning: {dr}");
            assert!(f.counts().resamples > 0 && f.counts().observations_used > 100);
            ratios.push(slam / dr);
        }
        let mut sorted = ratios.clone();
        sorted.sort_by(f64::total_cmp);
        let (median, worst) = (sorted[10], sorted[19]);
        assert!(
            median < 0.2,
            "{version:?}: median ratio {median}, {ratios:.3?}"
        );
        assert!(
            worst < 0.6,
            "{version:?}: worst ratio {worst}, {ratios:.3?}"
        );
        assert!(
            sorted[17] < 1.0 / 3.0,
            "{version:?}: more than two seeds above a third, {ratios:.3?}"
        );
    }
}

#[test]
fn same_seed_same_result_other_seed_other_result() {
    let run = |seed| {
        let mut f = filter(FastSlamVersion::Two, MotionNoiseConfig::default(), seed);
        walk(&mut f, 0.04, true, 5).estimate
    };
    assert_eq!(run(7), run(7));
    assert_ne!(run(7), run(8));
}

#[test]
fn a_landmark_seen_repeatedly_from_a_known_pose_converges_to_its_position() {
    for version in [FastSlamVersion::One, FastSlamVersion::Two] {
        let mut f = filter(version, zero_motion_noise(), 3);
        let pose = Pose2::new(0.5, -0.3, 0.4);
        f.reset(pose, 0.0);
        let m = Vector2::new(3.0, 1.0);
        let noise = MeasurementNoise::default();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut first_trace = None;
        for k in 0..400 {
            let obs = observe(&pose, k as f64 * 0.1, &[(5, m)], Some((&noise, &mut rng)));
            assert_eq!(obs.len(), 1);
            f.correct(&Observations {
                t: k as f64 * 0.1,
                landmarks: &obs,
                ..Default::default()
            });
            check_invariants(&f);
            let lm = f.landmarks()[0].1;
            first_trace.get_or_insert(lm.covariance.trace());
        }
        let lm = f.landmarks()[0].1;
        // 400 observations: the error shrinks like 1/sqrt(n), the covariance like 1/n.
        assert!(
            (lm.mean - m).norm() < 0.02,
            "{version:?}: {} off",
            (lm.mean - m).norm()
        );
        assert!(lm.covariance.trace() < first_trace.unwrap() / 100.0);
        assert_eq!(lm.observations, 400);
        // The pose did not move (zero motion noise, nothing to move it).
        let e = f.estimate().pose;
        assert!((e.translation() - pose.translation()).norm() < 1e-9);
    }
}

fn tag(id: u32, x: f64, y: f64) -> MappedTag {
    MappedTag {
        id,
        position_m: [x, y],
        covariance_m2: [1e-4, 0.0, 1e-4],
        observations: 0,
    }
}

#[test]
fn bad_observations_are_counted_and_change_nothing() {
    let mut f = filter(FastSlamVersion::Two, MotionNoiseConfig::default(), 4);
    let good = LandmarkObservation {
        t: 0.1,
        id: 1,
        range: 2.0,
        bearing: 0.1,
    };
    let bad = [
        LandmarkObservation {
            id: 10,
            range: 0.0,
            ..good
        },
        LandmarkObservation {
            id: 11,
            range: -1.0,
            ..good
        },
        LandmarkObservation {
            id: 12,
            range: f64::NAN,
            ..good
        },
        LandmarkObservation {
            id: 13,
            bearing: f64::INFINITY,
            ..good
        },
    ];
    let report = f.correct(&Observations {
        t: 0.1,
        landmarks: &bad,
        ..Default::default()
    });
    assert_eq!((report.used, report.rejected), (0, 4));
    assert_eq!(f.counts().bad_measurements, 4);
    assert!(f.landmarks().is_empty());
    // The same id twice in one frame: ambiguous, both dropped; a third id still used.
    let dup = [
        good,
        LandmarkObservation { range: 2.5, ..good },
        LandmarkObservation { id: 2, ..good },
    ];
    let report = f.correct(&Observations {
        t: 0.2,
        landmarks: &dup,
        ..Default::default()
    });
    assert_eq!((report.used, report.rejected), (1, 2));
    assert_eq!(f.counts().duplicate_ids, 2);
    let ids: Vec<u32> = f.landmarks().iter().map(|(id, _)| *id).collect();
    assert_eq!(ids, vec![2]);
    check_invariants(&f);
}

#[test]
fn a_moved_tag_is_gated_and_counted() {
    let mut f = filter(FastSlamVersion::Two, MotionNoiseConfig::default(), 5);
    let pose = Pose2::IDENTITY;
    let m = Vector2::new(2.0, 0.0);
    for k in 0..5 {
        let obs = observe::<ChaCha8Rng>(&pose, k as f64, &[(3, m)], None);
        f.correct(&Observations {
            t: k as f64,
            landmarks: &obs,
            ..Default::default()
        });
    }
    let before = f.landmarks()[0].1;
    // Someone moved the tag 1 m to the left.
    let obs = observe::<ChaCha8Rng>(&pose, 6.0, &[(3, Vector2::new(2.0, 1.0))], None);
    let report = f.correct(&Observations {
        t: 6.0,
        landmarks: &obs,
        ..Default::default()
    });
    assert_eq!((report.used, report.rejected), (0, 1));
    assert_eq!(f.counts().gated, 1);
    assert_eq!(f.landmarks()[0].1, before);
    let sum: f64 = f.log_weights().iter().map(|w| w.exp()).sum();
    assert!((sum - 1.0).abs() < 1e-9);
}

#[test]
fn on_a_known_map_unknown_ids_are_counted_and_ignored_and_landmarks_stay_fixed() {
    let map = TagMap {
        source: "survey".into(),
        tag: vec![tag(0, 3.0, 0.0), tag(1, 3.0, 2.0)],
    };
    let mut f = FastSlam::new(
        FastSlamVersion::Two,
        FastSlamConfig {
            mode: crate::config::FastSlamMode::Localization,
            ..FastSlamConfig::default()
        },
        MotionModel::new(MotionNoiseConfig::default(), TRACK),
        MeasurementNoise::default(),
        Some(&map),
        6,
    );
    // Start 0.3 m off in y: the known tags pull the estimate to the truth.
    let truth = Pose2::new(0.0, 0.3, 0.0);
    f.reset(Pose2::new(0.0, 0.0, 0.0), 0.0);
    let lms = [
        (0, Vector2::new(3.0, 0.0)),
        (1, Vector2::new(3.0, 2.0)),
        (9, Vector2::new(2.0, 0.5)),
    ];
    // A little motion so the proposal has spread to move with.
    for k in 0..50 {
        f.predict(&OdometryDelta {
            t: k as f64 * 0.01,
            dt: 0.01,
            left_m: 0.0,
            right_m: 0.0,
            brake_left: 0.0,
            brake_right: 0.0,
        });
    }
    let before = f.landmarks();
    // Widen the particle cloud as the walker had moved: draw the particles around the start.
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for p in &mut f.particles {
        p.pose.y += 0.2 * rng.sample::<f64, _>(StandardNormal);
    }
    for k in 0..20 {
        let obs = observe::<ChaCha8Rng>(&truth, k as f64, &lms, None);
        assert_eq!(obs.len(), 3);
        f.correct(&Observations {
            t: k as f64,
            landmarks: &obs,
            ..Default::default()
        });
    }
    assert_eq!(f.counts().unknown_ids, 20);
    assert_eq!(f.counts().new_landmarks, 0);
    assert_eq!(f.landmarks(), before);
    let e = f.estimate().pose;
    assert!((e.y - 0.3).abs() < 0.05, "{e:?}");
}

#[test]
fn localization_mode_without_a_map_is_an_error() {
    let config = crate::config::LocalizerConfig {
        kind: crate::config::LocalizerKind::FastSlam2,
        fastslam: FastSlamConfig {
            mode: crate::config::FastSlamMode::Localization,
            ..FastSlamConfig::default()
        },
        ..Default::default()
    };
    let odo = crate::config::OdometryCalibration::from_walker(
        &crate::config::Calibration::builtin().walker,
        &crate::config::Calibration::builtin().encoders,
    );
    let setup = crate::localize::LocalizerSetup::new(&config, &odo, 0);
    let e = crate::localize::build_localizer(config.kind, &setup).err();
    assert_eq!(e, Some(crate::localize::LocalizeError::NoTagMap));
}

#[test]
fn resampling_shares_landmark_maps_instead_of_copying_them() {
    // Wide motion noise, so the filter resamples often.
    let wide = MotionNoiseConfig {
        rot_var_per_rad: 0.004,
        rot_var_per_m: 0.0004,
        travel_var_per_m: 0.0004,
        travel_var_per_rad: 0.0001,
        ..MotionNoiseConfig::default()
    };
    let mut f = filter(FastSlamVersion::Two, wide, 9);
    walk(&mut f, 0.04, true, 9);
    assert!(f.counts().resamples > 0);
    // After resampling, particles descending from one parent hold the same landmark nodes for
    // every landmark neither has updated since (those not seen in the last frames): most
    // particles share a node with some other particle.
    let n = f.particle_count();
    let maps: Vec<&LandmarkMap> = (0..n).map(|i| f.particle(i).unwrap().1).collect();
    let ids: Vec<u32> = maps[0].iter().iter().map(|(id, _)| *id).collect();
    let sharing = (0..n)
        .filter(|&i| {
            (0..n).any(|j| {
                j != i
                    && ids
                        .iter()
                        .any(|&id| maps[i].shares_landmark_with(maps[j], id))
            })
        })
        .count();
    assert!(
        sharing > n / 2,
        "only {sharing} of {n} particles share a landmark node with another"
    );
}

/// The room loop with a braked left wheel under-reading 5 %, no tags in view: FastSLAM is only
/// its prediction. Fused with the scan matches it follows the room; on the encoders alone it
/// drifts as they do.
#[test]
fn with_fused_motion_and_no_tags_fastslam_follows_the_walls_not_the_slipping_wheel() {
    use crate::config::{FastSlamMotion, LocalizerConfig, LocalizerKind};
    use crate::localize::test_room::walk;
    use crate::localize::{build_localizer, LocalizerSetup};
    let odometry = crate::config::OdometryCalibration {
        counts_per_revolution: 1024.0,
        wheel_diameter_left_m: 0.204,
        wheel_diameter_right_m: 0.204,
        track_m: crate::localize::test_room::TRACK,
        sign_left: 1,
        sign_right: 1,
        counter_bits: 32,
        max_wheel_speed_m_per_s: 3.0,
    };
    for kind in [LocalizerKind::FastSlam1, LocalizerKind::FastSlam2] {
        for seed in 0..4 {
            let run = |motion: FastSlamMotion| {
                let mut config = LocalizerConfig::default();
                config.fastslam.motion = motion;
                let setup = LocalizerSetup::new(&config, &odometry, seed);
                let mut f = build_localizer(kind, &setup).unwrap();
                let w = walk(f.as_mut(), 0.05);
                (w, f.counts())
            };
            let (fused, counts) = run(FastSlamMotion::Fused);
            let (encoders, _) = run(FastSlamMotion::Encoders);
            assert!(fused.dr_error > 0.3, "{}", fused.dr_error);
            assert!(
                fused.pf_error < fused.dr_error / 3.0,
                "{kind:?} seed {seed}: fused {} vs dead reckoning {}",
                fused.pf_error,
                fused.dr_error
            );
            assert!(
                fused.pf_error < encoders.pf_error / 2.0,
                "{kind:?} seed {seed}: fused {} vs encoders {}",
                fused.pf_error,
                encoders.pf_error
            );
            assert!(counts.fallbacks < 10, "{counts:?}");
        }
    }
}

#[test]
fn with_fused_motion_a_defensive_share_of_particles_moves_by_the_encoders_alone() {
    use crate::config::{FusionConfig, ScanMatchingConfig};
    let shares = |fraction: f64, fused: bool| {
        let mut config = FastSlamConfig {
            encoder_fraction: fraction,
            ..FastSlamConfig::default()
        };
        config.particles = 100;
        let model = MotionModel::new(zero_motion_noise(), TRACK);
        let mut f = FastSlam::new(
            FastSlamVersion::Two,
            config,
            model.clone(),
            MeasurementNoise::default(),
            None,
            0,
        );
        if fused {
            f = f.with_scan_odometry(ScanOdometry::new(
                ScanMatchingConfig::default(),
                FusionConfig::default(),
                model,
            ));
        }
        (0..f.particle_count())
            .filter(|&i| f.moved_by_encoders(i))
            .collect::<Vec<_>>()
    };
    let tenth = shares(0.1, true);
    assert_eq!(tenth.len(), 10);
    // Evenly spread over the indices (resampling keeps parents in order).
    assert!(tenth.windows(2).all(|w| w[1] - w[0] == 10), "{tenth:?}");
    assert!(shares(0.0, true).is_empty());
    assert_eq!(shares(1.0, true).len(), 100);
    // With the encoders as the only source there is nothing to defend against.
    assert!(shares(0.5, false).is_empty());
}
