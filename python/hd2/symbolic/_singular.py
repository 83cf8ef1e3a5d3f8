"""Closed configurations on a singularity factor's zero set, and what the numeric classifier
calls them."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Optional

import numpy as np
import sympy as sp  # type: ignore[import-untyped]

from .._hd2 import Error, NotConvergedError

if TYPE_CHECKING:
    from ._model import Model

__all__ = ["random_closed", "zero_set", "classify"]


def random_closed(model: "Model", rng: np.random.Generator, spread: float = 0.04,
                  tilt: float = 0.4) -> list[np.ndarray]:
    """A random closed configuration of the model's device: the core's inverse kinematics for a
    handle point within ``spread`` (m, per axis) of the home handle point and an axis tilted up
    to ``tilt`` (rad) from the home axis, with a random handle spin."""
    dev = model._need_device("random_closed()")
    if not dev.has_home:
        raise Error("random_closed(): the device has no home configuration")
    home = dev.home
    h = dev.handle_pose(0, home[0])
    p0, a0 = h[:3, 3], h[:3, 2]
    for _ in range(50):
        p = p0 + rng.uniform(-spread, spread, 3)
        a = a0 + rng.uniform(-tilt, tilt, 3)
        try:
            return list(dev.inverse(p, a / np.linalg.norm(a), spin=float(rng.uniform(-1, 1)), guess=home).q)
        except Error:
            continue
    raise NotConvergedError("random_closed(): no reachable random pose in 50 tries")


def zero_set(model: "Model", factor: sp.Expr, seed: int = 0, start: Optional[list[np.ndarray]] = None,
             tol: float = 1e-14, max_iter: int = 80, attempts: int = 8) -> list[np.ndarray]:
    """A closed configuration (per-arm joint vectors) where ``factor`` vanishes: damped
    Gauss–Newton (Levenberg–Marquardt, minimum-norm steps) on ``[closure(q); factor(q)] = 0``
    with a central-difference Jacobian, from ``start`` or random closed configurations
    (``seed``, then up to ``attempts`` fresh ones when a start stalls in a local minimum). The
    core must agree that the result is closed. Raises ``hd2.NotConvergedError`` otherwise."""
    dev = model._need_device("zero_set()")
    g = model.lambdify(model.closure().col_join(sp.Matrix([[factor]])))
    rng = np.random.default_rng(seed)
    best = np.inf
    for attempt in range(attempts if start is None else 1):
        q0 = start if start is not None else random_closed(model, rng)
        sizes = [len(x) for x in q0]
        x = np.concatenate([np.asarray(v, dtype=float) for v in q0])
        x, r = _levenberg_marquardt(lambda v: np.ravel(g(v)), x, tol, max_iter)
        best = min(best, r)
        if r < tol:
            out, i = [], 0
            for n in sizes:
                out.append(x[i:i + n].copy())
                i += n
            if dev.closure_residual(out) <= 1e-12:
                return out
    raise NotConvergedError(f"zero_set(): no closed configuration on {factor} = 0 "
                            f"(best residual {best:.2e} from {attempts} starts)")


def _levenberg_marquardt(residual: Any, x: np.ndarray, tol: float, max_iter: int) -> tuple[np.ndarray, float]:
    r = residual(x)
    cost = float(np.max(np.abs(r)))
    lam = 1e-6
    for _ in range(max_iter):
        if cost < tol:
            break
        h = 1e-7
        jac = np.empty((r.size, x.size))
        for i in range(x.size):
            e = np.zeros_like(x)
            e[i] = h
            jac[:, i] = (residual(x + e) - residual(x - e)) / (2 * h)
        while True:
            step = -jac.T @ np.linalg.solve(jac @ jac.T + lam * np.eye(r.size), r)
            n = float(np.linalg.norm(step))
            if n > 0.3:
                step *= 0.3 / n
            trial = x + step
            rt = residual(trial)
            ct = float(np.max(np.abs(rt)))
            if ct < cost:
                x, r, cost = trial, rt, ct
                lam = max(lam / 10, 1e-15)
                break
            lam *= 10
            if lam > 1e6:
                return x, cost
    return x, cost


def classify(model: "Model", samples: int = 2, seed: int = 0) -> dict[str, list[dict[str, Any]]]:
    """For every joint-dependent factor of :meth:`Model.singularity_factors`: ``samples`` closed
    configurations on its zero set (:func:`zero_set`) and what the numeric core reports there —
    ``classification`` (regular, serial, parallel or idle), and the smallest singular values of
    ``J_a``, ``J_p`` and the device Jacobian. ``{name: [{"factor", "classes", "sigma_min"}, …]}``;
    a factor whose zero set was not reached in the workspace lists ``"unreached"`` samples."""
    if isinstance(samples, bool) or not isinstance(samples, int) or not 1 <= samples <= 1000:
        raise Error(f"classify(): samples must be an integer from 1 to 1000, got {samples!r}")
    dev = model._need_device("classify()")
    joints = set(model.all_joints())
    out: dict[str, list[dict[str, Any]]] = {}
    for name, factors in model.singularity_factors().items():
        rows = []
        for k, (f, _mult) in enumerate(factors):
            if not (f.free_symbols & joints):
                continue
            classes: dict[str, int] = {}
            sig: dict[str, float] = {}
            for s in range(samples):
                try:
                    q = zero_set(model, f, seed=seed + 1000 * k + s)
                except (NotConvergedError, Error):
                    classes["unreached"] = classes.get("unreached", 0) + 1
                    continue
                a = dev.analyze(q)
                classes[a.classification] = classes.get(a.classification, 0) + 1
                sv = a.singular_values
                for key, v in (("active", sv.active), ("passive", sv.passive), ("device", sv.device)):
                    sig[key] = max(sig.get(key, 0.0), float(np.min(v)))
            rows.append({"factor": f, "classes": classes, "sigma_min": sig})
        out[name] = rows
    return out
