//! What the map says about the way ahead (thesis ch. 5.2): how far the nearest obstacle is in
//! the corridor the walker sweeps, and which side has more open space.

use crate::geometry::Pose2;
use crate::map::OccupancyGrid;
use nalgebra::Vector2;

/// A turning direction. Left is counter-clockwise (positive curvature).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    Left,
    Right,
}

impl Side {
    /// +1 for left (counter-clockwise), -1 for right.
    pub fn sign(self) -> f64 {
        match self {
            Side::Left => 1.0,
            Side::Right => -1.0,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }
}

/// What the decisions found this frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    /// Walker front to the nearest obstacle in the corridor, `None` if clear.
    pub front_distance_m: Option<f64>,
    pub side: Side,
    /// An obstacle right beside the walker on the turning side: turning now would sweep the
    /// rear wheel and the frame into it, so the brakes wait.
    pub side_blocked: bool,
}

/// The walker's footprint as the decisions need it, in the walker frame (rear-axle midpoint).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Corridor {
    /// The front of the walker, ahead of the rear axle.
    pub front_m: f64,
    /// Half the corridor's width.
    pub half_width_m: f64,
    /// How far ahead of the front the corridor is searched.
    pub length_m: f64,
}

/// Distance from the walker's front to the nearest occupied cell inside the corridor straight
/// ahead, as wide as the walker; `None` when the corridor is clear for its whole length.
/// Distances are to cell centres.
pub fn front_distance(grid: &OccupancyGrid, pose: &Pose2, corridor: &Corridor) -> Option<f64> {
    if !pose.is_finite() {
        return None;
    }
    let (w, near, far) = (
        corridor.half_width_m,
        corridor.front_m,
        corridor.front_m + corridor.length_m,
    );
    let corners = [
        Vector2::new(near, -w),
        Vector2::new(near, w),
        Vector2::new(far, -w),
        Vector2::new(far, w),
    ]
    .map(|c| pose.transform_point(c));
    let mut best: Option<f64> = None;
    for_cells_in_box(grid, &corners, |ix, iy| {
        if !occupied(grid, ix, iy) {
            return;
        }
        let p = pose.inverse_transform_point(grid.cell_centre(ix, iy));
        if p.x >= near && p.x <= far && p.y.abs() <= w {
            let d = p.x - near;
            if best.is_none_or(|b| d < b) {
                best = Some(d);
            }
        }
    });
    best
}

/// The strip beside the walker on one side, from behind the rear axle to the front: what a turn
/// to that side sweeps first (the rear wheel and the frame's side swing into it when one wheel is
/// braked). The thesis does not look there; its walkers caught a rear wheel in 83% of collisions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SideStrip {
    pub rear_m: f64,
    pub front_m: f64,
    /// Half the walker's width at its widest (rear wheels included).
    pub half_width_m: f64,
    /// How far out from the side the strip reaches (0 disables the check).
    pub clearance_m: f64,
}

/// True when an occupied cell lies in the strip beside the walker on `side`.
pub fn side_blocked(grid: &OccupancyGrid, pose: &Pose2, side: Side, strip: &SideStrip) -> bool {
    if strip.clearance_m <= 0.0 || !pose.is_finite() {
        return false;
    }
    let (near, far) = (strip.half_width_m, strip.half_width_m + strip.clearance_m);
    let s = side.sign();
    let corners = [
        Vector2::new(strip.rear_m, s * near),
        Vector2::new(strip.front_m, s * near),
        Vector2::new(strip.rear_m, s * far),
        Vector2::new(strip.front_m, s * far),
    ]
    .map(|c| pose.transform_point(c));
    let mut blocked = false;
    for_cells_in_box(grid, &corners, |ix, iy| {
        if blocked || !occupied(grid, ix, iy) {
            return;
        }
        let p = pose.inverse_transform_point(grid.cell_centre(ix, iy));
        let lateral = s * p.y;
        if p.x >= strip.rear_m && p.x <= strip.front_m && lateral >= near && lateral <= far {
            blocked = true;
        }
    });
    blocked
}

/// The arc searched for open space, centred on the walker's heading at the camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArcSettings {
    pub half_width_rad: f64,
    pub sub_arc_rad: f64,
    /// What an empty, fully seen sub-arc counts as (the sensor's range).
    pub range_m: f64,
    /// Where the known-free walk along a sub-arc starts (the sensor's minimum range: closer
    /// cells are rarely viewed and are not held against a sub-arc).
    pub min_range_m: f64,
}

/// One sub-arc of the open-space search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubArc {
    /// Bearing of the sub-arc's centre relative to the walker's heading (left positive).
    pub bearing_rad: f64,
    /// The distance the sub-arc counts with: the nearest occupied cell, else how far the map has
    /// seen it free (0 if never seen, the range if seen all the way).
    pub distance_m: f64,
    /// True when the distance is an obstacle's (its point is drawn on the map picture).
    pub obstacle: bool,
}

/// The open-space integrals on each side: sum of r^2 dtheta / 2 over the sub-arcs.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OpenSpace {
    pub sub_arcs: Vec<SubArc>,
    pub left_m2: f64,
    pub right_m2: f64,
}

impl OpenSpace {
    /// The world position of each sub-arc's point, from the camera at `camera` (world pose).
    pub fn points(&self, camera: &Pose2) -> Vec<(Vector2<f64>, bool)> {
        self.sub_arcs
            .iter()
            .map(|s| {
                let dir = Vector2::new(s.bearing_rad.cos(), s.bearing_rad.sin());
                (camera.transform_point(dir * s.distance_m), s.obstacle)
            })
            .collect()
    }
}

/// Measures the open space on each side of the heading (thesis ch. 5.2).
///
/// The thesis counts an empty sub-arc as 0 when it is outside the current view and as the
/// sensor's range when inside. With a persistent map that rule favours the side where an obstacle
/// happens to have been seen (its sub-arcs count its distance, the unseen ones 0). Here a
/// sub-arc without an obstacle counts the distance its centre ray has been seen free, from the
/// sensor's minimum range outwards: 0 when never seen, the full range when seen all the way.
/// For a map holding only the current frame this is exactly the thesis's rule.
pub fn open_space(grid: &OccupancyGrid, camera: &Pose2, arc: &ArcSettings, out: &mut OpenSpace) {
    out.sub_arcs.clear();
    out.left_m2 = 0.0;
    out.right_m2 = 0.0;
    if !camera.is_finite() || arc.sub_arc_rad <= 0.0 || arc.half_width_rad <= 0.0 {
        return;
    }
    let n = ((2.0 * arc.half_width_rad / arc.sub_arc_rad).round() as usize).max(2);
    let width = 2.0 * arc.half_width_rad / n as f64;
    let mut nearest = vec![f64::INFINITY; n];
    // Nearest occupied cell per sub-arc: only occupied cells cost a bearing.
    let r = arc.range_m;
    let corners = [
        Vector2::new(0.0, -r),
        Vector2::new(0.0, r),
        Vector2::new(r, -r),
        Vector2::new(r, r),
    ]
    .map(|c| camera.transform_point(c));
    for_cells_in_box(grid, &corners, |ix, iy| {
        if !occupied(grid, ix, iy) {
            return;
        }
        let p = camera.inverse_transform_point(grid.cell_centre(ix, iy));
        let d = p.norm();
        if d > r || p.x <= 0.0 {
            return;
        }
        let k = ((p.y.atan2(p.x) + arc.half_width_rad) / width).floor();
        if k >= 0.0 && (k as usize) < n && d < nearest[k as usize] {
            nearest[k as usize] = d;
        }
    });
    let step = 0.5 * grid.cell_m();
    for (k, &near) in nearest.iter().enumerate() {
        let bearing = -arc.half_width_rad + (k as f64 + 0.5) * width;
        let (distance_m, obstacle) = if near.is_finite() {
            (near, true)
        } else {
            (
                seen_free(grid, camera, bearing, arc.min_range_m, r, step),
                false,
            )
        };
        out.sub_arcs.push(SubArc {
            bearing_rad: bearing,
            distance_m,
            obstacle,
        });
        let area = 0.5 * distance_m * distance_m * width;
        if bearing > 0.0 {
            out.left_m2 += area;
        } else {
            out.right_m2 += area;
        }
    }
}

/// How far along the ray at `bearing` (camera frame) the map has seen every cell, from `start`
/// out to `range`: `range` if all of them, else the distance to the first never-viewed cell
/// (0 if that is at `start`). Cells outside the grid count as never viewed.
fn seen_free(
    grid: &OccupancyGrid,
    camera: &Pose2,
    bearing: f64,
    start: f64,
    range: f64,
    step: f64,
) -> f64 {
    let dir = Vector2::new(bearing.cos(), bearing.sin());
    // A cell straddling the minimum range may have its centre inside it (never viewed): begin
    // one cell out.
    let start = start.max(0.0) + 2.0 * step;
    let mut s = start;
    while s <= range {
        let seen = grid
            .cell_of(camera.transform_point(dir * s))
            .is_some_and(|(ix, iy)| grid.counts(ix, iy).1 > 0);
        if !seen {
            return if s <= start { 0.0 } else { s };
        }
        s += step;
    }
    range
}

fn occupied(grid: &OccupancyGrid, ix: usize, iy: usize) -> bool {
    grid.is_occupied(ix, iy)
}

/// Calls `visit` for every cell of the grid inside the axis-aligned box around `corners`.
fn for_cells_in_box(
    grid: &OccupancyGrid,
    corners: &[Vector2<f64>],
    mut visit: impl FnMut(usize, usize),
) {
    let (mut lo, mut hi) = (
        Vector2::repeat(f64::INFINITY),
        Vector2::repeat(f64::NEG_INFINITY),
    );
    for c in corners {
        lo = lo.inf(c);
        hi = hi.sup(c);
    }
    let origin = grid.cell_centre(0, 0) - Vector2::repeat(0.5 * grid.cell_m());
    let last = grid.side() as f64 - 1.0;
    let index = |v: f64, o: f64| ((v - o) / grid.cell_m()).floor().clamp(0.0, last) as usize;
    if !(lo.x.is_finite() && hi.x.is_finite() && lo.y.is_finite() && hi.y.is_finite()) {
        return;
    }
    let (x0, x1) = (index(lo.x, origin.x), index(hi.x, origin.x));
    let (y0, y1) = (index(lo.y, origin.y), index(hi.y, origin.y));
    for iy in y0..=y1 {
        for ix in x0..=x1 {
            visit(ix, iy);
        }
    }
}

/// Picks the turning side from the open space, keeping the current side until the other one is
/// clearly larger, so the choice does not chatter from frame to frame as noise moves the areas.
#[derive(Debug, Clone)]
pub struct SideChooser {
    /// The other side must exceed the current one by this fraction of the total area.
    hysteresis: f64,
    current: Option<Side>,
}

impl SideChooser {
    pub fn new(hysteresis: f64) -> Self {
        SideChooser {
            hysteresis: hysteresis.max(0.0),
            current: None,
        }
    }

    pub fn current(&self) -> Option<Side> {
        self.current
    }

    /// Forgets the choice (a new approach starts fresh).
    pub fn reset(&mut self) {
        self.current = None;
    }

    /// The side to turn to. On a first choice with equal areas, left.
    pub fn choose(&mut self, space: &OpenSpace) -> Side {
        self.choose_with_intent(space, None)
    }

    /// As [`SideChooser::choose`], with the side the user is already turning to (and how much
    /// more its open area counts).
    pub fn choose_with_intent(&mut self, space: &OpenSpace, intent: Option<(Side, f64)>) -> Side {
        let (mut l, mut r) = (space.left_m2, space.right_m2);
        match intent {
            Some((Side::Left, w)) => l *= 1.0 + w,
            Some((Side::Right, w)) => r *= 1.0 + w,
            None => {}
        }
        let margin = self.hysteresis * (l + r);
        let side = match self.current {
            None => {
                if r > l {
                    Side::Right
                } else {
                    Side::Left
                }
            }
            Some(Side::Left) if r > l + margin => Side::Right,
            Some(Side::Right) if l > r + margin => Side::Left,
            Some(s) => s,
        };
        self.current = Some(side);
        side
    }
}

/// The user's own turn, read from the handle forces (eq. 5.11: estimated from the measured motion
/// and the brakes' own forces, so the brakes' turning is not mistaken for the user's): the walker
/// only makes one direction easier than another, so when the map leaves a choice, the direction
/// the user is pushing for is the one to make easier. The thesis's choice ignores the user
/// (weight 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UserIntent {
    /// A handle-force difference smaller than this is going straight.
    pub min_difference_n: f64,
    /// The intended side's open area counts (1 + weight) times.
    pub weight: f64,
}

impl UserIntent {
    pub fn of(&self, hands: &super::EstimatedHandleForces) -> Option<(Side, f64)> {
        // Pushing the right handle harder turns left (eq. 5.2).
        let d = hands.right_n - hands.left_n;
        if self.weight <= 0.0 || !d.is_finite() || d.abs() < self.min_difference_n {
            return None;
        }
        Some((if d > 0.0 { Side::Left } else { Side::Right }, self.weight))
    }
}
