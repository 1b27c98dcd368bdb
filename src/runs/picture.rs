//! The map picture of thesis Fig. 5.2: the pipeline's own occupancy grid, the path, the camera,
//! the region in view and the points of the open-space sub-arcs.

use crate::control::OpenSpace;
use crate::geometry::Pose2;
use crate::map::{CellState, OccupancyGrid, ViewRegion};
use crate::plot::{plot_layers, CellLayer, Dot, MapLayers, Marker, Outline, PlotError, Series};
use crate::sim::contact::CollisionEvent;
use nalgebra::Vector2;
use plotters::style::RGBColor;
use std::path::Path;

/// What the picture shows besides the grid.
pub struct MapScene<'a> {
    pub title: &'a str,
    pub grid: &'a OccupancyGrid,
    /// The walker's pose as the pipeline knew it at the pictured frame.
    pub pose: Pose2,
    pub view: &'a ViewRegion,
    pub space: &'a OpenSpace,
    /// Rear-axle path as estimated (what the map was built with), and the truth if known.
    pub estimate: &'a [(f64, f64)],
    pub truth: &'a [(f64, f64)],
    pub collisions: &'a [CollisionEvent],
}

/// Draws the picture: occupied cells black, seen-free cells white, never-seen cells grey; the
/// estimated path red (thesis colours), the true path blue, the camera green, the view region
/// orange, the sub-arc points magenta (filled where an obstacle set them).
pub fn write_map_picture(file: &Path, scene: &MapScene<'_>) -> Result<(), PlotError> {
    let g = scene.grid;
    let (mut occupied, mut free) = (Vec::new(), Vec::new());
    for iy in 0..g.side() {
        for ix in 0..g.side() {
            let c = g.cell_centre(ix, iy);
            match g.state(ix, iy) {
                CellState::Occupied => occupied.push((c.x, c.y)),
                CellState::Free => free.push((c.x, c.y)),
                CellState::Unknown => {}
            }
        }
    }
    // The window's extent as a grey backdrop (unknown), then what is known over it.
    let h = 0.5 * g.cell_m();
    let (lo, hi) = (
        g.cell_centre(0, 0) - Vector2::repeat(h),
        g.cell_centre(g.side() - 1, g.side() - 1) + Vector2::repeat(h),
    );
    let window = [
        (lo.x, lo.y),
        (hi.x, lo.y),
        (hi.x, hi.y),
        (lo.x, hi.y),
        (lo.x, lo.y),
    ];
    let camera = scene.pose * scene.view.camera;
    let v = scene.view;
    let mut wedge = Vec::new();
    let n = 16;
    for i in 0..=n {
        let a = -v.half_fov_rad + 2.0 * v.half_fov_rad * i as f64 / n as f64;
        let p = camera.transform_point(Vector2::new(a.cos(), a.sin()) * v.max_range_m);
        wedge.push((p.x, p.y));
    }
    for i in (0..=n).rev() {
        let a = -v.half_fov_rad + 2.0 * v.half_fov_rad * i as f64 / n as f64;
        let p = camera.transform_point(Vector2::new(a.cos(), a.sin()) * v.min_range_m);
        wedge.push((p.x, p.y));
    }
    wedge.push(wedge[0]);
    let mut dots: Vec<Dot> = scene
        .space
        .points(&camera)
        .into_iter()
        .map(|(p, obstacle)| Dot {
            x: p.x,
            y: p.y,
            color: if obstacle {
                RGBColor(230, 0, 230)
            } else {
                RGBColor(245, 160, 245)
            },
            radius_px: 3,
        })
        .collect();
    dots.push(Dot {
        x: camera.x,
        y: camera.y,
        color: RGBColor(0, 170, 0),
        radius_px: 6,
    });
    dots.push(Dot {
        x: scene.pose.x,
        y: scene.pose.y,
        color: RGBColor(214, 39, 40),
        radius_px: 5,
    });
    let markers: Vec<Marker> = scene
        .collisions
        .iter()
        .map(crate::runs::record::collision_marker)
        .collect();
    let mut series = vec![Series {
        name: "path (estimate, as mapped)",
        points: scene.estimate,
        color: RGBColor(214, 39, 40),
        width: 2,
    }];
    if !scene.truth.is_empty() {
        series.push(Series {
            name: "path (true)",
            points: scene.truth,
            color: RGBColor(31, 119, 180),
            width: 1,
        });
    }
    let cells = [
        CellLayer {
            cells: &free,
            color: RGBColor(255, 255, 255),
        },
        CellLayer {
            cells: &occupied,
            color: RGBColor(0, 0, 0),
        },
    ];
    let outlines = [
        Outline {
            points: &window,
            color: RGBColor(150, 150, 150),
        },
        Outline {
            points: &wedge,
            color: RGBColor(230, 160, 0),
        },
    ];
    plot_layers(
        file,
        &MapLayers {
            title: scene.title,
            cell_m: g.cell_m(),
            cells: &cells,
            outlines: &outlines,
            series: &series,
            dots: &dots,
            markers: &markers,
            background: Some(RGBColor(205, 205, 205)),
        },
    )
}

/// What the map-quality picture shows: the map a run built over the world's true occupancy.
pub struct DraggedScene<'a> {
    pub title: &'a str,
    pub grid: &'a OccupancyGrid,
    /// Centres of the truly occupied cells.
    pub truth_cells: &'a [(f64, f64)],
    /// Distance from a world point to the nearest true obstacle (`None` outside the world).
    pub distance_to_truth: &'a dyn Fn(Vector2<f64>) -> Option<f64>,
    pub tolerance_m: f64,
    pub estimate: &'a [(f64, f64)],
    pub truth: &'a [(f64, f64)],
}

/// Draws the true obstacles light grey, the map's occupied cells on them black and the dragged
/// ones (farther than the tolerance from any true obstacle) red, with both paths.
pub fn write_dragged_picture(file: &Path, scene: &DraggedScene<'_>) -> Result<(), PlotError> {
    let g = scene.grid;
    let (mut kept, mut dragged) = (Vec::new(), Vec::new());
    for iy in 0..g.side() {
        for ix in 0..g.side() {
            if !g.is_occupied(ix, iy) {
                continue;
            }
            let c = g.cell_centre(ix, iy);
            if (scene.distance_to_truth)(c).is_none_or(|d| d > scene.tolerance_m) {
                dragged.push((c.x, c.y));
            } else {
                kept.push((c.x, c.y));
            }
        }
    }
    let cells = [
        CellLayer {
            cells: scene.truth_cells,
            color: RGBColor(205, 205, 205),
        },
        CellLayer {
            cells: &kept,
            color: RGBColor(0, 0, 0),
        },
        CellLayer {
            cells: &dragged,
            color: RGBColor(230, 30, 30),
        },
    ];
    let series = [
        Series {
            name: "path (estimate, as mapped)",
            points: scene.estimate,
            color: RGBColor(255, 140, 0),
            width: 2,
        },
        Series {
            name: "path (true)",
            points: scene.truth,
            color: RGBColor(31, 119, 180),
            width: 1,
        },
    ];
    plot_layers(
        file,
        &MapLayers {
            title: scene.title,
            cell_m: g.cell_m(),
            cells: &cells,
            outlines: &[],
            series: &series,
            dots: &[],
            markers: &[],
            background: None,
        },
    )
}
