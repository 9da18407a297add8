"""Cable models: straight, parabolic (simplified hefty cable) and elastic catenary, one interface.

Every model describes one cable in its vertical plane (PROBLEMS.md §7.1): the
local frame has its origin at the exit point ``A``, ``x`` horizontal toward
the anchor ``B``, ``z`` up, and ``B = (xb, zb)`` with ``xb > 0``. The chord
length is ``L = sqrt(xb^2 + zb^2)``, its angle ``beta0 = atan2(zb, xb)``. The
state of a taut cable is fixed by its horizontal force ``H > 0``, constant
along the cable; ``(Fx, Fz) = (H, Fz)`` is the force applied *to the cable*
at ``B`` (by the platform), so the platform feels ``-(H h + Fz z)`` with ``h``
the horizontal unit vector from ``A`` toward ``B``. ``w = rho0 g`` is the
weight per unit (unstrained) length in N/m, ``EA`` the axial stiffness E·A0 in
N (``inf``: inextensible).

* :class:`StraightCable` — massless: the force is along the chord,
  ``Fz = H tan(beta0)``, unstrained length ``L0 = L EA / (EA + T)``.
* :class:`ParabolicCable` — Dallej et al. eqs 2–7, inextensible: the cable's
  weight ``w L`` spread uniformly over the horizontal span. The statics reduce
  to a *chord tension* ``tau = H / cos(beta0)`` along the chord plus half the
  cable weight ``w L / 2`` hanging at ``B`` (§7.2): ``Fz = H tan(beta0) + w L / 2``.
  Length by eq 7 (:func:`parabolic_length`).
* :class:`CatenaryCable` — Irvine's elastic catenary (§7.4), written in the
  hyperbolic parametrization ``H, pA, pB`` (``sinh pA``, ``sinh pB`` are the
  slopes at ``A`` and ``B``), which needs only ``exp`` and therefore compiles
  to tapes::

      Fz = H sinh pB,          L0 = H (sinh pB - sinh pA) / w,
      xb = H L0 / EA + (H / w) (pB - pA),
      zb = Fz L0 / EA - w L0^2 / (2 EA) + (H / w) (cosh pB - cosh pA).

  It is the same model as the textbook form in ``(Fx, Fz, L0)``
  (:func:`catenary_end_point`, with ``pB = asinh(Fz/Fx)``,
  ``pA = asinh((Fz - w L0)/Fx)``): a bijection for ``H > 0, w > 0``.

The common interface is :meth:`CableModel.state`: from the span ``(xb, zb)``
and ``H`` (floats or arrays, broadcast together) to a :class:`CableState`
(unstrained length, the force at ``B``, the tensions at both ends, the slopes
at both ends). Interval versions (outward rounded, through the kernels of
:mod:`intervalcdpr.interval`) are :func:`parabolic_length_enclosure`,
:func:`parabolic_chord_tension_bounds_enclosure` and
:func:`catenary_end_point_enclosure`; :func:`catenary_expressions` gives the
sympy expressions that :class:`intervalcdpr.expr.System` compiles to tapes
(for contractors, Krawczyk and the solver).

Limits (tested): ``w -> 0`` turns the parabola and the catenary into the
straight cable; ``EA -> inf`` the elastic catenary into the inextensible one;
for a small sag ratio ``r = w L / H`` the parabola agrees with the
inextensible catenary through the same end points with the same ``H``: the
end forces and slopes to ``O(r^2)`` relative to ``H`` (the weight term
itself is ``O(r)``: the parabola is the first-order model), the length to
``O(r^4)`` relative to ``L`` (measured and asserted in tests/test_cables.py).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import sympy

from . import interval as ia
from .rounding import down_libm, up_libm

__all__ = ["GRAVITY", "CableState", "CableModel", "StraightCable", "ParabolicCable", "CatenaryCable",
           "cable_model", "CABLE_MODELS",
           "parabolic_profile", "parabolic_slopes", "parabolic_end_forces", "parabolic_length",
           "parabolic_chord_tension_bounds", "parabolic_length_enclosure",
           "parabolic_chord_tension_bounds_enclosure", "asinh_enclosure",
           "catenary_end_point", "catenary_end_point_jacobian", "catenary_tensions",
           "catenary_end_point_enclosure", "catenary_expressions",
           "catenary_vertical_forces", "CATENARY_K_MAX", "catenary_shape_terms_enclosure", "catenary_deviation_enclosure",
           "CatenaryForceSets", "catenary_force_sets_enclosure"]

#: gravity (m/s^2): the weight per unit length of a cable is ``w = mass_per_length * GRAVITY``
GRAVITY = 9.81
#: the names of the cable models, as the command line spells them
CABLE_MODELS = ("straight", "parabolic", "catenary")
#: below this sag ratio ``r`` the parabolic length is taken from its series (eq 7 cancels digits)
SERIES_R = 1e-2


def _f(x):
    return np.asarray(x, dtype=float)


# ----------------------------------------------------------------------------
# the parabolic (simplified hefty) cable, Dallej et al. eqs 2-7
# ----------------------------------------------------------------------------

def parabolic_profile(x, xb, zb, w, H):
    """Dallej eq 2: the height ``z(x) = x tan(beta0) - (w L / (2 H xb)) x (xb - x)``, ``0 <= x <= xb``."""
    x, xb, zb = _f(x), _f(xb), _f(zb)
    L = np.hypot(xb, zb)
    return x * zb / xb - (w * L / (2.0 * H * xb)) * x * (xb - x)


def parabolic_slopes(xb, zb, w, H):
    """Dallej eq 4: the slopes ``(tan alpha, tan beta)`` at ``A`` and ``B``: ``tan(beta0) -/+ r / 2``,
    ``r = w L / H``."""
    xb, zb = _f(xb), _f(zb)
    half_r = 0.5 * w * np.hypot(xb, zb) / H
    t0 = zb / xb
    return t0 - half_r, t0 + half_r


def parabolic_end_forces(xb, zb, w, H):
    """Dallej eq 6 (§7.2): the forces applied *to the cable* at ``A`` and ``B``, in the cable plane.

    Returns ``(FA, FB)``, each of shape (..., 2) (horizontal, vertical components):
    ``FB = tau u + (w L / 2) z`` and ``FA = -tau u + (w L / 2) z`` with ``u`` the unit chord from
    ``A`` to ``B`` and the chord tension ``tau = H / cos(beta0)``; ``FA + FB = w L z`` (the cable's
    weight).
    """
    xb, zb, H = np.broadcast_arrays(_f(xb), _f(zb), _f(H))
    half_weight = 0.5 * w * np.hypot(xb, zb)
    along = H * zb / xb                         # tau sin(beta0)
    FB = np.stack([H, along + half_weight], axis=-1)
    FA = np.stack([-H, -along + half_weight], axis=-1)
    return FA, FB


def parabolic_length(xb, zb, w, H):
    """Dallej eq 7: the length ``l = int_0^xb sqrt(1 + z'^2) dx`` of the parabolic profile.

    ``l = xb [k1 c1 - k2 c2 + asinh k1 - asinh k2] / (2 r)`` with ``k1,2 = tan(beta0) +/- r/2``,
    ``c = sqrt(1 + k^2)``, ``r = w L / H``. Below ``r <`` :data:`SERIES_R` the closed form cancels
    digits and the series ``l = L (1 + r^2 c0^4 / 24 + r^4 c0^6 (4 s0^2 - c0^2) / 640 + O(r^6))`` (its truncation error is below 2e-16 L there)
    (``c0 = cos beta0``, ``s0 = sin beta0``; Taylor expansion of the mean of ``sqrt(1 + s^2)`` over
    ``[k2, k1]``) is used instead; ``w = 0`` gives the chord ``L``.
    """
    xb, zb, H = np.broadcast_arrays(_f(xb), _f(zb), _f(H))
    L = np.hypot(xb, zb)
    r = w * L / H
    c0, s0 = xb / L, zb / L
    series = L * (1.0 + r ** 2 * c0 ** 4 / 24.0 + r ** 4 * c0 ** 6 * (4.0 * s0 ** 2 - c0 ** 2) / 640.0)
    k1, k2 = zb / xb + 0.5 * r, zb / xb - 0.5 * r
    c1, c2 = np.sqrt(1 + k1 ** 2), np.sqrt(1 + k2 ** 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        closed = xb * (k1 * c1 - k2 * c2 + np.arcsinh(k1) - np.arcsinh(k2)) / (2 * r)
        # slopes of one sign: the differences rewritten without cancellation
        # (k1 c1 - k2 c2 = r (k1 + k2)(1 + k1^2 + k2^2) / (k1 c1 + k2 c2),
        #  asinh k1 - asinh k2 = asinh(r (k1 + k2) / (k1 c2 + k2 c1)))
        ks = k1 + k2
        stable = 0.5 * xb * (ks * (1 + k1 ** 2 + k2 ** 2) / (k1 * c1 + k2 * c2)
                             + np.arcsinh(r * ks / (k1 * c2 + k2 * c1)) / r)
    closed = np.where(k1 * k2 > 0, stable, closed)
    return np.where(r < SERIES_R, series, closed)


def parabolic_chord_tension_bounds(xb, zb, w, tmin, tmax):
    """The chord tensions ``tau`` for which the tension at the winch end ``A`` is in ``[tmin, tmax]``
    (§7.2): ``(lo_inner, lo_outer, hi)``.

    At ``A``, ``|FA|^2 = tau^2 - tau (w L) sin(beta0) + (w L / 2)^2`` (``(w L) sin(beta0) = w zb``),
    a convex quadratic in ``tau``. With
    ``rho_max = sqrt(4 tmax^2 - (w xb)^2)`` and ``rho_min = sqrt(4 tmin^2 - (w xb)^2)``:

    * ``|FA| <= tmax``  iff  ``tau in [(w zb - rho_max)/2, hi]``, ``hi = (w zb + rho_max)/2``
      (empty when ``2 tmax < w xb``: then ``hi`` is returned as ``-1``);
    * ``|FA| >= tmin``  iff  ``tau`` is outside ``((w zb - rho_min)/2, (w zb + rho_min)/2)`` (no
      condition when ``2 tmin < w xb``);
    * taut: ``H = tau cos(beta0) >= 0``.

    The admissible set ``T`` is therefore ``[lo, hi]`` when ``zb <= 0`` (``A`` above ``B``, the
    suspended case), with ``lo = lo_inner = lo_outer``; when ``zb > 0`` it may have two pieces, and
    ``[lo_inner, hi] ⊆ T ⊆ [lo_outer, hi]`` (the upper piece and the hull). Floats, vectorized.
    """
    xb, zb = np.broadcast_arrays(_f(xb), _f(zb))
    with np.errstate(invalid="ignore"):
        dmax = 4.0 * np.square(tmax) - np.square(w * xb)
        dmin = 4.0 * np.square(tmin) - np.square(w * xb)
        rmax = np.sqrt(np.maximum(dmax, 0.0))
        rmin = np.sqrt(np.maximum(dmin, 0.0))
    hi = np.where(dmax >= 0, 0.5 * (w * zb + rmax), -1.0)
    r_minus = 0.5 * (w * zb - rmax)
    s_plus = np.where(dmin > 0, 0.5 * (w * zb + rmin), 0.0)
    lo_inner = np.maximum(0.0, np.maximum(r_minus, s_plus))
    lo_outer = np.maximum(0.0, np.maximum(r_minus, np.where(zb <= 0, s_plus, 0.0)))
    return lo_inner, lo_outer, hi


# -- interval versions ----------------------------------------------------------------------

def asinh_enclosure(lo, hi):
    """``{asinh u : u in [lo, hi]}`` (monotone; libm result moved outward by ``LIBM_ULPS`` ulps)."""
    lo, hi = _f(lo), _f(hi)
    with np.errstate(invalid="ignore"):
        a, b = np.arcsinh(lo), np.arcsinh(hi)
    a = np.where(a == 0.0, 0.0, down_libm(a))
    b = np.where(b == 0.0, 0.0, up_libm(b))
    return np.where(lo > hi, np.inf, a), np.where(lo > hi, -np.inf, b)


def _const(v, like):
    """``v`` as an interval broadcast to ``like``: a float or array (exact), or a pair ``(lo, hi)``."""
    if isinstance(v, tuple):
        return (np.broadcast_to(np.asarray(v[0], float), np.shape(like)),
                np.broadcast_to(np.asarray(v[1], float), np.shape(like)))
    v = np.broadcast_to(np.asarray(v, float), np.shape(like))
    return v, v


def parabolic_length_enclosure(xb, zb, w, H):
    """Interval enclosure of :func:`parabolic_length` over boxes of ``xb``, ``zb``, ``H``.

    Each argument is a pair ``(lo, hi)`` of arrays (or a float, taken as exact; ``w`` is a float,
    taken as exact — enclose ``mass_per_length * GRAVITY`` outward before if it is not). The
    contract: for every ``xb > 0``, ``zb``, ``H > 0`` in the boxes, ``l(xb, zb, H)`` lies in the
    returned ``(lo, hi)``. Three enclosures are intersected:

    * Hermite–Hadamard (``sqrt(1 + s^2)`` is convex): ``L <= l <= xb (c1 + c2) / 2``;
    * the series with a remainder: ``l = L + w^2 xb^4 / (24 H^2 L) + R``,
      ``|R| <= xb r^4 / 640`` (Taylor's remainder with ``|d^4/ds^4 sqrt(1 + s^2)| <= 3``);
    * eq 7's closed form in interval arithmetic (tight when ``r`` is not small).
    """
    pairs = [v if isinstance(v, tuple) else (_f(v), _f(v)) for v in (xb, zb, H)]
    return _parabolic_length_enclosure(pairs, float(w))


def _parabolic_length_enclosure(pairs, w):
    shape = np.broadcast(*[np.asarray(p[0]) for p in pairs], *[np.asarray(p[1]) for p in pairs]).shape
    (xl, xh), (zl, zh), (hl, hh) = [tuple(np.broadcast_to(np.asarray(q, float), shape) for q in p) for p in pairs]
    W = _const(w, xl)
    x2 = ia.sqr(xl, xh)
    L = ia.sqrt(*ia.add(*x2, *ia.sqr(zl, zh)))
    r = ia.div(*ia.mul(*W, *L), hl, hh)                                    # r = w L / H
    t0 = ia.div(zl, zh, xl, xh)                                            # tan(beta0)
    half_r = ia.mul(*r, 0.5, 0.5)
    k1, k2 = ia.add(*t0, *half_r), ia.sub(*t0, *half_r)
    c1 = ia.sqrt(*ia.add(*ia.sqr(*k1), 1.0, 1.0))
    c2 = ia.sqrt(*ia.add(*ia.sqr(*k2), 1.0, 1.0))
    # Hermite-Hadamard
    hh_lo, hh_hi = L[0], ia.mul(*ia.mul(xl, xh, *ia.add(*c1, *c2)), 0.5, 0.5)[1]
    # series with remainder
    w2x4 = ia.mul(*ia.sqr(*ia.mul(*W, *x2)), 1.0, 1.0)                     # w^2 xb^4
    den = ia.mul(*ia.mul(*ia.sqr(hl, hh), *L), 24.0, 24.0)
    term = ia.div(*w2x4, *den)
    rem = ia.mul(*ia.mul(xl, xh, *ia.pow_int(*r, 4)), 1.0 / 640.0, 1.0 / 640.0)
    rem_hi = ia.mul(rem[1], rem[1], 1.0 + 2.0 ** -50, 1.0 + 2.0 ** -50)[1]  # 1/640 is not exact
    s = ia.add(*ia.add(*L, *term), -rem_hi, rem_hi)
    # closed form, and its cancellation-free form where the slopes have one sign
    p1 = ia.sub(*ia.mul(*k1, *c1), *ia.mul(*k2, *c2))
    p2 = ia.sub(*asinh_enclosure(*k1), *asinh_enclosure(*k2))
    num = ia.mul(xl, xh, *ia.add(*p1, *p2))
    cf = ia.div(*num, *ia.mul(*r, 2.0, 2.0))
    ks = ia.add(*k1, *k2)
    q1 = ia.div(*ia.mul(*ks, *ia.add(*ia.add(*ia.sqr(*k1), *ia.sqr(*k2)), 1.0, 1.0)),
                *ia.add(*ia.mul(*k1, *c1), *ia.mul(*k2, *c2)))
    q2 = ia.div(*asinh_enclosure(*ia.div(*ia.mul(*r, *ks), *ia.add(*ia.mul(*k1, *c2), *ia.mul(*k2, *c1)))), *r)
    st = ia.mul(*ia.mul(xl, xh, *ia.add(*q1, *q2)), 0.5, 0.5)
    one_sign = (k2[0] > 0) | (k1[1] < 0)
    cf = (np.where(one_sign, np.fmax(cf[0], st[0]), cf[0]), np.where(one_sign, np.fmin(cf[1], st[1]), cf[1]))
    with np.errstate(invalid="ignore"):
        lo = np.fmax(np.fmax(hh_lo, s[0]), np.where(np.isfinite(cf[0]), cf[0], -np.inf))
        hi = np.fmin(np.fmin(hh_hi, s[1]), np.where(np.isfinite(cf[1]), cf[1], np.inf))
    return lo, hi


def parabolic_chord_tension_bounds_enclosure(xb, zb, w, tmin, tmax):
    """Interval version of :func:`parabolic_chord_tension_bounds` over boxes of ``xb`` and ``zb``.

    ``xb``, ``zb``: pairs ``(lo, hi)``; ``w``: a float or array (exact) or a pair ``(lo, hi)``
    enclosing it; ``tmin``, ``tmax``: floats or arrays (exact).
    Returns three pairs ``(lo_inner, lo_outer, hi)``, each an enclosure of the function of that
    name over the box, with two conservative choices that keep the verdicts of a workspace test
    sound: where ``4 tmax^2 - (w xb)^2`` may be negative (no admissible tension at some pose)
    ``hi`` is enclosed as if it were clamped at 0 — the lower end of ``hi`` is then meaningless
    and ``ok_max`` (also returned, the 4th item: the discriminant is certainly positive on the box)
    must be checked by any *inner* test; and ``lo_outer`` is enclosed by the hull of its two
    branches where ``zb`` changes sign.
    """
    (xl, xh), (zl, zh) = xb, zb
    xl, xh, zl, zh = np.broadcast_arrays(_f(xl), _f(xh), _f(zl), _f(zh))
    W = _const(w, xl)
    wx2 = ia.sqr(*ia.mul(*W, xl, xh))
    t2max = ia.mul(*ia.sqr(*_const(tmax, xl)), 4.0, 4.0)
    t2min = ia.mul(*ia.sqr(*_const(tmin, xl)), 4.0, 4.0)
    dmax = ia.sub(*t2max, *wx2)
    dmin = ia.sub(*t2min, *wx2)
    rmax = ia.sqrt(np.maximum(dmax[0], 0.0), np.maximum(dmax[1], 0.0))
    rmin = ia.sqrt(np.maximum(dmin[0], 0.0), np.maximum(dmin[1], 0.0))
    wz = ia.mul(*W, zl, zh)
    hi = ia.mul(*ia.add(*wz, *rmax), 0.5, 0.5)
    r_minus = ia.mul(*ia.sub(*wz, *rmax), 0.5, 0.5)
    s_plus = ia.mul(*ia.add(*wz, *rmin), 0.5, 0.5)
    # s_plus counts only where dmin > 0: certainly (as is), possibly (lower end 0), never (0)
    s_lo = np.where(dmin[0] > 0, s_plus[0], 0.0)
    s_hi = np.where(dmin[1] > 0, s_plus[1], 0.0)
    lo_in = (np.maximum(0.0, np.maximum(r_minus[0], s_lo)), np.maximum(0.0, np.maximum(r_minus[1], s_hi)))
    o_lo = np.where(zh <= 0, lo_in[0], np.maximum(0.0, r_minus[0]))
    o_hi = np.where(zl > 0, np.maximum(0.0, r_minus[1]), lo_in[1])
    return lo_in, (o_lo, o_hi), hi, dmax[0] > 0


# ----------------------------------------------------------------------------
# the elastic catenary (Irvine)
# ----------------------------------------------------------------------------

def _stretch(EA):
    return 0.0 if math.isinf(EA) else 1.0 / EA


def catenary_end_point(Fx, Fz, L0, w, EA=math.inf):
    """Irvine's elastic catenary (§7.4): the end point ``(xb, zb)`` of a cable of unstrained length
    ``L0`` hanging from ``A = (0, 0)`` with the force ``(Fx, Fz)``, ``Fx > 0``, applied to it at ``B``::

        xb = Fx L0 / EA + (Fx / w) [asinh(Fz / Fx) - asinh((Fz - w L0) / Fx)]
        zb = Fz L0 / EA - w L0^2 / (2 EA) + (Fx / w) [sqrt(1 + (Fz/Fx)^2) - sqrt(1 + ((Fz - w L0)/Fx)^2)]

    ``w > 0`` (N/m); ``EA = inf`` is the inextensible catenary. Vectorized.
    """
    Fx, Fz, L0 = np.broadcast_arrays(_f(Fx), _f(Fz), _f(L0))
    k = _stretch(EA)
    uB, uA = Fz / Fx, (Fz - w * L0) / Fx
    xb = Fx * L0 * k + (Fx / w) * (np.arcsinh(uB) - np.arcsinh(uA))
    zb = Fz * L0 * k - w * L0 ** 2 * k / 2 + (Fx / w) * (np.sqrt(1 + uB ** 2) - np.sqrt(1 + uA ** 2))
    return xb, zb


def catenary_end_point_jacobian(Fx, Fz, L0, w, EA=math.inf):
    """Closed-form derivatives of :func:`catenary_end_point`: an array (..., 2, 3) of
    ``d(xb, zb) / d(Fx, Fz, L0)`` (``asinh' u = 1 / sqrt(1 + u^2)``)."""
    Fx, Fz, L0 = np.broadcast_arrays(_f(Fx), _f(Fz), _f(L0))
    k = _stretch(EA)
    V = Fz - w * L0
    TB, TA = np.hypot(Fx, Fz), np.hypot(Fx, V)
    dx_dFx = L0 * k + (np.arcsinh(Fz / Fx) - np.arcsinh(V / Fx)) / w - (Fz / TB - V / TA) / w
    dx_dFz = (Fx / w) * (1 / TB - 1 / TA)
    dx_dL0 = Fx * k + Fx / TA
    dz_dFx = (Fx / TB - Fx / TA) / w
    dz_dFz = L0 * k + (Fz / TB - V / TA) / w
    dz_dL0 = Fz * k - w * L0 * k + V / TA
    return np.stack([np.stack([dx_dFx, dx_dFz, dx_dL0], -1), np.stack([dz_dFx, dz_dFz, dz_dL0], -1)], -2)


def catenary_tensions(Fx, Fz, L0, w):
    """The tensions ``(TA, TB)`` at the ends: ``TB = sqrt(Fx^2 + Fz^2)``, ``TA = sqrt(Fx^2 + (Fz - w L0)^2)``."""
    Fx, Fz, L0 = np.broadcast_arrays(_f(Fx), _f(Fz), _f(L0))
    return np.hypot(Fx, Fz - w * L0), np.hypot(Fx, Fz)


def catenary_end_point_enclosure(Fx, Fz, L0, w, EA=math.inf):
    """Interval enclosure of :func:`catenary_end_point` over boxes (pairs ``(lo, hi)``) of ``Fx > 0``,
    ``Fz``, ``L0``; ``w > 0`` and ``EA`` floats (exact). Natural interval extension with the
    outward-rounded kernels and :func:`asinh_enclosure`: for every point of the box, the exact end
    point lies in the returned ``((xlo, xhi), (zlo, zhi))``."""
    (fxl, fxh), (fzl, fzh), (ll, lh) = Fx, Fz, L0
    fxl, fxh, fzl, fzh, ll, lh = np.broadcast_arrays(*[_f(v) for v in (fxl, fxh, fzl, fzh, ll, lh)])
    W = _const(w, fxl)
    wl = ia.mul(*W, ll, lh)
    V = ia.sub(fzl, fzh, *wl)
    uB, uA = ia.div(fzl, fzh, fxl, fxh), ia.div(*V, fxl, fxh)
    fw = ia.div(fxl, fxh, *W)
    xb = ia.mul(*fw, *ia.sub(*asinh_enclosure(*uB), *asinh_enclosure(*uA)))
    cB = ia.sqrt(*ia.add(*ia.sqr(*uB), 1.0, 1.0))
    cA = ia.sqrt(*ia.add(*ia.sqr(*uA), 1.0, 1.0))
    zb = ia.mul(*fw, *ia.sub(*cB, *cA))
    if not math.isinf(EA):
        E = _const(EA, fxl)
        xb = ia.add(*xb, *ia.div(*ia.mul(fxl, fxh, ll, lh), *E))
        el = ia.sub(*ia.mul(fzl, fzh, ll, lh), *ia.mul(*ia.mul(*W, *ia.sqr(ll, lh)), 0.5, 0.5))
        zb = ia.add(*zb, *ia.div(*el, *E))
    return xb, zb


def catenary_expressions(H, pA, pB, w, EA=math.inf):
    """Sympy expressions of the catenary in its hyperbolic parametrization (module docstring):
    ``(xb, zb, L0, Fz)`` from the symbols (or expressions) ``H``, ``pA``, ``pB``. ``w`` and ``EA``
    are numbers (sympy Rationals keep them exact on the tape; ``EA = inf``: inextensible).
    Only ``exp`` appears (``sinh``, ``cosh`` are written with it), so
    :class:`intervalcdpr.expr.System` compiles them."""
    def sinh(p):
        return (sympy.exp(p) - sympy.exp(-p)) / 2

    def cosh(p):
        return (sympy.exp(p) + sympy.exp(-p)) / 2

    w = sympy.nsimplify(w) if not isinstance(w, sympy.Basic) else w
    Fz = H * sinh(pB)
    L0 = H * (sinh(pB) - sinh(pA)) / w
    xb = H * (pB - pA) / w
    zb = H * (cosh(pB) - cosh(pA)) / w
    if not (isinstance(EA, float) and math.isinf(EA)):
        EA = sympy.nsimplify(EA) if not isinstance(EA, sympy.Basic) else EA
        xb = xb + H * L0 / EA
        zb = zb + Fz * L0 / EA - w * L0 ** 2 / (2 * EA)
    return xb, zb, L0, Fz


# -- the inextensible catenary against the parabola, as intervals (the catenary WFW) ----------
#
# Through A = (0, 0) and B = (xb, zb) with horizontal force H > 0, the inextensible catenary has
# ``k = (pB - pA) / 2 = w xb / (2 H)`` and, in closed form (the module docstring's parameters),
#
#     V_B = (w zb / 2) coth k + sqrt(H^2 sinh^2 k + (w zb / 2)^2),   V_A = V_B - w L0,
#     V_A = (w zb / 2) coth k - sqrt(H^2 sinh^2 k + (w zb / 2)^2),   T_B - T_A = w zb.
#
# With the chord tension tau = H L / xb (so k = w L / (2 tau)), ``H tan(beta0) = tau zb / L`` and
# ``coth k - 1/k =: g1(k)``, ``(sinh k / k)^2 - 1 =: g2(k)``, the parabola's end forces separate out
# with no cancellation:
#
#     V_B = tau zb / L + w L / 2 + dB,   V_A = tau zb / L - w L / 2 + dA,
#     dB, dA = (w zb / 2) g1 +/- (w / 2) xb^2 g2 / (sqrt(xb^2 (1 + g2) + zb^2) + L),
#
# both O(k w L): the catenary's deviation from the parabola, small for taut cables.

def catenary_vertical_forces(xb, zb, w, H):
    """Floats, vectorized: the vertical components ``(V_A, V_B)`` of the tension at ``A`` and ``B`` of the
    inextensible catenary through ``A = (0, 0)`` and ``B = (xb, zb)`` with horizontal force ``H > 0``
    (closed form of the comment above; the force on the platform is ``-(H h + V_B z)``, the winch-end
    tension ``sqrt(H^2 + V_A^2)``). Overflows to ``inf`` for ``k = w xb / (2 H)`` beyond about 700."""
    xb, zb, H = np.broadcast_arrays(_f(xb), _f(zb), _f(H))
    k = w * xb / (2.0 * H)
    with np.errstate(over="ignore", invalid="ignore"):
        root = np.hypot(H * np.sinh(k), 0.5 * w * zb)
        tail = 0.5 * w * zb / np.tanh(k)
    return tail - root, tail + root


#: the catenary enclosures below use series valid for ``k = w L / (2 tau) <= CATENARY_K_MAX``
CATENARY_K_MAX = 3.0


def _point_poly(k, coeffs, lower: bool):
    """A bound of ``sum_i c_i k^(2i + p)`` at the floats ``k`` (coefficient pairs ``(num, den, power)``)."""
    lo = hi = None
    for num, den, power in coeffs:
        t = ia.div(*ia.mul(*ia.pow_int(k, k, power), num, num), den, den)
        lo, hi = t if lo is None else ia.add(lo, hi, *t)
    return lo if lower else hi


def catenary_shape_terms_enclosure(klo, khi):
    """Enclosures of ``g1(k) = coth k - 1/k`` and ``g2(k) = (sinh k / k)^2 - 1`` over ``k in [klo, khi]``,
    ``0 < klo <= khi <= CATENARY_K_MAX`` (outside: ``(-inf, inf)``). Both are increasing in ``k > 0``,
    so the bounds are taken at the ends, from series with proven remainders:

    * ``g1 = k/3 - k^3/45 + 2k^5/945 - ...`` is alternating with terms decreasing for ``k < pi``
      (``|B_{2n+2} / B_{2n}| 4 k^2 / ((2n+1)(2n+2)) < k^2 / pi^2``): two partial sums bracket it;
    * ``g2 = k^2/3 + 2k^4/45 + k^6/315 + ...`` has positive terms with ratios below ``k^2 / 22.5``
      after the third: ``g2 <= k^2/3 + 2k^4/45 + (k^6/315) / (1 - k^2/20)``.

    Returns ``((g1lo, g1hi), (g2lo, g2hi))``."""
    klo, khi = np.broadcast_arrays(_f(klo), _f(khi))
    ok = (klo > 0) & (khi <= CATENARY_K_MAX) & (klo <= khi)
    a, b = np.where(ok, klo, 1.0), np.where(ok, khi, 1.0)
    g1lo = _point_poly(a, [(1.0, 3.0, 1), (-1.0, 45.0, 3)], True)
    g1hi = _point_poly(b, [(1.0, 3.0, 1), (-1.0, 45.0, 3), (2.0, 945.0, 5)], False)
    g2lo = _point_poly(a, [(1.0, 3.0, 2), (2.0, 45.0, 4)], True)
    head = _point_poly(b, [(1.0, 3.0, 2), (2.0, 45.0, 4)], False)
    tail = ia.div(*ia.div(*ia.pow_int(b, b, 6), 315.0, 315.0),
                  *ia.sub(1.0, 1.0, *ia.div(*ia.sqr(b, b), 20.0, 20.0)))
    g2hi = ia.add(head, head, *tail)[1]
    g1lo, g2lo = np.maximum(g1lo, 0.0), np.maximum(g2lo, 0.0)
    inf = np.inf
    return ((np.where(ok, g1lo, -inf), np.where(ok, g1hi, inf)),
            (np.where(ok, g2lo, -inf), np.where(ok, g2hi, inf)))


def catenary_deviation_enclosure(xb, zb, w, tau):
    """The inextensible catenary's vertical end forces against the parabola's (comment above):
    enclosures of ``(dA, dB)`` with ``V_A = tau zb / L - w L / 2 + dA`` and
    ``V_B = tau zb / L + w L / 2 + dB`` for every span in the boxes ``xb > 0``, ``zb`` and every chord
    tension ``tau = H L / xb`` in the box ``tau`` (pairs ``(lo, hi)``; ``w``: a float, array or pair).
    ``(-inf, inf)`` where ``k = w L / (2 tau)`` may exceed :data:`CATENARY_K_MAX` (deep sag)."""
    (xl, xh), (zl, zh), (tl, th) = xb, zb, tau
    xl, xh, zl, zh, tl, th = np.broadcast_arrays(*[_f(v) for v in (xl, xh, zl, zh, tl, th)])
    W = _const(w, xl)
    x2 = ia.sqr(xl, xh)
    z2 = ia.sqr(zl, zh)
    L = ia.sqrt(*ia.add(*x2, *z2))
    pos = tl > 0
    k = ia.div(*ia.mul(*W, *L), *ia.mul(np.where(pos, tl, 1.0), np.where(pos, th, 1.0), 2.0, 2.0))
    (g1, g2) = catenary_shape_terms_enclosure(np.where(pos, k[0], 0.0), k[1])
    t1 = ia.mul(*ia.mul(*ia.mul(*W, zl, zh), 0.5, 0.5), *g1)
    den = ia.add(*ia.sqrt(*ia.add(*ia.mul(*x2, *ia.add(*g2, 1.0, 1.0)), *z2)), *L)
    t2 = ia.div(*ia.mul(*ia.mul(*ia.mul(*W, 0.5, 0.5), *x2), *g2), *den)
    dA, dB = ia.sub(*t1, *t2), ia.add(*t1, *t2)
    bad = ~np.isfinite(g1[0]) | ~np.isfinite(g1[1])
    inf = np.inf
    return ((np.where(bad, -inf, dA[0]), np.where(bad, inf, dA[1])),
            (np.where(bad, -inf, dB[0]), np.where(bad, inf, dB[1])))


@dataclass(frozen=True)
class CatenaryForceSets:
    """Per cable and pose box, sets of chord tensions ``tau`` and downward forces ``sigma`` at ``B``
    of an inextensible catenary with winch-end tension in ``[tmin, tmax]`` and ``H > 0``; the force on
    the platform is ``tau u - sigma z`` (``u``: unit chord toward ``A``; ``sigma = V_B - tau zb / L``).
    Every item is a pair ``(lo, hi)`` of arrays (enclosures over the box), see
    :func:`catenary_force_sets_enclosure`."""

    inner_lo: tuple        #: enclosure of the lower end of the inner tension interval
    inner_hi: tuple        #: enclosure of its upper end
    inner_ok: np.ndarray   #: the inner interval is proven nonempty and admissible on the whole box
    inner_sigma: tuple     #: encloses sigma(tau) for every tau of the inner interval, every pose
    taut_tau: tuple        #: outer set, taut part (k <= 1): tau in this hull ...
    taut_sigma: tuple      #: ... and sigma in this one (empty where lo > hi)
    deep_tau: tuple        #: outer set, deep-sag part (k >= 1): tau in this hull ...
    deep_sigma: tuple      #: ... and sigma in this one


def catenary_force_sets_enclosure(xb, zb, w, tmin, tmax, k_inner: float = 1.0) -> CatenaryForceSets:
    """Inner and outer sets of the end forces of an inextensible catenary over boxes of spans
    ``xb > 0``, ``zb`` (pairs), ``w`` (float, array or pair), winch-end limits ``tmin, tmax`` (floats or
    arrays, exact). What is proven, at every pose of the box:

    * **inner**: every ``tau`` in ``[inner_lo(x), inner_hi(x)]`` gives a catenary with ``H > 0`` and
      ``tmin <= T_A <= tmax`` (where ``inner_ok``), and its ``sigma`` lies in ``inner_sigma``.
      Construction: ``T_A^2 = T_par^2 + E`` with ``T_par`` the parabola's winch-end tension and
      ``E = dA (2 P + dA)``, ``P = tau zb / L - w L / 2``, enclosed over the parabolic inner interval
      cut to ``tau >= w L / (2 k_inner)`` (``k <= k_inner <=`` :data:`CATENARY_K_MAX`: a smaller ``k_inner`` gives a shorter
      interval with a tighter ``sigma``); the parabolic inner interval of the tightened limits
      ``sqrt(tmax^2 - E+)``, ``sqrt(tmin^2 + E-)`` lies inside it and is admissible for the catenary.
    * **outer**: every admissible ``(tau, sigma)`` lies in ``taut_tau x taut_sigma`` (``k <= 1``; the
      parabolic outer hull of the loosened limits ``sqrt(tmax^2 + E-)``, ``sqrt(tmin^2 - E+)``, with
      ``E`` enclosed over ``w L / 2 <= tau <= tmax L / xb``) or in ``deep_tau x deep_sigma``
      (``k >= 1``, the deep-sag branch: ``0 < tau <= w L / 2``, ``sigma`` between
      ``w (L + min(zb, 0)) / 2`` and ``tmax + w zb + w |zb| / 2``, from ``T_B = T_A + w zb``).
    """
    (xl, xh), (zl, zh) = xb, zb
    xl, xh, zl, zh = np.broadcast_arrays(_f(xl), _f(xh), _f(zl), _f(zh))
    W = _const(w, xl)
    tmin_, tmax_ = _const(tmin, xl), _const(tmax, xl)
    L = ia.sqrt(*ia.add(*ia.sqr(xl, xh), *ia.sqr(zl, zh)))
    half = ia.mul(*ia.mul(*W, *L), 0.5, 0.5)                                  # w L / 2
    X, Z = (xl, xh), (zl, zh)

    def excess(tlo, thi):
        """Enclosure of E = T_A^2 - T_par^2 over tau in [tlo, thi] (inf where k may exceed the series')."""
        dA, _ = catenary_deviation_enclosure(X, Z, W, (tlo, thi))
        P = ia.sub(*ia.mul(tlo, thi, *ia.div(zl, zh, *L)), *half)
        E = ia.mul(*dA, *ia.add(*ia.mul(*P, 2.0, 2.0), *dA))
        bad = ~(np.isfinite(E[0]) & np.isfinite(E[1])) | (tlo > thi)
        return np.where(bad, np.inf, E[0]), np.where(bad, np.inf, E[1]), bad

    def limit(t2, e, lower: bool):
        """A bound of sqrt(t^2 + e) (``e`` a float array), clamped at 0."""
        s = ia.add(*t2, e, e)
        r = ia.sqrt(np.maximum(s[0], 0.0), np.maximum(s[1], 0.0))
        return r[0] if lower else r[1]

    t2max, t2min = ia.sqr(*tmax_), ia.sqr(*tmin_)
    # -- inner ------------------------------------------------------------------------------
    lo1, _, hi1, ok1 = parabolic_chord_tension_bounds_enclosure(X, Z, W, tmin, tmax)
    if not 0 < k_inner <= CATENARY_K_MAX:
        raise ValueError(f"k_inner: must be in (0, {CATENARY_K_MAX}], got {k_inner}")
    ta = half[1] if k_inner == 1 else ia.div(half[1], half[1], k_inner, k_inner)[1]
    rlo, rhi = np.maximum(lo1[0], ta), hi1[1]
    Elo, Ehi, bad = excess(rlo, np.maximum(rhi, rlo))
    fin = ~bad
    tmax_in = limit(t2max, -np.maximum(np.where(fin, Ehi, 0.0), 0.0), True)
    tmin_in = limit(t2min, np.maximum(-np.where(fin, Elo, 0.0), 0.0), False)
    lo2, _, hi2, ok2 = parabolic_chord_tension_bounds_enclosure(X, Z, W, tmin_in, np.minimum(tmax_in, tmax_[0]))
    inner_lo = (np.maximum(lo2[0], ta), np.maximum(lo2[1], ta))
    inner_ok = ok1 & ok2 & fin & (rlo <= rhi) & (inner_lo[1] <= hi2[0]) & (tmax_in <= tmax_[0])
    _, dB = catenary_deviation_enclosure(X, Z, W, (rlo, np.maximum(rhi, rlo)))
    inner_sigma = ia.add(*half, *dB)
    # -- outer: taut part (k <= 1) ------------------------------------------------------------
    tcap = ia.div(*ia.mul(*tmax_, *L), xl, xh)[1]                             # H <= T_A <= tmax
    slo, shi = half[0], np.maximum(tcap, half[0])
    Elo, Ehi, bad = excess(slo, shi)
    tmax_out = np.where(bad, np.inf, limit(t2max, np.maximum(-np.where(bad, 0.0, Elo), 0.0), False))
    tmin_out = np.where(bad, 0.0, limit(t2min, -np.maximum(np.where(bad, 0.0, Ehi), 0.0), True))
    _, lo_out, hi_out, _ = parabolic_chord_tension_bounds_enclosure(X, Z, W, tmin_out,
                                                                     np.where(bad, tcap, tmax_out))
    # where E is not enclosed (k may pass the series' range) only tau <= tmax L / xb is used
    taut_lo = np.where(bad, half[0], np.maximum(lo_out[0], half[0]))
    taut_hi = np.where(bad, tcap, np.minimum(hi_out[1], tcap))
    taut_hi = np.where(half[0] > tcap, -np.inf, taut_hi)
    _, dBt = catenary_deviation_enclosure(X, Z, W, (taut_lo, np.maximum(taut_hi, taut_lo)))
    taut_sigma = ia.add(*half, *dBt)
    # -- outer: deep-sag part (k >= 1) ---------------------------------------------------------
    deep_tau = (np.zeros_like(xl), np.minimum(half[1], tcap))
    wz = ia.mul(*W, zl, zh)
    s_lo = ia.add(*half, *ia.mul(np.minimum(wz[0], 0.0), np.minimum(wz[1], 0.0), 0.5, 0.5))[0]
    wz_abs = np.maximum(np.abs(wz[0]), np.abs(wz[1]))
    s_hi = ia.add(*ia.add(*tmax_, *wz), *ia.mul(wz_abs, wz_abs, 0.5, 0.5))[1]
    deep_sigma = (np.maximum(s_lo, 0.0), s_hi)
    return CatenaryForceSets(inner_lo, hi2, inner_ok, inner_sigma, (taut_lo, taut_hi), taut_sigma,
                             deep_tau, deep_sigma)


# ----------------------------------------------------------------------------
# one interface
# ----------------------------------------------------------------------------

@dataclass(frozen=True)
class CableState:
    """One cable's static state (arrays broadcast over the inputs).

    ``length``: unstrained length ``L0`` (m); ``force_b``: ``(Fx, Fz)`` applied *to the cable* at
    ``B`` in the cable plane (the platform feels the opposite); ``tension_a``, ``tension_b``: the
    tensions at ``A`` (the winch end) and ``B``; ``slope_a``, ``slope_b``: ``dz/dx`` of the profile
    at ``A`` and ``B`` (the tangent at ``A`` is ``h + slope_a z``, normalized)."""

    length: np.ndarray
    force_b: np.ndarray
    tension_a: np.ndarray
    tension_b: np.ndarray
    slope_a: np.ndarray
    slope_b: np.ndarray


class CableModel:
    """The interface: :meth:`state` from the span ``(xb, zb)`` and the horizontal force ``H``.

    ``weight`` is ``w = rho0 g`` (N/m), ``stiffness`` ``EA`` (N, ``inf``: inextensible)."""

    name = ""

    def __init__(self, weight: float = 0.0, stiffness: float = math.inf):
        if not (math.isfinite(weight) and weight >= 0):
            raise ValueError(f"weight: must be a finite number >= 0, got {weight}")
        if not (stiffness > 0):
            raise ValueError(f"stiffness: must be positive, got {stiffness}")
        self.weight, self.stiffness = float(weight), float(stiffness)

    def state(self, xb, zb, H) -> CableState:
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"{type(self).__name__}(weight={self.weight!r}, stiffness={self.stiffness!r})"


class StraightCable(CableModel):
    """Massless cable along the chord (the cable weight is ignored); elastic when ``EA`` is finite:
    ``L0 = L EA / (EA + T)`` with ``T = H / cos(beta0)``."""

    name = "straight"

    def state(self, xb, zb, H) -> CableState:
        xb, zb, H = np.broadcast_arrays(_f(xb), _f(zb), _f(H))
        L = np.hypot(xb, zb)
        T = H * L / xb
        L0 = L if math.isinf(self.stiffness) else L * self.stiffness / (self.stiffness + T)
        s = zb / xb
        return CableState(L0, np.stack([H, H * s], -1), T, T, s, s)


class ParabolicCable(CableModel):
    """Dallej's simplified hefty cable (inextensible; the stiffness is not used): profile eq 2, force
    at ``B`` eq 6 (chord tension plus half the weight), length eq 7."""

    name = "parabolic"

    def state(self, xb, zb, H) -> CableState:
        xb, zb, H = np.broadcast_arrays(_f(xb), _f(zb), _f(H))
        FA, FB = parabolic_end_forces(xb, zb, self.weight, H)
        ta, tb = parabolic_slopes(xb, zb, self.weight, H)
        length = parabolic_length(xb, zb, self.weight, H) if self.weight > 0 else np.hypot(xb, zb)
        return CableState(length, FB, np.linalg.norm(FA, axis=-1), np.linalg.norm(FB, axis=-1), ta, tb)


class CatenaryCable(CableModel):
    """Irvine's elastic catenary. :meth:`state` solves the two shape equations for ``(pA, pB)``
    (float Newton from the parabola, vectorized); :meth:`from_parameters` is the explicit map."""

    name = "catenary"

    def from_parameters(self, H, pA, pB):
        """``(xb, zb, CableState)`` of the catenary with parameters ``H, pA, pB`` (explicit)."""
        H, pA, pB = np.broadcast_arrays(_f(H), _f(pA), _f(pB))
        w, k = self.weight, _stretch(self.stiffness)
        sA, sB = np.sinh(pA), np.sinh(pB)
        Fz = H * sB
        L0 = H * (sB - sA) / w
        xb = H * L0 * k + H * (pB - pA) / w
        zb = Fz * L0 * k - w * L0 ** 2 * k / 2 + H * (np.cosh(pB) - np.cosh(pA)) / w
        st = CableState(L0, np.stack([H, Fz], -1), H * np.cosh(pA), H * np.cosh(pB), sA, sB)
        return xb, zb, st

    def parameters(self, xb, zb, H, tol: float = 1e-15, max_iter: int = 30):
        """``(pA, pB)`` of the catenary through ``(xb, zb)`` with horizontal force ``H`` (Newton from the
        parabola; raises ValueError if it does not converge)."""
        xb, zb, H = np.broadcast_arrays(_f(xb), _f(zb), _f(H))
        if self.weight == 0:
            raise ValueError("weight: a catenary needs w > 0 (use the straight cable)")
        ta, tb = parabolic_slopes(xb, zb, self.weight, H)
        p = np.stack([np.arcsinh(ta), np.arcsinh(tb)], -1).astype(float)
        w, k = self.weight, _stretch(self.stiffness)
        for _ in range(max_iter):
            pA, pB = p[..., 0], p[..., 1]
            sA, sB, cA, cB = np.sinh(pA), np.sinh(pB), np.cosh(pA), np.cosh(pB)
            L0 = H * (sB - sA) / w
            fx = H * L0 * k + H * (pB - pA) / w - xb
            fz = H * sB * L0 * k - w * L0 ** 2 * k / 2 + H * (cB - cA) / w - zb
            dL = np.stack([-H * cA / w, H * cB / w], -1)                 # dL0 / d(pA, pB)
            zero = np.zeros_like(pA)
            jx = (H * k)[..., None] * dL + np.stack([-H / w, H / w], -1)
            jz = (np.stack([zero, H * cB * L0 * k], -1) + ((H * sB - w * L0) * k)[..., None] * dL
                  + np.stack([-H * sA / w, H * sB / w], -1))
            J = np.stack([jx, jz], -2)
            step = np.linalg.solve(J, np.stack([fx, fz], -1)[..., None])[..., 0]
            p = p - step
            if np.all(np.abs(step) <= tol * (1 + np.abs(p))):
                break
        # the terms H p / w are computed with errors of a few ulps of their size, which is large
        # for a light cable: converged when the residual is at that level
        floor = 1e-9 * (1 + np.hypot(xb, zb)) + 64 * 2.0 ** -52 * H * (1 + np.abs(p).sum(-1)) / w
        if not np.all(np.hypot(fx, fz) <= floor):
            raise ValueError("catenary: the shape equations did not converge")
        return p[..., 0], p[..., 1]

    def state(self, xb, zb, H) -> CableState:
        pA, pB = self.parameters(xb, zb, H)
        return self.from_parameters(H, pA, pB)[2]


def cable_model(name: str, weight: float = 0.0, stiffness: float = math.inf) -> CableModel:
    """The model called ``name`` (one of :data:`CABLE_MODELS`)."""
    kinds = {"straight": StraightCable, "parabolic": ParabolicCable, "catenary": CatenaryCable}
    if name not in kinds:
        raise ValueError(f"cable model: expected one of {', '.join(CABLE_MODELS)}, got {name!r}")
    return kinds[name](weight, stiffness)
