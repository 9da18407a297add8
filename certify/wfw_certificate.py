"""The ``wfw-paving`` certificate kind: claims about the wrench-feasible workspace, re-proven in arb.

A wrench-feasible-workspace paving certificate holds the robot (exact anchors), its orientation
(fixed angles, or an orientation box with the mode ``total`` / ``maximal``: ``kind_version`` 2),
the tension limits, the vertices of the external wrench set, optionally the cable model (``cables``,
``kind_version`` 3: parabolic cables or inextensible catenaries, whose end forces and winch-end
tension limits are re-derived in arb by :mod:`certify.arb_cables` from each cable's exact
``mass_per_length`` and the gravity; a catenary INNER leaf also carries a box of the downward forces
``sigma`` that its basis solve is proven to map into itself, Brouwer's fixed point) and
the claim boxes with their proofs:
``inner`` (every position of the box is wrench-feasible: some tensions within the limits balance
every wrench of the set) or ``outer`` (none is). :class:`WfwModel` / :class:`WfwOrientationModel`
check the leaf proofs in arb at :data:`WFW_PREC` bits; :func:`verify_wfw` checks a whole
certificate (``ok`` only if every claim is proven) and is registered with
:func:`intervalcdpr.certificate.register_kind` when this module is imported. The verifier uses
nothing of the float solver tier; the writer is :mod:`certify.wfw_certificate_writer`.

Format: docs/certificates.md (kind ``wfw-paving``).
"""
from __future__ import annotations

import copy

from flint import arb, arb_mat

from certify.arb_cables import (catenary_deviations, catenary_outer_sets, catenary_winch_tension_squared,
                                chord_tension_hull, read_cable_model, sag_wrench_direction, winch_tension_squared)
from certify.arb_robot import arb_rotation, arb_square, read_anchors
from intervalcdpr.certificate import (CertificateError, PavingModel, Verification, check_kind_version, read_field,
                                      read_hex_vector, read_index, read_paving_domain, register_kind,
                                      verify_paving_boxes)

WFW_KIND = "wfw-paving"
#: the newest wfw-paving version (2: orientation boxes; 3: a cable model, ``cables``, at a constant
#: orientation); version 1 files are still read, and straight-cable constant-orientation certificates
#: are still written as version 1
WFW_KIND_VERSION = 3
#: arb working precision (bits) of the wfw-paving checks
WFW_PREC = 128


class WfwModel(PavingModel):
    """The robot, tensions and wrench set of a wfw-paving certificate, in arb (no float tier)."""

    PREC = WFW_PREC

    def read(self, data: dict):
        rb = read_field(data, "robot", "robot")
        dof = read_field(rb, "dof", "robot")
        if dof not in (3, 6):
            raise CertificateError("robot.dof: expected 3 (planar) or 6 (spatial)")
        self.name = str(rb.get("name", "robot"))
        self.dof, self.d, self.n = dof, (2 if dof == 3 else 3), (3 if dof == 3 else 6)
        d, n = self.d, self.n
        self.a, b = read_anchors(rb, d, n)
        self.m = m = len(b)
        self.b = b
        self._orientation(read_field(data, "orientation", "orientation"))
        ten = read_field(data, "tension", "tension")
        tmin = read_hex_vector(read_field(ten, "min", "tension"), m, "tension.min")
        tmax = read_hex_vector(read_field(ten, "max", "tension"), m, "tension.max")
        if any(lo > hi for lo, hi in zip(tmin, tmax)):
            raise CertificateError("tension: some tension.min exceeds tension.max")
        self.tmin_f, self.tmax_f = tmin, tmax
        self.tmin, self.tmax = [arb(v) for v in tmin], [arb(v) for v in tmax]
        wr = read_field(data, "wrench", "wrench")
        verts = read_field(wr, "vertices", "wrench")
        if not isinstance(verts, list) or not verts:
            raise CertificateError("wrench.vertices: expected a non-empty list of external wrenches")
        W = [read_hex_vector(v, n, f"wrench.vertices[{p}]") for p, v in enumerate(verts)]
        self.P = len(W)
        self.wrench_vertices = W
        # the cables must produce t_p = -w_p (plus the half-weights of sagging cables)
        self.targets = [[-arb(v) for v in w] for w in W]
        if data.get("kind_version") == 3:
            if "cables" not in data:
                raise CertificateError("kind_version: version 3 records the cable model: the table 'cables' is missing")
            self.cable_model, self.weights = read_cable_model(data, m)
            if self.cable_model != "straight" and dof != 6:
                raise CertificateError("cables.model: sagging cables need a spatial robot (robot.dof 6, z up)")
        elif "cables" in data:
            raise CertificateError("cables: a cable model needs kind_version 3")
        else:
            self.cable_model, self.weights = "straight", [arb(0)] * m
        #: parabolic cables (PROBLEMS.md §7.2): chord tension along the chord, half the weight at B
        self.sagging = self.cable_model == "parabolic"
        #: inextensible catenaries (PROBLEMS.md §7.4): chord tension along the chord, sigma(tau) down at B
        self.catenary = self.cable_model == "catenary"

    def _orientation(self, orient: dict) -> None:
        """A constant rotation: ``angles_deg`` (planar [phi]; spatial [rx, ry, rz], R = Rz Ry Rx)."""
        ang = read_hex_vector(read_field(orient, "angles_deg", "orientation"), 1 if self.dof == 3 else 3,
                              "orientation.angles_deg")
        self.r = self.rotated([arb(v) for v in ang])

    def rotated(self, angles_deg: list) -> list:
        """``r_j = R b_j`` for every cable, R the rotation of the angles (arb balls, degrees): for a
        ball of angles, an enclosure of ``r_j`` over every rotation of the ball."""
        R, zero = arb_rotation(angles_deg), arb(0)
        d = self.d
        return [[sum((R[i][k] * bj[k] for k in range(d)), zero) for i in range(d)] for bj in self.b]

    # -- geometry over a box or at a point (lists of d arb balls) ----------------
    def lam(self, j: int, X: list) -> list:
        """Non-normalized column ``[a - x - r ; r x (a - x)]`` of cable ``j``."""
        a, r = self.a[j], self.r[j]
        dx = [a[k] - X[k] for k in range(self.d)]
        f = [dx[k] - r[k] for k in range(self.d)]
        if self.d == 2:
            return f + [r[0] * dx[1] - r[1] * dx[0]]
        return f + [r[1] * dx[2] - r[2] * dx[1], r[2] * dx[0] - r[0] * dx[2], r[0] * dx[1] - r[1] * dx[0]]

    def length(self, j: int, X: list):
        tot = arb(0)
        for k in range(self.d):
            t = (self.a[j][k] - self.r[j][k]) - X[k]
            tot += arb_square(t)
        return tot.sqrt()

    def span(self, j: int, X: list) -> tuple:
        """``(xb^2, zb)`` of cable ``j`` (spatial): the squared horizontal span and the height of
        ``B = x + r_j`` above ``A = a_j`` (each coordinate of ``X`` used once: exact ranges)."""
        a, r = self.a[j], self.r[j]
        xb2 = arb_square((a[0] - r[0]) - X[0]) + arb_square((a[1] - r[1]) - X[1])
        return xb2, X[2] - (a[2] - r[2])

    def winch_admissible(self, j: int, X: list, f, tau) -> bool:
        """Parabolic cable ``j`` over the box ``X``: ``tau > 0`` (``H > 0`` where ``xb > 0``) and the
        winch-end tension in ``[tmin_j, tmax_j]``, given enclosures ``tau`` of the chord tension and
        ``f`` of ``tau - w zb / 2`` over the box (:mod:`certify.arb_cables`)."""
        t2 = winch_tension_squared(f, self.span(j, X)[0], self.weights[j])
        return bool(tau > 0 and t2 >= self.tmin[j] * self.tmin[j] and t2 <= self.tmax[j] * self.tmax[j])

    # -- the two leaf proofs ----------------------------------------------------
    def inner_leaf(self, X: list, proof: dict, where: str, lo=None, hi=None) -> str:
        """'' if proven, else the reason. See docs/certificates.md (inner leaf)."""
        n, m, d, P = self.n, self.m, self.d, self.P
        if "basis" not in proof and "vertex" in proof:
            return "the proof is a separating hyperplane (an outer leaf), not a proof of an inner claim"
        basis = read_field(proof, "basis", where)
        if (not isinstance(basis, list) or len(basis) != n
                or len({read_index(j, m, f"{where}.basis") for j in basis}) != n):
            raise CertificateError(f"{where}.basis: expected {n} distinct cable indices")
        S = list(basis)
        F = [j for j in range(m) if j not in S]
        free = read_field(proof, "free", where)
        if not isinstance(free, list) or len(free) != P:
            raise CertificateError(f"{where}.free: expected one list per wrench vertex ({P})")
        sigF = [read_hex_vector(row, len(F), f"{where}.free[{p}]") for p, row in enumerate(free)]
        Ls = [self.length(j, X) for j in range(m)]
        for j, L in enumerate(Ls):
            if not L > 0:
                return f"cable {j + 1}: length not proven positive on the box"
        mpt = [x.mid() for x in X]
        delta = [x - c for x, c in zip(X, mpt)]
        lam_m = [self.lam(j, mpt) for j in range(m)]
        sag, cat = self.sagging, self.catenary
        lam_X = {j: self.lam(j, X) for j in (range(m) if sag or cat else S)}
        # dL_j/dx = -l_j / L_j (force part of the column over L)
        dL = {j: [-lam_X[j][k] / Ls[j] for k in range(d)] for j in lam_X}
        targets = self.targets
        if sag:
            # parabolic: t_p(x) = -w_p + sum_j (w_j L_j(x) / 2) [z ; r_j x z]; its change over the box,
            # sum_j (w_j / 2) (L_j(x) - L_j(m)) [z ; r_j x z] = D (x - m) with D enclosed by the mean
            # value theorem (D_ik = sum_j (w_j / 2) dL_j/dx_k(xi_j) E_ji), joins G_p below
            E = [sag_wrench_direction(self.r[j]) for j in range(m)]
            half_m = [self.weights[j] * self.length(j, mpt) / 2 for j in range(m)]
            shift = [sum((half_m[j] * E[j][i] for j in range(m)), arb(0)) for i in range(n)]
            targets = [[t[i] + shift[i] for i in range(n)] for t in self.targets]
            Dsag = [[sum((self.weights[j] / 2 * dL[j][k] * E[j][i] for j in range(m)), arb(0)) for k in range(d)]
                    for i in range(n)]
        if cat:
            # catenary: the target -w_p + sum_j sigma_j [z ; r_j x z] for every sigma of the leaf's box;
            # sigma_c its centre, and the rest sum_j (sigma_j - sigma_c,j) [z ; r_j x z] an extra column
            Sig = self._sigma_box(proof, where)
            E = [sag_wrench_direction(self.r[j]) for j in range(m)]
            sc = [v.mid() for v in Sig]
            shift = [sum((sc[j] * E[j][i] for j in range(m)), arb(0)) for i in range(n)]
            targets = [[t[i] + shift[i] for i in range(n)] for t in self.targets]
            extra = arb_mat(n, 1)
            for i in range(n):
                extra[i, 0] = sum(((Sig[j] - sc[j]) * E[j][i] for j in range(m)), arb(0))
        A_m = arb_mat(n, n)
        A_X = arb_mat(n, n)
        for c, j in enumerate(S):
            for i in range(n):
                A_m[i, c] = lam_m[j][i]
                A_X[i, c] = lam_X[j][i]
        B = arb_mat(n, P)
        for p in range(P):
            for i in range(n):
                B[i, p] = targets[p][i] - sum((lam_m[j][i] * arb(sigF[p][c]) for c, j in enumerate(F)), arb(0))
        try:
            sigS = A_m.solve(B, algorithm="precond")
        except ZeroDivisionError:
            return "basis matrix not proven regular at the box centre"
        # sigma_S(x) - sigma_S(m) = A(x)^-1 G_p (x - m) exactly (the columns are affine in x):
        # G_p delta = [s_p delta ; rho_p x delta], s_p = sum_j sig_j, rho_p = sum_j sig_j r_j
        G = arb_mat(n, d * P)
        for p in range(P):
            sig = {j: sigS[c, p] for c, j in enumerate(S)}
            sig.update({j: arb(sigF[p][c]) for c, j in enumerate(F)})
            s = sum(sig.values(), arb(0))
            rho = [sum((sig[j] * self.r[j][k] for j in range(m)), arb(0)) for k in range(d)]
            o = d * p
            for k in range(d):
                G[k, o + k] = s
            if d == 2:
                G[2, o], G[2, o + 1] = -rho[1], rho[0]
            else:
                G[3, o + 1], G[3, o + 2] = -rho[2], rho[1]
                G[4, o], G[4, o + 2] = rho[2], -rho[0]
                G[5, o], G[5, o + 1] = -rho[1], rho[0]
            if sag:
                for i in range(n):
                    for k in range(d):
                        G[i, o + k] += Dsag[i][k]
        try:
            M = A_X.solve(G, algorithm="precond")          # (n, d P): encloses A(x)^-1 G_p over the box
        except ZeroDivisionError:
            return "basis matrix not proven regular on the box"
        Lm = [self.length(j, mpt) for j in range(m)]
        u = None
        if cat:
            try:
                u = A_X.solve(extra, algorithm="precond")    # A(x)^-1 (sigma - sigma_c) terms, over the box
            except ZeroDivisionError:
                return "basis matrix not proven regular on the box"
        hull: dict = {}
        for p in range(P):
            encl = []
            for c, j in enumerate(S):
                Mrow = [M[c, d * p + k] for k in range(d)]
                sig_X = sigS[c, p] + sum((Mrow[k] * delta[k] for k in range(d)), arb(0))
                tau_m = sigS[c, p] * Lm[j]
                if u is not None:
                    sig_X += u[c, 0]
                    tau_m += Lm[j] * u[c, 0]
                # natural form and mean-value form of tau_j = sigma_j L_j, intersected
                slope = [Lm[j] * Mrow[k] + sig_X * dL[j][k] for k in range(d)]
                encl.append((j, self._chord_tension(j, X, mpt, delta, sig_X * Ls[j], tau_m, slope)))
            for c, j in enumerate(F):
                sig = arb(sigF[p][c])
                slope = [sig * dL[j][k] for k in range(d)] if sag or cat else None
                encl.append((j, self._chord_tension(j, X, mpt, delta, sig * Ls[j], sig * Lm[j], slope)))
            for j, (tau, f) in encl:
                if cat:
                    # a wrench of the hull of the vertices is balanced by the same combination of the
                    # vertices' tensions: the checks below hold on the hull of the enclosures
                    old = hull.get(j)
                    hull[j] = (tau, f) if old is None else (old[0].union(tau), old[1].union(f))
                elif not self._admissible(j, X, tau, f):
                    return f"vertex {p + 1}: tension of cable {j + 1} not proven within its bounds"
        for j, (tau, f) in sorted(hull.items()):
            xb2, zb = self.span(j, X)
            if not xb2 > 0:
                return f"cable {j + 1}: horizontal span not proven positive on the box (H > 0)"
            w = self.weights[j]
            t2 = catenary_winch_tension_squared(f, xb2, zb, Ls[j], w, tau)
            if t2 is None or not (t2 >= self.tmin[j] * self.tmin[j] and t2 <= self.tmax[j] * self.tmax[j]):
                return f"cable {j + 1}: winch-end tension of the catenary not proven within its bounds"
            dev = catenary_deviations(xb2, zb, Ls[j], w, tau)
            if dev is None or not Sig[j].contains(w * Ls[j] / 2 + dev[1]):
                return f"cable {j + 1}: the catenary's downward force not proven inside the sigma box (Brouwer)"
        return ""

    def _sigma_box(self, proof: dict, where: str) -> list:
        """The catenary inner leaf's ``sigma``: one interval ``[lo, hi]`` (hex, N) per cable, as arb balls."""
        rows = read_field(proof, "sigma", where)
        if not isinstance(rows, list) or len(rows) != self.m:
            raise CertificateError(f"{where}.sigma: expected {self.m} intervals [lo, hi] (one per cable)")
        out = []
        for j, row in enumerate(rows):
            a, b = read_hex_vector(row, 2, f"{where}.sigma[{j}]")
            if not a <= b:
                raise CertificateError(f"{where}.sigma[{j}]: empty interval (lo > hi)")
            out.append(arb(a).union(arb(b)))
        return out

    def _chord_tension(self, j: int, X: list, mpt: list, delta: list, tau, tau_m, slope) -> tuple:
        """Enclosures ``(tau, f)`` over the box of the chord tension of cable ``j`` and, for sagging
        cables, of ``f = tau - w zb / 2`` (else None): ``tau`` the natural enclosure, ``tau_m`` an
        enclosure at the centre ``mpt`` and ``slope`` of its gradient over the box (mean-value form;
        None: natural form only), both forms intersected; ``d zb / dx = e_z``."""
        d = self.d
        if slope is not None:
            mv = tau_m + sum((slope[k] * delta[k] for k in range(d)), arb(0))
            if tau.overlaps(mv):
                tau = tau.intersection(mv)
        if not (self.sagging or self.catenary):
            return tau, None
        half_w = self.weights[j] / 2
        f = tau - half_w * self.span(j, X)[1]
        fmv = (tau_m - half_w * self.span(j, mpt)[1]
               + sum(((slope[k] - (half_w if k == 2 else 0)) * delta[k] for k in range(d)), arb(0)))
        if f.overlaps(fmv):
            f = f.intersection(fmv)
        return tau, f

    def _admissible(self, j: int, X: list, tau, f) -> bool:
        """The chord tensions ``tau`` of cable ``j`` are admissible at every pose of the box: within
        ``[tmin_j, tmax_j]`` (straight), or with the winch-end tension within them and ``tau > 0``
        (parabolic, :meth:`winch_admissible`)."""
        if self.sagging:
            return self.winch_admissible(j, X, f, tau)
        return bool(tau >= self.tmin[j] and tau <= self.tmax[j])

    def _dlam(self, j: int) -> list:
        """``d lam_j / dx`` (constant, n x d): force rows ``-I``, moment rows ``-(r_j x e_k)``."""
        d, r = self.d, self.r[j]
        z = arb(0)
        rows = [[arb(-1) if k == i else z for k in range(d)] for i in range(d)]
        if d == 2:
            return rows + [[r[1], -r[0]]]
        # -(r x e_1) = (0, -r_z, r_y), -(r x e_2) = (r_z, 0, -r_x), -(r x e_3) = (-r_y, r_x, 0)
        return rows + [[z, r[2], -r[1]], [-r[2], z, r[0]], [r[1], -r[0], z]]

    def outer_leaf(self, X: list, proof: dict, where: str, lo=None, hi=None) -> str:
        n, m, d = self.n, self.m, self.d
        if "vertex" not in proof and "basis" in proof:
            return "the proof is a basis of tensions (an inner leaf), not a proof of an outer claim"
        p = read_index(read_field(proof, "vertex", where), self.P, f"{where}.vertex")
        c0 = [arb(v) for v in read_hex_vector(read_field(proof, "normal", where), n, f"{where}.normal")]
        if "slope" in proof:
            sl = proof["slope"]
            if not isinstance(sl, list) or len(sl) != n:
                raise CertificateError(f"{where}.slope: expected {n} rows of {d} hexadecimal floats")
            C1 = [[arb(v) for v in read_hex_vector(row, d, f"{where}.slope[{i}]")] for i, row in enumerate(sl)]
            cen = read_hex_vector(read_field(proof, "center", where), d, f"{where}.center")
            if not all(a <= t <= b for a, t, b in zip(lo, cen, hi)):
                return "the centre of the normal is not in the box"
            x0 = [arb(t) for t in cen]
        else:
            C1 = [[arb(0)] * d for _ in range(n)]
            x0 = [x.mid() for x in X]
        zero = arb(0)
        delta = [x - q for x, q in zip(X, x0)]
        # c(x) = c0 + C1 (x - x0); target c(x) . t_p (affine: exact range)
        t = self.targets[p]
        target = sum((ci * ti for ci, ti in zip(c0, t)), zero)
        for k in range(d):
            target += sum((C1[i][k] * t[i] for i in range(n)), zero) * delta[k]
        cX = [c0[i] + sum((C1[i][k] * delta[k] for k in range(d)), zero) for i in range(n)]
        dd = [[(arb_square(delta[k]) if k == l else delta[k] * delta[l]) for l in range(d)] for k in range(d)]
        h = zero
        for j in range(m):
            L = self.length(j, X)
            if not L > 0:
                return f"cable {j + 1}: length not proven positive on the box"
            l0, lX, D = self.lam(j, x0), self.lam(j, X), self._dlam(j)
            # q(x) = c(x) . lam_j(x) = alpha + b . delta + delta^T Q delta, exactly
            alpha = sum((ci * li for ci, li in zip(c0, l0)), zero)
            q = alpha
            for k in range(d):
                b = sum((C1[i][k] * l0[i] + c0[i] * D[i][k] for i in range(n)), zero)
                q += b * delta[k]
                for l in range(d):
                    Q = sum((C1[i][k] * D[i][l] for i in range(n)), zero)
                    q += Q * dd[k][l]
            g = q / L
            # mean-value form of g = q / L: dg/dx_k = dq_k / L + q l_k / L^3 (dL/dx = -l / L),
            # dq_k = C1[:, k] . lam_j(x) + c(x) . D[:, k]; intersected with the natural form
            L3 = L * L * L
            mv = alpha / self.length(j, x0)
            for k in range(d):
                dq = sum((C1[i][k] * lX[i] + cX[i] * D[i][k] for i in range(n)), zero)
                mv += (dq / L + q * lX[k] / L3) * delta[k]
            if g.overlaps(mv):
                g = g.intersection(mv)
            tlo, thi = self.tmin[j], self.tmax[j]
            if self.catenary:
                # the cable pulls with tau u - sigma z: its support in the direction c is the largest
                # g tau - q sigma over its outer sets (taut part, deep-sag part), q = c . [z ; r_j x z]
                sets = catenary_outer_sets(*self.span(j, X), L, self.weights[j], tlo, thi)
                if sets is None:
                    return f"cable {j + 1}: horizontal span not proven positive on the box"
                q = sum((ci * ei for ci, ei in zip(cX, sag_wrench_direction(self.r[j]))), zero)
                sup = (g * sets[0][0] - q * sets[0][1]).upper()
                for tau, sig in sets[1:]:
                    sup = sup.union((g * tau - q * sig).upper()).upper()
                h += sup
                continue
            if self.sagging:
                # parabolic: the half-weight joins the target, c(x) . (w_j L_j(x) / 2) [z ; r_j x z]
                # (natural form), and tau ranges over the hull of the admissible chord tensions
                E = sag_wrench_direction(self.r[j])
                target += self.weights[j] * L / 2 * sum((ci * ei for ci, ei in zip(cX, E)), zero)
                tlo, thi = chord_tension_hull(*self.span(j, X), self.weights[j], tlo, thi)
            # max over tau in [tlo, thi] of g tau is convex in g: its max over the ball is at an end
            fp = [e * thi if e >= 0 else e * tlo for e in (g.lower(), g.upper())]
            h += fp[0].union(fp[1])
        if not target > h:
            return f"vertex {p + 1}: separating hyperplane not proven (c.t <= max c.W(x) tau)"
        return ""


class WfwProductModel(PavingModel):
    """Claims about product boxes ``[positions] x [angles]`` (``d + k`` coordinates, angles in
    degrees) of a wfw-paving over an orientation box: the leaves of :class:`WfwModel`, with every
    ``r_j`` enclosed over the angles of the box, so that a leaf holds for every pose of the box."""

    PREC = WFW_PREC

    def __init__(self, base: "WfwOrientationModel"):
        self.base, self.dpos, self.d = base, base.d, base.d + base.k

    def _view(self, X: list) -> "WfwModel":
        view = copy.copy(self.base)
        view.r = self.base.rotated(X[self.dpos:])
        return view

    def inner_leaf(self, X: list, proof: dict, where: str, lo=None, hi=None) -> str:
        dp = self.dpos
        return WfwModel.inner_leaf(self._view(X), X[:dp], proof, where, lo[:dp], hi[:dp])

    def outer_leaf(self, X: list, proof: dict, where: str, lo=None, hi=None) -> str:
        dp = self.dpos
        return WfwModel.outer_leaf(self._view(X), X[:dp], proof, where, lo[:dp], hi[:dp])


class WfwOrientationModel(WfwModel):
    """A wfw-paving (``kind_version`` 2) over an orientation box ``orientation.box_deg`` with
    ``orientation.mode`` total or maximal (docs/certificates.md). Claim boxes are position boxes; the
    universal claim (total: inner, maximal: outer) is proven on ``[box] x [orientation box]`` by a
    proof tree of :class:`WfwProductModel`; the existential one by position splits whose leaves
    name an orientation piece inside the box and prove the claim on ``[box] x [piece]``."""

    def _orientation(self, orient: dict) -> None:
        k = 1 if self.dof == 3 else 3
        box = read_field(orient, "box_deg", "orientation")
        if not isinstance(box, list) or len(box) != k:
            raise CertificateError(f"orientation.box_deg: expected {k} angle interval(s) [lo, hi] (degrees)")
        rows = [read_hex_vector(row, 2, f"orientation.box_deg[{i}]") for i, row in enumerate(box)]
        if any(a > b for a, b in rows):
            raise CertificateError("orientation.box_deg: empty angle interval (lo > hi)")
        mode = read_field(orient, "mode", "orientation")
        if mode not in ("total", "maximal"):
            raise CertificateError("orientation.mode: expected 'total' or 'maximal'")
        self.k, self.mode = k, mode
        self.olo, self.ohi = [a for a, _ in rows], [b for _, b in rows]
        self.r = None
        #: the claim that holds for every orientation of the box (the other: for some orientation)
        self.universal = "inner" if mode == "total" else "outer"
        self.product = WfwProductModel(self)

    def check(self, claim: str, lo: list, hi: list, proof, where: str, depth: int = 0) -> str:
        if claim == self.universal:
            return self.product.check(claim, list(lo) + self.olo, list(hi) + self.ohi, proof, where, depth)
        return super().check(claim, lo, hi, proof, where, depth)

    def _witness(self, claim: str, proof: dict, where: str, lo: list, hi: list) -> str:
        piece = read_field(proof, "orientation", where)
        plo = read_hex_vector(read_field(piece, "lo", f"{where}.orientation"), self.k, f"{where}.orientation.lo")
        phi = read_hex_vector(read_field(piece, "hi", f"{where}.orientation"), self.k, f"{where}.orientation.hi")
        if not all(a <= c <= e <= b for a, c, e, b in zip(self.olo, plo, phi, self.ohi)):
            return "the orientation piece is not inside the orientation box"
        return self.product.check(claim, list(lo) + plo, list(hi) + phi, read_field(proof, "proof", where),
                                  f"{where}.proof")

    def inner_leaf(self, X: list, proof: dict, where: str, lo=None, hi=None) -> str:
        return self._witness("inner", proof, where, lo, hi)

    def outer_leaf(self, X: list, proof: dict, where: str, lo=None, hi=None) -> str:
        return self._witness("outer", proof, where, lo, hi)


def verify_wfw(data: dict) -> Verification:
    """Re-prove every claim of a ``wfw-paving`` certificate (versions 1 and 2) in arb; ``ok`` only if
    every claim is proven and the claim boxes have disjoint interiors."""
    # version 1 files (constant orientation) are still read
    kv = check_kind_version(data, WFW_KIND, (1, 2, WFW_KIND_VERSION))
    orient = data.get("orientation")
    boxed = kv >= 2 and isinstance(orient, dict) and "box_deg" in orient
    model = WfwOrientationModel(data) if boxed else WfwModel(data)
    if boxed and model.cable_model != "straight":
        raise CertificateError("cables.model: sagging-cable certificates are for a constant orientation "
                               "(orientation.angles_deg)")
    header = (f"{WFW_KIND} of {model.name}: {model.m} cables, {model.P} wrench vertices, "
              f"tensions in [{min(model.tmin_f):g}, {max(model.tmax_f):g}]")
    if model.sagging:
        header += (", parabolic cables (chord tension plus half the cable weight at the anchor; "
                   "tension limits at the winch end, H > 0)")
    if model.catenary:
        header += (", inextensible catenaries (chord tension plus the catenary's downward pull at the anchor; "
                   "tension limits at the winch end, H > 0; inner by Brouwer's fixed point)")
    what = {"inner": "every pose of the box is wrench-feasible", "outer": "no pose of the box is wrench-feasible"}
    if boxed:
        names = ("phi",) if model.k == 1 else ("rx", "ry", "rz")
        header += (f", {model.mode}-orientation workspace over "
                   + ", ".join(f"{t} in [{a:g}, {b:g}] deg" for t, a, b in zip(names, model.olo, model.ohi)))
        some, every = "at some orientation of the set", "at every orientation of the set"
        what = {"inner": f"every position of the box is wrench-feasible {every if model.mode == 'total' else some}",
                "outer": f"every position of the box is infeasible {some if model.mode == 'total' else every}"}
    # with a recorded domain the boxes must tile it; older files without one are checked as before
    return verify_paving_boxes(model, data, what, header, domain=read_paving_domain(data, model.d))


register_kind(WFW_KIND, verify_wfw)
