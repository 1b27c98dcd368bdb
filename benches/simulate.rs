//! Simulation speed: simulated seconds per wall-clock second of whole runs (walker dynamics at
//! 1 kHz, the user, collisions, encoders and ground truth), with and without the Kinect, and with
//! the depth decimated as closed-loop trials render it.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use rollator::config::Calibration;
use rollator::sim::simulator::{Floor, SimSettings, Simulator};
use rollator::sim::user::UserProfile;

fn run(settings: &SimSettings, cal: &Calibration, seconds: f64) {
    let mut sim = Simulator::new(settings.clone(), cal).expect("valid settings");
    let mut out = Vec::new();
    let mut t = 0.0;
    while t < seconds && !sim.finished() {
        t += 0.1;
        sim.advance(t, &mut out).expect("simulates");
        out.clear();
    }
}

fn bench(c: &mut Criterion) {
    let cal = Calibration::builtin();
    let mut g = c.benchmark_group("simulate");
    g.sample_size(10);
    let mut blind = SimSettings::new(
        "obstacle-course",
        Floor::Clean,
        UserProfile::impaired(),
        1,
        60.0,
    );
    blind.render_depth = false;
    blind.render_rgb = false;
    g.throughput(Throughput::Elements(10));
    g.bench_function("obstacle course, no Kinect (per 10 simulated s)", |b| {
        b.iter(|| run(&blind, &cal, 10.0))
    });
    let mut depth = blind.clone();
    depth.render_depth = true;
    depth.frame_rate_hz = 30.0;
    g.throughput(Throughput::Elements(1));
    g.bench_function("obstacle course, depth at 30 Hz (per simulated s)", |b| {
        b.iter(|| run(&depth, &cal, 1.0))
    });
    // Closed-loop trials: only the depth pixels a perception at decimation 4 reads.
    let mut sparse = depth.clone();
    sparse.depth_decimation = 4;
    g.bench_function(
        "obstacle course, depth at 30 Hz, decimation 4 (per simulated s)",
        |b| b.iter(|| run(&sparse, &cal, 1.0)),
    );
    let mut both = depth.clone();
    both.render_rgb = true;
    both.rgb_rate_hz = 30.0;
    g.bench_function(
        "obstacle course, depth + RGB at 30 Hz (per simulated s)",
        |b| b.iter(|| run(&both, &cal, 1.0)),
    );
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
