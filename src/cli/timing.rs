//! Results and what they cost, in separate files (see [`rollator::runs::wall_clock`]).

use anyhow::{Context, Result};
pub use rollator::runs::wall_clock::{split, timing_path};
use std::path::Path;

/// Writes `value` as pretty JSON (final newline) to `path` without its wall-clock fields, and
/// those to [`timing_path`] (when there are any).
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    let (results, timing) = split(serde_json::to_value(value)?);
    std::fs::write(path, serde_json::to_string_pretty(&results)? + "\n")
        .with_context(|| format!("{}: cannot write", path.display()))?;
    if !timing.is_null() {
        let t = timing_path(path);
        std::fs::write(&t, serde_json::to_string_pretty(&timing)? + "\n")
            .with_context(|| format!("{}: cannot write", t.display()))?;
    }
    Ok(())
}
