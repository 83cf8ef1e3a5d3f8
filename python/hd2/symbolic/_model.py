"""The symbolic model: an arm or device rebuilt in SymPy from the native model's structure."""

from __future__ import annotations

import fnmatch
import math
import re
from functools import cached_property
from typing import Any, Iterable, Iterator, Mapping, Optional, Sequence, Union

import numpy as np
import sympy as sp  # type: ignore[import-untyped]
from sympy.simplify.fu import TR10i  # type: ignore[import-untyped]

from .._hd2 import Arm, Error
from ..device import Device

__all__ = ["Model", "model", "hd2", "simplify", "Dependency"]

SymbolSpec = Union[None, Sequence[str], Mapping[str, Union[str, sp.Expr]]]

_DH_KEYS = ("alpha", "a", "d", "theta")
_BASE_KEYS = ("x", "y", "z", "rx", "ry", "rz")


# --------------------------------------------------------------------------------------------
# Numbers and simplification
# --------------------------------------------------------------------------------------------

def _snap_unit(x: float) -> sp.Expr:
    """A rotation-matrix entry as an exact number when it is one of 0, ±1/2, ±√2/2, ±√3/2, ±1
    to 1e-15 (what cos/sin of multiples of 15° … 90° round to), else a 17-digit Float."""
    for exact in (sp.Integer(0), sp.Rational(1, 2), sp.sqrt(2) / 2, sp.sqrt(3) / 2, sp.Integer(1)):
        v = float(exact)
        if abs(abs(x) - v) < 1e-15:
            return exact if x >= 0 else -exact
    return _number(x)


def _number(x: float) -> sp.Expr:
    """A length or coefficient: an exact rational when its shortest decimal has few digits
    (0.215 → 43/200), else a 17-digit Float (both equal ``x`` to the last bit)."""
    if x == 0.0:
        return sp.Integer(0)
    text = repr(float(x))
    digits = text.lstrip("-").replace(".", "").lstrip("0")
    if "e" not in text and len(digits) <= 9:
        return sp.Rational(text)
    return sp.Float(x, 17)


def _angle(x: float) -> sp.Expr:
    """An angle: an exact multiple of π/12 when it is one to 1e-12 rad (π/2 stays π/2, so
    cos(π/2) is exactly 0), else as ``_number``."""
    k = x / (math.pi / 12.0)
    if abs(k - round(k)) < 1e-12 / (math.pi / 12.0):
        return sp.pi * sp.Rational(int(round(k)), 12)
    return _number(x)


def _reduce_squares(e: sp.Expr) -> sp.Expr:
    """Rewrites every ``sin(x)**n`` (n ≥ 2) as ``(1 − cos(x)²) sin(x)**(n−2)``: with ``expand``
    after it, a polynomial in sines and cosines reaches its normal form modulo
    ``sin² + cos² = 1`` (each sine at most linear)."""

    def is_sin_power(x: Any) -> bool:
        return bool(x.is_Pow and isinstance(x.base, sp.sin) and x.exp.is_Integer and x.exp >= 2)

    def rewrite(x: Any) -> Any:
        arg = x.base.args[0]
        return (1 - sp.cos(arg) ** 2) * sp.sin(arg) ** (x.exp - 2)

    previous = None
    while previous != e:
        previous = e
        e = sp.expand(e.replace(is_sin_power, rewrite))
    return e


def simplify(e: Any) -> Any:
    """The cheap trigonometric simplification used everywhere (it always terminates quickly):
    expand, reduce with ``sin² + cos² = 1`` to the normal form, then combine products of sines and
    cosines into sines and cosines of sums (Fu's TR10i: ``cos a cos b − sin a sin b → cos(a+b)``).
    Matrices are simplified entry by entry; an expression with inexact (Float) constants is
    returned as it is. The result equals the input identically."""
    if isinstance(e, sp.MatrixBase):
        return e.applyfunc(simplify)
    e = sp.sympify(e)
    if e.has(sp.Float):
        # Inexact constants (a URDF's rpy angles): nothing cancels exactly, and expanding
        # products of sums of floats only multiplies terms. Kept as products; cse shares them.
        return e
    if e.has(sp.sinc):
        # A spherical joint's exp(φ): expanding its products with the trigonometric terms only
        # multiplies terms (nothing reduces them). Kept as products; cse shares them.
        return e
    if not e.has(sp.sin, sp.cos):
        return sp.expand(e)
    return TR10i(_reduce_squares(sp.expand(e)))


def _exp_so3(phi: sp.Matrix) -> sp.Matrix:
    """``exp([φ]×)`` in closed form without a division by zero: ``I + sinc(θ) K + ½ sinc(θ/2)²
    K²`` with ``K = [φ]×``, ``θ = |φ|`` (``(1 − cos θ)/θ² = ½ sinc(θ/2)²``); numpy evaluates
    ``sinc`` at 0 exactly (``numpy.sinc``)."""
    x, y, z = phi
    k = sp.Matrix([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    theta = sp.sqrt(x ** 2 + y ** 2 + z ** 2)
    return sp.eye(3) + sp.sinc(theta) * k + sp.sinc(theta / 2) ** 2 / 2 * k * k


def _rot(axis: sp.Matrix, angle: sp.Expr) -> sp.Matrix:
    """Rodrigues: the rotation by ``angle`` about the unit ``axis`` (exact for x, y, z)."""
    x, y, z = axis
    c, s = sp.cos(angle), sp.sin(angle)
    if (x, y, z) == (0, 0, 1):
        return sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    if (x, y, z) == (1, 0, 0):
        return sp.Matrix([[1, 0, 0], [0, c, -s], [0, s, c]])
    if (x, y, z) == (0, 1, 0):
        return sp.Matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    k = sp.Matrix([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return sp.eye(3) + s * k + (1 - c) * k * k


def _homogeneous(r: sp.Matrix, t: sp.Matrix) -> sp.Matrix:
    out = sp.eye(4)
    out[:3, :3] = r
    out[:3, 3] = t
    return out


def _rz(t: sp.Expr) -> sp.Matrix:
    return _homogeneous(_rot(sp.Matrix([0, 0, 1]), t), sp.zeros(3, 1))


def _rx(t: sp.Expr) -> sp.Matrix:
    return _homogeneous(_rot(sp.Matrix([1, 0, 0]), t), sp.zeros(3, 1))


def _translation(x: sp.Expr = 0, y: sp.Expr = 0, z: sp.Expr = 0) -> sp.Matrix:
    return _homogeneous(sp.eye(3), sp.Matrix([x, y, z]))


def _exact_pose(m: Any) -> sp.Matrix:
    """A numeric 4×4 rigid transform with exact entries where they are simple."""
    a = np.asarray(m, dtype=float)
    r = sp.Matrix(3, 3, lambda i, j: _snap_unit(float(a[i, j])))
    t = sp.Matrix(3, 1, lambda i, _j: _number(float(a[i, 3])))
    return _homogeneous(r, t)


def _vee_skew(m: sp.Matrix) -> sp.Matrix:
    """``½ vee(M − Mᵀ)``: the axis-angle vector's sine part of a rotation ``M``."""
    return sp.Matrix([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]]) / 2


def _cross(a: sp.Matrix, b: sp.Matrix) -> sp.Matrix:
    return sp.Matrix([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


# --------------------------------------------------------------------------------------------
# The symbolic arm
# --------------------------------------------------------------------------------------------

class _Joint:
    """One joint in the generic form: ``placement · motion(axis, offset + m·q + b)``."""

    def __init__(self, name: str, kind: str, active: bool, placement: sp.Matrix, axis: sp.Matrix,
                 offset: sp.Expr, coordinate: int, multiplier: sp.Expr, constant: sp.Expr):
        self.name, self.kind, self.active = name, kind, active
        self.placement, self.axis, self.offset = placement, axis, offset
        self.coordinate, self.multiplier, self.constant = coordinate, multiplier, constant


class _Arm:
    """One arm: its joints in generic form, coordinates (symbols), base, tip and handle."""

    def __init__(self, name: str, label: str, joints: list[_Joint], coordinates: list[sp.Symbol],
                 coordinate_active: list[bool], tip: sp.Matrix, base: sp.Matrix, handle: sp.Matrix,
                 dh: Optional[tuple[str, list[dict[str, Any]], sp.Matrix]]):
        self.name, self.label, self.joints, self.coordinates = name, label, joints, coordinates
        self.coordinate_active = coordinate_active
        self.tip, self.base, self.handle, self.dh = tip, base, handle, dh

    def variable(self, i: int) -> sp.Expr:
        j = self.joints[i]
        return j.multiplier * self.coordinates[j.coordinate] + j.constant + j.offset

    def ball(self, i: int) -> sp.Matrix:
        """A spherical joint's rotation vector ``φ`` (its three coordinates, 3×1)."""
        c = self.joints[i].coordinate
        return sp.Matrix(self.coordinates[c:c + 3])

    def motion(self, i: int) -> sp.Matrix:
        j = self.joints[i]
        if j.kind == "spherical":
            return _homogeneous(_exp_so3(self.ball(i)), sp.zeros(3, 1))
        x = self.variable(i)
        if j.kind == "revolute":
            return _homogeneous(_rot(j.axis, x), sp.zeros(3, 1))
        return _homogeneous(sp.eye(3), j.axis * x)

    @cached_property
    def premotion(self) -> list[sp.Matrix]:
        """World from each joint's frame before its own motion (simplified), then the world
        pose of the last joint's frame after its motion."""
        frames = []
        current = self.base
        for i, j in enumerate(self.joints):
            current = simplify(current * j.placement)
            frames.append(current)
            current = simplify(current * self.motion(i))
        frames.append(current)
        return frames

    @cached_property
    def tip_pose(self) -> sp.Matrix:
        """World from the arm's tip."""
        return simplify(self.premotion[-1] * self.tip)

    @cached_property
    def handle_pose(self) -> sp.Matrix:
        """World from the handle frame as this arm holds it."""
        if self.handle == sp.eye(4):
            return self.tip_pose
        return simplify(self.tip_pose * self.handle)

    def axis_line(self, i: int) -> tuple[sp.Matrix, sp.Matrix]:
        """Joint ``i``'s unit axis and a point on it, in world coordinates."""
        if self.joints[i].kind == "spherical":
            raise Error(f"joint '{self.joints[i].name}' is spherical: three axes, not one "
                        "(its Jacobian columns are in jacobian())")
        f = self.premotion[i]
        return simplify(f[:3, :3] * self.joints[i].axis), f[:3, 3]

    def twist(self, i: int, point: Optional[sp.Matrix]) -> sp.Matrix:
        """Joint ``i``'s unit twist ``[ω; v]`` with world axes, ``v`` the velocity of the body
        point at ``point`` (None: the world origin, the spatial twist)."""
        z, o = self.axis_line(i)
        if self.joints[i].kind == "prismatic":
            return sp.zeros(3, 1).col_join(z)
        p = sp.zeros(3, 1) if point is None else point
        return z.col_join(simplify(_cross(z, p - o)))

    def jacobian(self, point: Optional[sp.Matrix]) -> sp.Matrix:
        """Columns per coordinate: the sum of its joints' twists times their multipliers."""
        cols = [sp.zeros(6, 1) for _ in self.coordinates]
        for i, j in enumerate(self.joints):
            if j.kind == "spherical":
                # Local angular velocity: the moved frame's axes through the centre.
                f = self.premotion[i]
                r, o = simplify(f[:3, :3] * self.motion(i)[:3, :3]), f[:3, 3]
                p = sp.zeros(3, 1) if point is None else point
                for c in range(3):
                    z = r[:, c]
                    cols[j.coordinate + c] += z.col_join(simplify(_cross(z, p - o)))
                continue
            cols[j.coordinate] += j.multiplier * self.twist(i, point)
        return sp.Matrix.hstack(*cols).applyfunc(sp.expand)


def _dh_joints(rows: list[dict[str, Any]], convention: str, value: Any) -> tuple[list[tuple[sp.Matrix, sp.Expr]], sp.Matrix]:
    """``(placement, offset)`` per DH row and the trailing constant (before the extra tip),
    exactly as the core converts a table (``ArmModel::from_dh``)."""
    out = []
    carry = sp.eye(4)
    for i, r in enumerate(rows):
        alpha, a, d, theta = (value(i, k) for k in _DH_KEYS)
        kind = r["kind"]
        if kind == "revolute":
            z_constant, offset = _translation(z=d), theta
        elif kind == "prismatic":
            z_constant, offset = _rz(theta), d
        else:  # spherical: θ and d constant, the ball's motion in place of Rz/Tz
            z_constant, offset = _rz(theta) * _translation(z=d), sp.Integer(0)
        if convention == "standard":
            placement = carry
            carry = z_constant * _translation(x=a) * _rx(alpha)
        else:
            placement = _rx(alpha) * _translation(x=a) * z_constant
        out.append((placement, offset))
    return out, (carry if convention == "standard" else sp.eye(4))


def _dh_transform(row: dict[str, Any], convention: str, alpha: sp.Expr, a: sp.Expr, d: sp.Expr, theta: sp.Expr,
                  x: Any) -> sp.Matrix:
    """The paper's ``A_i`` of one DH row with joint variable ``x`` (a spherical row: ``x`` is its
    rotation vector, and ``A_i = exp(φ) Rz(θ) Tz(d) Tx(a) Rx(α)`` standard, ``Rx(α) Tx(a) Rz(θ)
    Tz(d) exp(φ)`` modified)."""
    if row["kind"] == "spherical":
        ball = _homogeneous(_exp_so3(x), sp.zeros(3, 1))
        if convention == "standard":
            return ball * _rz(theta) * _translation(z=d) * _translation(x=a) * _rx(alpha)
        return _rx(alpha) * _translation(x=a) * _rz(theta) * _translation(z=d) * ball
    if row["kind"] == "revolute":
        theta = theta + x
    else:
        d = d + x
    if convention == "standard":
        return _rz(theta) * _translation(z=d) * _translation(x=a) * _rx(alpha)
    return _rx(alpha) * _translation(x=a) * _rz(theta) * _translation(z=d)


class Dependency:
    """``(sign, residual)`` of a dependent-twist test (it unpacks as that pair), with the joints
    it compared.

    ``sign`` is +1 when ``$^second = +$^first`` identically, −1 when opposite, 0 when neither
    (not dependent); ``residual`` is the simplified 6-vector ``$^second − sign·$^first`` (both
    expressed in their handle frames) — exactly zero when dependent."""

    def __init__(self, sign: int, residual: sp.Matrix, first: str, second: str):
        self.sign = int(sign)
        """+1, −1, or 0 (not dependent)."""
        self.residual = residual
        """The simplified difference (the zero matrix when dependent)."""
        self.first = first
        """``arm.joint`` of the first arm's last joint."""
        self.second = second
        """``arm.joint`` of the second arm's last joint."""

    def __iter__(self) -> Iterator[Any]:
        return iter((self.sign, self.residual))

    def __len__(self) -> int:
        return 2

    def __getitem__(self, i: int) -> Any:
        return (self.sign, self.residual)[i]

    @property
    def dependent(self) -> bool:
        """True when the twists are equal or opposite identically."""
        return self.sign != 0

    def __repr__(self) -> str:
        return f"Dependency(sign={self.sign}, residual={list(self.residual)}, first={self.first!r}, second={self.second!r})"


class Model:
    """An arm or device with symbolic joint variables and chosen symbolic parameters.

    Built by :func:`model` (or :func:`hd2`). Every expression is a SymPy object, simplified by
    :func:`simplify`; results are computed on first use and cached. Joint variables are real
    symbols named like the core's joints: ``A.q1`` for a device, the joint name for an arm.
    """

    def __init__(self, name: str, arms: list[_Arm], parameters: dict[str, sp.Symbol],
                 values: dict[str, float], device: Optional[Device], arm: Optional[Arm]):
        self.name = name
        self._arms = arms
        self._parameters = parameters
        self._values = values
        self._device = device
        self._arm = arm
        self._cache: dict[Any, Any] = {}

    # -- structure -----------------------------------------------------------------------

    @property
    def parameters(self) -> dict[str, sp.Symbol]:
        """``{name: Symbol}`` of the symbolic parameters, in a fixed order."""
        return dict(self._parameters)

    @property
    def values(self) -> dict[str, float]:
        """The nominal value of each symbolic parameter (from the numeric model)."""
        return dict(self._values)

    @property
    def arm_names(self) -> list[str]:
        """The arms' names, in device order (one name for an arm model)."""
        return [a.name for a in self._arms]

    @property
    def is_device(self) -> bool:
        """True for a device model, False for a single arm."""
        return self._device is not None

    @property
    def device(self) -> Optional[Device]:
        """The numeric device the model was built from (None for an arm model)."""
        return self._device

    def _arm_of(self, arm: Optional[Union[str, int]]) -> _Arm:
        if arm is None:
            if len(self._arms) == 1:
                return self._arms[0]
            raise Error(f"name an arm: one of {self.arm_names}")
        if isinstance(arm, int):
            if 0 <= arm < len(self._arms):
                return self._arms[arm]
            raise Error(f"arm index {arm} out of range: the model has {len(self._arms)} arm(s)")
        for a in self._arms:
            if a.name == arm:
                return a
        raise Error(f"unknown arm '{arm}': expected one of {self.arm_names}")

    def joints(self, arm: Optional[Union[str, int]] = None) -> list[sp.Symbol]:
        """The joint variables (entries of q) of ``arm``, in joint order."""
        return list(self._arm_of(arm).coordinates)

    def all_joints(self) -> list[sp.Symbol]:
        """Every joint variable, arm by arm: the order of the core's concatenated q."""
        return [s for a in self._arms for s in a.coordinates]

    def active_joints(self) -> list[sp.Symbol]:
        """The active joint variables, in the device's active order (an arm's active entries)."""
        return [s for a in self._arms for s, act in zip(a.coordinates, a.coordinate_active) if act]

    def transforms(self, arm: Optional[Union[str, int]] = None) -> list[sp.Matrix]:
        """Each joint's transform ``A_i`` (4×4): the paper's DH matrix for a DH-built arm
        (``Rz(θ_i + q_i) Tz(d_i) Tx(a_i) Rx(α_i)`` standard, ``Rx(α_{i−1}) Tx(a_{i−1}) Rz(θ_i +
        q_i) Tz(d_i)`` modified), else ``placement_i · motion_i(q_i)``. Their product with the
        base, the constant tip and the handle is :meth:`forward`."""
        a = self._arm_of(arm)
        if a.dh is not None:
            convention, rows, _ = a.dh
            out = []
            for i, r in enumerate(rows):
                x = a.ball(i) if a.joints[i].kind == "spherical" else a.variable(i) - a.joints[i].offset
                out.append(simplify(_dh_transform(r, convention, r["alpha"], r["a"], r["d"], r["theta"], x)))
            return out
        return [simplify(j.placement * a.motion(i)) for i, j in enumerate(a.joints)]

    def forward(self, arm: Optional[Union[str, int]] = None) -> sp.Matrix:
        """The pose (4×4): for a device, arm ``arm``'s handle frame in the world
        (``world_from_base · base_from_tip · tip_from_handle``); for an arm, its tip in its base
        frame (``Arm.forward``)."""
        a = self._arm_of(arm)
        return sp.Matrix(a.handle_pose if self.is_device else a.tip_pose)

    def twists(self, arm: Optional[Union[str, int]] = None, point: Optional[sp.Matrix] = None) -> list[sp.Matrix]:
        """Every joint's unit twist ``[ω; v]`` (6×1, paper Eq. 6–9) with world axes, ``v`` at
        ``point`` (default: the handle point — {W} — or the arm's tip)."""
        a = self._arm_of(arm)
        p = a.handle_pose[:3, 3] if point is None else sp.Matrix(point)
        return [a.twist(i, p) for i in range(len(a.joints))]

    def jacobian(self, arm: Optional[Union[str, int]] = None, frame: str = "aligned",
                 point: Optional[Sequence[Any]] = None) -> sp.Matrix:
        """The arm's twist-assembled Jacobian (6×n, rows ``[ω; v]``, paper Eq. 4–9), as the core's
        ``Arm.jacobian``: ``"aligned"`` — world axes, ``v`` at ``point`` (default the handle point,
        i.e. {W}: ``Analysis.arms[k].jacobian`` on a closed loop; for an arm model, its tip);
        ``"spatial"`` — ``v`` at the world origin (Eq. 4); ``"body"`` — tip axes and origin."""
        a = self._arm_of(arm)
        key = ("jacobian", a.name, frame, None if point is None else tuple(sp.sympify(x) for x in point))
        if key in self._cache:
            return sp.Matrix(self._cache[key])
        if frame == "spatial":
            j = a.jacobian(None)
        elif frame == "aligned":
            p = (a.handle_pose if self.is_device else a.tip_pose)[:3, 3] if point is None else sp.Matrix(point)
            j = a.jacobian(p)
        elif frame == "body":
            t = a.handle_pose if self.is_device else a.tip_pose
            r = t[:3, :3].T
            ja = a.jacobian(t[:3, 3])
            j = simplify(sp.Matrix.vstack(r * ja[:3, :], r * ja[3:, :]))
        else:
            raise Error(f"unknown frame '{frame}': expected one of aligned, spatial, body")
        self._cache[key] = j
        return sp.Matrix(j)

    # -- the loop --------------------------------------------------------------------------

    def _need_device(self, what: str) -> Device:
        if self._device is None:
            raise Error(f"{what} needs a device model (symbolic.model(device)), not an arm")
        return self._device

    def closure(self) -> sp.Matrix:
        """The loop-closure equations (6(N−1)×1, zero on every closed configuration): for each
        arm k ≥ 1, ``p_k − p_0`` (handle points) and ``½ vee(R_0ᵀ R_k − R_kᵀ R_0)`` (the sine part
        of the handle frames' relative rotation; it also vanishes at half-turns, which the
        position rows and a rotation check exclude)."""
        self._need_device("closure()")
        if "closure" not in self._cache:
            h0 = self._arms[0].handle_pose
            rows = []
            for a in self._arms[1:]:
                h = a.handle_pose
                rows.append(simplify(h[:3, 3] - h0[:3, 3]))
                rows.append(simplify(_vee_skew(h0[:3, :3].T * h[:3, :3])))
            self._cache["closure"] = sp.Matrix.vstack(*rows)
        return sp.Matrix(self._cache["closure"])

    def _passive_indices(self, a: _Arm) -> list[int]:
        return [i for i, j in enumerate(a.joints) if not j.active]

    def _wrist(self, a: _Arm) -> Optional[tuple[int, sp.Matrix]]:
        """The first pair of consecutive passive revolute joints whose axes meet (identically):
        ``(index of the first, the meeting point in its pre-motion frame)``."""
        key = ("wrist", a.name)
        if key in self._cache:
            return self._cache[key]  # type: ignore[no-any-return]
        found = None
        for i in range(len(a.joints) - 1):
            j, k = a.joints[i], a.joints[i + 1]
            if j.active or k.active or j.kind != "revolute" or k.kind != "revolute":
                continue
            # Axis i: the line t·a_i through the origin of joint i's pre-motion frame; axis i+1:
            # c + s·b in that frame at q_i = 0 (its motion about axis i fixes the meeting point).
            m0 = k.placement
            c, b = m0[:3, 3], simplify(m0[:3, :3] * k.axis)
            n = _cross(j.axis, b)
            nn = simplify(n.dot(n))
            if nn == 0:
                continue  # parallel axes
            if simplify(c.dot(n)) != 0:
                continue  # skew lines
            t = sp.simplify(_cross(c, b).dot(n) / nn)
            found = (i, j.axis * t)
            break
        self._cache[key] = found
        return found

    def wrist_centres(self) -> dict[str, Optional[sp.Matrix]]:
        """Per arm, the world point where its first two consecutive passive revolute axes meet
        (the U-joint centre of a PHANToM-type arm: q4 and q5), or None. With the HD² preset it is
        a function of the active joints only."""
        out: dict[str, Optional[sp.Matrix]] = {}
        for a in self._arms:
            w = self._wrist(a)
            if w is None:
                out[a.name] = None
                continue
            i, p0 = w
            f = a.premotion[i]
            out[a.name] = simplify(f[:3, :3] * p0 + f[:3, 3])
        return out

    u_joint_centres = wrist_centres

    def _concurrent_passives(self, a: _Arm) -> bool:
        """True when every passive joint of ``a`` is revolute and its axis passes through the
        wrist centre identically (so the centre is fixed to the handle)."""
        w = self.wrist_centres()[a.name]
        if w is None:
            return False
        for i in self._passive_indices(a):
            if a.joints[i].kind != "revolute":
                return False
            z, o = a.axis_line(i)
            if simplify(_cross(z, w - o)) != sp.zeros(3, 1):
                return False
        return True

    def handle_length_condition(self) -> Optional[sp.Expr]:
        """``|u_0 − u_1|² − ℓ²`` where it has a closed form: a two-arm device each of whose
        passive axes all meet at its wrist centre ``u_k`` (HD² with L6 = 0). ``ℓ`` is the
        centres' distance in the handle frame (``2 L7`` for the HD²). Six active angles close the
        loop only where this vanishes: the redundant actuation's one scalar condition."""
        self._need_device("handle_length_condition()")
        if "length" in self._cache:
            return self._cache["length"]
        result = None
        if len(self._arms) == 2 and all(self._concurrent_passives(a) for a in self._arms):
            u = self.wrist_centres()
            ua, ub = u[self._arms[0].name], u[self._arms[1].name]
            assert ua is not None and ub is not None
            # Each centre in its own handle frame is constant (every later joint turns about it).
            local = []
            for a, w in zip(self._arms, (ua, ub)):
                h = a.handle_pose
                loc = simplify(h[:3, :3].T * (w - h[:3, 3]))
                local.append(loc)
            d_h = simplify(local[0] - local[1])
            if d_h.free_symbols & set(self.all_joints()):
                self._cache["length"] = None
                return None
            d = simplify(ua - ub)
            ell2 = simplify(d_h.dot(d_h))
            self._cache["centre_distance"] = sp.sqrt(ell2)
            result = simplify(d.dot(d) - ell2)
        self._cache["length"] = result
        return result

    def _centre_distance(self) -> sp.Expr:
        """``ℓ``: the wrist centres' distance on a closed loop (from the handle frames)."""
        return self._cache["centre_distance"]

    def compatibility(self, exact_norm: bool = False) -> Optional[sp.Matrix]:
        """The compatibility row ``c`` (1 × n_active) where it has a closed form, else None.

        With every passive axis of each arm through its wrist centre ``u_k`` (HD², L6 = 0), the
        wrench reciprocal to every passive joint is the force along the line ``u_0u_1``: its unit
        vector ``h = (u_0 − u_1)/|u_0 − u_1|`` applied at the handle point, and ``c = nᵀ J_a``
        (paper Eq. 16, ``J_a = [J_a^0, −J_a^1]``) is ``hᵀ [∂u_0/∂θ_a^0, −∂u_1/∂θ_a^1]``: the gradient of
        the handle-length condition over ``2|u_0 − u_1|``. It depends on the active angles only.
        The core's row is this one up to sign (its ``n`` is a unit null vector of any sign).

        On a closed loop ``|u_0 − u_1| = ℓ``, the constant centre distance (``2 L7``), which is the
        default normaliser; ``exact_norm=True`` divides by ``|u_0 − u_1|`` itself (a unit ``h`` at
        any six active angles, closed or not)."""
        self._need_device("compatibility()")
        key = ("compat", exact_norm)
        if key in self._cache:
            return self._cache[key]
        result = None
        if self.handle_length_condition() is not None:
            u = self.wrist_centres()
            ua, ub = u[self._arms[0].name], u[self._arms[1].name]
            assert ua is not None and ub is not None
            d = simplify(ua - ub)
            if exact_norm:
                norm = sp.sqrt(simplify(d.dot(d)))
            else:
                norm = self._centre_distance()
            entries = []
            for k, (a, w) in enumerate(zip(self._arms, (ua, ub))):
                sign = 1 if k == 0 else -1
                for s, act in zip(a.coordinates, a.coordinate_active):
                    if act:
                        entries.append(simplify(sign * d.dot(w.diff(s))) / norm)
            result = sp.Matrix([entries])
        self._cache[key] = result
        return result

    def dependency(self) -> Dependency:
        """Whether the last joints of the first two arms have equal or opposite twists
        identically, as the paper claims for ``$6^B = ±$6^A``: each twist is expressed in its arm's
        handle frame (where it is constant whenever no movable joint follows it) and the
        difference simplified; the sign is the one that makes it vanish (0: neither)."""
        self._need_device("dependency()")
        if "dependency" in self._cache:
            return self._cache["dependency"]  # type: ignore[no-any-return]
        local = []
        for a in self._arms[:2]:
            i = len(a.joints) - 1
            if a.joints[i].kind == "spherical":
                raise Error(f"dependency(): arm '{a.name}' ends in a spherical joint (three twists, "
                            "not one line to compare)")
            h = a.handle_pose
            r = h[:3, :3].T
            tw = a.twist(i, h[:3, 3])  # at the handle origin, world axes
            local.append(simplify(sp.Matrix.vstack(r * tw[:3, :], r * tw[3:, :])))
        first = f"{self._arms[0].name}.{self._arms[0].joints[-1].name}"
        second = f"{self._arms[1].name}.{self._arms[1].joints[-1].name}"
        result = None
        for sign in (1, -1):
            residual = simplify(local[1] - sign * local[0])
            if residual == sp.zeros(6, 1):
                result = Dependency(sign, residual, first, second)
                break
        if result is None:
            result = Dependency(0, simplify(local[1] - local[0]), first, second)
        self._cache["dependency"] = result
        return result

    # -- singularities ---------------------------------------------------------------------

    def active_jacobian(self) -> sp.Matrix:
        """``J_a = [J_a^0, −J_a^1, …]`` (paper Eq. 16) for a two-arm device, with spatial columns
        (``v`` at the world origin): moving the reference point multiplies ``J_a`` by a matrix of
        determinant 1, so its determinant is the same as in {W} and depends on the actives only."""
        self._need_device("active_jacobian()")
        if len(self._arms) != 2:
            raise Error("active_jacobian() is defined here for two-arm devices")
        cols = []
        for k, a in enumerate(self._arms):
            j = a.jacobian(None)
            for c, act in enumerate(a.coordinate_active):
                if act:
                    cols.append(j[:, c] * (1 if k == 0 else -1))
        return sp.Matrix.hstack(*cols)

    def singularity_factors(self) -> dict[str, list[tuple[sp.Expr, int]]]:
        """The singularity conditions, each as ``[(factor, multiplicity), …]`` (constant factors
        first, then the joint-dependent ones; their product is the condition):

        - ``"det_Ja"``: ``det J_a`` (square ``J_a`` only; the paper's first test);
        - ``"<arm>.serial"``: the determinant of the wrist centre's Jacobian with respect to the
          arm's active joints (3 actives; the stretched elbow is one factor, the wrist centre on
          the first joint's axis another);
        - ``"<arm>.stretched"``: the factors of ``"<arm>.serial"`` that depend on the last active
          joint alone (the elbow: ``cos q3`` for a PHANToM);
        - ``"<arm>.wrist_lock"``: ``det[z_a z_b z_c]`` of the arm's first three passive revolute
          axes (the U-joint's gimbal lock: the handle axis in line with the first U-joint axis).
        """
        if "factors" in self._cache:
            return dict(self._cache["factors"])
        out: dict[str, list[tuple[sp.Expr, int]]] = {}
        if self.is_device and len(self._arms) == 2:
            ja = self.active_jacobian()
            if ja.rows == ja.cols:
                out["det_Ja"] = _factored_det(ja, self.active_joints())
        for a in self._arms:
            centres = self.wrist_centres() if self.is_device else {a.name: self._arm_wrist(a)}
            w = centres[a.name]
            act = [i for i, j in enumerate(a.joints) if j.active]
            if w is not None and len(act) == 3:
                cols = []
                for i in act:
                    z, o = a.axis_line(i)
                    cols.append(z if a.joints[i].kind == "prismatic" else simplify(_cross(z, w - o)))
                vars_ = [a.coordinates[a.joints[i].coordinate] for i in act]
                serial = _factored_det(sp.Matrix.hstack(*cols), vars_)
                out[f"{a.name}.serial"] = serial
                # The stretched (or folded) elbow: the factors that depend on the last active
                # joint alone — the angle between upper arm and forearm.
                elbow = [(f, k) for f, k in serial if f.free_symbols & set(a.coordinates) == {vars_[-1]}]
                if elbow:
                    out[f"{a.name}.stretched"] = elbow
            passive = [i for i in self._passive_indices(a) if a.joints[i].kind == "revolute"]
            if len(passive) >= 3:
                i0 = passive[0]
                # In joint i0's pre-motion frame (the determinant is rotation-invariant, and
                # i0's own motion turns every later axis about its own).
                f = sp.eye(4)
                axes = [a.joints[i0].axis]
                for i in range(i0 + 1, passive[2] + 1):
                    f = simplify(f * a.joints[i].placement)
                    if i in passive[1:3]:
                        axes.append(simplify(f[:3, :3] * a.joints[i].axis))
                    f = simplify(f * a.motion(i))
                vars_ = sorted(sp.Matrix.hstack(*axes).free_symbols & set(a.coordinates), key=str)
                out[f"{a.name}.wrist_lock"] = _factored_det(sp.Matrix.hstack(*axes), vars_)
        self._cache["factors"] = out
        return dict(out)

    def _arm_wrist(self, a: _Arm) -> Optional[sp.Matrix]:
        w = self._wrist(a)
        if w is None:
            return None
        i, p0 = w
        f = a.premotion[i]
        return simplify(f[:3, :3] * p0 + f[:3, 3])

    def singularities(self) -> dict[str, sp.Expr]:
        """``{name: factored expression}`` of :meth:`singularity_factors` (``"det_Ja"``,
        ``"<arm>.serial"``, ``"<arm>.stretched"``, ``"<arm>.wrist_lock"``): each vanishes exactly on its singular set.
        For the HD², ``det_Ja`` has the factor ``sin(A.q1 − B.q1)`` (equal base yaws) up to sign."""
        return {name: sp.Mul(*[f ** m for f, m in fs]) for name, fs in self.singularity_factors().items()}

    # -- numbers ---------------------------------------------------------------------------

    def cse(self, exprs: Any) -> tuple[list[tuple[sp.Symbol, sp.Expr]], list[Any]]:
        """Common subexpressions of ``exprs`` (``sympy.cse``): ``(replacements, reduced)``, the
        shared terms ``t0, t1, …`` and the expressions rewritten with them."""
        return sp.cse(exprs, symbols=sp.numbered_symbols("t"), optimizations="basic")  # type: ignore[no-any-return]

    def symbols(self) -> list[sp.Symbol]:
        """Every free symbol's order for evaluation: the joints (core order), then the parameters."""
        return self.all_joints() + list(self._parameters.values())

    def lambdify(self, expr: Any) -> Any:
        """A numpy function ``f(q, p=None)`` of ``expr``: ``q`` the concatenated joint vector (or a
        list of per-arm vectors), ``p`` the parameter values in :attr:`parameters` order (default:
        the nominal :attr:`values`). Built with ``sympy.lambdify`` and common subexpressions."""
        key = ("lambdify", sp.ImmutableMatrix(expr) if isinstance(expr, sp.MatrixBase) else sp.sympify(expr))
        f = self._cache.get(key)
        if f is None:
            f = sp.lambdify(self.symbols(), expr, modules="numpy", cse=True)
            self._cache[key] = f
        nq = len(self.all_joints())
        nominal = [self._values[n] for n in self._parameters]

        def call(q: Any, p: Optional[Sequence[float]] = None) -> Any:
            flat = np.concatenate([np.ravel(np.asarray(x, dtype=float)) for x in q]) \
                if isinstance(q, (list, tuple)) and q and np.ndim(q[0]) > 0 else np.ravel(np.asarray(q, dtype=float))
            if flat.size != nq:
                raise Error(f"q: expected {nq} joint values, got {flat.size}")
            params = nominal if p is None else list(p)
            if len(params) != len(nominal):
                raise Error(f"p: expected {len(nominal)} parameter values, got {len(params)}")
            out = f(*flat, *params)
            return np.asarray(out, dtype=float)

        return call

    def evaluate(self, expr: Any, q: Any, p: Optional[Sequence[float]] = None) -> Any:
        """``expr`` at joint values ``q`` and parameters ``p`` (default nominal), as floats."""
        return self.lambdify(expr)(q, p)

    def latex(self, expr: Any, **options: Any) -> str:
        """LaTeX of ``expr`` (``sympy.latex``; joint ``A.q1`` prints as ``q_{1}^{A}``, parameter
        ``A.row2.a`` as ``a_{2}^{A}``)."""
        return str(sp.latex(expr, symbol_names=self._latex_names(), **options))

    def _latex_names(self) -> dict[sp.Symbol, str]:
        names: dict[sp.Symbol, str] = {}
        for s in self.all_joints():
            arm, _, joint = str(s).rpartition(".")
            base, digits = joint.rstrip("0123456789"), joint[len(joint.rstrip("0123456789")):]
            sub = f"_{{{digits}}}" if digits else ""
            sup = f"^{{{arm}}}" if arm else ""
            names[s] = f"{_latex_word(base)}{sub}{sup}"
        for n, s in self._parameters.items():
            parts = n.split(".")
            if len(parts) >= 2 and parts[-2].startswith("row"):
                key = {"alpha": "\\alpha", "theta": "\\theta"}.get(parts[-1], parts[-1])
                arm = parts[0] if len(parts) == 3 else ""
                names[s] = f"{key}_{{{parts[-2][3:]}}}" + (f"^{{{arm}}}" if arm else "")
            elif "." not in n:
                base = n.rstrip("0123456789")
                digits = n[len(base):]
                names[s] = f"{base}_{{{digits}}}" if digits and base else n
            else:
                names[s] = "\\mathrm{" + n.replace("_", "\\_") + "}"
        return names

    def code(self, exprs: Any, lang: str = "rust", name: str = "hd2_kernel") -> Any:
        """Generated source for ``exprs`` (an expression, a matrix, or a ``{name: …}`` dict):
        ``lang`` ``"rust"`` (no dependencies), ``"c"`` (C99, libm) or ``"python"`` (plain
        ``math``). Returns a :class:`~hd2.symbolic.Generated` with the source, the input and
        output layout and the operation counts."""
        from ._codegen import generate

        return generate(self, exprs, lang=lang, name=name)

    def __repr__(self) -> str:
        kind = "device" if self.is_device else "arm"
        return f"<hd2.symbolic.Model {kind} '{self.name}': arms {self.arm_names}, parameters {list(self._parameters)}>"


def _latex_word(s: str) -> str:
    return s if len(s) <= 1 else "\\mathrm{" + s.replace("_", "\\_") + "}"


def _factored_det(m: sp.Matrix, variables: Sequence[sp.Symbol]) -> list[tuple[sp.Expr, int]]:
    """The factors of ``det m``: sines and cosines of the variables become polynomial unknowns
    (after expanding sums of angles), the polynomial determinant is factored, and each factor is
    mapped back and recombined (TR10i). The factorisation is over polynomials, blind to
    ``sin² + cos² = 1``, so it is tried on the entries as they come and on their normal form,
    and the one with more joint-dependent factors wins. Constant factors first."""
    subs, back = {}, {}
    for v in variables:
        s, c = sp.Dummy(f"s_{v}"), sp.Dummy(f"c_{v}")
        subs[sp.sin(v)], subs[sp.cos(v)] = s, c
        back[s], back[c] = sp.sin(v), sp.cos(v)
    best: Optional[tuple[int, int, list[tuple[sp.Expr, int]]]] = None
    raw = m.applyfunc(lambda e: sp.expand(sp.expand_trig(e)))
    for entries in (raw, raw.applyfunc(_reduce_squares)):
        poly = entries.xreplace(subs)
        if poly.has(*variables):
            raise Error("the matrix depends on its variables other than through their sines and cosines")
        det = sp.expand(poly.det(method="berkowitz"))
        coeff, factors = sp.factor_list(det)
        constant: list[tuple[sp.Expr, int]] = [] if coeff == 1 else [(sp.sympify(coeff), 1)]
        varying: list[tuple[sp.Expr, int]] = []
        for f, mult in factors:
            e = TR10i(_reduce_squares(sp.expand(f.xreplace(back))))
            if e.is_Number:
                if e ** mult != 1:
                    constant.append((e ** mult, 1))
            else:
                (varying if e.has(*variables) else constant).append((e, int(mult)))
        score = (len(varying), -sum(sp.count_ops(f) for f, _ in varying))
        if best is None or score > best[:2]:
            best = (score[0], score[1], constant + varying)
    assert best is not None
    return best[2]


def _reduce_poly_squares(e: sp.Expr, s: sp.Symbol, c: sp.Symbol) -> sp.Expr:
    """``e`` with every power of ``s`` above 1 reduced by ``s² = 1 − c²``."""
    p = sp.Poly(e, s)
    out = sp.Integer(0)
    for (k,), coeff in p.terms():
        out += coeff * (1 - c**2) ** (k // 2) * s ** (k % 2)
    return sp.expand(out)


# --------------------------------------------------------------------------------------------
# Building models
# --------------------------------------------------------------------------------------------

def _parameter_names(structures: list[dict[str, Any]], prefixed: bool, with_base: bool) -> list[str]:
    names = []
    for s in structures:
        pre = f"{s['name']}." if prefixed else ""
        if s["dh"] is not None:
            for i in range(len(s["dh"]["rows"])):
                names += [f"{pre}row{i}.{k}" for k in _DH_KEYS]
        if with_base:
            names += [f"{pre}base.{k}" for k in _BASE_KEYS]
    return names


def _resolve(symbols: SymbolSpec, known: list[str]) -> dict[str, sp.Expr]:
    """``{parameter name: expression}`` from names, glob patterns or a ``{pattern: expr}`` map."""
    if symbols is None:
        return {}
    if isinstance(symbols, str):
        symbols = [symbols]
    items: Iterable[tuple[str, Any]]
    items = symbols.items() if isinstance(symbols, Mapping) else ((s, None) for s in symbols)
    out: dict[str, sp.Expr] = {}
    for pattern, expr in items:
        if not isinstance(pattern, str):
            raise Error(f"symbols: expected parameter names or patterns, got {pattern!r}")
        hits = [n for n in known if fnmatch.fnmatchcase(n, pattern)]
        if not hits:
            sample = ", ".join(known[:8]) + (", …" if len(known) > 8 else "")
            raise Error(f"unknown parameter '{pattern}': no parameter matches (known: {sample})")
        for n in hits:
            if expr is None:
                out[n] = sp.Symbol(n, real=True)
            elif isinstance(expr, str):
                # A symbol's name: an identifier, dots allowed ("A.row1.a"), not an expression
                # ('L2 + ' once made a symbol of that name).
                if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_.]*", expr):
                    raise Error(
                        f"symbols: {pattern!r} → {expr!r} is not a symbol name (letters, digits, "
                        "'_' and '.'); give a SymPy expression instead of a string for anything else"
                    )
                out[n] = sp.Symbol(expr, real=True)
            else:
                # A SymPy expression or a plain number; anything else (an object, bytes, a list,
                # a bool, NaN or ∞) is refused by name rather than passed to sympify's own errors.
                try:
                    value = sp.sympify(expr, strict=True)
                except (sp.SympifyError, TypeError, ValueError) as err:
                    raise Error(f"symbols: {pattern!r} → {expr!r} is neither a symbol name nor a SymPy "
                                f"expression ({type(err).__name__})") from None
                if (isinstance(expr, bool) or not isinstance(value, sp.Expr)
                        or value.has(sp.nan, sp.zoo, sp.oo, -sp.oo)):
                    raise Error(f"symbols: {pattern!r} → {expr!r} is not a finite SymPy expression")
                out[n] = value
    return out


def _nominal_values(chosen: dict[str, sp.Expr], numeric: dict[str, float]) -> tuple[dict[str, sp.Symbol], dict[str, float]]:
    """The parameters (free symbols of the chosen expressions, in first-use order) and their
    nominal values solved from the numeric model (each expression must be ``k·symbol``)."""
    params: dict[str, sp.Symbol] = {}
    values: dict[str, float] = {}
    for name, e in chosen.items():
        for s in sorted(e.free_symbols, key=str):
            params.setdefault(str(s), s)
        syms = list(e.free_symbols)
        if len(syms) != 1:
            raise Error(f"symbols: '{name}' maps to {e}, which is not a multiple of one symbol")
        s = syms[0]
        k = sp.simplify(e / s)
        if k.free_symbols or k == 0:
            raise Error(f"symbols: '{name}' maps to {e}, which is not a multiple of one symbol")
        v = numeric[name] / float(k)
        old = values.get(str(s))
        if old is not None and abs(old - v) > 1e-12 * max(1.0, abs(v)):
            raise Error(f"symbols: {s} would be both {old} and {v} (from '{name}')")
        values[str(s)] = v
    return params, values


def _build_arm(s: dict[str, Any], label: str, prefix: str, chosen: dict[str, sp.Expr],
               base: sp.Matrix, handle: sp.Matrix) -> _Arm:
    coords = [sp.Symbol(f"{prefix}{c}", real=True) for c in s["coordinates"]]
    joints_in = s["joints"]
    coordinate_active = [False] * len(coords)
    carriers: dict[int, bool] = {}
    for i, j in enumerate(joints_in):
        c = s["coupling"][i][0]
        if c not in carriers or s["coupling"][i][1:] == (1.0, 0.0):
            carriers[c] = bool(j["active"])
    for c, act in carriers.items():
        coordinate_active[c] = act
    dh = s["dh"]
    joints: list[_Joint] = []
    if dh is not None:
        rows = dh["rows"]
        param = f"{label}." if label else ""

        def value(i: int, key: str) -> sp.Expr:
            n = f"{param}row{i}.{key}"
            if n in chosen:
                return chosen[n]
            x = float(rows[i][key])
            return _angle(x) if key in ("alpha", "theta") else _number(x)

        placed, trailing = _dh_joints(rows, dh["convention"], value)
        sym_rows = [dict(r, **{k: value(i, k) for k in _DH_KEYS}) for i, r in enumerate(rows)]
        for i, ((placement, offset), j) in enumerate(zip(placed, joints_in)):
            c, m, b = s["coupling"][i]
            joints.append(_Joint(j["name"], j["kind"], bool(j["active"]), placement,
                                 sp.Matrix([0, 0, 1]), offset, int(c), _number(m), _number(b)))
        tip = trailing * _exact_pose(dh["extra_tip"])
        dh_info: Optional[tuple[str, list[dict[str, Any]], sp.Matrix]] = (dh["convention"], sym_rows, _exact_pose(dh["extra_tip"]))
    else:
        for i, j in enumerate(joints_in):
            c, m, b = s["coupling"][i]
            axis = sp.Matrix([_snap_unit(float(x)) for x in j["axis"]])
            off = _angle(float(j["offset"])) if j["kind"] == "revolute" else _number(float(j["offset"]))
            joints.append(_Joint(j["name"], j["kind"], bool(j["active"]), _exact_pose(j["placement"]),
                                 axis, off, int(c), _number(m), _number(b)))
        tip = _exact_pose(s["tip"])
        dh_info = None
    return _Arm(s["name"], label, joints, coords, coordinate_active, tip, base, handle, dh_info)


def _base_pose(label: str, numeric: Any, chosen: dict[str, sp.Expr]) -> sp.Matrix:
    """``world_from_base``; symbolic ``<arm>.base.x|y|z`` are the base origin's coordinates and
    ``rx|ry|rz`` (nominal 0) rotate the base about world axes through its origin:
    ``R = Rx(rx) Ry(ry) Rz(rz) R_0``."""
    pose = _exact_pose(numeric)
    keys = [f"{label}.base.{k}" for k in _BASE_KEYS]
    if not any(k in chosen for k in keys):
        return pose
    t = sp.Matrix([chosen.get(keys[i], pose[i, 3]) for i in range(3)])
    r = pose[:3, :3]
    angles = [chosen.get(keys[3 + i], sp.Integer(0)) for i in range(3)]
    rot = _rot(sp.Matrix([1, 0, 0]), angles[0]) * _rot(sp.Matrix([0, 1, 0]), angles[1]) * _rot(sp.Matrix([0, 0, 1]), angles[2])
    return _homogeneous(rot * r, t)


def _numeric_parameters(structures: list[dict[str, Any]], bases: Optional[list[Any]], prefixed: bool) -> dict[str, float]:
    out = {}
    for k, s in enumerate(structures):
        pre = f"{s['name']}." if prefixed else ""
        if s["dh"] is not None:
            for i, r in enumerate(s["dh"]["rows"]):
                for key in _DH_KEYS:
                    out[f"{pre}row{i}.{key}"] = float(r[key])
        if bases is not None:
            b = np.asarray(bases[k], dtype=float)
            for i, key in enumerate(("x", "y", "z")):
                out[f"{pre}base.{key}"] = float(b[i, 3])
            for key in ("rx", "ry", "rz"):
                out[f"{pre}base.{key}"] = 0.0
    return out


MAX_PARAMETERS = 16
"""Symbolic parameters :func:`model` builds by default (past it: an error saying how to ask)."""
MAX_JOINTS = 12
"""Joints per arm :func:`model` builds by default (a real arm has at most 7 or 8)."""


def _check_size(structures: list[dict[str, Any]], chosen: Mapping[str, Any], max_parameters: int,
                max_joints: int) -> None:
    """Refuses a model whose closed forms would take minutes: every symbolic parameter and
    every joint multiplies the expressions (``model(dev, ['*'])`` on the HD², 60 parameters,
    and a 30-joint arm each ran past two minutes)."""
    for what, value in (("max_parameters", max_parameters), ("max_joints", max_joints)):
        if not isinstance(value, int) or isinstance(value, bool) or value < 1:
            raise Error(f"symbolic.model: {what} must be a positive integer, got {value!r}")
    symbolic = {str(v) for v in chosen.values()} if isinstance(chosen, Mapping) else set()
    n = len(chosen)
    if n > max_parameters:
        raise Error(f"symbolic.model: {n} symbolic parameters ({len(symbolic)} symbols), more than "
                    f"{max_parameters}: the closed forms grow with each one and would take minutes; "
                    f"choose fewer, or pass max_parameters={n} to build them anyway")
    for s in structures:
        j = len(s["joints"])
        if j > max_joints:
            raise Error(f"symbolic.model: arm '{s['name']}' has {j} joints, more than {max_joints}: "
                        f"its closed forms would take minutes; pass max_joints={j} to build them anyway")


def model(source: Union[Device, Arm], symbols: SymbolSpec = None, *,
          max_parameters: int = MAX_PARAMETERS, max_joints: int = MAX_JOINTS) -> Model:
    """A symbolic model of a device or an arm.

    Joint variables are symbols named like the core's joints (``A.q1``; an arm's own joint
    names). ``symbols`` chooses the symbolic parameters by their names in
    ``dev.parameter_names`` (``"A.row2.a"``; for an arm, ``"row2.a"``), glob patterns
    (``"*.row3.d"``, ``"A.row*.a"``), or a ``{pattern: symbol name or expression}`` map that
    shares one symbol between parameters (``{"*.row1.a": "L2", "A.row5.d": -L7}``); every
    other parameter keeps its numeric value (exact where it is a short decimal or a multiple
    of π/12). Errors: an unknown name or a pattern matching nothing (``hd2.Error``), and a model
    past ``max_parameters`` symbolic parameters or ``max_joints`` joints in one arm (its closed
    forms would take minutes; raise the limits to build it anyway)."""
    if isinstance(source, Device):
        structures = [a.structure() for a in source.arms]
        bases = source.base_poses
        handles = source.handle_poses
        known = _parameter_names(structures, True, True)
        chosen = _resolve(symbols, known)
        _check_size(structures, chosen, max_parameters, max_joints)
        numeric = _numeric_parameters(structures, bases, True)
        params, values = _nominal_values(chosen, numeric)
        arms = [
            _build_arm(s, s["name"], f"{s['name']}.", chosen, _base_pose(s["name"], bases[k], chosen),
                       _exact_pose(handles[k]))
            for k, s in enumerate(structures)
        ]
        return Model(source.name, arms, params, values, source, None)
    if isinstance(source, Arm):
        s = source.structure()
        known = _parameter_names([s], False, False)
        chosen = _resolve(symbols, known)
        _check_size([s], chosen, max_parameters, max_joints)
        numeric = _numeric_parameters([s], None, False)
        params, values = _nominal_values(chosen, numeric)
        arm = _build_arm(s, "", "", chosen, sp.eye(4), sp.eye(4))
        return Model(source.name, [arm], params, values, None, source)
    raise Error(f"symbolic.model: expected an hd2.Device or hd2.Arm, got {type(source).__name__}")


HD2_SYMBOLS = ("L1", "L2", "L3", "L6", "L7")
"""The paper's link-length names of the HD² preset, shared by both arms."""


def hd2(symbols: Sequence[str] = HD2_SYMBOLS, **values: float) -> Model:
    """The HD² preset with the paper's names shared by both arms: ``L1 = d1``, ``L2 = a2``,
    ``L3 = d4``, ``L6 = a5``, ``L7`` (``d6 = −L7`` on arm A, ``+L7`` on arm B). ``symbols`` picks
    which of them stay symbolic; keyword values (``L6=0``) set the others' numbers (metres; the
    preset's defaults otherwise) — ``hd2(L6=0)`` is the paper's case with a closed-form
    compatibility row. The spacing of the bases stays numeric (``spacing=`` sets it)."""
    unknown = sorted(set(values) - set(HD2_SYMBOLS) - {"spacing"})
    if unknown:
        raise Error(f"unknown HD² dimension(s) {unknown}: use {', '.join(HD2_SYMBOLS)}, spacing")
    bad = sorted(set(symbols) - set(HD2_SYMBOLS))
    if bad:
        raise Error(f"unknown HD² symbol(s) {bad}: use {', '.join(HD2_SYMBOLS)}")
    dims = {k.lower(): float(v) for k, v in values.items()}
    dev = Device.hd2(**dims) if dims else Device.hd2()
    table = {"L1": ["*.row0.d"], "L2": ["*.row1.a"], "L3": ["*.row3.d"], "L6": ["*.row4.a"], "L7": []}
    mapping: dict[str, Union[str, sp.Expr]] = {}
    for name in symbols:
        if name in values:
            continue
        length = sp.Symbol(name, nonnegative=True)  # a length: sqrt(L7**2) is L7
        for pattern in table[name]:
            mapping[pattern] = length
        if name == "L7":
            mapping["A.row5.d"] = -length
            mapping["B.row5.d"] = length
    m = model(dev, mapping)
    m.name = "HD2 (paper symbols)"
    return m
