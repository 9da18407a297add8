"""Rotations and the 3D pose error of position-based visual servoing (Dallej et al. §IV.A).

Conventions of the whole project: angles ``(rx, ry, rz)`` in degrees, ``R = Rz(rz) Ry(ry) Rx(rx)``
(:func:`rotation_zyx` here in floats, for the simulation's inner loop; :func:`certify.wfw.rotation_enclosure`
encloses it, :func:`solvers.ik.rotation_zyx` is its exact form); a velocity ``tau = (v, omega)`` is the linear
velocity of a frame's origin and the angular velocity, both in the frame named with it.
"""
from __future__ import annotations

import numpy as np

__all__ = ["rotation_zyx", "cross", "cross_matrix", "rotation_exp", "rotation_log", "zyx_angles", "pose_error",
           "interaction_matrix"]


def rotation_zyx(angles) -> np.ndarray:
    """``Rz(rz) Ry(ry) Rx(rx)`` in floats for ``(rx, ry, rz)`` in degrees."""
    cx, cy, cz = np.cos(np.radians(angles))
    sx, sy, sz = np.sin(np.radians(angles))
    return np.array([[cz * cy, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx],
                     [sz * cy, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx],
                     [-sy, cy * sx, cy * cx]])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` over the last axis (broadcast); a plain formula, several times faster than
    ``numpy.cross`` on the small arrays of a simulation step."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
                     a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], -1)


def cross_matrix(v: np.ndarray) -> np.ndarray:
    """``[v]x`` with ``[v]x a = v x a``, for ``v`` of shape (..., 3)."""
    v = np.asarray(v, float)
    z = np.zeros(v.shape[:-1])
    return np.stack([np.stack([z, -v[..., 2], v[..., 1]], -1),
                     np.stack([v[..., 2], z, -v[..., 0]], -1),
                     np.stack([-v[..., 1], v[..., 0], z], -1)], -2)


def rotation_exp(theta_u: np.ndarray) -> np.ndarray:
    """The rotation of angle ``|theta_u|`` about ``theta_u`` (Rodrigues' formula)."""
    theta_u = np.asarray(theta_u, float)
    t = float(np.linalg.norm(theta_u))
    K = cross_matrix(theta_u)
    if t < 1e-8:
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + (np.sin(t) / t) * K + ((1 - np.cos(t)) / t ** 2) * K @ K


def rotation_log(R: np.ndarray) -> np.ndarray:
    """``theta u`` of the rotation ``R`` (``0 <= theta < pi``): the inverse of :func:`rotation_exp`."""
    R = np.asarray(R, float)
    c = np.clip(0.5 * (np.trace(R) - 1.0), -1.0, 1.0)
    t = float(np.arccos(c))
    w = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if t < 1e-8:
        return w
    return w * (t / np.sin(t))


def zyx_angles(R: np.ndarray) -> np.ndarray:
    """``(rx, ry, rz)`` in degrees with ``R = Rz(rz) Ry(ry) Rx(rx)`` (``|ry| < 90``)."""
    R = np.asarray(R, float)
    ry = np.arcsin(np.clip(-R[2, 0], -1.0, 1.0))
    rx = np.arctan2(R[2, 1], R[2, 2])
    rz = np.arctan2(R[1, 0], R[0, 0])
    return np.degrees([rx, ry, rz])


def pose_error(position, R, position_desired, R_desired, translation: str = "current") -> np.ndarray:
    """The pose error ``s = (s_t, theta u)`` of the platform frame ``m`` against the desired ``m*``.

    ``theta u`` is that of ``^m R_m* = R^T R*``. ``translation``: ``"current"`` (the paper's,
    ``s_t = ^m t_m* = R^T (t* - t)``, the desired origin seen from the platform) or ``"fixed"``
    (``s_t = t - t*`` in the fixed frame, the variant whose origin moves on a straight line).
    """
    if translation == "current":
        st = R.T @ (np.asarray(position_desired, float) - np.asarray(position, float))
    elif translation == "fixed":
        st = np.asarray(position, float) - np.asarray(position_desired, float)
    else:
        raise ValueError(f"translation: expected 'current' or 'fixed', got {translation!r}")
    return np.concatenate([st, rotation_log(R.T @ R_desired)])


def interaction_matrix(s: np.ndarray, R: np.ndarray, translation: str = "current") -> np.ndarray:
    """``L_s`` with ``s' = L_s ^m tau_m`` (``^m tau_m``: the platform frame's velocity in its own frame).

    ``"current"``: Dallej eq 35, ``L_s = [[-I, [s_t]x], [0, -L_w]]``; ``"fixed"``:
    ``[[R, 0], [0, -L_w]]``. ``L_w = I - (theta/2) [u]x + (1 - sinc(theta) / sinc^2(theta/2)) [u]x^2``.
    The sign of ``-L_w``: ``theta u`` is that of ``R^T R*``, which the platform's own rotation
    decreases.
    """
    st, tu = s[:3], s[3:]
    t = float(np.linalg.norm(tu))
    if t < 1e-12:
        Lw = np.eye(3)
    else:
        U = cross_matrix(tu / t)
        sinc = np.sin(t) / t
        sinc2 = np.sin(t / 2) / (t / 2)
        Lw = np.eye(3) - (t / 2) * U + (1 - sinc / sinc2 ** 2) * U @ U
    top = np.hstack([-np.eye(3), cross_matrix(st)]) if translation == "current" else np.hstack([R, np.zeros((3, 3))])
    return np.vstack([top, np.hstack([np.zeros((3, 3)), -Lw])])
