//! What Foxglove draws: the device metadata, the `/tf` frame tree and the `/scene` entities.

#[allow(clippy::wildcard_imports)]
use super::*;

/// The `device` metadata record of a log: the core's `DeviceInfo`, one entry per key (strings
/// as they are, every other value as its JSON text), so a log names its device with the same
/// keys as `hd2 info --json`.
pub(super) fn device_metadata(model: &DeviceModel) -> Result<BTreeMap<String, String>, String> {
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
pub(super) fn frame_transforms(
    model: &DeviceModel,
    arm_frames: &[&[Se3]],
    t_ns: u64,
) -> FrameTransforms {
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

/// The handle's length at home ([`DeviceModel::handle_length`]), or 10 % of the length scale
/// without a home (or for coincident attachments).
pub(super) fn handle_length(model: &DeviceModel) -> f64 {
    model
        .home()
        .and_then(|q| model.handle_length(q).ok())
        .filter(|l| *l > 1e-9)
        .unwrap_or(0.1 * model.length_scale())
}

/// The handle's diameter in link radii: wider than the links' (2 radii) it encloses.
pub(super) const HANDLE_DIAMETER: f64 = 2.6;

/// `/scene`: every link's visuals locked to its frame, the handle, and the desired path.
pub(super) fn scene(model: &DeviceModel, desired: &[Vector3<f64>], t_ns: u64) -> SceneUpdate {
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
    // The handle encloses the arms' last links (their half-handles lie along it, diameter
    // 2 × radius), so it shows while the loop is closed.
    let mut handle = entity("handle", "handle");
    handle.cylinders.push(CylinderPrimitive {
        pose: pose(&Se3::identity()),
        size: fvec(&Vector3::new(
            HANDLE_DIAMETER * radius,
            HANDLE_DIAMETER * radius,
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

pub(super) fn line(points: &[Vector3<f64>], c: [f64; 3], radius: f64) -> LinePrimitive {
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
/// A path kept in bounded memory: every `stride`-th point pushed, at most `2 max` of them;
/// when full, every other kept point is dropped and the stride doubles. What it holds is an
/// evenly spaced subsample of everything pushed (the handle's trail over a run of any length:
/// it was every point, 24 B a step, issue 25).
#[derive(Clone, Debug)]
pub(super) struct Trail {
    pub(super) kept: Vec<Vector3<f64>>,
    stride: usize,
    pushed: usize,
    last: Option<Vector3<f64>>,
    max: usize,
}

impl Trail {
    pub(super) fn new(max: usize) -> Self {
        let max = max.max(2);
        Self {
            kept: Vec::with_capacity(2 * max),
            stride: 1,
            pushed: 0,
            last: None,
            max,
        }
    }

    /// Points pushed so far.
    pub(super) fn len(&self) -> usize {
        self.pushed
    }

    pub(super) fn push(&mut self, p: Vector3<f64>) {
        if self.pushed.is_multiple_of(self.stride) {
            if self.kept.len() == 2 * self.max {
                let mut i = 0;
                self.kept.retain(|_| {
                    i += 1;
                    i % 2 == 1
                });
                self.stride *= 2;
            }
            if self.pushed.is_multiple_of(self.stride) {
                self.kept.push(p);
            }
        }
        self.pushed += 1;
        self.last = Some(p);
    }

    /// At most about `max` points (and the last pushed), evenly spaced over the whole path.
    pub(super) fn points(&self) -> Vec<Vector3<f64>> {
        let mut out = decimate(&self.kept, self.max);
        if let Some(last) = self.last
            && out.last() != Some(&last)
        {
            out.push(last);
        }
        out
    }
}

pub(super) fn decimate(points: &[Vector3<f64>], max: usize) -> Vec<Vector3<f64>> {
    let stride = points.len().div_ceil(max.max(2)).max(1);
    let mut out: Vec<_> = points.iter().step_by(stride).copied().collect();
    if let Some(last) = points.last()
        && out.last() != Some(last)
    {
        out.push(*last);
    }
    out
}
