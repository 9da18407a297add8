"""Certified inertia of symmetric interval matrices (``linalg.certify_inertia``).

* matrices ``Q diag(λ) Qᵀ`` with known signs, thin and thickened (Weyl: a
  symmetric perturbation with entries ≤ δ has 2-norm ≤ nδ, so the inertia is
  known while nδ < min |λ|);
* sets containing an exactly singular symmetric matrix (integer matrices
  ``C D Cᵀ`` with a zero in D, exact in floats) or two members of different
  inertia (the segment between them holds a singular one) are never certified;
* random thick sets: whenever certified, every sampled symmetric member and
  sampled vertex has that inertia by ``numpy.linalg.eigvalsh``.
"""
from __future__ import annotations

import doctest

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from intervalcdpr import linalg
from intervalcdpr.linalg import certify_inertia

SETTINGS = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
FEW = settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def orthogonal(n: int, seed: int) -> np.ndarray:
    q, r = np.linalg.qr(np.random.default_rng(seed).standard_normal((n, n)))
    return q * np.sign(np.diag(r))


def with_eigenvalues(lam, seed: int) -> np.ndarray:
    q = orthogonal(len(lam), seed)
    a = q @ np.diag(lam) @ q.T
    return 0.5 * (a + a.T)


def inertia(a: np.ndarray, tol: float = 0.0) -> tuple[int, int]:
    w = np.linalg.eigvalsh(a)
    return int(np.sum(w > tol)), int(np.sum(w < -tol))


def sym_sample(lo, hi, rng) -> np.ndarray:
    """A random symmetric member of [lo, hi] (symmetric bounds), uniform on the upper triangle."""
    u = rng.uniform(size=lo.shape)
    u = np.triu(u) + np.triu(u, 1).T
    return lo + u * (hi - lo)


def sym_vertex(lo, hi, rng) -> np.ndarray:
    b = rng.integers(0, 2, size=lo.shape).astype(bool)
    b = np.triu(b) | np.triu(b, 1).T
    return np.where(b, hi, lo)


eigen_lists = st.lists(
    st.tuples(st.booleans(), st.floats(0.1, 10.0)), min_size=1, max_size=7
).map(lambda xs: np.array([m if p else -m for p, m in xs]))


# --------------------------------------------------------------------------
# basics
# --------------------------------------------------------------------------

def test_doctest():
    finder = doctest.DocTestFinder()
    runner = doctest.DocTestRunner()
    for t in finder.find(linalg.certify_inertia, "certify_inertia", globs={"np": np, "certify_inertia": certify_inertia}):
        runner.run(t)
    assert runner.failures == 0


def test_small_known():
    assert certify_inertia(np.eye(3), np.eye(3)) == (3, 0)
    assert certify_inertia(-np.eye(2), -np.eye(2)) == (0, 2)
    a = np.diag([1.0, -2.0, 3.0])
    assert certify_inertia(a, a) == (2, 1)
    # a KKT-like saddle: [[1, 1], [1, 0]] has eigenvalues (1 ± √5)/2
    k = np.array([[1.0, 1.0], [1.0, 0.0]])
    assert certify_inertia(k - 1e-6, k + 1e-6) == (1, 1)


def test_singular_and_degenerate_inputs():
    z = np.zeros((3, 3))
    assert certify_inertia(z, z) == (-1, -1)
    s = np.array([[1.0, 2.0], [2.0, 4.0]])          # det 0
    assert certify_inertia(s, s) == (-1, -1)
    a = np.eye(2)
    assert certify_inertia(a - 2.0, a + 2.0) == (-1, -1)  # contains 0
    lo, hi = np.eye(2), np.eye(2).copy()
    hi[0, 1] = np.inf
    assert certify_inertia(lo, hi) == (2, 0)          # the symmetric members are I only
    hi[1, 0] = np.inf
    assert certify_inertia(lo, hi) == (-1, -1)
    lo2, hi2 = np.eye(2), np.eye(2)
    lo2 = lo2.copy(); lo2[0, 0] = 2.0                # empty entry
    assert certify_inertia(lo2, hi2) == (-1, -1)
    # no symmetric member: [A]_01 and [A]_10 disjoint
    lo3 = np.array([[1.0, 0.5], [-0.5, 1.0]])
    hi3 = np.array([[1.0, 0.6], [-0.4, 1.0]])
    assert certify_inertia(lo3, hi3) == (-1, -1)
    # n = 0
    assert certify_inertia(np.zeros((0, 0)), np.zeros((0, 0))) == (0, 0)
    with pytest.raises(ValueError):
        certify_inertia(np.zeros((2, 3)), np.zeros((2, 3)))
    with pytest.raises(ValueError):
        certify_inertia(np.zeros((2, 2)), np.zeros((3, 3)))


def test_nonsymmetric_bounds_use_the_symmetric_members():
    # [A] ∩ [A]ᵀ is the point matrix [[2, 1], [1, -1]]
    lo = np.array([[2.0, 1.0], [0.0, -1.0]])
    hi = np.array([[2.0, 3.0], [1.0, -1.0]])
    assert certify_inertia(lo, hi) == (1, 1)


def test_batched_shapes_and_items_agree():
    rng = np.random.default_rng(7)
    mats = []
    for i in range(12):
        n_neg = i % 5
        lam = np.concatenate([-rng.uniform(0.5, 3, n_neg), rng.uniform(0.5, 3, 4 - n_neg)])
        mats.append(with_eigenvalues(lam, i))
    a = np.array(mats).reshape(3, 4, 4, 4)
    d = 1e-3
    p, q = certify_inertia(a - d, a + d)
    assert p.shape == (3, 4) and q.shape == (3, 4)
    for idx in np.ndindex(3, 4):
        assert (p[idx], q[idx]) == certify_inertia(a[idx] - d, a[idx] + d)
        assert (p[idx], q[idx]) == inertia(a[idx])
    # one uncertifiable item does not spoil the others
    b = a.reshape(12, 4, 4).copy()
    b[5] = 0.0
    p, q = certify_inertia(b - d, b + d)
    assert (p[5], q[5]) == (-1, -1)
    assert all((p[i], q[i]) == inertia(b[i]) for i in range(12) if i != 5)
    zp, zq = certify_inertia(np.zeros((2, 0, 0)), np.zeros((2, 0, 0)))
    assert zp.shape == (2,) and (zp == 0).all() and (zq == 0).all()


# --------------------------------------------------------------------------
# known inertia
# --------------------------------------------------------------------------

@SETTINGS
@given(eigen_lists, st.integers(0, 2**31 - 1))
def test_known_inertia_thin_and_thick(lam, seed):
    n = lam.size
    a = with_eigenvalues(lam, seed)
    known = (int(np.sum(lam > 0)), int(np.sum(lam < 0)))
    # float error of the construction is ~1e-14, far below min |λ| = 0.1
    assert certify_inertia(a, a) == known
    m = float(np.min(np.abs(lam)))
    # enclosure radius of Vᵀ[E]V per row ≤ n · nδ: certification guaranteed
    d = m / (4 * n * n)
    assert certify_inertia(a - d, a + d) == known
    # Weyl: still the known inertia; the test may or may not prove it
    d = m / (2 * n)
    got = certify_inertia(a - d, a + d)
    assert got in (known, (-1, -1))


@SETTINGS
@given(st.integers(1, 6), st.integers(0, 2**31 - 1), st.integers(0, 3))
def test_sets_with_a_singular_member_are_never_certified(n, seed, mode):
    rng = np.random.default_rng(seed)
    c = rng.integers(-3, 4, size=(n, n)).astype(float)
    dvals = rng.integers(-3, 4, size=n).astype(float)
    dvals[rng.integers(0, n)] = 0.0
    s = c @ np.diag(dvals) @ c.T                    # exact: small integers
    assert np.array_equal(s, s.T)
    if mode == 0:                                    # the point matrix itself
        lo, hi = s, s
    elif mode == 1:                                  # thickened
        r = rng.uniform(0, 1e-3, size=(n, n))
        r = r + r.T
        lo, hi = s - r, s + r
    elif mode == 2:                                  # hull with another symmetric matrix
        t = rng.integers(-5, 6, size=(n, n)).astype(float)
        t = t + t.T
        lo, hi = np.minimum(s, t), np.maximum(s, t)
    else:                                            # a thin shell around it, exact bounds
        lo, hi = s - 2.0 ** -40, s + 2.0 ** -40
    assert certify_inertia(lo, hi) == (-1, -1)


@FEW
@given(eigen_lists, eigen_lists, st.integers(0, 2**31 - 1))
def test_hull_of_two_different_inertias_is_never_certified(l1, l2, seed):
    n = min(l1.size, l2.size)
    l1, l2 = l1[:n], l2[:n]
    a, b = with_eigenvalues(l1, seed), with_eigenvalues(l2, seed + 1)
    if inertia(a) == inertia(b):
        b = -b if inertia(-b) != inertia(a) else b
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    got = certify_inertia(lo, hi)
    if inertia(a) != inertia(b):
        assert got == (-1, -1)
    else:
        assert got in (inertia(a), (-1, -1))


@SETTINGS
@given(st.integers(1, 7), st.integers(0, 2**31 - 1), st.floats(-6, 0), st.floats(-2, 3))
def test_certified_agrees_with_sampled_members(n, seed, log_rad, log_scale):
    rng = np.random.default_rng(seed)
    scale = 10.0 ** log_scale
    c = rng.standard_normal((n, n)) * scale
    c = 0.5 * (c + c.T)
    r = rng.uniform(0, 1, (n, n)) * scale * 10.0 ** log_rad
    r = 0.5 * (r + r.T)
    lo, hi = c - r, c + r
    got = certify_inertia(lo, hi)
    if got == (-1, -1):
        return
    assert got[0] + got[1] == n
    for _ in range(10):
        assert inertia(sym_sample(lo, hi, rng)) == got
        assert inertia(sym_vertex(lo, hi, rng)) == got
    assert inertia(lo) == got and inertia(hi) == got


def test_certifies_typical_kkt_saddle():
    """Bordered matrices [[H, G], [Gᵀ, 0]] with G of full rank: inertia (p + k, q + k)."""
    rng = np.random.default_rng(3)
    for k in range(1, 6):
        h = with_eigenvalues(rng.uniform(0.5, 2.0, 6) * rng.choice([-1, 1], 6), k)
        g = rng.standard_normal((6, k))
        kkt = np.block([[h, g], [g.T, np.zeros((k, k))]])
        z = np.linalg.svd(g.T)[2][k:].T
        p, q = inertia(z.T @ h @ z)
        assert certify_inertia(kkt - 1e-9, kkt + 1e-9) == (p + k, q + k)
