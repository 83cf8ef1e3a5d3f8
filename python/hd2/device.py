"""In-parallel devices: ``hd2.Device`` wraps the native device and turns its results into
objects with attributes (numpy arrays), named like ``hd2 analyze --json``."""

from __future__ import annotations

import warnings
from typing import Any, Optional, Sequence

import numpy as np

from ._hd2 import Device as _NativeDevice
from ._hd2 import tolerance_bound as _tolerance_bound

__all__ = ["Device", "Analysis", "State", "Sensitivity"]


class _Record:
    """Attributes from a dict; ``repr`` lists the keys."""

    def __init__(self, fields: dict):
        self.__dict__.update(fields)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({', '.join(sorted(self.__dict__))})"


def _numeric(v: Any) -> Any:
    """Lists of floats (vectors, matrices as lists of rows) become float64 arrays, recursively;
    lists holding anything else (labels, indices, records) stay lists."""
    if isinstance(v, dict):
        return {k: _numeric(x) for k, x in v.items()}
    if isinstance(v, list):
        if v and all(isinstance(x, float) for x in v):
            return np.asarray(v, dtype=float)
        if v and all(isinstance(x, list) and x and all(isinstance(y, float) for y in x) for x in v):
            if len({len(x) for x in v}) == 1:
                return np.asarray(v, dtype=float)
        return [_numeric(x) for x in v]
    return v


class Analysis(_Record):
    """The device analysis at one configuration (see ``Device.analyze``): the attributes are the
    keys of ``hd2 analyze --json`` (one key list, the core's), matrices as numpy arrays;
    ``arms``, ``singular_values`` and ``mobility`` are records, ``dependent_twists`` dicts."""

    def __init__(self, fields: dict):
        self._fields = fields
        d = _numeric(fields)
        d["arms"] = [_Record(a) for a in d["arms"]]
        d["singular_values"] = _Record(d["singular_values"])
        d["mobility"] = _Record(d["mobility"])
        super().__init__(d)

    def to_dict(self) -> dict:
        """The analysis as plain Python values (lists, floats, strings), key for key the JSON of
        ``hd2 analyze --json`` (where an infinite ``condition`` is ``null``)."""
        import copy

        return copy.deepcopy(self._fields)

    def __repr__(self) -> str:
        return (f"Analysis(device={self.device!r}, classification={self.classification!r}, "
                f"condition={self.condition:.4g}, closure_residual={self.closure_residual:.2e})")


class State(_Record):
    """A configuration: ``q`` (per-arm joint vectors), ``handle_pose`` (4×4, world),
    ``closure_residual``, ``floated`` ([(active name, how far it moved)]), ``iterations``."""


class Sensitivity:
    """Design sensitivities at one configuration, a named matrix (see ``Device.sensitivity``).

    ``matrix`` is 6 × P: column ``j`` is the handle twist ``[ωx, ωy, ωz, vx, vy, vz]`` (world
    axes, ``v`` of the handle point) per unit change (m or rad) of parameter ``names[j]``, with the
    motors held and the loop closed by the passives and ``floated``. ``s["A.row1.a"]`` is one
    column. With measures: ``sigma_min``, ``condition`` and their derivatives ``d_sigma_min``,
    ``d_condition`` (dicts name → value; the ``structural`` parameters, whose change makes another
    mechanism, have none).
    """

    rows = ("wx", "wy", "wz", "vx", "vy", "vz")

    def __init__(self, device: "Device", fields: dict):
        self._device = device
        self.names: list = list(fields["names"])
        self.matrix: np.ndarray = fields["matrix"]
        self.floated: Optional[str] = fields["floated"]
        self.sigma_min: Optional[float] = fields.get("sigma_min")
        self.condition: Optional[float] = fields.get("condition")
        self.d_sigma_min: dict = fields.get("d_sigma_min", {})
        self.d_condition: dict = fields.get("d_condition", {})
        self.structural: list = list(fields.get("structural", []))
        self._index = {n: i for i, n in enumerate(self.names)}

    def __getitem__(self, name: str) -> np.ndarray:
        """The (6,) handle twist per unit change of parameter ``name``."""
        try:
            return self.matrix[:, self._index[name]]
        except KeyError:
            raise KeyError(f"unknown parameter {name!r}; known: {self.names[:6]} … ({len(self.names)})") from None

    def __len__(self) -> int:
        return len(self.names)

    def to_dict(self) -> dict:
        """``{name: (6,) twist}``."""
        return {n: self.matrix[:, i].copy() for i, n in enumerate(self.names)}

    def tolerances(self, length: float = 1e-4, angle: float = 1e-3, overrides: Optional[dict] = None) -> np.ndarray:
        """One tolerance per parameter: ``length`` (m) for a, d and base x/y/z, ``angle`` (rad)
        for α, θ and base rotations, then ``overrides`` {name or ``*`` pattern: tolerance} in
        order. Unknown names raise ValueError."""
        items = list((overrides or {}).items())
        return np.asarray(self._device._native.resolve_tolerances(float(length), float(angle), items))

    def tolerance_bound(self, tolerances: Any = None, **kwargs: Any) -> tuple:
        """First-order worst case ``(position m, orientation rad)`` of the handle for parameter
        errors within ``±tolerances`` (an array of P, or the keywords of ``tolerances()``):
        ``Σ_j |v_j| t_j`` and ``Σ_j |ω_j| t_j``."""
        t = self.tolerances(**kwargs) if tolerances is None else np.asarray(tolerances, dtype=float)
        return _tolerance_bound(self.names, self.matrix, t)

    def __repr__(self) -> str:
        return f"Sensitivity({len(self.names)} parameters, floated={self.floated!r})"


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
                raise ValueError(f"unknown HD² dimension(s) {unknown}: use l1, l2, l3, l6, l7, spacing")
            return Device(_NativeDevice.hd2_with(**dimensions))
        return Device(_NativeDevice.hd2())

    @staticmethod
    def from_toml(path: str) -> "Device":
        """A device file (see examples/hd2.toml); ValueError names file, line and key."""
        return Device(_NativeDevice.from_toml(str(path)))

    @property
    def name(self) -> str:
        return self._native.name

    @property
    def arms(self):
        """The arms as ``hd2.Arm`` objects (each in its own base frame)."""
        return self._native.arms()

    @property
    def base_poses(self) -> list:
        """Per arm ``world_from_base`` (4×4)."""
        return self._native.base_poses()

    @property
    def active_names(self) -> list:
        return self._native.active_names

    @property
    def passive_names(self) -> list:
        return self._native.passive_names

    @property
    def length_scale(self) -> float:
        return self._native.length_scale

    @property
    def home(self) -> Optional[list]:
        """Per-arm home configuration (None if the device has none)."""
        return self._native.home()

    def info(self) -> dict:
        """Name, arms, orders, dependent twists, assumptions and the mobility report at home."""
        return self._native.info()

    def analyze(self, q: Sequence[Any]) -> Analysis:
        """Jacobians, elimination, singular values and class at ``q`` (per-arm vectors)."""
        d = self._native.analyze(q)
        return Analysis(d)

    def assemble(self, active: Any, guess: Optional[Sequence[Any]] = None, float_active: bool = True) -> State:
        """Closed-chain forward kinematics from the active angles. With ``float_active`` the
        active most coupled to the loop moves to make the set compatible (see ``floated``);
        otherwise a least-squares fit reports the residual."""
        return State(self._native.assemble(active, guess, float_active))

    def inverse(self, point: Any, axis: Any, spin: float = 0.0, guess: Optional[Sequence[Any]] = None) -> State:
        """Inverse kinematics of every arm for the handle at ``point`` with z axis ``axis``."""
        return State(self._native.inverse(point, axis, spin, guess))

    def torques(self, q: Sequence[Any], wrench: Any, squeeze: float = 0.0) -> np.ndarray:
        """Motor torques (active order) rendering ``wrench`` ``[m; f]`` at the handle point
        (world axes), plus ``squeeze`` along the internal wrench. The moment about the handle
        axis cannot be rendered: it is dropped with a ``RuntimeWarning`` naming it."""
        tau, dropped = self._native.torques(q, wrench, squeeze)
        size = float(np.max(np.abs(np.asarray(wrench, dtype=float))))
        if np.max(np.abs(dropped)) > 1e-12 * max(size, 1.0):
            warnings.warn(
                f"hd2: the wrench part {np.round(dropped, 9).tolist()} (the moment about the handle "
                "axis) cannot be rendered and was dropped",
                RuntimeWarning,
                stacklevel=2,
            )
        return tau

    def wrench(self, q: Sequence[Any], torques: Any) -> np.ndarray:
        """The handle wrench ``[m; f]`` (controlled part) that motor ``torques`` produce."""
        w, _squeeze = self._native.wrench(q, torques)
        return w

    def squeeze(self, q: Sequence[Any], torques: Any) -> float:
        """The internal squeeze (along the internal wrench) in motor ``torques``."""
        return self._native.wrench(q, torques)[1]

    @property
    def parameter_names(self) -> list:
        """Every geometric parameter: ``"<arm>.row<i>.<alpha|a|d|theta>"``, ``"<arm>.base.<x|y|z|rx|ry|rz>"``."""
        return self._native.parameter_names()

    def sensitivity(self, q: Sequence[Any], measures: bool = True, step: float = 1e-5) -> Sensitivity:
        """Design sensitivities at the closed configuration ``q`` (per-arm vectors): the handle
        twist per geometric parameter (exact, from the twist machinery) and, with ``measures``,
        the derivatives of the device σ_min and condition number (central differences of
        re-assembled devices, relative step ``step``). Returns a ``Sensitivity``."""
        return Sensitivity(self, self._native.sensitivity(q, measures, step))

    def tolerance_workspace(self, lo: Any, hi: Any, resolution: float, axes: Optional[Sequence[Any]] = None,
                            length: float = 1e-4, angle: float = 1e-3,
                            overrides: Optional[dict] = None) -> _Record:
        """The first-order tolerance bound over the grid ``lo``..``hi`` × ``axes`` (all cores, GIL
        released): ``table`` (poses × 9, ``columns``: x, y, z, ax, ay, az, reachable,
        position_bound m, orientation_bound rad — the layout of ``hd2 sensitivity --workspace``)."""
        axes = self._default_axes(axes)
        tol = self._native.resolve_tolerances(float(length), float(angle), list((overrides or {}).items()))
        return _Record(self._native.tolerance_workspace(lo, hi, resolution, np.asarray(axes, dtype=float),
                                                        np.asarray(tol)))

    def orientation_workspace(self, point: Any, axis: Optional[Any] = None, tilt: float = 0.5,
                              count: int = 50) -> _Record:
        """Which handle tilts are reachable at ``point`` (m): ``count`` axes spread evenly over the
        cone of half-angle ``tilt`` (rad) around ``axis`` (default: the home handle axis), each
        solved from home. Returns ``axes`` (count × 3), ``table`` (count × 16, ``columns`` as
        ``workspace``) and ``tilt`` (each axis's angle from ``axis``, rad)."""
        a = np.asarray(self._default_axes(None if axis is None else [axis])[0], dtype=float)
        if not (np.isfinite(tilt) and 0 <= tilt <= np.pi) or int(count) < 1:
            raise ValueError(f"tilt must be in [0, π] and count ≥ 1, got {tilt}, {count}")
        r = _Record(self._native.orientation_workspace(point, a, float(tilt), int(count)))
        unit = a / np.linalg.norm(a)
        r.tilt = np.arccos(np.clip(r.axes @ unit, -1.0, 1.0))
        return r

    def _default_axes(self, axes):
        if axes is None:
            home = self.home
            if home is None:
                raise ValueError("axes: the device has no home configuration; give the axes")
            axes = [self.handle_pose(0, home[0])[:3, 2]]
        return axes

    def workspace(self, lo: Any, hi: Any, resolution: float, axes: Optional[Sequence[Any]] = None,
                  threshold: float = 20.0) -> _Record:
        """Sweep the grid ``lo``..``hi`` (m) at ``resolution`` × handle ``axes`` (default: the
        home handle axis) on all cores. Returns ``table`` (poses × 16, see ``columns``: the
        layout of ``hd2 workspace``'s workspace.npy), ``columns`` and ``summary`` (volumes in m³,
        min/median measures, class counts regular/serial/parallel/idle)."""
        axes = self._default_axes(axes)
        return _Record(self._native.workspace(lo, hi, resolution, np.asarray(axes, dtype=float), threshold))

    def handle_pose(self, k: int, qk: Any) -> np.ndarray:
        """Arm ``k``'s view of the handle frame (4×4, world) at its joint vector ``qk``."""
        return self._native.handle_pose(k, qk)

    def __reduce__(self):
        # The native device pickles as its source (preset or TOML text), so a device can be
        # sent to worker processes (e.g. Dask) and rebuilt there.
        return (Device, (self._native,))

    def __repr__(self) -> str:
        return f"Device(name={self.name!r}, arms={[a.name for a in self.arms]})"
