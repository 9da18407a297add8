"""The compiled kernels (intervalcdpr.compiled) give the numpy path's floats, bit for bit: HC4 and the
interval forward evaluation of a tape (``compiled.evaluate``, against ``System.eval``; the
equilibrium contractor's A(x), b(x)), the equilibrium contractor's test that the other rows can vanish,
and the verified linear solve (``linalg.solve(kernel=compiled.solve_linear)``, which the equilibrium
contractor runs; its inclusion property is tested here too, against exact rational solves of sampled
systems).

* on batches captured from DGP searches (Berti's Example 1 and Carricato's 4-cable robot, all taut),
  as the search hands them to HC4 and to the equilibrium contractor;
* on hypothesis-generated constraint systems of the compiled operations (``+ - * neg sqr sqrt abs``,
  exact and enclosed constants, equations and ranges) and boxes with the awkward values (signed
  zeros, subnormals, huge and infinite ends, empty boxes), for several ``ratio`` and ``max_passes``;
* the scalar rounding kernels against the array ones.

Inclusion (no solution lost) is tested for both kernels by the property tests against mpmath and
exact rationals: the contractors' (``tests/test_contractors.py``, the ``*_numpy`` entries next to the
default ones) and the scalar kernels' (``tests/test_interval.py``, ``tests/test_backward.py``,
parametrized over ``kernels``). The search is checked here on Berti's Example 1 (the same boxes and
equilibria with either kernel).
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import sympy as sp
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from intervalcdpr import rounding
from intervalcdpr.contractors import CtcHC4
from intervalcdpr.errors import InputError
from intervalcdpr.expr import System
from intervalcdpr.robot import load_robot
from solvers.dgp import solve_dgp
from solvers.settings import DgpSettings
from test_linalg import frac_solve

pytest.importorskip("numba")

INF = np.inf
X = sp.symbols("x0:3")


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal as float64 bit patterns (so -0.0 differs from +0.0)."""
    return a.shape == b.shape and np.array_equal(np.ascontiguousarray(a).view(np.int64),
                                                 np.ascontiguousarray(b).view(np.int64))


def assert_same_hc4(system, lo, hi, **kw):
    numpy_hc4 = CtcHC4(system, kernel="numpy", **kw)
    compiled_hc4 = CtcHC4(system, **kw)
    assert compiled_hc4.runs == "compiled"
    nlo, nhi = numpy_hc4.contract(lo, hi)
    clo, chi = compiled_hc4.contract(lo, hi)
    bad = np.flatnonzero(np.any(nlo.view(np.int64) != clo.view(np.int64), axis=1)
                         | np.any(nhi.view(np.int64) != chi.view(np.int64), axis=1))
    assert bad.size == 0, (lo[bad[:2]], hi[bad[:2]], nlo[bad[:2]], clo[bad[:2]], nhi[bad[:2]], chi[bad[:2]])
    return nlo, nhi


# --- captured DGP batches -------------------------------------------------------------------

def captured_hc4_batches(robot, taut, max_boxes):
    """The batches HC4 receives in a DGP search (numpy kernel), with the HC4 that received them."""
    seen = []
    original = CtcHC4.contract

    def keep(self, lo, hi):
        seen.append((self, np.array(lo), np.array(hi)))
        return original(self, lo, hi)

    CtcHC4.contract = keep
    try:
        solve_dgp(robot, taut=[taut], max_boxes=max_boxes,
                  settings=dataclasses.replace(DgpSettings(), hc4_kernel="numpy"))
    finally:
        CtcHC4.contract = original
    return seen


@pytest.mark.parametrize("robot, taut, max_boxes", [("berti2012-ex1", (0, 1, 2), 8_000),
                                                     ("carricato2012-4cable", (0, 1, 2, 3), 6_000)])
def test_compiled_hc4_is_bit_identical_on_captured_dgp_batches(robot, taut, max_boxes):
    seen = captured_hc4_batches(load_robot(robot), taut, max_boxes)
    assert len(seen) >= 3 and sum(len(lo) for _, lo, _ in seen) >= 5_000
    for hc4, lo, hi in seen:
        assert hc4._kernel == "numpy"
        nlo, nhi = assert_same_hc4(hc4.system, lo, hi, ratio=hc4.ratio, max_passes=hc4.max_passes)
    # the batches were contracted and refuted, not passed through
    assert np.any(nlo > nhi) or np.any((nlo > lo) | (nhi < hi))


def captured_equilibrium_batches(robot, taut, max_boxes):
    """The batches the equilibrium contractor receives in a DGP search, with the contractor."""
    from solvers.equilibrium import CtcEquilibrium
    seen = []
    original = CtcEquilibrium.contract

    def keep(self, lo, hi):
        seen.append((self, np.array(lo), np.array(hi)))
        return original(self, lo, hi)

    CtcEquilibrium.contract = keep
    try:
        solve_dgp(robot, taut=[taut], max_boxes=max_boxes)
    finally:
        CtcEquilibrium.contract = original
    return seen


# (Carricato's all-taut set is homogeneous: no equilibrium contractor in the default settings)
@pytest.mark.parametrize("robot, taut, max_boxes, least", [("berti2012-ex1", (0, 1, 2), 8_000, 5_000),
                                                            ("berti2012-ex1", (0, 2), 6_000, 50)])
def test_compiled_evaluation_is_bit_identical_on_captured_equilibrium_batches(robot, taut, max_boxes, least):
    from intervalcdpr.compiled import evaluate
    seen = captured_equilibrium_batches(load_robot(robot), taut, max_boxes)
    assert len(seen) >= 3 and sum(len(lo) for _, lo, _ in seen) >= least
    ctc = seen[0][0]
    assert ctc._kernel == "compiled" and ctc._compiled_tape() is not None
    for ctc, lo, hi in seen:
        nlo, nhi = ctc.evaluator.eval(lo, hi)
        clo, chi = evaluate(ctc._compiled_tape(), lo, hi)
        assert same_bits(nlo, clo) and same_bits(nhi, chi)
        # and the contractor's result (what the search sees) with either evaluation
        ctc._kernel = "numpy"
        a = ctc.contract(lo, hi)
        ctc._kernel = "compiled"
        b = ctc.contract(lo, hi)
        assert same_bits(a[0], b[0]) and same_bits(a[1], b[1])


def test_berti_search_is_the_same_with_either_kernel():
    """Berti's Example 1, all taut (the DGP configuration), its first 25 000 boxes: the same boxes and
    the same equilibria (bit for bit) with the compiled kernels (the default: HC4 and the equilibrium
    contractor's evaluation) as with numpy. (The whole
    search, 79 876 boxes and 6 equilibria with either kernel, is benchmarks/bench_dgp.py's.)"""
    robot = load_robot("berti2012-ex1")
    assert DgpSettings().hc4_kernel == "compiled"
    got = solve_dgp(robot, taut=[(0, 1, 2)], max_boxes=25_000)
    ref = solve_dgp(robot, taut=[(0, 1, 2)], max_boxes=25_000,
                    settings=dataclasses.replace(DgpSettings(), hc4_kernel="numpy"))
    assert got.stats["boxes"] == ref.stats["boxes"] and got.complete == ref.complete
    assert len(got.equilibria) == len(ref.equilibria) >= 1
    for a, b in zip(got.equilibria, ref.equilibria):
        assert same_bits(a.exist_lo, b.exist_lo) and same_bits(a.exist_hi, b.exist_hi) and a.certified and b.certified


# --- generated systems and boxes ----------------------------------------------------------------

_CONSTANTS = [sp.Integer(0), sp.Integer(1), sp.Integer(-2), sp.Rational(1, 3), sp.Rational(-7, 10), sp.sqrt(2),
              sp.Float(1e-300), sp.Integer(10) ** 200]


def _expressions():
    leaves = st.one_of(st.sampled_from(X), st.sampled_from(_CONSTANTS))

    # unevaluated, so that sympy does not turn (x**2)**2 into a power the kernel does not compile,
    # and x*x stays a product of a node with itself
    def grow(sub):
        return st.one_of(
            st.tuples(sub, sub).map(lambda t: sp.Add(t[0], t[1], evaluate=False)),
            st.tuples(sub, sub).map(lambda t: sp.Add(t[0], sp.Mul(-1, t[1], evaluate=False), evaluate=False)),
            st.tuples(sub, sub).map(lambda t: sp.Mul(t[0], t[1], evaluate=False)),
            sub.map(lambda e: sp.Mul(-1, e, evaluate=False)),
            sub.map(lambda e: sp.Pow(e, 2, evaluate=False)),
            sub.map(lambda e: sp.Pow(e, sp.Rational(1, 2), evaluate=False)),
            sub.map(lambda e: sp.Abs(e, evaluate=False)),
            sub.map(lambda e: sp.Mul(e, e, evaluate=False)),
        )

    return st.recursive(leaves, grow, max_leaves=8)


_VALUES = st.one_of(st.floats(-4, 4), st.sampled_from([0.0, -0.0, 1.0, -1.0, 2.0 ** -1074, -2.0 ** -1074,
                                                        2.0 ** -1022, 1e-300, 1e300, -1e300, 1.7e308, INF, -INF]),
                    st.floats(allow_nan=False))


@st.composite
def _boxes(draw, d):
    rows = []
    for _ in range(draw(st.integers(1, 6))):
        if draw(st.integers(0, 9)) == 0:
            rows.append((np.full(d, INF), np.full(d, -INF)))
            continue
        a = np.array([draw(_VALUES) for _ in range(d)])
        b = np.array([draw(_VALUES) for _ in range(d)])
        rows.append((np.minimum(a, b), np.maximum(a, b)))
    return np.array([r[0] for r in rows]), np.array([r[1] for r in rows])


@st.composite
def _problems(draw):
    eqs = draw(st.lists(_expressions(), min_size=1, max_size=3))
    ineqs = draw(st.lists(st.tuples(_expressions(), st.sampled_from([(-INF, 0.0), (0.25, 1.0), (-1.0, 3.0)])),
                          max_size=2))
    exprs = [e for e in eqs + [g for g, _ in ineqs]]
    if not any(e.free_symbols for e in exprs):
        eqs = eqs + [X[0] * X[1] - X[2]]
    try:
        system = System(eqs, list(X), inequalities=[(g, lo, hi) for g, (lo, hi) in ineqs])
    except ValueError:          # a constant sympy cannot enclose (e.g. sqrt of a negative one)
        assume(False)
    assume(CtcHC4(system).runs == "compiled")
    return system, draw(_boxes(3))


@settings(max_examples=60, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(problem=_problems(), ratio=st.sampled_from([0.0, 0.1, 0.5]), max_passes=st.sampled_from([1, 2, 30]))
def test_compiled_hc4_is_bit_identical_on_generated_systems(problem, ratio, max_passes):
    system, (lo, hi) = problem
    assert_same_hc4(system, lo, hi, ratio=ratio, max_passes=max_passes)


@settings(max_examples=60, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(problem=_problems(), subset=st.sampled_from([None, [0], [-1, 0]]))
def test_compiled_evaluation_is_bit_identical_on_generated_systems(problem, subset):
    from intervalcdpr.compiled import encode_tape, evaluate
    system, (lo, hi) = problem
    which = None if subset is None else [i % len(system.constraints) for i in subset]
    nlo, nhi = system.eval(lo, hi, which)
    enc = encode_tape(system.tape, system.f_nodes if which is None else system.f_nodes[which])
    assert enc is not None
    with np.errstate(all="ignore"):
        clo, chi = evaluate(enc, lo, hi)
    assert same_bits(nlo, clo) and same_bits(nhi, chi), (lo, hi, nlo, clo, nhi, chi)


@st.composite
def _interval_arrays(draw, shape):
    a = np.array([draw(_VALUES) for _ in range(int(np.prod(shape)))]).reshape(shape)
    b = np.array([draw(_VALUES) for _ in range(int(np.prod(shape)))]).reshape(shape)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    if draw(st.booleans()):             # an empty interval somewhere
        lo.flat[0], hi.flat[0] = INF, -INF
    return lo, hi


@settings(max_examples=100, deadline=None, database=None)
@given(data=st.data(), n=st.integers(1, 4), k=st.integers(1, 3))
def test_compiled_rows_can_vanish_is_the_numpy_answer(data, n, k):
    """The equilibrium contractor's test that the rows left out can vanish: the compiled kernel
    and the numpy path give the same answer on every box (infinite, huge, zero, empty bounds)."""
    from solvers.equilibrium import CtcEquilibrium
    from intervalcdpr.compiled import rows_can_vanish
    Alo, Ahi = data.draw(_interval_arrays((n, 6, k)))
    blo, bhi = data.draw(_interval_arrays((n, 6)))
    tlo, thi = data.draw(_interval_arrays((n, k)))
    rows = np.array([data.draw(st.permutations(range(6)))[: 6 - k] for _ in range(n)], dtype=np.int64)
    numpy_path = CtcEquilibrium.__new__(CtcEquilibrium)
    numpy_path._kernel = "numpy"
    with np.errstate(all="ignore"):
        want = numpy_path._rows_can_vanish(Alo, Ahi, blo, bhi, rows, tlo, thi)
    assert np.array_equal(rows_can_vanish(Alo, Ahi, blo, bhi, rows, tlo, thi), want)


def test_compiled_hc4_on_a_subset_of_constraints_and_a_batch_of_one():
    x, y, z = X
    S = System([x ** 2 + y ** 2 - 1, x - y, z - x * y], list(X))
    lo, hi = np.array([[-2.0, -2.0, -3.0], [0.5, 0.5, 0.0]]), np.array([[2.0, 2.0, 3.0], [0.9, 0.9, 0.1]])
    for cons in ([0], [1, 2], [2, 0]):
        assert_same_hc4(S, lo, hi, constraints=cons)
        assert_same_hc4(S, lo[1:], hi[1:], constraints=cons)
    nlo, nhi = CtcHC4(S).contract(lo, hi)
    assert np.all(nlo[1] == INF) and np.all(nhi[1] == -INF)     # z = x y >= 0.25 misses [0, 0.1]


def test_systems_with_other_operations_run_the_numpy_kernel():
    from intervalcdpr.compiled import encode_tape
    x, y = X[:2]
    for eqs in ([x / y - 1, x - 2], [sp.sin(x) - y, x + y], [x ** 3 - y, y - 1], [sp.Max(x, y) - 1, x - y]):
        S = System(eqs, [x, y])
        hc4 = CtcHC4(S)
        assert hc4.runs == "numpy"
        lo, hi = np.array([[0.5, 0.5]]), np.array([[3.0, 3.0]])
        r = hc4.contract(lo, hi)
        n = CtcHC4(S, kernel="numpy").contract(lo, hi)
        assert same_bits(r[0], n[0]) and same_bits(r[1], n[1])
        assert encode_tape(S.tape, S.f_nodes) is None
    assert CtcHC4(System([x - y], [x, y]), kernel="numpy").runs == "numpy"


def test_the_kernel_setting_is_validated():
    S = System([X[0] - 1], [X[0]])
    with pytest.raises(InputError, match="CtcHC4.kernel"):
        CtcHC4(S, kernel="fast")
    with pytest.raises(InputError, match="DgpSettings.hc4_kernel"):
        dataclasses.replace(DgpSettings(), hc4_kernel="numba")


# --- the scalar rounding kernels --------------------------------------------------------------

@settings(max_examples=300, deadline=None, database=None)
@given(x=st.one_of(st.floats(), st.sampled_from([0.0, -0.0, INF, -INF, 2.0 ** -1074, 1.7976931348623157e308])),
       y=st.one_of(st.floats(), st.sampled_from([0.0, -0.0, INF, -INF])), k=st.sampled_from([1, 4]))
def test_scalar_rounding_kernels_equal_the_array_kernels(x, y, k):
    a, b = np.array([x]), np.array([y])
    with np.errstate(all="ignore"):
        assert same_bits(np.array([rounding.step_down_scalar(x, k)]), rounding.step_down(a, k))
        assert same_bits(np.array([rounding.step_up_scalar(x, k)]), rounding.step_up(a, k))
    assert same_bits(np.array([rounding.min_scalar(x, y)]), np.minimum(a, b)) or (np.isnan(x) or np.isnan(y))
    assert same_bits(np.array([rounding.max_scalar(x, y)]), np.maximum(a, b)) or (np.isnan(x) or np.isnan(y))
    assert np.isnan(rounding.min_scalar(x, y)) == bool(np.isnan(np.minimum(a, b))[0])


# --- the verified linear solve (linalg.solve, kernel=compiled.solve_linear) ---------------------

def assert_same_solve(alo, ahi, blo, bhi, **kw):
    from intervalcdpr.compiled import solve_linear
    from intervalcdpr.linalg import solve
    with np.errstate(all="ignore"):
        want = solve(alo, ahi, blo, bhi, **kw)
        got = solve(alo, ahi, blo, bhi, kernel=solve_linear, **kw)
    assert np.array_equal(want[2], got[2]), (want[2], got[2])
    bad = np.flatnonzero(np.any(want[0].view(np.int64) != got[0].view(np.int64), axis=-1)
                         | np.any(want[1].view(np.int64) != got[1].view(np.int64), axis=-1))
    assert bad.size == 0, (alo[bad[:1]], ahi[bad[:1]], blo[bad[:1]], bhi[bad[:1]], want[0][bad[:1]], got[0][bad[:1]],
                           want[1][bad[:1]], got[1][bad[:1]])
    return want


def captured_solve_inputs(robot, taut, max_boxes):
    """The interval systems the equilibrium contractor hands its verified solve in a DGP search."""
    import solvers.equilibrium as eq
    seen = []
    original = eq.solve

    def keep(alo, ahi, blo, bhi, **kw):
        seen.append((tuple(np.array(x) for x in (alo, ahi, blo, bhi)), kw.get("kernel")))
        return original(alo, ahi, blo, bhi, **kw)

    eq.solve = keep
    try:
        solve_dgp(robot, taut=[taut], max_boxes=max_boxes)
    finally:
        eq.solve = original
    return seen


@pytest.mark.parametrize("robot, taut, max_boxes, least", [("berti2012-ex1", (0, 1, 2), 8_000, 5_000),
                                                            ("berti2012-ex1", (0, 2), 6_000, 5)])
def test_compiled_solve_is_bit_identical_on_captured_equilibrium_batches(robot, taut, max_boxes, least):
    from intervalcdpr.compiled import solve_linear
    seen = captured_solve_inputs(load_robot(robot), taut, max_boxes)
    assert len(seen) >= 3 and sum(len(s[0][0]) for s in seen) >= least
    assert all(kernel is solve_linear for _, kernel in seen)     # the contractor runs the compiled solve
    proven = refused = 0
    for (alo, ahi, blo, bhi), _ in seen:
        _, _, ok = assert_same_solve(alo, ahi, blo, bhi)
        proven += int(ok.sum())
        refused += int((~ok).sum())
    assert proven > 0 and (refused > 0 or len(taut) == 2)      # both outcomes were compared


def _awkward_systems(draw, nb, n):
    """Entries anywhere among the awkward values (zeros of both signs, subnormals, huge, infinite),
    some empty."""
    alo, ahi = draw(_interval_arrays((nb, n, n)))
    blo, bhi = draw(_interval_arrays((nb, n)))
    return alo, ahi, blo, bhi


def _conditioned_systems(draw, nb, n, singular):
    """Systems around a point matrix (diagonally dominant, or singular: rank one), radii from 0 to
    wide, so that the proof succeeds, fails in the iteration, or fails at once."""
    seed = draw(st.integers(0, 2 ** 32 - 1))
    rng = np.random.default_rng(seed)
    if singular:
        m = rng.normal(size=(nb, n, 1)) * rng.normal(size=(nb, 1, n))
    else:
        m = rng.normal(size=(nb, n, n)) + 2.0 * n * np.eye(n) * rng.choice([-1.0, 1.0], size=(nb, 1, 1))
    scale = 10.0 ** draw(st.sampled_from([-300, -5, 0, 5, 300]))
    rad = draw(st.sampled_from([0.0, 2.0 ** -52, 1e-8, 1e-3, 0.3, 10.0]))
    b = rng.normal(size=(nb, n)) * draw(st.sampled_from([0.0, 1.0, 1e-310, 1e300]))
    ra = rad * rng.random((nb, n, n)) * scale
    rb = rad * rng.random((nb, n))
    m = m * scale
    return m - ra, m + ra, b - rb, b + rb


@st.composite
def _linear_systems(draw):
    nb, n = draw(st.integers(1, 5)), draw(st.integers(1, 4))
    kind = draw(st.sampled_from(["awkward", "conditioned", "singular"]))
    if kind == "awkward":
        return _awkward_systems(draw, nb, n)
    with np.errstate(all="ignore"):
        return _conditioned_systems(draw, nb, n, kind == "singular")


@settings(max_examples=150, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(system=_linear_systems(), max_iter=st.sampled_from([1, 2, 20]))
def test_compiled_solve_is_bit_identical_on_generated_systems(system, max_iter):
    assert_same_solve(*system, max_iter=max_iter)


def test_compiled_solve_edge_cases():
    from intervalcdpr.linalg import solve
    one, e = np.ones((1, 1)), np.eye(2)
    cases = [
        (e, e, np.array([1.0, -0.0]), np.array([1.0, 0.0])),                       # signed zeros
        (e, e, np.array([-0.0, -0.0]), np.array([2.0 ** -1074, 0.0])),             # mid of [-0, tiny] is -0
        (np.array([[1.0, 1.0], [1.0, 0.5]]), np.array([[1.0, 1.0], [1.0, 1.5]]),   # holds a singular matrix
         np.ones(2), np.ones(2)),
        (np.array([[1.0, 1.0], [1.0, 1.0]]),) * 2 + (np.ones(2), np.ones(2)),       # singular point matrix
        (np.zeros((2, 2)), np.zeros((2, 2)), np.ones(2), np.ones(2)),
        (e, e, np.array([1.0, -INF]), np.array([1.0, 1.0])),                        # an infinite end
        (np.array([[1.0, -INF], [0.0, 1.0]]), np.array([[1.0, INF], [0.0, 1.0]]), np.ones(2), np.ones(2)),
        (e, e, np.array([1.0, INF]), np.array([1.0, -INF])),                        # an empty entry
        (one, one, np.array([-1e308]), np.array([1e308])),                           # overflow of x~ + Z
        (one * 2.0 ** -1074, one * 2.0 ** -1074, np.array([2.0 ** -1074]), np.array([2.0 ** -1074])),
        (one * 1e-300, one * 1e-300, np.array([1e300]), np.array([1e300])),
    ]
    for alo, ahi, blo, bhi in cases:
        assert_same_solve(alo, ahi, blo, bhi)
        assert_same_solve(alo[None], ahi[None], blo[None], bhi[None])
    # broadcasting: one matrix, a batch of right-hand sides
    A = np.array([[4.0, 1.0], [1.0, 3.0]])
    b = np.array([[1.0, 2.0], [0.0, -0.0], [1e300, -1e300]])
    xlo, xhi, ok = assert_same_solve(A - 0.01, A + 0.01, b, b)
    assert xlo.shape == (3, 2) and ok.all()
    assert assert_same_solve(A, A, b[0], b[0])[0].shape == (2,)


@settings(max_examples=60, deadline=None, database=None)
@given(n=st.integers(1, 4), log_rad=st.integers(-12, -1), seed=st.integers(0, 2 ** 32 - 1))
def test_compiled_solve_encloses_the_solutions_of_sampled_systems(n, log_rad, seed):
    """Where the compiled solve says ok, the exact rational solution of every sampled A ∈ [A],
    b ∈ [b] (corners and random points) lies in [xlo, xhi]; where not, the entire line."""
    from fractions import Fraction
    from intervalcdpr.compiled import solve_linear
    from intervalcdpr.linalg import solve
    rng = np.random.default_rng(seed)
    nb = 4
    dominant = rng.random(nb) < 0.5
    a = rng.normal(size=(nb, n, n)) + np.where(dominant[:, None, None], 2.0 * n * np.eye(n), 0.0)
    b = rng.normal(size=(nb, n))
    r = 10.0 ** log_rad
    alo, ahi = a - r * rng.random(a.shape), a + r * rng.random(a.shape)
    blo, bhi = b - r * rng.random(b.shape), b + r * rng.random(b.shape)
    xlo, xhi, ok = solve(alo, ahi, blo, bhi, kernel=solve_linear)
    if log_rad <= -6:
        assert ok[dominant].all()               # well-conditioned thin systems are proven
    for s in range(nb):
        if not ok[s]:
            assert (xlo[s] == -INF).all() and (xhi[s] == INF).all()
            continue
        assert np.isfinite(xlo[s]).all() and np.isfinite(xhi[s]).all()
        for t in range(6):
            pick = rng.random((n, n)) if t >= 2 else np.full((n, n), float(t))
            pb = rng.random(n) if t >= 2 else np.full(n, float(1 - t))
            A = alo[s] + pick * (ahi[s] - alo[s])
            A = np.minimum(np.maximum(A, alo[s]), ahi[s])
            B = np.minimum(np.maximum(blo[s] + pb * (bhi[s] - blo[s]), blo[s]), bhi[s])
            x = frac_solve(A, B)
            assert x is not None                   # ok proves every A in [A] regular
            assert all(Fraction(xlo[s, i]) <= x[i] <= Fraction(xhi[s, i]) for i in range(n)), (s, t)


def test_the_solve_kernel_is_validated():
    from intervalcdpr.linalg import solve
    with pytest.raises(InputError, match="solve.kernel"):
        solve(np.eye(2), np.eye(2), np.ones(2), np.ones(2), kernel="compiled")


# --- the quadratic Krawczyk step (CtcQuadraticKrawczyk, kernel="compiled") ----------------------

def assert_same_quadratic_step(ctc, lo, hi):
    from intervalcdpr.compiled import quadratic_krawczyk_step
    with np.errstate(all="ignore"):
        want = ctc._step(lo, hi)
        got = quadratic_krawczyk_step(ctc._compiled(), lo, hi)
    for a, b in zip(want, got):
        bad = np.flatnonzero(np.any(a.view(np.int64) != b.view(np.int64), axis=1))
        assert bad.size == 0, (lo[bad[:1]], hi[bad[:1]], a[bad[:1]], b[bad[:1]])
    return want


def captured_quadratic_batches(robot, taut, max_boxes, **kw):
    """The batches the quadratic Krawczyk step receives in a DGP search, with the contractor."""
    from intervalcdpr.contractors import CtcQuadraticKrawczyk
    seen = []
    original = CtcQuadraticKrawczyk.contract

    def keep(self, lo, hi):
        seen.append((self, np.array(lo), np.array(hi)))
        return original(self, lo, hi)

    CtcQuadraticKrawczyk.contract = keep
    try:
        solve_dgp(robot, taut=[taut], max_boxes=max_boxes, **kw)
    finally:
        CtcQuadraticKrawczyk.contract = original
    return seen


@pytest.mark.parametrize("robot, taut, max_boxes, kw", [("berti2012-ex1", (0, 1, 2), 8_000, {}),
                                                         ("carricato2012-4cable", (0, 1, 2, 3), 6_000,
                                                          {"sign_free": True})])
def test_compiled_quadratic_step_is_bit_identical_on_captured_dgp_batches(robot, taut, max_boxes, kw):
    seen = captured_quadratic_batches(load_robot(robot), taut, max_boxes, **kw)
    assert len(seen) >= 3 and sum(len(lo) for _, lo, _ in seen) >= 3_000
    assert seen[0][0]._kernel == "compiled" and seen[0][0]._compiled() is not None
    changed = 0
    for ctc, lo, hi in seen:
        nlo, nhi = assert_same_quadratic_step(ctc, lo, hi)
        changed += int(np.sum(np.any((nlo != lo) | (nhi != hi), axis=1)))
        # and the contractor (the gate, the slices, the empty boxes) with either kernel
        ctc._kernel, ctc._encoded = "numpy", None
        a = ctc.contract(lo, hi)
        ctc._kernel, ctc._encoded = "compiled", None
        b = ctc.contract(lo, hi)
        assert same_bits(a[0], b[0]) and same_bits(a[1], b[1])
    assert changed > 0                          # the step contracted boxes, not only passed them


_QUADRATIC_COEFFICIENTS = [sp.Integer(1), sp.Integer(-2), sp.Rational(1, 3), sp.sqrt(2), sp.Float(0.1),
                           sp.Integer(10) ** 20, sp.Rational(1, 10 ** 30)]


@st.composite
def _quadratic_problems(draw):
    """A square system of 3 equations of degree <= 2 in X (coefficients exact floats, rationals or
    irrational, so every combination of exact and enclosed constants), and boxes with the awkward
    values (signed zeros, subnormals, huge and infinite ends, empty boxes)."""
    monomials = [X[0] ** 2, X[1] ** 2, X[2] ** 2, X[0] * X[1], X[0] * X[2], X[1] * X[2], X[0], X[1], X[2],
                 sp.Integer(1)]
    exact = draw(st.booleans())
    coefs = [sp.Integer(1), sp.Integer(-2), sp.Integer(3)] if exact else _QUADRATIC_COEFFICIENTS
    eqs = []
    for e in range(3):
        terms = draw(st.lists(st.tuples(st.sampled_from(monomials), st.sampled_from(coefs)), min_size=1, max_size=6))
        eqs.append(sum((c * m for m, c in terms), sp.Integer(0)) + X[e])     # every unknown appears
    system = System(eqs, list(X))
    return system, draw(_boxes(3))


@settings(max_examples=60, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(problem=_quadratic_problems(), narrow=st.booleans())
def test_compiled_quadratic_step_is_bit_identical_on_generated_systems(problem, narrow):
    from intervalcdpr.contractors import CtcQuadraticKrawczyk
    system, (lo, hi) = problem
    if narrow:                                  # boxes near a point, where the step contracts
        with np.errstate(all="ignore"):
            m = np.where(np.isfinite(lo), lo, 0.0)
            lo, hi = np.where(lo <= hi, m - 1e-3, lo), np.where(lo <= hi, m + 1e-3, hi)
    ctc = CtcQuadraticKrawczyk(system)
    assert ctc._compiled() is not None
    assert_same_quadratic_step(ctc, lo, hi)
    with np.errstate(all="ignore"):
        a = CtcQuadraticKrawczyk(system, kernel="numpy").contract(lo, hi)
        b = ctc.contract(lo, hi)
    assert same_bits(a[0], b[0]) and same_bits(a[1], b[1])


def test_the_quadratic_step_kernel_is_validated():
    from intervalcdpr.contractors import CtcQuadraticKrawczyk
    with pytest.raises(InputError, match="CtcQuadraticKrawczyk.kernel"):
        CtcQuadraticKrawczyk(System([X[0] ** 2 - 1], [X[0]]), kernel="numba")


def _numpy_quadratic_stages(ctc, xlo, xhi):
    """The intermediate arrays of the numpy step (CtcQuadraticKrawczyk._step, line by line)."""
    from intervalcdpr import interval as ia
    from intervalcdpr.linalg import enclose_midrad, inv_or_nan, matmul_midrad, matmul_mr, midrad
    from intervalcdpr.rounding import TINY, higham_gamma, up_nonneg
    n = ctc.system.nvars
    Q = ctc.form
    c = ia.mid(xlo, xhi)
    ok = np.all(np.isfinite(c), axis=1)
    c = np.where(ok[:, None], c, 0.0)
    jm, jr = Q.jacobian_mr(c)
    ok &= np.all(np.isfinite(jm) & np.isfinite(jr), axis=(1, 2))
    jm = np.where(ok[:, None, None], jm, np.eye(n))
    Y = inv_or_nan(jm)
    ok &= np.all(np.isfinite(Y), axis=(1, 2))
    Y = np.where(ok[:, None, None], Y, 0.0)
    dlo, dhi = ia.sub(xlo, xhi, c, c)
    mlo, mhi = ia.add(*Q.monomials(c, c), *Q.monomials(dlo, dhi))
    mm, mr = midrad(mlo, mhi)
    qlo, qhi = matmul_midrad(mlo, mhi, *Q.coef_pair)
    llo, lhi = enclose_midrad(*matmul_mr(c, None, *Q.lin_t))
    rlo, rhi = ia.add(*ia.add(llo, lhi, *Q.const), qlo, qhi)
    rm, rr = midrad(rlo, rhi)
    g = higham_gamma(n)
    p, R = matmul_mr(Y, None, jm, jr)
    em = np.eye(n) - p
    er = up_nonneg(R + np.abs(em) * 2.0 ** -52)
    dm, dr = midrad(dlo, dhi)
    return {"qk_centre_kernel": {"c": c, "dlo": dlo, "dhi": dhi, "mm": mm, "mr": mr},
            "qk_residual_kernel": {"jm": jm, "jr": jr, "rm": rm, "wr": rr + (g * np.abs(rm) + TINY)},
            "qk_preconditioner_kernel": {"Y": Y, "ok": ok},
            "qk_residual_matrix_kernel": {"em": em, "er": er, "dm": dm, "dr": dr}}


#: where each kernel of the compiled step writes the arrays compared (positions in its arguments)
_STAGE_OUTPUTS = {"qk_centre_kernel": {"c": 5, "dlo": 8, "dhi": 9, "mm": 10, "mr": 12},
                  "qk_residual_kernel": {"jm": 23, "jr": 24, "rm": 26, "wr": 27},
                  "qk_preconditioner_kernel": {"Y": 0, "ok": 1},
                  "qk_residual_matrix_kernel": {"em": 6, "er": 7, "dm": 9, "dr": 10}}


def assert_same_quadratic_stages(ctc, lo, hi, monkeypatch):
    """Each stage of the compiled step (the centre and monomials, J(c) and the residual, the
    preconditioner, I - Y J(c)) gives the numpy step's floats, not only the result: a change of a
    rounding-error term can hide below the result's last bit on a batch."""
    import intervalcdpr.compiled as compiled
    got = {}
    for name in _STAGE_OUTPUTS:
        kernel = getattr(compiled, name)

        def run(*args, kernel=kernel, name=name):
            kernel(*args)
            got[name] = {k: np.array(args[i]) for k, i in _STAGE_OUTPUTS[name].items()}
        monkeypatch.setattr(compiled, name, run)
    with np.errstate(all="ignore"):
        compiled.quadratic_krawczyk_step(ctc._compiled(), lo, hi)
        want = _numpy_quadratic_stages(ctc, lo, hi)
    ok = want["qk_preconditioner_kernel"]["ok"]
    for name, arrays in want.items():
        for key, a in arrays.items():
            b = got[name][key]
            if key in ("rm", "wr", "em", "er", "dm", "dr"):     # the stages after the preconditioner
                a, b = a[ok], b[ok]                             # count where the step is taken
            if a.dtype == np.float64:       # a NaN's sign bit differs between numpy's loops and scalar
                a = np.where(np.isnan(a), np.nan, a)            # code; nothing reads it (a NaN stage
                b = np.where(np.isnan(b), np.nan, b)            # leaves the box unchanged)
            assert a.shape == b.shape and np.array_equal(np.ascontiguousarray(a).view(np.uint8),
                                                         np.ascontiguousarray(b).view(np.uint8)), (name, key)
    monkeypatch.undo()


def test_compiled_quadratic_stages_are_bit_identical_on_captured_batches(monkeypatch):
    seen = captured_quadratic_batches(load_robot("berti2012-ex1"), (0, 1, 2), 4_000)
    assert len(seen) >= 3
    for ctc, lo, hi in seen[:: max(1, len(seen) // 6)]:
        live = np.flatnonzero(np.all(lo <= hi, axis=1))
        assert_same_quadratic_stages(ctc, lo[live], hi[live], monkeypatch)


@settings(max_examples=40, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                 HealthCheck.function_scoped_fixture])
@given(problem=_quadratic_problems())
def test_compiled_quadratic_stages_are_bit_identical_on_generated_systems(problem, monkeypatch):
    from intervalcdpr.contractors import CtcQuadraticKrawczyk
    system, (lo, hi) = problem
    assert_same_quadratic_stages(CtcQuadraticKrawczyk(system), lo, hi, monkeypatch)
