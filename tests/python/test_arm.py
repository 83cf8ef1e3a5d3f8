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


def test_batches_honour_any_memory_layout(arm):
    """Issue 25: a Fortran-ordered or transposed batch was read in memory order (error 1.83)."""
    rng = np.random.default_rng(1)
    Q = rng.uniform(-1, 1, size=(7, 6))
    want_f = np.stack([arm.forward(q) for q in Q])
    want_j = np.stack([arm.jacobian(q) for q in Q])
    for layout in (np.asfortranarray(Q), Q.T.copy().T, Q[::-1][::-1], np.repeat(Q, 2, axis=0)[::2]):
        assert np.array_equal(layout, Q)
        np.testing.assert_array_equal(arm.forward_batch(layout), want_f)
        np.testing.assert_array_equal(arm.jacobian_batch(layout), want_j)
        F, J = arm.kinematics_batch(layout)
        np.testing.assert_array_equal(F, want_f)
        np.testing.assert_array_equal(J, want_j)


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
    back = hd2.Arm.from_urdf_text(text, "base", "tip")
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
        (lambda a: hd2.Arm.from_dh(TABLE1, kinds=["revolute"] * 5 + ["ball"]), "kinds[5]"),
        (lambda a: hd2.Arm.from_dh(TABLE1, active=[True]), "active: expected 6 entries"),
        (lambda a: hd2.Arm.from_dh(TABLE1, convention="craig"), "convention"),
        (lambda a: hd2.Arm.from_dh(TABLE1, tip=np.eye(4) * 2), "tip"),
        (lambda a: hd2.Arm.from_urdf_text("<robot name='x'><link name='a'/></robot>", "a", "b"), "link 'b' (the tip)"),
        (lambda a: hd2.Arm.from_urdf("/nonexistent/arm.urdf", "a", "b"), "cannot read URDF file"),
        (lambda a: hd2.Arm.from_urdf_text("<robot", "a", "b"), "URDF parse error"),
        (lambda a: hd2.Arm.from_urdf("<robot name='x'/>", "a", "b"), "this is URDF text, not a path"),
    ],
)
def test_bad_input_raises_value_error(arm, call, needle):
    # A missing file is FileNotFoundError (an OSError); every other bad input is an hd2.Error,
    # which is a ValueError.
    expected = FileNotFoundError if needle.startswith("cannot read") else hd2.Error
    with pytest.raises(expected) as info:
        call(arm)
    assert needle in str(info.value)


# --- the fused per-call path (issue 12) -------------------------------------------------------

@pytest.mark.parametrize("frame,point", [("aligned", None), ("spatial", None), ("body", None),
                                         ("aligned", [0.1, -0.2, 0.3])])
def test_kinematics_is_forward_and_jacobian(arm, frame, point):
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(-3, 3, 6)
        T, J = arm.kinematics(q, frame=frame, point=point)
        assert T.shape == (4, 4) and J.shape == (6, 6)
        np.testing.assert_array_equal(T, arm.forward(q))
        np.testing.assert_array_equal(J, arm.jacobian(q, frame=frame, point=point))


def test_kinematics_jacobian_matches_finite_differences(arm):
    # An independent check of the fused path: the aligned Jacobian's v rows are dp/dq.
    q = np.array([0.3, -0.4, 0.7, 0.2, -1.1, 0.5])
    _, J = arm.kinematics(q)
    h = 1e-6
    for i in range(6):
        dq = np.zeros(6)
        dq[i] = h
        dp = (arm.kinematics(q + dq)[0][:3, 3] - arm.kinematics(q - dq)[0][:3, 3]) / (2 * h)
        np.testing.assert_allclose(J[3:, i], dp, atol=1e-8)


def test_out_arrays_are_written_and_returned(arm):
    q = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    T_out, J_out = np.full((4, 4), np.nan), np.full((6, 6), np.nan)
    T, J = arm.kinematics(q, out=(T_out, J_out))
    assert T is T_out and J is J_out
    np.testing.assert_array_equal(T_out, arm.forward(q))
    np.testing.assert_array_equal(J_out, arm.jacobian(q))
    F = np.zeros((4, 4))
    assert arm.forward(q, out=F) is F
    np.testing.assert_array_equal(F, T_out)
    G = np.zeros((6, 6))
    assert arm.jacobian(q, frame="body", out=G) is G
    np.testing.assert_array_equal(G, arm.jacobian(q, frame="body"))


@pytest.mark.parametrize("bad,match", [
    ((np.zeros((4, 4)), np.zeros((6, 5))), r"out\[1\]: expected shape \(6, 6\), got \(6, 5\)"),
    ((np.zeros((3, 4)), np.zeros((6, 6))), r"out\[0\]: expected shape \(4, 4\)"),
    ((np.zeros((4, 4), dtype=np.float32), np.zeros((6, 6))), r"out\[0\]: expected a float64"),
    ((np.zeros((4, 8))[:, ::2], np.zeros((6, 6))), r"out\[0\]: must be a C-contiguous"),
])
def test_bad_out_arrays_are_named(arm, bad, match):
    with pytest.raises(hd2.Error, match=match):
        arm.kinematics(np.zeros(6), out=bad)


def test_read_only_out_is_refused(arm):
    T = np.zeros((4, 4))
    T.flags.writeable = False
    with pytest.raises(hd2.Error, match="out: cannot be written"):
        arm.forward(np.zeros(6), out=T)


def test_kinematics_reads_any_array_like(arm):
    q = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    T, J = arm.kinematics(q)
    for like in (list(q), tuple(q), q.astype(">f8"),
                 np.repeat(q, 2)[::2], q.astype(np.int64) * 0 + q):
        T2, J2 = arm.kinematics(like)
        np.testing.assert_array_equal(T2, T)
        np.testing.assert_array_equal(J2, J)
    with pytest.raises(hd2.Error, match=r"q: contains a non-finite value \(NaN\) at index \(2\)"):
        arm.kinematics([0, 0, np.nan, 0, 0, 0])
    with pytest.raises(hd2.Error, match=r"q: expected shape \(6,\), got \(5,\)"):
        arm.kinematics(np.zeros(5))


def test_kinematics_batch_equals_rows(arm):
    rng = np.random.default_rng(5)
    Q = rng.uniform(-3, 3, (50, 6))
    T, J = arm.kinematics_batch(Q, frame="body")
    assert T.shape == (50, 4, 4) and J.shape == (50, 6, 6)
    for i in range(50):
        Ti, Ji = arm.kinematics(Q[i], frame="body")
        np.testing.assert_array_equal(T[i], Ti)
        np.testing.assert_array_equal(J[i], Ji)
    np.testing.assert_array_equal(arm.jacobian_batch(Q, frame="body"), J)
    np.testing.assert_array_equal(arm.forward_batch(Q), T)
    # A strided (non-contiguous) batch reads the same values.
    wide = np.repeat(Q, 2, axis=0)[::2]
    np.testing.assert_array_equal(arm.kinematics_batch(wide, frame="body")[1], J)
    bad = Q.copy()
    bad[7, 3] = np.inf
    with pytest.raises(hd2.Error, match=r"Q: contains a non-finite value \(inf\) at index \(7, 3\)"):
        arm.kinematics_batch(bad)


def test_kinematics_from_threads_share_no_state(arm):
    # The arm's reused working memory is locked per call; concurrent callers get their own.
    rng = np.random.default_rng(9)
    Q = rng.uniform(-3, 3, (200, 6))
    expected = [arm.kinematics(q) for q in Q]
    errors = []

    def run():
        for q, (T, J) in zip(Q, expected):
            T2, J2 = arm.kinematics(q)
            if not (np.array_equal(T, T2) and np.array_equal(J, J2)):
                errors.append("mismatch")

    threads = [threading.Thread(target=run) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
