"""Soundness and bookkeeping of the set-inversion paver (intervalcdpr.paver).

Sets with a known description (an annulus, an intersection of two disks) are
paved with a classifier built here from interval evaluation of the defining
functions; random points of INNER boxes must all be in the set and random
points of OUTER boxes all outside, checked with plain float math.
"""
from __future__ import annotations

import json

import numpy as np
import pytest
import sympy as sp

from intervalcdpr.expr import System
from intervalcdpr.paver import ConstraintClassifier, Paver, Paving, PavingVerdict, load_paving
from intervalcdpr.search import SolveStatus

x, y = sp.symbols("x y")


def annulus():
    S = System([], [x, y], inequalities=[(x**2 + y**2, 1, 4)])

    def member(p):
        r2 = p[:, 0] * p[:, 0] + p[:, 1] * p[:, 1]
        return (1 <= r2) & (r2 <= 4)
    return S, member, ([-2.5, -2.5], [2.5, 2.5])


def two_disks():
    S = System([], [x, y], inequalities=[(x - sp.Rational(1, 2))**2 + y**2 - 1, (x + sp.Rational(1, 2))**2 + y**2 - 1])

    def member(p):
        a = (p[:, 0] - 0.5) * (p[:, 0] - 0.5) + p[:, 1] * p[:, 1]
        b = (p[:, 0] + 0.5) * (p[:, 0] + 0.5) + p[:, 1] * p[:, 1]
        return (a <= 1) & (b <= 1)
    return S, member, ([-2.0, -1.5], [2.0, 1.5])


SETS = {"annulus": annulus, "two-disks": two_disks}


def sample_in_boxes(lo, hi, n, rng):
    """n points in the boxes (each box chosen with probability ∝ its area), corners included."""
    vol = np.prod(hi - lo, axis=1)
    k = rng.choice(len(lo), size=n, p=vol / vol.sum())
    u = rng.random((n, lo.shape[1]))
    u[: n // 20] = np.round(u[: n // 20])          # 5% box corners
    return lo[k] + u * (hi[k] - lo[k])


def box_volume(lo, hi):
    return float(np.sum(np.prod(hi - lo, axis=1)))


@pytest.mark.parametrize("name", sorted(SETS))
def test_inner_and_outer_boxes_are_sound(name):
    S, member, (lo, hi) = SETS[name]()
    P = Paver(ConstraintClassifier(S), eps=0.05).pave(lo, hi)
    assert P.complete and P.status is not SolveStatus.BUDGET
    assert len(P.inner_lo) > 50 and len(P.outer_lo) > 50 and len(P.boundary_lo) > 50
    rng = np.random.default_rng(12345)
    pin = sample_in_boxes(P.inner_lo, P.inner_hi, 20000, rng)
    pout = sample_in_boxes(P.outer_lo, P.outer_hi, 20000, rng)
    assert np.count_nonzero(~member(pin)) == 0
    assert np.count_nonzero(member(pout)) == 0
    # boundary boxes are below eps, the others were decided
    assert np.all(P.boundary_hi - P.boundary_lo <= 0.05)


@pytest.mark.parametrize("name", sorted(SETS))
def test_boxes_cover_the_domain_without_overlap(name):
    S, member, (lo, hi) = SETS[name]()
    P = Paver(ConstraintClassifier(S), eps=0.05).pave(lo, hi)
    vol = P.volumes()
    domain = float(np.prod(np.subtract(hi, lo)))
    assert vol["unexplored"] == 0.0
    assert vol["inner"] + vol["outer"] + vol["boundary"] == pytest.approx(domain, rel=1e-12)
    # every point of the domain is in some box; with the volumes adding up, the boxes do not overlap
    all_lo = np.concatenate([P.inner_lo, P.outer_lo, P.boundary_lo])
    all_hi = np.concatenate([P.inner_hi, P.outer_hi, P.boundary_hi])
    assert np.all(all_lo >= lo) and np.all(all_hi <= hi) and np.all(all_lo <= all_hi)
    pts = np.random.default_rng(7).uniform(lo, hi, size=(1500, 2))
    hit = np.zeros(len(pts), dtype=int)
    for a in range(0, len(all_lo), 500):
        blo, bhi = all_lo[a:a + 500], all_hi[a:a + 500]
        inside = np.all((blo[None] <= pts[:, None]) & (pts[:, None] < bhi[None]), axis=2)
        hit += inside.sum(axis=1)
    assert np.all(hit == 1)           # half-open boxes: exactly one box per point
    # the boundary boxes hold the boundary of the set: points on it are in boundary boxes only
    t = np.linspace(0, 2 * np.pi, 401)
    if name == "annulus":
        curve = np.concatenate([np.stack([np.cos(t), np.sin(t)], 1), 2 * np.stack([np.cos(t), np.sin(t)], 1)])
        on = np.all((P.boundary_lo[None] <= curve[:, None]) & (curve[:, None] <= P.boundary_hi[None]), axis=2)
        assert on.any(axis=1).all()


def test_inner_volume_grows_and_boundary_shrinks_as_eps_decreases():
    S, member, (lo, hi) = annulus()
    exact_inner = 3 * np.pi
    prev = None
    for eps in (0.4, 0.2, 0.1, 0.05, 0.025):
        v = Paver(ConstraintClassifier(S), eps=eps).pave(lo, hi).volumes()
        assert v["inner"] <= exact_inner                         # inner boxes are inside the set
        assert v["inner"] + v["boundary"] >= exact_inner         # the set is inside inner ∪ boundary
        if prev is not None:
            assert v["inner"] > prev["inner"]
            assert v["boundary"] < prev["boundary"]
            assert v["outer"] >= prev["outer"]
        prev = v
    assert prev["boundary"] < 0.1 * 25


def test_budget_stopped_paving_is_incomplete_and_reports_unexplored_boxes():
    S, member, (lo, hi) = annulus()
    P = Paver(ConstraintClassifier(S), eps=0.01, max_boxes=60, batch=16).pave(lo, hi)
    assert not P.complete and P.status is SolveStatus.BUDGET
    assert P.stats.boxes == 60
    assert len(P.unexplored_lo) > 0
    vol = P.volumes()
    assert vol["unexplored"] > 0
    assert sum(vol.values()) == pytest.approx(25.0, rel=1e-12)
    assert P.summary()["complete"] is False and P.summary()["status"] == "budget"
    P = Paver(ConstraintClassifier(S), time_limit=0.0).pave(lo, hi)
    assert not P.complete and P.counts() == {"inner": 0, "outer": 0, "boundary": 0, "unexplored": 1}


def test_progress_is_reported():
    S, member, (lo, hi) = annulus()
    seen = []
    P = Paver(ConstraintClassifier(S), eps=0.1, batch=32).pave(lo, hi, progress=seen.append)
    assert len(seen) > 3
    assert seen[-1].boxes == P.stats.boxes and seen[-1].queue == 0
    decided = [p.volume_decided for p in seen]
    assert decided == sorted(decided) and 0 < decided[-1] < 1
    v = P.volumes()
    assert decided[-1] == pytest.approx((v["inner"] + v["outer"]) / 25.0)


def test_save_and_load_round_trip(tmp_path):
    S, member, (lo, hi) = two_disks()
    P = Paver(ConstraintClassifier(S), eps=0.1, max_boxes=100).pave(lo, hi)
    path = tmp_path / "paving.npz"
    P.save(str(path), sidecar={"problem": "two disks", "eps": 0.1, "domain": np.array([lo, hi])})
    with np.load(path) as z:
        keys = set(z.files)
    assert {"inner_lo", "inner_hi", "outer_lo", "outer_hi", "boundary_lo", "boundary_hi"} <= keys
    meta = json.loads((tmp_path / "paving.json").read_text())
    assert meta["problem"] == "two disks" and meta["domain"] == [lo, hi]
    assert meta["complete"] is False and meta["status"] == "budget"
    assert meta["counts"] == P.counts()
    assert meta["volumes"]["inner"] == pytest.approx(P.volumes()["inner"])
    assert meta["stats"]["boxes"] == 100
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".tmp")]   # no temporary files left
    Q = load_paving(str(path))
    assert isinstance(Q, Paving)
    for k, a in P.arrays().items():
        assert np.array_equal(a, getattr(Q, k)), k
    assert Q.status is SolveStatus.BUDGET and not Q.complete
    assert Q.stats.boxes == P.stats.boxes and Q.stats.bisections == P.stats.bisections
    # a complete paving comes back complete
    P2 = Paver(ConstraintClassifier(S), eps=0.2).pave(lo, hi)
    P2.save(str(tmp_path / "full.npz"))
    assert load_paving(str(tmp_path / "full.npz")).complete


def test_classifier_returning_bad_codes_is_an_error():
    class Bad:
        def classify(self, lo, hi):
            return np.full(len(lo), 7)

    class Short:
        def classify(self, lo, hi):
            return np.zeros(len(lo) + 1, dtype=np.int8)

    for c in (Bad(), Short()):
        with pytest.raises(ValueError, match="PavingVerdict"):
            Paver(c).pave([0, 0], [1, 1])


def test_unsplittable_box_becomes_boundary_instead_of_looping():
    # regression: with eps = 0 a box one ulp wide was "bisected" into itself forever
    class Never:
        def classify(self, lo, hi):
            return np.full(len(lo), PavingVerdict.UNKNOWN, dtype=np.int8)

    a = 1.0
    b = np.nextafter(1.0, 2.0)
    P = Paver(Never(), eps=0.0, max_boxes=100).pave([a, 3.0], [b, np.nextafter(3.0, 4.0)])
    assert P.complete
    assert P.counts() == {"inner": 0, "outer": 0, "boundary": 1, "unexplored": 0}


def test_invalid_domain_is_rejected():
    S, member, _ = annulus()
    with pytest.raises(ValueError, match="bounded"):
        Paver(ConstraintClassifier(S)).pave([0, 0], [np.inf, 1])
    with pytest.raises(ValueError, match="bounded"):
        Paver(ConstraintClassifier(S)).pave([1, 0], [0, 1])


def test_atomic_outputs_have_normal_permissions_and_leave_nothing_on_failure(tmp_path):
    import os

    from intervalcdpr.atomic import atomic_path, atomic_write_text

    p = tmp_path / "out.json"
    atomic_write_text(str(p), "{}")
    mask = os.umask(0)
    os.umask(mask)
    assert (p.stat().st_mode & 0o777) == (0o666 & ~mask)      # not mkstemp's 0600
    try:
        with atomic_path(str(p)) as tmp, open(tmp, "w") as fh:
            fh.write("half")
            raise KeyboardInterrupt
    except KeyboardInterrupt:
        pass
    assert p.read_text() == "{}" and sorted(os.listdir(tmp_path)) == ["out.json"]


def test_json_default_writes_numpy_values_and_refuses_others():
    import doctest

    from intervalcdpr import jsonio

    assert doctest.testmod(jsonio).failed == 0
    assert json.loads(json.dumps({"a": np.zeros((2, 1)), "b": np.float32(0.5)}, default=jsonio.json_default)) == \
        {"a": [[0.0], [0.0]], "b": 0.5}
    with pytest.raises(TypeError):
        json.dumps({"x": object()}, default=jsonio.json_default)
