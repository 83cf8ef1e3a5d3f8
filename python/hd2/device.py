"""In-parallel devices: ``hd2.Device`` wraps the native device and turns its results into the
typed objects of ``hd2.results`` (attributes, numpy arrays), named like ``hd2 analyze --json``."""

from __future__ import annotations

import os
import warnings
from typing import Any, Mapping, Optional, Sequence

import numpy as np
import numpy.typing as npt

from ._hd2 import CLOSURE_TOLERANCE as _CLOSURE_TOLERANCE
from ._hd2 import Arm, Error
from ._hd2 import Device as _NativeDevice
from .results import (F64, Analysis, ArmAnalysis, AssemblyMode, ClassCounts, DependentTwist, Mobility,
                      OrientationSummary, OrientationWorkspace, PathLike, Result, Sensitivity, SingularValues,
                      State, TiltResult, ToleranceWorkspace, DynamicsWorkspace, WorkspaceResult, WorkspaceSummary, _plain)

__all__ = [
    "Device",
    "OpenLoopWarning",
    # Re-exported from hd2.results, where they live.
    "Result",
    "Analysis",
    "ArmAnalysis",
    "SingularValues",
    "Mobility",
    "DependentTwist",
    "State",
    "AssemblyMode",
    "Sensitivity",
    "WorkspaceResult",
    "ToleranceWorkspace",
    "DynamicsWorkspace",
    "OrientationWorkspace",
    "WorkspaceSummary",
    "OrientationSummary",
    "TiltResult",
    "ClassCounts",
    "F64",
    "PathLike",
]


def _dir(base_dir: Optional[PathLike]) -> str:
    """The folder relative paths resolve against (default: the current one)."""
    return "." if base_dir is None else os.fspath(base_dir)


class OpenLoopWarning(UserWarning):
    """A velocity or static quantity was asked for at a configuration whose loop is open (the
    arms' handle frames differ by more than ``CLOSURE_TOLERANCE``): the result assumes a closed
    loop and describes no physical configuration. Pass ``allow_open=True`` to silence it."""


def _warn_if_open(device: "Device", q: Sequence[npt.ArrayLike], allow_open: bool, what: str,
                  residual: Optional[float] = None) -> None:
    if allow_open:
        return
    r = device._native.closure_residual(q) if residual is None else residual
    if r > _CLOSURE_TOLERANCE:
        warnings.warn(
            f"hd2: {what} at an open loop (closure residual {r:.3e} > {_CLOSURE_TOLERANCE:g}): the "
            "result assumes closure; assemble() or inverse() give a closed configuration "
            "(allow_open=True silences this)",
            OpenLoopWarning,
            stacklevel=3,
        )


class Device:
    """An in-parallel device: several arms holding one handle.

    Build with ``Device.hd2()`` (the built-in Quanser HD² preset) or ``Device.from_toml(path)``.
    Joint configurations are lists of per-arm joint vectors; active vectors follow
    ``active_names``. Twists are ``[ω; v]``, wrenches ``[m; f]``.
    """

    def __init__(self, native: _NativeDevice):
        self._native = native

    @staticmethod
    def hd2(**dimensions: float) -> "Device":
        """The Quanser HD² preset (assumptions in ``info()["notes"]``); keyword arguments
        ``l1, l2, l3, l6, l7, spacing`` (m) change its dimensions (the home pose is re-solved)."""
        if dimensions:
            unknown = sorted(set(dimensions) - {"l1", "l2", "l3", "l6", "l7", "spacing"})
            if unknown:
                raise Error(f"unknown HD² dimension(s) {unknown}: use l1, l2, l3, l6, l7, spacing")
            return Device(_NativeDevice.hd2_with(**dimensions))
        return Device(_NativeDevice.hd2())

    @staticmethod
    def from_toml(path: PathLike) -> "Device":
        """A device file (see examples/hd2.toml); hd2.Error names file, line and key;
        FileNotFoundError if it does not exist."""
        return Device(_NativeDevice.from_toml(path))

    @staticmethod
    def from_toml_text(text: str, base_dir: Optional[PathLike] = None) -> "Device":
        """A device from the text of a device file; relative ``urdf`` paths resolve against
        ``base_dir`` (default: the current folder). Errors name the line and key."""
        return Device(_NativeDevice.from_toml_text(text, "<text>", _dir(base_dir)))

    @staticmethod
    def from_dict(d: Mapping[str, Any], base_dir: Optional[PathLike] = None) -> "Device":
        """A device from a dict with the device file's structure (``examples/hd2.toml``'s keys;
        numpy arrays are fine): ``{"name": ..., "nominal": {...}, "arms": [{"name": "A",
        "joints": [{"alpha": ..., "a": ..., "d": ..., "theta": ...}, ...]}, ...]}``."""
        if not isinstance(d, Mapping):
            raise Error("d: expected a dict (the device file's top level)")
        return Device(_NativeDevice.from_dict(_plain(dict(d)), _dir(base_dir)))

    @staticmethod
    def from_arms(arms: Sequence[Arm], bases: Optional[Sequence[npt.ArrayLike]] = None,
                  handles: Optional[Sequence[npt.ArrayLike]] = None,
                  home: Optional[Sequence[npt.ArrayLike]] = None, name: str = "device",
                  length_scale: Optional[float] = None) -> "Device":
        """A device from ``hd2.Arm`` objects: ``bases[k]`` places arm ``k`` in the world and
        ``handles[k]`` the handle frame on its tip (4×4 each, default identity); ``home``, per-arm
        joint vectors that close the loop (e.g. ``Device.inverse(...).q`` of a first build),
        becomes the home configuration. Pickles and ``to_toml()``s like any device."""
        return Device(_NativeDevice.from_arms(list(arms), bases, handles, home, name, length_scale))

    def to_toml(self) -> str:
        """The device as a device file (TOML) that reads back to the same model, bit for bit
        (``Device.from_toml_text(dev.to_toml())``)."""
        return self._native.to_toml()

    def to_urdf(self) -> str:
        """The whole device as one URDF document: every arm at its base, the handle, the loop
        closure as ``<hd2_closure type="weld">`` elements, a ``<transmission>`` per motor;
        ``revolute`` joints, so Pinocchio's ``nq`` is the number of joints. Same as
        ``hd2 export --format urdf``."""
        return self._native.to_urdf()

    def to_mjcf(self) -> str:
        """The whole device as a MuJoCo MJCF document: the same tree, the closure as ``weld``
        equality constraints, mimic joints as joint equalities, a ``motor`` per active joint,
        the home as keyframe ``home`` (``mujoco.mj_resetDataKeyframe(m, d, 0)``). Same as
        ``hd2 export --format mjcf``."""
        return self._native.to_mjcf()

    def mjcf_qpos(self, q: Sequence[npt.ArrayLike]) -> F64:
        """MuJoCo's ``qpos`` on :meth:`to_mjcf`'s model for the per-arm joint vectors ``q``
        (a mimic joint's value from its master, a ball joint's quaternion ``(w, x, y, z)``)."""
        return self._native.mjcf_qpos(q)

    @property
    def name(self) -> str:
        """The device's name."""
        return self._native.name

    @property
    def arms(self) -> list[Arm]:
        """The arms as ``hd2.Arm`` objects (each in its own base frame)."""
        return self._native.arms()

    @property
    def base_poses(self) -> list[F64]:
        """Per arm ``world_from_base`` (4×4)."""
        return self._native.base_poses()

    @property
    def handle_poses(self) -> list[F64]:
        """Per arm ``tip_from_handle`` (4×4): the handle frame seen from the arm's tip frame
        (identity for the HD² preset, whose tip frames are the handle frame)."""
        return self._native.handle_poses()

    @property
    def active_names(self) -> list[str]:
        """Active joint labels ``arm.joint``, in active order."""
        return self._native.active_names

    @property
    def passive_names(self) -> list[str]:
        """Kept passive joint labels, in passive order."""
        return self._native.passive_names

    @property
    def length_scale(self) -> float:
        """Length scale (m) of the dimensionless singular values."""
        return self._native.length_scale

    @property
    def home(self) -> list[F64]:
        """Per-arm home configuration. Raises ``hd2.Error`` when the device has none (a device
        built ``from_arms`` without ``home``, or a file without ``[home]``); ``has_home`` tells
        beforehand."""
        home = self._native.home()
        if home is None:
            raise Error(f"device {self.name!r} has no home configuration: give one (from_arms(home=…), "
                        "a [home] table) or use assemble()/inverse()")
        return home

    @property
    def has_home(self) -> bool:
        """Whether the device has a home configuration (``home`` raises ``hd2.Error`` when not)."""
        return self._native.home() is not None

    def info(self) -> dict[str, Any]:
        """Name, arms, orders, dependent twists, assumptions and the mobility report at home."""
        return self._native.info()

    def analyze(self, q: Sequence[npt.ArrayLike], allow_open: bool = False) -> Analysis:
        """Jacobians, elimination, singular values and class at ``q`` (per-arm vectors). An open
        loop (see ``closure_residual``) warns with ``OpenLoopWarning`` unless ``allow_open``."""
        a = Analysis(self._native.analyze(q))
        _warn_if_open(self, q, allow_open, "analyze()", a.closure_residual)
        return a

    def assemble(self, active: npt.ArrayLike, guess: Optional[Sequence[npt.ArrayLike]] = None,
                 float_active: bool = True, max_floated_motion: float = 0.05) -> State:
        """Closed-chain forward kinematics from the active angles. With ``float_active`` the
        actives coupled to the loop move by the smallest correction that makes the set
        compatible (each one's share in ``floated``; independent encoder errors make it the
        likeliest, and it depends on the readings only, not on the start); otherwise a
        least-squares fit reports the residual. The correction (the 2-norm of the moves) never
        exceeds ``max_floated_motion`` (rad, or m over the length scale; default 0.05): past it
        (inconsistent readings, or a start on another assembly branch) an ``hd2.Error`` names
        the motor that would move most and the moves; ``float("inf")`` accepts any."""
        return State(self._native.assemble(active, guess, float_active, max_floated_motion))

    def inverse(self, point: Any, axis: Optional[npt.ArrayLike] = None, spin: float = 0.0,
                guess: Optional[Sequence[npt.ArrayLike]] = None, *,
                quaternion: Optional[npt.ArrayLike] = None) -> State:
        """Inverse kinematics of every arm for a handle pose, given as any of:

        - ``point`` (3,), ``axis`` (3,) = the handle frame's z axis, and ``spin`` about it;
        - ``point`` a (4, 4) pose of the handle frame in the world;
        - ``point`` a pair ``(R, p)``: rotation (3, 3) and point (3,);
        - ``point`` (3,) and ``quaternion=[x, y, z, w]`` (unit, scalar last, as SciPy and
          Pinocchio's XYZQUAT write it).

        The solution's ``handle_pose`` is that frame (the spin read off the rotation)."""
        if axis is not None:
            if quaternion is not None:
                raise Error("give `axis` (and `spin`) or `quaternion`, not both")
            return State(self._native.inverse(point, axis, spin, guess))
        if spin != 0.0:
            raise Error("spin: goes with `axis`; a pose's rotation sets the spin itself")
        if quaternion is not None:
            return State(self._native.inverse_pose(point, guess, quaternion))
        if isinstance(point, (tuple, list)) and len(point) == 2:
            r, p = (np.asarray(x, dtype=float) for x in point)
            if r.shape != (3, 3) or p.shape != (3,):
                raise Error(f"pose: (R, p) needs R (3, 3) and p (3,), got {r.shape} and {p.shape}")
            pose = np.eye(4)
            pose[:3, :3], pose[:3, 3] = r, p
            return State(self._native.inverse_pose(pose, guess))
        if np.shape(point) == (3,):
            task = self._native.task()
            if task is not None and task["point_only"]:
                return State(self._native.inverse_point(point, guess))
            controls = f"it controls {task['description']}" if task else "without a home its task is unknown"
            raise Error(f"axis: a point alone is not a pose for this device ({controls}); give its `axis` "
                        "(and `spin`), a quaternion, or a (4, 4) pose / (R, p) instead of the point, "
                        "or call inverse_point() for any closed configuration with the handle there")
        return State(self._native.inverse_pose(point, guess))

    def inverse_point(self, point: npt.ArrayLike, guess: Optional[Sequence[npt.ArrayLike]] = None) -> State:
        """Inverse kinematics of the handle point alone: for a device whose task is a point
        (``task()["point_only"]``: a translational delta, a planar five-bar) the handle's
        orientation follows the mechanism. Gauss–Newton on every joint at once from ``guess``
        (default home); a point out of reach or off the device's plane raises
        ``UnreachableError``. On other devices it returns some closed configuration with the
        handle point there."""
        return State(self._native.inverse_point(point, guess))

    def assemble_all(self, active: npt.ArrayLike, starts: int = 3000, seed: int = 0) -> list[AssemblyMode]:
        """Every assembly mode the search finds for the motor values ``active``: Newton on the
        loop closure with the motors held from ``starts`` starting configurations (home, then
        random passive joints from ``seed``), one mode per distinct handle pose, ordered by
        handle x, y, z. Each mode is a ``State`` with its ``classification`` and ``hits`` (how
        many starts reached it). A search, not a proof: more starts find modes with smaller
        basins. All 40 real postures of Dietmaier's Gough–Stewart platform
        (``examples/gough_stewart.toml``) with the defaults."""
        found = self._native.assemble_all(active, starts, seed)
        return [AssemblyMode(m) for m in found["modes"]]

    def task(self) -> Optional[dict[str, Any]]:
        """The handle directions the device controls at home: ``controlled`` (count),
        ``translations`` (how many are translations of the handle point), ``normal`` (the plane's
        normal for a planar device), ``point_only`` (its inverse kinematics take a point) and a
        ``description`` ("position (3 directions)"); None without a home."""
        return self._native.task()

    def torques(self, q: Sequence[npt.ArrayLike], wrench: npt.ArrayLike, squeeze: float = 0.0,
                allow_open: bool = False) -> F64:
        """Motor torques (active order) rendering ``wrench`` ``[m; f]`` at the handle point
        (world axes), plus ``squeeze`` along the internal wrench. The part outside the directions
        the device controls (the HD²: the moment about the handle axis; a delta or a five-bar:
        every moment, and a five-bar's force off its plane) cannot be rendered: it is dropped with
        a ``RuntimeWarning`` naming it. An open loop warns with ``OpenLoopWarning`` unless
        ``allow_open``."""
        tau, dropped = self._native.torques(q, wrench, squeeze)
        _warn_if_open(self, q, allow_open, "torques()")
        size = float(np.max(np.abs(np.asarray(wrench, dtype=float))))
        if np.max(np.abs(dropped)) > 1e-12 * max(size, 1.0):
            warnings.warn(
                f"hd2: the wrench part {np.round(dropped, 9).tolist()} (outside the directions "
                f"the device controls: {(self.task() or {}).get('description', 'unknown')}) cannot "
                "be rendered and was dropped",
                RuntimeWarning,
                stacklevel=2,
            )
        return tau

    def gravity(self, q: Sequence[npt.ArrayLike], gravity: Optional[npt.ArrayLike] = None,
                allow_open: bool = False) -> F64:
        """Motor torques (active order) that hold the device still at ``q`` against ``gravity``
        (world axes, m/s²; default ``(0, 0, -9.80665)``), from the arms' bodies and rotors: the
        smallest torques whose work on every admissible motion is the potential energy's change
        (a squeeze may be added). Gravity's torque on the idle motion, which no motor holds (the
        HD²'s handle spin, when the bodies it turns are off its axis), is warned about with a
        ``RuntimeWarning``. An open loop warns with ``OpenLoopWarning`` unless ``allow_open``."""
        tau, idle = self._native.gravity(q, gravity)
        _warn_if_open(self, q, allow_open, "gravity()")
        if abs(idle) > 1e-12 * max(float(np.max(np.abs(tau), initial=0.0)), 1.0):
            warnings.warn(
                f"hd2: gravity turns the device along its idle motion with {idle:.6g} N·m "
                "(the handle spin: no motor holds it; the hand must)",
                RuntimeWarning,
                stacklevel=2,
            )
        return tau

    def mass_matrix(self, q: Sequence[npt.ArrayLike], allow_open: bool = False) -> F64:
        """The closed chain's mass matrix on the admissible coordinates ``u`` (motor rates
        ``N u``, ``N = analyze(q).admissible_basis``): every arm's joint-space mass matrix
        projected on the admissible motions, ``Wᵀ M W``; ``½ uᵀ M_a u`` is the kinetic energy.
        An open loop warns with ``OpenLoopWarning`` unless ``allow_open``."""
        m = self._native.mass_matrix(q)
        _warn_if_open(self, q, allow_open, "mass_matrix()")
        return m

    def forward_dynamics(self, q: Sequence[npt.ArrayLike], v: Sequence[npt.ArrayLike],
                         torques: npt.ArrayLike, gravity: Optional[npt.ArrayLike] = None) -> F64:
        """The closed chain's joint accelerations (concatenated, arm by arm) at the closed
        configuration ``q`` with rates ``v`` (per arm, like ``q``), under the motor torques
        (active order) and ``gravity`` (world axes, m/s²; default ``(0, 0, -9.80665)``): each
        arm's tree dynamics ``M q̈ + h = τ`` with the loop held (the constraint's derivative
        ``J_c q̈ = −J̇_c q̇``), solved on the null space of the loop's constraint Jacobian, so every
        free motion is kept (the HD²'s handle spin included). Raises ``hd2.Error`` where a free
        motion moves no mass (give its bodies inertias)."""
        return self._native.forward_dynamics(q, v, np.asarray(torques, dtype=float), gravity)

    def closing_rates(self, q: Sequence[npt.ArrayLike], v: Sequence[npt.ArrayLike]) -> F64:
        """The joint rates nearest ``v`` (per arm) that keep the loop closed at ``q`` (the
        minimum-norm correction; concatenated): a valid start for :meth:`simulate`."""
        return self._native.closing_rates(q, v)

    def simulate(self, q: Sequence[npt.ArrayLike], v: Optional[Sequence[npt.ArrayLike]] = None,
                 torques: Optional[npt.ArrayLike] = None, duration: float = 1.0, dt: float = 1e-3,
                 gravity: Optional[npt.ArrayLike] = None,
                 compensate_gravity: bool = False) -> dict[str, Any]:
        """Simulates the closed chain from the closed configuration ``q`` with rates ``v``
        (per arm; default at rest; they must keep the loop closed: see :meth:`closing_rates`)
        for ``duration`` seconds by fixed-step RK4 (``dt``), projecting every step back onto the
        loop (closure ≤ 1e-12). ``torques``: the motor torques (active order), one row held
        throughout or one row per step (``(round(duration / dt), n_active)``), default zero;
        ``compensate_gravity`` adds :meth:`gravity`'s torques, recomputed each step and held over
        it as a servo cycle does. ``gravity`` defaults to ``(0, 0, -9.80665)``.

        Returns a dict of arrays, row 0 the start: ``"t"`` (s), ``"q"`` and ``"v"`` (steps + 1,
        n; concatenated), ``"handle"`` (steps + 1, 4, 4; arm 0's view), ``"kinetic"`` and
        ``"potential"`` (J), ``"closure"`` (rad, m) and ``"torques"`` (steps, n_active: what was
        applied, the compensation included). At most 10⁶ steps (``hd2 simulate`` streams longer
        runs to a log)."""
        tq = None if torques is None else np.asarray(torques, dtype=float)
        return self._native.simulate(q, v, tq, duration, dt, gravity, compensate_gravity)

    def apparent_inertia(self, q: Sequence[npt.ArrayLike], allow_open: bool = False) -> dict[str, Any]:
        """The inertia a hand feels at the handle: ``"matrix"`` ``Λ = (D M_a⁻¹ Dᵀ)⁻¹`` on the
        controlled directions (coordinates in ``"basis"`` ``B_c``, 6 × n_controlled; ``½ t_cᵀ Λ
        t_c`` is the kinetic energy at controlled handle twist ``t_c``), ``"mobility"`` (6 × 6:
        the handle's twist acceleration ``[α; a]`` per wrench ``[m; f]`` from rest, the idle
        motion held), and ``"mass_min"``/``"mass_max"`` (kg), the translational apparent mass's
        extremes. An open loop warns with ``OpenLoopWarning`` unless ``allow_open``."""
        out = self._native.apparent_inertia(q)
        _warn_if_open(self, q, allow_open, "apparent_inertia()")
        return out

    def force_capability(self, q: Sequence[npt.ArrayLike], torque_limits: Optional[npt.ArrayLike] = None,
                         allow_open: bool = False) -> dict[str, Any]:
        """Which handle forces (no moment, world axes) the motors' torque limits render at ``q``:
        ``"isotropic"`` (N, the largest force in every direction: the force polytope's inscribed
        radius) with its ``"isotropic_direction"`` and ``"limiting_motor"``, ``"max"`` (N, the
        farthest vertex) with ``"max_direction"``, and ``"squeeze"`` (whether the internal
        squeeze shares the load: exact with one internal wrench, as on the HD²; otherwise the
        minimum-norm torques' polytope, a lower bound). ``torque_limits``: one per motor (N·m,
        or N for a prismatic motor); default the motors' effort limits from the device file or
        URDF. An open loop warns with ``OpenLoopWarning`` unless ``allow_open``."""
        out = self._native.force_capability(q, torque_limits)
        _warn_if_open(self, q, allow_open, "force_capability()")
        return out

    def wrench(self, q: Sequence[npt.ArrayLike], torques: npt.ArrayLike, allow_open: bool = False) -> F64:
        """The handle wrench ``[m; f]`` (controlled part) that motor ``torques`` produce (an open
        loop warns unless ``allow_open``)."""
        w, _squeeze = self._native.wrench(q, torques)
        _warn_if_open(self, q, allow_open, "wrench()")
        return w

    def squeeze(self, q: Sequence[npt.ArrayLike], torques: npt.ArrayLike, allow_open: bool = False) -> float:
        """The internal squeeze (along the internal wrench) in motor ``torques`` (an open loop
        warns unless ``allow_open``)."""
        s: float = self._native.wrench(q, torques)[1]
        _warn_if_open(self, q, allow_open, "squeeze()")
        return s

    @property
    def parameter_names(self) -> list[str]:
        """Every geometric parameter: ``"<arm>.row<i>.<alpha|a|d|theta>"``, ``"<arm>.base.<x|y|z|rx|ry|rz>"``."""
        return self._native.parameter_names()

    def sensitivity(self, q: Sequence[npt.ArrayLike], measures: bool = True, step: float = 1e-5,
                    allow_open: bool = False) -> Sensitivity:
        """Design sensitivities at the closed configuration ``q`` (per-arm vectors): the handle
        twist per geometric parameter (exact, from the twist machinery) and, with ``measures``,
        the derivatives of the device σ_min and condition number (central differences of
        re-assembled devices, relative step ``step``). Returns a ``Sensitivity``. An open loop
        warns with ``OpenLoopWarning`` unless ``allow_open``."""
        _warn_if_open(self, q, allow_open, "sensitivity()")
        return Sensitivity(self, self._native.sensitivity(q, measures, step))

    def tolerance_workspace(self, lo: npt.ArrayLike, hi: npt.ArrayLike, resolution: float,
                            axes: Optional[Sequence[npt.ArrayLike]] = None, length: float = 1e-4,
                            angle: float = 1e-3,
                            overrides: Optional[Mapping[str, float]] = None,
                            max_memory: Optional[float] = None) -> ToleranceWorkspace:
        """The first-order tolerance bound over the grid ``lo``..``hi`` × ``axes`` (all cores, GIL
        released): ``table`` (poses × 9, ``columns``: x, y, z, ax, ay, az, reachable,
        position_bound m, orientation_bound rad — the layout of ``hd2 sensitivity --workspace``).
        Refused before it runs when it would take more than ``max_memory`` GiB (default: 80 % of
        the available memory)."""
        dirs = self._default_axes(axes)
        tol = self._native.resolve_tolerances(float(length), float(angle), list((overrides or {}).items()))
        return ToleranceWorkspace(self._native.tolerance_workspace(lo, hi, resolution, dirs, np.asarray(tol),
                                                                   max_memory))

    def dynamics_workspace(self, lo: npt.ArrayLike, hi: npt.ArrayLike, resolution: float,
                           axis: Optional[npt.ArrayLike] = None,
                           measures: Sequence[str] = ("apparent_mass", "force"),
                           torque_limits: Optional[npt.ArrayLike] = None,
                           max_memory: Optional[float] = None) -> DynamicsWorkspace:
        """The handle's apparent mass (:meth:`apparent_inertia`: needs the arms' bodies) and the
        force capability (:meth:`force_capability`: needs a torque limit per motor, default the
        motors' effort limits) at every point of the grid ``lo``..``hi`` along the handle
        ``axis`` (default: the home axis), at the configuration :meth:`workspace` finds there
        (all cores, GIL released): the layout of ``hd2 workspace --measures``' dynamics table.
        ``measures``: any of ``"apparent_mass"``, ``"force"``."""
        known = {"apparent_mass", "force"}
        if isinstance(measures, str) or not set(measures) <= known or not measures:
            raise Error(f"measures: expected a non-empty list of {sorted(known)}, got {measures!r}")
        a = self._default_axes(None if axis is None else [axis])[0]
        tl = None if torque_limits is None else np.asarray(torque_limits, dtype=float)
        return DynamicsWorkspace(self._native.dynamics_workspace(
            lo, hi, resolution, a, "apparent_mass" in measures, "force" in measures, tl, max_memory))

    def orientation_workspace(self, point: npt.ArrayLike, axis: Optional[npt.ArrayLike] = None,
                              tilt: float = 0.5, count: int = 50) -> OrientationWorkspace:
        """Which handle tilts are reachable at ``point`` (m): ``count`` axes spread evenly over the
        cone of half-angle ``tilt`` (rad) around ``axis`` (default: the home handle axis), each
        solved from home. Returns ``axes`` (count × 3), ``table`` (count × 16, ``columns`` as
        ``workspace``) and ``tilt`` (each axis's angle from ``axis``, rad)."""
        a = self._default_axes(None if axis is None else [axis])[0]
        if not (np.isfinite(tilt) and 0 <= tilt <= np.pi) or int(count) < 1:
            raise Error(f"tilt must be in [0, π] and count ≥ 1, got {tilt}, {count}")
        fields = self._native.orientation_workspace(point, a, float(tilt), int(count))
        return OrientationWorkspace(fields)

    def _default_axes(self, axes: Optional[Sequence[npt.ArrayLike]]) -> F64:
        """The given handle axes as an (m, 3) array, or the home handle axis."""
        if axes is None:
            if not self.has_home:
                raise Error("axes: the device has no home configuration; give the axes")
            home = self.home
            return np.asarray([self.handle_pose(0, home[0])[:3, 2]], dtype=float)
        return np.asarray(axes, dtype=float)

    def workspace(self, lo: npt.ArrayLike, hi: npt.ArrayLike, resolution: float,
                  axes: Optional[Sequence[npt.ArrayLike]] = None, threshold: float = 20.0,
                  client: Any = None, slabs: Optional[int] = None,
                  max_memory: Optional[float] = None) -> WorkspaceResult:
        """Sweep the grid ``lo``..``hi`` (m) at ``resolution`` × handle ``axes`` (default: the
        home handle axis) on all cores. Returns ``table`` (poses × 16, see ``columns``: the
        layout of ``hd2 workspace``'s workspace.npy), ``columns`` and ``summary`` (volumes in m³,
        min/median measures, class counts regular/serial/parallel/idle).

        ``client`` spreads the sweep over a ``dask.distributed`` cluster: a ``Client``, a
        scheduler address (``"tcp://host:8786"``), or ``"local"`` for an embedded
        ``LocalCluster`` (one worker process per core, shut down afterwards). The grid is split
        into ``slabs`` runs of whole grid lines (default: four per worker); every line starts
        from home, so the table and summary equal the single-process ones exactly (only the
        summary's timing differs).

        The table is held in memory, so a single-process sweep estimates its memory first and
        raises ``MemoryError`` (naming the estimate and the limit) above ``max_memory`` GiB,
        by default 80 % of the machine's available memory."""
        dirs = self._default_axes(axes)
        if client is None:
            return WorkspaceResult(self._native.workspace(lo, hi, resolution, dirs, threshold, max_memory))
        from ._dask import distributed_workspace

        return distributed_workspace(self, lo, hi, resolution, dirs, threshold, client, slabs)

    def closure_residual(self, q: Sequence[npt.ArrayLike]) -> float:
        """How far the loop is from closed at ``q`` (per-arm vectors): the max over arms of the
        difference between each arm's handle frame and arm 0's (rad, m); closed below
        ``hd2.CLOSURE_TOLERANCE``."""
        return float(self._native.closure_residual(q))

    def handle_pose(self, k: int, qk: npt.ArrayLike) -> F64:
        """Arm ``k``'s view of the handle frame (4×4, world) at its joint vector ``qk``."""
        return self._native.handle_pose(k, qk)

    def __eq__(self, other: object) -> bool:
        """Devices are equal when their models are: the same ``to_toml()`` text (which reads
        back to the same model bit for bit: arms, bases, handles, home, options)."""
        return isinstance(other, Device) and other.to_toml() == self.to_toml()

    def __hash__(self) -> int:
        # Consistent with __eq__ (a device is immutable).
        return hash(self.to_toml())

    def __reduce__(self) -> tuple[Any, ...]:
        # The native device pickles as its source (preset or TOML text), so a device can be
        # sent to worker processes (e.g. Dask) and rebuilt there.
        return (Device, (self._native,))

    def __repr__(self) -> str:
        return f"Device(name={self.name!r}, arms={[a.name for a in self.arms]})"
