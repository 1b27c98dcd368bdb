//! The thesis's experiments (ch. 6.3-6.4) reproduced in the simulator, closed loop, by seeds:
//! the corner parameter sweeps and the obstacle course, manual vs open loop vs closed loop.
//! Trials run in parallel on all cores; every trial is reproducible from its settings.

pub mod corner;
pub mod course;
pub mod localization;
pub mod shard;
pub mod stats;

use crate::config::{Calibration, RunConfig};
use crate::runs::closed_loop::{
    fast_trial_settings, run_closed_loop, ClosedLoopError, ClosedLoopRun, ClosedLoopSummary,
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
    /// The collision events (the summary also counts scrapes and raw contacts).
    pub collisions: Vec<crate::sim::contact::CollisionEvent>,
    /// The localizer's position error against the truth over the frames: root mean square and
    /// at the last frame, m (both start at the truth: no alignment).
    pub position_error_rms_m: f64,
    pub position_error_final_m: f64,
}

/// Runs one trial (no recording) and keeps all of it: the simulator, the pipeline with its map,
/// the track, for pictures. `progress` follows the simulated time.
pub fn run_trial_whole(
    trial: &Trial,
    calibration: &Calibration,
    progress: &dyn crate::progress::Progress,
) -> Result<ClosedLoopRun, ClosedLoopError> {
    let mut settings = SimSettings::new(
        &trial.world,
        trial.floor,
        trial.user.clone(),
        trial.seed,
        trial.duration_s,
    );
    let mut config = trial.config.clone();
    fast_trial_settings(&mut settings, &mut config);
    run_closed_loop(settings, &config, calibration, None, progress)
}

/// Runs one trial (no recording).
pub fn run_trial(trial: &Trial, calibration: &Calibration) -> Result<TrialResult, ClosedLoopError> {
    let run = run_trial_whole(trial, calibration, &crate::progress::Silent)?;
    let errors: Vec<f64> = run
        .track
        .iter()
        .map(|p| (p.estimate.x - p.truth.x).hypot(p.estimate.y - p.truth.y))
        .collect();
    let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len().max(1) as f64).sqrt();
    Ok(TrialResult {
        position_error_rms_m: rms,
        position_error_final_m: errors.last().copied().unwrap_or(0.0),
        path: run
            .track
            .iter()
            .map(|p| (p.t, p.truth.x, p.truth.y))
            .collect(),
        summary: run.summary,
        collisions: run.collisions,
    })
}

/// Runs `trials` on `threads` threads (0 = one per core), in any order, returning the results in
/// the trials' order. `progress` advances once per finished trial.
pub fn run_trials(
    trials: &[Trial],
    calibration: &Calibration,
    threads: usize,
    progress: &dyn crate::progress::Progress,
) -> Vec<Result<TrialResult, ClosedLoopError>> {
    progress.set_length(trials.len() as u64);
    in_parallel(trials.len(), threads, |i| {
        let r = run_trial(&trials[i], calibration);
        progress.inc(1);
        r
    })
}

/// [`run_trials`] keeping every run whole ([`run_trial_whole`]), for a few trials that are
/// drawn: `progress[i]`, when there is one, follows trial i's simulated time.
pub fn run_trials_whole(
    trials: &[Trial],
    calibration: &Calibration,
    threads: usize,
    progress: &[&dyn crate::progress::Progress],
) -> Vec<Result<ClosedLoopRun, ClosedLoopError>> {
    in_parallel(trials.len(), threads, |i| {
        let p = progress.get(i).copied().unwrap_or(&crate::progress::Silent);
        run_trial_whole(&trials[i], calibration, p)
    })
}

/// `job(0..n)` on `threads` threads (0 = one per core), the results in index order.
fn in_parallel<T: Send>(n: usize, threads: usize, job: impl Fn(usize) -> T + Sync) -> Vec<T> {
    let threads = if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    };
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<T>>> = Mutex::new((0..n).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..threads.min(n.max(1)) {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= n {
                    break;
                }
                let r = job(i);
                results.lock().unwrap_or_else(|e| e.into_inner())[i] = Some(r);
            });
        }
    });
    results
        .into_inner()
        .unwrap_or_else(|e| e.into_inner())
        .into_iter()
        .map(|r| r.unwrap_or_else(|| unreachable!("every index is taken once")))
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{ControllerKind, LoadedConfig};

    fn trial(seed: u64, controller: ControllerKind) -> Trial {
        let loaded = LoadedConfig::builtin();
        let mut config = loaded.run;
        config.control.controller = controller;
        Trial {
            world: "corner-push".into(),
            user: UserProfile::tester(),
            floor: Floor::Clean,
            seed,
            duration_s: 2.0,
            config,
        }
    }

    #[test]
    fn parallel_trials_come_back_in_order_and_reproduce() {
        let cal = Calibration::builtin();
        let trials = [
            trial(1, ControllerKind::None),
            trial(2, ControllerKind::OpenLoop),
            trial(1, ControllerKind::None),
        ];
        let bar = crate::progress::Counter::default();
        let results: Vec<TrialResult> = run_trials(&trials, &cal, 2, &bar)
            .into_iter()
            .map(|r| r.unwrap())
            .collect();
        assert_eq!(results[0].summary.controller, "none");
        assert_eq!(results[1].summary.controller, "open-loop");
        assert_eq!(results[1].summary.seed, 2);
        // The same trial on another thread gives the same walk.
        assert_eq!(results[0].path, results[2].path);
        assert!(results[0].path.len() > 50);
        assert_eq!((bar.total(), bar.done()), (3, 3));
        // Whole runs are the same walks, each followed by its own progress.
        let counters = [
            crate::progress::Counter::default(),
            crate::progress::Counter::default(),
        ];
        let progress: Vec<&dyn crate::progress::Progress> = counters
            .iter()
            .map(|c| c as &dyn crate::progress::Progress)
            .collect();
        let whole: Vec<ClosedLoopRun> = run_trials_whole(&trials, &cal, 3, &progress)
            .into_iter()
            .map(|r| r.unwrap())
            .collect();
        for (w, r) in whole.iter().zip(&results) {
            let path: Vec<_> = w
                .track
                .iter()
                .map(|p| (p.t, p.truth.x, p.truth.y))
                .collect();
            assert_eq!(path, r.path);
            assert_eq!(w.summary.collisions(), r.summary.collisions());
        }
        assert!(counters.iter().all(|c| c.total() > 0 && c.done() > 0));
    }

    #[test]
    fn an_individual_keeps_its_traits() {
        let base = UserProfile::impaired();
        let a = individual(&base, "A", 101);
        let b = individual(&base, "B", 102);
        assert_eq!(a.variation, 0.0);
        assert_eq!(a, individual(&base, "A", 101));
        assert_ne!(a.preferred_speed_m_per_s, b.preferred_speed_m_per_s);
        assert_eq!(a.name, "A");
    }
}
