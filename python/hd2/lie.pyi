"""Type stubs for hd2.lie. Every argument accepts anything numpy can convert to float64."""

import numpy as np
import numpy.typing as npt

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

_F64 = npt.NDArray[np.float64]
_In = npt.ArrayLike

def skew(w: _In) -> _F64:
    """(3,) -> (3, 3): the matrix [w]x, so that skew(w) @ x == cross(w, x)."""

def unskew(m: _In) -> _F64:
    """(3, 3) skew-symmetric -> (3,); ValueError if m is not skew-symmetric."""

def hat(xi: _In) -> _F64:
    """(6,) twist [w; v] -> (4, 4) se(3) matrix [[skew(w), v], [0, 0]]."""

def vee(x: _In) -> _F64:
    """(4, 4) se(3) matrix -> (6,) twist [w; v]; ValueError if x is not in se(3)."""

def exp(xi: _In) -> _F64:
    """(6,) twist [w; v] -> (4, 4) rigid transform exp(hat(xi))."""

def log(t: _In) -> _F64:
    """(4, 4) rigid transform -> (6,) twist with |w| in [0, pi] and exp(log(t)) == t."""

def exp_so3(w: _In) -> _F64:
    """(3,) rotation vector -> (3, 3) rotation matrix."""

def log_so3(r: _In) -> _F64:
    """(3, 3) rotation matrix -> (3,) rotation vector with norm in [0, pi]."""

def inverse(t: _In) -> _F64:
    """(4, 4) rigid transform -> its inverse."""

def adjoint(t: _In) -> _F64:
    """(4, 4) -> (6, 6) Ad(T) = [[R, 0], [skew(p) R, R]] acting on twists [w; v]."""

def coadjoint(t: _In) -> _F64:
    """(4, 4) -> (6, 6) Ad(T)^-T acting on wrenches [m; f]."""

def left_jacobian(xi: _In) -> _F64:
    """(6,) -> (6, 6) J_l with exp(xi + d) ~ exp(J_l d) exp(xi)."""

def right_jacobian(xi: _In) -> _F64:
    """(6,) -> (6, 6) J_r with exp(xi + d) ~ exp(xi) exp(J_r d)."""

def left_jacobian_inverse(xi: _In) -> _F64:
    """(6,) -> (6, 6) inverse of left_jacobian(xi)."""

def right_jacobian_inverse(xi: _In) -> _F64:
    """(6,) -> (6, 6) inverse of right_jacobian(xi)."""
