"""The statics of m = 6 inextensible catenaries at one pose, and a contractor for all its solutions.

Cable ``i`` of a 6-cable robot pulls the platform with ``-(H_i h_i + V_i z)``: ``H_i > 0`` the
horizontal force, ``V_i`` the vertical force at ``B_i`` applied *to the cable*, ``h_i`` the
horizontal unit vector from ``A_i`` toward ``B_i``. Two facts separate the problem:

* **the equilibrium is linear in the 12 forces**: ``A H + B V = b`` with the 6 x 6 matrices of
  columns ``A_i = -[h_i ; r_i x h_i]``, ``B_i = -[z ; r_i x z]`` and ``b = -w_ext``;
* **each cable's shape fixes V_i as a function of H_i alone**: with ``a = w xb / 2``,
  ``c = w zb / 2``, ``u = a / H``, ``S = H sinh u``, ``R = sqrt(S^2 + c^2)`` and
  ``C = c coth u`` (the inextensible catenary through ``A`` and ``B``, PROBLEMS.md §7.4),
  ``V_B = R + C`` and ``V_A = C - R`` (the vertical force at ``A``, so the tensions are
  ``T_B^2 = H^2 + V_B^2`` and ``T_A^2 = H^2 + V_A^2``).

``S`` decreases and ``coth u`` increases with ``H``, so ``V_B``, ``V_A`` and their derivatives are
sums of two *monotone* parts whose ranges over an interval of ``H`` are their values at its
ends (:func:`curve_enclosure`): tight enclosures without the dependency of a tape.
:class:`CtcCatenaryStatics` contracts boxes of the six ``ln H_i``, vectorized over boxes:

1. ``V_B`` and ``V_A`` from ``H`` (monotone parts), cut by the tension limit ``t_max``;
2. the linear statics in the 12 unknowns ``(H, V_B)``: every row of ``[A B]`` and of several
   preconditioned forms ``P [A B]`` (``P`` the inverse of a 6 x 6 block of pivot columns) is
   projected exactly on each unknown (each occurs once in a row);
3. back to ``H`` through each cable's curve where it is monotone on the box (certified by the
   sign of its derivative enclosure): float bisection for the cut, which is kept only if an
   outward-rounded evaluation proves it;
4. a Krawczyk step on ``F(H) = A H + B V_B(H) - b``, Jacobian ``A + B diag(V_B'(H))``.

Every step keeps every zero of the box (``X ∩ S ⊆ C(X) ⊆ X``); proofs of existence and
uniqueness are the solver's (Krawczyk on the tape of :class:`intervalcdpr.expr.System`, then arb).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from intervalcdpr import interval as ia
from intervalcdpr.contractors import Contractor, live_copy
from intervalcdpr.linalg import inv_mid, matmul, matmul_point

__all__ = ["CatenaryStatics", "curve_enclosure", "curve_float", "CtcCatenaryStatics"]


@dataclass(frozen=True)
class CatenaryStatics:
    """Enclosures of the data of the 6-cable inextensible catenary statics at one pose.

    ``a``, ``c``: pairs of (m,) arrays enclosing ``w_i xb_i / 2`` and ``w_i zb_i / 2``;
    ``M``: pair of (6, 2m) arrays enclosing ``[A B]``; ``b``: pair of (6,) arrays enclosing
    ``-w_ext``; ``tmax``: (m,) upper tension limits (at both ends)."""

    a: tuple
    c: tuple
    M: tuple
    b: tuple
    tmax: np.ndarray

    @property
    def m(self) -> int:
        return len(self.tmax)


# ----------------------------------------------------------------------------
# one cable's curve V(H): enclosures from monotone parts
# ----------------------------------------------------------------------------

def _sinh_cosh(ulo, uhi):
    e, ei = ia.exp(ulo, uhi), ia.exp(-uhi, -ulo)
    return ia.mul(*ia.sub(*e, *ei), 0.5, 0.5), ia.mul(*ia.add(*e, *ei), 0.5, 0.5)


def _at_points(u):
    """Narrow-interval pieces at a point-like ``u`` (an interval a few ulps wide):
    ``(sinh u / u, coth u, sinh u - u cosh u, u / sinh u)`` as intervals."""
    sh, ch = _sinh_cosh(*u)
    return (ia.div(*sh, *u), ia.div(*ch, *sh), ia.sub(*sh, *ia.mul(*u, *ch)), ia.div(*u, *sh))


def curve_enclosure(hlo, hhi, a, c, derivatives: bool = False) -> dict:
    """Outward enclosures over ``H in [hlo, hhi]`` (arrays broadcast with ``a``, ``c``, pairs):
    ``"VB"``, ``"VA"``, and with ``derivatives`` ``"dVB"``, ``"dVA"`` (``d/dH``).

    Each is a sum of monotone parts evaluated at the ends of the interval: ``S = a sinh(u)/u``
    (decreasing in ``H``), ``coth u`` (increasing), ``S' = sinh u - u cosh u`` (increasing) and
    ``q = u / sinh u`` (increasing), with ``u = a / H``; then ``R = sqrt(S^2 + c^2)``,
    ``V_B = R + c coth u``, ``V_A = c coth u - R``, ``R' = S S' / R``, ``(c coth u)' = c q^2 / a``.
    """
    (al, ah), (cl, ch) = a, c
    u_small = ia.div(al, ah, hhi, hhi)          # u at the largest H (and the smallest a)
    u_large = ia.div(al, ah, hlo, hlo)
    s_small, k_small, d_small, q_small = _at_points(u_small)
    s_large, k_large, d_large, q_large = _at_points(u_large)
    S = (ia.mul(*s_small, al, ah)[0], ia.mul(*s_large, al, ah)[1])
    K = (k_large[0], k_small[1])                 # coth u: increasing in H
    R = ia.sqrt(*ia.add(*ia.sqr(*S), *ia.sqr(cl, ch)))
    C = ia.mul(cl, ch, *K)
    out = {"VB": ia.add(*R, *C), "VA": ia.sub(*C, *R)}
    if derivatives:
        dS = (d_large[0], d_small[1])
        q = (q_large[0], q_small[1])
        dR = ia.div(*ia.mul(*S, *dS), *R)
        dC = ia.div(*ia.mul(cl, ch, *ia.sqr(*q)), al, ah)
        out["dVB"] = ia.add(*dR, *dC)
        out["dVA"] = ia.sub(*dC, *dR)
    return out


def curve_float(H, a, c):
    """Float ``(V_B, V_A)`` of the catenary with horizontal force ``H`` (arrays, broadcast)."""
    u = a / H
    with np.errstate(over="ignore"):
        R = np.sqrt((H * np.sinh(u)) ** 2 + c ** 2)
        C = c / np.tanh(u)
    return R + C, C - R


# ----------------------------------------------------------------------------
# the linear statics: rows projected on every unknown
# ----------------------------------------------------------------------------

def _pivot_sets(Mmid: np.ndarray, m: int) -> list[list[int]]:
    """Sets of 6 columns of ``[A B]`` (H_i is column i, V_i column m + i) forming an invertible
    block, one per starting cable: the columns taken greedily in the order
    ``H_s, V_s, H_{s+1}, V_{s+1}, ...`` when they raise the rank."""
    n = Mmid.shape[0]
    out = []
    for s in range(m):
        order = [j for k in range(m) for j in ((s + k) % m, m + (s + k) % m)]
        piv: list[int] = []
        for j in order:
            if np.linalg.matrix_rank(Mmid[:, piv + [j]], tol=1e-10 * np.abs(Mmid).max()) == len(piv) + 1:
                piv.append(j)
            if len(piv) == n:
                break
        if len(piv) == n and sorted(piv) not in [sorted(p) for p in out]:
            out.append(piv)
    return out


def _row_sets(st: CatenaryStatics):
    """The rows of ``[A B] x = b`` and of its preconditioned forms, as one stack of interval rows
    ``(Q_lo, Q_hi, r_lo, r_hi)`` of shapes (R, 2m) and (R,)."""
    Mlo, Mhi = st.M
    blo, bhi = st.b
    Mmid = ia.mid(Mlo, Mhi)
    rows = [(Mlo, Mhi, blo, bhi)]
    for piv in _pivot_sets(Mmid, st.m):
        P = np.linalg.inv(Mmid[:, piv])
        Q = matmul_point(P, Mlo, Mhi)
        r = matmul_point(P, blo, bhi)
        rows.append((Q[0], Q[1], r[0], r[1]))
    return tuple(np.concatenate([r[k] for r in rows]) for k in range(4))


def _project_rows(xlo, xhi, Qlo, Qhi, rlo, rhi):
    """Exact projection of each row ``sum_j Q_j x_j = r`` on each unknown: the box (N, n)
    intersected with ``(r - sum_{l != j} Q_l x_l) / Q_j`` over every row (where ``0 ∉ Q_j``)."""
    N, n = xlo.shape
    tlo, thi = ia.mul(Qlo[None], Qhi[None], xlo[:, None, :], xhi[:, None, :])     # (N, R, n)
    # prefix and suffix sums, outward: the sum without term j is pre_j + suf_{j+1}
    pre = [(np.zeros(tlo.shape[:2]), np.zeros(tlo.shape[:2]))]
    for j in range(n - 1):
        pre.append(ia.add(*pre[-1], tlo[..., j], thi[..., j]))
    suf = [(np.zeros(tlo.shape[:2]), np.zeros(tlo.shape[:2]))]
    for j in range(n - 1, 0, -1):
        suf.append(ia.add(*suf[-1], tlo[..., j], thi[..., j]))
    suf = suf[::-1]          # suf[j] = sum over l > j
    nlo, nhi = xlo.copy(), xhi.copy()
    for j in range(n):
        ok = (Qlo[:, j] > 0) | (Qhi[:, j] < 0)
        if not ok.any():
            continue
        rest = ia.add(*pre[j], *suf[j])
        num = ia.sub(rlo[None, ok], rhi[None, ok], rest[0][:, ok], rest[1][:, ok])
        q = ia.div(*num, Qlo[None, ok, j], Qhi[None, ok, j])
        with np.errstate(invalid="ignore"):
            nlo[:, j] = np.fmax(nlo[:, j], np.nanmax(q[0], axis=1))
            nhi[:, j] = np.fmin(nhi[:, j], np.nanmin(q[1], axis=1))
    return nlo, nhi


# ----------------------------------------------------------------------------
# back through the curve where it is monotone
# ----------------------------------------------------------------------------

BISECTIONS = 48


def _root(hlo, hhi, target, a, c, which: int, increasing):
    """Float bisection for ``V(H) = target`` on ``[hlo, hhi]`` (``V`` monotone there)."""
    lo, hi = hlo.copy(), hhi.copy()
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        v = curve_float(mid, a, c)[which]
        below = (v < target) == increasing        # the root is above mid
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    return lo, hi


def _cut_by_curve(hlo, hhi, vlo, vhi, a, c, which: int, slope):
    """``[hlo, hhi]`` cut to the H whose ``V`` (``which``: 0 for V_B, 1 for V_A) may lie in
    ``[vlo, vhi]``, on the entries where ``slope`` (an enclosure of ``V'``) has one sign.

    For an increasing ``V``: every ``H < h`` with ``V(h) < vlo`` proven (outward evaluation)
    has ``V(H) < vlo``, so ``h`` is a new lower end; likewise above. Mirrored when decreasing."""
    key = "VB" if which == 0 else "VA"
    inc, dec = slope[0] > 0, slope[1] < 0
    mono = (inc | dec) & (hlo < hhi)
    nlo, nhi = hlo.copy(), hhi.copy()
    if not mono.any():
        return nlo, nhi
    k = np.flatnonzero(mono.ravel())
    L, U = hlo.ravel()[k], hhi.ravel()[k]
    vl, vh = vlo.ravel()[k], vhi.ravel()[k]
    A = [np.broadcast_to(v, hlo.shape).ravel()[k] for v in a]
    Cc = [np.broadcast_to(v, hlo.shape).ravel()[k] for v in c]
    am, cm = 0.5 * (A[0] + A[1]), 0.5 * (Cc[0] + Cc[1])
    up = inc.ravel()[k]
    width = U - L
    # lower end: increasing V -> the root of V = vlo; decreasing -> of V = vhi
    t_low = np.where(up, vl, vh)
    t_high = np.where(up, vh, vl)
    newlo, newhi = L.copy(), U.copy()
    for target, is_low in ((t_low, True), (t_high, False)):
        fin = np.isfinite(target)
        if not fin.any():
            continue
        rlo, rhi = _root(L, U, np.where(fin, target, 0.0), am, cm, which, up)
        cand = np.clip(rlo - 1e-9 * width if is_low else rhi + 1e-9 * width, L, U)
        enc = curve_enclosure(cand, cand, A, Cc)[key]
        if is_low:
            # increasing: V(cand) < vlo; decreasing: V(cand) > vhi
            proven = np.where(up, enc[1] < target, enc[0] > target) & fin
            newlo = np.where(proven, np.maximum(newlo, cand), newlo)
        else:
            proven = np.where(up, enc[0] > target, enc[1] < target) & fin
            newhi = np.where(proven, np.minimum(newhi, cand), newhi)
    flat_lo, flat_hi = nlo.ravel(), nhi.ravel()
    flat_lo[k], flat_hi[k] = newlo, newhi
    return flat_lo.reshape(hlo.shape), flat_hi.reshape(hlo.shape)


# ----------------------------------------------------------------------------
# the contractor
# ----------------------------------------------------------------------------

class CtcCatenaryStatics(Contractor):
    """One pass of steps 1-4 of the module docstring on boxes of ``(ln H_1, ..., ln H_m)``."""

    def __init__(self, statics: CatenaryStatics):
        self.st = statics
        self.rows = _row_sets(statics)
        m = statics.m
        self.MH = (statics.M[0][:, :m], statics.M[1][:, :m])
        self.MV = (statics.M[0][:, m:], statics.M[1][:, m:])
        self.t2 = ia.sqr(statics.tmax, statics.tmax)

    def __repr__(self):
        return "CtcCatenaryStatics()"

    def contract(self, lo, hi):
        lo, hi, live = live_copy(lo, hi)
        if live.size:
            with np.errstate(all="ignore"):
                nlo, nhi = self._contract_H(*ia.exp(lo[live], hi[live]))
                elo, ehi = ia.log(nlo, nhi)
            elo, ehi = np.maximum(lo[live], elo), np.minimum(hi[live], ehi)
            empty = np.any(elo > ehi, axis=1) | np.any(np.isnan(elo) | np.isnan(ehi), axis=1)
            elo[empty], ehi[empty] = np.inf, -np.inf
            lo[live], hi[live] = elo, ehi
        return lo, hi

    def _contract_H(self, hlo, hhi):
        st, m = self.st, self.st.m
        a, c = st.a, st.c
        # 1. the vertical forces and the tension limit
        cur = curve_enclosure(hlo, hhi, a, c, derivatives=True)
        cap = ia.sqrt(*ia.sub(*self.t2, *ia.sqr(hlo, hlo)))[1]      # |V| <= sqrt(t^2 - H^2)
        cap = np.where(self.t2[1] - hlo * hlo < 0, -np.inf, cap)
        vlo, vhi = np.maximum(cur["VB"][0], -cap), np.minimum(cur["VB"][1], cap)
        dead = np.any(vlo > vhi, axis=1) | np.any((cur["VA"][0] > cap) | (cur["VA"][1] < -cap), axis=1)
        # 2. the linear statics in (H, V_B)
        xlo, xhi = _project_rows(np.concatenate([hlo, vlo], 1), np.concatenate([hhi, vhi], 1), *self.rows)
        hlo, hhi, vlo, vhi = xlo[:, :m], xhi[:, :m], xlo[:, m:], xhi[:, m:]
        dead |= np.any(xlo > xhi, axis=1)
        # 3. back through the curves (V_B to its interval, V_A to the tension limit)
        ok = ~dead[:, None] & (hlo <= hhi)
        hl, hh = np.where(ok, hlo, 1.0), np.where(ok, hhi, 1.0)
        cur = curve_enclosure(hl, hh, a, c, derivatives=True)
        hl, hh = _cut_by_curve(hl, hh, np.where(ok, vlo, -np.inf), np.where(ok, vhi, np.inf), a, c, 0, cur["dVB"])
        hl, hh = _cut_by_curve(hl, hh, -np.broadcast_to(cap, hl.shape), np.broadcast_to(cap, hl.shape), a, c, 1,
                               cur["dVA"])
        hlo, hhi = np.where(ok, hl, hlo), np.where(ok, hh, hhi)
        dead |= np.any(hlo > hhi, axis=1)
        # 4. Krawczyk on F(H) = A H + B V_B(H) - b
        alive = np.flatnonzero(~dead)
        if alive.size:
            hlo[alive], hhi[alive], gone = self._krawczyk(hlo[alive], hhi[alive])
            dead[alive[gone]] = True
        hlo[dead], hhi[dead] = np.inf, -np.inf
        return hlo, hhi

    def _F(self, hlo, hhi):
        VB = curve_enclosure(hlo, hhi, self.st.a, self.st.c)["VB"]
        f = ia.add(*matmul(self.MH[0][None], self.MH[1][None], hlo, hhi),
                   *matmul(self.MV[0][None], self.MV[1][None], *VB))
        return ia.sub(*f, *self.st.b)

    def _krawczyk(self, hlo, hhi):
        m = self.st.m
        d = curve_enclosure(hlo, hhi, self.st.a, self.st.c, derivatives=True)["dVB"]
        J = ia.add(self.MH[0][None], self.MH[1][None], *ia.mul(self.MV[0][None], self.MV[1][None],
                                                               d[0][:, None, :], d[1][:, None, :]))
        Y, good = inv_mid(*J)
        x = ia.mid(hlo, hhi)
        Fm = self._F(x, x)
        YF = matmul_point(Y, *Fm)
        E = ia.sub(np.eye(m)[None], np.eye(m)[None], *matmul_point(Y, *J))
        dx = ia.sub(hlo, hhi, x, x)
        k = ia.add(*ia.sub(x, x, *YF), *matmul(*E, *dx))
        ok = good & np.all(np.isfinite(k[0]) & np.isfinite(k[1]), axis=1)
        nlo = np.where(ok[:, None], np.maximum(hlo, k[0]), hlo)
        nhi = np.where(ok[:, None], np.minimum(hhi, k[1]), hhi)
        return nlo, nhi, np.any(nlo > nhi, axis=1)
