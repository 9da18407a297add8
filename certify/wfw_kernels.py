"""Compiled (numba) kernels of the WFW's witness test: its float heuristics and its two proofs, box by box.

The witness test (:class:`certify.wfw.WFWClassifier`, ``test="witness"``) is the numpy computation
of :mod:`certify.wfw` written here for one box at a time, so a batch costs a few thousand float
operations per box and no numpy call:

* heuristics (they choose what to try and prove nothing): :func:`centre_facets`, the float
  hyperplane test at each box centre (every facet normal of the available wrench set, the direction
  of largest violation), and :func:`affine_tension_newton`, the damped Newton iterations of
  :func:`certify.wfw.affine_margin_tensions`. Their floats are the numpy path's up to summation
  order (and the line search stops at the maximum of its concave objective instead of trying the
  smaller steps too); a different float here can only change which proof is tried on a box;
* proofs: :func:`witness_inner` (INNER: the second-order tension forms of
  :meth:`certify.wfw.WFWClassifier._basis_tension_forms` and :meth:`~certify.wfw.WFWClassifier._witness_inner`)
  and :func:`normal_outer` (OUTER: :meth:`~certify.wfw.WFWClassifier._normal_outer`). Every
  outward-rounded step is the numpy step with the scalar kernels of :mod:`intervalcdpr.compiled`
  (the same rounding and zero rules as :mod:`intervalcdpr.interval`); the only floats that differ are
  heuristic (the preconditioner ``C ~ mid(A)^-1`` by Gauss-Jordan instead of LAPACK, the float guess
  ``C mid(b)``, sums of ``_dot_point`` in another order, covered by its a-priori bound), so a proof
  shows the same thing and the verdicts match the numpy path's (``tests/test_wfw_kernels.py``: the
  same boxes proven, and exact tensions from mpmath inside the kernel's enclosures).

The numpy path stays as the reference (``WFWClassifier.witness_kernel = "numpy"``). Compiled
with the options of :mod:`intervalcdpr.compiled` (no fast-math, numba's cache, numpy's error model);
the first run after a change of this file compiles them (18-21 s of CPU measured, the numba import
included), later processes load them from the cache (0.6 s measured).
"""
from __future__ import annotations

import numpy as np

from intervalcdpr.compiled import jit as _jit  # the compiled tier's one way to compile

__all__ = ["FacetTables", "centre_facets", "affine_tension_newton", "witness_inner",
           "normal_outer"]


class FacetTables:
    """The flat tables of a :class:`certify.wfw._MinorPlan` for :func:`centre_facets`: the Laplace
    expansion of :meth:`certify.wfw._MinorPlan.normals_float` as flat arrays. Level ``k`` (``k = 2 ..
    n-1``) forms ``M_k[i] = sum_t sign_k[t] W[wi[i, t]] M_{k-1}[mi[i, t]]``; level 1 is
    ``M_1 = W[w1]``; the normals are ``c[K, r] = top_sign[r] M_{n-1}[top[K, r]]``."""

    def __init__(self, plan):
        plan.normals_float(np.zeros((1, plan.n, plan.m)))         # builds the plan's flat tables
        flat = plan._flat
        self.n, self.m = plan.n, plan.m
        self.w1 = np.ascontiguousarray(flat[0][0].reshape(-1), dtype=np.int64)
        wi, mi, sg, start, width, rows = [], [], [], [0], [], []
        for w, mm, s in flat[1:]:
            k = w.shape[-1]
            wi.append(w.reshape(-1))
            mi.append(mm.reshape(-1))
            sg.append(np.asarray(s, float))
            start.append(start[-1] + w.size)
            width.append(k)
            rows.append(w.size // k)
        self.wi = np.concatenate(wi).astype(np.int64) if wi else np.zeros(0, np.int64)
        self.mi = np.concatenate(mi).astype(np.int64) if mi else np.zeros(0, np.int64)
        self.sign = np.concatenate(sg) if sg else np.zeros(0)
        self.start = np.array(start, dtype=np.int64)               # level k's terms: wi[start[k-2]:start[k-1]]
        self.width = np.array(width, dtype=np.int64)               # terms per entry of level k
        self.rows = np.array(rows, dtype=np.int64)                 # entries of level k
        self.sign_start = np.concatenate([[0], np.cumsum(width)]).astype(np.int64)   # level's signs
        self.top = np.ascontiguousarray(plan._flat_top, dtype=np.int64)
        self.top_sign = np.ascontiguousarray(plan._flat_sign, dtype=float)
        self.size = max([len(self.w1)] + rows)


def centre_facets(tab: FacetTables, Wf, tmin, tmax, V, box_centre, box_radius, is_box: bool):
    """For each float wrench matrix ``Wf`` (N, n, m): the direction of largest violation
    ``(max_p c . T_p - h(c)) / |c|`` among the facet normals ``+-c_I`` of the available wrench set and
    that violation (N,) (``h(c) = sum_j max(c . w_j tmax_j, c . w_j tmin_j)``; targets: the rows of
    ``V``, or when ``is_box`` the box ``box_centre +- box_radius``, maximized in closed form).
    The floats of :meth:`certify.wfw.WFWClassifier._centre_facets` up to summation order."""
    Wf = np.ascontiguousarray(Wf, dtype=np.float64)
    N = Wf.shape[0]
    cbest = np.empty((N, tab.n))
    viol = np.empty(N)
    _centre_facets_kernel(Wf.reshape(N, -1), tab.w1, tab.wi, tab.mi, tab.sign, tab.sign_start, tab.start, tab.width,
                          tab.rows, tab.top,
                          tab.top_sign, tab.size, np.ascontiguousarray(tmin, dtype=np.float64),
                          np.ascontiguousarray(tmax, dtype=np.float64), np.ascontiguousarray(V, dtype=np.float64),
                          np.ascontiguousarray(box_centre, dtype=np.float64),
                          np.ascontiguousarray(box_radius, dtype=np.float64), bool(is_box), cbest, viol)
    return cbest, viol


def _centre_facets_py(W, w1, wi, mi, sign, soff, start, width, rows, top, top_sign, size, tmin, tmax, V, bc, br, is_box,
                      cbest, viol):
    N, nm = W.shape
    K, n = top.shape
    m = nm // n
    P = V.shape[0]
    A = np.empty(size)
    B = np.empty(size)
    c = np.empty((K, n))
    vp = np.empty(K)
    vn = np.empty(K)
    nrm = np.empty(K)
    for b in range(N):
        w = W[b]
        for i in range(len(w1)):
            A[i] = w[w1[i]]
        cur, nxt = A, B
        for lv in range(len(width)):
            k = width[lv]
            s0 = start[lv]
            for i in range(rows[lv]):
                acc = 0.0
                for t in range(k):
                    q = s0 + i * k + t
                    acc += (w[wi[q]] * cur[mi[q]]) * sign[soff[lv] + t]
                nxt[i] = acc
            cur, nxt = nxt, cur
        for I in range(K):
            for r in range(n):
                c[I, r] = cur[top[I, r]] * top_sign[r]
        big = 0.0
        for I in range(K):
            hp = 0.0
            hm = 0.0
            for j in range(m):
                a = 0.0
                for r in range(n):
                    a += c[I, r] * w[r * m + j]
                hp += max(a * tmax[j], a * tmin[j])
                hm += max(-a * tmax[j], -a * tmin[j])
            if is_box:
                s1 = 0.0
                s2 = 0.0
                for r in range(n):
                    s1 += c[I, r] * bc[r]
                    s2 += abs(c[I, r]) * br[r]
                cvp = s1 + s2
                cvn = -s1 + s2
            else:
                cvp = -np.inf
                cvn = -np.inf
                for p in range(P):
                    s1 = 0.0
                    for r in range(n):
                        s1 += c[I, r] * V[p, r]
                    cvp = max(cvp, s1)
                    cvn = max(cvn, -s1)
            s2 = 0.0
            for r in range(n):
                s2 += c[I, r] * c[I, r]
            nrm[I] = np.sqrt(s2)
            big = max(big, nrm[I])
            vp[I] = cvp - hp
            vn[I] = cvn - hm
        best = -1
        bv = -np.inf
        sgn = 1.0
        for half in range(2):
            for I in range(K):
                if nrm[I] > 1e-12 * big:
                    v = (vp[I] if half == 0 else vn[I]) / nrm[I]
                else:
                    v = -np.inf
                if best < 0 or v > bv:
                    best, bv, sgn = I, v, (1.0 if half == 0 else -1.0)
        for r in range(n):
            cbest[b, r] = sgn * c[best, r]
        viol[b] = bv


_centre_facets_kernel = _jit(_centre_facets_py)


def affine_tension_newton(tc, Wp, Nb, r, tmin, tmax, iters, eps, mus):
    """The damped Newton iterations of :func:`certify.wfw.affine_margin_tensions` for each box, from
    its start ``tau0 = tc`` (B, m), ``R = Wp`` (B, m, n) along the null space ``Nb`` (B, m, k):
    returns ``(tau0, R)``, the floats of the numpy iterations up to summation order (the same
    smoothed barrier, step lengths and stages). Heuristic: nothing is proven with them."""
    B, m, n = Wp.shape
    tau0 = np.array(tc, dtype=np.float64, order="C")
    R = np.array(Wp, dtype=np.float64, order="C")
    it = np.asarray(iters, dtype=np.int64)
    ns = len(it)
    ep = np.array([float(eps[min(i, len(eps) - 1)]) for i in range(ns)])
    mu = np.array([float(mus[min(i, len(mus) - 1)]) for i in range(ns)])
    _newton_kernel(tau0, R, np.ascontiguousarray(Nb, dtype=np.float64), np.ascontiguousarray(r, dtype=np.float64),
                   np.ascontiguousarray(tmin, dtype=np.float64), np.ascontiguousarray(tmax, dtype=np.float64),
                   it, ep, mu)
    return tau0, R


def _slacks_py(tau0, R, s, e, r, tmin, tmax, phi, g):
    m, n = R.shape
    for j in range(m):
        spread = 0.0
        for i in range(n):
            p = np.sqrt(R[j, i] * R[j, i] + e * e)
            phi[j, i] = p
            spread += p * r[i]
        g[j] = tau0[j] - tmin[j] - spread - s
        g[m + j] = tmax[j] - tau0[j] - spread - s


_slacks = _jit(_slacks_py)


def _solve_py(H, x):
    """Solve ``H y = x`` in place (Gaussian elimination with partial pivoting, as LAPACK's gesv)."""
    q = H.shape[0]
    for col in range(q):
        piv = col
        best = abs(H[col, col])
        for i in range(col + 1, q):
            if abs(H[i, col]) > best:
                best, piv = abs(H[i, col]), i
        if piv != col:
            for j in range(q):
                H[col, j], H[piv, j] = H[piv, j], H[col, j]
            x[col], x[piv] = x[piv], x[col]
        d = H[col, col]
        for i in range(col + 1, q):
            f = H[i, col] / d
            if f != 0.0:
                for j in range(col + 1, q):
                    H[i, j] -= f * H[col, j]
                x[i] -= f * x[col]
    for i in range(q - 1, -1, -1):
        acc = x[i]
        for j in range(i + 1, q):
            acc -= H[i, j] * x[j]
        x[i] = acc / H[i, i]


_solve = _jit(_solve_py)


def _newton_py(tau0_all, R_all, Nb_all, r, tmin, tmax, iters, eps, mus):
    B, m, n = R_all.shape
    k = Nb_all.shape[2]
    q = k * (n + 1) + 1
    scale = 0.0
    for j in range(m):
        scale = max(scale, tmax[j] - tmin[j])
    scale += 1.0
    steps = np.array([1.0, 0.5, 0.25, 0.1, 0.03, 0.01, 0.001, 0.0])
    phi = np.empty((m, n))
    g = np.empty(2 * m)
    ig = np.empty(2 * m)
    u = np.empty(q)
    H = np.empty((q, q))
    grad = np.empty(q)
    dt = np.empty(m)
    dR = np.empty((m, n))
    ta = np.empty(m)
    Ra = np.empty((m, n))
    pa = np.empty((m, n))
    ga = np.empty(2 * m)
    for b in range(B):
        tau0, R, Nb = tau0_all[b], R_all[b], Nb_all[b]
        _slacks(tau0, R, 0.0, eps[0], r, tmin, tmax, phi, g)
        s = np.inf
        for j in range(2 * m):
            s = min(s, g[j])
        s = s - 0.1 * scale
        for stage in range(len(iters)):
            mu, e = scale * mus[stage], eps[stage]
            if stage:
                _slacks(tau0, R, s, e, r, tmin, tmax, phi, g)
                gmin = np.inf
                for j in range(2 * m):
                    gmin = min(gmin, g[j])
                s = min(s, s + gmin - 1e-3 * scale)
            for _ in range(iters[stage]):
                _slacks(tau0, R, s, e, r, tmin, tmax, phi, g)
                for j in range(2 * m):
                    ig[j] = 1.0 / g[j]
                # the rows of G: [Nb_j, dl_j, -1] (lower bound j) and [-Nb_j, dl_j, -1] (upper bound j)
                # with dl_j = d spread_j / d lam; grad = mu G^T ig and H = mu G^T diag(ig^2) G taken
                # over the pairs (the upper triangle, then mirrored)
                for a in range(q):
                    grad[a] = 0.0
                H[:, :] = 0.0
                for j in range(m):
                    for i in range(n):
                        dl = -(R[j, i] / phi[j, i]) * r[i]
                        for l in range(k):
                            u[k + i * k + l] = dl * Nb[j, l]
                    u[q - 1] = -1.0
                    for l in range(k):
                        u[l] = Nb[j, l]
                    sp = ig[j] + ig[m + j]
                    sd = ig[j] - ig[m + j]
                    for l in range(k):
                        grad[l] += u[l] * sd
                    for a in range(k, q):
                        grad[a] += u[a] * sp
                    p2 = ig[j] * ig[j] + ig[m + j] * ig[m + j]
                    d2 = ig[j] * ig[j] - ig[m + j] * ig[m + j]
                    for a in range(k):
                        for c in range(a, k):
                            H[a, c] += p2 * (u[a] * u[c])
                        for c in range(k, q):
                            H[a, c] += d2 * (u[a] * u[c])
                    for a in range(k, q):
                        ua = p2 * u[a]
                        for c in range(a, q):
                            H[a, c] += ua * u[c]
                for a in range(q):
                    grad[a] *= mu
                grad[q - 1] += 1.0
                for a in range(q):
                    for c in range(a, q):
                        H[a, c] *= mu
                        H[c, a] = H[a, c]
                for i in range(n):
                    for j in range(m):
                        p3 = phi[j, i] * phi[j, i] * phi[j, i]
                        wj = mu * (e * e / p3) * r[i] * (ig[j] + ig[m + j])
                        for l1 in range(k):
                            for l2 in range(k):
                                H[k + i * k + l1, k + i * k + l2] += wj * (Nb[j, l1] * Nb[j, l2])
                for a in range(q):
                    H[a, a] += 1e-12 * scale
                _solve(H, grad)                         # grad is now the step dz
                for j in range(m):
                    acc = 0.0
                    for l in range(k):
                        acc += Nb[j, l] * grad[l]
                    dt[j] = acc
                    for i in range(n):
                        acc = 0.0
                        for l in range(k):
                            acc += Nb[j, l] * grad[k + i * k + l]
                        dR[j, i] = acc
                best, val = 0.0, -np.inf
                for a in steps:
                    sa = s + a * grad[q - 1]
                    for j in range(m):
                        ta[j] = tau0[j] + a * dt[j]
                        for i in range(n):
                            Ra[j, i] = R[j, i] + a * dR[j, i]
                    _slacks(ta, Ra, sa, e, r, tmin, tmax, pa, ga)
                    ok = True
                    for j in range(2 * m):
                        if not ga[j] > 0:
                            ok = False
                            break
                    lg = 0.0
                    if ok:
                        for j in range(2 * m):
                            lg += np.log(ga[j])
                    f = sa + mu * lg if ok else -np.inf
                    if f > val:
                        best, val = a, f
                    elif f < val:
                        # f is concave along the step (a concave barrier of concave slacks) and the
                        # steps are taken in decreasing order: past its maximum it only decreases
                        break
                s = s + best * grad[q - 1]
                for j in range(m):
                    tau0[j] += best * dt[j]
                    for i in range(n):
                        R[j, i] += best * dR[j, i]


_newton_kernel = _jit(_newton_py)


# ---------------------------------------------------------------------------------------------
# the INNER proof of the witness test, box by box (outward-rounded scalar interval kernels)
# ---------------------------------------------------------------------------------------------

from intervalcdpr import rounding as _rounding  # noqa: E402
from intervalcdpr.compiled import add as _iadd  # noqa: E402
from intervalcdpr.compiled import div_regular as _idiv_regular  # noqa: E402
from intervalcdpr.compiled import fmax as _fmax  # noqa: E402
from intervalcdpr.compiled import fmin as _fmin  # noqa: E402
from intervalcdpr.compiled import isqrt as _isqrt  # noqa: E402
from intervalcdpr.compiled import midpoint as _midpoint  # noqa: E402
from intervalcdpr.compiled import mul as _imul  # noqa: E402
from intervalcdpr.compiled import mul_point as _mul_point  # noqa: E402
from intervalcdpr.compiled import sqr as _isqr  # noqa: E402
from intervalcdpr.compiled import sub as _isub  # noqa: E402

_up_nonneg = _jit(_rounding.up_nonneg)
_U = 2.0 ** -53
_COND_MAX = 1e14


def _columns_py(xlo, xhi, alo, ahi, rlo, rhi, Wlo, Whi, Llo, Lhi, dl, dh):
    """:meth:`certify.wfw.WFWClassifier._columns_and_lengths` of one box: the non-normalized columns
    ``W`` (n, m) and lengths ``L`` (m,), the same interval operations in the same order (``dl``,
    ``dh``: scratch of length d)."""
    m, d = alo.shape
    for j in range(m):
        slo, shi = 0.0, 0.0
        for t in range(d):
            dl[t], dh[t] = _isub(alo[j, t], ahi[j, t], xlo[t], xhi[t])
            llo, lhi = _isub(dl[t], dh[t], rlo[j, t], rhi[j, t])
            Wlo[t, j], Whi[t, j] = llo, lhi
            qlo, qhi = _isqr(llo, lhi)
            if t == 0:
                slo, shi = qlo, qhi
            else:
                slo, shi = _iadd(slo, shi, qlo, qhi)
        Llo[j], Lhi[j] = _isqrt(slo, shi)
        if d == 2:
            p1 = _imul(rlo[j, 0], rhi[j, 0], dl[1], dh[1])
            p2 = _imul(rlo[j, 1], rhi[j, 1], dl[0], dh[0])
            Wlo[2, j], Whi[2, j] = _isub(p1[0], p1[1], p2[0], p2[1])
        else:
            for row in range(3):
                i, k = (row + 1) % 3, (row + 2) % 3          # (1, 2), (2, 0), (0, 1)
                p1 = _imul(rlo[j, i], rhi[j, i], dl[k], dh[k])
                p2 = _imul(rlo[j, k], rhi[j, k], dl[i], dh[i])
                Wlo[3 + row, j], Whi[3 + row, j] = _isub(p1[0], p1[1], p2[0], p2[1])


_columns = _jit(_columns_py)


def _box_and_centre_columns_py(xlo, xhi, xm, alo, ahi, rlo, rhi, Wlo, Whi, Llo, Lhi, Mlo, Mhi, Lmlo, Lmhi, s1, s2):
    """The box's centre ``xm``, the cables' columns and lengths over the box (``W``, ``L``) and at
    ``xm`` (``M``, ``Lm``); whether every length over the box is proven positive (the proofs
    divide by it)."""
    for t in range(xlo.shape[0]):
        xm[t] = _midpoint(xlo[t], xhi[t])
    _columns(xlo, xhi, alo, ahi, rlo, rhi, Wlo, Whi, Llo, Lhi, s1, s2)
    _columns(xm, xm, alo, ahi, rlo, rhi, Mlo, Mhi, Lmlo, Lmhi, s1, s2)
    for j in range(Llo.shape[0]):
        if not Llo[j] > 0:
            return False
    return True


_box_and_centre_columns = _jit(_box_and_centre_columns_py)


def _inverse_bound_py(Alo, Ahi, C, rows, given):
    """:meth:`certify.wfw.WFWClassifier._inverse_bound` of one matrix: unless ``given``, ``C`` (n, n) is
    set to a float inverse of ``mid([A])`` (Gauss-Jordan, partial pivoting; heuristic); ``rows`` (n,)
    receives upper bounds of the row sums of ``|I - C A|`` over ``[A]``; returns ``rho`` (their
    maximum; ``inf`` when ``C`` failed: singular, non-finite or ``|M| |C| > 1e14``)."""
    n = Alo.shape[0]
    good = True
    if not given:
        Mx = np.empty((n, 2 * n))
        for i in range(n):
            for j in range(n):
                Mx[i, j] = _midpoint(Alo[i, j], Ahi[i, j])
                Mx[i, n + j] = 1.0 if i == j else 0.0
        norm_m = 0.0
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += abs(Mx[i, j])
            norm_m = max(norm_m, s)
        for col in range(n):
            piv = col
            best = abs(Mx[col, col])
            for i in range(col + 1, n):
                if abs(Mx[i, col]) > best:
                    best, piv = abs(Mx[i, col]), i
            if not best > 0.0:
                good = False
                break
            if piv != col:
                for j in range(2 * n):
                    Mx[col, j], Mx[piv, j] = Mx[piv, j], Mx[col, j]
            dv = Mx[col, col]
            for j in range(2 * n):
                Mx[col, j] /= dv
            for i in range(n):
                if i != col:
                    f = Mx[i, col]
                    if f != 0.0:
                        for j in range(2 * n):
                            Mx[i, j] -= f * Mx[col, j]
        norm_c = 0.0
        for i in range(n):
            s = 0.0
            for j in range(n):
                C[i, j] = Mx[i, n + j] if good else (1.0 if i == j else 0.0)
                s += abs(C[i, j])
            # not max(): Python's max drops a NaN second argument, inv_mid refuses a NaN inverse
            if not s <= norm_c:
                norm_c = s
        if not (np.isfinite(norm_c) and norm_m * norm_c <= _COND_MAX):
            good = False
            for i in range(n):
                for j in range(n):
                    C[i, j] = 1.0 if i == j else 0.0
    rho = 0.0
    for i in range(n):
        acc = 0.0
        for j in range(n):
            plo, phi = 0.0, 0.0
            for l in range(n):
                tlo, thi = _mul_point(C[i, l], Alo[l, j], Ahi[l, j])
                if l == 0:
                    plo, phi = tlo, thi
                else:
                    plo, phi = _iadd(plo, phi, tlo, thi)
            e = 1.0 if i == j else 0.0
            rlo, rhi = _isub(e, e, plo, phi)
            mg = max(abs(rlo), abs(rhi))
            acc = mg if j == 0 else _up_nonneg(acc + mg)
        rows[i] = acc
        if not acc <= rho:          # a NaN row sum makes rho NaN, so the test below fails
            rho = acc
    if not good or not rho < 1.0:
        return np.inf
    return rho


_inverse_bound = _jit(_inverse_bound_py)


def _apply_inverse_py(C, rows, rho, glo, ghi, ylo, yhi):
    """:meth:`certify.wfw.WFWClassifier._apply_inverse` of one vector: ``[y]`` (n,) encloses ``A^-1 g``
    for every ``A`` of :func:`_inverse_bound`'s set and ``g`` in ``[g]`` (``rho < 1``)."""
    n = C.shape[0]
    big = 0.0
    for i in range(n):
        lo, hi = 0.0, 0.0
        for l in range(n):
            tlo, thi = _mul_point(C[i, l], glo[l], ghi[l])
            if l == 0:
                lo, hi = tlo, thi
            else:
                lo, hi = _iadd(lo, hi, tlo, thi)
        ylo[i], yhi[i] = lo, hi
        mg = max(abs(lo), abs(hi))
        if mg > big or mg != mg:
            big = mg
    den = _isub(1.0, 1.0, rho, rho)[0]                 # <= 1 - rho
    eta = _idiv_regular(big, big, den, den)[1] if den > 0 else np.inf
    for i in range(n):
        rad = _up_nonneg(rows[i] * eta)
        ylo[i], yhi[i] = _iadd(ylo[i], yhi[i], -rad, rad)


_apply_inverse = _jit(_apply_inverse_py)


def _dot_bound_py(zlo, zhi, v, n2):
    """``_dot_point`` of one interval vector and one float vector: ``sum_k z_k v_k`` enclosed by the
    float sums and the a-priori bound ``gamma_{n2} sum |terms|`` (any summation order)."""
    lo, hi, s = 0.0, 0.0, 0.0
    for k in range(len(v)):
        vp, vn = max(v[k], 0.0), min(v[k], 0.0)
        lo += zlo[k] * vp + zhi[k] * vn
        hi += zhi[k] * vp + zlo[k] * vn
        s += max(abs(zlo[k]), abs(zhi[k])) * abs(v[k])
    gamma = n2 * _U / (1 - n2 * _U)
    err = s * (gamma * 1.01) + 1e-290
    return lo - err, hi + err


_dot_bound = _jit(_dot_bound_py)


def witness_inner(xlo, xhi, S, Fr, coef, centre_target, offsets, alo, ahi, rlo, rhi, Elo, Ehi, tmin, tmax):
    """The INNER proof of :meth:`certify.wfw.WFWClassifier._witness_inner`, box by box: ``ok`` (N,) where
    every tension of the affine witness family lies in its bounds for every vertex and every pose of
    the box (the same second-order forms, outward-rounded with the scalar kernels of
    :mod:`intervalcdpr.compiled`). Also returns the enclosures: basis tensions ``(N, n, P)`` and free
    tensions ``(N, m - n, P)`` per vertex (lo, hi), valid where ``ok``."""
    N, d = xlo.shape
    n, P = offsets.shape[1], offsets.shape[0]
    F = Fr.shape[1]
    out = np.zeros(N, dtype=np.bool_)
    tS = (np.empty((N, n, P)), np.empty((N, n, P)))
    tF = (np.empty((N, F, P)), np.empty((N, F, P)))
    c = np.ascontiguousarray
    _witness_inner_kernel(c(xlo, dtype=np.float64), c(xhi, dtype=np.float64), c(S, dtype=np.int64),
                          c(Fr, dtype=np.int64), c(coef, dtype=np.float64), c(centre_target, dtype=np.float64),
                          c(offsets, dtype=np.float64), c(alo), c(ahi), c(rlo), c(rhi), c(Elo), c(Ehi),
                          c(tmin, dtype=np.float64), c(tmax, dtype=np.float64), out, *tS, *tF)
    return out, tS, tF


def _witness_inner_py(XLO, XHI, SS, FF, COEF, Tc, Voff, alo, ahi, rlo, rhi, Elo, Ehi, tmin, tmax, out,
                      tSlo, tShi, tFlo, tFhi):
    N, d = XLO.shape
    m = alo.shape[0]
    n = Elo.shape[0]
    F = FF.shape[1]
    P = n + 1                      # the targets of the family: T_c and the unit vectors
    NV = Voff.shape[0]
    Wlo, Whi = np.empty((n, m)), np.empty((n, m))
    Llo, Lhi = np.empty(m), np.empty(m)
    Mlo, Mhi = np.empty((n, m)), np.empty((n, m))
    Lmlo, Lmhi = np.empty(m), np.empty(m)
    Amlo, Amhi = np.empty((n, n)), np.empty((n, n))
    Axlo, Axhi = np.empty((n, n)), np.empty((n, n))
    C = np.empty((n, n))
    rows_m, rows_x = np.empty(n), np.empty(n)
    xm = np.empty(d)
    dlo, dhi = np.empty(d), np.empty(d)
    h = np.empty(d)
    blo, bhi = np.empty(n), np.empty(n)
    sg = np.empty(n)
    vlo, vhi = np.empty(n), np.empty(n)
    glo, ghi = np.empty(n), np.empty(n)
    sSlo, sShi = np.empty((P, n)), np.empty((P, n))
    Ylo, Yhi = np.empty((P, d, n)), np.empty((P, d, n))          # Y[p, k] = A(m)^-1 g_k
    Zlo, Zhi = np.empty((P, d, d, n)), np.empty((P, d, d, n))    # Z[p, q, k] = A(x)^-1 E_q Y_k
    LmSlo, LmShi = np.empty(n), np.empty(n)
    LXlo, LXhi = np.empty(n), np.empty(n)
    gmlo, gmhi = np.empty((d, n)), np.empty((d, n))
    dLlo, dLhi = np.empty(n), np.empty(n)
    rem = np.empty(n)
    NZ = n * (3 + d)
    Zvlo, Zvhi = np.empty((P, NZ)), np.empty((P, NZ))              # per target: centre, c1, rest, sX
    plo, phi = np.empty((NZ, NV)), np.empty((NZ, NV))
    n2 = 2 * n + 2
    for b in range(N):
        xlo, xhi = XLO[b], XHI[b]
        S, Fr, coef = SS[b], FF[b], COEF[b]
        if not np.all(np.isfinite(coef)):
            continue            # the family's coefficients are exact floats of the proof: NaN proves nothing
        if not _box_and_centre_columns(xlo, xhi, xm, alo, ahi, rlo, rhi, Wlo, Whi, Llo, Lhi, Mlo, Mhi, Lmlo, Lmhi,
                                       vlo, vhi):
            continue
        for i in range(n):
            for c in range(n):
                Amlo[i, c], Amhi[i, c] = Mlo[i, S[c]], Mhi[i, S[c]]
                Axlo[i, c], Axhi[i, c] = Wlo[i, S[c]], Whi[i, S[c]]
        rho_m = _inverse_bound(Amlo, Amhi, C, rows_m, False)
        if not rho_m < 1.0:
            continue
        rho_x = _inverse_bound(Axlo, Axhi, C, rows_x, True)
        if not rho_x < 1.0:
            continue
        for t in range(d):
            dlo[t], dhi[t] = _isub(xlo[t], xhi[t], xm[t], xm[t])
        # sig_S(m) of each target: b = T_p - sum_F l_j(m) sig_j, sig = sg + A(m)^-1 (b - A(m) sg)
        for p in range(P):
            for i in range(n):
                tv = Tc[i] if p == 0 else (1.0 if i == p - 1 else 0.0)
                blo[i], bhi[i] = tv, tv
            for c in range(F):
                s = coef[p, c]
                for i in range(n):
                    q = _imul(Mlo[i, Fr[c]], Mhi[i, Fr[c]], s, s)
                    blo[i], bhi[i] = _isub(blo[i], bhi[i], q[0], q[1])
            for i in range(n):
                acc = 0.0
                for j in range(n):
                    acc += C[i, j] * _midpoint(blo[j], bhi[j])
                # the guess sg is any float vector: a non-finite one is replaced (still sound)
                sg[i] = acc if np.isfinite(acc) else 0.0
            for c in range(n):
                s = sg[c]
                for i in range(n):
                    q = _imul(Amlo[i, c], Amhi[i, c], s, s)
                    blo[i], bhi[i] = _isub(blo[i], bhi[i], q[0], q[1])
            _apply_inverse(C, rows_m, rho_m, blo, bhi, vlo, vhi)
            for i in range(n):
                sSlo[p, i], sShi[p, i] = _iadd(sg[i], sg[i], vlo[i], vhi[i])
        # G_p = -sum_S sig_j(m) dl_j/dx - sum_F sig_j dl_j/dx (n, d); Y[p, k] = A(m)^-1 G_p[:, k]
        for p in range(P):
            for k in range(d):
                for i in range(n):
                    gl, gh = 0.0, 0.0
                    for c in range(n):
                        q = _imul(Elo[i, S[c], k], Ehi[i, S[c], k], sSlo[p, c], sShi[p, c])
                        gl, gh = _isub(gl, gh, q[0], q[1])
                    for c in range(F):
                        s = coef[p, c]
                        q = _imul(Elo[i, Fr[c], k], Ehi[i, Fr[c], k], s, s)
                        gl, gh = _isub(gl, gh, q[0], q[1])
                    glo[i], ghi[i] = gl, gh
                _apply_inverse(C, rows_m, rho_m, glo, ghi, Ylo[p, k], Yhi[p, k])
        # Z[p, q, k] = A(x)^-1 (E_q Y_k)
        for p in range(P):
            for q in range(d):
                for k in range(d):
                    for row in range(n):
                        el, eh = 0.0, 0.0
                        for c in range(n):
                            t2 = _imul(Elo[row, S[c], q], Ehi[row, S[c], q], Ylo[p, k, c], Yhi[p, k, c])
                            if c == 0:
                                el, eh = t2[0], t2[1]
                            else:
                                el, eh = _iadd(el, eh, t2[0], t2[1])
                        glo[row], ghi[row] = el, eh
                    _apply_inverse(C, rows_x, rho_x, glo, ghi, Zlo[p, q, k], Zhi[p, q, k])
        # lengths of the basis cables: L(m), grad L(m) = -l(m) / L(m), L(x) - L(m)
        for c in range(n):
            j = S[c]
            LmSlo[c], LmShi[c] = Lmlo[j], Lmhi[j]
            LXlo[c], LXhi[c] = Llo[j], Lhi[j]
            l1, h1 = 0.0, 0.0
            for t in range(d):
                if Lmlo[j] > 0:
                    gmlo[t, c], gmhi[t, c] = _idiv_regular(-Mhi[t, j], -Mlo[t, j], Lmlo[j], Lmhi[j])
                else:
                    gmlo[t, c], gmhi[t, c] = -np.inf, np.inf
                gx = _idiv_regular(-Whi[t, j], -Wlo[t, j], Llo[j], Lhi[j])
                q = _imul(gx[0], gx[1], dlo[t], dhi[t])
                l1, h1 = _iadd(l1, h1, q[0], q[1])
            nat = _isub(Llo[j], Lhi[j], Lmlo[j], Lmhi[j])
            dLlo[c], dLhi[c] = _fmax(l1, nat[0]), _fmin(h1, nat[1])
        d2 = 0.0
        for t in range(d):
            q = _isqr(dlo[t], dhi[t])
            d2 = q[1] if t == 0 else _iadd(0.0, d2, q[0], q[1])[1]
        for c in range(n):
            two = _imul(2.0, 2.0, LXlo[c], LXlo[c])
            rem[c] = _idiv_regular(d2, d2, two[0], two[1])[1]
        # the parts of each target: centre, c1 (c * d + k), rest, sX
        for p in range(P):
            for c in range(n):
                l1, h1 = 0.0, 0.0
                for k in range(d):
                    q = _imul(Ylo[p, k, c], Yhi[p, k, c], dlo[k], dhi[k])
                    l1, h1 = _iadd(l1, h1, q[0], q[1])
                l2, h2 = 0.0, 0.0
                for qq in range(d):
                    for k in range(d):
                        if qq == k:
                            dd = _isqr(dlo[qq], dhi[qq])
                        else:
                            dd = _imul(dlo[qq], dhi[qq], dlo[k], dhi[k])
                        q = _imul(Zlo[p, qq, k, c], Zhi[p, qq, k, c], dd[0], dd[1])
                        l2, h2 = _isub(l2, h2, q[0], q[1])
                dsl, dsh = _iadd(l1, h1, l2, h2)                 # sig_S(x) - sig_S(m)
                q = _imul(sSlo[p, c], sShi[p, c], LmSlo[c], LmShi[c])
                Zvlo[p, c], Zvhi[p, c] = q[0], q[1]
                for k in range(d):
                    q1 = _imul(Ylo[p, k, c], Yhi[p, k, c], LmSlo[c], LmShi[c])
                    q2 = _imul(sSlo[p, c], sShi[p, c], gmlo[k, c], gmhi[k, c])
                    Zvlo[p, n + c * d + k], Zvhi[p, n + c * d + k] = _iadd(q1[0], q1[1], q2[0], q2[1])
                q1 = _imul(l2, h2, LmSlo[c], LmShi[c])
                q2 = _imul(dsl, dsh, dLlo[c], dLhi[c])
                rl, rh = _iadd(q1[0], q1[1], q2[0], q2[1])
                q = _imul(sSlo[p, c], sShi[p, c], 0.0, rem[c])
                Zvlo[p, n + n * d + c], Zvhi[p, n + n * d + c] = _iadd(rl, rh, q[0], q[1])
                Zvlo[p, 2 * n + n * d + c], Zvhi[p, 2 * n + n * d + c] = _iadd(sSlo[p, c], sShi[p, c], dsl, dsh)
        # each part at each vertex: part^0 + sum_k dT_pk part^k
        for z in range(NZ):
            for v in range(NV):
                lo, hi = _dot_bound(Zvlo[1:, z], Zvhi[1:, z], Voff[v], n2)
                plo[z, v], phi[z, v] = _iadd(lo, hi, Zvlo[0, z], Zvhi[0, z])
        for t in range(d):
            h[t] = max(-dlo[t], dhi[t])
        good = True
        for c in range(n):
            for v in range(NV):
                lin = 0.0
                for k in range(d):
                    z = n + c * d + k
                    t2 = _up_nonneg(max(abs(plo[z, v]), abs(phi[z, v])) * h[k])
                    lin = t2 if k == 0 else _up_nonneg(lin + t2)
                a1 = _iadd(plo[c, v], phi[c, v], -lin, lin)
                sl, sh = _iadd(a1[0], a1[1], plo[n + n * d + c, v], phi[n + n * d + c, v])
                nat = _imul(plo[2 * n + n * d + c, v], phi[2 * n + n * d + c, v], LXlo[c], LXhi[c])
                sl, sh = _fmax(sl, nat[0]), _fmin(sh, nat[1])
                tSlo[b, c, v], tShi[b, c, v] = sl, sh
                if not (sl >= tmin[S[c]] and sh <= tmax[S[c]]):
                    good = False
        # free cables: sig_F(T_p) = sig_F^c + Phi dT_p, times L_F over the box
        for c in range(F):
            for v in range(NV):
                lo, hi = _dot_bound(COEF[b, 1:, c], COEF[b, 1:, c], Voff[v], n2)
                fl, fh = _iadd(lo, hi, coef[0, c], coef[0, c])
                q = _imul(fl, fh, Llo[Fr[c]], Lhi[Fr[c]])
                tFlo[b, c, v], tFhi[b, c, v] = q[0], q[1]
                if not (q[0] >= tmin[Fr[c]] and q[1] <= tmax[Fr[c]]):
                    good = False
        out[b] = good


_witness_inner_kernel = _jit(_witness_inner_py)


# ---------------------------------------------------------------------------------------------
# the OUTER proof of the witness test, box by box
# ---------------------------------------------------------------------------------------------

def normal_outer(xlo, xhi, c, V, alo, ahi, rlo, rhi, Elo, Ehi, tmin, tmax):
    """The OUTER proof of :meth:`certify.wfw.WFWClassifier._normal_outer`, box by box: ``out`` (N,)
    where ``max_p c . T_p`` (``T_p`` the rows of ``V``, a lower bound of the exact products) exceeds an
    upper bound of the support ``sum_j max(g_j(x) tmax_j, g_j(x) tmin_j)`` over the box (``g_j = c .
    l_j / L_j``: natural form intersected with the mean-value form, the same outward-rounded
    operations as the numpy path), and every cable length is positive on the box; also returns
    those two bounds (N,) ``(cT, hsup)``."""
    N = len(xlo)
    out = np.zeros(N, dtype=np.bool_)
    cT, hsup = np.empty(N), np.empty(N)
    a = np.ascontiguousarray
    _normal_outer_kernel(a(xlo, dtype=np.float64), a(xhi, dtype=np.float64), a(c, dtype=np.float64),
                         a(V, dtype=np.float64), a(alo), a(ahi), a(rlo), a(rhi), a(Elo), a(Ehi),
                         a(tmin, dtype=np.float64), a(tmax, dtype=np.float64), out, cT, hsup)
    return out, cT, hsup


def _normal_outer_py(XLO, XHI, CD, V, alo, ahi, rlo, rhi, Elo, Ehi, tmin, tmax, out, cTs, hsups):
    N, d = XLO.shape
    m = alo.shape[0]
    n = Elo.shape[0]
    Wlo, Whi = np.empty((n, m)), np.empty((n, m))
    Llo, Lhi = np.empty(m), np.empty(m)
    Mlo, Mhi = np.empty((n, m)), np.empty((n, m))
    Lmlo, Lmhi = np.empty(m), np.empty(m)
    xm = np.empty(d)
    dlo, dhi = np.empty(d), np.empty(d)
    s1, s2 = np.empty(d), np.empty(d)
    cElo, cEhi = np.empty(d), np.empty(d)
    n2 = 2 * n + 2
    for b in range(N):
        xlo, xhi, c = XLO[b], XHI[b], CD[b]
        ok = _box_and_centre_columns(xlo, xhi, xm, alo, ahi, rlo, rhi, Wlo, Whi, Llo, Lhi, Mlo, Mhi, Lmlo, Lmhi, s1, s2)
        cT = -np.inf
        for p in range(V.shape[0]):
            cT = max(cT, _dot_bound(c, c, V[p], n2)[0])
        cTs[b] = cT
        hsups[b] = np.inf
        if not ok:
            continue
        for t in range(d):
            dlo[t], dhi[t] = _isub(xlo[t], xhi[t], xm[t], xm[t])
        hs = 0.0
        for j in range(m):
            # q_j(x) = c . l_j(x) = q_j(m) + sum_k (c . E_jk) delta_k
            q0l, q0h = 0.0, 0.0
            for i in range(n):
                t2 = _imul(Mlo[i, j], Mhi[i, j], c[i], c[i])
                if i == 0:
                    q0l, q0h = t2[0], t2[1]
                else:
                    q0l, q0h = _iadd(q0l, q0h, t2[0], t2[1])
            for k in range(d):
                el, eh = 0.0, 0.0
                for i in range(n):
                    t2 = _imul(Elo[i, j, k], Ehi[i, j, k], c[i], c[i])
                    if i == 0:
                        el, eh = t2[0], t2[1]
                    else:
                        el, eh = _iadd(el, eh, t2[0], t2[1])
                cElo[k], cEhi[k] = el, eh
            qxl, qxh = q0l, q0h
            for k in range(d):
                t2 = _imul(cElo[k], cEhi[k], dlo[k], dhi[k])
                qxl, qxh = _iadd(qxl, qxh, t2[0], t2[1])
            nat = _idiv_regular(qxl, qxh, Llo[j], Lhi[j])
            g0 = _idiv_regular(q0l, q0h, Lmlo[j], Lmhi[j]) if Lmlo[j] > 0 else (-np.inf, np.inf)
            sq = _isqr(Llo[j], Lhi[j])
            L3 = _imul(sq[0], sq[1], Llo[j], Lhi[j])
            # L3 = L^3 may underflow to a lower end 0 although L > 0: div_regular needs 0 outside it
            qL = _idiv_regular(qxl, qxh, L3[0], L3[1]) if L3[0] > 0 else (-np.inf, np.inf)
            mvl, mvh = g0[0], g0[1]
            for k in range(d):
                t1 = _idiv_regular(cElo[k], cEhi[k], Llo[j], Lhi[j])
                t2 = _imul(qL[0], qL[1], Wlo[k, j], Whi[k, j])
                sl = _iadd(t1[0], t1[1], t2[0], t2[1])
                t3 = _imul(sl[0], sl[1], dlo[k], dhi[k])
                mvl, mvh = _iadd(mvl, mvh, t3[0], t3[1])
            ghi = _fmin(nat[1], mvh)
            fhi = _fmax(_imul(ghi, ghi, tmax[j], tmax[j])[1], _imul(ghi, ghi, tmin[j], tmin[j])[1])
            hs = fhi if j == 0 else _iadd(hs, hs, fhi, fhi)[1]
        hsups[b] = hs
        out[b] = cT > hs


_normal_outer_kernel = _jit(_normal_outer_py)
