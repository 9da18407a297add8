"""The catenary inverse kinematics of a 6-cable robot: all its solutions, certified and complete.

The search (solvers.catenary_ik: the statics linear in the 12 end forces, each cable's vertical
force a function of its horizontal one, vectorized contractor; solvers.ik: Solver in ln H)
is checked against two independent computations:

* a dense float multi-start (20 000 starts of a vectorized Newton on the reduced system) finds
  exactly as many distinct zeros in the domain, each inside one certified box;
* each certified zero is recomputed in mpmath at 40 digits from Irvine's textbook catenary
  (18 unknowns H, V, L0: end point from the force and the unstrained length), which lands in
  the certified existence box, with the lengths inside their enclosures and the tensions within
  the limit.
"""
import math

import mpmath as mp
import numpy as np
import pytest

from intervalcdpr.robot import robot_from_dict
from solvers.ik import inverse_kinematics, rotation_zyx

POSE = [0.1, 0.05, 1, 0, 0, 5]
TMAX = 50.0
RHO = 0.3          # kg/m
G = 9.81


def cable_data():
    out = []
    for k in range(3):
        for s in (-1, 1):
            ab, ap = math.radians(120 * k + 20 * s), math.radians(120 * k + 60 * s)
            out.append(([round(2 * math.cos(ab), 4), round(2 * math.sin(ab), 4), 0.0],
                        [round(0.4 * math.cos(ap), 4), round(0.4 * math.sin(ap), 4), 0.0]))
    return out


def below_robot():
    """Six heavy cables (0.3 kg/m) from the floor holding a buoyant platform (100 N up): cables that
    rise from A to B can hang in a deep sag, so the catenary IK has several solutions."""
    cables = [{"base": a, "platform": b, "tension": [0.0, TMAX], "mass_per_length": RHO} for a, b in cable_data()]
    return robot_from_dict({"format": 1, "name": "six-below", "dof": 6, "load": {"force": [0, 0, 100]},
                            "cable": cables})


@pytest.fixture(scope="module")
def result():
    return inverse_kinematics(below_robot(), POSE, "catenary", h_min=0.5)


def geometry():
    """Float spans, horizontal directions, lever arms and the linear statics ``A H + B V = b``."""
    R = np.array(rotation_zyx(*POSE[3:]).evalf(), dtype=float)
    A = np.array([a for a, _ in cable_data()])
    r = np.array([b for _, b in cable_data()]) @ R.T
    d = np.asarray(POSE[:3], float) + r - A
    xb, zb = np.hypot(d[:, 0], d[:, 1]), d[:, 2]
    h = np.column_stack([d[:, 0] / xb, d[:, 1] / xb, np.zeros(6)])
    z = np.tile([0.0, 0.0, 1.0], (6, 1))
    MA = -np.vstack([h.T, np.cross(r, h).T])
    MB = -np.vstack([z.T, np.cross(r, z).T])
    return xb, zb, MA, MB, np.array([0, 0, -100.0, 0, 0, 0])


def multistart(n=20000, seed=0):
    """Distinct zeros of ``A H + B V_B(H) = b`` (float Newton in ln H from ``n`` random starts) with
    ``H >= 0.5`` and both end tensions at most TMAX."""
    xb, zb, MA, MB, b = geometry()
    w = RHO * G
    a, c = w * xb / 2, w * zb / 2

    def vert(H):
        u = a / H
        root = np.sqrt((H * np.sinh(u)) ** 2 + c ** 2)
        return root + c / np.tanh(u), c / np.tanh(u) - root

    rng = np.random.default_rng(seed)
    eta = rng.uniform(math.log(0.5), math.log(TMAX), (n, 6))
    for _ in range(60):
        H = np.exp(eta)
        f = H @ MA.T + vert(H)[0] @ MB.T - b
        dV = (vert(H * (1 + 1e-7))[0] - vert(H * (1 - 1e-7))[0]) / 2e-7          # dV / d ln H
        J = MA[None] * H[:, None, :] + MB[None] * dV[:, None, :]
        step = np.linalg.solve(J, f[..., None])[..., 0]
        eta = np.clip(eta - np.clip(np.nan_to_num(step), -0.5, 0.5), math.log(0.05), math.log(500))
    H = np.exp(eta)
    VB, VA = vert(H)
    f = H @ MA.T + VB @ MB.T - b
    ok = (np.abs(f).max(1) < 1e-9) & (H >= 0.5).all(1) & (np.hypot(H, VA) <= TMAX).all(1) \
        & (np.hypot(H, VB) <= TMAX).all(1)
    return np.unique(np.round(H[ok], 6), axis=0)


def test_all_solutions_are_certified_and_the_search_is_complete(result):
    assert result.complete and result.stats["status"] == "complete" and result.stats["undecided"] == 0
    assert all(s.certified for s in result.solutions)
    found = multistart()
    assert len(found) == len(result.solutions) == 8
    boxes = [np.exp(np.array(s.exist)) for s in result.solutions]
    for H in found:            # each float zero lies in exactly one certified box (to its rounding)
        inside = [np.all((lo - 1e-6 <= H) & (H <= hi + 1e-6)) for lo, hi in boxes]
        assert sum(inside) == 1


def irvine_zero(sol):
    """The zero near ``sol`` of Irvine's textbook equations at 40 digits: per cable the end point
    ``(xb, zb)`` of a cable of unstrained length ``L0`` under the force ``(H, V)`` at ``B``, and the
    platform's equilibrium. Returns ``(H, V, L0)`` as lists of mpf."""
    mp.mp.dps = 40
    R = mp.matrix(3, 3)
    c5, s5 = mp.cos(mp.pi * 5 / 180), mp.sin(mp.pi * 5 / 180)
    R[0, 0], R[0, 1], R[1, 0], R[1, 1], R[2, 2] = c5, -s5, s5, c5, 1
    p = mp.matrix([mp.mpf(repr(float(v))) for v in POSE[:3]])
    w = mp.mpf("0.3") * mp.mpf("9.81")
    spans = []
    for a, b in cable_data():
        r = R * mp.matrix([mp.mpf(repr(v)) for v in b])
        d = p + r - mp.matrix([mp.mpf(repr(v)) for v in a])
        xb = mp.sqrt(d[0] ** 2 + d[1] ** 2)
        spans.append((xb, d[2], [d[0] / xb, d[1] / xb], r))

    def F(*x):
        out, fx, fy, fz, mx, my, mz = [], 0, 0, 0, 0, 0, 0
        for i, (xb, zb, h, r) in enumerate(spans):
            H, V, L0 = x[3 * i:3 * i + 3]
            out.append((H / w) * (mp.asinh(V / H) - mp.asinh((V - w * L0) / H)) - xb)
            out.append((H / w) * (mp.sqrt(1 + (V / H) ** 2) - mp.sqrt(1 + ((V - w * L0) / H) ** 2)) - zb)
            f = [-H * h[0], -H * h[1], -V]                   # the force of the cable on the platform
            fx, fy, fz = fx + f[0], fy + f[1], fz + f[2]
            mx += r[1] * f[2] - r[2] * f[1]
            my += r[2] * f[0] - r[0] * f[2]
            mz += r[0] * f[1] - r[1] * f[0]
        return out + [fx, fy, fz + 100, mx, my, mz]

    x0 = [v for c in sol.cables for v in (c.horizontal_force, c.horizontal_force * math.tan(
        math.radians(c.beta0 + c.sag_angle)), c.length)]
    x = mp.findroot(F, x0, tol=mp.mpf(10) ** -35)
    assert max(abs(v) for v in F(*x)) < mp.mpf(10) ** -30
    return [x[3 * i] for i in range(6)], [x[3 * i + 1] for i in range(6)], [x[3 * i + 2] for i in range(6)]


def test_each_certified_solution_is_a_zero_of_irvines_equations(result):
    w = RHO * G
    for sol in result.solutions:
        H, V, L0 = irvine_zero(sol)
        lo, hi = sol.exist
        for i, c in enumerate(sol.cables):
            assert lo[i] <= mp.log(H[i]) <= hi[i]                        # in the certified box
            assert c.length_enclosure[0] <= L0[i] <= c.length_enclosure[1]
            assert float(mp.sqrt(H[i] ** 2 + V[i] ** 2)) <= TMAX
            assert float(mp.sqrt(H[i] ** 2 + (V[i] - w * L0[i]) ** 2)) <= TMAX
            assert c.tension_b == pytest.approx(float(mp.sqrt(H[i] ** 2 + V[i] ** 2)), rel=1e-9)


def test_a_budget_is_reported_as_incomplete():
    res = inverse_kinematics(below_robot(), POSE, "catenary", h_min=0.5, max_boxes=20)
    assert not res.complete and res.stats["status"] == "budget"
    assert all(s.certified for s in res.solutions)


def test_curve_enclosures_contain_the_curve():
    """solvers.catenary_ik.curve_enclosure over random intervals of H contains V_B, V_A and their
    derivatives at points of the interval, computed by mpmath at 40 digits from the definition
    (the inextensible catenary through (xb, zb): V_B = R + c coth u, V_A = c coth u - R)."""
    from solvers.catenary_ik import curve_enclosure

    mp.mp.dps = 40
    rng = np.random.default_rng(7)
    for _ in range(300):
        a, c = rng.uniform(0.01, 5), rng.uniform(-5, 5)
        h0 = math.exp(rng.uniform(-3, 4))
        h1 = h0 * math.exp(rng.uniform(0, 2)) if rng.random() < 0.8 else h0
        enc = curve_enclosure(np.array([h0]), np.array([h1]), (np.array([a]), np.array([a])),
                              (np.array([c]), np.array([c])), derivatives=True)

        def vb(H, sign=1):
            u = mp.mpf(a) / H
            R = mp.sqrt((H * mp.sinh(u)) ** 2 + mp.mpf(c) ** 2)
            return mp.mpf(c) * mp.coth(u) + sign * R

        for t in (0, rng.random(), 1):
            H = mp.mpf(h0) + t * (mp.mpf(h1) - mp.mpf(h0))
            vals = {"VB": vb(H), "VA": vb(H, -1), "dVB": mp.diff(vb, H), "dVA": mp.diff(lambda x: vb(x, -1), H)}
            for k, v in vals.items():
                assert enc[k][0][0] <= v <= enc[k][1][0], (k, a, c, h0, h1, float(v))
