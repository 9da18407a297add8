"""Certified bounds of the kinematic sensitivity over boxes of positions, and the controllable-workspace
test: the mathematics of :mod:`certify.sensitivity` (whose docstring states the definitions and the
proofs), on box batches with outward rounding.
"""
from __future__ import annotations

import itertools
import math

import numpy as np

from intervalcdpr.interval import add, div, mag, mig, mul, neg, sqr, sqrt, sub
from intervalcdpr.linalg import matmul_midrad, midrad, solve
from intervalcdpr.rounding import (TINY, down_finite, higham_gamma, up_finite, up_matmul_nonneg, up_mul_nonneg,
                                   up_nonneg, up_sum_nonneg)
from intervalcdpr.paver import PavingVerdict

from .kinematics import PlanarKinematics

__all__ = ["INDICES", "NORMS", "sensitivity_bounds", "float_sensitivity", "signed_minors", "controllable_verdict",
           "float_controllable", "mag_times_point", "InverseVertices"]

INDICES = ("point", "rotation")
NORMS = ("inf", "2")
_INF = np.inf
#: Krawczyk steps of the verified solves: well-conditioned systems pass in one to three; a box
#: that needs more is near a singularity and is better bisected (failing is always sound).
_MAX_ITER = 6

# sign vectors with s_1 = +1 (x -> -x symmetry)
_SIGNS = np.array([[1.0, a, b] for a in (1.0, -1.0) for b in (1.0, -1.0)])


# ----------------------------------------------------------------------------
# sensitivity bounds
# ----------------------------------------------------------------------------

def _components(index: str, kin=None):
    """Coordinates of ``x`` entering the index (planar defaults without ``kin``)."""
    if kin is None:
        return (2,) if index == "rotation" else (0, 1)
    return tuple(kin.rot if index == "rotation" else kin.pos)


def _quantity(vlo, vhi, ok, index: str, norm: str, kin=None):
    """``(mig, mag)`` of the index norm of candidate vertices ``(..., n)``; not ok -> (0, inf)."""
    c = _components(index, kin)
    if len(c) == 1:
        qlo, qhi = mig(vlo[..., c[0]], vhi[..., c[0]]), mag(vlo[..., c[0]], vhi[..., c[0]])
    elif norm == "inf":
        qlo = np.maximum(mig(vlo[..., c[0]], vhi[..., c[0]]), mig(vlo[..., c[1]], vhi[..., c[1]]))
        qhi = np.maximum(mag(vlo[..., c[0]], vhi[..., c[0]]), mag(vlo[..., c[1]], vhi[..., c[1]]))
        for j in c[2:]:
            qlo = np.maximum(qlo, mig(vlo[..., j], vhi[..., j]))
            qhi = np.maximum(qhi, mag(vlo[..., j], vhi[..., j]))
    else:
        slo, shi = add(*sqr(vlo[..., c[0]], vhi[..., c[0]]), *sqr(vlo[..., c[1]], vhi[..., c[1]]))
        for j in c[2:]:
            slo, shi = add(slo, shi, *sqr(vlo[..., j], vhi[..., j]))
        qlo, qhi = sqrt(slo, shi)
    qlo = np.where(ok, qlo, 0.0)
    qhi = np.where(ok, qhi, _INF)
    return qlo, qhi


def validate_index(index: str, norm: str) -> None:
    if index not in INDICES:
        raise ValueError(f"index must be one of {INDICES}, got {index!r}")
    if norm not in NORMS:
        raise ValueError(f"norm must be one of {NORMS}, got {norm!r}")


def _point_lower(Klo, Khi, index: str, norm: str, kin=None) -> np.ndarray:
    """A lower bound of sigma over the boxes that needs no verified solve (robust near singularities).

    For any float vector ``v``, ``v / max(1, mag([K] v))`` lies in ``P(x)`` for every ``x`` of the
    box, so ``g(v) / max(1, mag([K] v))`` (rounded down) bounds sigma from below on the whole box.
    ``v`` is taken as the float vertices of the midpoint Jacobian (every 3-row subset).
    """
    N, m, n = Klo.shape
    Ss = _subsets(m)[0] if n == 3 else _subsets_general(m, n)[0]
    signs = _signs(n)
    ns = len(signs)
    KS = (0.5 * Klo + 0.5 * Khi)[:, Ss][:, :, None]                        # (N, nS, 1, n, n)
    if n == 3:
        rhs = np.broadcast_to(signs[..., None], KS.shape[:2] + (ns, n, 1))
        KSb = np.broadcast_to(KS, KS.shape[:2] + (ns, n, n))
        try:
            V = np.linalg.solve(KSb, rhs)[..., 0]
        except np.linalg.LinAlgError:
            V = (np.linalg.pinv(KSb) @ rhs)[..., 0]
    else:   # one float inverse per subset (any float v is fine: the bound below is rigorous)
        from intervalcdpr.linalg import inv_mid

        C, _ = inv_mid(KS[:, :, 0], KS[:, :, 0])
        V = np.swapaxes(C @ signs.T, -1, -2)
    V = np.where(np.isfinite(V).all(axis=-1, keepdims=True), V, 0.0)        # (N, nS, ns, n)
    if n == 3:
        tlo, thi = _dot(Klo[:, None, None], Khi[:, None, None], V[..., None, :], V[..., None, :])  # (N, nS, ns, m)
        tmax = np.maximum(1.0, mag(tlo, thi).max(axis=-1))
    else:
        tmax = np.maximum(1.0, mag_times_point(Klo, Khi, V).max(axis=-1))
    c = _components(index, kin)
    if len(c) == 1:
        g = np.abs(V[..., c[0]])
    elif norm == "inf":
        g = np.abs(V[..., list(c)]).max(axis=-1)
    else:
        slo, shi = add(*sqr(V[..., c[0]], V[..., c[0]]), *sqr(V[..., c[1]], V[..., c[1]]))
        for j in c[2:]:
            slo, shi = add(slo, shi, *sqr(V[..., j], V[..., j]))
        g = sqrt(slo, shi)[0]
    q = div(g, g, tmax, tmax)[0]
    return np.where(np.isfinite(q), q, 0.0).max(axis=(1, 2))


def mag_times_point(Klo, Khi, V):
    """Upper bound of ``max |K v|`` (per row) over ``K ∈ [K]`` for float vectors ``v``: ``(N, ..., m)``.

    ``[K]`` ``(N, m, n)``, ``V`` ``(N, a, b, n)``. Midpoint-radius: ``|K v| <= |Kc v| + Kr |v|`` with
    ``Kc = mid``, ``Kr >= rad`` (rounded up), and ``|fl(Kc v) - Kc v| <= gamma_n |Kc| |v|``; the
    nonnegative part is bounded as in :func:`~intervalcdpr.rounding.up_matmul_nonneg`. Non-finite entries give ``inf``."""
    from intervalcdpr.rounding import up

    N, m, n = Klo.shape
    with np.errstate(all="ignore"):
        Kc = 0.5 * Klo + 0.5 * Khi
        Kr = np.maximum(up(Khi - Kc), up(Kc - Klo))
        W = V.reshape(N, -1, n)
        aW = np.abs(W)
        c = np.abs(W @ np.swapaxes(Kc, -1, -2))                                   # (N, ab, m)
        rest = up_matmul_nonneg(aW, np.swapaxes(Kr + np.abs(Kc) * higham_gamma(n + 1), -1, -2))
        out = up(up(c) + rest)
    out = np.where(np.isfinite(out), out, _INF)
    return out.reshape(V.shape[:-1] + (m,))


def _dot(alo, ahi, blo, bhi):
    """Interval dot product over the last axis (accumulated in order 0, 1, ...)."""
    tlo, thi = mul(alo[..., 0], ahi[..., 0], blo[..., 0], bhi[..., 0])
    for j in range(1, max(alo.shape[-1], blo.shape[-1])):
        tlo, thi = add(tlo, thi, *mul(alo[..., j], ahi[..., j], blo[..., j], bhi[..., j]))
    return tlo, thi


_dot3 = _dot


def _signs(n: int) -> np.ndarray:
    """The ``2^(n-1)`` sign vectors with ``s_1 = +1`` (``x -> -x`` symmetry), shape ``(2^(n-1), n)``."""
    if n == 3:
        return _SIGNS
    return np.array([(1.0,) + t for t in itertools.product((1.0, -1.0), repeat=n - 1)])


def _subsets_general(m: int, n: int):
    """All n-row subsets ``S`` ((nS, n) index array) and their complements ((nS, m - n), None if m == n)."""
    Ss = np.array(list(itertools.combinations(range(m), n)))
    if m == n:
        return Ss, None
    Ws = np.array([[i for i in range(m) if i not in S] for S in Ss])
    return Ss, Ws


def _subsets(m: int):
    """3-row subsets ``S`` (as an (nS, 3) index array) and the left-out row ``w`` of each (m = 4)."""
    if m == 3:
        return np.array([[0, 1, 2]]), None
    Ss = np.array([[i for i in range(m) if i != w] for w in range(m)])
    return Ss, np.arange(m)


class _Vertices:
    """Enclosures of the candidate vertices ``v = K_S^-1 s`` over boxes, natural and centred.

    Shapes: ``(N, nS, 4, 3)`` for N boxes, nS row subsets, the 4 sign vectors. Natural: the
    verified solve with ``[K_S]`` over the box. Centred (non-unit rows only, where ``dK/dx``,
    ``dK/dy`` are constant): by the mean-value theorem
    ``v(p) ∈ v(p_m) + [dv/dx] (x - x_m) + [dv/dy] (y - y_m)`` with ``[dv/dx]`` enclosing the solutions
    of ``[K_S] z = -(dK_S/dx)[v]`` (differentiate ``K v = s``); the two are intersected.
    All subsets go through one solve call (and the centred form through a second one).
    """

    def __init__(self, kin, lo, hi, Klo, Khi, Ss, Kmlo, Kmhi):
        self.Ss = Ss
        KSlo, KShi = Klo[:, Ss][:, :, None], Khi[:, Ss][:, :, None]            # (N, nS, 1, 3, 3)
        vlo, vhi, ok = solve(KSlo, KShi, _SIGNS, _SIGNS, max_iter=_MAX_ITER)    # (N, nS, 4, 3)
        self.centred = not kin.unit_legs
        self.good = np.zeros_like(ok)
        if self.centred and ok.any():
            N, nS = ok.shape[:2]
            (dxlo, dxhi), (dylo, dyhi) = kin.dK(Ss.reshape(-1))
            dxlo, dxhi, dylo, dyhi = (d.reshape(1, nS, 1, 3, 3) for d in (dxlo, dxhi, dylo, dyhi))
            vf_lo, vf_hi = np.where(ok[..., None], vlo, 0.0), np.where(ok[..., None], vhi, 0.0)
            ux = _dot3(dxlo, dxhi, vf_lo[..., None, :], vf_hi[..., None, :])          # (N, nS, 4, 3)
            uy = _dot3(dylo, dyhi, vf_lo[..., None, :], vf_hi[..., None, :])
            shape = (N, nS, 4, 3, 3)
            Km = (np.broadcast_to(Kmlo[:, Ss][:, :, None], shape), np.broadcast_to(Kmhi[:, Ss][:, :, None], shape))
            Kb = (np.broadcast_to(KSlo, shape), np.broadcast_to(KShi, shape))
            Alo = np.stack([Km[0], Kb[0], Kb[0]], axis=2)                          # (N, nS, 3, 4, 3, 3)
            Ahi = np.stack([Km[1], Kb[1], Kb[1]], axis=2)
            sg = np.broadcast_to(_SIGNS, (N, nS, 4, 3))
            blo = np.stack([sg, -ux[1], -uy[1]], axis=2)
            bhi = np.stack([sg, -ux[0], -uy[0]], axis=2)
            zlo, zhi, okz = solve(Alo, Ahi, blo, bhi, max_iter=_MAX_ITER)           # (N, nS, 3, 4, 3)
            good = ok & okz.all(axis=2)
            g = good[..., None]
            z = lambda k: (np.where(g, zlo[:, :, k], 0.0), np.where(g, zhi[:, :, k], 0.0))  # noqa: E731
            mv, zx, zy = z(0), z(1), z(2)
            pm = 0.5 * lo + 0.5 * hi
            Xd = sub(lo[:, 0], hi[:, 0], pm[:, 0], pm[:, 0])
            Yd = sub(lo[:, 1], hi[:, 1], pm[:, 1], pm[:, 1])
            e4 = lambda t: (t[0][:, None, None, None], t[1][:, None, None, None])  # noqa: E731
            clo, chi = add(*add(*mv, *mul(*zx, *e4(Xd))), *mul(*zy, *e4(Yd)))
            vlo = np.where(g, np.maximum(vlo, clo), vlo)
            vhi = np.where(g, np.minimum(vhi, chi), vhi)
            self.good, self.zx, self.zy, self.m, self.Xd, self.Yd = good, zx, zy, mv, Xd, Yd
        self.lo, self.hi, self.ok = vlo, vhi, ok

    def row_product(self, kin, Klo, Khi, Kmlo, Kmhi, ws):
        """Enclosure of ``K_w(p) v(p)`` over the box for the left-out row ``w`` of each subset: (N, nS, 4)."""
        vf_lo = np.where(self.ok[..., None], self.lo, 0.0)
        vf_hi = np.where(self.ok[..., None], self.hi, 0.0)
        Kw = (Klo[:, ws][:, :, None], Khi[:, ws][:, :, None])                     # (N, nS, 1, 3)
        tlo, thi = _dot3(*Kw, vf_lo, vf_hi)
        if self.centred and self.good.any():
            g = self.good
            nS = len(ws)
            t0 = _dot3(Kmlo[:, ws][:, :, None], Kmhi[:, ws][:, :, None], *self.m)
            (dxlo, dxhi), (dylo, dyhi) = kin.dK(ws)
            dxlo, dxhi, dylo, dyhi = (d.reshape(1, nS, 1, 3) for d in (dxlo, dxhi, dylo, dyhi))
            # d(K_w v)/dx = (dK_w/dx) v + K_w dv/dx
            gx = add(*_dot3(dxlo, dxhi, vf_lo, vf_hi), *_dot3(*Kw, *self.zx))
            gy = add(*_dot3(dylo, dyhi, vf_lo, vf_hi), *_dot3(*Kw, *self.zy))
            e3 = lambda t: (t[0][:, None, None], t[1][:, None, None])  # noqa: E731
            clo, chi = add(*add(*t0, *mul(*gx, *e3(self.Xd))), *mul(*gy, *e3(self.Yd)))
            tlo = np.where(g, np.maximum(tlo, clo), tlo)
            thi = np.where(g, np.minimum(thi, chi), thi)
        return tlo, thi


def _solve_multi(Alo, Ahi, Blo, Bhi, max_iter: int = _MAX_ITER):
    """Verified enclosures of ``X = A^-1 B`` for all ``A in [A]``, ``B in [B]``, many right-hand sides.

    ``[A]``: ``(..., n, n)``; ``[B]``: ``(..., n, k)`` (broadcast); returns ``(Xlo, Xhi, ok)`` with
    ``X`` of shape ``(..., n, k)`` and ``ok`` of shape ``(..., k)``. It is the method of
    :func:`intervalcdpr.linalg.solve` (Krawczyk with Rump's interior test, epsilon-inflation) run on
    the ``k`` columns at once (products by :func:`_mr_matmul`) with one shared preconditioner ``C ~ mid([A])^-1`` and one shared
    residual matrix ``[R] ⊇ I - C [A]``: column ``j`` is proven (ok) when
    ``[z0_j] + [R] Ẑ_j ⊂ int(Ẑ_j)`` with ``[z0_j] ⊇ C(b_j - A x~_j)``; then every ``A in [A]`` is
    nonsingular and ``A^-1 b_j ∈ x~_j + [z0_j] + [R] Ẑ_j`` (Rump 1983; any float ``C``, ``x~``).
    Not ok: nothing is claimed and the column is ``[-inf, inf]``.
    """
    from intervalcdpr.interval import is_interior
    from intervalcdpr.interval import mid as imid
    from intervalcdpr.linalg import inv_mid

    Alo, Ahi, Blo, Bhi = (np.asarray(a, dtype=np.float64) for a in (Alo, Ahi, Blo, Bhi))
    n, k = Alo.shape[-1], Blo.shape[-1]
    batch = np.broadcast_shapes(Alo.shape[:-2], Blo.shape[:-2])
    Alo, Ahi = np.broadcast_to(Alo, batch + (n, n)), np.broadcast_to(Ahi, batch + (n, n))
    Blo, Bhi = np.broadcast_to(Blo, batch + (n, k)), np.broadcast_to(Bhi, batch + (n, k))
    c, _ = inv_mid(Alo, Ahi)
    with np.errstate(all="ignore"):
        am, bm = imid(Alo, Ahi), imid(Blo, Bhi)
        xt = c @ bm
        xt2 = xt + c @ (bm - am @ xt)
        xt = np.where(np.isfinite(xt2).all(axis=-2, keepdims=True), xt2, xt)
        xt = np.where(np.isfinite(xt).all(axis=-2, keepdims=True), xt, 0.0)
    plo, phi = matmul_midrad(Alo, Ahi, xt, xt)
    z0lo, z0hi = matmul_midrad(c, c, *sub(Blo, Bhi, plo, phi))
    eye = np.broadcast_to(np.eye(n), batch + (n, n))
    Rlo, Rhi = sub(eye, eye, *matmul_midrad(c, c, Alo, Ahi))                      # ⊇ I - C [A]
    Xlo = np.full(batch + (n, k), -_INF)
    Xhi = np.full(batch + (n, k), _INF)
    ok = np.zeros(batch + (k,), dtype=bool)
    zlo, zhi = z0lo, z0hi
    for _ in range(int(max_iter)):
        with np.errstate(invalid="ignore", over="ignore"):
            e = (0.05 * zhi - 0.05 * zlo) + 1e-300
            ilo, ihi = zlo - e, zhi + e
        klo, khi = matmul_midrad(Rlo, Rhi, ilo, ihi)
        klo, khi = add(z0lo, z0hi, klo, khi)
        finite = (np.isfinite(ilo) & np.isfinite(ihi) & np.isfinite(klo) & np.isfinite(khi)).all(axis=-2)
        inside = finite & is_interior(klo, khi, ilo, ihi).all(axis=-2) & ~(klo > khi).any(axis=-2)
        new = inside & ~ok
        if new.any():
            xlo, xhi = add(xt, xt, klo, khi)
            nw = np.broadcast_to(new[..., None, :], Xlo.shape)
            Xlo, Xhi = np.where(nw, xlo, Xlo), np.where(nw, xhi, Xhi)
            ok |= new
        if ok.all() or not np.isfinite(klo).any():
            break
        zlo = np.where(np.isfinite(klo), klo, 0.0)
        zhi = np.where(np.isfinite(khi), khi, 0.0)
    return Xlo, Xhi, ok




def _sign_expand(xlo, xhi, signs):
    """Enclosures of ``X s`` for an interval matrix ``X`` ``(..., r, n)`` and the sign vectors
    ``signs`` ``(ns, n)`` (entries +-1): ``(..., ns, r)``.

    ``lo_s = sum_{s_k > 0} lo_k - sum_{s_k < 0} hi_k`` (and ``hi_s`` alike) are evaluated as float
    products with 0/1 matrices (exact products, at most ``n`` rounded additions), so
    ``|fl - exact| <= gamma_n sum_k (|lo_k| + |hi_k|)``; the bound is doubled and the ends rounded
    outward. Non-finite inputs give ``[-inf, inf]``.
    """
    n = xlo.shape[-1]
    P = (signs > 0).T.astype(np.float64)
    Q = (signs < 0).T.astype(np.float64)
    with np.errstate(all="ignore"):
        flo = xlo @ P - xhi @ Q                                                   # (..., r, ns)
        fhi = xhi @ P - xlo @ Q
        A = (np.abs(xlo) + np.abs(xhi)).sum(axis=-1, keepdims=True)
        err = up_nonneg(up_nonneg(A) * (2 * higham_gamma(n + 1))) + TINY
        lo, hi = down_finite(flo - err), up_finite(fhi + err)
        bad = ~(np.isfinite(lo) & np.isfinite(hi))
    if bad.any():
        lo, hi = np.where(bad, -_INF, lo), np.where(bad, _INF, hi)
    return np.swapaxes(lo, -1, -2), np.swapaxes(hi, -1, -2)


def _abs_sum_bound(am, ar, bm, br, r, h, axis: int = -1):
    """Upper bound of ``max sum_k |c_k|`` over ``|δ_i| <= h_i`` (summed along ``axis``) where
    ``c_k = a_k + sum_i b_ik δ_i + e_k``, ``a_k ∈ am_k ± ar_k``, ``b_ik ∈ bm[i]_k ± br[i]_k``, ``|e_k| <= r_k``
    (``ar``, ``br``, ``r``, ``h`` nonnegative; lists ``bm``, ``br``, ``h`` over ``i``; all broadcastable).

    Signed linearization: where ``|am_k|`` exceeds the largest possible deviation, ``c_k`` has the
    sign ``s_k`` of ``am_k`` on the whole box and ``|c_k| = s_k c_k``; these entries contribute
    ``|am_k| + ar_k + r_k + sum_i br_ik h_i`` plus their share of the linear term, bounded jointly as
    ``sum_i |sum_k s_k bm_ik| h_i`` (the same ``δ`` for every ``k``: the cancellations are kept); the
    other entries contribute ``|am_k| +`` their deviation. The signed sums are bounded by
    ``|fl(sum)| + gamma_n sum |terms|``."""
    n = am.shape[axis]
    with np.errstate(all="ignore"):
        mb = [up_nonneg(np.abs(b) + e) for b, e in zip(bm, br)]
        spread = up_sum_nonneg([ar, np.broadcast_to(r, am.shape)] + [up_mul_nonneg(mb[i], h[i]) for i in range(len(bm))])
        fixed = np.abs(am) > spread
        sg = np.where(fixed, np.sign(am), 0.0)
        base_fixed = up_sum_nonneg([np.abs(am), ar, np.broadcast_to(r, am.shape)]
                            + [up_mul_nonneg(br[i], h[i]) for i in range(len(bm))])
        base = np.where(fixed, base_fixed, up_nonneg(np.abs(am) + spread))
        total = up_nonneg(up_nonneg(base.sum(axis=axis)) * (1 + 2 * higham_gamma(n)))
        lin = []
        for i in range(len(bm)):
            t = sg * bm[i]
            e = up_nonneg(up_nonneg(np.abs(t).sum(axis=axis)) * (2 * higham_gamma(n)))
            hi_ = np.broadcast_to(h[i], am.shape)
            hi_ = hi_.max(axis=axis) if hi_.ndim else hi_       # h does not depend on k
            lin.append(up_mul_nonneg(up_nonneg(np.abs(t.sum(axis=axis)) + e), hi_))
        out = up_sum_nonneg([total] + lin)
    return np.where(np.isfinite(out), out, _INF)


class InverseVertices:
    """Verified enclosures of ``K_S^-1`` over boxes for every n-row subset ``S`` (spatial robots), and
    from them the candidate vertices ``v_s = K_S^-1 s`` and the row products ``K_W v_s``.

    * ``[K_S^-1]`` natural: :func:`_solve_multi` with ``[K_S]`` over the box and the identity as
      right-hand side; computed where the Taylor form below fails or is weak (``q > _TAYLOR_Q_SHARP``),
      or everywhere with ``_NATURAL_INVERSE = "always"``; ``ok`` where one of the two is proven.
    * Non-unit rows (``K(p) = K(p_m) + sum_j D_j (p_j - p_mj)`` exactly, ``D_j = dK/dp_j`` constant, in
      ``[D_j]``): with ``A = K_S(p_m)``, ``[M] ⊇ A^-1`` (verified solve at the centre), ``δ_j = p_j - p_mj``,
      ``|δ_j| <= h_j`` and ``E = A^-1 sum_j D_j δ_j``, ``|E| <= Ē = sum_j mag([M][D_j]) h_j``. If
      ``Ē v <= q v`` for a positive float vector ``v`` (a few power iterations) with ``q < 1``, then
      ``rho(|E|) <= rho(Ē) <= q < 1``: every ``K_S(p)`` of the box is nonsingular and (Neumann series)
      ``K_S^-1(p) = A^-1 - sum_j (A^-1 D_j A^-1) δ_j + Rem``, ``|Rem| <= sum_{k>=2} Ē^k |A^-1|
      <= Z + q / (1 - q) v w^T`` with ``Z = Ē^2 mag([M])`` and ``w_b = max_c Z_cb / v_c`` (then
      ``Z_.b <= w_b v`` and ``Ē^k Z_.b <= q^k w_b v``).
      So ``K_S^-1(p) ∈ [M] ± (sum_j mag([G0_j]) h_j + Rem)``, ``[G0_j] = [M][D_j][M]``: a
      second-order (Taylor) form, intersected with the natural one; it also proves the subsets whose
      natural solve failed (``ok``) when ``q < 1``. With an orientation box, ``A``, ``D_j`` depend on
      ``R`` and every bound holds for each ``R`` (the enclosures are over the orientation box).
      Unit legs: ``K_unit = diag(1/|n|) K``, so ``K_S,unit^-1 = K_S^-1 diag(|n_S|)``: the Taylor form
      of the non-unit inverse times the leg lengths over the box (column by column), intersected
      with the natural enclosure (no Taylor form of the vertices and row products then).
    * vertices ``v_s``: ``[K_S^-1] s`` and ``[M] s ± (sum_j |[G0_j] s| h_j + Rem 1)`` (the sign vector
      applied before the magnitude keeps the cancellations), intersected;
    * row products ``K_W v_s``: ``T = [K_W][K_S^-1]`` and, with ``K_W(p) = A_W + sum_j D_Wj δ_j``,
      ``T(p) s = A_W A^-1 s + sum_j (D_Wj A^-1 - A_W A^-1 D_j A^-1) s δ_j - ΔW (sum_l A^-1 D_l A^-1 δ_l) s
      + K_W(p) Rem s``, bounded by ``[A_W][M] s ± (sum_j |[L_j] s| h_j + (sum_j |D_Wj| h_j)(sum_l |[G0_l] s| h_l)
      + mag([K_W]) Rem 1)``, ``[L_j] = [D_Wj][M] - [A_W][G0_j]``.

    All multiplications are on n x n matrices; the ``2^(n-1)`` sign vectors only enter through
    additions (:func:`_sign_expand`) and nonnegative products (:func:`~intervalcdpr.rounding.up_matmul_nonneg`).
    """

    def __init__(self, kin, lo, hi, Klo, Khi, Ss, Kmlo, Kmhi):
        n, npos = kin.n, kin.npos
        eye = np.eye(n)
        KSlo, KShi = Klo[:, Ss], Khi[:, Ss]                                        # (N, nS, n, n)
        unit = kin.unit_legs
        self.centred = not unit        # Taylor forms of the vertices and row products (non-unit rows)
        # Taylor form of the non-unit inverse (unit legs: then K_unit^-1 = K^-1 diag(|n_S|))
        if unit:
            pm = 0.5 * lo + 0.5 * hi
            Kmlo, Kmhi = kin.jacobian(pm, pm, unit=False)
        mlo, mhi, okm = _solve_multi(Kmlo[:, Ss], Kmhi[:, Ss], eye, eye)
        okm = okm.all(axis=-1)
        m4 = okm[..., None, None]
        Mlo, Mhi = np.where(m4, mlo, 0.0), np.where(m4, mhi, 0.0)
        pm = 0.5 * lo + 0.5 * hi
        h = []
        for j in range(npos):
            dlo, dhi = sub(lo[:, j], hi[:, j], pm[:, j], pm[:, j])
            h.append(np.maximum(-dlo, dhi)[:, None, None, None])                # (N, 1, 1, 1)
        nS = len(Ss)
        self.D = [tuple(d.reshape(1, nS, n, n) for d in pair) for pair in kin.dK(Ss.reshape(-1))]
        MD = [matmul_midrad(Mlo, Mhi, *d) for d in self.D]
        Ebar = up_sum_nonneg([up_mul_nonneg(mag(*MD[j]), h[j]) for j in range(npos)])          # (N, nS, n, n)
        from intervalcdpr.rounding import down, up

        with np.errstate(all="ignore"):
            # weighted norm: a positive v (power iteration, any v > 0 is valid) with Ē v <= q v
            Ef = np.where(np.isfinite(Ebar), Ebar, 0.0)
            v = np.ones(Ebar.shape[:-1])
            for _ in range(6):
                v = (Ef @ v[..., None])[..., 0]
                v = v / np.maximum(v.max(axis=-1, keepdims=True), 1e-300) + 1e-6
            Ev = up_matmul_nonneg(Ebar, v[..., None])[..., 0]
            q = up(Ev / v).max(axis=-1)
            good = okm & np.isfinite(q) & (q < 1.0)
            Z = up_matmul_nonneg(up_matmul_nonneg(Ebar, Ebar), mag(Mlo, Mhi))
            # Z_.b <= w_b v, so sum_{k>=1} Ē^k Z_.b <= w_b q / (1 - q) v
            w = up(Z / v[..., None]).max(axis=-2, keepdims=True)                   # (N, nS, 1, n)
            fac = np.where(good, up(q / down(1.0 - q)), 0.0)
            Rem = up_sum_nonneg([Z, up_mul_nonneg(up_mul_nonneg(fac[..., None, None], w), v[..., None])])
            # v = 1 (the inf-norm) is also valid where its q < 1; keep the smaller remainder
            q1 = up(Ebar.sum(axis=-1) * (1 + 2 * higham_gamma(n))).max(axis=-1)
            g1 = good & (q1 < 1.0)
            fac1 = np.where(g1, up(q1 / down(1.0 - q1)), 0.0)
            Rem1 = up_sum_nonneg([Z, up_mul_nonneg(fac1[..., None, None], Z.max(axis=-2, keepdims=True))])
            Rem = np.where(g1[..., None, None], np.minimum(Rem, Rem1), Rem)
            q = np.where(g1, np.minimum(q, q1), q)
        g4 = good[..., None, None]
        G0 = [matmul_midrad(*md, Mlo, Mhi) for md in MD]
        E = up_sum_nonneg([up_mul_nonneg(mag(*G0[j]), h[j]) for j in range(npos)] + [Rem])
        clo, chi = sub(Mlo, Mhi, -E, E)                                          # M - [-E, E]
        if unit:   # column b of K_S,unit^-1 is column b of K_S^-1 times |n_{S_b}| (over the box)
            Llo, Lhi = kin.leg_lengths(lo, hi)
            Llo, Lhi = Llo[:, Ss][:, :, None, :], Lhi[:, Ss][:, :, None, :]        # (N, nS, 1, n)
            good = good & (Llo > 0).all(axis=-1)[..., 0]       # no zero-length leg in the box
            g4 = good[..., None, None]
            clo, chi = mul(np.where(g4, clo, 0.0), np.where(g4, chi, 0.0), Llo, Lhi)
        # natural enclosure: the verified solve with [K_S] over the box, for the pairs (box, subset)
        # where the Taylor form did not apply or is weak (q > _TAYLOR_Q_SHARP), or for all of them
        # with _NATURAL_INVERSE = "always"; both enclose K_S^-1 over the box: intersected
        todo = np.ones_like(good) if _NATURAL_INVERSE == "always" else ~good | (q > _TAYLOR_Q_SHARP)
        ilo, ihi = np.full(KSlo.shape, -_INF), np.full(KSlo.shape, _INF)
        ok = np.zeros_like(good)
        if todo.any():
            a, b = np.nonzero(todo)
            slo, shi, oks = _solve_multi(KSlo[a, b], KShi[a, b], eye, eye)
            ilo[a, b], ihi[a, b], ok[a, b] = slo, shi, oks.all(axis=-1)
        ilo = np.where(g4, np.where(ok[..., None, None], np.maximum(ilo, clo), clo), ilo)
        ihi = np.where(g4, np.where(ok[..., None, None], np.minimum(ihi, chi), chi), ihi)
        ok = ok | good
        if unit:
            good = np.zeros_like(good)
        self.good, self.G0, self.h, self.M = good, G0, h, (Mlo, Mhi)
        self.Rem = np.where(g4, Rem, 0.0)                                            # (N, nS, n, n)
        self.Rem1 = up_sum_nonneg([self.Rem[..., k] for k in range(n)])                      # (N, nS, n): Rem 1
        self.ok = ok
        o4 = ok[..., None, None]
        self.ilo, self.ihi = np.where(o4, ilo, -_INF), np.where(o4, ihi, _INF)

    def component_bounds(self):
        """``U[N, nS, n]``: upper bounds of ``max_s |(K_S^-1 s)_j|`` (row sums of magnitudes) over the
        box; ``inf`` where the subset is not proven nonsingular."""
        m = mag(self.ilo, self.ihi)
        U = up_sum_nonneg([m[..., k] for k in range(m.shape[-1])])
        if self.centred and self.good.any():   # row j of K^-1 = M - sum_i G0_i δ_i + Rem: signed linearization
            g4 = self.good[..., None, None]
            mm, mr = midrad(np.where(g4, self.M[0], 0.0), np.where(g4, self.M[1], 0.0))
            G = [midrad(np.where(g4, a, 0.0), np.where(g4, b, 0.0)) for a, b in self.G0]
            T = _abs_sum_bound(mm, mr, [x[0] for x in G], [x[1] for x in G], self.Rem, self.h, axis=-1)
            U = np.where(self.good[..., None], np.minimum(U, T), U)
        return np.where(self.ok[..., None], U, _INF)

    def _taylor_radius(self, mats, signs, extra=None):
        """``sum_j |[mats_j] s| h_j (+ extra)`` rounded up: ``(N, nS, ns, r)``."""
        terms = [up_mul_nonneg(mag(*_sign_expand(*mats[j], signs)), self.h[j]) for j in range(len(mats))]
        return up_sum_nonneg(terms + ([] if extra is None else [extra]))

    def vertices(self, signs):
        """Enclosures of ``v_s``: ``(N, nS, ns, n)``."""
        fin = self.ok[..., None, None]
        vlo, vhi = _sign_expand(np.where(fin, self.ilo, 0.0), np.where(fin, self.ihi, 0.0), signs)
        if self.centred and self.good.any():
            mlo, mhi = _sign_expand(*self.M, signs)
            E = self._taylor_radius(self.G0, signs, self.Rem1[:, :, None, :])
            clo, chi = sub(mlo, mhi, -E, E)
            g = self.good[..., None, None]
            vlo, vhi = np.where(g, np.maximum(vlo, clo), vlo), np.where(g, np.minimum(vhi, chi), vhi)
        return vlo, vhi

    def row_products(self, kin, Klo, Khi, Kmlo, Kmhi, Ws, signs):
        """Enclosures of ``K_w v_s`` for the left-out rows ``Ws`` (nS, r): ``(N, nS, ns, r)``."""
        fin = self.ok[..., None, None]
        Ilo, Ihi = np.where(fin, self.ilo, 0.0), np.where(fin, self.ihi, 0.0)
        Kw = (Klo[:, Ws], Khi[:, Ws])                                               # (N, nS, r, n)
        tlo, thi = _sign_expand(*matmul_midrad(*Kw, Ilo, Ihi), signs)
        if self.centred and self.good.any():
            nS, r = Ws.shape
            n = kin.n
            Aw = (Kmlo[:, Ws], Kmhi[:, Ws])
            t0lo, t0hi = _sign_expand(*matmul_midrad(*Aw, *self.M), signs)
            Dw = [tuple(x.reshape(1, nS, r, n) for x in d) for d in kin.dK(Ws.reshape(-1))]
            L = [sub(*matmul_midrad(*Dw[j], *self.M), *matmul_midrad(*Aw, *self.G0[j])) for j in range(len(Dw))]
            # quadratic term (sum_j |D_Wj| h_j) (sum_l |[G0_l] s| h_l) and K_W(p) Rem 1
            dW = up_sum_nonneg([up_mul_nonneg(mag(*Dw[j]), self.h[j]) for j in range(len(Dw))])     # (N, nS, r, n)
            gs = self._taylor_radius(self.G0, signs)                                   # (N, nS, ns, n)
            quad = np.swapaxes(up_matmul_nonneg(dW, np.swapaxes(gs, -1, -2)), -1, -2)          # (N, nS, ns, r)
            rem = up_matmul_nonneg(mag(*Kw), self.Rem1[..., None])[..., 0][:, :, None, :]     # (N, nS, 1, r)
            E = up_sum_nonneg([self._taylor_radius(L, signs), quad, np.broadcast_to(rem, quad.shape)])
            clo, chi = sub(t0lo, t0hi, -E, E)
            g = self.good[..., None, None]
            tlo, thi = np.where(g, np.maximum(tlo, clo), tlo), np.where(g, np.minimum(thi, chi), thi)
        return tlo, thi


#: boxes per internal batch of the spatial bounds (memory: ~ nS * 2^(n-1) * n doubles per box and array)
_CHUNK6 = 48


#: enumerate the candidate vertices for f = inf too in the redundant spatial case (only the lower
#: bound can gain, little: kept as a switch for comparisons)
_VERTICES_FOR_INF = False
#: the same for f = 2 (where the support-function bound of :func:`_direction_cover_bound` is the tight one)
_VERTICES_FOR_2 = True

#: the natural verified enclosure of ``K_S^-1`` over a box (:class:`InverseVertices`): "fallback" (only
#: where the Taylor form fails; it rarely adds anything where that one succeeds) or "always"
_NATURAL_INVERSE = "fallback"

#: with "fallback", the natural enclosure is also computed where the Taylor form's contraction
#: factor ``q`` exceeds this (its remainder, ``~ q / (1 - q)``, is then no longer small)
_TAYLOR_Q_SHARP = 0.25


def _spatial_bounds(kin, lo, hi, Klo, Khi, Kmlo, Kmhi, index, norm, point_lower):
    """The bounds of :func:`sensitivity_bounds` for spatial robots (see :class:`InverseVertices`).

    Upper bounds, all sound, the smallest is kept:

    * per component ``j`` of the index (f = inf): ``max_P |x_j| <= min_S max_s |(K_S^-1 s)_j|``
      (``P`` lies in the parallelotope of every subset ``S``). By LP duality this is *equal* to
      ``max_P |x_j|`` at a pose (``max x_j = min ||y||_1`` over ``K^T y = e_j``, attained at a basic
      ``y = K_S^-T e_j`` of a nonsingular subset, and ``||K_S^-T e_j||_1 = max_s (K_S^-1 s)_j``), so it
      is first-order tight over small boxes whatever the degeneracy of ``P`` (symmetric poses)
      and even where some subsets are singular; ``sigma_inf = max_j`` of these. The row sums are
      bounded from the enclosures of ``K_S^-1`` and, where the Taylor form holds, by the signed
      linearization of :func:`_abs_sum_bound`;
    * f = 2 (three components): the support-function bound of :func:`_direction_cover_bound`
      (the same LP duality along the directions of a cover of the sphere, within a factor
      ``1 / cos(alpha) <= 1.0031`` where it matters, else ``1.029``), first-order tight;
    * f = 2: ``sqrt(sum_j U_j^2)`` from those component bounds; the max over every subset's
      parallelotope vertices; and the vertex bound: max of ``mag ||v_s||_2`` over the candidates
      that are not certainly infeasible (``[K_W v_s]`` misses ``[-1, 1]``). Every vertex ``v`` of
      ``P`` at a pose of the box solves ``K_S v = s`` for a nonsingular ``S`` and lies in
      ``B_U = {|x_k| <= U_k, k = 1..n}`` (``U`` the component bounds of all ``n`` coordinates), hence
      also in ``[C s] + [I - C K_S] B_U`` for any float ``C`` (``v = C s + (I - C K_S) v``): the
      candidate enclosures are intersected with both (:func:`_restrict_to_bounding_box`) before
      taking the max, and a candidate whose intersection is empty is no vertex. This removes the
      candidates of nearly singular subsets (huge ``v_s``, wide enclosures) and gives finite
      bounds where a subset is singular in the box.

    Lower bound: :func:`_point_lower` (feasible float points at every pose of the box) and the
    candidates scaled back into ``P`` as in the planar case.

    For f = inf with a redundant ``K`` the candidate enumeration is skipped (``_VERTICES_FOR_INF``):
    the upper bound above is already LP-exact at a pose and the lower bound of the feasible float
    points is first-order tight; the enumeration would cost about twice as much for a few percent.
    """
    Ss, Ws = _subsets_general(kin.m, kin.n)
    comps = list(_components(index, kin))
    V = InverseVertices(kin, lo, hi, Klo, Khi, Ss, Kmlo, Kmhi)
    from intervalcdpr.rounding import up

    Uall = V.component_bounds().min(axis=1)                                         # (N, n)
    U = Uall[:, comps]                                                              # (N, ncomp)
    if norm == "inf" or len(comps) == 1:
        upper = U.max(axis=1)
    else:
        upper = up(np.sqrt(up_sum_nonneg([up_mul_nonneg(U[:, k], U[:, k]) for k in range(len(comps))])))
        if len(comps) == 3:
            upper = np.minimum(upper, _direction_cover_bound(V, comps))
    if Ws is not None and not (_VERTICES_FOR_INF if norm == "inf" else _VERTICES_FOR_2):
        # f = inf, redundant K: U is already LP-exact at a pose (see above); the lower bound of the
        # feasible float points (first-order tight) replaces the candidate enumeration
        upper = np.where(upper < point_lower, _INF, upper)
        return point_lower, upper
    signs = _signs(kin.n)
    vlo, vhi = V.vertices(signs)                                                    # (N, nS, ns, n)
    ok = np.broadcast_to(V.ok[..., None], vlo.shape[:3])
    qlo, qhi = _quantity(vlo, vhi, ok, index, norm, kin)                            # (N, nS, ns)
    lower = point_lower
    if Ws is None:
        upper = np.minimum(upper, qhi.max(axis=(1, 2)))
        lower = np.maximum(lower, qlo.max(axis=(1, 2)))
    else:
        upper = np.minimum(upper, qhi.max(axis=2).min(axis=1))
        tlo, thi = V.row_products(kin, Klo, Khi, Kmlo, Kmhi, Ws, signs)             # (N, nS, ns, r)
        certainly_not = ok & ((tlo > 1.0) | (thi < -1.0)).any(axis=-1)
        # candidates restricted to B_U and to [C s] + [I - C K_S] B_U (vertices of P only: not for the
        # parallelotope bounds above nor for the lower bounds below)
        flo, fhi, excl = _restrict_to_bounding_box(Klo[:, Ss], Khi[:, Ss], Uall, signs)
        o4 = ok[..., None]
        rlo, rhi = np.where(o4, np.maximum(vlo, flo), flo), np.where(o4, np.minimum(vhi, fhi), fhi)
        excl = excl | (rlo > rhi).any(axis=-1)
        _, qr = _quantity(rlo, rhi, ~excl, index, norm, kin)
        upper = np.minimum(upper, np.where(certainly_not | excl, -_INF, qr).max(axis=(1, 2)))
        scale = np.maximum(1.0, mag(tlo, thi).max(axis=-1))
        lower = np.maximum(lower, np.where(ok, div(qlo, qlo, scale, scale)[0], 0.0).max(axis=(1, 2)))
    upper = np.where(upper < lower, _INF, upper)  # impossible; stay conservative
    return lower, upper


#: the cover of the directions (:func:`_cover_directions`): ``_COVER_N`` cells per side of each of
#: three cube faces, of which the ``_COVER_REFINE`` with the largest bounds per box are split into
#: ``_COVER_SPLIT^2`` cells (cover factors 1 / cos(alpha): 1.029 for the coarse cells, 1.0031 for the fine)
_COVER_N, _COVER_SPLIT, _COVER_REFINE = 6, 3, 12


def _cover_directions(n: int = _COVER_N, split: int = _COVER_SPLIT):
    """Cells covering the sphere up to sign: coarse centres ``G`` ``(nc, 3)`` (not normalized), for
    each the ``split^2`` centres of its sub-cells ``F`` ``(nc, split^2, 3)``, and ``c_G <= cos(alpha)``,
    ``c_F`` for the coarse and the fine cells: every unit ``y`` has ``+y`` or ``-y`` in a cell, at an
    angle ``alpha`` from the cell's centre.

    ``z = y / ||y||_inf`` lies on a face of the cube ``[-1, 1]^3``, antipodal to one of the faces
    ``z_k = +1``; a cell of side ``d`` of that face has all its points within ``d / sqrt(2)`` of its
    centre ``g``, and ``sin(angle(z, g)) <= |z - g| / |z| <= d / sqrt(2)`` (``|z| >= 1``; the angle
    is acute). A margin covers the float centres."""
    from intervalcdpr.rounding import down

    t = -1.0 + (2.0 * np.arange(n) + 1.0) / n
    a, b = np.meshgrid(t, t, indexing="ij")
    a, b = a.ravel(), b.ravel()
    off = (2.0 * np.arange(split) + 1.0 - split) / (n * split)                    # sub-cell offsets
    oa, ob = np.meshgrid(off, off, indexing="ij")
    oa, ob = oa.ravel(), ob.ravel()
    G, F = [], []
    for k in range(3):   # the face z_k = 1; (a, b) are the other two coordinates, in order
        G.append(np.insert(np.stack([a, b], 1), k, 1.0, axis=1))
        F.append(np.insert(np.stack([a[:, None] + oa[None], b[:, None] + ob[None]], -1), k, 1.0, axis=2))
    G, F = np.concatenate(G), np.concatenate(F)

    def cos_bound(d):
        s = d / math.sqrt(2.0) * (1 + 1e-12) + 1e-15
        return float(down(np.array(math.sqrt(1.0 - s * s) * (1 - 1e-15))))

    return G, F, cos_bound(2.0 / n), cos_bound(2.0 / (n * split))


def _norm_lower(G):
    """Lower bounds of the Euclidean norms of the rows of ``G`` (last axis 3)."""
    lo, _ = sqrt(*add(*add(*sqr(G[..., 0], G[..., 0]), *sqr(G[..., 1], G[..., 1])), *sqr(G[..., 2], G[..., 2])))
    return lo


def _direction_cover_bound(V, comps, keep: int = 3):
    """Upper bound of ``max_P ||x_c||_2`` (three components ``c``) over each box from the support function.

    ``||x_c||_2 <= (g . x_c) / (|g| cos(alpha))`` for the cell (of :func:`_cover_directions`) with
    centre ``g`` that contains ``±x_c`` within ``alpha``, and by LP duality (as for the component
    bounds) ``max_P g . x_c <= ||K_S^-T g||_1 = sum_k |(g^T [K_S^-1]_c)_k|`` for every nonsingular
    subset ``S`` with ``[K_S^-1]`` the enclosures over the box (:func:`_support_bounds`). The result is
    the max over the cells of a cover; per box, the coarse cells with the largest bounds are replaced
    by their sub-cells (any choice of cells that covers the sphere gives a valid bound).
    """
    from intervalcdpr.rounding import down, up

    G, F, cG, cF = _cover_directions()
    N = V.ilo.shape[0]
    with np.errstate(all="ignore"):
        hG = _support_bounds(V, comps, np.broadcast_to(G, (N,) + G.shape), keep)    # (N, nc)
        bG = up(hG / down(_norm_lower(G) * cG))
        r = min(_COVER_REFINE, len(G))
        top = np.argsort(-np.where(np.isfinite(bG), bG, np.inf), axis=1)[:, :r]     # (N, r)
        Fb = F[top].reshape(N, -1, 3)                                               # (N, r split^2, 3)
        hF = _support_bounds(V, comps, Fb, keep)
        bF = up(hF / down(_norm_lower(Fb) * cF))
        rest = np.ones(bG.shape, dtype=bool)
        rest[np.arange(N)[:, None], top] = False
        best = np.maximum(np.where(rest, bG, -_INF).max(axis=1), bF.max(axis=1))
    return np.where(np.isfinite(best), best, _INF)


def _support_bounds(V, comps, G, keep: int = 3):
    """Upper bounds of ``min_S ||K_S^-T (g; 0)||_1`` (``g`` on the components ``c``) over each box, for
    per-box directions ``G`` ``(N, nd, 3)``: ``(N, nd)``.

    * every subset: ``g^T [I]`` by midpoint-radius with float products,
      ``|g^T I| <= |fl(g^T m)| + |g|^T (r + gamma |m|)`` (bounded up);
    * where the Taylor form of :class:`InverseVertices` holds, for the ``keep`` subsets with the
      smallest such bound per (box, direction) (a minimum over fewer subsets is still an upper bound):
      ``g^T K_S^-1(p) ∈ g^T [M] - sum_i (g^T [G0_i]) δ_i ± |g|^T Rem`` through
      :func:`_abs_sum_bound`, which keeps the first-order cancellations.
    """
    N, nS, n, _ = V.ilo.shape
    c = list(comps)
    fin = V.ok[..., None, None]
    Ilo = np.where(fin, V.ilo[:, :, c], 0.0)                                       # (N, nS, 3, n)
    Ihi = np.where(fin, V.ihi[:, :, c], 0.0)
    taylor = V.centred and V.good.any()
    aG = np.abs(G)
    with np.errstate(all="ignore"):
        m, r = midrad(Ilo, Ihi)
        r = up_nonneg(r + np.abs(m) * higham_gamma(4))
        mt = np.swapaxes(m, -1, -2).reshape(N, -1, 3)                               # (N, nS n, 3)
        rt = np.swapaxes(r, -1, -2).reshape(N, -1, 3)
        a = np.abs(mt @ np.swapaxes(G, 1, 2))                                        # (N, nS n, nd)
        t = up_nonneg(a + up_matmul_nonneg(rt, np.swapaxes(aG, 1, 2))).reshape(N, nS, n, -1)
        hn = up_nonneg(up_nonneg(t.sum(axis=2)) * (1 + 2 * higham_gamma(n)))                     # (N, nS, nd)
        hn = np.where(V.ok[..., None] & np.isfinite(hn), hn, _INF)
        h = hn.min(axis=1)                                                           # (N, nd)
        if taylor:
            g4 = V.good[..., None, None]
            parts = [midrad(np.where(g4, V.M[0][:, :, c], 0.0), np.where(g4, V.M[1][:, :, c], 0.0))]
            parts += [midrad(np.where(g4, x[:, :, c], 0.0), np.where(g4, y[:, :, c], 0.0)) for x, y in V.G0]
            Rc = np.where(g4, V.Rem[:, :, c], 0.0)
            hs = [x.reshape(N, 1, 1, 1) for x in V.h]
            k = min(keep, nS)
            sel = np.swapaxes(np.argsort(hn, axis=1)[:, :k], 1, 2)                  # (N, nd, k)
            bi = np.arange(N)[:, None, None]

            def gdot(mm, rr):   # g^T X for the picked subsets, as mid ± rad: (N, nd, k, n)
                mm, rr = mm[bi, sel], rr[bi, sel]                                   # (N, nd, k, 3, n)
                am = np.einsum("Ngj,Ngkjn->Ngkn", G, mm)
                e = np.einsum("Ngj,Ngkjn->Ngkn", aG, up_nonneg(rr + np.abs(mm) * higham_gamma(4)))
                return am, up_nonneg(e * (1 + 2 * higham_gamma(4)))

            (am, ar), *B = [gdot(*pr) for pr in parts]
            rem = gdot(np.zeros_like(Rc), Rc)[1]                                     # |g|^T Rem
            T = _abs_sum_bound(am, ar, [x[0] for x in B], [x[1] for x in B], rem, hs, axis=-1)
            T = np.where(V.good[bi, sel], T, _INF).min(axis=2)
            h = np.minimum(h, T)
    return h


def _restrict_to_bounding_box(KSlo, KShi, U, signs):
    """Enclosures ``[f]`` of ``{v : K v = s, K ∈ [K_S], |v_k| <= U_k}`` for each sign vector ``s`` and
    whether that set is certainly empty: ``(flo, fhi, empty)`` of shapes ``(N, nS, ns, n)``, ``(N, nS, ns)``.

    For any float ``C`` (here ``~ mid([K_S])^-1``) and any solution ``v ∈ B_U`` of ``K v = s``:
    ``v = C s + (I - C K) v ∈ [C s] + [R] B_U`` with ``[R] ⊇ I - C [K_S]``, and ``[R] B_U ⊆
    ±(mag([R]) U)``. No assumption on the regularity of ``[K_S]``. Boxes with a non-finite ``U``
    get no restriction."""
    from intervalcdpr.linalg import inv_mid

    n = KSlo.shape[-1]
    C, _ = inv_mid(KSlo, KShi)
    eye = np.eye(n)
    Rlo, Rhi = sub(eye, eye, *matmul_midrad(C, C, KSlo, KShi))
    fin = np.isfinite(U).all(axis=-1)                                               # (N,)
    Uf = np.where(fin[:, None], U, 0.0)
    RB = up_matmul_nonneg(mag(Rlo, Rhi), np.broadcast_to(Uf[:, None, :, None], Rlo.shape[:-1] + (1,)))[..., 0]
    cslo, cshi = _sign_expand(C, C, signs)                                          # (N, nS, ns, n)
    RB = RB[:, :, None, :]
    flo, fhi = add(cslo, cshi, -RB, RB)
    Ub = Uf[:, None, None, :]
    flo, fhi = np.maximum(flo, -Ub), np.minimum(fhi, Ub)
    f4 = fin[:, None, None, None] & np.isfinite(RB)
    flo, fhi = np.where(f4, flo, -_INF), np.where(f4, fhi, _INF)
    empty = (flo > fhi).any(axis=-1)
    return flo, fhi, empty


def sensitivity_bounds(kin, lo, hi, index: str = "point", norm: str = "inf"):
    """Certified ``(lower, upper)`` of the index over each box: ``lower <= sigma(p) <= upper`` for all p in the box.

    ``kin``: :class:`PlanarKinematics` (``lo, hi``: ``(N, 2)`` position boxes) or
    :class:`SpatialKinematics` (``(N, 3)``; with an orientation box the bounds hold for every
    orientation of it too). ``upper`` is ``inf`` where the box may contain a singular pose (or a
    verified solve failed).
    """
    validate_index(index, norm)
    lo = np.atleast_2d(np.asarray(lo, dtype=np.float64))
    hi = np.atleast_2d(np.asarray(hi, dtype=np.float64))
    if kin.n != 3 and len(lo) > _CHUNK6:
        parts = [sensitivity_bounds(kin, lo[i:i + _CHUNK6], hi[i:i + _CHUNK6], index, norm)
                 for i in range(0, len(lo), _CHUNK6)]
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
    Klo, Khi = kin.jacobian(lo, hi)
    pm = 0.5 * lo + 0.5 * hi
    Kmlo, Kmhi = kin.jacobian(pm, pm)     # enclosure of K at the box centre
    with np.errstate(all="ignore"):
        point_lower = _point_lower(Klo, Khi, index, norm, kin)
        if kin.n != 3:
            return _spatial_bounds(kin, lo, hi, Klo, Khi, Kmlo, Kmhi, index, norm, point_lower)
        Ss, ws = _subsets(kin.m)
        V = _Vertices(kin, lo, hi, Klo, Khi, Ss, Kmlo, Kmhi)
        ok = V.ok
        qlo, qhi = _quantity(V.lo, V.hi, ok, index, norm, kin)                   # (N, nS, ns)
        if kin.m == kin.n:
            upper = qhi.max(axis=(1, 2))
            lower = np.maximum(qlo.max(axis=(1, 2)), point_lower)
            return lower, upper
        tlo, thi = V.row_product(kin, Klo, Khi, Kmlo, Kmhi, ws)
        tlo, thi = tlo[..., None], thi[..., None]                                 # one left-out row
        certainly_not = ok & ((tlo > 1.0) | (thi < -1.0)).any(axis=-1)
        upper = np.where(certainly_not, -_INF, qhi).max(axis=(1, 2))
        # P is inside the parallelotope {|K_S x|_inf <= 1} of every subset S: the max over the
        # vertices of a subset is an upper bound too (finite where that subset's solves are ok,
        # useful where another subset is singular in the box)
        upper = np.minimum(upper, qhi.max(axis=2).min(axis=1))
        # v / max(1, |K_W v|_inf) is in P (P is convex, symmetric, K_S v = s): a certain vertex
        # (mag <= 1) gives mig(g_v); any other ok candidate a scaled-down, still sound, bound.
        scale = np.maximum(1.0, mag(tlo, thi).max(axis=-1))
        lower = np.where(ok, div(qlo, qlo, scale, scale)[0], 0.0).max(axis=(1, 2))
        lower = np.maximum(lower, point_lower)
        upper = np.where(upper < lower, _INF, upper)  # no candidate left: impossible, stay conservative
        return lower, upper


def float_sensitivity(kin: PlanarKinematics, poses, index: str = "point", norm: str = "inf",
                      phi_rad=None, tol: float = 1e-9) -> np.ndarray:
    """Float sigma at poses ``(N, 2)`` by plain vertex enumeration with numpy (independent check)."""
    K = kin.jacobian_float(poses, phi_rad)
    N, m = K.shape[0], K.shape[1]
    best = np.zeros(N)
    signs = np.array(list(itertools.product((1.0, -1.0), repeat=3)))
    for S in itertools.combinations(range(m), 3):
        KS = K[:, S, :]
        with np.errstate(all="ignore"):
            V = np.linalg.solve(KS[:, None], np.broadcast_to(signs, (N, 8, 3))[..., None])[..., 0]  # (N, 8, 3)
        feas = np.ones(V.shape[:2], dtype=bool)
        for w in set(range(m)) - set(S):
            feas &= np.abs(np.einsum("nj,nvj->nv", K[:, w, :], V)) <= 1 + tol
        if index == "rotation":
            q = np.abs(V[..., 2])
        elif norm == "inf":
            q = np.max(np.abs(V[..., :2]), axis=-1)
        else:
            q = np.hypot(V[..., 0], V[..., 1])
        best = np.maximum(best, np.where(feas, q, 0.0).max(axis=1))
    return best


# ----------------------------------------------------------------------------
# controllable workspace
# ----------------------------------------------------------------------------

def signed_minors(kin: PlanarKinematics, lo, hi):
    """Enclosures of ``(-1)^k det A^(k)``, ``k = 1..4``, over boxes: pair of ``(N, 4)`` arrays.

    Columns ``[n_i; m_i]``; ``det[w_a w_b w_c] = m_a (n_b x n_c) - m_b (n_a x n_c) + m_c (n_a x n_b)``
    and ``n_i x n_j = n_i x (e_j - e_i)`` is affine in ``x, y`` with one occurrence each.
    """
    if kin.m != 4:
        raise ValueError(f"controllable workspace needs n + 1 = 4 cables, {kin.robot_name} has {kin.m}")
    lo = np.atleast_2d(np.asarray(lo, dtype=np.float64))
    hi = np.atleast_2d(np.asarray(hi, dtype=np.float64))
    nx, ny, mm = kin.columns(lo, hi)

    def cross(i, j):  # n_i x n_j over the boxes
        dx = sub(kin.ex[0][j], kin.ex[1][j], kin.ex[0][i], kin.ex[1][i])
        dy = sub(kin.ey[0][j], kin.ey[1][j], kin.ey[0][i], kin.ey[1][i])
        return sub(*mul(nx[0][:, i], nx[1][:, i], *dy), *mul(ny[0][:, i], ny[1][:, i], *dx))

    def col(v, i):
        return v[0][:, i], v[1][:, i]

    out_lo, out_hi = [], []
    for k in range(4):
        a, b, c = [i for i in range(4) if i != k]
        t1 = mul(*col(mm, a), *cross(b, c))
        t2 = mul(*col(mm, b), *cross(a, c))
        t3 = mul(*col(mm, c), *cross(a, b))
        dlo, dhi = add(*sub(*t1, *t2), *t3)
        if k % 2 == 1:   # (-1)^k with k counted from 0 (the common sign is irrelevant)
            dlo, dhi = neg(dlo, dhi)
        out_lo.append(dlo)
        out_hi.append(dhi)
    return np.stack(out_lo, axis=1), np.stack(out_hi, axis=1)


def controllable_verdict(kin: PlanarKinematics, lo, hi) -> np.ndarray:
    """PavingVerdict per box for wrench closure (signed-minor test)."""
    dlo, dhi = signed_minors(kin, lo, hi)
    pos, negv = dlo > 0, dhi < 0
    inner = pos.all(axis=1) | negv.all(axis=1)
    outer = pos.any(axis=1) & negv.any(axis=1)
    v = np.full(len(dlo), PavingVerdict.UNKNOWN, dtype=np.int8)
    v[outer] = PavingVerdict.OUTER
    v[inner] = PavingVerdict.INNER
    return v


def float_controllable(kin: PlanarKinematics, poses, phi_rad=None) -> np.ndarray:
    """Float signed-minor wrench-closure test at poses ``(N, 2)`` (non-unit columns)."""
    A = np.swapaxes(kin.jacobian_float(poses, phi_rad), 1, 2)   # (N, 3, 4)
    D = np.stack([(-1) ** k * np.linalg.det(np.delete(A, k, axis=2)) for k in range(4)], axis=1)
    return (D > 0).all(axis=1) | (D < 0).all(axis=1)
