"""hd2.track from Python: arrays, the expected results, the same numbers as the CLI for the same
settings, write_mcap, and errors."""

import json
import os
import subprocess

import numpy as np
import pytest
from mcap_check import read_all

import hd2

HD2 = os.environ.get("HD2_BIN") or os.path.join(
    os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "target", "release", "hd2"
)


@pytest.fixture(scope="module")
def default_run():
    return hd2.track()


def test_arrays_and_expected_results(default_run):
    r = default_run
    n = 6284
    assert r.t.shape == (n,) and r.q.shape == (n, 12) and r.x.shape == (n, 3) and r.x_desired.shape == (n, 3)
    assert r.tracking_error.shape == (n,) and r.closure_error.shape == (n, 3) and r.condition.shape == (n,)
    assert r.closure_error.max() <= 1e-12
    assert abs(r.tracking_error[0] - 0.0125) < 1e-9 and r.tracking_error[n // 2:].max() < 1e-6
    assert r.summary["steps"] == 6283 and not r.summary["loop_opened"]
    assert len(r.joint_names) == 12 and r.joint_names[0] == "A.q1"
    np.testing.assert_allclose(r.t[1] - r.t[0], 1e-3)


def test_paper_controller_opens_the_loop():
    r = hd2.track(controller="paper")
    assert r.summary["loop_opened"] and r.closure_error[:, 0].max() > 0.01
    assert r.tracking_error[3000:].max() < 1e-6


def test_same_numbers_as_the_cli(default_run, tmp_path):
    out = subprocess.run([HD2, "track", "--quiet", "--out", str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    cli = json.loads((tmp_path / "summary.json").read_text())["admissible"]
    for key, value in default_run.summary.items():
        if key in ("wall_time_s", "steps_per_second"):  # the machine's speed, not the run's
            continue
        assert cli[key] == value, key


def test_write_mcap(tmp_path):
    r = hd2.track(trajectory="hold", duration=0.2)
    path = tmp_path / "run.mcap"
    r.write_mcap(path)
    counts = {}
    for topic, _, decoded, _ in read_all(path):
        assert decoded is not None
        counts[topic] = counts.get(topic, 0) + 1
    assert counts["/metrics"] == 201 and counts["/tf"] == 201 and counts["/scene"] == 1


def _rotate_z(q):
    """The handle's z after the unit quaternion q = (x, y, z, w): the third column of R(q)."""
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])


def test_write_mcap_orients_the_desired_pose_along_the_trajectory_axes(tmp_path):
    """Issue 24: the Python run's `/handle/desired` had the identity orientation even when the
    trajectory gives axes (the CLI's had them). An (m, 7) trajectory from the home axis to one
    tilted by 0.2 rad: the desired frame's z is the sample axis at both samples, a unit vector in
    their plane turning monotonically between, and an unpickled run writes the same."""
    import pickle

    dev = hd2.Device.hd2()
    pose = dev.handle_pose(0, dev.home[0])
    p, a0 = pose[:3, 3], pose[:3, 2]
    side = np.cross(a0, [1.0, 0.0, 0.0])
    side /= np.linalg.norm(side)
    a1 = np.cos(0.2) * a0 + np.sin(0.2) * side
    traj = np.array([[0.0, *p, *a0], [0.2, *(p + [0.005, 0, 0]), *a1]])
    run = hd2.track(dev, trajectory=traj)

    def desired(path):
        return [(t, d.pose.orientation) for topic, _, d, t in read_all(path) if topic == "/handle/desired"]

    run.write_mcap(tmp_path / "run.mcap")
    first = desired(tmp_path / "run.mcap")
    assert len(first) == 201
    zs = [_rotate_z(q) for _, q in first]
    assert np.allclose(zs[0], a0, atol=1e-9) and np.allclose(zs[-1], a1, atol=1e-9)
    angles = [np.arccos(np.clip(z @ a0, -1, 1)) for z in zs]
    normal = np.cross(a0, a1) / np.linalg.norm(np.cross(a0, a1))
    for z in zs:
        assert abs(np.linalg.norm(z) - 1) < 1e-12 and abs(z @ normal) < 1e-9
    assert all(b >= a - 1e-12 for a, b in zip(angles, angles[1:])) and abs(angles[-1] - 0.2) < 1e-9
    back = pickle.loads(pickle.dumps(run))
    back.write_mcap(tmp_path / "back.mcap")
    second = desired(tmp_path / "back.mcap")
    assert [(t, (q.x, q.y, q.z, q.w)) for t, q in second] == [(t, (q.x, q.y, q.z, q.w)) for t, q in first]
    # A trajectory without axes keeps the identity.
    hold = hd2.track(dev, trajectory="hold", duration=0.01)
    hold.write_mcap(tmp_path / "hold.mcap")
    assert all((q.x, q.y, q.z, q.w) == (0, 0, 0, 1) for _, q in desired(tmp_path / "hold.mcap"))


def test_write_mcap_never_writes_through_a_link(tmp_path):
    """Issue 25, critical: write_mcap(path) wrote through a link planted at `<path>.partial` and
    renamed over whatever was at `path` (as root, a device node). A link, a hard link or a
    special file at either name is refused and left as it was; a plain earlier file is replaced."""
    import os

    r = hd2.track(trajectory="hold", duration=0.05)
    victim = tmp_path / "victim.txt"
    victim.write_text("keep")
    cases = {
        "link_partial": lambda p: os.symlink(victim, str(p) + ".partial"),
        "hard_partial": lambda p: os.link(victim, str(p) + ".partial"),
        "link_final": lambda p: os.symlink(victim, p),
        "fifo_final": lambda p: os.mkfifo(p),
    }
    for name, plant in cases.items():
        path = tmp_path / f"{name}.mcap"
        plant(path)
        with pytest.raises(OSError, match="never writes through|replaces only a regular file"):
            r.write_mcap(path)
        assert victim.read_text() == "keep", name
    plain = tmp_path / "plain.mcap"
    plain.write_text("an earlier log")
    r.write_mcap(plain)
    assert plain.read_bytes()[:8] == b"\x89MCAP0\r\n"


def test_array_trajectory_and_euler():
    home = hd2.Device.hd2()
    p = home.handle_pose(0, home.home[0])[:3, 3]
    traj = np.array([[0.0, *p], [0.5, *(p + [0.01, 0, 0])]])
    r = hd2.track(trajectory=traj, integrator="euler", project=False)
    assert r.summary["steps"] == 500 and r.closure_error.max() < 1e-3


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        ({"controller": "pid"}, "controller"),
        ({"integrator": "rk2"}, "integrator"),
        ({"dt": 0.0}, "dt must be positive"),
        ({"gain": -1.0}, "gain"),
        ({"trajectory": np.zeros((3, 5))}, "expected shape (m, 4) or (m, 7)"),
        ({"trajectory": "/nonexistent.csv"}, "cannot read"),
        ({"trajectory": "hold", "duration": -1.0}, "duration"),
        ({"trajectory": np.array([[0.0, 2.0, 0, 0], [1.0, 2.0, 0, 0]])}, "cannot be assembled"),
    ],
)
def test_errors(kwargs, needle):
    # A missing file is FileNotFoundError (an OSError); every other bad input is an hd2.Error,
    # which is a ValueError.
    expected = FileNotFoundError if needle.startswith("cannot read") else hd2.Error
    with pytest.raises(expected) as info:
        hd2.track(**kwargs)
    assert needle in str(info.value)


def test_python_runs_check_their_memory_first():
    """Issue 14: Python keeps every record of a run and every pose of a sweep, so a run too
    large for the machine died (OOM) instead of erroring; now its memory is estimated first
    and refused with MemoryError naming the estimate, the limit and the escape (max_memory)."""
    dev = hd2.Device.hd2()
    with pytest.raises(MemoryError, match=r"the max_memory limit .*pass max_memory=GIB"):
        hd2.track(dev, max_memory=0.001)
    # Far beyond this machine by default (1e8 steps, ~100 GB), refused at once.
    with pytest.raises(MemoryError, match="80 % of this machine's available memory"):
        hd2.track(dev, trajectory="hold", duration=1e5, dt=1e-3)
    with pytest.raises(ValueError, match="max_memory must be a positive number"):
        hd2.track(dev, max_memory=-1.0)
    lo, hi = np.full(3, -0.1), np.full(3, 0.1)
    with pytest.raises(MemoryError, match="the sweep's poses"):
        dev.workspace(lo, hi, 0.01, max_memory=1e-6)
    # Within the limit it runs as before.
    assert hd2.track(dev, duration=0.05, max_memory=1.0).t.shape == (51,)
    assert dev.workspace(lo, hi, 0.1, max_memory=1.0).table.shape == (27, 16)
