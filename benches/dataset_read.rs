//! Streaming speed of the dataset reader: 640x480 depth + RGB frames written by the writer into
//! a temporary directory, read back with images decoded (frames/s), and all records without
//! images (records/s, including opening and parsing the text files).

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use nalgebra::Vector3;
use rollator::dataset::{Dataset, DatasetConfig, DatasetWriter, ReadOptions, Record};
use rollator::sensors::{
    AccelSample, BrakeCommand, DepthFrame, DepthImage, EncoderReading, RgbFrame, RgbImage, Sample,
};
use std::hint::black_box;
use std::path::Path;

const FRAMES: usize = 20;
const TEXT_SECONDS: usize = 60;

/// A smooth desk-like scene: depth planes with some holes, a colour gradient with texture.
fn write_frames(dir: &Path) {
    let mut w = DatasetWriter::create(dir, &DatasetConfig::default()).unwrap();
    for k in 0..FRAMES {
        let t = k as f64 / 30.0;
        let mut d = DepthImage::new(640, 480);
        for v in 0..480 {
            for u in 0..640 {
                let i = v * 640 + u;
                d.metres[i] = if (u * 7 + v * 13 + k) % 29 == 0 {
                    0.0
                } else {
                    0.8 + 2.0 * v as f32 / 480.0 + 0.001 * ((u + k) % 50) as f32
                };
            }
        }
        w.write_depth(&DepthFrame { t, image: d }).unwrap();
        let mut c = RgbImage::new(640, 480);
        for (i, b) in c.data.iter_mut().enumerate() {
            *b = ((i / 3 % 640) as u32 * 255 / 640
                + (i % 3) as u32 * 40
                + ((i * 2654435761) >> 28) as u32 % 8) as u8;
        }
        w.write_rgb(&RgbFrame {
            t: t + 0.005,
            image: c,
        })
        .unwrap();
    }
    w.finish().unwrap();
}

/// Text streams only: 100 Hz encoders and accelerometer, 20 Hz brakes, for TEXT_SECONDS.
fn write_text(dir: &Path) -> usize {
    let mut w = DatasetWriter::create(dir, &DatasetConfig::default()).unwrap();
    for k in 0..TEXT_SECONDS * 100 {
        let t = k as f64 * 0.01;
        w.write_encoder(&EncoderReading {
            t,
            left: 3 * k as i64,
            right: 2 * k as i64,
        })
        .unwrap();
        w.write_accel(&AccelSample {
            t,
            specific_force: Vector3::new(0.01 * (k % 7) as f64, -9.81, 0.02),
        })
        .unwrap();
        if k % 5 == 0 {
            w.write_brake(&BrakeCommand {
                t,
                left: (k % 255) as f64 / 255.0,
                right: 0.0,
            })
            .unwrap();
        }
    }
    let s = w.finish().unwrap();
    s.encoders + s.accelerometer + s.brakes
}

fn bench(c: &mut Criterion) {
    let frames_dir = tempfile::tempdir().unwrap();
    write_frames(frames_dir.path());
    let ds = Dataset::open(frames_dir.path()).unwrap();

    let mut g = c.benchmark_group("dataset_read");
    g.sample_size(10);
    g.throughput(Throughput::Elements(FRAMES as u64));
    g.bench_function(
        "depth+rgb 640x480 decoded (per depth+rgb frame pair)",
        |b| {
            b.iter(|| {
                let mut n = 0usize;
                for r in ds.records() {
                    if let Record::Sample(Sample::Depth(d)) = r.unwrap() {
                        n += black_box(d.image.metres.len());
                    }
                }
                n
            })
        },
    );

    let text_dir = tempfile::tempdir().unwrap();
    let n = write_text(text_dir.path());
    g.sample_size(20);
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function("open + all records, no images", |b| {
        b.iter(|| {
            let ds = Dataset::open(text_dir.path()).unwrap();
            ds.records_with(ReadOptions::without_images())
                .map(|r| r.unwrap().t())
                .sum::<f64>()
        })
    });
    let text = Dataset::open(text_dir.path()).unwrap();
    g.bench_function("stream records of an opened dataset, no images", |b| {
        b.iter(|| {
            text.records_with(ReadOptions::without_images())
                .map(|r| r.unwrap().t())
                .sum::<f64>()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
