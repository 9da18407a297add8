"""Certificates of sagging-cable workspaces (wfw-paving kind_version 3, parabolic cables), re-proven in arb.

`wfw ROBOT --cable-model parabolic --certificate c.json` records the cable model and its data (each
cable's mass_per_length as in the robot file, gravity); `verify c.json` re-derives the half-weights and
the winch-end tension limits in arb from those data and the boxes. Tampering must be caught (exit 1),
malformed cable data named (exit 2), and the verifier's own verdicts are checked against the exact
6 x 6 parabolic statics at sampled poses, on the true data and on changed cable masses.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from certify.certificates import verify
from certify.wfw import WFWClassifier, wrench_matrix
from certify.wfw_reference import catenary_statics
from certify.wfw_certificate import WfwModel
from certify.wfw_certificate_writer import wfw_certificate
from intervalcdpr.cables import GRAVITY
from intervalcdpr.certificate import CertificateError
from intervalcdpr.cli import main
from intervalcdpr.robot import robot_from_dict

from certificate_checks import copy, enlarged_boxes_rejected, floats, not_proven
from test_wfw_sagging import MASS, TMAX, TMIN, WRENCH, exact_verdict, sample, six_cable_robot

DOMAIN = ([-0.6, -0.6, 0.8], [0.6, 0.6, 2.2])
DOMAIN_TEXT = "x=[-0.6,0.6],y=[-0.6,0.6],z=[0.8,2.2]"


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """The six-cable 0.5 kg/m robot's parabolic paving at eps 0.1, certified through the CLI."""
    return _certified(tmp_path_factory.mktemp("sag"), "parabolic", DOMAIN_TEXT, "0.1")


def _certified(tmp, model: str, domain: str, eps: str):
    """The six-cable robot written as a robot file, its ``model`` paving certified through the CLI:
    ``(robot, certificate, folder)``."""
    robot = six_cable_robot()
    spec = {"format": 1, "name": "six-sagging", "dof": 6,
            "cable": [{"base": [float(v) for v in c.base], "platform": [float(v) for v in c.platform],
                       "tension": [TMIN, TMAX], "mass_per_length": MASS} for c in robot.cables]}
    path = tmp / "six.json"
    path.write_text(json.dumps(spec))
    cert = tmp / "c.json"
    assert main(["wfw", str(path), "--wrench", WRENCH, "--tension", f"{TMIN},{TMAX}", "--cable-model", model,
                 "--domain", domain, "--eps", eps, "--certificate", str(cert), "--quiet"]) == 0
    return robot, json.loads(cert.read_text()), tmp


def run_verify(cert: dict, tmp, name: str) -> int:
    path = tmp / name
    path.write_text(json.dumps(cert))
    return main(["verify", str(path)])


def test_certificate_records_the_model_and_verifies(made, capsys):
    robot, cert, tmp = made
    assert cert["kind_version"] == 3
    assert cert["cables"]["model"] == "parabolic"
    assert cert["cables"]["mass_per_length"] == ["1/2"] * 6 and cert["cables"]["gravity"] == "981/100"
    assert cert["cables"]["stiffness"] == [None] * 6
    claims = [b["claim"] for b in cert["boxes"]]
    n_in, n_out = claims.count("inner"), claims.count("outer")
    assert n_in > 500 and n_out > 100 and cert["meta"]["left_out"] == {"inner": 0, "outer": 0}
    capsys.readouterr()
    assert run_verify(cert, tmp, "good.json") == 0
    text = capsys.readouterr().out
    assert "parabolic cables" in text
    assert f"inner: {n_in} of {n_in} boxes proven" in text and f"outer: {n_out} of {n_out} boxes proven" in text


def subset(cert: dict, k: int = 60) -> dict:
    """The certificate with its first ``k`` inner and ``k`` outer boxes (a faster check; no longer a
    cover of its domain, so the domain is dropped)."""
    out = copy(cert)
    out.pop("domain")
    out.pop("cover")
    out["boxes"] = ([b for b in cert["boxes"] if b["claim"] == "inner"][:k]
                    + [b for b in cert["boxes"] if b["claim"] == "outer"][:k])
    return out


def test_tampering_is_rejected(made, capsys):
    robot, full, tmp = made
    cert0 = subset(full)
    assert verify(cert0).ok
    # the model changed to straight: no cable weight, tension limits along the chord
    cert = copy(cert0)
    cert["cables"]["model"] = "straight"
    not_proven(cert, "inner")
    assert run_verify(cert, tmp, "straight.json") == 1
    # heavier cables
    cert = copy(cert0)
    cert["cables"]["mass_per_length"] = ["3"] * 6
    not_proven(cert, "inner")
    assert run_verify(cert, tmp, "mass.json") == 1
    # one cable massless
    cert = copy(cert0)
    cert["cables"]["mass_per_length"][0] = "0"
    not_proven(cert)
    # boxes enlarged to the whole domain
    enlarged_boxes_rejected(cert0, DOMAIN)
    # an OUTER box relabelled INNER (its proof kept, or an inner box's proof borrowed)
    for borrow in (False, True):
        cert = copy(cert0)
        donor = next(b for b in cert["boxes"] if b["claim"] == "inner" and "basis" in b["proof"])
        o = next(i for i, b in enumerate(cert["boxes"]) if b["claim"] == "outer")
        cert["boxes"][o]["claim"] = "inner"
        if borrow:
            cert["boxes"][o]["proof"] = donor["proof"]
        not_proven(cert, "inner")
        assert run_verify(cert, tmp, "relabel.json") == 1
    capsys.readouterr()


@pytest.mark.parametrize("mutate, field", [
    (lambda c: c["cables"].update(model="elastic"), "cables.model"),
    (lambda c: c["cables"].update(model="catenary"), "sigma"),        # parabolic leaves lack the sigma box
    (lambda c: c["cables"]["mass_per_length"].__setitem__(2, "-1/2"), "cables.mass_per_length[2]"),
    (lambda c: c["cables"]["mass_per_length"].pop(), "cables.mass_per_length"),
    (lambda c: c["cables"].update(gravity="-981/100"), "cables.gravity"),
    (lambda c: c["cables"].update(stiffness=["0"] * 6), "cables.stiffness[0]"),
    (lambda c: c.pop("cables"), "kind_version"),
    (lambda c: c.update(kind_version=1), "cables"),
])
def test_malformed_cable_data_names_the_field(made, capsys, mutate, field):
    robot, cert0, tmp = made
    cert = copy(cert0)
    cert["boxes"] = cert["boxes"][:3]
    mutate(cert)
    with pytest.raises(CertificateError) as exc:
        verify(cert)
    assert field in str(exc.value)
    capsys.readouterr()
    assert run_verify(cert, tmp, "malformed.json") == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and field in err


@pytest.mark.parametrize("text, mass", [("1/2", MASS), ("3", 3.0), ("0", 0.0)])
def test_verifier_agrees_with_the_exact_statics(made, text, mass):
    """Every box the verifier proves, with the recorded mass or a changed one, is right at sampled
    poses by the exact parabolic statics (6 x 6 solve, winch-end tension from the end force);
    poses within 1e-6 N of a limit are not counted."""
    robot, cert0, tmp = made
    cert = copy(cert0)
    cert["cables"]["mass_per_length"] = [text] * 6
    model = WfwModel(cert)
    vertices = np.array([floats(t) for t in cert["wrench"]["vertices"]])          # external wrenches
    rng = np.random.default_rng(19)
    proven = {"inner": [], "outer": []}
    for b in cert["boxes"]:
        lo, hi = floats(b["lo"]).tolist(), floats(b["hi"]).tolist()
        if not model.check(b["claim"], lo, hi, b["proof"], "box"):
            proven[b["claim"]].append((lo, hi))
    if mass == MASS:
        assert len(proven["inner"]) + len(proven["outer"]) == len(cert0["boxes"])
    else:       # the claims no longer all hold (measured: 327 and 568 of the 1045 inner boxes)
        assert 0 < len(proven["inner"]) < sum(b["claim"] == "inner" for b in cert0["boxes"])
    for claim, boxes in proven.items():
        if not boxes:
            continue
        lo, hi = np.array([b[0] for b in boxes]), np.array([b[1] for b in boxes])
        x = sample(lo, hi, 2000, rng)
        ok, slack = exact_verdict(six_cable_robot(mass), x, vertices, mass=mass)
        wrong = (ok != (claim == "inner")) & (slack > 1e-6)
        assert not wrong.any(), f"{claim}: {int(wrong.sum())} poses decided the other way"


def eight_cable_robot():
    """The six-cable robot with two more cables (from (0, +-2, 3) to (0, +-0.3, 0)): m > n, so that
    the inner leaves have free cables."""
    six = six_cable_robot()
    cables = [{"base": [float(v) for v in c.base], "platform": [float(v) for v in c.platform],
               "tension": [TMIN, TMAX], "mass_per_length": MASS} for c in six.cables]
    cables += [{"base": [0.0, s * 2.0, 3.0], "platform": [0.0, s * 0.3, 0.0], "tension": [TMIN, TMAX],
                "mass_per_length": MASS} for s in (1, -1)]
    return robot_from_dict({"format": 1, "name": "eight-sagging", "dof": 6, "cable": cables})


def lp_feasible_parabolic(robot, x, vertices, mass):
    """At each pose: every vertex balanced by parabolic chord tensions whose winch-end tension is in
    [TMIN, TMAX] (the anchors are below the winches, so those tensions form an interval: the roots of
    |F_A|^2 = t^2, |F_A|^2 = tau^2 - tau w zb + (w L / 2)^2 increasing in tau >= 0), by an LP
    maximizing the distance to the bounds (scipy HiGHS); returns that distance (< 0: infeasible)."""
    from scipy.optimize import linprog

    a, b = robot.base_points(), robot.platform_points()
    w = mass * GRAVITY
    m = len(a)
    E = np.zeros((m, 6))
    E[:, 2], E[:, 3], E[:, 4] = 1.0, b[:, 1], -b[:, 0]
    W = wrench_matrix(robot, x)
    out = np.full(len(x), np.inf)
    for i, xi in enumerate(x):
        d = xi + b - a                                                  # A -> B
        L, xb, zb = np.linalg.norm(d, axis=1), np.hypot(d[:, 0], d[:, 1]), d[:, 2]
        assert np.all(zb < 0)
        lo = np.maximum(0.0, 0.5 * (w * zb + np.sqrt(np.maximum(4 * TMIN ** 2 - (w * xb) ** 2, 0.0))))
        hi = 0.5 * (w * zb + np.sqrt(4 * TMAX ** 2 - (w * xb) ** 2))
        for v in vertices:
            target = -v + (0.5 * w * L) @ E
            # variables tau (m), s: max s with lo + s <= tau <= hi - s, W tau = target
            A_ub = np.block([[-np.eye(m), np.ones((m, 1))], [np.eye(m), np.ones((m, 1))]])
            res = linprog(np.r_[np.zeros(m), -1.0], A_ub=A_ub, b_ub=np.r_[-lo, hi],
                          A_eq=np.c_[W[i], np.zeros(6)], b_eq=target,
                          bounds=[(None, None)] * m + [(None, TMAX)], method="highs")
            out[i] = min(out[i], -res.fun if res.status == 0 else -np.inf)
    return out


def test_free_cables_against_an_lp(made):
    """Eight cables (two free per inner leaf): the writer's leaves on boxes of the six-cable paving
    are re-proven in arb (the classifier's facet test proves none of them at m = 8), and every pose
    sampled in a proven box is feasible by an independent LP with the exact winch-end bounds."""
    from types import SimpleNamespace

    robot, cert6, tmp = made
    rb = eight_cable_robot()
    boxes = [b for b in cert6["boxes"] if b["claim"] == "inner"][:120]
    lo = np.array([floats(b["lo"]) for b in boxes])
    hi = np.array([floats(b["hi"]) for b in boxes])
    vertices = np.array([floats(t) for t in cert6["wrench"]["vertices"]])
    clf = WFWClassifier(rb, TMIN, TMAX, vertices, cable_model="parabolic")
    empty = np.zeros((0, 3))
    pav = SimpleNamespace(inner_lo=lo, inner_hi=hi, outer_lo=empty, outer_hi=empty)
    cert, report = wfw_certificate(rb, clf, pav, {})
    cert = copy(cert)
    assert report["inner"][0] > 100 and all(len(b["proof"].get("free", [[0, 0]])[0]) == 2
                                            for b in cert["boxes"] if "basis" in b["proof"])
    v = verify(cert)
    assert v.ok, v.lines
    plo = np.array([floats(b["lo"]) for b in cert["boxes"]])
    phi = np.array([floats(b["hi"]) for b in cert["boxes"]])
    margin = lp_feasible_parabolic(rb, sample(plo, phi, 300, np.random.default_rng(8)), vertices, MASS)
    assert np.all(margin > 0), int(np.sum(margin <= 0))
    # the same leaves with heavier cables: not all hold
    cert["cables"]["mass_per_length"] = ["3"] * 8
    not_proven(cert, "inner")


# ----------------------------------------------------------------------------
# inextensible catenaries
# ----------------------------------------------------------------------------
CAT_DOMAIN = ([-0.3, -0.3, 1.2], [0.3, 0.3, 3.4])


@pytest.fixture(scope="module")
def catenary_made(tmp_path_factory):
    """The same robot's catenary paving (up to above the winches, where OUTER boxes are), through the CLI."""
    return _certified(tmp_path_factory.mktemp("cat"), "catenary", "x=[-0.3,0.3],y=[-0.3,0.3],z=[1.2,3.4]", "0.15")


def test_catenary_certificate_verifies_and_is_sound(catenary_made, capsys):
    """Every box is re-proven (exit 0), and poses sampled in the INNER boxes all have admissible catenaries
    for every vertex, those in the OUTER boxes none (float Newton in ln H, deep sag included:
    certify.wfw_reference.catenary_statics)."""
    robot, cert, tmp = catenary_made
    assert cert["kind_version"] == 3 and cert["cables"]["model"] == "catenary"
    claims = [b["claim"] for b in cert["boxes"]]
    n_in, n_out = claims.count("inner"), claims.count("outer")
    assert n_in > 300 and n_out >= 1 and cert["meta"]["left_out"] == {"inner": 0, "outer": 0}
    assert all("sigma" in b["proof"] for b in cert["boxes"] if "basis" in b["proof"])
    capsys.readouterr()
    assert run_verify(cert, tmp, "good.json") == 0
    text = capsys.readouterr().out
    assert "inextensible catenaries" in text
    assert f"inner: {n_in} of {n_in} boxes proven" in text and f"outer: {n_out} of {n_out} boxes proven" in text
    vertices = np.array([floats(t) for t in cert["wrench"]["vertices"]])
    rng = np.random.default_rng(7)
    for claim, n, starts in (("inner", 2000, 0), ("outer", 500, 3)):
        boxes = [b for b in cert["boxes"] if b["claim"] == claim]
        x = sample(np.array([floats(b["lo"]) for b in boxes]), np.array([floats(b["hi"]) for b in boxes]), n, rng)
        feasible, margin = catenary_statics(robot, x, vertices, TMIN, TMAX, starts=starts, iterations=30)
        assert feasible.all() if claim == "inner" else not feasible.any(), claim


def test_catenary_tampering_is_rejected(catenary_made, capsys):
    robot, full, tmp = catenary_made
    cert0 = subset(full)
    assert verify(cert0).ok
    # (the model changed to straight or parabolic is not caught on this robot: the catenary's INNER
    # and OUTER boxes are INNER and OUTER for those models too, so the claims still hold)
    for mutate in (lambda c: c["cables"].update(mass_per_length=["1"] * 6),
                   lambda c: c["cables"].update(mass_per_length=["1/5"] * 6)):
        cert = copy(cert0)
        mutate(cert)
        not_proven(cert, "inner")
        assert run_verify(cert, tmp, "tampered.json") == 1
    # the sigma boxes (Brouwer's) shrunk to their lower ends
    cert = copy(cert0)
    for b in cert["boxes"]:
        if "sigma" in b["proof"]:
            b["proof"]["sigma"] = [[lo, lo] for lo, _ in b["proof"]["sigma"]]
    not_proven(cert, "inner")
    enlarged_boxes_rejected(cert0, CAT_DOMAIN)
    capsys.readouterr()


@pytest.mark.parametrize("mutate, field", [
    (lambda c: c["cables"].update(stiffness=["100000"] * 6), "cables.stiffness[0]"),
    (lambda c: c["cables"]["mass_per_length"].__setitem__(1, "0"), "cables.mass_per_length[1]"),
    (lambda c: next(b for b in c["boxes"] if "basis" in b["proof"])["proof"].pop("sigma"), "sigma"),
])
def test_malformed_catenary_data_names_the_field(catenary_made, mutate, field):
    cert = copy(catenary_made[1])
    cert["boxes"] = [b for b in cert["boxes"] if "basis" in b["proof"]][:2]
    mutate(cert)
    with pytest.raises(CertificateError) as exc:
        verify(cert)
    assert field in str(exc.value)
