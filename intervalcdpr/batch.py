"""``intervalcdpr batch MANIFEST.toml``: many certification jobs, resumable, serial or in parallel.

Manifest format (TOML, version 1)
---------------------------------
::

    format = 1                       # optional; only version 1 exists
    title = "design study"           # optional, shown in summary.md

    [[job]]                          # one table per job, run in this order
    id = "berti-hang"                # required: letters, digits, . _ - (unique)
    kind = "dgp"                     # required: dgp | wfw | sensitivity
    robot = "berti2012-ex1"          # required: built-in name or robot file
                                     #   (a relative path: next to the manifest, else from the cwd)
    time_limit = 30                  # optional, seconds (dgp: per taut set); stopped = incomplete

Keys of a ``dgp`` job (every equilibrium for given cable lengths, :func:`solvers.dgp.solve_dgp`):

* ``lengths``: one vector ``[7.5, 10, 9.5]`` (the job keeps its id) or a list
  of vectors ``[[7.5, 20, 20], [7.5, 10, 9.5]]`` (one job each, ids
  ``ID/1``, ``ID/2``, ...); numbers or exact expressions (``"sqrt(2)"``).
  Default: the robot file's lengths.
* ``grid``: instead of ``lengths``, a grid of length vectors
  ``{lo = [7, 10, 9.5], hi = [8, 10, 9.5], n = [3, 1, 1]}`` (``n[i]`` equally
  spaced exact values from ``lo[i]`` to ``hi[i]``, ``n[i] = 1`` needs
  ``lo[i] = hi[i]``; the product in cable order, last cable fastest; ids
  ``ID/1``, ``ID/2``, ...).
* ``taut``: ``"all"`` (default), ``"1,2,3"``, ``"1;2;1,2"`` (sets separated by
  ``;``) or a list of lists ``[[1], [1, 2]]``; cable numbers from 1.
* ``tension_max`` (tensions in [0, T]), ``sign_free`` (bool), ``eps`` (default 1e-8).

Keys of a ``wfw`` job (wrench-feasible workspace, :func:`certify.wfw.wfw_paving`;
strings as for ``intervalcdpr wfw``):

* ``wrench`` (required): ``"box: fx=[-5,5], fy=[-5,5], mz=[-1,1]"``.
* ``tension`` (required): ``[tmin, tmax]`` in N.
* ``payload``: a mass in kg whose weight is added to the required wrench
  (``fz -= 9.81 M`` for spatial robots, ``fy -= 9.81 M`` for planar ones).
* ``base`` / ``platform``: anchor overrides by cable number,
  ``base = {1 = [-2.5, 2.5], 3 = [2.5, -2.5]}``.
* ``orientation`` (``"fixed:0"``, ``"fixed:rx,ry,rz"``, ``"box:phi=[-10,10]"``;
  a number is ``fixed:`` that angle for planar robots), ``orientation_mode``
  (``total`` | ``maximal``), ``orientation_pieces``, ``test`` (``hyperplane`` |
  ``margin``), ``domain`` (``"x=[-2,2],y=[-2,2]"``, default: the base anchors'
  bounding box), ``eps`` (default: domain width / 64), ``max_boxes``.
* ``[[job.variant]]``: design variants, one job each (id ``ID/NAME``); a
  variant has a ``name`` and overrides any of ``tension``, ``wrench``,
  ``payload``, ``base``, ``platform``, ``orientation``, ``domain``, ``eps``
  (a variant's ``base``/``platform`` entries are merged into the job's).

Keys of a ``sensitivity`` job (kinematic-sensitivity map / FKS,
:func:`certify.sensitivity.sensitivity_map`): ``sigma_d`` (required),
``orientation`` (required, degrees: an angle for planar robots, ``[rx, ry, rz]``
for spatial ones, R = Rz Ry Rx), ``index`` (``point`` | ``rotation``),
``norm`` (``"inf"`` | ``"2"``), ``domain`` (``"x=[a,b],y=[c,d]"``, spatial
``"x=[a,b],y=[c,d],z=[e,f]"``), ``eps`` (default 0.05), ``controllable``
(planar, 4 cables), ``unit_legs`` (bools).

Errors in the manifest itself (malformed TOML, unknown key or kind, missing
or mistyped value) stop the batch before anything is written: one line naming
the job and the key, exit status 2. Errors that need the robot (unknown robot,
a vector of the wrong size, a domain string this robot cannot take) fail that
job only: it is recorded with status ``failed`` and its reason, and the others run.

Output (``--out DIR``, default ``MANIFEST-STEM-results/`` next to the manifest)
-----------------------------------------------------------------------------
* ``jobs/ID-KEY.json`` per job (``/`` in ids becomes ``+``): ``id``, ``kind``,
  ``key``, ``params`` (the resolved parameters), ``robot`` (the robot's exact
  data as loaded; length and anchor overrides are in ``params``), ``status`` (``complete`` | ``incomplete`` | ``failed``), ``complete``,
  ``reason``, ``summary`` (counts, volumes), ``result`` (``DGPResult.to_dict()``
  or the paving's JSON sidecar), ``files``, ``time_s``, ``finished_at``.
  Pavings also get ``jobs/ID-KEY.paving.npz`` with its sidecar
  ``jobs/ID-KEY.paving.json``, written by the existing writers
  (:meth:`Paving.save`, :meth:`SensitivityMap.save`). The record is written
  last, so it marks a finished job; every file goes through a temporary file
  and a rename.
* ``summary.csv`` and ``summary.md``: one row per job in manifest order
  (``pending`` for jobs not run yet), rewritten after every job (batches of
  more than 200 jobs: at most every 2 s, and at the end or on Ctrl-C).
* with ``--thumbnails``, ``jobs/ID-KEY.png`` (the paving, or the equilibria of
  a dgp job), linked from ``summary.md`` (jobs run by that invocation only).

``KEY`` is a hash of the job's resolved parameters, of the robot's data and of
the kind (not of the backend): a rerun skips every job with a record of the
same key whose status is ``complete`` or ``incomplete``; an edited job (or an
edited robot file) gets a new key and runs again; ``failed`` jobs are retried;
``--force`` reruns everything. Records of edited jobs stay in ``jobs/`` but no
longer appear in the summary. A Ctrl-C or a killed process loses only the jobs
in flight.

Parallelism: jobs are the unit (``--backend serial|loky|dask``, ``--jobs N``,
``--scheduler ADDR``); each job runs serially inside its worker, so the
records are the same for every backend, up to the timing fields (``time_s``,
``finished_at`` and the solvers' own ``time_s`` / ``elapsed_s``) -- except, of
course, for jobs stopped by their ``time_limit``, whose cut-off depends on the
machine's speed.

Exit status: 0 when no job failed, 1 when one failed (or, with
``--require-complete``, is incomplete), 2 for a bad manifest, 130 on Ctrl-C.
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
import sys
import time
import tomllib
import traceback
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

from .cli import UsageError

__all__ = ["FORMAT", "KINDS", "load_manifest", "expand", "resolve", "run_unit", "run_batch", "add_parser",
           "cmd_batch"]

FORMAT = 1
KINDS = ("dgp", "wfw", "sensitivity")
G = 9.81                    #: gravity for ``payload`` (as in certify.wfw's docstring)

_ID_RE = re.compile(r"^[A-Za-z0-9._-]+$")
_TAUT_RE = re.compile(r"^\s*\d+(\s*,\s*\d+)*(\s*;\s*\d+(\s*,\s*\d+)*)*\s*$")
_TOP_KEYS = {"format", "title", "job"}
_COMMON = {"id", "kind", "robot", "time_limit"}
_WFW_OVERRIDES = {"tension", "wrench", "payload", "base", "platform", "orientation", "domain", "eps"}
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
            raise UsageError(f"{where}: unknown key {k!r} (allowed: {_allowed(allowed)})")


def _positive(table, key, where, integer=False):
    if key not in table:
        return
    v = table[key]
    if integer:
        if not isinstance(v, int) or isinstance(v, bool) or v < 1:
            raise UsageError(f"{where}: {key}: expected a positive integer, got {v!r}")
    elif not _is_num(v) or v <= 0:
        raise UsageError(f"{where}: {key}: expected a positive number, got {v!r}")


def _typed(table, key, where, types, what):
    if key in table and (not isinstance(table[key], types) or isinstance(table[key], bool) and bool not in types):
        raise UsageError(f"{where}: {key}: expected {what}, got {table[key]!r}")


def _choice(table, key, where, choices):
    if key in table and table[key] not in choices:
        raise UsageError(f"{where}: {key}: expected one of {', '.join(map(str, choices))}, got {table[key]!r}")


def _check_vector(v, where, key) -> None:
    if not isinstance(v, list) or not v or not all(_is_numlike(x) for x in v):
        raise UsageError(f"{where}: {key}: expected a list of numbers, got {v!r}")


def _check_anchors(table, key, where) -> None:
    if key not in table:
        return
    a = table[key]
    if not isinstance(a, dict) or not a:
        raise UsageError(f"{where}: {key}: expected a table of cable number = [coordinates], "
                         f"e.g. {key} = {{1 = [0, 1]}}")
    for k, v in a.items():
        if not re.fullmatch(r"[1-9][0-9]*", k):
            raise UsageError(f"{where}: {key}: {k!r} is not a cable number (1, 2, ...)")
        _check_vector(v, where, f"{key}.{k}")


def _check_wfw_overrides(t: dict, where: str) -> None:
    if "tension" in t:
        v = t["tension"]
        if not (isinstance(v, list) and len(v) == 2 and all(_is_num(x) for x in v)):
            raise UsageError(f"{where}: tension: expected [tmin, tmax], got {v!r}")
        if v[0] < 0 or v[0] > v[1]:
            raise UsageError(f"{where}: tension: need 0 <= tmin <= tmax, got {v!r}")
    _typed(t, "wrench", where, (str,), 'a string like "box: fx=[-5,5], fy=[-5,5]"')
    if "payload" in t and (not _is_num(t["payload"]) or t["payload"] < 0):
        raise UsageError(f"{where}: payload: expected a mass >= 0 (kg), got {t['payload']!r}")
    _check_anchors(t, "base", where)
    _check_anchors(t, "platform", where)
    if "orientation" in t and not (isinstance(t["orientation"], str) or _is_num(t["orientation"])):
        raise UsageError(f"{where}: orientation: expected a string like \"fixed:0\" or a number (degrees)")
    _typed(t, "domain", where, (str,), 'a string like "x=[-2,2],y=[-2,2]"')
    _positive(t, "eps", where)


def _check_job(job, k: int, path: str, seen: set) -> dict:
    where = f"{path}: job {k}"
    if not isinstance(job, dict):
        raise UsageError(f"{where}: expected a [[job]] table")
    jid = job.get("id")
    if jid is None:
        raise UsageError(f"{where}: missing key 'id'")
    if not isinstance(jid, str) or not _ID_RE.match(jid):
        raise UsageError(f"{where}: id: expected letters, digits, '.', '_' or '-', got {jid!r}")
    where = f"{path}: job {jid!r}"
    if jid in seen:
        raise UsageError(f"{where}: id: given to two jobs")
    seen.add(jid)
    kind = job.get("kind")
    if kind is None:
        raise UsageError(f"{where}: missing key 'kind' ({', '.join(KINDS)})")
    if kind not in KINDS:
        raise UsageError(f"{where}: kind: unknown kind {kind!r} (known: {', '.join(KINDS)})")
    _check_keys(job, _KEYS[kind], where)
    if "robot" not in job:
        raise UsageError(f"{where}: missing key 'robot' (a built-in name or a robot file)")
    if not isinstance(job["robot"], str) or not job["robot"].strip():
        raise UsageError(f"{where}: robot: expected a built-in name or a file name, got {job['robot']!r}")
    _positive(job, "time_limit", where)
    if kind == "dgp":
        if "lengths" in job and "grid" in job:
            raise UsageError(f"{where}: lengths / grid: give at most one of them")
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
                raise UsageError(f"{where}: grid: expected a table {{lo = [...], hi = [...], n = [...]}}")
            _check_keys(g, {"lo", "hi", "n"}, f"{where}: grid")
            for key in ("lo", "hi", "n"):
                if key not in g:
                    raise UsageError(f"{where}: grid: missing key {key!r}")
                if not isinstance(g[key], list) or not g[key] or not all(_is_num(x) for x in g[key]):
                    raise UsageError(f"{where}: grid.{key}: expected a list of numbers, got {g[key]!r}")
            if not len(g["lo"]) == len(g["hi"]) == len(g["n"]):
                raise UsageError(f"{where}: grid: lo, hi and n must have the same length (one entry per cable)")
            count = 1
            for i, (a, b, n) in enumerate(zip(g["lo"], g["hi"], g["n"]), 1):
                if not isinstance(n, int) or n < 1:
                    raise UsageError(f"{where}: grid.n[{i}]: expected a positive integer, got {n!r}")
                if a > b or (n == 1 and a != b):
                    raise UsageError(f"{where}: grid: cable {i}: need lo <= hi, and lo = hi when n = 1")
                count *= n
            if count > _MAX_UNITS:
                raise UsageError(f"{where}: grid: {count} length vectors (at most {_MAX_UNITS})")
        if "taut" in job:
            t = job["taut"]
            ok = (isinstance(t, str) and (t.strip() == "all" or (
                _TAUT_RE.match(t) and all(int(v) >= 1 for v in re.split(r"[,;]", t))))) or (
                isinstance(t, list) and t and all(isinstance(s, list) and s and all(
                    isinstance(i, int) and not isinstance(i, bool) and i >= 1 for i in s) for s in t))
            if not ok:
                raise UsageError(f"{where}: taut: expected \"all\", cable numbers like \"1,2;2,3\" "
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
                raise UsageError(f"{where}: variant: expected [[job.variant]] tables")
            names = set()
            for i, v in enumerate(vs, 1):
                vw = f"{where}: variant {i}"
                name = v.get("name")
                if not isinstance(name, str) or not _ID_RE.match(name):
                    raise UsageError(f"{vw}: name: expected letters, digits, '.', '_' or '-', got {name!r}")
                if name in names:
                    raise UsageError(f"{vw}: name: {name!r} given to two variants")
                names.add(name)
                vw = f"{where}: variant {name!r}"
                _check_keys(v, _VARIANT_KEYS, vw)
                _check_wfw_overrides(v, vw)
        for key in ("wrench", "tension"):      # in the job or in every variant
            if key not in job and not ("variant" in job and all(key in v for v in job["variant"])):
                raise UsageError(f"{where}: missing key {key!r}")
    else:
        if "sigma_d" not in job:
            raise UsageError(f"{where}: missing key 'sigma_d'")
        if "orientation" not in job:
            raise UsageError(f"{where}: missing key 'orientation' (degrees)")
        _positive(job, "sigma_d", where)
        o = job["orientation"]
        if not (_is_num(o) or (isinstance(o, list) and len(o) == 3 and all(_is_num(v) for v in o))):
            raise UsageError(f"{where}: orientation: expected an angle in degrees (planar) or [rx, ry, rz] "
                             f"(spatial), got {o!r}")
        _choice(job, "index", where, ("point", "rotation"))
        if "norm" in job and str(job["norm"]) not in ("inf", "2"):
            raise UsageError(f"{where}: norm: expected \"inf\" or \"2\", got {job['norm']!r}")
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
    """Read and validate a manifest; raise :class:`~intervalcdpr.cli.UsageError` naming the job and key."""
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except OSError as exc:
        raise UsageError(f"{path}: cannot read the manifest ({exc.strerror or exc.__class__.__name__})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else exc.__class__.__name__
        raise UsageError(f"{path}: malformed TOML ({first})") from None
    _check_keys(data, _TOP_KEYS, path)
    if data.get("format", FORMAT) != FORMAT:
        raise UsageError(f"{path}: format: version {data['format']!r} is not supported (this reader knows {FORMAT})")
    title = data.get("title", "")
    if not isinstance(title, str):
        raise UsageError(f"{path}: title: expected a string")
    jobs = data.get("job")
    if not isinstance(jobs, list) or not jobs:
        raise UsageError(f"{path}: job: at least one [[job]] table is required")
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
            raise UsageError(f"{manifest.path}: more than {_MAX_UNITS} jobs after expansion")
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
    call: dict = field(default_factory=dict)
    error: str | None = None       #: resolution failed: the job is recorded as failed with this reason


def _robot_spec(spec: str, base_dir: str) -> str:
    from .robot import builtin_names

    p = Path(spec)
    if not p.suffix and spec in builtin_names():
        return spec
    near = Path(base_dir) / p
    return str(near) if not p.is_absolute() and near.exists() else spec


def _override_anchors(robot, params):
    from .robot import RobotFileError, parse_number

    cables = list(robot.cables)
    for key in ("base", "platform"):
        for k, vec in sorted(params.get(key, {}).items(), key=lambda kv: int(kv[0])):
            i = int(k) - 1
            if i >= robot.m:
                raise RobotFileError(f"{key}.{k}: {robot.name} has {robot.m} cables")
            if len(vec) != robot.dim:
                raise RobotFileError(f"{key}.{k}: expected {robot.dim} coordinates, got {len(vec)}")
            val = tuple(parse_number(v, f"{key}.{k}") for v in vec)
            cables[i] = dataclasses.replace(cables[i], **{key: val})
    if cables == list(robot.cables):
        return robot
    for i in range(len(cables)):
        for j in range(i):
            if cables[i].base == cables[j].base and cables[i].platform == cables[j].platform:
                raise RobotFileError(f"base/platform: the anchors of cable {i + 1} coincide with those of "
                                     f"cable {j + 1}")
    return dataclasses.replace(robot, cables=tuple(cables))


def _resolve_dgp(robot, p: dict) -> tuple:
    from .robot import RobotFileError

    if "lengths" in p:
        if len(p["lengths"]) != robot.m:
            raise RobotFileError(f"lengths: {robot.name} has {robot.m} cables, got {len(p['lengths'])} lengths")
        robot = robot.with_lengths(p["lengths"])      # validates the values (positive, exact)
    elif any(c.length is None for c in robot.cables):
        raise RobotFileError(f"lengths: {robot.name} gives no cable lengths; set lengths or grid")
    taut = p.get("taut", "all")
    if taut != "all" and not (isinstance(taut, str) and taut.strip() == "all"):
        sets = [[int(v) for v in part.split(",")] for part in taut.split(";")] if isinstance(taut, str) else taut
        out = []
        for s in sets:
            if max(s) > robot.m:
                raise RobotFileError(f"taut: cable numbers must be between 1 and {robot.m}, got {max(s)}")
            out.append(tuple(sorted({i - 1 for i in s})))
        taut = out
    else:
        taut = "all"
    tension = None if "tension_max" not in p else (0, repr(float(p["tension_max"])))
    return robot, {"lengths": None, "taut": taut, "tension": tension, "sign_free": bool(p.get("sign_free", False)),
                   "eps": float(p.get("eps", 1e-8)), "time_limit": p.get("time_limit")}


def _resolve_wfw(robot, p: dict) -> tuple:
    import numpy as np

    from certify import wfw
    from .robot import RobotFileError

    if robot.dof not in wfw.WRENCH_NAMES:
        raise RobotFileError(f"robot: {robot.name}: dof {robot.dof} is not supported")
    if robot.m < len(wfw.WRENCH_NAMES[robot.dof]):
        raise RobotFileError(f"robot: {robot.name}: the WFW needs at least {len(wfw.WRENCH_NAMES[robot.dof])} cables")
    robot = _override_anchors(robot, p)
    wlo, whi = wfw.parse_wrench_box(p["wrench"], robot.dof)
    if p.get("payload"):
        k = 2 if robot.dof == 6 else 1          # fz (spatial) or fy (planar)
        wlo[k] -= G * float(p["payload"])
        whi[k] -= G * float(p["payload"])
    V = wfw.wrench_box_vertices(wlo, whi)
    tmin, tmax = (float(v) for v in p["tension"])
    orient = p.get("orientation")
    if orient is not None and not isinstance(orient, str):
        if robot.dof != 3:
            raise UsageError("orientation: a spatial robot takes \"fixed:rx,ry,rz\" or \"box:...\"")
        orient = f"fixed:{orient!r}"
    rot = wfw.parse_orientation(orient, robot.dof)
    domain = wfw.parse_domain(p["domain"], robot.dof) if "domain" in p else wfw.default_domain(robot)
    mode = p.get("orientation_mode")
    test = p.get("test", "hyperplane")
    if isinstance(rot, np.ndarray):
        mode = mode or "total"
    elif mode is not None:
        raise UsageError("orientation_mode: needs an orientation box (orientation = \"box:...\")")
    eps = float(p["eps"]) if "eps" in p else float(np.max(domain[1] - domain[0])) / 64
    call = {"tmin": tmin, "tmax": tmax, "V": V, "rot": rot, "mode": mode, "test": test, "domain": domain, "eps": eps,
            "pieces": int(p.get("orientation_pieces", 64)), "max_boxes": p.get("max_boxes"),
            "time_limit": p.get("time_limit"), "wdesc": {"box_lo": wlo, "box_hi": whi}}
    return robot, call


def _resolve_sensitivity(robot, p: dict) -> tuple:
    import numpy as np

    from certify import sensitivity as sens

    sens.check_robot(robot, bool(p.get("controllable")))
    eps = float(p.get("eps", 0.05))
    orient = p["orientation"]
    text = ",".join(str(v) for v in orient) if isinstance(orient, list) else str(orient)
    try:
        orientation = sens.parse_orientation(text, robot.dof)
    except UsageError as exc:
        raise UsageError("orientation" + str(exc).removeprefix("--orientation")) from None
    domain = sens.parse_domain(p["domain"], robot.dim) if "domain" in p else None
    if domain is not None and np.any((domain[1] - domain[0]) / eps > 1e5):
        raise UsageError(f"eps: {eps} is too small for the domain (more than 1e5 cells per side)")
    call = {"phi": orientation, "index": p.get("index", "point"), "norm": str(p.get("norm", "inf")),
            "sigma_d": float(p["sigma_d"]), "domain": domain, "eps": eps, "unit_legs": bool(p.get("unit_legs", False)),
            "controllable": bool(p.get("controllable", False)), "time_limit": p.get("time_limit")}
    return robot, call


def resolve(unit: Unit, base_dir: str, cache: dict | None = None) -> Task:
    """Load the robot and turn a unit's parameters into library arguments; errors give a failed task.

    ``cache`` (spec -> robot or exception) avoids reading a robot file once per unit.
    """
    from .certificate import CertificateError
    from .robot import RobotFileError, load_robot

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
        robot, call = resolver(robot, unit.params)
    except (UsageError, RobotFileError, CertificateError) as exc:
        return Task(unit.id, unit.kind, key, unit.params, rd, error=_clean(exc))
    except Exception as exc:  # anything else that the values provoke: this job fails, not the batch
        return Task(unit.id, unit.kind, key, unit.params, rd, error=f"{type(exc).__name__}: {_clean(exc)}")
    return Task(unit.id, unit.kind, key, unit.params, rd, robot, call)


# ----------------------------------------------------------------------------
# running one unit (in any process)
# ----------------------------------------------------------------------------

def _run_dgp(task: Task, progress=None):
    from solvers.dgp import solve_dgp

    c = task.call
    res = solve_dgp(task.robot, c["lengths"], taut=c["taut"], tension=c["tension"], sign_free=c["sign_free"],
                    eps=c["eps"], time_limit=c["time_limit"], progress=progress)
    reasons = [f"taut {','.join(str(i + 1) for i in s.taut)}: {s.status}" + (
        f" ({s.undecided} undecided boxes)" if s.undecided and s.status != "undecided" else "")
        for s in res.subsets if not s.complete]
    if res.undecided_boxes and not any("undecided" in r for r in reasons):
        reasons.append(f"{len(res.undecided_boxes)} undecided boxes")
    summary = {"equilibria": len(res.equilibria), "stable": sum(1 for e in res.equilibria if e.stable is True),
               "undecided": len(res.undecided_boxes), "boxes": res.stats.get("boxes", 0)}
    return res.complete, "; ".join(reasons) or None, summary, res.to_dict(), ("dgp", res, None)


def _paving_summary(pav) -> dict:
    vols, counts = pav.volumes(), pav.counts()
    out = {f"{k}_volume": vols[k] for k in ("inner", "boundary", "outer", "unexplored")}
    out.update({f"{k}_boxes": counts[k] for k in ("inner", "boundary", "outer", "unexplored")})
    out["boxes"] = pav.stats.boxes
    return out


def _run_wfw(task: Task, progress=None):
    from certify import wfw

    c, robot = task.call, task.robot
    if c["mode"] is not None:
        clf = wfw.OrientationWFWClassifier(robot, c["tmin"], c["tmax"], c["V"], c["rot"], mode=c["mode"],
                                           test=c["test"], min_piece=1.0 / c["pieces"])
    else:
        clf = wfw.WFWClassifier(robot, c["tmin"], c["tmax"], c["V"], c["rot"], test=c["test"])
    pav = wfw.wfw_paving(robot, domain=c["domain"], eps=c["eps"], classifier=clf, time_limit=c["time_limit"],
                         max_boxes=c["max_boxes"], progress=progress)
    sidecar = {"robot": robot.name, "parameters": {
        "tension": [c["tmin"], c["tmax"]], "wrench": c["wdesc"], "wrench_vertices": c["V"], "orientation": c["rot"],
        "orientation_mode": c["mode"] or "constant", "test": c["test"],
        "domain": {"lo": c["domain"][0], "hi": c["domain"][1]}, "eps": c["eps"],
        "convention": "W(x) tau + w_ext = 0 for every w_ext in the required set"},
        "volumes": pav.volumes(), "complete": pav.complete}
    result = {**sidecar, **pav.summary()}
    reason = None if pav.complete else f"budget reached ({pav.counts()['unexplored']} boxes unexplored)"
    return pav.complete, reason, _paving_summary(pav), result, ("wfw", pav, sidecar)


def _run_sensitivity(task: Task, progress=None):
    from certify.sensitivity import sensitivity_map

    c = task.call
    res = sensitivity_map(task.robot, c["phi"], index=c["index"], norm=c["norm"], sigma_d=c["sigma_d"],
                          domain=c["domain"], eps=c["eps"], unit_legs=c["unit_legs"], controllable=c["controllable"],
                          time_limit=c["time_limit"], progress=progress)
    pav = res.paving
    result = {**res.sidecar(), **pav.summary()}
    reason = None if pav.complete else f"budget reached ({pav.counts()['unexplored']} boxes unexplored)"
    return pav.complete, reason, _paving_summary(pav), result, ("sensitivity", res, None)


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
    def __init__(self, out_dir: str, manifest: Manifest, tasks: list[Task], thumbnails: bool = False):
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
        from .atomic import atomic_write_text
        from .paver import _json_default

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
                    print(f"batch: {task.id}: no thumbnail ({type(exc).__name__}: {exc})", file=sys.stderr)
        rec["files"] = files
        rec["finished_at"] = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
        atomic_write_text(self.record_path(task), json.dumps(rec, indent=2, default=_json_default))
        self.records[task.id] = rec
        return rec

    @staticmethod
    def _thumbnail(task, kind, obj, png):
        if kind == "dgp":
            from .plotting import plot_equilibria

            plot_equilibria(task.robot, obj, png)
        elif kind == "wfw":
            from certify.wfw import plot_paving

            plot_paving(obj, task.robot, png, title=task.id)
        else:
            from certify.sensitivity import plot_map

            plot_map(obj, png, task.robot, title=task.id)

    def write_summary(self) -> None:
        from .atomic import atomic_write_text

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
              scheduler: str | None = None, client=None, force: bool = False, quiet: bool = False,
              thumbnails: bool = False) -> list[dict]:
    """Run every job of the manifest not already done; return the records in manifest order."""
    if backend not in ("serial", "loky", "dask"):
        raise UsageError(f"--backend: unknown backend {backend!r} (serial, loky, dask)")
    manifest = load_manifest(manifest_path)
    units = expand(manifest)
    base_dir = os.path.dirname(os.path.abspath(manifest_path))
    if out_dir is None:
        out_dir = os.path.join(base_dir, Path(manifest_path).stem + "-results")
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise UsageError(f"--out: {out_dir} exists and is not a directory")
    cache: dict = {}
    tasks = [resolve(u, base_dir, cache) for u in units]
    out = _Out(out_dir, manifest, tasks, thumbnails)
    todo = []
    for t in tasks:
        rec = None if force else out.load_existing(t)
        if rec is not None and rec.get("status") in ("complete", "incomplete"):
            out.records[t.id] = rec
        else:
            todo.append(t)
    os.makedirs(out.jobs_dir, exist_ok=True)
    total = len(tasks)
    say = (lambda msg: None) if quiet else (lambda msg: (sys.stderr.write(f"batch: {msg}\n"), sys.stderr.flush()))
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
            from .cli import ProgressBar

            for t in todo:
                say(f"[{done}/{total}] running {t.id} ({t.kind})")
                bar = ProgressBar(f"  {t.id}", quiet)
                rec = _run_one(t, bar)
                bar.done()
                finished(t, rec)
        elif todo:
            _run_parallel(todo, backend, n_jobs, scheduler, client, finished, say, lambda: done, total)
    finally:
        if total > _SUMMARY_EVERY_JOB:
            out.write_summary()
    return [out.records[t.id] for t in tasks if t.id in out.records]


def _failed_record(task: Task, exc: BaseException) -> dict:
    first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    return run_unit(dataclasses.replace(task, error=f"worker: {type(exc).__name__}: {first}"))


def _run_parallel(todo, backend, n_jobs, scheduler, client, finished, say, done, total) -> None:
    if backend == "loky":
        from concurrent.futures import FIRST_COMPLETED, wait

        from joblib.externals.loky import get_reusable_executor

        ex = get_reusable_executor(max_workers=n_jobs)
        queue = list(todo)
        futures = {}
        say(f"running {len(todo)} jobs on {n_jobs} loky workers")
        try:
            while queue or futures:
                while queue and len(futures) < n_jobs:      # no more in flight than workers
                    t = queue.pop(0)
                    try:
                        fut = ex.submit(_run_one, t)
                    except Exception:   # the pool broke (a worker was killed): a new one
                        ex = get_reusable_executor(max_workers=n_jobs)
                        fut = ex.submit(_run_one, t)
                    futures[fut] = t
                    say(f"[{done()}/{total}] running {t.id} ({t.kind})")
                finished_now, _ = wait(list(futures), return_when=FIRST_COMPLETED)
                for fut in sorted(finished_now, key=lambda f: todo.index(futures[f])):
                    t = futures.pop(fut)
                    try:
                        rec = fut.result()
                    except Exception as exc:  # the worker died: record it, keep the others
                        rec = _failed_record(t, exc)
                    finished(t, rec)
        except BaseException:   # Ctrl-C: stop the workers now (the jobs in flight are lost, the rest is saved)
            ex.shutdown(wait=True, kill_workers=True)
            raise
    else:
        from distributed import Client, as_completed

        own = None
        if client is None:
            if scheduler is None:
                raise UsageError("--backend dask: give the cluster with --scheduler ADDR")
            client = own = Client(scheduler)
        try:
            futures = {}
            for t in todo:
                futures[client.submit(_run_one, t, pure=False, key=f"batch-{t.key[:16]}-{time.time_ns()}")] = t
            say(f"submitted {len(todo)} jobs to the Dask cluster")
            try:
                for fut in as_completed(list(futures)):
                    t = futures[fut]
                    try:
                        rec = fut.result()
                    except Exception as exc:
                        rec = _failed_record(t, exc)
                    finished(t, rec)
            except BaseException:
                client.cancel(list(futures))
                raise
        finally:
            if own is not None:
                own.close()


# ----------------------------------------------------------------------------
# command line
# ----------------------------------------------------------------------------

def cmd_batch(args) -> int:
    records = run_batch(args.manifest, args.out, args.backend, args.jobs, args.scheduler, force=args.force,
                        quiet=args.quiet, thumbnails=args.thumbnails)
    failed = [r for r in records if r["status"] == "failed"]
    incomplete = [r for r in records if r["status"] == "incomplete"]
    if not args.quiet:
        print(f"{len(records)} jobs: {len(records) - len(failed) - len(incomplete)} complete, "
              f"{len(incomplete)} incomplete, {len(failed)} failed")
    if failed or (incomplete and args.require_complete):
        return 1
    return 0


def add_parser(subparsers):
    """Register ``intervalcdpr batch`` on an argparse subparsers object; returns the subparser."""
    s = subparsers.add_parser(
        "batch", help="run the certification jobs of a TOML manifest (resumable, serial or parallel)",
        description="Run dgp, wfw and sensitivity jobs listed in a TOML manifest (format: see the module "
                    "intervalcdpr.batch and examples/batch-example.toml). Each finished job is written at once; "
                    "a rerun skips the jobs already done.",
        epilog="Example: intervalcdpr batch examples/batch-example.toml --backend loky --jobs 2")
    s.add_argument("manifest", help="the manifest (.toml)")
    s.add_argument("--out", metavar="DIR", help="output folder (default: MANIFEST-STEM-results next to the manifest)")
    s.add_argument("--jobs", type=int, default=2, metavar="N", help="jobs run at once (loky; default 2)")
    s.add_argument("--backend", default="serial", choices=["serial", "loky", "dask"],
                   help="serial (default), loky (joblib processes) or dask (with --scheduler); one job per worker")
    s.add_argument("--scheduler", metavar="ADDR", help="Dask scheduler address, e.g. tcp://10.0.0.1:8786")
    s.add_argument("--force", action="store_true", help="rerun every job, even those already done")
    s.add_argument("--thumbnails", action="store_true", help="draw a PNG per job (paving, or equilibria for dgp), linked from summary.md")
    s.add_argument("--require-complete", action="store_true", help="exit 1 if a job is incomplete")
    s.add_argument("--quiet", action="store_true", help="no progress on stderr, no final line")
    s.set_defaults(func=cmd_batch)
    return s
