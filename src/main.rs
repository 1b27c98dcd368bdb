//! The `rollator` binary: a thin layer over the library.

mod cli;

use clap::{Parser, Subcommand};

/// Tools for an intelligent walker: evaluate localization, check configuration, import recordings.
#[derive(Debug, Parser)]
#[command(name = "rollator", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// The main job: the braking pipeline closed loop on the obstacle course, manual vs open loop vs closed loop.
    Demo(cli::demo::DemoArgs),
    /// Re-simulate the shipped corner recording, check it is identical, and evaluate dead reckoning on it.
    Reproduce(cli::reproduce::ReproduceArgs),
    /// Run localizers over a recorded dataset and report their drift (ATE, RPE, drift %), with a plot.
    Eval(cli::eval_cmd::EvalArgs),
    /// Absolute trajectory error between two TUM trajectory files (evo_ape compatible).
    Ate(cli::traj::AteArgs),
    /// Relative pose error between two TUM trajectory files (evo_rpe compatible).
    Rpe(cli::traj::RpeArgs),
    /// Configuration and calibration files.
    Config(cli::config_cmd::ConfigArgs),
    /// Check a recorded dataset or show its streams.
    Dataset(cli::dataset::DatasetArgs),
    /// Convert another recorder's format into a recorded dataset.
    Import(cli::import_cmd::ImportArgs),
    /// Write a recorded dataset in another tool's format (fakenect dumps need `--features kinect`).
    Export(cli::export::ExportArgs),
    /// Write a synthetic recording.
    Generate(cli::generate::GenerateArgs),
    /// Run the braking pipeline closed loop in the simulator (walker, room, user, Kinect) and record it.
    Run(cli::run::RunArgs),
    /// Run the braking pipeline open loop over a recorded dataset; log the commands it sends.
    Replay(cli::run::ReplayArgs),
    /// The thesis's experiments, closed loop in the simulator, with pictures and a markdown summary.
    Experiment(cli::experiment::ExperimentArgs),
    /// Simulate a walk (walker, room, user, Kinect) and record it as a dataset.
    Simulate(cli::simulate::SimulateArgs),
    /// Simulated worlds: check a world file, export its true occupancy grid and plan view.
    World(cli::world::WorldArgs),
    /// Landmark maps: learn the tags of a recording with FastSLAM and save them (tags.toml).
    Map(cli::map_cmd::MapArgs),
    /// The walker's main loop: sensors through the pipeline to the brakes (--simulate: the simulator).
    Deploy(cli::deploy::DeployArgs),
    /// The walker's main loop without braking, recording a dataset.
    Record(cli::deploy::DeployArgs),
    /// AprilTag landmarks: detect tags in photos and see which the walker would use, and why not.
    Tags(cli::tags::TagsArgs),
    /// The fault soak: simulated walks through the walker's loop with a fault every 5-15 s, checked.
    Soak(cli::soak::SoakArgs),
    /// Calibration from recordings: damping, inertia, brake curve, camera intrinsics, tag map.
    Calibrate(cli::calibrate::CalibrateArgs),
}

fn main() {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Demo(a) => cli::demo::run_demo(a),
        Command::Reproduce(a) => cli::reproduce::run_reproduce(a),
        Command::Eval(a) => cli::eval_cmd::run_eval(a),
        Command::Ate(a) => cli::traj::run_ate(a),
        Command::Rpe(a) => cli::traj::run_rpe(a),
        Command::Config(a) => cli::config_cmd::run_config(a),
        Command::Dataset(a) => cli::dataset::run_dataset(a),
        Command::Import(a) => cli::import_cmd::run_import(a),
        Command::Export(a) => cli::export::run_export(a),
        Command::Generate(a) => cli::generate::run_generate(a),
        Command::Run(a) => cli::run::run_run(a),
        Command::Replay(a) => cli::run::run_replay(a),
        Command::Experiment(a) => cli::experiment::run_experiment(a),
        Command::Simulate(a) => cli::simulate::run_simulate(a),
        Command::World(a) => cli::world::run_world(a),
        Command::Map(a) => cli::map_cmd::run_map(a),
        Command::Deploy(a) => cli::deploy::run_deploy(a, true),
        Command::Record(a) => cli::deploy::run_deploy(a, false),
        Command::Tags(a) => cli::tags::run_tags(a),
        Command::Calibrate(a) => cli::calibrate::run_calibrate(a),
        Command::Soak(a) => cli::soak::run_soak(a),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
