//! The thesis's experiments (ch. 6.3-6.4) reproduced in the simulator, closed loop, by seeds:
//! the corner parameter sweeps and the obstacle course, manual vs open loop vs closed loop.
//! Trials run in parallel on all cores; every trial is reproducible from its settings.

pub mod corner;
pub mod stats;

use crate::config::{Calibration, RunConfig};
use crate::pipeline::simulated::{
    fast_trial_settings, run_closed_loop, ClosedLoopError, ClosedLoopSummary,
};
use crate::sim::simulator::{Floor, SimSettings};
use crate::sim::user::UserProfile;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    #[error(transparent)]
    Trial(#[from] ClosedLoopError),
    #[error(transparent)]
    Plot(#[from] crate::plot::PlotError),
    #[error("{0}")]
    Other(String),
}

/// One closed-loop trial.
#[derive(Debug, Clone)]
pub struct Trial {
    pub world: String,
    pub user: UserProfile,
    pub floor: Floor,
    pub seed: u64,
    pub duration_s: f64,
    pub config: RunConfig,
}

/// What a trial left: its summary and the true rear-axle path at every frame.
#[derive(Debug, Clone)]
pub struct TrialResult {
    pub summary: ClosedLoopSummary,
    pub path: Vec<(f64, f64, f64)>,
}

/// Runs one trial (no recording).
pub fn run_trial(trial: &Trial, calibration: &Calibration) -> Result<TrialResult, ClosedLoopError> {
    let mut settings = SimSettings::new(
        &trial.world,
        trial.floor,
        trial.user.clone(),
        trial.seed,
        trial.duration_s,
    );
    let mut config = trial.config.clone();
    fast_trial_settings(&mut settings, &mut config);
    let bar = indicatif::ProgressBar::hidden();
    let run = run_closed_loop(settings, &config, calibration, None, &bar)?;
    Ok(TrialResult {
        path: run
            .track
            .iter()
            .map(|p| (p.t, p.truth.x, p.truth.y))
            .collect(),
        summary: run.summary,
    })
}

/// Runs `trials` on `threads` threads (0 = one per core), in any order, returning the results in
/// the trials' order. `progress` advances once per finished trial.
pub fn run_trials(
    trials: &[Trial],
    calibration: &Calibration,
    threads: usize,
    progress: &indicatif::ProgressBar,
) -> Vec<Result<TrialResult, ClosedLoopError>> {
    let threads = if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    };
    progress.set_length(trials.len() as u64);
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<TrialResult, ClosedLoopError>>>> =
        Mutex::new((0..trials.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..threads.min(trials.len().max(1)) {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(trial) = trials.get(i) else {
                    break;
                };
                let r = run_trial(trial, calibration);
                results.lock().unwrap_or_else(|e| e.into_inner())[i] = Some(r);
                progress.inc(1);
            });
        }
    });
    results
        .into_inner()
        .unwrap_or_else(|e| e.into_inner())
        .into_iter()
        .map(|r| r.unwrap_or_else(|| unreachable!("every trial index is taken once")))
        .collect()
}

/// A named individual of a profile: its traits drawn once from `individual_seed` and then held
/// fixed (variation 0), so several trials can share one simulated person.
pub fn individual(profile: &UserProfile, name: &str, individual_seed: u64) -> UserProfile {
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(individual_seed);
    let mut p = profile.individual(&mut rng);
    p.variation = 0.0;
    p.name = name.to_string();
    p
}
