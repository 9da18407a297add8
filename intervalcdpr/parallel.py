"""Running a solve or a paving in independent chunks: serially, on joblib (loky) or on Dask.

The domain is cut into chunks; a chunk (one task) is processed by the ordinary
single-process loop for at most ``chunk_boxes`` boxes, a budget in boxes, never
in seconds; it returns what it proved and hands back its frontier (the boxes it
left, with their depths), which the driver splits into ``fanout`` new chunks,
and so on. That is how a search that starts as one or two chunks feeds every
worker: a long chunk does not hold a worker to its end, its frontier goes back
to the pool every ``chunk_boxes`` boxes. A chunk is named by its path in this
tree (``(0,)``, ``(0, 2)``, ...), its output depends only on its boxes, and the
final merge takes the outputs in the order of the names. So the result does not
depend on the backend, the number of workers or the order in which chunks
finished: serial, joblib and Dask runs are identical, bit for bit.

The tree's shape does not change which boxes are processed either: a frontier is
split by rows, never by cutting a box, its boxes keep their depths, and the
solver decides each box by itself (its multisection looks at a box's depth, not
at its batch). Two things still see more than one box: the solver drops a box
lying in the uniqueness box of a zero found earlier (a chunk knows only its own
zeros, so a few boxes around a zero found in another chunk are processed, the
zero found again and merged once), and the midpoint-radius matrix products of the
quadratic Krawczyk step go through BLAS, whose summation order changes with the
batch's size (the radius encloses the rounding either way: boxes a few ulps apart,
both sound). So other ``chunk_boxes`` may move boxes by a few ulps and the box
count by a few boxes near zeros; the workers never change anything.
Several independent searches (the taut sets of a DGP) share one pool with
:func:`run_many`: each keeps its own chunk tree, so each result is the one it
gets alone, while a free worker takes the next chunk of the first search that
has one.

With a ``checkpoint`` directory, each finished chunk is written there
(temporary file, then rename) together with the chunks it spawned; a run
started again with the same checkpoint skips every finished chunk, so an
interrupted run (Ctrl-C, SIGKILL) loses at most the chunks in flight and
the chunks a budget stopped early. A resumed run therefore gives the result of
an uninterrupted run, box counts included.
"""
from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import os
import pickle
import re
import sys
import time
import zipfile
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Protocol

import numpy as np

from .allocator import keep_freed_memory
from .atomic import atomic_path, atomic_write_text
from .blas import single_threaded_environment
from .errors import InputError
from .expr import System
from .paver import Paver, Paving, PavingStats
from .search import SolveStatus, drain
from .solver import CoverTree, Solution, Solver, Stats, merge_solution


class Job(Protocol):
    """What :func:`run` needs from a solver or paver job (see :class:`SolveJob`, :class:`PaveJob`)."""

    def run_chunk(self, lo: np.ndarray, hi: np.ndarray, w0: np.ndarray, max_boxes: int,
                  domain: tuple[np.ndarray, np.ndarray] | None = None,
                  time_limit: float | None = None,
                  on_batch: Callable[[int, float, int], None] | None = None,
                  depth: np.ndarray | None = None) -> "ChunkOutput":
        """Process one chunk, its boxes at the depths ``depth`` (k,) they have in the search;
        ``on_batch(boxes, volume_done, open_boxes)``, if given, after each batch (serial runs)."""

    def merge(self, outputs: list["ChunkOutput"], unexplored_lo: np.ndarray, unexplored_hi: np.ndarray,
              budget_stopped: bool) -> Any: ...

    def fingerprint(self) -> str: ...

    def encode_partial(self, partial: Any) -> tuple[dict[str, np.ndarray], dict]:
        """A chunk's ``partial`` as float arrays and JSON data (for checkpoints: no pickle)."""

    def decode_partial(self, arrays: dict[str, np.ndarray], info: dict) -> Any:
        """The inverse of :meth:`encode_partial` (raises ValueError/KeyError on malformed data)."""


def _rows(arrays: dict, key: str, d: int) -> np.ndarray:
    """A checkpoint's array of boxes or points: (n, d), numbers (no NaN)."""
    a = arrays[key]
    if a.ndim != 2 or a.shape[1] != d:
        raise ValueError(f"array {key!r} has shape {a.shape}, expected (n, {d})")
    if np.isnan(a).any():
        raise ValueError(f"array {key!r} is not an array of numbers")
    return a


@dataclass
class ChunkOutput:
    """What one chunk proved (``partial``, job-specific) and the boxes it left."""

    partial: Any
    remaining_lo: np.ndarray
    remaining_hi: np.ndarray
    boxes: int
    volume_done: float     #: volume (in the w0 scale) of the chunk's boxes that it finished
    remaining_depth: np.ndarray | None = None     #: (k,) the remaining boxes' depths (None: 0)

    def frontier_depth(self) -> np.ndarray:
        """The remaining boxes' depths in the search, as integers."""
        if self.remaining_depth is None:
            return np.zeros(len(self.remaining_lo), dtype=np.int64)
        return np.asarray(self.remaining_depth, dtype=np.int64).reshape(len(self.remaining_lo))


@dataclass
class RunProgress:
    chunks_done: int
    chunks_pending: int
    boxes: int
    volume_decided: float
    rate: float
    elapsed: float
    open_boxes: int = 0     #: boxes waiting to be processed (in the running chunk and the pending ones)


def split_boxes(lo: np.ndarray, hi: np.ndarray, parts: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Cut a batch of boxes into at most ``parts`` groups (consecutive rows, deterministic).

    A single box is bisected along its widest coordinates until there are
    enough boxes. A box whose widest coordinate cannot be cut strictly inside
    (an ulp wide, or unbounded) is kept whole, so no box is ever duplicated.
    """
    lo, hi = np.atleast_2d(lo), np.atleast_2d(hi)
    while len(lo) < parts:
        w = hi - lo
        j = np.argmax(w, axis=1)
        rows = np.arange(len(lo))
        a, b = lo[rows, j], hi[rows, j]
        with np.errstate(invalid="ignore", over="ignore"):
            cut = a + 0.5 * w[rows, j]
        ok = (a < cut) & (cut < b)
        if not ok.any():
            break
        reps = np.where(ok, 2, 1)
        idx = np.repeat(rows, reps)
        left = (np.cumsum(reps) - reps)[ok]          # position of each split box's left half
        nlo, nhi = lo[idx].copy(), hi[idx].copy()
        nhi[left, j[ok]] = cut[ok]
        nlo[left + 1, j[ok]] = cut[ok]
        lo, hi = nlo, nhi
    groups = np.array_split(np.arange(len(lo)), parts)
    return [(lo[g], hi[g]) for g in groups if len(g)]


def split_rows(lo: np.ndarray, hi: np.ndarray, depth: np.ndarray,
               parts: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Cut a chunk's frontier (boxes and their depths) into at most ``parts`` groups of consecutive
    rows, deterministic. Unlike :func:`split_boxes`, no box is cut: the boxes are the ones the search
    would process next in one piece, so the chunks together process exactly those."""
    if len(lo) == 0:
        return []
    groups = np.array_split(np.arange(len(lo)), min(parts, len(lo)))
    return [(lo[g], hi[g], depth[g]) for g in groups if len(g)]


def _vol(lo, hi, w0):
    if len(lo) == 0:
        return 0.0
    return float(np.sum(np.prod((hi - lo) / w0, axis=1)))


def _chunk_name(cid: tuple) -> str:
    return "chunk-" + "-".join(str(c) for c in cid) + ".npz"


def _execute(job: Job, lo, hi, depth, w0, max_boxes, domain=None, time_limit=None, on_batch=None) -> ChunkOutput:
    return job.run_chunk(lo, hi, w0, max_boxes, domain, time_limit, on_batch, depth)


def _execute_in_worker(job, lo, hi, depth, w0, max_boxes, domain=None, time_limit=None) -> ChunkOutput:
    """:func:`_execute` in a worker process: the process prepared once, the job taken from the
    process's cache when it was shared (:class:`Shared`)."""
    _prepare_worker_process()
    return _execute(job.get() if isinstance(job, Shared) else job, lo, hi, depth, w0, max_boxes, domain,
                    time_limit)


def _prepare_worker_process() -> None:
    """Once per worker process, before its first chunk: freed memory kept on the heap
    (:func:`intervalcdpr.allocator.keep_freed_memory`; Dask's nanny starts its workers with
    ``MALLOC_TRIM_THRESHOLD_=65536``, which maps and unmaps every temporary above 128 KiB)."""
    keep_freed_memory()


class Shared:
    """An object pickled once where it is made and unpickled once per worker process.

    loky pickles the arguments of every task: a job passed as it is would be pickled for every chunk
    and unpickled by the worker every time (a DGP solver with its tapes, Carricato's all-taut set:
    215 kB, about 10 ms to pickle and up to 18 ms to unpickle; a chunk of the paving of
    ``benchmarks/bench_parallel.py`` takes about 70 ms). The bytes still travel with each task, but a
    worker that has seen them keeps the object, keyed by their SHA-256, for the next chunks.

    The payload is only ever made by ``__init__`` in the process that runs the search and carried to
    its own workers by the executor (which pickles every task anyway); it is never read from a file
    or from anything a user hands us, unlike checkpoints (data only, below).
    """

    #: objects a worker process keeps (the newest): enough for the searches of :func:`run_many`
    #: side by side (a 4-cable robot's DGP: 10 taut sets searched)
    _CACHE_SIZE = 16

    def __init__(self, obj: Any):
        # cloudpickle, as loky itself: a job whose class lives in a script's __main__ travels by value
        try:
            import cloudpickle                              # joblib >= 1.5 depends on it
        except ImportError:                                 # older joblib vendored it
            from joblib.externals import cloudpickle

        self._payload = cloudpickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
        self._digest = hashlib.sha256(self._payload).hexdigest()
        self._obj = obj

    def __getstate__(self):
        return {"digest": self._digest, "payload": self._payload}

    def __setstate__(self, state):
        self._digest, self._payload = state["digest"], state["payload"]
        self._obj = _WORKER_OBJECTS.get(self._digest)

    def get(self) -> Any:
        """The object (unpickled at the first call in this process, then from the process's cache)."""
        if self._obj is None:
            self._obj = pickle.loads(self._payload)
            _WORKER_OBJECTS[self._digest] = self._obj
            while len(_WORKER_OBJECTS) > self._CACHE_SIZE:
                _WORKER_OBJECTS.pop(next(iter(_WORKER_OBJECTS)))
        return self._obj


#: the objects of :class:`Shared` a worker process has unpickled, oldest first (a process cache)
_WORKER_OBJECTS: dict[str, Any] = {}


#: what a checkpoint folder's meta.json says it is (a folder of another version is refused)
CHECKPOINT_FORMAT = "intervalcdpr-checkpoint"
CHECKPOINT_VERSION = 3       #: 3: the frontier's depths (children and remaining boxes)
_CHUNK_RE = re.compile(r"^chunk-(\d+(?:-\d+)*)\.npz$")
_MAX_META = 1 << 20          #: bytes of a meta.json or a chunk's JSON part read at most


class _Checkpoint:
    """A folder of finished chunks: ``meta.json`` (format, version, the job's fingerprint and the run's
    parameters) and one ``chunk-ID.npz`` per chunk, data only — float arrays and a JSON text, read
    with ``allow_pickle=False``, so that a folder someone hands us cannot run code. Anything that is
    not what this version writes is an :class:`~intervalcdpr.errors.InputError` (one line) naming
    the file, before any computation."""

    def __init__(self, path: str, job: Job, params: dict):
        self.path, self.job = path, job
        self.fingerprint = job.fingerprint()
        if os.path.exists(path) and not os.path.isdir(path):
            raise InputError(f"checkpoint {path}: exists and is not a directory")
        parent = os.path.dirname(os.path.abspath(path))
        if not os.path.isdir(parent):
            raise InputError(f"checkpoint {path}: the folder {parent} does not exist")
        meta = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "fingerprint": self.fingerprint,
                "params": params}
        mpath = os.path.join(path, "meta.json")
        if os.path.exists(mpath):
            old = self._read_json_file(mpath)
            if old.get("format") != CHECKPOINT_FORMAT or old.get("version") != CHECKPOINT_VERSION:
                raise InputError(f"checkpoint {path}: meta.json is not a checkpoint of this version "
                                 f"({CHECKPOINT_FORMAT} {CHECKPOINT_VERSION}); use a new directory or delete it")
            if old.get("fingerprint") != meta["fingerprint"] or old.get("params") != params:
                raise InputError(f"checkpoint {path}: it belongs to another problem or other settings; "
                                 "use a new directory or delete it")
        else:
            try:
                os.makedirs(path, exist_ok=True)
            except OSError as exc:
                raise InputError(f"checkpoint {path}: cannot create it ({exc.strerror or type(exc).__name__})") from None
            atomic_write_text(mpath, json.dumps(meta, indent=2))

    def _read_json_file(self, fpath: str) -> dict:
        try:
            with open(fpath, "rb") as fh:
                raw = fh.read(_MAX_META + 1)
            if len(raw) > _MAX_META:
                raise ValueError("too large")
            data = json.loads(raw.decode("utf-8"))
        except (OSError, ValueError, RecursionError) as exc:
            raise InputError(f"checkpoint {self.path}: {os.path.basename(fpath)} is unreadable or not JSON "
                             f"({type(exc).__name__}); use a new directory or delete it") from None
        if not isinstance(data, dict):
            raise InputError(f"checkpoint {self.path}: {os.path.basename(fpath)} is not a JSON object")
        return data

    def load(self) -> dict:
        done = {}
        for name in sorted(os.listdir(self.path)):
            m = _CHUNK_RE.match(name)
            if m is None:
                continue
            cid = tuple(int(c) for c in m.group(1).split("-"))
            try:
                done[cid] = self._read_chunk(os.path.join(self.path, name), cid)
            except (OSError, ValueError, KeyError, TypeError, RecursionError, zipfile.BadZipFile) as exc:
                raise InputError(f"checkpoint {self.path}: {name} is corrupt or not written by this version "
                                 f"({type(exc).__name__}: {str(exc).splitlines()[0][:120] if str(exc) else ''}); "
                                 "delete it or use a new directory") from None
        return done

    def _read_chunk(self, fpath: str, cid: tuple) -> dict:
        with np.load(fpath, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        info = json.loads(str(arrays.pop("json")))
        if not isinstance(info, dict) or info.get("fingerprint") != self.fingerprint:
            raise ValueError("another job's chunk")
        if tuple(info["id"]) != cid:
            raise ValueError("its name and its id differ")
        # the job's own arrays (p_...) may hold NaN where it records "no box" (the cover trees' OPEN
        # and EMPTY nodes): its decode_partial checks them; the frontier is boxes of numbers
        for k, a in arrays.items():
            if a.dtype != np.float64 or (not k.startswith("p_") and np.isnan(a).any()):
                raise ValueError(f"array {k!r} is not an array of numbers")
        d = arrays["remaining_lo"].shape[1] if arrays["remaining_lo"].ndim == 2 else -1
        children = []
        for k, (child, n) in enumerate(zip(info["children"], info["child_rows"])):
            clo, chi = arrays[f"child{k}_lo"], arrays[f"child{k}_hi"]
            if clo.shape != (int(n), d) or chi.shape != clo.shape or np.any(clo > chi):
                raise ValueError(f"child {k} has the wrong shape")
            children.append((tuple(int(c) for c in child), clo, chi, _depths(arrays[f"child{k}_depth"], int(n))))
        partial = self.job.decode_partial({k[2:]: v for k, v in arrays.items() if k.startswith("p_")},
                                          info["partial"])
        out = ChunkOutput(partial, arrays["remaining_lo"], arrays["remaining_hi"], int(info["boxes"]),
                          float(info["volume_done"]),
                          _depths(arrays["remaining_depth"], len(arrays["remaining_lo"])))
        return {"id": list(cid), "output": out, "children": children}

    def save(self, cid: tuple, out: ChunkOutput, children: list) -> None:
        parrays, pinfo = self.job.encode_partial(out.partial)
        arrays = {f"p_{k}": np.asarray(v, dtype=np.float64) for k, v in parrays.items()}
        arrays["remaining_lo"] = np.asarray(out.remaining_lo, np.float64)
        arrays["remaining_hi"] = np.asarray(out.remaining_hi, np.float64)
        arrays["remaining_depth"] = out.frontier_depth().astype(np.float64)
        for k, (_, clo, chi, cdepth) in enumerate(children):
            arrays[f"child{k}_lo"], arrays[f"child{k}_hi"] = np.asarray(clo, np.float64), np.asarray(chi, np.float64)
            arrays[f"child{k}_depth"] = np.asarray(cdepth, np.float64)   # float arrays only (read back checked)
        info = {"id": list(cid), "fingerprint": self.fingerprint, "boxes": int(out.boxes),
                "volume_done": float(out.volume_done), "children": [list(c[0]) for c in children],
                "child_rows": [len(c[1]) for c in children], "partial": pinfo}
        arrays["json"] = np.array(json.dumps(info))
        # the temporary name does not match "chunk-*.npz", so a reader never loads a partial chunk
        with atomic_path(os.path.join(self.path, _chunk_name(cid)), ".tmp") as tmp, open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
            fh.flush()
            os.fsync(fh.fileno())


def _depths(a: np.ndarray, n: int) -> np.ndarray:
    """A checkpoint's depth array (stored as floats) as integers, checked: n non-negative whole numbers."""
    if a.shape != (n,) or np.any(a < 0) or np.any(a != np.floor(a)) or np.any(a > 1e6):
        raise ValueError("a depth array is not n whole numbers >= 0")
    return a.astype(np.int64)


# --------------------------------------------------------------------------
# executors: one way to get a loky or Dask pool
# --------------------------------------------------------------------------

class Executor(Protocol):
    """A pool of worker processes, from :func:`executor`. Its futures have ``result()``,
    ``cancel()`` and ``done()``."""

    backend: str

    @property
    def workers(self) -> int:
        """How many tasks run at once (loky: ``n_jobs``; Dask: the cluster's threads now)."""

    def share(self, obj: Any) -> Any:
        """``obj`` as an argument for many tasks (loky: a :class:`Shared`, unpickled once per worker;
        Dask: scattered once to every worker)."""

    def submit(self, fn: Callable, *args: Any, key: str | None = None) -> Any:
        """Run ``fn(*args)`` on a worker; ``key`` names the task on Dask (loky ignores it)."""

    def wait_any(self, futures: list) -> set:
        """Block until at least one of ``futures`` is finished; the finished ones."""

    def abort(self, futures: list) -> None:
        """Cancel ``futures`` and stop the work now (loky kills its worker processes)."""


class LokyExecutor:
    """joblib's reusable loky process pool with ``n_jobs`` workers (see :func:`executor`)."""

    backend = "loky"

    def __init__(self, n_jobs: int):
        from joblib.externals.loky import get_reusable_executor

        # the workers start with one BLAS thread (intervalcdpr.blas)
        self._get = functools.partial(get_reusable_executor, env=single_threaded_environment())
        self.n_jobs = int(n_jobs)
        self._pool = self._get(max_workers=self.n_jobs)

    @property
    def workers(self) -> int:
        return self.n_jobs

    def share(self, obj: Any) -> Any:
        return Shared(obj)

    def submit(self, fn: Callable, *args: Any, key: str | None = None) -> Any:
        try:
            return self._pool.submit(fn, *args)
        except RuntimeError:
            # the pool broke (a worker was killed) or was shut down: a fresh one takes the task
            self._pool = self._get(max_workers=self.n_jobs)
            return self._pool.submit(fn, *args)

    def wait_any(self, futures: list) -> set:
        return wait(futures, return_when=FIRST_COMPLETED).done

    def abort(self, futures: list) -> None:
        for fut in futures:
            fut.cancel()
        self._pool.shutdown(wait=True, kill_workers=True)


class DaskExecutor:
    """A ``distributed`` cluster: the given ``client``, or one connected to ``scheduler`` for the
    duration of the :func:`executor` block (see there)."""

    backend = "dask"

    def __init__(self, client):
        self.client = client

    @property
    def workers(self) -> int:
        return sum(self.client.nthreads().values())

    def share(self, obj: Any) -> Any:
        # hash=False: a key of its own for this run. With the default content-hashed key, a
        # second run of an equal job could reuse the key of the previous run's copy while the
        # scheduler was still releasing it ("lost dependencies", chunks cancelled).
        return self.client.scatter(obj, broadcast=True, hash=False)

    def submit(self, fn: Callable, *args: Any, key: str | None = None) -> Any:
        if key is None:
            return self.client.submit(fn, *args, pure=False)
        return self.client.submit(fn, *args, pure=False, key=key)

    def wait_any(self, futures: list) -> set:
        from distributed import wait as dask_wait

        return dask_wait(futures, return_when="FIRST_COMPLETED").done

    def abort(self, futures: list) -> None:
        self.client.cancel(futures)


_ADDRESS = re.compile(r"^(?:(?:tcp|tls|ws|wss|ucx)://)?(?:[A-Za-z0-9](?:[A-Za-z0-9.-]*[A-Za-z0-9])?|\[[0-9A-Fa-f:.]+\])"
                      r":\d{1,5}$|^inproc://\S+$")


def check_scheduler_address(address: str) -> None:
    """A Dask scheduler address (``tcp://host:port``, ``host:port``, ``tls://...``, ``inproc://...``),
    checked by its form only; an :class:`~intervalcdpr.errors.InputError` names it otherwise."""
    if not isinstance(address, str) or not _ADDRESS.match(address.strip()):
        raise InputError(f"scheduler: {address!r} is not a scheduler address (e.g. tcp://10.0.0.1:8786)")
    port = address.strip().rsplit(":", 1)[-1]
    if port.isdigit() and not 0 < int(port) < 65536:
        raise InputError(f"scheduler: {address!r}: port {port} is out of range")


def connect(scheduler: str, timeout: float | None = None):
    """A ``distributed.Client`` of the scheduler at ``scheduler``, or an
    :class:`~intervalcdpr.errors.InputError` (one line) if the address is malformed or nothing
    answers within ``timeout`` seconds (default: dask's ``distributed.comm.timeouts.connect``)."""
    from distributed import Client

    check_scheduler_address(scheduler)
    try:
        return Client(scheduler) if timeout is None else Client(scheduler, timeout=f"{timeout}s")
    except (OSError, TimeoutError) as exc:
        first = str(exc).splitlines()[0][:160] if str(exc) else type(exc).__name__
        raise InputError(f"scheduler {scheduler}: cannot connect ({first})") from None


@contextlib.contextmanager
def executor(backend: str, n_jobs: int = 2, scheduler: str | None = None, client=None) -> Iterator[Executor]:
    """A pool of workers for ``backend`` (``"loky"`` or ``"dask"``) for the duration of the block.

    * ``"loky"``: joblib's reusable process pool with ``n_jobs`` workers (the pool outlives the
      block, so a second run starts at once); a pool broken by a killed worker is replaced by a
      fresh one at the next ``submit``.
    * ``"dask"``: the ``distributed.Client`` ``client``, or a client connected to the scheduler
      address ``scheduler`` and closed when the block ends; ``n_jobs`` is not used.

    Raises :class:`~intervalcdpr.errors.InputError` for another backend, or for ``"dask"``
    without a client or a scheduler address. The pool does not cancel anything by itself on
    leaving the block: the caller cancels its futures (or calls ``abort``).
    """
    if backend == "loky":
        yield LokyExecutor(n_jobs)
    elif backend == "dask":
        own_client = None
        if client is None:
            if scheduler is None:
                raise InputError("backend 'dask' needs a scheduler address or a Client")
            client = own_client = connect(scheduler)
        try:
            yield DaskExecutor(client)
        finally:
            if own_client is not None:
                own_client.close()
    else:
        raise InputError(f"unknown backend {backend!r} (loky, dask)")


@dataclass
class Search:
    """One search for :func:`run_many`: ``job`` over the box ``lo, hi``, with its own chunk tree
    (``chunk_boxes``, ``fanout``, ``initial_chunks``), budgets, checkpoint and progress callback
    (the parameters of :func:`run`). ``on_result``, if given, is called in the calling process as
    ``on_result(result, seconds)`` with the search's merged result and the seconds since its first
    chunk was launched, as soon as its last chunk is in (while the other searches run on)."""

    job: Job
    lo: Any
    hi: Any
    chunk_boxes: int = 4000
    fanout: int = 4
    initial_chunks: int = 8
    max_boxes: int | None = None
    time_limit: float | None = None
    checkpoint: str | None = None
    progress: Callable[[RunProgress], None] | None = None
    on_result: Callable[[Any, float], None] | None = None


class _ChunkTree:
    """The chunk tree of one :class:`Search` during a run: the finished chunks (``done``, by name),
    the pending ones, the box and volume counts, the budgets and the checkpoint. A chunk's children
    are a function of its output only, so the tree is the same whatever the order in which chunks
    finish (and the order of the final merge is that of the names)."""

    def __init__(self, search: Search):
        for name in ("chunk_boxes", "fanout", "initial_chunks"):
            if int(getattr(search, name)) < 1:
                raise ValueError(f"{name} must be at least 1, got {getattr(search, name)}")
        self.search, self.job = search, search.job
        lo = np.asarray(search.lo, dtype=np.float64).reshape(-1)
        hi = np.asarray(search.hi, dtype=np.float64).reshape(-1)
        self.d = len(lo)
        self.w0 = np.where(hi - lo > 0, hi - lo, 1.0)
        self.domain = (lo[None].copy(), hi[None].copy())
        params = {"chunk_boxes": search.chunk_boxes, "fanout": search.fanout,
                  "initial_chunks": search.initial_chunks, "lo": lo.tolist(), "hi": hi.tolist()}
        self.ck = _Checkpoint(search.checkpoint, self.job, params) if search.checkpoint else None
        self.done: dict[tuple, dict] = self.ck.load() if self.ck else {}
        self.pending: dict[tuple, tuple] = {
            (k,): (clo, chi, np.zeros(len(clo), dtype=np.int64))
            for k, (clo, chi) in enumerate(split_boxes(lo[None], hi[None], search.initial_chunks))}
        changed = True          # replay the finished part of the tree
        while changed:
            changed = False
            for cid in list(self.pending):
                if cid in self.done:
                    del self.pending[cid]
                    for child_id, clo, chi, cdepth in self.done[cid]["children"]:
                        self.pending[tuple(child_id)] = (clo, chi, cdepth)
                    changed = True
        self.vol0 = _vol(lo[None], hi[None], self.w0)
        self.boxes = sum(r["output"].boxes for r in self.done.values())
        self.vdone = sum(r["output"].volume_done for r in self.done.values())
        self.t0: float | None = None        #: when its first chunk was launched (its time budget starts)
        self.in_flight = 0
        #: the box budgets of the chunks in flight, by name: a new chunk gets only what the search's
        #: ``max_boxes`` leaves beside them, so a pool of workers does not overshoot it
        self.reserved: dict[tuple, int] = {}
        self.closed = False                 #: no chunk will be launched any more

    def elapsed(self) -> float:
        return 0.0 if self.t0 is None else time.perf_counter() - self.t0

    def over_budget(self) -> bool:
        s = self.search
        return ((s.max_boxes is not None and self.boxes + sum(self.reserved.values()) >= s.max_boxes) or
                (s.time_limit is not None and self.elapsed() >= s.time_limit))

    def next_chunk(self):
        """The next chunk to launch ``(cid, lo, hi, depth, max_boxes, time_left)``, or None (none
        pending, or a budget is spent)."""
        if self.closed or not self.pending or self.over_budget():
            return None
        if self.t0 is None:
            self.t0 = time.perf_counter()
        cid = min(self.pending)
        clo, chi, cdepth = self.pending.pop(cid)
        s = self.search
        left_boxes = None if s.max_boxes is None else s.max_boxes - self.boxes - sum(self.reserved.values())
        budget = s.chunk_boxes if left_boxes is None else max(1, min(s.chunk_boxes, left_boxes))
        # a chunk stops by itself when the search's time is up (its leftover boxes are unexplored)
        left = None if s.time_limit is None else max(0.01, s.time_limit - self.elapsed())
        self.in_flight += 1
        self.reserved[cid] = budget
        return cid, clo, chi, cdepth, budget, left

    def finish(self, cid: tuple, out: ChunkOutput) -> None:
        self.in_flight -= 1
        self.reserved.pop(cid, None)
        children = [(cid + (k,), clo, chi, cdepth) for k, (clo, chi, cdepth) in
                    enumerate(split_rows(out.remaining_lo, out.remaining_hi, out.frontier_depth(), self.search.fanout))]
        # A chunk stopped by the run's budget (time, or a box budget below chunk_boxes) is used in
        # this run's result but not kept: its leftover differs from the leftover of the full chunk,
        # so a resumed run reruns it and follows the same chunk tree as an uninterrupted run.
        cut_short = len(out.remaining_lo) > 0 and out.boxes < self.search.chunk_boxes
        if self.ck and not cut_short:
            self.ck.save(cid, out, children)
        self.done[cid] = {"id": list(cid), "output": out, "children": children}
        for child_id, clo, chi, cdepth in children:
            self.pending[child_id] = (clo, chi, cdepth)
        self.boxes += out.boxes
        self.vdone += out.volume_done
        self.report()

    def requeue(self, cid: tuple, clo, chi, cdepth) -> None:
        """A launched chunk that will not finish (cancelled): pending again, unexplored."""
        self.in_flight -= 1
        self.reserved.pop(cid, None)
        self.pending[cid] = (clo, chi, cdepth)

    def waiting(self) -> int:
        return sum(len(c[0]) for c in self.pending.values())

    def report(self, chunk_boxes_done: int = 0, chunk_volume_done: float = 0.0, queue: int = 0) -> None:
        """The progress callback's :class:`RunProgress` (a serial run also reports inside its chunks)."""
        if self.search.progress is None:
            return
        el = self.elapsed()
        b = self.boxes + chunk_boxes_done
        v = self.vdone + chunk_volume_done
        self.search.progress(RunProgress(len(self.done), len(self.pending) + self.in_flight, b,
                                         min(1.0, v / self.vol0) if self.vol0 else 1.0,
                                         b / el if el > 0 else 0.0, el, queue + self.waiting()))

    def ready(self) -> bool:
        """Nothing in flight and nothing more to launch: the search is over (complete or stopped)."""
        return not self.closed and self.in_flight == 0 and (not self.pending or self.over_budget())

    def result(self) -> Any:
        """Close the tree and merge its finished chunks in the order of their names; the pending
        chunks' boxes are unexplored (the run is then not complete)."""
        self.closed = True
        outputs = [self.done[cid]["output"] for cid in sorted(self.done)]
        parts = [p for _, p in sorted(self.pending.items())]
        ulo = np.concatenate([p[0] for p in parts]) if parts else np.empty((0, self.d))
        uhi = np.concatenate([p[1] for p in parts]) if parts else np.empty((0, self.d))
        return self.job.merge(outputs, ulo, uhi, bool(parts))


def run_many(searches: list[Search], *, backend: str = "serial", n_jobs: int = 2, scheduler: str | None = None,
             client=None) -> list:
    """Run several independent searches on one pool of workers; their results, in their order.

    Each search keeps its own chunk tree, budgets and checkpoint, so its result is the one
    :func:`run` gives for it alone, on any backend. What changes is the schedule: with ``"loky"``
    or ``"dask"`` the chunks of all searches share the workers, and a free worker takes the
    pending chunk of the *first* search (in the list's order: put the longest expected first) that
    has one, so the searches overlap and a search's long chunk runs beside the other searches'
    chunks instead of leaving the other workers idle. ``"serial"`` runs the searches one after
    the other. Every checkpoint is checked before any computation.
    """
    if backend not in ("serial", "loky", "dask"):
        raise InputError(f"unknown backend {backend!r} (serial, loky, dask)")
    trees = [_ChunkTree(s) for s in searches]
    results: list = [None] * len(trees)

    def close_ready() -> None:
        for i, t in enumerate(trees):
            if t.ready():
                results[i] = t.result()
                if t.search.on_result is not None:
                    t.search.on_result(results[i], t.elapsed())

    if backend == "serial":
        for t in trees:
            while (c := t.next_chunk()) is not None:
                cid, clo, chi, cdepth, budget, left = c
                t.finish(cid, _execute(t.job, clo, chi, cdepth, t.w0, budget, t.domain, left, t.report))
            close_ready()
        return results
    with executor(backend, n_jobs, scheduler, client) as pool:
        shared: dict[int, Any] = {}         # the jobs as task arguments, shared when first needed
        in_flight: dict = {}
        slots = max(1, pool.workers) * 2
        try:
            close_ready()                   # searches a checkpoint had finished
            while True:
                while len(in_flight) < slots:
                    c = next(((i, c) for i, t in enumerate(trees) if (c := t.next_chunk()) is not None), None)
                    if c is None:
                        break
                    i, (cid, clo, chi, cdepth, budget, left) = c
                    if i not in shared:
                        shared[i] = pool.share(trees[i].job)
                    fut = pool.submit(_execute_in_worker, shared[i], clo, chi, cdepth, trees[i].w0, budget,
                                      trees[i].domain, left)
                    in_flight[fut] = (i, cid, clo, chi, cdepth)
                if not in_flight:
                    break
                for fut in sorted(pool.wait_any(list(in_flight)), key=lambda f: in_flight[f][:2]):
                    i, cid = in_flight.pop(fut)[:2]
                    trees[i].finish(cid, fut.result())
                close_ready()
        finally:
            for fut, (i, cid, clo, chi, cdepth) in in_flight.items():
                trees[i].requeue(cid, clo, chi, cdepth)
                fut.cancel()
    close_ready()
    return results


def run(job: Job, lo, hi, *, backend: str = "serial", n_jobs: int = 2, scheduler: str | None = None,
        client=None, chunk_boxes: int = 4000, fanout: int = 4, initial_chunks: int = 8,
        max_boxes: int | None = None, time_limit: float | None = None, checkpoint: str | None = None,
        progress: Callable[[RunProgress], None] | None = None):
    """Run ``job`` over the box ``lo, hi`` in chunks and return ``job.merge(...)``.

    ``backend``: ``"serial"``, ``"loky"`` (joblib's process pool, ``n_jobs``
    workers) or ``"dask"`` (a ``distributed`` cluster: ``client`` or a
    ``scheduler`` address). The result is the same for every backend and
    worker count; ``chunk_boxes``, ``fanout`` and ``initial_chunks`` shape the
    chunk tree and so may change which undecided boxes are reported.
    ``max_boxes`` and ``time_limit`` stop launching new chunks; the boxes of
    chunks not run are reported unexplored (and the run is not complete).
    Several searches on one pool: :func:`run_many`.
    """
    search = Search(job, lo, hi, chunk_boxes, fanout, initial_chunks, max_boxes, time_limit, checkpoint, progress)
    return run_many([search], backend=backend, n_jobs=n_jobs, scheduler=scheduler, client=client)[0]


def fingerprint_of(*parts: Any) -> str:
    """A stable hash of problem data (reprs of sympy expressions, arrays as lists, numbers)."""
    h = hashlib.sha256()
    for p in parts:
        if isinstance(p, np.ndarray):
            p = p.tolist()
        h.update(repr(p).encode())
    return h.hexdigest()


def describe(obj: Any, _depth: int = 0) -> Any:
    """A description of a pipeline part (contractor, bisector) that is the same in every process.

    Its type and, recursively, its settings (numbers, strings, arrays, nested
    parts); the :class:`~intervalcdpr.expr.System` it refers to is left out
    (the job fingerprints the constraints themselves). A default ``repr``
    would carry the object's memory address, so a checkpoint written by one
    process would be refused by the next.
    """
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    if isinstance(obj, (np.integer, np.floating, np.bool_)):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (list, tuple)):
        return [describe(o, _depth + 1) for o in obj]
    if isinstance(obj, dict):
        return {str(k): describe(v, _depth + 1) for k, v in sorted(obj.items(), key=lambda kv: str(kv[0]))}
    name = f"{type(obj).__module__}.{type(obj).__qualname__}"
    if isinstance(obj, System) or _depth > 8 or not hasattr(obj, "__dict__"):
        return name
    return [name, {k: describe(v, _depth + 1) for k, v in sorted(vars(obj).items())
                   if not k.startswith("_") and not isinstance(v, System)}]


def _batch_reporter(on_batch, chunk_volume: float):
    """A solver/paver progress callback passing (boxes, volume done in the w0 scale, open boxes) to
    ``on_batch``."""
    if on_batch is None:
        return None
    return lambda p: on_batch(p.boxes, p.volume_decided * chunk_volume, p.queue)


class SolveJob:
    """A :class:`~intervalcdpr.solver.Solver` run as a chunked :class:`Job`."""

    def __init__(self, solver):
        self.solver = solver

    def fingerprint(self) -> str:
        s = self.solver
        return fingerprint_of("solve", [str(c.expr) for c in s.system.constraints], s.system.c_lo, s.system.c_hi,
                              s.eps, s.eps_rel, s.order, s.batch, s.certify_width, s.multisect, describe(s.bisector),
                              describe(s.contractor), *(["cover tree"] if s.record_tree else []))

    def run_chunk(self, lo, hi, w0, max_boxes, domain=None, time_limit=None, on_batch=None,
                  depth=None) -> ChunkOutput:
        s = self.solver
        local = Solver(s.system, s.contractor, s.bisector, s.order, s.eps, s.eps_rel, max_boxes=max_boxes,
                       time_limit=time_limit, batch=s.batch, rigorous=False, certify_width=s.certify_width,
                       multisect=s.multisect, record_tree=s.record_tree, kernel=s.kernel)
        it = local.iterate(lo, hi, w0=w0, recheck=False, domain=domain, depth=depth)
        res = drain(it, _batch_reporter(on_batch, _vol(lo, hi, w0)))
        done = _vol(lo, hi, w0) - _vol(res.unexplored_lo, res.unexplored_hi, w0)
        partial = (res.solutions, res.undecided_lo, res.undecided_hi, res.stats, res.trees)
        return ChunkOutput(partial, res.unexplored_lo, res.unexplored_hi, res.stats.boxes, done, res.unexplored_depth)

    _SOL = ("x", "exist_lo", "exist_hi", "unique_lo", "unique_hi")

    def encode_partial(self, partial):
        sols, ulo, uhi, st, trees = partial
        d = self.solver.system.nvars
        arrays = {f"sol_{k}": np.array([getattr(q, k) for q in sols], dtype=np.float64).reshape(len(sols), d)
                  for k in self._SOL}
        arrays["undecided_lo"], arrays["undecided_hi"] = ulo, uhi
        for t, tree in enumerate(trees):      # the cover trees (record_tree), as plain arrays
            arrays.update({f"tree{t}_{k}": v for k, v in tree.arrays().items()})
        info = {"trees": len(trees), "certified": [q.certified for q in sols], "feasible": [q.feasible for q in sols],
                "stats": {"boxes": st.boxes, "bisections": st.bisections, "krawczyk_tests": st.krawczyk_tests,
                          "inflations": st.inflations, "time": st.time}}
        return arrays, info

    def decode_partial(self, arrays, info):
        d = self.solver.system.nvars
        cols = {k: _rows(arrays, f"sol_{k}", d) for k in self._SOL}
        n = len(cols["x"])
        cert, feas = list(info["certified"]), list(info["feasible"])
        if len(cert) != n or len(feas) != n or any(c not in (True, False, None) for c in cert + feas):
            raise ValueError("solution flags do not match the solutions")
        sols = [Solution(*(cols[k][i].copy() for k in self._SOL), cert[i], feas[i]) for i in range(n)]
        st = info["stats"]
        stats = Stats(int(st["boxes"]), int(st["bisections"]), int(st["krawczyk_tests"]), int(st["inflations"]),
                      {str(k): float(v) for k, v in dict(st["time"]).items()})
        trees = [CoverTree.from_arrays({k: arrays[f"tree{t}_{k}"] for k in CoverTree.FIELDS})
                 for t in range(int(info.get("trees", 0)))]
        return sols, _rows(arrays, "undecided_lo", d), _rows(arrays, "undecided_hi", d), stats, trees

    def merge(self, outputs, unexplored_lo, unexplored_hi, budget_stopped):
        sols: list = []
        ulo, uhi = [], []
        stats = Stats()
        trees: list = []
        for out in outputs:
            psol, plo, phi, pst, ptrees = out.partial
            trees.extend(ptrees)
            for sol in psol:
                merge_solution(sol, sols)
            ulo.append(plo)
            uhi.append(phi)
            stats.add(pst)
        d = self.solver.system.nvars
        ulo = np.concatenate(ulo) if ulo else np.empty((0, d))
        uhi = np.concatenate(uhi) if uhi else np.empty((0, d))
        res = self.solver.result(sols, ulo, uhi, unexplored_lo, unexplored_hi, stats, budget_stopped,
                                 self.solver.rigorous)
        res.trees = trees       # the chunks' cover trees, in the chunks' order (record_tree)
        return res


class PaveJob:
    """A :class:`~intervalcdpr.paver.Paver` run as a chunked :class:`Job`."""

    def __init__(self, paver, fingerprint: str):
        self.paver = paver
        self._fp = fingerprint

    def fingerprint(self) -> str:
        p = self.paver
        return fingerprint_of("pave", self._fp, p.eps, p.eps_rel, p.batch, describe(p.bisector))

    def run_chunk(self, lo, hi, w0, max_boxes, domain=None, time_limit=None, on_batch=None,
                  depth=None) -> ChunkOutput:
        p = self.paver
        local = Paver(p.classifier, p.eps, p.eps_rel, p.bisector, max_boxes=max_boxes, time_limit=time_limit,
                      batch=p.batch)
        it = local.iterate(lo, hi, w0=w0, depth=depth)
        res = drain(it, _batch_reporter(on_batch, _vol(lo, hi, w0)))
        done = _vol(lo, hi, w0) - _vol(res.unexplored_lo, res.unexplored_hi, w0)
        res_partial = (res.inner_lo, res.inner_hi, res.outer_lo, res.outer_hi, res.boundary_lo, res.boundary_hi,
                       res.stats)
        return ChunkOutput(res_partial, res.unexplored_lo, res.unexplored_hi, res.stats.boxes, done,
                           res.unexplored_depth)

    _SETS = ("inner_lo", "inner_hi", "outer_lo", "outer_hi", "boundary_lo", "boundary_hi")

    def encode_partial(self, partial):
        st = partial[6]
        return (dict(zip(self._SETS, partial[:6])),
                {"stats": {"boxes": st.boxes, "bisections": st.bisections, "time": st.time}})

    def decode_partial(self, arrays, info):
        d = arrays["inner_lo"].shape[1] if arrays["inner_lo"].ndim == 2 else -1
        st = info["stats"]
        stats = PavingStats(int(st["boxes"]), int(st["bisections"]),
                            {str(k): float(v) for k, v in dict(st["time"]).items()})
        return (*(_rows(arrays, k, d) for k in self._SETS), stats)

    def merge(self, outputs, unexplored_lo, unexplored_hi, budget_stopped):
        parts = [out.partial for out in outputs]
        d = unexplored_lo.shape[1]
        stats = PavingStats()
        for p in parts:
            stats.add(p[6])

        def cat(i):
            return np.concatenate([p[i] for p in parts]) if parts else np.empty((0, d))

        status = SolveStatus.BUDGET if budget_stopped or len(unexplored_lo) else SolveStatus.COMPLETE
        return Paving(cat(0), cat(1), cat(2), cat(3), cat(4), cat(5), unexplored_lo, unexplored_hi, stats, status)
