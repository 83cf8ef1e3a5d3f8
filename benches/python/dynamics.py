"""hd2's per-arm dynamics beside Pinocchio's, in one process (issue 26, "Benchmarks").

    python benches/python/dynamics.py [--quick]

The arm is the HD2's arm A with a physical inertia on every body; Pinocchio's model is built
from hd2's own URDF export (with ``<inertial>``). First the two are checked to agree (``rnea``,
``crba``, ``computeGeneralizedGravity`` to 1e-12 at random configurations), then each call is
timed (best of several ``timeit`` repeats) and printed beside the same run's baseline, hd2's
``arm.kinematics(q)`` (FK + Jacobian).
"""

from __future__ import annotations

import argparse
import timeit

import numpy as np
import pinocchio as pin

import hd2


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--quick", action="store_true")
    args = p.parse_args()
    number, repeat = (2000, 5) if args.quick else (20000, 7)
    rng = np.random.default_rng(1)
    arm = hd2.Device.hd2().arms[0]
    bodies = []
    for _ in arm.joint_names:
        m = 0.05 + 0.2 * rng.random()
        r, _ = np.linalg.qr(rng.standard_normal((3, 3)))
        bodies.append((m, 0.05 * rng.standard_normal(3), r @ np.diag(m * np.array([2e-4, 3e-4, 4e-4])) @ r.T))
    arm = arm.with_inertias(bodies)
    model = pin.buildModelFromXML(arm.to_urdf())
    data = model.createData()
    g = model.gravity.linear.copy()
    for _ in range(20):
        q, v, a = (rng.uniform(-1, 1, arm.dof) for _ in range(3))
        assert np.abs(arm.rnea(q, v, a, gravity=g) - pin.rnea(model, data, q, v, a)).max() < 1e-12
        m = pin.crba(model, data, q)
        assert np.abs(arm.mass_matrix(q) - (np.triu(m) + np.triu(m, 1).T)).max() < 1e-12
        assert np.abs(arm.gravity(q, gravity=g) - pin.computeGeneralizedGravity(model, data, q)).max() < 1e-12
    q, v, a = (rng.uniform(-1, 1, arm.dof) for _ in range(3))

    def best(f):
        return min(timeit.repeat(f, number=number, repeat=repeat)) / number * 1e6

    base = best(lambda: arm.kinematics(q))
    rows = [
        ("RNEA", best(lambda: arm.rnea(q, v, a, gravity=g)), best(lambda: pin.rnea(model, data, q, v, a))),
        ("mass matrix (CRBA)", best(lambda: arm.mass_matrix(q)), best(lambda: pin.crba(model, data, q))),
        ("gravity", best(lambda: arm.gravity(q, gravity=g)), best(lambda: pin.computeGeneralizedGravity(model, data, q))),
    ]
    print(f"baseline hd2 arm.kinematics(q): {base:.3f} us")
    print("| call | hd2 | Pinocchio | hd2 / Pinocchio | hd2 / baseline |")
    print("|---|---:|---:|---:|---:|")
    for name, h, pn in rows:
        print(f"| {name} | {h:.3f} us | {pn:.3f} us | {h / pn:.2f} | {h / base:.2f} |")


if __name__ == "__main__":
    main()
