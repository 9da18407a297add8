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

from certify.wfw import (WFWClassifier, add_parser, lp_feasible, lp_margin, mc_volume, wfw_paving,
                         wrench_box_vertices, wrench_matrix)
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
