"""Design-space exploration of the HD² family: score many variants of named dimensions
(``l2``, ``l3``, ``l7``, ``spacing``, ...) by their workspace — reachable volume,
well-conditioned volume, min/median conditioning — in one process or on Dask.

Each evaluation is a picklable task (a plain function of a dict), so the same code runs on a
``dask.distributed`` cluster: pass a ``Client`` or a scheduler address as ``client``.
"""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Sequence

from . import _hd2
from ._hd2 import Error
from .device import Device

__all__ = ["PARAMETERS", "designs", "samples", "evaluate", "explore", "best", "pareto"]

PARAMETERS = ("l1", "l2", "l3", "l6", "l7", "spacing")


def designs(parameters: Dict[str, Sequence[float]]) -> List[Dict[str, float]]:
    """The grid of every combination of the given parameter values (the first parameter varies
    slowest), as ``hd2 design --l2 … --l7 …`` builds it."""
    return [dict(d) for d in _hd2.design_grid(list(parameters.items()))]


def samples(ranges: Dict[str, Any], n: int, seed: int = 0) -> List[Dict[str, float]]:
    """``n`` random designs: each named parameter uniform over its ``(lo, hi)`` range, or drawn
    from its list of values. The generator is the core's (PCG-64, drawing the parameters in the
    order of ``PARAMETERS``), so ``samples(ranges, n, seed)`` gives exactly the designs of
    ``hd2 design --samples n --seed seed`` with the same ranges."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise Error(f"n: need at least one sample, got {n!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise Error(f"seed: a non-negative integer, got {seed!r}")
    return [dict(d) for d in _hd2.design_samples(list(ranges.items()), n, seed)]


def evaluate(design: Dict[str, float], half_extent: float = 0.16, resolution: float = 0.04,
             threshold: float = 20.0) -> Dict[str, Any]:
    """Scores one design (the core's score, as ``hd2 design`` computes it): a workspace sweep of
    the box ``±half_extent`` around its nominal handle point along its nominal axis. A design
    whose nominal pose cannot be reached scores zero volume (``feasible = False``, the reason
    in ``error``). The dict holds every dimension (``l1`` … ``spacing``) and the score."""
    unknown = sorted(set(design) - set(PARAMETERS))
    if unknown:
        raise Error(f"unknown design parameter(s) {unknown}: use {', '.join(PARAMETERS)}")
    score: Dict[str, Any] = _hd2.design_score(
        [(k, float(v)) for k, v in design.items()], float(half_extent), float(resolution), float(threshold))
    return score


def explore(base_device: Optional[Device] = None, parameters: Optional[Dict[str, Any]] = None,
            client: Any = None, n_samples: Optional[int] = None, seed: int = 0,
            **evaluate_options: float) -> List[Dict[str, Any]]:
    """Scores every combination of ``parameters`` (a dict name → values) of the HD² family, or
    with ``n_samples`` that many random designs (``parameters``: name → ``(lo, hi)`` range or
    values; see ``samples``).

    ``base_device``: None (the HD² preset) or a device of the HD² family
    (``Device.hd2(l2=…, …)``): the named parameters vary its dimensions, the others keep its
    values. ``client``: None runs in this process; a ``dask.distributed.Client`` or a scheduler
    address (string) maps the evaluations over that cluster. Results come back in design order,
    with the same numbers either way.
    """
    base: Dict[str, float] = {}
    if base_device is not None:
        dims = base_device._native.dimensions()
        if dims is None:
            raise Error("base_device: named parameters apply to the HD² family (Device.hd2(...)); "
                        "a device read from a file has no named dimensions")
        base = dict(dims)
    if n_samples is None:
        grid = designs(parameters or {"l2": [0.215]})
    else:
        grid = samples(parameters or {"l2": (0.19, 0.24)}, n_samples, seed)
    grid = [{**base, **d} for d in grid]
    if client is None:
        return [evaluate(d, **evaluate_options) for d in grid]
    if isinstance(client, str):
        from dask.distributed import Client

        client = Client(client)  # type: ignore[no-untyped-call]
    futures = client.map(evaluate, grid, pure=False, **evaluate_options)
    gathered: List[Dict[str, Any]] = client.gather(futures)
    return gathered


def best(results: List[Dict[str, Any]], key: str = "well_conditioned_volume") -> Dict[str, Any]:
    """The feasible result with the largest ``key`` (default: well-conditioned volume)."""
    ok = [r for r in results if r.get("feasible", True)]
    if not ok:
        raise Error("best: no feasible design")
    return max(ok, key=lambda r: r[key] if r[key] == r[key] else float("-inf"))


def pareto(results: List[Dict[str, Any]], x: str = "reachable_volume",
           y: str = "well_conditioned_volume") -> List[Dict[str, Any]]:
    """The feasible results no other beats in both ``x`` and ``y`` (larger is better), by
    decreasing ``x`` (the core's front, as ``hd2 design`` draws it)."""
    ok = [r for r in results if r.get("feasible")]
    return [ok[i] for i in _hd2.pareto_front([(float(r[x]), float(r[y])) for r in ok])]
