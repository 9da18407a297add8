"""Expressions compiled to tapes, evaluated over whole batches of boxes.

A :class:`System` is a list of constraints ``f_i(x) ∈ [a_i, b_i]`` (``[0, 0]``
for an equation, ``[-inf, 0]`` for ``g(x) <= 0``) given as sympy expressions
in a list of symbols. It is compiled once into a :class:`Tape`: a DAG in
topological order whose nodes are variables, constants (exact constants are
enclosed outward, so a ``0.1`` in a model is the interval around 1/10) and
operations. Equal subexpressions, in the functions and in their derivatives
(obtained with ``sympy.diff``), are one shared node.

Evaluation forms, each an enclosure of ``{f(x) : x ∈ X}`` for every box X of
the batch:

* :meth:`System.eval` — natural interval extension;
* :meth:`System.eval_centered` — mean-value form ``f(c) + J(X)(X - c)`` with
  ``c = mid X``, intersected with the natural extension;
* :meth:`System.eval_monotone` — the natural extension with every variable in
  which ``f_i`` is proven monotone on X replaced by the right endpoint.

>>> import sympy
>>> x = sympy.Symbol("x")
>>> S = System([x**2 - 2*x + 1], [x])
>>> import numpy as np
>>> lo, hi = S.eval(np.array([[4.0]]), np.array([[5.0]]))
>>> float(lo[0, 0]) <= 7.0 and 18.0 <= float(hi[0, 0])      # dependency effect: [7, 18]
True
>>> lo, hi = S.eval_monotone(np.array([[4.0]]), np.array([[5.0]]))
>>> round(float(lo[0, 0]), 9), round(float(hi[0, 0]), 9)     # exact range [9, 16]
(9.0, 16.0)
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, Sequence

import numpy as np
import sympy

from . import interval as ia
from .linalg import enclose_midrad, matmul, matmul_mr, midrad
from .rounding import enclose_real, up_nonneg

#: boxes per slice of the computations on (N, neq, n) matrices (the smear impact, the quadratic
#: Krawczyk step): for a whole batch of 16 384 boxes and 20 unknowns each such matrix takes 52 MB,
#: in slices they stay in the caches. A captured batch of Carricato's all-taut search (ad hoc, one
#: core, three alternating rounds): the Krawczyk step on 15 310 boxes 762-1121 ms whole, 233-271
#: ms in slices of 512; the relative smear impact on 9 188 boxes 129-193 ms whole, 81-108 ms in
#: slices of 1024, 62-65 ms in slices of 256. Slices of 128 to 1024 measure about the same
MATRIX_SLICE = 512


class TapeEvaluator(Protocol):
    """What evaluates a system's tapes instead of the numpy code here: the ``kernel`` argument of
    :meth:`System.eval`, :meth:`System.jacobian`, :meth:`System.eval_and_jacobian` and
    :meth:`System.impact` (None: the numpy code). Passed in as data, not imported: the compiled
    kernels (:class:`intervalcdpr.compiled_jacobian.CompiledEvaluator`) read this module's tapes.
    Its results must be the numpy code's floats bit for bit."""

    def tape_values(self, tape: "Tape", outputs: Sequence[int], lo: np.ndarray, hi: np.ndarray):
        """``(flo, fhi)`` (N, len(outputs)): the enclosures of the nodes ``outputs`` of ``tape`` over
        each box, the floats of :meth:`Tape.forward`; or None where it does not evaluate that tape
        (then the numpy code runs)."""

    def quadratic_impact(self, form: "QuadraticForm", lo: np.ndarray, hi: np.ndarray,
                         aggregate: str | None) -> np.ndarray:
        """The smear impacts of :meth:`System.impact` of a quadratic system on bounded boxes
        (aggregated, or the (N, neq, n) entries with ``aggregate`` None), its floats."""


# Opcodes. Unary ops read ``a``; binary ops read ``a`` and ``b``; POW reads ``n``.
VAR, CONST, ADD, SUB, MUL, DIV, NEG, SQR, POW, SQRT, EXP, LOG, SIN, COS, TAN, ATAN, ASIN, ACOS, ABS, MIN, MAX = range(21)
OPNAMES = ["var", "const", "add", "sub", "mul", "div", "neg", "sqr", "pow", "sqrt", "exp", "log", "sin", "cos",
           "tan", "atan", "asin", "acos", "abs", "min", "max"]
_BINARY = {ADD: ia.add, SUB: ia.sub, MUL: ia.mul, DIV: ia.div, MIN: ia.imin, MAX: ia.imax}
_UNARY = {NEG: ia.neg, SQR: ia.sqr, SQRT: ia.sqrt, EXP: ia.exp, LOG: ia.log, SIN: ia.sin, COS: ia.cos,
          TAN: ia.tan, ATAN: ia.atan, ASIN: ia.asin, ACOS: ia.acos, ABS: ia.iabs}
_SYMPY_UNARY = {sympy.sin: SIN, sympy.cos: COS, sympy.tan: TAN, sympy.exp: EXP, sympy.log: LOG,
                sympy.atan: ATAN, sympy.asin: ASIN, sympy.acos: ACOS, sympy.Abs: ABS}


@dataclass(frozen=True)
class Node:
    op: int
    a: int = -1          # first operand (node index), or variable index for VAR
    b: int = -1          # second operand
    n: int = 0           # exponent for POW
    lo: float = 0.0      # constant enclosure for CONST
    hi: float = 0.0


class Tape:
    """A DAG of :class:`Node` in topological order, with named outputs.

    ``print(tape)`` lists it one node per line. :meth:`forward` evaluates the
    nodes needed by a set of outputs over a batch and returns all node values.
    """

    def __init__(self, nvars: int):
        self.nvars = nvars
        self.nodes: list[Node] = [Node(VAR, a=i) for i in range(nvars)]
        self._index: dict[Node, int] = {nd: i for i, nd in enumerate(self.nodes)}
        self._plans: dict[tuple[int, ...], np.ndarray] = {}
        self._compact: dict[tuple[int, ...], tuple[Tape, np.ndarray]] = {}     # key -> (tape, plan)

    def add(self, node: Node) -> int:
        """Index of ``node``, appending it unless an identical node exists (hash-consing)."""
        idx = self._index.get(node)
        if idx is None:
            idx = len(self.nodes)
            self.nodes.append(node)
            self._index[node] = idx
        return idx

    def __len__(self) -> int:
        return len(self.nodes)

    def __str__(self) -> str:
        lines = []
        for i, nd in enumerate(self.nodes):
            if nd.op == VAR:
                lines.append(f"v{i} = x[{nd.a}]")
            elif nd.op == CONST:
                lines.append(f"v{i} = [{nd.lo!r}, {nd.hi!r}]")
            elif nd.op == POW:
                lines.append(f"v{i} = pow v{nd.a} {nd.n}")
            elif nd.op in _BINARY:
                lines.append(f"v{i} = {OPNAMES[nd.op]} v{nd.a} v{nd.b}")
            else:
                lines.append(f"v{i} = {OPNAMES[nd.op]} v{nd.a}")
        return "\n".join(lines)

    def plan(self, outputs: Sequence[int]) -> np.ndarray:
        """Sorted indices of the nodes the given outputs depend on (variables included)."""
        key = tuple(sorted(set(int(o) for o in outputs)))
        p = self._plans.get(key)
        if p is None:
            need = np.zeros(len(self.nodes), dtype=bool)
            stack = list(key)
            while stack:
                i = stack.pop()
                if need[i]:
                    continue
                need[i] = True
                nd = self.nodes[i]
                if nd.op not in (VAR, CONST):
                    stack.append(nd.a)
                    if nd.b >= 0:
                        stack.append(nd.b)
            p = np.flatnonzero(need)
            self._plans[key] = p
        return p

    def compact(self, outputs: Sequence[int]) -> tuple["Tape", np.ndarray]:
        """The nodes the outputs depend on as a tape of their own, and the outputs' places in it
        (in the order given).

        Node ``i`` of the compact tape is node ``plan(outputs)[i]`` of this one, its operands
        renumbered (a variable node keeps its column ``a``), so evaluating it computes the same
        enclosures in arrays of ``len(plan)`` rows instead of ``len(self)``: HC4 revises one
        constraint of about 20 nodes in a tape of about 200 (Berti's R1 system with its
        Jacobian), and the full-size node arrays cost more in fresh memory than the arithmetic
        on the rows used. Built once per set of outputs.
        """
        key = tuple(sorted(set(int(o) for o in outputs)))
        got = self._compact.get(key)
        if got is None:
            plan = self.plan(key)
            where = {int(k): i for i, k in enumerate(plan)}
            sub = Tape(0)
            for k in plan:
                nd = self.nodes[k]
                if nd.op not in (VAR, CONST):
                    nd = Node(nd.op, where[nd.a], where[nd.b] if nd.b >= 0 else -1, nd.n, nd.lo, nd.hi)
                sub.nodes.append(nd)
                sub._index.setdefault(nd, len(sub.nodes) - 1)
            sub.nvars = self.nvars
            got = (sub, plan)
            self._compact[key] = got
        sub, plan = got
        return sub, np.searchsorted(plan, np.asarray(outputs, dtype=np.int64))

    def forward(self, lo: np.ndarray, hi: np.ndarray, outputs: Sequence[int]):
        """Node values over a batch: arrays ``(len(tape), N)`` (rows not in the plan are unset).

        Every computed row ``k`` encloses ``{node_k(x) : x ∈ X}`` for each box X.
        """
        lo = np.asarray(lo, dtype=np.float64)
        hi = np.asarray(hi, dtype=np.float64)
        n = lo.shape[0]
        vlo = np.empty((len(self.nodes), n))
        vhi = np.empty((len(self.nodes), n))
        self.forward_into(vlo, vhi, lo, hi, self.plan(outputs))
        return vlo, vhi

    def forward_into(self, vlo, vhi, lo, hi, plan) -> None:
        """Row ``k`` of ``vlo``, ``vhi`` (shape (len(self), N)) := the enclosure of node ``k`` over
        each box of ``(lo, hi)`` (N, nvars), for every ``k`` of ``plan`` (sorted, operands first)."""
        nodes = self.nodes
        for k in plan:
            nd = nodes[k]
            op = nd.op
            if op == VAR:
                vlo[k], vhi[k] = lo[:, nd.a], hi[:, nd.a]
            elif op == CONST:
                vlo[k], vhi[k] = nd.lo, nd.hi
            elif op == MUL and nodes[nd.b].op == CONST:
                # scalar constant: ia.mul's two-product path
                vlo[k], vhi[k] = ia.mul(vlo[nd.a], vhi[nd.a], nodes[nd.b].lo, nodes[nd.b].hi)
            elif op == MUL and nodes[nd.a].op == CONST:
                vlo[k], vhi[k] = ia.mul(vlo[nd.b], vhi[nd.b], nodes[nd.a].lo, nodes[nd.a].hi)
            elif op in _BINARY:
                vlo[k], vhi[k] = _BINARY[op](vlo[nd.a], vhi[nd.a], vlo[nd.b], vhi[nd.b])
            elif op == POW:
                vlo[k], vhi[k] = ia.pow_int(vlo[nd.a], vhi[nd.a], nd.n)
            else:
                vlo[k], vhi[k] = _UNARY[op](vlo[nd.a], vhi[nd.a])


class _Builder:
    """sympy expression -> tape node, sharing equal subexpressions."""

    def __init__(self, tape: Tape, symbols: Sequence[sympy.Symbol]):
        self.tape = tape
        self.var = {s: i for i, s in enumerate(symbols)}
        self.memo: dict[sympy.Expr, int] = {}

    def const(self, value) -> int:
        lo, hi = enclose_real(value)
        return self.tape.add(Node(CONST, lo=lo, hi=hi))

    def node(self, e: sympy.Expr) -> int:
        got = self.memo.get(e)
        if got is None:
            got = self._build(e)
            self.memo[e] = got
        return got

    def _build(self, e) -> int:
        t = self.tape
        if e.is_Symbol:
            if e not in self.var:
                raise ValueError(f"symbol {e} is not a variable of the system (substitute parameters first)")
            return self.var[e]
        if e.is_number:
            return self.const(e)
        if e.is_Add:
            pos, negs = [], []
            for term in e.as_ordered_terms():
                c, rest = term.as_coeff_Mul()
                (negs if c.is_negative else pos).append(-term if c.is_negative else term)
            acc = self.node(pos[0]) if pos else None
            for term in pos[1:]:
                a, b = self._commute(acc, self.node(term))
                acc = t.add(Node(ADD, a, b))
            for term in negs:
                nt = self.node(term)
                acc = t.add(Node(NEG, nt)) if acc is None else t.add(Node(SUB, acc, nt))
            return acc
        if e.is_Mul:
            c, rest = e.as_coeff_Mul()
            if c == -1:
                return t.add(Node(NEG, self.node(rest)))
            num, den = [], []
            factors = [rest] if not rest.is_Mul else list(rest.args)
            if c != 1:
                num.append(c)
            for f in factors:
                if f.is_Pow and f.exp.is_number and f.exp.is_negative:
                    den.append(f.base ** (-f.exp))
                else:
                    num.append(f)
            acc = self._product(num) if num else self.const(1)
            if den:
                acc = t.add(Node(DIV, acc, self._product(den)))
            return acc
        if e.is_Pow:
            base, ex = e.base, e.exp
            if ex.is_Integer:
                n = int(ex)
                if n < 0:
                    return t.add(Node(DIV, self.const(1), self.node(base ** (-n))))
                if n == 2:
                    return t.add(Node(SQR, self.node(base)))
                return t.add(Node(POW, self.node(base), n=n))
            if ex == sympy.Rational(1, 2):
                return t.add(Node(SQRT, self.node(base)))
            if ex == sympy.Rational(-1, 2):
                return t.add(Node(DIV, self.const(1), t.add(Node(SQRT, self.node(base)))))
            if ex.is_Rational and ex.q == 2:
                return t.add(Node(POW, t.add(Node(SQRT, self.node(base))), n=int(ex.p)))
            raise ValueError(f"unsupported power {e} (integer, 1/2 or p/2 exponents only)")
        if e.func in _SYMPY_UNARY:
            return t.add(Node(_SYMPY_UNARY[e.func], self.node(e.args[0])))
        if e.func in (sympy.Min, sympy.Max):
            op = MIN if e.func is sympy.Min else MAX
            args = [self.node(a) for a in e.args]
            acc = args[0]
            for a in args[1:]:
                acc = t.add(Node(op, acc, a))
            return acc
        raise ValueError(f"unsupported expression node {e.func.__name__} in {e}")

    @staticmethod
    def _commute(a: int, b: int) -> tuple[int, int]:
        return (a, b) if a <= b else (b, a)

    def _product(self, factors) -> int:
        idx = [self.node(f) for f in factors]
        acc = idx[0]
        for k in idx[1:]:
            a, b = self._commute(acc, k)
            acc = self.tape.add(Node(MUL, a, b))
        return acc


@dataclass(frozen=True)
class Constraint:
    """``expr ∈ [lo, hi]`` (an equation when ``lo == hi == 0``)."""

    expr: sympy.Expr
    lo: float = 0.0
    hi: float = 0.0


class QuadraticForm:
    """The equations of a system as exact polynomials of degree at most 2, in matrix form.

    ``f_i(x) = a_i + Σ_j B_ij x_j + Σ_{j<=k} q_ijk x_j x_k`` with the constants enclosed
    (rationals and algebraic numbers outward, floats exactly). The Jacobian is affine:
    ``J(x) = B + Σ_k x_k H_k``, so over a box it is one product of floats with a rigorous
    error bound (:func:`intervalcdpr.linalg.matmul_mr`) instead of a tape evaluation.

    Raises ValueError (naming the equation) unless every equation is such a polynomial.
    """

    def __init__(self, system: "System"):
        pairs: dict[tuple[int, int], dict[int, object]] = {}
        linear: dict[tuple[int, int], object] = {}
        const: dict[int, object] = {}
        for i, e in enumerate(system.equations):
            try:
                poly = sympy.Poly(sympy.expand(e), *system.symbols)
            except sympy.PolynomialError as err:
                raise ValueError(f"equation {i + 1}: not a polynomial in the unknowns ({err})") from None
            if poly.total_degree() > 2 or any(not c.is_number for c in poly.coeffs()):
                raise ValueError(f"equation {i + 1}: not a polynomial of degree <= 2 in the unknowns")
            for mon, coef in poly.terms():
                deg = sum(mon)
                if deg == 2:
                    j, k = [v for v, m in enumerate(mon) for _ in range(m)]
                    pairs.setdefault((j, k), {})[i] = coef
                elif deg == 1:
                    linear[(i, mon.index(1))] = coef
                else:
                    const[i] = coef
        n, neq = system.nvars, system.neq
        self.n, self.neq = n, neq
        keys = sorted(pairs)
        #: the degree-2 monomials x_j x_k (j <= k) of the system
        self.pj = np.array([j for j, _ in keys], dtype=np.int64)
        self.pk = np.array([k for _, k in keys], dtype=np.int64)
        coef = [[0] * neq for _ in keys]
        # J(x) = B + Σ_k x_k H_k (flattened per equation row): x_j x_k adds its coefficient to
        # ∂f_i/∂x_j (times x_k) and to ∂f_i/∂x_k (times x_j); x_j² adds twice it to ∂f_i/∂x_j
        hess = [[0] * (neq * n) for _ in range(n)]
        for r, key in enumerate(keys):
            j, k = key
            for i, q in pairs[key].items():
                coef[r][i] = q
                if j == k:
                    hess[j][i * n + j] = 2 * q
                else:
                    hess[k][i * n + j] = q
                    hess[j][i * n + k] = q
        lin = [[linear.get((i, j), 0) for j in range(n)] for i in range(neq)]

        def enclosed(rows, shape):
            # (midpoint, radius), the radius None when every constant is a float
            lo, hi = np.zeros(shape), np.zeros(shape)
            for idx in np.ndindex(*shape):
                v = rows
                for t in idx:
                    v = v[t]
                if v != 0:
                    lo[idx], hi[idx] = enclose_real(v)
            if np.array_equal(lo, hi):
                return lo, None
            return midrad(lo, hi)

        #: q's coefficients (monomials × equations), H (n × neq·n), B (neq × n), each as
        #: (midpoint, radius or None); the constant terms a as (lo, hi)
        self.coef = enclosed(coef, (len(keys), neq))
        self.hess = enclosed(hess, (n, neq * n))
        self.lin = enclosed(lin, (neq, n))
        self.lin_t = (self.lin[0].T.copy(), None if self.lin[1] is None else self.lin[1].T.copy())
        clo, chi = np.zeros(neq), np.zeros(neq)
        for i, v in const.items():
            clo[i], chi[i] = enclose_real(v)
        self.const = (clo, chi)
        m, r = self.coef
        self.coef_pair = (m, m) if r is None else enclose_midrad(m, r)
        #: |H| and |H| + r_H (None when H is exact), the factors of the Jacobian's error bound
        self.hess_abs = np.abs(self.hess[0])
        self.hess_abs_plus_r = None if self.hess[1] is None else self.hess_abs + self.hess[1]

    def monomials(self, lo, hi):
        """Enclosures ``(lo, hi)`` of the monomials x_j x_k (in the order of ``pj``, ``pk``) over
        each box (N, n): squares as squares, so they are nonnegative."""
        sq = self.pj == self.pk
        mlo = np.empty((len(lo), len(self.pj)))
        mhi = np.empty_like(mlo)
        mlo[:, sq], mhi[:, sq] = ia.sqr(lo[:, self.pj[sq]], hi[:, self.pj[sq]])
        a, b = self.pj[~sq], self.pk[~sq]
        mlo[:, ~sq], mhi[:, ~sq] = ia.mul(lo[:, a], hi[:, a], lo[:, b], hi[:, b])
        return mlo, mhi

    def jacobian_mr(self, xm, xr=None):
        """``(jm, jr)`` of shape (N, neq, n) with ``J(x) ∈ jm ± jr`` for every ``x ∈ xm ± xr``
        (``xr`` None: the points ``xm``)."""
        N = len(xm)
        with np.errstate(all="ignore"):
            p, R = matmul_mr(xm, xr, *self.hess)
            bm, br = self.lin
            jm = bm.ravel() + p
            # the product's bound, B's radius and the rounding error of the sum B + p
            jr = R + np.abs(jm) * 2.0 ** -52
            if br is not None:
                jr = jr + br.ravel()
            jr = up_nonneg(jr)
        return jm.reshape(N, self.neq, self.n), jr.reshape(N, self.neq, self.n)

    def jacobian(self, lo, hi):
        """Interval Jacobian over each box, ``(Jlo, Jhi)`` of shape (N, neq, n)."""
        return enclose_midrad(*self.jacobian_mr(*midrad(np.asarray(lo, float), np.asarray(hi, float))))


def aggregate_impact(impact: np.ndarray, aggregate: str) -> np.ndarray:
    """The smear impacts ``(N, neq, n)`` aggregated over the equations (axis 1), (N, n): ``"max"``,
    ``"sum"``, or ``"sumrel"`` (each equation's impacts divided by their sum over the unknowns
    first, 0 where that sum is not positive). The one definition, which
    :mod:`intervalcdpr.compiled_jacobian` reproduces bit for bit."""
    if aggregate == "max":
        return np.max(impact, axis=1)
    if aggregate == "sumrel":
        total = np.sum(impact, axis=2, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            impact = np.where(total > 0, impact / np.where(total > 0, total, 1.0), 0.0)
    return np.sum(impact, axis=1)


class System:
    """Constraints ``f_i(x) ∈ [lo_i, hi_i]`` over the variables ``symbols``, compiled to one tape.

    ``equations`` are sympy expressions meaning ``f = 0``; ``inequalities``
    are either expressions meaning ``g <= 0`` or ``(expr, lo, hi)`` triples.
    The equations come first in :attr:`constraints`; the square part used by
    Newton and Krawczyk is the equations alone (their number must then equal
    the number of variables).
    """

    def __init__(self, equations: Sequence[sympy.Expr], symbols: Sequence[sympy.Symbol],
                 inequalities: Sequence = (), names: Sequence[str] | None = None):
        self.symbols = list(symbols)
        self.names = list(names) if names is not None else [str(s) for s in self.symbols]
        cons = [Constraint(sympy.sympify(e)) for e in equations]
        for g in inequalities:
            if isinstance(g, tuple):
                e, lo, hi = g
                cons.append(Constraint(sympy.sympify(e), float(lo), float(hi)))
            else:
                cons.append(Constraint(sympy.sympify(g), -np.inf, 0.0))
        self.constraints = cons
        self.neq = len(equations)
        self.nvars = len(self.symbols)
        self.tape = Tape(self.nvars)
        b = _Builder(self.tape, self.symbols)
        self.f_nodes = np.array([b.node(c.expr) for c in cons], dtype=np.int64)
        self.c_lo = np.array([c.lo for c in cons])
        self.c_hi = np.array([c.hi for c in cons])
        self._builder = b
        self._jac_nodes: np.ndarray | None = None
        self._float_f = None
        self._quadratic: QuadraticForm | ValueError | None = None
        # which variables each constraint reads (for propagation wake-ups)
        self.depends = np.zeros((len(cons), self.nvars), dtype=bool)
        for i, node in enumerate(self.f_nodes):
            p = self.tape.plan([node])
            self.depends[i, p[p < self.nvars]] = True

    # ------------------------------------------------------------------
    @property
    def equations(self) -> list[sympy.Expr]:
        return [c.expr for c in self.constraints[: self.neq]]

    @property
    def is_square(self) -> bool:
        return self.neq == self.nvars

    @property
    def jac_nodes(self) -> np.ndarray:
        """Tape nodes of ``∂f_i/∂x_j`` for the equations, shape (neq, nvars)."""
        if self._jac_nodes is None:
            J = np.empty((self.neq, self.nvars), dtype=np.int64)
            for i, e in enumerate(self.equations):
                for j, s in enumerate(self.symbols):
                    J[i, j] = self._builder.node(sympy.diff(e, s))
            self._jac_nodes = J
        return self._jac_nodes

    def quadratic(self) -> QuadraticForm:
        """The equations as a :class:`QuadraticForm` (built once); ValueError if some equation is
        not a polynomial of degree at most 2."""
        if self._quadratic is None:
            try:
                self._quadratic = QuadraticForm(self)
            except ValueError as err:
                self._quadratic = err
        if isinstance(self._quadratic, ValueError):
            raise ValueError(str(self._quadratic))
        return self._quadratic

    # ------------------------------------------------------------------
    def eval(self, lo, hi, which: Sequence[int] | None = None, kernel: TapeEvaluator | None = None):
        """Natural extension of the constraint functions: ``(flo, fhi)`` of shape (N, k).

        ``kernel``: what evaluates the tape (a :class:`TapeEvaluator`, None: numpy; the same floats)."""
        nodes = self.f_nodes if which is None else self.f_nodes[np.asarray(which)]
        got = None if kernel is None else kernel.tape_values(self.tape, nodes, lo, hi)
        if got is not None:
            return got
        # on the compact tape of these outputs: node arrays of the rows needed only
        tape, at = self.tape.compact(nodes)
        vlo, vhi = tape.forward(lo, hi, at)
        return vlo[at].T.copy(), vhi[at].T.copy()

    def jacobian(self, lo, hi, kernel: TapeEvaluator | None = None):
        """Interval Jacobian of the equations over each box: ``(Jlo, Jhi)`` of shape (N, neq, nvars).

        ``kernel``: what evaluates the tape (a :class:`TapeEvaluator`, None: numpy; the same floats)."""
        J = self.jac_nodes
        flat = J.ravel()
        n = np.shape(lo)[0]
        got = None if kernel is None else kernel.tape_values(self.tape, flat, lo, hi)
        if got is not None:
            return got[0].reshape(n, *J.shape), got[1].reshape(n, *J.shape)
        vlo, vhi = self.tape.forward(lo, hi, flat)
        return (vlo[flat].T.reshape(n, *J.shape).copy(), vhi[flat].T.reshape(n, *J.shape).copy())

    def impact(self, lo, hi, aggregate: str = "sum", kernel: TapeEvaluator | None = None) -> np.ndarray:
        """Kearfott's smear impact of each variable over each box, shape (N, nvars).

        ``mag(J_ij(X)) · w(X_j)`` bounds how much equation i can vary with x_j over X;
        ``aggregate`` combines it over the equations: ``"max"`` (ibex's SmearMax), ``"sum"``
        (SmearSum) or ``"sumrel"`` (SmearSumRelative: each equation's impacts divided by their
        sum over the variables first, so that no equation counts more for its units or scale).
        Non-finite where the Jacobian is unbounded over the box. ``kernel``: what computes the
        impacts (a :class:`TapeEvaluator`, None: numpy; the same floats either way).
        """
        if aggregate not in ("max", "sum", "sumrel"):
            raise ValueError(f"smear aggregate: expected 'max', 'sum' or 'sumrel', got {aggregate!r}")
        if len(lo) > MATRIX_SLICE:
            return np.concatenate([self.impact(lo[i:i + MATRIX_SLICE], hi[i:i + MATRIX_SLICE], aggregate, kernel)
                                   for i in range(0, len(lo), MATRIX_SLICE)])
        lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
        quad = None
        if self.is_square:
            try:
                quad = self.quadratic()
            except ValueError:
                pass
        # a quadratic system's Jacobian is affine: one float product instead of the tape, on
        # bounded boxes (decided per box, so a box's impact does not depend on its batch)
        fin = np.all(np.isfinite(lo) & np.isfinite(hi), axis=1)
        if quad is not None and fin.all() and kernel is not None:
            return kernel.quadratic_impact(quad, lo, hi, aggregate)
        return aggregate_impact(self._impact_entries(lo, hi, fin, quad, kernel), aggregate)

    def _impact_entries(self, lo, hi, fin, quad, kernel: TapeEvaluator | None) -> np.ndarray:
        """:meth:`impact` before the aggregation, (N, neq, n): ``mag(J_ij(X)) · w(X_j)`` with the
        quadratic form's Jacobian on the bounded boxes (``fin``), the tape's on the others."""
        if quad is None or not fin.any():
            jlo, jhi = self.jacobian(lo, hi, kernel)
        elif fin.all():
            jlo, jhi = quad.jacobian(lo, hi)
        else:
            jlo = np.empty((len(lo), self.neq, self.nvars))
            jhi = np.empty_like(jlo)
            jlo[fin], jhi[fin] = quad.jacobian(lo[fin], hi[fin])
            jlo[~fin], jhi[~fin] = self.jacobian(lo[~fin], hi[~fin], kernel)
        return np.maximum(np.abs(jlo), np.abs(jhi)) * (hi - lo)[:, None, :]

    def eval_and_jacobian(self, lo, hi, with_defined: bool = False, kernel: TapeEvaluator | None = None):
        """Equations and Jacobian in one pass over the shared tape.

        With ``with_defined`` also returns a mask, True for the boxes on which
        every operation of the equations and of their Jacobian is defined at
        every point (no square root of a negative, no division by an interval
        containing 0, ...). Only there is f proven C¹ on the whole box, which
        the Krawczyk and Newton existence/uniqueness arguments need.

        ``kernel``: what evaluates the tape (a :class:`TapeEvaluator`, None: numpy; the same floats and
        mask either way).
        """
        J = self.jac_nodes
        feq = self.f_nodes[: self.neq]
        outs = np.concatenate([feq, J.ravel()])
        plan = self.tape.plan(outs)
        n = np.shape(lo)[0]
        # with the mask, every node of the plan is an output (the mask reads them all)
        got = None if kernel is None else kernel.tape_values(self.tape, plan if with_defined else outs, lo, hi)
        if got is not None:
            vals_lo, vals_hi = got
            if not with_defined:
                m = self.neq
                return (np.ascontiguousarray(vals_lo[:, :m]), np.ascontiguousarray(vals_hi[:, :m]),
                        vals_lo[:, m:].reshape(n, *J.shape),
                        vals_hi[:, m:].reshape(n, *J.shape))
            at_f, at_j = np.searchsorted(plan, feq), np.searchsorted(plan, J.ravel())
            return (vals_lo[:, at_f], vals_hi[:, at_f], vals_lo[:, at_j].reshape(n, *J.shape),
                    vals_hi[:, at_j].reshape(n, *J.shape), self._defined_rows(vals_lo, vals_hi, plan))
        vlo, vhi = self.tape.forward(lo, hi, outs)
        flo, fhi = vlo[feq].T.copy(), vhi[feq].T.copy()
        jlo = vlo[J.ravel()].T.reshape(n, *J.shape).copy()
        jhi = vhi[J.ravel()].T.reshape(n, *J.shape).copy()
        if not with_defined:
            return flo, fhi, jlo, jhi
        return flo, fhi, jlo, jhi, self._defined(vlo, vhi, plan)

    def _defined_rows(self, vals_lo, vals_hi, plan) -> np.ndarray:
        """:meth:`_defined` from the values of the nodes ``plan`` as columns (N, len(plan))."""
        ok = np.all(np.isfinite(vals_lo) & np.isfinite(vals_hi), axis=1)
        at = {int(k): i for i, k in enumerate(plan)}
        for k in plan:
            nd = self.tape.nodes[k]
            if nd.op == SQRT:
                ok &= vals_lo[:, at[nd.a]] >= 0
            elif nd.op == LOG:
                ok &= vals_lo[:, at[nd.a]] > 0
            elif nd.op == DIV:
                ok &= (vals_lo[:, at[nd.b]] > 0) | (vals_hi[:, at[nd.b]] < 0)
            elif nd.op in (ASIN, ACOS):
                ok &= (vals_lo[:, at[nd.a]] >= -1) & (vals_hi[:, at[nd.a]] <= 1)
        return ok

    def _defined(self, vlo, vhi, plan) -> np.ndarray:
        """True per box where every node in ``plan`` is defined on the whole box (and finite)."""
        ok = np.ones(vlo.shape[1], dtype=bool)
        for k in plan:
            nd = self.tape.nodes[k]
            op = nd.op
            if op == SQRT:
                ok &= vlo[nd.a] >= 0
            elif op == LOG:
                ok &= vlo[nd.a] > 0
            elif op == DIV:
                ok &= (vlo[nd.b] > 0) | (vhi[nd.b] < 0)
            elif op in (ASIN, ACOS):
                ok &= (vlo[nd.a] >= -1) & (vhi[nd.a] <= 1)
            ok &= np.isfinite(vlo[k]) & np.isfinite(vhi[k])
        return ok

    def eval_centered(self, lo, hi):
        """Mean-value form of the equations intersected with the natural extension.

        ``f(X) ⊆ f(c) + J(X)(X − c)`` with ``c = mid X`` (f(c) enclosed on the
        point box), valid because X is convex and f is C¹ where J(X) is finite.
        """
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        c = ia.mid(lo, hi)
        fclo, fchi = self.eval(c, c, range(self.neq))
        nlo, nhi, jlo, jhi, ok = self._eval_jac_rows_defined(lo, hi)
        dlo, dhi = ia.sub(lo, hi, c, c)
        plo, phi = matmul(jlo, jhi, dlo, dhi)
        mlo, mhi = ia.add(fclo, fchi, plo, phi)
        # the mean-value form needs f_i C¹ on the whole box (else f(c) may be
        # empty, or the segment may cross a pole): natural extension there
        mlo, mhi = np.where(ok, mlo, -np.inf), np.where(ok, mhi, np.inf)
        return ia.intersect(mlo, mhi, nlo, nhi)

    def _eval_jac_rows_defined(self, lo, hi):
        """:meth:`eval_and_jacobian` plus a per-equation mask (N, neq): f_i and row i of J defined on the box."""
        J = self.jac_nodes
        feq = self.f_nodes[: self.neq]
        outs = np.concatenate([feq, J.ravel()])
        vlo, vhi = self.tape.forward(lo, hi, outs)
        n = np.shape(lo)[0]
        flo, fhi = vlo[feq].T.copy(), vhi[feq].T.copy()
        jlo = vlo[J.ravel()].T.reshape(n, *J.shape).copy()
        jhi = vhi[J.ravel()].T.reshape(n, *J.shape).copy()
        ok = np.empty((n, self.neq), dtype=bool)
        for i in range(self.neq):
            ok[:, i] = self._defined(vlo, vhi, self.tape.plan([feq[i], *J[i]]))
        return flo, fhi, jlo, jhi, ok

    def eval_monotone(self, lo, hi):
        """Natural extension sharpened by monotonicity (gradient signs) of each equation.

        Where ``0 ∉ ∂f_i/∂x_j(X)`` the variable ``x_j`` is fixed to the endpoint
        that minimizes (maximizes) ``f_i``, which is valid since moving that
        coordinate to the endpoint cannot cross a stationary point.
        """
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        n, d = lo.shape
        m = self.neq
        _, _, jlo, jhi, ok = self._eval_jac_rows_defined(lo, hi)
        # a one-signed derivative enclosure proves monotonicity only where f_i
        # is C¹ on the whole box (1/x on [-1, 2] has J = [-inf, -1/4] but jumps;
        # sqrt on [-1, 4] is undefined at the endpoint -1)
        inc = (jlo >= 0) & ok[:, :, None]          # (N, m, d)
        dec = (jhi <= 0) & ok[:, :, None] & ~inc
        blo = np.broadcast_to(lo[:, None, :], (n, m, d)).copy()
        bhi = np.broadcast_to(hi[:, None, :], (n, m, d)).copy()
        # box for the lower bound of f_i: increasing vars at lo, decreasing at hi
        low_lo = np.where(dec, bhi, blo)
        low_hi = np.where(inc, blo, bhi)
        up_lo = np.where(inc, bhi, blo)
        up_hi = np.where(dec, blo, bhi)
        flo, _ = self.eval(low_lo.reshape(n * m, d), low_hi.reshape(n * m, d), range(m))
        _, fhi = self.eval(up_lo.reshape(n * m, d), up_hi.reshape(n * m, d), range(m))
        diag = np.arange(m)
        flo = flo.reshape(n, m, m)[:, diag, diag]
        fhi = fhi.reshape(n, m, m)[:, diag, diag]
        nlo, nhi = self.eval(lo, hi, range(m))
        return ia.intersect(flo, fhi, nlo, nhi)

    # ------------------------------------------------------------------
    # float evaluations (for polishing points; not used for any proof)
    def f_float(self, x: np.ndarray) -> np.ndarray:
        """Float values of the equations at points ``x`` of shape (d,) or (N, d)."""
        if self._float_f is None:
            self._float_f = sympy.lambdify([self.symbols], self.equations, "numpy")
        x = np.asarray(x, float)
        if x.ndim == 1:
            return np.array(self._float_f(x), dtype=float)
        return np.stack([np.broadcast_to(v, x.shape[:1]) for v in self._float_f(x.T)], axis=-1)

    def __getstate__(self):
        # lambdified float functions are rebuilt on demand (they do not pickle)
        state = self.__dict__.copy()
        state["_float_f"] = None
        return state

    def __repr__(self) -> str:
        return f"System({self.neq} equations, {len(self.constraints) - self.neq} inequalities, {self.nvars} variables, {len(self.tape)} tape nodes)"
