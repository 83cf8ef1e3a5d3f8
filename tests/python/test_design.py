"""hd2.design: the design grid, picklable evaluations, and a Dask LocalCluster run equal to the
single-process run."""

import os
import pickle

import numpy as np
import pytest

import hd2
from hd2 import design

PARAMS = {"l2": [0.20, 0.215], "l7": [0.04, 0.05]}


def test_designs_and_errors():
    grid = design.designs(PARAMS)
    assert grid == [{"l2": 0.2, "l7": 0.04}, {"l2": 0.2, "l7": 0.05}, {"l2": 0.215, "l7": 0.04}, {"l2": 0.215, "l7": 0.05}]
    with pytest.raises(ValueError, match="unknown design parameter"):
        design.designs({"l9": [1.0]})
    with pytest.raises(ValueError, match="at least one value"):
        design.designs({"l2": []})
    with pytest.raises(ValueError, match="unknown HD² dimension"):
        hd2.Device.hd2(l9=1.0)
    with pytest.raises(ValueError, match="l2"):
        hd2.Device.hd2(l2=-0.1)


def test_dimension_variants_pickle_and_score():
    d = hd2.Device.hd2(l2=0.2, spacing=0.28)
    back = pickle.loads(pickle.dumps(d))
    assert (back.base_poses[1] == d.base_poses[1]).all()
    r = design.evaluate({"l2": 0.2})
    assert r["feasible"] and r["reachable_volume"] > 0 and r["well_conditioned_volume"] <= r["reachable_volume"]
    # Longer links reach more.
    small, large = design.evaluate({"l2": 0.18, "l3": 0.15}), design.evaluate({"l2": 0.24, "l3": 0.19})
    assert large["reachable_volume"] > small["reachable_volume"]


def test_dask_local_cluster_equals_single_process():
    import distributed
    local = design.explore(None, PARAMS)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            remote = design.explore(hd2.Device.hd2(), PARAMS, client=client)
    assert remote == local
    assert design.best(local)["well_conditioned_volume"] == max(r["well_conditioned_volume"] for r in local)


def test_cli_design_writes_table_plot_and_best_device(tmp_path):
    import json
    import os
    import subprocess

    import numpy as np

    hd2_bin = os.environ.get("HD2_BIN") or os.path.join(
        os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "target", "release", "hd2")
    r = subprocess.run([hd2_bin, "design", "--l2", "0.20,0.215", "--l7", "0.04,0.05", "--quiet", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    table = np.genfromtxt(tmp_path / "designs.csv", delimiter=",", names=True)
    assert len(table) == 4
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["best"]["well_conditioned_volume"] == table["well_conditioned_volume"].max()
    best = hd2.Device.from_toml(str(tmp_path / "best.toml"))
    assert best.info()["mobility"]["controlled"] == 5
    # The CLI (Rust, rayon) and the Python API score a design identically.
    py = design.evaluate({"l2": s["best"]["l2"], "l7": s["best"]["l7"]})
    assert py["well_conditioned_volume"] == s["best"]["well_conditioned_volume"]
    bad = subprocess.run([hd2_bin, "design", "--quiet", "--out", str(tmp_path)], capture_output=True, text=True)
    assert bad.returncode != 0 and "at least one of --l2" in bad.stderr


def test_random_samples_and_pareto_front():
    ranges = {"l2": (0.19, 0.24), "l7": [0.04, 0.05]}
    a, b = design.samples(ranges, 12, seed=3), design.samples(ranges, 12, seed=3)
    assert a == b and a != design.samples(ranges, 12, seed=4)
    assert all(0.19 <= d["l2"] < 0.24 and d["l7"] in (0.04, 0.05) for d in a)
    with pytest.raises(ValueError, match="increasing"):
        design.samples({"l2": (0.24, 0.19)}, 3)
    with pytest.raises(ValueError, match="unknown design parameter"):
        design.samples({"l9": (0.1, 0.2)}, 3)
    res = design.explore(None, ranges, n_samples=6, seed=3, resolution=0.06)
    assert [r["l2"] for r in res] == [d["l2"] for d in a[:6]]
    front = design.pareto(res)
    assert front and all(
        not any(o["reachable_volume"] >= f["reachable_volume"] and o["well_conditioned_volume"] > f["well_conditioned_volume"]
                for o in res if o["feasible"])
        for f in front)


def test_cli_design_random_samples(tmp_path, png_beside_svg):
    import json
    import os
    import subprocess

    import numpy as np

    hd2_bin = os.environ.get("HD2_BIN") or os.path.join(
        os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "target", "release", "hd2")
    args = [hd2_bin, "design", "--samples", "8", "--seed", "5", "--l2", "0.19:0.24", "--l3", "0.15:0.19",
            "--resolution", "0.06", "--quiet"]
    r1 = subprocess.run(args + ["--out", str(tmp_path / "a")], capture_output=True, text=True, timeout=600)
    r2 = subprocess.run(args + ["--out", str(tmp_path / "b")], capture_output=True, text=True, timeout=600)
    assert r1.returncode == 0 and r2.returncode == 0, r1.stderr + r2.stderr
    t1 = np.genfromtxt(tmp_path / "a" / "designs.csv", delimiter=",", names=True)
    t2 = np.genfromtxt(tmp_path / "b" / "designs.csv", delimiter=",", names=True)
    assert len(t1) == 8 and np.array_equal(t1["l2"], t2["l2"])
    assert np.all((t1["l2"] >= 0.19) & (t1["l2"] < 0.24) & (t1["l3"] >= 0.15) & (t1["l3"] < 0.19))
    assert len(set(t1["l2"])) == 8
    s = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert s["sampled"] and s["seed"] == 5 and 1 <= s["pareto_front"] <= 8
    svg = (tmp_path / "a" / "tradeoff.svg").read_text()
    assert svg.count("<circle") >= 8 + 1
    # The PNG has the scatter's markers (Okabe–Ito blue at 0.8 over white), the Pareto line
    # (vermillion) and the best design's legend dot (orange).
    px = png_beside_svg(tmp_path / "a" / "tradeoff.svg").reshape(-1, 3).astype(int)
    marker = np.round(0.8 * np.array((0x00, 0x72, 0xB2)) + 0.2 * 255)
    for rgb, least in ((marker, 20), ((0xD5, 0x5E, 0x00), 10), ((0xE6, 0x9F, 0x00), 10)):
        assert (np.abs(px - rgb).max(axis=1) <= 1).sum() >= least, rgb
    bad = subprocess.run([hd2_bin, "design", "--l2", "0.19:0.24", "--quiet", "--out", str(tmp_path / "c")],
                         capture_output=True, text=True)
    assert bad.returncode != 0 and "needs --samples" in bad.stderr
    # Issue 14: bad input exits 2 (these exited 1, "run failed"): a range without --samples,
    # and more designs than the limit.
    assert bad.returncode == 2, bad.stderr
    many = subprocess.run([hd2_bin, "design", "--l2", "0.19:0.24", "--samples", "100000000000", "--quiet",
                           "--out", str(tmp_path / "d")], capture_output=True, text=True)
    assert many.returncode == 2 and "at most 10000" in many.stderr, many.stderr


def test_cli_and_python_draw_and_score_the_same_designs(tmp_path):
    """One generator and one score in the core: `hd2 design --samples 8 --seed 5` and
    `design.samples(..., 8, seed=5)` give the same designs, and the same scores."""
    import os
    import subprocess

    hd2_bin = os.environ.get("HD2_BIN") or os.path.join(
        os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "target", "release", "hd2")
    r = subprocess.run([hd2_bin, "design", "--samples", "8", "--seed", "5", "--l2", "0.19:0.24", "--l3", "0.15:0.19",
                        "--l7", "0.04,0.05", "--resolution", "0.06", "--quiet", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    cli = np.genfromtxt(tmp_path / "designs.csv", delimiter=",", names=True)
    # The dict order does not matter: the core draws in the canonical parameter order.
    py = design.samples({"l7": [0.04, 0.05], "l3": (0.15, 0.19), "l2": (0.19, 0.24)}, 8, seed=5)
    assert [d["l2"] for d in py] == list(cli["l2"]) and [d["l3"] for d in py] == list(cli["l3"])
    assert [d["l7"] for d in py] == list(cli["l7"])
    scores = design.explore(None, {"l2": (0.19, 0.24), "l3": (0.15, 0.19), "l7": [0.04, 0.05]},
                            n_samples=8, seed=5, resolution=0.06)
    for row, s in zip(cli, scores):
        for key in ("reachable_volume", "well_conditioned_volume", "min_condition", "median_condition"):
            assert row[key] == s[key] or (np.isnan(row[key]) and np.isnan(s[key])), key
    front = design.pareto(scores)
    import json
    assert len(front) == json.loads((tmp_path / "summary.json").read_text())["pareto_front"]


def test_explore_varies_the_base_devices_dimensions():
    # Issue 14: explore(base, ...) ignored the base device's dimensions.
    base = hd2.Device.hd2(l3=0.19, spacing=0.28)
    [r] = design.explore(base, {"l2": [0.2]}, resolution=0.08)
    assert (r["l2"], r["l3"], r["spacing"]) == (0.2, 0.19, 0.28)
    assert r == design.evaluate({"l2": 0.2, "l3": 0.19, "spacing": 0.28}, resolution=0.08)
    [d] = design.explore(None, {"l2": [0.2]}, resolution=0.08)
    assert d["l3"] != 0.19
    toml = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))),
                        "examples", "hd2.toml")
    with pytest.raises(hd2.Error, match="no named dimensions"):
        design.explore(hd2.Device.from_toml(toml), {"l2": [0.2]})
