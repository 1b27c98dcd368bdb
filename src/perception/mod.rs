//! Perception: depth image -> 3-D points (camera frame) -> walker frame -> height band above the
//! floor -> 2-D obstacle points (thesis ch. 4.1).
//!
//! The pipeline has three parts, usable on their own:
//! - [`DepthProjector`] back-projects a depth image through the pinhole model with rays
//!   precomputed once per pixel, so a frame costs one multiply per coordinate;
//! - [`FloorEstimate`] corrects the camera's roll and pitch from the accelerometer's gravity
//!   direction, because a camera tilted by a few degrees makes a distant floor look like an
//!   obstacle (at 3 m, 7 degrees of pitch lift the floor by 0.37 m);
//! - [`ObstacleExtractor`] fuses both into one pass over the pixels that keeps the walker-frame
//!   (x, y) of every point whose height above the floor lies in the configured band.
//!
//! Bad input never panics: NaN, infinite and negative depths are skipped and counted, an image
//! of the wrong size is a [`PerceptionError`].

mod floor;
mod projector;

pub use floor::{FloorEstimate, FloorSource, MAX_ACCEL_NORM, MIN_ACCEL_NORM};
pub use projector::{DepthProjector, ProjectionCounts};

use crate::config::{DepthCamera, KinectCalibration, PerceptionConfig};
use crate::geometry::Pose3;
use crate::sensors::{AccelSample, DepthImage};
use nalgebra::Vector2;

/// Why a frame or a configuration cannot be processed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PerceptionError {
    #[error("depth image is {found_width}x{found_height}, the projector expects {width}x{height}")]
    ImageSize {
        width: usize,
        height: usize,
        found_width: usize,
        found_height: usize,
    },
    #[error("depth image claims {width}x{height} but holds {len} values")]
    BufferLength {
        width: usize,
        height: usize,
        len: usize,
    },
    #[error("invalid perception setting `{name}`: {message}")]
    Config { name: &'static str, message: String },
}

/// What happened to the sampled pixels of one frame. Every sampled pixel lands in exactly one of
/// `no_return`, `invalid`, `out_of_range`, `out_of_band_low`, `obstacle`, `out_of_band_high`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ScanCounts {
    /// Pixels visited (after decimation).
    pub sampled: usize,
    /// Depth exactly 0: the Kinect's "no return".
    pub no_return: usize,
    /// NaN, infinite or negative depth: corrupt input, skipped.
    pub invalid: usize,
    /// Finite positive depth outside the camera's `[min_range_m, max_range_m]`.
    pub out_of_range: usize,
    /// Points that reached the walker frame: `out_of_band_low + obstacle + out_of_band_high`.
    pub valid: usize,
    /// Below `min_height_m`: the floor (and anything under it, e.g. noise or a step down).
    pub out_of_band_low: usize,
    /// Above `max_height_m`: ceiling, lamps, anything the walker passes under.
    pub out_of_band_high: usize,
    /// In the height band (obstacle returns): `merged` of them were merged into their column's
    /// previous point, the rest are the scan's points.
    pub obstacle: usize,
    /// In-band returns within `merge_m` of their column's last kept point, so not kept:
    /// `points.len() == obstacle - merged`.
    pub merged: usize,
}

/// The obstacles of one frame, in the walker frame.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ObstacleScan {
    /// Walker-frame (x, y) of the returns in the height band, metres; of the returns of one image
    /// column that land within `merge_m` of each other, only the first (topmost).
    pub points: Vec<Vector2<f64>>,
    pub counts: ScanCounts,
    /// Where the camera orientation of this frame came from.
    pub floor_source: FloorSource,
    /// The camera's height above the floor used for this frame.
    pub camera_height_m: f64,
}

/// Depth frames to 2-D obstacle points. Holds its buffers between frames, so once the first
/// frame is processed no further allocation happens.
#[derive(Debug, Clone)]
pub struct ObstacleExtractor {
    projector: DepthProjector,
    walker_from_camera_nominal: Pose3,
    min_height_m: f64,
    max_height_m: f64,
    merge_m: f64,
    scan: ObstacleScan,
    /// Per-column terms R_i0 (u - cx) / fx of the current frame's rotation (x, y, z rows).
    col_x: Vec<f32>,
    col_y: Vec<f32>,
    col_z: Vec<f32>,
    /// Per column, the walker-frame (x, y) of the last point kept this frame (NaN: none yet).
    last_x: Vec<f32>,
    last_y: Vec<f32>,
    accel_rejected: u64,
    accel_used: u64,
}

impl ObstacleExtractor {
    /// From the walker's Kinect calibration (intrinsics, range limits, mount) and the perception
    /// settings (decimation, height band).
    pub fn from_calibration(
        kinect: &KinectCalibration,
        config: &PerceptionConfig,
    ) -> Result<Self, PerceptionError> {
        Self::new(&kinect.depth, kinect.mount.walker_from_camera(), config)
    }

    /// From a depth camera and an explicit nominal `walker_from_camera` pose: for cameras that
    /// are not the walker's mount, e.g. a recorded sequence with a ground-truth pose.
    pub fn new(
        camera: &DepthCamera,
        walker_from_camera_nominal: Pose3,
        config: &PerceptionConfig,
    ) -> Result<Self, PerceptionError> {
        let (lo, hi) = (config.min_height_m, config.max_height_m);
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(PerceptionError::Config {
                name: "min_height_m/max_height_m",
                message: format!("need finite min < max, got [{lo}, {hi}]"),
            });
        }
        if !(config.merge_m.is_finite() && config.merge_m >= 0.0) {
            return Err(PerceptionError::Config {
                name: "merge_m",
                message: format!("need a finite distance >= 0, got {}", config.merge_m),
            });
        }
        let projector = DepthProjector::new(camera, config.decimation)?;
        let columns = projector.ray_x.len();
        let scan = ObstacleScan {
            points: Vec::with_capacity(projector.sampled_pixels()),
            ..ObstacleScan::default()
        };
        Ok(ObstacleExtractor {
            projector,
            walker_from_camera_nominal,
            min_height_m: lo,
            max_height_m: hi,
            merge_m: config.merge_m,
            col_x: Vec::with_capacity(columns),
            col_y: Vec::with_capacity(columns),
            col_z: Vec::with_capacity(columns),
            last_x: Vec::with_capacity(columns),
            last_y: Vec::with_capacity(columns),
            scan,
            accel_rejected: 0,
            accel_used: 0,
        })
    }

    pub fn projector(&self) -> &DepthProjector {
        &self.projector
    }

    /// The mount pose used when there is no usable accelerometer reading.
    pub fn walker_from_camera_nominal(&self) -> &Pose3 {
        &self.walker_from_camera_nominal
    }

    /// Accelerometer readings rejected so far (norm far from g: the walker was bumping).
    pub fn accel_rejected(&self) -> u64 {
        self.accel_rejected
    }

    /// Accelerometer readings used to correct roll and pitch so far.
    pub fn accel_used(&self) -> u64 {
        self.accel_used
    }

    /// The last frame's scan (what [`ObstacleExtractor::extract`] last returned).
    pub fn last_scan(&self) -> &ObstacleScan {
        &self.scan
    }

    /// Processes one frame. The result borrows the extractor's buffer (reused every frame, hence
    /// no allocation); copy it out if it must outlive the next call.
    pub fn extract(
        &mut self,
        image: &DepthImage,
        accel: Option<&AccelSample>,
    ) -> Result<&ObstacleScan, PerceptionError> {
        self.projector.check(image)?;
        let floor = FloorEstimate::from_gravity(
            &self.walker_from_camera_nominal,
            accel.map(|a| &a.specific_force),
        );
        match floor.source {
            FloorSource::Gravity => self.accel_used += 1,
            FloorSource::RejectedAccel => self.accel_rejected += 1,
            FloorSource::Nominal => {}
        }
        self.extract_with_floor(image, &floor)
    }

    /// Processes one frame with a given camera pose (e.g. from ground truth).
    pub fn extract_with_floor(
        &mut self,
        image: &DepthImage,
        floor: &FloorEstimate,
    ) -> Result<&ObstacleScan, PerceptionError> {
        self.projector.check(image)?;
        let r = floor.walker_from_camera.rotation.to_rotation_matrix();
        let m = r.matrix();
        let t = floor.walker_from_camera.translation.vector;
        // p_walker = d * (R ray) + t with ray = (ax[u], ay[v], 1), so each walker coordinate is
        // d * (R_i0 ax[u] + (R_i1 ay[v] + R_i2)) + t_i: a per-column table (filled once per
        // frame) plus a per-row constant, leaving one add and one multiply-add per coordinate.
        // The height is evaluated first, x and y only for points inside the band. f32 is ample:
        // its rounding is micrometres at 4 m.
        let row = |i: usize| [m[(i, 0)] as f32, m[(i, 1)] as f32, m[(i, 2)] as f32];
        let (rx, ry, rz) = (row(0), row(1), row(2));
        let (tx, ty, tz) = (t.x as f32, t.y as f32, t.z as f32);
        let (lo, hi) = (self.min_height_m as f32, self.max_height_m as f32);
        let pr = &self.projector;
        self.col_x.clear();
        self.col_y.clear();
        self.col_z.clear();
        for &ax in &pr.ray_x {
            self.col_x.push(rx[0] * ax);
            self.col_y.push(ry[0] * ax);
            self.col_z.push(rz[0] * ax);
        }
        self.last_x.clear();
        self.last_x.resize(pr.ray_x.len(), f32::NAN);
        self.last_y.clear();
        self.last_y.resize(pr.ray_x.len(), f32::NAN);
        // Strictly within: 0 merges nothing (and NaN, no point kept yet, is never near).
        let merge_sq = (self.merge_m * self.merge_m) as f32;
        let (last_x, last_y) = (&mut self.last_x[..], &mut self.last_y[..]);
        let scan = &mut self.scan;
        scan.points.clear();
        scan.floor_source = floor.source;
        scan.camera_height_m = floor.height_m;
        let (rmin, rmax) = (pr.min_range_m, pr.max_range_m);
        let mut c = ScanCounts {
            sampled: pr.sampled_pixels(),
            ..ScanCounts::default()
        };
        let cols = (&pr.cols, &self.col_x, &self.col_y, &self.col_z);
        for (&row_start, &ay) in pr.rows.iter().zip(&pr.ray_y) {
            let line = &image.metres[row_start..row_start + pr.width];
            let (bx, by, bz) = (rx[1] * ay + rx[2], ry[1] * ay + ry[2], rz[1] * ay + rz[2]);
            let mut visit = |j: usize, d: f32, kx: f32, ky: f32, kz: f32| {
                // One comparison pair rejects 0, negatives, NaN and out-of-range depths alike;
                // the rare rejects are classified afterwards.
                if d >= rmin && d <= rmax {
                    c.valid += 1;
                    let z = d * (kz + bz) + tz;
                    if z < lo {
                        c.out_of_band_low += 1;
                    } else if z > hi {
                        c.out_of_band_high += 1;
                    } else {
                        let x = d * (kx + bx) + tx;
                        let y = d * (ky + by) + ty;
                        let (dx, dy) = (x - last_x[j], y - last_y[j]);
                        if dx * dx + dy * dy < merge_sq {
                            c.merged += 1;
                        } else {
                            (last_x[j], last_y[j]) = (x, y);
                            scan.points.push(Vector2::new(x as f64, y as f64));
                        }
                    }
                } else if d == 0.0 {
                    c.no_return += 1;
                } else if d.is_finite() && d > 0.0 {
                    c.out_of_range += 1;
                } else {
                    c.invalid += 1;
                }
            };
            if pr.decimation == 1 {
                let columns = line.iter().zip(cols.1).zip(cols.2).zip(cols.3);
                for (j, (((&d, &kx), &ky), &kz)) in columns.enumerate() {
                    visit(j, d, kx, ky, kz);
                }
            } else {
                let columns = cols.0.iter().zip(cols.1).zip(cols.2).zip(cols.3);
                for (j, (((&u, &kx), &ky), &kz)) in columns.enumerate() {
                    visit(j, line[u], kx, ky, kz);
                }
            }
        }
        c.obstacle = scan.points.len() + c.merged;
        scan.counts = c;
        Ok(&self.scan)
    }
}

#[cfg(test)]
mod tests;
