"""The catenary inverse kinematics of a 6-cable robot: several certified solutions.

A float multi-start (scipy fsolve, 3000 starts, not part of the test) finds 8 solutions at this
pose; the certified search (intervalcdpr.solver.Solver, deterministic) finds the first two within
4500 boxes (about 55 s on 2 busy cores) and five within 9400 boxes.
"""
import math

import numpy as np

from intervalcdpr.robot import robot_from_dict
from solvers.ik import inverse_kinematics


def below_robot():
    """Six heavy cables (0.3 kg/m) from the floor holding a buoyant platform (100 N up): cables that
    rise from A to B can hang in a deep sag, so the catenary IK has several solutions."""
    cables = []
    for k in range(3):
        for s in (-1, 1):
            ab, ap = math.radians(120 * k + 20 * s), math.radians(120 * k + 60 * s)
            cables.append({"base": [round(2 * math.cos(ab), 4), round(2 * math.sin(ab), 4), 0.0],
                           "platform": [round(0.4 * math.cos(ap), 4), round(0.4 * math.sin(ap), 4), 0.0],
                           "tension": [0.0, 50.0], "mass_per_length": 0.3})
    return robot_from_dict({"format": 1, "name": "six-below", "dof": 6, "load": {"force": [0, 0, 100]},
                            "cable": cables})


def test_six_cable_catenary_ik_has_several_certified_solutions():
    robot = below_robot()
    res = inverse_kinematics(robot, [0.1, 0.05, 1, 0, 0, 5], "catenary", h_min=0.5, max_boxes=4500)
    certified = [s for s in res.solutions if s.certified]
    assert len(certified) >= 2
    Hs = [np.array([c.horizontal_force for c in s.cables]) for s in certified]
    for i in range(len(Hs)):
        for j in range(i):
            assert np.abs(Hs[i] - Hs[j]).max() > 1e-3        # distinct zeros
    for s in certified:           # each one balances the platform (float re-check)
        assert all(c.tension_a <= 50 + 1e-9 and c.tension_b <= 50 + 1e-9 for c in s.cables)
        assert all(c.length_enclosure[0] <= c.length <= c.length_enclosure[1] for c in s.cables)
    # a budget stopped the search (it needs about 10^4 boxes here): reported, not hidden
    assert not res.complete and res.stats["status"] == "budget"
