"""Helpers shared by the subcommands: number lists, JSON output, the run options (backend, budgets)."""
from __future__ import annotations

import json
import math

from ..errors import InputError


def floats(text: str, what: str) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise InputError(f"{what}: expected comma-separated numbers, got {text!r}") from None
    for v in vals:
        if not math.isfinite(v):
            raise InputError(f"{what}: {v} is not a finite number")
    return vals


def write_json(path: str, data: dict) -> None:
    from ..atomic import atomic_write_text
    from ..jsonio import json_default as _json_default

    atomic_write_text(path, json.dumps(data, indent=2, default=_json_default))


def add_run_options(s) -> None:
    s.add_argument("--jobs", type=int, default=2, metavar="N",
                   help="worker processes with --backend loky (default 2; serial runs use one)")
    s.add_argument("--backend", default="serial", choices=["serial", "loky", "dask"],
                   help="serial (default), loky (joblib processes) or dask (with --scheduler)")
    s.add_argument("--scheduler", metavar="ADDR", help="Dask scheduler address, e.g. tcp://10.0.0.1:8786")
    s.add_argument("--time-limit", type=float, metavar="S", help="stop after S seconds (result: complete false)")
    s.add_argument("--max-boxes", type=int, metavar="N", help="stop after N boxes (result: complete false)")
    add_connect_timeout(s)
    s.add_argument("--no-cache", action="store_true",
                   help="do not read or write the disk cache of compiled Jacobians (intervalcdpr.cache; "
                        "the folder is $INTERVALCDPR_CACHE_DIR, else $XDG_CACHE_HOME/intervalcdpr)")
    s.add_argument("--quiet", action="store_true", help="no table, no progress bar")


def add_connect_timeout(s) -> None:
    s.add_argument("--connect-timeout", type=float, default=10.0, metavar="S",
                   help="with --backend dask: give up connecting to the scheduler after S seconds (default 10)")


def check_run_options(args) -> None:
    """The run options shared by the analyses (workers, backend, budgets), checked before any work."""
    if getattr(args, "jobs", None) is not None and args.jobs < 1:
        raise InputError("--jobs: must be at least 1")
    if getattr(args, "backend", None) == "dask" and not getattr(args, "scheduler", None):
        raise InputError("--backend dask: give the cluster with --scheduler ADDR")
    if getattr(args, "scheduler", None) is not None:
        from ..parallel import check_scheduler_address

        try:
            check_scheduler_address(args.scheduler)
        except InputError as exc:
            raise InputError("--" + str(exc)) from None
    timeout = getattr(args, "connect_timeout", None)
    if timeout is not None and not (0 < timeout <= 3600):
        raise InputError(f"--connect-timeout: expected seconds in (0, 3600], got {timeout}")
    if getattr(args, "time_limit", None) is not None and not (args.time_limit > 0):
        raise InputError("--time-limit: must be positive")
    if getattr(args, "max_boxes", None) is not None and args.max_boxes < 1:
        raise InputError("--max-boxes: must be at least 1")


def check_outputs(args, pictures=(), npz=(), files=(), dirs=()) -> None:
    """Validate the output options of ``args`` (attribute names) before any work: pictures by
    extension, ``.npz`` pavings (whose JSON sidecar is written beside them), plain files, folders."""
    import os

    from ..outputs import PICTURE_SUFFIXES, check_distinct, check_output_dir, check_output_file

    named = {}

    def opt(attr):
        return "--" + attr.replace("_", "-")

    for attr in pictures:
        if getattr(args, attr, None) is not None:
            check_output_file(getattr(args, attr), opt(attr), PICTURE_SUFFIXES)
            named[opt(attr)] = getattr(args, attr)
    for attr in npz:
        if getattr(args, attr, None) is not None:
            path = getattr(args, attr)
            check_output_file(path, opt(attr), (".npz",))
            sidecar = os.path.splitext(path)[0] + ".json"
            check_output_file(sidecar, f"{opt(attr)} (its sidecar)")
            named[opt(attr)], named[f"{opt(attr)} (its sidecar)"] = path, sidecar
    for attr in files:
        if getattr(args, attr, None) is not None:
            check_output_file(getattr(args, attr), opt(attr))
            named[opt(attr)] = getattr(args, attr)
    for attr in dirs:
        if getattr(args, attr, None) is not None:
            check_output_dir(getattr(args, attr), opt(attr))
    check_distinct(named)


def run_with_progress(run, args, label: str, *positional):
    """``run(*positional, ...)`` with the run options of ``args`` (backend, workers, Dask client,
    budgets, checkpoint) and a progress bar named ``label``; a problem with the checkpoint folder is
    reported under ``--checkpoint``."""
    from .progress import ProgressBar

    bar = ProgressBar(label, args.quiet)
    try:
        return run(*positional, backend=args.backend, n_jobs=args.jobs, scheduler=args.scheduler,
                   client=getattr(args, "client", None), time_limit=args.time_limit, progress=bar,
                   checkpoint=args.checkpoint, max_boxes=args.max_boxes)
    except ValueError as exc:
        if str(exc).startswith("checkpoint "):
            raise InputError(f"--checkpoint: {exc}") from None
        raise
    finally:
        bar.done()
