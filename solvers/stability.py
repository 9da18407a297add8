"""Certified stability of DGP equilibria (reduced Hessian, through the bordered KKT matrix).

An equilibrium of an under-constrained cable robot with taut set W is a KKT
point of the potential energy ``U = −F·x_G`` (constant load ``F`` at the
platform point ``G``) under the cable constraints
``h_i = ½(|s_i|² − ρ_i²) ≤ 0`` (i ∈ W), with multipliers ``μ_i = τ_i/ρ_i``.
It is (strictly) stable when the Hessian of the Lagrangian is positive
definite on the tangent space of the active constraints, i.e. the reduced
Hessian ``H_r = Zᵀ H Z`` is positive definite, ``Z`` a basis of
``null(Gᵀ)`` (PROBLEMS.md §4.5, validated on Carricato–Abbasnejad Table 3).

Local coordinates ``v = (δx, θ)``: ``δx`` moves the load point G and
``R(θ) = exp([θ]×) R0``. With ``r_i = B_i − G``, ``s_i = B_i − A_i`` and
``J_i = [I3, −[r_i]×]`` (so ``δs_i = J_i v`` to first order)::

    g_i = J_iᵀ s_i = [s_i ; r_i × s_i]                    (constraint gradients, 6×k)
    H   = Σ_{i∈W} μ_i ( J_iᵀ J_i + blockdiag(0₃, ½(s_i r_iᵀ + r_i s_iᵀ) − (s_i·r_i) I3) )

The second term is ``s_i`` times the second derivative of ``R(θ) r_i``; the
load potential is linear in ``δx`` (G is the reference point) and adds no
Hessian term. At a KKT point the inertia of ``H_r`` does not depend on the
chart (the gradient of the Lagrangian vanishes).

No null-space basis is enclosed. The bordered matrix ``K = [[H, G], [Gᵀ, 0]]``
satisfies (Gould 1985; Chabrillac & Crouzeix 1984), when ``G`` has full
column rank k::

    Inertia(K) = Inertia(Zᵀ H Z) + (k, k, 0).

So with ``(n_pos, n_neg)`` = the certified inertia of K (no zero eigenvalue):
``H_r ≻ 0  ⇔  n_pos == 6 and n_neg == k``, and ``n_neg > k`` proves a negative
eigenvalue of ``H_r``. Full column rank of G needs no separate test: if
``G u = 0`` with ``u ≠ 0`` then ``K [0; u] = 0``, so a K certified nonsingular
(every member of its enclosure) has G of full column rank.

The entries of H and G are sympy expressions in the formulation's variables
(from ``point_exprs``, ``g_expr``, ``tension_exprs``, the exact lengths and
base anchors), compiled once per formulation with
:class:`intervalcdpr.expr.System` and evaluated over the existence box (the
natural interval extension encloses the value at every point of the box);
:func:`intervalcdpr.linalg.certify_inertia` then proves the inertia of every
symmetric matrix in the enclosure of K, which contains the true K at every
point of the box, in particular at the equilibrium.

Scope of the verdicts: the taut set W is the one of the formulation. Slack
cables are assumed strictly slack (the formulation's inequalities; check them
for acceptance). ``stable = True`` is a strict local minimum of the potential
under the taut-cable constraints (second-order sufficient conditions with
strict complementarity, LICQ); adding further constraints keeps it a local
minimum. ``stable = False`` proves a direction of negative curvature on the
tangent space of the taut constraints, i.e. a strict non-minimum while the
slack cables stay slack.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import sympy

from intervalcdpr.expr import System
from intervalcdpr.linalg import certify_inertia

from .formulation import Formulation

__all__ = ["StabilityResult", "stability", "reduced_hessian_float", "kkt_float", "kkt_enclosure"]


@dataclass
class StabilityResult:
    """Verdict on one existence box.

    ``stable``: True only when the reduced Hessian is proven positive definite
    at every point of the box; False only when a negative eigenvalue of it is
    proven at every point of the box; None when nothing is proven.
    ``eigenvalues``: float eigenvalues of ``H_r`` at the box midpoint (float
    formula, orthonormal null-space basis; for reporting only, not proven).
    ``inertia``: the certified ``(n_pos, n_neg)`` of the bordered matrix K,
    or None. ``mu_lo``, ``mu_hi``: enclosures of ``μ_i = τ_i/ρ_i`` (i ∈ W).
    """

    stable: bool | None
    eigenvalues: np.ndarray
    reason: str
    inertia: tuple[int, int] | None = None
    mu_lo: np.ndarray = field(default_factory=lambda: np.empty(0))
    mu_hi: np.ndarray = field(default_factory=lambda: np.empty(0))


# --------------------------------------------------------------------------
# symbolic K
# --------------------------------------------------------------------------

def _skew(v) -> sympy.Matrix:
    return sympy.Matrix([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def _kkt_exprs(form: Formulation):
    """Sympy H (6×6), G (6×k) and μ (k) of the formulation, in its variables."""
    rob = form.robot
    Gp = sympy.Matrix(form.g_expr)
    H = sympy.zeros(6, 6)
    cols = []
    mus = []
    eye3 = sympy.eye(3)
    for i in form.taut:
        B = sympy.Matrix(form.point_exprs[i])
        A = sympy.Matrix(rob.cables[i].base)
        r = B - Gp
        s = B - A
        mu = sympy.sympify(form.tension_exprs[i]) / sympy.sympify(form.lengths[i])
        J = sympy.Matrix.hstack(eye3, -_skew(r))
        S = sympy.zeros(6, 6)
        S[3:, 3:] = (s * r.T + r * s.T) / 2 - s.dot(r) * eye3
        H += mu * (J.T * J + S)
        cols.append(sympy.Matrix.vstack(s, r.cross(s)))
        mus.append(mu)
    Gm = sympy.Matrix.hstack(*cols)
    return H, Gm, mus


class _Compiled:
    """The entries of H (upper triangle), G and μ compiled to one tape."""

    def __init__(self, form: Formulation):
        H, Gm, mus = _kkt_exprs(form)
        k = len(form.taut)
        self.k = k
        exprs, slots = [], []
        for a in range(6):
            for b in range(a, 6):
                exprs.append(H[a, b])
                slots.append(("H", a, b))
        for a in range(6):
            for j in range(k):
                exprs.append(Gm[a, j])
                slots.append(("G", a, j))
        for j in range(k):
            exprs.append(mus[j])
            slots.append(("mu", j, 0))
        self.slots = slots
        self.system = System(exprs, form.system.symbols)

    def evaluate(self, lo, hi):
        """Interval K (N, 6+k, 6+k) and μ (N, k) over boxes (N, d)."""
        vlo, vhi = self.system.eval(lo, hi)
        n = vlo.shape[0]
        k = self.k
        d = 6 + k
        klo = np.zeros((n, d, d))
        khi = np.zeros((n, d, d))
        mlo = np.zeros((n, k))
        mhi = np.zeros((n, k))
        for col, (kind, a, b) in enumerate(self.slots):
            if kind == "H":
                klo[:, a, b] = klo[:, b, a] = vlo[:, col]
                khi[:, a, b] = khi[:, b, a] = vhi[:, col]
            elif kind == "G":
                klo[:, a, 6 + b] = klo[:, 6 + b, a] = vlo[:, col]
                khi[:, a, 6 + b] = khi[:, 6 + b, a] = vhi[:, col]
            else:
                mlo[:, a], mhi[:, a] = vlo[:, col], vhi[:, col]
        return klo, khi, mlo, mhi


def _compiled(form: Formulation) -> _Compiled:
    c = form.__dict__.get("_stability_compiled")
    if c is None:
        c = _Compiled(form)
        form.__dict__["_stability_compiled"] = c
    return c


def kkt_enclosure(form: Formulation, lo, hi) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(klo, khi, mlo, mhi)`` over boxes ``[lo, hi]`` (N, d) of the formulation's variables: for
    every point x of box j, the bordered KKT matrix ``K(x) = [[H, G], [Gᵀ, 0]]`` lies in
    ``[klo[j], khi[j]]`` (N, 6+k, 6+k) and ``μ(x)`` in ``[mlo[j], mhi[j]]`` (N, k) (natural
    interval extension, compiled once per formulation)."""
    return _compiled(form).evaluate(lo, hi)


# --------------------------------------------------------------------------
# float formula (reporting)
# --------------------------------------------------------------------------

def _skew_f(v) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def kkt_float(form: Formulation, x) -> tuple[np.ndarray, np.ndarray]:
    """Float ``H`` (6×6) and ``G`` (6×k) at a float point ``x`` of the formulation's variables."""
    x = np.asarray(x, float)
    B, Gp, tau = form.points(x), form.com(x), form.tensions(x)
    H = np.zeros((6, 6))
    cols = []
    for i in form.taut:
        A = np.array([float(v) for v in form.robot.cables[i].base])
        r = B[i] - Gp
        s = B[i] - A
        mu = tau[i] / float(form.lengths[i])
        J = np.hstack([np.eye(3), -_skew_f(r)])
        S = np.zeros((6, 6))
        S[3:, 3:] = 0.5 * (np.outer(s, r) + np.outer(r, s)) - (s @ r) * np.eye(3)
        H += mu * (J.T @ J + S)
        cols.append(np.concatenate([s, np.cross(r, s)]))
    return H, np.array(cols).T.reshape(6, len(cols))


def reduced_hessian_float(form: Formulation, x) -> np.ndarray:
    """Float eigenvalues (ascending) of ``H_r = Zᵀ H Z`` at ``x``, Z an orthonormal basis of null(Gᵀ)."""
    H, Gm = kkt_float(form, x)
    k = Gm.shape[1]
    if not np.all(np.isfinite(H)) or not np.all(np.isfinite(Gm)):
        return np.full(max(6 - k, 0), np.nan)
    _, sv, vt = np.linalg.svd(Gm.T)
    tol = max(Gm.shape) * np.finfo(float).eps * (sv[0] if sv.size else 0.0)
    rank = int(np.sum(sv > tol))
    Z = vt[rank:].T
    return np.linalg.eigvalsh(Z.T @ H @ Z)


# --------------------------------------------------------------------------
# certified verdict
# --------------------------------------------------------------------------

def _verdict(k: int, inertia: tuple[int, int], mlo, mhi) -> tuple[bool | None, str, tuple | None]:
    bad_neg = np.flatnonzero(mhi < 0)
    unsure = np.flatnonzero(~(mlo > 0))
    if bad_neg.size:
        return None, (f"tension of taut cable(s) {[int(i) + 1 for i in bad_neg]} (in taut order) proven negative: "
                      "not an equilibrium of a cable robot"), None
    if unsure.size:
        return None, (f"tension of taut cable(s) {[int(i) + 1 for i in unsure]} (in taut order) not proven positive: "
                      "a zero multiplier needs the critical-cone test"), None
    if k > 6:
        return None, f"{k} taut cables: the constraint gradients cannot be independent", None
    n_pos, n_neg = inertia
    if n_pos < 0:
        return None, "inertia of the KKT matrix not certified (box too wide, or H_r or G nearly singular)", None
    if n_pos < k or n_neg < k:  # impossible when G has full rank (implied by K nonsingular)
        return None, f"inconsistent KKT inertia {inertia} for k = {k}", inertia
    hp, hn = n_pos - k, n_neg - k
    if hn == 0:
        return True, f"reduced Hessian positive definite (KKT inertia {inertia}, k = {k})", inertia
    return False, (f"reduced Hessian has {hn} negative and {hp} positive eigenvalue(s) "
                   f"(KKT inertia {inertia}, k = {k})"), inertia


def stability(form: Formulation, exist_lo, exist_hi):
    """Certified stability of the equilibrium in the box ``[exist_lo, exist_hi]``.

    The box (shape ``(d,)``, in the variables of ``form.system``) is usually
    the existence box of a certified root (:func:`intervalcdpr.krawczyk.inflate`).
    The verdict holds for every point of the box. For a batch of boxes
    ``(N, d)`` a list of results is returned.

    * ``stable=True``: ``μ_i > 0`` for every taut cable and the reduced
      Hessian is positive definite (certified KKT inertia ``(6, k)``);
    * ``stable=False``: ``μ_i > 0`` and the reduced Hessian has a negative
      eigenvalue (certified KKT inertia ``(p, q)`` with ``q > k``);
    * ``stable=None``: a taut tension not proven positive (may be 0; or
      proven negative, e.g. in the sign-free mode), or the inertia is not
      certified.
    """
    lo = np.asarray(exist_lo, float)
    hi = np.asarray(exist_hi, float)
    single = lo.ndim == 1
    lo, hi = np.atleast_2d(lo), np.atleast_2d(hi)
    k = len(form.taut)
    with np.errstate(all="ignore"):
        klo, khi, mlo, mhi = kkt_enclosure(form, lo, hi)
        npos, nneg = certify_inertia(klo, khi)
    out = []
    for j in range(lo.shape[0]):
        c = 0.5 * (lo[j] + hi[j])
        with np.errstate(all="ignore"):
            ev = reduced_hessian_float(form, c)
        stable, reason, inertia = _verdict(k, (int(npos[j]), int(nneg[j])), mlo[j], mhi[j])
        out.append(StabilityResult(stable, ev, reason, inertia, mlo[j].copy(), mhi[j].copy()))
    return out[0] if single else out
