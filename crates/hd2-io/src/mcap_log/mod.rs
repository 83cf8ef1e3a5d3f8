//! The tracking log and the workspace cloud as MCAP files that Foxglove opens without set-up.
//!
//! Every well-known message is one of Foxglove's own schemas, taken from the `foxglove` crate
//! (Foxglove's SDK: the official `.proto` definitions, protobuf-encoded) rather than typed
//! here; the two custom messages are JSON with schemas that use only what Foxglove's
//! JSON-schema parser accepts (one `type` per field, no `null`: a non-finite number is left
//! out of its message).
//!
//! | topic | schema | content |
//! |---|---|---|
//! | `/tf` | `foxglove.FrameTransforms` | the tree `world → <arm>/base → <arm>/<joint>_link … → <arm>/tip`, and `world → handle` |
//! | `/scene` | `foxglove.SceneUpdate` | once: every link as cylinders and spheres locked to its `/tf` frame, the handle, the desired path |
//! | `/handle/trail` | `foxglove.SceneUpdate` | the actual path so far (a line strip, every 50 steps) |
//! | `/handle/desired`, `/handle/actual` | `foxglove.PoseInFrame` | the desired point (its z along the trajectory's axis when it gives axes, else the identity) and the actual handle pose |
//! | `/joints` | `foxglove.JointStates` | every joint of every arm |
//! | `/metrics` | `hd2.TrackMetrics` (JSON) | the per-step numbers, plottable |
//! | `/log` | `foxglove.Log` | warnings as they happen (singularity damping, loop opened, a failure) |
//! | `/<arm>/robot_description` | `std_msgs/String` (JSON `{"data": …}`) | once: the arm's URDF, link names as the `/tf` frames, with visuals |
//!
//! Each arm's URDF is also an attachment (`<arm>.urdf`); the device and the options are
//! metadata. [`TrackLog::add_ros2`] writes the same steps as ROS 2 messages to a second file
//! ([`ros2`]).
//!
//! **Crash safety.** A log is written as `<name>.partial` and renamed to its final name only
//! when complete (summary and footer written). Underneath is a [`DurableFile`]: the writer
//! finishes a chunk every `flush_every` steps and ends it with a checkpoint (a private record
//! holding a provisional Data End and Footer, no summary); only then do the bytes reach the
//! file, in an order that keeps it a valid MCAP at every instant — so whenever a `SIGKILL`
//! lands, even in the middle of a write, the `.partial` file holds every message up to a
//! checkpoint: the standard reader (`mcap.reader.make_reader(f).iter_messages()`, which falls
//! back to a linear scan without a summary) and Foxglove open it, and
//! `mcap recover track.mcap.partial -o track.mcap` rebuilds its index. Readers skip the
//! checkpoint records (MCAP's private opcodes), which stay in the finished file.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use foxglove::Encode;
use foxglove::schemas::{
    Color, CylinderPrimitive, FrameTransform, FrameTransforms, JointState, JointStates,
    LinePrimitive, Log, PackedElementField, Point3, PointCloud, Pose, PoseInFrame, Quaternion,
    SceneEntity, SceneUpdate, SpherePrimitive, Timestamp, line_primitive, log,
    packed_element_field,
};
use hd2_core::device::DeviceModel;
use hd2_core::lie::Se3;
use hd2_core::track::StepRecord;
use mcap::records::MessageHeader;
use nalgebra::Vector3;
use serde_json::{Map, Value, json};

use crate::urdf::arm_to_urdf_with_prefix;
use crate::visual::{Shape, arm_visuals, link_names, link_radius};

/// A failed write.
#[derive(Debug, thiserror::Error)]
#[error("MCAP log {path}: {message}")]
pub struct LogError {
    /// The file.
    pub path: String,
    /// What went wrong.
    pub message: String,
}

/// Severity of a `/log` message (`foxglove.Log.Level`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Level {
    /// Information.
    Info,
    /// Something the user should look at (the run goes on).
    Warning,
    /// The run failed.
    Error,
}

impl Level {
    fn code(self) -> i32 {
        (match self {
            Self::Info => log::Level::Info,
            Self::Warning => log::Level::Warning,
            Self::Error => log::Level::Error,
        }) as i32
    }
}

/// Topic → schema name of a tracking log, in the order the channels are created (the arms'
/// `/<arm>/robot_description` topics follow).
pub const TOPICS: [(&str, &str); 8] = [
    ("/tf", "foxglove.FrameTransforms"),
    ("/scene", "foxglove.SceneUpdate"),
    ("/handle/trail", "foxglove.SceneUpdate"),
    ("/handle/desired", "foxglove.PoseInFrame"),
    ("/handle/actual", "foxglove.PoseInFrame"),
    ("/joints", "foxglove.JointStates"),
    ("/metrics", "hd2.TrackMetrics"),
    ("/log", "foxglove.Log"),
];

/// How often (in steps) the actual trail is republished, and at most how many points it has.
const TRAIL_EVERY: usize = 50;
const TRAIL_POINTS: usize = 1000;

/// Okabe–Ito colours (colour-blind safe): one per arm, then the handle and the paths.
const PALETTE: [[f64; 3]; 6] = [
    [0.0, 0.447, 0.698],   // blue
    [0.902, 0.624, 0.0],   // orange
    [0.0, 0.620, 0.451],   // bluish green
    [0.800, 0.475, 0.655], // reddish purple
    [0.337, 0.706, 0.914], // sky blue
    [0.941, 0.894, 0.259], // yellow
];
const HANDLE: [f64; 3] = [0.835, 0.369, 0.0]; // vermillion
const DESIRED: [f64; 3] = [0.0, 0.0, 0.0];

fn color(c: [f64; 3], a: f64) -> Option<Color> {
    Some(Color {
        r: c[0],
        g: c[1],
        b: c[2],
        a,
    })
}

const STRING_SCHEMA: &str =
    r#"{"type":"object","title":"std_msgs/String","properties":{"data":{"type":"string"}}}"#;

fn time_schema() -> Value {
    json!({"type": "object", "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}})
}

fn vec3_schema() -> Value {
    let n = json!({"type": "number"});
    json!({"type": "object", "properties": {"x": n, "y": n, "z": n}})
}

/// The JSON schema of `hd2.TrackMetrics`: the timestamp and every field of a
/// [`StepRecord`] (its [`Record`](hd2_core::record::Record) schema), a scalar as a number,
/// a vector as an object `{x, y, z}`; one type each.
#[must_use]
pub fn metrics_schema() -> Value {
    use hd2_core::record::Record;
    let mut props = Map::new();
    props.insert("timestamp".into(), time_schema());
    for (field, _, columns) in StepRecord::fields() {
        let schema = if columns.len() == 3 {
            vec3_schema()
        } else {
            json!({"type": "number"})
        };
        props.insert(field.into(), schema);
    }
    json!({"type": "object", "title": "hd2.TrackMetrics",
        "description": "Per-step tracking measures; lengths in m, angles in rad. A non-finite value (a singular step's condition) is omitted.",
        "properties": props})
}

fn stamp(t_ns: u64) -> Option<Timestamp> {
    Some(Timestamp::new(
        u32::try_from(t_ns / 1_000_000_000).unwrap_or(u32::MAX),
        (t_ns % 1_000_000_000) as u32,
    ))
}

fn nanos(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}

fn fvec(v: &Vector3<f64>) -> Option<foxglove::schemas::Vector3> {
    Some(foxglove::schemas::Vector3 {
        x: v.x,
        y: v.y,
        z: v.z,
    })
}

fn quat(t: &Se3) -> Option<Quaternion> {
    let [w, x, y, z] = t.rotation().to_quaternion();
    Some(Quaternion { x, y, z, w })
}

fn pose(t: &Se3) -> Option<Pose> {
    Some(Pose {
        position: fvec(t.translation()),
        orientation: quat(t),
    })
}

fn vec_json(v: &Vector3<f64>) -> Value {
    json!({"x": v.x, "y": v.y, "z": v.z})
}

mod cloud;
mod live;
pub mod ros2;
mod scenery;
mod sink;
mod store;
#[cfg(test)]
mod tests;
mod track;

pub use cloud::{write_point_cloud, write_point_cloud_fields};
pub use live::{live_joints, live_scene, live_tf};
pub use store::{DurableFile, LogStream, Store, StreamEnd, checkpoint, partial_path};
pub use track::TrackLog;

use scenery::{Trail, decimate, device_metadata, frame_transforms, line, scene};
use sink::Sink;
use store::{create_partial, publish};
