"""The compiled kernels of the WFW's witness test (certify/wfw_kernels.py) against the numpy path and
against exact tensions.

The heuristics (centre facet test, affine tension Newton solve) must give the numpy path's floats up
to summation order; the INNER proof must prove the same boxes, and its tension enclosures must hold
the exact witness tensions (mpmath, 40 digits) at sampled poses and vertices.
"""
from __future__ import annotations

import mpmath
import numpy as np
import pytest

from certify.wfw import WFWClassifier, affine_margin_tensions, wrench_box_vertices
from certify.wfw_kernels import witness_inner
from intervalcdpr import interval as ia
from intervalcdpr.robot import load_robot

G = -9.81 * 3.0
CASES = {
    # IPAnema 1: a 3 kg payload's weight +-10 N, +-1 N m, tensions [1, 100] N (the frame benchmark's)
    "ipanema1": (([-10.0, -10.0, G - 10.0, -1.0, -1.0, -1.0], [10.0, 10.0, G + 10.0, 1.0, 1.0, 1.0]),
                 (1.0, 100.0), ([-2.0, -1.5, 0.0], [2.0, 1.5, 2.0])),
    "planar4-crossed": (([-5.0, -5.0, -1.0], [5.0, 5.0, 1.0]), (1.0, 20.0), ([-2.0, -2.0], [2.0, 2.0])),
}


def _classifier(name, kernel):
    wbox, t, _ = CASES[name]
    clf = WFWClassifier(load_robot(name), *t, wrench_box_vertices(*wbox), test="witness")
    clf.witness_kernel = kernel
    return clf


def _boxes(name, n, seed, widths=(0.025, 0.05, 0.1, 0.2)):
    lo, hi = (np.asarray(v, float) for v in CASES[name][2])
    rng = np.random.default_rng(seed)
    c = rng.uniform(lo, hi, size=(n, len(lo)))
    w = rng.choice(widths, size=(n, 1)) * rng.uniform(0.5, 1.0, size=(n, len(lo)))
    return c - w / 2, c + w / 2


@pytest.mark.parametrize("name", sorted(CASES))
def test_centre_facets_match_numpy(name):
    """The compiled centre test: the numpy violation to 1e-9 relative, the same sign where it is
    clear, the same direction (up to its scale) on almost every pose."""
    num, com = _classifier(name, "numpy"), _classifier(name, "compiled")
    lo, hi = _boxes(name, 1500, 1)
    Wf, _ = num._centre_geometry(ia.mid(lo, hi))
    c0, v0 = num._centre_facets(Wf)
    c1, v1 = com._centre_facets(Wf)
    scale = np.maximum(1.0, np.abs(v0))
    assert np.all(np.abs(v0 - v1) <= 1e-9 * scale)
    clear = np.abs(v0) > 1e-6
    assert clear.sum() > 1000 and np.array_equal(v0[clear] > 0, v1[clear] > 0)
    u0 = c0 / np.linalg.norm(c0, axis=1, keepdims=True)
    u1 = c1 / np.linalg.norm(c1, axis=1, keepdims=True)
    assert np.mean(np.abs(u0 - u1).max(axis=1) < 1e-9) > 0.99


@pytest.mark.parametrize("name", sorted(CASES))
def test_affine_newton_matches_numpy(name):
    """The compiled tension solve: every target balanced (W tau0 = T_c, W R = I), the numpy margin
    to 1e-5 N, and the reported margin the exact robust margin of the returned family."""
    clf = _classifier(name, "numpy")
    lo, hi = _boxes(name, 1500, 2)
    Wf, _ = clf._centre_geometry(ia.mid(lo, hi))
    _, viol = clf._centre_facets(Wf)
    Wf = Wf[viol <= 0]
    assert len(Wf) > 100
    Tc = np.broadcast_to(clf._centre_target, (len(Wf), clf.n))
    args = (Wf, Tc, clf._target_radius, clf.tmin, clf.tmax)
    t0, R0, s0 = affine_margin_tensions(*args)
    t1, R1, s1 = affine_margin_tensions(*args, kernel="compiled")
    assert np.abs(np.einsum("bnm,bm->bn", Wf, t1) - Tc).max() < 1e-9
    assert np.abs(Wf @ R1 - np.eye(clf.n)).max() < 1e-12
    assert np.abs(s0 - s1).max() < 1e-5
    s_check = (np.minimum(t1 - clf.tmin, clf.tmax - t1) - np.abs(R1) @ clf._target_radius).min(axis=1)
    assert np.array_equal(s_check, s1)
    with pytest.raises(ValueError, match="kernel"):
        affine_margin_tensions(*args, kernel="fortran")


def _attempts(clf, name, n, seed):
    """Boxes of feasible centre with a positive-margin family: (xlo, xhi, Wf, Lf, tau0, R)."""
    lo, hi = _boxes(name, n, seed)
    Wf, Lf = clf._centre_geometry(ia.mid(lo, hi))
    _, viol = clf._centre_facets(Wf)
    tau0, R, s = clf._affine_witness(Wf)
    k = (viol <= 0) & (s > 0)
    return lo[k], hi[k], Wf[k], Lf[k], tau0[k], R[k]


@pytest.mark.parametrize("name", sorted(CASES))
def test_witness_inner_proves_the_numpy_boxes(name):
    """The compiled INNER proof and the numpy one prove exactly the same boxes (some, not all)."""
    num = _classifier(name, "numpy")
    com = _classifier(name, "compiled")
    xlo, xhi, Wf, Lf, tau0, R = _attempts(num, name, 3000, 3)
    v0 = num._witness_inner(xlo, xhi, None, Wf, Lf, tau0, R)
    v1 = com._witness_inner(xlo, xhi, None, Wf, Lf, tau0, R)
    assert 20 < v0.sum() < len(v0)
    assert np.array_equal(v0, v1)


def _exact_tensions(clf, x, S, Fr, coef, off):
    """The witness family's tensions at the pose ``x`` for the target ``T_c + off`` in mpmath (the
    midpoint anchors, which are in the classifier's enclosures): basis (n,) and free (m - n,)."""
    a, r = ia.mid(clf.alo, clf.ahi), ia.mid(clf.rlo, clf.rhi)
    d, n = clf.dim, clf.n
    mp = mpmath.mpf

    def column(j):
        l = [mp(a[j, t]) - mp(x[t]) - mp(r[j, t]) for t in range(d)]
        q = [mp(a[j, t]) - mp(x[t]) for t in range(d)]
        if d == 2:
            mom = [mp(r[j, 0]) * q[1] - mp(r[j, 1]) * q[0]]
        else:
            mom = [mp(r[j, (k + 1) % 3]) * q[(k + 2) % 3] - mp(r[j, (k + 2) % 3]) * q[(k + 1) % 3] for k in range(3)]
        return l + mom, mpmath.sqrt(sum(v * v for v in l))

    T = [mp(clf._centre_target[k]) + mp(off[k]) for k in range(n)]
    sigF = [mp(coef[0, c]) + sum(mp(coef[1 + k, c]) * mp(off[k]) for k in range(n)) for c in range(len(Fr))]
    b = list(T)
    tF = []
    for c, j in enumerate(Fr):
        col, L = column(j)
        b = [bi - ci * sigF[c] for bi, ci in zip(b, col)]
        tF.append(sigF[c] * L)
    cols = [column(j) for j in S]
    A = mpmath.matrix([[cols[c][0][i] for c in range(n)] for i in range(n)])
    sig = mpmath.lu_solve(A, mpmath.matrix(b))
    return [sig[c] * cols[c][1] for c in range(n)], tF


@pytest.mark.parametrize("name", sorted(CASES))
def test_witness_inner_enclosures_hold_exact_tensions(name):
    """At poses sampled in boxes the compiled proof certified (corners included) and at sampled
    vertices, the exact tensions of the witness family (mpmath, 40 digits) lie in the kernel's
    enclosures, which lie in [tmin, tmax]."""
    mpmath.mp.dps = 40
    clf = _classifier(name, "compiled")
    xlo, xhi, Wf, Lf, tau0, R = _attempts(clf, name, 1500, 4)
    S, Fr, coef = clf._witness_family(Wf, Lf, tau0, R)
    ok, (sl, sh), (fl, fh) = witness_inner(xlo, xhi, S, Fr, coef, clf._centre_target, clf._vertex_offsets,
                                           clf.alo, clf.ahi, clf.rlo, clf.rhi, clf.Elo, clf.Ehi, clf.tmin,
                                           clf.tmax)
    idx = np.flatnonzero(ok)
    assert len(idx) >= 10
    rng = np.random.default_rng(5)
    checked = 0
    for b in idx[:12]:
        corner = np.where(rng.random(clf.dim) < 0.5, xlo[b], xhi[b])
        for x in (corner, rng.uniform(xlo[b], xhi[b])):
            for v in rng.choice(len(clf._vertex_offsets), size=4, replace=False):
                tS, tF = _exact_tensions(clf, x, S[b], Fr[b], coef[b], clf._vertex_offsets[v])
                for c in range(clf.n):
                    assert sl[b, c, v] <= tS[c] <= sh[b, c, v]
                for c in range(len(Fr[b])):
                    assert fl[b, c, v] <= tF[c] <= fh[b, c, v]
                checked += 1
    assert checked >= 80
    assert np.all(sl[idx] >= clf.tmin[0]) and np.all(sh[idx] <= clf.tmax[0])


@pytest.mark.parametrize("name", sorted(CASES))
def test_normal_outer_proves_the_numpy_boxes(name):
    """The compiled OUTER proof and the numpy one prove exactly the same boxes (some, not all) with
    the centre's most violated direction, and each proven box has its support bound below c . T_p
    at every sampled pose (float support at the pose, its columns from certify.wfw.wrench_matrix)."""
    from certify.wfw import wrench_matrix

    num = _classifier(name, "numpy")
    com = _classifier(name, "compiled")
    lo, hi = _boxes(name, 3000, 6)
    Wf, _ = num._centre_geometry(ia.mid(lo, hi))
    cdir, viol = num._centre_facets(Wf)
    k = viol > 0
    lo, hi, cdir = lo[k], hi[k], cdir[k]
    v0 = num._normal_outer(lo, hi, None, cdir)
    v1 = com._normal_outer(lo, hi, None, cdir)
    assert 20 < v0.sum() < len(v0)
    assert np.array_equal(v0, v1)
    rng = np.random.default_rng(7)
    idx = np.flatnonzero(v1)[:200]
    x = rng.uniform(lo[idx], hi[idx])
    a = np.einsum("bn,bnm->bm", cdir[idx], wrench_matrix(load_robot(name), x))
    support = np.maximum(a * com.tmax, a * com.tmin).sum(axis=1)
    assert np.all(support < (cdir[idx] @ com.V.T).max(axis=1))


def test_outer_proof_refuses_a_feasible_box_where_the_cubed_length_underflows():
    """A planar 4-cable point (anchors at the unit square's corners) in the box [1e-110, 2e-110]²:
    the zero wrench is balanced there by tensions (2√2, 1, √2, 1) in [1, 10], so the box is not
    OUTER. Its cable lengths are positive but L³ underflows to a lower end 0, and a division by
    it once read an empty interval that proved OUTER; neither proof may claim it."""
    import types

    from certify.wfw_kernels import normal_outer
    m, n, d = 4, 3, 2
    A = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    r = np.zeros((m, d))
    E = np.zeros((n, m, d))
    E[0, :, 0], E[1, :, 1] = -1.0, -1.0
    tmin, tmax = np.full(m, 1.0), np.full(m, 10.0)
    V = np.zeros((1, n))
    xlo, xhi = np.full((1, 2), 1e-110), np.full((1, 2), 2e-110)
    c = np.array([[1.0, -1.0, 0.0]])
    x = np.full(2, 1.5e-110)                     # the independent check: a balancing tension vector
    u = (A - x) / np.linalg.norm(A - x, axis=1)[:, None]
    t = np.array([2 * np.sqrt(2), 1.0, np.sqrt(2), 1.0])
    assert np.max(np.abs(u.T @ t)) < 1e-12 and np.all((t >= tmin) & (t <= tmax))
    out = normal_outer(xlo, xhi, c, V, A, A.copy(), r, r.copy(), E, E.copy(), tmin, tmax)[0]
    assert not out.any()
    ref = types.SimpleNamespace(witness_kernel="numpy", dim=d, alo=A, ahi=A.copy(), rlo=r, rhi=r.copy(), Elo=E,
                                Ehi=E.copy(), tmin=tmin, tmax=tmax, V=V)
    ref._columns_and_lengths = types.MethodType(WFWClassifier._columns_and_lengths, ref)
    assert not WFWClassifier._normal_outer(ref, xlo, xhi, None, c).any()
