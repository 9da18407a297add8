"""Paving certificates (kind wfw-paving): written by `wfw --certificate`, re-proven in arb alone.

Tampering with the boxes, the tension limits, the anchors or the proofs must be
caught (exit 1); malformed files give one error line naming the field (exit 2).
The verifier is also checked against an LP at sample poses on modified data.
"""
from __future__ import annotations

import json
import math
import os
import re
from fractions import Fraction

import numpy as np
import pytest

from certify.certificates import verify, verify_file
from certify.wfw import OrientationWFWClassifier, WFWClassifier, wfw_paving, wrench_box_vertices
from certify.wfw_reference import lp_feasible
from certify.wfw_certificate import WfwModel
from certify.wfw_certificate_writer import wfw_certificate
from intervalcdpr.certificate import CertificateError
from intervalcdpr.cli import main
from intervalcdpr.robot import load_robot

from certificate_checks import copy, enlarged_boxes_rejected, floats, hexes, not_proven

BOX = ([-5.0, -5.0, -1.0], [5.0, 5.0, 1.0])
DOMAIN = ([-2.0, -2.0], [2.0, 2.0])
WRENCH = "box: fx=[-5,5], fy=[-5,5], mz=[-1,1]"


@pytest.fixture(scope="module")
def made():
    rb = load_robot("planar4-crossed")
    V = wrench_box_vertices(*BOX)
    clf = WFWClassifier(rb, 1.0, 20.0, V, 10.0)
    pav = wfw_paving(rb, domain=DOMAIN, eps=0.2, classifier=clf)
    cert, report = wfw_certificate(rb, clf, pav, {"note": "test"}, domain=DOMAIN)
    return rb, V, pav, json.loads(json.dumps(cert)), report


def boxes_of(cert, claim, leaf=False):
    return [i for i, b in enumerate(cert["boxes"]) if b["claim"] == claim and not (leaf and "split" in b["proof"])]


def test_certificate_verifies(made):
    rb, V, pav, cert, report = made
    assert report == {"inner": [len(pav.inner_lo)] * 2, "outer": [len(pav.outer_lo)] * 2}
    assert len(pav.inner_lo) > 10 and len(pav.outer_lo) > 10
    v = verify(cert)
    text = "\n".join(v.lines)
    assert v.ok, text
    assert f"inner: {len(pav.inner_lo)} of {len(pav.inner_lo)} boxes proven" in text
    assert f"outer: {len(pav.outer_lo)} of {len(pav.outer_lo)} boxes proven" in text
    assert f"{pav.volumes()['inner']:.6g} m^2" in text
    assert cert["kind"] == "wfw-paving" and cert["kind_version"] == 1
    assert cert["robot"]["base"][0] == ["-2", "2"] and cert["tension"]["max"][0] == (20.0).hex()


def test_cli_writes_atomically_and_verifies(tmp_path, capsys):
    path = tmp_path / "cert.json"
    rc = main(["wfw", "planar4-crossed", "--wrench", WRENCH, "--tension", "1,20", "--orientation", "fixed:0",
               "--domain", "x=[-2,2],y=[-2,2]", "--eps", "0.25", "--certificate", str(path), "--quiet"])
    assert rc == 0
    assert sorted(os.listdir(tmp_path)) == ["cert.json"]          # no temporary file left behind
    capsys.readouterr()
    assert main(["verify", str(path)]) == 0
    out = capsys.readouterr().out
    assert "all hold" in out and "inner:" in out and "outer:" in out
    assert "domain covered: inner " in out and "cover not checked" not in out
    assert json.loads(path.read_text())["domain"] == {"lo": ["-2", "-2"], "hi": ["2", "2"]}


def _cover_volumes(cert):
    """The exact volumes (inner, outer, boundary/unclaimed) of a certificate's boxes, independently."""
    def vol(b):
        return math.prod(Fraction(h) - Fraction(a) for a, h in zip(floats(b["lo"]).tolist(), floats(b["hi"]).tolist()))
    claims = {c: sum((vol(b) for b in cert["boxes"] if b["claim"] == c), Fraction(0)) for c in ("inner", "outer")}
    rest = sum((vol(b) for k in ("boundary", "left_out") for b in cert["cover"][k]), Fraction(0))
    return claims["inner"], claims["outer"], rest


def test_certificate_proves_the_cover_of_its_domain(made):
    rb, V, pav, cert, report = made
    assert cert["domain"] == {"lo": ["-2", "-2"], "hi": ["2", "2"]}
    assert len(cert["cover"]["boundary"]) == len(pav.boundary_lo) > 0 and cert["cover"]["left_out"] == []
    inner, outer, rest = _cover_volumes(cert)
    assert inner + outer + rest == 16                         # the domain's area, exactly
    v = verify(cert)
    text = "\n".join(v.lines)
    assert v.ok, text
    assert (f"domain covered: inner {float(inner):.6g}, outer {float(outer):.6g}, "
            f"boundary/unclaimed {float(rest):.6g} m^2") in text


def _shifted(box, dx):
    lo, hi = floats(box["lo"]).tolist(), floats(box["hi"]).tolist()
    return {**box, "lo": hexes([lo[0] + dx] + lo[1:]), "hi": hexes([hi[0] + dx] + hi[1:])}


@pytest.mark.parametrize("tamper", ["claim removed", "boundary removed", "boundary moved", "claim moved",
                                    "domain enlarged", "box outside"])
def test_cover_tampering_is_rejected(made, tamper, capsys, tmp_path):
    cert = copy(made[3])
    if tamper == "claim removed":
        cert["boxes"].pop(boxes_of(cert, "outer")[0])
    elif tamper == "boundary removed":
        cert["cover"]["boundary"].pop()
    elif tamper == "boundary moved":       # onto its neighbours: overlaps, and leaves a hole
        b = cert["cover"]["boundary"][0]
        cert["cover"]["boundary"][0] = _shifted(b, (floats(b["hi"])[0] - floats(b["lo"])[0]) / 2)
    elif tamper == "claim moved":          # an outer box moved onto another outer box (still outer)
        i, j = boxes_of(cert, "outer", leaf=True)[:2]
        cert["boxes"][i] = {**cert["boxes"][j]}
        cert["boxes"][i]["proof"] = cert["boxes"][j]["proof"]
    elif tamper == "domain enlarged":
        cert["domain"]["hi"][0] = "5/2"
    else:                                  # the domain shrunk: the paving's boxes leave it
        cert["domain"]["hi"][0] = "3/2"
    v = verify(cert)
    assert not v.ok, "\n".join(v.lines)
    path = tmp_path / "c.json"
    path.write_text(json.dumps(cert))
    assert main(["verify", str(path)]) == 1
    capsys.readouterr()


def test_certificate_without_a_domain_says_cover_not_checked(made):
    cert = copy(made[3])
    del cert["domain"], cert["cover"]
    v = verify(cert)
    assert v.ok and "cover not checked" in "\n".join(v.lines) and "domain covered" not in "\n".join(v.lines)


@pytest.mark.parametrize("value, field", [(["-2"], "domain.lo"), (["x", "-2"], "domain.lo[0]"),
                                          (["1/3", "-2"], "domain.lo[0]"), (["2", "-2"], "domain")])
def test_malformed_domain_names_the_field(made, value, field):
    cert = copy(made[3])
    cert["domain"]["lo"] = value
    with pytest.raises(CertificateError) as exc:
        verify(cert)
    assert field in str(exc.value)


def test_cli_orientation_box_certificate(tmp_path, capsys):
    path = tmp_path / "c.json"
    rc = main(["wfw", "planar4-crossed", "--wrench", WRENCH, "--tension", "1,20", "--orientation",
               "box:phi=[-10,10]", "--orientation-mode", "maximal", "--orientation-pieces", "8",
               "--domain", "x=[-2,2],y=[-2,2]", "--eps", "0.25", "--certificate", str(path)])
    out = capsys.readouterr().out
    assert rc == 0 and f"wrote {path}:" in out and "left out" not in out, out
    cert = json.loads(path.read_text())
    assert cert["kind_version"] == 2 and cert["orientation"]["mode"] == "maximal"
    assert cert["meta"]["orientation_mode"] == "maximal" and cert["meta"]["left_out"] == {"inner": 0, "outer": 0}
    assert main(["verify", str(path)]) == 0
    out = capsys.readouterr().out
    assert "maximal-orientation workspace over phi in [-10, 10] deg" in out and "all hold" in out


def test_inner_box_moved_into_outer_region_is_rejected(made):
    cert = copy(made[3])
    i, o = boxes_of(cert, "inner")[0], boxes_of(cert, "outer")[0]
    cert["boxes"][i]["lo"], cert["boxes"][i]["hi"] = cert["boxes"][o]["lo"], cert["boxes"][o]["hi"]
    cert["boxes"].pop(o)                        # no overlap: only the claim is wrong
    not_proven(cert, "inner")


def test_enlarged_inner_box_is_rejected(made):
    cert = copy(made[3])
    i = boxes_of(cert, "inner")[0]
    lo, hi = floats(cert["boxes"][i]["lo"]), floats(cert["boxes"][i]["hi"])
    c, w = 0.5 * (lo + hi), hi - lo
    cert["boxes"] = [cert["boxes"][i]]
    cert["boxes"][0]["lo"], cert["boxes"][0]["hi"] = hexes(c - 8 * w), hexes(c + 8 * w)
    not_proven(cert, "inner")


def test_enlarged_outer_box_is_rejected(made):
    cert = copy(made[3])
    o = boxes_of(cert, "outer")[0]
    cert["boxes"] = [cert["boxes"][o]]
    cert["boxes"][0]["lo"], cert["boxes"][0]["hi"] = hexes(DOMAIN[0]), hexes(DOMAIN[1])
    not_proven(cert, "outer")


@pytest.mark.parametrize("key, value", [("max", 8.0), ("min", 6.0)])
def test_changed_tension_limit_is_rejected(made, key, value):
    cert = copy(made[3])
    cert["tension"][key][1] = float(value).hex()
    not_proven(cert, "inner")


def test_changed_anchor_is_rejected(made):
    cert = copy(made[3])
    cert["robot"]["base"][0] = ["-1", "1"]
    not_proven(cert)
    cert = copy(made[3])
    cert["robot"]["platform"][2] = ["0", "0"]
    not_proven(cert)


def test_changed_orientation_and_wrench_are_rejected(made):
    cert = copy(made[3])
    cert["orientation"]["angles_deg"] = [(-10.0).hex()]
    not_proven(cert)
    cert = copy(made[3])
    cert["wrench"]["vertices"][0] = hexes([40.0, 0.0, 0.0])
    not_proven(cert, "inner")


def test_tampered_proofs_are_rejected(made):
    cert = copy(made[3])
    o = boxes_of(cert, "outer", leaf=True)[0]
    pr = cert["boxes"][o]["proof"]
    pr["normal"] = hexes(-floats(pr["normal"]))
    not_proven(cert, "outer")
    cert = copy(made[3])
    i = boxes_of(cert, "inner", leaf=True)[0]
    pr = cert["boxes"][i]["proof"]
    pr["free"] = [hexes(np.array([float.fromhex(t) for t in row]) * 40) for row in pr["free"]]
    not_proven(cert, "inner")


def test_duplicated_box_is_rejected(made):
    cert = copy(made[3])
    cert["boxes"].append(cert["boxes"][boxes_of(cert, "inner")[0]])
    v = verify(cert)
    assert not v.ok and any("overlap" in ln for ln in v.lines)


def test_split_proofs(made):
    cert = copy(made[3])
    i = boxes_of(cert, "inner", leaf=True)[0]
    box = cert["boxes"][i]
    lo, hi = floats(box["lo"]).tolist(), floats(box["hi"]).tolist()
    leaf = box["proof"]
    at = 0.5 * (lo[1] + hi[1])
    box["proof"] = {"split": 1, "at": float(at).hex(), "parts": [leaf, leaf]}
    assert verify(cert).ok                     # a proof of a box also holds on its halves
    box["proof"]["at"] = float(hi[1] + 1.0).hex()
    v = verify(cert)
    assert not v.ok and any("split point" in ln for ln in v.lines)


@pytest.mark.parametrize("tmax, claim", [(19.0, "inner"), (25.0, "outer")])
def test_verifier_agrees_with_lp_on_modified_data(made, tmax, claim):
    """Claims the verifier still accepts under other tension limits hold there (LP at sample poses)."""
    rb, V, pav, cert, _ = made
    cert = copy(cert)
    cert["tension"]["max"] = [float(tmax).hex()] * 4
    model = WfwModel(cert)
    rng = np.random.default_rng(0)
    held = failed = 0
    pts = []
    for b in cert["boxes"]:
        if b["claim"] != claim:
            continue
        lo, hi = floats(b["lo"]), floats(b["hi"])
        if model.check(claim, lo.tolist(), hi.tolist(), b["proof"], "t"):
            failed += 1
            continue
        held += 1
        pts.append(np.vstack([lo, hi, lo + (hi - lo) * rng.random((4, 2))]))
    assert held > 10 and failed > 10            # the change matters, and some claims survive it
    feas, marginal, _ = lp_feasible(rb, np.concatenate(pts), V, 1.0, tmax, 10.0)
    assert np.all((feas == (claim == "inner")) | marginal)


@pytest.mark.parametrize("mutate, field", [
    (lambda c: c.pop("tension"), "tension"),
    (lambda c: c.update(kind_version=3), "kind_version"),
    (lambda c: c.update(kind="wfw-other"), "kind"),
    (lambda c: c["robot"]["base"][0].__setitem__(0, "__import__('os')"), "robot.base[0][0]"),
    (lambda c: c["robot"]["base"][1].__setitem__(1, "q + 1"), "unknown name"),
    (lambda c: c["robot"]["platform"].pop(), "robot.base, robot.platform"),
    (lambda c: c["tension"].update(min=["0x1p0"]), "tension.min"),
    (lambda c: c["boxes"][0].update(lo=["zz", "0x1p0"]), "boxes[0].lo"),
    (lambda c: c["boxes"][0].update(claim="maybe"), "boxes[0].claim"),
    (lambda c: c["boxes"][0].update(proof={"split": 7, "at": "0x0p+0", "parts": []}), "split"),
    (lambda c: c["wrench"].update(vertices=[]), "wrench.vertices"),
])
def test_malformed_certificate_names_the_field(made, mutate, field):
    cert = copy(made[3])
    mutate(cert)
    with pytest.raises(CertificateError) as exc:
        verify(cert)
    assert field in str(exc.value)


def test_cli_exit_codes(made, tmp_path, capsys):
    good = tmp_path / "good.json"
    good.write_text(json.dumps(made[3]))
    assert main(["verify", str(good)]) == 0
    bad = copy(made[3])
    bad["tension"]["max"][0] = (5.0).hex()
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    assert main(["verify", str(tmp_path / "bad.json")]) == 1
    broken = copy(made[3])
    del broken["boxes"][0]["proof"]
    (tmp_path / "broken.json").write_text(json.dumps(broken))
    capsys.readouterr()
    assert main(["verify", str(tmp_path / "broken.json")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "boxes[0].proof" in err
    assert verify_file(str(good)).ok


# ----------------------------------------------------------------------------
# kind_version 2: pavings over an orientation box (total / maximal orientation)
# ----------------------------------------------------------------------------
PHI = (-10.0, 10.0)
UNIVERSAL = {"total": "inner", "maximal": "outer"}       # the claim for every orientation of the box
EXISTENTIAL = {"total": "outer", "maximal": "inner"}     # the claim for some orientation of it


@pytest.fixture(scope="module")
def oriented():
    rb = load_robot("planar4-crossed")
    V = wrench_box_vertices(*BOX)
    out = {}
    for mode in ("total", "maximal"):
        clf = OrientationWFWClassifier(rb, 1.0, 20.0, V, PHI, mode=mode, min_piece=1 / 8)
        pav = wfw_paving(rb, domain=DOMAIN, eps=0.25, classifier=clf)
        cert, report = wfw_certificate(rb, clf, pav, {"note": "test"}, domain=DOMAIN)
        out[mode] = (pav, json.loads(json.dumps(cert)), report)
    return rb, V, out


def _leaves(proof):
    """The version-1 leaves of a proof (through splits and orientation witnesses)."""
    if "split" in proof:
        for p in proof["parts"]:
            yield from _leaves(p)
    elif "orientation" in proof:
        yield from _leaves(proof["proof"])
    else:
        yield proof


def _witnesses(proof, lo, hi):
    """``(lo, hi, piece_lo, piece_hi)`` for the orientation witnesses of an existential proof."""
    if "split" in proof:
        k, at = proof["split"], float.fromhex(proof["at"])
        lhi, rlo = hi.copy(), lo.copy()
        lhi[k] = rlo[k] = at
        yield from _witnesses(proof["parts"][0], lo, lhi)
        yield from _witnesses(proof["parts"][1], rlo, hi)
    else:
        o = proof["orientation"]
        yield lo, hi, floats(o["lo"]), floats(o["hi"])


@pytest.mark.parametrize("mode", ["total", "maximal"])
def test_orientation_certificate_verifies(oriented, mode):
    pav, cert, report = oriented[2][mode]
    assert report == {"inner": [len(pav.inner_lo)] * 2, "outer": [len(pav.outer_lo)] * 2}
    assert cert["meta"]["left_out"] == {"inner": 0, "outer": 0}
    assert len(pav.inner_lo) > 10 and len(pav.outer_lo) > 10
    assert cert["kind_version"] == 2 and cert["orientation"]["mode"] == mode
    assert floats(cert["orientation"]["box_deg"][0]).tolist() == list(PHI)
    v = verify(cert)
    text = "\n".join(v.lines)
    assert v.ok, text
    assert f"{mode}-orientation workspace over phi in [-10, 10] deg" in text
    for claim, lo in (("inner", pav.inner_lo), ("outer", pav.outer_lo)):
        assert f"{claim}: {len(lo)} of {len(lo)} boxes proven" in text
    assert f"{pav.volumes()['inner']:.6g} m^2" in text
    # the universal claims are proven on a cover of the orientations, the existential ones by witnesses
    uni = [b for b in cert["boxes"] if b["claim"] == UNIVERSAL[mode]]
    assert any(b["proof"].get("split") == 2 for b in uni)
    assert all("orientation" not in lf for b in uni for lf in _leaves(b["proof"]))
    ex = [b for b in cert["boxes"] if b["claim"] == EXISTENTIAL[mode]]
    assert all(len(list(_witnesses(b["proof"], floats(b["lo"]), floats(b["hi"])))) for b in ex)


def _lp_check(rb, V, x, phi, want_feasible):
    feas, marginal, _ = lp_feasible(rb, x, V, 1.0, 20.0, float(phi))
    return int(((feas != want_feasible) & ~marginal).sum())


@pytest.mark.parametrize("mode", ["total", "maximal"])
def test_orientation_claims_agree_with_lp(oriented, mode):
    """Sampled poses of accepted boxes: universal claims at random orientations of the whole box,
    existential claims at random orientations of their witness pieces (LP, scipy HiGHS)."""
    rb, V = oriented[0], oriented[1]
    pav, cert, _ = oriented[2][mode]
    rng = np.random.default_rng(5)
    want = {"inner": True, "outer": False}
    bad = checked = 0
    for b in cert["boxes"]:
        lo, hi = floats(b["lo"]), floats(b["hi"])
        if b["claim"] == UNIVERSAL[mode]:
            x = lo + (hi - lo) * rng.random((4, 2))
            phi = rng.uniform(*PHI)
            bad += _lp_check(rb, V, np.vstack([lo, hi, x]), phi, want[b["claim"]])
            checked += 6
        else:
            for wlo, whi, plo, phi_hi in _witnesses(b["proof"], lo, hi):
                x = wlo + (whi - wlo) * rng.random((4, 2))
                phi = plo[0] + (phi_hi[0] - plo[0]) * rng.random()
                bad += _lp_check(rb, V, np.vstack([wlo, whi, x]), phi, want[b["claim"]])
                checked += 6
    assert checked > 300 and bad == 0


def _orientation_split(proof):
    """The first node of a proof that splits the orientation (None if there is none)."""
    if "split" not in proof:
        return None
    if proof["split"] >= 2:
        return proof
    return _orientation_split(proof["parts"][0]) or _orientation_split(proof["parts"][1])


@pytest.mark.parametrize("mode", ["total", "maximal"])
def test_orientation_box_tampering_is_rejected(oriented, mode):
    _, cert0, _ = oriented[2][mode]
    uni, ex = UNIVERSAL[mode], EXISTENTIAL[mode]
    # a box moved onto a box of the other claim
    cert = copy(cert0)
    i, o = boxes_of(cert, "inner")[0], boxes_of(cert, "outer")[0]
    cert["boxes"][i]["lo"], cert["boxes"][i]["hi"] = cert["boxes"][o]["lo"], cert["boxes"][o]["hi"]
    cert["boxes"].pop(o)
    not_proven(cert, "inner")
    enlarged_boxes_rejected(cert0, DOMAIN)
    # a shifted orientation box: the universal claims are about other orientations
    cert = copy(cert0)
    cert["boxes"] = [b for b in cert["boxes"] if b["claim"] == uni]
    cert["orientation"]["box_deg"] = [hexes([5.0, 25.0])]
    not_proven(cert, uni)
    # a narrowed orientation box: the witnesses of the existential claims leave it
    cert = copy(cert0)
    cert["boxes"] = [b for b in cert["boxes"] if b["claim"] == ex]
    cert["orientation"]["box_deg"] = [hexes([1.0, 10.0])]
    v = not_proven(cert, ex)
    assert any("not inside the orientation box" in ln for ln in v.lines)
    # a witness piece widened beyond the orientation box
    cert = copy(cert0)
    k = boxes_of(cert, ex)[0]
    node = cert["boxes"][k]["proof"]
    while "split" in node:
        node = node["parts"][0]
    node["orientation"]["lo"] = hexes([-11.0])
    not_proven(cert, ex)
    # a piece removed from the orientation cover of universal claims: the other piece's proof is
    # then claimed on the whole of the split node's box
    cert = copy(cert0)
    nodes = [s for s in (_orientation_split(cert["boxes"][k]["proof"]) for k in boxes_of(cert, uni)) if s]
    assert len(nodes) > 5
    for s in nodes:
        keep = s["parts"][1]
        s.clear()
        s.update(keep)
    v = not_proven(cert, uni)
    proven, total = (int(t) for t in re.search(rf"{uni}: (\d+) of (\d+) boxes", "\n".join(v.lines)).groups())
    assert total - proven >= len(nodes) // 2
    cert = copy(cert0)
    s = [s for s in (_orientation_split(cert["boxes"][k]["proof"]) for k in boxes_of(cert, uni)) if s][0]
    s["parts"].pop()
    with pytest.raises(CertificateError, match="parts"):
        verify(cert)


@pytest.mark.parametrize("mode", ["total", "maximal"])
def test_orientation_box_forged_data_is_rejected(oriented, mode):
    _, cert0, _ = oriented[2][mode]
    # changed tension limits
    for key, value in (("max", 8.0), ("min", 6.0)):
        cert = copy(cert0)
        cert["tension"][key][1] = float(value).hex()
        not_proven(cert, "inner")
    # forged hyperplanes (every normal of one outer box reversed)
    cert = copy(cert0)
    k = boxes_of(cert, "outer")[0]
    for lf in _leaves(cert["boxes"][k]["proof"]):
        lf["normal"] = hexes(-floats(lf["normal"]))
    not_proven(cert, "outer")
    # forged tension witnesses
    cert = copy(cert0)
    k = boxes_of(cert, "inner")[0]
    for lf in _leaves(cert["boxes"][k]["proof"]):
        lf["free"] = [hexes(floats(row) * 40) for row in lf["free"]]
    not_proven(cert, "inner")


@pytest.mark.parametrize("mutate, field", [
    (lambda c: c["orientation"].update(mode="some"), "orientation.mode"),
    (lambda c: c["orientation"].update(box_deg=[]), "orientation.box_deg"),
    (lambda c: c["orientation"].update(box_deg=[hexes([3.0, 1.0])]), "orientation.box_deg"),
    (lambda c: c["orientation"].pop("mode"), "orientation.mode"),
    (lambda c: c.update(kind_version=1), "orientation.angles_deg"),       # version 1: constant only
    (lambda c: c.update(kind_version=3), "kind_version"),
])
def test_malformed_orientation_certificate_names_the_field(oriented, mutate, field):
    cert = copy(oriented[2]["total"][1])
    mutate(cert)
    with pytest.raises(CertificateError) as exc:
        verify(cert)
    assert field in str(exc.value)


def test_version_1_files_are_still_read(made):
    cert = copy(made[3])
    assert cert["kind_version"] == 1 and verify(cert).ok
    cert["kind_version"] = 2                       # version 2 keeps the constant-orientation format
    assert verify(cert).ok


def test_spatial_orientation_box_witnesses():
    """Spatial robot, box of three angles: the some-orientation claims (total: outer, maximal:
    inner) are written and re-proven; a narrowed orientation box loses their witnesses. (The boxes
    are classified directly: a spatial orientation-box paving takes minutes.)"""
    from types import SimpleNamespace

    rb = load_robot("ipanema1")
    g = -9.81 * 3.0
    V = wrench_box_vertices([-2.0, -2.0, g, 0.0, 0.0, -0.1], [2.0, 2.0, g, 0.0, 0.0, 0.1])
    rot = np.array([(-0.5, 0.5), (0.0, 0.0), (0.0, 1.0)])
    rng = np.random.default_rng(2)
    lo = np.vstack([rng.uniform([0.1, 0.1, 0.9], [0.3, 0.3, 1.1], (8, 3)), rng.uniform([-1, -1, 2.5], [1, 1, 3], (4, 3))])
    hi = lo + 0.01
    for mode, claim in (("total", "outer"), ("maximal", "inner")):
        clf = OrientationWFWClassifier(rb, 1.0, 3000.0, V, rot, mode=mode, min_piece=1 / 2, balance=None)
        v = clf.classify(lo, hi)
        code = 1 if claim == "inner" else 0
        keep = v == code
        assert keep.sum() >= 4
        none = np.zeros((0, 3))
        pav = SimpleNamespace(inner_lo=lo[keep] if code else none, inner_hi=hi[keep] if code else none,
                              outer_lo=none if code else lo[keep], outer_hi=none if code else hi[keep])
        cert, report = wfw_certificate(rb, clf, pav)
        cert = copy(cert)
        assert report[claim] == [int(keep.sum())] * 2
        assert len(cert["orientation"]["box_deg"]) == 3
        res = verify(cert)
        assert res.ok and f"{claim}: {int(keep.sum())} of {int(keep.sum())} boxes proven" in "\n".join(res.lines)
        cert["orientation"]["box_deg"][2] = hexes([0.75, 1.0])
        not_proven(cert, claim)
