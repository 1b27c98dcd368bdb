//! Evaluation of a localizer over a recorded dataset: metrics, tables and plots.
//!
//! The localizer starts at the ground-truth pose at the first odometry sample, so its estimate and
//! the ground truth share a frame and the ATE needs no alignment (one can still be asked for).

use super::map_quality::MapQuality;
use super::{ape, rpe, Alignment, ApeOptions, DeltaUnit, EvalError, RpeOptions, RpeRelation};
use crate::config::{
    load_toml, Calibration, EncoderCalibration, OdometryCalibration, WalkerCalibration,
};
use crate::dataset::{Dataset, DatasetError, GroundTruthBody, Stream, Trajectory};
use crate::geometry::{angle_diff, pose2_from_pose3, pose3_from_pose2, Pose3};
use crate::localize::{
    velocity_deltas, Localizer, LocalizerCounts, Observations, Odometer, OdometryDelta,
    OdometryRejections,
};
use crate::plot::{plot_top_view, PlotError, Series, PALETTE};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    #[error("{dataset}: {message}")]
    Unusable { dataset: String, message: String },
    #[error("{0}")]
    Eval(#[from] EvalError),
    #[error(transparent)]
    Plot(#[from] PlotError),
    #[error("{file}: cannot write: {message}")]
    Write { file: String, message: String },
}

/// How estimates are compared with ground truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EvalOptions {
    pub alignment: Alignment,
    /// Largest stamp difference of an associated pair.
    pub max_diff: f64,
    /// Added to the estimate's stamps before association.
    pub offset: f64,
    /// Segment length of the per-metre relative pose error.
    pub rpe_delta_m: f64,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions {
            alignment: Alignment::None,
            max_diff: 0.02,
            offset: 0.0,
            rpe_delta_m: 1.0,
        }
    }
}

/// The metrics of one localizer on one dataset, SI units. Keys are part of the CLI's JSON output.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metrics {
    pub localizer: String,
    /// Translation RMSE of the absolute trajectory error, m.
    pub ate_rmse: f64,
    /// Mean translation error of segments `rpe_delta_m` long, divided by their length (m per m);
    /// `null` when the path is shorter than one segment.
    pub rpe_trans_per_m: Option<f64>,
    /// Final position error as a percentage of the distance travelled.
    pub drift_percent: f64,
    /// At the last associated pose, m.
    pub final_position_error: f64,
    /// At the last associated pose, rad (absolute).
    pub final_heading_error: f64,
    /// Ground-truth path length over the evaluated span, m.
    pub distance: f64,
    /// Localizer updates (odometry predictions and corrections).
    pub updates: u64,
    /// Wall-clock seconds the localizer spent per update.
    pub seconds_per_update: f64,
    /// Associated pose pairs.
    pub matched: usize,
    /// Share of the map's occupied cells farther than 10 cm from any true obstacle; `null` when
    /// the run built no map or the dataset holds no true occupancy.
    pub dragged_fraction: Option<f64>,
    /// What the localizer used and refused (landmarks gated, ids unknown, recoveries, ...).
    pub counts: LocalizerCounts,
    /// The span every metric above is computed over: where the ground truth covers the estimate.
    pub coverage: Coverage,
}

/// How much of an estimate the ground truth covers. Every metric is restricted to the covered
/// span; a ground truth that ends (or starts) inside the estimate is said, never silently used.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Coverage {
    /// The estimate's first and last stamps (s).
    pub estimate_start_s: f64,
    pub estimate_end_s: f64,
    /// The span the metrics cover (s): the estimate's poses that the ground truth brackets.
    pub evaluated_start_s: f64,
    pub evaluated_end_s: f64,
    /// Evaluated span over the estimate's span (1 when the ground truth covers all of it).
    pub fraction: f64,
    /// The ground truth's first and last stamps (s), to see an estimate (its odometry) that
    /// stops before the truth does.
    pub truth_start_s: f64,
    pub truth_end_s: f64,
}

impl Coverage {
    /// Whether less than 99 % of the estimate is evaluated.
    pub fn partial(&self) -> bool {
        self.fraction < 0.99
    }

    /// Whether the estimate ends before the ground truth by more than 1 % of the truth's span
    /// (its odometry stopped early): the rest of the walk is not evaluated.
    pub fn ends_early(&self) -> bool {
        self.truth_end_s - self.estimate_end_s > 0.01 * (self.truth_end_s - self.truth_start_s)
    }
}

/// Gaps in an odometry stream: intervals longer than `threshold_s` between consecutive samples.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct GapStats {
    pub threshold_s: f64,
    pub count: usize,
    pub longest_s: f64,
    pub total_s: f64,
}

/// The gaps of a stream of sample times: intervals over five times the median interval (and over
/// 0.1 s), where the odometry said nothing and the motion in between is one long increment.
pub fn gaps(stamps: &[f64]) -> GapStats {
    let mut intervals: Vec<f64> = stamps
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|d| d.is_finite())
        .collect();
    if intervals.is_empty() {
        return GapStats::default();
    }
    let mut sorted = intervals.clone();
    sorted.sort_by(f64::total_cmp);
    let threshold = (5.0 * sorted[sorted.len() / 2]).max(0.1);
    intervals.retain(|d| *d > threshold);
    GapStats {
        threshold_s: threshold,
        count: intervals.len(),
        longest_s: intervals.iter().copied().fold(0.0, f64::max),
        total_s: intervals.iter().sum(),
    }
}

/// The gaps of the odometry [`run_localizer`] uses (encoders, else velocities).
pub fn odometry_gaps(dataset: &Dataset) -> GapStats {
    match odometry_source(dataset) {
        Some(OdometrySource::Encoders) => {
            let t: Vec<f64> = dataset.encoder_readings().iter().map(|r| r.t).collect();
            gaps(&t)
        }
        Some(OdometrySource::Velocity) => {
            let t: Vec<f64> = dataset.velocities().iter().map(|v| v.t).collect();
            gaps(&t)
        }
        None => GapStats::default(),
    }
}

/// What running a localizer over a dataset produced.
#[derive(Debug, Clone)]
pub struct LocalizerRun {
    pub name: String,
    /// The estimate after every update, as 3-D poses on the floor (z = 0).
    pub estimate: Trajectory,
    pub updates: u64,
    pub seconds: f64,
    pub rejections: OdometryRejections,
    pub counts: LocalizerCounts,
    /// The quality of the map the run built, where it built one and the truth is known.
    pub map: Option<MapQuality>,
}

/// Where the odometry calibration of a dataset comes from, in order: its `dataset.toml`
/// `[odometry]`, the walker.toml and encoders.toml of its calibration directory, or `fallback`.
pub fn resolve_odometry(
    dataset: &Dataset,
    fallback: &Calibration,
) -> Result<(OdometryCalibration, String), ReportError> {
    if let Some(o) = &dataset.config().odometry {
        return Ok((o.clone(), "dataset.toml [odometry]".into()));
    }
    if let Some(dir) = dataset.calibration_dir() {
        let walker: WalkerCalibration =
            load_toml(&dir.join("walker.toml")).map_err(DatasetError::from)?;
        let encoders: EncoderCalibration =
            load_toml(&dir.join("encoders.toml")).map_err(DatasetError::from)?;
        return Ok((
            OdometryCalibration::from_walker(&walker, &encoders),
            format!("{}", dir.display()),
        ));
    }
    Ok((
        OdometryCalibration::from_walker(&fallback.walker, &fallback.encoders),
        "the run configuration's calibration".into(),
    ))
}

/// The ground truth of a dataset, checked to be of the walker (rear-axle) body.
pub fn walker_ground_truth(dataset: &Dataset) -> Result<&Trajectory, ReportError> {
    let unusable = |message: String| ReportError::Unusable {
        dataset: dataset.dir().display().to_string(),
        message,
    };
    let gt = dataset
        .ground_truth()
        .filter(|g| !g.is_empty())
        .ok_or_else(|| {
            unusable(format!(
                "has no ground truth ({})",
                dataset.config().groundtruth_file()
            ))
        })?;
    if dataset.config().groundtruth_body != GroundTruthBody::RearAxle {
        return Err(unusable(
            "its ground truth is of the camera; evaluating a walker localizer needs rear-axle ground truth \
             (groundtruth_body = \"rear-axle\" in dataset.toml)"
                .into(),
        ));
    }
    Ok(gt)
}

/// The pose at time `t`, interpolated between the two nearest stamps (translation linearly,
/// rotation by slerp); `None` outside the trajectory's span.
pub fn interpolate_pose(traj: &Trajectory, t: f64) -> Option<Pose3> {
    let s = &traj.stamps;
    if s.is_empty() || t < s[0] || t > s[s.len() - 1] {
        return None;
    }
    let i = s.partition_point(|&x| x <= t);
    if i == 0 || i >= s.len() {
        return Some(traj.poses[i.min(s.len() - 1)]);
    }
    let (a, b) = (&traj.poses[i - 1], &traj.poses[i]);
    let f = (t - s[i - 1]) / (s[i] - s[i - 1]);
    Some(a.lerp_slerp(b, f))
}

/// The odometry stream a localizer is driven by.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum OdometrySource {
    /// `encoders.txt`, through [`Odometer`].
    Encoders,
    /// `velocity.txt`, through [`velocity_deltas`].
    Velocity,
}

impl OdometrySource {
    /// The stream's file name.
    pub fn file_name(self) -> &'static str {
        match self {
            OdometrySource::Encoders => Stream::Encoders.file_name(),
            OdometrySource::Velocity => Stream::Velocity.file_name(),
        }
    }
}

/// Which odometry [`run_localizer`] uses: the encoders when there are at least 2 readings,
/// otherwise the velocities when there are at least 2 samples, otherwise none.
pub fn odometry_source(dataset: &Dataset) -> Option<OdometrySource> {
    if dataset.encoder_readings().len() >= 2 {
        Some(OdometrySource::Encoders)
    } else if dataset.velocities().len() >= 2 {
        Some(OdometrySource::Velocity)
    } else {
        None
    }
}

/// Runs `localizer` over the dataset's odometry (see [`odometry_source`]: the encoders, or
/// without them the velocity samples turned into wheel travel on `odometry.track_m`), starting
/// at the ground-truth pose, and corrects it with the dataset's landmark observations
/// (`landmarks.txt`), those sharing a timestamp together, after the odometry up to that time:
/// an observation made before an increment's end time is applied before the increment.
pub fn run_localizer(
    dataset: &Dataset,
    localizer: &mut dyn Localizer,
    odometry: &OdometryCalibration,
    progress: &dyn crate::progress::Progress,
) -> Result<LocalizerRun, ReportError> {
    let gt = walker_ground_truth(dataset)?;
    let unusable = |message: String| ReportError::Unusable {
        dataset: dataset.dir().display().to_string(),
        message,
    };
    let readings = dataset.encoder_readings();
    let velocities = dataset.velocities();
    let source = odometry_source(dataset).ok_or_else(|| {
        unusable(if readings.is_empty() && velocities.is_empty() {
            "has no odometry: encoders.txt and velocity.txt are both missing or empty; at least \
             2 encoder readings or 2 velocity samples are needed"
                .to_string()
        } else {
            format!(
                "has {} encoder readings and {} velocity samples; at least 2 of either are needed",
                readings.len(),
                velocities.len()
            )
        })
    })?;
    // Each step: the time odometry has reached, and the motion up to it (none for the first
    // encoder reading or a rejected one).
    let (t0, steps, rejections) = match source {
        OdometrySource::Encoders => {
            // Start at the ground truth where the encoders start (or where it starts, if later).
            let first = readings
                .iter()
                .position(|r| r.t >= gt.stamps[0])
                .ok_or_else(|| {
                    unusable("its encoder readings all precede the ground truth".into())
                })?;
            let mut odo = Odometer::new(odometry.clone());
            let steps: Vec<(f64, Option<OdometryDelta>)> = readings[first..]
                .iter()
                .map(|r| (r.t, odo.update(r).ok().flatten()))
                .collect();
            (readings[first].t, steps, odo.rejections())
        }
        OdometrySource::Velocity => {
            let first = velocities
                .iter()
                .position(|v| v.t >= gt.stamps[0])
                .ok_or_else(|| {
                    unusable("its velocity samples all precede the ground truth".into())
                })?;
            let d = velocity_deltas(&velocities[first..], odometry.track_m);
            let rejections = OdometryRejections {
                velocity_intervals_skipped: d.skipped as u64,
                ..OdometryRejections::default()
            };
            let steps = d.deltas.into_iter().map(|d| (d.t, Some(d))).collect();
            (velocities[first].t, steps, rejections)
        }
    };
    let start = interpolate_pose(gt, t0).ok_or_else(|| {
        unusable(format!(
            "ground truth does not cover the start of {}",
            source.file_name()
        ))
    })?;
    localizer.reset(pose2_from_pose3(&start), t0);
    let mut estimate = Trajectory::default();
    estimate.push(t0, pose3_from_pose2(&localizer.estimate().pose));
    let mut updates = 0;
    let mut busy = 0.0;
    progress.set_length(steps.len() as u64);
    let landmarks = dataset.landmarks();
    let mut next_landmark = landmarks.partition_point(|l| l.t < t0);
    let mut correct_until = |t: f64, localizer: &mut dyn Localizer, busy: &mut f64| {
        while next_landmark < landmarks.len() && landmarks[next_landmark].t <= t {
            let t_obs = landmarks[next_landmark].t;
            let end = next_landmark + landmarks[next_landmark..].partition_point(|l| l.t <= t_obs);
            let clock = Instant::now();
            localizer.correct(&Observations {
                t: t_obs,
                landmarks: &landmarks[next_landmark..end],
                ..Default::default()
            });
            *busy += clock.elapsed().as_secs_f64();
            next_landmark = end;
        }
    };
    for (t, delta) in &steps {
        progress.inc(1);
        // Observations made before this step's end, once the motion up to them is known.
        correct_until(t - 1e-9, localizer, &mut busy);
        let Some(delta) = delta else {
            continue;
        };
        let clock = Instant::now();
        localizer.predict(delta);
        busy += clock.elapsed().as_secs_f64();
        updates += 1;
        let e = localizer.estimate();
        if e.t > *estimate.stamps.last().unwrap_or(&f64::MIN) {
            estimate.push(e.t, pose3_from_pose2(&e.pose));
        }
    }
    correct_until(f64::INFINITY, localizer, &mut busy);
    Ok(LocalizerRun {
        name: localizer.name().to_string(),
        estimate,
        updates,
        seconds: busy,
        rejections,
        counts: localizer.counts(),
        map: None,
    })
}

/// Compares a run with the ground truth.
pub fn metrics(
    gt: &Trajectory,
    run: &LocalizerRun,
    opts: &EvalOptions,
) -> Result<Metrics, ReportError> {
    let ape_opts = ApeOptions {
        alignment: opts.alignment,
        max_diff: opts.max_diff,
        offset: opts.offset,
    };
    let ate = ape(gt, &run.estimate, &ape_opts)?;
    let rpe_opts = RpeOptions {
        alignment: opts.alignment,
        delta: opts.rpe_delta_m,
        unit: DeltaUnit::Metres,
        relation: RpeRelation::Translation,
        max_diff: opts.max_diff,
        offset: opts.offset,
        ..RpeOptions::default()
    };
    let rpe_per_m = match rpe(gt, &run.estimate, &rpe_opts) {
        Ok(s) => Some(s.mean / opts.rpe_delta_m),
        Err(EvalError::NoPairs { .. }) => None,
        Err(e) => return Err(e.into()),
    };
    // Final errors at the last estimate pose the ground truth covers.
    let (mut fin_pos, mut fin_head, mut t_end) = (f64::NAN, f64::NAN, f64::NAN);
    for (t, p) in run.estimate.stamps.iter().zip(&run.estimate.poses).rev() {
        if let Some(g) = interpolate_pose(gt, t + opts.offset) {
            let (e, g) = (pose2_from_pose3(p), pose2_from_pose3(&g));
            fin_pos = (e.translation() - g.translation()).norm();
            fin_head = angle_diff(e.heading, g.heading).abs();
            t_end = t + opts.offset;
            break;
        }
    }
    let mut t_start = run.estimate.stamps[0] + opts.offset;
    for t in &run.estimate.stamps {
        if interpolate_pose(gt, t + opts.offset).is_some() {
            t_start = t + opts.offset;
            break;
        }
    }
    let (e0, e1) = (
        run.estimate.stamps[0] + opts.offset,
        run.estimate.stamps[run.estimate.stamps.len() - 1] + opts.offset,
    );
    let coverage = Coverage {
        estimate_start_s: e0,
        estimate_end_s: e1,
        evaluated_start_s: t_start,
        evaluated_end_s: t_end,
        fraction: if e1 > e0 {
            ((t_end - t_start) / (e1 - e0)).clamp(0.0, 1.0)
        } else {
            1.0
        },
        truth_start_s: gt.stamps[0],
        truth_end_s: gt.stamps[gt.stamps.len() - 1],
    };
    let mut span = Trajectory::default();
    for (t, p) in gt.stamps.iter().zip(&gt.poses) {
        if *t >= t_start && *t <= t_end {
            span.push(*t, *p);
        }
    }
    let distance = span.path_length();
    Ok(Metrics {
        localizer: run.name.clone(),
        ate_rmse: ate.rmse,
        rpe_trans_per_m: rpe_per_m,
        drift_percent: if distance > 0.0 {
            100.0 * fin_pos / distance
        } else {
            0.0
        },
        final_position_error: fin_pos,
        final_heading_error: fin_head,
        distance,
        updates: run.updates,
        seconds_per_update: if run.updates > 0 {
            run.seconds / run.updates as f64
        } else {
            0.0
        },
        matched: ate.matched,
        dragged_fraction: run.map.map(|m| m.dragged_fraction),
        counts: run.counts,
        coverage,
    })
}

/// A fixed-width table of metrics, one row per localizer.
pub fn metrics_table(rows: &[Metrics]) -> String {
    let mut s = format!(
        "{:<16} {:>10} {:>12} {:>9} {:>11} {:>11} {:>10} {:>8} {:>12} {:>10}\n",
        "localizer",
        "ATE [m]",
        "RPE [m/m]",
        "drift %",
        "final [m]",
        "final [deg]",
        "dist [m]",
        "updates",
        "us/update",
        "dragged %"
    );
    for m in rows {
        let rpe = m
            .rpe_trans_per_m
            .map_or("-".to_string(), |v| format!("{v:.4}"));
        let dragged = m
            .dragged_fraction
            .map_or("-".to_string(), |v| format!("{:.2}", 100.0 * v));
        s += &format!(
            "{:<16} {:>10.4} {:>12} {:>9.2} {:>11.4} {:>11.2} {:>10.2} {:>8} {:>12.3} {:>10}\n",
            m.localizer,
            m.ate_rmse,
            rpe,
            m.drift_percent,
            m.final_position_error,
            m.final_heading_error.to_degrees(),
            m.distance,
            m.updates,
            m.seconds_per_update * 1e6,
            dragged
        );
    }
    s
}

/// Plots the estimates over the ground truth, seen from above.
pub fn plot_runs(
    file: &Path,
    title: &str,
    gt: &Trajectory,
    runs: &[LocalizerRun],
) -> Result<(), ReportError> {
    let xy = |t: &Trajectory| -> Vec<(f64, f64)> {
        t.poses
            .iter()
            .map(|p| (p.translation.x, p.translation.y))
            .collect()
    };
    let gt_xy = xy(gt);
    let est: Vec<Vec<(f64, f64)>> = runs.iter().map(|r| xy(&r.estimate)).collect();
    let mut series = vec![Series {
        name: "ground truth",
        points: &gt_xy,
        color: plotters::style::BLACK,
        width: 3,
    }];
    for (i, (r, pts)) in runs.iter().zip(&est).enumerate() {
        series.push(Series {
            name: &r.name,
            points: pts,
            color: PALETTE[i % PALETTE.len()],
            width: 2,
        });
    }
    plot_top_view(file, title, &series)?;
    Ok(())
}

/// Every localizer's error against the ground truth over time, position and heading, at each
/// estimate stamp the ground truth covers (shifted by `offset_s`). Unaligned: every estimate
/// starts where the truth does, as [`metrics`]' final errors are measured.
pub fn plot_errors_over_time(
    file: &Path,
    title: &str,
    gt: &Trajectory,
    runs: &[LocalizerRun],
    offset_s: f64,
) -> Result<(), ReportError> {
    type Curve = Vec<(f64, f64)>;
    let errors: Vec<(Curve, Curve)> = runs
        .iter()
        .map(|r| {
            let (mut position, mut heading) = (Vec::new(), Vec::new());
            for (t, p) in r.estimate.stamps.iter().zip(&r.estimate.poses) {
                if let Some(g) = interpolate_pose(gt, t + offset_s) {
                    let (e, g) = (pose2_from_pose3(p), pose2_from_pose3(&g));
                    position.push((*t, (e.translation() - g.translation()).norm()));
                    heading.push((*t, angle_diff(e.heading, g.heading).abs().to_degrees()));
                }
            }
            (position, heading)
        })
        .collect();
    let curves = |pick: fn(&(Curve, Curve)) -> &Curve| {
        runs.iter()
            .zip(&errors)
            .enumerate()
            .map(|(i, (r, e))| Series {
                name: &r.name,
                points: pick(e),
                color: PALETTE[i % PALETTE.len()],
                width: 2,
            })
            .collect::<Vec<_>>()
    };
    let panels = [
        crate::plot::TimePanel {
            y_desc: "position error [m]",
            series: curves(|e| &e.0),
            y_range: None,
        },
        crate::plot::TimePanel {
            y_desc: "heading error [deg]",
            series: curves(|e| &e.1),
            y_range: None,
        },
    ];
    crate::plot::plot_over_time(file, title, &panels, &[])?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Pose2;

    #[test]
    fn interpolation_is_linear_between_stamps_and_none_outside() {
        let mut t = Trajectory::default();
        t.push(1.0, pose3_from_pose2(&Pose2::new(0.0, 0.0, 0.0)));
        t.push(2.0, pose3_from_pose2(&Pose2::new(2.0, 4.0, 1.0)));
        let m = pose2_from_pose3(&interpolate_pose(&t, 1.25).unwrap());
        assert!(
            (m.x - 0.5).abs() < 1e-12
                && (m.y - 1.0).abs() < 1e-12
                && (m.heading - 0.25).abs() < 1e-12
        );
        assert!(interpolate_pose(&t, 0.99).is_none());
        assert!(interpolate_pose(&t, 2.01).is_none());
        assert_eq!(interpolate_pose(&t, 2.0).unwrap(), t.poses[1]);
    }

    #[test]
    fn a_perfect_estimate_scores_zero() {
        let mut gt = Trajectory::default();
        for k in 0..300 {
            let a = k as f64 * 0.01;
            gt.push(
                k as f64 * 0.01,
                pose3_from_pose2(&Pose2::new(3.0 * a.sin(), 3.0 * (1.0 - a.cos()), a)),
            );
        }
        let run = LocalizerRun {
            name: "oracle".into(),
            estimate: gt.clone(),
            updates: 299,
            seconds: 0.0,
            rejections: OdometryRejections::default(),
            counts: Default::default(),
            map: None,
        };
        let m = metrics(&gt, &run, &EvalOptions::default()).unwrap();
        assert!(m.ate_rmse < 1e-12 && m.final_position_error < 1e-12 && m.drift_percent < 1e-9);
        assert_eq!(m.rpe_trans_per_m.map(|v| v < 1e-12), Some(true));
        assert!((m.distance - gt.path_length()).abs() < 1e-12);
        assert_eq!(m.matched, 300);
    }

    #[test]
    fn a_shifted_estimate_reports_the_shift() {
        let mut gt = Trajectory::default();
        let mut est = Trajectory::default();
        for k in 0..200 {
            let x = k as f64 * 0.01;
            gt.push(x, pose3_from_pose2(&Pose2::new(x, 0.0, 0.0)));
            est.push(x, pose3_from_pose2(&Pose2::new(x, 0.1, 0.0)));
        }
        let run = LocalizerRun {
            name: "off".into(),
            estimate: est,
            updates: 1,
            seconds: 0.0,
            rejections: Default::default(),
            counts: Default::default(),
            map: None,
        };
        let m = metrics(&gt, &run, &EvalOptions::default()).unwrap();
        assert!((m.ate_rmse - 0.1).abs() < 1e-12);
        assert!((m.final_position_error - 0.1).abs() < 1e-12);
        assert!((m.drift_percent - 100.0 * 0.1 / 1.99).abs() < 1e-9);
        // A constant offset is no relative error; with SE(2) alignment the ATE vanishes too.
        assert!(m.rpe_trans_per_m.unwrap() < 1e-12);
        let aligned = metrics(
            &gt,
            &run,
            &EvalOptions {
                alignment: Alignment::Se2,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(aligned.ate_rmse < 1e-9);
    }
}
