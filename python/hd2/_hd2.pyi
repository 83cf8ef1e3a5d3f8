"""The native extension module (PyO3); use the ``hd2`` package instead. Argument names here are
the runtime's (``mypy.stubtest hd2`` checks them)."""

import os
from types import ModuleType
from typing import Any, Mapping, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt
from typing_extensions import final

__all__ = [
    "__version__",
    "WORKSPACE_COLUMNS",
    "SCHEMAS",
    "CLOSURE_TOLERANCE",
    "Error",
    "UnreachableError",
    "NotConvergedError",
    "SingularError",
    "lie",
    "Arm",
    "Device",
    "Servo",
    "TrackRun",
    "track_native",
    "design_grid",
    "design_samples",
    "design_score",
    "pareto_front",
    "tolerance_bound",
    "cli_main",
]

_F64 = npt.NDArray[np.float64]

WORKSPACE_COLUMNS: list[str]
SCHEMAS: dict[str, list[tuple[str, str, str]]]
CLOSURE_TOLERANCE: float

__version__: str
lie: ModuleType

_Path = Union[str, "os.PathLike[str]"]

class Error(ValueError):
    """Base class of every hd2 error."""

class UnreachableError(Error):
    """A requested pose is outside the reach of an arm or of the device."""

class NotConvergedError(Error):
    """An iterative solve stopped before meeting its tolerance."""

class SingularError(Error):
    """A matrix the computation must invert is singular."""

@final
class Arm:
    """A serial arm (standard/modified DH or URDF) with FK and Jacobians."""

    def __eq__(self, value: object, /) -> bool: ...
    def __hash__(self) -> int: ...

    @staticmethod
    def from_dh(
        rows: npt.ArrayLike,
        convention: str = "standard",
        kinds: Optional[Sequence[str]] = None,
        active: Optional[Sequence[bool]] = None,
        tip: Optional[npt.ArrayLike] = None,
        name: str = "arm",
    ) -> "Arm":
        """rows: (n, 4) of (alpha, a, d, theta); kinds: "revolute"/"prismatic"/"spherical"/"cylindrical"."""
    @staticmethod
    def from_toml_text(text: str) -> "Arm":
        """The arm `to_toml()` writes (a device file's arm keys without base and handle)."""
    def to_toml(self) -> str:
        """The arm as TOML that `Arm.from_toml_text` reads back to the same model, bit for bit."""
    @staticmethod
    def from_chain(
        joints: Sequence[Mapping[str, Any]], tip: Optional[npt.ArrayLike] = None, name: str = "arm"
    ) -> "Arm":
        """Generic joints, the device file's `chain` keys per joint (kind: revolute, prismatic,
        spherical, universal, cylindrical; placement a 4x4 or {xyz, rpy|rotation})."""
    @staticmethod
    def from_urdf(
        path: _Path, base_link: str, tip_link: str, active: Optional[Sequence[str]] = None
    ) -> "Arm":
        """The chain base_link -> tip_link of a URDF file (a str path or os.PathLike; text goes
        to from_urdf_text); mimic joints follow their masters (q holds the independent
        coordinates only)."""
    @staticmethod
    def from_urdf_text(
        text: str, base_link: str, tip_link: str, active: Optional[Sequence[str]] = None
    ) -> "Arm":
        """The chain base_link -> tip_link of URDF text."""
    @property
    def dof(self) -> int: ...
    def integrate(self, q: npt.ArrayLike, v: npt.ArrayLike) -> _F64:
        """q moved by the rates v: q + v, on the group for a spherical joint's three entries."""
    def normalize(self, q: npt.ArrayLike) -> _F64:
        """q in its canonical chart: angles in (-pi, pi], rotation vectors with |phi| <= pi."""
    @property
    def name(self) -> str: ...
    @property
    def joint_names(self) -> list[str]: ...
    @property
    def active(self) -> list[bool]: ...
    @property
    def mimic_joints(self) -> list[tuple[str, str, float, float]]: ...
    def forward(self, q: npt.ArrayLike, out: Optional[_F64] = None) -> _F64:
        """(n,) -> (4, 4) tip pose in the base frame; out: a (4, 4) array to write into."""
    def kinematics(
        self,
        q: npt.ArrayLike,
        frame: str = "aligned",
        point: Optional[npt.ArrayLike] = None,
        out: Optional[tuple[_F64, _F64]] = None,
    ) -> tuple[_F64, _F64]:
        """(n,) -> (T (4, 4), J (6, n)) from one FK pass; out: (T_out, J_out) to write into."""
    def frames(self, q: npt.ArrayLike) -> _F64:
        """(n,) -> (n + 1, 4, 4): base, then each joint frame."""
    def jacobian(
        self,
        q: npt.ArrayLike,
        frame: str = "aligned",
        point: Optional[npt.ArrayLike] = None,
        out: Optional[_F64] = None,
    ) -> _F64:
        """(n,) -> (6, n), rows [w; v]; frame "spatial" | "aligned" | "body"; out: (6, n)."""
    def rnea(
        self,
        q: npt.ArrayLike,
        v: npt.ArrayLike,
        a: npt.ArrayLike,
        gravity: Optional[npt.ArrayLike] = None,
    ) -> _F64:
        """Inverse dynamics: (n,) torques M(q) a + C(q, v) v + g(q); gravity default (0, 0, -9.80665)."""
    def mass_matrix(self, q: npt.ArrayLike) -> _F64:
        """(n,) -> (n, n) joint-space mass matrix M(q) (CRBA)."""
    def gravity(self, q: npt.ArrayLike, gravity: Optional[npt.ArrayLike] = None) -> _F64:
        """(n,) -> (n,) torques holding the arm against gravity."""
    @property
    def inertias(self) -> list[tuple[float, _F64, _F64]]:
        """Per joint (mass, com (3,), inertia (3, 3) about the com), in the joint frame."""
    @property
    def armature(self) -> list[float]:
        """Per joint, the reflected rotor inertia J G²."""
    def with_inertias(
        self,
        inertias: Sequence[tuple[float, npt.ArrayLike, npt.ArrayLike]],
        armature: Optional[Sequence[float]] = None,
    ) -> "Arm":
        """The same arm with per-joint body inertias (joint frames) and rotor inertias."""
    def to_urdf(self) -> str: ...
    def structure(self) -> dict[str, Any]: ...
    def forward_batch(self, q: npt.ArrayLike) -> _F64:
        """(m, n) -> (m, 4, 4); releases the GIL."""
    def jacobian_batch(
        self, q: npt.ArrayLike, frame: str = "aligned", point: Optional[npt.ArrayLike] = None
    ) -> _F64:
        """(m, n) -> (m, 6, n); releases the GIL."""
    def kinematics_batch(
        self, q: npt.ArrayLike, frame: str = "aligned", point: Optional[npt.ArrayLike] = None
    ) -> tuple[_F64, _F64]:
        """(m, n) -> (T (m, 4, 4), J (m, 6, n)); releases the GIL."""

@final
class Servo:
    """A haptic servo loop's state: warm closed-chain FK, device Jacobian, torques per step."""

    def __new__(
        cls,
        device: Any,
        start: Optional[Sequence[npt.ArrayLike]] = None,
        squeeze: float = 0.0,
        max_floated_motion: float = 0.05,
        gravity: Optional[npt.ArrayLike] = None,
    ) -> "Servo": ...
    def step(
        self,
        active: npt.ArrayLike,
        wrench: npt.ArrayLike,
        out: Optional[tuple[_F64, _F64]] = None,
    ) -> tuple[_F64, _F64]:
        """Motor angles (n_active,) and wrench [m; f] (6,) -> (handle pose (4, 4), torques)."""
    def render(self, wrench: npt.ArrayLike, out: Optional[_F64] = None) -> _F64:
        """Torques for wrench [m; f] (6,) at the last step's configuration, without another FK."""
    @property
    def conditioning(self) -> dict[str, Any]: ...
    @property
    def squeeze(self) -> float: ...
    @squeeze.setter
    def squeeze(self, value: float) -> None: ...
    @property
    def q(self) -> list[_F64]: ...
    @property
    def device_jacobian(self) -> _F64: ...
    @property
    def iterations(self) -> int: ...
    @property
    def closure_residual(self) -> float: ...
    @property
    def floated_motion(self) -> float: ...
    @property
    def gravity_idle(self) -> float: ...
    @property
    def gravity(self) -> Optional[_F64]: ...
    @property
    def dropped(self) -> _F64: ...

@final
class Device:
    """The native in-parallel device; ``hd2.Device`` wraps it."""

    @staticmethod
    def hd2() -> "Device": ...
    @staticmethod
    def hd2_with(
        l1: Optional[float] = None,
        l2: Optional[float] = None,
        l3: Optional[float] = None,
        l6: Optional[float] = None,
        l7: Optional[float] = None,
        spacing: Optional[float] = None,
    ) -> "Device": ...
    @staticmethod
    def from_toml(path: _Path) -> "Device": ...
    @staticmethod
    def from_toml_text(text: str, file: str, dir: str) -> "Device": ...
    @staticmethod
    def from_dict(d: Any, dir: str) -> "Device": ...
    @staticmethod
    def from_arms(
        arms: Sequence[Arm],
        bases: Optional[Sequence[npt.ArrayLike]] = None,
        handles: Optional[Sequence[npt.ArrayLike]] = None,
        home: Optional[Sequence[npt.ArrayLike]] = None,
        name: str = "device",
        length_scale: Optional[float] = None,
    ) -> "Device": ...
    def to_toml(self) -> str: ...
    def to_urdf(self) -> str: ...
    def to_mjcf(self) -> str: ...
    def mjcf_qpos(self, q: Sequence[npt.ArrayLike]) -> _F64: ...
    def __reduce__(self) -> tuple[Any, Any]: ...
    def arms(self) -> list[Arm]: ...
    def dimensions(self) -> Optional[list[tuple[str, float]]]: ...
    def closure_residual(self, q: Sequence[npt.ArrayLike]) -> float: ...
    def base_poses(self) -> list[_F64]: ...
    def handle_poses(self) -> list[_F64]: ...
    def info(self) -> dict[str, Any]: ...
    def analyze(self, q: Sequence[npt.ArrayLike]) -> dict[str, Any]: ...
    def assemble(
        self,
        active: npt.ArrayLike,
        guess: Optional[Sequence[npt.ArrayLike]] = None,
        float_active: bool = True,
        max_floated_motion: float = 0.05,
    ) -> dict[str, Any]: ...
    def inverse_pose(
        self,
        pose: npt.ArrayLike,
        guess: Optional[Sequence[npt.ArrayLike]] = None,
        quaternion: Optional[npt.ArrayLike] = None,
    ) -> dict[str, Any]: ...
    def inverse_point(self, point: npt.ArrayLike, guess: Optional[Sequence[npt.ArrayLike]] = None) -> dict[str, Any]: ...
    def assemble_all(self, active: npt.ArrayLike, starts: int = 3000, seed: int = 0) -> dict[str, Any]: ...
    def task(self) -> Optional[dict[str, Any]]: ...
    def inverse(
        self,
        point: npt.ArrayLike,
        axis: npt.ArrayLike,
        spin: float = 0.0,
        guess: Optional[Sequence[npt.ArrayLike]] = None,
    ) -> dict[str, Any]: ...
    def torques(
        self, q: Sequence[npt.ArrayLike], wrench: npt.ArrayLike, squeeze: float = 0.0
    ) -> tuple[_F64, _F64]: ...
    def wrench(self, q: Sequence[npt.ArrayLike], torques: npt.ArrayLike) -> tuple[_F64, float]: ...
    def gravity(
        self, q: Sequence[npt.ArrayLike], gravity: Optional[npt.ArrayLike] = None
    ) -> tuple[_F64, float]: ...
    def mass_matrix(self, q: Sequence[npt.ArrayLike]) -> _F64: ...
    def forward_dynamics(
        self,
        q: Sequence[npt.ArrayLike],
        v: Sequence[npt.ArrayLike],
        torques: npt.ArrayLike,
        gravity: Optional[npt.ArrayLike] = None,
    ) -> _F64: ...
    def closing_rates(self, q: Sequence[npt.ArrayLike], v: Sequence[npt.ArrayLike]) -> _F64: ...
    def simulate(
        self,
        q: Sequence[npt.ArrayLike],
        v: Optional[Sequence[npt.ArrayLike]] = None,
        torques: Optional[npt.ArrayLike] = None,
        duration: float = 1.0,
        dt: float = 0.001,
        gravity: Optional[npt.ArrayLike] = None,
        compensate_gravity: bool = False,
    ) -> dict[str, Any]: ...
    def apparent_inertia(self, q: Sequence[npt.ArrayLike]) -> dict[str, Any]: ...
    def force_capability(
        self, q: Sequence[npt.ArrayLike], torque_limits: Optional[npt.ArrayLike] = None
    ) -> dict[str, Any]: ...
    def workspace(
        self,
        lo: npt.ArrayLike,
        hi: npt.ArrayLike,
        resolution: float,
        axes: npt.ArrayLike,
        threshold: float = 20.0,
        max_memory: Optional[float] = None,
    ) -> dict[str, Any]: ...
    def workspace_slab(
        self,
        lo: npt.ArrayLike,
        hi: npt.ArrayLike,
        resolution: float,
        axes: npt.ArrayLike,
        start: int,
        stop: int,
    ) -> _F64: ...
    def workspace_lines(
        self, lo: npt.ArrayLike, hi: npt.ArrayLike, resolution: float, axes: npt.ArrayLike
    ) -> int: ...
    def workspace_summary(
        self,
        lo: npt.ArrayLike,
        hi: npt.ArrayLike,
        resolution: float,
        axes: npt.ArrayLike,
        threshold: float,
        table: npt.ArrayLike,
        wall_time: float,
    ) -> dict[str, Any]: ...
    def orientation_workspace(
        self, point: npt.ArrayLike, axis: npt.ArrayLike, tilt: float, count: int
    ) -> dict[str, Any]: ...
    def parameter_names(self) -> list[str]: ...
    def sensitivity(self, q: Sequence[npt.ArrayLike], measures: bool = True, step: float = 1e-5) -> dict[str, Any]: ...
    def resolve_tolerances(self, length: float, angle: float, overrides: Sequence[tuple[str, float]]) -> list[float]: ...
    def dynamics_workspace(
        self,
        lo: npt.ArrayLike,
        hi: npt.ArrayLike,
        resolution: float,
        axis: npt.ArrayLike,
        apparent_mass: bool = True,
        force: bool = True,
        torque_limits: Optional[npt.ArrayLike] = None,
        max_memory: Optional[float] = None,
    ) -> dict[str, Any]: ...
    def tolerance_workspace(
        self,
        lo: npt.ArrayLike,
        hi: npt.ArrayLike,
        resolution: float,
        axes: npt.ArrayLike,
        tolerances: npt.ArrayLike,
        max_memory: Optional[float] = None,
    ) -> dict[str, Any]: ...
    @property
    def name(self) -> str: ...
    @property
    def active_names(self) -> list[str]: ...
    @property
    def passive_names(self) -> list[str]: ...
    @property
    def length_scale(self) -> float: ...
    def home(self) -> Optional[list[_F64]]: ...
    def handle_pose(self, k: int, qk: npt.ArrayLike) -> _F64: ...

@final
class TrackRun:
    """A finished tracking run (native); ``hd2.TrackResult`` wraps it."""

    def arrays(self) -> dict[str, Any]: ...
    def write_mcap(self, path: _Path) -> None: ...

def track_native(
    device: Device,
    trajectory: Any = None,
    controller: str = "admissible",
    integrator: str = "rk4",
    dt: float = 1e-3,
    gain: float = 10.0,
    project: Optional[bool] = None,
    duration: Optional[float] = None,
    scale: Optional[float] = None,
    max_memory: Optional[float] = None,
) -> TrackRun: ...
def design_grid(parameters: Sequence[tuple[str, Any]]) -> list[list[tuple[str, float]]]: ...
def design_samples(parameters: Sequence[tuple[str, Any]], n: int, seed: int) -> list[list[tuple[str, float]]]: ...
def design_score(
    design: Sequence[tuple[str, float]], half_extent: float = 0.16, resolution: float = 0.04, threshold: float = 20.0
) -> dict[str, Any]: ...
def pareto_front(points: Sequence[tuple[float, float]]) -> list[int]: ...
def tolerance_bound(names: Sequence[str], matrix: npt.ArrayLike, tolerances: npt.ArrayLike) -> tuple[float, float]: ...

def cli_main(argv: Sequence[str]) -> int:
    """Runs the ``hd2`` command line on ``argv`` (program name first); returns its exit status."""
