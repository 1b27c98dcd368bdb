//! Arguments several commands share (`#[command(flatten)]`), and what they become.

use anyhow::{anyhow, bail, Result};
use clap::builder::{PossibleValue, TypedValueParser};
use clap::ValueEnum;
use rollator::config::{
    Calibration, ConfigOrigin, FastSlamMode, LoadedConfig, LocalizerKind, RunConfig,
};
use rollator::sim::simulator::{Floor, SimSettings};
use rollator::sim::user::UserProfile;
use rollator::sim::world::World;
use std::ffi::OsStr;
use std::marker::PhantomData;
use std::path::{Path, PathBuf};

/// `--config FILE`: the run configuration.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ConfigArg {
    /// Run configuration (localizer, controller, calibration); when not given, ./rollator.toml
    /// if the current directory has one, else the copy built into rollator.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

impl ConfigArg {
    /// The configuration named, found, or built in, and which it was.
    pub fn load(&self) -> Result<(LoadedConfig, ConfigOrigin)> {
        LoadedConfig::discover(self.config.as_deref()).map_err(|e| anyhow!("{e}"))
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FloorArg {
    Clean,
    Dusty,
}

impl From<FloorArg> for Floor {
    fn from(f: FloorArg) -> Floor {
        match f {
            FloorArg::Clean => Floor::Clean,
            FloorArg::Dusty => Floor::Dusty,
        }
    }
}

/// A simulated walk: where, who, on what floor, which seed, how long. A command changes a
/// default with `#[command(mut_arg("world", |a| a.default_value(...)))]`.
#[derive(Debug, Clone, clap::Args)]
pub struct WalkArgs {
    /// A built-in world (corner, corner-push, obstacle-course, thesis-course, hallway) or a world
    /// TOML file.
    #[arg(long, default_value = "obstacle-course")]
    pub world: String,
    /// A built-in user (sighted, impaired, blind, tester), goggles-CLASS-SEED (the person of that
    /// seed in the goggles population, CLASS low, middle or high brake compliance) or a user TOML
    /// file with the same keys.
    #[arg(long, default_value = "impaired")]
    pub user: String,
    #[arg(long, value_enum, default_value = "clean")]
    pub floor: FloorArg,
    /// Seed of every random stream of the walk (the user's individual traits, sensor noise).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Longest simulated time, s; the walk ends earlier when the user completes the route.
    #[arg(long)]
    pub duration: Option<f64>,
}

impl WalkArgs {
    /// The simulator's settings of this walk (`default_duration_s` when no `--duration`), depth
    /// and RGB frames at `frame_rate_hz`.
    pub fn settings(&self, default_duration_s: f64, frame_rate_hz: f64) -> Result<SimSettings> {
        let mut s = SimSettings::new(
            &self.world,
            self.floor.into(),
            user_profile(&self.user)?,
            self.seed,
            self.duration.unwrap_or(default_duration_s),
        );
        s.frame_rate_hz = frame_rate_hz;
        s.rgb_rate_hz = frame_rate_hz;
        Ok(s)
    }
}

/// A built-in profile name or a TOML file of a profile.
pub fn user_profile(spec: &str) -> Result<UserProfile> {
    if let Some(p) = UserProfile::builtin(spec) {
        return Ok(p);
    }
    if let Some(p) = population_member(spec) {
        return Ok(p);
    }
    let path = Path::new(spec);
    if !path.exists() {
        bail!(
            "unknown user `{spec}`: expected sighted, impaired, blind, tester, goggles-CLASS-SEED (a person of the goggles population: CLASS low, middle or high compliance), or a user TOML file"
        );
    }
    Ok(rollator::config::load_toml::<UserProfile>(path)?)
}

/// `goggles-CLASS-SEED`: the person `experiment course --population CLASS` walks in the trial of
/// that seed.
fn population_member(spec: &str) -> Option<UserProfile> {
    use rollator::sim::population::{ComplianceClass, Population};
    let rest = spec.strip_prefix("goggles-")?;
    let (class, seed) = rest.split_once('-')?;
    let class = ComplianceClass::ALL
        .into_iter()
        .find(|c| c.name() == class)?;
    Some(Population::goggles(class).draw(seed.parse().ok()?))
}

/// `--tags surveyed|FILE`: FastSLAM localizes on a known tag map, the world's surveyed tags
/// (1 cm) or a tags.toml.
pub fn use_known_tags(
    spec: &str,
    world: &str,
    config: &mut RunConfig,
    calibration: &mut Calibration,
) -> Result<()> {
    calibration.tags = Some(match spec {
        "surveyed" => World::load(world)?.surveyed_tags(0.01),
        file => rollator::config::load_toml(Path::new(file)).map_err(|e| anyhow!("{e}"))?,
    });
    config.localizer.fastslam.mode = FastSlamMode::Localization;
    Ok(())
}

/// A value enum whose unknown names are reported as "unknown WHAT `name`: expected one of ...",
/// its values listed by `--help`: `#[arg(value_parser = named::<LocalizerKind>("localizer"))]`.
#[derive(Debug)]
pub struct Named<E> {
    what: &'static str,
    kind: PhantomData<fn() -> E>,
}

impl<E> Clone for Named<E> {
    fn clone(&self) -> Self {
        named(self.what)
    }
}

pub fn named<E>(what: &'static str) -> Named<E> {
    Named {
        what,
        kind: PhantomData,
    }
}

impl<E: ValueEnum + Clone + Send + Sync + 'static> TypedValueParser for Named<E> {
    type Value = E;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        _arg: Option<&clap::Arg>,
        value: &OsStr,
    ) -> std::result::Result<E, clap::Error> {
        let name = value.to_string_lossy();
        E::from_str(&name, false).map_err(|_| {
            let known: Vec<String> = E::value_variants()
                .iter()
                .filter_map(|v| v.to_possible_value())
                .map(|p| p.get_name().to_string())
                .collect();
            clap::Error::raw(
                clap::error::ErrorKind::InvalidValue,
                format!(
                    "unknown {} `{name}`: expected one of {}\n",
                    self.what,
                    known.join(", ")
                ),
            )
            .with_cmd(cmd)
        })
    }

    fn possible_values(&self) -> Option<Box<dyn Iterator<Item = PossibleValue> + '_>> {
        Some(Box::new(
            E::value_variants()
                .iter()
                .filter_map(|v| v.to_possible_value()),
        ))
    }
}

/// One localizer, or `all` of them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LocalizerChoice {
    One(LocalizerKind),
    All,
}

impl LocalizerChoice {
    pub fn kinds(self) -> Vec<LocalizerKind> {
        match self {
            LocalizerChoice::One(k) => vec![k],
            LocalizerChoice::All => LocalizerKind::ALL.to_vec(),
        }
    }
}

impl ValueEnum for LocalizerChoice {
    fn value_variants<'a>() -> &'a [Self] {
        &[
            LocalizerChoice::One(LocalizerKind::DeadReckoning),
            LocalizerChoice::One(LocalizerKind::HistogramPf),
            LocalizerChoice::One(LocalizerKind::FastSlam1),
            LocalizerChoice::One(LocalizerKind::FastSlam2),
            LocalizerChoice::One(LocalizerKind::ScanMatching),
            LocalizerChoice::All,
        ]
    }

    fn to_possible_value(&self) -> Option<PossibleValue> {
        match self {
            LocalizerChoice::One(k) => k.to_possible_value(),
            LocalizerChoice::All => Some(PossibleValue::new("all").help("Every localizer")),
        }
    }
}

/// A summary (or metrics) as written to a JSON file, with the configuration it was made with
/// (`"config": "/abs/rollator.toml"` or `"config": "built-in"`).
#[derive(Debug, serde::Serialize)]
pub struct WithConfig<'a, T> {
    #[serde(flatten)]
    pub inner: &'a T,
    pub config: &'a ConfigOrigin,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_localizer_and_all_are_choices() {
        let kinds: Vec<_> = LocalizerChoice::value_variants()
            .iter()
            .filter_map(|c| match c {
                LocalizerChoice::One(k) => Some(*k),
                LocalizerChoice::All => None,
            })
            .collect();
        assert_eq!(kinds, LocalizerKind::ALL);
        assert_eq!(
            LocalizerChoice::from_str("all", false),
            Ok(LocalizerChoice::All)
        );
        assert_eq!(
            LocalizerChoice::from_str("fastslam2", false),
            Ok(LocalizerChoice::One(LocalizerKind::FastSlam2))
        );
    }
}
