//! Back-projection of a depth image through the pinhole model.

use super::{PerceptionError, ScanCounts};
use crate::config::DepthCamera;
use crate::sensors::DepthImage;
use nalgebra::Point3;

/// What happened to the sampled pixels of one [`DepthProjector::points_camera`] call. Every
/// sampled pixel lands in exactly one of `valid`, `no_return`, `invalid`, `out_of_range`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ProjectionCounts {
    pub sampled: usize,
    pub valid: usize,
    /// Depth exactly 0 (the Kinect's "no return").
    pub no_return: usize,
    /// NaN, infinite or negative depth.
    pub invalid: usize,
    /// Finite positive depth outside `[min_range_m, max_range_m]`.
    pub out_of_range: usize,
}

/// Turns depth pixels into camera-frame points (z forward, x right, y down, metres).
///
/// The Kinect reports depth as the z coordinate (not the range along the ray), so pixel (u, v)
/// with depth d is the point d * ((u - cx) / fx, (v - cy) / fy, 1). The ray of a pixel is the
/// product of a column term and a row term, so the per-pixel rays are precomputed as two tables
/// (one entry per kept column, one per kept row): the same rays as a full per-pixel table, in
/// 2 KB instead of 3.6 MB, which keeps the hot loop in L1 cache.
#[derive(Debug, Clone)]
pub struct DepthProjector {
    pub(crate) width: usize,
    pub(crate) height: usize,
    pub(crate) decimation: usize,
    /// (u - cx) / fx of every kept column u.
    pub(crate) ray_x: Vec<f32>,
    /// (v - cy) / fy of every kept row v.
    pub(crate) ray_y: Vec<f32>,
    /// Kept columns and rows, as pixel indices (u and v * width).
    pub(crate) cols: Vec<usize>,
    pub(crate) rows: Vec<usize>,
    pub(crate) min_range_m: f32,
    pub(crate) max_range_m: f32,
}

impl DepthProjector {
    /// Keeps every `decimation`-th row and column, starting at the first (1 = full resolution).
    pub fn new(camera: &DepthCamera, decimation: u32) -> Result<Self, PerceptionError> {
        let k = camera.intrinsics;
        if decimation == 0 {
            return Err(PerceptionError::Config {
                name: "decimation",
                message: "must be at least 1".into(),
            });
        }
        let ok = |x: f64| x.is_finite() && x > 0.0;
        if !(ok(k.fx_px) && ok(k.fy_px) && k.cx_px.is_finite() && k.cy_px.is_finite()) {
            return Err(PerceptionError::Config {
                name: "intrinsics",
                message: format!("need finite fx, fy > 0 and cx, cy, got {k:?}"),
            });
        }
        let (lo, hi) = (camera.min_range_m, camera.max_range_m);
        if !(lo >= 0.0 && lo < hi && !hi.is_nan()) {
            return Err(PerceptionError::Config {
                name: "min_range_m/max_range_m",
                message: format!("need 0 <= min < max, got [{lo}, {hi}]"),
            });
        }
        let (width, height) = (k.width_px as usize, k.height_px as usize);
        let step = decimation as usize;
        let cols: Vec<usize> = (0..width).step_by(step).collect();
        let rows: Vec<usize> = (0..height).step_by(step).map(|v| v * width).collect();
        let ray_x = cols
            .iter()
            .map(|&u| ((u as f64 - k.cx_px) / k.fx_px) as f32)
            .collect();
        let ray_y = (0..height)
            .step_by(step)
            .map(|v| ((v as f64 - k.cy_px) / k.fy_px) as f32)
            .collect();
        Ok(DepthProjector {
            width,
            height,
            decimation: step,
            ray_x,
            ray_y,
            cols,
            rows,
            // A depth at the limit counts as in range; f32 rounding of the limits is far below
            // the Kinect's millimetre quantisation. The lower limit stays above 0 so that a
            // calibration with min_range_m = 0 still treats 0 as "no return".
            min_range_m: (lo as f32).max(f32::MIN_POSITIVE),
            max_range_m: hi as f32,
        })
    }

    pub fn width(&self) -> usize {
        self.width
    }
    pub fn height(&self) -> usize {
        self.height
    }
    pub fn decimation(&self) -> usize {
        self.decimation
    }
    /// Pixels visited per frame.
    pub fn sampled_pixels(&self) -> usize {
        self.cols.len() * self.rows.len()
    }

    /// The image must have the calibrated size, and its buffer must match its claimed size
    /// (the fields are public, so a caller can build an inconsistent one).
    pub fn check(&self, image: &DepthImage) -> Result<(), PerceptionError> {
        if image.width != self.width || image.height != self.height {
            return Err(PerceptionError::ImageSize {
                width: self.width,
                height: self.height,
                found_width: image.width,
                found_height: image.height,
            });
        }
        if image.metres.len() != image.width * image.height {
            return Err(PerceptionError::BufferLength {
                width: image.width,
                height: image.height,
                len: image.metres.len(),
            });
        }
        Ok(())
    }

    /// Camera-frame points of every valid sampled pixel, appended to `out` after clearing it
    /// (reuse `out` between frames to avoid allocating).
    pub fn points_camera(
        &self,
        image: &DepthImage,
        out: &mut Vec<Point3<f32>>,
    ) -> Result<ProjectionCounts, PerceptionError> {
        self.check(image)?;
        out.clear();
        out.reserve(self.sampled_pixels());
        let mut c = ScanCounts::default();
        self.for_each_point(image, &mut c, |p| {
            out.push(Point3::new(p[0], p[1], p[2]));
        });
        Ok(ProjectionCounts {
            sampled: c.sampled,
            valid: c.valid,
            no_return: c.no_return,
            invalid: c.invalid,
            out_of_range: c.out_of_range,
        })
    }

    /// Calls `f` with the camera-frame point of every valid sampled pixel and tallies the
    /// pixels in `c`. The image must have passed [`Self::check`].
    #[inline]
    pub(crate) fn for_each_point<F>(&self, image: &DepthImage, c: &mut ScanCounts, mut f: F)
    where
        F: FnMut([f32; 3]),
    {
        let (lo, hi) = (self.min_range_m, self.max_range_m);
        let mut valid = 0usize;
        let (mut no_return, mut invalid, mut out_of_range) = (0usize, 0usize, 0usize);
        let px = &image.metres;
        for (&row, &ay) in self.rows.iter().zip(&self.ray_y) {
            let line = &px[row..row + self.width];
            let mut visit = |d: f32, ax: f32| {
                // One comparison pair rejects 0, negatives, NaN and out-of-range depths alike;
                // the rare rejects are classified afterwards.
                if d >= lo && d <= hi {
                    valid += 1;
                    f([d * ax, d * ay, d]);
                } else if d == 0.0 {
                    no_return += 1;
                } else if d.is_finite() && d > 0.0 {
                    out_of_range += 1;
                } else {
                    invalid += 1;
                }
            };
            if self.decimation == 1 {
                for (&d, &ax) in line.iter().zip(&self.ray_x) {
                    visit(d, ax);
                }
            } else {
                for (&u, &ax) in self.cols.iter().zip(&self.ray_x) {
                    visit(line[u], ax);
                }
            }
        }
        c.sampled += self.sampled_pixels();
        c.valid += valid;
        c.no_return += no_return;
        c.invalid += invalid;
        c.out_of_range += out_of_range;
    }
}
