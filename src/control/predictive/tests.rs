use super::*;
use crate::config::{Calibration, MapConfig, PredictiveConfig};
use crate::map::ViewRegion;
use std::f64::consts::PI;

/// A grid that has seen `points` (world frame) three times from the origin, the whole circle in
/// view: every point's cell is occupied.
fn grid_of(points: &[Vector2<f64>]) -> OccupancyGrid {
    let mut g = OccupancyGrid::new(&MapConfig::default(), Vector2::zeros()).unwrap();
    let view = ViewRegion {
        camera: Pose2::IDENTITY,
        half_fov_rad: PI,
        min_range_m: 0.0,
        max_range_m: 8.0,
    };
    for _ in 0..3 {
        g.insert(&Pose2::IDENTITY, points, &view);
    }
    g
}

/// A round post of radius `r` at `c` (world frame), as points 1 cm apart on its outline.
fn post(c: Vector2<f64>, r: f64) -> Vec<Vector2<f64>> {
    (0..64)
        .map(|i| {
            let a = 2.0 * PI * i as f64 / 64.0;
            c + r * Vector2::new(a.cos(), a.sin())
        })
        .collect()
}

fn law() -> Predictive {
    Predictive::new(&PredictiveConfig::default(), 0.05, &Calibration::builtin()).unwrap()
}

fn moving(v: f64) -> Motion {
    Motion {
        speed_m_per_s: v,
        yaw_rate_rad_per_s: 0.0,
    }
}

#[test]
fn the_push_estimate_inverts_the_simulators_steady_state() {
    // The walker that the handle forces of steady_handle_forces hold at (v, w) settles there.
    let cal = Calibration::builtin();
    let sim = WalkerSim::new(&cal.walker, &cal.brakes, FloorCondition::clean()).unwrap();
    let a = BrakeActuator::new(cal.walker.rear_wheel_radius_m(), cal.brakes.clone());
    for (v, w, dl, dr) in [
        (1.0, 0.0, 0.0, 0.0),
        (0.8, 0.3, 0.2, 0.0),
        (0.6, -0.4, 0.1, 0.5),
    ] {
        let hands =
            sim.params()
                .steady_handle_forces(v, w, a.force_for_duty(dl), a.force_for_duty(dr));
        let cmd = BrakeCommand {
            t: 0.0,
            left: dl,
            right: dr,
        };
        let s = sim.steady_state(hands, &cmd).expect("rolling forward");
        assert!((s.v_m_per_s - v).abs() < 1e-9, "{v} {w}: {s:?}");
        assert!((s.omega_rad_per_s - w).abs() < 1e-9, "{v} {w}: {s:?}");
    }
}

#[test]
fn released_brakes_predict_the_present_motion_held() {
    // The push that explains the motion holds it: the user's own path is the present arc.
    let l = law();
    let m = Motion {
        speed_m_per_s: 0.9,
        yaw_rate_rad_per_s: 0.3,
    };
    let hands = l.handle_forces(&m, &BrakeDuties::RELEASED);
    let mut path = Vec::new();
    l.predict(
        &m,
        hands,
        &BrakeDuties::RELEASED,
        &BrakeDuties::RELEASED,
        &mut path,
    );
    let horizon = l.settings().horizon_s;
    assert_eq!(
        path.len(),
        (horizon / l.settings().time_step_s).round() as usize
    );
    let end = path.last().unwrap();
    assert!((end.t_s - horizon).abs() < 1e-9);
    assert!((end.speed_m_per_s - 0.9).abs() < 1e-6, "{end:?}");
    // An arc of radius 3 m through 0.3 rad/s over the horizon.
    let (r, a) = (3.0, 0.3 * horizon);
    let p = end.now_from_walker;
    assert!((p.heading - a).abs() < 1e-6, "{p:?}");
    assert!((p.x - r * a.sin()).abs() < 1e-4, "{p:?}");
    assert!((p.y - r * (1.0 - a.cos())).abs() < 1e-4, "{p:?}");
}

#[test]
fn a_clear_path_is_not_braked() {
    // Posts well to the side of the walker's way and a wall 6 m ahead, beyond the horizon.
    let mut pts = post(Vector2::new(1.5, 0.9), 0.1);
    pts.extend(post(Vector2::new(2.5, -0.9), 0.1));
    pts.extend((0..100).map(|i| Vector2::new(6.0, -1.0 + 0.02 * i as f64)));
    let g = grid_of(&pts);
    let mut l = law();
    let plan = l.plan(
        &g,
        &Pose2::IDENTITY,
        &moving(1.0),
        &BrakeDuties::RELEASED,
        0.0,
    );
    assert_eq!(plan.reason, Reason::UserPathClear, "{plan:?}");
    assert_eq!(plan.duties, BrakeDuties::RELEASED);
    assert!(plan.obstacles > 0, "the posts are within reach: {plan:?}");
}

#[test]
fn an_obstacle_ahead_right_is_passed_on_the_left_with_the_least_braking_that_clears() {
    // A post 0.9 m ahead of the front, its centre 0.25 m right of the centre line: walking on,
    // the frame's right half meets it.
    let c = Vector2::new(1.6, -0.25);
    let g = grid_of(&post(c, 0.05));
    let mut l = law();
    let m = moving(1.0);
    let plan = l.plan(&g, &Pose2::IDENTITY, &m, &BrakeDuties::RELEASED, 0.0);
    assert_eq!(plan.reason, Reason::Clearing, "{plan:?}");
    let user = plan.user_path.unwrap();
    assert!(!user.clear && user.first_contact_s.is_some(), "{user:?}");
    // Braking the left wheel turns left (counter-clockwise, eq. 5.2): away from the post.
    let d = plan.duties;
    assert!(d.left > d.right, "{d:?}");
    assert!(d.left < 1.0, "a partial brake is enough: {d:?}");
    // Physically: the chosen prediction passes the post with its right side left of it.
    let hands = l.handle_forces(&m, &BrakeDuties::RELEASED);
    let mut path = Vec::new();
    l.predict(&m, hands, &BrakeDuties::RELEASED, &d, &mut path);
    let end = path.last().unwrap();
    assert!(
        end.now_from_walker.heading > 0.05 && end.now_from_walker.y > 0.0,
        "{plan:?} {end:?}"
    );
    // Least: every pair with less total duty meets the post.
    let obstacles: Vec<Vector2<f64>> = l.memory().points().collect();
    let total = d.left + d.right;
    for cand in l.candidates().to_vec() {
        if cand.left + cand.right < total - 1e-9 {
            l.predict(&m, hands, &BrakeDuties::RELEASED, &cand, &mut path);
            let o = l.evaluate(&cand, &path, &obstacles, plan.required_clearance_m);
            assert!(!o.clear, "{cand:?} clears with less braking than {d:?}");
        }
    }
    // The mirror image turns right.
    let g = grid_of(&post(Vector2::new(c.x, -c.y), 0.05));
    let plan = law().plan(&g, &Pose2::IDENTITY, &m, &BrakeDuties::RELEASED, 0.0);
    assert!(plan.duties.right > plan.duties.left, "{plan:?}");
    assert!(
        (plan.duties.right - d.left).abs() < 1e-12,
        "{plan:?} vs {d:?}"
    );
}

#[test]
fn a_stopped_or_backing_walker_is_never_braked() {
    // A wall across the way 0.3 m ahead of the front.
    let wall: Vec<Vector2<f64>> = (0..80)
        .map(|i| Vector2::new(1.0, -0.8 + 0.02 * i as f64))
        .collect();
    let g = grid_of(&wall);
    // Walking at it, the law brakes ...
    let plan = law().plan(
        &g,
        &Pose2::IDENTITY,
        &moving(0.8),
        &BrakeDuties::RELEASED,
        0.0,
    );
    assert_ne!(plan.duties, BrakeDuties::RELEASED, "{plan:?}");
    // ... standing or backing away, never: not even with a brake on already.
    for v in [0.0, 0.03, -0.2, -0.6] {
        let mut l = law();
        let applied = BrakeDuties {
            left: 0.5,
            right: 0.2,
        };
        let plan = l.plan(&g, &Pose2::IDENTITY, &moving(v), &applied, 0.0);
        assert_eq!(plan.duties, BrakeDuties::RELEASED, "{v}: {plan:?}");
        assert_eq!(plan.reason, Reason::NotMovingForward);
    }
}

/// A wall across the way 1.3 m ahead of the axle, and a law that has just read a contact with it:
/// braked at 0.9 m/s, then, a frame later, the walker all but stopped (no brake does that).
fn law_after_a_contact() -> (OccupancyGrid, Predictive, Plan, Plan) {
    let wall: Vec<Vector2<f64>> = (0..80)
        .map(|i| Vector2::new(1.3, -0.8 + 0.02 * i as f64))
        .collect();
    let g = grid_of(&wall);
    let mut l = law();
    let first = l.plan(
        &g,
        &Pose2::IDENTITY,
        &moving(0.9),
        &BrakeDuties::RELEASED,
        0.0,
    );
    let hit = l.plan(
        &g,
        &Pose2::new(0.02, 0.0, 0.0),
        &moving(0.4),
        &first.duties,
        1.0 / 30.0,
    );
    (g, l, first, hit)
}

#[test]
fn after_a_contact_the_brakes_release_so_the_user_can_back_off() {
    let (g, mut l, first, hit) = law_after_a_contact();
    assert_ne!(first.duties, BrakeDuties::RELEASED, "{first:?}");
    assert_eq!(hit.reason, Reason::AfterContact, "{hit:?}");
    assert_eq!(hit.duties, BrakeDuties::RELEASED);
    // Walking on within the release time: still released; after it, braked again.
    let on = l.plan(
        &g,
        &Pose2::new(0.02, 0.0, 0.0),
        &moving(0.9),
        &BrakeDuties::RELEASED,
        1.0,
    );
    assert_eq!(on.reason, Reason::AfterContact, "{on:?}");
    let later = l.plan(
        &g,
        &Pose2::new(0.02, 0.0, 0.0),
        &moving(0.9),
        &BrakeDuties::RELEASED,
        2.0,
    );
    assert_ne!(later.duties, BrakeDuties::RELEASED, "{later:?}");
    // A brake alone slows the walker far less in one frame: no contact is read.
    let mut l = law();
    let first = l.plan(
        &g,
        &Pose2::IDENTITY,
        &moving(0.9),
        &BrakeDuties::RELEASED,
        0.0,
    );
    let next = l.plan(
        &g,
        &Pose2::new(0.03, 0.0, 0.0),
        &moving(0.85),
        &first.duties,
        1.0 / 30.0,
    );
    assert_ne!(next.reason, Reason::AfterContact, "{next:?}");
}

#[test]
fn a_user_who_backed_off_and_pushes_on_within_the_release_time_is_braked_again() {
    // Stuck loops: a release re-armed by every bump lets the user walk into the same thing again
    // and again. Once the user has stood or backed away, pushing on ends the release.
    let (g, mut l, _, hit) = law_after_a_contact();
    assert_eq!(hit.reason, Reason::AfterContact, "{hit:?}");
    // Backing away: released (for the contact, and because it backs).
    let back = l.plan(
        &g,
        &Pose2::new(-0.1, 0.0, 0.0),
        &moving(-0.2),
        &BrakeDuties::RELEASED,
        0.5,
    );
    assert_eq!(back.duties, BrakeDuties::RELEASED, "{back:?}");
    // Pushing at the wall again, well within the release time: braked.
    let again = l.plan(
        &g,
        &Pose2::new(-0.05, 0.0, 0.0),
        &moving(0.9),
        &BrakeDuties::RELEASED,
        0.8,
    );
    assert!(
        0.8 < l.settings().contact_release_s,
        "the release lasts past this frame"
    );
    assert_ne!(again.reason, Reason::AfterContact, "{again:?}");
    assert_ne!(again.duties, BrakeDuties::RELEASED, "{again:?}");
}

#[test]
fn only_the_rear_wheel_meets_a_post_beside_the_walker_that_the_side_memory_keeps() {
    // A post beside the walker's left side, 0.6 m ahead of the axle, its cell centre 0.40 m left
    // of the centre line: 5.5 cm outside the frame (0.345 m), inside the left rear wheel's lane
    // (out to 0.41 m). The camera (0.41 m ahead, nothing nearer than 0.8 m) cannot see it.
    let c = Vector2::new(0.6, 0.40);
    let seen_from_behind = grid_of(&[c]);
    assert!(seen_from_behind
        .cell_of(c)
        .is_some_and(|(ix, iy)| seen_from_behind.is_occupied(ix, iy)));
    // Now the map has lost it (cleared, as the thesis's map every 100 steps).
    let empty = grid_of(&[]);
    let m = moving(0.8);
    let run = |mut l: Predictive| {
        // Seen 1.5 m back, a second ago: ahead then, and no threat.
        let before = l.plan(
            &seen_from_behind,
            &Pose2::new(-1.5, 0.0, 0.0),
            &m,
            &BrakeDuties::RELEASED,
            0.0,
        );
        assert_eq!(before.duties, BrakeDuties::RELEASED, "{before:?}");
        l.plan(&empty, &Pose2::IDENTITY, &m, &BrakeDuties::RELEASED, 1.0)
    };
    let plan = run(law());
    assert_eq!(plan.reason, Reason::Clearing, "{plan:?}");
    let user = plan.user_path.unwrap();
    assert!(
        !user.clear,
        "the wheel's straight sweep meets the post: {user:?}"
    );
    // Braking the right wheel turns right: the left wheel swings in, away from the post.
    assert!(plan.duties.right > plan.duties.left, "{plan:?}");
    // Without the wheels in the footprint the same walk looks clear ...
    let mut frame_only = law();
    frame_only.set_footprint(Footprint::frame_only(&Calibration::builtin().walker));
    let plan = run(frame_only);
    assert_eq!(plan.reason, Reason::UserPathClear, "{plan:?}");
    // ... and without the memory the post is gone.
    let forgetful = Predictive::new(
        &PredictiveConfig {
            side_memory_s: 0.0,
            ..PredictiveConfig::default()
        },
        0.05,
        &Calibration::builtin(),
    )
    .unwrap();
    let plan = run(forgetful);
    assert_eq!(plan.reason, Reason::UserPathClear, "{plan:?}");
    assert_eq!(plan.obstacles, 0);
}

/// Walls along y = +-`half` from x = -0.5 to 3 m, as points 1 cm apart.
fn corridor(half: f64) -> Vec<Vector2<f64>> {
    (0..350)
        .flat_map(|i| {
            let x = -0.5 + 0.01 * i as f64;
            [Vector2::new(x, half), Vector2::new(x, -half)]
        })
        .collect()
}

#[test]
fn a_centred_walker_in_a_passage_narrower_than_its_margins_is_not_braked() {
    // 0.88 m between the walls for a 0.82 m walker: the map's cells leave it 1.5 cm a side, under
    // the 5 cm margin, and no braking can buy more.
    let g = grid_of(&corridor(0.44));
    let plan = law().plan(
        &g,
        &Pose2::IDENTITY,
        &moving(0.7),
        &BrakeDuties::RELEASED,
        0.0,
    );
    let user = plan.user_path.unwrap();
    assert!(!user.clear && user.first_contact_s.is_none(), "{user:?}");
    assert_eq!(plan.reason, Reason::NoBetter, "{plan:?}");
    assert_eq!(plan.duties, BrakeDuties::RELEASED);
}

#[test]
fn a_walker_drifting_toward_a_passage_wall_is_kept_off_it() {
    // The same passage, the walker 1 cm left of centre and heading 3.4 degrees left: walking on,
    // its left rear wheel meets the left wall within the horizon.
    let g = grid_of(&corridor(0.44));
    let pose = Pose2::new(0.0, 0.01, 0.06);
    let plan = law().plan(&g, &pose, &moving(0.7), &BrakeDuties::RELEASED, 0.0);
    let user = plan.user_path.unwrap();
    assert!(user.first_contact_s.is_some(), "{user:?}");
    assert_eq!(plan.reason, Reason::Clearing, "{plan:?}");
    let chosen = plan.chosen.unwrap();
    assert!(chosen.first_contact_s.is_none(), "{chosen:?}");
    // Never braked toward the wall: braking the left wheel more would turn left, into it.
    assert!(plan.duties.right >= plan.duties.left, "{plan:?}");
    // The mirror image brakes the left wheel as much.
    let mirror = law().plan(
        &g,
        &Pose2::new(0.0, -0.01, -0.06),
        &moving(0.7),
        &BrakeDuties::RELEASED,
        0.0,
    );
    assert!(
        (mirror.duties.left - plan.duties.right).abs() < 1e-12
            && (mirror.duties.right - plan.duties.left).abs() < 1e-12,
        "{plan:?} {mirror:?}"
    );
}

#[test]
fn the_intent_is_read_only_while_no_brake_turns_the_walker() {
    let mut i = TurnIntent::new(0.3);
    assert_eq!(i.update(0.0, 6.0, true), 6.0);
    // Braked to one side, the user's resistance reads as the other way: held.
    assert_eq!(i.update(0.1, -20.0, false), 6.0);
    // Released again: followed with the time constant.
    let d = i.update(0.4, 0.0, true);
    let expected = 6.0 * (-1.0f64).exp();
    assert!((d - expected).abs() < 1e-9, "{d}");
}

#[test]
fn candidates_are_every_pair_least_total_first() {
    let c = candidates(&[0.5, 0.0, 1.0]);
    assert_eq!(c.len(), 9);
    assert_eq!(c[0], BrakeDuties::RELEASED);
    let totals: Vec<f64> = c.iter().map(|d| d.left + d.right).collect();
    assert!(totals.windows(2).all(|w| w[0] <= w[1]), "{totals:?}");
    // Total 1: both at half before one at full.
    assert_eq!(
        c[3],
        BrakeDuties {
            left: 0.5,
            right: 0.5
        }
    );
}

#[test]
fn a_turn_the_law_brakes_into_keeps_clear_for_a_user_who_lets_the_brake_turn_them() {
    // Users turning left or right at 0.2-0.5 rad/s, a post somewhere ahead on either side. A brake
    // chosen against the user's turn must keep the footprint off everything whether the user
    // keeps pushing their turn or lets the brake turn them (the push's sum held, its difference
    // gone), since the law cannot tell which user it has.
    let mut checked = 0;
    for yaw in [-0.5, -0.35, -0.2, 0.2, 0.35, 0.5] {
        for ahead in [1.2, 1.4, 1.6, 1.8] {
            for side in [-0.6, -0.45, -0.3, -0.15, 0.0, 0.15, 0.3, 0.45, 0.6] {
                let g = grid_of(&post(Vector2::new(ahead, side), 0.05));
                let m = Motion {
                    speed_m_per_s: 0.8,
                    yaw_rate_rad_per_s: yaw,
                };
                let mut l = law();
                let plan = l.plan(&g, &Pose2::IDENTITY, &m, &BrakeDuties::RELEASED, 0.0);
                let d = plan.duties;
                if plan.reason != Reason::Clearing || (d.left - d.right).abs() < SYMMETRIC_DUTY {
                    continue;
                }
                checked += 1;
                let held = l.handle_forces(&m, &BrakeDuties::RELEASED);
                let sum = held.left_n + held.right_n;
                let let_go = AppliedHandleForces::new(0.5 * sum, 0.5 * sum);
                // Over the floor the user's own path covers, as the law tests it.
                let mut path = Vec::new();
                let released = BrakeDuties::RELEASED;
                l.predict(&m, held, &released, &released, &mut path);
                let dt = l.settings().time_step_s;
                let distance: f64 = path.iter().map(|s| s.speed_m_per_s.abs() * dt).sum();
                let obstacles = l.obstacles.clone();
                for (who, hands) in [("held", held), ("let go", let_go)] {
                    l.predict_over(&m, hands, &released, &d, distance, &mut path);
                    let o = l.evaluate(&d, &path, &obstacles, 0.0);
                    assert!(
                        o.first_contact_s.is_none(),
                        "yaw {yaw}, post at ({ahead}, {side}), {d:?}, user {who}: {o:?}"
                    );
                }
            }
        }
    }
    assert!(checked >= 10, "only {checked} braked turns");
}
