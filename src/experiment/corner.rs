//! The corner tests (thesis ch. 6.3, Figs. 6.5-6.8): the experimenter pushes for the corner at
//! about 1 m/s and the controller must turn the walker; closed loop sweeping D, D_phi and d_max,
//! open loop sweeping d_max, six trials per value.

use super::{run_trials, Trial, TrialResult};
use crate::config::{Calibration, ControllerKind, RunConfig};
use crate::plot::{plot_map, PlotError, Series, PALETTE};
use crate::sim::simulator::Floor;
use crate::sim::user::UserProfile;
use crate::sim::world::World;
use std::fmt::Write;
use std::path::Path;

/// The front wall's face in the corner world (x), for the closest-approach measure.
const FRONT_WALL_X: f64 = 5.0;

/// One swept parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Parameter {
    LinearDamping,
    AngularDamping,
    DMax,
}

impl Parameter {
    pub fn label(self) -> &'static str {
        match self {
            Parameter::LinearDamping => "D [N s/m]",
            Parameter::AngularDamping => "D_phi [N m s/rad]",
            Parameter::DMax => "d_max [m]",
        }
    }

    fn apply(self, config: &mut RunConfig, value: f64) {
        let c = &mut config.control;
        match self {
            Parameter::LinearDamping => c.model_linear_damping_n_s_per_m = value,
            Parameter::AngularDamping => c.model_angular_damping_n_m_s_per_rad = value,
            Parameter::DMax => c.d_max_m = value,
        }
    }
}

/// A sweep: one controller, one parameter, its values.
#[derive(Debug, Clone)]
pub struct Sweep {
    pub name: &'static str,
    pub controller: ControllerKind,
    pub parameter: Parameter,
    pub values: Vec<f64>,
}

/// The thesis's sweeps (ch. 6.3), plus the unbraked baseline as a sweep of one value.
pub fn thesis_sweeps() -> Vec<Sweep> {
    vec![
        Sweep {
            name: "manual",
            controller: ControllerKind::None,
            parameter: Parameter::DMax,
            values: vec![1.25],
        },
        Sweep {
            name: "closed-loop-D",
            controller: ControllerKind::ClosedLoop,
            parameter: Parameter::LinearDamping,
            values: vec![9.0, 12.0, 16.0, 20.0, 25.0, 30.0],
        },
        Sweep {
            name: "closed-loop-D_phi",
            controller: ControllerKind::ClosedLoop,
            parameter: Parameter::AngularDamping,
            values: vec![4.25, 6.0, 7.5, 9.75, 11.0, 12.5],
        },
        Sweep {
            name: "closed-loop-d_max",
            controller: ControllerKind::ClosedLoop,
            parameter: Parameter::DMax,
            values: vec![0.75, 1.25, 1.75, 2.25],
        },
        Sweep {
            name: "open-loop-d_max",
            controller: ControllerKind::OpenLoop,
            parameter: Parameter::DMax,
            values: vec![0.75, 1.25, 1.75, 2.25],
        },
    ]
}

/// One value's trials, summarised.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ValueRow {
    pub sweep: String,
    pub value: f64,
    pub trials: usize,
    /// Collision events (`sim::contact::EventRules`), with scrapes and raw contacts beside them.
    pub collisions: usize,
    pub scrapes: usize,
    pub contacts: usize,
    pub completed: usize,
    /// Mean over trials of the front wall's distance from the rear axle where the walker's heading
    /// first passes 10 degrees: how early the turn starts (Figs. 6.5-6.8).
    pub turn_start_from_wall_m: f64,
    pub mean_duration_s: f64,
    pub seeds: Vec<u64>,
}

/// How many trials per value, from which seed (a run's header keeps it: `RunHeader::plan`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CornerPlan {
    pub trials_per_value: u64,
    pub first_seed: u64,
}

impl CornerPlan {
    /// Every (sweep, value, seed) of the run, in index order: sweeps, values within, seeds within.
    fn cases(&self) -> Vec<(Sweep, f64, u64)> {
        let mut cases = Vec::new();
        for sweep in thesis_sweeps() {
            for &value in &sweep.values {
                for i in 0..self.trials_per_value {
                    cases.push((sweep.clone(), value, self.first_seed + i));
                }
            }
        }
        cases
    }

    /// Trials in the whole run.
    pub fn trial_count(&self) -> usize {
        self.cases().len()
    }

    /// The run's trials as a job list, one line each: index, sweep, value, seed.
    pub fn job_list(&self) -> String {
        let mut s = String::from("# trial\tsweep\tvalue\tseed\n");
        for (i, (sweep, value, seed)) in self.cases().iter().enumerate() {
            let _ = writeln!(s, "{i}\t{}\t{value}\t{seed}", sweep.name);
        }
        s
    }
}

/// One corner trial's line in the run's trials file ([`super::shard`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CornerTrial {
    pub index: usize,
    pub sweep: String,
    pub value: f64,
    pub seed: u64,
    pub events: usize,
    pub scrapes: usize,
    pub contacts: usize,
    pub route_completed: bool,
    pub duration_s: f64,
    /// The true rear-axle path: time (s), x and y (m) at every frame.
    pub path: Vec<(f64, f64, f64)>,
}

impl super::shard::TrialLine for CornerTrial {
    fn index(&self) -> usize {
        self.index
    }
}

/// Runs the trials of `shard` and returns their lines in index order.
pub fn run(
    base: &RunConfig,
    calibration: &Calibration,
    plan: &CornerPlan,
    shard: super::shard::Shard,
    threads: usize,
    progress: &dyn crate::progress::Progress,
) -> Result<Vec<CornerTrial>, super::ExperimentError> {
    let cases: Vec<(usize, (Sweep, f64, u64))> = plan
        .cases()
        .into_iter()
        .enumerate()
        .filter(|(i, _)| shard.takes(*i))
        .collect();
    let all: Vec<Trial> = cases
        .iter()
        .map(|(_, (sweep, value, seed))| {
            let mut config = base.clone();
            config.control.controller = sweep.controller;
            // The corner tests held D_phi 9.75 and D 16 (thesis ch. 6.3).
            config.control.model_angular_damping_n_m_s_per_rad = 9.75;
            config.control.model_linear_damping_n_s_per_m = 16.0;
            sweep.parameter.apply(&mut config, *value);
            Trial {
                world: "corner-push".into(),
                user: UserProfile::tester(),
                floor: Floor::Clean,
                seed: *seed,
                duration_s: 15.0,
                config,
            }
        })
        .collect();
    let results = run_trials(&all, calibration, threads, progress);
    let results: Vec<TrialResult> = results.into_iter().collect::<Result<_, _>>()?;
    Ok(results
        .into_iter()
        .zip(cases)
        .map(|(r, (index, (sweep, value, seed)))| CornerTrial {
            index,
            sweep: sweep.name.to_string(),
            value,
            seed,
            events: r.summary.collisions(),
            scrapes: r.summary.scrapes,
            contacts: r.summary.contacts,
            route_completed: r.summary.route_completed,
            duration_s: r.summary.duration_s,
            path: r.path,
        })
        .collect())
}

/// The rows (also as markdown) of a whole run from its trials (index order), and a picture per
/// sweep into `out`.
pub fn report(
    plan: &CornerPlan,
    trials: &[CornerTrial],
    out: &Path,
) -> Result<(Vec<ValueRow>, String), super::ExperimentError> {
    let sweeps = thesis_sweeps();
    let per_value = plan.trials_per_value as usize;
    if trials.len() != plan.trial_count() {
        return Err(super::ExperimentError::Other(format!(
            "{} trials where the run has {}",
            trials.len(),
            plan.trial_count()
        )));
    }
    let world =
        World::builtin("corner-push").map_err(|e| super::ExperimentError::Other(e.to_string()))?;
    let mut rows = Vec::new();
    let mut k = 0;
    let mut md = String::new();
    let _ = writeln!(
        md,
        "| sweep | value | trials | collision events | scrapes | raw contacts | route completed in 15 s | turn starts (axle to wall, mean) | mean duration |\n|---|---|---|---|---|---|---|---|---|"
    );
    for sweep in &sweeps {
        let mut per_value_trials = Vec::new();
        for &value in &sweep.values {
            let rs = &trials[k..k + per_value];
            k += per_value;
            let row = ValueRow {
                sweep: sweep.name.into(),
                value,
                trials: rs.len(),
                collisions: rs.iter().map(|r| r.events).sum(),
                scrapes: rs.iter().map(|r| r.scrapes).sum(),
                contacts: rs.iter().map(|r| r.contacts).sum(),
                completed: rs.iter().filter(|r| r.route_completed).count(),
                turn_start_from_wall_m: rs
                    .iter()
                    .map(|r| FRONT_WALL_X - turn_start_x(&r.path))
                    .sum::<f64>()
                    / rs.len().max(1) as f64,
                mean_duration_s: rs.iter().map(|r| r.duration_s).sum::<f64>()
                    / rs.len().max(1) as f64,
                seeds: rs.iter().map(|r| r.seed).collect(),
            };
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} | {} | {:.2} m | {:.1} s |",
                sweep.name,
                if sweep.controller == ControllerKind::None {
                    "-".to_string()
                } else {
                    format!("{} = {}", sweep.parameter.label(), value)
                },
                row.trials,
                row.collisions,
                row.scrapes,
                row.contacts,
                row.completed,
                row.turn_start_from_wall_m,
                row.mean_duration_s
            );
            per_value_trials.push((value, rs));
            rows.push(row);
        }
        plot_sweep(
            &out.join(format!("corner-{}.png", sweep.name)),
            sweep,
            &per_value_trials,
            &world,
        )?;
    }
    Ok((rows, md))
}

/// Individual paths thin, each value's mean path (by time) thick, over the corner's walls.
fn plot_sweep(
    file: &Path,
    sweep: &Sweep,
    per_value: &[(f64, &[CornerTrial])],
    world: &World,
) -> Result<(), PlotError> {
    let truth = world.occupancy(0.05, (0.05, 2.0)).map_err(|e| PlotError {
        file: file.display().to_string(),
        message: e.to_string(),
    })?;
    let occupied = truth.occupied_centres();
    // (value index, path, is the mean path)
    type Drawn = (usize, Vec<(f64, f64)>, bool);
    let mut paths: Vec<Drawn> = Vec::new();
    let mut names = Vec::new();
    for (i, (value, rs)) in per_value.iter().enumerate() {
        for r in rs.iter() {
            paths.push((i, r.path.iter().map(|p| (p.1, p.2)).collect(), false));
        }
        paths.push((i, mean_path(rs), true));
        let collisions: usize = rs.iter().map(|r| r.events).sum();
        names.push(if sweep.controller == ControllerKind::None {
            format!("no braking ({collisions} collision events)")
        } else {
            format!(
                "{} = {value} ({collisions} collision events)",
                sweep.parameter.label()
            )
        });
    }
    let series: Vec<Series> = paths
        .iter()
        .map(|(i, p, mean)| Series {
            name: if *mean { &names[*i] } else { "" },
            points: p,
            color: PALETTE[*i % PALETTE.len()],
            width: if *mean { 3 } else { 1 },
        })
        .collect();
    let title = format!(
        "corner tests, {} ({} trials per value): mean paths thick",
        sweep.name,
        per_value.first().map_or(0, |v| v.1.len())
    );
    // Only the corner itself, not the whole room.
    let near: Vec<(f64, f64)> = occupied
        .into_iter()
        .filter(|&(x, y)| (-0.5..=5.5).contains(&x) && (-1.5..=5.0).contains(&y))
        .collect();
    plot_map(file, &title, &near, truth.cell_m, &series, &[])
}

/// The x where the path's heading first exceeds 10 degrees (its last x if it never does).
fn turn_start_x(path: &[(f64, f64, f64)]) -> f64 {
    let mut last = match path.first() {
        Some(p) => (p.1, p.2),
        None => return f64::NAN,
    };
    for p in path {
        let (dx, dy) = (p.1 - last.0, p.2 - last.1);
        if dx.hypot(dy) < 0.02 {
            continue;
        }
        if dy.atan2(dx).abs() > 10f64.to_radians() {
            return last.0;
        }
        last = (p.1, p.2);
    }
    last.0
}

/// The mean of several paths at the same times (each truncated to the shortest).
fn mean_path(rs: &[CornerTrial]) -> Vec<(f64, f64)> {
    let n = rs.iter().map(|r| r.path.len()).min().unwrap_or(0);
    (0..n)
        .map(|i| {
            let (sx, sy) = rs.iter().fold((0.0, 0.0), |(sx, sy), r| {
                (sx + r.path[i].1, sy + r.path[i].2)
            });
            (sx / rs.len() as f64, sy / rs.len() as f64)
        })
        .collect()
}
