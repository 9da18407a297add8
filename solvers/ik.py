"""Inverse kinematics with straight, parabolic or catenary cables: lengths, tensions, sag angles.

For a pose ``(x, y, z, rx, ry, rz)`` (m and degrees, ``R = Rz(rz) Ry(ry) Rx(rx)``, the
convention of the whole project) and the robot's load, every cable ``i`` runs in the vertical
plane through its exit point ``A_i`` (base frame, z up) and its anchor ``B_i = p + R b_i``. The
models are those of :mod:`intervalcdpr.cables`; the platform is in equilibrium under the load
(``[load]`` of the robot file) and the forces of the cables at the ``B_i``::

    sum_i f_i + f_ext = 0,   sum_i (R b_i) x f_i + (R c) x f_ext = 0,

with ``f_i = tau_i u_i`` (straight; ``u_i`` the unit chord toward ``A_i``),
``f_i = tau_i u_i - (w_i L_i / 2) z`` (parabolic: chord tension plus half the cable weight,
PROBLEMS.md §7.2) or ``f_i = -(H_i h_i + H_i sinh(pB_i) z)`` (catenary).

* **m = 6, straight or parabolic**: the statics are linear and square, one solution.
* **m = 6, catenary**: 3m = 18 unknowns ``(H_i, pA_i, pB_i)`` (the hyperbolic parametrization of
  ``(F_x, F_z, L0)``, a bijection for ``H > 0``) and 2m + 6 = 18 equations (the two shape
  equations of each cable, the six of equilibrium): *all* solutions in the domain
  ``H_i in [h_min, t_max]``, tension at both ends at most ``t_max``, are found by
  :class:`intervalcdpr.solver.Solver` and certified (Krawczyk, re-checked in arb); ``complete``
  says whether the whole domain was decided. For inextensible cables the shape equations are
  solved in closed form and the search runs over the 6 unknowns ``ln H_i`` (the same solutions,
  one to one), contracted by :class:`solvers.catenary_ik.CtcCatenaryStatics` (the statics are
  linear in the 12 end forces, each cable's vertical force a function of its horizontal one).
* **m > 6**: the tensions form an (m − 6)-dimensional family. The distribution ``"mean"`` takes
  the chord tensions closest (2-norm) to the middle of their limits, ``"min-norm"`` the smallest
  ones, with the limits enforced: ``tau = argmin |tau - tau_ref|`` subject to the equilibrium and
  ``lo_i <= tau_i <= hi_i`` (straight: the robot's ``[t_min, t_max]``; parabolic and catenary:
  the chord tensions that keep the tension at the winch end in ``[t_min, t_max]``,
  :func:`intervalcdpr.cables.parabolic_chord_tension_bounds`). The quadratic program is solved
  exactly by enumerating the active sets of at most m − 6 bounds (a convex QP's optimum is the
  equality-constrained optimum of such a set; no solver library needed). The solution is then
  the unique zero of a *square* system, the equilibrium plus the Karush–Kuhn–Tucker conditions of
  that active set (``tau_F - tau_ref_F = (W_F)^T mu`` on the free cables, ``tau_k = bound_k`` on
  the active ones), which is certified by Krawczyk (float tier, then arb). For the catenary the
  same conditions are imposed on its chord tensions ``tau_i = H_i L_i / xb_i`` with the active set
  and bounds of the parabolic solution, which also gives the Newton start.

Data are exact: the pose and the anchors are sympy numbers (decimals as written, angles through
``cos(pi a / 180)``), enclosed outward on the tapes, so a certificate holds for the data as given.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import sympy

from intervalcdpr import interval as ia
from intervalcdpr.cables import (GRAVITY, CatenaryCable, ParabolicCable, StraightCable, catenary_expressions,
                                 parabolic_chord_tension_bounds, parabolic_length_enclosure)
from intervalcdpr.contractors import CtcFixPoint
from intervalcdpr.errors import InputError
from intervalcdpr.expr import System
from intervalcdpr.krawczyk import inflate, newton_polish
from intervalcdpr.robot import Robot, parse_number
from intervalcdpr.rounding import enclose_real

from .catenary_ik import CatenaryStatics, CtcCatenaryStatics

__all__ = ["IK_MODELS", "TENSION_DISTRIBUTIONS", "IkCable", "IkSolution", "IkResult", "inverse_kinematics",
           "rotation_zyx", "distribute_tensions", "parse_pose"]

IK_MODELS = ("straight", "parabolic", "catenary")
#: the tension distributions for m > 6 cables (reference point of the 2-norm)
TENSION_DISTRIBUTIONS = ("mean", "min-norm")


def parse_pose(values: Sequence) -> tuple[sympy.Expr, ...]:
    """Six exact numbers ``x, y, z, rx, ry, rz`` (m, degrees) from floats, ints or strings."""
    if len(values) != 6:
        raise InputError(f"--pose: expected 6 numbers x,y,z,rx,ry,rz (m, degrees), got {len(values)}")
    return tuple(parse_number(v, f"--pose[{k}]") for k, v in enumerate(values))


def rotation_zyx(rx, ry, rz) -> sympy.Matrix:
    """The exact rotation ``Rz(rz) Ry(ry) Rx(rx)`` for angles in degrees (sympy numbers)."""
    def c(a):
        return sympy.cos(sympy.pi * a / 180)

    def s(a):
        return sympy.sin(sympy.pi * a / 180)
    Rx = sympy.Matrix([[1, 0, 0], [0, c(rx), -s(rx)], [0, s(rx), c(rx)]])
    Ry = sympy.Matrix([[c(ry), 0, s(ry)], [0, 1, 0], [-s(ry), 0, c(ry)]])
    Rz = sympy.Matrix([[c(rz), -s(rz), 0], [s(rz), c(rz), 0], [0, 0, 1]])
    return Rz * Ry * Rx


# ----------------------------------------------------------------------------
# results
# ----------------------------------------------------------------------------

@dataclass
class IkCable:
    """One cable of an IK solution. Lengths in m, forces in N, angles in degrees."""

    length: float                  #: unstrained length L0
    chord: float                   #: chord length |A B|
    tension_a: float               #: at the exit point A (the winch end)
    tension_b: float               #: at the platform anchor B
    chord_tension: float           #: tau = H / cos(beta0)
    horizontal_force: float        #: H
    tangent_a: list                #: unit tangent at A, pointing from A into the cable (base frame)
    beta0: float                   #: chord angle atan(zb / xb)
    sag_angle: float               #: dbeta = beta - beta0, beta the tangent angle at B
    length_enclosure: list | None = None   #: certified [lo, hi] of L0 (None: not certified)
    within_limits: bool | None = None       #: winch-end tension in [t_min, t_max]

    def to_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass
class IkSolution:
    """One solution of the IK: per cable :class:`IkCable`; ``certified``: unique zero of the exact
    square system in ``exist`` (re-checked in arb); ``exist``: the enclosure of the unknowns."""

    cables: list[IkCable]
    certified: bool
    unknowns: list[str]
    x: list
    exist: list | None = None

    def to_dict(self) -> dict:
        return {"certified": self.certified, "cables": [c.to_dict() for c in self.cables],
                "unknowns": self.unknowns, "x": self.x, "exist": self.exist}


@dataclass
class IkResult:
    """All the solutions found. ``complete``: the search covered the whole domain (only the
    all-solutions catenary search with m = 6 can be incomplete; the linear cases are complete)."""

    robot: str
    pose: list
    model: str
    distribution: str | None
    solutions: list[IkSolution]
    complete: bool
    stats: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"robot": self.robot, "pose": self.pose, "model": self.model, "distribution": self.distribution,
                "complete": self.complete, "solutions": [s.to_dict() for s in self.solutions],
                "stats": self.stats, "notes": self.notes}


# ----------------------------------------------------------------------------
# geometry of a pose (exact and float)
# ----------------------------------------------------------------------------

class _Pose:
    """Exact and float chord data of every cable at one pose."""

    def __init__(self, robot: Robot, pose: Sequence[sympy.Expr]):
        if robot.dof != 6:
            raise InputError(f"dof: the inverse kinematics needs a spatial robot (dof = 6), "
                             f"{robot.name} has dof = {robot.dof}")
        p = sympy.Matrix(pose[:3])
        R = rotation_zyx(*pose[3:])
        self.m = robot.m
        self.r = [R * robot.platform_exact(i) for i in range(self.m)]            # R b_i
        d = [p + self.r[i] - robot.base_exact(i) for i in range(self.m)]         # B_i - A_i
        self.zb = [di[2] for di in d]
        self.xb = [sympy.sqrt(di[0] ** 2 + di[1] ** 2) for di in d]
        self.L = [sympy.sqrt(di[0] ** 2 + di[1] ** 2 + di[2] ** 2) for di in d]
        self.d = d
        self.f_ext = sympy.Matrix(robot.force)
        self.m_ext = (R * sympy.Matrix(robot.point)).cross(self.f_ext)
        ev = lambda e: float(sympy.N(e, 30))                                     # noqa: E731
        self.df = np.array([[ev(v) for v in di] for di in d])
        self.rf = np.array([[ev(v) for v in ri] for ri in self.r])
        self.xbf = np.hypot(self.df[:, 0], self.df[:, 1])
        self.zbf = self.df[:, 2]
        self.Lf = np.linalg.norm(self.df, axis=1)
        if np.any(self.xbf <= 1e-9 * self.Lf):
            k = int(np.argmax(self.xbf <= 1e-9 * self.Lf))
            raise InputError(f"--pose: cable {k + 1} is vertical at this pose (the cable plane is undefined)")
        self.hf = np.column_stack([self.df[:, 0] / self.xbf, self.df[:, 1] / self.xbf, np.zeros(self.m)])
        self.wext = np.array([ev(v) for v in list(self.f_ext) + list(self.m_ext)])

    def wrench_matrix(self) -> np.ndarray:
        """Float unit chord wrenches ``[u_i ; r_i x u_i]`` (6, m), ``u_i`` toward ``A_i``."""
        u = -self.df / self.Lf[:, None]
        return np.vstack([u.T, np.cross(self.rf, u).T])

    def weight_wrench(self, w: np.ndarray) -> np.ndarray:
        """Float wrench of the half-weights ``-(w_i L_i / 2) z`` at the ``B_i`` (6,)."""
        z = np.array([0.0, 0.0, 1.0])
        f = -(0.5 * w * self.Lf)[:, None] * z[None]
        return np.concatenate([f.sum(0), np.cross(self.rf, f).sum(0)])


# ----------------------------------------------------------------------------
# tension distribution (float): an exact active-set enumeration
# ----------------------------------------------------------------------------

def distribute_tensions(W: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray, ref: np.ndarray,
                        rtol: float = 1e-9) -> tuple[np.ndarray, tuple, tuple] | None:
    """``argmin |tau - ref|_2`` subject to ``W tau = b`` and ``lo <= tau <= hi``; ``None`` if infeasible.

    ``W`` (n, m) of rank n. Returns ``(tau, active_lo, active_hi)`` (the indices held at their
    bounds). Every set of at most ``m - n`` active bounds is tried (the KKT system of the
    equality-constrained problem); the feasible candidate of least objective is the optimum of
    the strictly convex QP (its KKT multipliers can be supported on ``m - n`` bounds linearly
    independent of the rows of ``W``). ``C(2m, m - n)`` small solves: 137 for m = 8, n = 6.
    """
    n, m = W.shape
    best = None
    scale = 1.0 + np.max(np.abs(hi))
    for k in range(0, m - n + 1):
        for act in itertools.combinations(range(2 * m), k):
            idx = [a % m for a in act]
            if len(set(idx)) < k:
                continue
            vals = np.array([lo[a] if a < m else hi[a - m] for a in act])
            E = np.zeros((k, m))
            E[np.arange(k), idx] = 1.0
            A = np.vstack([W, E])
            if np.linalg.matrix_rank(A) < n + k:
                continue
            K = np.block([[np.eye(m), A.T], [A, np.zeros((n + k, n + k))]])
            rhs = np.concatenate([ref, b, vals])
            try:
                sol = np.linalg.solve(K, rhs)
            except np.linalg.LinAlgError:
                continue
            tau = sol[:m]
            if np.all(tau >= lo - rtol * scale) and np.all(tau <= hi + rtol * scale):
                with np.errstate(over="ignore"):
                    obj = float(np.sum((tau - ref) ** 2))
                if best is None or obj < best[0] - 1e-12 * (1 + obj):
                    best = (obj, tau, tuple(a for a in act if a < m), tuple(a - m for a in act if a >= m))
    return None if best is None else (best[1], best[2], best[3])


# ----------------------------------------------------------------------------
# the solve
# ----------------------------------------------------------------------------

def _weights(robot: Robot) -> tuple[np.ndarray, list]:
    """Float and exact ``w_i = mass_per_length_i * g`` (N/m; missing = 0)."""
    g = sympy.Rational(repr(GRAVITY))
    exact = [(c.mass_per_length or sympy.Integer(0)) * g for c in robot.cables]
    return np.array([float(v) for v in exact]), exact


def _limits(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    lo = np.array([float(c.tension[0]) if c.tension is not None else 0.0 for c in robot.cables])
    hi = np.array([float(c.tension[1]) if c.tension is not None else np.inf for c in robot.cables])
    return lo, hi


def _chord_bounds(model: str, pose: _Pose, w: np.ndarray, tmin: np.ndarray, tmax: np.ndarray):
    if model == "straight":
        return tmin.copy(), tmax.copy()
    lo, _, hi = parabolic_chord_tension_bounds(pose.xbf, pose.zbf, w, tmin, tmax)
    return np.asarray(lo, float), np.asarray(hi, float)


def _kkt_equations(pose: _Pose, tau, mu, ref, active, bounds, weights_exact, model) -> list:
    """Equilibrium (6) and KKT conditions (m) of the distribution, as sympy expressions."""
    m = pose.m
    z = sympy.Matrix([0, 0, 1])
    F = sympy.zeros(3, 1)
    M = sympy.zeros(3, 1)
    cols = []
    for i in range(m):
        u = -pose.d[i] / pose.L[i]
        col = list(u) + list(pose.r[i].cross(u))
        cols.append(col)
        f = tau[i] * u
        if model == "parabolic":
            f = f - (weights_exact[i] * pose.L[i] / 2) * z
        F += f
        M += pose.r[i].cross(f)
    eqs = list(F + pose.f_ext) + list(M + pose.m_ext)
    for i in range(m):
        if i in active:
            eqs.append(tau[i] - bounds[i])
        else:
            eqs.append(tau[i] - ref[i] - sum(cols[i][k] * mu[k] for k in range(6)))
    return eqs


def _ball_of(lo: float, hi: float):
    """The arb ball of the float interval ``[lo, hi]``."""
    from flint import arb

    return arb(lo).union(arb(hi))


def _float_below(ball) -> float:
    """A float certainly below every point of the arb ``ball``."""
    from flint import arb

    f = float(ball.lower())
    while not arb(f) <= ball.lower():
        f = float(np.nextafter(f, -np.inf))
    return f


def _certify_linear(eqs: list, unknowns: list):
    """The unique solution of the exact *linear* square system ``eqs = 0``, enclosed in arb (ball
    Gaussian elimination: it fails unless the interval matrix is proven regular):
    ``(certified, x, lo, hi)``."""
    from flint import arb_mat

    A, b = sympy.linear_eq_to_matrix(eqs, unknowns)
    n = len(unknowns)
    # each distinct entry enclosed once (the wrench columns appear in W and in its transpose); the
    # float system is the midpoint of the enclosures
    memo: dict = {}

    def ball(e):
        if e not in memo:
            memo[e] = enclose_real(e)
        return memo[e]
    Ae = [[ball(A[i, j]) for j in range(n)] for i in range(n)]
    be = [ball(b[i]) for i in range(n)]
    Af = np.array([[0.5 * (lo + hi) for lo, hi in row] for row in Ae])
    bf = np.array([0.5 * (lo + hi) for lo, hi in be])
    x = np.linalg.solve(Af, bf)
    Ab = arb_mat([[_ball_of(*e) for e in row] for row in Ae])
    bb = arb_mat([[_ball_of(*e)] for e in be])
    try:
        sol = Ab.solve(bb)
    except ZeroDivisionError:
        return False, x, None, None
    lo = np.array([_float_below(sol[i, 0]) for i in range(n)])
    hi = np.array([-_float_below(-sol[i, 0]) for i in range(n)])
    return bool(np.all(np.isfinite(lo) & np.isfinite(hi))), np.clip(x, lo, hi), lo, hi


def _certify(system: System, x0: np.ndarray):
    """Krawczyk (float) and its arb re-check around ``x0``: ``(certified, x, exist_lo, exist_hi)``."""
    from intervalcdpr.rigorous import ArbSystem

    x = newton_polish(system, x0)
    if x is None:
        return False, x0, None, None
    root = inflate(system, x[None])[0]
    if root is None:
        return False, x, None, None
    proof = ArbSystem(system.equations, system.symbols).krawczyk_check(root.unique_lo, root.unique_hi)
    if not proof.proven:
        return False, x, None, None
    # the zero lies in the float tier's K of the smallest passing box and in arb's K of the largest
    return True, x, np.maximum(root.exist_lo, proof.k_lo), np.minimum(root.exist_hi, proof.k_hi)


def _tangent(h, slope):
    t = h + slope * np.array([0.0, 0.0, 1.0])
    return t / np.linalg.norm(t)


def _cable_rows(pose, model, H, slope_a, slope_b, L0, ta, tb, tmin, tmax, L0_enc=None) -> list[IkCable]:
    out = []
    for i in range(pose.m):
        beta0 = math.degrees(math.atan2(pose.zbf[i], pose.xbf[i]))
        beta = math.degrees(math.atan(slope_b[i]))
        within = bool(tmin[i] * (1 - 1e-12) <= ta[i] <= tmax[i] * (1 + 1e-12))
        out.append(IkCable(float(L0[i]), float(pose.Lf[i]), float(ta[i]), float(tb[i]),
                           float(H[i] * pose.Lf[i] / pose.xbf[i]), float(H[i]),
                           _tangent(pose.hf[i], slope_a[i]).tolist(), beta0, beta - beta0,
                           None if L0_enc is None else [float(L0_enc[0][i]), float(L0_enc[1][i])], within))
    return out


def _distribution_data(model, pose, w, tmin, tmax, distribution):
    """Float data of the distribution's QP: ``(W, b, lo, hi, ref)`` (``W tau = b``, the chord-tension
    bounds and the reference point)."""
    W = pose.wrench_matrix()
    b = -pose.wext - (pose.weight_wrench(w) if model == "parabolic" else 0.0)
    lo, hi = _chord_bounds(model, pose, w, tmin, tmax)
    # "mean": the middle of the limits (a cable without an upper limit: its lower one)
    ref = np.where(np.isfinite(hi), 0.5 * (lo + hi), lo) if distribution == "mean" else np.zeros(pose.m)
    return W, b, lo, hi, ref


def _float_multipliers(W, tau, ref, active) -> np.ndarray:
    """The KKT multipliers ``mu`` of the free cables, ``tau_F - ref_F = (W_F)^T mu`` (least squares)."""
    free = [i for i in range(W.shape[1]) if i not in set(active)]
    if not free:
        return np.zeros(W.shape[0])
    return np.linalg.lstsq(W[:, free].T, (tau - ref)[free], rcond=None)[0]


def _linear_ik(robot, pose, model, distribution, w, w_exact, tmin, tmax, certify: bool = True) -> IkResult:
    """Straight or parabolic cables: the distribution's QP, then its KKT system certified (unless
    ``certify`` is False: the float solution)."""
    m = pose.m
    W, b, lo, hi, ref = _distribution_data(model, pose, w, tmin, tmax, distribution)
    res = distribute_tensions(W, b, lo, np.where(np.isfinite(hi), hi, 1e300), ref)
    notes = []
    if res is None:
        # no admissible distribution: report the unconstrained one (limits not met)
        tau = np.linalg.lstsq(W, b, rcond=None)[0] if m == 6 else distribute_tensions(
            W, b, np.full(m, -1e300), np.full(m, 1e300), ref)[0]
        act_lo, act_hi = (), ()
        notes.append("no tension distribution satisfies the limits at this pose; the solution shown ignores them")
    else:
        tau, act_lo, act_hi = res
    taus = sympy.symbols(f"tau1:{m + 1}")
    mus = sympy.symbols("mu1:7")
    unknowns = [str(v) for v in list(taus) + list(mus)]
    if certify:
        # the square KKT system in (tau, mu), exact data, solved in arb
        bounds = {i: _exact_bound(model, pose, w_exact, robot, i, "lo") for i in act_lo}
        bounds.update({i: _exact_bound(model, pose, w_exact, robot, i, "hi") for i in act_hi})
        ref_exact = _exact_ref(model, pose, w_exact, robot, distribution)
        eqs = _kkt_equations(pose, taus, mus, ref_exact, set(act_lo) | set(act_hi), bounds, w_exact, model)
        certified, x, elo, ehi = _certify_linear(eqs, list(taus) + list(mus))
    else:
        certified, elo, ehi = False, None, None
        x = np.concatenate([tau, _float_multipliers(W, tau, ref, tuple(act_lo) + tuple(act_hi))])
    tau = x[:m]
    H = tau * pose.xbf / pose.Lf
    enc = None
    if model == "straight":
        st = StraightCable().state(pose.xbf, pose.zbf, H)
        L0, sa, sb, ta, tb = pose.Lf, st.slope_a, st.slope_b, st.tension_a, st.tension_b
        if certified:
            enc = _exact_enclosure(pose.L)
    else:
        L0, sa, sb, ta, tb = (np.empty(m) for _ in range(5))
        for i in range(m):
            st = ParabolicCable(w[i]).state(pose.xbf[i], pose.zbf[i], H[i])
            L0[i], sa[i], sb[i], ta[i], tb[i] = st.length, st.slope_a, st.slope_b, st.tension_a, st.tension_b
        if certified:
            enc = _parabolic_length_from_tau(pose, w_exact, elo[:m], ehi[:m])
    sol = IkSolution(_cable_rows(pose, model, H, sa, sb, L0, ta, tb, tmin, tmax, enc), certified,
                     unknowns, x.tolist(),
                     None if elo is None else [elo.tolist(), ehi.tolist()])
    return IkResult(robot.name, [], model, distribution if m > 6 else None, [sol], True,
                    {"active_lower": [i + 1 for i in act_lo], "active_upper": [i + 1 for i in act_hi]}, notes)


def _exact_bound(model, pose, w_exact, robot, i, which):
    """The exact chord-tension bound of cable ``i`` (``which``: "lo" or "hi")."""
    c = robot.cables[i]
    tmin = c.tension[0] if c.tension is not None else sympy.Integer(0)
    tmax = c.tension[1] if c.tension is not None else None
    if model == "straight":
        return tmin if which == "lo" else tmax
    w, xb, zb = w_exact[i], pose.xb[i], pose.zb[i]
    if which == "hi":
        return (w * zb + sympy.sqrt(4 * tmax ** 2 - (w * xb) ** 2)) / 2
    lo_in, _, _ = parabolic_chord_tension_bounds(pose.xbf[i], pose.zbf[i], float(w), float(tmin),
                                                 float(tmax) if tmax is not None else np.inf)
    if float(lo_in) == 0.0:
        return sympy.Integer(0)
    # lo_in = max(0, r_minus, s_plus) (cables.parabolic_chord_tension_bounds): the branch that gave it
    wx = float(w) * pose.xbf[i]
    candidates = []
    if 2 * float(tmin) > wx:
        candidates.append((w * zb + sympy.sqrt(4 * tmin ** 2 - (w * xb) ** 2)) / 2)      # s_plus
    if tmax is not None and 2 * float(tmax) >= wx:
        candidates.append((w * zb - sympy.sqrt(4 * tmax ** 2 - (w * xb) ** 2)) / 2)      # r_minus
    return min(candidates, key=lambda e: abs(float(sympy.N(e, 20)) - float(lo_in)))


def _exact_ref(model, pose, w_exact, robot, distribution):
    m = pose.m
    if distribution == "min-norm":
        return [sympy.Integer(0)] * m
    out = []
    for i in range(m):
        c = robot.cables[i]
        if c.tension is None:           # no limits: lower limit 0, as in _limits
            out.append(sympy.Integer(0))
            continue
        if model == "straight":
            out.append((c.tension[0] + c.tension[1]) / 2)
            continue
        lo = _exact_bound(model, pose, w_exact, robot, i, "lo")
        hi = _exact_bound(model, pose, w_exact, robot, i, "hi")
        out.append((lo + hi) / 2)
    return out


def _exact_enclosure(values) -> tuple[np.ndarray, np.ndarray]:
    pairs = [enclose_real(v) for v in values]
    return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])


def _parabolic_length_from_tau(pose, w_exact, tlo, thi):
    """Certified enclosures of the parabolic lengths from the enclosure of the chord tensions."""
    xb = _exact_enclosure(pose.xb)
    zb = _exact_enclosure(pose.zb)
    L = _exact_enclosure(pose.L)
    # H = tau xb / L
    H = ia.div(*ia.mul(tlo, thi, *xb), *L)
    lo, hi = np.empty(pose.m), np.empty(pose.m)
    for i in range(pose.m):
        wl, wh = enclose_real(w_exact[i])
        if wl != wh:
            # w is not a float: the length grows with w, so enclose with both ends
            a = parabolic_length_enclosure((xb[0][i:i + 1], xb[1][i:i + 1]), (zb[0][i:i + 1], zb[1][i:i + 1]), wl,
                                           (H[0][i:i + 1], H[1][i:i + 1]))
            b = parabolic_length_enclosure((xb[0][i:i + 1], xb[1][i:i + 1]), (zb[0][i:i + 1], zb[1][i:i + 1]), wh,
                                           (H[0][i:i + 1], H[1][i:i + 1]))
            lo[i], hi[i] = min(a[0][0], b[0][0]), max(a[1][0], b[1][0])
        else:
            a = parabolic_length_enclosure((xb[0][i:i + 1], xb[1][i:i + 1]), (zb[0][i:i + 1], zb[1][i:i + 1]), wl,
                                           (H[0][i:i + 1], H[1][i:i + 1]))
            lo[i], hi[i] = a[0][0], a[1][0]
    return lo, hi


def _catenary_system(pose, w_exact, stiffness, extra=None):
    """Shape (2m) and equilibrium (6) equations in ``(H_i, pA_i, pB_i)`` (+ ``extra`` unknowns and
    equations: ``(symbols, equations_builder)``)."""
    m = pose.m
    Hs = sympy.symbols(f"H1:{m + 1}")
    pAs = sympy.symbols(f"pA1:{m + 1}")
    pBs = sympy.symbols(f"pB1:{m + 1}")
    eqs = []
    F = sympy.zeros(3, 1)
    M = sympy.zeros(3, 1)
    z = sympy.Matrix([0, 0, 1])
    for i in range(m):
        xb, zb, L0, Fz = catenary_expressions(Hs[i], pAs[i], pBs[i], w_exact[i], stiffness[i])
        eqs += [xb - pose.xb[i], zb - pose.zb[i]]
        h = sympy.Matrix([pose.d[i][0] / pose.xb[i], pose.d[i][1] / pose.xb[i], 0])
        f = -(Hs[i] * h + Fz * z)
        F += f
        M += pose.r[i].cross(f)
    eqs += list(F + pose.f_ext) + list(M + pose.m_ext)
    syms = [v for i in range(m) for v in (Hs[i], pAs[i], pBs[i])]
    return eqs, syms, Hs, pAs, pBs


def _catenary_rows(pose, w, w_exact, stiffness, x, tmin, tmax, elo=None, ehi=None):
    m = pose.m
    H, pA, pB = x[0:3 * m:3], x[1:3 * m:3], x[2:3 * m:3]
    L0, sa, sb, ta, tb = (np.empty(m) for _ in range(5))
    for i in range(m):
        _, _, st = CatenaryCable(w[i], float(stiffness[i])).from_parameters(H[i], pA[i], pB[i])
        L0[i], sa[i], sb[i], ta[i], tb[i] = st.length, st.slope_a, st.slope_b, st.tension_a, st.tension_b
    enc = None
    if elo is not None:
        # L0 = H (sinh pB - sinh pA) / w over the certified box
        def sinh(lo_, hi_):
            a, b = ia.exp(lo_, hi_), ia.exp(-hi_, -lo_)
            return ia.mul(*ia.sub(*a, *b), 0.5, 0.5)
        d = ia.sub(*sinh(elo[2:3 * m:3], ehi[2:3 * m:3]), *sinh(elo[1:3 * m:3], ehi[1:3 * m:3]))
        wl, wh = _exact_enclosure(w_exact)
        enc = ia.div(*ia.mul(elo[0:3 * m:3], ehi[0:3 * m:3], *d), wl, wh)
    return _cable_rows(pose, "catenary", H, sa, sb, L0, ta, tb, tmin, tmax, enc)


def _inextensible_vertical_forces(H, w, xb, zb):
    """Sympy ``(V_B, V_A, L0)`` of the inextensible catenary through ``(xb, zb)`` with horizontal force
    ``H``: with ``k = w xb / (2 H)`` and ``c = w zb / 2``,
    ``V_B = sqrt(H^2 sinh^2 k + c^2) + c coth k``, ``V_A = c coth k - sqrt(H^2 sinh^2 k + c^2)`` and
    ``w L0 = V_B - V_A`` (so ``L0^2 = zb^2 + (2H/w)^2 sinh^2 k``, the classical catenary length):
    the shape equations solved in closed form (``cosh pB - cosh pA = 2 sinh((pA+pB)/2) sinh(k)``)."""
    k = w * xb / (2 * H)
    e, ei = sympy.exp(k), sympy.exp(-k)
    root = sympy.sqrt(H ** 2 * ((e - ei) / 2) ** 2 + (w * zb / 2) ** 2)
    ccoth = (w * zb / 2) * (e + ei) / (e - ei)
    return root + ccoth, ccoth - root, 2 * root / w


def _catenary_contractor(system: System):
    """HC4, the polytope hull of the corner linearization (X-Newton) and interval Newton, to a fixpoint:
    the sums of six exponential terms in the equilibrium are contracted badly by HC4 alone."""
    from intervalcdpr.contractors import CtcFixPoint, CtcHC4, CtcNewton
    from intervalcdpr.polytope import CtcPolytopeHull

    return CtcFixPoint(CtcHC4(system) & CtcPolytopeHull(system) & CtcNewton(system), ratio=0.05, max_iter=4)


def _catenary_all(robot, pose, w, w_exact, stiffness, tmin, tmax, h_min, time_limit, max_boxes) -> IkResult:
    """m = 6: every solution of the catenary IK in the domain, certified.

    Inextensible cables: the 6 horizontal forces are the unknowns (the shape equations are solved
    in closed form, :func:`_inextensible_vertical_forces`); elastic ones: the 18 unknowns
    ``(H_i, pA_i, pB_i)``. The domain: ``H_i in [h_min, t_max_i]`` and the tension at both ends at
    most ``t_max_i`` (inequalities the contractors use)."""
    from intervalcdpr.solver import Solver

    m = pose.m
    if not np.all(np.isfinite(tmax)):
        raise InputError("tension: the all-solutions catenary search needs finite upper tension limits in the "
                         "robot file (they bound the search domain)")
    cap = [sympy.Rational(repr(float(t))) for t in tmax]
    inextensible = all(isinstance(k, float) and math.isinf(k) for k in stiffness)
    if inextensible:
        # unknowns eta_i = ln H_i: bisection is then geometric in H, which resolves the deep-sag
        # solutions (small H) as well as the taut ones
        etas = sympy.symbols(f"eta1:{m + 1}")
        Hs = [sympy.exp(e) for e in etas]
        F, M, ineqs = sympy.zeros(3, 1), sympy.zeros(3, 1), []
        z = sympy.Matrix([0, 0, 1])
        for i in range(m):
            VB, VA, _ = _inextensible_vertical_forces(Hs[i], w_exact[i], pose.xb[i], pose.zb[i])
            h = sympy.Matrix([pose.d[i][0] / pose.xb[i], pose.d[i][1] / pose.xb[i], 0])
            f = -(Hs[i] * h + VB * z)
            F += f
            M += pose.r[i].cross(f)
            ineqs += [Hs[i] ** 2 + VB ** 2 - cap[i] ** 2, Hs[i] ** 2 + VA ** 2 - cap[i] ** 2]
        system = System(list(F + pose.f_ext) + list(M + pose.m_ext), list(etas), ineqs)
        contractor = CtcFixPoint(CtcCatenaryStatics(_catenary_statics(pose, w_exact, tmax)), ratio=0.02, max_iter=8)
        lo = np.full(m, math.log(h_min) * (1 + 1e-12) - 1e-12)      # below ln h_min: enclose it
        hi = np.log(tmax.astype(float)) * (1 + 1e-12) + 1e-12
    else:
        eqs, syms, Hs, pAs, pBs = _catenary_system(pose, w_exact, stiffness)
        ineqs = [Hs[i] * (sympy.exp(p) + sympy.exp(-p)) / 2 - cap[i] for i in range(m) for p in (pAs[i], pBs[i])]
        system = System(eqs, syms, ineqs)
        contractor = _catenary_contractor(system)
        lo, hi = np.empty(3 * m), np.empty(3 * m)
        for i in range(m):
            P = math.acosh(tmax[i] / h_min) * (1 + 1e-9)
            lo[3 * i:3 * i + 3] = [h_min, -P, -P]
            hi[3 * i:3 * i + 3] = [tmax[i], P, P]
    # multisection keeps the batches full (the per-batch cost is numpy's overhead, see Solver)
    res = Solver(system, contractor=contractor, max_boxes=max_boxes,
                 time_limit=time_limit, multisect=256).solve(lo, hi)
    sols = []
    for s in res.solutions:
        x, elo, ehi = s.x, s.exist_lo, s.exist_hi
        if inextensible:        # back to (H, pA, pB): sinh pB = V_B / H, sinh pA = V_A / H
            x = _inextensible_parameters(pose, w, np.exp(x))
            rows = _catenary_rows(pose, w, w_exact, stiffness, x, tmin, tmax)
            if s.certified:
                enc = _inextensible_length_enclosure(pose, w_exact, *ia.exp(s.exist_lo, s.exist_hi))
                for c, a, b in zip(rows, *enc):
                    c.length_enclosure = [float(a), float(b)]
        else:
            rows = _catenary_rows(pose, w, w_exact, stiffness, x, tmin, tmax,
                                  elo if s.certified else None, ehi if s.certified else None)
        sols.append(IkSolution(rows, bool(s.certified), [str(v) for v in system.symbols], s.x.tolist(),
                               [s.exist_lo.tolist(), s.exist_hi.tolist()]))
    stats = {"boxes": res.stats.boxes, "status": res.status.name.lower(), "undecided": int(len(res.undecided_lo)),
             "search_time_s": res.stats.time["total"],
             "unknowns": "ln H (inextensible: shape solved in closed form)" if inextensible else "H, pA, pB",
             "domain": {"H": [h_min, [float(t) for t in tmax]], "tension at both ends": "<= t_max"}}
    return IkResult(robot.name, [], "catenary", None, sols, res.complete, stats)


def _catenary_statics(pose, w_exact, tmax) -> CatenaryStatics:
    """The enclosed data of the linear statics ``A H + B V = -w_ext`` and of the cable curves."""
    m = pose.m
    z = sympy.Matrix([0, 0, 1])
    cols_h, cols_v = [], []
    for i in range(m):
        h = sympy.Matrix([pose.d[i][0] / pose.xb[i], pose.d[i][1] / pose.xb[i], 0])
        cols_h.append([-v for v in list(h) + list(pose.r[i].cross(h))])
        cols_v.append([-v for v in list(z) + list(pose.r[i].cross(z))])
    M = _exact_enclosure([cols[i][k] for k in range(6) for cols in (cols_h, cols_v) for i in range(m)])
    M = (M[0].reshape(6, 2 * m), M[1].reshape(6, 2 * m))
    b = _exact_enclosure([-v for v in list(pose.f_ext) + list(pose.m_ext)])
    a = _exact_enclosure([w_exact[i] * pose.xb[i] / 2 for i in range(m)])
    c = _exact_enclosure([w_exact[i] * pose.zb[i] / 2 for i in range(m)])
    return CatenaryStatics(a, c, M, b, np.asarray(tmax, float))


def _inextensible_parameters(pose, w, H):
    """``(H_i, pA_i, pB_i)`` interleaved, from the horizontal forces of inextensible catenaries."""
    k = w * pose.xbf / (2 * H)
    c = w * pose.zbf / 2
    root = np.sqrt((H * np.sinh(k)) ** 2 + c ** 2)
    ccoth = c / np.tanh(k)
    pB, pA = np.arcsinh((root + ccoth) / H), np.arcsinh((ccoth - root) / H)
    return np.column_stack([H, pA, pB]).ravel()


def _inextensible_length_enclosure(pose, w_exact, hlo, hhi):
    """Certified ``L0 = sqrt(zb^2 + (2H/w)^2 sinh^2(w xb / (2H)))`` over the enclosure of ``H``."""
    wl, wh = _exact_enclosure(w_exact)
    xb, zb = _exact_enclosure(pose.xb), _exact_enclosure(pose.zb)
    k = ia.div(*ia.mul(wl, wh, *xb), *ia.mul(hlo, hhi, 2.0, 2.0))
    a, b = ia.exp(*k), ia.exp(-k[1], -k[0])
    sh = ia.mul(*ia.sub(*a, *b), 0.5, 0.5)
    t = ia.div(*ia.mul(*ia.mul(hlo, hhi, 2.0, 2.0), *sh), wl, wh)
    return ia.sqrt(*ia.add(*ia.sqr(*zb), *ia.sqr(*t)))


def _catenary_distribution_float(pose, w, stiffness, H0, mu0, active, bounds, ref,
                                 max_iter: int = 40) -> np.ndarray | None:
    """Float Newton (central-difference Jacobian) for the catenary with the distribution conditions:
    unknowns ``(H_1..H_m, mu_1..mu_6)``, equations the equilibrium and, per cable, ``tau_i = bounds_i``
    (active) or ``tau_i - ref_i = col_i . mu`` (free), ``tau_i = H_i L_i / xb_i``. Returns the
    interleaved ``(H_i, pA_i, pB_i)`` and ``mu``, or None if it does not converge."""
    m = pose.m
    cols = pose.wrench_matrix()
    act = np.array([i in active for i in range(m)])
    bnd = np.array([bounds.get(i, 0.0) for i in range(m)])
    # cables of one (weight, stiffness) are solved together (vectorized over cables and points)
    groups: dict = {}
    for i in range(m):
        groups.setdefault((float(w[i]), float(stiffness[i])), []).append(i)

    def shapes(H):           # H (k, m) -> pA, pB (k, m)
        pA, pB = np.empty_like(H), np.empty_like(H)
        for (wi, ea), idx in groups.items():
            pA[:, idx], pB[:, idx] = CatenaryCable(wi, ea).parameters(pose.xbf[idx], pose.zbf[idx], H[:, idx])
        return pA, pB

    def F(x):                # x (k, m + 6) -> residuals (k, m + 6)
        H, mu = x[:, :m], x[:, m:]
        V = H * np.sinh(shapes(H)[1])
        f = -(H[..., None] * pose.hf + V[..., None] * np.array([0.0, 0.0, 1.0]))
        eq = np.concatenate([f.sum(1), np.cross(pose.rf, f).sum(1)], 1) + pose.wext
        tau = H * pose.Lf / pose.xbf
        return np.concatenate([eq, np.where(act, tau - bnd, tau - ref - mu @ cols)], 1)

    x = np.concatenate([H0, mu0]).astype(float)
    n = len(x)
    try:
        for _ in range(max_iter):
            h = 1e-7 * (1 + np.abs(x))
            pts = np.concatenate([x[None], x + np.diag(h), x - np.diag(h)])
            Fs = F(pts)
            J = ((Fs[1:n + 1] - Fs[n + 1:]) / (2 * h[:, None])).T
            step = np.linalg.solve(J, Fs[0])
            x = x - step
            if np.all(np.abs(step) <= 1e-13 * (1 + np.abs(x))):
                break
        pA, pB = shapes(x[None, :m])
        res = F(x[None])[0]
    except (ValueError, np.linalg.LinAlgError):
        return None
    if not np.all(np.abs(res) <= 1e-8 * (1 + np.abs(pose.wext).max())):
        return None
    return np.array([v for i in range(m) for v in (x[i], pA[0, i], pB[0, i])] + list(x[m:]))


def _catenary_distributed(robot, pose, w, w_exact, stiffness, tmin, tmax, distribution,
                          certify: bool = True) -> IkResult:
    """m > 6: the catenary solution with the distribution conditions of the parabolic solution."""
    m = pose.m
    par = _linear_ik(robot, pose, "parabolic", distribution, w, w_exact, tmin, tmax, certify)
    psol = par.solutions[0]
    act_lo, act_hi = par.stats["active_lower"], par.stats["active_upper"]
    active = {i - 1 for i in act_lo} | {i - 1 for i in act_hi}
    # the start: the float solution from the parabolic one (H, and the asinh of its slopes at A and B)
    _, _, flo, fhi, fref = _distribution_data("parabolic", pose, w, tmin, tmax, distribution)
    fbounds = {i - 1: flo[i - 1] for i in act_lo} | {i - 1: fhi[i - 1] for i in act_hi}
    Hpar = np.array([c.horizontal_force for c in psol.cables])
    x0 = _catenary_distribution_float(pose, w, stiffness, Hpar, np.asarray(psol.x[m:m + 6], float), active,
                                      fbounds, fref)
    if x0 is None:
        x0 = []
        for i, c in enumerate(psol.cables):
            st = ParabolicCable(w[i]).state(pose.xbf[i], pose.zbf[i], c.horizontal_force)
            x0 += [c.horizontal_force, math.asinh(float(st.slope_a)), math.asinh(float(st.slope_b))]
        x0 = np.array(x0 + list(psol.x[m:m + 6]), float)
    names = [f"{k}{i + 1}" for i in range(m) for k in ("H", "pA", "pB")] + [f"mu{k}" for k in range(1, 7)]
    if certify:
        eqs, syms, Hs, pAs, pBs = _catenary_system(pose, w_exact, stiffness)
        mus = sympy.symbols("mu1:7")
        ref = _exact_ref("parabolic", pose, w_exact, robot, distribution)
        bounds = {i - 1: _exact_bound("parabolic", pose, w_exact, robot, i - 1, "lo") for i in act_lo}
        bounds.update({i - 1: _exact_bound("parabolic", pose, w_exact, robot, i - 1, "hi") for i in act_hi})
        for i in range(m):
            tau = Hs[i] * pose.L[i] / pose.xb[i]
            if i in active:
                eqs.append(tau - bounds[i])
            else:
                u = -pose.d[i] / pose.L[i]
                col = list(u) + list(pose.r[i].cross(u))
                eqs.append(tau - ref[i] - sum(col[k] * mus[k] for k in range(6)))
        system = System(eqs, syms + list(mus))
        certified, x, elo, ehi = _certify(system, x0)
    else:
        certified, x, elo, ehi = False, x0, None, None
    rows = _catenary_rows(pose, w, w_exact, stiffness, x, tmin, tmax, elo, ehi)
    sol = IkSolution(rows, certified, names, x.tolist(),
                     None if elo is None else [elo.tolist(), ehi.tolist()])
    notes = list(par.notes) + ["catenary: the distribution conditions (active set, bounds and reference) are "
                               "those of the parabolic solution, imposed on the chord tensions H L / xb"]
    return IkResult(robot.name, [], "catenary", distribution, [sol], True, dict(par.stats), notes)


def inverse_kinematics(robot: Robot, pose: Sequence, model: str = "straight", distribution: str = "mean",
                       h_min: float | None = None, time_limit: float | None = None,
                       max_boxes: int | None = None, certify: bool = True) -> IkResult:
    """The inverse kinematics of ``robot`` at ``pose`` (x, y, z in m, rx, ry, rz in degrees; numbers or
    exact strings) with the cable ``model`` (``straight``, ``parabolic``, ``catenary``; see the
    module docstring). ``distribution`` (m > 6): ``mean`` or ``min-norm``. ``h_min`` (catenary,
    m = 6): the smallest horizontal force searched (default ``1e-3`` times the largest upper
    tension limit); ``time_limit`` / ``max_boxes``: budgets of that search. ``certify=False``
    (straight and parabolic, and the catenary with more than 6 cables) returns the float solution,
    ``certified`` False and no enclosures, without the symbolic set-up and the arb proof (for tables
    and sweeps; the 6-cable catenary search has no such mode)."""
    if model not in IK_MODELS:
        raise InputError(f"--model: expected one of {', '.join(IK_MODELS)}, got {model!r}")
    if distribution not in TENSION_DISTRIBUTIONS:
        raise InputError(f"--tension-distribution: expected one of {', '.join(TENSION_DISTRIBUTIONS)}, "
                         f"got {distribution!r}")
    exact_pose = parse_pose(pose)
    if robot.m < 6:
        raise InputError(f"{robot.name}: the inverse kinematics needs at least 6 cables, it has {robot.m}")
    geo = _Pose(robot, exact_pose)
    w, w_exact = _weights(robot)
    tmin, tmax = _limits(robot)
    if model != "straight" and np.any(w <= 0):
        k = int(np.argmax(w <= 0))
        raise InputError(f"cable {k + 1}: mass_per_length: the {model} model needs a positive linear density")
    stiff_exact = [c.stiffness if c.stiffness is not None else math.inf for c in robot.cables]
    if model in ("straight", "parabolic"):
        out = _linear_ik(robot, geo, model, distribution, w, w_exact, tmin, tmax, certify)
    elif robot.m == 6:
        if not certify:
            raise InputError("certify: the 6-cable catenary IK is the certified search for all solutions; "
                             "it has no float-only mode")
        if h_min is None:
            h_min = 1e-3 * float(np.max(tmax[np.isfinite(tmax)])) if np.any(np.isfinite(tmax)) else 1.0
        if not (h_min > 0 and math.isfinite(h_min)):
            raise InputError(f"--h-min: must be a positive number, got {h_min}")
        out = _catenary_all(robot, geo, w, w_exact, stiff_exact, tmin, tmax, h_min, time_limit, max_boxes)
    else:
        out = _catenary_distributed(robot, geo, w, w_exact, stiff_exact, tmin, tmax, distribution, certify)
    out.pose = [float(v) for v in exact_pose]
    return out
