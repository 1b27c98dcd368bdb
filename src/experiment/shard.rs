//! Sweeps split over processes and machines. A sweep is a fixed list of trials, each defined by
//! its global index alone; shard K of N runs the trials whose index i has i % N == K (round
//! robin, so every shard gets its share of every mode). Every trial leaves one JSON line in a
//! trials file whose first line names the run; merging checks that the shards are of one run,
//! complete and disjoint, and hands back the trials in index order, from which the tables and
//! pictures are made exactly as an unsharded run makes them.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::str::FromStr;

/// Which part of a sweep this process runs: the trials `i` with `i % count == index`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// The whole sweep in one process.
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// True when this shard runs trial `trial`.
    pub fn takes(self, trial: usize) -> bool {
        trial % self.count == self.index
    }

    pub fn is_whole(self) -> bool {
        self.count == 1
    }

    /// The trials file of a run named `stem` (e.g. `course-thesis`): `STEM.trials.jsonl` for the
    /// whole sweep, `STEM.shard-K-of-N.jsonl` for a shard.
    pub fn file_name(self, stem: &str) -> String {
        if self.is_whole() {
            format!("{stem}.trials.jsonl")
        } else {
            format!("{stem}.shard-{}-of-{}.jsonl", self.index, self.count)
        }
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let expected = || {
            format!(
                "`{s}`: expected K/N, shard K (counted from 0) of N, 0 <= K < N, e.g. 0/3 \
                 (Kubernetes: $JOB_COMPLETION_INDEX/N, Slurm: $SLURM_ARRAY_TASK_ID/N with --array=0-(N-1))"
            )
        };
        let (k, n) = s.split_once('/').ok_or_else(expected)?;
        let (index, count) = match (k.trim().parse::<usize>(), n.trim().parse::<usize>()) {
            (Ok(k), Ok(n)) => (k, n),
            _ => return Err(expected()),
        };
        if count == 0 || index >= count {
            return Err(expected());
        }
        Ok(Shard { index, count })
    }
}

/// The first line of every trials file: which run its trials belong to. Two files are shards of
/// one run when their headers are equal but for `shard`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunHeader {
    /// `course` or `corner`.
    pub experiment: String,
    /// The stem of the run's output files (e.g. `course-thesis`).
    pub stem: String,
    /// Trials in the whole run.
    pub trials: usize,
    /// How the report names the run (its command and settings).
    pub command: String,
    /// What the experiment needs to rebuild its report besides the trials (modes, world...).
    pub plan: serde_json::Value,
    /// A fingerprint of the configuration and calibration the trials ran with.
    pub setup: String,
    /// The rollator version that ran the trials.
    pub version: String,
    pub shard: Shard,
}

/// A trial's line: its global index and what it measured.
pub trait TrialLine: Serialize + DeserializeOwned {
    fn index(&self) -> usize;
}

#[derive(Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
enum Line<T> {
    Run(Box<RunHeader>),
    Trial(T),
}

#[derive(Debug, thiserror::Error)]
pub enum ShardError {
    #[error("{file}: {message}")]
    Io { file: String, message: String },
    #[error("{file}:{line}: {message}")]
    Line {
        file: String,
        line: usize,
        message: String,
    },
    #[error("{0}")]
    Merge(String),
}

/// A 64-bit FNV-1a fingerprint (hex) of `value`'s JSON: equal settings give equal fingerprints
/// on every machine (serde_json writes fields in declaration order and floats exactly).
pub fn fingerprint<T: Serialize>(value: &T) -> String {
    let text = serde_json::to_string(value).unwrap_or_default();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// The fingerprint of what a trial's outcome depends on besides its definition: the run
/// configuration and the calibration.
pub fn setup_fingerprint(
    config: &crate::config::RunConfig,
    calibration: &crate::config::Calibration,
) -> String {
    let c = calibration;
    fingerprint(&(
        config,
        &c.walker,
        &c.encoders,
        &c.kinect,
        &c.brakes,
        &c.tags,
    ))
}

/// Writes `header` and the trials, one JSON line each, to `dir/header.shard.file_name(stem)`;
/// returns the file's path.
pub fn write_trials<T: TrialLine>(
    dir: &Path,
    header: &RunHeader,
    trials: &[T],
) -> Result<PathBuf, ShardError> {
    let path = dir.join(header.shard.file_name(&header.stem));
    let io = |e: &dyn fmt::Display| ShardError::Io {
        file: path.display().to_string(),
        message: format!("cannot write: {e}"),
    };
    let mut text =
        serde_json::to_string(&Line::<T>::Run(Box::new(header.clone()))).map_err(|e| io(&e))?;
    text.push('\n');
    for t in trials {
        text.push_str(&serde_json::to_string(&Line::Trial(t)).map_err(|e| io(&e))?);
        text.push('\n');
    }
    let mut f = std::fs::File::create(&path).map_err(|e| io(&e))?;
    f.write_all(text.as_bytes()).map_err(|e| io(&e))?;
    Ok(path)
}

/// The trials files named: files as they are, directories by their shards' files
/// (`*.shard-K-of-N.jsonl`, sorted; a merged run's `*.trials.jsonl` beside them is not a shard).
pub fn trials_files(paths: &[PathBuf]) -> Result<Vec<PathBuf>, ShardError> {
    let mut files = Vec::new();
    for p in paths {
        if p.is_dir() {
            let entries = std::fs::read_dir(p).map_err(|e| ShardError::Io {
                file: p.display().to_string(),
                message: format!("cannot list: {e}"),
            })?;
            let mut found: Vec<PathBuf> = entries
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| {
                    f.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.contains(".shard-") && n.ends_with(".jsonl"))
                })
                .collect();
            if found.is_empty() {
                return Err(ShardError::Merge(format!(
                    "{}: no shards' trials files (*.shard-K-of-N.jsonl) in this directory",
                    p.display()
                )));
            }
            found.sort();
            files.extend(found);
        } else {
            files.push(p.clone());
        }
    }
    Ok(files)
}

/// The header of a trials file (its first line).
pub fn read_header(file: &Path) -> Result<RunHeader, ShardError> {
    let f = open(file)?;
    let mut first = String::new();
    BufReader::new(f)
        .read_line(&mut first)
        .map_err(|e| ShardError::Io {
            file: file.display().to_string(),
            message: format!("cannot read: {e}"),
        })?;
    match serde_json::from_str::<Line<serde_json::Value>>(&first) {
        Ok(Line::Run(h)) => Ok(*h),
        Ok(Line::Trial(_)) => Err(line_error(file, 1, "expected the run's header first")),
        Err(e) => Err(line_error(file, 1, &format!("not a run header: {e}"))),
    }
}

fn open(file: &Path) -> Result<std::fs::File, ShardError> {
    std::fs::File::open(file).map_err(|e| ShardError::Io {
        file: file.display().to_string(),
        message: format!("cannot read: {e}"),
    })
}

fn line_error(file: &Path, line: usize, message: &str) -> ShardError {
    ShardError::Line {
        file: file.display().to_string(),
        line,
        message: message.to_string(),
    }
}

/// One trials file: its header and trials, each trial checked to belong to its shard.
fn read_trials<T: TrialLine>(file: &Path) -> Result<(RunHeader, Vec<T>), ShardError> {
    let reader = BufReader::new(open(file)?);
    let mut header: Option<RunHeader> = None;
    let mut trials = Vec::new();
    for (k, line) in reader.lines().enumerate() {
        let n = k + 1;
        let line = line.map_err(|e| line_error(file, n, &format!("cannot read: {e}")))?;
        if line.trim().is_empty() {
            continue;
        }
        let parsed: Line<T> = serde_json::from_str(&line)
            .map_err(|e| line_error(file, n, &format!("not a trial line: {e}")))?;
        match (parsed, &header) {
            (Line::Run(h), None) => header = Some(*h),
            (Line::Run(_), Some(_)) => {
                return Err(line_error(file, n, "a second run header"));
            }
            (Line::Trial(_), None) => {
                return Err(line_error(file, n, "a trial before the run's header"));
            }
            (Line::Trial(t), Some(h)) => {
                let i = t.index();
                if i >= h.trials || !h.shard.takes(i) {
                    return Err(line_error(
                        file,
                        n,
                        &format!(
                            "trial {i} does not belong to shard {} of a run of {} trials",
                            h.shard, h.trials
                        ),
                    ));
                }
                trials.push(t);
            }
        }
    }
    let header = header.ok_or_else(|| line_error(file, 1, "empty: no run header"))?;
    Ok((header, trials))
}

/// Reads the shards `files`, checks they are every shard of one run, each once and complete, and
/// returns the run's header (as an unsharded run writes it) and its trials in index order.
pub fn merge<T: TrialLine>(files: &[PathBuf]) -> Result<(RunHeader, Vec<T>), ShardError> {
    let mut first: Option<(PathBuf, RunHeader)> = None;
    let mut slots: Vec<Option<T>> = Vec::new();
    let mut seen_shards: Vec<Option<PathBuf>> = Vec::new();
    for file in files {
        let (h, trials) = read_trials::<T>(file)?;
        let (first_file, run) = first.get_or_insert_with(|| {
            slots = (0..h.trials).map(|_| None).collect();
            seen_shards = vec![None; h.shard.count];
            (file.clone(), h.clone())
        });
        let same_run = RunHeader {
            shard: run.shard,
            ..h.clone()
        } == *run;
        if !same_run || h.shard.count != run.shard.count {
            return Err(ShardError::Merge(format!(
                "{} and {} are not shards of one run: {}",
                first_file.display(),
                file.display(),
                difference(run, &h)
            )));
        }
        if let Some(other) = &seen_shards[h.shard.index] {
            return Err(ShardError::Merge(format!(
                "shard {} is given twice: {} and {}",
                h.shard,
                other.display(),
                file.display()
            )));
        }
        seen_shards[h.shard.index] = Some(file.clone());
        for t in trials {
            let i = t.index();
            if slots[i].is_some() {
                return Err(ShardError::Merge(format!(
                    "{}: trial {i} appears twice",
                    file.display()
                )));
            }
            slots[i] = Some(t);
        }
    }
    let (_, mut header) = first.ok_or_else(|| ShardError::Merge("no trials files given".into()))?;
    let missing_shards: Vec<String> = seen_shards
        .iter()
        .enumerate()
        .filter(|(_, f)| f.is_none())
        .map(|(k, _)| format!("{k}/{}", header.shard.count))
        .collect();
    if !missing_shards.is_empty() {
        return Err(ShardError::Merge(format!(
            "shards missing: {} (run them with --shard K/N)",
            missing_shards.join(", ")
        )));
    }
    let missing: Vec<usize> = (0..slots.len()).filter(|&i| slots[i].is_none()).collect();
    if !missing.is_empty() {
        let shown: Vec<String> = missing.iter().take(10).map(|i| i.to_string()).collect();
        return Err(ShardError::Merge(format!(
            "{} trials missing (an interrupted shard?): {}{}",
            missing.len(),
            shown.join(", "),
            if missing.len() > 10 { ", ..." } else { "" }
        )));
    }
    header.shard = Shard::WHOLE;
    Ok((header, slots.into_iter().flatten().collect()))
}

/// What differs between two headers, for the error.
fn difference(a: &RunHeader, b: &RunHeader) -> String {
    let mut d = Vec::new();
    if a.experiment != b.experiment {
        d.push(format!("experiment {} vs {}", a.experiment, b.experiment));
    }
    if a.stem != b.stem {
        d.push(format!("run {} vs {}", a.stem, b.stem));
    }
    if a.trials != b.trials {
        d.push(format!("{} trials vs {}", a.trials, b.trials));
    }
    if a.shard.count != b.shard.count {
        d.push(format!("{} shards vs {}", a.shard.count, b.shard.count));
    }
    if a.command != b.command || a.plan != b.plan {
        d.push("different commands".into());
    }
    if a.setup != b.setup {
        d.push(format!(
            "different configuration or calibration (fingerprint {} vs {})",
            a.setup, b.setup
        ));
    }
    if a.version != b.version {
        d.push(format!("rollator {} vs {}", a.version, b.version));
    }
    d.join("; ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    struct T {
        index: usize,
        value: f64,
    }

    impl TrialLine for T {
        fn index(&self) -> usize {
            self.index
        }
    }

    fn header(shard: Shard) -> RunHeader {
        RunHeader {
            experiment: "test".into(),
            stem: "test-run".into(),
            trials: 7,
            command: "rollator experiment test".into(),
            plan: serde_json::json!({"modes": ["a"]}),
            setup: fingerprint(&1.5),
            version: "0".into(),
            shard,
        }
    }

    fn value(i: usize) -> f64 {
        // Values whose shortest decimal form is long, to test that they come back exactly.
        (i as f64 + 0.1) / 3.0 * std::f64::consts::PI
    }

    fn write_shards(dir: &Path, n: usize) -> Vec<PathBuf> {
        (0..n)
            .map(|k| {
                let shard = Shard { index: k, count: n };
                let trials: Vec<T> = (0..7)
                    .filter(|&i| shard.takes(i))
                    .map(|i| T {
                        index: i,
                        value: value(i),
                    })
                    .collect();
                write_trials(dir, &header(shard), &trials).unwrap()
            })
            .collect()
    }

    #[test]
    fn shards_parse_from_k_of_n_and_refuse_the_rest() {
        assert_eq!("2/3".parse::<Shard>(), Ok(Shard { index: 2, count: 3 }));
        for bad in ["3/3", "0/0", "1", "a/3", "-1/3", "1/3/4"] {
            let e = bad.parse::<Shard>().unwrap_err();
            assert!(e.contains("expected K/N"), "{bad}: {e}");
        }
        // Every trial is taken by exactly one shard.
        for i in 0..20 {
            let takers = (0..3)
                .filter(|&k| Shard { index: k, count: 3 }.takes(i))
                .count();
            assert_eq!(takers, 1);
        }
    }

    #[test]
    fn merged_shards_give_every_trial_once_in_order_and_exactly() {
        let dir = tempfile::tempdir().unwrap();
        let mut files = write_shards(dir.path(), 3);
        files.reverse();
        let (h, trials): (RunHeader, Vec<T>) = merge(&files).unwrap();
        assert_eq!(h, header(Shard::WHOLE));
        assert_eq!(trials.len(), 7);
        for (i, t) in trials.iter().enumerate() {
            assert_eq!(t.index, i);
            assert_eq!(t.value.to_bits(), value(i).to_bits());
        }
        // A directory is read as its trials files.
        let (_, again): (RunHeader, Vec<T>) =
            merge(&trials_files(&[dir.path().to_path_buf()]).unwrap()).unwrap();
        assert_eq!(again, trials);
    }

    #[test]
    fn a_missing_repeated_or_foreign_shard_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let files = write_shards(dir.path(), 3);
        let e = merge::<T>(&files[..2]).unwrap_err().to_string();
        assert!(e.contains("shards missing: 2/3"), "{e}");
        let e = merge::<T>(&[files[0].clone(), files[1].clone(), files[0].clone()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("shard 0/3 is given twice"), "{e}");
        // A shard of another run (other settings) is named as such.
        let other = tempfile::tempdir().unwrap();
        let mut h = header(Shard { index: 2, count: 3 });
        h.setup = fingerprint(&2.5);
        let foreign = write_trials(
            other.path(),
            &h,
            &[T {
                index: 2,
                value: 0.0,
            }],
        )
        .unwrap();
        let e = merge::<T>(&[files[0].clone(), files[1].clone(), foreign])
            .unwrap_err()
            .to_string();
        assert!(e.contains("not shards of one run"), "{e}");
        assert!(e.contains("different configuration"), "{e}");
    }

    #[test]
    fn an_interrupted_or_damaged_shard_names_its_file_and_line() {
        let dir = tempfile::tempdir().unwrap();
        let files = write_shards(dir.path(), 2);
        // Shard 1 lost its last trial (killed mid-run).
        let text = std::fs::read_to_string(&files[1]).unwrap();
        let kept: Vec<&str> = text.lines().collect();
        std::fs::write(&files[1], kept[..kept.len() - 1].join("\n") + "\n").unwrap();
        let e = merge::<T>(&files).unwrap_err().to_string();
        assert!(e.contains("1 trials missing"), "{e}");
        assert!(e.contains(": 5"), "{e}");
        // A line cut in half.
        std::fs::write(&files[1], format!("{}\n{{\"trial\": {{\"ind", kept[0])).unwrap();
        let e = merge::<T>(&files).unwrap_err().to_string();
        assert!(e.contains(&format!("{}:2:", files[1].display())), "{e}");
        // A trial in the wrong shard.
        std::fs::write(
            &files[1],
            format!("{}\n{{\"trial\":{{\"index\":2,\"value\":0.0}}}}\n", kept[0]),
        )
        .unwrap();
        let e = merge::<T>(&files).unwrap_err().to_string();
        assert!(e.contains("trial 2 does not belong to shard 1/2"), "{e}");
    }
}
