//! A ROS 2 companion of the tracking log ([`TrackLog::add_ros2`](super::TrackLog::add_ros2)):
//! the same steps as ROS 2 messages — CDR-encoded (the `cdr-encoding` crate, ROS 2's
//! little-endian encapsulation) with `ros2msg` schemas — so `ros2 bag play` replays it into
//! RViz and ROS-free readers (`mcap-ros2-support`, `rosbags`) decode it.
//!
//! | topic | type | content |
//! |---|---|---|
//! | `/tf` | `tf2_msgs/msg/TFMessage` | the frames of the Foxglove log's `/tf`, each step |
//! | `/joint_states` | `sensor_msgs/msg/JointState` | every joint, named as the whole-device URDF names it (`A.q1`) |
//! | `/robot_description` | `std_msgs/msg/String` | once: the whole-device URDF ([`crate::export::device_to_urdf`]) |
//!
//! Written as the Foxglove log is: `<name>.partial`, checkpointed with it, renamed when done.

use serde::Serialize;

#[allow(clippy::wildcard_imports)]
use super::*;

/// `builtin_interfaces/Time`.
#[derive(Serialize)]
struct Time {
    sec: i32,
    nanosec: u32,
}

/// `std_msgs/Header`.
#[derive(Serialize)]
struct Header<'a> {
    stamp: Time,
    frame_id: &'a str,
}

/// `geometry_msgs/Vector3` (also the translation of a transform).
#[derive(Serialize)]
struct Vec3 {
    x: f64,
    y: f64,
    z: f64,
}

/// `geometry_msgs/Quaternion`.
#[derive(Serialize)]
struct Quat {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

/// `geometry_msgs/Transform`.
#[derive(Serialize)]
struct Transform {
    translation: Vec3,
    rotation: Quat,
}

/// `geometry_msgs/TransformStamped`.
#[derive(Serialize)]
struct TransformStamped<'a> {
    header: Header<'a>,
    child_frame_id: &'a str,
    transform: Transform,
}

/// `tf2_msgs/TFMessage`.
#[derive(Serialize)]
struct TfMessage<'a> {
    transforms: Vec<TransformStamped<'a>>,
}

/// `sensor_msgs/JointState`.
#[derive(Serialize)]
struct JointStateMsg<'a> {
    header: Header<'a>,
    name: &'a [String],
    position: &'a [f64],
    velocity: &'a [f64],
    effort: &'a [f64],
}

/// `std_msgs/String`.
#[derive(Serialize)]
struct StringMsg<'a> {
    data: &'a str,
}

const SEPARATOR: &str =
    "================================================================================\n";

const TIME: &str = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";

fn header_def() -> String {
    format!(
        "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n{SEPARATOR}{TIME}"
    )
}

/// `tf2_msgs/msg/TFMessage` and its dependencies, in the `ros2msg` form MCAP stores.
fn tf_schema() -> String {
    format!(
        "geometry_msgs/TransformStamped[] transforms\n{SEPARATOR}MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\nTransform transform\n{SEPARATOR}{}{SEPARATOR}MSG: geometry_msgs/Transform\nVector3 translation\nQuaternion rotation\n{SEPARATOR}MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n{SEPARATOR}MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
        header_def()
    )
}

/// `sensor_msgs/msg/JointState` and its dependencies.
fn joint_state_schema() -> String {
    format!(
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n{SEPARATOR}{}",
        header_def()
    )
}

/// CDR with ROS 2's encapsulation header (CDR, little-endian), into `buf`.
fn cdr(buf: &mut Vec<u8>, msg: &impl Serialize) -> Result<(), String> {
    buf.clear();
    buf.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]);
    let body =
        cdr_encoding::to_vec::<_, byteorder::LittleEndian>(msg).map_err(|e| e.to_string())?;
    buf.extend_from_slice(&body);
    Ok(())
}

fn time(t_ns: u64) -> Time {
    Time {
        sec: i32::try_from(t_ns / 1_000_000_000).unwrap_or(i32::MAX),
        nanosec: (t_ns % 1_000_000_000) as u32,
    }
}

/// The ROS 2 file of a tracking log.
pub(super) struct Ros2File {
    sink: Sink<DurableFile>,
    publish: std::path::PathBuf,
    joint_names: Vec<String>,
    /// Empty velocity and effort arrays (JointState allows them empty).
    zeros: Vec<f64>,
    buf: Vec<u8>,
}

impl Ros2File {
    /// Creates `<path>.partial` with the channels and the robot description.
    pub(super) fn create(path: &Path, model: &DeviceModel) -> Result<Self, LogError> {
        let file = create_partial(path)?;
        let mut sink = Sink::new(file, &partial_path(path).display().to_string())?;
        sink.add(
            "/tf",
            "tf2_msgs/msg/TFMessage",
            "ros2msg",
            tf_schema().as_bytes(),
            "cdr",
        )?;
        sink.add(
            "/joint_states",
            "sensor_msgs/msg/JointState",
            "ros2msg",
            joint_state_schema().as_bytes(),
            "cdr",
        )?;
        sink.add(
            "/robot_description",
            "std_msgs/msg/String",
            "ros2msg",
            b"string data\n",
            "cdr",
        )?;
        let urdf = crate::export::device_to_urdf(model);
        let mut buf = Vec::new();
        cdr(&mut buf, &StringMsg { data: &urdf }).map_err(|e| sink.err(e))?;
        sink.send_raw("/robot_description", 0, &buf)?;
        sink.flush()?;
        let joint_names = model.joint_labels().concat();
        Ok(Self {
            sink,
            publish: path.to_path_buf(),
            zeros: Vec::new(),
            joint_names,
            buf,
        })
    }

    /// One step: `/tf` (the Foxglove log's frames) and `/joint_states`.
    pub(super) fn step(
        &mut self,
        t_ns: u64,
        tf: &FrameTransforms,
        q: &[f64],
    ) -> Result<(), LogError> {
        let transforms = tf
            .transforms
            .iter()
            .map(|f| {
                let p = f.translation.as_ref();
                let r = f.rotation.as_ref();
                TransformStamped {
                    header: Header {
                        stamp: time(t_ns),
                        frame_id: &f.parent_frame_id,
                    },
                    child_frame_id: &f.child_frame_id,
                    transform: Transform {
                        translation: Vec3 {
                            x: p.map_or(0.0, |p| p.x),
                            y: p.map_or(0.0, |p| p.y),
                            z: p.map_or(0.0, |p| p.z),
                        },
                        rotation: Quat {
                            x: r.map_or(0.0, |r| r.x),
                            y: r.map_or(0.0, |r| r.y),
                            z: r.map_or(0.0, |r| r.z),
                            w: r.map_or(1.0, |r| r.w),
                        },
                    },
                }
            })
            .collect();
        cdr(&mut self.buf, &TfMessage { transforms }).map_err(|e| self.sink.err(e))?;
        self.sink.send_raw("/tf", t_ns, &self.buf)?;
        let msg = JointStateMsg {
            header: Header {
                stamp: time(t_ns),
                frame_id: "",
            },
            name: &self.joint_names,
            position: q,
            velocity: &self.zeros,
            effort: &self.zeros,
        };
        cdr(&mut self.buf, &msg).map_err(|e| self.sink.err(e))?;
        self.sink.send_raw("/joint_states", t_ns, &self.buf)
    }

    pub(super) fn flush(&mut self) -> Result<(), LogError> {
        self.sink.flush()
    }

    /// Completes the file and renames it into place.
    pub(super) fn finish(self) -> Result<(), LogError> {
        self.sink.finish().map(drop)?;
        publish(&self.publish)
    }

    /// Removes the `.partial` file of a failed run.
    pub(super) fn abandon(self) {
        let path = self.publish.clone();
        drop(self);
        let _ = std::fs::remove_file(partial_path(&path));
    }
}
