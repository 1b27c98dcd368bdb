//! What FastSLAM is given on a simulated recording, against the truth: the landmark observations
//! the pipeline hands the localizer (after the late-tag hand-off) compared with the range and
//! bearing computed from the ground-truth pose and the world's true tag positions, and the
//! encoder increments compared with the true motion under the motion model's covariance.
//!
//!     cargo run --release --example fastslam_diagnose -- DATASET [dead-reckoning|fastslam1|fastslam2]

use nalgebra::{Matrix3, Vector2, Vector3};
use rollator::config::{Calibration, CalibrationFiles, LoadedConfig, LocalizerKind};
use rollator::dataset::Dataset;
use rollator::geometry::{angle_diff, pose2_from_pose3, Pose2};
use rollator::landmarks::MeasurementNoise;
use rollator::localize::{
    build_localizer, range_bearing, CorrectionReport, Increment, LandmarkEstimate, Localizer,
    LocalizerCounts, LocalizerSetup, MotionModel, Observations, OdometryDelta, PoseEstimate,
};
use rollator::pipeline::{Handoff, Pipeline, TagStage};
use rollator::progress::Silent;
use rollator::runs::evaluate::pipeline_run;
use rollator::runs::replay::replay_start;
use rollator::sensors::{LandmarkObservation, Time};
use std::path::Path;
use std::sync::{Arc, Mutex};

#[derive(Default)]
struct Log {
    deltas: Vec<OdometryDelta>,
    landmarks: Vec<LandmarkObservation>,
}

/// A localizer that records what it is given and passes it on.
struct Recorder {
    inner: Box<dyn Localizer>,
    log: Arc<Mutex<Log>>,
}

impl Localizer for Recorder {
    fn name(&self) -> &'static str {
        self.inner.name()
    }
    fn reset(&mut self, pose: Pose2, t: Time) {
        self.inner.reset(pose, t)
    }
    fn predict(&mut self, d: &OdometryDelta) {
        self.log.lock().unwrap().deltas.push(*d);
        self.inner.predict(d)
    }
    fn correct(&mut self, o: &Observations<'_>) -> CorrectionReport {
        self.log
            .lock()
            .unwrap()
            .landmarks
            .extend_from_slice(o.landmarks);
        self.inner.correct(o)
    }
    fn estimate(&self) -> PoseEstimate {
        self.inner.estimate()
    }
    fn counts(&self) -> LocalizerCounts {
        self.inner.counts()
    }
    fn landmarks(&self) -> Vec<(u32, LandmarkEstimate)> {
        self.inner.landmarks()
    }
}

fn truth_at(stamps: &[f64], poses: &[Pose2], t: f64) -> Option<Pose2> {
    let i = stamps.partition_point(|s| *s <= t);
    if i == 0 || i >= stamps.len() {
        return None;
    }
    let (a, b) = (stamps[i - 1], stamps[i]);
    Some(poses[i - 1].interpolate(&poses[i], (t - a) / (b - a)))
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let m = v.iter().sum::<f64>() / n;
    let s = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt();
    (m, s)
}

fn main() -> anyhow::Result<()> {
    let dir = std::env::args().nth(1).expect("a dataset directory");
    let kind = match std::env::args().nth(2).as_deref() {
        Some("fastslam1") => LocalizerKind::FastSlam1,
        Some("fastslam2") => LocalizerKind::FastSlam2,
        _ => LocalizerKind::DeadReckoning,
    };
    let dataset = Dataset::open(&dir)?;
    let loaded = LoadedConfig::builtin();
    let cal_dir = dataset.calibration_dir().expect("a calibration directory");
    let calibration = Calibration::load(
        &CalibrationFiles {
            walker: cal_dir.join("walker.toml"),
            encoders: cal_dir.join("encoders.toml"),
            kinect: cal_dir.join("kinect.toml"),
            brakes: cal_dir.join("brakes.toml"),
            tags: None,
        },
        Path::new(""),
    )
    .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let mut run = loaded.run.clone();
    run.localizer.kind = LocalizerKind::FastSlam2; // so the tag stage runs
    let odometry = rollator::config::OdometryCalibration::from_walker(
        &calibration.walker,
        &calibration.encoders,
    );
    let setup = LocalizerSetup {
        measurement: MeasurementNoise::from_config(&run.landmarks),
        ..LocalizerSetup::new(&run.localizer, &odometry, run.seed)
    };
    let log = Arc::new(Mutex::new(Log::default()));
    let recorder = Recorder {
        inner: build_localizer(kind, &setup)?,
        log: log.clone(),
    };
    let pipeline = Pipeline::with_localizer(
        &run,
        &calibration,
        replay_start(&dataset),
        Box::new(recorder),
    )?;
    let tags = TagStage::for_config(&run, &calibration, Handoff::NextFrame)?;
    let (result, _) = pipeline_run(&dataset, pipeline, tags, None, &Silent)?;
    println!("{}: counts {:?}", result.name, result.counts);

    let gt = dataset.ground_truth().expect("ground truth");
    let stamps = gt.stamps.clone();
    let poses: Vec<Pose2> = gt.poses.iter().map(pose2_from_pose3).collect();
    let world_name = dataset
        .config()
        .simulation
        .as_ref()
        .and_then(|s| s.get("world"))
        .and_then(|w| w.as_str())
        .unwrap_or("obstacle-course")
        .to_string();
    let world = rollator::sim::world::World::load(&world_name)?;
    let tag_xy = |id: u32| {
        world.tags().iter().find(|t| t.id == id).map(|t| {
            let p = t.world_from_tag.translation.vector;
            Vector2::new(p.x, p.y)
        })
    };
    let log = log.lock().unwrap();

    // Landmarks.
    let noise = setup.measurement;
    let (mut dr, mut db, mut nr, mut nb, mut yaw, mut speed, mut rng) =
        (vec![], vec![], vec![], vec![], vec![], vec![], vec![]);
    for o in &log.landmarks {
        let (Some(p), Some(m)) = (truth_at(&stamps, &poses, o.t), tag_xy(o.id)) else {
            continue;
        };
        let (Some(p0), Some(p1)) = (
            truth_at(&stamps, &poses, o.t - 0.05),
            truth_at(&stamps, &poses, o.t + 0.05),
        ) else {
            continue;
        };
        let z = range_bearing::predict(&p, &m);
        let (sr, sb) = noise.sigmas(o.range);
        let e_r = o.range - z.x;
        let e_b = angle_diff(o.bearing, z.y);
        dr.push(e_r);
        db.push(e_b);
        nr.push(e_r / sr);
        nb.push(e_b / sb);
        yaw.push(angle_diff(p1.heading, p0.heading) / 0.1);
        speed.push((p1.translation() - p0.translation()).norm() / 0.1);
        rng.push(z.x);
    }
    let (m, s) = mean_std(&dr);
    println!(
        "landmarks used: {} observations; range error mean {m:.4} m sd {s:.4} m",
        dr.len()
    );
    let (m, s) = mean_std(&db);
    println!("bearing error mean {m:.5} rad sd {s:.5} rad");
    let (m, s) = mean_std(&nr);
    println!("normalised range error mean {m:.3} sd {s:.3} (1 if the noise model fits)");
    let (m, s) = mean_std(&nb);
    println!("normalised bearing error mean {m:.3} sd {s:.3}");
    // Regression of the bearing error on the yaw rate: a time offset dt gives e_b = -dt * yaw_rate.
    let slope = |x: &[f64], y: &[f64]| {
        let (mx, _) = mean_std(x);
        let (my, _) = mean_std(y);
        let c: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
        let v: f64 = x.iter().map(|a| (a - mx).powi(2)).sum();
        c / v
    };
    println!(
        "bearing error per yaw rate {:.4} s (a time offset shows here)",
        slope(&yaw, &db)
    );
    println!(
        "range error per speed {:.4} s, per range {:.4}",
        slope(&speed, &dr),
        slope(&rng, &dr)
    );
    for (lo, hi) in [(0.0, 1.5), (1.5, 2.5), (2.5, 3.5), (3.5, 10.0)] {
        let sel: Vec<usize> = (0..rng.len())
            .filter(|&i| rng[i] >= lo && rng[i] < hi)
            .collect();
        let pick = |v: &[f64]| sel.iter().map(|&i| v[i]).collect::<Vec<f64>>();
        let (mr, sr) = mean_std(&pick(&dr));
        let (mb, sb) = mean_std(&pick(&db));
        let (_, snr) = mean_std(&pick(&nr));
        let (_, snb) = mean_std(&pick(&nb));
        println!(
            "  range {lo}-{hi} m: n {:4} range err {mr:+.4}+-{sr:.4} (sd/sigma {snr:.2}), bearing err {mb:+.5}+-{sb:.5} (sd/sigma {snb:.2})",
            sel.len()
        );
    }

    // Odometry against the motion model.
    let model = MotionModel::new(run.localizer.motion.clone(), odometry.track_m);
    let braked = log
        .deltas
        .iter()
        .filter(|d| d.brake_left.max(d.brake_right) > 0.05)
        .count();
    println!(
        "encoder increments with a brake duty above 5% as the localizer saw them: {braked} of {}",
        log.deltas.len()
    );
    for (window, released) in [
        (0.1, false),
        (1.0, false),
        (0.1, true),
        (1.0, true),
        (5.0, true),
    ] {
        let mut nees = vec![];
        let mut errs: Vec<Vector3<f64>> = vec![];
        let mut sds: Vec<Vector3<f64>> = vec![];
        let mut inc = Increment::default();
        let mut start: Option<(f64, Pose2)> = None;
        for d in &log.deltas {
            let Some(p) = truth_at(&stamps, &poses, d.t) else {
                continue;
            };
            let Some((t0, p0)) = start else {
                start = Some((d.t, p));
                continue;
            };
            let mut d = *d;
            if released {
                d.brake_left = 0.0;
                d.brake_right = 0.0;
            }
            inc.add(&d, &model);
            if d.t - t0 >= window - 1e-9 {
                let truth_rel = p0.inverse() * p;
                let e = Vector3::new(
                    truth_rel.x - inc.relative.x,
                    truth_rel.y - inc.relative.y,
                    angle_diff(truth_rel.heading, inc.relative.heading),
                );
                let c: Matrix3<f64> = inc.covariance + Matrix3::identity() * 1e-12;
                if let Some(ci) = c.try_inverse() {
                    if inc.travel_m > 0.02 {
                        nees.push((e.transpose() * ci * e)[(0, 0)]);
                        errs.push(e);
                        sds.push(Vector3::new(
                            c[(0, 0)].sqrt(),
                            c[(1, 1)].sqrt(),
                            c[(2, 2)].sqrt(),
                        ));
                    }
                }
                inc = Increment::default();
                start = Some((d.t, p));
            }
        }
        let (mn, _) = mean_std(&nees);
        let comp = |k: usize| {
            let e: Vec<f64> = errs.iter().map(|v| v[k]).collect();
            let s: Vec<f64> = sds.iter().map(|v| v[k]).collect();
            (mean_std(&e), mean_std(&s).0)
        };
        let (x, y, h) = (comp(0), comp(1), comp(2));
        println!(
            "odometry over {window} s windows ({}, duties zeroed: {released}): mean NEES {mn:.2} (3 if the model fits); error x {:+.4}+-{:.4} (model sd {:.4}), y {:+.4}+-{:.4} ({:.4}), heading {:+.5}+-{:.5} ({:.5})",
            nees.len(), x.0 .0, x.0 .1, x.1, y.0 .0, y.0 .1, y.1, h.0 .0, h.0 .1, h.1
        );
    }
    Ok(())
}
