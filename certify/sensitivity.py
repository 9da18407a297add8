"""Certified kinematic-sensitivity maps of planar and spatial robots; controllable workspace and FKS
of planar robots.

Planar robots with 3 DOF, pose ``(x, y, phi)``, studied at a fixed orientation
``phi`` over boxes of positions ``(x, y)``; spatial robots with 6 DOF and at least 6 cables,
at a fixed orientation ``(rx, ry, rz)`` (degrees, ``R = Rz Ry Rx``; or an orientation box) over
boxes of positions ``(x, y, z)`` (:class:`SpatialKinematics`, :func:`_spatial_bounds`; see the
section *Spatial robots* below). See PROBLEMS.md §6.

Jacobian
--------
With ``A_i`` the base anchor (fixed frame), ``b_i`` the platform anchor
(platform frame), ``r_i = R(phi) b_i`` (from the platform reference point to
``B_i``, fixed-frame axes) and ``n_i = B_i - A_i = p + r_i - A_i``, row ``i``
of ``K`` (``rho = K x``, ``x = [p; phi]``) is::

    [n_ix, n_iy, (r_i x n_i) . k]

**Leg vectors are not normalized by default** (``unit_legs=False``): the rows
are then the Jacobian of ``rho_i^2 / 2``. This is what the figures of
Khalilpour et al. (CableCon 2012) were evidently computed with: with unit
``n_i``, ``sigma_p >= 1`` everywhere (``x = (t, 0, 0)``, ``t = 1/max|n_ix| >= 1``
is feasible), so their ``sigma_d = 0.35`` regions could not exist, while with
non-normalized rows the 3-RPR gives 0.305 / 0.3065 / 0.283 at the origin, which
fits them (PROBLEMS.md §6.4). ``unit_legs=True`` gives the textbook velocity
Jacobian.

Every entry is evaluated as an affine form in ``x, y`` in which each variable
occurs once (``(r x n) . k = r_x y - r_y x + (r_y a_x - r_x a_y)``), so the
(non-unit) interval Jacobian over a box is the exact range up to outward
rounding. ``cos phi``, ``sin phi`` are enclosed from the exact decimal angle.

Indices (Cardou, Bouchard, Gosselin 2010), constraint norm ``c = inf``
-------------------------------------------------------------------------
``sigma_p = max ||p||_f`` and ``sigma_r = max |phi|`` over the polytope
``P = {x : ||K x||_inf <= 1}``; a norm is maximal at a vertex of ``P``.

* Square ``K`` (3 legs): the vertices are ``K^-1 s``, ``s in {+-1}^3``; by the
  symmetry ``x -> -x`` the four with ``s_1 = +1`` suffice. Each is enclosed
  over the box by the verified solver :func:`intervalcdpr.linalg.solve`.
* Redundant ``K`` (4 legs): candidates ``K_S^-1 s`` for every 3-row subset
  ``S`` and ``s in {+-1}^3`` (``s_1 = +1``, same symmetry); the remaining row
  ``w`` decides: *certain* vertex if ``[K_w][v] ⊆ [-1, 1]``, *certainly not*
  if it misses ``[-1, 1]``, *ambiguous* otherwise (the rigorous replacement of
  the paper's midpoint test). Since ``P`` lies inside the square polytope of
  every subset, the max over that subset's four vertices also bounds sigma from above.

Per box ``[B]`` the bounds are (``g_v`` the index norm of candidate ``v``)::

    upper = max over (all vertices | certain ∪ ambiguous) of mag(g_v)   >= max_{B} sigma
    lower = max over (ok vertices  | certain)             of mig(g_v)   <= min_{B} sigma

(``max_i mig``, not the paper's ``min_i mig`` of its eq. 10). In the
redundant case the lower bound also uses the ambiguous and rejected
candidates, scaled back into ``P``: ``v / max(1, |K_w v|)`` lies in ``P``
(``P`` is convex and contains 0), so ``mig(g_v) / max(1, mag([K_w][v]))``
is a sound lower bound; for a certain vertex it is ``mig(g_v)``. This
matters at symmetric poses, where vertices are degenerate (four active
constraints, ``|K_w v| = 1`` exactly) and never *certain*. A failed
verified solve makes ``upper = inf`` (the box may contain a singular pose)
and drops that candidate from ``lower``.

Two refinements keep the bounds tight (both sound, see the functions):

* a centred (mean-value) form of every candidate, ``v(p_m) + [dv/dp]([p] - p_m)``
  with ``[dv/dp]`` from a second verified solve (``dK/dp`` is constant for
  non-unit rows), intersected with the plain enclosure (:class:`_Vertices`);
  the same for ``K_w v``;
* a lower bound that needs no verified solve, so that boxes across or near a
  singularity are still proven OUT: for any float ``v``,
  ``v / max(1, mag([K] v))`` is feasible at every pose of the box
  (:func:`_point_lower`).

Spatial robots
--------------
Rows ``[n_i, r_i x n_i]`` (``x = [p; omega]``), square (m = 6) or redundant (m > 6) ``K``, unit or
non-normalized legs (non-normalized by default, as for planar robots). Per box and per 6-row
subset ``S`` a verified enclosure of ``K_S^-1`` (a second-order Taylor form about the box centre,
which is exact up to a Neumann remainder because ``K`` is affine in ``p``, with the verified solve
over the box where that form does not apply: :class:`InverseVertices`). Upper bounds by LP
duality, ``max_P |x_j| = min_S ||K_S^-T e_j||_1`` (f = inf) and the same along a cover of the
directions (f = 2); candidate vertices ``K_S^-1 s`` with the rigorous feasibility test of the
redundant case (and a bounding-box exclusion); lower bounds from float points proven feasible at
every pose of the box. Per-box costs (2 cores shared): about 3 ms (f = inf) and 8 ms (f = 2) for
an 8-cable robot (28 subsets), much less with 6 cables. Not for spatial robots: the controllable
workspace (``--controllable``) and the singularity circle.

Design index
------------
:func:`design_index` encloses ``sigma* = max over a domain of sigma``, the
smallest ``sigma_d`` whose criterion holds on the whole domain, by interval
branch and bound: ``lower`` is a per-box lower bound reached on a box inside
the domain (so ``sigma >= lower`` somewhere: no smaller ``sigma_d`` covers the
domain); ``upper`` is the largest per-box upper bound over a cover of the
domain (so ``sigma <= upper`` everywhere: ``sigma_d = upper`` covers it).

Controllable workspace
----------------------
For ``m = n + 1 = 4`` cables the structure matrix ``A`` (3 x 4) has the
wrenches as columns; the pose is wrench-closure iff the signed maximal minors
``(-1)^k det A^(k)`` (the components of the null vector of ``A``) all have the
same strict sign. Scaling a column by a positive factor (unit vs non-unit
wrench) or negating all columns does not change that, so the test uses the
non-unit columns ``[n_i; (r_i x n_i) . k]``. Interval verdict: IN if all
minors are certainly of one strict sign, OUT if two are certainly of opposite
strict signs, else UNKNOWN. FKS = controllable AND ``sigma <= sigma_d``.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from intervalcdpr.paver import PavingVerdict

from .kinematics import PlanarKinematics, SpatialKinematics, make_kinematics  # noqa: F401  (part of this API)
from .sensitivity_bounds import (INDICES, NORMS, controllable_verdict, float_controllable,  # noqa: F401
                                 float_sensitivity, sensitivity_bounds, signed_minors, validate_index)

__all__ = [
    "INDICES", "NORMS", "PlanarKinematics", "SpatialKinematics", "make_kinematics", "SensitivityClassifier", "ControllableClassifier",
    "sensitivity_bounds", "signed_minors", "controllable_verdict", "float_sensitivity", "float_controllable",
    "singularity_circle_radius", "default_domain", "sensitivity_map", "SensitivityMap",
    "design_index", "DesignIndex", "bound_grid", "BOUND_GRID_MAX",
]


# ----------------------------------------------------------------------------
# classifiers for the Paver
# ----------------------------------------------------------------------------

#: at most this many boxes' bounds are kept by a classifier for :meth:`SensitivityClassifier.cached_bounds`
_MEMO_MAX = 400_000


def _box_keys(lo, hi):
    """One bytes key per box (its ``lo`` and ``hi`` floats)."""
    a = np.ascontiguousarray(np.concatenate([np.asarray(lo, np.float64), np.asarray(hi, np.float64)], axis=1))
    return [r.tobytes() for r in a]


class SensitivityClassifier:
    """IN if ``upper <= sigma_d``, OUT if ``lower > sigma_d``; with ``controllable`` the FKS:
    IN iff both IN, OUT if either OUT."""

    def __init__(self, robot, phi_deg: float, index: str = "point", norm: str = "inf", sigma_d: float = 0.35,
                 unit_legs: bool = False, controllable: bool = False):
        validate_index(index, norm)
        if not (math.isfinite(sigma_d) and sigma_d > 0):
            raise ValueError(f"sigma_d must be a positive number, got {sigma_d}")
        self.kin = make_kinematics(robot, phi_deg, unit_legs)
        if controllable and self.kin.n != 3:
            raise ValueError(f"controllable workspace: only planar robots are supported ({robot.name} is spatial)")
        if controllable and self.kin.m != 4:
            raise ValueError(f"controllable workspace needs n + 1 = 4 cables, {robot.name} has {robot.m}")
        self.index, self.norm, self.sigma_d = index, norm, float(sigma_d)
        self.controllable = bool(controllable)

    def bounds(self, lo, hi):
        """:func:`sensitivity_bounds` of the boxes (certified ``lower <= sigma <= upper`` on each)."""
        return sensitivity_bounds(self.kin, lo, hi, self.index, self.norm)

    def _remember(self, lo, hi, lower, upper) -> None:
        memo = self.__dict__.setdefault("_memo", {})
        if len(memo) + len(lo) <= _MEMO_MAX:
            memo.update(zip(_box_keys(lo, hi), zip(lower.tolist(), upper.tolist())))

    def cached_bounds(self, lo, hi):
        """:meth:`bounds`, reusing the values computed while classifying the same boxes (bitwise equal
        ``lo``, ``hi``) in this process; the others are computed."""
        lo, hi = np.atleast_2d(lo), np.atleast_2d(hi)
        memo = getattr(self, "_memo", {})
        lower, upper = np.empty(len(lo)), np.empty(len(lo))
        miss = []
        for i, k in enumerate(_box_keys(lo, hi)):
            hit = memo.get(k)
            if hit is None:
                miss.append(i)
            else:
                lower[i], upper[i] = hit
        if miss:
            lower[miss], upper[miss] = self.bounds(lo[miss], hi[miss])
        return lower, upper

    def _sigma_verdict(self, lo, hi) -> np.ndarray:
        lower, upper = self.bounds(lo, hi)
        self._remember(lo, hi, lower, upper)
        v = np.full(len(lower), PavingVerdict.UNKNOWN, dtype=np.int8)
        v[upper <= self.sigma_d] = PavingVerdict.INNER
        v[lower > self.sigma_d] = PavingVerdict.OUTER
        return v

    def classify(self, lo, hi) -> np.ndarray:
        lo, hi = np.atleast_2d(lo), np.atleast_2d(hi)
        if not self.controllable:
            return self._sigma_verdict(lo, hi)
        c = controllable_verdict(self.kin, lo, hi)
        v = np.full(len(lo), PavingVerdict.OUTER, dtype=np.int8)
        todo = np.flatnonzero(c != PavingVerdict.OUTER)      # OUT if either is OUT: skip the sensitivity
        if todo.size:
            sv = self._sigma_verdict(lo[todo], hi[todo])
            ct = c[todo]
            v[todo] = np.where((sv == PavingVerdict.INNER) & (ct == PavingVerdict.INNER), PavingVerdict.INNER,
                               np.where(sv == PavingVerdict.OUTER, PavingVerdict.OUTER, PavingVerdict.UNKNOWN))
        return v

    def describe(self) -> dict:
        if self.kin.n != 3:
            return {"robot": self.kin.robot_name, "orientation_deg": self.kin.phi_deg,
                    "orientation_convention": "R = Rz(rz) Ry(ry) Rx(rx), degrees (intervals: orientation box)",
                    "index": self.index, "norm": self.norm, "sigma_d": self.sigma_d, "unit_legs": self.kin.unit_legs,
                    "controllable": self.controllable}
        return {"robot": self.kin.robot_name, "phi_deg": self.kin.phi_deg, "index": self.index, "norm": self.norm,
                "sigma_d": self.sigma_d, "unit_legs": self.kin.unit_legs, "controllable": self.controllable}


class ControllableClassifier:
    """The controllable (wrench-closure) workspace alone."""

    def __init__(self, robot, phi_deg: float):
        self.kin = PlanarKinematics(robot, phi_deg, False)
        if self.kin.m != 4:
            raise ValueError(f"controllable workspace needs n + 1 = 4 cables, {robot.name} has {robot.m}")

    def classify(self, lo, hi) -> np.ndarray:
        return controllable_verdict(self.kin, lo, hi)


# ----------------------------------------------------------------------------
# geometry helpers
# ----------------------------------------------------------------------------

def singularity_circle_radius(robot, phi_deg: float) -> float | None:
    """Radius of the singularity circle of a symmetric 3-RPR (base and platform equilateral,
    same angular placement): ``sqrt(Ra^2 + Rb^2 - 2 Ra Rb cos phi)``; None for other robots."""
    if robot.m != 3 or robot.dof != 3:
        return None
    a, b = robot.base_points(), robot.platform_points()
    ra, rb = np.hypot(*a.T), np.hypot(*b.T)
    if np.ptp(ra) > 1e-12 * ra.max() or np.ptp(rb) > 1e-12 * rb.max() or ra.min() == 0 or rb.min() == 0:
        return None
    ta, tb = np.arctan2(a[:, 1], a[:, 0]), np.arctan2(b[:, 1], b[:, 0])
    if np.any(np.abs(np.angle(np.exp(1j * (ta - tb)))) > 1e-9):
        return None
    d = np.sort(np.mod(ta - ta[0], 2 * np.pi))
    if np.any(np.abs(np.diff(np.append(d, 2 * np.pi)) - 2 * np.pi / 3) > 1e-9):
        return None
    Ra, Rb = float(ra[0]), float(rb[0])
    return math.sqrt(Ra * Ra + Rb * Rb - 2 * Ra * Rb * math.cos(math.radians(phi_deg)))


def default_domain(robot, phi_deg) -> tuple[np.ndarray, np.ndarray]:
    """Planar: square centred at the centroid of the base anchors, reaching 10 % beyond the farthest of
    the base anchors and of the positions where a leg has zero length (``A_i - R(phi) b_i``; for the
    symmetric 3-RPR these lie on the singularity circle, which the square then contains).
    Spatial: the bounding box of the base anchors (as :func:`certify.wfw.default_domain`)."""
    a, b = robot.base_points(), robot.platform_points()
    if robot.dof == 6:
        return a.min(axis=0), a.max(axis=0)
    c, s = math.cos(math.radians(phi_deg)), math.sin(math.radians(phi_deg))
    z = a - np.stack([c * b[:, 0] - s * b[:, 1], s * b[:, 0] + c * b[:, 1]], axis=1)
    centre = a.mean(axis=0)
    half = 1.1 * max(float(np.max(np.hypot(*(np.concatenate([a, z]) - centre).T))), 1e-3)
    return centre - half, centre + half


# ----------------------------------------------------------------------------
# maps
# ----------------------------------------------------------------------------

@dataclass
class SensitivityMap:
    """A paving plus per-box certified bounds ``[lower, upper]`` of the index on each of its boxes."""

    paving: object
    classifier: SensitivityClassifier
    domain: tuple
    bounds: dict = field(default_factory=dict)   # kind -> (lower, upper)
    elapsed: float = 0.0
    eps: float | None = None
    extra: dict = field(default_factory=dict)    # merged into the JSON sidecar

    def index_enclosure(self) -> tuple[float, float]:
        """Certified enclosure of ``max sigma`` over the domain from the paving's boxes (complete runs only)."""
        lows = [b[0] for b in self.bounds.values() if len(b[0])]
        ups = [b[1] for b in self.bounds.values() if len(b[1])]
        if not lows or not self.paving.complete:
            return 0.0, np.inf
        return float(max(l.max() for l in lows)), float(max(u.max() for u in ups))

    def sidecar(self) -> dict:
        lo, hi = self.domain
        l, u = self.index_enclosure()
        return {"analysis": "fks" if self.classifier.controllable else "kinematic-sensitivity",
                **self.classifier.describe(), "domain_lo": list(map(float, lo)), "domain_hi": list(map(float, hi)),
                "eps": self.eps, "elapsed_s": self.elapsed,
                "sigma_max_over_domain": [l, u],
                "verdicts": {"inner": "every pose satisfies the criterion (sigma <= sigma_d [and controllable])",
                             "outer": "no pose satisfies it", "boundary": "undecided at eps"},
                **self.extra}

    def save(self, path: str) -> None:
        """NPZ with the workspace paving's keys plus ``{inner,outer,boundary}_sigma_{lower,upper}``; JSON sidecar."""
        import json
        import os

        from intervalcdpr.jsonio import json_default as _json_default
        from intervalcdpr.paver import atomic_write_npz, atomic_write_text

        arrays = self.paving.arrays()
        for kind, (l, u) in self.bounds.items():
            arrays[f"{kind}_sigma_lower"] = l
            arrays[f"{kind}_sigma_upper"] = u
        meta = self.sidecar()
        meta.update(self.paving.summary())
        atomic_write_npz(path, arrays)
        atomic_write_text(os.path.splitext(path)[0] + ".json", json.dumps(meta, indent=2, default=_json_default))


def sensitivity_map(robot, phi_deg: float, index: str = "point", norm: str = "inf", sigma_d: float = 0.35,
                    domain=None, eps: float = 0.05, unit_legs: bool = False, controllable: bool = False,
                    backend: str = "serial", n_jobs: int = 2, scheduler=None, time_limit=None,
                    progress=None, checkpoint: str | None = None, max_boxes: int | None = None,
                    client=None) -> SensitivityMap:
    """Pave ``domain`` (``(lo, hi)`` of the positions; default :func:`default_domain`) into boxes proven
    ``sigma <= sigma_d`` (inner), proven ``sigma > sigma_d`` (outer) and boundary boxes, with per-box bounds.

    ``checkpoint``: a directory where finished chunks of the paving are kept
    (:func:`intervalcdpr.parallel.run`); a run stopped by ``time_limit`` or killed, started again with
    the same directory and settings, resumes there and gives the same boxes as an uninterrupted run."""
    from intervalcdpr.parallel import PaveJob, fingerprint_of, run
    from intervalcdpr.paver import Paver

    clf = SensitivityClassifier(robot, phi_deg, index, norm, sigma_d, unit_legs, controllable)
    if domain is None:
        domain = default_domain(robot, phi_deg)
    lo, hi = (np.asarray(d, dtype=np.float64).reshape(clf.kin.npos) for d in domain)
    t0 = time.perf_counter()
    fp = fingerprint_of("sensitivity", clf.describe(), robot.base_points().tolist(), robot.platform_points().tolist())
    paving = run(PaveJob(Paver(clf, eps), fp), lo, hi, backend=backend, n_jobs=n_jobs, scheduler=scheduler,
                 client=client, time_limit=time_limit, max_boxes=max_boxes, progress=progress,
                 checkpoint=checkpoint)
    bounds = {}
    for kind in ("inner", "outer", "boundary"):
        blo, bhi = getattr(paving, f"{kind}_lo"), getattr(paving, f"{kind}_hi")
        bounds[kind] = clf.cached_bounds(blo, bhi) if len(blo) else (np.empty(0), np.empty(0))
    return SensitivityMap(paving, clf, (lo, hi), bounds, time.perf_counter() - t0, eps)


# ----------------------------------------------------------------------------
# design index
# ----------------------------------------------------------------------------

@dataclass
class DesignIndex:
    """Certified enclosure of ``sigma* = max over the domain of sigma``: ``lower <= sigma* <= upper``.

    ``upper`` is the smallest sigma_d this run proves sufficient (every box of
    the final cover has ``upper bound <= upper``, so the map with ``sigma_d =
    upper`` is all inner); no ``sigma_d < lower`` can cover the domain (a box
    with ``lower bound = lower`` has ``sigma >= lower`` at all its points).
    """

    lower: float
    upper: float
    argmax_lo: np.ndarray
    argmax_hi: np.ndarray
    boxes: int
    complete: bool


def design_index(robot, phi_deg: float, index: str = "point", norm: str = "inf", domain=None,
                 unit_legs: bool = False, eps: float = 1e-3, rtol: float = 1e-3,
                 max_boxes: int = 200_000) -> DesignIndex:
    """Interval branch-and-bound maximization of sigma over ``domain``.

    Keeps ``L`` = best certified lower bound; boxes with ``upper <= L`` are
    dropped (they cannot raise the maximum above ``L``); the others are
    bisected until ``upper - L <= rtol * L`` or their width is ``<= eps``.
    The answer ``[L, max(L, max upper of the kept boxes)]`` is certified.
    """
    kin = make_kinematics(robot, phi_deg, unit_legs)
    if domain is None:
        domain = default_domain(robot, phi_deg)
    lo, hi = (np.asarray(d, dtype=np.float64).reshape(1, kin.npos) for d in domain)
    L = 0.0
    done_upper = -np.inf
    best = (lo[0], hi[0])
    boxes = 0
    complete = True
    while len(lo):
        if boxes >= max_boxes:
            complete = False
            break
        low, up = sensitivity_bounds(kin, lo, hi, index, norm)
        boxes += len(lo)
        i = int(np.argmax(low))
        if low[i] > L:
            L = float(low[i])
            best = (lo[i].copy(), hi[i].copy())
        keep = up > L * (1 + rtol)
        small = np.all(hi - lo <= eps, axis=1)
        stop = keep & small
        if stop.any():
            done_upper = max(done_upper, float(up[stop].max()))
        split = keep & ~small
        if (~keep).any():   # dropped: sigma <= up on them
            done_upper = max(done_upper, float(up[~keep].max()))
        lo, hi = lo[split], hi[split]
        if len(lo):
            w = hi - lo
            k = np.argmax(w, axis=1)
            m = 0.5 * (lo[np.arange(len(lo)), k] + hi[np.arange(len(lo)), k])
            lo2, hi2 = lo.copy(), hi.copy()
            hi[np.arange(len(lo)), k] = m
            lo2[np.arange(len(lo2)), k] = m
            lo, hi = np.concatenate([lo, lo2]), np.concatenate([hi, hi2])
    U = np.inf if not complete else max(L, done_upper)
    return DesignIndex(L, U, best[0], best[1], boxes, complete)


#: most cells of a bound map (memory and time: about 10^5 boxes per second for planar robots)
BOUND_GRID_MAX = 250_000


def bound_grid(kin, domain, cell: float, index: str = "point", norm: str = "inf", slice_z: float | None = None):
    """Certified bounds of sigma on a uniform grid of boxes of side ``cell`` covering ``domain``
    (planar; spatial: the layer of boxes ``z in [slice_z - cell/2, slice_z + cell/2]``).
    Returns ``(lo, hi, lower, upper)`` with ``lower <= sigma <= upper`` on each box."""
    dlo, dhi = np.asarray(domain[0], float), np.asarray(domain[1], float)
    nx, ny = (max(1, int(np.ceil((dhi[k] - dlo[k]) / cell))) for k in (0, 1))
    if nx * ny > BOUND_GRID_MAX:
        raise ValueError(f"bound map: {nx} x {ny} cells is too fine (cell {cell:g}); use a larger cell")
    xs, ys = np.linspace(dlo[0], dhi[0], nx + 1), np.linspace(dlo[1], dhi[1], ny + 1)
    X0, Y0 = np.meshgrid(xs[:-1], ys[:-1], indexing="ij")
    X1, Y1 = np.meshgrid(xs[1:], ys[1:], indexing="ij")
    lo = np.stack([X0.ravel(), Y0.ravel()], 1)
    hi = np.stack([X1.ravel(), Y1.ravel()], 1)
    if len(dlo) == 3:
        zc = 0.5 * (dlo[2] + dhi[2]) if slice_z is None else slice_z
        lo = np.hstack([lo, np.full((len(lo), 1), zc - cell / 2)])
        hi = np.hstack([hi, np.full((len(hi), 1), zc + cell / 2)])
    lower, upper = sensitivity_bounds(kin, lo, hi, index, norm)
    return lo, hi, lower, upper
