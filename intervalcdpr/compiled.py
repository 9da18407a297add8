"""The compiled kernels (numba): HC4 (:class:`~intervalcdpr.contractors.CtcHC4`) box by box, tape evaluation.

Why a compiled kernel. The numpy HC4 spends its time in numpy calls, not in arithmetic: a
propagation pass over Berti's 12 R1 constraints makes about 14 800 calls on arrays of a few
thousand boxes (docs/performance.md, "Where a DGP search's time goes"). This kernel runs the same
propagation for one box at a time in compiled code, so a pass costs a few hundred float operations
per box and no call at all.

Contract: bit-identical to the numpy path. For every batch the kernel returns the same floats as
``CtcHC4(..., kernel="numpy")`` (tested on captured DGP batches and on generated tapes and boxes,
``tests/test_compiled.py``), because every step is the numpy step written for one element:

* the same IEEE operations in the same order, with the widening of
  :mod:`intervalcdpr.rounding` (its scalar kernels :func:`~intervalcdpr.rounding.step_down_scalar`,
  :func:`~intervalcdpr.rounding.step_up_scalar`, :func:`~intervalcdpr.rounding.min_scalar`,
  :func:`~intervalcdpr.rounding.max_scalar`, compiled here: rounding stays one module), compiled
  without fast-math (no reassociation, no fused multiply-add) and with numpy's error model
  (``x / 0`` is ``±inf``, not an exception);
* the same case rules (the zero rules of products and quotients, the relational division of the
  backward product, canonical empty boxes ``[+inf, -inf]``);
* the same propagation rule: a constraint is revised again on a box when one of its variables
  shrank by more than ``ratio`` of its width, at most ``max_passes`` sweeps, a box proven empty is
  emptied whole and left alone. The numpy path takes these decisions per box as well, so running
  the boxes one after the other changes nothing.

The same scalar rules serve two more kernels, under the same contract: :func:`evaluate`, the
interval forward evaluation of a tape's outputs over a batch (the floats of
:meth:`Tape.forward <intervalcdpr.expr.Tape.forward>`; HC4's forward sweep is the same function,
``forward_nodes``, so each operation has one forward rule), and :func:`rows_can_vanish`, the
equilibrium contractor's test ``0 ∈ b_r + Σ_j A_rj T_j`` (:mod:`solvers.equilibrium`); and the
verified linear solve :func:`solve_linear`, everything of :func:`intervalcdpr.linalg.solve` after the
float preconditioner (which LAPACK computes, outside), system by system with the sums over the inner
index in the numpy path's order, so the same enclosures and the same proofs (``ok``); and the
elementwise work of the quadratic Krawczyk step (:func:`quadratic_krawczyk_step`, of
:class:`~intervalcdpr.contractors.CtcQuadraticKrawczyk`) between its float products, which stay
numpy's BLAS calls on arrays of the same shapes and layout, as its preconditioner stays LAPACK's.

Only the IEEE-exact operations are compiled: ``var const + - * neg sqr sqrt abs``. A system with
any other operation in the constraints (``/``, ``min``, ``max``, integer powers and the libm
functions ``exp log sin cos tan atan asin acos``) is run by the numpy path: numpy's libm kernels are
not the ones numba calls, so their results could differ in the last bits, and the other exact ones
are not used by the DGP's tapes (:func:`encode` returns None for such a system).

numba compiles the kernel on its first call and keeps it in its cache (``cache=True``): in the
package's ``__pycache__``, or where numba falls back when that folder is read-only (the user's cache
folder; ``NUMBA_CACHE_DIR`` overrides both); with no writable folder at all it compiles in every
process (about 6 s of CPU) instead of failing. The cache is keyed by this file, so a change of the
scalar kernels in :mod:`intervalcdpr.rounding` needs this file touched (its :data:`KERNEL_VERSION`
raised) to be recompiled.
"""
from __future__ import annotations

import functools
import sys
import threading
from dataclasses import dataclass

import numba
import numpy as np

from . import rounding
from .expr import ABS, ADD, CONST, MUL, NEG, SQR, SQRT, SUB, VAR

__all__ = ["COMPILED_OPS", "KERNEL_VERSION", "CompiledHC4", "CompiledTape", "encode", "encode_tape", "evaluate",
           "hc4", "jit", "rows_can_vanish", "solve_linear", "CompiledQuadratic", "encode_quadratic",
           "quadratic_krawczyk_step"]

#: Raise when the scalar kernels of :mod:`intervalcdpr.rounding` change: numba's cache of this
#: file's functions is checked against this file only, and editing it renews the cache.
KERNEL_VERSION = 1

#: The tape operations the kernel compiles (the IEEE-exact ones the DGP uses).
COMPILED_OPS = frozenset({VAR, CONST, ADD, SUB, MUL, NEG, SQR, SQRT, ABS})


@dataclass(frozen=True)
class CompiledHC4:
    """The constraints of a :class:`~intervalcdpr.contractors.CtcHC4` as flat arrays for the kernel.

    Constraint ``c`` is nodes ``start[c]:start[c+1]`` (its compact tape, operands first; operand
    indices local to it, a variable node's ``a`` is its column, its first ``nvar[c]`` nodes are its
    variables in column order); ``root[c]`` its output, ``[bound_lo[c], bound_hi[c]]`` its range;
    ``dep[c, j]`` whether it reads variable ``j``.
    """

    ops: np.ndarray
    a: np.ndarray
    b: np.ndarray
    clo: np.ndarray
    chi: np.ndarray
    start: np.ndarray
    nvar: np.ndarray
    root: np.ndarray
    bound_lo: np.ndarray
    bound_hi: np.ndarray
    dep: np.ndarray


def encode(system, cons) -> CompiledHC4 | None:
    """The constraints ``cons`` of ``system`` in the kernel's form, or None if some of their nodes
    is not in :data:`COMPILED_OPS` (then the numpy path runs them)."""
    ops, a, b, clo, chi, start, nvar, root = [], [], [], [], [], [0], [], []
    for c in cons:
        tape, at = system.tape.compact([int(system.f_nodes[c])])
        if any(nd.op not in COMPILED_OPS for nd in tape.nodes):
            return None
        for nd in tape.nodes:
            ops.append(nd.op)
            a.append(nd.a)
            b.append(nd.b)
            clo.append(nd.lo)
            chi.append(nd.hi)
        start.append(len(ops))
        nvar.append(sum(nd.op == VAR for nd in tape.nodes))
        root.append(int(at[0]))
    cons = np.asarray(cons, dtype=np.int64)
    return CompiledHC4(np.array(ops, dtype=np.int64), np.array(a, dtype=np.int64), np.array(b, dtype=np.int64),
                       np.array(clo, dtype=np.float64), np.array(chi, dtype=np.float64),
                       np.array(start, dtype=np.int64), np.array(nvar, dtype=np.int64),
                       np.array(root, dtype=np.int64), system.c_lo[cons].astype(np.float64),
                       system.c_hi[cons].astype(np.float64), system.depends[cons].astype(np.uint8))


@dataclass(frozen=True)
class CompiledTape:
    """Outputs of a tape as flat arrays for :func:`evaluate`: the compact tape of the outputs
    (operands first, operand indices local to it, a variable node's ``a`` its column) and ``out``,
    the outputs' rows in it."""

    ops: np.ndarray
    a: np.ndarray
    b: np.ndarray
    clo: np.ndarray
    chi: np.ndarray
    out: np.ndarray


def encode_tape(tape, outputs) -> CompiledTape | None:
    """The nodes ``outputs`` of ``tape`` (an :class:`~intervalcdpr.expr.Tape`) in the form of
    :func:`evaluate`, or None if some node they read is not in :data:`COMPILED_OPS` (then the numpy
    path evaluates them)."""
    sub, at = tape.compact(outputs)
    if any(nd.op not in COMPILED_OPS for nd in sub.nodes):
        return None
    return CompiledTape(np.array([nd.op for nd in sub.nodes], dtype=np.int64),
                        np.array([nd.a for nd in sub.nodes], dtype=np.int64),
                        np.array([nd.b for nd in sub.nodes], dtype=np.int64),
                        np.array([nd.lo for nd in sub.nodes], dtype=np.float64),
                        np.array([nd.hi for nd in sub.nodes], dtype=np.float64),
                        np.asarray(at, dtype=np.int64))


def evaluate(enc: CompiledTape, lo: np.ndarray, hi: np.ndarray):
    """The natural interval extension of the encoded outputs over each box of ``(lo, hi)`` (N, d):
    ``(flo, fhi)`` of shape (N, len(outputs)), the floats of :meth:`Tape.forward
    <intervalcdpr.expr.Tape.forward>` bit for bit (each encloses ``{f(x) : x in X}``)."""
    lo = np.ascontiguousarray(lo, dtype=np.float64)
    hi = np.ascontiguousarray(hi, dtype=np.float64)
    n = lo.shape[0]
    flo = np.empty((n, len(enc.out)))
    fhi = np.empty((n, len(enc.out)))
    forward_kernel(lo, hi, enc.ops, enc.a, enc.b, enc.clo, enc.chi, enc.out, flo, fhi)
    return flo, fhi


def hc4(enc: CompiledHC4, lo: np.ndarray, hi: np.ndarray, ratio: float, max_passes: int):
    """The HC4 propagation of ``enc`` on copies of the batch ``(lo, hi)`` (N, d): the result of
    :meth:`CtcHC4.contract <intervalcdpr.contractors.CtcHC4.contract>` with the numpy kernel, bit
    for bit."""
    lo = np.array(lo, dtype=np.float64, order="C")
    hi = np.array(hi, dtype=np.float64, order="C")
    hc4_kernel(lo, hi, enc.ops, enc.a, enc.b, enc.clo, enc.chi, enc.start, enc.nvar, enc.root,
               enc.bound_lo, enc.bound_hi, enc.dep, float(ratio), int(max_passes))
    return lo, hi


def _load_numba_registries() -> None:
    """Load numba's CPU typing and lowering registries (done by numba on the first compile or cache
    load) without importing scipy.linalg: numba imports ``scipy.linalg.cython_blas`` for the BLAS of
    ``np.dot``/``np.linalg`` in compiled code, which these kernels do not use, and that import is
    0.38 s of a DGP process's start-up (scipy.linalg, its array API layer, numpy.f2py; nothing else
    of a DGP run imports it). If scipy.linalg is already imported this changes nothing."""
    name = "scipy.linalg.cython_blas"
    blocked = name not in sys.modules
    with _REGISTRY_LOCK:
        if blocked:
            sys.modules[name] = None            # an import of it raises ImportError: numba goes without
        try:
            from numba.core.registry import cpu_target
            cpu_target.typing_context.refresh()
            cpu_target.target_context.refresh()
        finally:
            if blocked and name in sys.modules and sys.modules[name] is None:
                del sys.modules[name]


_REGISTRY_LOCK = threading.Lock()
_load_numba_registries()


def jit(f, **options):
    """``numba.njit`` as every kernel of the compiled tier is compiled: fast-math off (numba's
    default: every operation rounded as written, no FMA contraction), numpy's error model (``x / 0``
    is an infinity, as in numpy, not an exception), cached on disk where a folder is writable.
    Public for the other kernel modules (:mod:`certify.wfw_kernels`,
    :mod:`intervalcdpr.compiled_jacobian`)."""
    try:
        return numba.njit(f, error_model="numpy", cache=True, **options)
    except RuntimeError:        # numba found no writable cache folder: compiled again in each process
        return numba.njit(f, error_model="numpy", **options)


_jit = jit      # the name this module's kernels are decorated with


step_down = _jit(rounding.step_down_scalar)
step_up = _jit(rounding.step_up_scalar)
fmin = _jit(rounding.min_scalar)
fmax = _jit(rounding.max_scalar)
inf = np.inf
ninf = -np.inf
nan = np.nan
big = float(np.finfo(np.float64).max)


@_jit
def intersect(alo, ahi, blo, bhi):
    lo = fmax(alo, blo)
    hi = fmin(ahi, bhi)
    if lo > hi:
        return inf, ninf
    return lo, hi

@_jit
def hull(alo, ahi, blo, bhi):
    return fmin(alo, blo), fmax(ahi, bhi)

@_jit
def _sum_bounds(slo, shi, empty):
    # interval.add/sub after the float sums: widened outward, an exact zero sum kept
    lo = step_down(slo, 1)
    hi = step_up(shi, 1)
    if slo == 0.0:
        lo = 0.0
    if shi == 0.0:
        hi = 0.0
    if empty:
        return inf, ninf
    return lo, hi

@_jit
def add(alo, ahi, blo, bhi):
    return _sum_bounds(alo + blo, ahi + bhi, (alo > ahi) or (blo > bhi))

@_jit
def sub(alo, ahi, blo, bhi):
    return _sum_bounds(alo - bhi, ahi - blo, (alo > ahi) or (blo > bhi))

@_jit
def neg(alo, ahi):
    if alo > ahi:
        return inf, ninf
    return -ahi, -alo

@_jit
def _zero_lo(p, exact):
    # _mul_zero_rules' lower candidate of one product (NaN, i.e. 0 * inf, already 0)
    if p == 0.0 and (exact or not np.signbit(p)):
        return 0.0
    return step_down(p, 1)

@_jit
def _zero_hi(p, exact):
    if p == 0.0 and (exact or np.signbit(p)):
        return 0.0
    return step_up(p, 1)

@_jit
def mul_zero_rules(alo, ahi, blo, bhi):
    p1, p2, p3, p4 = alo * blo, alo * bhi, ahi * blo, ahi * bhi
    p1 = 0.0 if p1 != p1 else p1
    p2 = 0.0 if p2 != p2 else p2
    p3 = 0.0 if p3 != p3 else p3
    p4 = 0.0 if p4 != p4 else p4
    e1 = alo == 0.0 or blo == 0.0
    e2 = alo == 0.0 or bhi == 0.0
    e3 = ahi == 0.0 or blo == 0.0
    e4 = ahi == 0.0 or bhi == 0.0
    lo = fmin(fmin(fmin(_zero_lo(p1, e1), _zero_lo(p2, e2)), _zero_lo(p3, e3)), _zero_lo(p4, e4))
    hi = fmax(fmax(fmax(_zero_hi(p1, e1), _zero_hi(p2, e2)), _zero_hi(p3, e3)), _zero_hi(p4, e4))
    return lo, hi

@_jit
def mul(alo, ahi, blo, bhi):
    p1, p2, p3, p4 = alo * blo, alo * bhi, ahi * blo, ahi * bhi
    m = fmin(fmin(p1, p2), fmin(p3, p4))
    M = fmax(fmax(p1, p2), fmax(p3, p4))
    lo = step_down(m, 1)
    hi = step_up(M, 1)
    if m != m or m == 0.0 or M == 0.0:
        lo, hi = mul_zero_rules(alo, ahi, blo, bhi)
    if alo > ahi or blo > bhi:
        return inf, ninf
    return lo, hi

@_jit
def mul_by_constant(alo, ahi, c, d):
    # interval._mul_by_constant: [c, d] finite, c > 0 or d < 0
    if c > 0:
        nl, ml = alo, (c if alo >= 0 else d)
        nh, mh = ahi, (d if ahi >= 0 else c)
    else:
        nl, ml = ahi, (c if ahi >= 0 else d)
        nh, mh = alo, (d if alo >= 0 else c)
    pl = nl * ml
    ph = nh * mh
    lo = 0.0 if (pl == 0.0 and (nl == 0.0 or not np.signbit(pl))) else step_down(pl, 1)
    hi = 0.0 if (ph == 0.0 and (nh == 0.0 or np.signbit(ph))) else step_up(ph, 1)
    if alo > ahi:
        return inf, ninf
    return lo, hi

@_jit
def mul_const(xlo, xhi, c, d):
    # interval.mul with a scalar constant second operand
    if np.isfinite(c) and np.isfinite(d) and (c > 0 or d < 0):
        return mul_by_constant(xlo, xhi, c, d)
    return mul(xlo, xhi, c, d)

@_jit
def div_regular(alo, ahi, blo, bhi):
    # interval._div_regular: 0 not in B
    if blo > 0:
        nl, nh = alo, ahi
    else:
        nl, nh = ahi, alo
    dl = bhi if nl >= 0 else blo
    dh = blo if nh >= 0 else bhi
    ql = nl / dl
    qh = nh / dh
    lo = 0.0 if (ql == 0.0 and (nl == 0.0 or not np.signbit(ql))) else step_down(ql, 1)
    hi = 0.0 if (qh == 0.0 and (nh == 0.0 or np.signbit(qh))) else step_up(qh, 1)
    if ql != ql:
        lo = ninf
    if qh != qh:
        hi = inf
    return lo, hi

@_jit
def div_to(alo, ahi, blo, bhi, tlo, thi):
    # interval.div_to: hull((A / B) ∩ T), relational quotient, its two pieces kept apart
    emp = (alo > ahi) or (blo > bhi)
    zero_in_b = (blo <= 0) and (0 <= bhi)
    if not zero_in_b:
        qlo, qhi = div_regular(alo, ahi, blo, bhi)
        lo = fmax(qlo, tlo)
        hi = fmin(qhi, thi)
    else:
        pos = alo > 0
        signed = pos or (ahi < 0)
        num = alo if pos else ahi
        has_l = signed and ((blo < 0) if pos else (bhi > 0))
        has_r = signed and ((bhi > 0) if pos else (blo < 0))
        L = step_up(num / (((blo if pos else bhi)) if has_l else 1.0), 1)
        R = step_down(num / (((bhi if pos else blo)) if has_r else 1.0), 1)
        l_hi = fmin(thi, L)
        r_lo = fmax(tlo, R)
        left = has_l and (tlo <= l_hi)
        right = has_r and (r_lo <= thi)
        glo = tlo if left else (r_lo if right else inf)
        ghi = thi if right else (l_hi if left else ninf)
        if not signed:          # 0 in A and 0 in B: every z, so all of T
            lo, hi = tlo, thi
        else:
            lo, hi = glo, ghi
    if emp or lo > hi:
        return inf, ninf
    return lo, hi

@_jit
def sqr(alo, ahi):
    l2 = alo * alo
    h2 = ahi * ahi
    lo = 0.0 if (alo <= 0 and 0 <= ahi) else fmin(l2, h2)
    hi = fmax(l2, h2)
    lo = fmax(0.0 if lo == 0.0 else step_down(lo, 1), 0.0)
    hi = 0.0 if (alo == 0 and ahi == 0) else step_up(hi, 1)
    if alo > ahi:
        return inf, ninf
    return lo, hi

@_jit
def isqrt(alo, ahi):
    emp = (alo > ahi) or (ahi < 0)
    lo = np.sqrt(fmax(alo, 0.0))
    hi = np.sqrt(fmax(ahi, 0.0))
    lo = fmax(0.0 if lo == 0.0 else step_down(lo, 1), 0.0)
    hi = 0.0 if hi == 0.0 else step_up(hi, 1)
    if emp:
        return inf, ninf
    return lo, hi

@_jit
def iabs(alo, ahi):
    lo = 0.0 if (alo <= 0 and 0 <= ahi) else fmin(abs(alo), abs(ahi))
    hi = fmax(abs(alo), abs(ahi))
    if alo > ahi:
        return inf, ninf
    return lo, hi

# backward projections (intervalcdpr.backward), one element --------------------------------
@_jit
def finish2(xlo, xhi, ylo, yhi, extra):
    if xlo > xhi or ylo > yhi or extra:
        return inf, ninf, inf, ninf
    return xlo, xhi, ylo, yhi

@_jit
def finish1(xlo, xhi, extra):
    if xlo > xhi or extra:
        return inf, ninf
    return xlo, xhi

@_jit
def two_branch(xlo, xhi, rlo, rhi):
    alo, ahi = intersect(xlo, xhi, rlo, rhi)
    nlo, nhi = neg(rlo, rhi)
    blo, bhi = intersect(xlo, xhi, nlo, nhi)
    return hull(alo, ahi, blo, bhi)

@_jit
def bwd_binary(op, zlo, zhi, xlo, xhi, ylo, yhi):
    if op == ADD:
        slo, shi = sub(zlo, zhi, ylo, yhi)
        xlo, xhi = intersect(xlo, xhi, slo, shi)
        slo, shi = sub(zlo, zhi, xlo, xhi)
        ylo, yhi = intersect(ylo, yhi, slo, shi)
    elif op == SUB:
        slo, shi = add(zlo, zhi, ylo, yhi)
        xlo, xhi = intersect(xlo, xhi, slo, shi)
        slo, shi = sub(xlo, xhi, zlo, zhi)
        ylo, yhi = intersect(ylo, yhi, slo, shi)
    else:   # MUL
        xlo, xhi = div_to(zlo, zhi, ylo, yhi, xlo, xhi)
        ylo, yhi = div_to(zlo, zhi, xlo, xhi, ylo, yhi)
    return finish2(xlo, xhi, ylo, yhi, zlo > zhi)

@_jit
def project_onto_variable(op, zlo, zhi, xlo, xhi, clo, chi, c_first):
    # contractors._project_onto_variable
    if op == MUL:
        return div_to(zlo, zhi, clo, chi, xlo, xhi)
    if op == ADD:
        slo, shi = sub(zlo, zhi, clo, chi)
    elif c_first:
        slo, shi = sub(clo, chi, zlo, zhi)
    else:
        slo, shi = add(zlo, zhi, clo, chi)
    return intersect(xlo, xhi, slo, shi)

@_jit
def bwd_unary(op, zlo, zhi, xlo, xhi):
    zdead = zlo > zhi
    if op == NEG:
        nlo, nhi = neg(zlo, zhi)
        xlo, xhi = intersect(xlo, xhi, nlo, nhi)
    elif op == SQR:
        plo, phi = intersect(zlo, zhi, 0.0, inf)
        rlo, rhi = isqrt(plo, phi)
        xlo, xhi = two_branch(xlo, xhi, rlo, rhi)
    elif op == SQRT:
        plo, phi = intersect(zlo, zhi, 0.0, inf)
        slo, shi = sqr(plo, phi)
        nlo, nhi = intersect(xlo, xhi, 0.0, inf)
        xlo, xhi = intersect(nlo, nhi, slo, shi)
    else:   # ABS
        rlo, rhi = intersect(zlo, zhi, 0.0, inf)
        xlo, xhi = two_branch(xlo, xhi, rlo, rhi)
    return finish1(xlo, xhi, zdead)

@_jit
def forward(op, xlo, xhi, ylo, yhi):
    if op == ADD:
        return add(xlo, xhi, ylo, yhi)
    if op == SUB:
        return sub(xlo, xhi, ylo, yhi)
    if op == MUL:
        return mul(xlo, xhi, ylo, yhi)
    if op == NEG:
        return neg(xlo, xhi)
    if op == SQR:
        return sqr(xlo, xhi)
    if op == SQRT:
        return isqrt(xlo, xhi)
    return iabs(xlo, xhi)

@_jit
def shrunk(olo, ohi, nlo, nhi, ratio):
    # contractors._shrunk of one coordinate
    ow = ohi - olo
    nw = 0.0 if nlo > nhi else nhi - nlo
    if np.isfinite(ow):
        return (ow - nw) > ratio * ow
    return np.isfinite(nw) or nlo != olo or nhi != ohi

@_jit
def forward_nodes(i, lo, hi, vl, vh, s0, s1, ops, a, b, clo, chi):
    # Tape.forward_into on box i: the nodes s0:s1 (a compact tape, operands local to it) into
    # vl, vh[0 : s1 - s0]; the one forward rule of every compiled operation (HC4 and evaluate)
    for t in range(s1 - s0):
        k = s0 + t
        op = ops[k]
        if op == VAR:
            vl[t] = lo[i, a[k]]
            vh[t] = hi[i, a[k]]
        elif op == CONST:
            vl[t] = clo[k]
            vh[t] = chi[k]
        elif op == MUL and ops[s0 + b[k]] == CONST:
            vl[t], vh[t] = mul_const(vl[a[k]], vh[a[k]], clo[s0 + b[k]], chi[s0 + b[k]])
        elif op == MUL and ops[s0 + a[k]] == CONST:
            vl[t], vh[t] = mul_const(vl[b[k]], vh[b[k]], clo[s0 + a[k]], chi[s0 + a[k]])
        elif op == ADD or op == SUB or op == MUL:
            vl[t], vh[t] = forward(op, vl[a[k]], vh[a[k]], vl[b[k]], vh[b[k]])
        else:
            vl[t], vh[t] = forward(op, vl[a[k]], vh[a[k]], 0.0, 0.0)

@_jit
def revise(i, lo, hi, vl, vh, s0, s1, root, blo, bhi, ops, a, b, clo, chi):
    # contractors._revise_variables on box i: the nodes s0:s1, forward then backward
    forward_nodes(i, lo, hi, vl, vh, s0, s1, ops, a, b, clo, chi)
    vl[root], vh[root] = intersect(vl[root], vh[root], blo, bhi)
    for t in range(s1 - s0 - 1, -1, -1):
        k = s0 + t
        op = ops[k]
        if op == VAR or op == CONST:
            continue
        zlo, zhi = vl[t], vh[t]
        x = a[k]
        if op == ADD or op == SUB or op == MUL:
            y = b[k]
            xc = ops[s0 + x] == CONST
            yc = ops[s0 + y] == CONST
            if (xc or yc) and x != y:
                if yc:
                    v, kc, c_first = x, y, False
                else:
                    v, kc, c_first = y, x, True
                vl[v], vh[v] = project_onto_variable(op, zlo, zhi, vl[v], vh[v], vl[kc], vh[kc], c_first)
                continue
            xlo, xhi, ylo, yhi = bwd_binary(op, zlo, zhi, vl[x], vh[x], vl[y], vh[y])
            if x == y:
                vl[x], vh[x] = intersect(xlo, xhi, ylo, yhi)
            else:
                vl[x], vh[x], vl[y], vh[y] = xlo, xhi, ylo, yhi
        else:
            vl[x], vh[x] = bwd_unary(op, zlo, zhi, vl[x], vh[x])

@functools.partial(_jit, nogil=True)      # Dask's threaded workers may run it side by side
def hc4_kernel(lo, hi, ops, a, b, clo, chi, start, nvar, root, bound_lo, bound_hi, dep, ratio, max_passes):
    n, d = lo.shape
    k = len(nvar)
    size = 1
    for c in range(k):
        size = max(size, start[c + 1] - start[c])
    vl = np.empty(size)
    vh = np.empty(size)
    active = np.empty(k, dtype=np.bool_)
    for i in range(n):
        alive = True
        for j in range(d):
            if lo[i, j] > hi[i, j]:
                alive = False
        if not alive:
            continue
        active[:] = True
        for _ in range(max_passes):
            worked = False
            for c in range(k):
                if not active[c]:
                    continue
                worked = True
                s0 = start[c]
                revise(i, lo, hi, vl, vh, s0, start[c + 1], root[c], bound_lo[c], bound_hi[c],
                       ops, a, b, clo, chi)
                dead = False
                for t in range(nvar[c]):
                    if vl[t] > vh[t]:
                        dead = True
                active[c] = False
                if dead:
                    for j in range(d):
                        lo[i, j] = inf
                        hi[i, j] = ninf
                    active[:] = False
                    break
                for t in range(nvar[c]):
                    col = a[s0 + t]
                    if shrunk(lo[i, col], hi[i, col], vl[t], vh[t], ratio):
                        for c2 in range(k):
                            if dep[c2, col]:
                                active[c2] = True
                    lo[i, col] = vl[t]
                    hi[i, col] = vh[t]
            if not worked:
                break



@functools.partial(_jit, nogil=True)
def forward_kernel(lo, hi, ops, a, b, clo, chi, out, flo, fhi):
    # Tape.forward over the batch, box by box: row i of flo, fhi := the nodes ``out`` on box i
    n = lo.shape[0]
    size = len(ops)
    vl = np.empty(max(size, 1))
    vh = np.empty(max(size, 1))
    for i in range(n):
        forward_nodes(i, lo, hi, vl, vh, 0, size, ops, a, b, clo, chi)
        for j in range(len(out)):
            flo[i, j] = vl[out[j]]
            fhi[i, j] = vh[out[j]]


@functools.partial(_jit, nogil=True)
def rows_vanish_kernel(Alo, Ahi, blo, bhi, rows, tlo, thi, out):
    # out[i] := 0 in b_r + sum_j A_rj T_j (interval.mul and interval.add, j in order) for every
    # row r of rows[i]
    n, m = rows.shape
    k = tlo.shape[1]
    for i in range(n):
        can = True
        for q in range(m):
            r = rows[i, q]
            slo, shi = blo[i, r], bhi[i, r]
            for j in range(k):
                plo, phi = mul(Alo[i, r, j], Ahi[i, r, j], tlo[i, j], thi[i, j])
                slo, shi = add(slo, shi, plo, phi)
            if slo > 0 or shi < 0:
                can = False
        out[i] = can


def rows_can_vanish(Alo, Ahi, blo, bhi, rows, tlo, thi) -> np.ndarray:
    """For each box ``i``: whether ``0 ∈ b_r + Σ_j A_rj T_j`` for every row ``r`` of ``rows[i]``,
    the interval rows ``A`` (N, m, k), ``b`` (N, m) and ``T`` (N, k) evaluated with
    :func:`intervalcdpr.interval.mul` and :func:`~intervalcdpr.interval.add` (the sum over ``j`` in
    order), so the answer is the numpy one's for every box; False proves that no ``t ∈ T`` makes
    those rows vanish."""
    out = np.empty(len(rows), dtype=np.bool_)
    rows_vanish_kernel(np.ascontiguousarray(Alo, dtype=np.float64), np.ascontiguousarray(Ahi, dtype=np.float64),
                       np.ascontiguousarray(blo, dtype=np.float64), np.ascontiguousarray(bhi, dtype=np.float64),
                       np.ascontiguousarray(rows, dtype=np.int64), np.ascontiguousarray(tlo, dtype=np.float64),
                       np.ascontiguousarray(thi, dtype=np.float64), out)
    return out


# the verified linear solve (intervalcdpr.linalg.solve), one system at a time ---------------------
@_jit
def midpoint(lo, hi):
    # interval.mid of one interval: np.clip(lo/2 + hi/2, lo, hi) as numpy's clip loop computes it,
    # min(max(x, lo), hi) with a NaN first operand kept (so of equal zeros the bound's sign), then
    # its rules for unbounded and empty intervals
    x = lo / 2 + hi / 2
    t = x if (x != x or x > lo) else lo
    m = t if (t != t or t < hi) else hi
    if lo == ninf and hi == inf:
        m = 0.0
    if lo == ninf and np.isfinite(hi):
        m = -big
    if np.isfinite(lo) and hi == inf:
        m = big
    if lo > hi:
        m = nan
    return m

@_jit
def mul_point(p, blo, bhi):
    # linalg._mul_point of one entry: {p b : b in B} for a finite float p (two products, the
    # sign of p picks the ends, the same zero rules)
    x = p * blo
    y = p * bhi
    x = 0.0 if x != x else x            # 0 * inf = 0
    y = 0.0 if y != y else y
    pos = p >= 0
    lo = x if pos else y
    hi = y if pos else x
    olo = step_down(lo, 1)
    ohi = step_up(hi, 1)
    if lo == 0.0 and (p == 0.0 or (blo if pos else bhi) == 0.0 or not np.signbit(lo)):
        olo = 0.0
    if hi == 0.0 and (p == 0.0 or (bhi if pos else blo) == 0.0 or np.signbit(hi)):
        ohi = 0.0
    if blo > bhi:
        return inf, ninf
    return olo, ohi

@_jit
def _interior(alo, ahi, blo, bhi):
    # interval.is_interior: A in int(B), an infinite end of B open
    left = (blo < alo) or (blo == ninf)
    right = (ahi < bhi) or (bhi == inf)
    return (alo > ahi) or (left and right and (blo <= bhi))

@functools.partial(_jit, nogil=True)
def solve_kernel(alo, ahi, blo, bhi, c, max_iter, infl_rel, infl_abs, xlo, xhi, ok):
    # linalg.solve system by system, every step the numpy path's step for one system: the same
    # floats in the same order (sums over the inner index j = 0 .. n-1), so the same xlo, xhi, ok;
    # c is the float preconditioner (inv_mid, LAPACK), computed by the caller
    nb, n = blo.shape
    am = np.empty((n, n))
    Rlo = np.empty((n, n))
    Rhi = np.empty((n, n))
    bm = np.empty(n)
    xt = np.empty(n)
    xt2 = np.empty(n)
    r = np.empty(n)
    rlo = np.empty(n)
    rhi = np.empty(n)
    zlo0 = np.empty(n)
    zhi0 = np.empty(n)
    zlo = np.empty(n)
    zhi = np.empty(n)
    ilo = np.empty(n)
    ihi = np.empty(n)
    klo = np.empty(n)
    khi = np.empty(n)
    for s in range(nb):
        valid = True
        for i in range(n):
            if blo[s, i] > bhi[s, i]:
                valid = False
            for j in range(n):
                if alo[s, i, j] > ahi[s, i, j]:
                    valid = False
        if not valid:               # an empty entry: ok False, the entire line
            continue
        for i in range(n):
            bm[i] = midpoint(blo[s, i], bhi[s, i])
            for j in range(n):
                am[i, j] = midpoint(alo[s, i, j], ahi[s, i, j])
        # x~ = C mid b plus one residual correction (_float_matvec), kept where finite, else 0
        for i in range(n):
            acc = c[s, i, 0] * bm[0]
            for j in range(1, n):
                acc = acc + c[s, i, j] * bm[j]
            xt[i] = acc
        for i in range(n):
            acc = am[i, 0] * xt[0]
            for j in range(1, n):
                acc = acc + am[i, j] * xt[j]
            r[i] = bm[i] - acc
        finite = True
        for i in range(n):
            acc = c[s, i, 0] * r[0]
            for j in range(1, n):
                acc = acc + c[s, i, j] * r[j]
            xt2[i] = xt[i] + acc
            finite = finite and np.isfinite(xt2[i])
        if finite:
            xt[:] = xt2
        finite = True
        for i in range(n):
            finite = finite and np.isfinite(xt[i])
        if not finite:
            xt[:] = 0.0
        # [z] = C ([b] - [A] x~)   (_interval_times_point_vector, sub, matmul_point)
        for i in range(n):
            plo, phi = mul_point(xt[0], alo[s, i, 0], ahi[s, i, 0])
            for j in range(1, n):
                tlo, thi = mul_point(xt[j], alo[s, i, j], ahi[s, i, j])
                plo, phi = add(plo, phi, tlo, thi)
            rlo[i], rhi[i] = sub(blo[s, i], bhi[s, i], plo, phi)
        finite = True
        for i in range(n):
            plo, phi = mul_point(c[s, i, 0], rlo[0], rhi[0])
            for j in range(1, n):
                tlo, thi = mul_point(c[s, i, j], rlo[j], rhi[j])
                plo, phi = add(plo, phi, tlo, thi)
            zlo0[i], zhi0[i] = plo, phi
            finite = finite and np.isfinite(plo) and np.isfinite(phi)
        if not finite:
            continue
        # [R] = I - C [A]   (_residual_matrix)
        for i in range(n):
            for col in range(n):
                plo, phi = mul_point(c[s, i, 0], alo[s, 0, col], ahi[s, 0, col])
                for j in range(1, n):
                    tlo, thi = mul_point(c[s, i, j], alo[s, j, col], ahi[s, j, col])
                    plo, phi = add(plo, phi, tlo, thi)
                e = 1.0 if i == col else 0.0
                Rlo[i, col], Rhi[i, col] = sub(e, e, plo, phi)
        # Krawczyk steps on the epsilon-inflated box until Z is inside the interior of Z^
        zlo[:] = zlo0
        zhi[:] = zhi0
        for _ in range(max_iter):
            for i in range(n):
                e = (infl_rel * zhi[i] - infl_rel * zlo[i]) + infl_abs
                ilo[i] = zlo[i] - e
                ihi[i] = zhi[i] + e
            inside = True
            kfinite = True
            for i in range(n):
                plo, phi = mul(Rlo[i, 0], Rhi[i, 0], ilo[0], ihi[0])
                for j in range(1, n):
                    tlo, thi = mul(Rlo[i, j], Rhi[i, j], ilo[j], ihi[j])
                    plo, phi = add(plo, phi, tlo, thi)
                plo, phi = add(zlo0[i], zhi0[i], plo, phi)
                klo[i], khi[i] = plo, phi
                fin = np.isfinite(plo) and np.isfinite(phi)
                kfinite = kfinite and fin
                inside = (inside and fin and np.isfinite(ilo[i]) and np.isfinite(ihi[i])
                          and _interior(plo, phi, ilo[i], ihi[i]) and not plo > phi)
            if inside:
                ok[s] = True
                for i in range(n):
                    xlo[s, i], xhi[s, i] = add(xt[i], xt[i], klo[i], khi[i])
                break
            if not kfinite:
                break
            zlo[:] = klo
            zhi[:] = khi


def solve_linear(alo, ahi, blo, bhi, c, max_iter: int, infl_rel: float, infl_abs: float):
    """The verified solve of :func:`intervalcdpr.linalg.solve` after its preconditioner, the
    function passed as its ``kernel`` (``solve(..., kernel=solve_linear)``): on flat batches
    ``[A]`` (N, n, n), ``[b]`` (N, n) with n >= 1, ``c`` (N, n, n) the finite float preconditioners
    (:func:`~intervalcdpr.linalg.inv_mid`; any finite float matrices keep the proof), ``max_iter``
    Krawczyk steps on boxes ε-inflated by ``infl_rel`` of their width plus ``infl_abs``. Returns
    ``(xlo, xhi, ok)``, the numpy path's floats bit for bit: where ``ok``, every ``A ∈ [A]`` is
    nonsingular and ``{x : A x = b, A ∈ [A], b ∈ [b]} ⊆ [xlo, xhi]``; elsewhere the entire line."""
    f = lambda x: np.ascontiguousarray(x, dtype=np.float64)   # noqa: E731
    nb, n = np.shape(blo)
    xlo = np.full((nb, n), ninf)
    xhi = np.full((nb, n), inf)
    ok = np.zeros(nb, dtype=np.bool_)
    solve_kernel(f(alo), f(ahi), f(blo), f(bhi), f(c), int(max_iter), float(infl_rel), float(infl_abs), xlo, xhi, ok)
    return xlo, xhi, ok


# the quadratic Krawczyk step (contractors.CtcQuadraticKrawczyk), its elementwise work ----------
# The float products stay numpy's (the same BLAS calls on arrays of the same shapes and layout) and
# so does the preconditioner (LAPACK's inverse); every elementwise step between them runs here, box
# by box, as the numpy step writes it: the same floats, bit for bit.
up_finite = _jit(rounding.up_finite)
down_finite = _jit(rounding.down_finite)
up_nonneg = _jit(rounding.up_nonneg)
TINY = rounding.TINY
_ULP = 2.0 ** -52


@dataclass(frozen=True)
class CompiledQuadratic:
    """The constants of a :class:`~intervalcdpr.expr.QuadraticForm` as the compiled Krawczyk step
    takes them (built once by :func:`encode_quadratic`). Each right-hand operand of a product of
    :func:`~intervalcdpr.linalg.matmul_mr` that does not depend on the box is computed here, once,
    with the numpy expression the step evaluates on every call (so the same floats)."""

    n: int
    pj: np.ndarray
    pk: np.ndarray
    hess_m: np.ndarray          # H's midpoint (n, neq n)
    hess_s: np.ndarray          # the right operand of |c| in J(c)'s error bound
    hess_point: bool            # H exact: that bound is (|c| |H|) γ
    lin_m: np.ndarray           # B (neq n,), flattened
    lin_r: np.ndarray           # B's radius (zeros where exact)
    lin_exact: bool
    lt_m: np.ndarray            # Bᵀ (n, neq): B c = c Bᵀ
    lt_s: np.ndarray
    lt_point: bool
    const_lo: np.ndarray
    const_hi: np.ndarray
    coef_m: np.ndarray          # q's coefficients (monomials, neq): midpoint
    coef_point: bool            # exact coefficients: their radius is None
    coef_abs: np.ndarray        # |coef_m|
    coef_r: np.ndarray          # radius (interval coefficients)
    coef_abs_r: np.ndarray      # |coef_m| + radius
    g_n: float                  # γ_n, (1 + 2 γ_{2n+4}), 4 n TINY: matmul_mr's constants, inner n
    f_n: float
    t_n: float
    g_q: float                  # the same for the inner dimension of q (the monomials)
    f_q: float
    t_q: float


def _bound_operand(m, r, g):
    # matmul_mr's right operand of |a| for a point left factor: |b| (then times γ) or r + (γ|b| + TINY)
    with np.errstate(all="ignore"):
        return (np.abs(m), True) if r is None else (r + (g * np.abs(m) + TINY), False)


def encode_quadratic(form) -> CompiledQuadratic:
    """The constants of ``form`` (a :class:`~intervalcdpr.expr.QuadraticForm`, read, not changed)
    for :func:`quadratic_krawczyk_step`."""
    from .linalg import midrad

    n = form.n
    nm = len(form.pj)
    g_n, g_q = rounding.higham_gamma(n), rounding.higham_gamma(nm)
    hs, hp = _bound_operand(form.hess[0], form.hess[1], g_n)
    ls, lp = _bound_operand(form.lin_t[0], form.lin_t[1], g_n)
    clo, chi = form.coef_pair
    if clo is chi:
        cm, cr = clo, np.zeros_like(clo)
    else:
        cm, cr = midrad(clo, chi)
    br = form.lin[1]
    c = lambda x: np.ascontiguousarray(x, dtype=np.float64)     # noqa: E731
    return CompiledQuadratic(
        n, c(form.pj).astype(np.int64), c(form.pk).astype(np.int64), c(form.hess[0]), c(hs), hp,
        c(form.lin[0].ravel()), c(np.zeros(form.lin[0].size) if br is None else br.ravel()), br is None,
        c(form.lin_t[0]), c(ls), lp, c(form.const[0]), c(form.const[1]),
        c(cm), clo is chi, c(np.abs(cm)), c(cr), c(np.abs(cm) + cr),
        g_n, 1 + 2 * rounding.higham_gamma(2 * n + 4), 4 * n * TINY,
        g_q, 1 + 2 * rounding.higham_gamma(2 * nm + 4), 4 * nm * TINY)


@_jit
def mr_radius(s, f, t):
    # matmul_mr's radius from its float sum s of nonnegative terms
    return up_nonneg(up_nonneg(s * f) + t)

@_jit
def midrad_of(lo, hi):
    # linalg.midrad of one interval
    m = 0.5 * lo + 0.5 * hi
    return m, fmax(up_finite(hi - m), up_finite(m - lo))

@_jit
def enclose(c, r):
    # linalg.enclose_midrad of one entry
    lo = down_finite(c - r)
    hi = up_finite(c + r)
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return ninf, inf
    return lo, hi

@functools.partial(_jit, nogil=True)
def qk_centre_kernel(xlo, xhi, pj, pk, g_q, c, ac, ok, dlo, dhi, mm, amm, mr, ml):
    # c = mid X (0 where not finite), |c|, D = X - c, the monomials at c plus over D as midpoint
    # mm, |mm|, radius mr, and ml = mr + (γ_q |mm| + TINY) (q's bound for exact coefficients)
    N, n = xlo.shape
    for i in range(N):
        good = True
        for j in range(n):
            c[i, j] = midpoint(xlo[i, j], xhi[i, j])
            if not np.isfinite(c[i, j]):
                good = False
        ok[i] = good
        for j in range(n):
            if not good:
                c[i, j] = 0.0
            ac[i, j] = abs(c[i, j])
            dlo[i, j], dhi[i, j] = sub(xlo[i, j], xhi[i, j], c[i, j], c[i, j])
        for r in range(len(pj)):
            a = pj[r]
            b = pk[r]
            if a == b:
                l1, h1 = sqr(c[i, a], c[i, a])
                l2, h2 = sqr(dlo[i, a], dhi[i, a])
            else:
                l1, h1 = mul(c[i, a], c[i, a], c[i, b], c[i, b])
                l2, h2 = mul(dlo[i, a], dhi[i, a], dlo[i, b], dhi[i, b])
            lo, hi = add(l1, h1, l2, h2)
            mm[i, r], mr[i, r] = midrad_of(lo, hi)
            amm[i, r] = abs(mm[i, r])
            ml[i, r] = mr[i, r] + (g_q * amm[i, r] + TINY)

@functools.partial(_jit, nogil=True)
def qk_residual_kernel(pJ, sJ, hess_point, lin_m, lin_r, lin_exact, pq, sq, sq2, sq3, coef_point, pl, sl,
                       lt_point, const_lo, const_hi, g_n, f_n, t_n, g_q, f_q, t_q, ok, jm, jr, wj, rm, wr):
    # J(c) ⊆ jm ± jr (QuadraticForm.jacobian_mr, the identity where not finite) and wj = jr +
    # (γ|jm| + TINY); r = B c + a + q(c) + q(D) as midpoint rm and wr = rr + (γ|rm| + TINY)
    N, neq, n = jm.shape
    for i in range(N):
        good = ok[i]
        for e in range(neq):
            for j in range(n):
                k = e * n + j
                s = sJ[i, k] * g_n if hess_point else sJ[i, k]
                R = mr_radius(s, f_n, t_n)
                m = lin_m[k] + pJ[i, k]
                r = R + abs(m) * _ULP
                if not lin_exact:
                    r = r + lin_r[k]
                r = up_nonneg(r)
                jm[i, e, j] = m
                jr[i, e, j] = r
                if not (np.isfinite(m) and np.isfinite(r)):
                    good = False
        ok[i] = good
        for e in range(neq):
            for j in range(n):
                if not good:
                    jm[i, e, j] = 1.0 if e == j else 0.0
                wj[i, e, j] = jr[i, e, j] + (g_n * abs(jm[i, e, j]) + TINY)
        for e in range(neq):
            s = sq[i, e] if coef_point else (sq[i, e] + sq2[i, e]) + sq3[i, e] * g_q
            qlo, qhi = enclose(pq[i, e], mr_radius(s, f_q, t_q))
            s = sl[i, e] * g_n if lt_point else sl[i, e]
            llo, lhi = enclose(pl[i, e], mr_radius(s, f_n, t_n))
            llo, lhi = add(llo, lhi, const_lo[e], const_hi[e])
            rlo, rhi = add(llo, lhi, qlo, qhi)
            rm[i, e], rr = midrad_of(rlo, rhi)
            wr[i, e] = rr + (g_n * abs(rm[i, e]) + TINY)

@functools.partial(_jit, nogil=True)
def qk_preconditioner_kernel(Y, ok, aY):
    # ok where Y is finite; Y := 0 elsewhere; aY = |Y|
    N, n, _ = Y.shape
    for i in range(N):
        good = ok[i]
        for a in range(n):
            for b in range(n):
                if not np.isfinite(Y[i, a, b]):
                    good = False
        ok[i] = good
        for a in range(n):
            for b in range(n):
                if not good:
                    Y[i, a, b] = 0.0
                aY[i, a, b] = abs(Y[i, a, b])

@functools.partial(_jit, nogil=True)
def qk_residual_matrix_kernel(P, sP, f_n, t_n, dlo, dhi, em, er, aem, dm, dr, adm, bpr):
    # I - Y J(c) ⊆ em ± er; D as midpoint dm, radius dr, |dm| and |dm| + dr
    N, n, _ = P.shape
    for i in range(N):
        for a in range(n):
            for b in range(n):
                R = mr_radius(sP[i, a, b], f_n, t_n)
                e = (1.0 if a == b else 0.0) - P[i, a, b]
                em[i, a, b] = e
                er[i, a, b] = up_nonneg(R + abs(e) * _ULP)
                aem[i, a, b] = abs(e)
        for j in range(n):
            dm[i, j], dr[i, j] = midrad_of(dlo[i, j], dhi[i, j])
            adm[i, j] = abs(dm[i, j])
            bpr[i, j] = adm[i, j] + dr[i, j]

@functools.partial(_jit, nogil=True)
def qk_finish_kernel(xlo, xhi, c, ok, pg, s1, s2, s3, pt, st, g_n, f_n, t_n, nlo, nhi):
    # X ∩ (c + (I - Y J) D - Y r), X itself where something is not finite
    N, n = xlo.shape
    zlo = np.empty(n)
    zhi = np.empty(n)
    for i in range(N):
        good = ok[i]
        for a in range(n):
            glo, ghi = enclose(pg[i, a], mr_radius((s1[i, a] + s2[i, a]) + s3[i, a] * g_n, f_n, t_n))
            tlo, thi = enclose(pt[i, a], mr_radius(st[i, a], f_n, t_n))
            zlo[a], zhi[a] = sub(glo, ghi, tlo, thi)
            if not (np.isfinite(zlo[a]) and np.isfinite(zhi[a])):
                good = False
        for a in range(n):
            if good:
                slo, shi = add(c[i, a], c[i, a], zlo[a], zhi[a])
                nlo[i, a], nhi[i, a] = intersect(slo, shi, xlo[i, a], xhi[i, a])
            else:
                nlo[i, a], nhi[i, a] = xlo[i, a], xhi[i, a]


def quadratic_krawczyk_step(enc: CompiledQuadratic, xlo: np.ndarray, xhi: np.ndarray):
    """The contracted boxes of :meth:`CtcQuadraticKrawczyk._step
    <intervalcdpr.contractors.CtcQuadraticKrawczyk>` for a batch ``(xlo, xhi)`` (N, n) of the system
    whose quadratic form ``enc`` encodes, bit for bit: every zero of the system in a box stays in
    its result, a box whose step is not finite is returned unchanged. The float products are the
    numpy step's (the same BLAS calls on arrays of the same shapes and layout) and so is ``Y``
    (LAPACK); the elementwise work between them runs in the kernels above."""
    from .linalg import inv_or_nan

    xlo = np.ascontiguousarray(xlo, dtype=np.float64)
    xhi = np.ascontiguousarray(xhi, dtype=np.float64)
    N, n = xlo.shape
    nm = len(enc.pj)
    neq = len(enc.const_lo)
    e = np.empty
    c, ac, dlo, dhi = e((N, n)), e((N, n)), e((N, n)), e((N, n))
    ok = np.empty(N, dtype=np.bool_)
    mm, amm, mr, ml = e((N, nm)), e((N, nm)), e((N, nm)), e((N, nm))
    qk_centre_kernel(xlo, xhi, enc.pj, enc.pk, enc.g_q, c, ac, ok, dlo, dhi, mm, amm, mr, ml)
    with np.errstate(all="ignore"):
        pJ = c @ enc.hess_m
        sJ = ac @ enc.hess_s
        pq = mm @ enc.coef_m
        if enc.coef_point:
            sq = sq2 = sq3 = ml @ enc.coef_abs
        else:
            sq, sq2, sq3 = amm @ enc.coef_r, mr @ enc.coef_abs_r, amm @ enc.coef_abs
        pl = c @ enc.lt_m
        sl = ac @ enc.lt_s
    jm, jr, wj = e((N, neq, n)), e((N, neq, n)), e((N, neq, n))
    rm, wr = e((N, neq)), e((N, neq))
    qk_residual_kernel(pJ, sJ, enc.hess_point, enc.lin_m, enc.lin_r, enc.lin_exact, pq, sq, sq2, sq3,
                       enc.coef_point, pl, sl, enc.lt_point, enc.const_lo, enc.const_hi, enc.g_n, enc.f_n,
                       enc.t_n, enc.g_q, enc.f_q, enc.t_q, ok, jm, jr, wj, rm, wr)
    with np.errstate(all="ignore"):
        Y = inv_or_nan(jm)
    Y = np.ascontiguousarray(Y)
    aY = e((N, n, n))
    qk_preconditioner_kernel(Y, ok, aY)
    with np.errstate(all="ignore"):
        pt = Y @ rm[..., None]
        st = aY @ wr[..., None]
        P = Y @ jm
        sP = aY @ wj
    em, er, aem = e((N, n, n)), e((N, n, n)), e((N, n, n))
    dm, dr, adm, bpr = e((N, n)), e((N, n)), e((N, n)), e((N, n))
    qk_residual_matrix_kernel(P, sP, enc.f_n, enc.t_n, dlo, dhi, em, er, aem, dm, dr, adm, bpr)
    with np.errstate(all="ignore"):
        pg = em @ dm[..., None]
        s1 = aem @ dr[..., None]
        s2 = er @ bpr[..., None]
        s3 = aem @ adm[..., None]
    nlo, nhi = e((N, n)), e((N, n))
    qk_finish_kernel(xlo, xhi, c, ok, pg[..., 0], s1[..., 0], s2[..., 0], s3[..., 0], pt[..., 0], st[..., 0],
                     enc.g_n, enc.f_n, enc.t_n, nlo, nhi)
    return nlo, nhi
