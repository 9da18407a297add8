"""Contractors on batches of boxes.

A contractor maps a batch ``(lo, hi)`` of shape (N, d) to a batch of the same
shape. For every box X of the batch and the solution set S of its
constraints it returns Y with::

    X ∩ S ⊆ Y ⊆ X

(it never loses a solution and never enlarges a box). A box proven to hold
no solution comes back empty: the whole row is ``[+inf, -inf]``.

* :class:`CtcFwdBwd` — HC4-revise of one constraint (forward evaluation,
  backward projection on the tape; PROBLEMS.md §2.2).
* :class:`CtcHC4` — propagation of :class:`CtcFwdBwd` over a set of constraints,
  waking only the constraints whose variables shrank (§2.3).
* :class:`Ctc3B` — 3B shaving with Berti's delta-doubling (§2.4).
* :class:`CtcCID` — constructive interval disjunction: hull of the contracted slices.
* :class:`CtcNewton` — preconditioned interval Gauss–Seidel Newton (§2.5).
* :class:`CtcKrawczyk` — ``X ∩ K(X)`` (§2.5).
* :class:`CtcQuadraticKrawczyk` — the Krawczyk operator of a quadratic system with its exact
  second-order remainder (no Jacobian over the box).
* ``a & b`` (:class:`CtcCompo`: one after the other), ``a | b`` (:class:`CtcUnion`: hull of the
  two results), :class:`CtcFixPoint`.

The names follow one family convention (``Ctc`` + what it does, as in ibex); the names
before it (``HC4``, ``Sequence_``, ``Union``, ``Fixpoint``, ``CID``, ``QuadraticKrawczyk``)
are aliases for one release.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from . import backward as bw
from . import expr as _expr
from . import interval as ia
from .expr import ABS, ACOS, ADD, ASIN, ATAN, CONST, COS, DIV, EXP, LOG, MAX, MIN, MUL, NEG, POW, SIN, SQR, SQRT, SUB, TAN, VAR, System
from .errors import InputError
from .krawczyk import krawczyk
from .linalg import enclose_midrad, inv_mid, inv_or_nan, matmul_midrad, matmul_mr, midrad
from .rounding import up_nonneg

_BWD_BINARY = {ADD: bw.bwd_add, SUB: bw.bwd_sub, MUL: bw.bwd_mul, DIV: bw.bwd_div, MIN: bw.bwd_min, MAX: bw.bwd_max}
_BWD_UNARY = {NEG: bw.bwd_neg, SQR: bw.bwd_sqr, SQRT: bw.bwd_sqrt, EXP: bw.bwd_exp, LOG: bw.bwd_log,
              SIN: bw.bwd_sin, COS: bw.bwd_cos, TAN: bw.bwd_tan, ATAN: bw.bwd_atan, ASIN: bw.bwd_asin,
              ACOS: bw.bwd_acos, ABS: bw.bwd_abs}


def empty_rows(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Rows (boxes) with at least one empty coordinate."""
    return np.any(lo > hi, axis=1)


def live_copy(lo, hi) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Float64 copies of a batch (a contractor's output, to be narrowed in place) and the
    indices of its nonempty boxes."""
    lo = np.array(lo, dtype=np.float64)
    hi = np.array(hi, dtype=np.float64)
    return lo, hi, np.flatnonzero(~empty_rows(lo, hi))


def narrow_copy(lo, hi, max_width) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Float64 copies of a batch and the indices of its boxes that are nonempty, bounded and
    no wider than ``max_width`` (scalar or per variable): the boxes a linearizing contractor
    works on (on wider ones a linearization contracts nothing and costs an evaluation)."""
    lo = np.array(lo, dtype=np.float64)
    hi = np.array(hi, dtype=np.float64)
    live = np.flatnonzero(~empty_rows(lo, hi) & np.all(np.isfinite(lo) & np.isfinite(hi), axis=1)
                          & np.all(hi - lo <= max_width, axis=1))
    return lo, hi, live


def mark_empty(lo: np.ndarray, hi: np.ndarray, rows: np.ndarray) -> None:
    """Set the given rows to the canonical empty box, in place."""
    lo[rows] = np.inf
    hi[rows] = -np.inf


class Contractor:
    """Base class: ``contract(lo, hi) -> (lo, hi)`` with ``X ∩ S ⊆ result ⊆ X`` per box."""

    def contract(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
        raise NotImplementedError

    def __call__(self, lo, hi):
        return self.contract(lo, hi)

    def __and__(self, other: "Contractor") -> "Contractor":
        return CtcCompo([self, other])

    def __or__(self, other: "Contractor") -> "Contractor":
        return CtcUnion([self, other])


class CtcCompo(Contractor):
    """Apply contractors one after the other (``a & b``)."""

    def __init__(self, parts: Sequence[Contractor]):
        flat: list[Contractor] = []
        for p in parts:
            flat.extend(p.parts if isinstance(p, CtcCompo) else [p])
        self.parts = flat

    def contract(self, lo, hi):
        for p in self.parts:
            lo, hi = p.contract(lo, hi)
        return lo, hi

    def __repr__(self):
        return " & ".join(map(repr, self.parts))


class CtcUnion(Contractor):
    """Hull of the results of several contractors (``a | b``): sound if each is."""

    def __init__(self, parts: Sequence[Contractor]):
        self.parts = list(parts)

    def contract(self, lo, hi):
        lo = np.array(lo, dtype=np.float64)
        hi = np.array(hi, dtype=np.float64)
        rlo, rhi = np.full_like(lo, np.inf), np.full_like(hi, -np.inf)
        for p in self.parts:
            plo, phi = p.contract(lo.copy(), hi.copy())
            rlo, rhi = np.minimum(rlo, plo), np.maximum(rhi, phi)
        return rlo, rhi


class CtcFixPoint(Contractor):
    """Repeat a contractor while some box still shrinks by more than ``ratio`` of its width.

    ``ratio`` (default 0.01) compares each coordinate's width before and after a
    pass; ``max_iter`` (default 20) caps the passes. Boxes that stopped
    shrinking are not contracted again.
    """

    def __init__(self, ctc: Contractor, ratio: float = 0.01, max_iter: int = 20):
        self.ctc, self.ratio, self.max_iter = ctc, ratio, max_iter

    def contract(self, lo, hi):
        lo = np.array(lo, dtype=np.float64)
        hi = np.array(hi, dtype=np.float64)
        todo = np.flatnonzero(~empty_rows(lo, hi))
        for _ in range(self.max_iter):
            if todo.size == 0:
                break
            olo, ohi = lo[todo], hi[todo]
            nlo, nhi = self.ctc.contract(olo, ohi)
            lo[todo], hi[todo] = nlo, nhi
            emp = empty_rows(nlo, nhi)
            gain = _shrunk(olo, ohi, nlo, nhi, self.ratio).any(axis=1)
            todo = todo[gain & ~emp]
        return lo, hi

    def __repr__(self):
        return f"CtcFixPoint({self.ctc!r})"


def _shrunk(olo, ohi, nlo, nhi, ratio: float) -> np.ndarray:
    """Per coordinate: did the width drop by more than ``ratio`` of the old width?"""
    with np.errstate(invalid="ignore", over="ignore"):
        ow = ohi - olo
        nw = np.where(nlo > nhi, 0.0, nhi - nlo)
        fin = np.isfinite(ow)
        shrunk = (ow - nw) > ratio * ow
        if fin.all():           # bounded boxes (the usual case): the finite rule everywhere
            return shrunk
        return np.where(fin, shrunk, np.isfinite(nw) | (nlo != olo) | (nhi != ohi))


class CtcFwdBwd(Contractor):
    """HC4-revise of the single constraint ``f_c(x) ∈ [lo_c, hi_c]`` of a :class:`System`.

    Forward: every node of the constraint's sub-DAG is enclosed over the box.
    The root is intersected with ``[lo_c, hi_c]``. Backward (reverse
    topological order): each node projects onto its operands with the rules
    of :mod:`intervalcdpr.backward`, so every point of the box satisfying the
    constraint is kept. A shared node is intersected once per parent.
    """

    def __init__(self, system: System, index: int):
        self.system, self.index = system, int(index)
        self.root = int(system.f_nodes[self.index])
        self.plan = system.tape.plan([self.root])
        self.vars = self.plan[self.plan < system.nvars]

    def contract(self, lo, hi):
        return revise(self.system, self.index, lo, hi, self.plan)

    def __repr__(self):
        return f"CtcFwdBwd({self.index})"


_BWD_CONST = (ADD, SUB, MUL)


def _project_onto_variable(op, zlo, zhi, xlo, xhi, clo, chi, c_first: bool):
    """``X'`` for ``z = x op c`` (``c_first``: ``z = c op x``) with a constant ``c``: the points of
    ``X`` for which some ``c`` gives a ``z`` in ``Z`` (the projection of :mod:`.backward` onto x)."""
    if op == MUL:
        return ia.div_to(zlo, zhi, clo, chi, xlo, xhi)
    if op == ADD:
        return ia.intersect(xlo, xhi, *ia.sub(zlo, zhi, clo, chi))
    if c_first:        # z = c - x: x = c - z
        return ia.intersect(xlo, xhi, *ia.sub(clo, chi, zlo, zhi))
    return ia.intersect(xlo, xhi, *ia.add(zlo, zhi, clo, chi))     # z = x - c: x = z + c


def revise(system: System, c: int, lo: np.ndarray, hi: np.ndarray, plan: np.ndarray | None = None):
    """One forward-backward pass of constraint ``c`` on a batch (see :class:`CtcFwdBwd`).

    ``plan`` (the constraint's nodes, ``system.tape.plan``) is accepted for compatibility; the
    pass runs on the constraint's compact tape (:meth:`~intervalcdpr.expr.Tape.compact`)."""
    lo = np.array(lo, dtype=np.float64)
    hi = np.array(hi, dtype=np.float64)
    cols = system.tape.plan([int(system.f_nodes[c])])
    cols = cols[cols < system.nvars]
    vlo, vhi, dead = _revise_variables(system, c, lo, hi)
    lo[:, cols] = vlo.T
    hi[:, cols] = vhi.T
    mark_empty(lo, hi, dead)
    return lo, hi


def _revise_variables(system: System, c: int, lo: np.ndarray, hi: np.ndarray):
    """The forward-backward pass of :func:`revise` without touching ``lo``, ``hi``: the new domains
    ``(vlo, vhi)`` of the constraint's variables (in increasing order, shape (k, N)) and the boxes
    proven empty (N,).

    A box is empty exactly when some variable's new domain is: an empty node empties its operands
    in the backward pass (every projection returns empty operands for an empty result), and every
    node other than a constant has a variable below it, so the emptiness reaches a variable.
    """
    tape, at = system.tape.compact([int(system.f_nodes[c])])
    root = int(at[0])
    plan = np.arange(len(tape))
    n = lo.shape[0]
    vlo = np.empty((len(tape), n))
    vhi = np.empty((len(tape), n))
    tape.forward_into(vlo, vhi, lo, hi, plan)
    vlo[root], vhi[root] = ia.intersect(vlo[root], vhi[root], system.c_lo[c], system.c_hi[c])
    nodes = tape.nodes
    for k in plan[::-1]:
        nd = nodes[k]
        op = nd.op
        if op == VAR or op == CONST:
            continue
        zlo, zhi = vlo[k], vhi[k]
        a = nd.a
        if op in _BWD_BINARY:
            b = nd.b
            if op in _BWD_CONST and (nodes[b].op == CONST or nodes[a].op == CONST) and a != b:
                # a constant operand needs no projection of its own: project onto the other one only
                # (half the work; a product's projection is HC4's most expensive step)
                v, k_c, c_first = (a, b, False) if nodes[b].op == CONST else (b, a, True)
                vlo[v], vhi[v] = _project_onto_variable(op, zlo, zhi, vlo[v], vhi[v], vlo[k_c], vhi[k_c], c_first)
                continue
            xlo, xhi, ylo, yhi = _BWD_BINARY[op](zlo, zhi, vlo[a], vhi[a], vlo[b], vhi[b])
            if a == b:
                xlo, xhi = ia.intersect(xlo, xhi, ylo, yhi)
                vlo[a], vhi[a] = xlo, xhi
            else:
                vlo[a], vhi[a], vlo[b], vhi[b] = xlo, xhi, ylo, yhi
        elif op == POW:
            vlo[a], vhi[a] = bw.bwd_pow(zlo, zhi, vlo[a], vhi[a], nd.n)
        else:
            vlo[a], vhi[a] = _BWD_UNARY[op](zlo, zhi, vlo[a], vhi[a])
    # the variables are the first nodes of the compact tape (a plan is sorted), in column order
    var = [k for k, nd in enumerate(nodes) if nd.op == VAR]
    xlo, xhi = vlo[var], vhi[var]
    dead = np.any(xlo > xhi, axis=0)
    if dead.any():
        xlo[:, dead] = np.inf
        xhi[:, dead] = -np.inf
    return xlo, xhi, dead


def _revised_columns(rv: Contractor, lo, hi, cols):
    """A reviser's new domains of the columns ``cols`` of a batch, (N, k) each, and its empty
    boxes: a :class:`CtcFwdBwd` computes only those (without copying the batch), any other
    contractor (one that writes only those columns) contracts the batch."""
    if isinstance(rv, CtcFwdBwd):
        xlo, xhi, dead = _revise_variables(rv.system, rv.index, lo, hi)
        return xlo.T, xhi.T, dead
    nlo, nhi = rv.contract(lo, hi)
    clo, chi = nlo[:, cols], nhi[:, cols]
    return clo, chi, np.any(clo > chi, axis=1)


#: The kernels :class:`CtcHC4` can run (``kernel=``): the same results, bit for bit.
HC4_KERNELS = ("compiled", "numpy")


class CtcHC4(Contractor):
    """Constraint propagation of HC4-revise to an approximate fixpoint.

    ``constraints`` selects which constraints of the system take part (default
    all; Berti et al. use a subset for their 2B filter). A constraint is
    revised again on a box only when one of its variables shrank by more than
    ``ratio`` of its width (default 0.1; 0 runs to the full fixpoint).
    ``max_passes`` (default 30) caps the sweeps over the constraint list.

    ``kernel`` says what runs the propagation: ``"compiled"`` (default) the numba kernel of
    :mod:`intervalcdpr.compiled`, box by box, ``"numpy"`` the batch code below. The two give the
    same floats, bit for bit; the compiled kernel is used only where every operation of the
    constraints is one it compiles (:data:`intervalcdpr.compiled.COMPILED_OPS`) and numba is
    installed, else the numpy code runs (:attr:`runs` says which).
    """

    def __init__(self, system: System, constraints: Sequence[int] | None = None, ratio: float = 0.1,
                 max_passes: int = 30, kernel: str = "compiled"):
        if kernel not in HC4_KERNELS:
            raise InputError(f"CtcHC4.kernel: expected one of {list(HC4_KERNELS)}, got {kernel!r}")
        self.system = system
        self.cons = list(range(len(system.constraints))) if constraints is None else [int(c) for c in constraints]
        self.revisers = [CtcFwdBwd(system, c) for c in self.cons]
        self.dep = system.depends[self.cons]            # (k, d)
        self.cols = [np.flatnonzero(row) for row in self.dep]   # each constraint's variables
        self.ratio, self.max_passes = ratio, max_passes
        # private: the two kernels give the same results, so the choice is not part of a search's
        # fingerprint (intervalcdpr.parallel.describe reads the public attributes)
        self._kernel = kernel
        self._encoded = None        # the compiled kernel's arrays, or False: the numpy path runs

    @property
    def runs(self) -> str:
        """``"compiled"`` or ``"numpy"``: the kernel :meth:`contract` runs."""
        return "compiled" if self._compiled() is not None else "numpy"

    def _compiled(self):
        if self._encoded is None:
            self._encoded = False
            if self._kernel == "compiled":
                try:
                    from . import compiled
                except ImportError:         # numba is missing: the numpy path
                    compiled = None
                enc = compiled.encode(self.system, self.cons) if compiled is not None else None
                self._encoded = False if enc is None else enc
        return self._encoded or None

    def contract(self, lo, hi):
        enc = self._compiled()
        if enc is not None:
            from .compiled import hc4
            return hc4(enc, lo, hi, self.ratio, self.max_passes)
        lo = np.array(lo, dtype=np.float64)
        hi = np.array(hi, dtype=np.float64)
        alive = ~empty_rows(lo, hi)
        # active[c, i]: constraint c is to be revised on box i (one contiguous row per constraint)
        active = np.repeat(alive[None, :], len(self.cons), axis=0)
        # float32 0/1 products are exact here and run on BLAS (integer matmul does not)
        dep = self.dep.astype(np.float32)
        n = len(lo)
        for _ in range(self.max_passes):
            worked = False
            for ci, rv in enumerate(self.revisers):
                rows = np.flatnonzero(active[ci])
                if rows.size == 0:
                    continue
                worked = True
                every = rows.size == n
                # the pass reads the boxes and returns its constraint's variables only (cols, in
                # the same order), so the whole batch is passed as it is
                olo, ohi = (lo, hi) if every else (lo[rows], hi[rows])
                cols = self.cols[ci]
                clo, chi, dead = _revised_columns(rv, olo, ohi, cols)
                shrink = _shrunk(olo[:, cols], ohi[:, cols], clo, chi, self.ratio)
                # a revise writes only its constraint's variables, and empties whole boxes
                if every:
                    lo[:, cols], hi[:, cols] = clo, chi
                    mark_empty(lo, hi, dead)
                else:
                    at = np.ix_(rows, cols)
                    lo[at], hi[at] = clo, chi
                    mark_empty(lo, hi, rows[dead])
                active[ci, rows] = False
                # the constraints reading a variable that shrank wake up on that box
                wake = (dep[:, cols] @ shrink.T.astype(np.float32)) > 0       # (constraints, rows)
                wake[:, dead] = False
                if every:
                    active |= wake
                else:
                    active[:, rows] |= wake
                active[:, rows[dead]] = False
            if not worked:
                break
        return lo, hi

    def __repr__(self):
        return f"CtcHC4({len(self.cons)} constraints, ratio={self.ratio})"


class Ctc3B(Contractor):
    """3B shaving with delta-doubling (Berti, Merlet & Carricato 2012, §4.4.2).

    For each variable ``x_j`` (default all), slices ``[l, l+δ]`` at the lower end
    are tested with the sub-contractor; a refuted slice is removed and δ doubles,
    until a slice survives (then ``l`` is raised to the slice's contracted lower
    bound). The same from the upper end. δ starts at ``delta`` times the current
    width of ``x_j`` (default 0.01). Variables narrower than ``min_width`` are
    skipped. Every removed slice was proven solution-free by the sub-contractor,
    so no solution is lost.
    """

    def __init__(self, sub: Contractor, nvars: int, variables: Sequence[int] | None = None,
                 delta: float = 0.01, min_width: float = 0.0, max_steps: int = 64):
        self.sub = sub
        self.vars = list(range(nvars)) if variables is None else [int(v) for v in variables]
        self.delta, self.min_width, self.max_steps = delta, min_width, max_steps

    def contract(self, lo, hi):
        lo = np.array(lo, dtype=np.float64)
        hi = np.array(hi, dtype=np.float64)
        for j in self.vars:
            for side in (0, 1):
                self._shave(lo, hi, j, side)
        return lo, hi

    def _shave(self, lo, hi, j, side):
        w = hi[:, j] - lo[:, j]
        todo = np.flatnonzero(np.isfinite(w) & (w > self.min_width) & ~empty_rows(lo, hi))
        step = self.delta * w
        for _ in range(self.max_steps):
            if todo.size == 0:
                return
            slo, shi = lo[todo].copy(), hi[todo].copy()
            if side == 0:
                cut = np.minimum(lo[todo, j] + step[todo], hi[todo, j])
                shi[:, j] = cut
            else:
                cut = np.maximum(hi[todo, j] - step[todo], lo[todo, j])
                slo[:, j] = cut
            clo, chi = self.sub.contract(slo, shi)
            refuted = empty_rows(clo, chi)
            r, s = todo[refuted], todo[~refuted]
            # surviving slice: its contracted end is a valid new bound
            if side == 0:
                lo[s, j] = np.maximum(lo[s, j], clo[~refuted, j])
                whole = cut[refuted] >= hi[r, j]
                lo[r, j] = cut[refuted]
            else:
                hi[s, j] = np.minimum(hi[s, j], chi[~refuted, j])
                whole = cut[refuted] <= lo[r, j]
                hi[r, j] = cut[refuted]
            mark_empty(lo, hi, r[whole])
            step[r] *= 2.0
            todo = r[~whole]


class CtcCID(Contractor):
    """Constructive interval disjunction: slice a box, contract every slice, keep their hull.

    For each box X, the ``variables`` unknowns of largest smear impact over X
    (:meth:`System.impact`, summed over the equations) are taken in turn. X is
    cut along the variable into ``slices`` slices of equal width, the slices are
    contracted by ``sub`` and X is replaced by the hull of the contracted
    slices (the empty box when ``sub`` refutes them all). This is the CID of
    Trombettoni & Chabert (CP 2007), ibex's ``CtcCID``, with ibex's ACID choice
    of variables by smear; all slices of all boxes go to ``sub`` as one batch.

    With ``gain`` > 0 the number of variables adapts per box: variable r + 1 is
    sliced on a box only if slicing variable r shrank some coordinate of it by
    more than ``gain`` of its width (and did not refute it). ibex's ACID learns
    that number from the same gains averaged over past nodes; deciding it per
    box from the box's own gain keeps each box's result independent of its
    batch and of the run's history (so serial, parallel and resumed searches
    process the same boxes). ``gain`` 0 slices every box on all ``variables``.

    Contract: the slices cover X (consecutive slices share their cut), and
    ``sub`` keeps every point of ``S`` in each slice, so the hull keeps
    ``X ∩ S``; it lies in X, since every contracted slice does. Variables of
    non-finite width or impact over a box are not sliced for that box.
    """

    def __init__(self, sub: Contractor, system: System, slices: int = 3, variables: int = 1, gain: float = 0.0):
        if slices < 2 or variables < 1 or not gain >= 0:
            raise ValueError(f"CtcCID needs slices >= 2, variables >= 1 and gain >= 0, got {slices}, {variables} "
                             f"and {gain}")
        self.sub, self.system = sub, system
        self.slices, self.variables = int(slices), min(int(variables), system.nvars)
        self.gain = float(gain)

    def __repr__(self):
        return f"CtcCID({self.sub!r}, slices={self.slices}, variables={self.variables}, gain={self.gain})"

    def contract(self, lo, hi):
        lo, hi, live = live_copy(lo, hi)
        if live.size == 0:
            return lo, hi
        xlo, xhi = lo[live], hi[live]
        with np.errstate(all="ignore"):
            score = self.system.impact(xlo, xhi, "sum")
        score = np.where(np.isfinite(score) & np.isfinite(xhi - xlo), score, -np.inf)
        order = np.argsort(-score, axis=1, kind="stable")[:, : self.variables]
        s = self.slices
        frac = np.arange(s + 1) / s
        go = np.ones(len(live), dtype=bool)        # the boxes still to be sliced on variable r
        for r in range(self.variables):
            j = order[:, r]
            rows = np.flatnonzero(go & ~empty_rows(xlo, xhi) & np.isfinite(score[np.arange(len(j)), j]))
            if rows.size == 0:
                break
            j = j[rows]
            a, b = xlo[rows, j], xhi[rows, j]
            cuts = a[:, None] + (b - a)[:, None] * frac       # nondecreasing in the slice index
            cuts[:, 0], cuts[:, -1] = a, b
            n, d = rows.size, xlo.shape[1]
            slo, shi = np.repeat(xlo[rows], s, axis=0), np.repeat(xhi[rows], s, axis=0)
            flat = np.arange(n * s)
            jj = np.repeat(j, s)
            slo[flat, jj] = cuts[:, :-1].ravel()
            shi[flat, jj] = cuts[:, 1:].ravel()
            clo, chi = self.sub.contract(slo, shi)
            dead = empty_rows(clo, chi)
            clo[dead], chi[dead] = np.inf, -np.inf
            olo, ohi = xlo[rows], xhi[rows]
            nlo = np.maximum(olo, clo.reshape(n, s, d).min(axis=1))
            nhi = np.minimum(ohi, chi.reshape(n, s, d).max(axis=1))
            xlo[rows], xhi[rows] = nlo, nhi
            if self.gain > 0:
                # the next variable only where this one paid: a refuted box needs no more, a box
                # that shrank by less than ``gain`` is not likely to shrink on a weaker variable
                go = np.zeros(len(live), dtype=bool)
                go[rows] = _shrunk(olo, ohi, nlo, nhi, self.gain).any(axis=1) & ~empty_rows(nlo, nhi)
        lo[live], hi[live] = xlo, xhi
        mark_empty(lo, hi, empty_rows(lo, hi))
        return lo, hi


class CtcNewton(Contractor):
    """Preconditioned interval Gauss–Seidel Newton step, on the whole system or on a part of it.

    By default, on the square equations in all variables: with ``c = mid X``,
    ``Y ≈ mid(J(X))⁻¹`` (a float matrix), ``A = Y J(X)``, ``b = −Y f(c)`` and
    ``Z = X − c``: for ``i = 1..n``, ``Z_i ← Z_i ∩ (b_i − Σ_{j≠i} A_ij Z_j) / A_ii``
    (relational division). Every zero of f in X stays in ``c + Z``.

    With ``variables`` V (and ``equations`` E, |E| ≥ |V|) it is the parametric
    form: the other variables P are parameters ranging over their intervals,
    ``c`` is the midpoint of X_V only, and the mean-value theorem gives, for
    every x ∈ X, ``f_E(x) ∈ f_E(c, X_P) + J_{E,V}(X) (x_V − c)``; the step above
    runs on x_V with that enclosure, so every x ∈ X with f_E(x) = 0 keeps its
    x_V. When |E| > |V| each box uses the |V| equations whose midpoint Jacobian
    rows are best conditioned (largest |det| after row scaling).

    Boxes whose midpoint Jacobian is singular, or on which f is not proven C¹
    (some operation undefined somewhere in the box, e.g. a pole), are returned
    unchanged.
    """

    def __init__(self, system: System, max_width=np.inf, equations: Sequence[int] | None = None,
                 variables: Sequence[int] | None = None):
        import itertools

        eqs = list(range(system.neq)) if equations is None else [int(i) for i in equations]
        var = list(range(system.nvars)) if variables is None else [int(j) for j in variables]
        if equations is None and variables is None and not system.is_square:
            raise ValueError("interval Newton needs as many equations as variables")
        if len(eqs) < len(var) or not var:
            raise ValueError(f"interval Newton on {len(var)} variables needs at least as many equations, got {len(eqs)}")
        self.system = system
        self.equations, self.variables = np.array(eqs), np.array(var)
        self.partial = len(var) < system.nvars
        #: candidate row subsets (positions in ``equations``) when there are more equations than variables
        self.subsets = np.array(list(itertools.combinations(range(len(eqs)), len(var))), dtype=np.int64)
        #: boxes wider than this (scalar or per variable) are left alone: on wide
        #: boxes the linearization contracts nothing and costs a Jacobian (ibex's ``ceil``)
        self.max_width = max_width

    def __repr__(self):
        return f"CtcNewton(max_width={np.asarray(self.max_width).tolist()})"

    def contract(self, lo, hi):
        lo, hi, live = narrow_copy(lo, hi, self.max_width)
        if live.size == 0:
            return lo, hi
        S = self.system
        V, E = self.variables, self.equations
        xlo, xhi = lo[live], hi[live]
        c = ia.mid(xlo[:, V], xhi[:, V])
        clo, chi = xlo.copy(), xhi.copy()
        clo[:, V], chi[:, V] = c, c
        fclo, fchi = S.eval(clo, chi, E)
        _, _, jlo, jhi, defined = S.eval_and_jacobian(xlo, xhi, with_defined=True)
        jlo, jhi = jlo[:, E][:, :, V], jhi[:, E][:, :, V]
        if len(self.subsets) > 1:
            jm = ia.mid(jlo, jhi)
            jm = np.where(np.isfinite(jm), jm, 0.0)
            nrm = np.linalg.norm(jm, axis=2, keepdims=True)
            jm = jm / np.where(nrm > 0, nrm, 1.0)
            best = self.subsets[np.argmax(np.abs(np.linalg.det(jm[:, self.subsets])), axis=1)]
            jlo = np.take_along_axis(jlo, best[:, :, None], axis=1)
            jhi = np.take_along_axis(jhi, best[:, :, None], axis=1)
            fclo, fchi = np.take_along_axis(fclo, best, axis=1), np.take_along_axis(fchi, best, axis=1)
        Y, ok = inv_mid(jlo, jhi)
        # the mean-value argument needs f C¹ on the whole box and f(c) finite
        # (as in krawczyk()); elsewhere the box is returned unchanged
        ok = ok & defined & np.all(np.isfinite(fclo) & np.isfinite(fchi), axis=1)
        # midpoint-radius with BLAS: for a point Y as tight as the endpoint product, much faster
        alo, ahi = matmul_midrad(Y, Y, jlo, jhi)
        blo, bhi = matmul_midrad(Y, Y, fclo[..., None], fchi[..., None])
        blo, bhi = -bhi[..., 0], -blo[..., 0]
        zlo, zhi = ia.sub(xlo[:, V], xhi[:, V], c, c)
        n = len(V)
        for i in range(n):
            slo, shi = blo[:, i].copy(), bhi[:, i].copy()
            for j in range(n):
                if j == i:
                    continue
                plo, phi = ia.mul(alo[:, i, j], ahi[:, i, j], zlo[:, j], zhi[:, j])
                slo, shi = ia.sub(slo, shi, plo, phi)
            zlo[:, i], zhi[:, i] = ia.div_to(slo, shi, alo[:, i, i], ahi[:, i, i], zlo[:, i], zhi[:, i])
        vlo, vhi = ia.add(c, c, zlo, zhi)
        vlo, vhi = ia.intersect(vlo, vhi, xlo[:, V], xhi[:, V])
        nlo, nhi = xlo.copy(), xhi.copy()
        nlo[:, V], nhi[:, V] = vlo, vhi
        keep = ~ok  # singular preconditioner: no information
        nlo[keep], nhi[keep] = xlo[keep], xhi[keep]
        lo[live], hi[live] = nlo, nhi
        mark_empty(lo, hi, empty_rows(lo, hi))
        return lo, hi


class CtcQuadraticKrawczyk(Contractor):
    """The Krawczyk operator of a quadratic system with its exact second-order remainder.

    For equations f that are polynomials of degree at most 2, Taylor's formula at a
    point c is exact: ``f(c + d) = f(c) + J(c) d + q(d)``, where q is the
    homogeneous degree-2 part of f (constant coefficients, the halved Hessians).
    For a zero x = c + d of a box X, c = mid X and any float matrix Y ≈ J(c)⁻¹,

        d = (I − Y J(c)) d − Y (f(c) + q(d))  ∈  (I − Y J(c)) D − Y (f(c) + q(D)),

    with D = X − c. ``f(c)`` and ``J(c)`` are enclosed from the equations' matrix form
    (:meth:`System.quadratic`: J(c) = B + c H is one float product with its error bound), ``q(D)`` by
    interval monomials ``D_j²`` and ``D_j D_k`` times enclosures of the
    coefficients, the products by rigorous midpoint-radius arithmetic; X is
    intersected with ``c +`` that enclosure, so every zero of X stays. Unlike
    :class:`CtcKrawczyk` and :class:`CtcNewton` no Jacobian is enclosed over the
    box: the remainder is the exact quadratic form, about half as wide as
    ``(I − Y J(X)) D`` and nonnegative where it is a square, so the operator
    contracts and refutes on wider boxes around a zero.

    Raises ValueError unless the system is square and every equation is a
    polynomial of degree at most 2 in its unknowns. Boxes wider than ``max_width``
    (scalar or per variable), unbounded boxes and boxes whose float J(c) is
    singular are returned unchanged.

    ``kernel`` (:data:`HC4_KERNELS`) says what runs the elementwise work between the float
    products: ``"compiled"`` (default) the numba kernels of
    :func:`intervalcdpr.compiled.quadratic_krawczyk_step` (the products and the inverse stay
    numpy's), ``"numpy"`` the batch code of :meth:`_step`; the same floats, bit for bit (without
    numba the numpy code runs).
    """

    def __init__(self, system: System, max_width=np.inf, kernel: str = "compiled"):
        if not system.is_square:
            raise ValueError("the Krawczyk operator needs as many equations as variables")
        if kernel not in HC4_KERNELS:
            raise InputError(f"CtcQuadraticKrawczyk.kernel: expected one of {list(HC4_KERNELS)}, got {kernel!r}")
        self.system = system
        self.max_width = max_width
        self.form = system.quadratic()
        # private, as CtcHC4's: the same results either way, so not part of a search's fingerprint
        self._kernel = kernel
        self._encoded = None        # the compiled step's constants, or False: the numpy path runs

    def _compiled(self):
        """The compiled step's constants (:func:`intervalcdpr.compiled.encode_quadratic`, built once),
        or None where the numpy step runs."""
        if self._encoded is None:
            self._encoded = False
            if self._kernel == "compiled":
                try:
                    from . import compiled
                except ImportError:         # numba is missing: the numpy path
                    pass
                else:
                    self._encoded = compiled.encode_quadratic(self.form)
        return self._encoded or None

    def __repr__(self):
        return f"CtcQuadraticKrawczyk(max_width={np.asarray(self.max_width).tolist()})"

    def contract(self, lo, hi):
        lo, hi, live = narrow_copy(lo, hi, self.max_width)
        # in slices (expr.MATRIX_SLICE): each box is contracted on its own, so the result is the same
        step = _expr.MATRIX_SLICE
        enc = self._compiled()
        if enc is not None:
            from .compiled import quadratic_krawczyk_step
        for start in range(0, live.size, step):
            rows = live[start:start + step]
            if enc is not None:
                lo[rows], hi[rows] = quadratic_krawczyk_step(enc, lo[rows], hi[rows])
            else:
                lo[rows], hi[rows] = self._step(lo[rows], hi[rows])
        mark_empty(lo, hi, empty_rows(lo, hi))
        return lo, hi

    def _step(self, xlo, xhi):
        """The contracted boxes ``X ∩ (c + K)`` of a batch of bounded boxes (class docstring), numpy."""
        n = self.system.nvars
        c = ia.mid(xlo, xhi)
        ok = np.all(np.isfinite(c), axis=1)
        c = np.where(ok[:, None], c, 0.0)
        eye = np.eye(n)
        Q = self.form
        jm, jr = Q.jacobian_mr(c)                                                  # J(c) ⊆ jm ± jr
        with np.errstate(all="ignore"):
            ok &= np.all(np.isfinite(jm) & np.isfinite(jr), axis=(1, 2))
            jm = np.where(ok[:, None, None], jm, eye)
            Y = inv_or_nan(jm)                          # NaN where J(c) is singular: left out below
        ok &= np.all(np.isfinite(Y), axis=(1, 2))
        Y = np.where(ok[:, None, None], Y, 0.0)
        dlo, dhi = ia.sub(xlo, xhi, c, c)
        # f(c) + q(D) = a + B c + q(c) + q(D): q is linear in the monomials, so their values at c
        # and over D are added first
        mlo, mhi = ia.add(*Q.monomials(c, c), *Q.monomials(dlo, dhi))
        qlo, qhi = matmul_midrad(mlo, mhi, *Q.coef_pair)                  # q(c) + q(D)
        llo, lhi = enclose_midrad(*matmul_mr(c, None, *Q.lin_t))                     # B c
        rlo, rhi = ia.add(*ia.add(llo, lhi, *Q.const), qlo, qhi)
        tlo, thi = matmul_midrad(Y, Y, rlo[..., None], rhi[..., None])            # Y (f(c) + q(D))
        # I - Y J(c) in midpoint-radius form: Y J(c) ⊆ p ± R, so I - Y J(c) ⊆ fl(I - p) ± (R + e),
        # e >= the rounding error of I - p (none where the difference is subnormal)
        p, R = matmul_mr(Y, None, jm, jr)
        with np.errstate(all="ignore"):
            em = eye - p
            er = up_nonneg(R + np.abs(em) * 2.0 ** -52)
        glo, ghi = enclose_midrad(*matmul_mr(em, er, *midrad(dlo[..., None], dhi[..., None])))
        zlo, zhi = ia.sub(glo[..., 0], ghi[..., 0], tlo[..., 0], thi[..., 0])
        ok &= np.all(np.isfinite(zlo) & np.isfinite(zhi), axis=1)
        nlo, nhi = ia.intersect(*ia.add(c, c, zlo, zhi), xlo, xhi)
        nlo[~ok], nhi[~ok] = xlo[~ok], xhi[~ok]
        return nlo, nhi


class CtcKrawczyk(Contractor):
    """``X ← X ∩ K(X)`` with the Krawczyk operator of :func:`intervalcdpr.krawczyk.krawczyk`."""

    def __init__(self, system: System):
        if not system.is_square:
            raise ValueError("the Krawczyk operator needs as many equations as variables")
        self.system = system

    def contract(self, lo, hi):
        lo = np.array(lo, dtype=np.float64)
        hi = np.array(hi, dtype=np.float64)
        res = krawczyk(self.system, lo, hi)
        nlo, nhi = ia.intersect(res.k_lo, res.k_hi, lo, hi)
        valid = res.valid
        lo[valid], hi[valid] = nlo[valid], nhi[valid]
        mark_empty(lo, hi, empty_rows(lo, hi))
        return lo, hi


# The names before the Ctc family convention (issue 16): alias for one release.
Sequence_ = CtcCompo  # alias for one release
Union = CtcUnion  # alias for one release
Fixpoint = CtcFixPoint  # alias for one release
HC4 = CtcHC4  # alias for one release
CID = CtcCID  # alias for one release
QuadraticKrawczyk = CtcQuadraticKrawczyk  # alias for one release
