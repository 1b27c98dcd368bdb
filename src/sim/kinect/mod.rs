//! A Kinect v1 renderer: depth, RGB (with the apriltag library's own tag bitmaps) and the
//! accelerometer, rendered through [`Scene`] only.
//!
//! # Depth model
//! For each pixel `(u, v)` the ray through the pixel centre, direction `((u - cx)/fx, (v - cy)/fy, 1)`
//! in the camera frame, meets the scene at range `r`; the stored value is the z-depth
//! `z = r / |((u - cx)/fx, (v - cy)/fy, 1)|`, valid in `[min_range, max_range]` (0 outside).
//! The Kinect measures disparity `d = f b / z` (px; `f` the depth camera's `fx`, `b` the
//! projector-camera baseline, 0.075 m), so noise and quantisation act on `d`:
//! - noise: `d' = d + N(0, sigma_d)` with `sigma_d = k f b`, which gives the depth noise
//!   `sigma_z = z^2 / (f b) * sigma_d = k z^2` (`k` = 1.4e-3 1/m by default);
//! - quantisation: `d'' = round(d' / s) s` with `s` = 1/8 px; depth steps are
//!   `dz = z^2 s / (f b)`: 2.8 mm at 1 m, 11 mm at 2 m, 46 mm at 4 m;
//! - `z' = f b / d''`.
//!
//! Missing returns: at a depth discontinuity (a 4-neighbour nearer by more than
//! `max(edge_jump_m, edge_jump_fraction * z_near)`) the farther pixel is dropped, as the Kinect's
//! projector shadow does; surfaces seen at grazing incidence (`|cos| < min_incidence_cos`) give
//! no return; and each pixel drops out at random with `dropout_probability` (independently:
//! the gaps between dropped pixels are geometric).
//!
//! With [`DepthOptions::decimation`] `k > 1` only every k-th row and column is rendered, the
//! pixels a perception at decimation k reads (see [`KinectRenderer::render_depth`]).
//!
//! Per-pixel Gaussian noise (depth and RGB) picks from a fixed table of 65536 standard normal
//! samples with uniformly random indices, four per random `u64`.
//!
//! # RGB model
//! Linear radiance `L = albedo (ambient + diffuse max(0, n . l))`, optionally fogged toward the
//! background with `exp(-fog d)`. Pixels whose centre ray, or a neighbour's, hits a tag are
//! supersampled on an `n x n` grid over the pixel footprint, each sub-ray taking the nearest bitmap
//! cell (area sampling of the crisp bitmap). Then a separable Gaussian blur (optics), exposure gain,
//! per-channel Gaussian noise (linear, fraction of full scale) and gamma encoding to 8 bits.
//! Blurring and area sampling in linear light followed by gamma encoding make black-on-white edges
//! look shifted toward the black side, as on a real camera: with the defaults the apriltag detector
//! sees 0.165 m tags slightly small and over-estimates their range by about 1-2.5% at 2-3.5 m.
//! The detector reports pixel centres at `+0.5` (apriltag's convention), the calibration at integers.
//!
//! # Accelerometer
//! Specific force `f = R_wc^T (a_walker + (0, 0, g))`, `g` = 9.80665 m/s^2, plus
//! `N(0, accel_noise_sigma)` per axis: (0, -g, 0) for a level camera at rest.

mod rgb;
pub mod test_scenes;

use crate::config::{CameraMount, DepthCamera, KinectCalibration, PinholeIntrinsics};
use crate::geometry::{pose3_from_pose2, Pose2, Pose3, GRAVITY_M_PER_S2};
use crate::landmarks::{tag_bitmap, TagBitmap, TagFamily};
use crate::sensors::{DepthImage, RgbImage};
use crate::sim::scene::{Scene, SceneHit};
use nalgebra::{Point3, Vector3};
use rand::Rng;
use rand_distr::StandardNormal;
use std::collections::HashMap;
use std::sync::{Arc, RwLock};

/// The largest [`DepthOptions::decimation`].
pub const MAX_DEPTH_DECIMATION: u32 = 64;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KinectError {
    #[error("invalid {camera} intrinsics: {reason}")]
    BadIntrinsics {
        camera: &'static str,
        reason: &'static str,
    },
    #[error("render option {name} = {value} is invalid: expected {expected}")]
    BadOption {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
}

/// Knobs of the depth model (see the module documentation for the formulas).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthOptions {
    /// `k` in `sigma_z = k z^2`, 1/m; 0 turns the noise off.
    pub noise_coeff_per_m: f64,
    /// Quantise the disparity to `disparity_step_px`.
    pub quantize: bool,
    pub baseline_m: f64,
    pub disparity_step_px: f64,
    /// A pixel is dropped when a 4-neighbour is nearer by more than
    /// `max(edge_jump_m, edge_jump_fraction * z_near)`; `edge_jump_m` = infinity turns it off.
    pub edge_jump_m: f64,
    pub edge_jump_fraction: f64,
    /// No return when `|cos(incidence)|` is below this.
    pub min_incidence_cos: f64,
    /// Probability that a pixel drops out at random.
    pub dropout_probability: f64,
    /// Ray-cast only every `decimation`-th row and column, starting at row 0 and column 0: the
    /// very pixels [`crate::perception::DepthProjector`] (and so the
    /// [`crate::perception::ObstacleExtractor`]) reads at the same decimation. Every other pixel
    /// is left 0.0 ("no return") and the image keeps its full size, so everything downstream
    /// (perception, datasets) is unchanged. 1 (the default) renders every pixel.
    ///
    /// It exists for closed-loop trials: a braking pipeline that samples every k-th pixel
    /// never looks at the rest, and casting only its pixels makes a frame nearly k^2 times
    /// cheaper (about 12x at k = 4 on the obstacle course). See [`KinectRenderer::render_depth`] for how the effects that read neighbours
    /// (the edge drops) are kept.
    pub decimation: u32,
}

impl Default for DepthOptions {
    fn default() -> Self {
        DepthOptions {
            noise_coeff_per_m: 1.4e-3,
            quantize: true,
            baseline_m: 0.075,
            disparity_step_px: 0.125,
            edge_jump_m: 0.05,
            edge_jump_fraction: 0.03,
            min_incidence_cos: 0.05,
            dropout_probability: 0.002,
            decimation: 1,
        }
    }
}

impl DepthOptions {
    /// Geometry only: no noise, no quantisation, no random dropout (edges and grazing rays still drop).
    pub fn noiseless() -> Self {
        DepthOptions {
            noise_coeff_per_m: 0.0,
            quantize: false,
            dropout_probability: 0.0,
            ..DepthOptions::default()
        }
    }
}

/// Knobs of the RGB model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RgbOptions {
    /// Sub-samples per axis where a pixel's footprint touches a tag (1 = point sampling).
    pub supersampling: u32,
    /// Direction toward the (infinitely far) light, world frame; need not be unit.
    pub light_towards_world: Vector3<f64>,
    pub ambient: f32,
    pub diffuse: f32,
    /// Reflectance of a tag's black ink (the paper's is the hit's albedo).
    pub tag_black_albedo: f32,
    /// Linear radiance where no surface is within `max_distance_m`, and the fog's radiance.
    pub background: f32,
    pub max_distance_m: f64,
    /// Fog density, 1/m; 0 turns it off.
    pub fog_per_m: f32,
    /// Gaussian blur sigma in pixels; 0 turns it off.
    pub blur_sigma_px: f32,
    /// Per-channel Gaussian noise sigma in linear units (1 = full scale); 0 turns it off.
    pub noise_sigma: f32,
    /// Exposure gain on linear radiance.
    pub gain: f32,
    /// Encoding gamma (output = linear^(1/gamma)).
    pub gamma: f32,
    /// Per-channel colour of the light (a grey world otherwise).
    pub tint: [f32; 3],
}

impl Default for RgbOptions {
    fn default() -> Self {
        RgbOptions {
            supersampling: 4,
            light_towards_world: Vector3::new(-0.4, 0.3, 0.85),
            ambient: 0.55,
            diffuse: 0.45,
            tag_black_albedo: 0.05,
            background: 0.25,
            max_distance_m: 25.0,
            fog_per_m: 0.01,
            blur_sigma_px: 0.6,
            noise_sigma: 0.012,
            gain: 1.0,
            gamma: 2.2,
            tint: [1.0, 0.97, 0.92],
        }
    }
}

impl RgbOptions {
    /// No blur, no noise, no fog: a crisp (still anti-aliased) image.
    pub fn noiseless() -> Self {
        RgbOptions {
            blur_sigma_px: 0.0,
            noise_sigma: 0.0,
            fog_per_m: 0.0,
            ..RgbOptions::default()
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderOptions {
    pub depth: DepthOptions,
    pub rgb: RgbOptions,
    /// Accelerometer noise per axis, m/s^2.
    pub accel_noise_sigma: f64,
    /// Where the RGB camera sits relative to the depth camera (identity: the same mount).
    pub depth_camera_from_rgb_camera: Pose3,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            depth: DepthOptions::default(),
            rgb: RgbOptions::default(),
            accel_noise_sigma: 0.02,
            depth_camera_from_rgb_camera: Pose3::identity(),
        }
    }
}

impl RenderOptions {
    pub fn noiseless() -> Self {
        RenderOptions {
            depth: DepthOptions::noiseless(),
            rgb: RgbOptions::noiseless(),
            accel_noise_sigma: 0.0,
            depth_camera_from_rgb_camera: Pose3::identity(),
        }
    }

    fn validate(&self) -> Result<(), KinectError> {
        let check = |ok: bool, name: &'static str, value: f64, expected: &'static str| {
            if ok {
                Ok(())
            } else {
                Err(KinectError::BadOption {
                    name,
                    value,
                    expected,
                })
            }
        };
        let fin = |v: f64| v.is_finite();
        let d = &self.depth;
        check(
            fin(d.noise_coeff_per_m) && d.noise_coeff_per_m >= 0.0,
            "depth.noise_coeff_per_m",
            d.noise_coeff_per_m,
            "finite, >= 0",
        )?;
        check(
            fin(d.baseline_m) && d.baseline_m > 0.0,
            "depth.baseline_m",
            d.baseline_m,
            "finite, > 0",
        )?;
        check(
            fin(d.disparity_step_px) && d.disparity_step_px > 0.0,
            "depth.disparity_step_px",
            d.disparity_step_px,
            "finite, > 0",
        )?;
        check(
            d.edge_jump_m >= 0.0,
            "depth.edge_jump_m",
            d.edge_jump_m,
            ">= 0 (infinity: off)",
        )?;
        check(
            fin(d.edge_jump_fraction) && d.edge_jump_fraction >= 0.0,
            "depth.edge_jump_fraction",
            d.edge_jump_fraction,
            "finite, >= 0",
        )?;
        check(
            (0.0..=1.0).contains(&d.min_incidence_cos),
            "depth.min_incidence_cos",
            d.min_incidence_cos,
            "in [0, 1]",
        )?;
        check(
            (0.0..=1.0).contains(&d.dropout_probability),
            "depth.dropout_probability",
            d.dropout_probability,
            "in [0, 1]",
        )?;
        check(
            (1..=MAX_DEPTH_DECIMATION).contains(&d.decimation),
            "depth.decimation",
            d.decimation as f64,
            "in [1, 64]",
        )?;
        let r = &self.rgb;
        check(
            (1..=16).contains(&r.supersampling),
            "rgb.supersampling",
            r.supersampling as f64,
            "in [1, 16]",
        )?;
        check(
            r.light_towards_world.iter().all(|v| v.is_finite())
                && r.light_towards_world.norm() > 1e-9,
            "rgb.light_towards_world",
            r.light_towards_world.norm(),
            "finite, non-zero",
        )?;
        for (name, v) in [
            ("rgb.ambient", r.ambient),
            ("rgb.diffuse", r.diffuse),
            ("rgb.tag_black_albedo", r.tag_black_albedo),
            ("rgb.background", r.background),
            ("rgb.fog_per_m", r.fog_per_m),
            ("rgb.blur_sigma_px", r.blur_sigma_px),
            ("rgb.noise_sigma", r.noise_sigma),
            ("rgb.gain", r.gain),
        ] {
            check(v.is_finite() && v >= 0.0, name, v as f64, "finite, >= 0")?;
        }
        check(
            r.blur_sigma_px <= 20.0,
            "rgb.blur_sigma_px",
            r.blur_sigma_px as f64,
            "at most 20 px",
        )?;
        check(
            r.tint.iter().all(|t| t.is_finite() && *t >= 0.0),
            "rgb.tint",
            r.tint[0] as f64,
            "finite, >= 0",
        )?;
        check(
            r.gamma.is_finite() && r.gamma > 0.1,
            "rgb.gamma",
            r.gamma as f64,
            "finite, > 0.1",
        )?;
        check(
            fin(r.max_distance_m) && r.max_distance_m > 0.0,
            "rgb.max_distance_m",
            r.max_distance_m,
            "finite, > 0",
        )?;
        check(
            fin(self.accel_noise_sigma) && self.accel_noise_sigma >= 0.0,
            "accel_noise_sigma",
            self.accel_noise_sigma,
            "finite, >= 0",
        )?;
        let p = &self.depth_camera_from_rgb_camera;
        check(
            p.translation
                .vector
                .iter()
                .chain(p.rotation.coords.iter())
                .all(|v| v.is_finite()),
            "depth_camera_from_rgb_camera",
            f64::NAN,
            "a finite pose",
        )?;
        Ok(())
    }
}

fn check_intrinsics(camera: &'static str, k: &PinholeIntrinsics) -> Result<(), KinectError> {
    let bad = |reason| Err(KinectError::BadIntrinsics { camera, reason });
    if !(1..=8192).contains(&k.width_px) || !(1..=8192).contains(&k.height_px) {
        return bad("image size not in [1, 8192]");
    }
    if !(k.fx_px.is_finite() && k.fy_px.is_finite() && k.fx_px > 0.0 && k.fy_px > 0.0) {
        return bad("focal lengths must be finite and positive");
    }
    if !(k.cx_px.is_finite() && k.cy_px.is_finite()) {
        return bad("principal point must be finite");
    }
    Ok(())
}

/// Per-pixel ray generation: the world direction through pixel `(u, v)` is
/// `c0 x + c1 y + c2` with `x = (u - cx)/fx`, `y = (v - cy)/fy` (not unit).
#[derive(Debug, Clone, Copy)]
struct RayGen {
    origin: Point3<f64>,
    c0: Vector3<f64>,
    c1: Vector3<f64>,
    c2: Vector3<f64>,
    k: PinholeIntrinsics,
}

impl RayGen {
    fn new(world_from_camera: &Pose3, k: &PinholeIntrinsics) -> Self {
        let r = world_from_camera.rotation.to_rotation_matrix();
        let m = r.matrix();
        RayGen {
            origin: Point3::from(world_from_camera.translation.vector),
            c0: m.column(0).into_owned(),
            c1: m.column(1).into_owned(),
            c2: m.column(2).into_owned(),
            k: *k,
        }
    }

    /// Unit world directions through the image points `(px, py)` for each `py` of `pys`
    /// (pixel centres at integers), and the lengths `n` of their camera-frame rays `(x, y, 1)`
    /// (z-depth = range / n). All in f64 from one base `c0 x + c2`, so that for a level camera
    /// the rays of one `px` stay in one vertical plane up to rounding, which lets
    /// [`Scene::raycast_batch`] share its work between them.
    fn column(
        &self,
        px: f64,
        pys: impl IntoIterator<Item = f64>,
        dirs: &mut Vec<Vector3<f64>>,
        norms: &mut Vec<f64>,
    ) {
        let x = (px - self.k.cx_px) / self.k.fx_px;
        let base = self.c0 * x + self.c2;
        let inv_fy = 1.0 / self.k.fy_px;
        dirs.clear();
        norms.clear();
        for py in pys {
            let y = (py - self.k.cy_px) * inv_fy;
            let n = (x * x + y * y + 1.0).sqrt();
            dirs.push((base + self.c1 * y) * n.recip());
            norms.push(n);
        }
    }

    /// The largest ray length `n` of image column `u` (at its top or bottom pixel), computed as
    /// [`RayGen::column`] does, so equal to the maximum over the column's `norms`.
    fn column_max_norm(&self, u: usize) -> f64 {
        let x = (u as f64 - self.k.cx_px) / self.k.fx_px;
        let inv_fy = 1.0 / self.k.fy_px;
        let bottom = self.k.height_px.saturating_sub(1) as f64;
        [0.0, bottom].iter().fold(1.0f64, |a, &py| {
            let y = (py - self.k.cy_px) * inv_fy;
            a.max((x * x + y * y + 1.0).sqrt())
        })
    }

    /// [`RayGen::column`] through the pixel centres of image column `u`.
    fn pixel_column(&self, u: usize, dirs: &mut Vec<Vector3<f64>>, norms: &mut Vec<f64>) {
        let h = self.k.height_px as usize;
        self.column(u as f64, (0..h).map(|v| v as f64), dirs, norms);
    }
}

/// The z-depth of a hit within the cast limit `cast_z` (`n`: the length of the pixel's camera
/// ray `(x, y, 1)`).
#[inline]
fn hit_z(hit: &Option<SceneHit>, n: f64, cast_z: f64) -> Option<f32> {
    let hit = hit.as_ref()?;
    (hit.distance.is_finite() && hit.distance > 0.0 && hit.distance <= cast_z * n)
        .then(|| (hit.distance / n) as f32)
}

/// [`hit_z`], negative when the surface is seen at grazing incidence (no return, but it still
/// occludes); `dir` is the pixel's unit world direction.
#[inline]
fn pixel_depth(
    hit: &Option<SceneHit>,
    dir: &Vector3<f64>,
    n: f64,
    cast_z: f64,
    min_incidence_cos: f64,
) -> Option<f32> {
    let z = hit_z(hit, n, cast_z)?;
    let grazing = hit.as_ref()?.normal.dot(dir).abs() < min_incidence_cos;
    Some(if grazing { -z } else { z })
}

/// Pass 3 of the depth model: range gate, then noise and quantisation in disparity.
#[derive(Debug, Clone, Copy)]
struct DisparityModel {
    /// f b, px m.
    fb: f32,
    sigma_d: f32,
    step: f32,
    inv_step: f32,
    quantize: bool,
    lo: f32,
    hi: f32,
}

impl DisparityModel {
    /// The measured depth of a pixel with true depth `z` (0 for none; negative for a pixel
    /// dropped by an earlier pass).
    #[inline(always)]
    fn apply<R: Rng + ?Sized>(&self, z: f32, gauss: &mut Gauss<'_>, rng: &mut R) -> f32 {
        if z < self.lo || z > self.hi {
            return 0.0;
        }
        let mut d = self.fb / z;
        if self.sigma_d > 0.0 {
            d += self.sigma_d * gauss.sample(rng);
        }
        if self.quantize {
            // Round half up; a non-positive disparity gives no return below either way.
            d = ((d * self.inv_step + 0.5) as i64) as f32 * self.step;
        }
        if d > 0.0 {
            self.fb / d
        } else {
            0.0
        }
    }
}

type BitmapCache = RwLock<HashMap<(TagFamily, u32), Option<Arc<TagBitmap>>>>;

/// Renders the Kinect's streams from a [`Scene`]. Cheap to share between threads.
#[derive(Debug)]
pub struct KinectRenderer {
    depth: DepthCamera,
    rgb: PinholeIntrinsics,
    mount: CameraMount,
    options: RenderOptions,
    /// Tag bitmaps by (family, id); `None` for ids the library does not know (drawn as blank paper).
    bitmaps: BitmapCache,
    /// Linear value in [0, 1] at 4096 steps to the gamma-encoded byte.
    gamma_lut: Vec<u8>,
    /// Half of a normalised Gaussian kernel (index 0 = centre); empty without blur.
    blur_kernel: Vec<f32>,
    /// Standard normal samples (exactly zero mean, unit variance) that the per-pixel noise picks
    /// from at random, four picks per random `u64`.
    gauss_table: Vec<f32>,
}

const GAUSS_TABLE_BITS: u32 = 16;

/// A fixed set of standard normal samples, rescaled to zero mean and unit variance.
fn gauss_table() -> Vec<f32> {
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x4b49_4e45_4354);
    let mut t: Vec<f64> = (0..1usize << GAUSS_TABLE_BITS)
        .map(|_| rng.sample(StandardNormal))
        .collect();
    let n = t.len() as f64;
    let mean = t.iter().sum::<f64>() / n;
    let sd = (t.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
    t.iter_mut().for_each(|v| *v = (*v - mean) / sd);
    t.into_iter().map(|v| v as f32).collect()
}

/// Per-pixel Gaussian noise: each random `u64` gives four 16-bit indices into the sample table
/// (an order of magnitude cheaper than a ziggurat draw per pixel, and as reproducible).
pub(crate) struct Gauss<'a> {
    table: &'a [f32],
    bits: u64,
    left: u32,
}

impl<'a> Gauss<'a> {
    fn new(table: &'a [f32]) -> Self {
        Gauss {
            table,
            bits: 0,
            left: 0,
        }
    }

    #[inline(always)]
    pub(crate) fn sample<R: Rng + ?Sized>(&mut self, rng: &mut R) -> f32 {
        if self.left == 0 {
            self.bits = rng.next_u64();
            self.left = 64 / GAUSS_TABLE_BITS;
        }
        let i = (self.bits & ((1 << GAUSS_TABLE_BITS) - 1)) as usize;
        self.bits >>= GAUSS_TABLE_BITS;
        self.left -= 1;
        self.table[i]
    }
}

/// Pixels skipped until the next random dropout (geometric with success probability `p`).
#[inline]
fn dropout_gap<R: Rng + ?Sized>(rng: &mut R, p: f64) -> usize {
    if p <= 0.0 {
        return usize::MAX;
    }
    let u: f64 = rng.random();
    ((1.0 - u).ln() / (1.0 - p).ln()).floor() as usize
}

const LUT_STEPS: usize = 4096;

impl KinectRenderer {
    pub fn new(
        calibration: &KinectCalibration,
        options: RenderOptions,
    ) -> Result<Self, KinectError> {
        check_intrinsics("depth", &calibration.depth.intrinsics)?;
        check_intrinsics("rgb", &calibration.rgb)?;
        let (lo, hi) = (calibration.depth.min_range_m, calibration.depth.max_range_m);
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi > lo) {
            return Err(KinectError::BadIntrinsics {
                camera: "depth",
                reason: "need 0 < min_range_m < max_range_m, finite",
            });
        }
        options.validate()?;
        let inv_gamma = 1.0 / options.rgb.gamma as f64;
        let gamma_lut = (0..LUT_STEPS)
            .map(|i| {
                let l = i as f64 / (LUT_STEPS - 1) as f64;
                (255.0 * l.powf(inv_gamma)).round().clamp(0.0, 255.0) as u8
            })
            .collect();
        let sigma = options.rgb.blur_sigma_px;
        let blur_kernel = if sigma > 0.0 {
            let radius = (3.0 * sigma).ceil().max(1.0) as usize;
            let mut k: Vec<f32> = (0..=radius)
                .map(|i| (-(i as f32).powi(2) / (2.0 * sigma * sigma)).exp())
                .collect();
            let total: f32 = k[0] + 2.0 * k[1..].iter().sum::<f32>();
            k.iter_mut().for_each(|v| *v /= total);
            k
        } else {
            Vec::new()
        };
        Ok(KinectRenderer {
            depth: calibration.depth,
            rgb: calibration.rgb,
            mount: calibration.mount,
            options,
            bitmaps: RwLock::new(HashMap::new()),
            gamma_lut,
            blur_kernel,
            gauss_table: gauss_table(),
        })
    }

    pub fn options(&self) -> &RenderOptions {
        &self.options
    }

    /// The depth camera's pose for a walker at `walker` on the floor (`world_from_walker`).
    pub fn world_from_camera(&self, world_from_walker: &Pose2) -> Pose3 {
        world_from_camera(world_from_walker, &self.mount)
    }

    /// The RGB camera's pose given the depth camera's.
    pub fn world_from_rgb_camera(&self, world_from_camera: &Pose3) -> Pose3 {
        world_from_camera * self.options.depth_camera_from_rgb_camera
    }

    /// The z-depth image seen from `world_from_camera` (0 where there is no return).
    ///
    /// With [`DepthOptions::decimation`] `k > 1` only the pixels `(u, v)` with `u % k == 0` and
    /// `v % k == 0` are rendered (the others stay 0). Each effect then acts on those pixels:
    /// - the z-depth and the grazing-incidence drop are per pixel and exact;
    /// - noise, quantisation and random dropout have the same per-pixel statistics, but the
    ///   random draws go to fewer pixels, so a noisy decimated image is not the full image's
    ///   pixels (with noise off it is, up to the scene's rounding);
    /// - the edge drop needs the 4-neighbours, which are not rendered. In each direction the
    ///   sampled neighbour `k` pixels away tells whether the adjacent pixel may be nearer by the
    ///   threshold: when it is nearer by more than half the threshold, and a plane through the
    ///   sample does not account for it with an adjacent pixel nearer by less than half the
    ///   threshold (a slanted floor is accounted for, a table top seen edge-on is not), the
    ///   adjacent pixel is cast (that ray only; it is not stored) and the full-resolution test
    ///   applied to it. At the right and bottom borders, which have no sampled neighbour, the
    ///   adjacent pixels are cast with the samples. So the drop is exact wherever the nearer
    ///   surface next to a sampled pixel reaches on to the next sampled pixel. A nearer
    ///   feature narrower than `k` pixels (a chair leg between two samples), or one receding by
    ///   more than half the threshold within `k` pixels, goes unnoticed: the sampled pixel
    ///   keeps a depth the full render drops. On the obstacle course with noise off this
    ///   misses none of the grid's edge drops at `k` = 2 to 7 and 2 of 62 at `k` = 10
    ///   (`tests/sim_render.rs`).
    pub fn render_depth<S: Scene, R: Rng + ?Sized>(
        &self,
        scene: &S,
        world_from_camera: &Pose3,
        rng: &mut R,
    ) -> DepthImage {
        if self.options.depth.decimation > 1 {
            return self.render_depth_sparse(scene, world_from_camera, rng);
        }
        let k = self.depth.intrinsics;
        let (w, h) = (k.width_px as usize, k.height_px as usize);
        let o = &self.options.depth;
        let mut img = DepthImage::new(w, h);
        let rays = RayGen::new(world_from_camera, &k);
        // Cast a bit beyond the range so that edges against too-far surfaces are still seen.
        let cast_z = self.depth.max_range_m * 1.25;
        // Pass 1: true z-depth; negative marks a pixel that gives no return but still occludes.
        // A column at a time (see `RayGen::column`), cast as far as its farthest pixel needs;
        // a hit beyond a pixel's own limit is no hit within it.
        let (mut dirs, mut norms) = (Vec::with_capacity(h), Vec::with_capacity(h));
        let mut hits = vec![None; h];
        for u in 0..w {
            rays.pixel_column(u, &mut dirs, &mut norms);
            let n_max = norms.iter().fold(1.0f64, |a, &b| a.max(b));
            scene.raycast_batch_geometry(&rays.origin, &dirs, cast_z * n_max, &mut hits);
            for (v, hit) in hits.iter().enumerate() {
                if let Some(z) = pixel_depth(hit, &dirs[v], norms[v], cast_z, o.min_incidence_cos) {
                    img.metres[v * w + u] = z;
                }
            }
        }
        // Pass 2: drop the farther side of depth discontinuities (in place; neighbours read |z|).
        if o.edge_jump_m.is_finite() {
            let m = &mut img.metres;
            for v in 0..h {
                for u in 0..w {
                    let i = v * w + u;
                    let z = m[i].abs();
                    if z == 0.0 {
                        continue;
                    }
                    let mut near = f32::INFINITY;
                    let mut consider = |j: usize| {
                        let zj = m[j].abs();
                        if zj > 0.0 && zj < near {
                            near = zj;
                        }
                    };
                    if u > 0 {
                        consider(i - 1);
                    }
                    if u + 1 < w {
                        consider(i + 1);
                    }
                    if v > 0 {
                        consider(i - w);
                    }
                    if v + 1 < h {
                        consider(i + w);
                    }
                    let threshold = (o.edge_jump_m as f32).max(o.edge_jump_fraction as f32 * near);
                    if z - near > threshold {
                        m[i] = -z;
                    }
                }
            }
        }
        // Pass 3: range gate, noise and quantisation in disparity, random dropout.
        let model = self.disparity_model();
        let mut gauss = self.gauss();
        for z in img.metres.iter_mut() {
            *z = model.apply(*z, &mut gauss, rng);
        }
        let p = o.dropout_probability;
        let mut i = dropout_gap(rng, p);
        while i < img.metres.len() {
            img.metres[i] = 0.0;
            i = i.saturating_add(1).saturating_add(dropout_gap(rng, p));
        }
        img
    }

    /// [`Self::render_depth`] at `decimation > 1`: the same three passes over the sampled
    /// pixels only, with the edge test as documented there.
    fn render_depth_sparse<S: Scene, R: Rng + ?Sized>(
        &self,
        scene: &S,
        world_from_camera: &Pose3,
        rng: &mut R,
    ) -> DepthImage {
        let k = self.depth.intrinsics;
        let (w, h) = (k.width_px as usize, k.height_px as usize);
        let o = &self.options.depth;
        let step = o.decimation as usize;
        let mut img = DepthImage::new(w, h);
        let rays = RayGen::new(world_from_camera, &k);
        let cast_z = self.depth.max_range_m * 1.25;
        let cols: Vec<usize> = (0..w).step_by(step).collect();
        let rows: Vec<usize> = (0..h).step_by(step).collect();
        let (mut dirs, mut norms) = (Vec::with_capacity(h), Vec::with_capacity(h));
        let mut hits = Vec::new();
        // Pass 1: the sampled pixels of every sampled column, cast as far as the full column
        // would be (so that the scene sees the same batch limit as at full resolution). For
        // the edge test, also the pixels just below the last sampled row and just right of the
        // last sampled column when those exist (they have no sampled neighbour on that side).
        let edges = o.edge_jump_m.is_finite();
        let below = rows.last().map(|&v| v + 1).filter(|&v| edges && v < h);
        let right = cols.last().map(|&u| u + 1).filter(|&u| edges && u < w);
        let mut below_last = vec![0.0f32; cols.len()];
        let mut right_of_last = vec![0.0f32; rows.len()];
        let mut pys: Vec<f64> = rows
            .iter()
            .map(|&v| v as f64)
            .chain(below.map(|v| v as f64))
            .collect();
        // The sampled |z| as a compact grid (row-major, `nc` per row) for the edge test.
        let (nr, nc) = (rows.len(), cols.len());
        let mut grid = vec![0.0f32; if edges { nr * nc } else { 0 }];
        hits.resize(pys.len(), None);
        for (c, &u) in cols.iter().enumerate() {
            let n_max = rays.column_max_norm(u);
            rays.column(u as f64, pys.iter().copied(), &mut dirs, &mut norms);
            scene.raycast_batch_geometry(&rays.origin, &dirs, cast_z * n_max, &mut hits);
            for (r, &v) in rows.iter().enumerate() {
                if let Some(z) =
                    pixel_depth(&hits[r], &dirs[r], norms[r], cast_z, o.min_incidence_cos)
                {
                    img.metres[v * w + u] = z;
                    if edges {
                        grid[r * nc + c] = z.abs();
                    }
                }
            }
            if below.is_some() {
                let r = rows.len();
                below_last[c] = hit_z(&hits[r], norms[r], cast_z).unwrap_or(0.0);
            }
        }
        if let Some(u) = right {
            pys.truncate(rows.len());
            hits.truncate(rows.len());
            rays.column(u as f64, pys.iter().copied(), &mut dirs, &mut norms);
            let n_max = rays.column_max_norm(u);
            scene.raycast_batch_geometry(&rays.origin, &dirs, cast_z * n_max, &mut hits);
            for (r, z) in right_of_last.iter_mut().enumerate() {
                *z = hit_z(&hits[r], norms[r], cast_z).unwrap_or(0.0);
            }
        }
        // Pass 2: edge drops. A pixel is dropped when any one neighbour is nearer by more than
        // the threshold computed from that neighbour (the same as testing the nearest one).
        // Where the adjacent pixel is known (the borders above) the test is applied at once;
        // elsewhere the suspect (adjacent pixel, sample) pairs are collected, their adjacent
        // pixels cast a column at a time, and the test applied to them.
        if edges {
            let (e, f) = (o.edge_jump_m as f32, o.edge_jump_fraction as f32);
            let drops = |z: f32, near: f32| near > 0.0 && z - near > e.max(f * near);
            // Suspect: the sampled neighbour `zk` (k pixels away) is nearer by more than half
            // the threshold, unless the sample lies on a plane through it and the opposite
            // sampled neighbour along which the adjacent pixel is not nearer by half the
            // threshold either. A plane's disparity q = 1/z is linear across the image: the
            // plane through the opposite neighbour (q_o) and the sample (q) puts the neighbour
            // at p = 2 q - q_o (the plane test: `zk` within half the threshold of 1/p) and the
            // adjacent pixel at q_1 = q + (q_k - q) / k. So a slanted floor or wall is not
            // suspect, a table top seen edge-on (its depth changing by the threshold from one
            // row to the next) is, and so is a surface that bends at the sample or lacks an
            // opposite neighbour (image border, no return). The tests are multiplied out so
            // that they need no division. `j`, `o`: grid indices of the neighbour and of the
            // opposite neighbour (if any).
            let disparity: Vec<f32> = grid
                .iter()
                .map(|&z| if z > 0.0 { 1.0 / z } else { 0.0 })
                .collect();
            let inv_k = 1.0 / step as f32;
            let half = |near: f32| 0.5 * e.max(f * near);
            let suspect = |z: f32, q: f32, j: usize, o: Option<usize>| {
                let zk = grid[j];
                if !(zk > 0.0 && z - zk > half(zk)) {
                    return false;
                }
                let Some(o) = o.filter(|&o| grid[o] > 0.0) else {
                    return true;
                };
                let qk = disparity[j];
                let p = 2.0 * q - disparity[o];
                // |zk - 1/p| <= half(zk), times qk p > 0.
                let planar = p > 0.0 && (p - qk).abs() <= half(zk) * qk * p;
                // z - z1 > half(z1) with z1 = 1/q1, times q1 > 0.
                let q1 = q + (qk - q) * inv_k;
                !planar || z * q1 - 1.0 > 0.5 * (e * q1).max(f)
            };
            let m = &mut img.metres;
            // (column, row, sampled pixel index)
            let mut wanted: Vec<(u32, u32, u32)> = Vec::new();
            for (r, &v) in rows.iter().enumerate() {
                for (c, &u) in cols.iter().enumerate() {
                    let g = r * nc + c;
                    let z = grid[g];
                    if z == 0.0 {
                        continue;
                    }
                    let q = disparity[g];
                    let i = v * w + u;
                    let (uu, vv, ii) = (u as u32, v as u32, i as u32);
                    let (has_l, has_r) = (c > 0, c + 1 < nc);
                    let (has_u, has_d) = (r > 0, r + 1 < nr);
                    let mut dropped = false;
                    // Left and up: u and v are multiples of the step, so an adjacent pixel on
                    // that side implies a sampled neighbour.
                    if has_l && suspect(z, q, g - 1, has_r.then(|| g + 1)) {
                        wanted.push((uu - 1, vv, ii));
                    }
                    if has_r {
                        if suspect(z, q, g + 1, has_l.then(|| g - 1)) {
                            wanted.push((uu + 1, vv, ii));
                        }
                    } else if right.is_some() {
                        dropped |= drops(z, right_of_last[r]);
                    }
                    if has_u && suspect(z, q, g - nc, has_d.then(|| g + nc)) {
                        wanted.push((uu, vv - 1, ii));
                    }
                    if has_d {
                        if suspect(z, q, g + nc, has_u.then(|| g - nc)) {
                            wanted.push((uu, vv + 1, ii));
                        }
                    } else if below.is_some() {
                        dropped |= drops(z, below_last[c]);
                    }
                    if dropped {
                        m[i] = -z;
                    }
                }
            }
            wanted.sort_unstable();
            for group in wanted.chunk_by(|a, b| a.0 == b.0) {
                let u = group[0].0 as usize;
                let n_max = rays.column_max_norm(u);
                rays.column(
                    u as f64,
                    group.iter().map(|r| r.1 as f64),
                    &mut dirs,
                    &mut norms,
                );
                hits.resize(group.len(), None);
                scene.raycast_batch_geometry(&rays.origin, &dirs, cast_z * n_max, &mut hits);
                for ((r, hit), &n) in group.iter().zip(&hits).zip(&norms) {
                    // Grazing or not, a neighbour occludes by its |z|.
                    let near = hit_z(hit, n, cast_z).unwrap_or(0.0);
                    let i = r.2 as usize;
                    let z = m[i].abs();
                    if drops(z, near) {
                        m[i] = -z;
                    }
                }
            }
        }
        // Pass 3: as at full resolution, over the sampled pixels in row-major order.
        let model = self.disparity_model();
        let mut gauss = self.gauss();
        let m = &mut img.metres;
        for &v in &rows {
            for &u in &cols {
                let i = v * w + u;
                m[i] = model.apply(m[i], &mut gauss, rng);
            }
        }
        let p = o.dropout_probability;
        let (nc, n) = (cols.len(), cols.len() * rows.len());
        let mut s = dropout_gap(rng, p);
        while s < n {
            m[rows[s / nc] * w + cols[s % nc]] = 0.0;
            s = s.saturating_add(1).saturating_add(dropout_gap(rng, p));
        }
        img
    }

    /// The range gate, noise and quantisation of pass 3 (see the module documentation).
    fn disparity_model(&self) -> DisparityModel {
        let o = &self.options.depth;
        let fb = (self.depth.intrinsics.fx_px * o.baseline_m) as f32;
        DisparityModel {
            fb,
            sigma_d: o.noise_coeff_per_m as f32 * fb,
            step: o.disparity_step_px as f32,
            inv_step: 1.0 / o.disparity_step_px as f32,
            quantize: o.quantize,
            lo: self.depth.min_range_m as f32,
            hi: self.depth.max_range_m as f32,
        }
    }

    /// The RGB image seen from `world_from_rgb_camera`.
    pub fn render_rgb<S: Scene, R: Rng + ?Sized>(
        &self,
        scene: &S,
        world_from_rgb_camera: &Pose3,
        rng: &mut R,
    ) -> RgbImage {
        rgb::render(self, scene, world_from_rgb_camera, rng)
    }

    /// Specific force measured in the camera frame (z forward, x right, y down), m/s^2, for a
    /// camera at `world_from_camera` on a body accelerating at `walker_accel_world` (world frame).
    pub fn accelerometer<R: Rng + ?Sized>(
        &self,
        world_from_camera: &Pose3,
        walker_accel_world: &Vector3<f64>,
        rng: &mut R,
    ) -> Vector3<f64> {
        let f_world = walker_accel_world + Vector3::new(0.0, 0.0, GRAVITY_M_PER_S2);
        let mut f = world_from_camera.rotation.inverse() * f_world;
        let s = self.options.accel_noise_sigma;
        if s > 0.0 {
            for c in f.iter_mut() {
                let e: f64 = rng.sample(StandardNormal);
                *c += s * e;
            }
        }
        f
    }

    pub(crate) fn gauss(&self) -> Gauss<'_> {
        Gauss::new(&self.gauss_table)
    }

    /// The bitmap of a tag, from the cache or the library; `None` for an unknown id.
    fn bitmap(&self, family: TagFamily, id: u32) -> Option<Arc<TagBitmap>> {
        let key = (family, id);
        if let Some(b) = self
            .bitmaps
            .read()
            .unwrap_or_else(|e| e.into_inner())
            .get(&key)
        {
            return b.clone();
        }
        let b = tag_bitmap(family, id).ok().map(Arc::new);
        self.bitmaps
            .write()
            .unwrap_or_else(|e| e.into_inner())
            .insert(key, b.clone());
        b
    }
}

/// The depth camera's pose for a walker at `world_from_walker` with the Kinect on `mount`.
pub fn world_from_camera(world_from_walker: &Pose2, mount: &CameraMount) -> Pose3 {
    pose3_from_pose2(world_from_walker) * mount.walker_from_camera()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn table_noise_is_standard_normal() {
        let table = gauss_table();
        let mut g = Gauss::new(&table);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let s: Vec<f64> = (0..200_000).map(|_| g.sample(&mut rng) as f64).collect();
        let n = s.len() as f64;
        let mean = s.iter().sum::<f64>() / n;
        let var = s.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
        let beyond2 = s.iter().filter(|v| v.abs() > 2.0).count() as f64 / n;
        assert!(
            mean.abs() < 0.01 && (var - 1.0).abs() < 0.02,
            "{mean} {var}"
        );
        assert!((beyond2 - 0.0455).abs() < 0.003, "{beyond2}");
    }

    #[test]
    fn dropout_gaps_are_geometric() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let p = 0.01;
        let gaps: Vec<usize> = (0..20_000).map(|_| dropout_gap(&mut rng, p)).collect();
        let mean = gaps.iter().sum::<usize>() as f64 / gaps.len() as f64;
        assert!((mean - (1.0 - p) / p).abs() < 3.0, "{mean}");
        assert_eq!(dropout_gap(&mut rng, 0.0), usize::MAX);
        assert_eq!(dropout_gap(&mut rng, 1.0), 0);
    }

    #[test]
    fn column_max_norm_is_the_columns_largest_norm() {
        let k = crate::config::Calibration::builtin()
            .kinect
            .depth
            .intrinsics;
        let pose = Pose3::identity();
        let rays = RayGen::new(&pose, &k);
        let (mut dirs, mut norms) = (Vec::new(), Vec::new());
        for u in [0, 1, 200, 319, 320, 639] {
            rays.pixel_column(u, &mut dirs, &mut norms);
            let max = norms.iter().fold(1.0f64, |a, &b| a.max(b));
            assert_eq!(
                rays.column_max_norm(u).to_bits(),
                max.to_bits(),
                "column {u}"
            );
        }
    }

    /// Sparse rendering reproduces the full render on its grid, silhouette drops included, when
    /// the nearer object is wider than the step (here a box in front of a wall, and the floor).
    #[test]
    fn decimated_depth_matches_the_full_render_on_its_grid() {
        use test_scenes::{AxisBox, Shape, ShapeScene};
        let calib = crate::config::Calibration::builtin().kinect;
        let scene = ShapeScene::wall_at_x(3.0)
            .with(ShapeScene::floor())
            .with(Shape::Box(AxisBox {
                min: Point3::new(1.5, -0.25, 0.0),
                max: Point3::new(1.9, 0.15, 1.2),
                albedo: 0.4,
            }));
        let full_r = KinectRenderer::new(&calib, RenderOptions::noiseless()).unwrap();
        let cam = full_r.world_from_camera(&Pose2::new(0.0, 0.1, 0.05));
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let full = full_r.render_depth(&scene, &cam, &mut rng);
        let mut o = RenderOptions::noiseless();
        o.depth.edge_jump_m = f64::INFINITY;
        let bare = KinectRenderer::new(&calib, o)
            .unwrap()
            .render_depth(&scene, &cam, &mut rng);
        // Grid pixels the edge test drops.
        let mut grid_drops = 0;
        for k in 2..=9u32 {
            let mut o = RenderOptions::noiseless();
            o.depth.decimation = k;
            let sparse = KinectRenderer::new(&calib, o)
                .unwrap()
                .render_depth(&scene, &cam, &mut rng);
            let k = k as usize;
            for (i, (&a, &b)) in full.metres.iter().zip(&sparse.metres).enumerate() {
                let (u, v) = (i % full.width, i / full.width);
                if u % k == 0 && v % k == 0 {
                    assert_eq!(a.to_bits(), b.to_bits(), "k {k} pixel ({u}, {v})");
                    grid_drops += (a == 0.0 && bare.metres[i] > 0.0) as usize;
                } else {
                    assert_eq!(b, 0.0, "k {k} pixel ({u}, {v}) is off the grid");
                }
            }
        }
        assert!(
            grid_drops > 10,
            "the silhouette drops are exercised: {grid_drops}"
        );
    }
}
