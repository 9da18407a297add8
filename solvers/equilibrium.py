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
from intervalcdpr.interval_array import Interval
from intervalcdpr.linalg import solve

from .formulation import Formulation
from .settings import DgpSettings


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

    def __init__(self, form: Formulation, kernel: str = "compiled"):
        self.form = form
        # what evaluates A(x), b(x), solves for the tensions and runs the rows' test ("compiled":
        # intervalcdpr.compiled where it applies, or "numpy"): the same floats either way, so
        # private and not part of a search's fingerprint (as CtcHC4's)
        self._kernel = kernel
        self._encoded = None
        S = form.system
        taut = form.taut
        self.k = len(taut)
        names = form.names
        self.tvars = [names.index(f"tau{i + 1}") if form.mode == "bounded" else names.index(f"u{i + 1}")
                      for i in taut]
        self.u0 = names.index("u0") if form.mode != "bounded" else None
        F = sympy.Matrix(form.robot.force)
        self.Fn = sympy.sqrt(F.dot(F))
        fn_lo, fn_hi = Interval.exact(self.Fn).lo, Interval.exact(self.Fn).hi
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
        elo, ehi = self._evaluate(xlo, xhi)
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
        tlo, thi, ok = solve(Slo, Shi, rhs_lo, rhs_hi, kernel=self._solve_kernel())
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
        dead |= ok & ~self._rows_can_vanish(Alo, Ahi, blo, bhi, rest, tlo, thi)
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


    def _compiled_tape(self):
        """The kernel form of A(x), b(x) (:func:`intervalcdpr.compiled.encode_tape`, built once), or
        None where the numpy path runs (the ``"numpy"`` kernel, numba missing, an operation it does
        not compile)."""
        if self._kernel != "compiled":
            return None
        if self._encoded is None:
            self._encoded = False
            try:
                from intervalcdpr import compiled
            except ImportError:         # numba is missing: the numpy path
                pass
            else:
                self._encoded = compiled.encode_tape(self.evaluator.tape, self.evaluator.f_nodes) or False
        return self._encoded or None

    def _solve_kernel(self):
        """What runs the verified solve after its preconditioner (``linalg.solve``'s ``kernel``):
        :func:`intervalcdpr.compiled.solve_linear`, or None (numpy) for the ``"numpy"`` kernel or
        without numba; the same floats either way."""
        if self._kernel != "compiled":
            return None
        try:
            from intervalcdpr.compiled import solve_linear
        except ImportError:             # numba is missing: the numpy path
            return None
        return solve_linear

    def _evaluate(self, xlo, xhi):
        """A(x), b(x) over each box, as :meth:`System.eval <intervalcdpr.expr.System.eval>` (N, 6k + 6),
        the same floats from either kernel."""
        enc = self._compiled_tape()
        if enc is not None:
            from intervalcdpr.compiled import evaluate
            return evaluate(enc, xlo, xhi)
        return self.evaluator.eval(xlo, xhi)

    def _rows_can_vanish(self, Alo, Ahi, blo, bhi, rows, tlo, thi) -> np.ndarray:
        """Per box: ``0 ∈ b_r + Σ_j A_rj T_j`` for each row ``r`` of ``rows`` (the compiled kernel
        or numpy: the same answer)."""
        if self._kernel == "compiled":
            try:
                from intervalcdpr.compiled import rows_can_vanish
            except ImportError:             # numba is missing: the numpy path
                pass
            else:
                return rows_can_vanish(Alo, Ahi, blo, bhi, rows, tlo, thi)
        take = lambda M: np.take_along_axis(M, rows[:, :, None], axis=1)  # noqa: E731
        plo, phi = ia.mul(take(Alo), take(Ahi), tlo[:, None, :], thi[:, None, :])
        slo, shi = np.take_along_axis(blo, rows, axis=1), np.take_along_axis(bhi, rows, axis=1)
        for j in range(tlo.shape[1]):
            slo, shi = ia.add(slo, shi, plo[:, :, j], phi[:, :, j])
        return ~np.any((slo > 0) | (shi < 0), axis=1)


def dgp_contractor(form: Formulation, settings: DgpSettings | None = None) -> Contractor:
    """The contractor of the R1 DGP searches: HC4, the equilibrium contractor and a Krawczyk-type step.

    ``HC4 & CtcEquilibrium & QuadraticKrawczyk`` on the formulation's square system, with
    ``settings`` (:class:`~solvers.settings.DgpSettings`, default ``DgpSettings()``; what each
    knob does and what was measured: docs/tuning.md):

    * HC4 runs at most ``settings.hc4_passes`` sweeps per box;
    * :class:`CtcEquilibrium` follows for the tension modes of ``settings.equilibrium_modes``;
    * with ``settings.cid_variables`` > 0, constructive interval disjunction
      (:class:`~intervalcdpr.contractors.CtcCID`, 3 slices) on that many unknowns per box, adapted
      per box by ``settings.cid_gain``: with ``settings.cid_contractor`` ``"first"`` it slices with
      HC4 and the equilibrium contractor and follows them; with ``"whole"`` it slices with the
      whole contractor (the last step included) and follows it;
    * with ``settings.polytope_width`` > 0, the polytope hull
      (:class:`~intervalcdpr.polytope.PolytopeHull`, on ``settings.polytope_variables``) runs on
      boxes narrower than that fraction of the search box;
    * the last step is the Krawczyk operator with the exact quadratic remainder
      (:class:`~intervalcdpr.contractors.QuadraticKrawczyk`; the point formulation's equations
      are all of degree 2, and it contracts boxes around an equilibrium from about 4 times the
      width at which interval Newton does), or :class:`~intervalcdpr.contractors.CtcNewton` for a
      system of higher degree or with ``settings.quadratic`` False. It runs on boxes whose
      platform points are narrower than ``settings.newton_width`` times the search box,
      whatever the widths of the tension unknowns. With ``settings.newton_passes`` > 1 it runs
      again on the boxes it shrank by more than a tenth of some width, at most that many times
      (:class:`~intervalcdpr.contractors.CtcFixPoint`).

    Every part keeps every zero of the system in the box, so the composition does.
    """
    from intervalcdpr.contractors import CtcCID, CtcFixPoint, CtcHC4, CtcNewton, CtcQuadraticKrawczyk
    from intervalcdpr.polytope import CtcPolytopeHull

    settings = DgpSettings() if settings is None else settings
    S = form.system
    w0 = np.where(form.hi > form.lo, form.hi - form.lo, 1.0)
    first = CtcHC4(S, max_passes=settings.hc4_passes, kernel=settings.hc4_kernel)
    if settings.equilibrium_for(form.mode):
        first = first & CtcEquilibrium(form, kernel=settings.hc4_kernel)
    cid = settings.cid_variables and settings.cid_contractor
    if cid == "first":
        first = first & CtcCID(first, S, slices=3, variables=settings.cid_variables, gain=settings.cid_gain)
    if settings.polytope_width:
        first = first & CtcPolytopeHull(S, max_width=settings.polytope_width * w0,
                                        variables=settings.polytope_variables)
    # the gate looks at the platform points only: the tension unknowns follow from the points
    # (linearly), and a box whose points are narrow is worth the step however wide its tensions
    # (Carricato all-taut, tensions in [0, 2]: 47.4 s CPU / 183 282 boxes against 201.0 s /
    # 1 345 518 with the tensions gated too, the other core busy)
    gate = settings.newton_width * w0
    gate[3 * form.robot.m:] = np.inf
    last: Contractor | None = None
    if settings.quadratic:
        try:
            last = CtcQuadraticKrawczyk(S, max_width=gate, kernel=settings.hc4_kernel)
        except ValueError:
            pass
    if last is None:
        last = CtcNewton(S, max_width=gate)
    if settings.newton_passes > 1:
        # again where it paid: a box the step shrank is a box it is converging on
        last = CtcFixPoint(last, ratio=0.1, max_iter=settings.newton_passes)
    whole = first & last
    if cid == "whole":
        whole = whole & CtcCID(whole, S, slices=3, variables=settings.cid_variables, gain=settings.cid_gain)
    return whole
