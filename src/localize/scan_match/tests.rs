use super::*;
use crate::config::{FusionConfig, MotionNoiseConfig};
use crate::localize::{Localizer, MotionModel, Observations, OdometryDelta, ScanMatching};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

type Segment = (Vector2<f64>, Vector2<f64>);

fn seg(ax: f64, ay: f64, bx: f64, by: f64) -> Segment {
    (Vector2::new(ax, ay), Vector2::new(bx, by))
}

/// A depth-camera-like scan from `pose`: rays over `fov` every 0.2 degree to the nearest
/// segment within 8 m, range noise `sigma`, in the walker frame.
fn scan(
    walls: &[Segment],
    pose: &Pose2,
    fov: f64,
    sigma: f64,
    rng: &mut ChaCha8Rng,
) -> Vec<Vector2<f64>> {
    let n = (fov.to_degrees() / 0.2) as usize;
    let mut out = Vec::new();
    for i in 0..=n {
        let a = -0.5 * fov + fov * i as f64 / n as f64;
        let dir = Vector2::new((pose.heading + a).cos(), (pose.heading + a).sin());
        let o = pose.translation();
        let mut best = f64::INFINITY;
        for (p, q) in walls {
            let e = q - p;
            let den = dir.x * (-e.y) - dir.y * (-e.x);
            if den.abs() < 1e-12 {
                continue;
            }
            let w = p - o;
            let t = (w.x * (-e.y) - w.y * (-e.x)) / den;
            let u = (dir.x * w.y - dir.y * w.x) / den;
            if t > 0.0 && (0.0..=1.0).contains(&u) {
                best = best.min(t);
            }
        }
        if best < 8.0 {
            let r = best + sigma * rng.sample::<f64, _>(StandardNormal);
            out.push(Vector2::new(r * a.cos(), r * a.sin()));
        }
    }
    out
}

fn room() -> Vec<Segment> {
    vec![
        seg(-2.0, -2.0, 5.0, -2.0),
        seg(5.0, -2.0, 5.0, 2.5),
        seg(5.0, 2.5, -2.0, 2.5),
        seg(-2.0, 2.5, -2.0, -2.0),
        // A cupboard against the right wall.
        seg(2.0, -2.0, 2.0, -1.4),
        seg(2.0, -1.4, 3.0, -1.4),
        seg(3.0, -1.4, 3.0, -2.0),
    ]
}

fn corner() -> Vec<Segment> {
    vec![seg(-1.0, 2.0, 4.0, 2.0), seg(4.0, 2.0, 4.0, -3.0)]
}

/// A map from one scan at `start`, then the scan at `truth` registered from `guess`.
fn match_once(
    walls: &[Segment],
    start: Pose2,
    truth: Pose2,
    guess: Pose2,
    fov: f64,
    outliers: f64,
    seed: u64,
) -> ScanMatchReport {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut m = ScanMatcher::new(ScanMatchingConfig::default());
    let first = scan(walls, &start, fov, 0.0, &mut rng);
    let r0 = m.register(&first, &start);
    assert_eq!(r0.status, MatchStatus::Fallback(FallbackReason::EmptyMap));
    m.commit(&start);
    let mut pts = scan(walls, &truth, fov, 0.002, &mut rng);
    let n_out = (outliers / (1.0 - outliers) * pts.len() as f64) as usize;
    for _ in 0..n_out {
        pts.push(Vector2::new(
            rng.random_range(0.5..4.0),
            rng.random_range(-2.0..2.0),
        ));
    }
    m.register(&pts, &guess)
}

fn error(a: &Pose2, b: &Pose2) -> (f64, f64) {
    (
        (a.translation() - b.translation()).norm(),
        crate::geometry::angle_diff(a.heading, b.heading).abs(),
    )
}

#[test]
fn a_corner_displacement_is_recovered_to_millimetres() {
    let start = Pose2::new(0.0, 0.0, 0.3);
    for (k, (dx, dy, dh)) in [(0.1, 0.03, 0.02), (0.05, -0.04, -0.03), (0.12, 0.0, 0.0)]
        .iter()
        .enumerate()
    {
        let truth = start * Pose2::new(*dx, *dy, *dh);
        let guess = truth * Pose2::new(0.04, -0.03, 0.015);
        let r = match_once(&corner(), start, truth, guess, 1.6, 0.0, k as u64);
        assert_eq!(r.status, MatchStatus::Matched, "{r:?}");
        let (et, eh) = error(&r.pose, &truth);
        assert!(et < 0.003 && eh < 0.002, "error {et} m {eh} rad: {r:?}");
        assert!(
            r.quality.inlier_fraction > 0.9 && r.quality.rms_residual_m < 0.03,
            "{r:?}"
        );
        assert!(r.quality.covariance.is_some() && r.quality.condition.is_finite());
    }
}

#[test]
fn a_room_displacement_is_recovered_despite_a_fifth_of_outliers() {
    let start = Pose2::new(0.5, 0.2, 0.0);
    for seed in 0..5 {
        let mut rng = ChaCha8Rng::seed_from_u64(100 + seed);
        let d = Pose2::new(
            rng.random_range(0.0..0.15),
            rng.random_range(-0.05..0.05),
            rng.random_range(-0.05..0.05),
        );
        let truth = start * d;
        let guess = truth * Pose2::new(0.05, 0.03, -0.02);
        let r = match_once(&room(), start, truth, guess, 1.0, 0.2, seed);
        assert_eq!(r.status, MatchStatus::Matched, "{r:?}");
        let (et, eh) = error(&r.pose, &truth);
        assert!(
            et < 0.005 && eh < 0.003,
            "seed {seed}: error {et} m {eh} rad"
        );
        // Most of the outliers are recognised as such.
        assert!(r.quality.inlier_fraction < 0.9, "{r:?}");
    }
}

#[test]
fn a_single_wall_constrains_only_the_motion_across_it() {
    // A wall 2 m ahead along y: nothing fixes the motion along it.
    let wall = [seg(2.0, -6.0, 2.0, 6.0)];
    let start = Pose2::IDENTITY;
    let truth = Pose2::new(0.1, 0.05, 0.0);
    let guess = Pose2::new(0.13, 0.0, 0.0);
    let r = match_once(&wall, start, truth, guess, 1.0, 0.0, 7);
    assert!(
        matches!(r.status, MatchStatus::Partial { unconstrained: 1 }),
        "{r:?}"
    );
    assert!(r.quality.covariance.is_none());
    // Across the wall (x) the match is right; along it (y) it has no information.
    assert!((r.pose.x - truth.x).abs() < 0.003, "{r:?}");
    let info = r.quality.information;
    assert!(info[(1, 1)] < 1e-6 * info[(0, 0)], "{info}");
    // On a braked walk the match fixes the skid in the directions it constrains: the encoders
    // counted 0.13 m on each wheel, the braked left one went 0.16 m (a turn of -0.047 rad).
    // The match gives x and the heading; y comes from the wheels' arc, not from the match.
    let b = 0.64;
    let truth = crate::localize::integrate_arc(&start, 0.16, 0.13, b);
    let r = match_once(&wall, start, truth, guess, 1.0, 0.0, 7);
    assert!(
        matches!(r.status, MatchStatus::Partial { unconstrained: 1 }),
        "{r:?}"
    );
    let model = MotionModel::new(MotionNoiseConfig::default(), b);
    let mut enc = crate::localize::Increment::default();
    enc.add(
        &OdometryDelta {
            t: 0.1,
            dt: 0.1,
            left_m: 0.13,
            right_m: 0.13,
            brake_left: 0.3,
            ..Default::default()
        },
        &model,
    );
    let inc = r.increment_from(&start).unwrap();
    let f = crate::localize::fused_motion::fuse(&enc, Some(&inc), &FusionConfig::default(), b);
    let p = f.increment.relative;
    assert!(
        (p.x - truth.x).abs() < 0.003
            && (p.y - truth.y).abs() < 0.002
            && (p.heading - truth.heading).abs() < 0.003,
        "{p:?} vs {truth:?}"
    );
    // A disagreement no skid of the braked wheel explains (the walker 3 cm short of both
    // wheels' counts, the unbraked one's being right): the match's x is dropped, and the motion
    // stays the encoders' 0.13 m straight on, not the match's 0.1 m.
    let short = match_once(&wall, start, Pose2::new(0.1, 0.0, 0.0), guess, 1.0, 0.0, 7);
    let inc = short.increment_from(&start).unwrap();
    let f = crate::localize::fused_motion::fuse(&enc, Some(&inc), &FusionConfig::default(), b);
    let p = f.increment.relative;
    assert!(
        (p.x - 0.13).abs() < 0.002 && p.y.abs() < 0.001 && p.heading.abs() < 0.003,
        "{f:?}"
    );
}

#[test]
fn frames_without_structure_fall_back_without_panicking() {
    let mut m = ScanMatcher::new(ScanMatchingConfig::default());
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let first = scan(&room(), &Pose2::IDENTITY, 1.0, 0.0, &mut rng);
    m.register(&first, &Pose2::IDENTITY);
    m.commit(&Pose2::IDENTITY);
    let p = Pose2::new(0.05, 0.0, 0.0);
    let nan = vec![Vector2::new(f64::NAN, 1.0); 500];
    let cases: Vec<(&str, Vec<Vector2<f64>>)> = vec![
        ("empty", vec![]),
        ("one point", vec![Vector2::new(2.0, 0.0)]),
        ("one point repeated", vec![Vector2::new(2.0, 0.0); 300]),
        ("NaNs", nan),
        ("far away", vec![Vector2::new(50.0, 0.0); 300]),
        (
            "infinite",
            vec![Vector2::new(f64::INFINITY, f64::NEG_INFINITY); 300],
        ),
    ];
    for (what, pts) in cases {
        let r = m.register(&pts, &p);
        assert_eq!(
            r.status,
            MatchStatus::Fallback(FallbackReason::TooFewPoints),
            "{what}"
        );
        assert_eq!(r.pose, p, "{what}");
        assert!(r.increment_from(&Pose2::IDENTITY).is_none());
    }
    let r = m.register(&[Vector2::new(f64::NAN, 1.0); 7], &p);
    assert_eq!(r.non_finite, 7);
    // A non-finite prediction is refused, never propagated.
    let r = m.register(&first, &Pose2::new(f64::NAN, 0.0, 0.0));
    assert!(r.is_fallback());
}

#[test]
fn points_all_at_one_range_leave_the_heading_to_the_encoders() {
    // A round room seen from its centre: every point at 3 m, every normal through the walker,
    // so a turn changes nothing the scan can see.
    let circle: Vec<Segment> = (0..360)
        .map(|i| {
            let (a, b) = ((i as f64).to_radians(), ((i + 1) as f64).to_radians());
            seg(3.0 * a.cos(), 3.0 * a.sin(), 3.0 * b.cos(), 3.0 * b.sin())
        })
        .collect();
    let guess = Pose2::new(0.0, 0.0, 0.05);
    let r = match_once(
        &circle,
        Pose2::IDENTITY,
        Pose2::IDENTITY,
        guess,
        1.0,
        0.0,
        9,
    );
    match r.status {
        MatchStatus::Partial { .. } => {
            let i = r.quality.information;
            assert!(i[(2, 2)] < 1e-3 * i[(0, 0)], "{r:?}");
        }
        MatchStatus::Fallback(_) => {}
        MatchStatus::Matched => panic!("a scan at one range cannot fix the heading: {r:?}"),
    }
}

fn localizer() -> ScanMatching {
    ScanMatching::new(
        ScanMatchingConfig::default(),
        FusionConfig::default(),
        MotionModel::new(MotionNoiseConfig::default(), 0.64),
    )
}

#[test]
fn the_localizer_counts_its_fallbacks_and_bad_points() {
    let mut l = localizer();
    l.reset(Pose2::IDENTITY, 0.0);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let good = scan(&room(), &Pose2::IDENTITY, 1.0, 0.0, &mut rng);
    fn obs(pts: &[Vector2<f64>]) -> Observations<'_> {
        Observations {
            obstacle_points: pts,
            ..Default::default()
        }
    }
    l.correct(&obs(&good));
    let nan = vec![Vector2::new(f64::NAN, 0.0); 10];
    for pts in [vec![], vec![Vector2::new(1.0, 0.0)], nan] {
        l.predict(&OdometryDelta {
            t: 0.1,
            dt: 0.1,
            left_m: 0.01,
            right_m: 0.01,
            ..Default::default()
        });
        l.correct(&obs(&pts));
    }
    let c = l.counts();
    assert_eq!(c.fallbacks, 3, "{c:?}");
    assert_eq!(c.non_finite_points, 10);
    // On fallbacks the encoders move it: 3 cm straight.
    let e = l.estimate();
    assert!(
        (e.pose.x - 0.03).abs() < 1e-9 && e.pose.y.abs() < 1e-9,
        "{e:?}"
    );
    assert!(e.covariance[(0, 0)] > 0.0);
}

#[test]
fn the_localizer_follows_a_walk_its_encoders_get_wrong() {
    // Through the room, the encoders under-read the left wheel by 20 % (a braked wheel slipping):
    // dead reckoning curls away, the scan matching keeps within a few centimetres.
    let mut l = localizer();
    l.reset(Pose2::new(-1.0, 0.0, 0.0), 0.0);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut truth = Pose2::new(-1.0, 0.0, 0.0);
    let mut dr = truth;
    let b = 0.64;
    for k in 0..100 {
        // 3 m in 10 s with a gentle left-right weave; frames at 10 Hz, encoders at 100 Hz.
        for j in 0..10 {
            let w = 0.15 * ((k * 10 + j) as f64 * 0.01).sin();
            let (l_true, r_true) = (0.003 - 0.5 * b * w * 0.01, 0.003 + 0.5 * b * w * 0.01);
            truth = crate::localize::integrate_arc(&truth, l_true, r_true, b);
            let (l_read, r_read) = (0.8 * l_true, r_true);
            dr = crate::localize::integrate_arc(&dr, l_read, r_read, b);
            l.predict(&OdometryDelta {
                t: (k * 10 + j) as f64 * 0.01,
                dt: 0.01,
                left_m: l_read,
                right_m: r_read,
                brake_left: 0.6,
                brake_right: 0.0,
            });
        }
        let pts = scan(&room(), &truth, 1.0, 0.003, &mut rng);
        l.correct(&Observations {
            obstacle_points: &pts,
            ..Default::default()
        });
    }
    let e = l.estimate().pose;
    let (et, eh) = error(&e, &truth);
    let (dt, _) = error(&dr, &truth);
    assert!(dt > 0.2, "dead reckoning should have drifted: {dt}");
    assert!(
        et < 0.05 && eh < 0.02,
        "scan matching {et} m {eh} rad, dead reckoning {dt} m; {:?}",
        l.counts()
    );
    assert_eq!(l.counts().fallbacks, 0, "{:?}", l.counts());
}

/// A walker turning and stepping through the room, each frame registered against the map of
/// the frames before at the pose the matches gave: the heading error after `frames` frames.
fn chained_turn_error(step_rad: f64, predict_the_motion: bool, frames: usize) -> (f64, f64) {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let walls = room();
    let mut m = ScanMatcher::new(ScanMatchingConfig::default());
    let mut truth = Pose2::IDENTITY;
    let mut est = truth;
    m.register(&scan(&walls, &truth, 1.0, 0.002, &mut rng), &truth);
    m.commit(&truth);
    let mut turned = 0.0;
    for k in 0..frames {
        let sign = if k < frames / 2 { 1.0 } else { -1.0 };
        let next = truth * Pose2::new(0.01, 0.0, sign * step_rad);
        let pts = scan(&walls, &next, 1.0, 0.002, &mut rng);
        let guess = if predict_the_motion {
            est * truth.relative_to(&next)
        } else {
            est
        };
        est = m.register(&pts, &guess).pose;
        m.commit(&est);
        turned += step_rad;
        truth = next;
    }
    (
        crate::geometry::angle_diff(est.heading, truth.heading),
        turned,
    )
}

#[test]
fn chained_matches_through_a_turn_keep_the_heading_without_a_scale_bias() {
    // Sensor-fixed ray patterns can pull point-to-point ICP toward "no motion" and make every
    // turn come out short. Over 1.2 and 2.4 rad of turning (left, then right), from a perfect
    // prediction and from none, the heading ends within 1 mrad: under 0.1 % of the turn.
    for predict in [true, false] {
        for step in [0.01, 0.02] {
            let (err, turned) = chained_turn_error(step, predict, 120);
            assert!(
                err.abs() < 1e-3,
                "step {step} rad, prediction {predict}: heading off by {err} rad after {turned} rad"
            );
        }
    }
}
