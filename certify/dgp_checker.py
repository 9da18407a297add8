"""The ``dgp`` certificate checker: "exactly these equilibria, and no other", re-proven from the file.

A small, separate checker in the manner of a SAT solver's proof checker: it trusts nothing the
solver computed. It imports no solver, contractor, search loop or float-tier kernel (tests/
test_layers_certificates.py enforces it); its arithmetic is its own outward-rounded interval
evaluation in numpy (each IEEE result moved outward by at least one ulp) and arb
(python-flint) for the Krawczyk proofs and the robot's constants.

For every taut set ``W`` of 2 or more cables of the certificate it

1. re-derives the equations of ``W`` from the robot (the point formulation of Berti et al., R1,
   with the certificate's triple of platform anchors) with its own code, and checks that the
   certificate's equations are the same polynomials (sympy ``expand`` of the difference is 0), so
   that the proofs below are about the robot's system and no other;
2. checks that the search domain contains every equilibrium of the robot: each coordinate of a
   point ``B_i`` within ``A_i ± ρ_i``, each tension within the tension range (or the homogeneous
   coordinates' ranges), the load point within a proven bound — each in arb against the exact data;
3. rebuilds every box of the cover tree from the domain (:func:`intervalcdpr.cover_tree.rebuild_boxes`)
   and proves that its leaves cover the domain with no equilibrium left out:

   * the region a contraction removed (``B ∖ C``, cut in slabs) and every EMPTY leaf: no zero, by
     the natural interval extension of an equation excluding 0, or a slack cable proven at or
     beyond its length, the checker's forward-backward projection or centred form, on the box or
     on the pieces of a bisection of it (along the smear coordinate, at most ``MAX_SPLIT_DEPTH``
     levels deep; it says so when it gives up); a piece inside a proven uniqueness box holds at most its one zero, which is
     then accounted for in 4 (:class:`_InsideHolders`);
   * KEMPTY leaves: the same, or the Krawczyk exclusion in arb;
   * ROOT leaves: the Krawczyk test in arb (exactly one zero);
   * COVERED and SETTLED leaves: the box lies in a uniqueness box proven by Krawczyk in arb;
   * UNDECIDED and OPEN leaves are counted (with their volume): the set is then not complete;
4. accounts for every zero the leaves may hold: each is a listed equilibrium (its existence and
   uniqueness boxes proven in arb, inside the domain, its slack cables proven slack, its tensions
   proven finite and in range, distinct from the others), a listed slack boundary (a zero whose
   tension of the cable named cannot be told from 0), or proven not an equilibrium (a slack
   cable proven at or beyond its length);
5. re-proves each equilibrium's stability (:class:`_Stability`: the bordered KKT matrix derived
   from the robot, its inertia proven in arb over the existence box), ``None`` where not provable;
6. compares with what the certificate claims (complete, the number of equilibria, each stability
   verdict): a claim that does not match what was proven fails.

Single-cable sets: the family's pose is in closed form (the cable vertical along the load, the
load point on its line, the platform turning about it); the checker proves, in arb over a
bisection of the angle, where the slack cables are slack, so that "no family" or "a family" is
re-proven (the arcs' end points are not compared).

What it does not re-prove: a family's stability, the closed form of a slack boundary's end
point, a three-parameter family. See docs/certificates.md.
"""
from __future__ import annotations

import itertools
import math
from fractions import Fraction

import numpy as np
import sympy
from flint import arb

from intervalcdpr.certificate import (CertificateError, Verification, arb_constants, check_kind_version,
                                      parse_expression, read_field, read_hex_vector, register_kind)
from intervalcdpr.cover_tree import (COVERED, EMPTY, KEMPTY, NAMES, OPEN, ROOT, SETTLED, SPLIT, UNDECIDED,
                                     WITH_BOX, decode_cover, rebuild_boxes)
from intervalcdpr.rigorous import F_STRICT, ArbProgram, ArbSystem, working_precision

__all__ = ["DGP_KIND", "verify_dgp", "IntervalProgram", "derive_equations"]

DGP_KIND = "dgp"
#: bisection levels the checker adds below a leaf or slab that its own tests cannot prove at once
#: (40: a slab touching an equilibrium is settled only once its pieces lie in the uniqueness box;
#: with the repeated last step of DgpSettings.newton_passes one of Carricato's all-taut slabs needs
#: 34 levels, 205 pieces; only the unproven pieces are bisected further, so the cost is the path)
MAX_SPLIT_DEPTH = 40
#: the most boxes one emptiness proof may hold at once (a bound on the checker's work)
MAX_PIECES = 1_000_000
#: boxes tested at once (arrays of a few MB: the processor's cache, not main memory)
BLOCK = 16384
_INF = np.inf


# ----------------------------------------------------------------------------
# the checker's own interval arithmetic: numpy, one nextafter outward per operation
# ----------------------------------------------------------------------------

_MAXF = np.finfo(float).max
_ULP = 2.0 ** -52
_TINY = 2.0 ** -1074


def _step(x):
    """At least one ulp of ``x``: ``|x| 2^-52`` (exact: a power-of-two scaling) plus the smallest
    subnormal (for 0 and subnormals, where the product underflows); finite for infinite ``x``."""
    return np.minimum(np.abs(x), _MAXF) * _ULP + _TINY


def _down(x):
    """A float ``<= nextafter(x, -inf)``: ``x − s`` with ``s >= ulp(x)`` rounds (to nearest,
    monotone) to at most ``x`` minus one ulp below it, which is representable; ``+inf`` (an
    overflow) becomes the largest float, NaN stays NaN. Several times cheaper than nextafter."""
    return np.minimum(x - _step(x), _MAXF)


def _up(x):
    """A float ``>= nextafter(x, +inf)`` (mirror of :func:`_down`)."""
    return np.maximum(x + _step(x), -_MAXF)


def _add(a, b):
    return _down(a[0] + b[0]), _up(a[1] + b[1])


def _mul(a, b):
    with np.errstate(invalid="ignore"):
        p = (a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1])
    lo = np.minimum(np.minimum(p[0], p[1]), np.minimum(p[2], p[3]))
    hi = np.maximum(np.maximum(p[0], p[1]), np.maximum(p[2], p[3]))
    bad = np.isnan(lo) | np.isnan(hi)
    return np.where(bad, -_INF, _down(lo)), np.where(bad, _INF, _up(hi))


def _sqr(a):
    lo, hi = a
    m = np.maximum(np.abs(lo), np.abs(hi))
    n = np.where((lo <= 0) & (hi >= 0), 0.0, np.minimum(np.abs(lo), np.abs(hi)))
    return np.maximum(_down(n * n), 0.0), _up(m * m)


def _recip(a):
    lo, hi = a
    bad = (lo <= 0) & (hi >= 0)
    with np.errstate(divide="ignore"):
        return np.where(bad, -_INF, _down(1.0 / hi)), np.where(bad, _INF, _up(1.0 / lo))


def _constant(value: sympy.Expr) -> tuple[float, float]:
    """Float bounds of an exact constant: exact for rationals, from arb otherwise (one more step out)."""
    if value.is_Rational:
        q = Fraction(int(value.p), int(value.q))
        f = float(q)
        lo = f if Fraction(f) <= q else float(np.nextafter(f, -_INF))
        hi = f if Fraction(f) >= q else float(np.nextafter(f, _INF))
        return lo, hi
    (ball,) = arb_constants([(str(value), "constant")])
    return float(np.nextafter(float(ball.lower()), -_INF)), float(np.nextafter(float(ball.upper()), _INF))


class _Tape:
    """One expression as a list of nodes, children before parents, evaluated on batches of boxes
    with the checker's outward rounding (:meth:`forward`) and projected back onto the variables
    (:meth:`_Excluder._revise`): ("var", k), ("const", lo, hi), ("neg", a) (exact), ("add", a, b),
    ("sub", a, b), ("scale", a, c) (an exact float constant c), ("cmul", a, lo, hi) (a constant
    enclosed in [lo, hi], 0 outside it), ("mul", a, b), ("sqr", a), ("recip", a). Sums,
    products, integer powers and constants only (what the DGP's polynomial equations and tension
    quotients are made of); anything else raises CertificateError. The special forms (negation,
    difference, constant factor) are what the equations are mostly made of and cost a fraction of a
    general product."""

    def __init__(self, expr, index: dict):
        self.nodes: list = []
        self.index = index
        self.root = self._build(sympy.sympify(expr))

    def _push(self, node) -> int:
        self.nodes.append(node)
        return len(self.nodes) - 1

    def _times_constant(self, a: int, c) -> int:
        lo, hi = _constant(c)
        if lo == hi == -1.0:
            return self._push(("neg", a))
        if lo == hi:
            return self._push(("scale", a, lo))
        if lo > 0 or hi < 0:
            rl, rh = _recip((lo, hi))       # for the projection: a ∈ z · [1/hi, 1/lo]
            return self._push(("cmul", a, lo, hi, float(rl), float(rh)))
        return self._push(("mul", self._push(("const", lo, hi)), a))

    def _build(self, e) -> int:
        if not e.free_symbols:
            return self._push(("const", *_constant(e)))
        if e.is_Symbol:
            return self._push(("var", self.index[e]))
        if e.is_Mul:
            const = [a for a in e.args if not a.free_symbols]
            rest = [a for a in e.args if a.free_symbols]
            acc = self._build(rest[0])
            for a in rest[1:]:
                acc = self._push(("mul", acc, self._build(a)))
            return self._times_constant(acc, sympy.Mul(*const)) if const else acc
        if e.is_Add:
            # the constant term last (one add), the terms of negative coefficient subtracted
            terms = sorted(e.args, key=lambda a: 2 if not a.free_symbols else int(a.could_extract_minus_sign()))
            acc = None
            for a in terms:
                neg = bool(a.free_symbols) and a.could_extract_minus_sign()
                k = self._build(-a if neg else a)
                if acc is None:
                    acc = self._push(("neg", k)) if neg else k
                else:
                    acc = self._push(("sub" if neg else "add", acc, k))
            return acc
        if e.is_Pow and e.exp.is_Integer:
            n = int(e.exp)
            base = self._build(e.base)
            if n == 2:
                return self._push(("sqr", base))
            if n == -1:
                return self._push(("recip", base))
            if 1 <= n <= 8:
                acc = base
                for _ in range(n - 1):
                    acc = self._push(("mul", acc, base))
                return acc
        raise CertificateError(f"equations: {e} is outside what the checker evaluates")

    def forward(self, lo, hi):
        """Every node's enclosure ``(L, H)`` over the boxes, given by the bounds of each variable
        (``lo[j]``, ``hi[j]``: (N,) arrays; a (d, N) array is contiguous per variable): lists, a
        node's entry an (N,) array or a float for constants, ``L[k] <= node k <= H[k]`` at every
        point of each box."""
        nodes = self.nodes
        L, H = [None] * len(nodes), [None] * len(nodes)
        for k, nd in enumerate(nodes):
            op = nd[0]
            if op == "var":
                L[k], H[k] = lo[nd[1]], hi[nd[1]]
            elif op == "const":
                L[k], H[k] = nd[1], nd[2]
            elif op == "add":
                a, b = nd[1], nd[2]
                L[k], H[k] = _down(L[a] + L[b]), _up(H[a] + H[b])
            elif op == "sub":
                a, b = nd[1], nd[2]
                L[k], H[k] = _down(L[a] - H[b]), _up(H[a] - L[b])
            elif op == "neg":
                L[k], H[k] = -H[nd[1]], -L[nd[1]]
            elif op == "scale":
                a, c = nd[1], nd[2]
                x, y = (L[a], H[a]) if c > 0 else (H[a], L[a])
                L[k], H[k] = _down(c * x), _up(c * y)
            elif op == "cmul":
                a, cl, ch = nd[1], nd[2], nd[3]
                L[k], H[k] = _cmul(L[a], H[a], cl, ch)
            elif op == "mul":
                L[k], H[k] = _mul((L[nd[1]], H[nd[1]]), (L[nd[2]], H[nd[2]]))
            elif op == "sqr":
                L[k], H[k] = _sqr((L[nd[1]], H[nd[1]]))
            else:
                L[k], H[k] = _recip((L[nd[1]], H[nd[1]]))
        return L, H


def _cmul(xl, xh, cl: float, ch: float):
    """``[cl, ch] · [xl, xh]`` outward, for a constant of one sign (0 < cl or ch < 0): each end
    is one product, its factor chosen by the sign of the other's end (0 · inf does not arise:
    the constant is nonzero)."""
    if cl > 0:
        lo, hi = np.where(xl >= 0, cl, ch) * xl, np.where(xh >= 0, ch, cl) * xh
    else:
        lo, hi = np.where(xh >= 0, cl, ch) * xh, np.where(xl >= 0, ch, cl) * xl
    return _down(lo), _up(hi)


class IntervalProgram:
    """Natural interval extensions of sympy expressions in ``symbols``, evaluated on batches of boxes
    with the checker's own outward rounding (:class:`_Tape`): ``(lo, hi)`` (N, k) with
    ``lo <= f(x) <= hi`` for every x in each box."""

    def __init__(self, exprs, symbols):
        index = {s: k for k, s in enumerate(symbols)}
        self.tapes = [_Tape(e, index) for e in exprs]

    def __call__(self, lo: np.ndarray, hi: np.ndarray):
        n = len(lo)
        outl, outh = np.empty((n, len(self.tapes))), np.empty((n, len(self.tapes)))
        lt, ht = np.ascontiguousarray(lo.T), np.ascontiguousarray(hi.T)
        with np.errstate(all="ignore"):
            for k, t in enumerate(self.tapes):
                L, H = t.forward(lt, ht)
                outl[:, k], outh[:, k] = L[t.root], H[t.root]
        return outl, outh


# ----------------------------------------------------------------------------
# the equations, re-derived from the robot
# ----------------------------------------------------------------------------

def _cross(u, v):
    return u.cross(v)


def _affine(b0, b1, b2, y):
    u, v = b1 - b0, b2 - b0
    M = sympy.Matrix.hstack(u, v, _cross(u, v))
    return tuple(sympy.simplify(s) for s in M.LUsolve(y - b0))


def derive_equations(robot: dict, taut: tuple, triple: tuple, mode: str):
    """The checker's own derivation of a taut set's system: ``(names, equations, slack,
    tensions)`` — variable names, equations (sympy, = 0), slack-cable expressions (< 0 required)
    and each cable's tension as an expression (0 for the slack ones). ``robot`` holds sympy
    values (:func:`_read_robot`); ``taut``, ``triple`` 0-based; ``mode`` the tension mode."""
    A, P, rho = robot["A"], robot["P"], robot["rho"]
    F, g = robot["F"], robot["g"]
    m = len(A)
    p, q, r = triple
    names: list[str] = []
    B: list = [None] * m
    for i in list(triple) + [i for i in range(m) if i not in triple]:
        s = sympy.symbols(f"x{i + 1} y{i + 1} z{i + 1}")
        names.extend(str(v) for v in s)
        B[i] = sympy.Matrix(s)
    u, v = B[q] - B[p], B[r] - B[p]
    n = _cross(u, v)
    eqs = []
    for i, j in ((p, q), (p, r), (q, r)):
        d = P[j] - P[i]
        eqs.append((B[j] - B[i]).dot(B[j] - B[i]) - d.dot(d))
    for j in range(m):
        if j not in triple:
            al, be, ga = _affine(P[p], P[q], P[r], P[j])
            eqs.extend(B[j] - (B[p] + al * u + be * v + ga * n))
    g_al, g_be, g_ga = _affine(P[p], P[q], P[r], g)
    G = B[p] + g_al * u + g_be * v + g_ga * n
    G_load = G
    if mode != "bounded" and g_ga != 0:
        gs = sympy.symbols("gx gy gz")
        names.extend(str(s) for s in gs)
        G_load = sympy.Matrix(gs)
        eqs.extend(G_load - G)
    for i in taut:
        eqs.append((B[i] - A[i]).dot(B[i] - A[i]) - rho[i] ** 2)
    tv = [sympy.Symbol(f"tau{i + 1}" if mode == "bounded" else f"u{i + 1}") for i in taut]
    coef = {i: t / rho[i] for i, t in zip(taut, tv)}
    Fn = sympy.sqrt(F.dot(F))
    if mode == "bounded":
        scale, Fuse = 1, F
        tensions = [tv[taut.index(i)] if i in taut else sympy.Integer(0) for i in range(m)]
    else:
        u0 = sympy.Symbol("u0")
        scale, Fuse = u0, F / Fn
        tensions = [Fn * tv[taut.index(i)] / u0 if i in taut else sympy.Integer(0) for i in range(m)]
    force = sum((coef[i] * (A[i] - B[i]) for i in taut), sympy.zeros(3, 1)) + scale * Fuse
    moment = sum((coef[i] * _cross(B[i], A[i]) for i in taut), sympy.zeros(3, 1)) + scale * _cross(G_load, Fuse)
    eqs.extend(force)
    eqs.extend(moment)
    names.extend(str(t) for t in tv)
    if mode != "bounded":
        names.append("u0")
        eqs.append(u0 ** 2 + sum(t ** 2 for t in tv) - 1)
    slack = [(B[k] - A[k]).dot(B[k] - A[k]) - rho[k] ** 2 for k in range(m) if k not in taut]
    extra = {"G": G, "points": B, "g_affine": g_ga != 0 and mode != "bounded"}
    return names, eqs, slack, tensions, extra


def _read_robot(data) -> dict:
    """The certificate's robot as exact sympy values (CertificateError naming the field)."""
    cables = read_field(data, "cables", "robot")
    if not isinstance(cables, list) or not 3 <= len(cables) <= 12:
        raise CertificateError("robot.cables: expected a list of 3 to 12 cables")

    def const(text, where):
        e = parse_expression(text, {}, where)
        if e.free_symbols:
            raise CertificateError(f"{where}: expected a constant")
        return e

    def vec(values, where):
        if not isinstance(values, list) or len(values) != 3:
            raise CertificateError(f"{where}: expected 3 values")
        return sympy.Matrix([const(t, f"{where}[{k}]") for k, t in enumerate(values)])

    A = [vec(read_field(c, "base", f"robot.cables[{i}]"), f"robot.cables[{i}].base") for i, c in enumerate(cables)]
    P = [vec(read_field(c, "platform", f"robot.cables[{i}]"), f"robot.cables[{i}].platform")
         for i, c in enumerate(cables)]
    rho = [const(read_field(c, "length", f"robot.cables[{i}]"), f"robot.cables[{i}].length")
           for i, c in enumerate(cables)]
    F = vec(read_field(data, "force", "robot"), "robot.force")
    g = vec(read_field(data, "point", "robot"), "robot.point")
    tension = read_field(data, "tension", "robot")
    if tension is not None:
        if not isinstance(tension, list) or len(tension) != 2:
            raise CertificateError("robot.tension: expected [low, high] or null")
        tension = [const(t, f"robot.tension[{k}]") for k, t in enumerate(tension)]
    sign_free = read_field(data, "sign_free", "robot")
    if not isinstance(sign_free, bool):
        raise CertificateError("robot.sign_free: expected true or false")
    vals = arb_constants([(str(v), "robot.cables.length") for v in rho] + [(str(v), "robot.force") for v in F])
    if not all(v > 0 for v in vals[:len(rho)]):
        raise CertificateError("robot.cables.length: lengths must be proven positive")
    if all(v == 0 for v in F):
        raise CertificateError("robot.force: the load must not be zero")
    return {"A": A, "P": P, "rho": rho, "F": F, "g": g, "tension": tension, "sign_free": sign_free, "m": len(A)}


# ----------------------------------------------------------------------------
# proofs of emptiness: natural extension, then bisection
# ----------------------------------------------------------------------------

def _div(z, y):
    """z / y for y excluding 0 (outward); callers pass only such rows."""
    with np.errstate(all="ignore"):
        r = _recip(y)
    return _mul(z, r)


class _Excluder:
    """Proves boxes hold no zero of the equations that satisfies the slack inequalities, with the
    checker's own forward-backward projection (HC4-revise: each constraint's nodes evaluated up the
    expression, then the constraint's range projected back down onto the variables, every step
    outward-rounded; a box whose projection empties holds no solution), then bisection."""

    def __init__(self, eqs, slack, symbols, w0, sweeps: int = 2):
        index = {s: k for k, s in enumerate(symbols)}
        self.tapes = [(_Tape(e, index), 0.0, 0.0) for e in eqs] + [(_Tape(g, index), -_INF, 0.0) for g in slack]
        self.w0 = w0
        self.sweeps = sweeps
        self.pieces = 0          #: boxes tested, bisection pieces included
        self.f = IntervalProgram(eqs, symbols)
        self.neq = len(eqs)
        self.natural = IntervalProgram(list(eqs) + list(slack), symbols)
        d = len(symbols)
        index = {x: j for j, x in enumerate(symbols)}
        # derivatives only along the variables an expression holds (sympy's diff is slow)
        grad = {(i, index[x]): sympy.diff(e, x) for i, e in enumerate(eqs) for x in e.free_symbols}
        grad = {ij: g for ij, g in sorted(grad.items()) if g != 0}
        self.jac_at = list(grad)
        self.jac = IntervalProgram([grad[ij] for ij in self.jac_at], symbols)
        self.d = d
        # quadratic equations: the Hessians are constant, |f(m + h) - f(m) - J(m) h| <= ½ hᵀ|H|h
        self.hess = None
        if all(not any(x.free_symbols for x in (sympy.diff(g, y) for y in g.free_symbols)) for g in grad.values()):
            self.hess = np.zeros((len(eqs), d, d))
            for (i, j), g in grad.items():
                for y in g.free_symbols:
                    self.hess[i, j, index[y]] = _constant(abs(sympy.diff(g, y)))[1]

    def centred_excluded(self, lo, hi) -> np.ndarray:
        """Per box: proven free of zeros by the preconditioned mean-value form: with m the box's
        midpoint, r its radius, J(X) the interval Jacobian and any float matrix Y (the inverse of
        J's midpoint), every zero x in X has Y f(x) = 0 with Y f(x) ∈ Y f(m) + Y J(X) (X − m), so
        a component whose enclosure ``Y f(m) ± mag(Y J(X)) r`` excludes 0 proves X empty. The
        float products are bounded with the a-priori error γ_n Σ|terms| (Higham), γ = (n+2) 2^-52."""
        n, d = lo.shape
        if n == 0:
            return np.zeros(0, dtype=bool)
        with np.errstate(all="ignore"):
            m = 0.5 * lo + 0.5 * hi
            r = _up(np.maximum(hi - m, m - lo))
            flo, fhi = self.f(m, m)
            quad = self.hess is not None
            jl, jh = self.jac(m, m) if quad else self.jac(lo, hi)
            J_lo = np.zeros((n, d, d))
            J_hi = np.zeros((n, d, d))
            rows, cols = zip(*self.jac_at)
            J_lo[:, rows, cols], J_hi[:, rows, cols] = jl, jh
            Jc = 0.5 * J_lo + 0.5 * J_hi
            Jr = _up(np.maximum(J_hi - Jc, Jc - J_lo))
            ok = np.all(np.isfinite(J_lo) & np.isfinite(J_hi), axis=(1, 2)) & np.all(np.isfinite(flo) & np.isfinite(fhi), axis=1)
            Jsafe = np.where(ok[:, None, None], Jc, 0.0) + np.eye(d) * 1e-300
            try:
                Y = np.linalg.inv(Jsafe)
            except np.linalg.LinAlgError:
                Y = np.linalg.pinv(Jsafe)
            Y = np.where(np.isfinite(Y), Y, 0.0)
            gam = (d + 2) * 2.0 ** -52
            aY = np.abs(Y)

            def mv(A, v):
                return np.matmul(A, v[:, :, None])[:, :, 0]
            # Y f(m): centre and radius (the float product's error γ |Y| |f(m)| in the radius)
            fc = 0.5 * flo + 0.5 * fhi
            fr = _up(np.maximum(fhi - fc, fc - flo))
            gc = mv(Y, fc)
            gr = _up((mv(aY, fr) + gam * mv(aY, np.abs(fc))) * (1 + 2 * gam) + 1e-300)
            # mag(Y J(X)) r <= |fl(Y Jc)| r + |Y| (Jr r + γ |Jc| r): nonnegative terms, each float
            # product at most (1 + γ) short of its value, hence the factor (1 + 4γ)
            spread = mv(np.abs(np.matmul(Y, Jc)), r) + mv(aY, mv(Jr, r) + gam * mv(np.abs(Jc), r))
            spread = _up(spread * (1 + 4 * gam) + 1e-300)
            if quad:
                # the remainder ½ hᵀ H_k h over |h| <= r is at most ½ rᵀ |H_k| r (d² nonnegative
                # terms: γ_{d²}), through |Y|
                g2 = (d * d + 2) * 2.0 ** -52
                rr = (r[:, :, None] * r[:, None, :]).reshape(n, d * d)
                rem = 0.5 * (rr @ self.hess.reshape(len(self.hess), d * d).T) * (1 + g2) + 1e-300
                spread = _up(spread + mv(aY, rem) * (1 + 2 * gam) + 1e-300)
            lo_b = _down(gc - gr - spread)
            hi_b = _up(gc + gr + spread)
            out = np.any((lo_b > 0) | (hi_b < 0), axis=1) & ok
        return out

    @staticmethod
    def _revise(tape: _Tape, clo, chi, lo, hi):
        """One forward-backward pass of ``tape`` (range [clo, chi]) on the boxes given per variable
        (``lo``, ``hi``: (d, N)), in place; returns the boxes proven empty."""
        nodes = tape.nodes
        L, H = tape.forward(lo, hi)
        r = tape.root
        L[r], H[r] = np.maximum(L[r], clo), np.minimum(H[r], chi)
        for k in range(len(nodes) - 1, -1, -1):
            nd = nodes[k]
            op = nd[0]
            zl, zh = L[k], H[k]
            if op == "var":
                j = nd[1]
                lo[j] = np.maximum(lo[j], zl)
                hi[j] = np.minimum(hi[j], zh)
            elif op in ("add", "sub"):
                a, b = nd[1], nd[2]
                if op == "add":         # a ∈ z − b, b ∈ z − a
                    al, ah = _down(zl - H[b]), _up(zh - L[b])
                    bl, bh = _down(zl - H[a]), _up(zh - L[a])
                else:                   # a ∈ z + b, b ∈ a − z
                    al, ah = _down(zl + L[b]), _up(zh + H[b])
                    bl, bh = _down(L[a] - zh), _up(H[a] - zl)
                L[a], H[a] = np.maximum(L[a], al), np.minimum(H[a], ah)
                L[b], H[b] = np.maximum(L[b], bl), np.minimum(H[b], bh)
            elif op == "neg":
                a = nd[1]
                L[a], H[a] = np.maximum(L[a], -zh), np.minimum(H[a], -zl)
            elif op == "scale":
                a, c = nd[1], nd[2]
                ql, qh = (zl / c, zh / c) if c > 0 else (zh / c, zl / c)
                L[a], H[a] = np.maximum(L[a], _down(ql)), np.minimum(H[a], _up(qh))
            elif op == "cmul":
                a = nd[1]
                ql, qh = _cmul(zl, zh, nd[4], nd[5])
                L[a], H[a] = np.maximum(L[a], ql), np.minimum(H[a], qh)
            elif op == "mul":
                a, b = nd[1], nd[2]
                for x, y in ((a, b), (b, a)):
                    ok = (L[y] > 0) | (H[y] < 0)
                    if np.any(ok):
                        ql, qh = _div((zl, zh), (L[y], H[y]))
                        L[x] = np.where(ok, np.maximum(L[x], ql), L[x])
                        H[x] = np.where(ok, np.minimum(H[x], qh), H[x])
            elif op == "sqr":
                a = nd[1]
                zl = np.maximum(zl, 0.0)
                with np.errstate(invalid="ignore"):
                    sh = _up(np.sqrt(zh))
                    sl = np.maximum(_down(np.sqrt(zl)), 0.0)
                # x in [-sh, -sl] ∪ [sl, sh], intersected with x, then the hull
                pl, ph = np.maximum(L[a], sl), np.minimum(H[a], sh)
                nl, nh = np.maximum(L[a], -sh), np.minimum(H[a], -sl)
                pe, ne = pl > ph, nl > nh
                L[a] = np.where(ne, pl, nl)
                H[a] = np.where(pe, nh, ph)
                L[a] = np.where(pe & ne, _INF, L[a])
                H[a] = np.where(pe & ne, -_INF, H[a])
            elif op == "const":
                bad = (np.maximum(zl, nd[1]) > np.minimum(zh, nd[2]))
                L[k] = np.where(bad, _INF, zl)
            # "recip": evaluated, never projected
        with np.errstate(invalid="ignore"):
            dead = np.any(~(lo <= hi), axis=0)
            for k in range(len(nodes)):
                dead |= ~(L[k] <= H[k])
        return dead

    def natural_excluded(self, lo, hi) -> np.ndarray:
        """Per box: proven free of solutions by the natural extension alone (one forward pass over
        every constraint, no projection): an equation's enclosure excludes 0, or a slack cable's
        ``|B_k - A_k|² - ρ_k²`` is proven positive. The cheap first test: most slabs of B ∖ C
        fall here, and only the rest pay for the projection and the centred form."""
        if not len(lo):
            return np.zeros(0, dtype=bool)
        with np.errstate(all="ignore"):
            flo, fhi = self.natural(lo, hi)
        e = self.neq
        return np.any((flo[:, :e] > 0) | (fhi[:, :e] < 0), axis=1) | np.any(flo[:, e:] > 0, axis=1)

    def contract(self, lo, hi):
        """``(lo, hi, keep)``: the rows ``keep`` of the boxes not proven empty by a few sweeps over
        the constraints, and their contractions (every solution in a box stays in its
        contraction); the others are proven empty. The arrays shrink as rows die."""
        lo, hi = np.ascontiguousarray(lo.T), np.ascontiguousarray(hi.T)     # per variable
        keep = np.arange(lo.shape[1])
        with np.errstate(all="ignore"):
            for _ in range(self.sweeps):
                for tape, clo, chi in self.tapes:
                    if not len(keep):
                        break
                    dead = self._revise(tape, clo, chi, lo, hi)
                    if dead.any():
                        lo, hi, keep = lo[:, ~dead], hi[:, ~dead], keep[~dead]
        return np.ascontiguousarray(lo.T), np.ascontiguousarray(hi.T), keep

    def smear(self, lo, hi) -> np.ndarray:
        """Per box, the coordinate to bisect: the largest ``max_i |∂f_i/∂x_j| w_j`` over the box
        (the smear heuristic; the widest coordinate relative to the domain where the Jacobian is not
        finite). A choice only: what is proven does not depend on it."""
        n = len(lo)
        with np.errstate(all="ignore"):
            jl, jh = self.jac(lo, hi)
            mag = np.maximum(np.abs(jl), np.abs(jh))
            rows, cols = zip(*self.jac_at)
            M = np.zeros((n, self.neq, self.d))
            M[:, rows, cols] = mag
            s = np.max(M, axis=1) * (hi - lo)
        rel = (hi - lo) / self.w0
        bad = ~np.all(np.isfinite(s), axis=1) | ~np.any(s > 0, axis=1)
        return np.where(bad, np.argmax(rel, axis=1), np.argmax(np.where(np.isfinite(s), s, 0.0), axis=1))

    def _survivors(self, lo, hi, owner, rescue):
        """The boxes (and their owners) that no test proves empty: the natural extension first (the
        cheapest), then the projection, the centred form and ``rescue`` on what is left; in blocks
        of ``BLOCK`` boxes, whose arrays stay in the processor's cache (1.5x faster than whole
        batches of 400 000 slabs)."""
        keep = []
        for s in range(0, len(lo), BLOCK):
            l, h, o = lo[s:s + BLOCK], hi[s:s + BLOCK], owner[s:s + BLOCK]
            ex = self.natural_excluded(l, h)
            l, h, o = l[~ex], h[~ex], o[~ex]
            l, h, kept = self.contract(l, h)
            o = o[kept]
            ex = self.centred_excluded(l, h)
            l, h, o = l[~ex], h[~ex], o[~ex]
            if rescue is not None and len(l):
                ex = rescue(l, h)
                l, h, o = l[~ex], h[~ex], o[~ex]
            keep.append((l, h, o))
        if not keep:
            return lo, hi, owner
        return tuple(np.concatenate(k) for k in zip(*keep))

    def prove(self, lo, hi, depth: int = MAX_SPLIT_DEPTH, rescue=None) -> np.ndarray:
        """Per box: proven free of solutions, by the projection on the box or on every piece of a
        bisection of its contraction (the coordinate of :meth:`smear`, at most ``depth`` levels). ``rescue(lo, hi)``, if given, settles pieces the tests leave by another argument
        (:class:`_InsideHolders`: the piece lies in a proven uniqueness box)."""
        n = len(lo)
        ok = np.ones(n, dtype=bool)
        owner = np.arange(n)
        for level in range(depth + 1):
            if not len(lo):
                break
            self.pieces += len(lo)
            lo, hi, owner = self._survivors(lo, hi, owner, rescue)
            if level == depth or len(lo) > MAX_PIECES // 2:
                ok[owner] = False
                break
            j = self.smear(lo, hi)
            rows = np.arange(len(lo))
            mid = lo[rows, j] + 0.5 * (hi[rows, j] - lo[rows, j])
            llo, lhi, rlo, rhi = lo.copy(), hi.copy(), lo.copy(), hi.copy()
            lhi[rows, j] = mid
            rlo[rows, j] = mid
            lo, hi, owner = np.concatenate([llo, rlo]), np.concatenate([lhi, rhi]), np.concatenate([owner, owner])
        return ok


class _InsideHolders:
    """``rescue`` for :meth:`_Excluder.prove`: per piece, whether it lies inside the uniqueness box
    ``U`` of a holder (a box Krawczyk proved, in arb, to hold exactly one zero, enclosed in ``Z``).
    Sound: such a piece holds no zero but, possibly, U's; where the piece meets ``Z`` the holder is
    recorded in ``touched`` and its zero is accounted for like a COVERED leaf's (listed, or proven
    not an equilibrium), so no zero is dropped."""

    def __init__(self, holders: list):
        self.holders = holders
        self.touched: set[int] = set()

    def __call__(self, lo, hi) -> np.ndarray:
        done = np.zeros(len(lo), dtype=bool)
        for h, H in enumerate(self.holders):
            (ulo, uhi), (zlo, zhi) = H["U"], H["Z"]
            inside = ~done & np.all(lo >= ulo, axis=1) & np.all(hi <= uhi, axis=1)
            if not inside.any():
                continue
            if np.any(inside & np.all(lo <= zhi, axis=1) & np.all(zlo <= hi, axis=1)):
                self.touched.add(h)
            done |= inside
        return done


def _slabs(Blo, Bhi, Clo, Chi):
    """The region ``B ∖ C`` of each box, in slabs ``(lo, hi, owner)``: along coordinate j the parts
    below and above ``C_j``, with the coordinates before j restricted to ``C`` (so that the slabs
    and C cover B)."""
    n, d = Blo.shape
    los, his, owners = [], [], []
    for j in range(d):
        for below in (True, False):
            sel = np.flatnonzero(Clo[:, j] > Blo[:, j]) if below else np.flatnonzero(Chi[:, j] < Bhi[:, j])
            if not sel.size:
                continue
            lo, hi = Blo[sel].copy(), Bhi[sel].copy()
            lo[:, :j], hi[:, :j] = Clo[sel, :j], Chi[sel, :j]
            if below:
                hi[:, j] = Clo[sel, j]
            else:
                lo[:, j] = Chi[sel, j]
            los.append(lo)
            his.append(hi)
            owners.append(sel)
    if not los:
        return np.empty((0, d)), np.empty((0, d)), np.empty(0, dtype=np.int64)
    return np.concatenate(los), np.concatenate(his), np.concatenate(owners)


# ----------------------------------------------------------------------------
# reading boxes
# ----------------------------------------------------------------------------

def _box(data, d: int, where: str):
    lo = np.array(read_hex_vector(read_field(data, "lo", where), d, f"{where}.lo"))
    hi = np.array(read_hex_vector(read_field(data, "hi", where), d, f"{where}.hi"))
    if np.any(lo > hi):
        raise CertificateError(f"{where}: empty box (lo > hi)")
    return lo, hi


def _inside(alo, ahi, blo, bhi) -> bool:
    return bool(np.all(blo <= alo) and np.all(ahi <= bhi))


def _meets(alo, ahi, blo, bhi) -> bool:
    return bool(np.all(alo <= bhi) and np.all(blo <= ahi))


def _fmt_set(taut) -> str:
    return "{" + ",".join(str(i) for i in taut) + "}"


# ----------------------------------------------------------------------------
# the domain: does it hold every equilibrium?
# ----------------------------------------------------------------------------

def _domain_holds(robot: dict, names: list[str], extra: dict, mode: str, lo, hi) -> str:
    """'' if the box ``[lo, hi]`` contains every solution of the set's system in the robot's
    search space (points within their cable's reach, tensions in range), else why not."""
    A, rho = robot["A"], robot["rho"]
    idx = {n: k for k, n in enumerate(names)}
    items, checks = [], []
    for i in range(robot["m"]):
        for c, axis in zip("xyz", range(3)):
            k = idx[f"{c}{i + 1}"]
            items += [(str(A[i][axis] - rho[i]), "domain"), (str(A[i][axis] + rho[i]), "domain")]
            checks.append((k, len(items) - 2, len(items) - 1))
    vals = arb_constants(items)
    for k, a, b in checks:
        if not (arb(lo[k]) <= vals[a] and vals[b] <= arb(hi[k])):
            return f"the domain of {names[k]} does not contain the cable's reach"
    tv = [n for n in names if n.startswith("tau") or (n.startswith("u") and n != "u0")]
    if mode == "bounded":
        t = robot["tension"]
        if t is None:
            return "bounded tensions without a tension range in the robot"
        tl, th = arb_constants([(str(t[0]), "robot.tension"), (str(t[1]), "robot.tension")])
        for n in tv:
            if not (arb(lo[idx[n]]) <= tl and th <= arb(hi[idx[n]])):
                return f"the domain of {n} does not contain the tension range"
    else:
        low = -1.0 if mode == "homogeneous-signed" else 0.0
        for n in tv:
            if not (lo[idx[n]] <= low and hi[idx[n]] >= 1.0):
                return f"the domain of {n} does not contain [{low:g}, 1]"
        if not (lo[idx["u0"]] <= 0.0 and hi[idx["u0"]] >= 1.0):
            return "the domain of u0 does not contain [0, 1]"
    if extra["g_affine"]:
        # G = G(points) with |G - B_i| = |g - b_i|: a bound of G holds if it is beyond the natural
        # extension of G over the points' box, or beyond B_i's bound plus that distance for some i
        P, g = robot["P"], robot["g"]
        pts = [s for s in names if s[0] in "xyz"]
        prog = IntervalProgram(list(extra["G"]), [sympy.Symbol(s) for s in pts])
        pl = np.array([lo[idx[s]] for s in pts])[None]
        ph = np.array([hi[idx[s]] for s in pts])[None]
        nlo, nhi = prog(pl, ph)
        dist = arb_constants([(str(sympy.sqrt((g - P[i]).dot(g - P[i]))), "robot.point") for i in range(robot["m"])])
        for axis, c in enumerate(("gx", "gy", "gz")):
            k = idx[c]
            ok_lo = nlo[0, axis] >= lo[k] or any(
                arb(lo[idx[f"{'xyz'[axis]}{i + 1}"]]) - dist[i] >= arb(lo[k]) for i in range(robot["m"]))
            ok_hi = nhi[0, axis] <= hi[k] or any(
                arb(hi[idx[f"{'xyz'[axis]}{i + 1}"]]) + dist[i] <= arb(hi[k]) for i in range(robot["m"]))
            if not (ok_lo and ok_hi):
                return f"the domain of {c} is not proven to hold the load point"
    return ""


# ----------------------------------------------------------------------------
# one taut set of 2 or more cables
# ----------------------------------------------------------------------------

class _SetCheck:
    def __init__(self):
        self.fails: list[str] = []
        self.complete = True
        self.equilibria = 0
        self.stable_claimed = 0
        self.lines: list[str] = []


def _check_subset(robot: dict, prob: dict, where: str) -> _SetCheck:
    out = _SetCheck()
    m = robot["m"]
    taut = read_field(prob, "taut", where)
    mode = read_field(prob, "tension_mode", where)
    if mode not in ("bounded", "homogeneous", "homogeneous-signed"):
        raise CertificateError(f"{where}.tension_mode: unknown mode {mode!r}")
    want_mode = ("bounded" if robot["tension"] is not None else
                 "homogeneous-signed" if robot["sign_free"] else "homogeneous")
    if mode != want_mode:
        out.fails.append(f"tension mode {mode} is not the robot's ({want_mode})")
        return out
    triple = read_field(prob, "triple", where)
    if (not isinstance(triple, list) or len(triple) != 3 or len(set(map(str, triple))) != 3
            or not all(isinstance(t, int) and not isinstance(t, bool) and 1 <= t <= m for t in triple)):
        raise CertificateError(f"{where}.triple: expected 3 distinct cable numbers")
    tri = tuple(t - 1 for t in triple)
    P = robot["P"]
    n = _cross(P[tri[1]] - P[tri[0]], P[tri[2]] - P[tri[0]])
    if all(sympy.simplify(c) == 0 for c in n):
        out.fails.append(f"the triple {triple} of platform anchors is collinear")
        return out
    names, eqs, slack, tensions, extra = derive_equations(robot, tuple(t - 1 for t in taut), tri, mode)
    cert_names = read_field(prob, "variables", where)
    if cert_names != names:
        out.fails.append("the certificate's variables are not those of the robot's system")
        return out
    syms = {s: sympy.Symbol(s) for s in names}
    texts = read_field(prob, "equations", where)
    stexts = read_field(prob, "slack", where)
    if not isinstance(texts, list) or not isinstance(stexts, list):
        raise CertificateError(f"{where}.equations: expected lists of equations")
    if len(texts) != len(eqs) or len(stexts) != len(slack):
        out.fails.append("the certificate's equations are not those of the robot's system (count)")
        return out
    for k, (t, e) in enumerate(zip(texts + stexts, eqs + slack)):
        c = parse_expression(t, syms, f"{where}.equations[{k}]")
        if sympy.expand(c - e) != 0:
            out.fails.append(f"equation {k + 1} of the certificate is not the robot's")
            return out
    symbols = [syms[s] for s in names]
    d = len(names)
    dlo, dhi = _box(read_field(prob, "domain", where), d, f"{where}.domain")
    why = _domain_holds(robot, names, extra, mode, dlo, dhi)
    if why:
        out.fails.append(why)
        return out
    try:
        t = decode_cover(read_field(prob, "tree", where), d)
    except CertificateError:
        raise                   # a malformed stream is a malformed file (exit 2), not a failed claim
    except ValueError as exc:
        # a tree that is cut or has a node too many is not a cover: the claim fails
        out.fails.append(f"the cover tree is not a tree ({exc})")
        return out
    Blo, Bhi, Clo, Chi = rebuild_boxes(t, dlo, dhi)
    codes = t["codes"]
    if not (np.all(np.isfinite(Blo)) and np.all(np.isfinite(Bhi)) and np.all(Blo <= Bhi)):
        # a cut outside its box (or not a number) would leave part of the box uncovered
        out.fails.append("the cover tree makes a box that is not a box (a cut outside its node's box)")
        return out
    boxed = np.isin(codes, WITH_BOX)
    split = codes == SPLIT
    if np.any(Clo[split] < Blo[split]) or np.any(Chi[split] > Bhi[split]) or np.any(Clo[boxed] > Chi[boxed]):
        out.fails.append("a contracted box of the tree is not inside its node's box")
        return out
    # a leaf's own box may stick out of the node's: what is proven about the node is B ∖ C and the
    # leaf's claim on C (clipped to B for the slabs)
    Klo, Khi = np.maximum(Clo, Blo), np.minimum(Chi, Bhi)
    apart = boxed & np.any(Klo > Khi, axis=1)
    if apart.any():
        out.fails.append(f"{int(apart.sum())} leaves whose box misses their node's box")
        return out
    w0 = np.where(dhi - dlo > 0, dhi - dlo, 1.0)
    ex = _Excluder(eqs, slack, symbols, w0)
    lazy: dict = {}

    def arbsys() -> ArbSystem:
        # built on first use: a set with no root, uniqueness box or Krawczyk leaf needs no arb system
        if "arb" not in lazy:
            lazy["arb"] = ArbSystem(eqs, symbols)
        return lazy["arb"]
    counts = {NAMES[c]: int(np.sum(codes == c)) for c in range(len(NAMES))}

    # 2. zero holders: ROOT leaves, the uniqueness boxes, the equilibria and slack boundaries
    holders = []        # dict(U=(lo, hi), Z=(lo, hi), kind, ref)

    def krawczyk(lo, hi):
        pr = arbsys().krawczyk_check(lo, hi)
        return pr.proven, (np.maximum(np.asarray(pr.k_lo, float), lo), np.minimum(np.asarray(pr.k_hi, float), hi))

    root_leaf = {}
    for i in np.flatnonzero(codes == ROOT):
        ok, Z = krawczyk(Clo[i], Chi[i])
        if not ok:
            out.fails.append(f"root leaf {int(i)}: Krawczyk test not proven in arb")
            continue
        root_leaf[int(i)] = len(holders)
        holders.append({"U": (Clo[i], Chi[i]), "Z": Z, "kind": "leaf"})
    ubox = read_field(prob, "uniqueness_boxes", where)
    if not isinstance(ubox, list):
        raise CertificateError(f"{where}.uniqueness_boxes: expected a list")
    aux_holder = []
    for k, b in enumerate(ubox):
        lo, hi = _box(b, d, f"{where}.uniqueness_boxes[{k}]")
        ok, Z = krawczyk(lo, hi)
        aux_holder.append(len(holders) if ok else -1)
        if ok:
            holders.append({"U": (lo, hi), "Z": Z, "kind": "aux"})
    listed = []
    for key, kind in (("equilibria", "equilibrium"), ("slack_boundaries", "boundary")):
        items = read_field(prob, key, where)
        if not isinstance(items, list):
            raise CertificateError(f"{where}.{key}: expected a list")
        for k, e in enumerate(items):
            U = _box(read_field(e, "unique", f"{where}.{key}[{k}]"), d, f"{where}.{key}[{k}].unique")
            E = _box(read_field(e, "exist", f"{where}.{key}[{k}]"), d, f"{where}.{key}[{k}].exist")
            okU, _ = krawczyk(*U)
            okE, Z = krawczyk(*E)
            if not (okU and okE and _inside(*E, *U)):
                out.fails.append(f"{kind} {k + 1}: existence and uniqueness not proven in arb")
                continue
            listed.append(len(holders))
            holders.append({"U": U, "Z": Z, "kind": kind, "k": k, "data": e})
    # 1. what contraction removed, and the EMPTY leaves
    slo, shi, sown = _slabs(Blo[boxed], Bhi[boxed], Klo[boxed], Khi[boxed])
    # a piece the tests cannot empty may still lie inside a proven uniqueness box U: it holds at
    # most U's one zero, which is then accounted for like a COVERED leaf's (it must be listed or
    # proven not an equilibrium); this settles slabs that touch a root (the zero on C's face)
    inside_u = _InsideHolders(holders)
    bad = ~ex.prove(slo, shi, rescue=inside_u)
    if bad.any():
        out.fails.append(f"{int(bad.sum())} slabs removed by contraction not proven empty "
                         f"(bisected {MAX_SPLIT_DEPTH} levels)")
    empty = np.flatnonzero(codes == EMPTY)
    bad = ~ex.prove(Blo[empty], Bhi[empty], rescue=inside_u)
    if bad.any():
        out.fails.append(f"{int(bad.sum())} leaves not proven empty (bisected {MAX_SPLIT_DEPTH} levels)")
    kempty = np.flatnonzero(codes == KEMPTY)
    kbad = kempty[~ex.prove(Klo[kempty], Khi[kempty])]
    still = [i for i in kbad if not arbsys().krawczyk_check(Clo[i], Chi[i]).no_zero]
    if still:
        out.fails.append(f"{len(still)} Krawczyk-empty leaves not proven empty")
    # classes of holders proven to hold the same zero (Z_h inside U_h')
    parent = list(range(len(holders)))

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a
    for a, b in itertools.permutations(range(len(holders)), 2):
        if _inside(*holders[a]["Z"], *holders[b]["U"]):
            parent[find(a)] = find(b)
    # 3. the leaves that hold a zero: which classes they refer to
    referenced = set(find(h) for h in root_leaf.values()) | set(find(h) for h in inside_u.touched)
    aux_nodes = np.flatnonzero(np.isin(codes, (COVERED, SETTLED)))
    for i, a in zip(aux_nodes, t["aux"]):
        if not 0 <= a < len(aux_holder) or aux_holder[a] < 0:
            out.fails.append(f"leaf {int(i)}: refers to a uniqueness box that is not proven")
            continue
        h = holders[aux_holder[a]]
        if not _inside(Clo[i], Chi[i], *h["U"]):
            out.fails.append(f"leaf {int(i)}: not inside the uniqueness box it refers to")
            continue
        if _meets(Clo[i], Chi[i], *h["Z"]):
            referenced.add(find(aux_holder[a]))
    und = np.flatnonzero(codes == UNDECIDED)
    opn = np.flatnonzero(codes == OPEN)
    vol = float(np.sum(np.prod((Chi[und] - Clo[und]) / w0, axis=1)) + np.sum(np.prod((Bhi[opn] - Blo[opn]) / w0, axis=1)))
    if len(und) or len(opn):
        out.complete = False
    # 4. every zero the leaves may hold is accounted for
    sprog = IntervalProgram(slack, symbols) if slack else None
    tprog = IntervalProgram([tensions[i - 1] for i in taut], symbols)
    listed_class: dict[int, int] = {}
    for h in listed:
        c = find(h)
        if c in listed_class:
            out.fails.append(f"{holders[h]['kind']} {holders[h]['k'] + 1}: the same zero is listed twice")
        listed_class[c] = h
    unaccounted = 0
    for c in referenced:
        if c in listed_class:
            continue
        Z = holders[c]["Z"]
        if not _meets(*Z, dlo, dhi):
            continue
        if sprog is not None and np.any(sprog(Z[0][None], Z[1][None])[0] >= 0):
            continue        # a slack cable at or beyond its length: not an equilibrium of this set
        unaccounted += 1
    if unaccounted:
        out.fails.append(f"{unaccounted} zeros in the domain are neither listed nor proven not to be equilibria")
    # distinct zeros: the listed ones pairwise proven apart
    for a, b in itertools.combinations(listed, 2):
        ha, hb = holders[a], holders[b]
        if not (not _meets(*ha["Z"], *hb["U"]) or not _meets(*hb["Z"], *ha["U"]) or not _meets(*ha["Z"], *hb["Z"])):
            out.fails.append(f"{ha['kind']} {ha['k'] + 1} and {hb['kind']} {hb['k'] + 1}: not proven distinct")
    eq_count, bd_count, stable, stable_bad = 0, 0, 0, 0
    stab = None
    for h in listed:
        H = holders[h]
        Z = H["Z"]
        label = f"{H['kind']} {H['k'] + 1}"
        if not _inside(*Z, dlo, dhi):
            out.fails.append(f"{label}: not proven inside the domain")
            continue
        if sprog is not None and not np.all(sprog(Z[0][None], Z[1][None])[1] < 0):
            out.fails.append(f"{label}: slack cables not proven slack")
            continue
        tlo, thi = tprog(Z[0][None], Z[1][None])
        if not np.all(np.isfinite(tlo) & np.isfinite(thi)):
            out.fails.append(f"{label}: tensions not proven finite")
            continue
        if mode != "homogeneous-signed" and not np.all(tlo >= 0) and H["kind"] == "equilibrium":
            out.fails.append(f"{label}: tensions not proven nonnegative")
            continue
        if H["kind"] == "boundary":
            zc = read_field(H["data"], "zero_tension_cable", label)
            if zc not in taut or not (tlo[0, taut.index(zc)] <= 0 <= thi[0, taut.index(zc)]):
                out.fails.append(f"{label}: the tension of cable {zc} is proven nonzero")
                continue
            bd_count += 1
        else:
            if mode == "bounded" and not np.all(tlo > 0):
                # a tension that may be 0 is the end of a smaller set's family, not of this set
                out.fails.append(f"{label}: a tension not proven positive (listed as an equilibrium)")
                continue
            eq_count += 1
            if stab is None:        # built for the first equilibrium (the KKT matrix is sympy work)
                stab = _Stability(robot, tuple(i - 1 for i in taut), extra, tensions, symbols)
            proven, claimed = stab(*Z), H["data"].get("stable")
            if claimed is not None and claimed is not proven:
                out.fails.append(f"{label}: claimed stable={claimed}, proven {proven}")
                stable_bad += 1
            stable += proven is True
    out.equilibria, out.stable_claimed = eq_count, stable
    # 5. the claims
    claims = read_field(prob, "claims", where)
    if read_field(claims, "equilibria", f"{where}.claims") != eq_count:
        out.fails.append(f"claims {claims.get('equilibria')!r} equilibria, {eq_count} proven")
    if read_field(claims, "complete", f"{where}.claims") is True and (not out.complete or out.fails):
        out.fails.append("claims complete, not proven complete")
    out.complete = out.complete and not out.fails
    cover = ("the domain is covered" if out.complete else
             f"the domain is NOT covered ({len(und)} undecided, {len(opn)} open leaves; "
             f"relative volume {vol:.3g})")
    noun = f"{eq_count} equilibri{'um' if eq_count == 1 else 'a'}"
    count = f"exactly {noun}" if out.complete else f"{noun} proven (others may lie in what is not covered)"
    out.lines.append(f"taut set {_fmt_set(taut)}: {cover}; {count}"
                     f" ({stable} stable, re-proven)"
                     + (f", {bd_count} slack boundar{'y' if bd_count == 1 else 'ies'}" if bd_count else "")
                     + f" [{counts['split'] + sum(counts[k] for k in NAMES if k != 'split')} nodes, "
                       f"{len(slo)} slabs, {ex.pieces} boxes tested]")
    return out


# ----------------------------------------------------------------------------
# stability: the inertia of the reduced Hessian, re-proven
# ----------------------------------------------------------------------------

def _skew3(v) -> sympy.Matrix:
    return sympy.Matrix([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def _kkt_matrix(robot: dict, taut: tuple, extra: dict, tensions: list) -> tuple[sympy.Matrix, list]:
    """The bordered KKT matrix ``K = [[H, G], [Gᵀ, 0]]`` of the taut set (sympy, in the set's
    variables) and the multipliers ``μ_i = τ_i / ρ_i``, derived here from the robot: potential
    ``−F·x_G``, constraints ``½(|s_i|² − ρ_i²) ≤ 0`` with ``s_i = B_i − A_i``, local coordinates
    ``v = (δG, θ)``, ``r_i = B_i − G``, ``J_i = [I, −[r_i]×]``: ``G = [s_i ; r_i × s_i]`` and
    ``H = Σ μ_i (J_iᵀ J_i + blockdiag(0, ½(s_i r_iᵀ + r_i s_iᵀ) − (s_i·r_i) I))`` (PROBLEMS.md §4.5)."""
    Gp, B, A, rho = extra["G"], extra["points"], robot["A"], robot["rho"]
    H = sympy.zeros(6, 6)
    cols, mus = [], []
    for i in taut:
        r, sv = B[i] - Gp, B[i] - A[i]
        mu = tensions[i] / rho[i]
        J = sympy.Matrix.hstack(sympy.eye(3), -_skew3(r))
        S = sympy.zeros(6, 6)
        S[3:, 3:] = (sv * r.T + r * sv.T) / 2 - sv.dot(r) * sympy.eye(3)
        H += mu * (J.T * J + S)
        cols.append(sympy.Matrix.vstack(sv, r.cross(sv)))
        mus.append(mu)
    Gm = sympy.Matrix.hstack(*cols)
    k = len(taut)
    K = sympy.zeros(6 + k, 6 + k)
    K[:6, :6], K[:6, 6:], K[6:, :6] = H, Gm, Gm.T
    return K, mus


def _inertia_arb(Kb: list, n: int) -> tuple[int, int] | None:
    """``(n_pos, n_neg)`` of every symmetric matrix in the arb enclosure ``Kb`` (n×n, row-major),
    or None. With V the float eigenvectors of K's midpoint, ``M = Vᵀ K V`` is enclosed in arb; if
    every Gershgorin disc of M (centre ``M_ii``, radius ``Σ_{j≠i} |M_ij|``) misses 0, M is
    nonsingular (so V is, and by Sylvester's law of inertia M and K have the same inertia), and
    the discs on each side of 0 hold as many eigenvalues as there are discs (Gershgorin's
    continuity argument: the two sides' unions are disjoint)."""
    mid = np.array([[float(Kb[a * n + b].mid()) for b in range(n)] for a in range(n)])
    if not np.all(np.isfinite(mid)):
        return None
    _, V = np.linalg.eigh(0.5 * (mid + mid.T))
    Va = [[arb(float(V[a, b])) for b in range(n)] for a in range(n)]
    KV = [[sum((Kb[a * n + c] * Va[c][b] for c in range(n)), arb(0)) for b in range(n)] for a in range(n)]
    pos = neg = 0
    for i in range(n):
        row = [sum((Va[c][i] * KV[c][j] for c in range(n)), arb(0)) for j in range(n)]
        rad = sum((abs(row[j]) for j in range(n) if j != i), arb(0))
        if row[i] - rad > 0:
            pos += 1
        elif row[i] + rad < 0:
            neg += 1
        else:
            return None
    return pos, neg


class _Stability:
    """Per equilibrium, its stability re-proven over its existence enclosure ``Z`` (every point of
    it, hence the equilibrium): ``True`` (strict local minimum of the potential: every ``μ_i > 0``
    and the reduced Hessian positive definite, i.e. the KKT inertia is ``(6, k)``, Gould 1985),
    ``False`` (every ``μ_i > 0`` and a negative eigenvalue of the reduced Hessian: inertia with more
    than k negative), or ``None`` (not provable here: a multiplier not proven positive, more than 6
    taut cables, or the inertia not proven)."""

    def __init__(self, robot: dict, taut: tuple, extra: dict, tensions: list, symbols: list):
        self.k = len(taut)
        self.prog = None
        if self.k <= 6:
            K, mus = _kkt_matrix(robot, taut, extra, tensions)
            self.n = 6 + self.k
            self.prog = ArbProgram(list(K) + mus, symbols, F_STRICT)

    def __call__(self, lo, hi) -> bool | None:
        if self.prog is None:
            return None
        xs = [arb(float(a)).union(arb(float(b))) for a, b in zip(lo, hi)]
        vals = self.prog(xs)
        n = self.n
        Kb, mus = vals[:n * n], vals[n * n:]
        if not all(v.is_finite() for v in vals) or not all(m > 0 for m in mus):
            return None
        inertia = _inertia_arb(Kb, n)
        if inertia is None or inertia[1] < self.k or inertia[0] < self.k:
            return None
        return inertia[1] == self.k


# ----------------------------------------------------------------------------
# single-cable sets: the family in closed form
# ----------------------------------------------------------------------------

def _rotation_to(a: sympy.Matrix, b: sympy.Matrix) -> sympy.Matrix:
    """A rotation taking the unit vector ``a`` to the unit vector ``b`` (exact)."""
    c = sympy.simplify(a.dot(b))
    if sympy.simplify(c + 1) == 0:          # opposite: a half turn about an axis normal to a
        e = sympy.Matrix([1, 0, 0]) if sympy.simplify(a[0] ** 2 - 1) != 0 else sympy.Matrix([0, 1, 0])
        k = _cross(a, e)
        k = k / sympy.sqrt(k.dot(k))
        return 2 * k * k.T - sympy.eye(3)
    v = _cross(a, b)
    V = sympy.Matrix([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return sympy.eye(3) + V + V * V / (1 + c)


def _check_single(robot: dict, prob: dict, where: str) -> _SetCheck:
    """Taut set {i}: cable i along the load, the load point on its line (below or above the
    anchor), the platform turning freely about it: where is every other cable slack?"""
    out = _SetCheck()
    taut = read_field(prob, "taut", where)
    i = taut[0] - 1
    A, P, rho, F, g = robot["A"], robot["P"], robot["rho"], robot["F"], robot["g"]
    Fn = sympy.sqrt(F.dot(F))
    f = F / Fn
    claims = read_field(prob, "claims", where)
    claimed = read_field(claims, "families", f"{where}.claims")
    t = robot["tension"]
    in_range = True
    if t is not None:
        tl, th, fv = arb_constants([(str(t[0]), "robot.tension"), (str(t[1]), "robot.tension"), (str(Fn), "robot.force")])
        if fv < tl or fv > th:
            in_range = False
        elif not (tl <= fv <= th):
            out.fails.append("the tension |F| against the range: not decided")
            return out
    r = g - P[i]
    if all(sympy.simplify(c) == 0 for c in r):
        out.complete = False
        out.lines.append(f"taut set {_fmt_set(taut)}: the load point at the cable's anchor (three-parameter "
                         f"family): not re-proven by this checker")
        if read_field(claims, "complete", f"{where}.claims") is True:
            out.fails.append("a three-parameter family: not re-proven by this checker")
        return out
    families, pieces_total, undecided = 0, 0, 0
    if in_range:
        rn = sympy.sqrt(r.dot(r))
        Bi = A[i] + rho[i] * f
        for sign in (1, -1):        # the load point below the cable's end (hanging) or above it
            R0 = _rotation_to(r / rn, sign * f)
            # |B_k(θ) − A_k|² − ρ_k² = α + β cos θ + γ sin θ, R(θ) = rotation by θ about f, then R0
            coefs = []
            for k in range(robot["m"]):
                if k == i:
                    continue
                w = R0 * (P[k] - P[i])
                wpar = f * f.dot(w)
                wperp = w - wpar
                wcross = _cross(f, w)
                c0 = Bi + wpar - A[k]
                alpha = c0.dot(c0) + wperp.dot(wperp) - rho[k] ** 2
                beta = 2 * c0.dot(wperp)
                gamma = 2 * c0.dot(wcross)
                coefs.append([sympy.simplify(alpha), sympy.simplify(beta), sympy.simplify(gamma)])
            adm, und = _admissible_angles(coefs)
            pieces_total += adm
            undecided += und
            families += adm > 0
    if undecided:
        out.complete = False
        out.fails.append(f"{undecided} pieces of the family's angle not decided")
    if claimed != families:
        out.fails.append(f"claims {claimed!r} families, {families} proven to have admissible poses")
    out.complete = out.complete and not out.fails
    out.lines.append(f"taut set {_fmt_set(taut)}: " + ("the family's angle is covered" if out.complete else "NOT covered")
                     + f"; {families} famil{'y' if families == 1 else 'ies'} with admissible poses"
                     + ("" if in_range else " (|F| outside the tension range)"))
    return out


def _admissible_angles(coefs, max_depth: int = 14) -> tuple[int, int]:
    """Bisect θ ∈ [0, 2π] in arb: ``(pieces where every cable is proven slack, pieces undecided)``;
    a piece is excluded where some cable is proven at or beyond its length."""
    with working_precision(128):
        vals = arb_constants([(str(c), "family") for row in coefs for c in row])
        rows = [vals[3 * k:3 * k + 3] for k in range(len(coefs))]
        two_pi = 2 * arb.pi()
        todo = [(arb(0), two_pi, 0)]
        admissible = undecided = 0
        while todo:
            a, b, depth = todo.pop()
            th = a.union(b)
            gs = [al + be * th.cos() + ga * th.sin() for al, be, ga in rows]
            if any(gv >= 0 for gv in gs):
                continue
            if all(gv < 0 for gv in gs):
                admissible += 1
                continue
            if depth >= max_depth:
                undecided += 1
                continue
            mid = (a + b) / 2
            todo += [(a, mid, depth + 1), (mid, b, depth + 1)]
    return admissible, undecided


def _not_recorded(prob: dict, where: str) -> _SetCheck:
    """A set the solver decided in a closed form this checker does not know: nothing re-proven."""
    out = _SetCheck()
    out.complete = False
    taut = prob["taut"]
    out.lines.append(f"taut set {_fmt_set(taut)}: decided by the solver ({prob['not_recorded']}), "
                     f"not re-proven by this checker")
    claims = read_field(prob, "claims", where)
    if read_field(claims, "complete", f"{where}.claims") is True:
        out.fails.append("claimed complete; its closed form is not re-proven by this checker")
    return out


# ----------------------------------------------------------------------------
# the certificate
# ----------------------------------------------------------------------------

def verify_dgp(data: dict) -> Verification:
    """Re-prove a ``dgp`` certificate (module docstring); ``ok`` only if every claim holds."""
    check_kind_version(data, DGP_KIND, 1)
    robot = _read_robot(read_field(data, "robot", ""))
    problems = read_field(data, "problems", "")
    meta = read_field(data, "meta", "")
    if not isinstance(problems, list) or not problems:
        raise CertificateError("problems: expected a non-empty list")
    m = robot["m"]
    lines, fails = [], []
    seen: list = []
    total_eq, total_stable, all_complete = 0, 0, True
    for p, prob in enumerate(problems):
        where = f"problems[{p}]"
        taut = read_field(prob, "taut", where)
        if (not isinstance(taut, list) or not taut or len(set(map(str, taut))) != len(taut) or taut != sorted(taut)
                or not all(isinstance(c, int) and not isinstance(c, bool) and 1 <= c <= m for c in taut)):
            raise CertificateError(f"{where}.taut: expected increasing cable numbers in [1, {m}]")
        if taut in seen:
            fails.append(f"taut set {_fmt_set(taut)} appears twice")
            continue
        seen.append(taut)
        with working_precision(128):
            if "not_recorded" in prob:
                res = _not_recorded(prob, where)
            elif len(taut) == 1:
                res = _check_single(robot, prob, where)
            else:
                res = _check_subset(robot, prob, where)
        lines.extend(res.lines)
        fails.extend(f"taut set {_fmt_set(taut)}: {f}" for f in res.fails)
        total_eq += res.equilibria
        total_stable += res.stable_claimed
        all_complete &= res.complete
    spec = read_field(meta, "taut_sets", "meta")
    every = [list(s) for k in range(m, 0, -1) for s in itertools.combinations(range(1, m + 1), k)]
    if spec == "all":
        missing = [s for s in every if s not in seen]
        if missing:
            fails.append(f"{len(missing)} taut sets missing (first {_fmt_set(missing[0])})")
            all_complete = False
    if read_field(meta, "complete", "meta") is True and not all_complete:
        fails.append("meta.complete: claims a complete answer, not proven")
    if meta.get("equilibria", total_eq) != total_eq:
        fails.append(f"meta.equilibria: claims {meta.get('equilibria')!r}, {total_eq} proven")
    ok = not fails
    lines.extend("  " + f for f in fails[:20])
    lines.append(f"{len(seen)} taut sets{' (every one)' if spec == 'all' else ''}: "
                 + ("every domain covered" if all_complete else "NOT every domain covered")
                 + f"; {'exactly' if all_complete else 'at least'} {total_eq} equilibria ({total_stable} stable, re-proven); "
                 + ("all claims hold" if ok else "NOT all claims hold"))
    return Verification(ok, lines)


register_kind(DGP_KIND, verify_dgp)
