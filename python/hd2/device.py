"""In-parallel devices: ``hd2.Device`` wraps the native device and turns its results into
objects with attributes (numpy arrays), named like ``hd2 analyze --json``."""

from __future__ import annotations

import copy
import os
import warnings
from typing import Any, Callable, ClassVar, Iterator, Mapping, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

from ._hd2 import CLOSURE_TOLERANCE as _CLOSURE_TOLERANCE
from ._hd2 import WORKSPACE_COLUMNS as _WORKSPACE_COLUMNS
from ._hd2 import Arm, Error
from ._hd2 import Device as _NativeDevice
from ._hd2 import tolerance_bound as _tolerance_bound

__all__ = [
    "Device",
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
    "OrientationWorkspace",
    "WorkspaceSummary",
    "OrientationSummary",
    "TiltResult",
    "ClassCounts",
]

F64 = npt.NDArray[np.float64]
"""A float64 numpy array."""

PathLike = Union[str, "os.PathLike[str]"]
"""A path: ``str`` or ``os.PathLike``."""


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


def _dir(base_dir: Optional[PathLike]) -> str:
    """The folder relative paths resolve against (default: the current one)."""
    return "." if base_dir is None else os.fspath(base_dir)


def _plain_dict(d: Mapping[str, Any]) -> dict[str, Any]:
    """A record of arrays as plain Python values (what ``to_dict`` returns)."""
    return {k: _plain(v) for k, v in d.items()}


def _plain(v: Any) -> Any:
    """Numpy arrays and tuples as plain lists, typed results as their records, recursively."""
    if isinstance(v, Result):
        return v.to_dict()
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    return v


class Result(Mapping[str, Any]):
    """Base of the typed results. Each is built from the core's serialised record, so its keys
    are the core's one key list (the same as the CLI's JSON); every key is a declared, typed
    attribute (a record whose keys differ from the declaration raises ``TypeError``, so the two
    cannot drift). Vectors and matrices are float64 arrays. ``to_dict()`` gives the record back as
    plain Python values; results compare equal when their records do, and pickle as them. A
    result is also a read-only mapping of its attributes (``r["steps"]``, ``dict(r)``, ``for k
    in r``), so code written for the dicts they replace keeps working."""

    _nested: ClassVar[Mapping[str, Callable[[Any], Any]]] = {}
    _fields: dict[str, Any]

    @classmethod
    def _declared(cls) -> list[str]:
        names: list[str] = []
        for klass in reversed(cls.__mro__):
            for name, kind in vars(klass).get("__annotations__", {}).items():
                if not name.startswith("_") and "ClassVar" not in str(kind) and name not in names:
                    names.append(name)
        return names

    def __init__(self, fields: Mapping[str, Any]):
        declared = self._declared()
        missing, extra = set(declared) - set(fields), set(fields) - set(declared)
        if missing or extra:
            raise TypeError(f"{type(self).__name__}: record keys differ from the declared attributes "
                            f"(missing {sorted(missing)}, undeclared {sorted(extra)})")
        self._fields = dict(fields)
        for name in declared:
            value = fields[name]
            kind = self._nested.get(name)
            if kind is not None:
                value = [kind(v) for v in value] if isinstance(value, list) else kind(value)
            else:
                value = _numeric(value)
            object.__setattr__(self, name, value)

    def to_dict(self) -> dict[str, Any]:
        """The record as plain Python values (lists, floats, strings), key for key the core's
        serialised form, i.e. the CLI's JSON (which writes an infinite number as ``null``)."""
        return copy.deepcopy(self._fields)

    def __eq__(self, other: object) -> bool:
        """Equal to a result of the same type with the same record, or to a plain mapping equal
        to ``to_dict()`` (so a summary still compares equal to the dict it replaces)."""
        if isinstance(other, Result):
            return type(other) is type(self) and other._fields == self._fields
        if isinstance(other, Mapping):
            return bool(self._fields == _plain(dict(other)))
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self._fields,))

    def __getitem__(self, key: str) -> Any:
        """``result[key]``: the attribute ``key`` (a result reads like the dict it replaces)."""
        if key not in self._declared():
            raise KeyError(key)
        return getattr(self, key)

    def __iter__(self) -> Iterator[str]:
        return iter(self._declared())

    def __len__(self) -> int:
        return len(self._declared())

    def __repr__(self) -> str:
        return f"{type(self).__name__}({', '.join(self._declared())})"


class ArmAnalysis(Result):
    """One arm's part of an ``Analysis``."""

    name: str
    """The arm's name."""
    q: F64
    """Its joint vector (n,)."""
    tip_pose: F64
    """``world_from_tip`` (4, 4)."""
    jacobian: F64
    """Its 6 × n twist Jacobian in {W} (rows ``[ω; v]``)."""


def _array(v: Any) -> F64:
    return np.asarray(v, dtype=float)


class SingularValues(Result):
    """Singular values (descending, dimensionless: ``v`` rows divided by the length scale)."""

    _nested: ClassVar[Mapping[str, Callable[[Any], Any]]] = {"arms": _array}

    active: F64
    """Of ``J_a`` (the paper's first test)."""
    passive: F64
    """Of ``J_p`` (the paper's second test)."""
    passive_rate_map: F64
    """Of ``S`` (the paper's third test)."""
    device: F64
    """Of the controlled device Jacobian (the physical measure)."""
    arms: list[F64]
    """Of each arm's own Jacobian in {W} (the serial measure)."""


class Mobility(Result):
    """Mobility by rank (Grübler's count is only an upper bound)."""

    joints: int
    """Total joints of all arms."""
    loop_equations: int
    """``6 (N − 1)``."""
    rank: int
    """Rank of the full loop Jacobian ``[J_a, J_p]``."""
    mobility: int
    """``joints − rank``."""
    idle: int
    """Passive motions with the motors locked."""
    controlled: int
    """``mobility − idle``: the handle DOF the motors control."""
    active: int
    """Number of active joints."""
    redundancy: int
    """``active − controlled``: actuation redundancy."""


class DependentTwist(Result):
    """A pair of passive joints of different arms whose twists coincide (``sign`` +1) or are
    opposite (−1) here; ``eliminated`` marks the frozen gauge joint."""

    first: str
    """``arm.joint`` label of the first joint."""
    second: str
    """``arm.joint`` label of the second joint."""
    sign: float
    """+1 equal, −1 opposite."""
    eliminated: bool
    """``True`` when the second joint is the eliminated one."""


class Analysis(Result):
    """The device analysis at one configuration (``Device.analyze``): Jacobians, elimination,
    the paper's three singularity measures and the physical ones, the class and the mobility.
    The attributes are the keys of ``hd2 analyze --json``."""

    _nested: ClassVar[Mapping[str, Callable[[Any], Any]]] = {
        "arms": ArmAnalysis,
        "singular_values": SingularValues,
        "mobility": Mobility,
        "dependent_twists": DependentTwist,
    }

    device: str
    """The device's name."""
    arms: list[ArmAnalysis]
    """Per arm: name, q, tip pose, Jacobian."""
    active_names: list[str]
    """Active joint labels, in active order."""
    passive_names: list[str]
    """Kept passive joint labels, in passive order."""
    passive_jacobian: F64
    """``J_p`` (Eq. 16)."""
    active_jacobian: F64
    """``J_a`` (Eq. 16)."""
    passive_rate_map: F64
    """``S = J_p⁺ J_a`` (Eq. 18 read as a left inverse)."""
    internal_wrench: F64
    """Internal wrenches ``n_i`` as columns."""
    compatibility: F64
    """Compatibility rows ``c_i = n_iᵀ J_a``."""
    admissible_basis: F64
    """Orthonormal basis ``N`` of admissible active rates (columns)."""
    system_jacobian: F64
    """``J_T`` through arm 0 (Eq. 21)."""
    system_jacobian_b: F64
    """``J_T`` through the last arm."""
    device_jacobian: F64
    """``J_T N``."""
    omega_jacobian: F64
    """``J_ω``: rows 1–3 of ``J_T N`` (Eq. 22)."""
    velocity_jacobian: F64
    """``J_v``: rows 4–6 of ``J_T N`` (Eq. 22)."""
    controlled_basis: F64
    """Orthonormal basis of the controlled twist directions (columns)."""
    singular_values: SingularValues
    """Singular values of the matrices above."""
    condition: float
    """``σ_max / σ_min`` of the controlled device Jacobian (∞ when singular)."""
    manipulability: float
    """Product of the device singular values."""
    classification: str
    """``regular``, ``serial``, ``parallel`` or ``idle``."""
    serial_arms: list[int]
    """Arms whose own Jacobian is singular here."""
    dependent_twists: list[DependentTwist]
    """Every coincident pair of passive twists across arms."""
    closure_residual: float
    """How far the loop is from closed (rad, m)."""
    mobility: Mobility
    """Mobility by rank."""

    def __repr__(self) -> str:
        return (f"Analysis(device={self.device!r}, classification={self.classification!r}, "
                f"condition={self.condition:.4g}, closure_residual={self.closure_residual:.2e})")


def _values_equal(a: Any, b: Any) -> bool:
    """Plain values (dicts, lists, numbers, strings, arrays) equal entry for entry, NaN equal to
    NaN: what ``==`` means on the result classes."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_values_equal(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_values_equal(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        x, y = np.asarray(a), np.asarray(b)
        return x.shape == y.shape and bool(np.array_equal(x, y, equal_nan=x.dtype.kind == "f"))
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (a != a and b != b)
    return bool(a == b)


class State:
    """A configuration (``Device.assemble``, ``Device.inverse``)."""

    q: list[F64]
    """Per-arm joint vectors."""
    handle_pose: F64
    """Arm 0's handle frame (4, 4) in the world."""
    closure_residual: float
    """How far the loop is from closed (rad, m)."""
    floated: list[tuple[str, float]]
    """For assembly: ``(active name, how far it moved)`` of each floated active."""
    iterations: int
    """Newton iterations used."""

    def __init__(self, fields: Mapping[str, Any]):
        self.q = list(fields["q"])
        self.handle_pose = fields["handle_pose"]
        self.closure_residual = float(fields["closure_residual"])
        self.floated = [(str(n), float(m)) for n, m in fields["floated"]]
        self.iterations = int(fields["iterations"])

    def to_dict(self) -> dict[str, Any]:
        """The state as plain Python values."""
        return _plain_dict({"q": self.q, "handle_pose": self.handle_pose, "closure_residual": self.closure_residual,
                       "floated": self.floated, "iterations": self.iterations})

    def __eq__(self, other: object) -> bool:
        # Same type and the same values (joint vectors and pose compared element for element,
        # NaN equal to NaN).
        return (isinstance(other, State) and type(other) is type(self)
                and _values_equal(self.to_dict(), other.to_dict()))

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"State(closure_residual={self.closure_residual:.2e}, iterations={self.iterations})"


class AssemblyMode(State):
    """One assembly mode (``Device.assemble_all``): a ``State`` with its class and basin."""

    classification: str
    """The mode's class: regular, serial, parallel or idle."""
    hits: int
    """How many starts converged to it."""

    def __init__(self, fields: Mapping[str, Any]):
        super().__init__(fields)
        self.classification = str(fields["classification"])
        self.hits = int(fields["hits"])

    def to_dict(self) -> dict[str, Any]:
        """The mode as plain Python values."""
        d = super().to_dict()
        d["classification"], d["hits"] = self.classification, self.hits
        return d

    def __repr__(self) -> str:
        p = self.handle_pose[:3, 3]
        return f"AssemblyMode({self.classification}, point={np.round(p, 6).tolist()}, hits={self.hits})"


class ClassCounts(Result):
    """Reachable poses of each class (the core's class counts)."""

    regular: int
    """Regular poses."""
    serial: int
    """Serial (active-side) singular poses."""
    parallel: int
    """Parallel (passive-side) singular poses."""
    idle: int
    """Poses with an idle passive motion."""


class WorkspaceSummary(Result):
    """The aggregates of a workspace sweep: the core's ``WorkspaceSummary``, key for key
    ``hd2 workspace``'s summary.json."""

    _nested: ClassVar[Mapping[str, Callable[[Any], Any]]] = {"class_counts": ClassCounts}
    poses: int
    """Poses evaluated (grid points × axes)."""
    directions: int
    """Handle axes per point."""
    grid: list[int]
    """Grid points along x, y, z."""
    resolution: float
    """Grid spacing (m)."""
    reachable_poses: int
    """Poses every arm reached."""
    reachable_volume: float
    """Volume of the points reached along at least one axis (m³)."""
    dexterous_volume: float
    """Volume of the points reached along every axis (m³)."""
    well_conditioned_volume: float
    """Volume of the points reached with condition below the threshold (m³)."""
    condition_threshold: float
    """The threshold."""
    min_sigma_min: float
    """Smallest σ_min over the reachable poses (NaN when none is)."""
    median_sigma_min: float
    """Median σ_min (the upper one of an even count)."""
    min_condition: float
    """Smallest condition number."""
    median_condition: float
    """Median condition number."""
    class_counts: ClassCounts
    """Reachable poses of each class."""
    wall_time_s: float
    """Wall-clock time of the sweep (s)."""
    poses_per_second: float
    """Poses per wall-clock second."""


class TiltResult(Result):
    """One handle axis of an orientation sweep."""

    tilt_deg: float
    """Angle from the cone's axis (degrees)."""
    reachable: bool
    """The pose was reached."""
    condition: Optional[float]
    """Condition number there (None when unreachable or singular)."""


class OrientationSummary(Result):
    """The aggregates of an orientation sweep at one point: the core's
    ``OrientationSummary``, as ``hd2 workspace --point``'s orientation.json."""

    _nested: ClassVar[Mapping[str, Callable[[Any], Any]]] = {"tilts": TiltResult}
    point: F64
    """The handle point (m)."""
    directions: int
    """Axes tried."""
    reachable: int
    """Of which reachable."""
    max_reachable_tilt_deg: float
    """The largest tilt reached (degrees)."""
    min_unreachable_tilt_deg: Optional[float]
    """The smallest tilt not reached (degrees; None when every axis is)."""
    tilts: list[TiltResult]
    """Every axis, in order."""


class WorkspaceResult:
    """A workspace sweep (``Device.workspace``): the table of ``hd2 workspace``'s workspace.npy
    and its summary (the core's ``WorkspaceSummary``, as ``hd2 workspace``'s summary.json)."""

    table: F64
    """Poses × 16, the columns below."""
    columns: list[str]
    """Column names of ``table``."""
    summary: WorkspaceSummary
    """Volumes (m³), min/median measures, class counts, grid, timing."""

    def __init__(self, fields: Mapping[str, Any]):
        self.table = fields["table"]
        self.columns = list(fields["columns"])
        self.summary = WorkspaceSummary(fields["summary"])

    def to_dict(self) -> dict[str, Any]:
        """The table (list of rows), columns and summary as plain Python values."""
        return _plain_dict({"table": self.table, "columns": self.columns, "summary": self.summary})

    def __eq__(self, other: object) -> bool:
        return isinstance(other, WorkspaceResult) and _values_equal(self.to_dict(), other.to_dict())

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"WorkspaceResult(poses={len(self.table)}, reachable={self.summary.reachable_poses})"


class ToleranceWorkspace:
    """The tolerance bound over a grid (``Device.tolerance_workspace``)."""

    table: F64
    """Poses × 9: x, y, z, ax, ay, az, reachable, position_bound (m), orientation_bound (rad)."""
    columns: list[str]
    """Column names of ``table``."""

    def __init__(self, fields: Mapping[str, Any]):
        self.table = fields["table"]
        self.columns = list(fields["columns"])

    def to_dict(self) -> dict[str, Any]:
        """The table (list of rows) and columns as plain Python values."""
        return _plain_dict({"table": self.table, "columns": self.columns})

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, ToleranceWorkspace) and self.columns == other.columns
                and np.array_equal(self.table, other.table, equal_nan=True))

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"ToleranceWorkspace(poses={len(self.table)})"


class OrientationWorkspace:
    """Which handle tilts are reachable at one point (``Device.orientation_workspace``)."""

    axes: F64
    """The handle axes tried (count × 3)."""
    table: F64
    """count × 16, the columns of ``Device.workspace``."""
    columns: list[str]
    """Column names of ``table``."""
    tilt: F64
    """Each axis's angle from the cone's axis (rad)."""
    summary: OrientationSummary
    """The core's ``OrientationSummary`` (as ``hd2 workspace --point``'s orientation.json)."""

    def __init__(self, fields: Mapping[str, Any]):
        self.axes = fields["axes"]
        self.table = fields["table"]
        self.columns = list(fields["columns"])
        self.summary = OrientationSummary(fields["summary"])
        self.tilt = np.radians(np.asarray([t.tilt_deg for t in self.summary.tilts], dtype=float))

    def to_dict(self) -> dict[str, Any]:
        """Axes, table, columns and summary as plain Python values."""
        return _plain_dict({"axes": self.axes, "table": self.table, "columns": self.columns, "summary": self.summary})

    def __eq__(self, other: object) -> bool:
        return isinstance(other, OrientationWorkspace) and self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"OrientationWorkspace(axes={len(self.axes)})"


class Sensitivity:
    """Design sensitivities at one configuration, a named matrix (see ``Device.sensitivity``).

    ``matrix`` is 6 × P: column ``j`` is the handle twist ``[ωx, ωy, ωz, vx, vy, vz]`` (world
    axes, ``v`` of the handle point) per unit change (m or rad) of parameter ``names[j]``, with the
    motors held and the loop closed by the passives and ``floated``. ``s["A.row1.a"]`` is one
    column. With measures: ``sigma_min``, ``condition`` and their derivatives ``d_sigma_min``,
    ``d_condition`` (dicts name → value; the ``structural`` parameters, whose change makes another
    mechanism, have none).
    """

    rows: ClassVar[tuple[str, ...]] = ("wx", "wy", "wz", "vx", "vy", "vz")
    names: list[str]
    """Parameter names (the columns of ``matrix``)."""
    matrix: F64
    """6 × P handle twists per unit parameter change."""
    floated: Optional[str]
    """The active that floats to keep the loop closed."""
    sigma_min: Optional[float]
    """Device σ_min (with measures)."""
    condition: Optional[float]
    """Device condition number (with measures)."""
    d_sigma_min: dict[str, float]
    """∂σ_min/∂p per non-structural parameter (with measures)."""
    d_condition: dict[str, float]
    """∂κ/∂p per non-structural parameter (with measures)."""
    structural: list[str]
    """Parameters whose change makes another mechanism (no derivative)."""

    def __init__(self, device: "Device", fields: Mapping[str, Any]):
        self._device = device
        self.names = list(fields["names"])
        self.matrix = np.asarray(fields["matrix"], dtype=float).reshape(6, len(self.names))
        self.floated = fields["floated"]
        self.sigma_min = fields["sigma_min"]
        self.condition = fields["condition"]
        self.d_sigma_min = dict(fields["d_sigma_min"])
        self.d_condition = dict(fields["d_condition"])
        self.structural = list(fields["structural"])
        self._index = {n: i for i, n in enumerate(self.names)}

    def __getitem__(self, name: str) -> F64:
        """The (6,) handle twist per unit change of parameter ``name``."""
        try:
            return self.matrix[:, self._index[name]]
        except KeyError:
            raise KeyError(f"unknown parameter {name!r}; known: {self.names[:6]} … ({len(self.names)})") from None

    def __len__(self) -> int:
        return len(self.names)

    def to_dict(self) -> dict[str, F64]:
        """``{name: (6,) twist}``."""
        return {n: self.matrix[:, i].copy() for i, n in enumerate(self.names)}

    def tolerances(self, length: float = 1e-4, angle: float = 1e-3,
                   overrides: Optional[Mapping[str, float]] = None) -> F64:
        """One tolerance per parameter: ``length`` (m) for a, d and base x/y/z, ``angle`` (rad)
        for α, θ and base rotations, then ``overrides`` {name or ``*`` pattern: tolerance} in
        order. Unknown names raise hd2.Error (a ValueError)."""
        items = list((overrides or {}).items())
        return np.asarray(self._device._native.resolve_tolerances(float(length), float(angle), items), dtype=float)

    def tolerance_bound(self, tolerances: Optional[npt.ArrayLike] = None, **kwargs: Any) -> tuple[float, float]:
        """First-order worst case ``(position m, orientation rad)`` of the handle for parameter
        errors within ``±tolerances`` (an array of P, or the keywords of ``tolerances()``):
        ``Σ_j |v_j| t_j`` and ``Σ_j |ω_j| t_j``."""
        t = self.tolerances(**kwargs) if tolerances is None else np.asarray(tolerances, dtype=float)
        return _tolerance_bound(self.names, self.matrix, t)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Sensitivity):
            return False
        fields = ("names", "floated", "sigma_min", "condition", "d_sigma_min", "d_condition", "structural")
        return (_values_equal([getattr(self, f) for f in fields], [getattr(other, f) for f in fields])
                and np.array_equal(self.matrix, other.matrix, equal_nan=True))

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"Sensitivity({len(self.names)} parameters, floated={self.floated!r})"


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
    def home(self) -> Optional[list[F64]]:
        """Per-arm home configuration (None if the device has none)."""
        return self._native.home()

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
        active most coupled to the loop moves to make the set compatible (see ``floated``);
        otherwise a least-squares fit reports the residual. The floated motor never moves
        further than ``max_floated_motion`` (rad, or m over the length scale; default 0.05)
        from its reading: past it (inconsistent readings, or a start on another assembly
        branch) an ``hd2.Error`` names the motor and the move; ``float("inf")`` accepts any."""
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
            home = self.home
            if home is None:
                raise Error("axes: the device has no home configuration; give the axes")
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
        return _distributed_workspace(self, lo, hi, resolution, dirs, threshold, client, slabs)

    def closure_residual(self, q: Sequence[npt.ArrayLike]) -> float:
        """How far the loop is from closed at ``q`` (per-arm vectors): the max over arms of the
        difference between each arm's handle frame and arm 0's (rad, m); closed below
        ``hd2.CLOSURE_TOLERANCE``."""
        return float(self._native.closure_residual(q))

    def handle_pose(self, k: int, qk: npt.ArrayLike) -> F64:
        """Arm ``k``'s view of the handle frame (4×4, world) at its joint vector ``qk``."""
        return self._native.handle_pose(k, qk)

    def __reduce__(self) -> tuple[Any, ...]:
        # The native device pickles as its source (preset or TOML text), so a device can be
        # sent to worker processes (e.g. Dask) and rebuilt there.
        return (Device, (self._native,))

    def __repr__(self) -> str:
        return f"Device(name={self.name!r}, arms={[a.name for a in self.arms]})"


def _workspace_slab(device: "Device", lo: Any, hi: Any, resolution: float, axes: Any,
                    start: int, stop: int) -> F64:
    """One slab of a distributed sweep (runs on a worker; the device arrives pickled)."""
    slab: F64 = device._native.workspace_slab(lo, hi, resolution, axes, start, stop)
    return slab


def _distributed_workspace(device: Device, lo: npt.ArrayLike, hi: npt.ArrayLike, resolution: float,
                           axes: F64, threshold: float, client: Any,
                           slabs: Optional[int]) -> WorkspaceResult:
    import time

    lo_a, hi_a = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    lines = int(device._native.workspace_lines(lo_a, hi_a, resolution, axes))
    if slabs is not None and (not isinstance(slabs, int) or slabs < 1):
        raise Error(f"slabs: expected a positive integer, got {slabs!r}")
    cluster = None
    owned = False
    if isinstance(client, str):
        from dask.distributed import Client, LocalCluster

        if client == "local":
            cluster = LocalCluster(n_workers=os.cpu_count() or 1, threads_per_worker=1,
                                   processes=True, dashboard_address=None)  # type: ignore[no-untyped-call]
            client = Client(cluster)  # type: ignore[no-untyped-call]
        else:
            client = Client(client)  # type: ignore[no-untyped-call]
        owned = True
    try:
        workers = max(1, len(client.scheduler_info().get("workers", {})))
        n = max(1, min(lines, slabs or 4 * workers))
        bounds = [(lines * i // n, lines * (i + 1) // n) for i in range(n)]
        start = time.perf_counter()
        futures = [client.submit(_workspace_slab, device, lo_a, hi_a, resolution, axes, a, b, pure=False)
                   for a, b in bounds]
        parts: list[F64] = client.gather(futures)
        wall = time.perf_counter() - start
    finally:
        if owned:
            client.close()
            if cluster is not None:
                cluster.close()
    table = np.concatenate(parts, axis=0) if parts else np.zeros((0, 16))
    summary = device._native.workspace_summary(lo_a, hi_a, resolution, axes, threshold, table, wall)
    return WorkspaceResult({"table": table, "columns": list(_WORKSPACE_COLUMNS), "summary": summary})
