"""Certified wrench-feasible workspace (WFW) at constant orientation (PROBLEMS.md §5).

Convention (fixed for the whole API)
------------------------------------
Cable ``i`` pulls the platform from its anchor ``B_i`` toward its exit point
``A_i`` with tension ``tau_i`` in ``[tmin_i, tmax_i]``. Its unit wrench is::

    w_i = [u_i ; (R b_i) x u_i],   u_i = (a_i - x - R b_i) / |a_i - x - R b_i|

(planar: ``(R b_i) x u_i`` is the scalar ``r_x u_y - r_y u_x``; wrench
components ``(fx, fy, mz)``, spatial ``(fx, fy, fz, mx, my, mz)``, moments
about the platform's reference point, base-frame components). The cables must
*balance* the external wrench applied to the platform::

    W(x) tau + w_ext = 0,

so a pose ``x`` is in the WFW of a required set ``W_r`` of external wrenches
when ``-w_ext`` is in the available wrench set ``AWS(x) = {W tau}`` for every
``w_ext`` in ``W_r``; by convexity it is enough to check the vertices of
``W_r``. Gravity of a payload of mass ``M`` is the external wrench
``fz = -9.81 M``.

Certificate (§5.3 (a), hyperplane shifting)
-------------------------------------------
For a box of positions ``[x]`` (orientation fixed; base/platform anchors may
be intervals, i.e. uncertain geometry), the wrench matrix is enclosed with
the outward-rounded kernels of :mod:`intervalcdpr.interval`, using the
non-normalized columns ``l_i = [a_i - x - r_i ; r_i x (a_i - x)]``
(``r_i = R b_i``; ``r x r = 0`` is used symbolically to cut a dependency) and
the scaled tension bounds ``tau_i / L_i`` (``L_i = |a_i - x - r_i|``): every
inequality below is the normalized one multiplied by a positive factor. For
each (n-1)-subset ``I`` of columns the normal ``c_I`` (generalized cross
product, ``c_I . y = det[W_I, y]``) is computed by batched Laplace expansion
of all minors (shared sub-minors), ``a_j = c_I . w_j`` (these are the n x n
minors of ``W``, so they also give the rank certificate), and
``h+_I = sum_j max(a_j,0) tmax_j + min(a_j,0) tmin_j``,
``h-_I = sum_j min(a_j,0) tmax_j + max(a_j,0) tmin_j``.

* INNER: every ``L_i > 0`` on the box, some n x n minor excludes 0 (rank n
  on the whole box), and for every ``I`` and every vertex ``v`` of ``-W_r``:
  ``sup(c_I . v) <= inf(h+_I)`` and ``inf(c_I . v) >= sup(h-_I)``.
  Then every pose (and every geometry) in the box is wrench-feasible.
* OUTER: some ``I`` and ``v`` with ``inf(c_I . v) > sup(h+_I)`` or
  ``sup(c_I . v) < inf(h-_I)``: each half-space contains ``AWS(x)`` at every
  pose of the box, so ``-v`` is not balanced anywhere in it.
* UNKNOWN otherwise.

Mean-value refinement: the columns are affine in the position, so the
minors are polynomials in it; their gradients over the box are enclosed by
forward differentiation of the same Laplace expansion, and the natural
enclosures of ``c_I`` and ``a_j`` are intersected with the mean-value forms
``f(mid) + f'([x]) ([x] - mid)`` (this took IPAnema 1 from about 0 to 97 % of
its feasible volume certified at eps = 0.025 m, see benchmarks/bench_wfw.py).

``c_I . v`` (interval vector times float vertices) is evaluated with two
float matrix products and an a-priori rounding-error bound
(``gamma_{2n} * sum |terms|``, Higham Th. 3.5, valid for any summation order
and FMA) plus a tiny absolute term for underflow; everything else goes
through the interval kernels.

Orientation boxes (§5.1)
------------------------
The rotation may be an interval (planar ``phi in [a, b]``; spatial one interval per angle):
:func:`rotation_enclosure` encloses ``R`` with the interval sin/cos kernels and the classifier
uses the interval ``r_i = R b_i`` everywhere (the mean-value form is taken in the position only,
with ``r`` as an interval parameter), so INNER means every pose of ``[p] x [phi]`` is
wrench-feasible and OUTER that none is. :class:`OrientationWFWClassifier` builds the
total-orientation (for every phi) and maximal-orientation (for some phi) workspaces over
position boxes from an adaptively bisected cover of the orientation box (``wfw --orientation
box:phi=[a,b] --orientation-mode total|maximal``; ``--certificate`` writes a ``wfw-paving``
certificate of ``kind_version`` 2, see :mod:`intervalcdpr.certificate`).

Second test (§5.3 (c)): ``WFWClassifier(..., test="margin")`` encloses the capacity margin
(:meth:`WFWClassifier.capacity_margin`, unit columns, natural extension) and certifies INNER
when its lower bound is >= 0 (with the rank certificate), OUTER when its upper bound is < 0;
it is a cross-check of the hyperplane test (``test="hyperplane"``, the default).

Third test (straight cables): ``test="witness"``. At each box centre the float hyperplane test
(:meth:`WFWClassifier._centre_facets`, every facet normal of the available wrench set) decides
which claim to try. Feasible centre: INNER by tension witnesses affine in the target (free scaled
tensions ``sig_F(T) = sig_F^c + Phi (T - T_c)`` from :func:`affine_margin_tensions`; the basis
tensions of the centre target and of each unit direction enclosed over the box by a second-order
form and combined per vertex, :meth:`WFWClassifier._witness_inner`). Infeasible centre: OUTER by the
most violated facet normal, its support enclosed over the box (:meth:`WFWClassifier._normal_outer`).
A float first-order estimate skips the proofs that cannot succeed (``witness_screen``). By default
the float heuristics and both proofs run box by box in compiled code (:mod:`certify.wfw_kernels`,
``WFWClassifier.witness_kernel``; the proofs with the outward-rounded scalar kernels of
:mod:`intervalcdpr.compiled`); ``witness_kernel = "numpy"`` is the batched reference.

Sagging cables (``cable_model="parabolic"``, spatial robots, PROBLEMS.md §7.2)
-----------------------------------------------------------------------------
Each cable acts like a straight one along its chord with the *chord tension* ``tau_i``, plus
half its weight ``w_i L_i / 2`` hanging at ``B_i`` (``w_i = mass_per_length_i * 9.81``). So the
wrench matrix stays the chord one, the half-weights join the external wrench (a pose-dependent
shift of the vertices: ``W tau = -w_ext - w_sag(x)``, ``w_sag = -sum_i (w_i L_i / 2) [z ; r_i x z]``)
and the tension limits ``[tmin, tmax]``, which hold for the tension at the winch end ``A_i``,
become pose-dependent chord-tension bounds
(:func:`intervalcdpr.cables.parabolic_chord_tension_bounds_enclosure`; the horizontal force
``H_i = tau_i cos(beta0_i) >= 0``). The hyperplane test is unchanged otherwise: INNER uses the
inner chord-tension interval (certified admissible at every pose of the box) and requires
``2 tmax > w xb`` and a nonempty interval on the whole box; OUTER uses the outer hull. Both the
shift and the bounds are enclosed over the box with the interval kernels (natural extension).

Sagging cables (``cable_model="catenary"``: inextensible catenaries, spatial robots, §7.4)
------------------------------------------------------------------------------------------
Cable ``i`` pulls the platform with ``tau_i u_i - sigma_i z`` (chord tension ``tau = H L / xb`` along
the chord, ``sigma = V_B - tau zb / L`` down at ``B_i``; the parabola has ``sigma = w L / 2``). The
catenary's ``sigma`` depends on ``tau``; :func:`intervalcdpr.cables.catenary_force_sets_enclosure`
encloses, per cable and box, an inner set and an outer set of ``(tau, sigma)`` with the winch-end
tension in ``[tmin, tmax]`` and ``H > 0``. What is proven:

* INNER: for every pose of the box and every external wrench of the required set (the convex hull of
  the vertices), there are catenaries with ``H_i > 0`` and winch-end tensions in ``[tmin, tmax]``
  that balance it. The hyperplane test holds with the inner chord-tension intervals and with the
  target ``-w_ext + sum_i sigma_i [z ; r_i x z]`` for every ``sigma`` of the enclosure; so for every
  ``sigma`` there are tensions in the intervals balancing it, a continuous selection of them (the
  solution sets are polyhedra with a fixed matrix, Lipschitz in the right-hand side: Walkup & Wets
  1969) composed with ``tau -> sigma(tau)`` maps the ``sigma`` box into itself, and Brouwer's
  fixed point is a catenary equilibrium.
* OUTER: some direction ``c`` (a chord facet normal or a signed coordinate axis of the wrench space)
  and vertex ``v`` have ``c . v`` above the support ``sum_i max (c . u_i tau - (c . [z ; r_i x z]) sigma)``
  of the cables' outer sets. The outer sets include the deep-sag branch (``k = w xb / (2H) >= 1``: a
  cable may hang far below its winch and pull its anchor down with up to ``tmax + w zb``), which the
  parabola does not have: the catenary's OUTER set is smaller, and the parabola's OUTER boxes may hold
  admissible catenaries (tests/test_wfw_sagging.py finds them).

Elastic cables (a ``stiffness`` in the robot file) are not certified with this model.

The independent check is an LP (:func:`certify.wfw_reference.lp_margin`, scipy HiGHS) on the float
wrench matrix at single poses; :func:`certify.wfw_reference.mc_volume` uses it for a Monte-Carlo
estimate of the true WFW volume.
"""
from __future__ import annotations

import itertools
import math

import numpy as np

from intervalcdpr import interval as ia
from intervalcdpr import linalg
from intervalcdpr.cables import (CABLE_MODELS, GRAVITY, CatenaryForceSets, catenary_force_sets_enclosure,
                                 parabolic_chord_tension_bounds_enclosure)
from intervalcdpr.paver import Paver, PavingVerdict
from intervalcdpr.rounding import enclose_real, up_mul_nonneg, up_sum_nonneg

from .options import WRENCH_NAMES

__all__ = ["WFWClassifier", "OrientationWFWClassifier", "wrench_box_vertices", "rotation_enclosure", "rotation_matrix", "wrench_matrix",
           "wfw_paving", "default_domain", "affine_margin_tensions", "WFW_TESTS",
           "WRENCH_NAMES"]

_U = 2.0 ** -53
#: the certification tests of :class:`WFWClassifier` (module docstring)
WFW_TESTS = ("hyperplane", "margin", "witness")
_INNER, _OUTER, _UNKNOWN = int(PavingVerdict.INNER), int(PavingVerdict.OUTER), int(PavingVerdict.UNKNOWN)


# ----------------------------------------------------------------------------
# geometry helpers
# ----------------------------------------------------------------------------

def _deg_to_rad(deg):
    """Outward enclosure of ``deg * pi / 180`` (``deg`` a float or an interval ``(lo, hi)``)."""
    if np.ndim(deg) == 0:
        dlo = dhi = np.array([float(deg)])
    else:
        dlo, dhi = np.array([float(deg[0])]), np.array([float(deg[1])])
        if not dlo[0] <= dhi[0]:
            raise ValueError(f"rotation: empty angle interval [{dlo[0]:g}, {dhi[0]:g}]")
    lo, hi = ia.mul(dlo, dhi, np.array([ia.PI[0]]), np.array([ia.PI[1]]))
    return ia.div(lo, hi, np.array([180.0]), np.array([180.0]))


def _angle_items(angles, dim):
    """Angles as a list of floats or ``(lo, hi)`` pairs, or ``None`` if not an angle spec."""
    arr = np.asarray(angles, dtype=float)
    want = 1 if dim == 2 else 3
    if arr.ndim <= 1 and arr.size == want:
        return [float(v) for v in np.atleast_1d(arr)]
    if dim == 2 and arr.shape in ((2,), (1, 2)):
        return [tuple(arr.reshape(2))]
    if arr.ndim == 2 and arr.shape == (want, 2):
        return [tuple(r) if r[0] != r[1] else float(r[0]) for r in arr]
    return None


def _imatmul(alo, ahi, blo, bhi):
    """Interval product of small matrices ``(p, q) @ (q, r)`` with the kernels."""
    p, q = alo.shape
    r = blo.shape[1]
    lo, hi = np.zeros((p, r)), np.zeros((p, r))
    for k in range(q):
        plo, phi = ia.mul(alo[:, k:k + 1], ahi[:, k:k + 1], blo[k:k + 1, :], bhi[k:k + 1, :])
        lo, hi = ia.add(lo, hi, plo, phi) if k else (plo, phi)
    return lo, hi


def rotation_enclosure(dof: int, rotation=None) -> tuple[np.ndarray, np.ndarray]:
    """Interval enclosure ``(Rlo, Rhi)`` of the platform rotation.

    ``rotation``: ``None`` (identity); planar: ``phi`` in degrees, or an interval ``(phi_lo,
    phi_hi)`` (degrees: the enclosure of ``{R(phi) : phi in [phi_lo, phi_hi]}`` with the interval
    sin/cos kernels); spatial: ``(rx, ry, rz)`` in degrees, ``R = Rz(rz) @ Ry(ry) @ Rx(rx)``
    (fixed-axis x, then y, then z), each angle a float or an interval (an array of shape
    ``(3, 2)``); or a float matrix (taken as exact); or a pair ``(Rlo, Rhi)``.
    """
    dim = 3 if dof == 6 else 2
    if rotation is None:
        e = np.eye(dim)
        return e, e.copy()
    if isinstance(rotation, tuple) and len(rotation) == 2 and np.ndim(rotation[0]) == 2:
        return np.asarray(rotation[0], float), np.asarray(rotation[1], float)
    arr = np.asarray(rotation, dtype=float)
    if arr.ndim == 2 and arr.shape == (dim, dim) and not (dim == 2 and arr.shape == (1, 2)):
        return arr.copy(), arr.copy()
    angles = _angle_items(rotation, dim)
    if angles is None:
        if dim == 2:
            raise ValueError("rotation: a planar robot takes one angle phi or an interval (phi_lo, phi_hi) "
                             "(degrees)")
        raise ValueError("rotation: a spatial robot takes three angles rx, ry, rz (degrees; each a float or "
                         "an interval), or a 3x3 matrix")
    if dim == 2:
        tlo, thi = _deg_to_rad(angles[0])
        clo, chi = ia.cos(tlo, thi)
        slo, shi = ia.sin(tlo, thi)
        return (np.array([[clo[0], -shi[0]], [slo[0], clo[0]]]),
                np.array([[chi[0], -slo[0]], [shi[0], chi[0]]]))
    mats = []
    for axis, ang in zip(range(3), angles):
        tlo, thi = _deg_to_rad(ang)
        clo, chi = ia.cos(tlo, thi)
        slo, shi = ia.sin(tlo, thi)
        lo, hi = np.eye(3), np.eye(3)
        j, k = [(1, 2), (0, 2), (0, 1)][axis]
        sgn = -1.0 if axis == 1 else 1.0   # Ry has +sin above the diagonal
        lo[j, j] = lo[k, k] = clo[0]
        hi[j, j] = hi[k, k] = chi[0]
        # [[c, -s], [s, c]] in (j, k) for x and z; [[c, s], [-s, c]] for y
        if sgn > 0:
            lo[j, k], hi[j, k] = -shi[0], -slo[0]
            lo[k, j], hi[k, j] = slo[0], shi[0]
        else:
            lo[j, k], hi[j, k] = slo[0], shi[0]
            lo[k, j], hi[k, j] = -shi[0], -slo[0]
        mats.append((lo, hi))
    (xlo, xhi), (ylo, yhi), (zlo, zhi) = mats
    tlo, thi = _imatmul(ylo, yhi, xlo, xhi)
    return _imatmul(zlo, zhi, tlo, thi)


def rotation_matrix(dof: int, rotation=None) -> np.ndarray:
    """A float rotation matrix (the midpoint of :func:`rotation_enclosure`)."""
    lo, hi = rotation_enclosure(dof, rotation)
    return ia.mid(lo, hi)


def wrench_box_vertices(lo, hi) -> np.ndarray:
    """The distinct vertices of the box ``[lo, hi]`` (degenerate components give one value)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    if lo.shape != hi.shape or lo.ndim != 1:
        raise ValueError("wrench box: lo and hi must be vectors of the same length")
    if np.any(lo > hi) or not np.all(np.isfinite(lo) & np.isfinite(hi)):
        raise ValueError("wrench box: empty or unbounded (a lower bound exceeds an upper bound)")
    choices = [sorted({a, b}) for a, b in zip(lo, hi)]
    return np.array(list(itertools.product(*choices)), dtype=float)


def wrench_matrix(robot, x, rotation=None, base=None, platform=None) -> np.ndarray:
    """Float unit wrench matrices ``W`` (N, n, m) at the poses ``x`` (N, dim) (nearest floats)."""
    x = np.atleast_2d(np.asarray(x, float))
    a = robot.base_points() if base is None else np.asarray(base, float)
    b = robot.platform_points() if platform is None else np.asarray(platform, float)
    R = rotation_matrix(robot.dof, rotation)
    r = b @ R.T                                           # (m, dim)
    l = a[None] - x[:, None, :] - r[None]                 # (N, m, dim)
    u = l / np.linalg.norm(l, axis=2, keepdims=True)
    if robot.dof == 3:
        mom = (r[None, :, 0] * u[..., 1] - r[None, :, 1] * u[..., 0])[..., None]
    else:
        mom = np.cross(np.broadcast_to(r[None], u.shape), u)
    return np.concatenate([u, mom], axis=2).transpose(0, 2, 1)


# ----------------------------------------------------------------------------
# the classifier
# ----------------------------------------------------------------------------

def _pos(lo, hi):
    return np.maximum(lo, 0.0), np.maximum(hi, 0.0)


def _negpart(lo, hi):
    return np.minimum(lo, 0.0), np.minimum(hi, 0.0)


def _sum_terms(lo, hi, axis=-1):
    """Interval sum along ``axis`` with the ``add`` kernel (few terms)."""
    lo, hi = np.moveaxis(lo, axis, 0), np.moveaxis(hi, axis, 0)
    slo, shi = lo[0], hi[0]
    for t in range(1, lo.shape[0]):
        slo, shi = ia.add(slo, shi, lo[t], hi[t])
    return slo, shi


class _MinorPlan:
    """Index tables for the batched Laplace expansion of all minors needed by the normals.

    Level ``k`` holds ``det(W[S, p])`` for every column prefix ``p`` (length k) of the
    (n-1)-subsets and every row subset ``S`` (size k), expanded along the last column.
    """

    def __init__(self, n: int, m: int):
        self.n, self.m = n, m
        self.subsets = list(itertools.combinations(range(m), n - 1))
        self.levels = []
        prev_p = prev_s = None
        for k in range(1, n):
            P = sorted({c[:k] for c in self.subsets})
            S = list(itertools.combinations(range(n), k))
            pidx = {p: i for i, p in enumerate(P)}
            sidx = {s: i for i, s in enumerate(S)}
            lvl = {"P": P, "S": S, "pidx": pidx, "sidx": sidx}
            if k == 1:
                lvl["rows"] = np.array([s[0] for s in S])
                lvl["cols"] = np.array([p[0] for p in P])
            else:
                lvl["rows"] = np.array([list(s) for s in S])                  # (nS, k)
                lvl["cols"] = np.array([p[-1] for p in P])                    # (nP,)
                lvl["refs"] = np.array([p[0] for p in P])                     # (nP,)
                lvl["parent"] = np.array([prev_p[p[:-1]] for p in P])         # (nP,)
                lvl["child"] = np.array([[prev_s[tuple(r for r in s if r != s[t])] for t in range(k)] for s in S])
                lvl["neg"] = np.array([(t + k - 1) % 2 == 1 for t in range(k)])
            self.levels.append(lvl)
            prev_p, prev_s = pidx, sidx
        last = self.levels[-1]
        self.top_p = np.array([last["pidx"][I] for I in self.subsets])                # (K,)
        self.top_s = np.array([last["sidx"][tuple(r for r in range(n) if r != k)] for k in range(n)])  # (n,)
        self.top_neg = np.array([(k + 1 + n) % 2 == 1 for k in range(n)])
        self.others = np.array([[j for j in range(m) if j not in I] for I in self.subsets])  # (K, Q)
        self.first = np.array([I[0] for I in self.subsets])                                  # (K,)

    def normals(self, Wlo, Whi, Dlo, Dhi):
        """``c_I`` for every subset: ``(N, K, n)`` intervals.

        ``W`` (N, n, m): the columns; ``D`` (N, n, m, m): enclosures of the differences
        ``D[:, :, r, j] = l_j - l_r``. The determinant is taken of
        ``[l_{i1}, l_{i2} - l_{i1}, ..., l_{i(n-1)} - l_{i1}]`` (same value); the difference
        columns hardly depend on the position, which keeps the interval expansion tight.
        """
        M = None
        for k, lvl in enumerate(self.levels, start=1):
            if k == 1:
                r, c = lvl["rows"], lvl["cols"]
                M = (Wlo[:, r[None, :], c[:, None]], Whi[:, r[None, :], c[:, None]])   # (N, nP, nS)
                continue
            rows, cols, refs = lvl["rows"], lvl["cols"], lvl["refs"]
            if Dlo is None:
                glo = Wlo[:, rows[None, :, :], cols[:, None, None]]                   # (N, nP, nS, k)
                ghi = Whi[:, rows[None, :, :], cols[:, None, None]]
            else:
                glo = Dlo[:, rows[None, :, :], refs[:, None, None], cols[:, None, None]]
                ghi = Dhi[:, rows[None, :, :], refs[:, None, None], cols[:, None, None]]
            par, ch = lvl["parent"][:, None, None], lvl["child"][None, :, :]
            mlo, mhi = M[0][:, par, ch], M[1][:, par, ch]
            plo, phi = ia.mul(glo, ghi, mlo, mhi)
            neg = lvl["neg"]
            plo, phi = np.where(neg, -phi, plo), np.where(neg, -plo, phi)
            M = _sum_terms(plo, phi)
        clo = M[0][:, self.top_p[:, None], self.top_s[None, :]]                       # (N, K, n)
        chi = M[1][:, self.top_p[:, None], self.top_s[None, :]]
        neg = self.top_neg
        return np.where(neg, -chi, clo), np.where(neg, -clo, chi)


    def normals_float(self, W):
        """Float ``c_I`` (N, K, n) of float columns ``W`` (N, n, m): the same expansion as
        :meth:`normals`, in plain float arithmetic (heuristic directions, nothing proven with them)."""
        if not hasattr(self, "_flat"):
            # flat gather indices per level: W[:, rows, cols] and M[:, parent, child] as one take each
            self._flat = []
            for k, lvl in enumerate(self.levels, start=1):
                if k == 1:
                    self._flat.append((lvl["rows"][None, :] * self.m + lvl["cols"][:, None], None, None))
                    prev_nS = len(lvl["S"])
                    continue
                nS = len(lvl["S"])
                wi = lvl["rows"][None, :, :] * self.m + lvl["cols"][:, None, None]            # (nP, nS, k)
                mi = lvl["parent"][:, None, None] * prev_nS + lvl["child"][None, :, :]        # (nP, nS, k)
                self._flat.append((wi, mi, np.where(lvl["neg"], -1.0, 1.0)))
                prev_nS = nS
            self._flat_top = self.top_p[:, None] * len(self.levels[-1]["S"]) + self.top_s[None, :]
            self._flat_sign = np.where(self.top_neg, -1.0, 1.0)
        N = len(W)
        Wf = W.reshape(N, -1)
        M = None
        for k, (wi, mi, sign) in enumerate(self._flat, start=1):
            if k == 1:
                M = np.take(Wf, wi, axis=1).reshape(N, -1)
                continue
            p = np.take(Wf, wi, axis=1) * np.take(M, mi, axis=1)                              # (N, nP, nS, k)
            M = (p @ sign).reshape(N, -1)
        return np.take(M, self._flat_top, axis=1) * self._flat_sign


def _normals_ad(plan, Wlo, Whi, Elo, Ehi):
    """``c_I`` and its gradient over the box by forward differentiation of the Laplace expansion.

    ``W`` (N, n, m): plain columns over the box; ``E`` (n, m, d): enclosure of the constant
    derivatives ``dW/dx`` (the columns are affine in the position). Returns ``c`` (N, K, n) and
    ``dc`` (N, K, n, d), both as intervals valid over the whole box.
    """
    M = G = None
    for k, lvl in enumerate(plan.levels, start=1):
        if k == 1:
            r, c = lvl["rows"], lvl["cols"]
            M = (Wlo[:, r[None, :], c[:, None]], Whi[:, r[None, :], c[:, None]])      # (N, nP, nS)
            G = (Elo[r[None, :], c[:, None]][None], Ehi[r[None, :], c[:, None]][None])  # (1, nP, nS, d)
            G = (np.broadcast_to(G[0], M[0].shape + (G[0].shape[-1],)),
                 np.broadcast_to(G[1], M[0].shape + (G[0].shape[-1],)))
            continue
        rows, cols = lvl["rows"], lvl["cols"]
        elo = Wlo[:, rows[None, :, :], cols[:, None, None]]                            # (N, nP, nS, k)
        ehi = Whi[:, rows[None, :, :], cols[:, None, None]]
        dlo = Elo[rows[None, :, :], cols[:, None, None]][None]                        # (1, nP, nS, k, d)
        dhi = Ehi[rows[None, :, :], cols[:, None, None]][None]
        par, ch = lvl["parent"][:, None, None], lvl["child"][None, :, :]
        mlo, mhi = M[0][:, par, ch], M[1][:, par, ch]                                  # (N, nP, nS, k)
        glo, ghi = G[0][:, par, ch], G[1][:, par, ch]                                  # (N, nP, nS, k, d)
        plo, phi = ia.mul(elo, ehi, mlo, mhi)
        q1 = ia.mul(dlo, dhi, mlo[..., None], mhi[..., None])
        q2 = ia.mul(elo[..., None], ehi[..., None], glo, ghi)
        qlo, qhi = ia.add(*q1, *q2)
        neg = lvl["neg"]
        plo, phi = np.where(neg, -phi, plo), np.where(neg, -plo, phi)
        ng = neg[:, None]
        qlo, qhi = np.where(ng, -qhi, qlo), np.where(ng, -qlo, qhi)
        M = _sum_terms(plo, phi, axis=3)
        G = _sum_terms(qlo, qhi, axis=3)
    tp, ts = plan.top_p[:, None], plan.top_s[None, :]
    clo, chi = M[0][:, tp, ts], M[1][:, tp, ts]
    dlo, dhi = G[0][:, tp, ts], G[1][:, tp, ts]
    neg = plan.top_neg
    clo, chi = np.where(neg, -chi, clo), np.where(neg, -clo, chi)
    ng = neg[:, None]
    dlo, dhi = np.where(ng, -dhi, dlo), np.where(ng, -dlo, dhi)
    return (clo, chi), (dlo, dhi)


def _catenary_support(sets, g, q, upper: bool):
    """Bounds of ``sum_i max (g_i tau - q_i sigma)`` (``upper``) or ``sum_i min (...)`` over each cable's
    outer set (:class:`intervalcdpr.cables.CatenaryForceSets`: taut part or deep-sag part): ``g``,
    ``q`` intervals (..., m); returns the interval (lo, hi) of the sum over the cables, valid for every
    direction in ``g, q``. A cable with no admissible state gives ``-inf`` (``upper``) / ``+inf``."""
    glo, ghi = g
    qlo, qhi = q
    best_lo = np.full(np.broadcast(glo, qlo).shape, -np.inf if upper else np.inf)
    best_hi = best_lo.copy()
    for tau, sg in ((sets.taut_tau, sets.taut_sigma), (sets.deep_tau, sets.deep_sigma)):
        shape = (slice(None),) + (None,) * (glo.ndim - 2) + (slice(None),)
        tl, th, sl, sh = tau[0][shape], tau[1][shape], sg[0][shape], sg[1][shape]
        nonempty = (tl <= th) & (sl <= sh)
        t = ia.mul(glo, ghi, tl, th)
        s_ = ia.mul(qlo, qhi, -sh, -sl)
        tot = ia.add(*t, *s_)
        pick = np.maximum if upper else np.minimum
        best_lo = np.where(nonempty, pick(best_lo, tot[0]), best_lo)
        best_hi = np.where(nonempty, pick(best_hi, tot[1]), best_hi)
    return _sum_terms(best_lo, best_hi, axis=-1)


def _exact_offsets(V):
    """A centre ``c`` (n,) of the float points ``V`` (P, n) and the offsets ``V - c`` (P, n), each
    float difference exact (checked in rationals): per component the midpoint of the range, or 0 where
    a difference to the midpoint would round."""
    from fractions import Fraction

    c = 0.5 * (V.max(axis=0) + V.min(axis=0))
    for k in range(V.shape[1]):
        if not all(Fraction(float(a)) - Fraction(float(c[k])) == Fraction(float(a - c[k])) for a in V[:, k]):
            c[k] = 0.0
    return c, V - c


def _dot_point(clo, chi, V):
    """Enclosure of ``c . v`` for interval ``c`` (..., n) and float vertices ``V`` (P, n): (..., P)."""
    Vp, Vn = np.maximum(V, 0.0).T, np.minimum(V, 0.0).T
    with np.errstate(over="ignore", invalid="ignore", under="ignore"):
        lo = clo @ Vp + chi @ Vn
        hi = chi @ Vp + clo @ Vn
        S = np.maximum(np.abs(clo), np.abs(chi)) @ (np.abs(V).T)
    n2 = 2 * V.shape[1] + 2
    gamma = n2 * _U / (1 - n2 * _U)
    err = S * (gamma * 1.01) + 1e-290
    return lo - err, hi + err


# ----------------------------------------------------------------------------
# the witness test: a tension witness per vertex (INNER), a centre facet normal (OUTER)
# ----------------------------------------------------------------------------

def affine_margin_tensions(W, Tc, r, tmin, tmax, iters: tuple = (8, 8), eps: tuple = (0.1, 0.02),
                           mus: tuple = (1e-2, 1e-3), kernel: str = "numpy"):
    """Float tensions affine in the target, ``tau(T) = tau0 + R (T - Tc)`` with ``W tau0 = Tc``,
    ``W R = I``, and a large robust margin over the wrench box ``|T - Tc|_k <= r_k``, vectorized
    over the batch (no LP solver; nothing is proven with them).

    ``W`` (B, n, m) float wrench matrices of rank n, ``Tc`` (B, n) centre targets, ``r`` (n,)
    half-widths (for a polytope of targets: its bounding box). The robust margin is
    ``s = min_j min(tau0_j - tmin_j, tmax_j - tau0_j) - sum_k r_k |R_jk|`` (the worst over the box:
    ``tau_j(T)`` is affine in ``T``). Parametrization by the null space ``N`` of ``W``:
    ``tau0 = W^+ Tc + N lam_0``, ``R = W^+ + N [lam_1 .. lam_n]``; ``(lam, s)`` maximize
    ``s + mu sum log g`` over the 2m constraints ``g >= 0`` with ``|R_jk|`` smoothed to
    ``sqrt(R_jk^2 + eps^2)`` (an upper bound: the constraints stay concave and conservative), by
    damped Newton steps: ``iters[i]`` steps at ``mu = mus[i] (max(tmax - tmin) + 1)`` with
    ``eps[i]``, each keeping the best of a few step lengths (on IPAnema 1 with a 64-vertex wrench
    box the defaults came within 0.42 N of the per-vertex LP margin at the median, 2.4 N at the
    90th percentile, of the feasible poses; the best affine family, by an LP on 40 of them, was
    0.18 N below the per-vertex margin at the median).
    ``kernel``: ``"numpy"`` (batched numpy iterations) or ``"compiled"`` (the same iterations box by
    box, :func:`certify.wfw_kernels.affine_tension_newton`; equal up to summation order).
    Returns ``(tau0 (B, m), R (B, m, n), s (B,))`` with ``s`` the exact robust margin of
    the result (negative: this affine family has no admissible member)."""
    if kernel not in ("numpy", "compiled"):
        raise ValueError(f"kernel: expected 'numpy' or 'compiled', got {kernel!r}")
    B, n, m = W.shape
    k = m - n
    tmin = np.broadcast_to(np.asarray(tmin, float), (m,))
    tmax = np.broadcast_to(np.asarray(tmax, float), (m,))
    r = np.asarray(r, float)
    U, S, Vt = np.linalg.svd(W, full_matrices=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        Wp = np.einsum("bim,bi,bni->bmn", Vt[:, :n, :], 1.0 / S, U)                   # W^+ (B, m, n)
    tc = np.einsum("bmn,bn->bm", Wp, Tc)
    Nb = np.swapaxes(Vt[:, n:, :], 1, 2)                                                # (B, m, k)
    if kernel == "compiled":
        from .wfw_kernels import affine_tension_newton

        tau0, R = affine_tension_newton(tc, Wp, Nb, r, tmin, tmax, iters, eps, mus)
        s = (np.minimum(tau0 - tmin, tmax - tau0) - np.abs(R) @ r).min(axis=1)
        return tau0, R, s
    q = k * (n + 1) + 1
    NN = (Nb[:, :, :, None] * Nb[:, :, None, :]).reshape(B, m, k * k)                    # N_j N_j^T

    def linear(z):
        """The parts of ``(tau0, R)`` linear in ``z``."""
        lam0, lam = z[:, :k, None], z[:, k:q - 1].reshape(B, n, k)
        return (Nb @ lam0)[..., 0], Nb @ np.swapaxes(lam, 1, 2)

    def slacks(tau0, R, s, e):
        phi = np.sqrt(R * R + e * e)
        spread = phi @ r                                                                 # (B, m)
        g = np.concatenate([tau0 - tmin - spread - s, tmax - tau0 - spread - s], axis=-1)  # (B, 2m)
        return phi, g

    scale = float(np.max(tmax - tmin)) + 1.0
    z = np.zeros((B, q))
    tau0, R = tc, Wp
    z[:, -1] = slacks(tau0, R, 0.0, eps[0])[1].min(axis=1) - 0.1 * scale
    steps = np.array([1.0, 0.5, 0.25, 0.1, 0.03, 0.01, 0.001, 0.0])
    G = np.zeros((B, 2 * m, q))
    G[:, :m, :k], G[:, m:, :k] = Nb, -Nb
    G[:, :, -1] = -1.0
    for stage, count in enumerate(iters):
        mu, e = scale * mus[min(stage, len(mus) - 1)], eps[min(stage, len(eps) - 1)]
        if stage:   # the smoothing tightened: keep the start strictly feasible
            g = slacks(tau0, R, z[:, -1:], e)[1]
            z[:, -1] = np.minimum(z[:, -1], z[:, -1] + g.min(axis=1) - 1e-3 * scale)
        for _ in range(count):
            phi, g = slacks(tau0, R, z[:, -1:], e)
            ig = 1.0 / g                                                                # (B, 2m)
            dl = -((R / phi) * r)[:, :, :, None] * Nb[:, :, None, :]                    # d g / d lam_1..n
            G[:, :m, k:q - 1] = G[:, m:, k:q - 1] = dl.reshape(B, m, n * k)
            grad = mu * (np.swapaxes(G, 1, 2) @ ig[..., None])[..., 0]
            grad[:, -1] += 1.0
            Hm = mu * (np.swapaxes(G, 1, 2) @ (G * (ig * ig)[..., None]))
            wj = mu * (e * e / phi ** 3) * r * (ig[:, :m] + ig[:, m:])[:, :, None]      # (B, m, n)
            blocks = (np.swapaxes(wj, 1, 2) @ NN).reshape(B, n, k, k)
            for i in range(n):
                sl = slice(k + i * k, k + (i + 1) * k)
                Hm[:, sl, sl] += blocks[:, i]
            Hm[:, np.arange(q), np.arange(q)] += 1e-12 * scale
            dz = np.linalg.solve(Hm, grad[..., None])[..., 0]
            dt, dR = linear(dz)
            best, val = np.zeros(B), np.full(B, -np.inf)
            for a in steps:
                sa = z[:, -1:] + a * dz[:, -1:]
                ga = slacks(tau0 + a * dt, R + a * dR[:, :, :], sa, e)[1]
                with np.errstate(invalid="ignore", divide="ignore"):
                    f = np.where(np.all(ga > 0, axis=1), sa[:, 0] + mu * np.log(ga).sum(axis=1), -np.inf)
                better = f > val
                best, val = np.where(better, a, best), np.where(better, f, val)
            z = z + best[:, None] * dz
            tau0, R = tau0 + best[:, None] * dt, R + best[:, None, None] * dR
    s = (np.minimum(tau0 - tmin, tmax - tau0) - np.abs(R) @ r).min(axis=1)
    return tau0, R, s


def _lin_range(c0lo, c0hi, slo, shi, dlo, dhi):
    """Enclosure of ``c0 + sum_k s_k delta_k`` (``c0`` (...), ``s`` (..., d), ``delta`` (..., d)
    intervals, broadcast): a first-order (slope or mean-value) form."""
    lo, hi = c0lo, c0hi
    for q in range(slo.shape[-1]):
        lo, hi = ia.add(lo, hi, *ia.mul(slo[..., q], shi[..., q], dlo[..., q], dhi[..., q]))
    return lo, hi


class WFWClassifier:
    """Vectorized INNER/OUTER/UNKNOWN test of position boxes for the constant-orientation WFW.

    ``robot``: a :class:`intervalcdpr.robot.Robot`; ``tmin, tmax``: tension bounds (scalars or
    one per cable, ``0 <= tmin <= tmax``); ``wrench_vertices``: ``(p, n)`` vertices of the
    required set of *external* wrenches (see the module's convention; use
    :func:`wrench_box_vertices` for a box); ``rotation``: see :func:`rotation_enclosure`.
    ``base``, ``platform``: optional interval anchors ``(lo, hi)`` of shape (m, dim) (uncertain
    geometry; default the robot's outward enclosures); ``geometry_tolerance``: widens both by
    that amount (m) in every coordinate. ``classify(lo, hi)`` takes boxes of positions
    ``(N, dim)``. ``cable_model``: ``"straight"`` (default), ``"parabolic"`` or ``"catenary"``
    (sagging cables with the robot's ``mass_per_length``, spatial robots, hyperplane test; module
    docstring). ``test``: ``"hyperplane"`` (default), ``"margin"`` or ``"witness"`` (straight cables;
    the strongest on spatial robots, see the module docstring).
    """

    def __init__(self, robot, tmin, tmax, wrench_vertices, rotation=None, base=None, platform=None,
                 geometry_tolerance: float = 0.0, sub_batch: int | None = None, test: str = "hyperplane",
                 cable_model: str = "straight"):
        if test not in WFW_TESTS:
            raise ValueError(f"test: expected one of {', '.join(WFW_TESTS)}, got {test!r}")
        if cable_model not in CABLE_MODELS:
            raise ValueError(f"cable model: the WFW takes {', '.join(CABLE_MODELS)}, got {cable_model!r}")
        if cable_model != "straight" and (robot.dof != 6 or test != "hyperplane"):
            raise ValueError(f"cable model: the {cable_model} WFW needs a spatial robot and the hyperplane test")
        if cable_model == "catenary" and not all(float(c.mass_per_length or 0) > 0 for c in robot.cables):
            raise ValueError("cable model: the catenary WFW needs every cable's mass_per_length > 0")
        #: "straight" or "parabolic" (sagging cables, PROBLEMS.md §7.2)
        self.cable_model = cable_model
        #: weight per unit length of each cable (N/m), used by the parabolic model
        self.weights = np.array([float(c.mass_per_length or 0) * GRAVITY for c in robot.cables])
        if cable_model != "straight":
            # outward enclosures of the exact weights mass_per_length * g
            wb = [enclose_real(f"({c.mass_per_length or 0}) * {GRAVITY!r}") for c in robot.cables]
            self.weight_lo, self.weight_hi = np.array([b[0] for b in wb]), np.array([b[1] for b in wb])
        #: the catenary's inner tension intervals are tried cut at k = w L / (2 tau) <= each of these
        #: (a smaller k: a shorter interval, a tighter sigma); (3, 1, 0.25) certified the same boxes as
        #: (1,) on the 0.05 and 0.5 kg/m test robots, at three times the cost
        self.catenary_k_inner = (1.0,)
        #: certification test: "hyperplane" (§5.3 (a), mean-value refined) or "margin" (§5.3 (c))
        self.test = test
        self.dof = robot.dof
        self.dim = robot.dim
        self.n = 6 if self.dof == 6 else 3
        self.m = robot.m
        self.robot_name = robot.name
        m, dim, n = self.m, self.dim, self.n
        if m < n:
            raise ValueError(f"the WFW needs at least n = {n} cables, {robot.name} has {m}")
        tmin = np.broadcast_to(np.asarray(tmin, float), (m,)).copy()
        tmax = np.broadcast_to(np.asarray(tmax, float), (m,)).copy()
        if np.any(~np.isfinite(tmin)) or np.any(~np.isfinite(tmax)):
            raise ValueError("tension: bounds must be finite")
        if np.any(tmin < 0):
            raise ValueError(f"tension: tmin must be >= 0, got {tmin.min()}")
        if np.any(tmin > tmax):
            raise ValueError("tension: tmin exceeds tmax")
        self.tmin, self.tmax = tmin, tmax
        V = np.atleast_2d(np.asarray(wrench_vertices, float))
        if V.size == 0:
            raise ValueError("wrench: the required wrench set is empty")
        if V.shape[1] != n:
            raise ValueError(f"wrench: {robot.name} (dof {self.dof}) needs wrenches with {n} components, "
                             f"got {V.shape[1]}")
        if not np.all(np.isfinite(V)):
            raise ValueError("wrench: vertices must be finite")
        self.wrench_vertices = V
        self.V = -V                     # vertices of -W_r, to be inside AWS
        # the witness test's affine-in-the-target witnesses: centre target T_c and the offsets
        # T_p - T_c (outward-rounded)
        if test == "witness":
            self._centre_target, self._vertex_offsets = _exact_offsets(self.V)
            self._target_radius = np.abs(self._vertex_offsets).max(axis=0)
            self._targets_are_box = len(np.unique(self.V, axis=0)) == len(self.V) == int(
                np.prod([len(np.unique(col)) for col in self.V.T]))
            self._box_centre = 0.5 * (self.V.max(axis=0) + self.V.min(axis=0))      # (heuristic floats)
            self._box_radius = 0.5 * (self.V.max(axis=0) - self.V.min(axis=0))
        self.rotation = rotation
        self.Rlo, self.Rhi = rotation_enclosure(self.dof, rotation)
        alo, ahi = robot.base_enclosure() if base is None else (np.asarray(base[0], float), np.asarray(base[1], float))
        blo, bhi = (robot.platform_enclosure() if platform is None
                    else (np.asarray(platform[0], float), np.asarray(platform[1], float)))
        if geometry_tolerance:
            g = float(geometry_tolerance)
            alo, ahi = ia.sub(alo, alo, g, g)[0], ia.add(ahi, ahi, g, g)[1]
            blo, bhi = ia.sub(blo, blo, g, g)[0], ia.add(bhi, bhi, g, g)[1]
        self.alo, self.ahi, self.blo, self.bhi = alo, ahi, blo, bhi
        # r_i = R b_i
        rlo, rhi = _imatmul(blo, bhi, self.Rlo.T.copy(), self.Rhi.T.copy())
        self.rlo, self.rhi = rlo, rhi
        # float midpoint geometry: heuristic data of the witness test (its proofs use the intervals)
        self._a_mid, self._r_mid = ia.mid(alo, ahi), ia.mid(rlo, rhi)
        self._bases = np.array(list(itertools.combinations(range(m), n)))
        self._free_of = np.array([[j for j in range(m) if j not in S] for S in self._bases], dtype=int).reshape(
            len(self._bases), m - n)
        # position-free parts of the column differences (see columns())
        elo, ehi = ia.sub(alo, ahi, rlo, rhi)
        self._Dforce = ia.sub(elo[None, :, :], ehi[None, :, :], elo[:, None, :], ehi[:, None, :])
        self._Ddr = ia.sub(rlo[None, :, :], rhi[None, :, :], rlo[:, None, :], rhi[:, None, :])
        if dim == 2:
            p1 = ia.mul(rlo[:, 0], rhi[:, 0], alo[:, 1], ahi[:, 1])
            p2 = ia.mul(rlo[:, 1], rhi[:, 1], alo[:, 0], ahi[:, 0])
            q = ia.sub(*p1, *p2)
            q = (q[0][:, None], q[1][:, None])
        else:
            comps = []
            for i, j in ((1, 2), (2, 0), (0, 1)):
                p1 = ia.mul(rlo[:, i], rhi[:, i], alo[:, j], ahi[:, j])
                p2 = ia.mul(rlo[:, j], rhi[:, j], alo[:, i], ahi[:, i])
                comps.append(ia.sub(*p1, *p2))
            q = (np.stack([c[0] for c in comps], -1), np.stack([c[1] for c in comps], -1))
        self._Dmom0 = ia.sub(q[0][None, :, :], q[1][None, :, :], q[0][:, None, :], q[1][:, None, :])
        # dW/dx (constant, the columns are affine in x): force rows -e_k, moment rows -r x e_k
        Elo, Ehi = np.zeros((n, m, dim)), np.zeros((n, m, dim))
        for k in range(dim):
            Elo[k, :, k] = Ehi[k, :, k] = -1.0
        if dim == 2:       # d/dx (r_x (a_y - y) - r_y (a_x - x)) = r_y ; d/dy = -r_x
            Elo[2, :, 0], Ehi[2, :, 0] = rlo[:, 1], rhi[:, 1]
            Elo[2, :, 1], Ehi[2, :, 1] = -rhi[:, 0], -rlo[:, 0]
        else:              # d/dx_k (r x (a - x)) = -(r x e_k)
            for k in range(3):
                for row, (i, j) in enumerate(((1, 2), (2, 0), (0, 1))):
                    # (r x e_k)_row = r_i (e_k)_j - r_j (e_k)_i
                    if k == j:
                        Elo[3 + row, :, k], Ehi[3 + row, :, k] = -rhi[:, i], -rlo[:, i]
                    elif k == i:
                        Elo[3 + row, :, k], Ehi[3 + row, :, k] = rlo[:, j], rhi[:, j]
        self.Elo, self.Ehi = Elo, Ehi
        #: mean-value refinement of the normals and minors (forward differentiation)
        self.mean_value = True
        self.plan = _MinorPlan(n, m)
        #: normals from the column differences (tighter measured on planar robots) or plain columns
        self.difference_normals = n == 3
        #: settings of the witness test's tension solver (:func:`affine_margin_tensions`)
        self.witness_solver = {"iters": (8, 8), "eps": (0.1, 0.02), "mus": (1e-2, 1e-3)}
        #: the witness test's float heuristics (centre facets, tension solve): "compiled"
        #: (:mod:`certify.wfw_kernels`) or "numpy" (the reference); the proofs are the same either way
        self.witness_kernel = "compiled"
        #: the witness test skips (leaves UNKNOWN) the boxes whose float first-order estimate of the
        #: tension (INNER) or support (OUTER) variation exceeds this factor times the centre's margin;
        #: chosen so that no box proven on 8000 random IPAnema 1 boxes of 0.05-0.4 m was skipped
        self.witness_screen = {"inner": 1.5, "outer": 1.0}
        self.sub_batch = sub_batch or (1024 if n == 3 or test == "witness" else 48)

    # -- pieces ---------------------------------------------------------------
    def _columns_and_lengths(self, xlo, xhi):
        """Non-normalized columns ``(N, n, m)`` and cable lengths ``(N, m)`` over the boxes, as intervals."""
        dlo, dhi = ia.sub(self.alo[None], self.ahi[None], xlo[:, None, :], xhi[:, None, :])   # a - x
        llo, lhi = ia.sub(dlo, dhi, self.rlo[None], self.rhi[None])                         # a - x - r
        rlo = np.broadcast_to(self.rlo[None], dlo.shape)
        rhi = np.broadcast_to(self.rhi[None], dlo.shape)
        if self.dim == 2:
            p1 = ia.mul(rlo[..., 0], rhi[..., 0], dlo[..., 1], dhi[..., 1])
            p2 = ia.mul(rlo[..., 1], rhi[..., 1], dlo[..., 0], dhi[..., 0])
            mlo, mhi = ia.sub(*p1, *p2)
            mlo, mhi = mlo[..., None], mhi[..., None]
        else:
            comps = []
            for i, j in ((1, 2), (2, 0), (0, 1)):
                p1 = ia.mul(rlo[..., i], rhi[..., i], dlo[..., j], dhi[..., j])
                p2 = ia.mul(rlo[..., j], rhi[..., j], dlo[..., i], dhi[..., i])
                comps.append(ia.sub(*p1, *p2))
            mlo = np.stack([c[0] for c in comps], axis=-1)
            mhi = np.stack([c[1] for c in comps], axis=-1)
        Wlo = np.concatenate([llo, mlo], axis=2).transpose(0, 2, 1)
        Whi = np.concatenate([lhi, mhi], axis=2).transpose(0, 2, 1)
        slo, shi = ia.sqr(llo, lhi)
        slo, shi = _sum_terms(slo, shi)
        Llo, Lhi = ia.sqrt(slo, shi)
        return np.ascontiguousarray(Wlo), np.ascontiguousarray(Whi), Llo, Lhi

    def columns(self, xlo, xhi):
        """Non-normalized columns ``(N, n, m)``, cable lengths ``(N, m)`` and column differences
        ``(N, n, m, m)`` (``D[:, :, r, j] = l_j - l_r``), as intervals."""
        Wlo, Whi, Llo, Lhi = self._columns_and_lengths(xlo, xhi)
        # differences l_j - l_r: force part (a_j - r_j) - (a_r - r_r) (no x), moment part
        # (r_j x a_j - r_r x a_r) - (r_j - r_r) x x
        N = len(xlo)
        fdlo, fdhi = self._Dforce
        qlo, qhi = self._Dmom0
        drlo, drhi = self._Ddr                                              # (m, m, dim)
        X = (xlo[:, None, None, :], xhi[:, None, None, :])
        if self.dim == 2:
            p1 = ia.mul(drlo[..., 0], drhi[..., 0], X[0][..., 1], X[1][..., 1])
            p2 = ia.mul(drlo[..., 1], drhi[..., 1], X[0][..., 0], X[1][..., 0])
            cxl, cxh = ia.sub(*p1, *p2)
            cxl, cxh = cxl[..., None], cxh[..., None]
        else:
            comps = []
            for i, j in ((1, 2), (2, 0), (0, 1)):
                p1 = ia.mul(drlo[..., i], drhi[..., i], X[0][..., j], X[1][..., j])
                p2 = ia.mul(drlo[..., j], drhi[..., j], X[0][..., i], X[1][..., i])
                comps.append(ia.sub(*p1, *p2))
            cxl = np.stack([c[0] for c in comps], axis=-1)
            cxh = np.stack([c[1] for c in comps], axis=-1)
        dmlo, dmhi = ia.sub(qlo[None], qhi[None], cxl, cxh)                  # (N, m, m, nm)
        Dlo = np.concatenate([np.broadcast_to(fdlo[None], (N,) + fdlo.shape), dmlo], axis=3)
        Dhi = np.concatenate([np.broadcast_to(fdhi[None], (N,) + fdhi.shape), dmhi], axis=3)
        Dlo = np.ascontiguousarray(Dlo.transpose(0, 3, 1, 2))                 # (N, n, m_ref, m_col)
        Dhi = np.ascontiguousarray(Dhi.transpose(0, 3, 1, 2))
        return Wlo, Whi, Llo, Lhi, Dlo, Dhi

    def capacity_margin(self, xlo, xhi):
        """Interval enclosure ``(slo, shi)`` (N,) of the capacity margin over position boxes (§5.3 (c)).

        ``s(x) = min_{I, v} min(h+_I - c_I . v, c_I . v - h-_I) / |c_I|`` with the normals
        ``c_I`` of the *unit* columns ``u_i = l_i / L_i`` (plain Laplace expansion, natural interval
        extension, no mean-value form: an implementation path independent of the hyperplane test's
        scaled columns). Facets whose normal may vanish only weaken the bounds (a zero normal gives
        the trivial facet ``0 <= 0``). ``-inf`` lower bound if some cable length may vanish.
        """
        Wlo, Whi, Llo, Lhi = self.columns(xlo, xhi)[:4]
        ok = Llo > 0
        ilo, ihi = ia.inv(np.where(ok, Llo, 1.0), np.where(ok, Lhi, 1.0))
        Ulo, Uhi = ia.mul(Wlo, Whi, ilo[:, None, :], ihi[:, None, :])                   # (N, n, m)
        clo, chi = self.plan.normals(Ulo, Uhi, None, None)                              # (N, K, n)
        J = self.plan.others
        alo = ahi = None
        for k in range(self.n):
            p = ia.mul(clo[:, :, k:k + 1], chi[:, :, k:k + 1], Ulo[:, k, :][:, J], Uhi[:, k, :][:, J])
            alo, ahi = p if alo is None else ia.add(alo, ahi, *p)                        # (N, K, Q)
        tmx, tmn = self.tmax[J][None], self.tmin[J][None]
        hp = _sum_terms(*ia.add(*ia.mul(*_pos(alo, ahi), tmx, tmx), *ia.mul(*_negpart(alo, ahi), tmn, tmn)))
        hm = _sum_terms(*ia.add(*ia.mul(*_negpart(alo, ahi), tmx, tmx), *ia.mul(*_pos(alo, ahi), tmn, tmn)))
        cvlo, cvhi = _dot_point(clo, chi, self.V)                                        # (N, K, P)
        u1 = ia.sub(hp[0][:, :, None], hp[1][:, :, None], cvlo, cvhi)                    # h+ - c.v
        u2 = ia.sub(cvlo, cvhi, hm[0][:, :, None], hm[1][:, :, None])                    # c.v - h-
        nlo, nhi = _sum_terms(*ia.sqr(clo, chi))
        nlo, nhi = ia.sqrt(np.maximum(nlo, 0.0), nhi)
        nlo, nhi = nlo[:, :, None], nhi[:, :, None]

        def ratio(ulo, uhi):
            # {u / |c|}: lower bound u_lo/|c|_hi if u_lo >= 0, else u_lo/|c|_lo (-inf when |c| may be 0)
            with np.errstate(all="ignore"):
                lo = np.where(ulo >= 0, ia.div(ulo, ulo, nhi, nhi)[0],
                              np.where(nlo > 0, ia.div(ulo, ulo, np.where(nlo > 0, nlo, 1.0),
                                                       np.where(nlo > 0, nlo, 1.0))[0], -np.inf))
                hi = np.where(uhi < 0, ia.div(uhi, uhi, nhi, nhi)[1],
                              np.where(nlo > 0, ia.div(uhi, uhi, np.where(nlo > 0, nlo, 1.0),
                                                       np.where(nlo > 0, nlo, 1.0))[1], np.inf))
            # a vanishing normal gives the trivial facet (value 0 >= s): never below 0 from above
            hi = np.where((uhi >= 0) & (nlo <= 0), np.inf, hi)
            return lo, hi

        r1, r2 = ratio(*u1), ratio(*u2)
        slo = np.minimum(r1[0], r2[0]).min(axis=(1, 2))
        shi = np.minimum(r1[1], r2[1]).min(axis=(1, 2))
        rank_ok = np.any((alo > 0) | (ahi < 0), axis=(1, 2))
        len_ok = np.all(ok, axis=1)
        slo = np.where(rank_ok & len_ok, slo, -np.inf)
        shi = np.where(len_ok, shi, np.inf)
        return slo, shi

    def _classify_margin(self, xlo, xhi):
        slo, shi = self.capacity_margin(xlo, xhi)
        v = np.full(len(xlo), _UNKNOWN, dtype=np.int8)
        v[slo >= 0] = _INNER
        v[(shi < 0) & ~(slo >= 0)] = _OUTER
        return v

    def _classify(self, xlo, xhi):
        if self.test == "margin":
            return self._classify_margin(xlo, xhi)
        if self.test == "witness":
            return self._classify_witness(xlo, xhi)
        N = len(xlo)
        Wlo, Whi, Llo, Lhi, Dlo, Dhi = self.columns(xlo, xhi)
        use_mv = self.mean_value and bool(np.any(xlo != xhi))   # (nothing to gain on point boxes)
        ad = None
        if use_mv and not self.difference_normals:
            # the differentiated expansion also yields the natural enclosure of the plain normals
            ad = _normals_ad(self.plan, Wlo, Whi, self.Elo, self.Ehi)
            clo, chi = ad[0]
        else:
            clo, chi = self.plan.normals(Wlo, Whi, Dlo if self.difference_normals else None,
                                         Dhi if self.difference_normals else None)   # (N, K, n)
        J = self.plan.others                                            # (K, Q)
        F = self.plan.first[:, None]                                    # (K, 1)
        # a_j = c_I . l_j = c_I . (l_j - l_{i1})  (n x n minors of W)
        # (both forms enclose the same minors: intersect them)
        alo = ahi = blo = bhi = None
        for k in range(self.n):
            wlo, whi = Dlo[:, k][:, F, J], Dhi[:, k][:, F, J]            # (N, K, Q)
            plo, phi = ia.mul(clo[:, :, k:k + 1], chi[:, :, k:k + 1], wlo, whi)
            alo, ahi = (plo, phi) if alo is None else ia.add(alo, ahi, plo, phi)
            wlo, whi = Wlo[:, k, :][:, J], Whi[:, k, :][:, J]
            plo, phi = ia.mul(clo[:, :, k:k + 1], chi[:, :, k:k + 1], wlo, whi)
            blo, bhi = (plo, phi) if blo is None else ia.add(blo, bhi, plo, phi)
        alo, ahi = np.maximum(alo, blo), np.minimum(ahi, bhi)
        if use_mv:
            (clo, chi), (alo, ahi) = self._mean_value(xlo, xhi, Wlo, Whi, (clo, chi), (alo, ahi), ad)
        rank_ok = np.any((alo > 0) | (ahi < 0), axis=(1, 2))
        len_ok = np.all(Llo > 0, axis=1)
        # scaled by 1/L_j: g_j = a_j / L_j  (the tension of the unit column j)
        ilo, ihi = ia.inv(np.where(Llo > 0, Llo, 1.0), np.where(Llo > 0, Lhi, 1.0))
        glo, ghi = ia.mul(alo, ahi, ilo[:, J], ihi[:, J])
        tmx, tmn = self.tmax[J][None], self.tmin[J][None]
        # F+(g) = max(g,0) tmax + min(g,0) tmin ; F-(g) = min(g,0) tmax + max(g,0) tmin (both monotone)
        hp = ia.add(*ia.mul(*_pos(glo, ghi), tmx, tmx), *ia.mul(*_negpart(glo, ghi), tmn, tmn))
        hm = ia.add(*ia.mul(*_negpart(glo, ghi), tmx, tmx), *ia.mul(*_pos(glo, ghi), tmn, tmn))
        hplo, hphi = _sum_terms(*hp)                                    # (N, K)
        hmlo, hmhi = _sum_terms(*hm)
        cvlo, cvhi = _dot_point(clo, chi, self.V)                       # (N, K, P)
        if self.cable_model == "catenary":
            return self._classify_catenary(Wlo, Whi, (clo, chi), (glo, ghi), (cvlo, cvhi), rank_ok, len_ok)
        if self.cable_model == "parabolic":
            return self._classify_parabolic(Wlo, Whi, (clo, chi), (glo, ghi), (cvlo, cvhi), rank_ok, len_ok)
        inside = (np.all(cvhi <= hplo[:, :, None], axis=(1, 2)) & np.all(cvlo >= hmhi[:, :, None], axis=(1, 2))
                  & rank_ok & len_ok)
        outside = (np.any(cvlo > hphi[:, :, None], axis=(1, 2)) | np.any(cvhi < hmlo[:, :, None], axis=(1, 2)))
        outside &= len_ok & ~inside
        v = np.full(N, _UNKNOWN, dtype=np.int8)
        v[inside] = _INNER
        v[outside] = _OUTER
        return v

    def _sag_geometry(self, Wlo, Whi, c):
        """The spans of the cables in their vertical planes and the facet weights of a downward force:
        ``xb = |l_xy|``, ``zb = -l_z`` (``l = a - x - r`` from B to A), the weights ``w`` and
        ``q_i = c . [z ; r_i x z] = c_z + c_mx r_iy - c_my r_ix`` (N, K, m), as intervals."""
        clo, chi = c
        llo, lhi = Wlo[:, :3, :], Whi[:, :3, :]                                  # (N, 3, m)
        xb = ia.sqrt(*ia.add(*ia.sqr(llo[:, 0], lhi[:, 0]), *ia.sqr(llo[:, 1], lhi[:, 1])))
        zb = (-lhi[:, 2], -llo[:, 2])
        w = (self.weight_lo[None, :], self.weight_hi[None, :])
        rx = (self.rlo[None, None, :, 0], self.rhi[None, None, :, 0])
        ry = (self.rlo[None, None, :, 1], self.rhi[None, None, :, 1])
        cz, cmx, cmy = ((clo[:, :, k, None], chi[:, :, k, None]) for k in (2, 3, 4))
        q = ia.sub(*ia.add(*cz, *ia.mul(*cmx, *ry)), *ia.mul(*cmy, *rx))          # (N, K, m)
        return xb, zb, w, q

    def _facets(self, g, tlo, thi):
        """``(h+, h-)`` intervals (N, K) of the chord-tension sets ``[tlo(x), thi(x)]`` (``tlo``, ``thi``:
        enclosures of the ends): ``F+(g) = max(g,0) t_hi + min(g,0) t_lo``,
        ``F-(g) = min(g,0) t_hi + max(g,0) t_lo`` summed over the cables outside the subset."""
        J = self.plan.others
        glo, ghi = g
        tl = (tlo[0][:, J], tlo[1][:, J])
        th = (thi[0][:, J], thi[1][:, J])
        hp = ia.add(*ia.mul(*_pos(glo, ghi), *th), *ia.mul(*_negpart(glo, ghi), *tl))
        hm = ia.add(*ia.mul(*_negpart(glo, ghi), *th), *ia.mul(*_pos(glo, ghi), *tl))
        return _sum_terms(*hp), _sum_terms(*hm)

    def _classify_parabolic(self, Wlo, Whi, c, g, cv, rank_ok, len_ok):
        """The hyperplane test with the half-weights as a pose-dependent shift of the vertices and the
        pose-dependent chord-tension bounds (module docstring)."""
        xb, zb, w, per = self._sag_geometry(Wlo, Whi, c)
        Llo, Lhi = ia.sqrt(*ia.add(*ia.sqr(*xb), *ia.sqr(*zb)))
        lo_in, lo_out, hi, ok_max = parabolic_chord_tension_bounds_enclosure(xb, zb, w, self.tmin[None, :],
                                                                             self.tmax[None, :])
        # the shift: c . w_sag = -sum_i (w_i L_i / 2) (c_z + c_mx r_iy - c_my r_ix)
        half = ia.mul(Llo, Lhi, 0.5 * w[0], 0.5 * w[1])                           # (N, m) (halving is exact)
        shift = _sum_terms(*ia.mul(*per, half[0][:, None, :], half[1][:, None, :]))  # sum_i: (N, K)
        # vertices of -W_r - w_sag: c . v + c . (w_i L_i / 2)[z; r x z] summed = c.v + shift
        cvlo, cvhi = ia.add(*cv, shift[0][:, :, None], shift[1][:, :, None])
        (hplo, _), (_, hmhi) = self._facets(g, lo_in, hi)
        bounds_ok = np.all(ok_max & (lo_in[1] <= hi[0]), axis=1)
        inside = (np.all(cvhi <= hplo[:, :, None], axis=(1, 2)) & np.all(cvlo >= hmhi[:, :, None], axis=(1, 2))
                  & rank_ok & len_ok & bounds_ok)
        (_, hphi), (hmlo, _) = self._facets(g, lo_out, hi)
        outside = (np.any(cvlo > hphi[:, :, None], axis=(1, 2)) | np.any(cvhi < hmlo[:, :, None], axis=(1, 2)))
        outside &= len_ok & ~inside
        v = np.full(len(Wlo), _UNKNOWN, dtype=np.int8)
        v[inside] = _INNER
        v[outside] = _OUTER
        return v

    def _classify_catenary(self, Wlo, Whi, c, g, cv, rank_ok, len_ok):
        """The hyperplane test with inextensible catenaries (module docstring): each cable's force on
        the platform is ``tau u - sigma z``. INNER: the chord tensions range over proven inner intervals
        and ``sigma`` (a function of ``tau``) over its enclosure, taken as a disturbance of the target
        (a fixed point, Brouwer). OUTER: a facet ``c`` with ``c . v`` beyond the support
        ``sum_i max (g_i tau - q_i sigma)`` of the cables' outer sets (taut part or deep-sag part)."""
        N, K = len(Wlo), len(self.plan.subsets)
        J = self.plan.others
        glo, ghi = g
        xb, zb, w, q = self._sag_geometry(Wlo, Whi, c)
        # INNER: the target v + sum_i sigma_i [z; r_i x z] for every sigma of the enclosure; tried with
        # the inner tension intervals cut at k <= k_inner (shorter intervals, tighter sigma)
        inside = np.zeros(N, bool)
        for k_inner in self.catenary_k_inner:
            sets = catenary_force_sets_enclosure(xb, zb, w, self.tmin[None, :], self.tmax[None, :], k_inner)
            sig = sets.inner_sigma
            shift = _sum_terms(*ia.mul(*q, sig[0][:, None, :], sig[1][:, None, :]))
            cvlo, cvhi = ia.add(*cv, shift[0][:, :, None], shift[1][:, :, None])
            (hplo, _), (_, hmhi) = self._facets(g, sets.inner_lo, sets.inner_hi)
            inside |= (np.all(cvhi <= hplo[:, :, None], axis=(1, 2)) & np.all(cvlo >= hmhi[:, :, None], axis=(1, 2))
                       & rank_ok & len_ok & np.all(sets.inner_ok, axis=1))
        # OUTER: the support of each cable's outer set in the direction (g_i, -q_i)
        gfl, gfh = np.zeros((N, K, self.m)), np.zeros((N, K, self.m))
        rows = np.arange(K)[:, None]
        gfl[:, rows, J], gfh[:, rows, J] = glo, ghi                            # g_i = 0 for i in I
        _, hphi = _catenary_support(sets, (gfl, gfh), q, upper=True)
        hmlo, _ = _catenary_support(sets, (gfl, gfh), q, upper=False)
        outside = (np.any(cv[0] > hphi[:, :, None], axis=(1, 2)) | np.any(cv[1] < hmlo[:, :, None], axis=(1, 2)))
        outside |= self._catenary_axis_outer(Wlo, Whi, sets)
        outside &= len_ok & ~inside
        v = np.full(N, _UNKNOWN, dtype=np.int8)
        v[inside] = _INNER
        v[outside] = _OUTER
        return v

    def _catenary_axis_outer(self, Wlo, Whi, sets) -> np.ndarray:
        """OUTER by one of the signed coordinate directions ``c = +-e_k`` of the wrench space:
        ``c . v_p > sum_i max (c . u_i tau - q_i sigma)`` over the cables' outer sets, with intervals
        (``c . l_i`` is a row of the columns, ``q_i = c . [z ; r_i x z]``). The chord facets miss the
        directions in which the cables' downward pulls do not help (e.g. ``+fz`` above the anchors)."""
        B, m, n = len(Wlo), self.m, self.n
        llo, lhi = Wlo[:, :3, :], Whi[:, :3, :]
        L = ia.sqrt(*_sum_terms(*ia.sqr(llo, lhi), axis=1))                      # (B, m)
        E = [np.zeros(m), np.zeros(m), np.ones(m), None, None, np.zeros(m)]
        out = np.zeros(B, bool)
        for k in range(n):
            g = ia.div(Wlo[:, k, :], Whi[:, k, :], *L)                            # (B, m)
            if k == 3:
                ql, qh = self.rlo[:, 1], self.rhi[:, 1]                           # (r x z)_x = r_y
            elif k == 4:
                ql, qh = -self.rhi[:, 0], -self.rlo[:, 0]                         # (r x z)_y = -r_x
            else:
                ql = qh = E[k]
            for sign in (1.0, -1.0):
                gs = (g[0], g[1]) if sign > 0 else (-g[1], -g[0])
                qs = (ql, qh) if sign > 0 else (-qh, -ql)
                _, hphi = _catenary_support(sets, gs, (np.broadcast_to(qs[0], g[0].shape),
                                                       np.broadcast_to(qs[1], g[0].shape)), upper=True)
                out |= np.any(sign * self.V[:, k][None, :] > hphi[:, None], axis=1)
        return out

    def _mean_value(self, xlo, xhi, Wlo, Whi, c_nat, a_nat, ad=None):
        """Intersect the natural enclosures of ``c_I`` and ``a_j`` with mean-value forms."""
        J = self.plan.others
        xm = ia.mid(xlo, xhi)
        Wm = self.columns(xm, xm)[:2]
        cm = self.plan.normals(Wm[0], Wm[1], None, None)
        am = None
        for k in range(self.n):
            p = ia.mul(cm[0][:, :, k:k + 1], cm[1][:, :, k:k + 1], Wm[0][:, k, :][:, J], Wm[1][:, k, :][:, J])
            am = p if am is None else ia.add(*am, *p)
        (clo, chi), (dclo, dchi) = ad if ad is not None else _normals_ad(self.plan, Wlo, Whi, self.Elo, self.Ehi)
        # d a_j / dx = dc . l_j + c . dl_j
        da = None
        for k in range(self.n):
            wl, wh = Wlo[:, k, :][:, J], Whi[:, k, :][:, J]                       # (N, K, Q)
            el, eh = self.Elo[k][J], self.Ehi[k][J]                                # (K, Q, d)
            p1 = ia.mul(dclo[:, :, k, None, :], dchi[:, :, k, None, :], wl[..., None], wh[..., None])
            p2 = ia.mul(clo[:, :, k, None, None], chi[:, :, k, None, None], el[None], eh[None])
            p = ia.add(*p1, *p2)
            da = p if da is None else ia.add(*da, *p)
        dxlo, dxhi = ia.sub(xlo, xhi, xm, xm)                                       # (N, d)
        cl, ch = cm
        al, ah = am
        for i in range(self.dim):
            t = ia.mul(dclo[..., i], dchi[..., i], dxlo[:, None, None, i], dxhi[:, None, None, i])
            cl, ch = ia.add(cl, ch, *t)
            t = ia.mul(da[0][..., i], da[1][..., i], dxlo[:, None, None, i], dxhi[:, None, None, i])
            al, ah = ia.add(al, ah, *t)
        c = (np.maximum(cl, c_nat[0]), np.minimum(ch, c_nat[1]))
        a = (np.maximum(al, a_nat[0]), np.minimum(ah, a_nat[1]))
        return c, a

    # -- the witness test (test="witness", straight cables) -----------------------
    def _centre_geometry(self, xm):
        """Float unit wrench matrices ``(N, n, m)`` and cable lengths ``(N, m)`` at the points ``xm``
        (midpoint anchors and rotation): heuristic data for choosing witnesses."""
        l = self._a_mid[None] - xm[:, None, :] - self._r_mid[None]             # (N, m, dim)
        L = np.sqrt(np.sum(l * l, axis=2))
        u = l / L[..., None]
        r = np.broadcast_to(self._r_mid[None], u.shape)
        if self.dim == 2:
            mom = (r[..., 0] * u[..., 1] - r[..., 1] * u[..., 0])[..., None]
        else:
            mom = np.cross(r, u)
        return np.concatenate([u, mom], axis=2).transpose(0, 2, 1), L

    def _inverse_bound(self, Alo, Ahi, C=None):
        """For interval matrices ``[A]`` (N, n, n): a float ``C ~ mid(A)^-1`` (or the given one), the row sums
        ``rho_i >= sum_j |I - C A|_ij`` (N, n) for every ``A`` in ``[A]`` and ``ok`` (N,) where
        ``max_i rho_i < 1`` (then every ``A`` is regular and ``A^-1 g`` lies in :meth:`_apply_inverse`)."""
        if C is None:
            C, good = linalg.inv_mid(Alo, Ahi)
        else:
            good = np.ones(len(C), bool)
        plo, phi = linalg.matmul_point(C, Alo, Ahi, vector=False)
        eye = np.eye(self.n)
        Rlo, Rhi = ia.sub(eye, eye, plo, phi)
        rows = up_sum_nonneg([ia.mag(Rlo[..., j], Rhi[..., j]) for j in range(self.n)])
        rho = np.max(rows, axis=-1)
        return C, rows, rho, good & (rho < 1.0)

    @staticmethod
    def _apply_inverse(C, rows, rho, glo, ghi):
        """Enclosure of ``A^-1 g`` for every ``A`` of :meth:`_inverse_bound`'s set and ``g`` in
        ``[g]`` (N, ..., n): ``y = C g + (I - C A) y`` gives ``|y|_inf <= |C g|_inf / (1 - rho)``,
        hence ``y in C g + rows |y|_inf``. ``C`` (N, n, n), ``rows`` (N, n), ``rho`` (N,)."""
        ext = (slice(None),) + (None,) * (glo.ndim - 2)
        ylo, yhi = linalg.matmul_point(C[ext], glo, ghi, vector=True)
        den = ia.sub(1.0, 1.0, rho, rho)[0][ext]                                 # <= 1 - rho
        big = np.max(ia.mag(ylo, yhi), axis=-1)
        eta = ia.div(big, big, den, den)[1]                                      # >= |y|_inf
        rad = up_mul_nonneg(rows[ext], eta[..., None])
        return ia.add(ylo, yhi, -rad, rad)

    def _witness_basis(self, Wf):
        """The basis ``S`` (N, n) of largest ``|det|`` of the centre's unit columns ``Wf`` and the free
        cables ``Fr`` (N, m - n)."""
        dets = np.abs(np.linalg.det(Wf[:, :, self._bases].transpose(0, 2, 1, 3)))   # (N, C)
        best = np.argmax(dets, axis=1)
        return self._bases[best], self._free_of[best]

    def _witness_family(self, Wf, Lf, tau0, R, basis=None):
        """The affine witness family of :meth:`_witness_inner` per box: the basis ``S`` (N, n), the free
        cables ``Fr`` (N, m - n) and ``coef`` (N, 1 + n, m - n) ``= [sig_F^c ; Phi^T] = [tau^0_F ;
        R_F^T] / L_F(m)`` (floats, taken as exact: the free scaled tensions of target ``T`` are
        ``coef[0] + coef[1:]^T (T - T_c)``; ``basis``: ``(S, Fr)`` if already chosen by
        :meth:`_witness_basis`)."""
        S, Fr = self._witness_basis(Wf) if basis is None else basis
        LfF = np.take_along_axis(Lf, Fr, axis=1)
        coef = np.concatenate([np.take_along_axis(tau0, Fr, axis=1)[:, None, :],
                               np.swapaxes(np.take_along_axis(R, Fr[:, :, None], axis=1), 1, 2)], axis=1)
        return S, Fr, coef / LfF[:, None, :]

    def _witness_inner(self, xlo, xhi, X, Wf, Lf, tau0, R, basis=None):
        """INNER by tension witnesses affine in the target (the proof of a wfw-paving inner leaf's claim).

        ``tau0`` (N, m), ``R`` (N, m, n): float tensions ``tau(T) = tau0 + R (T - T_c)`` at the box
        centre ``m`` (a heuristic guess, :meth:`_affine_witness`; ``T_c`` the mean vertex). The free
        scaled tensions are held constant on the box, affine in the target: ``sig_F(T) = sig_F^c +
        Phi (T - T_c)`` with ``sig_F^c = tau0_F / L_F(m)``, ``Phi = R_F / L_F(m)``.
        Then the witness ``sig_S(x, T) = A(x)^-1 (T - sum_F l_j(x) sig_F(T))`` is affine in ``T``
        too, and so are the tensions: ``tau(x, T_p) = tau^0(x) + sum_k (T_p - T_c)_k tau^k(x)``,
        where ``tau^0`` is the witness of the target ``T_c`` with ``sig_F^c`` and ``tau^k`` that of
        the target ``e_k`` with ``Phi e_k`` (the free tensions ``sig_F(T) L_F(x)``). Each is enclosed
        over the box by :meth:`_basis_tension_forms` (n + 1 forms instead of one per vertex: 7
        against 64 for a 6-d wrench box), and ``T_p - T_c`` by outward-rounded intervals.

        INNER when every ``tau_j(x, T_p)`` lies in ``[tmin_j, tmax_j]`` for every vertex, i.e. every
        vertex (hence, by convexity, every wrench of the required set) is balanced with admissible
        tensions at every pose of the box. With ``witness_kernel == "compiled"`` the same forms are
        evaluated box by box (:func:`certify.wfw_kernels.witness_inner`, the same outward-rounded
        operations with the scalar kernels of :mod:`intervalcdpr.compiled`)."""
        N, n = len(xlo), self.n
        S, Fr, coef = self._witness_family(Wf, Lf, tau0, R, basis)
        if self.witness_kernel == "compiled":
            from .wfw_kernels import witness_inner

            return witness_inner(xlo, xhi, S, Fr, coef, self._centre_target, self._vertex_offsets, self.alo,
                                 self.ahi, self.rlo, self.rhi, self.Elo, self.Ehi, self.tmin, self.tmax)[0]
        if X is None:
            X = self._columns_and_lengths(xlo, xhi)
        Llo, Lhi = X[2], X[3]
        T = np.concatenate([np.broadcast_to(self._centre_target, (N, 1, n)),
                            np.broadcast_to(np.eye(n), (N, n, n))], axis=1)          # (N, 1 + n, n)
        (centre, c1, rest, sX, LS), ok = self._basis_tension_forms(xlo, xhi, X, S, Fr, T, coef)
        d = self.dim
        # each part of vertex p: part^0 + sum_k dT_pk part^k (dT exact floats), one batched product
        Z = [np.concatenate([centre[h], c1[h].reshape(N, n + 1, n * d), rest[h], sX[h]], axis=-1) for h in (0, 1)]
        plo, phi = _dot_point(np.swapaxes(Z[0][:, 1:], 1, 2), np.swapaxes(Z[1][:, 1:], 1, 2), self._vertex_offsets)
        plo, phi = ia.add(plo, phi, Z[0][:, 0, :, None], Z[1][:, 0, :, None])        # (N, n(3 + d), P)

        def part(a, b):
            return plo[:, a:b], phi[:, a:b]
        cen, c1p, res, sXp = part(0, n), part(n, n + n * d), part(n + n * d, 2 * n + n * d), part(2 * n + n * d, None)
        # c1 . delta with delta in [-h, h] (h >= |x - m|): +-sum_q mag(c1_q) h_q
        dlo, dhi = ia.sub(xlo, xhi, *(ia.mid(xlo, xhi),) * 2)
        h = np.maximum(-dlo, dhi)                                                    # (N, d)
        mag = ia.mag(*c1p).reshape(N, n, d, -1)
        lin = up_sum_nonneg([up_mul_nonneg(mag[:, :, q], h[:, q, None, None]) for q in range(d)])
        slo, shi = ia.add(*ia.add(*cen, -lin, lin), *res)
        nat = ia.mul(*sXp, np.swapaxes(LS[0], 1, 2), np.swapaxes(LS[1], 1, 2))
        slo, shi = np.maximum(slo, nat[0]), np.minimum(shi, nat[1])                 # (N, n_cab, P)
        okS = np.all((slo >= self.tmin[S][:, :, None]) & (shi <= self.tmax[S][:, :, None]), axis=(1, 2))
        # sig_F(T_p) = sig_F^c + Phi [dT_p], times L_F over the box
        fF = np.swapaxes(coef[:, 1:], 1, 2)                                          # (N, F, n)
        flo, fhi = _dot_point(fF, fF, self._vertex_offsets)                         # (N, F, P)
        flo, fhi = ia.add(flo, fhi, coef[:, 0, :, None], coef[:, 0, :, None])
        LF = (np.take_along_axis(Llo, Fr, axis=1)[:, :, None], np.take_along_axis(Lhi, Fr, axis=1)[:, :, None])
        tFlo, tFhi = ia.mul(flo, fhi, *LF)
        okF = np.all((tFlo >= self.tmin[Fr][:, :, None]) & (tFhi <= self.tmax[Fr][:, :, None]), axis=(1, 2))
        # the family's coefficients are exact floats of the proof: a NaN one proves nothing (the
        # interval products would read it as 0)
        return ok & okS & okF & np.all(np.isfinite(coef), axis=(1, 2))

    def _basis_tension_forms(self, xlo, xhi, X, S, Fr, T, sigF):
        """Enclosures over each box of the basis tensions of tension witnesses (second-order form).

        For each box: the basis ``S`` (N, n) and free cables ``Fr`` (N, m - n), and per target
        ``p``: a float target ``T_p`` (N, Q, n) and float free scaled tensions ``sig_F`` (N, Q, m - n),
        held constant on the box. With ``A(x) = [l_j(x)]_{j in S}`` (affine in ``x``) and
        ``b_p(x) = T_p - sum_F l_j(x) sig_j``, ``sig_S(x) = A(x)^-1 b_p(x)`` balances ``T_p``.
        Exactly (everything is affine in ``x``, ``delta = x - m``, ``E_q = dA/dx_q``):

        * ``sig_S(x) - sig_S(m) = sum_k Y_k delta_k - sum_{q,k} Z_qk delta_q delta_k`` with
          ``Y_k = A(m)^-1 g_k`` (``g_k`` the columns of ``G_p = -sum_j sig_j(m) dl_j/dx``) and
          ``Z_qk = A(x)^-1 E_q Y_k``: a second-order form whose first-order part is taken at the
          centre (the enclosure of ``A(x)^-1`` over the box, by :meth:`_apply_inverse`, which also
          proves ``A(x)`` regular on the box, enters only at second order);
        * ``tau_j = sig_j L_j``: ``tau(x) - tau(m) = (Y L(m) + sig(m) grad L(m)) . delta +
          (Z-part) L(m) + dsig (L(x) - L(m)) + sig(m) rem`` with the Taylor remainder of the
          Euclidean length ``rem in [0, |delta|^2 / (2 L_min)]`` (its Hessian is PSD with
          eigenvalues <= 1 / L), intersected with the natural form ``sig([x]) L([x])``.

        Returns ``((centre, c1, rest, sX, L), ok)``, intervals: for every ``x`` of the box where ``ok``
        (N,) (``A(x)`` proven regular, every ``L_j > 0``), ``tau_S(x)`` of target ``p`` lies in
        ``centre + c1 . [delta] + rest`` (``centre``, ``rest`` (N, Q, n), ``c1`` (N, Q, n, d)) and in
        ``sX L`` (the natural form; ``sX`` (N, Q, n) encloses ``sig_S(x)``, ``L`` (N, 1, n) the
        lengths). Every part is linear in ``(T_p, sig_F)`` except ``rest``, whose second-order
        parts are sums of such linear terms times factors that do not depend on the target: so the
        parts of an affine family of targets are the same affine combination of the parts
        (:meth:`_witness_inner`).
        """
        N, n, m, d = len(xlo), self.n, self.m, self.dim
        P = T.shape[1]
        Wlo, Whi, Llo, Lhi = X
        xm = ia.mid(xlo, xhi)
        Mlo, Mhi, Lmlo, Lmhi = self._columns_and_lengths(xm, xm)

        def take(A, idx):
            return np.take_along_axis(A, idx[:, None, :], axis=2)

        def cab(A, idx):
            return np.take_along_axis(A, idx, axis=1)[:, None]                         # (N, 1, k)

        C, rows_m, rho_m, ok_m = self._inverse_bound(take(Mlo, S), take(Mhi, S))
        _, rows_x, rho_x, ok_x = self._inverse_bound(take(Wlo, S), take(Whi, S), C)
        # b_p(m) = T_p - sum_F l_j(m) sig_j   (N, P, n)
        blo = np.array(np.broadcast_to(T, (N, P, n)), dtype=float)
        bhi = blo.copy()
        MFlo, MFhi = take(Mlo, Fr), take(Mhi, Fr)
        for c in range(m - n):
            s = sigF[:, :, c, None]
            blo, bhi = ia.sub(blo, bhi, *ia.mul(MFlo[:, None, :, c], MFhi[:, None, :, c], s, s))
        # sig_S(m) = sig~ + A(m)^-1 (b - A(m) sig~)
        MSlo, MShi = take(Mlo, S), take(Mhi, S)
        sg = np.einsum("nij,npj->npi", C, ia.mid(blo, bhi))
        rlo, rhi = blo, bhi
        for c in range(n):
            s = sg[:, :, c, None]
            rlo, rhi = ia.sub(rlo, rhi, *ia.mul(MSlo[:, None, :, c], MShi[:, None, :, c], s, s))
        sSlo, sShi = ia.add(sg, sg, *self._apply_inverse(C, rows_m, rho_m, rlo, rhi))   # (N, P, n)
        # G_p = -sum_j sig_j dl_j/dx   (N, P, n, d)
        ES = (self.Elo[:, S, :].transpose(1, 2, 0, 3), self.Ehi[:, S, :].transpose(1, 2, 0, 3))   # (N, n_cab, n, d)
        EF = (self.Elo[:, Fr, :].transpose(1, 2, 0, 3), self.Ehi[:, Fr, :].transpose(1, 2, 0, 3))
        Glo = np.zeros((N, P, n, d))
        Ghi = np.zeros((N, P, n, d))
        for c in range(n):
            p = ia.mul(ES[0][:, None, c], ES[1][:, None, c], sSlo[:, :, c, None, None], sShi[:, :, c, None, None])
            Glo, Ghi = ia.sub(Glo, Ghi, *p)
        for c in range(m - n):
            s = sigF[:, :, c, None, None]
            Glo, Ghi = ia.sub(Glo, Ghi, *ia.mul(EF[0][:, None, c], EF[1][:, None, c], s, s))
        Ylo, Yhi = self._apply_inverse(C, rows_m, rho_m, np.swapaxes(Glo, 2, 3), np.swapaxes(Ghi, 2, 3))  # (N, P, k, cab)
        # E_q Y_k  (N, P, q, k, n): sum over the basis cables c of E[row, c, q] Y_k[c]
        EYlo = EYhi = None
        for c in range(n):
            e = (ES[0][:, None, c].transpose(0, 1, 3, 2)[:, :, :, None, :],
                 ES[1][:, None, c].transpose(0, 1, 3, 2)[:, :, :, None, :])             # (N, 1, q, 1, n)
            y = (Ylo[:, :, None, :, c, None], Yhi[:, :, None, :, c, None])              # (N, P, 1, k, 1)
            p = ia.mul(*e, *y)
            EYlo, EYhi = p if EYlo is None else ia.add(EYlo, EYhi, *p)
        Zlo, Zhi = self._apply_inverse(C, rows_x, rho_x, EYlo, EYhi)                   # (N, P, q, k, cab)
        dlo, dhi = ia.sub(xlo, xhi, xm, xm)                                            # (N, d)
        zero = np.zeros((N, P, n))
        Yt = (np.swapaxes(Ylo, 2, 3), np.swapaxes(Yhi, 2, 3))                          # (N, P, cab, k)
        D1 = _lin_range(zero, zero, *Yt, dlo[:, None, None, :], dhi[:, None, None, :])
        D2lo, D2hi = zero, zero
        for q in range(d):
            for k in range(d):
                dd = (ia.sqr(dlo[:, q], dhi[:, q]) if q == k else ia.mul(dlo[:, q], dhi[:, q], dlo[:, k], dhi[:, k]))
                D2lo, D2hi = ia.sub(D2lo, D2hi, *ia.mul(Zlo[:, :, q, k], Zhi[:, :, q, k],
                                                        dd[0][:, None, None], dd[1][:, None, None]))
        dsig = ia.add(*D1, D2lo, D2hi)                                                 # sig_S(x) - sig_S(m)
        # lengths of the basis cables: L(m), grad L = -l / L at m and over the box, L(x) - L(m)
        LmS = (cab(Lmlo, S), cab(Lmhi, S))
        LXS = (cab(Llo, S), cab(Lhi, S))
        gm = ia.div(-take(Mhi[:, :d], S), -take(Mlo[:, :d], S), *LmS)                  # (N, d, n)
        gX = ia.div(-take(Whi[:, :d], S), -take(Wlo[:, :d], S), *LXS)
        zl = np.zeros((N, 1, n))
        dL = _lin_range(zl, zl, np.swapaxes(gX[0], 1, 2)[:, None], np.swapaxes(gX[1], 1, 2)[:, None],
                        dlo[:, None, None, :], dhi[:, None, None, :])                  # (N, 1, n)
        nat_dL = ia.sub(*LXS, *LmS)
        dL = (np.maximum(dL[0], nat_dL[0]), np.minimum(dL[1], nat_dL[1]))
        # first-order coefficients c1_k = Y_k L(m) + sig(m) dL/dx_k(m)
        c1 = ia.add(*ia.mul(*Yt, LmS[0][..., None], LmS[1][..., None]),
                    *ia.mul(sSlo[..., None], sShi[..., None], np.swapaxes(gm[0], 1, 2)[:, None],
                            np.swapaxes(gm[1], 1, 2)[:, None]))                        # (N, P, cab, k)
        centre = ia.mul(sSlo, sShi, *LmS)
        rest = ia.add(*ia.mul(D2lo, D2hi, *LmS), *ia.mul(*dsig, *dL))
        d2 = _sum_terms(*ia.sqr(dlo, dhi))[1]                                         # >= |delta|^2
        rem = ia.div(d2[:, None, None], d2[:, None, None], *ia.mul(2.0, 2.0, LXS[0], LXS[0]))[1]   # (N, 1, n)
        rest = ia.add(*rest, *ia.mul(sSlo, sShi, np.zeros_like(rem), rem))
        sX = ia.add(sSlo, sShi, *dsig)
        return (centre, c1, rest, sX, LXS), ok_m & ok_x & np.all(Llo > 0, axis=1)

    def _centre_facets(self, Wf):
        """The float hyperplane test at the box centres (heuristic: it chooses, proves nothing).

        ``Wf`` (N, n, m): the centres' unit wrench matrices. For every (n-1)-subset ``I`` of columns the
        normal ``c_I`` (cofactors: ``c_I . y = det[W_I, y]``) and its negative give the support
        ``h(c) = sum_j max(c . w_j tmax_j, c . w_j tmin_j)`` of the available wrench set (a zonotope:
        these are all its facet directions), so a vertex ``T_p`` is balanced at the centre iff
        ``c . T_p <= h(c)`` for all of them. Returns the direction of largest violation
        ``(max_p c . T_p - h(c)) / |c|`` per box (N, n) and that violation (N,) (``<= 0``: the centre is
        in the WFW, up to float rounding)."""
        if self.witness_kernel == "compiled":
            from .wfw_kernels import FacetTables, centre_facets

            if not hasattr(self, "_facet_tables"):
                self._facet_tables = FacetTables(self.plan)
            return centre_facets(self._facet_tables, Wf, self.tmin, self.tmax, self.V, self._box_centre,
                                 self._box_radius, self._targets_are_box)
        c = self.plan.normals_float(Wf)                                               # (N, K, n)
        return self._most_violated(Wf, np.concatenate([c, -c], axis=1))               # (N, 2K, n)

    def _most_violated(self, Wf, c):
        """Of the float directions ``c`` (N, Q, n) per box, the one of largest violation
        ``(max_p c . T_p - h(c)) / |c|`` at the centre (``h(c) = sum_j max(c . w_j tmax_j, c . w_j
        tmin_j)``, the support of the available wrench set ``W(m) [tmin, tmax]``), and that violation."""
        a = c @ Wf                                                                    # (N, Q, m)
        h = (np.maximum(a * self.tmax, a * self.tmin)).sum(-1)
        if self._targets_are_box:       # max over the box's vertices in closed form
            cv = c @ self._box_centre + np.abs(c) @ self._box_radius
        else:
            cv = (c @ self.V.T).max(axis=-1)                                          # (N, Q)
        norm = np.linalg.norm(c, axis=-1)
        with np.errstate(divide="ignore", invalid="ignore"):
            viol = np.where(norm > 1e-12 * norm.max(axis=1, keepdims=True), (cv - h) / norm, -np.inf)
        best = np.argmax(viol, axis=1)
        return c[np.arange(len(Wf)), best], viol[np.arange(len(Wf)), best]

    def _affine_witness(self, Wf):
        """Float tensions ``tau(T) = tau0 + R (T - T_c)`` at the box centres with a large robust margin
        over the vertices' bounding box (:func:`affine_margin_tensions`; heuristic: the proof is
        :meth:`_witness_inner`). Returns ``(tau0 (N, m), R (N, m, n), s (N,))``."""
        Tc = np.broadcast_to(self._centre_target, (len(Wf), self.n))
        return affine_margin_tensions(Wf, Tc, self._target_radius, self.tmin, self.tmax, **self.witness_solver,
                                      kernel=self.witness_kernel)

    def _column_slopes(self, Wf, Lf):
        """Float derivatives ``dw_j/dx`` (N, m, n, d) of the unit columns at the centres:
        ``-[I ; M_j] (I - u_j u_j^T) / L_j`` (``M_j u`` the moment of ``u`` about ``r_j``)."""
        d = self.dim
        u = np.swapaxes(Wf[:, :d, :], 1, 2)                                          # (N, m, d)
        P = (np.eye(d) - u[..., :, None] * u[..., None, :]) / Lf[..., None, None]     # (N, m, d, d)
        r = self._r_mid
        if d == 2:
            M = np.stack([-r[:, 1], r[:, 0]], axis=-1)[:, None, :]                  # (m, 1, 2)
        else:
            z = np.zeros(len(r))
            M = np.stack([np.stack([z, -r[:, 2], r[:, 1]], -1), np.stack([r[:, 2], z, -r[:, 0]], -1),
                          np.stack([-r[:, 1], r[:, 0], z], -1)], axis=1)             # (m, 3, 3): M a = r x a
        return -np.concatenate([P, M[None] @ P], axis=2)                              # (N, m, n, d)

    def _inner_hopeless(self, xlo, xhi, Wf, Lf, tau0, R, basis=None):
        """Boxes on which the witness proof would fail anyway (a float first-order estimate; skipping
        them only leaves them UNKNOWN): some cable's tension, for the centre target, varies over the
        box by more than its robust margin at the centre."""
        d, N = self.dim, len(xlo)
        S, Fr = self._witness_basis(Wf) if basis is None else basis
        dW = self._column_slopes(Wf, Lf)                                              # (N, m, n, d)
        u = np.swapaxes(Wf[:, :d, :], 1, 2)
        tF = np.take_along_axis(tau0, Fr, axis=1)
        dtF = -tF[..., None] * np.take_along_axis(u, Fr[..., None], axis=1)           # (N, F, d): sigma_F fixed
        rhs = np.einsum("bj,bjnd->bnd", tau0, dW) + np.take_along_axis(Wf, Fr[:, None, :], axis=2) @ dtF
        dtS = -np.linalg.solve(np.take_along_axis(Wf, S[:, None, :], axis=2), rhs)    # (N, n, d)
        h = 0.5 * (xhi - xlo)
        spread = np.zeros((N, self.m))
        np.put_along_axis(spread, S, (np.abs(dtS) * h[:, None, :]).sum(-1), axis=1)
        np.put_along_axis(spread, Fr, (np.abs(dtF) * h[:, None, :]).sum(-1), axis=1)
        margin = np.minimum(tau0 - self.tmin, self.tmax - tau0) - np.abs(R @ self._vertex_offsets.T).max(axis=-1)
        return np.any(spread > self.witness_screen["inner"] * margin, axis=1)

    def _outer_hopeless(self, xlo, xhi, Wf, Lf, c, viol):
        """Boxes on which the OUTER proof with the direction ``c`` would fail anyway (float first-order
        estimate): the support ``sum_j max(c . w_j tmax_j, c . w_j tmin_j)`` varies over the box by more
        than the centre's violation ``viol |c|``."""
        g = np.einsum("bn,bmnd->bmd", c, self._column_slopes(Wf, Lf))                # (N, m, d)
        a = np.einsum("bn,bnm->bm", c, Wf)
        t = np.where(a > 0, self.tmax, self.tmin)
        spread = (t[..., None] * np.abs(g) * (0.5 * (xhi - xlo))[:, None, :]).sum(axis=(1, 2))
        return spread > self.witness_screen["outer"] * viol * np.linalg.norm(c, axis=1)

    def _normal_outer(self, xlo, xhi, X, c):
        """OUTER by a float direction ``c`` (N, n) per box (the centre's most violated facet normal,
        :meth:`_centre_facets`): ``max_p c . T_p > sup_x sum_j max(g_j(x) tmax_j, g_j(x) tmin_j)``,
        ``g_j = c . l_j / L_j`` enclosed over the box (natural form intersected with the mean-value form;
        ``c . l_j`` is affine in ``x``). Then that ``T_p`` is outside ``AWS(x)`` at every pose of the box.
        ``witness_kernel == "compiled"``: the same operations box by box
        (:func:`certify.wfw_kernels.normal_outer`)."""
        if self.witness_kernel == "compiled":
            from .wfw_kernels import normal_outer

            return normal_outer(xlo, xhi, c, self.V, self.alo, self.ahi, self.rlo, self.rhi, self.Elo, self.Ehi,
                                self.tmin, self.tmax)[0]
        d = self.dim
        Wlo, Whi, Llo, Lhi = self._columns_and_lengths(xlo, xhi) if X is None else X
        xm = ia.mid(xlo, xhi)
        Mlo, Mhi, Lmlo, Lmhi = self._columns_and_lengths(xm, xm)
        # q_j(x) = c . l_j(x) = q_j(m) + sum_k (c . E_jk) delta_k
        cc = c[:, :, None]
        q0 = _sum_terms(*ia.mul(Mlo, Mhi, cc, cc), axis=1)                              # (N, m)
        cE = _sum_terms(*ia.mul(self.Elo[None], self.Ehi[None], cc[..., None], cc[..., None]), axis=1)  # (N, m, d)
        dlo, dhi = ia.sub(xlo, xhi, xm, xm)
        qX = _lin_range(*q0, *cE, dlo[:, None, :], dhi[:, None, :])
        nat = ia.div(*qX, Llo, Lhi)
        g0 = ia.div(*q0, Lmlo, Lmhi)
        L3 = ia.mul(*ia.sqr(Llo, Lhi), Llo, Lhi)
        t1 = ia.div(*cE, Llo[..., None], Lhi[..., None])
        qL = ia.div(*qX, *L3)
        t2 = ia.mul(qL[0][..., None], qL[1][..., None], np.swapaxes(Wlo[:, :d], 1, 2), np.swapaxes(Whi[:, :d], 1, 2))
        mv = _lin_range(*g0, *ia.add(*t1, *t2), dlo[:, None, :], dhi[:, None, :])
        ghi = np.minimum(nat[1], mv[1])
        fhi = np.maximum(ia.mul(ghi, ghi, self.tmax, self.tmax)[1], ia.mul(ghi, ghi, self.tmin, self.tmin)[1])
        hsup = _sum_terms(fhi, fhi)[1]
        cT = _dot_point(c, c, self.V)[0].max(axis=1)                                  # <= c . T_p for some p
        return (cT > hsup) & np.all(Llo > 0, axis=1)

    def _classify_witness(self, xlo, xhi):
        """The witness test: the centre's float hyperplane test picks the claim (feasible centre: try
        INNER with affine tension witnesses; infeasible: try OUTER with the most violated facet normal)."""
        N = len(xlo)
        xm = ia.mid(xlo, xhi)
        Wf, Lf = self._centre_geometry(xm)
        cdir, viol = self._centre_facets(Wf)
        v = np.full(N, _UNKNOWN, dtype=np.int8)
        i = np.flatnonzero(viol <= 0)
        if len(i):
            tau0, R, s = self._affine_witness(Wf[i])
            k = s > 0
            i, tau0, R = i[k], tau0[k], R[k]
        if len(i):
            S, Fr = self._witness_basis(Wf[i])           # chosen once for the screen and the proof
            k = ~self._inner_hopeless(xlo[i], xhi[i], Wf[i], Lf[i], tau0, R, (S, Fr))
            i, tau0, R, S, Fr = i[k], tau0[k], R[k], S[k], Fr[k]
        if len(i):
            v[i[self._witness_inner(xlo[i], xhi[i], None, Wf[i], Lf[i], tau0, R, (S, Fr))]] = _INNER
        j = np.flatnonzero(viol > 0)
        if len(j):
            j = j[~self._outer_hopeless(xlo[j], xhi[j], Wf[j], Lf[j], cdir[j], viol[j])]
        if len(j):
            v[j[self._normal_outer(xlo[j], xhi[j], None, cdir[j])]] = _OUTER
        return v

    def classify(self, lo, hi) -> np.ndarray:
        lo = np.atleast_2d(np.asarray(lo, float))
        hi = np.atleast_2d(np.asarray(hi, float))
        if lo.shape[1] != self.dim:
            raise ValueError(f"classify: position boxes of {self.dim} coordinates expected, got {lo.shape[1]}")
        out = np.empty(len(lo), dtype=np.int8)
        with np.errstate(all="ignore"):
            for s in range(0, len(lo), self.sub_batch):
                out[s:s + self.sub_batch] = self._classify(lo[s:s + self.sub_batch], hi[s:s + self.sub_batch])
        return out

    def classify_points(self, x) -> np.ndarray:
        """Verdicts for single poses (degenerate boxes)."""
        x = np.atleast_2d(np.asarray(x, float))
        return self.classify(x, x)

    def fingerprint(self) -> str:
        from intervalcdpr.parallel import fingerprint_of

        return fingerprint_of("wfw", self.robot_name, self.dof, self.alo, self.ahi, self.blo, self.bhi,
                              self.Rlo, self.Rhi, self.tmin, self.tmax, self.wrench_vertices,
                              *(() if self.test == "hyperplane" else (self.test,)),
                              *(() if self.cable_model == "straight" else (self.cable_model, self.weights)))

    # -- float data for the LP cross-check -------------------------------------
    def lp_geometry(self):
        """Float (midpoint) anchors and rotation, as used by :func:`certify.wfw_reference.lp_margin`."""
        return ia.mid(self.alo, self.ahi), ia.mid(self.blo, self.bhi), ia.mid(self.Rlo, self.Rhi)


# ----------------------------------------------------------------------------
# orientation sets: total- and maximal-orientation workspaces (§5.1)
# ----------------------------------------------------------------------------

class OrientationWFWClassifier:
    """INNER/OUTER/UNKNOWN test of position boxes for the WFW over an *orientation box*.

    ``orientation``: planar ``(phi_lo, phi_hi)``; spatial ``[(rx_lo, rx_hi), (ry_lo, ry_hi),
    (rz_lo, rz_hi)]`` (degrees; see :func:`rotation_enclosure`). ``mode``:

    * ``"total"``: positions feasible for EVERY orientation of the box. ``[p]`` is INNER when
      ``[p] x [o']`` is certified INNER for every piece ``[o']`` of a cover of the box, OUTER when
      ``[p] x [o']`` is certified OUTER for at least one piece (or a single orientation of it).
    * ``"maximal"``: positions feasible for SOME orientation. INNER when some piece (or a single
      orientation, the piece's midpoint) gives INNER, OUTER when every piece of a cover gives OUTER.

    The cover starts with ``initial_pieces`` equal pieces per angle and bisects (per position
    box, at the midpoint of the relatively widest angle) the pieces whose verdict is UNKNOWN,
    down to ``min_piece`` (fraction of each angle's range, default 1/64); the undecided boxes
    are UNKNOWN. Per-piece classifiers are :class:`WFWClassifier` with the piece as an interval
    rotation (cached); ``**kw`` (``test``, ``base``, ``platform``, ...) is passed to them.
    """

    def __init__(self, robot, tmin, tmax, wrench_vertices, orientation, mode: str = "total",
                 min_piece: float = 1.0 / 64, initial_pieces: int = 1, point_witness: bool = True,
                 balance: float | None = 1.0, leaf_eps: float | None = None, **kw):
        if mode not in ("total", "maximal"):
            raise ValueError(f"orientation mode: expected 'total' or 'maximal', got {mode!r}")
        self.mode = mode
        self.dof, self.dim = robot.dof, robot.dim
        k = 1 if robot.dof == 3 else 3
        o = np.asarray(orientation, float).reshape(-1, 2) if np.size(orientation) == 2 * k else None
        if o is None or o.shape != (k, 2):
            raise ValueError(f"orientation: {robot.name} (dof {robot.dof}) takes {k} angle interval(s) (lo, hi)")
        if not np.all(np.isfinite(o)) or np.any(o[:, 0] > o[:, 1]):
            raise ValueError("orientation: each angle interval must be finite with lo <= hi")
        if not (0 < min_piece <= 1):
            raise ValueError("min_piece: must be in (0, 1] (a fraction of each angle's range)")
        if int(initial_pieces) < 1:
            raise ValueError("initial_pieces: must be at least 1")
        self.olo, self.ohi = o[:, 0].copy(), o[:, 1].copy()
        self.width = self.ohi - self.olo
        self.min_piece = float(min_piece)
        self.initial_pieces = int(initial_pieces)
        self.point_witness = bool(point_witness)
        if balance is not None and not (balance > 0):
            raise ValueError("balance: must be positive (or None)")
        self.balance = None if balance is None else float(balance)
        self.leaf_eps = None if leaf_eps is None else float(leaf_eps)
        self._args = (robot, tmin, tmax, wrench_vertices)
        self._kw = kw
        self._cache = {}
        self.base_classifier = self.piece_classifier(tuple(self.olo), tuple(self.ohi))
        self.robot_name = robot.name
        bc = self.base_classifier
        #: platform radius: a turn by dphi (rad) moves an anchor by at most rho * dphi
        self.rho = float(np.max(np.sqrt(np.sum(np.maximum(np.abs(bc.blo), np.abs(bc.bhi)) ** 2, axis=1))))

    def piece_classifier(self, lo, hi) -> "WFWClassifier":
        """The constant-orientation-box classifier of the orientation piece ``[lo, hi]`` (degrees; cached)."""
        key = (lo, hi)
        c = self._cache.get(key)
        if c is None:
            rot = [(a, b) if a != b else a for a, b in zip(lo, hi)]
            rot = rot[0] if self.dof == 3 else np.array([(r, r) if np.ndim(r) == 0 else r for r in rot], float)
            c = WFWClassifier(*self._args, rotation=rot, **self._kw)
            self._cache[key] = c
        return c

    def _initial_cover(self):
        q = self.initial_pieces
        grids = [np.linspace(a, b, q + 1) if b > a else np.array([a, a]) for a, b in zip(self.olo, self.ohi)]
        pieces = []
        for idx in itertools.product(*[range(len(g) - 1) for g in grids]):
            pieces.append((tuple(float(g[i]) for g, i in zip(grids, idx)),
                           tuple(float(g[i + 1]) for g, i in zip(grids, idx))))
        return pieces

    def split_axis(self, lo, hi) -> int | None:
        """The orientation axis to split the piece ``[lo, hi]`` on (its relatively widest), or ``None``
        once the piece is at the smallest width ``min_piece`` of the range."""
        rel = np.where(self.width > 0, (np.array(hi) - np.array(lo)) / np.where(self.width > 0, self.width, 1), 0)
        j = int(np.argmax(rel))
        return (j if rel[j] > self.min_piece * (1 + 1e-12) else None)

    def classify(self, lo, hi) -> np.ndarray:
        lo = np.atleast_2d(np.asarray(lo, float))
        hi = np.atleast_2d(np.asarray(hi, float))
        N = len(lo)
        total = self.mode == "total"
        # the universal quantifier's side: "all pieces have verdict A" -> box gets A;
        # the existential side: "some piece has verdict E" -> box gets E
        A, E = (_INNER, _OUTER) if total else (_OUTER, _INNER)
        decided = np.zeros(N, bool)
        verdict = np.full(N, _UNKNOWN, dtype=np.int8)
        failed = np.zeros(N, bool)            # some leaf piece undecided at the minimum width
        queue = {}                            # piece -> box indices still to examine with it
        for pc in self._initial_cover():
            queue[pc] = np.arange(N)
        while queue:
            nxt = {}
            for (plo, phi), idx in queue.items():
                idx = idx[~decided[idx]]
                if len(idx) == 0:
                    continue
                v = self.piece_classifier(plo, phi).classify(lo[idx], hi[idx])
                hit = v == E
                if self.point_witness and plo != phi and np.any(v == _UNKNOWN):
                    mid = tuple(0.5 * (a + b) for a, b in zip(plo, phi))
                    rest = v == _UNKNOWN
                    vw = self.piece_classifier(mid, mid).classify(lo[idx[rest]], hi[idx[rest]])
                    hit[np.flatnonzero(rest)[vw == E]] = True
                verdict[idx[hit]] = E
                decided[idx[hit]] = True
                und = idx[(v != A) & ~hit]
                if len(und) == 0:
                    continue
                j = self.split_axis(plo, phi)
                if j is None:
                    failed[und] = True
                    continue
                if self.balance is not None:
                    # bisect the orientation only while its effect (rho * dphi) dominates the
                    # position width; otherwise leave the box UNKNOWN for the paver to bisect the
                    # position (boxes at the paver's eps are always refined to min_piece)
                    wp = np.max(hi[und] - lo[und], axis=1)
                    turn = self.rho * math.radians(phi[j] - plo[j])
                    go = turn > self.balance * wp
                    if self.leaf_eps is not None:
                        go |= wp <= self.leaf_eps
                    failed[und[~go]] = True
                    und = und[go]
                    if len(und) == 0:
                        continue
                m = 0.5 * (plo[j] + phi[j])
                for a, b in ((plo, phi[:j] + (m,) + phi[j + 1:]), (plo[:j] + (m,) + plo[j + 1:], phi)):
                    nxt[(a, b)] = np.concatenate([nxt[(a, b)], und]) if (a, b) in nxt else und
            queue = nxt
        done_all = ~decided & ~failed
        verdict[done_all] = A
        return verdict

    def classify_points(self, x) -> np.ndarray:
        x = np.atleast_2d(np.asarray(x, float))
        return self.classify(x, x)

    def fingerprint(self) -> str:
        from intervalcdpr.parallel import fingerprint_of

        return fingerprint_of("wfw-orientation", self.base_classifier.fingerprint(), self.mode, self.olo,
                              self.ohi, self.min_piece, self.initial_pieces, self.point_witness,
                              self.balance, self.leaf_eps)

    def lp_geometry(self):
        return self.base_classifier.lp_geometry()


# ----------------------------------------------------------------------------
# paving
# ----------------------------------------------------------------------------

def default_domain(robot) -> tuple[np.ndarray, np.ndarray]:
    """The bounding box of the base anchors (positions only)."""
    a = robot.base_points()
    return a.min(axis=0), a.max(axis=0)


def wfw_paving(robot, tmin=None, tmax=None, wrench_vertices=None, rotation=None, domain=None, eps=None,
               backend: str = "serial", n_jobs: int = 2, scheduler: str | None = None, max_boxes=None,
               time_limit=None, classifier: WFWClassifier | None = None, progress=None, checkpoint=None,
               chunk_boxes: int = 4000, client=None, **classifier_kw):
    """Pave the constant-orientation WFW over a position ``domain`` ``(lo, hi)``.

    Returns the :class:`~intervalcdpr.paver.Paving` (INNER boxes: every pose wrench-feasible;
    OUTER: none is). ``domain`` defaults to the bounding box of the base anchors, ``eps`` to
    1/64 of its largest width. The run goes through :func:`intervalcdpr.parallel.run`, so
    serial, loky and dask give identical pavings.
    """
    from intervalcdpr.parallel import PaveJob, run

    if classifier is None:
        classifier = WFWClassifier(robot, tmin, tmax, wrench_vertices, rotation, **classifier_kw)
    lo, hi = default_domain(robot) if domain is None else (np.asarray(domain[0], float), np.asarray(domain[1], float))
    if eps is None:
        eps = float(np.max(hi - lo)) / 64
    if isinstance(classifier, OrientationWFWClassifier) and classifier.leaf_eps is None:
        classifier.leaf_eps = float(eps)     # boxes the paver will not split: full orientation cover
    # the orientation classifier makes one call per orientation piece: larger batches amortize it
    paver = Paver(classifier, eps=eps, batch=8192 if isinstance(classifier, OrientationWFWClassifier) else 1024)
    job = PaveJob(paver, classifier.fingerprint())
    return run(job, lo, hi, backend=backend, n_jobs=n_jobs, scheduler=scheduler, client=client, max_boxes=max_boxes,
               time_limit=time_limit, progress=progress, checkpoint=checkpoint, chunk_boxes=chunk_boxes)
