"""Spherical, universal and cylindrical joints from Python, against closed forms written here
(Rodrigues' formula in numpy), never against hd2: layout (nq = nv), the group step and the
re-chart, forward kinematics of a DH spherical row, pickling, devices from text and back, and
the symbolic module's refusal."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import hd2


def rodrigues(phi: np.ndarray) -> np.ndarray:
    """exp([phi]x) in closed form."""
    t = float(np.linalg.norm(phi))
    if t == 0.0:
        return np.eye(3)
    k = np.array([[0, -phi[2], phi[1]], [phi[2], 0, -phi[0]], [-phi[1], phi[0], 0]]) / t
    return np.eye(3) + np.sin(t) * k + (1 - np.cos(t)) * k @ k


def rz(t: float) -> np.ndarray:
    return rodrigues(np.array([0.0, 0.0, t]))


def rx(t: float) -> np.ndarray:
    return rodrigues(np.array([t, 0.0, 0.0]))


ROWS = np.array([[0.3, 0.2, 0.1, 0.4], [-0.5, 0.25, 0.05, 0.3]])


def dh_arm() -> hd2.Arm:
    return hd2.Arm.from_dh(ROWS, kinds=["revolute", "spherical"], active=[True, False],
                           name="ball")


def closed_form(q: np.ndarray) -> np.ndarray:
    """Standard DH with the ball exp(phi) before row 1's constants."""
    def row(theta: float, d: float, a: float, alpha: float, ball: np.ndarray) -> np.ndarray:
        t = np.eye(4)
        r = ball @ rz(theta)
        t[:3, :3] = r @ rx(alpha)
        t[:3, 3] = ball @ np.array([0, 0, d]) + r @ np.array([a, 0, 0])
        return t
    return (row(0.4 + q[0], 0.1, 0.2, 0.3, np.eye(3))
            @ row(0.3, 0.05, 0.25, -0.5, rodrigues(q[1:4])))


def test_layout_names_and_forward_kinematics():
    arm = dh_arm()
    assert arm.dof == 4
    assert arm.joint_names == ["joint1", "joint2.x", "joint2.y", "joint2.z"]
    assert arm.active == [True, False, False, False]
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = rng.uniform(-2.0, 2.0, 4)
        np.testing.assert_allclose(arm.forward(q), closed_form(q), atol=1e-14)


def test_integrate_is_the_group_step_and_normalize_the_same_rotation():
    arm = dh_arm()
    rng = np.random.default_rng(7)
    for _ in range(50):
        q = rng.uniform(-1.8, 1.8, 4)
        v = rng.uniform(-3.0, 3.0, 4)
        out = arm.integrate(q, v)
        assert out[0] == pytest.approx(q[0] + v[0], abs=1e-15)
        np.testing.assert_allclose(rodrigues(out[1:]), rodrigues(q[1:]) @ rodrigues(v[1:]),
                                   atol=1e-14)
        assert np.linalg.norm(out[1:]) <= np.pi + 1e-15
        far = q.copy()
        far[1:] *= 2.5  # |phi| up to 7.8: another chart of the same kind of rotation
        n = arm.normalize(far)
        np.testing.assert_allclose(rodrigues(n[1:]), rodrigues(far[1:]), atol=1e-13)
        assert np.linalg.norm(n[1:]) <= np.pi + 1e-15
    with pytest.raises(hd2.Error, match="v"):
        arm.integrate(np.zeros(4), np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(hd2.Error):
        arm.integrate(np.zeros(3), np.zeros(4))


def test_spherical_arm_pickles_with_its_spherical_joint():
    arm = dh_arm()
    back = pickle.loads(pickle.dumps(arm))
    assert back.joint_names == arm.joint_names
    assert back.structure()["joints"][1]["kind"] == "spherical"
    q = np.array([0.3, 0.4, -1.2, 0.9])
    np.testing.assert_allclose(back.forward(q), closed_form(q), atol=1e-13)


LEG = """
[[arms]]
name = "{name}"
base = {{ xyz = [{x}, 0.0, 0.0] }}
chain = [
  {{ name = "u", kind = "universal", active = false }},
  {{ name = "length", kind = "prismatic", axis = [1.0, 0.0, 0.0] }},
  {{ name = "s", kind = "spherical", active = false }},
  {{ name = "c", kind = "cylindrical", active = false }},
]
"""


def test_device_from_text_with_every_kind_round_trips():
    text = 'name = "kinds"\n' + LEG.format(name="a", x=0.0) + LEG.format(name="b", x=0.5)
    dev = hd2.Device.from_toml_text(text)
    arm = dev.arms[0]
    assert arm.joint_names == ["u.1", "u.2", "length", "s.x", "s.y", "s.z", "c.r", "c.p"]
    back = hd2.Device.from_toml_text(dev.to_toml())
    assert back.to_toml() == dev.to_toml()
    # Forward kinematics of leg a in closed form: Rz(u1) Ry(u2) Tx(l) exp(phi) Rz(c) Tz(p).
    q = np.array([0.3, -0.2, 0.8, 0.1, 0.5, -0.3, 0.7, 0.05])
    ry = rodrigues(np.array([0.0, q[1], 0.0]))
    r = rz(q[0]) @ ry @ rodrigues(q[3:6]) @ rz(q[6])
    p = rz(q[0]) @ ry @ np.array([q[2], 0, 0]) + r @ np.array([0, 0, q[7]])
    t = dev.arms[0].forward(q)
    np.testing.assert_allclose(t[:3, :3], r, atol=1e-14)
    np.testing.assert_allclose(t[:3, 3], p, atol=1e-14)


def test_bad_kinds_are_errors_naming_the_joint():
    text = LEG.format(name="a", x=0.0).replace('"s", kind = "spherical", active = false',
                                                '"s", kind = "spherical"')
    with pytest.raises(hd2.Error, match=r"joint 3 \('s'\).*cannot be active"):
        hd2.Device.from_toml_text(text + LEG.format(name="b", x=0.5))
    with pytest.raises(hd2.Error, match="spherical"):
        hd2.Arm.from_dh(ROWS, kinds=["revolute", "spherical"])  # a spherical motor
    with pytest.raises(hd2.Error, match="colour"):
        hd2.Arm.from_chain([{"name": "r", "colour": 1}])
    with pytest.raises(hd2.Error, match=r"chain joint 0 \('u'\).*must not be parallel"):
        hd2.Arm.from_chain([{"name": "u", "kind": "universal", "axes": [[0, 0, 1], [0, 0, -1]]}])
    with pytest.raises(hd2.Error, match=r"joints\[0\].placement"):
        hd2.Arm.from_chain([{"name": "r", "placement": np.eye(3)}])
    # A 4x4 placement is the same as its {xyz, rotation} table.
    t = np.eye(4)
    t[:3, :3], t[:3, 3] = rz(0.4), [0.1, 0.2, 0.3]
    a = hd2.Arm.from_chain([{"name": "r", "placement": t}])
    b = hd2.Arm.from_chain([{"name": "r", "placement": {"xyz": [0.1, 0.2, 0.3],
                                                        "rotation": rz(0.4).tolist()}}])
    np.testing.assert_array_equal(a.forward([0.3]), b.forward([0.3]))


def test_symbolic_spherical_joint_equals_the_closed_form():
    """hd2.symbolic's spherical joint: exp(phi) as I + sinc(t) K + sinc(t/2)^2/2 K^2 (finite at
    phi = 0), its Jacobian the local angular velocity; evaluated, generated as Python and C,
    against Rodrigues in numpy and central differences on the group."""
    import shutil
    import subprocess
    import tempfile
    pytest.importorskip("sympy")
    from hd2 import symbolic
    arm = dh_arm()
    m = symbolic.model(arm)
    t_sym, j_sym = m.forward(), m.jacobian()
    product = m.transforms()[0] * m.transforms()[1]
    qs = [np.zeros(4), np.array([0.3, 0.4, -1.2, 0.9]), np.array([0.1, 0.0, np.pi / 2, 0.0]),
          np.array([-0.7, 2.0, 1.5, -1.0])]
    for q in qs:
        np.testing.assert_allclose(m.evaluate(t_sym, q), closed_form(q), atol=1e-14)
        np.testing.assert_allclose(m.evaluate(product, q), closed_form(q), atol=1e-14)
        j = m.evaluate(j_sym, q)
        h = 1e-6
        for c in range(1, 4):  # the ball's columns: turn about its own moved axis c - 1
            def moved(e: float) -> np.ndarray:
                d = np.zeros(3)
                d[c - 1] = e
                r = rodrigues(q[1:]) @ rodrigues(d)
                w = np.arccos(np.clip((np.trace(r) - 1) / 2, -1, 1))
                if w < 1e-12:
                    phi = np.zeros(3)
                else:
                    phi = w / (2 * np.sin(w)) * np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0],
                                                          r[1, 0] - r[0, 1]])
                return closed_form(np.concatenate([q[:1], phi]))
            tp, tm, t0 = moved(h), moved(-h), moved(0.0)
            dr = (tp[:3, :3] - tm[:3, :3]) / (2 * h) @ t0[:3, :3].T
            w = np.array([dr[2, 1], dr[0, 2], dr[1, 0]])
            v = (tp[:3, 3] - tm[:3, 3]) / (2 * h)
            np.testing.assert_allclose(j[:, c], np.concatenate([w, v]), atol=1e-8)
    g = m.code(t_sym, lang="python", name="kernel")
    f = g.function()
    for q in qs:
        np.testing.assert_allclose(np.array(f(q, [])).reshape(4, 4), closed_form(q), atol=1e-14)
    if shutil.which("cc") is not None:
        c = m.code(t_sym, lang="c", name="kernel")
        with tempfile.TemporaryDirectory() as tmp:
            src = f"{tmp}/kernel.c"
            c.write(src)
            subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-c", "-o",
                            f"{tmp}/kernel.o", src], check=True)
    with pytest.raises(hd2.Error, match="spherical"):
        m.twists()


def test_symbolic_gough_stewart_closure_and_jacobian_equal_the_core():
    pytest.importorskip("sympy")
    from hd2 import symbolic
    import os
    path = os.path.join(os.path.dirname(__file__), "..", "..", "examples", "gough_stewart.toml")
    dev = hd2.Device.from_toml(path)
    m = symbolic.model(dev)
    home = dev.home
    np.testing.assert_allclose(m.evaluate(m.closure(), home), 0.0, atol=1e-12)
    st = dev.inverse(np.array(dev.handle_pose(0, home[0])) @ np.array(
        [[1, 0, 0, 0.01], [0, 1, 0, -0.02], [0, 0, 1, 0.015], [0, 0, 0, 1]]))
    a = dev.analyze(st.q)
    for k in range(6):
        np.testing.assert_allclose(m.evaluate(m.forward(k), st.q), dev.handle_pose(k, st.q[k]),
                                   atol=1e-12)
    np.testing.assert_allclose(m.evaluate(m.jacobian(0), st.q), a.arms[0].jacobian, atol=1e-12)


def _pose(spec: dict | None) -> np.ndarray:
    """A device file's pose table as a 4x4: xyz with a rotation matrix or URDF's rpy
    (Rz(yaw) Ry(pitch) Rx(roll))."""
    t = np.eye(4)
    if spec:
        t[:3, 3] = spec.get("xyz", [0.0, 0.0, 0.0])
        if "rotation" in spec:
            t[:3, :3] = np.array(spec["rotation"])
        if "rpy" in spec:
            r, p, y = spec["rpy"]
            t[:3, :3] = rz(y) @ rodrigues(np.array([0.0, p, 0.0])) @ rx(r)
    return t


@pytest.mark.parametrize("name", ["gough_stewart", "delta"])
def test_gallery_chain_devices_build_from_python_arms(name):
    """Each chain device of the gallery built from hd2.Arm.from_chain + Device.from_arms, with
    the file's numbers as data: the same handle at home as the file's device, and for the
    platform the closed-form leg lengths |R P_i + t - B_i| at home."""
    import os
    import tomllib
    path = os.path.join(os.path.dirname(__file__), "..", "..", "examples", f"{name}.toml")
    with open(path, "rb") as f:
        spec = tomllib.load(f)
    arms = [hd2.Arm.from_chain(a["chain"], tip=_pose(a.get("tip")), name=a["name"])
            for a in spec["arms"]]
    dev = hd2.Device.from_arms(arms, bases=[_pose(a.get("base")) for a in spec["arms"]],
                               handles=[_pose(a.get("handle")) for a in spec["arms"]],
                               home=spec["home"], name=spec["name"],
                               length_scale=spec.get("length_scale"))
    ref = hd2.Device.from_toml(path)
    home = [np.asarray(h, dtype=float) for h in spec["home"]]
    for k in range(len(arms)):
        np.testing.assert_allclose(dev.handle_pose(k, home[k]), ref.handle_pose(k, home[k]),
                                   atol=1e-14)
    assert dev.arms[0].joint_names == ref.arms[0].joint_names
    if name == "gough_stewart":
        # Dietmaier (ARK 1998): platform points P_i (platform frame); the base points are the
        # legs' bases. Leg length = |R P_i + t - B_i| with (R, t) the platform (handle) pose.
        p = np.array([[0.0, 0.0, 0.0], [0.542805, 0.0, 0.0], [0.956919, -0.528915, 0.0],
                      [0.665885, -0.353482, 1.402538], [0.478359, 1.158742, 0.107672],
                      [-0.137087, -0.235121, 0.353913]])
        t = dev.handle_pose(0, home[0])
        for k, a in enumerate(spec["arms"]):
            leg = t[:3, :3] @ p[k] + t[:3, 3] - np.array(a["base"]["xyz"])
            assert home[k][2] == pytest.approx(np.linalg.norm(leg), abs=1e-12)


def test_from_dh_cylindrical_row_is_two_exact_rows():
    rows = np.array([[0.4, 0.2, 0.1, 0.3], [0.0, 0.15, 0.0, 0.0]])
    arm = hd2.Arm.from_dh(rows, kinds=["cylindrical", "revolute"])
    assert arm.joint_names == ["joint1.r", "joint1.p", "joint3"]
    q = np.array([0.7, 0.05, -0.4])
    def row(alpha, a, d, theta):
        t = np.eye(4)
        t[:3, :3] = rz(theta) @ rx(alpha)
        t[:3, 3] = rz(theta) @ np.array([a, 0.0, d])
        return t
    want = row(0.4, 0.2, 0.1 + q[1], 0.3 + q[0]) @ row(0.0, 0.15, 0.0, q[2])
    np.testing.assert_allclose(arm.forward(q), want, atol=1e-14)
    with pytest.raises(hd2.Error, match="universal joint is two DH rows"):
        hd2.Arm.from_dh(rows, kinds=["universal", "revolute"])
