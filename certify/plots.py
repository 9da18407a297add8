"""Pictures of the certify analyses: WFW pavings and sensitivity maps (matplotlib, files only).

Every figure is made by :func:`intervalcdpr.plotting.new_figure` and written by
:func:`intervalcdpr.plotting.save_figure` (a temporary file, then a rename).
"""
from __future__ import annotations

import numpy as np

from intervalcdpr.plotting import new_figure, save_figure

from .sensitivity import SensitivityMap, bound_grid, singularity_circle_radius

__all__ = ["plot_paving", "plot_map", "plot_bound_map", "frame_domain"]


def plot_paving(paving, robot, path: str, slice_z: float | None = None, title: str | None = None,
                caption: str | None = None) -> None:
    """Draw a paving (green inner, red outer, yellow boundary) and the base anchors into ``path``.

    Spatial robots: the boxes whose z-range contains ``slice_z``, or, without ``slice_z``, the
    xy-projection of the inner boxes over the boundary boxes. ``caption``: a line under the
    picture (the CLI states the tension range and the wrench set there).
    """
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Rectangle

    fig, ax = new_figure((7, 6))
    groups = [("outer", "#e06666"), ("boundary", "#f1c232"), ("inner", "#6aa84f")]
    for name, color in groups:
        lo, hi = getattr(paving, f"{name}_lo"), getattr(paving, f"{name}_hi")
        if lo.shape[1] == 3:
            if slice_z is not None:
                keep = (lo[:, 2] <= slice_z) & (slice_z <= hi[:, 2])
            else:
                keep = np.ones(len(lo), bool) if name != "outer" else np.zeros(len(lo), bool)
            lo, hi = lo[keep], hi[keep]
        rects = [Rectangle((l[0], l[1]), h[0] - l[0], h[1] - l[1]) for l, h in zip(lo, hi)]
        if rects:
            ax.add_collection(PatchCollection(rects, facecolor=color, edgecolor=color, linewidth=0.2,
                                              alpha=0.9 if name == "inner" else 0.7))
    a = robot.base_points()
    ax.plot(a[:, 0], a[:, 1], "ks", ms=6, label="base anchors")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    what = "" if robot.dof == 3 else (f", slice z = {slice_z:g} m" if slice_z is not None else ", xy projection")
    ax.set_title(title or f"WFW of {robot.name}{what}\n(green inner, red outer, yellow boundary)", fontsize=9)
    if caption:
        fig.text(0.5, 0.005, caption, ha="center", va="bottom", fontsize=8, wrap=True)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8)
    save_figure(fig, path)


def plot_map(result: SensitivityMap, path: str, robot=None, title: str | None = None,
             slice_z: float | None = None) -> None:
    """Paper-style picture: green inner, red outer, blue boundary, dashed singularity circle where known.

    Spatial maps: the boxes whose z-range contains ``slice_z`` (default: the middle of the domain),
    drawn in the xy-plane."""
    from matplotlib.collections import PolyCollection
    from matplotlib.patches import Circle

    pv = result.paving
    spatial = np.asarray(result.domain[0]).shape[-1] == 3
    if spatial and slice_z is None:
        slice_z = 0.5 * float(result.domain[0][2]) + 0.5 * float(result.domain[1][2])
    fig, ax = new_figure((6, 6))
    for kind, color in (("outer", "#d62728"), ("inner", "#2ca02c"), ("boundary", "#1f77b4")):
        blo, bhi = getattr(pv, f"{kind}_lo"), getattr(pv, f"{kind}_hi")
        if spatial and len(blo):
            keep = (blo[:, 2] <= slice_z) & (slice_z <= bhi[:, 2])
            blo, bhi = blo[keep], bhi[keep]
        if len(blo):
            verts = np.stack([np.stack([blo[:, 0], blo[:, 1]], 1), np.stack([bhi[:, 0], blo[:, 1]], 1),
                              np.stack([bhi[:, 0], bhi[:, 1]], 1), np.stack([blo[:, 0], bhi[:, 1]], 1)], axis=1)
            ax.add_collection(PolyCollection(verts, facecolors=color, edgecolors="k", linewidths=0.1, label=kind))
    clf = result.classifier
    if robot is not None and not spatial:
        r = singularity_circle_radius(robot, clf.kin.phi_deg)
        dlo, dhi = (np.asarray(v, float) for v in result.domain)
        # the circle gets a legend entry only where it crosses the view
        nearest = np.linalg.norm(np.clip(np.zeros(2), dlo[:2], dhi[:2]))
        farthest = max(np.linalg.norm([x, y]) for x in (dlo[0], dhi[0]) for y in (dlo[1], dhi[1]))
        if r is not None and nearest <= r <= farthest:
            ax.add_patch(Circle((0, 0), r, fill=False, ls="--", color="k", lw=1.2,
                                label=f"singularity circle r = {r:.4f} m"))
        ax.plot(clf.kin.base[:, 0], clf.kin.base[:, 1], "k^", ms=6, label="base anchors")
    frame_domain(ax, result.domain)
    d = clf.describe()
    name = {"point": "point-displacement", "rotation": "rotational"}[d["index"]]
    where = (f"phi = {d['phi_deg']:g} deg" if not spatial else
             f"(rx, ry, rz) = {tuple(d['orientation_deg'])} deg, slice z = {slice_z:g}")
    ax.set_title(title or f"{d['robot']}: {'FKS, ' if d['controllable'] else ''}{name} sensitivity\n"
                          f"c = inf, f = {d['norm']}, sigma_d = {d['sigma_d']:g}, {where}",
                 fontsize=9)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8)
    save_figure(fig, path, dpi=150)


def frame_domain(ax, domain) -> None:
    """The xy view of a map: the domain's extent, equal axes."""
    dlo, dhi = domain
    ax.set_xlim(dlo[0], dhi[0])
    ax.set_ylim(dlo[1], dhi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")



def plot_bound_map(result: SensitivityMap, path: str, cell: float | None = None,
                   slice_z: float | None = None) -> None:
    """Colour map of the certified upper bound of sigma over a uniform grid of boxes of side
    ``cell`` (default the map's eps) covering the map's domain (:func:`bound_grid`): each box is
    filled by its proven upper bound (grey where the bound is infinite, e.g. across a singularity)."""
    from matplotlib.collections import PolyCollection

    clf = result.classifier
    spatial = np.asarray(result.domain[0]).shape[-1] == 3
    lo, hi, _, up = bound_grid(clf.kin, result.domain, cell or result.eps, clf.index, clf.norm, slice_z)
    if spatial:
        slice_z = 0.5 * (lo[0, 2] + hi[0, 2])
    fig, ax = new_figure((6.6, 6))
    fin = np.isfinite(up)
    verts = np.stack([np.stack([lo[:, 0], lo[:, 1]], 1), np.stack([hi[:, 0], lo[:, 1]], 1),
                      np.stack([hi[:, 0], hi[:, 1]], 1), np.stack([lo[:, 0], hi[:, 1]], 1)], axis=1)
    if (~fin).any():
        ax.add_collection(PolyCollection(verts[~fin], facecolors="#999999", edgecolors="none",
                                         label="unbounded (singular)"))
    if fin.any():
        from matplotlib.colors import LogNorm

        vals = up[fin]
        pc = PolyCollection(verts[fin], array=vals, cmap="viridis", edgecolors="none",
                            norm=LogNorm(vmin=max(float(vals.min()), 1e-12), vmax=max(float(vals.max()), 1e-12)))
        ax.add_collection(pc)
        fig.colorbar(pc, ax=ax, label="certified upper bound of sigma over the box (log scale)")
    frame_domain(ax, result.domain)
    d = result.classifier.describe()
    ax.set_title(f"{d['robot']}: certified upper bound of the {d['index']} sensitivity (f = {d['norm']})"
                 + (f", slice z = {slice_z:g}" if spatial else ""), fontsize=8)
    if (~fin).any():
        ax.legend(loc="upper right", fontsize=7)
    save_figure(fig, path, dpi=150)
