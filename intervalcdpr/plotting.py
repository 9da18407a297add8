"""Pictures with matplotlib (Agg backend; files only): the one figure factory and save helper
(:func:`new_figure`, :func:`save_figure`) that every picture of the toolkit goes through, and the
pictures of robots and DGP equilibria."""
from __future__ import annotations

import os

import numpy as np


def new_figure(figsize: tuple[float, float] = (7, 6), three_d: bool = False):
    """A figure with one axes (3-D with ``three_d``) on the Agg backend: ``(fig, ax)``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=figsize)
    ax = fig.add_subplot(111, projection="3d" if three_d else None)
    return fig, ax


def save_figure(fig, path: str, dpi: int = 120) -> None:
    """Write ``fig`` to ``path`` (format from the extension) through a temporary file in the
    target folder and a rename, so that no half-written picture is left; the figure is closed."""
    import matplotlib.pyplot as plt

    from .atomic import atomic_path

    try:
        with atomic_path(path, os.path.splitext(path)[1] or ".png") as tmp:
            fig.savefig(tmp, dpi=dpi, bbox_inches="tight")
    finally:
        plt.close(fig)


def plot_robot(robot, path: str) -> None:
    """Base anchors and the platform anchors (platform frame at the origin)."""
    A = robot.base_points()
    P = robot.platform_points()
    spatial = robot.dim == 3
    fig, ax = new_figure(three_d=spatial)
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
    save_figure(fig, path)


def plot_equilibria(robot, result, path: str) -> None:
    """Each equilibrium in 3D: taut cables solid, slack cables dashed, the platform triangle(s)."""
    A = robot.base_points()
    fig, ax = new_figure(three_d=True)
    import matplotlib

    colors = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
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
    save_figure(fig, path)
