//! The apriltag library's detector behind a safe, `Send` interface: grey images in, detections
//! (with the library's own pose estimate and its error) out.
//!
//! Pixel coordinates are the library's: pixel `(i, j)` covers `[i, i + 1) x [j, j + 1)`, so its
//! centre is at `(i + 0.5, j + 0.5)`. The calibration puts pixel centres at integers, so the
//! pose estimate is given `cx + 0.5`, `cy + 0.5`.

use super::LandmarkError;
use crate::config::{LandmarkConfig, PinholeIntrinsics, Validator, TAG_FAMILIES};
use crate::geometry::Pose3;
use crate::sensors::RgbImage;
use apriltag_sys as sys;
use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::ser::SerializeStruct;
use serde::Serialize;
use std::os::raw::c_int;
use std::path::Path;

/// Smaller images are refused before they reach the C library (its quad search and decimation
/// are not meant for a handful of pixels, and a tag needs more than that anyway).
pub const MIN_IMAGE_SIDE_PX: usize = 16;

/// Iterations of the library's orthogonal-iteration pose refinement (what its
/// `estimate_tag_pose` uses).
const POSE_ITERATIONS: usize = 50;

/// A borrowed 8-bit grey image; row `y` starts at `y * stride`. Checked on construction so the
/// detector never reads past the slice.
#[derive(Debug, Clone, Copy)]
pub struct GrayView<'a> {
    width: usize,
    height: usize,
    stride: usize,
    data: &'a [u8],
}

impl<'a> GrayView<'a> {
    pub fn new(
        width: usize,
        height: usize,
        stride: usize,
        data: &'a [u8],
    ) -> Result<Self, LandmarkError> {
        let bad = |reason: String| Err(LandmarkError::BadImage { reason });
        if width < MIN_IMAGE_SIDE_PX || height < MIN_IMAGE_SIDE_PX {
            return bad(format!(
                "{width} x {height} px is smaller than {MIN_IMAGE_SIDE_PX} x {MIN_IMAGE_SIDE_PX}"
            ));
        }
        if width > i32::MAX as usize || height > i32::MAX as usize || stride > i32::MAX as usize {
            return bad(format!(
                "{width} x {height} px (stride {stride}) is too large"
            ));
        }
        if stride < width {
            return bad(format!("stride {stride} is less than the width {width}"));
        }
        let needed = stride
            .checked_mul(height - 1)
            .and_then(|n| n.checked_add(width));
        match needed {
            Some(n) if data.len() >= n => Ok(GrayView {
                width,
                height,
                stride,
                data,
            }),
            _ => bad(format!(
                "{} bytes for {width} x {height} px with stride {stride}",
                data.len()
            )),
        }
    }

    pub fn width(&self) -> usize {
        self.width
    }

    pub fn height(&self) -> usize {
        self.height
    }

    pub fn stride(&self) -> usize {
        self.stride
    }

    /// The `width` pixels of row `y`. Panics unless `y < height`.
    pub fn row(&self, y: usize) -> &'a [u8] {
        &self.data[y * self.stride..y * self.stride + self.width]
    }

    /// The rectangle `region` of this image, sharing its pixels (no copy). Refused when it does
    /// not lie inside the image or is smaller than [`MIN_IMAGE_SIDE_PX`].
    pub fn sub(&self, region: &Region) -> Result<GrayView<'a>, LandmarkError> {
        region.check_inside(self.width, self.height)?;
        let start = region.y * self.stride + region.x;
        GrayView::new(
            region.width,
            region.height,
            self.stride,
            &self.data[start..],
        )
    }
}

/// A rectangle of an image searched for tags at its own quad decimation (pixels `x..x + width`,
/// `y..y + height`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Region {
    pub x: usize,
    pub y: usize,
    pub width: usize,
    pub height: usize,
    /// The library's `quad_decimate` for this region (1 = full resolution).
    pub decimation: f32,
}

impl Region {
    /// The whole of a `width` x `height` image.
    pub fn whole(width: usize, height: usize, decimation: f32) -> Region {
        Region {
            x: 0,
            y: 0,
            width,
            height,
            decimation,
        }
    }

    pub fn area(&self) -> usize {
        self.width * self.height
    }

    /// Refuses a region that does not lie inside a `width` x `height` image.
    pub fn check_inside(&self, width: usize, height: usize) -> Result<(), LandmarkError> {
        let fits = |start: usize, len: usize, total: usize| {
            start.checked_add(len).is_some_and(|end| end <= total)
        };
        if fits(self.x, self.width, width) && fits(self.y, self.height, height) {
            return Ok(());
        }
        Err(LandmarkError::BadImage {
            reason: format!(
                "region {} x {} px at ({}, {}) is not inside the {} x {} px image",
                self.width, self.height, self.x, self.y, width, height
            ),
        })
    }
}

/// An owned 8-bit grey image, rows packed (stride = width).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct GrayImage {
    pub width: usize,
    pub height: usize,
    pub data: Vec<u8>,
}

impl GrayImage {
    pub fn view(&self) -> Result<GrayView<'_>, LandmarkError> {
        GrayView::new(self.width, self.height, self.width, &self.data)
    }
}

/// BT.601 luma in integers, `(77 R + 150 G + 29 B + 128) >> 8` (the weights sum to 256, so white
/// stays 255). Refuses an image whose data does not hold `width * height` pixels.
pub fn rgb_to_gray(rgb: &RgbImage) -> Result<GrayImage, LandmarkError> {
    let mut out = GrayImage::default();
    rgb_to_gray_into(rgb, &mut out)?;
    Ok(out)
}

/// [`rgb_to_gray`] into an existing image, reusing its allocation (one per frame otherwise).
pub fn rgb_to_gray_into(rgb: &RgbImage, out: &mut GrayImage) -> Result<(), LandmarkError> {
    let whole = Region::whole(rgb.width, rgb.height, 1.0);
    rgb_to_gray_regions_into(rgb, std::slice::from_ref(&whole), out)
}

/// [`rgb_to_gray`] of the pixels inside `regions` only, into `out` sized as the whole image
/// (its other pixels are left as they were: zero in a new image). Refuses an image whose data
/// does not hold `width * height` pixels, or a region not inside it.
pub fn rgb_to_gray_regions_into(
    rgb: &RgbImage,
    regions: &[Region],
    out: &mut GrayImage,
) -> Result<(), LandmarkError> {
    let n = rgb.width.checked_mul(rgb.height);
    let bytes = n.and_then(|n| n.checked_mul(3));
    match bytes {
        Some(b) if rgb.data.len() == b => {}
        _ => {
            return Err(LandmarkError::BadImage {
                reason: format!(
                    "{} bytes of RGB for {} x {} px (need 3 per pixel)",
                    rgb.data.len(),
                    rgb.width,
                    rgb.height
                ),
            })
        }
    }
    for r in regions {
        r.check_inside(rgb.width, rgb.height)?;
    }
    if (out.width, out.height) != (rgb.width, rgb.height) {
        out.width = rgb.width;
        out.height = rgb.height;
        out.data.clear();
        out.data.resize(rgb.width * rgb.height, 0);
    }
    let luma =
        |p: &[u8]| ((77 * p[0] as u32 + 150 * p[1] as u32 + 29 * p[2] as u32 + 128) >> 8) as u8;
    for r in regions {
        for y in r.y..r.y + r.height {
            let src = &rgb.data[3 * (y * rgb.width + r.x)..3 * (y * rgb.width + r.x + r.width)];
            let dst = &mut out.data[y * rgb.width + r.x..y * rgb.width + r.x + r.width];
            for (d, p) in dst.iter_mut().zip(src.chunks_exact(3)) {
                *d = luma(p);
            }
        }
    }
    Ok(())
}

/// The library's pose estimate of a tag: `camera_from_tag` maps tag coordinates (origin at the
/// tag's centre, in the plane z = 0) into the camera frame (z forward, x right, y down).
#[derive(Debug, Clone, PartialEq)]
pub struct TagPose {
    pub camera_from_tag: Pose3,
    /// The rotation exactly as the library returned it (kept to check it is one).
    pub rotation: Matrix3<f64>,
    /// The library's object-space error of the chosen solution: the squared distances of the
    /// tag's corners from their image rays, summed (m^2).
    pub error: f64,
}

impl TagPose {
    /// The tag centre in the camera frame, metres.
    pub fn translation(&self) -> Vector3<f64> {
        self.camera_from_tag.translation.vector
    }

    /// Whether `rotation` is a proper rotation: finite, orthonormal and det = +1 within `tol`.
    pub fn is_rotation(&self, tol: f64) -> bool {
        let r = &self.rotation;
        r.iter().all(|x| x.is_finite())
            && (r.determinant() - 1.0).abs() <= tol
            && (r.transpose() * r - Matrix3::identity()).abs().max() <= tol
    }
}

impl Serialize for TagPose {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let t = self.translation();
        let r = &self.rotation;
        let rows: [[f64; 3]; 3] = std::array::from_fn(|i| [r[(i, 0)], r[(i, 1)], r[(i, 2)]]);
        let mut st = s.serialize_struct("TagPose", 3)?;
        st.serialize_field("translation", &[t.x, t.y, t.z])?;
        st.serialize_field("rotation", &rows)?;
        st.serialize_field("error", &self.error)?;
        st.end()
    }
}

/// One tag the library found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TagDetection {
    pub id: u32,
    /// Bits corrected when decoding.
    pub hamming: u32,
    pub decision_margin: f64,
    /// Pixel coordinates (library convention, see the module doc) in the library's order
    /// (counter-clockwise around the tag as seen in the image).
    pub corners: [[f64; 2]; 4],
    /// Where the homography puts the tag's centre.
    pub center: [f64; 2],
    /// Present when the detector was given intrinsics and the estimate succeeded.
    pub pose: Option<TagPose>,
}

/// The apriltag detector configured from a [`LandmarkConfig`], with a reusable image buffer.
pub struct TagDetector {
    // Field order matters: the detector is dropped (and stops using the family) before the
    // family is destroyed.
    detector: OwnedDetector,
    // Held only to be destroyed after the detector.
    _family: OwnedFamily,
    tag_size_m: f64,
    config: LandmarkConfig,
}

type FamilyCreate = unsafe extern "C" fn() -> *mut sys::apriltag_family_t;
type FamilyDestroy = unsafe extern "C" fn(*mut sys::apriltag_family_t);

/// The C library's constructor and destructor of a family, by the names of [`TAG_FAMILIES`].
fn family_functions(name: &str) -> Option<(FamilyCreate, FamilyDestroy)> {
    let f: (FamilyCreate, FamilyDestroy) = match name {
        "tag36h11" => (sys::tag36h11_create, sys::tag36h11_destroy),
        "tag25h9" => (sys::tag25h9_create, sys::tag25h9_destroy),
        "tag16h5" => (sys::tag16h5_create, sys::tag16h5_destroy),
        "tagCircle21h7" => (sys::tagCircle21h7_create, sys::tagCircle21h7_destroy),
        "tagCircle49h12" => (sys::tagCircle49h12_create, sys::tagCircle49h12_destroy),
        "tagStandard41h12" => (sys::tagStandard41h12_create, sys::tagStandard41h12_destroy),
        "tagStandard52h13" => (sys::tagStandard52h13_create, sys::tagStandard52h13_destroy),
        "tagCustom48h12" => (sys::tagCustom48h12_create, sys::tagCustom48h12_destroy),
        _ => return None,
    };
    Some(f)
}

/// A family the detector borrows. The `apriltag` crate's builder hands families to the
/// detector and never frees them (the C detector frees only its decoding tables), so the
/// detector is built here and the family destroyed after it.
struct OwnedFamily {
    raw: *mut sys::apriltag_family_t,
    destroy: FamilyDestroy,
}

/// The C detector, driven directly so that it can search a view into a caller's buffer (the
/// `apriltag` crate's `detect` takes only its own image type, which owns its pixels).
struct OwnedDetector {
    raw: std::ptr::NonNull<sys::apriltag_detector_t>,
}

impl Drop for OwnedDetector {
    fn drop(&mut self) {
        // SAFETY: `raw` came from `apriltag_detector_create` and is destroyed once, here.
        unsafe { sys::apriltag_detector_destroy(self.raw.as_ptr()) }
    }
}

impl OwnedDetector {
    /// Every quad the library decodes in `view`, searched at `decimation`.
    fn detect(&mut self, view: &GrayView, decimation: f32) -> Vec<apriltag::Detection> {
        let mut image = sys::image_u8_t {
            // GrayView::new checked that each fits an i32 and that the rows lie in the slice.
            width: view.width as i32,
            height: view.height as i32,
            stride: view.stride as i32,
            buf: view.data.as_ptr() as *mut u8,
        };
        // SAFETY: the detector is valid (owned); the library reads the image only (its blurs,
        // decimations and debug copies go to new images) and only inside width x height with
        // the given stride, which the view guarantees to be in its slice. The result is a
        // zarray of detections that the library hands over: the `ZArray` frees the array and
        // each `Detection` its detection.
        unsafe {
            let td = self.raw.as_ptr();
            (*td).quad_decimate = decimation;
            let found = sys::apriltag_detector_detect(td, &mut image);
            if found.is_null() {
                return Vec::new();
            }
            let found = apriltag::ZArray::<*mut sys::apriltag_detection_t>::from_raw(found);
            found
                .iter()
                .map(|&d| apriltag::Detection::from_raw(d))
                .collect()
        }
    }
}

impl Drop for OwnedFamily {
    fn drop(&mut self) {
        // SAFETY: `raw` came from the matching create function, and the detector that used it
        // has been dropped (it is declared before this field).
        unsafe { (self.destroy)(self.raw) }
    }
}

// SAFETY: the detector, family and image are heap objects of the C library owned solely by this value
// (no other handle to them exists) and used only through `&mut self`. The library keeps no
// thread-local state; its worker pool (nthreads > 1) synchronises with pthread mutexes and
// condition variables, which may be used from whichever thread owns the detector. So moving the
// whole value to another thread is sound. It is deliberately not `Sync`.
unsafe impl Send for TagDetector {}

impl std::fmt::Debug for TagDetector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TagDetector")
            .field("config", &self.config)
            .finish_non_exhaustive()
    }
}

/// Checks a configuration built in code (a file's is checked when it is loaded).
pub(crate) fn check_config(config: &LandmarkConfig) -> Result<(), LandmarkError> {
    let mut v = Validator::new();
    v.section("landmarks", |v| config.validate(v));
    v.finish(Path::new("landmark configuration"), "")
        .map_err(|e| LandmarkError::Config(e.to_string()))
}

impl TagDetector {
    pub fn new(config: &LandmarkConfig) -> Result<Self, LandmarkError> {
        check_config(config)?;
        let unknown = || LandmarkError::UnknownFamily {
            name: config.family.clone(),
            accepted: TAG_FAMILIES.join(", "),
        };
        let (create, destroy) = family_functions(&config.family).ok_or_else(unknown)?;
        // SAFETY: the create functions return a fully initialised family or null.
        let raw = unsafe { create() };
        if raw.is_null() {
            return Err(LandmarkError::Detector(format!(
                "cannot create family {}",
                config.family
            )));
        }
        let family = OwnedFamily { raw, destroy };
        // SAFETY: a fresh detector (or null, checked), owned from here by `OwnedDetector`; the
        // family outlives it (field order of `TagDetector`). The settings are plain fields the
        // library reads at each detection.
        let detector = unsafe {
            let td = sys::apriltag_detector_create();
            let Some(raw) = std::ptr::NonNull::new(td) else {
                return Err(LandmarkError::Detector(
                    "apriltag_detector_create failed".to_string(),
                ));
            };
            sys::apriltag_detector_add_family_bits(td, family.raw, config.max_hamming as c_int);
            (*td).quad_decimate = config.decimation as f32;
            (*td).quad_sigma = config.sigma as f32;
            (*td).nthreads = config.threads.min(64) as c_int;
            (*td).refine_edges = config.refine_edges as c_int;
            OwnedDetector { raw }
        };
        Ok(TagDetector {
            detector,
            _family: family,
            tag_size_m: config.tag_size_m,
            config: config.clone(),
        })
    }

    pub fn config(&self) -> &LandmarkConfig {
        &self.config
    }

    /// Every tag the library decodes, without poses and without screening.
    pub fn detect(&mut self, gray: &GrayView) -> Vec<TagDetection> {
        self.detect_with_pose(gray, None)
    }

    /// Every tag the library decodes, with the library's pose estimate where `intrinsics` are
    /// given (those of the camera that took `gray`, for an image of their size, calibration
    /// convention). Not screened: see [`crate::landmarks::screen`].
    pub fn detect_with_pose(
        &mut self,
        gray: &GrayView,
        intrinsics: Option<&PinholeIntrinsics>,
    ) -> Vec<TagDetection> {
        let decimation = self.config.decimation as f32;
        let whole = Region::whole(gray.width(), gray.height(), decimation);
        self.detect_region(gray, &whole, intrinsics)
            .unwrap_or_default()
    }

    /// The tags decoded inside `region` of `gray`, searched at the region's decimation, in the
    /// whole image's pixel coordinates (and with `intrinsics`, those of the whole image, the
    /// pose). A tag only partly inside the region is not found. Refused when the region does not
    /// lie inside the image or is too small to search.
    pub fn detect_region(
        &mut self,
        gray: &GrayView,
        region: &Region,
        intrinsics: Option<&PinholeIntrinsics>,
    ) -> Result<Vec<TagDetection>, LandmarkError> {
        let view = gray.sub(region)?;
        let (dx, dy) = (region.x as f64, region.y as f64);
        // The region's own principal point: the pose maths then runs on its pixels unchanged.
        let params = intrinsics.map(|k| apriltag::TagParams {
            tagsize: self.tag_size_m,
            fx: k.fx_px,
            fy: k.fy_px,
            cx: k.cx_px + 0.5 - dx,
            cy: k.cy_px + 0.5 - dy,
        });
        let shift = |[x, y]: [f64; 2]| [x + dx, y + dy];
        let found = self.detector.detect(&view, region.decimation.max(1.0));
        Ok(found
            .iter()
            .map(|d| TagDetection {
                id: d.id() as u32,
                hamming: d.hamming() as u32,
                decision_margin: d.decision_margin() as f64,
                corners: d.corners().map(shift),
                center: shift(d.center()),
                pose: params.as_ref().and_then(|p| estimate_pose(d, p)),
            })
            .collect())
    }
}

/// The library's pose estimate with its error: of the (up to) two solutions orthogonal
/// iteration returns, the one with the smaller error, as the library's `estimate_tag_pose` picks
/// (whose Rust binding drops the error).
fn estimate_pose(d: &apriltag::Detection, params: &apriltag::TagParams) -> Option<TagPose> {
    let solutions = d.estimate_tag_pose_orthogonal_iteration(params, POSE_ITERATIONS);
    let best = solutions
        .iter()
        .reduce(|a, b| if b.error < a.error { b } else { a })?;
    let r = best.pose.rotation();
    let t = best.pose.translation();
    if r.nrows() != 3 || r.ncols() != 3 || t.nrows() != 3 || t.ncols() != 1 {
        return None;
    }
    // matd is row-major.
    let rotation = Matrix3::from_row_slice(r.data());
    let t = t.data();
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rotation));
    Some(TagPose {
        camera_from_tag: Pose3::from_parts(Translation3::new(t[0], t[1], t[2]), q),
        rotation,
        error: best.error,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grey_views_refuse_what_would_be_read_out_of_bounds() {
        let data = vec![0u8; 100 * 20];
        assert!(GrayView::new(100, 20, 100, &data).is_ok());
        assert!(GrayView::new(90, 20, 100, &data).is_ok());
        assert!(GrayView::new(100, 20, 101, &data).is_err());
        assert!(GrayView::new(100, 20, 90, &data).is_err());
        assert!(GrayView::new(100, 21, 100, &data).is_err());
        assert!(GrayView::new(0, 0, 0, &[]).is_err());
        assert!(GrayView::new(15, 20, 15, &data).is_err());
        assert!(GrayView::new(usize::MAX / 2, 20, usize::MAX / 2, &data).is_err());
        // The last row needs only `width` bytes, not a whole stride.
        let v = GrayView::new(90, 20, 100, &data[..19 * 100 + 90]).unwrap();
        assert_eq!(v.row(19).len(), 90);
    }

    #[test]
    fn luma_is_bt601_in_integers() {
        let mut rgb = RgbImage::new(2, 2);
        rgb.data = vec![255, 255, 255, 0, 0, 0, 255, 0, 0, 10, 200, 30];
        let g = rgb_to_gray(&rgb).unwrap();
        let expect = |r: f64, g: f64, b: f64| (0.299 * r + 0.587 * g + 0.114 * b).round() as i32;
        assert_eq!(g.data[0], 255);
        assert_eq!(g.data[1], 0);
        assert!((g.data[2] as i32 - expect(255.0, 0.0, 0.0)).abs() <= 1);
        assert!((g.data[3] as i32 - expect(10.0, 200.0, 30.0)).abs() <= 1);
        rgb.data.pop();
        assert!(rgb_to_gray(&rgb).is_err());
        let empty = RgbImage::new(0, 0);
        assert!(rgb_to_gray(&empty).unwrap().view().is_err());
    }

    #[test]
    fn every_family_the_config_accepts_builds_a_detector() {
        for name in TAG_FAMILIES {
            let c = LandmarkConfig {
                family: name.to_string(),
                max_hamming: 0,
                ..LandmarkConfig::default()
            };
            assert!(TagDetector::new(&c).is_ok(), "{name}");
        }
        let c = LandmarkConfig {
            family: "tag36h10".into(),
            ..LandmarkConfig::default()
        };
        let e = TagDetector::new(&c).unwrap_err().to_string();
        assert!(
            e.contains("landmarks.family") && e.contains("tag25h9"),
            "{e}"
        );
    }

    #[test]
    fn the_detector_is_send() {
        fn send<T: Send>() {}
        send::<TagDetector>();
    }
}
