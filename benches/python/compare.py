"""hd2 beside Pinocchio and the Robotics Toolbox for Python on one 6-joint modified-DH arm.

Run it through ``./scripts/bench`` (which makes the benchmark's own virtualenv, ``.venv-bench``,
with the peers pinned in ``benches/python/requirements.txt``), or directly with a Python that has
``hd2``, ``pin`` and ``roboticstoolbox-python``::

    python benches/python/compare.py [--json out/bench/compare.json] [--quick]

First it checks that the three libraries compute the same thing — the tip pose and the
Jacobian of the tip origin in base axes to 1e-10 at random configurations — with each library's
conventions mapped explicitly:

- **hd2**: ``Arm.from_dh(rows, convention="modified")``, rows ``(alpha_{i-1}, a_{i-1}, d_i,
  theta_i)``; ``kinematics(q, frame="aligned")`` returns ``(T, J)`` with ``J`` rows ``[w; v]``.
- **Robotics Toolbox**: a ``DHRobot`` of ``RevoluteMDH(alpha=alpha_{i-1}, a=a_{i-1}, d=d_i,
  offset=theta_i)`` links (Craig's convention, the same reading); ``jacob0`` has rows ``[v; w]``.
  Its ``DHRobot`` methods run in Python; the same robot as an ``ETS`` (``robot.ets()``: ``eval``
  and ``jacob0`` in its C extension) is timed too, as "rtb (ETS, C)".
- **Pinocchio**: the model built from hd2's own URDF export (``Arm.to_urdf()``), frame
  ``tip``; ``computeFrameJacobian(..., LOCAL_WORLD_ALIGNED)`` has rows ``[v; w]``. A URDF
  ``continuous`` joint is a unit complex number in Pinocchio (``nq = 2``: ``cos q, sin q``); the
  joint order of the chain is the URDF's, which is hd2's.

Then it times, in this one process: FK per call, FK + Jacobian per call, and FK + Jacobian over
a batch of configurations (each library's fastest public way to do many: hd2's
``kinematics_batch``, a Python loop for Pinocchio, which has no batch call, and for the Robotics
Toolbox ``fkine`` of an (m, n) array plus a loop of ``jacob0``). Times are the best of several
``timeit`` repeats; the table's ratios are each peer's time over hd2's in the same run.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import timeit
from typing import Any, Callable, Dict, List

import numpy as np

import hd2

#: The arm: a PUMA-like 6R in modified DH, (alpha_{i-1}, a_{i-1}, d_i, theta_i), metres and
#: radians. Every parameter kind is non-zero somewhere, so a mis-read convention shows.
MDH = np.array(
    [
        [0.0, 0.0, 0.10, 0.0],
        [-math.pi / 2, 0.05, 0.0, 0.2],
        [0.0, 0.43, 0.15, -0.3],
        [-math.pi / 2, 0.02, 0.43, 0.0],
        [math.pi / 2, 0.0, 0.0, 0.5],
        [-math.pi / 2, 0.0, 0.06, 0.0],
    ]
)

TOL = 1e-10


def hd2_arm() -> hd2.Arm:
    return hd2.Arm.from_dh(MDH, convention="modified", name="mdh6")


def rtb_robot() -> Any:
    import roboticstoolbox as rtb

    links = [rtb.RevoluteMDH(alpha=al, a=a, d=d, offset=th) for al, a, d, th in MDH]
    return rtb.DHRobot(links, name="mdh6")


class Pin:
    """Pinocchio on hd2's URDF export, with the explicit configuration mapping."""

    def __init__(self, urdf: str) -> None:
        import pinocchio as pin

        self.pin = pin
        self.model = pin.buildModelFromXML(urdf)
        self.data = self.model.createData()
        self.fid = self.model.getFrameId("tip")
        # Joint 0 is Pinocchio's universe; joints 1..n are the chain's, in URDF (= hd2) order.
        self.nqs = [self.model.joints[i].nq for i in range(1, self.model.njoints)]
        self.rf = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

    def q(self, q: np.ndarray) -> np.ndarray:
        out: List[float] = []
        for qi, nq in zip(q, self.nqs):
            out.extend([math.cos(qi), math.sin(qi)] if nq == 2 else [qi])
        return np.array(out)

    def forward(self, qp: np.ndarray) -> np.ndarray:
        self.pin.framesForwardKinematics(self.model, self.data, qp)
        return self.data.oMf[self.fid]

    def kinematics(self, qp: np.ndarray) -> Any:
        # The pair the issue measures: FK + frame Jacobian, then the frame's placement.
        j = self.pin.computeFrameJacobian(self.model, self.data, qp, self.fid, self.rf)
        self.pin.updateFramePlacement(self.model, self.data, self.fid)
        return self.data.oMf[self.fid], j


def swap_rows(j: np.ndarray) -> np.ndarray:
    """[v; w] rows to hd2's [w; v]."""
    return np.vstack([j[3:], j[:3]])


def check_agreement(arm: hd2.Arm, robot: Any, pn: Pin, rng: np.random.Generator) -> Dict[str, float]:
    worst = {k: 0.0 for k in ("rtb_pose", "rtb_jacobian", "rtb_ets_pose", "rtb_ets_jacobian",
                              "pin_pose", "pin_jacobian")}
    ets = robot.ets()
    for _ in range(50):
        q = rng.uniform(-math.pi, math.pi, 6)
        t, j = arm.kinematics(q)
        t_rtb = np.asarray(robot.fkine(q).A)
        j_rtb = swap_rows(np.asarray(robot.jacob0(q)))
        m, j_pin = pn.kinematics(pn.q(q))
        t_pin = np.asarray(m.homogeneous)
        j_pin = swap_rows(np.asarray(j_pin))
        worst["rtb_pose"] = max(worst["rtb_pose"], float(np.abs(t - t_rtb).max()))
        worst["rtb_jacobian"] = max(worst["rtb_jacobian"], float(np.abs(j - j_rtb).max()))
        t_ets = np.asarray(ets.eval(q))
        j_ets = swap_rows(np.asarray(ets.jacob0(q)))
        worst["rtb_ets_pose"] = max(worst["rtb_ets_pose"], float(np.abs(t - t_ets).max()))
        worst["rtb_ets_jacobian"] = max(worst["rtb_ets_jacobian"], float(np.abs(j - j_ets).max()))
        worst["pin_pose"] = max(worst["pin_pose"], float(np.abs(t - t_pin).max()))
        worst["pin_jacobian"] = max(worst["pin_jacobian"], float(np.abs(j - j_pin).max()))
    bad = {k: v for k, v in worst.items() if not v <= TOL}
    if bad:
        raise SystemExit(f"the libraries disagree beyond {TOL:g}: {bad}")
    return worst


def best(fn: Callable[[], Any], number: int, repeat: int) -> float:
    """Best time of one call of ``fn`` over ``repeat`` runs of ``number`` calls, seconds."""
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number


def main(argv: List[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default="out/bench/compare.json", help="where to save the table")
    ap.add_argument("--quick", action="store_true", help="fewer repeats (a smoke run)")
    args = ap.parse_args(argv)
    number, repeat, batch = (2000, 3, 2000) if args.quick else (20000, 7, 20000)

    import pinocchio as pin
    import roboticstoolbox as rtb

    rng = np.random.default_rng(7)
    arm, robot, pn = hd2_arm(), rtb_robot(), None
    pn = Pin(arm.to_urdf())
    worst = check_agreement(arm, robot, pn, rng)

    q = rng.uniform(-math.pi, math.pi, 6)
    qp = pn.q(q)
    Q = rng.uniform(-math.pi, math.pi, (batch, 6))
    QP = np.array([pn.q(row) for row in Q])
    out = (np.empty((4, 4)), np.empty((6, 6)))

    def pin_batch() -> None:
        for row in QP:
            pn.kinematics(row)

    def rtb_batch() -> None:
        robot.fkine(Q)
        for row in Q:
            robot.jacob0(row)

    ets = robot.ets()

    def ets_batch() -> None:
        for row in Q:
            ets.eval(row)
            ets.jacob0(row)

    rows: Dict[str, Dict[str, float]] = {
        "FK per call": {
            "hd2": best(lambda: arm.forward(q), number, repeat),
            "pin": best(lambda: pn.forward(qp), number, repeat),
            "rtb": best(lambda: robot.fkine(q), number // 4, repeat),
            "rtb (ETS, C)": best(lambda: ets.eval(q), number // 4, repeat),
        },
        "FK + J per call": {
            "hd2": best(lambda: arm.kinematics(q), number, repeat),
            "hd2 (out=)": best(lambda: arm.kinematics(q, out=out), number, repeat),
            "hd2 forward + jacobian": best(
                lambda: (arm.forward(q), arm.jacobian(q)), number, repeat
            ),
            "pin": best(lambda: pn.kinematics(qp), number, repeat),
            "rtb": best(lambda: (robot.fkine(q), robot.jacob0(q)), number // 4, repeat),
            "rtb (ETS, C)": best(lambda: (ets.eval(q), ets.jacob0(q)), number // 4, repeat),
        },
        "FK + J per pose, batch": {
            "hd2": best(lambda: arm.kinematics_batch(Q), 5, repeat) / batch,
            "pin": best(pin_batch, 1, max(3, repeat // 2)) / batch,
            "rtb": best(rtb_batch, 1, 3) / batch,
            "rtb (ETS, C)": best(ets_batch, 1, 3) / batch,
        },
    }
    table = []
    print(f"agreement (max |difference|): {json.dumps({k: float(f'{v:.1e}') for k, v in worst.items()})}")
    print(f"{'operation':<24} {'library':<24} {'time':>10} {'÷ hd2':>8}")
    for op, libs in rows.items():
        base = libs["hd2"]
        for lib, t in libs.items():
            ratio = t / base
            table.append({"operation": op, "library": lib, "seconds": t, "ratio_to_hd2": ratio})
            print(f"{op:<24} {lib:<24} {t * 1e6:>8.3f} µs {ratio:>8.2f}")
    batch_rate = 1.0 / rows["FK + J per pose, batch"]["hd2"]
    print(f"hd2 kinematics_batch: {batch_rate / 1e6:.2f} M FK + J per second (one core)")
    result = {
        "machine": {
            "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(),
            "python": sys.version.split()[0],
        },
        "versions": {
            "hd2": getattr(hd2, "__version__", "?"),
            "pin": pin.__version__,
            "roboticstoolbox": rtb.__version__,
            "numpy": np.__version__,
        },
        "agreement": worst,
        "tolerance": TOL,
        "batch_fk_j_per_second": batch_rate,
        "rows": table,
    }
    os.makedirs(os.path.dirname(args.json) or ".", exist_ok=True)
    with open(args.json, "w", encoding="utf-8") as f:
        json.dump(result, f, indent=2)
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
