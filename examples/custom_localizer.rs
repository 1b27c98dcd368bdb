//! A localizer of your own in the walker's loop, through the library API.
//!
//! `ArcOdometry` integrates the rear-wheel increments along exact arcs (not the straight chords
//! a first-order update takes), with a covariance that grows with the distance rolled. It plugs
//! into the braking pipeline with `Pipeline::with_localizer`, runs over a recorded walk through
//! the same loop as `rollator replay`, and is scored against the recording's ground truth:
//!
//!     cargo run --example custom_localizer -- datasets/corner-dusty

use rollator::config::{Calibration, LoadedConfig, OdometryCalibration};
use rollator::dataset::Dataset;
use rollator::eval::report::{metrics, walker_ground_truth, EvalOptions, Metrics};
use rollator::geometry::Pose2;
use rollator::localize::{Localizer, OdometryDelta, PoseEstimate};
use rollator::pipeline::Pipeline;
use rollator::progress::Silent;
use rollator::runs::evaluate::pipeline_run;
use rollator::runs::replay::replay_start;
use rollator::sensors::Time;

/// Dead reckoning along exact arcs.
pub struct ArcOdometry {
    track_m: f64,
    /// Position variance added per metre rolled (m^2 / m), heading variance per metre (rad^2 / m).
    var_per_m: (f64, f64),
    estimate: PoseEstimate,
}

impl ArcOdometry {
    pub fn new(odometry: &OdometryCalibration) -> Self {
        ArcOdometry {
            track_m: odometry.track_m,
            var_per_m: (0.01f64.powi(2), 0.01f64.powi(2)),
            estimate: PoseEstimate {
                t: 0.0,
                pose: Pose2::default(),
                covariance: Default::default(),
            },
        }
    }
}

impl Localizer for ArcOdometry {
    fn name(&self) -> &'static str {
        "arc-odometry"
    }

    fn reset(&mut self, pose: Pose2, t: Time) {
        self.estimate = PoseEstimate {
            t,
            pose,
            covariance: Default::default(),
        };
    }

    fn predict(&mut self, d: &OdometryDelta) {
        let distance = d.distance();
        let turn = d.rotation(self.track_m);
        let p = &mut self.estimate.pose;
        // Along an arc of angle `turn` the chord is 2 sin(turn/2)/turn times the arc, at half
        // the turn: exact for constant wheel speeds over the increment.
        let chord = if turn.abs() < 1e-9 {
            distance
        } else {
            distance * (0.5 * turn).sin() / (0.5 * turn)
        };
        let heading = p.heading + 0.5 * turn;
        p.x += chord * heading.cos();
        p.y += chord * heading.sin();
        p.heading = rollator::geometry::wrap_angle(p.heading + turn);
        let c = &mut self.estimate.covariance;
        c[(0, 0)] += self.var_per_m.0 * distance.abs();
        c[(1, 1)] += self.var_per_m.0 * distance.abs();
        c[(2, 2)] += self.var_per_m.1 * distance.abs();
        self.estimate.t = d.t;
    }

    fn estimate(&self) -> PoseEstimate {
        self.estimate
    }
}

/// The walk of `dataset` through the pipeline with `ArcOdometry`, scored against its truth.
pub fn evaluate(dataset: &Dataset, config: &LoadedConfig) -> anyhow::Result<Metrics> {
    let calibration: &Calibration = &config.calibration;
    let odometry = OdometryCalibration::from_walker(&calibration.walker, &calibration.encoders);
    let localizer = Box::new(ArcOdometry::new(&odometry));
    let pipeline =
        Pipeline::with_localizer(&config.run, calibration, replay_start(dataset), localizer)?;
    let (run, _pipeline) = pipeline_run(dataset, pipeline, None, None, &Silent)?;
    Ok(metrics(
        walker_ground_truth(dataset)?,
        &run,
        &EvalOptions::default(),
    )?)
}

#[allow(dead_code)]
fn main() -> anyhow::Result<()> {
    let dir = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "datasets/corner-dusty".into());
    let dataset = Dataset::open(&dir)?;
    let m = evaluate(&dataset, &LoadedConfig::builtin())?;
    println!(
        "{} over {} frames of {dir}: ATE {:.4} m, final error {:.4} m after {:.2} m",
        m.localizer, m.updates, m.ate_rmse, m.final_position_error, m.distance
    );
    Ok(())
}
