use super::*;
use crate::config::{CameraMount, PinholeIntrinsics};
use crate::geometry::GRAVITY_M_PER_S2;
use nalgebra::{Point3, Vector3};

fn camera() -> DepthCamera {
    DepthCamera {
        intrinsics: PinholeIntrinsics {
            width_px: 640,
            height_px: 480,
            fx_px: 585.0,
            fy_px: 585.0,
            cx_px: 319.5,
            cy_px: 239.5,
        },
        min_range_m: 0.8,
        max_range_m: 4.0,
    }
}

fn mount(pitch_down_rad: f64, yaw_left_rad: f64, roll_rad: f64) -> CameraMount {
    CameraMount {
        height_m: 0.495,
        ahead_of_rear_axle_m: 0.41,
        left_of_centre_m: 0.0,
        pitch_down_rad,
        yaw_left_rad,
        roll_rad,
    }
}

/// What the accelerometer of a camera at rest with pose `walker_from_camera` reads.
fn accel_at_rest(walker_from_camera: &Pose3) -> Vector3<f64> {
    walker_from_camera.rotation.inverse() * Vector3::new(0.0, 0.0, GRAVITY_M_PER_S2)
}

#[test]
fn level_camera_reads_minus_g_along_y() {
    let f = accel_at_rest(&mount(0.0, 0.0, 0.0).walker_from_camera());
    assert!(
        (f - Vector3::new(0.0, -GRAVITY_M_PER_S2, 0.0)).norm() < 1e-12,
        "{f}"
    );
}

#[test]
fn gravity_recovers_pitch_and_roll_and_keeps_the_mount_yaw() {
    for (pitch, yaw, roll) in [(0.12, 0.0, 0.0), (0.15, 0.3, 0.0), (-0.05, -0.2, 0.04)] {
        let nominal = mount(0.0, yaw, 0.0).walker_from_camera();
        let truth = mount(pitch, yaw, roll).walker_from_camera();
        let f = accel_at_rest(&truth);
        let est = FloorEstimate::from_gravity(&nominal, Some(&f));
        assert_eq!(est.source, FloorSource::Gravity);
        assert!((est.height_m - 0.495).abs() < 1e-12);
        // The corrected pose's up direction is exactly the truth's.
        let up_est = est.walker_from_camera.rotation.inverse() * Vector3::z();
        let up_true = truth.rotation.inverse() * Vector3::z();
        assert!((up_est - up_true).norm() < 1e-9);
        if roll == 0.0 {
            // Pure pitch relative to the mount: the whole rotation is recovered.
            let e = est.walker_from_camera.rotation.angle_to(&truth.rotation);
            assert!(e < 1e-9, "pitch {pitch} yaw {yaw}: {e} rad off");
        }
    }
}

#[test]
fn implausible_readings_fall_back_to_the_mount() {
    let nominal = mount(0.0, 0.0, 0.0).walker_from_camera();
    for f in [
        Vector3::new(0.0, -15.0, 0.0),
        Vector3::new(0.0, -3.0, 0.0),
        Vector3::new(f64::NAN, -9.8, 0.0),
        Vector3::new(0.0, 9.8, 0.0),
    ] {
        let est = FloorEstimate::from_gravity(&nominal, Some(&f));
        assert_eq!(est.source, FloorSource::RejectedAccel, "{f}");
        assert_eq!(est.walker_from_camera, nominal);
    }
    let est = FloorEstimate::from_gravity(&nominal, None);
    assert_eq!(est.source, FloorSource::Nominal);
}

#[test]
fn projects_pixels_through_the_pinhole() {
    let p = DepthProjector::new(&camera(), 1).unwrap();
    let mut img = DepthImage::new(640, 480);
    img.metres[240 * 640 + 320] = 2.0;
    img.metres[0] = 1.0;
    let mut out = Vec::new();
    let c = p.points_camera(&img, &mut out).unwrap();
    assert_eq!(c.sampled, 640 * 480);
    assert_eq!(c.valid, 2);
    assert_eq!(c.no_return, 640 * 480 - 2);
    let a = out.iter().find(|q| q.z == 1.0).unwrap();
    assert!((a - Point3::new(-319.5 / 585.0, -239.5 / 585.0, 1.0)).norm() < 1e-6);
    let b = out.iter().find(|q| q.z == 2.0).unwrap();
    assert!((b - Point3::new(2.0 * 0.5 / 585.0, 2.0 * 0.5 / 585.0, 2.0)).norm() < 1e-6);
}

#[test]
fn decimation_keeps_every_kth_row_and_column() {
    let p = DepthProjector::new(&camera(), 10).unwrap();
    assert_eq!(p.sampled_pixels(), 64 * 48);
    let mut img = DepthImage::new(640, 480);
    img.metres.iter_mut().for_each(|d| *d = 1.5);
    img.metres[10 * 640 + 11] = 0.0; // not sampled
    img.metres[10 * 640 + 10] = 0.0; // sampled
    let mut out = Vec::new();
    let c = p.points_camera(&img, &mut out).unwrap();
    assert_eq!((c.valid, c.no_return), (64 * 48 - 1, 1));
    assert!(DepthProjector::new(&camera(), 0).is_err());
}

#[test]
fn range_limits_and_zero_min_range() {
    let mut cam = camera();
    let p = DepthProjector::new(&cam, 1).unwrap();
    let mut img = DepthImage::new(640, 480);
    img.metres[0] = 0.5;
    img.metres[1] = 4.5;
    img.metres[2] = 0.8;
    img.metres[3] = 4.0;
    let mut out = Vec::new();
    let c = p.points_camera(&img, &mut out).unwrap();
    assert_eq!((c.valid, c.out_of_range), (2, 2));
    cam.min_range_m = 0.0;
    let p = DepthProjector::new(&cam, 1).unwrap();
    let c = p.points_camera(&img, &mut out).unwrap();
    assert_eq!(
        (c.valid, c.out_of_range, c.no_return),
        (3, 1, 640 * 480 - 4)
    );
}

#[test]
fn inconsistent_buffer_is_an_error() {
    let p = DepthProjector::new(&camera(), 1).unwrap();
    let mut img = DepthImage::new(640, 480);
    img.metres.pop();
    let mut out = Vec::new();
    assert!(matches!(
        p.points_camera(&img, &mut out),
        Err(PerceptionError::BufferLength { .. })
    ));
}

#[test]
fn extractor_rejects_a_bad_band_and_counts_accel_use() {
    let cam = camera();
    let nominal = mount(0.0, 0.0, 0.0).walker_from_camera();
    let bad = PerceptionConfig {
        decimation: 1,
        min_height_m: 2.0,
        max_height_m: 0.05,
        merge_m: 0.0,
    };
    assert!(ObstacleExtractor::new(&cam, nominal, &bad).is_err());
    for merge_m in [-0.01, f64::NAN, f64::INFINITY] {
        let bad = PerceptionConfig {
            merge_m,
            ..PerceptionConfig::default()
        };
        assert!(
            ObstacleExtractor::new(&cam, nominal, &bad).is_err(),
            "{merge_m}"
        );
    }
    let mut ex = ObstacleExtractor::new(&cam, nominal, &PerceptionConfig::default()).unwrap();
    let img = DepthImage::new(640, 480);
    let bump = AccelSample {
        t: 0.0,
        specific_force: Vector3::new(0.0, -20.0, 0.0),
    };
    let rest = AccelSample {
        t: 0.0,
        specific_force: Vector3::new(0.0, -9.8, 0.0),
    };
    let s = ex.extract(&img, Some(&bump)).unwrap();
    assert_eq!(s.floor_source, FloorSource::RejectedAccel);
    let s = ex.extract(&img, Some(&rest)).unwrap();
    assert_eq!(s.floor_source, FloorSource::Gravity);
    assert_eq!((ex.accel_rejected(), ex.accel_used()), (1, 1));
}

/// A depth image of a level camera 2 m in front of a wall, with a box 1.2 m away in front of
/// its lower middle and, optionally, depth noise of `sigma_m`.
fn wall_and_box(sigma_m: f32, seed: u64) -> DepthImage {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut img = DepthImage::new(640, 480);
    for v in 0..480 {
        for u in 0..640 {
            let d = if (250..390).contains(&u) && v > 300 {
                1.2
            } else {
                2.0
            };
            let noise = if sigma_m > 0.0 {
                sigma_m * (rng.random::<f32>() - 0.5) * 3.46
            } else {
                0.0
            };
            img.metres[v * 640 + u] = d + noise;
        }
    }
    img
}

fn extractor(merge_m: f64, decimation: u32) -> ObstacleExtractor {
    let config = PerceptionConfig {
        decimation,
        merge_m,
        ..PerceptionConfig::default()
    };
    ObstacleExtractor::new(
        &camera(),
        mount(0.0, 0.0, 0.0).walker_from_camera(),
        &config,
    )
    .unwrap()
}

#[test]
fn a_wall_column_merges_into_one_point() {
    // Level camera, vertical wall and box faces: each column's in-band returns share one
    // floor position, so one point per column and surface is left.
    let img = wall_and_box(0.0, 0);
    let all = extractor(0.0, 1).extract(&img, None).unwrap().clone();
    let merged = extractor(0.02, 1).extract(&img, None).unwrap().clone();
    assert_eq!(all.counts.merged, 0);
    assert_eq!(all.points.len(), all.counts.obstacle);
    assert!(all.counts.obstacle > 100_000, "{:?}", all.counts);
    // The box's columns see the box below and the wall above it: two points each.
    assert_eq!(merged.points.len(), 640 + 140, "{:?}", merged.counts);
    assert_eq!(merged.counts.obstacle, all.counts.obstacle);
    assert_eq!(
        merged.counts.merged,
        merged.counts.obstacle - merged.points.len()
    );
    // Everything else about the frame is counted alike.
    let strip = |c: ScanCounts| ScanCounts { merged: 0, ..c };
    assert_eq!(strip(merged.counts), strip(all.counts));
}

#[test]
fn merging_loses_no_return_farther_than_merge_m_from_a_kept_point_of_its_column() {
    // Noisy depths (the Kinect's noise at 2 m is about 1 cm), decimated to keep the brute-force
    // check short; invariant over merge distances and seeds.
    for (merge_m, seed) in [(0.005, 1), (0.02, 2), (0.05, 3)] {
        let img = wall_and_box(0.012, seed);
        let mut ex_all = extractor(0.0, 4);
        let all = ex_all.extract(&img, None).unwrap().clone();
        let mut ex = extractor(merge_m, 4);
        let merged = ex.extract(&img, None).unwrap().clone();
        assert!(merged.points.len() < all.points.len(), "{merge_m}");
        assert_eq!(merged.counts.obstacle, all.counts.obstacle);
        assert_eq!(merged.points.len() + merged.counts.merged, all.points.len());
        // The kept points are a subset, in order, of all points.
        let mut kept = merged.points.iter().peekable();
        for p in &all.points {
            if kept.peek() == Some(&p) {
                kept.next();
            }
        }
        assert!(kept.next().is_none(), "kept points are not a subsequence");
        // Every return lies within merge_m of a kept point (its column's, which is no closer
        // than the nearest kept point overall).
        let tol = merge_m + 1e-6;
        for p in &all.points {
            let near = merged.points.iter().any(|k| (k - p).norm() < tol);
            assert!(
                near,
                "merge {merge_m}: {p:?} has no kept point within reach"
            );
        }
    }
}

/// The plain per-pixel reading the row kernel replaced: each pixel classified by branches,
/// merged into its column's last kept point. Its arithmetic is the kernel's (the same f32
/// expressions), so the two must agree bit for bit.
fn reference_scan(
    ex: &ObstacleExtractor,
    image: &DepthImage,
    walker_from_camera: &Pose3,
) -> (Vec<Vector2<f64>>, ScanCounts) {
    let m = walker_from_camera
        .rotation
        .to_rotation_matrix()
        .into_inner();
    let t = walker_from_camera.translation.vector;
    let r = |i: usize, j: usize| m[(i, j)] as f32;
    let pr = &ex.projector;
    let (lo, hi) = (ex.min_height_m as f32, ex.max_height_m as f32);
    let merge_sq = (ex.merge_m * ex.merge_m) as f32;
    let mut last = vec![(f32::NAN, f32::NAN); pr.cols.len()];
    let mut points = Vec::new();
    let mut c = ScanCounts {
        sampled: pr.sampled_pixels(),
        ..ScanCounts::default()
    };
    for (&row_start, &ay) in pr.rows.iter().zip(&pr.ray_y) {
        for (j, (&u, &ax)) in pr.cols.iter().zip(&pr.ray_x).enumerate() {
            let d = image.metres[row_start + u];
            if !(d >= pr.min_range_m && d <= pr.max_range_m) {
                if d == 0.0 {
                    c.no_return += 1;
                } else if d.is_finite() && d > 0.0 {
                    c.out_of_range += 1;
                } else {
                    c.invalid += 1;
                }
                continue;
            }
            c.valid += 1;
            let coord = |i: usize| d * (r(i, 0) * ax + (r(i, 1) * ay + r(i, 2))) + t[i] as f32;
            let z = coord(2);
            if z < lo {
                c.out_of_band_low += 1;
                continue;
            }
            if z > hi {
                c.out_of_band_high += 1;
                continue;
            }
            c.obstacle += 1;
            let (x, y) = (coord(0), coord(1));
            let (dx, dy) = (x - last[j].0, y - last[j].1);
            if dx * dx + dy * dy < merge_sq {
                c.merged += 1;
            } else {
                last[j] = (x, y);
                points.push(Vector2::new(x as f64, y as f64));
            }
        }
    }
    (points, c)
}

#[test]
fn the_row_kernel_reads_every_pixel_as_the_plain_per_pixel_reading_does() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(18);
    for (trial, (merge_m, decimation)) in [(0.0, 1), (0.02, 1), (0.02, 3), (0.05, 4)]
        .into_iter()
        .enumerate()
    {
        // A pitched, rolled camera so that height varies along rows and columns; depths over
        // and beyond the range, with no-returns, NaN, infinities and negatives mixed in.
        let pose = mount(0.2, 0.05, -0.03).walker_from_camera();
        let config = PerceptionConfig {
            decimation,
            merge_m,
            ..PerceptionConfig::default()
        };
        let mut ex = ObstacleExtractor::new(&camera(), pose, &config).unwrap();
        let mut img = DepthImage::new(640, 480);
        for (k, d) in img.metres.iter_mut().enumerate() {
            *d = match rng.random_range(0..40) {
                0 => 0.0,
                1 => f32::NAN,
                2 => f32::INFINITY,
                3 => -1.0,
                4 => 6.0,
                // Rows of a smooth surface with noise, so that merging happens.
                _ => 1.0 + 2.5 * ((k % 640) as f32 / 640.0) + rng.random_range(-0.01..0.01),
            };
        }
        let floor = FloorEstimate::nominal(&pose);
        let (points, counts) = reference_scan(&ex, &img, &pose);
        let scan = ex.extract_with_floor(&img, &floor).unwrap();
        assert_eq!(scan.counts, counts, "trial {trial}");
        assert!(
            counts.merged > 0 || merge_m == 0.0,
            "trial {trial}: {counts:?}"
        );
        assert!(counts.invalid > 0 && counts.no_return > 0 && counts.out_of_range > 0);
        assert_eq!(scan.points.len(), points.len(), "trial {trial}");
        for (a, b) in scan.points.iter().zip(&points) {
            assert_eq!(
                (a.x.to_bits(), a.y.to_bits()),
                (b.x.to_bits(), b.y.to_bits()),
                "trial {trial}"
            );
        }
    }
}

#[test]
fn the_wide_and_the_portable_pixel_loops_agree_bit_for_bit() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let kernel = RowKernel {
        range: (0.8, 4.0),
        band: (0.05, 0.9),
        t: (0.41, 0.0, 0.495),
        merge_sq: 1.0,
    };
    let n = 637; // not a multiple of any vector width
    let mut random =
        |lo: f32, hi: f32| -> Vec<f32> { (0..n).map(|_| rng.random_range(lo..hi)).collect() };
    let mut depths = random(-0.5, 5.0);
    depths[3] = f32::NAN;
    depths[4] = 0.0;
    depths[5] = f32::INFINITY;
    let (kx, ky, kz) = (random(-0.5, 0.5), random(-0.5, 0.5), random(-0.5, 0.5));
    let (mut last_x, last_y) = (random(0.0, 4.0), random(-2.0, 2.0));
    last_x[7] = f32::NAN;
    let run = |wide: bool| {
        let (mut next_x, mut next_y, mut xs, mut ys) =
            (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let mut keep = vec![0u32; n];
        let row = RowSlices {
            depths: &depths,
            kx: &kx,
            ky: &ky,
            kz: &kz,
            b: (0.3, -0.2, 0.1),
            last_x: &last_x,
            last_y: &last_y,
            next_x: &mut next_x,
            next_y: &mut next_y,
            xs: &mut xs,
            ys: &mut ys,
            keep: &mut keep,
        };
        let counts = if wide {
            kernel.pixels(row)
        } else {
            kernel.pixels_portable(row)
        };
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        (
            counts,
            bits(&next_x),
            bits(&next_y),
            bits(&xs),
            bits(&ys),
            keep,
        )
    };
    let (wide, portable) = (run(true), run(false));
    assert_eq!(wide, portable);
    assert!(
        portable.0.iter().all(|&c| c > 0),
        "every outcome occurs: {:?}",
        portable.0
    );
}
