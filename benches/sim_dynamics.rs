//! Speed of the walker dynamics alone at 1 kHz: one iteration simulates one second (1000 steps of
//! 1 ms) of a walker pushed with varying handle forces and brake duties on a dusty floor.
//! Simulated seconds per wall-clock second = 1 / (time per iteration).

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use rollator::config::LoadedConfig;
use rollator::sensors::BrakeCommand;
use rollator::sim::{AppliedHandleForces, FloorCondition, WalkerSim};

fn dynamics(c: &mut Criterion) {
    let cal = LoadedConfig::builtin().calibration;
    let mut sim = WalkerSim::new(&cal.walker, &cal.brakes, FloorCondition::dusty()).unwrap();
    let mut k: u64 = 0;
    let mut group = c.benchmark_group("sim_dynamics");
    group.throughput(Throughput::Elements(1000));
    group.bench_function("one_simulated_second_at_1khz", |b| {
        b.iter(|| {
            for _ in 0..1000 {
                let t = k as f64 * 1e-3;
                k += 1;
                let h = AppliedHandleForces::new(
                    12.0 + 8.0 * (0.9 * t).sin(),
                    12.0 + 8.0 * (0.7 * t).cos(),
                );
                let brakes = BrakeCommand {
                    t,
                    left: (0.6 * (0.3 * t).sin()).max(0.0),
                    right: (0.6 * (0.2 * t).cos()).max(0.0),
                };
                black_box(sim.step(1e-3, black_box(h), &brakes).unwrap());
                if sim.state().x_m.abs() > 1e6 {
                    sim.set_pose(rollator::geometry::Pose2::IDENTITY);
                }
            }
        })
    });
    group.finish();
}

criterion_group!(benches, dynamics);
criterion_main!(benches);
