"""The simulated robot: elastic catenary cables (Irvine), quasi-static.

The "real" robot of the servo simulation is *not* the controller's model: its cables are
elastic catenaries (:func:`intervalcdpr.cables.catenary_end_point`, PROBLEMS.md §7.4) with the
weight ``w_i`` of the robot file and an axial stiffness ``EA_i`` (an assumption: CoGiRo's file
gives none). The winches set the *unstrained* lengths ``L0_i``; the platform and the cable
forces then take the quasi-static equilibrium. For 8 cables this forward problem is square:
unknowns the pose (6) and the force ``(Fx_i, Fz_i)`` applied to each cable at ``B_i``
(``2 m``); equations the two shape equations of each cable (its end point is ``B_i``) and the
six of the platform's equilibrium under the robot's load. It is solved by Newton's method from
the previous pose (a simulation of a continuous motion, not a search for all equilibria: no
claim that the equilibrium found is the only one). Elasticity keeps the tensions of the 8-cable
robot finite when the lengths are not exactly consistent (an inextensible 8-cable robot has
tensions that jump by kN for a millimetre of length).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from intervalcdpr.cables import CatenaryCable, catenary_end_point, catenary_tensions
from intervalcdpr.errors import InputError

from .kinematics import CableRobotData, mean_distribution_forces, parabolic_geometry
from .poses import cross, rotation_exp

__all__ = ["PlantState", "CatenaryPlant"]

_Z = np.array([0.0, 0.0, 1.0])
_KN = 1000.0          # force unknowns in kN: the Newton system is then well scaled


@dataclass(frozen=True)
class PlantState:
    """An equilibrium of the plant: pose ``(position, R)``; per cable the force ``(Fx, Fz)`` applied
    to the cable at ``B`` (N, ``Fx`` horizontal toward ``B``), the unstrained lengths, the winch-end
    tension ``tension_a`` and the unit tangent at ``A`` from ``A`` into the cable (base frame),
    what force sensors and the cameras of Dallej et al. measure."""

    position: np.ndarray
    R: np.ndarray
    Fx: np.ndarray
    Fz: np.ndarray
    lengths: np.ndarray
    tension_a: np.ndarray
    tangent_a: np.ndarray


class CatenaryPlant:
    """Quasi-static elastic-catenary robot. ``stiffness``: ``EA`` per cable (N), a float or (m,)."""

    def __init__(self, data: CableRobotData, stiffness, tol: float = 1e-10, max_iter: int = 30):
        self.data = data
        self.stiffness = np.broadcast_to(np.asarray(stiffness, float), (data.m,)).copy()
        if not np.all(self.stiffness > 0):
            raise InputError("stiffness: must be positive (N)")
        if not np.all(data.weight > 0):
            raise InputError("mass_per_length: the catenary plant needs positive cable weights")
        self._one_stiffness = bool(np.all(self.stiffness == self.stiffness[0]))
        self.tol, self.max_iter = float(tol), int(max_iter)
        self._jacobian = None         # reused between calls (Newton's start), never part of a result

    # -- the equations ------------------------------------------------------------
    def _residual(self, x, R0, lengths):
        d_ = self.data
        m = d_.m
        p, R = x[:3], rotation_exp(x[3:6]) @ R0
        Fx, Fz = _KN * x[6:6 + m], _KN * x[6 + m:]
        d, L, X, Z, r = parabolic_geometry(d_, p, R)
        if self._one_stiffness:
            xb, zb = catenary_end_point(Fx, Fz, lengths, d_.weight, self.stiffness[0])
        else:
            xb, zb = np.empty(m), np.empty(m)
            for i in range(m):                  # one stiffness per call
                xb[i], zb[i] = catenary_end_point(Fx[i], Fz[i], lengths[i], d_.weight[i], self.stiffness[i])
        h = np.column_stack([d[:, 0] / X, d[:, 1] / X, np.zeros(m)])
        f = -(Fx[:, None] * h + Fz[:, None] * _Z)                       # on the platform at B_i
        force = f.sum(0) + d_.load_force
        moment = cross(r, f).sum(0) + cross(R @ d_.load_point, d_.load_force)
        return np.concatenate([xb - X, zb - Z, force / _KN, moment / _KN])

    def settle(self, lengths, position, R, Fx, Fz) -> PlantState:
        """The equilibrium with unstrained ``lengths`` reached by Newton's method from the pose
        ``(position, R)`` and forces ``(Fx, Fz)``; ``RuntimeError`` if it does not converge or a
        cable goes slack (``Fx <= 0``)."""
        m = self.data.m
        R0 = np.asarray(R, float)
        x = np.concatenate([np.asarray(position, float), np.zeros(3), np.asarray(Fx, float) / _KN,
                            np.asarray(Fz, float) / _KN])
        lengths = np.asarray(lengths, float)
        n = len(x)
        J = self._jacobian            # the previous equilibrium's: a continuous motion changes it little
        fresh, last = False, np.inf
        for it in range(self.max_iter):
            F = self._residual(x, R0, lengths)
            size = np.max(np.abs(F))
            if size < self.tol:
                break
            if J is None or (size > 0.25 * last and not fresh):   # forward differences when it stalls
                J = np.empty((n, n))
                for k in range(n):
                    step = 1e-7 * max(1.0, abs(x[k]))
                    xk = x.copy()
                    xk[k] += step
                    J[:, k] = (self._residual(xk, R0, lengths) - F) / step
                fresh = True
            x = x - np.linalg.solve(J, F)
            last = size
        else:
            raise RuntimeError("plant: the quasi-static forward problem did not converge")
        self._jacobian = J
        Fx, Fz = _KN * x[6:6 + m], _KN * x[6 + m:]
        if np.any(Fx <= 0):
            raise RuntimeError(f"plant: cable {int(np.argmin(Fx)) + 1} went slack")
        R = rotation_exp(x[3:6]) @ R0
        return self._state(x[:3], R, Fx, Fz, lengths)

    def _state(self, p, R, Fx, Fz, lengths) -> PlantState:
        d, L, X, Z, r = parabolic_geometry(self.data, p, R)
        ta, _ = catenary_tensions(Fx, Fz, lengths, self.data.weight)
        slope_a = (Fz - self.data.weight * lengths) / Fx
        t = np.column_stack([d[:, 0] / X, d[:, 1] / X, slope_a])
        return PlantState(np.asarray(p, float), R, Fx, Fz, lengths, np.asarray(ta, float),
                          t / np.linalg.norm(t, axis=1, keepdims=True))

    def start(self, position, R) -> PlantState:
        """An equilibrium at (about) the pose: the horizontal forces of the parabolic ``"mean"``
        distribution (:func:`control.kinematics.mean_distribution_forces`), the catenary lengths
        through the same end points with them, then :meth:`settle` (which moves the platform by
        the small difference between the two models)."""
        d_ = self.data
        self._jacobian = None
        H = mean_distribution_forces(d_, position, R)
        _, _, X, Z, _ = parabolic_geometry(d_, position, R)
        L0, Fz = np.empty(d_.m), np.empty(d_.m)
        for i in range(d_.m):
            cab = CatenaryCable(d_.weight[i], float(self.stiffness[i]))
            pA, pB = cab.parameters(X[i], Z[i], H[i])
            _, _, st = cab.from_parameters(H[i], pA, pB)
            L0[i], Fz[i] = float(st.length), float(st.force_b[..., 1])
        return self.settle(L0, position, R, H, Fz)

