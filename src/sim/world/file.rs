//! The world file (TOML): schema, validation and expansion into solids and tag poses.

use super::geom::{Face, Rect2, Solid, SolidKind};
use super::{Ceiling, Route, TagPlacement};
use crate::config::{line_of_key, ConfigError, Problem, Validate, Validator};
use crate::landmarks::TagFamily;
use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion, Vector2, Vector3};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// How far (m) a tag's centre may lie off the face it sits on.
pub const TAG_FACE_TOLERANCE_M: f64 = 0.005;
/// Overlaps up to this depth (m) between solids count as touching, not overlapping.
pub const TOUCH_TOLERANCE_M: f64 = 0.001;

fn d_albedo_floor() -> f32 {
    0.35
}
fn d_albedo_wall() -> f32 {
    0.7
}
fn d_albedo_wood() -> f32 {
    0.45
}
fn d_albedo_chair() -> f32 {
    0.15
}
fn d_thickness() -> f64 {
    0.12
}
fn d_wall_height() -> f64 {
    2.5
}
fn d_top_height() -> f64 {
    0.74
}
fn d_top_thickness() -> f64 {
    0.03
}
fn d_leg_size() -> f64 {
    0.05
}
fn d_leg_inset() -> f64 {
    0.05
}
fn d_seat_size() -> [f64; 2] {
    [0.46, 0.46]
}
fn d_seat_height() -> f64 {
    0.46
}
fn d_seat_thickness() -> f64 {
    0.06
}
fn d_chair_leg() -> f64 {
    0.04
}
fn d_back_height() -> f64 {
    0.9
}
fn d_back_thickness() -> f64 {
    0.05
}
fn d_lintel() -> f64 {
    2.0
}
fn d_tag_size() -> f64 {
    0.165
}
fn d_speed() -> f64 {
    1.0
}
fn d_ceiling_albedo() -> f32 {
    0.8
}

/// The whole file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldFile {
    pub name: String,
    pub floor: FloorSpec,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ceiling: Option<CeilingSpec>,
    #[serde(default)]
    pub wall: Vec<WallSpec>,
    #[serde(default)]
    pub doorway: Vec<DoorwaySpec>,
    #[serde(default, rename = "box")]
    pub boxes: Vec<BoxSpec>,
    #[serde(default)]
    pub table: Vec<TableSpec>,
    #[serde(default)]
    pub chair: Vec<ChairSpec>,
    #[serde(default)]
    pub tag: Vec<TagSpec>,
    pub route: RouteSpec,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FloorSpec {
    #[serde(default = "d_albedo_floor")]
    pub albedo: f32,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CeilingSpec {
    pub height: f64,
    #[serde(default = "d_ceiling_albedo")]
    pub albedo: f32,
}

/// A straight wall along the centre line `from` -> `to`, extended by half its thickness at both
/// ends so that two walls meeting at a corner point close the corner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallSpec {
    #[serde(default)]
    pub name: Option<String>,
    pub from: [f64; 2],
    pub to: [f64; 2],
    #[serde(default = "d_thickness")]
    pub thickness: f64,
    #[serde(default = "d_wall_height")]
    pub height: f64,
    #[serde(default = "d_albedo_wall")]
    pub albedo: f32,
}

/// A wall with an opening: `opening_center` is measured along the wall from `from`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DoorwaySpec {
    #[serde(default)]
    pub name: Option<String>,
    pub from: [f64; 2],
    pub to: [f64; 2],
    #[serde(default = "d_thickness")]
    pub thickness: f64,
    #[serde(default = "d_wall_height")]
    pub height: f64,
    pub opening_center: f64,
    pub opening_width: f64,
    #[serde(default = "d_lintel")]
    pub lintel_height: f64,
    #[serde(default = "d_albedo_wall")]
    pub albedo: f32,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxSpec {
    #[serde(default)]
    pub name: Option<String>,
    pub center: [f64; 2],
    /// Length (along its yawed x), width, height.
    pub size: [f64; 3],
    #[serde(default)]
    pub yaw: f64,
    #[serde(default = "d_albedo_wood")]
    pub albedo: f32,
}

/// A four-legged table; `leg_inset` is how far the top overhangs each leg's outer face.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableSpec {
    #[serde(default)]
    pub name: Option<String>,
    pub center: [f64; 2],
    pub size: [f64; 2],
    #[serde(default = "d_top_height")]
    pub top_height: f64,
    #[serde(default = "d_top_thickness")]
    pub top_thickness: f64,
    #[serde(default = "d_leg_size")]
    pub leg_size: f64,
    #[serde(default = "d_leg_inset")]
    pub leg_inset: f64,
    #[serde(default)]
    pub yaw: f64,
    #[serde(default = "d_albedo_wood")]
    pub albedo: f32,
}

/// A chair: seat, four legs and a back along the seat's rear edge. `yaw` is the direction a
/// sitter faces; the back is behind the seat.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChairSpec {
    #[serde(default)]
    pub name: Option<String>,
    pub center: [f64; 2],
    #[serde(default)]
    pub yaw: f64,
    #[serde(default = "d_seat_size")]
    pub seat_size: [f64; 2],
    /// Height of the seat's top surface.
    #[serde(default = "d_seat_height")]
    pub seat_height: f64,
    #[serde(default = "d_seat_thickness")]
    pub seat_thickness: f64,
    #[serde(default = "d_chair_leg")]
    pub leg_size: f64,
    /// Height of the back's top edge above the floor.
    #[serde(default = "d_back_height")]
    pub back_height: f64,
    #[serde(default = "d_back_thickness")]
    pub back_thickness: f64,
    #[serde(default = "d_albedo_chair")]
    pub albedo: f32,
}

/// Which side of a solid's centre line a tag goes on (seen walking from the `from` end of a
/// wall toward its `to` end; for other solids along their local +x axis).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    #[default]
    Left,
    Right,
}

/// An AprilTag, either `on` a named solid (`along` its length from its start, centre at
/// `height`, on `side`) or at an explicit `position` with the yaw `facing` of its outward normal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TagSpec {
    #[serde(default)]
    pub family: TagFamily,
    pub id: u32,
    /// Side of the black square, metres.
    #[serde(default = "d_tag_size")]
    pub size: f64,
    #[serde(default)]
    pub on: Option<String>,
    #[serde(default)]
    pub along: Option<f64>,
    #[serde(default)]
    pub height: Option<f64>,
    #[serde(default)]
    pub side: Option<Side>,
    #[serde(default)]
    pub position: Option<[f64; 3]>,
    #[serde(default)]
    pub facing: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RouteSpec {
    /// `[x, y, heading]` of the rear-axle midpoint.
    pub start: [f64; 3],
    #[serde(default)]
    pub waypoints: Vec<[f64; 2]>,
    /// The simulated user's preferred walking speed, m/s.
    #[serde(default = "d_speed")]
    pub preferred_speed: f64,
}

/// The result of expanding a file: solids (with the file key each came from) and tags.
pub(crate) struct Expanded {
    pub solids: Vec<Solid>,
    /// For each solid: (shape key such as `table[2]`, shape index across all shapes).
    pub origin: Vec<(String, usize)>,
    pub tags: Vec<TagPlacement>,
    /// For each tag: the solid and face it sits on.
    pub tag_faces: Vec<(usize, Face)>,
    pub tag_problems: Vec<Problem>,
}

fn wall_rect(from: [f64; 2], to: [f64; 2], thickness: f64, extend: f64) -> Rect2 {
    let (dx, dy) = (to[0] - from[0], to[1] - from[1]);
    let len = dx.hypot(dy);
    Rect2::new(
        0.5 * (from[0] + to[0]),
        0.5 * (from[1] + to[1]),
        0.5 * len + extend,
        0.5 * thickness,
        dy.atan2(dx),
    )
}

/// A piece of wall between distances `a` and `b` along the centre line from `from`.
fn wall_piece(from: [f64; 2], to: [f64; 2], thickness: f64, a: f64, b: f64) -> Rect2 {
    let (dx, dy) = (to[0] - from[0], to[1] - from[1]);
    let len = dx.hypot(dy);
    let (ux, uy) = (dx / len, dy / len);
    let m = 0.5 * (a + b);
    Rect2::new(
        from[0] + ux * m,
        from[1] + uy * m,
        0.5 * (b - a),
        0.5 * thickness,
        dy.atan2(dx),
    )
}

fn finite2(v: [f64; 2]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl WorldFile {
    /// Solids of every shape that passed its own checks (shapes with bad numbers are skipped).
    pub(crate) fn expand(&self, shape_ok: &dyn Fn(&str) -> bool) -> Expanded {
        let mut solids = Vec::new();
        let mut origin = Vec::new();
        let mut shape = 0usize;
        let mut push = |solids: &mut Vec<Solid>, key: &str, shape: usize, s: Solid| {
            solids.push(s);
            origin.push((key.to_string(), shape));
        };
        for (i, w) in self.wall.iter().enumerate() {
            let key = format!("wall[{i}]");
            if shape_ok(&key) {
                let name = w.name.clone().unwrap_or_else(|| key.clone());
                let fp = wall_rect(w.from, w.to, w.thickness, 0.5 * w.thickness);
                let s = Solid {
                    name,
                    kind: SolidKind::Wall,
                    footprint: fp,
                    z_min: 0.0,
                    z_max: w.height,
                    albedo: w.albedo,
                };
                push(&mut solids, &key, shape, s);
            }
            shape += 1;
        }
        for (i, d) in self.doorway.iter().enumerate() {
            let key = format!("doorway[{i}]");
            if shape_ok(&key) {
                let name = d.name.clone().unwrap_or_else(|| key.clone());
                let len = (d.to[0] - d.from[0]).hypot(d.to[1] - d.from[1]);
                let (a, b) = (
                    d.opening_center - 0.5 * d.opening_width,
                    d.opening_center + 0.5 * d.opening_width,
                );
                let t = d.thickness;
                let mk = |suffix: &str, kind, fp, z0, z1| Solid {
                    name: format!("{name}/{suffix}"),
                    kind,
                    footprint: fp,
                    z_min: z0,
                    z_max: z1,
                    albedo: d.albedo,
                };
                if a > 0.0 {
                    let fp = wall_piece(d.from, d.to, t, -0.5 * t, a);
                    push(
                        &mut solids,
                        &key,
                        shape,
                        mk("start", SolidKind::Wall, fp, 0.0, d.height),
                    );
                }
                if b < len {
                    let fp = wall_piece(d.from, d.to, t, b, len + 0.5 * t);
                    push(
                        &mut solids,
                        &key,
                        shape,
                        mk("end", SolidKind::Wall, fp, 0.0, d.height),
                    );
                }
                if d.lintel_height < d.height {
                    let fp = wall_piece(d.from, d.to, t, a, b);
                    let s = mk(
                        "lintel",
                        SolidKind::DoorFrame,
                        fp,
                        d.lintel_height,
                        d.height,
                    );
                    push(&mut solids, &key, shape, s);
                }
            }
            shape += 1;
        }
        for (i, b) in self.boxes.iter().enumerate() {
            let key = format!("box[{i}]");
            if shape_ok(&key) {
                let s = Solid {
                    name: b.name.clone().unwrap_or_else(|| key.clone()),
                    kind: SolidKind::Box,
                    footprint: Rect2::new(
                        b.center[0],
                        b.center[1],
                        0.5 * b.size[0],
                        0.5 * b.size[1],
                        b.yaw,
                    ),
                    z_min: 0.0,
                    z_max: b.size[2],
                    albedo: b.albedo,
                };
                push(&mut solids, &key, shape, s);
            }
            shape += 1;
        }
        for (i, t) in self.table.iter().enumerate() {
            let key = format!("table[{i}]");
            if shape_ok(&key) {
                let name = t.name.clone().unwrap_or_else(|| key.clone());
                let top = Rect2::new(
                    t.center[0],
                    t.center[1],
                    0.5 * t.size[0],
                    0.5 * t.size[1],
                    t.yaw,
                );
                let under = t.top_height - t.top_thickness;
                push(
                    &mut solids,
                    &key,
                    shape,
                    Solid {
                        name: format!("{name}/top"),
                        kind: SolidKind::TableTop,
                        footprint: top,
                        z_min: under,
                        z_max: t.top_height,
                        albedo: t.albedo,
                    },
                );
                let lx = 0.5 * t.size[0] - t.leg_inset - 0.5 * t.leg_size;
                let ly = 0.5 * t.size[1] - t.leg_inset - 0.5 * t.leg_size;
                for (k, (sx, sy)) in [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]
                    .into_iter()
                    .enumerate()
                {
                    let c = top.to_parent(Vector2::new(sx * lx, sy * ly));
                    let fp = Rect2::new(c.x, c.y, 0.5 * t.leg_size, 0.5 * t.leg_size, t.yaw);
                    push(
                        &mut solids,
                        &key,
                        shape,
                        Solid {
                            name: format!("{name}/leg{}", k + 1),
                            kind: SolidKind::TableLeg,
                            footprint: fp,
                            z_min: 0.0,
                            z_max: under,
                            albedo: t.albedo,
                        },
                    );
                }
            }
            shape += 1;
        }
        for (i, c) in self.chair.iter().enumerate() {
            let key = format!("chair[{i}]");
            if shape_ok(&key) {
                let name = c.name.clone().unwrap_or_else(|| key.clone());
                let seat = Rect2::new(
                    c.center[0],
                    c.center[1],
                    0.5 * c.seat_size[0],
                    0.5 * c.seat_size[1],
                    c.yaw,
                );
                let under = c.seat_height - c.seat_thickness;
                let mk = |suffix: String, kind, fp, z0, z1| Solid {
                    name: format!("{name}/{suffix}"),
                    kind,
                    footprint: fp,
                    z_min: z0,
                    z_max: z1,
                    albedo: c.albedo,
                };
                push(
                    &mut solids,
                    &key,
                    shape,
                    mk(
                        "seat".into(),
                        SolidKind::ChairSeat,
                        seat,
                        under,
                        c.seat_height,
                    ),
                );
                let lx = 0.5 * c.seat_size[0] - 0.5 * c.leg_size;
                let ly = 0.5 * c.seat_size[1] - 0.5 * c.leg_size;
                for (k, (sx, sy)) in [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]
                    .into_iter()
                    .enumerate()
                {
                    let p = seat.to_parent(Vector2::new(sx * lx, sy * ly));
                    let fp = Rect2::new(p.x, p.y, 0.5 * c.leg_size, 0.5 * c.leg_size, c.yaw);
                    push(
                        &mut solids,
                        &key,
                        shape,
                        mk(format!("leg{}", k + 1), SolidKind::ChairLeg, fp, 0.0, under),
                    );
                }
                let p = seat.to_parent(Vector2::new(
                    -0.5 * c.seat_size[0] + 0.5 * c.back_thickness,
                    0.0,
                ));
                let fp = Rect2::new(
                    p.x,
                    p.y,
                    0.5 * c.back_thickness,
                    0.5 * c.seat_size[1],
                    c.yaw,
                );
                push(
                    &mut solids,
                    &key,
                    shape,
                    mk(
                        "back".into(),
                        SolidKind::ChairBack,
                        fp,
                        c.seat_height,
                        c.back_height,
                    ),
                );
            }
            shape += 1;
        }
        let _ = shape;

        let mut tags = Vec::new();
        let mut tag_faces = Vec::new();
        let mut tag_problems = Vec::new();
        for (i, t) in self.tag.iter().enumerate() {
            let key = format!("tag[{i}]");
            if !shape_ok(&key) {
                continue;
            }
            let problem = |k: &str, m: String| Problem {
                key: format!("{key}.{k}"),
                line: None,
                message: m,
            };
            let placed = match (&t.on, t.position) {
                (Some(on), None) => {
                    match solids.iter().position(|s| &s.name == on) {
                        None => Err(problem(
                            "on",
                            format!("no solid is named `{on}` (names: walls and boxes by their `name`, tables as `NAME/top`, doorways as `NAME/start` / `NAME/end`)"),
                        )),
                        Some(si) => {
                            let s = &solids[si];
                            let face = match t.side.unwrap_or_default() {
                                Side::Left => Face::PlusY,
                                Side::Right => Face::MinusY,
                            };
                            let (n, c, _, _) = s.face_frame(face);
                            let (ax, _) = s.footprint.axes();
                            let along = t.along.unwrap_or(0.0);
                            // Measured from the solid's start (its local -x end; for a wall the
                            // `from` point, which lies half a thickness inside that end).
                            let start = if origin[si].0.starts_with("wall[") {
                                s.footprint.half_length - s.footprint.half_width
                            } else {
                                s.footprint.half_length
                            };
                            let p = c + ax * (along - start);
                            let h = t.height.unwrap_or(0.4);
                            Ok(tag_pose(Vector3::new(p.x, p.y, h), n))
                        }
                    }
                }
                (None, Some(p)) => {
                    let yaw = t.facing.unwrap_or(0.0);
                    Ok(tag_pose(
                        Vector3::new(p[0], p[1], p[2]),
                        Vector2::new(yaw.cos(), yaw.sin()),
                    ))
                }
                _ => Err(problem(
                    "",
                    "give either `on` (with `along`, `height`, `side`) or `position` (with `facing`)"
                        .into(),
                )),
            };
            let pose = match placed {
                Ok(p) => p,
                Err(p) => {
                    tag_problems.push(p);
                    continue;
                }
            };
            let placement = TagPlacement {
                family: t.family,
                id: t.id,
                size_m: t.size,
                world_from_tag: pose,
            };
            match find_face(&solids, &placement) {
                Some(f) => {
                    tags.push(placement);
                    tag_faces.push(f);
                }
                None => tag_problems.push(problem(
                    if t.on.is_some() { "on" } else { "position" },
                    format!(
                        "the tag (centre {:.3}, {:.3}, {:.3}) is not on a surface: its centre must lie within {} mm of a solid's vertical face, facing out of it, and the tag with its quiet zone must fit inside that face",
                        pose.translation.x, pose.translation.y, pose.translation.z,
                        TAG_FACE_TOLERANCE_M * 1000.0
                    ),
                )),
            }
        }
        Expanded {
            solids,
            origin,
            tags,
            tag_faces,
            tag_problems,
        }
    }
}

/// The pose of a tag centred at `centre` on a face with outward normal `n` (floor plan):
/// tag x to the right and y down as seen from the front, z into the surface.
pub fn tag_pose(centre: Vector3<f64>, n: Vector2<f64>) -> crate::geometry::Pose3 {
    let n = n.normalize();
    let x = Vector3::new(-n.y, n.x, 0.0);
    let y = Vector3::new(0.0, 0.0, -1.0);
    let z = Vector3::new(-n.x, -n.y, 0.0);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    crate::geometry::Pose3::from_parts(
        Translation3::from(centre),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

/// Cells of the family's bitmap across the black square (`width_at_border`) and the quiet zone
/// in units of the square's side.
pub fn quiet_zone(family: TagFamily) -> f64 {
    let w = match family {
        TagFamily::Tag36h11 => 8.0,
        TagFamily::Tag25h9 => 7.0,
        TagFamily::Tag16h5 => 6.0,
    };
    1.0 / w
}

/// The solid face a tag sits flush on, if any.
pub(crate) fn find_face(solids: &[Solid], tag: &TagPlacement) -> Option<(usize, Face)> {
    let c = tag.world_from_tag.translation.vector;
    let into = tag.world_from_tag.rotation * Vector3::z();
    if into.z.abs() > 1e-6 {
        return None;
    }
    let n_tag = Vector2::new(-into.x, -into.y).normalize();
    let half = 0.5 * tag.size_m * (1.0 + 2.0 * quiet_zone(tag.family));
    let mut best: Option<(f64, usize, Face)> = None;
    for (i, s) in solids.iter().enumerate() {
        for face in Face::ALL {
            let (n, fc, along, half_len) = s.face_frame(face);
            if n.dot(&n_tag) < (1.0f64).to_radians().cos() {
                continue;
            }
            let d = Vector2::new(c.x, c.y) - fc;
            let off = d.dot(&n).abs();
            if off > TAG_FACE_TOLERANCE_M {
                continue;
            }
            let a = d.dot(&along);
            let fits = a.abs() + half <= half_len + 1e-9
                && c.z - half >= s.z_min - 1e-9
                && c.z + half <= s.z_max + 1e-9;
            if fits && best.is_none_or(|b| off < b.0) {
                best = Some((off, i, face));
            }
        }
    }
    best.map(|(_, i, f)| (i, f))
}

impl Validate for WorldFile {
    fn validate(&self, v: &mut Validator) {
        v.check(
            !self.name.trim().is_empty(),
            "name",
            "a non-empty name",
            "\"\"",
        );
        v.section("floor", |v| {
            v.within("albedo", self.floor.albedo as f64, 0.0, 1.0)
        });
        if let Some(c) = &self.ceiling {
            v.section("ceiling", |v| {
                v.within("height", c.height, 0.5, 20.0);
                v.within("albedo", c.albedo as f64, 0.0, 1.0);
            });
        }
        let point = |v: &mut Validator, name: &str, p: [f64; 2]| {
            v.check(finite2(p), name, "finite coordinates", format!("{p:?}"));
        };
        for (i, w) in self.wall.iter().enumerate() {
            v.section(&format!("wall[{i}]"), |v| {
                point(v, "from", w.from);
                point(v, "to", w.to);
                let len = (w.to[0] - w.from[0]).hypot(w.to[1] - w.from[1]);
                v.check(
                    len > 1e-3,
                    "to",
                    "a point at least 1 mm away from `from`",
                    format!("{:?}", w.to),
                );
                v.within("thickness", w.thickness, 0.005, 2.0);
                v.within("height", w.height, 0.01, 20.0);
                v.within("albedo", w.albedo as f64, 0.0, 1.0);
            });
        }
        for (i, d) in self.doorway.iter().enumerate() {
            v.section(&format!("doorway[{i}]"), |v| {
                point(v, "from", d.from);
                point(v, "to", d.to);
                let len = (d.to[0] - d.from[0]).hypot(d.to[1] - d.from[1]);
                v.check(
                    len > 1e-3,
                    "to",
                    "a point at least 1 mm away from `from`",
                    format!("{:?}", d.to),
                );
                v.within("thickness", d.thickness, 0.005, 2.0);
                v.within("height", d.height, 0.01, 20.0);
                v.within("opening_width", d.opening_width, 0.01, len.max(0.01));
                v.check(
                    d.opening_center.is_finite()
                        && d.opening_center - 0.5 * d.opening_width >= 0.0
                        && d.opening_center + 0.5 * d.opening_width <= len,
                    "opening_center",
                    &format!("an opening inside the wall (0 to {len:.3} m along it)"),
                    d.opening_center,
                );
                v.within("lintel_height", d.lintel_height, 0.3, 20.0);
                v.within("albedo", d.albedo as f64, 0.0, 1.0);
            });
        }
        for (i, b) in self.boxes.iter().enumerate() {
            v.section(&format!("box[{i}]"), |v| {
                point(v, "center", b.center);
                v.check(
                    b.size.iter().all(|s| s.is_finite() && *s > 0.0),
                    "size",
                    "three positive sizes [length, width, height]",
                    format!("{:?}", b.size),
                );
                v.check(b.yaw.is_finite(), "yaw", "a finite angle (radians)", b.yaw);
                v.within("albedo", b.albedo as f64, 0.0, 1.0);
            });
        }
        for (i, t) in self.table.iter().enumerate() {
            v.section(&format!("table[{i}]"), |v| {
                point(v, "center", t.center);
                v.check(
                    t.size.iter().all(|s| s.is_finite() && *s > 0.0),
                    "size",
                    "two positive sizes [length, width]",
                    format!("{:?}", t.size),
                );
                v.within("top_height", t.top_height, 0.05, 3.0);
                v.within(
                    "top_thickness",
                    t.top_thickness,
                    0.005,
                    (t.top_height - 0.01).max(0.005),
                );
                v.positive("leg_size", t.leg_size);
                v.non_negative("leg_inset", t.leg_inset);
                let room = t.size[0].min(t.size[1]);
                v.check(
                    2.0 * (t.leg_inset + t.leg_size) <= room,
                    "leg_inset",
                    &format!("legs that fit under the top (2 x (leg_inset + leg_size) <= {room})"),
                    t.leg_inset,
                );
                v.check(t.yaw.is_finite(), "yaw", "a finite angle (radians)", t.yaw);
                v.within("albedo", t.albedo as f64, 0.0, 1.0);
            });
        }
        for (i, c) in self.chair.iter().enumerate() {
            v.section(&format!("chair[{i}]"), |v| {
                point(v, "center", c.center);
                v.check(
                    c.seat_size.iter().all(|s| s.is_finite() && *s > 0.0),
                    "seat_size",
                    "two positive sizes",
                    format!("{:?}", c.seat_size),
                );
                v.within("seat_height", c.seat_height, 0.1, 1.5);
                v.within(
                    "seat_thickness",
                    c.seat_thickness,
                    0.005,
                    (c.seat_height - 0.05).max(0.005),
                );
                v.check(
                    c.leg_size > 0.0 && 2.0 * c.leg_size <= c.seat_size[0].min(c.seat_size[1]),
                    "leg_size",
                    "a positive size, at most half the seat",
                    c.leg_size,
                );
                v.ordered("seat_height", c.seat_height, "back_height", c.back_height);
                v.check(
                    c.back_thickness > 0.0 && c.back_thickness < c.seat_size[0],
                    "back_thickness",
                    "a positive thickness less than the seat length",
                    c.back_thickness,
                );
                v.check(c.yaw.is_finite(), "yaw", "a finite angle (radians)", c.yaw);
                v.within("albedo", c.albedo as f64, 0.0, 1.0);
            });
        }
        for (i, t) in self.tag.iter().enumerate() {
            v.section(&format!("tag[{i}]"), |v| {
                v.within("size", t.size, 0.01, 2.0);
                if let Some(h) = t.height {
                    v.within("height", h, 0.0, 20.0);
                }
                if let Some(a) = t.along {
                    v.check(a.is_finite(), "along", "a finite distance", a);
                }
                if let Some(p) = t.position {
                    v.check(
                        p.iter().all(|x| x.is_finite()),
                        "position",
                        "finite coordinates",
                        format!("{p:?}"),
                    );
                }
                if let Some(f) = t.facing {
                    v.check(f.is_finite(), "facing", "a finite angle (radians)", f);
                }
                if t.on.is_some() && t.facing.is_some() {
                    v.check(
                        false,
                        "facing",
                        "no `facing` with `on` (the face decides)",
                        "a value",
                    );
                }
                if t.position.is_some()
                    && (t.along.is_some() || t.side.is_some() || t.height.is_some())
                {
                    v.check(
                        false,
                        "position",
                        "no `along`, `height` or `side` with an explicit position",
                        "both",
                    );
                }
            });
        }
        v.section("route", |v| {
            v.check(
                self.route.start.iter().all(|x| x.is_finite()),
                "start",
                "finite [x, y, heading]",
                format!("{:?}", self.route.start),
            );
            for (k, p) in self.route.waypoints.iter().enumerate() {
                point(v, &format!("waypoints[{k}]"), *p);
            }
            v.within("preferred_speed", self.route.preferred_speed, 0.05, 3.0);
        });

        // Geometry that needs the expanded solids. Shapes with bad numbers were reported above
        // and are left out here.
        let bad: Vec<String> = v.problems.iter().map(|p| shape_key(&p.key)).collect();
        let ex = self.expand(&|k| !bad.iter().any(|b| b == k));
        v.problems.extend(ex.tag_problems.iter().cloned());
        for i in 0..ex.solids.len() {
            for j in 0..i {
                let (a, b) = (&ex.solids[i], &ex.solids[j]);
                if ex.origin[i].1 == ex.origin[j].1
                    || (a.kind.is_structural() && b.kind.is_structural())
                {
                    continue;
                }
                let dz = a.z_max.min(b.z_max) - a.z_min.max(b.z_min);
                if dz <= TOUCH_TOLERANCE_M {
                    continue;
                }
                if let Some((depth, _)) = a.footprint.penetration(&b.footprint) {
                    if depth > TOUCH_TOLERANCE_M {
                        v.problems.push(Problem {
                            key: ex.origin[i].0.clone(),
                            line: None,
                            message: format!(
                                "`{}` overlaps `{}` ({}) by {:.3} m",
                                a.name, b.name, ex.origin[j].0, depth
                            ),
                        });
                    }
                }
            }
        }
        for i in 0..ex.tags.len() {
            for j in 0..i {
                let (a, b) = (&ex.tags[i], &ex.tags[j]);
                if a.family == b.family && a.id == b.id {
                    let key = self
                        .tag
                        .iter()
                        .enumerate()
                        .filter(|(_, t)| t.family == a.family && t.id == a.id)
                        .nth(1)
                        .map(|(k, _)| format!("tag[{k}].id"))
                        .unwrap_or_else(|| "tag".into());
                    v.problems.push(Problem {
                        key,
                        line: None,
                        message: format!("{} id {} is used twice", a.family, a.id),
                    });
                }
            }
        }
        let mut check_point = |key: String, x: f64, y: f64| {
            if let Some(s) = ex
                .solids
                .iter()
                .find(|s| s.footprint.contains(Vector2::new(x, y), 0.0))
            {
                v.problems.push(Problem {
                    key,
                    line: None,
                    message: format!("({x}, {y}) lies inside `{}`", s.name),
                });
            }
        };
        let [sx, sy, _] = self.route.start;
        check_point("route.start".into(), sx, sy);
        for (k, p) in self.route.waypoints.iter().enumerate() {
            check_point(format!("route.waypoints[{k}]"), p[0], p[1]);
        }
    }
}

/// `wall[3].thickness` -> `wall[3]`.
fn shape_key(key: &str) -> String {
    match key.find(']') {
        Some(e) => key[..=e].to_string(),
        None => key.to_string(),
    }
}

/// Finds the line of a key such as `table[2].size` (the third `[[table]]`) or `route.start`.
pub(crate) fn line_of_world_key(text: &str, key: &str) -> Option<usize> {
    if let Some(open) = key.find('[') {
        let table = &key[..open];
        if !table.contains('.') {
            if let Some(close) = key[open..].find(']') {
                let idx: usize = key[open + 1..open + close].parse().ok()?;
                let rest = key[open + close + 1..].trim_start_matches('.');
                let rest = rest.split('[').next().unwrap_or("");
                let header = format!("[[{table}]]");
                let mut count = 0;
                let mut start = None;
                for (i, l) in text.lines().enumerate() {
                    let l = l.trim();
                    if start.is_some() && l.starts_with('[') {
                        break;
                    }
                    if l == header {
                        if count == idx {
                            start = Some(i);
                        }
                        count += 1;
                        continue;
                    }
                    if start.is_some() && !rest.is_empty() {
                        if let Some((k, _)) = l.split_once('=') {
                            if k.trim().trim_matches('"') == rest {
                                return Some(i + 1);
                            }
                        }
                    }
                }
                return start.map(|s| s + 1);
            }
        }
    }
    let plain: String = {
        let mut s = String::new();
        let mut depth = 0;
        for ch in key.chars() {
            match ch {
                '[' => depth += 1,
                ']' => depth -= 1,
                _ if depth == 0 => s.push(ch),
                _ => {}
            }
        }
        s
    };
    line_of_key(text, &plain)
}

/// Parses and validates a world file's text; every problem names the file, line and key.
pub fn parse_world_file(file: &Path, text: &str) -> Result<WorldFile, ConfigError> {
    crate::config::parse_toml_with(file, text, line_of_world_key)
}

/// The route as given in the file.
pub(crate) fn route_of(spec: &RouteSpec) -> Route {
    Route {
        start: crate::geometry::Pose2::new(spec.start[0], spec.start[1], spec.start[2]),
        waypoints: spec
            .waypoints
            .iter()
            .map(|p| Vector2::new(p[0], p[1]))
            .collect(),
        preferred_speed: spec.preferred_speed,
    }
}

/// The ceiling as given in the file.
pub(crate) fn ceiling_of(spec: &Option<CeilingSpec>) -> Option<Ceiling> {
    spec.as_ref().map(|c| Ceiling {
        height: c.height,
        albedo: c.albedo,
    })
}
