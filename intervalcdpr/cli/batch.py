"""``intervalcdpr batch MANIFEST.toml``: many certification jobs (:mod:`certify.batch`), resumable."""
from __future__ import annotations

import sys

from .options import add_connect_timeout, check_outputs, check_run_options
from .progress import ProgressBar


def _report(msg: str) -> None:
    sys.stderr.write(f"batch: {msg}\n")
    sys.stderr.flush()


def cmd_batch(args) -> int:
    from certify.batch import run_batch

    check_run_options(args)
    check_outputs(args, dirs=("out",))
    records = run_batch(args.manifest, args.out, args.backend, args.jobs, args.scheduler,
                        client=getattr(args, "client", None), force=args.force,
                        thumbnails=args.thumbnails, report=None if args.quiet else _report,
                        progress=lambda label: ProgressBar(label, args.quiet))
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
        description="Run dgp, wfw and sensitivity jobs listed in a TOML manifest (format: docs/batch.md "
                    "and examples/batch-example.toml). Each finished job is written at once; "
                    "a rerun skips the jobs already done.",
        epilog="Example: intervalcdpr batch examples/batch-example.toml --backend loky --jobs 2")
    s.add_argument("manifest", help="the manifest (.toml)")
    s.add_argument("--out", metavar="DIR", help="output folder (default: MANIFEST-STEM-results next to the manifest)")
    s.add_argument("--jobs", type=int, default=2, metavar="N", help="jobs run at once (loky; default 2)")
    s.add_argument("--backend", default="serial", choices=["serial", "loky", "dask"],
                   help="serial (default), loky (joblib processes) or dask (with --scheduler); one job per worker")
    s.add_argument("--scheduler", metavar="ADDR", help="Dask scheduler address, e.g. tcp://10.0.0.1:8786")
    add_connect_timeout(s)
    s.add_argument("--force", action="store_true", help="rerun every job, even those already done")
    s.add_argument("--thumbnails", action="store_true", help="draw a PNG per job (paving, or equilibria for dgp), linked from summary.md")
    s.add_argument("--require-complete", action="store_true", help="exit 1 if a job is incomplete")
    s.add_argument("--quiet", action="store_true", help="no progress on stderr, no final line")
    s.set_defaults(func=cmd_batch)
    return s
