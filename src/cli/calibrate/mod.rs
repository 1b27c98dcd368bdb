//! `rollator calibrate ...`: each tool reads recordings or measurements and writes or prints the
//! calibration it finds, with its uncertainty.

use anyhow::Result;

pub mod brakes;
pub mod damping;
pub mod inertia;
pub mod intrinsics;
pub mod landmark_noise;
pub mod motion_noise;
pub mod steady_state;
pub mod tags;
mod toml_keys;

#[derive(Debug, clap::Args)]
pub struct CalibrateArgs {
    #[command(subcommand)]
    pub command: CalibrateCommand,
}

#[derive(Debug, clap::Subcommand)]
pub enum CalibrateCommand {
    /// Damping (viscous + Coulomb) from coast-downs released with the brakes off.
    Damping(damping::DampingArgs),
    /// D and D_phi from driven runs at a known constant handle force and brake torques.
    SteadyState(steady_state::SteadyStateArgs),
    /// Moment of inertia from a bifilar pendulum (periods, or a recorded oscillation).
    Inertia(inertia::InertiaArgs),
    /// The brakes' PWM -> torque curve from measured pairs; writes brakes.toml.
    Brakes(brakes::BrakesArgs),
    /// Camera intrinsics from board images with OpenCV (needs `--features opencv`).
    Intrinsics(intrinsics::IntrinsicsArgs),
    /// The tag map (tags.toml) from mapping runs, merging repeated runs.
    Tags(tags::TagsArgs),
    /// The odometry motion model's noise ([localizer.motion]) by maximum likelihood from a
    /// recording with ground truth.
    MotionNoise(motion_noise::MotionNoiseArgs),
    /// The tag range and bearing noise ([landmarks]) by maximum likelihood from tags seen from
    /// known poses.
    LandmarkNoise(landmark_noise::LandmarkNoiseArgs),
}

pub fn run_calibrate(args: &CalibrateArgs) -> Result<()> {
    match &args.command {
        CalibrateCommand::Damping(a) => damping::run(a),
        CalibrateCommand::SteadyState(a) => steady_state::run(a),
        CalibrateCommand::Inertia(a) => inertia::run(a),
        CalibrateCommand::Brakes(a) => brakes::run(a),
        CalibrateCommand::Intrinsics(a) => intrinsics::run(a),
        CalibrateCommand::Tags(a) => tags::run(a),
        CalibrateCommand::MotionNoise(a) => motion_noise::run(a),
        CalibrateCommand::LandmarkNoise(a) => landmark_noise::run(a),
    }
}
