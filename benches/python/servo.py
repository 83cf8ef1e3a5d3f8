"""The Python servo step (issue 12) beside one arm's ``kinematics`` call, timed with ``timeit``
in one process, on consistent encoder readings (the device's IK around a 3 cm circle, 942
cycles a lap: 0.2 mm per cycle, 0.2 m/s at 1 kHz).

    python benches/python/servo.py [--json out/bench/servo_python.json]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import timeit

import numpy as np

import hd2


def lap(dev: hd2.Device, n: int = 942) -> list[np.ndarray]:
    home = dev.home
    assert home is not None
    h = dev.handle_pose(0, home[0])
    c, axis = h[:3, 3], h[:3, 2]
    guess = home
    out = []
    for i in range(n):
        t = 2 * math.pi * i / n
        st = dev.inverse(c + 0.03 * np.array([math.cos(t) - 1, math.sin(t), 0.0]), axis, guess=guess)
        guess = st.q
        out.append(np.concatenate([np.asarray(qk)[arm.active] for arm, qk in zip(dev.arms, st.q)]))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default="out/bench/servo_python.json")
    args = ap.parse_args()
    dev = hd2.Device.hd2()
    readings = lap(dev)
    servo = hd2.Servo(dev)
    w = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0])
    out = (np.zeros((4, 4)), np.zeros(6))
    k = [0]

    def step() -> None:
        k[0] = (k[0] + 1) % len(readings)
        servo.step(readings[k[0]], w, out=out)

    arm = dev.arms[0]
    q = np.asarray(dev.home[0]) if dev.home is not None else np.zeros(arm.dof)
    kout = (np.zeros((4, 4)), np.zeros((6, arm.dof)))
    number, repeat = 20000, 7
    t_step = min(timeit.repeat(step, number=number, repeat=repeat)) / number
    t_arm = min(timeit.repeat(lambda: arm.kinematics(q, out=kout), number=number, repeat=repeat)) / number
    print(f"Servo.step (out=)        {t_step * 1e6:8.3f} µs")
    print(f"arm.kinematics (out=)    {t_arm * 1e6:8.3f} µs   step ÷ kinematics {t_step / t_arm:.2f}")
    os.makedirs(os.path.dirname(args.json) or ".", exist_ok=True)
    with open(args.json, "w", encoding="utf-8") as f:
        json.dump({"servo_step_s": t_step, "arm_kinematics_s": t_arm, "ratio": t_step / t_arm}, f, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
