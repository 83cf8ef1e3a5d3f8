"""``python -m hd2.symbolic``: the closed forms of a device from a terminal.

Without ``--latex`` or ``--code`` it prints a report (dependency, singularity factors, what the
numeric classifier calls them with ``--classify``, operation counts). ``--latex`` writes the
equations as LaTeX, ``--code c|rust|python`` the generated functions; ``--out DIR`` writes the
files there (``hd2_symbolic.tex``, ``hd2_symbolic.rs``/``.c``/``.py``, ``report.md``) instead of
printing them. Exit status 0, or 2 on a bad argument (an unknown parameter or file)."""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Any, Optional, Sequence

from .._hd2 import Error
from ..device import Device
from . import _model
from ._codegen import LANGUAGES
from ._model import HD2_SYMBOLS, Model

__all__ = ["main", "build_model", "quantities", "latex_document"]

_EXT = {"rust": "rs", "c": "c", "python": "py"}


def build_model(device: Optional[str], symbols: Sequence[str], values: Sequence[str],
                max_parameters: int = _model.MAX_PARAMETERS) -> Model:
    """The model the command works on: the HD² preset with the paper's symbols (``--symbols``
    among ``L1 L2 L3 L6 L7``, ``--value L6=0``), or a device file with parameters by name."""
    numbers: dict[str, float] = {}
    for v in values:
        name, sep, text = v.partition("=")
        if not sep:
            raise Error(f"--value: expected NAME=NUMBER, got '{v}'")
        try:
            numbers[name.strip()] = float(text)
        except ValueError:
            raise Error(f"--value {name}: '{text}' is not a number") from None
    if device is None:
        if not symbols or all(s in HD2_SYMBOLS for s in symbols):
            chosen = [s for s in (symbols or HD2_SYMBOLS) if s not in numbers]
            return _model.hd2(chosen, **numbers)
        if numbers:
            raise Error("--value applies to the HD² preset's paper symbols only")
        return _model.model(Device.hd2(), list(symbols), max_parameters=max_parameters)
    if numbers:
        raise Error("--value applies to the HD² preset's paper symbols only")
    return _model.model(Device.from_toml(device), list(symbols), max_parameters=max_parameters)


def quantities(m: Model) -> dict[str, Any]:
    """The closed forms the command exports, by name: each arm's handle pose and Jacobian in
    {W}, the wrist centres, the handle-length condition and compatibility row (when they have a
    closed form) and the singularity conditions."""
    out: dict[str, Any] = {}
    for a in m.arm_names:
        out[f"forward_{a}"] = m.forward(a)
        out[f"jacobian_{a}"] = m.jacobian(a)
    for a, u in m.wrist_centres().items():
        if u is not None:
            out[f"wrist_centre_{a}"] = u
    if m.handle_length_condition() is not None:
        out["handle_length_condition"] = m.handle_length_condition()
        out["compatibility"] = m.compatibility()
    for name, e in m.singularities().items():
        out[name.replace(".", "_")] = e
    return out


def latex_document(m: Model) -> str:
    """A LaTeX fragment (``align*`` blocks) with every exported quantity."""
    lines = [f"% hd2.symbolic: {m.name}; parameters {', '.join(m.parameters) or 'none'}"]
    dep = m.dependency()
    lines.append(f"% dependency: $^{{{dep.second}}} = {dep.sign:+d} $^{{{dep.first}}} "
                 f"({'identically' if dep.dependent else 'NOT dependent'})")
    for name, e in quantities(m).items():
        label = name.replace("_", "\\_")
        lines += ["\\begin{align*}", f"\\mathrm{{{label}}} &= {m.latex(e)}", "\\end{align*}"]
    return "\n".join(lines) + "\n"


def report(m: Model, classify: bool, lang: str = "rust") -> str:
    """The Markdown report: dependency, factored singularity conditions (and the numeric
    classifier's verdict with ``classify``), and the generated code's operation counts."""
    lines = [f"# hd2.symbolic: {m.name}", "", f"Parameters: {', '.join(m.parameters) or 'none'}", ""]
    dep = m.dependency()
    verdict = "identically (the simplified difference is 0)" if dep.dependent else "not dependent"
    lines += [f"Dependency: ${dep.second} = {dep.sign:+d} · ${dep.first}: {verdict}", ""]
    lines += ["## Singularity conditions", ""]
    for name, factors in m.singularity_factors().items():
        lines.append(f"- {name}: " + " · ".join(f"({f})" + (f"^{k}" if k > 1 else "") for f, k in factors))
    if classify:
        from ._singular import classify as run

        lines += ["", "## What the numeric classifier calls them", ""]
        for name, rows in run(m).items():
            for r in rows:
                classes = ", ".join(f"{k} ×{v}" for k, v in r["classes"].items())
                sig = ", ".join(f"σ_min({k}) {v:.1e}" for k, v in r["sigma_min"].items())
                lines.append(f"- {name}: {r['factor']} = 0 → {classes} ({sig})")
    c = m.compatibility()
    lines += ["", "## Compatibility row", "", "closed form: " + ("yes (handle-length condition)" if c is not None else "none"), ""]
    lines += [f"## Generated code ({lang}): operations per function", ""]
    for name, e in quantities(m).items():
        g = m.code({name: e}, lang=lang, name=name)
        lines.append(f"- {name}: {g.operations['total']} ({g.operations_without_cse} without common subexpressions)")
    return "\n".join(lines) + "\n"


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Runs the command; returns the exit status."""
    p = argparse.ArgumentParser(prog="python -m hd2.symbolic", description=(__doc__ or "").split("\n\n")[0])
    p.add_argument("--device", help="device file (TOML); default: the HD² preset with the paper's L1..L7")
    p.add_argument("--symbols", nargs="*", default=[], metavar="NAME",
                   help="symbolic parameters: L1 L2 L3 L6 L7 for the preset, or names/globs of Device.parameter_names")
    p.add_argument("--value", action="append", default=[], metavar="NAME=NUMBER",
                   help="fix a paper symbol of the preset (e.g. L6=0, the closed-form compatibility case)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--latex", action="store_true", help="write the equations as LaTeX")
    g.add_argument("--code", choices=LANGUAGES, help="write generated functions in this language")
    p.add_argument("--classify", action="store_true", help="report what the numeric classifier calls each factor")
    p.add_argument("--out", help="write the files into this folder instead of printing")
    p.add_argument("--max-parameters", type=int, default=_model.MAX_PARAMETERS, metavar="N",
                   help=f"refuse more symbolic parameters than this (default {_model.MAX_PARAMETERS}: "
                        "more take minutes)")
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    try:
        m = build_model(args.device, args.symbols, args.value, args.max_parameters)
        if args.latex:
            text, file = latex_document(m), "hd2_symbolic.tex"
        elif args.code:
            parts = [m.code({n: e}, lang=args.code, name=n.lower()).source for n, e in quantities(m).items()]
            text, file = "\n".join(parts), f"hd2_symbolic.{_EXT[args.code]}"
        else:
            text, file = report(m, args.classify), "report.md"
    except (Error, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.out:
        os.makedirs(args.out, exist_ok=True)
        path = os.path.join(args.out, file)
        tmp = path + ".partial"
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
        print(f"wrote {path} ({time.perf_counter() - t0:.1f} s)")
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
