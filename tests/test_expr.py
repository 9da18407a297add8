"""Tapes and evaluation forms (:mod:`intervalcdpr.expr`).

* tape structure: shared subexpressions are single nodes (also between the
  functions and their derivatives), ``print(tape)`` lists every node,
  unsupported sympy nodes raise ``ValueError`` naming the node, and constants
  are enclosed (1/10 and sqrt(2)/2 are not points; integers are);
* inclusion (hypothesis, against mpmath interval arithmetic at 256 bits):
  random expressions over x, y, z built from + - * / sqr pow sqrt exp log sin
  cos atan, random boxes and random points in them. The exact value at every
  point of the functions' domain lies in ``eval``, ``eval_centered`` and
  ``eval_monotone``, and the exact derivative (``sympy.diff``) in ``jacobian``;
  batched evaluation equals box-by-box evaluation;
* Berti's example and regressions for the domain handling of the centred and
  monotone forms.
"""
from __future__ import annotations

import contextlib
import io
import os
from fractions import Fraction

import mpmath
import numpy as np
import pytest
import sympy as sp
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from mpmath import iv
from mpmath.libmp import from_float, mpf_gt, mpf_lt

from intervalcdpr import expr as E
from intervalcdpr.expr import System
from intervalcdpr.solver import KERNELS, evaluator

x, y, z = sp.symbols("x y z")
XYZ = [x, y, z]
PREC = 256
PROP = settings(max_examples=int(os.environ.get("NEX", 200)), deadline=None, database=None, print_blob=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                       HealthCheck.data_too_large])


def B(*rows):
    """A batch (lo, hi) from rows of (lo_j, hi_j) pairs."""
    a = np.array(rows, dtype=float)
    return np.ascontiguousarray(a[:, :, 0]), np.ascontiguousarray(a[:, :, 1])


# --------------------------------------------------------------------------
# exact evaluation: sympy -> mpmath.iv at PREC bits (a rigorous enclosure of
# the exact value at a float point; raises OutOfDomain off the domain)
# --------------------------------------------------------------------------

class OutOfDomain(Exception):
    pass


class Unsupported(Exception):
    pass


@contextlib.contextmanager
def iv_precision(prec: int = PREC):
    old = iv.prec
    iv.prec = prec
    try:
        yield
    finally:
        iv.prec = old


def _nonzero(v):
    if v.a <= 0 <= v.b:
        raise OutOfDomain
    return v


def _sqrt(v):
    if v.a < 0:
        raise OutOfDomain
    return iv.sqrt(v)


def _log(v):
    if v.a <= 0:
        raise OutOfDomain
    return iv.log(v)


def _ipow(v, n: int):
    return v ** n if n >= 0 else 1 / _nonzero(v ** (-n))


def _atan(v):
    return iv.atan2(v, iv.mpf(1))


def _trig(f):
    """``f`` (iv sin or cos), or [-1, 1] for arguments beyond 2^64: mpmath reduces an argument
    modulo pi with pi to as many bits as the argument has, which for exp(exp(x)) can be more
    than any run can compute (a hang, not an error), and [-1, 1] holds the exact value anyway
    (the float tier itself returns it beyond 2^20)."""
    big = mpmath.mpf(2) ** 64

    def g(v):
        if abs(v.a) > big or abs(v.b) > big:
            return iv.mpf([-1, 1])
        return f(v)
    return g


_FUNCS = {sp.exp: lambda v: iv.exp(v), sp.log: _log, sp.sin: _trig(iv.sin),
          sp.cos: _trig(iv.cos), sp.atan: _atan}


def compile_iv(e):
    """Closure ``env -> iv enclosure`` of the exact value of sympy expression ``e`` (at the current iv.prec).

    ``env`` maps each symbol to a thin iv interval; off the domain it raises OutOfDomain.
    """
    if e.is_Symbol:
        return lambda env: env[e]
    if e.is_Rational:
        p, q = int(e.p), int(e.q)
        return lambda env: iv.mpf(p) / q
    if not e.free_symbols:
        # constant subexpression (2**(1/4), exp(1/3), pi, ...): 90 digits, then a 2^-240 relative ball
        v = sp.N(e, 90)
        if v.is_real is not True:      # e.g. sqrt(cos(2)): off the real domain wherever it is used

            def off_domain(env):
                raise OutOfDomain
            return off_domain
        m = mpmath.mpf(mpmath.mpmathify(str(v)))
        r = abs(m) * mpmath.mpf(2) ** -240 + mpmath.mpf(2) ** -1000
        lo, hi = m - r, m + r
        return lambda env: iv.mpf([lo, hi])
    if e.is_Add or e.is_Mul:
        parts = [compile_iv(a) for a in e.args]
        add = e.is_Add

        def op(env):
            acc = parts[0](env)
            for f in parts[1:]:
                acc = acc + f(env) if add else acc * f(env)
            return acc
        return op
    if e.is_Pow:
        base, n = compile_iv(e.base), e.exp
        if n.is_Integer:
            k = int(n)
            return lambda env: _ipow(base(env), k)
        if n.is_Rational and n.q == 2:
            k = int(n.p)
            return lambda env: _ipow(_sqrt(base(env)), k)
        raise Unsupported(str(e))
    if e.func in _FUNCS:
        g, a = _FUNCS[e.func], compile_iv(e.args[0])
        return lambda env: g(a(env))
    raise Unsupported(f"{e.func.__name__}: {e}")


def exact_at(fn, env):
    """``fn(env)`` (an iv enclosure of the exact value), or None off the domain, or when mpmath
    cannot represent the value (e.g. exp(exp(1/z)) at z = 5e-53: an exponent of 10^52 digits)."""
    try:
        return fn(env)
    except (OutOfDomain, ZeroDivisionError, ValueError, OverflowError):
        return None


def point_env(point):
    return {s: iv.mpf(float(v)) for s, v in zip(XYZ, point)}


def consistent(v, lo, hi) -> bool:
    """Could the exact value enclosed in ``v`` lie in [lo, hi]? (False proves it does not.)"""
    va, vb = v._mpi_
    return not (mpf_lt(vb, from_float(float(lo))) or mpf_gt(va, from_float(float(hi))))


# --------------------------------------------------------------------------
# random expressions
# --------------------------------------------------------------------------

_leaf = st.one_of(
    st.sampled_from(XYZ),
    st.sampled_from(XYZ),
    st.integers(-3, 3).map(sp.Integer),
    st.tuples(st.integers(-5, 5), st.integers(2, 7)).map(lambda t: sp.Rational(*t)),
)


def _extend(kids):
    return st.one_of(
        st.tuples(kids, kids).map(lambda t: t[0] + t[1]),
        st.tuples(kids, kids).map(lambda t: t[0] - t[1]),
        st.tuples(kids, kids).map(lambda t: t[0] * t[1]),
        st.tuples(kids, kids).map(lambda t: t[0] / t[1]),
        kids.map(lambda a: a ** 2),
        st.tuples(kids, st.integers(-3, 4)).map(lambda t: t[0] ** t[1]),
        kids.map(sp.sqrt),
        kids.map(sp.exp),
        kids.map(sp.log),
        kids.map(sp.sin),
        kids.map(sp.cos),
        kids.map(sp.atan),
    )


def _usable(e) -> bool:
    return not (e.has(sp.I) or e.has(sp.zoo) or e.has(sp.nan) or e.has(sp.oo) or e.has(-sp.oo))


expressions = st.recursive(_leaf, _extend, max_leaves=7).map(sp.sympify).filter(_usable)


def _extend_exact(kids):
    # the operations the compiled kernels run (intervalcdpr.compiled.COMPILED_OPS), derivatives included
    return st.one_of(
        st.tuples(kids, kids).map(lambda t: t[0] + t[1]),
        st.tuples(kids, kids).map(lambda t: t[0] - t[1]),
        st.tuples(kids, kids).map(lambda t: t[0] * t[1]),
        kids.map(lambda a: a ** 2),
    )


#: expressions whose tapes and derivative tapes the compiled kernels evaluate (most of them: sympy
#: writes some products as powers, which run on the numpy path)
exact_expressions = st.recursive(_leaf, _extend_exact, max_leaves=7).map(sp.sympify)

coord = st.floats(-3, 3)
width = st.one_of(st.just(0.0), st.floats(1e-9, 1e-3), st.floats(1e-3, 3.0))
boxes = st.lists(st.tuples(coord, width), min_size=3, max_size=3)
NBOX, NPTS = 4, 5


@st.composite
def batches(draw):
    """NBOX boxes in (x, y, z), NPTS points in each (the two extreme corners and random points).

    The first box and one point in it are drawn by hypothesis (so they shrink);
    the rest come from a numpy generator seeded by hypothesis: widths
    log-uniform in [1e-9, 3] or 0, corners in [-3, 3].
    """
    cw = draw(boxes)
    t0 = np.array(draw(st.lists(st.floats(0, 1), min_size=3, max_size=3)))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    lo = [np.array([c for c, _ in cw])]
    hi = [lo[0] + np.array([w for _, w in cw])]
    for _ in range(NBOX - 1):
        blo = rng.uniform(-3, 3, 3)
        w = np.where(rng.random(3) < 0.15, 0.0, 10 ** rng.uniform(-9, np.log10(3), 3))
        lo.append(blo)
        hi.append(blo + w)
    lo, hi = np.array(lo), np.array(hi)
    pts = []
    for b in range(NBOX):
        ts = [np.zeros(3), np.ones(3), t0 if b == 0 else rng.random(3)] + [rng.random(3) for _ in range(NPTS - 3)]
        pts.append([np.clip(lo[b] + t * (hi[b] - lo[b]), lo[b], hi[b]) for t in ts])
    return lo, hi, pts


def make_system(exprs):
    try:
        S = System(exprs, XYZ)
        S.jac_nodes  # noqa: B018  (compile the derivatives too)
    except ValueError:
        # sympy may fold sqrt(sqrt(x)) into x**(1/4), which tapes do not support
        assume(False)
    return S


CASES = {"points": 0, "compiled": 0}


@PROP
@pytest.mark.parametrize("name", KERNELS)
@given(st.lists(st.one_of(expressions, exact_expressions), min_size=2, max_size=2), batches())
def test_inclusion_random_expressions(name, exprs, batch):
    """``name``: what evaluates ``eval`` and ``jacobian`` (the compiled kernels where every
    operation is one they compile, else the numpy code)."""
    kernel = evaluator(name)
    S = make_system(exprs)
    lo, hi, pts = batch
    m = S.neq
    n_lo, n_hi = S.eval(lo, hi, kernel=kernel)
    c_lo, c_hi = S.eval_centered(lo, hi)
    m_lo, m_hi = S.eval_monotone(lo, hi)
    j_lo, j_hi = S.jacobian(lo, hi, kernel=kernel)
    CASES["compiled"] += kernel is not None and kernel.encoded(S.tape, S.jac_nodes.ravel()) is not None
    for arr in (n_lo, n_hi, c_lo, c_hi, m_lo, m_hi, j_lo, j_hi):
        assert not np.isnan(arr).any()
    assert n_lo.shape == (len(lo), m) and j_lo.shape == (len(lo), m, 3)
    # the centred and monotone forms are intersected with the natural form
    for flo, fhi in ((c_lo, c_hi), (m_lo, m_hi)):
        assert np.all((flo > fhi) | ((flo >= n_lo) & (fhi <= n_hi)))
    exprs = S.equations
    fs = [compile_iv(e) for e in exprs]
    ds = [[compile_iv(sp.diff(e, s)) if s in e.free_symbols else None for s in XYZ] for e in exprs]
    with iv_precision():
        for b, points in enumerate(pts):
            for p in points:
                CASES["points"] += 1
                env = point_env(p)
                for i, e in enumerate(exprs):
                    v = exact_at(fs[i], env)
                    if v is None:
                        continue
                    for name, flo, fhi in (("eval", n_lo, n_hi), ("eval_centered", c_lo, c_hi),
                                           ("eval_monotone", m_lo, m_hi)):
                        assert consistent(v, flo[b, i], fhi[b, i]), (name, e, lo[b], hi[b], p, v, flo[b, i], fhi[b, i])
                    for j in range(3):
                        if ds[i][j] is None:        # f_i does not read x_j: the entry is exactly 0
                            assert j_lo[b, i, j] <= 0.0 <= j_hi[b, i, j]
                            continue
                        dv = exact_at(ds[i][j], env)
                        if dv is None:
                            continue
                        assert consistent(dv, j_lo[b, i, j], j_hi[b, i, j]), \
                            ("jacobian", e, XYZ[j], lo[b], hi[b], p, dv, j_lo[b, i, j], j_hi[b, i, j])
    # batch = box by box, bit for bit (one box of the batch)
    b = len(lo) - 1
    one = (lo[b:b + 1], hi[b:b + 1])
    for full, f in (((n_lo, n_hi), lambda a, b: S.eval(a, b, kernel=kernel)), ((c_lo, c_hi), S.eval_centered),
                    ((m_lo, m_hi), S.eval_monotone), ((j_lo, j_hi), lambda a, b: S.jacobian(a, b, kernel))):
        slo, shi = f(*one)
        np.testing.assert_array_equal(slo[0], full[0][b])
        np.testing.assert_array_equal(shi[0], full[1][b])


@PROP
@given(st.lists(expressions, min_size=2, max_size=2), batches())
def test_compact_tape_computes_the_full_tapes_values(exprs, batch):
    """Tape.compact: the nodes of some outputs as a tape of their own gives, bit for bit, the
    full tape's enclosures of those outputs (outputs in any order, repeated, from the functions
    and from the Jacobian), with no node the outputs do not need."""
    S = make_system(exprs)
    lo, hi, _ = batch
    outs = [int(S.f_nodes[1]), *(int(k) for k in S.jac_nodes.ravel()[:3]), int(S.f_nodes[0]), int(S.f_nodes[1])]
    vlo, vhi = S.tape.forward(lo, hi, outs)
    tape, at = S.tape.compact(outs)
    assert len(tape) == len(S.tape.plan(outs)) <= len(S.tape)
    clo, chi = tape.forward(lo, hi, at)
    np.testing.assert_array_equal(clo[at], vlo[outs])
    np.testing.assert_array_equal(chi[at], vhi[outs])


def test_inclusion_case_count():
    """The property test above checked several thousand (box, point) cases (run in file order), and
    the compiled kernels evaluated the Jacobian in some of them."""
    if CASES["points"] == 0:
        pytest.skip("run together with test_inclusion_random_expressions")
    assert CASES["points"] >= 2000, CASES
    assert CASES["compiled"] >= 20, CASES


@settings(max_examples=int(os.environ.get("NEX", 200)) // 3, deadline=None, database=None, print_blob=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much, HealthCheck.data_too_large])
@given(expressions, batches())
def test_inclusion_inequality_constraints(g, batch):
    """eval() covers inequality constraints too (the same tape, after the equations)."""
    try:
        S = System([x - y], XYZ, inequalities=[g, (g + 1, -1.0, 2.0)])
    except ValueError:
        assume(False)
    lo, hi, pts = batch
    flo, fhi = S.eval(lo, hi)
    assert flo.shape == (len(lo), 3)
    assert list(S.c_lo[1:]) == [-np.inf, -1.0] and list(S.c_hi[1:]) == [0.0, 2.0]
    fs = [compile_iv(c.expr) for c in S.constraints]
    with iv_precision():
        for b, points in enumerate(pts):
            for p in points:
                env = point_env(p)
                for k, f in enumerate(fs):
                    v = exact_at(f, env)
                    if v is not None:
                        assert consistent(v, flo[b, k], fhi[b, k]), (S.constraints[k], p, v, flo[b, k], fhi[b, k])


# --------------------------------------------------------------------------
# tapes
# --------------------------------------------------------------------------

def test_repeated_subexpressions_share_nodes():
    S = System([(x + y) ** 2 + sp.sin(x + y), (x + y) ** 2 * y], [x, y])
    ops = [nd.op for nd in S.tape.nodes]
    # x, y, x+y, (x+y)^2, sin(x+y), sum, product: nothing duplicated
    assert len(S.tape) == 7
    assert ops.count(E.ADD) == 2 and ops.count(E.SQR) == 1 and ops.count(E.SIN) == 1 and ops.count(E.MUL) == 1
    # hash-consing: the node list has no two equal nodes
    assert len(set(S.tape.nodes)) == len(S.tape)
    # the derivatives reuse x+y (cos(x+y) reads the same node as sin(x+y))
    J = S.jac_nodes
    assert J.shape == (2, 2)
    add_xy = [i for i, nd in enumerate(S.tape.nodes) if nd.op == E.ADD and {nd.a, nd.b} == {0, 1}]
    assert len(add_xy) == 1
    cos_nodes = [nd for nd in S.tape.nodes if nd.op == E.COS]
    assert len(cos_nodes) == 1 and cos_nodes[0].a == add_xy[0]
    assert len(set(S.tape.nodes)) == len(S.tape)
    # symmetric derivatives d/dx (x+y)^2 = d/dy (x+y)^2 are one node
    S2 = System([(x + y) ** 2], [x, y])
    assert S2.jac_nodes[0, 0] == S2.jac_nodes[0, 1]


def test_shared_node_count_grows_linearly():
    """u_{k+1} = exp(sin(u_k) cos(u_k)) reads u_k twice: as a tree 2^6 copies, as a DAG 4 nodes per level."""
    u = x
    for _ in range(6):
        u = sp.exp(sp.sin(u) * sp.cos(u))
    S = System([u, u + y], [x, y])
    # x, y, 6 levels of (sin, cos, mul, exp), and u + y
    assert len(S.tape) == 2 + 6 * 4 + 1
    assert sorted(E.OPNAMES[nd.op] for nd in S.tape.nodes[2:]).count("exp") == 6


def test_print_tape_lists_every_node():
    S = System([x ** 3 - 2 * x * y + sp.Rational(1, 10), sp.sqrt(x) - sp.exp(y)], [x, y])
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        print(S.tape)
    lines = buf.getvalue().strip().splitlines()
    assert len(lines) == len(S.tape)
    for i, (line, nd) in enumerate(zip(lines, S.tape.nodes)):
        assert line.startswith(f"v{i} = ")
        if nd.op == E.VAR:
            assert f"x[{nd.a}]" in line
        elif nd.op == E.CONST:
            assert repr(nd.lo) in line and repr(nd.hi) in line
        else:
            assert E.OPNAMES[nd.op] in line
    assert "pow v0 3" in buf.getvalue() and "sqrt v0" in buf.getvalue()
    assert "tape nodes" in repr(S)


@pytest.mark.parametrize("bad, name", [
    (sp.sinh(x), "sinh"),
    (sp.floor(x), "floor"),
    (sp.Function("g")(x), "g"),
    (sp.erf(x), "erf"),
    (x ** sp.Rational(1, 3), "x**(1/3)"),
    (x ** y, "x**y"),
])
def test_unsupported_nodes_raise_valueerror_naming_them(bad, name):
    with pytest.raises(ValueError) as info:
        System([bad + y, y], [x, y])
    assert name in str(info.value)


def test_unknown_symbol_raises():
    with pytest.raises(ValueError, match="a"):
        System([x + sp.Symbol("a")], [x])


def _const_nodes(S):
    return [nd for nd in S.tape.nodes if nd.op == E.CONST]


@pytest.mark.parametrize("c, exact", [
    (sp.Rational(1, 10), Fraction(1, 10)),
    (sp.Rational(7, 3), Fraction(7, 3)),
    (sp.Float("0.1"), None),
])
def test_rational_constants_enclosed(c, exact):
    S = System([x - c], [x])
    (nd,) = _const_nodes(S)
    if exact is None:          # a sympy Float stands for its binary value: exact point
        assert nd.lo == nd.hi == 0.1
        return
    assert nd.lo < nd.hi
    assert Fraction(nd.lo) < exact < Fraction(nd.hi)
    assert np.nextafter(nd.lo, np.inf) == nd.hi       # the thinnest enclosure


@pytest.mark.parametrize("c", [sp.sqrt(2) / 2, sp.pi, sp.pi / 6, sp.E, sp.cos(sp.pi / 7), sp.log(3)])
def test_irrational_constants_enclosed(c):
    S = System([x - c], [x])
    (nd,) = _const_nodes(S)
    assert nd.lo < nd.hi
    with mpmath.workprec(400):
        v = mpmath.mpf(sp.N(c, 120))
        assert mpmath.mpf(nd.lo) < v < mpmath.mpf(nd.hi)
    # evaluating x - c at the float nearest c does not give a point 0
    p = np.array([[float(c)]])
    lo, hi = S.eval(p, p)
    assert lo[0, 0] <= 0 <= hi[0, 0] and lo[0, 0] < hi[0, 0]


def test_integer_constants_are_points():
    S = System([x - 3, 2 * x], [x])
    consts = sorted((nd.lo, nd.hi) for nd in _const_nodes(S))
    assert all(lo == hi for lo, hi in consts)
    lo, hi = S.eval(np.array([[1.5]]), np.array([[1.5]]))
    assert np.all(lo <= [[-1.5, 3.0]]) and np.all([[-1.5, 3.0]] <= hi)


# --------------------------------------------------------------------------
# evaluation forms: reference values
# --------------------------------------------------------------------------

def test_berti_dependency_example():
    """x^2 - 2x + 1 on [4, 5]: natural form ⊇ [7, 18], exact range [9, 16] (Berti eq. 1)."""
    S = System([x ** 2 - 2 * x + 1], [x])
    lo, hi = np.array([[4.0]]), np.array([[5.0]])
    nlo, nhi = S.eval(lo, hi)
    assert nlo[0, 0] <= 7.0 and 18.0 <= nhi[0, 0]
    assert nlo[0, 0] > 7.0 - 1e-9 and nhi[0, 0] < 18.0 + 1e-9
    mlo, mhi = S.eval_monotone(lo, hi)
    assert mlo[0, 0] <= 9.0 <= mlo[0, 0] + 1e-9
    assert mhi[0, 0] - 1e-9 <= 16.0 <= mhi[0, 0]
    clo, chi = S.eval_centered(lo, hi)
    assert clo[0, 0] <= 9.0 and 16.0 <= chi[0, 0]
    assert clo[0, 0] > 7.0 and chi[0, 0] < 18.0       # the centred form also beats [7, 18]
    # the factored form has a single occurrence of x: exact already
    F = System([(x - 1) ** 2], [x])
    flo, fhi = F.eval(lo, hi)
    assert flo[0, 0] <= 9.0 <= flo[0, 0] + 1e-9 and fhi[0, 0] - 1e-9 <= 16.0 <= fhi[0, 0]


def test_centered_form_is_quadratic_in_width():
    """Overestimation of the centred form shrinks like w^2, the natural one like w."""
    S = System([x ** 2 - 2 * x * y + y ** 2 + x], [x, y])      # (x - y)^2 + x
    over_n, over_c = [], []
    for w in (1e-1, 1e-2, 1e-3):
        lo, hi = np.array([[1.0, 0.2]]), np.array([[1.0 + w, 0.2 + w]])
        nlo, nhi = S.eval(lo, hi)
        clo, chi = S.eval_centered(lo, hi)
        # increasing in x, decreasing in y on the box: the range is reached at corners
        exact = ((0.8 - w) ** 2 + 1.0, (0.8 + w) ** 2 + 1.0 + w)
        assert nlo[0, 0] <= exact[0] and exact[1] <= nhi[0, 0]
        assert clo[0, 0] <= exact[0] and exact[1] <= chi[0, 0]
        over_n.append((exact[0] - nlo[0, 0]) + (nhi[0, 0] - exact[1]))
        over_c.append((exact[0] - clo[0, 0]) + (chi[0, 0] - exact[1]))
    assert over_n[2] > 0.05 * over_n[1]              # linear: about 1/10 per decade
    assert over_c[2] < 0.02 * over_c[1] + 1e-12      # quadratic: about 1/100 per decade
    assert over_c[2] < 0.01 * over_n[2]


def test_monotone_form_multi_equation_and_variable():
    """Per equation and variable: f1 increasing in x and y, f2 decreasing in x and increasing in y."""
    S = System([x ** 2 + x * y, y ** 3 - y * x], [x, y])
    lo, hi = np.array([[1.0, 2.0]]), np.array([[2.0, 3.0]])
    mlo, mhi = S.eval_monotone(lo, hi)
    # f1 increasing in both: exact range [1+2, 4+6]; f2: d/dy = 3y^2 - x > 0, d/dx = -y < 0
    assert mlo[0, 0] == pytest.approx(3.0) and mhi[0, 0] == pytest.approx(10.0)
    assert mlo[0, 1] == pytest.approx(8.0 - 4.0) and mhi[0, 1] == pytest.approx(27.0 - 3.0)
    assert mlo[0, 0] <= 3.0 and mhi[0, 0] >= 10.0 and mlo[0, 1] <= 4.0 and mhi[0, 1] >= 24.0


# --------------------------------------------------------------------------
# regressions: the forms on boxes that leave the domain (fixed in expr.py)
# --------------------------------------------------------------------------

def test_monotone_form_box_crossing_domain_boundary():
    """sqrt on [-1, 4]: J = [1/4, inf] looks increasing, but sqrt(-1) is empty.

    Was: eval_monotone returned EMPTY although sqrt([0, 4]) = [0, 2].
    """
    S = System([sp.sqrt(x)], [x])
    lo, hi = S.eval_monotone(np.array([[-1.0]]), np.array([[4.0]]))
    assert lo[0, 0] <= 0.0 and 2.0 <= hi[0, 0]


def test_monotone_form_box_crossing_pole():
    """1/x on [-1, 2]: J = -1/x^2 = [-inf, -1/4] is one-signed, yet 1/x is not monotone there.

    Was: eval_monotone returned [0.5, -1] = EMPTY, losing 1/1 = 1 (and everything else).
    """
    S = System([1 / x], [x])
    lo, hi = S.eval_monotone(np.array([[-1.0], [0.0]]), np.array([[2.0], [2.0]]))
    assert lo[0, 0] <= -1.0 and 1.0 <= hi[0, 0]
    assert lo[1, 0] <= 0.5 and hi[1, 0] == np.inf        # (0, 2] -> [0.5, inf)


def test_centered_form_midpoint_outside_domain():
    """sqrt(x) on [-4, 1]: the midpoint -1.5 is outside the domain, so f(c) is empty.

    Was: eval_centered returned EMPTY although sqrt([0, 1]) = [0, 1]; same for log.
    """
    S = System([sp.sqrt(x), sp.log(y) + y], [x, y])
    lo, hi = S.eval_centered(np.array([[-4.0, -4.0]]), np.array([[1.0, 1.0]]))
    assert lo[0, 0] <= 0.0 and 1.0 <= hi[0, 0]
    assert lo[0, 1] == -np.inf and 1.0 <= hi[0, 1]


def test_forms_still_sharpen_other_equations_of_the_box():
    """Only the equation that is undefined on the box falls back to the natural form."""
    S = System([x ** 2 - 2 * x + 1, sp.sqrt(y)], [x, y])
    lo, hi = np.array([[4.0, -1.0]]), np.array([[5.0, 4.0]])
    mlo, mhi = S.eval_monotone(lo, hi)
    assert mlo[0, 0] == pytest.approx(9.0) and mhi[0, 0] == pytest.approx(16.0)
    assert mlo[0, 1] <= 0.0 and mhi[0, 1] >= 2.0


def test_defined_mask():
    S = System([sp.sqrt(x) - y, sp.log(y) + 1 / (x - 1)], [x, y])
    lo = np.array([[0.1, 0.1], [-0.1, 0.1], [0.1, -0.1], [0.5, 0.5], [2.0, 1.0]])
    hi = np.array([[0.5, 0.5], [0.5, 0.5], [0.5, 0.5], [1.5, 0.7], [3.0, 2.0]])
    *_, ok = S.eval_and_jacobian(lo, hi, with_defined=True)
    assert ok.tolist() == [True, False, False, False, True]


def test_impact_is_the_smear_of_each_variable():
    x, y = sp.symbols("x y")
    S = System([x * y - 1, x + 3 * y], [x, y])
    lo, hi = np.array([[1.0, -2.0], [0.0, 0.0]]), np.array([[2.0, 1.0], [0.5, 4.0]])
    # J = [[y, x], [1, 3]]: mag(J_ij) * w(X_j), summed or maxed over the equations i
    mag = np.array([[[2.0, 2.0], [1.0, 3.0]], [[4.0, 0.5], [1.0, 3.0]]])
    want = mag * (hi - lo)[:, None, :]
    np.testing.assert_allclose(S.impact(lo, hi, "sum"), want.sum(axis=1))
    np.testing.assert_allclose(S.impact(lo, hi, "max"), want.max(axis=1))
    with pytest.raises(ValueError, match="aggregate"):
        S.impact(lo, hi, "mean")


_qx, _qy, _qz = sp.symbols("x y z")
_QUADRATIC = [sp.Rational(1, 3) * _qx ** 2 - _qy * _qz + sp.sqrt(2) * _qx - 7,
              (_qx - _qy) * (_qz + sp.Rational(1, 10)) + _qy ** 2,
              3 * _qx * _qy - _qz ** 2 + sp.Rational(5, 7) * _qz]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@pytest.mark.parametrize("name", KERNELS)
@given(st.lists(st.floats(-50, 50), min_size=3, max_size=3), st.lists(st.floats(0, 5), min_size=3, max_size=3),
       st.lists(st.floats(0, 1), min_size=3, max_size=3))
def test_quadratic_form_jacobian_encloses_the_exact_jacobian(name, centre, radius, where):
    """The matrix form's J(X) = B + X H holds the exact Jacobian (mpmath, 60 digits, the rational and
    irrational coefficients exact) at points of the box, and J(c) ⊆ jm ± jr at the point c; the
    smear impact from it (``name``: the compiled one is a fused pass of its own) bounds
    ``|∂f_i/∂x_j| w_j`` at those points (up to the rounding of that float product)."""
    S = System(_QUADRATIC, [_qx, _qy, _qz])
    Q = S.quadratic()
    c, r = np.array(centre), np.array(radius)
    lo, hi = c - r, c + r
    jlo, jhi = Q.jacobian(lo[None], hi[None])
    impact = S.impact(lo[None], hi[None], "max", evaluator(name))[0]
    p = lo + np.array(where) * (hi - lo)
    jm, jr = Q.jacobian_mr(p[None])
    J = sp.Matrix(_QUADRATIC).jacobian([_qx, _qy, _qz])
    with mpmath.workdps(60):
        for i in range(3):
            for j in range(3):
                exact = mpmath.mpf(sp.N(J[i, j].subs({_qx: sp.Float(p[0], 60), _qy: sp.Float(p[1], 60),
                                                    _qz: sp.Float(p[2], 60)}), 60))
                assert jlo[0, i, j] <= exact <= jhi[0, i, j]
                assert abs(exact - mpmath.mpf(jm[0, i, j])) <= jr[0, i, j]
                # the impact is a float product mag(J) * w, rounded to nearest: within an ulp
                # (relative, or the smallest subnormal where the product underflows)
                ulp = mpmath.mpf(impact[j]) * mpmath.mpf(2) ** -52 + mpmath.mpf(2) ** -1074
                assert abs(exact) * mpmath.mpf(hi[j] - lo[j]) <= mpmath.mpf(impact[j]) + ulp


def test_quadratic_form_is_refused_for_higher_degrees_and_cached():
    x, y = sp.symbols("x y")
    S = System([x ** 3 - y, x + y], [x, y])
    with pytest.raises(ValueError, match="equation 1"):
        S.quadratic()
    with pytest.raises(ValueError, match="equation 1"):     # the refusal is kept, not recomputed
        S.quadratic()
    T = System([sp.sqrt(x) - y, x + y], [x, y])
    with pytest.raises(ValueError, match="not a polynomial"):
        T.quadratic()
    U = System([x * y - 1, x + 3 * y], [x, y])
    assert U.quadratic() is U.quadratic()


def test_relative_impact_normalizes_each_equation_first():
    x, y = sp.symbols("x y")
    S = System([x * y - 1, x + 3 * y], [x, y])
    lo, hi = np.array([[1.0, -2.0]]), np.array([[2.0, 1.0]])
    # impacts mag(J_ij) w_j: [[2 * 1, 2 * 3], [1 * 1, 3 * 3]] = [[2, 6], [1, 9]]; rows divided by
    # their sums 8 and 10, then summed over the equations
    want = np.array([[2 / 8 + 1 / 10, 6 / 8 + 9 / 10]])
    np.testing.assert_allclose(S.impact(lo, hi, "sumrel"), want)
    # a scaled equation changes the plain sum but not the relative one
    T = System([1000 * (x * y - 1), x + 3 * y], [x, y])
    np.testing.assert_allclose(T.impact(lo, hi, "sumrel"), want)
    assert not np.allclose(T.impact(lo, hi, "sum"), S.impact(lo, hi, "sum"))


def test_impact_of_a_batch_in_slices_is_each_box_own(monkeypatch):
    """Batches longer than MATRIX_SLICE are scored slice by slice: each box gets its own impact,
    also in a batch where a box is unbounded (that box is scored from the tape's Jacobian)."""
    import intervalcdpr.expr as E

    x, y, z = sp.symbols("x y z")
    S = System([x * y - z, x ** 2 + y ** 2 + z ** 2 - 4, x - 2 * y * z], [x, y, z])
    rng = np.random.default_rng(3)
    lo = rng.uniform(-2, 1, (40, 3))
    hi = lo + rng.uniform(0.01, 1.5, (40, 3))
    hi[11, 2] = np.inf
    for agg in ("max", "sum", "sumrel"):
        alone = np.concatenate([S.impact(lo[i:i + 1], hi[i:i + 1], agg) for i in range(len(lo))])
        assert not np.all(np.isfinite(alone[11])) and np.all(np.isfinite(np.delete(alone, 11, axis=0)))
        for size in (1, 6, 1000):
            monkeypatch.setattr(E, "MATRIX_SLICE", size)
            got = S.impact(lo, hi, agg)
            np.testing.assert_array_equal(got[np.isfinite(alone)], alone[np.isfinite(alone)])
            assert np.array_equal(np.isfinite(got), np.isfinite(alone)), (agg, size)
