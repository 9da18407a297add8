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

import functools
import math

import numpy as np

__all__ = [
    "LIBM_ULPS", "TINY", "down", "up", "down_libm", "up_libm", "step_down", "step_up",
    "down_finite", "up_finite", "up_nonneg", "up_sum_nonneg", "up_matmul_nonneg", "higham_gamma",
    "enclose_real", "step_down_scalar", "step_up_scalar", "min_scalar", "max_scalar",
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
    # the same expression as x - (|x| k 2^-52 + k 2^-1074) evaluated in one buffer: no temporaries
    # (HC4 calls it about 30 000 times per Berti search; 1.5x faster than the expression at 4 000
    # elements, the same floats)
    d = np.abs(x, out=np.empty_like(x))
    d *= k * _EPS
    d += k * TINY
    np.subtract(x, d, out=d)
    np.copyto(d, _MAX, where=x == _PINF)
    return d


def step_up(x: np.ndarray, k: int) -> np.ndarray:
    """A float at least ``k`` ulps above ``x`` (``-inf`` -> -MAX; ``+inf`` and NaN stay); see :func:`step_down`."""
    d = np.abs(x, out=np.empty_like(x))
    d *= k * _EPS
    d += k * TINY
    np.add(x, d, out=d)
    np.copyto(d, -_MAX, where=x == _NINF)
    return d


def step_down_scalar(x: float, k: int) -> float:
    """:func:`step_down` of one float: the same operations in the same order, so the same result.

    One of the scalar kernels of the compiled tier (:mod:`intervalcdpr.compiled` compiles them with
    numba, without fast-math, so no operation is fused or reordered); plain Python here, so they are
    tested against the array kernels directly.
    """
    if x == _PINF:
        return _MAX
    return x - (abs(x) * (k * _EPS) + k * TINY)


def step_up_scalar(x: float, k: int) -> float:
    """:func:`step_up` of one float (see :func:`step_down_scalar`)."""
    if x == _NINF:
        return -_MAX
    return x + (abs(x) * (k * _EPS) + k * TINY)


def min_scalar(a: float, b: float) -> float:
    """``numpy.minimum`` of two floats: NaN if either is, else ``a if a < b else b`` (so of two
    zeros the second, as numpy's kernels return)."""
    if a < b or a != a:
        return a
    return b


def max_scalar(a: float, b: float) -> float:
    """``numpy.maximum`` of two floats (see :func:`min_scalar`)."""
    if a > b or a != a:
        return a
    return b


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


#: Working precisions (bits) tried by :func:`enclose_real`, doubling from the first to the cap.
ENCLOSE_PREC_START = 128
ENCLOSE_PREC_CAP = 4096
#: Largest expression tree (number of nodes) :func:`enclose_real` evaluates.
ENCLOSE_MAX_NODES = 20_000


def enclose_real(value) -> tuple[float, float]:
    """A float interval ``[lo, hi]`` that contains an exact real number, thinnest when decidable.

    ``value`` may be an ``int``, a ``fractions.Fraction``, a float, a decimal or
    expression string (``"0.1"``, ``"sqrt(2)/2"``, ``"5*cos(pi/6)"``) or a
    sympy number. A rational representable in binary64 gives a point interval,
    any other rational the two adjacent floats around it (decimal strings are
    read as exact rationals, so ``"0.1"`` is not the float 0.1).

    Any other constant is evaluated in complex ball arithmetic (arb's ``acb``,
    every operation with a rigorous error bound) at ``ENCLOSE_PREC_START`` bits,
    doubling up to ``ENCLOSE_PREC_CAP``, until the floats around the ball's real
    part are adjacent (or equal). The result always contains every point of the
    last ball, so it holds the value whatever sympy could or could not simplify:
    a constant that is exactly 0 without sympy seeing it
    (``cos(pi/7) - cos(2*pi/7) + cos(3*pi/7) - 1/2``) gives an interval containing 0,
    and one whose float bracket is still undecided at the cap (an irrational-looking
    expression of a float, e.g. ``log(8)/log(2)``) gives the floats around the ball,
    a few ulps wide. A ball whose imaginary part excludes 0 proves the constant is not
    real (``ValueError``); intermediate complex values are fine (``cos(sqrt(cos(2)))``
    is real). Raises ``ValueError`` for non-constants, non-finite or non-real values,
    and trees of more than ``ENCLOSE_MAX_NODES`` nodes (bounded work).
    """
    from fractions import Fraction

    import sympy

    if isinstance(value, Fraction):
        return _float_bracket(value)
    if isinstance(value, float):
        if not np.isfinite(value):
            raise ValueError(f"not a finite real constant: {value!r}")
        return value, value
    expr = sympy.sympify(value, rational=True) if isinstance(value, str) else sympy.sympify(value)
    if isinstance(expr, sympy.Basic):
        nodes = sum(1 for _ in sympy.preorder_traversal(expr))
        if nodes > ENCLOSE_MAX_NODES:
            raise ValueError(f"constant expression too large to enclose ({nodes} nodes > {ENCLOSE_MAX_NODES})")
    if not getattr(expr, "is_number", False) or expr.is_real is False or expr.has(sympy.zoo, sympy.nan, sympy.oo, -sympy.oo):
        raise ValueError(f"not a finite real constant: {value!r}")
    if isinstance(expr, sympy.Float):
        expr = sympy.Rational(expr)
    if expr.is_Rational:
        return _float_bracket(Fraction(int(expr.p), int(expr.q)))
    return _enclose_by_balls(expr, value)


def _enclose_by_balls(expr, value) -> tuple[float, float]:
    """:func:`enclose_real` of a non-rational constant: ball evaluations at doubling precision."""
    from flint import ctx

    prec, old = ENCLOSE_PREC_START, ctx.prec
    try:
        while True:
            ctx.prec = prec
            try:
                z = _acb_value(expr, {})
            except (ArithmeticError, RecursionError, ValueError) as exc:
                raise ValueError(f"cannot enclose the constant {value!r} ({exc})") from exc
            if not z.is_finite():
                raise ValueError(f"not a finite real constant: {value!r}")
            if not z.imag.contains(0):
                raise ValueError(f"not a finite real constant: {value!r} (its value is {z.mid().str(6, radius=False)})")
            lo, hi = _ball_floats(z.real)
            if lo == hi or hi == math.nextafter(lo, _PINF) or prec >= ENCLOSE_PREC_CAP:
                return lo, hi
            prec *= 2
    finally:
        ctx.prec = old


def _ball_floats(x) -> tuple[float, float]:
    """Floats ``lo <= x.lower()`` and ``hi >= x.upper()`` for a finite real arb ball ``x``."""
    return _float_bracket(_arb_point_fraction(x.lower()))[0], _float_bracket(_arb_point_fraction(x.upper()))[1]


def _arb_point_fraction(p):
    """The exact value of an arb ball of radius 0, as a Fraction."""
    from fractions import Fraction

    man, exp = p.mid().man_exp()
    return Fraction(int(man) << int(exp)) if exp >= 0 else Fraction(int(man), 1 << -int(exp))


def _acb_value(e, memo: dict):
    """An acb ball containing the exact value of the sympy constant ``e`` at ``flint.ctx.prec`` bits.

    Principal branches, as sympy's; ``ValueError`` for a node without a ball kernel here.
    """
    import sympy
    from flint import acb, arb

    v = memo.get(e)
    if v is not None:
        return v
    if e.is_Integer:
        v = acb(arb(int(e)))
    elif e.is_Rational:
        v = acb(arb(int(e.p)) / arb(int(e.q)))
    elif e.is_Float:
        v = _acb_value(sympy.Rational(e), memo)        # its exact binary value
    elif e is sympy.S.Pi:
        v = acb(arb.pi())
    elif e is sympy.S.Exp1:
        v = acb(arb(1).exp())
    elif e is sympy.S.ImaginaryUnit:
        v = acb(0, 1)
    elif e.is_Add:
        v = acb(0)
        for a in e.args:
            v = v + _acb_value(a, memo)
    elif e.is_Mul:
        v = acb(1)
        for a in e.args:
            v = v * _acb_value(a, memo)
    elif e.is_Pow:
        base, ex = e.args
        b = _acb_value(base, memo)
        if ex.is_Integer:
            v = b ** int(ex)
        elif ex.is_Rational and ex.q == 2:
            v = b.sqrt() ** int(ex.p)
        else:
            v = (_acb_value(ex, memo) * b.log()).exp()
    elif isinstance(e, sympy.atan2):
        # real arguments only; the branch cut (y = 0, x < 0) gives a wide ball there
        y, x = (_acb_value(a, memo) for a in e.args)
        if not (y.imag.contains(0) and x.imag.contains(0)):
            raise ValueError("atan2 of a non-real argument")
        v = acb(arb.atan2(y.real, x.real))
    elif isinstance(e, sympy.Function) and e.func in _acb_functions() and len(e.args) == 1:
        v = _acb_functions()[e.func](_acb_value(e.args[0], memo))
    else:
        raise ValueError(f"no ball kernel for {type(e).__name__}")
    memo[e] = v
    return v


def _acb_abs(z):
    """``|z|`` as an acb ball (real)."""
    from flint import acb

    return acb(abs(z))


@functools.cache
def _acb_functions() -> dict:
    """The sympy functions with an acb ball kernel (principal branches)."""
    import sympy
    from flint import acb

    return {sympy.exp: acb.exp, sympy.log: acb.log, sympy.sin: acb.sin, sympy.cos: acb.cos, sympy.tan: acb.tan,
            sympy.asin: acb.asin, sympy.acos: acb.acos, sympy.atan: acb.atan, sympy.sinh: acb.sinh,
            sympy.cosh: acb.cosh, sympy.tanh: acb.tanh, sympy.asinh: acb.asinh, sympy.acosh: acb.acosh,
            sympy.atanh: acb.atanh, sympy.Abs: _acb_abs}
