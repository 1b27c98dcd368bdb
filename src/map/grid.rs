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
    /// Scratch, kept between frames so an insert allocates nothing once warm: nearest return per
    /// bearing bin, the frame's points in the world frame, the cells they hit.
    nearest: Vec<f64>,
    world_points: Vec<Vector2<f64>>,
    hit_cells: Vec<usize>,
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
            nearest: Vec::new(),
            world_points: Vec::new(),
            hit_cells: Vec::new(),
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
    pub fn cell_of(&self, p: Vector2<f64>) -> Option<(usize, usize)> {
        let f = (p - self.origin) / self.cell_m;
        let (ix, iy) = ((f.x + 0.5).floor(), (f.y + 0.5).floor());
        (ix >= 0.0 && iy >= 0.0 && (ix as usize) < self.side && (iy as usize) < self.side)
            .then_some((ix as usize, iy as usize))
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
        } else if h as f64 / v as f64 > self.occupied_ratio {
            CellState::Occupied
        } else {
            CellState::Free
        }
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
        let bins = ((2.0 * view.half_fov_rad / BEARING_BIN_RAD).ceil() as usize).max(1);
        self.nearest.clear();
        self.nearest.resize(bins, f64::INFINITY);
        let bin_of = |bearing: f64| -> Option<usize> {
            let b = ((bearing + view.half_fov_rad) / BEARING_BIN_RAD).floor();
            (b >= 0.0 && (b as usize) < bins).then_some(b as usize)
        };
        // Nearest return per bearing: what lies behind it is hidden.
        let mut world_points = std::mem::take(&mut self.world_points);
        world_points.clear();
        for p in points {
            if !(p.x.is_finite() && p.y.is_finite()) {
                continue;
            }
            let w = pose.transform_point(*p);
            let rel = camera.inverse_transform_point(w);
            let (r, bearing) = (rel.norm(), rel.y.atan2(rel.x));
            if let Some(b) = bin_of(bearing) {
                if r < self.nearest[b] {
                    self.nearest[b] = r;
                }
            }
            world_points.push(w);
        }
        // Views: every cell of the view wedge in front of its bearing's nearest return (the cell
        // of the return itself included, half a cell of slack).
        let reach = view.max_range_m;
        let c = camera.translation();
        let (lo, hi) = (c - Vector2::repeat(reach), c + Vector2::repeat(reach));
        let clamp = |v: f64| -> usize { (v.max(0.0) as usize).min(self.side - 1) };
        let (x0, y0) = (
            clamp(((lo.x - self.origin.x) / self.cell_m).floor()),
            clamp(((lo.y - self.origin.y) / self.cell_m).floor()),
        );
        let (x1, y1) = (
            clamp(((hi.x - self.origin.x) / self.cell_m).ceil()),
            clamp(((hi.y - self.origin.y) / self.cell_m).ceil()),
        );
        let half_cell = 0.5 * self.cell_m;
        for iy in y0..=y1 {
            for ix in x0..=x1 {
                let rel = camera.inverse_transform_point(self.cell_centre(ix, iy));
                let r = rel.norm();
                if r < view.min_range_m || r > view.max_range_m {
                    continue;
                }
                let Some(b) = bin_of(rel.y.atan2(rel.x)) else {
                    continue;
                };
                if r <= self.nearest[b] + half_cell {
                    let i = iy * self.side + ix;
                    self.views[i] = self.views[i].saturating_add(1);
                }
            }
        }
        // Hits: once per cell per frame, however many points fall in it.
        let mut hit_cells = std::mem::take(&mut self.hit_cells);
        hit_cells.clear();
        hit_cells.extend(
            world_points
                .iter()
                .filter_map(|w| self.cell_of(*w))
                .map(|(ix, iy)| iy * self.side + ix),
        );
        hit_cells.sort_unstable();
        hit_cells.dedup();
        for &i in &hit_cells {
            self.hits[i] = self.hits[i].saturating_add(1);
            // A cell hit from outside the wedge's ranges still counts as viewed.
            if self.views[i] < self.hits[i] {
                self.views[i] = self.hits[i];
            }
        }
        self.world_points = world_points;
        self.hit_cells = hit_cells;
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
