"""Writing ``sensitivity-paving`` certificates: proofs of the INNER and OUTER boxes of a sensitivity map.

:func:`sensitivity_certificate` turns a map of :func:`certify.sensitivity.sensitivity_map` (or a
classifier and its paving) into a certificate of the kind :mod:`certify.sensitivity_certificate`.
Untrusted float heuristics choose the leaves (:class:`PlanarSensitivityWriter`,
:class:`SpatialSensitivityWriter`: witness points and vertices for the outer boxes, row subsets and
direction covers for the inner ones); every leaf is then re-checked by the arb verifier and a box
whose proof fails is bisected, so that only proven boxes are written.
"""
from __future__ import annotations

import itertools
import math

import numpy as np

from certify.sensitivity import ControllableClassifier, SensitivityClassifier
from certify.sensitivity_bounds import InverseVertices, mag_times_point
from certify.sensitivity_certificate import (SENS_KIND, SENS_KIND_VERSION, SENS_KIND_VERSION_SPATIAL,
                                             PlanarSensitivityModel, SpatialSensitivityModel)
from intervalcdpr.certificate import FORMAT, VERSION, exact_text, write_paving_boxes
from intervalcdpr.interval import mag, mul


class PlanarSensitivityWriter:
    def __init__(self, kin, index, norm):
        self.kin, self.index, self.norm, self.m = kin, index, norm, kin.m
        self.subsets = list(itertools.combinations(range(self.m), 3))
        self.signs = np.array(list(itertools.product((1.0, -1.0), repeat=3)))

    def _g(self, V):
        if self.index == "rotation":
            return np.abs(V[..., 2])
        if self.norm == "inf":
            return np.abs(V[..., :2]).max(axis=-1)
        return np.hypot(V[..., 0], V[..., 1])

    def _candidates(self, K):
        """Float ``K_S^-1 s`` for every subset and sign vector: (N, nS, 8, 3) (non-finite -> 0)."""
        N = len(K)
        out = np.zeros((N, len(self.subsets), len(self.signs), 3))
        for q, S in enumerate(self.subsets):
            KS = K[:, list(S), :]
            with np.errstate(all="ignore"):
                ok = np.abs(np.linalg.det(KS)) > 1e-300
                KS = np.where(ok[:, None, None], KS, np.eye(3))
                V = np.linalg.solve(KS[:, None], np.broadcast_to(self.signs, (N, 8, 3))[..., None])[..., 0]
            out[:, q] = np.where(ok[:, None, None] & np.isfinite(V), V, 0.0)
        return out

    def outer_witness(self, lo, hi) -> list:
        """Constant witness points: the candidate maximizing ``g(v) / max |K(x) v|`` over the box's
        corners and centre (float estimate; the verifier decides)."""
        N = len(lo)
        if N == 0:
            return []
        mid = lo + 0.5 * (hi - lo)
        V = self._candidates(self.kin.jacobian_float(mid)).reshape(N, -1, 3)
        pts = np.stack([mid, lo, hi, np.stack([lo[:, 0], hi[:, 1]], 1), np.stack([hi[:, 0], lo[:, 1]], 1)], 1)
        K5 = self.kin.jacobian_float(pts.reshape(-1, 2)).reshape(N, 5, self.m, 3)
        prod = np.abs(np.einsum("npmj,ncj->npcm", K5, V)).max(axis=(1, 3))       # (N, C)
        with np.errstate(all="ignore"):
            score = np.where(prod > 0, self._g(V) / prod, 0.0)
        best = np.argmax(np.nan_to_num(score, nan=0.0, posinf=0.0), axis=1)
        return [{"witness": [float(t).hex() for t in V[i, best[i]]]} for i in range(N)]

    def outer_witness_interval(self, lo, hi) -> list:
        """Constant witness points from the vertices of ``mid([K])`` and of ``K(centre)``, scored with the
        float interval Jacobian ``[K]`` over the box (``g(v) / max mag([K] v)``, the natural form)."""
        N = len(lo)
        if N == 0:
            return []
        mid = lo + 0.5 * (hi - lo)
        Klo, Khi = self.kin.jacobian(lo, hi)
        V = np.concatenate([self._candidates(0.5 * Klo + 0.5 * Khi).reshape(N, -1, 3),
                            self._candidates(self.kin.jacobian_float(mid)).reshape(N, -1, 3)], axis=1)
        with np.errstate(all="ignore"):
            tlo, thi = mul(Klo[:, None, :, 0], Khi[:, None, :, 0], V[:, :, None, 0], V[:, :, None, 0])
            for j in (1, 2):
                plo, phi = mul(Klo[:, None, :, j], Khi[:, None, :, j], V[:, :, None, j], V[:, :, None, j])
                tlo, thi = tlo + plo, thi + phi
            prod = mag(tlo, thi).max(axis=-1)                                         # (N, C)
            score = np.where(prod > 0, self._g(V) / prod, 0.0)
        best = np.argmax(np.nan_to_num(score, nan=0.0, posinf=0.0), axis=1)
        return [{"witness": [float(t).hex() for t in V[i, best[i]]]} for i in range(N)]

    def outer_vertex(self, lo, hi) -> list:
        """Vertex witnesses: the ``(S, s)`` maximizing ``g(v) / max(1, |K_w v|)`` at the centre."""
        N = len(lo)
        if N == 0:
            return []
        mid = lo + 0.5 * (hi - lo)
        K = self.kin.jacobian_float(mid)
        V = self._candidates(K)                                                     # (N, nS, 8, 3)
        scale = np.maximum(1.0, np.abs(np.einsum("nmj,nqcj->nqcm", K, V)).max(axis=-1))
        score = (self._g(V) / scale).reshape(N, -1)
        best = np.argmax(score, axis=1)
        out = []
        for i in range(N):
            q, c = divmod(int(best[i]), len(self.signs))
            out.append({"vertex": {"rows": [int(j) for j in self.subsets[q]],
                                   "signs": [int(s) for s in self.signs[c]]}})
        return out

    def outer_uncontrollable(self, lo, hi) -> list:
        """The two signed minors of most opposite signs at the centre."""
        N = len(lo)
        if N == 0:
            return []
        mid = lo + 0.5 * (hi - lo)
        A = np.swapaxes(self.kin.jacobian_float(mid), 1, 2)                         # (N, 3, 4)
        D = np.stack([(-1) ** k * np.linalg.det(np.delete(A, k, axis=2)) for k in range(4)], axis=1)
        return [{"uncontrollable": [int(np.argmax(D[i])), int(np.argmin(D[i]))]} for i in range(N)]


def sensitivity_certificate(robot, smap_or_classifier, paving=None, meta: dict | None = None,
                            max_depth: int = 4, domain=None) -> tuple[dict, dict]:
    """A ``sensitivity-paving`` certificate of the INNER and OUTER boxes of a sensitivity map (planar:
    kind_version 1; spatial: kind_version 2).

    ``smap_or_classifier``: a :class:`certify.sensitivity.SensitivityMap` (its classifier and paving
    are used), or a :class:`~certify.sensitivity.SensitivityClassifier` /
    :class:`~certify.sensitivity.ControllableClassifier` together with the ``paving`` it made. The
    robot's exact anchors, the angle ``phi`` (the float ``kin.phi_deg``; the certificate's claims are
    about that binary value), the index, norm, leg normalization, ``sigma_d`` and the controllable
    flag are written; for each box a proof, re-checked in arb before it is written. A box whose proof
    fails is bisected up to ``max_depth`` times (split proofs), a box still not proven is left out
    (counted in ``meta.left_out``).

    The paving's domain (a map's own, or ``domain`` = ``(lo, hi)`` given with a classifier) is recorded
    exactly, and every other box of the paving (boundary, unexplored, claims not re-proven) is listed in
    ``cover``, so that the verifier proves the boxes tile the domain.

    Returns ``(certificate, report)``, ``report = {"inner": [written, of], "outer": [written, of]}``.
    Raises ValueError for what the format cannot express: a spatial map (``SpatialKinematics``) over an
    orientation box, a classifier made for another robot than ``robot``, a missing
    paving. Spatial maps: index point / rotation, norm inf / 2, unit or non-normalized legs, 6 cables or
    more, at a fixed orientation (the float angles ``kin.orientation`` are written). Every planar option of
    :func:`certify.sensitivity.sensitivity_map` is supported: index point / rotation, norm inf / 2,
    unit or non-normalized legs, 3 legs or more (redundant), ``controllable`` (4 legs), and the
    controllable workspace alone (:class:`~certify.sensitivity.ControllableClassifier`).
    """
    clf = smap_or_classifier
    extra = {}
    if hasattr(clf, "paving") and hasattr(clf, "classifier"):
        paving = clf.paving if paving is None else paving
        lo, hi = clf.domain
        domain = (lo, hi) if domain is None else domain
        extra = {"domain": {"lo": [float(v) for v in lo], "hi": [float(v) for v in hi]}, "eps": clf.eps}
        clf = clf.classifier
    if paving is None:
        raise ValueError("certificate: give the paving made by the classifier (or a SensitivityMap)")
    if not isinstance(clf, (SensitivityClassifier, ControllableClassifier)):
        raise ValueError("certificate: expected a SensitivityMap, SensitivityClassifier or ControllableClassifier")
    kin = clf.kin
    if kin.n != robot.dof:
        raise ValueError("certificate: the map was not made for this robot (planar and spatial differ)")
    if kin.n == 6:
        return _spatial_sensitivity_certificate(robot, clf, paving, extra, meta, max_depth, domain)
    if (kin.robot_name != robot.name or kin.m != robot.m or not np.array_equal(kin.base, robot.base_points())
            or not np.array_equal(kin.platform, robot.platform_points())):
        raise ValueError("certificate: the map was not made for this robot (anchors differ)")
    controllable = bool(getattr(clf, "controllable", isinstance(clf, ControllableClassifier)))
    if isinstance(clf, SensitivityClassifier):
        if not (math.isfinite(clf.sigma_d) and clf.sigma_d > 0):
            raise ValueError("certificate: sigma_d must be positive and finite")
        sens = {"index": clf.index, "norm": clf.norm, "unit_legs": bool(kin.unit_legs),
                "sigma_d": float(clf.sigma_d).hex()}
    else:
        sens = None
    phi = float(kin.phi_deg)
    cert = {
        "format": FORMAT, "version": VERSION, "kind": SENS_KIND, "kind_version": SENS_KIND_VERSION,
        "robot": {"name": robot.name, "dof": 3,
                  "base": [[exact_text(v) for v in c.base] for c in robot.cables],
                  "platform": [[exact_text(v) for v in c.platform] for c in robot.cables]},
        "orientation": {"phi_deg": phi.hex(), "convention": "R(phi) = [[cos, -sin], [sin, cos]], degrees"},
        "criterion": {"sensitivity": sens, "controllable": controllable,
                      "convention": "c = inf; rows [n_i, (r_i x n_i).k], n_i = p + R b_i - a_i "
                                    "(divided by |n_i| with unit_legs)"},
        "boxes": [],
        "meta": {**extra, **dict(meta or {}), "phi_deg_decimal": repr(phi)},
    }
    model = PlanarSensitivityModel(cert)
    writer = PlanarSensitivityWriter(kin, getattr(clf, "index", None), getattr(clf, "norm", None))
    outer_makers = ([writer.outer_uncontrollable] if controllable else []) + \
        ([writer.outer_witness, writer.outer_vertex, writer.outer_witness_interval] if sens is not None else [])
    inner_maker = lambda lo, hi: [{"recompute": True} for _ in range(len(lo))]  # noqa: E731
    report = write_paving_boxes(cert, model, paving, {"inner": [inner_maker], "outer": outer_makers}, max_depth,
                                domain=domain)
    return cert, report


class SpatialSensitivityWriter:
    """Float heuristics choosing the leaves of a spatial map (the arb verifier decides)."""

    def __init__(self, kin, index, norm):
        self.kin, self.norm, self.m = kin, norm, kin.m
        self.comps = list(kin.pos if index == "point" else kin.rot)
        self.subsets = np.array(list(itertools.combinations(range(self.m), 6)))
        self.signs = np.array([(1.0,) + t for t in itertools.product((1.0, -1.0), repeat=5)])

    def _inverses(self, K):
        """Float ``K_S^-1`` for every 6-row subset: ``(N, nS, 6, 6)`` (NaN where singular)."""
        KS = K[:, self.subsets]                                                    # (N, nS, 6, 6)
        with np.errstate(all="ignore"):
            ok = np.abs(np.linalg.det(KS)) > 1e-300
            inv = np.linalg.inv(np.where(ok[..., None, None], KS, np.eye(6)))
        return np.where(ok[..., None, None] & np.isfinite(inv), inv, np.nan)

    def _pick(self, norms):
        """Leaves from row norms ``(N, nS, 6)``: per component the subset of the smallest norm."""
        best = np.argmin(np.nan_to_num(norms[:, :, self.comps], nan=np.inf), axis=1)         # (N, 3)
        return [{"subsets": [[int(t) for t in self.subsets[q]] for q in row]} for row in best]

    def inner_centre(self, lo, hi) -> list:
        if len(lo) == 0:
            return []
        inv = self._inverses(self.kin.jacobian_float(lo + 0.5 * (hi - lo)))
        return self._pick(np.abs(inv).sum(axis=-1))

    def inner_corners(self, lo, hi) -> list:
        """The subset of the smallest largest row norm over the corners and the centre."""
        if len(lo) == 0:
            return []
        norms = np.abs(self._inverses(self.kin.jacobian_float(lo + 0.5 * (hi - lo)))).sum(axis=-1)
        for c in itertools.product((0, 1), repeat=3):
            p = np.where(np.array(c, bool), hi, lo)
            norms = np.fmax(norms, np.abs(self._inverses(self.kin.jacobian_float(p))).sum(axis=-1))
        return self._pick(norms)

    def outer_witness(self, lo, hi, chunk: int = 64) -> list:
        """Constant witness points: the vertex ``K_S(centre)^-1 s`` maximizing ``g(v) / max mag([K] v)``
        over the box (float interval Jacobian; the verifier decides)."""
        out = []
        for s0 in range(0, len(lo), chunk):
            blo, bhi = lo[s0:s0 + chunk], hi[s0:s0 + chunk]
            N = len(blo)
            inv = self._inverses(self.kin.jacobian_float(blo + 0.5 * (bhi - blo)))
            V = np.einsum("nsij,cj->nsci", np.nan_to_num(inv), self.signs).reshape(N, -1, 1, 6)
            Klo, Khi = self.kin.jacobian(blo, bhi)
            prod = mag_times_point(Klo, Khi, V).max(axis=-1)[:, :, 0]             # (N, C)
            g = self._g(V[:, :, 0])
            with np.errstate(all="ignore"):
                score = np.where(prod > 0, g / prod, 0.0)
            best = np.argmax(np.nan_to_num(score, nan=0.0, posinf=0.0), axis=1)
            out.extend({"witness": [float(t).hex() for t in V[i, best[i], 0]]} for i in range(N))
        return out

    def _g(self, V):
        x = np.abs(V[..., self.comps])
        return x.max(axis=-1) if self.norm == "inf" else np.sqrt((x * x).sum(axis=-1))

    def _cells(self, n, split, refine):
        """Float centres ``(nc, 3)`` and ``2 h^2`` of the cells of :meth:`SpatialSensitivityModel.cover_cells`."""
        cells = SpatialSensitivityModel.cover_cells(n, split, refine)
        G = np.empty((len(cells), 3))
        h2 = np.empty(len(cells))
        for t, (f, ia, ib, parts) in enumerate(cells):
            k = n * parts
            G[t] = np.insert([(2 * ia + 1 - k) / k, (2 * ib + 1 - k) / k], f, 1.0)
            h2[t] = 2.0 / (k * k)
        return G, h2

    def inner_cover(self, lo, hi, n: int = 6, split: int = 3, refine: int = 12) -> list:
        """f = 2: per box, the ``refine`` coarse cells of the largest bounds at the centre are split; each
        cell takes the subset of the smallest ``||K_S^-T g||_1`` there."""
        out = []
        Gc, hc = self._cells(n, split, [])
        for i in range(len(lo)):
            # enclosures of K_S^-1 over the box (float tier: only to choose; the verifier decides)
            blo, bhi = lo[i:i + 1], hi[i:i + 1]
            pm = blo + 0.5 * (bhi - blo)
            V = InverseVertices(self.kin, blo, bhi, *self.kin.jacobian(blo, bhi), self.subsets,
                                *self.kin.jacobian(pm, pm))
            with np.errstate(all="ignore"):
                Im = 0.5 * (V.ilo[0] + V.ihi[0])[:, self.comps, :]                                    # (nS, 3, 6)
                Ir = 0.5 * (V.ihi[0] - V.ilo[0])[:, self.comps, :]

            def best(G, h2):
                with np.errstate(all="ignore"):
                    h = (np.abs(np.einsum("tj,sjb->stb", G, Im))
                         + np.einsum("tj,sjb->stb", np.abs(G), Ir)).sum(axis=-1)                      # (nS, nc)
                    h = np.where(V.ok[0][:, None], np.nan_to_num(h, nan=np.inf), np.inf)
                    q = np.argmin(h, axis=0)
                    return q, h[q, np.arange(len(G))] / np.sqrt((G * G).sum(axis=1) - h2)

            _, bc = best(Gc, hc)
            top = [int(t) for t in np.argsort(-bc, kind="stable")[:refine]]
            q, _ = best(*self._cells(n, split, top))
            used = sorted(set(int(t) for t in q))
            out.append({"cover": {"n": n, "split": split, "refine": top},
                        "subsets": [[int(t) for t in self.subsets[u]] for u in used],
                        "cells": [used.index(int(t)) for t in q]})
        return out

    def inner_cover_fine(self, lo, hi) -> list:
        return self.inner_cover(lo, hi, refine=36)

    def outer_vertex(self, lo, hi) -> list:
        """Vertex witnesses: the ``(S, s)`` maximizing ``g(v) / max(1, |K_w v|)`` at the centre."""
        if len(lo) == 0:
            return []
        K = self.kin.jacobian_float(lo + 0.5 * (hi - lo))                            # (N, m, 6)
        V = np.einsum("nsij,cj->nsci", np.nan_to_num(self._inverses(K)), self.signs)  # (N, nS, C, 6)
        scale = np.maximum(1.0, np.abs(np.einsum("nmj,nscj->nscm", K, V)).max(axis=-1))
        score = np.nan_to_num(self._g(V) / scale, nan=0.0).reshape(len(lo), -1)
        best = np.argmax(score, axis=1)
        out = []
        for i in range(len(lo)):
            q, c = divmod(int(best[i]), len(self.signs))
            out.append({"vertex": {"rows": [int(t) for t in self.subsets[q]],
                                   "signs": [int(t) for t in self.signs[c]]}})
        return out


def _spatial_sensitivity_certificate(robot, clf, paving, extra: dict, meta: dict | None,
                                     max_depth: int, domain=None) -> tuple[dict, dict]:
    """The spatial branch of :func:`sensitivity_certificate` (kind_version 2)."""
    kin = clf.kin
    if getattr(clf, "controllable", False):
        raise ValueError("certificate: the controllable workspace is for planar robots only")
    if not kin.fixed_orientation:
        raise ValueError("certificate: spatial maps are certified at a fixed orientation (three angles), "
                         "not over an orientation box")
    if (kin.robot_name != robot.name or kin.m != robot.m or not np.array_equal(kin.base, robot.base_points())
            or not np.array_equal(kin.platform, robot.platform_points())):
        raise ValueError("certificate: the map was not made for this robot (anchors differ)")
    if not (math.isfinite(clf.sigma_d) and clf.sigma_d > 0):
        raise ValueError("certificate: sigma_d must be positive and finite")
    angles = [float(v) for v in kin.orientation]
    cert = {
        "format": FORMAT, "version": VERSION, "kind": SENS_KIND, "kind_version": SENS_KIND_VERSION_SPATIAL,
        "robot": {"name": robot.name, "dof": 6,
                  "base": [[exact_text(v) for v in c.base] for c in robot.cables],
                  "platform": [[exact_text(v) for v in c.platform] for c in robot.cables]},
        "orientation": {"angles_deg": [v.hex() for v in angles],
                        "convention": "R = Rz(rz) Ry(ry) Rx(rx); degrees"},
        "criterion": {"sensitivity": {"index": clf.index, "norm": clf.norm, "unit_legs": bool(kin.unit_legs),
                                      "sigma_d": float(clf.sigma_d).hex()},
                      "controllable": False,
                      "convention": "c = inf; rows [n_i, r_i x n_i], n_i = p + R b_i - a_i "
                                    "(divided by |n_i| with unit_legs)"},
        "boxes": [],
        "meta": {**extra, **dict(meta or {}), "angles_deg_decimal": [repr(v) for v in angles]},
    }
    model = SpatialSensitivityModel(cert)
    writer = SpatialSensitivityWriter(kin, clf.index, clf.norm)
    inner = [writer.inner_centre, writer.inner_corners] if clf.norm == "inf" else \
        [writer.inner_cover, writer.inner_cover_fine]
    makers = {"inner": inner, "outer": [writer.outer_witness, writer.outer_vertex]}
    report = write_paving_boxes(cert, model, paving, makers, max_depth, domain=domain)
    return cert, report
