"""Certified kinematic sensitivity, controllable workspace and FKS (certify/sensitivity.py).

Oracles: the checked values of ../shared/cases/khalilpour2012-{3,4}rpr.expected.json, the closed-form
singularity circle of the symmetric 3-RPR, and independent float computations written here (vertex
enumeration with numpy, positive spanning by LP with scipy).
"""
from __future__ import annotations

import dataclasses
import itertools
import json
import math
import os

import numpy as np
import pytest

from certify import sensitivity as sens
from certify import sensitivity_bounds as sb
from certify.options import parse_domain, parse_orientation
from intervalcdpr.cli import UsageError, _Parser
from intervalcdpr.cli.sensitivity import add_parser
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
    add_parser(sub)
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
    (["--max-boxes", "0"], "--max-boxes"),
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


def test_cli_checkpoint_resumes_to_the_uninterrupted_map(tmp_path, capsys):
    """A map stopped by a budget resumes from --checkpoint to the boxes and per-box bounds of an
    uninterrupted run; a checkpoint of other settings is refused (one line, exit 2)."""
    base = ["sensitivity", "khalilpour2012-3rpr", "--sigma-d", "0.35", "--orientation", "45", "--eps", "0.005",
            "--domain", "x=[-1.25,1.25],y=[-1.25,1.25]", "--quiet"]
    ck = str(tmp_path / "ck")
    # a box budget (about half the map), so the run stops at the same place on every machine
    assert _run(base + ["--max-boxes", "4000", "--checkpoint", ck, "--out", str(tmp_path / "a.npz")]) == 0
    assert json.loads((tmp_path / "a.json").read_text())["complete"] is False
    assert any(n.startswith("chunk-") for n in os.listdir(ck))
    assert _run(base + ["--checkpoint", ck, "--out", str(tmp_path / "b.npz")]) == 0
    assert _run(base + ["--out", str(tmp_path / "c.npz")]) == 0
    b, c = np.load(tmp_path / "b.npz"), np.load(tmp_path / "c.npz")
    assert json.loads((tmp_path / "b.json").read_text())["complete"] is True
    for kind in ("inner", "outer", "boundary"):
        rb = sorted(zip(map(tuple, b[f"{kind}_lo"].tolist()), map(tuple, b[f"{kind}_hi"].tolist()),
                        b[f"{kind}_sigma_lower"].tolist(), b[f"{kind}_sigma_upper"].tolist()))
        rc = sorted(zip(map(tuple, c[f"{kind}_lo"].tolist()), map(tuple, c[f"{kind}_hi"].tolist()),
                        c[f"{kind}_sigma_lower"].tolist(), c[f"{kind}_sigma_upper"].tolist()))
        assert rb == rc, kind
    assert len(c["inner_lo"]) > 100 and len(c["unexplored_lo"]) == 0
    assert json.loads((tmp_path / "b.json").read_text())["stats"]["boxes"] == \
        json.loads((tmp_path / "c.json").read_text())["stats"]["boxes"]
    # a run killed (SIGKILL) after some chunks were written resumes to the same map
    import signal
    import subprocess
    import sys
    import time

    ck2 = tmp_path / "ck2"
    code = f"import sys; from intervalcdpr.cli import main; sys.exit(main({base + ['--checkpoint', str(ck2)]!r}))"
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = dict(os.environ, PYTHONPATH=root + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=root, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if ck2.is_dir() and sum(f.startswith("chunk-") for f in os.listdir(ck2)) >= 2:
                break
            time.sleep(0.01)
        assert proc.poll() is None, "the run ended before it could be killed: " + proc.stderr.read().decode()
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert _run(base + ["--checkpoint", str(ck2), "--out", str(tmp_path / "d.npz")]) == 0
    d = np.load(tmp_path / "d.npz")
    for k in ("inner_lo", "inner_hi", "outer_lo", "outer_hi", "boundary_lo", "boundary_hi"):
        assert sorted(map(tuple, d[k].tolist())) == sorted(map(tuple, c[k].tolist())), k
    from intervalcdpr.cli import main

    capsys.readouterr()
    assert main(base[:3] + ["0.4"] + base[4:] + ["--checkpoint", ck]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--checkpoint" in err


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


# ----------------------------------------------------------------------------
# spatial robots (6 DOF): independent float references (own Jacobian, LP, vertex enumeration)
# ----------------------------------------------------------------------------

IP8 = load_robot("ipanema1")                                    # 8 cables: redundant K (8 x 6)
IP6 = dataclasses.replace(IP8, name="ipanema1-6of8", cables=tuple(IP8.cables[i] for i in (0, 3, 4, 5, 6, 7)))
POS, ROT = (0, 1, 2), (3, 4, 5)


def ref_rotation(rx_deg, ry_deg, rz_deg):
    """Rz(rz) @ Ry(ry) @ Rx(rx), fixed axes, from the elementary rotations (own code)."""
    def axis_rot(k, t):
        c, s = math.cos(t), math.sin(t)
        i, j = [(1, 2), (2, 0), (0, 1)][k]            # right-handed: rotation about axis k
        M = np.eye(3)
        M[i, i] = M[j, j] = c
        M[i, j], M[j, i] = -s, s
        return M
    return axis_rot(2, math.radians(rz_deg)) @ axis_rot(1, math.radians(ry_deg)) @ axis_rot(0, math.radians(rx_deg))


def ref_jacobian6(robot, poses, angles, unit=False):
    """Rows ``[n_i, r_i x n_i]`` (the gradient of ``rho_i^2 / 2`` w.r.t. ``[p; omega]``), ``n_i = p + R b_i - a_i``."""
    a = np.array([[float(v) for v in c.base] for c in robot.cables])
    b = np.array([[float(v) for v in c.platform] for c in robot.cables])
    r = b @ ref_rotation(*angles).T
    n = poses[:, None, :] + r[None] - a[None]
    K = np.concatenate([n, np.cross(np.broadcast_to(r, n.shape), n)], axis=-1)
    if unit:
        K = K / np.linalg.norm(n, axis=-1, keepdims=True)
    return K


def lp_sigma_inf(K, comps, chunk=800):
    """``max_j max_{+-} (+-x_j)`` over ``{x : |K x|_inf <= 1}``, one LP per (pose, coordinate ``j``, sign).

    The LPs of a chunk of poses are the independent blocks of one sparse LP (HiGHS); the optimum of a
    block is read from its own objective. Returns the per-pose maxima and the largest constraint
    violation of the LP's solutions (for the tolerance check).
    """
    import scipy.sparse as sp
    from scipy.optimize import linprog

    out, worst = [], 0.0
    blocks = [(j, s) for j in comps for s in (1.0, -1.0)]
    nb = len(blocks)
    for i in range(0, len(K), chunk):
        Kc = K[i:i + chunk]
        N, m, n = Kc.shape
        B = N * nb
        Kb = np.repeat(Kc, nb, axis=0)                                 # block b belongs to pose b // nb
        A = np.concatenate([Kb, -Kb], axis=1)                          # K x <= 1, -K x <= 1
        rows = np.broadcast_to(np.arange(B)[:, None, None] * 2 * m + np.arange(2 * m)[None, :, None], A.shape)
        cols = np.broadcast_to(np.arange(B)[:, None, None] * n + np.arange(n)[None, None, :], A.shape)
        Aub = sp.csr_matrix((A.ravel(), (rows.ravel(), cols.ravel())), shape=(2 * m * B, n * B))
        c = np.zeros((B, n))
        for k, (j, s) in enumerate(blocks):
            c[k::nb, j] = -s                                           # minimize -(+-x_j)
        r = linprog(c.ravel(), A_ub=Aub, b_ub=np.ones(2 * m * B), bounds=(None, None), method="highs")
        assert r.status == 0, r.message
        x = r.x.reshape(B, n)
        out.append((-(c * x).sum(axis=1)).reshape(N, nb).max(axis=1))
        worst = max(worst, float(np.abs(np.einsum("bmn,bn->bm", Kb, x)).max() - 1.0))
    return np.concatenate(out), worst


def vertex_sigma(K, tol=1e-9):
    """The four indices by vertex enumeration of ``{x : |K x|_inf <= 1}`` (every n-row subset ``S``, all
    2^n sign vectors, feasible if the other rows give ``|k_w x| <= 1 + tol``): a dict
    ``(index, norm) -> (N,)`` of the max of ``||x_pos||_f`` / ``||x_rot||_f`` over the vertices."""
    N, m, n = K.shape
    signs = np.array(list(itertools.product((1.0, -1.0), repeat=n)))
    keys = [(i, f) for i in ("point", "rotation") for f in ("inf", "2")]
    out = {key: np.zeros(N) for key in keys}
    for S in itertools.combinations(range(m), n):
        rest = [i for i in range(m) if i not in S]
        KS = K[:, S, :]
        det_ok = np.abs(np.linalg.det(KS)) > 1e-300
        KS = np.where(det_ok[:, None, None], KS, np.eye(n))
        V = np.swapaxes(np.linalg.solve(KS, np.broadcast_to(signs.T, (N, n, len(signs)))), 1, 2)   # (N, 2^n, n)
        feas = det_ok[:, None]
        if rest:
            feas = feas & np.all(np.abs(np.einsum("nij,nvj->nvi", K[:, rest, :], V)) <= 1 + tol, axis=-1)
        for index, norm in keys:
            x = V[..., list(POS if index == "point" else ROT)]
            q = np.abs(x).max(axis=-1) if norm == "inf" else np.linalg.norm(x, axis=-1)
            out[index, norm] = np.maximum(out[index, norm], np.where(feas, q, 0.0).max(axis=1))
    return out


def spatial_boxes(n, rng, wmin=-6, wmax=-0.7):
    """Random position boxes inside the IPAnema 1 frame, half-widths log-uniform in [10^wmin, 10^wmax]."""
    c = rng.uniform([-1.2, -0.9, 0.3], [1.2, 0.9, 1.7], (n, 3))
    w = 10.0 ** rng.uniform(wmin, wmax, (n, 1))
    return c - w, c + w


def sample_boxes(lo, hi, k, rng):
    """k poses per box: two opposite corners and k - 2 uniform points, shape (len(lo), k, 3)."""
    pts = lo[:, None, :] + rng.random((len(lo), k, lo.shape[1])) * (hi - lo)[:, None, :]
    pts[:, 0], pts[:, 1] = lo, hi
    return pts


def test_ref_rotation_matches_zyx_convention():
    # the documented convention R = Rz Ry Rx against the interval enclosure of the module
    for ang in [(0, 0, 0), (10, -20, 30), (45, 5, -170), (90, 90, 0)]:
        R = ref_rotation(*ang)
        kin = sens.SpatialKinematics(IP8, ang)
        assert np.all(kin.Rlo <= R + 1e-15) and np.all(R <= kin.Rhi + 1e-15)
        assert np.allclose(R @ R.T, np.eye(3)) and abs(np.linalg.det(R) - 1) < 1e-12
    assert np.allclose(ref_rotation(0, 0, 90) @ [1, 0, 0], [0, 1, 0])      # rz turns x into y
    assert np.allclose(ref_rotation(90, 0, 0) @ [0, 1, 0], [0, 0, 1])      # rx turns y into z


def test_ref_jacobian6_is_the_gradient_of_half_squared_lengths():
    # central differences of rho_i^2 / 2 along [dp; omega] (omega: rotation R <- Rot(omega) R)
    rng = np.random.default_rng(1)
    ang = (10, -20, 30)
    a = np.array([[float(v) for v in c.base] for c in IP8.cables])
    b = np.array([[float(v) for v in c.platform] for c in IP8.cables])
    R0 = ref_rotation(*ang)

    def half_sq(p, om):
        t = np.linalg.norm(om)
        W = np.array([[0, -om[2], om[1]], [om[2], 0, -om[0]], [-om[1], om[0], 0]])
        Rot = np.eye(3) + (math.sin(t) / t * W + (1 - math.cos(t)) / t ** 2 * W @ W if t else 0)
        return 0.5 * ((p + b @ (Rot @ R0).T - a) ** 2).sum(axis=1)

    for p in rng.uniform([-1, -1, 0.3], [1, 1, 1.7], (5, 3)):
        K = ref_jacobian6(IP8, p[None], ang)[0]
        h = 1e-6
        for j in range(6):
            d = np.zeros(6)
            d[j] = h
            fd = (half_sq(p + d[:3], d[3:]) - half_sq(p - d[:3], -d[3:])) / (2 * h)
            assert np.allclose(fd, K[:, j], atol=1e-7)
    # and the module's float Jacobian agrees with it
    P = rng.uniform([-1, -1, 0.3], [1, 1, 1.7], (50, 3))
    for unit in (False, True):
        kin = sens.SpatialKinematics(IP8, ang, unit)
        assert np.allclose(kin.jacobian_float(P), ref_jacobian6(IP8, P, ang, unit), atol=1e-13)
        Klo, Khi = kin.jacobian(P, P)
        K = ref_jacobian6(IP8, P, ang, unit)
        assert np.all(Klo <= K + 1e-13) and np.all(K <= Khi + 1e-13)


def test_lp_reference_agrees_with_vertex_enumeration():
    # the two float references (LP, vertex enumeration) agree on sigma_p and sigma_r, f = inf
    rng = np.random.default_rng(2)
    P = rng.uniform([-1.2, -0.9, 0.3], [1.2, 0.9, 1.7], (300, 3))
    for robot in (IP8, IP6):
        K = ref_jacobian6(robot, P, (5, -5, 10))
        for comps in (POS, ROT):
            lp, viol = lp_sigma_inf(K, comps)
            ve = vertex_sigma(K)["point" if comps == POS else "rotation", "inf"]
            assert viol < 1e-9 and np.allclose(lp, ve, rtol=1e-9, atol=0)


@pytest.mark.parametrize("robot,angles,unit,seed", [
    (IP8, (0.0, 0.0, 0.0), False, 1), (IP8, (10.0, -15.0, 20.0), True, 2),
    (IP6, (0.0, 0.0, 0.0), False, 3), (IP6, (5.0, 10.0, -10.0), True, 4),
])
def test_spatial_bounds_contain_lp_and_vertex_values(robot, angles, unit, seed):
    """lower <= sigma(p) <= upper at sampled poses (corners included) of random boxes, square (m = 6) and
    redundant (m = 8) K, unit and non-unit legs. sigma_p (f = inf) by LP at 2500 poses per case (10^4 over
    the four cases), sigma_r (f = inf) by LP at 400; all four indices by vertex enumeration at the 2500.
    Slack: 1e-9 relative (the LP's and the enumeration's own tolerance)."""
    rng = np.random.default_rng(seed)
    nbox, k = 100, 25
    lo, hi = spatial_boxes(nbox, rng)
    pts = sample_boxes(lo, hi, k, rng).reshape(-1, 3)
    kin = sens.SpatialKinematics(robot, angles, unit)
    K = ref_jacobian6(robot, pts, angles, unit)
    ve = vertex_sigma(K)
    for index, norm in (("point", "inf"), ("rotation", "inf"), ("point", "2"), ("rotation", "2")):
        comps = POS if index == "point" else ROT
        lower, upper = sens.sensitivity_bounds(kin, lo, hi, index, norm)
        checks = [ve[index, norm].reshape(nbox, k)]
        if norm == "inf":
            take = k if index == "point" else 4                   # poses per box for the LP
            Kt = K.reshape(nbox, k, *K.shape[1:])[:, :take].reshape(-1, *K.shape[1:])
            lp, viol = lp_sigma_inf(Kt, comps)
            assert viol < 1e-9
            checks.append(lp.reshape(nbox, take))
        assert np.all(lower <= upper)
        for v in checks:
            assert np.all(lower[:, None] <= v * (1 + 1e-9)), (index, norm)
            assert np.all(v <= upper[:, None] * (1 + 1e-9)), (index, norm)
        # informative bounds: finite on most boxes, tight on the small ones
        small = (hi - lo).max(axis=1) < 1e-4
        assert np.mean(np.isfinite(upper)) > 0.9 and small.sum() > 10
        assert np.all(upper[small] <= lower[small] * (1 + 1e-2)), (index, norm)


def test_spatial_bounds_orientation_box():
    """With an orientation box the bounds hold at every (position, orientation) of the product box."""
    rng = np.random.default_rng(6)
    box = [(0.0, 2.0), (-1.0, 1.0), (5.0, 6.0)]
    kin = sens.SpatialKinematics(IP8, box)
    assert not kin.fixed_orientation
    lo, hi = spatial_boxes(30, rng, -5, -1.3)
    k = 20
    pts = sample_boxes(lo, hi, k, rng)
    angs = np.stack([rng.uniform(a, b, (30, k)) for a, b in box], axis=-1)
    vals = {key: np.zeros((30, k)) for key in [("point", "inf"), ("rotation", "2")]}
    for i in range(30):
        for j in range(k):
            ve = vertex_sigma(ref_jacobian6(IP8, pts[i, j][None], tuple(angs[i, j])))
            for key in vals:
                vals[key][i, j] = ve[key][0]
    for (index, norm), v in vals.items():
        lower, upper = sens.sensitivity_bounds(kin, lo, hi, index, norm)
        assert np.all(lower[:, None] <= v * (1 + 1e-9)) and np.all(v <= upper[:, None] * (1 + 1e-9))
        assert np.all(np.isfinite(upper)) and np.all(lower > 0)


def test_spatial_kinematics_input_checks():
    with pytest.raises(ValueError, match="at least 6 cables"):
        sens.SpatialKinematics(load_robot("carricato2012-4cable"), (0, 0, 0))
    with pytest.raises(ValueError, match="three angles"):
        sens.SpatialKinematics(IP8, (0, 0))
    with pytest.raises(ValueError, match="one angle"):
        sens.make_kinematics(R3, (0, 0, 0))
    with pytest.raises(ValueError, match="non-empty"):
        sens.SpatialKinematics(IP8, [(1, 0), 0, 0])
    mixed = sens.SpatialKinematics(IP8, [0.0, (1.0, 2.0), 3.0])       # floats and intervals mixed
    R = ref_rotation(0, 1.5, 3)
    assert np.all(mixed.Rlo <= R) and np.all(R <= mixed.Rhi)


@pytest.mark.parametrize("robot,angles,index,norm,sigma_d,dom,eps", [
    (IP8, (0.0, 0.0, 0.0), "point", "inf", 1.0, ([-0.9, -0.6, 0.4], [-0.3, 0.0, 1.0]), 0.08),   # redundant
    (IP6, (5.0, -5.0, 10.0), "point", "2", 1.5, ([-0.6, -0.5, 0.6], [0.6, 0.5, 1.4]), 0.1),     # square
])
def test_spatial_map_soundness(robot, angles, index, norm, sigma_d, dom, eps):
    """Sampled poses of inner boxes have sigma <= sigma_d, of outer boxes sigma > sigma_d (vertex
    enumeration at 3000 poses per kind, and the LP at 500 for f = inf), and the per-box bounds of
    every kind contain them: 0 violations."""
    res = sens.sensitivity_map(robot, angles, index, norm, sigma_d, (np.array(dom[0]), np.array(dom[1])), eps)
    pv = res.paving
    assert pv.complete and len(pv.inner_lo) and len(pv.outer_lo) and pv.inner_lo.shape[1] == 3
    rng = np.random.default_rng(8)
    comps = POS if index == "point" else ROT
    for kind in ("inner", "outer", "boundary"):
        lo, hi = getattr(pv, f"{kind}_lo"), getattr(pv, f"{kind}_hi")
        n = 3000 if kind != "boundary" else 500
        idx = rng.integers(0, len(lo), n)
        pts = lo[idx] + rng.random((n, 3)) * (hi[idx] - lo[idx])
        K = ref_jacobian6(robot, pts, angles)
        s = vertex_sigma(K)[index, norm]
        checks = [(s, idx)]
        if norm == "inf" and kind != "boundary":
            lp, viol = lp_sigma_inf(K[:500], comps)
            assert viol < 1e-9
            checks.append((lp, idx[:500]))
        blo, bhi = res.bounds[kind]
        for v, ix in checks:
            assert np.all(blo[ix] <= v * (1 + 1e-9)) and np.all(v <= bhi[ix] * (1 + 1e-9)), kind
            if kind == "inner":
                assert np.all(v <= sigma_d * (1 + 1e-9))
            if kind == "outer":
                assert np.all(v > sigma_d * (1 - 1e-9))
    assert np.all(res.bounds["inner"][1] <= sigma_d) and np.all(res.bounds["outer"][0] > sigma_d)


# ----------------------------------------------------------------------------
# CLI, spatial robots (through intervalcdpr.cli.main)
# ----------------------------------------------------------------------------

def test_cli_spatial_map(tmp_path, capsys):
    from intervalcdpr.cli import main

    out, png = tmp_path / "s.npz", tmp_path / "s.png"
    rc = main(["sensitivity", "ipanema1", "--index", "point", "--norm", "inf", "--sigma-d", "1.0",
               "--orientation=-5,0,10", "--domain", "x=[-0.9,-0.3],y=[-0.6,0],z=[0.4,1.0]", "--eps", "0.1",
               "--out", str(out), "--plot", str(png)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "ipanema1" in text and "complete: true" in text and "volume" in text
    z = np.load(out)
    for kind in ("inner", "outer", "boundary"):
        assert z[f"{kind}_lo"].shape[1:] == (3,) and len(z[f"{kind}_sigma_upper"]) == len(z[f"{kind}_lo"])
    assert len(z["inner_lo"]) and len(z["outer_lo"])
    assert np.all(z["inner_sigma_upper"] <= 1.0) and np.all(z["outer_sigma_lower"] > 1.0)
    meta = json.loads((tmp_path / "s.json").read_text())
    assert meta["orientation_deg"] == [-5.0, 0.0, 10.0] and meta["robot"] == "ipanema1"
    assert meta["domain_lo"] == [-0.9, -0.6, 0.4] and meta["domain_hi"] == [-0.3, 0.0, 1.0]
    assert meta["complete"] is True and meta["unit_legs"] is False and meta["index"] == "point"
    # the saved boxes against the float reference, at the orientation that was asked for
    rng = np.random.default_rng(9)
    for kind in ("inner", "outer"):
        lo, hi = z[f"{kind}_lo"], z[f"{kind}_hi"]
        idx = rng.integers(0, len(lo), 500)
        s = vertex_sigma(ref_jacobian6(IP8, lo[idx] + rng.random((500, 3)) * (hi[idx] - lo[idx]), (-5, 0, 10)))
        assert np.all(s["point", "inf"] <= 1.0) if kind == "inner" else np.all(s["point", "inf"] > 1.0)
    assert png.stat().st_size > 1000
    pv = load_paving(str(out))
    assert pv.complete and pv.inner_lo.shape == z["inner_lo"].shape


@pytest.mark.parametrize("robot,argv,word", [
    ("ipanema1", ["--orientation", "0,0"], "--orientation"),
    ("ipanema1", ["--orientation", "0"], "--orientation"),
    ("ipanema1", ["--orientation", "0,0,0,0"], "--orientation"),
    ("ipanema1", ["--orientation", "a,b,c"], "--orientation"),
    ("ipanema1", ["--orientation", "0,nan,0"], "--orientation"),
    ("khalilpour2012-3rpr", ["--orientation", "0,0,0"], "--orientation"),
    ("ipanema1", ["--orientation", "0,0,0", "--controllable"], "--controllable"),
    ("ipanema1", ["--orientation", "0,0,0", "--domain", "x=[0,1],y=[0,1]"], "--domain"),
    ("ipanema1", ["--orientation", "0,0,0", "--domain", "x=[0,1],y=[0,1],z=[1,0]"], "--domain"),
    ("carricato2012-4cable", ["--orientation", "0,0,0"], "6"),
])
def test_cli_spatial_bad_input(robot, argv, word, capsys):
    from intervalcdpr.cli import main

    rc = main(["sensitivity", robot, "--sigma-d", "1.0"] + argv)
    err = capsys.readouterr().err.strip()
    assert rc == 2 and word in err and "\n" not in err, err


def test_parse_domain_and_orientation():
    lo, hi = parse_domain("x=[-1,1], y=[0,2], z=[0.5,1.5]", 3)
    assert lo.tolist() == [-1, 0, 0.5] and hi.tolist() == [1, 2, 1.5]
    lo, hi = parse_domain("x=[-1,1],y=[0,2]")
    assert lo.tolist() == [-1, 0] and hi.tolist() == [1, 2]
    assert parse_orientation("45", 3) == 45.0
    assert parse_orientation("-5, 0,10", 6) == (-5.0, 0.0, 10.0)
    for text, dof in (("1,2", 6), ("1,2,3", 3), ("", 6)):
        with pytest.raises(UsageError, match="--orientation"):
            parse_orientation(text, dof)


def test_abs_sum_bound_against_sampling():
    """max sum_k |a_k + sum_i b_ik d_i + e_k| over sampled a, b, e in their ranges and d at the vertices
    of the box (the function is convex in d) never exceeds the signed-linearization bound."""
    rng = np.random.default_rng(12)
    N, n, m = 400, 6, 3
    am = rng.normal(size=(N, n)) * np.where(rng.random((N, 1)) < 0.5, 1.0, 1e-3)   # some uncertain signs
    ar = rng.random((N, n)) * 1e-3
    bm = [rng.normal(size=(N, n)) for _ in range(m)]
    br = [rng.random((N, n)) * 1e-2 for _ in range(m)]
    r = rng.random((N, n)) * 1e-3
    h = [rng.random((N, 1)) * 10.0 ** rng.uniform(-4, -1, (N, 1)) for _ in range(m)]
    bound = sb._abs_sum_bound(am, ar, bm, br, r, h, axis=-1)
    worst = np.zeros(N)
    for d in itertools.product((-1.0, 1.0), repeat=m):
        for _ in range(20):
            a = am + ar * rng.uniform(-1, 1, (N, n))
            c = a + r * rng.uniform(-1, 1, (N, n))
            for i in range(m):
                c = c + (bm[i] + br[i] * rng.uniform(-1, 1, (N, n))) * d[i] * h[i]
            worst = np.maximum(worst, np.abs(c).sum(axis=1))
    assert np.all(worst <= bound)
    assert np.median(bound / worst) < 1.05                   # and it is not a trivial bound


def test_cover_directions_cover_the_sphere():
    """Every unit y (up to sign) is within the angle of its coarse cell's centre and of one of that cell's
    sub-cell centres (the refinement keeps a cover)."""
    G, F, cG, cF = sb._cover_directions()
    n = sb._COVER_N
    rng = np.random.default_rng(13)
    y = rng.normal(size=(100_000, 3))
    y /= np.linalg.norm(y, axis=1, keepdims=True)
    k = np.argmax(np.abs(y), axis=1)
    z = y / y[np.arange(len(y)), k][:, None]                       # on the face z_k = +1 (y or -y)
    rest = np.array([[1, 2], [0, 2], [0, 1]])[k]
    u, w = z[np.arange(len(y)), rest[:, 0]], z[np.arange(len(y)), rest[:, 1]]
    i = np.minimum(((u + 1) / 2 * n).astype(int), n - 1)
    j = np.minimum(((w + 1) / 2 * n).astype(int), n - 1)
    cell = k * n * n + i * n + j

    def cos(a, b):
        return np.abs((a * b).sum(-1)) / np.linalg.norm(b, axis=-1)

    assert np.all(cos(y, G[cell]) >= cG)
    assert np.all(cos(y[:, None, :], F[cell]).max(axis=1) >= cF)
    assert 0.97 < cG < cF < 1


def test_spatial_bounds_across_singularity():
    """Square K (6 of the IPAnema 1 cables at ry = 30 deg, where det K changes sign inside the frame):
    boxes around singular poses. A box whose sampled poses have both signs of det K contains a singular
    pose, where sigma_p is unbounded: its upper bound must be inf; elsewhere the float values lie in the
    bounds."""
    ang = (0.0, 30.0, 0.0)
    rng = np.random.default_rng(14)
    # singular poses: bisection of det K along random segments with a sign change
    a = rng.uniform([-1.5, -1.2, 0.1], [1.5, 1.2, 1.9], (8000, 3))
    b = rng.uniform([-1.5, -1.2, 0.1], [1.5, 1.2, 1.9], (8000, 3))
    det = lambda P: np.linalg.det(ref_jacobian6(IP6, P, ang))          # noqa: E731
    da, db = det(a), det(b)
    keep = np.sign(da) != np.sign(db)
    a, b, da = a[keep][:60], b[keep][:60], da[keep][:60]
    for _ in range(50):
        m = 0.5 * (a + b)
        dm = det(m)
        same = np.sign(dm) == np.sign(da)
        a = np.where(same[:, None], m, a)
        b = np.where(same[:, None], b, m)
        da = np.where(same, dm, da)
    sing = 0.5 * (a + b)
    n = len(sing)
    assert n >= 40
    w = 10.0 ** rng.uniform(-5, -1.5, (n, 1))
    c = sing + w * rng.uniform(-4.0, 4.0, (n, 3))           # some boxes contain the singular pose, some not
    lo, hi = c - w, c + w
    pts = sample_boxes(lo, hi, 30, rng)
    d = det(pts.reshape(-1, 3)).reshape(n, 30)
    straddle = (d.min(axis=1) < 0) & (d.max(axis=1) > 0)
    assert straddle.sum() >= 10 and (~straddle).sum() >= 10
    kin = sens.SpatialKinematics(IP6, ang)
    K = ref_jacobian6(IP6, pts.reshape(-1, 3), ang)
    trusted = (np.linalg.cond(K) < 1e7).reshape(n, 30)       # where the float reference is reliable
    assert trusted.mean() > 0.5
    with np.errstate(all="ignore"):
        ve = vertex_sigma(K)
    for index, norm in (("point", "inf"), ("point", "2"), ("rotation", "inf")):
        lower, upper = sens.sensitivity_bounds(kin, lo, hi, index, norm)
        if index == "point":
            assert np.all(np.isinf(upper[straddle]))
        s = ve[index, norm].reshape(n, 30)
        assert np.all(((lower[:, None] <= s * (1 + 1e-9)) & (s <= upper[:, None] * (1 + 1e-9))) | ~trusted)
        assert np.all(lower <= upper)
        assert np.all(lower[:, None] <= np.where(trusted, s, np.inf) * (1 + 1e-9))


def test_bound_grid_encloses_sampled_sigma_across_the_singularity_circle():
    """The colour map's per-cell bounds hold at sampled poses (vertex enumeration), and cells across
    the singularity circle r = 4.3507 (phi = 45 deg) get an infinite upper bound, never a finite one."""
    robot = load_robot("khalilpour2012-3rpr")
    kin = sens.PlanarKinematics(robot, 45.0)
    lo, hi, lower, upper = sens.bound_grid(kin, (np.array([-5.0, -5.0]), np.array([5.0, 5.0])), 0.25)
    assert len(lo) == 40 * 40
    rng = np.random.default_rng(5)
    pts = lo[:, None, :] + (hi - lo)[:, None, :] * rng.random((len(lo), 8, 2))
    s = sens.float_sensitivity(kin, pts.reshape(-1, 2)).reshape(len(lo), 8)
    fin = np.isfinite(s)
    assert np.all((lower[:, None] <= s * (1 + 1e-9)) | ~fin) and np.all((s <= upper[:, None] * (1 + 1e-9)) | ~fin)
    r_lo = np.linalg.norm(np.clip(0.0, lo, hi), axis=1)                 # distance of the nearest point
    corners = np.stack([lo, hi, np.stack([lo[:, 0], hi[:, 1]], 1), np.stack([hi[:, 0], lo[:, 1]], 1)])
    r_hi = np.max(np.linalg.norm(corners, axis=2), axis=0)
    across = (r_lo <= 4.3507) & (4.3507 <= r_hi)
    assert across.sum() > 20 and np.all(np.isinf(upper[across]))
    assert np.all(np.isfinite(upper[np.linalg.norm(0.5 * (lo + hi), axis=1) < 2.0]))


def test_cli_bound_plot(tmp_path, capsys):
    png = tmp_path / "bound.png"
    rc = _run(["sensitivity", "khalilpour2012-3rpr", "--sigma-d", "0.35", "--orientation", "45",
               "--domain", "x=[-1,1],y=[-1,1]", "--eps", "0.1", "--bound-plot", str(png), "--quiet"])
    assert rc == 0 and png.read_bytes()[:4] == b"\x89PNG"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bound.png"]
    from intervalcdpr.cli import main

    capsys.readouterr()
    rc = main(["sensitivity", "khalilpour2012-3rpr", "--sigma-d", "0.35", "--orientation", "45",
               "--domain", "x=[-1,1],y=[-1,1]", "--eps", "0.001", "--bound-plot", str(tmp_path / "b2.png"),
               "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "--bound-plot" in err and err.count("\n") == 1
    assert not (tmp_path / "b2.png").exists()
