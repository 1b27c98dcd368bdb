//! `rollator deploy` and `rollator record`: the walker's main loop. With `--simulate` it runs
//! against the simulator behind the same interface as the real devices.

use crate::cli::args::{ConfigArg, WalkArgs};
use anyhow::{bail, Context, Result};
use rollator::config::LoadedConfig;
use rollator::dataset::{DatasetConfig, DatasetWriter};
use rollator::deploy::{run, DeployOptions, DeploySummary};
use rollator::geometry::Pose2;
use rollator::pipeline::Pipeline;
use rollator::pipeline::{Handoff, TagStage};
use rollator::sensors::WalkerIo;
use rollator::sim::simulator::Simulator;
use rollator::sim::source::SimSource;
use std::path::PathBuf;

/// The longest simulated walk when no `--duration` is given, s.
const SIMULATED_DURATION_S: f64 = 60.0;

#[derive(Debug, clap::Args)]
#[command(mut_arg("world", |a| a.help("Simulated world (with --simulate): a built-in world or a world TOML file")))]
#[command(mut_arg("user", |a| a.help("Simulated user (with --simulate): a built-in user or a user TOML file")))]
#[command(mut_arg("duration", |a| a.help("Longest walk, s (default: 60 s simulated; a real walk runs until Ctrl-C)")))]
pub struct DeployArgs {
    #[command(flatten)]
    pub config: ConfigArg,
    /// Record every sample and every brake command sent into this directory (a dataset).
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Run against the simulator (walker, room, user, Kinect) instead of the devices.
    #[arg(long)]
    pub simulate: bool,
    #[command(flatten)]
    pub walk: WalkArgs,
    /// The board's serial port (needs `--features serial`).
    #[arg(long, default_value = "/dev/ttyACM0")]
    pub board: String,
    /// Which Kinect, when several are plugged in.
    #[arg(long, default_value_t = 0)]
    pub kinect: u32,
    /// The libfreenect to load (default: Debian's libfreenect.so.0.5); fakenect's library
    /// replays a dump from FAKENECT_PATH instead of a device (needs `--features kinect`).
    #[arg(long)]
    pub freenect_library: Option<PathBuf>,
    /// Where the real walk starts in the map's frame: X,Y,HEADING_DEG (default the origin).
    #[arg(long, value_parser = parse_start, allow_hyphen_values = true)]
    pub start: Option<Pose2>,
}

fn parse_start(s: &str) -> std::result::Result<Pose2, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|e| format!("{s:?}: {e}; expected X,Y,HEADING_DEG, e.g. 0.5,-1.2,90"))?;
    match v[..] {
        [x, y, h] if v.iter().all(|x| x.is_finite()) => Ok(Pose2::new(x, y, h.to_radians())),
        _ => Err(format!(
            "{s:?}: expected three finite numbers X,Y,HEADING_DEG, e.g. 0.5,-1.2,90"
        )),
    }
}

pub fn run_deploy(args: &DeployArgs, brake: bool) -> Result<()> {
    let (loaded, _) = args.config.load()?;
    if !args.simulate {
        // A real-time loop on the walker's laptop: no page faults for each frame's buffers.
        if !rollator::deploy::keep_freed_memory() {
            eprintln!("note: the allocator could not be told to keep freed memory; frames may be a little later");
        }
        return devices::run_on_devices(args, &loaded, brake);
    }
    let mut settings = args.walk.settings(
        SIMULATED_DURATION_S,
        loaded.calibration.kinect.frame_rate_hz,
    )?;
    settings.rgb_rate_hz = settings.frame_rate_hz.min(10.0);
    settings.render_rgb = loaded.run.localizer.kind.uses_landmarks() || args.record.is_some();
    let sim = Simulator::new(settings, &loaded.calibration)?;
    let start = sim.walker().pose();
    let mut pipeline = Pipeline::new(&loaded.run, &loaded.calibration, start)?;
    let mut io = SimSource::new(sim);
    let tags = TagStage::for_config(&loaded.run, &loaded.calibration, Handoff::NextFrame)?;
    let mut writer = recorder(
        args,
        brake,
        &format!(
            "simulated {}, {} user, seed {}",
            args.walk.world, args.walk.user, args.walk.seed
        ),
    )?;
    let summary = walk(&mut io, &mut pipeline, brake, writer.as_mut(), tags)?;
    finish(args, writer, &summary)
}

/// The dataset a walk is recorded into (`--record`), refusing to overwrite a recording.
fn recorder(args: &DeployArgs, brake: bool, what: &str) -> Result<Option<DatasetWriter>> {
    Ok(match &args.record {
        Some(dir) => {
            if dir.join("depth.txt").exists() {
                bail!("{}: holds a recording already", dir.display());
            }
            let config = DatasetConfig {
                name: format!(
                    "rollator {} ({what})",
                    if brake { "deploy" } else { "record" },
                ),
                ..DatasetConfig::default()
            };
            Some(
                DatasetWriter::create(dir, &config)
                    .with_context(|| format!("{}: cannot record", dir.display()))?,
            )
        }
        None => None,
    })
}

/// The walk with a status line.
fn walk(
    io: &mut dyn WalkerIo,
    pipeline: &mut Pipeline,
    brake: bool,
    record: Option<&mut DatasetWriter>,
    tags: Option<TagStage>,
) -> Result<DeploySummary> {
    let bar = indicatif::ProgressBar::new_spinner();
    let mut status = |line: &str| bar.set_message(line.to_string());
    let summary = run(
        io,
        pipeline,
        DeployOptions {
            brake,
            record,
            tags,
            status: &mut status,
            observers: Vec::new(),
        },
    )?;
    bar.finish_and_clear();
    Ok(summary)
}

/// Closes the recording and prints what the walk did.
fn finish(args: &DeployArgs, writer: Option<DatasetWriter>, summary: &DeploySummary) -> Result<()> {
    if let Some(w) = writer {
        let stats = w.finish()?;
        println!(
            "recorded {} depth frames, {} encoder readings into {}",
            stats.depth,
            stats.encoders,
            args.record
                .as_ref()
                .map_or(String::new(), |d| d.display().to_string())
        );
    }
    println!(
        "{} frames ({} braking), {} watchdog releases; latency frame -> command {:.2} ms median, {:.2} ms max",
        summary.walk.frames,
        summary.walk.braking_frames,
        summary.walk.releases_by_watchdog,
        summary.walk.latency_ms_median,
        summary.walk.latency_ms_max
    );
    if summary.record_dropped + summary.record_refused > 0 {
        println!(
            "recording: {} samples left out (the recorder fell behind or its disk failed), {} refused (time going backwards or values out of range)",
            summary.record_dropped, summary.record_refused
        );
    }
    if let Some(e) = &summary.record_error {
        println!(
            "recording: the disk failed {} times; the recorder retried until it took the writes again (last error: {e})",
            summary.record_stalls
        );
    }
    if let Some(why) = &summary.walk.ended_by {
        println!("the walk ended early: {why} (brakes released)");
    }
    Ok(())
}

#[cfg(all(feature = "kinect", feature = "serial"))]
mod devices {
    use super::*;
    use rollator::deploy::devices::DeviceWalker;
    use rollator::hw::kinect::{Kinect, KinectOptions};
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;

    static INTERRUPTED: AtomicBool = AtomicBool::new(false);

    extern "C" fn on_interrupt(_: libc::c_int) {
        INTERRUPTED.store(true, Ordering::Relaxed);
    }

    /// The real walker: the Kinect through libfreenect, the board on its serial port.
    pub fn run_on_devices(args: &DeployArgs, loaded: &LoadedConfig, brake: bool) -> Result<()> {
        let hint = "connect the walker (--board PATH names the board's port, --kinect N the Kinect), or run with --simulate";
        let board = rollator::hw::serial::open_board(&args.board)
            .map_err(|e| anyhow::anyhow!("{e}; {hint}"))?;
        let options = KinectOptions {
            rgb: loaded.run.localizer.kind.uses_landmarks() || args.record.is_some(),
            ..KinectOptions::default()
        };
        let mut kinect = Kinect::open(args.freenect_library.as_deref(), args.kinect, options)
            .map_err(|e| anyhow::anyhow!("{e}; {hint}"))?;
        kinect.start()?;
        let mut writer = recorder(args, brake, &format!("walker, board {}", args.board))?;
        // Ctrl-C ends the walk through the loop, so the brakes are released and the recording
        // closed; a second Ctrl-C still stops it (the board's watchdog releases the brakes).
        INTERRUPTED.store(false, Ordering::Relaxed);
        let stop = Arc::new(AtomicBool::new(false));
        // SAFETY: the handler only stores to an atomic.
        unsafe {
            libc::signal(
                libc::SIGINT,
                on_interrupt as extern "C" fn(libc::c_int) as libc::sighandler_t,
            );
        }
        let watcher = {
            let stop = stop.clone();
            std::thread::spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    if INTERRUPTED.swap(false, Ordering::Relaxed) {
                        stop.store(true, Ordering::Relaxed);
                        // SAFETY: restores the default so that a second Ctrl-C kills.
                        unsafe {
                            libc::signal(libc::SIGINT, libc::SIG_DFL);
                        }
                    }
                    std::thread::sleep(std::time::Duration::from_millis(20));
                }
            })
        };
        let mut io =
            DeviceWalker::new(kinect, board).stop_when(Some(stop.clone()), args.walk.duration);
        let mut pipeline = Pipeline::new(
            &loaded.run,
            &loaded.calibration,
            args.start.unwrap_or(Pose2::IDENTITY),
        )?;
        let tags = TagStage::for_config(&loaded.run, &loaded.calibration, Handoff::WhenReady)?;
        let summary = walk(&mut io, &mut pipeline, brake, writer.as_mut(), tags);
        stop.store(true, Ordering::Relaxed);
        let _ = watcher.join();
        let summary = summary?;
        let counts = io.board().counts();
        println!(
            "board: {} frames taken, {} rejected; {} board errors; Kinect: {} frames dropped",
            counts.accepted,
            counts.rejected(),
            io.board_errors.len(),
            io.kinect().dropped()
        );
        finish(args, writer, &summary)
    }
}

#[cfg(not(all(feature = "kinect", feature = "serial")))]
mod devices {
    use super::*;

    pub fn run_on_devices(_: &DeployArgs, _: &LoadedConfig, _: bool) -> Result<()> {
        bail!(
            "this rollator was built without the walker's devices: rebuild with \
             `cargo build --release --features kinect,serial` (Debian: libfreenect-dev), \
             or run with --simulate to use the simulator behind the same interface"
        )
    }
}
