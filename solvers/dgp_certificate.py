"""Writing the ``dgp`` certificate: the whole answer of a DGP run, for a checker that trusts none of it.

A ``dgp`` certificate (docs/certificates.md) holds the robot exactly and, for every taut set, the
exact equations, the search domain, the cover tree of the search (:mod:`intervalcdpr.cover_tree`),
the uniqueness boxes its leaves refer to, the equilibria and the slack boundaries found, and what
the run claims (complete or not, how many equilibria). ``certify/dgp_checker.py`` re-derives the
equations from the robot, rebuilds every box of the tree from the domain and re-proves each
claim. Nothing here proves anything: a wrong certificate fails the check.

The tree's streams name their own encoding (``tree.encoding``, :data:`intervalcdpr.cover_tree.ENCODING`;
files without it are encoding 1 and still read): a new encoding changes bytes, never a field or
what it claims, so ``kind_version`` stays 1.
"""
from __future__ import annotations

import numpy as np

from intervalcdpr.certificate import FORMAT, VERSION, exact_text
from intervalcdpr.cover_tree import encode_cover

from .formulation import Formulation

__all__ = ["DGP_KIND", "DGP_KIND_VERSION", "robot_record", "subset_problem", "family_problem", "dgp_certificate"]

DGP_KIND = "dgp"
DGP_KIND_VERSION = 1


def _hexes(v) -> list[str]:
    return [float(x).hex() for x in np.asarray(v, float).reshape(-1)]


def _box(lo, hi) -> dict:
    return {"lo": _hexes(lo), "hi": _hexes(hi)}


def robot_record(robot, lengths, tension, sign_free: bool) -> dict:
    """The robot as the run used it, every number an exact expression: anchors, lengths, load,
    the tension range (or None: homogeneous tensions) and whether tension signs were left free."""
    return {"name": robot.name,
            "cables": [{"base": [exact_text(v) for v in c.base], "platform": [exact_text(v) for v in c.platform],
                        "length": exact_text(L)} for c, L in zip(robot.cables, lengths)],
            "force": [exact_text(v) for v in robot.force], "point": [exact_text(v) for v in robot.point],
            "tension": None if tension is None else [exact_text(tension[0]), exact_text(tension[1])],
            "sign_free": bool(sign_free)}


def subset_problem(form: Formulation, res, equilibria: list, boundaries: list, complete: bool) -> dict:
    """The problem of one taut set of 2 or more cables: ``res`` the :class:`~intervalcdpr.solver.SolveResult`
    of a run with ``record_tree`` (its ``trees``), ``equilibria`` the accepted
    :class:`~solvers.result.Equilibrium` list, ``boundaries`` the slack boundaries
    (:class:`~solvers.boundaries.SlackBoundary` with a proven ``box``), ``complete`` whether the run
    claims the set decided."""
    d = form.system.nvars
    holders: list = []
    index: dict[bytes, int] = {}

    def holder(lo, hi) -> int:
        key = np.asarray(lo, float).tobytes() + np.asarray(hi, float).tobytes()
        if key not in index:
            index[key] = len(holders)
            holders.append(_box(lo, hi))
        return index[key]

    aux_map = [np.array([holder(a, b) for a, b in zip(t.aux_lo, t.aux_hi)], dtype=np.int64) for t in res.trees]
    tree, counts = encode_cover(form.lo, form.hi, res.trees, aux_map)
    S = form.system
    return {
        "taut": [i + 1 for i in form.taut],
        "tension_mode": form.mode,
        "triple": [i + 1 for i in form.triple],
        "variables": [str(v) for v in S.symbols],
        "equations": [exact_text(c.expr) for c in S.constraints[:S.neq]],
        "slack": [exact_text(c.expr) for c in S.constraints[S.neq:]],
        "domain": _box(form.lo, form.hi),
        "tree": tree,
        "nodes": counts,
        "uniqueness_boxes": holders,
        "equilibria": [{"unique": _box(e.unique_lo, e.unique_hi), "exist": _box(e.exist_lo, e.exist_hi),
                        "stable": e.stable} for e in equilibria if e.certified],
        "slack_boundaries": [{"unique": _box(*b.box), "exist": _box(b.lo, b.hi), "zero_tension_cable": b.zero + 1}
                             for b in boundaries if b.box is not None],
        "claims": {"complete": bool(complete and all(e.certified for e in equilibria)),
                   "equilibria": int(sum(1 for e in equilibria if e.certified)),
                   "stable": int(sum(1 for e in equilibria if e.certified and e.stable is True))},
    }


def family_problem(cable: int, families: list, undecided: list) -> dict:
    """The problem of a single-cable taut set: the families found (their JSON form) and whether
    the set was decided."""
    return {"taut": [cable + 1], "families": [e.family for e in families],
            "claims": {"complete": not undecided, "families": len(families),
                       "neutral": sum(1 for e in families if e.stable == "neutral")}}


def dgp_certificate(robot_rec: dict, problems: list[dict], taut_spec, complete: bool) -> dict:
    """The ``dgp`` certificate of a run: the robot, one problem per taut set, and the claims
    ``taut_sets`` (``"all"`` or the list searched) and ``complete``."""
    return {"format": FORMAT, "version": VERSION, "kind": DGP_KIND, "kind_version": DGP_KIND_VERSION,
            "robot": robot_rec, "problems": problems,
            "meta": {"taut_sets": taut_spec if taut_spec == "all" else [[i + 1 for i in s] for s in taut_spec],
                     "complete": bool(complete),
                     "equilibria": int(sum(p["claims"].get("equilibria", 0) for p in problems))}}
