#!/usr/bin/env python
"""Peer comparison: the all-taut DGP of a CDPR solved with Codac 2 (benchmark only).

``solve_with_codac(equations, symbols, lo, hi, eps, time_limit)`` converts a square
polynomial system given as sympy expressions (each ``= 0``) into one Codac
``AnalyticFunction`` s (blocks of <= 10 equations, a Codac 2.1.2 Python limit; by
walking the sympy tree; constants that are not exact binary floats become tight
outward-rounded ``Interval`` s) and runs a branch-and-prune with the strongest
contractors Codac 2 offers from Python for this problem:

* ``CtcInverse(f_k, [0]^m, with_centered_form=True)`` per block, intersected
  (``CtcInter``) -- Codac's forward-backward (HC4-revise over the expression DAG)
  combined with its centered-form (mean value, Jacobian-based) step, iterated by
  ``CtcFixpoint(., ratio)``;
* a preconditioned interval Newton step assembled from Codac primitives, since
  Codac 2 has no ``CtcNewton``: ``A = f.diff(X)`` (interval Jacobian by Codac's AD),
  ``b = -f(mid X)``, preconditioned by the float inverse of ``mid A``, then
  ``CtcGaussSeidel()`` contracts ``PA (x - mid X) = Pb``; ``m + d`` strictly inside
  ``X`` proves a unique solution (see ``_Newton`` for why not ``CtcLinearPrecond``);
* the two alternate until a box shrinks by less than ``ratio`` of its width.

Bisection is largest-first (``IntervalVector.bisect_largest``, Codac's default split
ratio 0.49), depth first, down to ``eps`` (max width).  A box proven by Newton is a
solution and is not bisected further.  Solution boxes (proven or eps-small) that touch
are merged before their midpoints are reported.

Run on the Berti et al. (2012) example 1 problem::

    nice -n 10 python benchmarks/codac_dgp.py --out /tmp/codac_dgp.json
    python benchmarks/codac_dgp.py --time-limit 60 --timing-only
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from fractions import Fraction

import numpy as np
import sympy as sp

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

try:
    import codac
except ImportError as exc:  # pragma: no cover - benchmark-only extra
    raise ImportError("benchmarks/codac_dgp.py needs Codac 2: pip install 'intervalcdpr[bench]'") from exc

_EXACT_INT = 2 ** 53


# --------------------------------------------------------------------------- sympy -> Codac
def _const(value) -> "codac.Interval":
    """A tight Interval enclosing the sympy number ``value``."""
    value = sp.sympify(value)
    if value.is_Integer:
        p = int(value)
        if abs(p) <= _EXACT_INT:
            return codac.Interval(float(p))
        return codac.Interval(codac.prev_float(float(p)), codac.next_float(float(p)))
    if value.is_Rational:
        p, q = int(value.p), int(value.q)
        fr = Fraction(p, q)
        f = float(fr)
        if Fraction(f) == fr:                      # exact binary float (e.g. 225/4)
            return codac.Interval(f)
        if abs(p) <= _EXACT_INT and abs(q) <= _EXACT_INT:
            return codac.Interval(float(p)) / codac.Interval(float(q))   # outward rounded
        return codac.Interval(codac.prev_float(f), codac.next_float(f))
    if value.is_Float:
        f = float(value)
        if Fraction(f) == Fraction(*sp.Rational(value).as_numer_denom()):
            return codac.Interval(f)
        return codac.Interval(codac.prev_float(f), codac.next_float(f))
    if value.is_real is False:
        raise ValueError(f"non-real constant {value}")
    # algebraic / transcendental constant (sqrt(2), pi, ...): 50 digits then 1 ulp each side
    f = float(sp.N(value, 50))
    if not math.isfinite(f):
        raise ValueError(f"constant {value} does not evaluate to a finite float")
    return codac.Interval(codac.prev_float(f), codac.next_float(f))


_UNARY = {
    sp.sin: codac.sin, sp.cos: codac.cos, sp.tan: codac.tan, sp.exp: codac.exp, sp.log: codac.log,
    sp.asin: codac.asin, sp.acos: codac.acos, sp.atan: codac.atan, sp.sinh: codac.sinh,
    sp.cosh: codac.cosh, sp.tanh: codac.tanh, sp.Abs: codac.abs,
}


def sympy_to_codac(expr, var_map: dict):
    """Codac ScalarExpr (or Interval for constants) of the sympy expression ``expr``.

    ``var_map`` maps each sympy Symbol to a Codac scalar expression (e.g. ``x[i]``).
    """
    if expr.is_Symbol:
        try:
            return var_map[expr]
        except KeyError as exc:
            raise ValueError(f"unknown symbol {expr}") from exc
    if expr.is_number:
        return _const(expr)
    if expr.is_Add:
        terms = [sympy_to_codac(a, var_map) for a in expr.args]
        out = terms[0]
        for t in terms[1:]:
            out = out + t
        return out
    if expr.is_Mul:
        facs = [sympy_to_codac(a, var_map) for a in expr.args]
        out = facs[0]
        for t in facs[1:]:
            out = out * t
        return out
    if expr.is_Pow:
        base, ex = expr.args
        b = sympy_to_codac(base, var_map)
        if ex.is_Integer:
            n = int(ex)
            if n == 2:
                return codac.sqr(b)
            if n == 1:
                return b
            if n == 0:
                return codac.Interval(1.0)
            if n > 0:
                return codac.pow(b, n)
            return codac.Interval(1.0) / (codac.sqr(b) if n == -2 else codac.pow(b, -n))
        if ex == sp.Rational(1, 2):
            return codac.sqrt(b)
        if ex == sp.Rational(-1, 2):
            return codac.Interval(1.0) / codac.sqrt(b)
        return codac.exp(sympy_to_codac(ex, var_map) * codac.log(b))
    if isinstance(expr, sp.Function) and expr.func in _UNARY and len(expr.args) == 1:
        return _UNARY[expr.func](sympy_to_codac(expr.args[0], var_map))
    raise NotImplementedError(f"no Codac translation for {type(expr).__name__}: {expr}")


def to_codac_functions(equations, symbols, max_rows: int = 10):
    """(funcs, x): Codac vector AnalyticFunctions of consecutive blocks of <= 10 equations.

    Codac 2.1.2's Python binding builds a vector function from a list through the
    variadic ``vec(x1..x10)``; more than 10 components segfaults.  The 12 equations
    are therefore split into blocks (here 6 + 6) on the same ``VectorVar`` x.  (The
    other work-around, ``flatten(mat(vec(..), vec(..)))``, builds a valid 12-output
    function, but ``CtcInverse(.., with_centered_form=True)`` on it is unsound: it
    emptied 46 of 300 random boxes around Newton-proven solutions; so it is not used.)
    """
    n = len(symbols)
    x = codac.VectorVar(n)
    var_map = {s: x[i] for i, s in enumerate(symbols)}
    comps = []
    for e in equations:
        c = sympy_to_codac(sp.sympify(e), var_map)
        if isinstance(c, codac.Interval):       # constant equation
            c = codac.ScalarExpr(c)
        comps.append(c)
    m = len(comps)
    k = -(-m // max_rows)                        # number of blocks
    size = -(-m // k)
    funcs = []
    for j in range(0, m, size):
        funcs.append(codac.AnalyticFunction([x], comps[j:j + size]))
    return funcs, x


class _Stacked:
    """eval / diff of the stacked blocks as one R^n -> R^m map."""

    def __init__(self, funcs, n):
        self.funcs, self.n = funcs, n
        self.m = sum(f.output_size() for f in funcs)

    def eval(self, X):
        out = codac.IntervalVector(self.m)
        r = 0
        for f in self.funcs:
            v = f.eval(X)
            for i in range(f.output_size()):
                out[r + i] = v[i]
            r += f.output_size()
        return out

    def diff(self, X):
        J = codac.IntervalMatrix(self.m, self.n)
        r = 0
        for f in self.funcs:
            Jf = f.diff(X)
            for i in range(f.output_size()):
                for j in range(self.n):
                    J[r + i, j] = Jf[i, j]
            r += f.output_size()
        return J


# --------------------------------------------------------------------------- contractors
class _Newton:
    """Preconditioned interval Newton from Codac primitives (Codac 2 has no CtcNewton).

    ``contract(X) -> (X', proven)``: ``A = f.diff(X)``, ``b = -f(mid X)``, ``d = X - mid X``;
    ``P`` = float inverse of ``mid(A)`` (numpy), ``Ap = P*A``, ``bp = P*b`` in Codac interval
    arithmetic, then ``sweeps`` calls of ``CtcGaussSeidel().contract(Ap, d, bp)`` (Codac's
    "Gauss-Seidel" is a Jacobi step ``d &= diag(Ap)^-1 (bp - offdiag(Ap) d)``).
    ``proven`` means ``mid X + d`` after the first sweep strictly inside X: exactly one
    solution in X.

    Not used: ``CtcLinearPrecond`` -- in Codac 2.1.2 it also "contracts" A and b by
    ``b &= A0*(A0^-1 b)`` with a float ``A0^-1``, which can empty ``b`` on a box holding
    solutions (observed here); and plain ``CtcGaussSeidel`` empties x when a diagonal
    entry is exactly [0, 0] (``1/[0,0]`` is empty in Codac), also unsound.  Both are
    guarded against below (fresh Ap, bp for each sweep; skip if a diagonal is [0, 0]).
    """

    def __init__(self, f, n: int, sweeps: int = 3, max_cond: float = 1e12):
        self.f, self.n, self.sweeps, self.max_cond = f, n, sweeps, max_cond
        self.gs = codac.CtcGaussSeidel()

    def contract(self, X):
        n = self.n
        M = codac.IntervalVector(X.mid())
        A = self.f.diff(X)
        Am = A.mid()
        A0 = np.array([[Am[i, j] for j in range(n)] for i in range(n)])
        if not np.all(np.isfinite(A0)):
            return X, False
        try:
            if np.linalg.cond(A0) > self.max_cond:
                return X, False
            P = np.linalg.inv(A0)
        except np.linalg.LinAlgError:
            return X, False
        Pm = codac.IntervalMatrix(codac.Matrix(P))
        Ap = Pm * A
        bp = Pm * (-self.f.eval(M))
        for i in range(n):
            if Ap[i, i].is_degenerated() and Ap[i, i].contains(0.0):
                return X, False
        d = X - M                                   # outward rounded, contains X - m
        proven = False
        for k in range(self.sweeps):
            _A, d, _b = self.gs.contract(codac.IntervalMatrix(Ap), d, codac.IntervalVector(bp))
            if d.is_empty():
                return d, False
            if k == 0:
                # first sweep only: d1 = Jac(d0) & d0 with d0 >= X - m and A >= J_f(X); m + d1
                # strictly inside X implies Jac(d0) strictly inside X - m (no clipping), hence
                # exactly one zero in X (the Jacobi image encloses the Hansen-Sengupta one, so
                # the usual strict-inclusion existence/uniqueness test applies)
                proven = (M + d).is_strict_interior_subset(X)
        Xn = (M + d) & X
        if Xn.is_empty():
            return Xn, False
        return Xn, proven


def _zeros(m):
    z = codac.IntervalVector(m)
    for i in range(m):
        z[i] = codac.Interval(0.0)
    return z


def _shrunk(old, new, ratio):
    ow, nw = np.array(old.diam()), np.array(new.diam())
    return bool(np.any(ow - nw > ratio * np.maximum(ow, 1e-300)))


# --------------------------------------------------------------------------- solver
def _merge(boxes):
    """Clusters of touching/overlapping boxes -> list of hulls (IntervalVector)."""
    k = len(boxes)
    parent = list(range(k))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i in range(k):
        for j in range(i + 1, k):
            if boxes[i].intersects(boxes[j]):
                parent[find(i)] = find(j)
    groups: dict[int, list[int]] = {}
    for i in range(k):
        groups.setdefault(find(i), []).append(i)
    hulls = []
    for idx in groups.values():
        h = codac.IntervalVector(boxes[idx[0]])
        for i in idx[1:]:
            h |= boxes[i]
        hulls.append((h, idx))
    return hulls


def solve_with_codac(equations, symbols, lo, hi, eps=1e-3, time_limit=600.0, ratio=0.1,
                     centered_form=True, newton=True, verbose=False) -> dict:
    """Branch-and-prune with Codac contractors on {equations = 0} within [lo, hi].

    Returns {"complete", "boxes", "cpu_s", "wall_s", "solutions" (midpoints of merged
    solution boxes), "solution_boxes" ([lo, hi] of the merged hulls), "certified"
    (per merged solution: contains a Newton-proven box), "n_proven", "n_eps_boxes",
    "config"}.
    """
    codac.set_nb_threads(1)
    n = len(symbols)
    if len(equations) != n:
        raise ValueError("square systems only (Newton)")
    funcs, _ = to_codac_functions(equations, symbols)
    invs = [codac.CtcInverse(f, _zeros(f.output_size()), with_centered_form=centered_form) for f in funcs]
    fwdbwd = codac.CtcFixpoint(invs[0] if len(invs) == 1 else codac.CtcInter(*invs), ratio)
    nwt = _Newton(_Stacked(funcs, n), n) if newton else None

    def contract(X):
        proven = False
        while True:
            X = fwdbwd.contract(X)
            if X.is_empty() or nwt is None:
                return X, False
            Y, proven = nwt.contract(X)
            if Y.is_empty() or proven:
                return Y, proven
            if not _shrunk(X, Y, ratio):
                return Y, False
            X = Y

    box0 = codac.IntervalVector([[float(a), float(b)] for a, b in zip(lo, hi)])
    stack = [box0]
    proven_boxes, eps_boxes = [], []
    nboxes = 0
    t_cpu, t_wall = time.process_time(), time.perf_counter()
    complete = True
    last_report = t_wall
    while stack:
        if time.process_time() - t_cpu > time_limit:
            complete = False
            break
        X = stack.pop()
        nboxes += 1
        X, proven = contract(X)
        if X.is_empty():
            continue
        if proven:
            # tighten the proven box a little (Newton converges quadratically)
            for _ in range(5):
                Y, _p = nwt.contract(X)
                if Y.is_empty() or not _shrunk(X, Y, 1e-3):
                    break
                X = Y
            proven_boxes.append(X)
            continue
        if X.max_diam() <= eps:
            eps_boxes.append(X)
            continue
        a, b = X.bisect_largest()
        stack.append(b)
        stack.append(a)
        if verbose and time.perf_counter() - last_report > 10:
            last_report = time.perf_counter()
            print(f"  {nboxes} boxes, stack {len(stack)}, proven {len(proven_boxes)}, "
                  f"eps {len(eps_boxes)}, cpu {time.process_time() - t_cpu:.0f} s", flush=True)
    allb = proven_boxes + eps_boxes
    hulls = _merge(allb)
    nproven = len(proven_boxes)
    certified = [any(i < nproven for i in idx) for _, idx in hulls]
    # epsilon-inflation: a merged hull of eps-boxes, inflated, may still be proven by Newton
    if nwt is not None:
        for k, (h, idx) in enumerate(hulls):
            if certified[k]:
                continue
            w = max(h.max_diam(), 1e-12 * max(1.0, float(np.max(np.abs(np.array(h.mid()))))))
            Xi = codac.IntervalVector(h)
            Xi.inflate(w)
            Y, p = nwt.contract(Xi)
            if p:
                certified[k] = True
                hulls[k] = (Y | h if not Y.is_empty() else h, idx)
    cpu = time.process_time() - t_cpu
    wall = time.perf_counter() - t_wall
    solutions = [list(map(float, h.mid())) for h, _ in hulls]
    sol_boxes = [[list(map(float, h.lb())), list(map(float, h.ub()))] for h, _ in hulls]
    newton_txt = (" alternated with interval Newton [stacked f_k.diff(X), f_k.eval(mid X), "
                  "P = mid(J)^-1 (numpy) preconditioning, CtcGaussSeidel() x3 sweeps] until shrink < ratio"
                  if newton else "")
    config = (f"Codac {codac.__version__}: CtcFixpoint(CtcInter(CtcInverse(f_k, 0, "
              f"with_centered_form={centered_form}) for the {len(funcs)} blocks of <= 10 equations), "
              f"ratio={ratio:g}){newton_txt}; largest-first bisection (IntervalVector.bisect_largest, 0.49), "
              f"DFS, eps={eps:g} (max width); Newton-proven boxes not bisected; touching solution boxes merged; "
              f"unproven merged boxes retried by Newton after epsilon-inflation")
    return {"complete": complete, "boxes": nboxes, "cpu_s": cpu, "wall_s": wall,
            "solutions": solutions, "solution_boxes": sol_boxes, "certified": certified,
            "n_proven": nproven, "n_eps_boxes": len(eps_boxes), "stack_left": len(stack),
            "config": config}


def check_published(result: dict, rows, tol=1e-3) -> list[dict]:
    """For each published row: the index of a merged solution box containing it (within tol)."""
    out = []
    for r in rows:
        r = np.asarray(r, dtype=float)
        hit = None
        for k, (blo, bhi) in enumerate(result["solution_boxes"]):
            if np.all(r >= np.asarray(blo) - tol) and np.all(r <= np.asarray(bhi) + tol):
                hit = k
                break
        dist = None
        if result["solutions"]:
            dist = float(min(np.max(np.abs(np.asarray(s) - r)) for s in result["solutions"]))
        out.append({"row": r.tolist(), "in_box": hit, "max_abs_to_nearest_mid": dist})
    return out


# --------------------------------------------------------------------------- per-box timing
def per_box_timing(form, nboxes=2000, seed=0, rel_width=0.05):
    """Time per box of one forward-backward contraction: Codac CtcInverse vs ours HC4."""
    from intervalcdpr.contractors import CtcHC4
    rng = np.random.default_rng(seed)
    lo0, hi0 = np.asarray(form.lo, float), np.asarray(form.hi, float)
    w = (hi0 - lo0) * rel_width
    c = lo0 + w / 2 + rng.random((nboxes, lo0.size)) * (hi0 - lo0 - w)
    blo, bhi = c - w / 2, c + w / 2
    n = lo0.size
    funcs, _ = to_codac_functions(form.system.equations, form.system.symbols)

    def fp(cf):
        return codac.CtcFixpoint(codac.CtcInter(*[codac.CtcInverse(f, _zeros(f.output_size()), cf)
                                                  for f in funcs]), 0.1)
    res = {}
    for name, ctc in [("codac_fixpoint_ctcinverse_nocf", fp(False)), ("codac_fixpoint_ctcinverse_cf", fp(True))]:
        boxes = [codac.IntervalVector([[a, b] for a, b in zip(blo[k], bhi[k])]) for k in range(nboxes)]
        t = time.process_time()
        emp = 0
        for X in boxes:
            emp += ctc.contract(X).is_empty()
        res[name] = {"us_per_box": (time.process_time() - t) / nboxes * 1e6, "empty": int(emp)}
    hc4 = CtcHC4(form.system)
    t = time.process_time()
    rlo, rhi = hc4.contract(blo, bhi)
    res["ours_HC4_batch"] = {"us_per_box": (time.process_time() - t) / nboxes * 1e6,
                             "empty": int(np.sum(np.any(rlo > rhi, axis=1))), "batch": nboxes}
    k1 = min(nboxes, 300)
    t = time.process_time()
    emp = 0
    for k in range(k1):
        a, b = hc4.contract(blo[k:k + 1], bhi[k:k + 1])
        emp += int(np.any(a > b))
    res["ours_HC4_one_box_at_a_time"] = {"us_per_box": (time.process_time() - t) / k1 * 1e6, "empty": emp,
                                         "boxes": k1}
    res["boxes"] = {"n": nboxes, "rel_width": rel_width, "seed": seed,
                    "note": "random boxes of 5% of the search box width in every coordinate; "
                            "Codac contractors run on one box at a time (C++), ours on a numpy batch"}
    return res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--robot", default="berti2012-ex1")
    ap.add_argument("--eps", type=float, default=1e-3)
    ap.add_argument("--time-limit", type=float, default=600.0)
    ap.add_argument("--out", default=None, help="write the JSON record here (default: print only)")
    ap.add_argument("--timing-only", action="store_true")
    args = ap.parse_args(argv)

    from _env import environment  # noqa: E402  (benchmarks/_env.py)
    from intervalcdpr.robot import load_robot
    from solvers.formulation import build

    rb = load_robot(args.robot)
    form = build(rb, rb.lengths(), [0, 1, 2], (0, 2))
    out = {"env": environment(("codac", "sympy")), "robot": args.robot,
           "timing_1pass_random_boxes": per_box_timing(form)}
    print(json.dumps(out["timing_1pass_random_boxes"], indent=1))
    if not args.timing_only:
        res = solve_with_codac(form.system.equations, form.system.symbols, form.lo, form.hi,
                               eps=args.eps, time_limit=args.time_limit, verbose=True)
        exp_path = "/work/shared/cases/%s.expected.json" % args.robot
        if os.path.exists(exp_path):
            rows = json.load(open(exp_path))["solutions_checked_exact_geometry_4_decimals"]
            res["published_check"] = check_published(res, rows)
            res["published_found"] = sum(c["in_box"] is not None for c in res["published_check"])
        out["solve"] = res
        print(json.dumps({k: v for k, v in res.items() if k not in ("solution_boxes",)}, indent=1))
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(out, fh, indent=1)
        print("wrote", args.out)


if __name__ == "__main__":
    main()
