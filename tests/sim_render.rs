//! The Kinect renderer against hand-made scenes: the real apriltag detector finds the rendered tags,
//! the depth follows the geometry and the noise model, the accelerometer follows the pose.

use nalgebra::{Point3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rollator::config::{load_toml, Calibration, CameraMount, KinectCalibration, PerceptionConfig};
use rollator::geometry::{Pose2, Pose3, GRAVITY_M_PER_S2};
use rollator::perception::{ObstacleExtractor, ObstacleScan};
use rollator::sensors::{DepthImage, RgbImage};
use rollator::sim::kinect::test_scenes::{AxisBox, Plane, Shape, ShapeScene, TagQuad};
use rollator::sim::kinect::{
    world_from_camera, DepthOptions, KinectError, KinectRenderer, RenderOptions,
};
use rollator::sim::world::World;
use std::path::Path;

const TAG_SIZE: f64 = 0.165;

fn calibration() -> KinectCalibration {
    load_toml(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("calibration/kinect.toml")
            .as_path(),
    )
    .unwrap()
}

/// A camera `height` above the floor at the world origin, looking along +x, pitched down by `pitch`.
fn camera(height: f64, pitch: f64) -> Pose3 {
    let mount = CameraMount {
        height_m: height,
        ahead_of_rear_axle_m: 0.0,
        left_of_centre_m: 0.0,
        pitch_down_rad: pitch,
        yaw_left_rad: 0.0,
        roll_rad: 0.0,
    };
    world_from_camera(&Pose2::new(0.0, 0.0, 0.0), &mount)
}

fn wall(x: f64, albedo: f32) -> Shape {
    Shape::Plane(Plane {
        point: Point3::new(x, 0.0, 0.0),
        normal: -Vector3::x(),
        albedo,
    })
}

fn grey_image(rgb: &RgbImage) -> apriltag::Image {
    let mut img = apriltag::Image::zeros_with_alignment(rgb.width, rgb.height, 96).unwrap();
    let stride = img.stride();
    let buf = img.as_slice_mut();
    for y in 0..rgb.height {
        for x in 0..rgb.width {
            let p = &rgb.data[(y * rgb.width + x) * 3..][..3];
            let g = 0.299 * p[0] as f32 + 0.587 * p[1] as f32 + 0.114 * p[2] as f32;
            buf[y * stride + x] = g.round().clamp(0.0, 255.0) as u8;
        }
    }
    img
}

struct Found {
    id: u32,
    range: f64,
    centre: [f64; 2],
}

fn detect(rgb: &RgbImage, calib: &KinectCalibration) -> Vec<Found> {
    let mut det = apriltag::Detector::builder()
        .add_family_bits(apriltag::Family::tag_36h11(), 1)
        .build()
        .unwrap();
    // At 640x480 the quad search needs the full resolution to reach 3.5 m at 30-45 degrees
    // (with the default decimation of 2 most tags at 3.5 m, 30 degrees go unseen).
    det.set_decimation(1.0);
    // apriltag puts pixel centres at +0.5, the calibration at integers.
    let params = apriltag::TagParams {
        tagsize: TAG_SIZE,
        fx: calib.rgb.fx_px,
        fy: calib.rgb.fy_px,
        cx: calib.rgb.cx_px + 0.5,
        cy: calib.rgb.cy_px + 0.5,
    };
    det.detect(&grey_image(rgb))
        .iter()
        .map(|d| {
            let t = d
                .estimate_tag_pose(&params)
                .expect("a pose for a detected tag");
            let t = t.translation().data().to_vec();
            Found {
                id: d.id() as u32,
                range: (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt(),
                centre: d.center(),
            }
        })
        .collect()
}

/// A tag `range` ahead of the camera, turned by `angle` about the vertical, on a wall of the same
/// orientation, plus the floor.
fn tag_scene(id: u32, cam: &Pose3, range: f64, angle: f64) -> (ShapeScene, Point3<f64>) {
    let c = Point3::from(cam.translation.vector) + Vector3::x() * range;
    let front = Vector3::new(-angle.cos(), angle.sin(), 0.0);
    let tag = TagQuad::upright(id, c, front, TAG_SIZE).unwrap();
    let scene = ShapeScene::new()
        .with(ShapeScene::floor())
        .with(Shape::Plane(Plane {
            point: c - front * 5e-4,
            normal: front,
            albedo: 0.55,
        }))
        .with(Shape::Tag(tag));
    (scene, c)
}

#[test]
fn the_apriltag_detector_finds_rendered_tags_and_their_range() {
    let calib = calibration();
    let renderer = KinectRenderer::new(&calib, RenderOptions::default()).unwrap();
    let cam = camera(0.495, 0.0);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut id = 3;
    let mut report = Vec::new();
    for range in [0.8, 1.2, 1.8, 2.5, 3.0, 3.5] {
        for angle_deg in [0.0f64, 30.0, -30.0, 45.0, -45.0] {
            id += 13;
            let (scene, centre) = tag_scene(id, &cam, range, angle_deg.to_radians());
            let rgb = renderer.render_rgb(&scene, &renderer.world_from_rgb_camera(&cam), &mut rng);
            let found = detect(&rgb, &calib);
            let truth = (centre - Point3::from(cam.translation.vector)).norm();
            assert_eq!(
                found.len(),
                1,
                "range {range} m, {angle_deg} deg: {} detections",
                found.len()
            );
            let f = &found[0];
            assert_eq!(f.id, id, "range {range} m, {angle_deg} deg");
            let err = (f.range - truth) / truth;
            report.push(format!(
                "{range} m {angle_deg} deg: {:+.2}% centre ({:.2}, {:.2})",
                100.0 * err,
                f.centre[0],
                f.centre[1]
            ));
            assert!(
                err.abs() < 0.03,
                "range {range} m, {angle_deg} deg: {} vs {truth}",
                f.range
            );
            // The tag centre projects onto the image centre.
            assert!(
                (f.centre[0] - calib.rgb.cx_px).abs() < 1.5
                    && (f.centre[1] - calib.rgb.cy_px).abs() < 1.5,
                "{}",
                report.last().unwrap()
            );
        }
    }
    println!("{}", report.join("\n"));
}

#[test]
fn tags_are_area_sampled_not_point_sampled() {
    let calib = calibration();
    let cam = camera(0.495, 0.0);
    let (scene, _) = tag_scene(5, &cam, 3.0, 0.5);
    let levels = |supersampling: u32| {
        let mut opts = RenderOptions::noiseless();
        opts.rgb.supersampling = supersampling;
        opts.rgb.fog_per_m = 0.0;
        let r = KinectRenderer::new(&calib, opts).unwrap();
        let img = r.render_rgb(&scene, &cam, &mut ChaCha8Rng::seed_from_u64(1));
        // Tag window around the image centre.
        let mut seen = std::collections::BTreeSet::new();
        for y in 225..255 {
            for x in 300..340 {
                seen.insert(img.data[(y * img.width + x) * 3]);
            }
        }
        seen.len()
    };
    // Point sampling gives ink, paper and wall only; area sampling gives the partial coverages between.
    assert!(levels(1) <= 3, "{}", levels(1));
    assert!(levels(4) > 10, "{}", levels(4));
}

fn depth_stats(
    img: &DepthImage,
    us: std::ops::Range<usize>,
    vs: std::ops::Range<usize>,
) -> (f64, f64, usize) {
    let vals: Vec<f64> = vs
        .flat_map(|v| us.clone().map(move |u| (u, v)))
        .filter_map(|(u, v)| img.at(u, v).map(f64::from))
        .collect();
    let n = vals.len() as f64;
    let mean = vals.iter().sum::<f64>() / n;
    let var = vals.iter().map(|z| (z - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt(), vals.len())
}

#[test]
fn wall_depth_follows_the_noise_model() {
    let calib = calibration();
    let cam = camera(1.0, 0.0);
    let fb = calib.depth.intrinsics.fx_px * 0.075;
    for z in [1.0, 2.0, 3.0, 3.8] {
        let scene = ShapeScene::new().with(wall(z, 0.5));
        let sigma = 1.4e-3 * z * z;
        // Noise alone: unbiased, spread sigma.
        let mut opts = RenderOptions::default();
        opts.depth.quantize = false;
        let r = KinectRenderer::new(&calib, opts).unwrap();
        let img = r.render_depth(&scene, &cam, &mut ChaCha8Rng::seed_from_u64(3));
        let (mean, sd, n) = depth_stats(&img, 100..540, 100..380);
        assert!(n > 120_000, "{n}");
        assert!(
            (mean - z).abs() < 4.0 * sigma / (n as f64).sqrt() + 1e-5,
            "z {z}: mean {mean}"
        );
        assert!(
            (sd / sigma - 1.0).abs() < 0.05,
            "z {z}: sd {sd} sigma {sigma}"
        );
        // With quantisation: every value on the disparity lattice, the spread sigma plus the step's share.
        let r = KinectRenderer::new(&calib, RenderOptions::default()).unwrap();
        let img = r.render_depth(&scene, &cam, &mut ChaCha8Rng::seed_from_u64(4));
        let (mean, sd, n) = depth_stats(&img, 100..540, 100..380);
        let step_z = z * z * 0.125 / fb;
        let total = (sigma * sigma + step_z * step_z / 12.0).sqrt();
        assert!((mean - z).abs() < 0.1 * total, "z {z}: mean {mean}");
        assert!(
            sd > 0.8 * total && sd < 1.25 * total,
            "z {z}: sd {sd} expected about {total}"
        );
        let dropped = img.metres.len() - img.metres.iter().filter(|&&v| v > 0.0).count();
        assert!(dropped > 100 && dropped < 2000, "random dropout {dropped}");
        for &v in img.metres.iter().filter(|&&v| v > 0.0).take(5000) {
            let steps = fb / v as f64 / 0.125;
            assert!(
                (steps - steps.round()).abs() < 2e-3,
                "{v} is not on the lattice"
            );
        }
        assert!(n > 120_000);
    }
}

#[test]
fn floor_depth_is_analytic_and_out_of_range_is_zero() {
    let calib = calibration();
    let k = calib.depth.intrinsics;
    let r = KinectRenderer::new(&calib, RenderOptions::noiseless()).unwrap();
    let h = 0.495;
    let scene = ShapeScene::new().with(ShapeScene::floor());
    let img = r.render_depth(&scene, &camera(h, 0.0), &mut ChaCha8Rng::seed_from_u64(1));
    let mut valid = 0;
    for v in 0..img.height {
        let analytic = if v as f64 > k.cy_px {
            h * k.fy_px / (v as f64 - k.cy_px)
        } else {
            f64::INFINITY
        };
        for u in 0..img.width {
            match img.at(u, v) {
                Some(z) => {
                    valid += 1;
                    assert!(
                        (z as f64 - analytic).abs() < 1e-5 * analytic,
                        "({u}, {v}): {z} vs {analytic}"
                    );
                }
                None => assert!(
                    analytic > calib.depth.max_range_m - 1e-6,
                    "({u}, {v}) missing, analytic {analytic}"
                ),
            }
        }
    }
    // Rows from z = 4 m (v = 312) down: 168 rows.
    assert_eq!(valid, 168 * 640);
    // Walls too near and too far give no return at all.
    for x in [0.5, 4.3] {
        let img = r.render_depth(
            &ShapeScene::new().with(wall(x, 0.5)),
            &camera(1.0, 0.0),
            &mut ChaCha8Rng::seed_from_u64(1),
        );
        assert!(img.metres.iter().all(|&z| z == 0.0), "wall at {x}");
    }
    // Pitched down by 30 degrees from 0.495 m the nearest floor is closer than 0.8 m: zeros there.
    let img = r.render_depth(
        &scene,
        &camera(h, 30f64.to_radians()),
        &mut ChaCha8Rng::seed_from_u64(1),
    );
    assert_eq!(img.at(320, 479), None);
    assert!(img.at(320, 240).is_some());
}

#[test]
fn the_far_side_of_a_silhouette_is_dropped() {
    let calib = calibration();
    let r = KinectRenderer::new(&calib, RenderOptions::noiseless()).unwrap();
    let scene = ShapeScene::new()
        .with(wall(3.0, 0.5))
        .with(Shape::Box(AxisBox {
            min: Point3::new(1.5, -0.2, 0.7),
            max: Point3::new(1.8, 0.2, 1.3),
            albedo: 0.4,
        }));
    let img = r.render_depth(&scene, &camera(1.0, 0.0), &mut ChaCha8Rng::seed_from_u64(1));
    for v in [150, 240, 300] {
        let row: Vec<f32> = (0..img.width)
            .map(|u| img.metres[v * img.width + u])
            .collect();
        let box_px: Vec<usize> = (0..row.len())
            .filter(|&u| (row[u] - 1.5).abs() < 1e-4)
            .collect();
        let (a, b) = (box_px[0], *box_px.last().unwrap());
        assert_eq!(box_px.len(), b - a + 1, "the box is one run");
        assert!(((b - a + 1) as f64 - 0.4 * 585.0 / 1.5).abs() < 2.0);
        assert_eq!((row[a - 1], row[b + 1]), (0.0, 0.0), "row {v}");
        assert!(
            (row[a - 2] - 3.0).abs() < 1e-4 && (row[b + 2] - 3.0).abs() < 1e-4,
            "row {v}"
        );
        assert!(row[..a - 1]
            .iter()
            .chain(&row[b + 2..])
            .all(|&z| (z - 3.0).abs() < 1e-4));
    }
    // Top and bottom silhouettes too.
    let col: Vec<f32> = (0..img.height)
        .map(|v| img.metres[v * img.width + 320])
        .collect();
    let box_px: Vec<usize> = (0..col.len())
        .filter(|&v| (col[v] - 1.5).abs() < 1e-4)
        .collect();
    let (a, b) = (box_px[0], *box_px.last().unwrap());
    assert_eq!((col[a - 1], col[b + 1]), (0.0, 0.0));
}

#[test]
fn the_accelerometer_measures_gravity_in_the_camera_frame() {
    let calib = calibration();
    let r = KinectRenderer::new(&calib, RenderOptions::noiseless()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let g = GRAVITY_M_PER_S2;
    let f = r.accelerometer(&camera(0.495, 0.0), &Vector3::zeros(), &mut rng);
    assert!((f - Vector3::new(0.0, -g, 0.0)).norm() < 1e-12, "{f}");
    for deg in [10.0f64, 30.0, -20.0] {
        let th = deg.to_radians();
        let f = r.accelerometer(&camera(0.495, th), &Vector3::zeros(), &mut rng);
        let expected = Vector3::new(0.0, -g * th.cos(), -g * th.sin());
        assert!((f - expected).norm() < 1e-12, "{deg}: {f} vs {expected}");
    }
    // Braking at 2 m/s^2 while heading along +y: a level camera feels it backwards along its z.
    let cam = world_from_camera(
        &Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2),
        &calib.mount,
    );
    let f = r.accelerometer(&cam, &Vector3::new(0.0, -2.0, 0.0), &mut rng);
    assert!((f - Vector3::new(0.0, -g, -2.0)).norm() < 1e-12, "{f}");
    // Noise: seeded, zero mean, the configured spread.
    let r = KinectRenderer::new(&calib, RenderOptions::default()).unwrap();
    let samples: Vec<Vector3<f64>> = (0..4000)
        .map(|_| r.accelerometer(&camera(0.495, 0.0), &Vector3::zeros(), &mut rng))
        .collect();
    let mean = samples.iter().sum::<Vector3<f64>>() / samples.len() as f64;
    assert!((mean - Vector3::new(0.0, -g, 0.0)).norm() < 0.003, "{mean}");
    let sd = (samples.iter().map(|s| (s.x - mean.x).powi(2)).sum::<f64>() / 3999.0).sqrt();
    assert!(
        (sd / r.options().accel_noise_sigma - 1.0).abs() < 0.08,
        "{sd}"
    );
}

#[test]
fn same_seed_same_images_other_seed_other_noise() {
    let calib = calibration();
    let r = KinectRenderer::new(&calib, RenderOptions::default()).unwrap();
    let scene = rollator::sim::kinect::test_scenes::demo_room();
    let cam = r.world_from_camera(&Pose2::new(0.0, 0.0, 0.0));
    let frame = |seed| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (
            r.render_depth(&scene, &cam, &mut rng),
            r.render_rgb(&scene, &cam, &mut rng),
        )
    };
    let (d1, c1) = frame(11);
    let (d2, c2) = frame(11);
    let (d3, c3) = frame(12);
    assert!(d1
        .metres
        .iter()
        .zip(&d2.metres)
        .all(|(a, b)| a.to_bits() == b.to_bits()));
    assert_eq!(c1, c2);
    assert_ne!(d1, d3);
    assert_ne!(c1, c3);
}

#[test]
fn bad_options_and_calibrations_are_refused() {
    let calib = calibration();
    let mut o = RenderOptions::default();
    o.rgb.supersampling = 0;
    assert!(matches!(
        KinectRenderer::new(&calib, o),
        Err(KinectError::BadOption {
            name: "rgb.supersampling",
            ..
        })
    ));
    let o = RenderOptions {
        depth: DepthOptions {
            dropout_probability: 1.5,
            ..DepthOptions::default()
        },
        ..RenderOptions::default()
    };
    assert!(KinectRenderer::new(&calib, o).is_err());
    let mut o = RenderOptions::default();
    o.rgb.blur_sigma_px = f32::NAN;
    assert!(KinectRenderer::new(&calib, o).is_err());
    for k in [0, 65] {
        let mut o = RenderOptions::default();
        o.depth.decimation = k;
        assert!(matches!(
            KinectRenderer::new(&calib, o),
            Err(KinectError::BadOption {
                name: "depth.decimation",
                ..
            })
        ));
    }
    let mut c = calib;
    c.depth.intrinsics.fx_px = 0.0;
    assert!(matches!(
        KinectRenderer::new(&c, RenderOptions::default()),
        Err(KinectError::BadIntrinsics {
            camera: "depth",
            ..
        })
    ));
    let mut c = calib;
    c.depth.max_range_m = 0.5;
    assert!(KinectRenderer::new(&c, RenderOptions::default()).is_err());
    // A pose with NaNs renders an empty depth image rather than panicking.
    let r = KinectRenderer::new(&calib, RenderOptions::default()).unwrap();
    let mut bad = Pose3::identity();
    bad.translation.vector.x = f64::NAN;
    let img = r.render_depth(
        &ShapeScene::new().with(wall(2.0, 0.5)),
        &bad,
        &mut ChaCha8Rng::seed_from_u64(1),
    );
    assert!(img.metres.iter().all(|&z| z == 0.0));
    let _ = r.render_rgb(
        &ShapeScene::new().with(wall(2.0, 0.5)),
        &bad,
        &mut ChaCha8Rng::seed_from_u64(1),
    );
}

/// How a decimated render compares with the full render on the sampled grid.
#[derive(Debug, Default, PartialEq)]
struct GridDiff {
    /// Sampled pixels with the full render's depth (within `tol`).
    same: usize,
    /// Sampled pixels the full render dropped (edge) that the decimated one kept.
    kept_drop: usize,
    /// Any other difference on the grid.
    other: usize,
    /// Non-zero pixels off the grid.
    off_grid: usize,
}

fn grid_diff(full: &DepthImage, sparse: &DepthImage, k: usize, tol: f32) -> GridDiff {
    assert_eq!((sparse.width, sparse.height), (full.width, full.height));
    assert_eq!(sparse.metres.len(), full.metres.len());
    let mut d = GridDiff::default();
    for v in 0..full.height {
        for u in 0..full.width {
            let i = v * full.width + u;
            let (a, b) = (full.metres[i], sparse.metres[i]);
            if u % k != 0 || v % k != 0 {
                d.off_grid += (b != 0.0) as usize;
            } else if (a == 0.0 && b == 0.0) || (a - b).abs() <= tol {
                d.same += 1;
            } else if a == 0.0 {
                d.kept_drop += 1;
            } else {
                d.other += 1;
            }
        }
    }
    d
}

/// Obstacle points of `image` through the perception at decimation `k` (nominal floor).
fn obstacle_points(calib: &KinectCalibration, image: &DepthImage, k: u32) -> ObstacleScan {
    let config = PerceptionConfig {
        decimation: k,
        ..PerceptionConfig::default()
    };
    let mut ex = ObstacleExtractor::from_calibration(calib, &config).unwrap();
    ex.extract(image, None).unwrap().clone()
}

/// Depth decimation k renders exactly the pixels the perception reads at decimation k: with
/// noise off, the perception at decimation k finds the same points in the decimated image as in
/// the full one (bit for bit), along the obstacle course. Without edge drops the sampled pixels
/// are the full render's exactly; with them, a sampled pixel next to a feature narrower than k
/// may keep a depth the full render drops (the documented caveat), which is rare.
#[test]
fn decimated_depth_is_what_the_decimated_perception_reads() {
    let world = World::builtin("obstacle-course").unwrap();
    let calib = Calibration::builtin().kinect;
    // Along the route: the start (looking up the lane), then among the furniture.
    let route = world.route().sample_poses(0.05, 0.25);
    let poses: Vec<Pose2> = (0..8).map(|i| route[i * route.len() / 8]).collect();
    let mut o = RenderOptions::noiseless();
    o.depth.edge_jump_m = f64::INFINITY;
    let no_edges = KinectRenderer::new(&calib, o).unwrap();
    let with_edges = KinectRenderer::new(&calib, RenderOptions::noiseless()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for k in [2u32, 3, 4, 7, 10] {
        let (mut grid, mut edge_drops, mut kept_drops) = (0, 0, 0);
        for &pose in &poses {
            let cam = no_edges.world_from_camera(&pose);
            for (renderer, edges) in [(&no_edges, false), (&with_edges, true)] {
                let full = renderer.render_depth(&world, &cam, &mut rng);
                let mut o = *renderer.options();
                o.depth.decimation = k;
                let sparse = KinectRenderer::new(&calib, o)
                    .unwrap()
                    .render_depth(&world, &cam, &mut rng);
                let d = grid_diff(&full, &sparse, k as usize, 0.0);
                let at = format!("k {k}, edges {edges}, {pose:?}: {d:?}");
                assert_eq!((d.off_grid, d.other), (0, 0), "{at}");
                let a = obstacle_points(&calib, &full, k);
                let b = obstacle_points(&calib, &sparse, k);
                assert_eq!(a.counts.sampled, d.same + d.kept_drop, "{at}");
                if !edges {
                    assert_eq!(d.kept_drop, 0, "{at}");
                    assert_eq!(a, b, "{at}");
                    continue;
                }
                // Every point of the full render is there, in the same order; the extra ones
                // are the kept drops that land in the height band.
                let mut extra = b.points.iter();
                for p in &a.points {
                    assert!(extra.any(|q| q == p), "{at}: {p} missing");
                }
                assert!(b.points.len() - a.points.len() <= d.kept_drop, "{at}");
                assert_eq!(a.counts.no_return, b.counts.no_return + d.kept_drop, "{at}");
                grid += d.same + d.kept_drop;
                kept_drops += d.kept_drop;
                // Grid pixels the edge test drops at full resolution.
                let bare = no_edges.render_depth(&world, &cam, &mut rng);
                edge_drops += (0..full.metres.len())
                    .filter(|&i| {
                        let (u, v) = (i % full.width, i / full.width);
                        u % k as usize == 0
                            && v % k as usize == 0
                            && full.metres[i] == 0.0
                            && bare.metres[i] > 0.0
                    })
                    .count();
            }
        }
        println!("k {k}: {kept_drops} of {edge_drops} edge drops kept, {grid} grid pixels");
        // The edge test is exercised, and the decimated one reproduces (nearly) all its drops.
        assert!(edge_drops > 20, "k {k}: only {edge_drops} edge drops");
        assert!(
            kept_drops * 20 <= edge_drops && kept_drops * 1000 <= grid,
            "k {k}: {kept_drops} of {edge_drops} edge drops missed ({grid} grid pixels)"
        );
    }
}

/// With the default noise, decimated pixels follow the same noise model, quantisation and
/// random dropout as full-resolution ones; only the pixels on the grid are rendered.
#[test]
fn decimated_depth_keeps_the_noise_model() {
    let calib = calibration();
    let cam = camera(1.0, 0.0);
    let z = 2.0;
    let scene = ShapeScene::new().with(wall(z, 0.5));
    let mut o = RenderOptions::default();
    o.depth.quantize = false;
    o.depth.dropout_probability = 0.02;
    o.depth.decimation = 2;
    let r = KinectRenderer::new(&calib, o).unwrap();
    let img = r.render_depth(&scene, &cam, &mut ChaCha8Rng::seed_from_u64(3));
    let on_grid: Vec<f64> = (0..img.height)
        .step_by(2)
        .flat_map(|v| (0..img.width).step_by(2).map(move |u| (u, v)))
        .map(|(u, v)| img.metres[v * img.width + u] as f64)
        .collect();
    assert_eq!(on_grid.len(), 320 * 240);
    let nonzero = img.metres.iter().filter(|&&v| v != 0.0).count();
    let kept: Vec<f64> = on_grid.iter().copied().filter(|&v| v > 0.0).collect();
    assert_eq!(nonzero, kept.len(), "only grid pixels are rendered");
    let dropped = (on_grid.len() - kept.len()) as f64 / on_grid.len() as f64;
    assert!((dropped - 0.02).abs() < 0.003, "dropout {dropped}");
    let n = kept.len() as f64;
    let mean = kept.iter().sum::<f64>() / n;
    let sd = (kept.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let sigma = 1.4e-3 * z * z;
    assert!((mean - z).abs() < 4.0 * sigma / n.sqrt(), "mean {mean}");
    assert!((sd / sigma - 1.0).abs() < 0.05, "sd {sd} sigma {sigma}");
}
