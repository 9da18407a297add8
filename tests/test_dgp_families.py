"""Families certified, and the slack boundaries of pair and triple sets (issue 17 §1–2).

The test robots are Berti's Example 1 with other lengths, chosen so that the families of cable 1
end on cable 2's sphere ((7.5, 12.5, 30): B_1 = (0, 0, 7.5) is at 12.5 from A_2, and B_2 turns
on a circle of radius about 1 around it), and with the load point moved to the platform anchor of
cable 1 (a three-parameter family). Independent checks: the family is closed form (a float scan
of the rotation angle), and the pair set {1, 2} is a planar four-bar (scanned in floats).
"""
import dataclasses
import math

import numpy as np
import pytest
import sympy

from intervalcdpr.robot import load_robot
from solvers.dgp import single_cable_family, solve_dgp
from solvers.families import NEUTRAL, family_stability

LENGTHS = ["7.5", "12.5", "30"]


def _robot():
    return load_robot("berti2012-ex1").with_lengths(LENGTHS)


def _rot(axis, t):
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(t) * K + (1 - math.cos(t)) * K @ K


def _slack_margins(r, fam, theta):
    """|B_k(θ) − A_k| − ρ_k for every cable, from the family's reported chart (floats)."""
    p = fam["parameter"]
    R = _rot(np.array(p["axis"]), theta) @ np.array(p["R0"])
    P, A = r.platform_points(), r.base_points()
    B = np.array(p["point"]) + (R @ (P - P[0]).T).T
    return np.linalg.norm(B - A, axis=1) - np.array([float(v) for v in r.lengths()])


@pytest.fixture(scope="module")
def families():
    r = _robot()
    fam, und = single_cable_family(r, r.lengths(), 0, (0, 2))
    return r, fam, und


def test_one_parameter_families_have_certified_arcs(families):
    """Was: a float R0, 720 float pieces, boundary pieces left undecided, ``certified=True`` and
    ``stable = (branch == "hanging")`` without a proof. Now: arcs whose end points are certified
    (cable 2 exactly at its length there), checked against a float scan of the closed form."""
    r, fam, und = families
    assert und == [] and len(fam) == 2
    for e in fam:
        f = e.family
        assert e.certified and f["dim"] == 1 and len(f["arcs"]) == 1
        arc = f["arcs"][0]
        for end in (arc["start"], arc["end"]):
            lo, hi = end["theta"]
            assert end["cable"] == 2 and 0 <= hi - lo <= 4e-15 * max(1, abs(lo))
            assert abs(_slack_margins(r, f, lo)[1]) < 1e-12           # cable 2 at its length
        a, b = arc["start"]["theta"][1], arc["end"]["theta"][0]
        for t in np.linspace(0, 2 * math.pi, 20001):
            # an angle of the circle, inside the arc (mod 2π) or not
            inside = any(a < t + 2 * math.pi * n < b for n in (-1, 0, 1))
            near_end = min(abs((t - x + math.pi) % (2 * math.pi) - math.pi) for x in (a, b)) < 1e-9
            if near_end:
                continue
            m = _slack_margins(r, f, t)
            assert abs(m[0]) < 1e-12                                    # cable 1 taut along the family
            assert inside == bool(np.all(m[1:] < 0)), (e.family["branch"], t, m)


def test_family_stability_is_proven(families):
    """Hanging: the reduced Hessian is positive semidefinite, zero along the family ("neutral",
    certified inertia); balanced: a negative eigenvalue is proven."""
    _, fam, _ = families
    verdicts = {e.family["branch"]: e.stable for e in fam}
    assert verdicts == {"hanging": NEUTRAL, "balanced": False}
    assert all("certified inertia" in e.stability_note for e in fam)


def test_family_stability_of_the_tangent_is_exactly_neutral():
    """H t = 0 along the family's tangent t = (0, f) (so 'neutral' is the right word); the verdict
    of a family whose restricted Hessian is indefinite is False."""
    f = sympy.Matrix([0, 0, 1])
    s, mu = sympy.Rational(15, 2) * f, sympy.Rational(2, 15)
    t = sympy.Matrix([0, 0, 0, 0, 0, 1])
    for lam, expected in ((1, NEUTRAL), (-1, False)):
        stable, note, inertia = family_stability([(s, -lam * f, mu)], [t])
        assert stable == expected, note
    # the Hessian of the family times its tangent vanishes exactly
    from solvers.families import _skew  # noqa: PLC2701 - the same H as family_stability

    r = -f
    J = sympy.Matrix.hstack(sympy.eye(3), -_skew(r))
    S = sympy.zeros(6, 6)
    S[3:, 3:] = (s * r.T + r * s.T) / 2 - s.dot(r) * sympy.eye(3)
    assert sympy.simplify(mu * (J.T * J + S) * t) == sympy.zeros(6, 1)


def test_load_point_at_a_platform_anchor_gives_the_three_parameter_family():
    """Was: with G at B_1, only rotations about the load axis were explored: "0 equilibria;
    complete: true" for --taut 1 although every rotation with the other cables slack is an
    equilibrium. Now: a 3-parameter family, its admissible rotations paved in quaternion charts."""
    r = dataclasses.replace(_robot(), point=(sympy.Integer(0),) * 3)
    res = solve_dgp(r, taut=[(0,)])
    assert res.complete and res.undecided_boxes == []
    assert len(res.equilibria) == 1
    e = res.equilibria[0]
    assert e.certified and e.stable == NEUTRAL and e.family["dim"] == 3
    pav = e.family["paving"]
    assert pav["counts"]["inner"] > 0 and pav["counts"]["outer"] > 0
    A, P = r.base_points(), r.platform_points()
    L = np.array([float(v) for v in r.lengths()])
    B1 = np.array(e.family["parameter"]["point"])
    rng = np.random.default_rng(1)
    for ch in pav["charts"]:
        for kind, want in (("inner", True), ):
            lo, hi = (np.array(v) for v in ch[kind])
            for j in rng.choice(len(lo), size=min(30, len(lo)), replace=False) if len(lo) else []:
                x = rng.uniform(lo[j], hi[j])
                q = np.insert(x, ch["chart"], 1.0)
                q /= np.linalg.norm(q)
                w, a, b, c = q
                R = np.array([[w * w + a * a - b * b - c * c, 2 * (a * b - w * c), 2 * (a * c + w * b)],
                              [2 * (a * b + w * c), w * w - a * a + b * b - c * c, 2 * (b * c - w * a)],
                              [2 * (a * c - w * b), 2 * (b * c + w * a), w * w - a * a - b * b + c * c]])
                B = B1 + (R @ (P - P[0]).T).T
                assert np.all(np.linalg.norm(B - A, axis=1)[1:] < L[1:]) == want
    d = e.to_dict()
    assert d["family"]["dim"] == 3 and d["stable"] == "neutral"


#: the pair {1, 2} of each test robot as a planar four-bar in the vertical plane y = 0 of A_1 = 0
#: and A_2: crank length ρ_1, rocker ρ_2, coupler |b_1 b_2|, and the load point's distances
#: |b_1 g|, |b_2 g| on the coupler; A_2 in (x, z)
BERTI_BAR = {"L1": 7.5, "L2": 12.5, "A2": (10.0, 0.0), "c": math.sqrt(2), "d1": 1.0, "d2": 1.0}
CARRICATO_BAR = {"L1": 6.0, "L2": 10.3, "A2": (9.0, 1.0), "c": math.sqrt(11), "d1": math.sqrt(6), "d2": math.sqrt(5)}


def _four_bar(phi, mode, side, bar):
    """Crank angle φ of B_1 = ρ_1 (cos φ, sin φ) in the (x, z) plane -> (B_1, B_2, G), or None."""
    c, L1, L2 = bar["c"], bar["L1"], bar["L2"]
    A2 = np.array(bar["A2"])
    B1 = L1 * np.array([math.cos(phi), math.sin(phi)])
    d = A2 - B1
    dist = np.linalg.norm(d)
    a = (c ** 2 - L2 ** 2 + dist ** 2) / (2 * dist)
    if c ** 2 - a ** 2 < 0:
        return None
    u = d / dist
    B2 = B1 + a * u + mode * math.sqrt(c ** 2 - a ** 2) * np.array([-u[1], u[0]])
    e = (B2 - B1) / c
    ag = (bar["d1"] ** 2 - bar["d2"] ** 2 + c ** 2) / (2 * c)          # G on the coupler triangle
    G = B1 + ag * e + side * math.sqrt(bar["d1"] ** 2 - ag ** 2) * np.array([-e[1], e[0]])
    return B1, B2, G


def _four_bar_pair_equilibria(bar, n=20_001):
    """Pair {1, 2} by a planar scan: with both cables pulling, the cable lines and the vertical
    load line are coplanar and concurrent, so B_1, B_2, G lie in the vertical plane y = 0 of A_1,
    A_2 — a four-bar A_1 B_1 B_2 A_2 with the coupler triangle (B_1, B_2, G). Equilibria are the
    stationary points of z_G along the crank angle (sign changes of a central difference, refined
    by brentq); returns their G (x, z) with tensions in (0, 2]. (The other cables, 30 long, are
    slack everywhere.)"""
    from scipy.optimize import brentq

    out = []
    h = 1e-7
    A2 = np.array(bar["A2"])
    for mode in (1, -1):
        for side in (1, -1):
            def dz(phi):
                p, q = _four_bar(phi + h, mode, side, bar), _four_bar(phi - h, mode, side, bar)
                return None if p is None or q is None else (p[2][1] - q[2][1]) / (2 * h)
            grid = np.linspace(0, 2 * math.pi, n)
            vals = [dz(t) for t in grid]
            for k in range(n - 1):
                if vals[k] is None or vals[k + 1] is None or np.sign(vals[k]) == np.sign(vals[k + 1]):
                    continue
                phi = brentq(dz, grid[k], grid[k + 1], xtol=1e-14)
                B1, B2, G = _four_bar(phi, mode, side, bar)
                # tensions: t1 (A1 - B1) + t2 (A2 - B2) + (0, 1) = 0 in the plane
                t = np.linalg.solve(np.column_stack([-B1, A2 - B2]), [0.0, -1.0])
                tau = t * [bar["L1"], bar["L2"]]
                if np.all(tau > 1e-6) and np.all(tau <= 2):
                    out.append(G)
    return out


def _check_pair_with_family_ends(res, bar):
    assert res.complete and res.undecided_boxes == []
    pair = next(s for s in res.subsets if s.taut == (0, 1))
    assert pair.complete and pair.undecided == 0 and len(pair.slack_boundaries) == 4
    two_pi = 2 * math.pi
    fam_ends = sorted(a[k]["theta"][0] % two_pi for e in res.equilibria if e.family for a in e.family["arcs"]
                      for k in ("start", "end") if a[k]["cable"] == 2)
    ends = sorted(b["theta"][0] for b in pair.slack_boundaries)
    assert np.allclose(ends, fam_ends, atol=1e-9), (ends, fam_ends)      # the arcs' ends, exactly those
    got = sorted(tuple(np.round(e.com[[0, 2]], 7)) for e in res.equilibria if e.taut == (0, 1))
    scan = sorted(tuple(np.round(g, 7)) for g in _four_bar_pair_equilibria(bar))
    assert len(got) == len(scan) == 2
    assert np.allclose(got, scan, atol=1e-6), (got, scan)
    assert all(e.stable is not None for e in res.equilibria)


def test_pair_set_with_family_end_points_is_complete_and_matches_a_four_bar_scan():
    """Was: the pair set {1, 2} ended with 4 undecided boxes (the family end points, where τ_2 = 0
    on the boundary of the search domain) and the family with 4 undecided pieces, so the run said
    complete: false (8 undecided). Now the end points are proven to be the family's arc ends
    (Krawczyk in arb around the closed-form point), the run is complete, and the 2-taut equilibria
    are those of an independent four-bar scan."""
    _check_pair_with_family_ends(solve_dgp(_robot(), taut="all"), BERTI_BAR)


def test_four_cable_pair_set_with_family_end_points_is_complete():
    """The same on Carricato's 4-cable robot with lengths (6, 10.3, 30, 30): before, 9 undecided
    boxes (5 family pieces, 4 at τ_2 = 0) and complete: false."""
    r = load_robot("carricato2012-4cable").with_lengths(["6", "10.3", "30", "30"])
    _check_pair_with_family_ends(solve_dgp(r, taut=[(0,), (0, 1)], tension=(0, 2)), CARRICATO_BAR)


# --------------------------------------------------------------------------
# the load point at a platform anchor: pair families, triple sets with one zero tension
# --------------------------------------------------------------------------

def _at_anchor(robot, k=0):
    """``robot`` with its load point moved to the platform anchor of cable ``k``."""
    return dataclasses.replace(robot, point=tuple(robot.cables[k].platform))


def _family_pose(r, fam, theta):
    """(B, G) of a one-parameter family at θ, from its reported chart (floats)."""
    p = fam["parameter"]
    R = _rot(np.array(p["axis"]), theta) @ np.array(p["R0"])
    P = r.platform_points()
    piv = p["pivot_cable"] - 1
    B = np.array(p["point"]) + (R @ (P - P[piv]).T).T
    G = np.array(p["point"]) + R @ (np.array([float(v) for v in r.point]) - P[piv])
    return B, G


def _residuals(r, B, G, tau):
    """Float residuals of a pose: rigid body, taut lengths, force and moment balance (about the
    origin) with the tensions ``tau`` (0 for slack cables), and each cable's |B_k − A_k| − ρ_k."""
    A, P = r.base_points(), r.platform_points()
    L = np.array([float(v) for v in r.lengths()])
    F = np.array([float(v) for v in r.force])
    t = np.asarray(tau) / L
    rigid = max(abs(np.linalg.norm(B[a] - B[b]) - np.linalg.norm(P[a] - P[b])) for a in range(r.m) for b in range(a))
    force = np.sum(t[:, None] * (A - B), axis=0) + F
    moment = np.sum(t[:, None] * np.cross(B, A), axis=0) + np.cross(G, F)
    return rigid, np.linalg.norm(force), np.linalg.norm(moment), np.linalg.norm(B - A, axis=1) - L


def _check_pair_family(r, e, n=64):
    """Sample θ on each certified arc of a pair family: a rigid body with its taut cables at their
    lengths, in force and moment balance with the reported tensions (>= 0), the other cables slack
    (to 1e-9); and θ just outside an arc end: the cable named there too long."""
    fam = e.family
    taut = list(e.taut)
    others = [k for k in range(r.m) if k not in taut]
    assert fam["dim"] == 1 and e.certified and np.all(e.tensions[taut] > 0)
    for arc in fam["arcs"]:
        a, b = arc["start"]["theta"][1], arc["end"]["theta"][0]
        for th in np.linspace(a, b, n)[1:-1]:
            B, G = _family_pose(r, fam, th)
            rigid, force, moment, margin = _residuals(r, B, G, e.tensions)
            assert rigid < 1e-9 and force < 1e-9 and moment < 1e-9, (th, rigid, force, moment)
            assert np.all(np.abs(margin[taut]) < 1e-9) and np.all(margin[others] < 0), (th, margin)
        for end, step in ((arc["start"], -1e-6), (arc["end"], 1e-6)):
            if end["cable"] is None:
                continue
            B, _ = _family_pose(r, fam, end["theta"][0] + step)
            assert _residuals(r, B, G, e.tensions)[3][end["cable"] - 1] > 0     # that cable too long


def _pair_solutions_by_newton(r, pair, starts=100, seed=0):
    """Independent float search of the pair set ``(i, j)`` of a robot with G = B_i: Newton (scipy's
    Levenberg–Marquardt) from random starts on the points B_i, B_j and the two tensions, with the
    rigid distance |B_j − B_i|, both lengths, force and moment balance (about the origin, G = B_i):
    9 equations, 8 unknowns, isolated zeros (the rest of the platform turns about B_i B_j). Returns
    the converged zeros with both tensions > 1e-6 as (B_i, B_j, (τ_i, τ_j))."""
    from scipy.optimize import least_squares

    A, P = r.base_points(), r.platform_points()
    L = np.array([float(v) for v in r.lengths()])
    F = np.array([float(v) for v in r.force])
    i, j = pair
    d = np.linalg.norm(P[j] - P[i])

    def eqs(x):
        Bi, Bj, t = x[:3], x[3:6], x[6:8] / L[[i, j]]
        return np.concatenate([[np.linalg.norm(Bj - Bi) - d, np.linalg.norm(Bi - A[i]) - L[i],
                                np.linalg.norm(Bj - A[j]) - L[j]],
                               t[0] * (A[i] - Bi) + t[1] * (A[j] - Bj) + F,
                               t[0] * np.cross(Bi, A[i]) + t[1] * np.cross(Bj, A[j]) + np.cross(Bi, F)])
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(starts):
        u, v = rng.normal(size=3), rng.normal(size=3)
        x0 = np.concatenate([A[i] + L[i] * u / np.linalg.norm(u), A[j] + L[j] * v / np.linalg.norm(v),
                             rng.uniform(0, 2, 2)])
        sol = least_squares(eqs, x0, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
        if np.max(np.abs(sol.fun)) < 1e-10 and np.all(sol.x[6:8] > 1e-6):
            out.append((sol.x[:3], sol.x[3:6], sol.x[6:8]))
    return out


def _in_some_family(r, fams, Bi, Bj, tau):
    """Are (B_i, B_j, tensions) those of one of the reported pair families? (A rigid body with two
    of its points fixed turns about their line: that rotation is the family.)"""
    for e in fams:
        i, j = e.taut if e.family["parameter"]["pivot_cable"] - 1 == e.taut[0] else e.taut[::-1]
        Bf, _ = _family_pose(r, e.family, 0.0)
        if np.allclose(Bf[i], Bi, atol=1e-7) and np.allclose(Bf[j], Bj, atol=1e-7) \
                and np.allclose(tau, e.tensions[[i, j]], atol=1e-7):
            return True
    return False


@pytest.fixture(scope="module")
def anchored():
    """Berti's geometry with lengths (7.5, 12.5, 30) and G at B_1, all 7 taut sets."""
    r = _at_anchor(_robot())
    return r, solve_dgp(r, taut="all")


def test_load_point_at_an_anchor_decides_every_taut_set(anchored):
    """Was: with G = B_1 the pair {1, 2} has non-isolated solutions (τ_2 = 0 on cable 1's
    three-parameter family, and a circle of pair equilibria), so it ended with undecided boxes after
    its budget, complete: false. Now: every set complete, 0 undecided; the pair set in closed form,
    one pair family (the whole circle about the line A_2 B_1), its τ_2 = 0 piece reported as the
    boundary of cable 1's three-parameter family; checked in floats and by an independent Newton
    search of the pair set."""
    r, res = anchored
    assert res.complete and res.undecided_boxes == [] and len(res.subsets) == 7
    pair = next(s for s in res.subsets if s.taut == (0, 1))
    assert pair.mode == "closed form" and pair.undecided == 0 and pair.boxes == 0
    assert [b["zero_tension_cable"] for b in pair.slack_boundaries] == [2]
    fams = [e for e in res.equilibria if e.taut == (0, 1)]
    assert len(fams) == 1 and fams[0].stable is False and "certified inertia" in fams[0].stability_note
    for e in fams:
        _check_pair_family(r, e)
    sols = _pair_solutions_by_newton(r, (0, 1))          # (cable 3, 30 long, is slack everywhere)
    assert sols, "the Newton search found no pair equilibrium"
    assert all(_in_some_family(r, fams, *s) for s in sols), [s for s in sols if not _in_some_family(r, fams, *s)]
    assert [e.family["dim"] for e in res.equilibria if e.taut == (0,)] == [3]
    d = res.to_dict()
    f = next(x for x in d["equilibria"] if x["taut"] == [1, 2])["family"]
    assert f["dim"] == 1 and f["parameter"]["name"] == "theta" and f["arcs"]


def test_triple_set_with_a_zero_tension_end_point():
    """A robot built for it: Berti's geometry, G at B_1, lengths (7.5, 10.5, 14). Cable 2 cannot
    reach its length from B_1 = (0, 0, 7.5) (so no three-parameter family, and no triple solution
    with τ_2 = τ_3 = 0), but the pair {1, 2} has two pair families, each crossing cable 3's sphere:
    their arc ends are solutions of the triple set with τ_3 = 0. Was: undecided boxes there; now
    every set is complete and the triple set lists exactly those ends as slack boundaries, each
    proven by a Krawczyk box in arb; the families are checked in floats."""
    r = _at_anchor(load_robot("berti2012-ex1").with_lengths(["7.5", "10.5", "14"]))
    res = solve_dgp(r, taut="all")
    assert res.complete and res.undecided_boxes == []
    fams = [e for e in res.equilibria if e.family and e.family["dim"] == 1 and len(e.taut) == 2]
    assert {e.taut for e in fams} >= {(0, 1)}
    for e in fams:
        _check_pair_family(r, e)
    triple = next(s for s in res.subsets if s.taut == (0, 1, 2))
    ends = sorted((b["zero_tension_cable"], round(b["theta"][0], 9)) for b in triple.slack_boundaries)
    arc_ends = sorted((a[k]["cable"], round(a[k]["theta"][0] % (2 * math.pi), 9)) for e in fams
                      if e.taut in ((0, 1), (0, 2)) for a in e.family["arcs"] for k in ("start", "end"))
    assert ends and ends == arc_ends, (ends, arc_ends)
    assert all("krawczyk_box" in b for b in triple.slack_boundaries)
    for b in triple.slack_boundaries:          # the end point: cable k exactly at its length there
        e = next(e for e in fams if e.taut == tuple(c - 1 for c in b["family_taut"]) and e.family["branch"] == b["branch"])
        B, G = _family_pose(r, e.family, b["theta"][0])
        rigid, force, moment, margin = _residuals(r, B, G, e.tensions)
        assert abs(margin[b["zero_tension_cable"] - 1]) < 1e-9 and force < 1e-9 and moment < 1e-9


def test_load_point_at_the_second_anchor_of_the_pair():
    """The symmetric case: G at B_2 in the pair {1, 2} (Berti's geometry, lengths 9, 9, 30): the
    pair is decided in closed form about B_2, two pair families (one neutral, one unstable), each
    checked in floats and against the independent Newton search."""
    r = _at_anchor(load_robot("berti2012-ex1").with_lengths(["9", "9", "30"]), 1)
    res = solve_dgp(r, taut=[(0, 1)])
    assert res.complete and res.undecided_boxes == [] and res.subsets[0].mode == "closed form"
    fams = res.equilibria
    assert [e.taut for e in fams] == [(0, 1)] * 2
    assert sorted(str(e.stable) for e in fams) == ["False", NEUTRAL]
    assert all(e.family["parameter"]["pivot_cable"] == 2 for e in fams)
    for e in fams:
        _check_pair_family(r, e)
    sols = _pair_solutions_by_newton(r, (1, 0))
    assert sols and all(_in_some_family(r, fams, *s) for s in sols)


def test_four_cable_robot_with_the_load_point_at_an_anchor():
    """Carricato's 4-cable robot with G moved to B_1 (lengths 6, 7, 8, 9, tensions in [0, 2]). Was:
    the pair {1, 3} stopped on its budget with 9 undecided boxes, and the triples {1, 2, 3} and
    {1, 3, 4} ended with 1 undecided box each (complete: false). Now the pair is one pair family (the
    rotations about the line A_3 B_1, neutral, on one arc ending where cable 2 and cable 4 reach their
    lengths), and those two ends are the triples' slack boundaries. (The 15 sets:
    benchmarks/bench_dgp_anchor.py.)"""
    base = load_robot("carricato2012-4cable")
    r = _at_anchor(base)
    res = solve_dgp(r, taut=[(0, 2), (0, 1, 2)], tension=(0, 2))
    assert res.complete and res.undecided_boxes == []
    fams = [e for e in res.equilibria if e.taut == (0, 2)]
    assert len(fams) == 1 and fams[0].stable == NEUTRAL
    _check_pair_family(r, fams[0])
    arc = fams[0].family["arcs"][0]
    assert {arc["start"]["cable"], arc["end"]["cable"]} == {2, 4}
    triple = next(s for s in res.subsets if s.taut == (0, 1, 2))
    assert [(b["zero_tension_cable"], b["family_taut"]) for b in triple.slack_boundaries] == [(2, [1, 3])]
    end = next(a for a in (arc["start"], arc["end"]) if a["cable"] == 2)
    assert abs(triple.slack_boundaries[0]["theta"][0] - end["theta"][0] % (2 * math.pi)) < 1e-12
    assert not [e for e in res.equilibria if e.taut == (0, 1, 2)]
