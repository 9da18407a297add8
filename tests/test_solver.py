"""Completeness and soundness of the branch-and-prune solver (intervalcdpr.solver).

Problems with known solution sets: every known zero must lie in exactly one
reported existence box (and in exactly one uniqueness box), every solution is
certified in arb, the run is ``complete``. Singular, empty, budget-stopped and
inequality-constrained systems end with the status they must have.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from intervalcdpr.contractors import Contractor, CtcHC4
from intervalcdpr.expr import System
from intervalcdpr.rigorous import ArbSystem
from intervalcdpr.search import Buffer, SolveStatus
from intervalcdpr.solver import SPLIT_RATIO, LargestFirst, RoundRobin, Smear, SolveResult, Solver, bisect

x, y = sp.symbols("x y")


class NoContraction(Contractor):
    """Returns every box unchanged: the solver must then rely on bisection and Krawczyk alone,
    which puts many zeros on split faces and exercises inflation and merging."""

    def contract(self, lo, hi):
        return np.array(lo, dtype=float), np.array(hi, dtype=float)


def make_contractor(kind: str, S: System):
    return {"default": None, "hc4": CtcHC4(S), "none": NoContraction()}[kind]


def contains(lo, hi, p) -> bool:
    return bool(np.all((lo <= p) & (p <= hi)))


def check_complete(res: SolveResult, S: System, roots) -> None:
    """The result reports exactly the known zeros, each once, each certified."""
    roots = [np.asarray(r, dtype=float) for r in roots]
    assert res.status is SolveStatus.COMPLETE, (res.status, len(res.undecided_lo), len(res.unexplored_lo))
    assert res.complete and res.to_dict()["complete"] is True
    assert len(res.undecided_lo) == 0 and len(res.unexplored_lo) == 0
    assert len(res.solutions) == len(roots), [s.x for s in res.solutions]
    arb = ArbSystem(S.equations, S.symbols)
    for r in roots:
        in_exist = [i for i, s in enumerate(res.solutions) if contains(s.exist_lo, s.exist_hi, r)]
        in_unique = [i for i, s in enumerate(res.solutions) if contains(s.unique_lo, s.unique_hi, r)]
        assert len(in_exist) == 1, (r, in_exist)
        assert in_unique == in_exist, (r, in_unique, in_exist)   # no other zero's uniqueness box holds it
    for s in res.solutions:
        assert s.certified is True
        assert s.feasible is True
        assert np.all(s.unique_lo <= s.exist_lo) and np.all(s.exist_hi <= s.unique_hi)
        assert contains(s.exist_lo, s.exist_hi, s.x)
        assert np.max(np.abs(S.f_float(s.x))) < 1e-12
        # independent re-check of the uniqueness certificate
        assert arb.krawczyk_check(s.unique_lo, s.unique_hi).proven
    xs = np.array([s.x for s in res.solutions])
    assert np.all(np.diff(xs[:, 0]) >= 0)            # sorted (lexicographically by x)


# ----------------------------------------------------------------------------
# systems with known finite solution sets
# ----------------------------------------------------------------------------
_g = (math.sqrt(5) - 1) / 2
C = -1 + SPLIT_RATIO * 2           # the solver's first cut of [-1, 1]: -1/64, exact in binary
A = 1 - 2.0 ** -23                 # 1.2e-7 inside the domain boundary

PROBLEMS = {
    "circle-parabola": ([x**2 + y**2 - 1, y - x**2], [-2, -2], [2, 2],
                        [(-math.sqrt(_g), _g), (math.sqrt(_g), _g)]),
    "two-circles": ([(x - 1)**2 + y**2 - 4, (x + 1)**2 + y**2 - 4], [-3, -3], [3, 3],
                    [(0.0, -math.sqrt(3)), (0.0, math.sqrt(3))]),
    "cubic-parabola": ([(x - 1) * (x - 2) * (x + sp.Rational(1, 2)), y - x**2], [-3, -3], [3, 5],
                       [(-0.5, 0.25), (1, 1), (2, 4)]),
    # a zero at the centre of a symmetric domain (x = 0) and two more
    "zero-at-centre": ([x * (4 * x**2 - 1), y - x**2 - x], [-1, -1], [1, 1],
                       [(-0.5, -0.25), (0, 0), (0.5, 0.75)]),
    # zeros on the first split planes of the solver (x = C, then y = C in the left half)
    "on-split-planes": ([(x - C) * (x - sp.Rational(1, 2)), (y - C) * (y + sp.Rational(1, 2))], [-1, -1], [1, 1],
                        [(C, C), (C, -0.5), (0.5, C), (0.5, -0.5)]),
    # zeros 2^-23 from the domain boundary (one 2^-23 from a corner)
    "near-boundary": ([(x - A) * (x + sp.Rational(3, 10)), (y + A) * (y - sp.Rational(1, 5))], [-1, -1], [1, 1],
                      [(A, -A), (A, 0.2), (-0.3, -A), (-0.3, 0.2)]),
}


@pytest.mark.parametrize("contractor", ["default", "hc4", "none"])
@pytest.mark.parametrize("name", sorted(PROBLEMS))
def test_known_solution_sets_are_found_completely(name, contractor):
    eqs, lo, hi, roots = PROBLEMS[name]
    S = System(eqs, [x, y])
    res = Solver(S, contractor=make_contractor(contractor, S)).solve(lo, hi)
    check_complete(res, S, roots)


@pytest.mark.parametrize("bisector,order", [(RoundRobin(), "breadth"), (Smear(), "best"), (LargestFirst(), "best")])
def test_other_bisectors_and_buffer_orders_are_complete(bisector, order):
    for name in ("on-split-planes", "zero-at-centre"):
        eqs, lo, hi, roots = PROBLEMS[name]
        S = System(eqs, [x, y])
        res = Solver(S, contractor=CtcHC4(S), bisector=bisector, order=order, batch=7).solve(lo, hi)
        check_complete(res, S, roots)


@pytest.mark.parametrize("contractor,width", [("default", 0.001), ("hc4", 0.001), ("none", 0.02)])
@pytest.mark.parametrize("name", sorted(PROBLEMS))
def test_multisection_and_a_narrow_certify_gate_are_complete(name, contractor, width):
    """Cutting small batches into up to 8 pieces per box, and running the Krawczyk test only on
    boxes narrower than ``width`` of the domain, still find every zero once, certified."""
    eqs, lo, hi, roots = PROBLEMS[name]
    S = System(eqs, [x, y])
    res = Solver(S, contractor=make_contractor(contractor, S), multisect=64, certify_width=width).solve(lo, hi)
    check_complete(res, S, roots)


def test_multisection_cuts_the_first_levels_into_pieces():
    """The first box is cut into 16 boxes; a child of depth k is cut on to depth
    min(k + 3, log2(multisect)), whatever its batch, and deeper boxes get plain bisection; the
    bisection count says so."""
    eqs, lo, hi, _ = PROBLEMS["zero-at-centre"]
    S = System(eqs, [x, y])
    solver = Solver(S, contractor=NoContraction(), multisect=1024, max_boxes=1)
    assert solver.MAX_SPLITS == 4
    res = solver.solve(lo, hi)
    assert res.stats.boxes == 1 and res.stats.bisections == 1 + 2 + 4 + 8
    assert len(res.unexplored_lo) == 16
    assert np.isclose(np.sum(np.prod(res.unexplored_hi - res.unexplored_lo, axis=1)), 4.0)
    assert solver._split_targets(np.array([1, 5, 8, 9, 10, 11, 30])).tolist() == [4, 8, 10, 10, 10, 11, 30]
    assert Solver(S)._split_targets(np.array([1, 5])).tolist() == [1, 5]


def test_zero_on_a_split_face_is_reported_once_from_both_sides():
    # no contraction: the zero (C, C) lies on the faces of the first two cuts, so
    # several neighbouring boxes touch it; it must come out as one solution
    S = System([x - y, (x - C) * (x + 2)], [x, y])
    res = Solver(S, contractor=NoContraction(), batch=16).solve([-1, -1], [1, 1])
    check_complete(res, S, [(C, C)])
    assert res.stats.bisections > 0


def test_solutions_are_deterministic():
    eqs, lo, hi, _ = PROBLEMS["cubic-parabola"]
    S = System(eqs, [x, y])
    a = Solver(S).solve(lo, hi)
    b = Solver(S).solve(lo, hi)
    assert [s.to_dict() for s in a.solutions] == [s.to_dict() for s in b.solutions]
    assert a.stats.boxes == b.stats.boxes


# ----------------------------------------------------------------------------
# singular, empty and budget-stopped systems
# ----------------------------------------------------------------------------
def test_double_root_is_undecided_not_certified():
    S = System([(x - 1)**2, y], [x, y])
    res = Solver(S).solve([-2, -2], [2, 2])
    assert res.status is SolveStatus.UNDECIDED and not res.complete
    assert res.to_dict()["complete"] is False
    assert len(res.undecided_lo) >= 1
    root = np.array([1.0, 0.0])
    assert not any(contains(s.unique_lo, s.unique_hi, root) for s in res.solutions)
    assert not any(contains(s.exist_lo, s.exist_hi, root) for s in res.solutions)
    # the double root is not lost: it lies in an undecided box
    assert any(contains(a, b, root) for a, b in zip(res.undecided_lo, res.undecided_hi))


def test_curve_of_solutions_is_undecided_and_covered():
    S = System([x**2 + y**2 - 1, x**2 + y**2 - 1], [x, y])
    res = Solver(S, eps=0.1).solve([-1.5, -1.5], [1.5, 1.5])
    assert res.status is SolveStatus.UNDECIDED and not res.complete
    assert len(res.undecided_lo) > 10 and not res.solutions
    assert np.all(res.undecided_hi - res.undecided_lo <= 0.1)
    t = np.linspace(0, 2 * np.pi, 997)
    pts = np.stack([np.cos(t), np.sin(t)], axis=1)
    inside = np.all((res.undecided_lo[None] <= pts[:, None]) & (pts[:, None] <= res.undecided_hi[None]), axis=2)
    assert inside.any(axis=1).all()     # every point of the curve is in an undecided box


@pytest.mark.parametrize("eqs,lo,hi", [
    ([x**2 + y**2 + 1, x - y], [-2, -2], [2, 2]),
    ([x**2 + y**2 - 1, (x - 3)**2 + y**2 - 1], [-2, -2], [5, 2]),       # disjoint circles
    ([x**2 + y**2 - 1, y - x**2], [1.5, -2], [2, 2]),                    # zeros outside the domain
])
def test_empty_systems_are_proven_empty(eqs, lo, hi):
    res = Solver(System(eqs, [x, y])).solve(lo, hi)
    assert res.status is SolveStatus.COMPLETE and res.complete
    assert res.solutions == [] and len(res.undecided_lo) == 0 and len(res.unexplored_lo) == 0


def _roots_accounted(res, roots):
    """Every known zero is in a reported solution or in a box left unexplored/undecided."""
    for r in roots:
        r = np.asarray(r, float)
        assert (any(contains(s.exist_lo, s.exist_hi, r) for s in res.solutions)
                or any(contains(a, b, r) for a, b in zip(res.unexplored_lo, res.unexplored_hi))
                or any(contains(a, b, r) for a, b in zip(res.undecided_lo, res.undecided_hi))), r


def test_max_boxes_budget_stops_incomplete():
    eqs, lo, hi, roots = PROBLEMS["on-split-planes"]
    S = System(eqs, [x, y])
    res = Solver(S, contractor=NoContraction(), max_boxes=5).solve(lo, hi)
    assert res.status is SolveStatus.BUDGET and not res.complete
    assert res.reason == "budget exhausted"
    assert res.stats.boxes == 5
    assert len(res.unexplored_lo) > 0
    assert res.to_dict()["unexplored"]["count"] == len(res.unexplored_lo)
    _roots_accounted(res, roots)


def test_time_limit_budget_reports_the_domain_unexplored():
    S = System([x**2 + y**2 - 1, y - x**2], [x, y])
    res = Solver(S, time_limit=0.0).solve([-2, -2], [2, 2])
    assert res.status is SolveStatus.BUDGET and not res.complete
    assert res.stats.boxes == 0
    np.testing.assert_array_equal(res.unexplored_lo, [[-2, -2]])
    np.testing.assert_array_equal(res.unexplored_hi, [[2, 2]])


def test_iterate_yields_progress_and_returns_the_result():
    eqs, lo, hi, roots = PROBLEMS["on-split-planes"]
    S = System(eqs, [x, y])
    seen = []
    res = Solver(S, contractor=NoContraction(), batch=8).solve(lo, hi, progress=seen.append)
    check_complete(res, S, roots)
    assert len(seen) >= 2
    assert [p.boxes for p in seen] == sorted(p.boxes for p in seen)
    assert seen[-1].boxes == res.stats.boxes and seen[-1].queue == 0
    assert seen[-1].solutions == len(roots)
    assert all(0.0 <= p.volume_decided <= 1.0 for p in seen)


# ----------------------------------------------------------------------------
# inequalities
# ----------------------------------------------------------------------------
def test_inequality_keeps_only_feasible_roots():
    S = System([x**2 + y**2 - 1, y - x**2], [x, y], inequalities=[-x])          # x >= 0
    res = Solver(S).solve([-2, -2], [2, 2])
    check_complete(res, S, [(math.sqrt(_g), _g)])


def test_inequality_with_bounds_keeps_only_feasible_roots():
    eqs, lo, hi, roots = PROBLEMS["cubic-parabola"]
    S = System(eqs, [x, y], inequalities=[(y, 0.5, 2.0)])                     # 0.5 <= y <= 2
    res = Solver(S, contractor=NoContraction()).solve(lo, hi)
    check_complete(res, S, [(1, 1)])


def test_infeasible_roots_give_an_empty_complete_result():
    S = System([x**2 + y**2 - 1, y - x**2], [x, y], inequalities=[y - sp.Rational(1, 2)])
    res = Solver(S).solve([-2, -2], [2, 2])
    assert res.status is SolveStatus.COMPLETE and res.solutions == []


def test_root_on_the_inequality_boundary_is_reported_undecided():
    # g(x) = x^2 - (sqrt(5)-1)/2 is exactly 0 at both zeros: feasibility cannot be decided
    S = System([x**2 + y**2 - 1, y - x**2], [x, y], inequalities=[x**2 - (sp.sqrt(5) - 1) / 2])
    res = Solver(S).solve([-2, -2], [2, 2])
    assert res.status is SolveStatus.UNDECIDED and not res.complete
    assert len(res.solutions) == 2 and all(s.feasible is None for s in res.solutions)


# ----------------------------------------------------------------------------
# parts and regressions
# ----------------------------------------------------------------------------
def test_bisect_covers_and_cuts_off_centre():
    lo = np.array([[-1.0, 0.0], [2.0, 2.0]])
    hi = np.array([[1.0, 4.0], [3.0, 2.5]])
    (alo, ahi), (blo, bhi) = bisect(lo, hi, np.array([0, 1]))
    np.testing.assert_array_equal(ahi[:, [0, 1]].diagonal(), [C, 2.0 + 0.5 * SPLIT_RATIO])
    np.testing.assert_array_equal(alo, lo)
    np.testing.assert_array_equal(bhi, hi)
    np.testing.assert_array_equal(ahi[[0, 1], [0, 1]], blo[[0, 1], [0, 1]])
    np.testing.assert_array_equal(ahi[[0, 1], [1, 0]], hi[[0, 1], [1, 0]])


def test_buffer_orders():
    w0 = np.ones(1)
    b = Buffer(1, "depth")
    b.push(np.array([[0.0], [1.0], [2.0]]), np.array([[0.5], [3.0], [2.1]]), np.array([0, 1, 2]))
    lo, _, d = b.pop(2, w0)
    assert lo.ravel().tolist() == [1.0, 2.0] and d.tolist() == [1, 2] and len(b) == 1
    b = Buffer(1, "breadth")
    b.push(np.array([[0.0], [1.0], [2.0]]), np.array([[0.5], [3.0], [2.1]]), np.array([0, 1, 2]))
    assert b.pop(1, w0)[0].ravel().tolist() == [0.0]
    b = Buffer(1, "best")
    b.push(np.array([[0.0], [1.0], [2.0]]), np.array([[0.5], [3.0], [2.1]]), np.array([0, 1, 2]))
    assert b.pop(1, w0)[0].ravel().tolist() == [1.0]        # the widest box
    with pytest.raises(ValueError, match="buffer order"):
        Buffer(1, "random")


def test_invalid_solver_settings_are_rejected():
    S = System([x - y, x + y], [x, y])
    with pytest.raises(ValueError, match="certify_width"):
        Solver(S, certify_width=0.0)
    with pytest.raises(ValueError, match="multisect"):
        Solver(S, multisect=-1)


def test_invalid_inputs_are_rejected():
    with pytest.raises(ValueError, match="square"):
        Solver(System([x + y], [x, y]))
    S = System([x - y, x + y], [x, y])
    with pytest.raises(ValueError, match="lo > hi"):
        Solver(S).solve([1, 0], [0, 1])
    with pytest.raises(ValueError, match="2 coordinates"):
        Solver(S).solve([0, 0, 0], [1, 1, 1])


def test_one_ulp_wide_box_is_not_bisected_forever():
    # regression: around 1e9 a box one ulp (1.2e-7) wide is wider than eps = 1e-8 but
    # cannot be cut (the cut rounds onto an endpoint); it was pushed back unchanged
    # until the budget ran out, reporting hundreds of copies of one point as undecided.
    S = System([(x - 10**9)**2, y], [x, y])
    res = Solver(S, max_boxes=200).solve([10**9 - 1, -1], [10**9 + 2, 1])
    assert res.status is SolveStatus.UNDECIDED          # not BUDGET
    assert res.stats.boxes < 50
    assert 1 <= len(res.undecided_lo) <= 4
    assert not res.solutions
    root = np.array([1e9, 0.0])
    assert any(contains(a, b, root) for a, b in zip(res.undecided_lo, res.undecided_hi))
