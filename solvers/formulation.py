"""Equations of the direct geometrico-static problem (DGP) with platform points as unknowns.

Given the cable lengths ρ_i of an under-constrained robot and a set W of taut
cables, find the platform anchor points B_i (base frame) and the tensions τ_i
(i ∈ W) at static equilibrium under the constant load F applied at the
platform point G. Following the R1 formulation of Berti, Merlet & Carricato
(CableCon 2012, eq. 11) and its extension to 4 cables (PROBLEMS.md §4.6):

* unknowns: B_p, B_q, B_r of a non-collinear triple of platform anchors; every
  other anchor B_j as its own unknown; one tension unknown per taut cable; with
  homogeneous tensions and a load point G off the plane of the triple, G too
  (three unknowns and G = B_p + α_G u + β_G v + γ_G u × v), so that every
  equation has degree at most 2;
* rigid body: |B_q − B_p|² = |b_q − b_p|² (three pairs of the triple), and
  B_j = B_p + α_j (B_q − B_p) + β_j (B_r − B_p) + γ_j (B_q − B_p) × (B_r − B_p)
  for the others, with (α_j, β_j, γ_j) from the platform frame (Berti eq. 8)
  — this fixes the chirality, unlike six distances among four points;
* taut cables: |B_i − A_i|² = ρ_i²;
* equilibrium, forces and moments about the base origin, with t_i = τ_i/ρ_i
  (cables pull B_i toward A_i)::

      Σ_{i∈W} t_i (A_i − B_i) + F = 0,     Σ_{i∈W} t_i B_i × A_i + G × F = 0;

* slack cables k ∉ W: τ_k = 0 and the inequality |B_k − A_k|² < ρ_k².

All equations are at most quadratic in the points and bilinear in
(tension, point), and the domain is bounded and complete: every B_i lies in
the sphere of radius ρ_i around A_i (the box A_i ± ρ_i).

Tensions have two parametrizations:

* ``"bounded"`` (a tension range [τ_lo, τ_hi] is given): the unknowns are τ_i;
* ``"homogeneous"`` (no bound needed): unknowns (u_0, u_i) on the unit sphere
  u_0² + Σ u_i² = 1 with τ_i = |F| u_i / u_0 and u_0 ∈ [0, 1]; u_i ∈ [0, 1]
  for τ ≥ 0, or u_i ∈ [−1, 1] when the tension sign is left free. Multiplying
  the equilibrium by u_0/|F| keeps it bilinear. Every finite tension vector
  has exactly one such representation, so no equilibrium is lost.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import sympy

from intervalcdpr.cache import jacobian_nodes
from intervalcdpr.expr import System
from intervalcdpr.robot import Robot, RobotFileError
from intervalcdpr.rounding import enclose_real, up as _up

#: the floats just below 0: ``g <= STRICT`` proves ``g < 0``
STRICT = float(np.nextafter(0.0, -1.0))

#: the tension parametrizations of :func:`build` (``Formulation.mode``): tensions bounded by a
#: given range; homogeneous, nonnegative; homogeneous, any sign
TENSION_MODES = ("bounded", "homogeneous", "homogeneous-signed")


@dataclass
class Formulation:
    """A DGP instance compiled to a :class:`System` with its search box and its reading.

    ``point_index[i]`` gives the three variable indices of B_i (or None when
    B_i is an expression of the triple); ``tension_vars`` the variables of the
    tension unknowns of the taut cables; ``mode`` the tension parametrization.
    """

    system: System
    lo: np.ndarray
    hi: np.ndarray
    taut: tuple[int, ...]
    triple: tuple[int, int, int]
    mode: str
    robot: Robot
    lengths: tuple
    point_exprs: list            # sympy 3-vectors of every B_i in the variables
    g_expr: sympy.Matrix         # the load point G
    tension_exprs: list          # sympy expressions of τ_i (0 for slack), in the variables
    names: list[str]

    def _tape(self, key: str, exprs: list) -> System:
        """``exprs`` compiled to a tape in the formulation's variables, once per formulation (sympy's
        lambdify would cost more)."""
        tapes = self.__dict__.setdefault("_tapes", {})
        if key not in tapes:
            tapes[key] = System([sympy.sympify(e) for e in exprs], self.system.symbols)
        return tapes[key]

    def _value(self, key: str, exprs: list, x: np.ndarray) -> np.ndarray:
        """Float values of ``exprs`` at the point ``x``: midpoints of their interval enclosures."""
        x = np.asarray(x, float)[None]
        lo, hi = self._tape(key, exprs).eval(x, x)
        with np.errstate(invalid="ignore", over="ignore"):
            return 0.5 * lo[0] + 0.5 * hi[0]

    def points(self, x: np.ndarray) -> np.ndarray:
        """Float platform points B_i (m, 3) at a float solution ``x``."""
        return self._value("points", [v for p in self.point_exprs for v in p], x).reshape(-1, 3)

    def tensions(self, x: np.ndarray) -> np.ndarray:
        """Float tensions τ_i (m,), 0 for the slack cables, at a float solution ``x``."""
        return self._value("tensions", list(self.tension_exprs), x)

    def tension_enclosure(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bounds ``(tlo, thi)``, each (m,), with ``tlo <= τ(x) <= thi`` for every x in the box
        ``[lo, hi]`` (outward-rounded natural interval extension; [0, 0] for the slack cables)."""
        tlo, thi = self._tape("tensions", list(self.tension_exprs)).eval(np.asarray(lo, float)[None],
                                                                          np.asarray(hi, float)[None])
        return tlo[0], thi[0]

    def com(self, x: np.ndarray) -> np.ndarray:
        """The float load point G (3,) at a float solution ``x``."""
        return self._value("com", list(self.g_expr), x)

    def rotation(self, points: np.ndarray) -> np.ndarray:
        """The platform-to-base rotation (3, 3) of float platform points ``points`` (m, 3) (those of
        :meth:`points`): the frame of the triple's points mapped onto the platform frame's, made
        the nearest rotation (float; for reporting)."""
        p, q, r = self.triple
        P = self.robot.platform_points()
        pts = np.asarray(points, float)
        Mb = np.column_stack([pts[q] - pts[p], pts[r] - pts[p], np.cross(pts[q] - pts[p], pts[r] - pts[p])])
        Mp = np.column_stack([P[q] - P[p], P[r] - P[p], np.cross(P[q] - P[p], P[r] - P[p])])
        R = Mb @ np.linalg.inv(Mp)
        u, _, vt = np.linalg.svd(R)   # nearest rotation (removes float noise)
        return u @ vt


def _cross(u: sympy.Matrix, v: sympy.Matrix) -> sympy.Matrix:
    return u.cross(v)


def _nonzero(v: sympy.Expr) -> bool:
    """Is the exact constant ``v`` proven nonzero? (Its rigorous float enclosure excludes 0; a
    constant that cannot be separated from 0 counts as zero, so a triple is never chosen on a
    normal that may vanish.)"""
    if v.is_Rational:
        return v != 0
    lo, hi = enclose_real(v)
    return lo > 0 or hi < 0


def choose_triple(robot: Robot, prefer: tuple[int, ...] = ()) -> tuple[int, int, int]:
    """A non-collinear triple of platform anchors: among those with the most cables of ``prefer``
    (the taut set), the first in cable order.

    The triple's points are the unknowns the rigid body is written in. Taut cables put their
    points on spheres, slack ones only inside balls, so a triple of taut cables gives HC4 and the
    quadratic step surfaces to work on: Carricato's {2, 3, 4} 7.6 s CPU / 49 046 boxes with the
    triple (2, 3, 4), 40.2 s / 248 722 with (1, 2, 3); {2, 4} 0.85 s / 3 384 against 5.8 s / 47 784.
    """
    P = [sympy.Matrix(c.platform) for c in robot.cables]
    want = set(prefer)
    triples = sorted(itertools.combinations(range(robot.m), 3), key=lambda t: -len(want.intersection(t)))
    for p, q, r in triples:
        n = _cross(P[q] - P[p], P[r] - P[p])
        if any(_nonzero(v) for v in n):
            return p, q, r
    raise RobotFileError("cable platform anchors: all collinear; the platform pose is not determined by them")


def affine_coords(b0, b1, b2, y) -> tuple:
    """(α, β, γ) with y − b0 = α (b1 − b0) + β (b2 − b0) + γ (b1 − b0) × (b2 − b0), exactly (Berti eq. 8).

    Exact arithmetic only (no ``nsimplify``, which would replace ``1/3 + 10**-17`` by ``1/3``):
    the coefficients are those of the robot as given."""
    u, v = b1 - b0, b2 - b0
    M = sympy.Matrix.hstack(u, v, _cross(u, v))
    sol = M.LUsolve(y - b0)
    return tuple(sympy.simplify(s) for s in sol)


def build(robot: Robot, lengths=None, taut=None, tension: tuple | None = None, sign_free: bool = False) -> Formulation:
    """The DGP equations for ``robot`` with the given cable lengths and taut set.

    ``lengths`` default to the robot file's; ``taut`` is a sequence of 0-based
    cable indices (default all); ``tension`` a (lo, hi) range for every taut
    cable, or None for the homogeneous parametrization (then ``sign_free``
    lets the tensions take either sign).
    """
    if robot.dof != 6:
        raise RobotFileError(f"dof: the DGP needs a spatial robot (dof = 6), {robot.name} has dof = {robot.dof}")
    m = robot.m
    if m < 3:
        raise RobotFileError(f"cable: the DGP with points as unknowns needs at least 3 cables, {robot.name} has {m}")
    if lengths is None:
        if any(c.length is None for c in robot.cables):
            missing = [i + 1 for i, c in enumerate(robot.cables) if c.length is None]
            raise RobotFileError(f"cable {missing[0]}: length: no cable length given (use --lengths)")
        rho = [c.length for c in robot.cables]
    else:
        rho = list(robot.with_lengths(lengths).lengths())
    taut = tuple(range(m)) if taut is None else tuple(sorted(set(int(i) for i in taut)))
    if not taut or any(i < 0 or i >= m for i in taut):
        raise RobotFileError(f"taut: cable numbers must be between 1 and {m}")
    F = sympy.Matrix(robot.force)
    if all(v == 0 for v in F):
        raise RobotFileError("load.force: the DGP needs a non-zero load (the platform weight)")
    A = [sympy.Matrix(c.base) for c in robot.cables]
    P = [sympy.Matrix(c.platform) for c in robot.cables]
    p, q, r = choose_triple(robot, taut)
    names: list[str] = []
    syms: list[sympy.Symbol] = []
    point_idx: list = [None] * m

    def new_point(i):
        s = sympy.symbols(f"x{i + 1} y{i + 1} z{i + 1}")
        point_idx[i] = tuple(range(len(syms), len(syms) + 3))
        syms.extend(s)
        names.extend(str(v) for v in s)
        return sympy.Matrix(s)

    B: list = [None] * m
    for i in (p, q, r):
        B[i] = new_point(i)
    for i in range(m):
        if B[i] is None:
            B[i] = new_point(i)
    u, v = B[q] - B[p], B[r] - B[p]
    n = _cross(u, v)
    eqs: list[sympy.Expr] = []
    for i, j in ((p, q), (p, r), (q, r)):
        d = P[j] - P[i]
        eqs.append((B[j] - B[i]).dot(B[j] - B[i]) - d.dot(d))
    for j in range(m):
        if j in (p, q, r):
            continue
        al, be, ga = affine_coords(P[p], P[q], P[r], P[j])
        expr = B[j] - (B[p] + al * u + be * v + ga * n)
        eqs.extend(expr)
    g_al, g_be, g_ga = affine_coords(P[p], P[q], P[r], sympy.Matrix(robot.point))
    G = B[p] + g_al * u + g_be * v + g_ga * n
    # With homogeneous tensions the load's moment is u0 G × F/|F|: of degree 3 when G is not affine
    # in the points (g_ga != 0). The load point then gets three unknowns of its own, tied to the
    # points by G_var = G (degree 2), so that every equation has degree <= 2 (the quadratic
    # Krawczyk step of the DGP contractor needs it); G stays an expression of the points elsewhere.
    G_load = G
    if tension is None and g_ga != 0:
        gsyms = sympy.symbols("gx gy gz")
        syms.extend(gsyms)
        names.extend(str(v) for v in gsyms)
        G_load = sympy.Matrix(gsyms)
        eqs.extend(G_load - G)
    for i in taut:
        eqs.append((B[i] - A[i]).dot(B[i] - A[i]) - rho[i] ** 2)
    # tension unknowns
    tvars = []
    for i in taut:
        s = sympy.Symbol(f"tau{i + 1}" if tension is not None else f"u{i + 1}")
        tvars.append(s)
    Fnorm = sympy.sqrt(F.dot(F))
    if tension is not None:
        coef = {i: tv / rho[i] for i, tv in zip(taut, tvars)}
        load_scale, Fuse = 1, F
        tension_exprs = [tvars[taut.index(i)] if i in taut else sympy.Integer(0) for i in range(m)]
    else:
        u0 = sympy.Symbol("u0")
        coef = {i: tv / rho[i] for i, tv in zip(taut, tvars)}
        Fuse = F / Fnorm
        load_scale = u0
        tension_exprs = [Fnorm * tvars[taut.index(i)] / u0 if i in taut else sympy.Integer(0) for i in range(m)]
    force = sum((coef[i] * (A[i] - B[i]) for i in taut), sympy.zeros(3, 1)) + load_scale * Fuse
    moment = sum((coef[i] * _cross(B[i], A[i]) for i in taut), sympy.zeros(3, 1)) + load_scale * _cross(G_load, Fuse)
    eqs.extend(force)
    eqs.extend(moment)
    syms.extend(tvars)
    names.extend(str(t) for t in tvars)
    if tension is None:
        syms.append(u0)
        names.append("u0")
        eqs.append(u0 ** 2 + sum(t ** 2 for t in tvars) - 1)
    # slack cables: strictly shorter than their length
    ineqs = [((B[k] - A[k]).dot(B[k] - A[k]) - rho[k] ** 2, -np.inf, STRICT)
             for k in range(m) if k not in taut]
    system = System(eqs, syms, inequalities=ineqs, names=names)
    jacobian_nodes(system)      # the sympy derivatives, from the disk cache when it has them (intervalcdpr.cache)
    # search box: cable spheres, then tensions
    lo = np.empty(len(syms))
    hi = np.empty(len(syms))
    for i in range(m):
        for k, var in enumerate(point_idx[i]):
            alo, _ = enclose_real(A[i][k] - rho[i])
            _, ahi = enclose_real(A[i][k] + rho[i])
            lo[var], hi[var] = alo, ahi
    if G_load is not G:
        # the load point's box: G over the points' box
        glo, ghi = System(list(G), syms[:3 * m]).eval(lo[None, :3 * m], hi[None, :3 * m])
        glo, ghi = glo[0], ghi[0]
        # and the rigid body: G lies within |g - b_i| (platform frame) of every B_i
        g_plat = sympy.Matrix(robot.point)
        for i in range(m):
            _, dist = enclose_real(sympy.sqrt((g_plat - P[i]).dot(g_plat - P[i])))
            bl, bh = lo[list(point_idx[i])], hi[list(point_idx[i])]
            glo = np.maximum(glo, -_up(dist - bl))
            ghi = np.minimum(ghi, _up(bh + dist))
        lo[3 * m:3 * m + 3], hi[3 * m:3 * m + 3] = glo, ghi
    nt = len(taut)
    base = 3 * m + (3 if G_load is not G else 0)
    if tension is not None:
        tlo, _ = enclose_real(sympy.sympify(tension[0]))
        _, thi = enclose_real(sympy.sympify(tension[1]))
        lo[base:base + nt], hi[base:base + nt] = tlo, thi
    else:
        lo[base:base + nt] = -1.0 if sign_free else 0.0
        hi[base:base + nt] = 1.0
        lo[base + nt], hi[base + nt] = 0.0, 1.0
    mode = "bounded" if tension is not None else ("homogeneous-signed" if sign_free else "homogeneous")
    return Formulation(system, lo, hi, taut, (p, q, r), mode, robot, tuple(rho), B, G, tension_exprs, names)
