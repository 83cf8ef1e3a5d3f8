"""Open loops from Python (issue 14): analyze(), torques(), wrench(), squeeze() and
sensitivity() at a configuration whose loop is open (0.2 m apart) said nothing; now they warn
with hd2.OpenLoopWarning (allow_open=True silences it), as the CLI does, by the one rule
hd2.CLOSURE_TOLERANCE."""

import warnings

import numpy as np
import pytest

import hd2


@pytest.fixture(scope="module")
def dev():
    return hd2.Device.hd2()


def opened(dev):
    q = [np.array(x, dtype=float) for x in dev.home]
    q[1] = q[1] + np.array([0.4, 0.3, -0.2, 0.0, 0.0, 0.0])
    return q


def test_the_residual(dev):
    assert dev.closure_residual(dev.home) < hd2.CLOSURE_TOLERANCE
    assert dev.closure_residual(opened(dev)) > 0.05
    # The residual is the analysis's.
    assert dev.closure_residual(opened(dev)) == pytest.approx(dev.analyze(opened(dev), allow_open=True).closure_residual)


@pytest.mark.parametrize("call", [
    lambda d, q: d.analyze(q),
    lambda d, q: d.torques(q, [0, 0, 0, 0, 0, 1.0]),
    lambda d, q: d.wrench(q, np.ones(6)),
    lambda d, q: d.squeeze(q, np.ones(6)),
    lambda d, q: d.sensitivity(q, measures=False),
])
def test_open_loops_warn_and_closed_ones_do_not(dev, call):
    with pytest.warns(hd2.OpenLoopWarning, match="open loop"):
        call(dev, opened(dev))
    with warnings.catch_warnings():
        warnings.simplefilter("error", hd2.OpenLoopWarning)
        call(dev, dev.home)


def test_allow_open_silences(dev):
    with warnings.catch_warnings():
        warnings.simplefilter("error", hd2.OpenLoopWarning)
        a = dev.analyze(opened(dev), allow_open=True)
        dev.torques(opened(dev), [0, 0, 0, 0, 0, 1.0], allow_open=True)
    assert a.closure_residual > 0.05
