//! A recording as an MCAP file for Foxglove (and any MCAP reader): the recorded streams (truth,
//! depth and colour images, recorded brake commands, landmarks, collisions) and what the
//! pipeline makes of them when replayed (the estimated pose, the frame's obstacle points, the
//! map, the commands it sends), all on the recording's clock. Messages are JSON with Foxglove's
//! well-known schema names, so its 3D, Image, Plot and Log panels read them as they are.

use crate::dataset::{Dataset, ReadOptions};
use crate::geometry::Pose2;
use crate::pipeline::{Flow, Observer, Pipeline, StepView, TagStage};
use crate::progress::Progress;
use crate::sensors::Sample;
use base64::Engine;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::path::Path;

/// The world frame every pose, map and point is in; the cameras' frames for the images.
pub const WORLD_FRAME: &str = "world";

#[derive(Debug, thiserror::Error)]
pub enum McapExportError {
    #[error(transparent)]
    Replay(#[from] crate::runs::replay::ReplayError),
    #[error(transparent)]
    Dataset(#[from] crate::dataset::DatasetError),
    #[error("{file}: {message}")]
    Write { file: String, message: String },
    #[error("{file}:{line}: {message}")]
    Line {
        file: String,
        line: usize,
        message: String,
    },
}

/// What was written: messages per topic, the clock's span.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct McapSummary {
    pub messages: BTreeMap<String, u64>,
    pub start_s: f64,
    pub end_s: f64,
    pub bytes: u64,
}

/// A topic: its name and schema (name and JSON Schema).
struct Topic {
    name: &'static str,
    schema: &'static str,
    definition: Value,
}

fn topics() -> Vec<Topic> {
    let time = json!({"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}});
    let vec3 = json!({"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}});
    let quat = json!({"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}}});
    let pose = json!({"type": "object", "properties": {"position": vec3, "orientation": quat}});
    let bytes = json!({"type": "string", "contentEncoding": "base64"});
    let field = json!({"type": "object", "properties": {"name": {"type": "string"}, "offset": {"type": "integer"}, "type": {"type": "integer"}}});
    let pose_in_frame = json!({"type": "object", "properties": {"timestamp": time, "frame_id": {"type": "string"}, "pose": pose}});
    let raw_image = json!({"type": "object", "properties": {"timestamp": time, "frame_id": {"type": "string"}, "width": {"type": "integer"}, "height": {"type": "integer"}, "encoding": {"type": "string"}, "step": {"type": "integer"}, "data": bytes}});
    let brakes = json!({"type": "object", "properties": {"timestamp": time, "left": {"type": "number"}, "right": {"type": "number"}}});
    vec![
        Topic {
            name: "/walker/truth",
            schema: "foxglove.PoseInFrame",
            definition: pose_in_frame.clone(),
        },
        Topic {
            name: "/walker/estimate",
            schema: "foxglove.PoseInFrame",
            definition: pose_in_frame,
        },
        Topic {
            name: "/kinect/depth",
            schema: "foxglove.RawImage",
            definition: raw_image.clone(),
        },
        Topic {
            name: "/kinect/rgb",
            schema: "foxglove.RawImage",
            definition: raw_image,
        },
        Topic {
            name: "/obstacles",
            schema: "foxglove.PointCloud",
            definition: json!({"type": "object", "properties": {"timestamp": time, "frame_id": {"type": "string"}, "pose": pose, "point_stride": {"type": "integer"}, "fields": {"type": "array", "items": field}, "data": bytes}}),
        },
        Topic {
            name: "/map",
            schema: "foxglove.Grid",
            definition: json!({"type": "object", "properties": {"timestamp": time, "frame_id": {"type": "string"}, "pose": pose, "column_count": {"type": "integer"}, "cell_size": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}}}, "row_stride": {"type": "integer"}, "cell_stride": {"type": "integer"}, "fields": {"type": "array", "items": field}, "data": bytes}}),
        },
        Topic {
            name: "/brakes/recorded",
            schema: "rollator.BrakeCommand",
            definition: brakes.clone(),
        },
        Topic {
            name: "/brakes/replayed",
            schema: "rollator.BrakeCommand",
            definition: brakes,
        },
        Topic {
            name: "/landmarks",
            schema: "rollator.LandmarkObservation",
            definition: json!({"type": "object", "properties": {"timestamp": time, "id": {"type": "integer"}, "range_m": {"type": "number"}, "bearing_rad": {"type": "number"}}}),
        },
        Topic {
            name: "/collisions",
            schema: "foxglove.Log",
            definition: json!({"type": "object", "properties": {"timestamp": time, "level": {"type": "integer"}, "message": {"type": "string"}, "name": {"type": "string"}, "file": {"type": "string"}, "line": {"type": "integer"}}}),
        },
    ]
}

/// Seconds on the recording's clock as MCAP's nanoseconds (times before 0 are clamped to 0).
fn nanos(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}

fn stamp(t: f64) -> Value {
    let ns = nanos(t);
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}

fn pose_json(p: &Pose2) -> Value {
    let (s, c) = (0.5 * p.heading).sin_cos();
    json!({"position": {"x": p.x, "y": p.y, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": s, "w": c}})
}

fn b64(bytes: &[u8]) -> String {
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

/// One message before it is written: topic index, time, JSON.
struct Pending {
    topic: usize,
    t: f64,
    json: Value,
}

/// Collects the replay's messages: the estimate, the points and the commands every frame, the
/// map every `map_period_s`.
struct Collector {
    out: Vec<Pending>,
    map_period_s: f64,
    next_map_t: f64,
}

const ESTIMATE: usize = 1;
const OBSTACLES: usize = 4;
const MAP: usize = 5;
const REPLAYED: usize = 7;

impl Observer for Collector {
    fn step(&mut self, step: &StepView<'_>) -> Flow {
        let t = step.input.depth.t;
        let pose = step.report.pose;
        self.out.push(Pending {
            topic: ESTIMATE,
            t,
            json: json!({"timestamp": stamp(t), "frame_id": WORLD_FRAME, "pose": pose_json(&pose)}),
        });
        if step.report.points > 0 {
            let mut data = Vec::with_capacity(12 * step.report.points);
            for p in step.pipeline.last_points() {
                let w = pose.transform_point(*p);
                for v in [w.x as f32, w.y as f32, 0.0f32] {
                    data.extend_from_slice(&v.to_le_bytes());
                }
            }
            self.out.push(Pending {
                topic: OBSTACLES,
                t,
                json: json!({
                    "timestamp": stamp(t), "frame_id": WORLD_FRAME,
                    "pose": pose_json(&Pose2::default()), "point_stride": 12,
                    // foxglove.NumericType FLOAT32 = 7
                    "fields": [{"name": "x", "offset": 0, "type": 7}, {"name": "y", "offset": 4, "type": 7}, {"name": "z", "offset": 8, "type": 7}],
                    "data": b64(&data),
                }),
            });
        }
        self.out.push(Pending {
            topic: REPLAYED,
            t,
            json: json!({"timestamp": stamp(t), "left": step.command.left, "right": step.command.right}),
        });
        if t >= self.next_map_t {
            self.next_map_t = t + self.map_period_s;
            self.out.push(Pending {
                topic: MAP,
                t,
                json: grid_json(t, step.pipeline),
            });
        }
        Flow::Continue
    }
}

/// The pipeline's map as a Foxglove grid: 0 free or unknown, 100 occupied, one byte a cell.
fn grid_json(t: f64, pipeline: &Pipeline) -> Value {
    let g = pipeline.grid();
    let n = g.side();
    let mut data = vec![0u8; n * n];
    for iy in 0..n {
        for ix in 0..n {
            if g.is_occupied(ix, iy) {
                data[iy * n + ix] = 100;
            }
        }
    }
    let corner = g.cell_centre(0, 0) - nalgebra::Vector2::repeat(0.5 * g.cell_m());
    json!({
        "timestamp": stamp(t), "frame_id": WORLD_FRAME,
        "pose": pose_json(&Pose2::new(corner.x, corner.y, 0.0)),
        "column_count": n, "cell_size": {"x": g.cell_m(), "y": g.cell_m()},
        "row_stride": n, "cell_stride": 1,
        // foxglove.NumericType UINT8 = 1
        "fields": [{"name": "occupied", "offset": 0, "type": 1}],
        "data": b64(&data),
    })
}

/// A recorded sample as its message, if it has one.
fn sample_message(sample: Sample) -> Option<Pending> {
    match sample {
        Sample::GroundTruth(g) => Some(Pending {
            topic: 0,
            t: g.t,
            json: json!({"timestamp": stamp(g.t), "frame_id": WORLD_FRAME, "pose": pose_json(&crate::geometry::pose2_from_pose3(&g.pose))}),
        }),
        Sample::Depth(d) => {
            // 16UC1, millimetres (the Kinect's own unit), 0 where there is no return.
            let mut data = Vec::with_capacity(2 * d.image.metres.len());
            for m in &d.image.metres {
                let mm = (f64::from(*m) * 1000.0).round().clamp(0.0, 65535.0) as u16;
                data.extend_from_slice(&mm.to_le_bytes());
            }
            Some(Pending {
                topic: 2,
                t: d.t,
                json: json!({"timestamp": stamp(d.t), "frame_id": "kinect_depth", "width": d.image.width, "height": d.image.height, "encoding": "16UC1", "step": 2 * d.image.width, "data": b64(&data)}),
            })
        }
        Sample::Rgb(c) => Some(Pending {
            topic: 3,
            t: c.t,
            json: json!({"timestamp": stamp(c.t), "frame_id": "kinect_rgb", "width": c.image.width, "height": c.image.height, "encoding": "rgb8", "step": 3 * c.image.width, "data": b64(&c.image.data)}),
        }),
        Sample::Landmark(l) => Some(Pending {
            topic: 8,
            t: l.t,
            json: json!({"timestamp": stamp(l.t), "id": l.id, "range_m": l.range, "bearing_rad": l.bearing}),
        }),
        _ => None,
    }
}

/// The recorded brake commands, and the collision events of `collisions.txt`.
fn recorded_events(dataset: &Dataset, out: &mut Vec<Pending>) -> Result<(), McapExportError> {
    for b in dataset.brake_commands() {
        out.push(Pending {
            topic: 6,
            t: b.t,
            json: json!({"timestamp": stamp(b.t), "left": b.left, "right": b.right}),
        });
    }
    let collisions = dataset.dir().join("collisions.txt");
    if collisions.is_file() {
        read_collisions(&collisions, out)?;
    }
    Ok(())
}

/// The collision events of a run's `collisions.txt` (lines of class `event`) as warnings.
fn read_collisions(file: &Path, out: &mut Vec<Pending>) -> Result<(), McapExportError> {
    let name = file.display().to_string();
    let text = std::fs::read_to_string(file).map_err(|e| McapExportError::Write {
        file: name.clone(),
        message: format!("cannot read: {e}"),
    })?;
    for (k, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let f: Vec<&str> = line.split_whitespace().collect();
        let bad = |message: &str| McapExportError::Line {
            file: name.clone(),
            line: k + 1,
            message: message.to_string(),
        };
        if f.len() < 11 {
            return Err(bad("expected 11 fields: timestamp category x y solid speed_before yaw_rate_before speed_change heading_change class episode"));
        }
        let t: f64 = f[0]
            .parse()
            .map_err(|_| bad("the timestamp is not a number"))?;
        if !t.is_finite() {
            return Err(bad("the timestamp is not finite"));
        }
        if f[9] != "event" {
            continue;
        }
        out.push(Pending {
            topic: 9,
            t,
            json: json!({
                // foxglove.LogLevel WARNING = 3
                "timestamp": stamp(t), "level": 3, "name": "collision",
                "message": format!("{} collision event at x {} y {} (obstacle {}), speed before {} m/s", f[1], f[2], f[3], f[4], f[5]),
                "file": "collisions.txt", "line": k + 1,
            }),
        });
    }
    Ok(())
}

/// Writes `dataset` and its replay through `pipeline` (with the tag detector `tags`) to `out`,
/// the map drawn every `map_period_s`. Messages are written in time order, ties in topic order.
/// The replay's messages and the recorded events are small and held; the recorded samples
/// (the images) are streamed, one at a time, between them.
pub fn export_mcap(
    dataset: &Dataset,
    pipeline: Pipeline,
    tags: Option<TagStage>,
    controller: &str,
    map_period_s: f64,
    out: &Path,
    progress: &dyn Progress,
) -> Result<McapSummary, McapExportError> {
    let mut collector = Collector {
        out: Vec::new(),
        map_period_s,
        next_map_t: f64::NEG_INFINITY,
    };
    crate::runs::replay::replay_observed(
        dataset,
        pipeline,
        tags,
        controller,
        progress,
        &mut collector,
    )?;
    let mut held = collector.out;
    recorded_events(dataset, &mut held)?;
    held.sort_by(time_order);
    // Written beside `out` under another name and renamed once complete: an export that fails
    // half way leaves nothing behind, and an older file at `out` stays as it was until then.
    let partial = partial_path(out);
    let written = write_messages(dataset, held, &partial).and_then(|summary| {
        std::fs::rename(&partial, out).map_err(|e| write_error(out, &e))?;
        Ok(summary)
    });
    if written.is_err() {
        let _ = std::fs::remove_file(&partial);
    }
    written
}

/// The file's message order: time, ties in topic order.
fn time_order(a: &Pending, b: &Pending) -> std::cmp::Ordering {
    a.t.total_cmp(&b.t).then(a.topic.cmp(&b.topic))
}

/// `out` with `.partial` appended to its file name.
fn partial_path(out: &Path) -> std::path::PathBuf {
    let mut name = out.file_name().unwrap_or_default().to_os_string();
    name.push(".partial");
    out.with_file_name(name)
}

fn write_error(file: &Path, e: &dyn std::fmt::Display) -> McapExportError {
    McapExportError::Write {
        file: file.display().to_string(),
        message: e.to_string(),
    }
}

/// The held messages and the recorded samples, merged in time order, into `out`.
fn write_messages(
    dataset: &Dataset,
    held: Vec<Pending>,
    out: &Path,
) -> Result<McapSummary, McapExportError> {
    let mut w = McapWriter::create(out)?;
    let mut held = held.into_iter().peekable();
    let options = ReadOptions {
        rgb: true,
        landmarks: true,
        ..ReadOptions::default()
    };
    for sample in dataset.samples(options) {
        let Some(m) = sample_message(sample?) else {
            continue;
        };
        while let Some(h) = held.next_if(|h| time_order(h, &m).is_lt()) {
            w.put(&h)?;
        }
        w.put(&m)?;
    }
    for h in held {
        w.put(&h)?;
    }
    w.finish()
}

/// The MCAP file being written: its channels, a sequence number and a count per topic.
struct McapWriter {
    writer: mcap::Writer<std::io::BufWriter<std::fs::File>>,
    file: std::path::PathBuf,
    channels: Vec<u16>,
    names: Vec<&'static str>,
    sequence: Vec<u32>,
    counts: BTreeMap<String, u64>,
    span: Option<(f64, f64)>,
}

impl McapWriter {
    fn error(&self, e: &dyn std::fmt::Display) -> McapExportError {
        write_error(&self.file, e)
    }

    fn create(out: &Path) -> Result<Self, McapExportError> {
        let err = |e: &dyn std::fmt::Display| write_error(out, e);
        let f = std::fs::File::create(out).map_err(|e| err(&e))?;
        let mut writer = mcap::WriteOptions::new()
            .profile("")
            .library(concat!("rollator ", env!("CARGO_PKG_VERSION")))
            .create(std::io::BufWriter::new(f))
            .map_err(|e| err(&e))?;
        let topics = topics();
        let mut channels = Vec::new();
        for t in &topics {
            let schema = serde_json::to_vec(&t.definition).map_err(|e| err(&e))?;
            let id = writer
                .add_schema(t.schema, "jsonschema", &schema)
                .map_err(|e| err(&e))?;
            channels.push(
                writer
                    .add_channel(id, t.name, "json", &BTreeMap::new())
                    .map_err(|e| err(&e))?,
            );
        }
        Ok(McapWriter {
            writer,
            file: out.to_path_buf(),
            channels,
            names: topics.iter().map(|t| t.name).collect(),
            sequence: vec![0; topics.len()],
            counts: BTreeMap::new(),
            span: None,
        })
    }

    fn put(&mut self, p: &Pending) -> Result<(), McapExportError> {
        let data = serde_json::to_vec(&p.json).map_err(|e| self.error(&e))?;
        let header = mcap::records::MessageHeader {
            channel_id: self.channels[p.topic],
            sequence: self.sequence[p.topic],
            log_time: nanos(p.t),
            publish_time: nanos(p.t),
        };
        self.sequence[p.topic] += 1;
        if let Err(e) = self.writer.write_to_known_channel(&header, &data) {
            return Err(self.error(&e));
        }
        *self
            .counts
            .entry(self.names[p.topic].to_string())
            .or_default() += 1;
        self.span = Some(self.span.map_or((p.t, p.t), |(a, _)| (a, p.t)));
        Ok(())
    }

    fn finish(mut self) -> Result<McapSummary, McapExportError> {
        self.writer.finish().map_err(|e| self.error(&e))?;
        let bytes = std::fs::metadata(&self.file)
            .map_err(|e| self.error(&e))?
            .len();
        let (start_s, end_s) = self.span.unwrap_or((0.0, 0.0));
        Ok(McapSummary {
            messages: self.counts,
            start_s,
            end_s,
            bytes,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn collision_events_become_warnings_and_a_bad_line_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("collisions.txt");
        std::fs::write(
            &file,
            "# header\n2.5 wheel 1.0 2.0 7 0.8 0.1 -0.5 0.2 event 0\n3.0 wheel 1.0 2.0 7 0.1 0.0 -0.1 0.0 repeat 0\n",
        )
        .unwrap();
        let mut out = Vec::new();
        read_collisions(&file, &mut out).unwrap();
        // Only the event; the repeat of its episode is not another one.
        assert_eq!(out.len(), 1);
        assert_eq!(nanos(out[0].t), 2_500_000_000);
        assert_eq!(out[0].json["level"], 3);
        assert!(out[0].json["message"]
            .as_str()
            .unwrap()
            .starts_with("wheel collision event"));
        std::fs::write(&file, "# header\n2.5 wheel 1.0\n").unwrap();
        let e = read_collisions(&file, &mut out).unwrap_err().to_string();
        assert!(e.starts_with(&format!("{}:2:", file.display())), "{e}");
        std::fs::write(&file, "x wheel 1 2 7 0 0 0 0 event 0\n").unwrap();
        let e = read_collisions(&file, &mut out).unwrap_err().to_string();
        assert!(e.contains(":1: the timestamp is not a number"), "{e}");
    }

    #[test]
    fn poses_become_quaternions_about_z_and_times_nanoseconds() {
        let p = pose_json(&Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2));
        let (z, w) = (
            p["orientation"]["z"].as_f64().unwrap(),
            p["orientation"]["w"].as_f64().unwrap(),
        );
        assert!((z - 0.5f64.sqrt()).abs() < 1e-12 && (w - 0.5f64.sqrt()).abs() < 1e-12);
        assert_eq!(stamp(1.25), json!({"sec": 1, "nsec": 250_000_000}));
        assert_eq!(nanos(-1.0), 0);
    }
}
