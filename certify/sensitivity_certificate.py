"""The ``sensitivity-paving`` certificate kind: claims about kinematic-sensitivity / FKS maps, re-proven in arb.

A sensitivity-map certificate holds the robot (exact anchors), its fixed orientation, the criterion
(an upper bound ``sigma_d`` of the point or rotation sensitivity index, with ``controllable`` for
the planar 4-leg feasible-kinematic-sensitivity map) and the claim boxes with their proofs:
``inner`` (the criterion holds at every position of the box) or ``outer`` (it fails at every
position). Planar robots (``kind_version`` 1, :class:`PlanarSensitivityModel`) and spatial ones
(``kind_version`` 2, ``robot.dof`` 6, :class:`SpatialSensitivityModel`) are checked in arb at
:data:`SENS_PREC` bits; :func:`verify_sensitivity` checks a whole certificate (``ok`` only if every
claim is proven) and is registered with :func:`intervalcdpr.certificate.register_kind` when this
module is imported. The verifier uses nothing of the float solver tier; the writer is
:mod:`certify.sensitivity_certificate_writer`.

Format: docs/certificates.md (kind ``sensitivity-paving``).
"""
from __future__ import annotations

import itertools
import math

from flint import arb, arb_mat

from certify.arb_robot import arb_rotation, arb_square, read_anchors
from intervalcdpr.certificate import (CertificateError, PavingModel, Verification, check_kind_version, read_field,
                                      read_hex_vector, read_index, read_paving_domain, register_kind,
                                      verify_paving_boxes)

SENS_KIND = "sensitivity-paving"
SENS_KIND_VERSION = 1
#: kind_version 2 adds spatial robots (dof 6); planar maps are still written as version 1
SENS_KIND_VERSION_SPATIAL = 2
#: arb working precision (bits) of the sensitivity-paving checks
SENS_PREC = 128
_SENS_INDICES = ("point", "rotation")
_SENS_NORMS = ("inf", "2")
SENS_SIGNS = ((1, 1, 1), (1, 1, -1), (1, -1, 1), (1, -1, -1))
_SOLVE_SWEEPS = 12


def _meet(a, b):
    """Intersection of two enclosures of the same quantity (a non-finite one encloses nothing useful:
    the other is returned; ``a`` if arb cannot intersect them)."""
    if not b.is_finite():
        return a
    if not a.is_finite():
        return b
    return a.intersection(b) if a.overlaps(b) else a


def _arb_max(values):
    """The largest of exact arb points, or NaN (every comparison with it false, so every check using
    it fails) when some value is not finite."""
    if any(not v.is_finite() for v in values):
        return arb("nan")
    best = values[0]
    for v in values[1:]:
        if v > best:
            best = v
    return best


def arb_solve(A, B):
    """Enclosure of ``A^-1 B`` for every matrix of the ball matrix ``A`` (n x n) and every ``B`` of the
    ball matrix ``B`` (n x k), or ``None`` when the regularity of every ``A`` is not proven.

    With any point matrices ``C`` (here ``~ mid(A)^-1``) and ``X~`` (``~ C mid(B)``): ``[R] = I - C[A]``,
    ``[Z0] = C([B] - [A] X~)``. If ``rho = || |[R]| ||_inf < 1`` then every ``C A`` (so every ``A``) is
    regular, and the error ``e = A^-1 b - x~`` of each column satisfies ``e = z + R e``, hence
    ``|e|_inf <= |z0|_inf / (1 - rho) = delta`` and ``e in ([Z0] + [R] E) ∩ E``, ``E = [-delta, delta]^n``
    (iterated while it shrinks, at most ``_SOLVE_SWEEPS`` times). All products are ball arithmetic;
    ``C`` and ``X~`` are exact points.
    (Arb's own interval Gaussian elimination is much wider on wide matrices, hence this solver.)
    """
    n, k = A.nrows(), B.ncols()
    if not (all(A[i, j].mid().is_finite() for i in range(n) for j in range(n))
            and all(B[i, j].mid().is_finite() for i in range(n) for j in range(k))):
        return None
    point = lambda M: arb_mat([[M[i, j].mid() for j in range(M.ncols())] for i in range(M.nrows())])  # noqa: E731
    Am, Bm = point(A), point(B)
    try:
        Ca = point(Am.inv())                   # any point matrix will do: only its quality matters
    except ZeroDivisionError:
        return None
    Xt = point(Ca * Bm)
    Xt = point(Xt + Ca * (Bm - Am * Xt))
    if not all(Ca[i, j].is_finite() for i in range(n) for j in range(n)) or \
            not all(Xt[i, j].is_finite() for i in range(n) for j in range(k)):
        return None
    Z0 = Ca * (B - A * Xt)
    R = arb_mat([[1 if i == j else 0 for j in range(n)] for i in range(n)]) - Ca * A
    rho = _arb_max([sum((R[i, j].abs_upper() for j in range(n)), arb(0)).upper() for i in range(n)])
    if not rho < 1:
        return None
    out = arb_mat(n, k)
    for c in range(k):
        z = [Z0[i, c] for i in range(n)]
        if not all(t.is_finite() for t in z):
            return None
        d = (_arb_max([t.abs_upper() for t in z]) / (1 - rho)).upper()
        E = [(-d).union(d) for _ in range(n)]
        for _ in range(_SOLVE_SWEEPS):
            E2 = [_meet(z[i] + sum((R[i, j] * E[j] for j in range(n)), arb(0)), E[i]) for i in range(n)]
            done = all(b.rad() > 0.98 * a.rad() for a, b in zip(E, E2))
            E = E2
            if done:
                break
        for i in range(n):
            out[i, c] = Xt[i, c] + E[i]
    return out


def _read_sens_criterion(model, sens) -> None:
    """Set ``index``, ``norm``, ``unit_legs``, ``sigma_d`` (arb) and ``sigma_d_f`` of a sensitivity model
    from ``criterion.sensitivity`` (a table)."""
    model.index = read_field(sens, "index", "criterion.sensitivity")
    if model.index not in _SENS_INDICES:
        raise CertificateError(f"criterion.sensitivity.index: expected one of {_SENS_INDICES}")
    model.norm = read_field(sens, "norm", "criterion.sensitivity")
    if model.norm not in _SENS_NORMS:
        raise CertificateError(f"criterion.sensitivity.norm: expected one of {_SENS_NORMS}")
    model.unit_legs = read_field(sens, "unit_legs", "criterion.sensitivity")
    if not isinstance(model.unit_legs, bool):
        raise CertificateError("criterion.sensitivity.unit_legs: expected true or false")
    sd = read_hex_vector([read_field(sens, "sigma_d", "criterion.sensitivity")], 1, "criterion.sensitivity.sigma_d")[0]
    if not sd > 0:
        raise CertificateError("criterion.sensitivity.sigma_d: must be positive")
    model.sigma_d_f = sd
    model.sigma_d = arb(sd)


class PlanarSensitivityModel(PavingModel):
    """The robot, orientation and criterion of a sensitivity-paving certificate, in arb only.

    Every method that takes a box takes ``X``, a list of two arb balls containing the closed
    position box, and proves its statements for every position of ``X``.
    """

    PREC = SENS_PREC

    def read(self, data: dict):
        rb = read_field(data, "robot", "robot")
        if read_field(rb, "dof", "robot") != 3:
            raise CertificateError("robot.dof: sensitivity-paving certificates are planar (dof 3)")
        self.name = str(rb.get("name", "robot"))
        self.d = 2
        a, b = read_anchors(rb, 2, 3, "leg")
        self.m = m = len(b)
        orient = read_field(data, "orientation", "orientation")
        self.phi_deg = read_hex_vector([read_field(orient, "phi_deg", "orientation")], 1, "orientation.phi_deg")[0]
        t = arb(self.phi_deg) * arb.pi() / 180
        c, s = t.cos(), t.sin()
        # r = R b, e = r - a (n = p + e), cm = r_y a_x - r_x a_y ((r x n) . k = r_x y - r_y x + cm)
        self.r = [[c * bj[0] - s * bj[1], s * bj[0] + c * bj[1]] for bj in b]
        self.e = [[self.r[j][k] - a[j][k] for k in range(2)] for j in range(m)]
        self.cm = [self.r[j][1] * a[j][0] - self.r[j][0] * a[j][1] for j in range(m)]
        crit = read_field(data, "criterion", "criterion")
        ctl = read_field(crit, "controllable", "criterion")
        if not isinstance(ctl, bool):
            raise CertificateError("criterion.controllable: expected true or false")
        if ctl and m != 4:
            raise CertificateError(f"criterion.controllable: the signed-minor test needs 4 legs (n + 1), not {m}")
        self.controllable = ctl
        sens = read_field(crit, "sensitivity", "criterion")
        if sens is None:
            if not ctl:
                raise CertificateError("criterion.sensitivity: null needs criterion.controllable true")
            self.index = self.norm = None
            self.unit_legs = False
            self.sigma_d = None
        else:
            _read_sens_criterion(self, sens)

    # -- Jacobian over a ball ------------------------------------------------------
    def _nonunit(self, i: int, X: list) -> list:
        """``u_i(x) = [n_ix, n_iy, (r_i x n_i) . k]``: affine in ``x``, each coordinate occurring once."""
        (ex, ey), (rx, ry) = self.e[i], self.r[i]
        return [X[0] + ex, X[1] + ey, rx * X[1] - ry * X[0] + self.cm[i]]

    def _du(self, i: int) -> list:
        """``d u_i / d x_k`` (constant), for k = 0, 1."""
        rx, ry = self.r[i]
        return [[arb(1), arb(0), -ry], [arb(0), arb(1), rx]]

    def jacobian(self, X: list):
        """``(K, D)`` over the ball: ``K[i]`` the 3 entries of row ``i``, ``D[i][k]`` those of ``dK_i/dx_k``;
        ``None`` if a leg length is not proven positive (unit legs only)."""
        K, D = [], []
        for i in range(self.m):
            u, du = self._nonunit(i, X), self._du(i)
            if not self.unit_legs:
                K.append(u)
                D.append(du)
                continue
            L = (arb_square(u[0]) + arb_square(u[1])).sqrt()
            if not L > 0:
                return None
            L3 = L * L * L
            K.append([q / L for q in u])
            # d(u / L)/dx_k = du_k / L - u n_k / L^3  (dL/dx_k = n_k / L)
            D.append([[du[k][j] / L - u[j] * u[k] / L3 for j in range(3)] for k in range(2)])
        return K, D

    # -- candidate vertices K_S^-1 s over a ball ----------------------------------------
    def vertices(self, S, signs, J, Jm, delta):
        """Enclosures ``V[j][c]`` of component ``j`` of ``v_c(x) = K_S(x)^-1 s_c`` over the ball, with the
        slopes ``Z[k][j][c]`` enclosing ``dv_c/dx_k`` there; ``None`` if ``K_S`` is not proven regular
        on the ball. Natural form (verified solve with the ball matrix) intersected with the centred form
        ``v(m) + sum_k [dv/dx_k] (x_k - m_k)``, ``dv/dx_k = -K_S^-1 (dK_S/dx_k) v`` (mean-value theorem,
        valid since ``K_S`` is regular on the whole convex ball)."""
        (K, D), (Km, _) = J, Jm
        n, ns = 3, len(signs)
        A = arb_mat([[K[i][j] for j in range(n)] for i in S])
        Am = arb_mat([[Km[i][j] for j in range(n)] for i in S])
        B = arb_mat([[signs[c][r] for c in range(ns)] for r in range(n)])
        V, Vm = arb_solve(A, B), arb_solve(Am, B)
        if V is None or Vm is None:
            return None
        Z = [arb_solve(A, arb_mat([[D[i][k][j] for j in range(n)] for i in S]) * V) for k in range(2)]
        if Z[0] is None or Z[1] is None:
            return None
        Z = [-z for z in Z]
        C = Vm + Z[0] * delta[0] + Z[1] * delta[1]
        Vb = [[_meet(V[j, c], C[j, c]) for c in range(ns)] for j in range(n)]
        Zb = [[[Z[k][j, c] for c in range(ns)] for j in range(n)] for k in range(2)]
        return Vb, Zb, [[Vm[j, c] for c in range(ns)] for j in range(n)], V

    def row_product(self, w, c, J, Jm, vert, delta):
        """Enclosure of ``K_w(x) v_c(x)`` over the ball (natural form intersected with the centred form)."""
        (K, D), (Km, _) = J, Jm
        Vb, Z, Vm, _ = vert
        nat = sum((K[w][j] * Vb[j][c] for j in range(3)), arb(0))
        cen = sum((Km[w][j] * Vm[j][c] for j in range(3)), arb(0))
        for k in range(2):
            # d(K_w v)/dx_k = (dK_w/dx_k) v + K_w dv/dx_k, enclosed over the ball (mean-value form)
            g = sum((D[w][k][j] * Vb[j][c] + K[w][j] * Z[k][j][c] for j in range(3)), arb(0))
            cen += g * delta[k]
        return _meet(nat, cen)

    def g_bounds(self, v):
        """``(lower, upper)`` (exact arb points) of the index norm over the enclosure ``v`` (3 balls)."""
        if self.index == "rotation":
            return v[2].abs_lower(), v[2].abs_upper()
        lo = [v[0].abs_lower(), v[1].abs_lower()]
        hi = [v[0].abs_upper(), v[1].abs_upper()]
        if self.norm == "inf":
            return _arb_max(lo), _arb_max(hi)
        return (lo[0] * lo[0] + lo[1] * lo[1]).sqrt().lower(), (hi[0] * hi[0] + hi[1] * hi[1]).sqrt().upper()

    # -- the index ----------------------------------------------------------------------
    def sigma_upper(self, X: list):
        """An upper bound (exact arb point) of sigma on the ball, or ``None`` (no finite bound proven).

        Every vertex of ``P(x)`` is ``v = K_S(x)^-1 s`` for a 3-row subset ``S`` with ``K_S(x)`` regular
        and ``|K_w(x) v| <= 1`` for the other rows ``w``; ``s`` and ``-s`` give ``v`` and ``-v`` (same norm,
        same feasibility), so ``s_1 = +1`` suffices. Bound: the max of ``mag(g)`` over the candidates not
        proven infeasible (``[K_w v]`` misses ``[-1, 1]`` for some ``w``), infinite if some subset is not
        proven regular; also ``P(x)`` lies in the parallelotope of every subset, so the max over the
        candidates of one regular subset is a bound too. The smaller of the two is returned.
        """
        J = self.jacobian(X)
        if J is None:
            return None
        M = [x.mid() for x in X]
        Jm = self.jacobian(M)
        if Jm is None:
            return None
        delta = [x - q for x, q in zip(X, M)]
        any_failed, survivors, best_sub = False, [], None
        for S in itertools.combinations(range(self.m), 3):
            vert = self.vertices(S, SENS_SIGNS, J, Jm, delta)
            if vert is None:
                any_failed = True
                continue
            ups = []
            for c in range(len(SENS_SIGNS)):
                up = self.g_bounds([vert[0][j][c] for j in range(3)])[1]
                ups.append(up)
                out = False
                for w in range(self.m):
                    if w in S:
                        continue
                    t = self.row_product(w, c, J, Jm, vert, delta)
                    if t > 1 or t < -1:
                        out = True
                        break
                if not out:
                    survivors.append(up)
            top = _arb_max(ups)
            if top.is_finite() and (best_sub is None or top < best_sub):
                best_sub = top
        if best_sub is None:
            return None
        if any_failed or not survivors:
            return best_sub
        top = _arb_max(survivors)
        return top if top < best_sub else best_sub

    # -- controllability -----------------------------------------------------------------
    def minors(self, X: list) -> list:
        """Enclosures of the signed minors ``D_k = (-1)^k det[w_j]_{j != k}`` (``k = 0..3``, columns in
        increasing order, ``w_j = [n_j ; (r_j x n_j) . k]``) over the ball: natural form (expansion along
        the moment row, ``n_b x n_c = n_b x (e_c - e_b)`` affine) intersected with the centred form."""
        M = [x.mid() for x in X]
        delta = [x - q for x, q in zip(X, M)]

        def det_and_grad(cols, P):
            mom = {i: self._nonunit(i, P)[2] for i in cols}
            val = 0 * mom[cols[0]]
            grad = [0 * val, 0 * val]
            for sgn, p, (q, r) in ((1, cols[0], (cols[1], cols[2])), (-1, cols[1], (cols[0], cols[2])),
                                   (1, cols[2], (cols[0], cols[1]))):
                u = self._nonunit(q, P)
                fx = self.e[r][0] - self.e[q][0]
                fy = self.e[r][1] - self.e[q][1]
                cr = u[0] * fy - u[1] * fx                     # n_q x n_r
                dcr = [fy, -fx]
                dmom = [-self.r[p][1], self.r[p][0]]
                term = mom[p] * cr
                val = val + term if sgn > 0 else val - term
                for k in range(2):
                    dk = dmom[k] * cr + mom[p] * dcr[k]
                    grad[k] = grad[k] + dk if sgn > 0 else grad[k] - dk
            return val, grad

        out = []
        for k in range(4):
            cols = [i for i in range(4) if i != k]
            nat, grad = det_and_grad(cols, X)
            cen = det_and_grad(cols, M)[0] + grad[0] * delta[0] + grad[1] * delta[1]
            v = _meet(nat, cen)
            out.append(-v if k % 2 else v)
        return out

    # -- the two claims ------------------------------------------------------------------
    def inner_leaf(self, X: list, proof: dict, where: str, lo=None, hi=None) -> str:
        if proof.get("recompute") is not True or len(proof) != 1:
            raise CertificateError(f"{where}: an inner leaf is {{\"recompute\": true}}")
        if self.sigma_d is not None:
            up = self.sigma_upper(X)
            if up is None:
                return "no finite upper bound of sigma proven (singular or leg of zero length in the box?)"
            if not up <= self.sigma_d:
                return f"sigma not proven <= sigma_d (upper bound {float(up):.6g})"
        if self.controllable:
            D = self.minors(X)
            if not (all(v > 0 for v in D) or all(v < 0 for v in D)):
                return "controllability not proven (signed minors not all of one strict sign)"
        return ""

    def outer_leaf(self, X: list, proof: dict, where: str, lo=None, hi=None) -> str:
        keys = set(proof)
        if keys == {"uncontrollable"}:
            if not self.controllable:
                raise CertificateError(f"{where}.uncontrollable: only for criterion.controllable true")
            ij = proof["uncontrollable"]
            if not isinstance(ij, list) or len(ij) != 2:
                raise CertificateError(f"{where}.uncontrollable: expected two minor indices")
            i, j = (read_index(v, 4, f"{where}.uncontrollable") for v in ij)
            D = self.minors(X)
            if not (D[i] > 0 and D[j] < 0):
                return f"signed minors {i} and {j} not proven of opposite strict signs"
            return ""
        if self.sigma_d is None:
            raise CertificateError(f"{where}: criterion without sensitivity: an outer leaf is "
                                   f"{{\"uncontrollable\": [i, j]}}")
        J = self.jacobian(X)
        if J is None:
            return "leg length not proven positive on the box"
        K, D = J
        if keys == {"witness"}:
            v = [arb(t) for t in read_hex_vector(proof["witness"], 3, f"{where}.witness")]
            glo = self.g_bounds(v)[0]
            M = [x.mid() for x in X]
            delta = [x - q for x, q in zip(X, M)]
            Jm = self.jacobian(M) if self.unit_legs else None
            if self.unit_legs and Jm is None:
                return "leg length not proven positive on the box"
            hs = []
            for i in range(self.m):
                if not self.unit_legs:
                    # affine in x with each coordinate once: the exact range (up to rounding)
                    (ex, ey), (rx, ry) = self.e[i], self.r[i]
                    h = (X[0] * (v[0] - ry * v[2]) + X[1] * (v[1] + rx * v[2])
                         + (ex * v[0] + ey * v[1] + self.cm[i] * v[2]))
                else:
                    nat = sum((K[i][j] * v[j] for j in range(3)), arb(0))
                    cen = sum((Jm[0][i][j] * v[j] for j in range(3)), arb(0))
                    for k in range(2):
                        cen += sum((D[i][k][j] * v[j] for j in range(3)), arb(0)) * delta[k]
                    h = _meet(nat, cen)
                hs.append(h.abs_upper())
            # v / |K(x) v|_inf is in P(x), so sigma(x) >= g(v) / |K(x) v|_inf > sigma_d
            if not glo > self.sigma_d * _arb_max(hs):
                return "witness point not proven to give sigma > sigma_d on the box"
            return ""
        if keys == {"vertex"}:
            vx = proof["vertex"]
            if not isinstance(vx, dict):
                raise CertificateError(f"{where}.vertex: expected a table with rows and signs")
            rows = read_field(vx, "rows", f"{where}.vertex")
            if (not isinstance(rows, list) or len(rows) != 3
                    or len({read_index(j, self.m, f"{where}.vertex.rows") for j in rows}) != 3):
                raise CertificateError(f"{where}.vertex.rows: expected 3 distinct leg indices")
            sg = read_field(vx, "signs", f"{where}.vertex")
            if not isinstance(sg, list) or len(sg) != 3 or any(s not in (1, -1) or isinstance(s, bool) for s in sg):
                raise CertificateError(f"{where}.vertex.signs: expected 3 signs, each 1 or -1")
            M = [x.mid() for x in X]
            Jm = self.jacobian(M)
            if Jm is None:
                return "leg length not proven positive on the box"
            delta = [x - q for x, q in zip(X, M)]
            vert = self.vertices(rows, [tuple(sg)], J, Jm, delta)
            if vert is None:
                return "vertex rows not proven regular on the box"
            glo = self.g_bounds([vert[0][j][0] for j in range(3)])[0]
            scale = _arb_max([arb(1)] + [self.row_product(w, 0, J, Jm, vert, delta).abs_upper()
                                         for w in range(self.m) if w not in rows])
            # v / max(1, |K_w v|) is in P(x) (|K_S v| = 1), so sigma(x) >= g(v) / max(1, |K_w v|) > sigma_d
            if not glo > self.sigma_d * scale:
                return "witness vertex not proven to give sigma > sigma_d on the box"
            return ""
        raise CertificateError(f"{where}: an outer leaf has one of witness, vertex, uncontrollable")


class SpatialSensitivityModel(PavingModel):
    """A spatial sensitivity-paving certificate (kind_version 2, ``robot.dof`` 6) in arb only.

    ``X`` is a list of three arb balls containing the closed position box; every statement is
    proven for every position of ``X`` (docs/certificates.md, kind_version 2)."""

    PREC = SENS_PREC
    d = 3

    def read(self, data: dict):
        rb = read_field(data, "robot", "robot")
        if read_field(rb, "dof", "robot") != 6:
            raise CertificateError("robot.dof: expected 6 (spatial) in this certificate")
        self.name = str(rb.get("name", "robot"))
        a, b = read_anchors(rb, 3, 6)
        self.m = m = len(b)
        orient = read_field(data, "orientation", "orientation")
        self.angles_deg = read_hex_vector(read_field(orient, "angles_deg", "orientation"), 3, "orientation.angles_deg")
        R = arb_rotation(self.angles_deg)
        zero = arb(0)
        self.a = a
        self.r = [[sum((R[i][k] * bj[k] for k in range(3)), zero) for i in range(3)] for bj in b]
        self.e = [[self.r[j][k] - a[j][k] for k in range(3)] for j in range(m)]       # n_j = p + e_j
        crit = read_field(data, "criterion", "criterion")
        if read_field(crit, "controllable", "criterion") is not False:
            raise CertificateError("criterion.controllable: expected false (the controllable workspace is "
                                   "for planar robots only)")
        self.controllable = False
        sens = read_field(crit, "sensitivity", "criterion")
        if not isinstance(sens, dict):
            raise CertificateError("criterion.sensitivity: a spatial map needs a sensitivity criterion (a table)")
        _read_sens_criterion(self, sens)
        self.comps = (0, 1, 2) if self.index == "point" else (3, 4, 5)
        one = arb(1)
        # dK_i/dp_k = [e_k, r_i x e_k] (non-unit rows): (r x e_k)_{k+1} = r_{k+2}, (r x e_k)_{k+2} = -r_{k+1}
        self.du = []
        for i in range(m):
            r = self.r[i]
            rows = []
            for k in range(3):
                row = [zero] * 6
                row[k] = one
                row[3 + (k + 1) % 3] = r[(k + 2) % 3]
                row[3 + (k + 2) % 3] = -r[(k + 1) % 3]
                rows.append(row)
            self.du.append(rows)

    # -- Jacobian over a ball --------------------------------------------------------
    def jacobian(self, X: list, unit: bool | None = None):
        """``(K, D)``: ``K[i]`` the 6 entries of row ``i`` over the ball, ``D[i][k]`` those of ``dK_i/dp_k``;
        ``None`` if a leg length is not proven positive (unit legs; ``unit`` overrides them). Non-unit rows
        ``[n_i, r_i x (p - a_i)]``: each coordinate of ``p`` occurs once per entry (exact range)."""
        K, D = [], []
        for i in range(self.m):
            n = [X[k] + self.e[i][k] for k in range(3)]
            q = [X[k] - self.a[i][k] for k in range(3)]
            r = self.r[i]
            u = n + [r[(k + 1) % 3] * q[(k + 2) % 3] - r[(k + 2) % 3] * q[(k + 1) % 3] for k in range(3)]
            du = self.du[i]
            if not (self.unit_legs if unit is None else unit):
                K.append(u)
                D.append(du)
                continue
            L = (arb_square(n[0]) + arb_square(n[1]) + arb_square(n[2])).sqrt()
            if not L > 0:
                return None
            L3 = L * L * L
            K.append([t / L for t in u])
            # d(u / L)/dp_k = du_k / L - u n_k / L^3  (dL/dp_k = n_k / L)
            D.append([[du[k][j] / L - u[j] * n[k] / L3 for j in range(6)] for k in range(3)])
        return K, D

    def inverse(self, S, J, Jm, X, delta):
        """Enclosures over the ball of the entries of ``K_S(p)^-1`` (unit legs: of the unit rows) and the
        data of the signed row sums; ``None`` if ``K_S`` is not proven regular on the ball.

        Second-order form (non-unit rows are affine in ``p``): ``K_S(p) = A + sum_k D_k d_k``
        (``d = p - m``, ``A = K_S(m)``, ``D_k = dK_S/dp_k`` constant), ``[M] ⊇ A^-1`` (verified solve),
        ``E = A^-1 sum_k D_k d_k ∈ [E] = sum_k ([M] D_k) d_k``, ``Ē = mag [E]``, ``Ē v <= q v`` (``v > 0``). If
        ``q < 1`` every ``K_S(p) = A (I + E)`` is regular and ``K_S^-1 = M - sum_k G_k d_k + Rem`` with
        ``G_k = M D_k M`` and ``|Rem| = |sum_{i>=2} (-E)^i M| <= Z + q / (1 - q) v c^T`` entrywise,
        ``Z = Ē^2 mag[M]``, ``c_b = max_i Z_ib / v_i`` (``Z_.b <= c_b v``, ``Ē^i v <= q^i v``; also
        ``rho(|E|) <= rho(Ē) <= q``, Perron-Frobenius). The verified solve with the
        ball matrix ``K_S(X)`` is intersected with it (and proves regularity alone where ``q >= 1``).
        Unit legs: ``K_S,unit^-1 = K_S^-1 diag(|n_S|)``, column ``b`` times ``|n_{S_b}|`` over the ball.
        Returns ``(T, lin)``: ``T`` 6 x 6 balls; ``lin = (M, [G_k], Rem)`` for the signed sums (non-unit
        rows with ``q < 1``), else ``None``."""
        (K, _), (Km, _) = J, Jm
        eye = arb_mat([[1 if i == j else 0 for j in range(6)] for i in range(6)])
        if self.unit_legs:
            Km = self.jacobian([x.mid() for x in X], unit=False)[0]
        M = arb_solve(arb_mat([[Km[i][j] for j in range(6)] for i in S]), eye)
        T = lin = None
        if M is not None:
            Dk = [arb_mat([[self.du[i][k][j] for j in range(6)] for i in S]) for k in range(3)]
            MD = [M * Dk[k] for k in range(3)]
            E = MD[0] * delta[0] + MD[1] * delta[1] + MD[2] * delta[2]
            Eb = arb_mat([[E[i, j].abs_upper() for j in range(6)] for i in range(6)])
            # a positive weight vector v (any is valid; a few float power steps make it good)
            Ef = [[float(Eb[i, j]) for j in range(6)] for i in range(6)]
            v = [1.0] * 6
            for _ in range(8):
                v = [sum(Ef[i][j] * v[j] for j in range(6)) for i in range(6)]
                top = max(v)
                if not (math.isfinite(top) and top > 0):
                    v = [1.0] * 6
                    break
                v = [t / top + 1e-6 for t in v]
            Z = Eb * Eb * arb_mat([[M[i, j].abs_upper() for j in range(6)] for i in range(6)])
            Rem, q = None, None
            for w in (v, [1.0] * 6):          # each valid weight vector gives a bound: keep the smaller
                va = [arb(t) for t in w]
                Ev = Eb * arb_mat([[t] for t in va])
                qw = _arb_max([(Ev[i, 0] / va[i]).upper() for i in range(6)])
                if not qw < 1:
                    continue
                fac = (qw / (1 - qw)).upper()
                col = [_arb_max([(Z[i, b] / va[i]).upper() for i in range(6)]) for b in range(6)]
                Rw = [[(Z[i, b].upper() + fac * col[b] * va[i]).upper() for b in range(6)] for i in range(6)]
                Rem = Rw if Rem is None else [[a if a < b else b for a, b in zip(r1, r2)] for r1, r2 in zip(Rem, Rw)]
                q = qw if q is None or qw < q else q
            if Rem is not None:
                G = [MD[k] * M for k in range(3)]
                C = M - (G[0] * delta[0] + G[1] * delta[1] + G[2] * delta[2])
                T = [[C[i, b] + arb(0, Rem[i][b]) for b in range(6)] for i in range(6)]
                if self.unit_legs:
                    L = [(arb_square(X[0] + self.e[i][0]) + arb_square(X[1] + self.e[i][1])
                          + arb_square(X[2] + self.e[i][2])).sqrt() for i in S]
                    T = [[T[i][b] * L[b] for b in range(6)] for i in range(6)]
                else:
                    lin = (M, G, Rem)
                if q <= 0.25:
                    return T, lin
        nat = arb_solve(arb_mat([[K[i][j] for j in range(6)] for i in S]), eye)
        if nat is None:
            return None if T is None else (T, lin)
        if T is None:
            return [[nat[i, b] for b in range(6)] for i in range(6)], None
        return [[_meet(nat[i, b], T[i][b]) for b in range(6)] for i in range(6)], lin

    def signed_sum(self, j: int, inv, s, d):
        """Enclosure over the ball of ``sum_b s_b (K_S(p)^-1)_jb`` (``s_b`` in -1, 0, 1): the sum of the entry
        enclosures, intersected, with the second-order form, with ``s.M_j - sum_k (s.G_kj) d_k`` widened by
        ``sum_{s_b != 0} Rem_jb`` (the cancellations of the linear terms are kept)."""
        T, lin = inv
        nat = sum((T[j][b] * s[b] for b in range(6) if s[b]), arb(0))
        if lin is None:
            return nat
        M, G, Rem = lin
        f = sum((M[j, b] * s[b] for b in range(6) if s[b]), arb(0))
        for k in range(3):
            f -= sum((G[k][j, b] * s[b] for b in range(6) if s[b]), arb(0)) * d[k]
        f += arb(0, sum((Rem[j][b] for b in range(6) if s[b]), arb(0)).upper())
        return _meet(nat, f)

    def row_norm_upper(self, j: int, inv, d):
        """Upper bound (exact arb point) of ``||row j of K_S(p)^-1||_1`` over the ball. With ``s_b`` the sign
        of entry ``b`` where it is proven constant on the ball (0 elsewhere), the norm is
        ``sum_b s_b c_b(p) + sum_{s_b = 0} |c_b(p)|`` (:meth:`signed_sum`)."""
        row = inv[0][j]
        s = [1 if t > 0 else (-1 if t < 0 else 0) for t in row]
        nat = sum((t.abs_upper() for t in row), arb(0)).upper()
        f = (self.signed_sum(j, inv, s, d).upper()
             + sum((row[b].abs_upper() for b in range(6) if s[b] == 0), arb(0))).upper()
        return f if f < nat else nat

    # -- the two claims ------------------------------------------------------------------
    def g_lower(self, v):
        """Lower bound (exact arb point) of the index norm ``g`` over the enclosures ``v`` (6 balls)."""
        if self.norm == "inf":
            return _arb_max([v[c].abs_lower() for c in self.comps])
        return sum((v[c].abs_lower() * v[c].abs_lower() for c in self.comps), arb(0)).sqrt().lower()

    def _prepare(self, X):
        """``(J, Jm, delta)`` of the ball, or ``None`` if a leg length is not proven positive."""
        J = self.jacobian(X)
        M = [x.mid() for x in X]
        Jm = self.jacobian(M)
        if J is None or Jm is None:
            return None
        return J, Jm, [x - q for x, q in zip(X, M)]

    def inner_leaf(self, X: list, proof: dict, where: str, lo=None, hi=None) -> str:
        if self.norm == "2":
            return self._cover_leaf(X, proof, where)
        subsets = read_field(proof, "subsets", where)
        if len(proof) != 1 or not isinstance(subsets, list) or len(subsets) != 3:
            raise CertificateError(f"{where}: an inner leaf is {{\"subsets\": [S_0, S_1, S_2]}} (one list of 6 "
                                   f"cable indices per component of the index)")
        for c, S in enumerate(subsets):
            if (not isinstance(S, list) or len(S) != 6
                    or len({read_index(i, self.m, f"{where}.subsets[{c}]") for i in S}) != 6):
                raise CertificateError(f"{where}.subsets[{c}]: expected 6 distinct cable indices")
        J = self.jacobian(X)
        if J is None:
            return "leg length not proven positive on the box"
        M = [x.mid() for x in X]
        Jm = self.jacobian(M)
        if Jm is None:
            return "leg length not proven positive on the box"
        delta = [x - q for x, q in zip(X, M)]
        invs, ups = {}, []
        for c, S in enumerate(subsets):
            key = tuple(S)
            if key not in invs:
                invs[key] = self.inverse(S, J, Jm, X, delta)
            if invs[key] is None:
                return f"rows {sorted(S)} not proven regular on the box"
            ups.append(self.row_norm_upper(self.comps[c], invs[key], delta))
        # |x_j| <= ||row j of K_S^-1||_1 on the parallelotope |K_S x|_inf <= 1, which contains P(p)
        up = _arb_max(ups)
        if not up <= self.sigma_d:
            return f"sigma not proven <= sigma_d (upper bound {float(up):.6g})"
        return ""

    def outer_leaf(self, X: list, proof: dict, where: str, lo=None, hi=None) -> str:
        if set(proof) == {"vertex"}:
            return self._vertex_leaf(X, proof["vertex"], where)
        if set(proof) != {"witness"}:
            raise CertificateError(f"{where}: an outer leaf is {{\"witness\": [v_0, ..., v_5]}} or "
                                   f"{{\"vertex\": {{\"rows\": [...], \"signs\": [...]}}}}")
        v = [arb(t) for t in read_hex_vector(proof["witness"], 6, f"{where}.witness")]
        glo = self.g_lower(v)
        M = [x.mid() for x in X]
        delta = [x - q for x, q in zip(X, M)]
        om = v[3:]
        hs = []
        for i in range(self.m):
            r = self.r[i]
            # K_i v = n_i . (v_p + omega x r_i): affine in p, each coordinate once (exact range)
            w = [v[k] + om[(k + 1) % 3] * r[(k + 2) % 3] - om[(k + 2) % 3] * r[(k + 1) % 3] for k in range(3)]
            n = [X[k] + self.e[i][k] for k in range(3)]
            h = sum((n[k] * w[k] for k in range(3)), arb(0))
            if self.unit_legs:
                L = (arb_square(n[0]) + arb_square(n[1]) + arb_square(n[2])).sqrt()
                nm = [M[k] + self.e[i][k] for k in range(3)]
                Lm = (nm[0] * nm[0] + nm[1] * nm[1] + nm[2] * nm[2]).sqrt()
                if not (L > 0 and Lm > 0):
                    return "leg length not proven positive on the box"
                nat = h / L
                # mean-value form: d(n.w / L)/dp_k = w_k / L - (n.w) n_k / L^3
                cen = sum((nm[k] * w[k] for k in range(3)), arb(0)) / Lm
                L3 = L * L * L
                for k in range(3):
                    cen += (w[k] / L - h * n[k] / L3) * delta[k]
                h = _meet(nat, cen)
            hs.append(h.abs_upper())
        # v / |K(p) v|_inf is in P(p), so sigma(p) >= g(v) / |K(p) v|_inf > sigma_d
        if not glo > self.sigma_d * _arb_max(hs):
            return "witness point not proven to give sigma > sigma_d on the box"
        return ""

    @staticmethod
    def cover_cells(n: int, split: int, refine: list) -> list:
        """The cells of a direction cover (docs/certificates.md): ``(face, ia, ib, parts)`` per cell in
        the order of the leaf's ``cells``, ``parts`` the number of sub-cells per side of a coarse cell
        (1 for a coarse cell, whose ``ia, ib`` are then coarse indices, else fine ones)."""
        skip = set(refine)
        out = [(t // (n * n), (t // n) % n, t % n, 1) for t in range(3 * n * n) if t not in skip]
        for t in refine:
            f, ia, ib = t // (n * n), (t // n) % n, t % n
            out.extend((f, ia * split + i, ib * split + j, split) for i in range(split) for j in range(split))
        return out

    def _cover_leaf(self, X: list, proof: dict, where: str) -> str:
        """Inner leaf of f = 2: a cover of the directions, one 6-row subset per cell (docs/certificates.md)."""
        if set(proof) != {"cover", "subsets", "cells"}:
            raise CertificateError(f"{where}: an inner leaf of norm 2 is {{\"cover\": {{...}}, \"subsets\": [...], "
                                   f"\"cells\": [...]}}")
        cov = proof["cover"]
        n, split = read_field(cov, "n", f"{where}.cover"), read_field(cov, "split", f"{where}.cover")
        refine = read_field(cov, "refine", f"{where}.cover")
        if set(cov) != {"n", "split", "refine"} or any(isinstance(t, bool) or not isinstance(t, int)
                                                       for t in (n, split)) or not (2 <= n <= 64 and 1 <= split <= 16):
            raise CertificateError(f"{where}.cover: expected n in [2, 64], split in [1, 16] and refine")
        if not isinstance(refine, list) or len({read_index(t, 3 * n * n, f"{where}.cover.refine") for t in refine}) \
                != len(refine):
            raise CertificateError(f"{where}.cover.refine: expected distinct coarse cell indices")
        subsets = proof["subsets"]
        if not isinstance(subsets, list) or not 1 <= len(subsets) <= 64:
            raise CertificateError(f"{where}.subsets: expected a list of 1 to 64 subsets")
        for q, S in enumerate(subsets):
            if (not isinstance(S, list) or len(S) != 6
                    or len({read_index(i, self.m, f"{where}.subsets[{q}]") for i in S}) != 6):
                raise CertificateError(f"{where}.subsets[{q}]: expected 6 distinct cable indices")
        cells = self.cover_cells(n, split, refine)
        use = proof["cells"]
        if not isinstance(use, list) or len(use) != len(cells):
            raise CertificateError(f"{where}.cells: expected one subset index per cell ({len(cells)})")
        use = [read_index(q, len(subsets), f"{where}.cells") for q in use]
        prep = self._prepare(X)
        if prep is None:
            return "leg length not proven positive on the box"
        J, Jm, delta = prep
        comps = list(self.comps)
        for q in sorted(set(use)):
            inv = self.inverse(subsets[q], J, Jm, X, delta)
            if inv is None:
                return f"rows {sorted(subsets[q])} not proven regular on the box"
            T, lin = inv
            mine = [c for c, u in zip(cells, use) if u == q]
            # centres g (the face coordinate 1, the other two in increasing order) and half-sides h
            G, H2 = [], []
            for f, ia, ib, parts in mine:
                k = n * parts
                ab = [arb(2 * ia + 1 - k) / k, arb(2 * ib + 1 - k) / k]
                ab.insert(f, arb(1))
                G.append(ab)
                H2.append(2 / arb(k * k))                                   # 2 h^2, h = 1 / (n parts)
            C = arb_mat(G)
            Hn = C * arb_mat([[T[j][b] for b in range(6)] for j in comps])        # (cells, 6): g^T K_S^-1
            if lin is not None:
                M, Gk, Rem = lin
                CM = C * arb_mat([[M[j, b] for b in range(6)] for j in comps])
                CG = [C * arb_mat([[Gk[k][j, b] for b in range(6)] for j in comps]) for k in range(3)]
                CR = arb_mat([[t.abs_upper() for t in row] for row in G]) * arb_mat([[Rem[j][b] for b in range(6)]
                                                                                     for j in comps])
            for t in range(len(mine)):
                h = [Hn[t, b] for b in range(6)]
                s = [1 if x > 0 else (-1 if x < 0 else 0) for x in h]
                up = sum((x.abs_upper() for x in h), arb(0)).upper()
                if lin is not None:
                    fl = sum((CM[t, b] * s[b] for b in range(6) if s[b]), arb(0))
                    for k in range(3):
                        fl -= sum((CG[k][t, b] * s[b] for b in range(6) if s[b]), arb(0)) * delta[k]
                    fl = (fl.upper() + sum((CR[t, b] for b in range(6) if s[b]), arb(0))
                          + sum((h[b].abs_upper() for b in range(6) if s[b] == 0), arb(0))).upper()
                    up = fl if fl < up else up
                # max_P g.x_c <= up; an x_c (or -x_c) of P in the cell's cone has
                # |x_c| <= g.x_c / sqrt(|g|^2 - 2 h^2)
                g2 = sum((x * x for x in G[t]), arb(0))
                den = (g2 - H2[t]).sqrt().lower()
                if not (den > 0 and (up / den).upper() <= self.sigma_d):
                    return f"sigma not proven <= sigma_d on direction cell {t} of subset {q}"
        return ""

    def _vertex_leaf(self, X: list, vx, where: str) -> str:
        """Outer leaf ``{"vertex": {"rows": S, "signs": s}}``: ``v(p) = K_S(p)^-1 s`` (``K_S`` proven regular on
        the box) has ``|K_S v| = 1``, so ``v / max(1, |K_w v|)`` is in ``P(p)``; proven:
        ``mig g(v) > sigma_d max(1, mag |K_w v|)`` over the box (``w`` the other rows)."""
        if not isinstance(vx, dict):
            raise CertificateError(f"{where}.vertex: expected a table with rows and signs")
        S = read_field(vx, "rows", f"{where}.vertex")
        if (not isinstance(S, list) or len(S) != 6
                or len({read_index(i, self.m, f"{where}.vertex.rows") for i in S}) != 6):
            raise CertificateError(f"{where}.vertex.rows: expected 6 distinct cable indices")
        sg = read_field(vx, "signs", f"{where}.vertex")
        if not isinstance(sg, list) or len(sg) != 6 or any(isinstance(t, bool) or t not in (1, -1) for t in sg):
            raise CertificateError(f"{where}.vertex.signs: expected 6 signs, each 1 or -1")
        J = self.jacobian(X)
        M = [x.mid() for x in X]
        Jm = self.jacobian(M)
        if J is None or Jm is None:
            return "leg length not proven positive on the box"
        delta = [x - q for x, q in zip(X, M)]
        inv = self.inverse(S, J, Jm, X, delta)
        if inv is None:
            return f"rows {sorted(S)} not proven regular on the box"
        v = [self.signed_sum(j, inv, sg, delta) for j in range(6)]
        glo = self.g_lower(v)
        K = J[0]
        scale = _arb_max([arb(1)] + [sum((K[w][j] * v[j] for j in range(6)), arb(0)).abs_upper()
                                     for w in range(self.m) if w not in S])
        if not glo > self.sigma_d * scale:
            return "witness vertex not proven to give sigma > sigma_d on the box"
        return ""


def verify_sensitivity(data: dict) -> Verification:
    """Re-prove every claim of a ``sensitivity-paving`` certificate (planar version 1, spatial version 2)
    in arb; ``ok`` only if every claim is proven and the claim boxes have disjoint interiors, and, when
    the certificate records its domain, the claim, boundary and left-out boxes tile it exactly (files
    without a domain are checked as before: "cover not checked")."""
    kv = check_kind_version(data, SENS_KIND, (SENS_KIND_VERSION, SENS_KIND_VERSION_SPATIAL))
    rb = read_field(data, "robot", "robot")
    if read_field(rb, "dof", "robot") == 6:
        if kv < SENS_KIND_VERSION_SPATIAL:
            raise CertificateError(f"robot.dof: 6 (spatial) needs kind_version {SENS_KIND_VERSION_SPATIAL} "
                                   f"(version {kv} is planar only)")
        return _verify_sens_spatial(data)
    model = PlanarSensitivityModel(data)
    parts = []
    if model.sigma_d is not None:
        parts.append(f"{model.index} sensitivity (c = inf, f = {model.norm}, "
                     f"{'unit' if model.unit_legs else 'non-normalized'} legs) <= sigma_d = {model.sigma_d_f!r}")
    if model.controllable:
        parts.append("controllable (signed minors)")
    header = (f"{SENS_KIND} of {model.name}: {model.m} legs, phi = {model.phi_deg!r} deg; "
              f"criterion: {' and '.join(parts)}")
    return verify_paving_boxes(model, data, {"inner": "the criterion holds at every position of the box",
                                              "outer": "the criterion fails at every position of the box"}, header,
                               domain=read_paving_domain(data, model.d))


def _verify_sens_spatial(data: dict) -> Verification:
    model = SpatialSensitivityModel(data)
    header = (f"{SENS_KIND} of {model.name}: {model.m} cables, (rx, ry, rz) = "
              f"({', '.join(repr(v) for v in model.angles_deg)}) deg; criterion: {model.index} sensitivity "
              f"(c = inf, f = {model.norm}, {'unit' if model.unit_legs else 'non-normalized'} legs) "
              f"<= sigma_d = {model.sigma_d_f!r}")
    return verify_paving_boxes(model, data, {"inner": "the criterion holds at every position of the box",
                                              "outer": "the criterion fails at every position of the box"}, header,
                               domain=read_paving_domain(data, model.d))


register_kind(SENS_KIND, verify_sensitivity)
