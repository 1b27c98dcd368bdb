//! Which run configuration a command uses: the file named on the command line, else
//! `./rollator.toml` when the current directory has one, else the copy compiled into the binary.

use super::run::{ConfigErrors, LoadedConfig};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::{Path, PathBuf};

/// The file looked for in the current directory when no configuration is named.
pub const CONFIG_FILE_NAME: &str = "rollator.toml";

/// Where a run configuration came from, as recorded in the files a run writes: the file's
/// absolute path, or `built-in` for the copy compiled into the binary.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(from = "String", into = "String")]
pub enum ConfigOrigin {
    File(PathBuf),
    Builtin,
}

impl ConfigOrigin {
    /// How the built-in configuration is written.
    pub const BUILTIN_NAME: &'static str = "built-in";
}

impl fmt::Display for ConfigOrigin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ConfigOrigin::File(p) => write!(f, "{}", p.display()),
            ConfigOrigin::Builtin => f.write_str(Self::BUILTIN_NAME),
        }
    }
}

impl From<ConfigOrigin> for String {
    fn from(o: ConfigOrigin) -> String {
        o.to_string()
    }
}

impl From<String> for ConfigOrigin {
    fn from(s: String) -> ConfigOrigin {
        if s == ConfigOrigin::BUILTIN_NAME {
            ConfigOrigin::Builtin
        } else {
            ConfigOrigin::File(PathBuf::from(s))
        }
    }
}

impl LoadedConfig {
    /// The run configuration a command uses: `explicit` (`--config FILE`) when given, else
    /// `./rollator.toml` when the current directory has one, else [`LoadedConfig::builtin`].
    /// Calibration paths in a file are relative to that file, found or named.
    pub fn discover(explicit: Option<&Path>) -> Result<(LoadedConfig, ConfigOrigin), ConfigErrors> {
        Self::discover_in(explicit, Path::new(""))
    }

    /// [`LoadedConfig::discover`] looking for `rollator.toml` in `dir` instead of the current
    /// directory (an explicit file is taken as given).
    pub fn discover_in(
        explicit: Option<&Path>,
        dir: &Path,
    ) -> Result<(LoadedConfig, ConfigOrigin), ConfigErrors> {
        let file = match explicit {
            Some(p) => p.to_path_buf(),
            None => {
                let found = dir.join(CONFIG_FILE_NAME);
                if !found.is_file() {
                    return Ok((LoadedConfig::builtin(), ConfigOrigin::Builtin));
                }
                found
            }
        };
        let loaded = LoadedConfig::load(&file)?;
        let absolute = std::path::absolute(&file).unwrap_or(file);
        Ok((loaded, ConfigOrigin::File(absolute)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped_dir() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR"))
    }

    #[test]
    fn an_empty_directory_gives_the_builtin() {
        let dir = std::env::temp_dir().join(format!("rollator-discover-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (c, origin) = LoadedConfig::discover_in(None, &dir).unwrap();
        assert_eq!(origin, ConfigOrigin::Builtin);
        assert_eq!(c, LoadedConfig::builtin());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_rollator_toml_in_the_directory_is_found_with_its_calibration() {
        let root = shipped_dir();
        let (c, origin) = LoadedConfig::discover_in(None, &root).unwrap();
        assert_eq!(origin, ConfigOrigin::File(root.join("rollator.toml")));
        assert_eq!(c.run, LoadedConfig::builtin().run);
        assert_eq!(c.calibration, LoadedConfig::builtin().calibration);
    }

    #[test]
    fn an_explicit_file_wins_and_its_errors_name_it() {
        let root = shipped_dir();
        let explicit = root.join("calibration/walker.toml");
        let e = LoadedConfig::discover_in(Some(&explicit), &root).unwrap_err();
        assert!(
            e.to_string().starts_with(&explicit.display().to_string()),
            "{e}"
        );
        let missing = Path::new("no/such/rollator.toml");
        let e = LoadedConfig::discover_in(Some(missing), &root).unwrap_err();
        assert!(e.to_string().starts_with("no/such/rollator.toml"), "{e}");
    }

    #[test]
    fn the_origin_is_written_as_a_path_or_built_in() {
        let file = ConfigOrigin::File(PathBuf::from("/walker/rollator.toml"));
        assert_eq!(
            serde_json::to_string(&file).unwrap(),
            "\"/walker/rollator.toml\""
        );
        assert_eq!(
            serde_json::to_string(&ConfigOrigin::Builtin).unwrap(),
            "\"built-in\""
        );
        for o in [file, ConfigOrigin::Builtin] {
            let back: ConfigOrigin =
                serde_json::from_str(&serde_json::to_string(&o).unwrap()).unwrap();
            assert_eq!(back, o);
        }
    }
}
