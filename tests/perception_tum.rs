//! The perception pipeline on synthetic scenes with known geometry and on real Kinect v1 frames
//! (TUM RGB-D fr2/desk excerpt, see its PROVENANCE.txt).

mod skip;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rollator::config::{CameraMount, DepthCamera, PerceptionConfig, PinholeIntrinsics};
use rollator::dataset::{Dataset, DatasetConfig};
use rollator::eval::report::interpolate_pose;
use rollator::geometry::{Pose3, GRAVITY_M_PER_S2};
use rollator::perception::{FloorEstimate, FloorSource, ObstacleExtractor, PerceptionError};
use rollator::sensors::{AccelSample, DepthImage};
use std::path::{Path, PathBuf};

const FX: f64 = 585.0;
const CX: f64 = 319.5;
const CY: f64 = 239.5;
const HEIGHT: f64 = 0.495;
const AHEAD: f64 = 0.41;

/// The walker's Kinect as `calibration/kinect.toml` describes it.
fn kinect() -> DepthCamera {
    DepthCamera {
        intrinsics: PinholeIntrinsics {
            width_px: 640,
            height_px: 480,
            fx_px: FX,
            fy_px: FX,
            cx_px: CX,
            cy_px: CY,
        },
        min_range_m: 0.8,
        max_range_m: 4.0,
    }
}

fn mount(pitch_down_rad: f64) -> Pose3 {
    CameraMount {
        height_m: HEIGHT,
        ahead_of_rear_axle_m: AHEAD,
        left_of_centre_m: 0.0,
        pitch_down_rad,
        yaw_left_rad: 0.0,
        roll_rad: 0.0,
    }
    .walker_from_camera()
}

/// Every pixel its own point (no merging): these tests count pixels.
fn extractor(nominal: Pose3) -> ObstacleExtractor {
    let every_pixel = PerceptionConfig {
        merge_m: 0.0,
        ..PerceptionConfig::default()
    };
    ObstacleExtractor::new(&kinect(), nominal, &every_pixel).unwrap()
}

/// The accelerometer of a camera at rest: +g along up, in the camera frame.
fn accel_at_rest(walker_from_camera: &Pose3) -> AccelSample {
    AccelSample {
        t: 0.0,
        specific_force: walker_from_camera.rotation.inverse()
            * Vector3::new(0.0, 0.0, GRAVITY_M_PER_S2),
    }
}

/// A table top: a horizontal rectangle of zero thickness, walker frame.
struct Table {
    height: f64,
    x: (f64, f64),
    half_width: f64,
}

/// Scene in the walker frame: the floor z = 0, optionally a wall x = `wall_x` facing the
/// walker, optionally a table top.
struct Scene {
    wall_x: Option<f64>,
    table: Option<Table>,
}

/// Ray-casts the scene: the Kinect's depth (camera z) of the nearest surface, 0 for no hit.
fn render(walker_from_camera: &Pose3, scene: &Scene) -> DepthImage {
    let mut img = DepthImage::new(640, 480);
    let o = walker_from_camera.translation.vector;
    for v in 0..480 {
        for u in 0..640 {
            // Ray with camera z = 1: the parameter t along it is the depth.
            let r = walker_from_camera.rotation
                * Vector3::new((u as f64 - CX) / FX, (v as f64 - CY) / FX, 1.0);
            let mut best = f64::INFINITY;
            if r.z < 0.0 {
                best = best.min(-o.z / r.z);
            }
            if let Some(x) = scene.wall_x {
                if r.x > 0.0 {
                    best = best.min((x - o.x) / r.x);
                }
            }
            if let Some(t) = &scene.table {
                let s = (t.height - o.z) / r.z;
                let p = o + s * r;
                if s > 0.0 && p.x >= t.x.0 && p.x <= t.x.1 && p.y.abs() <= t.half_width {
                    best = best.min(s);
                }
            }
            if best.is_finite() {
                img.metres[v * 640 + u] = best as f32;
            }
        }
    }
    img
}

#[test]
fn level_floor_gives_no_obstacles() {
    // The analytic floor of a level camera h above it: rows below the horizon see depth
    // z = h fy / (v - cy); rows at or above it see nothing.
    let mut img = DepthImage::new(640, 480);
    for v in 0..480 {
        let dv = v as f64 - CY;
        if dv > 0.0 {
            let z = (HEIGHT * FX / dv) as f32;
            img.metres[v * 640..(v + 1) * 640].fill(z);
        }
    }
    // The ray caster agrees with the formula (it is used for the scenes below).
    let cast = render(
        &mount(0.0),
        &Scene {
            wall_x: None,
            table: None,
        },
    );
    let worst = img
        .metres
        .iter()
        .zip(&cast.metres)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(worst < 1e-4, "ray caster off by {worst} m");

    let mut ex = extractor(mount(0.0));
    let s = ex.extract(&img, None).unwrap();
    // Rows 240..480: depth 0.495 * 585 / (v - 239.5) runs from 579 m down to 1.21 m; only rows
    // with depth <= 4 m (v >= 312) are in range: 168 rows of 640 pixels.
    assert_eq!(s.counts.valid, 168 * 640, "{:?}", s.counts);
    assert_eq!(s.counts.out_of_band_low, s.counts.valid);
    assert!(s.points.is_empty());
    assert_eq!(s.floor_source, FloorSource::Nominal);
}

#[test]
fn pitched_floor_needs_the_accelerometer() {
    let nominal = mount(0.0);
    for deg in [5.0f64, 7.5, 10.0] {
        let truth = mount(deg.to_radians());
        let img = render(
            &truth,
            &Scene {
                wall_x: None,
                table: None,
            },
        );
        let mut ex = extractor(nominal);
        let with = ex
            .extract(&img, Some(&accel_at_rest(&truth)))
            .unwrap()
            .clone();
        assert_eq!(with.floor_source, FloorSource::Gravity);
        assert!(with.counts.valid > 50_000, "{deg} deg: {:?}", with.counts);
        assert!(
            with.points.is_empty(),
            "{deg} deg with accelerometer: {} false obstacles",
            with.points.len()
        );
        // Trusting the level mount instead lifts the floor into the band. Seen: every valid
        // point (5 deg: 140 160, 7.5 deg: 156 160, 10 deg: 172 800) becomes a false obstacle,
        // since even the nearest visible floor (about 1 m ahead) rises by d sin(pitch) > 0.05 m.
        let without = ex.extract(&img, None).unwrap();
        assert_eq!(without.floor_source, FloorSource::Nominal);
        assert!(
            without.points.len() > without.counts.valid / 4,
            "{deg} deg without accelerometer: only {} of {} points in the band",
            without.points.len(),
            without.counts.valid
        );
        eprintln!(
            "pitch {deg} deg: {} valid, {} false obstacles without the accelerometer, {} with",
            without.counts.valid,
            without.points.len(),
            with.points.len()
        );
        // A bump (norm 15 m/s^2) is not trusted: nominal mount, counted.
        let mut bump = accel_at_rest(&truth);
        bump.specific_force *= 15.0 / GRAVITY_M_PER_S2;
        let s = ex.extract(&img, Some(&bump)).unwrap();
        assert_eq!(s.floor_source, FloorSource::RejectedAccel);
        assert_eq!(ex.accel_rejected(), 1);
    }
}

#[test]
fn wall_two_metres_ahead() {
    let scene = Scene {
        wall_x: Some(AHEAD + 2.0),
        table: None,
    };
    let img = render(&mount(0.0), &scene);
    let mut ex = extractor(mount(0.0));
    let s = ex.extract(&img, None).unwrap();
    assert!(!s.points.is_empty());
    let (mut ymin, mut ymax) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in &s.points {
        assert!((p.x - 2.41).abs() < 1e-4, "wall point at x = {}", p.x);
        ymin = ymin.min(p.y);
        ymax = ymax.max(p.y);
    }
    // The outermost columns u = 0 and 639 are 319.5 px off centre: y = 2 * 319.5 / 585 =
    // 1.092 m either side (the 57.4 degree horizontal field of view).
    let edge = 2.0 * 319.5 / FX;
    assert!(
        (ymax - edge).abs() < 1e-4 && (ymin + edge).abs() < 1e-4,
        "{ymin} {ymax}"
    );
    // Rows whose wall height 0.495 - 2 (v - 239.5) / 585 lies in [0.05, 2]: all rows from the
    // top (1.314 m) down to v = 369 (0.052 m); the floor in front of the wall (v >= 385) and
    // the foot of the wall are below the band.
    assert_eq!(s.points.len(), 370 * 640, "{:?}", s.counts);
    assert_eq!(s.counts.out_of_band_high, 0);
    // Merged (the default), each column's 370 returns are one point, at the same place.
    let mut merging =
        ObstacleExtractor::new(&kinect(), mount(0.0), &PerceptionConfig::default()).unwrap();
    let m = merging.extract(&img, None).unwrap();
    assert_eq!(m.points.len(), 640, "{:?}", m.counts);
    assert_eq!((m.counts.obstacle, m.counts.merged), (370 * 640, 369 * 640));
    assert!(m.points.iter().all(|p| (p.x - 2.41).abs() < 1e-4));
}

#[test]
fn table_top_survives_the_band_and_the_floor_does_not() {
    let table = Table {
        height: 0.74,
        x: (1.5, 2.5),
        half_width: 0.6,
    };
    let scene = Scene {
        wall_x: None,
        table: Some(table),
    };
    let img = render(&mount(0.0), &scene);
    let mut ex = extractor(mount(0.0));
    let s = ex.extract(&img, None).unwrap();
    // Every point in the band is on the table top (seen from below by the 0.495 m camera).
    assert!(s.points.len() > 5_000, "{:?}", s.counts);
    for p in &s.points {
        assert!(
            p.x >= 1.5 - 1e-4 && p.x <= 2.5 + 1e-4 && p.y.abs() <= 0.6 + 1e-4,
            "{p}"
        );
    }
    // The rest is floor, all below the band.
    assert_eq!(
        s.counts.valid,
        s.points.len() + s.counts.out_of_band_low,
        "{:?}",
        s.counts
    );
    assert!(s.counts.out_of_band_low > 50_000);
    // A band that ends below the table top drops it.
    let low_band = PerceptionConfig {
        decimation: 1,
        min_height_m: 0.05,
        max_height_m: 0.7,
        merge_m: 0.0,
    };
    let mut ex = ObstacleExtractor::new(&kinect(), mount(0.0), &low_band).unwrap();
    let s2 = ex.extract(&img, None).unwrap();
    assert!(s2.points.is_empty());
}

#[test]
fn corrupt_depths_are_counted_and_a_wrong_size_is_an_error() {
    let mut img = render(
        &mount(0.0),
        &Scene {
            wall_x: Some(2.41),
            table: None,
        },
    );
    let mut ex = extractor(mount(0.0));
    let clean = ex.extract(&img, None).unwrap().counts;
    // Overwrite four wall pixels (in the band) with garbage.
    for (i, d) in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, -1.0]
        .into_iter()
        .enumerate()
    {
        img.metres[100 * 640 + 10 + i] = d;
    }
    let s = ex.extract(&img, None).unwrap();
    assert_eq!(s.counts.invalid, 4);
    assert_eq!(s.counts.valid, clean.valid - 4);
    assert_eq!(s.counts.obstacle, clean.obstacle - 4);
    assert!(s.points.iter().all(|p| p.x.is_finite() && p.y.is_finite()));
    // Every sampled pixel is accounted for exactly once.
    let c = s.counts;
    assert_eq!(
        c.sampled,
        c.no_return + c.invalid + c.out_of_range + c.valid
    );
    assert_eq!(c.valid, c.out_of_band_low + c.obstacle + c.out_of_band_high);

    let small = DepthImage::new(320, 240);
    assert_eq!(
        ex.extract(&small, None).unwrap_err(),
        PerceptionError::ImageSize {
            width: 640,
            height: 480,
            found_width: 320,
            found_height: 240
        }
    );
}

fn data_dir() -> Option<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(|p| p.join("shared/data/tum_fr2_desk"))?;
    if dir.join("depth.txt").is_file() {
        Some(dir)
    } else {
        skip::skip(&format!("{} not found", dir.display()));
        None
    }
}

/// A "walker frame" for a hand-held camera: origin on the floor (the mocap world's z = 0)
/// straight below the camera, x along the camera's forward direction projected onto the floor,
/// z up. Returns `walker_from_camera`.
fn walker_from_camera(world_from_camera: &Pose3) -> Pose3 {
    let c = world_from_camera.translation.vector;
    let fwd = world_from_camera.rotation * Vector3::z();
    let yaw = fwd.y.atan2(fwd.x);
    let world_from_walker = Isometry3::from_parts(
        Translation3::new(c.x, c.y, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
    );
    world_from_walker.inverse() * world_from_camera
}

/// Real Kinect v1 frames of fr2/desk with the mocap ground truth as the camera pose.
///
/// Checked on the data (3 frames, full resolution, the walker Kinect's 0.8-4 m range):
/// - the mocap world is z-up with the floor at z = 0: the lowest image rows, which see the
///   floor, back-project to a median world height of -0.02 m (10-90% -0.04..0.00 m in
///   frame 2's rows 300-479), so the floor sits within about 2 cm of z = 0;
/// - the camera is 1.478, 1.483 and 1.449 m above that floor, pitched 27.0, 26.2 and 33.0 deg
///   down (forward axis z component -0.45, -0.44, -0.54);
/// - the desk top is at 0.71-0.75 m (median per row band), 1.1-1.5 m from the camera.
///
/// Numbers seen (frames 0, 1, 2; walker x is the horizontal distance ahead of the camera):
/// - default band [0.05, 2] m: valid points 193 174 / 188 354 / 235 409, obstacle points
///   166 897 / 153 310 / 119 863;
/// - floor rows (frames 0, 1: rows 420-479, 29 698 / 29 548 points; frame 2: rows 300-479,
///   100 409 points): 80.1% / 77.3% / 99.3% below the band, only 1.41% / 0.74% / 0.74% at
///   0.05-0.3 m (the rest of frames 0 and 1's bottom rows is the desk's front edge at 0.7 m);
/// - desk band 0.65-0.85 m: 125 716 / 113 866 / 74 339 points, median walker x 1.09 / 1.18 /
///   1.40 m, 100.0% of them 0.5-3 m ahead of the camera.
#[test]
fn tum_fr2_desk_finds_the_desk_not_the_floor() {
    let Some(dir) = data_dir() else { return };
    let config = DatasetConfig {
        groundtruth: Some("groundtruth_excerpt.txt".into()),
        ..DatasetConfig::default()
    };
    let ds = Dataset::open_with_config(&dir, config).unwrap();
    let gt = ds.ground_truth().expect("ground truth").clone();
    // TUM registers depth to the RGB camera, whose calibrated fr2 intrinsics these are
    // (PROVENANCE.txt); the range limits are the walker Kinect's.
    let camera = DepthCamera {
        intrinsics: PinholeIntrinsics {
            width_px: 640,
            height_px: 480,
            fx_px: 520.9,
            fy_px: 521.0,
            cx_px: 325.1,
            cy_px: 249.7,
        },
        min_range_m: 0.8,
        max_range_m: 4.0,
    };
    // The lowest rows see the floor; in frame 2 (pitched 33 deg) everything from row 300 down.
    let floor_rows = [420usize, 420, 300];
    let n = ds.depth_index().len();
    assert_eq!(n, 3);
    for (i, &first_floor_row) in floor_rows.iter().enumerate() {
        let frame = ds.load_depth(i).unwrap();
        let world_from_camera = interpolate_pose(&gt, frame.t).expect("frame inside ground truth");
        let height = world_from_camera.translation.vector.z;
        let fwd = world_from_camera.rotation * Vector3::z();
        assert!(
            (1.2..=1.6).contains(&height),
            "camera {height} m above the floor"
        );
        let pose = walker_from_camera(&world_from_camera);
        let floor = FloorEstimate::nominal(&pose);

        let mut ex = ObstacleExtractor::new(&camera, pose, &PerceptionConfig::default()).unwrap();
        let all = ex.extract_with_floor(&frame.image, &floor).unwrap().clone();

        // The floor rows alone: most of their points must fall below the band, and next to none
        // may land just above the floor (0.05-0.3 m), which is where a misplaced floor plane
        // would put them; the rest of those rows is the desk's front edge at 0.7 m.
        let mut bottom = frame.image.clone();
        bottom.metres[..first_floor_row * 640].fill(0.0);
        let b = ex.extract_with_floor(&bottom, &floor).unwrap().counts;
        let below = b.out_of_band_low as f64 / b.valid as f64;
        let near_floor_band = PerceptionConfig {
            decimation: 1,
            min_height_m: 0.05,
            max_height_m: 0.3,
            merge_m: 0.0,
        };
        let mut near_ex = ObstacleExtractor::new(&camera, pose, &near_floor_band).unwrap();
        let near = near_ex
            .extract_with_floor(&bottom, &floor)
            .unwrap()
            .counts
            .obstacle as f64
            / b.valid as f64;

        // The desk: a band around a desk's height.
        let desk_band = PerceptionConfig {
            decimation: 1,
            min_height_m: 0.65,
            max_height_m: 0.85,
            merge_m: 0.0,
        };
        let mut desk_ex = ObstacleExtractor::new(&camera, pose, &desk_band).unwrap();
        let desk = desk_ex.extract_with_floor(&frame.image, &floor).unwrap();
        let mut xs: Vec<f64> = desk.points.iter().map(|p| p.x).collect();
        xs.sort_by(f64::total_cmp);
        let median_x = xs[xs.len() / 2];
        let in_front =
            xs.iter().filter(|x| (0.5..=3.0).contains(*x)).count() as f64 / xs.len() as f64;
        eprintln!(
            "frame {i}: camera {height:.3} m up, pitched {:.1} deg down; valid {} obstacle {}; \
             floor rows {}..480: {} valid, {:.1}% below the band, {:.2}% at 0.05-0.3 m; desk band: {} points, median x {median_x:.2} m, \
             {:.1}% in 0.5-3 m",
            (-fwd.z).asin().to_degrees(),
            all.counts.valid,
            all.counts.obstacle,
            first_floor_row,
            b.valid,
            100.0 * below,
            100.0 * near,
            xs.len(),
            100.0 * in_front
        );
        assert!(
            b.valid > 15_000,
            "frame {i}: floor rows hold {} points",
            b.valid
        );
        assert!(
            below > 0.7,
            "frame {i}: {:.1}% of the floor rows below the band",
            100.0 * below
        );
        assert!(
            near < 0.03,
            "frame {i}: {:.2}% of the floor rows at 0.05-0.3 m",
            100.0 * near
        );
        assert!(
            xs.len() > 50_000,
            "frame {i}: only {} desk points",
            xs.len()
        );
        assert!(
            (0.5..=3.0).contains(&median_x),
            "frame {i}: desk median x {median_x}"
        );
        assert!(
            in_front > 0.95,
            "frame {i}: {:.1}% of desk points 0.5-3 m ahead",
            100.0 * in_front
        );
        assert!(all.counts.obstacle > 50_000);
    }
}
