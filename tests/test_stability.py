"""Certified stability of DGP equilibria (``solvers.stability``).

Published / checked labels reproduced as certified verdicts on existence
boxes of certified roots:

* Carricato & Abbasnejad (CableCon 2012) Table 3: the two all-taut
  equilibria are unstable, the one with cables 1 and 3 taut is stable;
  reduced-Hessian eigenvalues {−4.65, 1.04}, {−4.55, 1.18} and
  {0.162, 1.204, 1.899, 3.193} (PROBLEMS.md §4.5);
* Berti, Merlet & Carricato (CableCon 2012) Example 1: of the six
  equilibria only row 4 is stable (PROBLEMS.md §3.4,
  berti2012-ex1.expected.json ``stability_checked``).

The float eigenvalues are cross-checked against the independent reference
snippet of PROBLEMS.md §4.5 (pose x, R; ``scipy.linalg.null_space``).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from intervalcdpr.krawczyk import inflate, newton_polish
from intervalcdpr.robot import load_robot
from solvers.formulation import build
from solvers.stability import StabilityResult, kkt_float, reduced_hessian_float, stability

CASES = Path("/work/shared/cases")
CA4 = json.loads((CASES / "carricato2012-4cable.expected.json").read_text()) \
    if (CASES / "carricato2012-4cable.expected.json").exists() else None
BERTI = json.loads((CASES / "berti2012-ex1.expected.json").read_text()) \
    if (CASES / "berti2012-ex1.expected.json").exists() else None

# Fallback copies of the expected data (same numbers as the case files)
CA4_ROWS = [
    dict(taut=[1, 2, 3, 4], x=[4.566026, 3.268288, 0.837539], e=[-7.844289, -19.344432, 2.218428],
         tau=[1.252347, 1.542182, 0.937785, 1.236301], stable=False),
    dict(taut=[1, 2, 3, 4], x=[4.46811, 4.167902, 0.97535], e=[-24.730185, 0.758067, -1.956189],
         tau=[0.838317, 1.116815, 1.132603, 1.292118], stable=False),
    dict(taut=[1, 3], x=[4.517492, 3.69613, 5.963458], e=[0.035015, -0.054068, 0.1115],
         tau=[0.754491, 0.0, 0.624995, 0.0], stable=True),
]
CA4_EIG = [[-4.65, 1.04], [-4.55, 1.18], [0.162, 1.204, 1.899, 3.193]]
BERTI_ROWS = [
    [1.6819, 3.6743, 6.3183, 2.7999, 4.1263, 5.5797, 1.9332, 5.0604, 6.1931, 0.5459, 0.3255, 0.55],
    [1.3789, 4.4816, 5.8535, 2.6228, 3.9047, 5.5073, 1.5353, 3.8343, 4.6059, 0.6843, 0.3051, 0.6144],
    [2.7866, 4.9954, 4.8508, 3.5108, 6.1514, 4.4777, 4.1995, 4.959, 4.7999, 0.2886, 0.7868, 0.9124],
    [3.5151, 4.0628, 5.2334, 2.4751, 3.2441, 5.7316, 2.2597, 4.6303, 5.5526, 0.5261, 0.5114, 0.5813],
    [3.6028, 5.3289, 3.8565, 2.2335, 4.9756, 3.8632, 3.224, 3.9676, 3.9162, 0.5899, 0.7828, 0.9564],
    [1.3442, 3.4708, 6.5113, 2.3969, 3.3292, 5.5776, 1.3594, 4.2598, 5.3377, 0.6759, 0.2509, 0.4864],
]
BERTI_STABLE = [4]
if CA4 is not None:
    CA4_ROWS = CA4["equilibria_with_nonnegative_tensions"]
if BERTI is not None:
    BERTI_ROWS = BERTI["solutions_checked_exact_geometry_4_decimals"]
    BERTI_STABLE = BERTI["stability_checked"]["stable_rows"]


# --------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------

def skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def rodrigues(e):
    e = np.asarray(e, float)
    S = skew(e)
    return np.eye(3) + 2 * (S + S @ S) / (1 + e @ e)


def reference_reduced_hessian(x, R, A, B, rho, tau, W, Q=1.0, k=np.array([0, 0, 1.0])):
    """PROBLEMS.md §4.5 reference snippet (z down, potential U = −Q k·x, x = G, B in the frame at G)."""
    H = np.zeros((6, 6))
    G = []
    for i in W:
        r = R @ B[i]
        s = x + r - A[i]
        mu = tau[i] / rho[i]
        J = np.hstack([np.eye(3), -skew(r)])
        S = np.zeros((6, 6))
        S[3:, 3:] = 0.5 * (np.outer(s, r) + np.outer(r, s)) - (s @ r) * np.eye(3)
        H += mu * (J.T @ J + S)
        G.append(J.T @ s)
    Z = scipy.linalg.null_space(np.array(G))
    return np.linalg.eigvalsh(Z.T @ H @ Z)


def pose_from_points(form, x):
    """(G, R): load point and rotation (platform frame -> base frame) at a float solution."""
    rob = form.robot
    B = form.points(x)
    b = rob.platform_points()
    p, q, r = form.triple
    U = np.column_stack([B[q] - B[p], B[r] - B[p], np.cross(B[q] - B[p], B[r] - B[p])])
    V = np.column_stack([b[q] - b[p], b[r] - b[p], np.cross(b[q] - b[p], b[r] - b[p])])
    return form.com(x), U @ np.linalg.inv(V)


def reference_at(form, x):
    rob = form.robot
    G, R = pose_from_points(form, x)
    Bp = rob.platform_points() - np.array([float(v) for v in rob.point])
    F = np.array([float(v) for v in rob.force])
    return reference_reduced_hessian(G, R, rob.base_points(), Bp, np.array([float(v) for v in form.lengths]),
                                     form.tensions(x), form.taut, Q=np.linalg.norm(F), k=F / np.linalg.norm(F))


def certify(form, x0):
    """Newton-polish x0 and return (x, existence box lo, hi) of the certified root."""
    x = newton_polish(form.system, np.asarray(x0, float))
    assert x is not None and np.max(np.abs(form.system.f_float(x))) < 1e-10
    root = inflate(form.system, [x], max_grow=0)[0]
    assert root is not None
    return x, root.exist_lo, root.exist_hi


def ca4_point(form, row):
    rob = form.robot
    R = rodrigues(row["e"])
    B = np.array(row["x"]) + rob.platform_points() @ R.T       # platform frame origin at G
    val = {}
    for i in range(rob.m):
        for c, ax in zip(B[i], "xyz"):
            val[f"{ax}{i + 1}"] = c
    for c, ax in zip(row["x"], "xyz"):
        val[f"g{ax}"] = c                 # the load point's unknowns, where the formulation has them
    F = np.linalg.norm([float(v) for v in rob.force])
    taut = [i - 1 for i in row["taut"]]
    if form.mode == "bounded":
        for i in taut:
            val[f"tau{i + 1}"] = row["tau"][i]
    else:
        t = np.array([row["tau"][i] for i in taut]) / F
        u0 = 1.0 / np.sqrt(1.0 + t @ t)
        for i, ti in zip(taut, t):
            val[f"u{i + 1}"] = ti * u0
        val["u0"] = u0
    return np.array([val[n] for n in form.names])


# --------------------------------------------------------------------------
# fixtures
# --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def ca4_robot():
    return load_robot("carricato2012-4cable")


@pytest.fixture(scope="module")
def ca4_forms(ca4_robot):
    return {(0, 1, 2, 3): build(ca4_robot, taut=[0, 1, 2, 3], tension=(0, 10)),
            (0, 2): build(ca4_robot, taut=[0, 2], tension=(0, 10))}


@pytest.fixture(scope="module")
def ca4_cases(ca4_forms):
    out = []
    for row in CA4_ROWS:
        form = ca4_forms[tuple(i - 1 for i in row["taut"])]
        x, lo, hi = certify(form, ca4_point(form, row))
        out.append((row, form, x, lo, hi, stability(form, lo, hi)))
    return out


@pytest.fixture(scope="module")
def berti_form():
    return build(load_robot("berti2012-ex1"), tension=(0, 2))


@pytest.fixture(scope="module")
def berti_cases(berti_form):
    xs = [newton_polish(berti_form.system, np.array(r, float)) for r in BERTI_ROWS]
    roots = inflate(berti_form.system, xs, max_grow=0)
    assert all(r is not None for r in roots)
    lo = np.array([r.exist_lo for r in roots])
    hi = np.array([r.exist_hi for r in roots])
    res = stability(berti_form, lo, hi)          # one batched call
    return [(i + 1, x, lo[i], hi[i], res[i]) for i, x in enumerate(xs)]


# --------------------------------------------------------------------------
# Carricato & Abbasnejad, Table 3
# --------------------------------------------------------------------------

def test_ca4_labels_certified(ca4_cases):
    for row, form, x, lo, hi, res in ca4_cases:
        assert isinstance(res, StabilityResult)
        assert res.stable is row["stable"], res.reason
        k = len(row["taut"])
        assert res.inertia == ((6, k) if row["stable"] else (5, 5))
        assert np.all(res.mu_lo > 0)


def test_ca4_published_eigenvalues(ca4_cases):
    for (row, form, x, lo, hi, res), pub in zip(ca4_cases, CA4_EIG):
        ev = np.sort(res.eigenvalues)
        digits = 3 if len(pub) == 4 else 2
        assert ev.shape == (len(pub),)
        assert np.allclose(ev, pub, atol=0.6 * 10.0 ** -digits), (ev, pub)


def test_ca4_float_cross_check_with_reference_snippet(ca4_cases):
    for row, form, x, lo, hi, res in ca4_cases:
        ref = reference_at(form, x)
        assert np.allclose(np.sort(res.eigenvalues), ref, rtol=1e-8, atol=1e-10)
        # and with the table's own pose (R from the Rodrigues parameters, x = G)
        rob = form.robot
        tab = reference_reduced_hessian(np.array(row["x"]), rodrigues(row["e"]), rob.base_points(),
                                        rob.platform_points(), np.array([6.0, 7.0, 8.0, 9.0]),
                                        np.array(row["tau"]), [i - 1 for i in row["taut"]])
        assert np.allclose(np.sort(res.eigenvalues), tab, atol=1e-5)


def test_ca4_homogeneous_tensions(ca4_robot):
    """The same stable rest pose with the homogeneous tension parametrization τ_i = |F| u_i / u0."""
    form = build(ca4_robot, taut=[0, 2])
    row = CA4_ROWS[2]
    x, lo, hi = certify(form, ca4_point(form, row))
    res = stability(form, lo, hi)
    assert res.stable is True, res.reason
    assert np.allclose(np.sort(res.eigenvalues), CA4_EIG[2], atol=6e-4)


def test_verdicts_are_sound_on_wider_boxes(ca4_cases):
    """Widened boxes: either the same verdict or None, never the opposite."""
    for row, form, x, lo, hi, res in ca4_cases:
        seen = []
        for r in (1e-7, 1e-5, 1e-3, 3e-2, 0.3):
            got = stability(form, lo - r, hi + r)
            assert got.stable in (row["stable"], None), (r, got.reason)
            seen.append(got.stable)
        assert seen[0] is row["stable"]          # 1e-7 is still certified
        assert seen[-1] is None                  # 0.3 is far too wide


def test_tension_not_proven_positive_gives_none(ca4_cases):
    row, form, x, lo, hi, res = ca4_cases[2]
    j = form.names.index("tau1")
    lo2 = lo.copy()
    lo2[j] = 0.0
    got = stability(form, lo2, hi)
    assert got.stable is None and "not proven positive" in got.reason
    assert "cable(s) [1] (in taut order)" in got.reason        # plain numbers, as the JSON shows them
    lo3, hi3 = lo.copy(), hi.copy()
    lo3[j], hi3[j] = -0.2, -0.1
    got = stability(form, lo3, hi3)
    assert got.stable is None and "proven negative" in got.reason
    assert "cable(s) [1] (in taut order)" in got.reason


# --------------------------------------------------------------------------
# Berti, Merlet & Carricato, Example 1
# --------------------------------------------------------------------------

def test_berti_only_row_4_stable(berti_cases):
    for row, x, lo, hi, res in berti_cases:
        expected = row in BERTI_STABLE
        assert res.stable is expected, (row, res.reason, res.eigenvalues)


def test_berti_inertia_matches_float_eigenvalues(berti_cases):
    k = 3
    for row, x, lo, hi, res in berti_cases:
        n_pos, n_neg = res.inertia
        ev = res.eigenvalues
        assert (n_pos - k, n_neg - k) == (int(np.sum(ev > 0)), int(np.sum(ev < 0)))
    # row 5: H_r negative definite (PROBLEMS.md §3.4)
    assert berti_cases[4][4].inertia == (3, 6)


def test_berti_float_cross_check_with_reference_snippet(berti_form, berti_cases):
    for row, x, lo, hi, res in berti_cases:
        ref = reference_at(berti_form, x)
        assert np.allclose(np.sort(res.eigenvalues), ref, rtol=1e-8, atol=1e-10)


def test_sign_free_negative_tension_gives_none():
    """A real all-taut equilibrium of Berti Example 1 with negative tensions (platform above the base)."""
    rob = load_robot("berti2012-ex1")
    form = build(rob, sign_free=True)
    pts = [3.357172, 3.814925, -5.515953, 2.146609, 3.101084, -5.357941, 2.12897, 4.512469, -5.445582]
    tau = np.array([-0.570723, -0.484838, -0.559092])
    u0 = 1.0 / np.sqrt(1.0 + tau @ tau)
    G = form.com(np.r_[pts, np.zeros(len(form.names) - 9)])
    x, lo, hi = certify(form, np.concatenate([pts, G, tau * u0, [u0]]))
    assert np.all(form.tensions(x) < 0)
    res = stability(form, lo, hi)
    assert res.stable is None and "proven negative" in res.reason


def test_kkt_float_matches_interval_enclosure(berti_form, berti_cases):
    """The compiled interval K contains the float K at the polished point."""
    from solvers.stability import kkt_enclosure

    for row, x, lo, hi, res in berti_cases:
        H, G = kkt_float(berti_form, x)
        K = np.block([[H, G], [G.T, np.zeros((3, 3))]])
        klo, khi, _, _ = kkt_enclosure(berti_form, lo[None], hi[None])
        tol = 1e-9 * (1 + np.abs(K))
        assert np.all(klo[0] - tol <= K) and np.all(K <= khi[0] + tol)
        assert np.max(khi - klo) < 1e-8
    assert reduced_hessian_float(berti_form, berti_cases[3][1]).min() > 0
