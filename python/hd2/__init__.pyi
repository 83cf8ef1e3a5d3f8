from typing import Optional, Sequence

import numpy as np
import numpy.typing as npt

from . import design as design, lie as lie

__version__: str
from .device import Analysis as Analysis, Device as Device, Sensitivity as Sensitivity, State as State

from .track import TrackResult as TrackResult, track as track

__all__ = ["__version__", "lie", "Arm", "Device", "Analysis", "State", "Sensitivity", "track", "TrackResult"]

_F64 = npt.NDArray[np.float64]

class Arm:
    """A serial arm (standard/modified DH or URDF) with FK and Jacobians."""

    @staticmethod
    def from_dh(
        rows: npt.ArrayLike,
        convention: str = "standard",
        kinds: Optional[Sequence[str]] = None,
        active: Optional[Sequence[bool]] = None,
        tip: Optional[npt.ArrayLike] = None,
        name: str = "arm",
    ) -> "Arm":
        """rows: (n, 4) of (alpha, a, d, theta); kinds: "revolute"/"prismatic"."""
    @staticmethod
    def from_urdf(
        path_or_text: str, base_link: str, tip_link: str, active: Optional[Sequence[str]] = None
    ) -> "Arm":
        """The chain base_link -> tip_link of a URDF file or text."""
    @property
    def dof(self) -> int: ...
    @property
    def name(self) -> str: ...
    @property
    def joint_names(self) -> list[str]: ...
    @property
    def active(self) -> list[bool]: ...
    def forward(self, q: npt.ArrayLike) -> _F64:
        """(n,) -> (4, 4) tip pose in the base frame."""
    def frames(self, q: npt.ArrayLike) -> _F64:
        """(n,) -> (n + 1, 4, 4): base, then each joint frame."""
    def jacobian(
        self, q: npt.ArrayLike, frame: str = "aligned", point: Optional[npt.ArrayLike] = None
    ) -> _F64:
        """(n,) -> (6, n), rows [w; v]; frame "spatial" | "aligned" | "body"."""
    def to_urdf(self) -> str: ...
    def forward_batch(self, Q: npt.ArrayLike) -> _F64:
        """(m, n) -> (m, 4, 4); releases the GIL."""
    def jacobian_batch(
        self, Q: npt.ArrayLike, frame: str = "aligned", point: Optional[npt.ArrayLike] = None
    ) -> _F64:
        """(m, n) -> (m, 6, n); releases the GIL."""
