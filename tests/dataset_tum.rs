//! Reads a real TUM RGB-D excerpt (fr2/desk, Kinect v1) unmodified: see its PROVENANCE.txt.

mod skip;

use rollator::dataset::{associate, Dataset, DatasetConfig, Record, DEFAULT_MAX_DIFFERENCE};
use rollator::sensors::Sample;
use std::path::{Path, PathBuf};

fn data_dir() -> Option<PathBuf> {
    let dir = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../shared/data/tum_fr2_desk"
    ));
    if dir.join("PROVENANCE.txt").is_file() {
        Some(dir.to_path_buf())
    } else {
        skip::skip(&format!(
            "{} not found (shared/ must sit beside the crate)",
            dir.display()
        ));
        None
    }
}

/// An independent decode of a raw 16-bit depth PNG with the png crate: (width, height, values).
fn raw_depth(path: &Path) -> (usize, usize, Vec<u16>) {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.bit_depth, png::BitDepth::Sixteen);
    assert_eq!(info.color_type, png::ColorType::Grayscale);
    let vals = buf[..info.buffer_size()]
        .chunks_exact(2)
        .map(|b| u16::from_be_bytes([b[0], b[1]]))
        .collect();
    (info.width as usize, info.height as usize, vals)
}

#[test]
fn reads_the_fr2_desk_excerpt() {
    let Some(dir) = data_dir() else { return };
    let ds = Dataset::open(&dir).unwrap();
    assert!(!ds.has_config_file());
    assert_eq!(ds.config().depth_scale, 5000.0);
    // The excerpt's ground truth is named groundtruth_excerpt.txt, so by default there is none.
    assert!(ds.ground_truth().is_none());
    assert_eq!(ds.rgb_index().len(), 3);
    assert_eq!(ds.depth_index().len(), 3);

    let records: Vec<Record> = ds.records().map(|r| r.unwrap()).collect();
    assert_eq!(records.len(), 6);
    assert!(records.windows(2).all(|w| w[0].t() < w[1].t()));
    // Depth .338541, rgb .363181, depth .409979, rgb .499179, depth .715787, rgb .763333.
    let kinds: Vec<&str> = records
        .iter()
        .map(|r| match r {
            Record::Sample(Sample::Depth(_)) => "d",
            Record::Sample(Sample::Rgb(_)) => "c",
            _ => "?",
        })
        .collect();
    assert_eq!(kinds, ["d", "c", "d", "c", "d", "c"]);

    for r in &records {
        match r {
            Record::Sample(Sample::Rgb(f)) => {
                assert_eq!((f.image.width, f.image.height), (640, 480));
                assert_eq!(f.image.data.len(), 640 * 480 * 3);
            }
            Record::Sample(Sample::Depth(f)) => {
                let name = format!("depth/{:.6}.png", f.t);
                let (w, h, raw) = raw_depth(&dir.join(&name));
                assert_eq!((f.image.width, f.image.height), (w, h));
                assert_eq!((w, h), (640, 480));
                for (k, (&m, &r)) in f.image.metres.iter().zip(&raw).enumerate() {
                    let expect = r as f32 / 5000.0;
                    assert!((m - expect).abs() <= 1e-6, "{name} pixel {k}: {m} vs {r}");
                }
                // Specific pixels: the centre and a corner.
                let c = 240 * 640 + 320;
                assert_eq!(f.image.metres[c], (raw[c] as f64 / 5000.0) as f32);
                let valid: Vec<f32> = f
                    .image
                    .metres
                    .iter()
                    .copied()
                    .filter(|&m| m > 0.0)
                    .collect();
                let fraction = valid.len() as f64 / raw.len() as f64;
                assert_eq!(valid.len(), raw.iter().filter(|&&r| r > 0).count());
                assert!(
                    fraction > 0.5 && fraction <= 1.0,
                    "{name}: valid {fraction}"
                );
                let mut sorted = valid.clone();
                sorted.sort_by(f32::total_cmp);
                let median = sorted[sorted.len() / 2];
                assert!((0.5..5.0).contains(&median), "{name}: median {median} m");
                let in_range = valid.iter().filter(|m| (0.5..5.0).contains(*m)).count();
                assert!(in_range as f64 > 0.9 * valid.len() as f64, "{name}");
            }
            other => panic!("unexpected record {other:?}"),
        }
    }

    let report = ds.check_images().unwrap();
    assert_eq!(report.images_checked, 6);
}

#[test]
fn rgb_depth_association_matches_the_provenance() {
    let Some(dir) = data_dir() else { return };
    let ds = Dataset::open(&dir).unwrap();
    let (rgb, depth) = (ds.rgb_stamps(), ds.depth_stamps());
    // Gaps are 25, 89 and 48 ms: none is under 20 ms.
    let strict = associate(&rgb, &depth, DEFAULT_MAX_DIFFERENCE, 0.0);
    assert!(strict.len() < 3, "{strict:?}");
    assert!(strict.is_empty());
    // With 0.1 s, all three pair as the repository's tests do.
    assert_eq!(ds.associate_rgb_depth(0.1), vec![(0, 0), (1, 1), (2, 2)]);
    assert_eq!(
        associate(&rgb, &depth, 0.03, 0.0),
        vec![(0, 0)],
        "only the 25 ms gap is under 30 ms"
    );
}

#[test]
fn the_excerpt_ground_truth_reads_when_named() {
    let Some(dir) = data_dir() else { return };
    let config = DatasetConfig {
        groundtruth: Some("groundtruth_excerpt.txt".into()),
        ..DatasetConfig::default()
    };
    let ds = Dataset::open_with_config(&dir, config).unwrap();
    let gt = ds.ground_truth().unwrap();
    assert_eq!(gt.len(), 839);
    let (t0, t1) = (gt.stamps[0], *gt.stamps.last().unwrap());
    assert!(t0 >= 1311868164.2 && t1 <= 1311868167.0);
    // Images fall inside the ground-truth span and records stay in order.
    let recs: Vec<f64> = ds.records().map(|r| r.unwrap().t()).collect();
    assert_eq!(recs.len(), 839 + 6);
    assert!(recs.windows(2).all(|w| w[0] <= w[1]));
}
