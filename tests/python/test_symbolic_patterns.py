"""Fuzzing hd2.symbolic's parameter patterns (issue 25 item 7): names, glob patterns and
``{pattern: symbol or expression}`` maps of any shape reach the pattern matcher, and whatever
they are the answer is a model or an ``hd2.Error`` naming the problem — never another
exception, a hang or a symbol named by an expression. Hypothesis runs derandomized (the same
examples in every run, in the test command). Defects this found, pinned as ``@example``s: a
value that is no expression (``object()``, bytes) escaped as SymPy's own ``SympifyError``, and
NaN was taken as a parameter's value."""

import math

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import hd2

sp = pytest.importorskip("sympy")
from hd2 import symbolic  # noqa: E402

DEV = hd2.Device.hd2()
ARM = DEV.arms[0]

# What patterns are made of: the names' own pieces, glob syntax, separators and odd characters.
PIECES = ["A", "B", ".", "*", "?", "[", "]", "!", "^", "-", "row", "0", "1", "5", "9", "a", "d", "alpha",
          "theta", "base", "x", "_", " ", "\\", "é", "\x00", "**", "[!0-9]", "[a-"]
patterns = st.lists(st.sampled_from(PIECES), max_size=8).map("".join)
values = st.one_of(
    st.none(),
    st.text(max_size=12),
    patterns,
    st.integers(min_value=-10**30, max_value=10**30),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([sp.Symbol("L2"), -sp.Symbol("L7"), sp.Integer(0), sp.nan, sp.zoo]),
    st.builds(object),
    st.lists(st.integers(), max_size=3),
    st.binary(max_size=4),
)
specs = st.one_of(
    patterns,
    st.lists(st.one_of(patterns, st.integers(), st.none()), max_size=4),
    st.dictionaries(st.one_of(patterns, st.integers()), values, max_size=4),
)


def check(source, spec):
    # max_parameters=0 is refused after the patterns are resolved, so every spec is matched
    # against the parameter names and no closed form is built (they take seconds each).
    with pytest.raises(hd2.Error) as e:
        symbolic.model(source, spec, max_parameters=0)
    assert str(e.value)


@settings(max_examples=300, derandomize=True, deadline=None, database=None)
@given(specs)
@example("*.row1.a")
@example({"*.row1.a": "L2 + "})
@example({"A.row1.a": object()})
@example({"A.row1.a": float("nan")})
@example({"[": None})
@example(["A.row1.a", 3])
@example({"*": b"x"})
def test_device_patterns_are_a_model_or_an_hd2_error(spec):
    check(DEV, spec)


@settings(max_examples=150, derandomize=True, deadline=None, database=None)
@given(specs)
@example("row1.a")
@example({"row*.d": "L 1"})
def test_arm_patterns_are_a_model_or_an_hd2_error(spec):
    check(ARM, spec)


def test_a_resolved_pattern_builds_the_model_it_names():
    """The matcher's positive side, once: a pattern that resolves builds a model with exactly
    the parameters it matched (the fuzz above stops before building)."""
    m = symbolic.model(ARM, {"row1.a": "L2"})
    assert [str(p) for p in m.parameters] == ["L2"] and not math.isnan(m.values["L2"])
