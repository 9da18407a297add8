"""Inclusion, emptiness and convention tests for the batch interval kernels.

Every kernel ``F`` of a real operation ``f`` is checked against the exact value
of ``f`` at points of its argument: rational operations with
:class:`fractions.Fraction` (exact), transcendental ones with mpmath at
``PREC`` bits in a private context (the global ``mpmath.mp`` is never touched).
Both kinds of exact value are compared with the float bounds exactly.
"""
from __future__ import annotations

import doctest
import math
import struct
import sys
from fractions import Fraction as F

import mpmath
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from intervalcdpr import interval as ia
from intervalcdpr import interval_array
from intervalcdpr.interval_array import Interval
from intervalcdpr.rounding import LIBM_ULPS

PREC = 256
MP = mpmath.MPContext()
MP.prec = PREC

INF = math.inf
MAX = sys.float_info.max
TINY = 5e-324
MIN_NORMAL = sys.float_info.min
EMPTY = (INF, -INF)
ENTIRE = (-INF, INF)
TRIG_MAX = 2.0 ** 20

N_EXAMPLES = 370
SETTINGS = settings(
    max_examples=N_EXAMPLES,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)

# --------------------------------------------------------------------------
# strategies
# --------------------------------------------------------------------------

_SPECIAL = [
    0.0, -0.0, 1.0, -1.0, 2.0, -2.0, 3.0, -3.0, 0.5, -0.5, 0.25, 0.1, -0.1, 0.7, 1 / 3, -2 / 3,
    0.9999999999999999, 1.0000000000000002, -0.9999999999999999, 1.5, 10.0, -10.0, 100.0, 1e-8, -1e-8,
    1e8, 1e16, 1e22, -1e22, 1e-300, -1e-300, 1e-200, 1e-160, 1e300, -1e300, 1e200, TINY, -TINY,
    MIN_NORMAL, -MIN_NORMAL, MAX, -MAX, math.pi, -math.pi, math.pi / 2, -math.pi / 2, 2 * math.pi,
    3 * math.pi / 2, 1e6 * math.pi, 709.0, 709.8, 710.0, -745.0, -746.0, TRIG_MAX, -TRIG_MAX,
    TRIG_MAX + 0.5, 2.0 ** 53, 2.0 ** 60,
]
SPECIAL = sorted({(v, math.copysign(1.0, v)): v for v in _SPECIAL}.values(), key=lambda v: (v, math.copysign(1, v)))

finite_floats = st.one_of(
    st.integers(-12, 12).map(float),
    st.sampled_from(SPECIAL),
    st.decimals(min_value=-1000, max_value=1000, places=3, allow_nan=False, allow_infinity=False).map(float),
    st.floats(min_value=-8.0, max_value=8.0),
    st.floats(min_value=-1.5, max_value=1.5),
    st.floats(allow_nan=False, allow_infinity=False),  # huge, tiny, subnormal
)

_KINDS = ["bounded"] * 8 + ["point"] * 3 + ["below", "above", "entire", "empty"]


@st.composite
def intervals(draw):
    """(lo, hi) floats: bounded, points, half-lines, the entire line or empty."""
    kind = draw(st.sampled_from(_KINDS))
    if kind == "empty":
        return EMPTY
    if kind == "entire":
        return ENTIRE
    a = draw(finite_floats)
    if kind == "point":
        return a, a
    if kind == "below":
        return -INF, a
    if kind == "above":
        return a, INF
    b = draw(finite_floats)
    return (a, b) if a <= b else (b, a)


_POINT_CHOICE = st.integers(0, 2 ** 62)


def _mixed_float(c: int) -> float:
    """A float with an arbitrary bit pattern (any magnitude, subnormals included) from an integer."""
    bits = (c * 0x9E3779B97F4A7C15 + 0x7F4A7C15) % 2 ** 64
    f = struct.unpack("<d", bits.to_bytes(8, "little"))[0]
    return f if math.isfinite(f) else 1.0


def pick_point(lo, hi, c):
    """A finite float of the closed interval [lo, hi], chosen by the integer ``c`` (one draw).

    Endpoints, 0, special values, points between the ends and floats of any
    magnitude are all reachable. One integer per point keeps hypothesis fast
    (building or drawing composite strategies per point is what makes it slow).
    """
    mode, t = c % 6, ((c // 6) % 2 ** 40) / 2 ** 40
    lo, hi = lo + 0.0, hi + 0.0  # -0.0 -> 0.0
    if mode == 0 and math.isfinite(lo):
        x = lo
    elif mode == 1 and math.isfinite(hi):
        x = hi
    elif mode == 2 and lo <= 0.0 <= hi:
        x = 0.0
    elif mode == 3 and any(lo <= v <= hi for v in SPECIAL):
        inside = [v for v in SPECIAL if lo <= v <= hi]
        x = inside[(c // 6) % len(inside)]
    elif mode == 4 and math.isfinite(lo) and math.isfinite(hi):
        x = (1.0 - t) * lo + t * hi  # a point between the ends
    else:
        f = _mixed_float(c)
        x = f if lo <= f <= hi else (lo + abs(f) if math.isfinite(lo) else hi - abs(f))
    x = min(max(x, lo), hi)
    if not math.isfinite(x):
        x = MAX if x > 0 else -MAX
    return x


def draw_point(data, pieces):
    c = data.draw(_POINT_CHOICE)
    return pick_point(*pieces[(c // 7) % len(pieces)], c)


def sample_points(data, pieces, n=2):
    """The finite ends of every domain piece, plus ``n`` drawn points."""
    ends = [v for piece in pieces for v in piece if math.isfinite(v)]
    return ends + [draw_point(data, pieces) for _ in range(n)]


# Domain pieces: closed float intervals whose union holds every float of A ∩ dom f.

def dom_all(lo, hi):
    return [] if lo > hi else [(lo, hi)]


def dom_nonneg(lo, hi):
    return [(max(lo, 0.0), hi)] if lo <= hi and hi >= 0 else []


def dom_pos(lo, hi):
    return [(max(lo, TINY), hi)] if lo <= hi and hi > 0 else []


def dom_unit(lo, hi):
    l, h = max(lo, -1.0), min(hi, 1.0)
    return [(l, h)] if l <= h else []


def dom_nonzero(lo, hi):
    if lo > hi:
        return []
    out = []
    if lo < 0:
        out.append((lo, min(hi, -TINY)))
    if hi > 0:
        out.append((max(lo, TINY), hi))
    return out


# --------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------

def as_float(v) -> float:
    """Nearest float to an exact value (Fraction or mpf), overflowing to +-inf."""
    try:
        return float(v)
    except OverflowError:
        return INF if v > 0 else -INF


def steps(x: float, k: int) -> float:
    """``x`` moved ``|k|`` floats up (k > 0) or down (k < 0)."""
    target = INF if k > 0 else -INF
    for _ in range(abs(k)):
        x = math.nextafter(x, target)
    return x


def canon(lo, hi):
    """The kernel result as floats, checked to be a well-formed interval."""
    lo, hi = float(lo), float(hi)
    assert not (math.isnan(lo) or math.isnan(hi)), (lo, hi)
    if lo > hi:
        assert (lo, hi) == EMPTY, f"non-canonical empty interval {(lo, hi)}"
    else:
        assert lo != INF and hi != -INF, f"nonempty result with no real point {(lo, hi)}"
    return lo, hi


def is_emp(r):
    return r[0] > r[1]


def assert_in(value, r, what=""):
    lo, hi = r
    assert lo <= value <= hi, f"{what}: exact value {value} not in [{lo!r}, {hi!r}]"


def assert_tight(value, r, k, what=""):
    """``r`` is within ``k`` floats of the float nearest ``value``."""
    f = as_float(value)
    assert r[0] >= steps(f, -k) and r[1] <= steps(f, k), f"{what}: [{r[0]!r}, {r[1]!r}] not tight around {f!r}"


def assert_sign(value, r, what=""):
    """A nonzero exact value: the enclosure does not reach across 0 (underflow keeps the sign)."""
    if value > 0:
        assert r[0] >= 0, f"{what}: {r} reaches below 0 for a positive value"
    elif value < 0:
        assert r[1] <= 0, f"{what}: {r} reaches above 0 for a negative value"


# kernels whose point results must have the sign of the exact value
SIGN_KEEPING = {"neg", "iabs", "sqr", "inv", "sqrt", "exp", "add", "sub", "mul", "div", "imin", "imax"}


def mpf(x):
    return MP.mpf(x)


def near_tan_pole(x) -> bool:
    """Within rounding distance of a pole: the kernel may (soundly) return the whole line."""
    return abs(MP.cos(mpf(x))) < MP.mpf(2) ** -40 * max(1.0, abs(x))


# --------------------------------------------------------------------------
# unary kernels: inclusion, emptiness iff the domain is missed, point tightness
# --------------------------------------------------------------------------

# Widening of the rounding choke point (see tests/test_rounding.py): down/up move
# a correctly rounded result outward by 1 to 2 floats (3 just above the subnormal
# range); libm results by at least LIBM_ULPS ulps and at most 3 * LIBM_ULPS floats.
K_EXACT = 3
K_LIBM = 3 * LIBM_ULPS + 1
K_POW_NEG2 = 10  # 1 / x**2: two roundings, the second on a relative error of a few ulps
K_POW_NEG = 6 * LIBM_ULPS + 6  # 1 / x**n for n <= -3

UNARY = {
    # name: (kernel, domain, exact value at a float point, tightness in floats on point inputs)
    "neg": (ia.neg, dom_all, lambda x: -F(x), 0),
    "iabs": (ia.iabs, dom_all, lambda x: abs(F(x)), 0),
    "sqr": (ia.sqr, dom_all, lambda x: F(x) ** 2, K_EXACT),
    "inv": (ia.inv, dom_nonzero, lambda x: 1 / F(x), K_EXACT),
    "sqrt": (ia.sqrt, dom_nonneg, lambda x: MP.sqrt(mpf(x)), K_EXACT),
    "exp": (ia.exp, dom_all, lambda x: MP.exp(mpf(x)), K_LIBM),
    "log": (ia.log, dom_pos, lambda x: MP.log(mpf(x)), K_LIBM),
    "sin": (ia.sin, dom_all, lambda x: MP.sin(mpf(x)), K_LIBM),
    "cos": (ia.cos, dom_all, lambda x: MP.cos(mpf(x)), K_LIBM),
    "tan": (ia.tan, dom_all, lambda x: MP.tan(mpf(x)), K_LIBM),
    "atan": (ia.atan, dom_all, lambda x: MP.atan(mpf(x)), K_LIBM),
    "asin": (ia.asin, dom_unit, lambda x: MP.asin(mpf(x)), K_LIBM),
    "acos": (ia.acos, dom_unit, lambda x: MP.acos(mpf(x)), K_LIBM),
}


def _ev(f, x, limits):
    """Exact ``f(x)`` at a float, or its limit at an infinite end."""
    return limits[x] if math.isinf(x) else f(x)


_HALF_PI_MP = MP.pi / 2


def _range_of(name, lo, hi):
    """Exact (min, max) of a monotone or piecewise monotone kernel over A ∩ dom (A meets dom)."""
    mig = 0.0 if lo <= 0 <= hi else min(abs(lo), abs(hi))
    mag = max(abs(lo), abs(hi))
    if name == "neg":
        return -F(hi) if math.isfinite(hi) else -INF, -F(lo) if math.isfinite(lo) else INF
    if name == "iabs":
        return F(mig), F(mag) if math.isfinite(mag) else INF
    if name == "sqr":
        return F(mig) ** 2, F(mag) ** 2 if math.isfinite(mag) else INF
    if name == "inv":
        if lo <= 0 <= hi:
            return None
        return _ev(lambda x: 1 / F(x), hi, {INF: 0, -INF: 0}), _ev(lambda x: 1 / F(x), lo, {INF: 0, -INF: 0})
    if name == "sqrt":
        return MP.sqrt(mpf(max(lo, 0.0))), _ev(lambda x: MP.sqrt(mpf(x)), hi, {INF: INF})
    if name == "exp":
        lim = {-INF: 0, INF: INF}
        return _ev(lambda x: MP.exp(mpf(x)), lo, lim), _ev(lambda x: MP.exp(mpf(x)), hi, lim)
    if name == "log":
        return (MP.log(mpf(lo)) if lo > 0 else -INF), _ev(lambda x: MP.log(mpf(x)), hi, {INF: INF})
    if name == "atan":
        lim = {-INF: -_HALF_PI_MP, INF: _HALF_PI_MP}
        return _ev(lambda x: MP.atan(mpf(x)), lo, lim), _ev(lambda x: MP.atan(mpf(x)), hi, lim)
    if name == "asin":
        return MP.asin(mpf(max(lo, -1.0))), MP.asin(mpf(min(hi, 1.0)))
    if name == "acos":
        return MP.acos(mpf(min(hi, 1.0))), MP.acos(mpf(max(lo, -1.0)))
    return None


def assert_range_tight(rng, r, k, what):
    """The enclosure is within ``k`` floats outside the exact range ``rng = (min, max)``."""
    lo_f, hi_f = as_float(rng[0]), as_float(rng[1])
    assert r[0] >= steps(lo_f, -k) and r[1] <= steps(hi_f, k), f"{what}: {r} too wide for range {(lo_f, hi_f)}"


def _compiled_kernels() -> dict:
    """The scalar kernels of the compiled HC4 (intervalcdpr.compiled) by the name of the numpy kernel
    they reproduce: the inclusion tests below run on both."""
    try:
        from intervalcdpr import compiled as c
    except ImportError:         # numba missing: the compiled HC4 is not used either
        return {}
    return {"neg": c.neg, "iabs": c.iabs, "sqr": c.sqr, "sqrt": c.isqrt, "add": c.add, "sub": c.sub, "mul": c.mul}


COMPILED = _compiled_kernels()


def _with_compiled(names):
    return [(n, "numpy") for n in sorted(names)] + [(n, "compiled") for n in sorted(names) if n in COMPILED]


@pytest.mark.parametrize("name, kernels", _with_compiled(UNARY))
@SETTINGS
@given(a=intervals(), data=st.data())
def test_unary_inclusion(name, kernels, a, data):
    kernel, domain, exact, k = UNARY[name]
    kernel = COMPILED[name] if kernels == "compiled" else kernel
    r = canon(*kernel(*a))
    pieces = domain(*a)
    assert is_emp(r) == (not pieces), f"{name}{a} = {r}: empty iff the domain is missed"
    if not pieces:
        return
    for x in sample_points(data, pieces):
        assert_in(exact(x), r, f"{name}({x!r}) in {name}{a}")
    rng = _range_of(name, *a)
    if rng is not None:  # tightness over the whole interval, not only at points
        assert_range_tight(rng, r, k, f"{name}{a}")
    if a[0] == a[1]:
        x = a[0]
        if name in ("sin", "cos", "tan") and abs(x) > TRIG_MAX:
            return  # full range by design
        if name == "tan" and near_tan_pole(x):
            return
        assert_tight(exact(x), r, k, f"{name}([{x!r}])")
        if name in SIGN_KEEPING:
            assert_sign(exact(x), r, f"{name}([{x!r}])")


@SETTINGS
@given(a=intervals(), n=st.integers(-4, 7), data=st.data())
def test_pow_int_inclusion(a, n, data):
    r = canon(*ia.pow_int(*a, n))
    pieces = (dom_nonzero if n < 0 else dom_all)(*a)
    assert is_emp(r) == (not pieces), f"pow_int({a}, {n}) = {r}"
    if not pieces:
        return
    for x in sample_points(data, pieces):
        assert_in(F(x) ** n, r, f"{x!r}**{n} in pow_int({a}, {n})")
    if a[0] == a[1] and not (n < 0 and abs(F(a[0])) ** -n > F(MAX)):
        # (1/x**n with an overflowing x**n is limited by the float range: 1/MAX)
        # negative powers round twice (the power, then 1/x): the error doubles in relative terms
        k = {0: 0, 1: 0, 2: K_EXACT, -1: K_EXACT, -2: K_POW_NEG2}.get(n, K_LIBM if n > 0 else K_POW_NEG)
        assert_tight(F(a[0]) ** n, r, k, f"pow_int([{a[0]!r}], {n})")
    if a[0] == a[1] and a[0] != 0:
        assert_sign(F(a[0]) ** n, r, f"pow_int([{a[0]!r}], {n})")


# --------------------------------------------------------------------------
# binary kernels
# --------------------------------------------------------------------------

BINARY = {
    # name: (kernel, domain of the second argument, exact value, tightness on point inputs)
    "add": (ia.add, dom_all, lambda x, y: F(x) + F(y), K_EXACT),
    "sub": (ia.sub, dom_all, lambda x, y: F(x) - F(y), K_EXACT),
    "mul": (ia.mul, dom_all, lambda x, y: F(x) * F(y), K_EXACT),
    "div": (ia.div, dom_nonzero, lambda x, y: F(x) / F(y), K_EXACT),
    "imin": (ia.imin, dom_all, lambda x, y: min(F(x), F(y)), 0),
    "imax": (ia.imax, dom_all, lambda x, y: max(F(x), F(y)), 0),
}


@pytest.mark.parametrize("name, kernels", _with_compiled(BINARY))
@SETTINGS
@given(a=intervals(), b=intervals(), data=st.data())
def test_binary_inclusion(name, kernels, a, b, data):
    kernel, bdom, exact, k = BINARY[name]
    kernel = COMPILED[name] if kernels == "compiled" else kernel
    r = canon(*kernel(*a, *b))
    pa, pb = dom_all(*a), bdom(*b)
    assert is_emp(r) == (not pa or not pb), f"{name}({a}, {b}) = {r}"
    if not (pa and pb):
        return
    xs, ys = sample_points(data, pa), sample_points(data, pb)
    for x, y in zip(xs + xs[::-1], ys + ys):
        assert_in(exact(x, y), r, f"{name}({x!r}, {y!r}) in {name}({a}, {b})")
    bounded = all(math.isfinite(v) for v in a + b)
    if bounded and not (name == "div" and b[0] <= 0 <= b[1]):
        # bounded operands (0 ∉ B for div): the exact range is spanned by the four corners
        corners = [exact(x, y) for x in a for y in b]
        assert_range_tight((min(corners), max(corners)), r, k, f"{name}({a}, {b})")
    if a[0] == a[1] and b[0] == b[1]:
        assert_tight(exact(a[0], b[0]), r, k, f"{name}([{a[0]!r}], [{b[0]!r}])")
        assert_sign(exact(a[0], b[0]), r, f"{name}([{a[0]!r}], [{b[0]!r}])")


def _contains_zero(a):
    return a[0] <= 0 <= a[1]


@SETTINGS
@given(a=intervals(), b=intervals(), t=intervals(), data=st.data())
def test_div_pieces_and_div_to_relational(a, b, t, data):
    """Every z with z*y = x (x ∈ A, y ∈ B) is in a piece, and in div_to(A, B, T) when z ∈ T."""
    lo1, hi1, lo2, hi2 = (float(v) for v in ia.div_pieces(*a, *b))
    p1, p2 = canon(lo1, hi1), canon(lo2, hi2)
    nonempty = a[0] <= a[1] and b[0] <= b[1]
    relational_all = nonempty and _contains_zero(a) and _contains_zero(b)  # z * 0 = 0 for every z
    b_zero = b[0] == 0 and b[1] == 0
    # div_pieces follows the evaluation convention X / [0, 0] = empty ...
    assert is_emp(p1) == (not nonempty or b_zero), (a, b, p1)
    if not (b[0] < 0 < b[1] and not _contains_zero(a)):
        assert is_emp(p2), (a, b, p2)
    if relational_all and not b_zero:
        assert p1 == ENTIRE, (a, b, p1)
    ent = canon(*ia.div_to(*a, *b, *ENTIRE))
    if not b_zero:
        assert ent == canon(*ia.div(*a, *b)), "div_to(A, B, entire) is div(A, B)"
    rt = canon(*ia.div_to(*a, *b, *t))
    assert is_emp(rt) or (t[0] <= rt[0] and rt[1] <= t[1]), "div_to(A, B, T) ⊆ T"
    if relational_all and t[0] <= t[1]:
        # ... but div_to is relational: z*0 = 0 for every z, so T is kept (also for B = [0, 0])
        assert rt == t, (a, b, t, rt)
    pb = dom_nonzero(*b)
    if not nonempty or not pb:
        return
    xs, ys = sample_points(data, dom_all(*a)), sample_points(data, pb)
    cases = []  # (z, T) with z ∈ T: the given T, and a thin T around z
    for x, y in zip(xs + xs[::-1], ys + ys):
        z = F(x) / F(y)
        assert (p1[0] <= z <= p1[1]) or (p2[0] <= z <= p2[1]), f"{x!r}/{y!r} in pieces {p1}, {p2}"
        fz = as_float(z)
        for tt in (t, (steps(fz, -1), steps(fz, 1)) if math.isfinite(fz) else ENTIRE):
            if tt[0] <= z <= tt[1]:
                cases.append((z, tt))
    tlo = np.array([tt[0] for _, tt in cases])
    thi = np.array([tt[1] for _, tt in cases])
    rlo, rhi = ia.div_to(*a, *b, tlo, thi)  # one batched call
    for (z, tt), l, h in zip(cases, rlo, rhi):
        assert_in(z, canon(l, h), f"div_to({a}, {b}, {tt}) ∋ {z}")


def _div_to_from_pieces(alo, ahi, blo, bhi, tlo, thi):
    """div_to spelled out from its definition: the pieces of div_pieces intersected with T and
    hulled, and all of T for B = [0, 0] with 0 ∈ A."""
    lo1, hi1, lo2, hi2 = ia.div_pieces(alo, ahi, blo, bhi)
    lo, hi = ia.hull(*ia.intersect(lo1, hi1, tlo, thi), *ia.intersect(lo2, hi2, tlo, thi))
    every = (blo == 0) & (bhi == 0) & (alo <= 0) & (0 <= ahi)
    return ia.normalize(np.where(every, tlo, lo), np.where(every, thi, hi))


@SETTINGS
@given(st.lists(st.tuples(intervals(), intervals(), intervals()), min_size=1, max_size=12))
def test_div_to_is_its_definition_bound_for_bound(rows):
    """The one-pass div_to gives exactly the bounds of its definition from div_pieces, on batches
    that mix divisors with and without 0 (so both of its code paths run)."""
    a, b, t = (np.array([r[k] for r in rows], dtype=np.float64) for k in range(3))
    got = ia.div_to(a[:, 0], a[:, 1], b[:, 0], b[:, 1], t[:, 0], t[:, 1])
    want = _div_to_from_pieces(a[:, 0], a[:, 1], b[:, 0], b[:, 1], t[:, 0], t[:, 1])
    for g, w in zip(got, want):
        assert np.array_equal(g, w), (rows, got, want)


# --------------------------------------------------------------------------
# conventions and reference tables (IEEE 1788 set-based flavour)
# --------------------------------------------------------------------------

def I(lo, hi):
    return (float(lo), float(hi))


# (kernel, args, expected, ulps): the result must contain `expected` and lie
# within `ulps` floats outside it (ulps=0: exact; an empty expected must match).
TABLE = [
    # multiplication: 0 * anything real is 0
    (ia.mul, (I(0, 0), ENTIRE), I(0, 0), 0),
    (ia.mul, (ENTIRE, I(0, 0)), I(0, 0), 0),
    (ia.mul, (I(0, 0), I(1, INF)), I(0, 0), 0),
    (ia.mul, (I(-INF, 0), I(0, 0)), I(0, 0), 0),
    (ia.mul, (I(0, INF), I(0, INF)), I(0, INF), 0),
    (ia.mul, (I(-INF, 0), I(0, INF)), I(-INF, 0), 0),
    (ia.mul, (I(0, 1), ENTIRE), ENTIRE, 0),
    (ia.mul, (I(-2, -1), I(-INF, 3)), I(-6, INF), K_EXACT),
    (ia.mul, (I(1, 2), I(3, 4)), I(3, 8), K_EXACT),
    (ia.mul, (I(-1, 2), I(-3, 4)), I(-6, 8), K_EXACT),
    (ia.mul, (I(1e-200, 1e-200), I(1e-200, 1e-200)), I(0, TINY), 0),  # underflow keeps the sign
    (ia.mul, (I(-1e-200, -1e-200), I(1e-200, 2e-200)), I(-TINY, 0), 0),
    (ia.mul, (EMPTY, I(0, 0)), EMPTY, 0),
    (ia.mul, (ENTIRE, EMPTY), EMPTY, 0),
    (ia.mul, (ENTIRE, ENTIRE), ENTIRE, 0),
    # addition / subtraction
    (ia.add, (I(-INF, 1), I(2, INF)), ENTIRE, 0),
    (ia.add, (I(1, 2), I(-2, -1)), I(-1, 1), K_EXACT),
    (ia.add, (I(1, 1), I(-1, -1)), I(0, 0), 0),
    (ia.sub, (I(1, INF), I(1, INF)), ENTIRE, 0),
    (ia.sub, (EMPTY, ENTIRE), EMPTY, 0),
    (ia.add, (I(MAX, MAX), I(MAX, MAX)), I(MAX, INF), 0),
    (ia.neg, (I(-INF, 2),), I(-2, INF), 0),
    # division
    (ia.div, (I(1, 2), I(0, 0)), EMPTY, 0),
    (ia.div, (I(0, 0), I(0, 0)), EMPTY, 0),
    (ia.div, (ENTIRE, I(0, 0)), EMPTY, 0),
    (ia.div, (ENTIRE, ENTIRE), ENTIRE, 0),
    (ia.div, (I(1, 2), I(-1, 1)), ENTIRE, 0),
    (ia.div, (I(-1, 1), I(-1, 1)), ENTIRE, 0),
    (ia.div, (I(1, 2), I(0, 1)), I(1, INF), K_EXACT),
    (ia.div, (I(1, 2), I(-1, 0)), I(-INF, -1), K_EXACT),
    (ia.div, (I(-2, -1), I(0, 1)), I(-INF, -1), K_EXACT),
    (ia.div, (I(-2, -1), I(-1, 0)), I(1, INF), K_EXACT),
    (ia.div, (I(1, 2), I(4, 8)), I(0.125, 0.5), K_EXACT),
    (ia.div, (I(0, 0), I(1, INF)), I(0, 0), 0),
    (ia.div, (I(1, INF), I(1, INF)), I(0, INF), K_EXACT),
    (ia.div, (I(1, 2), I(1, INF)), I(0, 2), K_EXACT),
    (ia.div, (I(-INF, -1), I(1, 2)), I(-INF, -0.5), K_EXACT),
    (ia.div, (I(1e-300, 1e-300), I(1e300, 1e300)), I(0, TINY), 0),  # underflow keeps the sign
    (ia.div, (I(1, 2), I(-INF, -1)), I(-2, 0), K_EXACT),
    (ia.div, (EMPTY, I(1, 2)), EMPTY, 0),
    (ia.inv, (I(0, 0),), EMPTY, 0),
    (ia.inv, (I(0, 2),), I(0.5, INF), K_EXACT),
    (ia.inv, (I(-INF, 0),), I(-INF, 0), K_EXACT),
    (ia.inv, (ENTIRE,), ENTIRE, 0),
    (ia.inv, (I(-2, 4),), ENTIRE, 0),
    # square and integer powers
    (ia.sqr, (I(-2, 1),), I(0, 4), K_EXACT),
    (ia.sqr, (I(-3, -2),), I(4, 9), K_EXACT),
    (ia.sqr, (I(0, 0),), I(0, 0), 0),
    (ia.sqr, (ENTIRE,), I(0, INF), 0),
    (ia.sqr, (EMPTY,), EMPTY, 0),
    (lambda lo, hi: ia.pow_int(lo, hi, 0), (I(-2, 1),), I(1, 1), 0),
    (lambda lo, hi: ia.pow_int(lo, hi, 0), (EMPTY,), EMPTY, 0),
    (lambda lo, hi: ia.pow_int(lo, hi, 1), (I(-2, 1),), I(-2, 1), 0),
    (lambda lo, hi: ia.pow_int(lo, hi, 2), (I(-2, 1),), I(0, 4), K_EXACT),
    (lambda lo, hi: ia.pow_int(lo, hi, 3), (I(-2, 1),), I(-8, 1), K_LIBM),
    (lambda lo, hi: ia.pow_int(lo, hi, 4), (I(-2, 1),), I(0, 16), K_LIBM),
    (lambda lo, hi: ia.pow_int(lo, hi, 5), (I(-INF, 0),), I(-INF, 0), 0),
    (lambda lo, hi: ia.pow_int(lo, hi, 6), (ENTIRE,), I(0, INF), 0),
    (lambda lo, hi: ia.pow_int(lo, hi, -1), (I(-2, -1),), I(-1, -0.5), K_EXACT),
    (lambda lo, hi: ia.pow_int(lo, hi, -1), (I(0, 0),), EMPTY, 0),
    (lambda lo, hi: ia.pow_int(lo, hi, -2), (I(-1, 1),), I(1, INF), K_POW_NEG2),
    (lambda lo, hi: ia.pow_int(lo, hi, -2), (I(2, 4),), I(1 / 16, 1 / 4), K_POW_NEG2),
    (lambda lo, hi: ia.pow_int(lo, hi, -3), (I(-1, 2),), ENTIRE, 0),
    (lambda lo, hi: ia.pow_int(lo, hi, -3), (I(0, 2),), I(0.125, INF), K_POW_NEG),
    (lambda lo, hi: ia.pow_int(lo, hi, -4), (I(0, 0),), EMPTY, 0),
    # x**n underflows to 0 but keeps its sign, so 1/x**n stays a half-line
    (lambda lo, hi: ia.pow_int(lo, hi, 3), (I(1e-200, 1e-200),), I(0, TINY), K_LIBM),
    (lambda lo, hi: ia.pow_int(lo, hi, 5), (I(-1e-100, -1e-100),), I(-TINY, 0), K_LIBM),
    (lambda lo, hi: ia.pow_int(lo, hi, -3), (I(1e-200, 1e-200),), I(MAX, INF), 0),
    (lambda lo, hi: ia.pow_int(lo, hi, -3), (I(-1e-200, -1e-200),), I(-INF, -MAX), 0),
    (lambda lo, hi: ia.pow_int(lo, hi, -3), (I(1e-120, 1e-100),), I(1e300, INF), K_POW_NEG),
    (lambda lo, hi: ia.pow_int(lo, hi, -4), (I(-1e-100, 1e-100),), I(MAX, INF), 0),
    # elementary functions on their domains
    (ia.sqrt, (I(-3, -1),), EMPTY, 0),
    (ia.sqrt, (I(-1, 4),), I(0, 2), K_EXACT),
    (ia.sqrt, (I(-INF, 0),), I(0, 0), 0),
    (ia.sqrt, (I(4, INF),), I(2, INF), K_EXACT),
    (ia.log, (I(-1, 0),), EMPTY, 0),
    (ia.log, (I(0, 1),), I(-INF, 0), 0),
    (ia.log, (I(1, INF),), I(0, INF), 0),
    (ia.log, (ENTIRE,), ENTIRE, 0),
    (ia.exp, (ENTIRE,), I(0, INF), 0),
    (ia.exp, (I(-INF, 0),), I(0, 1), K_LIBM),
    (ia.exp, (I(710, INF),), I(MAX, INF), K_LIBM),
    (ia.asin, (I(2, 3),), EMPTY, 0),
    (ia.asin, (I(-INF, -1.5),), EMPTY, 0),
    (ia.asin, (I(0, 5),), I(0, math.pi / 2), K_LIBM),
    (ia.acos, (I(1.5, INF),), EMPTY, 0),
    (ia.acos, (I(1, 3),), I(0, 0), 0),
    (ia.acos, (I(-5, 5),), I(0, math.pi), K_LIBM),
    (ia.atan, (ENTIRE,), I(-math.pi / 2, math.pi / 2), K_LIBM),
    (ia.atan, (I(0, 0),), I(0, 0), 0),
    (ia.sin, (ENTIRE,), I(-1, 1), 0),
    (ia.sin, (I(0, 0),), I(0, 0), K_LIBM),
    (ia.sin, (I(0, 4),), I(-0.7568024953079282, 1), K_LIBM),
    (ia.sin, (I(1e300, 1e300),), I(-1, 1), 0),
    (ia.cos, (I(-1, 1),), I(0.5403023058681398, 1), K_LIBM),
    (ia.cos, (I(3, 4),), I(-1, -0.6536436208636119), K_LIBM),
    (ia.cos, (I(0, 7),), I(-1, 1), 0),
    (ia.tan, (I(1, 2),), ENTIRE, 0),
    (ia.tan, (I(-1, 1),), I(-1.5574077246549023, 1.5574077246549023), K_LIBM),
    (ia.tan, (I(0, INF),), ENTIRE, 0),
    (ia.tan, (EMPTY,), EMPTY, 0),
    (ia.iabs, (I(-3, 2),), I(0, 3), 0),
    (ia.iabs, (I(-INF, -2),), I(2, INF), 0),
    (ia.imin, (I(1, 5), I(2, 3)), I(1, 3), 0),
    (ia.imax, (I(-INF, 5), I(2, 3)), I(2, 5), 0),
    (ia.imax, (I(1, 5), EMPTY), EMPTY, 0),
]


@pytest.mark.parametrize("kernel,args,expected,ulps", TABLE)
def test_convention_table(kernel, args, expected, ulps):
    flat = [v for a in args for v in a]
    r = canon(*kernel(*flat))
    if is_emp(expected):
        assert is_emp(r), r
        return
    assert r[0] <= expected[0] and expected[1] <= r[1], f"{r} must contain {expected}"
    assert r[0] >= steps(expected[0], -ulps) and r[1] <= steps(expected[1], ulps), f"{r} too wide around {expected}"


def test_sqr_is_not_self_multiplication():
    assert canon(*ia.sqr(-2.0, 1.0))[0] == 0.0
    assert canon(*ia.mul(-2.0, 1.0, -2.0, 1.0))[0] < -1.0


def test_div_to_keeps_pieces_apart():
    # 1 / [-1, 1] = (-inf, -1] ∪ [1, inf); intersected with [-0.5, 3] leaves only [1, 3].
    r = canon(*ia.div_to(1.0, 1.0, -1.0, 1.0, -0.5, 3.0))
    assert steps(1.0, -K_EXACT) <= r[0] <= 1.0 and r[1] == 3.0
    assert is_emp(canon(*ia.div_to(1.0, 1.0, -1.0, 1.0, -0.5, 0.5)))
    # a backward projection of z = x*y with y = [0, 0] and 0 ∈ z: every x is a solution
    assert canon(*ia.div_to(-1.0, 1.0, 0.0, 0.0, -3.0, 7.0)) == (-3.0, 7.0)
    assert is_emp(canon(*ia.div_to(1.0, 2.0, 0.0, 0.0, -3.0, 7.0)))


# --------------------------------------------------------------------------
# set operations and measures
# --------------------------------------------------------------------------

MEASURE_TABLE = [
    # interval, mid, rad, width, mag, mig
    (I(1, 3), 2.0, 1.0, 2.0, 3.0, 1.0),
    (I(-3, -1), -2.0, 1.0, 2.0, 3.0, 1.0),
    (I(-2, 5), 1.5, 3.5, 7.0, 5.0, 0.0),
    (I(4, 4), 4.0, 0.0, 0.0, 4.0, 4.0),
    (I(-MAX, MAX), 0.0, MAX, INF, MAX, 0.0),
    (ENTIRE, 0.0, INF, INF, INF, 0.0),
    (I(-INF, 2), -MAX, INF, INF, INF, 0.0),
    (I(3, INF), MAX, INF, INF, INF, 3.0),
    (I(-INF, -3), -MAX, INF, INF, INF, 3.0),
]


@pytest.mark.parametrize("x,m,r,w,mg,mi", MEASURE_TABLE)
def test_measure_table(x, m, r, w, mg, mi):
    got_m, got_r, got_w = float(ia.mid(*x)), float(ia.rad(*x)), float(ia.width(*x))
    assert got_m == m
    assert r <= got_r <= steps(r, K_EXACT)
    assert w <= got_w <= steps(w, K_EXACT)
    assert float(ia.mag(*x)) == mg
    assert float(ia.mig(*x)) == mi


def test_measures_of_empty():
    assert math.isnan(float(ia.mid(*EMPTY)))
    assert math.isnan(float(ia.rad(*EMPTY)))
    assert math.isnan(float(ia.mag(*EMPTY)))
    assert math.isnan(float(ia.mig(*EMPTY)))
    assert float(ia.width(*EMPTY)) == 0.0  # documented: 0 for the empty set


SET_TABLE = [
    # A, B, hull, intersection, A ⊆ B, A ⊆ int(B)
    (I(1, 2), I(3, 4), I(1, 4), EMPTY, False, False),
    (I(1, 3), I(2, 4), I(1, 4), I(2, 3), False, False),
    (I(2, 3), I(1, 4), I(1, 4), I(2, 3), True, True),
    (I(1, 3), I(1, 4), I(1, 4), I(1, 3), True, False),
    (I(1, 4), I(1, 4), I(1, 4), I(1, 4), True, False),
    (I(2, 2), I(2, 2), I(2, 2), I(2, 2), True, False),
    (I(1, 2), I(2, 3), I(1, 3), I(2, 2), False, False),
    (EMPTY, I(1, 2), I(1, 2), EMPTY, True, True),
    (I(1, 2), EMPTY, I(1, 2), EMPTY, False, False),
    (EMPTY, EMPTY, EMPTY, EMPTY, True, True),
    (I(1, 2), ENTIRE, ENTIRE, I(1, 2), True, True),
    (ENTIRE, ENTIRE, ENTIRE, ENTIRE, True, True),
    (ENTIRE, I(1, 2), ENTIRE, I(1, 2), False, False),
    (I(-INF, 0), I(-INF, 1), I(-INF, 1), I(-INF, 0), True, True),
    (I(-INF, 1), I(-INF, 1), I(-INF, 1), I(-INF, 1), True, False),
    (I(0, INF), I(-1, INF), I(-1, INF), I(0, INF), True, True),
    (I(-INF, 0), I(0, INF), ENTIRE, I(0, 0), False, False),
    (EMPTY, ENTIRE, ENTIRE, EMPTY, True, True),
]


@pytest.mark.parametrize("a,b,h,x,sub,inter", SET_TABLE)
def test_set_table(a, b, h, x, sub, inter):
    assert canon(*ia.hull(*a, *b)) == h
    assert canon(*ia.intersect(*a, *b)) == x
    assert bool(ia.is_subset(*a, *b)) is sub
    assert bool(ia.is_interior(*a, *b)) is inter


CONTAINS_TABLE = [
    (I(1, 2), 1.0, True), (I(1, 2), 2.0, True), (I(1, 2), 1.5, True), (I(1, 2), 0.999, False),
    (I(1, 2), steps(2.0, 1), False), (EMPTY, 0.0, False), (ENTIRE, 0.0, True), (ENTIRE, MAX, True),
    (I(-INF, 0), -MAX, True), (I(-INF, 0), TINY, False), (I(0, 0), -0.0, True), (I(0, INF), math.nan, False),
    (I(0, INF), INF, False), (ENTIRE, -INF, False),
]


@pytest.mark.parametrize("a,x,expected", CONTAINS_TABLE)
def test_contains_table(a, x, expected):
    assert bool(ia.contains(*a, x)) is expected


@SETTINGS
@given(a=intervals(), b=intervals(), data=st.data())
def test_set_operations_and_measures(a, b, data):
    h = canon(*ia.hull(*a, *b))
    x = canon(*ia.intersect(*a, *b))
    assert ia.is_subset(*a, *h) and ia.is_subset(*b, *h)
    assert ia.is_subset(*x, *a) and ia.is_subset(*x, *b)
    if ia.is_interior(*a, *b):
        assert ia.is_subset(*a, *b)
    if not is_emp(a) and not is_emp(b):
        assert h == (min(a[0], b[0]), max(a[1], b[1]))
    for r, other, first in ((a, b, True), (b, a, False)):
        if is_emp(r):
            continue
        for _ in range(2):
            p = draw_point(data, [r])
            assert ia.contains(*h, p)
            assert bool(ia.contains(*x, p)) == bool(ia.contains(*other, p))
            if first and ia.is_subset(*a, *b):
                assert ia.contains(*b, p)
            assert float(ia.mig(*r)) <= abs(p) <= float(ia.mag(*r))
    if is_emp(a):
        return
    lo, hi = a
    m, rd, w = float(ia.mid(*a)), float(ia.rad(*a)), float(ia.width(*a))
    assert lo <= m <= hi and math.isfinite(m)
    assert float(ia.mag(*a)) == max(abs(lo), abs(hi))
    assert float(ia.mig(*a)) == (0.0 if lo <= 0 <= hi else min(abs(lo), abs(hi)))
    if math.isinf(lo) or math.isinf(hi):
        assert rd == INF and w == INF
        return
    exact_w = F(hi) - F(lo)
    assert w == INF or F(w) >= exact_w
    assert_tight(exact_w, (w, w), K_EXACT, "width")
    assert abs(F(m) - (F(lo) + F(hi)) / 2) <= F(math.ulp(m)) + F(TINY), "mid is near the centre"
    if math.isfinite(rd):
        assert F(m) - F(rd) <= F(lo) and F(hi) <= F(m) + F(rd), "A ⊆ [mid - rad, mid + rad]"


# --------------------------------------------------------------------------
# vectorisation: (N, d) batches equal the element-by-element results
# --------------------------------------------------------------------------

def test_batch_kernels_match_elementwise():
    rng = np.random.default_rng(1788)
    pool = np.array([v for v in SPECIAL] + list(rng.uniform(-20, 20, 40)) + list(rng.uniform(-1, 1, 20)))
    n, d = 40, 3

    def batch():
        a, b = rng.choice(pool, (n, d)), rng.choice(pool, (n, d))
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        kind = rng.integers(0, 10, (n, d))
        lo = np.where(kind == 0, -INF, lo)
        hi = np.where(kind == 1, INF, hi)
        lo, hi = np.where(kind == 2, -INF, lo), np.where(kind == 2, INF, hi)
        lo, hi = np.where(kind == 3, INF, lo), np.where(kind == 3, -INF, hi)
        hi = np.where(kind == 4, lo, hi)
        return np.ascontiguousarray(lo), np.ascontiguousarray(hi)

    kernels = [(f, 1) for f, _, _, _ in UNARY.values()] + [(f, 2) for f, _, _, _ in BINARY.values()]
    kernels += [((lambda lo, hi, k=k: ia.pow_int(lo, hi, k)), 1) for k in range(-4, 8)]
    kernels += [(ia.div_pieces, 2), (ia.div_to, 3), (ia.hull, 2), (ia.intersect, 2)]
    kernels += [(lambda lo, hi, f=f: (f(lo, hi),), 1) for f in (ia.mid, ia.rad, ia.width, ia.mag, ia.mig)]
    kernels += [(lambda *a, f=f: (f(*a),), 2) for f in (ia.is_subset, ia.is_interior)]
    for kernel, arity in kernels:
        args = [v for _ in range(arity) for v in batch()]
        out = kernel(*args)
        assert all(np.shape(o) == (n, d) for o in out)
        for i in range(n):
            for j in range(d):
                one = kernel(*[float(v[i, j]) for v in args])
                for o_batch, o_one in zip(out, one):
                    assert np.array_equal(o_batch[i, j], o_one, equal_nan=True), (kernel, i, j)
        # broadcasting a batch against one row of intervals
        row = [v[0] for v in args[2:]]
        out_b = kernel(*args[:2], *row)
        for i in range(n):
            one = kernel(args[0][i], args[1][i], *row)
            for o_batch, o_one in zip(out_b, one):
                assert np.array_equal(o_batch[i], o_one, equal_nan=True), (kernel, "broadcast", i)


# --------------------------------------------------------------------------
# the Interval view
# --------------------------------------------------------------------------

def test_exact_decimal_is_not_a_point():
    x = Interval.exact("0.1")
    lo, hi = float(x.lo), float(x.hi)
    assert lo < hi
    assert F(lo) < F(1, 10) < F(hi)
    assert hi == float(np.nextafter(lo, INF)), "thinnest enclosure"
    # three tenths: the interval product still contains 3/10 exactly
    y = x * 3
    assert F(float(y.lo)) < F(3, 10) < F(float(y.hi))


def test_exact_constructors():
    assert Interval.exact("0.5") == Interval(0.5, 0.5)
    assert Interval.exact(F(1, 4)) == Interval(0.25)
    v = Interval.exact(["0.1", "sqrt(2)/2", 3])
    assert v.shape == (3,)
    r2 = MP.sqrt(2) / 2
    assert float(v.lo[1]) < r2 < float(v.hi[1])
    assert float(v.lo[2]) == float(v.hi[2]) == 3.0
    p = Interval.pi()
    assert float(p.lo) < MP.pi < float(p.hi)


def test_interval_validation_and_refusals():
    with pytest.raises(ValueError):
        Interval(math.nan)
    with pytest.raises(ValueError):
        Interval(2.0, 1.0)
    with pytest.raises(ValueError):
        Interval(INF)
    with pytest.raises(ValueError):
        Interval(-INF, -INF)
    x = Interval(1.0, 2.0)
    with pytest.raises(TypeError):
        bool(x)
    with pytest.raises(TypeError):
        x < Interval(3.0, 4.0)  # noqa: B015
    with pytest.raises(TypeError):
        x ** 0.5
    assert Interval.empty().is_empty()
    assert not Interval.entire().is_empty()
    assert bool(x.certainly_lt(Interval(2.5, 3))) and not bool(x.certainly_lt(Interval(2, 3)))
    assert bool(x.certainly_le(Interval(2, 3))) and bool(x.possibly_lt(Interval(1.5, 3)))


def test_interval_operators_route_through_kernels():
    a, b = Interval(1.0, 2.0), Interval(-1.0, 1.0)
    assert (a / b) == Interval.entire()
    assert (a / Interval(0.0, 1.0)) == Interval._raw(*ia.div(1.0, 2.0, 0.0, 1.0))
    assert (a - a) == Interval._raw(*ia.sub(1.0, 2.0, 1.0, 2.0))
    assert (2 - a) == Interval._raw(*ia.sub(2.0, 2.0, 1.0, 2.0))
    assert (b ** -2) == Interval._raw(*ia.pow_int(-1.0, 1.0, -2))
    assert abs(b) == Interval(0.0, 1.0)
    assert (Interval(0.0) * Interval.entire()) == Interval(0.0)
    assert (Interval(-3.0, -1.0).sqrt()).is_empty()
    big = Interval(0.0) + (2 ** 53 + 1)  # int not representable: enclosed, not rounded
    assert float(big.lo) < 2 ** 53 + 1 < float(big.hi)


def test_module_doctests():
    results = [doctest.testmod(m, verbose=False) for m in (ia, interval_array)]
    result = doctest.TestResults(sum(r.failed for r in results), sum(r.attempted for r in results))
    assert result.attempted > 0 and result.failed == 0


@SETTINGS
@given(st.lists(intervals(), min_size=1, max_size=12), intervals())
def test_mul_by_a_constant_is_the_general_product(xs, c):
    """The two-product path of mul (a scalar constant without 0) gives exactly the bounds of the
    four-product hull."""
    if not (math.isfinite(c[0]) and math.isfinite(c[1]) and c[0] <= c[1] and not c[0] <= 0 <= c[1]):
        return
    lo = np.array([x[0] for x in xs])
    hi = np.array([x[1] for x in xs])
    got = ia.mul(lo, hi, c[0], c[1])
    want = ia.mul(lo, hi, np.full(len(xs), c[0]), np.full(len(xs), c[1]))
    for g, w in zip(got, want):
        assert np.array_equal(g, w), (xs, c, got, want)


def test_mul_fast_path_equals_the_endpoint_rules_on_special_values():
    """``mul`` takes the extreme float products and rounds them; it must give exactly the bounds of
    the full endpoint-by-endpoint rules (0 * inf = 0, exact and underflowed zeros, infinities)."""
    from intervalcdpr.interval import _mul_zero_rules

    special = np.array([0.0, -0.0, np.inf, -np.inf, 1e-310, -1e-310, 5e-324, -5e-324, 1e-170, -1e-170,
                        1e200, -1e200, 1.0, -1.0, -3.5, np.finfo(float).max, -np.finfo(float).max])
    rng = np.random.default_rng(7)
    n = 20000
    x, y = rng.choice(special, (2, n))
    u, v = rng.choice(special, (2, n))
    mixed = rng.random(n) < 0.3
    u = np.where(mixed, rng.normal(size=n), u)
    alo, ahi = np.minimum(x, y), np.maximum(x, y)
    blo, bhi = np.minimum(u, v), np.maximum(u, v)
    lo, hi = ia.mul(alo, ahi, blo, bhi)
    rlo, rhi = _mul_zero_rules(alo, ahi, blo, bhi)
    for got, ref in ((lo, rlo), (hi, rhi)):
        same = ((got == ref) | (np.isnan(got) & np.isnan(ref))) & (np.signbit(got) == np.signbit(ref))
        assert same.all(), (alo[~same][:3], ahi[~same][:3], blo[~same][:3], bhi[~same][:3])
