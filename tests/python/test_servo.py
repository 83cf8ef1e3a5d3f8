"""hd2.Servo (issue 12): the haptic cycle from Python agrees with the Device API it replaces,
writes into out= arrays, and fails cleanly."""


import numpy as np
import pytest

import hd2


@pytest.fixture(scope="module")
def dev():
    return hd2.Device.hd2()


def actives(dev, q):
    return np.concatenate([np.asarray(qk)[arm.active] for arm, qk in zip(dev.arms, q)])


def circle(dev, n=60):
    """Consistent joint vectors along a 2 cm circle of the handle (the device's IK)."""
    home = dev.home
    c = dev.handle_pose(0, home[0])[:3, 3]
    axis = dev.handle_pose(0, home[0])[:3, 2]
    guess = home
    out = []
    for i in range(n):
        t = 0.1 * i
        p = c + 0.02 * np.array([np.cos(t) - 1, np.sin(t), 0.3 * np.sin(t)])
        st = dev.inverse(p, axis, guess=guess)
        guess = st.q
        out.append((p, st.q))
    return out


def test_servo_matches_the_device_api(dev):
    servo = hd2.Servo(dev, squeeze=2.0)
    assert servo.squeeze == 2.0
    c = dev.handle_pose(0, dev.home[0])[:3, 3]
    for p, q in circle(dev):
        w = np.concatenate([[0.01, 0.0, -0.02], 150.0 * (c - p)])
        pose, tau = servo.step(actives(dev, q), w)
        assert pose.shape == (4, 4) and tau.shape == (6,)
        np.testing.assert_allclose(pose[:3, 3], p, atol=1e-10)
        assert servo.closure_residual < 1e-12
        assert servo.floated_motion < 1e-9
        # The same torques as Device.torques at the servo's configuration (an independent
        # update and statics call), and the same configuration as the IK up to the idle spin.
        np.testing.assert_allclose(tau, dev.torques(servo.q, w, squeeze=2.0), atol=1e-10)
        an = dev.analyze(servo.q)
        np.testing.assert_allclose(servo.device_jacobian,
                                   an.system_jacobian @ an.admissible_basis, atol=1e-9)
        assert servo.dropped.shape == (6,)


def test_out_arrays_and_reuse(dev):
    servo = hd2.Servo(dev)
    a = actives(dev, dev.home)
    P, T = np.zeros((4, 4)), np.zeros(6)
    pose, tau = servo.step(a, np.zeros(6), out=(P, T))
    assert pose is P and tau is T
    fresh = hd2.Servo(dev).step(a, np.zeros(6))
    np.testing.assert_array_equal(P, fresh[0])
    with pytest.raises(hd2.Error, match=r"out\[1\]: expected shape \(6,\)"):
        servo.step(a, np.zeros(6), out=(P, np.zeros(5)))


def test_bad_input_and_recovery(dev):
    servo = hd2.Servo(dev)
    with pytest.raises(hd2.Error, match="call step"):
        servo.iterations
    a = actives(dev, dev.home)
    servo.step(a, np.zeros(6))
    q_good = [x.copy() for x in servo.q]
    bad = a.copy()
    bad[3] = np.nan
    with pytest.raises(hd2.Error, match=r"active: contains a non-finite value"):
        servo.step(bad, np.zeros(6))
    with pytest.raises(hd2.Error, match=r"active: expected shape \(6,\), got \(5,\)"):
        servo.step(a[:5], np.zeros(6))
    with pytest.raises(hd2.Error, match=r"wrench: expected shape \(6,\)"):
        servo.step(a, np.zeros(3))
    for x, y in zip(servo.q, q_good):
        np.testing.assert_array_equal(x, y)
    servo.step(a, np.zeros(6))
    assert servo.closure_residual < 1e-12
    with pytest.raises(hd2.Error, match="squeeze"):
        servo.squeeze = float("nan")
    with pytest.raises(hd2.Error, match="device: expected an hd2.Device"):
        hd2.Servo("not a device")
    with pytest.raises(hd2.Error, match="start"):
        hd2.Servo(dev, start=[np.zeros(3)])
    assert "Servo(device=" in repr(servo)


def test_a_failed_step_zeroes_the_out_torques(dev):
    """Issue 25: a failed step left the previous cycle's torques in `out`; a loop that catches
    the error and sends them kept pushing the user's hand."""
    servo = hd2.Servo(dev, squeeze=5.0)
    a = actives(dev, dev.home)
    P, T = np.zeros((4, 4)), np.zeros(6)
    w = np.array([0.0, 0.0, 0.0, 1.0, -2.0, 3.0])
    servo.step(a, w, out=(P, T))
    assert np.abs(T).max() > 0.1
    good_pose = P.copy()
    bad = a.copy()
    bad[0] = np.nan
    inconsistent = a.copy()
    inconsistent[1] += 0.3  # a reading 0.3 rad off: the floated motor would have to move
    failed = 0
    for args in ((bad, w), (a[:5], w), (a, w[:3]), (inconsistent, w), (a + 3.0, w)):
        servo.step(a, w, out=(P, T))
        assert np.abs(T).max() > 0.1
        try:
            servo.step(*args, out=(P, T))
        except hd2.Error:
            pass
        else:
            continue  # a step that succeeds (a far jump may converge) writes real torques
        failed += 1
        np.testing.assert_array_equal(T, np.zeros(6))
        np.testing.assert_array_equal(P, good_pose)
    assert failed >= 4
    with pytest.raises(hd2.Error, match="would move motor"):
        servo.step(inconsistent, w, out=(P, T))
    lenient = hd2.Servo(dev, max_floated_motion=float("inf"))
    lenient.step(a, w)
    lenient.step(inconsistent, w)
    assert lenient.floated_motion > 0.05


def test_overlapping_out_arrays_are_refused(dev):
    servo = hd2.Servo(dev)
    a = actives(dev, dev.home)
    buf = np.zeros(22)
    P = buf[:16].reshape(4, 4)
    with pytest.raises(hd2.Error, match="overlap"):
        servo.step(a, np.zeros(6), out=(P, buf[10:16]))
    with pytest.raises(hd2.Error, match="overlap"):
        servo.step(a, np.zeros(6), out=(P, buf[15:21]))
    pose, tau = servo.step(a, np.zeros(6), out=(P, buf[16:22]))
    assert tau.base is buf and np.abs(pose[:3, 3]).max() > 0.01


def test_render_and_conditioning_match_step_and_analyze():
    """The CHAI3D split from Python (issue 24): step with no wrench, then render(wrench), gives
    step(wrench)'s torques bit for bit; conditioning is analyze()'s at the servo's q."""
    dev = hd2.Device.hd2()
    split, whole = hd2.Servo(dev), hd2.Servo(dev)
    with pytest.raises(hd2.Error, match="call step"):
        split.render(np.zeros(6))
    a = actives(dev, dev.home)
    for k in range(5):
        ak = a + 1e-3 * k * np.array([1.0, 0.0, -1.0, 0.0, 0.5, 0.0])
        w = np.array([0.0, 0.01 * k, 0.0, 1.0, -0.5, 2.0])
        split.step(ak, np.zeros(6))
        tau = split.render(w)
        _, expected = whole.step(ak, w)
        assert np.array_equal(tau, expected)
        c = split.conditioning
        an = dev.analyze(split.q)
        assert c["classification"] == an.classification == "regular"
        assert abs(c["condition"] - an.condition) <= 1e-11 * an.condition
    out = np.full(6, 7.0)
    with pytest.raises(hd2.Error):
        split.render([np.nan, 0, 0, 0, 0, 0], out=out)
    assert np.all(out == 0.0), "a failed render zeroes out"
