"""Interval linear algebra on batches: products, regularity, verified linear solves.

Matrices are pairs ``(lo, hi)`` of float64 arrays of shape ``(..., n, m)``;
vectors have shape ``(..., n)``. Leading (batch) dimensions broadcast as in
numpy, so a batch of ``N`` Jacobians of a square system is ``(N, n, n)`` and
the matching boxes are ``(N, n)``. Loops run only over the inner (contracted)
dimension, never over the batch, and every rounded operation goes through the
interval kernels of :mod:`intervalcdpr.interval` (or, for a float times an
interval, through :mod:`intervalcdpr.rounding` directly), so each result is
an outward-rounded enclosure::

    matmul:        { A B : A ∈ [A], B ∈ [B] }          ⊆ [lo, hi]
    matmul_point:  { P B : B ∈ [B] }  (P a float matrix) ⊆ [lo, hi]
    solve:         { x : A x = b, A ∈ [A], b ∈ [b] }   ⊆ [xlo, xhi]  where ok

The float accumulations (midpoint solution, residual refinement) are also
written as loops over the inner dimension in a fixed order, so a batched call
gives bit-for-bit the same result as one call per item.

References: R. Krawczyk, *Newton-Algorithmen zur Bestimmung von Nullstellen
mit Fehlerschranken*, Computing 4 (1969); S. M. Rump, *Solving algebraic
problems with high accuracy*, in *A New Approach to Scientific Computation*
(1983) (the interior-inclusion test and its regularity corollary); A. Neumaier, *Interval
Methods for Systems of Equations* (1990), §4.1; INTLAB ``verifylss``.
See PROBLEMS.md §1.5 and §2.5.
"""
from __future__ import annotations

import numpy as np

from .rounding import TINY, down, down_finite, higham_gamma, up, up_finite, up_nonneg
from .errors import InputError
from .interval import add, is_interior, mag, mid, mul, sub

__all__ = [
    "matmul", "matmul_point", "inv_mid", "certify_regular", "solve", "norm_inf_upper",
    "COND_MAX",
]

_INF = np.inf
#: Midpoint matrices whose estimated ∞-norm condition number exceeds this are
#: reported as not invertible by :func:`inv_mid`.
COND_MAX = 1e14

_Pair = tuple[np.ndarray, np.ndarray]


def _arr(x) -> np.ndarray:
    return np.asarray(x, dtype=np.float64)


# --------------------------------------------------------------------------
# shapes
# --------------------------------------------------------------------------

def _prepare(a_ndim: int, b_shape: tuple, vector: bool | None) -> tuple[bool, bool]:
    """Decide (a is a row vector, b is a (stack of) column vector(s))."""
    if a_ndim == 0 or len(b_shape) == 0:
        raise ValueError("matmul: 0-d operands have no matrix dimensions (use * for scalars)")
    a_row = a_ndim == 1
    if vector is None:
        b_vec = len(b_shape) == 1 or (a_ndim >= 3 and len(b_shape) == a_ndim - 1)
    else:
        b_vec = bool(vector)
    return a_row, b_vec


def _as_matrices(alo, ahi, blo, bhi, vector):
    a_row, b_vec = _prepare(np.ndim(alo), np.shape(blo), vector)
    if a_row:
        alo, ahi = alo[None, :], ahi[None, :]
    if b_vec:
        blo, bhi = blo[..., :, None], bhi[..., :, None]
    if alo.shape[-1] != blo.shape[-2]:
        raise ValueError(
            f"matmul: inner dimensions differ ({alo.shape[-1]} and {blo.shape[-2]}); "
            f"operand shapes {alo.shape} and {blo.shape}"
        )
    return alo, ahi, blo, bhi, a_row, b_vec


def _unshape(lo, hi, a_row: bool, b_vec: bool):
    if b_vec:
        lo, hi = lo[..., 0], hi[..., 0]          # (..., n, 1) -> (..., n)
    if a_row and b_vec:
        lo, hi = lo[..., 0], hi[..., 0]          # (1,) -> ()
    elif a_row:
        lo, hi = lo[..., 0, :], hi[..., 0, :]    # (..., 1, m) -> (..., m)
    return lo, hi


def _result_shape(a_shape, b_shape):
    batch = np.broadcast_shapes(a_shape[:-2], b_shape[:-2])
    return batch + (a_shape[-2], b_shape[-1])


# --------------------------------------------------------------------------
# products
# --------------------------------------------------------------------------

def _mul_point(p, blo, bhi, b_inf: bool = True, b_empty: bool = True):
    """``{p * b : b ∈ B}`` for finite floats ``p`` (two products instead of four).

    ``b_inf`` / ``b_empty`` may be passed False when the caller knows that
    ``B`` has no infinite end / no empty entry, to skip those fix-ups.
    """
    with np.errstate(invalid="ignore", over="ignore", under="ignore"):
        x = p * blo
        y = p * bhi
    if b_inf:
        x = np.where(np.isnan(x), 0.0, x)  # 0 * inf = 0 (0 times any real)
        y = np.where(np.isnan(y), 0.0, y)
    pos = p >= 0  # p * B = [p*lo, p*hi] for p >= 0, [p*hi, p*lo] for p < 0
    lo, hi = np.where(pos, x, y), np.where(pos, y, x)
    lo_zero, hi_zero = lo == 0, hi == 0
    out_lo, out_hi = down(lo), up(hi)
    if lo_zero.any() or hi_zero.any():
        # A zero is not widened when it is exact (p == 0 or the selected end is 0)
        # or when its sign bounds the exact (underflowed) product: +0 from below,
        # -0 from above (IEEE keeps the sign of a product that underflows).
        pz = p == 0
        keep_lo = lo_zero & (pz | (np.where(pos, blo, bhi) == 0) | ~np.signbit(lo))
        keep_hi = hi_zero & (pz | (np.where(pos, bhi, blo) == 0) | np.signbit(hi))
        out_lo = np.where(keep_lo, 0.0, out_lo)
        out_hi = np.where(keep_hi, 0.0, out_hi)
    if b_empty:
        emp = blo > bhi
        if emp.any():
            out_lo, out_hi = np.where(emp, _INF, out_lo), np.where(emp, -_INF, out_hi)
    return out_lo, out_hi


def _contract(term, k: int, shape):
    """Outward-rounded ``sum_j term(j)`` over the inner dimension (``0`` if ``k == 0``)."""
    if k == 0:
        return np.zeros(shape), np.zeros(shape)
    lo, hi = term(0)
    for j in range(1, k):
        tlo, thi = term(j)
        lo, hi = add(lo, hi, tlo, thi)
    if lo.shape != shape:
        lo, hi = np.broadcast_to(lo, shape).copy(), np.broadcast_to(hi, shape).copy()
    return lo, hi


def matmul(alo, ahi, blo, bhi, *, vector: bool | None = None) -> _Pair:
    """Interval matrix product ``[A] [B]``.

    Shapes follow ``numpy.matmul`` with one addition for batches of vectors:
    ``(..., n, k) @ (..., k, m) -> (..., n, m)``; ``(..., n, k) @ (..., k) ->
    (..., n)`` when the right operand is 1-d or has exactly one dimension
    fewer than the left one (a batch of vectors); a 1-d left operand is a row
    vector. ``vector=True/False`` overrides that rule, e.g. for a batch of
    matrices times one shared matrix, ``matmul(A, B2d, vector=False)``.

    Contract: the result contains ``A B`` for every real ``A ∈ [A]`` and
    ``B ∈ [B]`` (entrywise sums of outward-rounded products, accumulated in
    order ``j = 0 .. k-1``). Entries computed from an empty entry are empty.

    >>> import numpy as np
    >>> lo, hi = matmul(np.array([[1., 2.]]), np.array([[1., 3.]]), np.array([1., -1.]), np.array([1., 1.]))
    >>> float(lo[0]) <= -2.0 and float(hi[0]) >= 4.0
    True
    """
    alo, ahi, blo, bhi = _arr(alo), _arr(ahi), _arr(blo), _arr(bhi)
    if alo.shape != ahi.shape or blo.shape != bhi.shape:
        raise ValueError("matmul: lo and hi of an operand must have the same shape")
    alo, ahi, blo, bhi, a_row, b_vec = _as_matrices(alo, ahi, blo, bhi, vector)
    k = alo.shape[-1]

    def term(j):
        return mul(alo[..., :, j, None], ahi[..., :, j, None], blo[..., None, j, :], bhi[..., None, j, :])

    lo, hi = _contract(term, k, _result_shape(alo.shape, blo.shape))
    return _unshape(lo, hi, a_row, b_vec)


def matmul_point(a, blo, bhi, *, vector: bool | None = None) -> _Pair:
    """Product ``P [B]`` of a float matrix ``P`` (taken as exact) and an interval matrix or vector.

    Same shapes and contract as :func:`matmul` with ``[A] = [P, P]``: the
    result contains ``P B`` for every ``B ∈ [B]``. Each entry product costs
    two float products instead of four (the sign of ``P_ij`` picks the
    endpoints). This is the product used with the float preconditioner
    ``C ≈ mid([A])^-1`` of the Krawczyk operator. ``P`` must be finite
    (``ValueError`` otherwise).
    """
    a, blo, bhi = _arr(a), _arr(blo), _arr(bhi)
    if blo.shape != bhi.shape:
        raise ValueError("matmul_point: lo and hi must have the same shape")
    if not np.isfinite(a).all():
        raise ValueError("matmul_point: the point matrix must be finite")
    a, _, blo, bhi, a_row, b_vec = _as_matrices(a, a, blo, bhi, vector)
    k = a.shape[-1]

    b_inf = bool(np.isinf(blo).any() or np.isinf(bhi).any())
    b_empty = bool((blo > bhi).any())

    def term(j):
        return _mul_point(a[..., :, j, None], blo[..., None, j, :], bhi[..., None, j, :], b_inf, b_empty)

    lo, hi = _contract(term, k, _result_shape(a.shape, blo.shape))
    return _unshape(lo, hi, a_row, b_vec)


def _interval_times_point_vector(alo, ahi, x):
    """``[A] x`` for a batch of float vectors ``x`` (..., k): contains ``A x`` for all ``A ∈ [A]``."""
    k = alo.shape[-1]
    shape = np.broadcast_shapes(alo.shape[:-1], x.shape[:-1] + (1,))

    a_inf = bool(np.isinf(alo).any() or np.isinf(ahi).any())
    a_empty = bool((alo > ahi).any())

    def term(j):
        return _mul_point(x[..., None, j], alo[..., :, j], ahi[..., :, j], a_inf, a_empty)

    return _contract(term, k, shape)


def _float_matvec(m, v):
    """Float ``m @ v`` for batches, accumulated in a fixed order (batch-independent rounding)."""
    k = m.shape[-1]
    with np.errstate(invalid="ignore", over="ignore"):
        acc = m[..., :, 0] * v[..., None, 0]
        for j in range(1, k):
            acc = acc + m[..., :, j] * v[..., None, j]
    return acc


# --------------------------------------------------------------------------
# norms, midpoint inverse, regularity
# --------------------------------------------------------------------------

def norm_inf_upper(lo, hi) -> np.ndarray:
    """Upper bound of ``max_{A ∈ [A]} ‖A‖_∞`` for interval matrices ``(..., n, m)`` -> ``(...)``.

    Computed as the largest row sum of ``mag([A])`` (``|a_ij| ≤ mag`` for
    every ``A ∈ [A]``), with upward rounding. ``NaN`` where an entry is empty,
    ``0`` for matrices with no columns.
    """
    m = mag(lo, hi)
    k = m.shape[-1]

    def term(j):
        c = m[..., j]
        return c, c

    _, rows = _contract(term, k, m.shape[:-1])
    if rows.shape[-1] == 0:
        return np.zeros(rows.shape[:-1])
    # max propagates NaN, so an empty entry gives NaN (never a spurious bound).
    return np.max(rows, axis=-1)


def inv_or_nan(m: np.ndarray) -> np.ndarray:
    """Inverses of a batch of float matrices, NaN for those LAPACK finds singular."""
    try:
        return np.linalg.inv(m)
    except np.linalg.LinAlgError:
        n = m.shape[-1]
        flat = m.reshape((-1, n, n))
        c = np.empty_like(flat)
        for i in range(flat.shape[0]):
            try:
                c[i] = np.linalg.inv(flat[i])
            except np.linalg.LinAlgError:
                c[i] = np.nan
        return c.reshape(m.shape)


def inv_mid(alo, ahi) -> tuple[np.ndarray, np.ndarray]:
    """Float inverses ``C ≈ mid([A])^-1`` of a batch of square interval matrices.

    Returns ``(C, ok)`` with ``C`` of shape ``(..., n, n)`` and ``ok`` of shape
    ``(...)``. ``ok`` is False where the midpoint matrix is non-finite (empty
    or unbounded entries), singular, or ill-conditioned — estimated condition
    ``‖M‖_∞ ‖C‖_∞ >`` :data:`COND_MAX` (1e14) — or where ``C`` is not finite;
    there ``C`` is the identity. Never raises for numerical reasons.

    ``C`` is only a heuristic approximation: nothing about it is proven, and
    every rigorous use (:func:`certify_regular`, :func:`solve`) is valid for
    any float matrix ``C``.
    """
    alo, ahi = _arr(alo), _arr(ahi)
    if alo.ndim < 2 or alo.shape[-1] != alo.shape[-2]:
        raise ValueError(f"inv_mid: expected square matrices (..., n, n), got shape {alo.shape}")
    n = alo.shape[-1]
    m = mid(alo, ahi)
    eye = np.eye(n)
    finite = np.isfinite(m).all(axis=(-2, -1))
    m = np.where(finite[..., None, None], m, eye)
    with np.errstate(all="ignore"):
        try:
            c = np.linalg.inv(m)
        except np.linalg.LinAlgError:
            # an exactly singular midpoint makes the batched inverse raise for the whole
            # batch: replace those by the identity (marked not ok below) and invert again
            singular = np.linalg.det(m) == 0
            finite = finite & ~singular
            m = np.where(singular[..., None, None], eye, m)
            c = inv_or_nan(m)
        good = finite & np.isfinite(c).all(axis=(-2, -1))
        norm_m = np.max(np.sum(np.abs(m), axis=-1), axis=-1) if n else np.zeros(m.shape[:-2])
        norm_c = np.max(np.sum(np.abs(np.where(good[..., None, None], c, 0.0)), axis=-1), axis=-1) if n else norm_m
        good = good & (norm_m * norm_c <= COND_MAX)
    c = np.where(good[..., None, None], c, eye)
    return c, good


def _residual_matrix(c, alo, ahi) -> _Pair:
    """Enclosure of ``{I - C A : A ∈ [A]}``."""
    n = alo.shape[-1]
    plo, phi = matmul_point(c, alo, ahi, vector=False)
    eye = np.broadcast_to(np.eye(n), plo.shape)
    return sub(eye, eye, plo, phi)


def certify_regular(alo, ahi) -> np.ndarray:
    """Regularity certificate for a batch of square interval matrices ``(..., n, n)`` -> ``(...)``.

    True only if every real matrix ``A ∈ [A]`` is nonsingular. Proof: with
    ``C`` the float midpoint inverse from :func:`inv_mid` (any float matrix
    would do), an outward-rounded enclosure ``[R] ⊇ {I - C A : A ∈ [A]}`` is
    computed and True is returned where ``‖ |[R]| ‖_∞ < 1``, bounded above by
    :func:`norm_inf_upper`. Then ``‖I - C A‖_∞ < 1``, so ``C A`` is
    nonsingular, hence so is ``A``, for every ``A ∈ [A]``.

    False means "not certified", not "singular": the test is only sufficient
    (it fails e.g. for wide matrices with ``ρ(|C| rad[A]) ≥ 1``; Rohn's
    vertex tests would decide more). Matrices with an empty entry give False.
    """
    alo, ahi = _arr(alo), _arr(ahi)
    c, _ = inv_mid(alo, ahi)
    rlo, rhi = _residual_matrix(c, alo, ahi)
    with np.errstate(invalid="ignore"):
        return norm_inf_upper(rlo, rhi) < 1.0


# --------------------------------------------------------------------------
# verified linear solve
# --------------------------------------------------------------------------

#: ε-inflation used by :func:`solve`: the box ``Z`` is widened to
#: ``[lo - e, hi + e]`` with ``e = _INFL_REL * (hi - lo) + _INFL_ABS`` before each
#: Krawczyk step (10 % of the radius on each side, as in INTLAB and ibex's
#: δ = 1.1, plus a tiny absolute term so that a point ``Z`` can be inflated).
_INFL_REL = 0.05
_INFL_ABS = 1e-300


def solve(alo, ahi, blo, bhi, max_iter: int = 20, kernel=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Verified enclosure of the solution set of interval linear systems ``[A] x = [b]``.

    ``[A]`` has shape ``(..., n, n)`` and ``[b]`` shape ``(..., n)``; batch
    dimensions broadcast. Returns ``(xlo, xhi, ok)`` with ``x*`` of shape
    ``(..., n)`` and ``ok`` of shape ``(...)``.

    **What is proven where ``ok`` is True**: every real matrix ``A ∈ [A]`` is
    nonsingular, and for every ``A ∈ [A]`` and ``b ∈ [b]`` the unique solution
    of ``A x = b`` lies in ``[xlo, xhi]``, i.e.

        { x : A x = b, A ∈ [A], b ∈ [b] }  ⊆  [xlo, xhi].

    The box is an enclosure, not the interval hull of the solution set (the
    overestimation grows with ``cond`` and the radius of ``[A]``). Where ``ok``
    is False nothing is claimed (the matrix set may or may not contain a
    singular matrix) and the output is the entire line ``[-inf, inf]``.
    Inputs with an empty entry give ok False.

    Method (Krawczyk 1969, Rump 1983; the role of INTLAB's ``verifylss``):
    ``C`` = float inverse of ``mid([A])`` (:func:`inv_mid`), ``x~ = C mid([b])``
    plus one float residual-correction step, ``[z] ⊇ C([b] - [A] x~)`` and
    ``[R] ⊇ I - C [A]`` outward rounded. From ``Z = [z]`` iterate up to
    ``max_iter`` times: ``Ẑ`` = ε-inflation of ``Z``, ``Z ← [z] + [R] Ẑ``;
    stop when ``Z ⊂ int(Ẑ)``. By Rump's theorem this strict inclusion of the
    interval evaluation implies that ``C`` and every ``A ∈ [A]`` are
    nonsingular, and by Brouwer's fixed-point theorem applied to
    ``z ↦ C(b - A x~) + (I - C A) z`` that ``A^-1 b - x~ ∈ Z``; the result is
    ``x~ + Z`` rounded outward. Only boxes ``Ẑ`` with finite ends are accepted
    (the theorem needs a compact box). ``C`` and ``x~`` are heuristics: the
    proof holds for any float ``C`` and ``x~``.

    Parameters
    ----------
    max_iter:
        Krawczyk steps before giving up (default 20). Well-conditioned systems
        pass in one or two; raising it helps only when ``ρ(|[R]|)`` is close
        to 1. A failing item costs ``max_iter`` steps.
    kernel:
        What runs everything after the float preconditioner ``C`` (which LAPACK
        computes either way): None (default) batched numpy operations, or a
        function with the contract of :func:`intervalcdpr.compiled.solve_linear`
        (the numba kernel: one system at a time, the same floats in the same
        order, so the same ``(xlo, xhi, ok)`` bit for bit; it pays on many
        small systems, where the numpy loop makes hundreds of numpy calls per
        batch), called as ``kernel(alo, ahi, blo, bhi, C, max_iter, rel, abs)``
        on the flattened batch with this function's ε-inflation. Passed in,
        not imported here: :mod:`intervalcdpr.compiled` reads the tapes of
        :mod:`intervalcdpr.expr`, which builds on this module.

    >>> import numpy as np
    >>> A = np.array([[4.0, 1.0], [1.0, 3.0]])
    >>> xlo, xhi, ok = solve(A - 0.01, A + 0.01, np.array([1.0, 2.0]), np.array([1.0, 2.0]))
    >>> bool(ok), bool(xlo[0] <= 1 / 11 <= xhi[0]), bool(xlo[1] <= 7 / 11 <= xhi[1])
    (True, True, True)
    >>> bool(solve(np.array([[1.0, 1.0], [1.0, 0.5]]), np.array([[1.0, 1.0], [1.0, 1.5]]),
    ...            np.ones(2), np.ones(2))[2])  # contains a singular matrix
    False
    """
    if kernel is not None and not callable(kernel):
        raise InputError(f"solve.kernel: expected None or a solve kernel (intervalcdpr.compiled.solve_linear), "
                         f"got {kernel!r}")
    alo, ahi, blo, bhi = _arr(alo), _arr(ahi), _arr(blo), _arr(bhi)
    if alo.shape != ahi.shape or blo.shape != bhi.shape:
        raise ValueError("solve: lo and hi of an operand must have the same shape")
    if alo.ndim < 2 or alo.shape[-1] != alo.shape[-2]:
        raise ValueError(f"solve: expected square matrices (..., n, n), got shape {alo.shape}")
    n = alo.shape[-1]
    if blo.ndim < 1 or blo.shape[-1] != n:
        raise ValueError(f"solve: right-hand side must have shape (..., {n}), got {blo.shape}")
    batch = np.broadcast_shapes(alo.shape[:-2], blo.shape[:-1])
    nb = int(np.prod(batch, dtype=np.int64))     # not reshape(-1, ...): ambiguous for n == 0
    alo = np.broadcast_to(alo, batch + (n, n)).reshape((nb, n, n))
    ahi = np.broadcast_to(ahi, batch + (n, n)).reshape((nb, n, n))
    blo = np.broadcast_to(blo, batch + (n,)).reshape((nb, n))
    bhi = np.broadcast_to(bhi, batch + (n,)).reshape((nb, n))
    xlo = np.full((nb, n), -_INF)
    xhi = np.full((nb, n), _INF)
    ok = np.zeros(nb, dtype=bool)
    if n == 0:
        return xlo.reshape(batch + (0,)), xhi.reshape(batch + (0,)), np.ones(batch, dtype=bool)

    c, _ = inv_mid(alo, ahi)
    if kernel is not None:
        xlo, xhi, ok = kernel(alo, ahi, blo, bhi, c, max_iter, _INFL_REL, _INFL_ABS)
        return xlo.reshape(batch + (n,)), xhi.reshape(batch + (n,)), ok.reshape(batch)
    valid = ~((alo > ahi).any(axis=(-2, -1)) | (blo > bhi).any(axis=-1))
    am, bm = mid(alo, ahi), mid(blo, bhi)
    with np.errstate(all="ignore"):
        xt = _float_matvec(c, bm)
        r = bm - _float_matvec(am, xt)
        xt2 = xt + _float_matvec(c, r)
    xt = np.where(np.isfinite(xt2).all(axis=-1, keepdims=True), xt2, xt)
    # x~ is any float vector: replace a non-finite one by 0 (still sound).
    xt = np.where(np.isfinite(xt).all(axis=-1, keepdims=True), xt, 0.0)

    # [z] ⊇ C([b] - [A] x~),  [R] ⊇ I - C[A]
    plo, phi = _interval_times_point_vector(alo, ahi, xt)
    rlo, rhi = sub(blo, bhi, plo, phi)
    zlo0, zhi0 = matmul_point(c, rlo, rhi, vector=True)
    Rlo, Rhi = _residual_matrix(c, alo, ahi)

    act = np.flatnonzero(valid & np.isfinite(zlo0).all(axis=-1) & np.isfinite(zhi0).all(axis=-1))
    zlo, zhi = zlo0[act], zhi0[act]
    for _ in range(int(max_iter)):
        if act.size == 0:
            break
        with np.errstate(invalid="ignore", over="ignore"):
            e = (_INFL_REL * zhi - _INFL_REL * zlo) + _INFL_ABS  # no overflow of hi - lo
            ilo, ihi = zlo - e, zhi + e
        klo, khi = matmul(Rlo[act], Rhi[act], ilo, ihi, vector=True)
        klo, khi = add(zlo0[act], zhi0[act], klo, khi)
        # Rump's theorem needs a compact box: infinite ends never certify.
        finite = (np.isfinite(ilo) & np.isfinite(ihi) & np.isfinite(klo) & np.isfinite(khi)).all(axis=-1)
        inside = finite & is_interior(klo, khi, ilo, ihi).all(axis=-1) & ~(klo > khi).any(axis=-1)
        if inside.any():
            done = act[inside]
            ok[done] = True
            xlo[done], xhi[done] = add(xt[done], xt[done], klo[inside], khi[inside])
        keep = ~inside & np.isfinite(klo).all(axis=-1) & np.isfinite(khi).all(axis=-1)
        act, zlo, zhi = act[keep], klo[keep], khi[keep]
    return xlo.reshape(batch + (n,)), xhi.reshape(batch + (n,)), ok.reshape(batch)


# --------------------------------------------------------------------------
# inertia of symmetric interval matrices
# --------------------------------------------------------------------------

__all__ += ["certify_inertia", "matmul_midrad", "matmul_mr", "midrad", "enclose_midrad", "inv_or_nan"]


def _eigh_batch(m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Float eigenvectors of a batch of finite symmetric float matrices (a heuristic).

    Returns ``(V, ok)``; where LAPACK fails, ``V`` is the identity and ``ok``
    is False. Nothing about ``V`` is assumed by the proofs that use it.
    """
    n = m.shape[-1]
    eye = np.eye(n)
    try:
        _, v = np.linalg.eigh(m)
        ok = np.isfinite(v).all(axis=(-2, -1))
    except np.linalg.LinAlgError:
        flat = m.reshape((-1, n, n))
        v = np.empty_like(flat)
        okf = np.ones(flat.shape[0], dtype=bool)
        for i in range(flat.shape[0]):
            try:
                v[i] = np.linalg.eigh(flat[i])[1]
            except np.linalg.LinAlgError:
                v[i], okf[i] = eye, False
        v, ok = v.reshape(m.shape), okf.reshape(m.shape[:-2]) & np.isfinite(v.reshape(m.shape)).all(axis=(-2, -1))
    v = np.where(ok[..., None, None], v, eye)
    return v, ok


def _offdiag_row_sums_upper(mlo, mhi) -> np.ndarray:
    """Upper bounds of ``sum_{j != i} max |M_ij|`` over the interval matrix, one per row (upward rounded)."""
    n = mlo.shape[-1]
    a = mag(mlo, mhi)
    a = np.where(np.eye(n, dtype=bool), 0.0, a)

    def term(j):
        c = a[..., j]
        return c, c

    _, rows = _contract(term, n, a.shape[:-1])
    return rows


def certify_inertia(alo, ahi):
    """Certified inertia of symmetric interval matrices: ``(n_pos, n_neg)`` or ``(-1, -1)``.

    ``[A] = [alo, ahi]`` has shape ``(n, n)`` (one matrix: a pair of ints is
    returned) or ``(..., n, n)`` (a batch: a pair of int arrays of shape
    ``(...)``).

    **What is proven** where the result is not ``(-1, -1)``: every *symmetric*
    real matrix ``A`` with ``alo <= A <= ahi`` (entrywise) has exactly
    ``n_pos`` positive and ``n_neg`` negative eigenvalues, ``n_pos + n_neg ==
    n``, hence no zero eigenvalue (every such ``A`` is nonsingular).
    ``(-1, -1)`` means "not proven" (nothing is claimed): the set may contain
    a singular matrix, or be too wide for the test, or have an empty or
    unbounded entry, or contain no symmetric matrix at all. Non-symmetric
    members of ``[A]`` are not considered.

    Method and proof:

    1. ``[S] = [A] ∩ [A]ᵀ`` (entrywise). A symmetric ``A ∈ [A]`` also lies
       in ``[A]ᵀ``, so ``A ∈ [S]``; ``[S]`` is symmetric.
    2. ``V`` = float eigenvectors (``numpy.linalg.eigh``) of the float
       midpoint of ``[S]``. ``V`` is an arbitrary float matrix for the proof:
       it is only required to be nonsingular, which is proven by an
       outward-rounded enclosure ``[E] ⊇ I − VᵀV`` (:func:`matmul_point`) with
       ``‖ |[E]| ‖_∞ < 1`` (upper bound from :func:`norm_inf_upper`): then
       ``VᵀV = I − E`` with ``‖E‖_∞ < 1`` is nonsingular (Neumann series),
       so ``V`` is.
    3. ``[M] ⊇ { VᵀAV : A ∈ [S] }`` by two rigorous point-times-interval
       products (``Vᵀ[S]``, then ``(Vᵀ(Vᵀ[S])ᵀ)ᵀ``), intersected with its
       transpose (``VᵀAV`` is symmetric when ``A`` is).
    4. Gershgorin intervals ``D_i = [lo(M_ii) − R_i, hi(M_ii) + R_i]`` with
       ``R_i`` an upward-rounded upper bound of ``Σ_{j≠i} mag([M_ij])``.
       For every symmetric ``A ∈ [S]``, ``M = VᵀAV`` is real symmetric, so its
       eigenvalues are real, and its true Gershgorin discs (centre ``M_ii``,
       radius ``Σ_{j≠i} |M_ij|``) meet the real line inside ``D_i``.
    5. Merge the ``D_i`` into connected components (here: the ``D_i`` that
       lie in ``(0, ∞)`` and those in ``(−∞, 0)``). Certification requires
       that every component lie strictly on one side of 0, which is the same
       as every ``D_i`` excluding 0 (a connected union of intervals that
       contains 0 contains it in one of them). Let ``P`` (``N``) be the
       indices with ``D_i ⊂ (0, ∞)`` (``⊂ (−∞, 0)``). The union of the true
       discs over ``P`` lies in the right half-plane and the union over
       ``N`` in the left one, so the two unions are disjoint, and by
       Gershgorin's theorem for disjoint unions of discs (continuity of the
       eigenvalues along ``diag(M) + t·offdiag(M)``, ``t ∈ [0, 1]``) they
       contain exactly ``|P|`` and ``|N|`` eigenvalues of ``M``, counted with
       multiplicity; these are real, so ``M`` has ``|P|`` positive and
       ``|N|`` negative eigenvalues and none is 0.
    6. ``M = VᵀAV`` with ``V`` nonsingular is congruent to ``A``; by
       Sylvester's law of inertia ``A`` has the same numbers of positive,
       negative and zero eigenvalues as ``M``.

    The test succeeds when the radius of ``[A]`` (plus rounding) is small
    compared with the smallest eigenvalue magnitude of the midpoint, about
    ``n · rad < min |λ|``; a set that contains a singular symmetric matrix
    is never certified (it would contradict step 5).

    >>> import numpy as np
    >>> A = np.array([[2.0, 1.0], [1.0, -3.0]])
    >>> certify_inertia(A - 0.01, A + 0.01)
    (1, 1)
    >>> S = np.array([[1.0, 1.0], [1.0, 1.0]])            # singular
    >>> certify_inertia(S, S)
    (-1, -1)
    """
    alo, ahi = _arr(alo), _arr(ahi)
    if alo.shape != ahi.shape:
        raise ValueError("certify_inertia: lo and hi must have the same shape")
    if alo.ndim < 2 or alo.shape[-1] != alo.shape[-2]:
        raise ValueError(f"certify_inertia: expected square matrices (..., n, n), got shape {alo.shape}")
    batch = alo.shape[:-2]
    n = alo.shape[-1]
    if n == 0:
        z = np.zeros(batch, dtype=np.int64)
        return (0, 0) if not batch else (z, z.copy())

    # 1. symmetric part of the set
    slo = np.maximum(alo, np.swapaxes(alo, -1, -2))
    shi = np.minimum(ahi, np.swapaxes(ahi, -1, -2))
    valid = (np.isfinite(slo) & np.isfinite(shi) & (slo <= shi)).all(axis=(-2, -1))
    eye = np.eye(n)
    slo = np.where(valid[..., None, None], slo, eye)
    shi = np.where(valid[..., None, None], shi, eye)

    # 2. heuristic congruence V and the proof that V is nonsingular
    m = mid(slo, shi)
    v, ok_v = _eigh_batch(m)
    vt = np.swapaxes(v, -1, -2)
    glo, ghi = matmul_point(vt, v, v, vector=False)
    e = np.broadcast_to(eye, glo.shape)
    elo, ehi = sub(e, e, glo, ghi)
    with np.errstate(invalid="ignore"):
        ok_v = ok_v & (norm_inf_upper(elo, ehi) < 1.0)

    # 3. [M] ⊇ Vᵀ [S] V
    plo, phi = matmul_point(vt, slo, shi, vector=False)                       # Vᵀ[S]
    qlo, qhi = matmul_point(vt, np.swapaxes(plo, -1, -2), np.swapaxes(phi, -1, -2), vector=False)
    mlo, mhi = np.swapaxes(qlo, -1, -2), np.swapaxes(qhi, -1, -2)             # (Vᵀ (Vᵀ[S])ᵀ)ᵀ
    mlo = np.maximum(mlo, np.swapaxes(mlo, -1, -2))
    mhi = np.minimum(mhi, np.swapaxes(mhi, -1, -2))

    # 4.-5. Gershgorin intervals, each strictly on one side of 0
    idx = np.arange(n)
    dlo, dhi = mlo[..., idx, idx], mhi[..., idx, idx]
    r = _offdiag_row_sums_upper(mlo, mhi)
    with np.errstate(invalid="ignore"):
        disc_lo, _ = sub(dlo, dlo, r, r)
        _, disc_hi = add(dhi, dhi, r, r)
        pos = disc_lo > 0
        neg = disc_hi < 0
    ok = valid & ok_v & (mlo <= mhi).all(axis=(-2, -1)) & (pos | neg).all(axis=-1)
    n_pos = np.where(ok, pos.sum(axis=-1), -1).astype(np.int64)
    n_neg = np.where(ok, neg.sum(axis=-1), -1).astype(np.int64)
    if not batch:
        return int(n_pos), int(n_neg)
    return n_pos, n_neg

# --------------------------------------------------------------------------
# midpoint-radius products (float BLAS products with a-priori error bounds)
# --------------------------------------------------------------------------

def midrad(lo, hi) -> _Pair:
    """``(m, r)`` with ``[lo, hi] ⊆ m ± r`` elementwise (m the float midpoint, r rounded up)."""
    with np.errstate(all="ignore"):
        m = 0.5 * lo + 0.5 * hi
        r = np.maximum(up_finite(hi - m), up_finite(m - lo))
    return m, r


def matmul_mr(ma, ra, mb, rb) -> _Pair:
    """``(c, R)``: ``c = fl(ma mb)`` and ``R >= 0`` with ``|A B - c| <= R`` (elementwise) for every
    ``A ∈ ma ± ra``, ``B ∈ mb ± rb``; a radius given as None is zero (a point factor, which saves
    two of the four float products). Shapes as ``numpy.matmul``; non-finite inputs give an
    infinite (or NaN) R.

    Rump's midpoint-radius product (1999): ``A B ∈ ma mb ± (|ma| rb + ra (|mb| + rb))``, and
    ``|fl(ma mb) - ma mb| <= gamma_k |ma| |mb|``. The radius is a nonnegative expression of at
    most ``2k + 4`` rounded operations per term, evaluated in floats and multiplied by
    ``1 + 2 gamma_{2k+4}`` (``exact <= fl / (1 - gamma)`` for sums of nonnegative products),
    plus ``4k`` subnormal units for underflow. The terms ``g |m|`` are floored by one subnormal
    unit, so the bound holds for any input (a radius exactly 0 beside a subnormal midpoint).
    """
    with np.errstate(all="ignore"):
        k = ma.shape[-1]
        g = higham_gamma(k)
        c = ma @ mb
        am, bm = np.abs(ma), np.abs(mb)
        if ra is None and rb is None:
            S = (am @ bm) * g
        elif ra is None:
            # + TINY: g |mb| underflows where mb is subnormal, and rb may be an exact 0 there
            S = am @ (rb + (g * bm + TINY))
        elif rb is None:
            S = (ra + (g * am + TINY)) @ bm
        else:
            S = am @ rb + ra @ (bm + rb) + (am @ bm) * g
        R = up_nonneg(up_nonneg(S * (1 + 2 * higham_gamma(2 * k + 4))) + 4 * k * TINY)
    return c, R


def matmul_midrad(alo, ahi, blo, bhi) -> _Pair:
    """Enclosure of ``{A B : A in [A], B in [B]}`` by midpoint-radius arithmetic (:func:`matmul_mr`)
    with float (BLAS) products and a-priori rounding-error bounds; shapes as ``numpy.matmul``.

    A factor passed as the same array twice (``alo is ahi``) is a point matrix. Non-finite
    inputs give ``[-inf, inf]``. At most a factor 1.5 wider than the endpoint product (Rump),
    usually much less.
    """
    ma, ra = (alo, None) if alo is ahi else midrad(alo, ahi)
    mb, rb = (blo, None) if blo is bhi else midrad(blo, bhi)
    c, R = matmul_mr(ma, ra, mb, rb)
    return enclose_midrad(c, R)


def enclose_midrad(c, R) -> _Pair:
    """``[lo, hi] ⊇ c ± R`` in floats (``[-inf, inf]`` where not finite)."""
    with np.errstate(all="ignore"):
        lo, hi = down_finite(c - R), up_finite(c + R)
        bad = ~(np.isfinite(lo) & np.isfinite(hi))
    if bad.any():
        lo, hi = np.where(bad, -_INF, lo), np.where(bad, _INF, hi)
    return lo, hi
