"""Interval linear algebra: containment against exact rational arithmetic.

Every enclosure is checked against ``fractions.Fraction`` computations
(floats are exact rationals, so products, sums and Gaussian elimination are
exact): matrix products, solutions of point systems picked inside interval
systems (random points and vertices), regularity certificates on matrix sets
built around exactly singular matrices.
"""
from __future__ import annotations

import doctest
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from intervalcdpr import Interval, linalg
from intervalcdpr.linalg import (certify_regular, inv_mid, matmul, matmul_midrad, matmul_point, norm_inf_upper,
                                 solve)

SETTINGS = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
FEW = settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# --------------------------------------------------------------------------
# exact reference arithmetic
# --------------------------------------------------------------------------

def frac_matmul(a, b):
    """Exact product of float matrices (2-d) as nested lists of Fractions."""
    a = [[Fraction(float(v)) for v in row] for row in np.atleast_2d(a)]
    b = [[Fraction(float(v)) for v in row] for row in np.atleast_2d(b)]
    return [[sum((a[i][j] * b[j][l] for j in range(len(b))), Fraction(0)) for l in range(len(b[0]))]
            for i in range(len(a))]


def frac_solve(a, b):
    """Exact solution of the float system ``a x = b`` (None if singular)."""
    n = len(b)
    m = [[Fraction(float(a[i][j])) for j in range(n)] + [Fraction(float(b[i]))] for i in range(n)]
    for col in range(n):
        piv = next((r for r in range(col, n) if m[r][col] != 0), None)
        if piv is None:
            return None
        m[col], m[piv] = m[piv], m[col]
        for r in range(n):
            if r != col and m[r][col] != 0:
                f = m[r][col] / m[col][col]
                m[r] = [x - f * y for x, y in zip(m[r], m[col])]
    return [m[i][n] / m[i][i] for i in range(n)]


def frac_det(a):
    n = len(a)
    m = [[Fraction(float(v)) for v in row] for row in a]
    det = Fraction(1)
    for col in range(n):
        piv = next((r for r in range(col, n) if m[r][col] != 0), None)
        if piv is None:
            return Fraction(0)
        if piv != col:
            m[col], m[piv] = m[piv], m[col]
            det = -det
        det *= m[col][col]
        for r in range(col + 1, n):
            f = m[r][col] / m[col][col]
            m[r] = [x - f * y for x, y in zip(m[r], m[col])]
    return det


def encloses(lo, hi, exact) -> bool:
    """``lo <= exact <= hi`` for float bounds (possibly infinite) and a Fraction."""
    lo, hi = float(lo), float(hi)
    assert not (np.isnan(lo) or np.isnan(hi))
    return (lo == -np.inf or Fraction(lo) <= exact) and (hi == np.inf or exact <= Fraction(hi))


def assert_encloses(lo, hi, exact_rows):
    lo, hi = np.atleast_2d(lo), np.atleast_2d(hi)
    for i, row in enumerate(exact_rows):
        for j, e in enumerate(row):
            assert encloses(lo[i, j], hi[i, j], e), (i, j, lo[i, j], float(e), hi[i, j])


def pick_inside(rng, lo, hi, vertex: bool = False):
    """A float point of ``[lo, hi]`` per entry: a vertex, or a random point (finite)."""
    # infinite ends are replaced by finite floats of the interval
    flo = np.where(np.isfinite(lo), lo, np.where(np.isfinite(hi), np.minimum(hi, 0.0) - 1.0, -1.0))
    fhi = np.where(np.isfinite(hi), hi, np.maximum(flo, 0.0) + 1.0)
    if vertex:
        p = np.where(rng.random(lo.shape) < 0.5, flo, fhi)
    else:
        t = rng.random(lo.shape)
        with np.errstate(over="ignore", invalid="ignore"):
            p = flo + t * (fhi - flo)
        p = np.where(np.isfinite(p), p, flo)
    return np.clip(p, flo, fhi)


# --------------------------------------------------------------------------
# strategies
# --------------------------------------------------------------------------

SPECIAL = np.array([0.0, -0.0, 1.0, -1.0, 0.5, 3.0, 2.0 ** -1074, -(2.0 ** -1074), 1e-300, -1e-300, 1e300,
                    -1e300, float(np.finfo(float).max), -float(np.finfo(float).max), 2.0 ** -1022])


def rand_floats(rng, shape):
    """Finite floats from a mix that hits the edge cases: moderate values, small
    integers, special values (0, -0, subnormal, MAX) and a wide exponent range."""
    kind = rng.integers(0, 4, shape)
    moderate = rng.uniform(-1e3, 1e3, shape)
    ints = rng.integers(-4, 5, shape).astype(float)
    special = rng.choice(SPECIAL, shape)
    with np.errstate(over="ignore"):
        wide = rng.choice([-1.0, 1.0], shape) * rng.uniform(1, 2, shape) * 2.0 ** rng.integers(-1074, 1023, shape)
    return np.select([kind == 0, kind == 1, kind == 2], [moderate, ints, special], wide)


def rand_interval_matrix(rng, shape, unbounded: bool = True):
    """Random interval matrices: arbitrary, thin, or point; sometimes with infinite ends."""
    a = rand_floats(rng, shape)
    style = rng.integers(0, 3)
    if style == 0:
        b = rand_floats(rng, shape)
    elif style == 1:  # thin
        b = a + np.abs(a) * 1e-9 * rng.random(shape)
    else:  # point
        b = a.copy()
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    if unbounded and rng.integers(0, 5) == 0:
        mask = rng.integers(0, 6, shape)
        lo = np.where(mask == 1, -np.inf, lo)
        hi = np.where(mask == 2, np.inf, hi)
    return lo, hi


dims = st.integers(1, 4)
seeds = st.integers(0, 2 ** 32 - 1)


# --------------------------------------------------------------------------
# (a) products
# --------------------------------------------------------------------------

@SETTINGS
@given(dims, dims, dims, seeds)
def test_matmul_contains_exact_products(n, k, m, seed):
    rng = np.random.default_rng(seed)
    alo, ahi = rand_interval_matrix(rng, (n, k))
    blo, bhi = rand_interval_matrix(rng, (k, m))
    lo, hi = matmul(alo, ahi, blo, bhi)
    assert lo.shape == hi.shape == (n, m)
    assert not np.isnan(lo).any() and not np.isnan(hi).any()
    assert (lo <= hi).all()
    for trial in range(3):
        a = pick_inside(rng, alo, ahi, vertex=trial == 0)
        b = pick_inside(rng, blo, bhi, vertex=trial == 1)
        assert_encloses(lo, hi, frac_matmul(a, b))


@SETTINGS
@given(dims, dims, seeds)
def test_matvec_contains_exact_products(n, k, seed):
    rng = np.random.default_rng(seed)
    alo, ahi = rand_interval_matrix(rng, (n, k))
    blo, bhi = rand_interval_matrix(rng, (k,))
    lo, hi = matmul(alo, ahi, blo, bhi)
    assert lo.shape == (n,)
    for trial in range(3):
        a = pick_inside(rng, alo, ahi, vertex=trial == 0)
        b = pick_inside(rng, blo, bhi, vertex=trial == 1)
        assert_encloses(lo[:, None], hi[:, None], frac_matmul(a, b[:, None]))


@SETTINGS
@given(dims, dims, dims, st.booleans(), seeds)
def test_matmul_point_contains_exact_products(n, k, m, as_vector, seed):
    rng = np.random.default_rng(seed)
    a = rand_floats(rng, (n, k))
    blo, bhi = rand_interval_matrix(rng, (k,) if as_vector else (k, m))
    lo, hi = matmul_point(a, blo, bhi)
    assert lo.shape == ((n,) if as_vector else (n, m))
    assert not np.isnan(lo).any() and not np.isnan(hi).any()
    # A point matrix as a degenerate interval: never wider than the general product.
    glo, ghi = matmul(a, a, blo, bhi)
    assert (glo <= lo).all() and (hi <= ghi).all()
    for trial in range(3):
        b = pick_inside(rng, blo, bhi, vertex=trial == 0)
        if as_vector:
            assert_encloses(lo[:, None], hi[:, None], frac_matmul(a, b[:, None]))
        else:
            assert_encloses(lo, hi, frac_matmul(a, b))


@SETTINGS
@given(dims, dims, dims, st.booleans(), seeds)
def test_matmul_midrad_contains_exact_products(n, k, m, point, seed):
    """Midpoint-radius products enclose every exact product; with a point left factor they are
    as tight as the endpoint product up to a few rounding errors."""
    rng = np.random.default_rng(seed)
    if point:
        alo = ahi = rand_floats(rng, (n, k))
    else:
        alo, ahi = rand_interval_matrix(rng, (n, k))
    blo, bhi = rand_interval_matrix(rng, (k, m))
    lo, hi = matmul_midrad(alo, ahi, blo, bhi)
    assert lo.shape == hi.shape == (n, m) and (lo <= hi).all()
    for trial in range(3):
        a = pick_inside(rng, alo, ahi, vertex=trial == 0)
        b = pick_inside(rng, blo, bhi, vertex=trial == 1)
        assert_encloses(lo, hi, frac_matmul(a, b))


def test_matmul_midrad_with_a_point_factor_is_as_tight_as_the_endpoint_product():
    rng = np.random.default_rng(3)
    P = rng.uniform(-10, 10, (200, 6, 6))
    blo = rng.uniform(-10, 10, (200, 6, 6))
    bhi = blo + rng.uniform(0, 1, (200, 6, 6))
    lo, hi = matmul_midrad(P, P, blo, bhi)
    plo, phi = matmul_point(P, blo, bhi)
    scale = np.abs(P) @ np.maximum(np.abs(blo), np.abs(bhi))
    assert np.all(lo <= plo + 1e-12 * scale) and np.all(phi - 1e-12 * scale <= hi)
    assert np.max(((hi - lo) - (phi - plo)) / scale) < 1e-13


def test_products_exact_zero_and_empty():
    entire = (np.full((2, 2), -np.inf), np.full((2, 2), np.inf))
    zero = np.zeros((1, 2))
    lo, hi = matmul(zero, zero, *entire)
    assert (lo == 0).all() and (hi == 0).all()  # [0,0] * entire = [0,0]
    lo, hi = matmul_point(zero, *entire)
    assert (lo == 0).all() and (hi == 0).all()
    # an empty entry empties the entries it feeds, and only those
    blo = np.array([[1.0, 1.0], [np.inf, 1.0]])
    bhi = np.array([[2.0, 2.0], [-np.inf, 2.0]])
    a = np.array([[1.0, 1.0]])
    for lo, hi in (matmul(a, a, blo, bhi), matmul_point(a, blo, bhi)):
        assert lo[0, 0] > hi[0, 0] and lo[0, 1] <= 3.0 <= hi[0, 1]
    # no inner dimension: the empty sum
    lo, hi = matmul(np.zeros((2, 0)), np.zeros((2, 0)), np.zeros((0, 3)), np.zeros((0, 3)))
    assert lo.shape == (2, 3) and (lo == 0).all() and (hi == 0).all()


def test_products_reject_bad_shapes():
    with pytest.raises(ValueError):
        matmul(np.ones((2, 3)), np.ones((2, 3)), np.ones((2, 2)), np.ones((2, 2)))
    with pytest.raises(ValueError):
        matmul(np.ones(()), np.ones(()), np.ones((2, 2)), np.ones((2, 2)))
    with pytest.raises(ValueError):
        matmul_point(np.array([[np.inf]]), np.ones((1, 1)), np.ones((1, 1)))


def test_underflowing_product_is_not_an_exact_zero():
    tiny = 2.0 ** -1074
    a = np.array([[tiny]])
    b = np.array([[0.5]])
    for lo, hi in (matmul(a, a, b, b), matmul_point(a, b, b)):
        assert lo[0, 0] <= 0.0 and hi[0, 0] > 0.0  # tiny/2 rounds to +0: must stay enclosed
    for lo, hi in (matmul(-a, -a, b, b), matmul_point(-a, b, b), matmul_point(a, -b, -b)):
        assert lo[0, 0] < 0.0 and hi[0, 0] >= 0.0  # -tiny/2 rounds to -0
    # -0 from underflow next to an exact +0 (tiny * [-0.25, 0]): the lower bound stays negative
    blo, bhi = np.array([[-0.25]]), np.array([[0.0]])
    for lo, hi in (matmul(a, a, blo, bhi), matmul_point(a, blo, bhi), matmul_point(-a, -bhi, -blo)):
        assert lo[0, 0] < 0.0 and hi[0, 0] == 0.0
    # a sum of such products
    a2 = np.array([[tiny, -tiny]])
    b2 = np.array([[0.5], [0.25]])
    for lo, hi in (matmul(a2, a2, b2, b2), matmul_point(a2, b2, b2)):
        assert lo[0, 0] <= 0.0 < hi[0, 0]  # exact value tiny/4 > 0


@FEW
@given(st.integers(1, 4), st.integers(900, 1020), st.integers(-1074, -1030), st.booleans(), st.integers(0, 2 ** 32 - 1))
def test_matmul_mr_exact_zero_radius_beside_subnormal_midpoints(k, big, small, left, seed):
    """Was: with a radius exactly 0 (an array, not None) and a subnormal midpoint, ``g |mb|``
    underflowed to 0 and R missed the rounding error of ``fl(ma mb)`` (huge times subnormal is a
    normal product). The bound must hold for any input."""
    rng = np.random.default_rng(seed)
    huge = rng.uniform(-1, 1, (2, k)) * 2.0 ** big
    sub = rng.uniform(-1, 1, (k, 2)) * 2.0 ** small
    args = (huge, None, sub, np.zeros_like(sub)) if left else (sub.T, np.zeros_like(sub.T), huge.T, None)
    c, R = linalg.matmul_mr(*args)
    exact = frac_matmul(args[0], args[2])
    for i in range(c.shape[0]):
        for j in range(c.shape[1]):
            assert abs(exact[i][j] - Fraction(c[i, j])) <= Fraction(R[i, j]), (i, j)


# --------------------------------------------------------------------------
# (b) solve
# --------------------------------------------------------------------------

def _dominant_system(rng, n, rel_rad):
    a = rng.uniform(-1, 1, (n, n))
    a[np.diag_indices(n)] = rng.choice([-1.0, 1.0], n) * (n + 1 + rng.random(n))
    b = rng.normal(size=n) * 10.0 ** rng.integers(-3, 4)
    ra = rel_rad * np.abs(a) * rng.random((n, n))
    rb = rel_rad * np.abs(b) * rng.random(n)
    return a - ra, a + ra, b - rb, b + rb


def _check_solution_set(alo, ahi, blo, bhi, xlo, xhi, rng, trials=6):
    for t in range(trials):
        a = pick_inside(rng, alo, ahi, vertex=t % 2 == 0)
        b = pick_inside(rng, blo, bhi, vertex=t % 3 == 0)
        x = frac_solve(a, b)
        assert x is not None, "certified regular but a picked matrix is singular"
        for i, xi in enumerate(x):
            assert encloses(xlo[i], xhi[i], xi), (i, xlo[i], float(xi), xhi[i])


@FEW
@given(st.integers(1, 5), st.integers(-12, -2), st.integers(0, 2 ** 32 - 1))
def test_solve_encloses_solutions_of_dominant_systems(n, log_rad, seed):
    rng = np.random.default_rng(seed)
    alo, ahi, blo, bhi = _dominant_system(rng, n, 10.0 ** log_rad)
    xlo, xhi, ok = solve(alo, ahi, blo, bhi)
    assert ok, "a diagonally dominant system with small radius must be certified"
    assert certify_regular(alo, ahi)
    _check_solution_set(alo, ahi, blo, bhi, xlo, xhi, rng)


@FEW
@given(st.integers(1, 5), st.integers(-10, 0), st.integers(0, 2 ** 32 - 1))
def test_solve_general_systems_sound_when_ok(n, log_rad, seed):
    """Random (possibly ill-conditioned or wide) systems: if certified, the enclosure holds."""
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(n, n))
    b = rng.normal(size=n)
    r = 10.0 ** log_rad
    alo, ahi = a - r * rng.random((n, n)), a + r * rng.random((n, n))
    blo, bhi = b - r * rng.random(n), b + r * rng.random(n)
    xlo, xhi, ok = solve(alo, ahi, blo, bhi)
    if ok:
        assert np.isfinite(xlo).all() and np.isfinite(xhi).all()
        _check_solution_set(alo, ahi, blo, bhi, xlo, xhi, rng)
    else:
        assert (xlo == -np.inf).all() and (xhi == np.inf).all()


@pytest.mark.parametrize("n", [1, 2, 3, 4, 6, 8])
def test_solve_point_system_is_tight(n):
    rng = np.random.default_rng(100 + n)
    count = 0
    for _ in range(40):
        a = rng.normal(size=(n, n))
        if np.linalg.cond(a) > 1e3:
            continue
        b = rng.normal(size=n)
        xlo, xhi, ok = solve(a, a, b, b)
        assert ok
        x = frac_solve(a, b)
        assert all(encloses(xlo[i], xhi[i], x[i]) for i in range(n))
        scale = np.max(np.abs(np.array([float(v) for v in x])))
        assert np.max(xhi - xlo) / scale < 1e-10
        count += 1
    assert count >= 10


def test_solve_singular_interval_matrix_not_certified():
    # [[1, 1], [1, [0.5, 1.5]]] contains the singular [[1, 1], [1, 1]].
    alo = np.array([[1.0, 1.0], [1.0, 0.5]])
    ahi = np.array([[1.0, 1.0], [1.0, 1.5]])
    b = np.array([1.0, 2.0])
    xlo, xhi, ok = solve(alo, ahi, b, b)
    assert not ok
    assert (xlo == -np.inf).all() and (xhi == np.inf).all()
    assert not certify_regular(alo, ahi)
    # thinner and thinner around the singular matrix
    for eps in (1e-3, 1e-8, 1e-14, 1e-16, 2.0 ** -53):
        lo, hi = alo.copy(), ahi.copy()
        lo[1, 1], hi[1, 1] = 1.0 - eps, 1.0 + eps
        assert not solve(lo, hi, b, b)[2]
        assert not certify_regular(lo, hi)


def test_solve_nearly_singular_point_matrix():
    a = np.array([[1.0, 1.0], [1.0, 1.0 + 2.0 ** -52]])  # nonsingular, cond ≈ 1.8e16
    b = np.array([1.0, 2.0])
    c, okc = inv_mid(a, a)
    assert not okc and (c == np.eye(2)).all()
    xlo, xhi, ok = solve(a, a, b, b)
    if ok:  # allowed (it is regular), but then it must be right
        x = frac_solve(a, b)
        assert all(encloses(xlo[i], xhi[i], x[i]) for i in range(2))


def test_solve_empty_and_unbounded_inputs():
    a = np.eye(2)
    b = np.ones(2)
    alo, ahi = a.copy(), a.copy()
    alo[0, 1], ahi[0, 1] = np.inf, -np.inf
    assert not solve(alo, ahi, b, b)[2]
    assert not solve(a, a, np.array([1.0, np.inf]), np.array([1.0, -np.inf]))[2]
    # an unbounded entry: never certified with an infinite box
    alo, ahi = a.copy(), a.copy()
    alo[0, 1], ahi[0, 1] = -np.inf, np.inf
    xlo, xhi, ok = solve(alo, ahi, b, b)
    assert not ok and not certify_regular(alo, ahi)
    assert not solve(a, a, np.array([1.0, -np.inf]), np.array([1.0, 1.0]))[2]


def test_solve_huge_right_hand_side():
    big = 1e308
    one = np.ones((1, 1))
    xlo, xhi, ok = solve(one, one, np.array([-big]), np.array([big]))
    assert ok and xlo[0] <= -big and big <= xhi[0] and np.isfinite(xlo).all() and np.isfinite(xhi).all()
    mx = float(np.finfo(float).max)
    for lo, hi in ((-mx, mx), (mx, mx), (0.0, mx)):
        xlo, xhi, ok = solve(one, one, np.array([lo]), np.array([hi]))
        if ok:  # (x~ + Z may overflow to an infinite end: still an enclosure)
            assert xlo[0] <= lo and hi <= xhi[0]


def test_solve_identity_exact():
    b = np.array([1.0, -2.0, 0.0])
    xlo, xhi, ok = solve(np.eye(3), np.eye(3), b, b)
    assert ok and (xlo <= b).all() and (b <= xhi).all()
    assert np.max(xhi - xlo) < 1e-14


def test_solve_of_empty_batches_and_zero_unknowns():
    # a batch of 0 x 0 systems is solved (the empty vector, proven), an empty batch gives no rows
    xlo, xhi, ok = solve(np.zeros((3, 0, 0)), np.zeros((3, 0, 0)), np.zeros((3, 0)), np.zeros((3, 0)))
    assert xlo.shape == xhi.shape == (3, 0) and ok.shape == (3,) and ok.all()
    xlo, xhi, ok = solve(np.zeros((0, 2, 2)), np.zeros((0, 2, 2)), np.zeros((0, 2)), np.zeros((0, 2)))
    assert xlo.shape == (0, 2) and ok.shape == (0,)


def test_solve_rejects_bad_shapes():
    with pytest.raises(ValueError):
        solve(np.ones((2, 3)), np.ones((2, 3)), np.ones(2), np.ones(2))
    with pytest.raises(ValueError):
        solve(np.eye(2), np.eye(2), np.ones(3), np.ones(3))


# --------------------------------------------------------------------------
# (c) regularity
# --------------------------------------------------------------------------

SINGULAR_KINDS = ["scaled_row", "scaled_col", "zero_row", "rank1", "diag"]
RAD_EXPS = [None, -16, -12, -8, -4, -1]


def make_singular_set(rng, n, kind, rad_exp):
    """An interval matrix around an exactly singular float matrix ``S`` (returned too)."""
    s = rng.normal(size=(n, n)) * 10.0 ** rng.integers(-3, 4)
    i, j = rng.choice(n, 2, replace=False)
    if kind == "scaled_row":
        s[j] = s[i] * 2.0 ** int(rng.integers(-3, 4))
    elif kind == "scaled_col":
        s[:, j] = -s[:, i] * 2.0 ** int(rng.integers(-3, 4))
    elif kind == "zero_row":
        s[j] = 0.0
    elif kind == "rank1":
        u = rng.integers(-5, 6, n).astype(float)
        v = rng.integers(-5, 6, n).astype(float)
        s = np.outer(u, v)  # small integers: exact
    else:  # diagonally dominant except for one zero row
        s = np.diag(n + rng.random(n)) + 0.1 * rng.uniform(-1, 1, (n, n))
        s[j] = 0.0
    if rad_exp is None:
        lo, hi = s.copy(), s.copy()
    else:
        r = 10.0 ** rad_exp
        lo = s - r * np.abs(s) * rng.random((n, n)) - r * rng.random((n, n)) * (rng.random((n, n)) < 0.3)
        hi = s + r * np.abs(s) * rng.random((n, n))
    assert (lo <= s).all() and (s <= hi).all()
    return lo, hi, s


@SETTINGS
@given(st.integers(2, 5), st.sampled_from(SINGULAR_KINDS), st.sampled_from(RAD_EXPS), st.integers(0, 2 ** 32 - 1))
def test_certify_regular_never_certifies_a_set_with_a_singular_matrix(n, kind, rad_exp, seed):
    lo, hi, s = make_singular_set(np.random.default_rng(seed), n, kind, rad_exp)
    assert frac_det(s) == 0
    assert not certify_regular(lo, hi)
    b = np.ones(n)
    assert not solve(lo, hi, b, b, max_iter=3)[2]  # full max_iter: the batched test below


@pytest.mark.parametrize("n", [2, 3, 5])
def test_solve_never_certifies_singular_sets_batched(n):
    rng = np.random.default_rng(n)
    cases = [make_singular_set(rng, n, kind, rad) for kind in SINGULAR_KINDS for rad in RAD_EXPS for _ in range(15)]
    lo = np.stack([c[0] for c in cases])
    hi = np.stack([c[1] for c in cases])
    b = rng.normal(size=(len(cases), n))
    assert not certify_regular(lo, hi).any()
    assert not solve(lo, hi, b, b)[2].any()
    assert not solve(lo, hi, b, b, max_iter=60)[2].any()


def test_certify_regular_borderline_norm_one():
    # ‖|I - C[A]|‖ is 1 in exact arithmetic (C = I) and [A] contains a singular matrix.
    cases = [
        (np.array([[1.0, 0.0], [0.0, 0.0]]), np.array([[1.0, 0.0], [0.0, 2.0]])),
        (np.array([[1.0, -1.0], [-1.0, 1.0]]), np.array([[1.0, 1.0], [1.0, 1.0]])),
        (np.array([[0.0]]), np.array([[2.0]])),
    ]
    for lo, hi in cases:
        assert not certify_regular(lo, hi)
        assert not solve(lo, hi, np.ones(len(lo)), np.ones(len(lo)))[2]


@FEW
@given(st.integers(1, 6), st.integers(-12, -1), st.integers(0, 2 ** 32 - 1))
def test_certify_regular_diagonally_dominant(n, log_rad, seed):
    rng = np.random.default_rng(seed)
    alo, ahi, _, _ = _dominant_system(rng, n, 10.0 ** log_rad)
    # keep the set strictly diagonally dominant: |diag| - rad > n - 1 >= off-diagonal row sums
    assert certify_regular(alo, ahi)
    # and batched
    assert certify_regular(np.stack([alo, alo]), np.stack([ahi, ahi])).all()


def test_norm_inf_upper():
    lo = np.array([[-3.0, 1.0], [0.5, -0.25]])
    hi = np.array([[2.0, 2.0], [0.75, 0.0]])
    assert norm_inf_upper(lo, hi) >= 5.0
    assert norm_inf_upper(lo, hi) <= 5.0 * (1 + 1e-15)
    # 0.1 + 0.2 is not 0.3 in floats: the bound is rounded up
    lo = np.array([[0.1, 0.2]])
    assert Fraction(float(norm_inf_upper(lo, lo))) >= Fraction(0.1) + Fraction(0.2)
    assert np.isnan(norm_inf_upper(np.array([[np.inf]]), np.array([[-np.inf]])))
    assert norm_inf_upper(np.full((3, 2, 2), -1.0), np.ones((3, 2, 2))).shape == (3,)


def test_inv_mid_flags():
    a = np.stack([np.eye(2) * 2.0, np.ones((2, 2)), np.array([[1.0, np.nan], [0.0, 1.0]]),
                  np.array([[1.0, 2.0], [3.0, 4.0]])])
    c, ok = inv_mid(a, a)
    assert ok.tolist() == [True, False, False, True]
    assert np.allclose(c[0], np.eye(2) / 2) and (c[1] == np.eye(2)).all() and (c[2] == np.eye(2)).all()
    assert np.allclose(c[3] @ a[3], np.eye(2))
    lo = np.array([[1.0, 0.0], [0.0, 1.0]])
    hi = np.array([[1.0, 0.0], [0.0, np.inf]])
    assert not inv_mid(lo, hi)[1]  # unbounded entry: midpoint is MAX, then cond is huge
    with pytest.raises(ValueError):
        inv_mid(np.ones((2, 3)), np.ones((2, 3)))


# --------------------------------------------------------------------------
# (d) batches equal per-item results
# --------------------------------------------------------------------------

def test_batched_equals_per_item():
    rng = np.random.default_rng(7)
    n = 4
    batch = (3, 5)
    a = rng.normal(size=batch + (n, n))
    a[0, 0] = np.ones((n, n))  # singular midpoint inside the batch
    r = 10.0 ** rng.integers(-12, 0, batch + (1, 1)) * rng.random(batch + (n, n))
    alo, ahi = a - r, a + r
    b = rng.normal(size=batch + (n,))
    blo, bhi = b - 1e-9, b + 1e-9
    xlo, xhi, ok = solve(alo, ahi, blo, bhi)
    clo, chi = matmul(alo, ahi, alo, ahi)
    vlo, vhi = matmul(alo, ahi, blo, bhi)
    c, okc = inv_mid(alo, ahi)
    plo, phi = matmul_point(c, alo, ahi)
    qlo, qhi = matmul_point(c, blo, bhi)
    reg = certify_regular(alo, ahi)
    nrm = norm_inf_upper(alo, ahi)
    assert xlo.shape == batch + (n,) and ok.shape == batch and reg.shape == batch
    assert 0 < ok.sum() < ok.size  # a mix of certified and failed items
    for idx in np.ndindex(*batch):
        ylo, yhi, yok = solve(alo[idx], ahi[idx], blo[idx], bhi[idx])
        np.testing.assert_array_equal(ylo, xlo[idx])
        np.testing.assert_array_equal(yhi, xhi[idx])
        assert yok == ok[idx]
        for (blo_, bhi_), (lo_, hi_) in (
            (matmul(alo[idx], ahi[idx], alo[idx], ahi[idx]), (clo[idx], chi[idx])),
            (matmul(alo[idx], ahi[idx], blo[idx], bhi[idx]), (vlo[idx], vhi[idx])),
            (matmul_point(c[idx], alo[idx], ahi[idx]), (plo[idx], phi[idx])),
            (matmul_point(c[idx], blo[idx], bhi[idx]), (qlo[idx], qhi[idx])),
        ):
            np.testing.assert_array_equal(blo_, lo_)
            np.testing.assert_array_equal(bhi_, hi_)
        ci, oki = inv_mid(alo[idx], ahi[idx])
        np.testing.assert_array_equal(ci, c[idx])
        assert oki == okc[idx]
        assert certify_regular(alo[idx], ahi[idx]) == reg[idx]
        assert norm_inf_upper(alo[idx], ahi[idx]) == nrm[idx]


def test_batch_broadcasting():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(3, 3)) + 4 * np.eye(3)
    b = rng.normal(size=(6, 3))
    xlo, xhi, ok = solve(a, a, b, b)  # one matrix, six right-hand sides
    assert xlo.shape == (6, 3) and ok.all()
    for i in range(6):
        ylo, yhi, _ = solve(a, a, b[i], b[i])
        np.testing.assert_array_equal(ylo, xlo[i])
        np.testing.assert_array_equal(yhi, xhi[i])
    # a batch of matrices times one shared vector, and one shared matrix (explicit)
    stack = np.stack([a, 2 * a])
    lo, hi = matmul(stack, stack, b[0], b[0])
    assert lo.shape == (2, 3)
    lo, hi = matmul(stack, stack, a, a, vector=False)
    assert lo.shape == (2, 3, 3)
    np.testing.assert_array_equal(lo[1], matmul(2 * a, 2 * a, a, a)[0])
    # a batch of vectors (one dimension fewer than the matrices)
    lo, hi = matmul_point(stack, b[:2], b[:2])
    assert lo.shape == (2, 3)
    np.testing.assert_array_equal(lo[1], matmul_point(2 * a, b[1], b[1])[0])


# --------------------------------------------------------------------------
# (e) the Interval view
# --------------------------------------------------------------------------

def test_interval_matmul_operator():
    m = Interval([[1.0, 2.0], [0.0, -1.0]], [[1.5, 2.0], [0.5, 1.0]])
    v = Interval([1.0, -1.0], [2.0, 1.0])
    mv = m @ v
    assert mv.shape == (2,)
    lo, hi = matmul(m.lo, m.hi, v.lo, v.hi)
    np.testing.assert_array_equal(mv.lo, lo)
    np.testing.assert_array_equal(mv.hi, hi)
    assert (m @ m).shape == (2, 2)
    assert (v @ m).shape == (2,)       # row vector times matrix
    d = v @ v                          # dot product: 0-d
    assert d.shape == ()
    assert d.contains(0.0) and d.contains(5.0) and not d.contains(5.5)  # [1,4] + [-1,1]
    # float arrays on either side are exact point matrices
    p = np.array([[2.0, 0.0], [0.0, 3.0]])
    assert (Interval(p) @ v).contains(np.array([4.0, 3.0])).all()
    left = p @ v
    assert isinstance(left, Interval) and left.contains(np.array([2.0, -3.0])).all()
    right = m @ np.array([1.0, 1.0])
    assert isinstance(right, Interval) and right.contains(np.array([3.0, 0.0])).all()
    # contains the float products of points
    rng = np.random.default_rng(0)
    for _ in range(20):
        a = pick_inside(rng, m.lo, m.hi)
        x = pick_inside(rng, v.lo, v.hi)
        assert_encloses((m @ Interval(x)).lo[:, None], (m @ Interval(x)).hi[:, None], frac_matmul(a, x[:, None]))
    with pytest.raises(ValueError):
        Interval(1.0, 2.0) @ v
    with pytest.raises(ValueError):
        m @ Interval([1.0, 2.0, 3.0])


def test_doctests():
    failures, _ = doctest.testmod(linalg)
    assert failures == 0
