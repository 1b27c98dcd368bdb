//! The persistent occupancy grid (thesis ch. 4.1): per-cell hit and view counts in a rolling
//! window around the walker. A cell is *viewed* when it lies in the depth camera's view region
//! and is not hidden behind a nearer return along its bearing; it is *hit* when an obstacle point
//! falls in it; it is *occupied* when hits / views exceeds a threshold.

mod grid;

pub use grid::{CellState, GridError, OccupancyGrid, ViewRegion};
