"""The binding surface of hd2.lie: names, shapes, dtypes, errors, one numeric round trip per
function. The math itself is tested once, in Rust (tests/lie_identities.rs)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hd2
from hd2 import lie

finite = st.floats(-3.0, 3.0, allow_nan=False, allow_infinity=False)
twists = st.lists(finite, min_size=6, max_size=6).map(np.array)
rotvecs = st.lists(st.floats(-1.8, 1.8), min_size=3, max_size=3).map(np.array)


def test_version_and_public_names():
    assert isinstance(hd2.__version__, str) and hd2.__version__.count(".") == 2
    for name in ["skew", "unskew", "hat", "vee", "exp", "log", "exp_so3", "log_so3",
                 "inverse", "adjoint", "left_jacobian", "right_jacobian"]:
        assert callable(getattr(lie, name)), name


def test_skew_by_hand_and_unskew():
    w = np.array([1.0, 2.0, 3.0])
    x = np.array([-1.0, 0.5, 4.0])
    W = lie.skew(w)
    assert W.shape == (3, 3) and W.dtype == np.float64
    np.testing.assert_allclose(W @ x, np.cross(w, x), atol=1e-15)
    np.testing.assert_array_equal(lie.unskew(W), w)


def test_integer_and_list_input_is_converted():
    W = lie.skew([1, 2, 3])
    assert W.dtype == np.float64
    assert lie.hat(np.arange(6)).shape == (4, 4)


@given(twists)
@settings(max_examples=50, deadline=None)
def test_hat_vee_and_exp_log_round_trip(xi):
    np.testing.assert_array_equal(lie.vee(lie.hat(xi)), xi)
    T = lie.exp(xi)
    assert T.shape == (4, 4)
    np.testing.assert_allclose(lie.exp(lie.log(T)), T, atol=1e-12)


@given(rotvecs)
@settings(max_examples=50, deadline=None)
def test_so3_round_trip(w):
    R = lie.exp_so3(w)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
    np.testing.assert_allclose(lie.log_so3(R), w, atol=1e-12)


def test_log_at_exactly_pi():
    a = np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0)
    R = 2.0 * np.outer(a, a) - np.eye(3)
    w = lie.log_so3(R)
    assert abs(np.linalg.norm(w) - math.pi) < 1e-15
    np.testing.assert_allclose(lie.exp_so3(w), R, atol=1e-12)


def test_exp_against_scipy_free_series():
    xi = np.array([0.3, -0.2, 0.9, 1.0, -2.0, 0.5])
    X = lie.hat(xi)
    series, term = np.eye(4), np.eye(4)
    for k in range(1, 40):
        term = term @ X / k
        series = series + term
    np.testing.assert_allclose(lie.exp(xi), series, atol=1e-13)


def test_inverse_and_adjoint():
    T = lie.exp([0.4, 0.1, -0.7, 0.3, 0.2, -1.0])
    np.testing.assert_allclose(lie.inverse(T) @ T, np.eye(4), atol=1e-14)
    xi = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    lhs = lie.adjoint(T) @ xi
    rhs = lie.vee(T @ lie.hat(xi) @ lie.inverse(T))
    np.testing.assert_allclose(lhs, rhs, atol=1e-14)
    assert lie.adjoint(T).shape == (6, 6)
    w = np.array([1.0, -1.0, 0.5, 2.0, 0.0, 1.0])
    assert abs((lie.coadjoint(T) @ w) @ (lie.adjoint(T) @ xi) - w @ xi) < 1e-13


def test_jacobians_relation_and_finite_differences():
    xi = np.array([0.5, -0.3, 0.8, 0.2, 0.1, -0.4])
    Jl, Jr = lie.left_jacobian(xi), lie.right_jacobian(xi)
    assert Jl.shape == Jr.shape == (6, 6)
    np.testing.assert_allclose(Jl, lie.adjoint(lie.exp(xi)) @ Jr, atol=1e-13)
    np.testing.assert_allclose(Jl @ lie.left_jacobian_inverse(xi), np.eye(6), atol=1e-13)
    np.testing.assert_allclose(Jr @ lie.right_jacobian_inverse(xi), np.eye(6), atol=1e-13)
    Ti, h = lie.inverse(lie.exp(xi)), 1e-6
    fd = np.column_stack([
        (lie.log(Ti @ lie.exp(xi + h * e)) - lie.log(Ti @ lie.exp(xi - h * e))) / (2 * h)
        for e in np.eye(6)
    ])
    np.testing.assert_allclose(fd, Jr, atol=1e-8)


@pytest.mark.parametrize(
    "func, arg, needle",
    [
        (lie.exp, np.zeros(5), "xi: expected shape (6,), got (5,)"),
        (lie.hat, np.zeros((6, 1)), "expected shape (6,)"),
        (lie.skew, [1.0, float("nan"), 0.0], "non-finite"),
        (lie.exp, [0, 0, 0, 0, 0, float("inf")], "non-finite"),
        (lie.log, np.zeros((4, 4)), "last row"),
        (lie.log, np.diag([1.0, 1.0, -1.0, 1.0]), "reflection"),
        (lie.inverse, np.diag([2.0, 1.0, 1.0, 1.0]), "not orthonormal"),
        (lie.adjoint, np.eye(3), "T: expected shape (4, 4), got (3, 3)"),
        (lie.log_so3, np.ones((3, 3)), "not orthonormal"),
        (lie.unskew, np.eye(3), "not skew-symmetric"),
        (lie.vee, np.eye(4), "last row"),
        (lie.exp, ["a", "b", "c", "d", "e", "f"], "cannot be read as a float64 array"),
        (lie.left_jacobian, None, "xi: expected a float64 array of shape (6,), got None"),
    ],
)
def test_bad_input_raises_value_error_naming_the_problem(func, arg, needle):
    with pytest.raises(ValueError) as info:
        func(arg)
    assert needle in str(info.value)


def test_huge_rotation_vectors_and_singular_jacobians():
    # Issue 14: |ω| > 1.3e154 gave NaN; the inverse Jacobians at |ω| = 2πk gave 1e16-sized
    # entries instead of an error.
    for scale in (1e100, 1e200, 1e307):
        T = lie.exp(np.array([0.0, 0.6, 0.8, 0.3, 0.1, -0.2]) * np.array([scale] * 3 + [1.0] * 3))
        assert np.isfinite(T).all()
        R = T[:3, :3]
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
        np.testing.assert_allclose(R @ [0.0, 0.6, 0.8], [0.0, 0.6, 0.8], atol=1e-12)
    for k in (1, 2):
        xi = np.array([0.0, 0.0, 2 * np.pi * k, 1.0, 0.0, 0.0])
        with pytest.raises(hd2.SingularError, match="multiple of 2π"):
            lie.left_jacobian_inverse(xi)
        with pytest.raises(hd2.SingularError):
            lie.right_jacobian_inverse(xi)
    xi = np.array([0.1, -0.2, 3.0, 1.0, 0.5, 0.0])
    np.testing.assert_allclose(lie.left_jacobian(xi) @ lie.left_jacobian_inverse(xi), np.eye(6), atol=1e-9)


def test_huge_handle_axis_is_a_direction():
    dev = hd2.Device.hd2()
    home = dev.home
    h = dev.handle_pose(0, home[0])
    axis = h[:3, 2]
    a = dev.inverse(h[:3, 3], axis, guess=home)
    b = dev.inverse(h[:3, 3], axis * 1e300, guess=home)
    np.testing.assert_allclose(b.handle_pose, a.handle_pose, atol=1e-12)
