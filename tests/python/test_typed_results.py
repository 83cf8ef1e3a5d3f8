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
