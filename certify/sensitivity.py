"""Certified kinematic-sensitivity maps, controllable workspace and FKS of planar robots.

Planar robots with 3 DOF, pose ``(x, y, phi)``, studied at a fixed orientation
``phi`` over boxes of positions ``(x, y)``. See PROBLEMS.md §6.

Jacobian
--------
With ``A_i`` the base anchor (fixed frame), ``b_i`` the platform anchor
(platform frame), ``r_i = R(phi) b_i`` (from the platform reference point to
``B_i``, fixed-frame axes) and ``n_i = B_i - A_i = p + r_i - A_i``, row ``i``
of ``K`` (``rho = K x``, ``x = [p; phi]``) is::

    [n_ix, n_iy, (r_i x n_i) . k]

**Leg vectors are not normalized by default** (``unit_legs=False``): the rows
are then the Jacobian of ``rho_i^2 / 2``. This is what the figures of
Khalilpour et al. (CableCon 2012) were evidently computed with: with unit
``n_i``, ``sigma_p >= 1`` everywhere (``x = (t, 0, 0)``, ``t = 1/max|n_ix| >= 1``
is feasible), so their ``sigma_d = 0.35`` regions could not exist, while with
non-normalized rows the 3-RPR gives 0.305 / 0.3065 / 0.283 at the origin, which
fits them (PROBLEMS.md §6.4). ``unit_legs=True`` gives the textbook velocity
Jacobian.

Every entry is evaluated as an affine form in ``x, y`` in which each variable
occurs once (``(r x n) . k = r_x y - r_y x + (r_y a_x - r_x a_y)``), so the
(non-unit) interval Jacobian over a box is the exact range up to outward
rounding. ``cos phi``, ``sin phi`` are enclosed from the exact decimal angle.

Indices (Cardou, Bouchard, Gosselin 2010), constraint norm ``c = inf``
-------------------------------------------------------------------------
``sigma_p = max ||p||_f`` and ``sigma_r = max |phi|`` over the polytope
``P = {x : ||K x||_inf <= 1}``; a norm is maximal at a vertex of ``P``.

* Square ``K`` (3 legs): the vertices are ``K^-1 s``, ``s in {+-1}^3``; by the
  symmetry ``x -> -x`` the four with ``s_1 = +1`` suffice. Each is enclosed
  over the box by the verified solver :func:`intervalcdpr.linalg.solve`.
* Redundant ``K`` (4 legs): candidates ``K_S^-1 s`` for every 3-row subset
  ``S`` and ``s in {+-1}^3`` (``s_1 = +1``, same symmetry); the remaining row
  ``w`` decides: *certain* vertex if ``[K_w][v] ⊆ [-1, 1]``, *certainly not*
  if it misses ``[-1, 1]``, *ambiguous* otherwise (the rigorous replacement of
  the paper's midpoint test). Since ``P`` lies inside the square polytope of
  every subset, the max over that subset's four vertices also bounds sigma from above.

Per box ``[B]`` the bounds are (``g_v`` the index norm of candidate ``v``)::

    upper = max over (all vertices | certain ∪ ambiguous) of mag(g_v)   >= max_{B} sigma
    lower = max over (ok vertices  | certain)             of mig(g_v)   <= min_{B} sigma

(``max_i mig``, not the paper's ``min_i mig`` of its eq. 10). In the
redundant case the lower bound also uses the ambiguous and rejected
candidates, scaled back into ``P``: ``v / max(1, |K_w v|)`` lies in ``P``
(``P`` is convex and contains 0), so ``mig(g_v) / max(1, mag([K_w][v]))``
is a sound lower bound; for a certain vertex it is ``mig(g_v)``. This
matters at symmetric poses, where vertices are degenerate (four active
constraints, ``|K_w v| = 1`` exactly) and never *certain*. A failed
verified solve makes ``upper = inf`` (the box may contain a singular pose)
and drops that candidate from ``lower``.

Two refinements keep the bounds tight (both sound, see the functions):

* a centred (mean-value) form of every candidate, ``v(p_m) + [dv/dp]([p] - p_m)``
  with ``[dv/dp]`` from a second verified solve (``dK/dp`` is constant for
  non-unit rows), intersected with the plain enclosure (:class:`_Vertices`);
  the same for ``K_w v``;
* a lower bound that needs no verified solve, so that boxes across or near a
  singularity are still proven OUT: for any float ``v``,
  ``v / max(1, mag([K] v))`` is feasible at every pose of the box
  (:func:`_point_lower`).

Design index
------------
:func:`design_index` encloses ``sigma* = max over a domain of sigma``, the
smallest ``sigma_d`` whose criterion holds on the whole domain, by interval
branch and bound: ``lower`` is a per-box lower bound reached on a box inside
the domain (so ``sigma >= lower`` somewhere: no smaller ``sigma_d`` covers the
domain); ``upper`` is the largest per-box upper bound over a cover of the
domain (so ``sigma <= upper`` everywhere: ``sigma_d = upper`` covers it).

Controllable workspace
----------------------
For ``m = n + 1 = 4`` cables the structure matrix ``A`` (3 x 4) has the
wrenches as columns; the pose is wrench-closure iff the signed maximal minors
``(-1)^k det A^(k)`` (the components of the null vector of ``A``) all have the
same strict sign. Scaling a column by a positive factor (unit vs non-unit
wrench) or negating all columns does not change that, so the test uses the
non-unit columns ``[n_i; (r_i x n_i) . k]``. Interval verdict: IN if all
minors are certainly of one strict sign, OUT if two are certainly of opposite
strict signs, else UNKNOWN. FKS = controllable AND ``sigma <= sigma_d``.
"""
from __future__ import annotations

import itertools
import math
import re
import time
from dataclasses import dataclass, field

import numpy as np
import sympy

from intervalcdpr._rounding import enclose_real
from intervalcdpr.interval import add, div, mag, mig, mul, neg, sqr, sqrt, sub
from intervalcdpr.linalg import solve
from intervalcdpr.paver import PavingVerdict

__all__ = [
    "INDICES", "NORMS", "PlanarKinematics", "SensitivityClassifier", "ControllableClassifier",
    "sensitivity_bounds", "signed_minors", "controllable_verdict", "float_sensitivity", "float_controllable",
    "singularity_circle_radius", "default_domain", "sensitivity_map", "SensitivityMap",
    "design_index", "DesignIndex", "plot_map", "add_parser", "cmd_sensitivity", "parse_domain",
]

INDICES = ("point", "rotation")
NORMS = ("inf", "2")
_INF = np.inf
#: Krawczyk steps of the verified solves: well-conditioned systems pass in one to three; a box
#: that needs more is near a singularity and is better bisected (failing is always sound).
_MAX_ITER = 6

# sign vectors with s_1 = +1 (x -> -x symmetry)
_SIGNS = np.array([[1.0, a, b] for a in (1.0, -1.0) for b in (1.0, -1.0)])


def _check_planar(robot) -> None:
    if robot.dof != 3 or robot.dim != 2:
        raise ValueError(f"{robot.name}: sensitivity maps need a planar robot with 3 DOF (got dof {robot.dof})")
    if robot.m not in (3, 4):
        raise ValueError(f"{robot.name}: sensitivity maps support 3 or 4 legs/cables (got {robot.m})")


def _angle_enclosure(phi_deg: float):
    """Enclosures of cos and sin of ``phi_deg`` degrees (the decimal value typed, read exactly)."""
    rad = sympy.Rational(repr(float(phi_deg))) * sympy.pi / 180
    return enclose_real(sympy.cos(rad)), enclose_real(sympy.sin(rad))


class PlanarKinematics:
    """Interval Jacobian of a planar 3-DOF robot at fixed orientation over boxes of ``(x, y)``.

    Constants (per leg ``i``, as intervals): ``e_i = r_i - A_i`` so that
    ``n_i = p + e_i``, and ``c_i = r_iy A_ix - r_ix A_iy`` so that
    ``(r_i x n_i) . k = r_ix y - r_iy x + c_i``.
    """

    n, npos = 3, 2            # pose dimension, position dimension (the boxes)
    pos, rot = (0, 1), (2,)   # coordinates of x = [p; phi] making up the two indices

    def __init__(self, robot, phi_deg: float, unit_legs: bool = False):
        _check_planar(robot)
        self.robot_name = robot.name
        self.m = robot.m
        self.phi_deg = float(phi_deg)
        self.unit_legs = bool(unit_legs)
        (clo, chi), (slo, shi) = _angle_enclosure(phi_deg)
        alo, ahi = robot.base_enclosure()
        blo, bhi = robot.platform_enclosure()
        # r = R b: r_x = c b_x - s b_y, r_y = s b_x + c b_y
        rx = sub(*mul(clo, chi, blo[:, 0], bhi[:, 0]), *mul(slo, shi, blo[:, 1], bhi[:, 1]))
        ry = add(*mul(slo, shi, blo[:, 0], bhi[:, 0]), *mul(clo, chi, blo[:, 1], bhi[:, 1]))
        self.rx, self.ry = rx, ry
        self.ex = sub(*rx, alo[:, 0], ahi[:, 0])
        self.ey = sub(*ry, alo[:, 1], ahi[:, 1])
        self.c = sub(*mul(*ry, alo[:, 0], ahi[:, 0]), *mul(*rx, alo[:, 1], ahi[:, 1]))
        # float data for the independent checks and plots
        self.base = robot.base_points()
        self.platform = robot.platform_points()

    def columns(self, lo, hi):
        """``n_x, n_y, m`` (non-unit), each a pair of ``(N, m)`` arrays."""
        X = (lo[:, :1], hi[:, :1])
        Y = (lo[:, 1:2], hi[:, 1:2])
        nx = add(*X, *self.ex)
        ny = add(*Y, *self.ey)
        mm = add(*sub(*mul(*self.rx, *Y), *mul(*self.ry, *X)), *self.c)
        return nx, ny, mm

    def jacobian(self, lo, hi):
        """Interval ``K`` over the boxes: ``(Klo, Khi)`` of shape ``(N, m, 3)``."""
        lo = np.atleast_2d(np.asarray(lo, dtype=np.float64))
        hi = np.atleast_2d(np.asarray(hi, dtype=np.float64))
        nx, ny, mm = self.columns(lo, hi)
        if self.unit_legs:
            L = sqrt(*add(*sqr(*nx), *sqr(*ny)))
            nx, ny, mm = div(*nx, *L), div(*ny, *L), div(*mm, *L)
        Klo = np.stack([nx[0], ny[0], mm[0]], axis=-1)
        Khi = np.stack([nx[1], ny[1], mm[1]], axis=-1)
        return Klo, Khi

    def jacobian_float(self, poses: np.ndarray, phi_rad: float | np.ndarray | None = None) -> np.ndarray:
        """Float ``K`` at poses ``(N, 2)`` (independent of the interval code; for checks)."""
        poses = np.atleast_2d(poses)
        phi = math.radians(self.phi_deg) if phi_rad is None else phi_rad
        c, s = np.cos(phi), np.sin(phi)
        c = np.broadcast_to(c, (len(poses),))[:, None]
        s = np.broadcast_to(s, (len(poses),))[:, None]
        bx, by = self.platform[:, 0], self.platform[:, 1]
        rx, ry = c * bx - s * by, s * bx + c * by
        nx = poses[:, :1] + rx - self.base[:, 0]
        ny = poses[:, 1:2] + ry - self.base[:, 1]
        mm = rx * ny - ry * nx
        if self.unit_legs:
            L = np.hypot(nx, ny)
            nx, ny, mm = nx / L, ny / L, mm / L
        return np.stack([nx, ny, mm], axis=-1)

    def dK(self, rows):
        """Constant derivatives of the (non-unit) rows w.r.t. x and y: two pairs of (len(rows), 3) arrays."""
        return list(_dK(self, rows))


def _orientation_spec(orientation):
    """Normalize a spatial orientation: three angles ``(rx, ry, rz)`` in degrees, each a float or an
    interval ``(lo, hi)``; returns a list of floats / ``(lo, hi)`` tuples (raises ValueError)."""
    if orientation is None:
        return [0.0, 0.0, 0.0]
    arr = np.asarray(orientation, dtype=float)
    if arr.shape == (3,):
        items = [float(v) for v in arr]
    elif arr.shape == (3, 2):
        items = [float(r[0]) if r[0] == r[1] else (float(r[0]), float(r[1])) for r in arr]
    else:
        raise ValueError("orientation: a spatial robot takes three angles rx, ry, rz in degrees "
                         "(R = Rz(rz) Ry(ry) Rx(rx)), each a float or an interval (lo, hi)")
    for v in items:
        t = v if isinstance(v, tuple) else (v, v)
        if not (math.isfinite(t[0]) and math.isfinite(t[1]) and t[0] <= t[1]):
            raise ValueError(f"orientation: angles must be finite, intervals non-empty (got {items})")
    return items


class SpatialKinematics:
    """Interval Jacobian of a spatial 6-DOF robot over boxes of positions ``(x, y, z)``, at a fixed
    orientation or over an orientation box.

    Pose displacement ``x = [p; omega]`` (``omega`` the small rotation / angular velocity, base-frame
    components). With ``r_i = R b_i`` and ``n_i = p + r_i - a_i`` (non-unit), row ``i`` of ``K`` is
    ``[n_i, r_i x n_i]`` (the derivative of ``rho_i^2 / 2``), evaluated as
    ``r_i x n_i = r_i x (p - a_i)``, component ``k``: ``r_{k+1} (p - a)_{k+2} - r_{k+2} (p - a)_{k+1}``,
    in which each of ``p_j``, ``r_j`` occurs once: at a fixed orientation the interval ``K`` over a
    position box is the exact range up to outward rounding. ``unit_legs=True`` divides each row by
    ``|n_i|``.

    ``orientation``: ``(rx, ry, rz)`` degrees, ``R = Rz(rz) @ Ry(ry) @ Rx(rx)`` (fixed axes x, then y,
    then z: the convention of :func:`certify.wfw.rotation_enclosure`); each angle a float or an
    interval ``(lo, hi)``. With intervals, ``r_i`` ranges over the enclosure ``[R] b_i`` and every bound
    holds for every pose of (position box) x (orientation box).
    """

    n, npos = 6, 3
    pos, rot = (0, 1, 2), (3, 4, 5)

    def __init__(self, robot, orientation=(0.0, 0.0, 0.0), unit_legs: bool = False):
        from certify.wfw import rotation_enclosure
        from intervalcdpr.linalg import matmul

        if robot.dof != 6:
            raise ValueError(f"{robot.name}: SpatialKinematics needs a spatial robot with 6 DOF (got dof {robot.dof})")
        if robot.m < 6:
            raise ValueError(f"{robot.name}: sensitivity maps of a spatial robot need at least 6 cables "
                             f"(got {robot.m}: the polytope of the index is unbounded)")
        self.robot_name = robot.name
        self.m = robot.m
        self.orientation = _orientation_spec(orientation)
        self.fixed_orientation = not any(isinstance(v, tuple) for v in self.orientation)
        self.unit_legs = bool(unit_legs)
        self.Rlo, self.Rhi = rotation_enclosure(6, self.orientation)
        alo, ahi = robot.base_enclosure()
        blo, bhi = robot.platform_enclosure()
        self.r = matmul(self.Rlo[None], self.Rhi[None], blo, bhi)          # (m, 3) intervals r_i = R b_i
        self.a = (alo, ahi)
        self.e = sub(*self.r, alo, ahi)                                     # n_i = p + e_i
        self.base = robot.base_points()
        self.platform = robot.platform_points()

    @property
    def phi_deg(self):
        """The orientation as given (three angles, degrees), for descriptions."""
        return [list(v) if isinstance(v, tuple) else v for v in self.orientation]

    def columns(self, lo, hi):
        """``n`` and ``r x n`` (non-unit): two lists of three pairs of ``(N, m)`` arrays."""
        P = [(lo[:, j:j + 1], hi[:, j:j + 1]) for j in range(3)]
        nn = [add(*P[j], self.e[0][:, j], self.e[1][:, j]) for j in range(3)]
        q = [sub(*P[j], self.a[0][:, j], self.a[1][:, j]) for j in range(3)]
        rr = [(self.r[0][:, j], self.r[1][:, j]) for j in range(3)]
        mom = [sub(*mul(*rr[(k + 1) % 3], *q[(k + 2) % 3]), *mul(*rr[(k + 2) % 3], *q[(k + 1) % 3]))
               for k in range(3)]
        return nn, mom

    def jacobian(self, lo, hi):
        """Interval ``K`` over the boxes: ``(Klo, Khi)`` of shape ``(N, m, 6)``."""
        lo = np.atleast_2d(np.asarray(lo, dtype=np.float64))
        hi = np.atleast_2d(np.asarray(hi, dtype=np.float64))
        nn, mom = self.columns(lo, hi)
        cols = nn + mom
        if self.unit_legs:
            L = sqrt(*add(*add(*sqr(*nn[0]), *sqr(*nn[1])), *sqr(*nn[2])))
            cols = [div(*c, *L) for c in cols]
        return np.stack([c[0] for c in cols], axis=-1), np.stack([c[1] for c in cols], axis=-1)

    def dK(self, rows):
        """Constant derivatives of the (non-unit) rows w.r.t. ``p_x, p_y, p_z``: three pairs of
        ``(len(rows), 6)`` arrays; row ``i``: ``[e_j, r_i x e_j]``."""
        rows = list(rows)
        k = len(rows)
        rlo, rhi = self.r[0][rows], self.r[1][rows]
        out = []
        for j in range(3):
            lo, hi = np.zeros((k, 6)), np.zeros((k, 6))
            lo[:, j] = hi[:, j] = 1.0
            # (r x e_j)_{j+1} = r_{j+2}, (r x e_j)_{j+2} = -r_{j+1}
            a, b = (j + 1) % 3, (j + 2) % 3
            lo[:, 3 + a], hi[:, 3 + a] = rlo[:, b], rhi[:, b]
            lo[:, 3 + b], hi[:, 3 + b] = -rhi[:, a], -rlo[:, a]
            out.append((lo, hi))
        return out

    def rotation_float(self) -> np.ndarray:
        """Float rotation matrix (the angles' midpoints, R = Rz Ry Rx)."""
        ang = [math.radians(0.5 * (v[0] + v[1]) if isinstance(v, tuple) else v) for v in self.orientation]
        return _rot_zyx(*ang)

    def jacobian_float(self, poses: np.ndarray, R: np.ndarray | None = None) -> np.ndarray:
        """Float ``K`` at positions ``(N, 3)`` (rotation ``R``, default :meth:`rotation_float`)."""
        poses = np.atleast_2d(poses)
        R = self.rotation_float() if R is None else np.asarray(R, float)
        r = self.platform @ R.T
        n = poses[:, None, :] + r[None] - self.base[None]
        mom = np.cross(np.broadcast_to(r[None], n.shape), n)
        K = np.concatenate([n, mom], axis=-1)
        if self.unit_legs:
            K = K / np.linalg.norm(n, axis=-1, keepdims=True)
        return K


def _rot_zyx(rx: float, ry: float, rz: float) -> np.ndarray:
    """Float ``Rz(rz) @ Ry(ry) @ Rx(rx)`` (radians)."""
    cx, sx, cy, sy, cz, sz = math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry), math.cos(rz), math.sin(rz)
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def make_kinematics(robot, orientation, unit_legs: bool = False):
    """:class:`PlanarKinematics` (``orientation`` = phi in degrees) or :class:`SpatialKinematics`
    (``orientation`` = ``(rx, ry, rz)`` degrees, floats or intervals) for the robot."""
    if robot.dof == 6:
        return SpatialKinematics(robot, orientation, unit_legs)
    if np.ndim(orientation) != 0:
        raise ValueError(f"{robot.name}: a planar robot takes one angle phi in degrees (got {orientation!r})")
    return PlanarKinematics(robot, orientation, unit_legs)


# ----------------------------------------------------------------------------
# sensitivity bounds
# ----------------------------------------------------------------------------

def _components(index: str, kin=None):
    """Coordinates of ``x`` entering the index (planar defaults without ``kin``)."""
    if kin is None:
        return (2,) if index == "rotation" else (0, 1)
    return tuple(kin.rot if index == "rotation" else kin.pos)


def _quantity(vlo, vhi, ok, index: str, norm: str, kin=None):
    """``(mig, mag)`` of the index norm of candidate vertices ``(..., n)``; not ok -> (0, inf)."""
    c = _components(index, kin)
    if len(c) == 1:
        qlo, qhi = mig(vlo[..., c[0]], vhi[..., c[0]]), mag(vlo[..., c[0]], vhi[..., c[0]])
    elif norm == "inf":
        qlo = np.maximum(mig(vlo[..., c[0]], vhi[..., c[0]]), mig(vlo[..., c[1]], vhi[..., c[1]]))
        qhi = np.maximum(mag(vlo[..., c[0]], vhi[..., c[0]]), mag(vlo[..., c[1]], vhi[..., c[1]]))
        for j in c[2:]:
            qlo = np.maximum(qlo, mig(vlo[..., j], vhi[..., j]))
            qhi = np.maximum(qhi, mag(vlo[..., j], vhi[..., j]))
    else:
        slo, shi = add(*sqr(vlo[..., c[0]], vhi[..., c[0]]), *sqr(vlo[..., c[1]], vhi[..., c[1]]))
        for j in c[2:]:
            slo, shi = add(slo, shi, *sqr(vlo[..., j], vhi[..., j]))
        qlo, qhi = sqrt(slo, shi)
    qlo = np.where(ok, qlo, 0.0)
    qhi = np.where(ok, qhi, _INF)
    return qlo, qhi


def _validate_index(index: str, norm: str) -> None:
    if index not in INDICES:
        raise ValueError(f"index must be one of {INDICES}, got {index!r}")
    if norm not in NORMS:
        raise ValueError(f"norm must be one of {NORMS}, got {norm!r}")


def _point_lower(Klo, Khi, index: str, norm: str, kin=None) -> np.ndarray:
    """A lower bound of sigma over the boxes that needs no verified solve (robust near singularities).

    For any float vector ``v``, ``v / max(1, mag([K] v))`` lies in ``P(x)`` for every ``x`` of the
    box, so ``g(v) / max(1, mag([K] v))`` (rounded down) bounds sigma from below on the whole box.
    ``v`` is taken as the float vertices of the midpoint Jacobian (every 3-row subset).
    """
    N, m, n = Klo.shape
    Ss = _subsets(m)[0] if n == 3 else _subsets_general(m, n)[0]
    signs = _signs(n)
    ns = len(signs)
    KS = (0.5 * Klo + 0.5 * Khi)[:, Ss][:, :, None]                        # (N, nS, 1, n, n)
    if n == 3:
        rhs = np.broadcast_to(signs[..., None], KS.shape[:2] + (ns, n, 1))
        KSb = np.broadcast_to(KS, KS.shape[:2] + (ns, n, n))
        try:
            V = np.linalg.solve(KSb, rhs)[..., 0]
        except np.linalg.LinAlgError:
            V = (np.linalg.pinv(KSb) @ rhs)[..., 0]
    else:   # one float inverse per subset (any float v is fine: the bound below is rigorous)
        from intervalcdpr.linalg import inv_mid

        C, _ = inv_mid(KS[:, :, 0], KS[:, :, 0])
        V = np.swapaxes(C @ signs.T, -1, -2)
    V = np.where(np.isfinite(V).all(axis=-1, keepdims=True), V, 0.0)        # (N, nS, ns, n)
    if n == 3:
        tlo, thi = _dot(Klo[:, None, None], Khi[:, None, None], V[..., None, :], V[..., None, :])  # (N, nS, ns, m)
    else:
        from intervalcdpr.linalg import _interval_times_point_vector

        tlo, thi = _interval_times_point_vector(Klo[:, None, None], Khi[:, None, None], V)
    tmax = np.maximum(1.0, mag(tlo, thi).max(axis=-1))
    c = _components(index, kin)
    if len(c) == 1:
        g = np.abs(V[..., c[0]])
    elif norm == "inf":
        g = np.abs(V[..., list(c)]).max(axis=-1)
    else:
        slo, shi = add(*sqr(V[..., c[0]], V[..., c[0]]), *sqr(V[..., c[1]], V[..., c[1]]))
        for j in c[2:]:
            slo, shi = add(slo, shi, *sqr(V[..., j], V[..., j]))
        g = sqrt(slo, shi)[0]
    q = div(g, g, tmax, tmax)[0]
    return np.where(np.isfinite(q), q, 0.0).max(axis=(1, 2))


def _dot(alo, ahi, blo, bhi):
    """Interval dot product over the last axis (accumulated in order 0, 1, ...)."""
    tlo, thi = mul(alo[..., 0], ahi[..., 0], blo[..., 0], bhi[..., 0])
    for j in range(1, max(alo.shape[-1], blo.shape[-1])):
        tlo, thi = add(tlo, thi, *mul(alo[..., j], ahi[..., j], blo[..., j], bhi[..., j]))
    return tlo, thi


_dot3 = _dot


def _signs(n: int) -> np.ndarray:
    """The ``2^(n-1)`` sign vectors with ``s_1 = +1`` (``x -> -x`` symmetry), shape ``(2^(n-1), n)``."""
    if n == 3:
        return _SIGNS
    return np.array([(1.0,) + t for t in itertools.product((1.0, -1.0), repeat=n - 1)])


def _subsets_general(m: int, n: int):
    """All n-row subsets ``S`` ((nS, n) index array) and their complements ((nS, m - n), None if m == n)."""
    Ss = np.array(list(itertools.combinations(range(m), n)))
    if m == n:
        return Ss, None
    Ws = np.array([[i for i in range(m) if i not in S] for S in Ss])
    return Ss, Ws


def _dK(kin: PlanarKinematics, rows):
    """Constant derivatives of the (non-unit) rows w.r.t. x and y: pairs of (len(rows), 3) arrays."""
    rows = list(rows)
    one, zero = np.ones(len(rows)), np.zeros(len(rows))
    rxlo, rxhi = kin.rx[0][rows], kin.rx[1][rows]
    rylo, ryhi = kin.ry[0][rows], kin.ry[1][rows]
    dx = (np.stack([one, zero, -ryhi], -1), np.stack([one, zero, -rylo], -1))
    dy = (np.stack([zero, one, rxlo], -1), np.stack([zero, one, rxhi], -1))
    return dx, dy


def _subsets(m: int):
    """3-row subsets ``S`` (as an (nS, 3) index array) and the left-out row ``w`` of each (m = 4)."""
    if m == 3:
        return np.array([[0, 1, 2]]), None
    Ss = np.array([[i for i in range(m) if i != w] for w in range(m)])
    return Ss, np.arange(m)


class _Vertices:
    """Enclosures of the candidate vertices ``v = K_S^-1 s`` over boxes, natural and centred.

    Shapes: ``(N, nS, 4, 3)`` for N boxes, nS row subsets, the 4 sign vectors. Natural: the
    verified solve with ``[K_S]`` over the box. Centred (non-unit rows only, where ``dK/dx``,
    ``dK/dy`` are constant): by the mean-value theorem
    ``v(p) ∈ v(p_m) + [dv/dx] (x - x_m) + [dv/dy] (y - y_m)`` with ``[dv/dx]`` enclosing the solutions
    of ``[K_S] z = -(dK_S/dx)[v]`` (differentiate ``K v = s``); the two are intersected.
    All subsets go through one solve call (and the centred form through a second one).
    """

    def __init__(self, kin, lo, hi, Klo, Khi, Ss, Kmlo, Kmhi):
        self.Ss = Ss
        KSlo, KShi = Klo[:, Ss][:, :, None], Khi[:, Ss][:, :, None]            # (N, nS, 1, 3, 3)
        vlo, vhi, ok = solve(KSlo, KShi, _SIGNS, _SIGNS, max_iter=_MAX_ITER)    # (N, nS, 4, 3)
        self.centred = not kin.unit_legs
        self.good = np.zeros_like(ok)
        if self.centred and ok.any():
            N, nS = ok.shape[:2]
            (dxlo, dxhi), (dylo, dyhi) = _dK(kin, Ss.reshape(-1))
            dxlo, dxhi, dylo, dyhi = (d.reshape(1, nS, 1, 3, 3) for d in (dxlo, dxhi, dylo, dyhi))
            vf_lo, vf_hi = np.where(ok[..., None], vlo, 0.0), np.where(ok[..., None], vhi, 0.0)
            ux = _dot3(dxlo, dxhi, vf_lo[..., None, :], vf_hi[..., None, :])          # (N, nS, 4, 3)
            uy = _dot3(dylo, dyhi, vf_lo[..., None, :], vf_hi[..., None, :])
            shape = (N, nS, 4, 3, 3)
            Km = (np.broadcast_to(Kmlo[:, Ss][:, :, None], shape), np.broadcast_to(Kmhi[:, Ss][:, :, None], shape))
            Kb = (np.broadcast_to(KSlo, shape), np.broadcast_to(KShi, shape))
            Alo = np.stack([Km[0], Kb[0], Kb[0]], axis=2)                          # (N, nS, 3, 4, 3, 3)
            Ahi = np.stack([Km[1], Kb[1], Kb[1]], axis=2)
            sg = np.broadcast_to(_SIGNS, (N, nS, 4, 3))
            blo = np.stack([sg, -ux[1], -uy[1]], axis=2)
            bhi = np.stack([sg, -ux[0], -uy[0]], axis=2)
            zlo, zhi, okz = solve(Alo, Ahi, blo, bhi, max_iter=_MAX_ITER)           # (N, nS, 3, 4, 3)
            good = ok & okz.all(axis=2)
            g = good[..., None]
            z = lambda k: (np.where(g, zlo[:, :, k], 0.0), np.where(g, zhi[:, :, k], 0.0))  # noqa: E731
            mv, zx, zy = z(0), z(1), z(2)
            pm = 0.5 * lo + 0.5 * hi
            Xd = sub(lo[:, 0], hi[:, 0], pm[:, 0], pm[:, 0])
            Yd = sub(lo[:, 1], hi[:, 1], pm[:, 1], pm[:, 1])
            e4 = lambda t: (t[0][:, None, None, None], t[1][:, None, None, None])  # noqa: E731
            clo, chi = add(*add(*mv, *mul(*zx, *e4(Xd))), *mul(*zy, *e4(Yd)))
            vlo = np.where(g, np.maximum(vlo, clo), vlo)
            vhi = np.where(g, np.minimum(vhi, chi), vhi)
            self.good, self.zx, self.zy, self.m, self.Xd, self.Yd = good, zx, zy, mv, Xd, Yd
        self.lo, self.hi, self.ok = vlo, vhi, ok

    def row_product(self, kin, Klo, Khi, Kmlo, Kmhi, ws):
        """Enclosure of ``K_w(p) v(p)`` over the box for the left-out row ``w`` of each subset: (N, nS, 4)."""
        vf_lo = np.where(self.ok[..., None], self.lo, 0.0)
        vf_hi = np.where(self.ok[..., None], self.hi, 0.0)
        Kw = (Klo[:, ws][:, :, None], Khi[:, ws][:, :, None])                     # (N, nS, 1, 3)
        tlo, thi = _dot3(*Kw, vf_lo, vf_hi)
        if self.centred and self.good.any():
            g = self.good
            nS = len(ws)
            t0 = _dot3(Kmlo[:, ws][:, :, None], Kmhi[:, ws][:, :, None], *self.m)
            (dxlo, dxhi), (dylo, dyhi) = _dK(kin, ws)
            dxlo, dxhi, dylo, dyhi = (d.reshape(1, nS, 1, 3) for d in (dxlo, dxhi, dylo, dyhi))
            # d(K_w v)/dx = (dK_w/dx) v + K_w dv/dx
            gx = add(*_dot3(dxlo, dxhi, vf_lo, vf_hi), *_dot3(*Kw, *self.zx))
            gy = add(*_dot3(dylo, dyhi, vf_lo, vf_hi), *_dot3(*Kw, *self.zy))
            e3 = lambda t: (t[0][:, None, None], t[1][:, None, None])  # noqa: E731
            clo, chi = add(*add(*t0, *mul(*gx, *e3(self.Xd))), *mul(*gy, *e3(self.Yd)))
            tlo = np.where(g, np.maximum(tlo, clo), tlo)
            thi = np.where(g, np.minimum(thi, chi), thi)
        return tlo, thi


def _solve_multi(Alo, Ahi, Blo, Bhi, max_iter: int = _MAX_ITER):
    """Verified enclosures of ``X = A^-1 B`` for all ``A in [A]``, ``B in [B]``, many right-hand sides.

    ``[A]``: ``(..., n, n)``; ``[B]``: ``(..., n, k)`` (broadcast); returns ``(Xlo, Xhi, ok)`` with
    ``X`` of shape ``(..., n, k)`` and ``ok`` of shape ``(..., k)``. It is the method of
    :func:`intervalcdpr.linalg.solve` (Krawczyk with Rump's interior test, epsilon-inflation) run on
    the ``k`` columns at once (products by :func:`_mr_matmul`) with one shared preconditioner ``C ~ mid([A])^-1`` and one shared
    residual matrix ``[R] ⊇ I - C [A]``: column ``j`` is proven (ok) when
    ``[z0_j] + [R] Ẑ_j ⊂ int(Ẑ_j)`` with ``[z0_j] ⊇ C(b_j - A x~_j)``; then every ``A in [A]`` is
    nonsingular and ``A^-1 b_j ∈ x~_j + [z0_j] + [R] Ẑ_j`` (Rump 1983; any float ``C``, ``x~``).
    Not ok: nothing is claimed and the column is ``[-inf, inf]``.
    """
    from intervalcdpr.interval import is_interior
    from intervalcdpr.interval import mid as imid
    from intervalcdpr.linalg import inv_mid

    Alo, Ahi, Blo, Bhi = (np.asarray(a, dtype=np.float64) for a in (Alo, Ahi, Blo, Bhi))
    n, k = Alo.shape[-1], Blo.shape[-1]
    batch = np.broadcast_shapes(Alo.shape[:-2], Blo.shape[:-2])
    Alo, Ahi = np.broadcast_to(Alo, batch + (n, n)), np.broadcast_to(Ahi, batch + (n, n))
    Blo, Bhi = np.broadcast_to(Blo, batch + (n, k)), np.broadcast_to(Bhi, batch + (n, k))
    c, _ = inv_mid(Alo, Ahi)
    with np.errstate(all="ignore"):
        am, bm = imid(Alo, Ahi), imid(Blo, Bhi)
        xt = c @ bm
        xt2 = xt + c @ (bm - am @ xt)
        xt = np.where(np.isfinite(xt2).all(axis=-2, keepdims=True), xt2, xt)
        xt = np.where(np.isfinite(xt).all(axis=-2, keepdims=True), xt, 0.0)
    plo, phi = _mr_matmul(Alo, Ahi, xt, xt)
    z0lo, z0hi = _mr_matmul(c, c, *sub(Blo, Bhi, plo, phi))
    eye = np.broadcast_to(np.eye(n), batch + (n, n))
    Rlo, Rhi = sub(eye, eye, *_mr_matmul(c, c, Alo, Ahi))                      # ⊇ I - C [A]
    Xlo = np.full(batch + (n, k), -_INF)
    Xhi = np.full(batch + (n, k), _INF)
    ok = np.zeros(batch + (k,), dtype=bool)
    zlo, zhi = z0lo, z0hi
    for _ in range(int(max_iter)):
        with np.errstate(invalid="ignore", over="ignore"):
            e = (0.05 * zhi - 0.05 * zlo) + 1e-300
            ilo, ihi = zlo - e, zhi + e
        klo, khi = _mr_matmul(Rlo, Rhi, ilo, ihi)
        klo, khi = add(z0lo, z0hi, klo, khi)
        finite = (np.isfinite(ilo) & np.isfinite(ihi) & np.isfinite(klo) & np.isfinite(khi)).all(axis=-2)
        inside = finite & is_interior(klo, khi, ilo, ihi).all(axis=-2) & ~(klo > khi).any(axis=-2)
        new = inside & ~ok
        if new.any():
            xlo, xhi = add(xt, xt, klo, khi)
            nw = np.broadcast_to(new[..., None, :], Xlo.shape)
            Xlo, Xhi = np.where(nw, xlo, Xlo), np.where(nw, xhi, Xhi)
            ok |= new
        if ok.all() or not np.isfinite(klo).any():
            break
        zlo = np.where(np.isfinite(klo), klo, 0.0)
        zhi = np.where(np.isfinite(khi), khi, 0.0)
    return Xlo, Xhi, ok


def _upsum(terms):
    """Upper bound of a sum of float arrays (each addition rounded up)."""
    from intervalcdpr._rounding import up

    acc = terms[0]
    for t in terms[1:]:
        acc = up(acc + t)
    return acc


def _upmul(a, b):
    """Upper bound of ``a * b`` for nonnegative float arrays."""
    from intervalcdpr._rounding import up

    return up(a * b)


_U53 = 2.0 ** -53
_TINY = 2.0 ** -1074


def _gamma(k: int) -> float:
    """``gamma_k = k u / (1 - k u)`` (Higham), rounded up generously."""
    return 1.01 * k * _U53 / (1 - k * _U53)


def _mr_matmul(alo, ahi, blo, bhi):
    """Enclosure of ``{A B : A in [A], B in [B]}`` by midpoint-radius arithmetic (Rump 1999) with
    float (BLAS) products and a-priori rounding-error bounds; shapes as ``numpy.matmul``.

    With ``[A] ⊆ ma ± ra`` and ``[B] ⊆ mb ± rb`` (``ra`` rounded up), ``A B ∈ ma mb ± (|ma| rb +
    ra (|mb| + rb))`` and ``|fl(ma mb) - ma mb| <= gamma_k |ma| |mb|``; the radius, a nonnegative
    expression of at most ``2k + 4`` rounded operations per term, is evaluated in floats and
    multiplied by ``1 + 2 gamma_{2k+4}`` (``exact <= fl / (1 - gamma)`` for sums of nonnegative
    products), plus ``4k`` subnormal units for underflow. Non-finite inputs give ``[-inf, inf]``.
    At most a factor 1.5 wider than the endpoint product (Rump), usually much less.
    """
    from intervalcdpr._rounding import down, up

    with np.errstate(all="ignore"):
        ma = 0.5 * alo + 0.5 * ahi
        ra = np.maximum(up(ahi - ma), up(ma - alo))
        mb = 0.5 * blo + 0.5 * bhi
        rb = np.maximum(up(bhi - mb), up(mb - blo))
        k = alo.shape[-1]
        c = ma @ mb
        am, bm = np.abs(ma), np.abs(mb)
        S = am @ rb + ra @ (bm + rb) + (am @ bm) * _gamma(k)
        R = up(up(S * (1 + 2 * _gamma(2 * k + 4))) + 4 * k * _TINY)
        lo, hi = down(c - R), up(c + R)
        bad = ~(np.isfinite(lo) & np.isfinite(hi))
    if bad.any():
        lo, hi = np.where(bad, -_INF, lo), np.where(bad, _INF, hi)
    return lo, hi


def _sign_expand(xlo, xhi, signs):
    """Enclosures of ``X s`` for an interval matrix ``X`` ``(..., r, n)`` and the sign vectors
    ``signs`` ``(ns, n)`` (entries +-1): ``(..., ns, r)``.

    ``lo_s = sum_{s_k > 0} lo_k - sum_{s_k < 0} hi_k`` (and ``hi_s`` alike) are evaluated as float
    products with 0/1 matrices (exact products, at most ``n`` rounded additions), so
    ``|fl - exact| <= gamma_n sum_k (|lo_k| + |hi_k|)``; the bound is doubled and the ends rounded
    outward. Non-finite inputs give ``[-inf, inf]``.
    """
    from intervalcdpr._rounding import down, up

    n = xlo.shape[-1]
    P = (signs > 0).T.astype(np.float64)
    Q = (signs < 0).T.astype(np.float64)
    with np.errstate(all="ignore"):
        flo = xlo @ P - xhi @ Q                                                   # (..., r, ns)
        fhi = xhi @ P - xlo @ Q
        A = (np.abs(xlo) + np.abs(xhi)).sum(axis=-1, keepdims=True)
        err = up(up(A) * (2 * _gamma(n + 1))) + _TINY
        lo, hi = down(flo - err), up(fhi + err)
        bad = ~(np.isfinite(lo) & np.isfinite(hi))
    if bad.any():
        lo, hi = np.where(bad, -_INF, lo), np.where(bad, _INF, hi)
    return np.swapaxes(lo, -1, -2), np.swapaxes(hi, -1, -2)


class _InverseVertices:
    """Verified enclosures of ``K_S^-1`` over boxes for every n-row subset ``S`` (spatial robots), and
    from them the candidate vertices ``v_s = K_S^-1 s`` and the row products ``K_W v_s``.

    * ``[K_S^-1]`` natural: :func:`_solve_multi` with the identity as right-hand side; centred
      (non-unit rows, ``D_j = dK/dp_j`` constant): by the mean-value theorem, entrywise,
      ``K_S^-1(p) ∈ K_S^-1(p_m) - sum_j [G_j] (p_j - p_mj)`` with
      ``[G_j] = [K_S^-1] [D_j] [K_S^-1] ⊇ {K^-1 D_j K^-1}`` (``d(K^-1) = -K^-1 dK K^-1``), and
      ``|p_j - p_mj| <= h_j``; the two are intersected.
    * vertices (only for f = 2): ``[K_S^-1] s`` and the centred ``K_S^-1(p_m) s ± sum_j |[G_j] s| h_j``
      (the sign vector is applied before the magnitude, keeping the cancellations), intersected;
    * row products ``K_W v_s = (K_W K_S^-1) s``: ``T = [K_W][K_S^-1]`` and the centred
      ``T(p_m) s ± sum_j |([D_W,j][K_S^-1] - [K_W][G_j]) s| h_j``.

    All multiplications are on n x n matrices; the ``2^(n-1)`` sign vectors only enter through
    additions (:func:`_sign_expand`).
    """

    def __init__(self, kin, lo, hi, Klo, Khi, Ss, Kmlo, Kmhi):
        n, npos = kin.n, kin.npos
        N, nS = len(lo), len(Ss)
        eye = np.eye(n)
        KSlo, KShi = Klo[:, Ss], Khi[:, Ss]                                        # (N, nS, n, n)
        ilo, ihi, oki = _solve_multi(KSlo, KShi, eye, eye)
        ok = oki.all(axis=-1)                                                       # (N, nS)
        self.ok = ok
        self.ilo, self.ihi = np.where(ok[..., None, None], ilo, -_INF), np.where(ok[..., None, None], ihi, _INF)
        self.centred = not kin.unit_legs
        self.good = np.zeros_like(ok)
        if self.centred and ok.any():
            mlo, mhi, okm = _solve_multi(Kmlo[:, Ss], Kmhi[:, Ss], eye, eye)
            good = ok & okm.all(axis=-1)
            g4 = good[..., None, None]
            fin = lambda x: np.where(g4, x, 0.0)  # noqa: E731
            Ilo, Ihi, Mlo, Mhi = fin(ilo), fin(ihi), fin(mlo), fin(mhi)
            pm = 0.5 * lo + 0.5 * hi
            h = []
            for j in range(npos):
                dlo, dhi = sub(lo[:, j], hi[:, j], pm[:, j], pm[:, j])
                h.append(np.maximum(-dlo, dhi)[:, None, None, None])                # (N, 1, 1, 1)
            self.D = [tuple(d.reshape(1, nS, n, n) for d in pair) for pair in kin.dK(Ss.reshape(-1))]
            for _ in range(_REFINE):
                # any enclosure of K^-1 over the box gives a valid [G_j]; the refined one a tighter
                G = [_mr_matmul(*_mr_matmul(Ilo, Ihi, *d), Ilo, Ihi) for d in self.D]
                E = _upsum([_upmul(mag(*G[j]), h[j]) for j in range(npos)])
                clo, chi = sub(Mlo, Mhi, -E, E)                                      # M - [-E, E]
                Ilo = np.where(g4, np.maximum(Ilo, clo), Ilo)
                Ihi = np.where(g4, np.minimum(Ihi, chi), Ihi)
            self.ilo = np.where(g4, Ilo, self.ilo)
            self.ihi = np.where(g4, Ihi, self.ihi)
            self.good, self.G, self.h, self.M = good, G, h, (Mlo, Mhi)
            self.Inat = (Ilo, Ihi)

    def component_bounds(self):
        """``U[N, nS, n]``: upper bounds of ``max_s |(K_S^-1 s)_j|`` (row sums of magnitudes) over the
        box; ``inf`` where the subset's solve failed."""
        m = mag(self.ilo, self.ihi)
        U = _upsum([m[..., k] for k in range(m.shape[-1])])
        return np.where(self.ok[..., None], U, _INF)

    def vertices(self, signs):
        """Enclosures of ``v_s``: ``(N, nS, ns, n)``."""
        fin = self.ok[..., None, None]
        vlo, vhi = _sign_expand(np.where(fin, self.ilo, 0.0), np.where(fin, self.ihi, 0.0), signs)
        if self.centred and self.good.any():
            mlo, mhi = _sign_expand(*self.M, signs)
            E = _upsum([_upmul(mag(*_sign_expand(*self.G[j], signs)), self.h[j]) for j in range(len(self.G))])
            clo, chi = sub(mlo, mhi, -E, E)
            g = self.good[..., None, None]
            vlo, vhi = np.where(g, np.maximum(vlo, clo), vlo), np.where(g, np.minimum(vhi, chi), vhi)
        return vlo, vhi

    def row_products(self, kin, Klo, Khi, Kmlo, Kmhi, Ws, signs):
        """Enclosures of ``K_w v_s`` for the left-out rows ``Ws`` (nS, r): ``(N, nS, ns, r)``."""
        fin = self.ok[..., None, None]
        Ilo, Ihi = np.where(fin, self.ilo, 0.0), np.where(fin, self.ihi, 0.0)
        Kw = (Klo[:, Ws], Khi[:, Ws])                                               # (N, nS, r, n)
        tlo, thi = _sign_expand(*_mr_matmul(*Kw, Ilo, Ihi), signs)
        if self.centred and self.good.any():
            nS, r = Ws.shape
            n = kin.n
            T0 = _mr_matmul(Kmlo[:, Ws], Kmhi[:, Ws], *self.M)
            t0lo, t0hi = _sign_expand(*T0, signs)
            terms = []
            for j, d in enumerate(kin.dK(Ws.reshape(-1))):
                dw = tuple(x.reshape(1, nS, r, n) for x in d)
                dT = sub(*_mr_matmul(*dw, *self.Inat), *_mr_matmul(*Kw, *self.G[j]))
                terms.append(_upmul(mag(*_sign_expand(*dT, signs)), self.h[j]))
            E = _upsum(terms)
            clo, chi = sub(t0lo, t0hi, -E, E)
            g = self.good[..., None, None]
            tlo, thi = np.where(g, np.maximum(tlo, clo), tlo), np.where(g, np.minimum(thi, chi), thi)
        return tlo, thi


#: rounds of the centred inverse of :class:`_InverseVertices` (each recomputes ``[G_j]`` from the last enclosure)
_REFINE = 3

#: boxes per internal batch of the spatial bounds (memory: ~ nS * 2^(n-1) * n doubles per box and array)
_CHUNK6 = 48


def _spatial_bounds(kin, lo, hi, Klo, Khi, Kmlo, Kmhi, index, norm, point_lower):
    """The bounds of :func:`sensitivity_bounds` for spatial robots (see :class:`_InverseVertices`).

    Upper bounds, all sound, the smallest is kept:

    * per component ``j`` of the index (f = inf): ``max_P |x_j| <= min_S max_s |(K_S^-1 s)_j|``
      (``P`` lies in the parallelotope of every subset ``S``). By LP duality this is *equal* to
      ``max_P |x_j|`` at a pose (``max x_j = min ||y||_1`` over ``K^T y = e_j``, attained at a basic
      ``y = K_S^-T e_j`` of a nonsingular subset, and ``||K_S^-T e_j||_1 = max_s (K_S^-1 s)_j``), so it
      is first-order tight over small boxes whatever the degeneracy of ``P`` (symmetric poses)
      and even where some subsets are singular; ``sigma_inf = max_j`` of these;
    * f = 2: ``sqrt(sum_j U_j^2)`` from those component bounds; the max over every subset's
      parallelotope vertices; and the vertex bound: max of ``mag ||v_s||_2`` over the candidates
      that are not certainly infeasible (``[K_W v_s]`` misses ``[-1, 1]``), finite only where every
      subset's verified solve succeeded (a vertex of ``P`` solves ``K_S v = s`` for a nonsingular
      ``S``).

    Lower bound: :func:`_point_lower` (feasible float points at every pose of the box) and, for
    f = 2, the candidates scaled back into ``P`` as in the planar case.
    """
    Ss, Ws = _subsets_general(kin.m, kin.n)
    comps = list(_components(index, kin))
    V = _InverseVertices(kin, lo, hi, Klo, Khi, Ss, Kmlo, Kmhi)
    from intervalcdpr._rounding import up

    U = V.component_bounds()[..., comps].min(axis=1)                              # (N, ncomp)
    if norm == "inf" or len(comps) == 1:
        upper = U.max(axis=1)
    else:
        upper = up(np.sqrt(_upsum([_upmul(U[:, k], U[:, k]) for k in range(len(comps))])))
    signs = _signs(kin.n)
    vlo, vhi = V.vertices(signs)                                                    # (N, nS, ns, n)
    ok = np.broadcast_to(V.ok[..., None], vlo.shape[:3])
    qlo, qhi = _quantity(vlo, vhi, ok, index, norm, kin)                            # (N, nS, ns)
    lower = point_lower
    if Ws is None:
        upper = np.minimum(upper, qhi.max(axis=(1, 2)))
        lower = np.maximum(lower, qlo.max(axis=(1, 2)))
    else:
        upper = np.minimum(upper, qhi.max(axis=2).min(axis=1))
        tlo, thi = V.row_products(kin, Klo, Khi, Kmlo, Kmhi, Ws, signs)             # (N, nS, ns, r)
        certainly_not = ok & ((tlo > 1.0) | (thi < -1.0)).any(axis=-1)
        upper = np.minimum(upper, np.where(certainly_not, -_INF, qhi).max(axis=(1, 2)))
        scale = np.maximum(1.0, mag(tlo, thi).max(axis=-1))
        lower = np.maximum(lower, np.where(ok, div(qlo, qlo, scale, scale)[0], 0.0).max(axis=(1, 2)))
    upper = np.where(upper < lower, _INF, upper)  # impossible; stay conservative
    return lower, upper


def sensitivity_bounds(kin, lo, hi, index: str = "point", norm: str = "inf"):
    """Certified ``(lower, upper)`` of the index over each box: ``lower <= sigma(p) <= upper`` for all p in the box.

    ``kin``: :class:`PlanarKinematics` (``lo, hi``: ``(N, 2)`` position boxes) or
    :class:`SpatialKinematics` (``(N, 3)``; with an orientation box the bounds hold for every
    orientation of it too). ``upper`` is ``inf`` where the box may contain a singular pose (or a
    verified solve failed).
    """
    _validate_index(index, norm)
    lo = np.atleast_2d(np.asarray(lo, dtype=np.float64))
    hi = np.atleast_2d(np.asarray(hi, dtype=np.float64))
    if kin.n != 3 and len(lo) > _CHUNK6:
        parts = [sensitivity_bounds(kin, lo[i:i + _CHUNK6], hi[i:i + _CHUNK6], index, norm)
                 for i in range(0, len(lo), _CHUNK6)]
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
    Klo, Khi = kin.jacobian(lo, hi)
    pm = 0.5 * lo + 0.5 * hi
    Kmlo, Kmhi = kin.jacobian(pm, pm)     # enclosure of K at the box centre
    with np.errstate(all="ignore"):
        point_lower = _point_lower(Klo, Khi, index, norm, kin)
        if kin.n != 3:
            return _spatial_bounds(kin, lo, hi, Klo, Khi, Kmlo, Kmhi, index, norm, point_lower)
        Ss, ws = _subsets(kin.m)
        V = _Vertices(kin, lo, hi, Klo, Khi, Ss, Kmlo, Kmhi)
        ok = V.ok
        qlo, qhi = _quantity(V.lo, V.hi, ok, index, norm, kin)                   # (N, nS, ns)
        if kin.m == kin.n:
            upper = qhi.max(axis=(1, 2))
            lower = np.maximum(qlo.max(axis=(1, 2)), point_lower)
            return lower, upper
        tlo, thi = V.row_product(kin, Klo, Khi, Kmlo, Kmhi, ws)
        tlo, thi = tlo[..., None], thi[..., None]                                 # one left-out row
        certainly_not = ok & ((tlo > 1.0) | (thi < -1.0)).any(axis=-1)
        upper = np.where(certainly_not, -_INF, qhi).max(axis=(1, 2))
        # P is inside the parallelotope {|K_S x|_inf <= 1} of every subset S: the max over the
        # vertices of a subset is an upper bound too (finite where that subset's solves are ok,
        # useful where another subset is singular in the box)
        upper = np.minimum(upper, qhi.max(axis=2).min(axis=1))
        # v / max(1, |K_W v|_inf) is in P (P is convex, symmetric, K_S v = s): a certain vertex
        # (mag <= 1) gives mig(g_v); any other ok candidate a scaled-down, still sound, bound.
        scale = np.maximum(1.0, mag(tlo, thi).max(axis=-1))
        lower = np.where(ok, div(qlo, qlo, scale, scale)[0], 0.0).max(axis=(1, 2))
        lower = np.maximum(lower, point_lower)
        upper = np.where(upper < lower, _INF, upper)  # no candidate left: impossible, stay conservative
        return lower, upper


def float_sensitivity(kin: PlanarKinematics, poses, index: str = "point", norm: str = "inf",
                      phi_rad=None, tol: float = 1e-9) -> np.ndarray:
    """Float sigma at poses ``(N, 2)`` by plain vertex enumeration with numpy (independent check)."""
    K = kin.jacobian_float(poses, phi_rad)
    N, m = K.shape[0], K.shape[1]
    best = np.zeros(N)
    signs = np.array(list(itertools.product((1.0, -1.0), repeat=3)))
    for S in itertools.combinations(range(m), 3):
        KS = K[:, S, :]
        with np.errstate(all="ignore"):
            V = np.linalg.solve(KS[:, None], np.broadcast_to(signs, (N, 8, 3))[..., None])[..., 0]  # (N, 8, 3)
        feas = np.ones(V.shape[:2], dtype=bool)
        for w in set(range(m)) - set(S):
            feas &= np.abs(np.einsum("nj,nvj->nv", K[:, w, :], V)) <= 1 + tol
        if index == "rotation":
            q = np.abs(V[..., 2])
        elif norm == "inf":
            q = np.max(np.abs(V[..., :2]), axis=-1)
        else:
            q = np.hypot(V[..., 0], V[..., 1])
        best = np.maximum(best, np.where(feas, q, 0.0).max(axis=1))
    return best


# ----------------------------------------------------------------------------
# controllable workspace
# ----------------------------------------------------------------------------

def signed_minors(kin: PlanarKinematics, lo, hi):
    """Enclosures of ``(-1)^k det A^(k)``, ``k = 1..4``, over boxes: pair of ``(N, 4)`` arrays.

    Columns ``[n_i; m_i]``; ``det[w_a w_b w_c] = m_a (n_b x n_c) - m_b (n_a x n_c) + m_c (n_a x n_b)``
    and ``n_i x n_j = n_i x (e_j - e_i)`` is affine in ``x, y`` with one occurrence each.
    """
    if kin.m != 4:
        raise ValueError(f"controllable workspace needs n + 1 = 4 cables, {kin.robot_name} has {kin.m}")
    lo = np.atleast_2d(np.asarray(lo, dtype=np.float64))
    hi = np.atleast_2d(np.asarray(hi, dtype=np.float64))
    nx, ny, mm = kin.columns(lo, hi)

    def cross(i, j):  # n_i x n_j over the boxes
        dx = sub(kin.ex[0][j], kin.ex[1][j], kin.ex[0][i], kin.ex[1][i])
        dy = sub(kin.ey[0][j], kin.ey[1][j], kin.ey[0][i], kin.ey[1][i])
        return sub(*mul(nx[0][:, i], nx[1][:, i], *dy), *mul(ny[0][:, i], ny[1][:, i], *dx))

    def col(v, i):
        return v[0][:, i], v[1][:, i]

    out_lo, out_hi = [], []
    for k in range(4):
        a, b, c = [i for i in range(4) if i != k]
        t1 = mul(*col(mm, a), *cross(b, c))
        t2 = mul(*col(mm, b), *cross(a, c))
        t3 = mul(*col(mm, c), *cross(a, b))
        dlo, dhi = add(*sub(*t1, *t2), *t3)
        if k % 2 == 1:   # (-1)^k with k counted from 0 (the common sign is irrelevant)
            dlo, dhi = neg(dlo, dhi)
        out_lo.append(dlo)
        out_hi.append(dhi)
    return np.stack(out_lo, axis=1), np.stack(out_hi, axis=1)


def controllable_verdict(kin: PlanarKinematics, lo, hi) -> np.ndarray:
    """PavingVerdict per box for wrench closure (signed-minor test)."""
    dlo, dhi = signed_minors(kin, lo, hi)
    pos, negv = dlo > 0, dhi < 0
    inner = pos.all(axis=1) | negv.all(axis=1)
    outer = pos.any(axis=1) & negv.any(axis=1)
    v = np.full(len(dlo), PavingVerdict.UNKNOWN, dtype=np.int8)
    v[outer] = PavingVerdict.OUTER
    v[inner] = PavingVerdict.INNER
    return v


def float_controllable(kin: PlanarKinematics, poses, phi_rad=None) -> np.ndarray:
    """Float signed-minor wrench-closure test at poses ``(N, 2)`` (non-unit columns)."""
    A = np.swapaxes(kin.jacobian_float(poses, phi_rad), 1, 2)   # (N, 3, 4)
    D = np.stack([(-1) ** k * np.linalg.det(np.delete(A, k, axis=2)) for k in range(4)], axis=1)
    return (D > 0).all(axis=1) | (D < 0).all(axis=1)


# ----------------------------------------------------------------------------
# classifiers for the Paver
# ----------------------------------------------------------------------------

class SensitivityClassifier:
    """IN if ``upper <= sigma_d``, OUT if ``lower > sigma_d``; with ``controllable`` the FKS:
    IN iff both IN, OUT if either OUT."""

    def __init__(self, robot, phi_deg: float, index: str = "point", norm: str = "inf", sigma_d: float = 0.35,
                 unit_legs: bool = False, controllable: bool = False):
        _validate_index(index, norm)
        if not (math.isfinite(sigma_d) and sigma_d > 0):
            raise ValueError(f"sigma_d must be a positive number, got {sigma_d}")
        self.kin = make_kinematics(robot, phi_deg, unit_legs)
        if controllable and self.kin.n != 3:
            raise ValueError(f"controllable workspace: only planar robots are supported ({robot.name} is spatial)")
        if controllable and self.kin.m != 4:
            raise ValueError(f"controllable workspace needs n + 1 = 4 cables, {robot.name} has {robot.m}")
        self.index, self.norm, self.sigma_d = index, norm, float(sigma_d)
        self.controllable = bool(controllable)

    def bounds(self, lo, hi):
        return sensitivity_bounds(self.kin, lo, hi, self.index, self.norm)

    def _sigma_verdict(self, lo, hi) -> np.ndarray:
        lower, upper = self.bounds(lo, hi)
        v = np.full(len(lower), PavingVerdict.UNKNOWN, dtype=np.int8)
        v[upper <= self.sigma_d] = PavingVerdict.INNER
        v[lower > self.sigma_d] = PavingVerdict.OUTER
        return v

    def classify(self, lo, hi) -> np.ndarray:
        lo, hi = np.atleast_2d(lo), np.atleast_2d(hi)
        if not self.controllable:
            return self._sigma_verdict(lo, hi)
        c = controllable_verdict(self.kin, lo, hi)
        v = np.full(len(lo), PavingVerdict.OUTER, dtype=np.int8)
        todo = np.flatnonzero(c != PavingVerdict.OUTER)      # OUT if either is OUT: skip the sensitivity
        if todo.size:
            sv = self._sigma_verdict(lo[todo], hi[todo])
            ct = c[todo]
            v[todo] = np.where((sv == PavingVerdict.INNER) & (ct == PavingVerdict.INNER), PavingVerdict.INNER,
                               np.where(sv == PavingVerdict.OUTER, PavingVerdict.OUTER, PavingVerdict.UNKNOWN))
        return v

    def describe(self) -> dict:
        if self.kin.n != 3:
            return {"robot": self.kin.robot_name, "orientation_deg": self.kin.phi_deg,
                    "orientation_convention": "R = Rz(rz) Ry(ry) Rx(rx), degrees (intervals: orientation box)",
                    "index": self.index, "norm": self.norm, "sigma_d": self.sigma_d, "unit_legs": self.kin.unit_legs,
                    "controllable": self.controllable}
        return {"robot": self.kin.robot_name, "phi_deg": self.kin.phi_deg, "index": self.index, "norm": self.norm,
                "sigma_d": self.sigma_d, "unit_legs": self.kin.unit_legs, "controllable": self.controllable}


class ControllableClassifier:
    """The controllable (wrench-closure) workspace alone."""

    def __init__(self, robot, phi_deg: float):
        self.kin = PlanarKinematics(robot, phi_deg, False)
        if self.kin.m != 4:
            raise ValueError(f"controllable workspace needs n + 1 = 4 cables, {robot.name} has {robot.m}")

    def classify(self, lo, hi) -> np.ndarray:
        return controllable_verdict(self.kin, lo, hi)


# ----------------------------------------------------------------------------
# geometry helpers
# ----------------------------------------------------------------------------

def singularity_circle_radius(robot, phi_deg: float) -> float | None:
    """Radius of the singularity circle of a symmetric 3-RPR (base and platform equilateral,
    same angular placement): ``sqrt(Ra^2 + Rb^2 - 2 Ra Rb cos phi)``; None for other robots."""
    if robot.m != 3 or robot.dof != 3:
        return None
    a, b = robot.base_points(), robot.platform_points()
    ra, rb = np.hypot(*a.T), np.hypot(*b.T)
    if np.ptp(ra) > 1e-12 * ra.max() or np.ptp(rb) > 1e-12 * rb.max() or ra.min() == 0 or rb.min() == 0:
        return None
    ta, tb = np.arctan2(a[:, 1], a[:, 0]), np.arctan2(b[:, 1], b[:, 0])
    if np.any(np.abs(np.angle(np.exp(1j * (ta - tb)))) > 1e-9):
        return None
    d = np.sort(np.mod(ta - ta[0], 2 * np.pi))
    if np.any(np.abs(np.diff(np.append(d, 2 * np.pi)) - 2 * np.pi / 3) > 1e-9):
        return None
    Ra, Rb = float(ra[0]), float(rb[0])
    return math.sqrt(Ra * Ra + Rb * Rb - 2 * Ra * Rb * math.cos(math.radians(phi_deg)))


def default_domain(robot, phi_deg) -> tuple[np.ndarray, np.ndarray]:
    """Planar: square centred at the centroid of the base anchors, reaching 10 % beyond the farthest of
    the base anchors and of the positions where a leg has zero length (``A_i - R(phi) b_i``; for the
    symmetric 3-RPR these lie on the singularity circle, which the square then contains).
    Spatial: the bounding box of the base anchors (as :func:`certify.wfw.default_domain`)."""
    a, b = robot.base_points(), robot.platform_points()
    if robot.dof == 6:
        return a.min(axis=0), a.max(axis=0)
    c, s = math.cos(math.radians(phi_deg)), math.sin(math.radians(phi_deg))
    z = a - np.stack([c * b[:, 0] - s * b[:, 1], s * b[:, 0] + c * b[:, 1]], axis=1)
    centre = a.mean(axis=0)
    half = 1.1 * max(float(np.max(np.hypot(*(np.concatenate([a, z]) - centre).T))), 1e-3)
    return centre - half, centre + half


# ----------------------------------------------------------------------------
# maps
# ----------------------------------------------------------------------------

@dataclass
class SensitivityMap:
    """A paving plus per-box certified bounds ``[lower, upper]`` of the index on each of its boxes."""

    paving: object
    classifier: SensitivityClassifier
    domain: tuple
    bounds: dict = field(default_factory=dict)   # kind -> (lower, upper)
    elapsed: float = 0.0
    eps: float | None = None
    extra: dict = field(default_factory=dict)    # merged into the JSON sidecar

    def index_enclosure(self) -> tuple[float, float]:
        """Certified enclosure of ``max sigma`` over the domain from the paving's boxes (complete runs only)."""
        lows = [b[0] for b in self.bounds.values() if len(b[0])]
        ups = [b[1] for b in self.bounds.values() if len(b[1])]
        if not lows or not self.paving.complete:
            return 0.0, _INF
        return float(max(l.max() for l in lows)), float(max(u.max() for u in ups))

    def sidecar(self) -> dict:
        lo, hi = self.domain
        l, u = self.index_enclosure()
        return {"analysis": "fks" if self.classifier.controllable else "kinematic-sensitivity",
                **self.classifier.describe(), "domain_lo": list(map(float, lo)), "domain_hi": list(map(float, hi)),
                "eps": self.eps, "elapsed_s": self.elapsed,
                "sigma_max_over_domain": [l, u],
                "verdicts": {"inner": "every pose satisfies the criterion (sigma <= sigma_d [and controllable])",
                             "outer": "no pose satisfies it", "boundary": "undecided at eps"},
                **self.extra}

    def save(self, path: str) -> None:
        """NPZ with the workspace paving's keys plus ``{inner,outer,boundary}_sigma_{lower,upper}``; JSON sidecar."""
        import json
        import os

        from intervalcdpr.paver import _json_default, atomic_write_npz, atomic_write_text

        arrays = self.paving.arrays()
        for kind, (l, u) in self.bounds.items():
            arrays[f"{kind}_sigma_lower"] = l
            arrays[f"{kind}_sigma_upper"] = u
        meta = self.sidecar()
        meta.update(self.paving.summary())
        atomic_write_npz(path, arrays)
        atomic_write_text(os.path.splitext(path)[0] + ".json", json.dumps(meta, indent=2, default=_json_default))


def sensitivity_map(robot, phi_deg: float, index: str = "point", norm: str = "inf", sigma_d: float = 0.35,
                    domain=None, eps: float = 0.05, unit_legs: bool = False, controllable: bool = False,
                    backend: str = "serial", n_jobs: int = 2, scheduler=None, time_limit=None,
                    progress=None) -> SensitivityMap:
    """Pave ``domain`` (``(lo, hi)`` of the positions; default :func:`default_domain`) into boxes proven
    ``sigma <= sigma_d`` (inner), proven ``sigma > sigma_d`` (outer) and boundary boxes, with per-box bounds."""
    from intervalcdpr.parallel import PaveJob, fingerprint_of, run
    from intervalcdpr.paver import Paver

    clf = SensitivityClassifier(robot, phi_deg, index, norm, sigma_d, unit_legs, controllable)
    if domain is None:
        domain = default_domain(robot, phi_deg)
    lo, hi = (np.asarray(d, dtype=np.float64).reshape(clf.kin.npos) for d in domain)
    t0 = time.perf_counter()
    fp = fingerprint_of("sensitivity", clf.describe(), robot.base_points().tolist(), robot.platform_points().tolist())
    paving = run(PaveJob(Paver(clf, eps), fp), lo, hi, backend=backend, n_jobs=n_jobs, scheduler=scheduler,
                 time_limit=time_limit, progress=progress)
    bounds = {}
    for kind in ("inner", "outer", "boundary"):
        blo, bhi = getattr(paving, f"{kind}_lo"), getattr(paving, f"{kind}_hi")
        bounds[kind] = clf.bounds(blo, bhi) if len(blo) else (np.empty(0), np.empty(0))
    return SensitivityMap(paving, clf, (lo, hi), bounds, time.perf_counter() - t0, eps)


# ----------------------------------------------------------------------------
# design index
# ----------------------------------------------------------------------------

@dataclass
class DesignIndex:
    """Certified enclosure of ``sigma* = max over the domain of sigma``: ``lower <= sigma* <= upper``.

    ``upper`` is the smallest sigma_d this run proves sufficient (every box of
    the final cover has ``upper bound <= upper``, so the map with ``sigma_d =
    upper`` is all inner); no ``sigma_d < lower`` can cover the domain (a box
    with ``lower bound = lower`` has ``sigma >= lower`` at all its points).
    """

    lower: float
    upper: float
    argmax_lo: np.ndarray
    argmax_hi: np.ndarray
    boxes: int
    complete: bool


def design_index(robot, phi_deg: float, index: str = "point", norm: str = "inf", domain=None,
                 unit_legs: bool = False, eps: float = 1e-3, rtol: float = 1e-3,
                 max_boxes: int = 200_000) -> DesignIndex:
    """Interval branch-and-bound maximization of sigma over ``domain``.

    Keeps ``L`` = best certified lower bound; boxes with ``upper <= L`` are
    dropped (they cannot raise the maximum above ``L``); the others are
    bisected until ``upper - L <= rtol * L`` or their width is ``<= eps``.
    The answer ``[L, max(L, max upper of the kept boxes)]`` is certified.
    """
    kin = make_kinematics(robot, phi_deg, unit_legs)
    if domain is None:
        domain = default_domain(robot, phi_deg)
    lo, hi = (np.asarray(d, dtype=np.float64).reshape(1, kin.npos) for d in domain)
    L = 0.0
    done_upper = -_INF
    best = (lo[0], hi[0])
    boxes = 0
    complete = True
    while len(lo):
        if boxes >= max_boxes:
            complete = False
            break
        low, up = sensitivity_bounds(kin, lo, hi, index, norm)
        boxes += len(lo)
        i = int(np.argmax(low))
        if low[i] > L:
            L = float(low[i])
            best = (lo[i].copy(), hi[i].copy())
        keep = up > L * (1 + rtol)
        small = np.all(hi - lo <= eps, axis=1)
        stop = keep & small
        if stop.any():
            done_upper = max(done_upper, float(up[stop].max()))
        split = keep & ~small
        if (~keep).any():   # dropped: sigma <= up on them
            done_upper = max(done_upper, float(up[~keep].max()))
        lo, hi = lo[split], hi[split]
        if len(lo):
            w = hi - lo
            k = np.argmax(w, axis=1)
            m = 0.5 * (lo[np.arange(len(lo)), k] + hi[np.arange(len(lo)), k])
            lo2, hi2 = lo.copy(), hi.copy()
            hi[np.arange(len(lo)), k] = m
            lo2[np.arange(len(lo2)), k] = m
            lo, hi = np.concatenate([lo, lo2]), np.concatenate([hi, hi2])
    U = _INF if not complete else max(L, done_upper)
    return DesignIndex(L, U, best[0], best[1], boxes, complete)


# ----------------------------------------------------------------------------
# plotting
# ----------------------------------------------------------------------------

def plot_map(result: SensitivityMap, path: str, robot=None, title: str | None = None) -> None:
    """Paper-style picture: green inner, red outer, blue boundary, dashed singularity circle where known."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection
    from matplotlib.patches import Circle

    pv = result.paving
    fig, ax = plt.subplots(figsize=(6, 6))
    for kind, color in (("outer", "#d62728"), ("inner", "#2ca02c"), ("boundary", "#1f77b4")):
        blo, bhi = getattr(pv, f"{kind}_lo"), getattr(pv, f"{kind}_hi")
        if len(blo):
            verts = np.stack([np.stack([blo[:, 0], blo[:, 1]], 1), np.stack([bhi[:, 0], blo[:, 1]], 1),
                              np.stack([bhi[:, 0], bhi[:, 1]], 1), np.stack([blo[:, 0], bhi[:, 1]], 1)], axis=1)
            ax.add_collection(PolyCollection(verts, facecolors=color, edgecolors="k", linewidths=0.1, label=kind))
    clf = result.classifier
    if robot is not None:
        r = singularity_circle_radius(robot, clf.kin.phi_deg)
        if r is not None:
            ax.add_patch(Circle((0, 0), r, fill=False, ls="--", color="k", lw=1.2,
                                label=f"singularity circle r = {r:.4f}"))
        ax.plot(clf.kin.base[:, 0], clf.kin.base[:, 1], "k^", ms=6, label="base anchors")
    lo, hi = result.domain
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    d = clf.describe()
    name = {"point": "point-displacement", "rotation": "rotational"}[d["index"]]
    ax.set_title(title or f"{d['robot']}: {'FKS, ' if d['controllable'] else ''}{name} sensitivity, "
                          f"c = inf, f = {d['norm']}, sigma_d = {d['sigma_d']:g}, phi = {d['phi_deg']:g} deg",
                 fontsize=8)
    ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)


# ----------------------------------------------------------------------------
# CLI
# ----------------------------------------------------------------------------

_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_DOMAIN_RE = re.compile(rf"^\s*x\s*=\s*\[\s*({_NUM})\s*,\s*({_NUM})\s*\]\s*,\s*y\s*=\s*\[\s*({_NUM})\s*,\s*({_NUM})\s*\]\s*$")


def parse_domain(text: str):
    """``x=[a,b],y=[c,d]`` -> ``(lo, hi)``; raises UsageError naming --domain."""
    from intervalcdpr.cli import UsageError

    m = _DOMAIN_RE.match(text)
    if not m:
        raise UsageError(f"--domain: expected x=[a,b],y=[c,d], got {text!r}")
    a, b, c, d = (float(v) for v in m.groups())
    if not all(math.isfinite(v) for v in (a, b, c, d)) or not (a < b and c < d):
        raise UsageError(f"--domain: need finite a < b and c < d, got {text!r}")
    return np.array([a, c]), np.array([b, d])


def add_parser(subparsers):
    """Register ``intervalcdpr sensitivity`` on an argparse subparsers object; returns the subparser."""
    s = subparsers.add_parser(
        "sensitivity", help="certified kinematic-sensitivity map / FKS of a planar robot (c = inf)",
        description="Pave the positions (x, y) at fixed orientation into boxes proven sigma <= sigma_d (inner), "
                    "proven sigma > sigma_d (outer) and boundary boxes. Jacobian rows use non-normalized leg "
                    "vectors unless --unit-legs.",
        epilog="Example: intervalcdpr sensitivity khalilpour2012-3rpr --index point --norm inf --sigma-d 0.35 "
               "--orientation 45 --domain x=[-1.25,1.25],y=[-1.25,1.25] --plot map.png")
    s.add_argument("robot", help="built-in name or robot file (.toml/.json), planar, 3 or 4 legs")
    s.add_argument("--index", default="point", choices=list(INDICES), help="point displacement (default) or rotation")
    s.add_argument("--norm", default="inf", choices=list(NORMS), help="objective norm f (default inf)")
    s.add_argument("--sigma-d", type=float, required=True, metavar="S", help="desired sensitivity bound")
    s.add_argument("--orientation", type=float, required=True, metavar="PHI_DEG", help="platform angle phi in degrees")
    s.add_argument("--controllable", action="store_true", help="FKS: also require wrench closure (4 cables)")
    s.add_argument("--unit-legs", action="store_true", help="normalize the leg vectors (sigma_p >= 1 then)")
    s.add_argument("--domain", metavar="x=[a,b],y=[c,d]", help="positions to pave (default: around the anchors)")
    s.add_argument("--eps", type=float, default=0.05, metavar="E", help="no bisection below this width (default 0.05)")
    s.add_argument("--design-index", action="store_true",
                   help="also enclose the smallest sigma_d that covers the whole domain (max of sigma over it)")
    s.add_argument("--jobs", type=int, default=2, metavar="N", help="worker processes (default 2)")
    s.add_argument("--backend", default="serial", choices=["serial", "loky", "dask"],
                   help="serial (default), loky (joblib processes) or dask (with --scheduler)")
    s.add_argument("--scheduler", metavar="ADDR", help="Dask scheduler address")
    s.add_argument("--out", metavar="MAP.npz", help="paving + per-box bounds (NPZ) and a JSON sidecar")
    s.add_argument("--plot", metavar="OUT.png")
    s.add_argument("--time-limit", type=float, metavar="S", help="stop after S seconds (result: complete false)")
    s.add_argument("--quiet", action="store_true", help="no summary, no progress bar")
    s.set_defaults(func=cmd_sensitivity)
    return s


def cmd_sensitivity(args) -> int:
    from intervalcdpr.cli import ProgressBar, UsageError
    from intervalcdpr.robot import load_robot

    if not (math.isfinite(args.sigma_d) and args.sigma_d > 0):
        raise UsageError(f"--sigma-d: must be a positive number, got {args.sigma_d}")
    if not math.isfinite(args.orientation):
        raise UsageError(f"--orientation: must be a finite angle in degrees, got {args.orientation}")
    if not (math.isfinite(args.eps) and args.eps > 0):
        raise UsageError(f"--eps: must be positive, got {args.eps}")
    if args.jobs is not None and args.jobs < 1:
        raise UsageError("--jobs: must be at least 1")
    if args.time_limit is not None and not (args.time_limit > 0):
        raise UsageError("--time-limit: must be positive")
    if args.backend == "dask" and not args.scheduler:
        raise UsageError("--backend dask: give the cluster with --scheduler ADDR")
    robot = load_robot(args.robot)
    if robot.dof != 3:
        raise UsageError(f"robot: {robot.name} is not a planar 3-DOF robot (dof {robot.dof})")
    if robot.m not in (3, 4):
        raise UsageError(f"robot: {robot.name} has {robot.m} legs; 3 or 4 are supported")
    if args.controllable and robot.m != 4:
        raise UsageError(f"--controllable: needs 4 cables (n + 1), {robot.name} has {robot.m}")
    domain = parse_domain(args.domain) if args.domain else None
    if domain is not None and np.any((domain[1] - domain[0]) / args.eps > 1e5):
        raise UsageError(f"--eps: {args.eps} is too small for the domain (more than 1e5 cells per side)")
    bar = ProgressBar("sensitivity", args.quiet)
    res = sensitivity_map(robot, args.orientation, args.index, args.norm, args.sigma_d, domain, args.eps,
                          args.unit_legs, args.controllable, args.backend, args.jobs, args.scheduler,
                          args.time_limit, progress=bar)
    bar.done()
    pv = res.paving
    di = None
    if args.design_index:
        dlo, dhi = res.domain
        di = design_index(robot, args.orientation, args.index, args.norm, (dlo, dhi), args.unit_legs,
                          eps=1e-3 * float(np.max(dhi - dlo)), rtol=1e-4)
        res.extra["design_index"] = {"lower": di.lower, "upper": di.upper, "complete": di.complete,
                                     "boxes": di.boxes, "argmax_lo": di.argmax_lo, "argmax_hi": di.argmax_hi,
                                     "meaning": "lower <= max of sigma over the domain <= upper (sensitivity only)"}
    if not args.quiet:
        c, v = pv.counts(), pv.volumes()
        l, u = res.index_enclosure()
        print(f"{robot.name}: {'FKS ' if args.controllable else ''}{args.index} sensitivity, c = inf, f = {args.norm}, "
              f"sigma_d = {args.sigma_d:g}, phi = {args.orientation:g} deg, legs "
              f"{'unit' if args.unit_legs else 'non-normalized'}")
        print(f"  inner (criterion holds everywhere): {c['inner']} boxes, area {v['inner']:.4f}")
        print(f"  outer (criterion fails everywhere): {c['outer']} boxes, area {v['outer']:.4f}")
        print(f"  boundary (undecided at eps {args.eps:g}): {c['boundary']} boxes, area {v['boundary']:.4f}")
        if c["unexplored"]:
            print(f"  unexplored (budget): {c['unexplored']} boxes, area {v['unexplored']:.4f}")
        print(f"  max sigma over the domain in [{l:.6g}, {u:.6g}] (from this paving)")
        print(f"  complete: {str(pv.complete).lower()}; boxes: {pv.stats.boxes}; time: {res.elapsed:.2f} s")
        if di is not None:
            print(f"  design index (smallest sigma_d covering the domain) in [{di.lower:.6g}, {di.upper:.6g}]"
                  f"{'' if di.complete else ' (budget reached)'}")
    if args.out:
        res.save(args.out)
    if args.plot:
        plot_map(res, args.plot, robot)
    return 0
