//! The one geometric primitive of a world: a vertical prism over an oriented rectangle.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

/// An oriented rectangle on the floor plan: centre, half extents along its own x (length) and
/// y (width) axes, and the yaw of its x axis (radians, counter-clockwise from world +x).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rect2 {
    pub cx: f64,
    pub cy: f64,
    pub half_length: f64,
    pub half_width: f64,
    pub yaw: f64,
}

impl Rect2 {
    pub fn new(cx: f64, cy: f64, half_length: f64, half_width: f64, yaw: f64) -> Self {
        Rect2 {
            cx,
            cy,
            half_length,
            half_width,
            yaw,
        }
    }

    /// An axis-aligned rectangle from its corners (in any order).
    pub fn from_corners(x0: f64, y0: f64, x1: f64, y1: f64) -> Self {
        Rect2::new(
            0.5 * (x0 + x1),
            0.5 * (y0 + y1),
            0.5 * (x1 - x0).abs(),
            0.5 * (y1 - y0).abs(),
            0.0,
        )
    }

    pub fn centre(&self) -> Vector2<f64> {
        Vector2::new(self.cx, self.cy)
    }

    /// Unit vectors of the rectangle's own x (length) and y (width) axes in the parent frame.
    pub fn axes(&self) -> (Vector2<f64>, Vector2<f64>) {
        let (s, c) = self.yaw.sin_cos();
        (Vector2::new(c, s), Vector2::new(-s, c))
    }

    /// The four corners, counter-clockwise starting at local (+l, +w).
    pub fn corners(&self) -> [Vector2<f64>; 4] {
        let (ax, ay) = self.axes();
        let (l, w) = (ax * self.half_length, ay * self.half_width);
        let c = self.centre();
        [c + l + w, c - l + w, c - l - w, c + l - w]
    }

    /// Parent-frame point into the rectangle's local frame.
    pub fn to_local(&self, p: Vector2<f64>) -> Vector2<f64> {
        let (s, c) = self.yaw.sin_cos();
        let d = p - self.centre();
        Vector2::new(c * d.x + s * d.y, -s * d.x + c * d.y)
    }

    /// Local point into the parent frame.
    pub fn to_parent(&self, p: Vector2<f64>) -> Vector2<f64> {
        let (s, c) = self.yaw.sin_cos();
        Vector2::new(self.cx + c * p.x - s * p.y, self.cy + s * p.x + c * p.y)
    }

    /// True when `p` lies inside or on the boundary (grown by `margin`).
    pub fn contains(&self, p: Vector2<f64>, margin: f64) -> bool {
        let q = self.to_local(p);
        q.x.abs() <= self.half_length + margin && q.y.abs() <= self.half_width + margin
    }

    /// The axis-aligned bounding box `(min_x, min_y, max_x, max_y)`.
    pub fn aabb(&self) -> (f64, f64, f64, f64) {
        let (s, c) = self.yaw.sin_cos();
        let ex = (c * self.half_length).abs() + (s * self.half_width).abs();
        let ey = (s * self.half_length).abs() + (c * self.half_width).abs();
        (self.cx - ex, self.cy - ey, self.cx + ex, self.cy + ey)
    }

    /// This rectangle, given in the frame of `frame_pose` (x, y, yaw), expressed in the parent frame.
    pub fn transformed(&self, x: f64, y: f64, yaw: f64) -> Rect2 {
        let (s, c) = yaw.sin_cos();
        Rect2::new(
            x + c * self.cx - s * self.cy,
            y + s * self.cx + c * self.cy,
            self.half_length,
            self.half_width,
            self.yaw + yaw,
        )
    }

    /// Separating-axis test. `Some((depth, normal))` when the interiors overlap: `depth` is the
    /// smallest translation that separates them and `normal` the unit direction in which `self`
    /// must move by `depth` to get clear of `other`. `None` when they are apart or only touch.
    pub fn penetration(&self, other: &Rect2) -> Option<(f64, Vector2<f64>)> {
        let (a0, a1) = self.axes();
        let (b0, b1) = other.axes();
        let d = self.centre() - other.centre();
        let mut best = (f64::INFINITY, Vector2::zeros());
        for axis in [a0, a1, b0, b1] {
            let ra = self.half_length * axis.dot(&a0).abs() + self.half_width * axis.dot(&a1).abs();
            let rb =
                other.half_length * axis.dot(&b0).abs() + other.half_width * axis.dot(&b1).abs();
            let dist = d.dot(&axis);
            let overlap = ra + rb - dist.abs();
            if overlap <= 0.0 {
                return None;
            }
            if overlap < best.0 {
                let n = if dist >= 0.0 { axis } else { -axis };
                best = (overlap, n);
            }
        }
        Some(best)
    }

    /// The overlap of two rectangles as a convex polygon (empty when they do not overlap).
    pub fn intersection_polygon(&self, other: &Rect2) -> Vec<Vector2<f64>> {
        let mut poly: Vec<Vector2<f64>> = self.corners().to_vec();
        let clip = other.corners();
        for i in 0..4 {
            let (a, b) = (clip[i], clip[(i + 1) % 4]);
            let edge = b - a;
            // Inside is to the left of a counter-clockwise edge.
            let side = |p: &Vector2<f64>| edge.x * (p.y - a.y) - edge.y * (p.x - a.x);
            let mut out = Vec::with_capacity(poly.len() + 2);
            for j in 0..poly.len() {
                let (p, q) = (poly[j], poly[(j + 1) % poly.len()]);
                let (sp, sq) = (side(&p), side(&q));
                if sp >= 0.0 {
                    out.push(p);
                }
                if (sp >= 0.0) != (sq >= 0.0) {
                    let t = sp / (sp - sq);
                    out.push(p + (q - p) * t);
                }
            }
            poly = out;
            if poly.is_empty() {
                break;
            }
        }
        poly
    }
}

/// The centroid of a convex polygon (the vertex mean when its area vanishes).
pub(crate) fn polygon_centroid(poly: &[Vector2<f64>]) -> Option<Vector2<f64>> {
    if poly.is_empty() {
        return None;
    }
    let (mut a, mut c) = (0.0, Vector2::zeros());
    for i in 0..poly.len() {
        let (p, q) = (poly[i], poly[(i + 1) % poly.len()]);
        let cross = p.x * q.y - q.x * p.y;
        a += cross;
        c += (p + q) * cross;
    }
    if a.abs() < 1e-15 {
        let n = poly.len() as f64;
        return Some(poly.iter().sum::<Vector2<f64>>() / n);
    }
    Some(c / (3.0 * a))
}

/// What a solid is, so that a collision can tell a table's lip from its leg.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SolidKind {
    Wall,
    DoorFrame,
    Box,
    TableTop,
    TableLeg,
    ChairSeat,
    ChairLeg,
    ChairBack,
}

impl SolidKind {
    pub fn name(&self) -> &'static str {
        match self {
            SolidKind::Wall => "wall",
            SolidKind::DoorFrame => "door-frame",
            SolidKind::Box => "box",
            SolidKind::TableTop => "table-top",
            SolidKind::TableLeg => "table-leg",
            SolidKind::ChairSeat => "chair-seat",
            SolidKind::ChairLeg => "chair-leg",
            SolidKind::ChairBack => "chair-back",
        }
    }

    /// Walls and door frames may overlap each other (corners, joins).
    pub fn is_structural(&self) -> bool {
        matches!(self, SolidKind::Wall | SolidKind::DoorFrame)
    }
}

/// A vertical prism: `footprint` extruded from `z_min` to `z_max`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Solid {
    pub name: String,
    pub kind: SolidKind,
    pub footprint: Rect2,
    pub z_min: f64,
    pub z_max: f64,
    /// Diffuse reflectance in [0, 1].
    pub albedo: f32,
}

/// One vertical face of a solid: local +x, -x, +y or -y side of its footprint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Face {
    PlusX,
    MinusX,
    PlusY,
    MinusY,
}

impl Face {
    pub const ALL: [Face; 4] = [Face::PlusX, Face::MinusX, Face::PlusY, Face::MinusY];
}

impl Solid {
    /// The face's outward unit normal, the point at its centre (floor plan) and the unit vector
    /// along it (counter-clockwise seen from above, i.e. to the right for a viewer facing it)
    /// with its half extent along that vector.
    pub fn face_frame(&self, face: Face) -> (Vector2<f64>, Vector2<f64>, Vector2<f64>, f64) {
        let (ax, ay) = self.footprint.axes();
        let c = self.footprint.centre();
        let (hl, hw) = (self.footprint.half_length, self.footprint.half_width);
        match face {
            Face::PlusX => (ax, c + ax * hl, ay, hw),
            Face::MinusX => (-ax, c - ax * hl, -ay, hw),
            Face::PlusY => (ay, c + ay * hw, -ax, hl),
            Face::MinusY => (-ay, c - ay * hw, ax, hl),
        }
    }
}
