"""Proof tier: certificates re-checked in arb ball arithmetic (python-flint).

This module is the second of the two rounding tiers (ARCHITECTURE.md,
"Rounding and rigor, in two tiers"). It shares no code with the float tier:
it does not import :mod:`intervalcdpr.interval`, ``expr``, ``contractors`` or
``krawczyk``. Expressions are taken as sympy trees and evaluated by a small
evaluator of its own in which every operation is an arb operation (ball
arithmetic with rigorous error bounds at ``prec`` bits). numpy is used only
to hold inputs and to compute the float preconditioner ``Y``, which needs no
rigour (any matrix gives a valid Krawczyk operator).

Contract
--------
Let ``f : R^d -> R^d`` be the *exact* system given by the sympy expressions
(constants exact: ``sqrt(2)/2``, ``pi``, Rationals; a sympy ``Float`` stands
for its exact binary value), and let ``X = [lo, hi]`` be the closed box with
the exact float64 endpoints.

* :meth:`ArbSystem.krawczyk_check` returns ``proven=True`` only if, with every
  operation in ball arithmetic, ``f`` is defined on ``X`` and (Lipschitz,
  piecewise C^1) with an enclosure ``J(X)`` of its Jacobian (or Clarke
  generalised Jacobian, for ``Abs``/``Min``/``Max``), and

      K(X) = y - Y f(y) + (I - Y J(X)) (X - y)  lies strictly inside (lo, hi)

  (PROBLEMS.md §2.5). By the Krawczyk theorem (Moore's uniqueness test) ``f``
  then has **exactly one zero in the closed box** ``[lo, hi]``, and that zero
  lies in ``K(X)``; ``k_lo``/``k_hi`` are float bounds of ``K(X)`` rounded
  outward. ``y`` is the exact midpoint of ``[lo, hi]``. Technically the
  operator is applied to an arb ball ``X' ⊇ [lo, hi]`` (python-flint rounds
  ball radii up by ~2^-30 relative); ``K(X') ⊂ (lo, hi) ⊂ int X'`` gives a
  unique zero in ``X'``, which lies in ``(lo, hi)`` - so the statement about
  ``[lo, hi]`` holds as written.
* ``proven=False`` proves nothing (the box may or may not hold zeros),
  except that ``no_zero=True`` proves that ``[lo, hi]`` holds no zero.
* :meth:`ArbSystem.contains_zero_certainly_not` returning True proves that
  no point of ``[lo, hi]`` at which every ``f_i`` is defined is a zero of
  ``f`` (IEEE 1788 set-based flavour, as in the float tier: ``sqrt``, ``log``,
  ``asin``, ``acos`` and fractional powers act on their argument intersected
  with their domain). False proves nothing.
* No check raises on bad boxes: NaN endpoints, infinite endpoints, empty
  boxes (``lo > hi``), expressions undefined on the box (``log`` of a ball
  containing 0, ``sqrt`` of a negative ball, a pole of ``tan``, division by
  a ball containing 0) all give "not proven" with a ``reason``. Bad *shapes*
  and unsupported expressions raise ``ValueError`` (at construction).

Precision is passed in (``ArbSystem(..., prec=128)``, overridable per call
with ``prec=``); each call sets ``flint.ctx.prec`` inside
:func:`working_precision` and restores it afterwards. Nothing is changed at
import. ``flint.ctx`` is process-global: do not call concurrently from
threads with different precisions (processes, as used by joblib/loky and
Dask, are fine).

Example
-------
>>> import sympy as sp
>>> x, y = sp.symbols("x y", real=True)
>>> system = ArbSystem([x**2 + y**2 - 1, x - y], [x, y])
>>> r = 0.7071067811865476                    # float near 1/sqrt(2)
>>> system.krawczyk_check([r - 1e-9, r - 1e-9], [r + 1e-9, r + 1e-9]).proven
True
>>> system.krawczyk_check([-2.0, -2.0], [2.0, 2.0]).proven    # two roots inside
False
>>> system.contains_zero_certainly_not([0.1, 0.1], [0.3, 0.3])
True
"""
from __future__ import annotations

import math
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Callable, Iterator, Sequence

import numpy as np
import sympy as sp
from flint import arb, arb_mat, ctx

__all__ = ["ArbSystem", "ArbProgram", "KrawczykProof", "working_precision", "F_STRICT", "J_STRICT", "SET_BASED"]

# exact constants (arb of an integer is exact whatever ctx.prec is)
_ZERO = arb(0)
_ONE = arb(1)
_MONE = arb(-1)
_NAN = arb("nan")

#: Mantissa bits enough to add two float64 exactly (exponents span 2^-1074..2^1023).
_BOX_PREC = 2200
#: Relative accuracy (bits) above which a native ball product is as tight as interval hulls.
_NARROW_BITS = 20
#: Absolute radius below which trig functions use the native arb ball routine.
_TRIG_NARROW = 2.0 ** -20

# evaluation modes of an ArbProgram
#: f for Krawczyk: undefined anywhere on the ball -> nan; jumps (sign) -> nan.
F_STRICT = 0
#: Jacobian: as F_STRICT, but sign/Heaviside enclose the Clarke gradient.
J_STRICT = 1
#: Set-based flavour: domain functions act on the argument ∩ domain (None where defined nowhere).
SET_BASED = 2


class _Empty(Exception):
    """Raised inside a set-based evaluation when a sub-expression has no defined point."""


@contextmanager
def working_precision(prec: int) -> Iterator[None]:
    """Set ``flint.ctx.prec`` to ``prec`` bits for the block, restoring the old value after."""
    old = ctx.prec
    ctx.prec = int(prec)
    try:
        yield
    finally:
        ctx.prec = old


# --------------------------------------------------------------------------
# interval-tight kernels on arb balls (all sound; ball results may be wider)
# --------------------------------------------------------------------------

def _hull(*balls: arb) -> arb:
    u = balls[0]
    for b in balls[1:]:
        u = u.union(b)
    return u


def _narrow(a: arb) -> bool:
    return a.rel_accuracy_bits() >= _NARROW_BITS


def _mul(a: arb, b: arb) -> arb:
    if a.is_exact() or b.is_exact() or (_narrow(a) and _narrow(b)):
        return a * b
    if not (a.is_finite() and b.is_finite()):
        return _NAN
    al, ah, bl, bh = a.lower(), a.upper(), b.lower(), b.upper()
    return _hull(al * bl, al * bh, ah * bl, ah * bh)


def _recip(b: arb) -> arb:
    if b.is_exact() or _narrow(b):
        return _ONE / b                      # nan if b contains 0
    if not b.is_finite():
        return _NAN
    bl, bh = b.lower(), b.upper()
    if bl > 0 or bh < 0:
        return (_ONE / bl).union(_ONE / bh)
    return _NAN


def _ipow_point(p: arb, n: int) -> arb:
    """p**n for n >= 1 by binary powering (arb's ``**`` uses exp/log and gives nan for p < 0)."""
    result = None
    while True:
        if n & 1:
            result = p if result is None else result * p
        n >>= 1
        if not n:
            return result
        p = p * p


def _ipow(x: arb, n: int) -> arb:
    """x**n for an integer n >= 1, as the tight hull over the ball's endpoints."""
    if n == 1:
        return x
    if x.is_exact():
        return _ipow_point(x, n)
    if not x.is_finite():
        return _NAN
    lo, hi = x.lower(), x.upper()
    plo, phi = _ipow_point(lo, n), _ipow_point(hi, n)
    if n % 2 == 1 or lo >= 0 or hi <= 0:
        return plo.union(phi)
    return _hull(_ZERO, plo, phi).nonnegative_part()


def _pow_int(x: arb, n: int) -> arb:
    if n == 0:
        return _ONE
    if n > 0:
        return _ipow(x, n)
    return _recip(_ipow(x, -n))


def _monotone(x: arb, g: Callable[[arb], arb], lo: arb | None = None, hi: arb | None = None) -> arb:
    """Hull of g over [lo, hi] (default: the ball's bounds) for a monotone g."""
    if lo is None:
        if x.is_exact():
            return g(x)
        if not x.is_finite():
            return _NAN
        lo, hi = x.lower(), x.upper()
    return g(lo).union(g(hi))


def _exp(x: arb, mode: int) -> arb:
    return _monotone(x, arb.exp)


def _atan(x: arb, mode: int) -> arb:
    return _monotone(x, arb.atan)


def _sinh(x: arb, mode: int) -> arb:
    return _monotone(x, arb.sinh)


def _tanh(x: arb, mode: int) -> arb:
    return _monotone(x, arb.tanh)


def _cosh(x: arb, mode: int) -> arb:
    return _monotone(_abs(x, mode), arb.cosh)


def _sqrt_pt(p: arb) -> arb:
    return p.sqrt()


def _root_fn(q: int) -> Callable[[arb], arb]:
    def root(p: arb) -> arb:
        return _ZERO if p.is_zero() else p.root(q)   # arb(0).root(q) is nan in flint
    return root


def _on_domain(x: arb, mode: int, g: Callable[[arb], arb], dlo: arb | None, dhi: arb | None,
               open_lo: bool = False) -> arb:
    """g (monotone) on the domain [dlo, dhi] (or (dlo, ...) if open_lo); None = unbounded side."""
    if not x.is_finite():
        return _NAN
    lo, hi = (x, x) if x.is_exact() else (x.lower(), x.upper())
    below = dlo is not None and (lo <= dlo if open_lo else lo < dlo)
    above = dhi is not None and hi > dhi
    if below or above:
        if mode != SET_BASED:
            return _NAN
        if (dlo is not None and (hi <= dlo if open_lo else hi < dlo)) or (dhi is not None and lo > dhi):
            raise _Empty
        if below:
            if open_lo:
                return _NAN                  # unbounded below near an open end (log near 0)
            lo = dlo
        if above:
            hi = dhi
    if lo is hi:
        return g(lo)
    return g(lo).union(g(hi))


def _sqrt(x: arb, mode: int) -> arb:
    return _on_domain(x, mode, _sqrt_pt, _ZERO, None)


def _log(x: arb, mode: int) -> arb:
    return _on_domain(x, mode, arb.log, _ZERO, None, open_lo=True)


def _asin(x: arb, mode: int) -> arb:
    return _on_domain(x, mode, arb.asin, _MONE, _ONE)


def _acos(x: arb, mode: int) -> arb:
    return _on_domain(x, mode, arb.acos, _MONE, _ONE)


def _may_hit(lo: arb, hi: arb, offset: arb, period: arb) -> bool:
    """False only if [lo, hi] certainly contains no point offset + k*period (k integer)."""
    a = (lo - offset) / period
    b = (hi - offset) / period
    n = a.mid().floor()
    return not (a > n and b < n + 1)


def _trig_wide(x: arb, g: Callable[[arb], arb], max_at: arb, min_at: arb) -> arb:
    lo, hi = x.lower(), x.upper()
    two_pi = 2 * arb.pi()
    parts = [g(lo), g(hi)]
    if _may_hit(lo, hi, max_at, two_pi):
        parts.append(_ONE)
    if _may_hit(lo, hi, min_at, two_pi):
        parts.append(_MONE)
    return _hull(*parts)


def _sin(x: arb, mode: int) -> arb:
    if not x.is_finite():
        return _NAN
    if x.is_exact() or x.rad() < _TRIG_NARROW:
        return x.sin()
    half_pi = arb.pi() / 2
    return _trig_wide(x, arb.sin, half_pi, -half_pi)


def _cos(x: arb, mode: int) -> arb:
    if not x.is_finite():
        return _NAN
    if x.is_exact() or x.rad() < _TRIG_NARROW:
        return x.cos()
    return _trig_wide(x, arb.cos, _ZERO, arb.pi())


def _tan(x: arb, mode: int) -> arb:
    if not x.is_finite():
        return _NAN
    if x.is_exact() or x.rad() < _TRIG_NARROW:
        return x.tan()                        # nan when the ball meets a pole
    lo, hi = x.lower(), x.upper()
    pi = arb.pi()
    if _may_hit(lo, hi, pi / 2, pi):
        return _NAN
    return lo.tan().union(hi.tan())


def _abs(x: arb, mode: int = F_STRICT) -> arb:
    if not x.is_finite():
        return _NAN
    if x >= 0:
        return x
    if x <= 0:
        return -x
    lo, hi = x.lower(), x.upper()
    return _ZERO.union((-lo).max(hi)).nonnegative_part()


def _sign(x: arb, mode: int) -> arb:
    if not x.is_finite():
        return _NAN
    if x > 0:
        return _ONE
    if x < 0:
        return _MONE
    if x.is_zero():
        return _ZERO
    if mode == F_STRICT:
        return _NAN                           # jump inside the ball: f not continuous
    return _MONE.union(_ONE)                  # Clarke gradient of |.| at 0 / range of sign


def _min(args: Sequence[arb]) -> arb:
    for a in args:
        if not a.is_finite():
            return _NAN
    lo, hi = args[0].lower(), args[0].upper()
    for a in args[1:]:
        lo, hi = lo.min(a.lower()), hi.min(a.upper())
    return lo.union(hi)


def _max(args: Sequence[arb]) -> arb:
    for a in args:
        if not a.is_finite():
            return _NAN
    lo, hi = args[0].lower(), args[0].upper()
    for a in args[1:]:
        lo, hi = lo.max(a.lower()), hi.max(a.upper())
    return lo.union(hi)


_UNARY = {
    sp.exp: _exp, sp.log: _log, sp.sin: _sin, sp.cos: _cos, sp.tan: _tan,
    sp.atan: _atan, sp.asin: _asin, sp.acos: _acos, sp.Abs: _abs,
    sp.sinh: _sinh, sp.cosh: _cosh, sp.tanh: _tanh, sp.sign: _sign,
}


# --------------------------------------------------------------------------
# compiler: sympy tree -> nested closures over a register list
# --------------------------------------------------------------------------

Closure = Callable[[list], arb]


def _per_prec(make: Callable[[], arb]) -> Closure:
    """A constant, computed once per working precision."""
    cache: dict[int, arb] = {}

    def const(r: list) -> arb:
        p = ctx.prec
        v = cache.get(p)
        if v is None:
            v = cache[p] = make()
        return v
    return const


def _exact_rational(p: int, q: int) -> Closure:
    if q == 1:
        c = arb(p)
        return lambda r: c
    return _per_prec(lambda: arb(p) / arb(q))


def _compile_number(e: sp.Expr) -> Closure:
    if e.is_Integer:
        c = arb(int(e))
        return lambda r: c
    if e.is_Rational:
        return _exact_rational(int(e.p), int(e.q))
    if e.is_Float:
        if not e.is_finite:
            raise ValueError(f"non-finite constant {e}")
        sign, man, exp, _ = e._mpf_
        man = -man if sign else man
        if exp >= 0:
            return _exact_rational(man << exp, 1)
        return _exact_rational(man, 1 << -exp)    # exact when man fits in prec (always at 53 bits)
    if e is sp.S.Pi:
        return _per_prec(arb.pi)
    if e is sp.S.Exp1:
        return _per_prec(lambda: _ONE.exp())
    raise ValueError(f"unsupported constant {e!r}")


def _float_as_rational(e: sp.Float) -> tuple[int, int]:
    sign, man, exp, _ = e._mpf_
    man = -man if sign else man
    if exp >= 0:
        return man << exp, 1
    g = math.gcd(man, 1 << -exp)
    return man // g, (1 << -exp) // g


class _Compiler:
    def __init__(self, index: dict, mode: int):
        self.index = index
        self.mode = mode

    def __call__(self, e: sp.Expr) -> Closure:
        if e.is_Symbol:
            if e not in self.index:
                raise ValueError(f"free symbol {e} is not one of the system's variables")
            i = self.index[e]
            if self.mode == SET_BASED:
                def reg(r: list) -> arb:
                    v = r[i]
                    if v is None:
                        raise _Empty
                    return v
                return reg
            return lambda r: r[i]
        if e.is_Number or e.is_NumberSymbol:
            return _compile_number(e)
        if not e.free_symbols:
            return _per_prec_closure(self._compile(e))
        return self._compile(e)

    def _compile(self, e: sp.Expr) -> Closure:
        mode = self.mode
        if e.is_Number or e.is_NumberSymbol:
            return _compile_number(e)
        if e.is_Add:
            fs = [self(a) for a in e.args]
            if len(fs) == 2:
                f0, f1 = fs
                return lambda r: f0(r) + f1(r)

            def add(r: list) -> arb:
                s = fs[0](r)
                for f in fs[1:]:
                    s = s + f(r)
                return s
            return add
        if e.is_Mul:
            args = list(e.args)
            neg = False
            if args[0] is sp.S.NegativeOne:
                neg, args = True, args[1:]
            fs = [self(a) for a in args]
            if len(fs) == 1:
                f0 = fs[0]
                return (lambda r: -f0(r)) if neg else f0

            def mul(r: list) -> arb:
                p = fs[0](r)
                for f in fs[1:]:
                    p = _mul(p, f(r))
                return -p if neg else p
            return mul
        if e.is_Pow:
            return self._pow(e)
        if isinstance(e, sp.Heaviside):
            return self._heaviside(e)
        if isinstance(e, (sp.Min, sp.Max)):
            fs = [self(a) for a in e.args]
            kernel = _min if isinstance(e, sp.Min) else _max
            return lambda r: kernel([f(r) for f in fs])
        if isinstance(e, sp.Function) and e.func in _UNARY:
            if len(e.args) != 1:
                raise ValueError(f"unsupported call {e}")
            kernel = _UNARY[e.func]
            f0 = self(e.args[0])
            return lambda r: kernel(f0(r), mode)
        raise ValueError(f"unsupported expression node {type(e).__name__}: {e}")

    def _heaviside(self, e: sp.Expr) -> Closure:
        mode = self.mode
        f0 = self(e.args[0])
        h0 = e.args[1] if len(e.args) > 1 else sp.Rational(1, 2)
        c0 = _compile_number(h0) if h0.is_Number else None
        if c0 is None:
            raise ValueError(f"unsupported Heaviside value at 0: {h0}")

        def heaviside(r: list) -> arb:
            x = f0(r)
            if not x.is_finite():
                return _NAN
            if x > 0:
                return _ONE
            if x < 0:
                return _ZERO
            if x.is_zero():
                return c0(r)
            if mode == F_STRICT:
                return _NAN
            return _hull(_ZERO, _ONE, c0(r))
        return heaviside

    def _pow(self, e: sp.Expr) -> Closure:
        mode = self.mode
        base, ex = e.args
        fb = self(base)
        if ex.is_Float:
            p, q = _float_as_rational(ex)
            ex = sp.Rational(p, q)
        if ex.is_Integer:
            n = int(ex)
            return lambda r: _pow_int(fb(r), n)
        if ex.is_Rational:
            p, q = int(ex.p), int(ex.q)
            if q == 2:
                return lambda r: _pow_int(_sqrt(fb(r), mode), p)
            root = _root_fn(q)
            return lambda r: _pow_int(_on_domain(fb(r), mode, root, _ZERO, None), p)
        fe = self(ex)
        # general real power: base**ex = exp(ex*log(base)), defined for base > 0
        return lambda r: _exp(_mul(fe(r), _log(fb(r), mode)), mode)


def _per_prec_closure(f: Closure) -> Closure:
    cache: dict[int, arb] = {}

    def const(r: list) -> arb:
        p = ctx.prec
        v = cache.get(p)
        if v is None:
            v = cache[p] = f(r)                # _Empty propagates and is not cached
        return v
    return const


class ArbProgram:
    """Shared-subexpression program evaluating a list of sympy expressions at once in arb.

    ``ArbProgram(exprs, symbols, mode)(xs)`` returns one arb ball per expression that contains
    its value at every point of the balls ``xs`` (one per symbol), at the working precision;
    ``mode`` is :data:`F_STRICT`, :data:`J_STRICT` or :data:`SET_BASED` (what an expression
    undefined somewhere on the balls gives: nan, or in the set-based mode the enclosure over the
    defined points, None where there is none).
    """

    def __init__(self, exprs: Sequence[sp.Expr], symbols: Sequence[sp.Symbol], mode: int):
        self.mode = mode
        self.d = len(symbols)
        temps = sp.numbered_symbols("_t", cls=sp.Dummy)
        repl, reduced = sp.cse(list(exprs), symbols=temps)
        index = {s: i for i, s in enumerate(symbols)}
        comp = _Compiler(index, mode)
        self.steps: list[Closure] = []
        for k, (t, sub) in enumerate(repl):
            self.steps.append(comp(sub))
            index[t] = self.d + k
        self.outs = [comp(e) for e in reduced]

    def __call__(self, xs: Sequence[arb]) -> list:
        r = list(xs) + [None] * len(self.steps)
        d = self.d
        if self.mode != SET_BASED:
            for k, f in enumerate(self.steps):
                r[d + k] = f(r)
            return [f(r) for f in self.outs]
        for k, f in enumerate(self.steps):
            try:
                r[d + k] = f(r)
            except _Empty:
                r[d + k] = None
        out = []
        for f in self.outs:
            try:
                out.append(f(r))
            except _Empty:
                out.append(None)              # None: defined nowhere on the box
        return out


# --------------------------------------------------------------------------
# boxes and results
# --------------------------------------------------------------------------

def _float_down(a: arb) -> float:
    """Largest-ish float <= every point of the exact arb ``a`` (a lower bound)."""
    f = float(a)
    if math.isnan(f):
        return -math.inf
    for _ in range(8):
        if arb(f) <= a:
            return f
        f = math.nextafter(f, -math.inf)
    return -math.inf


def _float_up(a: arb) -> float:
    f = float(a)
    if math.isnan(f):
        return math.inf
    for _ in range(8):
        if arb(f) >= a:
            return f
        f = math.nextafter(f, math.inf)
    return math.inf


def _make_box(lo: np.ndarray, hi: np.ndarray) -> tuple[list, list]:
    """Balls X_i ⊇ [lo_i, hi_i] with exact midpoints y_i = (lo_i + hi_i)/2."""
    X, y = [], []
    with working_precision(_BOX_PREC):
        for a, b in zip(lo.tolist(), hi.tolist()):
            m = (arb(a) + arb(b)) / 2         # exact at 2200 bits
            rad = arb(b) - m                  # exact, >= 0
            X.append(arb(m, rad))             # flint rounds the radius up (~2^-30 rel.)
            y.append(m)
    return X, y


@dataclass(frozen=True)
class KrawczykProof:
    """Outcome of :meth:`ArbSystem.krawczyk_check`.

    ``proven``: True iff the exact system has exactly one zero in the closed
    box ``[lo, hi]`` (Krawczyk: ``K(X) ⊂ int X`` in ball arithmetic).
    ``k_lo``, ``k_hi``: float64 outward bounds of ``K(X)`` (every zero of f in
    the box lies in them); ``-inf``/``+inf`` when K could not be formed.
    ``reason``: why not proven ("" when proven).
    ``no_zero``: True proves the box holds no zero (``K(X) ∩ X = ∅`` or some
    ``f_i(X)`` excludes 0); False proves nothing.
    """

    proven: bool
    k_lo: np.ndarray
    k_hi: np.ndarray
    reason: str = ""
    no_zero: bool = False


def _box_problem(lo: np.ndarray, hi: np.ndarray) -> str:
    if np.isnan(lo).any() or np.isnan(hi).any():
        return "box has a NaN endpoint"
    if (lo > hi).any():
        return "empty box (lo > hi)"
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
        return "box has an infinite endpoint"
    return ""


def _all_finite(vals) -> bool:
    return all(v is not None and v.is_finite() for v in vals)


# --------------------------------------------------------------------------
# the system
# --------------------------------------------------------------------------

class ArbSystem:
    """A square system ``f(x) = 0`` re-checked in arb ball arithmetic.

    Parameters
    ----------
    exprs : sequence of sympy expressions (``Eq(a, b)`` is taken as ``a - b``),
        one per variable. Supported: numbers (Integer, Rational, Float as its
        exact binary value, ``pi``, ``E``), ``+``, ``*``, powers with integer,
        rational (``x**(1/2)`` = sqrt, ``x**(p/q)`` for ``x >= 0``) or general
        exponent (``b**e = exp(e log b)``, ``b > 0``), and ``sin cos tan exp log
        atan asin acos sinh cosh tanh Abs Min Max`` (``sign``/``Heaviside``
        appear in derivatives). Anything else raises ``ValueError``.
    symbols : the variables, in box coordinate order. They are replaced by real
        symbols, so the system is the expression as sympy holds it for real
        variables (sympy may auto-simplify, e.g. ``sqrt(x**2)`` to ``Abs(x)``).
    prec : working precision in bits (default 128). 53 is enough for most
        certificates; raise it only if a tight box fails by rounding.

    The Jacobian is built once with ``sympy.diff``; ``f`` and ``J`` are
    compiled once to closures (with common subexpressions shared).
    """

    def __init__(self, exprs: Sequence, symbols: Sequence[sp.Symbol], prec: int = 128):
        symbols = list(symbols)
        exprs = [sp.sympify(e) for e in exprs]
        exprs = [e.lhs - e.rhs if isinstance(e, sp.Equality) else e for e in exprs]
        if not symbols:
            raise ValueError("need at least one variable")
        if len(exprs) != len(symbols):
            raise ValueError(f"system is not square: {len(exprs)} equations, {len(symbols)} variables")
        if len(set(symbols)) != len(symbols) or not all(isinstance(s, sp.Symbol) for s in symbols):
            raise ValueError("symbols must be distinct sympy Symbols")
        if int(prec) < 16:
            raise ValueError(f"prec must be at least 16 bits, got {prec}")
        self.prec = int(prec)
        self._source = (tuple(exprs), tuple(symbols))
        self.dim = len(symbols)
        self.symbols = tuple(symbols)
        real = [sp.Dummy(s.name, real=True) for s in symbols]
        sub = dict(zip(symbols, real))
        self.exprs = tuple(e.xreplace(sub) for e in exprs)
        for e in self.exprs:
            extra = e.free_symbols - set(real)
            if extra:
                raise ValueError(f"free symbols {sorted(map(str, extra))} are not variables of the system")
        self.jac = tuple(tuple(sp.diff(e, v) for v in real) for e in self.exprs)
        for row in self.jac:
            for e in row:
                if e.has(sp.Derivative, sp.DiracDelta, sp.Subs):
                    raise ValueError(f"Jacobian entry {e} is not supported (f must be Lipschitz)")
        self._f_strict = ArbProgram(self.exprs, real, F_STRICT)
        self._f_set = ArbProgram(self.exprs, real, SET_BASED)
        self._j = ArbProgram([e for row in self.jac for e in row], real, J_STRICT)

    def __reduce__(self):
        # closures do not pickle: rebuild from the sympy source (joblib / Dask workers)
        exprs, symbols = self._source
        return (ArbSystem, (list(exprs), list(symbols), self.prec))

    def __repr__(self) -> str:
        return f"ArbSystem(dim={self.dim}, prec={self.prec}, symbols={list(self.symbols)})"

    # ---------------------------------------------------------------- helpers
    def _arrays(self, lo, hi) -> tuple[np.ndarray, np.ndarray]:
        lo = np.asarray(lo, dtype=np.float64).reshape(-1)
        hi = np.asarray(hi, dtype=np.float64).reshape(-1)
        if lo.shape != (self.dim,) or hi.shape != (self.dim,):
            raise ValueError(f"box must have {self.dim} coordinates, got {lo.shape} and {hi.shape}")
        return lo, hi

    def _jacobian(self, X: list) -> list[list[arb]]:
        flat = self._j(X)
        d = self.dim
        return [flat[i * d:(i + 1) * d] for i in range(d)]

    # ------------------------------------------------------------- public API
    def eval(self, lo, hi, prec: int | None = None) -> list[arb]:
        """Balls enclosing ``f_i([lo, hi])`` (strict: ``nan`` where some operation is undefined
        on part of the box, or for NaN / infinite / empty boxes)."""
        lo, hi = self._arrays(lo, hi)
        if _box_problem(lo, hi):
            return [_NAN] * self.dim
        with working_precision(prec or self.prec):
            X, _ = _make_box(lo, hi)
            try:
                return self._f_strict(X)
            except (ArithmeticError, ValueError):
                return [_NAN] * self.dim

    def jacobian(self, lo, hi, prec: int | None = None) -> list[list[arb]]:
        """Balls enclosing the Jacobian entries over ``[lo, hi]`` (Clarke hull at kinks)."""
        lo, hi = self._arrays(lo, hi)
        d = self.dim
        if _box_problem(lo, hi):
            return [[_NAN] * d for _ in range(d)]
        with working_precision(prec or self.prec):
            X, _ = _make_box(lo, hi)
            try:
                return self._jacobian(X)
            except (ArithmeticError, ValueError):
                return [[_NAN] * d for _ in range(d)]

    def contains_zero_certainly_not(self, lo, hi, prec: int | None = None) -> bool:
        """True proves that ``f`` has no zero in ``[lo, hi]``: some ``f_i`` over the box
        (set-based: on the points where it is defined) certainly excludes 0, or is
        defined nowhere on the box, or the box is empty. False proves nothing
        (also returned for NaN or infinite endpoints)."""
        lo, hi = self._arrays(lo, hi)
        problem = _box_problem(lo, hi)
        if problem:
            return problem.startswith("empty")
        with working_precision(prec or self.prec):
            X, _ = _make_box(lo, hi)
            try:
                vals = self._f_set(X)
            except (ArithmeticError, ValueError):
                return False
            for v in vals:
                if v is None:
                    return True
                if v.is_finite() and (v > 0 or v < 0):
                    return True
        return False

    def krawczyk_check(self, lo, hi, prec: int | None = None) -> KrawczykProof:
        """Krawczyk test on the box ``[lo, hi]`` (float64 arrays of shape ``(d,)``).

        ``proven=True`` iff ``K(X) = y - Y f(y) + (I - Y J(X))(X - y)`` lies strictly
        inside ``(lo, hi)`` in every coordinate, all in ball arithmetic; then the
        exact system has exactly one zero in ``[lo, hi]``. ``y`` is the exact
        midpoint, ``Y`` the float inverse of the midpoint of ``J(X)``. Never raises
        for bad boxes or undefined expressions: returns ``proven=False`` and a reason.
        """
        lo, hi = self._arrays(lo, hi)
        d = self.dim
        inf = np.full(d, np.inf)

        def fail(reason: str, no_zero: bool = False, k_lo=None, k_hi=None) -> KrawczykProof:
            return KrawczykProof(False, -inf if k_lo is None else k_lo, inf if k_hi is None else k_hi,
                                 reason, no_zero)

        problem = _box_problem(lo, hi)
        if problem:
            return fail(problem, no_zero=problem.startswith("empty"))
        with working_precision(prec or self.prec):
            try:
                return self._krawczyk(lo, hi, fail)
            except (ArithmeticError, ValueError) as exc:   # defensive: flint raising on odd input
                return fail(f"arb evaluation failed: {exc!r}")

    def _krawczyk(self, lo: np.ndarray, hi: np.ndarray, fail) -> KrawczykProof:
        d = self.dim
        X, y = _make_box(lo, hi)
        fX = self._f_strict(X)
        for i, v in enumerate(fX):
            if not v.is_finite():
                return fail(f"expression undefined on the box (f_{i})")
            if v > 0 or v < 0:
                return fail(f"f_{i}(X) excludes 0: no zero in the box", no_zero=True)
        fy = self._f_strict(y)
        if not _all_finite(fy):
            return fail("expression undefined at the midpoint")
        J = self._jacobian(X)
        if not all(_all_finite(row) for row in J):
            return fail("Jacobian undefined or unbounded on the box")
        Jmid = np.array([[float(v.mid()) for v in row] for row in J])
        if not np.isfinite(Jmid).all():
            return fail("singular midpoint Jacobian (non-finite entries)")
        try:
            Y = np.linalg.inv(Jmid)
        except np.linalg.LinAlgError:
            return fail("singular midpoint Jacobian")
        if not np.isfinite(Y).all():
            return fail("singular midpoint Jacobian")
        Ya = arb_mat(d, d, [float(v) for v in Y.ravel()])
        Ja = arb_mat(d, d, [v for row in J for v in row])
        eye = arb_mat(d, d, [1 if i == j else 0 for i in range(d) for j in range(d)])
        ya = arb_mat(d, 1, y)
        Z = arb_mat(d, 1, [X[i] - y[i] for i in range(d)])
        K = ya - Ya * arb_mat(d, 1, fy) + (eye - Ya * Ja) * Z
        k = [K[i, 0] for i in range(d)]
        alo = [arb(float(v)) for v in lo]     # exact endpoints (compare arbs with arbs)
        ahi = [arb(float(v)) for v in hi]
        k_lo = np.array([_float_down(v.lower()) if v.is_finite() else -np.inf for v in k])
        k_hi = np.array([_float_up(v.upper()) if v.is_finite() else np.inf for v in k])
        for i, v in enumerate(k):
            if not v.is_finite():
                return fail(f"K not finite in coordinate {i}", k_lo=k_lo, k_hi=k_hi)
        for i, v in enumerate(k):
            if v < alo[i] or v > ahi[i]:        # certain: K ∩ X = ∅, no zero in X
                return fail(f"K disjoint from X in coordinate {i}: no zero in the box",
                            no_zero=True, k_lo=k_lo, k_hi=k_hi)
        for i, v in enumerate(k):
            if not (v > alo[i] and v < ahi[i]):  # certain strict inclusion required
                return fail(f"K not inside X in coordinate {i}", k_lo=k_lo, k_hi=k_hi)
        return KrawczykProof(True, k_lo, k_hi, "")
