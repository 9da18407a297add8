"""Pictures with matplotlib (Agg backend; files only): robots and DGP equilibria."""
from __future__ import annotations

import os

import numpy as np


def _figure(three_d: bool):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(111, projection="3d" if three_d else None)
    return fig, ax, plt


def _save(fig, plt, path: str) -> None:
    """Write the figure to a temporary file in the target folder, then rename (never half-written)."""
    from .atomic import atomic_path

    try:
        with atomic_path(path, os.path.splitext(path)[1] or ".png") as tmp:
            fig.savefig(tmp, dpi=120, bbox_inches="tight")
    finally:
        plt.close(fig)


def plot_robot(robot, path: str) -> None:
    """Base anchors and the platform anchors (platform frame at the origin)."""
    A = robot.base_points()
    P = robot.platform_points()
    spatial = robot.dim == 3
    fig, ax, plt = _figure(spatial)
    if spatial:
        ax.scatter(*A.T, c="k", marker="s", label="base anchors A_i")
        ax.scatter(*P.T, c="tab:blue", label="platform anchors b_i")
        for i, a in enumerate(A, 1):
            ax.text(*a, f" A{i}")
        ax.set_zlabel("z")
    else:
        ax.scatter(*A.T, c="k", marker="s", label="base anchors A_i")
        ax.scatter(*P.T, c="tab:blue", label="platform anchors b_i")
        for i, a in enumerate(A, 1):
            ax.annotate(f"A{i}", a)
        ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_title(robot.name)
    ax.legend(loc="upper left")
    _save(fig, plt, path)


def plot_equilibria(robot, result, path: str) -> None:
    """Each equilibrium in 3D: taut cables solid, slack cables dashed, the platform triangle(s)."""
    A = robot.base_points()
    fig, ax, plt = _figure(True)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    ax.scatter(*A.T, c="k", marker="s")
    for k, e in enumerate(result.equilibria):
        c = colors[k % len(colors)]
        for i in range(robot.m):
            seg = np.vstack([A[i], e.points[i]])
            ax.plot(*seg.T, color=c, linestyle="-" if i in e.taut else "--", linewidth=1.2)
        poly = np.vstack([e.points, e.points[:1]])
        ax.plot(*poly.T, color=c, linewidth=2.5,
                label=f"taut {','.join(str(i + 1) for i in e.taut)}" + (" (stable)" if e.stable else ""))
        ax.scatter(*e.com, color=c, marker="o")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("z")
    ax.set_title(f"{robot.name}: {len(result.equilibria)} equilibria (dashed: slack)")
    if result.equilibria:
        ax.legend(loc="upper left", fontsize=8)
    _save(fig, plt, path)
