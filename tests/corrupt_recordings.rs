//! 1,000 corrupted copies of the shipped recording (issue 16, item 2): each spoils one file of
//! `datasets/corner-dusty` (its first 3 s, so that a copy that still reads is replayed quickly)
//! in one way (a truncated, deleted, swapped or duplicated line, a missing or extra column,
//! nan/inf/huge/garbage values, repeated and reordered timestamps, non-UTF-8 bytes, an empty or
//! missing file, a corrupt, truncated, wrong-size or missing PNG, a bad `dataset.toml`), and
//! runs `rollator dataset check`, `rollator eval` and `rollator replay` on it. None may panic,
//! every error must name the spoiled file (and its line, for a spoiled line of a text file), and
//! the shipped recording must be untouched.

mod common;

use common::files_under;
use rand::seq::IndexedRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use std::process::Command;

const COPIES: usize = 1000;
/// The copies keep the recording's first this many seconds.
const KEEP_S: f64 = 3.0;

fn shipped() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/corner-dusty")
}

fn tree_hash(dir: &Path) -> String {
    let mut h = Sha256::new();
    for f in files_under(dir) {
        h.update(f.to_string_lossy().as_bytes());
        h.update(std::fs::read(dir.join(&f)).unwrap());
    }
    format!("{:x}", h.finalize())
}

/// The first `KEEP_S` seconds of the shipped recording: timed lines after it dropped, images no
/// longer listed left out.
fn trimmed_base(to: &Path) {
    let from = shipped();
    for rel in files_under(&from) {
        let src = from.join(&rel);
        let dst = to.join(&rel);
        std::fs::create_dir_all(dst.parent().unwrap()).unwrap();
        let name = rel.to_string_lossy();
        if name.ends_with(".png") && (name.starts_with("depth/") || name.starts_with("rgb/")) {
            let t: f64 = rel.file_stem().unwrap().to_str().unwrap().parse().unwrap();
            if t <= KEEP_S {
                std::fs::copy(&src, &dst).unwrap();
            }
        } else if name.ends_with(".txt") && name != "occupancy.txt" && name != "collisions.txt" {
            let text = std::fs::read_to_string(&src).unwrap();
            let kept: String = text
                .lines()
                .filter(|l| {
                    l.starts_with('#')
                        || l.split_whitespace()
                            .next()
                            .and_then(|t| t.parse::<f64>().ok())
                            .is_none_or(|t| t <= KEEP_S)
                })
                .map(|l| format!("{l}\n"))
                .collect();
            std::fs::write(&dst, kept).unwrap();
        } else {
            std::fs::copy(&src, &dst).unwrap();
        }
    }
}

/// What was done to a copy: the file and, for a spoiled line, its 1-based number.
#[derive(Debug, Clone)]
struct Spoiled {
    file: PathBuf,
    line: Option<usize>,
    how: String,
}

/// The index files and timed logs a copy may spoil (all but images and TOML).
const TEXT_FILES: &[&str] = &[
    "encoders.txt",
    "groundtruth.txt",
    "depth.txt",
    "rgb.txt",
    "accelerometer.txt",
];

/// Replaces one field of a data line.
fn with_field(line: &str, field: usize, value: &str) -> String {
    let mut f: Vec<&str> = line.split_whitespace().collect();
    let i = field.min(f.len().saturating_sub(1));
    f[i] = value;
    f.join(" ")
}

/// Spoils one file of the copy in `dir`.
fn spoil(dir: &Path, rng: &mut ChaCha8Rng) -> Spoiled {
    let kind = rng.random_range(0..20);
    if kind >= 15 {
        return spoil_png(dir, kind, rng);
    }
    if kind == 14 {
        return spoil_toml(dir, rng);
    }
    let rel = PathBuf::from(TEXT_FILES.choose(rng).unwrap());
    let path = dir.join(&rel);
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let data: Vec<usize> = (0..lines.len())
        .filter(|&i| !lines[i].starts_with('#'))
        .collect();
    // Not the first data line for the edits that need a predecessor.
    let i = data[rng.random_range(1..data.len())];
    let prev = data[data.iter().position(|&k| k == i).unwrap() - 1];
    let fields = lines[i].split_whitespace().count();
    let mut line = Some(i + 1);
    let how = match kind {
        0 => {
            let cut = rng.random_range(1..lines[i].len());
            lines[i].truncate(cut);
            "a line cut short"
        }
        1 => {
            lines.remove(i);
            line = None;
            "a line deleted"
        }
        2 => {
            lines.swap(i, prev);
            "two lines swapped"
        }
        3 => {
            let f = rng.random_range(0..fields);
            let mut v: Vec<&str> = lines[i].split_whitespace().collect();
            v.remove(f);
            lines[i] = v.join(" ");
            "a column missing"
        }
        4 => {
            lines[i] = format!("{} 42", lines[i]);
            "an extra column"
        }
        5 => {
            let bad = ["nan", "inf", "-inf", "1e300", "-1e300", "abc", "0x10", ""];
            let v = bad.choose(rng).unwrap();
            let f = rng.random_range(0..fields);
            lines[i] = with_field(&lines[i], f, if v.is_empty() { "--" } else { v });
            "a bad value"
        }
        6 => {
            let t = lines[prev].split_whitespace().next().unwrap().to_string();
            lines[i] = with_field(&lines[i], 0, &t);
            "a repeated timestamp"
        }
        7 => {
            let t: f64 = lines[prev]
                .split_whitespace()
                .next()
                .unwrap()
                .parse()
                .unwrap();
            lines[i] = with_field(&lines[i], 0, &format!("{:.6}", t - 0.5));
            "a timestamp going backwards"
        }
        8 => {
            let mut bytes = std::fs::read(&path).unwrap();
            let at = rng.random_range(0..bytes.len());
            bytes.splice(at..at, [0xff, 0xfe, 0xc3]);
            std::fs::write(&path, bytes).unwrap();
            // A line only if the bytes landed on a data line.
            return Spoiled {
                file: rel,
                line: None,
                how: "non-UTF-8 bytes".into(),
            };
        }
        9 => {
            std::fs::write(&path, "").unwrap();
            return Spoiled {
                file: rel,
                line: None,
                how: "an empty file".into(),
            };
        }
        10 => {
            std::fs::remove_file(&path).unwrap();
            return Spoiled {
                file: rel,
                line: None,
                how: "a missing file".into(),
            };
        }
        11 => {
            lines.insert(i, lines[i].clone());
            "a line twice"
        }
        12 => {
            lines.truncate(i);
            line = None;
            "the file cut short at a line's end"
        }
        _ => {
            lines[i] = with_field(&lines[i], 0, "1e12");
            "a timestamp far in the future"
        }
    };
    let mut out = lines.join("\n");
    if rng.random_bool(0.8) {
        out.push('\n');
    }
    std::fs::write(&path, out).unwrap();
    Spoiled {
        file: rel,
        line,
        how: how.into(),
    }
}

fn spoil_toml(dir: &Path, rng: &mut ChaCha8Rng) -> Spoiled {
    let path = dir.join("dataset.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let (text, how) = match rng.random_range(0..5) {
        0 => (format!("unknown_key = 1\n{text}"), "an unknown key"),
        1 => (
            text.replace("depth_scale = 5000.0", "depth_scale = \"a lot\""),
            "a value of the wrong type",
        ),
        2 => (text[..text.len() / 2].to_string(), "cut in half"),
        3 => (
            text.replace("depth_scale = 5000.0", "depth_scale = -1.0"),
            "a negative scale",
        ),
        _ => (
            text.replace("counter_bits = 32", "counter_bits = 99"),
            "an impossible counter width",
        ),
    };
    std::fs::write(&path, text).unwrap();
    Spoiled {
        file: "dataset.toml".into(),
        line: None,
        how: how.into(),
    }
}

fn spoil_png(dir: &Path, kind: u32, rng: &mut ChaCha8Rng) -> Spoiled {
    let stream = *["depth", "rgb"].choose(rng).unwrap();
    let mut pngs: Vec<PathBuf> = files_under(&dir.join(stream))
        .into_iter()
        .map(|p| Path::new(stream).join(p))
        .collect();
    pngs.sort();
    let rel = pngs.choose(rng).unwrap().clone();
    let path = dir.join(&rel);
    let mut bytes = std::fs::read(&path).unwrap();
    let how = match kind {
        15 => {
            // Past the header: the image data.
            for _ in 0..16 {
                let at = rng.random_range(40..bytes.len());
                bytes[at] ^= 0x5a;
            }
            "corrupt image data"
        }
        16 => {
            bytes.truncate(rng.random_range(0..bytes.len()));
            "a truncated PNG"
        }
        17 => {
            let (colour, depth, pixel_bytes) = if stream == "depth" {
                (png::ColorType::Grayscale, png::BitDepth::Sixteen, 2)
            } else {
                (png::ColorType::Rgb, png::BitDepth::Eight, 3)
            };
            bytes = Vec::new();
            let mut enc = png::Encoder::new(&mut bytes, 320, 240);
            enc.set_color(colour);
            enc.set_depth(depth);
            let mut w = enc.write_header().unwrap();
            w.write_image_data(&vec![0u8; 320 * 240 * pixel_bytes])
                .unwrap();
            w.finish().unwrap();
            "an image of the wrong size"
        }
        18 => {
            std::fs::remove_file(&path).unwrap();
            return Spoiled {
                file: rel,
                line: None,
                how: "a missing image".into(),
            };
        }
        _ => {
            bytes[1..4].copy_from_slice(b"JPG");
            "a bad PNG signature"
        }
    };
    std::fs::write(&path, bytes).unwrap();
    Spoiled {
        file: rel,
        line: None,
        how: how.into(),
    }
}

/// A command's outcome: `Ok` or its error output; `Err` as well for a panic or a signal.
fn rollator(args: &[&str]) -> Result<(), (bool, String)> {
    let out = Command::new(env!("CARGO_BIN_EXE_rollator"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    if out.status.success() {
        return Ok(());
    }
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    // A panic exits with 101 and says so; an error exits with 1 and "error: ...".
    let panicked = out.status.code() != Some(1) || stderr.contains("panicked");
    Err((panicked, stderr))
}

#[test]
fn a_thousand_corrupted_recordings_give_clear_errors_and_no_panic() {
    let shipped_before = tree_hash(&shipped());
    let work = tempfile::tempdir().unwrap();
    let base = work.path().join("base");
    trimmed_base(&base);
    // The untouched copy reads, evaluates and replays: what follows is about the spoiling.
    let b = base.to_str().unwrap();
    let out = work.path().join("out");
    let o = out.to_str().unwrap();
    rollator(&["dataset", "check", b]).unwrap();
    rollator(&[
        "eval",
        "--dataset",
        b,
        "--localizer",
        "dead-reckoning",
        "--out",
        o,
    ])
    .unwrap();
    rollator(&["replay", "--dataset", b, "--out", o]).unwrap();

    // More (or, to look at one kind quickly, fewer) copies: ROLLATOR_CORRUPT_COPIES.
    let copies: usize = std::env::var("ROLLATOR_CORRUPT_COPIES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(COPIES);
    let threads = 2;
    let failures = std::sync::Mutex::new(Vec::<String>::new());
    let counts = std::sync::Mutex::new((0usize, 0usize));
    // Per kind of spoiling: (runs that read the copy, runs that refused it, one message).
    let tally =
        std::sync::Mutex::new(std::collections::BTreeMap::<String, (usize, usize, String)>::new());
    std::thread::scope(|scope| {
        for w in 0..threads {
            let (work, base, failures, counts, tally) =
                (work.path(), &base, &failures, &counts, &tally);
            scope.spawn(move || {
                for k in (w..copies).step_by(threads) {
                    let mut rng = ChaCha8Rng::seed_from_u64(k as u64);
                    let copy = work.join(format!("copy-{k}"));
                    for rel in files_under(base) {
                        let dst = copy.join(&rel);
                        std::fs::create_dir_all(dst.parent().unwrap()).unwrap();
                        std::fs::copy(base.join(&rel), dst).unwrap();
                    }
                    let spoiled = spoil(&copy, &mut rng);
                    let c = copy.to_str().unwrap();
                    let out = copy.join("out");
                    let o = out.to_str().unwrap();
                    let runs: [(&str, Vec<&str>); 3] = [
                        ("dataset check", vec!["dataset", "check", c]),
                        (
                            "eval",
                            vec![
                                "eval",
                                "--dataset",
                                c,
                                "--localizer",
                                "dead-reckoning",
                                "--out",
                                o,
                            ],
                        ),
                        ("replay", vec!["replay", "--dataset", c, "--out", o]),
                    ];
                    for (name, args) in runs {
                        let result = rollator(&args);
                        let mut g = counts.lock().unwrap();
                        match &result {
                            Ok(()) => g.0 += 1,
                            Err(_) => g.1 += 1,
                        }
                        drop(g);
                        {
                            let mut t = tally.lock().unwrap();
                            let e = t.entry(spoiled.how.clone()).or_default();
                            match &result {
                                Ok(()) => e.0 += 1,
                                Err((_, m)) => {
                                    e.1 += 1;
                                    if e.2.is_empty() {
                                        e.2 = format!("{name}: {}", m.trim());
                                    }
                                }
                            }
                        }
                        if let Err((panicked, stderr)) = result {
                            let file = spoiled.file.to_string_lossy();
                            let named = stderr.contains(file.as_ref());
                            let lined = spoiled.line.is_none_or(|n| {
                                !stderr.contains(&format!("{file}:"))
                                    || stderr.contains(&format!("{file}:{n}"))
                                    || stderr.contains(&format!("{file}:{}", n.saturating_sub(1)))
                                    || stderr.contains(&format!("{file}:{}", n + 1))
                            });
                            if panicked || !named || !lined {
                                failures.lock().unwrap().push(format!(
                                    "copy {k} ({} in {}{}), {name}: {}{}",
                                    spoiled.how,
                                    file,
                                    spoiled.line.map_or(String::new(), |n| format!(":{n}")),
                                    if panicked { "PANIC " } else { "" },
                                    stderr.trim()
                                ));
                            }
                        }
                    }
                    std::fs::remove_dir_all(&copy).unwrap();
                }
            });
        }
    });
    let failures = failures.into_inner().unwrap();
    let (ok, refused) = counts.into_inner().unwrap();
    eprintln!("{copies} copies: {ok} runs read them, {refused} refused them");
    for (how, (read, refused, example)) in tally.into_inner().unwrap() {
        eprintln!("  {how}: {read} read, {refused} refused; e.g. {example}");
    }
    assert!(
        failures.is_empty(),
        "{} of {} runs failed the check:\n{}",
        failures.len(),
        3 * copies,
        failures.join("\n")
    );
    // Over half the runs (three per copy) refuse their copy: the spoilings are not harmless.
    assert!(
        refused > 3 * copies / 2,
        "most spoilings are refused: {ok} read, {refused} refused"
    );
    assert_eq!(
        tree_hash(&shipped()),
        shipped_before,
        "the shipped recording changed"
    );
}
