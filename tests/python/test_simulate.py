"""The closed chain's forward dynamics and simulator (issue 26 item 3) against MuJoCo: the
whole-device MJCF export (the loop as `weld` equalities) simulated by MuJoCo's own RK4 follows
hd2's trajectory over 1 s to MuJoCo's discretisation error (which halves and more when its step
halves: its welds are stiff springs, not exact constraints), and hd2 itself converges at fourth
order. Then the Python surface (shapes, torques held or per step, bad input as hd2.Error) and
`hd2 simulate` end to end: its log is the Python run, its compensation holds the device still."""

import json
import os
import subprocess
from pathlib import Path

import mujoco
import numpy as np
import pytest

import hd2
from conftest import hd2_with_links
from mcap_check import read_all

G = [0.0, 0.0, -9.81]


def mujoco_model(dev, dt):
    """The whole-device MJCF in MuJoCo with gravity G, RK4 at `dt` and the stiffest welds MuJoCo
    allows (time constant 2 dt, impedance 0.9999); hd2's massless frames (MuJoCo's lower bound
    on mass) made massless again."""
    m = mujoco.MjModel.from_xml_string(dev.to_mjcf())
    bound = m.body_mass == 1e-6
    m.body_mass[bound] = 0.0
    m.body_inertia[bound] = 0.0
    m.opt.gravity[:] = G
    m.opt.timestep = dt
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    m.eq_solref[:] = [2 * dt, 1.0]
    m.eq_solimp[:] = [0.9999, 0.9999, 0.001, 0.5, 2.0]
    return m


def mujoco_run(dev, q0, v0, dt, duration=1.0, every=1e-3):
    """MuJoCo's RK4 on the exported MJCF with stiff welds: the handle position and qpos every
    `every` seconds."""
    m = mujoco_model(dev, dt)
    d = mujoco.MjData(m)
    d.qpos[:] = dev.mjcf_qpos(q0)
    d.qvel[:] = v0
    mujoco.mj_forward(m, d)
    handle = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "handle")
    per = round(every / dt)
    pos, qpos = [d.xpos[handle].copy()], [d.qpos.copy()]
    for _ in range(round(duration / every)):
        for _ in range(per):
            mujoco.mj_step(m, d)
        pos.append(d.xpos[handle].copy())
        qpos.append(d.qpos.copy())
    return np.array(pos), np.array(qpos)


def angle_error(a, b):
    return float(np.abs(np.angle(np.exp(1j * (a - b)))).max())


def test_free_motion_matches_mujoco_over_one_second():
    rng = np.random.default_rng(21)
    dev = hd2_with_links(rng)
    q0 = dev.home
    v0 = dev.closing_rates(q0, [rng.standard_normal(6) for _ in range(2)])
    runs = {dt: dev.simulate(q0, np.split(v0, 2), duration=1.0, dt=dt, gravity=G) for dt in (1e-3, 5e-4)}
    ours = runs[5e-4]
    hp, hq = ours["handle"][::2, :3, 3], ours["q"][::2]
    travel = np.abs(hp - hp[0]).max()
    assert travel > 0.1, travel  # the device really moves (and its handle spins)
    assert ours["closure"].max() <= 1e-12
    # hd2 converges at fourth order: its own error at dt = 5e-4 is ~ 1/15 of this.
    own = np.abs(runs[1e-3]["handle"][:, :3, 3] - hp).max()
    assert own < 2e-5, own
    errors = {}
    for dt in (5e-5, 2.5e-5):
        pos, qpos = mujoco_run(dev, q0, v0, dt)
        errors[dt] = (np.abs(pos - hp).max(), angle_error(qpos, hq))
    pos_err, q_err = errors[2.5e-5]
    assert pos_err <= 3e-6 and q_err <= 1e-4, errors
    # What remains is MuJoCo's: halving its step shrinks it at least twofold.
    assert pos_err < 0.5 * errors[5e-5][0], errors


def gallery_with_bodies(name, seed=3):
    """A gallery device file with a random light body on every row or chain joint."""
    import tomllib

    from conftest import random_body

    spec = tomllib.loads((ROOT / "examples" / f"{name}.toml").read_text())
    rng = np.random.default_rng(seed)
    for arm in spec["arms"]:
        links = []
        for _ in arm.get("joints") or arm.get("chain"):
            m, c, inertia = random_body(rng)
            i = 0.3 * inertia
            links.append({"mass": 0.3 * m, "com": list(0.3 * c),
                          "inertia": {"ixx": i[0, 0], "iyy": i[1, 1], "izz": i[2, 2],
                                      "ixy": i[0, 1], "ixz": i[0, 2], "iyz": i[1, 2]}})
        arm["links"] = links
    return hd2.Device.from_dict(spec, base_dir=ROOT / "examples"), rng


@pytest.mark.parametrize("name", ["hd2", "five_bar", "delta", "gough_stewart"])
def test_every_gallery_device_moves_as_mujoco_moves_it(name):
    """On each gallery device (the HD², the planar five-bar, the mimic-coupled delta, the ball-
    and universal-jointed Stewart platform), with a random body on every link: the free motion
    under gravity over 0.5 s — the handle and every joint rate — follows MuJoCo's RK4 on the
    MJCF export (stiff welds, dt 2.5e-5 s) to 1e-5 of its range."""
    dev, rng = gallery_with_bodies(name)
    q0 = dev.home
    sizes = [len(h) for h in q0]
    n = sum(sizes)
    split = lambda x: np.split(np.asarray(x), np.cumsum(sizes)[:-1])  # noqa: E731
    v0 = dev.closing_rates(q0, [0.5 * rng.standard_normal(k) for k in sizes])
    # The state hd2 starts from: the loop closed to rounding (a home closed to 1e-10 would be
    # pulled in by MuJoCo's Baumgarte stiffness, 1 / (2 dt)², with accelerations of 0.04).
    start = dev.simulate(q0, split(v0), duration=0.0)
    q0, v0 = split(start["q"][0]), start["v"][0]
    m = mujoco_model(dev, 2.5e-5)
    if m.nv == n:  # hd2's rates are MuJoCo's (a ball joint's: its local angular velocity)
        to_mj = np.eye(n)
    else:  # mimic joints are MuJoCo joints of their own: the rates map through mjcf_qpos
        qc, e = np.concatenate(q0), 1e-7
        to_mj = np.array([(np.asarray(dev.mjcf_qpos(split(qc + e * u))) - np.asarray(dev.mjcf_qpos(split(qc - e * u))))
                          / (2 * e) for u in np.eye(n)]).T
    ours = dev.simulate(q0, split(v0), duration=0.5, dt=5e-4, gravity=G)
    hp = ours["handle"][::2, :3, 3]
    travel = np.abs(hp - hp[0]).max()
    assert travel > 0.01 and ours["closure"].max() <= 1e-12, travel
    d = mujoco.MjData(m)
    d.qpos[:] = dev.mjcf_qpos(q0)
    d.qvel[:] = to_mj @ v0
    mujoco.mj_forward(m, d)
    handle = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "handle")
    pos, rates = [d.xpos[handle].copy()], [d.qvel.copy()]
    for _ in range(500):
        for _ in range(40):
            mujoco.mj_step(m, d)
        pos.append(d.xpos[handle].copy())
        rates.append(d.qvel.copy())
    err = np.abs(np.array(pos) - hp).max()
    assert err <= 1e-5 * travel, (err, travel)
    # The joint rates too (hd2's mapped to MuJoCo's joints): the accelerations agree.
    vs = ours["v"][::2] @ to_mj.T
    rate_err = np.abs(np.array(rates) - vs).max()
    assert rate_err <= 1e-5 * np.abs(vs).max(), (rate_err, np.abs(vs).max())


def test_simulate_returns_the_run_and_checks_its_input():
    rng = np.random.default_rng(4)
    dev = hd2_with_links(rng)
    q0 = dev.home
    r = dev.simulate(q0, duration=0.05, dt=1e-3, gravity=G)
    n, na = sum(len(h) for h in q0), 6
    assert r["t"].shape == (51,) and r["q"].shape == (51, n) and r["v"].shape == (51, n)
    assert r["handle"].shape == (51, 4, 4) and r["torques"].shape == (50, na)
    assert np.allclose(r["t"], np.arange(51) * 1e-3, atol=1e-15)
    e = r["kinetic"] + r["potential"]
    assert r["kinetic"][-1] > 1e-4 and np.ptp(e) <= 1e-8 * r["kinetic"][-1]
    # Held torques and the same torques given per step are one run.
    tau = rng.standard_normal(na) * 0.1
    held = dev.simulate(q0, torques=tau, duration=0.02, dt=1e-3, gravity=G)
    rows = dev.simulate(q0, torques=np.tile(tau, (20, 1)), duration=0.02, dt=1e-3, gravity=G)
    assert np.array_equal(held["q"], rows["q"])
    assert np.allclose(held["torques"], tau, rtol=0, atol=0)
    # The compensation is what gravity() says at the start, and is reported as applied.
    comp = dev.simulate(q0, duration=0.001, dt=1e-3, gravity=G, compensate_gravity=True)
    with pytest.warns(RuntimeWarning):  # these bodies are off the spin axis: an idle torque
        hold = dev.gravity(q0, gravity=G)
    assert np.allclose(comp["torques"][0], hold, rtol=0, atol=1e-12)
    # forward_dynamics agrees with the run's first step to O(dt²)… and with itself in shape.
    a = dev.forward_dynamics(q0, [np.zeros(6), np.zeros(6)], tau, gravity=G)
    assert a.shape == (n,)
    step = dev.simulate(q0, torques=tau, duration=1e-4, dt=1e-4, gravity=G)
    assert np.allclose(step["v"][1], a * 1e-4, rtol=0, atol=1e-9 * max(1.0, np.abs(a).max()))
    bad = [
        dict(dt=0.0), dict(dt=float("nan")), dict(duration=-1.0), dict(duration=float("inf")),
        dict(duration=1e4, dt=1e-3), dict(torques=np.zeros(5)), dict(torques=np.zeros((3, 6))),
        dict(torques=[np.nan] * 6), dict(gravity=[0.0, np.inf, 0.0]),
        dict(v=[np.ones(6), np.zeros(6)]),
    ]
    for kw in bad:
        with pytest.raises(hd2.Error):
            dev.simulate(q0, **kw)
    opened = [q0[0] + 0.1, q0[1]]
    with pytest.raises(hd2.Error, match="not closed"):
        dev.simulate(opened, duration=0.01)
    with pytest.raises(hd2.Error, match="moves no mass"):
        hd2.Device.hd2().simulate(hd2.Device.hd2().home, duration=0.01)


# `hd2 simulate` end to end (the CLI that scripts/test builds: HD2_BIN).

ROOT = Path(__file__).resolve().parents[2]
HD2 = os.environ.get("HD2_BIN") or str(ROOT / "target" / "release" / "hd2")
BODIES = str(ROOT / "examples" / "hd2_bodies.toml")


def cli(*args):
    return subprocess.run([HD2, "simulate", *args], capture_output=True, text=True, timeout=600)


def test_cli_log_is_the_python_run_and_compensation_holds_still(tmp_path):
    out = tmp_path / "free"
    r = cli("--device", BODIES, "--duration", "0.2", "--out", str(out), "--json")
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["steps"] == 200 and summary["max_closure"] <= 1e-12
    steps = [d for t, _, d, _ in read_all(out / "simulate.mcap") if t == "/simulation"]
    tf = [d for t, _, d, _ in read_all(out / "simulate.mcap") if t == "/tf"]
    assert len(steps) == len(tf) == 201
    dev = hd2.Device.from_toml(BODIES)
    ours = dev.simulate(dev.home, duration=0.2, dt=1e-3, gravity=[0.0, 0.0, -9.80665])
    energy = np.array([s["energy"] for s in steps])
    kinetic = np.array([s["kinetic"] for s in steps])
    assert np.abs(kinetic - ours["kinetic"]).max() <= 1e-12
    assert np.abs(energy - (ours["kinetic"] + ours["potential"])).max() <= 1e-12
    assert kinetic[-1] > 0.01  # it falls
    assert abs(summary["final_drift_m"] - np.linalg.norm(ours["handle"][-1, :3, 3] - ours["handle"][0, :3, 3])) <= 1e-12
    # --active starts from the device assembled at those motor values (here: home's own).
    motors = ",".join(repr(float(x)) for q in dev.home for x in np.asarray(q)[:3])
    again = cli("--device", BODIES, "--duration", "0.2", "--active", motors, "--out", str(tmp_path / "again"), "--json")
    assert again.returncode == 0, again.stderr
    assert abs(json.loads(again.stdout)["final_drift_m"] - summary["final_drift_m"]) <= 1e-12
    # With the servo's compensation the illustrative HD² (its spun bodies on the axis) holds
    # still for 10 s.
    held = tmp_path / "held"
    r = cli("--device", BODIES, "--duration", "10", "--compensate-gravity", "--out", str(held), "--json")
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["max_drift_m"] <= 1e-9 and summary["steps"] == 10000, summary


def test_cli_refuses_bad_arguments_before_writing_and_a_device_without_bodies(tmp_path):
    for args in (["--dt", "0"], ["--dt", "nan"], ["--duration", "-1"], ["--gravity", "0,0"],
                 ["--gravity", "0,0,inf"], ["--torques", "1,2"], ["--duration", "1e9"]):
        out = tmp_path / "bad"
        r = cli("--device", BODIES, *args, "--out", str(out))
        assert r.returncode == 2, (args, r.returncode, r.stderr)
        assert "--" in r.stderr and not out.exists(), (args, r.stderr)
    r = cli("--out", str(tmp_path / "preset"))
    assert r.returncode == 1 and "[[arms.links]]" in r.stderr, r.stderr
    assert not (tmp_path / "preset").exists()
