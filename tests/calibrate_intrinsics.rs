//! Camera calibration with OpenCV (feature `opencv`) on simulated ground truth: boards rendered by
//! an exact pinhole camera with known intrinsics and radial/tangential distortion (supersampled),
//! from known poses; calibrateCamera must recover the intrinsics. Also: images without a board
//! are listed and skipped, too few images is an error, garbage does not panic, the kinect.toml
//! written loads, and OpenCV's IPPE_SQUARE tag pose agrees with the apriltag library's on
//! simulated tags and on the real photos in `../shared/data/apriltag`.
//!
//! Tolerances (stated once here, asserted below):
//! - chessboard: fx, fy within 0.5 %, cx, cy within 2 px, RMS and every view's RMS < 0.5 px
//!   (sub-pixel), and the recovered distortion displaces no ray through the central 80 % of the
//!   image by more than 1 px differently from the true distortion;
//! - AprilTag grid: the same.
//! - IPPE vs apriltag: see `ippe_*` tests.

#![cfg(feature = "opencv")]

mod skip;

use nalgebra::{Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rollator::calibrate::intrinsics::{
    calibrate, calibrate_images, ippe_square_poses, kinect_toml_with_rgb, pose_difference, Board,
    BoardFinder, BoardView, Calibration, CalibrationOptions, Distortion, IntrinsicsError, TagGrid,
};
use rollator::config::{
    load_toml, parse_toml, KinectCalibration, LandmarkConfig, PinholeIntrinsics,
};
use rollator::geometry::Pose3;
use rollator::landmarks::{
    read_gray_image, tag_bitmap, GrayImage, TagBitmap, TagDetector, TagFamily,
};
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The simulated camera: the Kinect's RGB size, slightly unequal focal lengths and an off-centre
/// principal point (so a calibration that just returns the image centre fails), and a mild
/// barrel distortion like a Kinect v1's.
#[derive(Debug, Clone, Copy)]
struct Camera {
    k: PinholeIntrinsics,
    d: Distortion,
}

fn kinect_like() -> Camera {
    Camera {
        k: PinholeIntrinsics {
            width_px: 640,
            height_px: 480,
            fx_px: 522.0,
            fy_px: 526.5,
            cx_px: 316.3,
            cy_px: 244.8,
        },
        d: Distortion {
            k1: 0.09,
            k2: -0.2,
            p1: 0.0012,
            p2: -0.0008,
            k3: 0.0,
        },
    }
}

impl Camera {
    /// Undistorted normalised coordinates of a distorted image point (fixed-point iteration,
    /// converged far below a thousandth of a pixel for this mild distortion).
    fn undistort(&self, xd: f64, yd: f64) -> (f64, f64) {
        if self.d == Distortion::default() {
            return (xd, yd);
        }
        let (mut x, mut y) = (xd, yd);
        for _ in 0..10 {
            let (fx, fy) = self.d.apply(x, y);
            x -= fx - xd;
            y -= fy - yd;
        }
        (x, y)
    }

    fn project(&self, camera_from_board: &Pose3, p: [f64; 3]) -> Option<[f64; 2]> {
        let q = camera_from_board * nalgebra::Point3::new(p[0], p[1], p[2]);
        if q.z <= 0.0 {
            return None;
        }
        let (x, y) = self.d.apply(q.x / q.z, q.y / q.z);
        Some([
            self.k.fx_px * x + self.k.cx_px,
            self.k.fy_px * y + self.k.cy_px,
        ])
    }
}

/// Reflectance of the board plane at board coordinates (metres); `None` off the board.
trait Texture: Sync {
    fn albedo(&self, x: f64, y: f64) -> Option<f64>;
    /// The board's outline (for checking that a pose keeps it inside the image).
    fn outline(&self) -> [[f64; 3]; 4];
}

const BLACK: f64 = 0.08;
const WHITE: f64 = 0.92;
const BACKGROUND: f64 = 0.4;

struct Chess {
    cols: usize,
    rows: usize,
    square: f64,
}

impl Chess {
    fn board(&self) -> Board {
        Board::Chessboard {
            cols: self.cols,
            rows: self.rows,
            square_m: self.square,
        }
    }

    /// The squares span one square beyond the inner corners; a white margin of half a square.
    fn extent(&self) -> (f64, f64, f64, f64) {
        let s = self.square;
        (
            -1.5 * s,
            -1.5 * s,
            (self.cols as f64 + 0.5) * s,
            (self.rows as f64 + 0.5) * s,
        )
    }
}

impl Texture for Chess {
    fn albedo(&self, x: f64, y: f64) -> Option<f64> {
        let (x0, y0, x1, y1) = self.extent();
        if x < x0 || y < y0 || x > x1 || y > y1 {
            return None;
        }
        let s = self.square;
        let inside = x >= -s && y >= -s && x < self.cols as f64 * s && y < self.rows as f64 * s;
        if !inside {
            return Some(WHITE);
        }
        let (i, j) = ((x / s).floor() as i64, (y / s).floor() as i64);
        Some(if (i + j).rem_euclid(2) == 0 {
            BLACK
        } else {
            WHITE
        })
    }

    fn outline(&self) -> [[f64; 3]; 4] {
        let (x0, y0, x1, y1) = self.extent();
        [[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]]
    }
}

struct Grid {
    grid: TagGrid,
    bitmaps: Vec<TagBitmap>,
}

impl Grid {
    fn new(grid: TagGrid) -> Self {
        let bitmaps = (0..(grid.cols * grid.rows) as u32)
            .map(|k| tag_bitmap(TagFamily::Tag36h11, grid.first_id + k).unwrap())
            .collect();
        Grid { grid, bitmaps }
    }

    fn pitch(&self) -> f64 {
        self.grid.tag_size_m + self.grid.gap_m
    }

    /// A white margin of a tag's size around the grid.
    fn extent(&self) -> (f64, f64, f64, f64) {
        let m = self.grid.tag_size_m;
        let p = self.pitch();
        (
            -m,
            -m,
            self.grid.cols as f64 * p - self.grid.gap_m + m,
            self.grid.rows as f64 * p - self.grid.gap_m + m,
        )
    }
}

impl Texture for Grid {
    fn albedo(&self, x: f64, y: f64) -> Option<f64> {
        let (x0, y0, x1, y1) = self.extent();
        if x < x0 || y < y0 || x > x1 || y > y1 {
            return None;
        }
        let p = self.pitch();
        let (c, r) = ((x / p).floor(), (y / p).floor());
        if c < 0.0 || r < 0.0 || c >= self.grid.cols as f64 || r >= self.grid.rows as f64 {
            return Some(WHITE);
        }
        let (lx, ly) = (x - c * p, y - r * p);
        let size = self.grid.tag_size_m;
        if lx >= size || ly >= size {
            return Some(WHITE);
        }
        let b = &self.bitmaps[r as usize * self.grid.cols + c as usize];
        let cell = size / b.width_at_border as f64;
        let off = (b.size - b.width_at_border) / 2;
        let (i, j) = ((lx / cell) as usize + off, (ly / cell) as usize + off);
        let v = b.cell(i.min(b.size - 1), j.min(b.size - 1)) as f64 / 255.0;
        Some(BLACK + (WHITE - BLACK) * v)
    }

    fn outline(&self) -> [[f64; 3]; 4] {
        let (x0, y0, x1, y1) = self.extent();
        [[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]]
    }
}

/// Renders the board: each pixel the mean of `ss` x `ss` rays through the distorted image plane
/// (pixel centres at integers), traced exactly to the board plane; then noise of `noise` grey
/// levels (standard deviation) and 8-bit rounding.
fn render(
    cam: &Camera,
    camera_from_board: &Pose3,
    tex: &dyn Texture,
    ss: usize,
    noise: f64,
    seed: u64,
) -> GrayImage {
    let (w, h) = (cam.k.width_px as usize, cam.k.height_px as usize);
    let board_from_camera = camera_from_board.inverse();
    let origin = board_from_camera.translation.vector;
    let rot = board_from_camera.rotation;
    let mut linear = vec![0.0f64; w * h];
    let rows_per = h.div_ceil(2);
    std::thread::scope(|s| {
        for (band, chunk) in linear.chunks_mut(rows_per * w).enumerate() {
            s.spawn(move || {
                for (k, out) in chunk.iter_mut().enumerate() {
                    let (u, v) = ((k % w) as f64, (band * rows_per + k / w) as f64);
                    let mut sum = 0.0;
                    for a in 0..ss {
                        for b in 0..ss {
                            let su = u - 0.5 + (a as f64 + 0.5) / ss as f64;
                            let sv = v - 0.5 + (b as f64 + 0.5) / ss as f64;
                            let (x, y) = cam.undistort(
                                (su - cam.k.cx_px) / cam.k.fx_px,
                                (sv - cam.k.cy_px) / cam.k.fy_px,
                            );
                            let d = rot * Vector3::new(x, y, 1.0);
                            let lambda = -origin.z / d.z;
                            let value = if lambda > 0.0 && lambda.is_finite() {
                                let p = origin + d * lambda;
                                tex.albedo(p.x, p.y).unwrap_or(BACKGROUND)
                            } else {
                                BACKGROUND
                            };
                            sum += value;
                        }
                    }
                    *out = sum / (ss * ss) as f64;
                }
            });
        }
    });
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let data = linear
        .iter()
        .map(|l| {
            let n: f64 = if noise > 0.0 {
                // Sum of uniforms: near-Gaussian, standard deviation `noise`.
                (0..4).map(|_| rng.random::<f64>() - 0.5).sum::<f64>() * noise * 3f64.sqrt()
            } else {
                0.0
            };
            (l * 255.0 + n).round().clamp(0.0, 255.0) as u8
        })
        .collect();
    GrayImage {
        width: w,
        height: h,
        data,
    }
}

fn rot_deg(rx: f64, ry: f64, rz: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(rx.to_radians(), ry.to_radians(), rz.to_radians())
}

/// `camera_from_board` with the board's point `centre` at `(tx, ty, z)` in the camera frame,
/// the board turned by `(rx, ry, rz)` degrees (about camera x, y, z) from facing the camera.
fn pose(centre: [f64; 2], rx: f64, ry: f64, rz: f64, tx: f64, ty: f64, z: f64) -> Pose3 {
    let q = rot_deg(rx, ry, rz);
    let c = q * Vector3::new(centre[0], centre[1], 0.0);
    Pose3::from_parts(Translation3::from(Vector3::new(tx, ty, z) - c), q)
}

/// Ten views a careful person would take: square on, tilted up to 35 degrees each way, moved
/// toward the corners and rolled.
const VIEWS: [(f64, f64, f64, f64, f64, f64); 10] = [
    (0.0, 0.0, 0.0, 0.0, 0.0, 0.75),
    (30.0, 0.0, 5.0, 0.0, 0.02, 0.8),
    (-30.0, 0.0, -5.0, 0.0, -0.02, 0.8),
    (0.0, 35.0, 0.0, 0.03, 0.0, 0.8),
    (0.0, -35.0, 10.0, -0.03, 0.0, 0.8),
    (20.0, 20.0, 0.0, -0.12, -0.06, 0.85),
    (-20.0, -20.0, 0.0, 0.12, 0.06, 0.85),
    (15.0, -25.0, 20.0, 0.12, -0.06, 0.9),
    (-15.0, 25.0, -15.0, -0.12, 0.06, 0.9),
    (10.0, 10.0, 40.0, 0.0, 0.0, 1.0),
];

fn board_centre(tex: &dyn Texture) -> [f64; 2] {
    let o = tex.outline();
    [(o[0][0] + o[2][0]) / 2.0, (o[0][1] + o[2][1]) / 2.0]
}

/// The views of `tex`, each checked to keep the whole board inside the image.
fn views(cam: &Camera, tex: &dyn Texture) -> Vec<(Pose3, GrayImage)> {
    let c = board_centre(tex);
    VIEWS
        .iter()
        .enumerate()
        .map(|(i, &(rx, ry, rz, tx, ty, z))| {
            let p = pose(c, rx, ry, rz, tx, ty, z);
            for corner in tex.outline() {
                let q = cam.project(&p, corner).unwrap();
                let inside = q[0] > 2.0
                    && q[1] > 2.0
                    && q[0] < cam.k.width_px as f64 - 3.0
                    && q[1] < cam.k.height_px as f64 - 3.0;
                assert!(
                    inside,
                    "view {i}: board corner at {q:?} is outside the image"
                );
            }
            (p, render(cam, &p, tex, 3, 1.5, i as u64))
        })
        .collect()
}

/// The distorted camera's views of the chessboard and of the grid, rendered once for all tests.
fn chess_views() -> &'static [(Pose3, GrayImage)] {
    static V: std::sync::OnceLock<Vec<(Pose3, GrayImage)>> = std::sync::OnceLock::new();
    V.get_or_init(|| views(&kinect_like(), &chess()))
}

fn grid_views() -> &'static [(Pose3, GrayImage)] {
    static V: std::sync::OnceLock<Vec<(Pose3, GrayImage)>> = std::sync::OnceLock::new();
    V.get_or_init(|| views(&kinect_like(), &Grid::new(grid())))
}

fn named(images: &[(Pose3, GrayImage)]) -> Vec<(String, Result<GrayImage, String>)> {
    images
        .iter()
        .enumerate()
        .map(|(i, (_, g))| (format!("view{i}"), Ok(g.clone())))
        .collect()
}

/// The largest difference, in pixels, between the true and the calibrated lens distortion
/// alone (the displacement each applies to a ray, times fx), over the rays through the central
/// 80 % of the image (the corners beyond are extrapolation: no board reaches them).
fn max_distortion_difference_px(truth: &Camera, c: &Calibration) -> f64 {
    let mut worst: f64 = 0.0;
    for v in (48..=432).step_by(24) {
        for u in (64..=576).step_by(32) {
            let (x, y) = truth.undistort(
                (u as f64 - truth.k.cx_px) / truth.k.fx_px,
                (v as f64 - truth.k.cy_px) / truth.k.fy_px,
            );
            let (tx, ty) = truth.d.apply(x, y);
            let (ex, ey) = c.distortion.apply(x, y);
            let d = ((tx - ex) * truth.k.fx_px).hypot((ty - ey) * truth.k.fy_px);
            worst = worst.max(d);
        }
    }
    worst
}

fn assert_recovers(truth: &Camera, c: &Calibration, what: &str) {
    let k = &c.intrinsics;
    let t = &truth.k;
    println!(
        "{what}: fx {:.3} (true {}), fy {:.3} ({}), cx {:.3} ({}), cy {:.3} ({}), k1 {:.4} ({}), \
         k2 {:.4} ({}), p1 {:.5} ({}), p2 {:.5} ({}); RMS {:.4} px; worst view RMS {:.4} px; model \
         distortion difference {:.3} px",
        k.fx_px,
        t.fx_px,
        k.fy_px,
        t.fy_px,
        k.cx_px,
        t.cx_px,
        k.cy_px,
        t.cy_px,
        c.distortion.k1,
        truth.d.k1,
        c.distortion.k2,
        truth.d.k2,
        c.distortion.p1,
        truth.d.p1,
        c.distortion.p2,
        truth.d.p2,
        c.rms_px,
        c.views.iter().map(|v| v.rms_px).fold(0.0, f64::max),
        max_distortion_difference_px(truth, c)
    );
    assert!(
        (k.fx_px / t.fx_px - 1.0).abs() < 0.005,
        "{what}: fx {}",
        k.fx_px
    );
    assert!(
        (k.fy_px / t.fy_px - 1.0).abs() < 0.005,
        "{what}: fy {}",
        k.fy_px
    );
    assert!((k.cx_px - t.cx_px).abs() < 2.0, "{what}: cx {}", k.cx_px);
    assert!((k.cy_px - t.cy_px).abs() < 2.0, "{what}: cy {}", k.cy_px);
    assert!(c.rms_px < 0.5, "{what}: RMS {}", c.rms_px);
    assert!(
        c.views.iter().all(|v| v.rms_px < 0.5),
        "{what}: {:?}",
        c.views
    );
    let diff = max_distortion_difference_px(truth, c);
    assert!(diff < 1.0, "{what}: the distortion model is {diff} px off");
}

fn chess() -> Chess {
    Chess {
        cols: 9,
        rows: 6,
        square: 0.05,
    }
}

fn grid() -> TagGrid {
    TagGrid {
        family: "tag36h11".into(),
        cols: 6,
        rows: 4,
        first_id: 0,
        tag_size_m: 0.055,
        gap_m: 0.0165,
    }
}

#[test]
fn chessboard_calibration_recovers_the_true_intrinsics() {
    let cam = kinect_like();
    let tex = chess();
    let images = chess_views();
    let r = calibrate_images(&tex.board(), named(images), &CalibrationOptions::default()).unwrap();
    assert!(r.skipped.is_empty(), "{:?}", r.skipped);
    assert_eq!(r.used.len(), 10);
    assert_recovers(&cam, &r.calibration, "chessboard");
    // The board poses come back too.
    for ((truth, _), est) in images.iter().zip(&r.calibration.camera_from_board) {
        let (dt, dr) = pose_difference(truth, est);
        assert!(dt < 0.005 && dr < 0.3f64.to_radians(), "{dt} m {dr} rad");
    }
}

#[test]
fn chessboard_without_distortion_is_recovered_too() {
    let cam = Camera {
        d: Distortion::default(),
        ..kinect_like()
    };
    let tex = chess();
    let r = calibrate_images(
        &tex.board(),
        named(&views(&cam, &tex)),
        &CalibrationOptions::default(),
    )
    .unwrap();
    assert_recovers(&cam, &r.calibration, "chessboard, no distortion");
}

#[test]
fn apriltag_grid_calibration_recovers_the_true_intrinsics() {
    let cam = kinect_like();
    let images = grid_views();
    let board = Board::AprilTagGrid(grid());
    let r = calibrate_images(&board, named(images), &CalibrationOptions::default()).unwrap();
    assert!(r.skipped.is_empty(), "{:?}", r.skipped);
    // Every tag of every view found.
    assert!(
        r.used.iter().all(|u| u.error.points == 4 * 24),
        "{:?}",
        r.used
    );
    assert_recovers(&cam, &r.calibration, "AprilTag grid");
}

/// A partly hidden grid still counts: its tags are matched by id.
#[test]
fn a_partly_visible_grid_is_matched_by_id() {
    let cam = kinect_like();
    let g = grid();
    let (p, mut img) = grid_views()[0].clone();
    // Paint over the left third of the image.
    for y in 0..img.height {
        for x in 0..img.width / 3 {
            img.data[y * img.width + x] = 100;
        }
    }
    let mut finder = BoardFinder::new(Board::AprilTagGrid(g.clone())).unwrap();
    let v = finder.find(&img).unwrap().unwrap();
    assert!(
        v.image_px.len() >= 16 && v.image_px.len() < 96,
        "{}",
        v.image_px.len()
    );
    for (o, i) in v.object_m.iter().zip(&v.image_px) {
        let q = cam.project(&p, *o).unwrap();
        let e = ((q[0] - i[0]).powi(2) + (q[1] - i[1]).powi(2)).sqrt();
        assert!(e < 0.6, "corner {o:?}: found {i:?}, true {q:?}");
    }
}

fn garbage(seed: u64) -> Vec<(String, Result<GrayImage, String>)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let blank = GrayImage {
        width: 640,
        height: 480,
        data: vec![128; 640 * 480],
    };
    let noise = GrayImage {
        width: 640,
        height: 480,
        data: (0..640 * 480).map(|_| rng.random()).collect(),
    };
    // Big random blocks: edges and corners everywhere, no board.
    let blocks = GrayImage {
        width: 640,
        height: 480,
        data: {
            let cells: Vec<u8> = (0..40 * 30)
                .map(|_| if rng.random() { 0 } else { 255 })
                .collect();
            (0..640 * 480)
                .map(|i| cells[(i / 640 / 16) * 40 + (i % 640) / 16])
                .collect()
        },
    };
    let tiny = GrayImage {
        width: 8,
        height: 8,
        data: vec![0; 64],
    };
    let wrong_size = GrayImage {
        width: 320,
        height: 240,
        data: vec![200; 320 * 240],
    };
    vec![
        ("blank".into(), Ok(blank)),
        ("noise".into(), Ok(noise)),
        ("blocks".into(), Ok(blocks)),
        ("tiny".into(), Ok(tiny)),
        ("wrong-size".into(), Ok(wrong_size)),
        ("unreadable".into(), Err("not a PNG".to_string())),
    ]
}

#[test]
fn images_without_the_board_are_listed_and_skipped() {
    let tex = chess();
    let mut input = named(&chess_views()[..4]);
    input.extend(garbage(1));
    let r = calibrate_images(&tex.board(), input, &CalibrationOptions::default()).unwrap();
    assert_eq!(r.used.len(), 4);
    let skipped: Vec<&str> = r.skipped.iter().map(|s| s.image.as_str()).collect();
    assert_eq!(
        skipped,
        [
            "blank",
            "noise",
            "blocks",
            "tiny",
            "wrong-size",
            "unreadable"
        ]
    );
    assert!(r.skipped.iter().all(|s| !s.reason.is_empty()));
    assert!(
        r.skipped[4].reason.contains("640 x 480"),
        "{:?}",
        r.skipped[4]
    );
}

#[test]
fn fewer_than_three_usable_images_is_a_clear_error() {
    let tex = chess();
    let mut input = named(&chess_views()[..2]);
    input.extend(garbage(2));
    let e = calibrate_images(&tex.board(), input, &CalibrationOptions::default()).unwrap_err();
    match &e {
        IntrinsicsError::TooFewImages {
            usable,
            total,
            skipped,
        } => {
            assert_eq!((*usable, *total, skipped.len()), (2, 8, 6));
        }
        other => panic!("{other}"),
    }
    let text = e.to_string();
    assert!(
        text.contains("only 2 of 8") && text.contains("at least 3"),
        "{text}"
    );
    assert!(text.contains("blank: board not found"), "{text}");
}

#[test]
fn garbage_never_panics() {
    for board in [chess().board(), Board::AprilTagGrid(grid())] {
        let r = calibrate_images(&board, garbage(3), &CalibrationOptions::default());
        assert!(matches!(
            r,
            Err(IntrinsicsError::TooFewImages { usable: 0, .. })
        ));
        let mut finder = BoardFinder::new(board.clone()).unwrap();
        for (_, g) in garbage(4) {
            assert!(finder.find(&g.unwrap_or_default()).unwrap().is_err());
        }
    }
    // Degenerate views straight into calibrate: an error or a result, never a panic.
    let same = BoardView {
        object_m: vec![[0.0, 0.0, 0.0]; 8],
        image_px: vec![[10.0, 10.0]; 8],
    };
    let _ = calibrate(
        &[same.clone(), same.clone(), same.clone()],
        640,
        480,
        &Default::default(),
    );
    let nan = BoardView {
        object_m: vec![[f64::NAN, 0.0, 0.0]; 8],
        image_px: vec![[10.0, 10.0]; 8],
    };
    assert!(calibrate(
        &[nan.clone(), nan.clone(), nan],
        640,
        480,
        &Default::default()
    )
    .is_err());
    let uneven = BoardView {
        object_m: vec![[0.0, 0.0, 0.0]; 8],
        image_px: vec![[10.0, 10.0]; 7],
    };
    assert!(calibrate(
        &[uneven.clone(), uneven.clone(), uneven],
        640,
        480,
        &Default::default()
    )
    .is_err());
    // Bad boards are refused up front.
    for bad in [
        Board::Chessboard {
            cols: 1,
            rows: 6,
            square_m: 0.04,
        },
        Board::Chessboard {
            cols: 7,
            rows: 7,
            square_m: 0.04,
        },
        Board::Chessboard {
            cols: 9,
            rows: 6,
            square_m: -1.0,
        },
        Board::AprilTagGrid(TagGrid {
            family: "tag99h1".into(),
            ..grid()
        }),
        Board::AprilTagGrid(TagGrid {
            tag_size_m: f64::NAN,
            ..grid()
        }),
    ] {
        assert!(matches!(
            BoardFinder::new(bad),
            Err(IntrinsicsError::BadBoard(_))
        ));
    }
}

#[test]
fn the_kinect_toml_written_loads_and_keeps_the_other_tables() {
    let tex = chess();
    let r = calibrate_images(&tex.board(), named(chess_views()), &Default::default()).unwrap();
    let base_path = root().join("calibration/kinect.toml");
    let base_text = std::fs::read_to_string(&base_path).unwrap();
    let base: KinectCalibration = load_toml(&base_path).unwrap();
    let text = kinect_toml_with_rgb(&base_text, &r.calibration, "test");
    let out: KinectCalibration = parse_toml(Path::new("kinect.toml"), &text).unwrap();
    assert_eq!(out.depth, base.depth);
    assert_eq!(out.mount, base.mount);
    assert_eq!(out.frame_rate_hz, base.frame_rate_hz);
    let (k, c) = (out.rgb, r.calibration.intrinsics);
    assert_eq!((k.width_px, k.height_px), (640, 480));
    assert!((k.fx_px - c.fx_px).abs() < 1e-5 && (k.cy_px - c.cy_px).abs() < 1e-5);
    // The other tables' comments survive.
    assert!(text.contains("positive tilts the optical axis toward the floor"));
    assert!(text.contains("# OpenCV distortion"));
    // A file without an [rgb] table gets one.
    let no_rgb: String = base_text
        .split("[rgb]")
        .next()
        .map(|head| head.to_string() + &base_text[base_text.find("[mount]").unwrap()..])
        .unwrap();
    let text = kinect_toml_with_rgb(&no_rgb, &r.calibration, "test");
    let out: KinectCalibration = parse_toml(Path::new("kinect.toml"), &text).unwrap();
    assert_eq!(out.mount, base.mount);
}

fn write_png(path: &Path, g: &GrayImage) {
    let f = std::fs::File::create(path).unwrap();
    let mut enc = png::Encoder::new(std::io::BufWriter::new(f), g.width as u32, g.height as u32);
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().unwrap();
    w.write_image_data(&g.data).unwrap();
}

/// `rollator calibrate intrinsics` end to end: PNGs in a directory, `--json`, `--out`.
#[test]
fn the_command_calibrates_pngs_and_writes_a_loadable_kinect_toml() {
    let cam = kinect_like();
    let dir = tempfile::tempdir().unwrap();
    for (i, (_, g)) in chess_views().iter().enumerate().take(6) {
        write_png(&dir.path().join(format!("view{i}.png")), g);
    }
    write_png(
        &dir.path().join("zz-blank.png"),
        &garbage(5).remove(0).1.unwrap(),
    );
    std::fs::write(dir.path().join("zz-broken.png"), b"not an image").unwrap();
    let out = dir.path().join("kinect.toml");
    let run = Command::new(env!("CARGO_BIN_EXE_rollator"))
        .current_dir(root())
        .args(["calibrate", "intrinsics"])
        .arg(dir.path())
        .args([
            "--board",
            "chessboard",
            "--cols",
            "9",
            "--rows",
            "6",
            "--square",
            "0.05",
        ])
        .arg("--out")
        .arg(&out)
        .arg("--json")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    let v: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(v["used"].as_array().unwrap().len(), 6, "{v}");
    assert_eq!(v["skipped"].as_array().unwrap().len(), 2, "{v}");
    let fx = v["calibration"]["intrinsics"]["fx_px"].as_f64().unwrap();
    assert!((fx / cam.k.fx_px - 1.0).abs() < 0.005, "{fx}");
    assert!(v["calibration"]["rms_px"].as_f64().unwrap() < 0.5);
    let k: KinectCalibration = load_toml(&out).unwrap();
    assert!((k.rgb.fx_px - fx).abs() < 1e-5);
    // Too few images: a clear error, exit status 1, nothing written.
    let out2 = dir.path().join("none.toml");
    let run = Command::new(env!("CARGO_BIN_EXE_rollator"))
        .current_dir(root())
        .args(["calibrate", "intrinsics"])
        .arg(dir.path().join("zz-blank.png"))
        .args(["--board", "apriltag-grid", "--cols", "6", "--rows", "4"])
        .args(["--tag-size", "0.055", "--tag-gap", "0.0165", "--out"])
        .arg(&out2)
        .output()
        .unwrap();
    assert!(!run.status.success());
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(stderr.contains("at least 3"), "{stderr}");
    assert!(!out2.exists());
}

// ---- IPPE_SQUARE vs the apriltag library's pose estimate ----

const TAG_SIZE: f64 = 0.165;

/// A single tag, as the grid renderer draws it: a 1 x 1 grid with the tag centre at the origin
/// of the pose given.
fn single_tag(id: u32) -> Grid {
    Grid::new(TagGrid {
        family: "tag36h11".into(),
        cols: 1,
        rows: 1,
        first_id: id,
        tag_size_m: TAG_SIZE,
        gap_m: 0.0,
    })
}

/// Simulated tags (no distortion, the Kinect's RGB intrinsics) from 1 to 3.5 m, facing the
/// camera or turned up to 60 degrees: both estimators against the truth and each other.
/// Tolerances: each within 1 % of the range and 1.5 degrees of the truth (5 degrees for the tag
/// square on to the camera), and within 0.5 % of the range and as many degrees of each other.
#[test]
fn ippe_and_apriltag_agree_on_simulated_tags() {
    let cam = Camera {
        k: PinholeIntrinsics {
            width_px: 640,
            height_px: 480,
            fx_px: 525.0,
            fy_px: 525.0,
            cx_px: 319.5,
            cy_px: 239.5,
        },
        d: Distortion::default(),
    };
    let tex = single_tag(3);
    let mut det = TagDetector::new(&LandmarkConfig {
        decimation: 1.0,
        ..LandmarkConfig::default()
    })
    .unwrap();
    let cases = [
        (0.0, 0.0, 0.0, 0.0, 0.0, 1.0),
        (0.0, 30.0, 0.0, 0.2, 0.0, 1.5),
        (20.0, -40.0, 10.0, -0.3, 0.1, 2.0),
        (-30.0, 15.0, -20.0, 0.1, -0.2, 1.2),
        (0.0, 60.0, 0.0, 0.0, 0.0, 1.5),
        (10.0, -20.0, 90.0, 0.5, 0.2, 2.5),
        (0.0, 45.0, 5.0, -0.6, 0.0, 3.5),
    ];
    let mut worst = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut results = Vec::new();
    for (i, &(rx, ry, rz, tx, ty, z)) in cases.iter().enumerate() {
        // The tag centre is the board point (size/2, size/2); the tag frame is centred there.
        let h = TAG_SIZE / 2.0;
        let camera_from_board = pose([h, h], rx, ry, rz, tx, ty, z);
        let truth = camera_from_board * Translation3::new(h, h, 0.0);
        let img = render(&cam, &camera_from_board, &tex, 4, 1.0, 100 + i as u64);
        let found = det.detect_with_pose(&img.view().unwrap(), Some(&cam.k));
        assert_eq!(found.len(), 1, "case {i}: {} tags", found.len());
        let d = &found[0];
        let at = d.pose.as_ref().unwrap().camera_from_tag;
        let ippe = ippe_square_poses(&d.corners, TAG_SIZE, &cam.k, None).unwrap();
        let ip = ippe[0].camera_from_tag;
        let range = truth.translation.vector.norm();
        let (at_t, at_r) = pose_difference(&at, &truth);
        let (ip_t, ip_r) = pose_difference(&ip, &truth);
        let (x_t, x_r) = pose_difference(&at, &ip);
        println!(
            "sim case {i}: range {range:.2} m; apriltag vs truth {:.1} mm {:.2} deg; IPPE vs truth \
             {:.1} mm {:.2} deg; apriltag vs IPPE {:.1} mm {:.2} deg; IPPE reprojection {:.3} px",
            at_t * 1e3,
            at_r.to_degrees(),
            ip_t * 1e3,
            ip_r.to_degrees(),
            x_t * 1e3,
            x_r.to_degrees(),
            ippe[0].reprojection_px
        );
        results.push((i, range, at_t, at_r, ip_t, ip_r, x_t, x_r));
        worst.0 = worst.0.max(x_t / range);
        worst.1 = worst.1.max(x_r.to_degrees());
        worst.2 = worst.2.max(ip_t / range);
        worst.3 = worst.3.max(ip_r.to_degrees());
    }
    println!(
        "sim worst: apriltag vs IPPE {:.3} % of range, {:.2} deg; IPPE vs truth {:.3} %, {:.2} deg",
        worst.0 * 100.0,
        worst.1,
        worst.2 * 100.0,
        worst.3
    );
    for (i, range, at_t, at_r, ip_t, ip_r, x_t, x_r) in results {
        // A tag square on to the camera hides small tilts (they change its image only to second
        // order): there 5 degrees, elsewhere 1.5.
        let frontal = cases[i].0 == 0.0 && cases[i].1 == 0.0;
        let tol = if frontal { 5f64 } else { 1.5 }.to_radians();
        assert!(at_t < 0.01 * range && at_r < tol, "case {i}: apriltag");
        assert!(ip_t < 0.01 * range && ip_r < tol, "case {i}: IPPE");
        assert!(
            x_t < 0.005 * range && x_r < tol,
            "case {i}: apriltag vs IPPE"
        );
    }
}

/// The real photos (`../shared/data/apriltag`, 799 x 533 px, intrinsics unknown): both estimators
/// given the same assumed camera, fx = fy = 600 px at the image centre, and 0.16 m tags (the
/// library's own pose test assumes the same). The photos' tags are small (10 to 45 px) and far
/// (2 to 9 m at that focal length), where the planar pose is ill-determined and the two
/// estimators (apriltag minimises an object-space error, IPPE the reprojection error) may settle
/// in different minima. Asserted: every translation within 5 % of the range of each other, and
/// at least 85 % of the tags agreeing within 1 % of the range and 3 degrees, counting agreement
/// with either of IPPE's two solutions of the planar ambiguity.
#[test]
fn ippe_and_apriltag_agree_on_the_real_photos() {
    let dir = root().join("../shared/data/apriltag");
    if !dir.is_dir() {
        skip::skip(&format!(
            "{} is missing (the shared AprilTag photos)",
            dir.display()
        ));
        return;
    }
    let mut photos: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "jpg"))
        .collect();
    photos.sort();
    assert_eq!(photos.len(), 3);
    let mut det = TagDetector::new(&LandmarkConfig {
        decimation: 1.0,
        refine_edges: false,
        max_hamming: 2,
        tag_size_m: 0.16,
        ..LandmarkConfig::default()
    })
    .unwrap();
    let (mut n, mut different) = (0, 0);
    let mut rows = Vec::new();
    let (mut worst_t, mut worst_r) = (0.0f64, 0.0f64);
    for photo in &photos {
        let g = read_gray_image(photo).unwrap();
        let k = PinholeIntrinsics {
            width_px: g.width as u32,
            height_px: g.height as u32,
            fx_px: 600.0,
            fy_px: 600.0,
            cx_px: (g.width as f64 - 1.0) / 2.0,
            cy_px: (g.height as f64 - 1.0) / 2.0,
        };
        let found = det.detect_with_pose(&g.view().unwrap(), Some(&k));
        assert!(found.len() >= 10, "{}: {}", photo.display(), found.len());
        for d in &found {
            let Some(at) = d.pose.as_ref() else {
                continue;
            };
            let at = at.camera_from_tag;
            let ippe = ippe_square_poses(&d.corners, 0.16, &k, None).unwrap();
            let range = at.translation.vector.norm();
            let (dt, dr) = pose_difference(&at, &ippe[0].camera_from_tag);
            let side = (0..4)
                .map(|i| {
                    let (a, b) = (d.corners[i], d.corners[(i + 1) % 4]);
                    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
                })
                .fold(f64::INFINITY, f64::min);
            let other = ippe
                .get(1)
                .map(|p| pose_difference(&at, &p.camera_from_tag));
            println!(
                "{} id {}: side {side:.1} px, range {range:.2} m; apriltag vs IPPE {:.1} mm ({:.2} %), \
                 {:.2} deg{}",
                photo.file_name().unwrap().to_string_lossy(),
                d.id,
                dt * 1e3,
                dt / range * 100.0,
                dr.to_degrees(),
                other
                    .map(|(t, r)| format!("; vs IPPE's other {:.1} mm {:.2} deg", t * 1e3, r.to_degrees()))
                    .unwrap_or_default()
            );
            n += 1;
            let r2 = other.map_or(f64::INFINITY, |o| o.1);
            rows.push((photo.display().to_string(), range, dt, dr, r2));
            if dr < 3f64.to_radians() {
                worst_r = worst_r.max(dr.to_degrees());
            } else {
                different += 1;
            }
            worst_t = worst_t.max(dt / range);
        }
    }
    println!(
        "real photos: {n} tags; worst translation difference {:.3} % of range; worst rotation \
         difference {worst_r:.2} deg where the same solution was chosen; {different} not",
        worst_t * 100.0
    );
    assert!(n >= 40, "{n} tags with poses");
    let close = |(_, range, dt, dr, r2): &&(String, f64, f64, f64, f64)| {
        *dt < 0.01 * range && dr.min(*r2) < 3f64.to_radians()
    };
    let agree = rows.iter().filter(close).count();
    let second = rows
        .iter()
        .filter(close)
        .filter(|r| r.3 >= 3f64.to_radians())
        .count();
    println!(
        "real photos: {agree} of {n} agree (1 % of range, 3 degrees), {} with IPPE's best \
         solution and {second} with its second",
        agree - second
    );
    for (photo, range, dt, _, _) in &rows {
        assert!(
            *dt < 0.05 * range,
            "{photo}: translation {dt} m at {range} m"
        );
    }
    assert!(agree * 100 >= 85 * n, "only {agree} of {n} tags agree");
}
