//! `--live`: a Foxglove WebSocket server (the Foxglove SDK's own, `foxglove::WebSocketServer`)
//! that streams a running loop's `/tf`, `/scene` and `/joints` — the log's topics and schemas —
//! so Foxglove (*Open connection → Foxglove WebSocket*) shows the device while it runs.
//!
//! The loop never waits for the view: it offers its configuration to a
//! [`ServoMonitor`](hd2_core::haptic::ServoMonitor) (a lock only tried), and this module's
//! thread reads it at [`LIVE_HZ`], computes the frames and hands the messages to the server,
//! whose own threads send them.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context as _;
use foxglove::schemas::{FrameTransforms, JointStates, SceneUpdate};
use hd2_core::device::DeviceModel;
use nalgebra::Vector3;

/// How often the view is sent (Hz): what a 3D panel shows smoothly.
pub const LIVE_HZ: f64 = 30.0;

/// The default address of `--live` (Foxglove's own default port).
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// A running server and its channels.
pub struct Live {
    /// The context the channels and the server share (kept: channels need it alive).
    _ctx: std::sync::Arc<foxglove::Context>,
    server: foxglove::WebSocketServerHandle,
    tf: foxglove::Channel<FrameTransforms>,
    scene: foxglove::Channel<SceneUpdate>,
    joints: foxglove::Channel<JointStates>,
}

impl Live {
    /// Starts the server on `addr` (`host:port`; port 0 picks a free one) and says where on
    /// stderr (`hd2: live view on ws://HOST:PORT …`).
    pub fn start(addr: &str) -> anyhow::Result<Self> {
        let (host, port) = addr.rsplit_once(':').ok_or_else(|| {
            crate::bad_argument(format!(
                "--live {addr}: expected HOST:PORT, e.g. {DEFAULT_ADDR}"
            ))
        })?;
        let port: u16 = port.parse().map_err(|_| {
            crate::bad_argument(format!("--live {addr}: the port must be 0 to 65535"))
        })?;
        let ctx = foxglove::Context::new();
        let server = ctx
            .websocket_server()
            .name("hd2")
            .bind(host, port)
            .start_blocking()
            .with_context(|| format!("--live: starting the Foxglove WebSocket server on {addr}"))?;
        eprintln!(
            "hd2: live view on ws://{host}:{} (Foxglove: Open connection → Foxglove WebSocket)",
            server.port()
        );
        Ok(Self {
            tf: ctx.channel_builder("/tf").build(),
            scene: ctx.channel_builder("/scene").build(),
            joints: ctx.channel_builder("/joints").build(),
            server,
            _ctx: ctx,
        })
    }

    /// Clients connected now.
    pub fn clients(&self) -> usize {
        self.server.client_count()
    }

    /// Streams `latest()` at [`LIVE_HZ`] until `done`: `/tf` and `/joints` each time, `/scene`
    /// every second (so a client that connects later gets it too). `t0` is the loop's start.
    pub fn stream(
        &self,
        model: &DeviceModel,
        desired_path: &[Vector3<f64>],
        latest: &dyn Fn() -> Vec<f64>,
        done: &AtomicBool,
    ) {
        let t0 = Instant::now();
        let period = Duration::from_secs_f64(1.0 / LIVE_HZ);
        let mut next_scene = t0;
        while !done.load(Ordering::Relaxed) {
            let t = t0.elapsed().as_secs_f64();
            if Instant::now() >= next_scene {
                self.send_scene(model, desired_path, t);
                next_scene += Duration::from_secs(1);
            }
            self.send_state(model, &latest(), t);
            std::thread::sleep(period);
        }
    }

    /// Sends `/scene` (the mechanism and the desired path) at time `t` (s).
    pub fn send_scene(&self, model: &DeviceModel, desired_path: &[Vector3<f64>], t: f64) {
        self.scene
            .log(&hd2_io::mcap_log::live_scene(model, desired_path, t));
    }

    /// Sends `/tf` and `/joints` at the configuration `q` and time `t` (nothing for a `q` that
    /// does not fit, e.g. before the first cycle).
    pub fn send_state(&self, model: &DeviceModel, q: &[f64], t: f64) {
        if let Ok(tf) = hd2_io::mcap_log::live_tf(model, q, t) {
            self.tf.log(&tf);
            self.joints.log(&hd2_io::mcap_log::live_joints(model, q, t));
        }
    }

    /// Stops the server (its connections closed) and waits for it.
    pub fn stop(self) {
        let _ = self.server.stop();
    }
}
