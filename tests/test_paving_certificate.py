"""Paving certificates (kind wfw-paving): written by `wfw --certificate`, re-proven in arb alone.

Tampering with the boxes, the tension limits, the anchors or the proofs must be
caught (exit 1); malformed files give one error line naming the field (exit 2).
The verifier is also checked against an LP at sample poses on modified data.
"""
from __future__ import annotations

import json
import os

import numpy as np
import pytest

from certify.wfw import WFWClassifier, lp_feasible, wfw_paving, wrench_box_vertices
from intervalcdpr.certificate import CertificateError, _WfwModel, verify, verify_file, wfw_certificate
from intervalcdpr.cli import main
from intervalcdpr.robot import load_robot

from certificate_checks import copy, floats, hexes, not_proven

BOX = ([-5.0, -5.0, -1.0], [5.0, 5.0, 1.0])
DOMAIN = ([-2.0, -2.0], [2.0, 2.0])
WRENCH = "box: fx=[-5,5], fy=[-5,5], mz=[-1,1]"


@pytest.fixture(scope="module")
def made():
    rb = load_robot("planar4-crossed")
    V = wrench_box_vertices(*BOX)
    clf = WFWClassifier(rb, 1.0, 20.0, V, 10.0)
    pav = wfw_paving(rb, domain=DOMAIN, eps=0.2, classifier=clf)
    cert, report = wfw_certificate(rb, clf, pav, {"note": "test"})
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


def test_cli_certificate_needs_constant_orientation(tmp_path, capsys):
    rc = main(["wfw", "planar4-crossed", "--wrench", WRENCH, "--tension", "1,20", "--orientation",
               "box:phi=[0,5]", "--certificate", str(tmp_path / "c.json"), "--quiet"])
    assert rc == 2 and "--certificate" in capsys.readouterr().err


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
    lo, hi = floats(box["lo"]), floats(box["hi"])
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
    model = _WfwModel(cert)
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
    (lambda c: c.update(kind_version=2), "kind_version"),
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
