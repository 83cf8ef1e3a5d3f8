"""Checked by `mypy --strict` in the test command (not collected by pytest): user code that
touches the documented attributes of every result type must type-check."""

import os
import pathlib

import numpy as np

import hd2
from hd2 import design, lie


def use_everything() -> float:
    dev = hd2.Device.hd2()
    # `home` is a list (no Optional to narrow: issue 24), so the README's call type-checks.
    a: hd2.Analysis = dev.analyze(dev.home)
    home = dev.home
    total: float = a.condition + a.manipulability + a.closure_residual
    total += float(a.singular_values.device[-1]) + float(a.singular_values.arms[0][0])
    total += a.mobility.controlled + a.mobility.redundancy + len(a.serial_arms)
    total += sum(float(arm.jacobian[0, 0]) + float(arm.tip_pose[0, 3]) for arm in a.arms)
    total += sum(d.sign for d in a.dependent_twists if d.eliminated and d.first and d.second)
    total += float(a.device_jacobian.sum() + a.admissible_basis.sum() + a.compatibility.sum())
    assert a.classification in ("regular", "serial", "parallel", "idle") and a.device
    record: dict[str, object] = a.to_dict()
    st = dev.assemble(np.concatenate([h[:3] for h in home]), guess=home)
    total += st.closure_residual + st.iterations + float(st.handle_pose[0, 0]) + len(st.floated)
    r = hd2.track(dev, trajectory="hold", duration=0.01)
    total += float(r.t[-1] + r.tracking_error.max() + r.closure_error.max()) + len(r.joint_names)
    total += float(r.summary["steps"]) + len(r.warnings)
    c = dev.handle_pose(0, home[0])[:3, 3]
    ws = dev.workspace(c - 0.02, c + 0.02, 0.02)
    total += float(ws.table.sum()) + len(ws.columns) + float(ws.summary["reachable_volume"])
    s = dev.sensitivity(home, measures=False)
    pos, rot = s.tolerance_bound(length=1e-4, angle=1e-3)
    total += pos + rot + float(s["A.row2.a"][3])
    scores = design.explore(None, {"l2": [0.215]}, resolution=0.08)
    total += float(design.best(scores)["reachable_volume"]) + len(design.pareto(scores))
    total += float(lie.log(lie.exp(np.zeros(6))).sum())
    try:
        dev.inverse([5.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    except hd2.UnreachableError as e:
        total += len(str(e))
    except (hd2.NotConvergedError, hd2.SingularError, hd2.Error):
        total -= 1.0
    arm2: hd2.Arm = hd2.Arm.from_urdf_text(dev.arms[0].to_urdf(), "base", "tip")
    try:
        hd2.Arm.from_urdf(pathlib.Path(os.devnull).parent / "no-such.urdf", "base", "tip")
    except FileNotFoundError:
        total += arm2.dof
    # The per-cycle paths (issue 12).
    T, J = arm2.kinematics(home[0], frame="aligned")
    Tb, Jb = arm2.kinematics_batch(np.zeros((3, arm2.dof)))
    servo: hd2.Servo = hd2.Servo(dev, squeeze=0.5)
    angles = np.concatenate([np.asarray(qk)[a.active] for a, qk in zip(dev.arms, home)])
    pose, tau = servo.step(angles, np.zeros(6), out=(np.zeros((4, 4)), np.zeros(6)))
    total += float(T.sum() + J.sum() + Tb.sum() + Jb.sum() + pose.sum() + tau.sum())
    total += servo.iterations + servo.closure_residual + float(servo.device_jacobian.sum())
    # The closed chain's dynamics (issue 26): a device with bodies.
    body = hd2.Device.from_toml(pathlib.Path(__file__).resolve().parents[2] / "examples" / "hd2_bodies.toml")
    rates = body.closing_rates(body.home, [np.zeros(6), np.zeros(6)])
    run = body.simulate(body.home, duration=0.002, compensate_gravity=True)
    acc = body.forward_dynamics(body.home, [np.zeros(6), np.zeros(6)], np.zeros(6))
    maps: hd2.device.DynamicsWorkspace = body.dynamics_workspace([0.1, -0.2, -0.1], [0.2, -0.1, 0.0], 0.1,
                                                                 measures=["apparent_mass"])
    total += float(rates.sum() + run["kinetic"][-1] + acc.sum()) + len(maps.columns) + float(maps.table[0, 0])
    return total + len(record)
