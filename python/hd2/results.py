"""The typed results of ``hd2.Device`` (and of tracking): each is built from the core's
serialised record, so its attributes are the core's key list (the CLI's JSON) with numpy arrays
for vectors and matrices. All share the checked ``Result`` base."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any, Callable, ClassVar, Iterator, Mapping, Optional, Union

import numpy as np
import numpy.typing as npt

from ._hd2 import tolerance_bound as _tolerance_bound

if TYPE_CHECKING:
    from .device import Device

__all__ = [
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


class Result(Mapping[str, Any]):
    """Base of the typed results. Each is built from the core's serialised record, so its keys
    are the core's one key list (the same as the CLI's JSON); every key is a declared, typed
    attribute (a record whose keys differ from the declaration raises ``TypeError``, so the two
    cannot drift). Vectors and matrices are float64 arrays. ``to_dict()`` gives the record back as
    plain Python values; results compare equal when their records do (arrays element for
    element, NaN equal to NaN), and pickle as them. A
    result is also a read-only mapping of its attributes (``r["steps"]``, ``dict(r)``, ``for k
    in r``), so code written for the dicts they replace keeps working."""

    _nested: ClassVar[Mapping[str, Callable[[Any], Any]]] = {}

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
        for name in declared:
            value = fields[name]
            kind = self._nested.get(name)
            if kind is not None:
                value = [kind(v) for v in value] if isinstance(value, list) else kind(value)
            else:
                value = _numeric(value)
            object.__setattr__(self, name, value)

    def _attributes(self) -> dict[str, Any]:
        # The declared attributes as they stand (what equality, pickling and to_dict read, so a
        # replaced attribute counts); a Result is a Mapping, so the constructor takes them back.
        return {name: getattr(self, name) for name in self._declared()}

    def to_dict(self) -> dict[str, Any]:
        """The record as plain Python values (lists, floats, strings), key for key the core's
        serialised form, i.e. the CLI's JSON (which writes an infinite number as ``null``)."""
        return _plain_dict(self._attributes())

    def __eq__(self, other: object) -> bool:
        """Equal to a result of the same type with the same record, or to a plain mapping equal
        to ``to_dict()`` (so a summary still compares equal to the dict it replaces)."""
        if isinstance(other, Result):
            return type(other) is type(self) and _values_equal(self._attributes(), other._attributes())
        if isinstance(other, Mapping):
            return _values_equal(self.to_dict(), _plain(dict(other)))
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self._attributes(),))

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


def _floated(pair: Any) -> tuple[str, float]:
    name, moved = pair
    return (str(name), float(moved))


class State(Result):
    """A configuration (``Device.assemble``, ``Device.inverse``)."""

    _nested: ClassVar[Mapping[str, Callable[[Any], Any]]] = {"floated": _floated}
    q: list[F64]
    """Per-arm joint vectors."""
    handle_pose: F64
    """Arm 0's handle frame (4, 4) in the world."""
    closure_residual: float
    """How far the loop is from closed (rad, m)."""
    floated: list[tuple[str, float]]
    """For assembly: ``(active name, how far it moved)`` of each floated active — every one
    coupled to the loop, the most coupled first; the moves are the smallest correction that
    makes the readings compatible."""
    iterations: int
    """Newton iterations used."""

    def __repr__(self) -> str:
        return f"State(closure_residual={self.closure_residual:.2e}, iterations={self.iterations})"


class AssemblyMode(State):
    """One assembly mode (``Device.assemble_all``): a ``State`` with its class and basin."""

    classification: str
    """The mode's class: regular, serial, parallel or idle."""
    hits: int
    """How many starts converged to it."""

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

class WorkspaceResult(Result):
    """A workspace sweep (``Device.workspace``): the table of ``hd2 workspace``'s workspace.npy
    and its summary (the core's ``WorkspaceSummary``, as ``hd2 workspace``'s summary.json)."""

    _nested: ClassVar[Mapping[str, Callable[[Any], Any]]] = {"summary": WorkspaceSummary}
    table: F64
    """Poses × 16, the columns below."""
    columns: list[str]
    """Column names of ``table``."""
    summary: WorkspaceSummary
    """Volumes (m³), min/median measures, class counts, grid, timing."""

    def __repr__(self) -> str:
        return f"WorkspaceResult(poses={len(self.table)}, reachable={self.summary.reachable_poses})"


class ToleranceWorkspace(Result):
    """The tolerance bound over a grid (``Device.tolerance_workspace``)."""

    table: F64
    """Poses × 9: x, y, z, ax, ay, az, reachable, position_bound (m), orientation_bound (rad)."""
    columns: list[str]
    """Column names of ``table``."""

    def __repr__(self) -> str:
        return f"ToleranceWorkspace(poses={len(self.table)})"


class DynamicsWorkspace(Result):
    """The apparent mass and force capability over a grid (``Device.dynamics_workspace``)."""

    table: F64
    """Points × 11: x, y, z, ax, ay, az, reachable, apparent_mass_min (kg), apparent_mass_max
    (kg), isotropic_force (N), max_force (N); NaN where unreachable, not asked for, or undefined."""
    columns: list[str]
    """Column names of ``table``."""
    summary: dict[str, Any]
    """The aggregates (as ``hd2 workspace --measures``'s dynamics.json): spreads (min, median,
    max) of each measure, the weakest point, the wall time."""

    def __repr__(self) -> str:
        return f"DynamicsWorkspace(points={len(self.table)})"


class OrientationWorkspace(Result):
    """Which handle tilts are reachable at one point (``Device.orientation_workspace``)."""

    _nested: ClassVar[Mapping[str, Callable[[Any], Any]]] = {"summary": OrientationSummary}
    axes: F64
    """The handle axes tried (count × 3)."""
    table: F64
    """count × 16, the columns of ``Device.workspace``."""
    columns: list[str]
    """Column names of ``table``."""
    summary: OrientationSummary
    """The core's ``OrientationSummary`` (as ``hd2 workspace --point``'s orientation.json)."""

    @property
    def tilt(self) -> F64:
        """Each axis's angle from the cone's axis (rad)."""
        tilt: F64 = np.radians(np.asarray([t.tilt_deg for t in self.summary.tilts], dtype=float))
        return tilt

    def __repr__(self) -> str:
        return f"OrientationWorkspace(axes={len(self.axes)})"


class Sensitivity(Result):
    """Design sensitivities at one configuration, a named matrix (see ``Device.sensitivity``).

    ``matrix`` is 6 × P: column ``j`` is the handle twist ``[ωx, ωy, ωz, vx, vy, vz]`` (world
    axes, ``v`` of the handle point) per unit change (m or rad) of parameter ``names[j]``, with the
    motors held and the loop closed by the passives and ``floated``. ``s["A.row1.a"]`` is one
    column. With measures: ``sigma_min``, ``condition`` and their derivatives ``d_sigma_min``,
    ``d_condition`` (dicts name → value; the ``structural`` parameters, whose change makes another
    mechanism, have none).

    Unlike the other results, a ``Sensitivity`` is a mapping of *parameter names* to twists
    (``s[name]``, ``len(s)``, ``for name in s``, and ``to_dict()`` is ``{name: twist}``); its
    record's keys are its attributes.
    """

    rows: ClassVar[tuple[str, ...]] = ("wx", "wy", "wz", "vx", "vy", "vz")
    names: list[str]
    """Parameter names (the columns of ``matrix``)."""
    matrix: F64
    """6 × P handle twists per unit parameter change."""
    floated: Optional[str]
    """The active most coupled to the loop (every coupled active floats, by its share of the
    smallest correction)."""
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
        super().__init__(fields)
        self._device = device
        object.__setattr__(self, "names", list(self.names))
        object.__setattr__(self, "matrix", np.asarray(fields["matrix"], dtype=float).reshape(6, len(self.names)))
        self._index = {n: i for i, n in enumerate(self.names)}

    def __getitem__(self, name: str) -> F64:
        """The (6,) handle twist per unit change of parameter ``name``."""
        try:
            return self.matrix[:, self._index[name]]
        except KeyError:
            raise KeyError(f"unknown parameter {name!r}; known: {self.names[:6]} … ({len(self.names)})") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self.names)

    def __len__(self) -> int:
        return len(self.names)

    def to_dict(self) -> dict[str, F64]:
        """``{name: (6,) twist}``."""
        return {n: self.matrix[:, i].copy() for i, n in enumerate(self.names)}

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Sensitivity) and _values_equal(self._attributes(), other._attributes())

    __hash__ = None

    def __reduce__(self) -> tuple[Any, ...]:
        return (Sensitivity, (self._device, self._attributes()))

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

    def __repr__(self) -> str:
        return f"Sensitivity({len(self.names)} parameters, floated={self.floated!r})"
