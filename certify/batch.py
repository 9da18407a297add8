"""Batch certification jobs from a TOML manifest: validated first, run serially or in parallel, resumable.

The manifest format, the records and summaries written, and the exit codes are
described in docs/batch.md. The contract kept here:

* the manifest is validated as a whole before anything is written (structural
  errors raise :class:`~intervalcdpr.errors.InputError` naming the job and the
  key); errors that need the robot fail that job only (``status: failed``);
* each job's parameters become the analysis's job object
  (:class:`solvers.job.DgpJob`, :class:`certify.jobs.WfwJob`,
  :class:`certify.jobs.SensitivityJob`), the same validation as the CLI's;
* a job's record is written last, through a temporary file and a rename, so it
  marks a finished job; a rerun skips every job whose record has the same key
  (a hash of the resolved parameters, the robot's exact data and the kind);
* records are the same for every backend up to timing fields, except for jobs
  stopped by a time limit;
* nothing is printed: events go to the ``report`` callback of :func:`run_batch`.
"""
from __future__ import annotations

import csv
import dataclasses
import datetime
import hashlib
import io
import itertools
import json
import math
import os
import re
import time
import tomllib
import traceback
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any, Callable

from intervalcdpr.cables import CABLE_MODELS
from intervalcdpr.errors import InputError

__all__ = ["FORMAT", "KINDS", "load_manifest", "expand", "resolve", "run_unit", "run_batch"]

FORMAT = 1
KINDS = ("dgp", "wfw", "sensitivity")

_ID_RE = re.compile(r"^[A-Za-z0-9._-]+$")
_TAUT_RE = re.compile(r"^\s*\d+(\s*,\s*\d+)*(\s*;\s*\d+(\s*,\s*\d+)*)*\s*$")
_TOP_KEYS = {"format", "title", "job"}
_COMMON = {"id", "kind", "robot", "time_limit"}
_WFW_OVERRIDES = {"tension", "wrench", "payload", "base", "platform", "orientation", "domain", "eps", "cable_model"}
_KEYS = {
    "dgp": _COMMON | {"lengths", "grid", "taut", "tension_max", "sign_free", "eps"},
    "wfw": _COMMON | _WFW_OVERRIDES | {"orientation_mode", "orientation_pieces", "test", "max_boxes", "variant"},
    "sensitivity": _COMMON | {"index", "norm", "sigma_d", "orientation", "domain", "eps", "controllable",
                              "unit_legs"},
}
_VARIANT_KEYS = {"name"} | _WFW_OVERRIDES
_MAX_UNITS = 10000
_SUMMARY_EVERY_JOB = 200      #: batches of more jobs rewrite the summaries at most every 2 s (and at the end)


# ----------------------------------------------------------------------------
# manifest: structural validation (robot-independent, errors exit 2)
# ----------------------------------------------------------------------------

def _is_num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _is_numlike(v) -> bool:
    return _is_num(v) or (isinstance(v, str) and v.strip() != "")


def _allowed(keys) -> str:
    return ", ".join(sorted(keys))


def _check_keys(table: dict, allowed: set, where: str) -> None:
    for k in table:
        if k not in allowed:
            raise InputError(f"{where}: unknown key {k!r} (allowed: {_allowed(allowed)})")


def _positive(table, key, where, integer=False):
    if key not in table:
        return
    v = table[key]
    if integer:
        if not isinstance(v, int) or isinstance(v, bool) or v < 1:
            raise InputError(f"{where}: {key}: expected a positive integer, got {v!r}")
    elif not _is_num(v) or v <= 0:
        raise InputError(f"{where}: {key}: expected a positive number, got {v!r}")


def _typed(table, key, where, types, what):
    if key in table and (not isinstance(table[key], types) or isinstance(table[key], bool) and bool not in types):
        raise InputError(f"{where}: {key}: expected {what}, got {table[key]!r}")


def _choice(table, key, where, choices):
    if key in table and table[key] not in choices:
        raise InputError(f"{where}: {key}: expected one of {', '.join(map(str, choices))}, got {table[key]!r}")


def _check_vector(v, where, key) -> None:
    if not isinstance(v, list) or not v or not all(_is_numlike(x) for x in v):
        raise InputError(f"{where}: {key}: expected a list of numbers, got {v!r}")


def _check_anchors(table, key, where) -> None:
    if key not in table:
        return
    a = table[key]
    if not isinstance(a, dict) or not a:
        raise InputError(f"{where}: {key}: expected a table of cable number = [coordinates], "
                         f"e.g. {key} = {{1 = [0, 1]}}")
    for k, v in a.items():
        if not re.fullmatch(r"[1-9][0-9]*", k):
            raise InputError(f"{where}: {key}: {k!r} is not a cable number (1, 2, ...)")
        _check_vector(v, where, f"{key}.{k}")


def _check_wfw_overrides(t: dict, where: str) -> None:
    if "tension" in t:
        v = t["tension"]
        if not (isinstance(v, list) and len(v) == 2 and all(_is_num(x) for x in v)):
            raise InputError(f"{where}: tension: expected [tmin, tmax], got {v!r}")
        if v[0] < 0 or v[0] > v[1]:
            raise InputError(f"{where}: tension: need 0 <= tmin <= tmax, got {v!r}")
    _typed(t, "wrench", where, (str,), 'a string like "box: fx=[-5,5], fy=[-5,5]"')
    if "payload" in t and (not _is_num(t["payload"]) or t["payload"] < 0):
        raise InputError(f"{where}: payload: expected a mass >= 0 (kg), got {t['payload']!r}")
    _check_anchors(t, "base", where)
    _check_anchors(t, "platform", where)
    if "orientation" in t and not (isinstance(t["orientation"], str) or _is_num(t["orientation"])):
        raise InputError(f"{where}: orientation: expected a string like \"fixed:0\" or a number (degrees)")
    _typed(t, "domain", where, (str,), 'a string like "x=[-2,2],y=[-2,2]"')
    _positive(t, "eps", where)
    _choice(t, "cable_model", where, CABLE_MODELS)


def _check_job(job, k: int, path: str, seen: set) -> dict:
    where = f"{path}: job {k}"
    if not isinstance(job, dict):
        raise InputError(f"{where}: expected a [[job]] table")
    jid = job.get("id")
    if jid is None:
        raise InputError(f"{where}: missing key 'id'")
    if not isinstance(jid, str) or not _ID_RE.match(jid):
        raise InputError(f"{where}: id: expected letters, digits, '.', '_' or '-', got {jid!r}")
    where = f"{path}: job {jid!r}"
    if jid in seen:
        raise InputError(f"{where}: id: given to two jobs")
    seen.add(jid)
    kind = job.get("kind")
    if kind is None:
        raise InputError(f"{where}: missing key 'kind' ({', '.join(KINDS)})")
    if kind not in KINDS:
        raise InputError(f"{where}: kind: unknown kind {kind!r} (known: {', '.join(KINDS)})")
    _check_keys(job, _KEYS[kind], where)
    if "robot" not in job:
        raise InputError(f"{where}: missing key 'robot' (a built-in name or a robot file)")
    if not isinstance(job["robot"], str) or not job["robot"].strip():
        raise InputError(f"{where}: robot: expected a built-in name or a file name, got {job['robot']!r}")
    _positive(job, "time_limit", where)
    if kind == "dgp":
        if "lengths" in job and "grid" in job:
            raise InputError(f"{where}: lengths / grid: give at most one of them")
        if "lengths" in job:
            L = job["lengths"]
            if isinstance(L, list) and L and all(isinstance(v, list) for v in L):
                for i, v in enumerate(L, 1):
                    _check_vector(v, where, f"lengths[{i}]")
            else:
                _check_vector(L, where, "lengths")
        if "grid" in job:
            g = job["grid"]
            if not isinstance(g, dict):
                raise InputError(f"{where}: grid: expected a table {{lo = [...], hi = [...], n = [...]}}")
            _check_keys(g, {"lo", "hi", "n"}, f"{where}: grid")
            for key in ("lo", "hi", "n"):
                if key not in g:
                    raise InputError(f"{where}: grid: missing key {key!r}")
                if not isinstance(g[key], list) or not g[key] or not all(_is_num(x) for x in g[key]):
                    raise InputError(f"{where}: grid.{key}: expected a list of numbers, got {g[key]!r}")
            if not len(g["lo"]) == len(g["hi"]) == len(g["n"]):
                raise InputError(f"{where}: grid: lo, hi and n must have the same length (one entry per cable)")
            count = 1
            for i, (a, b, n) in enumerate(zip(g["lo"], g["hi"], g["n"]), 1):
                if not isinstance(n, int) or n < 1:
                    raise InputError(f"{where}: grid.n[{i}]: expected a positive integer, got {n!r}")
                if a > b or (n == 1 and a != b):
                    raise InputError(f"{where}: grid: cable {i}: need lo <= hi, and lo = hi when n = 1")
                count *= n
            if count > _MAX_UNITS:
                raise InputError(f"{where}: grid: {count} length vectors (at most {_MAX_UNITS})")
        if "taut" in job:
            t = job["taut"]
            ok = (isinstance(t, str) and (t.strip() == "all" or (
                _TAUT_RE.match(t) and all(int(v) >= 1 for v in re.split(r"[,;]", t))))) or (
                isinstance(t, list) and t and all(isinstance(s, list) and s and all(
                    isinstance(i, int) and not isinstance(i, bool) and i >= 1 for i in s) for s in t))
            if not ok:
                raise InputError(f"{where}: taut: expected \"all\", cable numbers like \"1,2;2,3\" "
                                 f"or a list of lists [[1, 2], [2, 3]], got {t!r}")
        _positive(job, "tension_max", where)
        _positive(job, "eps", where)
        _typed(job, "sign_free", where, (bool,), "true or false")
    elif kind == "wfw":
        _check_wfw_overrides(job, where)
        _choice(job, "orientation_mode", where, ("total", "maximal"))
        _choice(job, "test", where, ("hyperplane", "margin"))
        _positive(job, "orientation_pieces", where, integer=True)
        _positive(job, "max_boxes", where, integer=True)
        if "variant" in job:
            vs = job["variant"]
            if not isinstance(vs, list) or not vs or not all(isinstance(v, dict) for v in vs):
                raise InputError(f"{where}: variant: expected [[job.variant]] tables")
            names = set()
            for i, v in enumerate(vs, 1):
                vw = f"{where}: variant {i}"
                name = v.get("name")
                if not isinstance(name, str) or not _ID_RE.match(name):
                    raise InputError(f"{vw}: name: expected letters, digits, '.', '_' or '-', got {name!r}")
                if name in names:
                    raise InputError(f"{vw}: name: {name!r} given to two variants")
                names.add(name)
                vw = f"{where}: variant {name!r}"
                _check_keys(v, _VARIANT_KEYS, vw)
                _check_wfw_overrides(v, vw)
        for key in ("wrench", "tension"):      # in the job or in every variant
            if key not in job and not ("variant" in job and all(key in v for v in job["variant"])):
                raise InputError(f"{where}: missing key {key!r}")
    else:
        if "sigma_d" not in job:
            raise InputError(f"{where}: missing key 'sigma_d'")
        if "orientation" not in job:
            raise InputError(f"{where}: missing key 'orientation' (degrees)")
        _positive(job, "sigma_d", where)
        o = job["orientation"]
        if not (_is_num(o) or (isinstance(o, list) and len(o) == 3 and all(_is_num(v) for v in o))):
            raise InputError(f"{where}: orientation: expected an angle in degrees (planar) or [rx, ry, rz] "
                             f"(spatial), got {o!r}")
        _choice(job, "index", where, ("point", "rotation"))
        if "norm" in job and str(job["norm"]) not in ("inf", "2"):
            raise InputError(f"{where}: norm: expected \"inf\" or \"2\", got {job['norm']!r}")
        _typed(job, "domain", where, (str,), 'a string like "x=[-1,1],y=[-1,1]"')
        _positive(job, "eps", where)
        _typed(job, "controllable", where, (bool,), "true or false")
        _typed(job, "unit_legs", where, (bool,), "true or false")
    return job


@dataclass
class Manifest:
    path: str
    title: str
    jobs: list


def load_manifest(path: str) -> Manifest:
    """Read and validate a manifest; raise :class:`~intervalcdpr.cli.InputError` naming the job and key."""
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except OSError as exc:
        raise InputError(f"{path}: cannot read the manifest ({exc.strerror or exc.__class__.__name__})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else exc.__class__.__name__
        raise InputError(f"{path}: malformed TOML ({first})") from None
    _check_keys(data, _TOP_KEYS, path)
    if data.get("format", FORMAT) != FORMAT:
        raise InputError(f"{path}: format: version {data['format']!r} is not supported (this reader knows {FORMAT})")
    title = data.get("title", "")
    if not isinstance(title, str):
        raise InputError(f"{path}: title: expected a string")
    jobs = data.get("job")
    if not isinstance(jobs, list) or not jobs:
        raise InputError(f"{path}: job: at least one [[job]] table is required")
    seen: set = set()
    return Manifest(path, title, [_check_job(j, k, path, seen) for k, j in enumerate(jobs, 1)])


# ----------------------------------------------------------------------------
# expansion into units (one result each) and resolution (needs the robot)
# ----------------------------------------------------------------------------

@dataclass
class Unit:
    """One job of the batch after expansion: ``params`` are JSON-able and define the result."""

    id: str
    kind: str
    robot: str
    params: dict


def _grid_values(a, b, n) -> list[str]:
    fa, fb = Fraction(str(a)), Fraction(str(b))
    vals = [fa] if n == 1 else [fa + k * (fb - fa) / (n - 1) for k in range(n)]
    return [str(v.numerator) if v.denominator == 1 else f"{v.numerator}/{v.denominator}" for v in vals]


def expand(manifest: Manifest) -> list[Unit]:
    """The units of a validated manifest, in order (length vectors and variants give one unit each)."""
    units = []
    for job in manifest.jobs:
        base = {k: v for k, v in job.items() if k not in ("id", "kind", "robot", "variant", "lengths", "grid")}
        jid, kind, robot = job["id"], job["kind"], job["robot"].strip()
        if kind == "dgp" and "lengths" in job and all(isinstance(v, list) for v in job["lengths"]):
            for i, L in enumerate(job["lengths"], 1):
                units.append(Unit(f"{jid}/{i}", kind, robot, {**base, "lengths": L}))
        elif kind == "dgp" and "grid" in job:
            g = job["grid"]
            axes = [_grid_values(a, b, n) for a, b, n in zip(g["lo"], g["hi"], g["n"])]
            for i, L in enumerate(itertools.product(*axes), 1):
                units.append(Unit(f"{jid}/{i}", kind, robot, {**base, "lengths": list(L)}))
        elif kind == "dgp" and "lengths" in job:
            units.append(Unit(jid, kind, robot, {**base, "lengths": job["lengths"]}))
        elif kind == "wfw" and "variant" in job:
            for v in job["variant"]:
                p = dict(base)
                for k, val in v.items():
                    if k in ("base", "platform") and k in p:
                        p[k] = {**p[k], **val}
                    elif k != "name":
                        p[k] = val
                units.append(Unit(f"{jid}/{v['name']}", kind, robot, p))
        else:
            units.append(Unit(jid, kind, robot, base))
        if len(units) > _MAX_UNITS:
            raise InputError(f"{manifest.path}: more than {_MAX_UNITS} jobs after expansion")
    return units


def _robot_data(robot) -> dict:
    """The robot's exact data (JSON-able) for the key and the record."""
    s = lambda v: None if v is None else str(v)  # noqa: E731
    return {"name": robot.name, "dof": robot.dof, "force": [s(v) for v in robot.force],
            "point": [s(v) for v in robot.point],
            "cables": [{"base": [s(v) for v in c.base], "platform": [s(v) for v in c.platform],
                        "length": s(c.length), "tension": None if c.tension is None else [s(v) for v in c.tension],
                        "mass_per_length": s(c.mass_per_length)} for c in robot.cables]}


def job_key(kind: str, params: dict, robot_data: dict) -> str:
    text = json.dumps({"batch_format": FORMAT, "kind": kind, "params": params, "robot": robot_data},
                      sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def _clean(msg: str) -> str:
    """``--tension: ...`` (the CLI option) becomes ``tension: ...`` (the manifest key)."""
    return re.sub(r"^--([a-z-]+)", lambda m: m.group(1).replace("-", "_"), str(msg))


@dataclass
class Task:
    """A resolved unit, ready to run in any process (picklable)."""

    id: str
    kind: str
    key: str
    params: dict
    robot_data: dict
    robot: Any = None
    job: Any = None                #: the validated job (solvers.job.DgpJob, certify.jobs.WfwJob or SensitivityJob)
    call: dict = field(default_factory=dict)      #: budgets: time_limit, max_boxes
    error: str | None = None       #: resolution failed: the job is recorded as failed with this reason


def _robot_spec(spec: str, base_dir: str) -> str:
    from intervalcdpr.robot import builtin_names

    p = Path(spec)
    if not p.suffix and spec in builtin_names():
        return spec
    near = Path(base_dir) / p
    return str(near) if not p.is_absolute() and near.exists() else spec



def _options(params: dict, names) -> dict:
    return {k: params[k] for k in names if k in params}


def _resolve_dgp(robot, p: dict):
    from solvers.job import DGP_OPTIONS, DgpJob

    return DgpJob.from_options(robot, _options(p, DGP_OPTIONS)), {}


def _resolve_wfw(robot, p: dict):
    from .jobs import WFW_OPTIONS, WfwJob

    return WfwJob.from_options(robot, _options(p, WFW_OPTIONS)), {"max_boxes": p.get("max_boxes")}


def _resolve_sensitivity(robot, p: dict):
    from .jobs import SENSITIVITY_OPTIONS, SensitivityJob

    return SensitivityJob.from_options(robot, _options(p, SENSITIVITY_OPTIONS)), {}


def resolve(unit: Unit, base_dir: str, cache: dict | None = None) -> Task:
    """Load the robot and turn a unit's parameters into library arguments; errors give a failed task.

    ``cache`` (spec -> robot or exception) avoids reading a robot file once per unit.
    """
    from intervalcdpr.certificate import CertificateError
    from intervalcdpr.robot import RobotFileError, load_robot

    spec = _robot_spec(unit.robot, base_dir)
    cache = {} if cache is None else cache
    if spec not in cache:
        try:
            cache[spec] = load_robot(spec)
        except (RobotFileError, OSError) as exc:
            cache[spec] = exc
    try:
        robot = cache[spec]
        if isinstance(robot, Exception):
            raise robot
    except (RobotFileError, OSError) as exc:
        rd = {"spec": unit.robot, "unloadable": True}
        return Task(unit.id, unit.kind, job_key(unit.kind, unit.params, rd), unit.params, rd,
                    error=f"robot: {_clean(exc)}")
    rd = _robot_data(robot)
    key = job_key(unit.kind, unit.params, rd)
    try:
        resolver = {"dgp": _resolve_dgp, "wfw": _resolve_wfw, "sensitivity": _resolve_sensitivity}[unit.kind]
        job, call = resolver(robot, unit.params)
    except (InputError, RobotFileError, CertificateError) as exc:
        return Task(unit.id, unit.kind, key, unit.params, rd, error=_clean(exc))
    except Exception as exc:  # anything else that the values provoke: this job fails, not the batch
        return Task(unit.id, unit.kind, key, unit.params, rd, error=f"{type(exc).__name__}: {_clean(exc)}")
    return Task(unit.id, unit.kind, key, unit.params, rd, job.robot, job, {**call, "time_limit": unit.params.get("time_limit")})


# ----------------------------------------------------------------------------
# running one unit (in any process)
# ----------------------------------------------------------------------------

def _run_dgp(task: Task, progress=None):
    job = task.job
    res = job.run(time_limit=task.call["time_limit"], progress=progress)
    return res.complete, job.incomplete_reason(res), job.summary(res), res.to_dict(), ("dgp", res, None)


def _paving_summary(pav) -> dict:
    vols, counts = pav.volumes(), pav.counts()
    out = {f"{k}_volume": vols[k] for k in ("inner", "boundary", "outer", "unexplored")}
    out.update({f"{k}_boxes": counts[k] for k in ("inner", "boundary", "outer", "unexplored")})
    out["boxes"] = pav.stats.boxes
    return out


def _incomplete_paving(pav) -> str | None:
    return None if pav.complete else f"budget reached ({pav.counts()['unexplored']} boxes unexplored)"


def _run_wfw(task: Task, progress=None):
    pav = task.job.run(time_limit=task.call["time_limit"], max_boxes=task.call["max_boxes"], progress=progress)
    sidecar = task.job.sidecar(pav)
    return pav.complete, _incomplete_paving(pav), _paving_summary(pav), {**sidecar, **pav.summary()}, (
        "wfw", pav, sidecar)


def _run_sensitivity(task: Task, progress=None):
    res = task.job.run(time_limit=task.call["time_limit"], progress=progress)
    pav = res.paving
    return pav.complete, _incomplete_paving(pav), _paving_summary(pav), {**res.sidecar(), **pav.summary()}, (
        "sensitivity", res, None)


_RUNNERS = {"dgp": _run_dgp, "wfw": _run_wfw, "sensitivity": _run_sensitivity}


def run_unit(task: Task, progress=None) -> dict:
    """Run one resolved job; never raises for a failing job (``status: failed`` with the reason).

    Returns the record (without file names) and, under ``"_artifact"``, the result object (the
    paving to save, the DGP result for a thumbnail). ``progress`` goes to the library function.
    """
    t0 = time.perf_counter()
    artifact = None
    if task.error is not None:
        complete, status, reason, summary, result = False, "failed", task.error, {}, None
    else:
        try:
            complete, reason, summary, result, artifact = _RUNNERS[task.kind](task, progress)
            status = "complete" if complete else "incomplete"
        except Exception as exc:  # a failing job is recorded, the batch goes on
            tb = traceback.extract_tb(exc.__traceback__)
            at = f" (at {os.path.basename(tb[-1].filename)}:{tb[-1].lineno})" if tb else ""
            msg = _clean(exc).splitlines()[0] if str(exc) else ""
            complete, status, reason, summary, result = False, "failed", f"{type(exc).__name__}: {msg}{at}", {}, None
    if reason is not None:      # one line, for the summaries
        reason = " ".join(str(reason).split())
        reason = reason if len(reason) <= 300 else reason[:297] + "..."
    return {"batch_format": FORMAT, "id": task.id, "kind": task.kind, "key": task.key, "params": task.params,
            "robot": task.robot_data, "status": status, "complete": complete, "reason": reason, "summary": summary,
            "result": result, "time_s": time.perf_counter() - t0, "_artifact": artifact}


def _run_one(task: Task, progress=None) -> dict:
    """What the workers call (looked up in the module, so tests can replace :func:`run_unit`)."""
    return run_unit(task, progress)


# ----------------------------------------------------------------------------
# the batch: records, summaries, backends
# ----------------------------------------------------------------------------

def _stem(task_id: str, key: str) -> str:
    return f"{task_id.replace('/', '+')}-{key[:16]}"     # '+' is not allowed in ids: no clash


class _Out:
    def __init__(self, out_dir: str, manifest: Manifest, tasks: list[Task], thumbnails: bool = False,
                 say: Callable[[str], None] = lambda msg: None):
        self.say = say
        self.dir = out_dir
        self.jobs_dir = os.path.join(out_dir, "jobs")
        self.manifest = manifest
        self.tasks = tasks
        self.thumbnails = thumbnails
        self.records: dict[str, dict] = {}

    def record_path(self, task: Task) -> str:
        return os.path.join(self.jobs_dir, _stem(task.id, task.key) + ".json")

    def load_existing(self, task: Task) -> dict | None:
        path = self.record_path(task)
        try:
            with open(path) as fh:
                rec = json.load(fh)
        except (OSError, ValueError):
            return None
        return rec if rec.get("key") == task.key else None

    def save(self, task: Task, rec: dict) -> dict:
        from intervalcdpr.atomic import atomic_write_text
        from intervalcdpr.jsonio import json_default as _json_default

        os.makedirs(self.jobs_dir, exist_ok=True)
        artifact = rec.pop("_artifact", None)
        stem = _stem(task.id, task.key)
        files = {"record": f"jobs/{stem}.json"}
        if artifact is not None:
            kind, obj, sidecar = artifact
            if kind in ("wfw", "sensitivity"):
                npz = os.path.join(self.jobs_dir, stem + ".paving.npz")
                if kind == "wfw":
                    obj.save(npz, sidecar)
                else:
                    obj.save(npz)
                files.update(paving=f"jobs/{stem}.paving.npz", sidecar=f"jobs/{stem}.paving.json")
            if self.thumbnails:
                png = os.path.join(self.jobs_dir, stem + ".png")
                try:
                    self._thumbnail(task, kind, obj, png)
                    files["thumbnail"] = f"jobs/{stem}.png"
                except Exception as exc:  # a picture is optional
                    self.say(f"{task.id}: no thumbnail ({type(exc).__name__}: {exc})")
        rec["files"] = files
        rec["finished_at"] = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
        atomic_write_text(self.record_path(task), json.dumps(rec, indent=2, default=_json_default))
        self.records[task.id] = rec
        return rec

    @staticmethod
    def _thumbnail(task, kind, obj, png):
        if kind == "dgp":
            from intervalcdpr.plotting import plot_equilibria

            plot_equilibria(task.robot, obj, png)
        elif kind == "wfw":
            from certify.plots import plot_paving

            plot_paving(obj, task.robot, png, title=task.id)
        else:
            from certify.plots import plot_map

            plot_map(obj, png, task.robot, title=task.id)

    def write_summary(self) -> None:
        from intervalcdpr.atomic import atomic_write_text

        cols = ["id", "kind", "status", "complete", "equilibria", "stable", "undecided", "inner_volume",
                "boundary_volume", "outer_volume", "unexplored_volume", "boxes", "time_s", "reason", "record"]
        rows = []
        for t in self.tasks:
            rec = self.records.get(t.id)
            if rec is None:
                rows.append({"id": t.id, "kind": t.kind, "status": "pending", "complete": ""})
                continue
            s = rec.get("summary") or {}
            row = {"id": t.id, "kind": t.kind, "status": rec["status"], "complete": str(rec["complete"]).lower(),
                   "time_s": f"{rec.get('time_s', 0.0):.3f}", "reason": rec.get("reason") or "",
                   "record": rec.get("files", {}).get("record", "")}
            for k in cols:
                if k in s:
                    row[k] = f"{s[k]:.10g}" if isinstance(s[k], float) else s[k]
            row["_files"] = rec.get("files", {})
            rows.append(row)
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore", lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow(r)
        atomic_write_text(os.path.join(self.dir, "summary.csv"), buf.getvalue())
        counts: dict = {}
        for r in rows:
            counts[r["status"]] = counts.get(r["status"], 0) + 1
        md = [f"# Batch {os.path.basename(self.manifest.path)}" + (f": {self.manifest.title}" if self.manifest.title
                                                                   else ""), "",
              f"{len(rows)} jobs: " + ", ".join(f"{v} {k}" for k, v in sorted(counts.items())) + ".", "",
              "| id | kind | status | complete | equilibria (stable) | inner / boundary / outer volume | time (s) "
              "| reason | files |", "|---|---|---|---|---|---|---|---|---|"]
        for r in rows:
            eq = f"{r['equilibria']} ({r['stable']})" if "equilibria" in r else ""
            vol = (f"{r['inner_volume']} / {r['boundary_volume']} / {r['outer_volume']}"
                   if "inner_volume" in r else "")
            f = r.get("_files", {})
            links = " ".join(f"[{k}]({v})" for k, v in f.items() if k in ("record", "paving"))
            if "thumbnail" in f:
                links += f" ![{r['id']}]({f['thumbnail']})"
            reason = str(r.get("reason", "")).replace("|", "\\|")
            md.append(f"| {r['id']} | {r['kind']} | {r['status']} | {r['complete']} | {eq} | {vol} | "
                      f"{r.get('time_s', '')} | {reason} | {links} |")
        atomic_write_text(os.path.join(self.dir, "summary.md"), "\n".join(md) + "\n")


def run_batch(manifest_path: str, out_dir: str | None = None, backend: str = "serial", n_jobs: int = 2,
              scheduler: str | None = None, client=None, force: bool = False, thumbnails: bool = False,
              report: Callable[[str], None] | None = None,
              progress: Callable[[str], Callable] | None = None) -> list[dict]:
    """Run every job of the manifest not already done; return the records in manifest order.

    ``report`` receives one line per event (jobs started and finished, a thumbnail that could not be
    drawn); ``progress(label)`` makes the progress callback of a serial job (its ``done()``, if it has
    one, is called when the job ends). The library prints nothing itself."""
    if backend not in ("serial", "loky", "dask"):
        raise InputError(f"--backend: unknown backend {backend!r} (serial, loky, dask)")
    manifest = load_manifest(manifest_path)       # a bad manifest stops everything before a pool or a file
    if backend == "serial":
        return _run_batch(manifest, manifest_path, out_dir, backend, n_jobs, None, force, thumbnails, report,
                          progress)
    from intervalcdpr.parallel import executor

    # the pool (a Dask connection) is made before anything is written: an unreachable scheduler
    # leaves no output folder behind
    with executor(backend, n_jobs, scheduler, client) as ex:
        return _run_batch(manifest, manifest_path, out_dir, backend, n_jobs, ex, force, thumbnails, report,
                          progress)


def _run_batch(manifest, manifest_path, out_dir, backend, n_jobs, ex, force, thumbnails, report,
               progress) -> list[dict]:
    units = expand(manifest)
    base_dir = os.path.dirname(os.path.abspath(manifest_path))
    if out_dir is None:
        out_dir = os.path.join(base_dir, Path(manifest_path).stem + "-results")
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise InputError(f"--out: {out_dir} exists and is not a directory")
    say = report if report is not None else (lambda msg: None)
    cache: dict = {}
    tasks = [resolve(u, base_dir, cache) for u in units]
    out = _Out(out_dir, manifest, tasks, thumbnails, say)
    todo = []
    for t in tasks:
        rec = None if force else out.load_existing(t)
        if rec is not None and rec.get("status") in ("complete", "incomplete"):
            out.records[t.id] = rec
        else:
            todo.append(t)
    os.makedirs(out.jobs_dir, exist_ok=True)
    total = len(tasks)
    say(f"{total} jobs, {total - len(todo)} already done, {len(todo)} to run ({backend}); results in {out_dir}")
    out.write_summary()
    done = total - len(todo)
    last_summary = time.monotonic()

    def finished(task, rec):
        nonlocal done, last_summary
        rec = out.save(task, rec)
        done += 1
        # after every job; for big batches (the rewrite costs O(jobs)) at most every 2 s, and at the end
        if total <= _SUMMARY_EVERY_JOB or time.monotonic() - last_summary >= 2.0:
            out.write_summary()
            last_summary = time.monotonic()
        extra = f": {rec['reason']}" if rec.get("reason") else ""
        say(f"[{done}/{total}] {task.id} ({task.kind}) {rec['status']} in {rec['time_s']:.2f} s{extra}")

    try:
        # jobs that failed to resolve need no worker
        for t in [t for t in todo if t.error is not None]:
            finished(t, run_unit(t))
        todo = [t for t in todo if t.error is None]
        if backend == "serial":
            for t in todo:
                say(f"[{done}/{total}] running {t.id} ({t.kind})")
                bar = progress(f"  {t.id}") if progress is not None else None
                rec = _run_one(t, bar)
                if hasattr(bar, "done"):
                    bar.done()
                finished(t, rec)
        elif todo:
            _run_parallel(todo, ex, n_jobs, finished, say, lambda: done, total)
    finally:
        if total > _SUMMARY_EVERY_JOB:
            out.write_summary()
    return [out.records[t.id] for t in tasks if t.id in out.records]


def _failed_record(task: Task, exc: BaseException) -> dict:
    first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    return run_unit(dataclasses.replace(task, error=f"worker: {type(exc).__name__}: {first}"))


def _run_parallel(todo, ex, n_jobs, finished, say, done, total) -> None:
    """Run the tasks on the pool ``ex`` of :func:`intervalcdpr.parallel.executor`, at most one per
    worker in flight (loky) so that a Ctrl-C loses only the jobs running; records are saved in
    completion order."""
    loky = ex.backend == "loky"
    limit = n_jobs if loky else len(todo)
    queue = list(todo)
    futures: dict = {}
    say(f"running {len(todo)} jobs on {n_jobs} loky workers" if loky
        else f"submitted {len(todo)} jobs to the Dask cluster")
    try:
        while queue or futures:
            while queue and len(futures) < limit:
                t = queue.pop(0)
                futures[ex.submit(_run_one, t, key=f"batch-{t.key[:16]}-{time.time_ns()}")] = t
                if loky:
                    say(f"[{done()}/{total}] running {t.id} ({t.kind})")
            for fut in sorted(ex.wait_any(list(futures)), key=lambda f: todo.index(futures[f])):
                t = futures.pop(fut)
                try:
                    rec = fut.result()
                except Exception as exc:  # the worker died: record it, keep the others
                    rec = _failed_record(t, exc)
                finished(t, rec)
    except BaseException:   # Ctrl-C: stop the workers now (the jobs in flight are lost, the rest is saved)
        ex.abort(list(futures))
        raise
