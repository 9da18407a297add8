"""Chunked runs (intervalcdpr.parallel): same results on every backend, budgets, checkpoints.

Serial, joblib/loky (2 workers) and a real ``dask.distributed.LocalCluster``
(2 worker processes) must give identical solutions, undecided boxes and
pavings. A checkpointed run killed with SIGKILL and resumed gives the result
of an uninterrupted run, with every chunk counted once.
"""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
import sympy as sp

from intervalcdpr.blas import BLAS_THREAD_VARIABLES
from intervalcdpr.expr import System
from intervalcdpr.errors import InputError
from intervalcdpr.parallel import PaveJob, Search, SolveJob, executor, run, run_many, split_boxes
from intervalcdpr.paver import ConstraintClassifier, Paver, PavingVerdict
from intervalcdpr.search import SolveStatus
from intervalcdpr.solver import Solver

try:
    import distributed  # noqa: F401
    HAVE_DASK = True
except ImportError:   # pragma: no cover
    HAVE_DASK = False
needs_dask = pytest.mark.skipif(not HAVE_DASK, reason="dask.distributed is not installed "
                                                      "(pip install 'intervalcdpr[dask]')")

# the classifier below is sent to loky and Dask worker processes, which cannot import this test
# module: have cloudpickle (used by both) send its code by value
try:
    import cloudpickle
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
except ImportError:   # pragma: no cover
    pass

x, y = sp.symbols("x y")


# zeros at x = 0 and x = ±1/2, y = 0: on the faces of the initial chunks of [-1, 1]^2 (cut at 0.5)
ROOTS = [(-0.5, -0.25), (0.0, 0.0), (0.5, 0.75)]
DOMAIN = ([-1.0, -1.0], [1.0, 1.0])


def solve_job():
    return SolveJob(Solver(System([x * (4 * x**2 - 1), y - x**2 - x], [x, y])))


def curve_job():
    """A curve of solutions: only undecided boxes (run with CURVE_KW: each chunk settles its own
    small boxes, ~50 ms a chunk, so fewer, larger chunks here)."""
    return SolveJob(Solver(System([x**2 + y**2 - 1, x**2 + y**2 - 1], [x, y]), eps=0.1))


def pave_job(eps=0.05):
    S = System([], [x, y], inequalities=[(x**2 + y**2, 1, 4)])
    return PaveJob(Paver(ConstraintClassifier(S), eps=eps), fingerprint="annulus 1 <= x^2+y^2 <= 4")


PAVE_DOMAIN = ([-2.5, -2.5], [2.5, 2.5])
SOLVE_KW = dict(chunk_boxes=2, fanout=3, initial_chunks=8)
PAVE_KW = dict(chunk_boxes=100, fanout=4, initial_chunks=8)
CURVE_KW = dict(chunk_boxes=16, fanout=3, initial_chunks=8)


def run_all(**backend):
    return {"solve": run(solve_job(), *DOMAIN, **SOLVE_KW, **backend),
            "curve": run(curve_job(), [-1.5, -1.5], [1.5, 1.5], **CURVE_KW, **backend),
            "pave": run(pave_job(), *PAVE_DOMAIN, **PAVE_KW, **backend)}


def assert_same_solve(a, b):
    assert a.status is b.status
    assert len(a.solutions) == len(b.solutions)
    for s, t in zip(a.solutions, b.solutions):
        for k in ("x", "exist_lo", "exist_hi", "unique_lo", "unique_hi"):
            assert np.array_equal(getattr(s, k), getattr(t, k)), k
        assert s.certified == t.certified and s.feasible == t.feasible
    for k in ("undecided_lo", "undecided_hi", "unexplored_lo", "unexplored_hi"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    assert a.stats.boxes == b.stats.boxes and a.stats.bisections == b.stats.bisections


def assert_same_paving(a, b):
    assert a.status is b.status
    for k, v in a.arrays().items():
        assert np.array_equal(v, b.arrays()[k]), k
    assert a.stats.boxes == b.stats.boxes


@pytest.fixture(scope="module")
def serial():
    return run_all(backend="serial")


@pytest.fixture(scope="module")
def dask_client():
    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


# ----------------------------------------------------------------------------
def test_serial_chunked_run_is_complete_with_roots_on_chunk_faces(serial):
    res = serial["solve"]
    assert res.status is SolveStatus.COMPLETE and res.complete
    assert len(res.solutions) == len(ROOTS)
    for r in ROOTS:
        assert sum(np.all((s.exist_lo <= r) & (r <= s.exist_hi)) for s in res.solutions) == 1, r
        assert sum(np.all((s.unique_lo <= r) & (r <= s.unique_hi)) for s in res.solutions) == 1, r
    assert all(s.certified is True for s in res.solutions)
    assert len(res.undecided_lo) == 0
    # the same zeros as one unchunked solve
    one = solve_job().solver.solve(*DOMAIN)
    assert one.complete
    np.testing.assert_allclose([s.x for s in res.solutions], [s.x for s in one.solutions], atol=1e-14)


def test_root_on_the_face_between_two_chunks_is_not_lost():
    # regression: a chunk only recorded a zero whose existence box lay inside the chunk, so a
    # zero on the cut x = 0 between the two initial chunks ended undecided in both
    job = SolveJob(Solver(System([x, y - x**3 - x], [x, y])))
    res = run(job, [-1, -1], [1, 1], chunk_boxes=2, initial_chunks=2)
    assert res.status is SolveStatus.COMPLETE
    assert len(res.solutions) == 1 and res.solutions[0].certified is True
    assert np.all((res.solutions[0].exist_lo <= 0) & (0 <= res.solutions[0].exist_hi))


def test_curve_and_paving_serial_results(serial):
    cur = serial["curve"]
    assert cur.status is SolveStatus.UNDECIDED and not cur.solutions and len(cur.undecided_lo) > 20
    t = np.linspace(0, 2 * np.pi, 499)
    pts = np.stack([np.cos(t), np.sin(t)], axis=1)
    inside = np.all((cur.undecided_lo[None] <= pts[:, None]) & (pts[:, None] <= cur.undecided_hi[None]), axis=2)
    assert inside.any(axis=1).all()      # the curve is covered by the undecided boxes of all chunks
    pav = serial["pave"]
    assert pav.complete
    v = pav.volumes()
    assert v["inner"] + v["outer"] + v["boundary"] == pytest.approx(25.0, rel=1e-12)
    assert v["inner"] <= 3 * math.pi <= v["inner"] + v["boundary"]
    assert pav.stats.boxes > 10 * PAVE_KW["chunk_boxes"]        # many chunks


def test_loky_gives_identical_results(serial):
    par = run_all(backend="loky", n_jobs=2)
    for k in ("solve", "curve"):
        assert_same_solve(serial[k], par[k])
    assert_same_paving(serial["pave"], par["pave"])


@needs_dask
def test_dask_local_cluster_gives_identical_results(serial, dask_client):
    assert len(dask_client.nthreads()) == 2
    par = run_all(backend="dask", client=dask_client)
    for k in ("solve", "curve"):
        assert_same_solve(serial[k], par[k])
    assert_same_paving(serial["pave"], par["pave"])
    # regression: the job was scattered under a key hashed from its contents, so running the
    # same job again at once on the same client raced with the release of the previous copy
    # and failed with "lost dependencies" (FuturesCancelledError)
    job = solve_job()
    for _ in range(3):
        assert_same_solve(serial["solve"], run(job, *DOMAIN, **SOLVE_KW, backend="dask", client=dask_client))


def three_searches(record: list, ck=None):
    """The searches of run_all as one run_many list; ``record`` gets (name, result, seconds) from
    on_result."""
    def hook(name):
        return lambda res, seconds: record.append((name, res, seconds))

    return [Search(solve_job(), *DOMAIN, **SOLVE_KW, on_result=hook("solve"),
                   checkpoint=None if ck is None else str(ck / "solve")),
            Search(curve_job(), [-1.5, -1.5], [1.5, 1.5], **CURVE_KW, on_result=hook("curve")),
            Search(pave_job(), *PAVE_DOMAIN, **PAVE_KW, on_result=hook("pave"),
                   checkpoint=None if ck is None else str(ck / "pave"))]


@pytest.mark.parametrize("backend", ["serial", "loky", pytest.param("dask", marks=needs_dask)])
def test_searches_side_by_side_give_each_search_its_own_result(serial, backend, request):
    """run_many shares the workers between searches; each result is the one of the search run alone
    (solutions, undecided and unexplored boxes, box counts), and on_result is called once per search."""
    record: list = []
    kw = {"client": request.getfixturevalue("dask_client")} if backend == "dask" else {}
    solve, curve, pave = run_many(three_searches(record), backend=backend, n_jobs=2, **kw)
    assert_same_solve(solve, serial["solve"])
    assert_same_solve(curve, serial["curve"])
    assert_same_paving(pave, serial["pave"])
    assert sorted(name for name, _, _ in record) == ["curve", "pave", "solve"]
    for name, res, seconds in record:
        assert res is {"solve": solve, "curve": curve, "pave": pave}[name] and seconds >= 0


def test_searches_side_by_side_keep_their_own_budgets_and_checkpoints(tmp_path, serial):
    """A budget stops only its search; each search has its own checkpoint, and a second run_many
    with the same checkpoints runs no chunk and gives the same results."""
    searches = three_searches([])
    searches[0].max_boxes = 5
    solve, curve, pave = run_many(searches, backend="loky", n_jobs=2)
    assert solve.status is SolveStatus.BUDGET and len(solve.unexplored_lo) > 0
    assert_same_solve(curve, serial["curve"])
    assert_same_paving(pave, serial["pave"])
    first = run_many(three_searches([], tmp_path), backend="loky", n_jobs=2)
    assert sorted(os.listdir(tmp_path)) == ["pave", "solve"]
    CountingSolveJob.calls = 0
    again = three_searches([], tmp_path)
    again[0].job = CountingSolveJob(again[0].job.solver)
    second = run_many(again, backend="serial")
    assert CountingSolveJob.calls == 0
    assert_same_solve(second[0], first[0])
    assert_same_paving(second[2], first[2])
    assert_same_solve(first[0], serial["solve"])


def test_progress_counts_every_chunk_once(serial):
    seen = []
    res = run(pave_job(), *PAVE_DOMAIN, **PAVE_KW, progress=seen.append)
    assert_same_paving(serial["pave"], res)
    done = [p.chunks_done for p in seen]
    assert done == sorted(done) and set(range(1, done[-1] + 1)) <= set(done)   # each chunk once
    assert seen[-1].chunks_pending == 0 and seen[-1].boxes == res.stats.boxes
    assert seen[-1].volume_decided == pytest.approx(1.0)
    for a, b in zip(seen, seen[1:]):      # boxes and decided volume never go back
        assert a.boxes <= b.boxes and a.volume_decided <= b.volume_decided + 1e-12


def test_serial_run_reports_progress_inside_a_chunk():
    """One chunk for the whole paving: the serial run still reports after each batch."""
    seen = []
    res = run(pave_job(), *PAVE_DOMAIN, chunk_boxes=10 ** 6, fanout=4, initial_chunks=1, progress=seen.append)
    inside = [p for p in seen if p.chunks_done == 0]
    assert len(inside) >= 5 and inside[0].boxes < inside[-1].boxes <= res.stats.boxes
    assert inside[0].volume_decided < inside[-1].volume_decided < 1
    assert seen[-1].chunks_done == 1 and seen[-1].volume_decided == pytest.approx(1.0)


def test_unknown_backend_or_missing_scheduler_is_an_error():
    with pytest.raises(ValueError, match="unknown backend"):
        run(solve_job(), *DOMAIN, backend="threads")
    if HAVE_DASK:
        with pytest.raises(ValueError, match="scheduler"):
            run(solve_job(), *DOMAIN, backend="dask")


def _square(v):
    return v * v


def test_executor_factory_runs_tasks_on_loky():
    with executor("loky", n_jobs=2) as pool:
        assert pool.backend == "loky" and pool.workers == 2
        futures = [pool.submit(_square, k) for k in range(5)]
        done = set()
        while len(done) < len(futures):
            done |= pool.wait_any([f for f in futures if f not in done])
        assert [f.result() for f in futures] == [0, 1, 4, 9, 16]
        # loky pickles every task's arguments: a shared object is pickled once, unpickled once per worker
        assert pool.share(DOMAIN).get() is DOMAIN


def _shared_identity(shared):
    return os.getpid(), id(shared.get()), shared.get()


def _blas_environment():
    return {k: os.environ.get(k) for k in BLAS_THREAD_VARIABLES}


def test_a_shared_object_is_unpickled_once_per_loky_worker():
    job = {"data": np.arange(1000.0)}
    with executor("loky", n_jobs=2) as pool:
        shared = pool.share(job)
        out = [f.result() for f in [pool.submit(_shared_identity, shared) for _ in range(12)]]
    ids = {}
    for pid, oid, value in out:
        assert np.array_equal(value["data"], job["data"])
        ids.setdefault(pid, set()).add(oid)
    assert all(len(v) == 1 for v in ids.values())      # one object per worker process, reused


def test_loky_workers_start_with_one_blas_thread_unless_told():
    with executor("loky", n_jobs=2) as pool:
        got = pool.submit(_blas_environment).result()
    assert got == {k: os.environ.get(k, "1") for k in BLAS_THREAD_VARIABLES}


@pytest.mark.parametrize("given", [None, "3"])
def test_the_command_line_sets_one_blas_thread_before_numpy_unless_told(given):
    env = {k: v for k, v in os.environ.items() if k not in BLAS_THREAD_VARIABLES}
    if given is not None:
        env["OPENBLAS_NUM_THREADS"] = given
    # main() sets them before it loads numpy; a process that has numpy already is left alone
    code = ("import os; from intervalcdpr.cli import main; main([]); import numpy; "
            "from intervalcdpr.blas import limit_threads_before_numpy as f; "
            "print(f(), os.environ['OPENBLAS_NUM_THREADS'], os.environ['OMP_NUM_THREADS'])")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout
    assert out.splitlines()[-1].split() == ["False", given or "1", "1"]


def test_executor_factory_refuses_unknown_backends_and_dask_without_a_cluster():
    with pytest.raises(InputError, match="unknown backend"):
        with executor("threads"):
            pass
    if HAVE_DASK:
        with pytest.raises(InputError, match="scheduler"):
            with executor("dask"):
                pass


@needs_dask
def test_executor_factory_uses_a_given_dask_client_and_leaves_it_open(dask_client):
    with executor("dask", client=dask_client) as pool:
        assert pool.backend == "dask" and pool.workers == 2
        data = pool.share(3)
        fut = pool.submit(_square, data, key="executor-test-square")
        assert pool.wait_any([fut]) == {fut} and fut.result() == 9 and fut.key == "executor-test-square"
    assert dask_client.status == "running"


# ----------------------------------------------------------------------------
def test_split_boxes_covers_the_box_deterministically():
    parts = split_boxes(np.array([[-1.0, -1.0]]), np.array([[1.0, 1.0]]), 8)
    assert len(parts) == 8
    lo = np.concatenate([p[0] for p in parts])
    hi = np.concatenate([p[1] for p in parts])
    assert np.sum(np.prod(hi - lo, axis=1)) == 4.0
    assert 0.0 in lo[:, 0] and 0.0 in lo[:, 1]          # cut at the middle
    again = split_boxes(np.array([[-1.0, -1.0]]), np.array([[1.0, 1.0]]), 8)
    assert all(np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) for a, b in zip(parts, again))
    groups = split_boxes(lo, hi, 3)                      # enough boxes: grouped, not cut
    assert [len(g[0]) for g in groups] == [3, 3, 2]


def test_split_boxes_never_duplicates_an_uncuttable_box():
    # regression: a box one ulp wide was "cut" into a point box and itself, then again,
    # so a chunk's leftover box came back as identical copies (a zero in it reported twice)
    one = np.nextafter(1.0, 2.0)
    parts = split_boxes(np.array([[1.0, 0.0]]), np.array([[one, 0.0]]), 4)
    assert len(parts) == 1
    np.testing.assert_array_equal(parts[0][0], [[1.0, 0.0]])
    np.testing.assert_array_equal(parts[0][1], [[one, 0.0]])
    # only the cuttable box of a mixed batch is cut
    parts = split_boxes(np.array([[1.0, 0.0], [0.0, 0.0]]), np.array([[one, 0.0], [1.0, 2.0]]), 3)
    lo = np.concatenate([p[0] for p in parts])
    hi = np.concatenate([p[1] for p in parts])
    assert len(lo) == 3 and len(np.unique(np.concatenate([lo, hi], axis=1), axis=0)) == 3
    np.testing.assert_array_equal(lo, [[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
    np.testing.assert_array_equal(hi, [[one, 0.0], [1.0, 1.0], [1.0, 2.0]])
    with pytest.raises(ValueError, match="chunk_boxes"):
        run(solve_job(), *DOMAIN, chunk_boxes=0)


def test_budget_stopped_runs_report_unexplored_boxes():
    res = run(solve_job(), *DOMAIN, **SOLVE_KW, max_boxes=5)
    assert res.status is SolveStatus.BUDGET and not res.complete
    assert len(res.unexplored_lo) > 0
    for r in ROOTS:          # nothing lost: each zero is reported or in a box left unexplored
        assert (any(np.all((s.exist_lo <= r) & (r <= s.exist_hi)) for s in res.solutions)
                or np.any(np.all((res.unexplored_lo <= r) & (r <= res.unexplored_hi), axis=1))), r
    pav = run(pave_job(), *PAVE_DOMAIN, **PAVE_KW, max_boxes=100)
    assert not pav.complete and pav.status is SolveStatus.BUDGET and len(pav.unexplored_lo) > 0
    assert sum(pav.volumes().values()) == pytest.approx(25.0, rel=1e-12)
    pav = run(pave_job(), *PAVE_DOMAIN, **PAVE_KW, time_limit=0.0)
    assert not pav.complete and len(pav.unexplored_lo) == 8 and pav.stats.boxes == 0
    assert pav.volumes()["unexplored"] == pytest.approx(25.0)


def test_a_pool_of_workers_keeps_to_the_box_budget():
    # 4 chunks are launched at once (2 workers, 2 slots each): each gets what max_boxes leaves beside
    # the budgets of the chunks in flight (100, 100, 50), not a whole chunk_boxes (400 boxes before)
    pav = run(pave_job(), *PAVE_DOMAIN, **PAVE_KW, max_boxes=250, backend="loky", n_jobs=2)
    assert not pav.complete and pav.stats.boxes == 250
    assert sum(pav.volumes().values()) == pytest.approx(25.0, rel=1e-12)


# ----------------------------------------------------------------------------
class CountingSolveJob(SolveJob):
    calls = 0

    def run_chunk(self, *a, **k):
        type(self).calls += 1
        return super().run_chunk(*a, **k)


def test_checkpoint_restart_skips_finished_chunks(tmp_path, serial):
    ck = str(tmp_path / "ck")
    first = run(solve_job(), *DOMAIN, **SOLVE_KW, checkpoint=ck)
    assert_same_solve(serial["solve"], first)
    files = sorted(f for f in os.listdir(ck) if f.startswith("chunk-"))
    assert len(files) > 8 and "meta.json" in os.listdir(ck)
    job = CountingSolveJob(solve_job().solver)
    CountingSolveJob.calls = 0
    again = run(job, *DOMAIN, **SOLVE_KW, checkpoint=ck)
    assert CountingSolveJob.calls == 0
    assert_same_solve(first, again)


@pytest.mark.parametrize("max_boxes", [130, 250])
def test_run_stopped_by_a_budget_resumes_to_the_uninterrupted_result(tmp_path, serial, max_boxes):
    """A chunk cut short by a budget is not kept: the resumed run follows the chunk tree of an
    uninterrupted run, so its boxes and bisections are counted exactly as there (regression: CI
    stopped a DGP mid-chunk and the resumed run counted 2 boxes more)."""
    ck = str(tmp_path / "ck")
    first = run(pave_job(), *PAVE_DOMAIN, **PAVE_KW, checkpoint=ck, max_boxes=max_boxes)
    assert not first.complete and first.stats.boxes == max_boxes   # the last chunk was cut short
    resumed = run(pave_job(), *PAVE_DOMAIN, **PAVE_KW, checkpoint=ck)
    assert_same_paving(serial["pave"], resumed)
    assert resumed.stats.bisections == serial["pave"].stats.bisections


def test_checkpoint_of_another_problem_or_settings_is_refused(tmp_path):
    ck = str(tmp_path / "ck")
    run(solve_job(), *DOMAIN, **SOLVE_KW, checkpoint=ck, max_boxes=3)
    with pytest.raises(ValueError, match="another problem"):
        run(curve_job(), *DOMAIN, **SOLVE_KW, checkpoint=ck)
    with pytest.raises(ValueError, match="another problem"):
        run(SolveJob(Solver(System([x * (4 * x**2 - 1), y - x**2 - x], [x, y]), eps=1e-6)), *DOMAIN,
            **SOLVE_KW, checkpoint=ck)
    with pytest.raises(ValueError, match="other settings"):
        run(solve_job(), *DOMAIN, chunk_boxes=3, fanout=3, initial_chunks=8, checkpoint=ck)
    with pytest.raises(ValueError, match="other settings"):
        run(solve_job(), [-1, -1], [1, 2], **SOLVE_KW, checkpoint=ck)
    with pytest.raises(ValueError, match="another problem"):
        run(pave_job(), *DOMAIN, **SOLVE_KW, checkpoint=ck)


SOLVE_SCRIPT = """
import sys, sympy as sp
from intervalcdpr.expr import System
from intervalcdpr.parallel import SolveJob, run
from intervalcdpr.solver import Solver
x, y = sp.symbols("x y")
job = SolveJob(Solver(System([x * (4 * x**2 - 1), y - x**2 - x], [x, y])))
res = run(job, [-1.0, -1.0], [1.0, 1.0], chunk_boxes=2, fanout=3, initial_chunks=8, checkpoint=sys.argv[1])
print(job.fingerprint(), res.status.name, len(res.solutions))
"""


def test_checkpoint_written_by_another_process_is_accepted(tmp_path, serial):
    # regression: the fingerprint held repr(contractor), with memory addresses, so a new
    # process refused every checkpoint of a solve
    ck = str(tmp_path / "ck")
    out = subprocess.run([sys.executable, "-c", SOLVE_SCRIPT, ck], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    fp, status, n = out.stdout.split()
    assert fp == solve_job().fingerprint() and status == "COMPLETE" and int(n) == 3
    job = CountingSolveJob(solve_job().solver)
    CountingSolveJob.calls = 0
    res = run(job, *DOMAIN, **SOLVE_KW, checkpoint=ck)
    assert CountingSolveJob.calls == 0
    assert_same_solve(serial["solve"], res)


KILL_SCRIPT = '''
import sys
import numpy as np, sympy as sp
from intervalcdpr.expr import System
from intervalcdpr.parallel import PaveJob, run
from intervalcdpr.paver import ConstraintClassifier, Paver, PavingVerdict
x, y = sp.symbols("x y")

S = System([], [x, y], inequalities=[(x**2 + y**2, 1, 4)])
job = PaveJob(Paver(ConstraintClassifier(S), eps=EPS), fingerprint="annulus 1 <= x^2+y^2 <= 4")
print("started", flush=True)
run(job, [-2.5, -2.5], [2.5, 2.5], chunk_boxes=CHUNK, fanout=4, initial_chunks=8, checkpoint=sys.argv[1])
print("finished", flush=True)
'''
KILL_EPS, KILL_CHUNK = 4e-3, 800      # ~50000 boxes in ~150 chunks: 1-2 s serially, a few s on Dask


@needs_dask
def test_killed_run_resumes_to_the_uninterrupted_result(tmp_path, dask_client):
    ck = tmp_path / "ck"
    script = tmp_path / "pave_run.py"
    script.write_text(textwrap.dedent(KILL_SCRIPT).replace("EPS", repr(KILL_EPS)).replace("CHUNK", str(KILL_CHUNK)))
    proc = subprocess.Popen([sys.executable, str(script), str(ck)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        n_done = 0
        while time.monotonic() < deadline and proc.poll() is None:
            if ck.is_dir():
                n_done = sum(1 for f in os.listdir(ck) if f.startswith("chunk-") and f.endswith(".npz"))
                if n_done >= 12:
                    break
            time.sleep(0.02)
        assert proc.poll() is None, "the run ended before it could be killed: " + proc.stderr.read().decode()
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL
    done_before = sorted(f for f in os.listdir(ck) if f.startswith("chunk-") and f.endswith(".npz"))
    assert len(done_before) >= 12

    # uninterrupted reference (no checkpoint), serially in this process
    ref_progress = []
    ref = run(pave_job(KILL_EPS), *PAVE_DOMAIN, chunk_boxes=KILL_CHUNK, fanout=4, initial_chunks=8,
              progress=ref_progress.append)
    n_chunks = ref_progress[-1].chunks_done
    assert n_chunks > 2 * len(done_before)          # the kill left most of the work undone

    # resume on the Dask cluster from the checkpoint of the killed run
    seen = []
    res = run(pave_job(KILL_EPS), *PAVE_DOMAIN, chunk_boxes=KILL_CHUNK, fanout=4, initial_chunks=8,
              checkpoint=str(ck), backend="dask", client=dask_client, progress=seen.append)
    assert seen[0].chunks_done == len(done_before) + 1          # finished chunks were not redone
    assert seen[-1].chunks_done == n_chunks and len(seen) == n_chunks - seen[0].chunks_done + 1
    assert res.complete
    assert_same_paving(ref, res)                                 # identical arrays and box count
    assert res.stats.boxes == ref.stats.boxes
    assert len([f for f in os.listdir(ck) if f.startswith("chunk-") and f.endswith(".npz")]) == n_chunks


# ----------------------------------------------------------------------------
# checkpoints are data: corrupt or foreign folders are one-line errors, never executed
# ----------------------------------------------------------------------------

class _Payload:
    """Unpickling this runs code (it would create the marker file)."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _finished_checkpoint(tmp_path):
    ck = tmp_path / "ck"
    run(solve_job(), *DOMAIN, **SOLVE_KW, checkpoint=str(ck))
    return ck


def _one_line_error(ck):
    with pytest.raises(InputError) as exc:
        run(solve_job(), *DOMAIN, **SOLVE_KW, checkpoint=str(ck))
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(f"checkpoint {ck}")
    return msg


def test_checkpoint_chunks_are_npz_without_objects(tmp_path):
    ck = _finished_checkpoint(tmp_path)
    chunks = [f for f in os.listdir(ck) if f.startswith("chunk-")]
    assert chunks and all(f.endswith(".npz") for f in chunks)
    for f in chunks:
        with np.load(ck / f, allow_pickle=False) as z:       # would raise on an object array
            assert all(z[k].dtype != object for k in z.files)


def test_checkpoint_that_is_a_file_or_in_a_missing_folder(tmp_path):
    f = tmp_path / "ck"
    f.write_text("not a folder")
    assert "not a directory" in _one_line_error(f)
    assert "does not exist" in _one_line_error(tmp_path / "missing" / "ck")
    assert not (tmp_path / "missing").exists()


@pytest.mark.parametrize("text", ['{"format": "intervalcdpr-checkpoint", "ver', "[1, 2]", "\x00\xff", "[" * 100000])
def test_checkpoint_with_a_broken_meta(tmp_path, text):
    ck = _finished_checkpoint(tmp_path)
    (ck / "meta.json").write_text(text, encoding="latin-1")
    assert "meta.json" in _one_line_error(ck)


def test_checkpoint_of_the_pickle_era_is_refused(tmp_path):
    ck = tmp_path / "ck"
    ck.mkdir()
    (ck / "meta.json").write_text(json.dumps({"fingerprint": "x", "params": {}}))
    assert "this version" in _one_line_error(ck)


@pytest.mark.parametrize("kind", ["garbage", "pickle", "object-array", "wrong-shape", "other-job", "renamed"])
def test_corrupt_chunk_is_a_one_line_error_and_never_runs_code(tmp_path, kind):
    import pickle

    ck = _finished_checkpoint(tmp_path)
    name = sorted(f for f in os.listdir(ck) if f.startswith("chunk-"))[0]
    target = ck / name
    marker = tmp_path / "pwned"
    if kind == "garbage":
        target.write_bytes(b"PK\x03\x04 not really a zip")
    elif kind == "pickle":
        target.write_bytes(pickle.dumps(_Payload(str(marker))))
    elif kind == "object-array":
        np.savez(target, json=np.array([_Payload(str(marker))], dtype=object))
    else:
        with np.load(target, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        info = json.loads(str(arrays["json"]))
        if kind == "wrong-shape":
            arrays["remaining_lo"] = np.zeros((1, 5))
            arrays["child0_lo"] = np.zeros((3, 7))
            info["children"] = [[0]] if not info["children"] else info["children"]
            info["child_rows"] = [3]
        elif kind == "other-job":
            info["fingerprint"] = "0" * 64
        else:
            info["id"] = [99]
        arrays["json"] = np.array(json.dumps(info))
        with open(target, "wb") as fh:
            np.savez(fh, **arrays)
    msg = _one_line_error(ck)
    assert name in msg
    assert not marker.exists()


def test_a_job_class_of_a_script_runs_on_loky(tmp_path):
    """A job whose class lives in a script's ``__main__`` (as in the benchmarks) travels by value."""
    script = tmp_path / "job_script.py"
    script.write_text(textwrap.dedent('''
        import numpy as np, sympy as sp
        from intervalcdpr.expr import System
        from intervalcdpr.parallel import PaveJob, run
        from intervalcdpr.paver import ConstraintClassifier, Paver

        class MyJob(PaveJob):
            pass

        if __name__ == "__main__":
            x, y = sp.symbols("x y")
            S = System([x ** 2 + y ** 2], [x, y])
            job = MyJob(Paver(ConstraintClassifier(S, [0.0], [1.0]), eps=0.1), fingerprint="disk")
            a = run(job, [-2, -2], [2, 2], backend="loky", n_jobs=2, chunk_boxes=50)
            b = run(job, [-2, -2], [2, 2], backend="serial", chunk_boxes=50)
            print(a.stats.boxes == b.stats.boxes and all(np.array_equal(a.arrays()[k], b.arrays()[k]) for k in a.arrays()))
    '''))
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300,
                         env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().splitlines()[-1] == "True"


class _SetRecorder:
    """A DGP progress callback that records the taut-set calls (as the CLI's bar receives them)."""

    def __init__(self):
        self.events: list = []

    def __call__(self, p):
        pass

    def start_set(self, k, n, taut):
        self.events.append(("start", k, tuple(taut)))

    def end_set(self, report):
        self.events.append(("end", tuple(report.taut)))


def test_dgp_sets_side_by_side_are_shown_in_their_order():
    """solve_dgp searches its taut sets side by side on loky; the progress callback still sees them
    one at a time in the sets' order (start k, end k, start k + 1 ...), and the result is the
    serial one."""
    from intervalcdpr.robot import load_robot
    from solvers.dgp import solve_dgp

    sets = [[0, 1], [0], [1, 2], [0, 2], [2]]
    robot = load_robot("berti2012-ex1")
    rec = _SetRecorder()
    par = solve_dgp(robot, taut=sets, backend="loky", n_jobs=2, progress=rec)
    ser = solve_dgp(robot, taut=sets)
    expect = []
    for k, W in enumerate(sets, 1):
        expect += [("start", k, tuple(W)), ("end", tuple(W))]
    assert rec.events == expect

    def strip(d):
        if isinstance(d, dict):
            return {k: strip(v) for k, v in d.items() if not k.startswith("time")}
        return [strip(v) for v in d] if isinstance(d, list) else d

    assert strip(json.loads(json.dumps(par.to_dict(), default=float))) == \
        strip(json.loads(json.dumps(ser.to_dict(), default=float)))


# ----------------------------------------------------------------------------
# work sharing: a chunk hands its frontier back, the driver splits it, the boxes stay the same

def _sorted_rows(lo, hi):
    """The boxes ``(lo, hi)`` as one array of rows, in lexicographic order (a set of boxes)."""
    rows = np.hstack([lo, hi])
    return rows[np.lexsort(rows.T[::-1])] if len(rows) else rows


def _leaves(trees) -> dict:
    """The union of the cover trees' nodes by kind, as sorted rows: per code the contracted boxes
    (and for SPLIT nodes the variable and cut), and the number of EMPTY nodes (their box is NaN).
    OPEN nodes are left out: a chunk's are the frontier it handed back, continued by other chunks."""
    from intervalcdpr.solver import Node

    out = {}
    for code in (c for c in Node if c is not Node.OPEN):
        rows = [np.hstack([t.clo[t.code == code], t.chi[t.code == code],
                           t.var[t.code == code, None], t.cut[t.code == code, None]]) for t in trees]
        rows = np.concatenate(rows) if rows else np.empty((0, 0))
        out[code.name] = len(rows) if code is Node.EMPTY else rows[np.lexsort(rows.T[::-1])]
    return out


def _sol_rows(res):
    return [np.concatenate([s.x, s.exist_lo, s.exist_hi, s.unique_lo, s.unique_hi]) for s in res.solutions]


def _outside(leaves: dict, sols) -> dict:
    """``leaves`` without the nodes whose box lies in the uniqueness box of one of ``sols``, and
    without the counts of EMPTY and OPEN nodes (their boxes are not recorded)."""
    out = {}
    for code, rows in leaves.items():
        if isinstance(rows, int):
            continue
        d = (rows.shape[1] - 2) // 2
        inside = np.zeros(len(rows), dtype=bool)
        for q in sols:
            inside |= np.all((q.unique_lo <= rows[:, :d]) & (rows[:, d:2 * d] <= q.unique_hi), axis=1)
        out[code] = rows[~inside]
    return out


@pytest.mark.parametrize("chunking", [dict(chunk_boxes=1, fanout=2), dict(chunk_boxes=3, fanout=5)])
def test_a_multisecting_search_in_chunks_processes_the_boxes_of_one_piece(chunking):
    """Multisection looks at each box's depth, never at its batch, and a chunk's frontier keeps its
    depths and is split without cutting a box: however small the chunks, the search processes the
    boxes of the unchunked solve, except inside the uniqueness box of a zero that another chunk
    found (one piece drops such a box unprocessed; a chunk that does not know the zero processes
    it, finds the zero again, and the merge keeps one). The solutions are the same."""
    from intervalcdpr.contractors import CtcHC4

    z = sp.Symbol("z")
    S = System([x**2 + y**2 + z**2 - 1, x * y + y * z - sp.Rational(1, 4), x - y * z + sp.Rational(1, 8)], [x, y, z])
    solver = Solver(S, CtcHC4(S, max_passes=1), multisect=256, batch=5, certify_width=0.01, record_tree=True)
    box = ([-1.0] * 3, [1.0] * 3)
    whole = solver.solve(*box)
    parts = run(SolveJob(solver), *box, initial_chunks=1, **chunking)
    assert whole.complete and parts.complete and len(parts.trees) > 10
    # plain bisection processes 1 + 2 b boxes for b bisections; each box cut uncontracted takes one off
    assert 2 * whole.stats.bisections + 1 - whole.stats.boxes > 20
    assert 0 <= parts.stats.boxes - whole.stats.boxes <= 8
    a, b = _outside(_leaves(whole.trees), whole.solutions), _outside(_leaves(parts.trees), whole.solutions)
    assert sum(len(v) for v in a.values()) > 100
    for code in a:
        assert np.array_equal(a[code], b[code], equal_nan=True), code
    assert len(whole.solutions) == len(parts.solutions) == 4
    for u, v in zip(whole.solutions, parts.solutions):     # the same zeros (each in the other's box)
        assert np.all((u.unique_lo <= v.exist_lo) & (v.exist_hi <= u.unique_hi))
        assert u.certified and v.certified


def berti_pair(**kw):
    """Berti's taut set {2, 3} (578 boxes) as a Search of the DGP, with its cover tree."""
    from intervalcdpr.robot import load_robot
    from solvers.dgp import search_subset

    robot = load_robot("berti2012-ex1")
    kw.setdefault("record_tree", True)
    return search_subset(robot, robot.lengths(), (1, 2), tension=robot.cables[0].tension, **kw)


def test_a_dgp_set_in_small_chunks_is_the_set_in_one_chunk():
    """The DGP's search (its contractor, smear, multisection, quadratic Krawczyk) processes the same
    boxes with chunks of 16 boxes (dozens of hand-backs) as in one chunk: the same counts, the same
    tree nodes. The contracted boxes agree to a few dozen ulps, not bit for bit: the midpoint-radius
    products of the quadratic Krawczyk step go through BLAS, whose summation order changes with the
    batch's size (the radius encloses the rounding either way). That is why the chunk tree itself
    never depends on the workers."""
    whole = run_many([berti_pair(chunk_boxes=10**9)[0]])[0]
    search, _ = berti_pair(chunk_boxes=16)
    parts = run_many([search])[0]
    assert whole.complete and parts.complete and len(whole.trees) <= 2 < 20 < len(parts.trees)
    assert (parts.stats.boxes, parts.stats.bisections) == (whole.stats.boxes, whole.stats.bisections)
    a, b = _leaves(whole.trees), _leaves(parts.trees)
    for code in a:
        if isinstance(a[code], int):
            assert a[code] == b[code], code
        else:
            assert a[code].shape == b[code].shape, code
            assert np.allclose(a[code], b[code], rtol=1e-13, atol=1e-300, equal_nan=True), code


@pytest.mark.parametrize("backend", ["loky", pytest.param("dask", marks=needs_dask)])
def test_a_dgp_set_handed_back_in_small_chunks_is_identical_on_every_backend(backend, request):
    """Chunks of 16 boxes, so the frontier is handed back and re-split dozens of times: serial, loky
    and a LocalCluster of 2 processes give the same result bit for bit (equilibria, boxes, trees)."""
    search, finish = berti_pair(chunk_boxes=16)
    e0, u0, ser, _ = finish(run_many([search])[0])
    kw = {"client": request.getfixturevalue("dask_client")} if backend == "dask" else {"n_jobs": 2}
    search, finish = berti_pair(chunk_boxes=16)
    e1, u1, par, _ = finish(run_many([search], backend=backend, **kw)[0])
    assert_same_solve(ser, par)
    assert [q.to_dict() for q in e0] == [q.to_dict() for q in e1] and u0 == u1
    assert len(ser.trees) == len(par.trees) > 20
    for s, t in zip(ser.trees, par.trees):
        for k, v in s.arrays().items():
            assert np.array_equal(v, t.arrays()[k], equal_nan=True), k


def test_an_interrupted_dgp_set_resumes_to_the_uninterrupted_result(tmp_path):
    """A set stopped by a box budget (complete: false, its boxes unexplored) and run again with the
    same checkpoint gives the uninterrupted result, box counts included."""
    kw = dict(chunk_boxes=16, record_tree=False)
    search, _ = berti_pair(**kw)
    whole = run_many([search])[0]
    ck = str(tmp_path / "ck")
    search, _ = berti_pair(**kw, checkpoint=ck, max_boxes=200)
    stopped = run_many([search])[0]
    assert stopped.status is SolveStatus.BUDGET and len(stopped.unexplored_lo) and stopped.stats.boxes == 200
    search, _ = berti_pair(**kw, checkpoint=ck)
    resumed = run_many([search])[0]
    assert_same_solve(whole, resumed)


def wfw_paving_of(**kw):
    from certify.wfw import wfw_paving, wrench_box_vertices
    from intervalcdpr.robot import load_robot

    V = wrench_box_vertices([-5, -5, -1], [5, 5, 1])
    return wfw_paving(load_robot("planar4-crossed"), 1.0, 20.0, V, 0.0, domain=([-2, -2], [2, 2]), eps=0.2, **kw)


@needs_dask
def test_a_wfw_paving_in_small_chunks_is_identical_on_every_backend_and_to_one_piece(dask_client):
    """A WFW paving in chunks of 8 boxes: serial, loky and a 2-process LocalCluster bit for bit,
    and the same boxes (as sets) as the paving in one chunk."""
    ser = wfw_paving_of(chunk_boxes=8)
    for kw in (dict(backend="loky", n_jobs=2), dict(backend="dask", client=dask_client)):
        assert_same_paving(ser, wfw_paving_of(chunk_boxes=8, **kw))
    whole = wfw_paving_of(chunk_boxes=10**9)
    assert whole.stats.boxes == ser.stats.boxes > 100
    for k in ("inner", "outer", "boundary"):
        assert np.array_equal(_sorted_rows(getattr(whole, k + "_lo"), getattr(whole, k + "_hi")),
                              _sorted_rows(getattr(ser, k + "_lo"), getattr(ser, k + "_hi"))), k


def test_a_dgp_set_with_its_cover_tree_resumes_from_a_checkpoint(tmp_path):
    """The cover trees (record_tree, for certificates) go into the checkpoint with their NaN entries
    (OPEN and EMPTY nodes have no box) and come back as they were (regression: the checkpoint reader
    refused every chunk with a cover tree, so `dgp --certificate --checkpoint` could not resume)."""
    search, _ = berti_pair(chunk_boxes=16)
    whole = run_many([search])[0]
    ck = str(tmp_path / "ck")
    search, _ = berti_pair(chunk_boxes=16, checkpoint=ck, max_boxes=200)
    assert run_many([search])[0].status is SolveStatus.BUDGET
    search, _ = berti_pair(chunk_boxes=16, checkpoint=ck)
    resumed = run_many([search])[0]
    assert_same_solve(whole, resumed)
    assert len(whole.trees) == len(resumed.trees)
    for s, t in zip(whole.trees, resumed.trees):
        for k, v in s.arrays().items():
            assert np.array_equal(v, t.arrays()[k], equal_nan=True) and v.dtype == t.arrays()[k].dtype, k
