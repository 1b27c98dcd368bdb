//! Recording a simulated run as a dataset (the foundation's format), with what only a simulator
//! knows: the world's true occupancy, every collision, and the exact settings to reproduce it.

use super::contact::CollisionEvent;
use super::simulator::{SimError, SimSample, SimSettings, Simulator};
use crate::config::{Calibration, OdometryCalibration};
use crate::dataset::{
    DatasetConfig, DatasetError, DatasetWriter, GroundTruthBody, ImageSize, WriterOptions,
};
use serde::Serialize;
use std::io::Write;
use std::path::Path;

/// Cell size and height band of the exported true occupancy (the walker's obstacle band).
pub const TRUTH_CELL_M: f64 = 0.05;
pub const TRUTH_BAND_M: (f64, f64) = (0.05, 2.0);

#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    #[error("{file}: {message}")]
    Write { file: String, message: String },
}

/// What a recording holds, for the summary a person reads.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecordSummary {
    pub duration_s: f64,
    pub route_completed: bool,
    pub distance_m: f64,
    pub depth_frames: usize,
    pub rgb_frames: usize,
    pub encoder_readings: usize,
    pub collisions_front: usize,
    pub collisions_side: usize,
    pub collisions_wheel: usize,
}

/// Writes `collisions.txt`: `timestamp category x y`, one line per event.
pub fn write_collisions(path: &Path, events: &[CollisionEvent]) -> Result<(), RecordError> {
    let err = |e: std::io::Error| RecordError::Write {
        file: path.display().to_string(),
        message: e.to_string(),
    };
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).map_err(err)?);
    writeln!(
        f,
        "# collisions of the walker with the world (one line per contact event)"
    )
    .map_err(err)?;
    writeln!(f, "# timestamp category x y   (category: front | side | wheel; x y of the rear-axle midpoint, m)")
        .map_err(err)?;
    for e in events {
        writeln!(f, "{:.6} {} {:.4} {:.4}", e.t, e.category, e.x, e.y).map_err(err)?;
    }
    f.flush().map_err(err)
}

/// Writes a calibration into `dir` as the four files a dataset can name.
fn write_calibration(dir: &Path, c: &Calibration) -> Result<(), RecordError> {
    let err = |f: &Path, e: String| RecordError::Write {
        file: f.display().to_string(),
        message: e,
    };
    std::fs::create_dir_all(dir).map_err(|e| err(dir, e.to_string()))?;
    let files: [(&str, Result<String, toml::ser::Error>); 4] = [
        ("walker.toml", toml::to_string(&c.walker)),
        ("encoders.toml", toml::to_string(&c.encoders)),
        ("kinect.toml", toml::to_string(&c.kinect)),
        ("brakes.toml", toml::to_string(&c.brakes)),
    ];
    for (name, text) in files {
        let f = dir.join(name);
        let text = text.map_err(|e| err(&f, e.to_string()))?;
        std::fs::write(
            &f,
            format!("# the calibration this recording was simulated with\n{text}"),
        )
        .map_err(|e| err(&f, e.to_string()))?;
    }
    Ok(())
}

/// Simulates a run with `settings` and records it into `out`.
pub fn record(
    settings: &SimSettings,
    calibration: &Calibration,
    out: &Path,
    overwrite: bool,
    progress: &indicatif::ProgressBar,
) -> Result<RecordSummary, RecordError> {
    let mut sim = Simulator::new(settings.clone(), calibration)?;
    let simulation = toml::Value::try_from(settings).map_err(|e| RecordError::Write {
        file: out.join("dataset.toml").display().to_string(),
        message: e.to_string(),
    })?;
    let k = &calibration.kinect.depth.intrinsics;
    let decimated = match settings.depth_decimation {
        1 => String::new(),
        d => format!(" (depth at decimation {d}: every {d}th row and column only, the rest 0)"),
    };
    let config = DatasetConfig {
        name: format!("simulated {} ({} user, {} floor, seed {})", settings.world, settings.user.name, floor_name(settings), settings.seed),
        notes: format!(
            "Recorded by `rollator simulate`. Ground truth is the rear-axle midpoint at {} Hz; frames at {} Hz{}; \
             collisions.txt lists every contact event; occupancy.txt / occupancy.png are the world's true \
             occupancy at {} m in the {}-{} m band. The [simulation] table reproduces the run bit for bit with the \
             calibration in calibration/.",
            settings.ground_truth_rate_hz, settings.frame_rate_hz, decimated, TRUTH_CELL_M, TRUTH_BAND_M.0, TRUTH_BAND_M.1
        ),
        calibration: Some("calibration".into()),
        groundtruth_body: GroundTruthBody::RearAxle,
        odometry: Some(OdometryCalibration::from_walker(&calibration.walker, &calibration.encoders)),
        images: Some(ImageSize { width: k.width_px, height: k.height_px }),
        simulation: Some(simulation),
        ..DatasetConfig::default()
    };
    let mut writer = DatasetWriter::create_with(out, &config, WriterOptions { overwrite })?;
    write_calibration(&out.join("calibration"), calibration)?;
    let truth = sim
        .world()
        .occupancy(TRUTH_CELL_M, TRUTH_BAND_M)
        .map_err(|e| RecordError::Write {
            file: out.join("occupancy.txt").display().to_string(),
            message: e.to_string(),
        })?;
    let werr = |f: &str, e: String| RecordError::Write {
        file: out.join(f).display().to_string(),
        message: e,
    };
    truth
        .write_text(&out.join("occupancy.txt"))
        .map_err(|e| werr("occupancy.txt", e.to_string()))?;
    truth
        .write_png(&out.join("occupancy.png"), 4)
        .map_err(|e| werr("occupancy.png", e.to_string()))?;

    progress.set_length((settings.duration_s * 10.0).ceil() as u64);
    let mut samples = Vec::new();
    let mut summary = RecordSummary {
        duration_s: 0.0,
        route_completed: false,
        distance_m: 0.0,
        depth_frames: 0,
        rgb_frames: 0,
        encoder_readings: 0,
        collisions_front: 0,
        collisions_side: 0,
        collisions_wheel: 0,
    };
    let mut last_xy: Option<(f64, f64)> = None;
    let mut path = Vec::new();
    // Advance in 0.1 s slices so that memory stays small and the progress bar moves.
    let mut slice_end = 0.0;
    while !sim.finished() {
        slice_end += 0.1;
        sim.advance(slice_end, &mut samples)?;
        for s in samples.drain(..) {
            match &s {
                SimSample::Encoder(r) => {
                    writer.write_encoder(r)?;
                    summary.encoder_readings += 1;
                }
                SimSample::Depth(f) => {
                    writer.write_depth(f)?;
                    summary.depth_frames += 1;
                }
                SimSample::Rgb(f) => {
                    writer.write_rgb(f)?;
                    summary.rgb_frames += 1;
                }
                SimSample::Accel(a) => writer.write_accel(a)?,
                SimSample::GroundTruth(g) => {
                    let p = g.pose.translation.vector;
                    if let Some((x, y)) = last_xy {
                        summary.distance_m += (p.x - x).hypot(p.y - y);
                    }
                    last_xy = Some((p.x, p.y));
                    path.push((p.x, p.y));
                    writer.write_ground_truth(g)?;
                }
                SimSample::Collision(_) => {}
            }
        }
        progress.set_position((sim.time() * 10.0) as u64);
    }
    writer.finish()?;
    write_collisions(&out.join("collisions.txt"), sim.collisions())?;
    for e in sim.collisions() {
        match e.category {
            super::contact::CollisionCategory::Front => summary.collisions_front += 1,
            super::contact::CollisionCategory::Side => summary.collisions_side += 1,
            super::contact::CollisionCategory::Wheel => summary.collisions_wheel += 1,
        }
    }
    summary.duration_s = sim.time();
    plot_run(
        &out.join("path.png"),
        settings,
        &truth,
        &path,
        sim.collisions(),
    )?;
    summary.route_completed = sim.user().phase() == super::user::UserPhase::Arrived;
    Ok(summary)
}

/// The walked path over the true occupancy, with a cross at every collision (red: wheel,
/// orange: side, purple: front).
pub fn plot_run(
    file: &Path,
    settings: &SimSettings,
    truth: &super::world::OccupancyTruth,
    path: &[(f64, f64)],
    collisions: &[CollisionEvent],
) -> Result<(), RecordError> {
    use super::contact::CollisionCategory;
    use crate::plot::{plot_map, Marker, Series};
    use plotters::style::RGBColor;
    let mut occupied = Vec::new();
    for iy in 0..truth.height {
        for ix in 0..truth.width {
            if truth.cells[iy * truth.width + ix] {
                let c = truth.cell_centre(ix, iy);
                occupied.push((c.x, c.y));
            }
        }
    }
    let markers: Vec<Marker> = collisions
        .iter()
        .map(|e| Marker {
            x: e.x,
            y: e.y,
            color: match e.category {
                CollisionCategory::Wheel => RGBColor(214, 39, 40),
                CollisionCategory::Side => RGBColor(255, 127, 14),
                CollisionCategory::Front => RGBColor(148, 103, 189),
            },
        })
        .collect();
    let title = format!(
        "{}: {} user, {} floor, seed {} ({} collisions)",
        settings.world,
        settings.user.name,
        floor_name(settings),
        settings.seed,
        collisions.len()
    );
    let series = [Series {
        name: "walked (rear axle)",
        points: path,
        color: RGBColor(31, 119, 180),
        width: 2,
    }];
    plot_map(file, &title, &occupied, truth.cell_m, &series, &markers).map_err(|e| {
        RecordError::Write {
            file: file.display().to_string(),
            message: e.to_string(),
        }
    })
}

fn floor_name(s: &SimSettings) -> &'static str {
    match s.floor {
        super::simulator::Floor::Clean => "clean",
        super::simulator::Floor::Dusty => "dusty",
    }
}
