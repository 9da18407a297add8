"""The solver's own evaluations on the compiled kernels give the numpy path's floats, bit for bit.

``kernel="compiled"`` (:data:`intervalcdpr.solver.KERNELS`: the evaluator
:class:`intervalcdpr.compiled_jacobian.CompiledEvaluator` passed to the tapes) routes the interval Jacobian
(:meth:`System.jacobian`, :meth:`System.eval_and_jacobian` and its definedness mask), the smear
impact (:meth:`System.impact`: the tape's Jacobian, or a quadratic system's fused pass
:func:`intervalcdpr.compiled_jacobian.quadratic_impact`) and the Krawczyk existence test's
evaluations (:func:`intervalcdpr.krawczyk.krawczyk`, ``newton_polish``, ``inflate``) through numba.
Checked here against the numpy path:

* on the batches a DGP search hands the bisector and the Krawczyk test (Berti's Example 1 and
  Carricato's 4-cable robot with free tension signs, all taut);
* on hypothesis-generated systems (quadratic ones with exact and enclosed coefficients, and
  systems of the other compiled operations: products of three, square roots, absolute values) and
  boxes with the awkward values (signed zeros, subnormals, huge and infinite ends, zero widths);
* the aggregation of the fused kernel against numpy's reductions, shape by shape.

Inclusion (the exact Jacobian and values inside the enclosures) is tested on both paths by the
property tests of ``tests/test_expr.py`` (parametrized over the kernels); the whole search on
Berti's Example 1 with either kernel by ``tests/test_compiled.py``.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import sympy as sp
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from intervalcdpr import krawczyk as K
from intervalcdpr import solver as S_
from intervalcdpr.errors import InputError
from intervalcdpr.expr import System
from intervalcdpr.solver import KERNELS
from intervalcdpr.robot import load_robot
from solvers.dgp import solve_dgp
from solvers.settings import DgpSettings

pytest.importorskip("numba")

from intervalcdpr.compiled_jacobian import EVALUATOR as C  # noqa: E402
from intervalcdpr.compiled_jacobian import aggregation_matches_numpy  # noqa: E402

AGGREGATES = ("max", "sum", "sumrel")
X = sp.symbols("x0:3")
PROP = settings(max_examples=120, deadline=None, database=None, print_blob=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.filter_too_much])


def same_bits(a, b) -> bool:
    """Equal arrays, floats as bit patterns (so -0.0 differs from +0.0), NaN where the other is NaN.

    A NaN's sign and payload are not compared: numpy and numba's code may give ``inf - inf`` NaNs of
    either sign (seen on point boxes at infinity), and nothing reads a NaN but comparisons and
    ``isnan``/``isfinite``, which see no sign."""
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape or a.dtype != b.dtype:
        return False
    if a.dtype.kind == "f":
        nan = np.isnan(a)
        if not np.array_equal(nan, np.isnan(b)):
            return False
        a, b = np.where(nan, 0.0, a), np.where(nan, 0.0, b)
        return np.array_equal(np.ascontiguousarray(a).view(np.int64), np.ascontiguousarray(b).view(np.int64))
    return np.array_equal(a, b)


def assert_same_evaluations(system, lo, hi):
    """Every kernel-switched evaluation of ``system`` over the batch: the same floats either way."""
    for with_defined in (False, True):
        want = system.eval_and_jacobian(lo, hi, with_defined=with_defined)
        got = system.eval_and_jacobian(lo, hi, with_defined=with_defined, kernel=C)
        assert len(want) == len(got)
        for w, g in zip(want, got):
            assert same_bits(w, g)
    for w, g in zip(system.jacobian(lo, hi), system.jacobian(lo, hi, kernel=C)):
        assert same_bits(w, g)
    for w, g in zip(system.eval(lo, hi), system.eval(lo, hi, kernel=C)):
        assert same_bits(w, g)
    with np.errstate(all="ignore"):
        for agg in AGGREGATES:
            assert same_bits(system.impact(lo, hi, agg), system.impact(lo, hi, agg, kernel=C)), agg


def assert_same_krawczyk(system, lo, hi):
    with np.errstate(all="ignore"):
        want = K.krawczyk(system, lo, hi)
        got = K.krawczyk(system, lo, hi, kernel=C)
    for field in ("k_lo", "k_hi", "verdict", "valid"):
        assert same_bits(getattr(want, field), getattr(got, field)), field
    return want


# --- captured DGP batches -------------------------------------------------------------------

def captured(robot: str, taut, max_boxes: int, **kw):
    """The batches a DGP search (its first ``max_boxes`` boxes) hands the smear bisector and the
    Krawczyk test, with the system."""
    smear, tests, systems = [], [], []
    choose, test = S_.Smear.choose, S_.krawczyk

    def keep_choose(self, lo, hi, w0, system=None, depth=None):
        smear.append((np.array(lo), np.array(hi), np.array(w0), self.aggregate))
        systems.append(system)
        return choose(self, lo, hi, w0, system, depth)

    def keep_test(system, lo, hi, kernel=None):
        tests.append((np.array(lo), np.array(hi)))
        return test(system, lo, hi, kernel)

    S_.Smear.choose, S_.krawczyk = keep_choose, keep_test
    try:
        solve_dgp(load_robot(robot), taut=[taut], max_boxes=max_boxes, settings=DgpSettings(), **kw)
    finally:
        S_.Smear.choose, S_.krawczyk = choose, test
    return systems[0], smear, tests


@pytest.fixture(scope="module", params=[("berti2012-ex1", (0, 1, 2), None, {}),
                                        ("carricato2012-4cable", (0, 1, 2, 3), 12_000, {"sign_free": True})],
                ids=["berti-all-taut", "carricato-sign-free"])
def dgp_batches(request):
    robot, taut, max_boxes, kw = request.param
    return captured(robot, taut, max_boxes, **kw)


def test_captured_batches_same_impact_and_choice(dgp_batches):
    system, smear, _ = dgp_batches
    assert len(smear) > 20 and sum(len(b[0]) for b in smear) > 4000
    for lo, hi, w0, agg in smear[::2]:
        for a in AGGREGATES:
            assert same_bits(system.impact(lo, hi, a), system.impact(lo, hi, a, C)), a
        want = S_.Smear(agg).choose(lo, hi, w0, system)
        assert same_bits(want, S_.Smear(agg, kernel="compiled").choose(lo, hi, w0, system))


def test_captured_batches_same_jacobian(dgp_batches):
    system, smear, _ = dgp_batches
    for lo, hi, _, _ in smear[::4]:
        assert_same_evaluations(system, lo, hi)
        c = 0.5 * lo + 0.5 * hi
        for w, g in zip(system.eval(c, c, range(system.neq)), system.eval(c, c, range(system.neq), kernel=C)):
            assert same_bits(w, g)


def test_captured_batches_same_existence_test(dgp_batches):
    """The Krawczyk test on the boxes the search tested, and on the smear's boxes (mostly too wide
    to prove anything: their K(X) and validity still agree), then the Newton polish and the
    epsilon-inflation of the zeros it proved."""
    system, smear, tests = dgp_batches
    unique = []
    for lo, hi in tests + [(lo, hi) for lo, hi, _, _ in smear[::8]]:
        res = assert_same_krawczyk(system, lo, hi)
        unique += [0.5 * lo[i] + 0.5 * hi[i] for i in np.flatnonzero(res.verdict == K.Verdict.UNIQUE)]
    if system.nvars == 12:
        assert tests and unique, "Berti's search proves its zeros"
    for c in unique[:4]:
        p, q = K.newton_polish(system, c), K.newton_polish(system, c, kernel=C)
        assert same_bits(p, q)
        for r, s in zip(K.inflate(system, p[None]), K.inflate(system, q[None], kernel=C)):
            for field in ("x", "exist_lo", "exist_hi", "unique_lo", "unique_hi"):
                assert same_bits(getattr(r, field), getattr(s, field))


def test_the_fused_aggregation_runs_on_the_dgp_shapes():
    """The shapes of the DGP's systems (12 and 20 unknowns) aggregate in the kernel; a single
    unknown (numpy sums a column pairwise) is left to numpy."""
    for n in (12, 20):
        for agg in AGGREGATES:
            assert aggregation_matches_numpy(n, n, agg)
    assert not aggregation_matches_numpy(5, 1, "sum")


# --- generated systems and boxes ------------------------------------------------------------

AWKWARD = st.sampled_from([0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 1e-300, -1e-300, 1.0, -1.0,
                           0.1, 3.0, -7.5, 1e150, -1e150, 1e300, -1e300, 1.7976931348623157e308])
END = st.one_of(AWKWARD, st.floats(-1e6, 1e6, allow_nan=False), st.floats(-4, 4, allow_nan=False))


@st.composite
def box_batches(draw, d: int = 3):
    """(lo, hi) of 1 to 12 boxes: awkward ends, zero widths, infinite ends in some boxes."""
    n = draw(st.integers(1, 12))
    lo, hi = np.empty((n, d)), np.empty((n, d))
    for i in range(n):
        for j in range(d):
            a, b = draw(END), draw(END)
            if draw(st.integers(0, 9)) == 0:
                b = a
            a, b = min(a, b), max(a, b)
            kind = draw(st.integers(0, 19))
            if kind == 0:
                a = -np.inf
            elif kind == 1:
                b = np.inf
            lo[i, j], hi[i, j] = a, b
    return lo, hi


COEF = st.one_of(st.integers(-5, 5).map(sp.Integer),
                 st.tuples(st.integers(-7, 7), st.integers(1, 9)).map(lambda t: sp.Rational(*t)),
                 st.sampled_from([sp.sqrt(2), -sp.sqrt(3) / 2, sp.Rational(1, 10), sp.pi / 4]))


@st.composite
def quadratic_systems(draw, exact: bool):
    """Three equations of degree <= 2 in three unknowns (coefficients integers if ``exact``)."""
    coef = st.integers(-5, 5).map(sp.Integer) if exact else COEF
    monomials = [sp.Integer(1), *X, *(X[j] * X[k] for j in range(3) for k in range(j, 3))]
    eqs = []
    for _ in range(3):
        terms = draw(st.lists(st.tuples(st.sampled_from(monomials), coef), min_size=1, max_size=6))
        e = sp.expand(sum((c * m for m, c in terms), sp.Integer(0)))
        eqs.append(e if e.free_symbols else e + X[len(eqs)])
    return System(eqs, list(X))


def _expressions(functions: bool):
    """Expressions of the compiled operations: polynomials (``+ - *``, squares) of any degree, and
    with ``functions`` also square roots and absolute values (whose derivatives divide, so that a
    system of them has its Jacobian on the numpy path and only its values compiled)."""
    leaf = st.one_of(st.sampled_from(X), st.integers(-3, 3).map(sp.Integer),
                     st.tuples(st.integers(-5, 5), st.integers(2, 7)).map(lambda t: sp.Rational(*t)))

    def extend(kids):
        ops = [st.tuples(kids, kids).map(lambda t: t[0] + t[1]),
               st.tuples(kids, kids).map(lambda t: t[0] - t[1]),
               st.tuples(kids, kids).map(lambda t: t[0] * t[1]),
               kids.map(lambda a: a ** 2)]
        if functions:
            ops += [kids.map(lambda a: sp.sqrt(a ** 2 + 1)), kids.map(sp.Abs)]
        return st.one_of(*ops)
    return st.recursive(leaf, extend, max_leaves=6)


@st.composite
def compiled_op_systems(draw, functions: bool = False):
    """Three equations in three unknowns of the compiled operations (``+ - * neg sqr``, and with
    ``functions`` ``sqrt abs``), of any degree."""
    expr = _expressions(functions)
    S = System([draw(expr) + X[i] for i in range(3)], list(X))
    if not functions:
        S.jac_nodes  # noqa: B018
    return S


@PROP
@given(st.one_of(quadratic_systems(True), quadratic_systems(False)), box_batches())
def test_generated_quadratic_systems(system, batch):
    lo, hi = batch
    system.quadratic()      # degree <= 2 by construction: the fused impact runs on the bounded boxes
    assert_same_evaluations(system, lo, hi)
    assert_same_krawczyk(system, lo, hi)


@PROP
@given(compiled_op_systems(), box_batches())
def test_generated_systems_of_the_compiled_operations(system, batch):
    lo, hi = batch
    # sympy writes x*x*x as a power (the numpy path's): such systems are left to the other tests
    assume(C.encoded(system.tape, system.jac_nodes.ravel()) is not None)
    assert_same_evaluations(system, lo, hi)
    assert_same_krawczyk(system, lo, hi)


@PROP
@given(compiled_op_systems(functions=True), box_batches())
def test_generated_values_with_square_roots_and_absolute_values(system, batch):
    lo, hi = batch
    assume(C.encoded(system.tape, system.f_nodes) is not None)
    for w, g in zip(system.eval(lo, hi), system.eval(lo, hi, kernel=C)):
        assert same_bits(w, g)
    c = 0.5 * lo + 0.5 * hi
    for w, g in zip(system.eval(c, c), system.eval(c, c, kernel=C)):
        assert same_bits(w, g)


@PROP
@given(st.integers(1, 40), st.integers(1, 25), st.sampled_from(AGGREGATES), st.integers(0, 2**32 - 1))
def test_fused_aggregation_is_numpys(neq, n, agg, seed):
    """The kernel aggregates where its order was checked to be numpy's, and where it does the
    result is numpy's on other entries too (every magnitude, zeros, infinities)."""
    from intervalcdpr.compiled_jacobian import AGGREGATES as MODES
    from intervalcdpr.compiled_jacobian import _aggregate_kernel
    from intervalcdpr.expr import aggregate_impact

    if not aggregation_matches_numpy(neq, n, agg):
        assert n == 1
        return
    rng = np.random.default_rng(seed)
    entries = rng.random((16, neq, n)) * 10.0 ** rng.integers(-300, 300, (16, neq, n))
    entries[rng.random(entries.shape) < 0.1] = 0.0
    entries[rng.random(entries.shape) < 0.02] = np.inf
    got = np.empty((16, n))
    with np.errstate(all="ignore"):
        _aggregate_kernel(entries, MODES[agg], got)
        assert same_bits(got, aggregate_impact(entries, agg))


def test_systems_outside_the_compiled_operations_run_the_numpy_path():
    x, y = sp.symbols("x y")
    S = System([x / (y + 3) - 1, sp.exp(x) - y], [x, y])
    assert C.encoded(S.tape, S.jac_nodes.ravel()) is None
    lo, hi = np.array([[-1.0, 0.5], [0.0, 1.0]]), np.array([[1.0, 2.0], [0.5, 1.5]])
    for w, g in zip(S.eval_and_jacobian(lo, hi, with_defined=True),
                    S.eval_and_jacobian(lo, hi, with_defined=True, kernel=C)):
        assert same_bits(w, g)


# --- the setting ----------------------------------------------------------------------------

def test_kernel_setting_is_validated_and_kept_out_of_fingerprints():
    from intervalcdpr.parallel import SolveJob

    x, y = sp.symbols("x y")
    S = System([x * y - 1, x - y], [x, y])
    with pytest.raises(InputError, match="Solver.kernel"):
        S_.Solver(S, kernel="fast")
    with pytest.raises(InputError, match="Smear.kernel"):
        S_.Smear("sum", kernel="fast")
    assert S_.evaluator("numpy") is None and S_.evaluator("compiled") is C
    assert KERNELS == ("numpy", "compiled")
    jobs = [SolveJob(S_.Solver(S, bisector=S_.Smear("sum", kernel=k), kernel=k)) for k in KERNELS]
    assert jobs[0].fingerprint() == jobs[1].fingerprint()
    assert [j.solver.kernel for j in jobs] == list(KERNELS)


def test_dgp_settings_switch_the_solver_kernels(monkeypatch):
    """``DgpSettings.hc4_kernel``, the one switch of the compiled kernels, reaches the solver, its
    bisector and the chunks of a parallel run (which rebuild the solver)."""
    from solvers.dgp import search_subset

    seen = []
    iterate = S_.Solver.iterate

    def spy(self, *args, **kw):
        seen.append(self.kernel)
        return iterate(self, *args, **kw)

    monkeypatch.setattr(S_.Solver, "iterate", spy)
    robot = load_robot("berti2012-ex1")
    for kernel in KERNELS:
        search, _ = search_subset(robot, None, (0, 1, 2), tension=(0, 2),
                                  settings=dataclasses.replace(DgpSettings(), hc4_kernel=kernel))
        solver = search.job.solver
        assert solver.kernel == kernel and solver.bisector._kernel == kernel
        lo, hi = np.asarray(search.lo, float), np.asarray(search.hi, float)
        search.job.run_chunk(lo[None], hi[None], hi - lo, max_boxes=64)
        assert seen[-1] == kernel
