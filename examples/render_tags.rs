//! Renders the demo room's depth and RGB images as the Kinect would see them and writes
//! `/tmp/kinect_rgb.png` and `/tmp/kinect_depth.png` (depth: near bright, far dark, no return black).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rollator::config::{load_toml, KinectCalibration};
use rollator::geometry::Pose2;
use rollator::sim::kinect::{test_scenes, KinectRenderer, RenderOptions};
use std::path::Path;

fn write_png(
    path: &str,
    w: usize,
    h: usize,
    color: png::ColorType,
    data: &[u8],
) -> anyhow::Result<()> {
    let file = std::io::BufWriter::new(std::fs::File::create(path)?);
    let mut enc = png::Encoder::new(file, w as u32, h as u32);
    enc.set_color(color);
    enc.set_depth(png::BitDepth::Eight);
    enc.write_header()?.write_image_data(data)?;
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let calib: KinectCalibration = load_toml(Path::new("calibration/kinect.toml"))?;
    let renderer = KinectRenderer::new(&calib, RenderOptions::default())?;
    let scene = test_scenes::demo_room();
    let cam = renderer.world_from_camera(&Pose2::new(0.0, 0.0, 0.0));
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let depth = renderer.render_depth(&scene, &cam, &mut rng);
    let rgb = renderer.render_rgb(&scene, &renderer.world_from_rgb_camera(&cam), &mut rng);
    let (lo, hi) = (
        calib.depth.min_range_m as f32,
        calib.depth.max_range_m as f32,
    );
    let grey: Vec<u8> = depth
        .metres
        .iter()
        .map(|&z| {
            if z > 0.0 {
                (40.0 + 215.0 * (hi - z) / (hi - lo)).clamp(0.0, 255.0) as u8
            } else {
                0
            }
        })
        .collect();
    write_png(
        "/tmp/kinect_rgb.png",
        rgb.width,
        rgb.height,
        png::ColorType::Rgb,
        &rgb.data,
    )?;
    write_png(
        "/tmp/kinect_depth.png",
        depth.width,
        depth.height,
        png::ColorType::Grayscale,
        &grey,
    )?;
    let valid = depth.metres.iter().filter(|&&z| z > 0.0).count();
    println!(
        "wrote /tmp/kinect_rgb.png and /tmp/kinect_depth.png ({:.1}% of the depth pixels valid)",
        100.0 * valid as f64 / depth.metres.len() as f64
    );
    Ok(())
}
