"""``dev.sensitivity`` and ``dev.tolerance_workspace`` (issue 6): the named matrix against
central differences of re-assembled perturbed devices built through ``Device.hd2(**dims)``
(an independent route: the preset is rebuilt from its dimensions), exact identities, the
measure derivatives, tolerance bounds and bad names; and ``hd2 sensitivity`` end to end."""

import json
import os
import subprocess
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import hd2

HD2 = os.environ.get("HD2_BIN") or os.path.join(
    os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "target", "release", "hd2"
)


@pytest.fixture(scope="module")
def dev():
    return hd2.Device.hd2()


def moved(d, which=0, by=0.1):
    home = d.home
    a = [home[k][j] for k in (0, 1) for j in range(3)]
    a[which] += by
    # A deliberately inconsistent offset: the floated motor takes it back (any move allowed).
    return d.assemble(np.array(a), guess=home, max_floated_motion=float("inf")).q


def test_named_matrix_shape_and_names(dev):
    q = moved(dev)
    s = dev.sensitivity(q)
    assert len(s) == 60 and s.matrix.shape == (6, 60)
    assert s.names == dev.parameter_names
    assert s.names[:4] == ["A.row0.alpha", "A.row0.a", "A.row0.d", "A.row0.theta"]
    np.testing.assert_array_equal(s["B.base.z"], s.matrix[:, s.names.index("B.base.z")])
    assert set(s.to_dict()) == set(s.names)
    with pytest.raises(KeyError, match="unknown parameter 'A.row9.a'"):
        s["A.row9.a"]
    assert s.floated in dev.active_names
    # Moving both bases together moves the whole device: the handle translates with them.
    for i, ax in enumerate("xyz"):
        t = s[f"A.base.{ax}"] + s[f"B.base.{ax}"]
        np.testing.assert_allclose(t, np.eye(6)[3 + i], atol=1e-12)


def _nominal(d, dim):
    """The preset's dimension as the device states it (its notes are formatted from the values)."""
    if dim == "spacing":
        return -d.base_poses[1][1, 3]
    key = {"l2": "L2 = ", "l3": "L3 = "}[dim]
    note = next(n for n in d.info()["notes"] if key in n)
    return float(note.split(key)[1].split(" m")[0])


@pytest.mark.parametrize("dim,params", [
    ("l2", ["A.row1.a", "B.row1.a"]),
    ("l3", ["A.row3.d", "B.row3.d"]),
    ("spacing", ["B.base.y"]),
])
def test_dimension_changes_match_reassembled_presets(dev, dim, params):
    """A preset dimension is a sum of parameters (L2 is row 1's `a` of both arms; the spacing is
    −B.base.y): its handle derivative from the matrix must match presets rebuilt with the
    dimension changed and re-assembled with the motors held."""
    q = moved(dev)
    s = dev.sensitivity(q, measures=False)
    a = np.array([q[k][j] for k in (0, 1) for j in range(3)])
    sign = -1.0 if dim == "spacing" else 1.0
    analytic = sign * sum(s[p] for p in params)
    h = 1e-6
    nominal = _nominal(dev, dim)
    p, m = (hd2.Device.hd2(**{dim: nominal + sgn * h}).assemble(a, guess=q).handle_pose for sgn in (1, -1))
    v = (p[:3, 3] - m[:3, 3]) / (2 * h)
    np.testing.assert_allclose(analytic[3:], v, atol=2e-6)
    assert np.linalg.norm(v) > 1e-3


def test_measure_derivatives_and_structural(dev):
    q = moved(dev)
    s = dev.sensitivity(q)
    a = dev.analyze(q)
    assert abs(s.sigma_min - a.singular_values.device[-1]) < 1e-14
    assert abs(s.condition - a.condition) < 1e-9 * a.condition
    assert sorted(s.structural) == ["A.row5.a", "A.row5.alpha", "B.row5.a", "B.row5.alpha"]
    assert set(s.d_sigma_min) == set(s.names) - set(s.structural)
    # θ offset of motor B.q2 ≡ moving that motor.
    h = 1e-5
    act = np.array([q[k][j] for k in (0, 1) for j in range(3)])
    vals = []
    for sgn in (1, -1):
        b = act.copy()
        b[4] += sgn * h
        vals.append(dev.analyze(dev.assemble(b, guess=q).q).singular_values.device[-1])
    fd = (vals[0] - vals[1]) / (2 * h)
    assert abs(s.d_sigma_min["B.row1.theta"] - fd) < 1e-6 * (1 + abs(fd)) and abs(fd) > 1e-3


def test_tolerance_bound(dev):
    s = dev.sensitivity(moved(dev), measures=False)
    t = s.tolerances(length=1e-4, angle=1e-3, overrides={"A.row1.*": 0.0})
    assert t.shape == (60,)
    assert t[s.names.index("A.row1.a")] == 0.0 and t[s.names.index("A.row2.a")] == 1e-4
    assert t[s.names.index("B.base.rz")] == 1e-3
    pos, rot = s.tolerance_bound(length=1e-4, angle=1e-3)
    # Linear in the tolerances, and each parameter's share is its column norm times its tolerance.
    pos2, rot2 = s.tolerance_bound(length=2e-4, angle=2e-3)
    assert abs(pos2 - 2 * pos) < 1e-15 and abs(rot2 - 2 * rot) < 1e-14
    only = np.zeros(60)
    only[s.names.index("B.row3.d")] = 1e-4
    assert abs(s.tolerance_bound(only)[0] - 1e-4 * np.linalg.norm(s["B.row3.d"][3:])) < 1e-18
    with pytest.raises(ValueError, match="A.row7"):
        s.tolerances(overrides={"A.row7.*": 1.0})
    with pytest.raises(ValueError, match="shape"):
        s.tolerance_bound(np.ones(3))
    with pytest.raises(ValueError, match="non-negative"):
        s.tolerance_bound(-np.ones(60))


def test_tolerance_workspace(dev):
    c = dev.handle_pose(0, dev.home[0])[:3, 3]
    r = dev.tolerance_workspace(c - 0.03, c + 0.03, 0.03)
    assert r.table.shape == (27, 9) and r.columns[7] == "position_bound"
    assert np.all(r.table[:, 6] == 1)
    mid = r.table[13]
    st = dev.inverse(mid[:3], mid[3:6])
    pos, rot = dev.sensitivity(st.q, measures=False).tolerance_bound()
    assert abs(mid[7] - pos) < 1e-12 and abs(mid[8] - rot) < 1e-12
    with pytest.raises(ValueError, match="unknown parameter"):
        dev.tolerance_workspace(c - 0.03, c + 0.03, 0.03, overrides={"C.base.x": 1.0})
    with pytest.raises(ValueError, match="x max"):
        dev.tolerance_workspace(c + 0.03, c - 0.03, 0.03)
    # Checked by the core's plan before it runs: a size past the limit, and the memory budget.
    with pytest.raises(ValueError, match="limit"):
        dev.tolerance_workspace(c - 1.0, c + 1.0, 1e-3)
    with pytest.raises(MemoryError, match="max_memory"):
        dev.tolerance_workspace(c - 0.1, c + 0.1, 0.005, max_memory=1e-6)


def run(*args):
    return subprocess.run([HD2, *args], capture_output=True, text=True, timeout=600)


def test_cli_sensitivity_table_and_summary(tmp_path, dev):
    r = run("sensitivity", "--out", str(tmp_path), "--tol", "A.row1.*=0")
    assert r.returncode == 0, r.stderr
    assert "tolerance bound" in r.stdout and "structural" in r.stdout
    lines = (tmp_path / "sensitivity.csv").read_text().splitlines()
    header = lines[0].split(",")
    rows = [l.split(",") for l in lines[1:]]
    assert len(rows) == 60 and header[0] == "parameter"
    by = {row[0]: row for row in rows}
    assert by["A.row5.a"][header.index("d_sigma_min")] == ""
    assert float(by["A.row1.a"][header.index("tolerance")]) == 0.0
    pc = np.array([float(row[header.index("position_contribution")]) for row in rows])
    s = json.loads((tmp_path / "summary.json").read_text())
    assert abs(pc.sum() - s["position_bound_m"]) < 1e-12
    # The CLI's columns are the Python matrix at home.
    sens = dev.sensitivity(dev.home, measures=False)
    m = np.array([[float(row[i]) for i in range(2, 8)] for row in rows]).T
    np.testing.assert_allclose(m, sens.matrix, atol=1e-12)
    tops = [t["position_m"] for t in s["top_contributors"]]
    assert tops == sorted(tops, reverse=True) and len(tops) == 10


def test_cli_sensitivity_workspace_and_errors(tmp_path, png_beside_svg):
    r = run("sensitivity", "--workspace", "--resolution", "0.06", "--quiet", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    t = np.load(tmp_path / "tolerance.npy")
    assert t.shape[1] == 9 and t.shape[0] == 125
    s = json.loads((tmp_path / "summary.json").read_text())
    reach = t[t[:, 6] == 1]
    assert s["reachable"] == len(reach) > 0
    assert abs(s["position_bound_m"]["max"] - reach[:, 7].max()) < 1e-15
    root = ET.parse(tmp_path / "tolerance_slices.svg").getroot()
    assert root.tag.endswith("svg") and len(root.findall(".//{http://www.w3.org/2000/svg}rect")) > 100
    assert len(np.unique(png_beside_svg(tmp_path / "tolerance_slices.svg").reshape(-1, 3), axis=0)) > 20
    for args, needle in [
        (["--tol", "Z.row0.a=1"], "unknown parameter"),
        (["--tol", "A.row0.a"], "NAME=VALUE"),
        (["--tol-length", "-1"], "non-negative"),
        (["--point", "5,5,5"], "unreachable"),
        (["--point", "0,0,0", "--joints", "0"], "cannot be used with"),
        (["--workspace", "--bounds", "1,1,1,0,0,0"], "x max"),
    ]:
        r = run("sensitivity", "--out", str(tmp_path / "e"), *args)
        assert r.returncode != 0 and needle in r.stderr, (args, r.stderr)


def test_orientation_workspace(dev):
    home = dev.handle_pose(0, dev.home[0])
    r = dev.orientation_workspace(home[:3, 3], tilt=0.5, count=30)
    assert r.table.shape == (30, 16) and r.axes.shape == (30, 3)
    assert r.tilt[0] < 1e-12 and np.all(r.tilt <= 0.5 + 1e-12) and abs(r.tilt[-1] - 0.5) < 1e-12
    assert r.table[0, 6] == 1  # the home axis itself is reachable
    # Each row is the pose it names, evaluated as dev.workspace would.
    np.testing.assert_allclose(r.table[:, 3:6], r.axes)
    with pytest.raises(ValueError, match="tilt"):
        dev.orientation_workspace(home[:3, 3], tilt=4.0)


def test_a_step_that_measures_round_off_is_refused():
    # Issue 14: step=1e-300 returned zeros (no parameter changes by 1e-300).
    dev = hd2.Device.hd2()
    for step in (1e-300, 1e-12):
        with pytest.raises(hd2.Error, match=r"\[1e-8, 0.1\)"):
            dev.sensitivity(dev.home, step=step)
