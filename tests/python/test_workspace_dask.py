"""Device.workspace(client=...) (issue 12): slabs of grid lines over a dask.distributed cluster
give exactly the single-process table and summary."""

import numpy as np
import pytest

import hd2

BOX = dict(resolution=0.03, threshold=20.0)


def box(dev):
    c = dev.handle_pose(0, dev.home[0])[:3, 3]
    return c - np.array([0.09, 0.06, 0.06]), c + np.array([0.09, 0.06, 0.06])


def same_summary(a, b):
    for k in a:
        if k in ("wall_time_s", "poses_per_second"):
            continue
        assert a[k] == b[k] or (a[k] != a[k] and b[k] != b[k]), k


def test_two_process_local_cluster_equals_single_process():
    import distributed

    dev = hd2.Device.hd2()
    lo, hi = box(dev)
    axes = [[0.0, 1.0, 0.0], [0.0, 0.8, 0.6]]
    local = dev.workspace(lo, hi, axes=axes, **BOX)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            # Uneven slabs (7 of them) and the default (four per worker).
            for slabs in (7, None):
                remote = dev.workspace(lo, hi, axes=axes, client=client, slabs=slabs, **BOX)
                np.testing.assert_array_equal(remote.table, local.table)
                assert remote.columns == local.columns
                same_summary(remote.summary, local.summary)
                assert remote.summary["poses_per_second"] > 0
    assert local.summary["reachable_poses"] > 0


def test_embedded_local_cluster(monkeypatch):
    dev = hd2.Device.hd2()
    lo, hi = box(dev)
    local = dev.workspace(lo, hi, **BOX)
    monkeypatch.setattr("os.cpu_count", lambda: 2)
    remote = dev.workspace(lo, hi, client="local", **BOX)
    np.testing.assert_array_equal(remote.table, local.table)
    same_summary(remote.summary, local.summary)


def test_bad_slabs_and_tables_are_errors():
    dev = hd2.Device.hd2()
    lo, hi = box(dev)
    with pytest.raises(hd2.Error, match="slabs: expected a positive integer"):
        dev.workspace(lo, hi, client="local", slabs=0, **BOX)
    n = dev._native.workspace_lines(lo, hi, 0.03, [[0.0, 1.0, 0.0]])
    with pytest.raises(hd2.Error, match="grid lines"):
        dev._native.workspace_slab(lo, hi, 0.03, [[0.0, 1.0, 0.0]], 0, n + 1)
    with pytest.raises(hd2.Error, match=r"table: expected shape"):
        dev._native.workspace_summary(lo, hi, 0.03, [[0.0, 1.0, 0.0]], 20.0, np.zeros((3, 16)), 1.0)
    full = dev.workspace(lo, hi, **BOX).table.copy()
    full[0, 15] = 7.0
    with pytest.raises(hd2.Error, match="class code 7"):
        dev._native.workspace_summary(lo, hi, 0.03, [[0.0, 1.0, 0.0]], 20.0, full, 1.0)
