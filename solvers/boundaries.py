"""Slack boundaries of a pair set: the solutions with one tension exactly 0, decided rigorously.

Where a one-parameter family of cable ``i`` (:mod:`solvers.families`) reaches the sphere of
cable ``j`` (``|B_j(θ*) − A_j| = ρ_j``), the point is a solution of the pair set ``{i, j}``'s
equations with ``τ_j = 0`` exactly: not an isolated 2-taut equilibrium but the end of the
family's arc. It lies on the boundary ``τ_j = 0`` of the pair's search domain, where the solver
cannot isolate it, so it stays undecided. This module decides those boxes:

1. the end point ``E`` is known in closed form (``θ*`` from the family's exact slack polynomial,
   every coordinate an exact constant enclosed in arb: :func:`intervalcdpr.rounding.enclose_real`);
   it is a zero of the pair equations (rigid body and lengths by construction, equilibrium with
   ``τ_i = |F|``, ``τ_j = 0``);
2. a box ``U`` containing ``E`` and the undecided boxes near it, with ``τ_j`` of either sign, is
   proven by the Krawczyk test in arb (:class:`intervalcdpr.rigorous.ArbSystem`) to hold exactly
   one zero of the pair equations; that zero is ``E``.

So every undecided box inside ``U`` holds no solution but ``E``, which has ``τ_j = 0``: it is
reported as the end of the family's arc, and the box is decided. The Krawczyk test needs the pair
equations to be regular at ``E`` (the family crosses the sphere transversally); where it is not
proven the boxes stay undecided.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy

from intervalcdpr.rigorous import ArbSystem
from intervalcdpr.rounding import enclose_real

from .families import one_parameter_families
from .formulation import Formulation

__all__ = ["SlackBoundary", "slack_boundaries", "resolve_slack_boundaries"]

#: half-widths (relative to 1 + |E|) of the Krawczyk boxes tried around an end point
_RADII = (1e-12, 1e-10, 1e-8, 1e-6)


@dataclass
class SlackBoundary:
    """An end point of cable ``cable``'s family (``branch``) where cable ``zero`` reaches its
    length: its enclosure ``[lo, hi]`` in the pair formulation's variables and the family angle."""

    cable: int
    zero: int
    branch: str
    theta: tuple[float, float]
    lo: np.ndarray
    hi: np.ndarray

    def to_dict(self) -> dict:
        return {"family_cable": self.cable + 1, "branch": self.branch, "zero_tension_cable": self.zero + 1,
                "theta": list(self.theta)}


def _end_point_values(form: Formulation, fam, theta, zero: int) -> dict:
    """Exact values of the formulation's variables at the family's point ``θ`` with ``τ_zero = 0``."""
    pts = fam.points(theta)
    G = fam.load_point()
    F = sympy.Matrix(form.robot.force)
    Fn = sympy.sqrt(F.dot(F))
    val = {}
    for k, p in enumerate(pts):
        for c, v in zip("xyz", p):
            val[f"{c}{k + 1}"] = v
    for c, v in zip(("gx", "gy", "gz"), G):
        val[c] = v
    i = fam.cable
    val[f"tau{i + 1}"], val[f"tau{zero + 1}"] = Fn, sympy.Integer(0)
    half = sympy.sqrt(2) / 2                      # u0 = u_i = 1/sqrt(2): tau_i = |F| u_i / u0
    val["u0"], val[f"u{i + 1}"], val[f"u{zero + 1}"] = half, half, sympy.Integer(0)
    return val


def slack_boundaries(form: Formulation) -> list[SlackBoundary]:
    """The family end points that are zeros of a pair set's equations with one tension 0."""
    if len(form.taut) != 2:
        return []
    out = []
    for i, j in (form.taut, form.taut[::-1]):
        fams = one_parameter_families(form.robot, form.lengths, i)
        for fam in fams or []:
            kind, thetas = fam.ends(j)
            if kind != "arc":
                continue
            for theta in thetas:
                val = _end_point_values(form, fam, theta, j)
                lo = np.empty(len(form.names))
                hi = np.empty(len(form.names))
                for v, name in enumerate(form.names):
                    lo[v], hi[v] = enclose_real(val[name])
                turns = sympy.floor(float(theta) / (2 * np.pi))           # report θ in [0, 2π)
                out.append(SlackBoundary(i, j, fam.branch, enclose_real(theta - turns * 2 * sympy.pi), lo, hi))
    return out


def _proven_box(arb: ArbSystem, end: SlackBoundary, lo: np.ndarray, hi: np.ndarray):
    """A box around ``end`` and ``[lo, hi]`` (the hull of the undecided boxes near it) proven to hold
    exactly one zero, or None."""
    scale = 1.0 + np.abs(end.lo)
    for r in _RADII:
        ulo = np.minimum(lo, end.lo) - r * scale
        uhi = np.maximum(hi, end.hi) + r * scale
        if arb.krawczyk_check(ulo, uhi).proven:
            return ulo, uhi
    return None


def resolve_slack_boundaries(form: Formulation, undecided: list[dict], equilibria: list
                             ) -> tuple[list[dict], list, list[SlackBoundary]]:
    """``(still undecided, equilibria, end points found)`` for a pair set: the undecided boxes
    decided as family end points (see the module docstring), boxes without a proof kept; a
    certified root whose uniqueness box holds an end point is that end point (``τ_j = 0``), so it
    leaves the equilibria."""
    taut = list(form.taut)
    if not undecided and all(e.tension_lo is not None and np.all(e.tension_lo[taut] > 0) for e in equilibria):
        return undecided, equilibria, []        # nothing can be an end point (τ_j = 0)
    ends = slack_boundaries(form)
    if not ends:
        return undecided, equilibria, []
    found = []
    kept = []
    for e in equilibria:
        hit = next((end for end in ends if e.unique_lo is not None and np.all(e.unique_lo <= end.lo)
                    and np.all(end.hi <= e.unique_hi)), None)
        if hit is None:
            kept.append(e)
        elif not any(hit is f for f in found):
            found.append(hit)
    arb = ArbSystem(form.system.equations, form.system.symbols)
    rest = list(undecided)
    for end in ends:
        tol = 1e-6 * (1.0 + np.abs(end.lo))
        near = [u for u in rest if np.all(np.asarray(u["lo"]) <= end.hi + tol)
                and np.all(end.lo - tol <= np.asarray(u["hi"]))]
        if not near:
            continue
        lo = np.min([u["lo"] for u in near], axis=0)
        hi = np.max([u["hi"] for u in near], axis=0)
        box = _proven_box(arb, end, lo, hi)
        if box is None:
            continue
        ulo, uhi = box
        inside = [u for u in near if np.all(ulo <= np.asarray(u["lo"])) and np.all(np.asarray(u["hi"]) <= uhi)]
        rest = [u for u in rest if not any(u is v for v in inside)]
        if inside and not any(end is f for f in found):
            found.append(end)
    return rest, kept, found
