//! `rollator calibrate damping DATASET...`: D, D_phi and the Coulomb friction from coast-downs
//! (pushes and spins released with the brakes off), per trial and pooled, with 95% intervals.
//! `--simulate-into DIR` first records simulated coast-downs to try it on.

use anyhow::{anyhow, bail, Context, Result};
use rollator::calibrate::damping::{
    analyse, CoastDownRecording, CoastFit, CoastMotion, DampingReport, DampingSetup, Estimate,
    PooledFit, SegmentOptions, WheelTrace,
};
use rollator::config::{
    load_toml, parse_toml, BrakeCalibration, Calibration, EncoderCalibration, OdometryCalibration,
    WalkerCalibration,
};
use rollator::dataset::{Dataset, DatasetConfig, DatasetWriter, WriterOptions};
use rollator::runs::calibration::{floor_by_name, simulate_coast_downs, SimTrial};
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct DampingArgs {
    /// Recorded datasets (directories with encoders.txt), each holding one or more pushes or
    /// spins released with the brakes off.
    pub datasets: Vec<PathBuf>,
    /// Calibration directory with walker.toml, encoders.toml and brakes.toml (default: the
    /// shipped calibration). A dataset's own [odometry] or calibration directory converts its counts.
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Mass (kg) instead of walker.toml's.
    #[arg(long)]
    pub mass: Option<f64>,
    /// Moment of inertia (kg m^2) instead of walker.toml's.
    #[arg(long)]
    pub inertia: Option<f64>,
    /// A coast-down as FROM:TO seconds on the recording's clock, instead of finding them
    /// automatically (repeatable; applies to every dataset given).
    #[arg(long = "window", value_parser = parse_window)]
    pub windows: Vec<(f64, f64)>,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Update the [damping] section of this walker.toml (other keys and comments are kept).
    #[arg(long)]
    pub write: Option<PathBuf>,
    /// First write simulated coast-downs (DIR/pushes, DIR/spins) with the calibration's walker,
    /// then analyse them (with any datasets given).
    #[arg(long)]
    pub simulate_into: Option<PathBuf>,
    /// Seed of the simulated pushes.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The simulated walker's true D (N s/m); default walker.toml's.
    #[arg(long)]
    pub sim_linear_damping: Option<f64>,
    /// The simulated walker's true D_phi (N m s/rad); default walker.toml's.
    #[arg(long)]
    pub sim_angular_damping: Option<f64>,
    /// The simulated walker's true rolling friction (N); default walker.toml's.
    #[arg(long)]
    pub sim_rolling_friction: Option<f64>,
    /// The simulated floor: `clean` (wheels creep slightly under brake force, as on a real
    /// floor), `dusty` (more creep) or `ideal` (no creep).
    #[arg(long, default_value = "clean")]
    pub sim_floor: String,
    /// Replace simulated datasets already in --simulate-into.
    #[arg(long)]
    pub overwrite: bool,
}

pub(crate) fn parse_window(s: &str) -> std::result::Result<(f64, f64), String> {
    let (a, b) = s
        .split_once(':')
        .ok_or_else(|| format!("`{s}`: expected FROM:TO in seconds"))?;
    let a: f64 = a
        .trim()
        .parse()
        .map_err(|_| format!("`{a}` is not a number"))?;
    let b: f64 = b
        .trim()
        .parse()
        .map_err(|_| format!("`{b}` is not a number"))?;
    if !(a.is_finite() && b.is_finite() && b > a) {
        return Err(format!("`{s}`: TO must be later than FROM"));
    }
    Ok((a, b))
}

/// walker.toml, encoders.toml, brakes.toml from a directory, or the shipped ones.
pub(crate) fn load_calibration(
    dir: Option<&Path>,
) -> Result<(
    WalkerCalibration,
    EncoderCalibration,
    BrakeCalibration,
    String,
)> {
    match dir {
        None => {
            let c = Calibration::builtin();
            Ok((
                c.walker,
                c.encoders,
                c.brakes,
                "the shipped calibration".into(),
            ))
        }
        Some(d) => {
            if !d.is_dir() {
                bail!("{}: calibration directory not found", d.display());
            }
            Ok((
                load_toml(&d.join("walker.toml"))?,
                load_toml(&d.join("encoders.toml"))?,
                load_toml(&d.join("brakes.toml"))?,
                d.display().to_string(),
            ))
        }
    }
}

/// A dataset's wheel travel, its counts converted by its own calibration where it has one.
pub(crate) fn dataset_trace(
    dir: &Path,
    walker: &WalkerCalibration,
    encoders: &EncoderCalibration,
) -> Result<WheelTrace> {
    if !dir.exists() {
        bail!("{}: dataset not found", dir.display());
    }
    let ds = Dataset::open(dir)?;
    let odo = if let Some(o) = &ds.config().odometry {
        o.clone()
    } else if let Some(c) = ds.calibration_dir() {
        let w: WalkerCalibration = load_toml(&c.join("walker.toml"))?;
        let e: EncoderCalibration = load_toml(&c.join("encoders.toml"))?;
        OdometryCalibration::from_walker(&w, &e)
    } else {
        OdometryCalibration::from_walker(walker, encoders)
    };
    let label = dir.display().to_string();
    if ds.encoder_readings().is_empty() {
        bail!("{}: no encoders.txt (or it is empty)", dir.display());
    }
    Ok(WheelTrace::from_readings(
        &label,
        ds.encoder_readings(),
        &odo,
    )?)
}

/// Writes one simulated dataset of encoder readings and brake commands.
// One call site per simulator; a struct for these would only rename them.
#[allow(clippy::too_many_arguments)]
pub(crate) fn write_sim_dataset(
    dir: &Path,
    name: &str,
    notes: &str,
    simulation: toml::Value,
    walker: &WalkerCalibration,
    encoders: &EncoderCalibration,
    readings: &[rollator::sensors::EncoderReading],
    commands: &[rollator::sensors::BrakeCommand],
    overwrite: bool,
) -> Result<()> {
    let config = DatasetConfig {
        name: name.into(),
        notes: notes.into(),
        odometry: Some(OdometryCalibration::from_walker(walker, encoders)),
        simulation: Some(simulation),
        ..DatasetConfig::default()
    };
    let mut w = DatasetWriter::create_with(dir, &config, WriterOptions { overwrite })?;
    for r in readings {
        w.write_encoder(r)?;
    }
    for c in commands {
        w.write_brake(c)?;
    }
    w.finish()?;
    Ok(())
}

fn simulate(
    args: &DampingArgs,
    walker: &WalkerCalibration,
    encoders: &EncoderCalibration,
    brakes: &BrakeCalibration,
    dir: &Path,
) -> Result<Vec<PathBuf>> {
    let mut truth = walker.clone();
    if let Some(d) = args.sim_linear_damping {
        truth.damping.linear_n_s_per_m = d;
    }
    if let Some(d) = args.sim_angular_damping {
        truth.damping.angular_n_m_s_per_rad = d;
    }
    if let Some(f) = args.sim_rolling_friction {
        truth.damping.rolling_friction_n = f;
    }
    let push = |v: f64| SimTrial {
        motion: CoastMotion::Translation,
        speed: v,
    };
    let spin = |w: f64| SimTrial {
        motion: CoastMotion::Rotation,
        speed: w,
    };
    let sets = [
        (
            "pushes",
            vec![
                push(1.0),
                push(1.2),
                push(0.8),
                push(1.1),
                push(0.9),
                push(-0.8),
            ],
            0u64,
        ),
        (
            "spins",
            vec![
                spin(2.0),
                spin(-2.0),
                spin(1.5),
                spin(-1.5),
                spin(2.5),
                spin(-2.5),
            ],
            1,
        ),
    ];
    let floor = floor_by_name(&args.sim_floor).ok_or_else(|| {
        anyhow!(
            "--sim-floor: expected ideal, clean or dusty, found `{}`",
            args.sim_floor
        )
    })?;
    let mut out = Vec::new();
    for (name, trials, k) in sets {
        let seed = args.seed.wrapping_mul(2).wrapping_add(k);
        let (readings, commands) =
            simulate_coast_downs(&truth, brakes, encoders, floor, &trials, seed)?;
        let mut sim = toml::map::Map::new();
        sim.insert(
            "generator".into(),
            "rollator calibrate damping --simulate-into".into(),
        );
        sim.insert("seed".into(), toml::Value::Integer(seed as i64));
        sim.insert("floor".into(), args.sim_floor.clone().into());
        sim.insert(
            "linear_n_s_per_m".into(),
            truth.damping.linear_n_s_per_m.into(),
        );
        sim.insert(
            "angular_n_m_s_per_rad".into(),
            truth.damping.angular_n_m_s_per_rad.into(),
        );
        sim.insert(
            "rolling_friction_n".into(),
            truth.damping.rolling_friction_n.into(),
        );
        sim.insert("mass_kg".into(), truth.mass.mass_kg.into());
        sim.insert("inertia_kg_m2".into(), truth.mass.inertia_kg_m2.into());
        let path = dir.join(name);
        write_sim_dataset(
            &path,
            &format!("simulated {name}"),
            "coast-downs released with the brakes at 0 duty (WalkerSim + EncoderSim)",
            toml::Value::Table(sim),
            &truth,
            encoders,
            &readings,
            &commands,
            args.overwrite,
        )?;
        eprintln!(
            "wrote {} ({} {name}, {} encoder readings)",
            path.display(),
            trials.len(),
            readings.len()
        );
        out.push(path);
    }
    Ok(out)
}

pub fn run(args: &DampingArgs) -> Result<()> {
    let (walker, encoders, brakes, source) = load_calibration(args.calibration.as_deref())?;
    let mut datasets = args.datasets.clone();
    if let Some(dir) = &args.simulate_into {
        datasets.extend(simulate(args, &walker, &encoders, &brakes, dir)?);
    }
    if datasets.is_empty() {
        bail!("no datasets given (pass dataset directories, or --simulate-into DIR to make some)");
    }
    let mut recordings = Vec::new();
    for d in &datasets {
        recordings.push(CoastDownRecording {
            label: d.display().to_string(),
            trace: dataset_trace(d, &walker, &encoders)?,
            windows: args.windows.clone(),
        });
    }
    let setup = DampingSetup {
        mass_kg: args.mass.unwrap_or(walker.mass.mass_kg),
        inertia_kg_m2: args.inertia.unwrap_or(walker.mass.inertia_kg_m2),
        brake_lever_m: walker.handles.brake_lever_m,
        brake_drag_n: 2.0 * brakes.drag_torque_n_m() / walker.rear_wheel_radius_m(),
    };
    let report = analyse(&recordings, &setup, &SegmentOptions::default())?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_report(&report, &source);
    }
    let lines = toml_lines(&report);
    if !args.json {
        if lines.is_empty() {
            println!("\nNothing identified well enough to put into walker.toml.");
        } else {
            println!("\nFor walker.toml:\n[damping]");
            for (k, v, c) in &lines {
                println!("{k} = {v:.3}    # {c}");
            }
        }
    }
    if let Some(path) = &args.write {
        if lines.is_empty() {
            bail!("nothing identified: {} left unchanged", path.display());
        }
        update_walker_toml(path, &lines)?;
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

fn print_trial(f: &CoastFit) {
    let (du, cu) = match f.segment.motion {
        CoastMotion::Translation => ("N s/m", "N"),
        CoastMotion::Rotation => ("N m s/rad", "N m"),
    };
    println!("  {}", f.label);
    println!(
        "    start speed {:.3}, {} samples, rms residual {:.2e}, condition {:.1e}: {}",
        f.initial_speed.value, f.samples, f.rms_residual, f.condition, f.verdict
    );
    if f.identified {
        println!(
            "    decay rate {} 1/s   damping {} {du}   Coulomb {} {cu}",
            ci(&f.decay_rate),
            ci(&f.damping),
            ci(&f.coulomb)
        );
    } else if let Some(c) = &f.coulomb_only {
        println!(
            "    Coulomb only: deceleration {} , force {} {cu}; damping below {}",
            ci(&c.deceleration),
            ci(&c.coulomb),
            c.damping_upper_bound
                .map(|u| format!("{u:.3} {du} (95%)"))
                .unwrap_or_else(|| "(no bound)".into())
        );
    }
}

fn print_pooled(p: &PooledFit, name: &str, du: &str, cu: &str) {
    println!(
        "  {name}: {} trials pooled ({} samples), condition {:.1e}",
        p.trials, p.samples, p.condition
    );
    if p.identified {
        println!("    decay rate {} 1/s", ci(&p.decay_rate));
        println!("    damping    {} {du}", ci(&p.damping));
        println!("    Coulomb    {} {cu}", ci(&p.coulomb));
    } else {
        println!(
            "    the viscous term is NOT identified (friction dominates; the decay is linear)"
        );
        if let Some(c) = &p.coulomb_only {
            println!(
                "    Coulomb only: deceleration {}, force {} {cu}",
                ci(&c.deceleration),
                ci(&c.coulomb)
            );
            if let Some(u) = c.damping_upper_bound {
                println!("    damping below {u:.3} {du} (upper 95% limit)");
            }
        }
    }
    if let Some(s) = &p.per_trial_damping {
        if s.n > 1 {
            println!(
                "    per trial: damping mean {:.3}, sd {:.3}, 95% CI of the mean [{:.3}, {:.3}] {du}",
                s.mean, s.sd, s.ci95.0, s.ci95.1
            );
        }
    }
}

fn print_report(r: &DampingReport, source: &str) {
    println!(
        "Coast-downs: mass {} kg, inertia {} kg m^2, r_b {} m ({source}); brake drag at the floor {:.3} N",
        r.mass_kg, r.inertia_kg_m2, r.brake_lever_m, r.brake_drag_n
    );
    println!("Per trial (95% confidence intervals):");
    for f in &r.trials {
        print_trial(f);
    }
    for s in &r.skipped {
        println!("  skipped {s}");
    }
    println!("Pooled:");
    if let Some(p) = &r.translation {
        print_pooled(p, "pushes (D, F_c)", "N s/m", "N");
        if let Some(rf) = r.rolling_friction_n() {
            println!(
                "    rolling friction without the brakes' drag: {} N",
                ci(&rf)
            );
        }
    }
    if let Some(p) = &r.rotation {
        print_pooled(p, "spins (D_phi, T_c)", "N m s/rad", "N m");
        println!(
            "    T_c / r_b = {:.3} N (compare with the pushes' F_c)",
            p.coulomb.value / r.brake_lever_m
        );
    }
}

/// The [damping] values the report supports, with a comment each.
fn toml_lines(r: &DampingReport) -> Vec<(&'static str, f64, String)> {
    let mut v = Vec::new();
    if let Some(p) = &r.translation {
        if p.identified {
            v.push((
                "linear_n_s_per_m",
                p.damping.value,
                format!(
                    "coast-downs, 95% CI [{:.3}, {:.3}]",
                    p.damping.ci95.0, p.damping.ci95.1
                ),
            ));
        }
        if let Some(rf) = r.rolling_friction_n() {
            v.push((
                "rolling_friction_n",
                rf.value,
                format!(
                    "coast-downs, brake drag removed, 95% CI [{:.3}, {:.3}]",
                    rf.ci95.0, rf.ci95.1
                ),
            ));
        }
    }
    if let Some(p) = &r.rotation {
        if p.identified {
            v.push((
                "angular_n_m_s_per_rad",
                p.damping.value,
                format!(
                    "coast-down spins, 95% CI [{:.3}, {:.3}]",
                    p.damping.ci95.0, p.damping.ci95.1
                ),
            ));
        }
    }
    v
}

/// Replaces (or adds) keys in the [damping] table, keeping everything else of the file.
pub(crate) fn update_damping_text(text: &str, values: &[(&str, f64, String)]) -> String {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let header = lines.iter().position(|l| l.trim() == "[damping]");
    let header = match header {
        Some(h) => h,
        None => {
            lines.push(String::new());
            lines.push("[damping]".into());
            lines.len() - 1
        }
    };
    let end = lines
        .iter()
        .enumerate()
        .skip(header + 1)
        .find(|(_, l)| l.trim_start().starts_with('['))
        .map(|(i, _)| i)
        .unwrap_or(lines.len());
    let mut insert_at = end;
    // Insert before trailing blank lines of the section.
    while insert_at > header + 1 && lines[insert_at - 1].trim().is_empty() {
        insert_at -= 1;
    }
    for (key, value, comment) in values {
        let found = (header + 1..end).find(|&i| {
            lines[i]
                .split_once('=')
                .is_some_and(|(k, _)| k.trim() == *key && !lines[i].trim_start().starts_with('#'))
        });
        match found {
            Some(i) => {
                let old_comment = lines[i].split_once('#').map(|(_, c)| c.trim().to_string());
                let note = match old_comment {
                    Some(c) if !c.is_empty() => format!("{comment}; was: {c}"),
                    _ => comment.clone(),
                };
                lines[i] = format!("{key} = {value:.3}    # {note}");
            }
            None => {
                lines.insert(insert_at, format!("{key} = {value:.3}    # {comment}"));
                insert_at += 1;
            }
        }
    }
    let mut s = lines.join("\n");
    s.push('\n');
    s
}

fn update_walker_toml(path: &Path, values: &[(&str, f64, String)]) -> Result<()> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let new = update_damping_text(&text, values);
    parse_toml::<WalkerCalibration>(path, &new)
        .map_err(|e| anyhow!("the updated file would not be valid: {e}"))?;
    let tmp = path.with_extension("toml.part");
    std::fs::write(&tmp, &new).with_context(|| format!("{}: cannot write", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("{}: cannot replace", path.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_damping_section_is_updated_in_place() {
        let text = "[mass]\nmass_kg = 31.5\n\n[damping]\n# note\nangular_n_m_s_per_rad = 2.73  # thesis\nlinear_n_s_per_m = 4.0\n\n[handles]\nalpha = 0.7\n";
        let out = update_damping_text(
            text,
            &[
                ("angular_n_m_s_per_rad", 2.5, "fit".into()),
                ("rolling_friction_n", 4.4, "fit".into()),
            ],
        );
        assert!(
            out.contains("angular_n_m_s_per_rad = 2.500    # fit; was: thesis"),
            "{out}"
        );
        assert!(
            out.contains("linear_n_s_per_m = 4.0\nrolling_friction_n = 4.400"),
            "{out}"
        );
        assert!(out.contains("# note") && out.contains("[handles]\nalpha = 0.7"));
        let none = update_damping_text(
            "[mass]\nmass_kg = 1.0\n",
            &[("linear_n_s_per_m", 1.0, "x".into())],
        );
        assert!(
            none.contains("[damping]\nlinear_n_s_per_m = 1.000"),
            "{none}"
        );
        assert!(
            parse_window("1:2").is_ok()
                && parse_window("2:1").is_err()
                && parse_window("x").is_err()
        );
    }
}
