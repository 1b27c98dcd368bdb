//! Collision queries for the walker's body: which part touches which solid, how deep, where.

use super::geom::{polygon_centroid, Rect2, SolidKind};
use super::World;
use crate::config::WalkerCalibration;
use crate::geometry::Pose2;
use nalgebra::Vector2;

/// A part of the walker's body: an oriented rectangle in the walker frame (origin at the
/// rear-axle midpoint on the floor, x forward, y left) spanning `z_min..z_max` above the floor.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyPart {
    pub name: String,
    pub rect: Rect2,
    pub z_min: f64,
    pub z_max: f64,
}

impl BodyPart {
    /// A part from its extent in the walker frame: `x` from `back` to `front`, `y` from
    /// `right` to `left` (so `right < left`), heights `z_min..z_max`.
    pub fn from_extent(
        name: &str,
        back: f64,
        front: f64,
        right: f64,
        left: f64,
        z_min: f64,
        z_max: f64,
    ) -> BodyPart {
        BodyPart {
            name: name.to_string(),
            rect: Rect2::from_corners(back, right, front, left),
            z_min,
            z_max,
        }
    }

    /// A plausible body from the walker calibration: `frame` (the frame's full length and width,
    /// floor to handle height), `left-wheel` and `right-wheel` (the rear wheels, one diameter
    /// long, from 5 cm inside the contact track out to the protrusion beyond the frame). The
    /// integrator may define its own parts; this is a starting point.
    pub fn walker_parts(cal: &WalkerCalibration) -> Vec<BodyPart> {
        let f = &cal.frame;
        let back = -f.rear_overhang_m;
        let front = f.length_m - f.rear_overhang_m;
        let half = 0.5 * f.width_m;
        let r = cal.rear_wheel_radius_m();
        let outer = half + f.rear_wheel_protrusion_m;
        let inner = (0.5 * cal.wheels.rear_track_m - 0.025).min(outer - 0.01);
        vec![
            BodyPart::from_extent("frame", back, front, -half, half, 0.0, cal.handles.height_m),
            BodyPart::from_extent("left-wheel", -r, r, inner, outer, 0.0, 2.0 * r),
            BodyPart::from_extent("right-wheel", -r, r, -outer, -inner, 0.0, 2.0 * r),
        ]
    }
}

/// One part of the body overlapping one solid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// Index into the parts given to [`World::contacts`].
    pub part: usize,
    /// Index into [`World::solids`].
    pub solid: usize,
    pub kind: SolidKind,
    /// The smallest horizontal translation of the part that separates it from the solid, m.
    pub penetration: f64,
    /// Unit direction (world frame, horizontal) in which the part must move by `penetration`
    /// to get clear: the contact normal pointing from the solid into the part.
    pub normal: Vector2<f64>,
    /// The centroid of the overlap region on the floor plan (world frame).
    pub point: Vector2<f64>,
}

impl World {
    /// Every (part, solid) pair whose interiors overlap with the walker at `pose`. Parts and
    /// solids overlap when their height ranges overlap and their footprints do; touching is
    /// not a contact.
    pub fn contacts(&self, pose: &Pose2, parts: &[BodyPart]) -> Vec<Contact> {
        let mut out = Vec::new();
        self.contacts_into(pose, parts, &mut out);
        out
    }

    /// [`World::contacts`] into a buffer that is cleared first (no allocation once warm).
    pub fn contacts_into(&self, pose: &Pose2, parts: &[BodyPart], out: &mut Vec<Contact>) {
        out.clear();
        let mut cand = Vec::with_capacity(16);
        for (pi, part) in parts.iter().enumerate() {
            let r = part.rect.transformed(pose.x, pose.y, pose.heading);
            let (x0, y0, x1, y1) = r.aabb();
            self.grid.candidates(x0, y0, x1, y1, &mut cand);
            for &si in &cand {
                let s = &self.solids[si as usize];
                if !(part.z_min < s.z_max && part.z_max > s.z_min) {
                    continue;
                }
                if let Some((depth, normal)) = r.penetration(&s.footprint) {
                    let poly = r.intersection_polygon(&s.footprint);
                    let point = polygon_centroid(&poly).unwrap_or_else(|| r.centre());
                    out.push(Contact {
                        part: pi,
                        solid: si as usize,
                        kind: s.kind,
                        penetration: depth,
                        normal,
                        point,
                    });
                }
            }
        }
    }

    /// True when no part overlaps any solid.
    pub fn is_clear(&self, pose: &Pose2, parts: &[BodyPart]) -> bool {
        let mut cand = Vec::with_capacity(16);
        for part in parts {
            let r = part.rect.transformed(pose.x, pose.y, pose.heading);
            let (x0, y0, x1, y1) = r.aabb();
            self.grid.candidates(x0, y0, x1, y1, &mut cand);
            for &si in &cand {
                let s = &self.solids[si as usize];
                if part.z_min < s.z_max
                    && part.z_max > s.z_min
                    && r.penetration(&s.footprint).is_some()
                {
                    return false;
                }
            }
        }
        true
    }
}
