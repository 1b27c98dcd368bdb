//! Small hand-made scenes for the renderer's tests, examples and benchmarks: infinite planes,
//! axis-aligned boxes and flat AprilTags (black square plus its white quiet zone).

use crate::landmarks::TagFamily;
use crate::sim::scene::{Scene, SceneHit, TagHit};
use nalgebra::{Point3, Vector3};

/// An infinite plane through `point` with normal `normal` (either side is hit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    pub point: Point3<f64>,
    pub normal: Vector3<f64>,
    pub albedo: f32,
}

/// An axis-aligned box between `min` and `max` (world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisBox {
    pub min: Point3<f64>,
    pub max: Point3<f64>,
    pub albedo: f32,
}

/// A flat tag: `size_m` is the side of the black square; the quiet zone of one cell
/// (`size_m / width_at_border`) around it belongs to the tag too.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TagQuad {
    pub family: TagFamily,
    pub id: u32,
    pub centre: Point3<f64>,
    /// Unit vector along the tag's `u` axis (to the right as seen from the front).
    pub right: Vector3<f64>,
    /// Unit vector along the tag's `v` axis (down as seen from the front).
    pub down: Vector3<f64>,
    pub size_m: f64,
    /// Reflectance of the white paper.
    pub albedo: f32,
    /// Cells across the black square (8 for tag36h11).
    pub width_at_border: u32,
}

impl TagQuad {
    /// An upright tag36h11 (its top toward world +z) whose printed face looks along `front` (horizontal).
    /// Returns `None` when `front` is not a usable horizontal direction.
    pub fn upright(
        id: u32,
        centre: Point3<f64>,
        front: Vector3<f64>,
        size_m: f64,
    ) -> Option<TagQuad> {
        let front = Vector3::new(front.x, front.y, 0.0).try_normalize(1e-12)?;
        // A viewer looking along -front with z up has "right" = up x front.
        let right = Vector3::z().cross(&front);
        Some(TagQuad {
            family: TagFamily::Tag36h11,
            id,
            centre,
            right,
            down: -Vector3::z(),
            size_m,
            albedo: 0.85,
            width_at_border: 8,
        })
    }

    /// The unit normal of the printed face (toward a viewer in front of it).
    pub fn front(&self) -> Vector3<f64> {
        self.down.cross(&self.right)
    }
}

/// One of the shapes of a [`ShapeScene`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    Plane(Plane),
    Box(AxisBox),
    Tag(TagQuad),
}

/// A list of shapes; a ray returns the nearest. Tags win ties with the surface they are on.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ShapeScene {
    pub shapes: Vec<Shape>,
}

/// Distance at which a ray meets a plane, if in front of the origin.
fn plane_t(
    origin: &Point3<f64>,
    dir: &Vector3<f64>,
    point: &Point3<f64>,
    normal: &Vector3<f64>,
) -> Option<f64> {
    plane_t_within(origin, dir, point, normal, f64::INFINITY)
}

/// [`plane_t`] limited to `t <= max`, deciding before it divides (most planes are rejected).
#[inline]
fn plane_t_within(
    origin: &Point3<f64>,
    dir: &Vector3<f64>,
    point: &Point3<f64>,
    normal: &Vector3<f64>,
    max: f64,
) -> Option<f64> {
    let denom = normal.dot(dir);
    let num = (point - origin).dot(normal);
    // t = num / denom in (1e-9, max], tested as num against multiples of denom.
    let ok = if denom > 1e-12 {
        num > 1e-9 * denom && num <= max * denom
    } else if denom < -1e-12 {
        num < 1e-9 * denom && num >= max * denom
    } else {
        false
    };
    ok.then(|| num / denom)
}

fn facing(normal: Vector3<f64>, dir: &Vector3<f64>) -> Vector3<f64> {
    if normal.dot(dir) > 0.0 {
        -normal
    } else {
        normal
    }
}

impl ShapeScene {
    pub fn new() -> Self {
        ShapeScene::default()
    }

    pub fn with(mut self, shape: Shape) -> Self {
        self.shapes.push(shape);
        self
    }

    /// A wall facing the origin: the plane x = `distance_m`, grey.
    pub fn wall_at_x(distance_m: f64) -> Self {
        ShapeScene::new().with(Shape::Plane(Plane {
            point: Point3::new(distance_m, 0.0, 0.0),
            normal: -Vector3::x(),
            albedo: 0.6,
        }))
    }

    /// The floor z = 0.
    pub fn floor() -> Shape {
        Shape::Plane(Plane {
            point: Point3::origin(),
            normal: Vector3::z(),
            albedo: 0.35,
        })
    }
}

fn hit_shape(
    shape: &Shape,
    origin: &Point3<f64>,
    dir: &Vector3<f64>,
    max: f64,
) -> Option<SceneHit> {
    match shape {
        Shape::Plane(p) => {
            let t = plane_t(origin, dir, &p.point, &p.normal)?;
            (t <= max).then(|| SceneHit {
                distance: t,
                normal: facing(p.normal, dir),
                albedo: p.albedo,
                tag: None,
            })
        }
        Shape::Box(b) => {
            // Slab method; the entry face gives the normal.
            let (mut t0, mut t1) = (0.0f64, max);
            let mut axis = usize::MAX;
            for k in 0..3 {
                let (o, d) = (origin[k], dir[k]);
                if d.abs() < 1e-15 {
                    if o < b.min[k] || o > b.max[k] {
                        return None;
                    }
                    continue;
                }
                let (mut a, mut c) = ((b.min[k] - o) / d, (b.max[k] - o) / d);
                if a > c {
                    std::mem::swap(&mut a, &mut c);
                }
                if a > t0 {
                    t0 = a;
                    axis = k;
                }
                t1 = t1.min(c);
                if t0 > t1 {
                    return None;
                }
            }
            if axis == usize::MAX {
                return None; // origin inside the box
            }
            let mut n = Vector3::zeros();
            n[axis] = -dir[axis].signum();
            Some(SceneHit {
                distance: t0,
                normal: n,
                albedo: b.albedo,
                tag: None,
            })
        }
        Shape::Tag(tag) => {
            let normal = tag.front();
            let t = plane_t(origin, dir, &tag.centre, &normal)?;
            if t > max {
                return None;
            }
            let p = origin + dir * t;
            let rel = p - tag.centre;
            let u = rel.dot(&tag.right) / tag.size_m + 0.5;
            let v = rel.dot(&tag.down) / tag.size_m + 0.5;
            let q = 1.0 / tag.width_at_border.max(1) as f64;
            let inside = |s: f64| (-q..=1.0 + q).contains(&s);
            (inside(u) && inside(v)).then(|| SceneHit {
                distance: t,
                normal: facing(normal, dir),
                albedo: tag.albedo,
                tag: Some(TagHit {
                    family: tag.family,
                    id: tag.id,
                    u,
                    v,
                }),
            })
        }
    }
}

/// Only the distance to a shape, with the ray's reciprocal direction computed once for all boxes (the cheap test
/// run against every shape; the full hit is built for the nearest one alone).
#[inline]
fn shape_t(
    shape: &Shape,
    origin: &Point3<f64>,
    dir: &Vector3<f64>,
    inv: &mut Option<Vector3<f64>>,
    max: f64,
) -> Option<f64> {
    match shape {
        Shape::Plane(p) => plane_t_within(origin, dir, &p.point, &p.normal, max),
        Shape::Box(b) => {
            let inv = *inv.get_or_insert_with(|| dir.map(|v| 1.0 / v));
            let (mut t0, mut t1) = (f64::NEG_INFINITY, max);
            for k in 0..3 {
                if dir[k].abs() < 1e-15 {
                    if origin[k] < b.min[k] || origin[k] > b.max[k] {
                        return None;
                    }
                    continue;
                }
                let a = (b.min[k] - origin[k]) * inv[k];
                let c = (b.max[k] - origin[k]) * inv[k];
                t0 = t0.max(a.min(c));
                t1 = t1.min(a.max(c));
            }
            (t0 > 0.0 && t0 <= t1).then_some(t0)
        }
        Shape::Tag(tag) => {
            let normal = tag.front();
            let t = plane_t_within(origin, dir, &tag.centre, &normal, max)?;
            let rel = origin + dir * t - tag.centre;
            let half = 0.5 + 1.0 / tag.width_at_border.max(1) as f64;
            let reach = half * tag.size_m;
            (rel.dot(&tag.right).abs() <= reach && rel.dot(&tag.down).abs() <= reach).then_some(t)
        }
    }
}

impl Scene for ShapeScene {
    fn raycast(
        &self,
        origin: &Point3<f64>,
        direction: &Vector3<f64>,
        max_distance: f64,
    ) -> Option<SceneHit> {
        let mut inv = None;
        let mut best: Option<(f64, usize)> = None;
        for (i, shape) in self.shapes.iter().enumerate() {
            let limit = best.map_or(max_distance, |b| b.0);
            // Tags win ties with the surface they are printed on.
            let slack = if matches!(shape, Shape::Tag(_)) {
                1e-6
            } else {
                0.0
            };
            if let Some(t) = shape_t(shape, origin, direction, &mut inv, limit + slack) {
                if best.is_none_or(|b| t < b.0 || slack > 0.0) {
                    best = Some((t, i));
                }
            }
        }
        let (t, i) = best?;
        match &self.shapes[i] {
            // The distance is known: build the hit without testing the plane again.
            Shape::Plane(p) => Some(SceneHit {
                distance: t,
                normal: facing(p.normal, direction),
                albedo: p.albedo,
                tag: None,
            }),
            shape => hit_shape(shape, origin, direction, t + 1e-6),
        }
    }
}

/// A small room for the example and the benchmark: floor, three walls, two boxes and four
/// 0.165 m tag36h11 tags (ids 0-3), seen by a walker at the origin heading along +x.
pub fn demo_room() -> ShapeScene {
    let plane = |p: [f64; 3], n: [f64; 3], albedo: f32| {
        Shape::Plane(Plane {
            point: Point3::new(p[0], p[1], p[2]),
            normal: Vector3::new(n[0], n[1], n[2]),
            albedo,
        })
    };
    let boxed = |min: [f64; 3], max: [f64; 3], albedo: f32| {
        Shape::Box(AxisBox {
            min: Point3::from(min),
            max: Point3::from(max),
            albedo,
        })
    };
    let mut scene = ShapeScene::new()
        .with(ShapeScene::floor())
        .with(plane([3.9, 0.0, 0.0], [-1.0, 0.0, 0.0], 0.7))
        .with(plane([0.0, 1.5, 0.0], [0.0, -1.0, 0.0], 0.6))
        .with(plane([0.0, -1.5, 0.0], [0.0, 1.0, 0.0], 0.55))
        .with(boxed([1.8, -0.9, 0.0], [2.2, -0.5, 0.7], 0.45))
        .with(boxed([2.8, 0.4, 0.0], [3.2, 0.8, 0.45], 0.3));
    let tags = [
        (0, [3.8995, 0.3, 0.8], [-1.0, 0.0, 0.0]),
        (1, [3.4, 1.4995, 0.75], [0.0, -1.0, 0.0]),
        (2, [1.7995, -0.7, 0.4], [-1.0, 0.0, 0.0]),
        (3, [3.3, -1.4995, 0.9], [0.0, 1.0, 0.0]),
    ];
    for (id, c, n) in tags {
        if let Some(tag) = TagQuad::upright(id, Point3::from(c), Vector3::from(n), 0.165) {
            scene.shapes.push(Shape::Tag(tag));
        }
    }
    scene
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rays_find_the_nearest_shape_and_tag_coordinates() {
        let tag = TagQuad::upright(3, Point3::new(2.0, 0.0, 1.0), -Vector3::x(), 0.16).unwrap();
        let scene = ShapeScene::wall_at_x(2.0)
            .with(Shape::Tag(tag))
            .with(Shape::Box(AxisBox {
                min: Point3::new(1.0, 0.5, 0.0),
                max: Point3::new(1.2, 0.7, 0.5),
                albedo: 0.5,
            }));
        let o = Point3::new(0.0, 0.0, 1.0);
        // Centre of the tag.
        let h = scene.raycast(&o, &Vector3::x(), 10.0).unwrap();
        assert!((h.distance - 2.0).abs() < 1e-9);
        let t = h.tag.unwrap();
        assert!((t.u - 0.5).abs() < 1e-9 && (t.v - 0.5).abs() < 1e-9);
        assert_eq!(h.normal, -Vector3::x());
        // Top-left corner as seen from the front (viewer looks along +x: right is -y, up is +z).
        let d = (Point3::new(2.0, 0.08, 1.08) - o).normalize();
        let t = scene.raycast(&o, &d, 10.0).unwrap().tag.unwrap();
        assert!(t.u.abs() < 1e-9 && t.v.abs() < 1e-9, "{t:?}");
        // The box, hit on its -x face.
        let d = (Point3::new(1.0, 0.6, 0.2) - o).normalize();
        let h = scene.raycast(&o, &d, 10.0).unwrap();
        assert_eq!(h.normal, -Vector3::x());
        assert!(h.tag.is_none());
        // Out of reach.
        assert!(scene.raycast(&o, &Vector3::x(), 1.5).is_none());
    }
}
