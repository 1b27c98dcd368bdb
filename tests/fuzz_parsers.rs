//! Fuzzed parsers (issue 16, item 3): every reader of outside input is fed generated inputs,
//! mutations of real files (bytes flipped, inserted, deleted, duplicated; lines cut; numbers
//! replaced by nan, inf, huge, negative or garbage tokens) and pure noise, and must answer each
//! with a value or an error: no panic, and no input taking more than `HANG_S`.
//!
//! Targets: TUM trajectories, a dataset's text streams and `dataset.toml` (through
//! `Dataset::open`), the TOML loaders (run config, walker, encoders, Kinect, brakes, world, user,
//! tags), the true-occupancy text, PNG depth and colour images, and the PNG/JPEG photo reader
//! (whose accepted JPEGs go on to the apriltag library's C decoder: the fuzzer found it writing
//! outside its stack on a mutated photo, now guarded by `landmarks::pjpeg_guard`). The CI budget is
//! `CI_CASES` inputs per target; `ROLLATOR_FUZZ_CASES=N` sets another (docs/RELIABILITY.md has
//! the long run's figures).

mod skip;

use proptest::prelude::*;
use proptest::test_runner::{Config, TestCaseError, TestRunner};
use rollator::config::{
    parse_toml, BrakeCalibration, EncoderCalibration, KinectCalibration, RunConfig, TagMap,
    WalkerCalibration,
};
use rollator::dataset::{decode_depth, decode_rgb, parse_tum_trajectory, Dataset};
use std::path::{Path, PathBuf};
use std::time::Instant;

const CI_CASES: u32 = 3000;
/// An input taking longer than this to answer counts as a hang.
const HANG_S: f64 = 5.0;

fn cases() -> u32 {
    std::env::var("ROLLATOR_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(CI_CASES)
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn read(rel: &str) -> Vec<u8> {
    std::fs::read(root().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// The first `n` lines of a shipped file.
fn head(rel: &str, n: usize) -> Vec<u8> {
    let text = String::from_utf8(read(rel)).unwrap();
    text.lines()
        .take(n)
        .map(|l| format!("{l}\n"))
        .collect::<String>()
        .into_bytes()
}

/// Tokens that break parsers.
const TOKENS: &[&str] = &[
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e308",
    "1e309",
    "-1e300",
    "0",
    "-0",
    "-1",
    "4294967296",
    "99999999999999999999999",
    "0x1f",
    "abc",
    "",
    " ",
    "\t",
    "\n",
    "\r\n",
    "#",
    "=",
    "[",
    "]",
    "[[",
    "\"",
    "'",
    ",",
    ".",
    "true",
    "{",
    "}",
    "\u{0}",
    "\u{feff}",
    "é",
];

/// One edit of an input.
#[derive(Debug, Clone)]
enum Edit {
    Flip(usize, u8),
    Insert(usize, Vec<u8>),
    Delete(usize, usize),
    Duplicate(usize, usize),
    Truncate(usize),
    /// Replace the n-th whitespace-separated token.
    Token(usize, usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(a, b)| Edit::Flip(a, b)),
        (any::<usize>(), prop::collection::vec(any::<u8>(), 1..8))
            .prop_map(|(a, b)| Edit::Insert(a, b)),
        (any::<usize>(), 1usize..64).prop_map(|(a, n)| Edit::Delete(a, n)),
        (any::<usize>(), 1usize..256).prop_map(|(a, n)| Edit::Duplicate(a, n)),
        any::<usize>().prop_map(Edit::Truncate),
        (any::<usize>(), 0..TOKENS.len()).prop_map(|(a, t)| Edit::Token(a, t)),
        (any::<usize>(), 0..TOKENS.len()).prop_map(|(a, t)| Edit::Token(a, t)),
    ]
}

fn apply(mut bytes: Vec<u8>, edits: &[Edit]) -> Vec<u8> {
    for e in edits {
        let n = bytes.len();
        match e {
            Edit::Flip(at, b) if n > 0 => bytes[at % n] ^= b | 1,
            Edit::Insert(at, b) => {
                let at = if n == 0 { 0 } else { at % (n + 1) };
                bytes.splice(at..at, b.iter().copied());
            }
            Edit::Delete(at, len) if n > 0 => {
                let at = at % n;
                bytes.drain(at..(at + len).min(n));
            }
            Edit::Duplicate(at, len) if n > 0 => {
                let at = at % n;
                let piece: Vec<u8> = bytes[at..(at + len).min(n)].to_vec();
                bytes.splice(at..at, piece);
            }
            Edit::Truncate(at) if n > 0 => bytes.truncate(at % n),
            Edit::Token(k, t) => {
                // Token boundaries on the bytes, so non-UTF-8 input is edited too.
                let mut starts = Vec::new();
                let mut inside = false;
                for (i, b) in bytes.iter().enumerate() {
                    let ws = b.is_ascii_whitespace();
                    if !ws && !inside {
                        starts.push(i);
                    }
                    inside = !ws;
                }
                if let Some(&s) = starts.get(k % starts.len().max(1)) {
                    let end = (s..n)
                        .find(|&i| bytes[i].is_ascii_whitespace())
                        .unwrap_or(n);
                    bytes.splice(s..end, TOKENS[*t].bytes());
                }
            }
            _ => {}
        }
    }
    bytes
}

/// An input: a seed edited 0-7 times, or (one in eight) noise.
fn input(seeds: Vec<Vec<u8>>) -> impl Strategy<Value = Vec<u8>> {
    let n = seeds.len();
    prop_oneof![
        7 => (0..n, prop::collection::vec(edit(), 0..8))
            .prop_map(move |(s, edits)| apply(seeds[s].clone(), &edits)),
        1 => prop::collection::vec(any::<u8>(), 0..512),
    ]
}

/// Feeds `cases()` inputs from `seeds` to `parse` (which gets the input's bytes); a panic or an
/// input answered after more than `HANG_S` fails the test with the (shrunk) input.
fn fuzz(name: &str, seeds: Vec<Vec<u8>>, parse: impl Fn(&[u8])) {
    fuzz_n(name, cases(), seeds, parse)
}

/// [`fuzz`] with `n` inputs.
fn fuzz_n(name: &str, n: u32, seeds: Vec<Vec<u8>>, parse: impl Fn(&[u8])) {
    let mut runner = TestRunner::new(Config {
        cases: n,
        failure_persistence: None,
        // Seeded: the same inputs every run.
        rng_algorithm: proptest::test_runner::RngAlgorithm::ChaCha,
        ..Config::default()
    });
    let started = Instant::now();
    let result = runner.run(&input(seeds), |bytes| {
        let t = Instant::now();
        parse(&bytes);
        let took = t.elapsed().as_secs_f64();
        if took > HANG_S {
            return Err(TestCaseError::fail(format!("took {took:.1} s")));
        }
        Ok(())
    });
    eprintln!(
        "{name}: {n} inputs in {:.1} s",
        started.elapsed().as_secs_f64()
    );
    if let Err(e) = result {
        panic!("{name}: {e}");
    }
}

/// Writes `bytes` to `dir/name` and returns the path.
fn put(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

#[test]
fn tum_trajectories() {
    let seeds = vec![
        head("datasets/corner-dusty/groundtruth.txt", 40),
        head("datasets/kinematic-loop/groundtruth.txt", 40),
    ];
    let file = Path::new("fuzz.tum");
    fuzz("TUM", seeds, |b| {
        let _ = parse_tum_trajectory(file, &String::from_utf8_lossy(b));
        let _ = rollator::dataset::parse_tum_as_recorded(file, &String::from_utf8_lossy(b));
    });
}

/// A dataset directory with one fuzzed stream file: `Dataset::open` reads and checks them all.
#[test]
fn dataset_text_streams() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let files = [
        ("encoders.txt", head("datasets/corner-dusty/encoders.txt", 40)),
        ("groundtruth.txt", head("datasets/corner-dusty/groundtruth.txt", 40)),
        ("accelerometer.txt", head("datasets/corner-dusty/accelerometer.txt", 20)),
        ("depth.txt", head("datasets/corner-dusty/depth.txt", 10)),
        ("rgb.txt", head("datasets/corner-dusty/rgb.txt", 10)),
        (
            "landmarks.txt",
            b"# landmark observations\n# timestamp id range bearing\n0.100000 3 2.5 0.1\n0.200000 4 1.25 -0.3\n0.300000 3 2.4 0.12\n".to_vec(),
        ),
        (
            "velocity.txt",
            b"# velocity odometry\n# timestamp v omega\n0.000000 0.0 0.0\n0.100000 0.5 0.1\n0.200000 0.5 -0.1\n".to_vec(),
        ),
        (
            "brakes.txt",
            b"# brake commands\n# timestamp left right\n0.000000 0.0 0.0\n0.100000 0.5 0.25\n".to_vec(),
        ),
    ];
    for (k, (name, seed)) in files.iter().enumerate() {
        // The other streams absent: the fuzzed one alone decides.
        for (other, _) in &files {
            let _ = std::fs::remove_file(d.join(other));
        }
        let _ = k;
        fuzz(name, vec![seed.clone()], |b| {
            put(d, name, b);
            let _ = Dataset::open(d).map(|ds| ds.check_images());
        });
    }
}

#[test]
fn dataset_toml() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    put(
        d,
        "encoders.txt",
        &head("datasets/corner-dusty/encoders.txt", 20),
    );
    let seeds = vec![
        read("datasets/corner-dusty/dataset.toml"),
        read("datasets/kinematic-loop/dataset.toml"),
    ];
    fuzz("dataset.toml", seeds, |b| {
        put(d, "dataset.toml", b);
        let _ = Dataset::open(d);
    });
}

/// The [simulation.user] table of the shipped recording, as a user file.
fn user_seed() -> Vec<u8> {
    let v: toml::Value =
        toml::from_str(&String::from_utf8(read("datasets/corner-dusty/dataset.toml")).unwrap())
            .unwrap();
    toml::to_string(&v["simulation"]["user"])
        .unwrap()
        .into_bytes()
}

fn tags_seed() -> Vec<u8> {
    let world = rollator::sim::world::World::builtin("obstacle-course").unwrap();
    toml::to_string(&world.surveyed_tags(0.01))
        .unwrap()
        .into_bytes()
}

#[test]
fn toml_loaders() {
    let file = Path::new("fuzz.toml");
    let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
    fuzz("rollator.toml", vec![read("rollator.toml")], |b| {
        let _ = parse_toml::<RunConfig>(file, &text(b));
    });
    fuzz("walker.toml", vec![read("calibration/walker.toml")], |b| {
        let _ = parse_toml::<WalkerCalibration>(file, &text(b));
    });
    fuzz(
        "encoders.toml",
        vec![read("calibration/encoders.toml")],
        |b| {
            let _ = parse_toml::<EncoderCalibration>(file, &text(b));
        },
    );
    fuzz("kinect.toml", vec![read("calibration/kinect.toml")], |b| {
        let _ = parse_toml::<KinectCalibration>(file, &text(b));
    });
    fuzz("brakes.toml", vec![read("calibration/brakes.toml")], |b| {
        let _ = parse_toml::<BrakeCalibration>(file, &text(b));
    });
    fuzz("user", vec![user_seed()], |b| {
        let _ = parse_toml::<rollator::sim::user::UserProfile>(file, &text(b));
    });
    fuzz("tags.toml", vec![tags_seed()], |b| {
        let _ = parse_toml::<TagMap>(file, &text(b));
    });
    let worlds = ["corner", "corner-push", "hallway", "obstacle-course"]
        .iter()
        .map(|w| read(&format!("datasets/worlds/{w}.toml")))
        .collect();
    // A world that parses is built too: its ray casting and occupancy must not panic either.
    fuzz("world", worlds, |b| {
        if let Ok(w) = rollator::sim::world::World::parse(file, &text(b)) {
            let _ = w.surveyed_tags(0.01);
        }
    });
}

#[test]
fn occupancy_truth() {
    let seed = read("datasets/corner-dusty/occupancy.txt");
    fuzz("occupancy.txt", vec![seed], |b| {
        let _ = rollator::sim::world::occupancy::OccupancyTruth::parse(
            "occupancy.txt",
            &String::from_utf8_lossy(b),
        );
    });
}

/// A small PNG: 16-bit grey (a depth image) or 8-bit colour.
fn small_png(depth: bool) -> Vec<u8> {
    let (w, h) = (24u32, 16u32);
    let mut bytes = Vec::new();
    let mut enc = png::Encoder::new(&mut bytes, w, h);
    let data: Vec<u8> = if depth {
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Sixteen);
        (0..w * h)
            .flat_map(|i| ((i * 97 % 5000) as u16).to_be_bytes())
            .collect()
    } else {
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        (0..w * h * 3).map(|i| (i * 31 % 251) as u8).collect()
    };
    let mut wr = enc.write_header().unwrap();
    wr.write_image_data(&data).unwrap();
    wr.finish().unwrap();
    bytes
}

#[test]
fn png_images() {
    let dir = tempfile::tempdir().unwrap();
    let seeds = vec![small_png(true), small_png(false)];
    fuzz("PNG", seeds, |b| {
        let p = put(dir.path(), "image.png", b);
        let _ = decode_depth(&p, 5000.0, None);
        let _ = decode_rgb(&p, None);
        let _ = rollator::dataset::read_png_header(&p);
        let _ = rollator::landmarks::read_gray_image(&p);
    });
}

/// The photo reader on JPEGs: the shipped AprilTag photos, mutated (a JPEG the Rust decoder
/// accepts goes on to the apriltag library's C decoder).
#[test]
fn jpeg_photos() {
    let photos = root().join("../shared/data/apriltag");
    let seeds: Vec<Vec<u8>> = std::fs::read_dir(&photos)
        .map(|d| {
            d.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "jpg"))
                .take(2)
                .map(|p| std::fs::read(p).unwrap())
                .collect()
        })
        .unwrap_or_default();
    if seeds.is_empty() {
        skip::skip("no JPEG photos in ../shared/data/apriltag");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    // A photo is 120 kB, decoded twice: a sixth of the budget.
    fuzz_n("JPEG", cases().div_ceil(6), seeds, |b| {
        let p = put(dir.path(), "photo.jpg", b);
        let _ = rollator::landmarks::read_gray_image(&p);
    });
}
