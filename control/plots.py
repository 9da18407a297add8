"""Pictures of servo runs (Dallej et al. Figs 6-7), through :mod:`intervalcdpr.plotting`."""
from __future__ import annotations

import numpy as np

from intervalcdpr.plotting import new_figure, save_figure

from .servo import ServoRun

__all__ = ["plot_errors", "plot_trajectories"]


def plot_errors(run: ServoRun, path: str, part: str = "translation", title: str = "") -> None:
    """Fig. 6: the true pose error over time, ``part`` ``"translation"`` (the three components of
    ``s_t``, mm) or ``"rotation"`` (of ``theta u``, degrees)."""
    fig, ax = new_figure((7, 3.6))
    if part == "translation":
        vals, unit, names = 1000 * run.error[:, :3], "mm", ("x", "y", "z")
    else:
        vals, unit, names = np.degrees(run.error[:, 3:]), "deg", ("x", "y", "z")
    for k in range(3):
        ax.plot(run.time, vals[:, k], label=f"{part} error {names[k]}")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(f"{part} error ({unit})")
    ax.axhline(0.0, color="0.6", lw=0.6)
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(title or f"{part} error of the pose, platform frame")
    save_figure(fig, path)


def plot_trajectories(runs: dict, goal, path: str, title: str = "") -> None:
    """Fig. 7: the platform's true positions (m, base frame) of each run in ``runs`` (label -> run),
    with the straight segment from the first start to ``goal``."""
    fig, ax = new_figure((7, 6), three_d=True)
    goal = np.asarray(goal, float)
    for label, run in runs.items():
        P = run.position
        ax.plot(P[:, 0], P[:, 1], P[:, 2], ".-", ms=2, lw=1, label=label)
    start = next(iter(runs.values())).position[0]
    ax.plot(*np.column_stack([start, goal]), "k--", lw=0.8, label="straight line")
    ax.scatter(*goal, color="k", marker="*", s=60)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(title or "platform reference point, base frame")
    save_figure(fig, path)
