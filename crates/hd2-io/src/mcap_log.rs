//! The tracking log as MCAP (zstd chunks, JSON messages with JSON schemas), which Foxglove
//! opens without set-up:
//!
//! | topic | schema | content |
//! |---|---|---|
//! | `/tf` | `foxglove.FrameTransforms` | every arm base, joint frame and tip, and `handle` |
//! | `/handle/desired`, `/handle/actual` | `foxglove.PoseInFrame` | the desired and actual handle (frame `world`) |
//! | `/joints` | `hd2.JointStates` | `names`, `positions` of every joint of every arm |
//! | `/metrics` | `hd2.TrackMetrics` | the per-step numbers (plottable fields) |
//! | `/log` | `foxglove.Log` | warnings, with their times |
//!
//! Each arm's URDF is attached (`<arm>.urdf`); the device and the options are metadata. The
//! writer finishes a chunk every `flush_every` steps, so a killed run loses at most that
//! tail and the file stays readable up to there.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;

use hd2_core::device::DeviceModel;
use hd2_core::lie::Se3;
use hd2_core::track::StepRecord;
use mcap::records::MessageHeader;
use serde_json::{Value, json};

use crate::urdf::arm_to_urdf;

/// A failed write.
#[derive(Debug, thiserror::Error)]
#[error("MCAP log {path}: {message}")]
pub struct LogError {
    /// The file.
    pub path: String,
    /// What went wrong.
    pub message: String,
}

const TIME: &str = r#"{"type":"object","title":"time","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}}}"#;
const VEC3: &str = r#"{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}}"#;
const QUAT: &str = r#"{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}"#;

fn frame_transform_schema() -> String {
    format!(
        r#"{{"type":"object","title":"foxglove.FrameTransform","properties":{{"timestamp":{TIME},"parent_frame_id":{{"type":"string"}},"child_frame_id":{{"type":"string"}},"translation":{VEC3},"rotation":{QUAT}}}}}"#
    )
}

fn schemas() -> Vec<(&'static str, String)> {
    vec![
        (
            "foxglove.FrameTransforms",
            format!(
                r#"{{"type":"object","title":"foxglove.FrameTransforms","properties":{{"transforms":{{"type":"array","items":{}}}}}}}"#,
                frame_transform_schema()
            ),
        ),
        (
            "foxglove.PoseInFrame",
            format!(
                r#"{{"type":"object","title":"foxglove.PoseInFrame","properties":{{"timestamp":{TIME},"frame_id":{{"type":"string"}},"pose":{{"type":"object","properties":{{"position":{VEC3},"orientation":{QUAT}}}}}}}}}"#
            ),
        ),
        (
            "hd2.JointStates",
            format!(
                r#"{{"type":"object","title":"hd2.JointStates","description":"Every joint of every arm, radians (metres for prismatic joints)","properties":{{"timestamp":{TIME},"names":{{"type":"array","items":{{"type":"string"}}}},"positions":{{"type":"array","items":{{"type":"number"}}}}}}}}"#
            ),
        ),
        (
            "hd2.TrackMetrics",
            format!(
                r#"{{"type":"object","title":"hd2.TrackMetrics","description":"Per-step tracking measures; lengths in m, angles in rad","properties":{{"timestamp":{TIME},"t":{{"type":"number"}},"x":{VEC3},"x_desired":{VEC3},"axis":{VEC3},"tracking_error":{{"type":"number"}},"closure_error_midpoint":{{"type":"number"}},"closure_error_axis_angle":{{"type":"number"}},"closure_error_attachment":{{"type":"number"}},"sigma_min":{{"type":"number"}},"sigma_max":{{"type":"number"}},"condition":{{"type":["number","null"]}}}}}}"#
            ),
        ),
        (
            "foxglove.Log",
            format!(
                r#"{{"type":"object","title":"foxglove.Log","properties":{{"timestamp":{TIME},"level":{{"type":"integer","description":"0 UNKNOWN, 1 DEBUG, 2 INFO, 3 WARNING, 4 ERROR, 5 FATAL"}},"message":{{"type":"string"}},"name":{{"type":"string"}},"file":{{"type":"string"}},"line":{{"type":"integer","minimum":0}}}}}}"#
            ),
        ),
    ]
}

/// Topic → schema name, in the order the channels are created.
pub const TOPICS: [(&str, &str); 6] = [
    ("/tf", "foxglove.FrameTransforms"),
    ("/handle/desired", "foxglove.PoseInFrame"),
    ("/handle/actual", "foxglove.PoseInFrame"),
    ("/joints", "hd2.JointStates"),
    ("/metrics", "hd2.TrackMetrics"),
    ("/log", "foxglove.Log"),
];

/// The `device` metadata record of a log: the core's `DeviceInfo`, one entry per key (strings
/// as they are, every other value as its JSON text), so a log names its device with the same
/// keys as `hd2 info --json`.
fn device_metadata(model: &DeviceModel) -> Result<BTreeMap<String, String>, String> {
    let info = model.info().map_err(|e| e.to_string())?;
    let Value::Object(map) = serde_json::to_value(&info).map_err(|e| e.to_string())? else {
        return Err("the device info is not a record".into());
    };
    Ok(map
        .into_iter()
        .map(|(k, v)| {
            let text = match v {
                Value::String(s) => s,
                other => other.to_string(),
            };
            (k, text)
        })
        .collect())
}

fn stamp(t_ns: u64) -> Value {
    json!({ "sec": t_ns / 1_000_000_000, "nsec": t_ns % 1_000_000_000 })
}

fn pose_json(t: &Se3) -> (Value, Value) {
    let p = t.translation();
    let [w, x, y, z] = t.rotation().to_quaternion();
    (
        json!({"x": p.x, "y": p.y, "z": p.z}),
        json!({"x": x, "y": y, "z": z, "w": w}),
    )
}

fn vec_json(v: &nalgebra::Vector3<f64>) -> Value {
    json!({"x": v.x, "y": v.y, "z": v.z})
}

fn finite_or_null(x: f64) -> Value {
    if x.is_finite() { json!(x) } else { Value::Null }
}

/// An MCAP tracking log being written.
pub struct TrackLog<W: Write + Seek> {
    writer: mcap::Writer<W>,
    channels: BTreeMap<&'static str, u16>,
    sequence: u32,
    path: String,
    flush_every: usize,
    since_flush: usize,
    joint_names: Vec<String>,
}

impl TrackLog<BufWriter<File>> {
    /// Creates `path` and writes the schemas, channels, URDF attachments and metadata.
    pub fn create(
        path: &Path,
        model: &DeviceModel,
        metadata: BTreeMap<String, String>,
        flush_every: usize,
    ) -> Result<Self, LogError> {
        let file = File::create(path).map_err(|e| LogError {
            path: path.display().to_string(),
            message: format!("cannot create: {e}"),
        })?;
        Self::new(
            BufWriter::new(file),
            &path.display().to_string(),
            model,
            metadata,
            flush_every,
        )
    }
}

impl<W: Write + Seek> TrackLog<W> {
    /// Starts a log on any seekable writer.
    pub fn new(
        w: W,
        path: &str,
        model: &DeviceModel,
        metadata: BTreeMap<String, String>,
        flush_every: usize,
    ) -> Result<Self, LogError> {
        let err = |e: mcap::McapError| LogError {
            path: path.to_string(),
            message: e.to_string(),
        };
        let opts = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(1 << 20))
            .profile("")
            .library(format!("hd2 {}", env!("CARGO_PKG_VERSION")));
        let mut writer = opts.create(w).map_err(err)?;
        let mut schema_ids = BTreeMap::new();
        for (name, schema) in schemas() {
            schema_ids.insert(
                name,
                writer
                    .add_schema(name, "jsonschema", schema.as_bytes())
                    .map_err(err)?,
            );
        }
        let mut channels = BTreeMap::new();
        for (topic, schema) in TOPICS {
            let id = writer
                .add_channel(schema_ids[schema], topic, "json", &BTreeMap::new())
                .map_err(err)?;
            channels.insert(topic, id);
        }
        for a in model.arms() {
            let urdf = arm_to_urdf(&a.arm);
            writer
                .attach(&mcap::Attachment {
                    log_time: 0,
                    create_time: 0,
                    name: format!("{}.urdf", a.arm.name()),
                    media_type: "application/xml".into(),
                    data: std::borrow::Cow::Owned(urdf.into_bytes()),
                })
                .map_err(err)?;
        }
        let device = device_metadata(model).map_err(|message| LogError {
            path: path.to_string(),
            message,
        })?;
        writer
            .write_metadata(&mcap::records::Metadata {
                name: "device".into(),
                metadata: device,
            })
            .map_err(err)?;
        writer
            .write_metadata(&mcap::records::Metadata {
                name: "track".into(),
                metadata,
            })
            .map_err(err)?;
        let joint_names = model.joint_labels().concat();
        Ok(Self {
            writer,
            channels,
            sequence: 0,
            path: path.to_string(),
            flush_every: flush_every.max(1),
            since_flush: 0,
            joint_names,
        })
    }

    fn write(&mut self, topic: &str, t_ns: u64, value: &Value) -> Result<(), LogError> {
        let header = MessageHeader {
            channel_id: self.channels[topic],
            sequence: self.sequence,
            log_time: t_ns,
            publish_time: t_ns,
        };
        self.sequence = self.sequence.wrapping_add(1);
        let bytes = serde_json::to_vec(value).map_err(|e| LogError {
            path: self.path.clone(),
            message: e.to_string(),
        })?;
        self.writer
            .write_to_known_channel(&header, &bytes)
            .map_err(|e| LogError {
                path: self.path.clone(),
                message: e.to_string(),
            })
    }

    /// Writes one step from a stored joint vector: the frames come from `q` by forward
    /// kinematics (for a finished run; a live run has them: [`TrackLog::write_live_step`]).
    pub fn write_step(
        &mut self,
        model: &DeviceModel,
        rec: &StepRecord,
        q: &[f64],
    ) -> Result<(), LogError> {
        if q.len() != model.joint_count() {
            return Err(LogError {
                path: self.path.clone(),
                message: format!(
                    "a step needs {} joint values, got {}",
                    model.joint_count(),
                    q.len()
                ),
            });
        }
        let frames = (0..model.arms().len())
            .map(|k| model.arms()[k].arm.frames(&q[model.arm_range(k)]))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| LogError {
                path: self.path.clone(),
                message: e.to_string(),
            })?;
        let views: Vec<&[Se3]> = frames.iter().map(Vec::as_slice).collect();
        self.write_frames(model, rec, q, &views)
    }

    /// Writes one step of a running simulation, reading the joint frames the step computed
    /// from the live device data (no forward kinematics again).
    pub fn write_live_step(
        &mut self,
        model: &DeviceModel,
        rec: &StepRecord,
        q: &[f64],
        data: &hd2_core::device::DeviceData,
    ) -> Result<(), LogError> {
        let views: Vec<&[Se3]> = (0..model.arms().len())
            .map(|k| data.arm_data(k).frames())
            .collect();
        self.write_frames(model, rec, q, &views)
    }

    /// Writes one step: `/tf` from each arm's `[base, joint 1, …, joint n]` frames (in its
    /// base), the handle poses, the joints and the metrics.
    fn write_frames(
        &mut self,
        model: &DeviceModel,
        rec: &StepRecord,
        q: &[f64],
        arm_frames: &[&[Se3]],
    ) -> Result<(), LogError> {
        if q.len() != model.joint_count() || arm_frames.len() != model.arms().len() {
            return Err(LogError {
                path: self.path.clone(),
                message: format!(
                    "a step needs {} joint values and {} arms' frames, got {} and {}",
                    model.joint_count(),
                    model.arms().len(),
                    q.len(),
                    arm_frames.len()
                ),
            });
        }
        let t_ns = (rec.t.max(0.0) * 1e9).round() as u64;
        let ts = stamp(t_ns);
        let mut transforms = Vec::new();
        let mut push = |parent: String, child: String, pose: &Se3| {
            let (translation, rotation) = pose_json(pose);
            transforms.push(json!({"timestamp": ts, "parent_frame_id": parent, "child_frame_id": child, "translation": translation, "rotation": rotation}));
        };
        let mut handle = Se3::identity();
        for (k, a) in model.arms().iter().enumerate() {
            let name = a.arm.name();
            push("world".into(), format!("{name}/base"), &a.base);
            let frames = arm_frames[k];
            for (j, f) in frames.iter().enumerate().skip(1) {
                push(
                    format!("{name}/base"),
                    format!("{name}/{}", a.arm.joints()[j - 1].name),
                    f,
                );
            }
            let tip = frames[frames.len() - 1] * *a.arm.tip();
            push(format!("{name}/base"), format!("{name}/tip"), &tip);
            if k == 0 {
                handle = a.base * tip * a.handle;
            }
        }
        push("world".into(), "handle".into(), &handle);
        self.write("/tf", t_ns, &json!({ "transforms": transforms }))?;
        let (_, orientation) = pose_json(&handle);
        let pose = |p: &nalgebra::Vector3<f64>| json!({"timestamp": ts, "frame_id": "world", "pose": {"position": vec_json(p), "orientation": orientation}});
        self.write("/handle/desired", t_ns, &pose(&rec.x_desired))?;
        self.write("/handle/actual", t_ns, &pose(&rec.x))?;
        self.write(
            "/joints",
            t_ns,
            &json!({"timestamp": ts, "names": self.joint_names, "positions": q}),
        )?;
        let metrics = json!({
            "timestamp": ts, "t": rec.t, "x": vec_json(&rec.x), "x_desired": vec_json(&rec.x_desired), "axis": vec_json(&rec.axis),
            "tracking_error": rec.tracking_error,
            "closure_error_midpoint": rec.closure_error_midpoint,
            "closure_error_axis_angle": rec.closure_error_axis_angle,
            "closure_error_attachment": rec.closure_error_attachment,
            "sigma_min": rec.sigma_min, "sigma_max": rec.sigma_max, "condition": finite_or_null(rec.condition),
        });
        self.write("/metrics", t_ns, &metrics)?;
        self.since_flush += 1;
        if self.since_flush >= self.flush_every {
            self.flush()?;
        }
        Ok(())
    }

    /// A `foxglove.Log` message (level 3 = WARNING, 4 = ERROR, 2 = INFO) at time `t`.
    pub fn write_log(&mut self, t: f64, level: u8, message: &str) -> Result<(), LogError> {
        let t_ns = (t.max(0.0) * 1e9).round() as u64;
        let v = json!({"timestamp": stamp(t_ns), "level": level, "message": message, "name": "hd2", "file": "", "line": 0});
        self.write("/log", t_ns, &v)
    }

    /// Finishes the current chunk and flushes it to the file.
    pub fn flush(&mut self) -> Result<(), LogError> {
        self.since_flush = 0;
        self.writer.flush().map_err(|e| LogError {
            path: self.path.clone(),
            message: e.to_string(),
        })
    }

    /// Writes the summary and footer; the file is complete.
    pub fn finish(mut self) -> Result<(), LogError> {
        self.writer.finish().map_err(|e| LogError {
            path: self.path.clone(),
            message: e.to_string(),
        })?;
        Ok(())
    }
}

/// Writes a workspace sweep as one `foxglove.PointCloud` message on `/workspace` (frame
/// `world`): float64 fields `x, y, z, condition, sigma_min, class` per reachable pose, so the
/// 3D panel colours the points by any of them.
pub fn write_point_cloud(
    path: &Path,
    model: &DeviceModel,
    points: &[[f64; 6]],
) -> Result<(), LogError> {
    let p = path.display().to_string();
    let err = |e: mcap::McapError| LogError {
        path: p.clone(),
        message: e.to_string(),
    };
    let file = File::create(path).map_err(|e| LogError {
        path: p.clone(),
        message: format!("cannot create: {e}"),
    })?;
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .profile("")
        .library(format!("hd2 {}", env!("CARGO_PKG_VERSION")))
        .create(BufWriter::new(file))
        .map_err(err)?;
    let schema = format!(
        r#"{{"type":"object","title":"foxglove.PointCloud","properties":{{"timestamp":{TIME},"frame_id":{{"type":"string"}},"pose":{{"type":"object","properties":{{"position":{VEC3},"orientation":{QUAT}}}}},"point_stride":{{"type":"integer","minimum":0}},"fields":{{"type":"array","items":{{"type":"object","properties":{{"name":{{"type":"string"}},"offset":{{"type":"integer","minimum":0}},"type":{{"type":"integer","description":"1 UINT8 … 7 FLOAT32, 8 FLOAT64"}}}}}}}},"data":{{"type":"string","contentEncoding":"base64"}}}}}}"#
    );
    let sid = w
        .add_schema("foxglove.PointCloud", "jsonschema", schema.as_bytes())
        .map_err(err)?;
    let cid = w
        .add_channel(sid, "/workspace", "json", &BTreeMap::new())
        .map_err(err)?;
    let mut bytes = Vec::with_capacity(points.len() * 48);
    for pt in points {
        for v in pt {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
    }
    let names = ["x", "y", "z", "condition", "sigma_min", "class"];
    let fields: Vec<Value> = names
        .iter()
        .enumerate()
        .map(|(i, n)| json!({"name": n, "offset": 8 * i, "type": 8}))
        .collect();
    let msg = json!({
        "timestamp": stamp(0), "frame_id": "world",
        "pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
        "point_stride": 48, "fields": fields, "data": crate::table::base64(&bytes),
    });
    let data = serde_json::to_vec(&msg).map_err(|e| LogError {
        path: p.clone(),
        message: e.to_string(),
    })?;
    w.write_to_known_channel(
        &MessageHeader {
            channel_id: cid,
            sequence: 0,
            log_time: 0,
            publish_time: 0,
        },
        &data,
    )
    .map_err(err)?;
    let device = device_metadata(model).map_err(|message| LogError {
        path: path.display().to_string(),
        message,
    })?;
    w.write_metadata(&mcap::records::Metadata {
        name: "device".into(),
        metadata: device,
    })
    .map_err(err)?;
    w.finish().map_err(err)?;
    Ok(())
}
