//! `dataset.toml`: what a dataset directory says about itself. Every key is optional so that a
//! plain TUM RGB-D sequence (which has no such file) reads with the defaults.

use crate::config::{OdometryCalibration, Validate, Validator};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The name of the optional description file inside a dataset directory.
pub const DATASET_TOML: &str = "dataset.toml";
/// TUM's depth scale: 16-bit PNG units per metre.
pub const TUM_DEPTH_SCALE: f64 = 5000.0;
/// The ground-truth file TUM sequences ship.
pub const DEFAULT_GROUNDTRUTH: &str = "groundtruth.txt";
/// The brake board's PWM resolution: duty = pwm / steps.
pub const DEFAULT_BRAKE_PWM_STEPS: u32 = 255;

/// Which body the ground-truth poses are `world_from_body` of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GroundTruthBody {
    /// The RGB camera's optical frame (z forward, x right, y down), as TUM's motion capture reports it.
    #[default]
    Camera,
    /// The walker frame: rear-axle midpoint, x forward, y left, z up.
    RearAxle,
}

/// The size every image of the dataset must have, when the dataset declares one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImageSize {
    pub width: u32,
    pub height: u32,
}

/// The contents of `dataset.toml` (see `datasets/README.md`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DatasetConfig {
    /// A short human name for the recording.
    pub name: String,
    /// Free-form notes: where, who, what went wrong.
    pub notes: String,
    /// Calibration directory (holding `walker.toml` etc.), relative to the dataset directory.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub calibration: Option<PathBuf>,
    /// 16-bit depth PNG units per metre (TUM: 5000).
    pub depth_scale: f64,
    /// Ground-truth trajectory file name; `None` means `groundtruth.txt`, which may be absent.
    /// A file named here explicitly must exist.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub groundtruth: Option<String>,
    /// Which body the ground-truth poses are of.
    pub groundtruth_body: GroundTruthBody,
    /// Full-scale PWM value of `brakes.txt` (duty 1.0).
    pub brake_pwm_steps: u32,
    /// How encoder counts become wheel travel; needed for the encoder-jump check and dead reckoning.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub odometry: Option<OdometryCalibration>,
    /// When present, every rgb and depth image must have exactly this size. When absent, each
    /// image stream must only be consistent in itself (all images the size of its first one).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub images: Option<ImageSize>,
    /// Opaque settings of the simulator that produced the dataset (a table or a string), kept so
    /// that a synthetic run can be reproduced exactly. The reader does not interpret it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub simulation: Option<toml::Value>,
}

impl Default for DatasetConfig {
    fn default() -> Self {
        DatasetConfig {
            name: String::new(),
            notes: String::new(),
            calibration: None,
            depth_scale: TUM_DEPTH_SCALE,
            groundtruth: None,
            groundtruth_body: GroundTruthBody::Camera,
            brake_pwm_steps: DEFAULT_BRAKE_PWM_STEPS,
            odometry: None,
            images: None,
            simulation: None,
        }
    }
}

impl DatasetConfig {
    /// The ground-truth file name, with the TUM default filled in.
    pub fn groundtruth_file(&self) -> &str {
        self.groundtruth.as_deref().unwrap_or(DEFAULT_GROUNDTRUTH)
    }
}

/// True when `p` is a plain relative path that stays inside the dataset directory.
fn is_inside(p: &std::path::Path) -> bool {
    !p.as_os_str().is_empty()
        && p.components().all(|c| {
            matches!(
                c,
                std::path::Component::Normal(_) | std::path::Component::CurDir
            )
        })
}

impl Validate for DatasetConfig {
    fn validate(&self, v: &mut Validator) {
        v.within("depth_scale", self.depth_scale, 1e-3, 1e6);
        if let Some(g) = &self.groundtruth {
            v.check(
                is_inside(std::path::Path::new(g)),
                "groundtruth",
                "a file name relative to the dataset directory",
                format!("`{g}`"),
            );
        }
        if let Some(c) = &self.calibration {
            v.check(
                is_inside(c),
                "calibration",
                "a directory relative to the dataset directory",
                format!("`{}`", c.display()),
            );
        }
        v.check(
            (1..=65535).contains(&self.brake_pwm_steps),
            "brake_pwm_steps",
            "an integer in [1, 65535]",
            self.brake_pwm_steps,
        );
        if let Some(o) = &self.odometry {
            v.section("odometry", |v| o.validate(v));
        }
        if let Some(s) = &self.images {
            v.section("images", |v| {
                v.check(
                    (1..=16384).contains(&s.width),
                    "width",
                    "an integer in [1, 16384]",
                    s.width,
                );
                v.check(
                    (1..=16384).contains(&s.height),
                    "height",
                    "an integer in [1, 16384]",
                    s.height,
                );
            });
        }
        if let Some(s) = &self.simulation {
            v.check(
                s.is_table() || s.is_str(),
                "simulation",
                "a table or a string",
                s.type_str(),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::parse_toml;
    use std::path::Path;

    #[test]
    fn empty_file_gives_tum_defaults() {
        let c: DatasetConfig = parse_toml(Path::new("dataset.toml"), "").unwrap();
        assert_eq!(c, DatasetConfig::default());
        assert_eq!(c.depth_scale, 5000.0);
        assert_eq!(c.groundtruth_file(), "groundtruth.txt");
        assert_eq!(c.groundtruth_body, GroundTruthBody::Camera);
    }

    #[test]
    fn errors_name_file_line_and_key() {
        let e = parse_toml::<DatasetConfig>(
            Path::new("d/dataset.toml"),
            "name = \"x\"\ndepth_scale = -1\n",
        )
        .unwrap_err();
        assert!(
            e.to_string()
                .starts_with("d/dataset.toml:2: key `depth_scale`"),
            "{e}"
        );
        let e =
            parse_toml::<DatasetConfig>(Path::new("dataset.toml"), "nmae = \"x\"\n").unwrap_err();
        assert!(e.to_string().starts_with("dataset.toml:1"), "{e}");
        assert!(e.to_string().contains("nmae"), "{e}");
        let e = parse_toml::<DatasetConfig>(
            Path::new("dataset.toml"),
            "\ngroundtruth_body = \"pelvis\"\n",
        )
        .unwrap_err();
        assert!(e.to_string().starts_with("dataset.toml:2"), "{e}");
        let e = parse_toml::<DatasetConfig>(
            Path::new("dataset.toml"),
            "[images]\nwidth = 0\nheight = 480\n",
        )
        .unwrap_err();
        assert!(
            e.to_string()
                .starts_with("dataset.toml:2: key `images.width`"),
            "{e}"
        );
        let e =
            parse_toml::<DatasetConfig>(Path::new("dataset.toml"), "simulation = 3\n").unwrap_err();
        assert!(
            e.to_string()
                .starts_with("dataset.toml:1: key `simulation`"),
            "{e}"
        );
        let e = parse_toml::<DatasetConfig>(Path::new("dataset.toml"), "calibration = \"../c\"\n")
            .unwrap_err();
        assert!(
            e.to_string()
                .starts_with("dataset.toml:1: key `calibration`"),
            "{e}"
        );
    }
}

#[cfg(test)]
mod readme_tests {
    use super::*;
    use crate::config::parse_toml;
    use std::path::Path;

    /// The example in `datasets/README.md` is a valid `dataset.toml`.
    #[test]
    fn readme_example_parses() {
        let readme = include_str!("../../datasets/README.md");
        let start = readme.find("```toml\n").expect("a toml block") + 8;
        let len = readme[start..].find("```").expect("its end");
        let c: DatasetConfig =
            parse_toml(Path::new("README example"), &readme[start..start + len]).unwrap();
        assert_eq!(c.groundtruth_body, GroundTruthBody::RearAxle);
        assert_eq!(c.odometry.unwrap().counter_bits, 16);
        assert_eq!(c.simulation.unwrap()["seed"].as_integer(), Some(42));
    }
}
