#!/usr/bin/env python
"""DGP settings re-tuned (issue 22): variants of :class:`solvers.settings.DgpSettings` interleaved in one process.

Each variant (:data:`VARIANTS`: a name and the fields it changes from the defaults) runs on each
case (:data:`CASES`) once per round, the variants of a case one after the other, for ``--rounds``
rounds, so the machine's drift falls on every variant alike; compare CPU within a round. Recorded
per run: boxes, CPU seconds of this process (one core: OpenBLAS and OpenMP pinned to one thread),
equilibria found (and certified) and ``complete``. The speed probe (:func:`_env.speed_probe`) runs
before and after. Results go to ``benchmarks/results/dgp-tune-s13.json`` (rewritten after every run,
so a stopped benchmark keeps what it measured; ``--append`` adds to it, each invocation a session
with its own environment and speed probe) and a Markdown table of the per-variant medians to
stdout::

    python benchmarks/bench_tune.py --rounds 3
    python benchmarks/bench_tune.py --cases berti carricato --variants default cid-whole-1 --rounds 2
    python benchmarks/bench_tune.py --append --cases carricato-signfree --variants default newton-2 --rounds 1
    python benchmarks/bench_tune.py --table         # the table of the results file's runs

``carricato-signfree`` (the sign-free all-taut set of Carricato's robot, about 1.9 M boxes) is run
in full unless ``--max-boxes`` gives it a budget; a run stopped by the budget says
``complete: false``, and its CPU for that many boxes is then no measure of a variant's whole search
(a variant that contracts more processes fewer boxes for the same progress).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import sys
import time
from pathlib import Path

# one core means one core (as bench_dgp.py): set before numpy loads
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

from _env import environment, speed_probe  # noqa: E402
from intervalcdpr.robot import load_robot  # noqa: E402
from solvers.dgp import solve_dgp  # noqa: E402
from solvers.settings import DgpSettings  # noqa: E402

#: the variants compared: name -> the DgpSettings fields that differ from the defaults of the tree
#: measured (each session of the JSON records them: ``defaults``; until issue 22's re-tuning the
#: default was ``newton_passes`` 1, the variant ``newton-1`` now)
VARIANTS: dict[str, dict] = {
    "default": {},
    "newton-1": {"newton_passes": 1},
    "hc4-1": {"hc4_passes": 1},
    "hc4-3": {"hc4_passes": 3},
    "newton-2": {"newton_passes": 2},
    "newton-3": {"newton_passes": 3},
    "newton-2-hc4-1": {"newton_passes": 2, "hc4_passes": 1},
    "newton-3-hc4-1": {"newton_passes": 3, "hc4_passes": 1},
    "cid-first-1": {"cid_variables": 1},
    "cid-whole-1": {"cid_variables": 1, "cid_contractor": "whole"},
    "cid-whole-2": {"cid_variables": 2, "cid_contractor": "whole"},
    "cid-whole-2-gain": {"cid_variables": 2, "cid_contractor": "whole", "cid_gain": 0.3},
    "cid-whole-1-newton-3": {"cid_variables": 1, "cid_contractor": "whole", "newton_passes": 3},
    "cid-whole-2-gain-newton-3": {"cid_variables": 2, "cid_contractor": "whole", "cid_gain": 0.3,
                                  "newton_passes": 3},
}

#: what every run is compared with: the defaults before issue 22's re-tuning (newton_passes 1). Each
#: run records the fields in which its settings differ from these (``changes``), the summary groups
#: runs by them (so a variant keeps its meaning when the defaults change) and gives each group's
#: CPU as a ratio to the baseline's run of the same round
BASELINE = dataclasses.replace(DgpSettings(), newton_passes=1)


def _plain(settings: DgpSettings) -> dict:
    """The fields of ``settings`` as JSON values (tuples as lists)."""
    return json.loads(json.dumps(dataclasses.asdict(settings)))


def changes(settings: DgpSettings) -> dict:
    """The fields in which ``settings`` differ from :data:`BASELINE`, as JSON values."""
    base = _plain(BASELINE)
    return {k: v for k, v in _plain(settings).items() if v != base[k]}


#: the cases: name -> (robot, solve_dgp keyword arguments)
CASES: dict[str, tuple[str, dict]] = {
    "berti": ("berti2012-ex1", {"taut": [(0, 1, 2)]}),
    "berti-7": ("berti2012-ex1", {"taut": "all"}),
    "carricato": ("carricato2012-4cable", {"taut": "all"}),
    "carricato-bounded": ("carricato2012-4cable", {"taut": [(0, 1, 2, 3)], "tension": (0, 2)}),
    "carricato-signfree": ("carricato2012-4cable", {"taut": [(0, 1, 2, 3)], "sign_free": True}),
}


def run_one(case: str, variant: str, time_limit: float) -> dict:
    """One solve of ``case`` with ``variant``'s settings: what it found and what it cost."""
    robot_name, kwargs = CASES[case]
    settings = dataclasses.replace(DgpSettings(), **VARIANTS[variant])
    robot = load_robot(robot_name)
    t0 = time.process_time()
    res = solve_dgp(robot, settings=settings, time_limit=time_limit, **kwargs)
    cpu = time.process_time() - t0
    return {"case": case, "variant": variant, "settings": VARIANTS[variant], "changes": changes(settings),
            "complete": res.complete,
            "cpu_s": cpu, "boxes": res.stats["boxes"], "equilibria": len(res.equilibria),
            "certified": sum(bool(e.certified) for e in res.equilibria),
            "undecided": len(res.undecided_boxes)}


def summary(runs: list[dict]) -> list[dict]:
    """Per case and settings (the runs' ``changes`` from :data:`BASELINE`; the variants' names that ran
    them): the median CPU, its range, the boxes (the same every round) and the median of the
    per-round CPU ratio to the baseline's run of the same round and session."""
    out = []
    key = lambda r: json.dumps(r["changes"], sort_keys=True)  # noqa: E731
    for case in dict.fromkeys(r["case"] for r in runs):
        mine = [r for r in runs if r["case"] == case]
        base = {(r["session"], r["round"]): r["cpu_s"] for r in mine if not r["changes"]}
        for k in dict.fromkeys(map(key, mine)):
            rs = [r for r in mine if key(r) == k]
            ratios = [r["cpu_s"] / base[r["session"], r["round"]] for r in rs if (r["session"], r["round"]) in base]
            out.append({"case": case, "variants": sorted({r["variant"] for r in rs}), "changes": rs[0]["changes"],
                        "rounds": len(rs), "cpu_s_median": statistics.median(r["cpu_s"] for r in rs),
                        "cpu_s_range": [min(r["cpu_s"] for r in rs), max(r["cpu_s"] for r in rs)],
                        "cpu_ratio_to_baseline_median": statistics.median(ratios) if ratios else None,
                        "boxes": sorted({r["boxes"] for r in rs}), "equilibria": sorted({r["equilibria"] for r in rs}),
                        "certified": sorted({r["certified"] for r in rs}),
                        "complete": all(r["complete"] for r in rs)})
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="*", default=["berti", "berti-7", "carricato", "carricato-signfree"],
                    choices=sorted(CASES))
    ap.add_argument("--variants", nargs="*", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--time-limit", type=float, default=900.0, help="per taut set")
    ap.add_argument("--max-boxes", type=int, help="override carricato-signfree's budget of boxes")
    ap.add_argument("--out", default=str(HERE / "results" / "dgp-tune-s13.json"))
    ap.add_argument("--append", action="store_true",
                    help="add these runs to --out's (their own environment and speed probe in 'sessions')")
    ap.add_argument("--table", action="store_true", help="print the table of --out's runs and stop")
    args = ap.parse_args(argv)
    if args.table:
        print(table(summary(json.loads(Path(args.out).read_text())["runs"])))
        return 0
    if not any(changes(dataclasses.replace(DgpSettings(), **VARIANTS[v])) == {} for v in args.variants):
        args.variants.insert(0, "newton-1")     # the ratios are to the baseline's run of the same round
    if args.max_boxes:
        CASES["carricato-signfree"][1]["max_boxes"] = args.max_boxes
    out = Path(args.out)
    session = {"environment": environment(["numba", "flint"]), "rounds": args.rounds,
               "time_limit_s": args.time_limit, "variants": args.variants,
               "defaults": _plain(DgpSettings()), "baseline": _plain(BASELINE),
               "cases": {c: {"robot": CASES[c][0], **{k: repr(v) for k, v in CASES[c][1].items()}}
                         for c in args.cases},
               "speed_probe_ms": {"start": speed_probe()}}
    doc = json.loads(out.read_text()) if args.append and out.exists() else {"sessions": [], "runs": []}
    doc["sessions"].append(session)
    at = len(doc["sessions"]) - 1
    # the first solve of a process pays one-time costs (sympy's caches, numba's kernels, which a pair of
    # cables does not all load: after a warm-up on pairs only, the first Berti all-taut solve of a
    # process took up to 0.9 s more than the same solve later), so every kind of taut set and tension
    # mode is solved once first
    solve_dgp(load_robot("berti2012-ex1"), taut=[(0, 1), (0, 1, 2)])
    carricato = load_robot("carricato2012-4cable")
    solve_dgp(carricato, taut=[(1, 2), (0, 1, 2, 3)], tension=(0, 2), max_boxes=20_000)
    solve_dgp(carricato, taut=[(0, 1, 2, 3)], max_boxes=20_000)
    solve_dgp(carricato, taut=[(0, 1, 2, 3)], sign_free=True, max_boxes=20_000)
    out.parent.mkdir(parents=True, exist_ok=True)
    for rnd in range(args.rounds):
        for case in args.cases:
            for variant in args.variants:
                doc["runs"].append({"session": at, "round": rnd, **run_one(case, variant, args.time_limit),
                                    "loadavg": list(os.getloadavg())})
                doc["summary"] = summary(doc["runs"])
                out.write_text(json.dumps(doc, indent=1, default=float))
    session["speed_probe_ms"]["end"] = speed_probe()
    out.write_text(json.dumps(doc, indent=1, default=float))
    print(table(doc["summary"]))
    return 0


def table(rows: list[dict]) -> str:
    """The Markdown table of a :func:`summary`."""
    out = ["| case | settings (from the baseline) | rounds | CPU s (median, range) | CPU / baseline (median) | boxes "
           "| equilibria (certified) | complete |", "|---|---|---|---|---|---|---|---|"]
    for s in rows:
        ratio = s["cpu_ratio_to_baseline_median"]
        what = ", ".join(f"{k} {v}" for k, v in s["changes"].items()) or "baseline (the defaults before)"
        out.append(f"| {s['case']} | {what} | {s['rounds']} | {s['cpu_s_median']:.2f} ({s['cpu_s_range'][0]:.2f}-"
                   f"{s['cpu_s_range'][1]:.2f}) | {'-' if ratio is None else f'{ratio:.2f}'} | "
                   f"{', '.join(map(str, s['boxes']))} | {s['equilibria']} ({s['certified']}) | {s['complete']} |")
    return "\n".join(out)


if __name__ == "__main__":
    raise SystemExit(main())
