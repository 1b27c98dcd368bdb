//! End-to-end latency of `rollator deploy` on the real drivers: a depth frame's libfreenect
//! callback (fakenect replaying the shipped recording at the Kinect's 30 Hz) to its brake command
//! written to the board (a simulated board on a pseudo-terminal). One iteration is one frame;
//! the time reported is that frame's latency, not the loop's wall time. Needs `--features kinect`
//! and libfreenect-bin; without them it prints why and measures nothing.

use criterion::{criterion_group, criterion_main, Criterion};
use rollator::config::{LoadedConfig, LocalizerKind};
use rollator::dataset::Dataset;
use rollator::deploy::devices::DeviceWalker;
use rollator::deploy::{run, DeployOptions};
use rollator::hw::kinect::{fakenect::write_dump, Kinect, KinectOptions};
use rollator::hw::sim_board::board_on_pty;
use rollator::pipeline::{Handoff, Pipeline, TagStage};
use rollator::sensors::BrakeCommand;
use rollator::sensors::{CommandSink, Sample, SampleSource, SourceError};
use std::path::Path;
use std::time::{Duration, Instant};

const FAKENECT: &str = "/usr/lib/x86_64-linux-gnu/fakenect/libfreenect.so";
/// Times the recording is played back to back, so that criterion never runs out of frames.
const REPEATS: usize = 40;

/// Ends a `run` after a number of depth frames, and splits each frame's latency into its parts.
struct Frames<'a> {
    io: &'a mut DeviceWalker,
    left: u64,
    /// The last depth frame: (reached the laptop, handed to the loop).
    depth: Option<(Instant, Instant)>,
    parts: &'a mut Parts,
}

/// Each frame's latency in three parts, ms: waiting for the loop (the driver's queue and the
/// loop's other work), the pipeline step, writing the command.
#[derive(Default)]
struct Parts {
    queued: Vec<f64>,
    step: Vec<f64>,
    write: Vec<f64>,
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

impl SampleSource for Frames<'_> {
    fn next_sample(&mut self, timeout_s: f64) -> Result<Option<Sample>, SourceError> {
        let s = self.io.next_sample(timeout_s)?;
        if matches!(s, Some(Sample::Depth(_))) {
            self.left = self.left.saturating_sub(1);
            let now = Instant::now();
            self.depth = Some((self.io.arrived().unwrap_or(now), now));
        }
        Ok(s)
    }
    fn now(&self) -> f64 {
        self.io.now()
    }
    fn finished(&self) -> bool {
        self.left == 0
    }
    fn arrived(&self) -> Option<Instant> {
        self.io.arrived()
    }
}

impl CommandSink for Frames<'_> {
    fn send_brakes(&mut self, command: &BrakeCommand) -> Result<(), SourceError> {
        let called = Instant::now();
        let sent = self.io.send_brakes(command);
        // The first command after a depth frame is that frame's.
        if let Some((arrived, handed)) = self.depth.take() {
            self.parts.queued.push(ms(handed - arrived));
            self.parts.step.push(ms(called - handed));
            self.parts.write.push(ms(called.elapsed()));
        }
        sent
    }
}

/// The shipped recording as a fakenect dump played `REPEATS` times at three times its speed
/// (its depth is at 10 Hz; the Kinect's is 30 Hz). Repeats are hard links under new names.
fn long_dump(dir: &Path) -> std::io::Result<()> {
    let ds = Dataset::open(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/datasets/corner-dusty"
    ))
    .expect("the shipped recording");
    let once = dir.join("once");
    write_dump(ds.samples(rollator::dataset::ReadOptions::default()), &once)
        .expect("a fakenect dump");
    let names: Vec<String> = std::fs::read_to_string(once.join("INDEX.txt"))?
        .lines()
        .map(str::to_string)
        .collect();
    let parse = |n: &str| -> (char, f64, u64, String) {
        let mut parts = n.splitn(4, '-');
        let kind = parts.next().unwrap().chars().next().unwrap();
        let secs: f64 = parts.next().unwrap().parse().unwrap();
        let rest = parts.next().unwrap();
        let (ticks, ext) = rest.split_once('.').unwrap();
        (kind, secs, ticks.parse().unwrap(), ext.to_string())
    };
    let (_, first, _, _) = parse(&names[0]);
    let (_, last, _, _) = parse(names.last().unwrap());
    let span = (last - first) / 3.0 + 0.1;
    let long = dir.join("long");
    std::fs::create_dir_all(&long)?;
    let mut index = String::new();
    for k in 0..REPEATS {
        for n in &names {
            let (kind, secs, _, ext) = parse(n);
            let t = first + (secs - first) / 3.0 + k as f64 * span;
            let ticks = ((t - first) * 60e6) as u64 % (1 << 32);
            let name = format!("{kind}-{t:.6}-{ticks}.{ext}");
            std::fs::hard_link(once.join(n), long.join(&name))?;
            index.push_str(&name);
            index.push('\n');
        }
    }
    std::fs::write(long.join("INDEX.txt"), index)
}

fn deploy_latency(c: &mut Criterion) {
    latency(c, false);
    latency(c, true);
}

/// The latency of `rollator deploy` on the devices; `tags`: with FastSLAM 2.0 on AprilTags, the
/// colour frames going to the tag detector's own thread.
fn latency(c: &mut Criterion, tags: bool) {
    if !Path::new(FAKENECT).exists() {
        println!("deploy_latency skipped: {FAKENECT} missing (apt-get install libfreenect-bin)");
        return;
    }
    // As `rollator deploy` on the devices does.
    assert!(rollator::deploy::keep_freed_memory());
    let dir = tempfile::tempdir().unwrap();
    long_dump(dir.path()).unwrap();
    std::env::set_var("FAKENECT_PATH", dir.path().join("long"));
    let options = KinectOptions {
        rgb: tags,
        capacity: 64,
        ..KinectOptions::default()
    };
    let mut kinect = Kinect::open(Some(Path::new(FAKENECT)), 0, options).unwrap();
    kinect.start().unwrap();
    let (board, _board) = board_on_pty(5).unwrap();
    let loaded = LoadedConfig::builtin();
    let mut config = loaded.run.clone();
    if tags {
        config.localizer.kind = LocalizerKind::FastSlam2;
    }
    let mut pipeline = Pipeline::new(&config, &loaded.calibration, Default::default()).unwrap();
    let mut walker = DeviceWalker::new(kinect, board);
    let mut medians = Vec::new();
    let mut detection = Vec::new();
    let mut parts = Parts::default();
    let mut group = c.benchmark_group("deploy");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    let name = if tags {
        "frame_arrival_to_brake_command_with_tags"
    } else {
        "frame_arrival_to_brake_command"
    };
    group.bench_function(name, |b| {
        b.iter_custom(|iters| {
            let mut io = Frames {
                io: &mut walker,
                left: iters,
                depth: None,
                parts: &mut parts,
            };
            let mut status = |_: &str| {};
            let stage =
                TagStage::for_config(&config, &loaded.calibration, Handoff::WhenReady).unwrap();
            let s = run(
                &mut io,
                &mut pipeline,
                DeployOptions {
                    brake: true,
                    record: None,
                    tags: stage,
                    status: &mut status,
                    observers: Vec::new(),
                },
            )
            .unwrap();
            assert!(s.walk.ended_by.is_none(), "the dump ran out: {s:?}");
            if let Some(d) = &s.walk.detection {
                detection.extend_from_slice(&d.latency_ms);
            }
            medians.push(s.walk.latency_ms_median);
            Duration::from_secs_f64(s.walk.latency_ms_mean * 1e-3 * s.walk.frames as f64)
                .mul_f64(iters as f64 / s.walk.frames.max(1) as f64)
        })
    });
    group.finish();
    medians.sort_by(f64::total_cmp);
    println!(
        "{name}: median of per-run medians {:.2} ms over {} runs",
        medians[medians.len() / 2],
        medians.len()
    );
    println!(
        "  of which (medians over {} frames): queued {:.2} ms, pipeline step {:.2} ms, command write {:.3} ms",
        parts.step.len(),
        median(&mut parts.queued),
        median(&mut parts.step),
        median(&mut parts.write)
    );
    if tags {
        println!(
            "  tag detection, colour frame arrival to its tags used by a step: median {:.2} ms over {} results",
            median(&mut detection),
            detection.len()
        );
    }
}

criterion_group!(benches, deploy_latency);
criterion_main!(benches);
