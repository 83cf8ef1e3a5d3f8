"""The whole-device model files (issue 24, item 4), loaded by the libraries they are for:
MuJoCo compiles every gallery device's MJCF, its closure holds at the exported home to 1e-9 and
each arm's handle frame equals hd2's FK; Pinocchio loads the URDF with nq = the number of joints
(12 on the HD2) and its FK equals hd2's; the per-arm URDF writes revolute joints and reads its
passive joints back."""

import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import hd2

ROOT = Path(__file__).resolve().parents[2]
GALLERY = [None, "five_bar.toml", "delta.toml", "gough_stewart.toml"]


def device(name):
    return hd2.Device.hd2() if name is None else hd2.Device.from_toml(ROOT / "examples" / name)


def handle_body(dev, k):
    return "handle" if k == 0 else f"{dev.arms[k].name}/handle"


def near(dev, rng, scale=0.05):
    """The home with every coordinate moved a little (an open configuration: per-arm FK only)."""
    return [np.asarray(q) + scale * rng.standard_normal(len(q)) for q in dev.home]


@pytest.mark.parametrize("name", GALLERY)
def test_mjcf_loads_closes_at_home_and_matches_the_fk(name):
    dev = device(name)
    text = dev.to_mjcf()
    m = mujoco.MjModel.from_xml_string(text)
    d = mujoco.MjData(m)
    assert m.nu == len(dev.active_names)
    assert m.neq == len(dev.arms) - 1 + text.count(".mimic\"")
    # The home keyframe is hd2's home.
    assert np.array_equal(m.key_qpos[0], dev.mjcf_qpos(dev.home))
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    eq = d.efc_pos[d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY]
    assert eq.size == 6 * (len(dev.arms) - 1) + text.count(".mimic\"")
    assert np.abs(eq).max() <= 1e-9, np.abs(eq).max()
    rng = np.random.default_rng(7)
    for q in [dev.home, near(dev, rng), near(dev, rng)]:
        d.qpos[:] = dev.mjcf_qpos(q)
        mujoco.mj_kinematics(m, d)
        for k in range(len(dev.arms)):
            T = dev.handle_pose(k, q[k])
            b = d.body(handle_body(dev, k))
            assert np.abs(b.xpos - T[:3, 3]).max() <= 1e-12, (name, k)
            assert np.abs(b.xmat.reshape(3, 3) - T[:3, :3]).max() <= 1e-12, (name, k)
        for label in dev.active_names:
            assert m.actuator(label).trnid[0] == m.joint(label).id


def test_mjcf_of_the_hd2_names_joints_as_hd2_does():
    dev = hd2.Device.hd2()
    m = mujoco.MjModel.from_xml_string(dev.to_mjcf())
    joints = [m.joint(i).name for i in range(m.njnt)]
    assert joints == [f"{a.name}.{n}" for a in dev.arms for n in ["q1", "q2", "q3", "q4", "q5", "q6"]]
    assert m.nq == 12 and list(m.actuator_ctrllimited) == [0] * 6, "no invented actuator limits"


@pytest.mark.parametrize("name", [None, "five_bar.toml"])
def test_urdf_loads_in_pinocchio_with_one_coordinate_per_joint(name):
    dev = device(name)
    text = dev.to_urdf()
    model = pin.buildModelFromXML(text)
    n_joints = sum(len(q) for q in dev.home)
    assert model.nq == model.nv == n_joints
    root = ET.fromstring(text)
    assert [t.find("joint").get("name") for t in root.iter("transmission")] == dev.active_names
    assert [c.get("link2") for c in root.iter("hd2_closure")] == [f"{a.name}/handle" for a in dev.arms[1:]]
    assert not [j for j in root.iter("joint") if j.get("type") == "continuous"]
    data = model.createData()
    rng = np.random.default_rng(3)
    for q in [dev.home, near(dev, rng)]:
        # URDF joint values are hd2's joint variables; order: Pinocchio's joints by name.
        values = {f"{a.name}.{n}": v for a, qk in zip(dev.arms, q) for n, v in zip(a.joint_names, qk)}
        x = np.array([values[model.names[i]] for i in range(1, model.njoints)])
        pin.framesForwardKinematics(model, data, x)
        for k in range(len(dev.arms)):
            T = dev.handle_pose(k, q[k])
            M = data.oMf[model.getFrameId(handle_body(dev, k))]
            assert np.abs(M.homogeneous - T).max() <= 1e-12, (name, k)


def test_per_arm_urdf_is_revolute_and_reads_its_passive_joints_back(tmp_path):
    dev = hd2.Device.hd2()
    arm = dev.arms[0]
    text = arm.to_urdf()
    root = ET.fromstring(text)
    kinds = {j.get("name"): j.get("type") for j in root.iter("joint")}
    assert set(kinds.values()) == {"revolute", "fixed"}
    model = pin.buildModelFromXML(text)
    assert model.nq == 6
    back = hd2.Arm.from_urdf_text(text, "base", "tip")
    assert back.joint_names == arm.joint_names
    assert back.active == arm.active == [True, True, True, False, False, False]
    rng = np.random.default_rng(5)
    for _ in range(3):
        q = rng.uniform(-np.pi, np.pi, 6)
        assert np.abs(back.forward(q) - arm.forward(q)).max() <= 1e-12
    # Joints without limits come back without limits (the chart [-pi, pi] was only URDF's).
    assert 'hd2 unbounded_joints="q1 q2 q3 q4 q5 q6"' in text
    assert hd2.Arm.from_urdf_text(text, "base", "tip").to_urdf() == text
