//! The workspace sweep as a point cloud on `/workspace`.

#[allow(clippy::wildcard_imports)]
use super::*;

/// Writes a workspace sweep: one `foxglove.PointCloud` on `/workspace` (frame `world`: float64
/// fields `x, y, z, condition, sigma_min, class` per reachable pose; the shipped Foxglove
/// layout colours it by `condition`), with the device at home on `/tf` and `/scene` and its
/// arms' URDFs, so the 3D panel shows the cloud around the mechanism.
///
/// The `.partial` file is a valid MCAP from its first checkpoint on: the device and the scene
/// are checkpointed before the cloud is packed and compressed, so a kill while the cloud is
/// written leaves a log with the mechanism and no cloud, never a file a reader rejects.
pub fn write_point_cloud(
    path: &Path,
    model: &DeviceModel,
    points: &[[f64; 6]],
) -> Result<(), LogError> {
    let p = partial_path(path).display().to_string();
    write_point_cloud_to(create_partial(path)?, &p, model, points)?;
    publish(path)
}

/// A point cloud of any float64 fields on `/workspace`, as [`write_point_cloud`] writes the
/// sweep's: one `foxglove.PointCloud` (frame `world`, the fields `names` per point, the first
/// three `x, y, z`), with the device at home on `/tf` and `/scene`; crash-safe alike. The
/// dynamics maps (`hd2 workspace --measures`) use it.
pub fn write_point_cloud_fields<const N: usize>(
    path: &Path,
    model: &DeviceModel,
    names: &[&str; N],
    points: &[[f64; N]],
) -> Result<(), LogError> {
    let p = partial_path(path).display().to_string();
    write_fields_to(create_partial(path)?, &p, model, names, points)?;
    publish(path)
}

/// [`write_point_cloud`] into any log stream (`label` names it in errors), without the rename;
/// returns the completed stream.
pub(super) fn write_point_cloud_to<W: LogStream>(
    stream: W,
    label: &str,
    model: &DeviceModel,
    points: &[[f64; 6]],
) -> Result<W, LogError> {
    let names = ["x", "y", "z", "condition", "sigma_min", "class"];
    write_fields_to(stream, label, model, &names, points)
}

fn write_fields_to<W: LogStream, const N: usize>(
    stream: W,
    label: &str,
    model: &DeviceModel,
    names: &[&str; N],
    points: &[[f64; N]],
) -> Result<W, LogError> {
    let mut sink = Sink::new(stream, label)?;
    sink.flush()?;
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
    // On disk before the long part (packing, compressing and writing the cloud).
    sink.flush()?;
    let mut bytes = Vec::with_capacity(points.len() * 8 * N);
    for pt in points {
        for v in pt {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
    }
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
        point_stride: 8 * N as u32,
        fields,
        data: bytes.into(),
    };
    sink.send("/workspace", 0, &cloud)?;
    sink.finish()
}
