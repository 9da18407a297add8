"""The branch-and-prune loop shared by the solver and the paver: orchestration only.

::

    buffer <- the initial boxes (with their depths: 0, or where a chunk's frontier left them)
    until the buffer is empty or the budget is spent:
        take a batch from the buffer         (in the buffer's order; at most ``batch`` boxes,
                                              fewer when the box budget is nearly spent)
        children <- stage.process(batch)     (the stage decides what it can about each box
                                              and bisects the rest)
        push the children back
        yield stage.progress(...)            (progress bars, logging, early stop: the caller's)
    return why it ended and what is left in the buffer (unexplored)

A *stage* is one object with the per-batch work of an algorithm: the solver's
(contract, discard, Krawczyk, small boxes undecided, bisect;
:class:`intervalcdpr.solver.Solver`) or the paver's (classify, inner / outer /
boundary, bisect; :class:`intervalcdpr.paver.Paver`). The loop owns the
buffer, the budget and the box count, and nothing else, so both algorithms
take boxes in the same order and stop on the same budget rules.
"""
from __future__ import annotations

import enum
import time
from dataclasses import dataclass
from typing import Any, Callable, Generator, Iterator, Protocol

import numpy as np

__all__ = ["SolveStatus", "Buffer", "Budget", "Stage", "SearchEnd", "branch_and_prune", "drain"]


class SolveStatus(enum.Enum):
    """Why a search (a solve or a paving) ended."""

    COMPLETE = "complete"                   #: all of the domain decided
    UNDECIDED = "undecided boxes remain"    #: boxes below eps could not be decided
    BUDGET = "budget exhausted"             #: stopped by max_boxes or time_limit


class Buffer:
    """Boxes waiting to be processed, with their depth. ``order`` picks which come out first.

    * ``"depth"`` (default): last in, first out — memory stays small;
    * ``"breadth"``: first in, first out;
    * ``"best"``: largest relative box first.
    """

    def __init__(self, d: int, order: str = "depth"):
        if order not in ("depth", "breadth", "best"):
            raise ValueError(f"unknown buffer order {order!r} (depth, breadth, best)")
        self.order = order
        self.lo = np.empty((0, d))
        self.hi = np.empty((0, d))
        self.depth = np.empty(0, dtype=np.int64)
        self.ids = np.empty(0, dtype=np.int64)     #: a tag per box (the solver's cover-tree node ids)

    def __len__(self) -> int:
        return len(self.lo)

    def push(self, lo, hi, depth, ids=None) -> None:
        self.lo = np.concatenate([self.lo, lo])
        self.hi = np.concatenate([self.hi, hi])
        self.depth = np.concatenate([self.depth, depth])
        self.ids = np.concatenate([self.ids, np.full(len(lo), -1, dtype=np.int64) if ids is None else ids])

    def pop(self, k: int, w0: np.ndarray):
        """Take ``k`` boxes (fewer if there are fewer): ``(lo, hi, depth)``."""
        return self.pop_with_ids(k, w0)[:3]

    def pop_with_ids(self, k: int, w0: np.ndarray):
        """:meth:`pop` with the boxes' tags: ``(lo, hi, depth, ids)``."""
        n = len(self.lo)
        k = min(k, n)
        if self.order == "depth":
            take = np.arange(n - k, n)
        elif self.order == "breadth":
            take = np.arange(k)
        else:
            size = np.max((self.hi - self.lo) / w0, axis=1)
            take = np.sort(np.argsort(-size, kind="stable")[:k])
        keep = np.ones(n, dtype=bool)
        keep[take] = False
        out = self.lo[take], self.hi[take], self.depth[take], self.ids[take]
        self.lo, self.hi, self.depth, self.ids = self.lo[keep], self.hi[keep], self.depth[keep], self.ids[keep]
        return out


def drain(gen: Iterator, progress: Callable | None = None):
    """Run a solver/paver generator to its end, passing each progress report on; its return value."""
    while True:
        try:
            p = next(gen)
        except StopIteration as stop:
            return stop.value
        if progress is not None:
            progress(p)


class Budget:
    """The boxes and seconds a run may spend (None: unlimited)."""

    def __init__(self, max_boxes: int | None, time_limit: float | None):
        self.max_boxes, self.time_limit = max_boxes, time_limit
        self.t0 = time.perf_counter()

    def spent(self, boxes: int) -> bool:
        return ((self.max_boxes is not None and boxes >= self.max_boxes) or
                (self.time_limit is not None and time.perf_counter() - self.t0 >= self.time_limit))

    def batch(self, size: int, boxes: int) -> int:
        """How many boxes the next batch may take."""
        return size if self.max_boxes is None else min(size, self.max_boxes - boxes)


class Stage(Protocol):
    """The per-batch work of a branch-and-prune algorithm (see the module docstring)."""

    def process(self, lo: np.ndarray, hi: np.ndarray,
                depth: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """Decide what can be decided about the boxes ``(lo, hi)`` (N, d) of depths ``depth`` (N,),
        and return the boxes still to search, with their depths, or None if there are none.

        A stage with ``tracks_ids = True`` is called ``process(lo, hi, depth, ids)`` with the tag of
        each box (the initial boxes are tagged 0, 1, ...) and returns ``(lo, hi, depth, ids)``:
        the loop keeps the tags with the boxes (the solver names the nodes of its cover tree so)."""

    def progress(self, boxes: int, queue: int, elapsed: float) -> Any:
        """The report yielded after a batch: ``boxes`` processed so far, ``queue`` boxes waiting,
        ``elapsed`` seconds since the loop started."""


@dataclass
class SearchEnd:
    """How a :func:`branch_and_prune` loop ended."""

    status: SolveStatus          #: COMPLETE (the buffer ran empty) or BUDGET (a budget stopped it)
    unexplored_lo: np.ndarray    #: (k, d) the boxes left in the buffer, in the buffer's order
    unexplored_hi: np.ndarray
    boxes: int                   #: boxes taken from the buffer
    elapsed: float               #: seconds
    unexplored_ids: np.ndarray | None = None     #: (k,) their tags (stages with ``tracks_ids``)
    unexplored_depth: np.ndarray | None = None   #: (k,) their depths (a chunk's frontier carries them on)


def branch_and_prune(stage: Stage, lo: np.ndarray, hi: np.ndarray, w0: np.ndarray, *, order: str = "depth",
                     batch: int = 256, max_boxes: int | None = None,
                     time_limit: float | None = None,
                     depth: np.ndarray | None = None) -> Generator[Any, None, SearchEnd]:
    """Run ``stage`` over batches of boxes from a :class:`Buffer` until it is empty or a budget is spent.

    ``lo``, ``hi`` (k, d) are the initial boxes, of depths ``depth`` (k,) (default 0; a chunk of a
    parallel run passes the depths its boxes had in the search they come from); ``w0`` (d,) the
    widths that make sizes relative (the ``"best"`` buffer order); ``order`` the buffer order; ``batch`` the
    largest batch; ``max_boxes`` and ``time_limit`` (seconds) the budgets (None: unlimited;
    see :class:`Budget`). Yields ``stage.progress(...)`` after every batch and returns a
    :class:`SearchEnd`. Every box taken from the buffer is given to the stage exactly once,
    and what the stage returns is pushed back as it is, so the loop adds nothing to the
    stage's result: the boxes of the domain are exactly the ones the stage decided, the ones it
    returned and then decided, and the unexplored ones.
    """
    buf = Buffer(lo.shape[1], order)
    depth = np.zeros(len(lo), dtype=np.int64) if depth is None else np.asarray(depth, dtype=np.int64).reshape(len(lo))
    buf.push(lo, hi, depth, np.arange(len(lo), dtype=np.int64))
    tracks_ids = getattr(stage, "tracks_ids", False)
    budget = Budget(max_boxes, time_limit)
    boxes = 0
    t0 = time.perf_counter()
    status = SolveStatus.COMPLETE
    while len(buf):
        if budget.spent(boxes):
            status = SolveStatus.BUDGET
            break
        blo, bhi, depth, ids = buf.pop_with_ids(budget.batch(batch, boxes), w0)
        boxes += len(blo)
        children = stage.process(blo, bhi, depth, ids) if tracks_ids else stage.process(blo, bhi, depth)
        if children is not None:
            buf.push(*children)
        yield stage.progress(boxes, len(buf), time.perf_counter() - t0)
    return SearchEnd(status, buf.lo.copy(), buf.hi.copy(), boxes, time.perf_counter() - t0, buf.ids.copy(),
                     buf.depth.copy())
