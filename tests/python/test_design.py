"""hd2.design: the design grid, picklable evaluations, and a Dask LocalCluster run equal to the
single-process run."""

import pickle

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
    assert s["best"]["well_conditioned_volume_m3"] == table["well_conditioned_volume"].max()
    best = hd2.Device.from_toml(str(tmp_path / "best.toml"))
    assert best.info()["mobility"]["controlled"] == 5
    # The CLI (Rust, rayon) and the Python API score a design identically.
    py = design.evaluate({"l2": s["best"]["l2"], "l7": s["best"]["l7"]})
    assert py["well_conditioned_volume"] == s["best"]["well_conditioned_volume_m3"]
    bad = subprocess.run([hd2_bin, "design", "--quiet", "--out", str(tmp_path)], capture_output=True, text=True)
    assert bad.returncode != 0 and "at least one of --l2" in bad.stderr
