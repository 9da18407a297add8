"""Backward projections (HC4-revise) of every elementary operation.

Contract. For a node ``z = op(x, y)`` with current domains ``Z``, ``X``, ``Y``
each ``bwd_op`` returns ``X'`` and ``Y'`` with::

    {x ∈ X : ∃ y ∈ Y, (x, y) ∈ dom op, op(x, y) ∈ Z}  ⊆  X'  ⊆  X

and symmetrically for ``Y'`` (unary operations: the same without ``y``).
So a projection never enlarges a domain and never removes a point that
takes part in a solution of ``z = op(x, y)``. Where no such point exists
(in particular where an input is empty) both results are the canonical
empty interval ``[+inf, -inf]``. The projections are valid for any ``Z``;
inside HC4 the caller has already intersected ``Z`` with the forward value
(PROBLEMS.md §2.2).

The semantics follow ibex's ``bwd_*`` operators (Chabert, ibex-lib,
``ibex_Interval.h``; see also Benhamou et al., ICLP 1999):

* ``+ - * /`` invert through the interval kernels, with the relational
  division :func:`~intervalcdpr.interval.div_to` for products, so that
  ``z = x*y`` with ``0`` interior to ``y`` keeps the two pieces of ``z / y``
  apart before hulling them with ``x``;
* ``sqr``, even powers and ``abs`` hull ``x ∩ r`` and ``x ∩ -r`` of the two
  branches; odd powers use the signed root;
* ``sin``, ``cos``, ``tan`` enumerate the few periods whose solution pieces
  (``asin``/``acos``/``atan`` of ``z`` shifted by multiples of the π
  enclosure) meet ``x`` and hull ``x ∩ piece``. When ``x`` is unbounded,
  wider than 4π or beyond the trusted trigonometric range (2**20) the rule
  is skipped and ``x`` is returned (still emptied when ``z`` misses the
  range of the function).

Every piece bound is computed with the outward-rounded kernels of
:mod:`intervalcdpr.interval` (π, 2π and π/2 as enclosures), so nothing is
widened here: :mod:`intervalcdpr.rounding` stays the only widening module.
``min``, ``max``, ``abs``, ``neg`` and the set operations are exact.

All functions take float64 arrays of any broadcast-compatible shapes
(scalars too) and return new arrays of the broadcast shape; none of them
loops over elements (the trigonometric rules stack their few period offsets
along an extra axis).

>>> xlo, xhi = bwd_sqr(4.0, 9.0, -10.0, 10.0)    # x² ∈ [4, 9], x ∈ [-10, 10]
>>> bool(xlo <= -3 and abs(xlo + 3) < 1e-12 and xhi >= 3 and abs(xhi - 3) < 1e-12)
True
>>> bwd_add(0.0, 0.0, 0.0, 10.0, 2.0, 3.0)       # x + y = 0 is impossible here
(array(inf), array(-inf), array(inf), array(-inf))
"""
from __future__ import annotations

import math

import numpy as np

from .interval import (
    HALF_PI,
    PI,
    TRIG_MAX,
    TWO_PI,
    acos,
    add,
    asin,
    atan,
    cos,
    div,
    div_to,
    exp,
    mark_empty,
    hull,
    intersect,
    log,
    mul,
    neg,
    pow_int,
    sin,
    sqr,
    sqrt,
    sub,
    tan,
)

__all__ = [
    "bwd_add", "bwd_sub", "bwd_mul", "bwd_div", "bwd_min", "bwd_max",
    "bwd_neg", "bwd_sqr", "bwd_sqrt", "bwd_exp", "bwd_log", "bwd_sin", "bwd_cos", "bwd_tan",
    "bwd_atan", "bwd_asin", "bwd_acos", "bwd_abs", "bwd_pow",
]

_INF = np.inf
#: Domains wider than this (in radians) are not contracted by sin/cos/tan.
TRIG_MAX_WIDTH = 4 * math.pi


# --------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------

def _prep(*args):
    """Float64 arrays of one shape: the inputs themselves when they already are (no rule here
    writes into its operands: every result is a new array), else copies broadcast to one shape."""
    arrs = [np.asarray(a, dtype=np.float64) for a in args]
    shape = arrs[0].shape
    if all(a.shape == shape for a in arrs):
        return arrs
    return [np.array(a) for a in np.broadcast_arrays(*arrs)]


def _empty(lo, hi):
    return lo > hi


def _set_empty(lo, hi, mask):
    """Canonical empty where ``mask``; ``lo``, ``hi`` are new arrays of the caller, written in place."""
    return mark_empty(lo, hi, mask)


def _finish2(xlo, xhi, ylo, yhi, extra=None):
    """Both results empty as soon as one of them is (then no solution exists)."""
    dead = _empty(xlo, xhi) | _empty(ylo, yhi)
    if extra is not None:
        dead = dead | extra
    return (*_set_empty(xlo, xhi, dead), *_set_empty(ylo, yhi, dead))


def _finish1(xlo, xhi, extra=None):
    dead = _empty(xlo, xhi)
    if extra is not None:
        dead = dead | extra
    return _set_empty(xlo, xhi, dead)


def _nonneg(lo, hi):
    """``[lo, hi] ∩ [0, +inf]``."""
    return intersect(lo, hi, 0.0, _INF)


def _two_branch(xlo, xhi, rlo, rhi):
    """``hull((X ∩ R) ∪ (X ∩ -R))`` for the two branches ``±R`` of an even function."""
    alo, ahi = intersect(xlo, xhi, rlo, rhi)
    nlo, nhi = neg(rlo, rhi)
    blo, bhi = intersect(xlo, xhi, nlo, nhi)
    return hull(alo, ahi, blo, bhi)


def _root(vlo, vhi, n: int):
    """Enclosure of ``{v ** (1/n) : v ∈ V}`` for ``V ⊆ [0, +inf]`` (possibly empty), ``n >= 2``.

    Computed as ``exp(log(V) / n)`` with the outward kernels; ``[0, 0]`` maps to ``[0, 0]``.
    """
    llo, lhi = log(vlo, vhi)                 # empty where vhi <= 0
    qlo, qhi = div(llo, lhi, float(n), float(n))
    rlo, rhi = exp(qlo, qhi)
    zero = (vlo <= vhi) & (vhi == 0.0)       # V = [0, 0]
    return np.where(zero, 0.0, rlo), np.where(zero, 0.0, rhi)


# --------------------------------------------------------------------------
# binary operations: (zlo, zhi, xlo, xhi, ylo, yhi) -> (xlo, xhi, ylo, yhi)
# --------------------------------------------------------------------------

def bwd_add(zlo, zhi, xlo, xhi, ylo, yhi):
    """``z = x + y``: ``x ← x ∩ (z - y)``, then ``y ← y ∩ (z - x)``."""
    zlo, zhi, xlo, xhi, ylo, yhi = _prep(zlo, zhi, xlo, xhi, ylo, yhi)
    xlo, xhi = intersect(xlo, xhi, *sub(zlo, zhi, ylo, yhi))
    ylo, yhi = intersect(ylo, yhi, *sub(zlo, zhi, xlo, xhi))
    return _finish2(xlo, xhi, ylo, yhi, _empty(zlo, zhi))


def bwd_sub(zlo, zhi, xlo, xhi, ylo, yhi):
    """``z = x - y``: ``x ← x ∩ (z + y)``, then ``y ← y ∩ (x - z)``."""
    zlo, zhi, xlo, xhi, ylo, yhi = _prep(zlo, zhi, xlo, xhi, ylo, yhi)
    xlo, xhi = intersect(xlo, xhi, *add(zlo, zhi, ylo, yhi))
    ylo, yhi = intersect(ylo, yhi, *sub(xlo, xhi, zlo, zhi))
    return _finish2(xlo, xhi, ylo, yhi, _empty(zlo, zhi))


def bwd_mul(zlo, zhi, xlo, xhi, ylo, yhi):
    """``z = x * y``: ``x ← hull((z ÷ y) ∩ x)`` with the relational division, then ``y`` likewise.

    There is no contraction of ``x`` when ``0 ∈ y`` and ``0 ∈ z``; when ``0`` is
    interior to ``y`` and ``0 ∉ z`` the two pieces of ``z ÷ y`` are intersected
    with ``x`` before hulling (the gap around 0 is removed).
    """
    zlo, zhi, xlo, xhi, ylo, yhi = _prep(zlo, zhi, xlo, xhi, ylo, yhi)
    xlo, xhi = div_to(zlo, zhi, ylo, yhi, xlo, xhi)
    ylo, yhi = div_to(zlo, zhi, xlo, xhi, ylo, yhi)
    return _finish2(xlo, xhi, ylo, yhi, _empty(zlo, zhi))


def bwd_div(zlo, zhi, xlo, xhi, ylo, yhi):
    """``z = x / y`` (``y ≠ 0``), i.e. ``x = z*y``: ``x ← x ∩ z*y``, ``y ← hull((x ÷ z) ∩ y)``, ``x ← x ∩ z*y``.

    ``y = 0`` is never a solution, so a ``y`` reduced to ``[0, 0]`` empties both.
    """
    zlo, zhi, xlo, xhi, ylo, yhi = _prep(zlo, zhi, xlo, xhi, ylo, yhi)
    xlo, xhi = intersect(xlo, xhi, *mul(zlo, zhi, ylo, yhi))
    ylo, yhi = div_to(xlo, xhi, zlo, zhi, ylo, yhi)
    y_zero = (ylo == 0.0) & (yhi == 0.0)
    xlo, xhi = intersect(xlo, xhi, *mul(zlo, zhi, ylo, yhi))
    return _finish2(xlo, xhi, ylo, yhi, _empty(zlo, zhi) | y_zero)


def _half_line_below(lo, hi):
    """``(-inf, hi]`` where ``[lo, hi]`` is nonempty, empty elsewhere."""
    return _set_empty(np.full(np.shape(lo), -_INF), np.array(hi, dtype=np.float64), _empty(lo, hi))


def _half_line_above(lo, hi):
    """``[lo, +inf)`` where ``[lo, hi]`` is nonempty, empty elsewhere."""
    return _set_empty(np.array(lo, dtype=np.float64), np.full(np.shape(lo), _INF), _empty(lo, hi))


def _bwd_max_one(zlo, zhi, xlo, xhi, ylo, yhi):
    """``x`` part of ``z = max(x, y)``: ``x = z ≥ y``, or ``x < y = z``."""
    # x >= y: x ∈ Z and x >= min Y
    alo, ahi = intersect(zlo, zhi, *_half_line_above(ylo, yhi))
    # x < y: y ∈ Y ∩ Z, x <= max(Y ∩ Z)
    blo, bhi = _half_line_below(*intersect(ylo, yhi, zlo, zhi))
    return intersect(xlo, xhi, *hull(alo, ahi, blo, bhi))


def _bwd_min_one(zlo, zhi, xlo, xhi, ylo, yhi):
    """``x`` part of ``z = min(x, y)``: ``x = z ≤ y``, or ``x > y = z``."""
    alo, ahi = intersect(zlo, zhi, *_half_line_below(ylo, yhi))
    blo, bhi = _half_line_above(*intersect(ylo, yhi, zlo, zhi))
    return intersect(xlo, xhi, *hull(alo, ahi, blo, bhi))


def bwd_max(zlo, zhi, xlo, xhi, ylo, yhi):
    """``z = max(x, y)``: ``x ← x ∩ hull(z ∩ [y̲, ∞), (-∞, max(y ∩ z)])``, then ``y`` symmetrically (exact)."""
    zlo, zhi, xlo, xhi, ylo, yhi = _prep(zlo, zhi, xlo, xhi, ylo, yhi)
    xlo, xhi = _bwd_max_one(zlo, zhi, xlo, xhi, ylo, yhi)
    ylo, yhi = _bwd_max_one(zlo, zhi, ylo, yhi, xlo, xhi)
    return _finish2(xlo, xhi, ylo, yhi, _empty(zlo, zhi))


def bwd_min(zlo, zhi, xlo, xhi, ylo, yhi):
    """``z = min(x, y)``: ``x ← x ∩ hull(z ∩ (-∞, ȳ], [min(y ∩ z), ∞))``, then ``y`` symmetrically (exact)."""
    zlo, zhi, xlo, xhi, ylo, yhi = _prep(zlo, zhi, xlo, xhi, ylo, yhi)
    xlo, xhi = _bwd_min_one(zlo, zhi, xlo, xhi, ylo, yhi)
    ylo, yhi = _bwd_min_one(zlo, zhi, ylo, yhi, xlo, xhi)
    return _finish2(xlo, xhi, ylo, yhi, _empty(zlo, zhi))


# --------------------------------------------------------------------------
# unary operations: (zlo, zhi, xlo, xhi) -> (xlo, xhi)
# --------------------------------------------------------------------------

def bwd_neg(zlo, zhi, xlo, xhi):
    """``z = -x``: ``x ← x ∩ -z`` (exact)."""
    zlo, zhi, xlo, xhi = _prep(zlo, zhi, xlo, xhi)
    return _finish1(*intersect(xlo, xhi, *neg(zlo, zhi)), _empty(zlo, zhi))


def bwd_sqr(zlo, zhi, xlo, xhi):
    """``z = x²``: ``r = √(z ∩ [0, ∞))``, ``x ← hull((x ∩ r) ∪ (x ∩ -r))``."""
    zlo, zhi, xlo, xhi = _prep(zlo, zhi, xlo, xhi)
    rlo, rhi = sqrt(*_nonneg(zlo, zhi))
    return _finish1(*_two_branch(xlo, xhi, rlo, rhi), _empty(zlo, zhi))


def bwd_sqrt(zlo, zhi, xlo, xhi):
    """``z = √x``: ``x ← x ∩ [0, ∞) ∩ (z ∩ [0, ∞))²``."""
    zlo, zhi, xlo, xhi = _prep(zlo, zhi, xlo, xhi)
    slo, shi = sqr(*_nonneg(zlo, zhi))
    xlo, xhi = intersect(*_nonneg(xlo, xhi), slo, shi)
    return _finish1(xlo, xhi, _empty(zlo, zhi))


def bwd_exp(zlo, zhi, xlo, xhi):
    """``z = eˣ``: ``x ← x ∩ log(z ∩ (0, ∞))``."""
    zlo, zhi, xlo, xhi = _prep(zlo, zhi, xlo, xhi)
    return _finish1(*intersect(xlo, xhi, *log(zlo, zhi)), _empty(zlo, zhi))


def bwd_log(zlo, zhi, xlo, xhi):
    """``z = ln x``: ``x ← x ∩ exp(z)`` (``x > 0``, so ``x = [0, 0]`` is refuted)."""
    zlo, zhi, xlo, xhi = _prep(zlo, zhi, xlo, xhi)
    xlo, xhi = intersect(*_nonneg(xlo, xhi), *exp(zlo, zhi))
    return _finish1(xlo, xhi, _empty(zlo, zhi) | (xhi == 0.0))


def bwd_abs(zlo, zhi, xlo, xhi):
    """``z = |x|``: ``x ← hull((x ∩ z') ∪ (x ∩ -z'))`` with ``z' = z ∩ [0, ∞)`` (exact)."""
    zlo, zhi, xlo, xhi = _prep(zlo, zhi, xlo, xhi)
    rlo, rhi = _nonneg(zlo, zhi)
    return _finish1(*_two_branch(xlo, xhi, rlo, rhi), _empty(zlo, zhi))


def bwd_atan(zlo, zhi, xlo, xhi):
    """``z = atan x`` (``z ∈ (-π/2, π/2)``): ``x ← x ∩ [tan z̲, tan z̄]``, a bound being infinite
    where ``z`` reaches the asymptote."""
    zlo, zhi, xlo, xhi = _prep(zlo, zhi, xlo, xhi)
    hp_lo, hp_hi = HALF_PI                        # hp_lo < π/2 < hp_hi
    dead = _empty(zlo, zhi) | (zhi <= -hp_hi) | (zlo >= hp_hi)
    lo_fin = zlo >= -hp_lo                         # z̲ > -π/2 for sure: tan(z̲) is finite
    hi_fin = zhi <= hp_lo
    a = np.where(lo_fin, zlo, 0.0)
    b = np.where(hi_fin, zhi, 0.0)
    tlo, _ = tan(a, a)
    _, thi = tan(b, b)
    tlo = np.where(lo_fin, tlo, -_INF)
    thi = np.where(hi_fin, thi, _INF)
    return _finish1(*intersect(xlo, xhi, tlo, thi), dead)


def bwd_asin(zlo, zhi, xlo, xhi):
    """``z = asin x``: ``x ← x ∩ [-1, 1] ∩ sin(z ∩ [-π/2, π/2])``."""
    zlo, zhi, xlo, xhi = _prep(zlo, zhi, xlo, xhi)
    clo, chi = intersect(zlo, zhi, -HALF_PI[1], HALF_PI[1])
    xlo, xhi = intersect(*intersect(xlo, xhi, -1.0, 1.0), *sin(clo, chi))
    return _finish1(xlo, xhi, _empty(clo, chi))


def bwd_acos(zlo, zhi, xlo, xhi):
    """``z = acos x``: ``x ← x ∩ [-1, 1] ∩ cos(z ∩ [0, π])``."""
    zlo, zhi, xlo, xhi = _prep(zlo, zhi, xlo, xhi)
    clo, chi = intersect(zlo, zhi, 0.0, PI[1])
    xlo, xhi = intersect(*intersect(xlo, xhi, -1.0, 1.0), *cos(clo, chi))
    return _finish1(xlo, xhi, _empty(clo, chi))


# periodic functions ---------------------------------------------------------

def _bwd_periodic(xlo, xhi, base, pieces, period, span):
    """``x ∩ ⋃_k ⋃_(shift, sign) (shift + k·period + sign·base)``, hulled.

    ``base`` is the principal solution set (an interval), ``pieces`` a list of
    ``(shift interval, ±1)``; every piece of offset ``k`` lies in
    ``k·period + [span[0], span[1]]``. Elements of ``x`` that are unbounded,
    wider than :data:`TRIG_MAX_WIDTH` or beyond ``2**20`` are returned unchanged.
    """
    blo, bhi = base
    with np.errstate(over="ignore", invalid="ignore"):
        narrow = (xhi - xlo) <= TRIG_MAX_WIDTH
    ok = (np.isfinite(xlo) & np.isfinite(xhi) & (xlo <= xhi) & narrow
          & (np.maximum(np.abs(xlo), np.abs(xhi)) <= TRIG_MAX))
    a = np.where(ok, xlo, 0.0)
    # First offset whose pieces may reach x (with one to spare for rounding), and
    # enough offsets to cover a domain of the maximal width (plus margin).
    kmin = np.floor((a - span[1]) / period[0]) - 1.0
    count = int(math.ceil((TRIG_MAX_WIDTH + span[1] - span[0]) / period[0])) + 4
    # All offsets at once along a new leading axis: k has shape (count, *x.shape).
    k = kmin[None, ...] + np.arange(count, dtype=np.float64).reshape((count,) + (1,) * np.ndim(a))
    klo, khi = mul(k, k, period[0], period[1])
    nblo, nbhi = neg(blo, bhi)
    acc_lo = np.full(np.shape(a), _INF)
    acc_hi = np.full(np.shape(a), -_INF)
    for (slo, shi), sign in pieces:
        olo, ohi = add(klo, khi, slo, shi)
        plo, phi = add(olo, ohi, *((blo, bhi) if sign > 0 else (nblo, nbhi)))
        ilo, ihi = intersect(xlo, xhi, plo, phi)      # empty pieces are [+inf, -inf]: neutral below
        acc_lo = np.minimum(acc_lo, ilo.min(axis=0))
        acc_hi = np.maximum(acc_hi, ihi.max(axis=0))
    return np.where(ok, acc_lo, xlo), np.where(ok, acc_hi, xhi)


_ZERO = (0.0, 0.0)
_SIN_PIECES = ((_ZERO, 1), (PI, -1))    # [2kπ + asin z] ∪ [(2k+1)π - asin z]
_COS_PIECES = ((_ZERO, 1), (_ZERO, -1))  # [2kπ + acos z] ∪ [2kπ - acos z]
_TAN_PIECES = ((_ZERO, 1),)             # kπ + atan z


def bwd_sin(zlo, zhi, xlo, xhi):
    """``z = sin x``: ``x ← hull of x ∩ ([2kπ + α, 2kπ + β] ∪ [(2k+1)π - β, (2k+1)π - α])``
    with ``[α, β] = asin(z ∩ [-1, 1])``, over the periods meeting ``x``."""
    zlo, zhi, xlo, xhi = _prep(zlo, zhi, xlo, xhi)
    base = asin(zlo, zhi)                 # empty where z misses [-1, 1]
    xlo, xhi = _bwd_periodic(xlo, xhi, base, _SIN_PIECES, TWO_PI, (-math.pi / 2, 1.5 * math.pi))
    return _finish1(xlo, xhi, _empty(*base))


def bwd_cos(zlo, zhi, xlo, xhi):
    """``z = cos x``: ``x ← hull of x ∩ ([2kπ + α, 2kπ + β] ∪ [2kπ - β, 2kπ - α])``
    with ``[α, β] = acos(z ∩ [-1, 1])``, over the periods meeting ``x``."""
    zlo, zhi, xlo, xhi = _prep(zlo, zhi, xlo, xhi)
    base = acos(zlo, zhi)
    xlo, xhi = _bwd_periodic(xlo, xhi, base, _COS_PIECES, TWO_PI, (-math.pi, math.pi))
    return _finish1(xlo, xhi, _empty(*base))


def bwd_tan(zlo, zhi, xlo, xhi):
    """``z = tan x``: ``x ← hull of x ∩ (kπ + atan z)`` over the periods meeting ``x``."""
    zlo, zhi, xlo, xhi = _prep(zlo, zhi, xlo, xhi)
    base = atan(zlo, zhi)
    xlo, xhi = _bwd_periodic(xlo, xhi, base, _TAN_PIECES, PI, (-math.pi / 2, math.pi / 2))
    return _finish1(xlo, xhi, _empty(*base))


# powers ---------------------------------------------------------------------

def bwd_pow(zlo, zhi, xlo, xhi, n: int):
    """``z = xⁿ`` for an integer ``n``.

    * ``n = 0``: ``x`` is kept if ``1 ∈ z``, else empty (``x⁰ = 1`` for every real x);
    * even ``n > 0``: as :func:`bwd_sqr` with ``r = (z ∩ [0, ∞))^(1/n)``;
    * odd ``n > 0``: ``x ← x ∩`` signed root of ``z`` (monotone);
    * ``n < 0``: ``w = x^|n|`` with ``z·w = 1``: ``w ← (1 ÷ z) ∩ x^|n|`` (relational), then
      the rule for ``|n|``; ``x = 0`` is outside the domain.
    """
    n = int(n)
    zlo, zhi, xlo, xhi = _prep(zlo, zhi, xlo, xhi)
    zdead = _empty(zlo, zhi)
    if n == 0:
        return _finish1(xlo.copy(), xhi.copy(), zdead | ~((zlo <= 1.0) & (1.0 <= zhi)))
    if n == 1:
        return _finish1(*intersect(xlo, xhi, zlo, zhi), zdead)
    if n == 2:
        return bwd_sqr(zlo, zhi, xlo, xhi)
    if n < 0:
        m = -n
        wlo, whi = pow_int(xlo, xhi, m)
        one = np.ones(np.shape(zlo))
        wlo, whi = div_to(one, one, zlo, zhi, wlo, whi)
        xlo, xhi = bwd_pow(wlo, whi, xlo, xhi, m)
        return _finish1(xlo, xhi, zdead | ((xlo == 0.0) & (xhi == 0.0)))
    if n % 2 == 0:
        rlo, rhi = _root(*_nonneg(zlo, zhi), n)
        return _finish1(*_two_branch(xlo, xhi, rlo, rhi), zdead)
    plo, phi = _root(*_nonneg(zlo, zhi), n)
    nlo, nhi = neg(*_root(*_nonneg(*neg(zlo, zhi)), n))
    return _finish1(*intersect(xlo, xhi, *hull(plo, phi, nlo, nhi)), zdead)
