"""Property tests through singular configurations (issue 14): random closed configurations of
the HD² driven exactly onto each singular set — found by hd2.symbolic from the factored
conditions, then checked closed by the core — give finite outputs and the right class, the
inverse kinematics reaches poses a hair from the singular set, and a servo loop driven through
a singular configuration never outputs NaN."""

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import hd2

sp = pytest.importorskip("sympy")
from hd2 import symbolic  # noqa: E402

SETTINGS = settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.fixture(scope="module")
def m():
    return symbolic.hd2()


@pytest.fixture(scope="module")
def dev():
    return hd2.Device.hd2()


def _conditions(m):
    a, b = m.joints("A"), m.joints("B")
    return {
        # name: (factor, class the core must report)
        "stretched elbow A": (sp.cos(a[2]), "serial"),
        "stretched elbow B": (sp.cos(b[2]), "serial"),
        "wrist over A's base axis": (m.parameters["L2"] * sp.cos(a[1]) + m.parameters["L3"] * sp.sin(a[1] + a[2]), "serial"),
        "forearm A along the handle (U-joint lock)": (sp.cos(a[4]), "serial"),
        "forearm B along the handle (U-joint lock)": (sp.cos(b[4]), "serial"),
        "equal base yaws": (sp.sin(a[0] - b[0]), "regular"),
    }


def _on(m, factor, seed):
    try:
        return symbolic.zero_set(m, factor, seed=seed, attempts=3)
    except hd2.NotConvergedError:
        assume(False)


def _finite(a):
    for key in ("passive_jacobian", "active_jacobian", "device_jacobian", "compatibility"):
        assert np.all(np.isfinite(getattr(a, key))), key
    sv = a.singular_values
    for v in (sv.active, sv.passive, sv.device, sv.passive_rate_map):
        assert np.all(np.isfinite(v))


@pytest.mark.parametrize("name", list(_conditions(symbolic.hd2())))
@SETTINGS
@given(seed=st.integers(0, 10_000))
def test_exactly_on_each_singular_set(m, dev, name, seed):
    factor, expected = _conditions(m)[name]
    q = _on(m, factor, seed)
    assert abs(float(m.evaluate(factor, q))) < 1e-13
    assert dev.closure_residual(q) < 1e-12
    a = dev.analyze(q)
    _finite(a)
    assert a.classification == expected, (name, a.classification)
    if expected == "serial":
        assert a.condition == np.inf or a.condition > 1e10
    # Statics: torques either answer finitely or refuse with SingularError, never NaN.
    try:
        tau = dev.torques(q, [0, 0, 0, 0.2, 0, 1.0])
        assert np.all(np.isfinite(tau))
    except hd2.SingularError:
        assert expected == "serial"


@SETTINGS
@given(seed=st.integers(0, 10_000), eps=st.sampled_from([1e-12, 1e-10, 1e-8]))
def test_inverse_a_hair_from_the_wrist_lock(m, dev, seed, eps):
    # A reachable pose eps rad from the U-joint lock: the IK converges (it stalled at a 6.5e-11
    # residual and reported the pose unreachable before the near-singular step).
    q = _on(m, sp.cos(m.joints("A")[4]), seed)
    h = dev.handle_pose(0, q[0])
    p, axis = h[:3, 3], h[:3, 2]
    d = np.cross(axis, [0.3, 0.5, 0.8])
    tilted = axis + eps * d / np.linalg.norm(d)
    s = dev.inverse(p, tilted / np.linalg.norm(tilted))
    assert s.closure_residual < 1e-12


@SETTINGS
@given(seed=st.integers(0, 10_000))
def test_servo_through_a_singular_configuration(m, dev, seed):
    # Motor angles swept linearly from home through a configuration on the U-joint lock and on:
    # every cycle outputs a finite pose and finite torques; only a cycle exactly on the lock may
    # refuse (SingularError: no torque renders a wrench along the lost direction), and the servo
    # then holds its last good configuration with zero torques and carries on.
    q = _on(m, sp.cos(m.joints("A")[4]), seed)
    act = [np.asarray(x)[arm.active] for x, arm in zip(q, dev.arms)]
    target = np.concatenate(act)
    home = np.concatenate([np.asarray(x)[arm.active] for x, arm in zip(dev.home, dev.arms)])
    servo = hd2.Servo(dev, squeeze=0.5)
    refused = []
    for t in np.linspace(0.0, 1.2, 61):
        try:
            pose, tau = servo.step(home + t * (target - home), [0, 0, 0, 0, 0, 1.0])
        except hd2.SingularError:
            refused.append(t)
            continue
        assert np.all(np.isfinite(pose)) and np.all(np.isfinite(tau))
        assert servo.closure_residual < 1e-9
    assert all(abs(t - 1.0) < 1e-9 for t in refused), refused
    pose, tau = servo.step(target + 0.2 * (target - home), [0, 0, 0, 0, 0, 1.0])
    assert np.all(np.isfinite(tau))
