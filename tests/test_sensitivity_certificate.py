"""Sensitivity-map certificates (kind sensitivity-paving): written from a map, re-proven in arb alone.

Tampering with the boxes, sigma_d, the anchors, the angle or the witnesses must be caught (exit 1);
malformed files give one error naming the field (exit 2). The verifier is also checked against an
independent float computation (own Jacobian from the robot file, own vertex enumeration, own signed
minors) at sample points of every box it accepts, on claims it did not write (random boxes, changed
sigma_d).
"""
from __future__ import annotations

import itertools
import json
import math
from fractions import Fraction

import numpy as np
import pytest

from certify.certificates import verify, verify_file
from certify.sensitivity import ControllableClassifier, SensitivityClassifier, sensitivity_map
from certify.sensitivity_certificate import PlanarSensitivityModel
from certify.sensitivity_certificate_writer import PlanarSensitivityWriter, sensitivity_certificate
from intervalcdpr.certificate import CertificateError, write_certificate
from intervalcdpr.cli import main
from intervalcdpr.paver import Paver
from intervalcdpr.robot import load_robot

from certificate_checks import copy, enlarged_boxes_rejected, floats, hexes, not_proven

R3 = load_robot("khalilpour2012-3rpr")
R4 = load_robot("khalilpour2012-4rpr")
RC = load_robot("planar4-crossed")
DOMAIN = (np.array([-1.25, -1.25]), np.array([1.25, 1.25]))


def make(robot, phi, index="point", norm="inf", sigma_d=0.35, domain=DOMAIN, eps=0.1, unit_legs=False,
         controllable=False):
    m = sensitivity_map(robot, phi, index, norm, sigma_d, domain, eps, unit_legs, controllable)
    cert, report = sensitivity_certificate(robot, m, meta={"note": "test"})
    return m, copy(cert), report


@pytest.fixture(scope="module")
def made():
    """The paper's 3-RPR at phi = 45 deg, point displacement, f = inf, sigma_d = 0.35 (FKS Fig. 2)."""
    return make(R3, 45)


def boxes_of(cert, claim, leaf=None):
    return [i for i, b in enumerate(cert["boxes"])
            if b["claim"] == claim and (leaf is None or leaf in b["proof"])]


# ----------------------------------------------------------------------------
# independent float reference (own Jacobian, own enumeration, own minors)
# ----------------------------------------------------------------------------

def ref_jacobian(robot, poses, phi_deg, unit=False):
    a = np.array([[float(v) for v in c.base] for c in robot.cables])
    b = np.array([[float(v) for v in c.platform] for c in robot.cables])
    t = math.radians(phi_deg)
    r = b @ np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]]).T
    n = poses[:, None, :] + r[None] - a[None]
    mom = r[None, :, 0] * n[..., 1] - r[None, :, 1] * n[..., 0]
    K = np.concatenate([n, mom[..., None]], axis=-1)
    return K / np.linalg.norm(n, axis=-1, keepdims=True) if unit else K


def ref_sigma(K, index, norm, tol=1e-9):
    N, m = K.shape[:2]
    out = np.zeros(N)
    for S in itertools.combinations(range(m), 3):
        rest = [i for i in range(m) if i not in S]
        KS = K[:, S, :]
        reg = np.abs(np.linalg.det(KS)) > 1e-12
        KS = np.where(reg[:, None, None], KS, np.eye(3))
        for s in itertools.product((1.0, -1.0), repeat=3):
            v = np.linalg.solve(KS, np.broadcast_to(np.array(s), (N, 3))[..., None])[..., 0]
            feas = reg.copy()
            if rest:
                feas &= np.all(np.abs(np.einsum("nij,nj->ni", K[:, rest, :], v)) <= 1 + tol, axis=1)
            q = (np.abs(v[:, 2]) if index == "rotation" else
                 np.abs(v[:, :2]).max(axis=1) if norm == "inf" else np.hypot(v[:, 0], v[:, 1]))
            out = np.maximum(out, np.where(feas, q, 0.0))
    return out


def ref_controllable(K):
    A = np.swapaxes(K, 1, 2)
    D = np.stack([(-1) ** k * np.linalg.det(np.delete(A, k, axis=2)) for k in range(4)], axis=1)
    return (D > 0).all(axis=1) | (D < 0).all(axis=1)


def ref_criterion(robot, pts, cert):
    """Float criterion at points (None where too close to sigma_d to tell)."""
    crit = cert["criterion"]
    phi = float.fromhex(cert["orientation"]["phi_deg"])
    sens = crit["sensitivity"]
    ok = np.ones(len(pts), bool)
    unsure = np.zeros(len(pts), bool)
    if sens is not None:
        K = ref_jacobian(robot, pts, phi, sens["unit_legs"])
        s = ref_sigma(K, sens["index"], sens["norm"])
        sd = float.fromhex(sens["sigma_d"])
        ok &= s <= sd
        unsure |= np.abs(s - sd) < 1e-9 * max(1.0, sd)
    if crit["controllable"]:
        ok &= ref_controllable(ref_jacobian(robot, pts, phi))
    return ok, unsure


def check_samples(robot, cert, boxes, rng, per_box=12):
    """Every sample point of every given box agrees with its claim (float reference)."""
    checked = 0
    for b in boxes:
        lo, hi = floats(b["lo"]), floats(b["hi"])
        pts = np.vstack([lo, hi, [lo[0], hi[1]], [hi[0], lo[1]], lo + (hi - lo) * rng.random((per_box, 2))])
        ok, unsure = ref_criterion(robot, pts, cert)
        want = b["claim"] == "inner"
        assert np.all((ok == want) | unsure), (b["claim"], b["lo"], b["hi"])
        checked += len(pts)
    return checked


# ----------------------------------------------------------------------------
# the paper's case verifies
# ----------------------------------------------------------------------------

def test_certificate_verifies_with_counts(made):
    m, cert, report = made
    c = m.paving.counts()
    assert c["inner"] > 20 and c["outer"] > 20
    assert report == {"inner": [c["inner"]] * 2, "outer": [c["outer"]] * 2}
    assert cert["meta"]["left_out"] == {"inner": 0, "outer": 0}
    v = verify(cert)
    text = "\n".join(v.lines)
    assert v.ok, text
    assert f"inner: {c['inner']} of {c['inner']} boxes proven" in text
    assert f"outer: {c['outer']} of {c['outer']} boxes proven" in text
    assert f"proven area {m.paving.volumes()['inner']:.6g} m^2" in text
    assert cert["kind"] == "sensitivity-paving" and cert["kind_version"] == 1
    assert cert["robot"]["base"][0] == ["0", "1"] and cert["orientation"]["phi_deg"] == (45.0).hex()
    assert cert["criterion"]["sensitivity"] == {"index": "point", "norm": "inf", "unit_legs": False,
                                                "sigma_d": (0.35).hex()}
    assert cert["meta"]["note"] == "test" and cert["meta"]["eps"] == 0.1


def test_accepted_boxes_agree_with_float_reference(made):
    m, cert, _ = made
    assert check_samples(R3, cert, cert["boxes"], np.random.default_rng(0)) > 3000


@pytest.mark.parametrize("sigma_d, claim", [(0.33, "inner"), (0.37, "outer")])
def test_verifier_agrees_with_float_reference_on_changed_sigma_d(made, sigma_d, claim):
    """Claims the verifier still accepts under another sigma_d hold there (float reference at samples)."""
    cert = copy(made[1])
    cert["criterion"]["sensitivity"]["sigma_d"] = float(sigma_d).hex()
    model = PlanarSensitivityModel(cert)
    held, failed = [], 0
    for b in cert["boxes"]:
        if b["claim"] != claim:
            continue
        if model.check(claim, floats(b["lo"]).tolist(), floats(b["hi"]).tolist(), b["proof"], "t"):
            failed += 1
        else:
            held.append(b)
    assert len(held) > 5 and failed > 5          # the change matters, and some claims survive it
    check_samples(R3, cert, held, np.random.default_rng(1))


@pytest.mark.parametrize("robot, phi, kw", [
    (R3, 45, {}),
    (R3, 45, {"index": "rotation", "sigma_d": 0.3}),
    (R3, 45, {"norm": "2"}),
    (R3, 45, {"unit_legs": True, "sigma_d": 1.5}),
    (R4, 30, {"sigma_d": 0.3}),
    (RC, 30, {"sigma_d": 0.42, "controllable": True}),
])
def test_verifier_on_random_boxes_agrees_with_float_reference(robot, phi, kw):
    """Random boxes the writer never saw, claimed both ways: whatever the verifier accepts holds."""
    clf = SensitivityClassifier(robot, phi, kw.get("index", "point"), kw.get("norm", "inf"),
                                kw.get("sigma_d", 0.35), kw.get("unit_legs", False), kw.get("controllable", False))
    empty = type("P", (), {"inner_lo": np.zeros((0, 2)), "inner_hi": np.zeros((0, 2)),
                           "outer_lo": np.zeros((0, 2)), "outer_hi": np.zeros((0, 2))})()
    cert, _ = sensitivity_certificate(robot, clf, empty)
    model = PlanarSensitivityModel(cert)
    writer = PlanarSensitivityWriter(clf.kin, clf.index, clf.norm)
    rng = np.random.default_rng(3)
    c = np.vstack([rng.uniform(-0.5, 0.5, (75, 2)), rng.uniform(-1.8, 1.8, (75, 2))])
    w = rng.uniform(0.005, 0.15, (150, 1))
    lo, hi = c - w, c + w
    makers = [writer.outer_witness, writer.outer_vertex] + ([writer.outer_uncontrollable] if clf.controllable else [])
    accepted = {"inner": [], "outer": []}
    for i in range(len(lo)):
        box = {"lo": hexes(lo[i]), "hi": hexes(hi[i])}
        if not model.check("inner", lo[i].tolist(), hi[i].tolist(), {"recompute": True}, "t"):
            accepted["inner"].append(dict(box, claim="inner"))
        for mk in makers:
            pr = mk(lo[i:i + 1], hi[i:i + 1])[0]
            if not model.check("outer", lo[i].tolist(), hi[i].tolist(), pr, "t"):
                accepted["outer"].append(dict(box, claim="outer"))
    assert accepted["outer"] and accepted["inner"]            # both claims are exercised
    check_samples(robot, cert, accepted["inner"] + accepted["outer"], rng, per_box=8)


@pytest.mark.parametrize("robot, phi, index, norm, unit", [
    (R3, 45, "point", "inf", False), (R3, 45, "rotation", "inf", False), (R3, 45, "point", "2", True),
    (R4, 30, "point", "2", False), (RC, 30, "point", "inf", False), (RC, 0, "rotation", "inf", True),
])
def test_upper_bound_encloses_float_sigma(robot, phi, index, norm, unit):
    """The verifier's upper bound of sigma over random boxes is >= the float sigma at sample points."""
    from flint import arb

    from certify.sensitivity_certificate import SENS_PREC
    from intervalcdpr.rigorous import working_precision

    clf = SensitivityClassifier(robot, phi, index, norm, 1.0, unit)
    empty = type("P", (), {"inner_lo": np.zeros((0, 2)), "inner_hi": np.zeros((0, 2)),
                           "outer_lo": np.zeros((0, 2)), "outer_hi": np.zeros((0, 2))})()
    model = PlanarSensitivityModel(sensitivity_certificate(robot, clf, empty)[0])
    rng = np.random.default_rng(6)
    finite = 0
    for _ in range(120):
        c, w = rng.uniform(-2, 2, 2), rng.uniform(0.01, 0.5)
        with working_precision(SENS_PREC):
            u = model.sigma_upper([arb(a).union(arb(b)) for a, b in zip(c - w, c + w)])
        if u is None or not u.is_finite():
            continue
        finite += 1
        pts = c - w + 2 * w * rng.random((100, 2))
        s = ref_sigma(ref_jacobian(robot, pts, phi, unit), index, norm)
        assert s.max() <= float(u) * (1 + 1e-9), (c, w, s.max(), float(u))
    assert finite > 30


def _contains(ball, values, tol=1e-9):
    lo, hi = float(ball.lower()), float(ball.upper())
    return bool(np.all((values >= lo - tol * (1 + abs(lo))) & (values <= hi + tol * (1 + abs(hi)))))


@pytest.mark.parametrize("robot, phi, unit", [(R4, 30, False), (R4, 30, True), (RC, 30, False), (RC, 10, True)])
def test_enclosures_contain_float_values(robot, phi, unit):
    """Candidate vertices, row products and signed minors enclosed by the verifier over random boxes
    contain the float values at sample points (own Jacobian, own solve, own determinants)."""
    from flint import arb

    from certify.sensitivity_certificate import SENS_PREC, SENS_SIGNS
    from intervalcdpr.rigorous import working_precision

    clf = SensitivityClassifier(robot, phi, "point", "inf", 1.0, unit, controllable=robot is RC)
    empty = type("P", (), {"inner_lo": np.zeros((0, 2)), "inner_hi": np.zeros((0, 2)),
                           "outer_lo": np.zeros((0, 2)), "outer_hi": np.zeros((0, 2))})()
    model = PlanarSensitivityModel(sensitivity_certificate(robot, clf, empty)[0])
    rng = np.random.default_rng(7)
    signs = np.array(SENS_SIGNS, float)
    n_vert = n_min = 0
    for _ in range(40):
        c, w = rng.uniform(-1.8, 1.8, 2), rng.uniform(0.01, 0.3)
        pts = c - w + 2 * w * rng.random((30, 2))
        pts = np.vstack([pts, c - w, c + w])
        K = ref_jacobian(robot, pts, phi, unit)
        with working_precision(SENS_PREC):
            X = [arb(a).union(arb(b)) for a, b in zip(c - w, c + w)]
            J = model.jacobian(X)
            if J is None:
                continue
            M = [x.mid() for x in X]
            Jm, delta = model.jacobian(M), [x - q for x, q in zip(X, M)]
            for S in itertools.combinations(range(4), 3):
                vert = model.vertices(S, SENS_SIGNS, J, Jm, delta)
                if vert is None:
                    continue
                V = np.linalg.solve(K[:, list(S)][:, None], np.broadcast_to(signs, (len(pts), 4, 3))[..., None])[..., 0]
                w_ = [i for i in range(4) if i not in S][0]
                T = np.einsum("nj,ncj->nc", K[:, w_], V)
                for col in range(4):
                    for j in range(3):
                        assert _contains(vert[0][j][col], V[:, col, j]), (c, w, S, col, j)
                    assert _contains(model.row_product(w_, col, J, Jm, vert, delta), T[:, col]), (c, w, S, col)
                n_vert += 1
            if robot is RC:
                A = np.swapaxes(ref_jacobian(robot, pts, phi), 1, 2)
                D = [(-1) ** k * np.linalg.det(np.delete(A, k, axis=2)) for k in range(4)]
                for k, ball in enumerate(model.minors(X)):
                    assert _contains(ball, D[k]), (c, w, k)
                n_min += 1
    assert n_vert > 40 and (n_min > 30 or robot is not RC)


def test_arb_solve_encloses_every_matrix_of_the_ball():
    from flint import arb, arb_mat

    from certify.sensitivity_certificate import arb_solve

    rng = np.random.default_rng(8)
    proven = 0
    for _ in range(60):
        A0 = rng.normal(size=(3, 3))
        r = rng.uniform(0, 0.3) * np.abs(A0) + 0.01
        B0 = rng.normal(size=(3, 2))
        A = arb_mat([[arb(A0[i, j] - r[i, j]).union(arb(A0[i, j] + r[i, j])) for j in range(3)] for i in range(3)])
        B = arb_mat([[arb(B0[i, j]) for j in range(2)] for i in range(3)])
        X = arb_solve(A, B)
        if X is None:
            continue
        proven += 1
        for _ in range(40):
            Ai = A0 + r * rng.choice([-1.0, 1.0], size=(3, 3)) * rng.random((3, 3)) ** 0.2
            Xi = np.linalg.solve(Ai, B0)
            for i in range(3):
                for j in range(2):
                    assert _contains(X[i, j], Xi[i, j:j + 1]), (A0, r, Ai)
    assert proven > 20


# ----------------------------------------------------------------------------
# other options
# ----------------------------------------------------------------------------

@pytest.mark.parametrize("robot, phi, kw, need_outer_kinds", [
    (R3, 45, {"index": "rotation", "sigma_d": 0.28}, ()),
    (R3, 45, {"norm": "2"}, ()),
    (R3, 45, {"unit_legs": True, "sigma_d": 1.5, "domain": ([-3.0, -3.0], [3.0, 3.0]), "eps": 0.2}, ()),
    (R4, 30, {"sigma_d": 0.3}, ()),                                                      # redundant (m = 4)
    (RC, 30, {"sigma_d": 0.42, "domain": ([-1.9, -1.9], [1.9, 1.9]), "eps": 0.2, "controllable": True},
     ("uncontrollable", "witness")),                                                     # FKS
])
def test_other_options_verify(robot, phi, kw, need_outer_kinds):
    kw = dict(kw)
    if "domain" in kw:
        kw["domain"] = tuple(np.array(d) for d in kw["domain"])
    m, cert, report = make(robot, phi, **kw)
    c = m.paving.counts()
    assert c["inner"] + c["outer"] > 20
    left = cert["meta"]["left_out"]
    assert left["inner"] + left["outer"] <= 0.02 * (c["inner"] + c["outer"]), left
    assert report["inner"][1] == c["inner"] and report["outer"][1] == c["outer"]
    v = verify(cert)
    assert v.ok, "\n".join(v.lines)
    written = report["inner"][0] + report["outer"][0]
    assert f"{written} of {written} claims proven; all hold" in v.lines[-1]
    kinds = json.dumps([b["proof"] for b in cert["boxes"] if b["claim"] == "outer"])
    for k in need_outer_kinds:
        assert f'"{k}"' in kinds
    check_samples(robot, cert, cert["boxes"], np.random.default_rng(4), per_box=4)


def test_controllable_workspace_alone():
    clf = ControllableClassifier(RC, 30)
    pav = Paver(clf, 0.25).pave(np.array([-2.5, -2.5]), np.array([2.5, 2.5]))
    cert, report = sensitivity_certificate(RC, clf, pav)
    cert = copy(cert)
    assert cert["criterion"]["sensitivity"] is None and cert["criterion"]["controllable"] is True
    assert report == {"inner": [len(pav.inner_lo)] * 2, "outer": [len(pav.outer_lo)] * 2}
    assert len(pav.inner_lo) > 10 and len(pav.outer_lo) > 10
    assert verify(cert).ok
    check_samples(RC, cert, cert["boxes"], np.random.default_rng(5), per_box=4)
    # an inner box moved onto an uncontrollable one is rejected
    i, o = boxes_of(cert, "inner")[0], boxes_of(cert, "outer")[0]
    cert["boxes"][i]["lo"], cert["boxes"][i]["hi"] = cert["boxes"][o]["lo"], cert["boxes"][o]["hi"]
    cert["boxes"].pop(o)
    not_proven(cert, "inner")


def test_writer_refuses_what_it_cannot_express():
    spatial = load_robot("ipanema2")
    clf = SensitivityClassifier(R3, 45)
    empty = type("P", (), {"inner_lo": np.zeros((0, 2)), "inner_hi": np.zeros((0, 2)),
                           "outer_lo": np.zeros((0, 2)), "outer_hi": np.zeros((0, 2))})()
    with pytest.raises(ValueError, match="anchors differ"):
        sensitivity_certificate(R4, clf, empty)
    with pytest.raises(ValueError, match="paving"):
        sensitivity_certificate(R3, clf)
    empty3 = type("P", (), {"inner_lo": np.zeros((0, 3)), "inner_hi": np.zeros((0, 3)),
                            "outer_lo": np.zeros((0, 3)), "outer_hi": np.zeros((0, 3))})()
    with pytest.raises(ValueError, match="orientation box"):
        sensitivity_certificate(spatial, SensitivityClassifier(spatial, ((0.0, 1.0), 0.0, 0.0), sigma_d=1.0), empty3)
    with pytest.raises(ValueError, match="planar and spatial"):
        sensitivity_certificate(R3, SensitivityClassifier(spatial, (0.0, 0.0, 0.0), sigma_d=1.0), empty3)


# ----------------------------------------------------------------------------
# tampering
# ----------------------------------------------------------------------------

def test_inner_box_moved_into_outer_region_is_rejected(made):
    cert = copy(made[1])
    i, o = boxes_of(cert, "inner")[0], boxes_of(cert, "outer")[0]
    cert["boxes"][i]["lo"], cert["boxes"][i]["hi"] = cert["boxes"][o]["lo"], cert["boxes"][o]["hi"]
    cert["boxes"].pop(o)                        # no overlap: only the claim is wrong
    not_proven(cert, "inner")


def test_outer_box_moved_onto_the_origin_is_rejected(made):
    cert = copy(made[1])
    o = boxes_of(cert, "outer")[0]
    cert["boxes"] = [cert["boxes"][o]]          # sigma(0, 0) = 0.305 <= 0.35
    cert["boxes"][0]["lo"], cert["boxes"][0]["hi"] = hexes([-0.01, -0.01]), hexes([0.01, 0.01])
    not_proven(cert, "outer")


def test_enlarged_boxes_are_rejected(made):
    cert = copy(made[1])
    i = boxes_of(cert, "inner")[0]
    lo, hi = floats(cert["boxes"][i]["lo"]), floats(cert["boxes"][i]["hi"])
    c, w = 0.5 * (lo + hi), hi - lo
    cert["boxes"] = [cert["boxes"][i]]
    cert["boxes"][0]["lo"], cert["boxes"][0]["hi"] = hexes(c - 8 * w), hexes(c + 8 * w)
    not_proven(cert, "inner")
    cert = copy(made[1])
    o = boxes_of(cert, "outer")[0]
    cert["boxes"] = [cert["boxes"][o]]
    cert["boxes"][0]["lo"], cert["boxes"][0]["hi"] = hexes(DOMAIN[0]), hexes(DOMAIN[1])
    not_proven(cert, "outer")


@pytest.mark.parametrize("sigma_d, claim", [(0.30, "inner"), (0.40, "outer")])
def test_changed_sigma_d_is_rejected(made, sigma_d, claim):
    cert = copy(made[1])
    cert["criterion"]["sensitivity"]["sigma_d"] = float(sigma_d).hex()
    not_proven(cert, claim)


def test_changed_index_norm_and_legs_are_rejected(made):
    for key, value in (("index", "rotation"), ("unit_legs", True)):
        cert = copy(made[1])
        cert["criterion"]["sensitivity"][key] = value
        not_proven(cert)


def test_changed_anchor_is_rejected(made):
    cert = copy(made[1])
    cert["robot"]["base"][0] = ["0", "6/5"]
    not_proven(cert)
    cert = copy(made[1])
    cert["robot"]["platform"][1] = ["-4", "-5/2"]
    not_proven(cert)


def test_changed_phi_is_rejected(made):
    cert = copy(made[1])
    cert["orientation"]["phi_deg"] = (30.0).hex()
    not_proven(cert)
    cert = copy(made[1])
    cert["orientation"]["phi_deg"] = (60.0).hex()
    not_proven(cert)


def test_forged_witnesses_are_rejected(made):
    cert = copy(made[1])
    o = boxes_of(cert, "outer", "witness")[0]
    w = floats(cert["boxes"][o]["proof"]["witness"])
    cert["boxes"][o]["proof"]["witness"] = hexes([w[1], w[0], -w[2]])
    not_proven(cert, "outer")
    cert = copy(made[1])
    cert["boxes"][o]["proof"]["witness"] = hexes(1e6 * w)      # scaling does not help (ratio test)
    assert verify(cert).ok
    cert["boxes"][o]["proof"]["witness"] = hexes([0.0, 0.0, 0.0])
    not_proven(cert, "outer")
    cert = copy(made[1])
    o = boxes_of(cert, "outer", "vertex")[0]
    pr = cert["boxes"][o]["proof"]["vertex"]
    pr["signs"] = [pr["signs"][0], -pr["signs"][1], -pr["signs"][2]]
    not_proven(cert, "outer")


@pytest.fixture(scope="module")
def made4():
    """The redundant 4-RPR at phi = 30 deg, point displacement, f = inf, sigma_d = 0.3."""
    return make(R4, 30, sigma_d=0.3)


def test_no_vertex_witness_proves_an_inner_box_outer(made4):
    """Redundant case: every candidate vertex (all subsets, all signs), feasible or not, is refused as
    an outer witness on boxes where sigma <= sigma_d (the infeasible ones must be scaled back into P)."""
    m, cert, _ = made4
    model = PlanarSensitivityModel(cert)
    inner = [b for b in cert["boxes"] if b["claim"] == "inner"][:12]
    assert len(inner) == 12
    big = 0
    for b in inner:
        lo, hi = floats(b["lo"]), floats(b["hi"])
        c = 0.5 * (lo + hi)
        K = ref_jacobian(R4, c[None], 30)[0]
        for S in itertools.combinations(range(4), 3):
            for sg in itertools.product((1, -1), repeat=3):
                v = np.linalg.solve(K[list(S)], np.array(sg, float))
                big += np.abs(v[:2]).max() > 0.3           # an infeasible candidate with g > sigma_d
                pr = {"vertex": {"rows": list(S), "signs": list(sg)}}
                assert model.check("outer", lo.tolist(), hi.tolist(), pr, "t"), (b, pr)
    assert big > 0


def test_forged_uncontrollable_witness_is_rejected():
    clf = SensitivityClassifier(RC, 30, sigma_d=1.0, controllable=True)
    lo, hi = np.array([[-0.1, -0.1]]), np.array([[0.1, 0.1]])          # controllable there
    pav = type("P", (), {"inner_lo": np.zeros((0, 2)), "inner_hi": np.zeros((0, 2)),
                         "outer_lo": np.zeros((0, 2)), "outer_hi": np.zeros((0, 2))})()
    cert, _ = sensitivity_certificate(RC, clf, pav)
    model = PlanarSensitivityModel(copy(cert))
    assert model.check("inner", lo[0].tolist(), hi[0].tolist(), {"recompute": True}, "t") == ""
    for i, j in itertools.permutations(range(4), 2):
        assert "not proven" in model.check("outer", lo[0].tolist(), hi[0].tolist(), {"uncontrollable": [i, j]}, "t")
    bad = copy(cert)
    bad["criterion"]["controllable"] = False
    with pytest.raises(CertificateError, match="uncontrollable"):
        PlanarSensitivityModel(bad).check("outer", [0.0, 0.0], [0.1, 0.1], {"uncontrollable": [0, 1]}, "boxes[0].proof")


def test_duplicated_box_is_rejected(made):
    cert = copy(made[1])
    cert["boxes"].append(cert["boxes"][boxes_of(cert, "inner")[0]])
    v = verify(cert)
    assert not v.ok and any("overlap" in ln for ln in v.lines)


def test_split_proofs(made):
    cert = copy(made[1])
    i = boxes_of(cert, "outer", "witness")[0]
    box = cert["boxes"][i]
    lo, hi = floats(box["lo"]), floats(box["hi"])
    leaf = box["proof"]
    at = 0.5 * (lo[0] + hi[0])
    box["proof"] = {"split": 0, "at": float(at).hex(), "parts": [leaf, leaf]}
    assert verify(cert).ok                      # a proof of a box also holds on its halves
    box["proof"]["at"] = float(hi[0] + 1.0).hex()
    v = verify(cert)
    assert not v.ok and any("split point" in ln for ln in v.lines)


# ----------------------------------------------------------------------------
# malformed files
# ----------------------------------------------------------------------------

@pytest.mark.parametrize("mutate, field", [
    (lambda c: c.pop("criterion"), "criterion"),
    (lambda c: c.update(kind_version=3), "kind_version"),
    (lambda c: c["robot"].update(dof=6), "robot.dof"),
    (lambda c: c["robot"]["base"][0].__setitem__(0, "__import__('os')"), "robot.base[0][0]"),
    (lambda c: c["robot"]["base"][1].__setitem__(1, "q + 1"), "unknown name"),
    (lambda c: c["robot"]["platform"].pop(), "robot.base, robot.platform"),
    (lambda c: c["orientation"].update(phi_deg=45), "orientation.phi_deg"),
    (lambda c: c["criterion"]["sensitivity"].update(index="speed"), "criterion.sensitivity.index"),
    (lambda c: c["criterion"]["sensitivity"].update(norm="1"), "criterion.sensitivity.norm"),
    (lambda c: c["criterion"]["sensitivity"].update(unit_legs="no"), "criterion.sensitivity.unit_legs"),
    (lambda c: c["criterion"]["sensitivity"].update(sigma_d=(-0.35).hex()), "criterion.sensitivity.sigma_d"),
    (lambda c: c["criterion"]["sensitivity"].update(sigma_d="zz"), "criterion.sensitivity.sigma_d"),
    (lambda c: c["criterion"].update(sensitivity=None), "criterion.sensitivity"),
    (lambda c: c["criterion"].update(controllable=True), "criterion.controllable"),
    (lambda c: c["boxes"][0].update(lo=["zz", "0x1p0"]), "boxes[0].lo"),
    (lambda c: c["boxes"][0].update(hi=["0x1p0"]), "boxes[0].hi"),
    (lambda c: c["boxes"][0].update(claim="maybe"), "boxes[0].claim"),
    (lambda c: c["boxes"][0].pop("proof"), "boxes[0].proof"),
    (lambda c: c["boxes"][0].update(proof={"split": 7, "at": "0x0p+0", "parts": []}), "split"),
    (lambda c: c["boxes"][0].update(proof={"recompute": "yes"}), "boxes[0].proof"),
    (lambda c: c["boxes"][-1].update(proof={"guess": 1}), "boxes[" ),
    (lambda c: c["boxes"][-1].update(proof={"witness": ["0x1p0", "0x1p0"]}), "witness"),
    (lambda c: c["boxes"][-1].update(proof={"vertex": {"rows": [0, 0, 1], "signs": [1, 1, 1]}}), "vertex.rows"),
    (lambda c: c["boxes"][-1].update(proof={"vertex": {"rows": [0, 1, 2], "signs": [1, 2, 1]}}), "vertex.signs"),
    (lambda c: c["boxes"][-1].update(proof={"uncontrollable": [0, 1]}), "uncontrollable"),
])
def test_malformed_certificate_names_the_field(made, mutate, field):
    cert = copy(made[1])
    cert["boxes"].sort(key=lambda b: b["claim"] != "inner")    # boxes[0] inner, boxes[-1] outer
    mutate(cert)
    with pytest.raises(CertificateError) as exc:
        verify(cert)
    assert field in str(exc.value)


def test_cli_exit_codes(made, tmp_path, capsys):
    good = tmp_path / "good.json"
    write_certificate(str(good), made[1])
    assert main(["verify", str(good)]) == 0
    out = capsys.readouterr().out
    assert "sensitivity-paving of khalilpour2012-3rpr" in out and "all hold" in out
    bad = copy(made[1])
    bad["criterion"]["sensitivity"]["sigma_d"] = (0.3).hex()
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    assert main(["verify", str(tmp_path / "bad.json")]) == 1
    broken = copy(made[1])
    del broken["boxes"][0]["proof"]
    (tmp_path / "broken.json").write_text(json.dumps(broken))
    capsys.readouterr()
    assert main(["verify", str(tmp_path / "broken.json")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "boxes[0].proof" in err
    assert verify_file(str(good)).ok


def test_cli_sensitivity_certificate(tmp_path, capsys):
    """`intervalcdpr sensitivity ... --certificate` (once the CLI has the flag) writes a file that verifies."""
    path = tmp_path / "cert.json"
    argv = ["sensitivity", "khalilpour2012-3rpr", "--sigma-d", "0.35", "--orientation", "45",
            "--domain", "x=[-1.25,1.25],y=[-1.25,1.25]", "--eps", "0.1", "--certificate", str(path), "--quiet"]
    try:
        rc = main(argv)
    except SystemExit as exc:            # argparse without the flag
        rc = exc.code
    err = capsys.readouterr().err
    if rc == 2 and "--certificate" in err and not path.exists():
        pytest.skip("intervalcdpr sensitivity has no --certificate flag yet")
    assert rc == 0, err
    assert main(["verify", str(path)]) == 0
    out = capsys.readouterr().out
    assert "sensitivity-paving of khalilpour2012-3rpr" in out and "all hold" in out


# ----------------------------------------------------------------------------
# spatial robots (kind_version 2): ipanema1 (8 cables) and a 6-cable variant, f = inf
# ----------------------------------------------------------------------------

from test_sensitivity import IP6, POS, ROT, lp_sigma_inf, ref_jacobian6, vertex_sigma  # noqa: E402

IP8 = load_robot("ipanema1")
ANG6 = (-5.0, 0.0, 10.0)
DOM6 = (np.array([-0.9, -0.6, 0.4]), np.array([-0.3, 0.0, 1.0]))


def make6(robot=IP8, angles=ANG6, index="point", sigma_d=0.95, domain=DOM6, eps=0.1, unit_legs=False, norm="inf"):
    m = sensitivity_map(robot, angles, index, norm, sigma_d, domain, eps, unit_legs)
    cert, report = sensitivity_certificate(robot, m, meta={"note": "test"})
    return m, copy(cert), report


@pytest.fixture(scope="module")
def made6():
    """ipanema1 at (rx, ry, rz) = (-5, 0, 10) deg, point displacement, f = inf, sigma_d = 0.95."""
    return make6()


def empty6():
    z = np.zeros((0, 3))
    return type("P", (), {"inner_lo": z, "inner_hi": z, "outer_lo": z, "outer_hi": z})()


def ref_sigma6(robot, pts, cert):
    """Float sigma (vertex enumeration, own Jacobian) at points ``(N, 3)`` for the certificate's criterion."""
    sens = cert["criterion"]["sensitivity"]
    ang = [float.fromhex(t) for t in cert["orientation"]["angles_deg"]]
    K = ref_jacobian6(robot, pts, ang, sens["unit_legs"])
    return vertex_sigma(K)[sens["index"], sens["norm"]], K


def check_samples6(robot, cert, boxes, rng, per_box=10, lp_per_box=2):
    """Every sample point (corners and uniform points) of every given box agrees with its claim: by
    vertex enumeration at all points, and (f = inf) by the LP at ``lp_per_box`` points per box."""
    sd = float.fromhex(cert["criterion"]["sensitivity"]["sigma_d"])
    comps = POS if cert["criterion"]["sensitivity"]["index"] == "point" else ROT
    pts, want = [], []
    for b in boxes:
        lo, hi = floats(b["lo"]), floats(b["hi"])
        p = lo + (hi - lo) * rng.random((per_box, 3))
        p[0], p[1] = lo, hi
        pts.append(p)
        want.append(np.full(per_box, b["claim"] == "inner"))
    pts, want = np.concatenate(pts), np.concatenate(want)
    s, K = ref_sigma6(robot, pts, cert)
    unsure = np.abs(s - sd) < 1e-9 * max(1.0, sd)
    assert np.all(((s <= sd) == want) | unsure)
    if cert["criterion"]["sensitivity"]["norm"] != "inf":
        return len(pts)
    take = np.concatenate([np.arange(lp_per_box) + i * per_box for i in range(len(boxes))])
    lp, viol = lp_sigma_inf(K[take], comps)
    assert viol < 1e-9 and np.allclose(lp, s[take], rtol=1e-7, atol=1e-12)
    unsure = np.abs(lp - sd) < 1e-7 * max(1.0, sd)
    assert np.all(((lp <= sd) == want[take]) | unsure)
    return len(pts)


def test_spatial_certificate_verifies_with_counts(made6):
    m, cert, report = made6
    c = m.paving.counts()
    assert c["inner"] > 20 and c["outer"] > 10
    assert report == {"inner": [c["inner"]] * 2, "outer": [c["outer"]] * 2}
    assert cert["meta"]["left_out"] == {"inner": 0, "outer": 0}
    v = verify(cert)
    text = "\n".join(v.lines)
    assert v.ok, text
    assert "sensitivity-paving of ipanema1: 8 cables" in text
    assert f"inner: {c['inner']} of {c['inner']} boxes proven" in text
    assert f"outer: {c['outer']} of {c['outer']} boxes proven" in text
    assert f"proven volume {m.paving.volumes()['inner']:.6g} m^3" in text
    assert cert["kind"] == "sensitivity-paving" and cert["kind_version"] == 2 and cert["robot"]["dof"] == 6
    assert cert["orientation"]["angles_deg"] == hexes(ANG6)
    assert cert["robot"]["base"][0] == ["-9/5", "3/2", "2"]
    assert cert["criterion"] == {**cert["criterion"], "controllable": False,
                                 "sensitivity": {"index": "point", "norm": "inf", "unit_legs": False,
                                                 "sigma_d": (0.95).hex()}}
    leaves = json.dumps([b["proof"] for b in cert["boxes"]])
    assert '"subsets"' in leaves and '"witness"' in leaves


def test_spatial_accepted_boxes_agree_with_lp_and_vertex_reference(made6):
    _, cert, _ = made6
    assert check_samples6(IP8, cert, cert["boxes"], np.random.default_rng(10)) > 1000


def test_planar_file_read_as_version_2(made):
    cert = copy(made[1])
    cert["kind_version"] = 2                 # version 2 reads planar maps unchanged
    assert verify(cert).ok


@pytest.mark.parametrize("robot, angles, kw", [
    (IP8, ANG6, {}),
    (IP8, (5.0, -5.0, 10.0), {"index": "rotation", "sigma_d": 12.0}),
    (IP8, ANG6, {"unit_legs": True, "sigma_d": 2.3}),
    (IP6, (5.0, -5.0, 10.0), {"sigma_d": 1.5}),                                   # square K (m = 6)
    (IP8, ANG6, {"norm": "2", "sigma_d": 1.1}),                                   # f = 2: direction covers
    (IP8, ANG6, {"norm": "2", "unit_legs": True, "sigma_d": 2.3}),
])
def test_spatial_verifier_on_random_boxes_agrees_with_float_reference(robot, angles, kw):
    """Random boxes the writer never saw, claimed both ways with every leaf kind: whatever the verifier
    accepts holds at sample points (vertex enumeration and LP)."""
    from certify.sensitivity_certificate import SpatialSensitivityModel
    from certify.sensitivity_certificate_writer import SpatialSensitivityWriter

    clf = SensitivityClassifier(robot, angles, kw.get("index", "point"), kw.get("norm", "inf"),
                                kw.get("sigma_d", 0.95), kw.get("unit_legs", False))
    cert, _ = sensitivity_certificate(robot, clf, empty6())
    model = SpatialSensitivityModel(cert)
    writer = SpatialSensitivityWriter(clf.kin, clf.index, clf.norm)
    rng = np.random.default_rng(11)
    c = rng.uniform([-1.0, -0.7, 0.4], [1.0, 0.7, 1.4], (60, 3))
    w = 10.0 ** rng.uniform(-2.3, -0.9, (60, 1))
    lo, hi = c - w, c + w
    accepted = {"inner": [], "outer": []}
    for i in range(len(lo)):
        box = {"lo": hexes(lo[i]), "hi": hexes(hi[i])}
        inner = [writer.inner_centre, writer.inner_corners] if clf.norm == "inf" else [writer.inner_cover]
        for claim, makers in (("inner", inner),
                              ("outer", [writer.outer_witness, writer.outer_vertex])):
            for mk in makers:
                if not model.check(claim, lo[i].tolist(), hi[i].tolist(), mk(lo[i:i + 1], hi[i:i + 1])[0], "t"):
                    accepted[claim].append(dict(box, claim=claim))
                    break
    assert len(accepted["inner"]) >= 3 and len(accepted["outer"]) >= 3, {k: len(v) for k, v in accepted.items()}
    check_samples6(robot, cert, accepted["inner"] + accepted["outer"], rng, per_box=8)


@pytest.mark.parametrize("robot, angles, kw", [
    (IP8, (5.0, -5.0, 10.0), {"index": "rotation", "sigma_d": 10.0}),
    (IP8, ANG6, {"unit_legs": True, "sigma_d": 1.5}),                             # outer boxes, unit legs
    (IP8, ANG6, {"unit_legs": True, "sigma_d": 2.3}),                             # inner boxes, unit legs
    (IP6, (5.0, -5.0, 10.0), {"sigma_d": 1.5, "domain": (np.array([-0.6, -0.5, 0.6]), np.array([0.6, 0.5, 1.4])),
                              "eps": 0.2}),
    (IP6, (5.0, -5.0, 10.0), {"norm": "2", "sigma_d": 1.5, "eps": 0.2,
                              "domain": (np.array([-0.6, -0.5, 0.6]), np.array([0.6, 0.5, 1.4]))}),
])
def test_spatial_other_options_verify(robot, angles, kw):
    m, cert, report = make6(robot, angles, **kw)
    c = m.paving.counts()
    assert c["inner"] + c["outer"] > 20
    assert cert["meta"]["left_out"] == {"inner": 0, "outer": 0}
    v = verify(cert)
    assert v.ok, "\n".join(v.lines)
    written = report["inner"][0] + report["outer"][0]
    assert written == c["inner"] + c["outer"] and f"{written} of {written} claims proven; all hold" in v.lines[-1]
    check_samples6(robot, cert, cert["boxes"], np.random.default_rng(12), per_box=4, lp_per_box=1)


def test_spatial_tampered_boxes_are_rejected(made6):
    _, good, _ = made6
    # an inner box moved onto an outer one (no overlap left)
    cert = copy(good)
    i, o = boxes_of(cert, "inner")[0], boxes_of(cert, "outer")[0]
    cert["boxes"][i]["lo"], cert["boxes"][i]["hi"] = cert["boxes"][o]["lo"], cert["boxes"][o]["hi"]
    cert["boxes"].pop(o)
    not_proven(cert, "inner")
    # an outer box moved onto an inner one
    cert = copy(good)
    i, o = boxes_of(cert, "inner")[0], boxes_of(cert, "outer")[0]
    cert["boxes"][o]["lo"], cert["boxes"][o]["hi"] = cert["boxes"][i]["lo"], cert["boxes"][i]["hi"]
    cert["boxes"].pop(i)
    not_proven(cert, "outer")
    enlarged_boxes_rejected(good, DOM6)
    # a duplicated box
    cert = copy(good)
    cert["boxes"].append(cert["boxes"][0])
    v = verify(cert)
    assert not v.ok and any("overlap" in ln for ln in v.lines)


@pytest.mark.parametrize("sigma_d, claim", [(0.85, "inner"), (1.1, "outer")])
def test_spatial_changed_sigma_d_is_rejected(made6, sigma_d, claim):
    cert = copy(made6[1])
    cert["criterion"]["sensitivity"]["sigma_d"] = float(sigma_d).hex()
    not_proven(cert, claim)


def test_spatial_changed_orientation_anchors_and_criterion_are_rejected(made6):
    good = made6[1]
    for angles in ([5.0, 0.0, 10.0], [-5.0, 10.0, 10.0], [-5.0, 0.0, 40.0]):
        cert = copy(good)
        cert["orientation"]["angles_deg"] = hexes(angles)
        not_proven(cert)
    for key, row in (("base", ["-9/5", "3/2", "1"]), ("platform", ["-1/5", "1/10", "0"])):
        cert = copy(good)
        cert["robot"][key][0] = row
        not_proven(cert)
    for key, value in (("index", "rotation"), ("unit_legs", True)):
        cert = copy(good)
        cert["criterion"]["sensitivity"][key] = value
        not_proven(cert)


def test_spatial_forged_witnesses_are_rejected(made6):
    from certify.sensitivity_certificate import SpatialSensitivityModel

    good = made6[1]
    o = boxes_of(good, "outer", "witness")[0]
    w = floats(good["boxes"][o]["proof"]["witness"])
    for forged in ([w[1], w[2], w[0], w[3], w[4], w[5]], [0.0] * 6, [w[0], w[1], w[2], 0.0, 0.0, 0.0]):
        cert = copy(good)
        cert["boxes"][o]["proof"]["witness"] = hexes(forged)
        not_proven(cert, "outer")
    cert = copy(good)
    cert["boxes"][o]["proof"]["witness"] = hexes(1e6 * w)          # scaling does not help: a ratio test
    assert verify(cert).ok
    # inner leaves with other subsets: each accepted one is sound (checked above); a bad choice fails
    cert = copy(good)
    model = SpatialSensitivityModel(cert)
    i = boxes_of(cert, "inner", "subsets")[0]
    b = cert["boxes"][i]
    lo, hi = floats(b["lo"]).tolist(), floats(b["hi"]).tolist()
    fails = 0
    for S in itertools.combinations(range(8), 6):
        fails += bool(model.check("inner", lo, hi, {"subsets": [list(S)] * 3}, "t"))
    assert fails > 10
    # a vertex witness with flipped signs on an inner box is refused
    for S in list(itertools.combinations(range(8), 6))[:6]:
        for sg in ([1, 1, 1, 1, 1, 1], [1, -1, 1, -1, 1, -1]):
            assert model.check("outer", lo, hi, {"vertex": {"rows": list(S), "signs": sg}}, "t")


@pytest.mark.parametrize("mutate, field", [
    (lambda c: c.update(kind_version=1), "robot.dof"),
    (lambda c: c["criterion"]["sensitivity"].update(norm="1"), "criterion.sensitivity.norm"),
    (lambda c: c["criterion"].update(controllable=True), "criterion.controllable"),
    (lambda c: c["criterion"].update(sensitivity=None), "criterion.sensitivity"),
    (lambda c: c["orientation"].update(angles_deg=["0x0p+0"] * 2), "orientation.angles_deg"),
    (lambda c: c["robot"]["platform"][0].pop(), "robot.platform[0]"),
    (lambda c: c["robot"].update(base=c["robot"]["base"][:5], platform=c["robot"]["platform"][:5]), "robot.base"),
    (lambda c: c["boxes"][0].update(lo=["0x0p+0"] * 2), "boxes[0].lo"),
    (lambda c: c["boxes"][0].update(proof={"recompute": True}), "boxes[0].proof"),
    (lambda c: c["boxes"][0].update(proof={"subsets": [[0, 1, 2, 3, 4, 5]] * 2}), "boxes[0].proof"),
    (lambda c: c["boxes"][0].update(proof={"subsets": [[0, 1, 2, 3, 4, 4]] * 3}), "subsets[0]"),
    (lambda c: c["boxes"][0].update(proof={"subsets": [[0, 1, 2, 3, 4, 8]] * 3}), "subsets[0]"),
    (lambda c: c["boxes"][-1].update(proof={"witness": ["0x1p+0"] * 3}), "witness"),
    (lambda c: c["boxes"][-1].update(proof={"vertex": {"rows": [0, 1, 2], "signs": [1, 1, 1]}}), "vertex.rows"),
    (lambda c: c["boxes"][-1].update(proof={"vertex": {"rows": [0, 1, 2, 3, 4, 5], "signs": [1] * 5}}),
     "vertex.signs"),
])
def test_spatial_malformed_certificate_names_the_field(made6, mutate, field):
    cert = copy(made6[1])
    cert["boxes"].sort(key=lambda b: b["claim"] != "inner")    # boxes[0] inner, boxes[-1] outer
    mutate(cert)
    with pytest.raises(CertificateError) as exc:
        verify(cert)
    assert field in str(exc.value)


def test_cli_spatial_sensitivity_certificate(tmp_path, capsys):
    path = tmp_path / "cert6.json"
    base = ["sensitivity", "ipanema1", "--sigma-d", "0.95", "--orientation=-5,0,10",
            "--domain", "x=[-0.9,-0.3],y=[-0.6,0],z=[0.4,1.0]", "--eps", "0.1"]
    assert main(base + ["--certificate", str(path), "--quiet"]) == 0
    assert main(["verify", str(path)]) == 0
    out = capsys.readouterr().out
    assert "sensitivity-paving of ipanema1" in out and "all hold" in out
    data = json.loads(path.read_text())
    assert data["kind_version"] == 2 and data["meta"]["left_out"] == {"inner": 0, "outer": 0}
    # f = 2 (direction-cover leaves)
    path2 = tmp_path / "cert6-2.json"
    assert main(base[:3] + ["1.1"] + base[4:] + ["--norm", "2", "--eps", "0.2", "--certificate", str(path2),
                                                  "--quiet"]) == 0
    assert main(["verify", str(path2)]) == 0
    out = capsys.readouterr().out
    assert "f = 2" in out and "all hold" in out
    assert '"cover"' in path2.read_text()


@pytest.fixture(scope="module")
def made6_2():
    """ipanema1 at (-5, 0, 10) deg, point displacement, f = 2 (Euclidean), sigma_d = 1.0."""
    return make6(norm="2", sigma_d=1.0)


def test_spatial_f2_certificate_verifies_and_tampering_is_rejected(made6_2):
    m, good, report = made6_2
    c = m.paving.counts()
    assert c["inner"] > 20 and c["outer"] > 10
    assert report == {"inner": [c["inner"]] * 2, "outer": [c["outer"]] * 2}
    v = verify(good)
    assert v.ok, "\n".join(v.lines)
    assert "f = 2" in v.lines[0] and good["criterion"]["sensitivity"]["norm"] == "2"
    check_samples6(IP8, good, good["boxes"], np.random.default_rng(13), per_box=6)
    for sigma_d, claim in ((0.9, "inner"), (1.2, "outer")):
        cert = copy(good)
        cert["criterion"]["sensitivity"]["sigma_d"] = float(sigma_d).hex()
        not_proven(cert, claim)
    cert = copy(good)
    cert["criterion"]["sensitivity"]["norm"] = "inf"           # an f = 2 leaf is not an f = inf leaf
    with pytest.raises(CertificateError, match="subsets"):
        verify(cert)
    # every cell pointed at one subset: refused on some boxes (the cells' subsets are checked, not trusted)
    cert = copy(good)
    for b in cert["boxes"]:
        if b["claim"] == "inner" and "cells" in b["proof"]:
            b["proof"]["subsets"] = [[0, 1, 2, 3, 4, 5]]
            b["proof"]["cells"] = [0] * len(b["proof"]["cells"])
    not_proven(cert, "inner")
    # an enlarged inner box
    cert = copy(good)
    i = boxes_of(cert, "inner")[0]
    cert["boxes"] = [cert["boxes"][i]]
    cert["boxes"][0]["lo"], cert["boxes"][0]["hi"] = hexes(DOM6[0]), hexes(DOM6[1])
    not_proven(cert, "inner")


@pytest.mark.parametrize("mutate, field", [
    (lambda p: p.update(cells=p["cells"][:-1]), "cells"),
    (lambda p: p.update(cells=[len(p["subsets"])] * len(p["cells"])), "cells"),
    (lambda p: p["cover"].update(n=1), "cover"),
    (lambda p: p["cover"].update(split=0), "cover"),
    (lambda p: p["cover"].update(refine=[0, 0]), "cover.refine"),
    (lambda p: p["cover"].update(refine=[3 * 36]), "cover.refine"),
    (lambda p: p.update(subsets=[]), "subsets"),
    (lambda p: p["subsets"].__setitem__(0, [0, 1, 2, 3, 4]), "subsets[0]"),
    (lambda p: p.pop("cover"), "norm 2"),
])
def test_spatial_f2_malformed_cover_names_the_field(made6_2, mutate, field):
    cert = copy(made6_2[1])
    cert["boxes"].sort(key=lambda b: b["claim"] != "inner" or "split" in b["proof"])
    mutate(cert["boxes"][0]["proof"])
    with pytest.raises(CertificateError) as exc:
        verify(cert)
    assert field in str(exc.value) and "boxes[0].proof" in str(exc.value)


# ----------------------------------------------------------------------------
# the cover of the domain (planar and spatial maps record their domain)
# ----------------------------------------------------------------------------

def _exact_volume(boxes) -> Fraction:
    return sum((math.prod(Fraction(h) - Fraction(a) for a, h in zip(floats(b["lo"]).tolist(), floats(b["hi"]).tolist()))
                for b in boxes), Fraction(0))


@pytest.mark.parametrize("which", ["planar", "spatial"])
def test_certificate_proves_the_cover_of_its_domain(made, made6, which):
    m, cert, _ = made if which == "planar" else made6
    lo, hi = m.domain
    assert [Fraction(t) for t in cert["domain"]["lo"]] == [Fraction(float(v)) for v in lo]
    assert [Fraction(t) for t in cert["domain"]["hi"]] == [Fraction(float(v)) for v in hi]
    inner = _exact_volume([b for b in cert["boxes"] if b["claim"] == "inner"])
    outer = _exact_volume([b for b in cert["boxes"] if b["claim"] == "outer"])
    rest = _exact_volume(cert["cover"]["boundary"] + cert["cover"]["left_out"])
    assert inner + outer + rest == math.prod(Fraction(float(b)) - Fraction(float(a)) for a, b in zip(lo, hi))
    v = verify(cert)
    text = "\n".join(v.lines)
    unit = "m^2" if which == "planar" else "m^3"
    assert v.ok, text
    assert f"domain covered: inner {float(inner):.6g}, outer {float(outer):.6g}, " \
           f"boundary/unclaimed {float(rest):.6g} {unit}" in text


def _shift(box, dx):
    lo, hi = floats(box["lo"]).tolist(), floats(box["hi"]).tolist()
    return {**box, "lo": hexes([lo[0] + dx] + lo[1:]), "hi": hexes([hi[0] + dx] + hi[1:])}


@pytest.mark.parametrize("tamper", ["claim removed", "boundary removed", "boundary moved", "domain enlarged"])
def test_cover_tampering_is_rejected(made, tamper, tmp_path, capsys):
    cert = copy(made[1])
    if tamper == "claim removed":
        cert["boxes"].pop(boxes_of(cert, "inner")[0])
    elif tamper == "boundary removed":
        cert["cover"]["boundary"].pop(0)
    elif tamper == "boundary moved":       # half a width along x: overlaps a neighbour, leaves a hole
        b = cert["cover"]["boundary"][0]
        cert["cover"]["boundary"][0] = _shift(b, (floats(b["hi"])[0] - floats(b["lo"])[0]) / 2)
    else:
        cert["domain"]["lo"][1] = "-3/2"
    v = verify(cert)
    assert not v.ok and "NOT proven covered" in "\n".join(v.lines), "\n".join(v.lines)
    path = tmp_path / "c.json"
    write_certificate(str(path), cert)
    assert main(["verify", str(path)]) == 1
    capsys.readouterr()


def test_certificate_without_a_domain_says_cover_not_checked(made):
    cert = copy(made[1])
    del cert["domain"], cert["cover"]
    v = verify(cert)
    assert v.ok and "cover not checked" in "\n".join(v.lines)
