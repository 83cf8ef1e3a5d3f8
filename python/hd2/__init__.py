"""hd2: kinematics of in-parallel haptic devices (the Quanser HD² and its kin).

Conventions: twists are ``[ω; v]`` and wrenches ``[m; f]``, so ``wrench @ twist`` is power.
All arrays are float64 numpy arrays; rigid transforms are 4×4 homogeneous matrices.

Errors: every failure is an ``hd2.Error`` (a ``ValueError``) naming the argument, or one of its
subclasses ``UnreachableError``, ``NotConvergedError``, ``SingularError``; a missing or
unreadable file is ``FileNotFoundError``/``OSError``. Paths are ``str`` or ``os.PathLike``.

Tables: ``SCHEMAS`` maps each record with a table (``"workspace row"``, ``"tolerance row"``,
``"design row"``, ``"tracking step"``) to its columns as ``(name, unit, field)``, in order — the
one schema behind the CLI's CSV/NPY files, the ``table``/``columns`` of the results and the
``/metrics`` fields of the logs.
"""

from . import design, lie, results
from ._hd2 import CLOSURE_TOLERANCE, SCHEMAS, Arm, Error, NotConvergedError, Servo, SingularError, UnreachableError, __version__
from .device import Analysis, AssemblyMode, Device, OpenLoopWarning, Sensitivity, State
from .device import OrientationSummary, WorkspaceSummary
from .track import TrackResult, TrackSummary, track

__all__ = ["__version__", "Error", "UnreachableError", "NotConvergedError", "SingularError", "design", "lie", "results", "Arm", "Device", "Servo", "OpenLoopWarning", "CLOSURE_TOLERANCE", "SCHEMAS", "Analysis", "AssemblyMode", "State", "Sensitivity", "track", "TrackResult", "TrackSummary", "WorkspaceSummary", "OrientationSummary"]
