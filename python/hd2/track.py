"""Trajectory tracking (paper Section 5.1) from Python: ``hd2.track(...)``."""

from __future__ import annotations

from typing import Any, Optional

from ._hd2 import track_native as _track_native
from .device import Device

__all__ = ["track", "TrackResult"]


class TrackResult:
    """A finished run. Arrays have one row per record (the start pose, then every step):
    ``t`` (n,), ``q`` (n, joints), ``x``, ``x_desired``, ``axis`` (n, 3), ``tracking_error`` (n,),
    ``closure_error`` (n, 3: mid-point mismatch m, axis angle rad, attachment distance change m),
    ``condition``, ``sigma_min``, ``sigma_max`` (n,); ``summary`` (dict, the numbers of
    ``hd2 track``'s summary.json), ``warnings`` ([(t, message)]), ``joint_names``."""

    def __init__(self, native):
        self._native = native
        self.__dict__.update(native.arrays())

    def write_mcap(self, path: str) -> None:
        """Writes the same MCAP log as ``hd2 track`` (Foxglove opens it)."""
        self._native.write_mcap(str(path))

    def __repr__(self) -> str:
        return f"TrackResult(steps={self.summary['steps']}, loop_opened={self.summary['loop_opened']})"


def track(
    device: Optional[Device] = None,
    trajectory: Any = None,
    controller: str = "admissible",
    integrator: str = "rk4",
    dt: float = 1e-3,
    gain: float = 10.0,
    project: Optional[bool] = None,
    duration: Optional[float] = None,
    scale: float = 0.05,
) -> TrackResult:
    """Runs the tracking simulation (the GIL is released while it runs).

    device: default the HD² preset. trajectory: None / "paper" (the paper's path, ``scale`` m
    per unit, centred on the home handle point), "hold", a CSV path, or an (m, 4) / (m, 7) array
    of ``t, x, y, z[, ax, ay, az]``. controller: "admissible" or "paper" (Eq. 23 literally).
    integrator: "rk4" or "euler". project: Newton projection onto the closure manifold each
    step; None means on for "admissible" and off for "paper", as in ``hd2 track``.
    """
    dev = device if device is not None else Device.hd2()
    native = _track_native(dev._native, trajectory, controller, integrator, dt, gain, project, duration, scale)
    return TrackResult(native)
