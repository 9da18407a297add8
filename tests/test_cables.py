"""The cable models (intervalcdpr.cables): float formulas against mpmath at high precision,
interval enclosures containing the exact values (hypothesis), the limits between the models."""
import math

import mpmath as mp
import numpy as np
import pytest
import sympy
from hypothesis import given, settings, strategies as st

from intervalcdpr.cables import (CatenaryCable, ParabolicCable, StraightCable, asinh_enclosure, cable_model,
                                 catenary_end_point, catenary_end_point_enclosure, catenary_end_point_jacobian,
                                 catenary_expressions, catenary_tensions, parabolic_chord_tension_bounds,
                                 parabolic_chord_tension_bounds_enclosure, parabolic_end_forces,
                                 parabolic_length, parabolic_length_enclosure, parabolic_profile,
                                 parabolic_slopes)
from intervalcdpr.expr import System

mp.mp.prec = 200
spans = st.floats(0.2, 20.0)
heights = st.floats(-15.0, 15.0)
weights = st.floats(0.01, 30.0)
forces = st.floats(5.0, 5000.0)
rel = st.floats(0.0, 1.0)


def mp_parabolic_length(xb, zb, w, H, quadrature=False):
    """Eq 7 at 200 bits (cancellation is harmless there), or by quadrature (independent of eq 7)."""
    L = mp.sqrt(mp.mpf(xb) ** 2 + mp.mpf(zb) ** 2)
    r = mp.mpf(w) * L / H
    k1, k2 = mp.mpf(zb) / xb + r / 2, mp.mpf(zb) / xb - r / 2
    if quadrature:      # the mean of sqrt(1 + s^2) over [k2, k1]
        return mp.mpf(xb) * mp.quad(lambda s: mp.sqrt(1 + s * s), mp.linspace(k2, k1, 9)) / (k1 - k2)

    def F(k):
        return k * mp.sqrt(1 + k * k) + mp.asinh(k)
    return mp.mpf(xb) * (F(k1) - F(k2)) / (2 * r)


def mp_catenary(Fx, Fz, L0, w, EA):
    Fx, Fz, L0, w = (mp.mpf(v) for v in (Fx, Fz, L0, w))
    k = 0 if math.isinf(EA) else 1 / mp.mpf(EA)
    V = Fz - w * L0
    xb = Fx * L0 * k + Fx / w * (mp.asinh(Fz / Fx) - mp.asinh(V / Fx))
    zb = Fz * L0 * k - w * L0 ** 2 * k / 2 + Fx / w * (mp.sqrt(1 + (Fz / Fx) ** 2) - mp.sqrt(1 + (V / Fx) ** 2))
    return xb, zb


# ----------------------------------------------------------------------------
# the parabola
# ----------------------------------------------------------------------------

@settings(max_examples=150)
@given(spans, heights, weights, forces)
def test_parabolic_length_matches_eq7_at_high_precision(xb, zb, w, H):
    exact = mp_parabolic_length(xb, zb, w, H)
    assert abs(float(parabolic_length(xb, zb, w, H)) - float(exact)) <= 4e-15 * float(exact)


@settings(max_examples=20)
@given(spans, heights, weights, forces)
def test_eq7_matches_quadrature(xb, zb, w, H):
    assert mp.almosteq(mp_parabolic_length(xb, zb, w, H), mp_parabolic_length(xb, zb, w, H, True), 1e-25)


def test_parabolic_length_series_and_closed_form_agree_at_the_switch():
    xb, zb, H = 3.0, -2.0, 100.0
    L = math.hypot(xb, zb)
    for r in (0.999e-3, 1.001e-3):
        w = r * H / L
        assert float(parabolic_length(xb, zb, w, H)) == pytest.approx(float(mp_parabolic_length(xb, zb, w, H)),
                                                                       rel=1e-14)


@settings(max_examples=150)
@given(spans, heights, weights, forces, rel, rel, rel, st.floats(0.0, 0.05))
def test_parabolic_length_enclosure_contains_the_exact_length(xb, zb, w, H, a, b, c, f):
    # a box of relative half-width f around (xb, zb, H), and a point of it
    X = (np.array([xb * (1 - f)]), np.array([xb * (1 + f)]))
    Z = (np.array([zb - f * abs(zb) - f]), np.array([zb + f * abs(zb) + f]))
    Hb = (np.array([H * (1 - f)]), np.array([H * (1 + f)]))
    x = X[0][0] + a * (X[1][0] - X[0][0])
    z = Z[0][0] + b * (Z[1][0] - Z[0][0])
    h = Hb[0][0] + c * (Hb[1][0] - Hb[0][0])
    lo, hi = parabolic_length_enclosure(X, Z, w, Hb)
    exact = mp_parabolic_length(x, z, w, h)
    assert mp.mpf(lo[0]) <= exact <= mp.mpf(hi[0])
    if f == 0.0:   # point boxes: tight
        assert hi[0] - lo[0] <= 1e-12 * hi[0]


@settings(max_examples=100)
@given(spans, heights, weights, forces, st.floats(0.0, 1.0))
def test_parabolic_profile_slopes_and_forces(xb, zb, w, H, t):
    x = t * xb
    L = math.hypot(xb, zb)
    z = parabolic_profile(np.array([0.0, x, xb]), xb, zb, w, H)
    assert abs(z[0]) <= 1e-12 and abs(z[2] - zb) <= 1e-9 * (1 + abs(zb))
    ta, tb = parabolic_slopes(xb, zb, w, H)
    e = 1e-6 * xb
    assert (parabolic_profile(e, xb, zb, w, H) - parabolic_profile(0, xb, zb, w, H)) / e == pytest.approx(
        ta, abs=1e-4 * (1 + abs(ta)))
    FA, FB = parabolic_end_forces(xb, zb, w, H)
    assert FA + FB == pytest.approx(np.array([0.0, w * L]), abs=1e-9 * (H + w * L))   # cable equilibrium
    assert FB[1] / FB[0] == pytest.approx(tb, rel=1e-12, abs=1e-12)                 # force along the tangent
    assert FA[1] / FA[0] == pytest.approx(ta, rel=1e-12, abs=1e-12)


@settings(max_examples=200)
@given(spans, heights, weights, st.floats(0.0, 300.0), st.floats(1.0, 3000.0), rel)
def test_chord_tension_bounds_are_the_winch_tension_limits(xb, zb, w, tmin, span, t):
    tmax = tmin + span
    lo_in, lo_out, hi = (float(v) for v in parabolic_chord_tension_bounds(xb, zb, w, tmin, tmax))
    L = math.hypot(xb, zb)

    def tension_a(tau):     # |FA| with FA = -tau u + (w L / 2) z, in mpmath
        tau = mp.mpf(tau)
        return mp.sqrt((tau * xb / L) ** 2 + (-tau * zb / L + mp.mpf(w) * L / 2) ** 2)

    if hi < 0:          # no admissible chord tension >= 0
        assert 2 * tmax < w * xb or tension_a(0) > tmax
        return
    assert lo_out <= lo_in
    if lo_in <= hi:       # the inner interval: admissible
        tau = lo_in + t * (hi - lo_in)
        ta = tension_a(tau)
        assert tmin * (1 - 1e-9) - 1e-9 <= ta <= tmax * (1 + 1e-9) + 1e-9
    # outside the outer hull: not admissible
    for tau in (hi * (1 + 1e-6) + 1e-6, lo_out * (1 - 1e-6) - 1e-6):
        if tau >= 0:
            ta = tension_a(tau)
            assert not (tmin <= ta <= tmax) or tau <= 0
    if zb <= 0:
        assert lo_in == lo_out


@settings(max_examples=150)
@given(spans, heights, weights, st.floats(0.0, 300.0), st.floats(1.0, 3000.0), rel, rel, st.floats(0.0, 0.1))
def test_chord_tension_bounds_enclosure(xb, zb, w, tmin, span, a, b, f):
    tmax = tmin + span
    X = (np.array([xb * (1 - f)]), np.array([xb * (1 + f)]))
    Z = (np.array([zb - f * (1 + abs(zb))]), np.array([zb + f * (1 + abs(zb))]))
    x, z = X[0][0] + a * (X[1][0] - X[0][0]), Z[0][0] + b * (Z[1][0] - Z[0][0])
    lo_in, lo_out, hi, ok_max = parabolic_chord_tension_bounds_enclosure(X, Z, w, tmin, tmax)
    v_in, v_out, v_hi = parabolic_chord_tension_bounds(x, z, w, tmin, tmax)
    assert lo_in[0][0] <= v_in <= lo_in[1][0]
    assert lo_out[0][0] <= v_out <= lo_out[1][0]
    if ok_max[0]:
        assert hi[0][0] <= v_hi <= hi[1][0]
    elif v_hi >= 0:
        assert v_hi <= hi[1][0]


@settings(max_examples=100)
@given(st.floats(-1e6, 1e6), st.floats(0.0, 10.0))
def test_asinh_enclosure(u, d):
    lo, hi = asinh_enclosure(np.array([u]), np.array([u + d]))
    assert mp.mpf(lo[0]) <= mp.asinh(mp.mpf(u)) and mp.asinh(mp.mpf(u + d)) <= mp.mpf(hi[0])


# ----------------------------------------------------------------------------
# the catenary
# ----------------------------------------------------------------------------

cat_args = st.tuples(forces, st.floats(-3000.0, 3000.0), st.floats(0.5, 30.0), weights,
                     st.sampled_from([math.inf, 1e4, 1e6, 3e7]))


@settings(max_examples=150)
@given(cat_args, rel, rel, rel, st.floats(0.0, 0.02))
def test_catenary_end_point_and_enclosure_against_mpmath(args, a, b, c, f):
    Fx, Fz, L0, w, EA = args
    FX = (np.array([Fx * (1 - f)]), np.array([Fx * (1 + f)]))
    FZ = (np.array([Fz - f * (1 + abs(Fz))]), np.array([Fz + f * (1 + abs(Fz))]))
    LL = (np.array([L0 * (1 - f)]), np.array([L0 * (1 + f)]))
    fx = FX[0][0] + a * (FX[1][0] - FX[0][0])
    fz = FZ[0][0] + b * (FZ[1][0] - FZ[0][0])
    l0 = LL[0][0] + c * (LL[1][0] - LL[0][0])
    ex, ez = mp_catenary(fx, fz, l0, w, EA)
    (xl, xh), (zl, zh) = catenary_end_point_enclosure(FX, FZ, LL, w, EA)
    assert mp.mpf(xl[0]) <= ex <= mp.mpf(xh[0])
    assert mp.mpf(zl[0]) <= ez <= mp.mpf(zh[0])
    x, z = catenary_end_point(fx, fz, l0, w, EA)
    scale = float(abs(ex) + abs(ez)) + l0
    assert abs(float(x) - float(ex)) <= 1e-9 * scale and abs(float(z) - float(ez)) <= 1e-9 * scale


@settings(max_examples=60)
@given(cat_args)
def test_catenary_jacobian_against_mpmath(args):
    Fx, Fz, L0, w, EA = args
    J = catenary_end_point_jacobian(Fx, Fz, L0, w, EA)
    for j in range(3):
        def f(t, j=j):
            v = [mp.mpf(Fx), mp.mpf(Fz), mp.mpf(L0)]
            v[j] += t
            return mp_catenary(*v, w, EA)
        for i in range(2):
            d = mp.diff(lambda t: f(t)[i], 0)
            assert abs(J[i, j] - float(d)) <= 1e-7 * (1 + abs(float(d)))


def test_catenary_tensions_and_parameters():
    Fx, Fz, L0, w = 300.0, -150.0, 6.0, 12.0
    TA, TB = catenary_tensions(Fx, Fz, L0, w)
    assert TB == pytest.approx(math.hypot(300, 150)) and TA == pytest.approx(math.hypot(300, 150 + 72))
    cab = CatenaryCable(w, 2e5)
    xb, zb = catenary_end_point(Fx, Fz, L0, w, 2e5)
    pA, pB = cab.parameters(xb, zb, Fx)
    s = cab.from_parameters(Fx, pA, pB)[2]
    assert float(s.length) == pytest.approx(L0, rel=1e-10)
    assert s.force_b[1] == pytest.approx(Fz, rel=1e-9)
    assert (s.tension_a, s.tension_b) == pytest.approx((TA, TB), rel=1e-9)


def test_catenary_expressions_compile_to_a_tape_enclosing_the_float_model():
    H, pA, pB = sympy.symbols("H pA pB")
    w, EA = 7.5, 1e5
    exprs = catenary_expressions(H, pA, pB, sympy.Rational(15, 2), 100000)
    S = System(list(exprs), [H, pA, pB])
    x = np.array([[250.0, -0.6, 0.1]])
    lo, hi = S.eval(x, x)
    xb, zb, st_ = CatenaryCable(w, EA).from_parameters(250.0, -0.6, 0.1)
    for k, v in enumerate((xb, zb, st_.length, st_.force_b[1])):
        assert lo[0, k] <= float(v) <= hi[0, k]


# ----------------------------------------------------------------------------
# the limits between the models
# ----------------------------------------------------------------------------

@pytest.mark.parametrize("zb", [-3.0, 0.0, 2.5])
def test_parabola_agrees_with_the_catenary_in_the_small_sag_limit(zb):
    """Same end points, same horizontal force H, sag ratio r = w L / H -> 0: the end forces and
    slopes agree to O(r^2) relative to H, the lengths to O(r^4) relative to L (measured: the
    ratios below stay bounded as r decreases by 10 per step)."""
    xb, H = 4.0, 100.0
    L = math.hypot(xb, zb)
    for w in (1.0, 0.1, 0.01):
        r = w * L / H
        c, p = CatenaryCable(w).state(xb, zb, H), ParabolicCable(w).state(xb, zb, H)
        assert abs(c.force_b[1] - p.force_b[1]) / H <= 0.1 * r ** 2
        assert abs(c.slope_a - p.slope_a) <= 0.1 * r ** 2 and abs(c.slope_b - p.slope_b) <= 0.1 * r ** 2
        assert abs(c.tension_a - p.tension_a) / H <= 0.1 * r ** 2
        assert abs(c.length - p.length) / L <= 5e-3 * r ** 4 + 1e-12


def test_zero_weight_and_infinite_stiffness_limits():
    xb, zb, H = 3.0, -4.0, 200.0
    s = StraightCable().state(xb, zb, H)
    assert float(s.length) == 5.0 and float(s.tension_a) == pytest.approx(H * 5 / 3)
    p0 = ParabolicCable(0.0).state(xb, zb, H)
    assert float(p0.length) == 5.0 and p0.force_b == pytest.approx(s.force_b)
    # a light catenary is the straight cable; an elastic one tends to the inextensible one
    c = CatenaryCable(1e-4).state(xb, zb, H)
    assert float(c.length) == pytest.approx(5.0, rel=1e-8) and c.force_b == pytest.approx(s.force_b, rel=1e-5)
    stiff = CatenaryCable(5.0, 1e12).state(xb, zb, H)
    inext = CatenaryCable(5.0).state(xb, zb, H)
    assert float(stiff.length) == pytest.approx(float(inext.length), rel=1e-9)
    # elastic straight cable: L0 (1 + T / EA) = L
    e = StraightCable(0.0, 1e4).state(xb, zb, H)
    assert float(e.length) * (1 + float(e.tension_a) / 1e4) == pytest.approx(5.0)
    # the elastic catenary with w -> 0 is the elastic straight cable
    ce = CatenaryCable(1e-4, 1e4).state(xb, zb, H)
    assert float(ce.length) == pytest.approx(float(e.length), rel=1e-7)


def test_cable_model_names():
    assert cable_model("parabolic", 1.0).name == "parabolic"
    with pytest.raises(ValueError, match="straight, parabolic, catenary"):
        cable_model("elastic")
