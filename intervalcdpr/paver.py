"""Set-inversion paver: a box domain split into boxes proven INNER, proven OUTER, or BOUNDARY.

Given a classifier that, for every box of a batch, proves the box inside the
set (every point of it is in the set), proves it outside (no point is), or
says nothing, the paver bisects the undecided boxes down to ``eps`` and
returns a :class:`Paving`. Its guarantees::

    ∪ inner ⊆ set,     ∪ outer ∩ set = ∅,     domain = ∪ inner ∪ ∪ outer ∪ ∪ boundary ∪ ∪ unexplored

(``unexplored`` is non-empty only when a budget stopped the run, and then
``complete`` is False). The loop is :func:`intervalcdpr.search.branch_and_prune`,
shared with the solver; the paver supplies the work on each batch.
"""
from __future__ import annotations

import enum
import json
import os
import time
from dataclasses import dataclass, field
from typing import Callable, Iterator, Protocol

import numpy as np

from .atomic import atomic_path, atomic_write_text
from .jsonio import json_default
from .search import SolveStatus, branch_and_prune, drain
from .solver import LargestFirst, bisect, splittable_choice


class PavingVerdict(enum.IntEnum):
    """What a classifier proved about one box."""

    OUTER = 0      #: no point of the box is in the set
    INNER = 1      #: every point of the box is in the set
    UNKNOWN = 2    #: nothing proven


class Classifier(Protocol):
    def classify(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """``(N,)`` int8 array of :class:`PavingVerdict` for a batch ``(N, d)``."""


class ConstraintClassifier:
    """Set inversion of a :class:`~intervalcdpr.expr.System`'s constraints f_i(x) ∈ [lo_i, hi_i].

    INNER where every constraint is proven to hold on the whole box, OUTER
    where one is proven violated everywhere on it, from the natural extension
    (``form="natural"``) or the monotonicity-sharpened one (``"monotone"``,
    equations only). ``lo``, ``hi`` override the system's constraint bounds.
    """

    def __init__(self, system, lo=None, hi=None, form: str = "natural"):
        if form not in ("natural", "monotone"):
            raise ValueError(f"form must be 'natural' or 'monotone', got {form!r}")
        self.system, self.form = system, form
        self.lo = system.c_lo if lo is None else np.asarray(lo, float)
        self.hi = system.c_hi if hi is None else np.asarray(hi, float)

    def classify(self, lo, hi) -> np.ndarray:
        S = self.system
        glo, ghi = S.eval(lo, hi) if self.form == "natural" else S.eval_monotone(lo, hi)
        inner = np.all((glo >= self.lo) & (ghi <= self.hi), axis=1)
        outer = np.any((ghi < self.lo) | (glo > self.hi), axis=1)
        v = np.full(len(lo), PavingVerdict.UNKNOWN, dtype=np.int8)
        v[inner] = PavingVerdict.INNER
        v[outer] = PavingVerdict.OUTER
        return v


@dataclass
class PavingStats:
    boxes: int = 0
    bisections: int = 0
    time: dict = field(default_factory=lambda: {"classify": 0.0, "bisect": 0.0, "total": 0.0})

    def add(self, other: "PavingStats") -> None:
        self.boxes += other.boxes
        self.bisections += other.bisections
        for k, v in other.time.items():
            self.time[k] = self.time.get(k, 0.0) + v

    def to_dict(self) -> dict:
        return {"boxes": self.boxes, "bisections": self.bisections, "time_s": dict(self.time)}


def _volume(lo: np.ndarray, hi: np.ndarray) -> float:
    if len(lo) == 0:
        return 0.0
    return float(np.sum(np.prod(hi - lo, axis=1)))


@dataclass
class Paving:
    """The result of a paving: boxes by what was proven about them."""

    inner_lo: np.ndarray
    inner_hi: np.ndarray
    outer_lo: np.ndarray
    outer_hi: np.ndarray
    boundary_lo: np.ndarray
    boundary_hi: np.ndarray
    unexplored_lo: np.ndarray
    unexplored_hi: np.ndarray
    stats: PavingStats
    status: SolveStatus
    #: (k,) the depths of the unexplored boxes in the search (a chunk's frontier carries them on)
    unexplored_depth: np.ndarray | None = None

    @property
    def complete(self) -> bool:
        """True when no budget stopped the run (boundary boxes below eps are expected)."""
        return self.status is not SolveStatus.BUDGET

    def volumes(self) -> dict:
        return {"inner": _volume(self.inner_lo, self.inner_hi), "outer": _volume(self.outer_lo, self.outer_hi),
                "boundary": _volume(self.boundary_lo, self.boundary_hi),
                "unexplored": _volume(self.unexplored_lo, self.unexplored_hi)}

    def counts(self) -> dict:
        return {"inner": len(self.inner_lo), "outer": len(self.outer_lo), "boundary": len(self.boundary_lo),
                "unexplored": len(self.unexplored_lo)}

    def summary(self) -> dict:
        return {"complete": self.complete, "status": self.status.name.lower(), "counts": self.counts(),
                "volumes": self.volumes(), "stats": self.stats.to_dict()}

    def arrays(self) -> dict:
        return {"inner_lo": self.inner_lo, "inner_hi": self.inner_hi, "outer_lo": self.outer_lo,
                "outer_hi": self.outer_hi, "boundary_lo": self.boundary_lo, "boundary_hi": self.boundary_hi,
                "unexplored_lo": self.unexplored_lo, "unexplored_hi": self.unexplored_hi}

    def save(self, path: str, sidecar: dict | None = None) -> None:
        """Write ``path`` (NPZ) and ``path`` with ``.json`` (parameters, volumes, statistics), atomically."""
        meta = dict(sidecar or {})
        meta.update(self.summary())
        atomic_write_npz(path, self.arrays())
        atomic_write_text(os.path.splitext(path)[0] + ".json", json.dumps(meta, indent=2, default=json_default))


def atomic_write_npz(path: str, arrays: dict) -> None:
    """Write the arrays to an ``.npz`` file atomically."""
    with atomic_path(path, ".npz") as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **arrays)


def load_paving(path: str) -> Paving:
    """Read a paving written by :meth:`Paving.save` (status and statistics from the JSON sidecar, if present)."""
    z = np.load(path)
    meta_path = os.path.splitext(path)[0] + ".json"
    status = SolveStatus.COMPLETE
    stats = PavingStats()
    if os.path.exists(meta_path):
        with open(meta_path) as fh:
            meta = json.load(fh)
        status = SolveStatus[meta.get("status", "complete").upper()]
        st = meta.get("stats", {})
        stats = PavingStats(int(st.get("boxes", 0)), int(st.get("bisections", 0)),
                            dict(st.get("time_s", stats.time)))
    with z:   # read every array now and close the file
        a = {k: z[k] for k in z.files}
    d = a["inner_lo"].shape[1]
    empty = np.empty((0, d))
    return Paving(a["inner_lo"], a["inner_hi"], a["outer_lo"], a["outer_hi"], a["boundary_lo"], a["boundary_hi"],
                  a.get("unexplored_lo", empty), a.get("unexplored_hi", empty), stats, status)


@dataclass
class PavingProgress:
    boxes: int
    queue: int
    volume_decided: float   #: fraction of the domain's volume proven inner or outer
    rate: float
    elapsed: float


class Paver:
    """Pave a box domain with a :class:`Classifier`.

    ``eps`` (absolute, default 1e-2) and ``eps_rel`` (relative to the domain's
    widths, default 0): an undecided box is not split once every width is
    ≤ max(eps, eps_rel · initial width). ``max_boxes``, ``time_limit``: budgets.
    """

    def __init__(self, classifier: Classifier, eps: float = 1e-2, eps_rel: float = 0.0, bisector=None,
                 max_boxes: int | None = None, time_limit: float | None = None, batch: int = 1024):
        self.classifier = classifier
        self.eps, self.eps_rel = eps, eps_rel
        self.bisector = bisector if bisector is not None else LargestFirst()
        self.max_boxes, self.time_limit, self.batch = max_boxes, time_limit, batch

    def pave(self, lo, hi, progress: Callable[[PavingProgress], None] | None = None) -> Paving:
        return drain(self.iterate(lo, hi), progress)

    def iterate(self, lo, hi, w0: np.ndarray | None = None,
                depth: np.ndarray | None = None) -> Iterator[PavingProgress]:
        """Generator over batches; yields :class:`PavingProgress`, returns the :class:`Paving`.

        ``lo``, ``hi`` are one box (d,) or a batch of boxes (k, d), bounded; ``w0`` the widths
        that ``eps_rel`` and the bisector measure against (default: the hull of the boxes);
        ``depth`` (k,) the boxes' depths in the search they come from (default 0; a chunk of a
        parallel run passes them on, so that a depth-driven bisector cuts as in one piece).
        """
        lo = np.atleast_2d(np.asarray(lo, dtype=np.float64)).copy()
        hi = np.atleast_2d(np.asarray(hi, dtype=np.float64)).copy()
        if np.any(~np.isfinite(lo)) or np.any(~np.isfinite(hi)) or np.any(lo > hi):
            raise ValueError("paving domain must be a bounded, non-empty box")
        d = lo.shape[1]
        if w0 is None:
            w0 = hi.max(axis=0) - lo.min(axis=0)
        w0 = np.where(w0 > 0, w0, 1.0)
        stage = _PaveStage(self, w0, _volume(lo, hi))
        end = yield from branch_and_prune(stage, lo, hi, w0, order="depth", batch=self.batch,
                                          max_boxes=self.max_boxes, time_limit=self.time_limit, depth=depth)
        stage.stats.time["total"] += end.elapsed
        out = stage.out

        def cat(name, i):
            parts = out[name][i]
            return np.concatenate(parts) if parts else np.empty((0, d))

        return Paving(cat("inner", 0), cat("inner", 1), cat("outer", 0), cat("outer", 1),
                      cat("boundary", 0), cat("boundary", 1), end.unexplored_lo, end.unexplored_hi, stage.stats,
                      end.status, end.unexplored_depth)


class _PaveStage:
    """The paver's per-batch work for one run of :meth:`Paver.iterate` (a
    :class:`~intervalcdpr.search.Stage`): classify, keep the INNER and OUTER boxes, keep the
    undecided boxes below eps (or that no cut can shrink) as BOUNDARY, bisect the rest (at the
    middle). It holds the run's boxes by verdict and its statistics."""

    def __init__(self, paver: Paver, w0: np.ndarray, vol0: float):
        self.classifier, self.bisector = paver.classifier, paver.bisector
        self.w0 = w0
        self.small_w = np.maximum(paver.eps, paver.eps_rel * w0)
        self.vol0 = vol0
        self.out: dict[str, tuple[list, list]] = {k: ([], []) for k in ("inner", "outer", "boundary")}
        self.stats = PavingStats()
        self.decided = 0.0      #: volume proven inner or outer so far

    def process(self, blo, bhi, depth):
        stats, out, w0 = self.stats, self.out, self.w0
        stats.boxes += len(blo)
        t = time.perf_counter()
        with np.errstate(all="ignore"):
            v = np.asarray(self.classifier.classify(blo, bhi))
        if v.shape != (len(blo),) or not np.all(np.isin(v, (PavingVerdict.OUTER, PavingVerdict.INNER,
                                                             PavingVerdict.UNKNOWN))):
            # a box with any other code would silently vanish from the paving
            raise ValueError(f"classifier must return one PavingVerdict (0, 1, 2) per box: got shape "
                             f"{v.shape} for {len(blo)} boxes, values {np.unique(v)[:5].tolist()}")
        stats.time["classify"] += time.perf_counter() - t
        for name, code in (("inner", PavingVerdict.INNER), ("outer", PavingVerdict.OUTER)):
            m = v == code
            out[name][0].append(blo[m])
            out[name][1].append(bhi[m])
            self.decided += _volume(blo[m], bhi[m])
        und = v == PavingVerdict.UNKNOWN
        small = und & np.all((bhi - blo) <= self.small_w, axis=1)
        cand = np.flatnonzero(und & ~small)
        var = self.bisector.choose(blo[cand], bhi[cand], w0, None, depth[cand]) if cand.size else None
        if cand.size:
            # a box that no cut can make smaller (ulp-wide) is not split: boundary
            var, ok = splittable_choice(blo[cand], bhi[cand], var, w0, 0.5)
            small[cand[~ok]] = True
            var = var[ok]
        out["boundary"][0].append(blo[small])
        out["boundary"][1].append(bhi[small])
        split = und & ~small
        if not split.any():
            return None
        t = time.perf_counter()
        slo, shi, sd = blo[split], bhi[split], depth[split]
        (alo, ahi), (rlo, rhi) = bisect(slo, shi, var, 0.5)
        stats.bisections += len(slo)
        stats.time["bisect"] += time.perf_counter() - t
        return np.concatenate([rlo, alo]), np.concatenate([rhi, ahi]), np.concatenate([sd + 1, sd + 1])

    def progress(self, boxes: int, queue: int, elapsed: float) -> PavingProgress:
        return PavingProgress(boxes, queue, self.decided / self.vol0 if self.vol0 else 1.0,
                              boxes / elapsed if elapsed > 0 else 0.0, elapsed)
