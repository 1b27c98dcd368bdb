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
    /// The current row's depths and per-pixel results.
    row: RowScratch,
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
            row: RowScratch::default(),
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
        self.row.out.start_frame(pr.ray_x.len());
        // Strictly within: 0 merges nothing (and NaN, no point kept yet, is never near).
        let merge_sq = (self.merge_m * self.merge_m) as f32;
        let scan = &mut self.scan;
        scan.points.clear();
        scan.floor_source = floor.source;
        scan.camera_height_m = floor.height_m;
        let (rmin, rmax) = (pr.min_range_m, pr.max_range_m);
        let mut c = ScanCounts {
            sampled: pr.sampled_pixels(),
            ..ScanCounts::default()
        };
        let kernel = RowKernel {
            range: (rmin, rmax),
            band: (lo, hi),
            t: (tx, ty, tz),
            merge_sq,
        };
        let row = &mut self.row;
        row.depths.resize(pr.cols.len(), 0.0);
        for (&row_start, &ay) in pr.rows.iter().zip(&pr.ray_y) {
            let line = &image.metres[row_start..row_start + pr.width];
            let depths = if pr.decimation == 1 {
                line
            } else {
                for (d, &u) in row.depths.iter_mut().zip(&pr.cols) {
                    *d = line[u];
                }
                &row.depths[..]
            };
            let b = (rx[1] * ay + rx[2], ry[1] * ay + ry[2], rz[1] * ay + rz[2]);
            let cols = (&self.col_x[..], &self.col_y[..], &self.col_z[..]);
            kernel.row(depths, cols, b, &mut row.out, &mut c);
            row.out.append_kept(&mut scan.points);
        }
        c.obstacle = scan.points.len() + c.merged;
        scan.counts = c;
        Ok(&self.scan)
    }
}

/// The per-frame constants of [`RowKernel::row`]: range limits, height band, the translation of
/// `walker_from_camera`, the merge distance squared.
struct RowKernel {
    range: (f32, f32),
    band: (f32, f32),
    t: (f32, f32, f32),
    merge_sq: f32,
}

/// A row's depths gathered from the sampled columns (decimation above 1) and the kernel's
/// results, reused from row to row.
#[derive(Debug, Clone, Default)]
struct RowScratch {
    depths: Vec<f32>,
    out: RowOutput,
}

/// The kernel's per-pixel results for one row, and each column's last kept point.
#[derive(Debug, Clone, Default)]
struct RowOutput {
    /// Per column, the walker-frame (x, y) of the last point kept this frame (NaN: none yet),
    /// as of the rows before this one.
    last_x: Vec<f32>,
    last_y: Vec<f32>,
    /// The same after this row. Written whole, not updated in place: a store under a condition
    /// is scalarised, a store of a blend vectorises.
    next_x: Vec<f32>,
    next_y: Vec<f32>,
    x: Vec<f32>,
    y: Vec<f32>,
    /// 1 where column j's point (x[j], y[j]) is in the band and not merged: a point of the scan.
    keep: Vec<u32>,
    /// One run of kept points, packed.
    packed: Vec<Vector2<f64>>,
}

impl RowOutput {
    /// No column has a point yet.
    fn start_frame(&mut self, columns: usize) {
        for v in [
            &mut self.last_x,
            &mut self.last_y,
            &mut self.next_x,
            &mut self.next_y,
        ] {
            v.clear();
            v.resize(columns, f32::NAN);
        }
    }

    /// Appends the kept points in column order. Kept points are mostly sparse (most returns
    /// are floor, ceiling or merged), so runs of 16 columns with none are skipped whole; the
    /// others are packed by index arithmetic instead of a branch per pixel (in a frame of noisy
    /// walls which pixels are kept is as unpredictable as which merge).
    fn append_kept(&mut self, points: &mut Vec<Vector2<f64>>) {
        let n = self.keep.len();
        let (xs, ys, keep) = (&self.x[..n], &self.y[..n], &self.keep[..n]);
        self.packed.resize(16, Vector2::zeros());
        let packed = &mut self.packed[..16];
        for ((run, run_x), run_y) in keep.chunks(16).zip(xs.chunks(16)).zip(ys.chunks(16)) {
            if run.iter().sum::<u32>() == 0 {
                continue;
            }
            let mut k = 0;
            for ((&kept, &x), &y) in run.iter().zip(run_x).zip(run_y) {
                packed[k & 15] = Vector2::new(x as f64, y as f64);
                k += kept as usize;
            }
            points.extend_from_slice(&packed[..k]);
        }
    }
}

impl RowKernel {
    /// One image row through the range, band and merge tests with no branch per pixel, so that
    /// the compiler vectorises it: in a frame of walls most pixels are in the band and whether
    /// each merges is as good as random to a branch predictor. The columns of one row are
    /// independent (each merges only with its own last point), so they can go side by side.
    /// `cols` are the per-column terms, `b` the row's.
    fn row(
        &self,
        depths: &[f32],
        cols: (&[f32], &[f32], &[f32]),
        b: (f32, f32, f32),
        out: &mut RowOutput,
        c: &mut ScanCounts,
    ) {
        let n = depths.len();
        out.x.resize(n, 0.0);
        out.y.resize(n, 0.0);
        out.keep.resize(n, 0);
        let row = RowSlices {
            depths: &depths[..n],
            kx: &cols.0[..n],
            ky: &cols.1[..n],
            kz: &cols.2[..n],
            b,
            last_x: &out.last_x[..n],
            last_y: &out.last_y[..n],
            next_x: &mut out.next_x[..n],
            next_y: &mut out.next_y[..n],
            xs: &mut out.x[..n],
            ys: &mut out.y[..n],
            keep: &mut out.keep[..n],
        };
        let [valid, low, high, merged, no_return, out_of_range] = self.pixels(row);
        c.valid += valid as usize;
        c.out_of_band_low += low as usize;
        c.out_of_band_high += high as usize;
        c.merged += merged as usize;
        c.no_return += no_return as usize;
        c.out_of_range += out_of_range as usize;
        c.invalid += (n as u32 - valid - no_return - out_of_range) as usize;
        std::mem::swap(&mut out.last_x, &mut out.next_x);
        std::mem::swap(&mut out.last_y, &mut out.next_y);
    }

    /// The per-pixel loop, with AVX2's 8 lanes where the CPU has them (the build targets plain
    /// x86-64, whose SSE2 has 4). The same operations in the same order: the same bits.
    fn pixels(&self, row: RowSlices<'_>) -> [u32; 6] {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, just checked; `pixels_avx2` is `pixels_portable`
            // compiled with it.
            return unsafe { self.pixels_avx2(row) };
        }
        self.pixels_portable(row)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn pixels_avx2(&self, row: RowSlices<'_>) -> [u32; 6] {
        self.pixels_portable(row)
    }

    /// Counts of (valid, below the band, above it, merged, no return, out of range).
    #[inline(always)]
    fn pixels_portable(&self, row: RowSlices<'_>) -> [u32; 6] {
        let RowSlices {
            depths,
            kx,
            ky,
            kz,
            b,
            last_x,
            last_y,
            next_x,
            next_y,
            xs,
            ys,
            keep,
        } = row;
        let n = depths.len();
        let (kx, ky, kz, last_x, last_y) =
            (&kx[..n], &ky[..n], &kz[..n], &last_x[..n], &last_y[..n]);
        let (next_x, next_y, xs, ys, keep) = (
            &mut next_x[..n],
            &mut next_y[..n],
            &mut xs[..n],
            &mut ys[..n],
            &mut keep[..n],
        );
        let ((rmin, rmax), (lo, hi), (tx, ty, tz)) = (self.range, self.band, self.t);
        let (mut valid, mut low, mut high, mut merged, mut no_return, mut out_of_range) =
            (0u32, 0u32, 0u32, 0u32, 0u32, 0u32);
        for j in 0..n {
            let d = depths[j];
            // One comparison pair rejects 0, negatives, NaN and out-of-range depths alike.
            let is_valid = (d >= rmin) & (d <= rmax);
            let z = d * (kz[j] + b.2) + tz;
            let (below, above) = (z < lo, z > hi);
            let in_band = is_valid & !below & !above;
            let x = d * (kx[j] + b.0) + tx;
            let y = d * (ky[j] + b.1) + ty;
            // Strictly within: 0 merges nothing (and NaN, no point kept yet, is never near).
            let (dx, dy) = (x - last_x[j], y - last_y[j]);
            let near = dx * dx + dy * dy < self.merge_sq;
            let kept = in_band & !near;
            next_x[j] = if kept { x } else { last_x[j] };
            next_y[j] = if kept { y } else { last_y[j] };
            (xs[j], ys[j], keep[j]) = (x, y, u32::from(kept));
            valid += u32::from(is_valid);
            low += u32::from(is_valid & below);
            high += u32::from(is_valid & !below & above);
            merged += u32::from(in_band & near);
            no_return += u32::from(!is_valid & (d == 0.0));
            out_of_range += u32::from(!is_valid & (d > 0.0) & d.is_finite());
        }
        [valid, low, high, merged, no_return, out_of_range]
    }
}

/// One row's inputs and outputs for [`RowKernel::pixels`], all of one length.
struct RowSlices<'a> {
    depths: &'a [f32],
    kx: &'a [f32],
    ky: &'a [f32],
    kz: &'a [f32],
    b: (f32, f32, f32),
    last_x: &'a [f32],
    last_y: &'a [f32],
    next_x: &'a mut [f32],
    next_y: &'a mut [f32],
    xs: &'a mut [f32],
    ys: &'a mut [f32],
    keep: &'a mut [u32],
}

#[cfg(test)]
mod tests;
