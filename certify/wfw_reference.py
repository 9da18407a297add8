"""The independent reference of the WFW: a float LP at single poses, and a Monte-Carlo volume.

Nothing here is interval arithmetic or a proof: :func:`lp_margin` solves the
max-margin LP (scipy's HiGHS) on the float wrench matrix of each pose, so that
the certified pavings of :mod:`certify.wfw` can be checked against a computation
that shares none of their code (tests sample poses of INNER and OUTER boxes and
decide each by LP); :func:`mc_volume` estimates the true WFW volume.
"""
from __future__ import annotations

import math
import time

import numpy as np

from .wfw import wrench_matrix

__all__ = ["lp_margin", "lp_feasible", "mc_volume", "catenary_statics"]


def _lp_block(W, V, tmin, tmax):
    """Max-margin LP for a batch of poses; returns margins (B,) or None if HiGHS failed."""
    import scipy.sparse as sp
    from scipy.optimize import linprog

    B, n, m = W.shape
    P = len(V)
    nv = P * m + 1                              # tau per vertex, then s
    nvar = B * nv
    # equalities: W_b tau_{b,p} = V_p
    rows = (np.arange(B)[:, None, None, None] * (P * n) + np.arange(P)[None, :, None, None] * n
            + np.arange(n)[None, None, :, None])
    cols = (np.arange(B)[:, None, None, None] * nv + np.arange(P)[None, :, None, None] * m
            + np.arange(m)[None, None, None, :])
    rows, cols = np.broadcast_arrays(rows, cols)
    vals = np.broadcast_to(W[:, None, :, :], (B, P, n, m))
    Aeq = sp.csr_matrix((vals.ravel(), (rows.ravel(), cols.ravel())), shape=(B * P * n, nvar))
    beq = np.tile(V.ravel(), B)
    # inequalities: -tau + s <= -tmin ; tau + s <= tmax
    tau_idx = (np.arange(B)[:, None] * nv + np.arange(P * m)[None, :]).ravel()
    s_idx = np.repeat(np.arange(B) * nv + P * m, P * m)
    k = len(tau_idx)
    r = np.arange(k)
    Aub = sp.csr_matrix((np.concatenate([-np.ones(k), np.ones(k), np.ones(k), np.ones(k)]),
                         (np.concatenate([r, r, r + k, r + k]), np.concatenate([tau_idx, s_idx, tau_idx, s_idx]))),
                        shape=(2 * k, nvar))
    tmin_t = np.tile(np.tile(tmin, P), B)
    tmax_t = np.tile(np.tile(tmax, P), B)
    bub = np.concatenate([-tmin_t, tmax_t])
    c = np.zeros(nvar)
    c[np.arange(B) * nv + P * m] = -1.0
    big = 1e4 * (float(np.max(tmax)) + 1.0)
    bounds = np.full((nvar, 2), np.nan)
    bounds[:, 0], bounds[:, 1] = -np.inf, np.inf
    bounds[np.arange(B) * nv + P * m, 0] = -big
    res = linprog(c, A_ub=Aub, b_ub=bub, A_eq=Aeq, b_eq=beq, bounds=bounds, method="highs",
                  options={"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10})
    if res.status != 0:
        return None
    return res.x[np.arange(B) * nv + P * m]


def _lp_chunk(blk, V, tmin, tmax):
    r = _lp_block(blk, V, tmin, tmax)
    if r is None:            # some pose made the block infeasible: one by one
        r = np.empty(len(blk))
        for i in range(len(blk)):
            ri = _lp_block(blk[i:i + 1], V, tmin, tmax)
            r[i] = -np.inf if ri is None else ri[0]
    return r


def lp_margin(W, wrench_vertices, tmin, tmax, chunk: int | None = None, n_jobs: int = 1) -> np.ndarray:
    """Tension margin of each pose by LP (scipy HiGHS), independent of the interval code.

    ``W``: float unit wrench matrices (N, n, m) (see :func:`wrench_matrix`). For each pose,
    ``s* = max s`` such that for every vertex ``w`` of the required set there is ``tau`` with
    ``W tau = -w`` and ``tmin + s <= tau <= tmax - s``. The pose is wrench-feasible iff
    ``s* >= 0``; ``-inf`` when some ``-w`` is not in the range of ``W`` (rank deficiency).
    Poses are solved in blocks (one separable LP per block), on ``n_jobs`` processes (joblib).
    """
    W = np.asarray(W, float)
    N, n, m = W.shape
    V = -np.atleast_2d(np.asarray(wrench_vertices, float))
    tmin = np.broadcast_to(np.asarray(tmin, float), (m,)).copy()
    tmax = np.broadcast_to(np.asarray(tmax, float), (m,)).copy()
    if chunk is None:
        chunk = max(1, (12000 if n == 3 else 2500) // (len(V) * m))
    blocks = [W[s:s + chunk] for s in range(0, N, chunk)]
    if n_jobs > 1 and len(blocks) > 1:
        from joblib.externals.loky import get_reusable_executor   # the executor parallel.run uses

        ex = get_reusable_executor(max_workers=n_jobs)
        parts = list(ex.map(_lp_chunk, blocks, [V] * len(blocks), [tmin] * len(blocks), [tmax] * len(blocks)))
    else:
        parts = [_lp_chunk(b, V, tmin, tmax) for b in blocks]
    return np.concatenate(parts) if parts else np.empty(0)


def lp_feasible(robot, x, wrench_vertices, tmin, tmax, rotation=None, base=None, platform=None,
                tol: float = 1e-9, n_jobs: int = 1):
    """LP verdict at single poses: ``(feasible, marginal, margin)`` arrays.

    ``marginal`` marks poses whose margin is within ``tol * max(1, tmax)`` of 0 (a tension
    within that distance of a bound), where the LP cannot decide reliably.
    """
    W = wrench_matrix(robot, x, rotation, base, platform)
    s = lp_margin(W, wrench_vertices, tmin, tmax, n_jobs=n_jobs)
    t = tol * max(1.0, float(np.max(tmax)))
    return s >= 0, np.abs(s) <= t, s


def mc_volume(robot, domain, wrench_vertices, tmin, tmax, rotation=None, n_samples: int = 2000,
              seed: int = 0, base=None, platform=None, n_jobs: int = 1) -> dict:
    """Monte-Carlo estimate of the true WFW volume in ``domain`` (LP at uniform random poses)."""
    lo, hi = (np.asarray(d, float) for d in domain)
    rng = np.random.default_rng(seed)
    x = lo + (hi - lo) * rng.random((n_samples, len(lo)))
    t = time.perf_counter()
    feas, _, _ = lp_feasible(robot, x, wrench_vertices, tmin, tmax, rotation, base, platform, n_jobs=n_jobs)
    vol = float(np.prod(hi - lo))
    p = float(np.mean(feas))
    return {"volume": p * vol, "stderr": vol * math.sqrt(p * (1 - p) / n_samples), "fraction": p,
            "samples": n_samples, "time_s": time.perf_counter() - t}


def catenary_statics(robot, x, wrench_vertices, tmin, tmax, rotation=None, starts: int = 24, seed: int = 0,
                     iterations: int = 60):
    """Float decision of the catenary WFW at single poses (no interval code, no proof): for every pose
    of ``x`` (N, 3) and vertex ``w`` of the required set, Newton's method in ``ln H_i`` on the six
    equilibrium equations ``sum_i f_i(H_i) + w = 0`` with inextensible catenaries
    (``f_i = -(H_i h_i + V_B(H_i) z)`` at ``B_i``, :func:`intervalcdpr.cables.catenary_vertical_forces`),
    from the parabolic chord tensions and from ``starts`` random ``H`` (log-uniform in
    ``[1e-3 tmax, tmax]``, so deep-sag solutions are looked for too). A converged solution is
    *admissible* when every winch-end tension is in ``[tmin, tmax]``.

    Returns ``(feasible, margin)`` (N,): feasible when every vertex has an admissible solution, and
    the margin of the best solution found (smallest distance of a winch-end tension to its limits,
    negative outside; ``-inf`` when no solution converged). Square robots (6 cables) only: with more
    cables the statics are underdetermined and this is not a decision procedure.
    """
    from intervalcdpr.cables import GRAVITY

    x = np.atleast_2d(np.asarray(x, float))
    m = robot.m
    if robot.dof != 6 or m != 6:
        raise ValueError("catenary_statics: spatial robots with 6 cables only")
    from .wfw import rotation_matrix
    a, b = robot.base_points(), robot.platform_points()
    R = rotation_matrix(6, rotation)
    r = b @ R.T
    w = np.array([float(c.mass_per_length) * GRAVITY for c in robot.cables])
    d = x[:, None, :] + r[None] - a[None]                           # A -> B (N, m, 3)
    xb = np.hypot(d[..., 0], d[..., 1])
    zb = d[..., 2]
    h = d.copy()
    h[..., 2] = 0.0
    h /= xb[..., None]                                              # horizontal unit A -> B
    L = np.linalg.norm(d, axis=2)
    V = -np.atleast_2d(np.asarray(wrench_vertices, float))         # targets: sum_i f_i = -w_ext
    N, P = len(x), len(V)
    rng = np.random.default_rng(seed)
    tmax_ = float(np.max(tmax))
    # starts: the parabolic chord tensions (6 x 6 solve), then random log-uniform H
    W = wrench_matrix(robot, x, rotation)                           # unit chord wrenches toward A
    ez = np.array([0.0, 0.0, 1.0])
    zw = np.concatenate([np.broadcast_to(ez, d.shape), np.cross(np.broadcast_to(r[None], d.shape), ez)], 2)
    sag = (0.5 * w * L)[..., None] * zw                             # (N, m, 6)
    best = np.full((N, P), -np.inf)
    with np.errstate(all="ignore"):         # deep-sag starts overflow sinh: those starts just fail
        for p in range(P):
            best[:, p] = _catenary_vertex(W, V[p], sag, xb, zb, h, L, r, w, tmin, tmax, tmax_, starts, iterations,
                                          rng)
    margin = best.min(1)
    return margin >= 0, margin


def _catenary_vertex(W, target, sag, xb, zb, h, L, r, w, tmin, tmax, tmax_, starts, iterations, rng):
    """The best winch-end margin over the converged solutions of one vertex (see catenary_statics)."""
    from intervalcdpr.cables import catenary_vertical_forces

    N, m = xb.shape
    ez = np.array([0.0, 0.0, 1.0])
    tau = np.linalg.solve(W, (target[None] + sag.sum(1))[..., None])[..., 0]
    u0 = [np.log(np.clip(tau * xb / L, 1e-3 * tmax_, tmax_))]
    u0 += [rng.uniform(np.log(1e-3 * tmax_), np.log(tmax_), (N, m)) for _ in range(starts)]
    u = np.concatenate(u0, axis=0)                              # (S N, m)
    S = len(u0)
    XB, ZB, HH = (np.concatenate([v] * S, axis=0) for v in (xb, zb, h))
    RR = np.broadcast_to(r[None], (S * N, m, 3))

    def forces(uu):
        H = np.exp(uu)
        _, VB = catenary_vertical_forces(XB, ZB, w[None], H)
        f = -(H[..., None] * HH + VB[..., None] * ez)              # (S N, m, 3)
        return f, H, VB

    for _ in range(iterations):
        f, H, VB = forces(u)
        res = np.concatenate([f.sum(1), np.cross(RR, f).sum(1)], 1) - target
        eps = 1e-6
        _, VBp = catenary_vertical_forces(XB, ZB, w[None], H * np.exp(eps))
        _, VBm = catenary_vertical_forces(XB, ZB, w[None], H * np.exp(-eps))
        dV = (VBp - VBm) / (2 * eps)                                # dV_B / d ln H
        df = -(H[..., None] * HH + dV[..., None] * ez)              # d f_i / d u_i
        J = np.concatenate([df, np.cross(RR, df)], 2).transpose(0, 2, 1)   # (S N, 6, m)
        ok = np.isfinite(J).all(axis=(1, 2)) & np.isfinite(res).all(1)
        Jk = np.where(ok[:, None, None], J, np.eye(6)[None])
        Jk = np.where((np.abs(np.linalg.det(Jk)) > 1e-300)[:, None, None], Jk, np.eye(6)[None])
        st = np.linalg.solve(Jk, np.where(ok[:, None], res, 0.0)[..., None])[..., 0]
        st = np.where(np.isfinite(st), st, 0.0)
        scale = np.maximum(1.0, np.abs(st).max(1) / 0.5)        # damped: |d ln H| <= 0.5
        u = np.clip(u - st / scale[:, None], np.log(1e-6 * tmax_), np.log(1e3 * tmax_))
    f, H, VB = forces(u)
    res = np.concatenate([f.sum(1), np.cross(RR, f).sum(1)], 1) - target
    conv = np.linalg.norm(res, axis=1) <= 1e-8 * (1.0 + np.abs(target).max())
    VA, _ = catenary_vertical_forces(XB, ZB, w[None], H)
    TA = np.hypot(H, VA)
    gap = np.minimum(TA - tmin, tmax - TA).min(1)
    gap = np.where(conv & np.isfinite(gap), gap, -np.inf).reshape(S, N)
    return gap.max(0)
