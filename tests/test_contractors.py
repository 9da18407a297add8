"""Contractors (:mod:`intervalcdpr.contractors`).

For every contractor C (HC4-revise, HC4, 3B, CID, Newton, Krawczyk, the
polytope hull of the corner linearization, ``&``, ``|``, Fixpoint) and every test system with a known solution set (circle ∩ line, two
circles, the same with square roots, a cubic with three roots, a pole
(1/x = x), a double root, the unit disc x² + y² <= 1, an annulus, a segment),
on random batches of boxes (hypothesis):

* the result is a batch of the same shape, free of NaN, each row a subset of
  its input row or the canonical empty row; the input arrays are not modified;
* every exact solution (mpmath, 300 bits) of the input box is in the output
  box; for the inequality systems, every sampled point of the box satisfying
  the constraints exactly (rational arithmetic) is kept;
* the batch result equals the box-by-box result, bit for bit.

Then specific refutations and contractions (HC4 refutes boxes away from the
circle, 3B refutes what one HC4-revise cannot, Newton/Krawczyk shrink a box
around a root to a few ulps), the wake-up discipline of HC4 (instrumented
revisers), and regressions (Newton across a pole, integer input arrays).
"""
from __future__ import annotations

import os
from fractions import Fraction

import mpmath
import numpy as np
import pytest
import sympy as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from intervalcdpr import contractors as contractors_module
from intervalcdpr import polytope
from intervalcdpr.contractors import (Contractor, Ctc3B, CtcCID, CtcCompo, CtcFixPoint, CtcFwdBwd, CtcHC4, CtcKrawczyk,
                                      CtcNewton, CtcQuadraticKrawczyk, CtcUnion, empty_rows, revise)
from intervalcdpr.expr import System
from intervalcdpr.polytope import CtcPolytopeHull

x, y = sp.symbols("x y")
INF = np.inf
NEX = int(os.environ.get("NEX", 25))
PROP = settings(max_examples=NEX, deadline=None, database=None, print_blob=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                       HealthCheck.data_too_large])

with mpmath.workprec(300):
    _R2 = mpmath.sqrt(mpmath.mpf(1) / 2)
    _S3 = mpmath.sqrt(3) / 2
    _HALF = mpmath.mpf(1) / 2

# name: (equations, inequalities, exact real roots (all of them), domain lo, domain hi, membership test)
# membership(xf, yf) decides exactly (Fractions) whether a float point satisfies the constraints.
SYSTEMS = {
    "circle_line": ([x**2 + y**2 - 1, x - y], [], [(_R2, _R2), (-_R2, -_R2)], (-2, -2), (2, 2)),
    "two_circles": ([x**2 + y**2 - 1, (x - 1)**2 + y**2 - 1], [], [(_HALF, _S3), (_HALF, -_S3)], (-2, -2), (3, 2)),
    "two_circles_sqrt": ([sp.sqrt(x**2 + y**2) - 1, sp.sqrt((x - 1)**2 + y**2) - 1], [],
                         [(_HALF, _S3), (_HALF, -_S3)], (-2, -2), (3, 2)),
    "cubic": ([x**3 - 6 * x**2 + 11 * x - 6, y - x**2], [],
              [(mpmath.mpf(1), mpmath.mpf(1)), (mpmath.mpf(2), mpmath.mpf(4)), (mpmath.mpf(3), mpmath.mpf(9))],
              (0, -1), (4, 10)),
    "pole": ([1 / x - y, x - y], [], [(mpmath.mpf(1), mpmath.mpf(1)), (mpmath.mpf(-1), mpmath.mpf(-1))],
             (-2, -2), (2, 2)),
    "double_root": ([(x - 1)**2, y], [], [(mpmath.mpf(1), mpmath.mpf(0))], (-1, -1), (3, 1)),
    # f is not C¹ on boxes crossing x = ±2 (poles) or x = y (end of the domain of (x - y)^(3/2), where J is finite)
    "poles_1d": ([1 / (x - 2) + 1 / (x + 2) - 1], [], [(1 - mpmath.sqrt(5),), (1 + mpmath.sqrt(5),)], (-6,), (6,)),
    "three_halves": ([(x - y)**sp.Rational(3, 2) - 1, x + y], [], [(_HALF, -_HALF)], (-2, -2), (2, 2)),
}


def _disc(a, b):
    return a * a + b * b <= 1


INEQ_SYSTEMS = {
    # inequalities: g <= 0 and (expr, lo, hi) triples
    "disc": ([], [x**2 + y**2 - 1], _disc),
    "annulus": ([], [(x**2 + y**2, 0.25, 1.0)], lambda a, b: Fraction(1, 4) <= a * a + b * b <= 1),
    "segment": ([x - y], [x**2 + y**2 - 1], lambda a, b: a == b and _disc(a, b)),
    "disc_halfplane": ([], [x**2 + y**2 - 1, y - x + sp.Rational(1, 2)],
                       lambda a, b: _disc(a, b) and b - a + Fraction(1, 2) <= 0),
}
_COMPILED: dict[str, System] = {}


def system(name) -> System:
    if name not in _COMPILED:
        if name in SYSTEMS:
            eqs, ineqs = SYSTEMS[name][:2]
        else:
            eqs, ineqs = INEQ_SYSTEMS[name][:2]
        d = len(SYSTEMS[name][3]) if name in SYSTEMS else 2
        _COMPILED[name] = System(eqs, [x, y][:d], inequalities=ineqs)
    return _COMPILED[name]


def contractors(S: System) -> dict[str, Contractor]:
    """Every contractor family and combinator on a system."""
    k = len(S.constraints)
    fb = [CtcFwdBwd(S, i) for i in range(k)]
    out = {
        "fwdbwd0": fb[0],
        "fwdbwd_seq": CtcCompo(fb),
        "hc4": CtcHC4(S),
        "hc4_ratio0": CtcHC4(S, ratio=0.0),
        "hc4_first": CtcHC4(S, constraints=[0]),
        "3b_hc4": Ctc3B(CtcHC4(S), S.nvars, delta=0.05),
        "3b_fwdbwd_x": Ctc3B(fb[0], S.nvars, variables=[0], delta=0.05),
        "fix_3b": CtcFixPoint(Ctc3B(CtcCompo(fb), S.nvars), ratio=0.1, max_iter=2),
        "union_fb": CtcUnion(fb) if k > 1 else fb[0] | CtcHC4(S),
        "cid_hc4": CtcCID(CtcHC4(S, max_passes=2), S, slices=3, variables=2),
        "cid_fb": CtcCID(fb[0], S, slices=4),
        "cid_hc4_gain": CtcCID(CtcHC4(S, max_passes=2), S, slices=3, variables=2, gain=0.3),
        # the same properties for both HC4 kernels (the default "compiled" above, where the system's
        # operations are compiled: tests/test_compiled.py checks they give the same floats)
        "hc4_numpy": CtcHC4(S, kernel="numpy"),
        "hc4_ratio0_numpy": CtcHC4(S, ratio=0.0, kernel="numpy"),
        "cid_hc4_numpy": CtcCID(CtcHC4(S, max_passes=2, kernel="numpy"), S, slices=3, variables=2),
    }
    if S.is_square:
        out.update({
            "newton": CtcNewton(S),
            "krawczyk": CtcKrawczyk(S),
            "hc4_and_newton": CtcHC4(S) & CtcNewton(S),
            "newton_or_krawczyk": CtcNewton(S) | CtcKrawczyk(S),
            "fix_hc4_newton": CtcFixPoint(CtcHC4(S) & CtcNewton(S)),
            "fix_krawczyk": CtcFixPoint(CtcKrawczyk(S), ratio=0.0, max_iter=10),
            "3b_newton": Ctc3B(CtcNewton(S), S.nvars, delta=0.1),
            "polytope": CtcPolytopeHull(S),
            "polytope_x": CtcPolytopeHull(S, variables=[0], iterations=3),
            "hc4_and_polytope": CtcHC4(S, max_passes=2) & CtcPolytopeHull(S),
        })
        try:
            out["quadratic_krawczyk"] = CtcQuadraticKrawczyk(S)
            out["hc4_and_quadratic_krawczyk"] = CtcHC4(S, max_passes=2) & CtcQuadraticKrawczyk(S, max_width=1.0)
        except ValueError:        # not a quadratic system
            pass
    return out


_CTCS: dict[str, dict[str, Contractor]] = {}


def ctcs(name):
    if name not in _CTCS:
        _CTCS[name] = contractors(system(name))
    return _CTCS[name]


# --------------------------------------------------------------------------
# boxes
# --------------------------------------------------------------------------

_scale = st.one_of(st.floats(1e-13, 1e-6), st.floats(1e-6, 1e-2), st.floats(1e-2, 2.0))


@st.composite
def box_in(draw, dlo, dhi, roots):
    """A box in the domain: random, around a root (off-centre), with a face on the float of a root, or empty."""
    d = len(dlo)
    kind = draw(st.sampled_from(["random", "random", "root", "root", "face", "empty"]))
    if kind == "empty":
        return np.full(d, INF), np.full(d, -INF)
    if kind == "random" or not roots:
        a = np.array([draw(st.floats(dlo[j], dhi[j])) for j in range(d)])
        b = np.array([draw(st.floats(dlo[j], dhi[j])) for j in range(d)])
        return np.minimum(a, b), np.maximum(a, b)
    r = np.array([float(v) for v in draw(st.sampled_from(roots))])
    left = np.array([draw(_scale) for _ in range(d)])
    right = np.array([draw(_scale) for _ in range(d)])
    if kind == "face":
        side = draw(st.integers(0, 2 * d - 1))
        (left if side < d else right)[side % d] = 0.0
    return r - left, r + right


def batch_of(dlo, dhi, roots):
    return st.lists(box_in(dlo, dhi, roots), min_size=1, max_size=3).map(
        lambda bs: (np.array([b[0] for b in bs]), np.array([b[1] for b in bs])))


# --------------------------------------------------------------------------
# checks
# --------------------------------------------------------------------------

def _in_box(lo, hi, p) -> bool:
    """Exact: is the point p (mpf or Fraction coordinates) in the closed box?"""
    return all(mpmath.mpf(lo[j]) <= p[j] <= mpmath.mpf(hi[j]) if isinstance(p[j], mpmath.mpf)
               else Fraction(lo[j]) <= p[j] <= Fraction(hi[j]) for j in range(len(p)))


def check_contractor(C, lo, hi, points):
    """The contractor properties on a batch; ``points[b]`` are exact solutions in (or near) box b."""
    lo0, hi0 = lo.copy(), hi.copy()
    nlo, nhi = C.contract(lo, hi)
    np.testing.assert_array_equal(lo, lo0)          # the input is not modified
    np.testing.assert_array_equal(hi, hi0)
    assert nlo.shape == lo.shape and nhi.shape == hi.shape
    assert nlo.dtype == np.float64 and nhi.dtype == np.float64
    assert not (np.isnan(nlo).any() or np.isnan(nhi).any())
    emp = empty_rows(nlo, nhi)
    # empty rows are canonical, the others are subsets of the input
    assert np.all(nlo[emp] == INF) and np.all(nhi[emp] == -INF)
    assert np.all(empty_rows(lo, hi) <= emp)       # an empty input stays empty
    assert np.all((nlo[~emp] >= lo[~emp]) & (nhi[~emp] <= hi[~emp]) & (nlo[~emp] <= nhi[~emp]))
    # no solution is lost
    for b in range(len(lo)):
        for p in points[b]:
            if _in_box(lo[b], hi[b], p):
                assert _in_box(nlo[b], nhi[b], p), (C, lo[b], hi[b], [str(v) for v in p], nlo[b], nhi[b])
    # batch == box by box
    for b in range(len(lo)):
        slo, shi = C.contract(lo[b:b + 1].copy(), hi[b:b + 1].copy())
        np.testing.assert_array_equal(slo[0], nlo[b], err_msg=f"{C!r} row {b}")
        np.testing.assert_array_equal(shi[0], nhi[b], err_msg=f"{C!r} row {b}")
    return nlo, nhi


@pytest.mark.parametrize("name", list(SYSTEMS))
@PROP
@given(data=st.data())
def test_contractors_keep_roots_on_random_boxes(name, data):
    eqs, ineqs, roots, dlo, dhi = SYSTEMS[name]
    lo, hi = data.draw(batch_of(dlo, dhi, roots), label="batch")
    cname = data.draw(st.sampled_from(sorted(ctcs(name))), label="contractor")
    check_contractor(ctcs(name)[cname], lo, hi, [roots] * len(lo))


def _float_bracket(v):
    """Floats lo <= v <= hi around an mpf."""
    f = float(v)
    lo = f if mpmath.mpf(f) <= v else float(np.nextafter(f, -INF))
    hi = f if mpmath.mpf(f) >= v else float(np.nextafter(f, INF))
    return lo, hi


def _sweep_boxes(rng, dlo, dhi, roots, n):
    """n boxes: half with uniform corners in the domain, half around a root (log-uniform offsets)."""
    d = len(dlo)
    dlo, dhi = np.array(dlo, float), np.array(dhi, float)
    a, b = rng.uniform(dlo, dhi, (n // 2, d)), rng.uniform(dlo, dhi, (n // 2, d))
    r = np.array([[float(v) for v in roots[k]] for k in rng.integers(0, len(roots), n - n // 2)])
    left, right = 10 ** rng.uniform(-12, 0.5, (2, n - n // 2, d))
    return np.vstack([np.minimum(a, b), r - left]), np.vstack([np.maximum(a, b), r + right])


@pytest.mark.parametrize("name", list(SYSTEMS))
def test_contractors_keep_roots_random_sweep(name):
    """All contractors on one large random batch per system (vectorised, numpy seed 0)."""
    eqs, ineqs, roots, dlo, dhi = SYSTEMS[name]
    lo, hi = _sweep_boxes(np.random.default_rng(0), dlo, dhi, roots, 300)
    brackets = [np.array([_float_bracket(v) for v in r]) for r in roots]     # (d, 2) per root
    for cname, C in ctcs(name).items():
        nlo, nhi = C.contract(lo, hi)
        emp = empty_rows(nlo, nhi)
        assert np.all(nlo[emp] == INF) and np.all(nhi[emp] == -INF), cname
        assert np.all((nlo[~emp] >= lo[~emp]) & (nhi[~emp] <= hi[~emp])), cname
        for br in brackets:
            surely_in = np.all((lo <= br[:, 0]) & (br[:, 1] <= hi), axis=1)
            surely_out = np.any((br[:, 1] < nlo) | (br[:, 0] > nhi), axis=1)
            lost = np.flatnonzero(surely_in & surely_out)
            assert lost.size == 0, (name, cname, br[:, 0], lo[lost[:3]], hi[lost[:3]], nlo[lost[:3]], nhi[lost[:3]])


def _feasible_samples(name, lo, hi, rng, k=24):
    """Float points of the box (corners, random points, points on x = y) that satisfy the constraints exactly."""
    ok = INEQ_SYSTEMS[name][2]
    out = []
    if lo[0] > hi[0]:
        return out
    ts = [np.array([0.0, 0.0]), np.array([1.0, 1.0]), np.array([0.0, 1.0]), np.array([1.0, 0.0])]
    ts += [rng.random(2) for _ in range(k)]
    cand = [np.clip(lo + t * (hi - lo), lo, hi) for t in ts]
    # points of the diagonal inside the box (for the segment)
    a, b = max(lo[0], lo[1]), min(hi[0], hi[1])
    if a <= b:
        cand += [np.array([v, v]) for v in np.linspace(a, b, 5)]
    for p in cand:
        f = (Fraction(float(p[0])), Fraction(float(p[1])))
        if ok(*f):
            out.append(f)
    return out


@pytest.mark.parametrize("name", list(INEQ_SYSTEMS))
@PROP
@given(data=st.data())
def test_contractors_keep_feasible_points_of_inequalities(name, data):
    lo, hi = data.draw(batch_of((-2, -2), (2, 2), [(_R2, _R2), (mpmath.mpf(1), mpmath.mpf(0)),
                                                   (mpmath.mpf(0), -mpmath.mpf(_HALF))]), label="batch")
    cname = data.draw(st.sampled_from(sorted(ctcs(name))), label="contractor")
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1), label="seed"))
    pts = [_feasible_samples(name, lo[b], hi[b], rng) for b in range(len(lo))]
    check_contractor(ctcs(name)[cname], lo, hi, pts)


@PROP
@given(batch_of((-2, -2), (3, 2), [(_HALF, _S3), (_R2, _R2)]),
       st.sampled_from(["circle_line", "two_circles", "cubic", "two_circles_sqrt"]))
def test_hc4_full_fixpoint_at_least_as_tight(batch, name):
    """ratio = 0 (full fixpoint) gives a subset of ratio = 0.1, which gives a subset of one sweep."""
    lo, hi = batch
    S = system(name)
    l0, h0 = CtcHC4(S, ratio=0.0, max_passes=200).contract(lo, hi)
    l1, h1 = CtcHC4(S, ratio=0.1).contract(lo, hi)
    ls, hs = CtcCompo([CtcFwdBwd(S, i) for i in range(len(S.constraints))]).contract(lo, hi)
    for (alo, ahi), (blo, bhi) in (((l0, h0), (l1, h1)), ((l1, h1), (ls, hs))):
        e = empty_rows(alo, ahi)
        assert np.all(e | np.all((alo >= blo) & (ahi <= bhi), axis=1))
    # and the full fixpoint is a fixpoint: one more sweep changes nothing
    again = CtcCompo([CtcFwdBwd(S, i) for i in range(len(S.constraints))]).contract(l0, h0)
    live = ~empty_rows(l0, h0)
    assert not empty_rows(*again)[live].any()
    w0 = (h0 - l0)[live]
    w1 = (again[1] - again[0])[live]
    # another sweep only shaves rounding noise off a full fixpoint
    rel = np.where(w0 > 0, (w0 - w1) / np.where(w0 > 0, w0, 1.0), 0.0)
    assert np.all(rel <= 1e-6), rel


# --------------------------------------------------------------------------
# refutations and contractions on specific boxes
# --------------------------------------------------------------------------

def test_hc4_refutes_boxes_away_from_the_circle():
    S = system("circle_line")
    lo = np.array([[3.0, 3.0], [0.2, 0.2], [0.8, -0.6], [-0.1, -0.1], [0.6, 0.6], [-3.0, 0.5]])
    hi = np.array([[4.0, 4.0], [0.3, 0.3], [0.9, -0.4], [0.1, 0.1], [0.7, 0.7], [-2.0, 0.6]])
    nlo, nhi = CtcHC4(S).contract(lo, hi)
    assert empty_rows(nlo, nhi).all()
    # one revise of the circle alone refutes the boxes off the circle
    nlo, nhi = CtcFwdBwd(S, 0).contract(lo, hi)
    assert empty_rows(nlo, nhi).tolist() == [True, True, False, True, True, True]


def test_hc4_contracts_unbounded_box_to_the_circle_hull():
    S = system("circle_line")
    lo, hi = np.array([[-INF, -INF]]), np.array([[INF, INF]])
    nlo, nhi = CtcHC4(S).contract(lo, hi)
    assert np.all(nlo <= -_R2) and np.all(nhi >= _R2)
    assert np.all(nlo >= -1.0 - 1e-12) and np.all(nhi <= 1.0 + 1e-12)
    # Newton and Krawczyk leave unbounded boxes alone (no exception)
    for C in (CtcNewton(S), CtcKrawczyk(S)):
        l2, h2 = C.contract(lo, hi)
        np.testing.assert_array_equal(l2, lo)
        np.testing.assert_array_equal(h2, hi)


def test_hc4_refutes_inequality_box_outside_disc():
    S = system("disc")
    lo = np.array([[0.8, 0.8], [-2.0, -2.0], [-0.5, -0.5]])
    hi = np.array([[1.0, 1.0], [-1.5, 2.0], [0.5, 0.5]])
    nlo, nhi = CtcHC4(S).contract(lo, hi)
    assert empty_rows(nlo, nhi).tolist() == [True, True, False]
    np.testing.assert_array_equal(nlo[2], lo[2])      # inside the disc: nothing to remove
    # x in [-2, 2], y in [0.6, 0.8]: the disc leaves |x| <= sqrt(1 - 0.36) = 0.8
    l2, h2 = CtcHC4(S).contract(np.array([[-2.0, 0.6]]), np.array([[2.0, 0.8]]))
    assert l2[0, 0] == pytest.approx(-0.8) and h2[0, 0] == pytest.approx(0.8)
    assert l2[0, 0] <= -0.8 and h2[0, 0] >= 0.8


def test_annulus_hole_is_not_removed_from_the_hull():
    """HC4 on 1/4 <= x^2 + y^2 <= 1 with a box crossing the hole keeps the hull (sound, not tighter)."""
    S = system("annulus")
    nlo, nhi = CtcHC4(S).contract(np.array([[-0.3, -0.1]]), np.array([[0.3, 0.1]]))
    assert empty_rows(nlo, nhi).all()            # the box lies in the hole: radius^2 <= 0.1
    nlo, nhi = CtcHC4(S).contract(np.array([[-2.0, -0.1]]), np.array([[2.0, 0.1]]))
    assert nlo[0, 0] == pytest.approx(-1.0) and nhi[0, 0] == pytest.approx(1.0)


_X_X2 = System([x - x**2 - sp.Rational(3, 10)], [x])   # max of x - x^2 is 1/4 < 3/10: no solution


def test_3b_refutes_what_one_revise_cannot():
    fb = CtcFwdBwd(_X_X2, 0)
    lo, hi = np.array([[0.4]]), np.array([[0.7]])
    l1, h1 = fb.contract(lo, hi)
    assert not empty_rows(l1, h1).any()           # one HC4-revise: [0.46, 0.632...]
    l3, h3 = Ctc3B(fb, 1).contract(lo, hi)
    assert empty_rows(l3, h3).all()
    # on [0, 1] shaving contracts more than the revise alone
    l1, h1 = fb.contract(np.array([[0.0]]), np.array([[1.0]]))
    l3, h3 = Ctc3B(fb, 1).contract(np.array([[0.0]]), np.array([[1.0]]))
    assert l3[0, 0] > l1[0, 0] + 0.05 and h3[0, 0] < h1[0, 0] - 0.05
    # and the full propagation refutes [0, 1]
    assert empty_rows(*CtcHC4(_X_X2, ratio=0.0).contract(np.array([[0.0]]), np.array([[1.0]]))).all()


def test_cid_refutes_and_contracts_what_its_sub_contractor_cannot():
    fb = CtcFwdBwd(_X_X2, 0)
    lo, hi = np.array([[0.4], [0.0]]), np.array([[0.7], [1.0]])
    l1, h1 = fb.contract(lo, hi)
    assert not empty_rows(l1, h1).any()
    lc, hc = CtcCID(fb, _X_X2, slices=3).contract(lo, hi)
    assert empty_rows(lc[:1], hc[:1]).all()              # every slice of [0.4, 0.7] refuted
    assert lc[1, 0] > l1[1, 0] + 0.1                     # [0, 1]: hull of three revised slices
    assert np.isposinf(lc[0, 0]) and np.isneginf(hc[0, 0])
    # circle and diagonal: one HC4 sweep stops at [-1, 1]^2, the slices' hull is tighter and
    # still holds both roots ±(1/√2, 1/√2)
    S = system("circle_line")
    sub = CtcHC4(S, max_passes=1)
    box = np.array([[-2.0, -2.0]]), np.array([[2.0, 2.0]])
    l1, h1 = sub.contract(*box)
    lc, hc = CtcCID(sub, S, slices=4, variables=2).contract(*box)
    assert np.all(hc - lc < h1 - l1 - 0.2)
    r = 1 / np.sqrt(2)
    assert np.all(lc <= -r) and np.all(r <= hc)


def test_cid_gain_slices_the_next_variable_only_where_the_last_one_paid():
    """With ``gain`` CID stops on a box once a variable's slices shrank it by less than that: the
    result lies between the full CID's and the input, holds the roots, and on circle-line (where
    the first slicing pays) equals the full CID; with an unreachable gain it is CID on one variable."""
    S = system("circle_line")
    sub = CtcHC4(S, max_passes=1)
    rng = np.random.default_rng(7)
    c = rng.uniform(-1.5, 1.5, (200, 2))
    w = rng.uniform(0.05, 2.0, (200, 2))
    lo, hi = c - w, c + w
    full = CtcCID(sub, S, slices=3, variables=2).contract(lo, hi)
    one = CtcCID(sub, S, slices=3, variables=1).contract(lo, hi)
    for gain in (0.01, 0.3, 0.9):
        alo, ahi = CtcCID(sub, S, slices=3, variables=2, gain=gain).contract(lo, hi)
        live = ~empty_rows(alo, ahi)
        # full ⊆ adaptive ⊆ one variable ⊆ input (each CID step only narrows the same box)
        assert np.all(empty_rows(*full)[~live])
        assert np.all((alo[live] <= full[0][live]) | empty_rows(*full)[live][:, None])
        assert np.all((ahi[live] >= full[1][live]) | empty_rows(*full)[live][:, None])
        ok1 = ~empty_rows(*one)
        assert np.all(alo[ok1 & live] >= one[0][ok1 & live]) and np.all(ahi[ok1 & live] <= one[1][ok1 & live])
        r = 1 / np.sqrt(2)
        for root in (np.array([r, r]), np.array([-r, -r])):
            holds = np.all((lo <= root) & (root <= hi), axis=1)
            assert np.all((alo[holds] <= root) & (root <= ahi[holds]))
    big = np.array([[-2.0, -2.0]]), np.array([[2.0, 2.0]])
    np.testing.assert_array_equal(CtcCID(sub, S, slices=4, variables=2, gain=0.01).contract(*big),
                                  CtcCID(sub, S, slices=4, variables=2).contract(*big))
    np.testing.assert_array_equal(CtcCID(sub, S, slices=3, variables=2, gain=1.0).contract(lo, hi), one)
    with pytest.raises(ValueError):
        CtcCID(sub, S, gain=-0.1)


def test_cid_does_not_slice_unbounded_variables():
    S = system("circle_line")
    sub = CtcFwdBwd(S, 1)                                # x - y = 0 alone: nothing to refute
    lo, hi = np.array([[-np.inf, 0.0]]), np.array([[np.inf, 1.0]])
    lc, hc = CtcCID(sub, S, slices=3, variables=2).contract(lo, hi)
    assert not empty_rows(lc, hc).any()
    # y sliced, x (infinite width) not: the hull is [0, 1]^2 up to outward rounding
    np.testing.assert_allclose(np.vstack([lc, hc]), np.array([[0.0, 0.0], [1.0, 1.0]]), atol=1e-12)
    assert lc[0, 1] == 0.0 and hc[0, 1] == 1.0
    with pytest.raises(ValueError):
        CtcCID(sub, S, slices=1)


def test_3b_skips_narrow_and_unlisted_variables():
    S = system("circle_line")
    lo, hi = np.array([[0.0, 0.0]]), np.array([[1.0, 1.0]])
    sub = CtcFwdBwd(S, 0)
    l_all, h_all = Ctc3B(sub, 2, delta=0.05).contract(lo, hi)
    lx, hx = Ctc3B(sub, 2, variables=[0], delta=0.05).contract(lo, hi)
    assert lx[0, 1] == 0.0 and hx[0, 1] == 1.0     # y untouched
    assert lx[0, 0] == l_all[0, 0]
    ln, hn = Ctc3B(sub, 2, min_width=2.0).contract(lo, hi)
    np.testing.assert_array_equal(ln, lo)
    np.testing.assert_array_equal(hn, hi)


@pytest.mark.parametrize("name", ["circle_line", "two_circles", "two_circles_sqrt", "cubic", "pole"])
def test_newton_and_krawczyk_converge_to_root_boxes(name):
    """From a box of width 0.02 around each root, the fixpoint is a box of a few ulps holding the root."""
    S = system(name)
    roots = SYSTEMS[name][2]
    c = np.array([[float(v) for v in r] for r in roots])
    lo, hi = c - np.array([0.004, 0.006]), c + np.array([0.007, 0.005])
    for C in (CtcFixPoint(CtcNewton(S), ratio=0.0, max_iter=30), CtcFixPoint(CtcKrawczyk(S), ratio=0.0, max_iter=30),
              CtcFixPoint(CtcHC4(S) & CtcNewton(S), ratio=0.0, max_iter=30)):
        nlo, nhi = C.contract(lo, hi)
        assert not empty_rows(nlo, nhi).any()
        for b, r in enumerate(roots):
            assert _in_box(nlo[b], nhi[b], r)
        assert np.all(nhi - nlo <= 1e-13 * (1 + np.abs(c))), (C, nhi - nlo)


def test_newton_and_krawczyk_refute_small_boxes_near_roots():
    S = system("circle_line")
    r = float(_R2)
    lo = np.array([[r + 1e-3, r - 1e-3], [-r - 2e-3, -r + 1e-3]])
    hi = np.array([[r + 2e-3, r + 1e-3], [-r - 1e-3, -r + 2e-3]])
    for C in (CtcNewton(S), CtcKrawczyk(S)):
        assert empty_rows(*C.contract(lo, hi)).all(), C


def test_quadratic_krawczyk_needs_a_square_quadratic_system():
    for name in ("cubic", "pole", "two_circles_sqrt", "three_halves"):
        with pytest.raises(ValueError, match="equation"):
            CtcQuadraticKrawczyk(system(name))
    with pytest.raises(ValueError, match="as many equations"):
        CtcQuadraticKrawczyk(System([x**2 + y**2 - 1], [x, y]))
    assert {"quadratic_krawczyk", "hc4_and_quadratic_krawczyk"} <= set(ctcs("circle_line"))


@pytest.mark.parametrize("name", ["circle_line", "two_circles"])
def test_quadratic_krawczyk_contracts_wider_boxes_than_newton_and_krawczyk(name):
    """Boxes of half-width 0.05 to 0.4 around a root: the exact quadratic remainder contracts them at
    least as much as interval Newton and Krawczyk, strictly more on the wider ones, and to a few
    ulps when iterated."""
    S = system(name)
    root = np.array([float(v) for v in SYSTEMS[name][2][0]])
    rng = np.random.default_rng(1)
    for r in (0.05, 0.1, 0.2, 0.4):
        off = rng.uniform(-0.5, 0.5, (20, 2)) * r
        lo, hi = root + off - r, root + off + r
        q = CtcQuadraticKrawczyk(S).contract(lo, hi)
        wq = np.sum(q[1] - q[0], axis=1)
        for other in (CtcNewton(S), CtcKrawczyk(S)):
            o = other.contract(lo, hi)
            wo = np.sum(o[1] - o[0], axis=1)
            assert np.all(wq <= wo + 1e-12), (name, r, other)
            if r >= 0.2:
                assert np.sum(wq) < 0.95 * np.sum(wo), (name, r, other)
    lo, hi = root - 0.2, root + 0.2
    for _ in range(8):
        lo, hi = CtcQuadraticKrawczyk(S).contract(lo[None] if lo.ndim == 1 else lo, hi[None] if hi.ndim == 1 else hi)
    assert np.all(hi - lo < 1e-12) and np.all((lo <= root + 1e-15) & (root - 1e-15 <= hi))


def test_quadratic_krawczyk_slices_give_the_result_of_each_box_alone(monkeypatch):
    """The step runs on slices of expr.MATRIX_SLICE boxes: whatever the slice size, every box of a
    batch (some empty, some unbounded, some wider than the gate) comes out as it does alone."""
    from intervalcdpr import expr

    S = system("two_circles")
    root = np.array([float(v) for v in SYSTEMS["two_circles"][2][0]])
    rng = np.random.default_rng(7)
    n = 150
    r = rng.uniform(0.01, 0.6, (n, 1))
    lo = root + rng.uniform(-0.5, 0.5, (n, 2)) * r - r
    hi = lo + 2 * r
    lo[3], hi[3] = np.inf, -np.inf                 # empty
    hi[5, 1] = np.inf                              # unbounded
    q = CtcQuadraticKrawczyk(S, max_width=0.8)
    alone = [q.contract(lo[i:i + 1], hi[i:i + 1]) for i in range(n)]
    alo = np.concatenate([a for a, _ in alone])
    ahi = np.concatenate([b for _, b in alone])
    refuted = empty_rows(alo, ahi)
    assert 0 < refuted.sum() < n - 1 and np.any(alo[~refuted] > lo[~refuted])   # the batch is not trivial
    for size in (1, 7, 64, 10**6):
        monkeypatch.setattr(expr, "MATRIX_SLICE", size)
        nlo, nhi = q.contract(lo, hi)
        assert np.array_equal(empty_rows(nlo, nhi), refuted), size
        assert np.array_equal(nlo[~refuted], alo[~refuted]) and np.array_equal(nhi[~refuted], ahi[~refuted]), size


def test_double_root_kept_and_newton_cannot_certify_it():
    S = system("double_root")
    lo, hi = np.array([[0.5, -0.5], [0.9, -1e-3]]), np.array([[1.7, 0.5], [1.3, 1e-3]])
    for C in ctcs("double_root").values():
        nlo, nhi = C.contract(lo, hi)
        assert np.all((nlo[:, 0] <= 1.0) & (1.0 <= nhi[:, 0]) & (nlo[:, 1] <= 0.0) & (0.0 <= nhi[:, 1])), C


# --------------------------------------------------------------------------
# HC4 wakes only the constraints whose variables shrank
# --------------------------------------------------------------------------

class _Counting(Contractor):
    def __init__(self, inner):
        self.inner, self.calls, self.rows = inner, 0, 0

    def contract(self, lo, hi):
        self.calls += 1
        self.rows += len(lo)
        return self.inner.contract(lo, hi)


def _instrument(h: CtcHC4) -> list[_Counting]:
    # the revisers are the numpy kernel's (the compiled one gives its floats: tests/test_compiled.py)
    assert h.runs == "numpy"
    h.revisers = [_Counting(r) for r in h.revisers]
    return h.revisers


def test_hc4_wakes_only_constraints_whose_variables_shrank():
    """x = y, 20y = 19x converge slowly (5 % per sweep) to 0; z^2 = 1 is solved at once, never woken again."""
    z = sp.Symbol("z")
    S = System([x - y, 20 * y - 19 * x, z**2 - 1], [x, y, z])
    lo, hi = np.array([[0.0, 0.0, 0.5]]), np.array([[1.0, 1.0, 2.0]])
    h = CtcHC4(S, ratio=0.0, max_passes=40, kernel="numpy")
    cnt = _instrument(h)
    nlo, nhi = h.contract(lo, hi)
    assert nlo[0, 2] == pytest.approx(1.0) and nhi[0, 2] == pytest.approx(1.0)
    assert cnt[0].calls == cnt[1].calls == 40                  # the slow pair keeps waking itself
    # z^2 = 1: revised once, and at most once more because its own variable shrank
    assert cnt[2].calls <= 2
    # with ratio 0.1 a 5 % shrink wakes nobody: one sweep (plus z's self-wake)
    h2 = CtcHC4(S, ratio=0.1, max_passes=40, kernel="numpy")
    cnt2 = _instrument(h2)
    h2.contract(lo, hi)
    assert cnt2[0].calls == 1 and cnt2[1].calls <= 2 and cnt2[2].calls <= 2


def test_hc4_own_revise_path_equals_the_contract_path():
    """CtcHC4 reads a CtcFwdBwd's new variable domains without copying the batch; a reviser seen
    only through contract() (the generic path) gives bit for bit the same boxes, empties included."""
    S = System([x**2 + y**2 - 1, x * y - sp.Rational(1, 4)], [x, y], inequalities=[x - 2 * y + sp.sqrt(2) / 3])
    rng = np.random.default_rng(7)
    c = rng.uniform(-1.5, 1.5, (400, 2))
    r = rng.uniform(0.0, 0.6, (400, 2))
    lo, hi = c - r, c + r
    lo[5], hi[5] = np.inf, -np.inf                       # an empty box in the batch
    own = CtcHC4(S, ratio=0.0, max_passes=6, kernel="numpy")
    generic = CtcHC4(S, ratio=0.0, max_passes=6, kernel="numpy")
    _instrument(generic)
    alo, ahi = own.contract(lo, hi)
    blo, bhi = generic.contract(lo, hi)
    np.testing.assert_array_equal(alo, blo)
    np.testing.assert_array_equal(ahi, bhi)
    assert np.any(alo > ahi, axis=1).sum() > 1 and np.any(alo < ahi)    # some refuted, some kept
    # revise() (one constraint, the whole box back) is the same pass
    np.testing.assert_array_equal(revise(S, 1, lo, hi)[0], CtcFwdBwd(S, 1).contract(lo, hi)[0])


def test_hc4_wakes_per_box():
    """In a batch, a box whose variables did not shrink is not revised again."""
    S = System([x**2 + y**2 - 1, x - y], [x, y])
    # box 0: already (nearly) consistent and unchangeable; box 1: contracts for many passes
    lo = np.array([[-1.0, -1.0], [0.0, 0.0]])
    hi = np.array([[1.0, 1.0], [2.0, 2.0]])
    h = CtcHC4(S, ratio=0.0, kernel="numpy")
    cnt = _instrument(h)
    h.contract(lo, hi)
    rows_batch = [c.rows for c in cnt]
    h1 = CtcHC4(S, ratio=0.0, kernel="numpy")
    c1 = _instrument(h1)
    h1.contract(lo[:1], hi[:1])
    # box 0 alone: each constraint revised once (nothing shrinks), so the batch did box 0 once only
    assert [c.rows for c in c1] == [1, 1]
    h2 = CtcHC4(S, ratio=0.0, kernel="numpy")
    c2 = _instrument(h2)
    h2.contract(lo[1:], hi[1:])
    assert rows_batch == [a.rows + b.rows for a, b in zip(c1, c2)]


def test_hc4_subset_of_constraints_is_used():
    S = system("circle_line")
    lo, hi = np.array([[0.8, -0.6]]), np.array([[0.9, -0.4]])      # on the circle, off the line
    assert not empty_rows(*CtcHC4(S, constraints=[0]).contract(lo, hi)).any()
    assert empty_rows(*CtcHC4(S, constraints=[1]).contract(lo, hi)).all()


# --------------------------------------------------------------------------
# combinators
# --------------------------------------------------------------------------

def test_and_flattens_and_or_is_hull():
    S = system("circle_line")
    a, b, c = CtcFwdBwd(S, 0), CtcFwdBwd(S, 1), CtcNewton(S)
    seq = a & b & c
    assert isinstance(seq, CtcCompo) and seq.parts == [a, b, c]
    lo, hi = np.array([[0.0, 0.5]]), np.array([[1.0, 1.0]])
    la, ha = a.contract(lo, hi)
    lc, hc = c.contract(lo, hi)
    lu, hu = (a | c).contract(lo, hi)
    np.testing.assert_array_equal(lu, np.minimum(la, lc))
    np.testing.assert_array_equal(hu, np.maximum(ha, hc))
    # a & b == b applied to a's result
    l1, h1 = (a & b).contract(lo, hi)
    l2, h2 = b.contract(*a.contract(lo, hi))
    np.testing.assert_array_equal(l1, l2)
    np.testing.assert_array_equal(h1, h2)
    # the union of a refuting and a non-refuting contractor is not empty; of two refuting ones it is
    far_lo, far_hi = np.array([[3.0, 3.0]]), np.array([[4.0, 4.0]])
    assert empty_rows(*a.contract(far_lo, far_hi)).all()
    assert not empty_rows(*b.contract(far_lo, far_hi)).any()        # the line x = y meets this box
    assert not empty_rows(*(a | b).contract(far_lo, far_hi)).any()
    assert empty_rows(*(a | (b & a)).contract(far_lo, far_hi)).all()


def test_fixpoint_stops_and_caps():
    S = System([x - y, 2 * y - x], [x, y])
    lo, hi = np.array([[0.0, 0.0]]), np.array([[1.0, 1.0]])
    one = CtcFwdBwd(S, 0) & CtcFwdBwd(S, 1)
    cnt = _Counting(one)
    CtcFixPoint(cnt, ratio=0.0, max_iter=7).contract(lo, hi)
    assert cnt.calls == 7                          # geometric convergence: capped
    cnt = _Counting(one)
    CtcFixPoint(cnt, ratio=0.4, max_iter=9).contract(lo, hi)
    assert cnt.calls == 9                          # each pass halves y's width: gain 0.5 > 0.4
    cnt = _Counting(one)
    CtcFixPoint(cnt, ratio=0.6, max_iter=50).contract(lo, hi)
    assert cnt.calls == 1                          # gain 0.5 < 0.6: stop after one pass
    cnt = _Counting(one)
    nlo, nhi = CtcFixPoint(cnt).contract(np.array([[INF, INF]]), np.array([[-INF, -INF]]))
    assert cnt.calls == 0 and empty_rows(nlo, nhi).all()


# --------------------------------------------------------------------------
# regressions
# --------------------------------------------------------------------------

@pytest.mark.parametrize("f, lo, hi, root", [
    (sp.sqrt(x) - 1, -3.0, 2.0, 1.0),                   # midpoint -0.5 outside the domain: f(c) empty
    (1 / x - 1, -5.50831771, 2.28426424, 1.0),          # pole inside the box
    (1 / x + 1, -1.47130004, 5.60271317, -1.0),
    (sp.tan(x) - 1, -5.62704704, 1.23140969, float(mpmath.pi / 4)),
    (1 / (x - 2) + 1 / (x + 2) - 1, -0.88491048, 3.39749453, float(1 + mpmath.sqrt(5))),
])
def test_newton_keeps_roots_when_f_is_not_c1_on_the_box(f, lo, hi, root):
    """Was: CtcNewton used J(X) and f(mid X) without checking that f is C¹ on X, and lost the root."""
    S = System([f], [x])
    for C in (CtcNewton(S), CtcFixPoint(CtcHC4(S) & CtcNewton(S)), CtcKrawczyk(S)):
        nlo, nhi = C.contract(np.array([[lo]]), np.array([[hi]]))
        assert nlo[0, 0] <= root <= nhi[0, 0], (C, nlo, nhi)


def test_newton_keeps_roots_across_poles_random():
    rng = np.random.default_rng(7)
    S = System([1 / (x - 2) + 1 / (x + 2) - 1], [x])
    roots = [float(1 - mpmath.sqrt(5)), float(1 + mpmath.sqrt(5))]
    a, b = rng.uniform(-6, 6, (2, 3000))
    lo, hi = np.minimum(a, b)[:, None], np.maximum(a, b)[:, None]
    nlo, nhi = CtcNewton(S).contract(lo, hi)
    for r in roots:
        inside = (lo[:, 0] <= r) & (r <= hi[:, 0])
        assert np.all(~inside | ((nlo[:, 0] <= r) & (r <= nhi[:, 0])))
    # and it still contracts where f is C¹
    assert empty_rows(nlo, nhi).sum() > 300


def test_integer_input_arrays():
    """Was: Fixpoint wrote float results into the caller's integer dtype (truncating [0.707, 0.708] to [0, 0]),
    and Union filled integer arrays with inf (giving -9.2e18 bounds)."""
    S = system("circle_line")
    lo, hi = np.array([[0, 0]]), np.array([[1, 1]])
    for C in (CtcFixPoint(CtcNewton(S)), CtcNewton(S) | CtcHC4(S), CtcHC4(S), CtcNewton(S), Ctc3B(CtcHC4(S), 2),
              CtcKrawczyk(S), CtcHC4(S) & CtcNewton(S)):
        nlo, nhi = C.contract(lo, hi)
        assert nlo.dtype == np.float64
        assert np.all((0 <= nlo) & (nlo <= _R2) & (_R2 <= nhi) & (nhi <= 1)), (C, nlo, nhi)


# --------------------------------------------------------------------------
# Parametric Newton (variables V, equations E, the other variables as parameters)
# --------------------------------------------------------------------------

_z = sp.Symbol("z")
_PARAM = System([x ** 2 + y ** 2 + _z ** 2 - 1, x - y - _z / 4], [x, y, _z])   # a curve in R^3


@PROP
@given(st.floats(0.05, 0.7), st.floats(1e-4, 0.05), st.floats(1e-4, 0.1), st.floats(0.0, 1.0))
def test_parametric_newton_keeps_every_point_of_the_manifold(z0, wz, wxy, t):
    """For z in [z0, z0 + wz], the points (x, y, z) of the curve in the box keep their (x, y)."""
    C = CtcNewton(_PARAM, variables=[0, 1])
    zs = np.array([mpmath.mpf(z0) + mpmath.mpf(wz) * k / 8 for k in range(9)])
    pts = []
    for zz in zs:        # x - y = z/4, x^2 + y^2 = 1 - z^2 (the branch with x, y > 0), at 300 bits
        with mpmath.workprec(300):
            s = zz / 4
            q = mpmath.sqrt(2 * (1 - zz ** 2) - s ** 2)
            pts.append(((s + q) / 2, (q - s) / 2, zz))
    xs = [float(p[0]) for p in pts]
    ys = [float(p[1]) for p in pts]
    lo = np.array([[min(xs) - wxy * t, min(ys) - wxy * (1 - t), z0]])
    hi = np.array([[max(xs) + wxy, max(ys) + wxy, z0 + wz]])
    lo[0, 2], hi[0, 2] = z0, float(np.nextafter(z0 + wz, np.inf))
    nlo, nhi = C.contract(lo, hi)
    assert np.array_equal(nlo[:, 2], lo[:, 2]) and np.array_equal(nhi[:, 2], hi[:, 2])   # parameters untouched
    for p in pts:
        if lo[0, 0] <= p[0] <= hi[0, 0] and lo[0, 1] <= p[1] <= hi[0, 1]:
            assert nlo[0, 0] <= p[0] <= nhi[0, 0] and nlo[0, 1] <= p[1] <= nhi[0, 1], (p, nlo, nhi)


def test_parametric_newton_contracts_to_the_width_of_the_parameter():
    """The contracted (x, y) are about as wide as the curve's image of the z interval."""
    C = CtcFixPoint(CtcNewton(_PARAM, variables=[0, 1]), ratio=0.0, max_iter=20)
    lo, hi = np.array([[0.55, 0.45, 0.3]]), np.array([[0.8, 0.7, 0.301]])
    nlo, nhi = C.contract(lo, hi)
    w = nhi - nlo
    assert np.all(w[0, :2] < 5e-3) and w[0, 2] == hi[0, 2] - lo[0, 2], w
    # the whole-system Newton cannot run on this non-square system
    with pytest.raises(ValueError):
        CtcNewton(_PARAM)


def test_parametric_newton_with_more_equations_than_variables_refutes():
    """E = both equations, V = {x}: with y, z as parameters, no x satisfies both -> empty."""
    C = CtcNewton(_PARAM, equations=[0, 1], variables=[0])
    lo, hi = np.array([[0.5, 0.1, 0.3]]), np.array([[0.9, 0.11, 0.31]])   # x - y - z/4 = 0 needs x ~ 0.18
    assert empty_rows(*C.contract(lo, hi)).all()
    with pytest.raises(ValueError):
        CtcNewton(_PARAM, equations=[0], variables=[0, 1, 2])


def test_largest_first_with_variables_splits_only_those():
    from intervalcdpr.solver import LargestFirst

    lo = np.zeros((3, 4))
    hi = np.array([[1.0, 5.0, 2.0, 9.0], [3.0, 1.0, 2.0, 9.0], [1.0, 1.0, 4.0, 9.0]])
    w0 = np.ones(4)
    assert LargestFirst().choose(lo, hi, w0).tolist() == [3, 3, 3]
    assert LargestFirst(variables=[0, 1, 2]).choose(lo, hi, w0).tolist() == [1, 0, 2]


def test_the_names_before_the_ctc_convention_are_aliases():
    """HC4, Sequence_, Union, Fixpoint, CID, QuadraticKrawczyk and PolytopeHull stay for one release."""
    old = {"HC4": CtcHC4, "Sequence_": CtcCompo, "Union": CtcUnion, "Fixpoint": CtcFixPoint, "CID": CtcCID,
           "QuadraticKrawczyk": CtcQuadraticKrawczyk}
    for name, cls in old.items():
        assert getattr(contractors_module, name) is cls, name
    assert polytope.PolytopeHull is CtcPolytopeHull
    S = system("circle_line")
    assert isinstance(CtcHC4(S) & CtcNewton(S), CtcCompo) and isinstance(CtcHC4(S) | CtcNewton(S), CtcUnion)
