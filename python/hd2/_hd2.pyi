"""The native extension module; use the ``hd2`` package instead."""

from types import ModuleType

__version__: str
lie: ModuleType

from . import Arm as Arm
