"""The single rounding choke point of the fast (float64) tier.

Python cannot switch the FPU rounding mode, so every bound is computed with
round-to-nearest and then moved outward:

* IEEE-754 ``+ - * /`` and ``sqrt`` are correctly rounded: the float result
  is within half an ulp of the exact value, so moving it at least one ulp
  toward -inf (lower bound) or +inf (upper bound) gives a rigorous enclosure.
  :func:`down` and :func:`up` move by 1 to 2 ulps with plain arithmetic
  (``x ∓ (|x| 2^-52 + 2^-1074)``), which numpy evaluates several times faster
  than ``nextafter`` on large batches.
* libm functions (``exp log sin cos tan atan asin acos``) are *not*
  guaranteed to be correctly rounded. Their results are moved outward by at
  least :data:`LIBM_ULPS` ulps. The assumption "numpy's float64 transcendental
  functions are accurate to better than ``LIBM_ULPS`` ulps" is checked against
  mpmath at 200 bits by ``tests/test_rounding.py``; on the proof tier the
  certificates are re-checked in arb (``intervalcdpr.rigorous``) and do not
  depend on it.
* Midpoint-radius arithmetic (float BLAS products with a-priori error bounds,
  :mod:`intervalcdpr.linalg`) needs upper bounds of sums and products of
  nonnegative floats and Higham's constant :func:`higham_gamma`; they are here
  too (:func:`up_nonneg`, :func:`up_sum_nonneg`, :func:`up_matmul_nonneg`).

No other module widens bounds; everything goes through these functions.

Two families, by cost and by what the caller guarantees:

* :func:`down`, :func:`up`, :func:`down_libm`, :func:`up_libm` take any
  float64 input (``±inf`` handled, floating-point warnings silenced);
* :func:`step_down`, :func:`step_up` (``k`` ulps, infinities handled),
  :func:`down_finite`, :func:`up_finite` and :func:`up_nonneg` are the raw
  kernels for hot loops: the caller holds ``np.errstate``, and the ``_finite``
  and ``_nonneg`` ones give NaN (never a wrong finite bound) where their input
  is an infinity they would have to move.
"""
from __future__ import annotations

import numpy as np

__all__ = [
    "LIBM_ULPS", "TINY", "down", "up", "down_libm", "up_libm", "step_down", "step_up",
    "down_finite", "up_finite", "up_nonneg", "up_sum_nonneg", "up_matmul_nonneg", "higham_gamma",
    "enclose_real",
]

#: Outward margin, in ulps, applied to libm results (see module docstring).
LIBM_ULPS = 4

#: The smallest subnormal float, 2^-1074: one ulp of the subnormal range.
TINY = 2.0 ** -1074

_NINF = -np.inf
_PINF = np.inf


def _quiet():
    # Overflow to inf and underflow are intended results here, not errors:
    # keep them silent even under np.seterr(all="raise").
    return np.errstate(over="ignore", under="ignore", invalid="ignore")


_EPS = 2.0 ** -52            # |x| * 2^-52 >= ulp(x) for every normal x
_MAX = float(np.finfo(np.float64).max)
_UP_FACTOR = 1.0 + 2.0 ** -51   # fl(x (1 + 2^-51)) >= x + ulp(x) for normal x >= 0
_UNIT_ROUNDOFF = 2.0 ** -53


def step_down(x: np.ndarray, k: int) -> np.ndarray:
    """A float at least ``k`` ulps below ``x`` (``+inf`` -> MAX; ``-inf`` and NaN stay).

    ``x - (k |x| 2^-52 + k 2^-1074)`` rounded to nearest: round-to-nearest is
    monotone and ``x - k ulp(x)`` is representable, so the result is at least
    ``k`` ulps below ``x``, without the cost of ``k`` ``nextafter`` calls.
    ``x`` must be a float64 array; the caller silences overflow (see :func:`down`).
    """
    return np.where(x == _PINF, _MAX, x - (np.abs(x) * (k * _EPS) + k * TINY))


def step_up(x: np.ndarray, k: int) -> np.ndarray:
    """A float at least ``k`` ulps above ``x`` (``-inf`` -> -MAX; ``+inf`` and NaN stay); see :func:`step_down`."""
    return np.where(x == _NINF, -_MAX, x + (np.abs(x) * (k * _EPS) + k * TINY))


def down(x: np.ndarray) -> np.ndarray:
    """A float strictly below ``x`` and at most 2 ulps below (``-inf`` stays, ``+inf`` becomes MAX).

    Valid as a lower bound for any quantity whose round-to-nearest value is
    ``x`` (an IEEE-exact operation: the error is at most half an ulp).
    Requires gradual underflow (numpy never flushes subnormals to zero).
    """
    with _quiet():
        return step_down(np.asarray(x, dtype=np.float64), 1)


def up(x: np.ndarray) -> np.ndarray:
    """A float strictly above ``x`` and at most 2 ulps above (``+inf`` stays, ``-inf`` becomes -MAX)."""
    with _quiet():
        return step_up(np.asarray(x, dtype=np.float64), 1)


def down_libm(x: np.ndarray) -> np.ndarray:
    """Lower bound for a libm result: at least ``LIBM_ULPS`` ulps below ``x``."""
    with _quiet():
        return step_down(np.asarray(x, dtype=np.float64), LIBM_ULPS)


def up_libm(x: np.ndarray) -> np.ndarray:
    """Upper bound for a libm result: at least ``LIBM_ULPS`` ulps above ``x``."""
    with _quiet():
        return step_up(np.asarray(x, dtype=np.float64), LIBM_ULPS)


def down_finite(x):
    """``x - d`` with ``d = fl(|x| 2^-52) + 2^-1074 >= ulp(x)``: a float ``<=`` every real whose
    round-to-nearest value is ``x``.

    The raw kernel of :func:`down` for hot loops: no conversion, no ``errstate``, and ``+inf``
    gives NaN (callers treat non-finite results as unbounded).
    """
    return x - (np.abs(x) * 2.0 ** -52 + TINY)


def up_finite(x):
    """``x + d`` with ``d = fl(|x| 2^-52) + 2^-1074 >= ulp(x)``: a float ``>=`` every real whose
    round-to-nearest value is ``x`` (``-inf`` gives NaN; see :func:`down_finite`)."""
    return x + (np.abs(x) * 2.0 ** -52 + TINY)


def up_nonneg(x):
    """A float ``>=`` every real whose round-to-nearest value is ``x``, for ``x >= 0`` (or +inf, NaN).

    ``fl(x (1 + 2^-51)) >= x + ulp(x)`` for normal ``x`` (``ulp(x) <= x 2^-52``), and adding the
    smallest subnormal covers the subnormal range; the rounding error of ``x`` was at most half an
    ulp. Two operations instead of the general :func:`up`.
    """
    return x * _UP_FACTOR + TINY


def up_sum_nonneg(terms):
    """Upper bound of the exact sum of a sequence of nonnegative float arrays (broadcast together).

    Each float addition is rounded up with :func:`up_nonneg`, left to right.
    """
    acc = terms[0]
    for t in terms[1:]:
        acc = up_nonneg(acc + t)
    return acc


def up_mul_nonneg(a, b):
    """Upper bound of the exact product ``a * b`` of nonnegative float arrays (broadcast together)."""
    return up_nonneg(a * b)


def higham_gamma(k: int) -> float:
    """``gamma_k = k u / (1 - k u)`` with ``u = 2^-53`` (Higham), rounded up generously.

    A sum of ``k`` products evaluated in floats has ``|fl - exact| <= gamma_k sum |terms|``
    (without underflow); for nonnegative terms ``exact <= fl / (1 - gamma_k) <= fl (1 + 2 gamma_k)``.
    """
    return 1.01 * k * _UNIT_ROUNDOFF / (1 - k * _UNIT_ROUNDOFF)


def up_matmul_nonneg(a, b):
    """Upper bound of the exact ``a @ b`` for nonnegative float arrays (``numpy.matmul`` shapes).

    For nonnegative terms ``fl(a b) >= exact (1 - gamma_k)``, so ``fl (1 + 2 gamma_{k+2})``
    rounded up, plus ``k`` subnormal units for underflow, is an upper bound. NaN and inf
    propagate (callers mask them).
    """
    k = a.shape[-1]
    with np.errstate(all="ignore"):
        return up_nonneg(up_nonneg(up_nonneg(a @ b) * (1 + 2 * higham_gamma(k + 2))) + k * TINY)


def _float_bracket(r) -> tuple[float, float]:
    """Floats ``lo <= r <= hi`` for an exact rational ``r`` (a Fraction)."""
    from fractions import Fraction

    try:
        f = float(r)
    except OverflowError:
        f = _PINF if r > 0 else _NINF
    if not np.isfinite(f):
        big = float(np.finfo(float).max)
        return (big, _PINF) if r > 0 else (_NINF, -big)
    ff = Fraction(f)
    if ff == r:
        return f, f
    if ff > r:
        return float(np.nextafter(f, _NINF)), f
    return f, float(np.nextafter(f, _PINF))


def enclose_real(value) -> tuple[float, float]:
    """Thinnest float interval ``[lo, hi]`` that contains an exact real number.

    ``value`` may be an ``int``, a ``fractions.Fraction``, a decimal or
    expression string (``"0.1"``, ``"sqrt(2)/2"``, ``"5*cos(pi/6)"``) or a
    sympy number. A value representable in binary64 gives a point interval;
    any other value gives the two adjacent floats around it (decimal strings
    are read as exact rationals, so ``"0.1"`` is not the float 0.1).
    """
    from fractions import Fraction

    import mpmath
    import sympy

    if isinstance(value, Fraction):
        return _float_bracket(value)
    if isinstance(value, float):
        if not np.isfinite(value):
            raise ValueError(f"not a finite real constant: {value!r}")
        return value, value
    expr = sympy.sympify(value, rational=True) if isinstance(value, str) else sympy.sympify(value)
    if not getattr(expr, "is_number", False) or expr.is_real is False or expr.has(sympy.zoo, sympy.nan, sympy.oo, -sympy.oo):
        raise ValueError(f"not a finite real constant: {value!r}")
    if isinstance(expr, sympy.Float):
        expr = sympy.Rational(expr)
    if expr.is_Rational:
        return _float_bracket(Fraction(int(expr.p), int(expr.q)))
    # Irrational (or not recognised as rational): a 300-bit approximation v
    # with |v - value| < 2^-250 |value|, and then the floats around it. The
    # side is decided only when v is clearly away from the nearest float.
    num = sympy.N(expr, 90)
    re_part, im_part = num.as_real_imag()
    # sympy leaves is_real undecided for e.g. sin(sqrt(cos(2))) (= 0.69 i): decide it numerically
    if im_part != 0 and abs(im_part) > sympy.Float(10) ** -80 * max(1, abs(re_part)):
        raise ValueError(f"not a finite real constant: {value!r} (its value is {sympy.N(expr, 6)})")
    with mpmath.workprec(300):
        v = mpmath.mpf(sympy.N(re_part, 90))
        if v == 0:
            # sympy could not prove it zero, and 90 digits do not separate it.
            tiny = float(np.nextafter(0.0, 1.0))
            return -tiny, tiny
        f = float(v)
        gap = mpmath.mpf(f) - v
        tol = abs(v) * mpmath.mpf(2) ** -240
        if gap > tol:
            return float(np.nextafter(f, _NINF)), f
        if gap < -tol:
            return f, float(np.nextafter(f, _PINF))
        return float(np.nextafter(f, _NINF)), float(np.nextafter(f, _PINF))
