"""The instantaneous inverse kinematic model of a CDPR with parabolic cables (Dallej et al. eqs 8-34).

Frames: everything is in the base frame ``b`` of the robot file (z up), which plays the role of
the paper's fixed frame ``F_f`` (a camera's frame is brought to it by the calibrated ``^b T_f``,
docs/control.md). The platform frame ``e`` (the robot file's platform frame, origin ``E``) has
the pose ``(p, R)``; its velocity ``tau_e = (v, omega)`` is that of ``E`` and the angular
velocity, both in ``b``. Cable ``i`` leaves the base at ``A_i``, reaches the platform at
``B_i = p + r_i``, ``r_i = R b_i``; ``u_i`` is the unit chord from ``A_i`` to ``B_i``, ``L_i``
its length. Its vertical plane has the frame ``F_Ai``: ``x`` the horizontal unit ``h_i`` from
``A_i`` toward ``B_i`` (from the measured tangent at ``A_i`` when one is given, eq 1), ``z`` up;
in it ``B_i = (X_i, ., Z_i)``, ``tan(beta0_i) = Z_i / X_i`` (eq 3). ``H_i = ^Ai theta_Bix`` is the
horizontal cable force, ``w_i = rho0 g`` the weight per metre.

The model (PROBLEMS.md §7.5), per cable::

    l_i' = N_i (^Ai B_i', L_i', H_i')                                  (eq 8)
    N_i = (N1, 0, N2, N3, N4) = d l_i / d(X, Y, Z, L, H)                (l of eq 7)
    L_i' = D_Li tau_e,   u_i' = D_ui tau_e                              (eqs 11-12)
    ^Ai B_i' = D_Bi tau_e                                               (eqs 13-17)
    H' = D_s tau_e,  D_s = -D_theta^+ sum_i D_taui                       (eqs 18-34)
    l' = D_a tau_e,  row i of D_a: N_i [D_Bi; D_Li; D_si]               (eq 9-10)

``D_s`` is the paper's statics reduction: the platform stays in equilibrium, the external wrench
about ``E`` is constant in ``b`` (eq 21, "pseudo-static"), and of the ``m - 6`` dimensional set
of horizontal-force rates that keep the equilibrium it takes the one of least 2-norm (the
pseudo-inverse of eq 33). That is the exact first-order model of the quasi-static inverse
kinematics whose tension distribution is *the equilibrium nearest (2-norm in H) to the present
one* (:func:`nearest_equilibrium_forces`), tested by central differences in
tests/test_control.py. ``load="exact"`` adds what eq 21 neglects: a load applied off ``E``
(CoGiRo's centre of mass is 0.26 m above it) has a moment ``(R c) x f`` that turns with the
platform.

Errata of the seed's rendering, found by that test (docs/control.md): in eq 27 and in
``D_ui1`` the factor of ``u_i'`` is ``H / cos(beta0)``, not ``H sin(beta0) / cos(beta0)``;
``D_fi = (H sin(beta0) / X^2) u_i (-Z, 0, X)`` and ``D_ui2 = u_i / cos(beta0)`` with ``u_i`` the
*unit* chord; the unknowns of eqs 26-34 printed ``A_i beta0_i'`` are the rates ``H_i'``.

Without measured tangents the frames ``F_Ai`` are the chords' vertical planes, where
``^Ai B = (|d_xy|, 0, d_z)`` and eqs 13-17 reduce exactly to ``^Ai B' = (h . B', 0, z . B')``; with
tangents, eqs 1 and 13-17 are evaluated as the paper writes them (both routes are tested against
finite differences).

Two evaluations of one formula (:func:`_model`): floats from measured quantities
(:func:`instantaneous_ik`) and an outward-rounded enclosure over a box of poses and horizontal
forces (:func:`instantaneous_ik_enclosure`, the engine's interval kernels through
:class:`intervalcdpr.interval_array.Interval` and the verified solve of
:func:`intervalcdpr.linalg.solve`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from certify.wfw import rotation_enclosure
from intervalcdpr import linalg
from intervalcdpr.cables import GRAVITY, parabolic_chord_tension_bounds, parabolic_length, parabolic_length_enclosure
from intervalcdpr.errors import InputError
from intervalcdpr.interval_array import Interval
from intervalcdpr.robot import Robot
from solvers.ik import distribute_tensions

from .poses import cross, cross_matrix

__all__ = ["CableRobotData", "InstantaneousIK", "LOAD_MODELS", "instantaneous_ik", "instantaneous_ik_enclosure",
           "horizontal_forces_from_tangents", "parabolic_geometry", "parabolic_wrench_matrix",
           "parabolic_lengths", "nearest_equilibrium_forces", "mean_distribution_forces"]

#: how the external wrench varies with the pose: ``"paper"`` constant in the base frame (eq 21),
#: ``"exact"`` a force ``f`` applied at the platform point ``c``, moment ``(R c) x f`` about ``E``
LOAD_MODELS = ("paper", "exact")
_Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class CableRobotData:
    """Float data of a spatial robot for control and simulation (nearest floats of the file).

    ``base`` (m, 3) exit points ``A_i``; ``platform`` (m, 3) anchors ``b_i`` (platform frame);
    ``weight`` (m,) N/m; ``tension_min``, ``tension_max`` (m,) limits of the winch-end tension;
    ``load_force`` (3,) N, base frame; ``load_point`` (3,) platform frame."""

    base: np.ndarray
    platform: np.ndarray
    weight: np.ndarray
    tension_min: np.ndarray
    tension_max: np.ndarray
    load_force: np.ndarray
    load_point: np.ndarray

    @classmethod
    def from_robot(cls, robot: Robot, scale: float = 1.0) -> "CableRobotData":
        """The robot's data; ``scale`` multiplies the base anchors about the base frame's origin
        (the robot scaled up as in Dallej's Table II, platform and cables unchanged)."""
        if robot.dof != 6:
            raise InputError(f"dof: the control model needs a spatial robot, {robot.name} has dof {robot.dof}")
        w = np.array([float(c.mass_per_length or 0) * GRAVITY for c in robot.cables])
        lo = np.array([float(c.tension[0]) if c.tension is not None else 0.0 for c in robot.cables])
        hi = np.array([float(c.tension[1]) if c.tension is not None else np.inf for c in robot.cables])
        return cls(robot.base_points() * float(scale), robot.platform_points(), w, lo, hi,
                   np.array([float(v) for v in robot.force]), np.array([float(v) for v in robot.point]))

    @property
    def m(self) -> int:
        return len(self.base)


@dataclass(frozen=True)
class InstantaneousIK:
    """The matrices of the model at one pose (floats). ``D_a`` (m, 6): ``l' = D_a tau_e``;
    ``N`` (m, 5); ``D_L`` (m, 6); ``D_u`` (m, 3, 6); ``D_B`` (m, 3, 6) (rows ``x, y, z`` of ``F_Ai``;
    ``y`` is 0 up to the measurement's tangent plane error); ``D_s`` (m, 6): ``H' = D_s tau_e``;
    ``lengths`` (m,): eq 7; ``H`` (m,)."""

    D_a: np.ndarray
    N: np.ndarray
    D_L: np.ndarray
    D_u: np.ndarray
    D_B: np.ndarray
    D_s: np.ndarray
    lengths: np.ndarray
    H: np.ndarray


# ----------------------------------------------------------------------------
# one formula, two number types
# ----------------------------------------------------------------------------

class _FloatOps:
    """numpy arrays."""

    @staticmethod
    def stack(items, axis):
        return np.stack(np.broadcast_arrays(*[np.asarray(x, float) for x in items]), axis)

    @staticmethod
    def sqrt(x):
        return np.sqrt(x)

    @staticmethod
    def T(x):
        return np.swapaxes(x, -1, -2)

    @staticmethod
    def sum0(x):
        return x.sum(0)

    @staticmethod
    def solve(A, B):
        return np.linalg.solve(A, B)

    @staticmethod
    def length(X, Z, w, H):
        return parabolic_length(X, Z, w, H)


def _bounds(x):
    if isinstance(x, Interval):
        return x.lo, x.hi
    x = np.asarray(x, float)
    return x, x


class _IntervalOps:
    """:class:`Interval` arrays (outward rounded)."""

    @staticmethod
    def stack(items, axis):
        pairs = [_bounds(x) for x in items]
        shape = np.broadcast_shapes(*[p[0].shape for p in pairs])
        return Interval(np.stack([np.broadcast_to(p[0], shape) for p in pairs], axis),
                        np.stack([np.broadcast_to(p[1], shape) for p in pairs], axis))

    @staticmethod
    def sqrt(x):
        return x.sqrt()

    @staticmethod
    def T(x):
        return Interval(np.swapaxes(x.lo, -1, -2), np.swapaxes(x.hi, -1, -2))

    @staticmethod
    def sum0(x):
        out = x[0]
        for k in range(1, x.shape[0]):
            out = out + x[k]
        return out

    @staticmethod
    def solve(A, B):
        """An enclosure of ``A^-1 B`` for every ``A`` in ``[A]``, ``B`` in ``[B]`` (``A`` square); raises
        ``ArithmeticError`` unless ``[A]`` is proven regular."""
        blo, bhi = np.swapaxes(B.lo, -1, -2), np.swapaxes(B.hi, -1, -2)       # one right-hand side per row
        xlo, xhi, ok = linalg.solve(A.lo[None], A.hi[None], blo, bhi)
        if not np.all(ok):
            raise ArithmeticError("the statics matrix D_theta D_theta^T is not proven regular on this box")
        return Interval(np.swapaxes(xlo, -1, -2), np.swapaxes(xhi, -1, -2))

    @staticmethod
    def length(X, Z, w, H):
        out_lo, out_hi = [], []
        for i in range(X.shape[0]):          # one cable weight per call (m = 8 calls)
            lo, hi = parabolic_length_enclosure((X.lo[i:i + 1], X.hi[i:i + 1]), (Z.lo[i:i + 1], Z.hi[i:i + 1]),
                                                float(w[i]), (H.lo[i:i + 1], H.hi[i:i + 1]))
            out_lo.append(lo[0])
            out_hi.append(hi[0])
        return Interval(np.array(out_lo), np.array(out_hi))


def _cross(ops, v):
    """``[v]x`` for ``v`` of shape (m, 3) (either number type)."""
    z = 0.0 * v[:, 0]
    return ops.stack([ops.stack([z, -v[:, 2], v[:, 1]], -1),
                      ops.stack([v[:, 2], z, -v[:, 0]], -1),
                      ops.stack([-v[:, 1], v[:, 0], z], -1)], -2)


def _model(ops, A, r, p, H, w, horizontal=None, load_moment_rate=None):
    """The matrices of eqs 8-34 for one pose. ``A`` (m, 3) exit points, ``r`` (m, 3) ``R b_i``,
    ``p`` (3,), ``H`` (m,), ``w`` (m,) floats; ``horizontal`` (m, 3): the unit ``x`` axes of the
    ``F_Ai`` (default: from the chords); ``load_moment_rate`` (3, 3): ``G`` with
    ``d/dt (moment of the load about E) = G omega`` (``None``: the paper's constant wrench)."""
    eye = np.eye(3)
    d = (p + r) - A                                       # A_i B_i, base frame
    L = ops.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2])
    u = d / L[:, None]
    if horizontal is None:
        hn = ops.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1])
        hx, hy = d[:, 0] / hn, d[:, 1] / hn
    else:
        hx, hy = horizontal[:, 0], horizontal[:, 1]
    zero = 0.0 * hx
    R_Af = ops.stack([ops.stack([hx, hy, zero], -1), ops.stack([-hy, hx, zero], -1),
                      ops.stack([zero, zero, zero + 1.0], -1)], -2)           # rows: the axes of F_Ai
    rx = _cross(ops, r)
    JB = _hcat(ops, eye + 0.0 * r[:, :, None], -rx)                           # B' = [I, -[r]x] tau
    D_L = (u[:, None, :] @ JB)[:, 0, :]                                          # eq 11
    P = eye - u[:, :, None] * u[:, None, :]
    D_u = (P @ JB) / L[:, None, None]                                            # eq 12
    if horizontal is None:
        # the chord's plane: X = |d_xy|, Y = 0, Z = d_z, so ^Ai B' = (h . B', 0, z . B') exactly: eqs 13-17
        # simplified (they agree to rounding, tested), and much tighter in intervals
        D_B = ops.stack([(R_Af[:, 0:1, :] @ JB)[:, 0, :], 0.0 * D_L, JB[:, 2, :]], -2)
    else:
        nu = u[:, 0] * u[:, 0] + u[:, 1] * u[:, 1]
        D0 = ops.stack([-u[:, 1] / nu, u[:, 0] / nu, zero], -1)                   # eq 13
        D_gamma_row = (D0[:, None, :] @ D_u)[:, 0, :]                               # gamma' (m, 6)
        D_gamma = ops.stack([0.0 * D_gamma_row, 0.0 * D_gamma_row, D_gamma_row], -2)   # Omega_A = z gamma' (eq 14)
        D_B = R_Af @ (_cross(ops, d) @ D_gamma + JB)                              # eqs 15-17
    if horizontal is None:                    # the chord's plane: ^Ai B = (|d_xy|, 0, d_z) exactly
        X, Z = hn, d[:, 2]
    else:
        AB = (R_Af @ d[:, :, None])[:, :, 0]
        X, Z = AB[:, 0], AB[:, 2]
    Lxz = ops.sqrt(X * X + Z * Z)
    cos0, sin0 = X / Lxz, Z / Lxz
    # eqs 25-28: u_i (non-unit) = (H / cos beta0) u, with beta0' from eq 26
    dbeta_row = ops.stack([-Z, zero, X], -1) / (X * X)[:, None]       # beta0' / cos^2(beta0), eq 26
    D_f = ((H * sin0)[:, None, None] * u[:, :, None]) * dbeta_row[:, None, :]     # (m, 3, 3)
    D_u1 = D_f @ D_B + (H / cos0)[:, None, None] * D_u
    D_u2 = u / cos0[:, None]                                                       # (m, 3)
    D_urho = (0.5 * w)[:, None, None] * (_Z[None, :, None] * D_L[:, None, :])      # eq 29
    theta_B = (H / cos0)[:, None] * u + (0.5 * w * L)[:, None] * _Z[None, :]      # eq 6
    D_EB = _hcat(ops, 0.0 * rx, -rx)                                               # eq 23
    D_force = D_urho + D_u1
    D_tau = _vcat(ops, D_force, -(_cross(ops, theta_B) @ D_EB) + rx @ D_force)     # eq 31, (m, 6, 6)
    D_theta_cols = _vcat1(ops, D_u2, (rx @ D_u2[:, :, None])[:, :, 0])            # (m, 6)
    S = ops.sum0(D_tau)                                                            # eq 32
    if load_moment_rate is not None:          # the load's moment turns with the platform: S - [[0, 0], [0, G]]
        G = load_moment_rate
        S = ops.stack([S[k] for k in range(3)]
                      + [ops.stack([S[3 + i, j] for j in range(3)] + [S[3 + i, 3 + j] - G[i, j] for j in range(3)], -1)
                         for i in range(3)], -2)
    D_theta = ops.T(D_theta_cols[None])[0]                                          # (6, m)
    Y = ops.solve(D_theta @ D_theta_cols, S)                                        # (D D^T)^-1 S
    D_s = -(D_theta_cols @ Y)                                                       # eq 33, (m, 6)
    # N_i (eq 8): d l / d(X, Y, Z, L, H) of eq 7
    l = ops.length(X, Z, w, H)
    rr = w * L / H
    t0 = Z / X
    k1, k2 = t0 + 0.5 * rr, t0 - 0.5 * rr
    c12 = ops.sqrt(k1 * k1 + 1.0) + ops.sqrt(k2 * k2 + 1.0)
    dc_r = 2.0 * t0 / c12                                                          # (c1 - c2) / r without cancellation
    N1 = l / X - dc_r * Z / X
    N2 = dc_r
    N3 = (c12 * X - 2.0 * l) / (2.0 * L)
    N4 = (2.0 * l - c12 * X) / (2.0 * H)
    N = ops.stack([N1, zero, N2, N3, N4], -1)
    D_a = (N1[:, None] * D_B[:, 0, :] + N2[:, None] * D_B[:, 2, :] + N3[:, None] * D_L + N4[:, None] * D_s)
    return D_a, N, D_L, D_u, D_B, D_s, l


def _hcat(ops, a, b):
    """``[a, b]`` along the last axis for (m, 3, 3) blocks."""
    return ops.stack([a[:, :, 0], a[:, :, 1], a[:, :, 2], b[:, :, 0], b[:, :, 1], b[:, :, 2]], -1)


def _vcat(ops, a, b):
    """``[a; b]`` along axis 1 for (m, 3, 6) blocks."""
    return ops.stack([a[:, 0], a[:, 1], a[:, 2], b[:, 0], b[:, 1], b[:, 2]], -2)


def _vcat1(ops, a, b):
    """``[a; b]`` for (m, 3) vectors: (m, 6)."""
    return ops.stack([a[:, 0], a[:, 1], a[:, 2], b[:, 0], b[:, 1], b[:, 2]], -1)


# ----------------------------------------------------------------------------
# the float model from measurements
# ----------------------------------------------------------------------------

def _load_moment_rate(data: CableRobotData, R: np.ndarray) -> np.ndarray:
    """``G`` with ``d/dt((R c) x f) = G omega``: ``G = [f]x [R c]x``."""
    return cross_matrix(data.load_force) @ cross_matrix(R @ data.load_point)


def instantaneous_ik(data: CableRobotData, position, R, H, tangent_a=None, load: str = "paper") -> InstantaneousIK:
    """Dallej's model ``l' = D_a tau_e`` at the pose ``(position, R)`` with horizontal forces ``H`` (N).

    ``tangent_a`` (m, 3), optional: the measured tangents at the ``A_i`` (any orientation along
    the cable); their horizontal directions define the ``F_Ai`` (eq 1), otherwise the chords do.
    ``H`` from force sensors: :func:`horizontal_forces_from_tangents`. ``load``: see
    :data:`LOAD_MODELS`. Contract: with exact data, ``D_a tau`` is the derivative of the lengths
    of eq 7 along ``tau`` when ``H`` follows the nearest equilibrium (module docstring).
    """
    if load not in LOAD_MODELS:
        raise InputError(f"load: expected one of {', '.join(LOAD_MODELS)}, got {load!r}")
    R = np.asarray(R, float)
    r = data.platform @ R.T
    horizontal = None
    if tangent_a is not None:
        t = np.asarray(tangent_a, float)
        hn = np.hypot(t[:, 0], t[:, 1])
        d = np.asarray(position, float) + r - data.base
        sign = np.sign(np.sum(t[:, :2] * d[:, :2], axis=1))                     # toward B
        horizontal = np.column_stack([sign * t[:, 0] / hn, sign * t[:, 1] / hn, np.zeros(data.m)])
    G = _load_moment_rate(data, R) if load == "exact" else None
    H = np.asarray(H, float)
    D_a, N, D_L, D_u, D_B, D_s, l = _model(_FloatOps, data.base, r, np.asarray(position, float), H, data.weight,
                                           horizontal, G)
    return InstantaneousIK(D_a, N, D_L, D_u, D_B, D_s, np.asarray(l, float), H)


def horizontal_forces_from_tangents(data: CableRobotData, position, R, tangent_a, tension_a) -> np.ndarray:
    """``H_i`` from the measured tangent ``t_Ai`` (unit, from ``A_i`` into the cable) and winch-end
    tension ``T_Ai`` (Dallej eq 39): ``theta_Bi = T_Ai t_Ai + w_i L_i z``, ``H_i = h_i . theta_Bi``
    with ``h_i`` the horizontal unit of ``t_Ai``."""
    R = np.asarray(R, float)
    t = np.asarray(tangent_a, float)
    d = np.asarray(position, float) + data.platform @ R.T - data.base
    L = np.linalg.norm(d, axis=1)
    theta_B = np.asarray(tension_a, float)[:, None] * t + (data.weight * L)[:, None] * _Z
    hn = np.hypot(t[:, 0], t[:, 1])
    return (theta_B[:, 0] * t[:, 0] + theta_B[:, 1] * t[:, 1]) / hn


# ----------------------------------------------------------------------------
# the interval model over a box
# ----------------------------------------------------------------------------

def instantaneous_ik_enclosure(data: CableRobotData, position_lo, position_hi, angles, H_lo, H_hi,
                               load: str = "paper") -> tuple[np.ndarray, np.ndarray]:
    """An enclosure ``(lo, hi)`` (m, 6) of ``D_a`` over a box of poses and horizontal forces.

    ``position_lo/hi`` (3,) m; ``angles``: ``(rx, ry, rz)`` degrees, each a float or an interval
    (an array (3, 2)); ``H_lo/hi`` (m,) N, ``H > 0``. The frames ``F_Ai`` are those of the chords
    (exact data: the tangent at ``A_i`` is in the chord's vertical plane). Contract: for every
    position, rotation and ``H`` in the box, :func:`instantaneous_ik` (without tangents) gives a
    ``D_a`` inside ``[lo, hi]`` — every operation is outward rounded and the statics solve is
    verified (``ArithmeticError`` when its matrix is not proven regular on the box). The
    anchors are the nearest floats of the file (the data of :class:`CableRobotData`).
    """
    if load not in LOAD_MODELS:
        raise InputError(f"load: expected one of {', '.join(LOAD_MODELS)}, got {load!r}")
    Rlo, Rhi = rotation_enclosure(6, angles)
    Rb = Interval(Rlo, Rhi)
    r = _IntervalOps.T(Rb @ Interval(data.platform.T))                                   # (m, 3): R b_i
    p = Interval(np.asarray(position_lo, float), np.asarray(position_hi, float))
    G = None
    if load == "exact":                                   # G = [f]x [R c]x
        c = Rb @ Interval(data.load_point)
        G = Interval(_cross(_FloatOps, data.load_force[None])[0]) @ _cross(_IntervalOps, _IntervalOps.stack([c], 0))[0]
    Hi = Interval(np.asarray(H_lo, float), np.asarray(H_hi, float))
    D_a = _model(_IntervalOps, Interval(data.base), r, p, Hi, data.weight, None, G)[0]
    return D_a.lo, D_a.hi


# ----------------------------------------------------------------------------
# the parabolic statics that the model linearizes (floats)
# ----------------------------------------------------------------------------

def parabolic_geometry(data: CableRobotData, position, R):
    """``(d, L, X, Z, r)``: chords ``A_i B_i`` (m, 3), their lengths, spans ``X`` (horizontal) and ``Z``
    (vertical) and ``r_i = R b_i``."""
    r = data.platform @ np.asarray(R, float).T
    d = np.asarray(position, float) + r - data.base
    return d, np.linalg.norm(d, axis=1), np.hypot(d[:, 0], d[:, 1]), d[:, 2], r


def parabolic_wrench_matrix(data: CableRobotData, position, R, load_moment=None):
    """``(W_H, b)`` with the platform equilibrium ``W_H H = b`` of parabolic cables (PROBLEMS §7.2).

    Cable ``i`` pulls the platform with ``-(H_i / cos beta0_i) u_i - (w_i L_i / 2) z`` at ``B_i``;
    ``W_H`` (6, m) has the columns ``-[u_i; r_i x u_i] / cos beta0_i``; ``b`` = minus the load's
    wrench minus the half-weights' wrench. ``load_moment`` (3,): the load's moment about ``E``
    (default ``(R c) x f``, the exact one; the paper's model freezes it)."""
    d, L, X, Z, r = parabolic_geometry(data, position, R)
    u = d / L[:, None]
    cols = -np.hstack([u, cross(r, u)]) * (L / X)[:, None]
    f_half = -(0.5 * data.weight * L)[:, None] * _Z
    if load_moment is None:
        load_moment = cross(np.asarray(R, float) @ data.load_point, data.load_force)
    b = -np.concatenate([data.load_force, load_moment]) - np.concatenate([f_half.sum(0), cross(r, f_half).sum(0)])
    return cols.T, b


def parabolic_lengths(data: CableRobotData, position, R, H) -> np.ndarray:
    """Unstrained lengths of eq 7 at the pose with the horizontal forces ``H``."""
    _, _, X, Z, _ = parabolic_geometry(data, position, R)
    return np.array([float(parabolic_length(X[i], Z[i], data.weight[i], H[i])) for i in range(data.m)])


def nearest_equilibrium_forces(data: CableRobotData, position, R, H_ref, load_moment=None) -> np.ndarray:
    """``argmin |H - H_ref|_2`` subject to the equilibrium ``W_H H = b`` (no bounds): the distribution
    whose first-order change is the paper's pseudo-inverse (eq 33)."""
    W, b = parabolic_wrench_matrix(data, position, R, load_moment)
    H_ref = np.asarray(H_ref, float)
    return H_ref + np.linalg.lstsq(W, b - W @ H_ref, rcond=None)[0]


def mean_distribution_forces(data: CableRobotData, position, R) -> np.ndarray:
    """The horizontal forces of :func:`solvers.ik.inverse_kinematics` (parabolic, ``"mean"``): chord
    tensions nearest the middle of their pose-dependent limits, limits enforced
    (:func:`solvers.ik.distribute_tensions`), in floats. ``ValueError`` if infeasible."""
    d, L, X, Z, r = parabolic_geometry(data, position, R)
    W, b = parabolic_wrench_matrix(data, position, R)
    Wt = W * (X / L)[None, :]                     # columns per chord tension tau = H L / X
    lo, _, hi = parabolic_chord_tension_bounds(X, Z, data.weight, data.tension_min, data.tension_max)
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    ref = np.where(np.isfinite(hi), 0.5 * (lo + hi), lo)
    res = distribute_tensions(Wt, b, lo, np.where(np.isfinite(hi), hi, 1e300), ref)
    if res is None:
        raise ValueError("no tension distribution satisfies the limits at this pose")
    return res[0] * X / L
