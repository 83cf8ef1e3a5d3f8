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
//! | `/handle/desired`, `/handle/actual` | `foxglove.PoseInFrame` | the desired point (identity orientation: the task prescribes none) and the actual handle pose |
//! | `/joints` | `foxglove.JointStates` | every joint of every arm |
//! | `/metrics` | `hd2.TrackMetrics` (JSON) | the per-step numbers, plottable |
//! | `/log` | `foxglove.Log` | warnings as they happen (singularity damping, loop opened, a failure) |
//! | `/<arm>/robot_description` | `std_msgs/String` (JSON `{"data": …}`) | once: the arm's URDF, link names as the `/tf` frames, with visuals |
//!
//! Each arm's URDF is also an attachment (`<arm>.urdf`); the device and the options are
//! metadata.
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

/// The plotted numbers of `/metrics`, in order (each a JSON number; omitted when not finite).
pub const METRICS: [&str; 8] = [
    "t",
    "tracking_error",
    "closure_error_midpoint",
    "closure_error_axis_angle",
    "closure_error_attachment",
    "sigma_min",
    "sigma_max",
    "condition",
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

/// The JSON schema of `hd2.TrackMetrics`: numbers only, one type each.
#[must_use]
pub fn metrics_schema() -> Value {
    let mut props = Map::new();
    props.insert("timestamp".into(), time_schema());
    for k in METRICS {
        props.insert(k.into(), json!({"type": "number"}));
    }
    for k in ["x", "x_desired", "axis"] {
        props.insert(k.into(), vec3_schema());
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

/// The MCAP magic, at both ends of a file.
const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// The opcode of a checkpoint record: a private record (MCAP reserves 0x80–0xFF for them and
/// readers skip them), written by the MCAP writer itself, so offsets and CRCs count it.
const CHECKPOINT_OP: u8 = 0x80;

/// Linux copies a write into the page cache one page at a time and a `SIGKILL` can stop it only
/// between two pages: a range inside one page reaches the file whole or not at all.
const PAGE: u64 = 4096;

/// Data End (13 bytes) + Footer (29) + magic (8).
const TRAILER_LEN: usize = 50;

/// Footer + magic: what a reader reads first, from the end of the file.
const END_LEN: usize = 37;

/// A Footer with no summary (`summary_start = 0`: readers scan the data section), the magic.
fn end_footer() -> [u8; END_LEN] {
    let mut t = [0u8; END_LEN];
    t[0] = 0x02; // Footer
    t[1..9].copy_from_slice(&20u64.to_le_bytes());
    t[29..].copy_from_slice(MAGIC);
    t
}

/// The provisional end of a file between chunks: Data End (CRC 0: not computed), then
/// [`end_footer`].
fn provisional_trailer() -> [u8; TRAILER_LEN] {
    let mut t = [0u8; TRAILER_LEN];
    t[0] = 0x0F; // Data End
    t[1..9].copy_from_slice(&4u64.to_le_bytes());
    t[13..].copy_from_slice(&end_footer());
    t
}

/// The zero bytes a checkpoint record starting at stream offset `at` carries before its
/// trailer, so that the trailer's footer and magic lie in one page (`< 37`).
fn checkpoint_pad(at: u64) -> usize {
    let footer = at + 9 + 13;
    let next_page = (footer / PAGE + 1) * PAGE;
    if footer + END_LEN as u64 > next_page {
        (next_page - footer) as usize
    } else {
        0
    }
}

/// Offset of the first range of `len` bytes at or after `at` that lies in one page.
fn within_a_page(at: u64, len: usize) -> u64 {
    let next_page = (at / PAGE + 1) * PAGE;
    if at + len as u64 > next_page {
        next_page
    } else {
        at
    }
}

/// Where a stream's bytes stand: its length at the writer's last flush, shared between a
/// [`DurableFile`] and the code that writes its checkpoints ([`checkpoint`]).
#[derive(Clone, Debug, Default)]
pub struct StreamEnd(Arc<AtomicU64>);

impl StreamEnd {
    /// The stream's length when the writer last flushed.
    #[must_use]
    pub fn get(&self) -> u64 {
        self.0.load(Ordering::Relaxed)
    }
}

/// Ends the chunk in progress and puts everything written so far in the file: the writer
/// finishes its chunk, writes a checkpoint record and flushes. On a [`DurableFile`] (whose
/// [`DurableFile::end`] is `end`) the flush puts the bytes on disk so that the file stays a
/// valid MCAP at every instant (see [`DurableFile`]).
///
/// # Errors
/// The writer's.
pub fn checkpoint<W: Write + Seek>(
    writer: &mut mcap::Writer<W>,
    end: &StreamEnd,
) -> mcap::McapResult<()> {
    writer.flush()?;
    let pad = checkpoint_pad(end.get());
    let mut payload = vec![0u8; pad];
    payload.extend_from_slice(&provisional_trailer());
    writer.write_private_record(CHECKPOINT_OP, &payload, Default::default())?;
    writer.flush()
}

/// Where a [`DurableFile`] puts its bytes: writes at an offset, a cut, a sync. A [`File`] in use;
/// a recorder in the tests, which replay every prefix of the writes as a `SIGKILL` would leave it.
pub trait Store {
    /// Writes `bytes` at `offset` (past the end: the gap reads as zeros).
    ///
    /// # Errors
    /// The file system's.
    fn write_at(&mut self, offset: u64, bytes: &[u8]) -> std::io::Result<()>;
    /// Cuts (or extends) the file to `len` bytes.
    ///
    /// # Errors
    /// The file system's.
    fn set_len(&mut self, len: u64) -> std::io::Result<()>;
    /// Waits until the bytes are on the device.
    ///
    /// # Errors
    /// The file system's.
    fn sync(&mut self) -> std::io::Result<()>;
}

impl Store for File {
    fn write_at(&mut self, offset: u64, bytes: &[u8]) -> std::io::Result<()> {
        self.seek(std::io::SeekFrom::Start(offset))?;
        self.write_all(bytes)
    }

    fn set_len(&mut self, len: u64) -> std::io::Result<()> {
        File::set_len(self, len)
    }

    fn sync(&mut self) -> std::io::Result<()> {
        self.sync_all()
    }
}

/// Writes `bytes` at `offset` one page piece at a time, the last piece first: when the bytes end
/// with a footer and magic that lie in one page, the file ends with them from the first write on.
fn write_backwards<S: Store>(store: &mut S, offset: u64, bytes: &[u8]) -> std::io::Result<()> {
    let mut end = bytes.len();
    while end > 0 {
        let at = offset + end as u64 - 1;
        let start = ((at / PAGE) * PAGE).max(offset);
        let from = (start - offset) as usize;
        store.write_at(start, &bytes[from..end])?;
        end = from;
    }
    Ok(())
}

/// A file that is a valid MCAP at every instant, whatever moment a `SIGKILL` stops the writing
/// (see the [module docs](self)).
///
/// Bytes written since the last [`Write::flush`] stay in memory (the MCAP writer seeks back into
/// them to patch a chunk's length). A flush that follows a [`checkpoint`] record puts them on
/// disk; any other flush leaves them in memory. A checkpoint record is a private record whose
/// payload is a provisional trailer (Data End, a Footer without summary, the magic). On disk its
/// length first covers only its padding, so a reader scanning the file reads the trailer as the
/// file's end; the next checkpoint goes on disk in three steps, each leaving a valid file:
/// 1. the new checkpoint record at the new end of the file, its page pieces last first (the file
///    then ends with its footer; a scanning reader still stops at the old trailer);
/// 2. the bytes between, after the old trailer (however much of them is written, readers stop
///    at the old trailer);
/// 3. one byte: the old record's length grows over its trailer, and readers go on to the new one.
///
/// [`DurableFile::complete`] writes the real summary and footer the same way, behind a
/// provisional footer past the end that a cut then removes; the finished file holds exactly the
/// bytes the MCAP writer wrote. The one assumption is the kernel's: a write inside one page is
/// never torn (4 KiB pages). This guards against the process dying, not the machine: nothing is
/// synced to the device before `complete`, so after a power cut the page cache's order is lost.
pub struct DurableFile<S: Store = File> {
    store: S,
    /// Stream offset up to which the bytes are on disk (with the last checkpoint's length short).
    committed: u64,
    tail: Vec<u8>,
    /// The writer's position (absolute).
    pos: u64,
    end: StreamEnd,
    /// The last checkpoint on disk: where its length's low byte is, and the byte it becomes.
    open: Option<(u64, u8)>,
}

impl<S: Store> DurableFile<S> {
    /// Wraps a new, empty file.
    #[must_use]
    pub fn new(store: S) -> Self {
        Self {
            store,
            committed: 0,
            tail: Vec::new(),
            pos: 0,
            end: StreamEnd::default(),
            open: None,
        }
    }

    /// The stream's length at the writer's last flush, for [`checkpoint`].
    #[must_use]
    pub fn end(&self) -> StreamEnd {
        self.end.clone()
    }

    /// The store (for the tests' recorder).
    #[must_use]
    pub fn store(&self) -> &S {
        &self.store
    }

    /// The padding of the checkpoint record the buffered bytes end with, if they end with one.
    fn ends_with_checkpoint(&self) -> Option<usize> {
        let n = self.tail.len();
        let end = self.committed + n as u64;
        (0..END_LEN).find(|&pad| {
            let m = 9 + pad + TRAILER_LEN;
            n >= m && {
                let r = &self.tail[n - m..];
                checkpoint_pad(end - m as u64) == pad
                    && r[0] == CHECKPOINT_OP
                    && r[1..9] == ((pad + TRAILER_LEN) as u64).to_le_bytes()
                    && r[9..9 + pad].iter().all(|&b| b == 0)
                    && r[9 + pad..] == provisional_trailer()
            }
        })
    }

    /// Puts the buffered bytes, which end with a checkpoint record of padding `pad`, on disk.
    fn commit_checkpoint(&mut self, pad: usize) -> std::io::Result<()> {
        let n = self.tail.len();
        let m = 9 + pad + TRAILER_LEN;
        let base = self.committed;
        let at = base + (n - m) as u64;
        // On disk the record's length covers its padding only (`pad < 37`: one byte).
        self.tail[n - m + 1] = pad as u8;
        match self.open {
            None => self.store.write_at(base, &self.tail)?,
            Some((byte_at, byte)) => {
                write_backwards(&mut self.store, at, &self.tail[n - m..])?;
                if n > m {
                    self.store.write_at(base, &self.tail[..n - m])?;
                }
                self.store.write_at(byte_at, &[byte])?;
            }
        }
        self.open = Some((at + 1, (pad + TRAILER_LEN) as u8));
        self.committed += n as u64;
        self.tail.clear();
        Ok(())
    }

    /// Writes what is left — after the MCAP writer's `finish`, the real summary and footer — and
    /// syncs; call before renaming the file. The file is valid throughout and afterwards holds
    /// exactly the writer's bytes.
    ///
    /// # Errors
    /// The file system's.
    pub fn complete(&mut self) -> std::io::Result<()> {
        let n = self.tail.len();
        let end = self.committed + n as u64;
        if n > 0 {
            match self.open.take() {
                None => self.store.write_at(self.committed, &self.tail)?,
                Some((byte_at, byte)) => {
                    // A footer without summary past the end: readers from the end scan and stop
                    // at the old trailer until the flip, at the real footer after it.
                    let past = within_a_page(end, END_LEN);
                    self.store.write_at(past, &end_footer())?;
                    self.store.write_at(self.committed, &self.tail)?;
                    self.store.write_at(byte_at, &[byte])?;
                    self.store.set_len(end)?;
                }
            }
            self.committed = end;
            self.tail.clear();
        }
        self.store.sync()
    }
}

impl<S: Store> Write for DurableFile<S> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let off = (self.pos - self.committed) as usize;
        if off > self.tail.len() {
            self.tail.resize(off, 0);
        }
        let overlap = (self.tail.len() - off).min(buf.len());
        self.tail[off..off + overlap].copy_from_slice(&buf[..overlap]);
        self.tail.extend_from_slice(&buf[overlap..]);
        self.pos += buf.len() as u64;
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.end
            .0
            .store(self.committed + self.tail.len() as u64, Ordering::Relaxed);
        match self.ends_with_checkpoint() {
            Some(pad) => self.commit_checkpoint(pad),
            None => Ok(()),
        }
    }
}

impl<S: Store> Seek for DurableFile<S> {
    fn seek(&mut self, to: std::io::SeekFrom) -> std::io::Result<u64> {
        use std::io::SeekFrom;
        let end = self.committed + self.tail.len() as u64;
        let target = match to {
            SeekFrom::Start(x) => Some(x),
            SeekFrom::End(d) => end.checked_add_signed(d),
            SeekFrom::Current(d) => self.pos.checked_add_signed(d),
        };
        match target {
            Some(t) if t >= self.committed => {
                self.pos = t;
                Ok(t)
            }
            _ => Err(std::io::Error::new(
                std::io::ErrorKind::Unsupported,
                "seek before the last finished chunk",
            )),
        }
    }
}

/// The stream under a log: [`DurableFile`] checkpoints and completes its file, other streams
/// need nothing.
pub trait LogStream: Write + Seek {
    /// Called once the MCAP is finished.
    ///
    /// # Errors
    /// The stream's.
    fn complete(&mut self) -> std::io::Result<()> {
        Ok(())
    }

    /// The handle [`checkpoint`] needs, for a stream that checkpoints.
    fn stream_end(&self) -> Option<StreamEnd> {
        None
    }
}

impl<S: Store> LogStream for DurableFile<S> {
    fn complete(&mut self) -> std::io::Result<()> {
        DurableFile::complete(self)
    }

    fn stream_end(&self) -> Option<StreamEnd> {
        Some(self.end())
    }
}

impl LogStream for std::io::Cursor<Vec<u8>> {}

impl LogStream for BufWriter<File> {}

/// Where a log is written until it is complete: `<path>.partial`.
#[must_use]
pub fn partial_path(path: &Path) -> std::path::PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".partial");
    path.with_file_name(name)
}

/// Creates `<path>.partial` for a log as a new file ([`crate::files::create_new`]): a link or a
/// hard-linked file planted at that name is refused, never written through; a plain regular
/// file left there by a killed write is removed first.
fn create_partial(path: &Path) -> Result<DurableFile, LogError> {
    // Refused before anything is written (publishing checks again, at the rename).
    crate::files::ensure_replaceable(path).map_err(|e| LogError {
        path: path.display().to_string(),
        message: format!("cannot write the log there: {e}"),
    })?;
    let partial = partial_path(path);
    let err = |e: std::io::Error| LogError {
        path: partial.display().to_string(),
        message: format!("cannot create: {e}"),
    };
    let file = match crate::files::create_new(&partial) {
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
            match crate::files::entry(&partial).map_err(err)? {
                crate::files::Entry::Plain(_) => {
                    std::fs::remove_file(&partial).map_err(err)?;
                    crate::files::create_new(&partial).map_err(err)?
                }
                crate::files::Entry::Other(kind) => {
                    return Err(LogError {
                        path: partial.display().to_string(),
                        message: format!("is {kind}; hd2 never writes through it"),
                    });
                }
                crate::files::Entry::Absent => crate::files::create_new(&partial).map_err(err)?,
            }
        }
        r => r.map_err(err)?,
    };
    Ok(DurableFile::new(file))
}

/// Renames a completed `<path>.partial` to `path`, which must hold nothing or a plain regular
/// file ([`crate::files::ensure_replaceable`]: never a link or a device node).
fn publish(path: &Path) -> Result<(), LogError> {
    let fail = |e: std::io::Error| LogError {
        path: path.display().to_string(),
        message: format!("cannot rename the finished log into place: {e}"),
    };
    crate::files::ensure_replaceable(path).map_err(fail)?;
    std::fs::rename(partial_path(path), path).map_err(fail)
}

/// The channels of one MCAP file and the buffer messages are encoded into.
struct Sink<W: LogStream> {
    writer: mcap::Writer<W>,
    /// A checkpointing stream's end (see [`checkpoint`]).
    end: Option<StreamEnd>,
    schemas: BTreeMap<String, u16>,
    channels: BTreeMap<String, u16>,
    sequence: u32,
    path: String,
    buf: Vec<u8>,
}

impl<W: LogStream> Sink<W> {
    fn new(w: W, path: &str) -> Result<Self, LogError> {
        let end = w.stream_end();
        let writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(1 << 20))
            .profile("")
            .library(format!("hd2 {}", env!("CARGO_PKG_VERSION")))
            .create(w)
            .map_err(|e| LogError {
                path: path.to_string(),
                message: e.to_string(),
            })?;
        Ok(Self {
            writer,
            end,
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            sequence: 0,
            path: path.to_string(),
            buf: Vec::new(),
        })
    }

    fn err(&self, e: impl std::fmt::Display) -> LogError {
        LogError {
            path: self.path.clone(),
            message: e.to_string(),
        }
    }

    fn add(
        &mut self,
        topic: &str,
        schema: &str,
        schema_encoding: &str,
        data: &[u8],
        encoding: &str,
    ) -> Result<(), LogError> {
        let sid = match self.schemas.get(schema) {
            Some(&id) => id,
            None => {
                let id = self
                    .writer
                    .add_schema(schema, schema_encoding, data)
                    .map_err(|e| self.err(e))?;
                self.schemas.insert(schema.to_string(), id);
                id
            }
        };
        let cid = self
            .writer
            .add_channel(sid, topic, encoding, &BTreeMap::new())
            .map_err(|e| self.err(e))?;
        self.channels.insert(topic.to_string(), cid);
        Ok(())
    }

    /// A channel of one of Foxglove's schemas.
    fn add_foxglove<T: Encode>(&mut self, topic: &str) -> Result<(), LogError> {
        let s = T::get_schema().ok_or_else(|| self.err("a Foxglove type without a schema"))?;
        self.add(
            topic,
            &s.name,
            &s.encoding,
            &s.data,
            &T::get_message_encoding(),
        )
    }

    fn add_json(&mut self, topic: &str, name: &str, schema: &str) -> Result<(), LogError> {
        self.add(topic, name, "jsonschema", schema.as_bytes(), "json")
    }

    fn write_bytes(&mut self, topic: &str, t_ns: u64) -> Result<(), LogError> {
        let channel_id = *self
            .channels
            .get(topic)
            .ok_or_else(|| self.err(format!("no channel {topic}")))?;
        let header = MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time: t_ns,
            publish_time: t_ns,
        };
        self.sequence = self.sequence.wrapping_add(1);
        self.writer
            .write_to_known_channel(&header, &self.buf)
            .map_err(|e| LogError {
                path: self.path.clone(),
                message: e.to_string(),
            })
    }

    fn send<T: Encode>(&mut self, topic: &str, t_ns: u64, msg: &T) -> Result<(), LogError> {
        self.buf.clear();
        msg.encode(&mut self.buf).map_err(|e| self.err(e))?;
        self.write_bytes(topic, t_ns)
    }

    fn send_json(&mut self, topic: &str, t_ns: u64, value: &Value) -> Result<(), LogError> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, value).map_err(|e| self.err(e))?;
        self.write_bytes(topic, t_ns)
    }

    /// `/<arm>/robot_description` channels with their URDFs, the URDF attachments and the
    /// `device` metadata: everything a file says about the device before its first step.
    fn describe_device(&mut self, model: &DeviceModel) -> Result<(), LogError> {
        for a in model.arms() {
            let name = a.arm.name();
            let urdf = arm_to_urdf_with_prefix(&a.arm, &format!("{name}/"));
            let topic = format!("/{name}/robot_description");
            self.add_json(&topic, "std_msgs/String", STRING_SCHEMA)?;
            self.send_json(&topic, 0, &json!({ "data": urdf }))?;
            self.writer
                .attach(&mcap::Attachment {
                    log_time: 0,
                    create_time: 0,
                    name: format!("{name}.urdf"),
                    media_type: "application/xml".into(),
                    data: std::borrow::Cow::Owned(urdf.into_bytes()),
                })
                .map_err(|e| self.err(e))?;
        }
        let device = device_metadata(model).map_err(|m| self.err(m))?;
        self.metadata("device", device)
    }

    fn metadata(&mut self, name: &str, metadata: BTreeMap<String, String>) -> Result<(), LogError> {
        self.writer
            .write_metadata(&mcap::records::Metadata {
                name: name.into(),
                metadata,
            })
            .map_err(|e| self.err(e))
    }

    /// Ends the chunk in progress; on a checkpointing stream, puts everything on disk.
    fn flush(&mut self) -> Result<(), LogError> {
        let done = match &self.end {
            Some(end) => checkpoint(&mut self.writer, end),
            None => self.writer.flush(),
        };
        done.map_err(|e| self.err(e))
    }

    fn finish(mut self) -> Result<(), LogError> {
        self.writer.finish().map_err(|e| self.err(e))?;
        let path = self.path.clone();
        let mut w = self.writer.into_inner();
        w.complete().map_err(|e| LogError {
            path,
            message: e.to_string(),
        })
    }
}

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

/// `/tf` for one configuration: each arm's chain of link frames (each relative to its parent
/// link, as the URDF's joints place them) and `world → handle` from arm 0.
fn frame_transforms(model: &DeviceModel, arm_frames: &[&[Se3]], t_ns: u64) -> FrameTransforms {
    let mut transforms = Vec::new();
    let mut push = |parent: &str, child: &str, pose: &Se3| {
        transforms.push(FrameTransform {
            timestamp: stamp(t_ns),
            parent_frame_id: parent.to_string(),
            child_frame_id: child.to_string(),
            translation: fvec(pose.translation()),
            rotation: quat(pose),
        });
    };
    let mut handle = Se3::identity();
    for (k, a) in model.arms().iter().enumerate() {
        let links = link_names(&a.arm, &format!("{}/", a.arm.name()));
        let frames = arm_frames[k];
        push("world", &links[0], &a.base);
        for j in 1..frames.len() {
            push(
                &links[j - 1],
                &links[j],
                &(frames[j - 1].inverse() * frames[j]),
            );
        }
        push(&links[frames.len() - 1], &links[frames.len()], a.arm.tip());
        if k == 0 {
            handle = a.base * frames[frames.len() - 1] * *a.arm.tip() * a.handle;
        }
    }
    push("world", "handle", &handle);
    FrameTransforms { transforms }
}

/// The handle's length: the distance between the arms' attachment points (the origins of
/// their last joint frames) at home, or 10 % of the length scale without a home.
fn handle_length(model: &DeviceModel) -> f64 {
    let attach = |k: usize, q: &[f64]| -> Option<Vector3<f64>> {
        let a = &model.arms()[k];
        let frames = a.arm.frames(&q[model.arm_range(k)]).ok()?;
        Some(a.base.transform_point(frames.last()?.translation()))
    };
    let fallback = 0.1 * model.length_scale();
    let Some(q) = model.home() else {
        return fallback;
    };
    if model.arms().len() < 2 {
        return fallback;
    }
    match (attach(0, q), attach(1, q)) {
        (Some(a), Some(b)) if (a - b).norm() > 1e-9 => (a - b).norm(),
        _ => fallback,
    }
}

/// `/scene`: every link's visuals locked to its frame, the handle, and the desired path.
fn scene(model: &DeviceModel, desired: &[Vector3<f64>], t_ns: u64) -> SceneUpdate {
    let mut entities = Vec::new();
    let entity = |frame: &str, id: &str| SceneEntity {
        timestamp: stamp(t_ns),
        frame_id: frame.to_string(),
        id: id.to_string(),
        frame_locked: true,
        ..Default::default()
    };
    let mut radius = 0.0f64;
    for (k, a) in model.arms().iter().enumerate() {
        let links = link_names(&a.arm, &format!("{}/", a.arm.name()));
        let c = PALETTE[k % PALETTE.len()];
        radius = radius.max(link_radius(&a.arm));
        let mut per_link: BTreeMap<usize, SceneEntity> = BTreeMap::new();
        for v in arm_visuals(&a.arm) {
            let e = per_link
                .entry(v.link)
                .or_insert_with(|| entity(&links[v.link], &links[v.link]));
            match v.shape {
                Shape::Cylinder { radius, length } => e.cylinders.push(CylinderPrimitive {
                    pose: pose(&v.origin),
                    size: fvec(&Vector3::new(2.0 * radius, 2.0 * radius, length)),
                    bottom_scale: 1.0,
                    top_scale: 1.0,
                    color: color(c, 1.0),
                }),
                Shape::Sphere { radius } => e.spheres.push(SpherePrimitive {
                    pose: pose(&v.origin),
                    size: fvec(&Vector3::repeat(2.0 * radius)),
                    color: color([0.35, 0.35, 0.35], 1.0),
                }),
            }
        }
        entities.extend(per_link.into_values());
    }
    let mut handle = entity("handle", "handle");
    handle.cylinders.push(CylinderPrimitive {
        pose: pose(&Se3::identity()),
        size: fvec(&Vector3::new(
            1.5 * radius,
            1.5 * radius,
            handle_length(model),
        )),
        bottom_scale: 1.0,
        top_scale: 1.0,
        color: color(HANDLE, 1.0),
    });
    entities.push(handle);
    if desired.len() >= 2 {
        let mut path = entity("world", "desired_path");
        path.frame_locked = false;
        path.lines.push(line(desired, DESIRED, radius));
        entities.push(path);
    }
    SceneUpdate {
        deletions: Vec::new(),
        entities,
    }
}

fn line(points: &[Vector3<f64>], c: [f64; 3], radius: f64) -> LinePrimitive {
    LinePrimitive {
        r#type: line_primitive::Type::LineStrip as i32,
        pose: pose(&Se3::identity()),
        thickness: 0.4 * radius,
        scale_invariant: false,
        points: points
            .iter()
            .map(|p| Point3 {
                x: p.x,
                y: p.y,
                z: p.z,
            })
            .collect(),
        color: color(c, 1.0),
        colors: Vec::new(),
        indices: Vec::new(),
    }
}

/// At most `max` of `points`, evenly strided, always with the last one.
fn decimate(points: &[Vector3<f64>], max: usize) -> Vec<Vector3<f64>> {
    let stride = points.len().div_ceil(max.max(2)).max(1);
    let mut out: Vec<_> = points.iter().step_by(stride).copied().collect();
    if let Some(last) = points.last()
        && out.last() != Some(last)
    {
        out.push(*last);
    }
    out
}

/// An MCAP tracking log being written.
pub struct TrackLog<W: LogStream> {
    sink: Sink<W>,
    /// The final path, for logs made by [`TrackLog::create`] (written as `.partial` until then).
    publish: Option<std::path::PathBuf>,
    flush_every: usize,
    since_flush: usize,
    joint_names: Vec<String>,
    trail: Vec<Vector3<f64>>,
    described: bool,
    radius: f64,
}

impl TrackLog<DurableFile> {
    /// Creates `<path>.partial` (renamed to `path` by [`TrackLog::finish`]) and writes the
    /// schemas, channels, URDFs and metadata. See the [module docs](self) on crash safety.
    pub fn create(
        path: &Path,
        model: &DeviceModel,
        metadata: BTreeMap<String, String>,
        flush_every: usize,
    ) -> Result<Self, LogError> {
        let file = create_partial(path)?;
        let mut log = Self::new(
            file,
            &partial_path(path).display().to_string(),
            model,
            metadata,
            flush_every,
        )?;
        // The header, schemas and metadata on disk now: a valid file from the start.
        log.flush()?;
        log.publish = Some(path.to_path_buf());
        Ok(log)
    }
}

impl<W: LogStream> TrackLog<W> {
    /// Starts a log on any seekable writer.
    pub fn new(
        w: W,
        path: &str,
        model: &DeviceModel,
        metadata: BTreeMap<String, String>,
        flush_every: usize,
    ) -> Result<Self, LogError> {
        let mut sink = Sink::new(w, path)?;
        sink.add_foxglove::<FrameTransforms>("/tf")?;
        sink.add_foxglove::<SceneUpdate>("/scene")?;
        sink.add_foxglove::<SceneUpdate>("/handle/trail")?;
        sink.add_foxglove::<PoseInFrame>("/handle/desired")?;
        sink.add_foxglove::<PoseInFrame>("/handle/actual")?;
        sink.add_foxglove::<JointStates>("/joints")?;
        sink.add_json(
            "/metrics",
            "hd2.TrackMetrics",
            &metrics_schema().to_string(),
        )?;
        sink.add_foxglove::<Log>("/log")?;
        sink.describe_device(model)?;
        sink.metadata("track", metadata)?;
        let radius = model
            .arms()
            .iter()
            .map(|a| link_radius(&a.arm))
            .fold(0.0, f64::max);
        Ok(Self {
            sink,
            publish: None,
            flush_every: flush_every.max(1),
            since_flush: 0,
            joint_names: model.joint_labels().concat(),
            trail: Vec::new(),
            described: false,
            radius,
        })
    }

    /// Publishes `/scene` (the mechanism and, when given, the desired path) at time `t`.
    /// Called by the first step if not before; call it first to show the desired path.
    pub fn write_scene(
        &mut self,
        model: &DeviceModel,
        t: f64,
        desired_path: &[Vector3<f64>],
    ) -> Result<(), LogError> {
        let msg = scene(model, &decimate(desired_path, 4 * TRAIL_POINTS), nanos(t));
        self.described = true;
        self.sink.send("/scene", nanos(t), &msg)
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
            return Err(self.sink.err(format!(
                "a step needs {} joint values, got {}",
                model.joint_count(),
                q.len()
            )));
        }
        let frames = (0..model.arms().len())
            .map(|k| model.arms()[k].arm.frames(&q[model.arm_range(k)]))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| self.sink.err(e))?;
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
    /// base), the handle poses, the joints, the metrics and (every 50 steps) the trail.
    fn write_frames(
        &mut self,
        model: &DeviceModel,
        rec: &StepRecord,
        q: &[f64],
        arm_frames: &[&[Se3]],
    ) -> Result<(), LogError> {
        if q.len() != model.joint_count() || arm_frames.len() != model.arms().len() {
            return Err(self.sink.err(format!(
                "a step needs {} joint values and {} arms' frames, got {} and {}",
                model.joint_count(),
                model.arms().len(),
                q.len(),
                arm_frames.len()
            )));
        }
        if !self.described {
            self.write_scene(model, rec.t, &[])?;
        }
        let t_ns = nanos(rec.t);
        let tf = frame_transforms(model, arm_frames, t_ns);
        let handle = tf
            .transforms
            .last()
            .and_then(|f| f.translation.zip(f.rotation))
            .map(|(p, r)| Pose {
                position: Some(p),
                orientation: Some(r),
            });
        self.sink.send("/tf", t_ns, &tf)?;
        let in_world = |pose: Option<Pose>| PoseInFrame {
            timestamp: stamp(t_ns),
            frame_id: "world".into(),
            pose,
        };
        let desired = Pose {
            position: fvec(&rec.x_desired),
            orientation: quat(&Se3::identity()),
        };
        self.sink
            .send("/handle/desired", t_ns, &in_world(Some(desired)))?;
        self.sink.send("/handle/actual", t_ns, &in_world(handle))?;
        let joints = JointStates {
            timestamp: stamp(t_ns),
            joints: self
                .joint_names
                .iter()
                .zip(q)
                .map(|(name, &position)| JointState {
                    name: name.clone(),
                    position: Some(position),
                    ..Default::default()
                })
                .collect(),
        };
        self.sink.send("/joints", t_ns, &joints)?;
        self.sink.send_json("/metrics", t_ns, &metrics(rec, t_ns))?;
        self.trail.push(rec.x);
        if self.trail.len() % TRAIL_EVERY == 1 {
            let mut e = SceneEntity {
                timestamp: stamp(t_ns),
                frame_id: "world".into(),
                id: "trail".into(),
                ..Default::default()
            };
            e.lines.push(line(
                &decimate(&self.trail, TRAIL_POINTS),
                PALETTE[2],
                self.radius,
            ));
            let update = SceneUpdate {
                deletions: Vec::new(),
                entities: vec![e],
            };
            self.sink.send("/handle/trail", t_ns, &update)?;
        }
        self.since_flush += 1;
        if self.since_flush >= self.flush_every {
            self.flush()?;
        }
        Ok(())
    }

    /// Adds a JSON channel of the caller's own (e.g. `hd2 servo`'s `/servo` timings) with a
    /// JSON Schema titled `schema_name`; write to it with [`TrackLog::write_json`].
    pub fn add_json_topic(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema: &Value,
    ) -> Result<(), LogError> {
        self.sink.add_json(topic, schema_name, &schema.to_string())
    }

    /// One message on a channel added by [`TrackLog::add_json_topic`], at time `t`.
    pub fn write_json(&mut self, topic: &str, t: f64, value: &Value) -> Result<(), LogError> {
        self.sink.send_json(topic, nanos(t), value)
    }

    /// A `foxglove.Log` message at time `t`.
    pub fn write_log(&mut self, t: f64, level: Level, message: &str) -> Result<(), LogError> {
        let t_ns = nanos(t);
        let msg = Log {
            timestamp: stamp(t_ns),
            level: level.code(),
            message: message.to_string(),
            name: "hd2".into(),
            file: String::new(),
            line: 0,
        };
        self.sink.send("/log", t_ns, &msg)
    }

    /// Finishes the current chunk and flushes it to the file.
    pub fn flush(&mut self) -> Result<(), LogError> {
        self.since_flush = 0;
        self.sink.flush()
    }

    /// Gives the log up after a write error: a log made by [`TrackLog::create`] removes its
    /// `.partial` file (an incomplete log never survives a failed run).
    pub fn abandon(self) {
        let path = self.publish.clone();
        drop(self);
        if let Some(p) = path {
            let _ = std::fs::remove_file(partial_path(&p));
        }
    }

    /// Writes the summary and footer; the file is complete (and, made by
    /// [`TrackLog::create`], renamed from `.partial` to its final name).
    pub fn finish(self) -> Result<(), LogError> {
        self.sink.finish()?;
        match &self.publish {
            Some(path) => publish(path),
            None => Ok(()),
        }
    }
}

/// One `/metrics` message: every finite number of the record (a non-finite one is left out,
/// which Foxglove plots as a gap).
fn metrics(rec: &StepRecord, t_ns: u64) -> Value {
    let values = [
        rec.t,
        rec.tracking_error,
        rec.closure_error_midpoint,
        rec.closure_error_axis_angle,
        rec.closure_error_attachment,
        rec.sigma_min,
        rec.sigma_max,
        rec.condition,
    ];
    let mut m = Map::new();
    m.insert(
        "timestamp".into(),
        json!({"sec": t_ns / 1_000_000_000, "nsec": t_ns % 1_000_000_000}),
    );
    for (k, v) in METRICS.iter().zip(values) {
        if v.is_finite() {
            m.insert((*k).into(), json!(v));
        }
    }
    for (k, v) in [
        ("x", &rec.x),
        ("x_desired", &rec.x_desired),
        ("axis", &rec.axis),
    ] {
        m.insert(k.into(), vec_json(v));
    }
    Value::Object(m)
}

/// Writes a workspace sweep: one `foxglove.PointCloud` on `/workspace` (frame `world`: float64
/// fields `x, y, z, condition, sigma_min, class` per reachable pose; the shipped Foxglove
/// layout colours it by `condition`), with the device at home on `/tf` and `/scene` and its
/// arms' URDFs, so the 3D panel shows the cloud around the mechanism.
pub fn write_point_cloud(
    path: &Path,
    model: &DeviceModel,
    points: &[[f64; 6]],
) -> Result<(), LogError> {
    let p = partial_path(path).display().to_string();
    let mut sink = Sink::new(create_partial(path)?, &p)?;
    sink.add_foxglove::<PointCloud>("/workspace")?;
    sink.add_foxglove::<FrameTransforms>("/tf")?;
    sink.add_foxglove::<SceneUpdate>("/scene")?;
    sink.describe_device(model)?;
    if let Some(q) = model.home() {
        let frames = (0..model.arms().len())
            .map(|k| model.arms()[k].arm.frames(&q[model.arm_range(k)]))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| sink.err(e))?;
        let views: Vec<&[Se3]> = frames.iter().map(Vec::as_slice).collect();
        sink.send("/tf", 0, &frame_transforms(model, &views, 0))?;
        sink.send("/scene", 0, &scene(model, &[], 0))?;
    }
    let mut bytes = Vec::with_capacity(points.len() * 48);
    for pt in points {
        for v in pt {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
    }
    let names = ["x", "y", "z", "condition", "sigma_min", "class"];
    let fields = names
        .iter()
        .zip(0u32..)
        .map(|(n, i)| PackedElementField {
            name: (*n).into(),
            offset: 8 * i,
            r#type: packed_element_field::NumericType::Float64 as i32,
        })
        .collect();
    let cloud = PointCloud {
        timestamp: stamp(0),
        frame_id: "world".into(),
        pose: pose(&Se3::identity()),
        point_stride: 48,
        fields,
        data: bytes.into(),
    };
    sink.send("/workspace", 0, &cloud)?;
    sink.finish()?;
    publish(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every JSON schema written uses one `type` string per field (Foxglove's parser rejects a
    /// type list) and no `null`.
    fn single_typed(v: &Value) -> bool {
        match v {
            Value::Object(m) => m.iter().all(|(k, v)| {
                (k != "type" || v.is_string()) && v != &Value::Null && single_typed(v)
            }),
            Value::Array(a) => a.iter().all(single_typed),
            _ => true,
        }
    }

    #[test]
    fn custom_schemas_are_single_typed() {
        assert!(single_typed(&metrics_schema()));
        assert!(single_typed(&serde_json::from_str(STRING_SCHEMA).unwrap()));
        let mut rec = hd2_core::track::StepRecord {
            index: 0,
            t: 0.5,
            x: Vector3::zeros(),
            x_desired: Vector3::zeros(),
            axis: Vector3::z(),
            tracking_error: 0.0,
            closure_error_midpoint: 0.0,
            closure_error_axis_angle: 0.0,
            closure_error_attachment: 0.0,
            sigma_min: 0.0,
            sigma_max: 1.0,
            condition: f64::INFINITY,
        };
        let m = metrics(&rec, 500_000_000);
        assert!(m.get("condition").is_none() && m["sigma_max"] == json!(1.0));
        rec.condition = 3.0;
        assert_eq!(metrics(&rec, 0)["condition"], json!(3.0));
    }

    #[test]
    fn decimate_keeps_the_ends_and_the_bound() {
        let pts: Vec<_> = (0..2501)
            .map(|i| Vector3::new(f64::from(i), 0.0, 0.0))
            .collect();
        let d = decimate(&pts, 1000);
        assert!(d.len() <= 1001 && d[0] == pts[0] && d.last() == pts.last());
        assert_eq!(decimate(&pts[..3], 1000).len(), 3);
    }

    /// What a SIGKILL leaves is what is on disk at that moment: after every finished chunk a
    /// valid MCAP (every flushed message reads, no summary), never the chunk in progress; after
    /// `complete` the real summary.
    #[test]
    fn durable_file_is_valid_between_chunks() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.mcap");
        let file = DurableFile::new(File::create(&path).unwrap());
        let end = file.end();
        let mut w = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .create(file)
            .unwrap();
        let ch = w.add_channel(0, "/x", "json", &BTreeMap::new()).unwrap();
        let send = |w: &mut mcap::Writer<DurableFile>, i: u32| {
            let header = MessageHeader {
                channel_id: ch,
                sequence: i,
                log_time: u64::from(i),
                publish_time: u64::from(i),
            };
            w.write_to_known_channel(&header, b"{}").unwrap();
        };
        let on_disk = || {
            let bytes = std::fs::read(&path).unwrap();
            let mut n = 0;
            for m in mcap::MessageStream::new(&bytes).unwrap() {
                m.unwrap();
                n += 1;
            }
            (n, mcap::Summary::read(&bytes).unwrap().is_none())
        };
        for i in 0..10 {
            send(&mut w, i);
        }
        checkpoint(&mut w, &end).unwrap();
        assert_eq!(on_disk(), (10, true));
        for i in 10..15 {
            send(&mut w, i); // the chunk in progress stays in memory
        }
        assert_eq!(on_disk(), (10, true));
        w.flush().unwrap(); // a flush without a checkpoint puts nothing on disk
        assert_eq!(on_disk(), (10, true));
        checkpoint(&mut w, &end).unwrap();
        assert_eq!(on_disk(), (15, true));
        w.finish().unwrap();
        let mut file = w.into_inner();
        file.complete().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert!(bytes.ends_with(MAGIC));
        assert_eq!(
            mcap::Summary::read(&bytes)
                .unwrap()
                .unwrap()
                .stats
                .unwrap()
                .message_count,
            15
        );
        // The writer may only seek within what is not on disk yet.
        assert!(file.seek(std::io::SeekFrom::Start(0)).is_err());
    }

    /// Every write and cut a [`DurableFile`] makes, in order: `(offset, Some(bytes))` a write,
    /// `(len, None)` a cut.
    #[derive(Default)]
    struct Recorder(Vec<(u64, Option<Vec<u8>>)>);

    impl Store for Recorder {
        fn write_at(&mut self, offset: u64, bytes: &[u8]) -> std::io::Result<()> {
            self.0.push((offset, Some(bytes.to_vec())));
            Ok(())
        }

        fn set_len(&mut self, len: u64) -> std::io::Result<()> {
            self.0.push((len, None));
            Ok(())
        }

        fn sync(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    /// What a reader gets from `image`, the way `mcap.reader` reads it: the footer from the end,
    /// every message by a linear scan, and, when the footer points to a summary, its count
    /// (which must agree). `(messages, has a summary)`.
    fn readable(image: &[u8]) -> Result<(u64, bool), String> {
        let footer = mcap::read::footer(image).map_err(|e| format!("footer: {e}"))?;
        // `footer` reads the record's fields only; `mcap.reader` also checks its opcode and length.
        if image[image.len() - END_LEN..image.len() - 28] != end_footer()[..9] {
            return Err("the file does not end with a footer record".into());
        }
        let mut n = 0;
        for m in mcap::MessageStream::new(image).map_err(|e| e.to_string())? {
            m.map_err(|e| format!("scan: {e}"))?;
            n += 1;
        }
        if footer.summary_start != 0 {
            let summary = mcap::Summary::read(image)
                .map_err(|e| format!("summary: {e}"))?
                .ok_or("no summary")?;
            let count = summary.stats.ok_or("no statistics")?.message_count;
            if count != n {
                return Err(format!("the summary counts {count} messages, a scan {n}"));
            }
        }
        Ok((n, footer.summary_start != 0))
    }

    /// Issue 14 (CI of 2026-12-15): a `SIGKILL` during the overwrite of the provisional trailer
    /// left a file whose end was the middle of a chunk. Here a log of 100 checkpoints over
    /// incompressible messages (chunks of many pages, trailers at every page offset) is replayed
    /// write by write and, inside each write, page by page (where the kernel can stop a killed
    /// writer): from the end of the first write on, every state reads as a valid MCAP whose
    /// messages are those of a checkpoint, never fewer than before; the last one has the summary.
    #[test]
    fn a_kill_at_any_page_of_any_write_leaves_a_valid_file() {
        let file = DurableFile::new(Recorder::default());
        let end = file.end();
        let mut w = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .create(file)
            .unwrap();
        let ch = w.add_channel(0, "/x", "raw", &BTreeMap::new()).unwrap();
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        let mut sent = 0u32;
        let mut counts = vec![0u64];
        checkpoint(&mut w, &end).unwrap();
        for k in 0..100u32 {
            for _ in 0..1 + (k * 7) % 13 {
                let len = 100 + (sent as usize * 37) % 900;
                let data: Vec<u8> = (0..len)
                    .map(|_| {
                        seed = seed
                            .wrapping_mul(6_364_136_223_846_793_005)
                            .wrapping_add(1_442_695_040_888_963_407);
                        (seed >> 56) as u8
                    })
                    .collect();
                let header = MessageHeader {
                    channel_id: ch,
                    sequence: sent,
                    log_time: u64::from(sent),
                    publish_time: u64::from(sent),
                };
                w.write_to_known_channel(&header, &data).unwrap();
                sent += 1;
            }
            checkpoint(&mut w, &end).unwrap();
            counts.push(u64::from(sent));
        }
        w.finish().unwrap();
        let mut file = w.into_inner();
        file.complete().unwrap();

        let mut image: Vec<u8> = Vec::new();
        let mut last = 0;
        let mut states = 0;
        let mut pieces_over_one = 0;
        for (i, (at, op)) in file.store().0.iter().enumerate() {
            let check = |image: &[u8], last: &mut u64| {
                let (n, _) = readable(image)
                    .unwrap_or_else(|e| panic!("killed in write {i}: not valid: {e}"));
                assert!(counts.contains(&n) && n >= *last, "write {i}: {n} messages");
                *last = n;
            };
            match op {
                None => {
                    image.truncate(*at as usize);
                    check(&image, &mut last);
                }
                Some(bytes) => {
                    let (start, stop) = (*at as usize, *at as usize + bytes.len());
                    let mut from = start;
                    pieces_over_one += usize::from(start / 4096 != (stop - 1) / 4096);
                    while from < stop {
                        let to = ((from / 4096 + 1) * 4096).min(stop);
                        if image.len() < to {
                            image.resize(to, 0);
                        }
                        image[from..to].copy_from_slice(&bytes[from - start..to - start]);
                        from = to;
                        if i > 0 {
                            check(&image, &mut last);
                            states += 1;
                        }
                    }
                }
            }
        }
        assert_eq!(readable(&image), Ok((u64::from(sent), true)));
        assert!(
            states > 300 && pieces_over_one > 50,
            "{states} states, {pieces_over_one} split writes"
        );
        // Some checkpoint needed padding to keep its footer in one page, and the finished file
        // keeps every checkpoint record whole.
        let records: Vec<_> = mcap::read::LinearReader::new(&image)
            .unwrap()
            .map(Result::unwrap)
            .filter_map(|r| match r {
                mcap::records::Record::Unknown { opcode, data } if opcode == CHECKPOINT_OP => {
                    Some(data.len())
                }
                _ => None,
            })
            .collect();
        assert_eq!(records.len(), counts.len());
        assert!(
            records
                .iter()
                .all(|&l| (TRAILER_LEN..TRAILER_LEN + END_LEN).contains(&l))
        );
        assert!(records.iter().any(|&l| l > TRAILER_LEN));
    }
}
