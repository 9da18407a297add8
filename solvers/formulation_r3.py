"""The R3 formulation of the DGP for a taut set of three cables: tension-free, through rank M(P) ≤ 3.

Berti, Merlet & Carricato (CableCon 2012, §3.3, eqs 12–17; PROBLEMS.md §3.2).
The equilibrium ``Σ_i (τ_i/ρ_i)(A_i − B_i) + F = 0`` and its moment form say
that the 6 × 4 matrix

    M(P) = [ L_1(P)  L_2(P)  L_3(P)  L_F(P) ],

whose columns are the Plücker vectors of the three cable lines and of the load
line (direction; moment about the pole P), has rank ≤ 3: all its 4 × 4 minors
vanish. With the pole at a base anchor A_k the moment of cable k vanishes, so
the minors on rows (j, 4, 5, 6) factor as ``u_k[j] · det(moments of the other
three columns)``; since ``u_k = B_k − A_k ≠ 0`` (ρ_k > 0) this gives, for each
k in the taut set W = {k, j, l}, one equation (Berti eqs 15–17)::

    det[ (A_j − A_k) × (B_j − A_j),  (A_l − A_k) × (B_l − A_l),  (G − A_k) × F ] = 0.

The unknowns are the platform points only (those of :func:`solvers.formulation.build`,
without the tensions); the equations are the rigid-body and cable-length
equations of the point formulation and these three minors: a square system
for Krawczyk and Newton. Its real zeros in the geometric box contain every
equilibrium of W, with any tension signs, and possibly spurious zeros where
the three chosen minors vanish but M has rank 4.

The tensions are not in the box. They are filtered and recovered afterwards:

* in the search, :class:`CtcTensionFilter` refutes boxes where the tensions,
  enclosed by a verified interval linear solve of three equilibrium rows, miss
  the admissible range, or where another row cannot vanish (the R2/R3 filter of
  Berti §4.6);
* for each certified zero, :func:`recover` encloses its tensions by a verified
  linear solve over the existence box, rejects it when that proves the tensions
  inadmissible (e.g. negative) or proves that no tension vector balances the
  load (a spurious zero), and lifts it to the R1 system (points and tensions,
  12 unknowns): Krawczyk on a box around ``(x, τ)`` plus the arb re-check proves
  a genuine equilibrium; its point part must lie in the R3 zero's uniqueness box,
  so both are the same zero. An equilibrium is accepted only when the tension
  range is proven admissible; anything else stays undecided, never promoted.

The reported boxes, stability and certificates are those of the lifted R1
root, so the output has the same form as with R1.
"""
from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass

import numpy as np
import sympy

from intervalcdpr import interval as ia
from intervalcdpr.contractors import Contractor, live_copy, mark_empty
from intervalcdpr.expr import System
from intervalcdpr.linalg import solve as verified_solve
from intervalcdpr.robot import Robot, RobotFileError
from intervalcdpr.rounding import enclose_real

from .formulation import STRICT, Formulation, build
from .result import Equilibrium, equilibrium_at_root
from .settings import DgpSettings, SolveJobWithSettings


@dataclass
class R3Formulation:
    """The R3 system of one taut triple, with the R1 formulation it lifts to.

    ``system`` has the point unknowns of ``r1`` (its first ``nvars`` variables,
    same order) and the equations: rigid body and cable lengths (those of
    ``r1``), then the three minors. ``tension_lo``/``tension_hi``: the
    admissible tension range of every taut cable (``±inf`` when unbounded).
    """

    system: System
    lo: np.ndarray
    hi: np.ndarray
    r1: Formulation
    taut: tuple[int, ...]
    tension_lo: float
    tension_hi: float
    minors: list
    names: list[str]
    A_expr: list            # 6 x 3 sympy entries (row-major) of the equilibrium matrix, in τ
    b_expr: list            # 6 sympy entries: A τ + b = 0

    @property
    def mode(self) -> str:
        if np.isfinite(self.tension_hi) or self.tension_lo > 0:
            return "r3-bounded"
        return "r3-signed" if self.tension_lo == -np.inf else "r3-nonnegative"


def build_r3(robot: Robot, lengths=None, taut=None, tension: tuple | None = None,
             sign_free: bool = False) -> R3Formulation:
    """The R3 equations of ``robot`` for a taut set of exactly three cables (see module docstring).

    ``tension``: an admissible range (lo, hi) for every taut cable, or None (τ ≥ 0, or any sign with
    ``sign_free``). The slack cables (robots with more than 3 cables) keep the inequality
    ``|B_k − A_k|² < ρ_k²`` of the point formulation.
    """
    taut_t = tuple(range(robot.m)) if taut is None else tuple(sorted(set(int(i) for i in taut)))
    if len(taut_t) != 3:
        raise RobotFileError(f"taut: the R3 formulation needs exactly 3 taut cables, got {len(taut_t)}")
    # the R1 (bounded) formulation of the same taut set: its points, geometry and the lift
    r1 = build(robot, lengths, taut_t, tension if tension is not None else (0, 1))
    k = len(taut_t)
    nx = r1.system.nvars - k                       # the tension unknowns come last
    syms = r1.system.symbols[:nx]
    names = r1.names[:nx]
    geo = r1.system.equations[: r1.system.neq - 6]  # rigid body, anchors, lengths (equilibrium last)
    A = [sympy.Matrix(c.base) for c in robot.cables]
    B = r1.point_exprs
    G = r1.g_expr
    F = sympy.Matrix(robot.force)
    minors = []
    for kk in taut_t:
        j, l = [i for i in taut_t if i != kk]
        mj = (A[j] - A[kk]).cross(B[j] - A[j])
        ml = (A[l] - A[kk]).cross(B[l] - A[l])
        mf = (G - A[kk]).cross(F)
        minors.append(mj.dot(ml.cross(mf)))
    m = robot.m
    rho = r1.lengths
    ineqs = [((B[s] - A[s]).dot(B[s] - A[s]) - rho[s] ** 2, -np.inf, STRICT) for s in range(m) if s not in taut_t]
    system = System(list(geo) + minors, syms, inequalities=ineqs, names=names)
    # the equilibrium A(x) τ + b(x) = 0 of the R1 formulation (same equations, tensions factored out)
    cols = [list((A[i] - B[i]) / rho[i]) + list(B[i].cross(A[i]) / rho[i]) for i in taut_t]
    A_expr = [cols[c][r] for r in range(6) for c in range(k)]
    b_expr = list(F) + list(G.cross(F))
    if tension is not None:
        tlo, _ = enclose_real(sympy.sympify(tension[0]))
        _, thi = enclose_real(sympy.sympify(tension[1]))
    else:
        tlo, thi = (-np.inf if sign_free else 0.0), np.inf
    return R3Formulation(system, r1.lo[:nx].copy(), r1.hi[:nx].copy(), r1, taut_t, float(tlo), float(thi),
                         minors, names, A_expr, b_expr)


class TensionEnclosure:
    """Verified enclosure of the tensions of every equilibrium in a batch of point boxes.

    ``enclose(lo, hi)`` returns ``(tlo, thi, ok, spurious)``: where ``ok``, every equilibrium
    with its points in the box has its tensions τ in ``[tlo, thi]`` (a verified solve of the
    three rows of ``A τ = −b`` with the best-conditioned midpoint, which also proves that 3 × 3
    block regular on the box); ``spurious`` is True where, moreover, some other row
    ``A_r τ + b_r`` cannot vanish for τ in that enclosure (no equilibrium in the box at all).
    """

    def __init__(self, form: R3Formulation):
        self.k = len(form.taut)
        self.evaluator = System(list(form.A_expr) + list(form.b_expr), form.system.symbols)
        self.subsets = np.array(list(itertools.combinations(range(6), self.k)), dtype=np.int64)

    def enclose(self, lo, hi):
        k = self.k
        n = len(lo)
        with np.errstate(all="ignore"):
            elo, ehi = self.evaluator.eval(lo, hi)
        finite = np.all(np.isfinite(elo) & np.isfinite(ehi), axis=1)
        Alo, Ahi = elo[:, : 6 * k].reshape(n, 6, k), ehi[:, : 6 * k].reshape(n, 6, k)
        blo, bhi = elo[:, 6 * k:], ehi[:, 6 * k:]
        Am = np.where(np.isfinite(Alo + Ahi), (Alo + Ahi) / 2, 0.0)
        scale = np.linalg.norm(Am, axis=2, keepdims=True)
        As = Am / np.where(scale > 0, scale, 1.0)
        dets = np.abs(np.linalg.det(As[:, self.subsets, :]))
        best = self.subsets[np.argmax(dets, axis=1)]
        rest = np.array([[r for r in range(6) if r not in row] for row in best], dtype=np.int64).reshape(n, 6 - k)
        take = lambda M, rows: np.take_along_axis(M, rows[:, :, None], axis=1)  # noqa: E731
        with np.errstate(all="ignore"):
            tlo, thi, ok = verified_solve(take(Alo, best), take(Ahi, best),
                                          -np.take_along_axis(bhi, best, axis=1),
                                          -np.take_along_axis(blo, best, axis=1))
            ok &= finite
            Rlo, Rhi = take(Alo, rest), take(Ahi, rest)
            plo, phi = ia.mul(Rlo, Rhi, tlo[:, None, :], thi[:, None, :])
            slo, shi = np.take_along_axis(blo, rest, axis=1), np.take_along_axis(bhi, rest, axis=1)
            for j in range(k):
                slo, shi = ia.add(slo, shi, plo[:, :, j], phi[:, :, j])
        spurious = ok & np.any((slo > 0) | (shi < 0), axis=1)
        tlo = np.where(ok[:, None], tlo, -np.inf)
        thi = np.where(ok[:, None], thi, np.inf)
        return tlo, thi, ok, spurious


class CtcTensionFilter(Contractor):
    """Refute point boxes whose tensions are proven inadmissible or that hold no equilibrium.

    The filter of R2/R3 (Berti §4.6) with a verified linear solve instead of a division: a box
    is removed when the enclosure of the tensions misses the admissible range of some cable, or
    when another equilibrium row cannot vanish. It contracts no variable. Every zero of the R3
    system that is an admissible equilibrium survives it (spurious zeros and equilibria with
    inadmissible tensions need not).
    """

    def __init__(self, form: R3Formulation):
        self.form = form
        self.tens = TensionEnclosure(form)

    def __repr__(self):
        f = self.form
        return f"CtcTensionFilter(taut={list(f.taut)}, tension=[{f.tension_lo}, {f.tension_hi}])"

    def contract(self, lo, hi):
        lo, hi, live = live_copy(lo, hi)
        if live.size == 0:
            return lo, hi
        tlo, thi, ok, spurious = self.tens.enclose(lo[live], hi[live])
        miss = np.any((thi < self.form.tension_lo) | (tlo > self.form.tension_hi), axis=1)
        mark_empty(lo, hi, live[(ok & miss) | spurious])
        return lo, hi


def r3_contractor(form: R3Formulation, settings: DgpSettings | None = None) -> Contractor:
    """``HC4 & CtcTensionFilter & CtcNewton`` on the R3 system, with ``settings``
    (:class:`~solvers.settings.DgpSettings`, default ``DgpSettings()``): at most
    ``settings.hc4_passes`` sweeps of HC4 per box (those of the R1 DGP), interval Newton on boxes
    narrower than ``settings.r3_newton_width`` times the search box (per variable)."""
    from intervalcdpr.contractors import CtcHC4, CtcNewton

    settings = DgpSettings() if settings is None else settings
    S = form.system
    w0 = np.where(form.hi > form.lo, form.hi - form.lo, 1.0)
    return (CtcHC4(S, max_passes=settings.hc4_passes, kernel=settings.hc4_kernel) & CtcTensionFilter(form)
            & CtcNewton(S, max_width=settings.r3_newton_width * w0))


@dataclass
class Recovery:
    """What :func:`recover` proved about one certified zero of the R3 system.

    ``verdict``: ``"accepted"`` (an equilibrium, tensions proven admissible, lifted and re-checked
    in arb), ``"rejected"`` (proven not an admissible equilibrium: ``reason`` says why), or
    ``"undecided"``. ``tension_lo``/``tension_hi``: the verified enclosure of the tensions
    (points of W only). With a lift, ``x``, ``exist_*``, ``unique_*`` are the R1 root's (12
    variables, tensions last) and ``lift_certified`` its arb re-check.
    """

    verdict: str
    reason: str
    tension_lo: np.ndarray
    tension_hi: np.ndarray
    x: np.ndarray | None = None
    exist_lo: np.ndarray | None = None
    exist_hi: np.ndarray | None = None
    unique_lo: np.ndarray | None = None
    unique_hi: np.ndarray | None = None
    lift_certified: bool = False


def recover(form: R3Formulation, x, exist_lo, exist_hi, unique_lo, unique_hi, arb=None) -> Recovery:
    """Tensions of a zero of the R3 system proven in ``[exist_lo, exist_hi]`` (unique in ``unique``).

    See the module docstring. ``arb``: an :class:`intervalcdpr.rigorous.ArbSystem` of the R1
    equations (built if None).
    """
    from intervalcdpr.krawczyk import inflate, newton_polish

    tens = TensionEnclosure(form)
    tlo, thi, ok, spurious = tens.enclose(np.asarray(exist_lo, float)[None], np.asarray(exist_hi, float)[None])
    tlo, thi, ok, spurious = tlo[0], thi[0], bool(ok[0]), bool(spurious[0])
    if spurious:
        return Recovery("rejected", "no tension vector balances the load (spurious zero of the minors)", tlo, thi)
    if not ok:
        return Recovery("undecided", "tension system not proven regular on the existence box", tlo, thi)
    if np.any((thi < form.tension_lo) | (tlo > form.tension_hi)):
        return Recovery("rejected", "tensions proven outside the admissible range", tlo, thi)
    # lift to R1: the same zero with its tensions, proven by Krawczyk and re-checked in arb
    r1 = form.r1.system
    nx = form.system.nvars
    x12 = np.concatenate([np.asarray(x, float), (tlo + thi) / 2])
    p = newton_polish(r1, x12)
    if p is None or not np.all(np.isfinite(p)):
        p = x12
    root = inflate(r1, p[None])[0]
    if root is None:
        return Recovery("undecided", "the lift to the R1 system was not certified", tlo, thi)
    if not np.all((unique_lo <= root.exist_lo[:nx]) & (root.exist_hi[:nx] <= unique_hi)):
        return Recovery("undecided", "the lifted R1 root is not inside the R3 uniqueness box", tlo, thi)
    if arb is None:
        from intervalcdpr.rigorous import ArbSystem

        arb = ArbSystem(r1.equations, r1.symbols)
    certified = bool(arb.krawczyk_check(root.unique_lo, root.unique_hi).proven)
    # both are enclosures of the same tensions
    tlo2, thi2 = ia.intersect(tlo, thi, root.exist_lo[nx:], root.exist_hi[nx:])
    if np.any(tlo2 > thi2):      # cannot happen if both proofs hold; refuse to guess
        return Recovery("undecided", "tension enclosures disagree", tlo, thi)
    tlo, thi = tlo2, thi2
    if np.any((thi < form.tension_lo) | (tlo > form.tension_hi)):
        return Recovery("rejected", "tensions proven outside the admissible range", tlo, thi,
                        root.x, root.exist_lo, root.exist_hi, root.unique_lo, root.unique_hi, certified)
    verdict, reason = "accepted", "tensions proven admissible"
    if not (np.all(tlo >= form.tension_lo) and np.all(thi <= form.tension_hi)):
        verdict, reason = "undecided", "tensions not proven inside the admissible range"
    elif not certified:
        verdict, reason = "undecided", "the arb re-check of the lifted R1 root failed"
    return Recovery(verdict, reason, tlo, thi, root.x, root.exist_lo, root.exist_hi, root.unique_lo,
                    root.unique_hi, certified)


def solve_subset_r3(robot: Robot, lengths, taut, tension=None, sign_free: bool = False, eps: float = 1e-8,
                    backend: str = "serial", n_jobs: int = 2, scheduler=None, client=None,
                    time_limit: float | None = None, max_boxes: int | None = None, chunk_boxes: int = 200_000,
                    progress=None, checkpoint: str | None = None, domain=None,
                    settings: DgpSettings | None = None):
    """:func:`solvers.dgp.solve_subset` with the R3 formulation (a taut set of 3 cables).

    Returns ``(accepted equilibria, undecided boxes, SolveResult of the R3 search, R1 Formulation)``:
    the equilibria carry the boxes of their lifted R1 roots (12 variables), so the certificates,
    stability and JSON are those of R1. Zeros proven inadmissible (``recover``: tensions outside the
    range, or spurious) are dropped; the others that are not accepted are listed as undecided
    with the reason. ``domain``: a sub-box ``(lo, hi)`` of the point variables to search instead
    of the whole geometric box (tests, local studies; the run is then complete only for it).
    ``settings``: the search strategy (:class:`~solvers.settings.DgpSettings`; the R3 search uses
    its ``batch``, ``initial_chunks``, ``hc4_passes`` and ``r3_newton_width``, and the solver's
    default smear aggregate).
    """
    from intervalcdpr.parallel import run_many

    search, finish = search_subset_r3(robot, lengths, taut, tension, sign_free, eps, time_limit, max_boxes,
                                      chunk_boxes, progress, checkpoint, domain, settings)
    return finish(run_many([search], backend=backend, n_jobs=n_jobs, scheduler=scheduler, client=client)[0])


def search_subset_r3(robot: Robot, lengths, taut, tension=None, sign_free: bool = False, eps: float = 1e-8,
                     time_limit: float | None = None, max_boxes: int | None = None, chunk_boxes: int = 200_000,
                     progress=None, checkpoint: str | None = None, domain=None,
                     settings: DgpSettings | None = None):
    """The R3 search of :func:`solve_subset_r3` as ``(Search, finish)``: the
    :class:`~intervalcdpr.parallel.Search` to run (alone or beside others,
    :func:`intervalcdpr.parallel.run_many`) and the function turning its result into
    ``solve_subset_r3``'s return value."""
    from intervalcdpr.parallel import Search
    from intervalcdpr.solver import Smear, Solver

    settings = DgpSettings() if settings is None else settings
    form = build_r3(robot, lengths, taut, tension, sign_free)
    solver = Solver(form.system, r3_contractor(form, settings), Smear(kernel=settings.hc4_kernel), eps=eps,
                    batch=settings.batch, kernel=settings.hc4_kernel)
    lo, hi = (form.lo, form.hi) if domain is None else (np.asarray(domain[0], float), np.asarray(domain[1], float))
    search = Search(SolveJobWithSettings(solver, settings), lo, hi, chunk_boxes=chunk_boxes,
                    initial_chunks=settings.initial_chunks, max_boxes=max_boxes, time_limit=time_limit,
                    checkpoint=checkpoint, progress=progress)
    return search, lambda res: _finish_r3(robot, form, res)


def _finish_r3(robot: Robot, form, res):
    """The equilibria, undecided boxes, search result and R1 formulation of a finished R3 search."""
    from intervalcdpr.rigorous import ArbSystem

    r1 = form.r1
    lab = [i + 1 for i in form.taut]
    undecided = [{"taut": lab, "lo": a.tolist(), "hi": b.tolist()}
                 for a, b in zip(res.undecided_lo, res.undecided_hi)]
    eqs: list[Equilibrium] = []
    rejected: list = []
    arb = ArbSystem(r1.system.equations, r1.system.symbols) if res.solutions else None
    for s in res.solutions:
        rec = recover(form, s.x, s.exist_lo, s.exist_hi, s.unique_lo, s.unique_hi, arb)
        if rec.verdict == "rejected":
            rejected.append({"taut": lab, "lo": s.exist_lo.tolist(), "hi": s.exist_hi.tolist(), "note": rec.reason})
            continue
        if s.feasible is not True:
            undecided.append({"taut": lab, "lo": s.exist_lo.tolist(), "hi": s.exist_hi.tolist(),
                              "note": "equilibrium found, slack cables not proven slack"})
            continue
        if rec.verdict != "accepted":
            undecided.append({"taut": lab, "lo": s.exist_lo.tolist(), "hi": s.exist_hi.tolist(),
                              "note": f"R3 zero: {rec.reason}"})
            continue
        tlo = np.zeros(robot.m)
        thi = np.zeros(robot.m)
        tlo[list(form.taut)], thi[list(form.taut)] = rec.tension_lo, rec.tension_hi
        eqs.append(equilibrium_at_root(r1, rec.x, rec.exist_lo, rec.exist_hi, rec.unique_lo, rec.unique_hi,
                                       bool(s.certified) and rec.lift_certified, tlo, thi))
    res.rejected = rejected     # zeros proven inadmissible, with the reason (not an equilibrium)
    # the R1 formulation the roots were lifted to; its mode names the R3 tension range
    return eqs, undecided, res, dataclasses.replace(r1, mode=form.mode)
