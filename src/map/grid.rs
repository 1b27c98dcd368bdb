//! The grid itself: counts, visibility by bearing, recentring, PNG export.

use crate::config::MapConfig;
use crate::geometry::Pose2;
use nalgebra::Vector2;
use std::f64::consts::PI;
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum GridError {
    #[error("map setting `{key}`: {message}")]
    Setting { key: &'static str, message: String },
    #[error("{file}: cannot write the map picture: {message}")]
    Write { file: String, message: String },
}

/// What the camera could see in one frame, in the walker frame: a wedge of bearings around the
/// camera's axis between two ranges (the thesis's code: 0.8-4.15 m, -0.51..0.50 rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewRegion {
    /// The camera's position and heading on the floor, walker frame.
    pub camera: Pose2,
    pub half_fov_rad: f64,
    pub min_range_m: f64,
    pub max_range_m: f64,
}

/// What is known of one cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CellState {
    Unknown,
    Free,
    Occupied,
}

/// Width of a bearing bin of the visibility test.
const BEARING_BIN_RAD: f64 = 0.25 * PI / 180.0;

/// Bin edges no farther than this from the camera's axis are looked up by tangent (`y / x`)
/// instead of `atan2`, and the cells visited are only those of the wedge; wider views (up to the
/// whole circle) take the general path over the view's bounding square.
const TANGENT_LIMIT_RAD: f64 = 1.3;

/// Lookup slots per bearing bin width of tangent (a bin is at least that wide in tangent, so
/// each slot meets at most two bins).
const SLOTS_PER_BIN: f64 = 2.0;

/// One tangent slot: the bin at its start, that bin's lower and upper edge and the next bin's
/// upper edge (as tangents). A tangent in `[lo, next_hi)` is in `bin` or `bin + 1`.
#[derive(Debug, Clone, Copy)]
struct Slot {
    lo: f64,
    hi: f64,
    next_hi: f64,
    bin: usize,
}

/// The bearing bins for one half field of view, kept while the view stays the same: bin `b`
/// holds the bearings in `[lower + b * BEARING_BIN_RAD, lower + (b + 1) * BEARING_BIN_RAD)`,
/// `lower = -half_fov`.
#[derive(Debug, Clone)]
struct BearingBins {
    /// The half field of view these bins are for (NaN before the first frame).
    half_fov: f64,
    count: usize,
    /// Tangents of the `count + 1` bin edges, increasing; empty when an edge lies beyond
    /// [`TANGENT_LIMIT_RAD`].
    edge_tan: Vec<f64>,
    /// The slot of tangent `t` is `floor((t - edge_tan[0]) * SLOTS_PER_BIN / BEARING_BIN_RAD)`.
    slots: Vec<Slot>,
}

impl BearingBins {
    fn empty() -> Self {
        BearingBins {
            half_fov: f64::NAN,
            count: 0,
            edge_tan: Vec::new(),
            slots: Vec::new(),
        }
    }

    /// `half_fov` finite, at most pi.
    fn set(&mut self, half_fov: f64) {
        if self.half_fov.to_bits() == half_fov.to_bits() {
            return;
        }
        self.half_fov = half_fov;
        self.count = ((2.0 * half_fov / BEARING_BIN_RAD).ceil() as usize).max(1);
        self.edge_tan.clear();
        self.slots.clear();
        if self.lower() < -TANGENT_LIMIT_RAD || self.upper() > TANGENT_LIMIT_RAD {
            return;
        }
        for b in 0..=self.count {
            let t = self.edge(b).tan();
            self.edge_tan.push(t);
        }
        let (t0, t1) = (self.edge_tan[0], self.edge_tan[self.count]);
        let step = BEARING_BIN_RAD / SLOTS_PER_BIN;
        let slots = ((t1 - t0) / step).floor() as usize + 1;
        let mut bin = 0;
        for k in 0..slots {
            let t = t0 + k as f64 * step;
            while bin + 1 < self.count && self.edge_tan[bin + 1] <= t {
                bin += 1;
            }
            let edge = |b: usize| self.edge_tan.get(b).copied().unwrap_or(f64::INFINITY);
            self.slots.push(Slot {
                lo: edge(bin),
                hi: edge(bin + 1),
                next_hi: edge(bin + 2),
                bin,
            });
        }
    }

    fn edge(&self, b: usize) -> f64 {
        -self.half_fov + b as f64 * BEARING_BIN_RAD
    }
    fn lower(&self) -> f64 {
        self.edge(0)
    }
    fn upper(&self) -> f64 {
        self.edge(self.count)
    }
    fn by_tangent(&self) -> bool {
        !self.edge_tan.is_empty()
    }

    fn of_bearing(&self, bearing: f64) -> Option<usize> {
        let b = ((bearing + self.half_fov) / BEARING_BIN_RAD).floor();
        (b >= 0.0 && (b as usize) < self.count).then_some(b as usize)
    }

    /// The lookup for one frame.
    fn lookup(&self) -> BinLookup<'_> {
        let tangent = self.by_tangent();
        BinLookup {
            bins: self,
            tangent,
            t0: if tangent { self.edge_tan[0] } else { 0.0 },
            t1: if tangent {
                self.edge_tan[self.count]
            } else {
                0.0
            },
            last_slot: self.slots.len().saturating_sub(1),
        }
    }
}

/// [`BearingBins`] with what a lookup needs at hand.
struct BinLookup<'a> {
    bins: &'a BearingBins,
    tangent: bool,
    /// The tangents of the first and last bin edges.
    t0: f64,
    t1: f64,
    last_slot: usize,
}

impl BinLookup<'_> {
    /// The bin of the direction `(x, y)` (camera frame), if it has one; `t` is `y / x`.
    #[inline(always)]
    fn of(&self, x: f64, y: f64, t: f64) -> Option<usize> {
        if !(self.tangent && x > 0.0) {
            // Wide views, and (with tangents) directions at or behind the camera's normal: the
            // latter are outside every bin unless at the camera itself, which atan2 puts at 0.
            return self.bins.of_bearing(y.atan2(x));
        }
        if !(t >= self.t0 && t < self.t1) {
            return None;
        }
        // The slot, to about one: any slot gives the right bin, since its edges are checked
        // below, so rather than a (saturating, so costly) cast, the integer nearest to
        // `(t - t0) * scale - 0.5` (below 0 it wraps to a huge index, clamped to the last slot).
        let v = (t - self.t0) * (SLOTS_PER_BIN / BEARING_BIN_RAD) - 0.5;
        let k = small_to_u64(v) as usize;
        let slot = &self.bins.slots[k.min(self.last_slot)];
        if t < slot.lo || t >= slot.next_hi {
            // Not the slot of `t` (rounding): search the edges.
            return Some(self.bins.edge_tan.partition_point(|&e| e <= t) - 1);
        }
        Some(slot.bin + usize::from(t >= slot.hi))
    }
}

/// 2^52: adding it to a non-negative float below 2^51 rounds that to an integer, which the sum's
/// low bits then hold.
const TWO_52: f64 = 4_503_599_627_370_496.0;

/// No cell (the points' cell indices).
const NO_CELL: u64 = u64::MAX;

/// `v.floor()` for `0 <= v < 2^51`, branch-free and without the (here) libm call.
#[inline(always)]
fn small_floor(v: f64) -> f64 {
    let nearest = (v + TWO_52) - TWO_52;
    if nearest > v {
        nearest - 1.0
    } else {
        nearest
    }
}

/// `v` rounded to the nearest integer, as a `u64`, for `0 <= v < 2^51` (exact for an integer `v`;
/// a slightly negative `v` gives 0 or wraps to a huge value).
#[inline(always)]
fn small_to_u64(v: f64) -> u64 {
    (v + TWO_52).to_bits().wrapping_sub(TWO_52.to_bits())
}

/// The index (row-major, `side` cells a row) of cell (floor(fx), floor(fy)), if it is inside the
/// window.
#[inline(always)]
fn cell_index(side: usize, fx: f64, fy: f64) -> Option<usize> {
    // floor(v) >= 0 exactly when v >= 0, and then it is v truncated, which the cast does
    // (saturating; NaN fails the test). To i64, as that cast is much cheaper than to usize.
    let (ix, iy) = (fx as i64, fy as i64);
    let n = side as i64;
    (fx >= 0.0 && fy >= 0.0 && ix < n && iy < n).then(|| iy as usize * side + ix as usize)
}

/// Hit and view counts of square cells in a window that follows the walker.
#[derive(Debug, Clone)]
pub struct OccupancyGrid {
    cell_m: f64,
    side: usize,
    /// World coordinates of the centre of cell (0, 0).
    origin: Vector2<f64>,
    hits: Vec<u16>,
    views: Vec<u16>,
    occupied_ratio: f64,
    reset_every: u32,
    inserts: u64,
    /// Scratch, kept between frames so an insert allocates nothing once warm: the bearing bins,
    /// the squared range of the nearest return per bin, then the squared range up to which the
    /// bin's cells are viewed; the cells hit in this frame, each once, and a bit per cell marking
    /// them (all clear between frames).
    bins: BearingBins,
    nearest_sq: Vec<f64>,
    hit_cells: Vec<usize>,
    hit_mark: Vec<u64>,
}

impl OccupancyGrid {
    /// A grid of `config.window_m` square around `centre` (world frame).
    pub fn new(config: &MapConfig, centre: Vector2<f64>) -> Result<Self, GridError> {
        let bad = |key, message: String| Err(GridError::Setting { key, message });
        if !(config.cell_m.is_finite() && config.cell_m > 0.0) {
            return bad(
                "cell_m",
                format!("expected a positive size, found {}", config.cell_m),
            );
        }
        if !(config.window_m.is_finite() && config.window_m >= 4.0 * config.cell_m) {
            return bad(
                "window_m",
                format!("expected at least 4 cells, found {}", config.window_m),
            );
        }
        // An odd number of cells so the walker's cell is the middle one (the thesis: 201 x 201).
        let side = ((config.window_m / config.cell_m).round() as usize) | 1;
        let mut g = OccupancyGrid {
            cell_m: config.cell_m,
            side,
            origin: Vector2::zeros(),
            hits: vec![0; side * side],
            views: vec![0; side * side],
            occupied_ratio: config.occupied_ratio,
            reset_every: config.reset_every_steps,
            inserts: 0,
            bins: BearingBins::empty(),
            nearest_sq: Vec::new(),
            hit_cells: Vec::new(),
            hit_mark: vec![0; (side * side).div_ceil(64)],
        };
        g.origin = g.snap(centre) - Vector2::repeat((side / 2) as f64 * g.cell_m);
        Ok(g)
    }

    pub fn cell_m(&self) -> f64 {
        self.cell_m
    }
    pub fn side(&self) -> usize {
        self.side
    }
    /// Bytes held by the counts.
    pub fn memory_bytes(&self) -> usize {
        (self.hits.len() + self.views.len()) * std::mem::size_of::<u16>()
    }
    /// World coordinates of the window's centre cell.
    pub fn centre(&self) -> Vector2<f64> {
        self.origin + Vector2::repeat((self.side / 2) as f64 * self.cell_m)
    }

    fn snap(&self, p: Vector2<f64>) -> Vector2<f64> {
        Vector2::new(
            (p.x / self.cell_m).round() * self.cell_m,
            (p.y / self.cell_m).round() * self.cell_m,
        )
    }

    /// The cell holding world point `p`, if it is inside the window.
    #[inline]
    pub fn cell_of(&self, p: Vector2<f64>) -> Option<(usize, usize)> {
        let f = (p - self.origin) / self.cell_m;
        cell_index(self.side, f.x + 0.5, f.y + 0.5).map(|i| (i % self.side, i / self.side))
    }

    /// World coordinates of a cell's centre.
    pub fn cell_centre(&self, ix: usize, iy: usize) -> Vector2<f64> {
        self.origin + Vector2::new(ix as f64, iy as f64) * self.cell_m
    }

    /// (hits, views) of a cell.
    pub fn counts(&self, ix: usize, iy: usize) -> (u16, u16) {
        let i = iy * self.side + ix;
        (self.hits[i], self.views[i])
    }

    pub fn state(&self, ix: usize, iy: usize) -> CellState {
        let (h, v) = self.counts(ix, iy);
        if v == 0 {
            CellState::Unknown
        } else if self.occupied_counts(h, v) {
            CellState::Occupied
        } else {
            CellState::Free
        }
    }

    /// `state(ix, iy) == CellState::Occupied`, for tight loops.
    #[inline]
    pub fn is_occupied(&self, ix: usize, iy: usize) -> bool {
        let (h, v) = self.counts(ix, iy);
        v > 0 && self.occupied_counts(h, v)
    }

    /// The occupancy rule on a viewed cell's counts (`v > 0`).
    #[inline]
    fn occupied_counts(&self, h: u16, v: u16) -> bool {
        h as f64 / v as f64 > self.occupied_ratio
    }

    /// The state at world point `p` (`Unknown` outside the window).
    pub fn state_at(&self, p: Vector2<f64>) -> CellState {
        self.cell_of(p)
            .map_or(CellState::Unknown, |(x, y)| self.state(x, y))
    }

    /// Forgets everything (the thesis cleared the map every 100 steps).
    pub fn clear(&mut self) {
        self.hits.fill(0);
        self.views.fill(0);
    }

    /// Moves the window so that it is centred (to the nearest cell) on `centre`, keeping the
    /// counts of every cell that stays inside.
    pub fn recentre(&mut self, centre: Vector2<f64>) {
        let new_origin = self.snap(centre) - Vector2::repeat((self.side / 2) as f64 * self.cell_m);
        let shift = (new_origin - self.origin) / self.cell_m;
        let (dx, dy) = (shift.x.round() as i64, shift.y.round() as i64);
        if dx == 0 && dy == 0 {
            return;
        }
        let n = self.side as i64;
        let (mut hits, mut views) = (vec![0u16; self.hits.len()], vec![0u16; self.views.len()]);
        for y in 0..n {
            let sy = y + dy;
            if sy < 0 || sy >= n {
                continue;
            }
            for x in 0..n {
                let sx = x + dx;
                if sx < 0 || sx >= n {
                    continue;
                }
                let (to, from) = ((y * n + x) as usize, (sy * n + sx) as usize);
                hits[to] = self.hits[from];
                views[to] = self.views[from];
            }
        }
        self.hits = hits;
        self.views = views;
        self.origin = new_origin;
    }

    /// Adds one frame: `points` are obstacle points in the walker frame, the walker at `pose`
    /// (world), `view` what the camera could see. Every viewed cell gets a view; the cells the
    /// points fall in get a hit. Recentres when the walker has moved a quarter window away.
    ///
    /// A cell is viewed when its centre lies within the view's ranges, in a bearing bin of the
    /// field of view, and not farther than that bin's nearest return plus half a cell; a hit cell
    /// has at least as many views as hits. Each cell gets at most one view and one hit a frame.
    /// Points that are not finite are skipped; a pose that is not finite skips the frame; a view
    /// that cannot be evaluated (a NaN range, a camera pose that is not finite, a half field of
    /// view that is NaN or -inf) gives no views, but the hits still count. A half field of view
    /// above pi (+inf included) is the whole circle.
    pub fn insert(&mut self, pose: &Pose2, points: &[Vector2<f64>], view: &ViewRegion) {
        if !pose.is_finite() {
            return;
        }
        if self.reset_every > 0
            && self.inserts > 0
            && self.inserts.is_multiple_of(self.reset_every as u64)
        {
            self.clear();
        }
        self.inserts += 1;
        if (pose.translation() - self.centre()).norm() > 0.25 * self.side as f64 * self.cell_m {
            self.recentre(pose.translation());
        }
        let camera = *pose * view.camera;
        // A view that cannot be evaluated gives no views (the frame's hits still count).
        // Wider than the whole circle is the whole circle.
        let half_fov = view.half_fov_rad;
        let half_fov = if half_fov > PI { PI } else { half_fov };
        let view_ok = camera.is_finite()
            && half_fov.is_finite()
            && !view.min_range_m.is_nan()
            && !view.max_range_m.is_nan();
        if view_ok {
            self.bins.set(half_fov);
        }
        self.nearest_sq.clear();
        self.nearest_sq.resize(self.bins.count, f64::INFINITY);
        // The camera frame: a cell centre or point `w` (world) is at `rot * (w - c)`.
        let (s, c) = camera.heading.sin_cos();
        let (cx, cy) = (camera.x, camera.y);
        let to_camera = |wx: f64, wy: f64| {
            let (dx, dy) = (wx - cx, wy - cy);
            (c * dx + s * dy, -s * dx + c * dy)
        };

        // Points: the nearest return per bearing (what lies behind it is hidden), and the cells
        // they hit, each once.
        let (ps, pc) = pose.heading.sin_cos();
        let mut hit_cells = std::mem::take(&mut self.hit_cells);
        let mut hit_mark = std::mem::take(&mut self.hit_mark);
        hit_cells.clear();
        let (ox, oy, cell, side) = (self.origin.x, self.origin.y, self.cell_m, self.side);
        let (bins, nearest_sq) = (self.bins.lookup(), &mut self.nearest_sq[..]);
        // In chunks: first the arithmetic, divisions included, over the whole chunk (branch-free,
        // so it vectorizes), then the lookups point by point.
        const CHUNK: usize = 256;
        let mut cam = [[0.0; 3]; CHUNK];
        let mut cells = [0u64; CHUNK];
        let side_f = side as f64;
        for chunk in points.chunks(CHUNK) {
            for ((p, cam), cell_i) in chunk.iter().zip(&mut cam).zip(&mut cells) {
                // World, as `pose.transform_point`, then the camera frame.
                let (wx, wy) = (pose.x + pc * p.x - ps * p.y, pose.y + ps * p.x + pc * p.y);
                let (x, y) = to_camera(wx, wy);
                *cam = [x, y, y / x];
                // As `cell_of`, without its (saturating, so costly) casts; a window of fewer than
                // 2^51 cells keeps the index exact.
                let (fx, fy) = ((wx - ox) / cell + 0.5, (wy - oy) / cell + 0.5);
                let inside = (fx >= 0.0) & (fy >= 0.0) & (fx < side_f) & (fy < side_f);
                let i = small_floor(fy) * side_f + small_floor(fx);
                *cell_i = if inside { small_to_u64(i) } else { NO_CELL };
            }
            for ((p, &[x, y, t]), &i) in chunk.iter().zip(&cam).zip(&cells) {
                if !(p.x.is_finite() && p.y.is_finite()) {
                    continue;
                }
                if view_ok {
                    if let Some(b) = bins.of(x, y, t) {
                        // A select, not a branch: along a wall the nearest return changes too
                        // irregularly to predict.
                        let (r2, n) = (x * x + y * y, nearest_sq[b]);
                        nearest_sq[b] = if r2 < n { r2 } else { n };
                    }
                }
                if i != NO_CELL {
                    let i = i as usize;
                    let (word, bit) = (i / 64, 1u64 << (i % 64));
                    if hit_mark[word] & bit == 0 {
                        hit_mark[word] |= bit;
                        hit_cells.push(i);
                    }
                }
            }
        }

        // Views: every cell of the view wedge within [min, max] range and not farther than its
        // bearing's nearest return (the return's own cell included: half a cell of slack).
        if view_ok {
            let half_cell = 0.5 * self.cell_m;
            let max_r = view.max_range_m;
            // Per bin, the farthest a viewed cell may be, squared (negative: none).
            let mut limit_sq = std::mem::take(&mut self.nearest_sq);
            for l in limit_sq.iter_mut() {
                let reach = max_r.min(l.sqrt() + half_cell);
                *l = if reach >= 0.0 { reach * reach } else { -1.0 };
            }
            let min_sq = if view.min_range_m > 0.0 {
                view.min_range_m * view.min_range_m
            } else {
                0.0
            };
            let max_sq = if max_r >= 0.0 { max_r * max_r } else { -1.0 };
            let reach = if max_r >= 0.0 { max_r } else { 0.0 };
            let (x, y, pad) = (cx - self.origin.x, cy - self.origin.y, reach + self.cell_m);
            let rows = self.index_span(y - pad, y + pad);
            let columns = self.index_span(x - pad, x + pad);
            // The wedge's sides as half-planes `a * u + b(v) >= 0` around the camera, `(u, v)` the
            // offset of a cell centre from it, widened by one cell so rounding loses no cell.
            let sides = self.bins.by_tangent().then(|| {
                let (ls, lc) = (camera.heading + self.bins.lower()).sin_cos();
                let (us, uc) = (camera.heading + self.bins.upper()).sin_cos();
                [(-ls, lc), (us, -uc)]
            });
            let (cell, bins) = (self.cell_m, self.bins.lookup());
            if let (Some((y0, y1)), Some((x0, x1))) = (rows, columns) {
                for iy in y0..=y1 {
                    let wy = self.origin.y + iy as f64 * cell;
                    let span = match sides {
                        None => Some((x0, x1)),
                        Some(sides) => self.wedge_row(wy - cy, cx, reach + cell, sides),
                    };
                    let Some((ix0, ix1)) = span else {
                        continue;
                    };
                    let row = iy * self.side;
                    for ix in ix0..=ix1 {
                        let (x, y) = to_camera(self.origin.x + ix as f64 * cell, wy);
                        let r2 = x * x + y * y;
                        if r2 < min_sq || r2 > max_sq {
                            continue;
                        }
                        let Some(b) = bins.of(x, y, y / x) else {
                            continue;
                        };
                        if r2 <= limit_sq[b] {
                            let i = row + ix;
                            self.views[i] = self.views[i].saturating_add(1);
                        }
                    }
                }
            }
            self.nearest_sq = limit_sq;
        }

        // Hits: once per cell per frame, however many points fall in it.
        for &i in &hit_cells {
            self.hits[i] = self.hits[i].saturating_add(1);
            // A cell hit from outside the wedge's ranges still counts as viewed.
            if self.views[i] < self.hits[i] {
                self.views[i] = self.hits[i];
            }
            hit_mark[i / 64] = 0;
        }
        self.hit_cells = hit_cells;
        self.hit_mark = hit_mark;
    }

    /// The indices (clamped to the window) of the cells whose centres lie in `[lo, hi]`, offsets
    /// along one axis from cell 0's centre; `None` when there are none.
    fn index_span(&self, lo: f64, hi: f64) -> Option<(usize, usize)> {
        let (lo, hi) = ((lo / self.cell_m).ceil(), (hi / self.cell_m).floor());
        let last = (self.side - 1) as f64;
        (lo <= hi && hi >= 0.0 && lo <= last).then(|| (lo.max(0.0) as usize, hi.min(last) as usize))
    }

    /// The cells of the row at offset `v` from the camera (at world x `cx`) that may lie in the
    /// wedge: within `reach` of the camera and on the inner side of both `sides` (`a * u + b * v
    /// >= 0`, unit normals), with a cell of slack; `None` when there are none.
    fn wedge_row(
        &self,
        v: f64,
        cx: f64,
        reach: f64,
        sides: [(f64, f64); 2],
    ) -> Option<(usize, usize)> {
        let h2 = reach * reach - v * v;
        // (Never NaN: `reach` is finite or infinite, `v` finite.)
        if h2 < 0.0 {
            return None;
        }
        let h = h2.sqrt();
        let (mut lo, mut hi) = (-h, h);
        for (a, b) in sides {
            let k = b * v + self.cell_m;
            if a > 0.0 {
                lo = lo.max(-k / a);
            } else if a < 0.0 {
                hi = hi.min(-k / a);
            } else if k < 0.0 {
                return None;
            }
        }
        let x = cx - self.origin.x;
        self.index_span(x + lo, x + hi)
    }

    /// Writes the map as a PNG, one pixel per cell scaled by `scale`: unknown grey, free white,
    /// occupied black; north (world +y) up.
    pub fn write_png(&self, file: &Path, scale: usize) -> Result<(), GridError> {
        let scale = scale.max(1);
        let w = self.side * scale;
        let mut px = vec![0u8; w * w];
        for iy in 0..self.side {
            for ix in 0..self.side {
                let v = match self.state(ix, iy) {
                    CellState::Unknown => 160,
                    CellState::Free => 255,
                    CellState::Occupied => 0,
                };
                let row = self.side - 1 - iy;
                for dy in 0..scale {
                    let start = (row * scale + dy) * w + ix * scale;
                    px[start..start + scale].fill(v);
                }
            }
        }
        let err = |e: String| GridError::Write {
            file: file.display().to_string(),
            message: e,
        };
        let f = std::fs::File::create(file).map_err(|e| err(e.to_string()))?;
        let mut enc = png::Encoder::new(std::io::BufWriter::new(f), w as u32, w as u32);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header().map_err(|e| err(e.to_string()))?;
        wr.write_image_data(&px).map_err(|e| err(e.to_string()))?;
        wr.finish().map_err(|e| err(e.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> MapConfig {
        MapConfig::default()
    }

    fn view() -> ViewRegion {
        ViewRegion {
            camera: Pose2::new(0.41, 0.0, 0.0),
            half_fov_rad: 0.5,
            min_range_m: 0.8,
            max_range_m: 4.0,
        }
    }

    /// A wall across the way `d` metres ahead of the camera, as obstacle points.
    fn wall(d: f64) -> Vec<Vector2<f64>> {
        (-40..=40)
            .map(|k| Vector2::new(0.41 + d, k as f64 * 0.02))
            .collect()
    }

    #[test]
    fn a_wall_is_occupied_the_space_before_it_free_and_behind_it_unknown() {
        let mut g = OccupancyGrid::new(&config(), Vector2::zeros()).unwrap();
        for _ in 0..5 {
            g.insert(&Pose2::IDENTITY, &wall(2.0), &view());
        }
        assert_eq!(g.state_at(Vector2::new(2.41, 0.0)), CellState::Occupied);
        assert_eq!(g.state_at(Vector2::new(2.41, 0.5)), CellState::Occupied);
        assert_eq!(g.state_at(Vector2::new(1.6, 0.0)), CellState::Free);
        assert_eq!(
            g.state_at(Vector2::new(3.5, 0.0)),
            CellState::Unknown,
            "hidden behind the wall"
        );
        assert_eq!(
            g.state_at(Vector2::new(0.0, 3.0)),
            CellState::Unknown,
            "outside the view"
        );
        assert_eq!(
            g.state_at(Vector2::new(0.9, 0.0)),
            CellState::Unknown,
            "closer than the minimum range"
        );
        let (h, v) = g.counts(
            g.cell_of(Vector2::new(2.41, 0.0)).unwrap().0,
            g.cell_of(Vector2::new(2.41, 0.0)).unwrap().1,
        );
        assert_eq!((h, v), (5, 5));
    }

    #[test]
    fn a_moved_obstacle_stops_being_occupied_once_seen_free_often_enough() {
        let mut g = OccupancyGrid::new(&config(), Vector2::zeros()).unwrap();
        for _ in 0..3 {
            g.insert(&Pose2::IDENTITY, &wall(1.5), &view());
        }
        let cell = Vector2::new(1.91, 0.0);
        assert_eq!(g.state_at(cell), CellState::Occupied);
        // The wall is now farther away: the old cell is seen free every frame.
        for _ in 0..2 {
            g.insert(&Pose2::IDENTITY, &wall(3.0), &view());
        }
        assert_eq!(
            g.state_at(cell),
            CellState::Occupied,
            "3 hits of 5 views is still > 0.5"
        );
        g.insert(&Pose2::IDENTITY, &wall(3.0), &view());
        assert_eq!(
            g.state_at(cell),
            CellState::Free,
            "3 hits of 6 views is not > 0.5"
        );
    }

    #[test]
    fn recentring_keeps_what_stays_inside() {
        let mut g = OccupancyGrid::new(&config(), Vector2::zeros()).unwrap();
        g.insert(&Pose2::IDENTITY, &wall(2.0), &view());
        let p = Vector2::new(2.41, 0.2);
        assert_eq!(g.state_at(p), CellState::Occupied);
        g.recentre(Vector2::new(3.0, -1.0));
        assert_eq!(g.state_at(p), CellState::Occupied);
        assert!((g.centre() - Vector2::new(3.0, -1.0)).norm() < 1e-9);
        // Far away: the old content leaves the window.
        g.recentre(Vector2::new(50.0, 0.0));
        assert_eq!(g.state_at(p), CellState::Unknown);
        assert!(g.hits.iter().all(|&h| h == 0));
    }

    #[test]
    fn the_default_window_fits_in_well_under_a_megabyte() {
        let g = OccupancyGrid::new(&config(), Vector2::zeros()).unwrap();
        assert_eq!(g.side(), 201);
        assert!(g.memory_bytes() < 1_000_000, "{}", g.memory_bytes());
    }

    #[test]
    fn a_turned_walker_maps_in_the_world_frame_and_bad_input_is_ignored() {
        let mut g = OccupancyGrid::new(&config(), Vector2::zeros()).unwrap();
        let pose = Pose2::new(1.0, 1.0, std::f64::consts::FRAC_PI_2);
        let mut pts = wall(2.0);
        pts.push(Vector2::new(f64::NAN, 0.0));
        g.insert(&pose, &pts, &view());
        // Facing +y from (1, 1): the wall is at y = 1 + 2.41.
        assert_eq!(g.state_at(Vector2::new(1.0, 3.41)), CellState::Occupied);
        let before = g.hits.clone();
        g.insert(&Pose2::new(f64::NAN, 0.0, 0.0), &pts, &view());
        assert_eq!(g.hits, before);
    }

    #[test]
    fn the_reset_policy_clears_every_n_frames() {
        let mut c = config();
        c.reset_every_steps = 3;
        let mut g = OccupancyGrid::new(&c, Vector2::zeros()).unwrap();
        for _ in 0..3 {
            g.insert(&Pose2::IDENTITY, &wall(2.0), &view());
        }
        let cell = g.cell_of(Vector2::new(2.41, 0.0)).unwrap();
        assert_eq!(g.counts(cell.0, cell.1), (3, 3));
        g.insert(&Pose2::IDENTITY, &wall(2.0), &view());
        assert_eq!(g.counts(cell.0, cell.1), (1, 1));
    }

    /// One frame by the rule as stated, over every cell of the window, with atan2 bearings: the
    /// old implementation. Updates `hits` and `views` (the grid's layout) and returns, per cell,
    /// whether its centre lies within `tol` of a bin edge or of a range limit (the wedge's, or its
    /// bin's nearest return plus half a cell), where rounding may decide either way.
    fn reference_insert(
        g: &OccupancyGrid,
        hits: &mut [u16],
        views: &mut [u16],
        pose: &Pose2,
        points: &[Vector2<f64>],
        view: &ViewRegion,
        tol: f64,
    ) -> Vec<bool> {
        let camera = *pose * view.camera;
        let hf = view.half_fov_rad;
        let bins = ((2.0 * hf / BEARING_BIN_RAD).ceil() as usize).max(1);
        let bin_of = |bearing: f64| {
            let b = ((bearing + hf) / BEARING_BIN_RAD).floor();
            (b >= 0.0 && (b as usize) < bins).then_some(b as usize)
        };
        let mut nearest = vec![f64::INFINITY; bins];
        let mut hit = vec![false; hits.len()];
        for p in points.iter().filter(|p| p.x.is_finite() && p.y.is_finite()) {
            let w = pose.transform_point(*p);
            let rel = camera.inverse_transform_point(w);
            if let Some(b) = bin_of(rel.y.atan2(rel.x)) {
                nearest[b] = nearest[b].min(rel.norm());
            }
            if let Some((ix, iy)) = g.cell_of(w) {
                hit[iy * g.side + ix] = true;
            }
        }
        let half_cell = 0.5 * g.cell_m;
        let mut doubtful = vec![false; hits.len()];
        for iy in 0..g.side {
            for ix in 0..g.side {
                let i = iy * g.side + ix;
                let rel = camera.inverse_transform_point(g.cell_centre(ix, iy));
                let (r, bearing) = (rel.norm(), rel.y.atan2(rel.x));
                let b = bin_of(bearing);
                let edges = (bearing + hf) / BEARING_BIN_RAD;
                let to_edge = (edges - edges.round()).abs() * BEARING_BIN_RAD * r;
                let near = |limit: f64| (r - limit).abs() < tol;
                doubtful[i] =
                    (to_edge < tol && edges.round() >= 0.0 && edges.round() <= bins as f64)
                        || near(view.min_range_m)
                        || near(view.max_range_m)
                        || b.is_some_and(|b| near(nearest[b] + half_cell));
                let viewed = r >= view.min_range_m
                    && r <= view.max_range_m
                    && b.is_some_and(|b| r <= nearest[b] + half_cell);
                if viewed {
                    views[i] += 1;
                }
                if hit[i] {
                    hits[i] += 1;
                    views[i] = views[i].max(hits[i]);
                }
            }
        }
        doubtful
    }

    /// Obstacle points of a random scene, walker frame: a few walls (segments), scattered
    /// points, some behind the camera, and some bad ones.
    fn random_points(rng: &mut rand_chacha::ChaCha8Rng) -> Vec<Vector2<f64>> {
        use rand::Rng;
        let mut pts = Vec::new();
        for _ in 0..rng.random_range(0..5) {
            let a = Vector2::new(rng.random_range(-1.0..5.0), rng.random_range(-4.0..4.0));
            let b = Vector2::new(rng.random_range(-1.0..5.0), rng.random_range(-4.0..4.0));
            let n = rng.random_range(2..3000);
            pts.extend((0..n).map(|k| a + (b - a) * (k as f64 / (n - 1) as f64)));
        }
        for _ in 0..rng.random_range(0..300) {
            pts.push(Vector2::new(
                rng.random_range(-5.0..5.0),
                rng.random_range(-5.0..5.0),
            ));
        }
        pts.push(Vector2::new(f64::NAN, 1.0));
        pts.push(Vector2::new(2.0, f64::INFINITY));
        pts
    }

    fn random_view(rng: &mut rand_chacha::ChaCha8Rng, half_fov_rad: f64) -> ViewRegion {
        use rand::Rng;
        let min_range_m = rng.random_range(-0.2..1.2);
        ViewRegion {
            camera: Pose2::new(
                rng.random_range(0.0..0.5),
                rng.random_range(-0.2..0.2),
                rng.random_range(-0.3..0.3),
            ),
            half_fov_rad,
            min_range_m,
            max_range_m: min_range_m.max(0.0) + rng.random_range(0.3..4.5),
        }
    }

    /// Runs `frames` random frames through `insert` and the reference, on the same grid layout,
    /// and checks that the counts agree except, for views, on doubtful cells. Returns the number
    /// of (doubtful) disagreements and of views.
    fn compare_with_reference(
        seed: u64,
        half_fov: impl Fn(&mut rand_chacha::ChaCha8Rng) -> f64,
    ) -> (usize, usize) {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut g = OccupancyGrid::new(&config(), Vector2::zeros()).unwrap();
        let (mut hits, mut views) = (g.hits.clone(), g.views.clone());
        let (mut disagreements, mut viewed) = (0, 0);
        for frame in 0..4 {
            // Within a quarter window of the centre: no recentring.
            let pose = Pose2::new(
                rng.random_range(-1.7..1.7),
                rng.random_range(-1.7..1.7),
                rng.random_range(-PI..PI),
            );
            let hf = half_fov(&mut rng);
            let view = random_view(&mut rng, hf);
            let points = random_points(&mut rng);
            let doubtful = reference_insert(&g, &mut hits, &mut views, &pose, &points, &view, 1e-9);
            let before = g.views.clone();
            g.insert(&pose, &points, &view);
            assert_eq!(g.centre(), Vector2::zeros());
            assert!(g.hits == hits, "seed {seed}, frame {frame}: hits");
            for i in 0..views.len() {
                viewed += usize::from(g.views[i] > before[i]);
                if g.views[i] != views[i] {
                    let (ix, iy) = (i % g.side, i / g.side);
                    assert!(
                        doubtful[i],
                        "seed {seed}, frame {frame}, cell ({ix}, {iy}) at {:?}: {} views, the \
                         reference {} ({view:?}, {pose:?})",
                        g.cell_centre(ix, iy),
                        g.views[i],
                        views[i]
                    );
                    disagreements += 1;
                    // Carry on from the tested grid's count.
                    views[i] = g.views[i];
                }
            }
        }
        (disagreements, viewed)
    }

    #[test]
    fn visibility_matches_the_reference_rule_on_random_scenes() {
        let (mut disagreements, mut viewed) = (0, 0);
        for seed in 0..24 {
            // Kinect-like and narrower views (binned by tangent), a degenerate one.
            let (d, v) = compare_with_reference(seed, |rng| {
                use rand::Rng;
                if rng.random_bool(0.1) {
                    -0.1
                } else {
                    rng.random_range(0.0..1.4)
                }
            });
            disagreements += d;
            viewed += v;
        }
        eprintln!("{disagreements} disagreements of {viewed} views");
        assert!(viewed > 100_000, "{viewed}");
        assert!(disagreements <= 10, "{disagreements} of {viewed}");
    }

    #[test]
    fn wide_views_match_the_reference_rule_too() {
        let (mut disagreements, mut viewed) = (0, 0);
        for seed in 100..106 {
            let (d, v) = compare_with_reference(seed, |rng| {
                use rand::Rng;
                rng.random_range(1.45..PI)
            });
            disagreements += d;
            viewed += v;
        }
        eprintln!("{disagreements} disagreements of {viewed} views");
        assert!(viewed > 50_000, "{viewed}");
        assert!(disagreements <= 10, "{disagreements} of {viewed}");
    }

    #[test]
    fn bad_views_give_no_views_but_hits_still_count() {
        let mut g = OccupancyGrid::new(&config(), Vector2::zeros()).unwrap();
        let bad = [
            ViewRegion {
                half_fov_rad: f64::NAN,
                ..view()
            },
            ViewRegion {
                min_range_m: f64::NAN,
                ..view()
            },
            ViewRegion {
                max_range_m: f64::NAN,
                ..view()
            },
            ViewRegion {
                camera: Pose2::new(0.41, f64::NAN, 0.0),
                ..view()
            },
        ];
        for (k, v) in bad.iter().enumerate() {
            g.insert(&Pose2::IDENTITY, &wall(2.0), v);
            let hit = g.hits.iter().filter(|&&h| h > 0).count();
            assert!(hit > 10);
            assert!(g.hits.iter().all(|&h| h == k as u16 + 1 || h == 0));
            let other = (0..g.views.len()).find(|&i| g.views[i] != g.hits[i]);
            assert_eq!(other, None, "view {k}: only the hit cells are viewed");
        }
        // Wider than the whole circle is the whole circle; unbounded ranges reach the window's
        // edge.
        let mut g = OccupancyGrid::new(&config(), Vector2::zeros()).unwrap();
        let all_round = ViewRegion {
            half_fov_rad: f64::INFINITY,
            min_range_m: f64::NEG_INFINITY,
            max_range_m: f64::INFINITY,
            ..view()
        };
        g.insert(&Pose2::IDENTITY, &[], &all_round);
        assert!(g.views.iter().all(|&v| v <= 1));
        // All but (at most) the cells straight behind the camera, at bearing pi: the last bin
        // ends there.
        let viewed = g.views.iter().filter(|&&v| v == 1).count();
        assert!(viewed >= g.side * (g.side - 1), "{viewed}");
        let last = g.side - 1;
        for (ix, iy) in [(0, 0), (0, last), (last, 0), (last, last)] {
            assert_eq!(g.counts(ix, iy), (0, 1));
        }
    }

    #[test]
    fn hits_land_in_cell_of_even_on_cell_boundaries_and_the_window_edge() {
        let mut g = OccupancyGrid::new(&config(), Vector2::zeros()).unwrap();
        let (o, c, n) = (g.origin, g.cell_m, g.side as f64);
        // Cell boundaries (and a float either side) across the window and just beyond it.
        let mut pts = Vec::new();
        for k in [
            -3.0,
            -1.0,
            0.0,
            1.0,
            57.0,
            99.0,
            100.0,
            n - 2.0,
            n - 1.0,
            n,
            n + 2.0,
        ] {
            for m in [-0.5, 0.5] {
                let b = (k + m) * c;
                for v in [b.next_down(), b, b.next_up()] {
                    pts.push(Vector2::new(o.x + v, o.y + 1.0));
                    pts.push(Vector2::new(o.x + 1.0, o.y + v));
                    pts.push(Vector2::new(o.x + v, o.y + v));
                }
            }
        }
        pts.extend([
            Vector2::new(1e300, 0.0),
            Vector2::new(-1e300, 0.0),
            Vector2::new(0.0, f64::MAX),
            Vector2::new(f64::INFINITY, 0.0),
            Vector2::new(0.0, f64::NEG_INFINITY),
            Vector2::new(f64::NAN, f64::NAN),
        ]);
        g.insert(&Pose2::IDENTITY, &pts, &view());
        let mut expected = vec![0u16; g.hits.len()];
        for p in &pts {
            if let Some((ix, iy)) = g.cell_of(*p) {
                expected[iy * g.side + ix] = 1;
            }
        }
        let hit = expected.iter().filter(|&&h| h == 1).count();
        assert!(hit > 30, "{hit}");
        for (i, (&h, &e)) in g.hits.iter().zip(&expected).enumerate() {
            assert_eq!(h, e, "cell ({}, {})", i % g.side, i / g.side);
        }
    }

    #[test]
    fn is_occupied_is_state_occupied() {
        let mut g = OccupancyGrid::new(&config(), Vector2::zeros()).unwrap();
        for k in 0..6 {
            // Mostly the near wall, sometimes the far one: some cells occupied, some free.
            let d = if k % 3 == 0 { 3.0 } else { 1.5 };
            g.insert(&Pose2::new(0.0, 0.0, 0.02 * k as f64), &wall(d), &view());
        }
        let mut occupied = 0;
        for iy in 0..g.side() {
            for ix in 0..g.side() {
                assert_eq!(
                    g.is_occupied(ix, iy),
                    g.state(ix, iy) == CellState::Occupied
                );
                occupied += usize::from(g.is_occupied(ix, iy));
            }
        }
        assert!(occupied > 10, "{occupied}");
    }

    #[test]
    fn writes_a_png() {
        let mut g = OccupancyGrid::new(&config(), Vector2::zeros()).unwrap();
        g.insert(&Pose2::IDENTITY, &wall(2.0), &view());
        let dir = tempfile::tempdir().unwrap();
        g.write_png(&dir.path().join("m.png"), 2).unwrap();
        assert_eq!(
            &std::fs::read(dir.path().join("m.png")).unwrap()[1..4],
            b"PNG"
        );
    }
}
