"""The certified WFW with sagging cables (parabolic model, certify.wfw, PROBLEMS.md §7.2).

Soundness is checked independently of the interval code: poses sampled in INNER and OUTER boxes
are decided exactly with the same model. The test robot has 6 cables, so at each pose the chord
tensions are the solution of a 6 x 6 linear system (no optimization needed); the winch-end
tension is computed from the end force ``-tau u + (w L / 2) z`` directly, not from the
chord-tension bounds that the classifier uses.
"""
import math

import numpy as np
import pytest

from certify.jobs import WfwJob
from certify.wfw import WFWClassifier, wrench_box_vertices, wrench_matrix
from intervalcdpr.cables import GRAVITY
from intervalcdpr.errors import InputError
from intervalcdpr.paver import PavingVerdict
from intervalcdpr.robot import robot_from_dict

MASS = 0.5        # kg/m: heavy cables, so that the sag matters
TMIN, TMAX = 5.0, 150.0
WRENCH = "box: fx=[-5,5], fy=[-5,5], fz=-100"


def six_cable_robot(mass_per_length=MASS):
    """A suspended 6-cable robot (base 3 m high, radius 2 m; platform radius 0.4 m)."""
    cables = []
    for k in range(3):
        for s in (-1, 1):
            ab, ap = math.radians(120 * k + 20 * s), math.radians(120 * k + 60 * s)
            cables.append({"base": [round(2 * math.cos(ab), 4), round(2 * math.sin(ab), 4), 3.0],
                           "platform": [round(0.4 * math.cos(ap), 4), round(0.4 * math.sin(ap), 4), 0.0],
                           "tension": [TMIN, TMAX], "mass_per_length": mass_per_length})
    return robot_from_dict({"format": 1, "name": "six-sagging", "dof": 6, "cable": cables})


@pytest.fixture(scope="module")
def paving():
    robot = six_cable_robot()
    job = WfwJob.from_options(robot, {"wrench": WRENCH, "tension": f"{TMIN},{TMAX}", "cable_model": "parabolic",
                                      "domain": "x=[-0.6,0.6],y=[-0.6,0.6],z=[0.8,2.2]", "eps": 0.1})
    return robot, job, job.run()


def exact_verdict(robot, x, vertices):
    """Feasible (every vertex balanced with winch-end tensions in [TMIN, TMAX] and H >= 0), by the
    6 x 6 linear solve of the parabolic statics at each pose; also the distance to the limits."""
    W = wrench_matrix(robot, x)                                       # (N, 6, 6) unit chord wrenches
    a, b = robot.base_points(), robot.platform_points()
    B = x[:, None, :] + b[None]                                       # R = I
    d = B - a[None]                                                   # A -> B
    L = np.linalg.norm(d, axis=2)
    w = MASS * GRAVITY
    half = 0.5 * w * L                                                # (N, m)
    z = np.array([0, 0, 1.0])
    r = np.broadcast_to(b[None], d.shape)
    sag = -(half[..., None] * z)                                      # force of each half-weight
    wsag = np.concatenate([sag.sum(1), np.cross(r, sag).sum(1)], axis=1)     # (N, 6)
    ok = np.ones(len(x), bool)
    slack = np.full(len(x), np.inf)
    u = d / L[..., None]                                              # unit chord A -> B
    for v in vertices:
        tau = np.linalg.solve(W, (-v[None] - wsag)[..., None])[..., 0]    # W tau = -w_ext - w_sag
        FA = -tau[..., None] * u + half[..., None] * z                # force on the cable at A
        TA = np.linalg.norm(FA, axis=2)
        gap = np.minimum(np.minimum(TA - TMIN, TMAX - TA), tau)       # >= 0 iff admissible
        ok &= np.all(gap >= 0, axis=1)
        slack = np.minimum(slack, np.min(np.abs(gap), axis=1))
    return ok, slack


def sample(lo, hi, n, rng):
    k = rng.integers(0, len(lo), n)
    return lo[k] + (hi[k] - lo[k]) * rng.random((n, lo.shape[1]))


def test_parabolic_wfw_is_sound_on_10000_poses(paving):
    robot, job, pav = paving
    counts = pav.counts()
    assert counts["inner"] > 50 and counts["outer"] > 50
    rng = np.random.default_rng(7)
    V = job.vertices
    for kind, want in (("inner", True), ("outer", False)):
        lo, hi = getattr(pav, f"{kind}_lo"), getattr(pav, f"{kind}_hi")
        x = sample(lo, hi, 5000, rng)
        ok, slack = exact_verdict(robot, x, V)
        # a pose decided the wrong way beyond float noise is a soundness violation
        wrong = (ok != want) & (slack > 1e-7 * TMAX)
        assert not np.any(wrong), f"{kind}: {int(wrong.sum())} of {len(x)} sampled poses violate the verdict"


def test_sagging_changes_the_workspace(paving):
    """The half-weights and the winch-end limits move the boundary: some boxes certified with
    straight cables are OUTER with the cable weight, or the converse."""
    robot, job, pav = paving
    lo, hi = pav.inner_lo, pav.inner_hi
    straight = WFWClassifier(robot, TMIN, TMAX, job.vertices)
    sag = job.classifier()
    assert np.all(sag.classify(lo, hi) == PavingVerdict.INNER)
    x = sample(lo, hi, 2000, np.random.default_rng(1))
    ok_sag, _ = exact_verdict(robot, x, job.vertices)
    assert ok_sag.all()
    # the straight model disagrees somewhere in the domain: compare point verdicts on a grid
    g = np.stack(np.meshgrid(np.linspace(-1.4, 1.4, 15), np.linspace(-1.4, 1.4, 15), np.linspace(0.1, 2.7, 12)),
                 -1).reshape(-1, 3)
    vs, vp = straight.classify_points(g), sag.classify_points(g)
    assert np.any((vs == PavingVerdict.INNER) != (vp == PavingVerdict.INNER))


def test_straight_classifier_is_the_default():
    robot = six_cable_robot()
    V = wrench_box_vertices([-5, -5, -100, 0, 0, 0], [5, 5, -100, 0, 0, 0])
    a = WFWClassifier(robot, TMIN, TMAX, V)
    b = WFWClassifier(robot, TMIN, TMAX, V, cable_model="straight")
    x = np.array([[0.0, 0.0, 1.0], [0.5, -0.3, 2.0]])
    assert np.array_equal(a.classify(x - 0.05, x + 0.05), b.classify(x - 0.05, x + 0.05))
    assert a.fingerprint() == b.fingerprint()
    c = WFWClassifier(robot, TMIN, TMAX, V, cable_model="parabolic")
    assert c.fingerprint() != a.fingerprint()


@pytest.mark.parametrize("options, message", [
    ({"cable_model": "catenary"}, "--cable-model: the certified WFW takes straight or parabolic"),
    ({"cable_model": "wobbly"}, "--cable-model: expected straight or parabolic"),
    ({"cable_model": "parabolic", "test": "margin"}, "--cable-model: the parabolic model is certified with"),
])
def test_wfw_job_validates_the_cable_model(options, message):
    with pytest.raises(InputError, match=message):
        WfwJob.from_options(six_cable_robot(), {"wrench": WRENCH, "tension": "5,150", **options})


def test_parabolic_needs_the_linear_density():
    robot = robot_from_dict({"format": 1, "name": "t", "dof": 6, "cable": [
        {"base": [i, 0, 3], "platform": [0, i, 0]} for i in range(6)]})
    with pytest.raises(InputError, match="cable 1: mass_per_length"):
        WfwJob.from_options(robot, {"wrench": WRENCH, "tension": "5,150", "cable_model": "parabolic"})


def test_cli_wfw_cogiro_parabolic(tmp_path, capsys):
    from intervalcdpr.cli import main

    out = tmp_path / "w.npz"
    rc = main(["wfw", "cogiro", "--wrench", "box: fx=[-20,20], fy=[-20,20], fz=-893.28", "--tension", "100,5000",
               "--domain", "x=[-0.2,0.2],y=[-0.2,0.2],z=[2.2,2.6]", "--eps", "0.1", "--cable-model", "parabolic",
               "--out", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "inner" in text and "complete: true" in text
    import json
    side = json.loads(out.with_suffix(".json").read_text())
    assert side["parameters"]["cable_model"] == "parabolic"
    assert main(["wfw", "cogiro", "--wrench", "box: fz=-893.28", "--tension", "100,5000", "--cable-model",
                 "catenary"]) == 2
