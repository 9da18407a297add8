"""Branch-and-prune solver for square systems of equations (with optional inequalities).

The loop is :func:`intervalcdpr.search.branch_and_prune` (shared with the
paver); the solver's stage supplies the work on each batch, from pluggable parts::

    take a batch of boxes from the buffer                     (the loop)
    contract          the contractor (default: HC4 fixpoint, then interval Newton)
    discard           boxes proven empty
    certify           Krawczyk: K(X) ⊂ int X proves exactly one zero in X
    stop              boxes below eps that are still undecided -> undecided
    bisect            the rest, back to the buffer
    until the buffer is empty or a budget is spent            (the loop)

Every certified zero is also given a maximal uniqueness box by
epsilon-inflation; boxes inside a known uniqueness box hold no other zero and
are dropped, which is how a zero found from two neighbouring boxes is reported
once (never by a float tolerance).

The result's ``complete`` is True only if every part of the domain was either
proven free of zeros or covered by a certified zero (and, with inequalities,
the feasibility of every reported zero was decided), and no budget stopped
the run.
"""
from __future__ import annotations

import enum
import time
from dataclasses import dataclass, field
from typing import Callable, Iterator, Sequence

import numpy as np

from . import interval as ia
from .contractors import Contractor, CtcFixPoint, CtcHC4, CtcNewton, empty_rows
from .errors import InputError
from .expr import System, TapeEvaluator
from .krawczyk import Verdict, inflate, krawczyk, newton_polish
from .search import SolveStatus, branch_and_prune, drain


# ----------------------------------------------------------------------------
# bisectors: (lo, hi, w0) -> index of the variable to split, per box
# ----------------------------------------------------------------------------

class LargestFirst:
    """Split the variable with the largest width relative to the initial domain.

    With ``variables``, only those are split (the others are left to the
    contractors: e.g. unknowns that are functions of the split ones).
    """

    def __init__(self, variables: Sequence[int] | None = None):
        self.variables = None if variables is None else np.asarray(variables, dtype=np.int64)

    def choose(self, lo, hi, w0, system=None, depth=None) -> np.ndarray:
        if self.variables is None:
            return np.argmax((hi - lo) / w0, axis=1)
        V = self.variables
        return V[np.argmax((hi[:, V] - lo[:, V]) / w0[V], axis=1)]


class RoundRobin:
    """Split the variables in turn (by the depth of the box), skipping none."""

    def choose(self, lo, hi, w0, system=None, depth=None) -> np.ndarray:
        d = lo.shape[1]
        return (np.zeros(len(lo), dtype=np.int64) if depth is None else depth) % d


class Smear:
    """Kearfott's smear: split ``argmax_j agg_i mag(J_ij(X)) · w(X_j)``.

    ``aggregate="max"`` takes the largest impact of ``x_j`` on one equation (ibex's SmearMax);
    ``"sum"`` adds its impacts on every equation (SmearSum), which favours unknowns that many
    equations share; ``"sumrel"`` adds them after dividing each equation's impacts by their sum
    (SmearSumRelative), so that equations of large magnitude do not decide alone. Falls back to
    the largest relative width where the Jacobian is unbounded.

    ``kernel`` says what computes the impacts (:meth:`System.impact <intervalcdpr.expr.System.impact>`):
    ``"numpy"`` (default) or ``"compiled"`` (numba), the same floats, so the same choices.
    """

    def __init__(self, aggregate: str = "max", kernel: str = "numpy"):
        if aggregate not in ("max", "sum", "sumrel"):
            raise ValueError(f"Smear aggregate: expected 'max', 'sum' or 'sumrel', got {aggregate!r}")
        self.aggregate = aggregate
        # private: the kernels give the same choices, so the choice is not part of a search's
        # fingerprint (intervalcdpr.parallel.describe reads the public attributes)
        self._kernel = _check_kernel("Smear", kernel)

    def __repr__(self):
        return f"Smear(aggregate={self.aggregate!r})"

    def choose(self, lo, hi, w0, system=None, depth=None) -> np.ndarray:
        score = system.impact(lo, hi, self.aggregate, evaluator(self._kernel))
        bad = ~np.all(np.isfinite(score), axis=1)
        choice = np.argmax(score, axis=1)
        choice[bad] = np.argmax(((hi - lo) / w0)[bad], axis=1)
        return choice


#: What evaluates the tapes of the solver's own stages (``kernel=`` of :class:`Solver` and
#: :class:`Smear`): ``"numpy"`` the batch code of :mod:`intervalcdpr.expr`, ``"compiled"`` the numba
#: kernels (:class:`intervalcdpr.compiled_jacobian.CompiledEvaluator`), the same floats bit for bit;
#: the compiled ones run where every operation read is one they compile and numba is installed.
KERNELS = ("numpy", "compiled")


def _check_kernel(owner: str, kernel: str) -> str:
    if kernel not in KERNELS:
        raise InputError(f"{owner}.kernel: expected one of {list(KERNELS)}, got {kernel!r}")
    return kernel


def evaluator(kernel: str) -> TapeEvaluator | None:
    """What the :class:`~intervalcdpr.expr.System` methods take as ``kernel`` for the kernel named
    ``kernel`` (:data:`KERNELS`): None (the numpy code) for ``"numpy"`` or where numba is missing."""
    if kernel == "numpy":
        return None
    try:
        from .compiled_jacobian import EVALUATOR
    except ImportError:         # numba is missing: the numpy path
        return None
    return EVALUATOR


#: Where a box is cut, as a fraction of the chosen variable's width. Slightly
#: off the middle, so that symmetric problems do not put zeros on split faces.
SPLIT_RATIO = 0.4921875


def _cut(lo, hi, var, ratio: float):
    """``(rows, a, b, cut)``: per box the chosen coordinate's bounds ``[a, b]`` and where
    :func:`bisect` cuts it (``a + ratio (b - a)``, the midpoint where that is not finite)."""
    rows = np.arange(len(lo))
    a, b = lo[rows, var], hi[rows, var]
    cut = a + ratio * (b - a)
    return rows, a, b, np.where(np.isfinite(cut), cut, ia.mid(a, b))


def bisect(lo, hi, var, ratio: float = SPLIT_RATIO):
    """Split each box along ``var`` at ``lo + ratio * width``: two batches covering the boxes."""
    rows, _, _, cut = _cut(lo, hi, var, ratio)
    llo, lhi = lo.copy(), hi.copy()
    rlo, rhi = lo.copy(), hi.copy()
    lhi[rows, var] = cut
    rlo[rows, var] = cut
    return (llo, lhi), (rlo, rhi)


def _children(lo, hi, var, ratio: float = SPLIT_RATIO, head_lo=None, head_hi=None):
    """The halves of :func:`bisect` stacked as the buffer takes them, in one copy of the boxes:
    ``(plo, phi, cut)`` with the boxes ``head`` (if given) first, then the right halves
    (``x_var >= cut``), then the left ones (``x_var <= cut``), in the order of the boxes."""
    rows, _, _, cut = _cut(lo, hi, var, ratio)
    k, n = (0 if head_lo is None else len(head_lo)), len(lo)
    head = () if head_lo is None else (head_lo,)
    plo = np.concatenate([*head, lo, lo])
    phi = np.concatenate([*(() if head_hi is None else (head_hi,)), hi, hi])
    plo[k + rows, var] = cut
    phi[k + n + rows, var] = cut
    return plo, phi, cut


def _splittable(lo, hi, var, ratio: float = SPLIT_RATIO) -> np.ndarray:
    """Per box: does :func:`bisect` along ``var`` give two boxes strictly smaller than it?"""
    _, a, b, cut = _cut(lo, hi, var, ratio)
    return (a < cut) & (cut < b)


def splittable_choice(lo, hi, var, w0, ratio: float = SPLIT_RATIO):
    """``(var, ok)``: the bisector's choice ``var``, replaced where :func:`bisect` could not cut
    that coordinate (zero or one-ulp width) by the relatively widest coordinate that can be
    cut; ``ok`` is False for boxes where no coordinate can be cut (they must not be bisected:
    both halves would be the box itself)."""
    var = np.asarray(var, dtype=np.int64).copy()
    ok = _splittable(lo, hi, var, ratio)
    bad = np.flatnonzero(~ok)
    if bad.size:
        blo, bhi = lo[bad], hi[bad]
        d = lo.shape[1]
        can = np.stack([_splittable(blo, bhi, np.full(len(bad), j), ratio) for j in range(d)], axis=1)
        with np.errstate(invalid="ignore"):
            score = np.where(can, (bhi - blo) / w0, -np.inf)
        has = can.any(axis=1)
        var[bad[has]] = np.argmax(score, axis=1)[has]
        ok[bad[has]] = True
    return var, ok


# ----------------------------------------------------------------------------
# the cover tree: what the search did to every box, for certificates
# ----------------------------------------------------------------------------

class Node(enum.IntEnum):
    """What the search did with one node of its cover tree (a box it took or made).

    A processed node's box ``B`` was contracted to ``C ⊆ B`` (``B ∖ C`` holds no zero); then:"""

    OPEN = 0        #: never processed (left in the buffer: a budget, or another chunk's)
    SPLIT = 1       #: ``C`` was cut in two (``var``, ``cut``): the children's boxes
    EMPTY = 2       #: contraction emptied the box: no zero in ``B``
    COVERED = 3     #: ``C`` lies in the uniqueness box ``aux`` of a known zero
    KEMPTY = 4      #: the Krawczyk test proved ``C`` free of zeros
    ROOT = 5        #: the Krawczyk test proved exactly one zero in ``C``
    SETTLED = 6     #: ``C`` (small) lies in the uniqueness box ``aux`` of a zero found by inflation
    UNDECIDED = 7   #: ``C`` below eps, nothing proven


@dataclass
class CoverTree:
    """The bisection tree of one search (a chunk of it, or a whole one): its roots are the boxes the
    search started from, node ``i < len(roots)`` is root ``i``. Per node: ``code`` (a :class:`Node`),
    the contracted box ``clo``/``chi`` (NaN for OPEN and EMPTY nodes; the box itself for a SPLIT
    node made without contraction), for SPLIT nodes the variable ``var``, the ``cut`` and the
    ``left`` (``x_var <= cut``) and ``right`` children, for COVERED and SETTLED nodes ``aux``, a row of
    ``aux_lo``/``aux_hi``: a box the solver's float tier found to hold exactly one zero. ``open_lo``,
    ``open_hi`` are the boxes of the OPEN nodes ``open_ids``.

    It is a record, proves nothing by itself: a certificate stores it so that a checker that does
    not trust the solver rebuilds every box from the roots and re-proves every node's claim."""

    roots_lo: np.ndarray
    roots_hi: np.ndarray
    code: np.ndarray
    clo: np.ndarray
    chi: np.ndarray
    var: np.ndarray
    cut: np.ndarray
    left: np.ndarray
    right: np.ndarray
    aux: np.ndarray
    aux_lo: np.ndarray
    aux_hi: np.ndarray
    open_ids: np.ndarray
    open_lo: np.ndarray
    open_hi: np.ndarray

    FIELDS = ("roots_lo", "roots_hi", "code", "clo", "chi", "var", "cut", "left", "right", "aux", "aux_lo",
              "aux_hi", "open_ids", "open_lo", "open_hi")

    def __len__(self) -> int:
        return len(self.code)

    def arrays(self) -> dict[str, np.ndarray]:
        """The fields as arrays (checkpoints)."""
        return {k: getattr(self, k) for k in self.FIELDS}

    #: the integer fields and their types (a checkpoint stores every field as floats)
    INTEGER_FIELDS = {"code": np.int8, "var": np.int16, "left": np.int64, "right": np.int64, "aux": np.int64,
                      "open_ids": np.int64}

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray]) -> "CoverTree":
        """The tree of :meth:`arrays`, its integer fields given back their types (ValueError if one
        holds anything but whole numbers of that type's range)."""
        out = []
        for k in cls.FIELDS:
            a = np.asarray(arrays[k])
            t = cls.INTEGER_FIELDS.get(k)
            if t is not None and a.dtype != t:
                info = np.iinfo(t)
                with np.errstate(invalid="ignore"):
                    ok = np.all((a == np.floor(a)) & (a >= info.min) & (a <= info.max))
                if not ok:
                    raise ValueError(f"cover tree field {k!r} is not whole numbers")
                a = a.astype(t)
            out.append(a)
        return cls(*out)


class _TreeRecorder:
    """Collects the events of one search into a :class:`CoverTree` (ids: the buffer's tags)."""

    def __init__(self, lo: np.ndarray, hi: np.ndarray):
        self.roots_lo, self.roots_hi = lo.copy(), hi.copy()
        self.d = lo.shape[1]
        self.next = len(lo)
        self.nodes: list = []       # (ids, code, clo, chi, aux)
        self.splits: list = []      # (ids, var, cut, left, right)
        self.aux: dict[bytes, int] = {}
        self.aux_boxes: list = []

    def new_ids(self, k: int) -> np.ndarray:
        out = np.arange(self.next, self.next + k, dtype=np.int64)
        self.next += k
        return out

    def leaf(self, ids, code: Node, clo=None, chi=None, aux=None) -> None:
        if len(ids) == 0:
            return
        if clo is None:
            clo = chi = np.full((len(ids), self.d), np.nan)
        aux = np.full(len(ids), -1, dtype=np.int64) if aux is None else np.asarray(aux, dtype=np.int64)
        self.nodes.append((np.asarray(ids), np.full(len(ids), int(code), dtype=np.int8), clo, chi, aux))

    def split(self, ids, clo, chi, var, cut) -> tuple[np.ndarray, np.ndarray]:
        """Record SPLIT nodes; the ids of their (left, right) children."""
        left, right = self.new_ids(len(ids)), self.new_ids(len(ids))
        self.leaf(ids, Node.SPLIT, clo, chi)
        self.splits.append((np.asarray(ids), np.asarray(var, dtype=np.int16), np.asarray(cut), left, right))
        return left, right

    def aux_index(self, ulo: np.ndarray, uhi: np.ndarray) -> int:
        key = ulo.tobytes() + uhi.tobytes()
        if key not in self.aux:
            self.aux[key] = len(self.aux_boxes)
            self.aux_boxes.append((ulo.copy(), uhi.copy()))
        return self.aux[key]

    def tree(self, open_ids, open_lo, open_hi) -> CoverTree:
        n, d = self.next, self.d
        code = np.zeros(n, dtype=np.int8)
        clo, chi = np.full((n, d), np.nan), np.full((n, d), np.nan)
        aux = np.full(n, -1, dtype=np.int64)
        for ids, c, a, b, x in self.nodes:
            code[ids], clo[ids], chi[ids], aux[ids] = c, a, b, x
        var = np.full(n, -1, dtype=np.int16)
        cut = np.full(n, np.nan)
        left, right = np.full(n, -1, dtype=np.int64), np.full(n, -1, dtype=np.int64)
        for ids, v, c, lf, rt in self.splits:
            var[ids], cut[ids], left[ids], right[ids] = v, c, lf, rt
        alo = np.array([u[0] for u in self.aux_boxes]).reshape(-1, d)
        ahi = np.array([u[1] for u in self.aux_boxes]).reshape(-1, d)
        return CoverTree(self.roots_lo, self.roots_hi, code, clo, chi, var, cut, left, right, aux, alo, ahi,
                         np.asarray(open_ids, dtype=np.int64), open_lo, open_hi)


# ----------------------------------------------------------------------------
# results
# ----------------------------------------------------------------------------

@dataclass
class Solution:
    """A zero of the equations, proven to exist in ``exist`` and to be the only one in ``unique``.

    ``certified`` is True once the uniqueness certificate was re-checked in arb
    (:mod:`intervalcdpr.rigorous`), False if that re-check failed, None if not
    run. ``feasible`` tells whether the inequalities were proven to hold (True),
    proven violated (never reported), or not decided (None) on ``exist``.
    """

    x: np.ndarray
    exist_lo: np.ndarray
    exist_hi: np.ndarray
    unique_lo: np.ndarray
    unique_hi: np.ndarray
    certified: bool | None = None
    feasible: bool | None = True

    def to_dict(self) -> dict:
        return {"x": self.x.tolist(), "exist": [self.exist_lo.tolist(), self.exist_hi.tolist()],
                "unique": [self.unique_lo.tolist(), self.unique_hi.tolist()],
                "certified": self.certified, "feasible": self.feasible}


def merge_solution(new: Solution, sols: list[Solution]) -> None:
    """Add the zero ``new`` to ``sols`` (in place) unless it is a known one.

    Two solutions are the same zero when the existence box of one lies in the uniqueness box of
    the other (that box holds exactly one zero). The known solution then keeps the larger of the
    two uniqueness boxes and the intersection of the existence boxes (if not empty). Never a
    float tolerance: distinct zeros are never merged, so the merge of chunk outputs taken in a
    fixed order is deterministic.
    """
    for s in sols:
        if np.all((s.unique_lo <= new.exist_lo) & (new.exist_hi <= s.unique_hi)) or \
           np.all((new.unique_lo <= s.exist_lo) & (s.exist_hi <= new.unique_hi)):
            # same zero: keep the larger uniqueness box and the tighter existence box
            elo, ehi = ia.intersect(s.exist_lo, s.exist_hi, new.exist_lo, new.exist_hi)
            if not np.any(elo > ehi):
                s.exist_lo, s.exist_hi = elo, ehi
            if np.prod(new.unique_hi - new.unique_lo) > np.prod(s.unique_hi - s.unique_lo):
                s.unique_lo, s.unique_hi = new.unique_lo, new.unique_hi
            return
    sols.append(new)


@dataclass
class Stats:
    boxes: int = 0            #: boxes taken from the buffer and processed
    bisections: int = 0
    krawczyk_tests: int = 0
    inflations: int = 0
    time: dict = field(default_factory=lambda: {"contract": 0.0, "certify": 0.0, "bisect": 0.0, "total": 0.0})

    def add(self, other: "Stats") -> None:
        self.boxes += other.boxes
        self.bisections += other.bisections
        self.krawczyk_tests += other.krawczyk_tests
        self.inflations += other.inflations
        for k, v in other.time.items():
            self.time[k] = self.time.get(k, 0.0) + v

    def to_dict(self) -> dict:
        return {"boxes": self.boxes, "bisections": self.bisections, "krawczyk_tests": self.krawczyk_tests,
                "inflations": self.inflations, "time_s": dict(self.time)}


@dataclass
class SolveResult:
    """What a solve proved. Every box of the domain is in exactly one of: proven empty
    (not listed), covered by a listed solution, ``undecided`` (below eps, nothing
    proven) or ``unexplored`` (left when a budget stopped the run)."""

    solutions: list[Solution]
    undecided_lo: np.ndarray
    undecided_hi: np.ndarray
    unexplored_lo: np.ndarray
    unexplored_hi: np.ndarray
    stats: Stats
    status: SolveStatus
    #: with ``record_tree``: the cover trees of the search (one per chunk, in the chunks' order)
    trees: list = field(default_factory=list)
    #: (k,) the depths of the unexplored boxes in the search (a chunk's frontier carries them on)
    unexplored_depth: np.ndarray | None = None

    @property
    def complete(self) -> bool:
        return self.status is SolveStatus.COMPLETE

    @property
    def reason(self) -> str:
        return self.status.value

    def to_dict(self) -> dict:
        return {
            "complete": self.complete,
            "status": self.status.name.lower(),
            "reason": self.reason,
            "solutions": [s.to_dict() for s in self.solutions],
            "undecided": {"count": len(self.undecided_lo),
                          "boxes": [[a.tolist(), b.tolist()] for a, b in zip(self.undecided_lo, self.undecided_hi)]},
            "unexplored": {"count": len(self.unexplored_lo)},
            "stats": self.stats.to_dict(),
        }


@dataclass
class Progress:
    """Reported after each batch: enough for a progress bar."""

    boxes: int
    queue: int
    solutions: int
    undecided: int
    volume_decided: float   #: fraction of the initial domain's (relative) volume decided
    rate: float             #: boxes per second so far
    elapsed: float


# ----------------------------------------------------------------------------
# the solver
# ----------------------------------------------------------------------------

#: Newton and the Krawczyk test run only on boxes whose widths are at most this
#: fraction of the initial domain's (on wider boxes they prove nothing and cost a Jacobian).
NEWTON_WIDTH = 0.05


def default_contractor(system: System, w0: np.ndarray | None = None) -> Contractor:
    """HC4 on all constraints, then interval Newton on boxes narrower than ``NEWTON_WIDTH · w0``."""
    hc4 = CtcHC4(system)
    if system.is_square:
        mw = np.inf if w0 is None else NEWTON_WIDTH * np.asarray(w0, float)
        return CtcFixPoint(hc4 & CtcNewton(system, max_width=mw), ratio=0.05, max_iter=4)
    return hc4


class Solver:
    """All zeros of the square equations of ``system`` in a box, certified.

    Parameters (defaults in brackets):

    * ``contractor`` [:func:`default_contractor`] — any :class:`Contractor`;
    * ``bisector`` [:class:`LargestFirst`] — or :class:`RoundRobin`, :class:`Smear`;
    * ``order`` ["depth"] — buffer order, see :class:`Buffer`;
    * ``eps`` [1e-8] absolute and ``eps_rel`` [1e-10] relative width below
      which an undecided box is not split any more (a box is small when every
      width is ≤ max(eps, eps_rel · initial width));
    * ``max_boxes`` [None], ``time_limit`` [None, seconds] — budgets;
    * ``batch`` [256] — boxes processed together (vectorized);
    * ``rigorous`` [True] — re-check every certificate in arb;
    * ``certify_width`` [:data:`NEWTON_WIDTH`] — the Krawczyk existence and
      uniqueness test runs on boxes whose widths are all at most this fraction
      of the initial domain's (wider boxes are split without it);
    * ``multisect`` [0: off] — the first levels of the search are cut into more pieces at once:
      a box bisected into children of depth ``k`` below ``log2(multisect)`` has each child cut
      again (successive bisections with the bisector's choice at each, no contraction in
      between) up to depth ``min(k + MAX_SPLITS - 1, log2(multisect))``, so that an initial box
      becomes about ``multisect`` boxes after three batches (not eleven). Below a few hundred
      boxes a batch costs about the same whatever its size (the cost is numpy's per-call
      overhead), so the pieces are nearly free while the number of batches drops. The rule
      looks at each box's depth only, never at the batch: a box is processed the same way
      whichever boxes share its batch, so a search cut into chunks (:mod:`intervalcdpr.parallel`)
      processes the same boxes as the search in one piece;
    * ``record_tree`` [False] — keep the search's :class:`CoverTree` in the result's
      ``trees`` (for certificates; the search itself is the same);
    * ``kernel`` ["numpy"] — what evaluates the tapes of the Krawczyk existence test, the Newton
      polish and epsilon-inflation of its zeros and the inequalities' test: ``"numpy"`` or
      ``"compiled"`` (:data:`KERNELS`; the same floats, so the same search). The
      bisector and the contractor have their own.
    """

    def __init__(self, system: System, contractor: Contractor | None = None, bisector=None,
                 order: str = "depth", eps: float = 1e-8, eps_rel: float = 1e-10,
                 max_boxes: int | None = None, time_limit: float | None = None, batch: int = 256,
                 rigorous: bool = True, certify_width: float = NEWTON_WIDTH, multisect: int = 0,
                 record_tree: bool = False, kernel: str = "numpy"):
        if not system.is_square:
            raise ValueError(f"the solver needs a square system of equations, got {system.neq} equations "
                             f"in {system.nvars} variables")
        self.system = system
        self.contractor = contractor    # None: default_contractor(system, w0) for each run
        self.bisector = bisector if bisector is not None else LargestFirst()
        self.order, self.eps, self.eps_rel = order, eps, eps_rel
        self.max_boxes, self.time_limit, self.batch = max_boxes, time_limit, batch
        self.rigorous = rigorous
        if not certify_width > 0:
            raise ValueError(f"certify_width must be positive, got {certify_width}")
        self.certify_width = float(certify_width)
        if int(multisect) < 0:
            raise ValueError(f"multisect must be 0 (off) or a number of boxes, got {multisect}")
        self.multisect = int(multisect)
        self.record_tree = bool(record_tree)
        self._kernel = _check_kernel("Solver", kernel)     # private, as Smear's: not in a fingerprint

    @property
    def kernel(self) -> str:
        """``"numpy"`` or ``"compiled"``: what evaluates the tapes of the solver's own stages."""
        return self._kernel

    # ------------------------------------------------------------------
    def solve(self, lo, hi, progress: Callable[[Progress], None] | None = None) -> SolveResult:
        """Run to the end (or a budget) and return the :class:`SolveResult`."""
        return drain(self.iterate(lo, hi), progress)

    def iterate(self, lo, hi, w0: np.ndarray | None = None, recheck: bool | None = None,
                domain: tuple[np.ndarray, np.ndarray] | None = None,
                depth: np.ndarray | None = None) -> Iterator[Progress]:
        """Generator over batches; yields :class:`Progress`, returns the :class:`SolveResult`.

        ``lo``, ``hi`` are one box (d,) or a batch of boxes (k, d) to search;
        ``w0`` are the widths used for relative measures (default: the hull of
        the boxes), so that sub-domains of one problem share a scale;
        ``recheck`` overrides ``rigorous`` (chunks of a parallel run leave the
        arb re-check to the merge); ``domain`` (boxes ``(lo, hi)``, default the
        searched boxes) is the whole search domain: a zero found by inflation
        around a small box is recorded when its existence box lies in it. A
        chunk of a parallel run passes the full domain, so that a zero on the
        face between two chunks (its existence box straddles the face) is
        still recorded (by both; the merge keeps one). ``depth`` (k,): the boxes' depths in the
        search they come from (default 0; a chunk passes them on, see ``multisect``); the result's
        ``unexplored_depth`` holds those of the unexplored boxes.
        """
        S = self.system
        lo = np.atleast_2d(np.asarray(lo, dtype=np.float64)).copy()
        hi = np.atleast_2d(np.asarray(hi, dtype=np.float64)).copy()
        if lo.shape != hi.shape or lo.shape[1] != S.nvars:
            raise ValueError(f"domain must have {S.nvars} coordinates")
        if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
            raise ValueError("domain has NaN or lo > hi")
        if w0 is None:
            w0 = hi.max(axis=0) - lo.min(axis=0)
        w0 = np.where((w0 > 0) & np.isfinite(w0), w0, 1.0)
        if domain is None:
            dom_lo, dom_hi = lo, hi
        else:
            dom_lo = np.atleast_2d(np.asarray(domain[0], dtype=np.float64))
            dom_hi = np.atleast_2d(np.asarray(domain[1], dtype=np.float64))
        stage = _SolveStage(self, w0, (dom_lo, dom_hi), float(np.sum(np.prod((hi - lo) / w0, axis=1))))
        if self.record_tree:
            stage.recorder = _TreeRecorder(lo, hi)
        end = yield from branch_and_prune(stage, lo, hi, w0, order=self.order, batch=self.batch,
                                          max_boxes=self.max_boxes, time_limit=self.time_limit, depth=depth)
        stats = stage.stats
        stats.time["total"] += end.elapsed
        ulo = np.concatenate(stage.und_lo) if stage.und_lo else np.empty((0, S.nvars))
        uhi = np.concatenate(stage.und_hi) if stage.und_hi else np.empty((0, S.nvars))
        res = self.result(stage.sols, ulo, uhi, end.unexplored_lo, end.unexplored_hi, stats,
                          end.status is SolveStatus.BUDGET, self.rigorous if recheck is None else recheck)
        res.unexplored_depth = end.unexplored_depth
        if stage.recorder is not None:
            res.trees = [stage.recorder.tree(end.unexplored_ids, end.unexplored_lo, end.unexplored_hi)]
        return res

    #: at most this many bisections in a row without contracting in between (16 pieces per box)
    MAX_SPLITS = 4

    def _split_targets(self, depth: np.ndarray) -> np.ndarray:
        """Per child of a bisection, at ``depth``: the depth its further cuts take it to (``multisect``).

        A function of the depth alone, so that a box's pieces do not depend on its batch."""
        if not self.multisect:
            return depth
        top = int(np.floor(np.log2(self.multisect)))
        return np.maximum(depth, np.minimum(depth + self.MAX_SPLITS - 1, top))

    def _split_again(self, lo, hi, depth, target, w0, small_w, ids=None, recorder=None):
        """Bisect once more every box whose depth is below its ``target`` (boxes that are small or
        cannot be cut stop there): (lo, hi, depth, target, ids, number of boxes bisected); with a
        ``recorder``, the boxes cut are recorded as SPLIT nodes of the cover tree (without
        contraction) and ``ids`` follow."""
        want = depth < target
        want &= ~np.all(hi - lo <= small_w, axis=1)
        cut = np.flatnonzero(want)
        if cut.size == 0:
            return lo, hi, depth, depth, ids, 0
        var = self.bisector.choose(lo[cut], hi[cut], w0, self.system, depth[cut])
        var, ok = splittable_choice(lo[cut], hi[cut], var, w0)
        cut, var = cut[ok], var[ok]
        keep = np.ones(len(lo), dtype=bool)
        keep[cut] = False
        tk = depth[keep]        # a box not cut now (done, small or uncuttable) is not cut again
        clo, chi = lo[cut], hi[cut]
        plo, phi, at = _children(clo, chi, var, head_lo=lo[keep], head_hi=hi[keep])
        d = depth[cut] + 1
        t = target[cut]
        if recorder is not None:
            lid, rid = recorder.split(ids[cut], clo, chi, var, at)
            ids = np.concatenate([ids[keep], rid, lid])
        return plo, phi, np.concatenate([tk, d, d]), np.concatenate([tk, t, t]), ids, len(cut)

    def result(self, sols: list[Solution], ulo, uhi, xlo, xhi, stats: Stats, budget_stopped: bool,
               recheck: bool) -> SolveResult:
        """Assemble a :class:`SolveResult`: drop undecided boxes inside a uniqueness box,
        re-check certificates in arb, sort the solutions, decide the status."""
        if len(ulo) and sols:
            cov = self._covered(ulo, uhi, sols)
            ulo, uhi = ulo[~cov], uhi[~cov]
        if recheck:
            self._recheck(sols)
        if budget_stopped or len(xlo):
            status = SolveStatus.BUDGET
        elif len(ulo) or any(s.feasible is None for s in sols) or any(s.certified is False for s in sols):
            status = SolveStatus.UNDECIDED
        else:
            status = SolveStatus.COMPLETE
        order = np.lexsort(np.asarray([s.x for s in sols]).T[::-1]) if sols else []
        sols = [sols[i] for i in order]
        return SolveResult(sols, ulo, uhi, xlo, xhi, stats, status)

    # ------------------------------------------------------------------
    @staticmethod
    def _covered(lo, hi, sols: list[Solution]) -> np.ndarray:
        """Boxes inside the uniqueness box of a known zero (so they hold no other zero)."""
        return Solver._covering(lo, hi, sols) >= 0

    @staticmethod
    def _covering(lo, hi, sols: list[Solution]) -> np.ndarray:
        """Per box: the index of the first known zero whose uniqueness box contains it, else -1."""
        out = np.full(len(lo), -1, dtype=np.int64)
        for k in range(len(sols) - 1, -1, -1):
            s = sols[k]
            out[np.all((s.unique_lo <= lo) & (hi <= s.unique_hi), axis=1)] = k
        return out

    def _feasibility(self, elo, ehi) -> np.ndarray:
        """Per zero: 1 proven feasible, 0 proven infeasible, -1 undecided (inequalities on the existence box)."""
        S = self.system
        if len(S.constraints) == S.neq:
            return np.ones(len(elo), dtype=np.int8)
        which = range(S.neq, len(S.constraints))
        glo, ghi = S.eval(elo, ehi, which, evaluator(self._kernel))
        clo, chi = S.c_lo[S.neq:], S.c_hi[S.neq:]
        inside = np.all((glo >= clo) & (ghi <= chi), axis=1)
        out = np.any((ghi < clo) | (glo > chi), axis=1)
        return np.where(inside, 1, np.where(out, 0, -1)).astype(np.int8)

    def _add_unique(self, xlo, xhi, klo, khi, sols: list[Solution], stats: Stats) -> None:
        """Record the zero proven unique in each box X (it lies in K(X) ⊂ X)."""
        klo, khi = ia.intersect(klo, khi, xlo, xhi)
        feas = self._feasibility(klo, khi)
        keep = feas != 0
        xlo, xhi, klo, khi, feas = xlo[keep], xhi[keep], klo[keep], khi[keep], feas[keep]
        if not len(xlo):
            return
        centres = ia.mid(klo, khi)
        ev = evaluator(self._kernel)
        polished = [newton_polish(self.system, c, kernel=ev) for c in centres]
        # a polished point outside K(X) converged elsewhere: keep the centre of K(X)
        pts = np.stack([p if p is not None and np.all((klo[i] <= p) & (p <= khi[i])) else centres[i]
                        for i, p in enumerate(polished)])
        stats.inflations += len(pts)
        roots = inflate(self.system, pts, kernel=ev)
        for i, r in enumerate(roots):
            ulo, uhi, elo, ehi = xlo[i], xhi[i], klo[i], khi[i]
            if r is None:
                pass
            elif np.all((r.unique_lo <= elo) & (ehi <= r.unique_hi)):
                # The inflated box holds exactly one zero and contains K(X), so it is
                # this zero: both boxes are uniqueness boxes of it; keep the larger.
                if np.prod(r.unique_hi - r.unique_lo) > np.prod(uhi - ulo):
                    ulo, uhi = r.unique_lo, r.unique_hi
                elo, ehi = ia.intersect(elo, ehi, r.exist_lo, r.exist_hi)
            elif np.all((ulo <= r.exist_lo) & (r.exist_hi <= uhi)):
                # X holds exactly one zero and the inflation's existence box, inside X, holds
                # one: it is this zero (a K(X) much wider than the zero's inflation box)
                elo, ehi = ia.intersect(elo, ehi, r.exist_lo, r.exist_hi)
            if feas[i] == -1 and not np.any(elo > ehi):
                feas[i] = self._feasibility(elo[None], ehi[None])[0]
                if feas[i] == 0:
                    continue
            merge_solution(Solution(pts[i].copy(), elo.copy(), ehi.copy(), ulo.copy(), uhi.copy(),
                                 feasible=True if feas[i] == 1 else None), sols)

    def _settle_small(self, xlo, xhi, dlo, dhi, sols: list[Solution], stats: Stats,
                      settled_by: list | None = None) -> np.ndarray:
        """Try to decide boxes below eps by inflation from a polished point.

        A box is settled when an inflated uniqueness box U contains it and either
        the zero of U is proven outside the box (so the box has none) or that
        zero lies in the search domain (it is recorded; the box holds no other).
        ``settled_by`` (a list, if given) receives ``(i, U_lo, U_hi)`` for each settled box ``i``.
        """
        settled = np.zeros(len(xlo), dtype=bool)
        centres = ia.mid(xlo, xhi)
        ev = evaluator(self._kernel)
        pts = [newton_polish(self.system, c, kernel=ev) for c in centres]
        ok = [i for i, p in enumerate(pts) if p is not None and np.max(np.abs(p - centres[i])) <= 1e3 * np.max(xhi[i] - xlo[i] + 1e-300)]
        if not ok:
            return settled
        stats.inflations += len(ok)
        roots = inflate(self.system, np.stack([pts[i] for i in ok]), kernel=ev)
        for i, r in zip(ok, roots):
            if r is None or not np.all((r.unique_lo <= xlo[i]) & (xhi[i] <= r.unique_hi)):
                continue
            disjoint = np.any((r.exist_hi < xlo[i]) | (r.exist_lo > xhi[i]))
            in_domain = np.any(np.all((dlo <= r.exist_lo) & (r.exist_hi <= dhi), axis=1))
            if disjoint:
                settled[i] = True
            elif in_domain:
                feas = self._feasibility(r.exist_lo[None], r.exist_hi[None])[0]
                if feas != 0:
                    merge_solution(Solution(r.x, r.exist_lo, r.exist_hi, r.unique_lo, r.unique_hi,
                                         feasible=True if feas == 1 else None), sols)
                settled[i] = True
            if settled[i] and settled_by is not None:
                settled_by.append((i, r.unique_lo, r.unique_hi))
        return settled

    def _recheck(self, sols: list[Solution]) -> None:
        """Re-check each uniqueness certificate in arb: ``certified`` is True only if arb proves it."""
        from .rigorous import ArbSystem

        if not sols:
            return      # building the arb system (symbolic derivatives) costs more than the search of a small set
        arb = ArbSystem(self.system.equations, self.system.symbols)
        for s in sols:
            proof = arb.krawczyk_check(s.unique_lo, s.unique_hi)
            s.certified = bool(proof.proven)


class _SolveStage:
    """The solver's per-batch work for one run of :meth:`Solver.iterate` (a
    :class:`~intervalcdpr.search.Stage`): contract, discard the boxes proven empty or inside a
    known zero's uniqueness box, run the Krawczyk test on narrow boxes, settle or record the
    small undecided ones, bisect the rest. It holds the run's solutions, undecided boxes and
    statistics."""

    def __init__(self, solver: "Solver", w0: np.ndarray, domain: tuple[np.ndarray, np.ndarray], vol0: float):
        self.solver = solver
        self.system = solver.system
        self.w0 = w0
        self.small_w = np.maximum(solver.eps, solver.eps_rel * w0)
        self.newton_w = solver.certify_width * w0
        self.contractor = solver.contractor if solver.contractor is not None else default_contractor(solver.system, w0)
        self.dom_lo, self.dom_hi = domain
        self.vol0 = vol0
        self.stats = Stats()
        self.sols: list[Solution] = []
        self.und_lo: list[np.ndarray] = []
        self.und_hi: list[np.ndarray] = []
        self.decided = 0.0      #: relative volume proven empty, covered or settled so far
        self.recorder: _TreeRecorder | None = None      #: set by Solver.iterate with record_tree

    #: the loop passes the cover-tree node id of each box (see :func:`~intervalcdpr.search.branch_and_prune`)
    tracks_ids = True

    def process(self, blo, bhi, depth, ids):
        solver, S, stats, sols, w0, rec = self.solver, self.system, self.stats, self.sols, self.w0, self.recorder
        stats.boxes += len(blo)
        vol_in = np.prod((bhi - blo) / w0, axis=1)

        t = time.perf_counter()
        with np.errstate(all="ignore"):
            clo, chi = self.contractor.contract(blo, bhi)
        stats.time["contract"] += time.perf_counter() - t
        emptied = empty_rows(clo, chi)
        alive = ~emptied
        if rec is None:
            alive &= ~solver._covered(clo, chi, sols)
        else:
            cover = solver._covering(clo, chi, sols)
            cover[emptied] = -1
            rec.leaf(ids[emptied], Node.EMPTY)
            cov = np.flatnonzero(cover >= 0)
            rec.leaf(ids[cov], Node.COVERED, clo[cov], chi[cov],
                     [rec.aux_index(sols[k].unique_lo, sols[k].unique_hi) for k in cover[cov]])
            alive &= cover < 0
        self.decided += float(np.sum(vol_in[~alive]))
        clo, chi, depth, vol_in, ids = clo[alive], chi[alive], depth[alive], vol_in[alive], ids[alive]
        vol_c = np.prod((chi - clo) / w0, axis=1)
        self.decided += float(np.sum(vol_in - vol_c))  # contracted away: proven empty
        vol_in = vol_c

        t = time.perf_counter()
        todo = np.ones(len(clo), dtype=bool)
        narrow = np.flatnonzero(np.all(chi - clo <= self.newton_w, axis=1))
        if len(clo):
            if narrow.size:
                with np.errstate(all="ignore"):
                    res = krawczyk(S, clo[narrow], chi[narrow], evaluator(solver.kernel))
                stats.krawczyk_tests += narrow.size
                ver = res.verdict
                todo[narrow] = ver == Verdict.UNKNOWN
                if rec is not None:
                    for v, code in ((Verdict.EMPTY, Node.KEMPTY), (Verdict.UNIQUE, Node.ROOT)):
                        k = narrow[ver == v]
                        rec.leaf(ids[k], code, clo[k], chi[k])
                u = np.flatnonzero(ver == Verdict.UNIQUE)
                if u.size:
                    uniq = narrow[u]
                    solver._add_unique(clo[uniq], chi[uniq], res.k_lo[u], res.k_hi[u], sols, stats)
            small = todo & np.all((chi - clo) <= self.small_w, axis=1)
            var_all = np.zeros(len(clo), dtype=np.int64)
            split = np.flatnonzero(todo & ~small)
            if split.size:
                var = solver.bisector.choose(clo[split], chi[split], w0, S, depth[split])
                # a box that no cut can make smaller (widths of an ulp or less) is not split:
                # both halves would be the box itself, forever
                var_all[split], cut_ok = splittable_choice(clo[split], chi[split], var, w0)
                small[split[~cut_ok]] = True
            if small.any():
                idx = np.flatnonzero(small)
                by: list | None = None if rec is None else []
                settled = solver._settle_small(clo[idx], chi[idx], self.dom_lo, self.dom_hi, sols, stats, by)
                und = idx[~settled]
                if rec is not None:
                    k = idx[[i for i, _, _ in by]]
                    rec.leaf(ids[k], Node.SETTLED, clo[k], chi[k], [rec.aux_index(a, b) for _, a, b in by])
                    rec.leaf(ids[und], Node.UNDECIDED, clo[und], chi[und])
                self.und_lo.append(clo[und])
                self.und_hi.append(chi[und])
                todo[idx] = False
            self.decided += float(np.sum(vol_in[~todo]))
        stats.time["certify"] += time.perf_counter() - t

        if not todo.any():
            return None
        t = time.perf_counter()
        slo, shi, sd, v = clo[todo], chi[todo], depth[todo], var_all[todo]
        # right child pushed first so the left one comes out first (depth-first)
        plo, phi, at = _children(slo, shi, v)
        stats.bisections += len(slo)
        pd = np.concatenate([sd + 1, sd + 1])
        pids = None
        if rec is not None:
            lid, rid = rec.split(ids[todo], slo, shi, v, at)
            pids = np.concatenate([rid, lid])
        target = solver._split_targets(pd)
        while np.any(pd < target):
            plo, phi, pd, target, pids, nb = solver._split_again(plo, phi, pd, target, w0, self.small_w, pids, rec)
            stats.bisections += nb
        stats.time["bisect"] += time.perf_counter() - t
        return plo, phi, pd, pids

    def progress(self, boxes: int, queue: int, elapsed: float) -> Progress:
        vol0 = self.vol0
        return Progress(boxes, queue, len(self.sols), sum(len(u) for u in self.und_lo),
                        min(1.0, self.decided / vol0) if vol0 > 0 else 1.0, boxes / elapsed if elapsed > 0 else 0.0,
                        elapsed)
