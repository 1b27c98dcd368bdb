//! Recording a simulated run as a dataset (the foundation's format), with what only a simulator
//! knows: the world's true occupancy, every collision, and the exact settings to reproduce it.

use crate::config::{Calibration, OdometryCalibration};
use crate::dataset::{
    DatasetConfig, DatasetError, DatasetWriter, GroundTruthBody, ImageSize, WriterOptions,
};
use crate::pipeline::{Flow, Observer};
use crate::sensors::{BrakeCommand, Sample};
use crate::sim::contact::{CollisionEvent, ContactRecord, ContactTally};
use crate::sim::simulator::{SimError, SimSettings, Simulator};
use crate::sim::world::OccupancyTruth;
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};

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
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct RecordSummary {
    pub duration_s: f64,
    pub route_completed: bool,
    pub distance_m: f64,
    pub depth_frames: usize,
    pub rgb_frames: usize,
    pub encoder_readings: usize,
    /// Collision events as the thesis counted them, by category (`sim::contact::EventRules`).
    pub collisions_front: usize,
    pub collisions_side: usize,
    pub collisions_wheel: usize,
    /// Episodes of contact that never impeded the walk.
    pub scrapes: usize,
    /// Raw contacts (the lines of collisions.txt).
    pub contacts: usize,
}

/// Writes `collisions.txt`: one line per raw contact, its first four columns `timestamp category
/// x y` as before, then the obstacle, the motion around the contact and what it counted as.
pub fn write_collisions(path: &Path, contacts: &[ContactRecord]) -> Result<(), RecordError> {
    let err = |e: std::io::Error| RecordError::Write {
        file: path.display().to_string(),
        message: e.to_string(),
    };
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).map_err(err)?);
    writeln!(
        f,
        "# contacts of the walker with the world (one line per continuous contact); the collision \
         events, as the thesis counted them, are the lines of class event"
    )
    .map_err(err)?;
    writeln!(
        f,
        "# timestamp category x y solid speed_before yaw_rate_before speed_change heading_change class episode"
    )
    .map_err(err)?;
    use crate::sim::contact::{EFFECT_WINDOW_S, EPISODE_DISTANCE_M, EPISODE_GAP_S};
    writeln!(
        f,
        "# category: front | side | wheel; x y: the rear-axle midpoint, m; solid: the obstacle's index \
         in the world; speed_before m/s, yaw_rate_before rad/s: just before the contact; \
         speed_change m/s: the lowest speed along the travel within {EFFECT_WINDOW_S} s minus \
         speed_before; heading_change rad: beyond the turn being made, within {EFFECT_WINDOW_S} s; \
         class: event | repeat (impeded, but its episode's event is counted) | scrape; episode: \
         contacts with one obstacle, under {EPISODE_GAP_S} s apart and within {EPISODE_DISTANCE_M} m"
    )
    .map_err(err)?;
    for c in contacts {
        writeln!(
            f,
            "{:.6} {} {:.4} {:.4} {} {:.4} {:.4} {:.4} {:.4} {} {}",
            c.t,
            c.category,
            c.x,
            c.y,
            c.solid,
            c.speed_before,
            c.yaw_rate_before,
            c.speed_change,
            c.heading_change,
            c.class,
            c.episode
        )
        .map_err(err)?;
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

/// A simulated run being written as a dataset: the sensor streams as they come, the brake
/// commands, and at the end the collisions, the true occupancy and a picture of the path.
pub struct Recording {
    writer: DatasetWriter,
    out: PathBuf,
    settings: SimSettings,
    truth: OccupancyTruth,
    summary: RecordSummary,
    last_xy: Option<(f64, f64)>,
    path: Vec<(f64, f64)>,
    /// The first error, when the recording is written by the loop as an observer.
    error: Option<RecordError>,
}

impl Recording {
    /// Creates the dataset in `out` for a run of `settings`; `label` is added to its name (for
    /// example the controller that braked).
    pub fn create(
        sim: &Simulator,
        calibration: &Calibration,
        out: &Path,
        overwrite: bool,
        label: &str,
    ) -> Result<Self, RecordError> {
        let settings = sim.settings();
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
            name: format!("simulated {} ({} user, {} floor, seed {}){label}", settings.world, settings.user.name, floor_name(settings), settings.seed),
            notes: format!(
                "Recorded by `rollator simulate` or `rollator run`. Ground truth is the rear-axle midpoint at {} Hz; frames at {} Hz{}; \
                 collisions.txt lists every contact, the collision events and the scrapes; occupancy.txt / occupancy.png are the world's true \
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
        let writer = DatasetWriter::create_with(out, &config, WriterOptions { overwrite })?;
        write_calibration(&out.join("calibration"), calibration)?;
        let werr = |f: &str, e: String| RecordError::Write {
            file: out.join(f).display().to_string(),
            message: e,
        };
        let truth = sim
            .world()
            .occupancy(TRUTH_CELL_M, TRUTH_BAND_M)
            .map_err(|e| werr("occupancy.txt", e.to_string()))?;
        truth
            .write_text(&out.join("occupancy.txt"))
            .map_err(|e| werr("occupancy.txt", e.to_string()))?;
        truth
            .write_png(&out.join("occupancy.png"), 4)
            .map_err(|e| werr("occupancy.png", e.to_string()))?;
        Ok(Recording {
            writer,
            out: out.to_path_buf(),
            settings: settings.clone(),
            truth,
            summary: RecordSummary::default(),
            last_xy: None,
            path: Vec::new(),
            error: None,
        })
    }

    /// Writes one sample to its stream (collisions are written at the end).
    pub fn write(&mut self, s: &Sample) -> Result<(), RecordError> {
        match s {
            Sample::Encoder(r) => {
                self.writer.write_encoder(r)?;
                self.summary.encoder_readings += 1;
            }
            Sample::Depth(f) => {
                self.writer.write_depth(f)?;
                self.summary.depth_frames += 1;
            }
            Sample::Rgb(f) => {
                self.writer.write_rgb(f)?;
                self.summary.rgb_frames += 1;
            }
            Sample::Accel(a) => self.writer.write_accel(a)?,
            Sample::GroundTruth(g) => {
                let p = g.pose.translation.vector;
                if let Some((x, y)) = self.last_xy {
                    self.summary.distance_m += (p.x - x).hypot(p.y - y);
                }
                self.last_xy = Some((p.x, p.y));
                self.path.push((p.x, p.y));
                self.writer.write_ground_truth(g)?;
            }
            Sample::Velocity(_) | Sample::Landmark(_) => {}
        }
        Ok(())
    }

    /// Logs a brake command sent to the walker.
    pub fn write_brake(&mut self, b: &BrakeCommand) -> Result<(), RecordError> {
        Ok(self.writer.write_brake(b)?)
    }

    /// The error that stopped the recording, if one did while it observed a loop.
    pub fn take_error(&mut self) -> Option<RecordError> {
        self.error.take()
    }

    fn keep(&mut self, written: Result<(), RecordError>) -> Flow {
        match written {
            Ok(()) => Flow::Continue,
            Err(e) => {
                self.error.get_or_insert(e);
                Flow::Stop
            }
        }
    }

    /// The true occupancy of the recorded world.
    pub fn truth(&self) -> &OccupancyTruth {
        &self.truth
    }

    /// Closes the streams and writes collisions.txt and path.png.
    pub fn finish(self, sim: &Simulator) -> Result<RecordSummary, RecordError> {
        let mut summary = self.summary;
        self.writer.finish()?;
        write_collisions(&self.out.join("collisions.txt"), sim.contacts())?;
        summary.count_collisions(&sim.contact_tally());
        summary.duration_s = sim.time();
        summary.route_completed = sim.user().phase() == crate::sim::user::UserPhase::Arrived;
        plot_run(
            &self.out.join("path.png"),
            &self.settings,
            &self.truth,
            &self.path,
            sim.collisions(),
        )?;
        Ok(summary)
    }
}

/// The recording as the loop's observer: every sample and every command sent.
impl Observer for Recording {
    fn sample(&mut self, sample: &Sample) -> Flow {
        let written = self.write(sample);
        self.keep(written)
    }
    fn command(&mut self, command: &BrakeCommand) -> Flow {
        let written = self.write_brake(command);
        self.keep(written)
    }
}

impl RecordSummary {
    fn count_collisions(&mut self, tally: &ContactTally) {
        self.collisions_front = tally.front;
        self.collisions_side = tally.side;
        self.collisions_wheel = tally.wheel;
        self.scrapes = tally.scrapes;
        self.contacts = tally.contacts;
    }
}

/// Simulates a run with `settings` (no brakes) and records it into `out`.
pub fn record(
    settings: &SimSettings,
    calibration: &Calibration,
    out: &Path,
    overwrite: bool,
    progress: &dyn crate::progress::Progress,
) -> Result<RecordSummary, RecordError> {
    let mut sim = Simulator::new(settings.clone(), calibration)?;
    let mut rec = Recording::create(&sim, calibration, out, overwrite, "")?;
    progress.set_length((settings.duration_s * 10.0).ceil() as u64);
    let mut samples = Vec::new();
    // Advance in 0.1 s slices so that memory stays small and the progress bar moves.
    let mut slice_end = 0.0;
    while !sim.finished() {
        slice_end += 0.1;
        sim.advance(slice_end, &mut samples)?;
        for s in samples.drain(..) {
            rec.write(&s)?;
        }
        progress.set_position((sim.time() * 10.0) as u64);
    }
    rec.finish(&sim)
}

/// A collision drawn on a map: red for a rear wheel, orange for a side, purple for the front.
pub fn collision_marker(e: &CollisionEvent) -> crate::plot::Marker {
    use crate::sim::contact::CollisionCategory;
    use plotters::style::RGBColor;
    crate::plot::Marker {
        x: e.x,
        y: e.y,
        color: match e.category {
            CollisionCategory::Wheel => RGBColor(214, 39, 40),
            CollisionCategory::Side => RGBColor(255, 127, 14),
            CollisionCategory::Front => RGBColor(148, 103, 189),
        },
    }
}

/// The walked path over the true occupancy, with a cross at every collision (red: wheel,
/// orange: side, purple: front).
pub fn plot_run(
    file: &Path,
    settings: &SimSettings,
    truth: &crate::sim::world::OccupancyTruth,
    path: &[(f64, f64)],
    collisions: &[CollisionEvent],
) -> Result<(), RecordError> {
    use crate::plot::{plot_map, Marker, Series};
    use plotters::style::RGBColor;
    let occupied = truth.occupied_centres();
    let markers: Vec<Marker> = collisions.iter().map(collision_marker).collect();
    let title = format!(
        "{}: {} user, {} floor, seed {} ({} collision events)",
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
        crate::sim::simulator::Floor::Clean => "clean",
        crate::sim::simulator::Floor::Dusty => "dusty",
    }
}
