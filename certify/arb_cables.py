"""The parabolic (simplified hefty) cable of a paving certificate, in arb (proof tier only).

PROBLEMS.md §7.2 and :mod:`intervalcdpr.cables`, re-derived here without the float tier so that the
certificate verifiers can use it. A cable from its winch exit ``A`` to its platform anchor ``B``,
weight ``w`` per metre (``w = mass_per_length * gravity``), in its vertical plane: ``xb >= 0`` the
horizontal span, ``zb`` the height of ``B`` above ``A``, ``L = sqrt(xb^2 + zb^2)`` the chord. The
cable pulls the platform with a *chord tension* ``tau`` along the chord (toward ``A``) plus half its
weight ``w L / 2`` downward at ``B``; the force on the cable at the winch end is
``F_A = -tau u + (w L / 2) z`` (``u`` the unit chord from ``A`` to ``B``), so::

    |F_A|^2 = tau^2 - tau w zb + (w L / 2)^2 = (tau - w zb / 2)^2 + (w xb / 2)^2,

the second form (no cancellation between ``tau^2`` and ``tau w zb``) is the one enclosed. The
horizontal force is ``H = tau xb / L``. Every function takes and returns arb balls and returns
enclosures: the exact value for every point of the input balls lies in the ball returned.
"""
from __future__ import annotations

from flint import arb

from certify.arb_robot import arb_square
from intervalcdpr.certificate import CertificateError, arb_constants, read_field

#: the cable models a wfw-paving certificate may record (``kind_version`` 3)
CERTIFIED_CABLE_MODELS = ("straight", "parabolic", "catenary")


def read_cable_model(data: dict, m: int) -> tuple[str, list]:
    """The ``cables`` table of a certificate: ``(model, weights)`` with ``model`` one of
    :data:`CERTIFIED_CABLE_MODELS` and ``weights`` the arb balls of ``w_j = mass_per_length_j * gravity``
    (N/m, exact expressions, each ``>= 0``; ``gravity > 0``) for the ``m`` cables. ``stiffness``, if
    present, is one entry per cable (an expression, or null: inextensible); the parabolic statics do
    not depend on it, so it is only checked for form; the catenary needs it null and every mass > 0. CertificateError names the field."""
    cab = read_field(data, "cables", "cables")
    if not isinstance(cab, dict):
        raise CertificateError("cables: expected a table (model, gravity, mass_per_length)")
    model = read_field(cab, "model", "cables")
    if model not in CERTIFIED_CABLE_MODELS:
        raise CertificateError(f"cables.model: expected one of {', '.join(CERTIFIED_CABLE_MODELS)}, got {model!r}")
    if model == "straight":
        return model, [arb(0)] * m
    mass = read_field(cab, "mass_per_length", "cables")
    if not isinstance(mass, list) or len(mass) != m or not all(isinstance(t, str) for t in mass):
        raise CertificateError(f"cables.mass_per_length: expected {m} expressions (strings, kg/m), one per cable")
    grav = read_field(cab, "gravity", "cables")
    if not isinstance(grav, str):
        raise CertificateError("cables.gravity: expected an expression (string, m/s^2)")
    stiff = cab.get("stiffness", [None] * m)
    if not isinstance(stiff, list) or len(stiff) != m or not all(s is None or isinstance(s, str) for s in stiff):
        raise CertificateError(f"cables.stiffness: expected {m} entries, an expression (N) or null each")
    items = [(t, f"cables.mass_per_length[{j}]") for j, t in enumerate(mass)] + [(grav, "cables.gravity")]
    items += [(s, f"cables.stiffness[{j}]") for j, s in enumerate(stiff) if s is not None]
    vals = arb_constants(items)
    g = vals[m]
    if not g > 0:
        raise CertificateError("cables.gravity: expected a positive number")
    for j, v in enumerate(vals[:m]):
        if not v >= 0:
            raise CertificateError(f"cables.mass_per_length[{j}]: expected a number >= 0 (kg/m)")
        if model == "catenary" and not v > 0:
            raise CertificateError(f"cables.mass_per_length[{j}]: the catenary model needs a positive mass")
        if model == "catenary" and stiff[j] is not None:
            raise CertificateError(f"cables.stiffness[{j}]: the catenary certificate is for inextensible cables (null)")
    for (s, where), v in zip(items[m + 1:], vals[m + 1:]):
        if not v > 0:
            raise CertificateError(f"{where}: expected a positive number (E*A0 in N)")
    return model, [v * g for v in vals[:m]]


def sag_wrench_direction(r: list) -> list:
    """``[z ; r x z] = (0, 0, 1, r_y, -r_x, 0)``: the wrench, about the platform's reference point, of
    a unit upward force at the anchor ``r`` (relative to that point); a cable's half-weight pulls the
    platform with ``-(w L / 2)`` times it."""
    z = arb(0)
    return [z, z, arb(1), r[1], -r[0], z]


def winch_tension_squared(f, xb2, w):
    """``|F_A|^2 = f^2 + w^2 xb^2 / 4`` with ``f = tau - w zb / 2`` (ball) and ``xb2 = xb^2`` (ball)."""
    return arb_square(f) + w * w * xb2 / 4


def chord_tension_hull(xb2, zb, w, tmin, tmax) -> tuple:
    """Bounds ``(lo, hi)`` (arb numbers, ``0 <= lo``) such that every chord tension ``tau >= 0`` with a
    winch-end tension ``|F_A|`` in ``[tmin, tmax]``, at any point of the balls ``xb2 = xb^2`` and
    ``zb``, lies in ``[lo, hi]`` (the set may be empty: ``lo > hi`` is then possible).

    ``|F_A| <= tmax`` gives ``|tau - w zb / 2| <= rho_max = sqrt(tmax^2 - w^2 xb^2 / 4)``, so
    ``tau <= w zb / 2 + rho_max`` and ``tau >= w zb / 2 - rho_max``. Where ``zb <= 0`` (``A`` above
    ``B``), ``tau - w zb / 2 >= 0``, and ``|F_A| >= tmin`` gives ``tau >= w zb / 2 + rho_min``
    (``rho_min = sqrt(max(0, tmin^2 - w^2 xb^2 / 4))``); with ``zb > 0`` the admissible set may have
    two pieces and only their hull is used."""
    q = w * w * xb2 / 4
    half = w * zb / 2
    dmax = (tmax * tmax - q).upper()
    rho_max = (dmax.sqrt() if dmax > 0 else arb(0)).upper()
    hi = (half + rho_max).upper()
    lo = arb(0)
    below = (half - rho_max).lower()
    if below > lo:
        lo = below
    if zb <= 0:
        dmin = (tmin * tmin - q).lower()
        if dmin > 0:
            above = (half + dmin.sqrt()).lower()
            if above > lo:
                lo = above
    return lo, hi


# ----------------------------------------------------------------------------
# the inextensible catenary (PROBLEMS.md §7.4), as a chord tension plus a downward force
# ----------------------------------------------------------------------------
#
# With H the horizontal force, tau = H L / xb the chord tension and k = w xb / (2 H) = w L / (2 tau), the
# closed form of the catenary through A and B gives the vertical forces at both ends
#
#     V_B = tau zb / L + w L / 2 + dB,   V_A = tau zb / L - w L / 2 + dA,
#     dB, dA = (w zb / 2) g1(k) +/- (w / 2) xb^2 g2(k) / (sqrt(xb^2 (1 + g2(k)) + zb^2) + L),
#
# g1 = coth k - 1/k, g2 = (sinh k / k)^2 - 1 (intervalcdpr/cables.py derives it). The cable pulls the
# platform with tau u - sigma z, sigma = V_B - tau zb / L = w L / 2 + dB, and the winch-end tension is
# T_A^2 = H^2 + V_A^2 = T_par^2 + dA (2 P + dA) with P = tau zb / L - w L / 2 and T_par the parabola's.

def catenary_shape_terms(k) -> tuple:
    """Enclosures of ``g1 = coth k - 1/k`` and ``g2 = (sinh k / k)^2 - 1`` over the ball ``k > 0``.
    Both are increasing for ``k > 0`` (``g1' = 1/k^2 - 1/sinh^2 k > 0``; ``sinh k / k`` increases), so
    they are evaluated in arb at the two ends of the ball. ``None`` if ``k`` is not proven positive."""
    if not k > 0:
        return None
    a, b = k.lower(), k.upper()

    def g1(t):
        return t.coth() - 1 / t

    def g2(t):
        s = t.sinh() / t
        return s * s - 1
    return g1(a).lower().union(g1(b).upper()), g2(a).lower().union(g2(b).upper())


def catenary_deviations(xb2, zb, L, w, tau) -> tuple | None:
    """Enclosures ``(dA, dB)`` of the catenary's vertical end forces against the parabola's, for every
    span in the balls ``xb2 = xb^2``, ``zb``, ``L`` and every chord tension in the ball ``tau > 0``
    (``None`` if ``tau`` is not proven positive)."""
    if not tau > 0:
        return None
    g = catenary_shape_terms(w * L / (2 * tau))
    if g is None:
        return None
    g1, g2 = g
    t1 = w * zb / 2 * g1
    t2 = w / 2 * xb2 * g2 / ((xb2 * (1 + g2) + arb_square(zb)).sqrt() + L)
    return t1 - t2, t1 + t2


def catenary_winch_tension_squared(f, xb2, zb, L, w, tau):
    """Enclosure of ``T_A^2`` of the catenary with chord tension in the ball ``tau``: ``T_par^2 + E``,
    ``T_par^2 = f^2 + w^2 xb^2 / 4`` (``f`` an enclosure of ``tau - w zb / 2``), ``E = dA (2 P + dA)``;
    ``None`` if ``tau`` is not proven positive."""
    dev = catenary_deviations(xb2, zb, L, w, tau)
    if dev is None:
        return None
    dA = dev[0]
    P = tau * zb / L - w * L / 2
    return winch_tension_squared(f, xb2, w) + dA * (2 * P + dA)


def catenary_outer_sets(xb2, zb, L, w, tmin, tmax) -> list:
    """Boxes ``(tau, sigma)`` (arb balls) that hold every admissible state of the cable (``H > 0``,
    winch-end tension in ``[tmin, tmax]``) at every point of the balls ``xb2``, ``zb``, ``L``:

    * ``H <= T_A <= tmax``, so ``tau = H L / xb <= tmax L / xb`` (``tcap``);
    * taut part, ``k <= 1`` (``tau >= w L / 2``): ``sigma = w L / 2 + dB``; ``T_par^2 = T_A^2 - E`` lies in
      ``[tmin^2 - E+, tmax^2 - E-]`` with ``E`` enclosed over ``[w L / 2, tcap]``, so ``tau`` lies in the
      parabolic hull of those limits (:func:`chord_tension_hull`);
    * deep-sag part, ``k >= 1``: ``0 < tau <= w L / 2``; ``sigma = V_B - tau zb / L`` is at most
      ``T_B + w |zb| / 2 = T_A + w zb + w |zb| / 2`` and at least ``w (L + min(zb, 0)) / 2``
      (``sigma = sqrt((w xb s / 2)^2 + (w zb / 2)^2) + (w zb / 2) g1(k)``, ``s = sinh k / k >= 1``, ``0 < g1 < 1``).

    Empty parts are left out. ``None`` if ``xb`` is not proven positive (a vertical chord: ``tau`` is
    not bounded)."""
    if not xb2 > 0:
        return None
    half = w * L / 2
    tcap = (tmax * L / xb2.sqrt()).upper()
    sets = []
    lo_t = half.lower()
    if lo_t <= tcap:
        tr = lo_t.union(tcap)
        dev = catenary_deviations(xb2, zb, L, w, tr)
        E = None if dev is None else dev[0] * (2 * (tr * zb / L - half) + dev[0])
        if E is not None and E.is_finite():
            tmax2 = (tmax * tmax - E.lower()).upper()
            tmin2 = (tmin * tmin - E.upper()).lower()
            tlo, thi = chord_tension_hull(xb2, zb, w, (tmin2.sqrt() if tmin2 > 0 else arb(0)),
                                          (tmax2.sqrt() if tmax2 > 0 else arb(0)))
            tlo, thi = (tlo if tlo > lo_t else lo_t), (thi if thi < tcap else tcap)
        else:
            tlo, thi = lo_t, tcap
        if tlo <= thi:
            tau = tlo.union(thi)
            dev = catenary_deviations(xb2, zb, L, w, tau)
            if dev is None:
                return None
            sets.append((tau, half + dev[1]))
    thi = half.upper() if half.upper() < tcap else tcap
    s_lo = (w * (L + (zb.lower() if zb.lower() < 0 else arb(0))) / 2).lower()
    s_hi = (tmax + w * zb + w * zb.abs_upper() / 2).upper()
    sets.append((arb(0).union(thi), (s_lo if s_lo > 0 else arb(0)).union(s_hi)))
    return sets
