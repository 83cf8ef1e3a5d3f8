"""``hd2.symbolic``: the paper's closed forms from the same models as the numeric core.

Install with ``pip install hd2[symbolic]`` (it pulls SymPy). From any arm (DH, modified DH,
URDF) or device, :func:`model` builds SymPy expressions with the joint variables symbolic (named
like the core's joints, ``A.q1``) and chosen parameters symbolic (by their names in
``Device.parameter_names``, with glob patterns); :func:`hd2` is the HD² preset with the paper's
``L1, L2, L3, L6, L7`` shared by both arms. A :class:`Model` gives each joint transform, the
forward kinematics, every joint twist in {W}, each arm's Jacobian, the loop-closure equations,
the U-joint (wrist) centres, the compatibility row ``c`` where it has a closed form, the
dependency ``$6^B = ±$6^A`` proven symbolically, and the singularity conditions as factored
expressions; :meth:`Model.latex` and :meth:`Model.code` export them (LaTeX; Rust, C or Python
source with operation counts). ``python -m hd2.symbolic`` does the same from a terminal.

Every expression is proven equal to the numeric core by the tests (``tests/python/
test_symbolic.py``): evaluated at random configurations they match it to 1e-12.
"""

from __future__ import annotations

import importlib.util

if importlib.util.find_spec("sympy") is None:  # pragma: no cover - only without the extra
    raise ImportError("hd2.symbolic needs SymPy: pip install 'hd2[symbolic]'")

from ._codegen import LANGUAGES, Generated, count_operations
from ._model import HD2_SYMBOLS, Dependency, Model, hd2, model, simplify
from ._singular import classify, zero_set

__all__ = ["model", "hd2", "Model", "Dependency", "Generated", "simplify", "count_operations",
           "classify", "zero_set", "LANGUAGES", "HD2_SYMBOLS"]
