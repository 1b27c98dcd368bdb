//! `rollator.toml`: which calibration applies and the pipeline's own settings.

use super::calibration::{
    BrakeCalibration, EncoderCalibration, KinectCalibration, WalkerCalibration,
};
use super::landmarks::LandmarkConfig;
use super::load::{load_toml, parse_toml, ConfigError, Validate, Validator};
use super::localizer::LocalizerConfig;
use super::tags::TagMap;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The run configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    pub calibration: CalibrationFiles,
    #[serde(default)]
    pub localizer: LocalizerConfig,
    #[serde(default)]
    pub perception: PerceptionConfig,
    #[serde(default)]
    pub map: MapConfig,
    #[serde(default)]
    pub control: ControlConfig,
    #[serde(default)]
    pub evaluation: EvaluationConfig,
    /// The AprilTag front-end and its measurement noise.
    #[serde(default)]
    pub landmarks: LandmarkConfig,
    /// Seed of every random stream of a run.
    #[serde(default)]
    pub seed: u64,
}

/// Paths of the calibration files, relative to the file that names them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationFiles {
    pub walker: PathBuf,
    pub encoders: PathBuf,
    pub kinect: PathBuf,
    pub brakes: PathBuf,
    /// The surveyed (or learned) AprilTag map, for FastSLAM's localization mode.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tags: Option<PathBuf>,
}

/// Depth frame to obstacle points (thesis ch. 4.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PerceptionConfig {
    /// Keep every k-th row and column (1 = full resolution; the thesis's code used 10).
    pub decimation: u32,
    /// The height band above the floor that counts as obstacle.
    pub min_height_m: f64,
    pub max_height_m: f64,
    /// Returns of one image column that land within this distance (metres, on the floor plane)
    /// of the column's last kept point add nothing and are merged into it: a wall's column is one
    /// point, not hundreds. 0 keeps every pixel.
    pub merge_m: f64,
}

impl Default for PerceptionConfig {
    fn default() -> Self {
        PerceptionConfig {
            decimation: 1,
            min_height_m: 0.05,
            max_height_m: 2.0,
            merge_m: 0.02,
        }
    }
}

/// The persistent occupancy grid (thesis ch. 4.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MapConfig {
    pub cell_m: f64,
    /// Side of the square window kept around the walker.
    pub window_m: f64,
    /// A cell is occupied when hits / views exceeds this.
    pub occupied_ratio: f64,
    /// Clear the map every this many steps (0 = never; the thesis cleared every 100).
    pub reset_every_steps: u32,
}

impl Default for MapConfig {
    fn default() -> Self {
        MapConfig {
            cell_m: 0.05,
            window_m: 10.0,
            occupied_ratio: 0.5,
            reset_every_steps: 0,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// No braking: the manual baseline.
    None,
    /// Eq. 5.13: braking proportional to obstacle distance.
    #[default]
    OpenLoop,
    /// Eqs. 5.11-5.17 (corrected): braking from the walker's equations of motion.
    ClosedLoop,
    /// A dynamic window (Fox, Burgard and Thrun 1997): the walker's motion predicted for
    /// candidate brake pairs, the least braking whose swept footprint stays clear
    /// (`control::predictive`, `[control.predictive]`).
    Predictive,
}

impl ControllerKind {
    /// The name used in rollator.toml and on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            ControllerKind::None => "none",
            ControllerKind::OpenLoop => "open-loop",
            ControllerKind::ClosedLoop => "closed-loop",
            ControllerKind::Predictive => "predictive",
        }
    }
}

/// Decisions and controllers (thesis ch. 5.2, 5.3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControlConfig {
    pub controller: ControllerKind,
    /// Full braking at or below this obstacle distance.
    pub d_min_m: f64,
    /// No braking beyond this obstacle distance.
    pub d_max_m: f64,
    /// Half-width of the arc searched for open space, and its sub-arc size.
    pub arc_half_width_deg: f64,
    pub sub_arc_deg: f64,
    /// The range a seen-empty sub-arc counts with.
    pub seen_empty_range_m: f64,
    /// Closed loop's model damping (tuned gains, not the walker's physics; see parameters.md).
    pub model_linear_damping_n_s_per_m: f64,
    pub model_angular_damping_n_m_s_per_rad: f64,
    /// Closed loop's desired turning radius is the obstacle distance plus this.
    pub radius_margin_m: f64,
    /// A frame older than this releases the brakes.
    pub stale_after_s: f64,
    /// The other side must have this fraction of the total open area more before the turning
    /// side switches (stops the choice chattering from frame to frame).
    pub side_hysteresis: f64,
    /// Brakes act only above this forward speed.
    pub min_speed_m_per_s: f64,
    /// No braking toward a side with an obstacle within this distance of the walker's side
    /// (from behind the rear wheels to the front): the turn would sweep into it. 0 = the
    /// thesis's behaviour (no check).
    pub side_clearance_m: f64,
    /// The side the user pushes for (handle-force difference, eq. 5.11, beyond the threshold)
    /// has its open area counted (1 + weight) times. 0 = the thesis's choice, from the map alone.
    pub intent_weight: f64,
    pub intent_min_difference_n: f64,
    /// Reproduce the thesis's closed-loop bug: the unsigned radius fed into the negative-R branch
    /// of eq. 5.17, which makes right turns bang-bang (parameters.md). For experiments only.
    pub thesis_unsigned_radius: bool,
    /// The predictive law's settings (`controller = "predictive"`).
    pub predictive: PredictiveConfig,
}

/// `[control.predictive]`: the dynamic-window braking law (`control::predictive`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PredictiveConfig {
    /// How far ahead the walker's motion is predicted (s).
    pub horizon_s: f64,
    /// The prediction's time step, which is also how finely the swept footprint is sampled (s).
    pub time_step_s: f64,
    /// The duties each brake may take; every pair of them is a candidate.
    pub brake_levels: Vec<f64>,
    /// The footprint (frame and rear wheels) grown by this much must stay clear (m).
    pub footprint_margin_m: f64,
    /// Obstacle cells seen near the walker are remembered this long, so what the camera no longer
    /// sees beside the walker still counts (s).
    pub side_memory_s: f64,
    /// The fastest the walker is assumed to go: obstacles within the distance it could cover
    /// over the horizon (plus the footprint) are tested (m/s).
    pub max_speed_m_per_s: f64,
    /// Measured speed this far below last frame's prediction is a contact (m/s).
    pub contact_speed_drop_m_per_s: f64,
    /// After a contact both brakes stay released this long, so the user can back off (s).
    pub contact_release_s: f64,
    /// Time constant of the user's turning intent, read from the handle forces while no brake
    /// turns the walker (s).
    pub intent_time_constant_s: f64,
}

impl Default for PredictiveConfig {
    fn default() -> Self {
        PredictiveConfig {
            horizon_s: 1.0,
            time_step_s: 0.05,
            brake_levels: vec![0.0, 0.1, 0.2, 0.35, 0.5, 0.75, 1.0],
            footprint_margin_m: 0.05,
            side_memory_s: 3.0,
            max_speed_m_per_s: 1.5,
            contact_speed_drop_m_per_s: 0.25,
            contact_release_s: 1.5,
            intent_time_constant_s: 0.3,
        }
    }
}

impl PredictiveConfig {
    /// Obstacles within this distance of the rear-axle midpoint can meet the footprint within
    /// the horizon: the walker's travel at top speed plus a generous footprint radius (1 m, a
    /// walker is 0.75 m long) and the margin.
    pub fn reach_m(&self) -> f64 {
        self.max_speed_m_per_s * self.horizon_s + 1.0 + self.footprint_margin_m
    }
}

impl Default for ControlConfig {
    fn default() -> Self {
        ControlConfig {
            controller: ControllerKind::OpenLoop,
            d_min_m: 0.5,
            d_max_m: 1.25,
            arc_half_width_deg: 45.0,
            sub_arc_deg: 3.0,
            seen_empty_range_m: 3.5,
            model_linear_damping_n_s_per_m: 16.0,
            model_angular_damping_n_m_s_per_rad: 7.0,
            radius_margin_m: 0.5,
            stale_after_s: 0.2,
            side_hysteresis: 0.1,
            min_speed_m_per_s: 0.05,
            side_clearance_m: 0.0,
            intent_weight: 0.0,
            intent_min_difference_n: 4.0,
            thesis_unsigned_radius: false,
            predictive: PredictiveConfig::default(),
        }
    }
}

/// How estimates are compared with ground truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EvaluationConfig {
    /// Largest timestamp difference for two samples to be associated (TUM's rule: 0.02 s).
    pub max_time_diff_s: f64,
    /// Added to the second stream's timestamps before association.
    pub time_offset_s: f64,
    /// Segment length of the relative pose error per metre.
    pub rpe_delta_m: f64,
}

impl Default for EvaluationConfig {
    fn default() -> Self {
        EvaluationConfig {
            max_time_diff_s: 0.02,
            time_offset_s: 0.0,
            rpe_delta_m: 1.0,
        }
    }
}

impl Validate for RunConfig {
    fn validate(&self, v: &mut Validator) {
        v.section("localizer", |v| self.localizer.validate(v));
        v.section("perception", |v| {
            let p = &self.perception;
            v.check(
                (1..=64).contains(&p.decimation),
                "decimation",
                "an integer in [1, 64]",
                p.decimation,
            );
            v.within("min_height_m", p.min_height_m, 0.0, 3.0);
            v.ordered(
                "min_height_m",
                p.min_height_m,
                "max_height_m",
                p.max_height_m,
            );
            v.within("merge_m", p.merge_m, 0.0, 0.1);
            // Farther would merge returns that belong to different cells of the map.
            v.check(
                p.merge_m <= 0.5 * self.map.cell_m,
                "merge_m",
                &format!("at most half of [map] cell_m ({} m)", self.map.cell_m),
                p.merge_m,
            );
        });
        v.section("map", |v| {
            let m = &self.map;
            v.within("cell_m", m.cell_m, 0.005, 1.0);
            v.within("window_m", m.window_m, 1.0, 200.0);
            v.check(
                m.window_m >= 4.0 * m.cell_m,
                "window_m",
                "at least 4 cells",
                m.window_m,
            );
            v.within("occupied_ratio", m.occupied_ratio, 0.0, 1.0);
        });
        v.section("control", |v| {
            let c = &self.control;
            v.non_negative("d_min_m", c.d_min_m);
            v.ordered("d_min_m", c.d_min_m, "d_max_m", c.d_max_m);
            v.within("arc_half_width_deg", c.arc_half_width_deg, 1.0, 90.0);
            v.within(
                "sub_arc_deg",
                c.sub_arc_deg,
                0.1,
                c.arc_half_width_deg.max(0.1),
            );
            v.positive("seen_empty_range_m", c.seen_empty_range_m);
            v.positive(
                "model_linear_damping_n_s_per_m",
                c.model_linear_damping_n_s_per_m,
            );
            v.positive(
                "model_angular_damping_n_m_s_per_rad",
                c.model_angular_damping_n_m_s_per_rad,
            );
            v.non_negative("radius_margin_m", c.radius_margin_m);
            v.within("stale_after_s", c.stale_after_s, 0.001, 10.0);
            v.within("side_hysteresis", c.side_hysteresis, 0.0, 1.0);
            v.within("min_speed_m_per_s", c.min_speed_m_per_s, 0.0, 2.0);
            v.within("side_clearance_m", c.side_clearance_m, 0.0, 2.0);
            v.within("intent_weight", c.intent_weight, 0.0, 100.0);
            v.within(
                "intent_min_difference_n",
                c.intent_min_difference_n,
                0.0,
                100.0,
            );
            v.section("predictive", |v| {
                let p = &c.predictive;
                v.within("horizon_s", p.horizon_s, 0.1, 5.0);
                v.check(
                    p.time_step_s.is_finite()
                        && p.time_step_s >= 0.005
                        && p.time_step_s <= p.horizon_s,
                    "time_step_s",
                    &format!("a number in [0.005, horizon_s ({} s)]", p.horizon_s),
                    p.time_step_s,
                );
                v.check(
                    (1..=12).contains(&p.brake_levels.len())
                        && p.brake_levels.iter().all(|l| (0.0..=1.0).contains(l)),
                    "brake_levels",
                    "1 to 12 duties, each in [0, 1]",
                    format!("{:?}", p.brake_levels),
                );
                v.within("footprint_margin_m", p.footprint_margin_m, 0.0, 0.5);
                v.within("side_memory_s", p.side_memory_s, 0.0, 60.0);
                v.within("max_speed_m_per_s", p.max_speed_m_per_s, 0.1, 3.0);
                // What the prediction tests must lie inside the map the walker keeps.
                let half = 0.5 * self.map.window_m;
                v.check(
                    p.reach_m() <= half,
                    "horizon_s",
                    &format!(
                        "a horizon whose reach (max_speed_m_per_s x horizon_s + 1 m + footprint_margin_m) fits in half of [map] window_m ({half} m)"
                    ),
                    format!("{} s (reach {:.2} m)", p.horizon_s, p.reach_m()),
                );
                v.positive("contact_speed_drop_m_per_s", p.contact_speed_drop_m_per_s);
                v.within("contact_release_s", p.contact_release_s, 0.0, 10.0);
                v.within("intent_time_constant_s", p.intent_time_constant_s, 0.01, 10.0);
            });
        });
        v.section("evaluation", |v| {
            let e = &self.evaluation;
            v.non_negative("max_time_diff_s", e.max_time_diff_s);
            v.check(
                e.time_offset_s.is_finite(),
                "time_offset_s",
                "a finite number",
                e.time_offset_s,
            );
            v.positive("rpe_delta_m", e.rpe_delta_m);
        });
        v.section("landmarks", |v| self.landmarks.validate(v));
    }
}

/// All four calibration files, loaded.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    pub walker: WalkerCalibration,
    pub encoders: EncoderCalibration,
    pub kinect: KinectCalibration,
    pub brakes: BrakeCalibration,
    /// The tag map named by `[calibration] tags`, when there is one.
    pub tags: Option<TagMap>,
}

/// A run configuration with its calibration loaded.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadedConfig {
    pub path: PathBuf,
    pub run: RunConfig,
    pub calibration: Calibration,
}

impl Calibration {
    /// Loads the four files named by `files`, relative to `base`. Reports every file's problems.
    pub fn load(files: &CalibrationFiles, base: &Path) -> Result<Calibration, Vec<ConfigError>> {
        let walker = load_toml::<WalkerCalibration>(&base.join(&files.walker));
        let encoders = load_toml::<EncoderCalibration>(&base.join(&files.encoders));
        let kinect = load_toml::<KinectCalibration>(&base.join(&files.kinect));
        let brakes = load_toml::<BrakeCalibration>(&base.join(&files.brakes));
        let tags = files
            .tags
            .as_ref()
            .map(|t| load_toml::<TagMap>(&base.join(t)))
            .transpose();
        match (walker, encoders, kinect, brakes, tags) {
            (Ok(walker), Ok(encoders), Ok(kinect), Ok(brakes), Ok(tags)) => Ok(Calibration {
                walker,
                encoders,
                kinect,
                brakes,
                tags,
            }),
            (w, e, k, b, t) => Err([w.err(), e.err(), k.err(), b.err(), t.err()]
                .into_iter()
                .flatten()
                .collect()),
        }
    }

    /// The calibration shipped in `calibration/`, compiled in, for the built-in defaults.
    pub fn builtin() -> Calibration {
        let p = Path::new;
        Calibration {
            walker: parse_toml(
                p("calibration/walker.toml"),
                include_str!("../../calibration/walker.toml"),
            )
            .expect("shipped walker.toml is valid"),
            encoders: parse_toml(
                p("calibration/encoders.toml"),
                include_str!("../../calibration/encoders.toml"),
            )
            .expect("shipped encoders.toml is valid"),
            kinect: parse_toml(
                p("calibration/kinect.toml"),
                include_str!("../../calibration/kinect.toml"),
            )
            .expect("shipped kinect.toml is valid"),
            brakes: parse_toml(
                p("calibration/brakes.toml"),
                include_str!("../../calibration/brakes.toml"),
            )
            .expect("shipped brakes.toml is valid"),
            tags: None,
        }
    }
}

/// The problems of a run configuration and of every calibration file it names.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}", .0.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("\n"))]
pub struct ConfigErrors(pub Vec<ConfigError>);

impl LoadedConfig {
    /// Loads `rollator.toml` and the calibration files it refers to.
    pub fn load(path: &Path) -> Result<LoadedConfig, ConfigErrors> {
        let run: RunConfig = load_toml(path).map_err(|e| ConfigErrors(vec![e]))?;
        let base = path.parent().unwrap_or(Path::new("."));
        let calibration = Calibration::load(&run.calibration, base).map_err(ConfigErrors)?;
        Ok(LoadedConfig {
            path: path.to_path_buf(),
            run,
            calibration,
        })
    }

    /// The shipped `rollator.toml` with the shipped calibration.
    pub fn builtin() -> LoadedConfig {
        let run = parse_toml(
            Path::new("rollator.toml"),
            include_str!("../../rollator.toml"),
        )
        .expect("shipped rollator.toml is valid");
        LoadedConfig {
            path: PathBuf::from("rollator.toml"),
            run,
            calibration: Calibration::builtin(),
        }
    }
}
