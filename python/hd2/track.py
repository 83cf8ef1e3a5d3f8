"""Trajectory tracking (paper Section 5.1) from Python: ``hd2.track(...)``."""

from __future__ import annotations

import os
from typing import Any, Callable, ClassVar, Mapping, Optional

from ._hd2 import TrackRun
from ._hd2 import track_native as _track_native
from .device import Device
from .results import F64, PathLike, Result, _plain_dict, _values_equal

__all__ = ["track", "TrackResult", "TrackSummary", "TrackWarning"]


class TrackWarning(Result):
    """A warning raised during a run."""

    t: float
    """Simulation time (s)."""
    message: str
    """What happened."""


class TrackSummary(Result):
    """The aggregates of a tracking run: the core's ``TrackSummary``, key for key
    ``hd2 track``'s summary.json."""

    _nested: ClassVar[Mapping[str, Callable[[Any], Any]]] = {"warnings": TrackWarning}
    controller: str
    """``admissible`` or ``paper``."""
    steps: int
    """Integration steps run."""
    interrupted: bool
    """The run was stopped before its end."""
    max_tracking_error: float
    """Largest ``|x_d − x|`` (m)."""
    final_tracking_error: float
    """``|x_d − x|`` at the end (m)."""
    max_tracking_error_second_half: float
    """Largest tracking error over the second half of the run (m)."""
    max_closure_error_midpoint: float
    """Largest distance between the arms' handle points (m)."""
    max_closure_error_axis_angle: float
    """Largest angle between the arms' handle axes (rad)."""
    max_closure_error_attachment: float
    """Largest change of the distance between the arms' attachments (m)."""
    min_condition: float
    """Smallest condition number met."""
    max_condition: float
    """Largest condition number met (None in JSON when singular)."""
    handle_length: float
    """The handle length (m), the reference of ``loop_opened``."""
    loop_opened: bool
    """The loop opened (a closure error past a fraction of the handle length)."""
    verdict: str
    """One sentence on the closure."""
    warnings: list[TrackWarning]
    """Every warning, in order."""
    wall_time_s: float
    """Wall-clock time (s)."""
    steps_per_second: float
    """Steps per wall-clock second."""


class TrackResult:
    """A finished run. Arrays have one row per record (the start pose, then every step)."""

    t: F64
    """Time (s), (n,)."""
    q: F64
    """Every joint, arm by arm (n, joints)."""
    x: F64
    """Arm A's handle point (n, 3), m."""
    x_desired: F64
    """The desired point (n, 3), m."""
    axis: F64
    """Arm A's handle axis (n, 3)."""
    tracking_error: F64
    """``|x_d − x|`` (n,), m."""
    closure_error: F64
    """(n, 3): mid-point mismatch (m), axis angle (rad), attachment distance change (m)."""
    condition: F64
    """Condition number of the controlled device Jacobian (n,)."""
    sigma_min: F64
    """Its smallest singular value (n,)."""
    sigma_max: F64
    """Its largest singular value (n,)."""
    summary: TrackSummary
    """The core's ``TrackSummary``: the numbers of ``hd2 track``'s summary.json."""
    warnings: list[tuple[float, str]]
    """``(t, message)`` of each warning."""
    joint_names: list[str]
    """``arm.joint`` labels of the columns of ``q``."""

    def __init__(self, native: TrackRun):
        self._native = native
        a = native.arrays()
        self.t, self.q, self.x, self.x_desired = a["t"], a["q"], a["x"], a["x_desired"]
        self.axis, self.tracking_error, self.closure_error = a["axis"], a["tracking_error"], a["closure_error"]
        self.condition, self.sigma_min, self.sigma_max = a["condition"], a["sigma_min"], a["sigma_max"]
        self.summary = TrackSummary(a["summary"])
        self.warnings = [(float(t), str(m)) for t, m in a["warnings"]]
        self.joint_names = list(a["joint_names"])

    def to_dict(self) -> dict[str, Any]:
        """Every array (as lists), the summary, warnings and joint names as plain Python values."""

        keys = ("t", "q", "x", "x_desired", "axis", "tracking_error", "closure_error", "condition",
                "sigma_min", "sigma_max", "summary", "warnings", "joint_names")
        return _plain_dict({k: getattr(self, k) for k in keys})

    def __eq__(self, other: object) -> bool:
        """Runs compare by their records (every array element for element, NaN equal to NaN,
        the summary, the warnings and the joint names)."""
        return isinstance(other, TrackResult) and _values_equal(self.to_dict(), other.to_dict())

    __hash__ = None  # type: ignore[assignment]

    def write_mcap(self, path: PathLike) -> None:
        """Writes the same MCAP log as ``hd2 track`` (Foxglove opens it)."""
        self._native.write_mcap(path)

    def __repr__(self) -> str:
        return f"TrackResult(steps={self.summary.steps}, loop_opened={self.summary.loop_opened})"


def track(
    device: Optional[Device] = None,
    trajectory: Any = None,
    controller: str = "admissible",
    integrator: str = "rk4",
    dt: float = 1e-3,
    gain: float = 10.0,
    project: Optional[bool] = None,
    duration: Optional[float] = None,
    scale: Optional[float] = None,
    max_memory: Optional[float] = None,
) -> TrackResult:
    """Runs the tracking simulation (the GIL is released while it runs).

    device: default the HD² preset. trajectory: None (the device file's ``track.trajectory``,
    else the paper's path), "paper" (the paper's path, ``scale`` m per unit, centred on the home
    handle point), "circle" (radius ``scale``, in the plane the device moves in or normal to its
    home handle axis), "hold", a CSV path, or an (m, 4) / (m, 7) array of
    ``t, x, y, z[, ax, ay, az]``. scale: None means the device file's ``track.scale``, else 0.05. controller: "admissible" or "paper" (Eq. 23 literally).
    integrator: "rk4" or "euler". project: Newton projection onto the closure manifold each
    step; None means on for "admissible" and off for "paper", as in ``hd2 track``.
    max_memory: GiB the run's records may take (every record is kept); by default 80 % of the
    machine's available memory. A run estimated above it raises ``MemoryError`` before it
    starts, naming the estimate and the limit.
    """
    dev = device if device is not None else Device.hd2()
    native = _track_native(
        dev._native, trajectory, controller, integrator, dt, gain, project, duration, scale, max_memory
    )
    return TrackResult(native)
