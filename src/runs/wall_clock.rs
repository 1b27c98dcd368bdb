//! Results and what they cost, in separate files: a seeded run's results are the same bits on
//! every run and thread count, its wall-clock figures never are. Every JSON result file `X.json`
//! is written without its wall-clock fields; those go, at the same places, to `X.timing.json`.

use serde_json::{Map, Value};
use std::path::{Path, PathBuf};

/// Fields that measure this machine's run rather than the run's results.
pub const WALL_CLOCK_KEYS: &[&str] = &[
    "step_ms_mean",
    "step_ms_max",
    "real_time_factor",
    "latency_ms_median",
    "latency_ms_mean",
    "latency_ms_max",
    "seconds_per_update",
    "wall_s",
    "localizer_s",
    "localizer_s_median",
];

/// `value` without its wall-clock fields, and those fields alone in the same structure
/// (`Value::Null` when there are none).
pub fn split(value: Value) -> (Value, Value) {
    match value {
        Value::Object(map) => {
            let (mut kept, mut timing) = (Map::new(), Map::new());
            for (k, v) in map {
                if WALL_CLOCK_KEYS.contains(&k.as_str()) {
                    timing.insert(k, v);
                } else {
                    let (v, t) = split(v);
                    if !t.is_null() {
                        timing.insert(k.clone(), t);
                    }
                    kept.insert(k, v);
                }
            }
            let timing = if timing.is_empty() {
                Value::Null
            } else {
                Value::Object(timing)
            };
            (Value::Object(kept), timing)
        }
        Value::Array(items) => {
            let (kept, timing): (Vec<Value>, Vec<Value>) = items.into_iter().map(split).unzip();
            let timing = if timing.iter().all(Value::is_null) {
                Value::Null
            } else {
                Value::Array(timing)
            };
            (Value::Array(kept), timing)
        }
        other => (other, Value::Null),
    }
}

/// `X.timing.json` beside `X.json`.
pub fn timing_path(path: &Path) -> PathBuf {
    let stem = path
        .file_stem()
        .map_or_else(Default::default, |s| s.to_string_lossy().into_owned());
    path.with_file_name(format!("{stem}.timing.json"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn wall_clock_fields_move_out_at_their_places_and_results_stay() {
        let v = json!({
            "seed": 3,
            "step_ms_mean": 1.5,
            "rows": [{"ate": 0.1, "seconds_per_update": 2e-6}, {"ate": 0.2}],
            "inner": {"collisions": 2},
        });
        let (kept, timing) = split(v);
        assert_eq!(
            kept,
            json!({"seed": 3, "rows": [{"ate": 0.1}, {"ate": 0.2}], "inner": {"collisions": 2}})
        );
        assert_eq!(
            timing,
            json!({"step_ms_mean": 1.5, "rows": [{"seconds_per_update": 2e-6}, null]})
        );
        assert_eq!(split(json!({"a": [1, 2]})).1, Value::Null);
        assert_eq!(
            timing_path(Path::new("out/metrics.json")),
            Path::new("out/metrics.timing.json")
        );
    }
}
