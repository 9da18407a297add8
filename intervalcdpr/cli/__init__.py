"""The ``intervalcdpr`` command: a thin layer over the engine, ``solvers`` and ``certify``.

The only module tree that imports every layer. Each subcommand lives in its own
module (``basic``, ``dgp``, ``wfw``, ``sensitivity``, ``batch``) and builds the
analysis's job object from its arguments; the library validates and raises
:class:`~intervalcdpr.errors.InputError`, which this module prints.

Exit status: 0 success, 1 a check failed (e.g. a run that is not complete when
``--require-complete`` is given), 2 bad input (one line on stderr naming the
field). Outputs are written to a temporary file and renamed, never half-written.
"""
from __future__ import annotations

import argparse
import re
import sys

from .. import __version__
from ..allocator import keep_freed_memory
from ..blas import limit_threads_before_numpy
from ..errors import InputError
from .options import check_run_options
from .progress import ProgressBar  # noqa: F401  (re-exported for notebooks and tests)

UsageError = InputError   # alias for one release: the CLI's former error class

__all__ = ["main", "build_parser", "UsageError", "ProgressBar"]


class Parser(argparse.ArgumentParser):
    """argparse with its own errors raised as one-line :class:`InputError` (exit 2)."""

    def error(self, message):
        raise InputError(f"{self.prog}: {message}")


_Parser = Parser   # alias for one release


def build_parser() -> argparse.ArgumentParser:
    from . import basic, batch, dgp, ik, sensitivity, servo, wfw

    p = Parser(prog="intervalcdpr", description="Certified analysis of cable-driven parallel robots by interval arithmetic.",
               epilog="Example: intervalcdpr dgp berti2012-ex1 --json out.json")
    p.add_argument("--version", action="version", version=f"intervalcdpr {__version__}")
    sub = p.add_subparsers(dest="command", parser_class=Parser)
    basic.add_parsers(sub)
    dgp.add_parser(sub)
    ik.add_parser(sub)
    wfw.add_parser(sub)
    sensitivity.add_parser(sub)
    batch.add_parser(sub)
    servo.add_parser(sub)
    return p


def _join_negative_values(argv: list[str]) -> list[str]:
    """``--tension -1,5`` -> ``--tension=-1,5``: argparse would read ``-1,5`` as an option."""
    out: list[str] = []
    for tok in argv:
        if (out and out[-1].startswith("--") and "=" not in out[-1] and re.match(r"^-[0-9.]", tok)):
            out[-1] = f"{out[-1]}={tok}"
        else:
            out.append(tok)
    return out


def _without_cache(args) -> int:
    """The command with the disk cache off (``--no-cache``), the environment restored afterwards."""
    import os

    from ..cache import CACHE_ENV

    before = os.environ.get(CACHE_ENV)
    os.environ[CACHE_ENV] = "off"
    try:
        return _run(args)
    finally:
        if before is None:
            os.environ.pop(CACHE_ENV, None)
        else:
            os.environ[CACHE_ENV] = before


def _run(args) -> int:
    """The subcommand of ``args`` (with its Dask connection for ``--backend dask``)."""
    if getattr(args, "backend", None) == "dask":
        # one connection for the whole command, made (or refused) before any computation
        from ..parallel import connect

        args.client = connect(args.scheduler, args.connect_timeout)
        try:
            return args.func(args)
        finally:
            args.client.close()
    return args.func(args)


def main(argv=None) -> int:
    # one BLAS thread unless the environment says otherwise, before numpy is loaded (intervalcdpr.blas)
    limit_threads_before_numpy()
    keep_freed_memory()         # numpy temporaries reused, not mapped again (intervalcdpr.allocator)
    parser = build_parser()
    try:
        args = parser.parse_args(_join_negative_values(list(sys.argv[1:] if argv is None else argv)))
        if not getattr(args, "command", None):
            parser.print_help()
            return 0
        check_run_options(args)
        if getattr(args, "no_cache", False):
            return _without_cache(args)
        return _run(args)
    except InputError as exc:
        print(f"intervalcdpr: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("intervalcdpr: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into head & co.
        sys.stderr.close()
        return 0
