"""Kinematics of the sensitivity analysis: the Jacobian rows of a planar n-RPR / cable robot and of a
spatial cable robot at a fixed orientation, as interval functions of the position over box batches
(see :mod:`certify.sensitivity` for the definitions and the conventions).
"""
from __future__ import annotations

import math

import numpy as np
import sympy

from intervalcdpr.rounding import enclose_real
from intervalcdpr.interval import add, div, mul, sqr, sqrt, sub

__all__ = ["PlanarKinematics", "SpatialKinematics", "make_kinematics"]


def _check_planar(robot) -> None:
    if robot.dof != 3 or robot.dim != 2:
        raise ValueError(f"{robot.name}: sensitivity maps need a planar robot with 3 DOF (got dof {robot.dof})")
    if robot.m not in (3, 4):
        raise ValueError(f"{robot.name}: sensitivity maps support 3 or 4 legs/cables (got {robot.m})")


def _angle_enclosure(phi_deg: float):
    """Enclosures of cos and sin of ``phi_deg`` degrees (the decimal value typed, read exactly)."""
    rad = sympy.Rational(repr(float(phi_deg))) * sympy.pi / 180
    return enclose_real(sympy.cos(rad)), enclose_real(sympy.sin(rad))


def _row_derivatives(kin: "PlanarKinematics", rows):
    """Constant derivatives of the (non-unit) rows w.r.t. x and y: pairs of (len(rows), 3) arrays."""
    rows = list(rows)
    one, zero = np.ones(len(rows)), np.zeros(len(rows))
    rxlo, rxhi = kin.rx[0][rows], kin.rx[1][rows]
    rylo, ryhi = kin.ry[0][rows], kin.ry[1][rows]
    dx = (np.stack([one, zero, -ryhi], -1), np.stack([one, zero, -rylo], -1))
    dy = (np.stack([zero, one, rxlo], -1), np.stack([zero, one, rxhi], -1))
    return dx, dy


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
        return list(_row_derivatives(self, rows))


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
