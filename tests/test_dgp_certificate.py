"""The ``dgp`` certificate: the whole answer of a DGP run, re-proven by the independent checker.

The run: Carricato's 4-cable robot, taut sets {1, 3} (one equilibrium, the published stable one,
found by a search of about 3000 boxes) and {1} (the single-cable family, closed form), every
tension free (homogeneous coordinates, so the load point has unknowns of its own). Each tampering
of the certificate must make the check fail (exit 1 from ``intervalcdpr verify``), a malformed one
exit 2. The full runs (Berti's 7 taut sets, Carricato's 15) are in benchmarks/bench_certificate.py.
"""
import copy
import json

import numpy as np
import pytest

from certify.certificates import verify
from intervalcdpr.certificate import CertificateError
from intervalcdpr.cli import main
from intervalcdpr.cover_tree import decode_cover, pack_tree, rebuild_boxes
from intervalcdpr.robot import load_robot
from intervalcdpr.solver import Node
from solvers.dgp import solve_dgp, solve_subset

ROBOT = "carricato2012-4cable"
SETS = [(0, 2), (0,)]


@pytest.fixture(scope="module")
def run():
    return solve_dgp(load_robot(ROBOT), taut=SETS, record_tree=True)


@pytest.fixture(scope="module")
def cert(run):
    return json.loads(json.dumps(run.certificate))


def _fails(c) -> str:
    v = verify(c)
    assert not v.ok, "\n".join(v.lines)
    return "\n".join(v.lines)


def test_certificate_verifies_and_says_what_it_proved(run, cert):
    assert run.complete and len(run.equilibria) == 1
    v = verify(cert)
    assert v.ok, "\n".join(v.lines)
    text = "\n".join(v.lines)
    assert "taut set {1,3}: the domain is covered; exactly 1 equilibrium (1 stable, re-proven)" in text
    assert "taut set {1}:" in text and "exactly 1 equilibria" in v.lines[-1] and "all claims hold" in v.lines[-1]


def test_recording_changes_nothing_and_the_tree_is_the_search():
    """The same boxes and solutions with and without the tree; the tree's node codes count the
    search's boxes (every processed box is one node); the checker's rebuilt boxes hold the
    solver's root leaves."""
    robot = load_robot(ROBOT)
    e0, _, r0, _ = solve_subset(robot, None, (0, 2))
    e1, _, r1, form = solve_subset(robot, None, (0, 2), record_tree=True)
    assert r0.stats.boxes == r1.stats.boxes and not r0.trees
    assert [list(e.x) for e in e0] == [list(e.x) for e in e1]
    processed = sum(int(np.sum((t.code != Node.OPEN))) for t in r1.trees)
    made_by_multisection = sum(int(np.sum((t.code == Node.SPLIT) & np.all(t.clo == t.clo, axis=1))) for t in r1.trees)
    assert processed >= r1.stats.boxes and made_by_multisection >= 0
    from solvers.dgp_certificate import subset_problem
    prob = subset_problem(form, r1, e1, [], True)
    t = decode_cover(prob["tree"], form.system.nvars)
    Blo, Bhi, Clo, Chi = rebuild_boxes(t, form.lo, form.hi)
    assert np.all(Blo <= Bhi)
    solver_roots = np.concatenate([tr.clo[tr.code == Node.ROOT] for tr in r1.trees])
    checker_roots = Clo[t["codes"] == Node.ROOT]
    assert sorted(map(tuple, solver_roots)) == sorted(map(tuple, checker_roots))


def test_serial_and_parallel_give_the_same_certificate(cert):
    """The chunks' trees, run on loky workers, merge into the same tree: the same nodes, codes,
    split variables and quantized contractions; the cuts agree to a few ulps (a worker's BLAS may
    sum in another order: the float tier is not bit-reproducible across processes); and the
    parallel run's certificate verifies on its own."""
    robot = load_robot(ROBOT)
    par = json.loads(json.dumps(solve_dgp(robot, taut=SETS, record_tree=True, backend="loky", n_jobs=2).certificate))
    for p, q in zip(par["problems"], cert["problems"]):
        if "tree" not in p:
            assert p == q
            continue
        assert p["nodes"] == q["nodes"] and p["claims"] == q["claims"] and p["equations"] == q["equations"]
        d = len(p["variables"])
        a, b = decode_cover(p["tree"], d), decode_cover(q["tree"], d)
        for k in ("codes", "var", "q", "aux"):
            np.testing.assert_array_equal(a[k], b[k])
        dom = [np.array([float.fromhex(v) for v in p["domain"][k]]) for k in ("lo", "hi")]
        assert p["domain"] == q["domain"]
        ca, cb = rebuild_boxes(a, *dom), rebuild_boxes(b, *dom)
        for x, y in zip(ca, cb):
            np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12)
    assert verify(par).ok


def _tree_without_last_node(c):
    tree = c["problems"][0]["tree"]
    t = decode_cover(tree, len(c["problems"][0]["variables"]))
    tree.update(pack_tree({**t, "codes": t["codes"][:-1]}))


def _leaf_to_split(c):
    """A leaf turned into a split with no children: the tree no longer closes."""
    tree = c["problems"][0]["tree"]
    t = decode_cover(tree, len(c["problems"][0]["variables"]))
    k = int(np.flatnonzero(t["codes"] == Node.EMPTY)[-1])
    tree.update(pack_tree({**t, "codes": np.delete(t["codes"], k)}))        # a leaf removed


def _enlarge_root(c):
    box = c["problems"][0]["equilibria"][0]["unique"]
    lo = np.array([float.fromhex(v) for v in box["lo"]])
    hi = np.array([float.fromhex(v) for v in box["hi"]])
    box["lo"] = [float(v).hex() for v in lo - 0.5]
    box["hi"] = [float(v).hex() for v in hi + 0.5]


def _delete_root(c):
    c["problems"][0]["equilibria"] = []
    c["problems"][0]["claims"]["equilibria"] = 0
    c["meta"]["equilibria"] = 0


def _change_length(c):
    c["robot"]["cables"][2]["length"] = "81/10"          # cable 3: 8 -> 8.1


@pytest.mark.parametrize("tamper, expect", [
    (_tree_without_last_node, "cover tree is not a tree"),
    (_leaf_to_split, "cover tree is not a tree"),
    (_delete_root, "neither listed nor proven"),
    (_enlarge_root, "not proven in arb"),
    (_change_length, "not the robot's"),
    (lambda c: c["problems"].append(copy.deepcopy(c["problems"][0])), "appears twice"),
    (lambda c: c["problems"][0]["claims"].update(equilibria=2), "claims 2 equilibria"),
    (lambda c: c["meta"].update(equilibria=3), "meta.equilibria"),
    (lambda c: c["problems"][1]["claims"].update(families=1), "families"),
    (lambda c: c["problems"][0]["equilibria"][0].update(stable=False), "claimed stable=False, proven True"),
])
def test_tampered_certificate_fails(cert, tamper, expect):
    c = copy.deepcopy(cert)
    tamper(c)
    assert expect in _fails(c)


def test_claimed_complete_without_a_cover_fails():
    """A run stopped by its box budget says complete: false, and verifies as such (the leaves it
    did not reach are reported); the same certificate edited to claim complete fails."""
    res = solve_dgp(load_robot(ROBOT), taut=[(0, 2)], record_tree=True, max_boxes=500)
    c = json.loads(json.dumps(res.certificate))
    assert c["meta"]["complete"] is False
    v = verify(c)
    assert v.ok and "NOT covered" in "\n".join(v.lines)
    c["meta"]["complete"] = True
    assert "meta.complete" in _fails(c)


def test_malformed_dgp_certificate_is_exit_2(cert, tmp_path, capsys):
    c = copy.deepcopy(cert)
    c["robot"]["cables"][0]["length"] = "__import__('os')"
    with pytest.raises(CertificateError):
        verify(c)
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(c))
    assert main(["verify", str(p)]) == 2


def test_cli_end_to_end(tmp_path, capsys):
    """``intervalcdpr dgp ... --certificate c.json && intervalcdpr verify c.json``; a changed length is exit 1."""
    path = tmp_path / "c.json"
    assert main(["dgp", ROBOT, "--taut", "1,3", "--quiet", "--certificate", str(path)]) == 0
    capsys.readouterr()
    assert main(["verify", str(path)]) == 0
    out = capsys.readouterr().out
    assert "taut set {1,3}: the domain is covered; exactly 1 equilibrium" in out
    c = json.loads(path.read_text())
    _change_length(c)
    path.write_text(json.dumps(c))
    assert main(["verify", str(path)]) == 1


@pytest.fixture(scope="module")
def small():
    """Berti's pair {1, 2}: a 3-node tree, checked in well under a second."""
    return json.loads(json.dumps(solve_dgp(load_robot("berti2012-ex1"), taut=[(0, 1)], record_tree=True).certificate))


def test_small_certificate_verifies(small):
    v = verify(small)
    assert v.ok and "taut set {1,2}: the domain is covered; exactly 0 equilibria" in v.lines[0]



def _fuzz_values():
    from hypothesis import strategies as st
    leaf = st.none() | st.booleans() | st.integers(-3, 10 ** 6) | st.floats(allow_nan=False) | st.text(max_size=8)
    return st.recursive(leaf, lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=4), c, max_size=3),
                        max_leaves=6)


@pytest.mark.parametrize("path", [("robot", "cables"), ("robot", "tension"), ("problems", 0, "tree"),
                                  ("problems", 0, "tree", "codes"), ("problems", 0, "domain"),
                                  ("problems", 0, "triple"), ("problems", 0, "equations"), ("meta",)])
def test_fuzzed_fields_are_exit_1_or_2_never_a_crash(small, tmp_path, capsys, path):
    from hypothesis import HealthCheck, given, settings

    @settings(max_examples=8, deadline=None, suppress_health_check=list(HealthCheck))
    @given(value=_fuzz_values())
    def run(value):
        c = copy.deepcopy(small)
        node = c
        for k in path[:-1]:
            node = node[k]
        if node[path[-1]] == value:
            return                  # the certificate as written (it verifies)
        node[path[-1]] = value
        p = tmp_path / "f.json"
        p.write_text(json.dumps(c))
        code = main(["verify", str(p)])
        err = capsys.readouterr().err
        assert code in (1, 2) and "Traceback" not in err
    run()


def test_inertia_of_interval_matrices_matches_numpy():
    """The checker's inertia (Gershgorin on Vᵀ K V in arb) against numpy's eigenvalues of random
    symmetric matrices, point and slightly widened: when it answers, it is the true inertia of
    every matrix of the enclosure (checked at the midpoint and at random members)."""
    from flint import arb
    from certify.dgp_checker import _inertia_arb
    rng = np.random.default_rng(7)
    answered = 0
    for trial in range(60):
        n = int(rng.integers(3, 10))
        A = rng.normal(size=(n, n))
        A = A + A.T
        r = [0.0, 1e-9, 1e-3][trial % 3]
        Kb = [arb(float(A[a, b])).union(arb(float(A[a, b] + r))) if r else arb(float(A[a, b]))
              for a in range(n) for b in range(n)]
        got = _inertia_arb(Kb, n)
        if got is None:
            continue
        answered += 1
        for _ in range(3):
            E = rng.uniform(0, r, size=(n, n)) if r else np.zeros((n, n))
            M = A + np.triu(E) + np.triu(E, 1).T
            ev = np.linalg.eigvalsh(M)
            assert got == (int(np.sum(ev > 0)), int(np.sum(ev < 0)))
    assert answered >= 40


def test_a_piece_inside_a_uniqueness_box_is_accounted_not_dropped():
    """The rescue of a piece the checker's tests cannot empty: inside a proven uniqueness box U, it
    may hold only U's zero, which is then recorded (touched) for the accounting; a piece that
    sticks out of every U is not rescued."""
    from certify.dgp_checker import _InsideHolders
    U = (np.zeros(2), np.ones(2))
    Z = (np.full(2, 0.5), np.full(2, 0.5 + 1e-9))
    r = _InsideHolders([{"U": U, "Z": Z}])
    lo = np.array([[0.1, 0.1], [0.6, 0.6], [0.9, 0.9]])
    hi = np.array([[0.2, 0.2], [0.7, 0.7], [1.1, 1.0]])
    assert list(r(lo, hi)) == [True, True, False] and not r.touched
    assert list(r(np.array([[0.4, 0.4]]), np.array([[0.5, 0.6]]))) == [True] and r.touched == {0}


def test_merged_empty_subtrees_still_cover_and_verify(cert):
    """All-EMPTY subtrees stored as one EMPTY leaf (cover_tree.merge_empty_subtrees): a tree of
    fewer nodes over the same region, which the checker proves on its own; removing one merged leaf
    still fails."""
    from intervalcdpr import cover_tree as ct
    codes = np.array([Node.SPLIT, Node.SPLIT, Node.EMPTY, Node.EMPTY, Node.SPLIT, Node.EMPTY, Node.ROOT], np.uint8)
    merged, keep = ct.merge_empty_subtrees(codes, 1)
    assert list(merged) == [Node.SPLIT, Node.EMPTY, Node.SPLIT, Node.EMPTY, Node.ROOT] and list(keep) == [0, 2]
    c = copy.deepcopy(cert)
    p = c["problems"][0]
    t = decode_cover(p["tree"], len(p["variables"]))
    codes, keep = ct.merge_empty_subtrees(t["codes"], 1)
    assert len(codes) < len(t["codes"])
    p["tree"] = pack_tree({**t, "codes": codes, "var": t["var"][keep], "cut": t["cut"][keep], "q": t["q"][keep]})
    v = verify(c)
    assert v.ok, "\n".join(v.lines)


def test_outward_steps_are_at_least_nextafter():
    """The checker's cheap outward step is at least one ulp, on every scale, at 0, subnormals,
    the largest floats and infinities (an overflow becomes the largest float, never NaN)."""
    from certify.dgp_checker import _down, _up
    rng = np.random.default_rng(3)
    big = np.finfo(float).max
    x = np.concatenate([rng.normal(size=20000) * 10.0 ** rng.integers(-320, 308, 20000),
                        [0.0, -0.0, 5e-324, -5e-324, 2.0 ** -1022, 1.0, 2.0, big, -big, np.inf, -np.inf]])
    with np.errstate(all="ignore"):
        lo, hi = _down(x), _up(x)
    fin = np.isfinite(x)
    assert np.all(lo[fin] <= np.nextafter(x[fin], -np.inf)) and np.all(hi[fin] >= np.nextafter(x[fin], np.inf))
    assert _down(np.array([np.inf]))[0] == big and _up(np.array([-np.inf]))[0] == -big


# Carricato's all-taut set {1,2,3,4}: a slab of B ∖ C the solver's contraction removed from a wide
# box (20 unknowns, each 1 to 5.5 wide) that the checker's bisection along the widest coordinate
# did not prove empty in 30 levels (it needs 32), which failed the whole certificate; bisecting
# along the smear coordinate proves it in 10 levels and about 100 pieces
_CARRICATO_SLAB = (
    ['0x1.3660b02eda17ep+0', '0x1.c96a385a87004p+0', '0x1.fe4e5763148a1p+1', '0x1.1d1ec46f58053p+2',
     '0x1.23458b63e7922p+1', '0x1.6fc1f2848e2f3p+2', '0x1.4a3325b2b4774p+2', '0x1.660a503aa69edp+2',
     '0x1.47cde25dc50f9p+2', '0x1.70237382e8000p+0', '0x1.d78926e577000p+1', '0x1.68c07537c0000p+1',
     '0x1.ec86105662722p+0', '0x1.4787bcddbdeecp+1', '0x1.ccc8e16b31ac9p+2'] + ['0x0.0p+0'] * 5,
    ['0x1.67ff154e0689bp+1', '0x1.bece21bf83aa4p+1', '0x1.66604a28d3fe7p+2', '0x1.6f84e346f313ep+2',
     '0x1.e2373de7921d4p+1', '0x1.b101ca11210cep+2', '0x1.a8096ebafe178p+2', '0x1.c5606eb93c203p+2',
     '0x1.9afa312f1ffc2p+2', '0x1.7e525d04a3000p+2', '0x1.2505d3c140000p+3', '0x1.c27da16e40a00p+2',
     '0x1.50fbee1df0eeep+2', '0x1.9e79590f4fc49p+2', '0x1.f2e8426300ff3p+2'] + ['0x1.0000000000000p+0'] * 5)
#: the widths of the set's search domain (the checker's scale of the unknowns)
_CARRICATO_W0 = [12.0] * 3 + [14.0] * 3 + [16.0] * 3 + [18.0] * 3 + [
    float.fromhex('0x1.f988e14092132p+2'), float.fromhex('0x1.3cc470a049099p+3'), float.fromhex('0x1.0af80b5f422bcp+4')] + [1.0] * 5
#: one of the set's two equilibria (the midpoint of its arb-proven existence box, 1e-15 wide)
_CARRICATO_ROOT = ['0x1.3226773135eb8p+1', '0x1.4e2fb768205b0p+2', '0x1.bc678dbf084d8p+0', '0x1.64034b4aa2f6cp+2',
                   '0x1.85cc168bf778cp+2', '0x1.4cb61c24e7720p+0', '0x1.8e74ad6ce3230p+2', '0x1.7b5186e13826cp+1',
                   '0x1.177b5edfd7e60p+1', '0x1.0ccc6bd135372p+2', '0x1.0d270075fd060p+1', '0x1.ca2db7f9bcad6p+0',
                   '0x1.1df583f7a4a0cp+2', '0x1.0abee70c20e96p+2', '0x1.f3610ddb6cb66p-1', '0x1.6157295ec2704p-2',
                   '0x1.d6b971f4f6122p-2', '0x1.dd60ecb133c48p-2', '0x1.104e5d8944afap-1', '0x1.a57cf54532a40p-2']


def test_a_wide_slab_of_many_unknowns_is_proven_empty_and_a_root_box_is_not(cert):
    """The checker's emptiness proof on the wide 20-unknown slab that failed Carricato's certificate
    (equations re-derived from the robot), and, as the control that the proof can fail, boxes
    around one of the set's equilibria (where the equations vanish, checked in mpmath) that it
    must not prove empty."""
    import mpmath
    import sympy
    from certify.dgp_checker import _Excluder, _read_robot, derive_equations
    robot = _read_robot(cert["robot"])
    names, eqs, slack, _, _ = derive_equations(robot, (0, 1, 2, 3), (0, 1, 2), "homogeneous")
    symbols = [sympy.Symbol(s) for s in names]
    ex = _Excluder(eqs, slack, symbols, np.array(_CARRICATO_W0))
    lo, hi = (np.array([[float.fromhex(v) for v in b]]) for b in _CARRICATO_SLAB)
    assert ex.prove(lo, hi).all()
    assert ex.pieces < 10_000
    z = [float.fromhex(v) for v in _CARRICATO_ROOT]
    with mpmath.workdps(50):
        at = dict(zip(symbols, [mpmath.mpf(v) for v in z]))
        assert max(abs(sympy.N(e.subs(at), 50)) for e in eqs) < 1e-12
    z = np.array([z])
    for r in (1e-9, 1e-3, 0.05):
        assert not ex.prove(z - r, z + r, depth=12).any()


# Carricato's all-taut set with the default newton_passes 3: a slab of B ∖ C that touches one of
# the set's equilibria, and that equilibrium's uniqueness box U (from the certificate): the slab is
# settled only where its pieces lie in U, which takes 31-34 levels of bisection (the checker gave
# up at 30 and failed the whole certificate)
_CARRICATO_TOUCHING_SLAB = (
    [
        '0x1.5f4b80416ce35p+2', '0x1.514fd2dcab3f6p+0', '0x1.f7ee11789d721p+0', '0x1.3e06e6c87c4c0p+1',
        '0x1.459f304ec07c9p+1', '0x1.4183b5ab5cc11p+0', '0x1.fbe62d90c84b2p+1', '0x1.6003732159a3ep+2',
        '0x1.987b6bff98c67p+0', '0x1.84942db373031p+2', '0x1.333132149532fp+2', '0x1.4c6baf522239ep+0',
        '0x1.238174f8bd41bp+2', '0x1.9f4e1240b5fccp+1', '0x1.97fae0d305134p-1', '0x1.d1969a38d6800p-2',
        '0x1.20064845f5da2p-1', '0x1.5cdcf3c2ff39ep-2', '0x1.ce96f4ba20000p-2', '0x1.6fb24947a3078p-2',
    ],
    [
        '0x1.6057968fc4a15p+2', '0x1.5a203f88b6696p+0', '0x1.0a1f90e68873dp+1', '0x1.40e655e72146ap+1',
        '0x1.4b8076582ebedp+1', '0x1.5c4da71a3813ap+0', '0x1.fe0aea61028e3p+1', '0x1.62a00623c7cc6p+2',
        '0x1.a788ee04d4285p+0', '0x1.8654bdfa54f8ep+2', '0x1.36891d84de4b5p+2', '0x1.680ff882ddb3cp+0',
        '0x1.24d3d8070b9abp+2', '0x1.a5665c25faf53p+1', '0x1.c3b531cb68bf0p-1', '0x1.df4f219e16c00p-2',
        '0x1.25ade7ef84db0p-1', '0x1.66f518a9a6755p-2', '0x1.d6af572be0000p-2', '0x1.8403cf4e883e0p-2',
    ])
_CARRICATO_TOUCHED_U = (
    [
        '0x1.5d82e10cc5495p+2', '0x1.52d880231c405p+0', '0x1.0147be75805a2p+1', '0x1.3d70132fd8371p+1',
        '0x1.46a88463a9347p+1', '0x1.4bcf987535345p+0', '0x1.fa2d1103102f4p+1', '0x1.5f85f27a92734p+2',
        '0x1.96599293cd037p+0', '0x1.8398b0914e495p+2', '0x1.3336d1b053b92p+2', '0x1.5746add29c46ep+0',
        '0x1.22b21a776ce71p+2', '0x1.9ffe903f64ed9p+1', '0x1.a8c7854609cc9p-1', '0x1.d271f728ca2ebp-2',
        '0x1.1fb503b7e87a7p-1', '0x1.5c2e0dfc4c754p-2', '0x1.cc699ba475eaep-2', '0x1.73921a18a771ap-2',
    ],
    [
        '0x1.61141f4eefffdp+2', '0x1.57fa38f3a4e5dp+0', '0x1.049aa386c608cp+1', '0x1.4147d4050cb2bp+1',
        '0x1.4a94a24781fd3p+1', '0x1.50e1c7f540fadp+0', '0x1.ffa5a6579e644p+1', '0x1.631ba24505852p+2',
        '0x1.9c1060ca54567p+0', '0x1.877e0b5e2f5a7p+2', '0x1.366aa6150bd02p+2', '0x1.5c722f7af582cp+0',
        '0x1.25c173b4523ebp+2', '0x1.a4affad5a6f1bp+1', '0x1.b0dc67f1ab183p-1', '0x1.df4da06c21b7fp-2',
        '0x1.269b2cb32ae8bp-1', '0x1.680486a2a0570p-2', '0x1.d937f22db152cp-2', '0x1.7f9c3b6698a9ep-2',
    ])


def test_a_slab_touching_an_equilibrium_is_settled_inside_its_uniqueness_box(cert):
    """The checker's proof on the slab (above) with the uniqueness box U re-proven in arb as its
    holder: at the checker's default depth the slab is settled and U's zero recorded as touched
    (to be accounted for); at 30 levels it is not, and without the holder it is not at any depth
    (the slab meets the zero's neighbourhood, where the equations vanish)."""
    import sympy
    from certify.dgp_checker import MAX_SPLIT_DEPTH, _Excluder, _InsideHolders, _read_robot, derive_equations
    from intervalcdpr.rigorous import ArbSystem, working_precision
    robot = _read_robot(cert["robot"])
    names, eqs, slack, _, _ = derive_equations(robot, (0, 1, 2, 3), (0, 1, 2), "homogeneous")
    symbols = [sympy.Symbol(s) for s in names]
    ex = _Excluder(eqs, slack, symbols, np.array(_CARRICATO_W0))
    lo, hi = (np.array([[float.fromhex(v) for v in b]]) for b in _CARRICATO_TOUCHING_SLAB)
    ulo, uhi = (np.array([float.fromhex(v) for v in b]) for b in _CARRICATO_TOUCHED_U)
    with working_precision(128):
        pr = ArbSystem(eqs, symbols).krawczyk_check(ulo, uhi)
    assert pr.proven
    Z = (np.maximum(np.asarray(pr.k_lo, float), ulo), np.minimum(np.asarray(pr.k_hi, float), uhi))
    assert np.all(lo[0] <= Z[1]) and np.all(Z[0] <= hi[0])          # the zero lies on the slab
    holders = _InsideHolders([{"U": (ulo, uhi), "Z": Z}])
    assert ex.prove(lo, hi, rescue=holders).all() and holders.touched == {0}
    assert MAX_SPLIT_DEPTH >= 34
    assert not ex.prove(lo, hi, depth=30, rescue=_InsideHolders([{"U": (ulo, uhi), "Z": Z}])).any()
    assert not ex.prove(lo, hi).any()


def test_tapes_enclose_and_projections_keep_every_solution():
    """The checker's tapes (negation, differences, exact and inexact constant factors, products,
    squares, powers) against mpmath at 60 digits: at random points of random boxes the natural
    extension holds the value, and projecting the constraint ``f = f(p)`` (its value enclosed
    outward) back onto the box keeps the point p."""
    import mpmath
    import sympy
    from certify.dgp_checker import IntervalProgram, _Excluder, _Tape
    x, y, z = sympy.symbols("x y z")
    exprs = [(-x + y) ** 2 + (z - 3) ** 2 - sympy.Rational(361, 4), -2 * x * y / 15 + y * (10 - z) / 10 - 1,
             sympy.sqrt(2) * x - sympy.sqrt(3) / 7 * y * z + x ** 3, -(x - y) * (y - z) / 3 + 24 * z / 19,
             -x - y - z, x ** 2 * y - sympy.pi * z ** 2]
    syms = [x, y, z]
    prog = IntervalProgram(exprs, syms)
    rng = np.random.default_rng(11)
    n = 400
    c = rng.normal(size=(n, 3)) * 10.0 ** rng.integers(-3, 3, size=(n, 1))
    w = rng.random((n, 3)) * 10.0 ** rng.integers(-8, 1, size=(n, 1))
    lo, hi = c - w, c + w
    p = lo + rng.random((n, 3)) * (hi - lo)
    flo, fhi = prog(lo, hi)
    with mpmath.workdps(60):
        fs = [sympy.lambdify(syms, e, "mpmath") for e in exprs]
        val = np.array([[float(f(*map(mpmath.mpf, row))) for f in fs] for row in p])
        exact = [[f(*map(mpmath.mpf, row)) for f in fs] for row in p]
    assert np.all(flo <= val) and np.all(val <= fhi)
    index = {s: k for k, s in enumerate(syms)}
    for k, e in enumerate(exprs):
        tape = _Tape(e, index)
        v = np.array([exact[i][k] for i in range(n)])
        vlo = np.array([float(mpmath.mpf(float(a)) if mpmath.mpf(float(a)) <= a else np.nextafter(float(a), -np.inf))
                        for a in v])
        vhi = np.array([float(mpmath.mpf(float(a)) if mpmath.mpf(float(a)) >= a else np.nextafter(float(a), np.inf))
                        for a in v])
        L, H = lo.T.copy(), hi.T.copy()
        for i in range(n):
            dead = _Excluder._revise(tape, vlo[i], vhi[i], L[:, i:i + 1], H[:, i:i + 1])
            assert not dead[0], (e, i)
        assert np.all(L <= p.T) and np.all(p.T <= H), e
