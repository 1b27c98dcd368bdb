//! The simulated room: walls, tables, chairs, doorways and AprilTags as vertical prisms, with
//! fast ray casting (the Kinect renderer's [`Scene`](super::scene::Scene)), horizontal sight
//! lines (the simulated user), footprint collision queries (the physics) and the true
//! occupancy grid (the mapping metrics).
//!
//! # Geometry
//! Everything is a [`Solid`]: an oriented rectangle on the floor plan extruded from `z_min` to
//! `z_max`. A table is a top and four legs, a chair a seat, four legs and a back, a doorway two
//! wall pieces and a lintel. World frame: x forward at the start, y left, z up, floor at z = 0.
//!
//! # Tag frame
//! [`TagPlacement::world_from_tag`] follows the apriltag convention: origin at the centre of the
//! black square, tag x to the right and y down as seen by a viewer facing the tag, z pointing
//! into the surface (away from that viewer). A tag is flush on a vertical face, so its x and z
//! are horizontal and y is world -z. A point on the tag at (x, y, 0) has the face coordinates
//! `u = x / size + 1/2`, `v = y / size + 1/2` of [`TagHit`](super::scene::TagHit).
//!
//! # World files
//! See [`file::WorldFile`] and `datasets/worlds/README.md` for the TOML schema. Overlap rule:
//! solids from *different* shapes must not overlap by more than 1 mm (touching is fine), except
//! that walls and door frames may overlap each other (corners and joins); the parts of one
//! shape (a table's top on its legs, a chair's back on its seat) may touch or overlap freely.

pub mod collide;
pub mod file;
mod geom;
pub mod occupancy;
mod plan;
mod ray;

pub use ray::ray_solid;

pub use collide::{BodyPart, Contact};
pub use file::{parse_world_file, WorldFile};
pub use geom::{Face, Rect2, Solid, SolidKind};
pub use occupancy::{DistanceField, OccupancyError, OccupancyTruth};

use crate::config::ConfigError;
use crate::geometry::{Pose2, Pose3};
use crate::landmarks::TagFamily;
use nalgebra::Vector2;
use ray::Grid;
use std::path::Path;

/// One AprilTag on a face of the world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TagPlacement {
    pub family: TagFamily,
    pub id: u32,
    /// Side of the black square, metres.
    pub size_m: f64,
    /// See the module documentation for the tag frame.
    pub world_from_tag: Pose3,
}

/// The route a perfect simulated user walks: from `start` (rear-axle midpoint and heading)
/// through the waypoints in order.
#[derive(Debug, Clone, PartialEq)]
pub struct Route {
    pub start: Pose2,
    pub waypoints: Vec<Vector2<f64>>,
    /// m/s.
    pub preferred_speed: f64,
}

/// A horizontal ceiling plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ceiling {
    pub height: f64,
    pub albedo: f32,
}

/// Axis-aligned extent of all solids.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    pub min: Vector2<f64>,
    pub max: Vector2<f64>,
    pub z_max: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("`{0}` is neither a world file nor a built-in world ({names})", names = BUILTIN_NAMES.join(", "))]
    Unknown(String),
    #[error("invalid world: {0}")]
    Invalid(String),
}

/// Names of the built-in worlds.
pub const BUILTIN_NAMES: [&str; 5] = [
    "corner",
    "obstacle-course",
    "thesis-course",
    "hallway",
    "corner-push",
];

fn builtin_text(name: &str) -> Option<&'static str> {
    match name {
        "corner" => Some(include_str!("../../../datasets/worlds/corner.toml")),
        "obstacle-course" => Some(include_str!(
            "../../../datasets/worlds/obstacle-course.toml"
        )),
        "thesis-course" => Some(include_str!("../../../datasets/worlds/thesis-course.toml")),
        "hallway" => Some(include_str!("../../../datasets/worlds/hallway.toml")),
        "corner-push" => Some(include_str!("../../../datasets/worlds/corner-push.toml")),
        _ => None,
    }
}

/// A room ready for queries. Built once; the acceleration grid is private and always matches
/// the solids.
#[derive(Debug, Clone)]
pub struct World {
    name: String,
    floor_albedo: f32,
    ceiling: Option<Ceiling>,
    solids: Vec<Solid>,
    tags: Vec<TagPlacement>,
    tag_faces: Vec<(usize, Face)>,
    route: Route,
    bounds: Bounds,
    grid: Grid,
}

impl World {
    /// A built-in world by name (see [`BUILTIN_NAMES`]).
    pub fn builtin(name: &str) -> Result<World, WorldError> {
        let text = builtin_text(name).ok_or_else(|| WorldError::Unknown(name.to_string()))?;
        let path = format!("datasets/worlds/{name}.toml");
        World::parse(Path::new(&path), text)
    }

    /// A world file, or a built-in world when `path_or_name` is not an existing file.
    pub fn load(path_or_name: &str) -> Result<World, WorldError> {
        let path = Path::new(path_or_name);
        if path.is_file() {
            let text = std::fs::read_to_string(path).map_err(|e| {
                ConfigError::single(path, "", None, format!("cannot read the file: {e}"))
            })?;
            return World::parse(path, &text);
        }
        if builtin_text(path_or_name).is_some() {
            return World::builtin(path_or_name);
        }
        Err(WorldError::Unknown(path_or_name.to_string()))
    }

    /// Parses and validates the text of a world file (`file` names it in errors).
    pub fn parse(file: &Path, text: &str) -> Result<World, WorldError> {
        let spec = parse_world_file(file, text)?;
        World::from_file(&spec)
    }

    /// Expands an already validated file.
    pub fn from_file(spec: &WorldFile) -> Result<World, WorldError> {
        let ex = spec.expand(&|_| true);
        if let Some(p) = ex.tag_problems.first() {
            return Err(WorldError::Invalid(format!("{}: {}", p.key, p.message)));
        }
        Ok(World::build(
            spec.name.clone(),
            spec.floor.albedo,
            file::ceiling_of(&spec.ceiling),
            ex.solids,
            ex.tags,
            ex.tag_faces,
            file::route_of(&spec.route),
        ))
    }

    /// A world made in code. Every tag must sit flush on a vertical face of a solid.
    pub fn from_parts(
        name: &str,
        floor_albedo: f32,
        ceiling: Option<Ceiling>,
        solids: Vec<Solid>,
        tags: Vec<TagPlacement>,
        route: Route,
    ) -> Result<World, WorldError> {
        for s in &solids {
            let f = &s.footprint;
            let ok = [f.cx, f.cy, f.yaw, s.z_min, s.z_max]
                .iter()
                .all(|v| v.is_finite())
                && f.half_length > 0.0
                && f.half_width > 0.0
                && s.z_max > s.z_min
                && f.half_length.is_finite()
                && f.half_width.is_finite();
            if !ok {
                return Err(WorldError::Invalid(format!(
                    "solid `{}` is degenerate",
                    s.name
                )));
            }
        }
        let mut faces = Vec::with_capacity(tags.len());
        for t in &tags {
            let f = file::find_face(&solids, t).ok_or_else(|| {
                WorldError::Invalid(format!("{} {} is not on a surface", t.family, t.id))
            })?;
            faces.push(f);
        }
        Ok(World::build(
            name.to_string(),
            floor_albedo,
            ceiling,
            solids,
            tags,
            faces,
            route,
        ))
    }

    fn build(
        name: String,
        floor_albedo: f32,
        ceiling: Option<Ceiling>,
        solids: Vec<Solid>,
        tags: Vec<TagPlacement>,
        tag_faces: Vec<(usize, Face)>,
        route: Route,
    ) -> World {
        let mut min = Vector2::new(f64::INFINITY, f64::INFINITY);
        let mut max = -min;
        let mut z_max: f64 = 0.0;
        for s in &solids {
            let (x0, y0, x1, y1) = s.footprint.aabb();
            min = min.inf(&Vector2::new(x0, y0));
            max = max.sup(&Vector2::new(x1, y1));
            z_max = z_max.max(s.z_max);
        }
        if solids.is_empty() {
            min = Vector2::new(-1.0, -1.0);
            max = Vector2::new(1.0, 1.0);
        }
        let bounds = Bounds { min, max, z_max };
        let mut grid = Grid::build(&solids, &bounds);
        grid.attach_tags(&tags, &tag_faces);
        World {
            name,
            floor_albedo,
            ceiling,
            solids,
            tags,
            tag_faces,
            route,
            bounds,
            grid,
        }
    }

    pub fn name(&self) -> &str {
        &self.name
    }
    pub fn solids(&self) -> &[Solid] {
        &self.solids
    }
    pub fn tags(&self) -> &[TagPlacement] {
        &self.tags
    }

    /// The tags' centres on the floor plan as a surveyed map (`tags.toml`), each with an
    /// isotropic standard deviation `sigma_m`: what a careful survey of the walls would give.
    pub fn surveyed_tags(&self, sigma_m: f64) -> crate::config::TagMap {
        let var = sigma_m * sigma_m;
        crate::config::TagMap {
            source: format!("world {} (surveyed, sd {sigma_m} m)", self.name),
            tag: self
                .tags
                .iter()
                .map(|t| {
                    let c = t.world_from_tag.translation.vector;
                    crate::config::MappedTag {
                        id: t.id,
                        position_m: [c.x, c.y],
                        covariance_m2: [var, 0.0, var],
                        observations: 0,
                    }
                })
                .collect(),
        }
    }
    /// For each tag (same order as [`World::tags`]): the index of its solid and the face.
    pub fn tag_faces(&self) -> &[(usize, Face)] {
        &self.tag_faces
    }
    pub fn route(&self) -> &Route {
        &self.route
    }
    pub fn bounds(&self) -> &Bounds {
        &self.bounds
    }
    pub fn floor_albedo(&self) -> f32 {
        self.floor_albedo
    }
    pub fn ceiling(&self) -> Option<Ceiling> {
        self.ceiling
    }
}

impl Route {
    /// Every point of the route in order, the start first.
    pub fn points(&self) -> Vec<Vector2<f64>> {
        let mut p = vec![self.start.translation()];
        p.extend(self.waypoints.iter().copied());
        p
    }

    /// Total length of the polyline through the points, metres.
    pub fn polyline_length(&self) -> f64 {
        self.points().windows(2).map(|w| (w[1] - w[0]).norm()).sum()
    }

    /// Poses of the rear-axle midpoint along the route, heading along the path, about `step`
    /// metres apart: straight lines between the points, corners rounded with arcs of radius
    /// `turn_radius` (smaller when the legs are short), and turns sharper than 115 degrees (and a
    /// start heading off the first leg) made by pivoting in place in steps of at most 2 degrees.
    pub fn sample_poses(&self, step: f64, turn_radius: f64) -> Vec<Pose2> {
        let step = if step.is_finite() && step > 1e-4 {
            step
        } else {
            0.02
        };
        let pts = self.points();
        let mut out = vec![self.start];
        let mut heading = self.start.heading;
        let mut pos = pts[0];
        let pivot = |out: &mut Vec<Pose2>, p: Vector2<f64>, h0: f64, h1: f64| {
            let d = crate::geometry::angle_diff(h1, h0);
            let n = (d.abs() / 2f64.to_radians()).ceil().max(1.0) as usize;
            for k in 1..=n {
                out.push(Pose2::new(p.x, p.y, h0 + d * k as f64 / n as f64));
            }
        };
        let line = |out: &mut Vec<Pose2>, a: Vector2<f64>, b: Vector2<f64>, h: f64| {
            let len = (b - a).norm();
            let n = (len / step).ceil() as usize;
            for k in 1..=n {
                let p = a + (b - a) * (k as f64 / n as f64);
                out.push(Pose2::new(p.x, p.y, h));
            }
        };
        // Drop repeated points.
        let mut legs: Vec<Vector2<f64>> = vec![pts[0]];
        for p in &pts[1..] {
            if (p - legs.last().copied().unwrap_or(*p)).norm() > 1e-9 {
                legs.push(*p);
            }
        }
        for i in 1..legs.len() {
            let (a, b) = (legs[i - 1], legs[i]);
            let dir = (b - a).normalize();
            let h = dir.y.atan2(dir.x);
            let turn = crate::geometry::angle_diff(h, heading);
            if turn.abs() > 1e-9 {
                pivot(&mut out, pos, heading, h);
                heading = h;
            }
            // Where this leg ends: at b, or at the start of the arc into the next leg.
            let mut end = b;
            let mut arc = None;
            if i + 1 < legs.len() {
                let next = (legs[i + 1] - b).normalize();
                let theta = crate::geometry::angle_diff(next.y.atan2(next.x), h);
                if theta.abs() > 1e-6 && theta.abs() < 115f64.to_radians() {
                    let half = (0.5 * theta.abs()).tan();
                    let room = 0.5 * (b - pos).norm().min((legs[i + 1] - b).norm());
                    let d = (turn_radius.max(0.0) * half).min(room);
                    if d > 1e-6 {
                        end = b - dir * d;
                        arc = Some((d / half, theta, b + next * d));
                    }
                }
            }
            line(&mut out, pos, end, heading);
            pos = end;
            if let Some((r, theta, exit)) = arc {
                let normal = if theta > 0.0 {
                    Vector2::new(-dir.y, dir.x)
                } else {
                    Vector2::new(dir.y, -dir.x)
                };
                let centre = end + normal * r;
                let n = ((r * theta.abs()) / step)
                    .max(theta.abs() / 2f64.to_radians())
                    .ceil()
                    .max(1.0) as usize;
                let rel = end - centre;
                for k in 1..=n {
                    let a = theta * k as f64 / n as f64;
                    let (s, c) = a.sin_cos();
                    let p = centre + Vector2::new(c * rel.x - s * rel.y, s * rel.x + c * rel.y);
                    out.push(Pose2::new(p.x, p.y, heading + a));
                }
                heading = crate::geometry::wrap_angle(heading + theta);
                pos = exit;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests;
