//! The simulated users calibrated to the thesis (issue 15 item 1): manual walks of the thesis-width
//! course by people of the goggles population reproduce Table 6.3's manual row, about 2.5
//! collision events a trial, most of them rear-wheel, and nobody is stuck.

use rollator::config::{ControllerKind, LoadedConfig};
use rollator::experiment::stats::poisson_interval;
use rollator::experiment::{run_trials, Trial, TrialResult};
use rollator::sim::population::{ComplianceClass, Population};
use rollator::sim::simulator::Floor;

/// 40 manual walks (seeds 1-40), the people `experiment course --population middle` draws for
/// them. The thesis: 25 events in 10 trials, 20 of them rear-wheel (80 %).
#[test]
fn manual_walks_of_the_thesis_course_have_the_theses_collisions() {
    let loaded = LoadedConfig::builtin();
    let population = Population::goggles(ComplianceClass::Middle);
    let trials: Vec<Trial> = (1..=40u64)
        .map(|seed| {
            let mut config = loaded.run.clone();
            config.control.controller = ControllerKind::None;
            Trial {
                world: "thesis-course".into(),
                user: population.draw(seed),
                floor: Floor::Clean,
                seed,
                duration_s: 150.0,
                config,
            }
        })
        .collect();
    let results: Vec<TrialResult> =
        run_trials(&trials, &loaded.calibration, 0, &rollator::progress::Silent)
            .into_iter()
            .map(|r| r.unwrap())
            .collect();
    let n = results.len() as f64;
    let events: usize = results.iter().map(|r| r.summary.collisions()).sum();
    let wheel: usize = results.iter().map(|r| r.summary.collisions_wheel).sum();
    let (lo, hi) = poisson_interval(events as u64, 0.95);
    eprintln!(
        "40 manual walks: {events} events ({:.2} a trial, 95% {:.2}-{:.2}), {wheel} rear-wheel; per walk {:?}",
        events as f64 / n,
        lo / n,
        hi / n,
        results
            .iter()
            .map(|r| r.summary.collisions())
            .collect::<Vec<_>>()
    );
    assert!(
        lo / n <= 2.5 && 2.5 <= hi / n,
        "{events} events in 40 walks: 95% interval {:.2}-{:.2} a trial misses the thesis's 2.5",
        lo / n,
        hi / n
    );
    assert!(
        wheel as f64 >= 0.6 * events as f64,
        "{wheel} of {events} rear-wheel"
    );
    // People, not three clones: the walks differ, and every one of them gets round.
    let distinct: std::collections::HashSet<_> = results
        .iter()
        .map(|r| (r.summary.duration_s * 10.0).round() as i64)
        .collect();
    assert!(distinct.len() > 20, "{distinct:?}");
    for r in &results {
        assert!(
            r.summary.route_completed,
            "seed {} did not finish: {:?}",
            r.summary.seed, r.summary
        );
    }
}
