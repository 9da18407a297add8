"""Portable certificates of solutions, and their independent verification in arb.

A certificate file (JSON, ``"format": "intervalcdpr-certificate"``, version 1)
holds everything needed to re-prove its claims without the solver::

    {
      "format": "intervalcdpr-certificate", "version": 1, "kind": "roots",
      "problems": [                                          # e.g. one per taut-cable set
        {"variables": ["x1", "y1", ...],
         "equations": ["(-x1 + x2)**2 + ... - 2", ...],    # sympy syntax, exact rationals
         "roots": [{"unique": {"lo": ["0x1.68p+1", ...], "hi": [...]},
                    "exist": {"lo": [...], "hi": [...]}}, ...],    # "exist" optional
         "meta": {...}},                                    # free-form context (robot, taut set, ...)
        ...],
      "meta": {...}
    }

Box endpoints are written with ``float.hex`` so that they are the exact
binary numbers the claims are about. Each root claims: *the system has
exactly one zero in the closed box* ``unique``; with ``exist`` (a box inside
``unique``, optional), also *that zero lies in* ``exist`` (both are proven by
the Krawczyk test, so a changed equation whose zero leaves the tight box is
caught even when the isolating box still holds one). :func:`verify` re-checks
every claim with the Krawczyk test in ball arithmetic
(:class:`intervalcdpr.rigorous.ArbSystem`), using nothing of the float tier.
Equations may use + - * / **, sqrt, sin, cos, tan, exp, log, atan, asin,
acos and pi; any other name is refused.

Kind ``wfw-paving`` (``kind_version`` 1): wrench-feasible workspace pavings
-------------------------------------------------------------------------
Written by ``intervalcdpr wfw ... --certificate CERT.json`` (:func:`wfw_certificate`)
for a constant orientation::

    {
      "format": "intervalcdpr-certificate", "version": 1,
      "kind": "wfw-paving", "kind_version": 1,
      "robot": {"name": "planar4-crossed", "dof": 3,      # 3: planar (d = 2, n = 3); 6: spatial (d = 3, n = 6)
                "base": [["-2", "2"], ...],                # a_j (base frame), one row per cable: exact
                "platform": [["1/5", "1/10"], ...]},       #   constant expressions; b_j (platform frame)
      "orientation": {"angles_deg": ["0x1.4p+3"]},         # planar [phi]; spatial [rx, ry, rz], R = Rz Ry Rx
      "tension": {"min": [hex, ...], "max": [hex, ...]},   # one per cable, min <= max
      "wrench": {"vertices": [[hex x n], ...]},            # external wrenches w_p: (fx, fy, mz) or (fx..mz)
      "boxes": [{"claim": "inner" | "outer", "lo": [hex x d], "hi": [hex x d], "proof": PROOF}, ...],
      "meta": {...}                                        # free-form: domain, eps, left_out, ...
    }

All numbers are ``float.hex`` strings (exact binary values); the anchors use the
expression syntax above (no variables). Model: with ``r_j = R b_j`` and, at a
position ``x``, ``l_j = a_j - x - r_j``, ``L_j = |l_j|``, the columns
``lam_j(x) = [l_j ; r_j x (a_j - x)]`` (planar ``r x v = r_x v_y - r_y v_x``) and
the unit wrenches ``w_j = lam_j / L_j``. A position ``x`` is *wrench-feasible*
when every ``L_j(x) > 0`` and for every vertex ``p`` some tensions
``tmin <= tau <= tmax`` give ``sum_j tau_j w_j(x) = -w_p`` (the cables balance
``w_p``; by convexity then every wrench of the hull of the vertices). Claims,
about the closed box ``[lo, hi]`` of positions:

* ``inner``: every position of the box is wrench-feasible;
* ``outer``: no position of the box is (for some ``p``, ``-w_p`` is balanced nowhere).

``PROOF`` is a leaf or a split ``{"split": k, "at": hex, "parts": [P1, P2]}``
with ``lo_k < at < hi_k``: ``P1`` proves the claim on the box with ``hi_k = at``,
``P2`` on the box with ``lo_k = at`` (both claims hold on a union of boxes
where they hold). Leaves:

* inner ``{"basis": [S_1..S_n], "free": [[sigma_j for j not in S, increasing j], one row per vertex]}``
  (0-based distinct cable indices). Witness at a position ``x``: ``tau_j =
  sigma_j L_j(x)`` for ``j`` not in ``S``; for ``j`` in ``S``, ``tau_j = sigma_j(x)
  L_j(x)`` with ``sigma_S(x)`` the solution of ``sum_{j in S} sigma_j lam_j(x) =
  -w_p - sum_{j not in S} sigma_j lam_j(x)``. Then ``sum_j tau_j w_j = -w_p``; the
  verifier proves that every ``L_j > 0`` on the box, that the basis matrix
  ``A(x) = [lam_j(x)]_{j in S}`` is regular on it, and ``tmin_j <= tau_j(x) <=
  tmax_j`` for every ``x``, ``j``, ``p``. (As the columns are affine in ``x``,
  ``sigma_S(x) = sigma_S(m) + A(x)^-1 G_p (x - m)`` exactly, ``m`` the ball centre,
  ``G_p (x - m) = [s (x - m) ; rho x (x - m)]``, ``s = sum_j sigma_j``,
  ``rho = sum_j sigma_j r_j``; ``tau`` is enclosed by the natural and the
  mean-value forms, intersected.)
* outer ``{"vertex": p, "normal": [c_1..c_n]}``: the verifier proves every ``L_j > 0``
  and ``c . (-w_p) > sum_j max_{tau_j in [tmin_j, tmax_j]} tau_j g_j`` over an
  enclosure ``g_j`` of ``c . w_j(x)`` on the box, so ``c . W(x) tau < c . (-w_p)``
  for every admissible ``tau`` at every position.

The claim boxes must also have pairwise disjoint interiors (so that the
reported inner and outer volumes are volumes of unions). :func:`verify`
evaluates everything with python-flint arb at :data:`WFW_PREC` bits, the
boxes as balls containing ``[lo, hi]``, nothing of the float tier; it reports
the counts and the proven volume per claim type, and ``ok`` only if every
claim is proven. Writing: every leaf is re-checked in arb before it is
written; a box whose leaf fails is bisected (up to 4 times) and a box still
not proven is left out (counted in ``meta.left_out``).

Kind ``wfw-paving``, ``kind_version`` 2: orientation boxes
------------------------------------------------------------
Version 2 adds pavings over a set of orientations, written by ``intervalcdpr wfw ...
--orientation box:... --orientation-mode total|maximal --certificate CERT.json``. The verifier
reads versions 1 and 2; constant-orientation certificates are still written as version 1 (a
version-2 file may hold ``angles_deg``, with the meaning above). With an orientation box::

      "kind_version": 2,
      "orientation": {"box_deg": [["lo", "hi"], ...],     # hex, degrees: planar [phi]; spatial
                      "mode": "total" | "maximal"},       #   [rx, ry, rz] (R = Rz Ry Rx), lo <= hi

and the rest as in version 1. ``O`` denotes the orientation box. A *pose* ``(x, o)`` is
wrench-feasible as above with ``r_j = R(o) b_j``. Claims about the closed position box ``B = [lo, hi]``:

* ``total``:   ``inner``: every pose of ``B x O`` is wrench-feasible (every position, EVERY
  orientation); ``outer``: for every position of ``B`` SOME orientation of ``O`` is infeasible;
* ``maximal``: ``inner``: for every position of ``B`` SOME orientation of ``O`` is feasible;
  ``outer``: no pose of ``B x O`` is wrench-feasible.

Proofs work on *product boxes* ``[x] x [o]`` (``d + k`` coordinates: the ``d`` positions, then the
``k`` angles in degrees, k = 1 planar, 3 spatial). A *product proof* is a version-1 leaf or a split
``{"split": s, "at": hex, "parts": [P1, P2]}`` with ``s`` in ``0 .. d + k - 1`` (``s >= d`` splits
the angle ``s - d``: the two parts cover the piece, so a tree of such splits is a cover of the
orientations by pieces, checked by construction). The version-1 leaves are checked as above with
every ``r_j`` enclosed over the angles of the product box (``R`` from the interval cos / sin in
arb), so a leaf holds for every pose of its product box (for the inner leaf, ``sigma_S(m)``, ``A``
and ``G_p`` are then enclosures over the orientations, and the identities hold at each one).

* the universal claim (``total``: inner; ``maximal``: outer): ``PROOF`` is a product proof of the
  claim on ``B x O``;
* the existential claim (``total``: outer; ``maximal``: inner): ``PROOF`` is a tree of position
  splits (``s < d``) whose leaves are ``{"orientation": {"lo": [hex x k], "hi": [hex x k]},
  "proof": P}``: a piece inside ``O`` (``lo = hi`` for a single orientation) and a product proof
  ``P`` of the same claim for every pose of ``[box] x [piece]``.

Writing: the float search bisects ``O`` as the paving's classifier does (midpoint of the relatively
widest angle, down to its smallest piece); every product leaf is re-checked in arb, a failing
product box is bisected up to 2 times, the whole proof of each position box is re-checked in arb
before it is written, a failing position box is bisected up to 4 times and a box still not proven
is left out (``meta.left_out``).

Kind ``sensitivity-paving`` (``kind_version`` 1): kinematic-sensitivity / FKS maps
-----------------------------------------------------------------------------------
Written by :func:`sensitivity_certificate` (``intervalcdpr sensitivity ... --certificate
CERT.json``) for a planar robot at a fixed orientation ``phi``, over position boxes::

    {
      "format": "intervalcdpr-certificate", "version": 1,
      "kind": "sensitivity-paving", "kind_version": 1,
      "robot": {"name": "khalilpour2012-3rpr", "dof": 3,          # planar only
                "base": [["cos(pi/2)", "sin(pi/2)"], ...],        # a_i, one row per leg (m >= 3): exact
                "platform": [["5*cos(pi/2)", "5*sin(pi/2)"], ...]},  #   constant expressions; b_i
      "orientation": {"phi_deg": "0x1.68p+5"},                    # phi in degrees (float.hex: exact)
      "criterion": {"sensitivity": {"index": "point" | "rotation", "norm": "inf" | "2",
                                    "unit_legs": false, "sigma_d": hex} | null,
                    "controllable": false},                       # true: FKS (needs m = 4)
      "boxes": [{"claim": "inner" | "outer", "lo": [hex, hex], "hi": [hex, hex], "proof": PROOF}, ...],
      "meta": {...}                                               # free-form: domain, eps, left_out, ...
    }

Model. With ``R = [[cos phi, -sin phi], [sin phi, cos phi]]``, ``r_i = R b_i`` and, at a position
``p = (x, y)``, ``n_i = p + r_i - a_i``, row ``i`` of the Jacobian ``K(p)`` (``rho = K [dp; dphi]``)
is ``u_i = [n_ix, n_iy, r_ix n_iy - r_iy n_ix]`` (non-normalized legs: the Jacobian of
``rho_i^2 / 2``) or ``u_i / |n_i|`` (``unit_legs``; then every ``|n_i| > 0`` is part of every
claim). ``P(p) = {v in R^3 : |K(p) v|_inf <= 1}`` and ``sigma(p) = sup over P(p) of g(v)`` with
``g(v) = |(v_0, v_1)|_norm`` (index ``point``) or ``|v_2|`` (``rotation``; the norm is then
irrelevant); ``sigma = +inf`` where ``K`` is singular. *Controllable* at ``p``: the signed minors
``D_k = (-1)^k det[w_j]_{j != k}`` (``k = 0..3``, columns in increasing order, ``w_j = u_j``
non-normalized, i.e. ``A = K^T``) are all nonzero and of one sign (wrench closure of the 4 cables;
positive column scalings do not change the signs). The *criterion* at ``p``:
``sigma(p) <= sigma_d`` (if ``sensitivity`` is not null) and controllable (if ``controllable``).
Claims, about the closed box ``[lo, hi]`` of positions:

* ``inner``: the criterion holds at every position of the box;
* ``outer``: it fails at every position of the box.

``PROOF`` is a leaf or a split ``{"split": k, "at": hex, "parts": [P1, P2]}`` (as in wfw-paving).
Leaves:

* inner ``{"recompute": true}``: the verifier bounds sigma from above on the box from scratch. Every
  vertex of ``P(p)`` is ``v = K_S(p)^-1 s`` for a 3-row subset ``S`` with ``K_S(p)`` regular, some
  ``s in {+-1}^3`` (``s_0 = +1`` suffices, ``x -> -x``) and ``|K_w(p) v| <= 1`` for the other rows;
  so ``sigma <= max mag g(v)`` over the candidates not proven infeasible on the box, provided every
  subset is proven regular on it; also ``P`` lies in the parallelotope ``|K_S v|_inf <= 1`` of each
  regular subset, whose candidates bound sigma too. The candidates are enclosed over the box by a
  verified solve in arb intersected with the mean-value form ``v(m) + sum_k [dv/dp_k](p_k - m_k)``,
  ``dv/dp_k = -K_S^-1 (dK_S/dp_k) v`` (likewise ``K_w v``). With ``controllable``, every ``D_k`` is
  also proven of one strict sign over the box.
* outer ``{"witness": [v_0, v_1, v_2]}`` (hex): a constant point with
  ``g(v) > sigma_d |K(p) v|_inf`` proven for all ``p`` of the box; ``v / |K(p) v|_inf`` is in
  ``P(p)``, so ``sigma(p) > sigma_d``.
* outer ``{"vertex": {"rows": [i, j, k], "signs": [s_0, s_1, s_2]}}`` (signs 1 or -1): with
  ``v(p) = K_S(p)^-1 s`` (``K_S`` proven regular on the box),
  ``mig g(v) > sigma_d max(1, mag |K_w v|)`` over the box; ``v / max(1, |K_w v|)`` is in ``P``.
* outer ``{"uncontrollable": [i, j]}`` (only with ``controllable``): ``D_i > 0`` and ``D_j < 0``
  proven on the box, so no position of it is controllable.

Claim boxes must have pairwise disjoint interiors. :func:`verify` evaluates everything in
python-flint arb at :data:`SENS_PREC` bits (the box as a ball containing ``[lo, hi]``; ``phi`` in
radians as ``phi_deg * pi / 180`` in arb), nothing of the float tier or of the solver; it reports
the counts and proven areas, and ``ok`` only if every claim is proven. Writing: the witnesses are
chosen by float heuristics, every leaf is re-checked in arb before it is written, a failing box is
bisected up to 4 times, and a box still not proven is left out (``meta.left_out``). The claims are
about the binary ``phi`` written (the map itself reads a decimal angle exactly: the same for
integers and other binary fractions such as 45 or 22.5).

Kind ``sensitivity-paving``, ``kind_version`` 2: adds spatial robots
--------------------------------------------------------------------
Version 2 reads every version-1 file unchanged (planar maps are still written as version 1) and
adds spatial robots (``robot.dof`` 6; a version-1 file with ``dof`` 6 is refused). Written by
:func:`sensitivity_certificate` for a spatial map at a fixed orientation (``intervalcdpr
sensitivity ROBOT --norm inf --certificate CERT.json``), over position boxes ``[lo, hi]`` in
``(x, y, z)``::

    {
      "format": "intervalcdpr-certificate", "version": 1,
      "kind": "sensitivity-paving", "kind_version": 2,
      "robot": {"name": "ipanema1", "dof": 6,
                "base": [["-9/5", "3/2", "2"], ...],          # a_i, one row per cable (m >= 6): exact
                "platform": [["-1/10", "1/10", "0"], ...]},   #   constant expressions; b_i
      "orientation": {"angles_deg": [hex, hex, hex]},         # rx, ry, rz in degrees, R = Rz(rz) Ry(ry) Rx(rx)
      "criterion": {"sensitivity": {"index": "point" | "rotation", "norm": "inf" | "2",
                                    "unit_legs": false, "sigma_d": hex},
                    "controllable": false},                   # spatial: always false
      "boxes": [{"claim": "inner" | "outer", "lo": [hex x 3], "hi": [hex x 3], "proof": PROOF}, ...],
      "meta": {...}
    }

Model. With ``r_i = R b_i`` and, at a position ``p``, ``n_i = p + r_i - a_i``, row ``i`` of ``K(p)``
(``m x 6``) is ``u_i = [n_i, r_i x n_i]`` (``= [n_i, r_i x (p - a_i)]``: the gradient of
``rho_i^2 / 2`` with respect to ``[p; omega]``) or ``u_i / |n_i|`` (``unit_legs``).
``P(p) = {v in R^6 : |K(p) v|_inf <= 1}``, ``sigma(p) = sup over P(p) of g(v)``, ``g(v) =
|v_c|_f`` with ``v_c = (v_0, v_1, v_2)`` (index ``point``) or ``(v_3, v_4, v_5)`` (``rotation``)
and ``f`` the norm (``inf``: largest magnitude; ``2``: Euclidean). Claims as in version 1
(``inner``: ``sigma <= sigma_d`` at every position of the box; ``outer``: it fails at every
position). Splits as in version 1 (``split`` in 0..2). Leaves:

* inner, norm ``inf``: ``{"subsets": [S_0, S_1, S_2]}``: one list of 6 distinct cable indices per component
  ``c`` of the index (``c = 0, 1, 2`` or ``3, 4, 5``). ``P(p)`` lies in the parallelotope
  ``|K_S(p) v|_inf <= 1`` of every 6-row subset ``S``, on which ``max |v_c| = ||row c of
  K_S(p)^-1||_1`` (``v = K_S^-1 y``, ``|y|_inf <= 1``). The verifier proves ``K_{S_c}`` regular on
  the box and ``||row c of K_{S_c}(p)^-1||_1 <= sigma_d`` for every ``p`` of it, for each ``c``.
  Enclosure of ``K_S^-1`` over the box: the verified solve in arb with the ball matrix, intersected
  with the second-order form of :meth:`_SpatialSensModel.inverse` (non-unit rows are affine in
  ``p``: ``K_S^-1 = M - sum_k G_k (p_k - m_k) + Rem``, Neumann remainder bounded with a weight
  vector, ``m`` the box centre; unit legs: columns times ``|n_{S_b}|``); the row norm is bounded
  with the signs of the entries that are proven constant on the box (the linear terms summed
  before their magnitude is taken).
* inner, norm ``2``: ``{"cover": {"n": n, "split": s, "refine": [t, ...]}, "subsets": [S_0, ...],
  "cells": [q_0, ...]}``: a cover of the directions. The faces ``y_f = 1`` (``f = 0, 1, 2``) of the
  cube ``[-1, 1]^3`` are cut into ``n x n`` squares (``2 <= n <= 64``), coarse cell
  ``t = f n^2 + i n + j`` of centre ``g`` with ``g_f = 1`` and the other two coordinates, in
  increasing axis order, ``(2 i + 1 - n) / n`` and ``(2 j + 1 - n) / n``, half-side ``h = 1 / n``; the
  coarse cells listed in ``refine`` (distinct) are cut into ``s x s`` cells (``1 <= s <= 16``,
  fine indices ``i s + a, j s + b``, ``k = n s`` in place of ``n``). ``cells`` gives, for the coarse
  cells not refined in increasing ``t`` and then for the sub-cells of each refined cell (in the order
  of ``refine``, ``a`` then ``b``), an index into ``subsets`` (6 distinct cable indices each, 1 to 64
  of them). Every ``x_c != 0`` has ``x_c`` or ``-x_c`` on the ray of a point ``z`` of a cell, and
  ``|z - g| <= h sqrt 2`` gives ``|x_c| <= g . x_c / sqrt(|g|^2 - 2 h^2)``; ``P(p)`` is symmetric and
  lies in the parallelotope of the cell's subset ``S``, so ``max over P(p) of g . x_c <= ||sum_c g_c
  (row c of K_S(p)^-1)||_1``. The verifier proves, for every cell, ``K_S`` regular on the box and
  that bound divided by ``sqrt(|g|^2 - 2 h^2)`` ``<= sigma_d`` over the box (the enclosures and
  signed sums of the ``inf`` leaf; the centres are exact rationals, enclosed in arb).
* outer ``{"witness": [v_0, ..., v_5]}`` (hex): a constant point with ``g(v) > sigma_d |K(p) v|_inf``
  proven for every ``p`` of the box (``K_i(p) v = n_i(p) . (v_pos + v_rot x r_i)``, affine in ``p``
  with each coordinate once: its exact range; unit legs: divided by ``|n_i|``, natural form
  intersected with the mean-value form); ``v / |K(p) v|_inf`` is in ``P(p)``, so ``sigma(p) > sigma_d``.
* outer ``{"vertex": {"rows": S, "signs": s}}`` (6 distinct cable indices, 6 signs 1 or -1): with
  ``v(p) = K_S(p)^-1 s`` (``K_S`` proven regular on the box; ``v`` enclosed by the enclosures of the
  inner leaf, the sign vector applied before the magnitudes), ``mig g(v) > sigma_d max(1, mag
  |K_w v|)`` over the box for the other rows ``w``; ``v / max(1, |K_w v|_inf)`` is in ``P(p)``.

Everything in arb at :data:`SENS_PREC` bits, the angles as ``angles_deg * pi / 180`` in arb; the
claims are about the binary angles written (``meta.angles_deg_decimal`` keeps the typed values).
Writing as in version 1 (float heuristics pick the subsets, cells and witnesses, every leaf
re-checked in arb, up to 4 bisections, ``meta.left_out``). Not expressible (the writer refuses):
an orientation box, the controllable workspace.
"""
from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass

import sympy

from .errors import InputError

FORMAT = "intervalcdpr-certificate"
VERSION = 1
_ALLOWED = {"sqrt", "sin", "cos", "tan", "exp", "log", "atan", "asin", "acos", "pi"}


class CertificateError(InputError):
    """A certificate file is malformed (names the field)."""


def _exact(expr: sympy.Expr) -> sympy.Expr:
    # a sympy Float is its exact binary value; write it as that rational
    return expr.replace(lambda e: e.is_Float, lambda e: sympy.Rational(e))


def root_problem(equations, symbols, boxes, meta: dict | None = None, exist=None) -> dict:
    """One problem of a certificate: ``boxes`` (pairs ``(lo, hi)``), each claimed to hold exactly one zero.

    ``exist`` (optional, one pair per box, each inside its box): tight boxes each claimed to hold
    that zero, so that the certificate also locates the zero, not only isolates it.
    """
    roots = []
    for k, (lo, hi) in enumerate(boxes):
        r = {"unique": {"lo": [float(v).hex() for v in lo], "hi": [float(v).hex() for v in hi]}}
        if exist is not None:
            elo, ehi = exist[k]
            r["exist"] = {"lo": [float(v).hex() for v in elo], "hi": [float(v).hex() for v in ehi]}
        roots.append(r)
    return {
        "variables": [str(s) for s in symbols],
        "equations": [str(_exact(sympy.sympify(e))) for e in equations],
        "roots": roots,
        "meta": meta or {},
    }


def root_certificate(problems: list[dict], meta: dict | None = None) -> dict:
    """A certificate made of :func:`root_problem` entries."""
    return {"format": FORMAT, "version": VERSION, "kind": "roots", "problems": problems, "meta": meta or {}}


def _parse_equation(text: str, names: dict, where: str) -> sympy.Expr:
    if not isinstance(text, str) or not re.fullmatch(r"[A-Za-z0-9_+\-*/(). ]+", text):
        raise CertificateError(f"{where}: not an expression in the allowed syntax")
    words = set(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", text))
    unknown = words - set(names) - _ALLOWED
    if unknown:
        raise CertificateError(f"{where}: unknown name {sorted(unknown)[0]!r}")
    local = dict(names)
    local.update({n: getattr(sympy, n) for n in _ALLOWED})
    try:
        return sympy.parse_expr(text, local_dict=local, global_dict={"Integer": sympy.Integer,
                                                                      "Rational": sympy.Rational,
                                                                      "Float": sympy.Float,
                                                                      "Symbol": sympy.Symbol})
    except Exception as exc:  # sympy raises many kinds
        raise CertificateError(f"{where}: cannot parse ({exc.__class__.__name__})") from exc


def _hexes(values, where: str) -> list[float]:
    try:
        return [float.fromhex(v) if isinstance(v, str) else float(v) for v in values]
    except (TypeError, ValueError) as exc:
        raise CertificateError(f"{where}: expected hexadecimal floats") from exc


@dataclass
class Verification:
    ok: bool
    lines: list[str]


@dataclass
class _ProblemCheck:
    ok: bool
    lines: list[str]
    total: int
    proven: int


def verify(data: dict) -> Verification:
    """Re-prove every claim of a certificate in arb; ``ok`` only if all hold."""
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise CertificateError("format: not an intervalcdpr certificate")
    if data.get("version") != VERSION:
        raise CertificateError(f"version: {data.get('version')!r} is not supported (this verifier reads {VERSION})")
    kind = data.get("kind")
    if kind == WFW_KIND:
        return _verify_wfw(data)
    if kind == SENS_KIND:
        return _verify_sens(data)
    if kind != "roots":
        raise CertificateError(f"kind: {kind!r} is not supported (roots, {WFW_KIND}, {SENS_KIND})")
    problems = data.get("problems")
    if not isinstance(problems, list):
        raise CertificateError("problems: expected a list")
    lines, ok, total, proven = [], True, 0, 0
    for p, prob in enumerate(problems):
        v = _verify_problem(prob, f"problems[{p}]")
        label = prob.get("meta", {}).get("label", f"problem {p + 1}") if isinstance(prob.get("meta"), dict) else f"problem {p + 1}"
        lines.extend(f"{label}: {line}" for line in v.lines)
        ok &= v.ok
        total += v.total
        proven += v.proven
    lines.append(f"{proven} of {total} claims proven; {'all hold' if ok else 'NOT all hold'}")
    return Verification(ok, lines)


def _root_box(root, key: str, n: int, where: str) -> tuple[list[float], list[float]]:
    """The box ``root[key]`` (``lo``, ``hi``: ``n`` hexadecimal floats each)."""
    try:
        lo = _hexes(root[key]["lo"], f"{where}.{key}.lo")
        hi = _hexes(root[key]["hi"], f"{where}.{key}.hi")
    except (KeyError, TypeError) as exc:
        raise CertificateError(f"{where}: expected {key}.lo and {key}.hi") from exc
    if len(lo) != n or len(hi) != n:
        raise CertificateError(f"{where}.{key}: box has the wrong number of coordinates")
    return lo, hi


def _verify_problem(data: dict, where: str):
    from .rigorous import ArbSystem

    if not isinstance(data, dict):
        raise CertificateError(f"{where}: expected a table")
    var_names = data.get("variables")
    if not isinstance(var_names, list) or not all(isinstance(v, str) and v.isidentifier() for v in var_names):
        raise CertificateError(f"{where}.variables: expected a list of names")
    syms = {n: sympy.Symbol(n) for n in var_names}
    eq_texts = data.get("equations")
    if not isinstance(eq_texts, list) or len(eq_texts) != len(var_names):
        raise CertificateError(f"{where}.equations: expected one equation per variable")
    eqs = [_parse_equation(t, syms, f"{where}.equations[{i}]") for i, t in enumerate(eq_texts)]
    arb = ArbSystem(eqs, [syms[n] for n in var_names])
    roots = data.get("roots")
    if not isinstance(roots, list):
        raise CertificateError(f"{where}.roots: expected a list")
    import numpy as np

    lines, ok = [], True
    boxes, kboxes = [], []
    for k, r in enumerate(roots):
        lo, hi = _root_box(r, "unique", len(var_names), f"{where}.roots[{k}]")
        proof = arb.krawczyk_check(np.array(lo), np.array(hi))
        proven = bool(proof.proven)
        status = "proven: exactly one zero in the box" if proven else f"NOT proven ({proof.reason})"
        if proven and "exist" in r:
            # the zero is also located: a Krawczyk proof on the tight box inside the isolating one
            elo, ehi = _root_box(r, "exist", len(var_names), f"{where}.roots[{k}]")
            width = max(b - a for a, b in zip(elo, ehi))
            if not all(a <= c <= d <= b for a, c, d, b in zip(lo, elo, ehi, hi)):
                proven, status = False, "NOT proven (the exist box is not inside the unique box)"
            else:
                eproof = arb.krawczyk_check(np.array(elo), np.array(ehi))
                if eproof.proven:
                    status += f", located in a box of width {width:.1e}"
                else:
                    proven, status = False, f"NOT proven: no zero proven in the exist box ({eproof.reason})"
        ok &= proven
        boxes.append((np.array(lo), np.array(hi)))
        kboxes.append((np.asarray(proof.k_lo), np.asarray(proof.k_hi)))
        lines.append(f"root {k + 1}: {status}")
    # distinct claims: where two boxes overlap, the zero of one (inside its
    # Krawczyk image K) must be proven outside the other box
    for i in range(len(boxes)):
        for j in range(i):
            (ai, bi), (aj, bj) = boxes[i], boxes[j]
            if np.all((ai <= bj) & (aj <= bi)):
                (ki_lo, ki_hi), (kj_lo, kj_hi) = kboxes[i], kboxes[j]
                apart = np.any((ki_hi < aj) | (ki_lo > bj)) or np.any((kj_hi < ai) | (kj_lo > bi))
                if not apart:
                    ok = False
                    lines.append(f"roots {j + 1} and {i + 1}: not proven distinct (overlapping boxes)")
    proven = sum(1 for line in lines if ": proven" in line)
    return _ProblemCheck(ok, lines, len(roots), proven)


def verify_file(path: str) -> Verification:
    try:
        with open(path) as fh:
            data = json.load(fh)
    except (OSError, UnicodeDecodeError) as exc:
        raise CertificateError(f"certificate {path}: cannot read it ({exc.__class__.__name__})") from exc
    except json.JSONDecodeError as exc:
        raise CertificateError(f"certificate {path}: malformed JSON ({exc.msg})") from exc
    return verify(data)


# ============================================================================
# kind "wfw-paving": certified wrench-feasible workspace pavings
# ============================================================================

WFW_KIND = "wfw-paving"
#: the newest wfw-paving version (2: orientation boxes); version 1 files are still read, and
#: constant-orientation certificates are still written as version 1
WFW_KIND_VERSION = 2
#: arb working precision (bits) of the wfw-paving checks
WFW_PREC = 128
_MAX_TREE_DEPTH = 60
_MAX_FAILURE_LINES = 20


class _PavingModel:
    """What the paving kinds share: a claim about a box is proven by a leaf proof or by a split
    into two boxes whose claims are proven. Subclasses set ``d`` (box dimension) and ``PREC`` (arb
    bits) and define ``inner_leaf(X, proof, where, lo, hi)`` / ``outer_leaf(...)`` on the list
    ``X`` of arb balls containing the closed box."""

    d: int
    PREC: int

    def __init__(self, data: dict):
        from .rigorous import working_precision

        with working_precision(self.PREC):
            self._init(data)

    def check(self, claim: str, lo: list, hi: list, proof, where: str, depth: int = 0) -> str:
        """Check one claim on the box ``[lo, hi]`` (floats) recursively; '' if proven, else why not."""
        from flint import arb

        from .rigorous import working_precision

        if depth > _MAX_TREE_DEPTH:
            raise CertificateError(f"{where}: proof tree deeper than {_MAX_TREE_DEPTH}")
        if not isinstance(proof, dict):
            raise CertificateError(f"{where}: expected a table")
        if "split" in proof:
            k = _index(proof["split"], self.d, f"{where}.split")
            at = _hex_vector([_req(proof, "at", where)], 1, f"{where}.at")[0]
            parts = _req(proof, "parts", where)
            if not isinstance(parts, list) or len(parts) != 2:
                raise CertificateError(f"{where}.parts: expected two proofs")
            if not lo[k] < at < hi[k]:
                return f"split point {at!r} not inside the box along coordinate {k}"
            left_hi = list(hi)
            left_hi[k] = at
            right_lo = list(lo)
            right_lo[k] = at
            return (self.check(claim, lo, left_hi, parts[0], f"{where}.parts[0]", depth + 1)
                    or self.check(claim, right_lo, hi, parts[1], f"{where}.parts[1]", depth + 1))
        with working_precision(self.PREC):
            X = [arb(a).union(arb(b)) for a, b in zip(lo, hi)]
            leaf = self.inner_leaf if claim == "inner" else self.outer_leaf
            return leaf(X, proof, where, lo, hi)


def _verify_boxes(model: _PavingModel, data: dict, what: dict, header: str) -> Verification:
    """Check every claim box of a paving certificate; the report lines and ``ok``."""
    import numpy as np

    boxes = _req(data, "boxes", "")
    if not isinstance(boxes, list):
        raise CertificateError("boxes: expected a list")
    d = model.d
    fails = []
    total = {"inner": 0, "outer": 0}
    proven = {"inner": 0, "outer": 0}
    vol = {"inner": 0, "outer": 0}
    los, his = [], []
    for i, box in enumerate(boxes):
        where = f"boxes[{i}]"
        claim = _req(box, "claim", where)
        if claim not in ("inner", "outer"):
            raise CertificateError(f"{where}.claim: expected 'inner' or 'outer'")
        lo = _hex_vector(_req(box, "lo", where), d, f"{where}.lo")
        hi = _hex_vector(_req(box, "hi", where), d, f"{where}.hi")
        if any(a > b for a, b in zip(lo, hi)):
            raise CertificateError(f"{where}: empty box (lo > hi)")
        total[claim] += 1
        why = model.check(claim, lo, hi, _req(box, "proof", where), f"{where}.proof")
        if why:
            fails.append(f"{claim} box {i}: NOT proven ({why})")
        else:
            proven[claim] += 1
            vol[claim] += _box_volume(lo, hi)
        los.append(lo)
        his.append(hi)
    ok = not fails
    measure, unit = ("area", "m^2") if d == 2 else ("volume", "m^3")
    lines = [header]
    for k in ("inner", "outer"):
        lines.append(f"  {k}: {proven[k]} of {total[k]} boxes proven ({what[k]}); "
                     f"proven {measure} {float(vol[k]):.6g} {unit}")
    lines.extend("  " + f for f in fails[:_MAX_FAILURE_LINES])
    if len(fails) > _MAX_FAILURE_LINES:
        lines.append(f"  ... and {len(fails) - _MAX_FAILURE_LINES} more boxes not proven")
    pair = _overlapping_pair(np.array(los, float).reshape(-1, d), np.array(his, float).reshape(-1, d))
    if pair is not None:
        ok = False
        lines.append(f"  boxes {min(pair)} and {max(pair)} overlap: the {measure}s are not proven "
                     f"(claim boxes must have disjoint interiors)")
    n_total, n_proven = sum(total.values()), sum(proven.values())
    lines.append(f"{n_proven} of {n_total} claims proven; {'all hold' if ok else 'NOT all hold'}")
    return Verification(ok, lines)


def _write_boxes(cert: dict, model: _PavingModel, paving, makers: dict, max_depth: int) -> dict:
    """Append the proven INNER/OUTER boxes of ``paving`` to ``cert["boxes"]`` (leaves from
    ``makers[claim]``, re-checked in arb, split up to ``max_depth`` times); boxes left unproven are
    counted in ``cert["meta"]["left_out"]``. Returns ``{claim: [written, of]}``."""
    import numpy as np

    report = {}
    for claim, lo, hi in (("inner", paving.inner_lo, paving.inner_hi), ("outer", paving.outer_lo, paving.outer_hi)):
        lo, hi = np.asarray(lo, float).reshape(-1, model.d), np.asarray(hi, float).reshape(-1, model.d)
        proofs = _proofs_with_splits(model, claim, lo, hi, makers[claim], max_depth) if len(lo) else []
        kept = 0
        for i, pr in enumerate(proofs):
            if pr is None:
                continue
            kept += 1
            cert["boxes"].append({"claim": claim, "lo": [float(v).hex() for v in lo[i]],
                                  "hi": [float(v).hex() for v in hi[i]], "proof": pr})
        report[claim] = [kept, len(lo)]
    cert["meta"]["left_out"] = {k: v[1] - v[0] for k, v in report.items()}
    return report


def _req(data, key: str, where: str):
    if not isinstance(data, dict):
        raise CertificateError(f"{where}: expected a table")
    if key not in data:
        raise CertificateError(f"{where}.{key}: missing")
    return data[key]


def _hex_vector(values, n: int, where: str) -> list[float]:
    """Exactly ``n`` finite floats written with ``float.hex`` (strings only: decimals are not exact)."""
    if not isinstance(values, list) or len(values) != n:
        raise CertificateError(f"{where}: expected a list of {n} hexadecimal floats")
    out = []
    for v in values:
        if not isinstance(v, str):
            raise CertificateError(f"{where}: expected hexadecimal floats (strings from float.hex)")
        try:
            f = float.fromhex(v)
        except ValueError as exc:
            raise CertificateError(f"{where}: expected hexadecimal floats, got {v!r}") from exc
        if not math.isfinite(f):
            raise CertificateError(f"{where}: values must be finite")
        out.append(f)
    return out


def _index(value, n: int, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < n:
        raise CertificateError(f"{where}: expected an integer in [0, {n - 1}]")
    return value


def _arb_constants(items: list[tuple[str, str]]) -> list:
    """arb balls of exact constant expressions ``(text, where)`` (proof tier evaluator)."""
    from flint import arb

    from .rigorous import _F_STRICT, _Program

    exprs = []
    for text, where in items:
        e = _parse_equation(text, {}, where)
        if e.free_symbols or not e.is_number:
            raise CertificateError(f"{where}: expected a constant expression")
        exprs.append(e)
    if not exprs:
        return []
    try:
        vals = _Program(exprs, [sympy.Symbol("_unused")], _F_STRICT)([arb(0)])
    except (ArithmeticError, ValueError) as exc:
        raise CertificateError(f"{items[0][1]}: cannot evaluate the robot data ({exc.__class__.__name__})") from exc
    for v, (text, where) in zip(vals, items):
        if not v.is_finite():
            raise CertificateError(f"{where}: {text!r} is not a finite real number")
    return vals


class _WfwModel(_PavingModel):
    """The robot, tensions and wrench set of a wfw-paving certificate, in arb (no float tier)."""

    PREC = WFW_PREC

    def _init(self, data: dict):
        from flint import arb

        rb = _req(data, "robot", "robot")
        dof = _req(rb, "dof", "robot")
        if dof not in (3, 6):
            raise CertificateError("robot.dof: expected 3 (planar) or 6 (spatial)")
        self.name = str(rb.get("name", "robot"))
        self.dof, self.d, self.n = dof, (2 if dof == 3 else 3), (3 if dof == 3 else 6)
        d, n = self.d, self.n
        self.a, b = _read_anchors(rb, d, n)
        self.m = m = len(b)
        self.b = b
        self._orientation(_req(data, "orientation", "orientation"))
        ten = _req(data, "tension", "tension")
        tmin = _hex_vector(_req(ten, "min", "tension"), m, "tension.min")
        tmax = _hex_vector(_req(ten, "max", "tension"), m, "tension.max")
        if any(lo > hi for lo, hi in zip(tmin, tmax)):
            raise CertificateError("tension: some tension.min exceeds tension.max")
        self.tmin_f, self.tmax_f = tmin, tmax
        self.tmin, self.tmax = [arb(v) for v in tmin], [arb(v) for v in tmax]
        wr = _req(data, "wrench", "wrench")
        verts = _req(wr, "vertices", "wrench")
        if not isinstance(verts, list) or not verts:
            raise CertificateError("wrench.vertices: expected a non-empty list of external wrenches")
        W = [_hex_vector(v, n, f"wrench.vertices[{p}]") for p, v in enumerate(verts)]
        self.P = len(W)
        self.wrench_vertices = W
        # the cables must produce t_p = -w_p
        self.targets = [[-arb(v) for v in w] for w in W]

    def _orientation(self, orient: dict) -> None:
        """A constant rotation: ``angles_deg`` (planar [phi]; spatial [rx, ry, rz], R = Rz Ry Rx)."""
        from flint import arb

        ang = _hex_vector(_req(orient, "angles_deg", "orientation"), 1 if self.dof == 3 else 3,
                          "orientation.angles_deg")
        self.r = self.rotated([arb(v) for v in ang])

    def rotated(self, angles_deg: list) -> list:
        """``r_j = R b_j`` for every cable, R the rotation of the angles (arb balls, degrees): for a
        ball of angles, an enclosure of ``r_j`` over every rotation of the ball."""
        from flint import arb

        R, zero = _arb_rotation(angles_deg), arb(0)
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
        from flint import arb

        tot = arb(0)
        for k in range(self.d):
            t = (self.a[j][k] - self.r[j][k]) - X[k]
            tot += _sqr(t)
        return tot.sqrt()

    # -- the two leaf proofs ----------------------------------------------------
    def inner_leaf(self, X: list, proof: dict, where: str, lo=None, hi=None) -> str:
        """'' if proven, else the reason. See the module docstring (INNER leaf)."""
        from flint import arb, arb_mat

        n, m, d, P = self.n, self.m, self.d, self.P
        basis = _req(proof, "basis", where)
        if (not isinstance(basis, list) or len(basis) != n
                or len({_index(j, m, f"{where}.basis") for j in basis}) != n):
            raise CertificateError(f"{where}.basis: expected {n} distinct cable indices")
        S = list(basis)
        F = [j for j in range(m) if j not in S]
        free = _req(proof, "free", where)
        if not isinstance(free, list) or len(free) != P:
            raise CertificateError(f"{where}.free: expected one list per wrench vertex ({P})")
        sigF = [_hex_vector(row, len(F), f"{where}.free[{p}]") for p, row in enumerate(free)]
        Ls = [self.length(j, X) for j in range(m)]
        for j, L in enumerate(Ls):
            if not L > 0:
                return f"cable {j + 1}: length not proven positive on the box"
        mpt = [x.mid() for x in X]
        delta = [x - c for x, c in zip(X, mpt)]
        lam_m = [self.lam(j, mpt) for j in range(m)]
        lam_X = {j: self.lam(j, X) for j in S}
        A_m = arb_mat(n, n)
        A_X = arb_mat(n, n)
        for c, j in enumerate(S):
            for i in range(n):
                A_m[i, c] = lam_m[j][i]
                A_X[i, c] = lam_X[j][i]
        B = arb_mat(n, P)
        for p in range(P):
            for i in range(n):
                B[i, p] = self.targets[p][i] - sum((lam_m[j][i] * arb(sigF[p][c]) for c, j in enumerate(F)), arb(0))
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
        try:
            M = A_X.solve(G, algorithm="precond")          # (n, d P): encloses A(x)^-1 G_p over the box
        except ZeroDivisionError:
            return "basis matrix not proven regular on the box"
        Lm = [self.length(j, mpt) for j in S]
        # dL_j/dx = -l_j / L_j (force part of the column over L)
        dL = {j: [-lam_X[j][k] / Ls[j] for k in range(d)] for j in S}
        for p in range(P):
            for c, j in enumerate(S):
                Mrow = [M[c, d * p + k] for k in range(d)]
                sig_X = sigS[c, p] + sum((Mrow[k] * delta[k] for k in range(d)), arb(0))
                # natural form and mean-value form of tau_j = sigma_j L_j, intersected
                tau = sig_X * Ls[j]
                mv = sigS[c, p] * Lm[c] + sum(((Lm[c] * Mrow[k] + sig_X * dL[j][k]) * delta[k]
                                               for k in range(d)), arb(0))
                if tau.overlaps(mv):
                    tau = tau.intersection(mv)
                if not (tau >= self.tmin[j] and tau <= self.tmax[j]):
                    return f"vertex {p + 1}: tension of cable {j + 1} not proven within its bounds"
            for c, j in enumerate(F):
                tau = arb(sigF[p][c]) * Ls[j]
                if not (tau >= self.tmin[j] and tau <= self.tmax[j]):
                    return f"vertex {p + 1}: tension of cable {j + 1} not proven within its bounds"
        return ""

    def _dlam(self, j: int) -> list:
        """``d lam_j / dx`` (constant, n x d): force rows ``-I``, moment rows ``-(r_j x e_k)``."""
        from flint import arb

        d, r = self.d, self.r[j]
        z = arb(0)
        rows = [[arb(-1) if k == i else z for k in range(d)] for i in range(d)]
        if d == 2:
            return rows + [[r[1], -r[0]]]
        # -(r x e_1) = (0, -r_z, r_y), -(r x e_2) = (r_z, 0, -r_x), -(r x e_3) = (-r_y, r_x, 0)
        return rows + [[z, r[2], -r[1]], [-r[2], z, r[0]], [r[1], -r[0], z]]

    def outer_leaf(self, X: list, proof: dict, where: str, lo=None, hi=None) -> str:
        from flint import arb

        n, m, d = self.n, self.m, self.d
        p = _index(_req(proof, "vertex", where), self.P, f"{where}.vertex")
        c0 = [arb(v) for v in _hex_vector(_req(proof, "normal", where), n, f"{where}.normal")]
        if "slope" in proof:
            sl = proof["slope"]
            if not isinstance(sl, list) or len(sl) != n:
                raise CertificateError(f"{where}.slope: expected {n} rows of {d} hexadecimal floats")
            C1 = [[arb(v) for v in _hex_vector(row, d, f"{where}.slope[{i}]")] for i, row in enumerate(sl)]
            cen = _hex_vector(_req(proof, "center", where), d, f"{where}.center")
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
        dd = [[(_sqr(delta[k]) if k == l else delta[k] * delta[l]) for l in range(d)] for k in range(d)]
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
            # max over tau in [tmin, tmax] of g tau is convex in g: its max over the ball is at an end
            fp = [e * self.tmax[j] if e >= 0 else e * self.tmin[j] for e in (g.lower(), g.upper())]
            h += fp[0].union(fp[1])
        if not target > h:
            return f"vertex {p + 1}: separating hyperplane not proven (c.t <= max c.W(x) tau)"
        return ""


class _WfwProductModel(_PavingModel):
    """Claims about product boxes ``[positions] x [angles]`` (``d + k`` coordinates, angles in
    degrees) of a wfw-paving over an orientation box: the leaves of :class:`_WfwModel`, with every
    ``r_j`` enclosed over the angles of the box, so that a leaf holds for every pose of the box."""

    PREC = WFW_PREC

    def __init__(self, base: "_WfwOrientationModel"):
        self.base, self.dpos, self.d = base, base.d, base.d + base.k

    def _view(self, X: list) -> "_WfwModel":
        import copy

        view = copy.copy(self.base)
        view.r = self.base.rotated(X[self.dpos:])
        return view

    def inner_leaf(self, X: list, proof: dict, where: str, lo=None, hi=None) -> str:
        dp = self.dpos
        return _WfwModel.inner_leaf(self._view(X), X[:dp], proof, where, lo[:dp], hi[:dp])

    def outer_leaf(self, X: list, proof: dict, where: str, lo=None, hi=None) -> str:
        dp = self.dpos
        return _WfwModel.outer_leaf(self._view(X), X[:dp], proof, where, lo[:dp], hi[:dp])


class _WfwOrientationModel(_WfwModel):
    """A wfw-paving (``kind_version`` 2) over an orientation box ``orientation.box_deg`` with
    ``orientation.mode`` total or maximal (module docstring). Claim boxes are position boxes; the
    universal claim (total: inner, maximal: outer) is proven on ``[box] x [orientation box]`` by a
    proof tree of :class:`_WfwProductModel`; the existential one by position splits whose leaves
    name an orientation piece inside the box and prove the claim on ``[box] x [piece]``."""

    def _orientation(self, orient: dict) -> None:
        k = 1 if self.dof == 3 else 3
        box = _req(orient, "box_deg", "orientation")
        if not isinstance(box, list) or len(box) != k:
            raise CertificateError(f"orientation.box_deg: expected {k} angle interval(s) [lo, hi] (degrees)")
        rows = [_hex_vector(row, 2, f"orientation.box_deg[{i}]") for i, row in enumerate(box)]
        if any(a > b for a, b in rows):
            raise CertificateError("orientation.box_deg: empty angle interval (lo > hi)")
        mode = _req(orient, "mode", "orientation")
        if mode not in ("total", "maximal"):
            raise CertificateError("orientation.mode: expected 'total' or 'maximal'")
        self.k, self.mode = k, mode
        self.olo, self.ohi = [a for a, _ in rows], [b for _, b in rows]
        self.r = None
        #: the claim that holds for every orientation of the box (the other: for some orientation)
        self.universal = "inner" if mode == "total" else "outer"
        self.product = _WfwProductModel(self)

    def check(self, claim: str, lo: list, hi: list, proof, where: str, depth: int = 0) -> str:
        if claim == self.universal:
            return self.product.check(claim, list(lo) + self.olo, list(hi) + self.ohi, proof, where, depth)
        return super().check(claim, lo, hi, proof, where, depth)

    def _witness(self, claim: str, proof: dict, where: str, lo: list, hi: list) -> str:
        piece = _req(proof, "orientation", where)
        plo = _hex_vector(_req(piece, "lo", f"{where}.orientation"), self.k, f"{where}.orientation.lo")
        phi = _hex_vector(_req(piece, "hi", f"{where}.orientation"), self.k, f"{where}.orientation.hi")
        if not all(a <= c <= e <= b for a, c, e, b in zip(self.olo, plo, phi, self.ohi)):
            return "the orientation piece is not inside the orientation box"
        return self.product.check(claim, list(lo) + plo, list(hi) + phi, _req(proof, "proof", where),
                                  f"{where}.proof")

    def inner_leaf(self, X: list, proof: dict, where: str, lo=None, hi=None) -> str:
        return self._witness("inner", proof, where, lo, hi)

    def outer_leaf(self, X: list, proof: dict, where: str, lo=None, hi=None) -> str:
        return self._witness("outer", proof, where, lo, hi)


def _read_anchors(rb: dict, d: int, at_least: int, noun: str = "cable") -> tuple[list, list]:
    """The base and platform anchors ``a_j``, ``b_j`` (lists of ``d`` arb balls) of ``robot``:
    exact constant expressions, one row of each per cable, at least ``at_least`` cables."""
    base, plat = _req(rb, "base", "robot"), _req(rb, "platform", "robot")
    if not isinstance(base, list) or not isinstance(plat, list) or len(base) != len(plat) or len(base) < at_least:
        raise CertificateError(f"robot.base, robot.platform: expected one anchor per {noun} (at least {at_least})")
    m = len(base)
    items = []
    for key, rows in (("base", base), ("platform", plat)):
        for j, row in enumerate(rows):
            if not isinstance(row, list) or len(row) != d or not all(isinstance(t, str) for t in row):
                raise CertificateError(f"robot.{key}[{j}]: expected {d} expressions (strings)")
            items.extend((t, f"robot.{key}[{j}][{k}]") for k, t in enumerate(row))
    vals = _arb_constants(items)
    return [vals[j * d:(j + 1) * d] for j in range(m)], [vals[(m + j) * d:(m + j + 1) * d] for j in range(m)]


def _sqr(t):
    """Enclosure of ``{v^2 : v in t}`` (``[0, |t|^2]`` when ``t`` may contain 0)."""
    from flint import arb

    lo, hi = t.abs_lower(), t.abs_upper()
    return (lo * lo).union(hi * hi) if not t.contains(0) else arb(0).union(hi * hi)


def _box_volume(lo, hi):
    from fractions import Fraction

    v = Fraction(1)
    for a, b in zip(lo, hi):
        v *= Fraction(b) - Fraction(a)
    return v


def _overlapping_pair(lo: "np.ndarray", hi: "np.ndarray"):
    """A pair of boxes whose interiors intersect, or None (sweep along the first coordinate)."""
    import numpy as np

    if len(lo) < 2:
        return None
    order = np.argsort(lo[:, 0], kind="stable")
    slo, shi = lo[order], hi[order]
    ends = np.searchsorted(slo[:, 0], shi[:, 0], side="left")
    for i in range(len(slo)):
        e = ends[i]
        if e <= i + 1:
            continue
        hit = np.all((slo[i + 1:e] < shi[i]) & (slo[i] < shi[i + 1:e]), axis=1)
        if hit.any():
            return int(order[i]), int(order[i + 1 + int(np.argmax(hit))])
    return None


def _check_kind_version(data: dict, kind: str, version) -> int:
    """The file's ``kind_version`` if it is ``version`` (an int, or a tuple of the versions read)."""
    versions = version if isinstance(version, tuple) else (version,)
    kv = data.get("kind_version")
    if isinstance(kv, bool) or kv not in versions:
        raise CertificateError(f"kind_version: {kv!r} is not supported (this verifier reads {kind} version "
                               f"{', '.join(map(str, versions))})")
    return kv


def _verify_wfw(data: dict) -> Verification:
    # version 1 files (constant orientation) are still read
    kv = _check_kind_version(data, WFW_KIND, (1, WFW_KIND_VERSION))
    orient = data.get("orientation")
    boxed = kv == 2 and isinstance(orient, dict) and "box_deg" in orient
    model = _WfwOrientationModel(data) if boxed else _WfwModel(data)
    header = (f"{WFW_KIND} of {model.name}: {model.m} cables, {model.P} wrench vertices, "
              f"tensions in [{min(model.tmin_f):g}, {max(model.tmax_f):g}]")
    what = {"inner": "every pose of the box is wrench-feasible", "outer": "no pose of the box is wrench-feasible"}
    if boxed:
        names = ("phi",) if model.k == 1 else ("rx", "ry", "rz")
        header += (f", {model.mode}-orientation workspace over "
                   + ", ".join(f"{t} in [{a:g}, {b:g}] deg" for t, a, b in zip(names, model.olo, model.ohi)))
        some, every = "at some orientation of the set", "at every orientation of the set"
        what = {"inner": f"every position of the box is wrench-feasible {every if model.mode == 'total' else some}",
                "outer": f"every position of the box is infeasible {some if model.mode == 'total' else every}"}
    return _verify_boxes(model, data, what, header)


# ----------------------------------------------------------------------------
# writing wfw-paving certificates (untrusted heuristics: floats, LPs; every
# leaf is then re-checked by the arb verifier above and split if it fails)
# ----------------------------------------------------------------------------

def _max_margin_tensions(W, T, tmin, tmax, chunk: int = 500):
    """Float tensions ``tau`` (B, m) with ``W_b tau = T_b`` maximizing ``min(tau - tmin, tmax - tau)``
    (HiGHS, one block LP per chunk; rows of NaN where the LP failed)."""
    import numpy as np
    import scipy.sparse as sp
    from scipy.optimize import linprog

    B, n, m = W.shape
    out = np.full((B, m), np.nan)

    def block(Wb, Tb):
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
        bub = np.concatenate([-np.tile(tmin, b), np.tile(tmax, b)])
        c = np.zeros(b * nv)
        c[np.arange(b) * nv + m] = -1.0
        bounds = np.zeros((b * nv, 2))
        bounds[:, 0], bounds[:, 1] = -np.inf, np.inf
        bounds[np.arange(b) * nv + m, 0] = -1e4 * (float(np.max(tmax)) + 1.0)
        res = linprog(c, A_ub=Aub, b_ub=bub, A_eq=Aeq, b_eq=Tb.ravel(), bounds=bounds, method="highs")
        return None if res.status != 0 else res.x.reshape(b, nv)[:, :m]

    for s0 in range(0, B, chunk):
        Wb, Tb = W[s0:s0 + chunk], T[s0:s0 + chunk]
        x = block(Wb, Tb)
        if x is None:
            for i in range(len(Wb)):
                xi = block(Wb[i:i + 1], Tb[i:i + 1])
                if xi is not None:
                    out[s0 + i] = xi[0]
        else:
            out[s0:s0 + len(Wb)] = x
    return out


class _WfwWriter:
    """Float leaves for position boxes at the constant ``rotation``; with ``angles = k > 0``, for
    product boxes (positions, then ``k`` angles in degrees) at the midpoint orientation of each box."""

    def __init__(self, robot, clf, rotation, angles: int = 0):
        import numpy as np

        self.robot, self.clf, self.rotation, self.k = robot, clf, rotation, angles
        self.n, self.m = clf.n, clf.m
        self.tmin, self.tmax = np.asarray(clf.tmin, float), np.asarray(clf.tmax, float)
        self.T = -np.asarray(clf.wrench_vertices, float)            # (P, n) targets
        import itertools

        self.bases = np.array(list(itertools.combinations(range(self.m), self.n)))
        self.facets = np.array(list(itertools.combinations(range(self.m), self.n - 1)))

    def _groups(self, z):
        """``(rotation, rows, positions)`` for each distinct orientation of the points ``z``."""
        import numpy as np

        if not self.k:
            return [(self.rotation, slice(None), z)]
        d = z.shape[1] - self.k
        rows = {}
        for i, ang in enumerate(z[:, d:].tolist()):
            rows.setdefault(tuple(ang), []).append(i)
        return [(key[0] if self.k == 1 else key, np.array(ix), z[ix, :d]) for key, ix in rows.items()]

    def _W(self, z):
        import numpy as np

        from certify.wfw import wrench_matrix

        out = np.empty((len(z), self.n, self.m))
        for rot, ix, x in self._groups(z):
            out[ix] = wrench_matrix(self.robot, x, rot)
        return out

    def _geometry(self, lo, hi):
        import numpy as np

        mid = lo + 0.5 * (hi - lo)
        W = self._W(mid)                                                # (N, n, m) unit columns
        a = self.robot.base_points()
        b = self.robot.platform_points()
        from certify.wfw import rotation_matrix

        L = np.empty((len(mid), self.m))
        for rot, ix, x in self._groups(mid):
            R = rotation_matrix(self.robot.dof, rot)
            L[ix] = np.linalg.norm(a[None] - x[:, None, :] - (b @ R.T)[None], axis=2)   # (N, m)
        return W, L

    def inner(self, lo, hi) -> list:
        import numpy as np

        N, P = len(lo), len(self.T)
        if N == 0:
            return []
        W, L = self._geometry(lo, hi)
        dets = np.abs(np.linalg.det(np.stack([W[:, :, S] for S in self.bases], axis=1)))   # (N, C)
        best = self.bases[np.argmax(dets, axis=1)]                                       # (N, n)
        tau = _max_margin_tensions(np.repeat(W, P, axis=0), np.tile(self.T, (N, 1)), self.tmin, self.tmax)
        tau = np.nan_to_num(tau.reshape(N, P, self.m))
        out = []
        for i in range(N):
            S = [int(j) for j in best[i]]
            F = [j for j in range(self.m) if j not in S]
            sig = tau[i][:, F] / L[i][F]
            out.append({"basis": S, "free": [[float(v).hex() for v in row] for row in sig]})
        return out

    def outer(self, lo, hi, slope: bool = True) -> list:
        """Separating-hyperplane leaves; ``slope=False`` writes the centre's normal as a constant."""
        import numpy as np

        N = len(lo)
        if N == 0:
            return []
        W, _ = self._geometry(lo, hi)
        WI = np.stack([W[:, :, I] for I in self.facets], axis=1)                        # (N, K, n, n-1)
        c = np.linalg.svd(np.swapaxes(WI, 2, 3))[2][..., -1, :]                          # (N, K, n) unit normals
        a = np.einsum("nki,nij->nkj", c, W)                                              # (N, K, m)
        hp = (np.maximum(a, 0) * self.tmax + np.minimum(a, 0) * self.tmin).sum(-1)
        hm = (np.minimum(a, 0) * self.tmax + np.maximum(a, 0) * self.tmin).sum(-1)
        cv = c @ self.T.T                                                                # (N, K, P)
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


def _proofs_with_splits(model, claim, lo, hi, makers, depth):
    """Leaf proofs for the boxes ``(N, d)``, re-checked in arb: each box takes the first of the
    ``makers``' leaves that holds; boxes where none holds are bisected (widest coordinate) up to
    ``depth`` times. ``None`` for boxes that could not be proven."""
    import numpy as np

    result: list = [None] * len(lo)
    bad = list(range(len(lo)))
    for make in makers:
        if not bad:
            return result
        proofs = make(lo[bad], hi[bad])
        still = []
        for i, pr in zip(bad, proofs):
            if model.check(claim, lo[i].tolist(), hi[i].tolist(), pr, "writer"):
                still.append(i)
            else:
                result[i] = pr
        bad = still
    if not bad:
        return result
    if depth == 0:
        for i in bad:
            result[i] = None
        return result
    blo, bhi = lo[bad], hi[bad]
    k = np.argmax(bhi - blo, axis=1)
    at = blo[np.arange(len(bad)), k] + 0.5 * (bhi - blo)[np.arange(len(bad)), k]
    can = (blo[np.arange(len(bad)), k] < at) & (at < bhi[np.arange(len(bad)), k])
    llo, lhi, rlo, rhi = blo.copy(), bhi.copy(), blo.copy(), bhi.copy()
    lhi[np.arange(len(bad)), k] = at
    rlo[np.arange(len(bad)), k] = at
    sub = _proofs_with_splits(model, claim, np.concatenate([llo, rlo]), np.concatenate([lhi, rhi]), makers,
                              depth - 1)
    nb = len(bad)
    for t, i in enumerate(bad):
        left, right = sub[t], sub[nb + t]
        if not can[t] or left is None or right is None:
            result[i] = None
        else:
            result[i] = {"split": int(k[t]), "at": float(at[t]).hex(), "parts": [left, right]}
    return result


def wfw_certificate(robot, classifier, paving, meta: dict | None = None, max_depth: int = 4) -> tuple[dict, dict]:
    """A ``wfw-paving`` certificate of the INNER and OUTER boxes of a paving.

    ``classifier``: the :class:`certify.wfw.WFWClassifier` that made a constant-orientation paving
    (its tensions, wrench vertices and fixed rotation are written: ``kind_version`` 1), or the
    :class:`certify.wfw.OrientationWFWClassifier` of a total / maximal-orientation paving (its
    orientation box and mode are written: ``kind_version`` 2); its anchors must be the robot's
    exact anchors. Every box's proof is re-checked in arb before it is written; a box whose proof
    fails is bisected up to ``max_depth`` times, and a box still not proven is left out.
    Returns ``(certificate, report)`` with ``report = {"inner": [written, of], "outer": [...]}``.
    """
    import numpy as np

    from certify.wfw import OrientationWFWClassifier, WFWClassifier

    boxed = type(classifier) is OrientationWFWClassifier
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
        kind_version, orient_clf = 1, classifier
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
                  "base": [[str(_exact(sympy.sympify(v))) for v in c.base] for c in robot.cables],
                  "platform": [[str(_exact(sympy.sympify(v))) for v in c.platform] for c in robot.cables]},
        "orientation": orientation,
        "tension": {"min": [float(v).hex() for v in classifier.tmin],
                    "max": [float(v).hex() for v in classifier.tmax]},
        "wrench": {"vertices": [[float(v).hex() for v in w] for w in np.asarray(classifier.wrench_vertices, float)],
                   "convention": "external wrenches; the cables balance them: W(x) tau + w = 0"},
        "boxes": [],
        "meta": dict(meta or {}),
    }
    if boxed:
        model = _WfwOrientationModel(cert)
        ow = _WfwOrientationWriter(robot, clf, model, max_depth)
        makers = {c: [ow.universal if c == model.universal else ow.existential] for c in ("inner", "outer")}
    else:
        model = _WfwModel(cert)
        writer = _WfwWriter(robot, classifier, rot)
        makers = {"inner": [writer.inner], "outer": [writer.outer, writer.outer_constant]}
    report = _write_boxes(cert, model, paving, makers, max_depth)
    return cert, report


class _WfwOrientationWriter:
    """Proofs of the position boxes of a total / maximal-orientation paving (untrusted float search,
    every leaf checked in arb on its product box ``[positions] x [piece]``). The orientation box is
    bisected as :class:`certify.wfw.OrientationWFWClassifier` does (midpoint of the relatively
    widest angle, down to its ``min_piece``), guided by the float verdicts of its piece classifiers;
    a piece whose leaf fails in arb is bisected further."""

    def __init__(self, robot, clf, model: "_WfwOrientationModel", depth: int):
        from intervalcdpr.paver import PavingVerdict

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
        import numpy as np

        t = np.tile(np.array(plo, float), (len(lo), 1)), np.tile(np.array(phi, float), (len(lo), 1))
        return _proofs_with_splits(self.product, claim, np.hstack([lo, t[0]]), np.hstack([hi, t[1]]),
                                   self.leaf_makers[claim], self.depth)

    def _split(self, plo, phi):
        """The halves of a piece (None if it is not to be split)."""
        j = self.clf._splittable(plo, phi)
        if j is None:
            return None
        m = 0.5 * (plo[j] + phi[j])
        if not plo[j] < m < phi[j]:
            return None
        return j, m, ((plo, phi[:j] + (m,) + phi[j + 1:]), (plo[:j] + (m,) + plo[j + 1:], phi))

    def _fallback(self, claim: str, lo, hi) -> list:
        """Well-formed proofs on the whole orientation box (they fail in arb: the box gets bisected)."""
        import numpy as np

        t = np.tile(np.array(self.olo), (len(lo), 1)), np.tile(np.array(self.ohi), (len(lo), 1))
        return self.leaf_makers[claim][0](np.hstack([lo, t[0]]), np.hstack([hi, t[1]]))

    def universal(self, lo, hi) -> list:
        """Proofs that the universal claim holds on ``[lo_i, hi_i] x [orientation box]``: a tree of
        orientation splits (the cover) over arb-checked product proofs."""
        import numpy as np

        claim, N = self.model.universal, len(lo)
        found, splits = {}, {}
        queue = {(self.olo, self.ohi): np.arange(N)}
        while queue:
            nxt = {}
            for (plo, phi), idx in queue.items():
                v = self.clf._piece_classifier(plo, phi).classify(lo[idx], hi[idx])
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
        import numpy as np

        claim, N = self.existential_claim, len(lo)
        out = [None] * N
        queue = {(self.olo, self.ohi): np.arange(N)}
        while queue:
            nxt = {}
            for (plo, phi), idx in queue.items():
                idx = np.array([i for i in idx if out[i] is None], int)
                if not len(idx):
                    continue
                v = self.clf._piece_classifier(plo, phi).classify(lo[idx], hi[idx])
                mid = tuple(a + 0.5 * (b - a) for a, b in zip(plo, phi))
                for qlo, qhi in ((plo, phi), (mid, mid)):
                    if qlo is mid:
                        # the piece's midpoint: where the piece is undecided or its proof failed in arb
                        rest = np.array([i for i, vi in zip(idx, v) if out[i] is None and vi != self.A], int)
                        if plo == phi or not len(rest):
                            continue
                        cand = rest[self.clf._piece_classifier(mid, mid).classify(lo[rest], hi[rest]) == self.E]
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


def written_line(path: str, report: dict, seconds: float) -> str:
    """The line the CLI prints after writing a paving certificate (``report`` from the writer)."""
    left = ", ".join(f"{v[1] - v[0]} {k}" for k, v in report.items() if v[0] < v[1])
    return (f"wrote {path}: {report['inner'][0]} inner and {report['outer'][0]} outer boxes, each "
            f"re-checked in arb ({seconds:.2f} s)" + (f"; left out (not re-proven): {left}" if left else "")
            + f"; check with: intervalcdpr verify {path}")


def write_certificate(path: str, cert: dict) -> None:
    """Write a certificate as JSON, atomically (temporary file, then rename)."""
    from .atomic import atomic_write_text

    atomic_write_text(path, json.dumps(cert, separators=(",", ":")))


# ============================================================================
# kind "sensitivity-paving": certified kinematic-sensitivity / FKS maps
# ============================================================================

SENS_KIND = "sensitivity-paving"
SENS_KIND_VERSION = 1
#: kind_version 2 adds spatial robots (dof 6); planar maps are still written as version 1
SENS_KIND_VERSION_SPATIAL = 2
#: arb working precision (bits) of the sensitivity-paving checks
SENS_PREC = 128
_SENS_INDICES = ("point", "rotation")
_SENS_NORMS = ("inf", "2")
_SENS_SIGNS = ((1, 1, 1), (1, 1, -1), (1, -1, 1), (1, -1, -1))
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
    from flint import arb

    if any(not v.is_finite() for v in values):
        return arb("nan")
    best = values[0]
    for v in values[1:]:
        if v > best:
            best = v
    return best


def _arb_solve(A, B):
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
    from flint import arb, arb_mat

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
    from flint import arb

    model.index = _req(sens, "index", "criterion.sensitivity")
    if model.index not in _SENS_INDICES:
        raise CertificateError(f"criterion.sensitivity.index: expected one of {_SENS_INDICES}")
    model.norm = _req(sens, "norm", "criterion.sensitivity")
    if model.norm not in _SENS_NORMS:
        raise CertificateError(f"criterion.sensitivity.norm: expected one of {_SENS_NORMS}")
    model.unit_legs = _req(sens, "unit_legs", "criterion.sensitivity")
    if not isinstance(model.unit_legs, bool):
        raise CertificateError("criterion.sensitivity.unit_legs: expected true or false")
    sd = _hex_vector([_req(sens, "sigma_d", "criterion.sensitivity")], 1, "criterion.sensitivity.sigma_d")[0]
    if not sd > 0:
        raise CertificateError("criterion.sensitivity.sigma_d: must be positive")
    model.sigma_d_f = sd
    model.sigma_d = arb(sd)


def _arb_rotation(angles_deg: list) -> list:
    """The rotation matrix (lists of arb balls) of angles in degrees (floats or arb balls): planar
    ``[phi]`` gives the 2 x 2 rotation, spatial ``[rx, ry, rz]`` gives ``R = Rz(rz) Ry(ry) Rx(rx)``;
    for balls of angles, an enclosure of every rotation of the balls."""
    from flint import arb

    cs = []
    for deg in angles_deg:
        t = arb(deg) * arb.pi() / 180
        cs.append((t.cos(), t.sin()))
    if len(cs) == 1:
        (c, s), = cs
        return [[c, -s], [s, c]]
    zero, one = arb(0), arb(1)
    (cx, sx), (cy, sy), (cz, sz) = cs
    Rx = [[one, zero, zero], [zero, cx, -sx], [zero, sx, cx]]
    Ry = [[cy, zero, sy], [zero, one, zero], [-sy, zero, cy]]
    Rz = [[cz, -sz, zero], [sz, cz, zero], [zero, zero, one]]

    def mul(P, Q):
        return [[sum((P[i][k] * Q[k][j] for k in range(3)), zero) for j in range(3)] for i in range(3)]
    return mul(Rz, mul(Ry, Rx))


class _SensModel(_PavingModel):
    """The robot, orientation and criterion of a sensitivity-paving certificate, in arb only.

    Every method that takes a box takes ``X``, a list of two arb balls containing the closed
    position box, and proves its statements for every position of ``X``.
    """

    PREC = SENS_PREC

    def _init(self, data: dict):
        from flint import arb

        rb = _req(data, "robot", "robot")
        if _req(rb, "dof", "robot") != 3:
            raise CertificateError("robot.dof: sensitivity-paving certificates are planar (dof 3)")
        self.name = str(rb.get("name", "robot"))
        self.d = 2
        a, b = _read_anchors(rb, 2, 3, "leg")
        self.m = m = len(b)
        orient = _req(data, "orientation", "orientation")
        self.phi_deg = _hex_vector([_req(orient, "phi_deg", "orientation")], 1, "orientation.phi_deg")[0]
        t = arb(self.phi_deg) * arb.pi() / 180
        c, s = t.cos(), t.sin()
        # r = R b, e = r - a (n = p + e), cm = r_y a_x - r_x a_y ((r x n) . k = r_x y - r_y x + cm)
        self.r = [[c * bj[0] - s * bj[1], s * bj[0] + c * bj[1]] for bj in b]
        self.e = [[self.r[j][k] - a[j][k] for k in range(2)] for j in range(m)]
        self.cm = [self.r[j][1] * a[j][0] - self.r[j][0] * a[j][1] for j in range(m)]
        crit = _req(data, "criterion", "criterion")
        ctl = _req(crit, "controllable", "criterion")
        if not isinstance(ctl, bool):
            raise CertificateError("criterion.controllable: expected true or false")
        if ctl and m != 4:
            raise CertificateError(f"criterion.controllable: the signed-minor test needs 4 legs (n + 1), not {m}")
        self.controllable = ctl
        sens = _req(crit, "sensitivity", "criterion")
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
        from flint import arb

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
            L = (_sqr(u[0]) + _sqr(u[1])).sqrt()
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
        from flint import arb_mat

        (K, D), (Km, _) = J, Jm
        n, ns = 3, len(signs)
        A = arb_mat([[K[i][j] for j in range(n)] for i in S])
        Am = arb_mat([[Km[i][j] for j in range(n)] for i in S])
        B = arb_mat([[signs[c][r] for c in range(ns)] for r in range(n)])
        V, Vm = _arb_solve(A, B), _arb_solve(Am, B)
        if V is None or Vm is None:
            return None
        Z = [_arb_solve(A, arb_mat([[D[i][k][j] for j in range(n)] for i in S]) * V) for k in range(2)]
        if Z[0] is None or Z[1] is None:
            return None
        Z = [-z for z in Z]
        C = Vm + Z[0] * delta[0] + Z[1] * delta[1]
        Vb = [[_meet(V[j, c], C[j, c]) for c in range(ns)] for j in range(n)]
        Zb = [[[Z[k][j, c] for c in range(ns)] for j in range(n)] for k in range(2)]
        return Vb, Zb, [[Vm[j, c] for c in range(ns)] for j in range(n)], V

    def row_product(self, w, c, J, Jm, vert, delta):
        """Enclosure of ``K_w(x) v_c(x)`` over the ball (natural form intersected with the centred form)."""
        from flint import arb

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
        import itertools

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
            vert = self.vertices(S, _SENS_SIGNS, J, Jm, delta)
            if vert is None:
                any_failed = True
                continue
            ups = []
            for c in range(len(_SENS_SIGNS)):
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
        from flint import arb

        keys = set(proof)
        if keys == {"uncontrollable"}:
            if not self.controllable:
                raise CertificateError(f"{where}.uncontrollable: only for criterion.controllable true")
            ij = proof["uncontrollable"]
            if not isinstance(ij, list) or len(ij) != 2:
                raise CertificateError(f"{where}.uncontrollable: expected two minor indices")
            i, j = (_index(v, 4, f"{where}.uncontrollable") for v in ij)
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
            v = [arb(t) for t in _hex_vector(proof["witness"], 3, f"{where}.witness")]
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
            rows = _req(vx, "rows", f"{where}.vertex")
            if (not isinstance(rows, list) or len(rows) != 3
                    or len({_index(j, self.m, f"{where}.vertex.rows") for j in rows}) != 3):
                raise CertificateError(f"{where}.vertex.rows: expected 3 distinct leg indices")
            sg = _req(vx, "signs", f"{where}.vertex")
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


def _verify_sens(data: dict) -> Verification:
    kv = _check_kind_version(data, SENS_KIND, (SENS_KIND_VERSION, SENS_KIND_VERSION_SPATIAL))
    rb = _req(data, "robot", "robot")
    if _req(rb, "dof", "robot") == 6:
        if kv < SENS_KIND_VERSION_SPATIAL:
            raise CertificateError(f"robot.dof: 6 (spatial) needs kind_version {SENS_KIND_VERSION_SPATIAL} "
                                   f"(version {kv} is planar only)")
        return _verify_sens_spatial(data)
    model = _SensModel(data)
    parts = []
    if model.sigma_d is not None:
        parts.append(f"{model.index} sensitivity (c = inf, f = {model.norm}, "
                     f"{'unit' if model.unit_legs else 'non-normalized'} legs) <= sigma_d = {model.sigma_d_f!r}")
    if model.controllable:
        parts.append("controllable (signed minors)")
    header = (f"{SENS_KIND} of {model.name}: {model.m} legs, phi = {model.phi_deg!r} deg; "
              f"criterion: {' and '.join(parts)}")
    return _verify_boxes(model, data, {"inner": "the criterion holds at every position of the box",
                                       "outer": "the criterion fails at every position of the box"}, header)


# ----------------------------------------------------------------------------
# writing sensitivity-paving certificates (untrusted float heuristics choose the
# witnesses; every leaf is then re-checked by the arb verifier above)
# ----------------------------------------------------------------------------

class _SensWriter:
    def __init__(self, kin, index, norm):
        import itertools

        import numpy as np

        self.kin, self.index, self.norm, self.m = kin, index, norm, kin.m
        self.subsets = list(itertools.combinations(range(self.m), 3))
        self.signs = np.array(list(itertools.product((1.0, -1.0), repeat=3)))

    def _g(self, V):
        import numpy as np

        if self.index == "rotation":
            return np.abs(V[..., 2])
        if self.norm == "inf":
            return np.abs(V[..., :2]).max(axis=-1)
        return np.hypot(V[..., 0], V[..., 1])

    def _candidates(self, K):
        """Float ``K_S^-1 s`` for every subset and sign vector: (N, nS, 8, 3) (non-finite -> 0)."""
        import numpy as np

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
        import numpy as np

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
        import numpy as np

        from intervalcdpr.interval import mag, mul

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
        import numpy as np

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
        import numpy as np

        N = len(lo)
        if N == 0:
            return []
        mid = lo + 0.5 * (hi - lo)
        A = np.swapaxes(self.kin.jacobian_float(mid), 1, 2)                         # (N, 3, 4)
        D = np.stack([(-1) ** k * np.linalg.det(np.delete(A, k, axis=2)) for k in range(4)], axis=1)
        return [{"uncontrollable": [int(np.argmax(D[i])), int(np.argmin(D[i]))]} for i in range(N)]


def sensitivity_certificate(robot, smap_or_classifier, paving=None, meta: dict | None = None,
                            max_depth: int = 4) -> tuple[dict, dict]:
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

    Returns ``(certificate, report)``, ``report = {"inner": [written, of], "outer": [written, of]}``.
    Raises ValueError for what the format cannot express: a spatial map (``SpatialKinematics``) over an
    orientation box, a classifier made for another robot than ``robot``, a missing
    paving. Spatial maps: index point / rotation, norm inf / 2, unit or non-normalized legs, 6 cables or
    more, at a fixed orientation (the float angles ``kin.orientation`` are written). Every planar option of
    :func:`certify.sensitivity.sensitivity_map` is supported: index point / rotation, norm inf / 2,
    unit or non-normalized legs, 3 legs or more (redundant), ``controllable`` (4 legs), and the
    controllable workspace alone (:class:`~certify.sensitivity.ControllableClassifier`).
    """
    import numpy as np

    from certify.sensitivity import ControllableClassifier, SensitivityClassifier

    clf = smap_or_classifier
    extra = {}
    if hasattr(clf, "paving") and hasattr(clf, "classifier"):
        paving = clf.paving if paving is None else paving
        lo, hi = clf.domain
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
        return _spatial_sensitivity_certificate(robot, clf, paving, extra, meta, max_depth)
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
                  "base": [[str(_exact(sympy.sympify(v))) for v in c.base] for c in robot.cables],
                  "platform": [[str(_exact(sympy.sympify(v))) for v in c.platform] for c in robot.cables]},
        "orientation": {"phi_deg": phi.hex(), "convention": "R(phi) = [[cos, -sin], [sin, cos]], degrees"},
        "criterion": {"sensitivity": sens, "controllable": controllable,
                      "convention": "c = inf; rows [n_i, (r_i x n_i).k], n_i = p + R b_i - a_i "
                                    "(divided by |n_i| with unit_legs)"},
        "boxes": [],
        "meta": {**extra, **dict(meta or {}), "phi_deg_decimal": repr(phi)},
    }
    model = _SensModel(cert)
    writer = _SensWriter(kin, getattr(clf, "index", None), getattr(clf, "norm", None))
    outer_makers = ([writer.outer_uncontrollable] if controllable else []) + \
        ([writer.outer_witness, writer.outer_vertex, writer.outer_witness_interval] if sens is not None else [])
    inner_maker = lambda lo, hi: [{"recompute": True} for _ in range(len(lo))]  # noqa: E731
    report = _write_boxes(cert, model, paving, {"inner": [inner_maker], "outer": outer_makers}, max_depth)
    return cert, report


# ----------------------------------------------------------------------------
# sensitivity-paving, kind_version 2: spatial robots (6 DOF, m >= 6 cables)
# ----------------------------------------------------------------------------

class _SpatialSensModel(_PavingModel):
    """A spatial sensitivity-paving certificate (kind_version 2, ``robot.dof`` 6) in arb only.

    ``X`` is a list of three arb balls containing the closed position box; every statement is
    proven for every position of ``X`` (see the module docstring, kind_version 2)."""

    PREC = SENS_PREC
    d = 3

    def _init(self, data: dict):
        from flint import arb

        rb = _req(data, "robot", "robot")
        if _req(rb, "dof", "robot") != 6:
            raise CertificateError("robot.dof: expected 6 (spatial) in this certificate")
        self.name = str(rb.get("name", "robot"))
        a, b = _read_anchors(rb, 3, 6)
        self.m = m = len(b)
        orient = _req(data, "orientation", "orientation")
        self.angles_deg = _hex_vector(_req(orient, "angles_deg", "orientation"), 3, "orientation.angles_deg")
        R = _arb_rotation(self.angles_deg)
        zero = arb(0)
        self.a = a
        self.r = [[sum((R[i][k] * bj[k] for k in range(3)), zero) for i in range(3)] for bj in b]
        self.e = [[self.r[j][k] - a[j][k] for k in range(3)] for j in range(m)]       # n_j = p + e_j
        crit = _req(data, "criterion", "criterion")
        if _req(crit, "controllable", "criterion") is not False:
            raise CertificateError("criterion.controllable: expected false (the controllable workspace is "
                                   "for planar robots only)")
        self.controllable = False
        sens = _req(crit, "sensitivity", "criterion")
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
            L = (_sqr(n[0]) + _sqr(n[1]) + _sqr(n[2])).sqrt()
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
        from flint import arb, arb_mat

        (K, _), (Km, _) = J, Jm
        eye = arb_mat([[1 if i == j else 0 for j in range(6)] for i in range(6)])
        if self.unit_legs:
            Km = self.jacobian([x.mid() for x in X], unit=False)[0]
        M = _arb_solve(arb_mat([[Km[i][j] for j in range(6)] for i in S]), eye)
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
                    L = [(_sqr(X[0] + self.e[i][0]) + _sqr(X[1] + self.e[i][1]) + _sqr(X[2] + self.e[i][2])).sqrt()
                         for i in S]
                    T = [[T[i][b] * L[b] for b in range(6)] for i in range(6)]
                else:
                    lin = (M, G, Rem)
                if q <= 0.25:
                    return T, lin
        nat = _arb_solve(arb_mat([[K[i][j] for j in range(6)] for i in S]), eye)
        if nat is None:
            return None if T is None else (T, lin)
        if T is None:
            return [[nat[i, b] for b in range(6)] for i in range(6)], None
        return [[_meet(nat[i, b], T[i][b]) for b in range(6)] for i in range(6)], lin

    def signed_sum(self, j: int, inv, s, d):
        """Enclosure over the ball of ``sum_b s_b (K_S(p)^-1)_jb`` (``s_b`` in -1, 0, 1): the sum of the entry
        enclosures, intersected, with the second-order form, with ``s.M_j - sum_k (s.G_kj) d_k`` widened by
        ``sum_{s_b != 0} Rem_jb`` (the cancellations of the linear terms are kept)."""
        from flint import arb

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
        from flint import arb

        row = inv[0][j]
        s = [1 if t > 0 else (-1 if t < 0 else 0) for t in row]
        nat = sum((t.abs_upper() for t in row), arb(0)).upper()
        f = (self.signed_sum(j, inv, s, d).upper()
             + sum((row[b].abs_upper() for b in range(6) if s[b] == 0), arb(0))).upper()
        return f if f < nat else nat

    # -- the two claims ------------------------------------------------------------------
    def g_lower(self, v):
        """Lower bound (exact arb point) of the index norm ``g`` over the enclosures ``v`` (6 balls)."""
        from flint import arb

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
        subsets = _req(proof, "subsets", where)
        if len(proof) != 1 or not isinstance(subsets, list) or len(subsets) != 3:
            raise CertificateError(f"{where}: an inner leaf is {{\"subsets\": [S_0, S_1, S_2]}} (one list of 6 "
                                   f"cable indices per component of the index)")
        for c, S in enumerate(subsets):
            if (not isinstance(S, list) or len(S) != 6
                    or len({_index(i, self.m, f"{where}.subsets[{c}]") for i in S}) != 6):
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
        from flint import arb

        if set(proof) == {"vertex"}:
            return self._vertex_leaf(X, proof["vertex"], where)
        if set(proof) != {"witness"}:
            raise CertificateError(f"{where}: an outer leaf is {{\"witness\": [v_0, ..., v_5]}} or "
                                   f"{{\"vertex\": {{\"rows\": [...], \"signs\": [...]}}}}")
        v = [arb(t) for t in _hex_vector(proof["witness"], 6, f"{where}.witness")]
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
                L = (_sqr(n[0]) + _sqr(n[1]) + _sqr(n[2])).sqrt()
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
        """The cells of a direction cover (see the module docstring): ``(face, ia, ib, parts)`` per cell in
        the order of the leaf's ``cells``, ``parts`` the number of sub-cells per side of a coarse cell
        (1 for a coarse cell, whose ``ia, ib`` are then coarse indices, else fine ones)."""
        skip = set(refine)
        out = [(t // (n * n), (t // n) % n, t % n, 1) for t in range(3 * n * n) if t not in skip]
        for t in refine:
            f, ia, ib = t // (n * n), (t // n) % n, t % n
            out.extend((f, ia * split + i, ib * split + j, split) for i in range(split) for j in range(split))
        return out

    def _cover_leaf(self, X: list, proof: dict, where: str) -> str:
        """Inner leaf of f = 2: a cover of the directions, one 6-row subset per cell (module docstring)."""
        from flint import arb, arb_mat

        if set(proof) != {"cover", "subsets", "cells"}:
            raise CertificateError(f"{where}: an inner leaf of norm 2 is {{\"cover\": {{...}}, \"subsets\": [...], "
                                   f"\"cells\": [...]}}")
        cov = proof["cover"]
        n, split = _req(cov, "n", f"{where}.cover"), _req(cov, "split", f"{where}.cover")
        refine = _req(cov, "refine", f"{where}.cover")
        if set(cov) != {"n", "split", "refine"} or any(isinstance(t, bool) or not isinstance(t, int)
                                                       for t in (n, split)) or not (2 <= n <= 64 and 1 <= split <= 16):
            raise CertificateError(f"{where}.cover: expected n in [2, 64], split in [1, 16] and refine")
        if not isinstance(refine, list) or len({_index(t, 3 * n * n, f"{where}.cover.refine") for t in refine}) \
                != len(refine):
            raise CertificateError(f"{where}.cover.refine: expected distinct coarse cell indices")
        subsets = proof["subsets"]
        if not isinstance(subsets, list) or not 1 <= len(subsets) <= 64:
            raise CertificateError(f"{where}.subsets: expected a list of 1 to 64 subsets")
        for q, S in enumerate(subsets):
            if (not isinstance(S, list) or len(S) != 6
                    or len({_index(i, self.m, f"{where}.subsets[{q}]") for i in S}) != 6):
                raise CertificateError(f"{where}.subsets[{q}]: expected 6 distinct cable indices")
        cells = self.cover_cells(n, split, refine)
        use = proof["cells"]
        if not isinstance(use, list) or len(use) != len(cells):
            raise CertificateError(f"{where}.cells: expected one subset index per cell ({len(cells)})")
        use = [_index(q, len(subsets), f"{where}.cells") for q in use]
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
        from flint import arb

        if not isinstance(vx, dict):
            raise CertificateError(f"{where}.vertex: expected a table with rows and signs")
        S = _req(vx, "rows", f"{where}.vertex")
        if (not isinstance(S, list) or len(S) != 6
                or len({_index(i, self.m, f"{where}.vertex.rows") for i in S}) != 6):
            raise CertificateError(f"{where}.vertex.rows: expected 6 distinct cable indices")
        sg = _req(vx, "signs", f"{where}.vertex")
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


def _verify_sens_spatial(data: dict) -> Verification:
    model = _SpatialSensModel(data)
    header = (f"{SENS_KIND} of {model.name}: {model.m} cables, (rx, ry, rz) = "
              f"({', '.join(repr(v) for v in model.angles_deg)}) deg; criterion: {model.index} sensitivity "
              f"(c = inf, f = {model.norm}, {'unit' if model.unit_legs else 'non-normalized'} legs) "
              f"<= sigma_d = {model.sigma_d_f!r}")
    return _verify_boxes(model, data, {"inner": "the criterion holds at every position of the box",
                                       "outer": "the criterion fails at every position of the box"}, header)


class _SpatialSensWriter:
    """Float heuristics choosing the leaves of a spatial map (the arb verifier decides)."""

    def __init__(self, kin, index, norm):
        import itertools

        import numpy as np

        self.kin, self.norm, self.m = kin, norm, kin.m
        self.comps = list(kin.pos if index == "point" else kin.rot)
        self.subsets = np.array(list(itertools.combinations(range(self.m), 6)))
        self.signs = np.array([(1.0,) + t for t in itertools.product((1.0, -1.0), repeat=5)])

    def _inverses(self, K):
        """Float ``K_S^-1`` for every 6-row subset: ``(N, nS, 6, 6)`` (NaN where singular)."""
        import numpy as np

        KS = K[:, self.subsets]                                                    # (N, nS, 6, 6)
        with np.errstate(all="ignore"):
            ok = np.abs(np.linalg.det(KS)) > 1e-300
            inv = np.linalg.inv(np.where(ok[..., None, None], KS, np.eye(6)))
        return np.where(ok[..., None, None] & np.isfinite(inv), inv, np.nan)

    def _pick(self, norms):
        """Leaves from row norms ``(N, nS, 6)``: per component the subset of the smallest norm."""
        import numpy as np

        best = np.argmin(np.nan_to_num(norms[:, :, self.comps], nan=np.inf), axis=1)         # (N, 3)
        return [{"subsets": [[int(t) for t in self.subsets[q]] for q in row]} for row in best]

    def inner_centre(self, lo, hi) -> list:
        import numpy as np

        if len(lo) == 0:
            return []
        inv = self._inverses(self.kin.jacobian_float(lo + 0.5 * (hi - lo)))
        return self._pick(np.abs(inv).sum(axis=-1))

    def inner_corners(self, lo, hi) -> list:
        """The subset of the smallest largest row norm over the corners and the centre."""
        import itertools

        import numpy as np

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
        import numpy as np

        from certify.sensitivity import _mag_times_point

        out = []
        for s0 in range(0, len(lo), chunk):
            blo, bhi = lo[s0:s0 + chunk], hi[s0:s0 + chunk]
            N = len(blo)
            inv = self._inverses(self.kin.jacobian_float(blo + 0.5 * (bhi - blo)))
            V = np.einsum("nsij,cj->nsci", np.nan_to_num(inv), self.signs).reshape(N, -1, 1, 6)
            Klo, Khi = self.kin.jacobian(blo, bhi)
            prod = _mag_times_point(Klo, Khi, V).max(axis=-1)[:, :, 0]             # (N, C)
            g = self._g(V[:, :, 0])
            with np.errstate(all="ignore"):
                score = np.where(prod > 0, g / prod, 0.0)
            best = np.argmax(np.nan_to_num(score, nan=0.0, posinf=0.0), axis=1)
            out.extend({"witness": [float(t).hex() for t in V[i, best[i], 0]]} for i in range(N))
        return out

    def _g(self, V):
        import numpy as np

        x = np.abs(V[..., self.comps])
        return x.max(axis=-1) if self.norm == "inf" else np.sqrt((x * x).sum(axis=-1))

    def _cells(self, n, split, refine):
        """Float centres ``(nc, 3)`` and ``2 h^2`` of the cells of :meth:`_SpatialSensModel.cover_cells`."""
        import numpy as np

        cells = _SpatialSensModel.cover_cells(n, split, refine)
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
        import numpy as np

        from certify.sensitivity import _InverseVertices

        out = []
        Gc, hc = self._cells(n, split, [])
        for i in range(len(lo)):
            # enclosures of K_S^-1 over the box (float tier: only to choose; the verifier decides)
            blo, bhi = lo[i:i + 1], hi[i:i + 1]
            pm = blo + 0.5 * (bhi - blo)
            V = _InverseVertices(self.kin, blo, bhi, *self.kin.jacobian(blo, bhi), self.subsets,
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
        import numpy as np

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
                                     max_depth: int) -> tuple[dict, dict]:
    """The spatial branch of :func:`sensitivity_certificate` (kind_version 2)."""
    import numpy as np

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
                  "base": [[str(_exact(sympy.sympify(v))) for v in c.base] for c in robot.cables],
                  "platform": [[str(_exact(sympy.sympify(v))) for v in c.platform] for c in robot.cables]},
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
    model = _SpatialSensModel(cert)
    writer = _SpatialSensWriter(kin, clf.index, clf.norm)
    inner = [writer.inner_centre, writer.inner_corners] if clf.norm == "inf" else \
        [writer.inner_cover, writer.inner_cover_fine]
    report = _write_boxes(cert, model, paving, {"inner": inner, "outer": [writer.outer_witness, writer.outer_vertex]},
                          max_depth)
    return cert, report
