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


def gravity_frame(force) -> np.ndarray:
    """A rotation ``V`` (3, 3) taking base coordinates to drawing coordinates in which the load
    ``force`` points down the page (drawing ``-z``): a robot hangs from its anchors as it does."""
    f = np.asarray([float(v) for v in force], dtype=float)
    n = np.linalg.norm(f)
    if n == 0:
        return np.eye(3)
    d = f / n
    down = np.array([0.0, 0.0, -1.0])
    v = np.cross(d, down)
    c = float(np.dot(d, down))
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])    # a half turn about x
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx / (1 + c)


def axis_labels(V: np.ndarray) -> tuple[str, str, str]:
    """Axis names of the drawing frame of :func:`gravity_frame` in terms of the base frame."""
    if np.allclose(V, np.eye(3)):
        return "x (m)", "y (m)", "z (m), up"
    if np.allclose(V, np.diag([1.0, -1.0, -1.0])):
        return "x (m)", "-y (m)", "-z (m), up"
    return "x' (m)", "y' (m)", "up (m)"


def plot_robot(robot, path: str) -> None:
    """The base anchors A_i and the platform at its reference pose (platform frame at the base
    origin, no rotation), each cable drawn from A_i to its platform anchor; metres on the axes."""
    A = robot.base_points()
    P = robot.platform_points()
    spatial = robot.dim == 3
    fig, ax = new_figure((7.5, 6.5), three_d=spatial)
    if spatial:
        V = gravity_frame(robot.force)
        A, P = A @ V.T, P @ V.T
    for i in range(robot.m):
        seg = np.vstack([A[i], P[i]])
        ax.plot(*seg.T, color="tab:gray", linewidth=1.0, label="cables" if i == 0 else None)
    ax.scatter(*A.T, c="k", marker="s", label="base anchors $A_i$")
    ax.scatter(*P.T, c="tab:blue", label="platform anchors $B_i$")
    hull = np.vstack([P, P[:1]])
    ax.plot(*hull.T, color="tab:blue", linewidth=1.5)
    for i, a in enumerate(A, 1):
        (ax.text(*a, f" A{i}", fontsize=8) if spatial else ax.annotate(f"A{i}", a, fontsize=8))
    names = axis_labels(gravity_frame(robot.force)) if spatial else ("x (m)", "y (m)", "")
    if spatial:
        ax.set_zlabel(names[2])
    else:
        ax.set_aspect("equal")
    ax.set_xlabel(names[0])
    ax.set_ylabel(names[1])
    ax.set_title(f"{robot.name}: {robot.m} cables" + (" (drawn with the load pointing down)" if spatial else ""),
                 fontsize=9)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8)
    save_figure(fig, path)


def plot_equilibria(robot, result, path: str, max_panels: int = 24) -> None:
    """One small 3-D panel per equilibrium, numbered as in the result's table: taut cables solid,
    slack cables dashed, the platform polygon, the load point (a star when proven stable); drawn
    with the load pointing down the page, metres on the axes."""
    import matplotlib.pyplot as plt

    V = gravity_frame(robot.force)
    A = robot.base_points() @ V.T
    eqs = list(result.equilibria)[:max_panels]
    n = max(1, len(eqs))
    cols = min(3, n)
    rows = (n + cols - 1) // cols
    fig = plt.figure(figsize=(3.6 * cols, 3.4 * rows + 0.4))
    lo = A.min(axis=0)
    hi = A.max(axis=0)
    for e in eqs:
        lo = np.minimum(lo, (e.points @ V.T).min(axis=0))
        hi = np.maximum(hi, (e.points @ V.T).max(axis=0))
    if not eqs:
        ax = fig.add_subplot(1, 1, 1, projection="3d")
        ax.scatter(*A.T, c="k", marker="s")
        ax.set_title("no equilibrium", fontsize=9)
    for k, e in enumerate(eqs, 1):
        ax = fig.add_subplot(rows, cols, k, projection="3d")
        pts, com = e.points @ V.T, np.asarray(e.com) @ V.T
        ax.scatter(*A.T, c="k", marker="s", s=12)
        for i in range(robot.m):
            seg = np.vstack([A[i], pts[i]])
            taut = i in e.taut
            ax.plot(*seg.T, color="tab:red" if taut else "tab:gray", linestyle="-" if taut else "--",
                    linewidth=1.4 if taut else 0.9)
        poly = np.vstack([pts, pts[:1]])
        ax.plot(*poly.T, color="tab:blue", linewidth=2.0)
        stable = e.stable is True or e.stable == "neutral"
        ax.scatter(*com, color="gold" if stable else "tab:blue", marker="*" if stable else "o",
                   s=90 if stable else 20, edgecolors="k", linewidths=0.5)
        st = {True: "stable", False: "unstable", None: "stability ?", "neutral": "neutral"}.get(e.stable, "?")
        taut = ",".join(str(i + 1) for i in e.taut)
        ax.set_title(f"{k}: taut {taut}{' (family)' if e.family else ''}, {st}", fontsize=8)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        names = axis_labels(V)
        ax.set_xlabel(names[0], fontsize=7, labelpad=-2)
        ax.set_ylabel(names[1], fontsize=7, labelpad=-2)
        ax.set_zlabel(names[2], fontsize=7, labelpad=-2)
        ax.tick_params(labelsize=6, pad=0)
    more = len(result.equilibria) - len(eqs)
    fig.suptitle(f"{robot.name}: {len(result.equilibria)} equilibria{f' ({more} not drawn)' if more > 0 else ''}"
                 " - red: taut, dashed grey: slack, star: stable; load pointing down", fontsize=9)
    save_figure(fig, path)
