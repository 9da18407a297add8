"""A contractor for the static equilibrium of a DGP formulation, using its linearity in the tensions.

The six equilibrium equations are linear in the tensions: with t the vector
of τ_i / |F| (i ∈ W),

    A(x) t + b(x) = 0,     A (6 × k), b (6),

where x are the platform points. Over a box, A and b are enclosed in interval
arithmetic. For each box a k-row subset S with a well-conditioned midpoint is
chosen, and the interval system A_S t = −b_S is solved by the verified solver
of :mod:`intervalcdpr.linalg` (which also proves every A_S in the box
regular). Every equilibrium of the box has its t in that enclosure T, so:

* the tension unknowns are intersected with what T implies (τ = |F| t in the
  bounded parametrization; u = u_0 t and u_0 = 1/√(1 + |t|²) in the
  homogeneous one);
* the box is refuted if T misses the tension domain, or if some other row
  cannot vanish: 0 ∉ A_R T + b_R.

This is the interval form of eliminating the tensions (the R2/R3 idea of
Berti et al.) without the near-singular divisions of R2.
"""
from __future__ import annotations

import itertools

import numpy as np
import sympy

from intervalcdpr import interval as ia
from intervalcdpr.contractors import Contractor, empty_rows, live_copy, mark_empty
from intervalcdpr.expr import System
from intervalcdpr.linalg import solve

from .formulation import Formulation


def _det(M: np.ndarray) -> np.ndarray:
    """Float determinants of a batch of k × k matrices (..., k, k): the cofactor formula for
    k <= 3 (a few array operations instead of one LU per matrix), LAPACK otherwise. Only used to
    pick well-conditioned rows, so rounding does not matter."""
    k = M.shape[-1]
    if k == 1:
        return M[..., 0, 0]
    if k == 2:
        return M[..., 0, 0] * M[..., 1, 1] - M[..., 0, 1] * M[..., 1, 0]
    if k == 3:
        a, b, c = M[..., 0, 0], M[..., 0, 1], M[..., 0, 2]
        d, e, f = M[..., 1, 0], M[..., 1, 1], M[..., 1, 2]
        g, h, i = M[..., 2, 0], M[..., 2, 1], M[..., 2, 2]
        return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    return np.linalg.det(M)


class CtcEquilibrium(Contractor):
    """Contract the tension unknowns and refute boxes from the linear equilibrium (see module docstring)."""

    def __init__(self, form: Formulation):
        self.form = form
        S = form.system
        taut = form.taut
        self.k = len(taut)
        names = form.names
        self.tvars = [names.index(f"tau{i + 1}") if form.mode == "bounded" else names.index(f"u{i + 1}")
                      for i in taut]
        self.u0 = names.index("u0") if form.mode != "bounded" else None
        F = sympy.Matrix(form.robot.force)
        self.Fn = sympy.sqrt(F.dot(F))
        fn_lo, fn_hi = ia.Interval.exact(self.Fn).lo, ia.Interval.exact(self.Fn).hi
        self.fn = (float(fn_lo), float(fn_hi))
        A = [sympy.Matrix(form.robot.cables[i].base) for i in range(form.robot.m)]
        B = form.point_exprs
        G = form.g_expr
        rows_A = []
        for i in taut:
            col = list((A[i] - B[i]) / form.lengths[i] * self.Fn) + list(B[i].cross(A[i]) / form.lengths[i] * self.Fn)
            rows_A.append(col)
        Amat = sympy.Matrix(rows_A).T                          # 6 x k
        bvec = list(F) + list(G.cross(F))
        exprs = [Amat[r, c] for r in range(6) for c in range(self.k)] + bvec
        self.evaluator = System(exprs, S.symbols)
        self.subsets = np.array(list(itertools.combinations(range(6), self.k)), dtype=np.int64)
        #: the rows left out by each subset, in increasing order
        self.complements = np.array([[r for r in range(6) if r not in row] for row in self.subsets],
                                    dtype=np.int64).reshape(len(self.subsets), 6 - self.k)

    def __repr__(self):
        return f"CtcEquilibrium(taut={list(self.form.taut)}, mode={self.form.mode})"

    def contract(self, lo, hi):
        lo, hi, live = live_copy(lo, hi)
        if live.size == 0:
            return lo, hi
        k = self.k
        xlo, xhi = lo[live], hi[live]
        elo, ehi = self.evaluator.eval(xlo, xhi)
        n = len(live)
        Alo, Ahi = elo[:, : 6 * k].reshape(n, 6, k), ehi[:, : 6 * k].reshape(n, 6, k)
        blo, bhi = elo[:, 6 * k:], ehi[:, 6 * k:]
        finite = np.all(np.isfinite(elo) & np.isfinite(ehi), axis=1)
        # row subset with the best-conditioned midpoint (largest |det| after row scaling)
        Am = (Alo + Ahi) / 2
        Am = np.where(np.isfinite(Am), Am, 0.0)
        scale = np.linalg.norm(Am, axis=2, keepdims=True)
        As = Am / np.where(scale > 0, scale, 1.0)
        sub = As[:, self.subsets, :]                            # (n, C, k, k)
        dets = np.abs(_det(sub))
        pick = np.argmax(dets, axis=1)
        best, rest = self.subsets[pick], self.complements[pick]   # (n, k), (n, 6 - k)
        take = lambda M, rows: np.take_along_axis(M, rows[:, :, None], axis=1)  # noqa: E731
        Slo, Shi = take(Alo, best), take(Ahi, best)
        rhs_lo = -np.take_along_axis(bhi, best, axis=1)
        rhs_hi = -np.take_along_axis(blo, best, axis=1)
        tlo, thi, ok = solve(Slo, Shi, rhs_lo, rhs_hi)
        ok &= finite
        # the tension domain of the box, as t = tau/|F|
        if self.u0 is None:
            dlo, dhi = ia.div(xlo[:, self.tvars], xhi[:, self.tvars], self.fn[0], self.fn[1])
        else:
            u0lo, u0hi = xlo[:, [self.u0]], xhi[:, [self.u0]]
            dlo, dhi = ia.div(xlo[:, self.tvars], xhi[:, self.tvars], u0lo, u0hi)
        tlo, thi = ia.intersect(np.where(ok[:, None], tlo, -np.inf), np.where(ok[:, None], thi, np.inf), dlo, dhi)
        dead = np.any(tlo > thi, axis=1)
        # the other rows must be able to vanish
        Rlo, Rhi = take(Alo, rest), take(Ahi, rest)
        plo, phi = ia.mul(Rlo, Rhi, tlo[:, None, :], thi[:, None, :])
        slo, shi = np.take_along_axis(blo, rest, axis=1), np.take_along_axis(bhi, rest, axis=1)
        for j in range(k):
            slo, shi = ia.add(slo, shi, plo[:, :, j], phi[:, :, j])
        dead |= ok & np.any((slo > 0) | (shi < 0), axis=1)
        # contract the tension unknowns
        nlo, nhi = xlo.copy(), xhi.copy()
        if self.u0 is None:
            clo, chi = ia.mul(tlo, thi, self.fn[0], self.fn[1])
            nlo[:, self.tvars], nhi[:, self.tvars] = ia.intersect(clo, chi, xlo[:, self.tvars], xhi[:, self.tvars])
        else:
            clo, chi = ia.mul(tlo, thi, u0lo, u0hi)
            nlo[:, self.tvars], nhi[:, self.tvars] = ia.intersect(clo, chi, xlo[:, self.tvars], xhi[:, self.tvars])
            sq_lo, sq_hi = ia.sqr(tlo, thi)
            s_lo, s_hi = np.ones(n), np.ones(n)
            for j in range(k):
                s_lo, s_hi = ia.add(s_lo, s_hi, sq_lo[:, j], sq_hi[:, j])
            r_lo, r_hi = ia.sqrt(s_lo, s_hi)
            q_lo, q_hi = ia.div(np.ones(n), np.ones(n), r_lo, r_hi)
            u0n = ia.intersect(q_lo, q_hi, xlo[:, self.u0], xhi[:, self.u0])
            nlo[:, self.u0], nhi[:, self.u0] = u0n
        lo[live], hi[live] = nlo, nhi
        mark_empty(lo, hi, live[dead])
        mark_empty(lo, hi, empty_rows(lo, hi))
        return lo, hi


#: DGP boxes whose platform points are narrower than this fraction of the search domain get the
#: Krawczyk-type step (:func:`dgp_contractor`); 1 gives it to every box. Since the step reads f(c)
#: and J(c) from the quadratic form (one float product per batch), running it on wide boxes costs
#: about what it saves: ``bench_dgp.py --only gate`` (all taut, tensions in [0, 2], 1 against the
#: former 0.2): Berti 4.2 s CPU / 79 816 boxes against 4.3 s / 79 816, Carricato 21.3 s / 212 500
#: against 21.1 s / 215 450
DGP_NEWTON_WIDTH = 1.0

#: the last step of the DGP contractor: the quadratic Krawczyk operator where every equation has
#: degree <= 2 (True), or interval Newton (False; ``bench_dgp.py --only newton`` compares them)
DGP_QUADRATIC = True

#: sweeps of HC4 over the DGP constraints per box. HC4's own default (30, to a near fixpoint)
#: costs more than the bisections it saves (``python benchmarks/bench_dgp.py --only sweeps``).
#: Ad-hoc runs with the settings of this version (one core): Berti all-taut, tensions in [0, 2],
#: 4.7 s CPU / 79 138 boxes with 2 sweeps, 4.4 s / 93 696 with 1; Carricato all-taut, homogeneous
#: tensions, 69.5 s / 560 540 with 2, 72.4 s / 746 028 with 1
DGP_HC4_PASSES = 2


#: unknowns per box sliced by constructive interval disjunction (:class:`~intervalcdpr.contractors.CID`,
#: 3 slices each) after the first contraction; 0 leaves CID out. CID removes boxes but costs about as
#: much time as it saves on the DGP (``python benchmarks/bench_dgp.py --only cid``, all taut, tensions
#: in [0, 2], CPU s / boxes for 0, 1, 2 unknowns: Berti 26.5 / 192 758, 28.6 / 100 978, 34.8 / 77 498;
#: Carricato 235.9 / 1 351 438, 230.8 / 524 666, 247.2 / 338 826), so it is off
DGP_CID_VARIABLES = 0

#: DGP boxes narrower than this fraction of the search domain get the polytope hull of the corner
#: linearization (:class:`~intervalcdpr.polytope.PolytopeHull`, 2 linear programs per unknown in
#: :data:`DGP_POLYTOPE_VARIABLES`); 0 leaves it out. ``bench_dgp.py --only polytope`` (all taut,
#: tensions in [0, 2], off / 0.2): Berti 14.2 s CPU / 74 270 boxes against 29.8 s / 55 852; Carricato
#: 44.8 s / 190 132 against 44.7 s / 190 098 (its tensions stay wider than the gate). So it is off
DGP_POLYTOPE_WIDTH = 0.0

#: the unknowns whose bounds the polytope hull computes (one is enough to refute a box)
DGP_POLYTOPE_VARIABLES = (0,)


#: tension modes whose DGP contractor includes :class:`CtcEquilibrium`. With homogeneous tensions
#: t = u/u_0 and u_0 ∈ [0, 1], so the tension domain it intersects with is unbounded until u_0 is
#: narrow: it refuted 2 336 of the 227 272 boxes of Carricato's all-taut search (HC4 56 850, the
#: quadratic step 62 012) for a fifth of the time. Ad hoc, one core, two runs side by side, without
#: / with: Carricato all taut 26.0 s / 230 440 boxes against 32.2 s / 227 272, {2, 3, 4} 5.2 s
#: against 5.8 s, {1, 3} 1.5 s against 2.0 s, every pair and triple faster; sign-free all taut,
#: 250 000 boxes, 25.2 s against 30.0 s. Bounded tensions keep it: Berti 116 230 boxes without it,
#: 79 876 with it, in about the same time (5.4-6.7 s against 6.1-6.6 s)
DGP_EQUILIBRIUM = {"bounded": True, "homogeneous": False, "homogeneous-signed": False}


def dgp_contractor(form: Formulation) -> Contractor:
    """The contractor of the DGP searches: HC4, the equilibrium contractor and a Krawczyk-type step.

    ``HC4 & CtcEquilibrium & QuadraticKrawczyk`` on the formulation's square system
    (CtcEquilibrium only for the tension modes of :data:`DGP_EQUILIBRIUM`), one
    pass per box and at most :data:`DGP_HC4_PASSES` sweeps of HC4 (iterating to a
    fixpoint costs more than the extra bisections it saves, benchmarks/bench_dgp.py).
    The point formulation's equations are all of degree 2, so the Krawczyk operator
    with the exact quadratic remainder applies
    (:class:`~intervalcdpr.contractors.QuadraticKrawczyk`); it contracts boxes around
    an equilibrium from about 4 times the width at which interval Newton does, and
    replaces it (a system of higher degree, or :data:`DGP_QUADRATIC` False, gets
    :class:`~intervalcdpr.contractors.CtcNewton`). It runs on boxes whose platform
    points are narrower than :data:`DGP_NEWTON_WIDTH` times the search box (by default
    every box: the quadratic step costs less than what it refutes; interval Newton is
    gated at the same fraction), whatever the widths of the tension unknowns. With :data:`DGP_CID_VARIABLES` > 0, the first two are followed
    by their CID on that many unknowns; with :data:`DGP_POLYTOPE_WIDTH` > 0 the
    polytope hull (:class:`~intervalcdpr.polytope.PolytopeHull`) runs before the
    last step on boxes narrower than that fraction of the search box. Every part keeps
    every zero of the system in the box, so the composition does.
    """
    from intervalcdpr.contractors import CID, HC4, CtcNewton, QuadraticKrawczyk
    from intervalcdpr.polytope import PolytopeHull

    S = form.system
    w0 = np.where(form.hi > form.lo, form.hi - form.lo, 1.0)
    first = HC4(S, max_passes=DGP_HC4_PASSES)
    if DGP_EQUILIBRIUM[form.mode]:
        first = first & CtcEquilibrium(form)
    if DGP_CID_VARIABLES:
        first = first & CID(first, S, slices=3, variables=DGP_CID_VARIABLES)
    if DGP_POLYTOPE_WIDTH:
        first = first & PolytopeHull(S, max_width=DGP_POLYTOPE_WIDTH * w0, variables=DGP_POLYTOPE_VARIABLES)
    # the gate looks at the platform points only: the tension unknowns follow from the points
    # (linearly), and a box whose points are narrow is worth the step however wide its tensions
    # (Carricato all-taut, tensions in [0, 2]: 47.4 s CPU / 183 282 boxes against 201.0 s /
    # 1 345 518 with the tensions gated too, the other core busy)
    gate = DGP_NEWTON_WIDTH * w0
    gate[3 * form.robot.m:] = np.inf
    last: Contractor | None = None
    if DGP_QUADRATIC:
        try:
            last = QuadraticKrawczyk(S, max_width=gate)
        except ValueError:
            pass
    if last is None:
        last = CtcNewton(S, max_width=gate)
    return first & last
