"""Families of the DGP, certified: every equilibrium with exactly one taut cable, and those of a pair
whose load point is at one of its platform anchors (:func:`pair_set_at_anchor`).

With only cable ``i`` taut the equilibrium is closed form (PROBLEMS.md §4.4). The force balance
``t_i (A_i − B_i) + F = 0`` puts the cable along the load direction ``f = F/|F|``:
``B_i = A_i + ρ_i f`` and ``τ_i = |F|``; the moment balance about ``B_i``, ``(G − B_i) × F = 0``,
puts the load point on the same line, ``G = B_i + λ f`` with ``|λ| = d = |g − b_i|`` (platform
frame). So:

* ``d > 0``: two one-parameter families, ``λ = d`` (G below B_i, *hanging*) and ``λ = −d``
  (G above, *balanced*). The rotations taking ``g − b_i`` to ``λ f`` are
  ``R(θ) = Rot(f, θ) R0``, ``R0`` one of them (exact), ``θ`` the parameter;
* ``d = 0`` (G at the cable's platform anchor): one three-parameter family, every rotation.

Every other cable ``k`` must be slack, ``|B_k − A_k|² < ρ_k²``, and ``τ_i = |F|`` must lie in the
tension range when one is given. All decisions below are made on exact sympy constants enclosed
rigorously (:func:`intervalcdpr.rounding.enclose_real`, arb balls); a decision that cannot be made
leaves the family uncertified and reported as undecided, never guessed.

* One parameter: ``|B_k(θ) − A_k|² − ρ_k² = α_k + β_k cos θ + γ_k sin θ`` exactly (``B_k(θ) =
  B_i + R(θ)(b_k − b_i)``), so the slack set of cable ``k`` is the whole circle, nothing, a circle
  minus one point (tangency), or the open arc ``(φ_k + δ_k, φ_k + 2π − δ_k)``,
  ``φ_k = atan2(γ_k, β_k)``, ``δ_k = acos(−α_k / r_k)``, ``r_k = √(β_k² + γ_k²)``. The end points
  are enclosed by arb; once they are proven pairwise distinct, each gap between consecutive end
  points has a constant admissibility (no constraint vanishes inside it), decided at one point.
  The admissible set is the union of the admissible gaps: open arcs with certified end points.
* Three parameters: the rotations are paved in the four quaternion charts ``q_c = 1``,
  ``|q_j| ≤ 1`` (every rotation lies in one; ``R = M(q)/(q·q)``): the slack conditions
  ``2 c_kᵀ M(q) w_k < (ρ_k² − |c_k|² − |w_k|²) q·q`` (``c_k = B_i − A_k``, ``w_k = b_k − b_i``)
  are polynomial in the chart, and the paver returns boxes proven admissible (inner), proven not
  (outer) and the boundary layer below ``eps``.

Pairs with ``G = B_i`` (:func:`pair_families`): the moment balance about ``B_i`` leaves ``τ_j = 0``
(a piece of cable i's three-parameter family) or ``A_j``, ``B_j``, ``B_i`` collinear, which puts
``B_i`` on two circles in the vertical plane of ``A_i``, ``A_j``; each admissible point gives a
one-parameter family, the rotations about the line ``A_j B_i`` (:class:`OneParameterFamily` with
``taut = (i, j)``), whose arcs and stability are decided as a single cable's.

What a certificate must hold to re-prove a family: the robot's exact data (anchors, load, lengths,
tension range), the taut set and, for a pair, the pivot cable, the sign ``s`` of ``L = ρ_j + s d`` and
the side of the line ``A_i A_j`` (the ``branch``); a checker recomputes the closed form exactly,
re-decides every sign in arb (the discriminant, the tensions, each other cable's slack polynomial
``α + β cos θ + γ sin θ``), and compares the arcs' end enclosures and the stability verdict (the
certified inertia of the exact bordered matrix). Nothing float in the JSON is needed for that.

Stability of a family: ``H t = 0`` along the family's tangent ``t`` (the multiplier is constant
on it), so the reduced Hessian is at best positive *semi*definite. Its inertia on the complement
of the tangent is that of the bordered matrix ``[[H, [g, T]], [[g, T]ᵀ, 0]]`` minus
``(k', k')`` with ``k' = 1 + dim`` (Gould 1985, as in :mod:`solvers.stability`); H, g, T are
constant along the family and exact. ``"neutral"``: proven (0 negative, ``dim`` zero, the rest
positive); ``False``: a negative eigenvalue proven; ``None``: not proven.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import sympy

from intervalcdpr.expr import System
from intervalcdpr.linalg import certify_inertia
from intervalcdpr.paver import ConstraintClassifier, Paver
from intervalcdpr.robot import Robot
from intervalcdpr.rounding import enclose_real

from .formulation import STRICT
from .result import Equilibrium

__all__ = ["ArcEnd", "OneParameterFamily", "single_cable_family", "one_parameter_families", "family_stability",
           "NEUTRAL", "load_at_anchor", "pair_families", "pair_set_at_anchor", "families_of"]

#: the stability verdict of a family proven stable transversally to it (its reduced Hessian is
#: positive semidefinite with the family's tangent as its exact kernel)
NEUTRAL = "neutral"

_TWO_PI = 2 * sympy.pi


def _sign(v: sympy.Expr) -> int | None:
    """The sign of the exact constant ``v`` (-1, 0, 1), or None when it cannot be decided: from its
    rigorous enclosure, and when that holds 0, from an exact simplification to 0."""
    v = sympy.sympify(v)
    if v.is_Rational:
        return int(sympy.sign(v))
    lo, hi = enclose_real(v)
    if lo > 0:
        return 1
    if hi < 0:
        return -1
    return 0 if sympy.simplify(v) == 0 else None


def _sign_with_root(a: sympy.Expr, r2: sympy.Expr, sgn: int) -> int | None:
    """The sign of ``a + sgn·√r2`` (``r2 >= 0``) from the signs of ``a`` and ``r2 − a²`` (no new
    radical for the sign decisions to evaluate): for ``sgn = 1``, ``a >= 0`` gives ``+`` (0 when
    ``a = r2 = 0``), ``a < 0`` the sign of ``r2 − a²``; ``sgn = −1`` by symmetry."""
    sa = _sign(sgn * a)
    if sa is None:
        return None
    if sa >= 0:
        sr = 1 if sa > 0 else _sign(r2)
        return None if sr is None else sgn * (1 if sr > 0 else 0)
    d = _sign(sympy.expand(r2 - a ** 2))
    return None if d is None else sgn * d


def _skew(v) -> sympy.Matrix:
    return sympy.Matrix([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def _rotation_taking(a: sympy.Matrix, b: sympy.Matrix) -> sympy.Matrix | None:
    """An exact rotation taking the unit vector ``a`` to the unit vector ``b`` (None: undecidable)."""
    c = a.dot(b)
    s = _sign(1 + c)
    if s is None:
        return None
    if s > 0:
        K = _skew(a.cross(b))
        return sympy.eye(3) + K + K * K / (1 + c)
    # antiparallel: a half-turn about an axis orthogonal to a
    e = sympy.Matrix([1, 0, 0]) if abs(float(a[0])) < 0.9 else sympy.Matrix([0, 1, 0])
    u = a.cross(e)
    u = u / sympy.sqrt(u.dot(u))
    return 2 * u * u.T - sympy.eye(3)


def _tidy(v) -> sympy.Expr:
    """The exact constant ``v`` in a compact form, expanded and with its denominators rationalized
    (exact identities; ``radsimp`` replaces a denominator by a rational only when sympy's ``equals``
    proves them equal). It keeps the trees that arb and sympy's assumptions evaluate small."""
    return sympy.radsimp(sympy.expand(v))


def _enc(v) -> tuple[float, float]:
    """The rigorous float enclosure of an exact constant."""
    return enclose_real(v)


# --------------------------------------------------------------------------
# stability of a family
# --------------------------------------------------------------------------

def family_stability(cables: list, tangents: list) -> tuple:
    """``(stable, note, inertia)`` of a family of equilibria with the taut cables ``cables``, a list of
    ``(s, r, μ)`` per taut cable (``s = B_c − A_c``, ``r = B_c − G``, ``μ = τ_c/ρ_c``, exact and constant
    along the family), and the family's tangent vectors in ``v = (δx, θ)``, exact.

    H and the constraint gradients ``g_c = [s_c; r_c × s_c]`` are those of :mod:`solvers.stability`.
    With ``k`` = the number of gradients plus tangents, ``stable`` is :data:`NEUTRAL` when the bordered
    matrix of H with ``[g, T]`` has the certified inertia ``(6, k)`` (the Hessian restricted to the
    complement of the tangent, in the tangent space of the taut constraints, is positive definite),
    False when it has more than ``k`` negative eigenvalues (a negative eigenvalue of that restriction,
    hence of the reduced Hessian), None otherwise."""
    H = sympy.zeros(6, 6)
    grads = []
    for s, r, mu in cables:
        J = sympy.Matrix.hstack(sympy.eye(3), -_skew(r))
        S = sympy.zeros(6, 6)
        S[3:, 3:] = (s * r.T + r * s.T) / 2 - s.dot(r) * sympy.eye(3)
        H += mu * (J.T * J + S)
        grads.append(sympy.Matrix.vstack(s, r.cross(s)))
    cols = sympy.Matrix.hstack(*grads, *tangents)
    k = cols.shape[1]
    K = sympy.zeros(6 + k, 6 + k)
    K[:6, :6] = H
    K[:6, 6:] = cols
    K[6:, :6] = cols.T
    lo = np.empty((6 + k, 6 + k))
    hi = np.empty_like(lo)
    for a in range(6 + k):
        for b in range(a, 6 + k):
            lo[a, b], hi[a, b] = _enc(sympy.expand(K[a, b]))
            lo[b, a], hi[b, a] = lo[a, b], hi[a, b]
    n_pos, n_neg = (int(v) for v in certify_inertia(lo, hi))
    dim = len(tangents)
    if n_pos < 0:
        return None, "inertia of the family's bordered Hessian not certified", None
    if n_neg == k and n_pos == 6:
        return NEUTRAL, (f"neutral: reduced Hessian positive semidefinite, zero exactly along the {dim}-parameter "
                         f"family (certified inertia {(n_pos, n_neg)} with k' = {k})"), (n_pos, n_neg)
    if n_neg > k:
        return False, (f"unstable: the reduced Hessian has {n_neg - k} negative eigenvalue(s) transversally to the "
                       f"family (certified inertia {(n_pos, n_neg)} with k' = {k})"), (n_pos, n_neg)
    return None, f"inconsistent inertia {(n_pos, n_neg)} for k' = {k}", (n_pos, n_neg)


# --------------------------------------------------------------------------
# one-parameter families
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class ArcEnd:
    """An end point of an admissible arc: ``θ`` (exact sympy, and its float enclosure), where
    cable ``cable`` (0-based) is exactly at its length."""

    theta: sympy.Expr
    lo: float
    hi: float
    cable: int

    def to_dict(self) -> dict:
        return {"theta": [self.lo, self.hi], "cable": self.cable + 1}


@dataclass
class OneParameterFamily:
    """A one-parameter family of equilibria, exact data: the rotations ``R(θ) = Rot(axis, θ) R0``
    about the line through ``Bi`` (the anchor ``B_cable``, fixed) along the unit vector ``axis``;
    every platform anchor is ``B_k(θ) = Bi + R(θ)(b_k − b_cable)`` and the load point
    ``G = Bi + lam · axis`` (on the axis, so fixed).

    * single cable (``taut = (cable,)``): ``axis = f`` the load direction, ``lam = ±|g − b_i|``,
      ``branch`` "hanging" (G below B_i) or "balanced";
    * pair ``{i, j}`` with the load point at ``b_i`` (``taut = (i, j)``, ``cable = i``, ``lam = 0``):
      ``axis = e``, the direction of the line through ``A_j``, ``B_j`` and ``B_i``; ``branch`` names
      the order of those points and the side of the line ``A_i A_j`` (:func:`pair_families`).

    ``tensions``: ``{c: τ_c}`` for the taut cables, exact and constant along the family."""

    cable: int
    branch: str
    lam: sympy.Expr
    axis: sympy.Matrix
    Bi: sympy.Matrix
    R0: sympy.Matrix
    robot: Robot
    lengths: tuple
    taut: tuple = ()
    tensions: dict | None = None

    def __post_init__(self):
        if not self.taut:
            self.taut = (self.cable,)
        if self.tensions is None:
            F = sympy.Matrix(self.robot.force)
            self.tensions = {self.cable: sympy.sqrt(F.dot(F))}

    def rotation(self, theta) -> sympy.Matrix:
        """``R(θ)`` (exact for an exact θ)."""
        K = _skew(self.axis)
        return (sympy.eye(3) + sympy.sin(theta) * K + (1 - sympy.cos(theta)) * K * K) * self.R0

    def points(self, theta) -> list[sympy.Matrix]:
        """The platform anchors B_k(θ), base frame (exact for an exact θ)."""
        R = self.rotation(theta)
        Pi = sympy.Matrix(self.robot.cables[self.cable].platform)
        return [self.Bi + R * (sympy.Matrix(c.platform) - Pi) for c in self.robot.cables]

    def load_point(self) -> sympy.Matrix:
        return self.Bi + self.lam * self.axis

    def stability(self) -> tuple:
        """``(stable, note, inertia)`` of the family (:func:`family_stability`): the taut cables'
        ``s``, ``r`` and ``μ`` are constant along it (their anchors lie on the axis), the tangent is
        ``(0, axis)`` (G is on the axis)."""
        pts = self.points(0)
        G = self.load_point()
        cables = [(pts[c] - sympy.Matrix(self.robot.cables[c].base), pts[c] - G,
                   self.tensions[c] / sympy.sympify(self.lengths[c])) for c in self.taut]
        return family_stability(cables, [sympy.Matrix.vstack(sympy.zeros(3, 1), self.axis)])

    def slack_coefficients(self, k: int) -> tuple:
        """``(α, β, γ)``: ``|B_k(θ) − A_k|² − ρ_k² = α + β cos θ + γ sin θ`` exactly (expanded, once
        per cable)."""
        memo = self.__dict__.setdefault("_coefficients", {})
        if k in memo:
            return memo[k]
        P = [sympy.Matrix(c.platform) for c in self.robot.cables]
        c = self.Bi - sympy.Matrix(self.robot.cables[k].base)
        w = self.R0 * (P[k] - P[self.cable])
        fw, cf = self.axis.dot(w), c.dot(self.axis)
        alpha = c.dot(c) + (P[k] - P[self.cable]).dot(P[k] - P[self.cable]) - sympy.sympify(self.lengths[k]) ** 2 \
            + 2 * fw * cf
        beta = 2 * c.dot(w - fw * self.axis)
        gamma = 2 * c.dot(self.axis.cross(w))
        memo[k] = tuple(sympy.expand(v) for v in (alpha, beta, gamma))
        return memo[k]

    def ends(self, k: int) -> tuple[str, list[sympy.Expr]]:
        """How cable ``k``'s slackness varies along the family: ``("always", [])``,
        ``("never", [])``, ``("touch", [φ])`` (slack except at φ), ``("arc", [φ+δ, φ+2π−δ])``
        (slack on that open arc), or ``("undecided", [])``."""
        alpha, beta, gamma = self.slack_coefficients(k)
        r2 = sympy.expand(beta ** 2 + gamma ** 2)
        r = sympy.sqrt(r2)
        s_max, s_min = _sign_with_root(alpha, r2, 1), _sign_with_root(alpha, r2, -1)
        if s_min is not None and s_min >= 0:
            return "never", []
        if s_max == -1:
            return "always", []
        if s_min is None or s_max is None:
            return "undecided", []
        # r > 0 here (alpha - r < 0 <= alpha + r); keep atan2 away from its branch cut
        if float(beta) >= 0:
            phi = sympy.atan2(gamma, beta, evaluate=False)
        else:
            phi = sympy.atan2(-gamma, -beta, evaluate=False) + sympy.pi
        if s_max == 0:
            return "touch", [phi]
        delta = sympy.acos(-alpha / r, evaluate=False)
        return "arc", [phi + delta, phi + _TWO_PI - delta]

    def slack_value(self, k: int, theta: float) -> tuple[float, float]:
        """Enclosure of ``|B_k(θ) − A_k|² − ρ_k²`` at the float ``θ``."""
        alpha, beta, gamma = self.slack_coefficients(k)
        t = sympy.Rational(theta)
        return _enc(alpha + beta * sympy.cos(t, evaluate=False) + gamma * sympy.sin(t, evaluate=False))


def one_parameter_families(robot: Robot, lengths, i: int) -> list[OneParameterFamily] | None:
    """The two one-parameter families of cable ``i`` (hanging, balanced); ``[]`` when G is at
    the cable's platform anchor (a three-parameter family), None when that cannot be decided."""
    F = sympy.Matrix(robot.force)
    f = F / sympy.sqrt(F.dot(F))
    d = sympy.Matrix(robot.point) - sympy.Matrix(robot.cables[i].platform)
    signs = [_sign(v) for v in d]
    if any(s is None for s in signs):
        return None
    if all(s == 0 for s in signs):
        return []
    dn = sympy.sqrt(d.dot(d))
    Bi = sympy.Matrix(robot.cables[i].base) + sympy.sympify(lengths[i]) * f
    out = []
    for branch, sgn in (("hanging", 1), ("balanced", -1)):
        R0 = _rotation_taking(d / dn, sgn * f)
        if R0 is None:
            return None
        out.append(OneParameterFamily(i, branch, sgn * dn, f, Bi, R0, robot, tuple(lengths)))
    return out


def _admissible_arcs(fam: OneParameterFamily) -> tuple[list | None, str]:
    """``(arcs, note)``: the admissible open arcs ``[(ArcEnd | None, ArcEnd | None), ...]``
    (``(None, None)``: the whole circle), ``[]`` when none, None when undecidable."""
    others = [k for k in range(fam.robot.m) if k not in fam.taut]
    ends: list[tuple[sympy.Expr, int]] = []
    for k in others:
        kind, thetas = fam.ends(k)
        if kind == "never":
            return [], f"cable {k + 1} is never slack on the family"
        if kind == "undecided":
            return None, f"cable {k + 1}: its slack arc could not be decided"
        ends.extend((t, k) for t in thetas)
    if not ends:
        return [(None, None)], "every other cable slack on the whole family"
    # a cut angle away from every end point, then every end point in (cut, cut + 2π)
    approx = sorted(float(t) % (2 * math.pi) for t, _ in ends)
    gaps = [(approx[(j + 1) % len(approx)] - approx[j]) % (2 * math.pi) or 2 * math.pi for j in range(len(approx))]
    j = int(np.argmax(gaps))
    cut = float(approx[j] + 0.5 * gaps[j])
    cut_lo, _ = _enc(sympy.Rational(cut))
    top_lo, _ = _enc(sympy.Rational(cut) + _TWO_PI)
    pts: list[ArcEnd] = []
    for t, k in ends:
        n = math.floor((float(t) - cut) / (2 * math.pi))
        e = t - n * _TWO_PI
        lo, hi = _enc(e)
        if not (cut_lo < lo and hi < top_lo):
            return None, "an end point could not be placed on the circle"
        pts.append(ArcEnd(e, lo, hi, k))
    pts.sort(key=lambda p: p.lo)
    for a, b in zip(pts, pts[1:]):
        if not a.hi < b.lo:
            return None, f"end points of cables {a.cable + 1} and {b.cable + 1} not separated"
    arcs = []
    for j, a in enumerate(pts):
        b = pts[(j + 1) % len(pts)]
        # a float strictly inside the gap (a, b); for the gap across the cut, inside (a, cut + 2π)
        upper = b.lo if j + 1 < len(pts) else top_lo
        theta = 0.5 * (a.hi + upper)
        if not a.hi < theta < upper:
            return None, f"the gap after the end point of cable {a.cable + 1} is too narrow to sample"
        admissible = True
        for k in others:
            lo, hi = fam.slack_value(k, theta)
            if lo >= 0:
                admissible = False
                break
            if not hi < 0:
                return None, f"cable {k + 1}: sign at theta = {theta} not decided"
        if admissible:
            if j + 1 < len(pts):
                arcs.append((a, b))
            else:   # the arc across the cut: its end is the first end point plus 2π
                wrapped = b.theta + _TWO_PI
                arcs.append((a, ArcEnd(wrapped, *_enc(wrapped), b.cable)))
    return [_shifted(a, b) for a, b in arcs], f"{len(arcs)} admissible arc(s), end points certified"


def _shifted(a: ArcEnd, b: ArcEnd) -> tuple[ArcEnd, ArcEnd]:
    """The arc (a, b) moved by a multiple of 2π so that it starts in [0, 2π) (for reading)."""
    n = math.floor(a.lo / (2 * math.pi))
    if n == 0:
        return a, b
    ta, tb = a.theta - n * _TWO_PI, b.theta - n * _TWO_PI
    return ArcEnd(ta, *_enc(ta), a.cable), ArcEnd(tb, *_enc(tb), b.cable)


def _float_vec(v) -> np.ndarray:
    return np.array([float(sympy.N(x, 20)) for x in v])


def _one_parameter_equilibrium(fam: OneParameterFamily, arcs: list) -> Equilibrium:
    """The reported Equilibrium of an admissible one-parameter family (pose at a witness θ; the
    stability of the whole family, :meth:`OneParameterFamily.stability`)."""
    a, b = arcs[0]
    theta0 = 0.0 if a is None else 0.5 * (a.hi + b.lo)
    R = np.array(fam.rotation(sympy.Float(theta0, 30)).evalf(20), dtype=float)
    pts = np.array([_float_vec(p.evalf(20, subs={})) for p in fam.points(sympy.Float(theta0, 30))])
    com = _float_vec(fam.load_point())
    tens = np.zeros(fam.robot.m)
    for c, t in fam.tensions.items():
        tens[c] = float(sympy.N(t, 20))
    stable, note, _ = fam.stability()
    arc_list = []
    for a, b in arcs:
        if a is None:
            lo2, hi2 = _enc(_TWO_PI)
            arc_list.append({"start": {"theta": [0.0, 0.0], "cable": None}, "end": {"theta": [lo2, hi2], "cable": None}})
        else:
            arc_list.append({"start": a.to_dict(), "end": b.to_dict()})
    i = fam.cable
    if len(fam.taut) == 1:
        meaning = f"rotation angle (rad) about the load direction through B_{i + 1}: R(theta) = Rot(f, theta) R0"
    else:
        j = next(c for c in fam.taut if c != i)
        meaning = (f"rotation angle (rad) about the line through A_{j + 1}, B_{j + 1} and B_{i + 1} = G: "
                   "R(theta) = Rot(axis, theta) R0")
    family = {"dim": 1, "branch": fam.branch,
              "parameter": {"name": "theta", "meaning": meaning, "pivot_cable": i + 1,
                            "axis": _float_vec(fam.axis).tolist(), "point": _float_vec(fam.Bi).tolist(),
                            "R0": np.array(fam.R0.evalf(20), dtype=float).tolist()},
              "arcs": arc_list}
    return Equilibrium(tuple(sorted(fam.taut)), tens, pts, com, R, True, stable, family=family, stability_note=note)


# --------------------------------------------------------------------------
# the three-parameter family (G at the cable's platform anchor)
# --------------------------------------------------------------------------

def _quaternion_matrix(q) -> sympy.Matrix:
    """``M(q)`` with ``R = M(q)/(q·q)`` for the quaternion ``q = (q0, q1, q2, q3)``."""
    q0, q1, q2, q3 = q
    return sympy.Matrix([
        [q0 ** 2 + q1 ** 2 - q2 ** 2 - q3 ** 2, 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)],
        [2 * (q1 * q2 + q0 * q3), q0 ** 2 - q1 ** 2 + q2 ** 2 - q3 ** 2, 2 * (q2 * q3 - q0 * q1)],
        [2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), q0 ** 2 - q1 ** 2 - q2 ** 2 + q3 ** 2]])


def _three_parameter_family(robot: Robot, lengths, i: int, eps: float):
    """The family of every rotation about ``B_i = G``: (Equilibrium or None, undecided list)."""
    F = sympy.Matrix(robot.force)
    Fn = sympy.sqrt(F.dot(F))
    f = F / Fn
    Bi = sympy.Matrix(robot.cables[i].base) + sympy.sympify(lengths[i]) * f
    P = [sympy.Matrix(c.platform) for c in robot.cables]
    x = sympy.symbols("qa qb qc")
    charts = []
    for c in range(4):
        q = list(x[:c]) + [sympy.Integer(1)] + list(x[c:])
        M = _quaternion_matrix(q)
        qq = sum(v ** 2 for v in q)
        cons = []
        for k in range(robot.m):
            if k == i:
                continue
            ck = Bi - sympy.Matrix(robot.cables[k].base)
            wk = P[k] - P[i]
            rhs = sympy.sympify(lengths[k]) ** 2 - ck.dot(ck) - wk.dot(wk)
            cons.append(sympy.expand(2 * ck.dot(M * wk) - rhs * qq))
        S = System(cons, list(x))
        n = len(cons)
        pav = Paver(ConstraintClassifier(S, lo=np.full(n, -np.inf), hi=np.full(n, STRICT)), eps=eps)
        charts.append(pav.pave(-np.ones(3), np.ones(3)))
    inner = sum(len(p.inner_lo) for p in charts)
    boundary = sum(len(p.boundary_lo) for p in charts)
    und = []
    if inner == 0:
        if boundary:
            und.append({"taut": [i + 1], "family": "every rotation about G = B_%d" % (i + 1),
                        "note": f"no rotation proven admissible; {boundary} boundary boxes (eps {eps})"})
        return None, und
    c0 = next(c for c, p in enumerate(charts) if len(p.inner_lo))
    mid = 0.5 * (charts[c0].inner_lo[0] + charts[c0].inner_hi[0])
    q = np.insert(mid, c0, 1.0)
    q = q / np.linalg.norm(q)
    R = np.array(_quaternion_matrix(q).evalf(), dtype=float)
    Bf = _float_vec(Bi)
    Pf = robot.platform_points()
    pts = np.array([Bf + R @ (Pf[k] - Pf[i]) for k in range(robot.m)])
    tens = np.zeros(robot.m)
    tens[i] = float(Fn)
    s = Bi - sympy.Matrix(robot.cables[i].base)
    e3 = sympy.eye(3)
    tangents = [sympy.Matrix.vstack(sympy.zeros(3, 1), e3[:, j]) for j in range(3)]
    stable, note, _ = family_stability([(s, sympy.zeros(3, 1), Fn / sympy.sympify(lengths[i]))], tangents)
    family = {"dim": 3,
              "parameter": {"name": "q", "meaning": "rotation R = M(q)/(q.q) about G = B_%d; chart c: q_c = 1, the "
                                                    "other three components in [-1, 1] (the boxes' coordinates)" % (i + 1),
                            "point": Bf.tolist()},
              "paving": {"eps": eps,
                         "charts": [{"chart": c, "inner": [p.inner_lo.tolist(), p.inner_hi.tolist()],
                                     "boundary": [p.boundary_lo.tolist(), p.boundary_hi.tolist()]}
                                    for c, p in enumerate(charts)],
                         "counts": {"inner": inner, "boundary": boundary,
                                    "outer": sum(len(p.outer_lo) for p in charts)}}}
    return Equilibrium((i,), tens, pts, Bf.copy(), R, True, stable, family=family, stability_note=note), und


# --------------------------------------------------------------------------
# pair families (the load point at the platform anchor of one of the pair)
# --------------------------------------------------------------------------

def load_at_anchor(robot: Robot, i: int) -> bool | None:
    """Is the load point exactly the platform anchor of cable ``i`` (``g = b_i``)? None: undecidable."""
    d = sympy.Matrix(robot.point) - sympy.Matrix(robot.cables[i].platform)
    signs = [_sign(v) for v in d]
    if any(v is None for v in signs):
        return None
    return all(v == 0 for v in signs)


def _in_range(tau: sympy.Expr, tension) -> bool | None:
    """Is the exact tension ``τ`` strictly positive and in the range ``tension`` (closed; None: no
    upper bound)? None: undecidable, or exactly 0 (a point shared with another piece)."""
    s = _sign(tau)
    if s is None or s == 0:
        return None
    if s < 0:
        return False
    if tension is None:
        return True
    lo, hi = _sign(tau - sympy.sympify(tension[0])), _sign(sympy.sympify(tension[1]) - tau)
    if lo is None or hi is None:
        return None
    return lo >= 0 and hi >= 0


def pair_families(robot: Robot, lengths, i: int, j: int, tension=None
                  ) -> tuple[list[OneParameterFamily] | None, str]:
    """The equilibria of the pair ``{i, j}`` with ``τ_j ≠ 0`` when the load point is at ``b_i``:
    ``(families, note)``, the families None when a decision could not be made.

    With ``G = B_i`` the moment balance about ``B_i`` is ``t_j (B_j − B_i) × (A_j − B_j) = 0``, so
    ``τ_j = 0`` (cable i alone: its three-parameter family with cable j at its length, not a pair
    equilibrium) or ``A_j``, ``B_j``, ``B_i`` are collinear: ``B_j = A_j + ρ_j e`` and
    ``B_i = A_j + L e`` with ``|e| = 1``, ``L = ρ_j + s d``, ``s = ±1``, ``d = |b_j − b_i|``. The force
    balance ``t_i (A_i − B_i) + c (A_j − B_i) + F = 0`` (``c = τ_j / L``) then holds only if F lies in
    the plane of ``A_i``, ``A_j``, ``B_i``: when ``A_j − A_i`` is not along F, the vertical plane
    through ``A_i`` and ``A_j``. There ``B_i`` is an intersection of the circles ``|B_i − A_i| = ρ_i``
    and ``|B_i − A_j| = |L|`` (up to two points per ``s``), and the tensions follow from the 2 × 2
    force balance (Cramer with cross products). Each such ``B_i`` with ``τ_i > 0`` and ``τ_j > 0``
    (in the range, when one is given) gives one family: the rotations about the line ``A_j B_i``
    (they keep ``B_i``, ``B_j`` and the tensions; every member is an equilibrium of the pair).

    Every sign is decided on exact constants (:func:`_sign`); an undecidable one (a tangency, a
    tension exactly 0, an anchor on the load line) returns None, never a guess."""
    F = sympy.Matrix(robot.force)
    f = F / sympy.sqrt(F.dot(F))
    A = [sympy.Matrix(c.base) for c in robot.cables]
    P = [sympy.Matrix(c.platform) for c in robot.cables]
    rho_i, rho_j = sympy.sympify(lengths[i]), sympy.sympify(lengths[j])
    w = P[j] - P[i]
    d = sympy.sqrt(w.dot(w))
    if _sign(d) != 1:
        return None, f"platform anchors {i + 1} and {j + 1} not proven distinct"
    av = A[j] - A[i]
    normal = av.cross(f)
    ns = [_sign(v) for v in normal]
    if any(v is None for v in ns) or all(v == 0 for v in ns):
        return None, f"base anchors {i + 1} and {j + 1} on one load line (or not decided): the plane is not unique"
    a = sympy.sqrt(av.dot(av))
    ehat = (av / a).applyfunc(_tidy)
    nhat = f - f.dot(ehat) * ehat
    nhat = (nhat / sympy.sqrt(_tidy(nhat.dot(nhat)))).applyfunc(_tidy)   # in the vertical plane, ⟂ A_i A_j
    m = (normal / sympy.sqrt(normal.dot(normal))).applyfunc(_tidy)
    u = (w / d).applyfunc(_tidy)
    k = int(np.argmin([abs(float(c)) for c in u]))
    n = u.cross(sympy.eye(3)[:, k])
    n = (n / sympy.sqrt(_tidy(n.dot(n)))).applyfunc(_tidy)
    frame_u = sympy.Matrix.hstack(u, n, u.cross(n))
    out = []
    for s in (1, -1):
        L = rho_j + s * d
        if _sign(L) in (None, 0):
            return None, f"B_{i + 1} at A_{j + 1} not excluded"
        x = _tidy((rho_i ** 2 - L ** 2 + a ** 2) / (2 * a))
        h2 = rho_i ** 2 - x ** 2
        sh = _sign(h2)
        if sh is None or sh == 0:
            return None, "the two circles tangent (or not decided)"
        if sh < 0:
            continue
        h = sympy.sqrt(_tidy(h2))
        for side in (1, -1):
            Bi = (A[i] + x * ehat + side * h * nhat).applyfunc(_tidy)
            e = ((Bi - A[j]) / L).applyfunc(_tidy)
            p, q = A[i] - Bi, A[j] - Bi
            pq = p.cross(q)
            n2 = pq.dot(pq)
            t_i = q.cross(F).dot(pq) / n2                    # t_i p + c q = −F
            c = -p.cross(F).dot(pq) / n2
            tau_i, tau_j = _tidy(rho_i * t_i), _tidy(c * L)
            ok = [_in_range(tau_i, tension), _in_range(tau_j, tension)]
            if False in ok:
                continue
            if None in ok:
                return None, "a tension of the pair not proven positive and in range"
            # B_j − B_i = (ρ_j − L) e = −s d e: R0 takes the frame (u, n, u × n) of u = w/d to the
            # frame (v, m, v × m) of v = −s e, m the unit normal of the plane (v lies in it): products
            # of exact robot constants and e, no new radical, no division (compact trees)
            v = -s * e
            R0 = (sympy.Matrix.hstack(v, m, v.cross(m)) * frame_u.T).applyfunc(sympy.expand)
            order = (f"A{j + 1}-B{j + 1}-B{i + 1}" if s > 0 else
                     (f"A{j + 1}-B{i + 1}-B{j + 1}" if _sign(L) > 0 else f"B{i + 1}-A{j + 1}-B{j + 1}"))
            branch = f"collinear {order}, {'load' if side > 0 else 'far'} side of A{i + 1}A{j + 1}"
            out.append(OneParameterFamily(i, branch, sympy.Integer(0), e, Bi, R0, robot, tuple(lengths),
                                          (i, j), {i: tau_i, j: tau_j}))
    return out, f"{len(out)} pair famil{'y' if len(out) == 1 else 'ies'} (collinear A_{j + 1}, B_{j + 1}, B_{i + 1})"


def _distance_range(robot: Robot, lengths, i: int, j: int) -> tuple:
    """``(lo, hi)``, exact: ``|B_j − A_j|`` over cable ``i``'s three-parameter family (every rotation
    about ``B_i = A_i + ρ_i f``) ranges over ``[|c − d|, c + d]``, ``c = |B_i − A_j|``, ``d = |b_j − b_i|``."""
    F = sympy.Matrix(robot.force)
    Bi = sympy.Matrix(robot.cables[i].base) + sympy.sympify(lengths[i]) * F / sympy.sqrt(F.dot(F))
    cv = Bi - sympy.Matrix(robot.cables[j].base)
    w = sympy.Matrix(robot.cables[j].platform) - sympy.Matrix(robot.cables[i].platform)
    c, d = sympy.sqrt(cv.dot(cv)), sympy.sqrt(w.dot(w))
    return sympy.Abs(c - d), c + d


def _zero_tension_piece_empty(robot: Robot, lengths, i: int, j: int, taut) -> bool:
    """Is the ``τ_j = 0`` piece of the pair ``taut`` (cable i's three-parameter family with cable j
    exactly at its length, the cables off ``taut`` slack) proven empty? True when cable j cannot
    reach its length (``ρ_j ∉ [lo, hi]``, :func:`_distance_range`) or another cable is never slack
    (``ρ_k <= lo``) on the family (the tension range is checked by the caller)."""
    lo, hi = _distance_range(robot, lengths, i, j)
    rho = sympy.sympify(lengths[j])
    if _sign(rho - lo) == -1 or _sign(hi - rho) == -1:
        return True
    for k in range(robot.m):
        if k not in taut and _sign(sympy.sympify(lengths[k]) - _distance_range(robot, lengths, i, k)[0]) in (0, -1):
            return True
    return False


def pair_set_at_anchor(robot: Robot, lengths, taut, tension=None):
    """Every solution of the pair set ``taut = (i, j)`` when the load point is at ``b_i`` (or ``b_j``),
    in closed form: ``(families, undecided, zero_tension)``, or None when G is at neither anchor
    (or that is undecidable: then the pair is searched).

    ``families``: one :class:`Equilibrium` per pair family with an admissible arc (the other cables
    slack; arcs with certified end points, :func:`_admissible_arcs`), ``family = {dim: 1, ...}``;
    ``undecided``: what could not be decided; ``zero_tension``: the solutions with ``τ_j = 0``
    (``slack_boundaries`` entries, JSON form): the rotations of cable i's three-parameter family with
    cable j at its length, a piece of that family's boundary, listed when not proven empty
    (:func:`_zero_tension_piece_empty`). By the
    moment balance (:func:`pair_families`) there is no other solution, so the pair is decided without
    a search."""
    i, j = taut
    at_i, at_j = load_at_anchor(robot, i), load_at_anchor(robot, j)
    if at_i is None or at_j is None or at_i == at_j:
        return None                 # neither anchor (or both: b_i = b_j), or undecidable
    if at_j:
        i, j = j, i
    fams, note = pair_families(robot, lengths, i, j, tension)
    if fams is None:
        return [], [{"taut": [c + 1 for c in sorted(taut)], "note": note}], []
    out, und = [], []
    for fam in fams:
        arcs, anote = _admissible_arcs(fam)
        if arcs is None:
            und.append({"taut": [c + 1 for c in sorted(taut)], "family": fam.branch, "note": anote})
        elif arcs:
            out.append(_one_parameter_equilibrium(fam, arcs))
    zero = []
    if _tension_admissible(robot, tension) is not False and not _zero_tension_piece_empty(robot, lengths, i, j, taut):
        zero.append({"family_cable": i + 1, "family_taut": [i + 1], "branch": "three-parameter",
                     "zero_tension_cable": j + 1, "dim": 2, "theta": None,
                     "note": f"tau_{j + 1} = 0: the rotations about B_{i + 1} = A_{i + 1} + rho_{i + 1} f with cable "
                             f"{j + 1} at its length (the boundary of cable {i + 1}'s three-parameter family there)"})
    return out, und, zero


def families_of(robot: Robot, lengths, taut, tension=None) -> list[OneParameterFamily]:
    """The one-parameter families of the taut set ``taut`` (1 or 2 cables, 0-based) whose ends can be
    zeros of a larger set's equations with one tension 0: a single cable's two families, or the pair
    families of a pair whose load point is at one of its anchors (:func:`pair_families`); ``[]``
    when there are none or they cannot be decided (nothing is then claimed from them)."""
    taut = tuple(taut)
    if len(taut) == 1:
        return one_parameter_families(robot, lengths, taut[0]) or []
    if len(taut) != 2:
        return []
    i, j = taut
    at_i, at_j = load_at_anchor(robot, i), load_at_anchor(robot, j)
    if at_i is None or at_j is None or at_i == at_j:
        return []
    fams, _ = pair_families(robot, lengths, *((i, j) if at_i else (j, i)), tension)
    return fams or []


# --------------------------------------------------------------------------
# the taut set {i}
# --------------------------------------------------------------------------

def _tension_admissible(robot: Robot, tension) -> bool | None:
    """Is ``τ_i = |F|`` in the tension range (None: undecidable)? True without a range."""
    if tension is None:
        return True
    F = sympy.Matrix(robot.force)
    Fn = sympy.sqrt(F.dot(F))
    lo, hi = _sign(Fn - sympy.sympify(tension[0])), _sign(sympy.sympify(tension[1]) - Fn)
    if lo is None or hi is None:
        return None
    return lo >= 0 and hi >= 0


def single_cable_family(robot: Robot, lengths, i: int, tension=None, paving_eps: float = 0.125
                        ) -> tuple[list[Equilibrium], list]:
    """Every equilibrium with only cable ``i`` taut: ``(families, undecided)``.

    ``families``: one :class:`Equilibrium` per non-empty family, with ``family`` the dict
    ``{dim, parameter, arcs | paving}`` (JSON form) and ``certified`` True (the closed form and
    every decision on the admissible set are proven); ``undecided``: what could not be decided
    (then the family is not reported). ``tension``: the (lo, hi) range ``τ_i = |F|`` must lie in.
    ``paving_eps``: the width of the boundary boxes of a three-parameter family's paving.
    """
    ok = _tension_admissible(robot, tension)
    if ok is None:
        return [], [{"taut": [i + 1], "note": "tension |F| against the tension range not decided"}]
    if not ok:
        return [], []
    fams = one_parameter_families(robot, lengths, i)
    if fams is None:
        return [], [{"taut": [i + 1], "note": "whether G is at the cable's platform anchor not decided"}]
    if not fams:
        e, und = _three_parameter_family(robot, lengths, i, paving_eps)
        return ([e] if e is not None else []), und
    out, und = [], []
    for fam in fams:
        arcs, note = _admissible_arcs(fam)
        if arcs is None:
            und.append({"taut": [i + 1], "family": fam.branch, "note": note})
        elif arcs:
            out.append(_one_parameter_equilibrium(fam, arcs))
    return out, und
