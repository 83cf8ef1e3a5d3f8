"""The typed results (issue 10): declared attributes that match the core's key list, to_dict,
equality, pickling; and the script that `mypy --strict` checks in the test command runs."""

import os
import pickle
import runpy

import numpy as np
import pytest

import hd2
from hd2.device import Analysis, Mobility, Result

HERE = os.path.dirname(os.path.abspath(__file__))


def test_the_typed_usage_script_runs():
    use = runpy.run_path(os.path.join(HERE, "typed_usage.py"))["use_everything"]
    assert np.isfinite(use())


def test_analysis_is_a_declared_typed_record():
    dev = hd2.Device.hd2()
    a = dev.analyze(dev.home)
    d = a.to_dict()
    # The declared attributes are exactly the core's keys, in the core's order.
    assert Analysis._declared() == list(d)
    assert isinstance(a.mobility, Mobility) and a.mobility.controlled == 5
    assert isinstance(a.passive_jacobian, np.ndarray) and a.passive_jacobian.shape == (6, 5)
    assert [type(x) for x in a.singular_values.arms] == [np.ndarray, np.ndarray]
    assert a.dependent_twists[0].first == "A.q6" and a.dependent_twists[0].sign == 1.0
    back = pickle.loads(pickle.dumps(a))
    assert back == a and back.to_dict() == d and back is not a
    other = dev.analyze(dev.assemble([x + 0.01 for x in np.concatenate([h[:3] for h in dev.home])]).q)
    assert other != a
    assert "regular" in repr(a)
    # A record whose keys drift from the declaration is refused, naming the difference.
    d.pop("condition")
    with pytest.raises(TypeError, match="missing \\['condition'\\]"):
        Analysis(d)
    with pytest.raises(TypeError, match="undeclared \\['extra'\\]"):
        Mobility({**a.mobility.to_dict(), "extra": 1})
    assert issubclass(Analysis, Result)


def test_every_result_has_to_dict_and_the_tables_pickle():
    dev = hd2.Device.hd2()
    c = dev.handle_pose(0, dev.home[0])[:3, 3]
    ws = dev.workspace(c - 0.04, c + 0.04, 0.04)
    d = ws.to_dict()
    assert d["columns"] == ws.columns and len(d["table"]) == len(ws.table) and d["summary"] == ws.summary
    back = pickle.loads(pickle.dumps(ws))
    np.testing.assert_array_equal(back.table, ws.table)
    tol = dev.tolerance_workspace(c - 0.03, c + 0.03, 0.03)
    assert pickle.loads(pickle.dumps(tol)) == tol and len(tol.to_dict()["table"]) == 27
    ori = dev.orientation_workspace(c, tilt=0.3, count=5)
    assert pickle.loads(pickle.dumps(ori)) == ori
    np.testing.assert_allclose(np.degrees(ori.tilt), [t["tilt_deg"] for t in ori.summary["tilts"]])
    st = dev.inverse(c, dev.handle_pose(0, dev.home[0])[:3, 2])
    assert st.to_dict()["iterations"] == st.iterations and len(st.to_dict()["q"]) == 2
    r = hd2.track(dev, trajectory="hold", duration=0.01)
    rd = r.to_dict()
    assert rd["summary"] == r.summary and len(rd["t"]) == len(r.t) and rd["joint_names"] == r.joint_names
    s = dev.sensitivity(dev.home, measures=True)
    assert s.matrix.shape == (6, 60) and set(s.d_sigma_min) == set(s.names) - set(s.structural)


def test_one_schema_per_record():
    """Every table's columns come from its record's schema (issue 23 item 2): the workspace
    and tolerance tables, the tracking arrays (one per field, a vector as (n, 3)) and the CLI's
    CSV headers."""
    s = hd2.SCHEMAS
    assert set(s) == {"workspace row", "tolerance row", "design row", "tracking step"}
    assert [c for c, _, _ in s["workspace row"]] == list(hd2._hd2.WORKSPACE_COLUMNS)
    units = {c: u for c, u, _ in s["tracking step"]}
    assert units["t"] == "s" and units["closure_error_axis_angle"] == "rad" and units["x"] == "m"
    dev = hd2.Device.hd2()
    c = dev.handle_pose(0, dev.home[0])[:3, 3]
    tol = dev.tolerance_workspace(c - 0.02, c + 0.02, 0.04)
    assert tol.columns == [c for c, _, _ in s["tolerance row"]]
    assert tol.table.shape == (8, len(tol.columns))
    run = hd2.track(dev, duration=0.01)
    a = run._native.arrays()
    n = len(run.t)
    assert n > 1 and run.x.shape == (n, 3) and run.closure_error.shape == (n, 3)
    for _, _, f in s["tracking step"]:
        assert f in a, f
    assert a["axis"].shape == (n, 3) and a["index"].shape == (n,)
    np.testing.assert_array_equal(a["index"], np.arange(n))
    np.testing.assert_array_equal(run.closure_error[:, 1], a["closure_error_axis_angle"])


def test_every_result_is_on_the_checked_base_and_compares_by_value():
    from hd2 import results

    for cls in (results.State, results.AssemblyMode, results.WorkspaceResult, results.ToleranceWorkspace,
                results.OrientationWorkspace, results.Sensitivity, results.WorkspaceSummary,
                results.OrientationSummary, hd2.TrackSummary):
        assert issubclass(cls, Result), cls
    dev = hd2.Device.hd2()
    home = dev.home
    # A record missing a key is refused for the former hand-written classes too.
    st = dev.assemble(np.concatenate([home[0][:3], home[1][:3]]))
    d = st.to_dict()
    d.pop("iterations")
    with pytest.raises(TypeError, match="missing \\['iterations'\\]"):
        results.State(d)
    # Sensitivity: a mapping of parameter names, pickled with its device, equal by value.
    s = dev.sensitivity(home)
    back = pickle.loads(pickle.dumps(s))
    assert back == s and back.matrix.shape == (6, len(s)) and list(back) == s.names
    assert back.tolerance_bound() == s.tolerance_bound()
    # Tracking runs compare by their records, not by identity.
    r1, r2 = hd2.track(duration=0.01), hd2.track(duration=0.01)
    r2.summary = hd2.TrackSummary({**r2.summary.to_dict(), "wall_time_s": r1.summary.wall_time_s,
                                   "steps_per_second": r1.summary.steps_per_second})
    assert r1 == r2 and r1 != hd2.track(duration=0.02)
