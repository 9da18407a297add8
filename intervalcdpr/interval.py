"""Outward-rounded interval arithmetic on arrays of intervals.

Every kernel takes and returns pairs of float64 arrays ``(lo, hi)`` of any
(broadcast-compatible) shape; a batch of ``N`` boxes in ``d`` variables is the
pair of ``(N, d)`` arrays. For every kernel ``F`` of a real operation ``f``::

    { f(x) : x in X, x in dom f }  is a subset of  F(X)            (inclusion)

and the result is empty exactly when ``X`` meets no point of ``dom f``
(IEEE 1788 set-based flavour). Conventions, tested in ``tests/test_interval``:

* an interval is a closed connected set of reals, possibly unbounded; the
  empty interval is stored as ``[+inf, -inf]``, so intersection is
  ``maximum``/``minimum`` and emptiness is ``lo > hi``;
* ``[0, 0] * [-inf, inf] = [0, 0]`` (0 times any real is 0);
* ``X / [0, 0]`` is empty; ``X / Y`` with ``0`` in ``Y`` is the hull of the
  relational quotient ``{z : z*y = x}`` (use :func:`div_to` inside
  contractors to keep its two pieces apart);
* ``sqrt``, ``log``, ``asin``, ``acos`` act on ``X`` intersected with their domain.

All widening goes through :mod:`intervalcdpr.rounding`. The :class:`~intervalcdpr.interval_array.Interval`
object (operators, validation) is a view over these kernels in :mod:`intervalcdpr.interval_array`.
"""
from __future__ import annotations

import math
import numpy as np

from .rounding import down, down_libm, step_down, step_up, up, up_libm

__all__ = [
    "EMPTY", "PI", "HALF_PI", "TWO_PI", "TRIG_MAX",
    "empty_like", "mark_empty", "is_empty", "normalize", "add", "sub", "neg", "mul", "div", "div_to", "inv", "sqr", "pow_int",
    "sqrt", "exp", "log", "sin", "cos", "tan", "atan", "asin", "acos", "iabs", "imin", "imax",
    "mid", "rad", "width", "mag", "mig", "hull", "intersect", "is_subset", "is_interior", "contains",
]

_INF = np.inf
#: Lower and upper bound of the canonical empty interval.
EMPTY = (_INF, -_INF)
#: Enclosure of pi: ``math.pi`` is the float just below pi.
PI = (math.pi, float(np.nextafter(math.pi, _INF)))
#: Enclosure of pi/2 (the exact halving of :data:`PI`).
HALF_PI = (math.pi / 2, float(np.nextafter(math.pi / 2, _INF)))
#: Enclosure of 2 pi (the exact doubling of :data:`PI`).
TWO_PI = (2 * math.pi, float(np.nextafter(2 * math.pi, _INF)))
#: Beyond this magnitude numpy's argument reduction is not trusted and sin/cos/tan
#: return their full range; robot angles are far below it.
TRIG_MAX = 2.0 ** 20


def _arr(x) -> np.ndarray:
    return np.asarray(x, dtype=np.float64)


def _broadcast(*args) -> list[np.ndarray]:
    """Float64 arrays of one shape (read-only views where broadcast): the arrays themselves when
    they already have one shape (the usual case inside contractors; ``np.broadcast_arrays``
    costs more than the arithmetic on a few thousand elements)."""
    arrs = [_arr(a) for a in args]
    shape = arrs[0].shape
    if all(a.shape == shape for a in arrs):
        return arrs
    return np.broadcast_arrays(*arrs)


def is_empty(lo, hi) -> np.ndarray:
    """True where the interval is empty."""
    return _arr(lo) > _arr(hi)


def empty_like(lo) -> tuple[np.ndarray, np.ndarray]:
    shape = np.shape(lo)
    return np.full(shape, _INF), np.full(shape, -_INF)


def mark_empty(lo, hi, mask):
    """``(lo, hi)`` with the canonical empty interval where ``mask``.

    ``lo`` and ``hi`` must be new arrays of the caller (results of its own operations, never
    its operands): they are written in place, which spares two ``np.where`` copies per kernel
    (the most frequent call of HC4). Scalars, broadcasting masks and a shared ``lo is hi`` are
    copied instead.
    """
    if lo is hi or np.ndim(lo) == 0 or np.shape(mask) != np.shape(lo) or np.shape(hi) != np.shape(lo) \
            or not isinstance(lo, np.ndarray) or not isinstance(hi, np.ndarray):
        return np.where(mask, _INF, lo), np.where(mask, -_INF, hi)
    if mask.any():
        np.copyto(lo, _INF, where=mask)
        np.copyto(hi, -_INF, where=mask)
    return lo, hi


def normalize(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """Replace every empty interval (``lo > hi``) by the canonical ``[+inf, -inf]`` (new arrays)."""
    lo, hi = _arr(lo), _arr(hi)
    return mark_empty(lo.copy(), hi.copy(), lo > hi)


# --------------------------------------------------------------------------
# set operations and measures
# --------------------------------------------------------------------------

def intersect(alo, ahi, blo, bhi):
    """``A ∩ B`` (canonical empty where disjoint)."""
    lo, hi = np.maximum(alo, blo), np.minimum(ahi, bhi)
    empty = lo > hi
    if empty.any():
        return mark_empty(lo, hi, empty)
    # new arrays of maximum/minimum (0-d for scalar operands, as mark_empty gives)
    return np.asarray(lo), np.asarray(hi)


def hull(alo, ahi, blo, bhi):
    """Smallest interval containing ``A ∪ B`` (empty operands are neutral)."""
    return np.minimum(alo, blo), np.maximum(ahi, bhi)


def is_subset(alo, ahi, blo, bhi) -> np.ndarray:
    """``A ⊆ B`` (the empty set is a subset of everything)."""
    alo, ahi = _arr(alo), _arr(ahi)
    return (alo > ahi) | ((blo <= alo) & (ahi <= bhi))


def is_interior(alo, ahi, blo, bhi) -> np.ndarray:
    """``A ⊆ int(B)``: strict inclusion at both ends (an infinite end of B counts as open)."""
    alo, ahi, blo, bhi = _arr(alo), _arr(ahi), _arr(blo), _arr(bhi)
    left = (blo < alo) | (blo == -_INF)
    right = (ahi < bhi) | (bhi == _INF)
    return (alo > ahi) | (left & right & (blo <= bhi))


def contains(lo, hi, x) -> np.ndarray:
    """``x ∈ [lo, hi]`` for float points ``x`` (``±inf`` and NaN are not real numbers: False)."""
    x = _arr(x)
    return (_arr(lo) <= x) & (x <= _arr(hi)) & np.isfinite(x)


def width(lo, hi) -> np.ndarray:
    """Upper bound of ``hi - lo`` (0 for empty intervals)."""
    lo, hi = _arr(lo), _arr(hi)
    with np.errstate(invalid="ignore", over="ignore"):
        w = up(hi - lo)
    return np.where(lo > hi, 0.0, np.where(lo == hi, 0.0, w))


def mid(lo, hi) -> np.ndarray:
    """A float midpoint inside ``[lo, hi]``: ``lo/2 + hi/2`` clamped into the interval.

    ``0`` for the entire line, ``-MAX``/``+MAX`` for half-lines, NaN if empty.
    """
    lo, hi = _arr(lo), _arr(hi)
    big = np.finfo(np.float64).max
    with np.errstate(invalid="ignore"):
        m = np.clip(lo / 2 + hi / 2, lo, hi)
    m = np.where(np.isneginf(lo) & np.isposinf(hi), 0.0, m)
    m = np.where(np.isneginf(lo) & np.isfinite(hi), -big, m)
    m = np.where(np.isfinite(lo) & np.isposinf(hi), big, m)
    return np.where(lo > hi, np.nan, m)


def rad(lo, hi) -> np.ndarray:
    """Upper bound of the distance from :func:`mid` to either end."""
    m = mid(lo, hi)
    with np.errstate(invalid="ignore", over="ignore"):
        r = np.maximum(up(m - _arr(lo)), up(_arr(hi) - m))
    return np.where(_arr(lo) > _arr(hi), np.nan, np.where(_arr(lo) == _arr(hi), 0.0, r))


def mag(lo, hi) -> np.ndarray:
    """``max |x|`` over the interval (NaN if empty)."""
    lo, hi = _arr(lo), _arr(hi)
    return np.where(lo > hi, np.nan, np.maximum(np.abs(lo), np.abs(hi)))


def mig(lo, hi) -> np.ndarray:
    """``min |x|`` over the interval: 0 if it contains 0 (NaN if empty)."""
    lo, hi = _arr(lo), _arr(hi)
    m = np.where((lo <= 0) & (0 <= hi), 0.0, np.minimum(np.abs(lo), np.abs(hi)))
    return np.where(lo > hi, np.nan, m)


# --------------------------------------------------------------------------
# arithmetic
# --------------------------------------------------------------------------

def add(alo, ahi, blo, bhi):
    """``A + B``. A zero sum of floats is exact, so it is not widened."""
    alo, ahi, blo, bhi = _arr(alo), _arr(ahi), _arr(blo), _arr(bhi)
    with np.errstate(invalid="ignore", over="ignore", under="ignore"):
        slo, shi = alo + blo, ahi + bhi
        lo, hi = step_down(slo, 1), step_up(shi, 1)
    return _exact_zero_sums(lo, hi, slo, shi, (alo > ahi) | (blo > bhi))


def _exact_zero_sums(lo, hi, slo, shi, empty):
    """The bounds ``lo``, ``hi`` (new arrays) of a sum whose float values were ``slo``, ``shi``:
    a zero float sum is exact, so it stays 0; canonical empty where ``empty``."""
    zero = slo == 0.0
    if zero.any():
        lo[zero] = 0.0
    zero = shi == 0.0
    if zero.any():
        hi[zero] = 0.0
    if empty.any():
        return mark_empty(lo, hi, empty)
    return lo, hi


def sub(alo, ahi, blo, bhi):
    """``A - B``: :func:`add` of ``-B``, computed as ``a - b`` (the same floats: IEEE defines
    ``x - y`` as ``x + (-y)``) without negating B first."""
    alo, ahi, blo, bhi = _arr(alo), _arr(ahi), _arr(blo), _arr(bhi)
    with np.errstate(invalid="ignore", over="ignore", under="ignore"):
        slo, shi = alo - bhi, ahi - blo
        lo, hi = step_down(slo, 1), step_up(shi, 1)
    return _exact_zero_sums(lo, hi, slo, shi, (alo > ahi) | (blo > bhi))


def neg(alo, ahi):
    """``-A`` (exact)."""
    alo, ahi = _arr(alo), _arr(ahi)
    return mark_empty(-ahi, -alo, alo > ahi)


def mul(alo, ahi, blo, bhi):
    """``A * B`` = hull of the four endpoint products (with ``0 * inf = 0``).

    Rounding is monotone, so the hull's bounds are the smallest product moved down and the
    largest moved up. Where the smallest or largest product is zero or NaN (``0 * inf``) the
    rules of :func:`_mul_zero_rules` decide instead: a zero product is exact when a factor is
    zero, and an underflowed one keeps its sign, so +0 is a valid lower bound and -0 a valid
    upper one.
    """
    if np.ndim(blo) == 0 and np.ndim(bhi) == 0 and math.isfinite(blo) and math.isfinite(bhi) \
            and (blo > 0 or bhi < 0):
        return _mul_by_constant(_arr(alo), _arr(ahi), float(blo), float(bhi))
    alo, ahi, blo, bhi = _broadcast(alo, ahi, blo, bhi)
    with np.errstate(invalid="ignore", over="ignore", under="ignore"):
        p1, p2, p3, p4 = alo * blo, alo * bhi, ahi * blo, ahi * bhi
        m = np.minimum(np.minimum(p1, p2), np.minimum(p3, p4))     # NaN if some product is
        M = np.maximum(np.maximum(p1, p2), np.maximum(p3, p4))
        lo, hi = step_down(m, 1), step_up(M, 1)                    # down(m), up(M)
    care = (m != m) | (m == 0.0) | (M == 0.0)
    if care.any():
        lo[care], hi[care] = _mul_zero_rules(alo[care], ahi[care], blo[care], bhi[care])
    empty = (alo > ahi) | (blo > bhi)
    if empty.any():
        lo[empty], hi[empty] = _INF, -_INF
    return lo, hi


def _mul_zero_rules(alo, ahi, blo, bhi):
    """``A * B`` for nonempty 1-d batches, endpoint product by endpoint product: ``0 * inf = 0``;
    a zero product is exact when a factor is zero; an underflowed product keeps its sign, so
    +0 is a valid lower bound and -0 a valid upper one."""
    A = np.stack((alo, alo, ahi, ahi))
    B = np.stack((blo, bhi, blo, bhi))
    with np.errstate(invalid="ignore", over="ignore", under="ignore"):
        P = A * B
    P = np.where(P != P, 0.0, P)  # 0 * inf = 0 (0 times any real)
    zero = P == 0.0
    exact = zero & ((A == 0.0) | (B == 0.0))
    neg0 = np.signbit(P)
    lo = np.where(zero & (exact | ~neg0), 0.0, down(P)).min(axis=0)
    hi = np.where(zero & (exact | neg0), 0.0, up(P)).max(axis=0)
    return lo, hi


def _mul_by_constant(alo, ahi, c: float, d: float):
    """``A * [c, d]`` for a finite constant ``[c, d]`` not containing 0: the two endpoint products
    that bound it (by the signs), with the zero rules of :func:`mul`."""
    if c > 0:
        nl, ml = alo, np.where(alo >= 0, c, d)
        nh, mh = ahi, np.where(ahi >= 0, d, c)
    else:
        nl, ml = ahi, np.where(ahi >= 0, c, d)
        nh, mh = alo, np.where(alo >= 0, d, c)
    with np.errstate(invalid="ignore", over="ignore", under="ignore"):
        pl, ph = nl * ml, nh * mh
    lo = np.where((pl == 0.0) & ((nl == 0.0) | ~np.signbit(pl)), 0.0, down(pl))
    hi = np.where((ph == 0.0) & ((nh == 0.0) | np.signbit(ph)), 0.0, up(ph))
    return mark_empty(lo, hi, alo > ahi)


def _div_regular(alo, ahi, blo, bhi):
    """``A / B`` for ``0 ∉ B`` (not checked): the quotient of the two endpoint pairs that bound it.

    For ``B > 0`` the lower bound is ``a/d`` (``a >= 0``) or ``a/c`` (``a < 0``) and the upper bound
    ``b/c`` (``b >= 0``) or ``b/d``, for ``A = [a, b]``, ``B = [c, d]``; mirrored for ``B < 0``.
    A zero quotient is exact when the numerator is zero, and an underflowed (or ``a / inf``) one
    keeps its sign. ``inf / inf`` (only for the degenerate intervals ``[±inf, ±inf]``) gives an
    unbounded end.
    """
    alo, ahi, blo, bhi = _broadcast(alo, ahi, blo, bhi)
    bpos = blo > 0
    if bpos.all():              # a positive divisor everywhere (the usual case): A's ends as they are
        nl, nh = alo, ahi
    else:
        nl = np.where(bpos, alo, ahi)
        nh = np.where(bpos, ahi, alo)
    dl = np.where(nl >= 0, bhi, blo)
    dh = np.where(nh >= 0, blo, bhi)
    with np.errstate(invalid="ignore", over="ignore", under="ignore", divide="ignore"):
        ql = nl / dl
        qh = nh / dh
        dql, uqh = step_down(ql, 1), step_up(qh, 1)                # down(ql), up(qh)
    zl, zh = ql == 0.0, qh == 0.0
    lo = np.where(zl & ((nl == 0.0) | ~np.signbit(ql)), 0.0, dql)
    hi = np.where(zh & ((nh == 0.0) | np.signbit(qh)), 0.0, uqh)
    nan_l, nan_h = ql != ql, qh != qh
    if nan_l.any() or nan_h.any():
        return np.where(nan_l, -_INF, lo), np.where(nan_h, _INF, hi)
    return lo, hi


def div_pieces(alo, ahi, blo, bhi):
    """Relational quotient ``{z : z*b = a, a ∈ A, b ∈ B}`` as at most two intervals.

    Returns ``(lo1, hi1, lo2, hi2)`` with the set contained in ``[lo1, hi1] ∪ [lo2, hi2]``;
    the second piece is empty unless ``0`` is interior to ``B`` and ``0 ∉ A``
    (ibex's ``div2`` case table). Exception: ``B = [0, 0]`` gives two empty pieces
    (the evaluation convention ``X / [0, 0] = ∅``), although ``z*0 = 0`` holds for
    every ``z`` when ``0 ∈ A``; :func:`div_to` handles that case relationally.
    """
    alo, ahi, blo, bhi = np.broadcast_arrays(_arr(alo), _arr(ahi), _arr(blo), _arr(bhi))
    emp = (alo > ahi) | (blo > bhi)
    if not np.any(((blo <= 0) & (0 <= bhi)) & ~emp):
        # the common case: no divisor contains 0
        lo1, hi1 = mark_empty(*_div_regular(alo, ahi, blo, bhi), emp)
        return lo1, hi1, np.full(alo.shape, _INF), np.full(alo.shape, -_INF)
    b_zero = (blo == 0) & (bhi == 0)
    zero_in_b = (blo <= 0) & (0 <= bhi)
    regular = ~zero_in_b
    rlo, rhi = _div_regular(alo, ahi, np.where(regular, blo, 1.0), np.where(regular, bhi, 1.0))
    lo1 = np.where(regular, rlo, -_INF)
    hi1 = np.where(regular, rhi, _INF)
    lo2 = np.full(alo.shape, _INF)
    hi2 = np.full(alo.shape, -_INF)
    pos = (alo > 0) & zero_in_b & ~b_zero   # A > 0
    negv = (ahi < 0) & zero_in_b & ~b_zero  # A < 0
    inner = (blo < 0) & (bhi > 0)
    with np.errstate(invalid="ignore", over="ignore", under="ignore", divide="ignore"):
        # A > 0: B = [0, d] -> [a/d, inf); B = [c, 0] -> (-inf, a/c]; both for c < 0 < d
        p_up = down(alo / np.where(bhi > 0, bhi, 1.0))    # a/d
        p_dn = up(alo / np.where(blo < 0, blo, -1.0))     # a/c
        # A < 0: B = [0, d] -> (-inf, b/d]; B = [c, 0] -> [b/c, inf)
        n_dn = up(ahi / np.where(bhi > 0, bhi, 1.0))      # b/d
        n_up = down(ahi / np.where(blo < 0, blo, -1.0))   # b/c
    # A > 0
    m = pos & (blo == 0)
    lo1, hi1 = np.where(m, p_up, lo1), np.where(m, _INF, hi1)
    m = pos & (bhi == 0)
    lo1, hi1 = np.where(m, -_INF, lo1), np.where(m, p_dn, hi1)
    m = pos & inner
    lo1, hi1 = np.where(m, -_INF, lo1), np.where(m, p_dn, hi1)
    lo2, hi2 = np.where(m, p_up, lo2), np.where(m, _INF, hi2)
    # A < 0
    m = negv & (blo == 0)
    lo1, hi1 = np.where(m, -_INF, lo1), np.where(m, n_dn, hi1)
    m = negv & (bhi == 0)
    lo1, hi1 = np.where(m, n_up, lo1), np.where(m, _INF, hi1)
    m = negv & inner
    lo1, hi1 = np.where(m, -_INF, lo1), np.where(m, n_dn, hi1)
    lo2, hi2 = np.where(m, n_up, lo2), np.where(m, _INF, hi2)
    # 0 in A and 0 in B: the whole line (already set above since ~regular).
    emp = emp | b_zero
    lo1, hi1 = mark_empty(lo1, hi1, emp)
    lo2, hi2 = mark_empty(lo2, hi2, emp | (lo2 > hi2))
    return lo1, hi1, lo2, hi2


def div_to(alo, ahi, blo, bhi, tlo, thi):
    """Hull of ``(A / B) ∩ T`` with the relational quotient, keeping its two pieces apart.

    This is the division used by backward projections: if ``z*b = a`` with
    ``a ∈ A``, ``b ∈ B`` and ``z ∈ T``, then ``z`` is in the result. It is
    ``hull((P1 ∩ T) ∪ (P2 ∩ T))`` for the pieces ``P1, P2`` of
    :func:`div_pieces`, except that ``B = [0, 0]`` with ``0 ∈ A`` keeps all of
    ``T`` (``z*0 = 0`` holds for every ``z``); computed in one pass (it is the
    hot operation of HC4's projections of products), with the same bounds.
    """
    alo, ahi, blo, bhi, tlo, thi = _broadcast(alo, ahi, blo, bhi, tlo, thi)
    emp = (alo > ahi) | (blo > bhi)
    zero_in_b = (blo <= 0) & (0 <= bhi)
    if not np.any(zero_in_b):
        # the common case: no divisor contains 0, one piece
        qlo, qhi = _div_regular(alo, ahi, blo, bhi)
        lo, hi = np.maximum(qlo, tlo), np.minimum(qhi, thi)
        return mark_empty(lo, hi, emp | (lo > hi))
    regular = ~zero_in_b
    qlo, qhi = _div_regular(alo, ahi, np.where(regular, blo, 1.0), np.where(regular, bhi, 1.0))
    pos = alo > 0                     # A > 0 (else A < 0 or 0 ∈ A)
    signed = pos | (ahi < 0)          # 0 ∉ A: the quotient leaves a gap around 0
    num = np.where(pos, alo, ahi)
    # the piece (-inf, L]: A > 0 with c < 0 (L = a/c), A < 0 with d > 0 (L = b/d), for B = [c, d];
    # the piece [R, +inf): A > 0 with d > 0 (R = a/d), A < 0 with c < 0 (R = b/c)
    has_l = zero_in_b & signed & np.where(pos, blo < 0, bhi > 0)
    has_r = zero_in_b & signed & np.where(pos, bhi > 0, blo < 0)
    with np.errstate(invalid="ignore", over="ignore", under="ignore", divide="ignore"):
        L = up(num / np.where(has_l, np.where(pos, blo, bhi), 1.0))
        R = down(num / np.where(has_r, np.where(pos, bhi, blo), 1.0))
    l_hi = np.minimum(thi, L)
    r_lo = np.maximum(tlo, R)
    left = has_l & (tlo <= l_hi)
    right = has_r & (r_lo <= thi)
    glo = np.where(left, tlo, np.where(right, r_lo, _INF))
    ghi = np.where(right, thi, np.where(left, l_hi, -_INF))
    # 0 ∈ A and 0 ∈ B (B = [0, 0] included): every z, so all of T
    whole = zero_in_b & ~signed
    lo = np.where(regular, np.maximum(qlo, tlo), np.where(whole, tlo, glo))
    hi = np.where(regular, np.minimum(qhi, thi), np.where(whole, thi, ghi))
    return mark_empty(lo, hi, emp | (lo > hi))


def div(alo, ahi, blo, bhi):
    """``A / B``: the hull of the relational quotient (see module conventions)."""
    lo1, hi1, lo2, hi2 = div_pieces(alo, ahi, blo, bhi)
    return hull(lo1, hi1, lo2, hi2)


def inv(alo, ahi):
    """``1 / A`` (relational, hulled)."""
    one = np.ones(np.shape(alo))
    return div(one, one, alo, ahi)


def sqr(alo, ahi):
    """``{x² : x ∈ A}`` (not ``A*A``)."""
    alo, ahi = _arr(alo), _arr(ahi)
    with np.errstate(over="ignore", under="ignore"):
        l2, h2 = alo * alo, ahi * ahi
    straddle = (alo <= 0) & (0 <= ahi)
    lo = np.where(straddle, 0.0, np.minimum(l2, h2))
    hi = np.maximum(l2, h2)
    lo = np.maximum(np.where(lo == 0.0, 0.0, down(lo)), 0.0)  # a zero lower bound is valid
    hi = np.where((alo == 0) & (ahi == 0), 0.0, up(hi))
    return mark_empty(lo, hi, alo > ahi)


def _pow_bound(x, n: int, lower: bool):
    """Bound of ``x**n`` (n >= 3) from libm ``pow``: exact at 0, else ``LIBM_ULPS`` outward."""
    with np.errstate(over="ignore", under="ignore"):
        p = np.power(x, float(n))
    moved = down_libm(p) if lower else up_libm(p)
    # x**n has the sign of x (n odd) or is >= 0 (n even): an underflowed result
    # must not be widened across 0 (1/x**n would become the whole line).
    if lower:
        moved = np.where((x > 0) | (n % 2 == 0), np.maximum(moved, 0.0), moved)
    else:
        moved = np.where((x < 0) & (n % 2 == 1), np.minimum(moved, 0.0), moved)
    return np.where(x == 0.0, 0.0, moved)


def pow_int(alo, ahi, n: int):
    """``{x**n : x ∈ A}`` for an integer ``n`` (negative ``n`` through relational ``1/x**|n|``)."""
    n = int(n)
    alo, ahi = _arr(alo), _arr(ahi)
    if n == 0:
        lo, hi = np.ones(alo.shape), np.ones(alo.shape)
        return mark_empty(lo, hi, alo > ahi)
    if n == 1:
        return mark_empty(alo.copy(), ahi.copy(), alo > ahi)
    if n == 2:
        return sqr(alo, ahi)
    if n < 0:
        plo, phi = pow_int(alo, ahi, -n)
        return inv(plo, phi)
    if n % 2 == 1:
        lo = _pow_bound(alo, n, True)
        hi = _pow_bound(ahi, n, False)
        return mark_empty(lo, hi, alo > ahi)
    mlo = np.where((alo <= 0) & (0 <= ahi), 0.0, np.minimum(np.abs(alo), np.abs(ahi)))
    mhi = np.maximum(np.abs(alo), np.abs(ahi))
    lo = np.maximum(_pow_bound(mlo, n, True), 0.0)
    hi = _pow_bound(mhi, n, False)
    return mark_empty(lo, hi, alo > ahi)


def sqrt(alo, ahi):
    """``{√x : x ∈ A, x ≥ 0}``."""
    alo, ahi = _arr(alo), _arr(ahi)
    emp = (alo > ahi) | (ahi < 0)
    l = np.maximum(alo, 0.0)
    with np.errstate(invalid="ignore"):
        lo = np.sqrt(l)
        hi = np.sqrt(np.maximum(ahi, 0.0))
    lo = np.maximum(np.where(lo == 0.0, 0.0, down(lo)), 0.0)
    hi = np.where(hi == 0.0, 0.0, up(hi))
    return mark_empty(lo, hi, emp)


def exp(alo, ahi):
    """``{eˣ : x ∈ A}``."""
    alo, ahi = _arr(alo), _arr(ahi)
    with np.errstate(over="ignore", under="ignore"):
        lo = np.maximum(down_libm(np.exp(alo)), 0.0)
        hi = up_libm(np.exp(ahi))
    lo = np.where(np.isneginf(alo), 0.0, lo)
    return mark_empty(lo, hi, alo > ahi)


def log(alo, ahi):
    """``{ln x : x ∈ A, x > 0}``."""
    alo, ahi = _arr(alo), _arr(ahi)
    emp = (alo > ahi) | (ahi <= 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        lo = np.where(alo <= 0, -_INF, down_libm(np.log(np.maximum(alo, 0.0))))
        hi = up_libm(np.log(np.maximum(ahi, 0.0)))
    hi = np.where(np.isposinf(ahi), _INF, hi)
    lo = np.where(alo == 1.0, 0.0, lo)
    hi = np.where(ahi == 1.0, 0.0, hi)
    return mark_empty(lo, hi, emp)


def _has_integer(tlo, thi):
    """True where ``[tlo, thi]`` (finite) contains an integer."""
    return np.floor(thi) >= tlo


def _affine_turns(alo, ahi, shift, period):
    """Outward enclosure of ``(A - shift) / period`` for constant intervals."""
    slo, shi = sub(alo, ahi, shift[0], shift[1])
    return div(slo, shi, period[0], period[1])


def _trig_range(alo, ahi, f, max_at, min_at):
    """Range of a 2π-periodic sin/cos: endpoints plus the extrema possibly inside."""
    alo, ahi = _arr(alo), _arr(ahi)
    emp = alo > ahi
    big = ~(np.isfinite(alo) & np.isfinite(ahi)) | (np.maximum(np.abs(alo), np.abs(ahi)) > TRIG_MAX)
    a = np.where(big | emp, 0.0, alo)
    b = np.where(big | emp, 0.0, ahi)
    wide = (b - a) >= TWO_PI[0]
    fa, fb = f(a), f(b)
    lo = np.maximum(down_libm(np.minimum(fa, fb)), -1.0)
    hi = np.minimum(up_libm(np.maximum(fa, fb)), 1.0)
    tlo, thi = _affine_turns(a, b, max_at, TWO_PI)
    hi = np.where(_has_integer(tlo, thi), 1.0, hi)
    tlo, thi = _affine_turns(a, b, min_at, TWO_PI)
    lo = np.where(_has_integer(tlo, thi), -1.0, lo)
    full = big | wide
    lo, hi = np.where(full, -1.0, lo), np.where(full, 1.0, hi)
    return mark_empty(lo, hi, emp)


_ZERO = (0.0, 0.0)
_NEG_HALF_PI = (-HALF_PI[1], -HALF_PI[0])


def sin(alo, ahi):
    """``{sin x : x ∈ A}`` (maxima at π/2 + 2kπ, minima at -π/2 + 2kπ)."""
    return _trig_range(alo, ahi, np.sin, HALF_PI, _NEG_HALF_PI)


def cos(alo, ahi):
    """``{cos x : x ∈ A}`` (maxima at 2kπ, minima at π + 2kπ)."""
    return _trig_range(alo, ahi, np.cos, _ZERO, PI)


def tan(alo, ahi):
    """``{tan x : x ∈ A, cos x ≠ 0}``: the whole line if a pole may be inside."""
    alo, ahi = _arr(alo), _arr(ahi)
    emp = alo > ahi
    big = ~(np.isfinite(alo) & np.isfinite(ahi)) | (np.maximum(np.abs(alo), np.abs(ahi)) > TRIG_MAX)
    a = np.where(big | emp, 0.0, alo)
    b = np.where(big | emp, 0.0, ahi)
    tlo, thi = _affine_turns(a, b, HALF_PI, PI)
    pole = _has_integer(tlo, thi) | big | ((b - a) >= PI[0])
    lo = np.where(pole, -_INF, down_libm(np.tan(a)))
    hi = np.where(pole, _INF, up_libm(np.tan(b)))
    return mark_empty(lo, hi, emp)


def atan(alo, ahi):
    """``{atan x : x ∈ A}`` ⊆ [-π/2, π/2]."""
    alo, ahi = _arr(alo), _arr(ahi)
    lo = np.maximum(down_libm(np.arctan(alo)), -HALF_PI[1])
    hi = np.minimum(up_libm(np.arctan(ahi)), HALF_PI[1])
    lo = np.where(alo == 0, 0.0, lo)
    hi = np.where(ahi == 0, 0.0, hi)
    return mark_empty(lo, hi, alo > ahi)


def asin(alo, ahi):
    """``{asin x : x ∈ A ∩ [-1, 1]}``."""
    alo, ahi = _arr(alo), _arr(ahi)
    emp = (alo > ahi) | (ahi < -1) | (alo > 1)
    a, b = np.clip(alo, -1.0, 1.0), np.clip(ahi, -1.0, 1.0)
    lo = np.maximum(down_libm(np.arcsin(a)), -HALF_PI[1])
    hi = np.minimum(up_libm(np.arcsin(b)), HALF_PI[1])
    lo = np.where(a == 0, 0.0, lo)
    hi = np.where(b == 0, 0.0, hi)
    return mark_empty(lo, hi, emp)


def acos(alo, ahi):
    """``{acos x : x ∈ A ∩ [-1, 1]}`` (decreasing)."""
    alo, ahi = _arr(alo), _arr(ahi)
    emp = (alo > ahi) | (ahi < -1) | (alo > 1)
    a, b = np.clip(alo, -1.0, 1.0), np.clip(ahi, -1.0, 1.0)
    lo = np.maximum(down_libm(np.arccos(b)), 0.0)
    hi = np.minimum(up_libm(np.arccos(a)), PI[1])
    lo = np.where(b == 1, 0.0, lo)
    hi = np.where(a == 1, 0.0, hi)  # acos(1) = 0 exactly
    return mark_empty(lo, hi, emp)


def iabs(alo, ahi):
    """``{|x| : x ∈ A}`` (exact)."""
    alo, ahi = _arr(alo), _arr(ahi)
    lo = np.where((alo <= 0) & (0 <= ahi), 0.0, np.minimum(np.abs(alo), np.abs(ahi)))
    hi = np.maximum(np.abs(alo), np.abs(ahi))
    return mark_empty(lo, hi, alo > ahi)


def imin(alo, ahi, blo, bhi):
    """``{min(a, b)}`` (exact)."""
    alo, ahi, blo, bhi = _arr(alo), _arr(ahi), _arr(blo), _arr(bhi)
    return mark_empty(np.minimum(alo, blo), np.minimum(ahi, bhi), (alo > ahi) | (blo > bhi))


def imax(alo, ahi, blo, bhi):
    """``{max(a, b)}`` (exact)."""
    alo, ahi, blo, bhi = _arr(alo), _arr(ahi), _arr(blo), _arr(bhi)
    return mark_empty(np.maximum(alo, blo), np.maximum(ahi, bhi), (alo > ahi) | (blo > bhi))
