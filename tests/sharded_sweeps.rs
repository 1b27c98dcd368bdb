//! Sweeps split into shards, run separately and merged, give exactly the unsharded run: every
//! file of the report byte for byte.

mod common;
mod skip;

use common::{files_under, ok, rollator};
use std::path::Path;

/// Every file of `whole` is in `merged` with the same bytes.
fn assert_same_files(whole: &Path, merged: &Path) {
    let files = files_under(whole);
    assert!(files.len() >= 4, "{files:?}");
    for f in files {
        let a = std::fs::read(whole.join(&f)).unwrap();
        let b = std::fs::read(merged.join(&f))
            .unwrap_or_else(|e| panic!("{}: not in the merged report: {e}", f.display()));
        assert!(a == b, "{}: the merged report differs", f.display());
    }
}

/// Runs `args` with `--out dir` (and `extra`), checking it succeeds.
fn run_into(args: &[&str], extra: &[&str], dir: &Path) -> String {
    let d = dir.to_str().unwrap();
    let mut all: Vec<&str> = args.to_vec();
    all.extend_from_slice(extra);
    all.extend_from_slice(&["--out", d]);
    ok(&rollator(&all))
}

#[test]
fn three_shards_of_a_30_trial_course_sweep_merge_into_the_unsharded_run() {
    let course = [
        "experiment",
        "course",
        "--trials",
        "10",
        "--modes",
        "open-loop,predictive",
        "--label",
        "sharded",
    ];
    // The job list: 30 trials, each defined by its index (mode, seed, person).
    let list = ok(&rollator(&[&course[..], &["--list"]].concat()));
    let jobs: Vec<&str> = list.lines().filter(|l| !l.starts_with('#')).collect();
    assert_eq!(jobs.len(), 30, "{list}");
    assert_eq!(jobs[0], "0\tmanual\t1\timpaired-A");
    assert_eq!(jobs[29], "29\tpredictive\t10\timpaired-A");

    let dir = tempfile::tempdir().unwrap();
    // The shards in three directories, as three machines would leave them, run at once.
    let shards: Vec<_> = (0..3)
        .map(|k| dir.path().join(format!("shard-{k}")))
        .collect();
    let running: Vec<_> = shards
        .iter()
        .enumerate()
        .map(|(k, d)| {
            let shard = format!("{k}/3");
            let mut args: Vec<&str> = course.to_vec();
            args.extend(["--shard", &shard, "--threads", "1", "--out"]);
            args.push(d.to_str().unwrap());
            std::process::Command::new(env!("CARGO_BIN_EXE_rollator"))
                .current_dir(common::root())
                .args(&args)
                .stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    for (k, child) in running.into_iter().enumerate() {
        let out = ok(&child.wait_with_output().unwrap());
        assert!(out.contains(&format!("shard {k}/3")), "{out}");
        // A shard leaves only its trials file: the run's header and its 10 trials.
        let files = files_under(&shards[k]);
        assert_eq!(files.len(), 1, "{files:?}");
        let text = std::fs::read_to_string(shards[k].join(&files[0])).unwrap();
        assert_eq!(text.lines().count(), 11);
    }
    let whole = dir.path().join("whole");
    run_into(&course, &[], &whole);
    let merged = dir.path().join("merged");
    let mut merge = vec!["experiment", "merge"];
    merge.extend(shards.iter().map(|d| d.to_str().unwrap()));
    merge.extend(["--out", merged.to_str().unwrap()]);
    ok(&rollator(&merge));
    assert_same_files(&whole, &merged);

    // Two shards of three are not the run: the missing one is named.
    let out = rollator(&[
        "experiment",
        "merge",
        shards[0].to_str().unwrap(),
        shards[1].to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("shards missing: 2/3"), "{err}");
}

#[test]
fn two_shards_of_the_corner_sweep_merge_into_the_unsharded_run() {
    let corner = ["experiment", "corner", "--trials", "1"];
    let dir = tempfile::tempdir().unwrap();
    let whole = dir.path().join("whole");
    run_into(&corner, &[], &whole);
    // Both shards into one directory, merged there.
    let shards = dir.path().join("shards");
    for k in ["1/2", "0/2"] {
        run_into(&corner, &["--shard", k], &shards);
    }
    ok(&rollator(&[
        "experiment",
        "merge",
        shards.to_str().unwrap(),
    ]));
    assert_same_files(&whole, &shards);
    // Merged again in place: the merged run's own trials file is not taken for a shard.
    ok(&rollator(&[
        "experiment",
        "merge",
        shards.to_str().unwrap(),
    ]));
    assert_same_files(&whole, &shards);

    // A shard of another run (other seeds) is refused, naming both files.
    let other = dir.path().join("other");
    run_into(&corner, &["--shard", "1/2", "--first-seed", "5"], &other);
    let out = rollator(&[
        "experiment",
        "merge",
        shards.join("corner.shard-0-of-2.jsonl").to_str().unwrap(),
        other.join("corner.shard-1-of-2.jsonl").to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("are not shards of one run"), "{err}");
    // A shard that makes no sense is refused before anything runs.
    let out = rollator(&[&corner[..], &["--shard", "2/2"]].concat());
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("expected K/N"));
}

/// The shard script every scheduler recipe runs (docs/recipes), with `TRIALS` trials per mode
/// into `out`, as this test's binary.
fn recipe(script: &str, out: &Path, env: &[(&str, &str)]) -> std::process::Command {
    let mut c = std::process::Command::new("bash");
    c.current_dir(common::root())
        .arg(format!("docs/recipes/{script}"))
        .env("ROLLATOR", env!("CARGO_BIN_EXE_rollator"))
        .env("TRIALS", "2")
        .env("OUT", out);
    for (k, v) in env {
        c.env(k, v);
    }
    c
}

/// The report the recipes' run makes unsharded.
fn unsharded_recipe_run(dir: &Path) -> std::path::PathBuf {
    let whole = dir.join("whole");
    run_into(
        &[
            "experiment",
            "course",
            "--trials",
            "2",
            "--world",
            "thesis-course",
            "--population",
            "high",
            "--modes",
            "predictive",
            "--label",
            "powered-high",
        ],
        &[],
        &whole,
    );
    whole
}

#[test]
fn the_slurm_and_kubernetes_recipes_run_every_index_and_merge_into_the_unsharded_run() {
    let dir = tempfile::tempdir().unwrap();
    let whole = unsharded_recipe_run(dir.path());
    // Slurm: the array's task ids, 0 to N - 1 as `--array` gives them, one task each.
    let sbatch =
        std::fs::read_to_string(common::root().join("docs/recipes/course.sbatch")).unwrap();
    let tasks = sbatch
        .lines()
        .find_map(|l| l.strip_prefix("#SBATCH --array=0-"))
        .and_then(|n| n.trim().parse::<usize>().ok())
        .expect("an #SBATCH --array=0-M line")
        + 1;
    assert!(
        sbatch.contains(&format!("N={tasks}\n")),
        "--array and N disagree"
    );
    let slurm = dir.path().join("slurm");
    for k in 0..tasks {
        let s = recipe(
            "course.sbatch",
            &slurm,
            &[("SLURM_ARRAY_TASK_ID", &k.to_string())],
        )
        .output()
        .unwrap();
        ok(&s);
    }
    ok(&recipe("merge.sh", &slurm, &[]).output().unwrap());
    assert_same_files(&whole, &slurm.join("report"));

    // Kubernetes: the container's command with each JOB_COMPLETION_INDEX of `completions`.
    let job = std::fs::read_to_string(common::root().join("docs/recipes/course-job.yaml")).unwrap();
    let field = |name: &str| {
        job.lines()
            .find_map(|l| l.trim().strip_prefix(name))
            .unwrap_or_else(|| panic!("no {name} in the job"))
            .trim()
            .to_string()
    };
    assert_eq!(field("completionMode:"), "Indexed");
    let completions: usize = field("completions:").parse().unwrap();
    // A flow sequence of double-quoted strings is JSON.
    let command: Vec<String> = serde_json::from_str(&field("command:")).unwrap();
    assert!(
        command[2].ends_with(&format!(" {completions}")),
        "{command:?}"
    );
    let k8s = dir.path().join("k8s");
    for k in 0..completions {
        let s = std::process::Command::new(&command[0])
            .current_dir(common::root())
            .args(&command[1..])
            .env("ROLLATOR", env!("CARGO_BIN_EXE_rollator"))
            .env("TRIALS", "2")
            .env("OUT", &k8s)
            .env("JOB_COMPLETION_INDEX", k.to_string())
            .output()
            .unwrap();
        ok(&s);
    }
    ok(&recipe("merge.sh", &k8s, &[]).output().unwrap());
    assert_same_files(&whole, &k8s.join("report"));
}

#[test]
fn the_gnu_parallel_recipe_runs_its_shards_and_merges_into_the_unsharded_run() {
    if std::process::Command::new("parallel")
        .arg("--version")
        .output()
        .is_err()
    {
        skip::skip("GNU parallel is not installed (apt-get install parallel)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let whole = unsharded_recipe_run(dir.path());
    let out = dir.path().join("parallel");
    ok(&recipe("parallel.sh", &out, &[("N", "3"), ("J", "2")])
        .output()
        .unwrap());
    assert_eq!(files_under(&out.join("shards")).len(), 3);
    assert_same_files(&whole, &out.join("report"));
}

#[test]
fn two_shards_of_the_localization_sweeps_merge_into_the_unsharded_run_but_for_what_it_cost() {
    let sweeps = [
        "experiment",
        "localization",
        "--sweep",
        "both",
        "--seeds",
        "1",
        "--duration",
        "6",
        "--localizers",
        "fastslam2,scan-matching",
    ];
    let list = ok(&rollator(&[&sweeps[..], &["--list"]].concat()));
    assert_eq!(
        list.lines().skip(1).collect::<Vec<_>>(),
        ["0\tA-clean\t1", "1\tA-dusty\t1", "2\tB-dusty\t1"]
    );
    let dir = tempfile::tempdir().unwrap();
    let whole = dir.path().join("whole");
    run_into(&sweeps, &[], &whole);
    let shards = dir.path().join("shards");
    for k in ["0/2", "1/2"] {
        run_into(&sweeps, &["--shard", k], &shards);
    }
    ok(&rollator(&[
        "experiment",
        "merge",
        shards.to_str().unwrap(),
    ]));
    // The wall-clock seconds each walk took are measured, not computed: the timing files and
    // the lines that carry them differ from run to run; everything else is the same bytes.
    let mut compared = 0;
    for f in files_under(&whole) {
        let name = f.to_string_lossy().to_string();
        if name.contains("timing") || name.ends_with(".jsonl") {
            continue;
        }
        let a = std::fs::read(whole.join(&f)).unwrap();
        let b = std::fs::read(shards.join(&f)).unwrap();
        assert!(a == b, "{name}: the merged report differs");
        compared += 1;
    }
    // localization.md, .json and a picture per case.
    assert_eq!(compared, 5);
}
