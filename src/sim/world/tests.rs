use super::*;
use crate::sim::scene::{Scene, SceneHit};
use nalgebra::{Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

fn solid(name: &str, kind: SolidKind, fp: Rect2, z0: f64, z1: f64) -> Solid {
    Solid {
        name: name.into(),
        kind,
        footprint: fp,
        z_min: z0,
        z_max: z1,
        albedo: 0.5,
    }
}

fn route0() -> Route {
    Route {
        start: Pose2::IDENTITY,
        waypoints: vec![],
        preferred_speed: 1.0,
    }
}

fn world_of(solids: Vec<Solid>) -> World {
    World::from_parts("test", 0.3, None, solids, vec![], route0()).unwrap()
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

// ---- the ray-prism slab test ----

#[test]
fn slab_axis_aligned_from_outside() {
    let s = solid(
        "b",
        SolidKind::Box,
        Rect2::new(0.0, 0.0, 1.0, 0.5, 0.0),
        0.0,
        1.0,
    );
    let o = Point3::new(-3.0, 0.0, 0.5);
    let (t, n, enter) = ray_solid(&s, &o, &Vector3::x(), 10.0).unwrap();
    assert!(close(t, 2.0, 1e-12) && enter);
    assert!((n - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-12);
    // From above, straight down onto the top.
    let (t, n, _) = ray_solid(&s, &Point3::new(0.3, 0.2, 3.0), &-Vector3::z(), 10.0).unwrap();
    assert!(close(t, 2.0, 1e-12) && (n - Vector3::z()).norm() < 1e-12);
    // A diagonal ray entering through the +y face: from (0.5, 2, 0.5) toward -y, -x.
    let d = Vector3::new(-1.0, -3.0, 0.0).normalize();
    let (t, n, _) = ray_solid(&s, &Point3::new(0.5, 2.0, 0.5), &d, 10.0).unwrap();
    // Reaches y = 0.5 after travelling 1.5 in y: t = 1.5 / (3 / sqrt(10)).
    assert!(close(t, 1.5 * 10f64.sqrt() / 3.0, 1e-12), "{t}");
    assert!((n - Vector3::y()).norm() < 1e-12);
    // Too short, or pointing away.
    assert!(ray_solid(&s, &o, &Vector3::x(), 1.9).is_none());
    assert!(ray_solid(&s, &o, &-Vector3::x(), 10.0).is_none());
    // Passing beside or above.
    assert!(ray_solid(&s, &Point3::new(-3.0, 0.6, 0.5), &Vector3::x(), 10.0).is_none());
    assert!(ray_solid(&s, &Point3::new(-3.0, 0.0, 1.2), &Vector3::x(), 10.0).is_none());
}

#[test]
fn slab_rotated_prism() {
    // A unit square turned 45 degrees: a diamond |x| + |y| <= sqrt(2) / 2.
    let s = solid(
        "d",
        SolidKind::Box,
        Rect2::new(0.0, 0.0, 0.5, 0.5, FRAC_PI_4),
        0.0,
        1.0,
    );
    let h = 0.5f64.sqrt();
    let (t, n, enter) = ray_solid(&s, &Point3::new(-3.0, 0.2, 0.5), &Vector3::x(), 10.0).unwrap();
    assert!(enter);
    assert!(close(t, 3.0 - (h - 0.2), 1e-12), "{t}");
    // The edge from (-h, 0) to (0, h) faces (-1, 1) / sqrt(2).
    assert!(
        (n - Vector3::new(-1.0, 1.0, 0.0).normalize()).norm() < 1e-12,
        "{n}"
    );
    let (t, n, _) = ray_solid(&s, &Point3::new(-3.0, -0.3, 0.5), &Vector3::x(), 10.0).unwrap();
    assert!(close(t, 3.0 - (h - 0.3), 1e-12));
    assert!((n - Vector3::new(-1.0, -1.0, 0.0).normalize()).norm() < 1e-12);
    // Beside the diamond's tip.
    assert!(ray_solid(&s, &Point3::new(-3.0, h + 1e-6, 0.5), &Vector3::x(), 10.0).is_none());
    // Shifted centre.
    let s2 = solid(
        "d",
        SolidKind::Box,
        Rect2::new(2.0, 1.0, 0.5, 0.5, FRAC_PI_4),
        0.0,
        1.0,
    );
    let (t, _, _) = ray_solid(&s2, &Point3::new(-3.0, 1.2, 0.5), &Vector3::x(), 10.0).unwrap();
    assert!(close(t, 5.0 - (h - 0.2), 1e-12));
}

#[test]
fn slab_from_inside_reports_the_exit_face() {
    let s = solid(
        "b",
        SolidKind::Box,
        Rect2::new(0.0, 0.0, 1.0, 0.5, 0.0),
        0.0,
        1.0,
    );
    let (t, n, enter) = ray_solid(&s, &Point3::new(0.0, 0.0, 0.5), &Vector3::x(), 10.0).unwrap();
    assert!(!enter);
    assert!(close(t, 1.0, 1e-12));
    // The normal faces the origin, i.e. back into the box.
    assert!((n + Vector3::x()).norm() < 1e-12);
    let (t, n, _) = ray_solid(&s, &Point3::new(0.2, 0.0, 0.5), &Vector3::z(), 10.0).unwrap();
    assert!(close(t, 0.5, 1e-12) && (n + Vector3::z()).norm() < 1e-12);
    // Exit beyond range.
    assert!(ray_solid(&s, &Point3::new(0.0, 0.0, 0.5), &Vector3::x(), 0.5).is_none());
}

#[test]
fn slab_grazing_rays_touch_the_closed_box() {
    let s = solid(
        "b",
        SolidKind::Box,
        Rect2::new(0.0, 0.0, 1.0, 0.5, 0.0),
        0.0,
        1.0,
    );
    // Skimming the top face exactly and the side face exactly: the boundary counts.
    let (t, _, _) = ray_solid(&s, &Point3::new(-3.0, 0.0, 1.0), &Vector3::x(), 10.0).unwrap();
    assert!(close(t, 2.0, 1e-12));
    let (t, _, _) = ray_solid(&s, &Point3::new(-3.0, 0.5, 0.5), &Vector3::x(), 10.0).unwrap();
    assert!(close(t, 2.0, 1e-12));
    // A hair above the top misses.
    assert!(ray_solid(&s, &Point3::new(-3.0, 0.0, 1.0 + 1e-9), &Vector3::x(), 10.0).is_none());
    // Touching an edge diagonally: through the corner (1, 0.5) from (2, 1.5).
    let d = Vector3::new(-1.0, -1.0, 0.0).normalize();
    let (t, _, _) = ray_solid(&s, &Point3::new(2.0, 1.5, 0.5), &d, 10.0).unwrap();
    assert!(close(t, 2f64.sqrt(), 1e-9));
}

// ---- floor, ceiling, grid ----

#[test]
fn floor_and_ceiling_are_hit_at_the_analytic_distance() {
    let w = World::builtin("corner").unwrap();
    let o = Point3::new(0.0, 0.0, 0.5);
    let d = Vector3::new(-1.0, 0.3, -1.0).normalize();
    let h = w.raycast(&o, &d, 20.0).unwrap();
    assert!(close(h.distance, 0.5 / -d.z, 1e-12), "{}", h.distance);
    assert_eq!(h.normal, Vector3::z());
    assert_eq!(h.albedo, 0.35);
    assert!(h.tag.is_none());
    let up = Vector3::new(-0.2, 0.1, 1.0).normalize();
    let h = w.raycast(&o, &up, 20.0).unwrap();
    assert!(close(h.distance, 2.2 / up.z, 1e-12));
    assert_eq!(h.normal, -Vector3::z());
    // Out of range.
    assert!(w.raycast(&o, &d, 0.6).is_none());
    // Horizontal into the open side: nothing.
    assert!(w.raycast(&o, &Vector3::new(-1.0, 0.0, 0.0), 50.0).is_none());
}

#[test]
fn the_grid_agrees_with_brute_force_in_every_builtin_world() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for name in BUILTIN_NAMES {
        let w = World::builtin(name).unwrap();
        let b = *w.bounds();
        let (mut hits, mut tags) = (0, 0);
        for k in 0..4000 {
            let o = Point3::new(
                rng.random_range(b.min.x - 1.0..b.max.x + 1.0),
                rng.random_range(b.min.y - 1.0..b.max.y + 1.0),
                rng.random_range(0.01..2.6),
            );
            // Every fourth ray nearly horizontal, at tag height, so that tags get hit.
            let d = if k % 4 == 0 {
                let a: f64 = rng.random_range(-PI..PI);
                Vector3::new(a.cos(), a.sin(), rng.random_range(-0.05..0.05)).normalize()
            } else {
                Vector3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                )
                .normalize()
            };
            let max = rng.random_range(0.5..40.0);
            let a = w.raycast(&o, &d, max);
            let e = w.raycast_brute_force(&o, &d, max);
            match (a, e) {
                (None, None) => {}
                (Some(a), Some(e)) => {
                    hits += 1;
                    assert!(
                        close(a.distance, e.distance, 1e-9),
                        "{name} ray {k}: {a:?} vs {e:?}"
                    );
                    if a.tag.is_some() {
                        tags += 1;
                    }
                    // Ties between coincident faces may pick either solid; distance decides.
                    if (a.normal - e.normal).norm() < 1e-9 {
                        assert_eq!(a.tag.map(|t| t.id), e.tag.map(|t| t.id), "{name} ray {k}");
                    }
                }
                other => panic!("{name} ray {k} from {o} along {d}: {other:?}"),
            }
        }
        assert!(hits > 1000, "{name}: {hits}");
        if name != "corner" {
            assert!(tags > 0, "{name}: no tag hit");
        }
    }
}

/// One image column of a 640x480 camera (fx = fy = 585) at `world_from_camera`, built the way
/// the renderer builds it: unit directions from the column base `c0 x + c2`.
fn column_of(world_from_camera: &Pose3, u: f64) -> Vec<Vector3<f64>> {
    let m = world_from_camera.rotation.to_rotation_matrix().into_inner();
    let (c0, c1, c2) = (m.column(0), m.column(1), m.column(2));
    let x = (u - 319.5) / 585.0;
    let base = c0 * x + c2;
    (0..480)
        .map(|v| {
            let y = (v as f64 - 239.5) / 585.0;
            (base + c1 * y) * (x * x + y * y + 1.0).sqrt().recip()
        })
        .collect()
}

#[test]
fn batched_columns_agree_with_single_rays_in_every_builtin_world() {
    use crate::config::CameraMount;
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    for name in BUILTIN_NAMES {
        let w = World::builtin(name).unwrap();
        let b = *w.bounds();
        let route = w.route().sample_poses(0.5, 0.5);
        let (mut hits, mut tags, mut coherent, mut fallback) = (0, 0, 0, 0);
        for k in 0..300 {
            // Half the columns from poses along the route (tags in view), half from anywhere
            // (some inside solids); every third camera pitched and/or rolled (the fallback).
            let walker = if k % 2 == 0 {
                route[rng.random_range(0..route.len())]
            } else {
                Pose2::new(
                    rng.random_range(b.min.x - 0.5..b.max.x + 0.5),
                    rng.random_range(b.min.y - 0.5..b.max.y + 0.5),
                    rng.random_range(-PI..PI),
                )
            };
            let level = k % 3 != 0;
            let mount = CameraMount {
                height_m: rng.random_range(0.2..1.6),
                ahead_of_rear_axle_m: 0.3,
                left_of_centre_m: rng.random_range(-0.2..0.2),
                pitch_down_rad: if level {
                    0.0
                } else {
                    rng.random_range(-0.5..0.5)
                },
                yaw_left_rad: rng.random_range(-0.3..0.3),
                roll_rad: if level || k % 2 == 0 {
                    0.0
                } else {
                    rng.random_range(-0.3..0.3)
                },
            };
            let cam = crate::geometry::pose3_from_pose2(&walker) * mount.walker_from_camera();
            let origin = Point3::from(cam.translation.vector);
            let dirs = column_of(&cam, rng.random_range(0..640) as f64);
            let max = rng.random_range(2.0..30.0);
            let mut batch = vec![None; dirs.len()];
            let n = w.raycast_coherent(&origin, &dirs, max, &mut batch);
            if level {
                assert_eq!(
                    n,
                    dirs.len(),
                    "{name} column {k}: a level column is one plane"
                );
            }
            coherent += n;
            fallback += dirs.len() - n;
            // The public entry point is the same computation.
            let mut public = vec![None; dirs.len()];
            w.raycast_batch(&origin, &dirs, max, &mut public);
            assert_eq!(batch, public);
            // The depth image's cast: the same hits, but for the tags, which it may skip.
            let mut geometry = vec![None; dirs.len()];
            w.raycast_batch_geometry(&origin, &dirs, max, &mut geometry);
            let untagged = |hits: &[Option<SceneHit>]| -> Vec<Option<SceneHit>> {
                hits.iter()
                    .map(|h| h.map(|h| SceneHit { tag: None, ..h }))
                    .collect()
            };
            assert_eq!(untagged(&geometry), untagged(&public));
            for (v, (d, got)) in dirs.iter().zip(&batch).enumerate() {
                let want = w.raycast(&origin, d, max);
                let (got, want) = match (got, want) {
                    (None, None) => continue,
                    (Some(g), Some(e)) => (g, e),
                    other => panic!("{name} column {k} row {v} from {origin} along {d}: {other:?}"),
                };
                hits += 1;
                let ctx = format!("{name} column {k} row {v}: {got:?} vs {want:?}");
                assert!(close(got.distance, want.distance, 1e-9), "{ctx}");
                assert!((got.normal - want.normal).norm() < 1e-12, "{ctx}");
                match (got.tag, want.tag) {
                    (None, None) => {}
                    (Some(g), Some(e)) => {
                        tags += 1;
                        assert_eq!((g.family, g.id), (e.family, e.id), "{ctx}");
                        assert!(close(g.u, e.u, 1e-9) && close(g.v, e.v, 1e-9), "{ctx}");
                    }
                    _ => panic!("{ctx}"),
                }
            }
        }
        assert!(
            hits > 50_000 && coherent > 50_000 && fallback > 10_000,
            "{name}: {hits} {coherent} {fallback}"
        );
        if name != "corner" {
            assert!(tags > 100, "{name}: {tags} tag hits");
        }
    }
}

#[test]
fn rays_in_the_walkers_fan_see_the_wall_ahead() {
    let w = World::builtin("corner").unwrap();
    let h = w
        .raycast(&Point3::new(0.41, 0.0, 1.0), &Vector3::x(), 20.0)
        .unwrap();
    assert!(close(h.distance, 5.0 - 0.41, 1e-12));
    assert!((h.normal + Vector3::x()).norm() < 1e-12);
    assert_eq!(h.albedo, 0.7);
}

// ---- tags ----

#[test]
fn a_tag_reports_its_id_and_face_coordinates() {
    let w = World::builtin("corner").unwrap();
    let t0 = w.tags().iter().find(|t| t.id == 0).unwrap();
    let s = t0.size_m;
    assert_eq!(s, 0.165);
    let c = t0.world_from_tag.translation.vector;
    assert!((c - Vector3::new(5.0, 0.0, 0.4)).norm() < 1e-12, "{c}");
    // Tag frame: z into the wall (+x), x to the right of a viewer facing it (-y), y down.
    let r = t0.world_from_tag.rotation;
    assert!((r * Vector3::z() - Vector3::x()).norm() < 1e-12);
    assert!((r * Vector3::x() + Vector3::y()).norm() < 1e-12);
    assert!((r * Vector3::y() + Vector3::z()).norm() < 1e-12);

    let o = Point3::new(0.0, 0.0, 0.4);
    let look = |p: Vector3<f64>| {
        let d = (p - o.coords).normalize();
        w.raycast(&o, &d, 20.0).unwrap()
    };
    let h = look(c);
    let tag = h.tag.unwrap();
    assert_eq!((tag.family, tag.id), (TagFamily::Tag36h11, 0));
    assert!(
        close(tag.u, 0.5, 1e-9) && close(tag.v, 0.5, 1e-9),
        "{tag:?}"
    );
    assert!(close(h.distance, 5.0, 1e-12));
    // Corners: (0, 0) top-left, (1, 1) bottom-right, as seen from the front.
    let e = 1e-6;
    let tl = look(c + Vector3::new(0.0, 0.5 * s - e, 0.5 * s - e))
        .tag
        .unwrap();
    assert!(close(tl.u, 0.0, 1e-4) && close(tl.v, 0.0, 1e-4), "{tl:?}");
    let br = look(c + Vector3::new(0.0, -0.5 * s + e, -0.5 * s + e))
        .tag
        .unwrap();
    assert!(close(br.u, 1.0, 1e-4) && close(br.v, 1.0, 1e-4), "{br:?}");
    let tr = look(c + Vector3::new(0.0, -0.5 * s + e, 0.5 * s - e))
        .tag
        .unwrap();
    assert!(close(tr.u, 1.0, 1e-4) && close(tr.v, 0.0, 1e-4), "{tr:?}");
    // The same points through the tag frame.
    let p = t0.world_from_tag * Point3::new(0.5 * s, 0.5 * s, 0.0);
    let h = look(p.coords - Vector3::new(0.0, -e, -e));
    assert!(close(h.tag.unwrap().u, 1.0, 1e-4));
    // The quiet zone (one cell of 8 -> q = 1/8) still belongs to the tag, beyond it does not.
    let q = 1.0 / 8.0;
    let inside = look(c + Vector3::new(0.0, (0.5 + 0.5 * q) * s, 0.0))
        .tag
        .unwrap();
    assert!(close(inside.u, -0.5 * q, 1e-6), "{inside:?}");
    assert!(look(c + Vector3::new(0.0, (0.5 + 1.5 * q) * s, 0.0))
        .tag
        .is_none());
    assert!(look(c + Vector3::new(0.0, 0.0, -(0.5 + 1.5 * q) * s))
        .tag
        .is_none());
}

#[test]
fn tags_are_not_seen_from_behind_or_on_other_faces() {
    // A thin box with a tag on its +x face; a ray hitting the -x face sees no tag.
    let b = solid(
        "panel",
        SolidKind::Box,
        Rect2::new(0.0, 0.0, 0.05, 1.0, 0.0),
        0.0,
        1.0,
    );
    let tag = TagPlacement {
        family: TagFamily::Tag36h11,
        id: 7,
        size_m: 0.2,
        world_from_tag: file::tag_pose(Vector3::new(0.05, 0.0, 0.5), Vector2::new(1.0, 0.0)),
    };
    let w = World::from_parts("t", 0.3, None, vec![b], vec![tag], route0()).unwrap();
    let front = w
        .raycast(&Point3::new(2.0, 0.0, 0.5), &-Vector3::x(), 10.0)
        .unwrap();
    assert_eq!(front.tag.map(|t| t.id), Some(7));
    let back = w
        .raycast(&Point3::new(-2.0, 0.0, 0.5), &Vector3::x(), 10.0)
        .unwrap();
    assert!(back.tag.is_none());
    // Not on a surface: 1 cm in front of the face.
    let off = TagPlacement {
        world_from_tag: file::tag_pose(Vector3::new(0.06, 0.0, 0.5), Vector2::new(1.0, 0.0)),
        ..tag
    };
    let b = solid(
        "panel",
        SolidKind::Box,
        Rect2::new(0.0, 0.0, 0.05, 1.0, 0.0),
        0.0,
        1.0,
    );
    assert!(World::from_parts("t", 0.3, None, vec![b], vec![off], route0()).is_err());
}

// ---- horizontal sight lines ----

#[test]
fn first_obstacle_along_respects_the_height_band() {
    let toml = r#"
name = "t"
[floor]
[[table]]
center = [3.0, 0.0]
size = [1.0, 0.8]
top_height = 0.75
top_thickness = 0.03
leg_size = 0.05
leg_inset = 0.1
[route]
start = [0.0, 0.0, 0.0]
"#;
    let w = World::parse(Path::new("t.toml"), toml).unwrap();
    let o = Vector2::new(0.0, 0.3);
    // The top's edge at x = 2.5 in the band of the top.
    let d = w.first_obstacle_along(o, Vector2::new(2.0, 0.0), (0.7, 0.8), 10.0);
    assert!(close(d.unwrap(), 2.5, 1e-12), "{d:?}");
    // Low down only the legs count: the near legs' near face at 2.5 + 0.1 = 2.6 (y 0.25..0.3).
    let d = w.first_obstacle_along(o, Vector2::new(1.0, 0.0), (0.05, 0.5), 10.0);
    assert!(close(d.unwrap(), 2.6, 1e-12), "{d:?}");
    // Between the legs (y = 0) nothing low down.
    assert!(w
        .first_obstacle_along(Vector2::zeros(), Vector2::x(), (0.05, 0.5), 10.0)
        .is_none());
    // Above the table, and out of range.
    assert!(w
        .first_obstacle_along(o, Vector2::x(), (0.8, 2.0), 10.0)
        .is_none());
    assert!(w
        .first_obstacle_along(o, Vector2::x(), (0.7, 0.8), 2.0)
        .is_none());
    // Inside the top's footprint: zero.
    let d = w.first_obstacle_along(Vector2::new(3.0, 0.0), Vector2::x(), (0.7, 0.8), 10.0);
    assert_eq!(d, Some(0.0));
    // Degenerate direction.
    assert!(w
        .first_obstacle_along(o, Vector2::zeros(), (0.0, 1.0), 10.0)
        .is_none());
}

// ---- collisions ----

fn frame_part() -> BodyPart {
    BodyPart::from_extent("frame", -0.05, 0.695, -0.345, 0.345, 0.0, 0.95)
}

#[test]
fn a_frame_pushed_into_a_box_reports_depth_normal_and_point() {
    let w = world_of(vec![solid(
        "crate",
        SolidKind::Box,
        Rect2::from_corners(1.5, -0.5, 2.5, 0.5),
        0.0,
        0.5,
    )]);
    let parts = [frame_part()];
    assert!(w.contacts(&Pose2::new(0.5, 0.0, 0.0), &parts).is_empty());
    let c = w.contacts(&Pose2::new(0.9, 0.0, 0.0), &parts);
    assert_eq!(c.len(), 1);
    let c = c[0];
    assert_eq!((c.part, c.solid, c.kind), (0, 0, SolidKind::Box));
    assert!(close(c.penetration, 0.095, 1e-9), "{c:?}");
    assert!((c.normal - Vector2::new(-1.0, 0.0)).norm() < 1e-9);
    assert!(close(c.point.x, 0.5 * (1.5 + 1.595), 1e-9) && close(c.point.y, 0.0, 1e-9));
    // Heading +y from (2.0, -1.1): the front edge at y = -0.405, 0.095 into the box.
    let c = w.contacts(&Pose2::new(2.0, -1.1, FRAC_PI_2), &parts);
    assert_eq!(c.len(), 1);
    assert!(close(c[0].penetration, 0.095, 1e-9), "{:?}", c[0]);
    assert!(
        (c[0].normal - Vector2::new(0.0, -1.0)).norm() < 1e-9,
        "{:?}",
        c[0]
    );
    // Touching exactly is not a contact.
    assert!(w
        .contacts(&Pose2::new(1.5 - 0.695, 0.0, 0.0), &parts)
        .is_empty());
}

#[test]
fn contacts_tell_a_table_top_from_its_leg_and_name_the_part() {
    let toml = r#"
name = "t"
[floor]
[[table]]
center = [2.0, 0.0]
size = [1.2, 0.8]
top_height = 0.74
leg_size = 0.05
leg_inset = 0.1
[route]
start = [0.0, 0.0, 0.0]
"#;
    let w = World::parse(Path::new("t.toml"), toml).unwrap();
    let cal = crate::config::Calibration::builtin();
    let parts = BodyPart::walker_parts(&cal.walker);
    let names: Vec<&str> = parts.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["frame", "left-wheel", "right-wheel"]);
    // Frame nose 5 cm under the top (top edge at x = 1.4): the top, not a leg.
    let c = w.contacts(&Pose2::new(1.4 - 0.695 + 0.05, 0.0, 0.0), &parts);
    assert_eq!(c.len(), 1, "{c:?}");
    assert_eq!((c[0].part, c[0].kind), (0, SolidKind::TableTop));
    assert!(close(c[0].penetration, 0.05, 1e-9));
    // A low part (below the top) slides under the top and meets the leg at x = 1.5.
    let low = [BodyPart::from_extent(
        "footplate",
        0.0,
        0.7,
        -0.35,
        -0.2,
        0.0,
        0.2,
    )];
    let c = w.contacts(&Pose2::new(1.5 - 0.7 + 0.02, 0.0, 0.0), &low);
    assert_eq!(c.len(), 1, "{c:?}");
    assert_eq!(c[0].kind, SolidKind::TableLeg);
    assert_eq!(w.solids()[c[0].solid].name, "table[0]/leg3");
    assert!(close(c[0].penetration, 0.02, 1e-9));
    // Right rear wheel (y -0.41..-0.295) beside the near-right leg (y -0.3..-0.25, x 1.5..1.55).
    let c = w.contacts(&Pose2::new(1.52, 0.02, 0.0), &parts[2..]);
    assert!(
        c.iter().all(|c| c.kind == SolidKind::TableLeg) && !c.is_empty(),
        "{c:?}"
    );
    assert!(close(c[0].penetration, 0.025, 1e-9), "{c:?}");
    assert!(w.is_clear(&Pose2::new(0.0, 0.0, 0.0), &parts));
    assert!(!w.is_clear(&Pose2::new(1.52, 0.02, 0.0), &parts));
}

// ---- occupancy ----

#[test]
fn occupancy_marks_a_table_top_in_the_walker_band() {
    let toml = r#"
name = "t"
[floor]
[[table]]
center = [2.0, 1.0]
size = [1.2, 0.8]
[[wall]]
from = [0.0, -1.0]
to = [4.0, -1.0]
thickness = 0.1
[route]
start = [0.0, 0.0, 0.0]
"#;
    let w = World::parse(Path::new("t.toml"), toml).unwrap();
    let occ = w.occupancy(0.05, (0.05, 2.0)).unwrap();
    assert!(occ.is_occupied(2.0, 1.0), "under the middle of the top");
    assert!(occ.is_occupied(1.42, 0.62));
    assert!(!occ.is_occupied(1.37, 1.0), "just outside the top");
    assert!(occ.is_occupied(2.0, -1.0) && !occ.is_occupied(2.0, -0.9));
    // Below the top only the legs occupy.
    let low = w.occupancy(0.05, (0.05, 0.5)).unwrap();
    assert!(!low.is_occupied(2.0, 1.0));
    assert!(low.is_occupied(1.47, 0.67), "a leg");
    // Cell count matches the solids: the top 1.2 x 0.8 m is 24 x 16 cells when aligned.
    let top_cells = (0..occ.height)
        .flat_map(|iy| (0..occ.width).map(move |ix| (ix, iy)))
        .filter(|&(ix, iy)| {
            let c = occ.cell_centre(ix, iy);
            occ.cells[iy * occ.width + ix] && c.y > 0.0
        })
        .count();
    assert_eq!(top_cells, 24 * 16);
    // Every occupied cell centre lies within half a cell diagonal of a solid.
    for iy in 0..occ.height {
        for ix in 0..occ.width {
            let c = occ.cell_centre(ix, iy);
            let near = w
                .solids()
                .iter()
                .any(|s| s.footprint.contains(c, 0.5 * 0.05 * 2f64.sqrt() + 1e-9));
            assert_eq!(
                occ.cells[iy * occ.width + ix],
                occ.cells[iy * occ.width + ix] && near
            );
        }
    }
    assert!(w.occupancy(0.0, (0.05, 2.0)).is_err());
    assert!(w.occupancy(0.05, (1.0, 0.5)).is_err());
}

#[test]
fn occupancy_round_trips_through_text_and_png() {
    let w = World::builtin("corner").unwrap();
    let occ = w.occupancy(0.05, occupancy::DEFAULT_BAND).unwrap();
    let text = occ.to_text();
    let back = OccupancyTruth::parse("x.occ", &text).unwrap();
    assert_eq!(back.width, occ.width);
    assert!((back.origin - occ.origin).norm() < 1e-12);
    assert_eq!(back.cells, occ.cells);
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("o.png");
    occ.write_png(&p, 2).unwrap();
    let dec = png::Decoder::new(std::fs::File::open(&p).unwrap());
    let reader = dec.read_info().unwrap();
    assert_eq!(reader.info().width as usize, occ.width * 2);
    let q = dir.path().join("o.occ");
    occ.write_text(&q).unwrap();
    assert_eq!(OccupancyTruth::read_text(&q).unwrap(), occ);
    // Bad files name the line.
    let e = OccupancyTruth::parse("x.occ", "0 0 0.05 2 2\n01\n0\n").unwrap_err();
    assert_eq!(e.to_string(), "x.occ:3: a row needs 2 cells, found 1");
    let e = OccupancyTruth::parse("x.occ", "# c\n0 0 -1 2 2\n").unwrap_err();
    assert!(e.to_string().starts_with("x.occ:2:"), "{e}");
    let e = OccupancyTruth::parse("x.occ", "0 0 0.05 2 2\n01\n").unwrap_err();
    assert!(e.to_string().contains("announces 2 rows, found 1"), "{e}");
    let e = OccupancyTruth::parse("x.occ", "0 0 0.05 2 1\n0x\n").unwrap_err();
    assert!(e.to_string().starts_with("x.occ:2:"), "{e}");
}

#[test]
fn distance_transform_matches_brute_force() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (w, h) = (37, 23);
    let cells: Vec<bool> = (0..w * h).map(|_| rng.random_bool(0.03)).collect();
    let occ = OccupancyTruth {
        origin: Vector2::new(-1.0, 2.0),
        cell_m: 0.05,
        width: w,
        height: h,
        cells,
    };
    let df = occ.distance_field();
    for iy in 0..h {
        for ix in 0..w {
            let c = occ.cell_centre(ix, iy);
            let mut best = f64::INFINITY;
            for jy in 0..h {
                for jx in 0..w {
                    if occ.cells[jy * w + jx] {
                        best = best.min((occ.cell_centre(jx, jy) - c).norm());
                    }
                }
            }
            let d = df.distance_to_nearest_occupied(c.x, c.y).unwrap();
            assert!(close(d, best, 1e-9), "({ix}, {iy}): {d} vs {best}");
        }
    }
    assert!(df.distance_to_nearest_occupied(-2.0, 0.0).is_none());
    let empty = OccupancyTruth {
        cells: vec![false; w * h],
        ..occ
    };
    assert!(empty
        .distance_field()
        .distance_to_nearest_occupied(0.0, 2.5)
        .is_none());
}

// ---- world files: every error names file, line and key ----

const GOOD: &str = r#"name = "t"
[floor]
albedo = 0.3

[[wall]]
name = "w"
from = [0.0, 1.0]
to = [6.0, 1.0]

[[box]]
center = [3.0, -1.0]
size = [0.5, 0.5, 0.5]

[[tag]]
id = 1
on = "w"
along = 2.0
height = 0.4
side = "right"

[route]
start = [0.0, 0.0, 0.0]
waypoints = [[2.0, 0.0], [5.0, 0.0]]
"#;

fn err_of(text: &str) -> String {
    match World::parse(Path::new("bad.toml"), text) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("accepted:\n{text}"),
    }
}

#[test]
fn the_good_file_parses() {
    let w = World::parse(Path::new("good.toml"), GOOD).unwrap();
    assert_eq!(w.solids().len(), 2);
    let t = w.tags()[0].world_from_tag.translation.vector;
    // On the wall's -y face (y = 0.94), 2 m along it from x = 0.
    assert!((t - Vector3::new(2.0, 0.94, 0.4)).norm() < 1e-12, "{t}");
    assert_eq!(w.tag_faces()[0], (0, Face::MinusY));
}

#[test]
fn unknown_keys_name_file_line_and_key() {
    let e = err_of(&GOOD.replace(
        "size = [0.5, 0.5, 0.5]",
        "size = [0.5, 0.5, 0.5]\ncolour = 3",
    ));
    assert!(e.starts_with("bad.toml:13: key `box[0].colour`"), "{e}");
    let e = err_of(&format!("{GOOD}\nspeed = 2\n"));
    assert!(e.starts_with("bad.toml:"), "{e}");
    assert!(e.contains("speed"), "{e}");
}

#[test]
fn degenerate_geometry_is_reported() {
    let e = err_of(&GOOD.replace("to = [6.0, 1.0]", "to = [0.0, 1.0]"));
    assert!(e.starts_with("bad.toml:8: key `wall[0].to`"), "{e}");
    let e = err_of(&GOOD.replace("size = [0.5, 0.5, 0.5]", "size = [0.5, -0.5, 0.5]"));
    assert!(e.starts_with("bad.toml:12: key `box[0].size`"), "{e}");
    let e = err_of(&GOOD.replace(
        "[route]",
        "[[wall]]\nfrom = [0.0, 3.0]\nto = [1.0, 3.0]\nthickness = 0.0\n\n[route]",
    ));
    assert!(e.contains("bad.toml:24: key `wall[1].thickness`"), "{e}");
    let e = err_of(&GOOD.replace(
        "[route]",
        "[[table]]\ncenter = [1.0, -3.0]\nsize = [0.3, 0.3]\nleg_inset = 0.2\n\n[route]",
    ));
    assert!(e.contains("bad.toml:24: key `table[0].leg_inset`"), "{e}");
    let e = err_of(&GOOD.replace("[route]", "[[doorway]]\nfrom = [0.0, 5.0]\nto = [3.0, 5.0]\nopening_center = 2.8\nopening_width = 0.9\n\n[route]"));
    assert!(
        e.contains("bad.toml:24: key `doorway[0].opening_center`"),
        "{e}"
    );
    let e = err_of(&GOOD.replace(
        "[route]",
        "[[chair]]\ncenter = [1.0, -3.0]\nback_height = 0.3\n\n[route]",
    ));
    assert!(e.contains("bad.toml:23: key `chair[0].back_height`"), "{e}");
}

#[test]
fn overlapping_solids_are_reported_but_wall_corners_are_not() {
    // A table through the box.
    let e = err_of(&GOOD.replace(
        "[route]",
        "[[table]]\ncenter = [3.2, -1.0]\nsize = [1.0, 0.6]\n\n[route]",
    ));
    assert!(e.contains("bad.toml:21: key `table[0]`"), "{e}");
    assert!(e.contains("overlaps `box[0]`"), "{e}");
    // Two walls meeting at a corner (and overlapping there) are fine.
    let ok = GOOD.replace(
        "[route]",
        "[[wall]]\nfrom = [6.0, 1.0]\nto = [6.0, -3.0]\n\n[route]",
    );
    World::parse(Path::new("ok.toml"), &ok).unwrap();
    // A box flush against a wall (touching) is fine; 5 mm into it is not.
    let ok = GOOD.replace("center = [3.0, -1.0]", "center = [3.0, 0.69]");
    World::parse(Path::new("ok.toml"), &ok).unwrap();
    let e = err_of(&GOOD.replace("center = [3.0, -1.0]", "center = [3.0, 0.695]"));
    assert!(e.contains("key `box[0]`: `box[0]` overlaps `w`"), "{e}");
}

#[test]
fn misplaced_and_duplicate_tags_are_reported() {
    // Off the wall, in the air.
    let e = err_of(&GOOD.replace(
        "on = \"w\"\nalong = 2.0\nheight = 0.4\nside = \"right\"",
        "position = [2.0, 0.5, 0.4]\nfacing = -1.5707963267948966",
    ));
    assert!(
        e.starts_with("bad.toml:16: key `tag[0].position`: the tag"),
        "{e}"
    );
    // Flush, but hanging over the wall's end.
    let e = err_of(&GOOD.replace("along = 2.0", "along = 5.98"));
    assert!(e.contains("bad.toml:16: key `tag[0].on`"), "{e}");
    // Higher than the wall.
    let e = err_of(&GOOD.replace("height = 0.4", "height = 2.49"));
    assert!(e.contains("key `tag[0].on`"), "{e}");
    // No such solid.
    let e = err_of(&GOOD.replace("on = \"w\"", "on = \"nowhere\""));
    assert!(
        e.contains("bad.toml:16: key `tag[0].on`: no solid is named `nowhere`"),
        "{e}"
    );
    // Neither `on` nor `position`.
    let e = err_of(&GOOD.replace("on = \"w\"\n", ""));
    assert!(
        e.contains("bad.toml:13: key `tag[0].`") || e.contains("key `tag[0]"),
        "{e}"
    );
    // The same id twice in one family (another family is fine).
    let twice = "\n[[tag]]\nid = 1\non = \"w\"\nalong = 4.0\nheight = 0.4\nside = \"right\"\n";
    let e = err_of(&GOOD.replace("[route]", &format!("{twice}\n[route]")));
    assert!(
        e.contains("bad.toml:23: key `tag[1].id`: tag36h11 id 1 is used twice"),
        "{e}"
    );
    let other = twice.replace("id = 1", "id = 1\nfamily = \"tag16h5\"");
    World::parse(
        Path::new("ok.toml"),
        &GOOD.replace("[route]", &format!("{other}\n[route]")),
    )
    .unwrap();
    // An unknown family.
    let e = err_of(&GOOD.replace("id = 1", "id = 1\nfamily = \"tag99\""));
    assert!(e.starts_with("bad.toml:16: key `tag[0].family`"), "{e}");
}

#[test]
fn route_points_inside_solids_are_reported() {
    let e = err_of(&GOOD.replace("[5.0, 0.0]]", "[3.1, -1.1]]"));
    assert!(
        e.contains("bad.toml:23: key `route.waypoints[1]`: (3.1, -1.1) lies inside `box[0]`"),
        "{e}"
    );
    let e = err_of(&GOOD.replace("start = [0.0, 0.0, 0.0]", "start = [3.0, -1.0, 0.0]"));
    assert!(e.contains("bad.toml:22: key `route.start`"), "{e}");
    let e = err_of(&GOOD.replace("waypoints", "preferred_speed = 0.0\nwaypoints"));
    assert!(
        e.contains("bad.toml:23: key `route.preferred_speed`"),
        "{e}"
    );
}

#[test]
fn every_problem_is_reported_at_once() {
    let bad = GOOD
        .replace("size = [0.5, 0.5, 0.5]", "size = [0.5, 0.0, 0.5]")
        .replace("albedo = 0.3", "albedo = 1.3");
    match World::parse(Path::new("bad.toml"), &bad) {
        Err(WorldError::Config(e)) => {
            assert_eq!(e.problems.len(), 2, "{e}");
            assert_eq!(e.problems[0].line, Some(3));
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn load_takes_a_file_or_a_builtin_name() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("w.toml");
    std::fs::write(&p, GOOD).unwrap();
    assert_eq!(World::load(p.to_str().unwrap()).unwrap().name(), "t");
    assert_eq!(World::load("hallway").unwrap().name(), "hallway");
    let e = World::load("no-such-world").unwrap_err().to_string();
    assert!(e.contains(&BUILTIN_NAMES.join(", ")), "{e}");
}

// ---- built-in worlds ----

/// The walker (0.745 m long, 0.82 m across the rear wheels, rear axle 0.05 m ahead of its back)
/// grown by `margin` on every side, floor to above the handles.
fn walker_with_margin(margin: f64) -> [BodyPart; 1] {
    [BodyPart::from_extent(
        "walker",
        -0.05 - margin,
        0.695 + margin,
        -0.41 - margin,
        0.41 + margin,
        0.0,
        1.0,
    )]
}

#[test]
fn builtin_routes_are_walkable_with_a_margin() {
    let body = walker_with_margin(0.03);
    // corner-push is built so that its route, turned too late, meets the front wall.
    let late = World::builtin("corner-push").unwrap();
    assert!(late
        .route()
        .sample_poses(0.02, 0.5)
        .iter()
        .any(|p| !late.contacts(p, &body).is_empty()));
    for name in BUILTIN_NAMES.iter().filter(|n| **n != "corner-push") {
        let w = World::builtin(name).unwrap();
        let poses = w.route().sample_poses(0.02, 0.5);
        assert!(poses.len() > 100, "{name}");
        for p in poses.windows(2) {
            let step = (p[1].translation() - p[0].translation()).norm();
            assert!(step <= 0.0201, "{name}: step {step}");
            assert!(
                crate::geometry::angle_diff(p[1].heading, p[0].heading).abs()
                    <= 2.01f64.to_radians()
            );
        }
        for p in &poses {
            let c = w.contacts(p, &body);
            assert!(
                c.is_empty(),
                "{name}: at ({:.2}, {:.2}, {:.0} deg) the walker hits {}",
                p.x,
                p.y,
                p.heading.to_degrees(),
                w.solids()[c[0].solid].name
            );
        }
        let last = poses.last().unwrap();
        let end = w.route().points().last().copied().unwrap();
        assert!((last.translation() - end).norm() < 1e-9);
    }
}

#[test]
fn builtin_worlds_have_their_documented_shape() {
    let room = World::builtin("obstacle-course").unwrap();
    let b = room.bounds();
    // Inner faces 10.5 m x 7 m, walls 0.12 m thick.
    assert!(close(b.max.x - b.min.x, 10.5 + 0.24, 1e-9) && close(b.max.y - b.min.y, 7.24, 1e-9));
    assert!(room.tags().len() >= 12);
    for t in room.tags() {
        let z = t.world_from_tag.translation.z;
        assert!((0.2..=0.6).contains(&z), "tag {} at {z}", t.id);
    }
    let kinds: std::collections::HashSet<_> = room.solids().iter().map(|s| s.kind).collect();
    for k in [
        SolidKind::TableTop,
        SolidKind::TableLeg,
        SolidKind::ChairSeat,
        SolidKind::ChairBack,
        SolidKind::Wall,
    ] {
        assert!(kinds.contains(&k), "{k:?}");
    }
    // The route goes out and comes back to the door.
    let r = room.route();
    assert!((r.points().last().unwrap() - r.start.translation()).norm() < 0.2);
    assert!(r.polyline_length() > 50.0);

    let hall = World::builtin("hallway").unwrap();
    assert_eq!(hall.tags().len(), 14);
    let ys: Vec<f64> = hall
        .tags()
        .iter()
        .map(|t| t.world_from_tag.translation.y)
        .collect();
    assert!(
        ys.windows(2).all(|w| w[0] * w[1] < 0.0),
        "alternating walls: {ys:?}"
    );
    let corner = World::builtin("corner").unwrap();
    let ahead = corner.first_obstacle_along(Vector2::zeros(), Vector2::x(), (0.05, 2.0), 10.0);
    assert!(close(ahead.unwrap(), 5.0, 1e-12));
    let left = corner.first_obstacle_along(Vector2::zeros(), Vector2::y(), (0.05, 2.0), 10.0);
    assert!(left.is_none(), "the open side");
}

/// The width of the passage across the route at each pose of its straight legs: the free
/// distances to the left and to the right of the rear-axle midpoint, at the walker's heights.
fn passage_widths(w: &World) -> Vec<(Pose2, f64, f64)> {
    w.route()
        .sample_poses(0.05, 0.5)
        .into_iter()
        .filter(|p| (p.heading / FRAC_PI_2 - (p.heading / FRAC_PI_2).round()).abs() < 1e-6)
        .map(|p| {
            let left = Vector2::new(-p.heading.sin(), p.heading.cos());
            let free = |d: Vector2<f64>| {
                w.first_obstacle_along(p.translation(), d, (0.02, 1.0), 3.0)
                    .unwrap_or(3.0)
            };
            (p, free(left), free(-left))
        })
        .collect()
}

#[test]
fn the_thesis_course_has_pinches_of_the_thesis_width_and_the_obstacle_course_none() {
    // The thesis: "a path at least 90 cm wide" everywhere.
    let thesis = passage_widths(&World::builtin("thesis-course").unwrap());
    let narrowest = thesis
        .iter()
        .map(|(_, l, r)| l + r)
        .fold(f64::INFINITY, f64::min);
    assert!((0.9..0.93).contains(&narrowest), "{narrowest}");
    // Stretches narrower than 1 m, and the route holds the middle of each within 2 cm.
    let mut pinches = 0;
    let mut inside = false;
    for (p, l, r) in &thesis {
        let narrow = l + r < 1.0;
        if narrow {
            assert!(
                (l - r).abs() < 0.04,
                "off centre at ({:.2}, {:.2}): {l:.3} / {r:.3}",
                p.x,
                p.y
            );
        }
        if narrow && !inside {
            pinches += 1;
        }
        inside = narrow;
    }
    // Six pinches, four of them passed out and back.
    assert_eq!(pinches, 10);
    let course = passage_widths(&World::builtin("obstacle-course").unwrap());
    let narrowest = course
        .iter()
        .map(|(_, l, r)| l + r)
        .fold(f64::INFINITY, f64::min);
    assert!(narrowest >= 1.2, "{narrowest}");
}

#[test]
fn route_sampling_rounds_corners_and_pivots_on_u_turns() {
    let r = Route {
        start: Pose2::IDENTITY,
        waypoints: vec![
            Vector2::new(2.0, 0.0),
            Vector2::new(2.0, 2.0),
            Vector2::new(2.0, 0.5),
        ],
        preferred_speed: 1.0,
    };
    let p = r.sample_poses(0.02, 0.5);
    // The arc keeps 0.5 m from the corner's centre (1.5, 0.5).
    let on_arc: Vec<_> = p
        .iter()
        .filter(|q| q.x > 1.5 + 1e-9 && q.y < 0.5 - 1e-9)
        .collect();
    assert!(!on_arc.is_empty());
    for q in on_arc {
        assert!(close(
            (q.translation() - Vector2::new(1.5, 0.5)).norm(),
            0.5,
            1e-9
        ));
    }
    // The U-turn at (2, 2) is a pivot: several poses there with headings from +90 to -90 deg.
    let at_top = p
        .iter()
        .filter(|q| (q.translation() - Vector2::new(2.0, 2.0)).norm() < 1e-9)
        .count();
    assert!(at_top >= 90, "{at_top}");
    assert!(close(p.last().unwrap().heading, -FRAC_PI_2, 1e-9));
}
