"""Lie-group functions on SO(3) and SE(3), with numpy float64 in and out.

Twists are ``[ω; v]`` (angular first), wrenches ``[m; f]``. ``exp``/``log`` are closed-form and
exact near 0 and at π. Wrong shapes, NaN/inf, non-convertible dtypes and non-rigid matrices
raise ``hd2.Error`` (a ``ValueError``) naming the argument.
"""

from ._hd2 import lie as _lie

skew = _lie.skew
unskew = _lie.unskew
hat = _lie.hat
vee = _lie.vee
exp = _lie.exp
log = _lie.log
exp_so3 = _lie.exp_so3
log_so3 = _lie.log_so3
inverse = _lie.inverse
adjoint = _lie.adjoint
coadjoint = _lie.coadjoint
left_jacobian = _lie.left_jacobian
right_jacobian = _lie.right_jacobian
left_jacobian_inverse = _lie.left_jacobian_inverse
right_jacobian_inverse = _lie.right_jacobian_inverse

__all__ = [
    "skew",
    "unskew",
    "hat",
    "vee",
    "exp",
    "log",
    "exp_so3",
    "log_so3",
    "inverse",
    "adjoint",
    "coadjoint",
    "left_jacobian",
    "right_jacobian",
    "left_jacobian_inverse",
    "right_jacobian_inverse",
]
