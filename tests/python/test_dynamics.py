"""Per-arm dynamics (issue 26 item 2) against Pinocchio: `Arm.rnea`, `Arm.mass_matrix` and
`Arm.gravity` equal Pinocchio's `rnea`, `crba` and `computeGeneralizedGravity` to 1e-12 at random
configurations, on the arm's own URDF export (with `<inertial>`) and on a hand-written URDF whose
fixed links Pinocchio merges itself; inertias survive pickling and bad inertias are hd2.Error."""

import pickle
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import hd2
from conftest import hd2_with_links, random_body


def arms():
    rng = np.random.default_rng(3)
    hd2_arm = hd2.Device.hd2().arms[0]
    dh = hd2.Arm.from_dh(
        [[0.3, 0.1, 0.05, 0.2], [-1.1, 0.2, 0.0, 0.0], [0.7, 0.0, 0.1, 0.4], [1.5, 0.15, 0.02, 0.0]],
        convention="modified",
        kinds=["revolute", "prismatic", "revolute", "revolute"],
        name="mdh",
    )
    chain = hd2.Arm.from_chain(
        [
            {"name": "a", "axis": [1.0, 2.0, 3.0], "placement": {"xyz": [0.1, 0.0, 0.2], "rpy": [0.3, 0.0, 0.1]}},
            {"name": "b", "kind": "prismatic", "axis": [0.0, 1.0, 1.0], "placement": {"xyz": [0.0, 0.3, 0.0]}},
            {"name": "c", "axis": [0.0, 0.0, 1.0], "offset": 0.4, "placement": {"xyz": [0.2, 0.0, 0.0], "rpy": [1.0, -0.5, 0.2]}},
        ],
        tip=np.eye(4),
        name="chain",
    )
    out = []
    for arm in [hd2_arm, dh, chain]:
        n = len(arm.joint_names)
        out.append(arm.with_inertias([random_body(rng) for _ in range(n)]))
    return out


def pinocchio_of(text, armature=None):
    model = pin.buildModelFromXML(text)
    if armature is not None:
        model.armature = np.asarray(armature)
    return model, model.createData()


def full(m):
    """Pinocchio's crba fills the upper triangle."""
    return np.triu(m) + np.triu(m, 1).T


def compare(arm, model, data, rng, gravity):
    for _ in range(10):
        q, v, a = (rng.uniform(-1.5, 1.5, arm.dof) for _ in range(3))
        tau = pin.rnea(model, data, q, v, a)
        assert np.abs(arm.rnea(q, v, a, gravity=gravity) - tau).max() <= 1e-12 * max(1.0, np.abs(tau).max())
        m = full(pin.crba(model, data, q))
        assert np.abs(arm.mass_matrix(q) - m).max() <= 1e-12 * max(1.0, np.abs(m).max())
        g = pin.computeGeneralizedGravity(model, data, q)
        assert np.abs(arm.gravity(q, gravity=gravity) - g).max() <= 1e-12 * max(1.0, np.abs(g).max())


@pytest.mark.parametrize("k", range(3))
def test_rnea_crba_and_gravity_equal_pinocchio_on_the_urdf_export(k):
    arm = arms()[k]
    armature = [0.002 * (i + 1) for i in range(arm.dof)]
    arm = arm.with_inertias(arm.inertias, armature=armature)
    model, data = pinocchio_of(arm.to_urdf(), armature)
    assert model.nq == arm.dof
    compare(arm, model, data, np.random.default_rng(10 + k), gravity=model.gravity.linear)
    # A gravity of hd2's own choice, given to both.
    model.gravity.linear = np.array([0.5, -2.0, -9.0])
    compare(arm, model, data, np.random.default_rng(20 + k), gravity=[0.5, -2.0, -9.0])


URDF = """<robot name="r">
  <link name="base_link"><inertial><mass value="10"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <link name="l1"><inertial><origin xyz="0.1 0.02 -0.03" rpy="0.2 0.5 1.1"/><mass value="2"/>
    <inertia ixx="0.01" ixy="0.001" ixz="0" iyy="0.02" iyz="-0.002" izz="0.025"/></inertial></link>
  <link name="l1b"><inertial><origin xyz="0 0.05 0"/><mass value="1"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.0015"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0 0 0.05"/><mass value="0.5"/><inertia ixx="0.004" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.001"/></inertial></link>
  <link name="sensor"><inertial><origin xyz="0 0.1 0"/><mass value="0.2"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial></link>
  <link name="l3"><inertial><origin xyz="0.02 0 0"/><mass value="0.3"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
  <link name="tool"><inertial><mass value="0.25"/><inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0001"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base_link"/><child link="l1"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="f1" type="fixed"><parent link="l1"/><child link="l1b"/><origin xyz="0 0 0.2" rpy="0.3 0 0"/></joint>
  <joint name="j2" type="revolute"><parent link="l1b"/><child link="l2"/><origin xyz="0.3 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="fs" type="fixed"><parent link="l2"/><child link="sensor"/><origin xyz="0 0 0.1" rpy="0 0.4 0"/></joint>
  <joint name="j3" type="prismatic"><parent link="l2"/><child link="l3"/><origin xyz="0 0.2 0"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="ft" type="fixed"><parent link="l3"/><child link="tool"/><origin xyz="0.1 0 0"/></joint>
</robot>"""


def test_fixed_links_merge_as_pinocchio_merges_them():
    arm = hd2.Arm.from_urdf_text(URDF, "base_link", "tool")
    model, data = pinocchio_of(URDF)
    assert model.nq == arm.dof == 3
    compare(arm, model, data, np.random.default_rng(5), gravity=model.gravity.linear)
    # The export of what was read is the same arm to Pinocchio.
    model, data = pinocchio_of(arm.to_urdf())
    compare(arm, model, data, np.random.default_rng(6), gravity=model.gravity.linear)


def test_inertias_pickle_and_bad_ones_are_errors():
    arm = arms()[1].with_inertias(arms()[1].inertias, armature=[0.0, 0.01, 0.0, 0.02])
    back = pickle.loads(pickle.dumps(arm))
    assert back == arm and back.armature == arm.armature
    q = np.array([0.1, 0.2, -0.3, 0.4])
    assert np.array_equal(back.mass_matrix(q), arm.mass_matrix(q))
    assert np.array_equal(hd2.Arm.from_toml_text(arm.to_toml()).gravity(q), arm.gravity(q))
    body = arm.inertias[0]
    for bad, needle in [
        ([(-1.0, body[1], body[2])] + arm.inertias[1:], "mass"),
        ([(1.0, body[1], np.diag([1.0, 1.0, 3.0]))] + arm.inertias[1:], "triangle"),
        ([(1.0, [0.0, np.nan, 0.0], body[2])] + arm.inertias[1:], "com"),
        (arm.inertias[1:], "inertias"),
    ]:
        with pytest.raises(hd2.Error, match=needle):
            arm.with_inertias(bad)
    with pytest.raises(hd2.Error, match="rotor inertia"):
        arm.with_inertias(arm.inertias, armature=[0.0, -1.0, 0.0, 0.0])
    with pytest.raises(hd2.Error, match=r"^v: .*non-finite"):
        arm.rnea(q, [0.0, np.inf, 0.0, 0.0], q)
    with pytest.raises(hd2.Error, match="gravity"):
        arm.gravity(q, gravity=[0.0, 0.0])


def test_the_mjcf_carries_the_inertias_mujoco_computes_the_same_dynamics():
    """MuJoCo, on the whole-device MJCF, computes each arm's mass matrix (mj_fullM, rotor
    inertias as armature) and bias forces (qfrc_bias = C v + g, gravity switched on) as hd2 does,
    to 1e-12 at open configurations near home (the weld does not enter either)."""
    import mujoco

    rng = np.random.default_rng(8)
    dev = hd2_with_links(rng)
    m = mujoco.MjModel.from_xml_string(dev.to_mjcf())
    m.opt.gravity[:] = [0.0, 0.0, -9.81]
    # Bodies hd2 gives no inertia (tips, handle frames) carry MuJoCo's lower bounds (boundmass
    # 1e-6 kg): zero them here, so both sides hold the same bodies.
    bound = m.body_mass == 1e-6
    assert bound.sum() == 3 * len(dev.arms), m.body_mass  # per arm: its base, tip and handle bodies
    m.body_mass[bound] = 0.0
    m.body_inertia[bound] = 0.0
    d = mujoco.MjData(m)
    for _ in range(3):
        q = [np.asarray(h) + 0.1 * rng.standard_normal(len(h)) for h in dev.home]
        v = [rng.standard_normal(len(h)) for h in dev.home]
        d.qpos[:] = dev.mjcf_qpos(q)
        d.qvel[:] = np.concatenate(v)
        mujoco.mj_forward(m, d)
        full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, full)
        at = 0
        for k, arm in enumerate(dev.arms):
            n = arm.dof
            block = full[at:at + n, at:at + n]
            assert np.abs(arm.mass_matrix(q[k]) - block).max() <= 1e-12, k
            assert np.abs(full[at:at + n, :at]).max(initial=0.0) == 0.0  # arms are separate trees
            bias = arm.rnea(q[k], v[k], np.zeros(n), gravity=[0.0, 0.0, -9.81])
            assert np.abs(bias - d.qfrc_bias[at:at + n]).max() <= 1e-12, k
            at += n
    # The rotor inertia is J G² on the diagonal: the armature MuJoCo was given.
    assert np.allclose(dev.arms[0].armature, [1e-5 * (i + 1) * 9.0 for i in range(6)], rtol=0, atol=1e-18)


def test_a_device_with_links_pickles_with_its_inertias():
    dev = hd2_with_links(np.random.default_rng(1))
    back = pickle.loads(pickle.dumps(dev))
    assert back == dev
    q = dev.home[1]
    assert np.array_equal(back.arms[1].mass_matrix(q), dev.arms[1].mass_matrix(q))
    assert back.arms[0].armature == dev.arms[0].armature


def test_device_gravity_and_mass_matrix_are_pinocchio_per_arm_projected_on_assembled_motions():
    """Issue 26 item 3: the closed chain's gravity torques and mass matrix equal an independent
    projection — Pinocchio's per-arm computeGeneralizedGravity and crba (each arm's URDF
    export, gravity turned into its base frame), projected on joint motions obtained by
    differencing assembled configurations (loop closure alone, never hd2's S or N): the motors'
    work τ·δθ_a equals Σ_k g_kᵀ δq_k, and uᵀ M_a u equals Σ_k δq_kᵀ M_k δq_k for δθ_a = N u."""
    import warnings

    rng = np.random.default_rng(12)
    dev = hd2_with_links(rng)
    g = np.array([0.4, -1.0, -9.81])
    pins = [pinocchio_of(arm.to_urdf(), arm.armature) for arm in dev.arms]
    for (model, _), base in zip(pins, dev.base_poses):
        model.gravity.linear = np.asarray(base)[:3, :3].T @ g
    home = dev.home
    motors0 = np.concatenate([np.asarray(q)[:3] for q in home])
    configs = [home] + [dev.assemble(motors0 + 0.1 * rng.standard_normal(6), guess=home,
                                     max_floated_motion=float("inf")).q for _ in range(2)]
    h = 1e-6
    for q in configs:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # random bodies: the spin has gravity work
            tau = dev.gravity(q, gravity=g)
        ma = dev.mass_matrix(q)
        n = dev.analyze(q).admissible_basis
        motors = np.concatenate([np.asarray(x)[:3] for x in q])
        gk = [pin.computeGeneralizedGravity(m, d, np.asarray(qk)) for (m, d), qk in zip(pins, q)]
        mk = [full(pin.crba(m, d, np.asarray(qk))) for (m, d), qk in zip(pins, q)]
        for _ in range(3):
            u = rng.standard_normal(n.shape[1])
            plus = dev.assemble(motors + h * (n @ u), guess=q).q
            minus = dev.assemble(motors - h * (n @ u), guess=q).q
            dq = [(np.asarray(p) - np.asarray(m)) / (2 * h) for p, m in zip(plus, minus)]
            da = np.concatenate([x[:3] for x in dq])
            work = float(tau @ da)
            want = sum(float(gi @ d) for gi, d in zip(gk, dq))
            assert abs(work - want) <= 1e-7 * max(1.0, abs(want)), (work, want)
            ke = float(u @ ma @ u)
            ke_pin = sum(float(d @ m @ d) for m, d in zip(mk, dq))
            assert abs(ke - ke_pin) <= 1e-7 * ke_pin, (ke, ke_pin)


def test_servo_with_gravity_adds_the_device_gravity_torques():
    import warnings

    dev = hd2_with_links(np.random.default_rng(13))
    g = [0.0, 0.0, -9.80665]
    plain, comp = hd2.Servo(dev), hd2.Servo(dev, gravity=g)
    assert plain.gravity is None and np.allclose(comp.gravity, g)
    motors = np.concatenate([np.asarray(q)[:3] for q in dev.home])
    w = np.array([0.0, 0.0, 0.0, 0.5, -1.0, 0.2])
    _, tp = plain.step(motors, w)
    _, tc = comp.step(motors, w)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        tg = dev.gravity(comp.q, gravity=g)
    assert np.abs(tc - (tp + tg)).max() <= 1e-12 * max(1.0, np.abs(tc).max())
    assert plain.gravity_idle == 0.0 and comp.gravity_idle != 0.0
    with pytest.raises(hd2.Error, match="gravity"):
        hd2.Servo(dev, gravity=[float("nan"), 0.0, 0.0])


def test_apparent_inertia_equals_pinocchio_projected_on_assembled_motions():
    """Issue 26 item 4: Λ = (D M_a⁻¹ Dᵀ)⁻¹ from Pinocchio's per-arm CRBA projected on joint
    motions differenced from assembled configurations (W by columns), with D the handle twist
    of those motions (differences of the handle pose) in hd2's controlled basis."""
    rng = np.random.default_rng(14)
    dev = hd2_with_links(rng)
    pins = [pinocchio_of(arm.to_urdf(), arm.armature) for arm in dev.arms]
    q = dev.home
    ai = dev.apparent_inertia(q)
    n = dev.analyze(q).admissible_basis
    motors = np.concatenate([np.asarray(x)[:3] for x in q])
    mk = [full(pin.crba(m, d, np.asarray(qk))) for (m, d), qk in zip(pins, q)]
    h = 1e-6
    w_cols, d_cols = [], []
    for i in range(n.shape[1]):
        plus = dev.assemble(motors + h * n[:, i], guess=q)
        minus = dev.assemble(motors - h * n[:, i], guess=q)
        w_cols.append([(np.asarray(p) - np.asarray(m)) / (2 * h) for p, m in zip(plus.q, minus.q)])
        rp, rm = plus.handle_pose[:3, :3], minus.handle_pose[:3, :3]
        omega = pin.log3(rp @ rm.T) / (2 * h)
        v = (plus.handle_pose[:3, 3] - minus.handle_pose[:3, 3]) / (2 * h)
        d_cols.append(ai["basis"].T @ np.concatenate([omega, v]))
    ma = np.array([[sum(float(wi[k] @ mk[k] @ wj[k]) for k in range(len(mk))) for wj in w_cols] for wi in w_cols])
    assert np.abs(ma - dev.mass_matrix(q)).max() <= 1e-7 * np.abs(ma).max()
    d = np.array(d_cols).T
    lam = np.linalg.inv(d @ np.linalg.solve(ma, d.T))
    assert np.abs(lam - ai["matrix"]).max() <= 1e-6 * np.abs(lam).max(), (lam, ai["matrix"])
    assert 0.0 < ai["mass_min"] <= ai["mass_max"] < np.inf


def test_force_capability_from_python():
    """The force polytope's extremes through Python: along the weakest and the farthest
    directions, the torques the statics give (with the best squeeze, found by a scan) put a
    motor exactly at its limit; with no limits known, an error names a motor."""
    dev = hd2.Device.hd2()
    q = dev.home
    limits = np.array([0.3, 0.25, 0.2, 0.3, 0.28, 0.18])
    fc = dev.force_capability(q, torque_limits=limits)
    assert fc["squeeze"] and 0.0 < fc["isotropic"] <= fc["max"]
    assert fc["limiting_motor"] in dev.active_names
    for key in ("isotropic", "max"):
        d = fc[key + "_direction"] * fc[key]
        loads = [np.max(np.abs(dev.torques(q, np.concatenate([np.zeros(3), d]), squeeze=s)) / limits)
                 for s in np.linspace(-5.0, 5.0, 20001)]
        assert abs(min(loads) - 1.0) < 1e-3, (key, min(loads))
    with pytest.raises(hd2.Error, match="has no effort limit"):
        dev.force_capability(q)


def test_the_handle_body_is_carried_by_the_gravity_torques_and_the_mass_matrix():
    """A device file's `handle_body` (mass, centre and inertia in the handle frame) against the
    handle's own potential and kinetic energy, computed from arm 0's handle poses along motions
    that assembly produces (nothing else has mass): τ·Δθ = ΔV and ½ uᵀ M_a u = the handle's
    kinetic energy from the differenced handle frame."""
    import tomllib
    import warnings

    spec = tomllib.loads((Path(__file__).resolve().parents[2] / "examples" / "hd2.toml").read_text())
    m, com = 0.2, np.array([0.01, -0.02, 0.03])
    ib = np.diag([1e-4, 2e-4, 1.5e-4])
    spec["handle_body"] = {"mass": m, "com": list(com), "inertia": {"ixx": 1e-4, "iyy": 2e-4, "izz": 1.5e-4}}
    # Every link massless but a light rotor on each motor (so that M_a is definite).
    for arm in spec["arms"]:
        arm["links"] = [{"rotor_inertia": 1e-6} if j["active"] else {} for j in arm["joints"]]
    dev = hd2.Device.from_dict(spec)
    g = np.array([0.0, 0.0, -9.80665])
    q = dev.home
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the centre is off the spin axis
        tau = dev.gravity(q, gravity=g)
    ma = dev.mass_matrix(q)
    n = dev.analyze(q).admissible_basis
    motors = np.concatenate([np.asarray(x)[:3] for x in q])
    rng = np.random.default_rng(5)
    h = 1e-6

    def handle_at(qq):
        return dev.handle_pose(0, qq[0])

    def potential(qq):
        t = handle_at(qq)
        return -m * g @ (t[:3, :3] @ com + t[:3, 3])

    for _ in range(3):
        u = rng.standard_normal(n.shape[1])
        plus = dev.assemble(motors + h * (n @ u), guess=q).q
        minus = dev.assemble(motors - h * (n @ u), guess=q).q
        da = (np.concatenate([np.asarray(p)[:3] for p in plus]) - np.concatenate([np.asarray(p)[:3] for p in minus])) / (2 * h)
        dv = (potential(plus) - potential(minus)) / (2 * h)
        assert abs(tau @ da - dv) <= 1e-7 * max(1.0, abs(dv)), (tau @ da, dv)
        assert abs(dv) > 1e-3  # the handle's weight does work
        # The handle's twist in its own frame, from the differenced frames; its energy about the
        # centre plus the centre's translation, plus the rotors'.
        tm, tp = handle_at(minus), handle_at(plus)
        rel = np.linalg.inv(tm) @ tp
        w = np.array([rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0], rel[1, 0] - rel[0, 1]]) / 2 / (2 * h)
        cdot = (tp[:3, :3] @ com + tp[:3, 3] - tm[:3, :3] @ com - tm[:3, 3]) / (2 * h)
        ke = 0.5 * m * cdot @ cdot + 0.5 * w @ ib @ w + 0.5 * 1e-6 * da @ da
        assert abs(0.5 * u @ ma @ u - ke) <= 1e-6 * ke, (0.5 * u @ ma @ u, ke)
    with pytest.raises(hd2.Error, match="handle_body"):
        hd2.Device.from_dict({**spec, "handle_body": {"mass": -1.0}})
    with pytest.raises(hd2.Error, match="unknown field `colour`"):
        hd2.Device.from_dict({**spec, "handle_body": {"mass": 1.0, "colour": "red"}})


def test_dynamics_workspace_rows_are_the_measures_at_the_sweeps_configurations():
    """`dev.dynamics_workspace`: each reachable row's apparent mass and force capability are
    `apparent_inertia` and `force_capability` at the pose's inverse kinematics (the sweep walks
    the grid as `workspace` does, so its reachable flags are the workspace table's), and bad
    requests are hd2.Error."""
    dev = hd2.Device.from_toml(str(Path(__file__).resolve().parents[2] / "examples" / "hd2_bodies.toml"))
    lo, hi, res = [0.12, -0.22, -0.1], [0.28, -0.08, 0.0], 0.04
    limits = np.array([0.8, 1.0, 0.6, 0.8, 1.0, 0.6])
    r = dev.dynamics_workspace(lo, hi, res, torque_limits=limits)
    ws = dev.workspace(lo, hi, res)
    assert r.table.shape == (len(ws.table), 11)
    assert np.array_equal(r.table[:, 6], ws.table[:, 6])
    reach = r.table[r.table[:, 6] == 1]
    assert len(reach) > 10
    axis = dev.handle_pose(0, dev.home[0])[:3, 2]  # the home handle axis, which the sweep uses
    checked = 0
    for row in reach[:: max(1, len(reach) // 8)]:
        st = dev.inverse(row[:3], axis)
        ai = dev.apparent_inertia(st.q)
        fc = dev.force_capability(st.q, torque_limits=limits)
        assert abs(row[7] - ai["mass_min"]) <= 1e-9 * ai["mass_min"]
        assert abs(row[8] - ai["mass_max"]) <= 1e-9 * ai["mass_max"]
        assert abs(row[9] - fc["isotropic"]) <= 1e-9 * fc["isotropic"]
        assert abs(row[10] - fc["max"]) <= 1e-9 * fc["max"]
        checked += 1
    assert checked >= 5
    s = r.summary
    assert s["reachable"] == len(reach) and s["isotropic_force_n"]["min"] == np.nanmin(reach[:, 9])
    only = dev.dynamics_workspace(lo, hi, res, measures=["apparent_mass"])
    assert np.isnan(only.table[:, 9]).all() and np.array_equal(only.table[:, 7], r.table[:, 7], equal_nan=True)
    with pytest.raises(hd2.Error, match="effort limit"):
        dev.dynamics_workspace(lo, hi, res, measures=["force"])  # the file gives no efforts
    with pytest.raises(hd2.Error, match="bodies"):
        hd2.Device.hd2().dynamics_workspace(lo, hi, res, measures=["apparent_mass"])
    with pytest.raises(hd2.Error, match="measures"):
        dev.dynamics_workspace(lo, hi, res, measures=["inertia"])
    with pytest.raises(hd2.Error):
        dev.dynamics_workspace(lo, hi, res, torque_limits=-limits)
