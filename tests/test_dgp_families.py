"""Single-cable families certified, and the slack boundaries of pair sets (issue 17 §1–2).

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
        stable, note, inertia = family_stability(s, -lam * f, mu, [t])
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
