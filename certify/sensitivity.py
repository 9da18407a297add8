"""Certified kinematic-sensitivity maps of planar and spatial robots; controllable workspace and FKS
of planar robots.

Planar robots with 3 DOF, pose ``(x, y, phi)``, studied at a fixed orientation
``phi`` over boxes of positions ``(x, y)``; spatial robots with 6 DOF and at least 6 cables,
at a fixed orientation ``(rx, ry, rz)`` (degrees, ``R = Rz Ry Rx``; or an orientation box) over
boxes of positions ``(x, y, z)`` (:class:`SpatialKinematics`, :func:`_spatial_bounds`; see the
section *Spatial robots* below). See PROBLEMS.md §6.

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

Spatial robots
--------------
Rows ``[n_i, r_i x n_i]`` (``x = [p; omega]``), square (m = 6) or redundant (m > 6) ``K``, unit or
non-normalized legs (non-normalized by default, as for planar robots). Per box and per 6-row
subset ``S`` a verified enclosure of ``K_S^-1`` (a second-order Taylor form about the box centre,
which is exact up to a Neumann remainder because ``K`` is affine in ``p``, with the verified solve
over the box where that form does not apply: :class:`InverseVertices`). Upper bounds by LP
duality, ``max_P |x_j| = min_S ||K_S^-T e_j||_1`` (f = inf) and the same along a cover of the
directions (f = 2); candidate vertices ``K_S^-1 s`` with the rigorous feasibility test of the
redundant case (and a bounding-box exclusion); lower bounds from float points proven feasible at
every pose of the box. Per-box costs (2 cores shared): about 3 ms (f = inf) and 8 ms (f = 2) for
an 8-cable robot (28 subsets), much less with 6 cables. Not for spatial robots: the controllable
workspace (``--controllable``) and the singularity circle.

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
import time
from dataclasses import dataclass, field

import numpy as np
import sympy

from intervalcdpr.rounding import enclose_real
from intervalcdpr.interval import add, div, mag, mig, mul, neg, sqr, sqrt, sub
from intervalcdpr.linalg import solve
from intervalcdpr.rounding import down_finite as _dns, higham_gamma as _gamma, up_finite as _ups, up_nonneg as _upnn
from intervalcdpr.linalg import matmul_midrad as _mr_matmul
from intervalcdpr.paver import PavingVerdict

__all__ = [
    "INDICES", "NORMS", "PlanarKinematics", "SensitivityClassifier", "ControllableClassifier",
    "sensitivity_bounds", "signed_minors", "controllable_verdict", "float_sensitivity", "float_controllable",
    "singularity_circle_radius", "default_domain", "sensitivity_map", "SensitivityMap",
    "design_index", "DesignIndex", "bound_grid", "BOUND_GRID_MAX",
]

INDICES = ("point", "rotation")
NORMS = ("inf", "2")
_INF = np.inf
_TINY = 2.0 ** -1074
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
    msg = ("orientation: a spatial robot takes three angles rx, ry, rz in degrees "
           "(R = Rz(rz) Ry(ry) Rx(rx)), each a float or an interval (lo, hi)")
    try:
        seq = list(orientation)
    except TypeError:
        raise ValueError(msg) from None
    if len(seq) != 3:
        raise ValueError(msg)
    items = []
    for v in seq:   # floats and (lo, hi) pairs may be mixed
        try:
            a = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(msg) from None
        if a.shape == ():
            items.append(float(a))
        elif a.shape == (2,):
            items.append(float(a[0]) if a[0] == a[1] else (float(a[0]), float(a[1])))
        else:
            raise ValueError(msg)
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
        # as a (3, 2) array of degree intervals (a list mixing floats and pairs is ragged for numpy)
        self.Rlo, self.Rhi = rotation_enclosure(
            6, np.array([v if isinstance(v, tuple) else (v, v) for v in self.orientation], dtype=float))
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

    def jacobian(self, lo, hi, unit: bool | None = None):
        """Interval ``K`` over the boxes: ``(Klo, Khi)`` of shape ``(N, m, 6)`` (``unit`` overrides
        ``unit_legs``)."""
        lo = np.atleast_2d(np.asarray(lo, dtype=np.float64))
        hi = np.atleast_2d(np.asarray(hi, dtype=np.float64))
        nn, mom = self.columns(lo, hi)
        cols = nn + mom
        if self.unit_legs if unit is None else unit:
            L = sqrt(*add(*add(*sqr(*nn[0]), *sqr(*nn[1])), *sqr(*nn[2])))
            cols = [div(*c, *L) for c in cols]
        return np.stack([c[0] for c in cols], axis=-1), np.stack([c[1] for c in cols], axis=-1)

    def leg_lengths(self, lo, hi):
        """Enclosures of ``|n_i|`` over the boxes: pair of ``(N, m)`` arrays (each ``p_j`` occurs once
        per square: the exact range up to rounding at a fixed orientation)."""
        lo = np.atleast_2d(np.asarray(lo, dtype=np.float64))
        hi = np.atleast_2d(np.asarray(hi, dtype=np.float64))
        nn, _ = self.columns(lo, hi)
        return sqrt(*add(*add(*sqr(*nn[0]), *sqr(*nn[1])), *sqr(*nn[2])))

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
        tmax = np.maximum(1.0, mag(tlo, thi).max(axis=-1))
    else:
        tmax = np.maximum(1.0, mag_times_point(Klo, Khi, V).max(axis=-1))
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


def mag_times_point(Klo, Khi, V):
    """Upper bound of ``max |K v|`` (per row) over ``K ∈ [K]`` for float vectors ``v``: ``(N, ..., m)``.

    ``[K]`` ``(N, m, n)``, ``V`` ``(N, a, b, n)``. Midpoint-radius: ``|K v| <= |Kc v| + Kr |v|`` with
    ``Kc = mid``, ``Kr >= rad`` (rounded up), and ``|fl(Kc v) - Kc v| <= gamma_n |Kc| |v|``; the
    nonnegative part is bounded as in :func:`_upmatmul`. Non-finite entries give ``inf``."""
    from intervalcdpr.rounding import up

    N, m, n = Klo.shape
    with np.errstate(all="ignore"):
        Kc = 0.5 * Klo + 0.5 * Khi
        Kr = np.maximum(up(Khi - Kc), up(Kc - Klo))
        W = V.reshape(N, -1, n)
        aW = np.abs(W)
        c = np.abs(W @ np.swapaxes(Kc, -1, -2))                                   # (N, ab, m)
        rest = _upmatmul(aW, np.swapaxes(Kr + np.abs(Kc) * _gamma(n + 1), -1, -2))
        out = up(up(c) + rest)
    out = np.where(np.isfinite(out), out, _INF)
    return out.reshape(V.shape[:-1] + (m,))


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




def _mid_rad(lo, hi):
    """Float midpoint and a radius (rounded up) of intervals: ``[lo, hi] ⊆ m ± r``."""
    with np.errstate(all="ignore"):
        m = 0.5 * lo + 0.5 * hi
        return m, np.maximum(_ups(hi - m), _ups(m - lo))


def _upsum(terms):
    """Upper bound of a sum of nonnegative float arrays (each addition rounded up)."""
    acc = terms[0]
    for t in terms[1:]:
        acc = _upnn(acc + t)
    return acc


def _upmul(a, b):
    """Upper bound of ``a * b`` for nonnegative float arrays."""
    return _upnn(a * b)


def _sign_expand(xlo, xhi, signs):
    """Enclosures of ``X s`` for an interval matrix ``X`` ``(..., r, n)`` and the sign vectors
    ``signs`` ``(ns, n)`` (entries +-1): ``(..., ns, r)``.

    ``lo_s = sum_{s_k > 0} lo_k - sum_{s_k < 0} hi_k`` (and ``hi_s`` alike) are evaluated as float
    products with 0/1 matrices (exact products, at most ``n`` rounded additions), so
    ``|fl - exact| <= gamma_n sum_k (|lo_k| + |hi_k|)``; the bound is doubled and the ends rounded
    outward. Non-finite inputs give ``[-inf, inf]``.
    """
    n = xlo.shape[-1]
    P = (signs > 0).T.astype(np.float64)
    Q = (signs < 0).T.astype(np.float64)
    with np.errstate(all="ignore"):
        flo = xlo @ P - xhi @ Q                                                   # (..., r, ns)
        fhi = xhi @ P - xlo @ Q
        A = (np.abs(xlo) + np.abs(xhi)).sum(axis=-1, keepdims=True)
        err = _upnn(_upnn(A) * (2 * _gamma(n + 1))) + _TINY
        lo, hi = _dns(flo - err), _ups(fhi + err)
        bad = ~(np.isfinite(lo) & np.isfinite(hi))
    if bad.any():
        lo, hi = np.where(bad, -_INF, lo), np.where(bad, _INF, hi)
    return np.swapaxes(lo, -1, -2), np.swapaxes(hi, -1, -2)


def _abs_sum_bound(am, ar, bm, br, r, h, axis: int = -1):
    """Upper bound of ``max sum_k |c_k|`` over ``|δ_i| <= h_i`` (summed along ``axis``) where
    ``c_k = a_k + sum_i b_ik δ_i + e_k``, ``a_k ∈ am_k ± ar_k``, ``b_ik ∈ bm[i]_k ± br[i]_k``, ``|e_k| <= r_k``
    (``ar``, ``br``, ``r``, ``h`` nonnegative; lists ``bm``, ``br``, ``h`` over ``i``; all broadcastable).

    Signed linearization: where ``|am_k|`` exceeds the largest possible deviation, ``c_k`` has the
    sign ``s_k`` of ``am_k`` on the whole box and ``|c_k| = s_k c_k``; these entries contribute
    ``|am_k| + ar_k + r_k + sum_i br_ik h_i`` plus their share of the linear term, bounded jointly as
    ``sum_i |sum_k s_k bm_ik| h_i`` (the same ``δ`` for every ``k``: the cancellations are kept); the
    other entries contribute ``|am_k| +`` their deviation. The signed sums are bounded by
    ``|fl(sum)| + gamma_n sum |terms|``."""
    n = am.shape[axis]
    with np.errstate(all="ignore"):
        mb = [_upnn(np.abs(b) + e) for b, e in zip(bm, br)]
        spread = _upsum([ar, np.broadcast_to(r, am.shape)] + [_upmul(mb[i], h[i]) for i in range(len(bm))])
        fixed = np.abs(am) > spread
        sg = np.where(fixed, np.sign(am), 0.0)
        base_fixed = _upsum([np.abs(am), ar, np.broadcast_to(r, am.shape)]
                            + [_upmul(br[i], h[i]) for i in range(len(bm))])
        base = np.where(fixed, base_fixed, _upnn(np.abs(am) + spread))
        total = _upnn(_upnn(base.sum(axis=axis)) * (1 + 2 * _gamma(n)))
        lin = []
        for i in range(len(bm)):
            t = sg * bm[i]
            e = _upnn(_upnn(np.abs(t).sum(axis=axis)) * (2 * _gamma(n)))
            hi_ = np.broadcast_to(h[i], am.shape)
            hi_ = hi_.max(axis=axis) if hi_.ndim else hi_       # h does not depend on k
            lin.append(_upmul(_upnn(np.abs(t.sum(axis=axis)) + e), hi_))
        out = _upsum([total] + lin)
    return np.where(np.isfinite(out), out, _INF)


def _upmatmul(a, b):
    """Upper bound of ``a @ b`` for nonnegative float arrays (``numpy.matmul`` shapes).

    For nonnegative terms ``fl(a b) >= (exact) (1 - gamma_k)``, so ``fl (1 + 2 gamma_k)`` rounded up,
    plus ``k`` subnormal units for underflow, is an upper bound. NaN/inf propagate (callers mask)."""
    k = a.shape[-1]
    with np.errstate(all="ignore"):
        return _upnn(_upnn(_upnn(a @ b) * (1 + 2 * _gamma(k + 2))) + k * _TINY)


class InverseVertices:
    """Verified enclosures of ``K_S^-1`` over boxes for every n-row subset ``S`` (spatial robots), and
    from them the candidate vertices ``v_s = K_S^-1 s`` and the row products ``K_W v_s``.

    * ``[K_S^-1]`` natural: :func:`_solve_multi` with ``[K_S]`` over the box and the identity as
      right-hand side; computed where the Taylor form below fails or is weak (``q > _TAYLOR_Q_SHARP``),
      or everywhere with ``_NATURAL_INVERSE = "always"``; ``ok`` where one of the two is proven.
    * Non-unit rows (``K(p) = K(p_m) + sum_j D_j (p_j - p_mj)`` exactly, ``D_j = dK/dp_j`` constant, in
      ``[D_j]``): with ``A = K_S(p_m)``, ``[M] ⊇ A^-1`` (verified solve at the centre), ``δ_j = p_j - p_mj``,
      ``|δ_j| <= h_j`` and ``E = A^-1 sum_j D_j δ_j``, ``|E| <= Ē = sum_j mag([M][D_j]) h_j``. If
      ``Ē v <= q v`` for a positive float vector ``v`` (a few power iterations) with ``q < 1``, then
      ``rho(|E|) <= rho(Ē) <= q < 1``: every ``K_S(p)`` of the box is nonsingular and (Neumann series)
      ``K_S^-1(p) = A^-1 - sum_j (A^-1 D_j A^-1) δ_j + Rem``, ``|Rem| <= sum_{k>=2} Ē^k |A^-1|
      <= Z + q / (1 - q) v w^T`` with ``Z = Ē^2 mag([M])`` and ``w_b = max_c Z_cb / v_c`` (then
      ``Z_.b <= w_b v`` and ``Ē^k Z_.b <= q^k w_b v``).
      So ``K_S^-1(p) ∈ [M] ± (sum_j mag([G0_j]) h_j + Rem)``, ``[G0_j] = [M][D_j][M]``: a
      second-order (Taylor) form, intersected with the natural one; it also proves the subsets whose
      natural solve failed (``ok``) when ``q < 1``. With an orientation box, ``A``, ``D_j`` depend on
      ``R`` and every bound holds for each ``R`` (the enclosures are over the orientation box).
      Unit legs: ``K_unit = diag(1/|n|) K``, so ``K_S,unit^-1 = K_S^-1 diag(|n_S|)``: the Taylor form
      of the non-unit inverse times the leg lengths over the box (column by column), intersected
      with the natural enclosure (no Taylor form of the vertices and row products then).
    * vertices ``v_s``: ``[K_S^-1] s`` and ``[M] s ± (sum_j |[G0_j] s| h_j + Rem 1)`` (the sign vector
      applied before the magnitude keeps the cancellations), intersected;
    * row products ``K_W v_s``: ``T = [K_W][K_S^-1]`` and, with ``K_W(p) = A_W + sum_j D_Wj δ_j``,
      ``T(p) s = A_W A^-1 s + sum_j (D_Wj A^-1 - A_W A^-1 D_j A^-1) s δ_j - ΔW (sum_l A^-1 D_l A^-1 δ_l) s
      + K_W(p) Rem s``, bounded by ``[A_W][M] s ± (sum_j |[L_j] s| h_j + (sum_j |D_Wj| h_j)(sum_l |[G0_l] s| h_l)
      + mag([K_W]) Rem 1)``, ``[L_j] = [D_Wj][M] - [A_W][G0_j]``.

    All multiplications are on n x n matrices; the ``2^(n-1)`` sign vectors only enter through
    additions (:func:`_sign_expand`) and nonnegative products (:func:`_upmatmul`).
    """

    def __init__(self, kin, lo, hi, Klo, Khi, Ss, Kmlo, Kmhi):
        n, npos = kin.n, kin.npos
        eye = np.eye(n)
        KSlo, KShi = Klo[:, Ss], Khi[:, Ss]                                        # (N, nS, n, n)
        unit = kin.unit_legs
        self.centred = not unit        # Taylor forms of the vertices and row products (non-unit rows)
        # Taylor form of the non-unit inverse (unit legs: then K_unit^-1 = K^-1 diag(|n_S|))
        if unit:
            pm = 0.5 * lo + 0.5 * hi
            Kmlo, Kmhi = kin.jacobian(pm, pm, unit=False)
        mlo, mhi, okm = _solve_multi(Kmlo[:, Ss], Kmhi[:, Ss], eye, eye)
        okm = okm.all(axis=-1)
        m4 = okm[..., None, None]
        Mlo, Mhi = np.where(m4, mlo, 0.0), np.where(m4, mhi, 0.0)
        pm = 0.5 * lo + 0.5 * hi
        h = []
        for j in range(npos):
            dlo, dhi = sub(lo[:, j], hi[:, j], pm[:, j], pm[:, j])
            h.append(np.maximum(-dlo, dhi)[:, None, None, None])                # (N, 1, 1, 1)
        nS = len(Ss)
        self.D = [tuple(d.reshape(1, nS, n, n) for d in pair) for pair in kin.dK(Ss.reshape(-1))]
        MD = [_mr_matmul(Mlo, Mhi, *d) for d in self.D]
        Ebar = _upsum([_upmul(mag(*MD[j]), h[j]) for j in range(npos)])          # (N, nS, n, n)
        from intervalcdpr.rounding import down, up

        with np.errstate(all="ignore"):
            # weighted norm: a positive v (power iteration, any v > 0 is valid) with Ē v <= q v
            Ef = np.where(np.isfinite(Ebar), Ebar, 0.0)
            v = np.ones(Ebar.shape[:-1])
            for _ in range(6):
                v = (Ef @ v[..., None])[..., 0]
                v = v / np.maximum(v.max(axis=-1, keepdims=True), 1e-300) + 1e-6
            Ev = _upmatmul(Ebar, v[..., None])[..., 0]
            q = up(Ev / v).max(axis=-1)
            good = okm & np.isfinite(q) & (q < 1.0)
            Z = _upmatmul(_upmatmul(Ebar, Ebar), mag(Mlo, Mhi))
            # Z_.b <= w_b v, so sum_{k>=1} Ē^k Z_.b <= w_b q / (1 - q) v
            w = up(Z / v[..., None]).max(axis=-2, keepdims=True)                   # (N, nS, 1, n)
            fac = np.where(good, up(q / down(1.0 - q)), 0.0)
            Rem = _upsum([Z, _upmul(_upmul(fac[..., None, None], w), v[..., None])])
            # v = 1 (the inf-norm) is also valid where its q < 1; keep the smaller remainder
            q1 = up(Ebar.sum(axis=-1) * (1 + 2 * _gamma(n))).max(axis=-1)
            g1 = good & (q1 < 1.0)
            fac1 = np.where(g1, up(q1 / down(1.0 - q1)), 0.0)
            Rem1 = _upsum([Z, _upmul(fac1[..., None, None], Z.max(axis=-2, keepdims=True))])
            Rem = np.where(g1[..., None, None], np.minimum(Rem, Rem1), Rem)
            q = np.where(g1, np.minimum(q, q1), q)
        g4 = good[..., None, None]
        G0 = [_mr_matmul(*md, Mlo, Mhi) for md in MD]
        E = _upsum([_upmul(mag(*G0[j]), h[j]) for j in range(npos)] + [Rem])
        clo, chi = sub(Mlo, Mhi, -E, E)                                          # M - [-E, E]
        if unit:   # column b of K_S,unit^-1 is column b of K_S^-1 times |n_{S_b}| (over the box)
            Llo, Lhi = kin.leg_lengths(lo, hi)
            Llo, Lhi = Llo[:, Ss][:, :, None, :], Lhi[:, Ss][:, :, None, :]        # (N, nS, 1, n)
            good = good & (Llo > 0).all(axis=-1)[..., 0]       # no zero-length leg in the box
            g4 = good[..., None, None]
            clo, chi = mul(np.where(g4, clo, 0.0), np.where(g4, chi, 0.0), Llo, Lhi)
        # natural enclosure: the verified solve with [K_S] over the box, for the pairs (box, subset)
        # where the Taylor form did not apply or is weak (q > _TAYLOR_Q_SHARP), or for all of them
        # with _NATURAL_INVERSE = "always"; both enclose K_S^-1 over the box: intersected
        todo = np.ones_like(good) if _NATURAL_INVERSE == "always" else ~good | (q > _TAYLOR_Q_SHARP)
        ilo, ihi = np.full(KSlo.shape, -_INF), np.full(KSlo.shape, _INF)
        ok = np.zeros_like(good)
        if todo.any():
            a, b = np.nonzero(todo)
            slo, shi, oks = _solve_multi(KSlo[a, b], KShi[a, b], eye, eye)
            ilo[a, b], ihi[a, b], ok[a, b] = slo, shi, oks.all(axis=-1)
        ilo = np.where(g4, np.where(ok[..., None, None], np.maximum(ilo, clo), clo), ilo)
        ihi = np.where(g4, np.where(ok[..., None, None], np.minimum(ihi, chi), chi), ihi)
        ok = ok | good
        if unit:
            good = np.zeros_like(good)
        self.good, self.G0, self.h, self.M = good, G0, h, (Mlo, Mhi)
        self.Rem = np.where(g4, Rem, 0.0)                                            # (N, nS, n, n)
        self.Rem1 = _upsum([self.Rem[..., k] for k in range(n)])                      # (N, nS, n): Rem 1
        self.ok = ok
        o4 = ok[..., None, None]
        self.ilo, self.ihi = np.where(o4, ilo, -_INF), np.where(o4, ihi, _INF)

    def component_bounds(self):
        """``U[N, nS, n]``: upper bounds of ``max_s |(K_S^-1 s)_j|`` (row sums of magnitudes) over the
        box; ``inf`` where the subset is not proven nonsingular."""
        m = mag(self.ilo, self.ihi)
        U = _upsum([m[..., k] for k in range(m.shape[-1])])
        if self.centred and self.good.any():   # row j of K^-1 = M - sum_i G0_i δ_i + Rem: signed linearization
            g4 = self.good[..., None, None]
            mm, mr = _mid_rad(np.where(g4, self.M[0], 0.0), np.where(g4, self.M[1], 0.0))
            G = [_mid_rad(np.where(g4, a, 0.0), np.where(g4, b, 0.0)) for a, b in self.G0]
            T = _abs_sum_bound(mm, mr, [x[0] for x in G], [x[1] for x in G], self.Rem, self.h, axis=-1)
            U = np.where(self.good[..., None], np.minimum(U, T), U)
        return np.where(self.ok[..., None], U, _INF)

    def _taylor_radius(self, mats, signs, extra=None):
        """``sum_j |[mats_j] s| h_j (+ extra)`` rounded up: ``(N, nS, ns, r)``."""
        terms = [_upmul(mag(*_sign_expand(*mats[j], signs)), self.h[j]) for j in range(len(mats))]
        return _upsum(terms + ([] if extra is None else [extra]))

    def vertices(self, signs):
        """Enclosures of ``v_s``: ``(N, nS, ns, n)``."""
        fin = self.ok[..., None, None]
        vlo, vhi = _sign_expand(np.where(fin, self.ilo, 0.0), np.where(fin, self.ihi, 0.0), signs)
        if self.centred and self.good.any():
            mlo, mhi = _sign_expand(*self.M, signs)
            E = self._taylor_radius(self.G0, signs, self.Rem1[:, :, None, :])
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
            Aw = (Kmlo[:, Ws], Kmhi[:, Ws])
            t0lo, t0hi = _sign_expand(*_mr_matmul(*Aw, *self.M), signs)
            Dw = [tuple(x.reshape(1, nS, r, n) for x in d) for d in kin.dK(Ws.reshape(-1))]
            L = [sub(*_mr_matmul(*Dw[j], *self.M), *_mr_matmul(*Aw, *self.G0[j])) for j in range(len(Dw))]
            # quadratic term (sum_j |D_Wj| h_j) (sum_l |[G0_l] s| h_l) and K_W(p) Rem 1
            dW = _upsum([_upmul(mag(*Dw[j]), self.h[j]) for j in range(len(Dw))])     # (N, nS, r, n)
            gs = self._taylor_radius(self.G0, signs)                                   # (N, nS, ns, n)
            quad = np.swapaxes(_upmatmul(dW, np.swapaxes(gs, -1, -2)), -1, -2)          # (N, nS, ns, r)
            rem = _upmatmul(mag(*Kw), self.Rem1[..., None])[..., 0][:, :, None, :]     # (N, nS, 1, r)
            E = _upsum([self._taylor_radius(L, signs), quad, np.broadcast_to(rem, quad.shape)])
            clo, chi = sub(t0lo, t0hi, -E, E)
            g = self.good[..., None, None]
            tlo, thi = np.where(g, np.maximum(tlo, clo), tlo), np.where(g, np.minimum(thi, chi), thi)
        return tlo, thi


#: boxes per internal batch of the spatial bounds (memory: ~ nS * 2^(n-1) * n doubles per box and array)
_CHUNK6 = 48


#: enumerate the candidate vertices for f = inf too in the redundant spatial case (only the lower
#: bound can gain, little: kept as a switch for comparisons)
_VERTICES_FOR_INF = False
#: the same for f = 2 (where the support-function bound of :func:`_direction_cover_bound` is the tight one)
_VERTICES_FOR_2 = True

#: the natural verified enclosure of ``K_S^-1`` over a box (:class:`InverseVertices`): "fallback" (only
#: where the Taylor form fails; it rarely adds anything where that one succeeds) or "always"
_NATURAL_INVERSE = "fallback"

#: with "fallback", the natural enclosure is also computed where the Taylor form's contraction
#: factor ``q`` exceeds this (its remainder, ``~ q / (1 - q)``, is then no longer small)
_TAYLOR_Q_SHARP = 0.25


def _spatial_bounds(kin, lo, hi, Klo, Khi, Kmlo, Kmhi, index, norm, point_lower):
    """The bounds of :func:`sensitivity_bounds` for spatial robots (see :class:`InverseVertices`).

    Upper bounds, all sound, the smallest is kept:

    * per component ``j`` of the index (f = inf): ``max_P |x_j| <= min_S max_s |(K_S^-1 s)_j|``
      (``P`` lies in the parallelotope of every subset ``S``). By LP duality this is *equal* to
      ``max_P |x_j|`` at a pose (``max x_j = min ||y||_1`` over ``K^T y = e_j``, attained at a basic
      ``y = K_S^-T e_j`` of a nonsingular subset, and ``||K_S^-T e_j||_1 = max_s (K_S^-1 s)_j``), so it
      is first-order tight over small boxes whatever the degeneracy of ``P`` (symmetric poses)
      and even where some subsets are singular; ``sigma_inf = max_j`` of these. The row sums are
      bounded from the enclosures of ``K_S^-1`` and, where the Taylor form holds, by the signed
      linearization of :func:`_abs_sum_bound`;
    * f = 2 (three components): the support-function bound of :func:`_direction_cover_bound`
      (the same LP duality along the directions of a cover of the sphere, within a factor
      ``1 / cos(alpha) <= 1.0031`` where it matters, else ``1.029``), first-order tight;
    * f = 2: ``sqrt(sum_j U_j^2)`` from those component bounds; the max over every subset's
      parallelotope vertices; and the vertex bound: max of ``mag ||v_s||_2`` over the candidates
      that are not certainly infeasible (``[K_W v_s]`` misses ``[-1, 1]``). Every vertex ``v`` of
      ``P`` at a pose of the box solves ``K_S v = s`` for a nonsingular ``S`` and lies in
      ``B_U = {|x_k| <= U_k, k = 1..n}`` (``U`` the component bounds of all ``n`` coordinates), hence
      also in ``[C s] + [I - C K_S] B_U`` for any float ``C`` (``v = C s + (I - C K_S) v``): the
      candidate enclosures are intersected with both (:func:`_restrict_to_bounding_box`) before
      taking the max, and a candidate whose intersection is empty is no vertex. This removes the
      candidates of nearly singular subsets (huge ``v_s``, wide enclosures) and gives finite
      bounds where a subset is singular in the box.

    Lower bound: :func:`_point_lower` (feasible float points at every pose of the box) and the
    candidates scaled back into ``P`` as in the planar case.

    For f = inf with a redundant ``K`` the candidate enumeration is skipped (``_VERTICES_FOR_INF``):
    the upper bound above is already LP-exact at a pose and the lower bound of the feasible float
    points is first-order tight; the enumeration would cost about twice as much for a few percent.
    """
    Ss, Ws = _subsets_general(kin.m, kin.n)
    comps = list(_components(index, kin))
    V = InverseVertices(kin, lo, hi, Klo, Khi, Ss, Kmlo, Kmhi)
    from intervalcdpr.rounding import up

    Uall = V.component_bounds().min(axis=1)                                         # (N, n)
    U = Uall[:, comps]                                                              # (N, ncomp)
    if norm == "inf" or len(comps) == 1:
        upper = U.max(axis=1)
    else:
        upper = up(np.sqrt(_upsum([_upmul(U[:, k], U[:, k]) for k in range(len(comps))])))
        if len(comps) == 3:
            upper = np.minimum(upper, _direction_cover_bound(V, comps))
    if Ws is not None and not (_VERTICES_FOR_INF if norm == "inf" else _VERTICES_FOR_2):
        # f = inf, redundant K: U is already LP-exact at a pose (see above); the lower bound of the
        # feasible float points (first-order tight) replaces the candidate enumeration
        upper = np.where(upper < point_lower, _INF, upper)
        return point_lower, upper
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
        # candidates restricted to B_U and to [C s] + [I - C K_S] B_U (vertices of P only: not for the
        # parallelotope bounds above nor for the lower bounds below)
        flo, fhi, excl = _restrict_to_bounding_box(Klo[:, Ss], Khi[:, Ss], Uall, signs)
        o4 = ok[..., None]
        rlo, rhi = np.where(o4, np.maximum(vlo, flo), flo), np.where(o4, np.minimum(vhi, fhi), fhi)
        excl = excl | (rlo > rhi).any(axis=-1)
        _, qr = _quantity(rlo, rhi, ~excl, index, norm, kin)
        upper = np.minimum(upper, np.where(certainly_not | excl, -_INF, qr).max(axis=(1, 2)))
        scale = np.maximum(1.0, mag(tlo, thi).max(axis=-1))
        lower = np.maximum(lower, np.where(ok, div(qlo, qlo, scale, scale)[0], 0.0).max(axis=(1, 2)))
    upper = np.where(upper < lower, _INF, upper)  # impossible; stay conservative
    return lower, upper


#: the cover of the directions (:func:`_cover_directions`): ``_COVER_N`` cells per side of each of
#: three cube faces, of which the ``_COVER_REFINE`` with the largest bounds per box are split into
#: ``_COVER_SPLIT^2`` cells (cover factors 1 / cos(alpha): 1.029 for the coarse cells, 1.0031 for the fine)
_COVER_N, _COVER_SPLIT, _COVER_REFINE = 6, 3, 12


def _cover_directions(n: int = _COVER_N, split: int = _COVER_SPLIT):
    """Cells covering the sphere up to sign: coarse centres ``G`` ``(nc, 3)`` (not normalized), for
    each the ``split^2`` centres of its sub-cells ``F`` ``(nc, split^2, 3)``, and ``c_G <= cos(alpha)``,
    ``c_F`` for the coarse and the fine cells: every unit ``y`` has ``+y`` or ``-y`` in a cell, at an
    angle ``alpha`` from the cell's centre.

    ``z = y / ||y||_inf`` lies on a face of the cube ``[-1, 1]^3``, antipodal to one of the faces
    ``z_k = +1``; a cell of side ``d`` of that face has all its points within ``d / sqrt(2)`` of its
    centre ``g``, and ``sin(angle(z, g)) <= |z - g| / |z| <= d / sqrt(2)`` (``|z| >= 1``; the angle
    is acute). A margin covers the float centres."""
    from intervalcdpr.rounding import down

    t = -1.0 + (2.0 * np.arange(n) + 1.0) / n
    a, b = np.meshgrid(t, t, indexing="ij")
    a, b = a.ravel(), b.ravel()
    off = (2.0 * np.arange(split) + 1.0 - split) / (n * split)                    # sub-cell offsets
    oa, ob = np.meshgrid(off, off, indexing="ij")
    oa, ob = oa.ravel(), ob.ravel()
    G, F = [], []
    for k in range(3):   # the face z_k = 1; (a, b) are the other two coordinates, in order
        G.append(np.insert(np.stack([a, b], 1), k, 1.0, axis=1))
        F.append(np.insert(np.stack([a[:, None] + oa[None], b[:, None] + ob[None]], -1), k, 1.0, axis=2))
    G, F = np.concatenate(G), np.concatenate(F)

    def cos_bound(d):
        s = d / math.sqrt(2.0) * (1 + 1e-12) + 1e-15
        return float(down(np.array(math.sqrt(1.0 - s * s) * (1 - 1e-15))))

    return G, F, cos_bound(2.0 / n), cos_bound(2.0 / (n * split))


def _norm_lower(G):
    """Lower bounds of the Euclidean norms of the rows of ``G`` (last axis 3)."""
    lo, _ = sqrt(*add(*add(*sqr(G[..., 0], G[..., 0]), *sqr(G[..., 1], G[..., 1])), *sqr(G[..., 2], G[..., 2])))
    return lo


def _direction_cover_bound(V, comps, keep: int = 3):
    """Upper bound of ``max_P ||x_c||_2`` (three components ``c``) over each box from the support function.

    ``||x_c||_2 <= (g . x_c) / (|g| cos(alpha))`` for the cell (of :func:`_cover_directions`) with
    centre ``g`` that contains ``±x_c`` within ``alpha``, and by LP duality (as for the component
    bounds) ``max_P g . x_c <= ||K_S^-T g||_1 = sum_k |(g^T [K_S^-1]_c)_k|`` for every nonsingular
    subset ``S`` with ``[K_S^-1]`` the enclosures over the box (:func:`_support_bounds`). The result is
    the max over the cells of a cover; per box, the coarse cells with the largest bounds are replaced
    by their sub-cells (any choice of cells that covers the sphere gives a valid bound).
    """
    from intervalcdpr.rounding import down, up

    G, F, cG, cF = _cover_directions()
    N = V.ilo.shape[0]
    with np.errstate(all="ignore"):
        hG = _support_bounds(V, comps, np.broadcast_to(G, (N,) + G.shape), keep)    # (N, nc)
        bG = up(hG / down(_norm_lower(G) * cG))
        r = min(_COVER_REFINE, len(G))
        top = np.argsort(-np.where(np.isfinite(bG), bG, np.inf), axis=1)[:, :r]     # (N, r)
        Fb = F[top].reshape(N, -1, 3)                                               # (N, r split^2, 3)
        hF = _support_bounds(V, comps, Fb, keep)
        bF = up(hF / down(_norm_lower(Fb) * cF))
        rest = np.ones(bG.shape, dtype=bool)
        rest[np.arange(N)[:, None], top] = False
        best = np.maximum(np.where(rest, bG, -_INF).max(axis=1), bF.max(axis=1))
    return np.where(np.isfinite(best), best, _INF)


def _support_bounds(V, comps, G, keep: int = 3):
    """Upper bounds of ``min_S ||K_S^-T (g; 0)||_1`` (``g`` on the components ``c``) over each box, for
    per-box directions ``G`` ``(N, nd, 3)``: ``(N, nd)``.

    * every subset: ``g^T [I]`` by midpoint-radius with float products,
      ``|g^T I| <= |fl(g^T m)| + |g|^T (r + gamma |m|)`` (bounded up);
    * where the Taylor form of :class:`InverseVertices` holds, for the ``keep`` subsets with the
      smallest such bound per (box, direction) (a minimum over fewer subsets is still an upper bound):
      ``g^T K_S^-1(p) ∈ g^T [M] - sum_i (g^T [G0_i]) δ_i ± |g|^T Rem`` through
      :func:`_abs_sum_bound`, which keeps the first-order cancellations.
    """
    N, nS, n, _ = V.ilo.shape
    c = list(comps)
    fin = V.ok[..., None, None]
    Ilo = np.where(fin, V.ilo[:, :, c], 0.0)                                       # (N, nS, 3, n)
    Ihi = np.where(fin, V.ihi[:, :, c], 0.0)
    taylor = V.centred and V.good.any()
    aG = np.abs(G)
    with np.errstate(all="ignore"):
        m, r = _mid_rad(Ilo, Ihi)
        r = _upnn(r + np.abs(m) * _gamma(4))
        mt = np.swapaxes(m, -1, -2).reshape(N, -1, 3)                               # (N, nS n, 3)
        rt = np.swapaxes(r, -1, -2).reshape(N, -1, 3)
        a = np.abs(mt @ np.swapaxes(G, 1, 2))                                        # (N, nS n, nd)
        t = _upnn(a + _upmatmul(rt, np.swapaxes(aG, 1, 2))).reshape(N, nS, n, -1)
        hn = _upnn(_upnn(t.sum(axis=2)) * (1 + 2 * _gamma(n)))                     # (N, nS, nd)
        hn = np.where(V.ok[..., None] & np.isfinite(hn), hn, _INF)
        h = hn.min(axis=1)                                                           # (N, nd)
        if taylor:
            g4 = V.good[..., None, None]
            parts = [_mid_rad(np.where(g4, V.M[0][:, :, c], 0.0), np.where(g4, V.M[1][:, :, c], 0.0))]
            parts += [_mid_rad(np.where(g4, x[:, :, c], 0.0), np.where(g4, y[:, :, c], 0.0)) for x, y in V.G0]
            Rc = np.where(g4, V.Rem[:, :, c], 0.0)
            hs = [x.reshape(N, 1, 1, 1) for x in V.h]
            k = min(keep, nS)
            sel = np.swapaxes(np.argsort(hn, axis=1)[:, :k], 1, 2)                  # (N, nd, k)
            bi = np.arange(N)[:, None, None]

            def gdot(mm, rr):   # g^T X for the picked subsets, as mid ± rad: (N, nd, k, n)
                mm, rr = mm[bi, sel], rr[bi, sel]                                   # (N, nd, k, 3, n)
                am = np.einsum("Ngj,Ngkjn->Ngkn", G, mm)
                e = np.einsum("Ngj,Ngkjn->Ngkn", aG, _upnn(rr + np.abs(mm) * _gamma(4)))
                return am, _upnn(e * (1 + 2 * _gamma(4)))

            (am, ar), *B = [gdot(*pr) for pr in parts]
            rem = gdot(np.zeros_like(Rc), Rc)[1]                                     # |g|^T Rem
            T = _abs_sum_bound(am, ar, [x[0] for x in B], [x[1] for x in B], rem, hs, axis=-1)
            T = np.where(V.good[bi, sel], T, _INF).min(axis=2)
            h = np.minimum(h, T)
    return h


def _restrict_to_bounding_box(KSlo, KShi, U, signs):
    """Enclosures ``[f]`` of ``{v : K v = s, K ∈ [K_S], |v_k| <= U_k}`` for each sign vector ``s`` and
    whether that set is certainly empty: ``(flo, fhi, empty)`` of shapes ``(N, nS, ns, n)``, ``(N, nS, ns)``.

    For any float ``C`` (here ``~ mid([K_S])^-1``) and any solution ``v ∈ B_U`` of ``K v = s``:
    ``v = C s + (I - C K) v ∈ [C s] + [R] B_U`` with ``[R] ⊇ I - C [K_S]``, and ``[R] B_U ⊆
    ±(mag([R]) U)``. No assumption on the regularity of ``[K_S]``. Boxes with a non-finite ``U``
    get no restriction."""
    from intervalcdpr.linalg import inv_mid

    n = KSlo.shape[-1]
    C, _ = inv_mid(KSlo, KShi)
    eye = np.eye(n)
    Rlo, Rhi = sub(eye, eye, *_mr_matmul(C, C, KSlo, KShi))
    fin = np.isfinite(U).all(axis=-1)                                               # (N,)
    Uf = np.where(fin[:, None], U, 0.0)
    RB = _upmatmul(mag(Rlo, Rhi), np.broadcast_to(Uf[:, None, :, None], Rlo.shape[:-1] + (1,)))[..., 0]
    cslo, cshi = _sign_expand(C, C, signs)                                          # (N, nS, ns, n)
    RB = RB[:, :, None, :]
    flo, fhi = add(cslo, cshi, -RB, RB)
    Ub = Uf[:, None, None, :]
    flo, fhi = np.maximum(flo, -Ub), np.minimum(fhi, Ub)
    f4 = fin[:, None, None, None] & np.isfinite(RB)
    flo, fhi = np.where(f4, flo, -_INF), np.where(f4, fhi, _INF)
    empty = (flo > fhi).any(axis=-1)
    return flo, fhi, empty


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

#: at most this many boxes' bounds are kept by a classifier for :meth:`SensitivityClassifier.cached_bounds`
_MEMO_MAX = 400_000


def _box_keys(lo, hi):
    """One bytes key per box (its ``lo`` and ``hi`` floats)."""
    a = np.ascontiguousarray(np.concatenate([np.asarray(lo, np.float64), np.asarray(hi, np.float64)], axis=1))
    return [r.tobytes() for r in a]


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
        """:func:`sensitivity_bounds` of the boxes (certified ``lower <= sigma <= upper`` on each)."""
        return sensitivity_bounds(self.kin, lo, hi, self.index, self.norm)

    def _remember(self, lo, hi, lower, upper) -> None:
        memo = self.__dict__.setdefault("_memo", {})
        if len(memo) + len(lo) <= _MEMO_MAX:
            memo.update(zip(_box_keys(lo, hi), zip(lower.tolist(), upper.tolist())))

    def cached_bounds(self, lo, hi):
        """:meth:`bounds`, reusing the values computed while classifying the same boxes (bitwise equal
        ``lo``, ``hi``) in this process; the others are computed."""
        lo, hi = np.atleast_2d(lo), np.atleast_2d(hi)
        memo = getattr(self, "_memo", {})
        lower, upper = np.empty(len(lo)), np.empty(len(lo))
        miss = []
        for i, k in enumerate(_box_keys(lo, hi)):
            hit = memo.get(k)
            if hit is None:
                miss.append(i)
            else:
                lower[i], upper[i] = hit
        if miss:
            lower[miss], upper[miss] = self.bounds(lo[miss], hi[miss])
        return lower, upper

    def _sigma_verdict(self, lo, hi) -> np.ndarray:
        lower, upper = self.bounds(lo, hi)
        self._remember(lo, hi, lower, upper)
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
                    progress=None, checkpoint: str | None = None, max_boxes: int | None = None) -> SensitivityMap:
    """Pave ``domain`` (``(lo, hi)`` of the positions; default :func:`default_domain`) into boxes proven
    ``sigma <= sigma_d`` (inner), proven ``sigma > sigma_d`` (outer) and boundary boxes, with per-box bounds.

    ``checkpoint``: a directory where finished chunks of the paving are kept
    (:func:`intervalcdpr.parallel.run`); a run stopped by ``time_limit`` or killed, started again with
    the same directory and settings, resumes there and gives the same boxes as an uninterrupted run."""
    from intervalcdpr.parallel import PaveJob, fingerprint_of, run
    from intervalcdpr.paver import Paver

    clf = SensitivityClassifier(robot, phi_deg, index, norm, sigma_d, unit_legs, controllable)
    if domain is None:
        domain = default_domain(robot, phi_deg)
    lo, hi = (np.asarray(d, dtype=np.float64).reshape(clf.kin.npos) for d in domain)
    t0 = time.perf_counter()
    fp = fingerprint_of("sensitivity", clf.describe(), robot.base_points().tolist(), robot.platform_points().tolist())
    paving = run(PaveJob(Paver(clf, eps), fp), lo, hi, backend=backend, n_jobs=n_jobs, scheduler=scheduler,
                 time_limit=time_limit, max_boxes=max_boxes, progress=progress, checkpoint=checkpoint)
    bounds = {}
    for kind in ("inner", "outer", "boundary"):
        blo, bhi = getattr(paving, f"{kind}_lo"), getattr(paving, f"{kind}_hi")
        bounds[kind] = clf.cached_bounds(blo, bhi) if len(blo) else (np.empty(0), np.empty(0))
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


#: most cells of a bound map (memory and time: about 10^5 boxes per second for planar robots)
BOUND_GRID_MAX = 250_000


def bound_grid(kin, domain, cell: float, index: str = "point", norm: str = "inf", slice_z: float | None = None):
    """Certified bounds of sigma on a uniform grid of boxes of side ``cell`` covering ``domain``
    (planar; spatial: the layer of boxes ``z in [slice_z - cell/2, slice_z + cell/2]``).
    Returns ``(lo, hi, lower, upper)`` with ``lower <= sigma <= upper`` on each box."""
    dlo, dhi = np.asarray(domain[0], float), np.asarray(domain[1], float)
    nx, ny = (max(1, int(np.ceil((dhi[k] - dlo[k]) / cell))) for k in (0, 1))
    if nx * ny > BOUND_GRID_MAX:
        raise ValueError(f"bound map: {nx} x {ny} cells is too fine (cell {cell:g}); use a larger cell")
    xs, ys = np.linspace(dlo[0], dhi[0], nx + 1), np.linspace(dlo[1], dhi[1], ny + 1)
    X0, Y0 = np.meshgrid(xs[:-1], ys[:-1], indexing="ij")
    X1, Y1 = np.meshgrid(xs[1:], ys[1:], indexing="ij")
    lo = np.stack([X0.ravel(), Y0.ravel()], 1)
    hi = np.stack([X1.ravel(), Y1.ravel()], 1)
    if len(dlo) == 3:
        zc = 0.5 * (dlo[2] + dhi[2]) if slice_z is None else slice_z
        lo = np.hstack([lo, np.full((len(lo), 1), zc - cell / 2)])
        hi = np.hstack([hi, np.full((len(hi), 1), zc + cell / 2)])
    lower, upper = sensitivity_bounds(kin, lo, hi, index, norm)
    return lo, hi, lower, upper
