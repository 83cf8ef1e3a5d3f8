//! The tracking log ([`TrackLog`]): one record per step on every per-step topic.

#[allow(clippy::wildcard_imports)]
use super::*;

/// An MCAP tracking log being written.
pub struct TrackLog<W: LogStream> {
    sink: Sink<W>,
    /// The final path, for logs made by [`TrackLog::create`] (written as `.partial` until then).
    publish: Option<std::path::PathBuf>,
    flush_every: usize,
    since_flush: usize,
    joint_names: Vec<String>,
    trail: Trail,
    described: bool,
    radius: f64,
    /// The trajectory, when its axes orient `/handle/desired` ([`TrackLog::set_desired_axes`]).
    desired_axes: Option<hd2_core::track::Trajectory>,
    /// The ROS 2 companion file, when asked for ([`TrackLog::add_ros2`]).
    ros2: Option<super::ros2::Ros2File>,
}

impl TrackLog<DurableFile> {
    /// Creates `<path>.partial` (renamed to `path` by [`TrackLog::finish`]) and writes the
    /// schemas, channels, URDFs and metadata. See the [module docs](super) on crash safety.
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
            trail: Trail::new(TRAIL_POINTS),
            described: false,
            radius,
            desired_axes: None,
            ros2: None,
        })
    }

    /// Also writes every step as ROS 2 messages (CDR, `ros2msg` schemas) to a second MCAP file
    /// at `path`: `/tf`, `/joint_states` and `/robot_description` (the whole-device URDF), for
    /// `ros2 bag play` and RViz (see [`super::ros2`]). Crash-safe as this log (`.partial`,
    /// checkpointed with it, renamed by [`TrackLog::finish`]).
    pub fn add_ros2(&mut self, path: &Path, model: &DeviceModel) -> Result<(), LogError> {
        self.ros2 = Some(super::ros2::Ros2File::create(path, model)?);
        Ok(())
    }

    /// `/handle/desired` takes its orientation from `trajectory`'s axes (the handle's z on the
    /// prescribed axis: [`Trajectory::desired_axis`](hd2_core::track::Trajectory::desired_axis));
    /// a trajectory without axes leaves it the identity. Keeps a copy when it has axes.
    pub fn set_desired_axes(&mut self, trajectory: &hd2_core::track::Trajectory) {
        self.desired_axes = trajectory
            .start_axis()
            .is_some()
            .then(|| trajectory.clone());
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
        if let Some(r) = &mut self.ros2 {
            r.step(t_ns, &tf, q)?;
        }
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
        let orientation = desired_orientation(self.desired_axes.as_ref(), rec.t);
        let desired = Pose {
            position: fvec(&rec.x_desired),
            orientation: quat(&orientation),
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
            e.lines
                .push(line(&self.trail.points(), PALETTE[2], self.radius));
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

    /// One message on a channel added by [`TrackLog::add_json_topic`], at time `t`: any value
    /// that serialises to the channel's schema (a `serde_json::Value`, or a typed record, which
    /// skips building the tree).
    pub fn write_json(
        &mut self,
        topic: &str,
        t: f64,
        value: &(impl serde::Serialize + ?Sized),
    ) -> Result<(), LogError> {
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
        if let Some(r) = &mut self.ros2 {
            r.flush()?;
        }
        self.sink.flush()
    }

    /// Gives the log up after a write error: a log made by [`TrackLog::create`] removes its
    /// `.partial` file (an incomplete log never survives a failed run).
    pub fn abandon(mut self) {
        let path = self.publish.clone();
        if let Some(r) = self.ros2.take() {
            r.abandon();
        }
        drop(self);
        if let Some(p) = path {
            let _ = std::fs::remove_file(partial_path(&p));
        }
    }

    /// Writes the summary and footer; the file is complete (and, made by
    /// [`TrackLog::create`], renamed from `.partial` to its final name).
    pub fn finish(mut self) -> Result<(), LogError> {
        if let Some(r) = self.ros2.take() {
            r.finish()?;
        }
        self.sink.finish().map(drop)?;
        match &self.publish {
            Some(path) => publish(path),
            None => Ok(()),
        }
    }
}

/// One `/metrics` message: every field of the record by its schema
/// ([`metrics_schema`](super::metrics_schema)), a vector as `{x, y, z}`, a scalar as a number
/// — left out when not finite, which Foxglove plots as a gap.
/// `/handle/desired`'s orientation at `t`: the handle's z on the trajectory's axis there (the
/// shortest rotation from z; the spin is free), the identity without axes.
pub(super) fn desired_orientation(trajectory: Option<&hd2_core::track::Trajectory>, t: f64) -> Se3 {
    trajectory
        .and_then(|traj| traj.desired_axis(t))
        .map_or_else(Se3::identity, |a| {
            Se3::new(crate::visual::z_onto(&a), Vector3::zeros())
        })
}

pub(super) fn metrics(rec: &StepRecord, t_ns: u64) -> Value {
    use hd2_core::record::Record;
    let row = rec.row();
    let mut m = Map::new();
    m.insert(
        "timestamp".into(),
        json!({"sec": t_ns / 1_000_000_000, "nsec": t_ns % 1_000_000_000}),
    );
    for (field, _, columns) in StepRecord::fields() {
        let v = &row[columns];
        if let [x, y, z] = v {
            m.insert(field.into(), vec_json(&Vector3::new(*x, *y, *z)));
        } else if v[0].is_finite() {
            m.insert(field.into(), json!(v[0]));
        }
    }
    Value::Object(m)
}
