"""The :class:`Interval` object: an array of intervals with operators, over the batch kernels.

A view for tests, notebooks and small matrices. Every operation calls a kernel
of :mod:`intervalcdpr.interval` (or :func:`intervalcdpr.linalg.matmul` for
``@``), so there is one implementation of each operation; this module sits
above both, which keeps the kernels free of any import of linear algebra.
"""
from __future__ import annotations

import numpy as np

from .interval import (
    PI,
    acos,
    add,
    asin,
    atan,
    contains,
    cos,
    div,
    empty_like,
    exp,
    hull,
    iabs,
    imax,
    imin,
    intersect,
    is_empty,
    is_interior,
    is_subset,
    log,
    mag,
    mid,
    mig,
    mul,
    neg,
    pow_int,
    rad,
    sin,
    sqr,
    sqrt,
    sub,
    tan,
    width,
)
from .linalg import matmul
from .rounding import enclose_real

__all__ = ["Interval"]

_INF = np.inf



class Interval:
    """An array of intervals (any shape, a 0-d array for a scalar) over the batch kernels.

    A thin view for tests, notebooks and small matrices: every operation calls
    the kernels above, so there is one implementation. Construction validates
    (NaN or ``lo > hi`` raise ``ValueError``); use :meth:`empty` for the empty set.

    >>> x = Interval(1, 2)
    >>> (x * x - 2 * x + 1).hull_str()
    '[-2, 3]'
    >>> x.sqr().hull_str()
    '[1, 4]'

    Comparison operators and ``bool()`` are refused: call :meth:`certainly_lt`,
    :meth:`possibly_lt`, :meth:`is_subset`, :meth:`contains` instead.
    """

    __slots__ = ("lo", "hi")
    __array_priority__ = 1000

    def __init__(self, lo, hi=None, *, _check: bool = True):
        lo = np.array(lo, dtype=np.float64)
        hi = lo.copy() if hi is None else np.array(hi, dtype=np.float64)
        if _check:
            if np.isnan(lo).any() or np.isnan(hi).any():
                raise ValueError("interval bound is NaN")
            if (lo > hi).any():
                raise ValueError("interval lower bound exceeds upper bound; use Interval.empty() for the empty set")
            if np.isposinf(lo).any() or np.isneginf(hi).any():
                raise ValueError("interval [inf, inf] or [-inf, -inf] contains no real number")
        lo, hi = np.broadcast_arrays(lo, hi)
        self.lo, self.hi = np.array(lo), np.array(hi)

    # constructors -------------------------------------------------------
    @classmethod
    def _raw(cls, lo, hi) -> "Interval":
        return cls(lo, hi, _check=False)

    @classmethod
    def empty(cls, shape=()) -> "Interval":
        lo, hi = empty_like(np.zeros(shape))
        return cls._raw(lo, hi)

    @classmethod
    def entire(cls, shape=()) -> "Interval":
        return cls._raw(np.full(shape, -_INF), np.full(shape, _INF))

    @classmethod
    def exact(cls, values) -> "Interval":
        """Enclose exact reals (``"0.1"``, ``"sqrt(2)/2"``, ints, Fractions, sympy numbers)."""
        arr = np.asarray(values, dtype=object)
        lo = np.empty(arr.shape)
        hi = np.empty(arr.shape)
        for idx, v in np.ndenumerate(arr):
            lo[idx], hi[idx] = enclose_real(v)
        return cls._raw(lo, hi)

    @classmethod
    def pi(cls) -> "Interval":
        return cls._raw(PI[0], PI[1])

    # views ----------------------------------------------------------------
    @property
    def shape(self):
        return self.lo.shape

    def __len__(self):
        return len(self.lo)

    def __getitem__(self, idx) -> "Interval":
        return Interval._raw(self.lo[idx], self.hi[idx])

    def __iter__(self):
        for i in range(len(self)):
            yield self[i]

    def __repr__(self):
        if self.lo.ndim == 0:
            return f"Interval({self.lo!r}, {self.hi!r})" if not self.is_empty() else "Interval.empty()"
        return f"Interval(lo={self.lo!r}, hi={self.hi!r})"

    def hull_str(self, digits: int = 6) -> str:
        lo, hi = float(np.min(self.lo)), float(np.max(self.hi))
        return f"[{lo:.{digits}g}, {hi:.{digits}g}]"

    # refusals -------------------------------------------------------------
    def __bool__(self):
        raise TypeError("the truth of an interval is ambiguous: use certainly_lt, possibly_lt, is_subset or contains")

    def _cmp(self, other):
        raise TypeError("interval order is ambiguous: use certainly_lt / possibly_lt (or _le variants)")

    __lt__ = __le__ = __gt__ = __ge__ = _cmp

    def __eq__(self, other):
        o = _as_interval(other)
        return bool(np.array_equal(self.lo, o.lo) and np.array_equal(self.hi, o.hi))

    __hash__ = None

    # arithmetic -----------------------------------------------------------
    def __add__(self, o):
        o = _as_interval(o)
        return Interval._raw(*add(self.lo, self.hi, o.lo, o.hi))

    __radd__ = __add__

    def __sub__(self, o):
        o = _as_interval(o)
        return Interval._raw(*sub(self.lo, self.hi, o.lo, o.hi))

    def __rsub__(self, o):
        return _as_interval(o) - self

    def __mul__(self, o):
        o = _as_interval(o)
        return Interval._raw(*mul(self.lo, self.hi, o.lo, o.hi))

    __rmul__ = __mul__

    def __truediv__(self, o):
        o = _as_interval(o)
        return Interval._raw(*div(self.lo, self.hi, o.lo, o.hi))

    def __rtruediv__(self, o):
        return _as_interval(o) / self

    def __neg__(self):
        return Interval._raw(*neg(self.lo, self.hi))

    def __pos__(self):
        return self

    def __pow__(self, n):
        if not float(n).is_integer():
            raise TypeError("only integer powers; use sqrt/exp/log for others")
        return Interval._raw(*pow_int(self.lo, self.hi, int(n)))

    def __matmul__(self, o):
        o = _as_interval(o)
        return Interval._raw(*matmul(self.lo, self.hi, o.lo, o.hi))

    def __rmatmul__(self, o):
        return _as_interval(o) @ self

    def _unary(f):
        def method(self):
            return Interval._raw(*f(self.lo, self.hi))

        method.__name__ = f.__name__
        method.__doc__ = f.__doc__
        return method

    sqr = _unary(sqr)
    sqrt = _unary(sqrt)
    exp = _unary(exp)
    log = _unary(log)
    sin = _unary(sin)
    cos = _unary(cos)
    tan = _unary(tan)
    atan = _unary(atan)
    asin = _unary(asin)
    acos = _unary(acos)
    __abs__ = _unary(iabs)
    del _unary

    def min(self, o):
        o = _as_interval(o)
        return Interval._raw(*imin(self.lo, self.hi, o.lo, o.hi))

    def max(self, o):
        o = _as_interval(o)
        return Interval._raw(*imax(self.lo, self.hi, o.lo, o.hi))

    # sets and measures ----------------------------------------------------
    def is_empty(self):
        return bool(np.all(is_empty(self.lo, self.hi))) if self.lo.ndim == 0 else is_empty(self.lo, self.hi)

    def intersect(self, o) -> "Interval":
        o = _as_interval(o)
        return Interval._raw(*intersect(self.lo, self.hi, o.lo, o.hi))

    def hull(self, o) -> "Interval":
        o = _as_interval(o)
        return Interval._raw(*hull(self.lo, self.hi, o.lo, o.hi))

    def is_subset(self, o):
        o = _as_interval(o)
        return is_subset(self.lo, self.hi, o.lo, o.hi)

    def is_interior(self, o):
        o = _as_interval(o)
        return is_interior(self.lo, self.hi, o.lo, o.hi)

    def contains(self, x):
        return contains(self.lo, self.hi, np.asarray(x, dtype=np.float64))

    def certainly_lt(self, o):
        o = _as_interval(o)
        return self.hi < o.lo

    def certainly_le(self, o):
        o = _as_interval(o)
        return self.hi <= o.lo

    def possibly_lt(self, o):
        o = _as_interval(o)
        return self.lo < o.hi

    def possibly_le(self, o):
        o = _as_interval(o)
        return self.lo <= o.hi

    def mid(self):
        return mid(self.lo, self.hi)

    def rad(self):
        return rad(self.lo, self.hi)

    def width(self):
        return width(self.lo, self.hi)

    def mag(self):
        return mag(self.lo, self.hi)

    def mig(self):
        return mig(self.lo, self.hi)


def _as_interval(x) -> Interval:
    if isinstance(x, Interval):
        return x
    if isinstance(x, (int, np.integer)):
        v = float(x)
        if v != x:
            return Interval.exact(int(x))
        return Interval._raw(v, v)
    arr = np.asarray(x, dtype=np.float64)
    if np.isnan(arr).any():
        raise ValueError("NaN is not a real number")
    # A float is taken as the exact binary number it is; decimal data that
    # is not exactly representable must come in through Interval.exact.
    return Interval._raw(arr, arr)
