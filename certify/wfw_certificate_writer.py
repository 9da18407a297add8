"""Writing ``wfw-paving`` certificates: proofs of the INNER and OUTER boxes of a wrench-feasible paving.

:func:`wfw_certificate` turns a paving of :func:`certify.wfw.wfw_paving` into a certificate of the
kind :mod:`certify.wfw_certificate`. The leaves are chosen by untrusted float heuristics (bases of
largest determinant and max-margin tensions from LPs for the inner boxes, facet normals for the
outer ones; the orientation box bisected as the classifier does); every leaf is then re-checked by
the arb verifier and a box whose proof fails is bisected, so that only proven boxes are written.
A paving with parabolic cables or catenaries is written as ``kind_version`` 3 with the cable table
(:func:`cable_table`); its float leaves use the classifier's enclosures (half-weight targets,
chord-tension limits, the catenary's sigma boxes and outer sets) as hints only: the verifier
re-derives everything from the cable data.
"""
from __future__ import annotations

import itertools

import numpy as np

import sympy

from certify.wfw import OrientationWFWClassifier, WFWClassifier, rotation_matrix, wrench_matrix
from certify.wfw_certificate import WFW_KIND, WfwModel, WfwOrientationModel
from intervalcdpr.cables import GRAVITY, catenary_force_sets_enclosure, parabolic_chord_tension_bounds_enclosure
from intervalcdpr.certificate import FORMAT, VERSION, exact_text, proofs_with_splits, write_paving_boxes
from intervalcdpr.paver import PavingVerdict


def wfw_certificate(robot, classifier, paving, meta: dict | None = None, max_depth: int = 4,
                    domain=None) -> tuple[dict, dict]:
    """A ``wfw-paving`` certificate of the INNER and OUTER boxes of a paving.

    ``classifier``: the :class:`certify.wfw.WFWClassifier` that made a constant-orientation paving
    (its tensions, wrench vertices and fixed rotation are written: ``kind_version`` 1), or the
    :class:`certify.wfw.OrientationWFWClassifier` of a total / maximal-orientation paving (its
    orientation box and mode are written: ``kind_version`` 2); its anchors must be the robot's
    exact anchors. Every box's proof is re-checked in arb before it is written; a box whose proof
    fails is bisected up to ``max_depth`` times, and a box still not proven is left out.
    With ``domain`` (``(lo, hi)``: the domain the paving was made on), the certificate records it
    exactly and lists every other box of the paving (boundary, unexplored, claims not re-proven) in
    ``cover``, so that the verifier proves the boxes tile the domain.
    Returns ``(certificate, report)`` with ``report = {"inner": [written, of], "outer": [...]}``.
    """
    boxed = type(classifier) is OrientationWFWClassifier
    cable_model = getattr(classifier.base_classifier if boxed else classifier, "cable_model", "straight")
    if boxed and cable_model != "straight":
        raise ValueError("certificate: sagging-cable certificates are for a constant orientation")
    if boxed:
        orientation = {"box_deg": [[float(a).hex(), float(b).hex()] for a, b in zip(classifier.olo, classifier.ohi)],
                       "mode": classifier.mode}
        kind_version, orient_clf = 2, classifier.base_classifier
    elif type(classifier) is WFWClassifier:
        rot = classifier.rotation
        if rot is None:
            angles = [0.0] if robot.dof == 3 else [0.0, 0.0, 0.0]
        else:
            arr = np.asarray(rot, dtype=float).ravel()
            if arr.size != (1 if robot.dof == 3 else 3):
                raise ValueError("certificate: the rotation must be given by angles in degrees (fixed orientation)"
                                 " or by an orientation box (OrientationWFWClassifier)")
            angles = arr.tolist()
        orientation = {"angles_deg": [float(v).hex() for v in angles]}
        kind_version, orient_clf = (1 if cable_model == "straight" else 3), classifier
    else:
        raise ValueError("certificate: only WFWClassifier and OrientationWFWClassifier pavings are supported")
    orientation["convention"] = "planar R(phi); spatial R = Rz(rz) Ry(ry) Rx(rx); degrees"
    alo, ahi = robot.base_enclosure()
    blo, bhi = robot.platform_enclosure()
    if not (np.array_equal(alo, orient_clf.alo) and np.array_equal(ahi, orient_clf.ahi)
            and np.array_equal(blo, orient_clf.blo) and np.array_equal(bhi, orient_clf.bhi)):
        raise ValueError("certificate: uncertain (interval) anchors are not supported; use the robot's anchors")
    classifier, clf = orient_clf, classifier
    cert = {
        "format": FORMAT, "version": VERSION, "kind": WFW_KIND, "kind_version": kind_version,
        "robot": {"name": robot.name, "dof": robot.dof,
                  "base": [[exact_text(v) for v in c.base] for c in robot.cables],
                  "platform": [[exact_text(v) for v in c.platform] for c in robot.cables]},
        "orientation": orientation,
        "tension": {"min": [float(v).hex() for v in classifier.tmin],
                    "max": [float(v).hex() for v in classifier.tmax]},
        "wrench": {"vertices": [[float(v).hex() for v in w] for w in np.asarray(classifier.wrench_vertices, float)],
                   "convention": "external wrenches; the cables balance them: W(x) tau + w = 0"},
        "boxes": [],
        "meta": dict(meta or {}),
    }
    if kind_version == 3:
        cert["cables"] = cable_table(robot, cable_model)
    if boxed:
        model = WfwOrientationModel(cert)
        ow = _WfwOrientationWriter(robot, clf, model, max_depth)
        makers = {c: [ow.universal if c == model.universal else ow.existential] for c in ("inner", "outer")}
    else:
        model = WfwModel(cert)
        writer = _WfwWriter(robot, classifier, rot)
        makers = {"inner": [writer.inner], "outer": [writer.outer, writer.outer_constant]}
        if writer.catenary:
            makers = {"inner": [writer.inner, writer.inner_wide], "outer": [writer.outer_catenary]}
    report = write_paving_boxes(cert, model, paving, makers, max_depth, domain=domain)
    return cert, report


def cable_table(robot, model: str) -> dict:
    """The ``cables`` table of a ``kind_version`` 3 certificate: the model and, per cable, its
    ``mass_per_length`` and ``stiffness`` exactly as in the robot file (exact expressions; stiffness
    null if absent) and the gravity the classifier used (:data:`intervalcdpr.cables.GRAVITY`, read as
    the decimal it is written as)."""
    return {"model": model,
            "mass_per_length": [exact_text(c.mass_per_length or 0) for c in robot.cables],
            "stiffness": [None if c.stiffness is None else exact_text(c.stiffness) for c in robot.cables],
            "gravity": str(sympy.Rational(repr(GRAVITY))),
            "convention": "each cable pulls the platform with its chord tension along the chord plus half its "
                          "weight down at its anchor; tension limits at the winch end; H > 0"}


def _max_margin_tensions(W, T, tmin, tmax, chunk: int = 500):
    """Float tensions ``tau`` (B, m) with ``W_b tau = T_b`` maximizing ``min(tau - tmin, tmax - tau)``
    (HiGHS, one block LP per chunk; rows of NaN where the LP failed); ``tmin``, ``tmax``: (m,) or
    one row per system (B, m)."""
    import scipy.sparse as sp
    from scipy.optimize import linprog

    B, n, m = W.shape
    out = np.full((B, m), np.nan)
    tmin = np.broadcast_to(np.asarray(tmin, float), (B, m))
    tmax = np.broadcast_to(np.asarray(tmax, float), (B, m))

    def block(Wb, Tb, lo, hi):
        b = len(Wb)
        nv = m + 1
        rows = (np.arange(b)[:, None, None] * n + np.arange(n)[None, :, None]) + np.zeros((1, 1, m), int)
        cols = (np.arange(b)[:, None, None] * nv + np.arange(m)[None, None, :]) + np.zeros((1, n, 1), int)
        Aeq = sp.csr_matrix((Wb.ravel(), (rows.ravel(), cols.ravel())), shape=(b * n, b * nv))
        tau = (np.arange(b)[:, None] * nv + np.arange(m)[None, :]).ravel()
        s = np.repeat(np.arange(b) * nv + m, m)
        k = len(tau)
        r = np.arange(k)
        Aub = sp.csr_matrix((np.concatenate([-np.ones(k), np.ones(k), np.ones(k), np.ones(k)]),
                             (np.concatenate([r, r, r + k, r + k]), np.concatenate([tau, s, tau, s]))),
                            shape=(2 * k, b * nv))
        bub = np.concatenate([-lo.ravel(), hi.ravel()])
        c = np.zeros(b * nv)
        c[np.arange(b) * nv + m] = -1.0
        bounds = np.zeros((b * nv, 2))
        bounds[:, 0], bounds[:, 1] = -np.inf, np.inf
        bounds[np.arange(b) * nv + m, 0] = -1e4 * (float(np.max(tmax)) + 1.0)
        res = linprog(c, A_ub=Aub, b_ub=bub, A_eq=Aeq, b_eq=Tb.ravel(), bounds=bounds, method="highs")
        return None if res.status != 0 else res.x.reshape(b, nv)[:, :m]

    for s0 in range(0, B, chunk):
        Wb, Tb, lo, hi = W[s0:s0 + chunk], T[s0:s0 + chunk], tmin[s0:s0 + chunk], tmax[s0:s0 + chunk]
        x = block(Wb, Tb, lo, hi)
        if x is None:
            for i in range(len(Wb)):
                xi = block(Wb[i:i + 1], Tb[i:i + 1], lo[i:i + 1], hi[i:i + 1])
                if xi is not None:
                    out[s0 + i] = xi[0]
        else:
            out[s0:s0 + len(Wb)] = x
    return out


class _WfwWriter:
    """Float leaves for position boxes at the constant ``rotation``; with ``angles = k > 0``, for
    product boxes (positions, then ``k`` angles in degrees) at the midpoint orientation of each box."""

    def __init__(self, robot, clf, rotation, angles: int = 0):
        self.robot, self.clf, self.rotation, self.k = robot, clf, rotation, angles
        self.n, self.m = clf.n, clf.m
        self.tmin, self.tmax = np.asarray(clf.tmin, float), np.asarray(clf.tmax, float)
        self.T = -np.asarray(clf.wrench_vertices, float)            # (P, n) targets
        self.bases = np.array(list(itertools.combinations(range(self.m), self.n)))
        self.facets = np.array(list(itertools.combinations(range(self.m), self.n - 1)))
        #: parabolic cables: half-weights in the targets, chord-tension limits from the winch-end ones
        self.sagging = getattr(clf, "cable_model", "straight") == "parabolic"
        self.catenary = getattr(clf, "cable_model", "straight") == "catenary"
        self.weights = np.asarray(getattr(clf, "weights", np.zeros(self.m)), float)

    def _groups(self, z):
        """``(rotation, rows, positions)`` for each distinct orientation of the points ``z``."""
        if not self.k:
            return [(self.rotation, slice(None), z)]
        d = z.shape[1] - self.k
        rows = {}
        for i, ang in enumerate(z[:, d:].tolist()):
            rows.setdefault(tuple(ang), []).append(i)
        return [(key[0] if self.k == 1 else key, np.array(ix), z[ix, :d]) for key, ix in rows.items()]

    def _W(self, z):
        out = np.empty((len(z), self.n, self.m))
        for rot, ix, x in self._groups(z):
            out[ix] = wrench_matrix(self.robot, x, rot)
        return out

    def _geometry(self, lo, hi):
        mid = lo + 0.5 * (hi - lo)
        W = self._W(mid)                                                # (N, n, m) unit columns
        a = self.robot.base_points()
        b = self.robot.platform_points()
        L = np.empty((len(mid), self.m))
        for rot, ix, x in self._groups(mid):
            R = rotation_matrix(self.robot.dof, rot)
            L[ix] = np.linalg.norm(a[None] - x[:, None, :] - (b @ R.T)[None], axis=2)   # (N, m)
        return W, L

    def _statics(self, lo, hi, L):
        """Float targets ``(N, P, n)`` at the box centres and chord-tension limits over the boxes:
        ``(targets, (lo_inner, hi_inner), (lo_outer, hi_outer))``, each limit (N, m). Straight cables:
        ``-w_p`` and ``[tmin, tmax]``. Parabolic: ``-w_p + sum_j (w_j L_j / 2) [z ; r_j x z]`` and the
        chord tensions whose winch-end tension is within the limits, enclosed over each box (inner:
        admissible on the whole box; outer: the hull)."""
        N = len(lo)
        T = np.broadcast_to(self.T[None], (N,) + self.T.shape)
        full = (np.broadcast_to(self.tmin, (N, self.m)), np.broadcast_to(self.tmax, (N, self.m)))
        if not self.sagging:
            return T, full, full
        half = 0.5 * self.weights[None] * L                                             # (N, m)
        T = T + (half @ self._sag_directions())[:, None, :]
        lo_in, lo_out, t_hi, _ = parabolic_chord_tension_bounds_enclosure(*self._spans(lo, hi), self.weights[None],
                                                                          self.tmin[None], self.tmax[None])
        return T, (lo_in[1], t_hi[0]), (lo_out[0], t_hi[1])

    def _sag_directions(self):
        """``[z ; r_j x z]`` (m, 6) at the writer's rotation."""
        r = self.robot.platform_points() @ rotation_matrix(self.robot.dof, self.rotation).T
        E = np.zeros((self.m, 6))
        E[:, 2], E[:, 3], E[:, 4] = 1.0, r[:, 1], -r[:, 0]
        return E

    def _spans(self, lo, hi):
        """Float ranges ``(xb, zb)`` (pairs of (N, m)) of the cables' spans over the boxes (hints)."""
        r = self.robot.platform_points() @ rotation_matrix(self.robot.dof, self.rotation).T
        e = self.robot.base_points() - r                                                # l = e - x
        llo, lhi = e[None] - hi[:, None, :], e[None] - lo[:, None, :]                   # (N, m, 3)
        mig = np.where(llo * lhi > 0, np.minimum(np.abs(llo), np.abs(lhi)), 0.0)
        mag = np.maximum(np.abs(llo), np.abs(lhi))
        return (np.hypot(mig[..., 0], mig[..., 1]), np.hypot(mag[..., 0], mag[..., 1])), (-lhi[..., 2], -llo[..., 2])

    def _catenary_sets(self, lo, hi):
        return catenary_force_sets_enclosure(*self._spans(lo, hi), self.weights[None], self.tmin[None],
                                             self.tmax[None])

    def inner_wide(self, lo, hi) -> list:
        """Catenary inner leaves with the sigma boxes widened by 5 % (room for the verifier's wider
        chord-tension enclosures)."""
        return self.inner(lo, hi, widen=0.05)

    def inner(self, lo, hi, widen: float = 0.0) -> list:
        N, P = len(lo), len(self.T)
        if N == 0:
            return []
        W, L = self._geometry(lo, hi)
        T, (tlo, thi), _ = self._statics(lo, hi, L)
        sig = None
        if self.catenary:
            # the chord tensions within the inner intervals of the catenary and the target at the
            # centre of the sigma box (the verifier takes every sigma of the box as a disturbance)
            sets = self._catenary_sets(lo, hi)
            tlo, thi = sets.inner_lo[1], sets.inner_hi[0]
            slo, shi = sets.inner_sigma
            pad = widen * (shi - slo) + 1e-9 * np.maximum(1.0, np.abs(shi))
            slo, shi = np.maximum(slo - pad, 0.0), shi + pad
            sig = (slo, shi)
            T = T + ((0.5 * (slo + shi)) @ self._sag_directions())[:, None, :]
        dets = np.abs(np.linalg.det(np.stack([W[:, :, S] for S in self.bases], axis=1)))   # (N, C)
        best = self.bases[np.argmax(dets, axis=1)]                                       # (N, n)
        tau = _max_margin_tensions(np.repeat(W, P, axis=0), T.reshape(N * P, self.n),
                                   np.repeat(tlo, P, axis=0), np.repeat(thi, P, axis=0))
        tau = np.nan_to_num(tau.reshape(N, P, self.m))
        out = []
        for i in range(N):
            S = [int(j) for j in best[i]]
            F = [j for j in range(self.m) if j not in S]
            free = tau[i][:, F] / L[i][F]
            leaf = {"basis": S, "free": [[float(v).hex() for v in row] for row in free]}
            if sig is not None:
                leaf["sigma"] = [[float(a).hex(), float(b).hex()] for a, b in zip(sig[0][i], sig[1][i])]
            out.append(leaf)
        return out

    def outer_catenary(self, lo, hi) -> list:
        """Separating directions for catenaries: the chord facet normals (both signs) and the signed
        axes of the wrench space, the one of largest float margin ``c . (-w_p) - sum_j support_j``
        (support over the classifier's outer sets of each cable: taut part, deep-sag part)."""
        N = len(lo)
        if N == 0:
            return []
        W, _ = self._geometry(lo, hi)
        WI = np.stack([W[:, :, I] for I in self.facets], axis=1)
        c = np.linalg.svd(np.swapaxes(WI, 2, 3))[2][..., -1, :]                          # (N, K, n)
        axes = np.broadcast_to(np.eye(self.n)[None], (N, self.n, self.n))
        C = np.concatenate([c, -c, axes, -axes], axis=1)                                 # (N, D, n)
        sets = self._catenary_sets(lo, hi)
        g = np.einsum("ndi,nij->ndj", C, W)                                              # (N, D, m)
        q = np.einsum("ndi,ji->ndj", C, self._sag_directions())
        sup = np.full(g.shape, -np.inf)
        for tau, sg in ((sets.taut_tau, sets.taut_sigma), (sets.deep_tau, sets.deep_sigma)):
            ok = ((tau[0] <= tau[1]) & (sg[0] <= sg[1]))[:, None, :]
            tl, th, sl, sh = (np.nan_to_num(v, posinf=1e300, neginf=-1e300)[:, None, :] for v in (*tau, *sg))
            part = np.maximum(g * tl, g * th) - np.minimum(q * sl, q * sh)
            sup = np.where(ok, np.maximum(sup, part), sup)
        margin = np.einsum("ndi,pi->ndp", C, self.T) - sup.sum(-1)[..., None]          # (N, D, P)
        flat = margin.reshape(N, -1).argmax(axis=1)
        k, p = np.unravel_index(flat, margin.shape[1:])
        return [{"vertex": int(p[i]), "normal": [float(v).hex() for v in C[i, k[i]]]} for i in range(N)]

    def outer(self, lo, hi, slope: bool = True) -> list:
        """Separating-hyperplane leaves; ``slope=False`` writes the centre's normal as a constant."""
        N = len(lo)
        if N == 0:
            return []
        W, L = self._geometry(lo, hi)
        T, _, (tlo, thi) = self._statics(lo, hi, L)
        tlo, thi = tlo[:, None, :], thi[:, None, :]
        WI = np.stack([W[:, :, I] for I in self.facets], axis=1)                        # (N, K, n, n-1)
        c = np.linalg.svd(np.swapaxes(WI, 2, 3))[2][..., -1, :]                          # (N, K, n) unit normals
        a = np.einsum("nki,nij->nkj", c, W)                                              # (N, K, m)
        hp = (np.maximum(a, 0) * thi + np.minimum(a, 0) * tlo).sum(-1)
        hm = (np.minimum(a, 0) * thi + np.maximum(a, 0) * tlo).sum(-1)
        cv = np.einsum("nki,npi->nkp", c, T)                                             # (N, K, P)
        viol = np.stack([cv - hp[..., None], hm[..., None] - cv], axis=-1)              # (N, K, P, 2)
        flat = viol.reshape(N, -1).argmax(axis=1)
        k, p, sgn = np.unravel_index(flat, viol.shape[1:])
        sign = np.where(sgn == 0, 1.0, -1.0)
        c0 = c[np.arange(N), k] * sign[:, None]                                          # (N, n)
        # slope of the facet normal c_I(x) at the centre (central differences, signs aligned):
        # with c(x) = c0 + C1 (x - m), c(x) . w_j(x) = O(|x - m|^2) for the cables j of the facet
        mid = lo + 0.5 * (hi - lo)
        I = self.facets[k]                                                                # (N, n-1)
        d = mid.shape[1] - self.k                       # positions (the slope is in the position only)
        C1 = np.zeros((N, self.n, d))
        for q in range(d):
            step = 1e-6 * np.maximum(1.0, np.abs(mid[:, q]))
            cs = []
            for sg in (1.0, -1.0):
                x = mid.copy()
                x[:, q] += sg * step
                Wq = self._W(x)
                WIq = np.take_along_axis(Wq, I[:, None, :], axis=2)                      # (N, n, n-1)
                cq = np.linalg.svd(np.swapaxes(WIq, 1, 2))[2][:, -1, :]
                cq *= np.where(np.sum(cq * c0, axis=1) < 0, -1.0, 1.0)[:, None]
                cs.append(cq)
            C1[:, :, q] = (cs[0] - cs[1]) / (2 * step[:, None])
        out = []
        for i in range(N):
            leaf = {"vertex": int(p[i]), "normal": [float(v).hex() for v in c0[i]]}
            if slope:
                leaf.update(slope=[[float(v).hex() for v in row] for row in C1[i]],
                            center=[float(v).hex() for v in mid[i, :d]])
            out.append(leaf)
        return out

    def outer_constant(self, lo, hi) -> list:
        return self.outer(lo, hi, slope=False)


class _WfwOrientationWriter:
    """Proofs of the position boxes of a total / maximal-orientation paving (untrusted float search,
    every leaf checked in arb on its product box ``[positions] x [piece]``). The orientation box is
    bisected as :class:`certify.wfw.OrientationWFWClassifier` does (midpoint of the relatively
    widest angle, down to its ``min_piece``), guided by the float verdicts of its piece classifiers;
    a piece whose leaf fails in arb is bisected further."""

    def __init__(self, robot, clf, model: "WfwOrientationModel", depth: int):
        # bisections of a product box whose leaf fails (a failing piece is also bisected by the
        # orientation search, and a failing position box by the caller)
        self.robot, self.clf, self.model, self.depth = robot, clf, model, min(2, depth)
        self.product, self.d, self.k = model.product, model.d, model.k
        self.olo = tuple(float(v) for v in clf.olo)
        self.ohi = tuple(float(v) for v in clf.ohi)
        inner, outer = int(PavingVerdict.INNER), int(PavingVerdict.OUTER)
        self.unknown = int(PavingVerdict.UNKNOWN)
        # float verdict of the universal claim and of the existential one
        self.A, self.E = (inner, outer) if clf.mode == "total" else (outer, inner)
        self.existential_claim = "outer" if model.universal == "inner" else "inner"
        #: float leaves for product boxes, at the midpoint orientation of each box
        self.writer = w = _WfwWriter(robot, clf.base_classifier, None, angles=self.k)
        self.leaf_makers = {"inner": [w.inner], "outer": [w.outer, w.outer_constant]}

    def _prove(self, claim: str, lo, hi, plo, phi) -> list:
        """Arb-checked proofs of ``claim`` on the product boxes ``[lo_i, hi_i] x [plo, phi]`` (None: failed)."""
        t = np.tile(np.array(plo, float), (len(lo), 1)), np.tile(np.array(phi, float), (len(lo), 1))
        return proofs_with_splits(self.product, claim, np.hstack([lo, t[0]]), np.hstack([hi, t[1]]),
                                  self.leaf_makers[claim], self.depth)

    def _split(self, plo, phi):
        """The halves of a piece (None if it is not to be split)."""
        j = self.clf.split_axis(plo, phi)
        if j is None:
            return None
        m = 0.5 * (plo[j] + phi[j])
        if not plo[j] < m < phi[j]:
            return None
        return j, m, ((plo, phi[:j] + (m,) + phi[j + 1:]), (plo[:j] + (m,) + plo[j + 1:], phi))

    def _fallback(self, claim: str, lo, hi) -> list:
        """Well-formed proofs on the whole orientation box (they fail in arb: the box gets bisected)."""
        t = np.tile(np.array(self.olo), (len(lo), 1)), np.tile(np.array(self.ohi), (len(lo), 1))
        return self.leaf_makers[claim][0](np.hstack([lo, t[0]]), np.hstack([hi, t[1]]))

    def universal(self, lo, hi) -> list:
        """Proofs that the universal claim holds on ``[lo_i, hi_i] x [orientation box]``: a tree of
        orientation splits (the cover) over arb-checked product proofs."""
        claim, N = self.model.universal, len(lo)
        found, splits = {}, {}
        queue = {(self.olo, self.ohi): np.arange(N)}
        while queue:
            nxt = {}
            for (plo, phi), idx in queue.items():
                v = self.clf.piece_classifier(plo, phi).classify(lo[idx], hi[idx])
                cand = idx[v == self.A]
                if len(cand):
                    for i, pr in zip(cand, self._prove(claim, lo[cand], hi[cand], plo, phi)):
                        if pr is not None:
                            found[(int(i), plo, phi)] = pr
                rest = np.array([i for i in idx if (int(i), plo, phi) not in found], int)
                sp = self._split(plo, phi) if len(rest) else None
                if sp is None:
                    continue
                j, m, halves = sp
                for i in rest:
                    splits[(int(i), plo, phi)] = (j, m)
                for h in halves:
                    nxt[h] = np.concatenate([nxt[h], rest]) if h in nxt else rest
            queue = nxt

        def tree(i, plo, phi):
            key = (i, plo, phi)
            if key in found:
                return found[key]
            if key not in splits:
                return None
            j, m = splits[key]
            left = tree(i, plo, phi[:j] + (m,) + phi[j + 1:])
            right = tree(i, plo[:j] + (m,) + plo[j + 1:], phi) if left is not None else None
            if right is None:
                return None
            return {"split": self.d + j, "at": float(m).hex(), "parts": [left, right]}

        out = [tree(i, self.olo, self.ohi) for i in range(N)]
        bad = [i for i, pr in enumerate(out) if pr is None]
        if bad:
            for i, pr in zip(bad, self._fallback(claim, lo[bad], hi[bad])):
                out[i] = pr
        return out

    def existential(self, lo, hi) -> list:
        """Proofs that the existential claim holds on ``[lo_i, hi_i]``: an orientation piece (or a
        single orientation, a piece's midpoint) where the claim is proven on the product box."""
        claim, N = self.existential_claim, len(lo)
        out = [None] * N
        queue = {(self.olo, self.ohi): np.arange(N)}
        while queue:
            nxt = {}
            for (plo, phi), idx in queue.items():
                idx = np.array([i for i in idx if out[i] is None], int)
                if not len(idx):
                    continue
                v = self.clf.piece_classifier(plo, phi).classify(lo[idx], hi[idx])
                mid = tuple(a + 0.5 * (b - a) for a, b in zip(plo, phi))
                for qlo, qhi in ((plo, phi), (mid, mid)):
                    if qlo is mid:
                        # the piece's midpoint: where the piece is undecided or its proof failed in arb
                        rest = np.array([i for i, vi in zip(idx, v) if out[i] is None and vi != self.A], int)
                        if plo == phi or not len(rest):
                            continue
                        cand = rest[self.clf.piece_classifier(mid, mid).classify(lo[rest], hi[rest]) == self.E]
                    else:
                        cand = idx[v == self.E]
                    if not len(cand):
                        continue
                    for i, pr in zip(cand, self._prove(claim, lo[cand], hi[cand], qlo, qhi)):
                        if pr is not None:
                            out[i] = {"orientation": {"lo": [float(t).hex() for t in qlo],
                                                      "hi": [float(t).hex() for t in qhi]}, "proof": pr}
                und = np.array([i for i, vi in zip(idx, v) if out[i] is None and vi != self.A], int)
                sp = self._split(plo, phi) if len(und) else None
                if sp is None:
                    continue
                for h in sp[2]:
                    nxt[h] = np.concatenate([nxt[h], und]) if h in nxt else und
            queue = nxt
        bad = [i for i, pr in enumerate(out) if pr is None]
        if bad:
            for i, pr in zip(bad, self._fallback(claim, lo[bad], hi[bad])):
                out[i] = {"orientation": {"lo": [float(t).hex() for t in self.olo],
                                          "hi": [float(t).hex() for t in self.ohi]}, "proof": pr}
        return out
