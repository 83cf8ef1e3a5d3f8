"""Issue 25 minors: arms pickle as their own TOML (a DH arm keeps its table, a spherical joint
its kind, bit for bit), URDF text and paths are told apart by the call, not by sniffing, and the
result classes State, WorkspaceResult and Sensitivity compare by value."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import hd2

TABLE = np.array([[np.pi / 2, 0.0, 0.1, 0.0], [0.0, 0.215, 0.0, 0.3], [np.pi / 2, 0.0, 0.0, -0.2]])


def test_dh_arm_pickles_with_its_table_bit_for_bit():
    arm = hd2.Arm.from_dh(TABLE, convention="modified", kinds=["revolute", "prismatic", "revolute"],
                          active=[True, True, False], tip=np.diag([1.0, 1.0, 1.0, 1.0]), name="dh")
    back = pickle.loads(pickle.dumps(arm))
    s, b = arm.structure(), back.structure()
    assert b["dh"] is not None and b["dh"]["convention"] == "modified"
    assert [r["kind"] for r in b["dh"]["rows"]] == ["revolute", "prismatic", "revolute"]
    assert back.to_toml() == arm.to_toml()
    for key in ("alpha", "a", "d", "theta"):
        assert [r[key] for r in b["dh"]["rows"]] == [r[key] for r in s["dh"]["rows"]]
    q = np.array([0.3, 0.05, -0.7])
    assert np.array_equal(back.forward(q), arm.forward(q))
    assert back.active == arm.active


def test_urdf_and_chain_arms_round_trip_through_toml():
    urdf = hd2.Arm.from_dh(TABLE).to_urdf()
    arm = hd2.Arm.from_urdf_text(urdf, "base", "tip", active=["joint1"])
    back = hd2.Arm.from_toml_text(arm.to_toml())
    q = np.array([0.1, -0.4, 0.8])
    assert np.array_equal(back.forward(q), arm.forward(q))
    assert back.active == [True, False, False]
    ball = hd2.Arm.from_chain([{"name": "s", "kind": "spherical", "active": False},
                               {"name": "r", "placement": {"xyz": [0.1, 0.0, 0.0]}}])
    again = pickle.loads(pickle.dumps(ball))
    assert again.joint_names == ["s.x", "s.y", "s.z", "r"]
    assert again.to_toml() == ball.to_toml()
    with pytest.raises(hd2.Error, match="belong to a device file"):
        hd2.Arm.from_toml_text('urdf = "x.urdf"\n' + arm.to_toml())
    with pytest.raises(hd2.Error, match="colour"):
        hd2.Arm.from_toml_text("colour = 1\n" + arm.to_toml())


def test_urdf_text_and_paths_are_separate_calls(tmp_path):
    text = hd2.Arm.from_dh(TABLE).to_urdf()
    with pytest.raises(hd2.Error, match="this is URDF text, not a path"):
        hd2.Arm.from_urdf(text, "base", "tip")
    p = tmp_path / "arm.urdf"
    p.write_text(text)
    a, b = hd2.Arm.from_urdf(p, "base", "tip"), hd2.Arm.from_urdf_text(text, "base", "tip")
    assert a.to_toml() == b.to_toml()
    with pytest.raises(FileNotFoundError):
        hd2.Arm.from_urdf(str(tmp_path / "robot.urdf"), "base", "tip")


def test_results_compare_by_value():
    dev = hd2.Device.hd2()
    home = dev.home
    motors = np.concatenate([home[0][:3], home[1][:3]])
    a, b = dev.assemble(motors), dev.assemble(motors)
    assert a == b and not (a != b)
    c = dev.assemble(motors + np.array([1e-3, 0, 0, 0, 0, 0]))
    assert a != c
    assert a != "state"
    p = dev.handle_pose(0, home[0])[:3, 3]
    w1 = dev.workspace(p - 0.02, p + 0.02, 0.02)
    w2 = dev.workspace(p - 0.02, p + 0.02, 0.02)
    for w in (w1, w2):
        # The timing differs from run to run: compare the rest (the summary is a typed record).
        timing = {k: 0.0 for k in w.summary if "time" in k or "per_second" in k}
        assert len(timing) == 2
        w.summary = hd2.WorkspaceSummary({**w.summary.to_dict(), **timing})
    assert w1 == w2
    s1, s2 = dev.sensitivity(home), dev.sensitivity(home)
    assert s1 == s2
    s2.matrix = s2.matrix.copy()
    s2.matrix[0, 0] += 1.0
    assert s1 != s2


def test_arms_and_devices_compare_by_model():
    # Issue 24: they compared by identity.
    dev1, dev2 = hd2.Device.hd2(), hd2.Device.hd2()
    assert dev1 == dev2 and hash(dev1) == hash(dev2) and dev1 is not dev2
    assert dev1 != hd2.Device.hd2(l2=0.2) and dev1 != "device"
    a, b = dev1.arms[0], dev2.arms[0]
    assert a == b and hash(a) == hash(b) and a is not b
    assert a != dev1.arms[1]  # another name and base-side geometry
    assert pickle.loads(pickle.dumps(a)) == a and pickle.loads(pickle.dumps(dev1)) == dev1
    assert len({a, b, dev1.arms[1]}) == 2
    arm = hd2.Arm.from_dh([[0, 0.1, 0, 0], [0, 0.2, 0, 0]])
    assert arm != hd2.Arm.from_dh([[0, 0.1, 0, 0], [0, 0.2 + 1e-12, 0, 0]])
