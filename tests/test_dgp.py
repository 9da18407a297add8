"""The DGP: the formulation's equations hold at the published equilibria; single-cable families."""
import json
import pathlib

import numpy as np
import pytest

from intervalcdpr.krawczyk import inflate, newton_polish
from intervalcdpr.rigorous import ArbSystem
from intervalcdpr.robot import load_robot
from solvers.dgp import single_cable_family, subsets_of
from solvers.formulation import build

CASES = pathlib.Path(__file__).resolve().parents[2] / "shared" / "cases"


def berti_rows():
    p = CASES / "berti2012-ex1.expected.json"
    if not p.exists():
        pytest.skip("../shared/cases not present")
    return np.array(json.loads(p.read_text())["solutions_checked_exact_geometry_4_decimals"])


def test_subsets_enumeration():
    assert len(subsets_of(3)) == 7 and len(subsets_of(4)) == 15
    assert subsets_of(4)[0] == (0, 1, 2, 3)


def test_berti_published_equilibria_are_certified_roots_of_the_formulation():
    f = build(load_robot("berti2012-ex1"), tension=(0, 2))
    assert f.system.is_square and f.system.nvars == 12
    rows = berti_rows()
    pts = np.array([newton_polish(f.system, r) for r in rows])
    assert np.max(np.abs(pts - rows)) < 1e-3       # the table is printed to 4 decimals
    roots = inflate(f.system, pts)
    arb = ArbSystem(f.system.equations, f.system.symbols)
    for r in roots:
        assert r is not None
        assert arb.krawczyk_check(r.unique_lo, r.unique_hi).proven
        assert np.all((f.lo <= r.exist_lo) & (r.exist_hi <= f.hi))   # inside the search domain


def test_formulation_domain_contains_every_equilibrium():
    f = build(load_robot("berti2012-ex1"), tension=(0, 2))
    rows = berti_rows()
    assert np.all((f.lo <= rows) & (rows <= f.hi))


def test_homogeneous_tensions_represent_the_same_equilibria():
    f = build(load_robot("berti2012-ex1"))   # no tension bound: homogeneous coordinates
    rows = berti_rows()
    tau = rows[:, 9:]
    u0 = 1 / np.sqrt(1 + np.sum(tau ** 2, axis=1))
    x = np.hstack([rows[:, :9], tau * u0[:, None], u0[:, None]])
    assert np.all((f.lo <= x) & (x <= f.hi))
    res = np.array([f.system.f_float(newton_polish(f.system, xi)) for xi in x])
    assert np.max(np.abs(res)) < 1e-10


def test_single_cable_families_of_the_4_cable_robot_are_inadmissible():
    r = load_robot("carricato2012-4cable")
    lengths = r.lengths()
    for i in range(4):
        fam, und = single_cable_family(r, lengths, i)
        assert fam == [] and und == []


def test_single_cable_family_arcs_are_admissible():
    # lengthen the other cables so that the hanging family is admissible on some arc
    r = load_robot("berti2012-ex1").with_lengths(["7.5", "30", "30"])
    fam, _ = single_cable_family(r, r.lengths(), 0)
    hanging = [e for e in fam if e.stable]
    assert hanging and hanging[0].family
    e = hanging[0]
    assert abs(e.tensions[0] - 1.0) < 1e-12
    A = r.base_points()
    L = np.array([float(v) for v in r.lengths()])
    # the reported pose: cable 1 taut, the others strictly slack
    d = np.linalg.norm(e.points - A, axis=1)
    assert abs(d[0] - L[0]) < 1e-9 and np.all(d[1:] < L[1:])
