use super::*;
use crate::config::{Calibration, ControlConfig, ControllerKind, MapConfig};
use crate::geometry::Pose2;
use crate::map::{OccupancyGrid, ViewRegion};
use nalgebra::Vector2;

/// The thesis's obstacle-course model: D 16, D_phi 7, r_b 0.32, alpha 0.23 / 0.32; brakes from
/// drag 0.068 N m to 3.944 N m on a 0.102 m wheel.
fn law() -> ClosedLoop {
    ClosedLoop {
        linear_damping_n_s_per_m: 16.0,
        angular_damping_n_m_s_per_rad: 7.0,
        brake_lever_m: 0.32,
        alpha: 0.23 / 0.32,
        min_force_n: 0.068 / 0.102,
        max_force_n: 3.944 / 0.102,
        radius_margin_m: 0.5,
        thesis_unsigned_radius: false,
    }
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn the_actuator_goes_force_to_torque_to_duty_through_the_wheel_radius() {
    let cal = Calibration::builtin();
    let a = BrakeActuator::new(cal.walker.rear_wheel_radius_m(), cal.brakes.clone());
    // Drag 0.068 N m on a 0.102 m wheel is 0.667 N at the floor; full current 3.944 N m is 38.7 N.
    assert!(close(a.min_force_n(), 0.6667, 1e-3), "{}", a.min_force_n());
    assert!(close(a.max_force_n(), 38.667, 1e-2), "{}", a.max_force_n());
    // 20 N needs 2.04 N m: (2.04 - 0.068) / (3.944 - 0.068) = 0.50877 of full duty.
    assert!(close(a.duty_for_force(20.0), 0.50877, 1e-4));
    assert!(close(a.force_for_duty(a.duty_for_force(20.0)), 20.0, 1e-9));
    assert_eq!(a.duty_for_force(0.1), 0.0);
    assert_eq!(a.duty_for_force(1e6), 1.0);
    assert_eq!(a.duty_for_force(f64::NAN), 0.0);
}

#[test]
fn open_loop_is_eq_5_13() {
    // d_min 0.5, d_max 1.25: halfway (0.875 m) is half braking.
    assert!(close(open_loop_level(0.875, 0.5, 1.25), 0.5, 1e-12));
    assert!(close(open_loop_level(1.0, 0.5, 1.25), 0.25 / 0.75, 1e-12));
    assert_eq!(open_loop_level(0.4, 0.5, 1.25), 1.0);
    assert_eq!(open_loop_level(0.5, 0.5, 1.25), 1.0);
    assert_eq!(open_loop_level(1.25, 0.5, 1.25), 0.0);
    assert_eq!(open_loop_level(3.0, 0.5, 1.25), 0.0);
    assert_eq!(open_loop_level(f64::NAN, 0.5, 1.25), 0.0);
}

#[test]
fn handle_forces_are_eq_5_11() {
    // v = 1 m/s, w = 0.5 rad/s, brakes L 5 N, R 2 N:
    // F_hL + F_hR = 16 * 1 + 7 = 23; F_hR - F_hL = (7 * 0.5 / 0.32 - 3) / 0.71875 = 11.0435.
    let h = law().handle_forces(
        &Motion {
            speed_m_per_s: 1.0,
            yaw_rate_rad_per_s: 0.5,
        },
        &BrakeForces {
            left_n: 5.0,
            right_n: 2.0,
        },
    );
    assert!(close(h.left_n, 5.97826, 1e-4), "{h:?}");
    assert!(close(h.right_n, 17.02174, 1e-4), "{h:?}");
}

#[test]
fn a_left_turn_brakes_the_left_wheel_by_eq_5_17_and_meets_eq_5_9() {
    // 15 N on each handle, R = 1.5 m: g = (7 / 1.5) / (16 * 0.32) = 0.911458,
    // F_bL = (0.911458 * 30 + 0.088542 * 0.6667) / 1.911458 = 14.336 N.
    let l = law();
    let hands = EstimatedHandleForces {
        left_n: 15.0,
        right_n: 15.0,
    };
    let b = l.brakes_for_curvature(1.0 / 1.5, &hands);
    assert!(close(b.left_n, 14.336, 1e-3), "{b:?}");
    assert!(close(b.right_n, l.min_force_n, 1e-12));
    // Eq. 5.9 as printed: R = (S - B) D_phi / (D r_b ((alpha F_hR - F_bR) - (alpha F_hL - F_bL))).
    let s_minus_b = 30.0 - b.left_n - b.right_n;
    let turn = (l.alpha * 15.0 - b.right_n) - (l.alpha * 15.0 - b.left_n);
    let r = s_minus_b * 7.0 / (16.0 * 0.32 * turn);
    assert!(close(r, 1.5, 1e-3), "R = {r}");
}

#[test]
fn the_law_inverts_the_steady_state_model_for_any_unclamped_case() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
    let l = law();
    let mut checked = 0;
    for _ in 0..2000 {
        let hands = EstimatedHandleForces {
            left_n: rng.random_range(0.0..40.0),
            right_n: rng.random_range(0.0..40.0),
        };
        let k = rng.random_range(-2.0..2.0);
        let b = l.brakes_for_curvature(k, &hands);
        let turning = if k >= 0.0 { b.left_n } else { b.right_n };
        if turning <= l.min_force_n + 1e-9 || turning >= l.max_force_n - 1e-9 {
            continue; // clamped: the curvature is out of the brakes' reach
        }
        let Some(got) = l.steady_curvature(&hands, &b) else {
            continue;
        };
        assert!(close(got, k, 1e-9), "asked {k}, model gives {got}");
        checked += 1;
    }
    assert!(checked > 500, "only {checked} unclamped cases");
}

#[test]
fn right_and_left_turns_are_mirror_images() {
    let l = law();
    for (hl, hr, k) in [(15.0, 15.0, 0.7), (10.0, 20.0, 0.4), (25.0, 12.0, 1.2)] {
        let left = l.brakes_for_curvature(
            k,
            &EstimatedHandleForces {
                left_n: hl,
                right_n: hr,
            },
        );
        let right = l.brakes_for_curvature(
            -k,
            &EstimatedHandleForces {
                left_n: hr,
                right_n: hl,
            },
        );
        assert!(
            close(left.left_n, right.right_n, 1e-12),
            "{left:?} {right:?}"
        );
        assert!(close(left.right_n, right.left_n, 1e-12));
    }
}

#[test]
fn the_thesis_unsigned_radius_makes_right_turns_bang_bang() {
    // Its denominator D_phi - R D r_b vanishes at R = 7 / 5.12 = 1.367 m (d = 0.867 m with the
    // 0.5 m margin): just inside that the right brake saturates, just outside it drops to drag.
    let fixed = law();
    let buggy = ClosedLoop {
        thesis_unsigned_radius: true,
        ..law()
    };
    let motion = Motion {
        speed_m_per_s: 1.0,
        yaw_rate_rad_per_s: 0.0,
    };
    let applied = BrakeForces::default();
    let right = |l: &ClosedLoop, d: f64| l.brakes(d, Side::Right, &motion, &applied).right_n;
    assert!(close(right(&buggy, 0.85), buggy.max_force_n, 1e-9));
    assert!(close(right(&buggy, 0.90), buggy.min_force_n, 1e-9));
    // The corrected law is continuous there and equals its left-turn mirror.
    let (a, b) = (right(&fixed, 0.85), right(&fixed, 0.90));
    assert!(a > b && a - b < 1.0, "{a} {b}");
    let left = fixed.brakes(0.85, Side::Left, &motion, &applied).left_n;
    assert!(close(a, left, 1e-12));
    // Left turns are the same with and without the bug.
    assert_eq!(
        buggy.brakes(0.85, Side::Left, &motion, &applied),
        fixed.brakes(0.85, Side::Left, &motion, &applied)
    );
}

#[test]
fn a_user_already_turning_enough_is_not_braked() {
    // Pushing the right handle harder turns left by itself (eq. 5.2): asking for a gentle left
    // turn then needs no brake beyond the drag.
    let l = law();
    let b = l.brakes_for_curvature(
        0.2,
        &EstimatedHandleForces {
            left_n: 5.0,
            right_n: 25.0,
        },
    );
    assert_eq!(b.left_n, l.min_force_n);
    assert_eq!(b.right_n, l.min_force_n);
}

fn view() -> ViewRegion {
    ViewRegion {
        camera: Pose2::new(0.41, 0.0, 0.0),
        half_fov_rad: 0.5,
        min_range_m: 0.8,
        max_range_m: 4.15,
    }
}

/// A grid after `frames` views of the given obstacle points (walker frame) from `pose`.
fn grid_with(points: &[Vector2<f64>], pose: Pose2, frames: usize) -> OccupancyGrid {
    let mut g = OccupancyGrid::new(&MapConfig::default(), pose.translation()).unwrap();
    for _ in 0..frames {
        g.insert(&pose, points, &view());
    }
    g
}

fn segment(a: Vector2<f64>, b: Vector2<f64>) -> Vec<Vector2<f64>> {
    let n = ((b - a).norm() / 0.01).ceil() as usize;
    (0..=n)
        .map(|i| a + (b - a) * (i as f64 / n as f64))
        .collect()
}

fn corridor() -> Corridor {
    Corridor {
        front_m: 0.695,
        half_width_m: 0.345,
        length_m: 3.5,
    }
}

#[test]
fn front_distance_is_measured_from_the_walker_front_inside_its_width() {
    // A wall across the corridor 2 m ahead of the axle: 2 - 0.695 = 1.305 m from the front
    // (to within the 5 cm cells).
    let wall = segment(Vector2::new(2.0, -0.6), Vector2::new(2.0, 0.6));
    let g = grid_with(&wall, Pose2::IDENTITY, 3);
    let d = front_distance(&g, &Pose2::IDENTITY, &corridor()).expect("wall ahead");
    assert!(close(d, 1.305, 0.05), "{d}");
    // The same wall seen by a walker standing elsewhere and turned: world frame throughout.
    let pose = Pose2::new(1.0, -2.0, 0.7);
    let g = grid_with(&wall, pose, 3);
    let d2 = front_distance(&g, &pose, &corridor()).expect("wall ahead");
    assert!(close(d2, 1.305, 0.05), "{d2}");
    // A post just outside the corridor's width does not count; just inside it does.
    let post = |y: f64| segment(Vector2::new(1.5, y - 0.02), Vector2::new(1.5, y + 0.02));
    let outside = grid_with(&post(0.45), Pose2::IDENTITY, 3);
    assert_eq!(
        front_distance(&outside, &Pose2::IDENTITY, &corridor()),
        None
    );
    let inside = grid_with(&post(0.25), Pose2::IDENTITY, 3);
    assert!(front_distance(&inside, &Pose2::IDENTITY, &corridor()).is_some());
    // Nothing mapped, or a pose that is not finite: nothing in front.
    let empty = grid_with(&[], Pose2::IDENTITY, 1);
    assert_eq!(front_distance(&empty, &Pose2::IDENTITY, &corridor()), None);
    assert_eq!(
        front_distance(&g, &Pose2::new(f64::NAN, 0.0, 0.0), &corridor()),
        None
    );
}

fn arc() -> ArcSettings {
    ArcSettings {
        half_width_rad: 45f64.to_radians(),
        sub_arc_rad: 3f64.to_radians(),
        range_m: 3.5,
        min_range_m: 0.8,
    }
}

#[test]
fn open_space_favours_the_side_away_from_a_wall_and_counts_unseen_as_nothing() {
    // A wall ahead and slanting toward the walker on the right: the left is more open.
    let mut pts = segment(Vector2::new(2.5, -1.5), Vector2::new(2.5, 1.5));
    pts.extend(segment(Vector2::new(1.6, -1.2), Vector2::new(2.5, -0.3)));
    let g = grid_with(&pts, Pose2::IDENTITY, 3);
    let camera = Pose2::new(0.41, 0.0, 0.0);
    let mut space = OpenSpace::default();
    open_space(&g, &camera, &arc(), &mut space);
    assert_eq!(space.sub_arcs.len(), 30);
    assert!(space.left_m2 > space.right_m2, "{space:?}");
    let mut chooser = SideChooser::new(0.1);
    assert_eq!(chooser.choose(&space), Side::Left);
    // Sub-arcs beyond the field of view (+-0.5 rad here) were never seen and hold no obstacle:
    // they count 0, not the sensor range.
    for s in &space.sub_arcs {
        if s.bearing_rad.abs() > 0.6 && !s.obstacle {
            assert_eq!(s.distance_m, 0.0, "{s:?}");
        }
    }
    // The mirror image chooses right, with mirrored areas.
    let mirrored: Vec<_> = pts.iter().map(|p| Vector2::new(p.x, -p.y)).collect();
    let gm = grid_with(&mirrored, Pose2::IDENTITY, 3);
    let mut space_m = OpenSpace::default();
    open_space(&gm, &camera, &arc(), &mut space_m);
    assert!(close(
        space_m.left_m2,
        space.right_m2,
        1e-9 + 0.02 * space.right_m2
    ));
    assert_eq!(SideChooser::new(0.1).choose(&space_m), Side::Right);
}

#[test]
fn an_empty_seen_sub_arc_counts_the_sensor_range() {
    // Nothing but one far point: every sub-arc inside the view is seen free to the range.
    let g = grid_with(&[Vector2::new(6.0, 0.0)], Pose2::IDENTITY, 2);
    let mut space = OpenSpace::default();
    open_space(&g, &Pose2::new(0.41, 0.0, 0.0), &arc(), &mut space);
    let centre = space
        .sub_arcs
        .iter()
        .find(|s| s.bearing_rad.abs() < 0.05)
        .unwrap();
    assert!(close(centre.distance_m, 3.5, 1e-9), "{centre:?}");
    assert!(!centre.obstacle);
}

#[test]
fn the_chosen_side_holds_until_the_other_is_clearly_larger() {
    let space = |l: f64, r: f64| OpenSpace {
        sub_arcs: vec![],
        left_m2: l,
        right_m2: r,
    };
    let mut c = SideChooser::new(0.1);
    assert_eq!(c.choose(&space(1.0, 1.0)), Side::Left); // a tie starts left
    assert_eq!(c.choose(&space(1.0, 1.15)), Side::Left); // 7% of the total: holds
    assert_eq!(c.choose(&space(1.0, 1.3)), Side::Right); // 13%: switches
    assert_eq!(c.choose(&space(1.15, 1.0)), Side::Right);
    assert_eq!(c.choose(&space(1.3, 1.0)), Side::Left);
    // Without hysteresis every frame follows the larger side.
    let mut none = SideChooser::new(0.0);
    assert_eq!(none.choose(&space(1.0, 1.01)), Side::Right);
    assert_eq!(none.choose(&space(1.01, 1.0)), Side::Left);
}

fn controller(kind: ControllerKind) -> BrakeController {
    let cal = Calibration::builtin();
    let config = ControlConfig {
        controller: kind,
        ..ControlConfig::default()
    };
    BrakeController::new(&config, &cal.walker, &cal.brakes)
}

#[test]
fn controllers_brake_the_turning_side_only_while_moving_forward() {
    let moving = Motion {
        speed_m_per_s: 1.0,
        yaw_rate_rad_per_s: 0.0,
    };
    let near = |side| Decision {
        front_distance_m: Some(0.875),
        side,
        side_blocked: false,
    };
    let open = controller(ControllerKind::OpenLoop);
    let c = open.command(&near(Side::Right), &moving, &BrakeDuties::RELEASED);
    assert_eq!((c.left, c.right), (0.0, 0.5));
    let c = open.command(&near(Side::Left), &moving, &BrakeDuties::RELEASED);
    assert_eq!((c.left, c.right), (0.5, 0.0));
    let closed = controller(ControllerKind::ClosedLoop);
    let c = closed.command(&near(Side::Left), &moving, &BrakeDuties::RELEASED);
    assert!(c.left > 0.0 && c.left <= 1.0 && c.right == 0.0, "{c:?}");
    for ctl in [&open, &closed, &controller(ControllerKind::None)] {
        for motion in [
            Motion::default(),
            Motion {
                speed_m_per_s: -0.5,
                yaw_rate_rad_per_s: 0.0,
            },
            Motion {
                speed_m_per_s: f64::NAN,
                yaw_rate_rad_per_s: 0.0,
            },
        ] {
            let c = ctl.command(&near(Side::Left), &motion, &BrakeDuties::RELEASED);
            assert_eq!(c, BrakeDuties::RELEASED, "{:?} {motion:?}", ctl.kind());
        }
        let far = Decision {
            front_distance_m: Some(1.3),
            side: Side::Left,
            side_blocked: false,
        };
        assert_eq!(
            ctl.command(&far, &moving, &BrakeDuties::RELEASED),
            BrakeDuties::RELEASED
        );
        let clear = Decision {
            front_distance_m: None,
            side: Side::Left,
            side_blocked: false,
        };
        assert_eq!(
            ctl.command(&clear, &moving, &BrakeDuties::RELEASED),
            BrakeDuties::RELEASED
        );
    }
    // An obstacle beside the walker on the turning side: no braking toward it yet.
    let blocked = Decision {
        side_blocked: true,
        ..near(Side::Left)
    };
    assert_eq!(
        open.command(&blocked, &moving, &BrakeDuties::RELEASED),
        BrakeDuties::RELEASED
    );
    assert_eq!(
        closed.command(&blocked, &moving, &BrakeDuties::RELEASED),
        BrakeDuties::RELEASED
    );
    let none = controller(ControllerKind::None);
    assert_eq!(
        none.command(&near(Side::Left), &moving, &BrakeDuties::RELEASED),
        BrakeDuties::RELEASED
    );
}

#[test]
fn an_obstacle_beside_the_walker_blocks_turning_to_that_side_only() {
    let strip = SideStrip {
        rear_m: -0.1,
        front_m: 0.695,
        half_width_m: 0.41,
        clearance_m: 0.2,
    };
    // A table edge 0.5 m to the right of the axle, along the walker: seen from a pose behind, as
    // the walker approached it, then the walker stands beside it.
    let edge = segment(Vector2::new(-0.2, -0.5), Vector2::new(0.6, -0.5));
    let approach = Pose2::new(-1.5, 0.0, 0.0);
    let local: Vec<_> = edge
        .iter()
        .map(|p| approach.inverse_transform_point(*p))
        .collect();
    let g = grid_with(&local, approach, 3);
    let here = Pose2::IDENTITY;
    assert!(side_blocked(&g, &here, Side::Right, &strip));
    assert!(!side_blocked(&g, &here, Side::Left, &strip));
    // Farther out than the clearance it does not block; a clearance of 0 disables the check.
    let wide = SideStrip {
        clearance_m: 0.05,
        ..strip
    };
    assert!(!side_blocked(&g, &here, Side::Right, &wide));
    let off = SideStrip {
        clearance_m: 0.0,
        ..strip
    };
    assert!(!side_blocked(&g, &here, Side::Right, &off));
    // Turned around, the same edge is on the left.
    let turned = Pose2::new(0.4, 0.0, std::f64::consts::PI);
    assert!(side_blocked(&g, &turned, Side::Left, &strip));
}

#[test]
fn the_users_own_turn_tips_a_close_choice_but_not_a_clear_one() {
    let intent = UserIntent {
        min_difference_n: 4.0,
        weight: 3.0,
    };
    let hands = |l: f64, r: f64| EstimatedHandleForces {
        left_n: l,
        right_n: r,
    };
    assert_eq!(intent.of(&hands(10.0, 12.0)), None);
    // The right handle pushed harder: a left turn wanted (eq. 5.2).
    assert_eq!(intent.of(&hands(10.0, 16.0)), Some((Side::Left, 3.0)));
    assert_eq!(intent.of(&hands(16.0, 10.0)), Some((Side::Right, 3.0)));
    assert_eq!(intent.of(&hands(f64::NAN, 10.0)), None);
    let off = UserIntent {
        weight: 0.0,
        ..intent
    };
    assert_eq!(off.of(&hands(0.0, 20.0)), None);
    let space = |l: f64, r: f64| OpenSpace {
        sub_arcs: vec![],
        left_m2: l,
        right_m2: r,
    };
    // Right is a little more open, the user pushes for the left: left (2 x 4 = 8 > 3).
    let mut c = SideChooser::new(0.1);
    assert_eq!(
        c.choose_with_intent(&space(2.0, 3.0), intent.of(&hands(10.0, 16.0))),
        Side::Left
    );
    // Right is far more open (2 x 4 = 8 < 10): right, whatever the user does.
    let mut c = SideChooser::new(0.1);
    assert_eq!(
        c.choose_with_intent(&space(2.0, 10.0), intent.of(&hands(10.0, 16.0))),
        Side::Right
    );
}

#[test]
fn every_law_is_named_as_its_controller_kind() {
    for kind in [
        ControllerKind::None,
        ControllerKind::OpenLoop,
        ControllerKind::ClosedLoop,
    ] {
        let c = controller(kind);
        assert_eq!(c.law().name(), kind.name());
        assert_eq!(c.kind(), kind);
    }
}

#[test]
fn the_released_law_never_brakes() {
    let applied = BrakeForces {
        left_n: 20.0,
        right_n: 5.0,
    };
    for distance in [0.0, 0.3, 0.875, 1.2, f64::NAN] {
        for side in [Side::Left, Side::Right] {
            for speed in [0.0, 1.0, 3.0] {
                let motion = Motion {
                    speed_m_per_s: speed,
                    yaw_rate_rad_per_s: 0.2,
                };
                assert_eq!(
                    Released.duties(distance, side, &motion, &applied),
                    BrakeDuties::RELEASED
                );
            }
        }
    }
}

/// A wall across the way `distance_m` ahead of the builtin walker's front (0.695 m ahead of the
/// axle), a grid that has seen it, and the camera's pose.
fn wall_ahead(distance_m: f64) -> (OccupancyGrid, Pose2) {
    let x = 0.695 + distance_m;
    let wall = segment(Vector2::new(x, -0.6), Vector2::new(x, 0.6));
    (
        grid_with(&wall, Pose2::IDENTITY, 3),
        Pose2::new(0.41, 0.0, 0.0),
    )
}

fn decider(kind: ControllerKind, cal: &Calibration) -> Decider {
    let config = ControlConfig {
        controller: kind,
        ..ControlConfig::default()
    };
    Decider::new(&config, cal)
}

const MOVING: Motion = Motion {
    speed_m_per_s: 1.0,
    yaw_rate_rad_per_s: 0.0,
};

#[test]
fn the_decider_measures_the_wall_ahead_and_the_manual_baseline_leaves_it_alone() {
    let cal = Calibration::builtin();
    let (grid, camera) = wall_ahead(0.9);
    let mut none = decider(ControllerKind::None, &cal);
    for _ in 0..5 {
        let d = none.decide(&grid, &Pose2::IDENTITY, &camera, &MOVING, 0.0);
        let front = d.front_distance_m.expect("wall ahead");
        assert!(close(front, 0.9, 0.05), "{front}");
        assert!(!none.open_space().sub_arcs.is_empty());
        assert_eq!(none.command(&d, &MOVING), BrakeDuties::RELEASED);
        assert!(!none.engaged());
    }
    // The open loop brakes the same decision.
    let mut open = decider(ControllerKind::OpenLoop, &cal);
    let d = open.decide(&grid, &Pose2::IDENTITY, &camera, &MOVING, 0.0);
    let c = open.command(&d, &MOVING);
    assert!(c.left.max(c.right) > 0.0, "{c:?}");
    assert!(open.engaged());
    assert_eq!(open.applied(), c);
}

#[test]
fn pwm_quantisation_lands_on_the_boards_steps() {
    let pwm = Pwm::new(255);
    assert_eq!(pwm.steps(), 255.0);
    assert_eq!(pwm.quantize(0.5), 128.0 / 255.0);
    assert_eq!(pwm.quantize(0.001), 0.0);
    assert_eq!(pwm.quantize(1.0), 1.0);
    assert_eq!(Pwm::new(0).steps(), 1.0, "no board has 0 steps");
    assert_eq!(Pwm::new(0).quantize(0.4), 0.0);
    // A coarse board: the decider's duties are whole tenths, the open loop's level rounded.
    let mut cal = Calibration::builtin();
    cal.brakes.pwm_steps = 10;
    let (grid, camera) = wall_ahead(0.9);
    let mut open = decider(ControllerKind::OpenLoop, &cal);
    let d = open.decide(&grid, &Pose2::IDENTITY, &camera, &MOVING, 0.0);
    let front = d.front_distance_m.unwrap();
    let c = open.command(&d, &MOVING);
    let level = open_loop_level(front, 0.5, 1.25);
    let braked = c.left.max(c.right);
    assert_eq!(braked, (level * 10.0).round() / 10.0, "{c:?} for {level}");
    assert_eq!(braked * 10.0, (braked * 10.0).round());
    assert!((braked - level).abs() <= 0.05 + 1e-12);
    // The closed loop's duties too, and they are what is applied.
    let mut closed = decider(ControllerKind::ClosedLoop, &cal);
    for _ in 0..4 {
        let d = closed.decide(&grid, &Pose2::IDENTITY, &camera, &MOVING, 0.0);
        let c = closed.command(&d, &MOVING);
        for duty in [c.left, c.right] {
            assert!((duty * 10.0 - (duty * 10.0).round()).abs() < 1e-12, "{c:?}");
        }
        assert_eq!(closed.applied(), c);
    }
}

#[test]
fn release_takes_the_brakes_off_and_assumed_duties_are_applied() {
    let cal = Calibration::builtin();
    let (grid, camera) = wall_ahead(0.7);
    let mut open = decider(ControllerKind::OpenLoop, &cal);
    assert!(!open.engaged(), "starts released");
    let d = open.decide(&grid, &Pose2::IDENTITY, &camera, &MOVING, 0.0);
    open.command(&d, &MOVING);
    assert!(open.engaged());
    open.release();
    assert!(!open.engaged());
    assert_eq!(open.applied(), BrakeDuties::RELEASED);
    let on = BrakeDuties {
        left: 0.2,
        right: 0.0,
    };
    open.assume_applied(on);
    assert!(open.engaged());
    assert_eq!(open.applied(), on);
}

#[test]
fn the_closed_loop_accounts_for_the_duties_applied() {
    // The same motion under a braked turning wheel means the user pushed harder (eq. 5.11), which
    // takes more braking to turn on the same radius.
    let cal = Calibration::builtin();
    let (grid, camera) = wall_ahead(0.9);
    let mut closed = decider(ControllerKind::ClosedLoop, &cal);
    let d = closed.decide(&grid, &Pose2::IDENTITY, &camera, &MOVING, 0.0);
    let turning = |b: BrakeDuties| match d.side {
        Side::Left => b.left,
        Side::Right => b.right,
    };
    let from_released = closed.command(&d, &MOVING);
    closed.assume_applied(BrakeDuties::on(d.side, 0.5));
    let from_braked = closed.command(&d, &MOVING);
    assert!(
        turning(from_braked) > turning(from_released),
        "{from_braked:?} {from_released:?}"
    );
}

/// A law of the future: a fixed level on the turning side.
#[derive(Debug)]
struct Fixed(f64);

impl BrakeLaw for Fixed {
    fn name(&self) -> &'static str {
        "fixed"
    }

    fn duties(&self, _: f64, side: Side, _: &Motion, _: &BrakeForces) -> BrakeDuties {
        BrakeDuties::on(side, self.0)
    }
}

#[test]
fn a_new_law_plugs_in_behind_the_shared_guards() {
    let cal = Calibration::builtin();
    let config = ControlConfig::default();
    let c = BrakeController::with_law(&config, &cal.walker, &cal.brakes, Box::new(Fixed(0.3)));
    assert_eq!(c.law().name(), "fixed");
    let near = Decision {
        front_distance_m: Some(1.0),
        side: Side::Right,
        side_blocked: false,
    };
    let none = BrakeDuties::RELEASED;
    assert_eq!(
        c.command(&near, &MOVING, &none),
        BrakeDuties {
            left: 0.0,
            right: 0.3
        }
    );
    // The guards hold whatever the law: standing, far, clear, blocked.
    assert_eq!(c.command(&near, &Motion::default(), &none), none);
    let far = Decision {
        front_distance_m: Some(1.3),
        ..near
    };
    assert_eq!(c.command(&far, &MOVING, &none), none);
    let clear = Decision {
        front_distance_m: None,
        ..near
    };
    assert_eq!(c.command(&clear, &MOVING, &none), none);
    let blocked = Decision {
        side_blocked: true,
        ..near
    };
    assert_eq!(c.command(&blocked, &MOVING, &none), none);
    // And in a decider, in whole PWM steps: 0.3 * 255 = 76.5 -> 77.
    let mut d = Decider::with_controller(&config, &cal, c);
    let duties = d.command(&near, &MOVING);
    assert_eq!(duties.right, 77.0 / 255.0);
    assert_eq!(d.controller().law().name(), "fixed");
}
