"""Polytope hull contraction: linear relaxations of a system, bounded by linear programs (X-Newton).

For a box X and a zero x ∈ X of the equations f, the mean-value theorem at a
corner v of X gives ``f_i(x) = f_i(v) + Σ_j g_ij (x_j − v_j)`` with
``g_ij ∈ J_ij(X)``, the interval Jacobian over X. The sign of ``x_j − v_j``
is known on X (it is ≥ 0 when ``v_j`` is the lower end), so each product is
bounded by one end of ``J_ij(X)`` and ``f_i(x) = 0`` gives two linear
inequalities with float coefficients that every zero in X satisfies
(:func:`linearize`; Araya, Trombettoni & Neveu's X-Taylor, two opposite
corners). The smallest box around the polytope ``{x ∈ X : A x ≤ b}`` is
bounded by 2n linear programs, ``min ±x_k``.

The linear programs are solved in floats, all boxes and objectives at once, by
a batched interior-point method (:func:`lp_duals`); its results are never
trusted. Each new bound comes from the dual multipliers λ ≥ 0 alone
(Neumaier & Shcherbina 2004): for every x ∈ X with ``A x ≤ b``,

    c·x ≥ (c + Aᵀλ)·x − λ·b ≥ min_{x ∈ X} (c + Aᵀλ)·x − λ·b,

evaluated with outward rounding (:func:`safe_lower_bounds`). Any λ ≥ 0 gives a
valid bound, so an inaccurate or failed LP solve only gives a weaker one; a
lower bound above the upper one proves the box holds no zero.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from . import interval as ia
from .contractors import Contractor, empty_rows, mark_empty, narrow_copy
from .expr import System
from .linalg import matmul_midrad

#: interior-point iterations per batch of linear programs (Mehrotra predictor-corrector)
LP_ITERATIONS = 18

#: boxes per batch of linear programs
POLYTOPE_SLICE = 1024


def linearize(system: System, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Linear inequalities ``A x ≤ b`` satisfied by every zero of the equations in each box.

    Returns ``A`` of shape (N, 4·neq, nvars) and ``b`` of shape (N, 4·neq): for each
    equation, the lower and upper linear bounds at the lower corner and at the upper
    corner of the box (module docstring). ``b`` is rounded up, so each row is implied
    by ``f(x) = 0`` for every real x of the box. The mean-value argument needs f C¹
    on the whole box: on a box where some operation is undefined somewhere (a pole, a
    square root of a negative), every row has A = 0 and b = +inf (no information), as
    has a single row whose data are not finite.
    """
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    neq = system.neq
    _, _, jlo, jhi, defined = system.eval_and_jacobian(lo, hi, with_defined=True)
    rows, rhs = [], []
    for corner, sign_pos in ((lo, True), (hi, False)):
        flo, fhi = system.eval(corner, corner, np.arange(neq))
        # x - v >= 0 at the lower corner, <= 0 at the upper one
        a_low = jlo if sign_pos else jhi     # f(x) >= f(v) + a_low (x - v)
        a_up = jhi if sign_pos else jlo      # f(x) <= f(v) + a_up (x - v)
        # f(x) = 0:   a_low x <= a_low v - f_lo(v)   and   -a_up x <= f_hi(v) - a_up v
        dlo, dhi = matmul_midrad(a_low, a_low, corner[:, :, None], corner[:, :, None])
        ulo, _ = matmul_midrad(a_up, a_up, corner[:, :, None], corner[:, :, None])
        _, b1 = ia.sub(dlo[..., 0], dhi[..., 0], flo, flo)
        _, b2 = ia.sub(fhi, fhi, ulo[..., 0], ulo[..., 0])
        rows += [a_low, -a_up]
        rhs += [b1, b2]
    A = np.concatenate(rows, axis=1)
    b = np.concatenate(rhs, axis=1)
    bad = ~(np.all(np.isfinite(A), axis=2) & np.isfinite(b) & defined[:, None])
    A = np.where(bad[:, :, None], 0.0, A)
    b = np.where(bad, np.inf, b)
    return A, b


def lp_duals(A: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray, variables: np.ndarray,
             iterations: int = LP_ITERATIONS) -> np.ndarray:
    """Approximate dual multipliers of ``min ±x_k`` over ``{x ∈ [lo, hi] : A x ≤ b}``, per box.

    Returns λ ≥ 0 of shape (N, 2·len(variables), M): objective ``2q`` is ``min x_k``,
    ``2q + 1`` is ``min −x_k``, for ``k = variables[q]``. A float heuristic: a batched
    Mehrotra predictor-corrector interior-point method on the box scaled to [0, 1]^n
    (the box bounds become rows), a fixed number of iterations for every program;
    nothing rests on its accuracy (see :func:`safe_lower_bounds`).
    """
    N, M, n = A.shape
    var = np.asarray(variables, dtype=np.int64)
    K = 2 * len(var)
    w = np.where(hi > lo, hi - lo, 1.0)
    active = np.isfinite(b)
    eye = np.eye(n)
    with np.errstate(all="ignore"):
        G = A * w[:, None, :]
        h = np.where(active, b - np.einsum("bmj,bj->bm", A, lo), 0.0)
        scale = np.linalg.norm(G, axis=2)
        scale = np.where(active & (scale > 0), scale, 1.0)
        G = np.where(active[:, :, None], G / scale[:, :, None], 0.0)
        # an inactive row, or one with a huge right-hand side, constrains nothing; keep the LP well scaled
        h = np.minimum(np.where(active, h / scale, 1.0), 1e6)
        # the scaled box 0 <= y <= 1 as the last 2n rows: -y <= 0, y <= 1
        G = np.concatenate([G, np.broadcast_to(-eye, (N, n, n)), np.broadcast_to(eye, (N, n, n))], axis=1)
        h = np.concatenate([h, np.zeros((N, n)), np.ones((N, n))], axis=1)
    R = M + 2 * n
    c = np.zeros((N, K, n))
    q = np.arange(len(var))
    c[:, 2 * q, var] = 1.0
    c[:, 2 * q + 1, var] = -1.0
    Gk, GT, hk = G[:, None], np.swapaxes(G, 1, 2)[:, None], h[:, None]     # (N,1,R,n), (N,1,n,R), (N,1,R)
    y = np.full((N, K, n), 0.5)
    sl = np.maximum(hk - (Gk @ y[..., None])[..., 0], 1.0)                 # slacks of the rows
    lam = np.ones((N, K, R))
    with np.errstate(all="ignore"):
        for _ in range(iterations):
            rd = c + (GT @ lam[..., None])[..., 0]
            rp = (Gk @ y[..., None])[..., 0] + sl - hk
            gap = np.sum(lam * sl, -1, keepdims=True) / R
            D = lam / sl
            # G^T diag(D) G, kept numerically regular (a heuristic: only λ's quality depends on it)
            root = np.sqrt(D)[..., None] * Gk
            Kmat = np.swapaxes(root, -1, -2) @ root
            Kdiag = np.diagonal(Kmat, axis1=-2, axis2=-1)
            Kmat += (1e-12 * Kdiag + 1e-200)[..., None] * eye
            Kinv = np.linalg.inv(Kmat)

            def step(rc):
                # Newton step of  c + Gᵀλ = 0,  G y + s = h,  λ s = rc + λ s
                rhs = -rd - (GT @ ((rc + lam * rp) / sl)[..., None])[..., 0]
                dy = (Kinv @ rhs[..., None])[..., 0]
                ds = -rp - (Gk @ dy[..., None])[..., 0]
                return dy, ds, (rc - lam * ds) / sl

            def lengths(ds, dl):
                ap = np.minimum(1.0, np.min(np.where(ds < 0, -sl / ds, np.inf), -1, keepdims=True))
                ad = np.minimum(1.0, np.min(np.where(dl < 0, -lam / dl, np.inf), -1, keepdims=True))
                return ap, ad

            dy, ds, dl = step(-lam * sl)
            ap, ad = lengths(ds, dl)
            gap_aff = np.sum((lam + ad * dl) * (sl + ap * ds), -1, keepdims=True) / R
            sigma = np.clip((gap_aff / np.maximum(gap, 1e-300)) ** 3, 0.0, 1.0)
            dy, ds, dl = step(-lam * sl - dl * ds + sigma * gap)
            ap, ad = lengths(ds, dl)
            y = y + 0.99 * ap * dy
            sl = np.maximum(sl + 0.99 * ap * ds, 1e-14)
            lam = np.maximum(lam + 0.99 * ad * dl, 1e-14)
            bad = ~(np.all(np.isfinite(lam), -1, keepdims=True) & np.all(np.isfinite(y), -1, keepdims=True)
                    & np.all(np.isfinite(sl), -1, keepdims=True))
            if bad.any():
                lam, y, sl = np.where(bad, 1.0, lam), np.where(bad, 0.5, y), np.where(bad, 1.0, sl)
        # back to the unscaled rows and objectives (λ_x = w_k λ_y / scale); the box rows are not
        # needed, the bound over the box takes their place
        lam = lam[..., :M] * (w[:, np.repeat(var, 2)][:, :, None] / scale[:, None, :])
        lam = np.where(np.isfinite(lam) & (lam > 0) & active[:, None, :], lam, 0.0)
    return lam


def safe_lower_bounds(A: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray, variables: np.ndarray,
                      lam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rigorous new bounds ``(nlo, nhi)`` of each variable over ``{x ∈ X : A x ≤ b}``, from any λ ≥ 0.

    For objective ``c = ±e_k`` and its multipliers λ (rows with b = +inf must have
    λ = 0): ``c·x ≥ min_X (c + Aᵀλ)·x − λ·b`` for every x of the polytope, with
    ``Aᵀλ`` and ``λ·b`` enclosed by midpoint-radius products and the minimum over
    X by interval products, all outward rounded. ``nlo > nhi`` proves the
    polytope (hence the box's zero set) empty.
    """
    n = A.shape[2]
    bb = np.where(np.isfinite(b), b, 0.0)
    rlo, rhi = matmul_midrad(lam, lam, A, A)                       # (N, K, n): (Aᵀλ)_j per objective
    var = np.asarray(variables, dtype=np.int64)
    q = np.arange(len(var))
    rlo[:, 2 * q, var], rhi[:, 2 * q, var] = ia.add(rlo[:, 2 * q, var], rhi[:, 2 * q, var], 1.0, 1.0)
    rlo[:, 2 * q + 1, var], rhi[:, 2 * q + 1, var] = ia.sub(rlo[:, 2 * q + 1, var], rhi[:, 2 * q + 1, var], 1.0, 1.0)
    plo, _ = ia.mul(rlo, rhi, lo[:, None, :], hi[:, None, :])
    tot_lo = plo[..., 0]
    for j in range(1, n):
        tot_lo, _ = ia.add(tot_lo, tot_lo, plo[..., j], plo[..., j])
    _, lb_hi = matmul_midrad(lam[..., None, :], lam[..., None, :], bb[:, None, :, None], bb[:, None, :, None])
    bound, _ = ia.sub(tot_lo, tot_lo, lb_hi[..., 0, 0], lb_hi[..., 0, 0])
    bound = np.where(np.isfinite(bound), bound, -np.inf)
    nlo, nhi = lo.copy(), hi.copy()
    nlo[:, var] = np.maximum(lo[:, var], bound[:, 0::2])
    nhi[:, var] = np.minimum(hi[:, var], -bound[:, 1::2])
    return nlo, nhi


class CtcPolytopeHull(Contractor):
    """``X ∩ hull{x ∈ X : A x ≤ b}`` for the corner linearization of the equations (module docstring).

    Keeps every zero of the square equations in X: each row of :func:`linearize`
    holds at every zero of the box, and each new bound is a rigorous consequence of
    those rows (:func:`safe_lower_bounds`). Boxes wider than ``max_width`` (per
    variable) or not bounded are left unchanged.
    """

    def __init__(self, system: System, max_width=np.inf, iterations: int = LP_ITERATIONS,
                 variables: Sequence[int] | None = None):
        self.system = system
        self.variables = np.arange(system.nvars) if variables is None else np.asarray(variables, dtype=np.int64)
        self.max_width = max_width
        self.iterations = iterations

    def __repr__(self):
        return f"CtcPolytopeHull(iterations={self.iterations})"

    def contract(self, lo, hi):
        lo, hi, live = narrow_copy(lo, hi, self.max_width)
        if live.size == 0:
            return lo, hi
        # slices bound the memory of the batched LPs (about 100 kB per box for 12 unknowns)
        for part in np.array_split(live, -(-live.size // POLYTOPE_SLICE)):
            xlo, xhi = lo[part], hi[part]
            A, b = linearize(self.system, xlo, xhi)
            lam = lp_duals(A, b, xlo, xhi, self.variables, self.iterations)
            lo[part], hi[part] = safe_lower_bounds(A, b, xlo, xhi, self.variables, lam)
        mark_empty(lo, hi, empty_rows(lo, hi))
        return lo, hi


PolytopeHull = CtcPolytopeHull  # alias for one release (the name before the Ctc family convention)
