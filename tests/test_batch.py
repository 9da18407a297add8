"""``intervalcdpr batch``: records and summaries, resumption, failures, interruption, backends, bad manifests."""
import csv
import json
import os
import shutil

import numpy as np
import pytest

from certify import batch
from intervalcdpr.cli import main

# fast problems: closed-form single-cable families (instant), a budget-stopped all-taut solve,
# a coarse planar WFW with a variant, a coarse sensitivity map, and a robot that does not exist
MANIFEST = """
format = 1
title = "test batch"

[[job]]
id = "hang"
kind = "dgp"
robot = "berti2012-ex1"
lengths = [[7.5, 20, 20], [7.5, 10, 9.5]]
taut = "1"

[[job]]
id = "all-taut"
kind = "dgp"
robot = "berti2012-ex1"
taut = "1,2,3"
time_limit = 0.2

[[job]]
id = "ghost"
kind = "dgp"
robot = "no-such-robot"

[[job]]
id = "wfw"
kind = "wfw"
robot = "planar4-crossed"
wrench = "box: fx=[-1,1], fy=[-1,1]"
tension = [1, 20]
eps = 0.5

  [[job.variant]]
  name = "base"

  [[job.variant]]
  name = "weak"
  tension = [1, 5]

[[job]]
id = "sens"
kind = "sensitivity"
robot = "khalilpour2012-3rpr"
sigma_d = 0.35
orientation = 45
domain = "x=[-1.25,1.25],y=[-1.25,1.25]"
eps = 0.5
"""

IDS = ["hang/1", "hang/2", "all-taut", "ghost", "wfw/base", "wfw/weak", "sens"]


def _records(out):
    recs = {}
    for name in os.listdir(os.path.join(out, "jobs")):
        if name.endswith(".json") and not name.endswith(".paving.json"):
            with open(os.path.join(out, "jobs", name)) as fh:
                r = json.load(fh)
            recs[r["id"]] = r
    return recs


def _summary(out):
    with open(os.path.join(out, "summary.csv")) as fh:
        return list(csv.DictReader(fh))


def _strip_timing(obj):
    if isinstance(obj, dict):
        return {k: _strip_timing(v) for k, v in obj.items() if k not in ("time_s", "elapsed_s", "finished_at")}
    if isinstance(obj, list):
        return [_strip_timing(v) for v in obj]
    return obj


class Counter:
    """Wraps :func:`batch.run_unit`, counting the jobs actually computed (not the failed-to-resolve ones)."""

    def __init__(self, real, interrupt_after=None):
        self.real, self.interrupt_after, self.ran = real, interrupt_after, []

    def __call__(self, task, progress=None):
        if self.interrupt_after is not None and len(self.ran) >= self.interrupt_after:
            raise KeyboardInterrupt
        if task.error is None:
            self.ran.append(task.id)
        return self.real(task, progress)


@pytest.fixture(scope="module")
def first_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("batch")
    m = d / "study.toml"
    m.write_text(MANIFEST)
    out = d / "out"
    code = main(["batch", str(m), "--out", str(out), "--quiet"])
    return m, str(out), code


def test_first_run_records_and_summary(first_run):
    m, out, code = first_run
    assert code == 1                     # one job failed (unknown robot)
    recs = _records(out)
    assert set(recs) == set(IDS)
    st = {k: (r["status"], r["complete"]) for k, r in recs.items()}
    assert st == {"hang/1": ("complete", True), "hang/2": ("complete", True), "all-taut": ("incomplete", False),
                  "ghost": ("failed", False), "wfw/base": ("complete", True), "wfw/weak": ("complete", True),
                  "sens": ("complete", True)}
    assert "no-such-robot" in recs["ghost"]["reason"]
    assert "budget" in recs["all-taut"]["reason"]
    # closed-form family: hanging from cable 1 works when the other cables are long enough
    assert recs["hang/1"]["summary"]["equilibria"] == 2 and recs["hang/1"]["summary"]["stable"] == 1
    assert recs["hang/2"]["summary"]["equilibria"] == 0
    assert recs["hang/1"]["params"]["lengths"] == [7.5, 20, 20]
    assert recs["wfw/weak"]["params"]["tension"] == [1, 5]
    assert recs["wfw/base"]["result"]["robot"] == "planar4-crossed"
    # pavings: the existing writers' NPZ + sidecar, next to the record
    for jid in ("wfw/base", "wfw/weak", "sens"):
        f = recs[jid]["files"]
        z = np.load(os.path.join(out, f["paving"]))
        assert len(z["inner_lo"]) == recs[jid]["summary"]["inner_boxes"]
        assert os.path.exists(os.path.join(out, f["sidecar"]))
    s = recs["wfw/base"]["summary"]
    assert s["inner_volume"] + s["boundary_volume"] + s["outer_volume"] == pytest.approx(16.0)
    assert recs["wfw/weak"]["summary"]["inner_volume"] < s["inner_volume"]
    rows = _summary(out)
    assert [r["id"] for r in rows] == IDS
    row = {r["id"]: r for r in rows}
    assert row["hang/1"]["equilibria"] == "2" and row["hang/1"]["stable"] == "1"
    assert row["all-taut"]["status"] == "incomplete" and row["all-taut"]["complete"] == "false"
    assert row["ghost"]["status"] == "failed" and "no-such-robot" in row["ghost"]["reason"]
    assert float(row["wfw/base"]["inner_volume"]) == pytest.approx(s["inner_volume"])
    md = open(os.path.join(out, "summary.md")).read()
    assert all(f"| {i} |" in md for i in IDS) and "test batch" in md
    assert not [n for n in os.listdir(os.path.join(out, "jobs")) if n.startswith(".tmp")]


def test_rerun_skips_finished_jobs(first_run, monkeypatch, capsys):
    m, out, _ = first_run
    before = {n: os.stat(os.path.join(out, "jobs", n)).st_mtime_ns for n in os.listdir(os.path.join(out, "jobs"))}
    c = Counter(batch.run_unit)
    monkeypatch.setattr(batch, "run_unit", c)
    code = main(["batch", str(m), "--out", out])
    assert code == 1
    assert c.ran == []                   # nothing recomputed; only the failed job is retried (and fails again)
    err = capsys.readouterr().err
    assert "6 already done, 1 to run" in err and "ghost (dgp) failed" in err
    after = {n: os.stat(os.path.join(out, "jobs", n)).st_mtime_ns for n in os.listdir(os.path.join(out, "jobs"))}
    changed = {n for n in before if before[n] != after[n]}
    assert changed == {n for n in before if n.startswith("ghost-")}
    assert [r["status"] for r in _summary(out)] == ["complete", "complete", "incomplete", "failed", "complete",
                                                    "complete", "complete"]


def test_edited_job_reruns_alone(first_run, tmp_path, monkeypatch):
    m, out, _ = first_run
    out2 = tmp_path / "out"
    shutil.copytree(out, out2)
    m2 = tmp_path / "study.toml"
    m2.write_text(MANIFEST.replace("tension = [1, 5]", "tension = [1, 6]"))
    c = Counter(batch.run_unit)
    monkeypatch.setattr(batch, "run_unit", c)
    assert main(["batch", str(m2), "--out", str(out2), "--quiet"]) == 1
    assert c.ran == ["wfw/weak"]
    assert _records(str(out2))["wfw/weak"]["params"]["tension"] == [1, 6]


SMALL = """
[[job]]
id = "hang"
kind = "dgp"
robot = "berti2012-ex1"
lengths = [[7.5, 20, 20], [7.5, 10, 9.5], [7.5, 25, 25]]
taut = "1"

[[job]]
id = "sens"
kind = "sensitivity"
robot = "khalilpour2012-3rpr"
sigma_d = 0.35
orientation = 45
domain = "x=[-1.25,1.25],y=[-1.25,1.25]"
eps = 0.5

[[job]]
id = "wfw"
kind = "wfw"
robot = "planar4-crossed"
wrench = "box: fx=[-1,1], fy=[-1,1]"
tension = [1, 20]
eps = 0.5
"""


def test_interrupted_batch_keeps_finished_work(tmp_path, monkeypatch, capsys):
    m = tmp_path / "small.toml"
    m.write_text(SMALL)
    out = tmp_path / "small-results"        # the default output folder, next to the manifest
    c = Counter(batch.run_unit, interrupt_after=1)
    monkeypatch.setattr(batch, "run_unit", c)
    assert main(["batch", str(m), "--quiet"]) == 130
    assert "interrupted" in capsys.readouterr().err
    assert set(_records(str(out))) == {"hang/1"}
    assert [r["status"] for r in _summary(str(out))] == ["complete", "pending", "pending", "pending", "pending"]
    c2 = Counter(c.real)
    monkeypatch.setattr(batch, "run_unit", c2)
    assert main(["batch", str(m), "--quiet", "--require-complete"]) == 0
    assert c2.ran == ["hang/2", "hang/3", "sens", "wfw"]
    assert [r["status"] for r in _summary(str(out))] == ["complete"] * 5
    c3 = Counter(c.real)
    monkeypatch.setattr(batch, "run_unit", c3)
    assert main(["batch", str(m), "--quiet", "--force"]) == 0
    assert c3.ran == ["hang/1", "hang/2", "hang/3", "sens", "wfw"]


@pytest.fixture(scope="module")
def small_serial(tmp_path_factory):
    d = tmp_path_factory.mktemp("small")
    m = d / "small.toml"
    m.write_text(SMALL)
    assert main(["batch", str(m), "--out", str(d / "serial"), "--quiet"]) == 0
    return m, d / "serial"


def test_serial_and_loky_give_identical_records(small_serial, tmp_path):
    m, a = small_serial
    b = tmp_path / "loky"
    assert main(["batch", str(m), "--out", str(b), "--quiet", "--backend", "loky", "--jobs", "2"]) == 0
    ra, rb = _records(str(a)), _records(str(b))
    assert set(ra) == set(rb) == {"hang/1", "hang/2", "hang/3", "sens", "wfw"}
    for k in ra:
        assert _strip_timing(ra[k]) == _strip_timing(rb[k]), k
    for k in ("sens", "wfw"):
        za, zb = np.load(a / ra[k]["files"]["paving"]), np.load(b / rb[k]["files"]["paving"])
        assert za.files == zb.files
        for f in za.files:
            np.testing.assert_array_equal(za[f], zb[f])
    strip = lambda rows: [{k: v for k, v in r.items() if k != "time_s"} for r in rows]  # noqa: E731
    assert strip(_summary(str(a))) == strip(_summary(str(b)))


JOB = '[[job]]\nid = "j"\nkind = "dgp"\nrobot = "berti2012-ex1"\n'
BAD_MANIFESTS = {
    "malformed": ("[[job]\nid = 1\n", "malformed TOML"),
    "unknown-key": (JOB + "tauts = \"1\"\n", "'tauts'"),
    "unknown-kind": ('[[job]]\nid = "j"\nkind = "ik"\nrobot = "berti2012-ex1"\n', "kind"),
    "missing-robot": ('[[job]]\nid = "j"\nkind = "dgp"\n', "'robot'"),
    "missing-id": ('[[job]]\nkind = "dgp"\nrobot = "berti2012-ex1"\n', "'id'"),
    "duplicate-id": (JOB + JOB, "id"),
    "no-jobs": ("format = 1\n", "job"),
    "top-key": ("colour = 1\n" + JOB, "'colour'"),
    "bad-type": (JOB + "time_limit = \"soon\"\n", "time_limit"),
    "bad-taut": (JOB + "taut = \"1,x\"\n", "taut"),
    "lengths-and-grid": (JOB + "lengths = [1, 2, 3]\ngrid = {lo = [1], hi = [1], n = [1]}\n", "lengths / grid"),
    "wfw-missing-tension": ('[[job]]\nid = "w"\nkind = "wfw"\nrobot = "planar4-crossed"\nwrench = "box: fx=0"\n',
                            "'tension'"),
    "variant-unknown-key": ('[[job]]\nid = "w"\nkind = "wfw"\nrobot = "planar4-crossed"\nwrench = "box: fx=0"\n'
                            'tension = [1, 2]\n[[job.variant]]\nname = "a"\ntmax = 3\n', "'tmax'"),
    "wfw-bad-cable-model": ('[[job]]\nid = "w"\nkind = "wfw"\nrobot = "cogiro"\nwrench = "box: fz=-893.28"\n'
                            'tension = [100, 5000]\ncable_model = "wobbly"\n', "cable_model"),
    "variant-bad-cable-model": ('[[job]]\nid = "w"\nkind = "wfw"\nrobot = "cogiro"\nwrench = "box: fz=-893.28"\n'
                                'tension = [100, 5000]\n[[job.variant]]\nname = "a"\ncable_model = 3\n',
                                "cable_model"),
    "sens-missing-sigma": ('[[job]]\nid = "s"\nkind = "sensitivity"\nrobot = "khalilpour2012-3rpr"\n'
                           'orientation = 45\n', "'sigma_d'"),
}


@pytest.mark.parametrize("name", sorted(BAD_MANIFESTS))
def test_bad_manifest_one_line_exit_2_nothing_written(tmp_path, name, capsys):
    text, needle = BAD_MANIFESTS[name]
    m = tmp_path / "bad.toml"
    m.write_text(text)
    code = main(["batch", str(m), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and err.startswith("intervalcdpr: error:"), err
    assert needle in err
    assert sorted(os.listdir(tmp_path)) == ["bad.toml"]


def test_missing_manifest_exit_2(tmp_path, capsys):
    assert main(["batch", str(tmp_path / "none.toml")]) == 2
    assert "cannot read" in capsys.readouterr().err
    assert os.listdir(tmp_path) == []


def test_grid_and_robot_dependent_errors(tmp_path):
    m = tmp_path / "g.toml"
    m.write_text('[[job]]\nid = "g"\nkind = "dgp"\nrobot = "berti2012-ex1"\ntaut = "1"\n'
                 'grid = {lo = [7, 20, 20], hi = [8, 20, 20], n = [3, 1, 1]}\n'
                 '[[job]]\nid = "short"\nkind = "dgp"\nrobot = "berti2012-ex1"\nlengths = [7.5, 10]\n'
                 '[[job]]\nid = "dom"\nkind = "wfw"\nrobot = "planar4-crossed"\nwrench = "box: fx=0"\n'
                 'tension = [1, 2]\ndomain = "x=[0,1]"\n')
    units = batch.expand(batch.load_manifest(str(m)))
    assert [u.id for u in units] == ["g/1", "g/2", "g/3", "short", "dom"]
    assert [u.params["lengths"][0] for u in units[:3]] == ["7", "15/2", "8"]
    tasks = [batch.resolve(u, str(tmp_path)) for u in units]
    assert [t.error is None for t in tasks] == [True, True, True, False, False]
    assert tasks[3].error.startswith("lengths:") and "3 cables" in tasks[3].error
    assert tasks[4].error.startswith("domain:") and "missing y" in tasks[4].error
    assert len({t.key for t in tasks}) == 5


def test_dask_backend_gives_the_same_records(small_serial, tmp_path):
    distributed = pytest.importorskip("distributed")
    m, a = small_serial
    b = tmp_path / "dask"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        assert main(["batch", str(m), "--out", str(b), "--quiet", "--backend", "dask",
                     "--scheduler", cluster.scheduler_address]) == 0
    ra, rb = _records(str(a)), _records(str(b))
    assert set(ra) == set(rb)
    for k in ra:
        assert _strip_timing(ra[k]) == _strip_timing(rb[k]), k


def test_dask_without_scheduler_exit_2(tmp_path, capsys):
    m = tmp_path / "small.toml"
    m.write_text(SMALL)
    assert main(["batch", str(m), "--backend", "dask"]) == 2
    assert "--scheduler" in capsys.readouterr().err
    assert sorted(os.listdir(tmp_path)) == ["small.toml"]


def test_exception_in_a_job_is_recorded_and_thumbnails(tmp_path, monkeypatch):
    m = tmp_path / "t.toml"
    m.write_text('[[job]]\nid = "a"\nkind = "dgp"\nrobot = "berti2012-ex1"\ntaut = "1"\nlengths = [7.5, 20, 20]\n'
                 '[[job]]\nid = "b"\nkind = "sensitivity"\nrobot = "khalilpour2012-3rpr"\nsigma_d = 0.35\n'
                 'orientation = 45\ndomain = "x=[-1,1],y=[-1,1]"\neps = 0.5\n'
                 '[[job]]\nid = "c"\nkind = "dgp"\nrobot = "berti2012-ex1"\ntaut = "1,2,3"\ntime_limit = 0.1\n')
    real = batch._RUNNERS["dgp"]

    def boom(task, progress=None):
        if task.id == "a":
            raise RuntimeError("solver exploded\nsecond line")
        return real(task, progress)

    monkeypatch.setitem(batch._RUNNERS, "dgp", boom)
    out = tmp_path / "out"
    assert main(["batch", str(m), "--out", str(out), "--quiet", "--thumbnails"]) == 1
    recs = _records(str(out))
    assert recs["a"]["status"] == "failed" and recs["a"]["complete"] is False
    assert recs["a"]["reason"].startswith("RuntimeError: solver exploded (at test_batch.py:")
    assert recs["b"]["status"] == "complete" and recs["c"]["status"] == "incomplete"
    png = recs["b"]["files"]["thumbnail"]
    assert os.path.getsize(out / png) > 0 and png in open(out / "summary.md").read()
    monkeypatch.setitem(batch._RUNNERS, "dgp", real)
    assert main(["batch", str(m), "--out", str(out), "--quiet", "--require-complete"]) == 1   # c incomplete
    assert _records(str(out))["a"]["status"] == "complete"                                   # a retried


def test_spatial_sensitivity_jobs(tmp_path):
    """A spatial sensitivity job takes [rx, ry, rz]; one angle for a spatial robot fails that job alone."""
    m = tmp_path / "s.toml"
    m.write_text('[[job]]\nid = "ip"\nkind = "sensitivity"\nrobot = "ipanema1"\nsigma_d = 1.0\n'
                 'orientation = [0, 0, 10]\ndomain = "x=[-0.2,0.2],y=[-0.2,0.2],z=[-0.2,0.2]"\neps = 0.1\n'
                 '[[job]]\nid = "one-angle"\nkind = "sensitivity"\nrobot = "ipanema1"\nsigma_d = 1.0\n'
                 'orientation = 5\n')
    out = tmp_path / "out"
    assert main(["batch", str(m), "--out", str(out), "--quiet"]) == 1     # a job failed
    recs = _records(str(out))
    assert recs["ip"]["status"] == "complete" and recs["ip"]["complete"] is True
    assert recs["one-angle"]["status"] == "failed" and recs["one-angle"]["reason"].startswith("orientation:")
    assert "RX,RY,RZ" in recs["one-angle"]["reason"]
    with np.load(next(str(p) for p in (out / "jobs").glob("ip-*.npz"))) as z:
        assert z["inner_lo"].shape[1] == 3


def test_sagging_cable_models_in_batch(tmp_path):
    """A wfw job takes ``cable_model`` (and its variants override it): the same WfwJob validation as
    the CLI, so a planar robot with sagging cables fails that job alone, with the option named."""
    m = tmp_path / "c.toml"
    m.write_text('[[job]]\nid = "cogiro"\nkind = "wfw"\nrobot = "cogiro"\n'
                 'wrench = "box: fx=[-20,20], fy=[-20,20], fz=-893.28"\ntension = [100, 5000]\n'
                 'domain = "x=[-0.2,0.2],y=[-0.2,0.2],z=[2.2,2.6]"\neps = 0.2\ncable_model = "catenary"\n'
                 '  [[job.variant]]\n  name = "catenary"\n'
                 '  [[job.variant]]\n  name = "parabolic"\n  cable_model = "parabolic"\n'
                 '[[job]]\nid = "planar"\nkind = "wfw"\nrobot = "planar4-crossed"\nwrench = "box: fx=0"\n'
                 'tension = [1, 2]\ncable_model = "parabolic"\n')
    out = tmp_path / "out"
    assert main(["batch", str(m), "--out", str(out), "--quiet"]) == 1     # the planar job failed
    recs = _records(str(out))
    for name in ("catenary", "parabolic"):
        rec = recs[f"cogiro/{name}"]
        assert rec["status"] == "complete" and rec["params"]["cable_model"] == name
    assert recs["cogiro/catenary"]["key"] != recs["cogiro/parabolic"]["key"]
    assert recs["planar"]["status"] == "failed" and recs["planar"]["reason"].startswith("cable_model: sagging")
    side = json.loads(next((out / "jobs").glob("cogiro+catenary-*.paving.json")).read_text())
    assert side["parameters"]["cable_model"] == "catenary" and side["parameters"]["mass_per_length"] == [0.1] * 8
