"""The rounding choke point: the libm margin LIBM_ULPS, the nextafter steps, enclose_real.

``LIBM_ULPS`` is an *assumption* about numpy's float64 transcendental functions
(they are not correctly rounded); these tests measure the actual error against
mpmath at ``PREC`` bits on many arguments, including the hard ones: large
trigonometric arguments up to the kernels' trust limit 2**20, floats next to
multiples of pi/2 (results near 0 or near poles), tiny and subnormal arguments,
and arguments near the ends of asin/acos/log domains.
"""
from __future__ import annotations

import math
import sys
from fractions import Fraction as F

import mpmath
import numpy as np
import pytest
import sympy
from hypothesis import given, settings
from hypothesis import strategies as st

from intervalcdpr import rounding as R
from intervalcdpr.rounding import LIBM_ULPS, enclose_real

PREC = 200
MP = mpmath.MPContext()  # private context: the global mpmath.mp is never changed
MP.prec = PREC

INF = math.inf
MAX = sys.float_info.max
TINY = 5e-324
TRIG_MAX = 2.0 ** 20


def ulp(t):
    """Spacing of binary64 at the real ``t`` (subnormal spacing below the normal range)."""
    if t == 0:
        return MP.mpf(2) ** -1074
    _, e = MP.frexp(abs(t))  # |t| = m 2**e, 1/2 <= m < 1
    return MP.ldexp(1, max(e, -1021) - 53)


def _signed_logspace(rng, lo_exp, hi_exp, n):
    return rng.choice([-1.0, 1.0], n) * 10.0 ** rng.uniform(lo_exp, hi_exp, n)


def _near_half_pi_multiples(rng, n):
    """Floats nearest to k*pi/2 (and their neighbours) for random k with |k*pi/2| <= 2**20."""
    kmax = int(TRIG_MAX / (math.pi / 2))
    ks = list(range(-40, 41)) + list(rng.integers(-kmax, kmax, n))
    xs = []
    for k in ks:
        f = float(MP.mpf(int(k)) * MP.pi / 2)
        xs += [f, math.nextafter(f, INF), math.nextafter(f, -INF)]
    return np.array(xs)


def _arguments(name, rng):
    n = 2500
    if name in ("sin", "cos", "tan"):
        parts = [
            rng.uniform(-10, 10, n),
            rng.uniform(-TRIG_MAX, TRIG_MAX, n),
            _signed_logspace(rng, -300, -1, 600),
            np.array([TINY, -TINY, 1e-310, TRIG_MAX, -TRIG_MAX, 0.5, 1.0, 2.0, 3.0]),
            _near_half_pi_multiples(rng, 800),
        ]
    elif name == "exp":
        parts = [rng.uniform(-745, 709.7, n), rng.uniform(-1, 1, n), _signed_logspace(rng, -300, -1, 800),
                 np.array([-744.4, -740.0, -708.4, 709.78, 1e-310, -TINY])]
    elif name == "log":
        parts = [10.0 ** rng.uniform(-307, 308, n), rng.uniform(0.5, 2, n),
                 1.0 + _signed_logspace(rng, -15, -1, 800), np.ldexp(rng.uniform(1, 2, 100), rng.integers(-1074, -1022, 100)),
                 np.array([TINY, MAX, 2.0, 0.5, math.e, 1.0000000000000002, 0.9999999999999999])]
    elif name == "atan":
        parts = [rng.uniform(-10, 10, n), _signed_logspace(rng, -300, 300, n), np.array([TINY, 1.0, -1.0, MAX])]
    elif name in ("asin", "acos"):
        parts = [rng.uniform(-1, 1, n), 1.0 - 10.0 ** rng.uniform(-16, -1, 800), -1.0 + 10.0 ** rng.uniform(-16, -1, 800),
                 _signed_logspace(rng, -300, -1, 600), np.array([1.0, -1.0, 0.5, -0.5, TINY])]
    else:
        raise KeyError(name)
    return np.concatenate(parts)


LIBM = {
    "exp": (np.exp, MP.exp),
    "log": (np.log, MP.log),
    "sin": (np.sin, MP.sin),
    "cos": (np.cos, MP.cos),
    "tan": (np.tan, MP.tan),
    "atan": (np.arctan, MP.atan),
    "asin": (np.arcsin, MP.asin),
    "acos": (np.arccos, MP.acos),
}


def _check_margin(xs, ys, exact_at):
    """Max ulp error over finite results, and the first x where the LIBM_ULPS steps miss."""
    lo, hi = R.down_libm(ys), R.up_libm(ys)
    worst, worst_x, misses = 0.0, None, []
    for x, y, l, h in zip(xs, ys, lo, hi):
        t = exact_at(float(x))
        if not (np.isfinite(y) and abs(t) <= MAX):
            continue
        err = abs(MP.mpf(float(y)) - t) / ulp(t)
        if err > worst:
            worst, worst_x = float(err), float(x)
        if not (l <= t <= h):
            misses.append(float(x))
    return worst, worst_x, misses


@pytest.mark.parametrize("name", sorted(LIBM))
def test_libm_error_below_margin(name):
    rng = np.random.default_rng(sum(map(ord, name)))
    xs = _arguments(name, rng)
    f, mf = LIBM[name]
    with np.errstate(all="ignore"):
        ys = f(xs)
    worst, worst_x, misses = _check_margin(xs, ys, lambda x: mf(MP.mpf(x)))
    assert len(xs) > 4000
    assert worst < LIBM_ULPS, f"numpy {name} is off by {worst:.3f} ulps at x = {worst_x!r}"
    assert not misses, f"{LIBM_ULPS}-step enclosure of numpy {name} misses the exact value at {misses[:5]}"


@pytest.mark.parametrize("n", range(3, 8))
def test_libm_pow_error_below_margin(n):
    # the exponents pow_int hands to libm pow (n = 0, 1, 2 do not use it)
    rng = np.random.default_rng(n)
    lim = 300 / n
    xs = np.concatenate([rng.uniform(-10, 10, 2000), _signed_logspace(rng, -lim, lim, 2000),
                         np.array([2.0, -2.0, 0.5, 10.0, 1.0000000000000002, -0.9999999999999999])])
    with np.errstate(all="ignore"):
        ys = np.power(xs, float(n))
    worst, worst_x, misses = _check_margin(xs, ys, lambda x: MP.mpf(x) ** n)
    assert worst < LIBM_ULPS, f"numpy power(x, {n}) is off by {worst:.3f} ulps at x = {worst_x!r}"
    assert not misses, f"{LIBM_ULPS}-step enclosure of power(x, {n}) misses at {misses[:5]}"


def test_ulp_helper():
    assert ulp(MP.mpf(1)) == MP.mpf(2) ** -52
    assert ulp(MP.mpf(1.5)) == MP.mpf(2) ** -52
    assert ulp(MP.mpf(0.75)) == MP.mpf(2) ** -53
    assert ulp(MP.mpf(MAX)) == MP.mpf(math.ulp(MAX))
    assert ulp(MP.mpf(TINY)) == MP.mpf(TINY) == ulp(MP.mpf(sys.float_info.min))


# --------------------------------------------------------------------------
# the nextafter steps
# --------------------------------------------------------------------------

def _floats_between(a: float, b: float) -> int:
    """Number of nextafter steps from a up to b (a <= b, both finite)."""
    n = 0
    while a < b:
        a = math.nextafter(a, INF)
        n += 1
    return n


STEP_POINTS = [1.0, 1.5, 1.0000000000000002, 0.9999999999999999, 2.0, 3.0, 0.1, 1e-300, -1e-300, 1e300, -7.0,
               2.0 ** -1022, 2.0 ** -1022 * 1.5, TINY, 3 * TINY, -TINY, 0.0, -0.0, math.nextafter(MAX, 0), -math.pi]


@pytest.mark.parametrize("x", STEP_POINTS)
def test_directed_steps_move_outward(x):
    """down/up: strictly outward, at most 2 floats; the libm steps: at least LIBM_ULPS ulps outward."""
    arr = np.float64(x)
    d, u = float(R.down(arr)), float(R.up(arr))
    assert d < x < u
    # documented: at most 2 ulps; the absolute 2^-1074 term adds one float just above the subnormal range
    most = 2 if (abs(x) >= 2.0 ** -1000 or abs(x) < 2.0 ** -1022) else 3
    assert _floats_between(d, x) <= most and _floats_between(x, u) <= most
    dl, ul = float(R.down_libm(arr)), float(R.up_libm(arr))
    # at least LIBM_ULPS ulps of the true value t, for any t whose correctly rounded value is x
    ulp_lo = min(math.ulp(x), math.ulp(math.nextafter(x, -INF))) if x != 0 else TINY
    ulp_hi = min(math.ulp(x), math.ulp(math.nextafter(x, INF))) if x != 0 else TINY
    assert F(x) - F(dl) >= LIBM_ULPS * F(ulp_lo)
    assert _floats_between(dl, x) >= LIBM_ULPS
    most = 2 * LIBM_ULPS + 1 if (abs(x) >= 2.0 ** -1000 or abs(x) < 2.0 ** -1022) else 3 * LIBM_ULPS
    assert _floats_between(dl, x) <= most
    if ul < INF:
        assert F(ul) - F(x) >= LIBM_ULPS * F(ulp_hi)
        assert LIBM_ULPS <= _floats_between(x, ul) <= most


def test_directed_steps_special_values():
    assert float(R.down(np.float64(INF))) == MAX and float(R.up(np.float64(-INF))) == -MAX
    assert float(R.down(np.float64(-INF))) == -INF and float(R.up(np.float64(INF))) == INF
    assert float(R.up(np.float64(MAX))) == INF and float(R.down(np.float64(-MAX))) == -INF
    assert float(R.down_libm(np.float64(INF))) <= MAX and float(R.up_libm(np.float64(-INF))) >= -MAX
    assert np.isnan(R.down(np.float64(np.nan))) and np.isnan(R.up(np.float64(np.nan)))   # NaN stays visible
    # batches: element by element the same as scalars
    xs = np.array(STEP_POINTS + [INF, -INF, MAX, -MAX])
    for f in (R.down, R.up, R.down_libm, R.up_libm):
        assert np.array_equal(f(xs), [float(f(np.float64(v))) for v in xs])


def test_steps_are_silent_under_strict_floating_point_errors():
    # nextafter(MAX, inf) = inf and nextafter(0, inf) = 5e-324 are intended: no FloatingPointError
    with np.errstate(all="raise"):
        assert float(R.up(np.float64(MAX))) == INF
        assert float(R.down(np.float64(0.0))) == -TINY
        assert float(R.up_libm(np.float64(0.0))) >= LIBM_ULPS * TINY
        assert float(R.down_libm(np.float64(-MAX))) == -INF
        assert float(R.down(np.float64(INF))) == MAX


@pytest.mark.parametrize("x", STEP_POINTS)
def test_raw_kernels_bound_every_real_rounding_to_x(x):
    """down_finite / up_finite / up_nonneg: outward by at least one ulp of every real t with fl(t) = x."""
    arr = np.float64(x)
    ulp_lo = min(math.ulp(x), math.ulp(math.nextafter(x, -INF))) if x != 0 else TINY
    ulp_hi = min(math.ulp(x), math.ulp(math.nextafter(x, INF))) if x != 0 else TINY
    with np.errstate(over="ignore"):
        d, u, unn = float(R.down_finite(arr)), float(R.up_finite(arr)), float(R.up_nonneg(arr))
        # step_down/step_up with k = 1 are the same floats where x is finite
        assert float(R.step_down(arr, 1)) == d and float(R.step_up(arr, 1)) == u
    assert F(x) - F(d) >= F(ulp_lo)
    assert u == INF or F(u) - F(x) >= F(ulp_hi)
    if x >= 0:
        assert unn == INF or F(unn) - F(x) >= F(ulp_hi)


def test_raw_kernels_make_a_moved_infinity_visible():
    # the raw kernels do not special-case infinities: the one they would move gives NaN, never a finite bound
    with np.errstate(all="ignore"):
        assert np.isnan(R.down_finite(np.float64(INF))) and np.isnan(R.up_finite(np.float64(-INF)))
        assert float(R.down_finite(np.float64(-INF))) == -INF and float(R.up_finite(np.float64(INF))) == INF
        assert float(R.up_nonneg(np.float64(INF))) == INF


def test_higham_gamma_bounds_k_unit_roundoffs():
    u = F(1, 2 ** 53)
    for k in (1, 2, 3, 10, 100, 10 ** 6):
        assert F(R.higham_gamma(k)) >= k * u / (1 - k * u)


@pytest.mark.parametrize("seed", range(6))
def test_nonnegative_sums_and_products_are_upper_bounds(seed):
    """up_sum_nonneg, up_mul_nonneg and up_matmul_nonneg against exact rational arithmetic, tiny and huge magnitudes included."""
    rng = np.random.default_rng(seed)
    n, k, m = rng.integers(1, 5, 3)
    scale = 10.0 ** rng.choice([-310, -150, 0, 150], (n, k))
    a = rng.uniform(0, 1, (n, k)) * scale
    b = rng.uniform(0, 1, (k, m)) * 10.0 ** rng.choice([-20, 0, 20], (k, m))
    b[rng.uniform(size=(k, m)) < 0.2] = 0.0
    up_ab = R.up_matmul_nonneg(a, b)
    for i in range(n):
        for j in range(m):
            exact = sum(F(float(a[i, t])) * F(float(b[t, j])) for t in range(k))
            assert F(float(up_ab[i, j])) >= exact
    prod = R.up_mul_nonneg(a[:, :1], b[:1, :])
    for i in range(n):
        for j in range(m):
            assert F(float(prod[i, j])) >= F(float(a[i, 0])) * F(float(b[0, j]))
    terms = [a[:, t] for t in range(k)]
    total = R.up_sum_nonneg(terms)
    for i in range(n):
        assert F(float(total[i])) >= sum(F(float(a[i, t])) for t in range(k))


def test_libm_margin_is_a_real_margin():
    assert isinstance(LIBM_ULPS, int) and 1 <= LIBM_ULPS <= 16


def test_global_mpmath_precision_untouched():
    import intervalcdpr.interval  # noqa: F401

    before = mpmath.mp.prec
    enclose_real("pi")
    enclose_real("sqrt(2)/2")
    assert mpmath.mp.prec == before == 53


# --------------------------------------------------------------------------
# enclose_real
# --------------------------------------------------------------------------

def _adjacent(lo, hi):
    return hi == math.nextafter(lo, INF)


RATIONAL_CASES = [
    ("0.1", F(1, 10)),
    ("-2.675", F(-2675, 1000)),
    ("0.76054", F(76054, 100000)),
    ("123456789.123456789", F(123456789123456789, 10 ** 9)),
    ("1e-400", F(1, 10 ** 400)),
    ("-1e-400", F(-1, 10 ** 400)),
    ("1/3", F(1, 3)),
    (F(1, 3), F(1, 3)),
    (F(-7, 10), F(-7, 10)),
    (sympy.Rational(2, 7), F(2, 7)),
    (2 ** 53 + 1, F(2 ** 53 + 1)),
    (-(2 ** 60 + 3), F(-(2 ** 60 + 3))),
    ("1e308*10", F(10 ** 309)),
]

POINT_CASES = [("0.5", 0.5), ("-3", -3.0), (3, 3.0), (0, 0.0), (F(5, 8), 0.625), (0.1, 0.1),
               (np.float64(2.5), 2.5), (sympy.Rational(-1, 4), -0.25), (2 ** 1000, 2.0 ** 1000), ("0", 0.0)]


@pytest.mark.parametrize("value,exact", RATIONAL_CASES)
def test_enclose_real_rational(value, exact):
    lo, hi = enclose_real(value)
    assert F(lo) < exact < (F(hi) if math.isfinite(hi) else exact + 1), (lo, hi)
    assert lo < hi
    if math.isfinite(hi):
        assert _adjacent(lo, hi), "thinnest enclosure: two adjacent floats"
    else:
        assert lo == MAX


@pytest.mark.parametrize("value,expected", POINT_CASES)
def test_enclose_real_representable_is_a_point(value, expected):
    assert enclose_real(value) == (expected, expected)


HUGE_CASES = [(10 ** 400, (MAX, INF)), (-(10 ** 400), (-INF, -MAX)), ("pi*10**400", (MAX, INF)),
              ("-exp(1000)", (-INF, -MAX))]


@pytest.mark.parametrize("value,expected", HUGE_CASES)
def test_enclose_real_beyond_the_float_range(value, expected):
    assert enclose_real(value) == expected


IRRATIONAL_CASES = [
    ("sqrt(2)/2", lambda: MP.sqrt(2) / 2),
    (sympy.sqrt(2) / 2, lambda: MP.sqrt(2) / 2),
    ("pi", lambda: MP.pi),
    ("-pi/2", lambda: -MP.pi / 2),
    ("5*cos(pi/6)", lambda: 5 * MP.sqrt(3) / 2),
    ("exp(1)", lambda: MP.e),
    ("log(2)", lambda: MP.log(2)),
    ("-pi*10**300", lambda: -MP.pi * MP.mpf(10) ** 300),
    ("pi*10**-310", lambda: MP.pi * MP.mpf(10) ** -310),  # subnormal
    ("pi*10**-400", lambda: MP.pi * MP.mpf(10) ** -400),  # below the smallest float
    ("exp(-800)", lambda: MP.exp(-800)),
]


@pytest.mark.parametrize("value,exact", IRRATIONAL_CASES)
def test_enclose_real_irrational(value, exact):
    lo, hi = enclose_real(value)
    v = exact()
    assert lo < v < hi, (lo, hi, v)
    assert _adjacent(lo, hi), "an irrational number lies strictly between two adjacent floats"


def test_enclose_real_undecided_side_is_still_enclosing():
    # log(8)/log(2) is 3, but sympy does not simplify it: the enclosure must still hold 3
    lo, hi = enclose_real("log(8)/log(2)")
    assert lo <= 3 <= hi and hi <= math.nextafter(math.nextafter(3.0, INF), INF)


@pytest.mark.parametrize(
    "value",
    [math.nan, INF, -INF, np.float64("nan"), "nan", "inf", "-inf", "oo", "-oo", "zoo", "1/0", "I", "1+I", "sqrt(-2)",
     complex(1, 2), "x", "x + 1", None, [1, 2]],
)
def test_enclose_real_rejects_non_finite_or_non_real(value):
    with pytest.raises(ValueError):
        enclose_real(value)


def test_non_real_constants_are_refused_with_a_value_error():
    """Was: sin(sqrt(cos(2))) (= 0.69 i, sympy cannot decide is_real) crashed with a TypeError deep in
    mpmath; the expression compiler relies on ValueError for constants it cannot enclose."""
    import sympy as sp

    from intervalcdpr.rounding import enclose_real
    from intervalcdpr.expr import System

    x = sp.Symbol("x")
    for c in (sp.sin(sp.sqrt(sp.cos(2))), sp.exp(sp.sqrt(sp.cos(2)))):
        with pytest.raises(ValueError):
            enclose_real(c)
        with pytest.raises(ValueError):
            System([x + c], [x])
    lo, hi = enclose_real(sp.cos(sp.sqrt(sp.cos(2))))    # = cosh(sqrt(-cos 2)): real, kept
    import mpmath

    with mpmath.workprec(300):
        exact = mpmath.cosh(mpmath.sqrt(-mpmath.cos(2)))
        assert lo < hi and mpmath.mpf(lo) <= exact <= mpmath.mpf(hi)


# --------------------------------------------------------------------------
# enclose_real is sound on constants sympy does not simplify (issue 17 §3)
# --------------------------------------------------------------------------

EXACT_ZERO_CASES = [
    "cos(pi/7) - cos(2*pi/7) + cos(3*pi/7) - 1/2",
    "25*cos(pi/7)**2 + 25*sin(pi/7)**2 - 25",
    "10**300*(cos(pi/7) - cos(2*pi/7) + cos(3*pi/7) - 1/2)",
    "sqrt(5 + 2*sqrt(6)) - sqrt(2) - sqrt(3)",
]


@pytest.mark.parametrize("value", EXACT_ZERO_CASES)
def test_enclose_real_exact_zero_sympy_does_not_see_contains_zero(value):
    """Was: sympy.N(expr, 90) gave a value near 1e-280 whose digits were trusted, so the interval
    excluded 0 and the solver lost the root. Now the ball contains 0, so the interval does."""
    assert sympy.sympify(value) != 0, "the case must be one sympy does not simplify"
    lo, hi = enclose_real(value)
    assert lo <= 0 <= hi, (lo, hi)
    assert hi - lo <= 4 * TINY, "and it stays thin"


@pytest.mark.parametrize("exponent", [30, 80, 200, 300, 320, 400])
def test_enclose_real_tiny_nonzero_constant(exponent):
    """A tiny constant built by cancellation: the interval holds it (mpmath at 3000 bits) and,
    in the normal float range, excludes 0."""
    text = f"cos(pi/7) - cos(2*pi/7) + cos(3*pi/7) - 1/2 + pi*10**-{exponent}"
    lo, hi = enclose_real(text)
    with mpmath.workprec(3000):
        v = MP.pi * mpmath.mpf(10) ** -exponent
        assert mpmath.mpf(lo) <= v <= mpmath.mpf(hi)
    if exponent < 300:
        assert lo > 0 and _adjacent(lo, hi)


def test_enclose_real_huge_cancellation():
    lo, hi = enclose_real("10**400*(25*cos(pi/7)**2 + 25*sin(pi/7)**2 - 25) + 7*exp(700)")
    with mpmath.workprec(300):
        v = 7 * mpmath.exp(700)
        assert mpmath.mpf(lo) < v < mpmath.mpf(hi) and _adjacent(lo, hi)


def test_enclose_real_bounded_work():
    """An expression tree beyond the node limit is refused, not evaluated for ever."""
    big = sympy.Add(*[sympy.cos(k, evaluate=False) for k in range(1, R.ENCLOSE_MAX_NODES // 2 + 1)], evaluate=False)
    with pytest.raises(ValueError, match="too large"):
        enclose_real(big)


def test_enclose_real_undecided_at_the_cap_is_wide_but_sound():
    """A float-valued constant sympy keeps as an expression never separates from its float:
    the result is the floats around the last ball (at most one ulp on either side)."""
    lo, hi = enclose_real("log(1024)/log(2)")
    assert lo < 10 < hi and lo == math.nextafter(10.0, -INF) and hi == math.nextafter(10.0, INF)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 10 ** 6), st.integers(1, 40), st.integers(-300, 300))
def test_enclose_real_irrational_against_mpmath(a, k, e):
    """a*cos(pi/k)*10**e + sqrt(a): enclosed by two adjacent floats (mpmath at 400 bits)."""
    text = f"{a}*cos(pi/{k})*10**({e}) + sqrt({a})"
    lo, hi = enclose_real(text)
    with mpmath.workprec(400):
        v = a * mpmath.cos(mpmath.pi / k) * mpmath.mpf(10) ** e + mpmath.sqrt(a)
        assert mpmath.mpf(lo) <= v <= mpmath.mpf(hi)
    assert lo == hi or _adjacent(lo, hi)


@settings(max_examples=40, deadline=None)
@given(st.integers(-10 ** 6, 10 ** 6).filter(bool), st.integers(2, 40))
def test_enclose_real_pythagorean_zero(a, k):
    """a cos²(π/k) + a sin²(π/k) − a = 0 exactly, whatever sympy makes of it."""
    lo, hi = enclose_real(f"{a}*cos(pi/{k})**2 + {a}*sin(pi/{k})**2 - ({a})")
    assert lo <= 0 <= hi and hi - lo <= 4 * TINY
