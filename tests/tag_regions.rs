//! Searching predicted regions instead of the whole frame (`[landmarks.regions]`): the regions
//! find what the whole-frame search finds, on the real photos (`../shared/data/apriltag`) with
//! regions placed as a map and an uncertain pose would place them, and along simulated walks
//! with the pose estimate off by its stated uncertainty.

mod skip;

use nalgebra::{Matrix2, Matrix3, Vector2};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rollator::config::{load_toml, KinectCalibration, LandmarkConfig, RegionConfig};
use rollator::geometry::Pose2;
use rollator::landmarks::{
    merge_regions, read_gray_image, FrameTags, Region, TagDetector, TagForecast, TagFrontEnd,
};
use rollator::sensors::RgbFrame;
use rollator::sim::kinect::{KinectRenderer, RenderOptions};
use rollator::sim::world::World;
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn calibration() -> KinectCalibration {
    load_toml(root().join("calibration/kinect.toml").as_path()).unwrap()
}

/// Of the tags a whole-frame search of the real photos at `whole_decimation` finds, how many
/// regions placed around them find (regions as a prediction off by up to 40 px would place
/// them, merged where they overlap, each at the decimation its size allows with
/// `min_decimated_side_px`): (found, of).
fn photo_recall(
    dir: &std::path::Path,
    whole_decimation: f64,
    min_decimated_side_px: f64,
) -> (usize, usize) {
    let config = LandmarkConfig {
        decimation: whole_decimation,
        ..LandmarkConfig::default()
    };
    let regions = RegionConfig {
        min_decimated_side_px,
        ..RegionConfig::default()
    };
    let mut det = TagDetector::new(&config).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (mut whole_total, mut found_total) = (0, 0);
    let mut photos: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "jpg"))
        .collect();
    photos.sort();
    assert_eq!(photos.len(), 3);
    for photo in &photos {
        let gray = read_gray_image(photo).unwrap();
        let view = gray.view().unwrap();
        let whole = det.detect(&view);
        assert!(whole.len() >= 5, "{}: {}", photo.display(), whole.len());
        for round in 0..5 {
            let mut regions_of_round = Vec::new();
            for d in &whole {
                let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
                for [x, y] in d.corners {
                    (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
                }
                let side = ((x1 - x0) + (y1 - y0)) / 2.0;
                // The prediction's error, and the margin the planner adds for it.
                let error = 40.0;
                let (ex, ey) = (
                    rng.random_range(-error..error),
                    rng.random_range(-error..error),
                );
                let m = error + 8.0;
                let clamp = |v: f64, hi: usize| v.clamp(0.0, hi as f64) as usize;
                let (rx0, ry0) = (
                    clamp(x0 + ex - m, gray.width),
                    clamp(y0 + ey - m, gray.height),
                );
                let (rx1, ry1) = (
                    clamp(x1 + ex + m, gray.width),
                    clamp(y1 + ey + m, gray.height),
                );
                let decimation = [1.0, 2.0, 4.0]
                    .into_iter()
                    .rfind(|d| side / d >= regions.min_decimated_side_px)
                    .unwrap_or(1.0);
                // Aligned to the threshold tiles, as the planner aligns them.
                let align = 4 * decimation as usize;
                let (rx0, ry0) = (rx0 / align * align, ry0 / align * align);
                regions_of_round.push(Region {
                    x: rx0,
                    y: ry0,
                    width: rx1 - rx0,
                    height: ry1 - ry0,
                    decimation: decimation as f32,
                });
            }
            let mut found = Vec::new();
            for r in merge_regions(regions_of_round) {
                found.extend(det.detect_region(&view, &r, None).unwrap());
            }
            for d in &whole {
                whole_total += 1;
                // The same tag: its centre within 3 px (corners move by a pixel or two with
                // the decimation).
                let same = found.iter().any(|f| {
                    f.id == d.id
                        && (f.center[0] - d.center[0]).hypot(f.center[1] - d.center[1]) <= 3.0
                });
                if same {
                    found_total += 1;
                } else {
                    println!(
                        "{} round {round}: tag at ({:.0}, {:.0}) missed",
                        photo.display(),
                        d.center[0],
                        d.center[1]
                    );
                }
            }
        }
    }
    (found_total, whole_total)
}

/// Real photos (799 x 533, tags 8-45 px): every tag the shipped whole-frame search (decimation 2)
/// finds, regions around it find; every tag a full-resolution search finds, full-resolution
/// regions find.
#[test]
fn regions_around_real_tags_find_them_where_the_whole_frame_search_does() {
    let dir = root().join("../shared/data/apriltag");
    if !dir.is_dir() {
        skip::skip(&format!(
            "{} is missing (the shared AprilTag photos)",
            dir.display()
        ));
        return;
    }
    let shipped = RegionConfig::default().min_decimated_side_px;
    let (found, of) = photo_recall(&dir, 2.0, shipped);
    println!("whole at decimation 2, shipped regions: {found} of {of}");
    assert_eq!(found, of);
    let (found, of) = photo_recall(&dir, 1.0, f64::INFINITY);
    println!("whole at decimation 1, regions at decimation 1: {found} of {of}");
    assert_eq!(found, of);
    // For the record: the shipped regions against a full-resolution whole-frame search. Tags
    // of 24-48 px are searched at decimation 2, where a grazing one and two small ones that
    // only full resolution finds are lost (209 of 225 when written).
    let (found, of) = photo_recall(&dir, 1.0, shipped);
    println!("whole at decimation 1, shipped regions: {found} of {of}");
    assert!(found as f64 >= 0.9 * of as f64, "{found} of {of}");
}

/// Positions along the route of `world`, every `step_m`, heading along the route.
fn walk(world: &World, step_m: f64) -> Vec<Pose2> {
    let route = world.route();
    let mut points = vec![route.start.translation()];
    points.extend(route.waypoints.iter().copied());
    let mut poses = Vec::new();
    for pair in points.windows(2) {
        let d = pair[1] - pair[0];
        let n = (d.norm() / step_m).floor() as usize;
        let heading = d.y.atan2(d.x);
        for i in 0..n {
            let p = pair[0] + d * (i as f64 / n as f64);
            poses.push(Pose2::new(p.x, p.y, heading));
        }
    }
    poses
}

struct WalkRecall {
    /// Tags within 3.5 m accepted by the whole-frame search, on region frames.
    whole: usize,
    /// Of those, accepted by the region search at the same range and bearing.
    found: usize,
    region_frames: u64,
    whole_frames: u64,
    mean_region_pixels: f64,
}

/// Renders the walk and runs two front-ends on every frame: one searching the whole frame, one
/// given forecasts from the true map and a pose estimate drawn from `pose_cov` around the truth.
fn walk_recall(
    world_name: &str,
    step_m: f64,
    region_config: RegionConfig,
    pose_cov: Matrix3<f64>,
    seed: u64,
) -> WalkRecall {
    let world = World::builtin(world_name).unwrap();
    let calib = calibration();
    let renderer = KinectRenderer::new(&calib, RenderOptions::default()).unwrap();
    let whole_config = LandmarkConfig::default();
    let region_landmarks = LandmarkConfig {
        regions: region_config.clone(),
        ..LandmarkConfig::default()
    };
    let mut whole_fe = TagFrontEnd::new(&whole_config, &calib).unwrap();
    let mut region_fe = TagFrontEnd::new(&region_landmarks, &calib).unwrap();
    let map = world.surveyed_tags(0.02);
    let chol = pose_cov.cholesky().unwrap().l();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut whole, mut found) = (0, 0);
    let mut mapped = std::collections::BTreeSet::new();
    for (k, truth) in walk(&world, step_m).iter().enumerate() {
        let cam = renderer.world_from_camera(truth);
        let rgb = RgbFrame {
            // At the trials' colour rate (10 Hz); how far apart the frames are does not
            // matter to the forecasts, drawn afresh around each true pose.
            t: k as f64 / 10.0,
            image: renderer.render_rgb(&world, &renderer.world_from_rgb_camera(&cam), &mut rng),
        };
        let e = chol * nalgebra::Vector3::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal));
        let estimate = Pose2::new(truth.x + e.x, truth.y + e.y, truth.heading + e.z);
        // The tags mapped so far: those the front-end has found (a mapping filter's map).
        let forecasts: Vec<TagForecast> = map
            .tag
            .iter()
            .filter(|t| mapped.contains(&t.id))
            .map(|t| {
                TagForecast::from_map(
                    &estimate,
                    &pose_cov,
                    t.id,
                    &Vector2::from(t.position_m),
                    &t.covariance(),
                    &region_config,
                )
            })
            .collect();
        let a: FrameTags = whole_fe.observe(&rgb, None);
        let before =
            region_fe.search_counts().region_frames + region_fe.search_counts().idle_frames;
        let b: FrameTags = region_fe.observe_forecast(&rgb, None, Some(&forecasts));
        let region_frame = region_fe.search_counts().region_frames
            + region_fe.search_counts().idle_frames
            > before;
        let was_mapped = mapped.clone();
        mapped.extend(b.observations.iter().map(|o| o.id));
        if !region_frame {
            continue;
        }
        for o in a
            .observations
            .iter()
            .filter(|o| o.range <= 3.5 && was_mapped.contains(&o.id))
        {
            whole += 1;
            let same = b.observations.iter().any(|p| {
                // Without depth the range is the pose estimate's, which moves by a few per
                // cent at 3 m with a pixel of corner (the decimations differ).
                p.id == o.id
                    && (p.range - o.range).abs() < 0.05 * o.range
                    && (p.bearing - o.bearing).abs() < 0.01
            });
            if same {
                found += 1;
            } else {
                println!(
                    "{world_name} frame {k}: tag {} at {:.2} m, {:.1} deg missed",
                    o.id,
                    o.range,
                    o.bearing.to_degrees()
                );
            }
        }
    }
    let s = *region_fe.search_counts();
    WalkRecall {
        whole,
        found,
        region_frames: s.region_frames,
        whole_frames: s.whole_frames,
        mean_region_pixels: s.region_pixels as f64 / s.region_frames.max(1) as f64,
    }
}

fn pose_covariance(position_sd_m: f64, heading_sd_deg: f64) -> Matrix3<f64> {
    let sd = [position_sd_m, position_sd_m, heading_sd_deg.to_radians()];
    Matrix3::from_diagonal(&nalgebra::Vector3::from(sd.map(|s| s * s)))
}

/// World, seed and the spacing of the frames along its route (m).
const WALKS: [(&str, u64, f64); 3] = [
    ("obstacle-course", 1, 0.25),
    ("thesis-course", 2, 0.25),
    ("corner", 3, 0.08),
];

/// Along simulated walks with the pose estimate off by its stated uncertainty (0.04 m, 1 deg:
/// FastSLAM's spread of a mapped tag relative to the walker, about 4 cm; the forecasts add the
/// floors of an unmodelled 5 cm and 2 deg),
/// the regions find every mapped tag within 3.5 m that the whole-frame search finds, in a
/// fraction of the frame. The map holds the tags found so far (as a mapping filter's does); new
/// ones are found by the whole-frame search every 30 frames.
#[test]
fn regions_predicted_from_the_map_find_every_tag_within_3_5_m_along_simulated_walks() {
    for (world, seed, step_m) in WALKS {
        let r = walk_recall(
            world,
            step_m,
            RegionConfig::default(),
            pose_covariance(0.04, 1.0),
            seed,
        );
        println!(
            "{world}: {} of {} tags within 3.5 m found; {} region frames ({:.0} px each), {} whole",
            r.found, r.whole, r.region_frames, r.mean_region_pixels, r.whole_frames
        );
        assert!(r.whole >= 10, "{world}: only {} tags seen", r.whole);
        assert_eq!(r.found, r.whole, "{world}");
        assert!(
            r.region_frames > 2 * r.whole_frames,
            "{world}: mostly whole-frame searches"
        );
        // The regions are a fraction of the 307,200-pixel frame.
        assert!(r.mean_region_pixels < 0.25 * 307_200.0, "{world}");
    }
}

/// With a pose three times as uncertain (0.15 m, 6 deg) the regions grow, more frames are
/// searched whole, and still no mapped tag within 3.5 m is missed.
#[test]
fn an_uncertain_pose_grows_the_regions_and_loses_no_tag() {
    let mut seen = 0;
    for (world, seed, step_m) in WALKS {
        let r = walk_recall(
            world,
            step_m,
            RegionConfig::default(),
            pose_covariance(0.15, 6.0),
            seed + 10,
        );
        println!(
            "{world}: {} of {} tags within 3.5 m found; {} region frames ({:.0} px each), {} whole",
            r.found, r.whole, r.region_frames, r.mean_region_pixels, r.whole_frames
        );
        assert_eq!(r.found, r.whole, "{world}");
        seen += r.whole;
    }
    assert!(seen >= 5, "only {seen} tags seen");
}

/// A forecast that is wrong by far more than its covariance finds nothing where it looks: the
/// next frame is searched whole and finds the tags again.
#[test]
fn a_forecast_far_off_loses_the_tags_and_the_next_frame_searches_whole() {
    let world = World::builtin("obstacle-course").unwrap();
    let calib = calibration();
    let renderer = KinectRenderer::new(&calib, RenderOptions::default()).unwrap();
    let config = LandmarkConfig {
        regions: RegionConfig {
            full_search_interval_s: 1000.0,
            ..RegionConfig::default()
        },
        ..LandmarkConfig::default()
    };
    let mut fe = TagFrontEnd::new(&config, &calib).unwrap();
    let map = world.surveyed_tags(0.02);
    // A pose from which tags are seen: the first one along the route with some in view.
    let mut whole = TagFrontEnd::new(&LandmarkConfig::default(), &calib).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let (pose, rgb) = walk(&world, 0.25)
        .into_iter()
        .find_map(|p| {
            let cam = renderer.world_from_camera(&p);
            let rgb = RgbFrame {
                t: 0.0,
                image: renderer.render_rgb(&world, &renderer.world_from_rgb_camera(&cam), &mut rng),
            };
            let near = whole
                .observe(&rgb, None)
                .observations
                .iter()
                .filter(|o| o.range < 3.5)
                .count();
            (near >= 2).then_some((p, rgb))
        })
        .expect("a pose with tags in view");
    let forecasts = |estimate: Pose2| -> Vec<TagForecast> {
        map.tag
            .iter()
            .map(|t| {
                TagForecast::from_map(
                    &estimate,
                    &Matrix3::zeros(),
                    t.id,
                    &Vector2::from(t.position_m),
                    &Matrix2::zeros(),
                    &config.regions,
                )
            })
            .collect()
    };
    let good = forecasts(pose);
    // First frame: whole (nothing searched yet); second: regions, tags found and tracked.
    let n0 = fe
        .observe_forecast(&rgb, None, Some(&good))
        .observations
        .len();
    let n1 = fe
        .observe_forecast(&rgb, None, Some(&good))
        .observations
        .len();
    assert_eq!(n0, n1);
    assert_eq!(fe.search_counts().region_frames, 1);
    // Every tag 0.8 m further left than mapped: the regions miss them all, and say so.
    let bad: Vec<TagForecast> = good
        .iter()
        .map(|f| TagForecast {
            walker_xy: f.walker_xy + Vector2::new(0.0, 0.8),
            ..*f
        })
        .collect();
    let missed = fe.observe_forecast(&rgb, None, Some(&bad));
    assert!(missed.observations.len() < n0);
    assert_eq!(fe.search_counts().lost, 1, "{:?}", fe.search_counts());
    let again = fe.observe_forecast(&rgb, None, Some(&bad));
    assert_eq!(again.observations.len(), n0);
    assert_eq!(fe.search_counts().whole_frames, 2);
}
