//! The walls of the house, kept by reading the sources: the pipeline and the modules it is made
//! of never reach up into the simulator, the devices, evaluation, plotting or the runs above
//! them; the simulator and the devices never reach into the pipeline; the library reports
//! progress without a terminal crate. A `use` that breaks a wall fails here, naming file and line.

use std::path::{Path, PathBuf};

/// Everything but geometry and sensors, which the rest is built on.
const ALL_BUT_THE_BASE: &[&str] = &[
    "config",
    "dataset",
    "perception",
    "landmarks",
    "localize",
    "map",
    "control",
    "dynamics",
    "pipeline",
    "sim",
    "hw",
    "eval",
    "plot",
    "runs",
    "deploy",
    "experiment",
    "calibrate",
    "import",
];

/// The pipeline's parts never name the pipeline or anything above it.
const PARTS: &[&str] = &[
    "pipeline",
    "sim",
    "hw",
    "eval",
    "plot",
    "runs",
    "deploy",
    "experiment",
    "calibrate",
];

/// Rooms (top-level modules of the library) and the rooms they must not name (a room may have
/// several entries).
const WALLS: &[(&str, &[&str])] = &[
    ("geometry", ALL_BUT_THE_BASE),
    ("geometry", &["sensors"]),
    ("sensors", ALL_BUT_THE_BASE),
    ("perception", PARTS),
    ("map", PARTS),
    ("localize", PARTS),
    ("control", PARTS),
    // The walker's equations, shared by the simulator and the predictive controller: neither
    // side's modules, only config, geometry and sensors.
    ("dynamics", PARTS),
    (
        "dynamics",
        &[
            "control",
            "map",
            "localize",
            "perception",
            "landmarks",
            "dataset",
        ],
    ),
    ("landmarks", PARTS),
    (
        "pipeline",
        &[
            "sim",
            "hw",
            "eval",
            "plot",
            "runs",
            "deploy",
            "experiment",
            "calibrate",
            "import",
        ],
    ),
    (
        "sim",
        &[
            "pipeline",
            "runs",
            "deploy",
            "experiment",
            "hw",
            "eval",
            "plot",
        ],
    ),
    (
        "calibrate",
        &[
            "sim",
            "hw",
            "pipeline",
            "runs",
            "deploy",
            "experiment",
            "plot",
        ],
    ),
    (
        "hw",
        &[
            "pipeline",
            "runs",
            "deploy",
            "experiment",
            "sim",
            "eval",
            "plot",
            "dataset",
        ],
    ),
];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The room a source file belongs to: `src/<room>.rs` or `src/<room>/...`.
fn room(src: &Path, file: &Path) -> Option<String> {
    let rel = file.strip_prefix(src).ok()?;
    let first = rel.components().next()?.as_os_str().to_str()?;
    Some(first.trim_end_matches(".rs").to_string())
}

/// Every room a line names through `crate::room` (also inside `use crate::{a, b::c}` groups).
fn named_rooms(line: &str) -> Vec<String> {
    let code = line.split("//").next().unwrap_or("");
    let mut rooms = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find("crate::") {
        rest = &rest[i + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            // A group: every top-level name in it.
            let mut depth = 0;
            let mut name = String::new();
            for c in group.chars() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        rooms.push(std::mem::take(&mut name));
                        continue;
                    }
                    _ => {}
                }
                if depth == 0 && (c.is_alphanumeric() || c == '_') {
                    name.push(c);
                } else if depth == 0 && c == ':' && !name.is_empty() {
                    rooms.push(std::mem::take(&mut name));
                    name.push('\u{0}');
                }
            }
            rooms.push(name);
        } else {
            let name: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            rooms.push(name);
        }
    }
    rooms
        .into_iter()
        .filter(|n| !n.is_empty() && !n.starts_with('\u{0}'))
        .collect()
}

#[test]
fn the_group_parser_sees_every_room() {
    assert_eq!(named_rooms("use crate::sim::world::World;"), ["sim"]);
    assert_eq!(
        named_rooms("use crate::{sim::world, hw, map::{A, B}};"),
        ["sim", "hw", "map"]
    );
    assert_eq!(
        named_rooms("let x = crate::plot::Marker { }; // crate::eval"),
        ["plot"]
    );
    assert!(named_rooms("// a comment naming crate::sim").is_empty());
}

#[test]
fn no_room_reaches_through_its_walls() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    let mut broken = Vec::new();
    let mut checked = 0;
    for file in &files {
        let Some(room) = room(&src, file) else {
            continue;
        };
        let forbidden: Vec<&str> = WALLS
            .iter()
            .filter(|(r, _)| *r == room)
            .flat_map(|(_, names)| names.iter().copied())
            .collect();
        if forbidden.is_empty() {
            continue;
        }
        checked += 1;
        let text = std::fs::read_to_string(file).unwrap();
        for (n, line) in text.lines().enumerate() {
            if line.trim_start().starts_with("//") {
                continue;
            }
            for named in named_rooms(line) {
                if forbidden.contains(&named.as_str()) {
                    broken.push(format!(
                        "{}:{}: `{room}` names `{named}`: {}",
                        file.display(),
                        n + 1,
                        line.trim()
                    ));
                }
            }
        }
    }
    assert!(checked > 40, "only {checked} files checked");
    assert!(broken.is_empty(), "walls broken:\n{}", broken.join("\n"));
}

#[test]
fn the_library_reports_progress_without_indicatif() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut found = Vec::new();
    for file in &files {
        let room = room(&src, file).unwrap_or_default();
        if room == "cli" || room == "main" {
            continue;
        }
        let text = std::fs::read_to_string(file).unwrap();
        for (n, line) in text.lines().enumerate() {
            if line.contains("indicatif") && !line.trim_start().starts_with("//") {
                found.push(format!("{}:{}", file.display(), n + 1));
            }
        }
    }
    assert!(found.is_empty(), "indicatif in the library: {found:?}");
}
