//! A short memory of the obstacle cells seen near the walker.
//!
//! The Kinect sees nothing closer than 0.8 m nor wider than 57 degrees: a table leg the walker is
//! passing left the view a second ago. It stays in a persistent map, but not in one that is
//! cleared every 100 steps (the thesis) or recentred, nor when the map's counts change. The
//! predicted footprint sweeps exactly that ground beside the walker when a wheel is braked, so
//! every occupied cell near the walker is remembered, in world coordinates, for a few seconds
//! after it was last occupied in the map.

use crate::geometry::Pose2;
use crate::map::OccupancyGrid;
use crate::sensors::Time;
use nalgebra::Vector2;
use std::collections::BTreeMap;

/// Occupied cells near the walker, by world cell index, with the time each was last occupied.
#[derive(Debug, Clone, Default)]
pub struct SideMemory {
    cells: BTreeMap<(i64, i64), (Vector2<f64>, Time)>,
}

impl SideMemory {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn len(&self) -> usize {
        self.cells.len()
    }

    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }

    pub fn clear(&mut self) {
        self.cells.clear();
    }

    /// Adds every occupied cell of `grid` within `reach_m` of the walker at `pose` (seen at
    /// `t`), then forgets cells older than `keep_s` or farther than `reach_m`. With `keep_s` 0
    /// the memory holds only the map's present cells.
    pub fn refresh(
        &mut self,
        grid: &OccupancyGrid,
        pose: &Pose2,
        reach_m: f64,
        t: Time,
        keep_s: f64,
    ) {
        let here = pose.translation();
        let cell = grid.cell_m();
        let origin = grid.cell_centre(0, 0) - Vector2::repeat(0.5 * cell);
        let last = grid.side() as f64 - 1.0;
        let index = |v: f64, o: f64| ((v - o) / cell).floor().clamp(0.0, last) as usize;
        let (x0, x1) = (
            index(here.x - reach_m, origin.x),
            index(here.x + reach_m, origin.x),
        );
        let (y0, y1) = (
            index(here.y - reach_m, origin.y),
            index(here.y + reach_m, origin.y),
        );
        let reach2 = reach_m * reach_m;
        for iy in y0..=y1 {
            for ix in x0..=x1 {
                // Most cells were never hit: skip them before the ratio.
                if grid.counts(ix, iy).0 == 0 || !grid.is_occupied(ix, iy) {
                    continue;
                }
                let c = grid.cell_centre(ix, iy);
                if (c - here).norm_squared() > reach2 {
                    continue;
                }
                // Cell centres lie on whole or half cells of the world: the half-cell index of
                // the centre is an integer whichever, and survives a recentred window.
                let key = (
                    (2.0 * c.x / cell).round() as i64,
                    (2.0 * c.y / cell).round() as i64,
                );
                self.cells.insert(key, (c, t));
            }
        }
        self.cells
            .retain(|_, (c, seen)| t - *seen <= keep_s && (*c - here).norm_squared() <= reach2);
    }

    /// The remembered cells' centres (world frame).
    pub fn points(&self) -> impl Iterator<Item = Vector2<f64>> + '_ {
        self.cells.values().map(|(c, _)| *c)
    }
}
