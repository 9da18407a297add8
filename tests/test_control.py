"""The control layer: Dallej's instantaneous inverse kinematics against finite differences of the
quasi-static IK, its interval enclosure against sampled points, the pose error and its interaction
matrix, the catenary plant, the servo loop (exponential, decoupled, deterministic) and the certified
tension feasibility along a trajectory."""
from __future__ import annotations

import numpy as np
import pytest

from control.kinematics import (CableRobotData, horizontal_forces_from_tangents, instantaneous_ik,
                                instantaneous_ik_enclosure, mean_distribution_forces, nearest_equilibrium_forces,
                                parabolic_geometry, parabolic_lengths)
from control.plant import CatenaryPlant
from control.poses import (cross, interaction_matrix, pose_error, rotation_exp, rotation_log, rotation_zyx,
                           zyx_angles)
from control.servo import (NO_NOISE, PAPER_DESIRED, PAPER_START, Noise, ServoRun, ServoSettings,
                           final_error_statistics, simulate_servo, trajectory_feasibility)
from intervalcdpr.cables import ParabolicCable
from intervalcdpr.errors import InputError
from intervalcdpr.robot import load_robot

ROBOT = load_robot("cogiro")
DATA = CableRobotData.from_robot(ROBOT)


def _poses(n, seed=0):
    """Poses spread over CoGiRo's workspace (the home pose is (0, 0, 2))."""
    rng = np.random.default_rng(seed)
    out = [(np.array([2.0, 1.0, 3.0]), (0.0, 10.0, 20.0))]
    while len(out) < n:
        out.append((np.array([0.0, 0.0, 2.0]) + rng.uniform(-1, 1, 3) * [3.0, 2.0, 0.8],
                    tuple(rng.uniform(-12, 12, 3))))
    return out


def _fd_matrix(p, R, H0, h, load):
    """Central differences of the quasi-static IK (eq 7 lengths, horizontal forces: the equilibrium
    nearest H0) along the six unit velocities tau = (v, omega) of E, base frame."""
    moment = None if load == "exact" else cross(R @ DATA.load_point, DATA.load_force)   # the paper's frozen wrench

    def lengths(s, tau):
        pp, RR = p + s * tau[:3], rotation_exp(s * tau[3:]) @ R
        return parabolic_lengths(DATA, pp, RR, nearest_equilibrium_forces(DATA, pp, RR, H0, moment))
    return np.column_stack([(lengths(h, e) - lengths(-h, e)) / (2 * h) for e in np.eye(6)])


@pytest.mark.parametrize("load", ["paper", "exact"])
def test_instantaneous_ik_matches_finite_differences(load):
    """D_a is the first-order model of the quasi-static IK: the error of central differences falls as
    h^2 (x100 for h / 10) down to 1e-8 of |D_a|, at 6 poses; that resolves the part of D_a due to the
    sag (D_a - D_L, about 1e-3) to 1e-5 of itself."""
    for p, ang in _poses(6):
        R = rotation_zyx(ang)
        H0 = mean_distribution_forces(DATA, p, R)
        fd = {h: _fd_matrix(p, R, H0, h, load) for h in (1e-3, 1e-4)}
        # the cable planes from the chords, and from the tangents at A (eqs 1, 13-17: the paper's route)
        for tangents in (None, _tangents(p, R, H0)):
            model = instantaneous_ik(DATA, p, R, H0, tangents, load=load)
            scale = np.abs(model.D_a).max()
            err = [np.abs(fd[h] - model.D_a).max() / scale for h in (1e-3, 1e-4)]
            assert err[1] < 1e-8, err
            assert 30 < err[0] / err[1] < 300, err               # second order
            sag = np.abs(model.D_a - model.D_L).max() / scale
            assert sag > 1e-4 and err[1] < 1e-4 * sag
            assert np.abs(model.D_B[:, 1]).max() < 1e-12          # B stays in the cable plane


def _tangents(p, R, H):
    """Unit tangents at the A_i of the parabolic cables, from A into the cable."""
    d, L, X, Z, _ = parabolic_geometry(DATA, p, R)
    slope_a = ParabolicCable(float(DATA.weight[0])).state(X, Z, H).slope_a
    t = np.column_stack([d[:, 0] / X, d[:, 1] / X, slope_a])
    return t / np.linalg.norm(t, axis=1, keepdims=True)


def test_load_model_matters():
    """The paper's constant external wrench (eq 21) is not the exact derivative when the load acts off
    E (CoGiRo: 0.26 m): its D_a misses the finite differences of the true statics by far more than
    their error."""
    p, ang = _poses(1)[0]
    R = rotation_zyx(ang)
    H0 = mean_distribution_forces(DATA, p, R)
    fd = _fd_matrix(p, R, H0, 1e-4, "exact")
    paper = instantaneous_ik(DATA, p, R, H0, load="paper").D_a
    exact = instantaneous_ik(DATA, p, R, H0, load="exact").D_a
    assert np.abs(fd - paper).max() > 1e3 * np.abs(fd - exact).max()


def test_float_ik_is_solvers_ik():
    """The float statics the model linearizes are those of ``intervalcdpr ik --model parabolic``."""
    from solvers.ik import inverse_kinematics

    res = inverse_kinematics(ROBOT, ["2", "1", "3", "0", "10", "20"], model="parabolic")
    cables = res.solutions[0].cables
    p, R = np.array([2.0, 1.0, 3.0]), rotation_zyx((0, 10, 20))
    H = mean_distribution_forces(DATA, p, R)
    assert np.allclose(H, [c.horizontal_force for c in cables], rtol=1e-12, atol=1e-9)
    assert np.allclose(parabolic_lengths(DATA, p, R, H), [c.length for c in cables], rtol=1e-14, atol=1e-12)
    # eq 39: the horizontal forces back from the winch-end tensions and the tangents at A
    t = np.array([c.tangent_a for c in cables])
    ta = np.array([c.tension_a for c in cables])
    assert np.allclose(horizontal_forces_from_tangents(DATA, p, R, t, ta), H, rtol=1e-12)


def test_horizontal_forces_from_parabolic_tangents():
    p, ang = _poses(2)[1]
    R = rotation_zyx(ang)
    H = mean_distribution_forces(DATA, p, R)
    _, _, X, Z, _ = parabolic_geometry(DATA, p, R)
    st = ParabolicCable(float(DATA.weight[0])).state(X, Z, H)
    t = _tangents(p, R, H)
    assert np.allclose(horizontal_forces_from_tangents(DATA, p, R, t, st.tension_a), H, rtol=1e-12)
    # a tangent given either way along the cable defines the same plane for D_a
    a = instantaneous_ik(DATA, p, R, H, t).D_a
    b = instantaneous_ik(DATA, p, R, H, -t).D_a
    c = instantaneous_ik(DATA, p, R, H).D_a
    assert np.allclose(a, b, atol=1e-14) and np.allclose(a, c, atol=1e-12)


@pytest.mark.parametrize("load", ["paper", "exact"])
def test_enclosure_contains_sampled_points(load):
    p0, a0 = np.array([1.0, 0.5, 2.5]), np.array([0.0, 5.0, 10.0])
    H0 = mean_distribution_forces(DATA, p0, rotation_zyx(a0))
    ep, ea, eh = 0.002, 0.05, 0.01
    lo, hi = instantaneous_ik_enclosure(DATA, p0 - ep, p0 + ep, np.column_stack([a0 - ea, a0 + ea]),
                                        H0 * (1 - eh), H0 * (1 + eh), load=load)
    assert np.all(np.isfinite(lo) & np.isfinite(hi))
    rng = np.random.default_rng(3)
    pts = [(p0, a0, H0)] + [(p0 + rng.uniform(-ep, ep, 3), a0 + rng.uniform(-ea, ea, 3),
                             H0 * rng.uniform(1 - eh, 1 + eh, 8)) for _ in range(200)]
    pts += [(p0 + ep * rng.choice([-1, 1], 3), a0 + ea * rng.choice([-1, 1], 3),
             H0 * (1 + eh * rng.choice([-1, 1], 8))) for _ in range(50)]     # corners
    for p, a, H in pts:
        D = instantaneous_ik(DATA, p, rotation_zyx(a), H, load=load).D_a
        assert np.all((lo <= D) & (D <= hi))
    # a point box is tight
    lo0, hi0 = instantaneous_ik_enclosure(DATA, p0, p0, np.column_stack([a0, a0]), H0, H0, load=load)
    D0 = instantaneous_ik(DATA, p0, rotation_zyx(a0), H0, load=load).D_a
    assert np.all((lo0 <= D0) & (D0 <= hi0)) and np.max(hi0 - lo0) < 1e-9


def test_enclosure_refuses_a_box_it_cannot_prove():
    p0, a0 = np.array([1.0, 0.5, 2.5]), np.array([0.0, 5.0, 10.0])
    H0 = mean_distribution_forces(DATA, p0, rotation_zyx(a0))
    with pytest.raises(ArithmeticError):
        instantaneous_ik_enclosure(DATA, p0 - 0.5, p0 + 0.5, np.column_stack([a0 - 5, a0 + 5]), H0 * 0.5, H0 * 2)


def test_rotations():
    rng = np.random.default_rng(5)
    for _ in range(20):
        ang = rng.uniform([-60, -80, -170], [60, 80, 170])
        R = rotation_zyx(ang)
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-15) and np.isclose(np.linalg.det(R), 1)
        assert np.allclose(zyx_angles(R), ang, atol=1e-9)
        u = rng.normal(size=3)
        tu = u / np.linalg.norm(u) * rng.uniform(0.01, 3.0)       # angle below pi
        assert np.allclose(rotation_log(rotation_exp(tu)), tu, atol=1e-10)


@pytest.mark.parametrize("translation", ["current", "fixed"])
def test_interaction_matrix_is_the_derivative_of_the_pose_error(translation):
    """s' = L_s ^m tau_m (eq 35) against central differences of s along platform-frame velocities."""
    rng = np.random.default_rng(6)
    p_star, R_star = np.array([2.0, 1.0, 3.0]), rotation_zyx((0, 10, 20))
    for _ in range(5):
        p, R = rng.normal(size=3), rotation_exp(rng.normal(size=3) * 0.5)
        s = pose_error(p, R, p_star, R_star, translation)
        L = interaction_matrix(s, R, translation)
        h = 1e-6
        for k in range(6):
            tau = np.eye(6)[k]                     # velocity of m in m: p' = R v, R' = R [omega]x

            def at(e):
                return pose_error(p + e * R @ tau[:3], R @ rotation_exp(e * tau[3:]), p_star, R_star, translation)
            assert np.allclose((at(h) - at(-h)) / (2 * h), L[:, k], atol=1e-8)


def test_plant_settles_in_equilibrium_near_the_pose():
    plant = CatenaryPlant(DATA, 1.2e6)
    p, R = np.array([2.0, 1.0, 3.0]), rotation_zyx((0, 10, 20))
    st = plant.start(p, R)
    # the parabola and the elastic catenary differ little at CoGiRo's sag: the platform barely moves
    assert np.linalg.norm(st.position - p) < 2e-3 and np.degrees(np.linalg.norm(rotation_log(R.T @ st.R))) < 0.05
    H = mean_distribution_forces(DATA, st.position, st.R)
    assert np.allclose(st.Fx, H, rtol=0.05)
    # shortening every cable by 1 mm lifts the platform
    up = plant.settle(st.lengths - 1e-3, st.position, st.R, st.Fx, st.Fz)
    assert up.position[2] > st.position[2]
    with pytest.raises(RuntimeError):
        plant.settle(st.lengths + 2.0, st.position, st.R, st.Fx, st.Fz)     # far too long: no taut equilibrium


def _line_deviation(run: ServoRun) -> float:
    a, b = run.position[0], np.array(PAPER_DESIRED[0])
    u = (b - a) / np.linalg.norm(b - a)
    d = run.position - a
    return float(np.linalg.norm(d - np.outer(d @ u, u), axis=1).max())


def test_servo_converges_exponentially_and_decoupled():
    plant = CatenaryPlant(DATA, 1.2e6)
    st = ServoSettings(gain=0.6, period=0.1, duration=8.0)
    run = simulate_servo(plant, PAPER_START, PAPER_DESIRED, st, NO_NOISE, np.random.default_rng(0))
    assert run.completed
    rate = np.log(1 - st.gain * st.period) / st.period          # the sampled loop's decay
    et, eo = np.linalg.norm(run.error[:, :3], axis=1), np.linalg.norm(run.error[:, 3:], axis=1)
    kt = np.polyfit(run.time[5:60], np.log(et[5:60]), 1)[0]
    ko = np.polyfit(run.time[5:60], np.log(eo[5:60]), 1)[0]
    assert abs(kt / rate - 1) < 0.02 and abs(ko / rate - 1) < 0.02
    assert run.final_translation < 0.02 and run.final_rotation < 0.2
    # the paper's error ^m t_m* bends the path by decimetres; the fixed-frame error keeps it straight
    fixed = simulate_servo(plant, PAPER_START, PAPER_DESIRED, ServoSettings(gain=0.6, period=0.1, duration=8.0,
                                                                            translation="fixed"),
                           NO_NOISE, np.random.default_rng(0))
    assert _line_deviation(run) > 0.1 and _line_deviation(fixed) < 0.02


def test_servo_is_deterministic_with_a_seed():
    plant = CatenaryPlant(DATA, 1.2e6)
    st = ServoSettings(duration=2.0)
    a = simulate_servo(plant, PAPER_START, PAPER_DESIRED, st, Noise(), np.random.default_rng(7))
    b = simulate_servo(plant, PAPER_START, PAPER_DESIRED, st, Noise(), np.random.default_rng(7))
    c = simulate_servo(plant, PAPER_START, PAPER_DESIRED, st, Noise(), np.random.default_rng(8))
    assert np.array_equal(a.position, b.position) and not np.array_equal(a.position, c.position)


def test_statistics():
    runs = [ServoRun(np.zeros(1), np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 6)), np.zeros((1, 8)),
                     np.zeros((1, 8)), t, o, ok) for t, o, ok in ((0.001, 0.1, True), (0.003, 0.3, True),
                                                                  (1.0, 1.0, False))]
    s = final_error_statistics(runs)
    assert s["runs"] == 3 and s["completed"] == 2
    assert np.allclose(s["translation_mm"], (2.0, np.sqrt(2.0)))
    assert np.allclose(s["orientation_deg"], (0.2, np.sqrt(0.02)))


def test_settings_are_validated():
    for kw in ({"gain": 0}, {"period": -1}, {"controller": "catenary"}, {"translation": "x"}, {"load": "x"},
               {"gain": 20.0, "period": 0.1}):
        with pytest.raises(InputError):
            ServoSettings(**kw)
    with pytest.raises(InputError):
        Noise(translation=-1)


def test_trajectory_feasibility_is_consistent_with_the_distribution():
    """Boxes proven feasible along a short servo run; at poses sampled in them the tension
    distribution of the IK (limits enforced) exists."""
    plant = CatenaryPlant(DATA, 1.2e6)
    run = simulate_servo(plant, PAPER_START, PAPER_DESIRED, ServoSettings(duration=1.0), NO_NOISE,
                         np.random.default_rng(0))
    boxes = trajectory_feasibility(ROBOT, run, splits=2)
    assert boxes[0].first == 0 and boxes[-1].last == len(run.position) - 1
    assert all(b.first == a.last + 1 for a, b in zip(boxes, boxes[1:]))
    feasible = [b for b in boxes if b.verdict == "feasible"]
    assert len(feasible) >= len(boxes) - 1
    rng = np.random.default_rng(1)
    for b in feasible:
        for _ in range(3):
            p = rng.uniform(b.lo, b.hi)
            a = rng.uniform(b.angles_lo, b.angles_hi)
            mean_distribution_forces(DATA, p, rotation_zyx(a))       # raises if no distribution exists


def test_cli_servo_end_to_end(tmp_path, capsys):
    import json

    from intervalcdpr.cli import main

    out = tmp_path / "servo.json"
    assert main(["servo", "cogiro", "--runs", "1", "--duration", "1", "--seed", "3", "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "Dallej et al. Table III" in printed and "1 of 1 runs" in printed
    res = json.loads(out.read_text())
    assert res["table_iii"]["completed"] == 1 and res["seed"] == 3
    assert res["noiseless"]["completed"] and res["settings"]["duration"] == 1.0


@pytest.mark.parametrize("argv, field", [
    (["--runs", "-1"], "--runs"), (["--start", "1,2"], "--start"), (["--noise", "1,2"], "--noise"),
    (["--noise", "x"], "--noise"), (["--controller", "x"], "controller"), (["--gain", "20"], "gain"),
    (["--stiffness", "0"], "--stiffness"), (["--start", "0,0,9,0,0,0"], "--start"), (["--period", "nan"], "period"),
])
def test_cli_servo_bad_input(argv, field, capsys):
    from intervalcdpr.cli import main

    assert main(["servo", "cogiro", "--runs", "0", "--quiet"] + argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and field in err[0], err


@pytest.mark.parametrize("robot, field", [("berti2012-ex1", "6 cables"), ("ipanema1", "mass_per_length")])
def test_cli_servo_rejects_robots(robot, field, capsys):
    from intervalcdpr.cli import main

    assert main(["servo", robot, "--runs", "0", "--quiet"]) == 2
    assert field in capsys.readouterr().err
