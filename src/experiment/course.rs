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
    /// The three fixed individuals of [`users`], trial i by user i % 3.
    Fixed,
    /// A new person every trial, trial i the individual of its seed in
    /// [`Population::goggles`] with this compliance class.
    Population(ComplianceClass),
}

impl Walkers {
    /// Who walks the trial with `seed`, the `index`th of its mode.
    pub fn user(self, index: usize, seed: u64) -> UserProfile {
        match self {
            Walkers::Fixed => users()[index % 3].clone(),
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

/// Runs the protocol's trials per mode (user `i % 3`, seed `first_seed + i`, the same for every
/// mode), and writes a picture per mode into `out`.
pub fn run(
    base: &RunConfig,
    calibration: &Calibration,
    protocol: &Protocol,
    threads: usize,
    out: &Path,
    progress: &dyn crate::progress::Progress,
) -> Result<CourseReport, super::ExperimentError> {
    let (trials, first_seed, label) = (
        protocol.trials_per_mode,
        protocol.first_seed,
        protocol.label.as_str(),
    );
    let modes = protocol.all_modes();
    let mut all = Vec::new();
    for &mode in &modes {
        for i in 0..trials {
            let mut config = base.clone();
            mode.configure(&mut config);
            let seed = first_seed + i as u64;
            let mut user = protocol.walkers.user(i, seed);
            if let Some(c) = protocol.compliance {
                user.brake_compliance = c.clamp(0.0, 1.0);
            }
            all.push(Trial {
                world: protocol.world.clone(),
                user,
                floor: protocol.floor,
                seed,
                duration_s: 150.0,
                config,
            });
        }
    }
    let results: Vec<TrialResult> = run_trials(&all, calibration, threads, progress)
        .into_iter()
        .collect::<Result<_, _>>()?;
    let mut rows: Vec<ModeRow> = Vec::new();
    let mut per_trial = String::from(
        "mode,seed,user,brake_compliance,front,side,rear_wheel,events,scrapes,contacts,route_completed,duration_s,braking_fraction\n",
    );
    for (m, mode) in modes.iter().enumerate() {
        let rs = &results[m * trials..(m + 1) * trials];
        for (r, t) in rs.iter().zip(&all[m * trials..(m + 1) * trials]) {
            let s = &r.summary;
            let _ = writeln!(
                per_trial,
                "{},{},{},{:.3},{},{},{},{},{},{},{},{:.2},{:.3}",
                mode.file_name(),
                s.seed,
                s.user,
                t.user.brake_compliance,
                s.collisions_front,
                s.collisions_side,
                s.collisions_wheel,
                s.collisions(),
                s.scrapes,
                s.contacts,
                s.route_completed,
                s.duration_s,
                s.braking_steps as f64 / s.steps.max(1) as f64
            );
        }
        let sum = |f: fn(&TrialResult) -> usize| rs.iter().map(f).sum::<usize>();
        let total = sum(|r| r.summary.collisions());
        rows.push(ModeRow {
            mode: mode.name().into(),
            trials,
            front: sum(|r| r.summary.collisions_front),
            side: sum(|r| r.summary.collisions_side),
            wheel: sum(|r| r.summary.collisions_wheel),
            total,
            scrapes: sum(|r| r.summary.scrapes),
            contacts: sum(|r| r.summary.contacts),
            total_ci: poisson_interval(total as u64, 0.95),
            change_vs_manual_percent: 0.0,
            p_vs_manual: 1.0,
            completed: rs.iter().filter(|r| r.summary.route_completed).count(),
            mean_duration_s: rs.iter().map(|r| r.summary.duration_s).sum::<f64>()
                / trials.max(1) as f64,
        });
        plot_mode(
            &out.join(format!("course-{label}-{}.png", mode.file_name())),
            &protocol.world,
            mode.name(),
            rs,
        )?;
    }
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

/// What [`run`] measured: a row per mode, their table, and a CSV line per trial (the paired
/// design: the same seed is the same person in every mode).
#[derive(Debug, Clone)]
pub struct CourseReport {
    pub rows: Vec<ModeRow>,
    pub markdown: String,
    pub per_trial_csv: String,
}

/// All of a mode's paths over the room, collisions as crosses (red wheel, orange side, purple front).
fn plot_mode(
    file: &Path,
    world_name: &str,
    mode: &str,
    rs: &[TrialResult],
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
        .map(|r| r.path.iter().map(|p| (p.1, p.2)).collect())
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
    let total: usize = rs.iter().map(|r| r.summary.collisions()).sum();
    let title = format!(
        "{world_name}, {mode}: {} trials, {total} collision events",
        rs.len()
    );
    plot_map(file, &title, &occupied, truth.cell_m, &series, &markers)
}
