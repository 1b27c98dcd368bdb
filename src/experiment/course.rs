//! The obstacle course (thesis ch. 6.4, Table 6.3): manual vs open loop vs closed loop (and the
//! predictive law) with dead reckoning, simulated impaired users, collisions by category with exact confidence intervals
//! and a significance test against the manual baseline.

use super::stats::{poisson_interval, poisson_rate_test};
use super::{individual, run_trials, Trial, TrialResult};
use crate::config::{Calibration, ControllerKind, RunConfig};
use crate::plot::{plot_map, Marker, PlotError, Series, PALETTE};
use crate::sim::population::{ComplianceClass, Population};
use crate::sim::simulator::Floor;
use crate::sim::user::UserProfile;
use crate::sim::world::World;
use std::fmt::Write;
use std::path::Path;

/// A braking mode of the comparison (named on the command line by its file name).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    Manual,
    OpenLoop,
    ClosedLoop,
    /// The closed loop with the thesis's unsigned radius in eq. 5.16/5.17 (right turns bang-bang).
    ClosedLoopThesisBug,
    /// The open loop refusing to turn toward an obstacle right beside the walker (0.2 m).
    OpenLoopSideClearance,
    /// The closed loop choosing, when the map leaves a choice, the side the user pushes for.
    ClosedLoopUserIntent,
    /// The dynamic-window law (`control::predictive`): the least braking whose predicted swept
    /// footprint stays clear.
    Predictive,
}

impl Mode {
    /// Parses a mode by its file name (as on the command line).
    pub fn from_file_name(name: &str) -> Option<Mode> {
        Mode::ALL.iter().copied().find(|m| m.file_name() == name)
    }

    pub fn name(self) -> &'static str {
        match self {
            Mode::Manual => "manual",
            Mode::OpenLoop => "open-loop",
            Mode::ClosedLoop => "closed-loop",
            Mode::ClosedLoopThesisBug => "closed-loop, thesis's unsigned R",
            Mode::OpenLoopSideClearance => "open-loop, side clearance 0.2 m",
            Mode::ClosedLoopUserIntent => "closed-loop, user intent",
            Mode::Predictive => "predictive",
        }
    }

    pub fn file_name(self) -> &'static str {
        match self {
            Mode::Manual => "manual",
            Mode::OpenLoop => "open-loop",
            Mode::ClosedLoop => "closed-loop",
            Mode::ClosedLoopThesisBug => "closed-loop-thesis-bug",
            Mode::OpenLoopSideClearance => "open-loop-side-clearance",
            Mode::ClosedLoopUserIntent => "closed-loop-user-intent",
            Mode::Predictive => "predictive",
        }
    }

    fn configure(self, config: &mut RunConfig) {
        let c = &mut config.control;
        c.controller = match self {
            Mode::Manual => ControllerKind::None,
            Mode::OpenLoop | Mode::OpenLoopSideClearance => ControllerKind::OpenLoop,
            Mode::ClosedLoop | Mode::ClosedLoopThesisBug | Mode::ClosedLoopUserIntent => {
                ControllerKind::ClosedLoop
            }
            Mode::Predictive => ControllerKind::Predictive,
        };
        c.thesis_unsigned_radius = self == Mode::ClosedLoopThesisBug;
        if self == Mode::OpenLoopSideClearance {
            c.side_clearance_m = 0.2;
        }
        if self == Mode::ClosedLoopUserIntent {
            c.intent_weight = 3.0;
        }
    }

    pub const ALL: [Mode; 7] = [
        Mode::Manual,
        Mode::OpenLoop,
        Mode::ClosedLoop,
        Mode::ClosedLoopThesisBug,
        Mode::OpenLoopSideClearance,
        Mode::ClosedLoopUserIntent,
        Mode::Predictive,
    ];
}

/// One mode's totals.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ModeRow {
    pub mode: String,
    pub trials: usize,
    pub front: usize,
    pub side: usize,
    pub wheel: usize,
    /// Collision events, all categories (`sim::contact::EventRules`): what is compared.
    pub total: usize,
    /// Episodes of contact that never impeded the walk, and raw contacts, beside the events.
    pub scrapes: usize,
    pub contacts: usize,
    /// Exact 95% interval of the total (Poisson).
    pub total_ci: (f64, f64),
    /// Change of the total against manual, percent.
    pub change_vs_manual_percent: f64,
    /// Exact conditional test of equal collision event rates against manual.
    pub p_vs_manual: f64,
    pub completed: usize,
    pub mean_duration_s: f64,
}

/// The three simulated users: impaired individuals drawn once and held fixed.
pub fn users() -> [UserProfile; 3] {
    let base = UserProfile::impaired();
    [
        individual(&base, "impaired-A", 101),
        individual(&base, "impaired-B", 102),
        individual(&base, "impaired-C", 103),
    ]
}

/// Who walks the trials.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Walkers {
    /// The three fixed individuals of [`users`], trial i of a mode by user i % 3.
    Fixed,
    /// A new person every trial, trial i the individual of its seed in
    /// [`Population::goggles`] with this compliance class.
    Population(ComplianceClass),
}

impl Walkers {
    /// Who walks the trial with `seed`, the `i`th of its mode.
    pub fn user(self, i: usize, seed: u64) -> UserProfile {
        match self {
            Walkers::Fixed => users()[i % 3].clone(),
            Walkers::Population(class) => Population::goggles(class).draw(seed),
        }
    }

    /// For tables and headers.
    pub fn describe(self) -> String {
        match self {
            Walkers::Fixed => "users impaired-A/B/C, trial i by user i % 3".into(),
            Walkers::Population(c) => {
                let (a, b) = c.beta();
                format!(
                    "a new person every trial, drawn from the goggles population by the trial's seed, {} compliance (Beta({a}, {b}))",
                    c.name()
                )
            }
        }
    }
}

/// How many trials, from which seed, under which name.
#[derive(Debug, Clone)]
pub struct Protocol {
    pub label: String,
    /// The built-in world walked: `obstacle-course` (passages of 1.2 m and more) or
    /// `thesis-course` (pinches of the thesis's 0.9 m).
    pub world: String,
    pub walkers: Walkers,
    pub trials_per_mode: usize,
    pub first_seed: u64,
    /// Overrides the users' brake compliance (0 = keeps steering for the route while braked,
    /// 1 = lets the brakes steer); `None` keeps the impaired profile's 0.8.
    pub compliance: Option<f64>,
    pub floor: Floor,
    /// The modes after manual (which always runs first: every mode is compared with it).
    pub modes: Vec<Mode>,
}

impl Protocol {
    /// The thesis's protocol: 10 trials per mode from seed 1, every mode, clean floor.
    pub fn thesis() -> Self {
        Protocol {
            label: "thesis".into(),
            world: "obstacle-course".into(),
            walkers: Walkers::Fixed,
            trials_per_mode: 10,
            first_seed: 1,
            compliance: None,
            floor: Floor::Clean,
            modes: Mode::ALL[1..].to_vec(),
        }
    }

    /// Manual, then the chosen modes (manual once).
    pub fn all_modes(&self) -> Vec<Mode> {
        let mut m = vec![Mode::Manual];
        m.extend(self.modes.iter().copied().filter(|m| *m != Mode::Manual));
        m
    }
}

/// One trial's line in the run's trials file ([`super::shard`]): who walked, in which mode,
/// what happened, and what the pictures need. The tables are made from these alone, so a merged
/// sharded run reports exactly what an unsharded one does.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CourseTrial {
    /// The trial's global index in the run (modes after one another, seeds within).
    pub index: usize,
    pub mode: String,
    pub seed: u64,
    pub user: String,
    pub brake_compliance: f64,
    pub front: usize,
    pub side: usize,
    pub rear_wheel: usize,
    /// Collision events, all categories.
    pub events: usize,
    pub scrapes: usize,
    pub contacts: usize,
    pub route_completed: bool,
    pub duration_s: f64,
    /// Share of the frames with a brake above 5 % duty.
    pub braking_fraction: f64,
    pub localizer: String,
    /// The localizer's position error against the truth over the frames (both start at the
    /// truth, so no alignment): root mean square and at the end, m.
    pub position_error_rms_m: f64,
    pub position_error_final_m: f64,
    /// The collision events, where and of which kind.
    pub collisions: Vec<crate::sim::contact::CollisionEvent>,
    /// The true rear-axle path, x and y in mm, for the pictures.
    pub path_mm: Vec<[i32; 2]>,
}

impl super::shard::TrialLine for CourseTrial {
    fn index(&self) -> usize {
        self.index
    }
}

/// What the report needs besides the trials (a run's header keeps it: `RunHeader::plan`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CoursePlan {
    pub label: String,
    pub world: String,
    pub trials_per_mode: usize,
    /// Mode file names, manual first, in the run's order.
    pub modes: Vec<String>,
}

impl Protocol {
    /// Trials in the whole run: every mode, manual first, `trials_per_mode` each.
    pub fn trial_count(&self) -> usize {
        self.all_modes().len() * self.trials_per_mode
    }

    /// The run's trial `index`, from the index alone: mode `index / trials_per_mode`, seed
    /// `first_seed + index % trials_per_mode` (the same person in every mode: a paired design).
    pub fn trial(&self, base: &RunConfig, index: usize) -> (Mode, Trial) {
        let per_mode = self.trials_per_mode.max(1);
        let mode = self.all_modes()[index / per_mode];
        let i = index % per_mode;
        let seed = self.first_seed + i as u64;
        let mut config = base.clone();
        mode.configure(&mut config);
        let mut user = self.walkers.user(i, seed);
        if let Some(c) = self.compliance {
            user.brake_compliance = c.clamp(0.0, 1.0);
        }
        let trial = Trial {
            world: self.world.clone(),
            user,
            floor: self.floor,
            seed,
            duration_s: 150.0,
            config,
        };
        (mode, trial)
    }

    /// The run's trials as a job list, one line each: index, mode, seed, person.
    pub fn job_list(&self) -> String {
        let mut s = String::from("# trial\tmode\tseed\tuser\n");
        for i in 0..self.trial_count() {
            let per_mode = self.trials_per_mode.max(1);
            let mode = self.all_modes()[i / per_mode];
            let seed = self.first_seed + (i % per_mode) as u64;
            let _ = writeln!(
                s,
                "{i}\t{}\t{seed}\t{}",
                mode.file_name(),
                self.walkers.user(i % per_mode, seed).name
            );
        }
        s
    }

    /// What the report needs besides the trials.
    pub fn plan(&self) -> CoursePlan {
        CoursePlan {
            label: self.label.clone(),
            world: self.world.clone(),
            trials_per_mode: self.trials_per_mode,
            modes: self
                .all_modes()
                .iter()
                .map(|m| m.file_name().to_string())
                .collect(),
        }
    }
}

/// Runs the trials of `shard` (every mode, manual first, the same seeds and people in every
/// mode) and returns their lines in index order.
pub fn run(
    base: &RunConfig,
    calibration: &Calibration,
    protocol: &Protocol,
    shard: super::shard::Shard,
    threads: usize,
    progress: &dyn crate::progress::Progress,
) -> Result<Vec<CourseTrial>, super::ExperimentError> {
    let (indices, defined): (Vec<usize>, Vec<(Mode, Trial)>) = (0..protocol.trial_count())
        .filter(|&i| shard.takes(i))
        .map(|i| (i, protocol.trial(base, i)))
        .unzip();
    let trials: Vec<Trial> = defined.iter().map(|(_, t)| t.clone()).collect();
    let results: Vec<TrialResult> = run_trials(&trials, calibration, threads, progress)
        .into_iter()
        .collect::<Result<_, _>>()?;
    Ok(results
        .into_iter()
        .zip(indices.into_iter().zip(&defined))
        .map(|(r, (index, (mode, t)))| line(index, *mode, t, r))
        .collect())
}

/// A finished trial as its line.
fn line(index: usize, mode: Mode, trial: &Trial, r: TrialResult) -> CourseTrial {
    let s = &r.summary;
    CourseTrial {
        index,
        mode: mode.file_name().to_string(),
        seed: s.seed,
        user: s.user.clone(),
        brake_compliance: trial.user.brake_compliance,
        front: s.collisions_front,
        side: s.collisions_side,
        rear_wheel: s.collisions_wheel,
        events: s.collisions(),
        scrapes: s.scrapes,
        contacts: s.contacts,
        route_completed: s.route_completed,
        duration_s: s.duration_s,
        braking_fraction: s.braking_steps as f64 / s.steps.max(1) as f64,
        localizer: s.localizer.clone(),
        position_error_rms_m: r.position_error_rms_m,
        position_error_final_m: r.position_error_final_m,
        collisions: r.collisions,
        path_mm: r
            .path
            .iter()
            .map(|p| [(p.1 * 1000.0).round() as i32, (p.2 * 1000.0).round() as i32])
            .collect(),
    }
}

/// The report of a whole run from its trials (index order): a row per mode, the table, a CSV
/// line per trial.
pub fn report(
    plan: &CoursePlan,
    trials: &[CourseTrial],
) -> Result<CourseReport, super::ExperimentError> {
    let per_mode = plan.trials_per_mode;
    if trials.len() != per_mode * plan.modes.len() {
        return Err(super::ExperimentError::Other(format!(
            "{} trials for {} modes of {per_mode}",
            trials.len(),
            plan.modes.len()
        )));
    }
    let mut rows: Vec<ModeRow> = Vec::new();
    let mut per_trial = String::from(
        "mode,seed,user,brake_compliance,front,side,rear_wheel,events,scrapes,contacts,route_completed,duration_s,braking_fraction\n",
    );
    for (m, name) in plan.modes.iter().enumerate() {
        let rs = &trials[m * per_mode..(m + 1) * per_mode];
        for t in rs {
            let _ = writeln!(
                per_trial,
                "{},{},{},{:.3},{},{},{},{},{},{},{},{:.2},{:.3}",
                t.mode,
                t.seed,
                t.user,
                t.brake_compliance,
                t.front,
                t.side,
                t.rear_wheel,
                t.events,
                t.scrapes,
                t.contacts,
                t.route_completed,
                t.duration_s,
                t.braking_fraction
            );
        }
        let sum = |f: fn(&CourseTrial) -> usize| rs.iter().map(f).sum::<usize>();
        let total = sum(|t| t.events);
        rows.push(ModeRow {
            mode: Mode::from_file_name(name).map_or(name.clone(), |m| m.name().to_string()),
            trials: per_mode,
            front: sum(|t| t.front),
            side: sum(|t| t.side),
            wheel: sum(|t| t.rear_wheel),
            total,
            scrapes: sum(|t| t.scrapes),
            contacts: sum(|t| t.contacts),
            total_ci: poisson_interval(total as u64, 0.95),
            change_vs_manual_percent: 0.0,
            p_vs_manual: 1.0,
            completed: rs.iter().filter(|t| t.route_completed).count(),
            mean_duration_s: rs.iter().map(|t| t.duration_s).sum::<f64>() / per_mode.max(1) as f64,
        });
    }
    let trials = per_mode;
    let manual = rows[0].total as f64;
    for r in rows.iter_mut().skip(1) {
        r.change_vs_manual_percent = if manual > 0.0 {
            100.0 * (r.total as f64 - manual) / manual
        } else {
            f64::NAN
        };
        r.p_vs_manual =
            poisson_rate_test(r.total as u64, trials as f64, manual as u64, trials as f64);
    }
    let mut md = String::new();
    let _ = writeln!(
        md,
        "| mode | trials | front | side | rear wheel | events (95% CI) | vs manual | p (vs manual) | scrapes | raw contacts | route completed | mean duration |\n|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for r in &rows {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} ({:.1}-{:.1}) | {} | {} | {} | {} | {} | {:.0} s |",
            r.mode,
            r.trials,
            r.front,
            r.side,
            r.wheel,
            r.total,
            r.total_ci.0,
            r.total_ci.1,
            if r.mode == "manual" {
                "-".to_string()
            } else {
                format!("{:+.0}%", r.change_vs_manual_percent)
            },
            if r.mode == "manual" {
                "-".to_string()
            } else {
                format!("{:.3}", r.p_vs_manual)
            },
            r.scrapes,
            r.contacts,
            r.completed,
            r.mean_duration_s
        );
    }
    Ok(CourseReport {
        rows,
        markdown: md,
        per_trial_csv: per_trial,
    })
}

/// What a run measured ([`report`]): a row per mode, their table, and a CSV line per trial (the paired
/// design: the same seed is the same person in every mode).
#[derive(Debug, Clone)]
pub struct CourseReport {
    pub rows: Vec<ModeRow>,
    pub markdown: String,
    pub per_trial_csv: String,
}

/// A picture per mode into `out` (`course-LABEL-MODE.png`), from a whole run's trials.
pub fn draw(out: &Path, plan: &CoursePlan, trials: &[CourseTrial]) -> Result<(), PlotError> {
    let per_mode = plan.trials_per_mode;
    for (m, name) in plan.modes.iter().enumerate() {
        let rs = trials.get(m * per_mode..(m + 1) * per_mode).unwrap_or(&[]);
        let shown = Mode::from_file_name(name).map_or(name.as_str(), |m| m.name());
        plot_mode(
            &out.join(format!("course-{}-{name}.png", plan.label)),
            &plan.world,
            shown,
            rs,
        )?;
    }
    Ok(())
}

/// All of a mode's paths over the room, collisions as crosses (red wheel, orange side, purple front).
fn plot_mode(
    file: &Path,
    world_name: &str,
    mode: &str,
    rs: &[CourseTrial],
) -> Result<(), PlotError> {
    let world = World::builtin(world_name).map_err(|e| PlotError {
        file: file.display().to_string(),
        message: e.to_string(),
    })?;
    let truth = world.occupancy(0.05, (0.05, 2.0)).map_err(|e| PlotError {
        file: file.display().to_string(),
        message: e.to_string(),
    })?;
    let occupied = truth.occupied_centres();
    let paths: Vec<Vec<(f64, f64)>> = rs
        .iter()
        .map(|r| {
            r.path_mm
                .iter()
                .map(|p| (f64::from(p[0]) / 1000.0, f64::from(p[1]) / 1000.0))
                .collect()
        })
        .collect();
    let series: Vec<Series> = paths
        .iter()
        .map(|p| Series {
            name: "",
            points: p,
            color: PALETTE[1],
            width: 1,
        })
        .collect();
    let markers: Vec<Marker> = rs
        .iter()
        .flat_map(|r| r.collisions.iter())
        .map(crate::runs::record::collision_marker)
        .collect();
    let total: usize = rs.iter().map(|r| r.events).sum();
    let title = format!(
        "{world_name}, {mode}: {} trials, {total} collision events",
        rs.len()
    );
    plot_map(file, &title, &occupied, truth.cell_m, &series, &markers)
}
