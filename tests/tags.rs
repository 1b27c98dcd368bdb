//! The AprilTag front-end: the library's own expected detections on real photos
//! (`../shared/data/apriltag`, see its PROVENANCE.txt), range and bearing of simulated tags in
//! the walker frame, the rejection rules on bad input, and `rollator tags detect` end to end.

mod skip;

use nalgebra::{Point3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rollator::config::{load_toml, KinectCalibration, LandmarkConfig};
use rollator::geometry::Pose2;
use rollator::landmarks::{
    read_gray_image, tag_bitmap, FrameTags, TagDetection, TagDetector, TagFamily, TagFrontEnd,
};
use rollator::sensors::{DepthFrame, DepthImage, RgbFrame, RgbImage};
use rollator::sim::kinect::test_scenes::{Plane, Shape, ShapeScene, TagQuad};
use rollator::sim::kinect::{KinectRenderer, RenderOptions};
use std::path::{Path, PathBuf};
use std::process::Command;

const TAG_SIZE: f64 = 0.165;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn photo_dir() -> Option<PathBuf> {
    let dir = root().join("../shared/data/apriltag");
    if dir.is_dir() {
        Some(dir)
    } else {
        skip::skip(&format!(
            "{} is missing (the shared AprilTag photos)",
            dir.display()
        ));
        None
    }
}

fn photos(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "jpg"))
        .collect();
    v.sort();
    assert_eq!(v.len(), 3, "{v:?}");
    v
}

/// `id, (x0 y0), (x1 y1), (x2 y2), (x3 y3)` per line.
fn expected(jpg: &Path) -> Vec<(u32, [[f64; 2]; 4])> {
    let text = std::fs::read_to_string(jpg.with_extension("txt")).unwrap();
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let nums: Vec<f64> = l
                .split(|c: char| c == ',' || c == '(' || c == ')' || c.is_whitespace())
                .filter(|s| !s.is_empty())
                .map(|s| s.parse().unwrap())
                .collect();
            assert_eq!(nums.len(), 9, "{l}");
            let c = |i: usize| [nums[1 + 2 * i], nums[2 + 2 * i]];
            (nums[0] as u32, [c(0), c(1), c(2), c(3)])
        })
        .collect()
}

/// The settings of the library's own test (test/test_detection.c): tag36h11 with the default 2
/// bits corrected, quad_decimate 1, no edge refinement.
fn library_test_config() -> LandmarkConfig {
    LandmarkConfig {
        decimation: 1.0,
        refine_edges: false,
        max_hamming: 2,
        ..LandmarkConfig::default()
    }
}

fn max_corner_diff(a: &[[f64; 2]; 4], b: &[[f64; 2]; 4]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]))
        .fold(0.0, f64::max)
}

/// Pairs each expected detection with the found one of the same id nearest to it.
fn match_expected(
    found: &[(u32, [[f64; 2]; 4])],
    want: &[(u32, [[f64; 2]; 4])],
) -> Vec<Option<f64>> {
    want.iter()
        .map(|(id, c)| {
            found
                .iter()
                .filter(|(fid, _)| fid == id)
                .map(|(_, fc)| max_corner_diff(fc, c))
                .reduce(f64::min)
        })
        .collect()
}

/// Every found detection is one of the expected ones, every corner within 0.5 px, and none of
/// the expected ones is missing. (The photos are decoded by the library's own JPEG reader, as
/// its expected detections were; with another decoder a grazing, 8 px high tag in the third
/// photo is lost, as the PROVENANCE notes for pupil-apriltags.) Returns (matched, missed).
fn check_corners(
    name: &str,
    found: &[(u32, [[f64; 2]; 4])],
    want: &[(u32, [[f64; 2]; 4])],
) -> (usize, usize) {
    for (k, d) in match_expected(want, found).iter().enumerate() {
        let d = d.unwrap_or(f64::INFINITY);
        assert!(
            d <= 0.5,
            "{name}: found detection {k} is no expected one ({d} px off)"
        );
    }
    let m = match_expected(found, want);
    let matched = m.iter().filter(|d| d.is_some_and(|d| d <= 0.5)).count();
    let missed = want.len() - matched;
    assert_eq!(
        missed, 0,
        "{name}: {missed} expected detections missed: {m:?}"
    );
    let worst = m
        .iter()
        .flatten()
        .filter(|&&d| d <= 0.5)
        .fold(0.0f64, |a, &b| a.max(b));
    println!("{name}: worst corner difference {worst:.3} px");
    (matched, missed)
}

#[test]
fn real_photos_give_the_library_expected_detections() {
    let Some(dir) = photo_dir() else { return };
    let mut det = TagDetector::new(&library_test_config()).unwrap();
    for jpg in photos(&dir) {
        let gray = read_gray_image(&jpg).unwrap();
        assert_eq!((gray.width, gray.height), (799, 533));
        let found = det.detect(&gray.view().unwrap());
        let want = expected(&jpg);
        let name = jpg.file_name().unwrap().to_string_lossy().to_string();
        let margins: Vec<String> = found
            .iter()
            .map(|d| format!("{:.0}", d.decision_margin))
            .collect();
        println!(
            "{name}: {} found, margins {}",
            found.len(),
            margins.join(" ")
        );
        let pairs: Vec<(u32, [[f64; 2]; 4])> = found.iter().map(|d| (d.id, d.corners)).collect();
        let mut ids: Vec<u32> = found.iter().map(|d| d.id).collect();
        let mut want_ids: Vec<u32> = want.iter().map(|w| w.0).collect();
        ids.sort();
        ids.dedup();
        want_ids.sort();
        want_ids.dedup();
        assert_eq!(ids, want_ids, "{name}");
        let (matched, missed) = check_corners(&name, &pairs, &want);
        println!(
            "{name}: {matched} of {} expected matched, {missed} missed",
            want.len()
        );
    }
}

fn calibration() -> KinectCalibration {
    load_toml(root().join("calibration/kinect.toml").as_path()).unwrap()
}

/// A tag centred at `centre` (walker frame = world frame: the walker stands at the origin),
/// its face turned `angle` rad from facing the walker's -x, on a wall, plus the floor.
fn scene(tags: &[(u32, Point3<f64>)], angle: f64) -> ShapeScene {
    let front = Vector3::new(-angle.cos(), angle.sin(), 0.0);
    let mut s = ShapeScene::new().with(ShapeScene::floor());
    for (id, c) in tags {
        s = s
            .with(Shape::Plane(Plane {
                point: c - front * 5e-4,
                normal: front,
                albedo: 0.55,
            }))
            .with(Shape::Tag(
                TagQuad::upright(*id, *c, front, TAG_SIZE).unwrap(),
            ));
    }
    s
}

/// The Kinect's RGB and depth frames of `scene` for the walker at the origin.
fn render(calib: &KinectCalibration, scene: &ShapeScene, seed: u64) -> (RgbFrame, DepthFrame) {
    let r = KinectRenderer::new(calib, RenderOptions::default()).unwrap();
    let cam = r.world_from_camera(&Pose2::new(0.0, 0.0, 0.0));
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let rgb = r.render_rgb(scene, &r.world_from_rgb_camera(&cam), &mut rng);
    let depth = r.render_depth(scene, &cam, &mut rng);
    (
        RgbFrame { t: 1.5, image: rgb },
        DepthFrame {
            t: 1.5,
            image: depth,
        },
    )
}

fn truth(c: &Point3<f64>) -> (f64, f64) {
    (c.x.hypot(c.y), c.y.atan2(c.x))
}

#[test]
fn simulated_tags_give_the_true_range_and_bearing() {
    let calib = calibration();
    let mut report = Vec::new();
    for (decimation, places) in [
        (
            2.0,
            vec![
                (1.6, 0.3, 0.45, 0.0),
                (2.2, -0.5, 0.5, 0.3),
                (2.8, 0.6, 0.35, -0.4),
            ],
        ),
        (1.0, vec![(3.4, -0.8, 0.4, 0.5), (4.0, 0.5, 0.5, 0.0)]),
    ] {
        let config = LandmarkConfig {
            decimation,
            ..LandmarkConfig::default()
        };
        for (k, &(x, y, z, angle)) in places.iter().enumerate() {
            let id = 11 + 7 * k as u32;
            let c = Point3::new(x, y, z);
            let (rgb, depth) = render(&calib, &scene(&[(id, c)], angle), 20 + k as u64);
            let (r0, b0) = truth(&c);
            for with_depth in [false, true] {
                let mut fe = TagFrontEnd::new(&config, &calib).unwrap();
                let out = fe.observe(&rgb, with_depth.then_some(&depth));
                let at = format!(
                    "dec {decimation}, tag at ({x}, {y}, {z}) turned {angle}, depth {with_depth}"
                );
                assert_eq!(out.observations.len(), 1, "{at}: {:?}", out.rejected);
                let o = out.observations[0];
                assert_eq!((o.id, o.t), (id, 1.5), "{at}");
                let (dr, db) = (o.range - r0, (o.bearing - b0).to_degrees());
                report.push(format!("{at}: range {:+.3} m, bearing {db:+.2} deg", dr));
                // The pose alone reads the rendered tags 1-2.5% far (see sim::kinect); the depth
                // at the centre is good to its noise and quantisation.
                let tol = if with_depth { 0.04 } else { 0.02 + 0.025 * r0 };
                assert!(dr.abs() < tol, "{at}: range {} vs {r0}", o.range);
                assert!(db.abs() < 1.0, "{at}: bearing {} vs {b0}", o.bearing);
                if with_depth {
                    assert_eq!(out.rejected.depth_refined, 1, "{at}");
                }
            }
        }
    }
    println!("{}", report.join("\n"));
}

/// The thresholds keep every rendered tag the detector finds from 0.8 to 4 m, straight on to
/// 45 degrees (so a threshold never loses a simulated landmark), and print the margins and pose
/// errors they are set against.
#[test]
fn the_default_thresholds_keep_the_simulated_tags() {
    let calib = calibration();
    let config = LandmarkConfig {
        decimation: 1.0,
        ..LandmarkConfig::default()
    };
    let mut det = TagDetector::new(&config).unwrap();
    let (mut min_margin, mut max_error) = (f64::INFINITY, 0.0f64);
    for (k, range) in [0.8, 1.5, 2.5, 3.5, 4.0].into_iter().enumerate() {
        for (j, angle) in [0.0f64, 30.0, -45.0].into_iter().enumerate() {
            let id = 40 + 3 * k as u32 + j as u32;
            let c = Point3::new(0.41 + range, 0.0, 0.495);
            let (rgb, _) = render(&calib, &scene(&[(id, c)], angle.to_radians()), 5);
            let gray = rollator::landmarks::rgb_to_gray(&rgb.image).unwrap();
            let found = det.detect_with_pose(&gray.view().unwrap(), Some(&calib.rgb));
            assert_eq!(found.len(), 1, "{range} m {angle} deg");
            let d = &found[0];
            let e = d.pose.as_ref().unwrap().error;
            println!(
                "{range} m {angle:+} deg: margin {:.1}, pose error {e:.2e}",
                d.decision_margin
            );
            min_margin = min_margin.min(d.decision_margin);
            max_error = max_error.max(e);
            let verdict = rollator::landmarks::screen(&config, &found, 640, 480, true);
            assert_eq!(verdict, vec![None], "{range} m {angle} deg");
        }
    }
    println!("smallest margin {min_margin:.1}, largest pose error {max_error:.2e}");
}

/// A white 640 x 480 frame with tag36h11 bitmaps drawn `cell` px per cell, the top-left of each
/// black square at the given pixel.
fn composed(tags: &[(u32, usize, usize)], cell: usize) -> RgbFrame {
    let (w, h) = (640, 480);
    let mut img = RgbImage::new(w, h);
    img.data.fill(255);
    for &(id, x0, y0) in tags {
        let b = tag_bitmap(TagFamily::Tag36h11, id).unwrap();
        // The bitmap's outer ring is the white quiet zone: the black square starts one cell in.
        for by in 0..b.size {
            for bx in 0..b.size {
                let v = b.cell(bx, by);
                for y in 0..cell {
                    for x in 0..cell {
                        let px = (x0 + bx * cell + x) as isize - cell as isize;
                        let py = (y0 + by * cell + y) as isize - cell as isize;
                        if (0..w as isize).contains(&px) && (0..h as isize).contains(&py) {
                            let i = (py as usize * w + px as usize) * 3;
                            img.data[i..i + 3].fill(v);
                        }
                    }
                }
            }
        }
    }
    RgbFrame { t: 0.0, image: img }
}

fn front_end() -> TagFrontEnd {
    TagFrontEnd::new(&LandmarkConfig::default(), &calibration()).unwrap()
}

fn ids(d: &[TagDetection]) -> Vec<u32> {
    let mut v: Vec<u32> = d.iter().map(|d| d.id).collect();
    v.sort();
    v
}

#[test]
fn tags_at_the_image_border_are_rejected_and_counted() {
    let mut fe = front_end();
    // Tag 3's black square starts 3 px from the left edge (the library finds it from 3 px on),
    // tag 4 sits well inside.
    let out = fe.observe(&composed(&[(3, 3, 100), (4, 300, 200)], 10), None);
    assert_eq!(ids(&out.detections), vec![4], "{:?}", out.rejected);
    assert_eq!(out.rejected.near_border, 1);
    assert_eq!(out.rejects.len(), 1);
    assert_eq!(out.rejects[0].detection.id, 3);
    assert_eq!(fe.counts().near_border, 1);
}

#[test]
fn an_id_seen_twice_in_a_frame_is_dropped_entirely() {
    let mut fe = front_end();
    let out = fe.observe(
        &composed(&[(5, 60, 60), (5, 400, 60), (6, 200, 300)], 10),
        None,
    );
    assert_eq!(ids(&out.detections), vec![6], "{:?}", out.rejected);
    assert_eq!(out.rejected.duplicate_id, 2);
    assert_eq!(out.observations.len(), 1);
    // The counters add up over frames.
    fe.observe(&composed(&[(5, 60, 60), (5, 400, 60)], 10), None);
    assert_eq!(fe.counts().duplicate_id, 4);
    assert_eq!(fe.counts().accepted, 1);
}

/// A tag 2 m ahead: its observation with `depth` edited by `edit` around the tag centre.
fn with_edited_depth(edit: impl Fn(f32) -> f32) -> (FrameTags, FrameTags) {
    let calib = calibration();
    let c = Point3::new(2.4, 0.0, 0.495);
    let (rgb, mut depth) = render(&calib, &scene(&[(9, c)], 0.2), 3);
    let mut fe = TagFrontEnd::new(&LandmarkConfig::default(), &calib).unwrap();
    let plain = fe.observe(&rgb, None);
    // The tag centre is at the depth image's centre; edit a 21 x 21 window around it.
    let w = depth.image.width;
    for v in 230..=250 {
        for u in 310..=330 {
            let z = &mut depth.image.metres[v * w + u];
            *z = edit(*z);
        }
    }
    (plain, fe.observe(&rgb, Some(&depth)))
}

/// The closed-loop trials render depth at decimation 4 (one pixel in 4 x 4): the window grows
/// until it holds enough of them.
#[test]
fn decimated_depth_still_refines_the_range() {
    let calib = calibration();
    let mut o = RenderOptions::default();
    o.depth.decimation = 4;
    let r = KinectRenderer::new(&calib, o).unwrap();
    let cam = r.world_from_camera(&Pose2::new(0.0, 0.0, 0.0));
    for (k, c) in [Point3::new(1.8, 0.2, 0.5), Point3::new(3.6, -0.4, 0.45)]
        .into_iter()
        .enumerate()
    {
        let s = scene(&[(21, c)], 0.2);
        let mut rng = ChaCha8Rng::seed_from_u64(k as u64);
        let rgb = RgbFrame {
            t: 0.0,
            image: r.render_rgb(&s, &r.world_from_rgb_camera(&cam), &mut rng),
        };
        let depth = DepthFrame {
            t: 0.0,
            image: r.render_depth(&s, &cam, &mut rng),
        };
        let config = LandmarkConfig {
            decimation: 1.0,
            ..LandmarkConfig::default()
        };
        let mut fe = TagFrontEnd::new(&config, &calib).unwrap();
        let out = fe.observe(&rgb, Some(&depth));
        assert_eq!(out.rejected.depth_refined, 1, "{c}: {:?}", out.rejected);
        let (r0, _) = truth(&c);
        assert!((out.observations[0].range - r0).abs() < 0.04, "{c}");
    }
}

#[test]
fn missing_depth_at_the_tag_falls_back_to_the_pose_range() {
    for (name, edit) in [
        ("nan", (|_| f32::NAN) as fn(f32) -> f32),
        ("zero", |_| 0.0),
        ("infinite", |_| f32::INFINITY),
    ] {
        let (plain, out) = with_edited_depth(edit);
        assert_eq!(out.observations.len(), 1, "{name}");
        assert_eq!(out.observations, plain.observations, "{name}");
        assert_eq!(out.rejected.depth_missing, 1, "{name}");
    }
    // Depth far from the pose's (an occluder in front of the tag): not used, counted.
    let (plain, out) = with_edited_depth(|z| 0.6 * z);
    assert_eq!(out.observations, plain.observations);
    assert_eq!(out.rejected.depth_inconsistent, 1);
}

#[test]
fn bad_frames_give_empty_results_and_counts_never_a_panic() {
    let calib = calibration();
    let c = Point3::new(2.4, 0.0, 0.495);
    let (rgb, depth) = render(&calib, &scene(&[(9, c)], 0.0), 3);
    let mut fe = front_end();
    let good = fe.observe(&rgb, Some(&depth));
    assert_eq!(good.observations.len(), 1);

    // RGB: zero size, data short of width * height * 3, the wrong size, absurd sizes.
    let bad_rgb = [
        RgbImage::new(0, 0),
        RgbImage {
            width: 640,
            height: 480,
            data: vec![0; 640 * 480 * 3 - 1],
        },
        RgbImage::new(320, 240),
        RgbImage {
            width: usize::MAX,
            height: 3,
            data: vec![],
        },
    ];
    for (k, image) in bad_rgb.into_iter().enumerate() {
        let out = fe.observe(&RgbFrame { t: 0.0, image }, Some(&depth));
        assert!(
            out.observations.is_empty() && out.detections.is_empty(),
            "{k}"
        );
        assert_eq!(out.rejected.bad_image, 1, "{k}");
    }
    assert_eq!(fe.counts().bad_image, 4);

    // Depth: wrong size, data of the wrong length, empty: the pose's range, counted.
    let bad_depth = [
        DepthImage::new(320, 240),
        DepthImage {
            width: 640,
            height: 480,
            metres: vec![2.0; 100],
        },
        DepthImage::new(0, 0),
    ];
    let plain = fe.observe(&rgb, None);
    for (k, image) in bad_depth.into_iter().enumerate() {
        let out = fe.observe(&rgb, Some(&DepthFrame { t: 0.0, image }));
        assert_eq!(out.observations, plain.observations, "{k}");
        assert_eq!(out.rejected.bad_depth, 1, "{k}");
    }

    // Grey views that would read out of bounds are refused before the C library sees them.
    assert!(rollator::landmarks::GrayView::new(640, 480, 640, &[0; 100]).is_err());
}

fn rollator() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rollator"))
}

#[test]
fn cli_json_lists_the_library_expected_ids_with_reasons() {
    let Some(dir) = photo_dir() else { return };
    let jpgs = photos(&dir);
    let out = rollator()
        .args(["tags", "detect"])
        .args(&jpgs)
        .args([
            "--decimate",
            "1",
            "--refine-edges=false",
            "--max-hamming",
            "2",
        ])
        .arg("--json")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let all = v.as_array().unwrap();
    for jpg in &jpgs {
        let mine: Vec<&serde_json::Value> = all
            .iter()
            .filter(|d| d["image"].as_str() == Some(jpg.to_str().unwrap()))
            .collect();
        let want = expected(jpg);
        let mut got_ids: Vec<u64> = mine.iter().map(|d| d["id"].as_u64().unwrap()).collect();
        let mut want_ids: Vec<u64> = want.iter().map(|w| w.0 as u64).collect();
        got_ids.sort();
        got_ids.dedup();
        want_ids.sort();
        want_ids.dedup();
        assert_eq!(got_ids, want_ids, "{}", jpg.display());
        let corners: Vec<(u32, [[f64; 2]; 4])> = mine
            .iter()
            .map(|d| {
                let c: [[f64; 2]; 4] = serde_json::from_value(d["corners"].clone()).unwrap();
                (d["id"].as_u64().unwrap() as u32, c)
            })
            .collect();
        check_corners(&jpg.display().to_string(), &corners, &want);
        for d in &mine {
            // Every photo shows id 0 many times: ambiguous as landmarks.
            assert_eq!(d["accepted"], false);
            assert_eq!(d["reason"], "duplicate_id");
            assert!(d["hamming"].is_u64() && d["decision_margin"].is_f64());
            assert!(d["center"].is_array() && d.get("pose").is_none());
        }
    }
    // The photos are not 640 x 480: with the Kinect's intrinsics they get no pose, and a note.
    let out = rollator()
        .args(["tags", "detect"])
        .arg(&jpgs[0])
        .arg("--intrinsics")
        .arg(root().join("calibration/kinect.toml"))
        .arg("--json")
        .output()
        .unwrap();
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for d in v.as_array().unwrap() {
        assert!(d.get("pose").is_none());
        assert!(
            d["pose_note"].as_str().unwrap().contains("799 x 533"),
            "{d}"
        );
    }
}

#[test]
fn a_bad_landmarks_section_names_the_file_line_and_key() {
    let text = std::fs::read_to_string(root().join("rollator.toml")).unwrap();
    let line = 1 + text
        .lines()
        .position(|l| l.starts_with("family = "))
        .unwrap();
    let bad = text.replace("family = \"tag36h11\"", "family = \"tag36h12\"");
    let e = rollator::config::parse_toml::<rollator::config::RunConfig>(
        Path::new("rollator.toml"),
        &bad,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.starts_with(&format!("rollator.toml:{line}: key `landmarks.family`")),
        "{e}"
    );
    assert!(
        e.contains("tag36h12") && e.contains("tagStandard41h12"),
        "{e}"
    );
    let ok = rollator::config::parse_toml::<rollator::config::RunConfig>(
        Path::new("rollator.toml"),
        &text,
    )
    .unwrap();
    assert_eq!(ok.landmarks, LandmarkConfig::default());
}

#[test]
fn cli_reports_pose_range_and_bearing_with_intrinsics() {
    let calib = calibration();
    let c = Point3::new(2.0, 0.4, 0.45);
    let (rgb, _) = render(&calib, &scene(&[(17, c)], 0.1), 8);
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("frame.png");
    {
        let f = std::fs::File::create(&png).unwrap();
        let mut e = png::Encoder::new(std::io::BufWriter::new(f), 640, 480);
        e.set_color(png::ColorType::Rgb);
        e.set_depth(png::BitDepth::Eight);
        e.write_header()
            .unwrap()
            .write_image_data(&rgb.image.data)
            .unwrap();
    }
    let kinect = root().join("calibration/kinect.toml");
    let out = rollator()
        .args(["tags", "detect"])
        .arg(&png)
        .arg("--intrinsics")
        .arg(&kinect)
        .arg("--json")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let d = &v.as_array().unwrap()[0];
    assert_eq!(
        (d["id"].as_u64(), d["accepted"].as_bool()),
        (Some(17), Some(true))
    );
    let (r0, b0) = truth(&c);
    let r = d["pose"]["range_m"].as_f64().unwrap();
    let b = d["pose"]["bearing_rad"].as_f64().unwrap();
    assert!((r - r0).abs() < 0.07, "{r} vs {r0}");
    assert!((b - b0).abs() < 1f64.to_radians(), "{b} vs {b0}");
    assert!(d["pose"]["error"].as_f64().unwrap() < 1e-3);
    assert_eq!(d["pose"]["rotation"].as_array().unwrap().len(), 3);
    assert_eq!(d["pose"]["translation"].as_array().unwrap().len(), 3);

    // The text form says the same, and a missing file is an error naming it.
    let out = rollator()
        .args(["tags", "detect"])
        .arg(&png)
        .arg("--intrinsics")
        .arg(&kinect)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success() && text.contains("id 17"), "{text}");
    assert!(text.contains("range") && text.contains("bearing"), "{text}");
    let missing = dir.path().join("no-such.png");
    let out = rollator()
        .args(["tags", "detect"])
        .arg(&missing)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no-such.png"), "{err}");
    // So is a file that is no image.
    let junk = dir.path().join("junk.jpg");
    std::fs::write(&junk, b"\xFF\xD8\xFFnot really").unwrap();
    let out = rollator()
        .args(["tags", "detect"])
        .arg(&junk)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("junk.jpg"));
}

/// A view with a stride wider than its rows (padding full of junk) detects exactly what the
/// packed image does: rows are copied by both strides.
#[test]
fn strided_grey_views_detect_what_packed_ones_do() {
    let frame = composed(&[(1, 50, 40), (2, 300, 250)], 9);
    let gray = rollator::landmarks::rgb_to_gray(&frame.image).unwrap();
    let (w, h) = (gray.width, gray.height);
    let stride = w + 37;
    let mut padded = vec![0u8; stride * (h - 1) + w];
    for (y, row) in gray.data.chunks_exact(w).enumerate() {
        padded[y * stride..y * stride + w].copy_from_slice(row);
        if y + 1 < h {
            // Junk in the padding: stripes a detector would see if it read it.
            for (i, p) in padded[y * stride + w..(y + 1) * stride]
                .iter_mut()
                .enumerate()
            {
                *p = if (i / 4) % 2 == 0 { 0 } else { 255 };
            }
        }
    }
    let view = rollator::landmarks::GrayView::new(w, h, stride, &padded).unwrap();
    let mut det = TagDetector::new(&LandmarkConfig::default()).unwrap();
    let calib = calibration();
    let a = det.detect_with_pose(&gray.view().unwrap(), Some(&calib.rgb));
    let b = det.detect_with_pose(&view, Some(&calib.rgb));
    assert_eq!(ids(&a), vec![1, 2]);
    assert_eq!(a, b);
}
