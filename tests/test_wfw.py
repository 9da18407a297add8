"""Certified wrench-feasible workspace (certify.wfw): soundness against LP feasibility.

Random poses inside INNER boxes must be wrench-feasible and poses inside OUTER
boxes infeasible, by an LP (scipy HiGHS) on the float wrench matrix at the
pose, for every vertex of the required wrench set (tolerated: poses whose LP
margin is within 1e-9 * max(1, tmax) of a tension bound). The batched margin
LP is itself checked here against one plain feasibility LP per pose and vertex,
on a wrench matrix built independently in this file.
"""
from __future__ import annotations

import argparse
import json

import numpy as np
import pytest
from scipy.optimize import linprog

from certify.wfw import (OrientationWFWClassifier, WFWClassifier, rotation_enclosure, wfw_paving,
                         wrench_box_vertices, wrench_matrix)
from certify.wfw_reference import lp_feasible, lp_margin, mc_volume
from intervalcdpr.cli.wfw import add_parser
from intervalcdpr.cli import UsageError
from intervalcdpr.robot import RobotFileError, load_robot

PLANAR_BOX = ([-5.0, -5.0, -1.0], [5.0, 5.0, 1.0])
PLANAR_T = (1.0, 20.0)
G = -9.81 * 3.0                                  # 3 kg payload: -29.43 N
SPATIAL_BOX = ([-2.0, -2.0, G, 0.0, 0.0, -0.1], [2.0, 2.0, G, 0.0, 0.0, 0.1])
SPATIAL_T = (1.0, 3000.0)
SPATIAL_DOMAIN = ([0.1, 0.1, 0.9], [0.3, 0.3, 1.1])


@pytest.fixture(scope="module")
def planar():
    rb = load_robot("planar4-crossed")
    V = wrench_box_vertices(*PLANAR_BOX)
    pav = wfw_paving(rb, *PLANAR_T, V, 0.0, domain=([-2.0, -2.0], [2.0, 2.0]), eps=0.05)
    return rb, V, pav


@pytest.fixture(scope="module")
def spatial():
    rb = load_robot("ipanema1")
    V = wrench_box_vertices(*SPATIAL_BOX)
    pav = wfw_paving(rb, *SPATIAL_T, V, None, domain=SPATIAL_DOMAIN, eps=0.025)
    return rb, V, pav


def sample_in(lo, hi, n, rng):
    """``n`` random points in the union of boxes (box chosen uniformly, then a uniform point)."""
    k = rng.integers(0, len(lo), n)
    return lo[k] + (hi[k] - lo[k]) * rng.random((n, lo.shape[1]))


def check(rb, x, V, tmin, tmax, expect_feasible, rotation=None, base=None, platform=None):
    feas, marginal, s = lp_feasible(rb, x, V, tmin, tmax, rotation, base, platform, n_jobs=2)
    bad = (feas != expect_feasible) & ~marginal
    return int(bad.sum()), int(marginal.sum())


# ----------------------------------------------------------------------------
def _independent_W(a, b, R, x):
    """Unit wrench matrix at one pose, written out again (no shared code)."""
    cols = []
    for ai, bi in zip(a, b):
        r = R @ bi
        u = ai - x - r
        u = u / np.sqrt(u @ u)
        mom = [r[0] * u[1] - r[1] * u[0]] if len(u) == 2 else list(np.cross(r, u))
        cols.append(np.concatenate([u, mom]))
    return np.array(cols).T


def _plain_lp_feasible(W, v, tmin, tmax):
    m = W.shape[1]
    res = linprog(np.zeros(m), A_eq=W, b_eq=-v, bounds=[(tmin, tmax)] * m, method="highs")
    return res.status == 0


def test_margin_lp_matches_plain_lp():
    rng = np.random.default_rng(3)
    for name, box, (tmin, tmax), lo, hi in (
            ("planar4-crossed", PLANAR_BOX, PLANAR_T, [-2, -2], [2, 2]),
            ("ipanema1", SPATIAL_BOX, SPATIAL_T, [-2, -1.5, 0], [2, 1.5, 2])):
        rb = load_robot(name)
        V = wrench_box_vertices(*box)
        x = rng.uniform(lo, hi, (40, len(lo)))
        s = lp_margin(wrench_matrix(rb, x), V, tmin, tmax)
        a, b = rb.base_points(), rb.platform_points()
        R = np.eye(len(lo))
        agree = 0
        for xi, si in zip(x, s):
            W = _independent_W(a, b, R, xi)
            np.testing.assert_allclose(W, wrench_matrix(rb, xi[None])[0], atol=1e-12)
            plain = all(_plain_lp_feasible(W, v, tmin, tmax) for v in V)
            if abs(si) > 1e-6:
                assert plain == (si >= 0)
                agree += 1
        assert agree >= 36


def test_planar_paving_soundness(planar):
    rb, V, pav = planar
    assert pav.complete
    total = 16.0
    vols = pav.volumes()
    # README: about a third of the frame is wrench-feasible at phi = 0
    assert 0.2 * total < vols["inner"] < 0.34 * total
    assert vols["inner"] + vols["outer"] > 0.85 * total
    rng = np.random.default_rng(0)
    xi = sample_in(pav.inner_lo, pav.inner_hi, 5500, rng)
    xo = sample_in(pav.outer_lo, pav.outer_hi, 3000, rng)
    bad_i, marg_i = check(rb, xi, V, *PLANAR_T, True)
    bad_o, marg_o = check(rb, xo, V, *PLANAR_T, False)
    assert bad_i == 0 and bad_o == 0
    assert marg_i + marg_o <= 5


def test_spatial_paving_soundness(spatial):
    """IPAnema 1, R = I, gravity of 3 kg plus fx, fy in [-2, 2] N, mz in [-0.1, 0.1] N m.

    With tensions in [1, 3000] N the outside of the WFW is where a cable would need less
    than 1 N, a violation tiny against the scale of the facets, so the paving near the
    centre is inner and boundary only; OUTER boxes are sampled when there are any.
    """
    rb, V, pav = spatial
    assert pav.complete
    assert len(pav.inner_lo) > 50
    rng = np.random.default_rng(1)
    xi = sample_in(pav.inner_lo, pav.inner_hi, 1500, rng)
    assert check(rb, xi, V, *SPATIAL_T, True)[0] == 0
    if len(pav.outer_lo):
        xo = sample_in(pav.outer_lo, pav.outer_hi, 500, rng)
        assert check(rb, xo, V, *SPATIAL_T, False)[0] == 0


def test_point_boxes_agree_with_lp():
    """Degenerate (point) boxes: the interval test agrees with LP wherever it decides."""
    rng = np.random.default_rng(2)
    stats = {}
    for name, box, (tmin, tmax), lo, hi, n in (
            ("planar4-crossed", PLANAR_BOX, PLANAR_T, [-2, -2], [2, 2], 9000),
            ("ipanema1", SPATIAL_BOX, SPATIAL_T, [-2, -1.5, 0], [2, 1.5, 2], 1000)):
        rb = load_robot(name)
        V = wrench_box_vertices(*box)
        clf = WFWClassifier(rb, tmin, tmax, V)
        x = rng.uniform(lo, hi, (n, len(lo)))
        v = clf.classify_points(x)
        feas, marginal, _ = lp_feasible(rb, x, V, tmin, tmax, n_jobs=2)
        decided = v != 2
        wrong = decided & ((v == 1) != feas) & ~marginal
        stats[name] = (int(wrong.sum()), int((~decided).sum()), n)
        assert wrong.sum() == 0
        assert (~decided).sum() <= 0.01 * n      # undecided points: measure zero in theory
    assert sum(s[2] for s in stats.values()) >= 10_000


def test_eps_refinement_monotone():
    rb = load_robot("planar4-crossed")
    V = wrench_box_vertices(*PLANAR_BOX)
    inner, boundary = [], []
    for eps in (0.4, 0.2, 0.1):
        vol = wfw_paving(rb, *PLANAR_T, V, 0.0, domain=([-2, -2], [2, 2]), eps=eps).volumes()
        inner.append(vol["inner"])
        boundary.append(vol["boundary"])
    assert inner[0] < inner[1] < inner[2]
    assert boundary[0] > boundary[1] > boundary[2]


def test_serial_and_loky_identical():
    rb = load_robot("planar4-crossed")
    V = wrench_box_vertices(*PLANAR_BOX)
    kw = dict(domain=([-2, -2], [2, 2]), eps=0.2, chunk_boxes=100)
    a = wfw_paving(rb, *PLANAR_T, V, 0.0, backend="serial", **kw)
    b = wfw_paving(rb, *PLANAR_T, V, 0.0, backend="loky", n_jobs=2, **kw)
    for k, arr in a.arrays().items():
        assert np.array_equal(arr, b.arrays()[k]), k


def test_uncertain_geometry_and_rotation():
    """Widened anchors (±5 mm) at phi = 10 degrees: INNER holds for perturbed geometries."""
    rb = load_robot("planar4-crossed")
    V = wrench_box_vertices(*PLANAR_BOX)
    tol = 0.005
    clf = WFWClassifier(rb, *PLANAR_T, V, 10.0, geometry_tolerance=tol)
    pav = wfw_paving(rb, domain=([-2, -2], [2, 2]), eps=0.2, classifier=clf)
    nominal = wfw_paving(rb, *PLANAR_T, V, 10.0, domain=([-2, -2], [2, 2]), eps=0.2)
    assert 0 < pav.volumes()["inner"] <= nominal.volumes()["inner"]
    rng = np.random.default_rng(4)
    a0, b0 = rb.base_points(), rb.platform_points()
    bad = 0
    for _ in range(2):
        a = a0 + rng.uniform(-tol, tol, a0.shape) * 0.999
        b = b0 + rng.uniform(-tol, tol, b0.shape) * 0.999
        xi = sample_in(pav.inner_lo, pav.inner_hi, 150, rng)
        xo = sample_in(pav.outer_lo, pav.outer_hi, 150, rng)
        bad += check(rb, xi, V, *PLANAR_T, True, 10.0, a, b)[0]
        bad += check(rb, xo, V, *PLANAR_T, False, 10.0, a, b)[0]
    assert bad == 0


def test_mc_volume_brackets(planar):
    rb, V, pav = planar
    mc = mc_volume(rb, ([-2, -2], [2, 2]), V, *PLANAR_T, 0.0, n_samples=1000, seed=5, n_jobs=2)
    vols = pav.volumes()
    assert vols["inner"] - 4 * mc["stderr"] <= mc["volume"] <= vols["inner"] + vols["boundary"] + 4 * mc["stderr"]


# ----------------------------------------------------------------------------
def _parser():
    p = argparse.ArgumentParser(prog="intervalcdpr")
    sub = p.add_subparsers(dest="command")
    add_parser(sub)
    return p


def _run(argv):
    args = _parser().parse_args(argv)
    return args.func(args)


def test_cli_writes_paving_and_plot(tmp_path):
    out = tmp_path / "wfw.npz"
    png = tmp_path / "wfw.png"
    rc = _run(["wfw", "planar4-crossed", "--wrench", "box: fx=[-5,5], fy=[-5,5], mz=[-1,1]",
               "--tension", "1,20", "--orientation", "fixed:0", "--domain", "x=[-2,2],y=[-2,2]",
               "--eps", "0.2", "--out", str(out), "--plot", str(png), "--quiet"])
    assert rc == 0
    z = np.load(out)
    for k in ("inner_lo", "inner_hi", "outer_lo", "outer_hi", "boundary_lo", "boundary_hi"):
        assert k in z.files
    meta = json.loads((tmp_path / "wfw.json").read_text())
    assert meta["robot"] == "planar4-crossed" and meta["complete"] is True
    assert meta["parameters"]["tension"] == [1.0, 20.0]
    assert meta["volumes"]["inner"] > 0
    assert png.stat().st_size > 1000


def test_cli_spatial_vertices_file_and_slice(tmp_path):
    vf = tmp_path / "v.txt"
    vf.write_text(f"0 0 {G} 0 0 0\n1, 0, {G}, 0, 0, 0\n")
    png = tmp_path / "s.png"
    rc = _run(["wfw", "ipanema1", "--wrench-vertices", str(vf), "--tension", "1,3000",
               "--orientation", "fixed:0,0,0", "--domain", "x=[0.1,0.3],y=[0.1,0.3],z=[0.9,1.1]",
               "--eps", "0.1", "--plot", str(png), "--slice-z", "1.0", "--quiet"])
    assert rc == 0 and png.exists()


@pytest.mark.parametrize("argv, option", [
    (["--wrench", "box: fx=[-5,5]", "--tension=-1,20"], "--tension"),
    (["--wrench", "box: fx=[-5,5]", "--tension", "30,20"], "--tension"),
    (["--wrench", "box: fx=[5,-5]", "--tension", "1,20"], "--wrench"),
    (["--wrench", "box: fz=[0,1]", "--tension", "1,20"], "--wrench"),
    (["--wrench", "box: fx=[0,1]", "--tension", "1,20", "--orientation", "fixed:1,2,3"], "--orientation"),
    (["--wrench", "box: fx=[0,1]", "--tension", "1,20", "--domain", "x=[0,1]"], "--domain"),
    (["--tension", "1,20"], "--wrench"),
    (["--wrench", "box: fx=[0,1]", "--tension", "1,20", "--orientation", "box:phi=[10,-10]"], "--orientation"),
    (["--wrench", "box: fx=[0,1]", "--tension", "1,20", "--orientation", "box:rx=[0,1]"], "--orientation"),
    (["--wrench", "box: fx=[0,1]", "--tension", "1,20", "--orientation", "box:phi=[0,1]",
      "--orientation-mode", "some"], "--orientation-mode"),
    (["--wrench", "box: fx=[0,1]", "--tension", "1,20", "--orientation-mode", "total"], "--orientation-mode"),
    (["--wrench", "box: fx=[0,1]", "--tension", "1,20", "--test", "lp"], "--test"),
    (["--wrench", "box: fx=[0,1]", "--tension", "1,20", "--max-boxes", "0"], "--max-boxes"),
])
def test_cli_errors_name_the_option(argv, option):
    with pytest.raises((UsageError, RobotFileError)) as exc:
        _run(["wfw", "planar4-crossed", *argv])
    msg = str(exc.value)
    assert option in msg and "\n" not in msg


def test_cli_vertex_dimension_and_empty(tmp_path):
    vf = tmp_path / "v.txt"
    vf.write_text("1 2\n3 4\n")
    with pytest.raises(UsageError, match="--wrench-vertices"):
        _run(["wfw", "planar4-crossed", "--wrench-vertices", str(vf), "--tension", "1,20"])
    vf.write_text("# nothing\n")
    with pytest.raises(UsageError, match="--wrench-vertices.*empty"):
        _run(["wfw", "planar4-crossed", "--wrench-vertices", str(vf), "--tension", "1,20"])


def test_classifier_rejects_bad_input():
    rb = load_robot("planar4-crossed")
    with pytest.raises(ValueError, match="tension"):
        WFWClassifier(rb, -1, 2, np.zeros((1, 3)))
    with pytest.raises(ValueError, match="wrench"):
        WFWClassifier(rb, 1, 2, np.zeros((1, 6)))
    with pytest.raises(ValueError, match="empty"):
        WFWClassifier(rb, 1, 2, np.zeros((0, 3)))


# ----------------------------------------------------------------------------
# orientation boxes: interval rotation, total / maximal orientation workspaces
# ----------------------------------------------------------------------------
PHI = (-10.0, 10.0)


def _lp_at(rb, x, phis, V, tmin, tmax):
    """LP margins at poses (x_k, phi_k), grouped by orientation; (feasible, marginal) arrays."""
    feas = np.zeros(len(x), bool)
    marg = np.zeros(len(x), bool)
    for ph in np.unique(phis):
        k = phis == ph
        f, m, _ = lp_feasible(rb, x[k], V, tmin, tmax, float(ph), n_jobs=1)
        feas[k], marg[k] = f, m
    return feas, marg


def test_rotation_interval_encloses_samples():
    for a, b in ((-10.0, 10.0), (80.0, 100.0), (170.0, 190.0), (-3.0, -3.0)):
        lo, hi = rotation_enclosure(3, (a, b))
        for ph in np.linspace(a, b, 41):
            t = np.radians(ph)
            R = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
            assert np.all(lo <= R + 1e-15) and np.all(R - 1e-15 <= hi)
    lo, hi = rotation_enclosure(6, np.array([(-5.0, 5.0), (0.0, 0.0), (10.0, 20.0)]))
    assert np.all(lo <= rotation_enclosure(6, (3.0, 0.0, 15.0))[0]) and np.all(hi >= rotation_enclosure(6, (3.0, 0.0, 15.0))[1])


def test_interval_orientation_boxes_sound():
    """[p] x [phi] INNER / OUTER, for both tests: every sampled (p, phi) agrees with the LP."""
    rb = load_robot("planar4-crossed")
    V = wrench_box_vertices(*PLANAR_BOX)
    rng = np.random.default_rng(11)
    lo = rng.uniform(-1.8, 1.6, (300, 2))
    hi = lo + rng.uniform(0.0, 0.2, (300, 2))
    pieces = [(-10.0, -5.0), (-2.0, 2.0), (5.0, 10.0)]
    xs, ps, want = [], [], []
    for a, b in pieces:
        for test in ("hyperplane", "margin"):
            v = WFWClassifier(rb, *PLANAR_T, V, (a, b), test=test).classify(lo, hi)
            for code, feas in ((1, True), (0, False)):
                idx = np.flatnonzero(v == code)
                if len(idx):
                    x = sample_in(lo[idx], hi[idx], 60, rng)
                    xs.append(x)
                    ps.append(rng.choice(np.linspace(a, b, 9), len(x)))
                    want.append(np.full(len(x), feas))
    x, ph, want = np.concatenate(xs), np.concatenate(ps), np.concatenate(want)
    assert want.any() and (~want).any()
    feas, marg = _lp_at(rb, x, ph, V, *PLANAR_T)
    assert int(((feas != want) & ~marg).sum()) == 0


@pytest.fixture(scope="module")
def orient_pavings():
    rb = load_robot("planar4-crossed")
    V = wrench_box_vertices(*PLANAR_BOX)
    dom = ([-2.0, -2.0], [2.0, 2.0])
    out = {}
    for mode in ("total", "maximal"):
        c = OrientationWFWClassifier(rb, *PLANAR_T, V, PHI, mode=mode, min_piece=1 / 8)
        out[mode] = wfw_paving(rb, domain=dom, eps=0.3, classifier=c)
    return rb, V, out


def test_total_orientation_inner_sound(orient_pavings):
    rb, V, pav = orient_pavings
    p = pav["total"]
    assert len(p.inner_lo) > 0
    rng = np.random.default_rng(3)
    x = sample_in(p.inner_lo, p.inner_hi, 400, rng)
    ph = np.round(rng.uniform(*PHI, len(x)), 1)     # uniform in [a, b] (grouped by 0.1 deg for the LP)
    feas, marg = _lp_at(rb, x, ph, V, *PLANAR_T)
    assert int((~feas & ~marg).sum()) == 0


def test_maximal_orientation_outer_sound(orient_pavings):
    rb, V, pav = orient_pavings
    p = pav["maximal"]
    assert len(p.outer_lo) > 0
    rng = np.random.default_rng(4)
    x = sample_in(p.outer_lo, p.outer_hi, 60, rng)
    for ph in np.linspace(*PHI, 21):
        feas, marg, _ = lp_feasible(rb, x, V, *PLANAR_T, float(ph))
        assert int((feas & ~marg).sum()) == 0, ph


def test_total_constant_maximal_nesting():
    """On one grid of position boxes: inner volumes nest, total <= constant(phi) <= maximal, for phi
    in [a, b]; total INNER => constant INNER, maximal OUTER => constant OUTER, and no pair of
    verdicts contradicts another (e.g. total INNER vs constant OUTER)."""
    rb = load_robot("planar4-crossed")
    V = wrench_box_vertices(*PLANAR_BOX)
    g = np.arange(-2.0, 2.0, 0.2)
    X, Y = np.meshgrid(g, g)
    lo = np.stack([X.ravel(), Y.ravel()], 1)
    hi = lo + 0.2
    vol = 0.04
    kw = dict(min_piece=1 / 8, balance=None)      # always refine the cover down to 1/8 of the range
    tot = OrientationWFWClassifier(rb, *PLANAR_T, V, PHI, mode="total", **kw).classify(lo, hi)
    mx = OrientationWFWClassifier(rb, *PLANAR_T, V, PHI, mode="maximal", **kw).classify(lo, hi)
    assert (tot == 1).any() and (mx == 0).any()
    for ph in (-10.0, -4.0, 0.0, 7.5, 10.0):
        cst = WFWClassifier(rb, *PLANAR_T, V, ph).classify(lo, hi)
        assert vol * (tot == 1).sum() <= vol * (cst == 1).sum() <= vol * (mx == 1).sum()
        assert not np.any((tot == 1) & (cst == 0)) and not np.any((cst == 1) & (mx == 0))
        assert not np.any((tot == 1) & (mx == 0))
        # isotone enclosures: a point orientation inside the pieces certifies at least as much
        # (the converse implications need phi to be a piece midpoint, so they are not asserted)
        assert np.all(cst[tot == 1] == 1) and np.all(cst[mx == 0] == 0)


@pytest.mark.parametrize("phi", [0.0, (-3.0, 3.0)])
def test_margin_and_hyperplane_never_contradict(phi):
    """Random point boxes (and phi as an interval): hyperplane vs margin vs LP."""
    rb = load_robot("planar4-crossed")
    V = wrench_box_vertices(*PLANAR_BOX)
    rng = np.random.default_rng(8)
    x = rng.uniform(-1.9, 1.9, (1500, 2))
    vh = WFWClassifier(rb, *PLANAR_T, V, phi, test="hyperplane").classify(x, x)
    vm = WFWClassifier(rb, *PLANAR_T, V, phi, test="margin").classify(x, x)
    assert not np.any((vh == 1) & (vm == 0)) and not np.any((vh == 0) & (vm == 1))
    assert (vm == 1).sum() > 100 and (vm == 0).sum() > 100
    if np.ndim(phi) == 0:        # point orientation: both tests decide nearly every point
        assert np.mean(vh == vm) > 0.98
    ph = rng.choice(np.linspace(*np.broadcast_to(phi, (2,)), 5), len(x))
    feas, marg = _lp_at(rb, x, ph, V, *PLANAR_T)
    for v in (vh, vm):
        assert int(((v == 1) & ~feas & ~marg).sum()) == 0
        assert int(((v == 0) & feas & ~marg).sum()) == 0


def test_spatial_interval_orientation_sound():
    rb = load_robot("ipanema1")
    V = wrench_box_vertices(*SPATIAL_BOX)
    rot = np.array([(-2.0, 2.0), (-2.0, 2.0), (0.0, 3.0)])
    rng = np.random.default_rng(2)
    lo = rng.uniform(SPATIAL_DOMAIN[0], SPATIAL_DOMAIN[1], (60, 3))
    hi = lo + 0.02
    for test in ("hyperplane", "margin"):
        v = WFWClassifier(rb, *SPATIAL_T, V, rot, test=test).classify(lo, hi)
        idx = np.flatnonzero(v == 1)
        if len(idx):
            x = sample_in(lo[idx], hi[idx], 40, rng)
            for ang in ((2.0, -2.0, 3.0), (-2.0, 1.0, 0.0)):
                feas, marg, _ = lp_feasible(rb, x, V, *SPATIAL_T, ang)
                assert int((~feas & ~marg).sum()) == 0


def test_cli_orientation_box(tmp_path):
    out = tmp_path / "o.npz"
    rc = _run(["wfw", "planar4-crossed", "--wrench", "box: fx=[-5,5], fy=[-5,5], mz=[-1,1]",
               "--tension", "1,20", "--orientation", "box:phi=[-10,10]", "--orientation-mode", "maximal",
               "--orientation-pieces", "8", "--domain", "x=[-1,1],y=[-1,1]", "--eps", "0.25", "--out", str(out),
               "--quiet"])
    assert rc == 0
    meta = json.loads((tmp_path / "o.json").read_text())
    assert meta["parameters"]["orientation_mode"] == "maximal"
    assert meta["volumes"]["inner"] > 0


def test_orientation_classifier_rejects_bad_input():
    rb = load_robot("planar4-crossed")
    V = np.zeros((1, 3))
    with pytest.raises(ValueError, match="mode"):
        OrientationWFWClassifier(rb, 1, 2, V, PHI, mode="some")
    with pytest.raises(ValueError, match="orientation"):
        OrientationWFWClassifier(rb, 1, 2, V, (10.0, -10.0))
    with pytest.raises(ValueError, match="test"):
        WFWClassifier(rb, 1, 2, V, test="lp")


def test_cli_wfw_checkpoint_resumes_to_the_same_paving(tmp_path):
    """A paving stopped by a budget resumes from --checkpoint to the uninterrupted boxes and box count."""
    import numpy as np

    from intervalcdpr.cli import main

    base = ["wfw", "planar4-crossed", "--wrench", "box: fx=[-5,5], fy=[-5,5], mz=[-1,1]", "--tension", "1,20",
            "--orientation", "fixed:0", "--eps", "0.01", "--quiet"]
    ck = str(tmp_path / "ck")
    assert main(base + ["--max-boxes", "9000", "--checkpoint", ck, "--out", str(tmp_path / "a.npz")]) == 0
    assert json.loads((tmp_path / "a.json").read_text())["complete"] is False
    assert main(base + ["--checkpoint", ck, "--out", str(tmp_path / "b.npz")]) == 0
    assert main(base + ["--out", str(tmp_path / "c.npz")]) == 0
    assert json.loads((tmp_path / "b.json").read_text())["stats"]["boxes"] == \
        json.loads((tmp_path / "c.json").read_text())["stats"]["boxes"]
    b, c = np.load(tmp_path / "b.npz"), np.load(tmp_path / "c.npz")

    def rows(a):
        return sorted(map(tuple, a.tolist()))
    for k in ("inner_lo", "inner_hi", "outer_lo", "outer_hi", "boundary_lo", "boundary_hi"):
        assert rows(b[k]) == rows(c[k]), k
    assert len(c["inner_lo"]) > 100


# ----------------------------------------------------------------------------
# the witness test (test="witness": tension witnesses for INNER, a centre direction for OUTER)
# ----------------------------------------------------------------------------

#: IPAnema 1 with a 3 kg payload's weight plus +-10 N, +-1 N m, tensions [1, 100] N
WITNESS_BOX = ([-10.0, -10.0, G - 10.0, -1.0, -1.0, -1.0], [10.0, 10.0, G + 10.0, 1.0, 1.0, 1.0])
WITNESS_T = (1.0, 100.0)


def _random_boxes(rng, lo, hi, n, widths):
    c = rng.uniform(lo, hi, size=(n, len(lo)))
    w = rng.choice(widths, size=(n, 1)) * rng.uniform(0.5, 1.0, size=(n, len(lo)))
    return c - w / 2, c + w / 2


def test_witness_spatial_sound_on_sampled_poses():
    """>= 10^4 poses sampled in INNER and OUTER boxes of the witness test, each decided by the LP:
    0 violations (boxes of widths 0.025-0.2 m all over IPAnema 1's frame)."""
    rb = load_robot("ipanema1")
    V = wrench_box_vertices(*WITNESS_BOX)
    rng = np.random.default_rng(22)
    lo, hi = _random_boxes(rng, [-2.0, -1.5, 0.0], [2.0, 1.5, 2.0], 3000, [0.025, 0.05, 0.1, 0.2])
    v = WFWClassifier(rb, *WITNESS_T, V, test="witness").classify(lo, hi)
    inner, outer = v == 1, v == 0
    assert inner.sum() > 100 and outer.sum() > 300
    xi = sample_in(lo[inner], hi[inner], 5000, rng)
    xo = sample_in(lo[outer], hi[outer], 5000, rng)
    assert check(rb, xi, V, *WITNESS_T, True)[0] == 0
    assert check(rb, xo, V, *WITNESS_T, False)[0] == 0


def test_witness_planar_and_orientation_box_sound():
    """The witness test on the planar robot, at a fixed angle and over an angle interval (every pose
    of [p] x [phi]): sampled poses of INNER / OUTER boxes agree with the LP."""
    rb = load_robot("planar4-crossed")
    V = wrench_box_vertices(*PLANAR_BOX)
    rng = np.random.default_rng(5)
    lo, hi = _random_boxes(rng, [-2.0, -2.0], [2.0, 2.0], 1500, [0.05, 0.1, 0.2, 0.4])
    for phi in (0.0, (-3.0, 3.0)):
        v = WFWClassifier(rb, *PLANAR_T, V, phi, test="witness").classify(lo, hi)
        inner, outer = v == 1, v == 0
        assert inner.sum() > 50 and outer.sum() > 50
        ang = np.zeros(2000) if phi == 0.0 else rng.uniform(*phi, 2000)
        for mask, feasible in ((inner, True), (outer, False)):
            x = sample_in(lo[mask], hi[mask], 2000, rng)
            for a in np.unique(np.round(ang, 0)):
                sel = np.round(ang, 0) == a
                assert check(rb, x[sel], V, *PLANAR_T, feasible, rotation=float(a))[0] == 0


def test_witness_proves_more_inner_boxes_than_hyperplane_on_ipanema():
    """On IPAnema 1 boxes of 0.05 m the witness test certifies more INNER boxes (measured 40 against
    21 of 200) and decides more boxes in all than the hyperplane test (OUTER: 134 both), and the two
    never contradict."""
    rb = load_robot("ipanema1")
    V = wrench_box_vertices(*WITNESS_BOX)
    rng = np.random.default_rng(7)
    lo, hi = _random_boxes(rng, [-2.0, -1.5, 0.0], [2.0, 1.5, 2.0], 200, [0.05])
    vw = WFWClassifier(rb, *WITNESS_T, V, test="witness").classify(lo, hi)
    vh = WFWClassifier(rb, *WITNESS_T, V).classify(lo, hi)
    assert not np.any((vw == 1) & (vh == 0)) and not np.any((vw == 0) & (vh == 1))
    assert (vw == 1).sum() > (vh == 1).sum()
    assert (vw != 2).sum() > (vh != 2).sum()


def test_affine_margin_tensions_balance_every_vertex_near_the_lp_margin():
    """The affine tension family tau(T) = tau0 + R (T - T_c) balances every target (W tau0 = T_c,
    W R = I), its reported margin is the worst over the box's 64 vertices (recomputed here), it
    never exceeds the per-vertex LP margin (lp_margin, HiGHS: an affine family is a restriction)
    and is within 1 N of it at the median of the feasible poses."""
    from certify.wfw import affine_margin_tensions

    rb = load_robot("ipanema1")
    V = wrench_box_vertices(*WITNESS_BOX)
    T = -V
    Tc = 0.5 * (T.max(axis=0) + T.min(axis=0))
    r = 0.5 * (T.max(axis=0) - T.min(axis=0))
    rng = np.random.default_rng(3)
    x = rng.uniform([-1.5, -1.0, 0.3], [1.5, 1.0, 1.7], size=(150, 3))
    W = wrench_matrix(rb, x)
    tau0, R, s = affine_margin_tensions(W, np.broadcast_to(Tc, (len(x), 6)), r, 1.0, 100.0)
    assert np.abs(np.einsum("bnm,bm->bn", W, tau0) - Tc).max() < 1e-9
    assert np.abs(W @ R - np.eye(6)).max() < 1e-12
    tau = tau0[:, None, :] + np.einsum("bmn,pn->bpm", R, T - Tc)                # every vertex
    s_vertices = np.minimum(tau - 1.0, 100.0 - tau).min(axis=(1, 2))
    assert np.abs(s_vertices - s).max() < 1e-9
    s_lp = lp_margin(W, V, *WITNESS_T)
    ok = s_lp > 0.5
    assert ok.sum() > 50
    assert np.all(s[ok] <= s_lp[ok] + 1e-6)
    assert np.median(s_lp[ok] - s[ok]) < 1.0


def test_witness_centre_facets_decide_like_the_lp():
    """The witness test's float hyperplane test at a point (every facet normal of the available
    wrench set) says feasible exactly where the LP does (poses with |LP margin| > 0.01 N)."""
    rb = load_robot("ipanema1")
    V = wrench_box_vertices(*WITNESS_BOX)
    clf = WFWClassifier(rb, *WITNESS_T, V, test="witness")
    x = np.random.default_rng(4).uniform([-2.0, -1.5, 0.0], [2.0, 1.5, 2.0], size=(400, 3))
    _, viol = clf._centre_facets(wrench_matrix(rb, x))
    s_lp = lp_margin(wrench_matrix(rb, x), V, *WITNESS_T)
    clear = np.abs(s_lp) > 0.01
    assert (s_lp[clear] > 0).sum() > 40 and (s_lp[clear] < 0).sum() > 40
    assert np.array_equal(viol[clear] <= 0, s_lp[clear] > 0)


def test_witness_offsets_are_exact():
    """The vertex offsets T_p - T_c of the witness test are exact float differences (rationals)."""
    from fractions import Fraction

    from certify.wfw import _exact_offsets

    rng = np.random.default_rng(9)
    for _ in range(20):
        V = wrench_box_vertices(*np.sort(rng.normal(0, 30, size=(2, 6)), axis=0))
        c, d = _exact_offsets(V)
        assert all(Fraction(float(v)) - Fraction(float(ck)) == Fraction(float(dk))
                   for row, drow in zip(V, d) for v, ck, dk in zip(row, c, drow))


def test_witness_paving_inner_boxes_feasible_by_lp():
    """A witness-test paving of part of IPAnema 1's frame (eps 0.1): 4000 poses sampled in its
    INNER boxes all feasible and 1000 in its OUTER boxes all infeasible by the LP."""
    rb = load_robot("ipanema1")
    V = wrench_box_vertices(*WITNESS_BOX)
    pav = wfw_paving(rb, *WITNESS_T, V, None, domain=([-1.0, -1.0, 0.2], [1.0, 1.0, 1.4]), eps=0.1, test="witness")
    assert pav.complete and len(pav.inner_lo) > 100 and len(pav.outer_lo) > 100
    rng = np.random.default_rng(11)
    assert check(rb, sample_in(pav.inner_lo, pav.inner_hi, 4000, rng), V, *WITNESS_T, True)[0] == 0
    assert check(rb, sample_in(pav.outer_lo, pav.outer_hi, 1000, rng), V, *WITNESS_T, False)[0] == 0
