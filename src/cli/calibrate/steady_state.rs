//! `rollator calibrate steady-state --runs runs.toml`: D, the rolling resistance and D_phi from
//! driven runs at known constant force and brake settings (eqs. 5.7/5.9 corrected).
//! `--simulate-into DIR` first records simulated runs and their runs.toml.

use super::damping::{dataset_trace, load_calibration, update_damping_text, write_sim_dataset};
use anyhow::{anyhow, bail, Context, Result};
use rollator::calibrate::damping::Estimate;
use rollator::calibrate::steady_state::{
    fit_steady_state, steady_speeds, RunList, RunSpec, SteadyGeometry, SteadyReport,
};
use rollator::config::{parse_toml, WalkerCalibration};
use rollator::runs::calibration::{floor_by_name, simulate_driven_run};
use rollator::sim::AppliedHandleForces;
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct SteadyStateArgs {
    /// The run list: `[[run]]` tables with `dataset`, `force_n` (or `left_force_n` and
    /// `right_force_n`), `left_pwm`/`left_torque_n_m`, `right_pwm`/`right_torque_n_m`, optional
    /// `window_s = [from, to]` (see docs/CALIBRATION.md).
    #[arg(long)]
    pub runs: Option<PathBuf>,
    /// Calibration directory with walker.toml, encoders.toml, brakes.toml (default: shipped).
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Fix the rolling resistance (N, brakes' drag excluded) instead of fitting it.
    #[arg(long)]
    pub rolling_friction: Option<f64>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Update the [damping] section of this walker.toml.
    #[arg(long)]
    pub write: Option<PathBuf>,
    /// First write simulated driven runs and DIR/runs.toml (used when --runs is not given).
    #[arg(long)]
    pub simulate_into: Option<PathBuf>,
    /// Seed of the simulated force ripple.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Length of each simulated run (s).
    #[arg(long, default_value_t = 20.0)]
    pub sim_duration: f64,
    /// The simulated floor: `clean` (wheels creep slightly under brake force, as on a real
    /// floor), `dusty` (more creep) or `ideal` (no creep).
    #[arg(long, default_value = "clean")]
    pub sim_floor: String,
    /// Replace simulated datasets already in --simulate-into.
    #[arg(long)]
    pub overwrite: bool,
}

/// The simulated programme: total force (N) and brake PWM left, right.
const SIM_RUNS: [(f64, u32, u32); 6] = [
    (10.0, 0, 0),
    (12.0, 0, 0),
    (14.0, 26, 0),
    (14.0, 0, 26),
    (16.0, 38, 0),
    (16.0, 0, 38),
];

fn simulate(args: &SteadyStateArgs, dir: &Path) -> Result<PathBuf> {
    let (walker, encoders, brakes, _) = load_calibration(args.calibration.as_deref())?;
    if !(args.sim_duration.is_finite() && args.sim_duration >= 5.0) {
        bail!("--sim-duration must be at least 5 s");
    }
    let floor = floor_by_name(&args.sim_floor).ok_or_else(|| {
        anyhow!(
            "--sim-floor: expected ideal, clean or dusty, found `{}`",
            args.sim_floor
        )
    })?;
    let mut list = RunList { run: Vec::new() };
    for (i, &(force, lp, rp)) in SIM_RUNS.iter().enumerate() {
        let seed = args.seed.wrapping_mul(16).wrapping_add(i as u64);
        let steps = brakes.pwm_steps as f64;
        let (readings, commands) = simulate_driven_run(
            &walker,
            &brakes,
            &encoders,
            floor,
            AppliedHandleForces::both(0.5 * force),
            lp as f64 / steps,
            rp as f64 / steps,
            args.sim_duration,
            seed,
        )?;
        let name = format!("run{:02}-{force:.0}n-l{lp}-r{rp}", i + 1);
        let mut sim = toml::map::Map::new();
        sim.insert(
            "generator".into(),
            "rollator calibrate steady-state --simulate-into".into(),
        );
        sim.insert("seed".into(), toml::Value::Integer(seed as i64));
        sim.insert("force_n".into(), force.into());
        sim.insert("floor".into(), args.sim_floor.clone().into());
        sim.insert(
            "linear_n_s_per_m".into(),
            walker.damping.linear_n_s_per_m.into(),
        );
        sim.insert(
            "angular_n_m_s_per_rad".into(),
            walker.damping.angular_n_m_s_per_rad.into(),
        );
        sim.insert(
            "rolling_friction_n".into(),
            walker.damping.rolling_friction_n.into(),
        );
        write_sim_dataset(
            &dir.join(&name),
            &name,
            "driven run at constant force and brake PWM (WalkerSim + EncoderSim)",
            toml::Value::Table(sim),
            &walker,
            &encoders,
            &readings,
            &commands,
            args.overwrite,
        )?;
        list.run.push(RunSpec {
            dataset: PathBuf::from(&name),
            force_n: Some(force),
            left_force_n: None,
            right_force_n: None,
            left_pwm: Some(lp),
            right_pwm: Some(rp),
            left_torque_n_m: None,
            right_torque_n_m: None,
            window_s: None,
            notes: None,
        });
    }
    let path = dir.join("runs.toml");
    let text = format!(
        "# Simulated driven runs (rollator calibrate steady-state --simulate-into, seed {}).\n\
         # force_n: the drive's total forward force, split equally between the handles;\n\
         # left_pwm/right_pwm: brake PWM, converted to torque by brakes.toml.\n{}",
        args.seed,
        toml::to_string(&list)?
    );
    std::fs::write(&path, text).with_context(|| format!("{}: cannot write", path.display()))?;
    eprintln!("wrote {} runs and {}", SIM_RUNS.len(), path.display());
    Ok(path)
}

pub fn run(args: &SteadyStateArgs) -> Result<()> {
    let runs_file = match (&args.runs, &args.simulate_into) {
        (Some(r), None) => r.clone(),
        (None, Some(dir)) => simulate(args, dir)?,
        (Some(_), Some(_)) => bail!("give --runs or --simulate-into, not both"),
        (None, None) => bail!("give the run list (--runs runs.toml) or --simulate-into DIR"),
    };
    let (walker, encoders, brakes, source) = load_calibration(args.calibration.as_deref())?;
    let text = std::fs::read_to_string(&runs_file)
        .with_context(|| format!("{}: cannot read the run list", runs_file.display()))?;
    let list = RunList::parse(&runs_file, &text)?;
    let base = runs_file.parent().unwrap_or(Path::new("."));
    let geometry = SteadyGeometry {
        brake_lever_m: walker.handles.brake_lever_m,
        alpha: walker.handles.alpha,
        wheel_radius_m: walker.rear_wheel_radius_m(),
    };
    let track = 2.0 * walker.handles.brake_lever_m;
    let mut runs = Vec::new();
    for (i, spec) in list.run.iter().enumerate() {
        let forces = spec.forces(&runs_file, &text, i, &brakes)?;
        let dir = base.join(&spec.dataset);
        let trace = dataset_trace(&dir, &walker, &encoders)
            .with_context(|| format!("{}: run[{i}]", runs_file.display()))?;
        let label = spec.dataset.display().to_string();
        let speeds = steady_speeds(&label, &trace, track, spec.window_s.map(|w| (w[0], w[1])))?;
        runs.push((label, forces, speeds));
    }
    if let Some(f) = args.rolling_friction {
        if !(f.is_finite() && f >= 0.0) {
            bail!("--rolling-friction must be >= 0");
        }
    }
    // The fit's rolling resistance includes nothing of the brakes: their drag is in F_b.
    let report = fit_steady_state(&runs, &geometry, args.rolling_friction)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_report(&report, &source);
    }
    let lines = toml_lines(&report);
    if !args.json && !lines.is_empty() {
        println!("\nFor walker.toml:\n[damping]");
        for (k, v, c) in &lines {
            println!("{k} = {v:.3}    # {c}");
        }
    }
    if let Some(path) = &args.write {
        let old = std::fs::read_to_string(path)
            .with_context(|| format!("{}: cannot read", path.display()))?;
        let new = update_damping_text(&old, &lines);
        parse_toml::<WalkerCalibration>(path, &new)
            .map_err(|e| anyhow!("the updated file would not be valid: {e}"))?;
        std::fs::write(path, new).with_context(|| format!("{}: cannot write", path.display()))?;
        eprintln!("updated [damping] in {}", path.display());
    }
    Ok(())
}

fn ci(e: &Estimate) -> String {
    if e.std.is_finite() {
        format!("{:.3} [{:.3}, {:.3}]", e.value, e.ci95.0, e.ci95.1)
    } else {
        format!("{:.3} [undetermined]", e.value)
    }
}

fn print_report(r: &SteadyReport, source: &str) {
    println!(
        "Driven steady state: r_b {} m, alpha {}, wheel radius {} m ({source})",
        r.geometry.brake_lever_m, r.geometry.alpha, r.geometry.wheel_radius_m
    );
    println!(
        "  {:<28} {:>7} {:>7} {:>7} {:>7} {:>8} {:>8} {:>17} {:>17} {:>7} {:>8}",
        "run",
        "F_L N",
        "F_R N",
        "F_bL N",
        "F_bR N",
        "net N",
        "M N m",
        "v m/s [95%]",
        "omega rad/s [95%]",
        "v fit",
        "w fit"
    );
    for run in &r.runs {
        let s = &run.speeds;
        println!(
            "  {:<28} {:>7.2} {:>7.2} {:>7.2} {:>7.2} {:>8.2} {:>8.3} {:>7.4} +-{:>7.4} {:>7.4} +-{:>7.4} {:>7.4} {:>8}",
            run.label,
            run.forces.left_force_n,
            run.forces.right_force_n,
            run.left_brake_force_n,
            run.right_brake_force_n,
            run.net_force_n,
            run.moment_n_m,
            s.v_m_per_s.value,
            s.v_m_per_s.ci95.1 - s.v_m_per_s.value,
            s.omega_rad_per_s.value,
            s.omega_rad_per_s.ci95.1 - s.omega_rad_per_s.value,
            run.predicted_v_m_per_s,
            run.predicted_omega_rad_per_s
                .map(|w| format!("{w:.4}"))
                .unwrap_or_else(|| "-".into()),
        );
    }
    println!(
        "  D       = {} N s/m ({:?})",
        ci(&r.linear_damping),
        r.linear_status
    );
    if r.rolling_fitted {
        println!(
            "  F_roll  = {} N (brakes' drag excluded)",
            ci(&r.rolling_friction)
        );
    } else {
        println!("  F_roll  = {:.3} N (fixed)", r.rolling_friction.value);
    }
    match (&r.angular_damping, &r.angular_status) {
        (Some(a), Some(s)) => println!("  D_phi   = {} N m s/rad ({s:?})", ci(a)),
        _ => println!("  D_phi   = not determined"),
    }
    for n in &r.notes {
        println!("  note: {n}");
    }
}

fn toml_lines(r: &SteadyReport) -> Vec<(&'static str, f64, String)> {
    use rollator::calibrate::lm::FitStatus;
    let mut v = Vec::new();
    let c = |e: &Estimate| {
        format!(
            "driven steady state, 95% CI [{:.3}, {:.3}]",
            e.ci95.0, e.ci95.1
        )
    };
    if r.linear_status == FitStatus::Converged {
        v.push((
            "linear_n_s_per_m",
            r.linear_damping.value,
            c(&r.linear_damping),
        ));
        if r.rolling_fitted {
            v.push((
                "rolling_friction_n",
                r.rolling_friction.value,
                c(&r.rolling_friction),
            ));
        }
    }
    if let (Some(a), Some(FitStatus::Converged)) = (&r.angular_damping, &r.angular_status) {
        v.push(("angular_n_m_s_per_rad", a.value, c(a)));
    }
    v
}
