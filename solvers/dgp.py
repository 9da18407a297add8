"""The complete direct geometrico-static problem: every equilibrium for given cable lengths.

For each non-empty set W of taut cables (7 for 3 cables, 15 for 4), the
equations of :mod:`solvers.formulation` are solved over their bounded,
complete domain by the certified branch-and-prune solver. A solution is an
equilibrium when the slack cables are proven slack (|B_k − A_k| < ρ_k on its
existence box). A single taut cable gives a family of equilibria, solved in
closed form and certified by :mod:`solvers.families`: one parameter (the
platform hangs from, or balances above, the cable's end and turns freely
about the load direction; arcs with certified end points) or three (the load
point at the cable's anchor: every rotation, paved). A pair whose load point is at
one of its platform anchors is solved in closed form too (pair families: rotations
about the line through the other cable, :func:`solvers.families.pair_set_at_anchor`);
the ends of families where one more cable reaches its length are decided in the
larger set (:mod:`solvers.boundaries`).

Stability comes from the reduced Hessian (:mod:`solvers.stability`): True or
False only when proven over the existence box, otherwise None.
"""
from __future__ import annotations

import functools
import itertools
import os
import time
from typing import Callable, Sequence

import numpy as np

from intervalcdpr.errors import InputError
from intervalcdpr.parallel import Search, run_many
from intervalcdpr.robot import Robot, RobotFileError
from intervalcdpr.search import SolveStatus
from intervalcdpr.solver import Smear, Solver

from .boundaries import resolve_slack_boundaries
from .dgp_certificate import dgp_certificate, family_problem, robot_record, subset_problem
from .equilibrium import dgp_contractor
from .families import pair_set_at_anchor, single_cable_family
from .formulation import build
from .formulation_r3 import search_subset_r3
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
                 time_limit: float | None = None, max_boxes: int | None = None, chunk_boxes: int = 8192,
                 progress: Callable | None = None, checkpoint: str | None = None, formulation: str = "r1",
                 settings: DgpSettings | None = None, record_tree: bool = False):
    """Solve one taut set with |W| >= 2: (accepted equilibria, undecided boxes, SolveResult, Formulation).

    ``formulation``: ``"r1"`` (points and tensions) or ``"r3"`` (tension-free rank condition,
    :mod:`solvers.formulation_r3`; used for taut sets of 3 cables, R1 for the others).
    ``settings``: the search strategy (:class:`~solvers.settings.DgpSettings`, default
    ``DgpSettings()``; docs/tuning.md).

    ``checkpoint``: a directory where finished chunks of the search are kept; a later call with the
    same problem and settings skips them (:func:`intervalcdpr.parallel.run`). ``chunk_boxes``: boxes
    a chunk (one task) processes before the rest of its frontier is handed back and split into
    ``fanout`` (4) new chunks. The frontier's boxes keep their depths and no box is cut when it is
    split, so the search processes the same boxes in any number of chunks, up to the few boxes around
    a zero another chunk found (Berti all taut: 60 525 boxes in one chunk, 60 526 in chunks of 8192 or
    2000 boxes); small chunks keep every worker busy (Berti all taut, 8192 boxes: 22 chunks) at a few
    milliseconds each."""
    search, finish = search_subset(robot, lengths, taut, tension, sign_free, eps, time_limit, max_boxes,
                                   chunk_boxes, progress, checkpoint, formulation, settings, record_tree)
    return finish(run_many([search], backend=backend, n_jobs=n_jobs, scheduler=scheduler, client=client)[0])


def search_subset(robot: Robot, lengths, taut: Sequence[int], tension=None, sign_free: bool = False,
                  eps: float = 1e-8, time_limit: float | None = None, max_boxes: int | None = None,
                  chunk_boxes: int = 8192, progress: Callable | None = None, checkpoint: str | None = None,
                  formulation: str = "r1", settings: DgpSettings | None = None, record_tree: bool = False):
    """The search of :func:`solve_subset` as ``(Search, finish)``: the compiled taut set as an
    :class:`~intervalcdpr.parallel.Search` (to run alone or beside the other sets,
    :func:`intervalcdpr.parallel.run_many`) and the function turning its result into
    ``solve_subset``'s return value."""
    if formulation not in ("r1", "r3"):
        raise ValueError(f"formulation: expected 'r1' or 'r3', got {formulation!r}")
    settings = DgpSettings() if settings is None else settings
    if formulation == "r3" and len(taut) == 3:
        return search_subset_r3(robot, lengths, taut, tension, sign_free, eps, time_limit, max_boxes, chunk_boxes,
                                progress, checkpoint, settings=settings)
    form = build(robot, lengths, taut, tension, sign_free)
    solver = Solver(form.system, dgp_contractor(form, settings),
                    Smear(settings.smear_for(form.mode), kernel=settings.hc4_kernel), eps=eps,
                    batch=settings.batch, certify_width=settings.certify_width, multisect=settings.multisect,
                    record_tree=record_tree, kernel=settings.hc4_kernel)
    search = Search(SolveJobWithSettings(solver, settings), form.lo, form.hi, chunk_boxes=chunk_boxes,
                    initial_chunks=settings.initial_chunks, max_boxes=max_boxes, time_limit=time_limit,
                    checkpoint=checkpoint, progress=progress)
    return search, lambda res: _finish_r1(form, res)


def _finish_r1(form, res):
    """The accepted equilibria, undecided boxes, search result and formulation of a finished R1 search."""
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


class _SetDisplay:
    """Shows the taut sets to a progress callback one at a time, in their order, while they are
    searched side by side: the bar follows the first set not finished (``start_set``), and each
    set's summary (``end_set``) comes once it and every set before it are finished."""

    def __init__(self, progress: Callable | None, sets: list):
        self.progress, self.sets = progress, sets
        self.start_set = getattr(progress, "start_set", None)
        self.end_set = getattr(progress, "end_set", None)
        self.reports: dict[int, SubsetReport] = {}
        self.lead = 0
        if self.start_set is not None and sets:
            self.start_set(1, len(sets), sets[0])

    def follow(self, k: int) -> Callable | None:
        """The progress callback of set ``k``'s search (it reports while the set leads)."""
        if self.progress is None:
            return None
        return lambda p: self.progress(p) if k == self.lead else None

    def done(self, k: int, report: SubsetReport) -> None:
        self.reports[k] = report
        while self.lead in self.reports:
            if self.end_set is not None:
                self.end_set(self.reports[self.lead])
            self.lead += 1
            if self.start_set is not None and self.lead < len(self.sets):
                self.start_set(self.lead + 1, len(self.sets), self.sets[self.lead])


def solve_dgp(robot: Robot, lengths=None, taut="all", tension=None, sign_free: bool = False, eps: float = 1e-8,
              backend: str = "serial", n_jobs: int = 2, scheduler=None, client=None,
              time_limit: float | None = None, progress: Callable | None = None,
              checkpoint: str | None = None, formulation: str = "r1",
              max_boxes: int | None = None, settings: DgpSettings | None = None,
              record_tree: bool = False) -> DGPResult:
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
    ``time_limit`` and ``max_boxes`` apply to each taut set (a set's time from the launch of its
    first chunk). ``checkpoint``: a directory keeping the finished
    chunks of every taut set's search (one subdirectory per set), so that an interrupted or
    budget-stopped run started again with the same arguments resumes where it stopped.
    ``record_tree``: also build the ``dgp`` certificate of the run (``DGPResult.certificate``: the
    searches' cover trees, :mod:`solvers.dgp_certificate`; R1 only).

    The searched taut sets are independent problems: they are compiled first, then searched on one
    pool of workers (:func:`intervalcdpr.parallel.run_many`), largest set first, side by side with
    ``backend="loky"`` or ``"dask"`` (one after the other serially); each set's result is the same
    as when it is searched alone, so the result does not depend on the backend.
    """
    if record_tree and formulation == "r3":
        raise InputError("certificate: the dgp certificate is written for the r1 formulation (--formulation r1)")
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
    if checkpoint is not None and not os.path.exists(checkpoint) \
            and os.path.isdir(os.path.dirname(os.path.abspath(checkpoint))):
        os.mkdir(checkpoint)        # the folder of the taut sets' checkpoints (its parent must exist)
    t0 = time.perf_counter()
    sets = subsets_of(robot.m, taut)
    # per set, in the sets' order: (equilibria, undecided, certificate problems, report, boxes)
    parts: dict[int, tuple] = {}
    display = _SetDisplay(progress, sets)
    searches: list = []

    def decided(k: int, e, u, certs_k, report: SubsetReport, boxes: int = 0) -> None:
        parts[k] = (e, u, certs_k, boxes)
        display.done(k, report)

    for k, W in enumerate(sets):
        ts = time.perf_counter()
        if len(W) == 1:
            fam, fund = single_cable_family(robot, lengths, W[0], tension)
            decided(k, fam, fund, [family_problem(W[0], fam, fund)] if record_tree else [],
                    SubsetReport(W, "complete" if not fund else "undecided", not fund, len(fam), len(fam),
                                 len(fund), 0, time.perf_counter() - ts, "closed form"))
            continue
        if len(W) == 2 and not sign_free:
            closed = pair_set_at_anchor(robot, lengths, W, tension)
            if closed is not None:      # G at an anchor of the pair: decided in closed form, no search
                fam, fund, zero = closed
                decided(k, fam, fund, [], SubsetReport(W, "complete" if not fund else "undecided", not fund,
                                                       len(fam), len(fam), len(fund), 0, time.perf_counter() - ts,
                                                       "closed form", slack_boundaries=zero))
                continue
        fname = "r3" if formulation == "r3" and len(W) == 3 else "r1"
        ck = None if checkpoint is None else os.path.join(
            checkpoint, "taut-" + "-".join(str(i + 1) for i in W) + ("-r3" if fname == "r3" else ""))
        search, finish = search_subset(robot, lengths, W, tension, sign_free, eps, time_limit, max_boxes,
                                       progress=display.follow(k), checkpoint=ck, formulation=formulation,
                                       settings=settings, record_tree=record_tree)
        search.on_result = functools.partial(_searched, k, W, fname, finish, time.perf_counter() - ts, record_tree,
                                             decided)
        searches.append(search)
    run_many(searches, backend=backend, n_jobs=n_jobs, scheduler=scheduler, client=client)
    eqs: list[Equilibrium] = []
    und: list = []
    certs: list = []
    for k in range(len(sets)):
        e, u, c, _ = parts[k]
        eqs.extend(e)
        und.extend(u)
        certs.extend(c)
    stats = {"boxes": sum(p[3] for p in parts.values()), "time_s": time.perf_counter() - t0, "subsets": len(sets)}
    reports = [display.reports[k] for k in range(len(sets))]
    out = DGPResult(robot.name, [float(v) for v in lengths], eqs, und, reports, stats, certs)
    if record_tree:
        # a set decided without a search or a closed form the checker knows: recorded, not provable
        have = {tuple(p["taut"]) for p in certs}
        certs.extend({"taut": [i + 1 for i in r.taut], "not_recorded": r.mode,
                      "claims": {"complete": r.complete, "equilibria": r.accepted}}
                     for r in reports if tuple(i + 1 for i in r.taut) not in have)
        out.certificate = dgp_certificate(robot_record(robot, lengths, tension, sign_free), certs, taut, out.complete)
    return out


def _searched(k: int, W, fname: str, finish, compile_s: float, record_tree: bool, decided, res,
              search_s: float) -> None:
    """Set ``k``'s search is finished: its equilibria, undecided boxes, certificate and report."""
    tf = time.perf_counter()
    e, u, res, form = finish(res)
    # pair and triple sets: solutions with one tension exactly 0 are the ends of a smaller set's family
    found = len(e)
    u, e, ends = resolve_slack_boundaries(form, u, e) if len(W) in (2, 3) and fname == "r1" else (u, e, [])
    certs_k = []
    if e and not record_tree:
        from intervalcdpr.certificate import root_problem

        certs_k.append(root_problem(form.system.equations, form.system.symbols,
                                    [(q.unique_lo, q.unique_hi) for q in e if q.certified],
                                    {"label": "taut " + ",".join(str(i + 1) for i in W), "tension_mode": form.mode},
                                    exist=[(q.exist_lo, q.exist_hi) for q in e if q.certified]))
    searched = res.status is not SolveStatus.BUDGET
    complete = searched and not u
    status = "complete" if complete else (res.status.name.lower() if not searched else "undecided")
    if record_tree:
        certs_k.append(subset_problem(form, res, e, ends, complete))
    # the set's time: compiling it, its search (from the launch of its first chunk), this
    seconds = compile_s + search_s + (time.perf_counter() - tf)
    decided(k, e, u, certs_k, SubsetReport(W, status, complete, len(res.solutions) - (found - len(e)), len(e), len(u),
                                           res.stats.boxes, seconds, form.mode, fname, [b.to_dict() for b in ends]),
            res.stats.boxes)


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
