"""Code generation: closed forms as dependency-free Rust, C99 or Python source, with common
subexpressions shared and operation counts reported. SymPy's own printers (``rust_code``,
``ccode``, ``pycode``) write every expression; this module only lays out the function."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence

import sympy as sp  # type: ignore[import-untyped]
from sympy.printing.c import ccode  # type: ignore[import-untyped]
from sympy.printing.codeprinter import CodePrinter  # type: ignore[import-untyped]
from sympy.printing.precedence import PRECEDENCE  # type: ignore[import-untyped]
from sympy.printing.pycode import pycode  # type: ignore[import-untyped]
from sympy.printing.rust import RustCodePrinter  # type: ignore[import-untyped]

from .._hd2 import Error

if TYPE_CHECKING:
    from ._model import Model

__all__ = ["Generated", "generate", "count_operations"]

LANGUAGES = ("rust", "c", "python")
"""The languages :meth:`Model.code` writes."""


@dataclass
class Generated:
    """Generated source for one function ``name(q, p, out)``.

    ``q`` is the concatenated joint vector (the core's order; :attr:`joints` names its entries),
    ``p`` the symbolic parameters (:attr:`parameters`), ``out`` the outputs flattened row-major one
    after another (:attr:`outputs`: name, shape, first index)."""

    lang: str
    """``"rust"``, ``"c"`` or ``"python"``."""
    name: str
    """The function's name."""
    source: str
    """The source text (one self-contained file)."""
    joints: list[str]
    """Names of the entries of ``q``."""
    parameters: list[str]
    """Names of the entries of ``p``."""
    outputs: list[tuple[str, tuple[int, ...], int]]
    """Per output: name, shape, first index in ``out``."""
    size: int
    """Length of ``out``."""
    operations: dict[str, int] = field(default_factory=dict)
    """Operation counts of the generated body (after common subexpressions): ``ADD``, ``MUL``,
    ``SIN``, … and ``total`` (``sympy.count_ops``)."""
    operations_without_cse: int = 0
    """The total operation count of the same outputs without common subexpressions."""

    def write(self, path: Any) -> None:
        """Writes :attr:`source` to ``path``."""
        with open(path, "w", encoding="utf-8") as f:
            f.write(self.source)

    def function(self) -> Callable[..., list[float]]:
        """The Python source compiled into a callable ``f(q, p=()) -> list`` (python only)."""
        if self.lang != "python":
            raise Error(f"function(): only generated Python can be called here, this is {self.lang}")
        scope: dict[str, Any] = {}
        exec(compile(self.source, f"<hd2.symbolic {self.name}>", "exec"), scope)
        return scope[self.name]  # type: ignore[no-any-return]


def count_operations(exprs: Sequence[sp.Expr]) -> dict[str, int]:
    """``sympy.count_ops`` of ``exprs`` by kind, plus ``total``."""
    counts: dict[str, int] = {}
    for e in exprs:
        visual = sp.count_ops(e, visual=True)
        for term, k in sp.sympify(visual).as_coefficients_dict().items():
            if term == 1 or k == 0:
                continue
            counts[str(term)] = counts.get(str(term), 0) + int(k)
    counts["total"] = sum(counts.values())
    return counts


def _outputs(exprs: Any) -> list[tuple[str, sp.Matrix]]:
    if isinstance(exprs, Mapping):
        items = list(exprs.items())
    elif isinstance(exprs, (list, tuple)):
        items = [(f"out{i}", e) for i, e in enumerate(exprs)]
    else:
        items = [("out", exprs)]
    out = []
    for name, e in items:
        if e is None:
            raise Error(f"code(): output '{name}' is None (no closed form)")
        m = sp.Matrix(e) if isinstance(e, sp.MatrixBase) else sp.Matrix([[sp.sympify(e)]])
        out.append((str(name), m))
    return out


def _rust_number(e: sp.Expr) -> str:
    return f"{float(e)!r}_f64"


class _RustPrinter(RustCodePrinter):  # type: ignore[misc]
    """SymPy's Rust printer with every number an ``f64`` and no float casts.

    SymPy 1.14's ``RustCodePrinter`` rebuilds a product with a rational coefficient through float
    casts and then drops the parentheses of a sum inside it (``-3/10·x·(y + z)`` prints as
    ``-3_f64/10.0*x*y + z``); every value here is ``f64`` anyway, so products and sums print as
    the generic code printer does, integers as ``f64`` literals, and powers as method calls."""

    def _print_Integer(self, expr: Any, _type: bool = False) -> str:
        return f"{int(expr)}_f64"

    def _print_Mul(self, expr: Any) -> str:
        return str(CodePrinter._print_Mul(self, expr))

    def _print_Add(self, expr: Any, order: Any = None) -> str:
        return str(CodePrinter._print_Add(self, expr, order))

    def _print_Pow(self, expr: Any) -> str:
        base = self.parenthesize(expr.base, PRECEDENCE["Func"])
        e = expr.exp
        if e == -1:
            return f"{base}.recip()"
        if e.is_Integer:
            return f"{base}.powi({int(e)})"
        if e == sp.S.Half:
            return f"{base}.sqrt()"
        return f"{base}.powf({self._print(e)})"


def rust_code(e: sp.Expr) -> str:
    """``e`` as a Rust ``f64`` expression."""
    return str(_RustPrinter().doprint(e))


def generate(model: "Model", exprs: Any, lang: str = "rust", name: str = "hd2_kernel") -> Generated:
    """The function ``name`` computing ``exprs`` (see :meth:`Model.code`)."""
    if lang not in LANGUAGES:
        raise Error(f"unknown language '{lang}': expected one of {', '.join(LANGUAGES)}")
    if not name.isidentifier():
        raise Error(f"code(): the function name must be an identifier, got '{name}'")
    joints, params = model.all_joints(), list(model.parameters.values())
    qs = [sp.Symbol(f"q{i}", real=True) for i in range(len(joints))]
    ps = [sp.Symbol(f"p{i}", real=True) for i in range(len(params))]
    rename = dict(zip(joints + params, qs + ps))
    outputs = _outputs(exprs)
    flat: list[sp.Expr] = []
    layout: list[tuple[str, tuple[int, ...], int]] = []
    for n, m in outputs:
        layout.append((n, (m.rows, m.cols), len(flat)))
        for e in m:
            e = sp.sympify(e)
            extra = e.free_symbols - set(rename)
            if extra:
                raise Error(f"code(): output '{n}' has symbols the model does not know: {sorted(map(str, extra))}")
            # A spherical joint's sinc(x) = sin(x)/x (exact to rounding for every x ≠ 0: no
            # cancellation), 1 at x = 0: the languages' libm has no sinc.
            e = e.replace(sp.sinc, lambda x: sp.Piecewise((sp.Integer(1), sp.Eq(x, 0)),
                                                           (sp.sin(x) / x, True)))
            # Exact constants (43/200, √2/2, π/2) become f64 literals: no division or sqrt at
            # run time, the same doubles the core holds.
            flat.append(e.xreplace(rename).evalf(17))
    replacements, reduced = sp.cse(flat, symbols=sp.numbered_symbols("t"), optimizations="basic")
    used: set[sp.Basic] = set()
    for e in [v for _, v in replacements] + list(reduced):
        used |= e.free_symbols
    # Only the inputs the outputs read are bound (no unused locals: the C compiles with -Wall).
    qs_used = [(i, s) for i, s in enumerate(qs) if s in used]
    ps_used = [(i, s) for i, s in enumerate(ps) if s in used]
    ops = count_operations([v for _, v in replacements] + list(reduced))
    plain = count_operations(flat)["total"]
    header = [
        f"{name}: generated by hd2.symbolic from '{model.name}'.",
        f"q ({len(qs)}): " + ", ".join(map(str, joints)),
        f"p ({len(ps)}): " + (", ".join(map(str, params)) or "none"),
        f"out ({len(flat)}): " + "; ".join(f"{n} {'x'.join(map(str, s))} at {o}" for n, s, o in layout),
        f"operations: {ops['total']} after common subexpressions ({plain} without); "
        + ", ".join(f"{k} {v}" for k, v in sorted(ops.items()) if k != "total"),
    ]
    if lang == "rust":
        src = _rust(name, header, (len(qs), len(ps)), qs_used + ps_used, replacements, reduced)
    elif lang == "c":
        src = _c(name, header, qs_used + ps_used, replacements, reduced)
    else:
        src = _python(name, header, qs_used + ps_used, replacements, reduced)
    return Generated(lang, name, src, [str(s) for s in joints], [str(s) for s in params], layout,
                     len(flat), ops, plain)


def _bindings(inputs: list[tuple[int, sp.Symbol]]) -> list[tuple[str, str]]:
    """``(local, source)`` per used input: ``q3`` reads ``q[3]``, ``p1`` reads ``p[1]``."""
    return [(str(s), f"{str(s)[0]}[{i}]") for i, s in inputs]


def _rust(name: str, header: list[str], sizes: tuple[int, int], inputs: list[tuple[int, sp.Symbol]],
          replacements: list[tuple[sp.Symbol, sp.Expr]], reduced: list[sp.Expr]) -> str:
    def expr(e: sp.Expr) -> str:
        return _rust_number(e) if e.is_Number else str(rust_code(e))

    body = [f"    let {s} = {expr(v)};" for s, v in replacements]
    body += [f"    out[{i}] = {expr(e)};" for i, e in enumerate(reduced)]
    uses_pi = any("PI" in line for line in body)
    lines = [f"// {h}" for h in header]
    lines += [
        "",
        "/// Generated closed form (see the header for the layout of `q`, `p` and `out`).",
        "#[allow(non_snake_case, unused_variables, clippy::all)]",
        f"pub fn {name}(q: &[f64; {sizes[0]}], p: &[f64; {sizes[1]}], out: &mut [f64; {len(reduced)}]) {{",
    ]
    if uses_pi:
        lines.append("    use std::f64::consts::PI;")
    lines += [f"    let {local} = {src};" for local, src in _bindings(inputs)]
    lines += body + ["}", ""]
    return "\n".join(lines)


def _c(name: str, header: list[str], inputs: list[tuple[int, sp.Symbol]],
       replacements: list[tuple[sp.Symbol, sp.Expr]], reduced: list[sp.Expr]) -> str:
    def expr(e: sp.Expr) -> str:
        return repr(float(e)) if e.is_Number else str(ccode(e, standard="c99"))

    lines = [f"/* {h} */" for h in header]
    lines += [
        "#include <math.h>",
        "#ifndef M_PI",
        "#define M_PI 3.14159265358979323846",
        "#endif",
        "",
        f"void {name}(const double *q, const double *p, double *out) {{",
        "    (void)q; (void)p;",
    ]
    lines += [f"    const double {local} = {src};" for local, src in _bindings(inputs)]
    lines += [f"    const double {s} = {expr(v)};" for s, v in replacements]
    lines += [f"    out[{i}] = {expr(e)};" for i, e in enumerate(reduced)]
    lines += ["}", ""]
    return "\n".join(lines)


def _python(name: str, header: list[str], inputs: list[tuple[int, sp.Symbol]],
            replacements: list[tuple[sp.Symbol, sp.Expr]], reduced: list[sp.Expr]) -> str:
    def expr(e: sp.Expr) -> str:
        return repr(float(e)) if e.is_Number else str(pycode(e, fully_qualified_modules=True))

    lines = [f"# {h}" for h in header]
    lines += ["import math", "", "", f"def {name}(q, p=()):"]
    lines += [f'    """Generated closed form: {len(reduced)} outputs (layout in the header)."""']
    lines += [f"    {local} = {src}" for local, src in _bindings(inputs)]
    lines += [f"    {s} = {expr(v)}" for s, v in replacements]
    lines += ["    return ["] + [f"        {expr(e)}," for e in reduced] + ["    ]", ""]
    return "\n".join(lines)
