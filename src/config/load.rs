//! Reading TOML with serde, rejecting unknown keys, and reporting problems by file, line and key.

use serde::de::DeserializeOwned;
use std::fmt;
use std::path::{Path, PathBuf};

/// One thing wrong with a configuration file.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// Dotted key path, e.g. `damping.linear_n_s_per_m`; empty when the problem is the whole file.
    pub key: String,
    /// 1-based line in the file, where it could be found.
    pub line: Option<usize>,
    pub message: String,
}

/// Everything wrong with one configuration file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub struct ConfigError {
    pub file: PathBuf,
    pub problems: Vec<Problem>,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, p) in self.problems.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{}", self.file.display())?;
            if let Some(line) = p.line {
                write!(f, ":{line}")?;
            }
            if p.key.is_empty() {
                write!(f, ": {}", p.message)?;
            } else {
                write!(f, ": key `{}`: {}", p.key, p.message)?;
            }
        }
        Ok(())
    }
}

impl ConfigError {
    pub fn single(file: &Path, key: &str, line: Option<usize>, message: impl Into<String>) -> Self {
        ConfigError {
            file: file.to_path_buf(),
            problems: vec![Problem {
                key: key.to_string(),
                line,
                message: message.into(),
            }],
        }
    }
}

/// Collects range problems while a parsed configuration is checked.
#[derive(Debug, Default)]
pub struct Validator {
    prefix: Vec<String>,
    pub problems: Vec<Problem>,
}

impl Validator {
    pub fn new() -> Self {
        Self::default()
    }

    /// Runs `f` with `table` pushed onto the key path.
    pub fn section(&mut self, table: &str, f: impl FnOnce(&mut Validator)) {
        self.prefix.push(table.to_string());
        f(self);
        self.prefix.pop();
    }

    pub fn key(&self, name: &str) -> String {
        let mut k = self.prefix.join(".");
        if !k.is_empty() {
            k.push('.');
        }
        k.push_str(name);
        k
    }

    /// Records a problem unless `ok`.
    pub fn check(&mut self, ok: bool, name: &str, expected: &str, found: impl fmt::Display) {
        if !ok {
            let key = self.key(name);
            self.problems.push(Problem {
                key,
                line: None,
                message: format!("expected {expected}, found {found}"),
            });
        }
    }

    pub fn positive(&mut self, name: &str, v: f64) {
        self.check(v.is_finite() && v > 0.0, name, "a positive number", v);
    }

    pub fn non_negative(&mut self, name: &str, v: f64) {
        self.check(v.is_finite() && v >= 0.0, name, "a number >= 0", v);
    }

    /// `lo <= v <= hi`.
    pub fn within(&mut self, name: &str, v: f64, lo: f64, hi: f64) {
        self.check(
            v.is_finite() && v >= lo && v <= hi,
            name,
            &format!("a number in [{lo}, {hi}]"),
            v,
        );
    }

    /// `small < large`, reported on `large_name`.
    pub fn ordered(&mut self, small_name: &str, small: f64, large_name: &str, large: f64) {
        let expected = format!("a value greater than `{}` ({small})", self.key(small_name));
        self.check(large > small, large_name, &expected, large);
    }

    pub fn finish(self, file: &Path, text: &str) -> Result<(), ConfigError> {
        if self.problems.is_empty() {
            return Ok(());
        }
        let problems = self
            .problems
            .into_iter()
            .map(|mut p| {
                p.line = p.line.or_else(|| line_of_key(text, &p.key));
                p
            })
            .collect();
        Err(ConfigError {
            file: file.to_path_buf(),
            problems,
        })
    }
}

/// A configuration that can check its own value ranges.
pub trait Validate {
    fn validate(&self, v: &mut Validator);
}

/// Parses `text` (the contents of `file`) as `T`, then validates it.
pub fn parse_toml<T: DeserializeOwned + Validate>(
    file: &Path,
    text: &str,
) -> Result<T, ConfigError> {
    parse_toml_with(file, text, line_of_key)
}

/// [`parse_toml`] with a file format's own way of finding the line a key path is written on
/// (a world file's `[[wall]]` entries need indices, for example).
pub fn parse_toml_with<T: DeserializeOwned + Validate>(
    file: &Path,
    text: &str,
    line_of: fn(&str, &str) -> Option<usize>,
) -> Result<T, ConfigError> {
    let de = toml::Deserializer::new(text);
    let value: T = serde_path_to_error::deserialize(de).map_err(|e| {
        let key = e.path().to_string();
        let key = if key == "." { String::new() } else { key };
        let inner = e.into_inner();
        let line = inner
            .span()
            .map(|s| line_of_offset(text, s.start))
            .or_else(|| line_of(text, &key));
        ConfigError {
            file: file.to_path_buf(),
            problems: vec![Problem {
                key,
                line,
                message: inner.message().trim().to_string(),
            }],
        }
    })?;
    let mut v = Validator::new();
    value.validate(&mut v);
    for p in &mut v.problems {
        if p.line.is_none() {
            p.line = line_of(text, &p.key);
        }
    }
    v.finish(file, text)?;
    Ok(value)
}

/// Reads and parses a TOML file as `T`.
pub fn load_toml<T: DeserializeOwned + Validate>(file: &Path) -> Result<T, ConfigError> {
    let text = std::fs::read_to_string(file)
        .map_err(|e| ConfigError::single(file, "", None, format!("cannot read the file: {e}")))?;
    parse_toml(file, &text)
}

fn line_of_offset(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())]
        .bytes()
        .filter(|&b| b == b'\n')
        .count()
        + 1
}

/// Finds the line that sets a dotted key, looking inside the right `[table]`. A best effort for
/// messages: returns `None` when the key is not written out (a default was used).
pub fn line_of_key(text: &str, key: &str) -> Option<usize> {
    if key.is_empty() {
        return None;
    }
    let parts: Vec<&str> = key.split('.').collect();
    // Try every split of the path into table + dotted key.
    for split in (0..parts.len()).rev() {
        let table = parts[..split].join(".");
        let rest = parts[split..].join(".");
        let mut in_table = table.is_empty();
        for (i, raw) in text.lines().enumerate() {
            let line = raw.trim();
            if line.starts_with('[') {
                let name = line.trim_matches(|c| c == '[' || c == ']').trim();
                in_table = name == table;
                continue;
            }
            if in_table {
                if let Some((k, _)) = line.split_once('=') {
                    let k = k.trim().trim_matches('"');
                    if k == rest {
                        return Some(i + 1);
                    }
                }
            }
        }
        // A table header itself, e.g. a problem with a whole section.
        if split == parts.len() {
            continue;
        }
    }
    let header = format!("[{key}]");
    text.lines().position(|l| l.trim() == header).map(|i| i + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(serde::Deserialize, Debug)]
    #[serde(deny_unknown_fields)]
    struct Inner {
        mass_kg: f64,
    }
    #[derive(serde::Deserialize, Debug)]
    #[serde(deny_unknown_fields)]
    struct Outer {
        body: Inner,
    }
    impl Validate for Outer {
        fn validate(&self, v: &mut Validator) {
            v.section("body", |v| v.positive("mass_kg", self.body.mass_kg));
        }
    }

    #[test]
    fn unknown_key_names_file_line_and_key() {
        let text = "[body]\nmass_kg = 3.0\nmas_kg = 2.0\n";
        let e = parse_toml::<Outer>(Path::new("w.toml"), text).unwrap_err();
        let s = e.to_string();
        assert!(s.starts_with("w.toml:3"), "{s}");
        assert!(s.contains("mas_kg"), "{s}");
    }

    #[test]
    fn out_of_range_value_names_key_and_expectation() {
        let text = "# comment\n[body]\nmass_kg = -3.0\n";
        let e = parse_toml::<Outer>(Path::new("w.toml"), text).unwrap_err();
        let s = e.to_string();
        assert_eq!(
            s,
            "w.toml:3: key `body.mass_kg`: expected a positive number, found -3"
        );
    }

    #[test]
    fn wrong_type_names_the_key() {
        let text = "[body]\nmass_kg = \"heavy\"\n";
        let e = parse_toml::<Outer>(Path::new("w.toml"), text).unwrap_err();
        assert_eq!(e.problems[0].key, "body.mass_kg");
        assert_eq!(e.problems[0].line, Some(2));
    }

    #[test]
    fn missing_key_is_reported() {
        let e = parse_toml::<Outer>(Path::new("w.toml"), "[body]\n").unwrap_err();
        assert!(e.to_string().contains("mass_kg"), "{e}");
    }

    #[test]
    fn unreadable_file_names_the_file() {
        let e = load_toml::<Outer>(Path::new("/nonexistent/x.toml")).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("/nonexistent/x.toml: cannot read"),
            "{e}"
        );
    }
}
