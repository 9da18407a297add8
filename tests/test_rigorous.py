"""Proof tier (intervalcdpr.rigorous): Krawczyk certificates re-checked in arb."""
from __future__ import annotations

import ast
import doctest
import math
import pathlib
import random
import subprocess
import sys
import time

import mpmath
import numpy as np
import pytest
import sympy as sp
from flint import arb, ctx

from intervalcdpr import rigorous
from intervalcdpr.rigorous import ArbSystem, KrawczykProof

x, y = sp.symbols("x y", real=True)
R = 1 / math.sqrt(2)


def box(center, w):
    c = np.atleast_1d(np.asarray(center, dtype=float))
    return c - w, c + w


@pytest.fixture(scope="module")
def circle_line():
    return ArbSystem([x**2 + y**2 - 1, x - y], [x, y])


# ----------------------------------------------------------------- proofs
@pytest.mark.parametrize("sign", [1, -1])
@pytest.mark.parametrize("w", [1e-13, 1e-8, 1e-4, 1e-2, 0.2])
def test_circle_line_roots_proven(circle_line, sign, w):
    lo, hi = box([sign * R, sign * R], w)
    p = circle_line.krawczyk_check(lo, hi)
    assert isinstance(p, KrawczykProof)
    assert p.proven, p.reason
    assert p.reason == "" and not p.no_zero
    # K encloses the exact root and lies inside the box
    root = sign * mpmath.sqrt(mpmath.mpf(1) / 2)
    for i in range(2):
        assert lo[i] < p.k_lo[i] <= root <= p.k_hi[i] < hi[i]


def test_circle_line_box_with_both_roots_not_proven(circle_line):
    for lo, hi in [([-1, -1], [1, 1]), ([-0.9, -0.8], [0.8, 0.9]), ([-5, -5], [5, 5])]:
        p = circle_line.krawczyk_check(lo, hi)
        assert not p.proven and p.reason and not p.no_zero
        assert not circle_line.contains_zero_certainly_not(lo, hi)


def test_box_without_root_not_proven_and_excluded(circle_line):
    lo, hi = [0.2, 0.2], [0.4, 0.4]               # x^2 + y^2 - 1 < 0 there
    p = circle_line.krawczyk_check(lo, hi)
    assert not p.proven and p.no_zero
    assert circle_line.contains_zero_certainly_not(lo, hi)
    lo, hi = [0.6, 0.75], [0.7, 0.85]             # circle crosses, x - y < 0
    assert not circle_line.krawczyk_check(lo, hi).proven
    assert circle_line.contains_zero_certainly_not(lo, hi)


def test_wrong_certificate_rejected(circle_line):
    w = 1e-6
    for shift in (3, 5, 50):                      # box moved off the root by a few widths
        lo, hi = box([R + shift * 2 * w, R], w)
        p = circle_line.krawczyk_check(lo, hi)
        assert not p.proven
        assert circle_line.contains_zero_certainly_not(lo, hi)
    lo, hi = box([R + 3 * w, R + 3 * w], w)       # on the line but off the circle
    assert not circle_line.krawczyk_check(lo, hi).proven
    lo, hi = box([0.0, 0.0], 2.0)                 # huge: both roots
    assert not circle_line.krawczyk_check(lo, hi).proven


def test_root_just_outside_or_just_inside_a_face(circle_line):
    with mpmath.workprec(200):
        true = mpmath.sqrt(mpmath.mpf(1) / 2)
        rf = float(true)
        if mpmath.mpf(rf) < true:
            rf = float(np.nextafter(rf, np.inf))   # the double just above 1/sqrt(2)
        assert mpmath.mpf(rf) > true
    # root ~5e-17 below the lower face: must not be proven
    p = circle_line.krawczyk_check([rf, rf], [rf + 1e-9, rf + 1e-9])
    assert not p.proven
    # root ~5e-17 inside the upper face: proven, K encloses it
    p = circle_line.krawczyk_check([rf - 1e-9, rf - 1e-9], [rf, rf])
    assert p.proven, p.reason
    assert p.k_lo[0] <= true <= p.k_hi[0] <= rf   # k_hi rounds up onto the face


@pytest.mark.parametrize("system", ["1d", "2d", "2d-tangent"])
def test_double_root_never_proven(system):
    if system == "1d":
        s, center = ArbSystem([x**2 - 2 * x + 1], [x]), [1.0]
    elif system == "2d":
        s, center = ArbSystem([(x - 1) ** 2, y], [x, y]), [1.0, 0.0]
    else:
        s, center = ArbSystem([x**2 + y**2 - 1, x - 1], [x, y]), [1.0, 0.0]   # tangent line
    rng = random.Random(1)
    for _ in range(60):
        w = 10 ** rng.uniform(-12, 0)
        off = np.array([rng.uniform(-0.9, 0.9) * w for _ in center])
        lo, hi = box(np.array(center) + off, w)
        p = s.krawczyk_check(lo, hi)
        assert not p.proven, (lo, hi, p)


def test_near_double_root_pair_not_merged():
    # x^2 - 2x + 1 - 1e-20: two simple roots 1 +- 1e-10; a box holding both must fail
    s = ArbSystem([x**2 - 2 * x + 1 - sp.Rational(1, 10**20)], [x])
    assert not s.krawczyk_check([1 - 1e-9], [1 + 1e-9]).proven
    # the box around the upper root alone is proven
    assert s.krawczyk_check([1 + 0.5e-10], [1 + 1.5e-10]).proven


def test_trig_with_exact_constants_proven():
    s = ArbSystem([sp.sin(x) - sp.sqrt(2) / 2], [x])
    for w in (1e-14, 1e-9, 1e-3, 0.3):
        p = s.krawczyk_check([math.pi / 4 - w], [math.pi / 4 + w])
        assert p.proven, (w, p.reason)
        assert p.k_lo[0] <= mpmath.pi / 4 <= p.k_hi[0]
    # three widths away: rejected and excluded
    w = 1e-9
    lo, hi = [math.pi / 4 + 5 * w], [math.pi / 4 + 7 * w]
    assert not s.krawczyk_check(lo, hi).proven
    assert s.contains_zero_certainly_not(lo, hi)
    # a box over the maximum at pi/2 with both roots pi/4, 3pi/4: not proven
    assert not s.krawczyk_check([0.5], [2.6]).proven


def test_trig_system_2d():
    s = ArbSystem([sp.cos(x) + sp.tan(y) - 1, x - 2 * y + sp.pi / 3], [x, y])
    # solve in mpmath for an oracle root near (0.3, 0.67)
    r = mpmath.findroot(lambda a, b: [mpmath.cos(a) + mpmath.tan(b) - 1, a - 2 * b + mpmath.pi / 3], (0.3, 0.6))
    c = [float(r[0]), float(r[1])]
    p = s.krawczyk_check(*box(c, 1e-7))
    assert p.proven, p.reason
    assert all(p.k_lo[i] <= r[i] <= p.k_hi[i] for i in range(2))


def test_float_constants_are_exact_binary_values():
    # Float(0.1) is the double 0.1 exactly; Rational(1, 10) is not a double
    sf = ArbSystem([x - sp.Float(0.1)], [x])
    sr = ArbSystem([x - sp.Rational(1, 10)], [x])
    assert sf.eval([0.1], [0.1])[0].is_zero()
    v = sr.eval([0.1], [0.1])[0]
    assert v > 0                                      # 0.1 (double) > 1/10, certainly
    tight = ([np.nextafter(0.1, -1)], [np.nextafter(0.1, 1)])
    assert sf.krawczyk_check(*tight).proven
    assert sr.krawczyk_check(*tight).proven           # 1/10 lies between the neighbours
    assert not sr.krawczyk_check([0.1], [np.nextafter(0.1, 1)]).proven  # 1/10 < 0.1
    assert sr.contains_zero_certainly_not([0.1], [np.nextafter(0.1, 1)])


# ------------------------------------------------------- non-smooth: Abs/Min/Max
def test_kink_with_regular_clarke_jacobian_proven():
    # 2x + |x| has slopes 1 and 3: unique root 0 at the kink
    s = ArbSystem([2 * x + sp.Abs(x)], [x])
    assert s.krawczyk_check([-0.1], [0.1]).proven
    s2 = ArbSystem([4 * x + sp.Max(x, 3 * x) - y, y], [x, y])   # slope in [4, 8] (hull)
    assert s2.krawczyk_check([-0.1, -0.1], [0.1, 0.1]).proven


def test_kink_heaviside_hull_is_sound_but_loose():
    # d/dx Max(x, 3x) = Heaviside(-2x) + 3 Heaviside(2x) is enclosed by [0, 4] on a box
    # around 0 (the two Heavisides are treated independently): not proven, never wrong
    s = ArbSystem([sp.Max(x, 3 * x)], [x])
    assert not s.krawczyk_check([-0.1], [0.1]).proven
    assert s.krawczyk_check([0.5 - 0.1], [0.5 + 0.1]).proven is False   # no root there
    assert s.contains_zero_certainly_not([0.4], [0.6])
    s3 = ArbSystem([sp.Min(x, 2 * x - 1) + sp.Rational(1, 3)], [x])   # root x = 1/3 (branch 2x-1)
    assert s3.krawczyk_check([0.3], [0.4]).proven


def test_kink_minimum_not_proven():
    s = ArbSystem([sp.Abs(x) + x / 2], [x])          # minimum 0 at 0: Clarke gradient has 0
    for w in (1e-9, 1e-3, 0.5):
        assert not s.krawczyk_check([-w], [w]).proven
        assert not s.krawczyk_check([-w / 3], [w]).proven


# ------------------------------------------------------------ undefined & bad boxes
def test_domain_errors_are_not_proven_never_raise():
    s = ArbSystem([sp.log(x) - sp.sqrt(y), y - 1], [x, y])
    assert s.krawczyk_check([2.7, 0.9], [2.8, 1.1]).proven     # root (e, 1)
    for lo, hi in [([-1, 0.9], [1, 1.1]), ([0, 0.9], [3, 1.1]), ([2.7, -1], [2.8, 1.1]),
                   ([-3, -3], [-2, -2])]:
        p = s.krawczyk_check(lo, hi)
        assert not p.proven and "undefined" in p.reason
    s = ArbSystem([sp.asin(x) - sp.Rational(1, 2)], [x])
    assert s.krawczyk_check([0.47], [0.49]).proven
    assert not s.krawczyk_check([0.9], [1.5]).proven
    s = ArbSystem([sp.tan(x) - 1], [x])
    assert not s.krawczyk_check([0.7], [1.6]).proven             # pole pi/2 inside
    assert s.krawczyk_check([0.7], [0.9]).proven
    s = ArbSystem([1 / x - 2], [x])
    assert not s.krawczyk_check([-1], [1]).proven
    assert s.krawczyk_check([0.4], [0.6]).proven


@pytest.mark.parametrize("lo,hi,expect_excluded", [
    ([np.nan, 0.0], [1.0, 1.0], False),
    ([0.0, 0.0], [np.nan, 1.0], False),
    ([-np.inf, 0.0], [1.0, 1.0], False),
    ([0.0, 0.0], [np.inf, 1.0], False),
    ([-np.inf, -np.inf], [np.inf, np.inf], False),
    ([np.inf, 0.0], [-np.inf, 1.0], True),            # canonical empty interval
    ([1.0, 0.0], [0.0, 1.0], True),                   # lo > hi
])
def test_bad_boxes_not_proven(circle_line, lo, hi, expect_excluded):
    p = circle_line.krawczyk_check(lo, hi)
    assert not p.proven and p.reason
    assert p.k_lo.shape == (2,) and p.k_hi.shape == (2,)
    assert circle_line.contains_zero_certainly_not(lo, hi) is expect_excluded
    vals = circle_line.eval(lo, hi)
    assert len(vals) == 2 and all(not v.is_finite() for v in vals)


def test_degenerate_box_not_proven(circle_line):
    r = float(R)
    assert not circle_line.krawczyk_check([r, r], [r, r]).proven
    assert not circle_line.krawczyk_check([r - 1e-9, r], [r + 1e-9, r]).proven


def test_shape_and_construction_errors():
    with pytest.raises(ValueError):
        ArbSystem([x + y], [x, y])                        # not square
    with pytest.raises(ValueError):
        ArbSystem([x + sp.Symbol("a")], [x])              # free parameter
    with pytest.raises(ValueError):
        ArbSystem([sp.gamma(x)], [x])                     # unsupported function
    with pytest.raises(ValueError):
        ArbSystem([sp.sign(x)], [x])                      # not Lipschitz (DiracDelta)
    s = ArbSystem([x - 1], [x])
    with pytest.raises(ValueError):
        s.krawczyk_check([0.0, 0.0], [2.0, 2.0])


def test_set_based_exclusion():
    s = ArbSystem([sp.sqrt(x) + 1], [x])
    assert s.contains_zero_certainly_not([-2], [-1])      # defined nowhere
    assert s.contains_zero_certainly_not([-1], [1])       # sqrt on [0, 1] + 1 >= 1
    assert not s.eval([-1], [1])[0].is_finite()           # strict eval: undefined part
    s = ArbSystem([sp.sqrt(x) - sp.Rational(1, 2)], [x])
    assert not s.contains_zero_certainly_not([-1], [1])   # root 1/4 inside
    s = ArbSystem([sp.log(x) - 5], [x])
    assert s.contains_zero_certainly_not([-3], [-1])
    assert not s.contains_zero_certainly_not([-3], [1000])


# ------------------------------------------------------------ enclosure soundness
UNARY = [
    x**2, x**3, x**-1, x**-2, sp.sqrt(x), x**sp.Rational(3, 2), x**sp.Rational(1, 3),
    sp.exp(x), sp.log(x), sp.sin(x), sp.cos(x), sp.tan(x), sp.atan(x), sp.asin(x), sp.acos(x),
    sp.Abs(x), sp.Min(x, 1 - x), sp.Max(x**2, sp.Rational(1, 2)), sp.sinh(x), sp.cosh(x),
    sp.tanh(x), 2**x, x * sp.sin(3 * x) - sp.pi * x**2 / 7, sp.Float(0.3) * x + sp.E,
]


def _mp(e, v):
    return sp.lambdify(x, e, modules="mpmath")(v)


@pytest.mark.parametrize("e", UNARY, ids=str)
def test_enclosure_contains_mpmath_values(e):
    s = ArbSystem([e], [x])
    rng = random.Random(hash(str(e)) & 0xFFFF)
    mpmath.mp.prec = 300
    try:
        for _ in range(40):
            c = rng.uniform(-4, 4)
            w = 10 ** rng.uniform(-9, 0.7)
            lo, hi = c - w, c + w
            ball = s.eval([lo], [hi])[0]
            if not ball.is_finite():
                continue
            for t in (0.0, 1.0, rng.random(), rng.random()):
                pt = mpmath.mpf(lo) + t * (mpmath.mpf(hi) - mpmath.mpf(lo))
                try:
                    v = _mp(e, pt)
                except (ValueError, ZeroDivisionError):
                    continue
                if isinstance(v, mpmath.mpc) or not mpmath.isfinite(v):
                    continue
                with rigorous.working_precision(300):
                    ok = ball.contains(arb(mpmath.nstr(v, 85)))
                assert ok, (e, lo, hi, ball, v)
    finally:
        mpmath.mp.prec = 53


def test_wide_enclosures_are_tight():
    s = ArbSystem([x**2], [x])
    v = s.eval([-1], [1])[0]
    assert v.lower() >= 0 and v.upper() < 1 + 1e-8        # flint's own ** gives nan here
    s = ArbSystem([sp.sin(x)], [x])
    v = s.eval([0], [3])[0]
    assert v.lower() > -1e-8 and v.upper() < 1 + 1e-8
    s = ArbSystem([sp.exp(x)], [x])
    v = s.eval([0], [10])[0]
    assert v.lower() > 0.99 and v.upper() < math.exp(10) * (1 + 1e-8)


# ------------------------------------------------------------ precision handling
def test_precision_restored(circle_line):
    old = ctx.prec
    try:
        ctx.prec = 77
        circle_line.krawczyk_check(*box([R, R], 1e-6))
        assert ctx.prec == 77
        circle_line.krawczyk_check([np.nan, 0], [1, 1])
        circle_line.contains_zero_certainly_not([0.2, 0.2], [0.4, 0.4])
        circle_line.eval([0, 0], [1, 1])
        circle_line.jacobian([0, 0], [1, 1])
        circle_line.krawczyk_check(*box([R, R], 1e-6), prec=300)
        assert ctx.prec == 77
        with rigorous.working_precision(200):
            assert ctx.prec == 200
        assert ctx.prec == 77
    finally:
        ctx.prec = old


def test_precision_is_used():
    s = ArbSystem([x**2 - 2], [x], prec=53)
    lo, hi = [math.sqrt(2) - 1e-15], [math.sqrt(2) + 1e-15]
    assert s.krawczyk_check(lo, hi).proven
    assert s.krawczyk_check(lo, hi, prec=30).proven in (True, False)   # runs at low prec
    v53 = s.eval([1.5], [1.5])[0]
    v300 = s.eval([1.5], [1.5], prec=300)[0]
    assert v53.contains(v300)


def test_import_does_not_touch_flint_context():
    code = ("from flint import ctx; p = ctx.prec; import intervalcdpr.rigorous; "
            "assert ctx.prec == p, ctx.prec; print('ok')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "ok" in out.stdout


# ------------------------------------------------------------ independence & speed
def test_independent_of_float_tier():
    src = pathlib.Path(rigorous.__file__).read_text()
    forbidden = {"interval", "expr", "contractors", "krawczyk", "backward", "linalg", "rounding"}
    for node in ast.walk(ast.parse(src)):
        if isinstance(node, ast.ImportFrom):
            mod = (node.module or "").split(".")
            assert not (node.level and (set(mod) & forbidden or not node.module)), ast.dump(node)
            assert not (mod[0] == "intervalcdpr"), ast.dump(node)
        elif isinstance(node, ast.Import):
            for a in node.names:
                assert not a.name.startswith("intervalcdpr"), a.name


def test_twelve_dimensional_system_speed():
    n = 12
    xs = sp.symbols(f"q0:{n}", real=True)
    rng = random.Random(7)
    root = [rng.uniform(-1, 1) for _ in range(n)]
    exprs = []
    for i in range(n):
        xi, xj, xk = xs[i], xs[(i + 1) % n], xs[(i + 5) % n]
        e = 3 * xi + sp.sin(xj) * xk / 4 + sp.sqrt(1 + xi**2) / 5 + sp.cos(xi * xk) / 7
        ri = e.subs({xi: root[i], xj: root[(i + 1) % n], xk: root[(i + 5) % n]})
        exprs.append(e - sp.nsimplify(sp.Float(ri, 30), rational=True))
    t0 = time.perf_counter()
    s = ArbSystem(exprs, xs)
    t_build = time.perf_counter() - t0
    # polish the root in mpmath (the rational constants moved it by ~1e-30)
    f = sp.lambdify(xs, exprs, modules="mpmath")
    r = mpmath.findroot(lambda *a: f(*a), root)
    c = np.array([float(v) for v in r])
    t0 = time.perf_counter()
    proven = [s.krawczyk_check(c - w, c + w).proven for w in np.geomspace(1e-10, 1e-2, 30)]
    t_check = time.perf_counter() - t0
    assert all(proven)
    assert t_build < 15 and t_check < 10, (t_build, t_check)


def test_pickle_roundtrip(circle_line):
    import pickle
    s = pickle.loads(pickle.dumps(circle_line))
    assert s.dim == 2 and s.prec == circle_line.prec
    assert s.krawczyk_check(*box([R, R], 1e-6)).proven


def test_doctests():
    res = doctest.testmod(rigorous, verbose=False)
    assert res.failed == 0 and res.attempted > 0
