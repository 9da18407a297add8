"""The polytope hull contractor (:mod:`intervalcdpr.polytope`): corner linearization, LP duals, safe bounds.

* every row of :func:`linearize` holds at every exact zero of the box (mpmath, 300 bits,
  hypothesis boxes around the roots of the contractor test systems);
* :func:`safe_lower_bounds` is valid for *any* multipliers λ ≥ 0, not only good ones:
  on random polytopes, every point of the polytope (checked exactly in rationals)
  keeps its coordinates within the bounds obtained from random λ;
* :func:`lp_duals` is accurate enough that the safe bounds reach the LP optimum
  (scipy's HiGHS as the independent solver) and prove empty polytopes empty;
* :class:`PolytopeHull` contracts more than HC4 on the DGP of Berti et al.'s
  Example 1 near a published equilibrium.

The contractor's general properties (never loses a root, batch equals box by box)
are checked with every other contractor in ``tests/test_contractors.py``.
"""
from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import mpmath
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from intervalcdpr.contractors import CtcHC4, empty_rows
from intervalcdpr.polytope import CtcPolytopeHull, linearize, lp_duals, safe_lower_bounds
from test_contractors import SYSTEMS, system

PROP = settings(max_examples=40, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
CASES = Path(__file__).resolve().parents[2] / "shared" / "cases"


@pytest.mark.parametrize("name", ["circle_line", "two_circles", "two_circles_sqrt", "cubic", "pole"])
@PROP
@given(data=st.data())
def test_linearize_rows_hold_at_every_zero_of_the_box(name, data):
    _, _, roots, dlo, dhi = SYSTEMS[name]
    root = data.draw(st.sampled_from(roots), label="root")
    d = len(dlo)
    left = [data.draw(st.floats(1e-9, 1.5), label="left") for _ in range(d)]
    right = [data.draw(st.floats(1e-9, 1.5), label="right") for _ in range(d)]
    lo = np.array([[float(root[j]) - left[j] for j in range(d)]])
    hi = np.array([[float(root[j]) + right[j] for j in range(d)]])
    A, b = linearize(system(name), lo, hi)
    assert A.shape == (1, 4 * system(name).neq, d) and b.shape == (1, 4 * system(name).neq)
    with mpmath.workprec(300):
        for i in np.flatnonzero(np.isfinite(b[0])):
            lhs = mpmath.fsum(mpmath.mpf(float(A[0, i, j])) * root[j] for j in range(d))
            assert lhs <= mpmath.mpf(float(b[0, i])), (name, i, A[0, i], b[0, i])


def _polytope(rng, n, m):
    """A random polytope in [-1, 1]^n around a random centre: m rows a·x <= a·x0 + slack."""
    A = rng.normal(size=(m, n))
    x0 = rng.uniform(-0.5, 0.5, n)
    b = A @ x0 + rng.uniform(0.01, 0.5, m)
    return A, b, -np.ones(n), np.ones(n), x0


def _exactly_inside(A, b, lo, hi, x) -> bool:
    xs = [Fraction(float(v)) for v in x]
    if not all(Fraction(float(lo[j])) <= xs[j] <= Fraction(float(hi[j])) for j in range(len(xs))):
        return False
    return all(sum(Fraction(float(A[i, j])) * xs[j] for j in range(len(xs))) <= Fraction(float(b[i]))
               for i in range(len(b)))


@PROP
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 5), m=st.integers(1, 8))
def test_safe_bounds_hold_for_any_multipliers(seed, n, m):
    rng = np.random.default_rng(seed)
    A, b, lo, hi, x0 = _polytope(rng, n, m)
    var = np.arange(n)
    # any λ >= 0, from tiny to huge, some zero
    lam = rng.exponential(1.0, (1, 2 * n, m)) * 10.0 ** rng.uniform(-6, 6, (1, 2 * n, 1))
    lam *= rng.random((1, 2 * n, m)) < 0.7
    nlo, nhi = safe_lower_bounds(A[None], b[None], lo[None], hi[None], var, lam)
    pts = [x0] + list(x0 + rng.normal(scale=0.3, size=(40, n))) + list(rng.uniform(-1, 1, (40, n)))
    for x in pts:
        if _exactly_inside(A, b, lo, hi, x):
            assert np.all(nlo[0] <= x) and np.all(x <= nhi[0]), (x, nlo, nhi)


@pytest.mark.parametrize("seed", range(6))
def test_lp_duals_reach_the_lp_optimum(seed):
    rng = np.random.default_rng(seed)
    n, m, N = 6, 14, 20
    polys = [_polytope(rng, n, m) for _ in range(N)]
    A = np.stack([p[0] for p in polys])
    b = np.stack([p[1] for p in polys])
    lo, hi = np.stack([p[2] for p in polys]), np.stack([p[3] for p in polys])
    var = np.arange(n)
    lam = lp_duals(A, b, lo, hi, var, iterations=25)
    assert np.all(lam >= 0) and np.all(np.isfinite(lam))
    nlo, nhi = safe_lower_bounds(A, b, lo, hi, var, lam)
    for k in range(N):
        for j in range(n):
            for sign, ours in ((1.0, nlo[k, j]), (-1.0, -nhi[k, j])):
                c = np.zeros(n)
                c[j] = sign
                r = linprog(c, A_ub=A[k], b_ub=b[k], bounds=list(zip(lo[k], hi[k])), method="highs")
                assert r.status == 0
                # ours is a rigorous bound of the LP minimum, and within 1e-6 of it
                assert ours <= r.fun + 1e-7 and ours >= r.fun - 1e-6, (k, j, sign, ours, r.fun)


def test_empty_polytopes_are_refuted():
    rng = np.random.default_rng(7)
    n = 4
    A = rng.normal(size=(3, n))
    A = np.vstack([A, -A[:1]])
    x0 = rng.uniform(-0.5, 0.5, n)
    b = np.r_[A[:3] @ x0 + 0.1, -(A[0] @ x0) - 0.05]     # a·x <= a·x0 + 0.1 and a·x >= a·x0 + 0.05 ...
    ok = np.r_[A[:3] @ x0 + 0.1, -(A[0] @ x0) - 0.2]      # ... feasible; a·x >= a·x0 + 0.2: empty
    Ab = np.stack([A, A])
    bb = np.stack([b, ok])
    lo, hi = -np.ones((2, n)), np.ones((2, n))
    var = np.array([0])
    nlo, nhi = safe_lower_bounds(Ab, bb, lo, hi, var, lp_duals(Ab, bb, lo, hi, var))
    assert not np.any(nlo[0] > nhi[0])
    assert np.any(nlo[1] > nhi[1])
    r = linprog(np.zeros(n), A_ub=A, b_ub=ok, bounds=[(-1, 1)] * n, method="highs")
    assert r.status == 2                                  # scipy agrees: infeasible


def test_polytope_hull_keeps_the_berti_equilibrium_and_does_more_than_hc4():
    """Boxes of 0.2 % of the DGP domain around a published equilibrium of Berti's Example 1 (all taut,
    tensions in [0, 2]): the polytope hull keeps the equilibrium and cuts the boxes more than HC4."""
    from intervalcdpr.robot import load_robot
    from solvers.formulation import build

    rows = np.array(json.loads((CASES / "berti2012-ex1.expected.json").read_text())
                    ["solutions_checked_exact_geometry_4_decimals"])
    form = build(load_robot("berti2012-ex1"), taut=(0, 1, 2), tension=(0, 2))
    S = form.system
    w0 = form.hi - form.lo
    # the published rows have 4 decimals: polish them to zeros of the system first
    from intervalcdpr.solver import newton_polish
    zeros = np.array([newton_polish(S, r) for r in rows])
    assert np.all(np.max(np.abs(zeros - rows), axis=1) < 1e-3)
    half = 0.002 * w0
    lo, hi = zeros - half, zeros + half
    P, H = CtcPolytopeHull(S), CtcHC4(S, max_passes=5)
    plo, phi = P.contract(lo, hi)
    hlo, hhi = H.contract(lo, hi)
    assert not empty_rows(plo, phi).any()
    assert np.all((plo <= zeros) & (zeros <= phi))
    assert np.all(np.sum(phi - plo, axis=1) < 0.9 * np.sum(hhi - hlo, axis=1))
