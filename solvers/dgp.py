"""The complete direct geometrico-static problem: every equilibrium for given cable lengths.

For each non-empty set W of taut cables (7 for 3 cables, 15 for 4), the
equations of :mod:`solvers.formulation` are solved over their bounded,
complete domain by the certified branch-and-prune solver. A solution is an
equilibrium when the slack cables are proven slack (|B_k − A_k| < ρ_k on its
existence box). A single taut cable gives a one-parameter family (the
platform hangs from, or balances above, the cable's end and turns freely
about the load direction); it is reported as a family with the arcs of the
rotation angle on which every other cable is proven slack.

Stability comes from the reduced Hessian (:mod:`solvers.stability`): True or
False only when proven over the existence box, otherwise None.
"""
from __future__ import annotations

import itertools
import math
import os
import time
from typing import Callable, Sequence

import numpy as np
import sympy

from intervalcdpr.expr import System
from intervalcdpr.parallel import run
from intervalcdpr.robot import Robot, RobotFileError
from intervalcdpr.solver import Smear, Solver

from .equilibrium import dgp_contractor
from .formulation import build
from .formulation_r3 import solve_subset_r3
from .result import DGPResult, Equilibrium, SubsetReport, equilibrium_at_root
from .settings import DgpSettings, SolveJobWithSettings

#: the public names (the result types are defined in :mod:`solvers.result`, the settings in
#: :mod:`solvers.settings`, and re-exported here for ``from solvers.dgp import ...``)
__all__ = ["DGPResult", "DgpSettings", "Equilibrium", "SubsetReport", "single_cable_family", "solve_dgp",
           "solve_subset", "subsets_of"]


def subsets_of(m: int, spec="all") -> list[tuple[int, ...]]:
    """Taut sets: ``"all"`` (every non-empty subset, largest first) or explicit 0-based tuples."""
    if spec == "all":
        out = []
        for k in range(m, 0, -1):
            out.extend(itertools.combinations(range(m), k))
        return out
    return [tuple(sorted(s)) for s in spec]


def solve_subset(robot: Robot, lengths, taut: Sequence[int], tension=None, sign_free: bool = False,
                 eps: float = 1e-8, backend: str = "serial", n_jobs: int = 2, scheduler=None, client=None,
                 time_limit: float | None = None, max_boxes: int | None = None, chunk_boxes: int = 200_000,
                 progress: Callable | None = None, checkpoint: str | None = None, formulation: str = "r1",
                 settings: DgpSettings | None = None):
    """Solve one taut set with |W| >= 2: (accepted equilibria, undecided boxes, SolveResult, Formulation).

    ``formulation``: ``"r1"`` (points and tensions) or ``"r3"`` (tension-free rank condition,
    :mod:`solvers.formulation_r3`; used for taut sets of 3 cables, R1 for the others).
    ``settings``: the search strategy (:class:`~solvers.settings.DgpSettings`, default
    ``DgpSettings()``; docs/tuning.md).

    ``checkpoint``: a directory where finished chunks of the search are kept; a later call with the
    same problem and settings skips them (:func:`intervalcdpr.parallel.run`). ``chunk_boxes``: boxes
    a chunk may process before its rest is split into new chunks; every chunk restarts the search
    with small batches, so small chunks cost time (Berti all-taut, serial: 49.5 s CPU with 200 000,
    77.5 s with 20 000, benchmarks/bench_dgp.py)."""
    if formulation not in ("r1", "r3"):
        raise ValueError(f"formulation: expected 'r1' or 'r3', got {formulation!r}")
    settings = DgpSettings() if settings is None else settings
    if formulation == "r3" and len(taut) == 3:
        return solve_subset_r3(robot, lengths, taut, tension, sign_free, eps, backend, n_jobs, scheduler, client,
                               time_limit, max_boxes, chunk_boxes, progress, checkpoint, settings=settings)
    form = build(robot, lengths, taut, tension, sign_free)
    solver = Solver(form.system, dgp_contractor(form, settings), Smear(settings.smear_for(form.mode)), eps=eps,
                    batch=settings.batch, certify_width=settings.certify_width, multisect=settings.multisect)
    res = run(SolveJobWithSettings(solver, settings), form.lo, form.hi, backend=backend, n_jobs=n_jobs,
              scheduler=scheduler, client=client, chunk_boxes=chunk_boxes, initial_chunks=settings.initial_chunks,
              max_boxes=max_boxes, time_limit=time_limit, progress=progress, checkpoint=checkpoint)
    eqs: list[Equilibrium] = []
    undecided = [{"taut": [i + 1 for i in form.taut], "lo": a.tolist(), "hi": b.tolist()}
                 for a, b in zip(res.undecided_lo, res.undecided_hi)]
    for s in res.solutions:
        if s.feasible is not True:
            undecided.append({"taut": [i + 1 for i in form.taut], "lo": s.exist_lo.tolist(), "hi": s.exist_hi.tolist(),
                              "note": "equilibrium found, slack cables not proven slack"})
            continue
        tlo, thi = form.tension_enclosure(s.exist_lo, s.exist_hi)
        eqs.append(equilibrium_at_root(form, s.x, s.exist_lo, s.exist_hi, s.unique_lo, s.unique_hi,
                                       bool(s.certified), tlo, thi))
    return eqs, undecided, res, form


def single_cable_family(robot: Robot, lengths, i: int, pieces: int = 720) -> tuple[list[Equilibrium], list]:
    """The one-parameter families with only cable ``i`` taut.

    The cable hangs along the load direction f = F/|F|: B_i = A_i + ρ_i f,
    τ_i = |F|, and the load point G lies on the same line, below B_i (hanging,
    stable transversally to the family) or above it (balanced, unstable). The
    platform turns freely about that line by an angle θ. Each other cable k
    must be slack: |B_k(θ) − A_k|² < ρ_k², a trigonometric polynomial in θ;
    θ ∈ [0, 2π) is paved into ``pieces`` intervals evaluated in interval
    arithmetic, and the arcs reported are unions of pieces proven admissible.
    Returns (families with a non-empty admissible set, undecided pieces).
    """
    m = robot.m
    F = np.array([float(v) for v in robot.force])
    Fn = float(np.linalg.norm(F))
    fdir = sympy.Matrix(robot.force) / sympy.sqrt(sympy.Matrix(robot.force).dot(sympy.Matrix(robot.force)))
    rho = [sympy.sympify(v) for v in lengths]
    A = [sympy.Matrix(c.base) for c in robot.cables]
    P = [sympy.Matrix(c.platform) for c in robot.cables]
    g = sympy.Matrix(robot.point)
    Bi = A[i] + rho[i] * fdir
    d_vec = g - P[i]
    dist = sympy.sqrt(d_vec.dot(d_vec))
    th = sympy.Symbol("theta")
    out, und = [], []
    for branch, sign in (("hanging", 1), ("balanced", -1)):
        if dist == 0 and branch == "balanced":
            continue
        # R0: a rotation taking the platform vector g - b_i to sign * dist * f
        target = np.array([float(v) for v in fdir]) * sign
        src = np.array([float(v) for v in d_vec])
        R0 = _align(src, target) if float(dist) > 0 else np.eye(3)
        # rotation about f by theta, composed with R0 (float R0 is exact data for the family's chart)
        fx, fy, fz = [float(v) for v in fdir]
        K = sympy.Matrix([[0, -fz, fy], [fz, 0, -fx], [-fy, fx, 0]])
        Rth = sympy.eye(3) + sympy.sin(th) * K + (1 - sympy.cos(th)) * K * K
        R0s = sympy.Matrix(R0.tolist())
        cons = []
        for k in range(m):
            if k == i:
                continue
            Bk = Bi + Rth * R0s * (P[k] - P[i])
            cons.append((Bk - A[k]).dot(Bk - A[k]) - rho[k] ** 2)
        if not cons:
            arcs = [[0.0, 2 * math.pi]]
        else:
            S = System(cons, [th])
            edges = np.linspace(0.0, 2 * math.pi, pieces + 1)
            lo, hi = edges[:-1, None], edges[1:, None]
            glo, ghi = S.eval(lo, hi)
            inner = np.all(ghi < 0, axis=1)
            outer = np.any(glo >= 0, axis=1)
            boundary = ~inner & ~outer
            arcs = _merge_arcs(lo[inner, 0], hi[inner, 0])
            if boundary.any():
                und.extend({"taut": [i + 1], "family": branch, "theta": [float(a), float(b)]}
                           for a, b in zip(lo[boundary, 0], hi[boundary, 0]))
        if not arcs:
            continue
        theta0 = arcs[0][0] + 0.5 * (arcs[0][1] - arcs[0][0])
        Rn = np.array(Rth.subs(th, theta0).evalf(), dtype=float) @ R0
        Bn = np.array([float(v) for v in Bi])
        pts = np.array([Bn + Rn @ (np.array([float(v) for v in P[k]]) - np.array([float(v) for v in P[i]]))
                        for k in range(m)])
        com = Bn + Rn @ np.array([float(v) for v in d_vec])
        tens = np.zeros(m)
        tens[i] = Fn
        out.append(Equilibrium((i,), tens, pts, com, Rn, True, branch == "hanging", True,
                               stability_note=("stable transversally to the family (free rotation about the load "
                                               "direction)" if branch == "hanging" else "load above the anchor: unstable"),
                               arcs=arcs))
    return out, und


def _align(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """A rotation matrix taking the direction of ``a`` to the direction of ``b``."""
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    v = np.cross(a, b)
    c = float(a @ b)
    if np.linalg.norm(v) < 1e-15:
        if c > 0:
            return np.eye(3)
        perp = np.array([1.0, 0, 0]) if abs(a[0]) < 0.9 else np.array([0, 1.0, 0])
        axis = np.cross(a, perp)
        axis /= np.linalg.norm(axis)
        return 2 * np.outer(axis, axis) - np.eye(3)
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + K + K @ K / (1 + c)


def _merge_arcs(lo: np.ndarray, hi: np.ndarray) -> list:
    arcs: list = []
    for a, b in zip(lo, hi):
        if arcs and a <= arcs[-1][1]:
            arcs[-1][1] = float(b)
        else:
            arcs.append([float(a), float(b)])
    return arcs


def solve_dgp(robot: Robot, lengths=None, taut="all", tension=None, sign_free: bool = False, eps: float = 1e-8,
              backend: str = "serial", n_jobs: int = 2, scheduler=None, client=None,
              time_limit: float | None = None, progress: Callable | None = None,
              checkpoint: str | None = None, formulation: str = "r1",
              max_boxes: int | None = None, settings: DgpSettings | None = None) -> DGPResult:
    """Every equilibrium of ``robot`` for the cable lengths (default: the robot file's).

    ``formulation``: ``"r1"`` (default) or ``"r3"`` for the taut sets of 3 cables (the
    tension-free rank condition of :mod:`solvers.formulation_r3`; other taut sets use R1).
    ``settings``: the search strategy (:class:`~solvers.settings.DgpSettings`, default
    ``DgpSettings()``: the measured defaults, docs/tuning.md); it changes boxes and time, not
    what is proven.

    ``taut``: ``"all"`` or a list of 0-based taut sets. ``tension``: a (lo, hi)
    range for the tensions (default: the robot file's common range if every
    cable has one, else unbounded, through homogeneous coordinates).
    ``sign_free`` drops the sign condition on tensions (homogeneous mode only).
    ``time_limit`` and ``max_boxes`` apply to each taut set. ``checkpoint``: a directory keeping the finished
    chunks of every taut set's search (one subdirectory per set), so that an interrupted or
    budget-stopped run started again with the same arguments resumes where it stopped.
    """
    if lengths is None:
        if any(c.length is None for c in robot.cables):
            k = next(i for i, c in enumerate(robot.cables) if c.length is None)
            raise RobotFileError(f"cable {k + 1}: length: no cable length given (use --lengths)")
        lengths = [c.length for c in robot.cables]
    else:
        robot = robot.with_lengths(lengths)
        lengths = robot.lengths()
    _check_realisable(robot, lengths)
    if tension is None and all(c.tension is not None for c in robot.cables):
        lows = {c.tension[0] for c in robot.cables}
        highs = {c.tension[1] for c in robot.cables}
        if len(lows) == 1 and len(highs) == 1:
            tension = (lows.pop(), highs.pop())
    t0 = time.perf_counter()
    eqs: list[Equilibrium] = []
    und: list = []
    reports: list[SubsetReport] = []
    certs: list = []
    boxes = 0
    sets = subsets_of(robot.m, taut)
    # a progress callback may also follow the taut sets (start_set / end_set, e.g. the CLI's bar)
    start_set, end_set = getattr(progress, "start_set", None), getattr(progress, "end_set", None)
    for k, W in enumerate(sets, 1):
        if end_set is not None and reports:
            end_set(reports[-1])
        if start_set is not None:
            start_set(k, len(sets), W)
        ts = time.perf_counter()
        if len(W) == 1:
            fam, fund = single_cable_family(robot, lengths, W[0])
            eqs.extend(fam)
            und.extend(fund)
            reports.append(SubsetReport(W, "complete" if not fund else "undecided", not fund, len(fam), len(fam),
                                        len(fund), 0, time.perf_counter() - ts, "closed form"))
            continue
        fname = "r3" if formulation == "r3" and len(W) == 3 else "r1"
        ck = None if checkpoint is None else os.path.join(
            checkpoint, "taut-" + "-".join(str(i + 1) for i in W) + ("-r3" if fname == "r3" else ""))
        e, u, res, form = solve_subset(robot, lengths, W, tension, sign_free, eps, backend, n_jobs, scheduler,
                                       client, time_limit, max_boxes=max_boxes, progress=progress, checkpoint=ck,
                                       formulation=formulation, settings=settings)
        if e:
            from intervalcdpr.certificate import root_problem

            certs.append(root_problem(form.system.equations, form.system.symbols,
                                      [(q.unique_lo, q.unique_hi) for q in e if q.certified],
                                      {"label": "taut " + ",".join(str(i + 1) for i in W), "tension_mode": form.mode},
                                      exist=[(q.exist_lo, q.exist_hi) for q in e if q.certified]))
        eqs.extend(e)
        und.extend(u)
        boxes += res.stats.boxes
        complete = res.complete and all(s.feasible is True or s.feasible is None for s in res.solutions) and not u
        reports.append(SubsetReport(W, res.status.name.lower(), complete, len(res.solutions), len(e), len(u),
                                    res.stats.boxes, time.perf_counter() - ts, form.mode, fname))
    if end_set is not None and reports:
        end_set(reports[-1])
    stats = {"boxes": boxes, "time_s": time.perf_counter() - t0, "subsets": len(reports)}
    return DGPResult(robot.name, [float(v) for v in lengths], eqs, und, reports, stats, certs)


def _check_realisable(robot: Robot, lengths) -> None:
    """Reject lengths no pose can realise: two taut-able cables whose spheres cannot hold the platform."""
    A = robot.base_points()
    P = robot.platform_points()
    L = np.array([float(v) for v in lengths])
    for i in range(robot.m):
        for j in range(i):
            # |B_i - B_j| = |b_i - b_j| is needed with |B_k - A_k| <= rho_k
            dab = np.linalg.norm(A[i] - A[j])
            dpl = np.linalg.norm(P[i] - P[j])
            if dab > L[i] + L[j] + dpl + 1e-12 * (1 + dab):
                raise RobotFileError(f"lengths: cables {j + 1} and {i + 1} are too short to reach a common platform "
                                     f"({L[j]:g} + {L[i]:g} + {dpl:g} < {dab:g} between their base anchors)")
