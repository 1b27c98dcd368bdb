//! `rollator export mcap` of the shipped corner recording (8 s: 80 depth and colour frames
//! 640 x 480, 800 truth poses, the replay's estimate, points and map): the whole export, read,
//! replay, encode, compress, write.

use criterion::{criterion_group, criterion_main, Criterion};
use rollator::config::LoadedConfig;
use rollator::dataset::Dataset;
use rollator::pipeline::Pipeline;
use rollator::runs::mcap_export::export_mcap;
use rollator::runs::replay::replay_start;

fn export(c: &mut Criterion) {
    let dataset = Dataset::open(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/datasets/corner-dusty"
    ))
    .expect("the shipped recording");
    let loaded = LoadedConfig::builtin();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("corner.mcap");
    let mut group = c.benchmark_group("mcap_export");
    group.sample_size(10);
    group.bench_function("corner-dusty", |b| {
        b.iter(|| {
            let pipeline =
                Pipeline::new(&loaded.run, &loaded.calibration, replay_start(&dataset)).unwrap();
            export_mcap(
                &dataset,
                pipeline,
                None,
                "none",
                1.0,
                &out,
                &rollator::progress::Silent,
            )
            .unwrap()
        })
    });
    group.finish();
}

criterion_group!(benches, export);
criterion_main!(benches);
