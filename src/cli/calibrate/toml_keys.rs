//! Writes fitted values into an existing TOML file in place, keeping its comments and layout.

use anyhow::{anyhow, bail, Context, Result};
use rollator::config::RunConfig;
use std::path::Path;

/// Sets `table.key = value` for each pair in `file` (a run configuration), keeping each key's
/// trailing comment, adding missing keys and tables; checks that the result still parses as a
/// `RunConfig` before writing it.
pub fn set_keys(file: &Path, table: &[&str], values: &[(&str, f64)]) -> Result<()> {
    let text = match std::fs::read_to_string(file) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
        Err(e) => bail!("{}: cannot read: {e}", file.display()),
    };
    let mut doc: toml_edit::DocumentMut = text
        .parse()
        .with_context(|| format!("{}: not valid TOML", file.display()))?;
    let mut item = doc.as_item_mut();
    for name in table {
        let t = item
            .as_table_like_mut()
            .ok_or_else(|| anyhow!("{}: `{name}`'s parent is not a table", file.display()))?;
        if t.get(name).is_none() {
            let mut new = toml_edit::Table::new();
            new.set_implicit(true);
            t.insert(name, toml_edit::Item::Table(new));
        }
        item = t.get_mut(name).expect("just inserted");
    }
    let t = item
        .as_table_like_mut()
        .ok_or_else(|| anyhow!("{}: [{}] is not a table", file.display(), table.join(".")))?;
    for (key, v) in values {
        let mut value = toml_edit::Value::from(round_sig(*v));
        match t.get_mut(key).and_then(|i| i.as_value_mut()) {
            // Replaced in place: the key keeps the comment lines above it, the value its spacing
            // and trailing comment.
            Some(old) => {
                *value.decor_mut() = old.decor().clone();
                *old = value;
            }
            None => {
                t.insert(key, toml_edit::Item::Value(value));
            }
        }
    }
    let out = doc.to_string();
    rollator::config::parse_toml::<RunConfig>(file, &out)
        .map_err(|e| anyhow!("the updated configuration is not valid: {e}"))?;
    std::fs::write(file, out).with_context(|| format!("{}: cannot write", file.display()))
}

/// Four significant figures: a fitted value is not known better.
pub fn round_sig(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    let e = v.abs().log10().floor() as i32 - 3;
    let s = 10f64.powi(-e);
    (v * s).round() / s
}
