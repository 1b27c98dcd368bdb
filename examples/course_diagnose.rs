//! One obstacle-course trial, its contacts and what the brakes did in the 3 s before each:
//! `cargo run --release --example course_diagnose -- WORLD CLASS SEED CONTROLLER [track]`
//! (e.g. `thesis-course middle 6 predictive`). For finding why a braking law causes a collision:
//! each line is a frame's true pose, the duties sent and, for the predictive law, why it chose them.

use rollator::config::{ControllerKind, LoadedConfig};
use rollator::experiment::{run_trial_whole, Trial};
use rollator::sim::population::{ComplianceClass, Population};
use rollator::sim::simulator::Floor;
use std::io::Write;

fn main() -> anyhow::Result<()> {
    // Piped into `head`, the reader may close early: that ends the output, not in a panic.
    match diagnose(&mut std::io::stdout().lock()) {
        Err(e)
            if e.downcast_ref::<std::io::Error>().map(std::io::Error::kind)
                == Some(std::io::ErrorKind::BrokenPipe) =>
        {
            Ok(())
        }
        other => other,
    }
}

fn diagnose(out: &mut impl Write) -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, d: &str| args.get(i).cloned().unwrap_or_else(|| d.to_string());
    let world = arg(0, "thesis-course");
    let class = match arg(1, "middle").as_str() {
        "low" => ComplianceClass::Low,
        "middle" => ComplianceClass::Middle,
        "high" => ComplianceClass::High,
        other => anyhow::bail!("class {other:?}: expected low, middle or high"),
    };
    let seed: u64 = arg(2, "1").parse()?;
    let loaded = LoadedConfig::load(std::path::Path::new(
        &std::env::var("ROLLATOR_CFG").unwrap_or_else(|_| "rollator.toml".into()),
    ))?;
    let (mut config, calibration) = (loaded.run, loaded.calibration);
    config.control.controller = match arg(3, "predictive").as_str() {
        "none" | "manual" => ControllerKind::None,
        "open-loop" => ControllerKind::OpenLoop,
        "closed-loop" => ControllerKind::ClosedLoop,
        "predictive" => ControllerKind::Predictive,
        other => anyhow::bail!(
            "controller {other:?}: expected manual, open-loop, closed-loop or predictive"
        ),
    };
    let trial = Trial {
        world,
        user: Population::goggles(class).draw(seed),
        floor: Floor::Clean,
        seed,
        duration_s: 150.0,
        config,
    };
    let run = run_trial_whole(&trial, &calibration, &rollator::progress::Silent)?;
    let s = &run.summary;
    writeln!(out,
        "{} seed {seed} compliance {:.2}: {:.1} s, completed {}, events {} (front {}, side {}, wheel {}), braking {:.0}%",
        s.controller,
        trial.user.brake_compliance,
        s.duration_s,
        s.route_completed,
        s.collisions(),
        s.collisions_front,
        s.collisions_side,
        s.collisions_wheel,
        100.0 * s.braking_steps as f64 / s.steps.max(1) as f64
    )?;
    if arg(4, "") == "track" {
        // The whole walk, a pose every 2 s.
        for p in run.track.iter().step_by(60) {
            writeln!(out, "  track {}", pose_and_brakes(p))?;
        }
    }
    let solids = run.sim.world().solids();
    for c in &run.contacts {
        writeln!(
            out,
            "{:7.2} s {:?} {:?} {} at ({:.2}, {:.2}) v {:.2} w {:.2}",
            c.t,
            c.category,
            c.class,
            solids.get(c.solid).map_or("?", |s| s.name.as_str()),
            c.x,
            c.y,
            c.speed_before,
            c.yaw_rate_before
        )?;
        for p in run
            .track
            .iter()
            .filter(|p| p.t > c.t - 3.0 && p.t <= c.t + 0.1)
            .step_by(3)
        {
            writeln!(out, "    {}", pose_and_brakes(p))?;
        }
    }
    Ok(())
}

/// One line of the walk: time, true pose and the brakes commanded.
fn pose_and_brakes(p: &rollator::runs::closed_loop::TrackPoint) -> String {
    format!(
        "{:7.2} ({:.3}, {:.3}, {:6.1} deg) brakes {:.2} {:.2} {}",
        p.t,
        p.truth.x,
        p.truth.y,
        p.truth.heading.to_degrees(),
        p.command.left,
        p.command.right,
        p.reason.map_or(String::new(), |r| format!("{r:?}"))
    )
}
