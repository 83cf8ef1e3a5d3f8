"""The binding surface of hd2.Arm: constructors, shapes, frames, batches, URDF, errors."""

import math
import threading

import numpy as np
import pytest

import hd2

HALF_PI = math.pi / 2
# The paper's Table 1, standard-DH reading, with PHANToM 1.5-like lengths.
TABLE1 = np.array([
    [HALF_PI, 0.0, 0.1, 0.0],
    [0.0, 0.2096, 0.0, 0.0],
    [HALF_PI, 0.0, 0.0, 0.0],
    [-HALF_PI, 0.0, 0.1695, HALF_PI],
    [HALF_PI, 0.0, 0.0, -HALF_PI],
    [0.0, 0.0, -0.05, 0.0],
])


@pytest.fixture
def arm():
    return hd2.Arm.from_dh(TABLE1, active=[True] * 3 + [False] * 3, name="phantom")


def test_properties(arm):
    assert arm.dof == 6
    assert arm.name == "phantom"
    assert arm.joint_names == [f"joint{i}" for i in range(1, 7)]
    assert arm.active == [True, True, True, False, False, False]
    assert "dof=6" in repr(arm)


def test_planar_2r_by_hand():
    two = hd2.Arm.from_dh([[0, 1, 0, 0], [0, 1, 0, 0]])
    T = two.forward([0.0, HALF_PI])
    np.testing.assert_allclose(T[:3, 3], [1.0, 1.0, 0.0], atol=1e-15)
    J = two.jacobian([0.0, 0.0])
    assert J.shape == (6, 2)
    np.testing.assert_allclose(J[4], [2.0, 1.0], atol=1e-15)  # ṗ_y
    np.testing.assert_allclose(J[2], [1.0, 1.0], atol=1e-15)  # ω_z


def test_u_joint_closed_form(arm):
    q = np.array([0.3, 0.4, -0.2, 1.0, -0.5, 2.0])
    frames = arm.frames(q)
    assert frames.shape == (7, 4, 4)
    l1, l2, l3 = 0.1, 0.2096, 0.1695
    r = l2 * math.cos(q[1]) + l3 * math.sin(q[1] + q[2])
    expected = [r * math.cos(q[0]), r * math.sin(q[0]), l1 + l2 * math.sin(q[1]) - l3 * math.cos(q[1] + q[2])]
    np.testing.assert_allclose(frames[5, :3, 3], expected, atol=1e-15)
    # The tip is joint 6's frame moved by row 6's constant part, Tz(d6) with d6 = -0.05.
    tz = np.eye(4)
    tz[2, 3] = -0.05
    np.testing.assert_allclose(frames[-1] @ tz, arm.forward(q), atol=1e-15)


def test_jacobian_frames_against_finite_differences(arm):
    q = np.array([0.1, 0.5, -0.3, 0.7, -0.2, 0.4])
    h = 1e-6
    T = arm.forward(q)
    Ja = arm.jacobian(q)  # aligned at the tip
    fd = np.column_stack([(arm.forward(q + h * e)[:3, 3] - arm.forward(q - h * e)[:3, 3]) / (2 * h) for e in np.eye(6)])
    np.testing.assert_allclose(Ja[3:], fd, atol=1e-8)
    Js, Jb = arm.jacobian(q, "spatial"), arm.jacobian(q, "body")
    np.testing.assert_allclose(Js, hd2.lie.adjoint(T) @ Jb, atol=1e-13)
    p = np.array([0.05, -0.02, 0.3])
    Jp = arm.jacobian(q, "aligned", point=p)
    np.testing.assert_allclose(Jp[3:], Js[3:] + np.cross(Js[:3].T, p).T, atol=1e-13)


def test_batches_match_single_calls(arm):
    rng = np.random.default_rng(0)
    Q = rng.uniform(-1, 1, size=(50, 6))
    F = arm.forward_batch(Q)
    J = arm.jacobian_batch(Q, frame="body")
    assert F.shape == (50, 4, 4) and J.shape == (50, 6, 6)
    for k in (0, 17, 49):
        np.testing.assert_array_equal(F[k], arm.forward(Q[k]))
        np.testing.assert_array_equal(J[k], arm.jacobian(Q[k], "body"))


def test_batch_runs_in_threads(arm):
    Q = np.zeros((2000, 6))
    out = [None] * 4

    def work(i):
        out[i] = arm.forward_batch(Q)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for o in out:
        np.testing.assert_array_equal(o, out[0])


def test_modified_dh_and_prismatic():
    m = hd2.Arm.from_dh([[0, 0, 0, 0], [HALF_PI, 0.5, 0.1, 0]], convention="modified", kinds=["revolute", "prismatic"])
    T = m.forward([0.0, 0.2])
    # Joint 2 frame: Rx(π/2) Tx(0.5) then slide along its z (= base −y) by 0.1 + 0.2.
    np.testing.assert_allclose(T[:3, 3], [0.5, -0.3, 0.0], atol=1e-15)


def test_urdf_round_trip(arm, tmp_path):
    text = arm.to_urdf()
    assert text.startswith("<?xml") and "<robot" in text
    back = hd2.Arm.from_urdf(text, "base", "tip")
    q = np.array([0.2, -0.1, 0.3, 0.5, 0.4, -0.6])
    np.testing.assert_allclose(back.forward(q), arm.forward(q), atol=1e-12)
    np.testing.assert_allclose(back.jacobian(q), arm.jacobian(q), atol=1e-12)
    path = tmp_path / "arm.urdf"
    path.write_text(text)
    from_file = hd2.Arm.from_urdf(str(path), "base", "tip", active=["joint1"])
    assert from_file.active == [True] + [False] * 5


@pytest.mark.parametrize(
    "call, needle",
    [
        (lambda a: a.forward([0.0] * 5), "q: expected shape (6,), got (5,)"),
        (lambda a: a.forward([0, 0, float("nan"), 0, 0, 0]), "non-finite"),
        (lambda a: a.jacobian([0.0] * 6, frame="world"), "frame: expected 'spatial', 'aligned' or 'body'"),
        (lambda a: a.jacobian([0.0] * 6, frame="body", point=[0, 0, 0]), "only frame='aligned' takes a point"),
        (lambda a: a.forward_batch(np.zeros((3, 5))), "Q: expected shape (m, 6), got (3, 5)"),
        (lambda a: a.jacobian_batch(np.full((2, 6), np.inf)), "non-finite"),
        (lambda a: hd2.Arm.from_dh(np.zeros((3, 3))), "rows: expected shape (3, 4), got (3, 3)"),
        (lambda a: hd2.Arm.from_dh([[float("nan"), 0, 0, 0]]), "rows: contains a non-finite value (NaN) at index (0, 0)"),
        (lambda a: hd2.Arm.from_dh(TABLE1, kinds=["revolute"] * 5), "kinds: expected 6 entries"),
        (lambda a: hd2.Arm.from_dh(TABLE1, kinds=["revolute"] * 5 + ["spherical"]), "kinds[5]"),
        (lambda a: hd2.Arm.from_dh(TABLE1, active=[True]), "active: expected 6 entries"),
        (lambda a: hd2.Arm.from_dh(TABLE1, convention="craig"), "convention"),
        (lambda a: hd2.Arm.from_dh(TABLE1, tip=np.eye(4) * 2), "tip"),
        (lambda a: hd2.Arm.from_urdf("<robot name='x'><link name='a'/></robot>", "a", "b"), "link 'b' (the tip)"),
        (lambda a: hd2.Arm.from_urdf("/nonexistent/arm.urdf", "a", "b"), "cannot read URDF file"),
        (lambda a: hd2.Arm.from_urdf("<robot", "a", "b"), "URDF parse error"),
    ],
)
def test_bad_input_raises_value_error(arm, call, needle):
    # A missing file is FileNotFoundError (an OSError); every other bad input is an hd2.Error,
    # which is a ValueError.
    expected = FileNotFoundError if needle.startswith("cannot read") else hd2.Error
    with pytest.raises(expected) as info:
        call(arm)
    assert needle in str(info.value)
