"""Certified kinematic sensitivity, controllable workspace and FKS (certify/sensitivity.py).

Oracles: the checked values of ../shared/cases/khalilpour2012-{3,4}rpr.expected.json, the closed-form
singularity circle of the symmetric 3-RPR, and independent float computations written here (vertex
enumeration with numpy, positive spanning by LP with scipy).
"""
from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest

from certify import sensitivity as sens
from intervalcdpr.cli import UsageError, _Parser
from intervalcdpr.paver import PavingVerdict, load_paving
from intervalcdpr.robot import load_robot

R3 = load_robot("khalilpour2012-3rpr")
R4 = load_robot("khalilpour2012-4rpr")
RC = load_robot("planar4-crossed")
TINY = (np.array([[-1e-9, -1e-9]]), np.array([[1e-9, 1e-9]]))


# ----------------------------------------------------------------------------
# independent float reference (own Jacobian, own enumeration)
# ----------------------------------------------------------------------------

def ref_jacobian(robot, poses, phi_rad, unit=False):
    a = np.array([[float(v) for v in c.base] for c in robot.cables])
    b = np.array([[float(v) for v in c.platform] for c in robot.cables])
    R = np.array([[math.cos(phi_rad), -math.sin(phi_rad)], [math.sin(phi_rad), math.cos(phi_rad)]])
    r = b @ R.T                                         # (m, 2)
    n = poses[:, None, :] + r[None] - a[None]            # (N, m, 2)
    mom = r[None, :, 0] * n[..., 1] - r[None, :, 1] * n[..., 0]
    K = np.concatenate([n, mom[..., None]], axis=-1)
    if unit:
        K = K / np.linalg.norm(n, axis=-1, keepdims=True)
    return K


def ref_sigma(K, index, norm, tol=1e-9):
    """max of the index norm over the vertices of {x : |K x|_inf <= 1}: all 3-row subsets, all 8 signs."""
    N, m = K.shape[:2]
    out = np.zeros(N)
    for S in itertools.combinations(range(m), 3):
        rest = [i for i in range(m) if i not in S]
        for s in itertools.product((1.0, -1.0), repeat=3):
            v = np.linalg.solve(K[:, S, :], np.broadcast_to(np.array(s), (N, 3))[..., None])[..., 0]
            feas = np.all(np.abs(np.einsum("nij,nj->ni", K[:, rest, :], v)) <= 1 + tol, axis=1) if rest else True
            q = (np.abs(v[:, 2]) if index == "rotation" else
                 np.abs(v[:, :2]).max(axis=1) if norm == "inf" else np.hypot(v[:, 0], v[:, 1]))
            out = np.maximum(out, np.where(feas, q, 0.0))
    return out


def sample_in(lo, hi, n, rng):
    idx = rng.integers(0, len(lo), n)
    return lo[idx] + rng.random((n, 2)) * (hi[idx] - lo[idx]), idx


def _printed(v: str):
    """Interval of the reals that print as ``v`` (half a unit of the last digit)."""
    d = len(v.split(".")[1])
    h = 0.5 * 10.0 ** -d
    return float(v) - h, float(v) + h


# ----------------------------------------------------------------------------
# values at the origin
# ----------------------------------------------------------------------------

@pytest.mark.parametrize("index,norm,value", [("point", "inf", "0.305"), ("point", "2", "0.3065"),
                                              ("rotation", "inf", "0.283")])
def test_3rpr_origin_values(index, norm, value):
    kin = sens.PlanarKinematics(R3, 45)
    lower, upper = sens.sensitivity_bounds(kin, *TINY, index, norm)
    a, b = _printed(value)
    assert lower[0] <= upper[0] < lower[0] + 1e-6
    assert lower[0] <= b and upper[0] >= a, (lower, upper, value)
    # and the independent float value lies in the certified bounds
    ref = ref_sigma(ref_jacobian(R3, np.zeros((1, 2)), math.pi / 4), index, norm)[0]
    assert lower[0] <= ref <= upper[0]


def test_4rpr_origin_value():
    kin = sens.PlanarKinematics(R4, 30)
    lower, upper = sens.sensitivity_bounds(kin, *TINY, "point", "inf")
    a, b = _printed("0.272")
    assert lower[0] <= b and upper[0] >= a and upper[0] - lower[0] < 1e-6
    ref = ref_sigma(ref_jacobian(R4, np.zeros((1, 2)), math.pi / 6), "point", "inf")[0]
    assert lower[0] <= ref <= upper[0]


def test_unit_legs_point_sensitivity_at_least_one():
    # with unit leg vectors sigma_p >= 1 everywhere (PROBLEMS.md §6.4): never inner for sigma_d = 0.35
    kin = sens.PlanarKinematics(R3, 45, unit_legs=True)
    rng = np.random.default_rng(3)
    c = rng.uniform(-1.2, 1.2, (200, 2))
    lower, upper = sens.sensitivity_bounds(kin, c - 1e-3, c + 1e-3, "point", "inf")
    assert np.all(upper >= 1.0)
    ref = ref_sigma(ref_jacobian(R3, c, math.pi / 4, unit=True), "point", "inf")
    assert np.all(ref >= 1 - 1e-12)
    clf = sens.SensitivityClassifier(R3, 45, "point", "inf", 0.35, unit_legs=True)
    assert not np.any(clf.classify(c - 1e-3, c + 1e-3) == PavingVerdict.INNER)


# ----------------------------------------------------------------------------
# singularity circle
# ----------------------------------------------------------------------------

def test_singularity_circle_radius():
    r = sens.singularity_circle_radius(R3, 45)
    assert round(r, 4) == 4.3507
    th = np.linspace(0, 2 * np.pi, 50, endpoint=False)
    for f in (1 - 1e-6, 1 + 1e-6):
        d = np.linalg.det(ref_jacobian(R3, f * r * np.stack([np.cos(th), np.sin(th)], 1), math.pi / 4))
        if f < 1:
            inside = np.sign(d)
        else:
            assert np.all(np.sign(d) == -inside)   # det changes sign across the circle everywhere
    assert sens.singularity_circle_radius(R4, 30) is None


def test_inner_region_inside_singularity_circle():
    R = 4.3507
    res = sens.sensitivity_map(R3, 45, "point", "inf", 0.35, (np.array([-6.0, -6.0]), np.array([6.0, 6.0])), 0.2)
    pv = res.paving
    assert pv.complete and len(pv.inner_lo) > 0
    far = np.hypot(np.maximum(abs(pv.inner_lo[:, 0]), abs(pv.inner_hi[:, 0])),
                   np.maximum(abs(pv.inner_lo[:, 1]), abs(pv.inner_hi[:, 1])))
    assert far.max() < R
    # boxes straddling the circle are never inner
    rng = np.random.default_rng(0)
    th = rng.uniform(0, 2 * np.pi, 2000)
    w = rng.uniform(1e-4, 0.3, (2000, 1))
    c = R * np.stack([np.cos(th), np.sin(th)], 1) + rng.uniform(-0.5, 0.5, (2000, 2)) * w
    lo, hi = c - w / 2, c + w / 2
    near = np.stack([np.clip(0, lo[:, 0], hi[:, 0]), np.clip(0, lo[:, 1], hi[:, 1])], 1)
    dmin, dmax = np.hypot(*near.T), np.hypot(np.maximum(abs(lo[:, 0]), abs(hi[:, 0])),
                                            np.maximum(abs(lo[:, 1]), abs(hi[:, 1])))
    straddle = (dmin < 4.35074) & (dmax > 4.35074)
    assert straddle.sum() > 1000
    for index, norm in (("point", "inf"), ("point", "2"), ("rotation", "inf")):
        clf = sens.SensitivityClassifier(R3, 45, index, norm, 0.35)
        v = clf.classify(lo[straddle], hi[straddle])
        assert not np.any(v == PavingVerdict.INNER)
        assert np.all(np.isinf(clf.bounds(lo[straddle], hi[straddle])[1]))


# ----------------------------------------------------------------------------
# soundness against the float reference
# ----------------------------------------------------------------------------

@pytest.mark.parametrize("robot,phi,index,norm,sigma_d,eps", [
    (R3, 45, "point", "inf", 0.35, 0.1), (R3, 45, "point", "2", 0.35, 0.1), (R3, 45, "rotation", "inf", 0.30, 0.1),
    (R4, 30, "point", "inf", 0.35, 0.1), (R4, 30, "rotation", "inf", 0.43, 0.1), (R4, 30, "point", "2", 0.38, 0.2),
])
def test_map_soundness(robot, phi, index, norm, sigma_d, eps):
    dom = (np.array([-1.25, -1.25]), np.array([1.25, 1.25]))
    res = sens.sensitivity_map(robot, phi, index, norm, sigma_d, dom, eps)
    pv = res.paving
    assert pv.complete and (len(pv.inner_lo) or len(pv.outer_lo))
    if index == "point":
        assert len(pv.inner_lo) and len(pv.outer_lo)
    rng = np.random.default_rng(42)
    for kind in ("inner", "outer", "boundary"):
        lo, hi = getattr(pv, f"{kind}_lo"), getattr(pv, f"{kind}_hi")
        if not len(lo):
            continue
        n = 6000 if kind != "boundary" else 1000
        pts, idx = sample_in(lo, hi, n, rng)
        s = ref_sigma(ref_jacobian(robot, pts, math.radians(phi)), index, norm)
        blo, bhi = res.bounds[kind]
        assert np.all(blo[idx] <= s * (1 + 1e-9) + 1e-12), kind
        assert np.all(s <= bhi[idx] * (1 + 1e-9) + 1e-12), kind
        if kind == "inner":
            assert np.all(s <= sigma_d * (1 + 1e-9))
        if kind == "outer":
            assert np.all(s > sigma_d * (1 - 1e-9))


def test_fks_soundness():
    dom = (np.array([-2.5, -2.5]), np.array([2.5, 2.5]))
    res = sens.sensitivity_map(RC, 30, "point", "inf", 0.45, dom, 0.3, controllable=True)
    pv = res.paving
    assert pv.complete and len(pv.inner_lo) and len(pv.outer_lo)
    rng = np.random.default_rng(7)
    for kind in ("inner", "outer"):
        pts, _ = sample_in(getattr(pv, f"{kind}_lo"), getattr(pv, f"{kind}_hi"), 6000, rng)
        K = ref_jacobian(RC, pts, math.pi / 6)
        s = ref_sigma(K, "point", "inf")
        A = -np.swapaxes(K, 1, 2)
        D = np.stack([(-1) ** k * np.linalg.det(np.delete(A, k, axis=2)) for k in range(4)], 1)
        ctrl = (D > 0).all(1) | (D < 0).all(1)
        ok = ctrl & (s <= 0.45 * (1 + 1e-9))
        assert np.all(ok) if kind == "inner" else not np.any(ok)


# ----------------------------------------------------------------------------
# controllable workspace: signed minors vs LP
# ----------------------------------------------------------------------------

def lp_positive_span(A):
    """For each 3 x 4 matrix A[k]: is there lambda >= 1 with A lambda = 0? (strictly positive null vector)

    One block-diagonal LP (HiGHS) for all matrices: minimize the l1 residual slack of
    ``A_k lambda_k + s+_k - s-_k = 0``, ``lambda_k >= 1``, ``s >= 0``; block k is feasible iff its
    optimal slack is 0. Returns (feasible, slack).
    """
    import scipy.sparse as sp
    from scipy.optimize import linprog

    N, nb = len(A), 10                  # per block: lambda (4), s+ (3), s- (3)
    rows, cols, vals = [], [], []
    base_r, base_c = np.arange(N) * 3, np.arange(N) * nb
    for i in range(3):
        for j in range(4):
            rows.append(base_r + i), cols.append(base_c + j), vals.append(A[:, i, j])
        rows.append(base_r + i), cols.append(base_c + 4 + i), vals.append(np.ones(N))
        rows.append(base_r + i), cols.append(base_c + 7 + i), vals.append(-np.ones(N))
    Aeq = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(3 * N, nb * N))
    c = np.tile(np.r_[np.zeros(4), np.ones(6)], N)
    lb = np.tile(np.r_[np.ones(4), np.zeros(6)], N)
    r = linprog(c, A_eq=Aeq, b_eq=np.zeros(3 * N), bounds=np.stack([lb, np.full(nb * N, np.inf)], 1),
                method="highs")
    assert r.status == 0
    slack = r.x.reshape(N, nb)[:, 4:].sum(axis=1)
    return slack < 1e-7, slack


def test_block_lp_matches_single_lps():
    from scipy.optimize import linprog

    rng = np.random.default_rng(5)
    A = rng.normal(size=(300, 3, 4))
    feas, _ = lp_positive_span(A)
    single = np.array([linprog(np.zeros(4), A_eq=a, b_eq=np.zeros(3), bounds=[(1, None)] * 4,
                               method="highs").status == 0 for a in A])
    assert np.all(feas == single) and 0 < feas.sum() < len(A)


def test_controllable_agrees_with_lp():
    rng = np.random.default_rng(11)
    n_in = n_out = 0
    for phi_deg in np.arange(-50, 51, 10.0):            # 11 orientations x 1000 poses
        pts = rng.uniform(-2.6, 2.6, (1000, 2))
        phi = math.radians(phi_deg)
        kin = sens.PlanarKinematics(RC, phi_deg)
        A = -np.swapaxes(ref_jacobian(RC, pts, phi, unit=True), 1, 2)   # unit wrenches as columns
        lp, slack = lp_positive_span(A)
        assert np.all((slack < 1e-7) | (slack > 1e-4))                  # no pose near the decision threshold
        fl = sens.float_controllable(kin, pts)
        assert np.all(fl == lp)
        v = sens.controllable_verdict(kin, pts - 1e-9, pts + 1e-9)
        assert np.all(lp[v == PavingVerdict.INNER]) and not np.any(lp[v == PavingVerdict.OUTER])
        assert np.mean(v != PavingVerdict.UNKNOWN) > 0.99
        n_in += lp.sum()
        n_out += (~lp).sum()
    assert n_in > 1000 and n_out > 1000


def test_controllable_needs_four_cables():
    with pytest.raises(ValueError, match="4 cables"):
        sens.SensitivityClassifier(R3, 45, controllable=True)
    with pytest.raises(ValueError, match="4 cables"):
        sens.ControllableClassifier(R3, 45)


def test_controllable_classifier_boxes():
    clf = sens.ControllableClassifier(RC, 30)
    rng = np.random.default_rng(2)
    c = rng.uniform(-2.5, 2.5, (500, 2))
    w = rng.uniform(0.01, 0.3, (500, 1))
    v = clf.classify(c - w, c + w)
    assert (v == PavingVerdict.INNER).any() and (v == PavingVerdict.OUTER).any()
    pts = c[:, None, :] + w[:, None, :] * rng.uniform(-1, 1, (500, 20, 2))
    fl = sens.float_controllable(clf.kin, pts.reshape(-1, 2)).reshape(500, 20)
    assert fl[v == PavingVerdict.INNER].all() and not fl[v == PavingVerdict.OUTER].any()


# ----------------------------------------------------------------------------
# design index
# ----------------------------------------------------------------------------

def test_design_index():
    dom = (np.array([-0.3, -0.3]), np.array([0.3, 0.3]))
    di = sens.design_index(R3, 45, "point", "inf", dom, eps=2e-3, rtol=1e-4)
    assert di.complete and di.lower <= di.upper <= di.lower * 1.01
    g = np.linspace(-0.3, 0.3, 121)
    pts = np.array([(x, y) for x in g for y in g])
    s = ref_sigma(ref_jacobian(R3, pts, math.pi / 4), "point", "inf")
    assert s.max() <= di.upper
    c = 0.5 * (di.argmax_lo + di.argmax_hi)
    assert ref_sigma(ref_jacobian(R3, c[None], math.pi / 4), "point", "inf")[0] >= di.lower * (1 - 1e-12)
    # sigma_d = upper is proven sufficient on the final cover; a coarse map with it has no outer box
    clf = sens.SensitivityClassifier(R3, 45, "point", "inf", di.upper)
    assert not np.any(clf.classify(pts[:500] - 1e-3, pts[:500] + 1e-3) == PavingVerdict.OUTER)


# ----------------------------------------------------------------------------
# CLI (through our own parser; the lead wires add_parser into intervalcdpr.cli)
# ----------------------------------------------------------------------------

def _parser():
    p = _Parser(prog="intervalcdpr")
    sub = p.add_subparsers(dest="command", parser_class=_Parser)
    sens.add_parser(sub)
    return p


def _run(argv):
    args = _parser().parse_args(argv)
    return args.func(args)


def test_cli_map_npz_plot(tmp_path, capsys):
    out, png = tmp_path / "map.npz", tmp_path / "map.png"
    rc = _run(["sensitivity", "khalilpour2012-3rpr", "--index", "point", "--norm", "inf", "--sigma-d", "0.35",
               "--orientation", "45", "--domain", "x=[-1.25,1.25],y=[-1.25,1.25]", "--eps", "0.1",
               "--out", str(out), "--plot", str(png), "--design-index"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "inner" in text and "complete: true" in text
    z = np.load(out)
    for k in ("inner_lo", "inner_hi", "outer_lo", "outer_hi", "boundary_lo", "boundary_hi",
              "inner_sigma_lower", "inner_sigma_upper", "outer_sigma_lower", "boundary_sigma_upper"):
        assert k in z.files
    assert np.all(z["inner_sigma_upper"] <= 0.35) and np.all(z["outer_sigma_lower"] > 0.35)
    pv = load_paving(str(out))
    assert pv.complete and len(pv.inner_lo) == len(z["inner_lo"])
    meta = json.loads((tmp_path / "map.json").read_text())
    assert meta["index"] == "point" and meta["sigma_d"] == 0.35 and meta["phi_deg"] == 45.0
    d = meta["design_index"]
    assert d["complete"] and d["lower"] <= d["upper"] and "design index" in text
    l, u = meta["sigma_max_over_domain"]
    assert l <= d["upper"] and d["lower"] <= u        # both enclose the same max
    assert png.stat().st_size > 1000


def test_cli_fks_quiet(tmp_path, capsys):
    rc = _run(["sensitivity", "planar4-crossed", "--sigma-d", "0.45", "--orientation", "30", "--controllable",
               "--domain", "x=[-1,1],y=[-1,1]", "--eps", "0.25", "--quiet", "--out", str(tmp_path / "f.npz")])
    assert rc == 0 and capsys.readouterr().out == ""
    assert json.loads((tmp_path / "f.json").read_text())["analysis"] == "fks"


@pytest.mark.parametrize("argv,word", [
    (["--domain", "x=[1,0],y=[0,1]"], "--domain"),
    (["--domain", "x=0..1"], "--domain"),
    (["--sigma-d", "-1"], "--sigma-d"),
    (["--eps", "0"], "--eps"),
    (["--controllable"], "--controllable"),
    (["--index", "speed"], "--index"),
    (["--jobs", "0"], "--jobs"),
    (["--time-limit", "-3"], "--time-limit"),
])
def test_cli_usage_errors(argv, word):
    base = ["sensitivity", "khalilpour2012-3rpr", "--sigma-d", "0.35", "--orientation", "45"]
    with pytest.raises(UsageError) as ei:
        _run(base + argv)
    msg = str(ei.value)
    assert word in msg and "\n" not in msg


def test_cli_missing_sigma_d():
    with pytest.raises(UsageError, match="sigma-d"):
        _run(["sensitivity", "khalilpour2012-3rpr", "--orientation", "45"])


def test_cli_rejects_spatial_robot():
    with pytest.raises(UsageError, match="planar"):
        _run(["sensitivity", "ipanema1", "--sigma-d", "0.35", "--orientation", "0"])


def test_cli_default_domain_and_unit_legs(tmp_path):
    out = tmp_path / "d.npz"
    assert _run(["sensitivity", "khalilpour2012-3rpr", "--sigma-d", "0.35", "--orientation", "45", "--eps", "0.5",
                 "--unit-legs", "--quiet", "--out", str(out)]) == 0
    meta = json.loads((tmp_path / "d.json").read_text())
    lo, hi = np.array(meta["domain_lo"]), np.array(meta["domain_hi"])
    assert np.all(lo < -4.3508) and np.all(hi > 4.3508)        # contains the singularity circle
    assert meta["unit_legs"] is True and len(np.load(out)["inner_lo"]) == 0   # sigma_p >= 1 with unit legs


def test_cli_time_limit_incomplete(tmp_path):
    assert _run(["sensitivity", "khalilpour2012-3rpr", "--sigma-d", "0.35", "--orientation", "45", "--eps", "0.001",
                 "--domain", "x=[-1,1],y=[-1,1]", "--time-limit", "0.2", "--quiet", "--out", str(tmp_path / "t.npz")]) == 0
    meta = json.loads((tmp_path / "t.json").read_text())
    assert meta["complete"] is False and meta["sigma_max_over_domain"][1] == math.inf


@pytest.mark.parametrize("robot,phi,unit", [(R3, 45, False), (R3, 45, True), (R4, 30, False), (R4, 30, True),
                                            (RC, 30, False), (R3, -20, False)])
def test_bounds_random_boxes(robot, phi, unit):
    """Per-box bounds enclose the float sigma at points of random boxes of all sizes (incl. singular ones)."""
    kin = sens.PlanarKinematics(robot, phi, unit)
    rng = np.random.default_rng(abs(phi) + 100 * unit + robot.m)
    n = 400
    c = rng.uniform(-3, 3, (n, 2))
    w = 10.0 ** rng.uniform(-6, -0.3, (n, 1))
    lo, hi = c - w, c + w
    pts = c[:, None, :] + w[:, None, :] * rng.uniform(-1, 1, (n, 8, 2))
    pts[:, 0] = lo
    pts[:, 1] = hi                                      # corners too
    K = ref_jacobian(robot, pts.reshape(-1, 2), math.radians(phi), unit)
    for index, norm in (("point", "inf"), ("point", "2"), ("rotation", "inf")):
        lower, upper = sens.sensitivity_bounds(kin, lo, hi, index, norm)
        with np.errstate(all="ignore"):
            s = ref_sigma(K, index, norm).reshape(n, 8)
        good = np.isfinite(s)
        assert np.all(lower <= upper)
        assert np.all((lower[:, None] <= s * (1 + 1e-9) + 1e-12) | ~good)
        assert np.all((s <= upper[:, None] * (1 + 1e-9) + 1e-12) | ~good)
        assert np.mean(np.isfinite(upper)) > 0.5
