"""The solver's evaluations on the compiled kernels (numba): tapes, and a quadratic system's smear impact.

:class:`CompiledEvaluator` is what :class:`~intervalcdpr.expr.System` takes as ``kernel`` (its
:class:`~intervalcdpr.expr.TapeEvaluator`): tapes of the compiled operations are evaluated by
:func:`intervalcdpr.compiled.evaluate` (``Tape.forward``'s floats bit for bit), other tapes are left
to the numpy code, and a quadratic system's smear impact by :func:`quadratic_impact` below. The
solver, its bisector and the Krawczyk test pass it in (``kernel="compiled"``,
:data:`intervalcdpr.solver.KERNELS`); the engine's tapes module does not import it (it reads them).

:meth:`System.impact <intervalcdpr.expr.System.impact>` of a system whose equations have degree at
most 2 encloses the Jacobian over each box by one midpoint-radius product
(:meth:`QuadraticForm.jacobian <intervalcdpr.expr.QuadraticForm.jacobian>`: four BLAS products and
about twenty elementwise numpy operations on (N, neq·n) arrays), takes ``mag(J_ij) · w(X_j)`` and
aggregates it over the equations. On the DGP's batches (a few hundred boxes, 144 to 400 Jacobian
entries) the elementwise operations and the aggregation cost about as much as the products: each
is a pass over a fresh array. :func:`quadratic_impact` does all of them in one pass, box by box,
after the same four products.

Contract: bit-identical to the numpy path, because every step is the numpy step written for one
element, in the same order: the error bound of :func:`intervalcdpr.linalg.matmul_mr`
(``(am rb + ra (bm + rb)) + (am bm) γ``, rounded up twice), the sum ``B + p`` and its bound of
``jacobian_mr``, :func:`intervalcdpr.linalg.enclose_midrad` (unbounded entries made
``[-inf, inf]``), the magnitude times the width; the rounding is :mod:`intervalcdpr.rounding`'s
(its functions :func:`~intervalcdpr.rounding.up_nonneg`, :func:`~intervalcdpr.rounding.up_finite`,
:func:`~intervalcdpr.rounding.down_finite` compiled as written), compiled as
:mod:`intervalcdpr.compiled` compiles (no fast-math, no fused multiply-add, numpy's error model).
The aggregation over the equations follows numpy's reductions: ``max`` and ``sum`` over the
equations one after the other (numpy's order for a reduction over a middle axis), the per-equation
total of ``sumrel`` by numpy's pairwise summation over the unknowns (its unrolled blocks of 8). That
order is numpy's implementation, not its promise, so it is checked once per shape against numpy
itself (:func:`aggregation_matches_numpy`, on generated entries of every magnitude); where it does
not match, the kernel returns the entries and numpy aggregates them. Tested in
``tests/test_compiled_jacobian.py`` on captured DGP batches and generated systems and boxes.

numba caches this file's kernels like :mod:`intervalcdpr.compiled`'s (keyed by this file: a change
of those rounding functions needs this file touched as well).
"""
from __future__ import annotations

import functools
import weakref

import numpy as np

from . import compiled, rounding
from .expr import QuadraticForm, Tape, aggregate_impact
from .linalg import midrad

__all__ = ["AGGREGATES", "EVALUATOR", "CompiledEvaluator", "aggregation_matches_numpy", "quadratic_impact"]

#: the aggregates over the equations, as the kernel's modes (0: none, the (N, neq, n) entries)
AGGREGATES = {"max": 1, "sum": 2, "sumrel": 3}

#: numpy's pairwise summation works on blocks of this many elements (numpy's PW_BLOCKSIZE)
_PW_BLOCK = 128

_jit = compiled.jit         # the compiled tier's one way to compile (no fast-math, numpy's errors)
fmax = compiled.fmax
up_nonneg = _jit(rounding.up_nonneg)
up_finite = _jit(rounding.up_finite)
down_finite = _jit(rounding.down_finite)


@_jit
def _pairwise_sum(a, start, n):
    # numpy's pairwise_sum of a[start:start + n] (contiguous): below 8 in order from 0, up to the
    # block size 8 running sums combined as ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7)) and
    # the rest in order, above it the two halves (the first a multiple of 8)
    if n < 8:
        res = 0.0
        for t in range(n):
            res += a[start + t]
        return res
    if n <= _PW_BLOCK:
        r0, r1, r2, r3 = a[start], a[start + 1], a[start + 2], a[start + 3]
        r4, r5, r6, r7 = a[start + 4], a[start + 5], a[start + 6], a[start + 7]
        t = 8
        while t < n - (n % 8):
            r0 += a[start + t]
            r1 += a[start + t + 1]
            r2 += a[start + t + 2]
            r3 += a[start + t + 3]
            r4 += a[start + t + 4]
            r5 += a[start + t + 5]
            r6 += a[start + t + 6]
            r7 += a[start + t + 7]
            t += 8
        res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        while t < n:
            res += a[start + t]
            t += 1
        return res
    n2 = n // 2
    n2 -= n2 % 8
    return _pairwise_sum(a, start, n2) + _pairwise_sum(a, start + n2, n - n2)


@_jit
def _aggregate_box(imp, neq, n, mode, out, i):
    # out[i, :] := the aggregate of imp (neq * n entries of one box, equation-major), as numpy's
    # np.max(impact, axis=1), np.sum(impact, axis=1) and the relative sum of System.impact
    if mode == 3:
        for e in range(neq):
            total = _pairwise_sum(imp, e * n, n)
            for j in range(n):
                k = e * n + j
                imp[k] = imp[k] / total if total > 0 else 0.0
    for j in range(n):
        acc = imp[j]
        for e in range(1, neq):
            v = imp[e * n + j]
            acc = fmax(acc, v) if mode == 1 else acc + v
        out[i, j] = acc


@functools.partial(_jit, nogil=True)
def _impact_kernel(c, p1, p2, p3, has_h_r, g, f, kt, lin_m, lin_r, has_lin_r, lo, hi, neq, n, mode, entries,
                   out):
    # per box i, entry (e, j): mag(J_ej(X_i)) * w(X_ij), J from the products as
    # QuadraticForm.jacobian_mr and enclose_midrad take it: c = xm H and, with H's radius rH,
    # p1 = |xm| rH, p2 = xr (|H| + rH), p3 = |xm| |H|; without it (H exact) p1 = (xr + (g |xm| +
    # TINY)) |H| alone. mode 0: the entries into entries (N, neq, n); else their aggregate into out (N, n)
    N = c.shape[0]
    ulp = 2.0 ** -52
    imp = np.empty(neq * n)
    for i in range(N):
        for e in range(neq):
            for j in range(n):
                k = e * n + j
                s = (p1[i, k] + p2[i, k]) + p3[i, k] * g if has_h_r else p1[i, k]
                R = up_nonneg(up_nonneg(s * f) + kt)
                jm = lin_m[k] + c[i, k]
                jr = R + np.abs(jm) * ulp
                if has_lin_r:
                    jr = jr + lin_r[k]
                jr = up_nonneg(jr)
                jlo = down_finite(jm - jr)
                jhi = up_finite(jm + jr)
                if not (np.isfinite(jlo) and np.isfinite(jhi)):
                    jlo = -np.inf
                    jhi = np.inf
                imp[k] = fmax(np.abs(jlo), np.abs(jhi)) * (hi[i, j] - lo[i, j])
        if mode == 0:
            for e in range(neq):
                for j in range(n):
                    entries[i, e, j] = imp[e * n + j]
        else:
            _aggregate_box(imp, neq, n, mode, out, i)


@functools.partial(_jit, nogil=True)
def _aggregate_kernel(entries, mode, out):
    N, neq, n = entries.shape
    imp = np.empty(neq * n)
    for i in range(N):
        for e in range(neq):
            for j in range(n):
                imp[e * n + j] = entries[i, e, j]
        _aggregate_box(imp, neq, n, mode, out, i)


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and np.array_equal(a.view(np.int64), b.view(np.int64))


@functools.lru_cache(maxsize=None)
def aggregation_matches_numpy(neq: int, n: int, aggregate: str) -> bool:
    """Whether the kernel's aggregation over (neq, n) impacts gives the floats of
    :func:`intervalcdpr.expr.aggregate_impact` bit for bit on generated entries (every magnitude
    from subnormal to huge, zeros, infinities, NaN): checked once per shape and aggregate, since the
    order of numpy's reductions is its implementation's."""
    if n < 2 or neq < 1:
        return False        # numpy reduces a single column pairwise: left to numpy
    rng = np.random.default_rng(20261222)
    N = 256
    entries = rng.random((N, neq, n)) * 10.0 ** rng.integers(-320, 300, (N, neq, n))
    entries[rng.random(entries.shape) < 0.05] = 0.0
    entries[rng.random(entries.shape) < 0.01] = np.inf
    entries[:8] = rng.random((8, neq, n))      # boxes of ordinary magnitudes, where sums round
    entries[8, 0, 0] = np.nan
    with np.errstate(all="ignore"):
        want = aggregate_impact(entries, aggregate)
        got = np.empty((N, n))
        _aggregate_kernel(entries, AGGREGATES[aggregate], got)
    return _same_bits(got, want)


def quadratic_impact(xm, xr, hess_m, hess_abs, hess_r, hess_abs_plus_r, lin_m, lin_r, lo, hi,
                     aggregate: str | None = None) -> np.ndarray:
    """``mag(J_ij(X)) · w(X_j)`` over the boxes ``(lo, hi)`` (N, n) of midpoints ``xm`` and radii
    ``xr`` (:func:`intervalcdpr.linalg.midrad`), for the Jacobian ``J(x) = B + Σ_k x_k H_k`` of a
    :class:`~intervalcdpr.expr.QuadraticForm`: ``H`` (n, neq·n) as midpoints ``hess_m``, their
    magnitudes ``hess_abs``, radii ``hess_r`` and ``hess_abs + hess_r`` (the radius None: exact),
    ``B`` raveled (neq·n,) as ``lin_m`` and ``lin_r`` (None: exact).

    With ``aggregate`` None the entries (N, neq, n): the floats of ``numpy.maximum(|Jlo|, |Jhi|) * w``
    with ``(Jlo, Jhi) = QuadraticForm.jacobian(lo, hi)``, bit for bit (the same float products, by
    BLAS, then one pass); each bounds the change of ``f_i`` along ``x_j`` over the box. With an
    aggregate (``"max"``, ``"sum"``, ``"sumrel"``) their aggregate over the equations (N, n), the
    floats of :func:`intervalcdpr.expr.aggregate_impact`."""
    N, n = xm.shape
    neq = hess_m.shape[1] // n
    g = rounding.higham_gamma(n)
    with np.errstate(all="ignore"):
        c = xm @ hess_m
        am = np.abs(xm)
        if hess_r is None:
            p1 = (xr + (g * am + rounding.TINY)) @ hess_abs
            p2 = p3 = p1
        else:
            p1, p2, p3 = am @ hess_r, xr @ hess_abs_plus_r, am @ hess_abs
    fused = aggregate is not None and aggregation_matches_numpy(neq, n, aggregate)
    entries = np.empty((1, 1, 1) if fused else (N, neq, n))
    out = np.empty((N, n) if fused else (1, 1))
    has_r = lin_r is not None
    _impact_kernel(c, p1, p2, p3, hess_r is not None, g, 1 + 2 * rounding.higham_gamma(2 * n + 4),
                   4 * n * rounding.TINY, lin_m, lin_r if has_r else lin_m, has_r,
                   np.ascontiguousarray(lo, dtype=np.float64), np.ascontiguousarray(hi, dtype=np.float64),
                   neq, n, AGGREGATES[aggregate] if fused else 0, entries, out)
    if fused:
        return out
    return entries if aggregate is None else aggregate_impact(entries, aggregate)


class CompiledEvaluator:
    """The compiled tier of a :class:`~intervalcdpr.expr.System`'s evaluations (a
    :class:`~intervalcdpr.expr.TapeEvaluator`): the same floats as the numpy code, bit for bit.

    :meth:`tape_values` evaluates the outputs of a tape whose nodes are all in
    :data:`intervalcdpr.compiled.COMPILED_OPS` (their encoding built once per tape and set of
    outputs, kept while the tape lives) and returns None for any other (the numpy code runs);
    :meth:`quadratic_impact` is :func:`quadratic_impact` for a
    :class:`~intervalcdpr.expr.QuadraticForm`."""

    def __init__(self):
        self._encoded: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

    def encoded(self, tape: Tape, outputs) -> compiled.CompiledTape | None:
        """The nodes ``outputs`` of ``tape`` in the form of :func:`intervalcdpr.compiled.evaluate`,
        or None if some node they read is not compiled."""
        key = tuple(int(o) for o in outputs)
        per_tape = self._encoded.setdefault(tape, {})
        enc = per_tape.get(key)
        if enc is None:
            enc = per_tape[key] = compiled.encode_tape(tape, key) or False
        return enc or None

    def tape_values(self, tape: Tape, outputs, lo, hi):
        enc = self.encoded(tape, outputs)
        return None if enc is None else compiled.evaluate(enc, lo, hi)

    def quadratic_impact(self, form: QuadraticForm, lo, hi, aggregate: str | None) -> np.ndarray:
        lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
        xm, xr = midrad(lo, hi)
        lm, lr = form.lin
        return quadratic_impact(xm, xr, form.hess[0], form.hess_abs, form.hess[1], form.hess_abs_plus_r,
                                lm.ravel(), None if lr is None else lr.ravel(), lo, hi, aggregate)

    def __reduce__(self):
        return (_evaluator, ())      # one per process: the encodings are rebuilt there


def _evaluator() -> "CompiledEvaluator":
    return EVALUATOR


#: the process's evaluator (its encodings are shared by every search in the process)
EVALUATOR = CompiledEvaluator()
