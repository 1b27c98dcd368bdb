//! Ray casting: a uniform 2-D grid over the floor plan, walked cell by cell (Amanatides & Woo
//! DDA), each prism tested analytically in its own frame (slab test), plus floor and ceiling.

use super::geom::{Face, Rect2, Solid};
use super::{Bounds, World};
use crate::sim::scene::{Scene, SceneHit, TagHit};
use nalgebra::{Point3, Vector2, Vector3};

/// Hits closer than this to the ray origin are ignored (the origin's own surface).
const EPS: f64 = 1e-9;

/// A solid reduced to what the inner loop needs.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Prism {
    cx: f64,
    cy: f64,
    c: f64,
    s: f64,
    hl: f64,
    hw: f64,
    z0: f64,
    z1: f64,
    /// World-frame box `[x0, y0, z0]..[x1, y1, z1]` when the footprint is axis-aligned
    /// (yaw a multiple of 90 degrees), which allows the faster test with a shared inverse.
    aligned: bool,
    /// Quarter turns (0-3) of the solid's own frame when aligned.
    quarter: u8,
    lo: [f64; 3],
    hi: [f64; 3],
    /// The solid's albedo, kept here so that a hit never touches the (large) `Solid`.
    albedo: f32,
}

impl Prism {
    fn of(s: &Solid) -> Prism {
        let f = &s.footprint;
        let quarter = f.yaw / std::f64::consts::FRAC_PI_2;
        let k = quarter.round();
        let aligned = (quarter - k).abs() < 1e-12;
        let (sn, cs, hl, hw) = if aligned {
            // Keep the local frame axis-aligned with world x: swap extents on odd quarter turns.
            if (k as i64).rem_euclid(2) == 1 {
                (0.0, 1.0, f.half_width, f.half_length)
            } else {
                (0.0, 1.0, f.half_length, f.half_width)
            }
        } else {
            let (sn, cs) = f.yaw.sin_cos();
            (sn, cs, f.half_length, f.half_width)
        };
        Prism {
            cx: f.cx,
            cy: f.cy,
            c: cs,
            s: sn,
            hl,
            hw,
            z0: s.z_min,
            z1: s.z_max,
            aligned,
            quarter: if aligned {
                (k as i64).rem_euclid(4) as u8
            } else {
                0
            },
            lo: [f.cx - hl, f.cy - hw, s.z_min],
            hi: [f.cx + hl, f.cy + hw, s.z_max],
            albedo: s.albedo,
        }
    }
}

/// A ray with its per-axis inverse direction, shared by all axis-aligned tests.
#[derive(Debug, Clone, Copy)]
struct Ray {
    o: [f64; 3],
    d: [f64; 3],
    inv: [f64; 3],
}

impl Ray {
    fn new(o: [f64; 3], d: [f64; 3]) -> Ray {
        Ray {
            o,
            d,
            inv: [1.0 / d[0], 1.0 / d[1], 1.0 / d[2]],
        }
    }
}

/// [`slab`] for an axis-aligned prism, with the ray's precomputed inverse direction.
#[inline(always)]
fn slab_aligned(p: &Prism, r: &Ray, t_max: f64) -> Option<(f64, u8, bool)> {
    let (mut tn, mut tf) = (f64::NEG_INFINITY, f64::INFINITY);
    let (mut cn, mut cf) = (0u8, 0u8);
    for a in 0..3 {
        if r.d[a] == 0.0 {
            if r.o[a] < p.lo[a] || r.o[a] > p.hi[a] {
                return None;
            }
            continue;
        }
        let inv = r.inv[a];
        let t1 = (p.lo[a] - r.o[a]) * inv;
        let t2 = (p.hi[a] - r.o[a]) * inv;
        let code = 2 * a as u8 + u8::from(inv > 0.0);
        let (ta, tb) = if inv > 0.0 { (t1, t2) } else { (t2, t1) };
        if ta > tn {
            tn = ta;
            cn = code;
        }
        if tb < tf {
            tf = tb;
            cf = code;
        }
    }
    if tn > tf || tf <= EPS || tn > t_max {
        return None;
    }
    if tn > EPS {
        Some((tn, cn, true))
    } else if tf <= t_max {
        Some((tf, cf, false))
    } else {
        None
    }
}

#[inline(always)]
fn test(p: &Prism, r: &Ray, t_max: f64) -> Option<(f64, u8, bool)> {
    if p.aligned {
        slab_aligned(p, r, t_max)
    } else {
        slab(p, &r.o, &r.d, t_max)
    }
}

/// Face codes: the local normal facing the ray origin, 0 +x, 1 -x, 2 +y, 3 -y, 4 +z, 5 -z.
/// Returns `(t, code, entering)`; `entering` is false when the origin is inside the prism.
#[inline(always)]
fn slab(p: &Prism, o: &[f64; 3], d: &[f64; 3], t_max: f64) -> Option<(f64, u8, bool)> {
    let (rx, ry) = (o[0] - p.cx, o[1] - p.cy);
    let lo = [p.c * rx + p.s * ry, -p.s * rx + p.c * ry, o[2]];
    let ld = [p.c * d[0] + p.s * d[1], -p.s * d[0] + p.c * d[1], d[2]];
    let lb = [-p.hl, -p.hw, p.z0];
    let hb = [p.hl, p.hw, p.z1];
    let (mut tn, mut tf) = (f64::NEG_INFINITY, f64::INFINITY);
    let (mut cn, mut cf) = (0u8, 0u8);
    for a in 0..3 {
        if ld[a] == 0.0 {
            if lo[a] < lb[a] || lo[a] > hb[a] {
                return None;
            }
            continue;
        }
        let inv = 1.0 / ld[a];
        let t1 = (lb[a] - lo[a]) * inv;
        let t2 = (hb[a] - lo[a]) * inv;
        // The normal facing the origin is minus the direction's sign on this axis.
        let code = 2 * a as u8 + u8::from(inv > 0.0);
        let (ta, tb) = if inv > 0.0 { (t1, t2) } else { (t2, t1) };
        if ta > tn {
            tn = ta;
            cn = code;
        }
        if tb < tf {
            tf = tb;
            cf = code;
        }
        if tn > tf || tf <= EPS || tn > t_max {
            return None;
        }
    }
    if tn > EPS {
        Some((tn, cn, true))
    } else if tf <= t_max {
        Some((tf, cf, false))
    } else {
        None
    }
}

/// Rays of a batch count as lying in one vertical plane when the sine of the angle between their
/// horizontal part and the batch's reference direction is below this. Image columns of a level
/// camera deviate by rounding only (about 1e-16); the lateral error this allows is 4e-11 m at
/// 40 m, far below the 1e-9 m the coherent path promises.
const COPLANAR_SIN: f64 = 1e-12;
/// Rays whose horizontal part is shorter than this (nearly vertical) are cast one by one: their
/// horizontal distance `s = t |d_xy|` would amplify rounding in `t = s / |d_xy|`.
const MIN_HORIZONTAL: f64 = 1e-3;

/// One prism crossed by a batch's vertical plane: the horizontal distances along the plane's
/// direction where its line enters and leaves the footprint, with the face codes of [`slab`]
/// (which a 3-D ray in the plane shares, its horizontal part being parallel to the line).
#[derive(Debug, Clone, Copy)]
struct Span {
    s_in: f64,
    s_out: f64,
    z0: f64,
    z1: f64,
    solid: u32,
    code_in: u8,
    code_out: u8,
}

/// The 2-D (plan view) part of [`slab`] for the line `o + s h`: `(s_in, code_in, s_out,
/// code_out)` when the line crosses the footprint at some `s > 0`, axes tested in the same order
/// and with the same tie rules as the 3-D test so that the face codes agree with it.
#[inline(always)]
fn span_2d(p: &Prism, o: [f64; 2], h: [f64; 2], inv_h: [f64; 2]) -> Option<(f64, u8, f64, u8)> {
    let (lo, ld, inv, lb, hb) = if p.aligned {
        (o, h, inv_h, [p.lo[0], p.lo[1]], [p.hi[0], p.hi[1]])
    } else {
        let (rx, ry) = (o[0] - p.cx, o[1] - p.cy);
        let lo = [p.c * rx + p.s * ry, -p.s * rx + p.c * ry];
        let ld = [p.c * h[0] + p.s * h[1], -p.s * h[0] + p.c * h[1]];
        (
            lo,
            ld,
            [1.0 / ld[0], 1.0 / ld[1]],
            [-p.hl, -p.hw],
            [p.hl, p.hw],
        )
    };
    let (mut sn, mut sf) = (f64::NEG_INFINITY, f64::INFINITY);
    let (mut cn, mut cf) = (0u8, 0u8);
    for a in 0..2 {
        if ld[a] == 0.0 {
            if lo[a] < lb[a] || lo[a] > hb[a] {
                return None;
            }
            continue;
        }
        let t1 = (lb[a] - lo[a]) * inv[a];
        let t2 = (hb[a] - lo[a]) * inv[a];
        let code = 2 * a as u8 + u8::from(inv[a] > 0.0);
        let (ta, tb) = if inv[a] > 0.0 { (t1, t2) } else { (t2, t1) };
        if ta > sn {
            sn = ta;
            cn = code;
        }
        if tb < sf {
            sf = tb;
            cf = code;
        }
    }
    (sn <= sf && sf > 0.0).then_some((sn, cn, sf, cf))
}

/// The ray-prism test of one solid (for tests and brute force): distance, unit normal facing the
/// origin (world frame) and whether the ray enters from outside.
pub fn ray_solid(
    solid: &Solid,
    origin: &Point3<f64>,
    direction: &Vector3<f64>,
    max_distance: f64,
) -> Option<(f64, Vector3<f64>, bool)> {
    let p = Prism::of(solid);
    let o = [origin.x, origin.y, origin.z];
    let d = [direction.x, direction.y, direction.z];
    slab(&p, &o, &d, max_distance).map(|(t, code, enter)| (t, normal_of(&p, code), enter))
}

fn normal_of(p: &Prism, code: u8) -> Vector3<f64> {
    let sign = if code.is_multiple_of(2) { 1.0 } else { -1.0 };
    match code / 2 {
        0 => Vector3::new(p.c * sign, p.s * sign, 0.0),
        1 => Vector3::new(-p.s * sign, p.c * sign, 0.0),
        _ => Vector3::new(0.0, 0.0, sign),
    }
}

/// The solid's own face for a face code (codes of aligned prisms are in world axes).
fn face_of(p: &Prism, code: u8) -> Option<Face> {
    let code = if p.aligned && code < 4 {
        // World direction as quarter turns (+x 0, +y 1, -x 2, -y 3), then into the solid's frame.
        let world = [0u8, 2, 1, 3][code as usize];
        [0u8, 2, 1, 3][((world + 4 - p.quarter) % 4) as usize]
    } else {
        code
    };
    match code {
        0 => Some(Face::PlusX),
        1 => Some(Face::MinusX),
        2 => Some(Face::PlusY),
        3 => Some(Face::MinusY),
        _ => None,
    }
}

/// A tag reduced to what a hit test needs.
#[derive(Debug, Clone, Copy)]
struct TagFast {
    tag: u32,
    face: Face,
    centre: Vector3<f64>,
    right: Vector3<f64>,
    inv_size: f64,
    q: f64,
}

/// The uniform grid over the floor plan.
#[derive(Debug, Clone)]
pub(crate) struct Grid {
    x0: f64,
    y0: f64,
    cell: f64,
    inv_cell: f64,
    nx: usize,
    ny: usize,
    /// `cells[k]..cells[k + 1]` index `items` for cell `k = iy * nx + ix`.
    cells: Vec<u32>,
    items: Vec<u32>,
    pub(crate) prisms: Vec<Prism>,
    /// Solids too long for the grid (walls spanning many cells), tested against every ray,
    /// with their bounding boxes `(x0, y0, x1, y1)`.
    big: Vec<u32>,
    big_aabb: Vec<(f64, f64, f64, f64)>,
    /// Height range of the solids in the grid: the walk covers only the part of a ray inside it.
    small_z: (f64, f64),
    /// `solid_tags[i]..solid_tags[i + 1]` index `tags` for solid `i`.
    solid_tags: Vec<u32>,
    tags: Vec<TagFast>,
    /// Per solid, the height band `(z_lo, z_hi)` its tags (with quiet zones) cover, empty for
    /// a solid without tags: most hits on a tagged wall are above or below its tags, and this
    /// one comparison spares them the search.
    tag_band: Vec<(f64, f64)>,
}

/// Target cell size, metres; grown for huge worlds to cap the cell count.
const CELL_M: f64 = 1.0;
const MAX_CELLS: f64 = 4.0e6;
/// Solids longer than this many cells go to the brute-force list, at most `MAX_BIG` of them.
const BIG_CELLS: f64 = 4.0;
const MAX_BIG: usize = 32;

impl Grid {
    pub(crate) fn build(solids: &[Solid], b: &Bounds) -> Grid {
        let (w, h) = (b.max.x - b.min.x, b.max.y - b.min.y);
        let mut cell = CELL_M;
        while (w / cell + 3.0) * (h / cell + 3.0) > MAX_CELLS {
            cell *= 2.0;
        }
        let nx = (w / cell).ceil() as usize + 2;
        let ny = (h / cell).ceil() as usize + 2;
        let x0 = b.min.x - cell;
        let y0 = b.min.y - cell;
        let mut lists: Vec<Vec<u32>> = vec![Vec::new(); nx * ny];
        let extent = |s: &Solid| {
            let (a, b, c, d) = s.footprint.aabb();
            (c - a).max(d - b)
        };
        let mut big: Vec<u32> = (0..solids.len() as u32)
            .filter(|&i| extent(&solids[i as usize]) > BIG_CELLS * cell)
            .collect();
        big.sort_by(|&a, &b| extent(&solids[b as usize]).total_cmp(&extent(&solids[a as usize])));
        big.truncate(MAX_BIG);
        big.sort_unstable();
        let mut small_z = (f64::INFINITY, f64::NEG_INFINITY);
        for (i, s) in solids.iter().enumerate() {
            if big.binary_search(&(i as u32)).is_ok() {
                continue;
            }
            small_z = (small_z.0.min(s.z_min), small_z.1.max(s.z_max));
            let (ax0, ay0, ax1, ay1) = s.footprint.aabb();
            let ix0 = (((ax0 - x0) / cell).floor() as isize).clamp(0, nx as isize - 1) as usize;
            let ix1 = (((ax1 - x0) / cell).floor() as isize).clamp(0, nx as isize - 1) as usize;
            let iy0 = (((ay0 - y0) / cell).floor() as isize).clamp(0, ny as isize - 1) as usize;
            let iy1 = (((ay1 - y0) / cell).floor() as isize).clamp(0, ny as isize - 1) as usize;
            for iy in iy0..=iy1 {
                for ix in ix0..=ix1 {
                    let r = Rect2::new(
                        x0 + (ix as f64 + 0.5) * cell,
                        y0 + (iy as f64 + 0.5) * cell,
                        0.5 * cell + 1e-6,
                        0.5 * cell + 1e-6,
                        0.0,
                    );
                    if s.footprint.yaw == 0.0 || r.penetration(&s.footprint).is_some() {
                        lists[iy * nx + ix].push(i as u32);
                    }
                }
            }
        }
        let mut cells = Vec::with_capacity(nx * ny + 1);
        let mut items = Vec::new();
        cells.push(0);
        for l in &lists {
            items.extend_from_slice(l);
            cells.push(items.len() as u32);
        }
        Grid {
            x0,
            y0,
            cell,
            inv_cell: 1.0 / cell,
            nx,
            ny,
            cells,
            items,
            prisms: solids.iter().map(Prism::of).collect(),
            big_aabb: big
                .iter()
                .map(|&i| solids[i as usize].footprint.aabb())
                .collect(),
            big,
            small_z,
            solid_tags: vec![0; solids.len() + 1],
            tags: Vec::new(),
            tag_band: vec![(f64::INFINITY, f64::NEG_INFINITY); solids.len()],
        }
    }

    /// Fills in the tag lookup (needs the placements, which the grid does not own).
    pub(crate) fn attach_tags(
        &mut self,
        world_tags: &[super::TagPlacement],
        faces: &[(usize, Face)],
    ) {
        let n = self.prisms.len();
        let mut order: Vec<usize> = (0..faces.len()).collect();
        order.sort_by_key(|&t| faces[t].0);
        self.tags.clear();
        self.solid_tags = vec![0; n + 1];
        self.tag_band = vec![(f64::INFINITY, f64::NEG_INFINITY); n];
        for &t in &order {
            let tag = &world_tags[t];
            let pose = &tag.world_from_tag;
            // v in [-q, 1 + q] with v = -(z - centre z) / size + 1/2, widened by a margin far
            // beyond rounding (the exact test follows in `tag_at`).
            let half = (0.5 + super::file::quiet_zone(tag.family)) * tag.size_m + 1e-6;
            let band = &mut self.tag_band[faces[t].0];
            let cz = pose.translation.vector.z;
            *band = (band.0.min(cz - half), band.1.max(cz + half));
            self.tags.push(TagFast {
                tag: t as u32,
                face: faces[t].1,
                centre: pose.translation.vector,
                right: pose.rotation * Vector3::x(),
                inv_size: 1.0 / tag.size_m,
                q: super::file::quiet_zone(tag.family),
            });
            self.solid_tags[faces[t].0 + 1] += 1;
        }
        for i in 0..n {
            self.solid_tags[i + 1] += self.solid_tags[i];
        }
    }

    fn cell_items(&self, k: usize) -> &[u32] {
        &self.items[self.cells[k] as usize..self.cells[k + 1] as usize]
    }

    /// Visits the non-empty cells a 2-D ray `o + t d` crosses for `t` in `[t_min, t_max]`, in
    /// order; `visit` returns the distance of the nearest hit so far (infinite if none), and
    /// the walk stops once the ray has left every cell that could hold a nearer one.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn walk(
        &self,
        ox: f64,
        oy: f64,
        dx: f64,
        dy: f64,
        t_min: f64,
        t_max: f64,
        mut visit: impl FnMut(&[u32]) -> f64,
    ) {
        let gx1 = self.x0 + self.nx as f64 * self.cell;
        let gy1 = self.y0 + self.ny as f64 * self.cell;
        let (mut t0, mut t1) = (t_min.max(0.0), t_max);
        for (o, d, lo, hi) in [(ox, dx, self.x0, gx1), (oy, dy, self.y0, gy1)] {
            if d == 0.0 {
                if o < lo || o >= hi {
                    return;
                }
            } else {
                let inv = 1.0 / d;
                let (a, b) = ((lo - o) * inv, (hi - o) * inv);
                let (a, b) = if a < b { (a, b) } else { (b, a) };
                t0 = t0.max(a);
                t1 = t1.min(b);
            }
        }
        if t0 > t1 {
            return;
        }
        let px = ox + dx * t0;
        let py = oy + dy * t0;
        let mut ix =
            (((px - self.x0) * self.inv_cell).floor() as isize).clamp(0, self.nx as isize - 1);
        let mut iy =
            (((py - self.y0) * self.inv_cell).floor() as isize).clamp(0, self.ny as isize - 1);
        let (sx, mut tnx, tdx) = if dx > 0.0 {
            (
                1,
                (self.x0 + (ix + 1) as f64 * self.cell - ox) / dx,
                self.cell / dx,
            )
        } else if dx < 0.0 {
            (
                -1,
                (self.x0 + ix as f64 * self.cell - ox) / dx,
                -self.cell / dx,
            )
        } else {
            (0, f64::INFINITY, f64::INFINITY)
        };
        let (sy, mut tny, tdy) = if dy > 0.0 {
            (
                1,
                (self.y0 + (iy + 1) as f64 * self.cell - oy) / dy,
                self.cell / dy,
            )
        } else if dy < 0.0 {
            (
                -1,
                (self.y0 + iy as f64 * self.cell - oy) / dy,
                -self.cell / dy,
            )
        } else {
            (0, f64::INFINITY, f64::INFINITY)
        };
        let (nx, ny) = (self.nx as isize, self.ny as isize);
        loop {
            let exit = tnx.min(tny);
            let k = iy as usize * self.nx + ix as usize;
            let (a, b) = (self.cells[k] as usize, self.cells[k + 1] as usize);
            if a != b {
                t1 = t1.min(visit(&self.items[a..b]));
            }
            if exit >= t1 {
                return;
            }
            // Branch-free step: which boundary comes first is unpredictable from ray to ray.
            let cx = tnx < tny;
            ix += if cx { sx } else { 0 };
            iy += if cx { 0 } else { sy };
            tnx += if cx { tdx } else { 0.0 };
            tny += if cx { 0.0 } else { tdy };
            if ix < 0 || ix >= nx || iy < 0 || iy >= ny {
                return;
            }
        }
    }

    /// Solid indices whose cells overlap the axis-aligned box (each once, ascending).
    pub(crate) fn candidates(&self, x0: f64, y0: f64, x1: f64, y1: f64, out: &mut Vec<u32>) {
        out.clear();
        let cx = |x: f64| {
            (((x - self.x0) * self.inv_cell).floor() as isize).clamp(0, self.nx as isize - 1)
                as usize
        };
        let cy = |y: f64| {
            (((y - self.y0) * self.inv_cell).floor() as isize).clamp(0, self.ny as isize - 1)
                as usize
        };
        for iy in cy(y0)..=cy(y1) {
            for ix in cx(x0)..=cx(x1) {
                out.extend_from_slice(self.cell_items(iy * self.nx + ix));
            }
        }
        for (&i, b) in self.big.iter().zip(&self.big_aabb) {
            if b.0 <= x1 && b.2 >= x0 && b.1 <= y1 && b.3 >= y0 {
                out.push(i);
            }
        }
        out.sort_unstable();
        out.dedup();
    }

    /// First prism hit along a 3-D ray within `t_max`: `(t, solid, face code, entering)`.
    #[inline]
    fn cast(&self, r: &Ray, t_max: f64) -> Option<(f64, u32, u8, bool)> {
        let mut best: Option<(f64, u32, u8, bool)> = None;
        let mut t_best = t_max;
        for &i in &self.big {
            if let Some((t, code, enter)) = test(&self.prisms[i as usize], r, t_best) {
                if t < t_best || best.is_none() {
                    t_best = t;
                    best = Some((t, i, code, enter));
                }
            }
        }
        // Only the stretch of the ray inside the grid's height range can meet a grid solid.
        let (zlo, zhi) = self.small_z;
        let (mut ta, mut tb) = (0.0f64, t_best);
        if r.d[2] == 0.0 {
            if r.o[2] < zlo || r.o[2] > zhi {
                return best;
            }
        } else {
            let t1 = (zlo - r.o[2]) * r.inv[2];
            let t2 = (zhi - r.o[2]) * r.inv[2];
            ta = ta.max(t1.min(t2));
            tb = tb.min(t1.max(t2));
        }
        if ta > tb || ta.is_nan() || tb.is_nan() {
            return best;
        }
        self.walk(r.o[0], r.o[1], r.d[0], r.d[1], ta, tb, |items| {
            for &i in items {
                if let Some((t, code, enter)) = test(&self.prisms[i as usize], r, t_best) {
                    if t < t_best || best.is_none() {
                        t_best = t;
                        best = Some((t, i, code, enter));
                    }
                }
            }
            if best.is_some() {
                t_best
            } else {
                f64::INFINITY
            }
        });
        best
    }

    /// Every prism the horizontal line `o + s h` (unit `h`) crosses for `0 < s <= s_max`, as
    /// spans sorted by entry distance, each solid once. `blocks(span)` tells whether a span
    /// stops every ray of the batch by its entry; the walk ends at the nearest such entry.
    fn column_spans(
        &self,
        o: [f64; 2],
        h: [f64; 2],
        s_max: f64,
        blocks: impl Fn(&Span) -> bool,
        out: &mut Vec<Span>,
    ) {
        out.clear();
        let inv_h = [1.0 / h[0], 1.0 / h[1]];
        let mut s_block = f64::INFINITY;
        let add = |i: u32, s_block: &mut f64, out: &mut Vec<Span>| {
            let p = &self.prisms[i as usize];
            if let Some((s_in, code_in, s_out, code_out)) = span_2d(p, o, h, inv_h) {
                let span = Span {
                    s_in,
                    s_out,
                    z0: p.z0,
                    z1: p.z1,
                    solid: i,
                    code_in,
                    code_out,
                };
                if s_in > EPS && s_in < *s_block && blocks(&span) {
                    *s_block = s_in;
                }
                out.push(span);
            }
        };
        for &i in &self.big {
            add(i, &mut s_block, out);
        }
        self.walk(o[0], o[1], h[0], h[1], 0.0, s_max, |items| {
            for &i in items {
                add(i, &mut s_block, out);
            }
            s_block
        });
        // A solid in several cells is found once per cell, with bit-identical spans.
        out.sort_unstable_by(|a, b| a.s_in.total_cmp(&b.s_in).then(a.solid.cmp(&b.solid)));
        out.dedup_by_key(|sp| sp.solid);
    }

    fn tag_at(&self, solid: u32, face: Face, p: &Vector3<f64>) -> Option<(u32, f64, f64)> {
        let (a, b) = (
            self.solid_tags[solid as usize] as usize,
            self.solid_tags[solid as usize + 1] as usize,
        );
        for t in &self.tags[a..b] {
            if t.face != face {
                continue;
            }
            // Height first: it rejects most tags of a face with one subtraction.
            let dz = p.z - t.centre.z;
            let v = -dz * t.inv_size + 0.5;
            if !(v >= -t.q && v <= 1.0 + t.q) {
                continue;
            }
            let d = p - t.centre;
            let u = d.dot(&t.right) * t.inv_size + 0.5;
            if u >= -t.q && u <= 1.0 + t.q {
                return Some((t.tag, u, v));
            }
        }
        None
    }
}

impl World {
    /// Brute force over every solid (for tests and as a reference): same result as
    /// [`Scene::raycast`] up to ties.
    pub fn raycast_brute_force(
        &self,
        origin: &Point3<f64>,
        direction: &Vector3<f64>,
        max_distance: f64,
    ) -> Option<SceneHit> {
        let o = [origin.x, origin.y, origin.z];
        let d = [direction.x, direction.y, direction.z];
        let (mut t_max, mut plane) = self.planes(&o, &d, max_distance);
        let mut best = None;
        for (i, p) in self.grid.prisms.iter().enumerate() {
            if let Some((t, code, enter)) = slab(p, &o, &d, t_max) {
                if t < t_max || best.is_none() {
                    t_max = t;
                    best = Some((t, i as u32, code, enter));
                    plane = None;
                }
            }
        }
        self.finish_hit(origin, direction, best, plane, t_max, true)
    }

    /// The nearer of floor and ceiling within range: `(range, Some(normal z, albedo))`.
    #[inline]
    fn planes(&self, o: &[f64; 3], d: &[f64; 3], max: f64) -> (f64, Option<(f64, f32)>) {
        let mut t_max = max;
        let mut plane = None;
        if d[2] != 0.0 {
            let t = -o[2] / d[2];
            if t > EPS && t <= t_max {
                t_max = t;
                plane = Some((o[2].signum(), self.floor_albedo));
            }
            if let Some(c) = self.ceiling {
                let t = (c.height - o[2]) / d[2];
                if t > EPS && t <= t_max {
                    t_max = t;
                    plane = Some(((o[2] - c.height).signum(), c.albedo));
                }
            }
        }
        (t_max, plane)
    }

    /// [`World::planes`] with the ray's `1 / d_z` at hand (one multiplication per plane instead
    /// of a division; the distances agree to an ulp).
    #[inline(always)]
    fn planes_inv(&self, oz: f64, dz: f64, inv_dz: f64, max: f64) -> (f64, Option<(f64, f32)>) {
        let mut t_max = max;
        let mut plane = None;
        if dz != 0.0 {
            let t = -oz * inv_dz;
            if t > EPS && t <= t_max {
                t_max = t;
                plane = Some((oz.signum(), self.floor_albedo));
            }
            if let Some(c) = self.ceiling {
                let t = (c.height - oz) * inv_dz;
                if t > EPS && t <= t_max {
                    t_max = t;
                    plane = Some(((oz - c.height).signum(), c.albedo));
                }
            }
        }
        (t_max, plane)
    }

    #[inline]
    fn finish_hit(
        &self,
        origin: &Point3<f64>,
        direction: &Vector3<f64>,
        solid: Option<(f64, u32, u8, bool)>,
        plane: Option<(f64, f32)>,
        t_plane: f64,
        tags: bool,
    ) -> Option<SceneHit> {
        if let Some((t, i, code, enter)) = solid {
            let p = &self.grid.prisms[i as usize];
            let mut tag = None;
            let (z_lo, z_hi) = self.grid.tag_band[i as usize];
            let z = origin.z + direction.z * t;
            if tags && enter && z >= z_lo && z <= z_hi {
                if let Some(face) = face_of(p, code) {
                    let hit = origin.coords + direction * t;
                    if let Some((k, u, v)) = self.grid.tag_at(i, face, &hit) {
                        let pl = &self.tags[k as usize];
                        tag = Some(TagHit {
                            family: pl.family,
                            id: pl.id,
                            u,
                            v,
                        });
                    }
                }
            }
            return Some(SceneHit {
                distance: t,
                normal: normal_of(p, code),
                albedo: p.albedo,
                tag,
            });
        }
        plane.map(|(nz, albedo)| SceneHit {
            distance: t_plane,
            normal: Vector3::new(0.0, 0.0, nz),
            albedo,
            tag: None,
        })
    }

    /// Distance along a horizontal line from `origin_xy` in direction `direction_xy` (need not
    /// be unit length) to the first solid whose height range overlaps `height_range`
    /// (`(z_lo, z_hi)`), within `max_distance`. `Some(0.0)` when the origin is inside one.
    pub fn first_obstacle_along(
        &self,
        origin_xy: Vector2<f64>,
        direction_xy: Vector2<f64>,
        height_range: (f64, f64),
        max_distance: f64,
    ) -> Option<f64> {
        let n = direction_xy.norm();
        if !(n > 0.0 && n.is_finite()) || max_distance.is_nan() {
            return None;
        }
        let dir = direction_xy / n;
        let (lo, hi) = height_range;
        let r = Ray::new([origin_xy.x, origin_xy.y, 0.0], [dir.x, dir.y, 0.0]);
        let mut best: Option<f64> = None;
        let mut t_best = max_distance;
        let consider = |i: u32, t_best: &mut f64, best: &mut Option<f64>| {
            let p = &self.grid.prisms[i as usize];
            if !(p.z0 < hi && p.z1 > lo) {
                return;
            }
            // The prism with the ray's own height: only the plan view matters.
            let flat = Prism {
                z0: -1.0,
                z1: 1.0,
                lo: [p.lo[0], p.lo[1], -1.0],
                hi: [p.hi[0], p.hi[1], 1.0],
                ..*p
            };
            if let Some((t, _, enter)) = test(&flat, &r, f64::INFINITY) {
                let t = if enter { t } else { 0.0 };
                if t <= *t_best && (t < *t_best || best.is_none()) {
                    *t_best = t;
                    *best = Some(t);
                }
            }
        };
        for &i in &self.grid.big {
            consider(i, &mut t_best, &mut best);
        }
        let limit = t_best;
        self.grid
            .walk(r.o[0], r.o[1], r.d[0], r.d[1], 0.0, limit, |items| {
                for &i in items {
                    consider(i, &mut t_best, &mut best);
                }
                if best.is_some() {
                    t_best
                } else {
                    f64::INFINITY
                }
            });
        best
    }
}

impl World {
    /// The coherent path of [`Scene::raycast_batch`]: rays whose horizontal parts all point along
    /// one unit direction `h` share the plan-view traversal (which prisms the vertical plane
    /// crosses and where), and each ray then only compares its slope with the spans' height
    /// ranges. Rays not in the plane (or nearly vertical) are cast one by one. Returns how many
    /// rays took the shared path (so that tests can tell the paths apart).
    pub(crate) fn raycast_coherent(
        &self,
        origin: &Point3<f64>,
        directions: &[Vector3<f64>],
        max_distance: f64,
        out: &mut [Option<SceneHit>],
    ) -> usize {
        self.raycast_coherent_with(origin, directions, max_distance, out, true)
    }

    /// [`Self::raycast_coherent`], looking up the tag under each hit only with `tags`.
    fn raycast_coherent_with(
        &self,
        origin: &Point3<f64>,
        directions: &[Vector3<f64>],
        max_distance: f64,
        out: &mut [Option<SceneHit>],
        tags: bool,
    ) -> usize {
        // Horizontal length of each ray (no overflow to fear in a unit vector: plain sqrt, not
        // the much slower hypot); 0 marks a ray cast on its own.
        let mut horizontal: Vec<f64> = directions
            .iter()
            .map(|d| (d.x * d.x + d.y * d.y).sqrt())
            .collect();
        let (i_ref, a_ref) =
            horizontal
                .iter()
                .copied()
                .enumerate()
                .fold(
                    (0, f64::NEG_INFINITY),
                    |b, (i, a)| if a > b.1 { (i, a) } else { b },
                );
        if !(a_ref >= MIN_HORIZONTAL && a_ref.is_finite()) || directions.len() < 2 {
            for (d, o) in directions.iter().zip(out.iter_mut()) {
                *o = self.raycast(origin, d, max_distance);
            }
            return 0;
        }
        let reference = directions[i_ref];
        let h = [reference.x / a_ref, reference.y / a_ref];
        let o3 = [origin.x, origin.y, origin.z];
        // Pass 1: cast the stray rays; find how steeply up the others go and how far
        // (horizontally) any of them can reach, comparing slopes `d_z / a` as fractions (no
        // division per ray).
        let (mut a_max, mut coherent) = (0.0f64, 0);
        let mut steepest_up = (f64::NEG_INFINITY, 1.0);
        let (mut flattest_up, mut flattest_down) = (None::<(f64, f64)>, None::<(f64, f64)>);
        let mut level = false;
        let steeper = |x: (f64, f64), y: (f64, f64)| x.0 * y.1 > y.0 * x.1;
        for ((d, o), a) in directions.iter().zip(out.iter_mut()).zip(&mut horizontal) {
            let in_plane = *a >= MIN_HORIZONTAL
                && (d.x * h[1] - d.y * h[0]).abs() <= COPLANAR_SIN * *a
                && d.x * h[0] + d.y * h[1] > 0.0
                && d.z.is_finite();
            if in_plane {
                coherent += 1;
                *o = None;
                a_max = a_max.max(*a);
                let m = (d.z, *a);
                if steeper(m, steepest_up) {
                    steepest_up = m;
                }
                if d.z > 0.0 {
                    if flattest_up.is_none_or(|f| steeper(f, m)) {
                        flattest_up = Some(m);
                    }
                } else if d.z < 0.0 {
                    if flattest_down.is_none_or(|f| steeper(m, f)) {
                        flattest_down = Some(m);
                    }
                } else {
                    level = true;
                }
            } else {
                *a = 0.0;
                *o = self.raycast(origin, d, max_distance);
            }
        }
        if coherent == 0 {
            return 0;
        }
        let m_max = steepest_up.0 / steepest_up.1;
        // A span from the floor up to everything the rays can reach at its entry stops them
        // all there: below it they met the floor, above it the ceiling.
        let oz = origin.z;
        let ceiling = self.ceiling.map(|c| c.height);
        let inside_room = oz > 1e-6 && ceiling.is_none_or(|c| oz < c - 1e-6);
        // How far the flattest rays get before floor or ceiling (an upper bound, with a margin
        // for rounding: the walk may only go too far, never stop short).
        let reach = if level || !inside_room {
            f64::INFINITY
        } else {
            let down = flattest_down.map_or(0.0, |(dz, a)| oz * a / -dz);
            let up = match (flattest_up, ceiling) {
                (None, _) => 0.0,
                (Some((dz, a)), Some(c)) => (c - oz) * a / dz,
                (Some(_), None) => f64::INFINITY,
            };
            down.max(up) * (1.0 + 1e-9) + 1e-9
        };
        let s_max = (max_distance * a_max).min(reach);
        let blocks = |sp: &Span| {
            let top = oz + m_max * sp.s_in;
            let top = ceiling.map_or(top, |c| top.min(c));
            inside_room && sp.z0 <= 0.0 && sp.z1 >= top
        };
        let mut spans = Vec::with_capacity(32);
        self.grid
            .column_spans([o3[0], o3[1]], h, s_max, blocks, &mut spans);
        // Pass 2: each ray in the plane against the spans, nearest entry first.
        for ((d, o), &a) in directions.iter().zip(out.iter_mut()).zip(&horizontal) {
            if a == 0.0 {
                continue;
            }
            let inv_a = 1.0 / a;
            let inv_dz = 1.0 / d.z;
            let (mut t_best, plane) = self.planes_inv(oz, d.z, inv_dz, max_distance);
            let z_code = 4 + u8::from(inv_dz > 0.0);
            let mut best: Option<(f64, u32, u8, bool)> = None;
            for sp in &spans {
                let ts_in = sp.s_in * inv_a;
                if ts_in > t_best {
                    break;
                }
                let ts_out = sp.s_out * inv_a;
                let (tz_in, tz_out) = if d.z == 0.0 {
                    if oz < sp.z0 || oz > sp.z1 {
                        continue;
                    }
                    (f64::NEG_INFINITY, f64::INFINITY)
                } else {
                    let t1 = (sp.z0 - oz) * inv_dz;
                    let t2 = (sp.z1 - oz) * inv_dz;
                    if inv_dz > 0.0 {
                        (t1, t2)
                    } else {
                        (t2, t1)
                    }
                };
                // Same tie rules as `slab`: the z axis comes last and wins only strictly.
                let (tn, cn) = if tz_in > ts_in {
                    (tz_in, z_code)
                } else {
                    (ts_in, sp.code_in)
                };
                let (tf, cf) = if tz_out < ts_out {
                    (tz_out, z_code)
                } else {
                    (ts_out, sp.code_out)
                };
                if tn > tf || tf <= EPS || tn > t_best {
                    continue;
                }
                let hit = if tn > EPS {
                    (tn, cn, true)
                } else if tf <= t_best {
                    (tf, cf, false)
                } else {
                    continue;
                };
                if hit.0 < t_best || best.is_none() {
                    t_best = hit.0;
                    best = Some((hit.0, sp.solid, hit.1, hit.2));
                }
            }
            *o = self.finish_hit(origin, d, best, plane, t_best, tags);
        }
        coherent
    }
}

impl Scene for World {
    fn raycast(
        &self,
        origin: &Point3<f64>,
        direction: &Vector3<f64>,
        max_distance: f64,
    ) -> Option<SceneHit> {
        let r = Ray::new(
            [origin.x, origin.y, origin.z],
            [direction.x, direction.y, direction.z],
        );
        let (t_max, plane) = self.planes(&r.o, &r.d, max_distance);
        let solid = self.grid.cast(&r, t_max);
        self.finish_hit(origin, direction, solid, plane, t_max, true)
    }

    fn raycast_batch(
        &self,
        origin: &Point3<f64>,
        directions: &[Vector3<f64>],
        max_distance: f64,
        out: &mut [Option<SceneHit>],
    ) {
        assert_eq!(directions.len(), out.len(), "one output per direction");
        self.raycast_coherent(origin, directions, max_distance, out);
    }

    fn raycast_batch_geometry(
        &self,
        origin: &Point3<f64>,
        directions: &[Vector3<f64>],
        max_distance: f64,
        out: &mut [Option<SceneHit>],
    ) {
        assert_eq!(directions.len(), out.len(), "one output per direction");
        self.raycast_coherent_with(origin, directions, max_distance, out, false);
    }
}
