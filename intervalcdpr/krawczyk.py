"""The Krawczyk existence and uniqueness test, and epsilon-inflation around a root.

For a square system f: ℝⁿ → ℝⁿ, a box X, ``c = mid X``, an interval Jacobian
J(X) and any float matrix ``Y`` (here the inverse of mid J(X)), the Krawczyk
operator is::

    K(X) = c − Y f(c) + (I − Y J(X)) (X − c).

If f is C¹ on X (checked: every operation defined on the whole box):

* every zero of f in X lies in K(X), so ``X ∩ K(X) = ∅`` proves X has none;
* ``K(X) ⊂ int X`` proves that X holds **exactly one** zero (Krawczyk / Moore;
  ALIAS node109, Macaulay2 ``krawczykMethod``).

Only the float tier is used here; :mod:`intervalcdpr.rigorous` re-checks a
certificate in arb before anything is reported as certified.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from . import interval as ia
from .expr import System, TapeEvaluator
from .linalg import inv_mid, matmul, matmul_point


class Verdict(enum.IntEnum):
    """Outcome of the Krawczyk test on one box."""

    EMPTY = 0     #: proven: no zero in the box
    UNIQUE = 1    #: proven: exactly one zero in the box
    UNKNOWN = 2   #: nothing proven (wide box, singular or undefined Jacobian, ...)


@dataclass
class KrawczykResult:
    """Per-box results of :func:`krawczyk` on a batch."""

    k_lo: np.ndarray        #: (N, d) lower bounds of K(X) (meaningful where ``valid``)
    k_hi: np.ndarray
    verdict: np.ndarray     #: (N,) int8 array of :class:`Verdict` values
    valid: np.ndarray       #: (N,) f is C¹ on X, X bounded and the preconditioner exists


def krawczyk(system: System, lo: np.ndarray, hi: np.ndarray, kernel: TapeEvaluator | None = None) -> KrawczykResult:
    """Krawczyk operator and verdict for each box of a batch (square equations only).

    ``kernel``: what evaluates ``f(c)`` and the Jacobian's tape (a
    :class:`~intervalcdpr.expr.TapeEvaluator`, e.g. :func:`intervalcdpr.solver.evaluator`'s; None:
    numpy); the same floats, so the same verdicts, either way."""
    if not system.is_square:
        raise ValueError("the Krawczyk test needs as many equations as variables")
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    n, d = lo.shape
    finite = np.all(np.isfinite(lo) & np.isfinite(hi), axis=1) & ~np.any(lo > hi, axis=1)
    if not finite.all():
        # empty or unbounded boxes prove nothing: leave them out of the linear algebra
        klo, khi = np.full((n, d), -np.inf), np.full((n, d), np.inf)
        verdict = np.full(n, Verdict.UNKNOWN, dtype=np.int8)
        valid = np.zeros(n, dtype=bool)
        idx = np.flatnonzero(finite)
        if idx.size:
            sub = krawczyk(system, lo[idx], hi[idx], kernel)
            klo[idx], khi[idx], verdict[idx], valid[idx] = sub.k_lo, sub.k_hi, sub.verdict, sub.valid
        return KrawczykResult(klo, khi, verdict, valid)
    slo, shi = lo, hi
    c = ia.mid(slo, shi)
    fclo, fchi = system.eval(c, c, range(system.neq), kernel)
    try:
        # equations of degree <= 2: the Jacobian is affine, enclosed by one float product
        # (and defined everywhere); no tape of the derivatives is needed
        jlo, jhi = system.quadratic().jacobian(slo, shi)
        defined = np.ones(n, dtype=bool)
    except ValueError:
        _, _, jlo, jhi, defined = system.eval_and_jacobian(slo, shi, with_defined=True, kernel=kernel)
    Y, ok = inv_mid(jlo, jhi)
    valid = finite & defined & ok & np.all(np.isfinite(fclo) & np.isfinite(fchi), axis=1)
    yflo, yfhi = matmul_point(Y, fclo, fchi)
    yjlo, yjhi = matmul_point(Y, jlo, jhi)
    eye = np.broadcast_to(np.eye(d), yjlo.shape)
    mlo, mhi = ia.sub(eye, eye, yjlo, yjhi)
    dlo, dhi = ia.sub(slo, shi, c, c)
    pdlo, pdhi = matmul(mlo, mhi, dlo, dhi)
    klo, khi = ia.sub(c, c, yflo, yfhi)
    klo, khi = ia.add(klo, khi, pdlo, pdhi)
    verdict = np.full(n, Verdict.UNKNOWN, dtype=np.int8)
    ilo, ihi = ia.intersect(klo, khi, slo, shi)
    disjoint = np.any(ilo > ihi, axis=1)
    inside = np.all(ia.is_interior(klo, khi, slo, shi), axis=1)
    verdict[valid & disjoint] = Verdict.EMPTY
    verdict[valid & inside & ~disjoint] = Verdict.UNIQUE
    return KrawczykResult(klo, khi, verdict, valid)


def newton_polish(system: System, x0: np.ndarray, tol: float = 1e-15, max_iter: int = 40,
                  kernel: TapeEvaluator | None = None) -> np.ndarray | None:
    """Float Newton iteration from ``x0``; the point it converged to, or None.

    A heuristic (no proof): its only role is to centre the boxes that
    :func:`inflate` then certifies. ``kernel``: what evaluates the tape (the same floats either way).
    """
    try:
        quadratic = system.quadratic()
    except ValueError:
        quadratic = None

    def at(x):
        # the tape at the point x (midpoints of the point enclosures; a quadratic system's
        # Jacobian from its matrix form): no compiled float copy needed
        if quadratic is not None:
            flo, fhi = system.eval(x[None], x[None], range(system.neq), kernel)
            J = quadratic.jacobian_mr(x[None])[0]
        else:
            flo, fhi, jlo, jhi = system.eval_and_jacobian(x[None], x[None], kernel=kernel)
            with np.errstate(invalid="ignore"):
                J = 0.5 * jlo + 0.5 * jhi
        with np.errstate(invalid="ignore"):
            f = 0.5 * flo[0] + 0.5 * fhi[0]
        ok = np.all(np.isfinite(f)) and np.all(flo[0] <= fhi[0])
        return (f if ok else None), J[0]

    x = np.array(x0, dtype=np.float64)
    for _ in range(max_iter):
        f, J = at(x)
        if f is None:
            return None
        try:
            step = np.linalg.solve(J, f)
        except np.linalg.LinAlgError:
            step = np.linalg.lstsq(J, f, rcond=None)[0]
        if not np.all(np.isfinite(step)):
            return None
        x = x - step
        if np.max(np.abs(step)) <= tol * (1.0 + np.max(np.abs(x))):
            break
    return x if np.all(np.isfinite(x)) and at(x)[0] is not None else None


@dataclass
class CertifiedRoot:
    """A zero of a square system proven to exist and to be unique.

    ``x`` is a float approximation; the zero lies in the existence box
    ``[exist_lo, exist_hi]`` and is the only zero in the uniqueness box
    ``[unique_lo, unique_hi]`` (which contains the existence box).
    """

    x: np.ndarray
    exist_lo: np.ndarray
    exist_hi: np.ndarray
    unique_lo: np.ndarray
    unique_hi: np.ndarray


def inflate(system: System, points: np.ndarray, r0: float = 1e-12, grow: float = 2.0,
            max_tries: int = 15, max_grow: int = 44,
            kernel: TapeEvaluator | None = None) -> list[CertifiedRoot | None]:
    """Epsilon-inflation around approximate roots: existence and maximal uniqueness boxes.

    For each point ``x`` the boxes ``x ± r0 (1 + |x|) grow^k`` for
    ``k = 0..max_grow`` are tested together in one batch. The smallest box
    that passes gives the existence box ``K(X)``, the largest one the
    uniqueness box (maximal inflation, ALIAS ``eps_inflation``: the zero is
    the only one in it). Points for which no radius passes get Rump's
    iteration ``X ← mid K + 1.1 rad K [−1, 1] + 1e-12 [−1, 1]`` (ibex defaults),
    up to ``max_tries`` times. Returns one :class:`CertifiedRoot` or None per point. ``kernel``:
    the Krawczyk test's (:func:`krawczyk`).
    """
    pts = np.atleast_2d(np.asarray(points, dtype=np.float64))
    k, d = pts.shape
    scale = 1.0 + np.abs(pts)
    steps = max_grow + 1
    radii = r0 * grow ** np.arange(steps)                       # (steps,)
    r = radii[None, :, None] * scale[:, None, :]                # (k, steps, d)
    c = np.broadcast_to(pts[:, None, :], r.shape)
    blo, bhi = (c - r).reshape(-1, d), (c + r).reshape(-1, d)
    res = krawczyk(system, blo, bhi, kernel)
    ok = (res.verdict == Verdict.UNIQUE).reshape(k, steps)
    klo, khi = res.k_lo.reshape(k, steps, d), res.k_hi.reshape(k, steps, d)
    out: list[CertifiedRoot | None] = [None] * k
    for i in range(k):
        passing = np.flatnonzero(ok[i])
        if passing.size == 0:
            continue
        a, b = passing[0], passing[-1]
        out[i] = CertifiedRoot(pts[i].copy(), klo[i, a].copy(), khi[i, a].copy(),
                               (pts[i] - r[i, b]).copy(), (pts[i] + r[i, b]).copy())
    # Rump's iteration for the points no radius certified
    todo = np.array([i for i in range(k) if out[i] is None], dtype=np.int64)
    if todo.size == 0:
        return out
    lo, hi = pts[todo] - r0 * scale[todo], pts[todo] + r0 * scale[todo]
    for _ in range(max_tries):
        if todo.size == 0:
            break
        res = krawczyk(system, lo, hi, kernel)
        passed = res.verdict == Verdict.UNIQUE
        for j in np.flatnonzero(passed):
            i = todo[j]
            # the certified zero lies in K(X), which may be away from the start point
            out[i] = CertifiedRoot((res.k_lo[j] / 2 + res.k_hi[j] / 2).copy(), res.k_lo[j].copy(),
                                   res.k_hi[j].copy(), lo[j].copy(), hi[j].copy())
        keep = ~passed
        kl, kh = res.k_lo[keep], res.k_hi[keep]
        fin = np.all(np.isfinite(kl) & np.isfinite(kh), axis=1) & res.valid[keep]
        m = (kl + kh) / 2
        rr = 1.1 * (kh - kl) / 2 + 1e-12 * (1.0 + np.abs(m))
        w = hi[keep] - lo[keep]
        lo = np.where(fin[:, None], m - rr, lo[keep] - w)
        hi = np.where(fin[:, None], m + rr, hi[keep] + w)
        todo = todo[keep]
    return out
