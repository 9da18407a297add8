"""The DGP: the formulation's equations hold at the published equilibria; single-cable families."""
import dataclasses
import json
import pathlib

import numpy as np
import pytest

from intervalcdpr.krawczyk import inflate, newton_polish
from intervalcdpr.rigorous import ArbSystem
from intervalcdpr.robot import load_robot
from solvers.dgp import single_cable_family, subsets_of
from solvers.formulation import build
from solvers.settings import DgpSettings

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
    # the load point is off the anchors' plane: it has unknowns of its own (degree 2 equations)
    assert f.names[9:12] == ["gx", "gy", "gz"]
    rows = berti_rows()
    tau = rows[:, 9:]
    u0 = 1 / np.sqrt(1 + np.sum(tau ** 2, axis=1))
    G = np.array([f.com(np.r_[r[:9], np.zeros(7)]) for r in rows])
    x = np.hstack([rows[:, :9], G, tau * u0[:, None], u0[:, None]])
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


def _published_rows_matched(eqs, rows, tol=1e-3):
    """For each published row, the equilibria whose existence box (widened by tol) holds it."""
    hits = []
    for r in rows:
        hits.append([k for k, e in enumerate(eqs)
                     if np.all(e.exist_lo - tol <= r) and np.all(r <= e.exist_hi + tol)])
    return hits


@pytest.fixture(scope="module")
def berti_all_taut():
    from solvers.dgp import solve_dgp

    return solve_dgp(load_robot("berti2012-ex1"), taut="all", backend="loky", n_jobs=2)


def test_berti_all_taut_gives_exactly_the_six_published_equilibria(berti_all_taut):
    """Berti et al. 2012, Table 1: 6 equilibria with all cables taut and tensions in [0, 2], and no
    equilibrium with a slack cable (complete search over the 7 taut sets)."""
    res = berti_all_taut
    rows = berti_rows()
    assert res.complete and res.undecided_boxes == []
    assert len(res.subsets) == 7
    assert len(res.equilibria) == 6 and all(e.certified and e.taut == (0, 1, 2) for e in res.equilibria)
    hits = _published_rows_matched(res.equilibria, rows)
    assert sorted(h[0] for h in hits if len(h) == 1) == list(range(6)), hits   # a bijection
    for e in res.equilibria:                                       # tensions enclosed in [0, 2]
        assert np.all(e.tension_lo >= 0) and np.all(e.tension_hi <= 2)
        assert np.all(np.abs(np.linalg.norm(e.points - load_robot("berti2012-ex1").base_points(), axis=1)
                             - [7.5, 10, 9.5]) < 1e-9)
    # stability (Table 3): only row 4 is stable; never guessed (None only if undecidable)
    stable = {hits[k][0]: k + 1 for k in range(6)}
    verdicts = {stable[i]: e.stable for i, e in enumerate(res.equilibria)}
    assert verdicts[4] is True
    assert all(verdicts[k] in (False, None) for k in (1, 2, 3, 5, 6)), verdicts
    assert sum(v is None for v in verdicts.values()) <= 1, verdicts


def carricato_expected():
    p = CASES / "carricato2012-4cable.expected.json"
    if not p.exists():
        pytest.skip("../shared/cases not present")
    return json.loads(p.read_text())


def test_carricato_cables_1_3_taut_give_the_one_stable_equilibrium():
    """Carricato & Abbasnejad 2012, Table 3: with cables 1 and 3 taut, one equilibrium, stable,
    the slack cables 2 and 4 proven slack (complete search over the pair's domain)."""
    from solvers.dgp import solve_dgp

    exp = [e for e in carricato_expected()["equilibria_with_nonnegative_tensions"] if e["taut"] == [1, 3]][0]
    robot = load_robot("carricato2012-4cable")
    res = solve_dgp(robot, taut=[(0, 2)])
    assert res.complete and res.undecided_boxes == []
    assert len(res.equilibria) == 1
    e = res.equilibria[0]
    assert e.certified and e.stable is True and e.taut == (0, 2)
    assert np.max(np.abs(e.com - exp["x"])) < 1e-5
    assert np.max(np.abs(e.tensions - exp["tau"])) < 1e-5 and e.tensions[1] == 0 and e.tensions[3] == 0
    d = np.linalg.norm(e.points - robot.base_points(), axis=1)
    L = np.array([float(v) for v in robot.lengths()])
    assert np.all(np.abs(d[[0, 2]] - L[[0, 2]]) < 1e-9) and np.all(d[[1, 3]] < L[[1, 3]])


@pytest.mark.parametrize("fields", [{"cid_variables": 1},
                                    {"cid_variables": 1, "cid_contractor": "whole"},
                                    {"cid_variables": 2, "cid_contractor": "whole", "cid_gain": 0.3,
                                     "newton_passes": 3}])
def test_dgp_with_cid_finds_the_same_equilibrium_in_fewer_boxes(fields):
    """The DGP contractor with CID (``DgpSettings.cid_variables``: of its first part, or of the whole
    contractor, adaptive per box, with the last step repeated) on Carricato's pair {1, 3}: the same
    certified equilibrium, complete, and fewer boxes than without it."""
    from solvers.dgp import solve_dgp

    robot = load_robot("carricato2012-4cable")
    plain = solve_dgp(robot, taut=[(0, 2)])
    res = solve_dgp(robot, taut=[(0, 2)], settings=dataclasses.replace(DgpSettings(), **fields))
    assert res.complete and plain.complete and len(res.equilibria) == len(plain.equilibria) == 1
    e, p = res.equilibria[0], plain.equilibria[0]
    assert e.certified and e.stable is True and np.max(np.abs(e.com - p.com)) < 1e-9
    assert res.stats["boxes"] < plain.stats["boxes"]


@pytest.mark.parametrize("setting, value", [("quadratic", False), ("polytope_width", 0.2)])
def test_dgp_last_step_and_polytope_settings_find_the_same_equilibrium(setting, value):
    """Carricato's pair {1, 3} with interval Newton instead of the quadratic Krawczyk operator, and with
    the polytope hull on: the same certified stable equilibrium, complete. The quadratic operator
    (the default) needs fewer boxes than Newton; the polytope hull, added, no more."""
    from solvers.dgp import solve_dgp

    robot = load_robot("carricato2012-4cable")
    plain = solve_dgp(robot, taut=[(0, 2)])
    res = solve_dgp(robot, taut=[(0, 2)], settings=dataclasses.replace(DgpSettings(), **{setting: value}))
    assert res.complete and plain.complete and len(res.equilibria) == len(plain.equilibria) == 1
    e, p = res.equilibria[0], plain.equilibria[0]
    assert e.certified and p.certified and e.stable is True and np.max(np.abs(e.com - p.com)) < 1e-9
    if setting == "quadratic":
        assert plain.stats["boxes"] < res.stats["boxes"]
    else:
        assert res.stats["boxes"] <= plain.stats["boxes"]


def test_carricato_all_15_taut_sets_give_the_three_published_equilibria():
    """Carricato & Abbasnejad 2012, Table 3, over every taut set (15): exactly 3 equilibria with
    nonnegative tensions whose slack cables are slack: the 2 with all 4 cables taut, both
    unstable, and the one with cables {1, 3} taut, stable. The search bounds the tensions by
    [0, 2] (the published ones are below 1.6) to keep the test within minutes on 2 cores; the
    unbounded search (homogeneous tensions) is benchmarks/bench_dgp.py's ``carricato`` run."""
    from solvers.dgp import solve_dgp

    robot = load_robot("carricato2012-4cable")
    res = solve_dgp(robot, taut="all", tension=(0, 2), backend="loky", n_jobs=2)
    assert len(res.subsets) == 15 and res.complete and res.undecided_boxes == []
    assert sorted(tuple(e.taut) for e in res.equilibria) == [(0, 1, 2, 3), (0, 1, 2, 3), (0, 2)]
    L = np.array([float(v) for v in robot.lengths()])
    found = sorted(res.equilibria, key=lambda e: (len(e.taut), e.com[1]))
    published = sorted(carricato_expected()["equilibria_with_nonnegative_tensions"],
                       key=lambda x: (len(x["taut"]), x["x"][1]))
    for e, x in zip(found, published):
        assert [i + 1 for i in e.taut] == x["taut"] and e.certified
        assert np.max(np.abs(e.com - x["x"])) < 1e-5
        assert np.max(np.abs(e.tensions - x["tau"])) < 1e-5
        assert np.all(e.tension_lo >= 0) and np.all(e.tension_hi <= 2)
        assert e.stable is x["stable"]
        d = np.linalg.norm(e.points - robot.base_points(), axis=1)
        taut = np.zeros(4, dtype=bool)
        taut[list(e.taut)] = True
        assert np.all(np.abs(d[taut] - L[taut]) < 1e-9) and np.all(d[~taut] < L[~taut])
        assert np.all(e.tensions[~taut] == 0)


SIGN_FREE_RUN = pathlib.Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "dgp-carricato-signfree.json"


def test_carricato_sign_free_run_gives_the_8_real_all_taut_solutions_each_reproven():
    """Carricato & Abbasnejad 2012, §4: with all 4 cables taut and tension signs free, 8 real
    solutions (of 216 complex ones), 2 of them with nonnegative tensions (Table 3, unstable).

    The complete search takes about 4 minutes (1.9 million boxes), too long for the suite, so its
    recorded output is checked here: ``intervalcdpr dgp carricato2012-4cable --taut 1,2,3,4
    --sign-free --backend serial --checkpoint DIR --json
    benchmarks/results/dgp-carricato-signfree.json``. Each of its 8 uniqueness boxes is re-proven
    in arb on the sign-free system built here; the boxes are disjoint, so the 8 solutions are
    distinct; exactly 2 have nonnegative tensions, and they are the published rows."""
    run = json.loads(SIGN_FREE_RUN.read_text())
    robot = load_robot("carricato2012-4cable")
    f = build(robot, taut=(0, 1, 2, 3), sign_free=True)
    assert run["robot"] == "carricato2012-4cable" and run["complete"] is True
    assert run["undecided"]["count"] == 0 and run["lengths"] == [float(v) for v in robot.lengths()]
    eqs = run["equilibria"]
    assert len(eqs) == carricato_expected()["real_solutions_all_taut"] == 8
    arb = ArbSystem(f.system.equations, f.system.symbols)
    boxes = []
    for e in eqs:
        assert e["taut"] == [1, 2, 3, 4] and e["certified"] is True and e["box"]["variables"] == f.names
        ulo, uhi = (np.array(v) for v in e["box"]["unique"])
        assert np.all((f.lo <= ulo) & (uhi <= f.hi))
        assert arb.krawczyk_check(ulo, uhi).proven
        boxes.append((ulo, uhi))
    for i in range(8):
        for j in range(i):
            assert np.any((boxes[i][1] < boxes[j][0]) | (boxes[j][1] < boxes[i][0])), (i, j)
    nonneg = sorted((e for e in eqs if min(e["tensions"]) >= 0), key=lambda e: e["com"][1])
    published = sorted((x for x in carricato_expected()["equilibria_with_nonnegative_tensions"]
                        if x["taut"] == [1, 2, 3, 4]), key=lambda x: x["x"][1])
    assert len(nonneg) == len(published) == 2
    for e, x in zip(nonneg, published):
        assert np.max(np.abs(np.array(e["com"]) - x["x"])) < 1e-5
        assert np.max(np.abs(np.array(e["tensions"]) - x["tau"])) < 1e-5
        assert e["stable"] is x["stable"] is False
    # the other 6 have a tension proven negative (not cable-robot equilibria: stability null)
    for e in eqs:
        if e not in nonneg:
            assert min(e["tension_bounds"][1]) < 0 and e["stable"] is None


def _dgp_json(path, backend: str, more=()) -> dict:
    """`intervalcdpr dgp` on Carricato's pair {1, 3} (tensions in [0, 3]) with ``backend``; the JSON
    without its timing fields."""
    from intervalcdpr.cli import main

    extra, cluster = [], None
    if backend == "loky":
        extra = ["--backend", "loky", "--jobs", "2"]
    elif backend == "dask":
        pytest.importorskip("distributed")
        from distributed import LocalCluster

        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
        extra = ["--backend", "dask", "--scheduler", cluster.scheduler_address]
    try:
        rc = main(["dgp", "carricato2012-4cable", "--taut", "1,3", "--tension-max", "3", "--quiet",
                   "--json", str(path), *extra, *more])
    finally:
        if cluster is not None:
            cluster.close()
    assert rc == 0

    def strip(o):
        if isinstance(o, dict):
            return {k: strip(v) for k, v in o.items() if "time" not in k and k != "rate"}
        if isinstance(o, list):
            return [strip(v) for v in o]
        return o
    return strip(json.loads(path.read_text()))


@pytest.fixture(scope="module")
def serial_dgp_json(tmp_path_factory):
    return _dgp_json(tmp_path_factory.mktemp("dgp") / "serial.json", "serial")


@pytest.mark.parametrize("backend", ["loky", "dask"])
def test_dgp_json_is_the_same_serial_loky_and_dask(tmp_path, backend, serial_dgp_json):
    """The same equilibria, boxes and verdicts whatever the backend (up to timing fields)."""
    assert len(serial_dgp_json["equilibria"]) == 1 and serial_dgp_json["complete"] is True
    assert _dgp_json(tmp_path / f"{backend}.json", backend) == serial_dgp_json


def test_dgp_budget_stopped_run_resumes_from_its_checkpoint(tmp_path, serial_dgp_json):
    """A run stopped by a budget keeps its finished chunks; the same command again completes
    and gives the uninterrupted result, box counts included (up to timing fields)."""
    from intervalcdpr.cli import main

    ck = tmp_path / "ck"
    args = ["dgp", "carricato2012-4cable", "--taut", "1,3", "--tension-max", "3", "--quiet", "--checkpoint", str(ck)]
    # a box budget, so that the run stops at the same place on every machine (the chunk it cuts
    # short is not kept)
    assert main(args + ["--max-boxes", "1000", "--json", str(tmp_path / "a.json")]) == 0
    first = json.loads((tmp_path / "a.json").read_text())
    assert first["complete"] is False
    assert any(p.name.startswith("chunk-") for p in (ck / "taut-1-3").iterdir())
    resumed = _dgp_json(tmp_path / "b.json", "serial", ["--checkpoint", str(ck)])
    assert resumed == serial_dgp_json
    # a checkpoint of other settings is refused with one line, exit 2
    assert main(["dgp", "carricato2012-4cable", "--taut", "1,3", "--tension-max", "2.5", "--quiet",
                 "--checkpoint", str(ck)]) == 2


@pytest.mark.parametrize("field, value", [("batch", 0), ("hc4_passes", 1.5), ("multisect", -1),
                                          ("certify_width", 0.0), ("newton_width", float("nan")),
                                          ("quadratic", 1), ("smear", (("bounded", "sum"),)),
                                          ("smear", (("bounded", "mean"), ("homogeneous", "sumrel"),
                                                     ("homogeneous-signed", "sumrel"))),
                                          ("equilibrium_modes", ("taut",)), ("polytope_variables", ()),
                                          ("cid_contractor", "last"), ("cid_gain", -0.1), ("newton_passes", 0)])
def test_dgp_settings_refuse_bad_values_naming_the_field(field, value):
    from intervalcdpr.errors import InputError

    with pytest.raises(InputError, match=f"DgpSettings.{field}"):
        dataclasses.replace(DgpSettings(), **{field: value})


def test_dgp_settings_doctests():
    import doctest

    import solvers.settings

    assert doctest.testmod(solvers.settings).failed == 0


def test_dgp_settings_are_frozen_and_read_per_tension_mode():
    s = DgpSettings()
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.batch = 4096
    assert s.smear_for("bounded") == "sum" and s.smear_for("homogeneous") == "sumrel"
    assert s.equilibrium_for("bounded") and not s.equilibrium_for("homogeneous-signed")
    # sequences are kept in one normal form, so equal settings have one fingerprint
    assert dataclasses.replace(s, polytope_variables=[0], equilibrium_modes=["bounded"]) == s


@pytest.mark.parametrize("field, value", [("hc4_passes", 3), ("r3_newton_width", 0.1)])
def test_dgp_checkpoint_of_other_settings_is_refused(tmp_path, field, value):
    """The settings are part of the checkpoint's fingerprint: a checkpoint written with other
    :class:`DgpSettings` is refused, not reused, even when the field changed is one this search does
    not read (the R3 gate, in an R1 search); with the same settings it is resumed."""
    from solvers.dgp import solve_dgp

    robot = load_robot("carricato2012-4cable")
    ck = str(tmp_path / "ck")
    first = solve_dgp(robot, taut=[(0, 2)], max_boxes=200, checkpoint=ck)
    assert not first.complete
    with pytest.raises(ValueError, match="other settings"):
        solve_dgp(robot, taut=[(0, 2)], checkpoint=ck, settings=dataclasses.replace(DgpSettings(), **{field: value}))
    assert solve_dgp(robot, taut=[(0, 2)], checkpoint=ck, settings=DgpSettings()).complete


# --- R3: tension-free rank condition (Berti et al. eqs 15-17), tensions recovered afterwards ---

#: a real zero of the R3 system of berti2012-ex1 with all tensions negative (found by Newton multistart,
#: 4 decimals; tensions about -0.571, -0.485, -0.559): not an admissible equilibrium
BERTI_NEGATIVE_R3_ZERO = [3.3572, 3.8149, -5.516, 2.1466, 3.1011, -5.3579, 2.129, 4.5125, -5.4456]


def _r3_root(f, x0):
    from intervalcdpr.krawczyk import inflate, newton_polish

    r = inflate(f.system, newton_polish(f.system, np.asarray(x0, float))[None])[0]
    assert r is not None
    arb = ArbSystem(f.system.equations, f.system.symbols)
    assert arb.krawczyk_check(r.unique_lo, r.unique_hi).proven
    return r


def test_r3_published_equilibria_are_certified_and_their_tensions_recovered():
    from solvers.formulation_r3 import build_r3, recover

    f = build_r3(load_robot("berti2012-ex1"), tension=(0, 2))
    assert f.system.is_square and f.system.nvars == 9 and f.names == build(load_robot("berti2012-ex1")).names[:9]
    rows = berti_rows()
    assert np.all((f.lo <= rows[:, :9]) & (rows[:, :9] <= f.hi))
    for row in rows:
        r = _r3_root(f, row[:9])
        assert np.max(np.abs(r.x - row[:9])) < 1e-3
        rec = recover(f, r.x, r.exist_lo, r.exist_hi, r.unique_lo, r.unique_hi)
        assert rec.verdict == "accepted" and rec.lift_certified, rec.reason
        assert np.all(rec.tension_lo >= 0) and np.all(rec.tension_hi <= 2)
        assert np.max(rec.tension_hi - rec.tension_lo) < 1e-9
        assert np.max(np.abs(rec.tension_lo - row[9:])) < 1e-3          # published to 4 decimals
        # the lifted R1 root is the same zero, with the same tensions
        assert np.all((r.unique_lo <= rec.exist_lo[:9]) & (rec.exist_hi[:9] <= r.unique_hi))


def test_r3_zero_with_negative_tensions_is_rejected_not_promoted():
    from solvers.formulation_r3 import build_r3, recover

    robot = load_robot("berti2012-ex1")
    f = build_r3(robot, tension=(0, 2))
    r = _r3_root(f, BERTI_NEGATIVE_R3_ZERO)
    rec = recover(f, r.x, r.exist_lo, r.exist_hi, r.unique_lo, r.unique_hi)
    assert rec.verdict == "rejected" and np.all(rec.tension_hi < 0), (rec.verdict, rec.reason)
    # without the sign condition the same zero is a (certified) equilibrium
    g = build_r3(robot, sign_free=True)
    rec = recover(g, r.x, r.exist_lo, r.exist_hi, r.unique_lo, r.unique_hi)
    assert rec.verdict == "accepted" and rec.lift_certified and np.all(rec.tension_hi < 0)


def test_r3_search_on_a_sub_box_finds_the_published_equilibria_certified():
    """R3 solve (HC4 & tension filter & Newton, Krawczyk, arb re-check, lift to R1) on the hull of
    published rows 4 and 5 widened by 0.05: complete, exactly those two, tensions and stability as
    published (row 4 stable, row 5 not). The full-box run is in benchmarks/bench_dgp.py."""
    from intervalcdpr.certificate import root_certificate, root_problem, verify
    from solvers.formulation_r3 import solve_subset_r3

    robot = load_robot("berti2012-ex1")
    rows = berti_rows()
    P = rows[[3, 4], :9]
    lo, hi = P.min(axis=0) - 0.05, P.max(axis=0) + 0.05
    assert [k for k in range(6) if np.all((lo <= rows[k, :9]) & (rows[k, :9] <= hi))] == [3, 4]
    eqs, und, res, form = solve_subset_r3(robot, robot.lengths(), (0, 1, 2), (0, 2), domain=(lo, hi))
    assert res.complete and und == [] and res.rejected == []
    assert len(eqs) == 2 and all(e.certified and e.taut == (0, 1, 2) for e in eqs)
    hits = _published_rows_matched(eqs, rows)
    assert [len(h) for h in hits] == [0, 0, 0, 1, 1, 0]
    by_row = {3: eqs[hits[3][0]], 4: eqs[hits[4][0]]}
    for k, e in by_row.items():
        assert np.max(np.abs(e.tensions - rows[k, 9:])) < 1e-3
        assert np.all(e.tension_lo >= 0) and np.all(e.tension_hi <= 2)
        assert e.to_dict()["box"]["variables"] == build(robot, tension=(0, 2)).names   # the R1 output form
    assert by_row[3].stable is True and by_row[4].stable in (False, None)
    # the certificate (lifted R1 equations and boxes) is re-proven by the arb verifier
    cert = root_certificate([root_problem(form.system.equations, form.system.symbols,
                                          [(e.unique_lo, e.unique_hi) for e in eqs],
                                          exist=[(e.exist_lo, e.exist_hi) for e in eqs])])
    assert verify(json.loads(json.dumps(cert))).ok


def test_dgp_formulation_option():
    from intervalcdpr.cli import main
    from solvers.dgp import solve_subset

    r = load_robot("berti2012-ex1")
    with pytest.raises(ValueError, match="formulation"):
        solve_subset(r, r.lengths(), (0, 1, 2), (0, 2), formulation="r2")
    assert main(["dgp", "berti2012-ex1", "--formulation", "r2"]) == 2      # usage error, one line
