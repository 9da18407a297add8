"""Inverse kinematics with straight, parabolic and catenary cables (solvers.ik, intervalcdpr ik)."""
import json
import math

import numpy as np
import pytest

from intervalcdpr.cables import CatenaryCable, GRAVITY
from intervalcdpr.cli import main
from intervalcdpr.errors import InputError
from intervalcdpr.robot import RobotFileError, load_robot, robot_from_dict
from solvers.ik import distribute_tensions, inverse_kinematics, rotation_zyx
from solvers.job import IkJob

POSE = [2, 1, 3, 0, 10, 20]


@pytest.fixture(scope="module")
def cogiro():
    return load_robot("cogiro")


@pytest.fixture(scope="module")
def cogiro_results(cogiro):
    return {m: inverse_kinematics(cogiro, POSE, m) for m in ("straight", "parabolic", "catenary")}


def chords(robot, pose):
    R = np.array(rotation_zyx(*[float(v) for v in pose[3:]]).evalf(), dtype=float)
    B = np.asarray(pose[:3], float) + robot.platform_points() @ R.T
    return np.linalg.norm(B - robot.base_points(), axis=1), B


def test_rotation_is_rz_ry_rx():
    R = np.array(rotation_zyx(0, 90, 0).evalf(), dtype=float)      # Ry(90): x -> -z
    assert R @ np.array([1.0, 0, 0]) == pytest.approx([0, 0, -1], abs=1e-15)
    R = np.array(rotation_zyx(90, 0, 90).evalf(), dtype=float)     # Rz Rx: y -> z (Rx) -> z (Rz)
    assert R @ np.array([0.0, 1, 0]) == pytest.approx([0, 0, 1], abs=1e-15)


def test_straight_ik_gives_the_chord_lengths(cogiro, cogiro_results):
    res = cogiro_results["straight"]
    L, _ = chords(cogiro, POSE)
    sol = res.solutions[0]
    assert res.complete and sol.certified
    assert [c.length for c in sol.cables] == pytest.approx(L, rel=1e-13)
    for c, l in zip(sol.cables, L):
        assert c.length_enclosure[0] <= l <= c.length_enclosure[1]
        assert c.sag_angle == pytest.approx(0.0, abs=1e-12)
        assert c.tension_a == pytest.approx(c.tension_b)


def test_parabolic_ik_balances_the_platform(cogiro, cogiro_results):
    """The forces of the cables at B (chord tension + half weights) balance the load, the tensions
    follow the mean distribution within the limits, the lengths are enclosed."""
    sol = cogiro_results["parabolic"].solutions[0]
    assert sol.certified
    L, B = chords(cogiro, POSE)
    A = cogiro.base_points()
    R = np.array(rotation_zyx(*POSE[3:]).evalf(), dtype=float)
    r = cogiro.platform_points() @ R.T
    F, M = np.array(cogiro.force, float), np.cross(R @ np.array(cogiro.point, float), np.array(cogiro.force, float))
    for i, c in enumerate(sol.cables):
        u = (A[i] - B[i]) / L[i]
        w = 0.1 * GRAVITY
        f = c.chord_tension * u - np.array([0, 0, w * L[i] / 2])
        F, M = F + f, M + np.cross(r[i], f)
        assert c.length > L[i] and c.length_enclosure[0] <= c.length <= c.length_enclosure[1]
        assert c.within_limits and c.sag_angle > 0
        assert c.tension_a > c.tension_b                    # the upper end carries more weight
        assert np.dot(c.tangent_a, [0, 0, 1]) < np.dot(-u, [0, 0, 1])   # below the chord at A
    assert np.abs(F).max() < 1e-8 and np.abs(M).max() < 1e-8


def test_parabola_and_catenary_agree_to_the_small_sag_order(cogiro_results):
    """CoGiRo's cables sag little (r = w L / H about 0.02): the catenary IK agrees with the
    parabolic one to O(r^2) in the tensions and sag angles, O(r^4) in the lengths."""
    par, cat = cogiro_results["parabolic"].solutions[0], cogiro_results["catenary"].solutions[0]
    assert cat.certified
    for p, c in zip(par.cables, cat.cables):
        r = 0.1 * GRAVITY * p.chord / p.horizontal_force
        assert r < 0.03
        assert abs(c.length - p.length) <= 2e-2 * r ** 4 * p.chord + 1e-9
        # (the statics couple the cables: measured 0.16 r^2 H and 0.04 r^2 at most)
        assert abs(c.tension_a - p.tension_a) <= 0.5 * r ** 2 * p.horizontal_force
        assert abs(math.radians(c.sag_angle - p.sag_angle)) <= 0.5 * r ** 2
        assert c.length_enclosure[0] <= c.length <= c.length_enclosure[1]


def test_catenary_solution_satisfies_irvine(cogiro, cogiro_results):
    sol = cogiro_results["catenary"].solutions[0]
    _, B = chords(cogiro, POSE)
    A = cogiro.base_points()
    x = np.array(sol.x)
    for i, c in enumerate(sol.cables):
        H, pA, pB = x[3 * i:3 * i + 3]
        xb, zb, st = CatenaryCable(0.1 * GRAVITY).from_parameters(H, pA, pB)
        d = B[i] - A[i]
        assert float(xb) == pytest.approx(math.hypot(d[0], d[1]), rel=1e-10)
        assert float(zb) == pytest.approx(d[2], rel=1e-10)
        assert float(st.length) == pytest.approx(c.length, rel=1e-12)


def test_distribution_enumeration_matches_a_qp_solver():
    from scipy.optimize import minimize

    rng = np.random.default_rng(3)
    for _ in range(5):
        W = rng.normal(size=(6, 8))
        tau0 = rng.uniform(2, 8, 8)
        b = W @ tau0
        lo, hi = np.full(8, 1.0), np.full(8, 6.0)
        ref = np.full(8, 3.5)
        got = distribute_tensions(W, b, lo, hi, ref)
        res = minimize(lambda t: np.sum((t - ref) ** 2), np.clip(tau0, 1, 6), method="SLSQP",
                       constraints=[{"type": "eq", "fun": lambda t: W @ t - b}], bounds=[(1, 6)] * 8,
                       options={"ftol": 1e-14, "maxiter": 500})
        if got is None:
            assert not res.success or np.abs(W @ res.x - b).max() > 1e-6
            continue
        assert np.abs(W @ got[0] - b).max() < 1e-9
        assert np.sum((got[0] - ref) ** 2) <= res.fun + 1e-7


@pytest.mark.parametrize("options, message", [
    ({}, "--pose: required"),
    ({"pose": "1,2,3"}, "--pose: expected 6 numbers"),
    ({"pose": "1,2,3,0,0,x"}, "--pose\\[5\\]"),
    ({"pose": POSE, "model": "elastic"}, "--model: expected one of straight, parabolic, catenary"),
    ({"pose": POSE, "tension_distribution": "max"}, "--tension-distribution: expected one of mean, min-norm"),
    ({"pose": POSE, "h_min": -1}, "--h-min: must be a positive number"),
    ({"pose": POSE, "speed": 1}, "speed: not an option of an IK job"),
])
def test_ik_job_validation(cogiro, options, message):
    with pytest.raises(InputError, match=message):
        IkJob.from_options(cogiro, options)


def test_sagging_models_need_the_linear_density():
    robot = robot_from_dict({"format": 1, "name": "t", "dof": 6, "cable": [
        {"base": [i, 0, 3], "platform": [0, i, 0]} for i in range(6)]})
    with pytest.raises(RobotFileError, match="cable 1: mass_per_length"):
        IkJob.from_options(robot, {"pose": POSE, "model": "parabolic"})


def test_stiffness_key_is_validated():
    base = {"format": 1, "name": "t", "dof": 6, "cable": [{"base": [0, 0, 3], "platform": [0, 0, 0]}]}
    base["cable"][0]["stiffness"] = 0
    with pytest.raises(RobotFileError, match="cable 1: stiffness"):
        robot_from_dict(base)
    base["cable"][0]["stiffness"] = "2e5"
    assert robot_from_dict(base).cables[0].stiffness == 200000


@pytest.mark.parametrize("model", ["parabolic", "catenary"])
def test_cli_ik_cogiro(model, tmp_path, capsys):
    out = tmp_path / "ik.json"
    assert main(["ik", "cogiro", "--pose", "2,1,3,0,10,20", "--model", model, "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "certified yes" in text and "dbeta" in text and "complete: true" in text
    data = json.loads(out.read_text())
    assert data["model"] == model and len(data["solutions"][0]["cables"]) == 8
    assert all(c["sag_angle"] > 0 for c in data["solutions"][0]["cables"])


def test_cli_ik_bad_input_exits_2(capsys):
    assert main(["ik", "cogiro", "--pose", "2,1,3"]) == 2
    assert "--pose" in capsys.readouterr().err


def test_tension_limits_are_enforced_by_the_distribution(cogiro):
    """With t_min = 420 N the smallest-tension distribution holds cable 2 at its limit (an active
    bound of the QP); with parabolic cables the limit holds at the winch end. 480 N is infeasible."""
    import dataclasses

    import sympy

    def with_tmin(t):
        return dataclasses.replace(cogiro, cables=tuple(
            dataclasses.replace(c, tension=(sympy.Integer(t), sympy.Integer(5000))) for c in cogiro.cables))

    for model in ("straight", "parabolic"):
        res = inverse_kinematics(with_tmin(420), POSE, model, "min-norm")
        sol = res.solutions[0]
        assert res.stats["active_lower"] == [2] and sol.certified and not res.notes
        assert sol.cables[1].tension_a == pytest.approx(420.0, abs=1e-9)
        assert all(c.within_limits for c in sol.cables)
    res = inverse_kinematics(with_tmin(480), POSE, "straight", "min-norm")
    assert res.notes and not all(c.within_limits for c in res.solutions[0].cables)


@pytest.mark.parametrize("model", ["parabolic", "catenary"])
def test_float_mode_agrees_with_the_certified_solution(cogiro, cogiro_results, model):
    """certify=False: the same solution in floats (no proof, no enclosures), inside the certified box."""
    got = inverse_kinematics(cogiro, POSE, model, certify=False).solutions[0]
    ref = cogiro_results[model].solutions[0]
    assert not got.certified and got.exist is None and got.unknowns == ref.unknowns
    assert all(c.length_enclosure is None for c in got.cables)
    lo, hi = ref.exist
    tol = 1e-9 * (1 + np.abs(ref.x))
    assert np.all((np.array(lo) - tol <= got.x) & (got.x <= np.array(hi) + tol))
    for a, b in zip(got.cables, ref.cables):
        assert a.length == pytest.approx(b.length, rel=1e-12)
        assert a.sag_angle == pytest.approx(b.sag_angle, abs=1e-9)


def test_six_cable_catenary_has_no_float_mode():
    from test_ik_catenary import POSE as P6, below_robot

    with pytest.raises(InputError, match="certify"):
        inverse_kinematics(below_robot(), P6, "catenary", certify=False)
