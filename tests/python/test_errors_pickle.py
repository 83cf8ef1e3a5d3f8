"""The exception hierarchy, paths as os.PathLike, file errors as OSError, and pickling of every
model and result (a TOML device with URDF arms unpickles in another folder, the files gone)."""

import os
import pathlib
import pickle

import numpy as np
import pytest

import hd2


def test_hierarchy():
    assert issubclass(hd2.Error, ValueError)
    for cls in (hd2.UnreachableError, hd2.NotConvergedError, hd2.SingularError):
        assert issubclass(cls, hd2.Error)


def test_errors_pickle_as_themselves():
    # Issue 24: the classes were registered under a module `_hd2` that does not exist, so a
    # process pool got PicklingError and Dask a look-alike class `except hd2.Error` missed.
    for cls in (hd2.Error, hd2.UnreachableError, hd2.NotConvergedError, hd2.SingularError):
        assert cls.__module__ == "hd2"
        e = pickle.loads(pickle.dumps(cls("why")))
        assert type(e) is cls and str(e) == "why" and isinstance(e, hd2.Error)
    dev = hd2.Device.hd2()
    try:
        dev.inverse([5.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    except hd2.Error as raised:
        back = pickle.loads(pickle.dumps(raised))
        assert type(back) is hd2.UnreachableError and str(back) == str(raised)


def test_errors_cross_a_process_pool():
    import concurrent.futures
    import multiprocessing

    with concurrent.futures.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        with pytest.raises(hd2.UnreachableError, match="unreachable"):
            pool.submit(_unreachable).result(timeout=120)


def _unreachable() -> None:
    hd2.Device.hd2().inverse([5.0, 0.0, 0.0], [0.0, 1.0, 0.0])


def test_unreachable_pose_is_catchable():
    dev = hd2.Device.hd2()
    with pytest.raises(hd2.UnreachableError) as e:
        dev.inverse([5.0, 0.0, 0.0], [0.0, 1.0, 0.0])  # 5 m away from a desk-top device
    assert "unreachable" in str(e.value)


def test_bad_input_is_an_hd2_error():
    arm = hd2.Arm.from_dh([[0, 1, 0, 0], [0, 1, 0, 0]])
    with pytest.raises(hd2.Error, match="q"):
        arm.forward([0.0, float("nan")])
    with pytest.raises(hd2.Error):
        hd2.lie.exp([1.0, 2.0])
    with pytest.raises(ValueError):  # still a ValueError for older code
        arm.forward([0.0])


def test_missing_files_are_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError):
        hd2.Device.from_toml(tmp_path / "missing.toml")
    with pytest.raises(FileNotFoundError):
        hd2.Arm.from_urdf(tmp_path / "missing.urdf", "base", "tip")
    with pytest.raises(FileNotFoundError):
        hd2.track(trajectory=tmp_path / "missing.csv")


def test_paths_may_be_pathlike(tmp_path):
    arm = hd2.Arm.from_dh([[0, 1, 0, 0], [0, 1, 0, 0]])
    p = tmp_path / "two.urdf"
    p.write_text(arm.to_urdf())
    back = hd2.Arm.from_urdf(p, "base", "tip")
    assert np.allclose(back.forward([0.3, -0.2]), arm.forward([0.3, -0.2]), atol=1e-14)
    csv = tmp_path / "path.csv"
    home = hd2.Device.hd2()
    x = home.handle_pose(0, home.home[0])[:3, 3]
    csv.write_text("t,x,y,z\n" + "\n".join(f"{t},{x[0]},{x[1]},{x[2] + 0.01 * t}" for t in (0.0, 0.5)))
    r = hd2.track(trajectory=pathlib.Path(csv))
    assert r.summary["steps"] == 500


def test_arm_pickles_self_contained():
    arm = hd2.Arm.from_dh([[0, 1, 0, 0], [np.pi / 2, 0.5, 0.1, 0.2], [0, 0.3, 0, 0]], active=[True, False, True], name="x")
    back = pickle.loads(pickle.dumps(arm))
    q = [0.1, -0.7, 1.2]
    assert np.allclose(back.forward(q), arm.forward(q), atol=1e-14)
    assert np.allclose(back.jacobian(q), arm.jacobian(q), atol=1e-14)
    assert back.active == arm.active and back.joint_names == arm.joint_names and back.name == "x"


def test_toml_device_with_urdf_arms_unpickles_elsewhere(tmp_path, monkeypatch):
    preset = hd2.Device.hd2()
    folder = tmp_path / "model"
    folder.mkdir()
    arms = preset.arms
    lines = ['name = "from urdf"']
    for a in arms:
        (folder / f"{a.name}.urdf").write_text(a.to_urdf())
        lines += ["[[arms]]", f'name = "{a.name}"', f'urdf = "{a.name}.urdf"', 'base_link = "base"', 'tip_link = "tip"']
    (folder / "dev.toml").write_text("\n".join(lines) + "\n")
    dev = hd2.Device.from_toml(folder / "dev.toml")
    blob = pickle.dumps(dev)
    for f in folder.iterdir():
        f.unlink()
    folder.rmdir()
    monkeypatch.chdir(tmp_path)
    back = pickle.loads(blob)
    q = [np.asarray(v) + 0.05 for v in preset.home]
    for k in range(2):
        assert np.allclose(back.handle_pose(k, q[k]), dev.handle_pose(k, q[k]), atol=1e-14)


def test_track_result_pickles():
    r = hd2.track(trajectory="hold", duration=0.05)
    back = pickle.loads(pickle.dumps(r))
    assert np.array_equal(back.q, r.q) and back.summary == r.summary
    assert np.array_equal(back.condition, r.condition)
    path = pathlib.Path(os.environ.get("TMPDIR", "/tmp")) / f"hd2-pickled-{os.getpid()}.mcap"
    try:
        back.write_mcap(path)  # the unpickled native run still writes its log
        assert path.stat().st_size > 0
    finally:
        path.unlink(missing_ok=True)


def test_a_deeply_nested_urdf_does_not_crash_the_interpreter():
    """Issue 14: ~15 000 nested elements crashed Python with SIGSEGV in the recursive reader;
    the kinematic pre-pass reads only what kinematics needs."""
    joint = '<joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint>'
    text = f'<robot name="r"><link name="a"/><link name="b"/>{joint}{"<x>" * 15000}{"</x>" * 15000}</robot>'
    arm = hd2.Arm.from_urdf_text(text, "a", "b")
    assert arm.dof == 1
    with pytest.raises(hd2.Error, match="appears twice"):
        hd2.Arm.from_urdf_text(text.replace('<link name="b"/>', '<link name="b"/><link name="b"/>'), "a", "b")


def test_crafted_track_run_pickles_are_errors_not_panics():
    """Issue 25: a TrackRun state with short, long or mismatched arrays panicked in arrays() and
    write_mcap(); unpickling it now raises hd2.Error naming the inconsistency."""
    import copy
    run = hd2.track(duration=0.01)
    fn, (device, state, axes) = run._native.__reduce__()
    assert axes is None  # the paper's path has no axes; a sampled one with axes pickles them
    good = fn(device, state)
    assert good.arrays()["q"].shape[1] == state["nq"]
    short = copy.deepcopy(state)
    short["q"] = short["q"][:-1]
    wide = copy.deepcopy(state)
    wide["nq"] = state["nq"] + 1
    empty = copy.deepcopy(state)
    empty["records"], empty["q"] = [], []
    for bad, why in ((short, "joint values"), (wide, "joints per record"), (empty, "at least one record")):
        with pytest.raises(hd2.Error, match=why):
            fn(device, bad)
    # A crafted trajectory (axes without points, times not increasing) is an error too.
    for bad_axes in (([0.0, 1.0], [[0, 0, 0]], [[0, 0, 1], [0, 0, 1]]), ([1.0, 0.0], [[0, 0, 0]] * 2, [[0, 0, 1]] * 2)):
        with pytest.raises(hd2.Error, match="its trajectory"):
            fn(device, state, bad_axes)
