"""Design-space exploration of the HD² family: score many variants of named dimensions
(``l2``, ``l3``, ``l7``, ``spacing``, ...) by their workspace — reachable volume,
well-conditioned volume, min/median conditioning — in one process or on Dask.

Each evaluation is a picklable task (a plain function of a dict), so the same code runs on a
``dask.distributed`` cluster: pass a ``Client`` or a scheduler address as ``client``.
"""

from __future__ import annotations

import itertools
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from .device import Device

__all__ = ["PARAMETERS", "designs", "samples", "evaluate", "explore", "best", "pareto"]

PARAMETERS = ("l1", "l2", "l3", "l6", "l7", "spacing")


def designs(parameters: Dict[str, Sequence[float]]) -> List[Dict[str, float]]:
    """The grid of every combination of the given parameter values (in the order given)."""
    unknown = sorted(set(parameters) - set(PARAMETERS))
    if unknown:
        raise ValueError(f"unknown design parameter(s) {unknown}: use {', '.join(PARAMETERS)}")
    if not parameters or any(len(v) == 0 for v in parameters.values()):
        raise ValueError("parameters: give at least one value for each named parameter")
    names = list(parameters)
    return [dict(zip(names, map(float, combo))) for combo in itertools.product(*(parameters[n] for n in names))]


def samples(ranges: Dict[str, Any], n: int, seed: int = 0) -> List[Dict[str, float]]:
    """``n`` random designs: each named parameter uniform over its ``(lo, hi)`` range, or drawn
    from its list of values (numpy's ``default_rng(seed)``: the same seed, the same designs)."""
    unknown = sorted(set(ranges) - set(PARAMETERS))
    if unknown:
        raise ValueError(f"unknown design parameter(s) {unknown}: use {', '.join(PARAMETERS)}")
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n: need at least one sample, got {n!r}")
    rng = np.random.default_rng(seed)
    out: List[Dict[str, float]] = [{} for _ in range(int(n))]
    for name, spec in ranges.items():
        if isinstance(spec, tuple) and len(spec) == 2:
            lo, hi = float(spec[0]), float(spec[1])
            if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi):
                raise ValueError(f"{name}: range ({lo}, {hi}) must be positive and increasing")
            values = rng.uniform(lo, hi, size=int(n))
        else:
            choices = [float(v) for v in spec]
            if not choices:
                raise ValueError(f"{name}: give a (lo, hi) range or at least one value")
            values = rng.choice(choices, size=int(n))
        for d, v in zip(out, values):
            d[name] = float(v)
    return out


def evaluate(design: Dict[str, float], half_extent: float = 0.16, resolution: float = 0.04,
             threshold: float = 20.0) -> Dict[str, Any]:
    """Scores one design: a workspace sweep of the box ``±half_extent`` around its nominal
    handle point along its nominal axis. A design whose nominal pose cannot be reached scores
    zero volume (``feasible = False``)."""
    try:
        dev = Device.hd2(**design)
    except ValueError as e:
        return {**design, "feasible": False, "error": str(e), "reachable_volume": 0.0,
                "well_conditioned_volume": 0.0, "min_condition": float("nan"), "median_condition": float("nan")}
    pose = dev.handle_pose(0, dev.home[0])
    c = pose[:3, 3]
    ws = dev.workspace(c - half_extent, c + half_extent, resolution, axes=[pose[:3, 2]], threshold=threshold)
    s = ws.summary
    return {**design, "feasible": True, "error": "", "reachable_volume": s["reachable_volume"],
            "well_conditioned_volume": s["well_conditioned_volume"], "min_condition": s["min_condition"],
            "median_condition": s["median_condition"]}


def explore(base_device: Optional[Device] = None, parameters: Optional[Dict[str, Any]] = None,
            client: Any = None, n_samples: Optional[int] = None, seed: int = 0,
            **evaluate_options: float) -> List[Dict[str, Any]]:
    """Scores every combination of ``parameters`` (a dict name → values) of the HD² family, or
    with ``n_samples`` that many random designs (``parameters``: name → ``(lo, hi)`` range or
    values; see ``samples``).

    ``base_device``: None or the HD² preset (the named parameters vary its dimensions).
    ``client``: None runs in this process; a ``dask.distributed.Client`` or a scheduler address
    (string) maps the evaluations over that cluster. Results come back in design order, with
    the same numbers either way.
    """
    if base_device is not None and base_device.name != "HD2 reference":
        raise ValueError("base_device: named parameters apply to the HD² preset family (Device.hd2())")
    if n_samples is None:
        grid = designs(parameters or {"l2": [0.215]})
    else:
        grid = samples(parameters or {"l2": (0.19, 0.24)}, n_samples, seed)
    if client is None:
        return [evaluate(d, **evaluate_options) for d in grid]
    if isinstance(client, str):
        from dask.distributed import Client

        client = Client(client)
    futures = client.map(evaluate, grid, pure=False, **evaluate_options)
    return client.gather(futures)


def best(results: List[Dict[str, Any]], key: str = "well_conditioned_volume") -> Dict[str, Any]:
    """The result with the largest ``key`` (default: well-conditioned volume)."""
    return max(results, key=lambda r: (r[key] if np.isfinite(r[key]) else -np.inf))


def pareto(results: List[Dict[str, Any]], x: str = "reachable_volume",
           y: str = "well_conditioned_volume") -> List[Dict[str, Any]]:
    """The feasible results no other beats in both ``x`` and ``y`` (larger is better), by
    decreasing ``x``."""
    ok = sorted((r for r in results if r.get("feasible")), key=lambda r: (-r[x], -r[y]))
    front: List[Dict[str, Any]] = []
    for r in ok:
        if not front or r[y] > front[-1][y]:
            front.append(r)
    return front
