"""hd2.symbolic: the closed forms equal the numeric core (1e-12) on the HD² preset, a
modified-DH arm and URDF arms; the $6 identity is exactly zero (and a device without shared
joint-6 axes is not dependent); det J_a's factors vanish exactly where σ_min(J_a) does; the
generated Rust, C and Python compile, run and agree with the core."""

import glob
import os
import shutil
import subprocess
import sys
import sysconfig

import numpy as np
import pytest

import hd2

sp = pytest.importorskip("sympy")
from hd2 import symbolic  # noqa: E402
from hd2.symbolic._singular import random_closed  # noqa: E402

TOL = 1e-12
HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))


@pytest.fixture(scope="module")
def m():
    return symbolic.hd2()


@pytest.fixture(scope="module")
def m0():
    return symbolic.hd2(L6=0)


@pytest.fixture(scope="module")
def dev():
    return hd2.Device.hd2()


def closed(model, n, seed=0):
    rng = np.random.default_rng(seed)
    return [random_closed(model, rng) for _ in range(n)]


# -- the HD² preset ---------------------------------------------------------------------------

def test_parameters_and_joints(m):
    assert list(m.parameters) == ["L1", "L2", "L3", "L6", "L7"]
    assert m.values == pytest.approx({"L1": 0.0, "L2": 0.215, "L3": 0.170, "L6": 0.0, "L7": 0.05})
    assert [str(s) for s in m.joints("A")] == [f"A.q{i}" for i in range(1, 7)]
    assert [str(s) for s in m.active_joints()] == ["A.q1", "A.q2", "A.q3", "B.q1", "B.q2", "B.q3"]


def test_forward_jacobian_closure_equal_the_core(m, dev):
    for q in closed(m, 4):
        a = dev.analyze(q)
        for k, arm in enumerate(("A", "B")):
            np.testing.assert_allclose(m.evaluate(m.forward(arm), q), dev.handle_pose(k, q[k]), atol=TOL)
            np.testing.assert_allclose(m.evaluate(m.jacobian(arm), q), a.arms[k].jacobian, atol=TOL)
        assert np.max(np.abs(m.evaluate(m.closure(), q))) < TOL


def test_random_parameters_equal_a_rebuilt_core(m):
    # Other link lengths (L6 ≠ 0 too): the symbolic model at p equals the preset rebuilt with p,
    # at random joint values (closed or not: forward kinematics and Jacobians are per arm).
    rng = np.random.default_rng(3)
    for _ in range(3):
        p = {"L1": rng.uniform(-0.02, 0.02), "L2": rng.uniform(0.18, 0.25), "L3": rng.uniform(0.14, 0.2),
             "L6": rng.uniform(0.0, 0.02), "L7": rng.uniform(0.03, 0.07)}
        num = hd2.Device.hd2(**{k.lower(): v for k, v in p.items()})
        q = [rng.uniform(-2, 2, 6), rng.uniform(-2, 2, 6)]
        pv = [p[n] for n in m.parameters]
        for k, arm in enumerate(("A", "B")):
            np.testing.assert_allclose(m.evaluate(m.forward(arm), q, pv), num.handle_pose(k, q[k]), atol=TOL)
            js = m.evaluate(m.jacobian(arm, frame="spatial"), q, pv)
            # The spatial Jacobian moved to the handle point of arm A is the core's {W} one.
            pw = num.handle_pose(0, q[0])[:3, 3]
            jw = np.vstack([js[:3], js[3:] + np.cross(js[:3].T, pw).T])
            np.testing.assert_allclose(jw, num.analyze(q, allow_open=True).arms[k].jacobian, atol=TOL)


def test_joint_transforms_multiply_to_forward(m, dev):
    q = closed(m, 1, seed=5)[0]
    t = np.eye(4)
    for a in m.transforms("A"):
        t = t @ m.evaluate(a, q)
    np.testing.assert_allclose(t, dev.handle_pose(0, q[0]), atol=TOL)
    # Each twist in {W} is a column of the Jacobian (no mimic joints here).
    j = m.evaluate(m.jacobian("B"), q)
    for i, tw in enumerate(m.twists("B")):
        np.testing.assert_allclose(np.ravel(m.evaluate(tw, q)), j[:, i], atol=TOL)


def test_body_jacobian_matches_finite_differences(m):
    # frame="body" from the symbolic expressions against central differences of the forward
    # kinematics (the body twist is (T⁻¹ dT)^∨).
    f = m.lambdify(m.forward("A"))
    jb = m.lambdify(m.jacobian("A", frame="body"))
    q = np.concatenate(closed(m, 1, seed=7)[0:1][0])
    h = 1e-6
    t = f(q)
    for i in range(6):
        e = np.zeros(12)
        e[i] = h
        d = np.linalg.inv(t) @ (f(q + e) - f(q - e)) / (2 * h)
        tw = np.array([d[2, 1], d[0, 2], d[1, 0], d[0, 3], d[1, 3], d[2, 3]])
        np.testing.assert_allclose(jb(q)[:, i], tw, atol=1e-8)


def test_wrist_centres_and_handle_length(m, m0, dev):
    # The U-joint centre is the origin of frame 4 (a function of q1..q3 only), and with L6 = 0
    # the centres lie 2·L7 apart on every closed configuration.
    u = m.wrist_centres()
    assert set(u["A"].free_symbols) <= {*m.joints("A")[:3], *m.parameters.values()}
    for q in closed(m, 3, seed=11):
        # From the core's handle frames: the handle point sits d6 = ∓L7 along the handle axis
        # from each arm's U-joint centre (L6 = 0).
        for k, (arm, d6) in enumerate((("A", -0.05), ("B", 0.05))):
            h = dev.handle_pose(k, q[k])
            np.testing.assert_allclose(np.ravel(m.evaluate(u[arm], q)), h[:3, 3] - d6 * h[:3, 2], atol=TOL)
        assert abs(float(m0.evaluate(m0.handle_length_condition(), q))) < TOL
        ua, ub = (np.ravel(m.evaluate(u[k], q)) for k in ("A", "B"))
        assert np.linalg.norm(ua - ub) == pytest.approx(2 * 0.05, abs=1e-13)
    # The gradient identity: c = ∂(|u_A − u_B|²)/∂θ_a / (2 ℓ), ℓ = 2 L7.
    cond, c = m0.handle_length_condition(), m0.compatibility()
    l7 = m0.parameters["L7"]
    for k, s in enumerate(m0.active_joints()):
        assert sp.expand(cond.diff(s) / (4 * l7) - c[k]) == 0


def test_compatibility_equals_the_core_up_to_sign(m0, dev):
    for q in closed(m0, 4, seed=2):
        c_core = np.ravel(dev.analyze(q).compatibility)
        c_sym = np.ravel(m0.evaluate(m0.compatibility(), q))
        s = np.sign(c_core @ c_sym)
        np.testing.assert_allclose(s * c_sym, c_core, atol=TOL)
        # exact_norm divides by |u_A − u_B| itself: the same on a closed loop.
        np.testing.assert_allclose(np.ravel(m0.evaluate(m0.compatibility(exact_norm=True), q)), c_sym, atol=TOL)


def test_compatibility_at_random_parameters(m0):
    # c with L1, L2, L3, L7 symbolic, at other link lengths: the preset rebuilt with them,
    # assembled at a random closed configuration, gives the same row (up to sign).
    rng = np.random.default_rng(21)
    c = m0.lambdify(m0.compatibility())
    for _ in range(3):
        p = {"L1": rng.uniform(-0.02, 0.02), "L2": rng.uniform(0.19, 0.24), "L3": rng.uniform(0.15, 0.19),
             "L7": rng.uniform(0.035, 0.065)}
        num = hd2.Device.hd2(**{k.lower(): v for k, v in p.items()})
        q = num.inverse(num.handle_pose(0, num.home[0])[:3, 3] + rng.uniform(-0.02, 0.02, 3), [0.1, 1.0, 0.05]).q
        c_core = np.ravel(num.analyze(q).compatibility)
        c_sym = np.ravel(c(q, [p[n] for n in m0.parameters]))
        np.testing.assert_allclose(np.sign(c_core @ c_sym) * c_sym, c_core, atol=TOL)


def test_cse(m):
    repl, reduced = m.cse([m.forward("A")[0, 3], m.forward("A")[1, 3]])
    assert repl and len(reduced) == 2
    back = [e.subs(list(reversed(repl))) for e in reduced]
    assert sp.expand(back[0] - m.forward("A")[0, 3]) == 0


def test_compatibility_has_no_closed_form_with_l6(m):
    # L6 symbolic: the U-joint axes miss the handle axis, the centre is not fixed to the handle.
    assert m.handle_length_condition() is None
    assert m.compatibility() is None


def test_dependency_is_identically_zero(m):
    sign, residual = m.dependency()
    assert sign == 1
    assert residual == sp.zeros(6, 1)
    dep = m.dependency()
    assert (dep.first, dep.second, dep.dependent) == ("A.q6", "B.q6", True)


def _device_file(tmp_path, b_row5=None, b_handle=None):
    """examples/hd2.toml (without its nominal pose) with B's last row or handle replaced."""
    text = open(os.path.join(ROOT, "examples", "hd2.toml"), encoding="utf-8").read()
    text = "\n".join(line for line in text.splitlines() if not line.startswith("nominal"))
    if b_row5 is not None:
        old = '{ alpha = 0.0,                 a = 0.0,   d = 0.05,  theta = 0.0,                 active = false, name = "q6" }'
        assert old in text
        text = text.replace(old, b_row5)
    if b_handle is not None:
        old = 'base = { xyz = [0.0, -0.30, 0.0], rpy = [0.0, 0.0, 0.0] }'
        assert old in text
        text = text.replace(old, old + "\nhandle = " + b_handle)
    path = tmp_path / "dev.toml"
    path.write_text(text, encoding="utf-8")
    return hd2.Device.from_toml(str(path))


def test_flipped_handle_gives_opposite_twists(tmp_path):
    # B holds the handle with its z axis reversed (tip_from_handle a half-turn about x): the
    # joint-6 twists are opposite, the core and the symbolic test both say −1.
    dev = _device_file(tmp_path, b_handle="{ xyz = [0.0, 0.0, 0.0], rpy = [3.141592653589793, 0.0, 0.0] }")
    assert [d["sign"] for d in dev.info()["dependent_twists"]] == [-1.0]
    dep = symbolic.model(dev).dependency()
    assert dep.sign == -1 and dep.residual == sp.zeros(6, 1)


def test_unshared_joint6_axes_are_not_dependent(tmp_path):
    dev = _device_file(tmp_path, '{ alpha = 0.3, a = 0.0, d = 0.05, theta = 0.0, active = false, name = "q6" }')
    assert dev.info()["dependent_twists"] == []
    dep = symbolic.model(dev).dependency()
    assert dep.sign == 0 and not dep.dependent
    assert dep.residual != sp.zeros(6, 1)
    # Symbolic α6 of B: dependent only where sin α6 = 0, so not identically.
    dep = symbolic.model(hd2.Device.hd2(), ["B.row5.alpha"]).dependency()
    assert dep.sign == 0


# -- singularities ----------------------------------------------------------------------------

def _sigma_min_ja(dev, q):
    return float(np.min(dev.analyze(q).singular_values.active))


def test_det_ja_factors(m, dev):
    f = m.singularity_factors()["det_Ja"]
    varying = [e for e, _ in f if e.free_symbols & set(m.all_joints())]
    q1a, q1b = m.joints("A")[0], m.joints("B")[0]
    assert any(sp.simplify(e - sp.sin(q1a - q1b)) == 0 or sp.simplify(e + sp.sin(q1a - q1b)) == 0 for e in varying)
    # The factored determinant equals det of the core's J_a at random closed configurations.
    det = m.singularities()["det_Ja"]
    for q in closed(m, 3, seed=4):
        ja = dev.analyze(q).active_jacobian
        assert float(m.evaluate(det, q)) == pytest.approx(np.linalg.det(ja), rel=1e-10, abs=1e-15)
        assert _sigma_min_ja(dev, q) > 1e-4


def _on_zero_set(m, factor, n=2, seed=0):
    out, s = [], seed
    while len(out) < n and s < seed + 6:
        try:
            out.append(symbolic.zero_set(m, factor, seed=s))
        except hd2.NotConvergedError:
            pass
        s += 1
    assert len(out) == n, f"no configuration on {factor} = 0"
    return out


def test_det_ja_vanishes_where_sigma_min_does(m, dev):
    joints = set(m.all_joints())
    factors = [e for e, _ in m.singularity_factors()["det_Ja"] if e.free_symbols & joints]
    det = m.singularities()["det_Ja"]
    for k, f in enumerate(factors):
        for q in _on_zero_set(m, f, seed=10 * k):
            assert abs(float(m.evaluate(f, q))) < 1e-13
            assert abs(float(m.evaluate(det, q))) < 1e-13
            assert _sigma_min_ja(dev, q) < 1e-12
            # The other factors do not vanish there: each zero set is its own.
            for g in factors:
                if g is not f:
                    assert abs(float(m.evaluate(g, q))) > 1e-6


def test_serial_and_wrist_lock_conditions(m, dev):
    f = m.singularity_factors()
    qa3, qa5 = m.joints("A")[2], m.joints("A")[4]
    assert any(sp.simplify(e - sp.cos(qa3)) == 0 for e, _ in f["A.serial"])
    assert f["A.stretched"] == [(sp.cos(qa3), 1)]
    assert [e for e, _ in f["A.wrist_lock"]] == [sp.cos(qa5)]
    # On the stretched elbow the arm's own Jacobian loses rank and the classifier says serial.
    for q in _on_zero_set(m, sp.cos(qa3), n=1):
        a = dev.analyze(q)
        assert np.min(a.singular_values.arms[0]) < 1e-10 and a.classification == "serial"
    # On the U-joint lock (forearm along the handle) J_p loses rank with an idle null motion,
    # but the handle loses a controlled direction: four admissible rates for five controlled
    # directions. The class is serial, σ_min 0, and an independent count — the handle twists of
    # the null space of [J_A, −J_B], less the idle spin — agrees with the mobility by rank.
    for q in _on_zero_set(m, sp.cos(qa5), n=2):
        a = dev.analyze(q)
        assert np.min(a.singular_values.passive) < 1e-10
        assert a.classification == "serial" and a.condition == np.inf
        assert a.singular_values.device.shape == (5,) and a.singular_values.device[-1] == 0.0
        assert a.mobility.controlled == 4 == _independent_controlled(dev, q, a)
        with pytest.raises(hd2.SingularError, match="controlled direction is lost"):
            dev.torques(q, [0, 0, 0, 0, 0, 1.0])
        with pytest.raises(hd2.SingularError):
            dev.wrench(q, np.ones(6))
    for q in closed(m, 3, seed=30):
        a = dev.analyze(q)
        assert a.classification == "regular" and a.mobility.controlled == 5 == _independent_controlled(dev, q, a)


def _independent_controlled(dev, q, a):
    """Controlled handle directions by an independent count: the rank of arm A's handle twists
    over the null space of the loop Jacobian [J_A, −J_B], less the idle spin about the handle
    axis (which lies in that range)."""
    loop = np.hstack([a.arms[0].jacobian, -a.arms[1].jacobian])
    _, s, vt = np.linalg.svd(loop)
    null = vt[np.sum(s > 1e-9 * s[0]):].T
    twists = a.arms[0].jacobian @ null[:a.arms[0].jacobian.shape[1]]
    axis = dev.handle_pose(0, q[0])[:3, 2]
    spin = np.concatenate([axis, np.zeros(3)])[:, None]
    return np.linalg.matrix_rank(np.hstack([twists, spin]), 1e-9) - 1


@pytest.mark.slow
def test_classify_every_factor(m):
    report = symbolic.classify(m, samples=1)
    assert set(report) == {"det_Ja", "A.serial", "B.serial", "A.stretched", "B.stretched", "A.wrist_lock", "B.wrist_lock"}
    classes = {str(r["factor"]): set(r["classes"]) for rows in report.values() for r in rows}
    assert classes["cos(A.q3)"] == {"serial"}
    assert classes["cos(B.q5)"] == {"serial"}
    assert classes["-sin(A.q1 - B.q1)"] <= {"regular", "unreached"}


# -- other arms -------------------------------------------------------------------------------

def _compare_arm(model, arm, rng, n=3, p=None):
    for _ in range(n):
        q = rng.uniform(-1.5, 1.5, arm.dof)
        np.testing.assert_allclose(model.evaluate(model.forward(), q, p), arm.forward(q), atol=TOL)
        for frame in ("aligned", "spatial", "body"):
            np.testing.assert_allclose(model.evaluate(model.jacobian(frame=frame), q, p),
                                       arm.jacobian(q, frame=frame), atol=TOL, err_msg=frame)


def test_modified_dh_arm_with_symbolic_parameters():
    rows = [[0.0, 0.0, 0.3, 0.0], [np.pi / 2, 0.05, 0.0, 0.1], [0.0, 0.4, 0.02, -0.3],
            [-np.pi / 2, 0.0, 0.25, 0.0], [0.7, 0.1, 0.0, 0.0]]
    kinds = ["revolute", "revolute", "prismatic", "revolute", "revolute"]
    arm = hd2.Arm.from_dh(rows, convention="modified", kinds=kinds)
    m = symbolic.model(arm, ["row1.a", "row2.d", "row4.alpha"])
    assert list(m.parameters) == ["row1.a", "row2.d", "row4.alpha"]
    rng = np.random.default_rng(1)
    _compare_arm(m, arm, rng)
    # Random parameter values: the numeric arm rebuilt with them.
    for _ in range(2):
        p = [rng.uniform(0, 0.2), rng.uniform(-0.1, 0.1), rng.uniform(-1, 1)]
        r2 = [list(r) for r in rows]
        r2[1][1], r2[2][2], r2[4][0] = p
        _compare_arm(m, hd2.Arm.from_dh(r2, convention="modified", kinds=kinds), rng, n=2, p=p)


MIMIC_URDF = """<robot name="gripper_arm">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="l3"/><link name="l4"/><link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1" rpy="0.1 0.2 0.3"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.2 0 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 1 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="slide" type="prismatic"><parent link="l2"/><child link="l3"/>
    <origin xyz="0.1 0.05 0" rpy="0 0 -0.4"/><axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="j4" type="revolute"><parent link="l3"/><child link="l4"/>
    <origin xyz="0 0 0.07" rpy="0 0.5 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/>
    <mimic joint="j2" multiplier="-0.5" offset="0.2"/></joint>
  <joint name="fixed_tip" type="fixed"><parent link="l4"/><child link="tip"/><origin xyz="0.03 0 0.02" rpy="0 0 0"/></joint>
</robot>"""


@pytest.mark.slow
def test_urdf_arm_with_mimic_and_prismatic():
    arm = hd2.Arm.from_urdf_text(MIMIC_URDF, "base", "tip")
    m = symbolic.model(arm)
    assert [str(s) for s in m.joints()] == arm.joint_names
    _compare_arm(m, arm, np.random.default_rng(2))


@pytest.mark.slow
def test_real_urdf_arm():
    root = sysconfig.get_paths()["purelib"]
    found = glob.glob(os.path.join(root, "cmeel.prefix", "share", "example-robot-data", "robots",
                                   "ur_description", "urdf", "ur5_robot.urdf"))
    if not found:
        pytest.skip("example-robot-data is not installed")
    arm = hd2.Arm.from_urdf(found[0], "base_link", "tool0")
    _compare_arm(symbolic.model(arm), arm, np.random.default_rng(4), n=2)


# -- export -----------------------------------------------------------------------------------

def test_latex(m):
    text = m.latex(m.singularities()["A.wrist_lock"])
    assert text == r"\cos{\left(q_{5}^{A} \right)}"
    assert "L_{2}" in m.latex(m.forward("A")[0, 3])


DRIVER_RS = """
use std::io::Read;
fn main() {
    let mut s = String::new();
    std::io::stdin().read_to_string(&mut s).unwrap();
    let v: Vec<f64> = s.split_whitespace().map(|x| x.parse().unwrap()).collect();
    let mut q = [0.0; NQ];
    let mut p = [0.0; NP];
    q.copy_from_slice(&v[..NQ]);
    p.copy_from_slice(&v[NQ..NQ + NP]);
    let mut out = [0.0; NO];
    kernel(&q, &p, &mut out);
    for x in out.iter() { println!("{:e}", x); }
}
"""

DRIVER_C = """
#include <stdio.h>
void kernel(const double *q, const double *p, double *out);
int main(void) {
    double q[NQ], p[NP + 1], out[NO];
    for (int i = 0; i < NQ; i++) if (scanf("%lf", &q[i]) != 1) return 1;
    for (int i = 0; i < NP; i++) if (scanf("%lf", &p[i]) != 1) return 1;
    kernel(q, p, out);
    for (int i = 0; i < NO; i++) printf("%.17g\\n", out[i]);
    return 0;
}
"""


def _exports(m):
    return {"forward_A": m.forward("A"), "jacobian_A": m.jacobian("A"), "forward_B": m.forward("B"),
            "jacobian_B": m.jacobian("B"), "det_Ja": m.singularities()["det_Ja"]}


def _expected(dev, q, m):
    a = dev.analyze(q)
    return np.concatenate([dev.handle_pose(0, q[0]).ravel(), a.arms[0].jacobian.ravel(),
                           dev.handle_pose(1, q[1]).ravel(), a.arms[1].jacobian.ravel(),
                           [np.linalg.det(a.active_jacobian)]])


def _run(exe, q, p):
    text = " ".join(repr(float(x)) for x in [*np.concatenate(q), *p])
    out = subprocess.run([exe], input=text, capture_output=True, text=True, check=True).stdout
    return np.array([float(x) for x in out.split()])


@pytest.mark.skipif(shutil.which("rustc") is None, reason="rustc is not installed")
def test_generated_rust_compiles_alone_and_agrees(m, dev, tmp_path):
    g = m.code(_exports(m), lang="rust", name="kernel")
    src = tmp_path / "kernel.rs"
    g.write(src)
    # The generated file alone compiles as a library, without warnings or dependencies.
    subprocess.run(["rustc", "--edition", "2021", "--crate-type=lib", "-D", "warnings", "-o",
                    str(tmp_path / "libkernel.rlib"), str(src)], check=True)
    driver = tmp_path / "main.rs"
    driver.write_text('include!("kernel.rs");\n' + DRIVER_RS.replace("NQ", str(len(g.joints)))
                      .replace("NP", str(len(g.parameters))).replace("NO", str(g.size)))
    exe = tmp_path / "kernel_rs"
    subprocess.run(["rustc", "--edition", "2021", "-O", "-o", str(exe), str(driver)], check=True)
    p = [m.values[n] for n in g.parameters]
    for q in closed(m, 3, seed=8):
        np.testing.assert_allclose(_run(str(exe), q, p), _expected(dev, q, m), atol=TOL)
    assert g.operations["total"] < g.operations_without_cse


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_generated_c_compiles_alone_and_agrees(m, dev, tmp_path):
    g = m.code(_exports(m), lang="c", name="kernel")
    src = tmp_path / "kernel.c"
    g.write(src)
    subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-c", "-o", str(tmp_path / "kernel.o"), str(src)], check=True)
    driver = tmp_path / "main.c"
    driver.write_text(DRIVER_C.replace("NQ", str(len(g.joints))).replace("NP", str(len(g.parameters)))
                      .replace("NO", str(g.size)))
    exe = tmp_path / "kernel_c"
    subprocess.run(["cc", "-std=c99", "-O2", "-o", str(exe), str(driver), str(src), "-lm"], check=True)
    p = [m.values[n] for n in g.parameters]
    for q in closed(m, 3, seed=9):
        np.testing.assert_allclose(_run(str(exe), q, p), _expected(dev, q, m), atol=TOL)


def test_generated_python_agrees(m, dev):
    g = m.code(_exports(m), lang="python", name="kernel")
    f = g.function()
    p = [m.values[n] for n in g.parameters]
    for q in closed(m, 2, seed=6):
        np.testing.assert_allclose(np.array(f(np.concatenate(q), p)), _expected(dev, q, m), atol=TOL)
    with pytest.raises(hd2.Error, match="only generated Python"):
        m.code(m.forward("A"), lang="c").function()


# -- errors and the command -------------------------------------------------------------------

def test_errors(dev):
    with pytest.raises(hd2.Error, match="unknown parameter 'A.row9.a'"):
        symbolic.model(dev, ["A.row9.a"])
    with pytest.raises(hd2.Error, match="unknown HD² symbol"):
        symbolic.hd2(["L4"])
    arm_model = symbolic.model(dev.arms[0])
    with pytest.raises(hd2.Error, match="needs a device model"):
        arm_model.closure()
    with pytest.raises(hd2.Error, match="unknown arm 'C'"):
        symbolic.hd2().forward("C")
    with pytest.raises(hd2.Error, match="unknown language"):
        arm_model.code(arm_model.forward(), lang="fortran")
    with pytest.raises(hd2.Error, match="expected 6 joint values"):
        arm_model.evaluate(arm_model.forward(), [0.0] * 5)
    with pytest.raises(hd2.Error, match="not a multiple of one symbol"):
        symbolic.model(dev, {"A.row1.a": sp.Symbol("x") * sp.Symbol("y")})


def test_shared_symbol_and_globs(dev):
    m = symbolic.model(dev, {"*.row1.a": "L2", "A.row3.d": "L3"})
    assert list(m.parameters) == ["L2", "L3"]
    assert m.values == pytest.approx({"L2": 0.215, "L3": 0.17})
    m2 = symbolic.model(dev, ["A.row*.a"])
    assert len(m2.parameters) == 6


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "hd2.symbolic", *args], capture_output=True, text=True, cwd=cwd)


@pytest.mark.slow
def test_command(tmp_path):
    r = _cli("--value", "L6=0", "--code", "rust", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    src = (tmp_path / "hd2_symbolic.rs").read_text()
    assert "pub fn forward_a(" in src and "pub fn compatibility(" in src
    r = _cli("--latex")
    assert r.returncode == 0 and "\\begin{align*}" in r.stdout
    r = _cli()
    assert r.returncode == 0 and "identically" in r.stdout and "sin(A.q1 - B.q1)" in r.stdout
    r = _cli("--symbols", "A.row9.a")
    assert r.returncode == 2 and "unknown parameter" in r.stderr
    # The pip-installed `hd2` command dispatches `hd2 symbolic`.
    r = subprocess.run([sys.executable, "-c", "import sys; from hd2.cli import main; main(sys.argv[1:])",
                        "symbolic", "--value", "L6=0", "--code", "python"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "def compatibility(q, p=()):" in r.stdout


def test_benchmark_kernels_are_current():
    # benches/generated/hd2_kernels.rs is hd2.symbolic's output, committed for the criterion
    # bench: regenerating it must give the same text (else rerun symbolic_kernels.py --write).
    import importlib.util

    path = os.path.join(ROOT, "benches", "python", "symbolic_kernels.py")
    spec = importlib.util.spec_from_file_location("symbolic_kernels", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    src, info = mod.generated("rust")
    with open(mod.RUST_FILE, encoding="utf-8") as f:
        assert f.read() == src, "benches/generated/hd2_kernels.rs is stale: run benches/python/symbolic_kernels.py --write"
    assert info["arm_fk_jacobian"]["out"] == 52 and info["hd2_compatibility"]["out"] == 6


@pytest.mark.slow
def test_device_of_urdf_arms(tmp_path, dev):
    # The preset's arms exported as URDF and read back as a device: the generic joint form
    # gives the same Jacobians, the same dependency and the same factors as the DH tables.
    for a in dev.arms:
        (tmp_path / f"{a.name}.urdf").write_text(a.to_urdf())
    arms = "\n".join(
        f'[[arms]]\nname = "{a}"\nbase = {{ xyz = [0.0, {y}, 0.0], rpy = [0.0, 0.0, 0.0] }}\n'
        f'urdf = "{a}.urdf"\nbase_link = "base"\ntip_link = "tip"\nactive = ["q1", "q2", "q3"]'
        for a, y in (("A", 0.0), ("B", -0.3)))
    (tmp_path / "dev.toml").write_text('name = "urdf"\nnominal = { point = [0.20, -0.15, -0.05], axis = [0.0, 1.0, 0.0] }\n' + arms)
    u = hd2.Device.from_toml(str(tmp_path / "dev.toml"))
    m = symbolic.model(u)
    assert m.dependency().sign == 1
    q = u.home
    a = u.analyze(q)
    for k, arm in enumerate(("A", "B")):
        np.testing.assert_allclose(m.evaluate(m.jacobian(arm), q), a.arms[k].jacobian, atol=TOL)
    f = m.singularity_factors()
    assert f["A.stretched"] == [(sp.cos(m.joints("A")[2]), 1)]
    assert any(sp.simplify(e + sp.sin(m.joints("A")[0] - m.joints("B")[0])) == 0 for e, _ in f["det_Ja"])
    c = np.ravel(m.evaluate(m.compatibility(), q))
    np.testing.assert_allclose(np.sign(c @ np.ravel(a.compatibility)) * c, np.ravel(a.compatibility), atol=TOL)


def test_symbolic_extra_is_declared():
    # `pip install 'hd2[symbolic]'` pulls SymPy: the installed metadata declares the extra.
    from importlib.metadata import metadata

    meta = metadata("hd2")
    assert "symbolic" in (meta.get_all("Provides-Extra") or [])
    assert any(r.startswith("sympy") and "symbolic" in r for r in meta.get_all("Requires-Dist") or [])


def test_symbol_names_and_sample_counts_are_checked():
    """Issue 25: {'*.row1.a': 'L2 + '} made a symbol named 'L2 + ', and classify(samples=-1)
    did nothing: both are errors naming the problem now."""
    dev = hd2.Device.hd2()
    with pytest.raises(hd2.Error, match="not a symbol name"):
        symbolic.model(dev, {"*.row2.a": "L2 + "})
    good = symbolic.model(dev, {"*.row2.a": "L2"})
    assert "L2" in {str(s) for s in good.parameters}
    for bad in (-1, 0, 2.5, True):
        with pytest.raises(hd2.Error, match="samples must be an integer"):
            symbolic.classify(good, samples=bad)


def test_size_guard_refuses_models_that_would_take_minutes():
    """Issue 25: ``model(dev, ['*'])`` (every parameter of the HD² symbolic) and a 30-joint arm
    ran past two minutes; they are refused at once with how to ask for them anyway."""
    dev = hd2.Device.hd2()
    with pytest.raises(hd2.Error, match=r"symbolic parameters .* more than 16.*max_parameters="):
        symbolic.model(dev, ["*"])
    long_arm = hd2.Arm.from_dh(np.tile([[0.3, 0.1, 0.0, 0.0]], (30, 1)))
    with pytest.raises(hd2.Error, match=r"30 joints, more than 12.*max_joints=30"):
        symbolic.model(long_arm)
    with pytest.raises(hd2.Error, match="positive integer"):
        symbolic.model(dev, max_parameters=0)
    # Asked for explicitly, a larger model is built (lazily: nothing is expanded yet).
    m = symbolic.model(long_arm, max_joints=30)
    assert len(m.joints()) == 30
    r = subprocess.run([sys.executable, "-m", "hd2.symbolic", "--symbols", "*", "--latex"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and "more than 16" in r.stderr, r.stderr
