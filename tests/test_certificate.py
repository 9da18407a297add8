"""Certificates: written by the solver, re-proven in arb alone; tampering is caught."""
import json

import numpy as np
import pytest
import sympy

from intervalcdpr.certificate import CertificateError, root_certificate, root_problem, verify
from intervalcdpr.cli import main
from intervalcdpr.expr import System
from intervalcdpr.solver import Solver

x, y = sympy.symbols("x y")
EQS = [x ** 2 + y ** 2 - 1, x ** 2 - y - sympy.Rational(1, 3)]


@pytest.fixture(scope="module")
def cert():
    S = System(EQS, [x, y])
    res = Solver(S).solve([-2, -2], [2, 2])
    assert res.complete and len(res.solutions) == 2
    prob = root_problem(S.equations, S.symbols, [(s.unique_lo, s.unique_hi) for s in res.solutions], {"label": "p"})
    return json.loads(json.dumps(root_certificate([prob])))


def test_solver_certificate_verifies(cert):
    v = verify(cert)
    assert v.ok and "2 of 2 claims proven" in v.lines[-1]


def test_endpoints_are_exact_hex(cert):
    lo = cert["problems"][0]["roots"][0]["unique"]["lo"]
    assert all(isinstance(v, str) and v.startswith(("0x", "-0x")) for v in lo)


def _moved(cert, k, shift):
    c = json.loads(json.dumps(cert))
    box = c["problems"][0]["roots"][k]["unique"]
    lo = np.array([float.fromhex(v) for v in box["lo"]])
    hi = np.array([float.fromhex(v) for v in box["hi"]])
    w = hi - lo
    box["lo"] = [float(v).hex() for v in lo + shift * w]
    box["hi"] = [float(v).hex() for v in hi + shift * w]
    return c


def test_moved_box_is_rejected(cert):
    v = verify(_moved(cert, 0, 3.0))
    assert not v.ok and "NOT proven" in " ".join(v.lines)


def test_changed_equation_is_rejected(cert):
    c = json.loads(json.dumps(cert))
    c["problems"][0]["equations"][0] = "x**2 + y**2 - 4/3"    # another circle: the boxes no longer hold roots
    assert not verify(c).ok


def test_duplicated_claim_is_rejected(cert):
    c = json.loads(json.dumps(cert))
    c["problems"][0]["roots"].append(c["problems"][0]["roots"][0])
    v = verify(c)
    assert not v.ok and "not proven distinct" in " ".join(v.lines)


@pytest.mark.parametrize("mutate, field", [
    (lambda c: c.update(format="other"), "format"),
    (lambda c: c.update(version=9), "version"),
    (lambda c: c["problems"][0].update(equations=["__import__('os')", "y"]), "equations[0]"),
    (lambda c: c["problems"][0].update(equations=["x + q", "y"]), "unknown name"),
    (lambda c: c["problems"][0]["roots"][0]["unique"].update(lo=["zz", "0x1p0"]), "hexadecimal"),
])
def test_malformed_certificate_names_the_field(cert, mutate, field):
    c = json.loads(json.dumps(cert))
    mutate(c)
    with pytest.raises(CertificateError) as exc:
        verify(c)
    assert field in str(exc.value)


def test_cli_verify_exit_codes(cert, tmp_path, capsys):
    good = tmp_path / "good.json"
    good.write_text(json.dumps(cert))
    assert main(["verify", str(good)]) == 0
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(_moved(cert, 1, -4.0)))
    assert main(["verify", str(bad)]) == 1
    broken = tmp_path / "broken.json"
    broken.write_text("{")
    assert main(["verify", str(broken)]) == 2
    assert "malformed JSON" in capsys.readouterr().err


def test_dgp_certificate_with_a_changed_cable_length_is_rejected(tmp_path, capsys):
    """The certificate of `intervalcdpr demo` (a point mass on Berti's 3 cables) verifies; with cable
    1 lengthened from 7.5 to 7.6 (or the root box moved) the verifier rejects it (exit 1)."""
    path = tmp_path / "demo.json"
    assert main(["demo", "--quiet", "--certificate", str(path)]) == 0
    good = json.loads(path.read_text())
    assert verify(good).ok
    eqs = good["problems"][0]["equations"]
    assert eqs[0] == "x**2 + y**2 + z**2 - 225/4"               # |P - A_1|^2 = 7.5^2
    bad = json.loads(json.dumps(good))
    bad["problems"][0]["equations"][0] = "x**2 + y**2 + z**2 - 1444/25"     # 7.6^2
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    capsys.readouterr()
    assert main(["verify", str(tmp_path / "bad.json")]) == 1
    assert "NOT" in capsys.readouterr().out
    assert not verify(_moved(good, 0, 2.0)).ok
    assert "located in a box of width" in verify(good).lines[0]
    moved = json.loads(json.dumps(good))                     # the tight box moved by 100 of its widths
    ex = moved["problems"][0]["roots"][0]["exist"]
    lo, hi = (np.array([float.fromhex(v) for v in ex[k]]) for k in ("lo", "hi"))
    ex["lo"], ex["hi"] = [float(v).hex() for v in lo + 100 * (hi - lo)], [float(v).hex() for v in hi + 100 * (hi - lo)]
    v = verify(moved)
    assert not v.ok and "no zero proven in the exist box" in v.lines[0]


def test_verify_dispatches_on_the_kind_through_the_registry(cert):
    """An unknown kind names the kinds known; the entry point of ``certify`` knows every kind; a
    kind takes one verifier."""
    from certify.certificates import verify as verify_any
    from intervalcdpr.certificate import known_kinds, register_kind

    c = json.loads(json.dumps(cert))
    c["kind"] = "other"
    with pytest.raises(CertificateError) as exc:
        verify_any(c)
    assert "kind: 'other'" in str(exc.value) and "roots" in str(exc.value) and "wfw-paving" in str(exc.value)
    assert {"roots", "wfw-paving", "sensitivity-paving"} <= set(known_kinds())
    assert verify_any(cert).ok
    with pytest.raises(ValueError):
        register_kind("roots", lambda data: None)


def test_paving_cover_check_catches_an_omitted_region():
    """With the paving's domain, the claim boxes, the boundary boxes and the boxes left out must tile
    it (disjoint interiors, exact volumes adding up): a certificate that drops a boundary box fails."""
    from certify.wfw import WFWClassifier, wfw_paving, wrench_box_vertices
    from certify.wfw_certificate import WfwModel
    from certify.wfw_certificate_writer import wfw_certificate
    from intervalcdpr.certificate import verify_paving_boxes
    from intervalcdpr.robot import load_robot

    rb = load_robot("planar4-crossed")
    V = wrench_box_vertices([-5.0, -5.0, -1.0], [5.0, 5.0, 1.0])
    clf = WFWClassifier(rb, 1.0, 20.0, V, 10.0)
    domain = ([-2.0, -2.0], [2.0, 2.0])
    pav = wfw_paving(rb, domain=domain, eps=0.2, classifier=clf)
    cert, report = wfw_certificate(rb, clf, pav, {})
    cert = json.loads(json.dumps(cert))
    assert all(v[0] == v[1] for v in report.values())          # every claim box written
    box = lambda lo, hi: {"lo": [float(v).hex() for v in lo], "hi": [float(v).hex() for v in hi]}  # noqa: E731
    cert["cover"] = {"boundary": [box(a, b) for a, b in zip(pav.boundary_lo, pav.boundary_hi)], "left_out": []}
    what = {"inner": "inner", "outer": "outer"}
    v = verify_paving_boxes(WfwModel(cert), cert, what, "wfw", domain=domain)
    assert v.ok and "the domain is covered" in "\n".join(v.lines), "\n".join(v.lines)
    cert["cover"]["boundary"].pop()
    v = verify_paving_boxes(WfwModel(cert), cert, what, "wfw", domain=domain)
    assert not v.ok and "NOT proven covered" in "\n".join(v.lines)
