"""What a DGP search returns: equilibria, per-taut-set reports and the whole result.

Shared by the R1 search (:mod:`solvers.dgp`) and the R3 one
(:mod:`solvers.formulation_r3`), which build their equilibria with
:func:`equilibrium_at_root`, so both give the same output form.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .formulation import Formulation
from .stability import stability

__all__ = ["Equilibrium", "SubsetReport", "DGPResult", "equilibrium_at_root"]


@dataclass
class Equilibrium:
    """One equilibrium, or one family of equilibria (``family`` set), of the DGP.

    A family's pose fields (``points``, ``com``, ``rotation``) are one admissible member (a witness),
    ``tensions`` are constant along it, ``certified`` means its closed form and every decision on its
    admissible set are proven, and ``family`` describes the whole set (JSON form, docs/dgp.md):
    ``{dim: 1, branch, parameter: {name: "theta", meaning, pivot_cable, axis, point, R0}, arcs:
    [{start: {theta: [lo, hi], cable}, end: {...}}]}`` (a single cable's, or a pair's when the load
    point is at one of its anchors) or ``{dim: 3, parameter, paving}``."""

    taut: tuple[int, ...]          # 0-based
    tensions: np.ndarray           # (m,), 0 for slack cables
    points: np.ndarray             # (m, 3) platform anchors B_i, base frame
    com: np.ndarray                # load point G, base frame
    rotation: np.ndarray           # (3, 3) platform-to-base rotation
    certified: bool                # existence and uniqueness re-checked in arb
    stable: bool | str | None      # True, False, None; families: "neutral", False, None
    family: dict | None = None     # families: {dim, branch, parameter, arcs | paving} (JSON form)
    x: np.ndarray | None = None
    exist_lo: np.ndarray | None = None
    exist_hi: np.ndarray | None = None
    unique_lo: np.ndarray | None = None
    unique_hi: np.ndarray | None = None
    tension_lo: np.ndarray | None = None
    tension_hi: np.ndarray | None = None
    eigenvalues: list | None = None
    stability_note: str = ""
    variables: list | None = None

    @property
    def arcs(self) -> list | None:
        """A one-parameter family's admissible arcs as float ``[[start, end], ...]`` (rad; the
        outer bounds of the certified end points), None for anything else."""
        if not self.family or "arcs" not in self.family:
            return None
        return [[a["start"]["theta"][0], a["end"]["theta"][1]] for a in self.family["arcs"]]

    def to_dict(self) -> dict:
        d = {"taut": [i + 1 for i in self.taut], "tensions": [float(v) for v in self.tensions],
             "points": self.points.tolist(), "com": self.com.tolist(), "rotation": self.rotation.tolist(),
             "certified": bool(self.certified), "stable": self.stable,
             "family": self.family if self.family is not None else False}
        if self.exist_lo is not None:
            d["box"] = {"variables": self.variables, "exist": [self.exist_lo.tolist(), self.exist_hi.tolist()],
                        "unique": [self.unique_lo.tolist(), self.unique_hi.tolist()]}
        if self.tension_lo is not None:
            d["tension_bounds"] = [self.tension_lo.tolist(), self.tension_hi.tolist()]
        if self.eigenvalues is not None:
            d["reduced_hessian_eigenvalues"] = [float(v) for v in self.eigenvalues]
        if self.stability_note:
            d["stability_note"] = self.stability_note
        return d


def equilibrium_at_root(form: Formulation, x: np.ndarray, exist_lo: np.ndarray, exist_hi: np.ndarray,
                        unique_lo: np.ndarray, unique_hi: np.ndarray, certified: bool,
                        tension_lo: np.ndarray, tension_hi: np.ndarray) -> Equilibrium:
    """The equilibrium of a root of ``form``'s system: float pose and tensions at ``x``, the
    existence and uniqueness boxes as given, the tension bounds as given (an enclosure of the
    tensions over the existence box), and the certified stability verdict over the existence box
    (:func:`solvers.stability.stability`)."""
    pts = form.points(x)
    st = stability(form, exist_lo, exist_hi)
    return Equilibrium(form.taut, form.tensions(x), pts, form.com(x), form.rotation(pts), bool(certified),
                       st.stable, None, x, exist_lo, exist_hi, unique_lo, unique_hi, tension_lo, tension_hi,
                       list(st.eigenvalues) if st.eigenvalues is not None else None, st.reason, form.names)


@dataclass
class SubsetReport:
    """How the search of one taut set went (``mode``: the tension mode, or ``"closed form"``)."""

    taut: tuple[int, ...]
    status: str
    complete: bool
    solutions: int
    accepted: int
    undecided: int
    boxes: int
    time: float
    mode: str
    formulation: str = "r1"
    #: pair and triple sets: the solutions with one tension exactly 0 (JSON form), neither equilibria
    #: of the set nor undecided: family end points proven by a Krawczyk box in arb
    #: (:class:`solvers.boundaries.SlackBoundary`: family_cable, family_taut, branch,
    #: zero_tension_cable, theta, krawczyk_box), or, for a pair whose load point is at an anchor, the
    #: ``dim: 2`` piece of a three-parameter family with the other cable at its length
    slack_boundaries: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"taut": [i + 1 for i in self.taut], "status": self.status, "complete": self.complete,
                "solutions": self.solutions, "equilibria": self.accepted, "undecided": self.undecided,
                "boxes": self.boxes, "time_s": self.time, "tension_mode": self.mode,
                "formulation": self.formulation, "slack_boundaries": self.slack_boundaries}


@dataclass
class DGPResult:
    """Every equilibrium found over the taut sets searched, what stayed undecided, and the reports."""

    robot: str
    lengths: list
    equilibria: list[Equilibrium]
    undecided_boxes: list          # [{"taut": [...], "lo": [...], "hi": [...]}]
    subsets: list[SubsetReport]
    stats: dict = field(default_factory=dict)
    certificate_problems: list = field(default_factory=list)   #: for intervalcdpr.certificate
    #: with ``record_tree``: the run's ``dgp`` certificate (:mod:`solvers.dgp_certificate`)
    certificate: dict | None = None

    @property
    def complete(self) -> bool:
        return all(s.complete for s in self.subsets)

    def to_dict(self) -> dict:
        return {"robot": self.robot, "lengths": [float(v) for v in self.lengths], "complete": self.complete,
                "equilibria": [e.to_dict() for e in self.equilibria],
                "undecided": {"count": len(self.undecided_boxes), "boxes": self.undecided_boxes},
                "subsets": [s.to_dict() for s in self.subsets], "stats": self.stats}
