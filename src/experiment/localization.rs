//! The localization sweeps of issue 14: every localizer on many seeded walks of the obstacle
//! course, each walk run once with dead reckoning driving and every other localizer as a shadow
//! pipeline on the same frames (its own map, no surveyed tag map: mapping mode). Per seed and
//! localizer: ATE, final error, ratio to dead reckoning, dragged map cells, counts, run time;
//! per localizer the median, the worst and the issue's targets checked on every seed.
//!
//! - Sweep A: no braking, clean and dusty floors, 90 s (the wheels barely slip: a filter must
//!   not make a good estimate worse).
//! - Sweep B: the thesis's setting, open-loop braking on dead reckoning, dusty floor, 180 s (the
//!   braked wheels slip: a filter should do much better than the encoders).

use super::ExperimentError;
use crate::config::{Calibration, ControllerKind, LocalizerKind, RunConfig};
use crate::dataset::Trajectory;
use crate::eval::map_quality::map_quality;
use crate::eval::report::{metrics, EvalOptions, LocalizerRun};
use crate::geometry::pose3_from_pose2;
use crate::localize::LocalizerCounts;
use crate::pipeline::Pipeline;
use crate::plot::{plot_layers_side_by_side, CellLayer, MapLayers, Series};
use crate::progress::Progress;
use crate::runs::closed_loop::{fast_trial_settings, run_closed_loop_with_shadows, TrackPoint};
use crate::runs::evaluate::DRAGGED_TOLERANCE_M;
use crate::sim::simulator::{Floor, SimSettings};
use crate::sim::user::UserProfile;
use crate::sim::world::occupancy::{DEFAULT_BAND, DEFAULT_CELL_M};
use crate::sim::world::World;
use nalgebra::Vector2;
use plotters::style::RGBColor;
use serde::{Deserialize, Serialize};
use std::fmt::Write;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// The world every sweep walks.
pub const WORLD: &str = "obstacle-course";

/// Which of the issue's two sweeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Sweep {
    /// No braking, clean and dusty floors, 90 s.
    A,
    /// Open-loop braking on dead reckoning, dusty floor, 180 s.
    B,
}

impl Sweep {
    pub fn name(self) -> &'static str {
        match self {
            Sweep::A => "A",
            Sweep::B => "B",
        }
    }

    fn controller(self) -> ControllerKind {
        match self {
            Sweep::A => ControllerKind::None,
            Sweep::B => ControllerKind::OpenLoop,
        }
    }

    fn floors(self) -> &'static [Floor] {
        match self {
            Sweep::A => &[Floor::Clean, Floor::Dusty],
            Sweep::B => &[Floor::Dusty],
        }
    }

    pub fn default_duration_s(self) -> f64 {
        match self {
            Sweep::A => 90.0,
            Sweep::B => 180.0,
        }
    }
}

fn floor_name(f: Floor) -> &'static str {
    match f {
        Floor::Clean => "clean",
        Floor::Dusty => "dusty",
    }
}

/// What to run (a sharded run's header keeps it: `RunHeader::plan`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plan {
    pub sweeps: Vec<Sweep>,
    /// Walks per case (sweep and floor), seeds `first_seed..first_seed + seeds`.
    pub seeds: u64,
    pub first_seed: u64,
    /// Overrides every sweep's duration.
    pub duration_s: Option<f64>,
    /// The localizers to compare; dead reckoning is always run (it drives, and every ratio is
    /// to it).
    pub localizers: Vec<LocalizerKind>,
    /// Depth rendered and perceived at this decimation instead of the trials' own
    /// ([`crate::runs::closed_loop::TRIAL_DECIMATION`]); 1 is the shipped perception's.
    pub decimation: Option<u32>,
}

impl Plan {
    /// The issue's sweeps: both, 20 seeds from 1, every localizer.
    pub fn issue() -> Self {
        Plan {
            sweeps: vec![Sweep::A, Sweep::B],
            seeds: 20,
            first_seed: 1,
            duration_s: None,
            localizers: LocalizerKind::ALL.to_vec(),
            decimation: None,
        }
    }

    /// Every sweep on each of its floors, with its duration: the cases, in order.
    pub fn cases(&self) -> Vec<(Sweep, Floor, f64)> {
        let mut cases = Vec::new();
        for &sweep in &self.sweeps {
            for &floor in sweep.floors() {
                cases.push((
                    sweep,
                    floor,
                    self.duration_s.unwrap_or(sweep.default_duration_s()),
                ));
            }
        }
        cases
    }

    /// Walks in the whole run: every case, `seeds` each; walk `i` is case `i / seeds`, seed
    /// `first_seed + i % seeds`.
    pub fn trial_count(&self) -> usize {
        self.cases().len() * self.seeds as usize
    }

    /// The run's walks as a job list, one line each: index, case, seed.
    pub fn job_list(&self) -> String {
        let mut s = String::from("# trial\tcase\tseed\n");
        let cases = self.cases();
        for i in 0..self.trial_count() {
            let (sweep, floor, _) = cases[i / self.seeds as usize];
            let seed = self.first_seed + (i as u64 % self.seeds);
            let _ = writeln!(s, "{i}\t{}-{}\t{seed}", sweep.name(), floor_name(floor));
        }
        s
    }

    /// Dead reckoning first, then the others in `LocalizerKind::ALL`'s order, each once.
    pub fn kinds(&self) -> Vec<LocalizerKind> {
        let mut kinds = vec![LocalizerKind::DeadReckoning];
        for k in LocalizerKind::ALL {
            if *k != LocalizerKind::DeadReckoning && self.localizers.contains(k) {
                kinds.push(*k);
            }
        }
        kinds
    }
}

/// One localizer on one walk.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeedResult {
    pub localizer: String,
    /// Absolute trajectory error (RMSE over every frame, no alignment: every localizer starts
    /// at the true pose), m.
    pub ate_m: f64,
    /// Position error at the last frame, m.
    pub final_error_m: f64,
    /// `ate_m` over dead reckoning's on the same walk.
    pub ratio_to_dr: f64,
    /// Share of the map's occupied cells farther than [`DRAGGED_TOLERANCE_M`] from a true obstacle.
    pub dragged_fraction: f64,
    pub occupied_cells: usize,
    pub counts: LocalizerCounts,
    /// Wall-clock seconds this localizer spent (predict and correct) over the walk.
    pub localizer_s: f64,
}

/// One walk: every localizer's result on it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WalkResult {
    pub seed: u64,
    pub duration_s: f64,
    pub distance_m: f64,
    pub frames: u64,
    pub braking_frames: u64,
    /// Wall-clock seconds of the whole walk (simulation, rendering, every pipeline).
    pub wall_s: f64,
    /// Dead reckoning first, then the plan's order.
    pub localizers: Vec<SeedResult>,
}

impl WalkResult {
    pub fn result(&self, localizer: &str) -> Option<&SeedResult> {
        self.localizers.iter().find(|r| r.localizer == localizer)
    }
}

/// A target of the issue, checked on one localizer's results.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Check {
    pub target: String,
    pub passed: bool,
    /// The seeds that miss it (empty for a median target).
    pub failing_seeds: Vec<u64>,
}

/// One localizer over every seed of a case.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LocalizerSummary {
    pub localizer: String,
    pub seeds: usize,
    pub ate_median_m: f64,
    pub ate_worst_m: f64,
    pub ratio_median: f64,
    pub ratio_worst: f64,
    pub final_error_median_m: f64,
    pub final_error_worst_m: f64,
    pub dragged_median: f64,
    pub dragged_worst: f64,
    pub recoveries: u64,
    pub localizer_s_median: f64,
    /// The issue's targets for this localizer (none for dead reckoning and FastSLAM 1.0).
    pub checks: Vec<Check>,
}

/// One sweep on one floor.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Case {
    pub name: String,
    pub sweep: Sweep,
    pub floor: String,
    pub controller: String,
    pub duration_s: f64,
    pub walks: Vec<WalkResult>,
    pub summaries: Vec<LocalizerSummary>,
    /// The seed drawn side by side (the worst ratio to dead reckoning of any localizer).
    pub worst_seed: u64,
    pub picture: String,
}

/// Everything the sweeps measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    pub world: String,
    pub user: String,
    pub seeds: u64,
    pub first_seed: u64,
    pub cases: Vec<Case>,
}

/// The median (the mean of the two middle values for an even count) of finite values; NaN when
/// there are none.
pub fn median(values: &[f64]) -> f64 {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| !x.is_nan()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The largest value (NaN when there is none).
pub fn worst(values: &[f64]) -> f64 {
    values
        .iter()
        .copied()
        .filter(|x| !x.is_nan())
        .fold(f64::NAN, f64::max)
}

/// What a walk leaves for its picture, in mm: per localizer the map's cells (near a true
/// obstacle or dragged) and the estimated path; the true path.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Panels {
    truth_mm: Vec<[i32; 2]>,
    maps: Vec<Panel>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Panel {
    name: String,
    kept_mm: Vec<[i32; 2]>,
    dragged_mm: Vec<[i32; 2]>,
    estimate_mm: Vec<[i32; 2]>,
}

fn mm(x: f64, y: f64) -> [i32; 2] {
    [(x * 1000.0).round() as i32, (y * 1000.0).round() as i32]
}

fn metres(points: &[[i32; 2]]) -> Vec<(f64, f64)> {
    points
        .iter()
        .map(|p| (f64::from(p[0]) / 1000.0, f64::from(p[1]) / 1000.0))
        .collect()
}

/// One walk's line in the run's trials file ([`super::shard`]): its case (index into
/// [`Plan::cases`]), its results and its picture's panels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LocalizationTrial {
    pub index: usize,
    pub case: usize,
    pub walk: WalkResult,
    pub panels: Panels,
}

impl super::shard::TrialLine for LocalizationTrial {
    fn index(&self) -> usize {
        self.index
    }
}

/// The world's true occupancy: its occupied cells and the distance to the nearest.
struct Truth {
    cells: Vec<(f64, f64)>,
    field: crate::sim::world::DistanceField,
}

impl Truth {
    fn new() -> Result<Self, ExperimentError> {
        let world = World::builtin(WORLD).map_err(|e| ExperimentError::Other(e.to_string()))?;
        let occ = world
            .occupancy(DEFAULT_CELL_M, DEFAULT_BAND)
            .map_err(|e| ExperimentError::Other(e.to_string()))?;
        Ok(Truth {
            cells: occ.occupied_centres(),
            field: occ.distance_field(),
        })
    }

    fn distance(&self, p: Vector2<f64>) -> Option<f64> {
        self.field.distance_to_nearest_occupied(p.x, p.y)
    }
}

/// Checks the plan: something to run, a sensible duration.
fn check(plan: &Plan) -> Result<(), ExperimentError> {
    if plan.seeds == 0 {
        return Err(ExperimentError::Other("--seeds 0: nothing to run".into()));
    }
    if let Some(d) = plan.duration_s {
        if !(d.is_finite() && d > 0.0) {
            return Err(ExperimentError::Other(format!(
                "--duration {d}: expected a positive number of seconds"
            )));
        }
    }
    Ok(())
}

/// Runs the walks of `shard` on `threads` threads (0 = one per core) and returns their lines in
/// index order. `progress` follows the simulated seconds of the shard's walks together.
pub fn run(
    base: &RunConfig,
    calibration: &Calibration,
    plan: &Plan,
    shard: super::shard::Shard,
    threads: usize,
    progress: &dyn Progress,
) -> Result<Vec<LocalizationTrial>, ExperimentError> {
    check(plan)?;
    let kinds = plan.kinds();
    let truth = Truth::new()?;
    // Mapping mode: no surveyed tag map, whatever the configuration names.
    let mut calibration = calibration.clone();
    calibration.tags = None;
    let cases = plan.cases();
    let per_case = plan.seeds as usize;
    let jobs: Vec<usize> = (0..plan.trial_count())
        .filter(|&i| shard.takes(i))
        .collect();
    let total: f64 = jobs.iter().map(|&i| cases[i / per_case].2).sum();
    progress.set_length((total * 10.0).ceil() as u64);
    let results = super::in_parallel(jobs.len(), threads, |j| {
        let index = jobs[j];
        let case = index / per_case;
        let (sweep, floor, duration) = cases[case];
        let share = Share {
            total: progress,
            last: AtomicU64::new(0),
        };
        walk(
            base,
            &calibration,
            &kinds,
            (sweep, floor, duration, plan.decimation),
            plan.first_seed + (index % per_case) as u64,
            &truth,
            &share,
        )
        .map(|(walk, panels)| LocalizationTrial {
            index,
            case,
            walk,
            panels,
        })
    });
    results.into_iter().collect()
}

/// Writes `localization.md` (after `command`, how the markdown names the run),
/// `localization.json`, what the walks cost (`localization.timing.md`, `.timing.json`) and a
/// picture per case (`localization-<case>.png`, the worst seed's maps side by side) into `out`,
/// from a whole run's lines (index order).
pub fn report(
    plan: &Plan,
    command: &str,
    trials: &[LocalizationTrial],
    out: &Path,
) -> Result<Report, ExperimentError> {
    check(plan)?;
    if trials.len() != plan.trial_count() {
        return Err(ExperimentError::Other(format!(
            "{} walks where the run has {}",
            trials.len(),
            plan.trial_count()
        )));
    }
    let kinds = plan.kinds();
    let truth = Truth::new()?;
    let per_case = plan.seeds as usize;
    let mut report = Report {
        world: WORLD.into(),
        user: UserProfile::impaired().name,
        seeds: plan.seeds,
        first_seed: plan.first_seed,
        cases: Vec::new(),
    };
    for (c, (sweep, floor, duration)) in plan.cases().into_iter().enumerate() {
        let name = format!("{}-{}", sweep.name(), floor_name(floor));
        let lines = &trials[c * per_case..(c + 1) * per_case];
        let results: Vec<WalkResult> = lines.iter().map(|t| t.walk.clone()).collect();
        let summaries = kinds
            .iter()
            .map(|k| summarise(sweep, *k, &results))
            .collect();
        let w = worst_walk(&results);
        let picture = format!("localization-{name}.png");
        draw(
            &out.join(&picture),
            &format!("sweep {name}, seed {}", results[w].seed),
            &truth,
            &lines[w].panels,
            &results[w],
        )?;
        report.cases.push(Case {
            name,
            sweep,
            floor: floor_name(floor).into(),
            controller: sweep.controller().name().into(),
            duration_s: duration,
            worst_seed: results[w].seed,
            walks: results,
            summaries,
            picture,
        });
    }
    let md = format!("{command}\n\n{}", markdown(&report));
    let write = |file: &str, text: &str| {
        std::fs::write(out.join(file), text).map_err(|e| {
            ExperimentError::Other(format!("{}: cannot write: {e}", out.join(file).display()))
        })
    };
    write("localization.md", &md)?;
    write("localization.timing.md", &timing_markdown(&report))?;
    // The results apart from what they cost on this machine (the same bits on every run).
    let json_err = |e: serde_json::Error| ExperimentError::Other(e.to_string());
    let value = serde_json::to_value(&report).map_err(json_err)?;
    let (results, timing) = crate::runs::wall_clock::split(value);
    write(
        "localization.json",
        &(serde_json::to_string_pretty(&results).map_err(json_err)? + "\n"),
    )?;
    write(
        "localization.timing.json",
        &(serde_json::to_string_pretty(&timing).map_err(json_err)? + "\n"),
    )?;
    Ok(report)
}

/// A walk's progress (its simulated time) added to the sweeps' shared progress.
struct Share<'a> {
    total: &'a dyn Progress,
    last: AtomicU64,
}

impl Progress for Share<'_> {
    fn set_length(&self, _total: u64) {}
    fn set_position(&self, done: u64) {
        let before = self.last.swap(done, Ordering::Relaxed);
        self.total.inc(done.saturating_sub(before));
    }
    fn inc(&self, n: u64) {
        self.last.fetch_add(n, Ordering::Relaxed);
        self.total.inc(n);
    }
}

/// One seeded walk with dead reckoning driving and the other kinds as shadows.
fn walk(
    base: &RunConfig,
    calibration: &Calibration,
    kinds: &[LocalizerKind],
    (sweep, floor, duration, decimation): (Sweep, Floor, f64, Option<u32>),
    seed: u64,
    truth: &Truth,
    progress: &dyn Progress,
) -> Result<(WalkResult, Panels), ExperimentError> {
    let mut settings = SimSettings::new(WORLD, floor, UserProfile::impaired(), seed, duration);
    let mut config = base.clone();
    config.control.controller = sweep.controller();
    config.localizer.kind = LocalizerKind::DeadReckoning;
    // The filters' own random streams differ from walk to walk too.
    config.seed = seed;
    fast_trial_settings(&mut settings, &mut config);
    if let Some(d) = decimation {
        settings.depth_decimation = d;
        config.perception.decimation = d;
    }
    // The shadows on tags need the colour frames even though dead reckoning drives.
    settings.render_rgb = kinds.iter().any(|k| k.uses_landmarks());
    let shadows: Vec<LocalizerKind> = kinds[1..].to_vec();
    let clock = Instant::now();
    let run =
        run_closed_loop_with_shadows(settings, &config, calibration, None, &shadows, progress)?;
    let wall_s = clock.elapsed().as_secs_f64();
    let mut all: Vec<(&Pipeline, &[TrackPoint])> = vec![(&run.pipeline, &run.track)];
    for s in &run.shadows {
        all.push((&s.pipeline, &s.track));
    }
    let gt = trajectory(&run.track, |p| p.truth);
    let mut results: Vec<SeedResult> = Vec::new();
    let mut maps = Vec::new();
    for ((pipeline, track), kind) in all.into_iter().zip(kinds) {
        let distance = |p: Vector2<f64>| truth.distance(p);
        let quality = map_quality(pipeline.grid(), distance, DRAGGED_TOLERANCE_M);
        let localizer_run = LocalizerRun {
            name: kind.name().into(),
            estimate: trajectory(track, |p| p.estimate),
            updates: pipeline.steps(),
            seconds: pipeline.localizer_seconds(),
            rejections: pipeline.odometer().rejections(),
            counts: pipeline.localizer().counts(),
            map: Some(quality),
        };
        let m = metrics(&gt, &localizer_run, &EvalOptions::default())
            .map_err(|e| ExperimentError::Other(format!("seed {seed}, {}: {e}", kind.name())))?;
        let dr_ate = results.first().map_or(m.ate_rmse, |r| r.ate_m);
        results.push(SeedResult {
            localizer: kind.name().into(),
            ate_m: m.ate_rmse,
            final_error_m: m.final_position_error,
            ratio_to_dr: m.ate_rmse / dr_ate,
            dragged_fraction: quality.dragged_fraction,
            occupied_cells: quality.occupied_cells,
            counts: localizer_run.counts,
            localizer_s: localizer_run.seconds,
        });
        maps.push(panel(kind.name(), pipeline, track, truth));
    }
    Ok((
        WalkResult {
            seed,
            duration_s: run.summary.duration_s,
            distance_m: run.summary.distance_m,
            frames: run.summary.steps,
            braking_frames: run.summary.braking_steps,
            wall_s,
            localizers: results,
        },
        Panels {
            truth_mm: run.track.iter().map(|p| mm(p.truth.x, p.truth.y)).collect(),
            maps,
        },
    ))
}

/// A track's poses as a trajectory (strictly increasing stamps, as the metrics need).
fn trajectory(
    track: &[TrackPoint],
    pose: impl Fn(&TrackPoint) -> crate::geometry::Pose2,
) -> Trajectory {
    let mut t = Trajectory::default();
    for p in track {
        if p.t > *t.stamps.last().unwrap_or(&f64::MIN) {
            t.push(p.t, pose3_from_pose2(&pose(p)));
        }
    }
    t
}

fn panel(name: &str, pipeline: &Pipeline, track: &[TrackPoint], truth: &Truth) -> Panel {
    let g = pipeline.grid();
    let (mut kept, mut dragged) = (Vec::new(), Vec::new());
    for iy in 0..g.side() {
        for ix in 0..g.side() {
            if !g.is_occupied(ix, iy) {
                continue;
            }
            let c = g.cell_centre(ix, iy);
            if truth.distance(c).is_none_or(|d| d > DRAGGED_TOLERANCE_M) {
                dragged.push(mm(c.x, c.y));
            } else {
                kept.push(mm(c.x, c.y));
            }
        }
    }
    Panel {
        name: name.to_string(),
        kept_mm: kept,
        dragged_mm: dragged,
        estimate_mm: track
            .iter()
            .map(|p| mm(p.estimate.x, p.estimate.y))
            .collect(),
    }
}

/// The issue's targets (Done means, issue 14) for one localizer in one sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Target {
    /// A: ATE at most max(1.5 x dead reckoning's, 0.05 m) on every seed.
    NoWorseThanDr,
    /// B: ATE at most a third of dead reckoning's on every seed.
    ThirdOfDr,
    /// B: ATE at most a fifth of dead reckoning's at the median.
    FifthOfDrMedian,
    /// B: dragged share at most a third of dead reckoning's on every seed.
    DraggedThirdOfDr,
    /// B: ATE below dead reckoning's on every seed.
    BeatsDr,
}

impl Target {
    fn for_kind(sweep: Sweep, kind: LocalizerKind) -> &'static [Target] {
        match (sweep, kind) {
            // Dead reckoning is the reference; the issue sets FastSLAM 1.0 no target.
            (_, LocalizerKind::DeadReckoning | LocalizerKind::FastSlam1) => &[],
            (Sweep::A, _) => &[Target::NoWorseThanDr],
            (Sweep::B, LocalizerKind::FastSlam2) => &[
                Target::ThirdOfDr,
                Target::FifthOfDrMedian,
                Target::DraggedThirdOfDr,
            ],
            // The PF, scan matching and whatever comes next.
            (Sweep::B, _) => &[Target::BeatsDr],
        }
    }

    fn text(self) -> &'static str {
        match self {
            Target::NoWorseThanDr => "ATE <= max(1.5 DR, 0.05 m) every seed",
            Target::ThirdOfDr => "ATE <= DR/3 every seed",
            Target::FifthOfDrMedian => "median ATE <= DR/5",
            Target::DraggedThirdOfDr => "dragged <= DR's/3 every seed",
            Target::BeatsDr => "ATE < DR every seed",
        }
    }

    fn check(self, walks: &[WalkResult], name: &str) -> Check {
        let pairs: Vec<(u64, &SeedResult, &SeedResult)> = walks
            .iter()
            .filter_map(|w| Some((w.seed, w.result(name)?, w.result("dead-reckoning")?)))
            .collect();
        let per_seed = |ok: &dyn Fn(&SeedResult, &SeedResult) -> bool| {
            let failing: Vec<u64> = pairs
                .iter()
                .filter(|(_, r, dr)| !ok(r, dr))
                .map(|(s, _, _)| *s)
                .collect();
            Check {
                target: self.text().into(),
                passed: failing.is_empty(),
                failing_seeds: failing,
            }
        };
        match self {
            Target::NoWorseThanDr => per_seed(&|r, dr| r.ate_m <= (1.5 * dr.ate_m).max(0.05)),
            Target::ThirdOfDr => per_seed(&|r, dr| r.ate_m <= dr.ate_m / 3.0),
            Target::DraggedThirdOfDr => {
                per_seed(&|r, dr| r.dragged_fraction <= dr.dragged_fraction / 3.0)
            }
            Target::BeatsDr => per_seed(&|r, dr| r.ate_m < dr.ate_m),
            Target::FifthOfDrMedian => {
                let ratios: Vec<f64> = pairs.iter().map(|(_, r, _)| r.ratio_to_dr).collect();
                Check {
                    target: self.text().into(),
                    passed: median(&ratios) <= 0.2,
                    failing_seeds: Vec::new(),
                }
            }
        }
    }
}

fn summarise(sweep: Sweep, kind: LocalizerKind, walks: &[WalkResult]) -> LocalizerSummary {
    let name = kind.name();
    let rs: Vec<&SeedResult> = walks.iter().filter_map(|w| w.result(name)).collect();
    let of = |f: fn(&SeedResult) -> f64| rs.iter().map(|r| f(r)).collect::<Vec<f64>>();
    let (ate, ratio, fin, dragged, secs) = (
        of(|r| r.ate_m),
        of(|r| r.ratio_to_dr),
        of(|r| r.final_error_m),
        of(|r| r.dragged_fraction),
        of(|r| r.localizer_s),
    );
    LocalizerSummary {
        localizer: name.into(),
        seeds: rs.len(),
        ate_median_m: median(&ate),
        ate_worst_m: worst(&ate),
        ratio_median: median(&ratio),
        ratio_worst: worst(&ratio),
        final_error_median_m: median(&fin),
        final_error_worst_m: worst(&fin),
        dragged_median: median(&dragged),
        dragged_worst: worst(&dragged),
        recoveries: rs.iter().map(|r| r.counts.recoveries).sum(),
        localizer_s_median: median(&secs),
        checks: Target::for_kind(sweep, kind)
            .iter()
            .map(|t| t.check(walks, name))
            .collect(),
    }
}

/// The walk with the largest ratio to dead reckoning of any localizer (dead reckoning's largest
/// ATE when it runs alone).
fn worst_walk(walks: &[WalkResult]) -> usize {
    let score = |w: &WalkResult| {
        if w.localizers.len() > 1 {
            worst(
                &w.localizers[1..]
                    .iter()
                    .map(|r| r.ratio_to_dr)
                    .collect::<Vec<_>>(),
            )
        } else {
            w.localizers[0].ate_m
        }
    };
    let mut best = 0;
    for (i, w) in walks.iter().enumerate() {
        if score(w).total_cmp(&score(&walks[best])).is_gt() {
            best = i;
        }
    }
    best
}

/// Every localizer's map of one walk side by side: true obstacles grey, the map's cells near
/// them black, dragged ones red, the estimated path orange, the true path blue.
fn draw(
    file: &Path,
    title: &str,
    truth: &Truth,
    panels: &Panels,
    walk: &WalkResult,
) -> Result<(), ExperimentError> {
    let truth_path = metres(&panels.truth_mm);
    let maps: Vec<[Vec<(f64, f64)>; 3]> = panels
        .maps
        .iter()
        .map(|p| {
            [
                metres(&p.kept_mm),
                metres(&p.dragged_mm),
                metres(&p.estimate_mm),
            ]
        })
        .collect();
    let titles: Vec<String> = panels
        .maps
        .iter()
        .zip(&walk.localizers)
        .map(|(p, r)| {
            format!(
                "{title}: {}, ATE {:.2} m, dragged {:.1} %",
                p.name,
                r.ate_m,
                100.0 * r.dragged_fraction
            )
        })
        .collect();
    let cells: Vec<[CellLayer; 3]> = maps
        .iter()
        .map(|[kept, dragged, _]| {
            [
                CellLayer {
                    cells: &truth.cells,
                    color: RGBColor(205, 205, 205),
                },
                CellLayer {
                    cells: kept,
                    color: RGBColor(0, 0, 0),
                },
                CellLayer {
                    cells: dragged,
                    color: RGBColor(230, 30, 30),
                },
            ]
        })
        .collect();
    let series: Vec<[Series; 2]> = maps
        .iter()
        .map(|[_, _, estimate]| {
            [
                Series {
                    name: "estimate",
                    points: estimate,
                    color: RGBColor(255, 140, 0),
                    width: 2,
                },
                Series {
                    name: "truth",
                    points: &truth_path,
                    color: RGBColor(31, 119, 180),
                    width: 1,
                },
            ]
        })
        .collect();
    let layers: Vec<MapLayers> = (0..panels.maps.len())
        .map(|i| MapLayers {
            title: &titles[i],
            cell_m: DEFAULT_CELL_M,
            cells: &cells[i],
            outlines: &[],
            series: &series[i],
            dots: &[],
            markers: &[],
            background: None,
        })
        .collect();
    Ok(plot_layers_side_by_side(file, &layers, (900, 700))?)
}

/// The tables: per case, per localizer the median and worst with the targets, then every seed.
pub fn markdown(report: &Report) -> String {
    let mut md = String::new();
    for case in &report.cases {
        let seeds: Vec<u64> = case.walks.iter().map(|w| w.seed).collect();
        let _ = writeln!(
            md,
            "## Sweep {}, {} floor\n\n{} (dead reckoning drives), {} s, {} user on {}, seeds {}-{}, every localizer mapping (no surveyed tags). What it cost: localization.timing.md.\n",
            case.sweep.name(),
            case.floor,
            if case.controller == "none" {
                "no braking".to_string()
            } else {
                format!("{} braking", case.controller)
            },
            case.duration_s,
            report.user,
            report.world,
            seeds.first().unwrap_or(&0),
            seeds.last().unwrap_or(&0),
        );
        let _ = writeln!(
            md,
            "| localizer | ATE median [m] | ATE worst [m] | x DR median | x DR worst | final error median [m] | final error worst [m] | dragged median [%] | dragged worst [%] | recoveries | targets |\n|---|---|---|---|---|---|---|---|---|---|---|"
        );
        for s in &case.summaries {
            let targets = if s.checks.is_empty() {
                "-".to_string()
            } else {
                s.checks
                    .iter()
                    .map(|c| {
                        if c.passed {
                            format!("PASS {}", c.target)
                        } else if c.failing_seeds.is_empty() {
                            format!("FAIL {}", c.target)
                        } else {
                            format!(
                                "FAIL {} (seeds {})",
                                c.target,
                                c.failing_seeds
                                    .iter()
                                    .map(|s| s.to_string())
                                    .collect::<Vec<_>>()
                                    .join(", ")
                            )
                        }
                    })
                    .collect::<Vec<_>>()
                    .join("; ")
            };
            let _ = writeln!(
                md,
                "| {} | {:.3} | {:.3} | {:.2} | {:.2} | {:.3} | {:.3} | {:.1} | {:.1} | {} | {} |",
                s.localizer,
                s.ate_median_m,
                s.ate_worst_m,
                s.ratio_median,
                s.ratio_worst,
                s.final_error_median_m,
                s.final_error_worst_m,
                100.0 * s.dragged_median,
                100.0 * s.dragged_worst,
                s.recoveries,
                targets
            );
        }
        let names: Vec<&str> = case
            .summaries
            .iter()
            .map(|s| s.localizer.as_str())
            .collect();
        let _ = writeln!(
            md,
            "\nEvery seed: ATE [m] (x DR), dragged [%]; recoveries where any.\n\n| seed | distance [m] | braking frames | {} |\n|---|---|---|{}",
            names.join(" | "),
            "---|".repeat(names.len())
        );
        for w in &case.walks {
            let cells: Vec<String> = names
                .iter()
                .map(|n| match w.result(n) {
                    Some(r) => format!(
                        "{:.3} (x{:.2}), {:.1}{}",
                        r.ate_m,
                        r.ratio_to_dr,
                        100.0 * r.dragged_fraction,
                        if r.counts.recoveries > 0 {
                            format!(", {} rec.", r.counts.recoveries)
                        } else {
                            String::new()
                        }
                    ),
                    None => "-".into(),
                })
                .collect();
            let _ = writeln!(
                md,
                "| {} | {:.1} | {} | {} |",
                w.seed,
                w.distance_m,
                w.braking_frames,
                cells.join(" | ")
            );
        }
        let _ = writeln!(
            md,
            "\nMaps of seed {} (the worst ratio to dead reckoning) side by side: `{}`.\n",
            case.worst_seed, case.picture
        );
    }
    md
}

/// What the sweeps cost on this machine (wall clock, never the same twice): per case the walks'
/// wall time, per localizer its own time.
pub fn timing_markdown(report: &Report) -> String {
    let mut md = String::from("# What the localization sweeps cost (wall clock, this machine)\n");
    for case in &report.cases {
        let wall: Vec<f64> = case.walks.iter().map(|w| w.wall_s).collect();
        let _ = writeln!(
            md,
            "\n## Sweep {}, {} floor\n\nWall time per walk: median {:.0} s, longest {:.0} s.\n\n| localizer | its own time per walk, median [s] |\n|---|---|",
            case.sweep.name(),
            case.floor,
            median(&wall),
            worst(&wall),
        );
        for s in &case.summaries {
            let _ = writeln!(md, "| {} | {:.2} |", s.localizer, s.localizer_s_median);
        }
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_and_worst_of_odd_even_and_empty() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), 2.5);
        assert!(median(&[]).is_nan());
        assert_eq!(worst(&[0.5, 2.0, 1.0]), 2.0);
        assert!(worst(&[]).is_nan());
        // A NaN (a ratio to a zero dead-reckoning ATE of zero) does not hide the others.
        assert_eq!(median(&[f64::NAN, 1.0, 3.0]), 2.0);
        assert_eq!(worst(&[f64::NAN, 1.0]), 1.0);
    }

    #[test]
    fn dead_reckoning_comes_first_and_once() {
        let plan = Plan {
            localizers: vec![LocalizerKind::FastSlam2, LocalizerKind::DeadReckoning],
            ..Plan::issue()
        };
        assert_eq!(
            plan.kinds(),
            vec![LocalizerKind::DeadReckoning, LocalizerKind::FastSlam2]
        );
        assert_eq!(Plan::issue().kinds().len(), LocalizerKind::ALL.len());
    }

    fn result(name: &str, ate: f64, dr_ate: f64, dragged: f64) -> SeedResult {
        SeedResult {
            localizer: name.into(),
            ate_m: ate,
            final_error_m: ate,
            ratio_to_dr: ate / dr_ate,
            dragged_fraction: dragged,
            occupied_cells: 100,
            counts: LocalizerCounts::default(),
            localizer_s: 0.0,
        }
    }

    fn walk_of(seed: u64, dr: f64, other: f64) -> WalkResult {
        WalkResult {
            seed,
            duration_s: 90.0,
            distance_m: 50.0,
            frames: 2700,
            braking_frames: 0,
            wall_s: 1.0,
            localizers: vec![
                result("dead-reckoning", dr, dr, 0.3),
                result("fastslam2", other, dr, 0.05),
            ],
        }
    }

    #[test]
    fn the_targets_name_the_seeds_that_miss_them() {
        // Seed 1: 0.04 m against 0.01 m passes A by the 5 cm floor; seed 2: 0.2 against 0.1 fails.
        let walks = [
            walk_of(1, 0.01, 0.04),
            walk_of(2, 0.1, 0.2),
            walk_of(3, 1.0, 1.4),
        ];
        let c = Target::NoWorseThanDr.check(&walks, "fastslam2");
        assert!(!c.passed);
        assert_eq!(c.failing_seeds, vec![2]);
        // B: a third of DR on every seed fails everywhere; the dragged third passes (0.05 <= 0.1).
        assert_eq!(
            Target::ThirdOfDr.check(&walks, "fastslam2").failing_seeds,
            vec![1, 2, 3]
        );
        assert!(Target::DraggedThirdOfDr.check(&walks, "fastslam2").passed);
        // Median ratio 2 > 1/5.
        assert!(!Target::FifthOfDrMedian.check(&walks, "fastslam2").passed);
        let good = [
            walk_of(1, 1.0, 0.1),
            walk_of(2, 1.0, 0.15),
            walk_of(3, 1.0, 0.3),
        ];
        assert!(Target::FifthOfDrMedian.check(&good, "fastslam2").passed);
        assert!(Target::BeatsDr.check(&good, "fastslam2").passed);
        assert!(Target::for_kind(Sweep::B, LocalizerKind::DeadReckoning).is_empty());
        assert_eq!(
            Target::for_kind(Sweep::B, LocalizerKind::HistogramPf),
            &[Target::BeatsDr]
        );
    }
}
