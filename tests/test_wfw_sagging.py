"""The certified WFW with sagging cables (parabolic and catenary models, certify.wfw, PROBLEMS.md §7).

Soundness is checked independently of the interval code: poses sampled in INNER and OUTER boxes
are decided with the same model. The test robot has 6 cables, so at each pose the parabolic chord
tensions are the solution of a 6 x 6 linear system (no optimization needed); the winch-end
tension is computed from the end force ``-tau u + (w L / 2) z`` directly, not from the
chord-tension bounds that the classifier uses. The catenary statics are solved pointwise by
Newton's method in ``ln H`` from the parabola and from random starts
(:func:`certify.wfw_reference.catenary_statics`, floats, closed-form catenaries).
"""
import math

import numpy as np
import pytest

from certify.jobs import WfwJob
from certify.wfw_reference import catenary_statics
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


def exact_verdict(robot, x, vertices, mass=MASS):
    """Feasible (every vertex balanced with winch-end tensions in [TMIN, TMAX] and H >= 0), by the
    6 x 6 linear solve of the parabolic statics at each pose; also the distance to the limits."""
    W = wrench_matrix(robot, x)                                       # (N, 6, 6) unit chord wrenches
    a, b = robot.base_points(), robot.platform_points()
    B = x[:, None, :] + b[None]                                       # R = I
    d = B - a[None]                                                   # A -> B
    L = np.linalg.norm(d, axis=2)
    w = mass * GRAVITY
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


def test_catenary_check_sees_the_parabola_s_error(paving):
    """The catenary reference is not blind: with 0.5 kg/m cables, many poses of the parabolic model's
    OUTER boxes have admissible catenary tensions, with some cables hanging in deep sag (a state the
    parabola, first order in the weight, does not have)."""
    robot, job, pav = paving
    x = sample(pav.outer_lo, pav.outer_hi, 500, np.random.default_rng(5))
    taut, _ = catenary_statics(robot, x, job.vertices, TMIN, TMAX, starts=0, iterations=30)
    feasible, _ = catenary_statics(robot, x, job.vertices, TMIN, TMAX, starts=3, iterations=25)
    # none from the parabola's own tensions: the admissible catenaries found hang in deep sag
    assert not taut.any() and feasible.sum() > 50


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
    ({"cable_model": "wobbly"}, "--cable-model: expected straight, parabolic, catenary"),
    ({"cable_model": "parabolic", "test": "margin"}, "--cable-model: the parabolic model is certified with"),
    ({"cable_model": "catenary", "test": "margin"}, "--cable-model: the catenary model is certified with"),
])
def test_wfw_job_validates_the_cable_model(options, message):
    with pytest.raises(InputError, match=message):
        WfwJob.from_options(six_cable_robot(), {"wrench": WRENCH, "tension": "5,150", **options})


def test_parabolic_needs_the_linear_density():
    robot = robot_from_dict({"format": 1, "name": "t", "dof": 6, "cable": [
        {"base": [i, 0, 3], "platform": [0, i, 0]} for i in range(6)]})
    with pytest.raises(InputError, match="cable 1: mass_per_length"):
        WfwJob.from_options(robot, {"wrench": WRENCH, "tension": "5,150", "cable_model": "parabolic"})


@pytest.mark.parametrize("extra, message", [
    ({"mass_per_length": 0}, "cable 1: mass_per_length: the catenary model needs a positive"),
    ({"mass_per_length": 0.1, "stiffness": 1e5}, "cable 1: stiffness: the certified catenary WFW is for inextensible"),
])
def test_catenary_needs_heavy_inextensible_cables(extra, message):
    robot = robot_from_dict({"format": 1, "name": "t", "dof": 6, "cable": [
        {"base": [i, 0, 3], "platform": [0, i, 0], **extra} for i in range(6)]})
    with pytest.raises(InputError, match=message):
        WfwJob.from_options(robot, {"wrench": WRENCH, "tension": "5,150", "cable_model": "catenary"})


CAT_DOMAIN = "x=[-0.3,0.3],y=[-0.3,0.3],z=[1.2,3.4]"     # up to above the winches (z = 3): OUTER there


@pytest.fixture(scope="module")
def catenary_paving():
    robot = six_cable_robot()
    job = WfwJob.from_options(robot, {"wrench": WRENCH, "tension": f"{TMIN},{TMAX}", "cable_model": "catenary",
                                      "domain": CAT_DOMAIN, "eps": 0.15})
    return robot, job, job.run()


def test_catenary_wfw_is_sound_on_10000_poses(catenary_paving):
    """7000 poses of INNER boxes each have catenary tensions within the limits for every vertex; none of
    3000 poses of OUTER boxes has any (the search starts from the parabola and from 3 random H,
    deep sag included)."""
    robot, job, pav = catenary_paving
    counts = pav.counts()
    assert counts["inner"] > 50 and pav.volumes()["outer"] > 0.05
    rng = np.random.default_rng(11)
    x = sample(pav.inner_lo, pav.inner_hi, 7000, rng)
    feasible, margin = catenary_statics(robot, x, job.vertices, TMIN, TMAX, starts=0, iterations=30)
    assert feasible.all(), f"inner: {int((~feasible).sum())} of {len(x)} poses without admissible tensions"
    x = sample(pav.outer_lo, pav.outer_hi, 3000, rng)
    feasible, margin = catenary_statics(robot, x, job.vertices, TMIN, TMAX, starts=3, iterations=25)
    assert not feasible.any(), f"outer: {int(feasible.sum())} of {len(x)} poses have admissible tensions"


def test_catenary_and_parabolic_agree_for_light_cables():
    """Light cables (0.02 kg/m, sag ratio r = w L / tau below 0.02 at mid-range tensions): the two
    models certify the same inner volume to 2 %, and no box is INNER for one model and OUTER for the
    other; the catenary's OUTER set is smaller (cables may hang in deep sag: downward pulls up to
    tmax), so its OUTER boxes are OUTER or undecided for the parabola."""
    robot = six_cable_robot(0.02)
    opts = {"wrench": WRENCH, "tension": f"{TMIN},{TMAX}", "domain": "x=[-0.5,0.5],y=[-0.5,0.5],z=[1.2,3.2]",
            "eps": 0.25}
    jobs = {m: WfwJob.from_options(robot, {**opts, "cable_model": m}) for m in ("parabolic", "catenary")}
    pav = {m: j.run() for m, j in jobs.items()}
    vin = {m: p.volumes()["inner"] for m, p in pav.items()}
    assert vin["catenary"] > 0 and abs(vin["catenary"] - vin["parabolic"]) <= 0.02 * vin["parabolic"]
    for a, b in (("parabolic", "catenary"), ("catenary", "parabolic")):
        clf = jobs[b].classifier()
        assert not np.any(clf.classify(pav[a].inner_lo, pav[a].inner_hi) == PavingVerdict.OUTER)
        assert not np.any(clf.classify(pav[a].outer_lo, pav[a].outer_hi) == PavingVerdict.INNER)
    assert pav["catenary"].counts()["outer"] > 0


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
    rc = main(["wfw", "cogiro", "--wrench", "box: fx=[-20,20], fy=[-20,20], fz=-893.28", "--tension", "100,5000",
               "--domain", "x=[-0.2,0.2],y=[-0.2,0.2],z=[2.2,2.6]", "--eps", "0.1", "--cable-model", "catenary"])
    assert rc == 0 and "complete: true" in capsys.readouterr().out
    assert main(["wfw", "planar4-crossed", "--wrench", "box: fx=0", "--tension", "1,2", "--cable-model",
                 "catenary"]) == 2
    # certificates of sagging-cable pavings over orientation boxes are refused before any computation
    # (docs/certificates.md; constant orientations: tests/test_wfw_sagging_certificate.py)
    cert = tmp_path / "c.json"
    assert main(["wfw", "cogiro", "--wrench", "box: fz=-893.28", "--tension", "100,5000", "--cable-model",
                 "catenary", "--orientation", "box:rx=[0,1],ry=[0,1],rz=[0,1]", "--certificate", str(cert)]) == 2
    assert "constant orientation" in capsys.readouterr().err and not cert.exists()


def test_catenary_enclosures_against_mpmath():
    """``catenary_shape_terms_enclosure`` and ``catenary_deviation_enclosure`` contain the exact values
    (mpmath at 60 digits, closed-form catenary); the force sets contain every admissible catenary of
    sampled spans of the box (H on a log grid, deep sag included) and the inner set holds only
    admissible ones."""
    import mpmath as mp

    from intervalcdpr.cables import (catenary_deviation_enclosure, catenary_force_sets_enclosure,
                                     catenary_shape_terms_enclosure, catenary_vertical_forces)

    mp.mp.dps = 60
    rng = np.random.default_rng(2)
    k = np.concatenate([np.geomspace(1e-6, 3.0, 40), rng.uniform(0, 3, 40)])
    (g1, g2) = catenary_shape_terms_enclosure(k, k)
    for i, kk in enumerate(k):
        K = mp.mpf(kk)
        assert g1[0][i] <= mp.coth(K) - 1 / K <= g1[1][i]
        assert g2[0][i] <= (mp.sinh(K) / K) ** 2 - 1 <= g2[1][i]
    for _ in range(300):
        xb, zb, w = rng.uniform(0.1, 10), rng.uniform(-8, 8), rng.uniform(0.1, 10)
        L = math.hypot(xb, zb)
        tau = rng.uniform(w * L / 6 * 1.0001, 50 * w * L)
        dA, dB = catenary_deviation_enclosure(*[(np.array(v), np.array(v)) for v in (xb, zb)], w,
                                              (np.array(tau), np.array(tau)))
        X, Z, Wm, T = map(mp.mpf, (xb, zb, w, tau))
        LL = mp.sqrt(X ** 2 + Z ** 2)
        H = T * X / LL
        kk = Wm * X / (2 * H)
        root = mp.sqrt(H ** 2 * mp.sinh(kk) ** 2 + (Wm * Z / 2) ** 2)
        assert dB[0] <= (Wm * Z / 2) * mp.coth(kk) + root - T * Z / LL - Wm * LL / 2 <= dB[1]
        assert dA[0] <= (Wm * Z / 2) * mp.coth(kk) - root - T * Z / LL + Wm * LL / 2 <= dA[1]
    inner = 0
    for _ in range(100):
        xb, zb, w = rng.uniform(0.5, 5), rng.uniform(-4, 4), rng.uniform(0.5, 5)
        tmin, tmax, dx = rng.uniform(0, 30), rng.uniform(60, 200), 0.02
        S = catenary_force_sets_enclosure((np.array(xb - dx), np.array(xb + dx)),
                                          (np.array(zb - dx), np.array(zb + dx)), w, tmin, tmax)
        x, z = xb + rng.uniform(-dx, dx, 20), zb + rng.uniform(-dx, dx, 20)
        H = np.geomspace(1e-2, tmax, 80)[:, None]
        L = np.hypot(x, z)
        VA, VB = catenary_vertical_forces(x, z, w, H)
        TA, tau = np.hypot(H, VA), H * L / x
        sig = VB - tau * z / L
        ok = np.isfinite(TA) & (tmin <= TA) & (TA <= tmax)
        in_taut = ((S.taut_tau[0] <= tau) & (tau <= S.taut_tau[1]) & (S.taut_sigma[0] <= sig)
                   & (sig <= S.taut_sigma[1]))
        in_deep = ((S.deep_tau[0] <= tau) & (tau <= S.deep_tau[1]) & (S.deep_sigma[0] <= sig)
                   & (sig <= S.deep_sigma[1]))
        assert np.all(~ok | in_taut | in_deep)
        if S.inner_ok:
            sel = (S.inner_lo[1] <= tau) & (tau <= S.inner_hi[0])
            inner += int(sel.sum())
            assert np.all(ok[sel]) and np.all((S.inner_sigma[0] <= sig[sel]) & (sig[sel] <= S.inner_sigma[1]))
    assert inner > 1000
