//! The messages a live view streams (`hd2 servo --live`): the same `/tf`, `/scene` and
//! `/joints` messages as the log's, built from a configuration, for a Foxglove WebSocket
//! server to send.

#[allow(clippy::wildcard_imports)]
use super::*;

/// `/tf` at the concatenated joint vector `q` and time `t` (s): the log's frames, by forward
/// kinematics. Errors when `q` does not fit the model.
pub fn live_tf(model: &DeviceModel, q: &[f64], t: f64) -> Result<FrameTransforms, String> {
    model.check_q(q).map_err(|e| e.to_string())?;
    let frames = (0..model.arms().len())
        .map(|k| model.arms()[k].arm.frames(&q[model.arm_range(k)]))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| e.to_string())?;
    let views: Vec<&[Se3]> = frames.iter().map(Vec::as_slice).collect();
    Ok(frame_transforms(model, &views, nanos(t)))
}

/// `/scene` at time `t`: the mechanism locked to the `/tf` frames and the desired path.
#[must_use]
pub fn live_scene(model: &DeviceModel, desired_path: &[Vector3<f64>], t: f64) -> SceneUpdate {
    scene(model, &decimate(desired_path, 4 * TRAIL_POINTS), nanos(t))
}

/// `/joints` at `q` and time `t` (every joint, named `arm.joint`).
#[must_use]
pub fn live_joints(model: &DeviceModel, q: &[f64], t: f64) -> JointStates {
    JointStates {
        timestamp: stamp(nanos(t)),
        joints: model
            .joint_labels()
            .concat()
            .into_iter()
            .zip(q)
            .map(|(name, &position)| JointState {
                name,
                position: Some(position),
                ..Default::default()
            })
            .collect(),
    }
}
