"""Slack boundaries: the solutions of a taut set with one tension exactly 0, decided rigorously.

Where a one-parameter family of a smaller taut set ``W'`` (a single cable's family, or a pair
family when the load point is at one of the pair's anchors: :mod:`solvers.families`) reaches the
sphere of a cable ``k`` (``|B_k(θ*) − A_k| = ρ_k``), the point is a solution of the set
``W = W' ∪ {k}``'s equations with ``τ_k = 0`` exactly: not an isolated ``|W|``-taut equilibrium but
the end of the family's arc. It lies on the boundary ``τ_k = 0`` of ``W``'s search domain, where the
solver cannot isolate it, so it stays undecided. This module decides those boxes (pair sets from
single-cable families, triple sets from pair families):

1. the end point ``E`` is known in closed form (``θ*`` from the family's exact slack polynomial,
   every coordinate an exact constant enclosed in arb: :func:`intervalcdpr.rounding.enclose_real`);
   it is a zero of ``W``'s equations (rigid body and lengths by construction, equilibrium with the
   family's tensions and ``τ_k = 0``);
2. a box ``U`` containing ``E`` and the undecided boxes near it, with ``τ_k`` of either sign, is
   proven by the Krawczyk test in arb (:class:`intervalcdpr.rigorous.ArbSystem`) to hold exactly
   one zero of ``W``'s equations; that zero is ``E``.

So every undecided box inside ``U`` holds no solution but ``E``, which has ``τ_k = 0``: it is
reported as the end of the family's arc, and the box is decided. The Krawczyk test needs the
equations to be regular at ``E`` (the family crosses the sphere transversally); where it is not
proven the boxes stay undecided.

What a certificate must hold to re-prove one end point: ``W``'s exact equations and variables (those
of the ``roots`` kind), the Krawczyk box ``U`` (:attr:`SlackBoundary.box`, floats) and the
enclosure of ``E`` (``lo``, ``hi``); a checker re-runs the Krawczyk test on ``U`` in arb and checks
``E ⊂ U`` and that ``E``'s enclosure has ``τ_k`` containing 0 (the closed form of ``E`` is then not
needed: the unique zero in ``U`` is the only solution there, whatever it is).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy

from intervalcdpr.expr import System
from intervalcdpr.rigorous import ArbSystem
from intervalcdpr.rounding import enclose_real

from .families import families_of
from .formulation import Formulation

__all__ = ["SlackBoundary", "slack_boundaries", "resolve_slack_boundaries"]

#: half-widths (relative to 1 + |E|) of the Krawczyk boxes tried around an end point
_RADII = (1e-12, 1e-10, 1e-8, 1e-6)


@dataclass
class SlackBoundary:
    """An end point of the family (``branch``) of the taut set ``family_taut`` (0-based, the anchor
    ``cable`` its pivot) where cable ``zero`` reaches its length: its enclosure ``[lo, hi]`` in the
    formulation's variables and the family angle ``theta`` (enclosure, in [0, 2π)). ``box``: once
    decided, the box ``(ulo, uhi)`` proven by Krawczyk in arb to hold exactly one zero, this one."""

    cable: int
    zero: int
    branch: str
    theta: tuple[float, float]
    lo: np.ndarray
    hi: np.ndarray
    family_taut: tuple = ()
    box: tuple | None = None

    def to_dict(self) -> dict:
        d = {"family_cable": self.cable + 1, "family_taut": [c + 1 for c in (self.family_taut or (self.cable,))],
             "branch": self.branch, "zero_tension_cable": self.zero + 1, "theta": list(self.theta)}
        if self.box is not None:
            d["krawczyk_box"] = [np.asarray(self.box[0]).tolist(), np.asarray(self.box[1]).tolist()]
        return d


def _end_point_box(form: Formulation, fam, theta: tuple[float, float], zero: int) -> tuple[np.ndarray, np.ndarray]:
    """An enclosure ``(lo, hi)`` of the formulation's variables at the family's point with ``θ`` in the
    float interval ``theta`` and ``τ_zero = 0``: the platform points as functions of θ evaluated in
    outward-rounded interval arithmetic over ``theta`` (:class:`intervalcdpr.expr.System`), the
    load point and the tensions (constant along the family) enclosed from their exact values
    (homogeneous tensions: ``u_0 = 1/√(1 + Σ(τ_c/|F|)²)``, ``u_c = u_0 τ_c/|F|``)."""
    t = sympy.Symbol("theta")
    pts = fam.points(t)
    G = fam.load_point()
    F = sympy.Matrix(form.robot.force)
    Fn = sympy.sqrt(F.dot(F))
    exprs = {}
    for k, p in enumerate(pts):
        for c, v in zip("xyz", p):
            exprs[f"{c}{k + 1}"] = v
    tau = dict(fam.tensions)
    tau[zero] = sympy.Integer(0)
    const = {c: v for c, v in zip(("gx", "gy", "gz"), G)}
    u0 = 1 / sympy.sqrt(1 + sum((v / Fn) ** 2 for v in tau.values()))
    const["u0"] = u0
    for c, v in tau.items():
        const[f"tau{c + 1}"] = v
        const[f"u{c + 1}"] = u0 * v / Fn
    names = [n for n in form.names if n in exprs]
    plo, phi = System([exprs[n] for n in names], [t]).eval(np.array([[theta[0]]]), np.array([[theta[1]]]))
    box = {n: (plo[0, q], phi[0, q]) for q, n in enumerate(names)}
    lo = np.empty(len(form.names))
    hi = np.empty(len(form.names))
    for v, name in enumerate(form.names):
        lo[v], hi[v] = box[name] if name in box else enclose_real(const[name])
    return lo, hi


def slack_boundaries(form: Formulation) -> list[SlackBoundary]:
    """The family end points that are zeros of a pair or triple set's equations with one tension 0:
    for each cable ``k`` of the set, the ends of the families of the rest of the set
    (:func:`solvers.families.families_of`) where cable ``k`` reaches its length."""
    if len(form.taut) not in (2, 3):
        return []
    out = []
    for k in form.taut:
        rest = tuple(c for c in form.taut if c != k)
        for fam in families_of(form.robot, form.lengths, rest):
            kind, thetas = fam.ends(k)
            if kind != "arc":
                continue
            for theta in thetas:
                lo, hi = _end_point_box(form, fam, enclose_real(theta), k)
                turns = sympy.floor(float(theta) / (2 * np.pi))           # report θ in [0, 2π)
                out.append(SlackBoundary(fam.cable, k, fam.branch, enclose_real(theta - turns * 2 * sympy.pi),
                                         lo, hi, tuple(fam.taut)))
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
    """``(still undecided, equilibria, end points found)`` for a pair or triple set: the undecided boxes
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
            hit.box = (e.unique_lo, e.unique_hi)            # the root's uniqueness box, proven in arb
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
        end.box = (ulo, uhi)
        inside = [u for u in near if np.all(ulo <= np.asarray(u["lo"])) and np.all(np.asarray(u["hi"]) <= uhi)]
        rest = [u for u in rest if not any(u is v for v in inside)]
        if inside and not any(end is f for f in found):
            found.append(end)
    return rest, kept, found
