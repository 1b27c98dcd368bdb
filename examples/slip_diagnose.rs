//! Where the scan-matched motion beats the encoders and where it loses: one Sweep B walk (open
//! loop braking on dead reckoning, dusty floor, 180 s, the sweep's trial settings) with scan
//! matching as a shadow; per frame, each source's increment error against the true motion, split
//! by whether a brake was on: the heading error's sum (what accumulates) and spread, and how it
//! scales with the true turn; the frames where the match did worst; both RMS position errors.
//!
//!     cargo run --release --example slip_diagnose -- SEED [DECIMATION]

use rollator::config::{ControllerKind, LoadedConfig, LocalizerKind};
use rollator::geometry::{angle_diff, Pose2};
use rollator::progress::Silent;
use rollator::runs::closed_loop::{fast_trial_settings, run_closed_loop_with_shadows, TrackPoint};
use rollator::sim::simulator::{Floor, SimSettings};
use rollator::sim::user::UserProfile;

#[derive(Default, Debug)]
struct Sum {
    n: usize,
    heading_bias: f64,
    heading_sq: f64,
    lateral_sq: f64,
    forward_sq: f64,
    true_rot: f64,
    true_abs_rot: f64,
    err_times_rot: f64,
    rot_sq: f64,
}

fn err(a0: &Pose2, a1: &Pose2, t0: &Pose2, t1: &Pose2) -> (f64, f64, f64) {
    let da = a0.inverse() * *a1;
    let dt = t0.inverse() * *t1;
    (da.x - dt.x, da.y - dt.y, angle_diff(da.heading, dt.heading))
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seed: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(18);
    let dec: u32 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(4);
    let loaded = LoadedConfig::builtin();
    let mut settings = SimSettings::new(
        "obstacle-course",
        Floor::Dusty,
        UserProfile::impaired(),
        seed,
        180.0,
    );
    let mut config = loaded.run.clone();
    config.control.controller = ControllerKind::OpenLoop;
    config.localizer.kind = LocalizerKind::DeadReckoning;
    config.seed = seed;
    fast_trial_settings(&mut settings, &mut config);
    settings.depth_decimation = dec;
    config.perception.decimation = dec;
    let mut calibration = loaded.calibration.clone();
    calibration.tags = None;
    let run = run_closed_loop_with_shadows(
        settings,
        &config,
        &calibration,
        None,
        &[LocalizerKind::ScanMatching],
        &Silent,
    )
    .expect("run");
    let dr: &[TrackPoint] = &run.track;
    let sm: &[TrackPoint] = &run.shadows[0].track;
    let mut sums = [
        [Sum::default(), Sum::default()],
        [Sum::default(), Sum::default()],
    ];
    let mut worst: Vec<(f64, usize, bool, f64)> = Vec::new();
    for k in 1..dr.len().min(sm.len()) {
        let braked = dr[k - 1].command.left > 0.0 || dr[k - 1].command.right > 0.0;
        let t0 = &dr[k - 1].truth;
        let t1 = &dr[k].truth;
        for (i, track) in [dr, sm].iter().enumerate() {
            let (f, l, h) = err(&track[k - 1].estimate, &track[k].estimate, t0, t1);
            let s = &mut sums[i][braked as usize];
            s.n += 1;
            s.heading_bias += h;
            s.heading_sq += h * h;
            s.lateral_sq += l * l;
            s.forward_sq += f * f;
            let tr = angle_diff(t1.heading, t0.heading);
            s.true_rot += tr;
            s.true_abs_rot += tr.abs();
            s.err_times_rot += h * tr;
            s.rot_sq += tr * tr;
            if i == 1 {
                let (_, _, hd) = err(&dr[k - 1].estimate, &dr[k].estimate, t0, t1);
                worst.push((h.abs() - hd.abs(), k, braked, dr[k].t));
            }
        }
    }
    for (i, name) in ["dead reckoning", "scan matching"].iter().enumerate() {
        for (b, label) in ["unbraked", "braked"].iter().enumerate() {
            let s = &sums[i][b];
            println!(
                "{name:15} {label:9} n {:5}  heading bias {:+.4} rad  rms {:.5} rad  sum sq {:.5}  lateral rms {:.4} m  forward rms {:.4} m",
                s.n,
                s.heading_bias,
                (s.heading_sq / s.n.max(1) as f64).sqrt(),
                s.heading_sq,
                (s.lateral_sq / s.n.max(1) as f64).sqrt(),
                (s.forward_sq / s.n.max(1) as f64).sqrt(),
            );
            println!(
                "    true rotation {:+.3} rad, |rotation| {:.3} rad, error/rotation slope {:+.4}",
                s.true_rot,
                s.true_abs_rot,
                s.err_times_rot / s.rot_sq.max(1e-12)
            );
        }
    }
    worst.sort_by(|a, b| b.0.total_cmp(&a.0));
    println!("frames where the scan match's heading error most exceeds the encoders':");
    for w in worst.iter().take(15) {
        println!(
            "  frame {} t {:.2} braked {} excess {:.4} rad",
            w.1, w.3, w.2, w.0
        );
    }
    let end = |t: &[TrackPoint]| {
        let p = t.last().unwrap();
        (
            (p.estimate.x - p.truth.x).hypot(p.estimate.y - p.truth.y),
            angle_diff(p.estimate.heading, p.truth.heading),
        )
    };
    let rms = |t: &[TrackPoint]| {
        let s: f64 = t
            .iter()
            .map(|p| (p.estimate.translation() - p.truth.translation()).norm_squared())
            .sum();
        (s / t.len().max(1) as f64).sqrt()
    };
    println!("final error dr {:?} sm {:?}", end(dr), end(sm));
    println!(
        "RMS dr {:.3} sm {:.3} ratio {:.2}",
        rms(dr),
        rms(sm),
        rms(sm) / rms(dr)
    );
}
