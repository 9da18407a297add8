"""The experiments of Dallej et al. §V and beyond, as functions the notebook and the benchmark call.

* :func:`sag_angles`: Table II's ``dbeta_i = beta_i - beta0_i`` (degrees) at a pose, parabolic
  model, the IK's ``"mean"`` tension distribution, the robot scaled as in the paper;
* :func:`noisy_runs`: Table III, the final errors of many noisy runs (one seed, one generator);
* :func:`convergence_rates`: the fitted exponential rates of the translation and rotation errors
  (equal rates: the decoupled convergence of the paper's Fig. 6);
* :func:`line_deviation`: how far the platform strays from the segment start-goal (Fig. 7);
* :func:`model_comparison`: the parabolic against the massless controller, one robot scale.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from intervalcdpr.cables import ParabolicCable
from intervalcdpr.robot import Robot

from .kinematics import CableRobotData, mean_distribution_forces, parabolic_geometry
from .plant import CatenaryPlant
from .poses import rotation_zyx
from .servo import NO_NOISE, Noise, ServoRun, ServoSettings, final_error_statistics, simulate_servo

__all__ = ["TABLE_II_SCALES", "sag_angles", "noisy_runs", "convergence_rates", "line_deviation", "model_comparison"]

#: Dallej's Table II robot sizes (width x length x height, m) and their scale against the first
TABLE_II_SCALES = {"10.8x14x5.5": 1.0, "16.2x22.2x8.3": 1.5, "27x37.0x13.9": 2.5, "75x98.0x38.9": 75 / 10.8}


def sag_angles(data: CableRobotData, pose: tuple) -> np.ndarray:
    """``dbeta_i`` (degrees): tangent angle at ``B_i`` minus chord angle, at ``pose`` ``(position,
    angles)``, parabolic cables with the ``"mean"`` distribution."""
    p, R = np.asarray(pose[0], float), rotation_zyx(pose[1])
    H = mean_distribution_forces(data, p, R)
    _, _, X, Z, _ = parabolic_geometry(data, p, R)
    slope_b = np.array([float(ParabolicCable(float(data.weight[i])).state(X[i], Z[i], H[i]).slope_b)
                        for i in range(data.m)])
    return np.degrees(np.arctan(slope_b) - np.arctan2(Z, X))


def noisy_runs(plant: CatenaryPlant, start: tuple, desired: tuple, settings: ServoSettings, noise: Noise,
               runs: int, seed: int) -> tuple[dict, list[ServoRun]]:
    """``runs`` noisy runs drawing from one ``numpy.random.default_rng(seed)``: (Table III, the runs)."""
    rng = np.random.default_rng(seed)
    out = [simulate_servo(plant, start, desired, settings, noise, rng) for _ in range(int(runs))]
    return final_error_statistics(out), out


def convergence_rates(run: ServoRun, until: float = 0.001) -> tuple[float, float]:
    """Least-squares slopes of ``ln |s_t|`` and ``ln |theta u|`` (1/s) over the samples where both
    errors are still above ``until`` times their initial size (the transient, before the noise
    floor or the end)."""
    et = np.linalg.norm(run.error[:, :3], axis=1)
    eo = np.linalg.norm(run.error[:, 3:], axis=1)
    keep = (et > until * et[0]) & (eo > until * eo[0])
    keep[0] = False                           # the first sample: the hold has not acted yet
    t = run.time[keep]
    return float(np.polyfit(t, np.log(et[keep]), 1)[0]), float(np.polyfit(t, np.log(eo[keep]), 1)[0])


def line_deviation(run: ServoRun, goal) -> float:
    """The largest distance (m) of the platform's true positions from the segment start-goal."""
    a, b = run.position[0], np.asarray(goal, float)
    u = (b - a) / np.linalg.norm(b - a)
    d = run.position - a
    return float(np.linalg.norm(d - np.outer(d @ u, u), axis=1).max())


def model_comparison(robot: Robot, scale: float, start: tuple, desired: tuple, settings: ServoSettings,
                     stiffness: float) -> dict:
    """Noiseless runs at one scale (:meth:`CableRobotData.from_robot`) with the parabolic and the
    massless (``"straight"``) controller against the same elastic-catenary plant: per controller the
    final errors (mm, degrees), the convergence rates, the straight-line deviation (m), the range of
    winch-end tensions (N) over the run; and the sag angles at the goal."""
    data = CableRobotData.from_robot(robot, scale)
    plant = CatenaryPlant(data, stiffness)
    out = {"scale": float(scale), "sag_angles_deg": sag_angles(data, desired).tolist()}
    for name in ("parabolic", "straight"):
        run = simulate_servo(plant, start, desired, replace(settings, controller=name), NO_NOISE,
                             np.random.default_rng(0))
        kt, ko = convergence_rates(run)
        out[name] = {"completed": run.completed, "failure": run.failure,
                     "final_translation_mm": 1000 * run.final_translation, "final_rotation_deg": run.final_rotation,
                     "rate_translation": kt, "rate_rotation": ko, "line_deviation_m": line_deviation(run, desired[0]),
                     "tension_min": float(run.tension_a.min()), "tension_max": float(run.tension_a.max())}
    return out
