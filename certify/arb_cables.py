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
CERTIFIED_CABLE_MODELS = ("straight", "parabolic")


def read_cable_model(data: dict, m: int) -> tuple[str, list]:
    """The ``cables`` table of a certificate: ``(model, weights)`` with ``model`` one of
    :data:`CERTIFIED_CABLE_MODELS` and ``weights`` the arb balls of ``w_j = mass_per_length_j * gravity``
    (N/m, exact expressions, each ``>= 0``; ``gravity > 0``) for the ``m`` cables. ``stiffness``, if
    present, is one entry per cable (an expression, or null: inextensible); the parabolic statics do
    not depend on it, so it is only checked for form. CertificateError names the field."""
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
