"""hd2: kinematics of in-parallel haptic devices (the Quanser HD² and its kin).

Conventions: twists are ``[ω; v]`` and wrenches ``[m; f]``, so ``wrench @ twist`` is power.
All arrays are float64 numpy arrays; rigid transforms are 4×4 homogeneous matrices.
"""

from . import design, lie
from ._hd2 import Arm, __version__
from .device import Analysis, Device, Sensitivity, State
from .track import TrackResult, track

__all__ = ["__version__", "design", "lie", "Arm", "Device", "Analysis", "State", "Sensitivity", "track", "TrackResult"]
