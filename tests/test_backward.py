"""Backward projections (:mod:`intervalcdpr.backward`).

* inclusion (hypothesis, against exact values): pick x ∈ X (and y ∈ Y), compute
  z = op(x, y) exactly (``Fraction`` for the rational operations, mpmath at
  256 bits for the others), take a random Z whose float bounds provably
  bracket z, and check that the projection keeps x (and y) and stays inside X (Y);
* reference tables of known contractions and refutations (many rows from
  ibex's / codac's ``bwd_*`` tests), checked as "encloses the exact answer
  and is within 1e-9 of it";
* never-enlarge / canonical-empty / empty-propagation on random inputs, and
  batch evaluation equal to element-wise evaluation.
"""
from __future__ import annotations

import math
import sys
import zlib
from fractions import Fraction

import mpmath
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from intervalcdpr import backward as bw

INF = math.inf
MAX = sys.float_info.max
TINY = 5e-324
PREC = 256
EXAMPLES = 300
# No example database: writing it doubled the wall time; print_blob reproduces a failure.
PROP = settings(max_examples=EXAMPLES, deadline=None, database=None, print_blob=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much, HealthCheck.data_too_large])


# --------------------------------------------------------------------------
# exact values and float brackets
# --------------------------------------------------------------------------

def bracket(v, exact: bool = False) -> tuple[float, float]:
    """Floats ``lo <= v <= hi`` around an exact ``Fraction`` or a PREC-bit mpmath value.

    A ``Fraction`` is compared exactly. An mpmath value carries a rounding error
    far below ``2**-240`` relative, so its side of the nearest float is trusted
    only beyond that distance; closer than that, both neighbouring floats are
    taken, unless the caller knows the value to be exact (``exp(0) = 1``, ...).
    Transcendental values can be that close to a float: ``cos(1e-119)``.
    """
    if isinstance(v, Fraction):
        try:
            f = float(v)
        except OverflowError:
            f = INF if v > 0 else -INF
        if math.isinf(f):
            return (MAX, INF) if v > 0 else (-INF, -MAX)
        e = Fraction(f)
        if e == v:
            return f, f
        return (math.nextafter(f, -INF), f) if e > v else (f, math.nextafter(f, INF))
    f = float(v)
    if math.isinf(f):
        return (MAX, INF) if v > 0 else (-INF, -MAX)
    with mpmath.workprec(PREC):
        gap = mpmath.mpf(f) - v
        tol = abs(v) * mpmath.mpf(2) ** -240
    if gap > tol:
        return math.nextafter(f, -INF), f
    if gap < -tol:
        return f, math.nextafter(f, INF)
    if exact:
        return f, f
    return math.nextafter(f, -INF), math.nextafter(f, INF)


def mp_eval(expr):
    """An exact real given as a float, an int or an mpmath expression string ("pi/6", "sin(0.5)")."""
    if isinstance(expr, (int, float)):
        return mpmath.mpf(expr)
    names = {k: getattr(mpmath, k) for k in ("mpf", "pi", "e", "sqrt", "sin", "cos", "tan", "atan", "asin", "acos", "exp", "log", "inf")}
    return eval(expr, {"__builtins__": {}}, names)  # noqa: S307 - test data only


def _literal(expr):
    """The float of a plain number (``1.5``, ``"-(0.5)"``), or None for an expression with names."""
    if isinstance(expr, (int, float)):
        return float(expr)
    try:
        v = eval(expr, {"__builtins__": {}}, {})  # noqa: S307 - test data only
    except NameError:
        return None
    return float(v)


def lo_of(expr) -> float:
    """A float below the exact value of ``expr`` (the value itself for a number)."""
    lit = _literal(expr)
    if lit is not None:
        return lit
    with mpmath.workprec(PREC):
        v = mp_eval(expr)
        return float(v) if mpmath.isinf(v) else bracket(v)[0]


def hi_of(expr) -> float:
    """A float above the exact value of ``expr`` (the value itself for a number)."""
    lit = _literal(expr)
    if lit is not None:
        return lit
    with mpmath.workprec(PREC):
        v = mp_eval(expr)
        return float(v) if mpmath.isinf(v) else bracket(v)[1]


# --------------------------------------------------------------------------
# strategies
# --------------------------------------------------------------------------

SPECIAL = [0.0, -0.0, 1.0, -1.0, 0.5, -0.5, 2.0, -2.0, 3.0, 10.0, TINY, -TINY, 2.2250738585072014e-308,
           1e-300, -1e-300, 1e300, -1e300, MAX, -MAX, math.pi, -math.pi, math.pi / 2, -math.pi / 2, 1e6, -1e6]


def points(lo=None, hi=None, nonzero=False):
    """Finite floats in [lo, hi]: mostly moderate, with special values and the full range."""
    lo_ = -MAX if lo is None else lo
    hi_ = MAX if hi is None else hi
    cands = [s for s in SPECIAL if lo_ <= s <= hi_ and not (nonzero and s == 0)]
    parts = [
        st.floats(max(lo_, -10.0), min(hi_, 10.0)),
        st.floats(max(lo_, -1e6), min(hi_, 1e6)),
        st.floats(lo_, hi_, allow_nan=False, allow_infinity=False),
        st.sampled_from(cands),
    ]
    s = st.one_of(*parts)
    return s.filter(lambda v: v != 0) if nonzero else s


_SCALES = [1e-15, 1e-9, 1e-4, 0.1, 1.0, 10.0, 1e3]

#: How far an interval end goes beyond the point it must contain: not at all
#: (the point is an endpoint), a few ulps, relatively or absolutely near or far,
#: or to infinity. Built once: strategies created per example are slow.
WIDEN = st.one_of(
    st.just(("same",)),
    st.just(("inf",)),
    st.tuples(st.just("ulps"), st.integers(1, 6)),
    st.tuples(st.just("rel"), st.floats(0.0, 1.0), st.sampled_from(_SCALES)),
    st.tuples(st.just("abs"), st.floats(0.0, 1.0), st.sampled_from(_SCALES)),
)
WIDEN2 = st.tuples(WIDEN, WIDEN)


def beyond(v: float, spec, direction: float) -> float:
    """``v`` moved by ``spec`` (a draw of :data:`WIDEN`) toward ``direction`` (never past it the other way)."""
    kind = spec[0]
    if math.isinf(v) or kind == "same":
        return v
    if kind == "inf":
        return direction
    if kind == "ulps":
        for _ in range(spec[1]):
            v = math.nextafter(v, direction)
        return v
    d = (abs(v) if kind == "rel" else 1.0) * (spec[1] * spec[2])      # never inf * 0
    return v - d if direction < 0 else v + d   # round-to-nearest is monotone: stays on its side


def around(data, lo: float, hi: float, label: str) -> tuple[float, float]:
    """A random interval containing ``[lo, hi]``."""
    slo, shi = data.draw(WIDEN2, label=f"{label} widening")
    return beyond(lo, slo, -INF), beyond(hi, shi, INF)


def _check_keeps(res, orig, v, what):
    lo, hi = float(res[0]), float(res[1])
    assert not (math.isnan(lo) or math.isnan(hi)), (what, res)
    assert lo <= v <= hi, f"{what}: lost the point {v!r}: result [{lo!r}, {hi!r}] from {orig}"
    assert orig[0] <= lo and hi <= orig[1], f"{what}: enlarged {orig} to [{lo!r}, {hi!r}]"


# --------------------------------------------------------------------------
# inclusion properties
# --------------------------------------------------------------------------

def _mp(f, exact_at=None):
    """``x -> (value at PREC bits, known exact)``; ``exact_at`` is the argument where the value is exact."""
    def g(x):
        with mpmath.workprec(PREC):
            return f(mpmath.mpf(x)), x == exact_at
    return g


def _mp_sqrt(x):
    with mpmath.workprec(PREC):
        v = mpmath.sqrt(mpmath.mpf(x))
    f = float(v)
    return v, math.isfinite(f) and Fraction(f) ** 2 == Fraction(x)


def _rational(f):
    return lambda *a: (f(*a), True)


ANY_POINT = points()
NONZERO_POINT = points(nonzero=True)
ANGLE = st.floats(-20.0, 20.0)
HALF_WIDTH = st.floats(0.0, 7.0)

UNARY = {
    "neg": (bw.bwd_neg, ANY_POINT, _rational(lambda x: -Fraction(x))),
    "sqr": (bw.bwd_sqr, ANY_POINT, _rational(lambda x: Fraction(x) ** 2)),
    "abs": (bw.bwd_abs, ANY_POINT, _rational(lambda x: abs(Fraction(x)))),
    "sqrt": (bw.bwd_sqrt, points(0.0), _mp_sqrt),
    "exp": (bw.bwd_exp, points(-1e4, 1e4), _mp(mpmath.exp, 0.0)),
    "log": (bw.bwd_log, points(TINY), _mp(mpmath.log, 1.0)),
    "sin": (bw.bwd_sin, points(-1e7, 1e7), _mp(mpmath.sin, 0.0)),
    "cos": (bw.bwd_cos, points(-1e7, 1e7), _mp(mpmath.cos, 0.0)),
    "tan": (bw.bwd_tan, points(-1e7, 1e7), _mp(mpmath.tan, 0.0)),
    "atan": (bw.bwd_atan, ANY_POINT, _mp(mpmath.atan, 0.0)),
    "asin": (bw.bwd_asin, points(-1.0, 1.0), _mp(mpmath.asin, 0.0)),
    "acos": (bw.bwd_acos, points(-1.0, 1.0), _mp(mpmath.acos, 1.0)),
}

BINARY = {
    "add": (bw.bwd_add, ANY_POINT, lambda x, y: Fraction(x) + Fraction(y)),
    "sub": (bw.bwd_sub, ANY_POINT, lambda x, y: Fraction(x) - Fraction(y)),
    "mul": (bw.bwd_mul, ANY_POINT, lambda x, y: Fraction(x) * Fraction(y)),
    "div": (bw.bwd_div, NONZERO_POINT, lambda x, y: Fraction(x) / Fraction(y)),
    "min": (bw.bwd_min, ANY_POINT, lambda x, y: Fraction(min(x, y))),
    "max": (bw.bwd_max, ANY_POINT, lambda x, y: Fraction(max(x, y))),
}


def _compiled_projections() -> dict:
    """The scalar projections of the compiled HC4 (intervalcdpr.compiled) by the name of the numpy
    rule they reproduce: the inclusion tests below run on both."""
    try:
        from intervalcdpr import compiled as c
    except ImportError:         # numba missing: the compiled HC4 is not used either
        return {}
    from intervalcdpr.expr import ABS, ADD, MUL, NEG, SQR, SQRT, SUB

    def unary(op):
        return lambda zl, zh, xl, xh: c.bwd_unary(op, zl, zh, xl, xh)

    def binary(op):
        return lambda zl, zh, xl, xh, yl, yh: c.bwd_binary(op, zl, zh, xl, xh, yl, yh)

    return {"neg": unary(NEG), "sqr": unary(SQR), "abs": unary(ABS), "sqrt": unary(SQRT),
            "add": binary(ADD), "sub": binary(SUB), "mul": binary(MUL)}


COMPILED = _compiled_projections()


def _with_compiled(names):
    return [(n, "numpy") for n in sorted(names)] + [(n, "compiled") for n in sorted(names) if n in COMPILED]


@pytest.mark.parametrize("name, kernels", _with_compiled(UNARY))
@PROP
@given(data=st.data())
def test_unary_keeps_solutions(name, kernels, data):
    bwd, xs, f = UNARY[name]
    bwd = COMPILED[name] if kernels == "compiled" else bwd
    x = data.draw(xs, label="x")
    X = around(data, x, x, "X")
    Z = around(data, *bracket(*f(x)), "Z")
    _check_keeps(bwd(*Z, *X), X, x, f"{name}: Z={Z}")


@pytest.mark.parametrize("name, kernels", _with_compiled(BINARY))
@PROP
@given(data=st.data())
def test_binary_keeps_solutions(name, kernels, data):
    bwd, ys, f = BINARY[name]
    bwd = COMPILED[name] if kernels == "compiled" else bwd
    x = data.draw(ANY_POINT, label="x")
    y = data.draw(ys, label="y")
    X = around(data, x, x, "X")
    Y = around(data, y, y, "Y")
    Z = around(data, *bracket(f(x, y)), "Z")
    xl, xh, yl, yh = bwd(*Z, *X, *Y)
    _check_keeps((xl, xh), X, x, f"{name} x: Z={Z} Y={Y}")
    _check_keeps((yl, yh), Y, y, f"{name} y: Z={Z} X={X}")


@PROP
@given(data=st.data())
def test_pow_keeps_solutions(data):
    n = data.draw(st.integers(-7, 9), label="n")
    x = data.draw(NONZERO_POINT if n < 0 else ANY_POINT, label="x")
    X = around(data, x, x, "X")
    Z = around(data, *bracket(Fraction(x) ** n), "Z")
    _check_keeps(bw.bwd_pow(*Z, *X, n), X, x, f"pow {n}: Z={Z}")


@PROP
@given(data=st.data())
def test_trig_moderate_angles_keep_solutions(data):
    """sin/cos/tan on angles and domains of robot size, where contraction really happens."""
    name = data.draw(st.sampled_from(["sin", "cos", "tan"]), label="op")
    bwd, _, f = UNARY[name]
    x = data.draw(ANGLE, label="x")
    X = (x - data.draw(HALF_WIDTH, label="left"), x + data.draw(HALF_WIDTH, label="right"))
    Z = around(data, *bracket(*f(x)), "Z")
    _check_keeps(bwd(*Z, *X), X, x, f"{name}: Z={Z}")


# --------------------------------------------------------------------------
# reference tables
# --------------------------------------------------------------------------

E = None  # expected empty


def _interval(pair):
    return lo_of(pair[0]), hi_of(pair[1])


def _check_expected(res, expected, what, tol=1e-9):
    lo, hi = float(res[0]), float(res[1])
    if expected is E:
        assert lo == INF and hi == -INF, f"{what}: expected empty, got [{lo!r}, {hi!r}]"
        return
    with mpmath.workprec(PREC):
        elo, ehi = mp_eval(expected[0]), mp_eval(expected[1])
        assert lo <= hi, f"{what}: empty, expected {expected}"
        # encloses the exact answer ...
        assert mpmath.mpf(lo) <= elo and ehi <= mpmath.mpf(hi), f"{what}: [{lo!r}, {hi!r}] misses {expected}"
        # ... and is close to it
        for got, want in ((lo, elo), (hi, ehi)):
            if mpmath.isinf(want):
                assert got == float(want), f"{what}: [{lo!r}, {hi!r}] vs {expected}"
            else:
                assert abs(mpmath.mpf(got) - want) <= tol * max(1, abs(want)), f"{what}: [{lo!r}, {hi!r}] vs {expected}"


def _neg_expr(e):
    return -e if isinstance(e, (int, float)) else f"-({e})"


def _neg_pair(p):
    return None if p is None else (_neg_expr(p[1]), _neg_expr(p[0]))


def _shift_pair(p, s):
    return None if p is None else tuple(f"({v}){s}" for v in p)


#: (z, x, expected x) for sin; mirrored (sin(-x) = -sin x) and turned into cos rows below
SIN_TABLE = [
    (("sin(0.5)", "sin(1.5)"), (0, "pi/2"), (0.5, 1.5)),
    (("sin(0.5)", "sin(1.5)"), (0, "5*pi/2"), (0.5, "2*pi+1.5")),
    (("sin(0.5)", "sin(1.5)"), ("-2*pi", "pi/2"), ("-2*pi+0.5", 1.5)),
    (("sin(0.5)", "sin(1.5)"), ("-2*pi", "5*pi/2"), ("-2*pi", "5*pi/2")),   # 4.5π wide: kept
    (("sin(0.5)", "sin(1.5)"), ("-pi-0.4", "pi/2"), (0.5, 1.5)),
    (("sin(0.5)", "sin(1.5)"), ("-pi-0.5", "pi/2"), ("-pi-0.5", 1.5)),
    (("sin(0.5)", "sin(1.5)"), ("-3*pi/2", "pi/2"), ("-pi-1.5", 1.5)),
    (("sin(0.5)", "sin(1.5)"), (0.5, "pi-1.6"), (0.5, 1.5)),
    (("sin(0.5)", "sin(1.5)"), (0.5, "pi-1.5"), (0.5, "pi-1.5")),
    (("sin(0.5)", "sin(1.5)"), (0.5, "pi"), (0.5, "pi-0.5")),
    (("sin(0.5)", "sin(1.5)"), ("-pi-0.5", "pi-1.5"), ("-pi-0.5", "pi-1.5")),
    (("sin(0.5)", "sin(1.5)"), ("-3*pi/2", "pi"), ("-pi-1.5", "pi-0.5")),
    (("sin(0.5)", "sin(1.5)"), ("-pi/2", "pi/2"), (0.5, 1.5)),
    ((2, 3), ("-inf", "inf"), E),
    ((2, 3), (0, 1), E),
    (("sin(0.5)", 1), (0, "pi/2"), (0.5, "pi/2")),
    (("sin(0.5)", 1), (0, "5*pi/2"), (0.5, "5*pi/2")),
    (("sin(0.5)", 1), ("-2*pi", "pi/2"), ("-2*pi+0.5", "pi/2")),
    (("sin(0.5)", 1), ("-pi-0.5", "pi/2"), ("-pi-0.5", "pi/2")),
    (("sin(0.5)", 1), ("-3*pi/2", "pi"), ("-3*pi/2", "pi-0.5")),
    ((1, 1), (4, 6), E),
    ((0.5, 1), (0, "pi"), ("pi/6", "5*pi/6")),
    ((0.5, 1), (1, "pi"), (1, "5*pi/6")),
    ((-1, "-sqrt(2)/2"), (-1, 1), (-1, "-pi/4")),
    ((-0.25, 0.25), (1, 2), E),                         # sin > 0.84 on [1, 2]
    ((0.5, 1), (0, 100), (0, 100)),                     # wider than 4π: no contraction
    ((0.5, 1), ("-inf", 0), ("-inf", 0)),               # unbounded: no contraction
    ((0.5, 1), (0, "4*pi-0.01"), ("pi/6", "2*pi+5*pi/6")),
    ((0.5, 1), (2e6, "2e6+1"), (2e6, "2e6+1")),         # beyond 2**20: no contraction
]

UNARY_TABLE = [("sin", *r) for r in SIN_TABLE]
UNARY_TABLE += [("sin", _neg_pair(z), _neg_pair(x), _neg_pair(e)) for z, x, e in SIN_TABLE]
# cos(x) = sin(x + π/2): shift x and the answer by -π/2 (and by +π/2 for -z)
UNARY_TABLE += [("cos", z, _shift_pair(x, "-pi/2"), _shift_pair(e, "-pi/2")) for z, x, e in SIN_TABLE[:-4]]
UNARY_TABLE += [("cos", _neg_pair(z), _shift_pair(x, "+pi/2"), _shift_pair(e, "+pi/2")) for z, x, e in SIN_TABLE[:-4]]
UNARY_TABLE += [
    ("cos", (0.5, 1), (0.1, 4), (0.1, "pi/3")),
    ("cos", (-1, 0.5), (0.5, 3), ("pi/3", 3)),
    ("cos", (0.9, 1), (2, 7), ("2*pi-acos(0.9)", "2*pi+acos(0.9)")),
    ("cos", (1, 1), (-1, 1), (0, 0)),
    ("cos", (-1, -1), (0, 4), ("pi", "pi")),
    ("cos", (-1, -0.9), (-1, 1), E),
    ("cos", (1.5, 2), ("-inf", "inf"), E),
    ("cos", (0.5, 1), (-10, 0), ("-2*pi-pi/3", 0)),
    ("cos", (0.5, 1), (-20, 0), (-20, 0)),                # wider than 4π: kept
    ("tan", (1, 1), (-6, 6), ("pi/4-2*pi", "pi/4+pi")),
    ("tan", (1, 1), (-10, 10), (-10, 10)),                # wider than 4π: kept
    ("tan", (0, 1), (1, 3), E),
    ("tan", (0, 1), (3, 4), ("pi", "5*pi/4")),
    ("tan", ("-inf", "inf"), (0, 1), (0, 1)),
    ("tan", (-1, 1), (1, 2), E),
    ("tan", (1, "inf"), (1, 2), (1, "pi/2")),
    ("tan", (1, "inf"), (0, 2), ("pi/4", "pi/2")),
    ("tan", (2, 2), (0, 100), (0, 100)),                # wide: no contraction
    ("atan", (0, "pi/6"), (-1, 3), (0, "tan(pi/6)")),
    ("atan", ("-pi", 1.5), (0, "5*pi/2"), (0, "5*pi/2")),
    ("atan", (0, "pi/6"), (0.2, 0.5), (0.2, 0.5)),
    ("atan", ("-pi/2-0.1", "pi/2+0.1"), (-100, 100), (-100, 100)),
    ("atan", ("pi/2+0.1", "pi"), (-100, 100), E),
    ("atan", ("-pi", "-pi/2-0.1"), (-100, 100), E),
    ("atan", ("-pi/4", "pi/2"), ("-inf", "inf"), (-1, "inf")),
    ("atan", ("-pi/2", "pi/4"), ("-inf", "inf"), ("-inf", 1)),
    ("asin", (0, "pi/6"), (-2, 2), (0, 0.5)),
    ("asin", ("-pi", "pi"), ("-inf", "inf"), (-1, 1)),
    ("asin", (2, 3), ("-inf", "inf"), E),
    ("asin", ("pi/6", "pi/2"), (0, 0.4), E),
    ("asin", ("-pi/2", 0), (-0.5, 0.5), (-0.5, 0)),
    ("acos", (0, "pi/3"), ("-inf", "inf"), (0.5, 1)),
    ("acos", ("pi/2", "pi"), (-2, 2), (-1, 0)),
    ("acos", (-1, -0.5), (-1, 1), E),
    ("acos", (4, 5), (-1, 1), E),
    ("acos", ("pi/3", "2*pi/3"), (0.8, 1), E),
    ("sqr", (4, 9), (-10, 10), (-3, 3)),
    ("sqr", (4, 9), (0, 10), (2, 3)),
    ("sqr", (1, 9), (0, 4), (1, 3)),
    ("sqr", (1, 9), (0, 2), (1, 2)),
    ("sqr", (1, 9), (-4, 2), (-3, 2)),
    ("sqr", (1, 9), (-4, -3), (-3, -3)),
    ("sqr", ("-inf", 9), (-4, 1), (-3, 1)),
    ("sqr", (4, 9), (-1, 5), (2, 3)),
    ("sqr", (-4, -2), ("-inf", "inf"), E),
    ("sqr", (4, 9), (-1.5, 1.5), E),
    ("sqr", (2, 2), (0, "inf"), ("sqrt(2)", "sqrt(2)")),
    ("sqr", (0, 0), (-1, 1), (0, 0)),
    ("sqrt", (1, 3), (0, 15), (1, 9)),
    ("sqrt", (1, 3), (0, 2), (1, 2)),
    ("sqrt", (1, 3), (-4, 2), (1, 2)),
    ("sqrt", (1, 3), (-4, -3), E),
    ("sqrt", ("-inf", 9), (-4, 1), (0, 1)),
    ("sqrt", (2, 5), (-1, 5), (4, 5)),
    ("sqrt", (-4, -2), ("-inf", "inf"), E),
    ("sqrt", (0, 0), (-1, 1), (0, 0)),
    ("log", ("-inf", "inf"), ("-inf", "inf"), (0, "inf")),
    ("log", ("-inf", 0), ("-inf", "inf"), (0, 1)),
    ("log", (0, "inf"), (0, 1), (1, 1)),
    ("log", (0, 1), (-1, 3), (1, "e")),
    ("log", ("-inf", 1), (-1, 3), (0, "e")),
    ("log", ("-inf", 1), (-1, 2), (0, 2)),
    ("log", ("-inf", 1), (3, 4), E),
    ("log", (-1, 1), (-0.01, 0.01), E),
    ("log", ("-inf", "inf"), (-1, 0), E),              # log is undefined at 0
    ("exp", (1, "exp(2)"), ("-inf", "inf"), (0, 2)),
    ("exp", (-1, 0), ("-inf", "inf"), E),
    ("exp", (0, 1), ("-inf", "inf"), ("-inf", 0)),
    ("exp", (2, 3), (0, 1), ("log(2)", 1)),
    ("exp", (3, 4), (0, 1), E),
    ("abs", (1, 2), (-3, 0.5), (-2, -1)),
    ("abs", (1, 2), (-3, 3), (-2, 2)),
    ("abs", (-2, -1), (-3, 3), E),
    ("abs", (1, 2), (-0.5, 0.5), E),
    ("abs", (0, 1), (0.5, 3), (0.5, 1)),
    ("abs", ("-inf", 0), (-3, 3), (0, 0)),
    ("neg", (1, 2), (-5, 0), (-2, -1)),
    ("neg", (1, 2), (0, 5), E),
]
UNARY_TABLE += [(op, _neg_pair(z), _neg_pair(x), _neg_pair(e)) for op, z, x, e in UNARY_TABLE
                if op in ("tan", "atan", "asin")]


@pytest.mark.parametrize("op, z, x, expected", UNARY_TABLE)
def test_unary_table(op, z, x, expected):
    res = getattr(bw, f"bwd_{op}")(*_interval(z), *_interval(x))
    _check_expected(res, expected, f"bwd_{op}(Z={z}, X={x})")


#: (z, x, expected x, n); also checked mirrored: x -> -x (and z -> -z for odd n)
POW_TABLE = [
    ((16, 81), (1, 4), (2, 3), 4),
    ((16, 81), (3, 4), (3, 3), 4),
    ((16, 81), (-1, 4), (2, 3), 4),
    ((16, 81), (-2, 4), (-2, 3), 4),
    ((16, 81), (-5, 4), (-3, 3), 4),
    ((16, 81), (1, 1), E, 4),
    ((16, 81), (4, 4), E, 4),
    ((8, 27), (1, 4), (2, 3), 3),
    ((8, 27), (3, 4), (3, 3), 3),
    ((8, 27), (-5, 4), (2, 3), 3),
    ((-8, 27), (-5, 4), (-2, 3), 3),
    ((-27, 27), (-5, 4), (-3, 3), 3),
    ((8, 27), (1, 1), E, 3),
    ((8, 27), (4, 4), E, 3),
    ((-27, -8), (-1, -1), E, 3),
    ((-27, -8), (-4, -4), E, 3),
    ((0, 1), (-10, 10), (-10, 10), -2),
    ((0, 1), (0.5, 10), (1, 10), -2),
    ((4, 4), (-10, 10), (-0.5, 0.5), -2),
    ((4, 4), (0, 10), (0.5, 0.5), -2),
    ((0.5, 1), (-10, 10), (1, 2), -1),
    ((-1, -0.5), (-10, 10), (-2, -1), -1),
    (("-inf", "inf"), (0, 0), E, -1),
    (("-inf", "inf"), (0, 0), E, -4),
    ((0.125, 1), (-10, 10), (1, 2), -3),
    ((-32, 1), ("-inf", "inf"), (-2, 1), 5),
    ((1, 64), (-10, 10), (-2, 2), 6),
    ((1, 64), (1.5, 10), (1.5, 2), 6),
    ((-1, -0.5), (-10, 10), E, 6),
    ((0, 0.5), (-10, 10), ("-mpf(0.5)**(mpf(1)/6)", "mpf(0.5)**(mpf(1)/6)"), 6),
    ((0, 2), (-1, 1), (-1, 1), 0),
    ((2, 3), (-1, 1), E, 0),
    ((0, 1), (-1, 0.5), (0, 0.5), 1),
    ((4, 9), (-10, 1), (-3, -2), 2),
    ((2, 2), (0, "inf"), ("mpf(2)**(mpf(1)/7)", "mpf(2)**(mpf(1)/7)"), 7),
    ((0, 0), (-3, 3), (0, 0), 8),
]


@pytest.mark.parametrize("z, x, expected, n", POW_TABLE)
def test_pow_table(z, x, expected, n):
    _check_expected(bw.bwd_pow(*_interval(z), *_interval(x), n), expected, f"pow{n} Z={z} X={x}")
    z2 = z if n % 2 == 0 else _neg_pair(z)
    _check_expected(bw.bwd_pow(*_interval(z2), *_interval(_neg_pair(x)), n), _neg_pair(expected),
                    f"pow{n} mirrored Z={z2} X={_neg_pair(x)}")


#: (op, z, x, y, expected x, expected y)
BINARY_TABLE = [
    ("add", (0, 0), (0, 10), (2, 3), E, E),
    ("add", (0, 0), (-10, 10), (2, 3), (-3, -2), (2, 3)),
    ("add", (1, 3), (1, 2), (-10, 5), (1, 2), (-1, 2)),
    ("add", (0, 0), (0, 0), (0.1, 5), E, E),
    ("add", (0, 0), (-1, 1), (-1, 1), (-1, 1), (-1, 1)),
    ("add", (-1, 1), (1, 2), (-10, 5), (1, 2), (-3, 0)),
    ("add", (0, 0), ("-inf", "inf"), (2, 3), (-3, -2), (2, 3)),
    ("sub", (1, 3), (1, 2), (-10, 5), (1, 2), (-2, 1)),
    ("sub", (0, 0), (0, 0), (0.1, 5), E, E),
    ("sub", (0, 0), (-1, 1), (-1, 1), (-1, 1), (-1, 1)),
    ("sub", (-1, 1), (1, 2), (-10, 5), (1, 2), (0, 3)),
    ("sub", (5, 6), (0, 1), (0, 1), E, E),
    ("mul", (1, 2), (0.1, 2), (-10, 2), (0.5, 2), (0.5, 2)),
    ("mul", (0, 0), (0.1, 2), (-10, 2), (0.1, 2), (0, 0)),
    ("mul", (0, 0), (-1, 1), (-1, 1), (-1, 1), (-1, 1)),
    ("mul", (1, 1), (0, 10), (0, 10), (0.1, 10), (0.1, 10)),
    ("mul", (0, 0), (1, 2), (0, 0), (1, 2), (0, 0)),               # x*0 = 0 for every x
    ("mul", (-1, 1), ("-inf", "inf"), (0, 0), ("-inf", "inf"), (0, 0)),
    ("mul", (5, 5), (1, 2), (0, 0), E, E),
    ("mul", (1, 2), (-1, 1), (-1, 1), (-1, 1), (-1, 1)),
    ("mul", (1, 2), (-1, 0.5), (-1, 1), (-1, -1), (-1, -1)),       # gap of z/y around 0 removed
    ("mul", (2, 3), (-1, 1), (-1, 1), E, E),
    ("mul", (1, 1), (2, 4), (-1, 1), (2, 4), (0.25, 0.5)),
    ("div", (1, 2), (0, 1), (2, 3), E, E),
    ("div", (1, 2), (0, 1), (1, 3), (1, 1), (1, 1)),
    ("div", (1, 2), (1, 3), (0, 1), (1, 2), (0.5, 1)),
    ("div", (-1, 1), (-2, 2), (0, 1), (-1, 1), (0, 1)),
    ("div", (-1, 1), (-2, 2), (0, 0), E, E),                       # y = 0 is outside the domain
    ("div", (0, 0), (-2, 2), (-2, 2), (0, 0), (-2, 2)),
    ("div", (0, "inf"), (0, 1), (-1, 0), (0, 0), (-1, 0)),
    ("div", (TINY, "inf"), (0, 1), (-1, 0), E, E),                 # would need y = 0
    ("div", (0, "inf"), (TINY, 1), (-1, 0), E, E),
    ("div", (2, 4), (1, 2), (-1, 1), (1, 2), (0.25, 1)),
    ("max", (0, 1), (-2, -1), (-2, 3), (-2, -1), (0, 1)),
    ("max", (0, 1), (-2, -1), (2, 3), E, E),
    ("max", (0, 1), (-2, 0), (-2, 3), (-2, 0), (-2, 1)),
    ("max", (0, 1), (-2, 2), (-2, 3), (-2, 1), (-2, 1)),
    ("max", (5, 6), (-2, 2), (-2, 3), E, E),
    ("max", (2, 2), (-5, 5), (0, 1), (2, 2), (0, 1)),
]
_mirrored = []
for op, z, x, y, ex, ey in BINARY_TABLE:
    if op in ("add", "mul", "max"):                                # commutative
        _mirrored.append((op, z, y, x, ey, ex))
    if op == "max":                                                # max(x, y) = -min(-x, -y)
        _mirrored.append(("min", _neg_pair(z), _neg_pair(x), _neg_pair(y), _neg_pair(ex), _neg_pair(ey)))
        _mirrored.append(("min", _neg_pair(z), _neg_pair(y), _neg_pair(x), _neg_pair(ey), _neg_pair(ex)))
    if op in ("add", "sub"):                                       # -z = (-x) ± (-y)
        _mirrored.append((op, _neg_pair(z), _neg_pair(x), _neg_pair(y), _neg_pair(ex), _neg_pair(ey)))
    if op in ("mul", "div"):                                       # sign flips
        _mirrored.append((op, _neg_pair(z), _neg_pair(x), y, _neg_pair(ex), ey))
        _mirrored.append((op, _neg_pair(z), x, _neg_pair(y), ex, _neg_pair(ey)))
    if op == "div":
        _mirrored.append((op, z, _neg_pair(x), _neg_pair(y), _neg_pair(ex), _neg_pair(ey)))
BINARY_TABLE += _mirrored


@pytest.mark.parametrize("op, z, x, y, ex, ey", BINARY_TABLE)
def test_binary_table(op, z, x, y, ex, ey):
    xl, xh, yl, yh = getattr(bw, f"bwd_{op}")(*_interval(z), *_interval(x), *_interval(y))
    what = f"bwd_{op}(Z={z}, X={x}, Y={y})"
    _check_expected((xl, xh), ex, what + " x")
    _check_expected((yl, yh), ey, what + " y")


# --------------------------------------------------------------------------
# never enlarge, canonical empty, empty propagation, batches
# --------------------------------------------------------------------------

UNARY_FUNCS = {name: f for name, (f, _, _) in UNARY.items()}
UNARY_FUNCS.update({f"pow{n}": (lambda n: lambda zl, zh, xl, xh: bw.bwd_pow(zl, zh, xl, xh, n))(n)
                    for n in (-3, -2, -1, 0, 1, 2, 3, 4, 5)})
BINARY_FUNCS = {name: f for name, (f, _, _) in BINARY.items()}

_POOL = np.array([0.0, -0.0, 1.0, -1.0, 0.5, 2.0, -3.0, TINY, -TINY, 1e-300, 1e300, -1e300, MAX, -MAX,
                  math.pi, -math.pi / 2, 1e6, INF, -INF])


def random_intervals(rng, n, p_empty=0.05):
    """``n`` random intervals (canonical empties included), as two float arrays."""
    kind = rng.integers(0, 4, size=(2, n))
    vals = np.where(kind == 0, rng.choice(_POOL, size=(2, n)),
                    np.where(kind == 1, rng.uniform(-10, 10, size=(2, n)),
                             np.where(kind == 2, rng.uniform(-1e3, 1e3, size=(2, n)), rng.normal(0, 2, size=(2, n)))))
    lo, hi = np.minimum(vals[0], vals[1]), np.maximum(vals[0], vals[1])
    lo = np.where(lo == INF, MAX, lo)          # [inf, inf] is no real interval
    hi = np.where(hi == -INF, -MAX, hi)
    emp = rng.random(n) < p_empty
    return np.where(emp, INF, lo), np.where(emp, -INF, hi)


def _assert_sub_canonical(lo, hi, olo, ohi, what):
    assert not np.isnan(lo).any() and not np.isnan(hi).any(), what
    emp = lo > hi
    assert np.all(lo[emp] == INF) and np.all(hi[emp] == -INF), f"{what}: non-canonical empty"
    ok = emp | ((olo <= lo) & (hi <= ohi))
    assert ok.all(), f"{what}: enlarged at {np.flatnonzero(~ok)[:5]}"


@pytest.mark.parametrize("name", sorted(UNARY_FUNCS))
def test_unary_never_enlarges_and_batches(name):
    f = UNARY_FUNCS[name]
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    zl, zh = random_intervals(rng, 3000)
    xl, xh = random_intervals(rng, 3000)
    if name in ("sin", "cos", "tan"):          # many domains narrow enough to contract
        c = rng.uniform(-30, 30, 3000)
        w = rng.uniform(0, 14, 3000)
        narrow = rng.random(3000) < 0.5
        xl, xh = np.where(narrow, c - w / 2, xl), np.where(narrow, c + w / 2, xh)
        zl, zh = np.where(narrow, rng.uniform(-1.2, 1, 3000), zl), np.where(narrow, rng.uniform(-1, 1.2, 3000), zh)
        zl, zh = np.minimum(zl, zh), np.maximum(zl, zh)
    rl, rh = f(zl, zh, xl, xh)
    assert rl.shape == (3000,) and rh.shape == (3000,)
    _assert_sub_canonical(rl, rh, xl, xh, name)
    # empty input -> empty output
    assert np.all(rl[(zl > zh) | (xl > xh)] == INF)
    # batch == element-wise, and an (N, d) layout works
    for i in range(0, 3000, 97):
        el, eh = f(zl[i], zh[i], xl[i], xh[i])
        assert (float(el), float(eh)) == (rl[i], rh[i]), (name, i)
    bl, bh = f(zl[:600].reshape(200, 3), zh[:600].reshape(200, 3), xl[:600].reshape(200, 3), xh[:600].reshape(200, 3))
    assert np.array_equal(bl.ravel(), rl[:600]) and np.array_equal(bh.ravel(), rh[:600])


@pytest.mark.parametrize("name", sorted(BINARY_FUNCS))
def test_binary_never_enlarges_and_batches(name):
    f = BINARY_FUNCS[name]
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    zl, zh = random_intervals(rng, 3000)
    xl, xh = random_intervals(rng, 3000)
    yl, yh = random_intervals(rng, 3000)
    rxl, rxh, ryl, ryh = f(zl, zh, xl, xh, yl, yh)
    _assert_sub_canonical(rxl, rxh, xl, xh, name + " x")
    _assert_sub_canonical(ryl, ryh, yl, yh, name + " y")
    assert np.array_equal(rxl > rxh, ryl > ryh), f"{name}: one result empty, the other not"
    assert np.all(rxl[(zl > zh) | (xl > xh) | (yl > yh)] == INF)
    for i in range(0, 3000, 97):
        one = f(zl[i], zh[i], xl[i], xh[i], yl[i], yh[i])
        assert tuple(map(float, one)) == (rxl[i], rxh[i], ryl[i], ryh[i]), (name, i)


def test_broadcasting_scalar_z_against_a_batch():
    xl = np.array([[0.0, -10.0], [1.0, -2.5]])
    xh = np.array([[10.0, 10.0], [1.9, 6.0]])
    lo, hi = bw.bwd_sqr(4.0, 9.0, xl, xh)
    assert lo.shape == (2, 2)
    assert np.allclose(lo, [[2, -3], [np.inf, -2.5]]) and np.allclose(hi, [[3, 3], [-np.inf, 3]])


def test_inputs_are_not_modified():
    z = (np.array([1.0, 2.0]), np.array([3.0, 4.0]))
    x = (np.array([-5.0, 0.0]), np.array([5.0, 1.0]))
    y = (np.array([0.5, 0.5]), np.array([1.0, 1.0]))
    copies = [a.copy() for a in (*z, *x, *y)]
    bw.bwd_mul(*z, *x, *y)
    bw.bwd_sin(*z, *x)
    for a, c in zip((*z, *x, *y), copies):
        assert np.array_equal(a, c)


@pytest.mark.parametrize("name", sorted(UNARY_FUNCS))
@pytest.mark.parametrize("slot", ["z", "x"])
def test_unary_empty_propagates(name, slot):
    args = [-1.0, 1.0, -1.0, 1.0]
    i = 0 if slot == "z" else 2
    args[i], args[i + 1] = INF, -INF
    lo, hi = UNARY_FUNCS[name](*args)
    assert (float(lo), float(hi)) == (INF, -INF)


@pytest.mark.parametrize("name", sorted(BINARY_FUNCS))
@pytest.mark.parametrize("slot", ["z", "x", "y"])
def test_binary_empty_propagates(name, slot):
    args = [-1.0, 1.0, -1.0, 1.0, 0.5, 1.0]
    i = {"z": 0, "x": 2, "y": 4}[slot]
    args[i], args[i + 1] = INF, -INF
    assert tuple(map(float, BINARY_FUNCS[name](*args))) == (INF, -INF, INF, -INF)


def test_div_to_keeps_target_when_divisor_is_zero():
    """Regression: z*0 = 0 for every z, so div_to(A ∋ 0, [0, 0], T) is T (it was empty)."""
    from intervalcdpr.interval import div_to

    assert tuple(map(float, div_to(-1.0, 1.0, 0.0, 0.0, -2.0, 3.0))) == (-2.0, 3.0)
    assert tuple(map(float, div_to(1.0, 2.0, 0.0, 0.0, -2.0, 3.0))) == (INF, -INF)
