"""Krawczyk test, epsilon-inflation and the arb re-check (:mod:`intervalcdpr.krawczyk`).

* soundness on random boxes (hypothesis) for systems whose real roots are all
  known exactly (mpmath, 300 bits): UNIQUE ⇒ exactly one root in the box and
  it lies in K(X) ⊂ int X; EMPTY ⇒ no root; wherever the verdict is valid,
  every root of the box lies in K(X); batch = box by box;
* completeness near simple roots: small boxes around a root (off-centre,
  hypothesis over sizes and offsets) are UNIQUE;
* boxes with two roots are never UNIQUE; the double root of (x-1)² = 0, y = 0
  is never certified, for any box; a Jacobian that is undefined or singular
  somewhere in the box gives UNKNOWN with ``valid`` False (no exception);
* inflate(): uniqueness box ⊇ existence box ∋ root, exactly one root in the
  uniqueness box, confirmed by ``ArbSystem.krawczyk_check`` (and refused for
  shifted / two-root boxes).
"""
from __future__ import annotations

import os

import mpmath
import numpy as np
import pytest
import sympy as sp
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from intervalcdpr.expr import System
from intervalcdpr.krawczyk import CertifiedRoot, KrawczykResult, Verdict, inflate, krawczyk, newton_polish
from intervalcdpr.rigorous import ArbSystem

x, y = sp.symbols("x y")
INF = np.inf
NEX = int(os.environ.get("NEX", 60))
PROP = settings(max_examples=NEX, deadline=None, database=None, print_blob=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                       HealthCheck.data_too_large])

with mpmath.workprec(300):
    _R2 = mpmath.sqrt(mpmath.mpf(1) / 2)
    _S3 = mpmath.sqrt(3) / 2
    _HALF = mpmath.mpf(1) / 2
    _ONE = mpmath.mpf(1)

# name: (equations, all real roots (exact), domain lo, domain hi)
SYSTEMS = {
    "circle_line": ([x**2 + y**2 - 1, x - y], [(_R2, _R2), (-_R2, -_R2)], (-2, -2), (2, 2)),
    "two_circles": ([x**2 + y**2 - 1, (x - 1)**2 + y**2 - 1], [(_HALF, _S3), (_HALF, -_S3)], (-2, -2), (3, 2)),
    "two_circles_sqrt": ([sp.sqrt(x**2 + y**2) - 1, sp.sqrt((x - 1)**2 + y**2) - 1],
                         [(_HALF, _S3), (_HALF, -_S3)], (-2, -2), (3, 2)),
    "cubic": ([x**3 - 6 * x**2 + 11 * x - 6, y - x**2],
              [(_ONE, _ONE), (2 * _ONE, 4 * _ONE), (3 * _ONE, 9 * _ONE)], (0, -1), (4, 10)),
    "pole": ([1 / x - y, x - y], [(_ONE, _ONE), (-_ONE, -_ONE)], (-2, -2), (2, 2)),
    "double_root": ([(x - 1)**2, y], [(_ONE, 0 * _ONE)], (-1, -1), (3, 1)),
    "sqrt_origin": ([sp.sqrt(x) - y, y - 2 * x], [(0 * _ONE, 0 * _ONE), (_ONE / 4, _HALF)], (-1, -1), (1, 1)),
}
SIMPLE = ["circle_line", "two_circles", "two_circles_sqrt", "cubic", "pole"]
_COMPILED: dict[str, System] = {}
_ARB: dict[str, ArbSystem] = {}


def system(name) -> System:
    if name not in _COMPILED:
        _COMPILED[name] = System(SYSTEMS[name][0], [x, y])
    return _COMPILED[name]


def arb_system(name) -> ArbSystem:
    if name not in _ARB:
        _ARB[name] = ArbSystem(SYSTEMS[name][0], [x, y])
    return _ARB[name]


def in_box(lo, hi, p) -> bool:
    """Exact membership of an mpf point in the closed float box."""
    return all(mpmath.mpf(float(lo[j])) <= p[j] <= mpmath.mpf(float(hi[j])) for j in range(len(p)))


def roots_in(name, lo, hi):
    return [r for r in SYSTEMS[name][1] if in_box(lo, hi, r)]


_scale = st.one_of(st.floats(1e-14, 1e-8), st.floats(1e-8, 1e-4), st.floats(1e-4, 1.0), st.floats(1.0, 3.0))


@st.composite
def any_box(draw, name):
    """Uniform corners in the domain, or a box around a root with independent offsets on each side."""
    _, roots, dlo, dhi = SYSTEMS[name]
    if draw(st.booleans()):
        a = np.array([draw(st.floats(dlo[j], dhi[j])) for j in range(2)])
        b = np.array([draw(st.floats(dlo[j], dhi[j])) for j in range(2)])
        return np.minimum(a, b), np.maximum(a, b)
    r = np.array([float(v) for v in draw(st.sampled_from(roots))])
    left = np.array([draw(_scale) for _ in range(2)])
    right = np.array([draw(_scale) for _ in range(2)])
    shift = draw(st.sampled_from([0.0, 0.0, 1.0, -1.0]))      # sometimes move the box off the root
    off = shift * (left + right) * np.array([draw(st.floats(0.5, 2.0)), draw(st.floats(0.5, 2.0))])
    return r - left + off, r + right + off


def check_result(name, lo, hi, res: KrawczykResult):
    """Soundness of a Krawczyk result against the known roots (rows of a batch)."""
    assert isinstance(res, KrawczykResult)
    assert res.verdict.shape == (len(lo),) and res.valid.dtype == bool
    for b in range(len(lo)):
        inside = roots_in(name, lo[b], hi[b])
        v = Verdict(int(res.verdict[b]))
        if v != Verdict.UNKNOWN:
            assert res.valid[b]
        if v == Verdict.UNIQUE:
            assert len(inside) == 1, (name, lo[b], hi[b], len(inside))
            assert np.all(lo[b] < res.k_lo[b]) and np.all(res.k_hi[b] < hi[b])        # strict interior
        if v == Verdict.EMPTY:
            assert not inside, (name, lo[b], hi[b])
        if res.valid[b]:
            for r in inside:     # every zero of f in X is in K(X)
                assert in_box(res.k_lo[b], res.k_hi[b], r), (name, lo[b], hi[b], res.k_lo[b], res.k_hi[b])


# --------------------------------------------------------------------------
# soundness on random boxes
# --------------------------------------------------------------------------

@pytest.mark.parametrize("name", list(SYSTEMS))
@PROP
@given(data=st.data())
def test_verdicts_sound_on_random_boxes(name, data):
    boxes = data.draw(st.lists(any_box(name), min_size=1, max_size=4), label="boxes")
    lo = np.array([b[0] for b in boxes])
    hi = np.array([b[1] for b in boxes])
    S = system(name)
    res = krawczyk(S, lo, hi)
    check_result(name, lo, hi, res)
    if name == "double_root":
        assert not np.any(res.verdict == Verdict.UNIQUE)
    for b in range(len(lo)):   # batch = box by box
        one = krawczyk(S, lo[b:b + 1], hi[b:b + 1])
        assert one.verdict[0] == res.verdict[b] and one.valid[0] == res.valid[b]
        if res.valid[b]:
            np.testing.assert_array_equal(one.k_lo[0], res.k_lo[b])
            np.testing.assert_array_equal(one.k_hi[0], res.k_hi[b])


@pytest.mark.parametrize("name", list(SYSTEMS))
def test_verdicts_sound_random_sweep(name):
    """One large vectorised batch per system (numpy seed 1): uniform boxes and boxes near roots."""
    _, roots, dlo, dhi = SYSTEMS[name]
    rng = np.random.default_rng(1)
    n = 300
    a, b = rng.uniform(dlo, dhi, (n, 2)), rng.uniform(dlo, dhi, (n, 2))
    r = np.array([[float(v) for v in roots[k]] for k in rng.integers(0, len(roots), n)])
    left, right = 10 ** rng.uniform(-10, 0, (2, n, 2))
    shift = rng.choice([0.0, 0.0, 1.5, -1.5], (n, 1)) * (left + right)
    lo = np.vstack([np.minimum(a, b), r - left + shift])
    hi = np.vstack([np.maximum(a, b), r + right + shift])
    res = krawczyk(system(name), lo, hi)
    check_result(name, lo, hi, res)
    if name in SIMPLE:     # the test is not vacuous: both proofs occur
        assert np.sum(res.verdict == Verdict.UNIQUE) > 20 and np.sum(res.verdict == Verdict.EMPTY) > 20


# --------------------------------------------------------------------------
# completeness near simple roots
# --------------------------------------------------------------------------

@pytest.mark.parametrize("name", SIMPLE)
@settings(max_examples=NEX, deadline=None, database=None, print_blob=True)
@given(data=st.data())
def test_small_boxes_around_simple_roots_are_unique(name, data):
    roots = SYSTEMS[name][1]
    k = data.draw(st.integers(0, len(roots) - 1), label="root")
    r = np.array([float(v) for v in roots[k]])
    small = st.floats(1e-12, 1e-4)
    left = np.array([data.draw(small), data.draw(small)])
    right = np.array([data.draw(small), data.draw(small)])
    # keep the box roughly square and the root well inside (at least 1/8 of the width from each face)
    assume(np.all(np.minimum(left, right) >= np.maximum(left, right) / 7))
    assume(max(left.max(), right.max()) <= 50 * min(left.min(), right.min()))
    lo, hi = (r - left)[None], (r + right)[None]
    res = krawczyk(system(name), lo, hi)
    assert res.valid[0]
    assert res.verdict[0] == Verdict.UNIQUE, (name, lo, hi, res.k_lo, res.k_hi)
    assert roots_in(name, lo[0], hi[0]) == [roots[k]]
    assert in_box(res.k_lo[0], res.k_hi[0], roots[k])


def test_boxes_with_two_roots_are_not_unique():
    cases = [
        ("circle_line", [-1.0, -1.0], [1.0, 1.0]),
        ("circle_line", [-0.8, -0.8], [0.8, 0.8]),
        ("two_circles", [0.4, -0.9], [0.6, 0.9]),
        ("two_circles", [0.0, -1.0], [1.0, 1.0]),
        ("cubic", [0.9, 0.9], [2.1, 4.1]),
        ("cubic", [0.5, 0.0], [3.5, 10.0]),
        ("sqrt_origin", [0.0, 0.0], [0.3, 0.6]),     # sqrt defined on the box (x >= 0), two roots
    ]
    for name, lo, hi in cases:
        lo, hi = np.array([lo]), np.array([hi])
        assert len(roots_in(name, lo[0], hi[0])) >= 2
        res = krawczyk(system(name), lo, hi)
        assert res.verdict[0] != Verdict.UNIQUE, (name, lo, hi)
        assert res.verdict[0] != Verdict.EMPTY
        check_result(name, lo, hi, res)


def test_box_off_a_root_is_empty():
    S = system("circle_line")
    r = float(_R2)
    lo = np.array([[r + 1e-3, r - 1e-3], [3.0, 3.0], [r + 1e-9, r + 1e-9]])
    hi = np.array([[r + 2e-3, r + 1e-3], [3.5, 3.5], [r + 2e-9, r + 2e-9]])
    res = krawczyk(S, lo, hi)
    assert res.verdict.tolist() == [Verdict.EMPTY] * 3
    # a point box at a float near the root is never UNIQUE (int of a point is empty)
    p = np.array([[r, r]])
    assert krawczyk(S, p, p).verdict[0] != Verdict.UNIQUE


# --------------------------------------------------------------------------
# the double root and undefined / singular Jacobians
# --------------------------------------------------------------------------

@settings(max_examples=2 * NEX, deadline=None, database=None, print_blob=True)
@given(st.floats(1e-15, 2.0), st.floats(1e-15, 2.0), st.floats(1e-15, 1.0), st.floats(1e-15, 1.0),
       st.floats(-1.0, 1.0))
def test_double_root_never_certified(left, right, below, above, shift):
    """(x-1)^2 = 0, y = 0: J is singular at the root, so no box is UNIQUE (and none with the root is EMPTY)."""
    S = system("double_root")
    lo = np.array([[1.0 - left + shift * left, -below]])
    hi = np.array([[1.0 + right + shift * left, above]])
    res = krawczyk(S, lo, hi)
    assert res.verdict[0] != Verdict.UNIQUE
    if lo[0, 0] <= 1.0 <= hi[0, 0]:
        assert res.verdict[0] == Verdict.UNKNOWN
    assert not arb_system("double_root").krawczyk_check(lo[0], hi[0]).proven


@pytest.mark.parametrize("dx", [0.0, 1e-12, -1e-9, 1e-6, 1e-3, -0.1])
def test_double_root_not_inflated(dx):
    assert inflate(system("double_root"), np.array([[1.0 + dx, 0.0]]))[0] is None


@pytest.mark.parametrize("eqs, lo, hi", [
    ([sp.sqrt(x) - y, y - 2 * x], [-0.01, -0.01], [0.01, 0.01]),      # sqrt of a box crossing 0
    ([sp.sqrt(x) - y, y - 2 * x], [0.0, -0.01], [0.01, 0.01]),        # sqrt defined, its derivative not
    ([sp.log(x) - y, y], [-0.5, -0.1], [1.5, 0.1]),                   # log of a box crossing 0
    ([1 / x - y, x - y], [-0.5, -1.5], [1.5, 1.5]),                   # pole inside, root (1, 1) too
    ([sp.tan(x) - y, y - 1], [0.5, 0.5], [2.0, 1.5]),                 # tan across pi/2
    ([sp.asin(x) - y, y], [-0.5, -0.1], [1.5, 0.1]),                  # asin beyond its domain
    ([(x - 1)**2, y], [0.5, -0.5], [1.5, 0.5]),                       # singular midpoint Jacobian
    ([x**2 + y**2 - 1, x - y], [-INF, -INF], [INF, INF]),             # unbounded
    ([x**2 + y**2 - 1, x - y], [1.0, 0.0], [0.0, 1.0]),               # empty
    ([x**2 + y**2 - 1, x - y], [np.nan, 0.0], [1.0, 1.0]),            # NaN
])
def test_undefined_or_singular_gives_unknown(eqs, lo, hi):
    S = System(eqs, [x, y])
    res = krawczyk(S, np.array([lo]), np.array([hi]))
    assert res.verdict[0] == Verdict.UNKNOWN
    assert not res.valid[0]


def test_partly_undefined_box_with_bounded_jacobian_is_not_certified():
    """x^(3/2) + x + 1e-3 = 0 has no real root (x^(3/2) needs x >= 0, and then f > 0).

    On X = [-2e-3, 2e-3] the Jacobian 1.5 sqrt(x) + 1 stays bounded and f(mid X) = 1e-3 is
    defined, so the float Krawczyk operator falls inside X; only the "f defined on the whole
    box" check stands between this box and a false UNIQUE.
    """
    eqs = [x**sp.Rational(3, 2) + x + sp.Rational(1, 1000), y]
    S = System(eqs, [x, y])
    lo, hi = np.array([[-2e-3, -1.0]]), np.array([[2e-3, 1.0]])
    res = krawczyk(S, lo, hi)
    assert not res.valid[0] and res.verdict[0] == Verdict.UNKNOWN
    assert not ArbSystem(eqs, [x, y]).krawczyk_check(lo[0], hi[0]).proven
    # on the defined part [0, 2e-3] the same test proves that there is no root
    res = krawczyk(S, np.array([[0.0, -1.0]]), hi)
    assert res.valid[0] and res.verdict[0] == Verdict.EMPTY


def test_uniqueness_needs_strict_interior():
    """K(X) ⊂ int X, strictly: a box that is a point in one coordinate is never UNIQUE (STYLE.md)."""
    S = System([x - 1, y - sp.Rational(1, 3)], [x, y])
    res = krawczyk(S, np.array([[1.0, -1.0], [1.0 - 1e-9, -1.0]]), np.array([[1.0, 1.0], [1.0 + 1e-9, 1.0]]))
    assert res.verdict.tolist() == [Verdict.UNKNOWN, Verdict.UNIQUE]
    assert res.valid.tolist() == [True, True]
    assert res.k_lo[0, 0] <= 1.0 <= res.k_hi[0, 0]


def test_defined_part_of_sqrt_system_certifies():
    """The same sqrt system certifies its root (1/4, 1/2), away from x = 0."""
    S = system("sqrt_origin")
    lo, hi = np.array([[0.25 - 1e-3, 0.5 - 1e-3]]), np.array([[0.25 + 2e-3, 0.5 + 1e-3]])
    res = krawczyk(S, lo, hi)
    assert res.verdict[0] == Verdict.UNIQUE
    assert arb_system("sqrt_origin").krawczyk_check(lo[0], hi[0]).proven
    assert inflate(S, np.array([[0.0, 0.0]]))[0] is None         # the root at the end of the domain


def test_non_square_system_raises():
    S = System([x**2 + y**2 - 1], [x, y])
    with pytest.raises(ValueError):
        krawczyk(S, np.zeros((1, 2)), np.ones((1, 2)))


# --------------------------------------------------------------------------
# inflation and the arb re-check
# --------------------------------------------------------------------------

def _check_certificate(name, cr: CertifiedRoot):
    ulo, uhi, elo, ehi = cr.unique_lo, cr.unique_hi, cr.exist_lo, cr.exist_hi
    assert np.all(ulo <= elo) and np.all(ehi <= uhi), (ulo, elo, ehi, uhi)        # unique ⊇ exist
    assert np.all(elo <= ehi)
    inside_u = roots_in(name, ulo, uhi)
    assert len(inside_u) == 1, (name, ulo, uhi)
    assert in_box(elo, ehi, inside_u[0])
    res = krawczyk(system(name), ulo[None], uhi[None])
    assert res.verdict[0] == Verdict.UNIQUE
    proof = arb_system(name).krawczyk_check(ulo, uhi)
    assert proof.proven, proof.reason
    assert in_box(proof.k_lo, proof.k_hi, inside_u[0])
    return inside_u[0]


@pytest.mark.parametrize("name", SIMPLE)
@settings(max_examples=max(NEX // 3, 10), deadline=None, database=None, print_blob=True)
@given(data=st.data())
def test_inflate_certifies_roots_and_arb_agrees(name, data):
    roots = SYSTEMS[name][1]
    k = data.draw(st.integers(0, len(roots) - 1), label="root")
    r = np.array([float(v) for v in roots[k]])
    eps = np.array([data.draw(st.one_of(st.just(0.0), st.floats(-1e-6, 1e-6))) for _ in range(2)])
    cr = inflate(system(name), (r + eps)[None])[0]
    assert cr is not None
    assert _check_certificate(name, cr) is roots[k]
    # maximal inflation: the uniqueness box is far larger than the starting radius
    assert np.min(cr.unique_hi - cr.unique_lo) > 1e-4


def test_inflate_batch_and_far_points():
    """Several points in one call; any certificate returned is valid, whatever the starting point."""
    name = "cubic"
    pts = np.array([[1.0, 1.0], [2.0, 4.0], [3.0, 9.0], [2.0000001, 4.0000003], [5.0, 5.0], [1.5, 2.25],
                    [0.0, 0.0]])
    out = inflate(system(name), pts)
    assert len(out) == len(pts)
    got = [None if cr is None else _check_certificate(name, cr) for cr in out]
    assert got[:4] == [SYSTEMS[name][1][0], SYSTEMS[name][1][1], SYSTEMS[name][1][2], SYSTEMS[name][1][1]]


def test_arb_rejects_wrong_certificates():
    name = "circle_line"
    r = float(_R2)
    cr = inflate(system(name), np.array([[r, r]]))[0]
    _check_certificate(name, cr)
    A = arb_system(name)
    w = cr.unique_hi - cr.unique_lo
    for shift in (1.5 * w, np.array([1.5 * w[0], 0.0]), np.array([0.0, 1.5 * w[1]])):   # moved off the root
        lo, hi = cr.unique_lo + shift, cr.unique_hi + shift
        assert not roots_in(name, lo, hi)
        assert not A.krawczyk_check(lo, hi).proven
        assert krawczyk(system(name), lo[None], hi[None]).verdict[0] != Verdict.UNIQUE
    # the existence box may or may not pass on its own; if arb proves it, it holds the root
    p = A.krawczyk_check(cr.exist_lo, cr.exist_hi)
    if p.proven:
        assert roots_in(name, cr.exist_lo, cr.exist_hi)
    # a box holding both roots, and a box slightly too small on one side (the root just outside)
    assert not A.krawczyk_check(np.array([-1.0, -1.0]), np.array([1.0, 1.0])).proven
    lo = np.array([r + 1e-12, r - 1e-6])
    hi = np.array([r + 1e-6, r + 1e-6])
    assert not roots_in(name, lo, hi)
    assert not A.krawczyk_check(lo, hi).proven
    assert krawczyk(system(name), lo[None], hi[None]).verdict[0] != Verdict.UNIQUE


def test_newton_polish():
    S = system("circle_line")
    p = newton_polish(S, np.array([0.6, 0.8]))
    assert p is not None and np.all(np.abs(p - float(_R2)) < 1e-15)
    assert newton_polish(system("sqrt_origin"), np.array([-1.0, 0.5])) is None     # sqrt(-1): nan
