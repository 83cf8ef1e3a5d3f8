"""Spreading a workspace sweep over a ``dask.distributed`` cluster (``Device.workspace(client=…)``):
the grid in slabs of whole lines, each run on a worker from home, gathered into the same table and
summary as a single-process sweep. Imported only when a client is given, so dask stays optional."""

from __future__ import annotations

import os
import time
from typing import TYPE_CHECKING, Any, Optional

import numpy as np
import numpy.typing as npt

from ._hd2 import WORKSPACE_COLUMNS as _WORKSPACE_COLUMNS
from ._hd2 import Error
from .results import F64, WorkspaceResult

if TYPE_CHECKING:
    from .device import Device


def workspace_slab(device: "Device", lo: Any, hi: Any, resolution: float, axes: Any,
                    start: int, stop: int) -> F64:
    """One slab of a distributed sweep (runs on a worker; the device arrives pickled)."""
    slab: F64 = device._native.workspace_slab(lo, hi, resolution, axes, start, stop)
    return slab


def distributed_workspace(device: "Device", lo: npt.ArrayLike, hi: npt.ArrayLike, resolution: float,
                           axes: F64, threshold: float, client: Any,
                           slabs: Optional[int]) -> WorkspaceResult:
    lo_a, hi_a = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    lines = int(device._native.workspace_lines(lo_a, hi_a, resolution, axes))
    if slabs is not None and (not isinstance(slabs, int) or slabs < 1):
        raise Error(f"slabs: expected a positive integer, got {slabs!r}")
    cluster = None
    owned = False
    if isinstance(client, str):
        from dask.distributed import Client, LocalCluster

        if client == "local":
            cluster = LocalCluster(n_workers=os.cpu_count() or 1, threads_per_worker=1,
                                   processes=True, dashboard_address=None)  # type: ignore[no-untyped-call]
            client = Client(cluster)  # type: ignore[no-untyped-call]
        else:
            client = Client(client)  # type: ignore[no-untyped-call]
        owned = True
    try:
        workers = max(1, len(client.scheduler_info().get("workers", {})))
        n = max(1, min(lines, slabs or 4 * workers))
        bounds = [(lines * i // n, lines * (i + 1) // n) for i in range(n)]
        start = time.perf_counter()
        futures = [client.submit(workspace_slab, device, lo_a, hi_a, resolution, axes, a, b, pure=False)
                   for a, b in bounds]
        parts: list[F64] = client.gather(futures)
        wall = time.perf_counter() - start
    finally:
        if owned:
            client.close()
            if cluster is not None:
                cluster.close()
    table = np.concatenate(parts, axis=0) if parts else np.zeros((0, 16))
    summary = device._native.workspace_summary(lo_a, hi_a, resolution, axes, threshold, table, wall)
    return WorkspaceResult({"table": table, "columns": list(_WORKSPACE_COLUMNS), "summary": summary})
