"""Property tests through singular configurations (issue 14): random closed configurations of
the HD² driven exactly onto each singular set — found by hd2.symbolic from the factored
conditions, then checked closed by the core — give finite outputs and the right class, the
inverse kinematics reaches poses a hair from the singular set, and a servo loop driven through
a singular configuration never outputs NaN. The parallel singularity of a handle offset L6 ≠ 0
has no closed-form factor; it is found numerically (σ_min of the passive Jacobian to round-off)
on random dimensions."""

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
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
# Seed 794: past the lock (t = 1.10, 1.14) the warm-started Newton did not converge in 20
# iterations (the floated motor chosen at the held cycle); the servo now retries cold.
@example(seed=794)
# Seed 6959: one cycle just past the lock (t = 1.04) needed 22 Newton iterations cold; the cold
# retry now has three times the warm budget.
@example(seed=6959)
def test_servo_through_a_singular_configuration(m, dev, seed):
    # Motor angles swept linearly from home through a configuration on the U-joint lock and on:
    # every cycle outputs a finite pose and finite torques; only a cycle exactly on the lock may
    # refuse (SingularError: no torque renders a wrench along the lost direction), and the servo
    # then holds its last good configuration with zero torques and carries on.
    q = _on(m, sp.cos(m.joints("A")[4]), seed)
    act = [np.asarray(x)[arm.active] for x, arm in zip(q, dev.arms)]
    target = np.concatenate(act)
    home = np.concatenate([np.asarray(x)[arm.active] for x, arm in zip(dev.home, dev.arms)])
    # The motor angles are interpolated linearly, so they are not quite consistent (up to
    # 0.05 rad): let the floated motor take that up.
    servo = hd2.Servo(dev, squeeze=0.5, max_floated_motion=float("inf"))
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


def _golden_min(f, a, b, tol=1e-16):
    """Golden-section minimum of a unimodal f on [a, b] (to ``tol`` relative)."""
    g = (np.sqrt(5.0) - 1.0) / 2.0
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = f(c), f(d)
    while abs(b - a) > tol * max(1.0, abs(a)):
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = f(d)
    return (a + b) / 2.0


def _parallel_singular(l6, l2, l3):
    """The HD² with a handle offset L6 ≠ 0 and link lengths L2, L3, driven exactly onto its
    parallel singularity: with the handle midway between the two bases, in the plane of both
    base axes and parallel to them (both arms planar in one plane), the smallest singular value
    of the passive Jacobian J_p has a zero along the height of the handle point, found by a scan
    and golden section. There the 5 passive twists are dependent and their null motion moves
    the handle (with L6 = 0 the same search ends on a serial configuration instead)."""
    dev = hd2.Device.hd2(l6=l6, l2=l2, l3=l3)
    y_mid = 0.5 * (dev.base_poses[0][1, 3] + dev.base_poses[1][1, 3])

    def at(z):
        return dev.inverse([0.0, y_mid, z], [0.0, 0.0, 1.0]).q

    def sigma(z):
        return dev.analyze(at(z)).singular_values.passive[-1]

    zs = np.linspace(-0.25, 0.0, 26)
    vals = []
    for z in zs:
        try:
            vals.append(sigma(z))
        except hd2.Error:
            vals.append(np.inf)
    i = int(np.argmin(vals))
    assume(0 < i < len(zs) - 1 and vals[i] < 0.02)
    z = _golden_min(sigma, zs[i - 1], zs[i + 1])
    # A local minimum of σ_min that is not a zero (the line misses the set there) is skipped.
    assume(sigma(z) < 1e-12)
    return dev, at(z), z


@SETTINGS
@given(seed=st.integers(0, 10_000))
def test_parallel_singularity_with_a_handle_offset(seed):
    # Issue 14, item 7: random dimensions (L6 in 1–4 cm, L2 and L3 within ±10 %) driven onto
    # the parallel singularity: σ_min(J_p) at round-off, class "parallel", every output finite,
    # statics either finite or refused with SingularError (never NaN); the IK converges a hair
    # from it; a servo passes through it; and with L6 = 0 the same pose is not "parallel".
    rng = np.random.default_rng(seed)
    l6 = rng.uniform(0.01, 0.04)
    l2, l3 = 0.215 * rng.uniform(0.9, 1.1), 0.17 * rng.uniform(0.9, 1.1)
    dev, q, z = _parallel_singular(l6, l2, l3)
    a = dev.analyze(q)
    assert dev.closure_residual(q) < 1e-12
    assert a.classification == "parallel", (l6, l2, l3, z, a.classification)
    _finite(a)
    for call in (lambda: dev.torques(q, [0, 0, 0, 0.2, 0, 1.0]), lambda: dev.wrench(q, np.ones(6))):
        try:
            assert np.all(np.isfinite(call()))
        except hd2.SingularError:
            pass
    y_mid = 0.5 * (dev.base_poses[0][1, 3] + dev.base_poses[1][1, 3])
    for eps in (1e-10, 1e-8):
        s = dev.inverse([0.0, y_mid, z + eps], [0.0, 0.0, 1.0])
        assert s.closure_residual < 1e-12
        near = dev.analyze(s.q)
        _finite(near)
        assert near.classification in ("parallel", "regular")
    # A haptic servo as the user moves the handle along the line through it (3 cm either side;
    # the motor angles from the IK): its FK from the motor angles recovers the handle height
    # to round-off on every cycle but the one exactly on the singularity, which may refuse
    # (SingularError); the loop stays closed and nothing is NaN.
    path, guess = [], None
    ts = np.linspace(-1.0, 1.0, 81)
    for t in ts:
        guess = dev.inverse([0.0, y_mid, z + 0.03 * t], [0.0, 0.0, 1.0], guess=guess).q
        path.append(np.concatenate([np.asarray(x)[arm.active] for x, arm in zip(guess, dev.arms)]))
    servo = hd2.Servo(dev, start=dev.inverse([0.0, y_mid, z - 0.03], [0.0, 0.0, 1.0]).q, squeeze=0.5)
    refused = []
    for t, motors in zip(ts, path):
        try:
            pose, tau = servo.step(motors, [0, 0, 0, 0, 0, 1.0])
        except hd2.SingularError:
            refused.append(t)
            continue
        assert np.all(np.isfinite(pose)) and np.all(np.isfinite(tau))
        assert abs(pose[2, 3] - (z + 0.03 * t)) < 1e-11, (t, pose[2, 3])
        assert servo.closure_residual < 1e-9
    assert all(abs(t) < 1e-9 for t in refused), refused
    flat = hd2.Device.hd2(l6=0.0, l2=l2, l3=l3)
    y0 = 0.5 * (flat.base_poses[0][1, 3] + flat.base_poses[1][1, 3])
    assert flat.analyze(flat.inverse([0.0, y0, z], [0.0, 0.0, 1.0]).q).classification != "parallel"
