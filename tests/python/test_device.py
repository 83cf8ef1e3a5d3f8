"""The binding surface of hd2.Device: preset, file, analyze keys and shapes, assembly, IK,
statics, and errors."""

import os
import warnings

import numpy as np
import pytest

import hd2

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


@pytest.fixture(scope="module")
def dev():
    return hd2.Device.hd2()


def test_preset_info(dev):
    info = dev.info()
    assert info["name"] == "HD2 reference"
    assert info["arms"] == ["A", "B"]
    assert info["mobility"]["controlled"] == 5 and info["mobility"]["redundancy"] == 1
    assert {"first": "A.q6", "second": "B.q6", "sign": 1.0, "eliminated": True} in info["dependent_twists"]
    assert any("L7" in n for n in info["notes"])
    assert dev.active_names == ["A.q1", "A.q2", "A.q3", "B.q1", "B.q2", "B.q3"]
    assert [a.name for a in dev.arms] == ["A", "B"] and dev.arms[0].dof == 6
    assert len(dev.home) == 2 and dev.home[0].shape == (6,)
    np.testing.assert_allclose(dev.base_poses[1][:3, 3], [0.0, -0.3, 0.0])


def test_file_equals_preset(dev):
    f = hd2.Device.from_toml(os.path.join(ROOT, "examples", "hd2.toml"))
    for a, b in zip(f.home, dev.home):
        np.testing.assert_allclose(a, b, atol=1e-12)


def test_analyze_attributes_and_shapes(dev):
    a = dev.analyze(dev.home)
    shapes = {
        "passive_jacobian": (6, 5), "active_jacobian": (6, 6), "passive_rate_map": (5, 6),
        "internal_wrench": (6, 1), "compatibility": (1, 6), "admissible_basis": (6, 5),
        "system_jacobian": (6, 6), "system_jacobian_b": (6, 6), "device_jacobian": (6, 5),
        "omega_jacobian": (3, 5), "velocity_jacobian": (3, 5),
    }
    for key, shape in shapes.items():
        assert getattr(a, key).shape == shape, key
    assert a.classification == "regular"
    assert a.closure_residual < 1e-12
    assert a.singular_values.device.shape == (5,)
    assert len(a.singular_values.arms) == 2
    assert a.arms[0].name == "A" and a.arms[0].jacobian.shape == (6, 6) and a.arms[1].tip_pose.shape == (4, 4)
    assert a.mobility.controlled == 5
    np.testing.assert_allclose(a.compatibility @ a.admissible_basis, 0.0, atol=1e-14)
    np.testing.assert_array_equal(np.vstack([a.omega_jacobian, a.velocity_jacobian]), a.device_jacobian)
    np.testing.assert_allclose((a.system_jacobian - a.system_jacobian_b) @ a.admissible_basis, 0.0, atol=1e-12)


def test_inverse_and_assemble_round_trip(dev):
    st = dev.inverse([0.21, -0.14, -0.06], [0.1, 1.0, 0.0], spin=0.2, guess=dev.home)
    assert st.closure_residual < 1e-12
    np.testing.assert_allclose(st.handle_pose[:3, 3], [0.21, -0.14, -0.06], atol=1e-12)
    axis = np.array([0.1, 1.0, 0.0]) / np.linalg.norm([0.1, 1.0, 0.0])
    np.testing.assert_allclose(st.handle_pose[:3, 2], axis, atol=1e-12)
    active = np.concatenate([st.q[0][:3], st.q[1][:3]])
    back = dev.assemble(active, guess=st.q)
    assert back.closure_residual < 1e-12 and abs(back.floated[0][1]) < 1e-9
    for a, b in zip(back.q, st.q):
        np.testing.assert_allclose(a, b, atol=1e-9)
    ls = dev.assemble(active + 0.01, float_active=False)
    assert ls.closure_residual > 1e-5 and ls.floated == []


def test_assembly_never_silently_moves_a_motor(dev):
    """Issue 22 item 6: a floated motor that would have to move past the readings' consistency
    tolerance is an error naming it, unless the caller allows the move."""
    a = np.concatenate([np.asarray(h)[:3] for h in dev.home])
    a[1] += 0.3
    with pytest.raises(hd2.Error, match=r"would move motor '[AB]\.q\d' by 0\.\d+"):
        dev.assemble(a)
    st = dev.assemble(a, max_floated_motion=float("inf"))
    # Every coupled motor shares the inconsistency (issue 25): the correction as a whole (the
    # 2-norm the limit bounds) exceeds the tolerance.
    correction = np.linalg.norm([m for _, m in st.floated])
    assert correction > 0.05 and st.closure_residual < 1e-12
    with pytest.raises(hd2.Error, match="max_floated_motion"):
        dev.assemble(a, max_floated_motion=float("nan"))


def test_statics_virtual_work_and_round_trip(dev):
    q = dev.home
    a = dev.analyze(q)
    w = np.array([0.0, 0.0, 0.0, 1.0, -2.0, 0.5])  # a pure force: fully renderable
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tau = dev.torques(q, w)
    for k in range(5):
        rate = a.admissible_basis[:, k]
        assert abs(tau @ rate - w @ (a.system_jacobian @ rate)) < 1e-12
    np.testing.assert_allclose(dev.wrench(q, tau), w, atol=1e-10)
    tau_s = dev.torques(q, w, squeeze=3.0)
    assert abs(dev.squeeze(q, tau_s) - 3.0) < 1e-10
    # The moment about the handle axis (+y at home) is dropped with a warning.
    with pytest.warns(RuntimeWarning, match="cannot be rendered"):
        t = dev.torques(q, [0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(t, 0.0, atol=1e-12)


@pytest.mark.parametrize(
    "call, needle",
    [
        (lambda d: d.analyze([np.zeros(6)]), "expected 2 per-arm joint vectors, got 1"),
        (lambda d: d.analyze([np.zeros(6), np.zeros(5)]), "q[1] (arm 'B'): expected shape (6,), got (5,)"),
        (lambda d: d.analyze(3.0), "expected a list of 2 per-arm joint vectors"),
        (lambda d: d.assemble(np.zeros(5)), "active: expected shape (6,), got (5,)"),
        (lambda d: d.inverse([2.0, 0.0, 0.0], [0, 1, 0]), "unreachable pose: arm 'A'"),
        (lambda d: d.inverse([0.2, -0.15, 0.0], [0, 0, 0]), "zero length"),
        (lambda d: d.inverse([0.2, -0.15, 0.0], [0, 1, 0], spin=float("nan")), "spin"),
        (lambda d: d.torques(d.home, np.zeros(5)), "wrench: expected shape (6,)"),
        (lambda d: d.wrench(d.home, [np.nan] * 6), "non-finite"),
        (lambda d: hd2.Device.from_toml("/nonexistent.toml"), "cannot read"),
        (lambda d: d.handle_pose(5, np.zeros(6)), "out of range"),
    ],
)
def test_bad_input(dev, call, needle):
    # A missing file is FileNotFoundError (an OSError); every other bad input is an hd2.Error,
    # which is a ValueError.
    expected = FileNotFoundError if needle.startswith("cannot read") else hd2.Error
    with pytest.raises(expected) as info:
        call(dev)
    assert needle in str(info.value)


def test_bad_device_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("name = 'x'\ncolour = 1\n")
    with pytest.raises(ValueError, match=r"bad.toml: line 2: unknown field `colour`"):
        hd2.Device.from_toml(str(p))


def test_workspace_sweep(dev):
    c = dev.handle_pose(0, dev.home[0])[:3, 3]
    ws = dev.workspace(c - 0.08, c + 0.08, 0.04)
    assert ws.table.shape == (125, 16) and ws.columns[10] == "condition"
    reach = ws.table[:, 6] == 1
    assert ws.summary["reachable_poses"] == int(reach.sum()) > 0
    # The measures at the home point equal the device analysis there.
    centre = np.argmin(np.linalg.norm(ws.table[:, :3] - c, axis=1))
    assert np.linalg.norm(ws.table[centre, :3] - c) < 1e-12
    assert abs(ws.table[centre, 10] - dev.analyze(dev.home).condition) < 1e-9
    two = dev.workspace(c - 0.04, c + 0.04, 0.04, axes=[[0, 1, 0], [0.1, 1, 0]])
    assert two.table.shape == (54, 16)
    with pytest.raises(ValueError, match="x max"):
        dev.workspace(c, c - 0.1, 0.01)
    with pytest.raises(ValueError, match="resolution"):
        dev.workspace(c - 0.1, c + 0.1, 0.0)


def test_devices_pickle(dev, tmp_path):
    import pickle

    back = pickle.loads(pickle.dumps(dev))
    for a, b in zip(back.home, dev.home):
        np.testing.assert_array_equal(a, b)
    src = open(os.path.join(ROOT, "examples", "hd2.toml")).read()
    p = tmp_path / "dev.toml"
    p.write_text(src.replace('name = "HD2 reference"', 'name = "copy"'))
    f = hd2.Device.from_toml(str(p))
    g = pickle.loads(pickle.dumps(f))
    assert g.name == "copy" and g.info()["mobility"] == f.info()["mobility"]
    np.testing.assert_array_equal(g.analyze(g.home).device_jacobian, f.analyze(f.home).device_jacobian)


def test_devices_from_python_and_back(dev, tmp_path):
    """Issue 22 item 2: a device from Arm objects, from TOML text and from a dict, and
    ``to_toml()`` that round-trips (the same model: the same file again, identical analyses)."""
    import pickle

    text = dev.to_toml()
    again = hd2.Device.from_toml_text(text)
    assert again.to_toml() == text
    a0, a1 = dev.analyze(dev.home), again.analyze(again.home)
    np.testing.assert_array_equal(a0.device_jacobian, a1.device_jacobian)
    assert again.info()["notes"] == dev.info()["notes"] and again.name == dev.name
    # From the preset's own arms, bases, handle attachments and home: the same device.
    built = hd2.Device.from_arms(dev.arms, bases=dev.base_poses, handles=dev.handle_poses,
                                 home=dev.home, name=dev.name, length_scale=dev.info()["length_scale"])
    b = built.analyze(built.home)
    np.testing.assert_array_equal(b.device_jacobian, a0.device_jacobian)
    assert b.classification == "regular" and b.mobility.controlled == 5
    back = pickle.loads(pickle.dumps(built))
    np.testing.assert_array_equal(back.analyze(back.home).device_jacobian, a0.device_jacobian)
    # Without a home; and a home that does not close the loop is refused.
    bare = hd2.Device.from_arms(dev.arms, bases=dev.base_poses, handles=dev.handle_poses)
    assert bare.inverse([0.2, -0.15, -0.05], [0, 1, 0], guess=dev.home).closure_residual < 1e-12
    # `home` is a list, never None (issue 24): a device without one says so by has_home and an error.
    assert dev.has_home and not bare.has_home
    with pytest.raises(hd2.Error, match="no home configuration"):
        bare.home
    bad = [np.array(q) for q in dev.home]
    bad[0][1] += 0.2
    with pytest.raises(hd2.Error, match="not closed"):
        hd2.Device.from_arms(dev.arms, bases=dev.base_poses, handles=dev.handle_poses, home=bad)
    with pytest.raises(hd2.Error, match="one 4×4 pose per arm"):
        hd2.Device.from_arms(dev.arms, bases=dev.base_poses[:1])
    # A dict with the device file's structure (numpy arrays allowed); errors name the key.
    rows = [dict(alpha=np.pi / 2, a=0.0, d=0.0, theta=0.0, name="q1"),
            dict(alpha=0.0, a=0.215, d=0.0, theta=0.0, name="q2"),
            dict(alpha=np.pi / 2, a=0.0, d=0.0, theta=0.0, name="q3"),
            dict(alpha=-np.pi / 2, a=0.0, d=0.17, theta=np.pi / 2, active=False, name="q4"),
            dict(alpha=np.pi / 2, a=0.0, d=0.0, theta=-np.pi / 2, active=False, name="q5"),
            dict(alpha=0.0, a=0.0, d=-0.05, theta=0.0, active=False, name="q6")]
    rows_b = [dict(r) for r in rows]
    rows_b[5]["d"] = 0.05
    spec = {"name": "from a dict", "length_scale": 0.215,
            "nominal": {"point": np.array([0.20, -0.15, -0.05]), "axis": [0.0, 1.0, 0.0]},
            "arms": [{"name": "A", "joints": rows},
                     {"name": "B", "base": {"xyz": [0.0, -0.3, 0.0]}, "joints": rows_b}]}
    from_dict = hd2.Device.from_dict(spec)
    np.testing.assert_allclose(from_dict.analyze(from_dict.home).device_jacobian, a0.device_jacobian,
                               atol=1e-12)
    spec["arms"][0]["joints"][0]["alpha_"] = 1.0
    with pytest.raises(hd2.Error, match="alpha_"):
        hd2.Device.from_dict(spec)
    with pytest.raises(hd2.Error, match="expected a dict"):
        hd2.Device.from_dict([1, 2])  # type: ignore[arg-type]


def test_inverse_takes_any_pose_form(dev):
    """Issue 22 item 4: a (4, 4) pose, (R, p), or a point with a scalar-last unit quaternion;
    each solution's handle frame is the pose asked for."""
    base = dev.inverse([0.21, -0.14, -0.06], [0.1, 1.0, 0.0], spin=0.7, guess=dev.home)
    T = base.handle_pose
    R, p = T[:3, :3], T[:3, 3]
    # The quaternion of R, scalar last, by the textbook trace formula (R is far from a half turn).
    w = np.sqrt(1.0 + np.trace(R)) / 2.0
    quat = np.array([(R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w),
                     (R[1, 0] - R[0, 1]) / (4 * w), w])
    for st in (dev.inverse(T, guess=dev.home), dev.inverse((R, p), guess=dev.home),
               dev.inverse(p, quaternion=quat, guess=dev.home)):
        assert st.closure_residual < 1e-12
        np.testing.assert_allclose(st.handle_pose, T, atol=1e-12)
    with pytest.raises(hd2.Error, match="unit quaternion"):
        dev.inverse(p, quaternion=2 * quat)
    with pytest.raises(hd2.Error, match="a point alone is not a pose"):
        dev.inverse(p)
    with pytest.raises(hd2.Error, match="not both"):
        dev.inverse(p, [0, 1, 0], quaternion=quat)
    with pytest.raises(hd2.Error, match="spin"):
        dev.inverse(T, spin=0.3)
    with pytest.raises(hd2.Error, match=r"\(R, p\) needs"):
        dev.inverse((R[:2], p))


def test_handle_pose_with_a_negative_arm_index_is_an_hd2_error():
    """Issue 25: handle_pose(k=-1) raised OverflowError (a usize argument)."""
    dev = hd2.Device.hd2()
    for k in (-1, 2, 99):
        with pytest.raises(hd2.Error, match="arm index"):
            dev.handle_pose(k, dev.home[0])


def test_inconsistent_readings_take_the_smallest_correction(dev):
    """Issue 25: every coupled motor shares the readings' inconsistency by the smallest
    correction — orthogonal to every compatible motor motion (the admissible motor directions,
    and the motor change of a small handle move by inverse kinematics), the same from any start."""
    a = np.concatenate([np.asarray(h)[:3] for h in dev.home])
    a[2] += 5e-3
    st = dev.assemble(a)
    delta = np.concatenate([np.asarray(q)[:3] for q in st.q]) - a
    assert 1e-4 < np.linalg.norm(delta) < 5e-3
    np.testing.assert_allclose(sorted(m for _, m in st.floated), sorted(delta), atol=1e-15)
    basis = dev.analyze(st.q).admissible_basis
    assert np.abs(basis.T @ delta).max() < 1e-9 * np.linalg.norm(delta)
    h = 1e-6
    p, axis = st.handle_pose[:3, 3], st.handle_pose[:3, 2]
    for d in np.eye(3):
        plus = dev.inverse(p + h * d, axis, guess=st.q).q
        minus = dev.inverse(p - h * d, axis, guess=st.q).q
        u = np.concatenate([np.asarray(x)[:3] - np.asarray(y)[:3] for x, y in zip(plus, minus)])
        assert abs(u @ delta) < 1e-6 * np.linalg.norm(u) * np.linalg.norm(delta)
    moved = [np.asarray(q) + 0.2 for q in dev.home]
    other = dev.assemble(a, guess=moved)
    # (The spin about the handle axis is the free passive: it depends on the start.)
    np.testing.assert_allclose(other.handle_pose[:3, 2:], st.handle_pose[:3, 2:], atol=1e-10)
