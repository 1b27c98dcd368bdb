//! `rollator calibrate motion-noise`: the motion model's noise ([localizer.motion]) by maximum
//! likelihood from a recording with ground truth.

use super::toml_keys::{round_sig, set_keys};
use crate::cli::args::ConfigArg;
use anyhow::{anyhow, bail, Result};
use rollator::calibrate::motion_noise::{
    fit, to_array, windows, with_brakes, MotionNoiseFit, MotionNoiseOptions, PARAMETERS,
};
use rollator::config::MotionNoiseConfig;
use rollator::dataset::Dataset;
use rollator::eval::report::{
    odometry_source, resolve_odometry, walker_ground_truth, OdometrySource,
};
use rollator::localize::{velocity_deltas, Odometer, OdometryDelta};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct MotionNoiseArgs {
    /// A recording with odometry (encoders.txt or velocity.txt), rear-axle ground truth and,
    /// for the brake term, brakes.txt.
    #[arg(long)]
    pub dataset: PathBuf,
    #[command(flatten)]
    pub config: ConfigArg,
    /// Window length, s: the run is cut into windows this long, each compared with the truth.
    #[arg(long, default_value_t = 1.0)]
    pub window: f64,
    /// Update [localizer.motion] of this rollator.toml in place (comments kept).
    #[arg(long, value_name = "FILE")]
    pub write: Option<PathBuf>,
    /// Print the fit as JSON.
    #[arg(long)]
    pub json: bool,
}

/// The dataset's odometry as wheel increments, with the brake duty in force.
fn deltas(
    dataset: &Dataset,
    config: &rollator::config::LoadedConfig,
) -> Result<(Vec<OdometryDelta>, f64, f64)> {
    let (odometry, _) = resolve_odometry(dataset, &config.calibration)?;
    let mut out = match odometry_source(dataset) {
        Some(OdometrySource::Encoders) => {
            let mut odo = Odometer::new(odometry.clone());
            dataset
                .encoder_readings()
                .iter()
                .filter_map(|r| odo.update(r).ok().flatten())
                .collect()
        }
        Some(OdometrySource::Velocity) => {
            velocity_deltas(dataset.velocities(), odometry.track_m).deltas
        }
        None => bail!(
            "{}: has no odometry (encoders.txt or velocity.txt with at least 2 samples)",
            dataset.dir().display()
        ),
    };
    with_brakes(&mut out, dataset.brake_commands());
    let count = match odometry_source(dataset) {
        Some(OdometrySource::Encoders) => odometry
            .metres_per_count_left()
            .max(odometry.metres_per_count_right()),
        _ => 0.0,
    };
    Ok((out, odometry.track_m, count))
}

pub fn run(args: &MotionNoiseArgs) -> Result<()> {
    let (config, _) = args.config.load()?;
    let dataset = Dataset::open(&args.dataset)?;
    let name = dataset.dir().display().to_string();
    let truth = walker_ground_truth(&dataset)?;
    let (deltas, track, count) = deltas(&dataset, &config)?;
    let current = config.run.localizer.motion.clone();
    let fit_at = |window_s: f64| {
        let options = MotionNoiseOptions {
            window_s,
            metres_per_count: count,
            fallback: current.clone(),
            ..MotionNoiseOptions::default()
        };
        let (w, still) = windows(&deltas, truth, track, &options);
        fit(&w, still, &options, track, &name)
    };
    let result = fit_at(args.window)?;
    // The same fit on windows 4x longer: noise fits the same, bias grows with the window.
    let long = fit_at(4.0 * args.window).ok();
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "fit": result,
                "long_windows": long,
            }))?
        );
    } else {
        print_fit(&result, long.as_ref(), &current, &name);
        if args.write.is_none() {
            println!("\n[localizer.motion]");
            for p in &result.parameters {
                println!("{} = {:?}", p.name, round_sig(p.value));
            }
        }
    }
    if let Some(file) = &args.write {
        let values: Vec<(&str, f64)> = result
            .parameters
            .iter()
            .filter(|p| p.determined)
            .map(|p| (p.name, p.value))
            .collect();
        set_keys(file, &["localizer", "motion"], &values).map_err(|e| anyhow!("{e:#}"))?;
        if !args.json {
            println!(
                "wrote {} key(s) of [localizer.motion] to {}",
                values.len(),
                file.display()
            );
        }
    }
    Ok(())
}

fn print_fit(
    f: &MotionNoiseFit,
    long: Option<&MotionNoiseFit>,
    current: &MotionNoiseConfig,
    name: &str,
) {
    println!(
        "{name}: {} windows of {} s ({} still ones left out), {:.1} m travelled, {:.1} rad turned, {:.2} m braked (duty^2-weighted)",
        f.windows, f.window_s, f.still_windows, f.travel_m, f.turn_rad, f.braked_m
    );
    println!(
        "{:<22} {:>11} {:>10} {:>25} {:>11} {:>8} {:>11}",
        "parameter",
        "fitted",
        "sd",
        "95% interval (profile)",
        "configured",
        "ratio",
        format!("{}s windows", 4.0 * f.window_s)
    );
    let cur = to_array(current);
    for (k, p) in f.parameters.iter().enumerate() {
        let l = long.map_or("-".to_string(), |l| {
            format!("{:.3e}", l.parameters[k].value)
        });
        if !p.determined {
            println!(
                "{:<22} {:>11} {:>10} {:>25} {:>11.3e} {:>8} {:>11}",
                PARAMETERS[k],
                "-",
                "-",
                if k == 4 {
                    "no braking recorded"
                } else {
                    "no chord >= 0.2 m: longer --window"
                },
                cur[k],
                "-",
                l
            );
            continue;
        }
        println!(
            "{:<22} {:>11.3e} {:>10} {:>25} {:>11.3e} {:>8.2} {:>11}",
            p.name,
            p.value,
            p.sd.map_or("-".into(), |s| format!("{s:.2e}")),
            format!("[{:.3e}, {:.3e}]", p.lower, p.upper),
            cur[k],
            p.value / cur[k],
            l
        );
    }
    let b = &f.bias;
    println!(
        "mean error per window: x {:+.4} m, y {:+.4} m, heading {:+.4} rad; bias fit: travel scale {:+.2} %, heading {:+.4} rad/m, {:+.2} % of the turn, {:+.4} rad per braked m (right - left)",
        b.mean_error[0], b.mean_error[1], b.mean_error[2], 100.0 * b.travel_scale, b.heading_per_m, 100.0 * b.heading_per_rad, b.heading_per_braked_m
    );
    if f.bias_dominates() {
        println!(
            "warning: the odometry's bias explains {:.0} % of the errors: the fitted variances absorb a calibration error (wheel diameters, track) and grow with the window; calibrate the odometry first",
            100.0 * b.explained
        );
    } else if f.bias_significant() {
        println!(
            "the bias is significant (chi-square {:.0} on 4 degrees of freedom) but explains only {:.0} % of the errors: the fit is mostly noise",
            b.chi2,
            100.0 * b.explained
        );
    } else {
        println!(
            "no significant bias (chi-square {:.1} on 4 degrees of freedom): the fit is noise",
            b.chi2
        );
    }
}
