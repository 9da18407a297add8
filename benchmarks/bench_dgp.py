#!/usr/bin/env python
"""The DGP benchmarks of the issue: Berti et al. Example 1 (all taut) and Carricato's 4-cable robot.

Runs, each measured in CPU seconds of this process (one core, serial backend) and boxes processed:

* ``berti``: ``berti2012-ex1``, all 3 cables taut, tensions in [0, 2], R1 point formulation
  (12 unknowns), with the DGP configuration of :func:`solvers.dgp.solve_subset`
  (``CtcHC4 & CtcEquilibrium & CtcQuadraticKrawczyk``, the equilibrium contractor for bounded tensions
  only, Smear bisection, batches of 16384) and, for comparison, the engine's generic configuration
  (``CtcFixPoint(CtcHC4 & CtcNewton)``, largest-first bisection, batches of 256) under a time limit.
  Published: 202 s (R1) / 101 s (R3), ALIAS-C++ on a 2010 laptop (i7 M620).
* ``r3``: the same problem with the R3 formulation (``--formulation r3``: 9 point unknowns, the
  three rank minors of Berti eqs 15-17, tensions recovered and proven afterwards,
  :mod:`solvers.formulation_r3`).
* ``codac``: the same R1 system solved by Codac in the same run (``benchmarks/codac_dgp.py``; needs
  ``pip install '.[bench]'``), and the ratio of CPU times.
* ``carricato``: ``carricato2012-4cable``, every taut set (15), homogeneous tensions; total time
  and the equilibria found. Published: 9 min with Bertini for the all-taut case alone.
* the settings runs (:data:`SETTING_RUNS`): one field of :class:`solvers.settings.DgpSettings` at
  several values (``dataclasses.replace(DgpSettings(), field=value)``, the others at their
  defaults), one after the other in this process, on Berti all-taut and Carricato all-taut with
  tensions in [0, 2] (docs/tuning.md says what each measured):

  - ``sweeps``: HC4 sweeps per box (``hc4_passes``) at the default against HC4's own 30;
  - ``cid``: constructive interval disjunction on 0 (the default), 1 and 2 unknowns per box
    (``cid_variables``, 3 slices);
  - ``batch``: boxes per solver batch (``batch``) at 4096, 16384 (the default) and 65536;
  - ``newton``: the last step, the quadratic Krawczyk operator (``quadratic``, the default)
    against interval Newton;
  - ``polytope``: the polytope hull of the corner linearization (``polytope_width``) off (the
    default) against on boxes under 0.2 of the domain;
  - ``multisect``, ``certify``, ``gate``: the solver's multisection of small batches
    (``multisect``), the width under which the solver runs the Krawczyk existence test
    (``certify_width``) and the quadratic Krawczyk step's gate (``newton_width``), each at its
    default against its previous value.
* ``carricato-signfree``: the same robot, all 4 cables taut, tension signs left free (homogeneous
  coordinates on the whole sphere): every real solution of the all-taut equations, certified.
  Published: 8 real solutions out of 216 complex ones (Bertini).
* ``versus``: the command line's whole process (``python -m intervalcdpr.cli dgp ...``, start-up,
  search, certification and output: user + sys CPU of the child process) of this tree against a
  previous version (``--baseline DIR``, a ``git worktree`` of an earlier commit), interleaved for
  ``--rounds`` rounds, for the commands of :data:`VERSUS_COMMANDS` (``--cases``); it records the
  ratio of each round and whether both versions gave the same boxes and equilibria. The case
  ``berti-batch`` runs ``profile_dgp_batch.py`` instead (each contractor part on Berti's largest
  batch, the same boxes alive after each part).

CPU seconds are those of one core: the benchmark sets ``OPENBLAS_NUM_THREADS=1`` (and the OpenMP
and MKL equivalents) unless they are set already.

Every run says whether it finished (``complete``); a run stopped by its time limit says so and its
time is then a lower bound. Results go to ``benchmarks/results/dgp.json`` and a Markdown table
on stdout::

    python benchmarks/bench_dgp.py                          # all runs
    python benchmarks/bench_dgp.py --only berti codac --time-limit 600
    python benchmarks/bench_dgp.py --only r3 --time-limit 600 --out benchmarks/results/dgp-r3.json
    git worktree add /tmp/base COMMIT && python benchmarks/bench_dgp.py --only versus --baseline /tmp/base \
        --cases berti carricato-signfree --rounds 3 --out benchmarks/results/dgp-versus.json
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

# One core means one core: OpenBLAS would otherwise run its small products on a second thread,
# whose spinning process_time() counts (Berti: 8.1 s CPU for 6.5 s of wall time). Set before
# numpy loads.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

from _env import environment, speed_probe  # noqa: E402
from intervalcdpr.robot import load_robot  # noqa: E402
from intervalcdpr.solver import Solver  # noqa: E402
from solvers.dgp import solve_dgp  # noqa: E402
from solvers.formulation import build  # noqa: E402
from solvers.settings import DgpSettings  # noqa: E402

CASES = HERE.parent.parent / "shared" / "cases"


def _berti_rows():
    p = CASES / "berti2012-ex1.expected.json"
    return np.array(json.loads(p.read_text())["solutions_checked_exact_geometry_4_decimals"]) if p.exists() else None


def _matched(boxes, rows, tol=1e-3):
    if rows is None:
        return None
    return int(sum(any(np.all(lo - tol <= r) and np.all(r <= hi + tol) for lo, hi in boxes) for r in rows))


def run_berti(time_limit: float, generic: bool = True) -> list[dict]:
    robot = load_robot("berti2012-ex1")
    rows = _berti_rows()
    out = []
    t0 = time.process_time()
    res = solve_dgp(robot, taut=[(0, 1, 2)], time_limit=time_limit)
    cpu = time.process_time() - t0
    out.append({"run": "berti all-taut, DGP configuration (HC4 & equilibrium & quadratic Krawczyk, Smear)",
                "complete": res.complete, "cpu_s": cpu, "boxes": res.stats["boxes"],
                "equilibria": len(res.equilibria), "certified": sum(e.certified for e in res.equilibria),
                "published_matched": _matched([(e.exist_lo, e.exist_hi) for e in res.equilibria], rows),
                "published_s": {"R1": 202, "R3": 101}})
    if not generic:
        return out
    form = build(robot, robot.lengths(), [0, 1, 2], (0, 2))
    t0 = time.process_time()
    gen = Solver(form.system, eps=1e-8, time_limit=time_limit).solve(form.lo, form.hi)
    cpu = time.process_time() - t0
    out.append({"run": "berti all-taut, engine default (CtcFixPoint(CtcHC4 & CtcNewton), largest first)",
                "complete": gen.complete, "cpu_s": cpu, "boxes": gen.stats.boxes,
                "equilibria": len(gen.solutions), "certified": sum(bool(s.certified) for s in gen.solutions),
                "published_matched": _matched([(s.exist_lo, s.exist_hi) for s in gen.solutions], rows)})
    return out


def run_berti_r3(time_limit: float) -> list[dict]:
    """The same problem with the R3 formulation (9 point unknowns, rank M <= 3 minors, tensions
    filtered in the search and recovered, proven and lifted to R1 afterwards)."""
    robot = load_robot("berti2012-ex1")
    rows = _berti_rows()
    t0 = time.process_time()
    res = solve_dgp(robot, taut=[(0, 1, 2)], time_limit=time_limit, formulation="r3")
    cpu = time.process_time() - t0
    sub = res.subsets[0]
    return [{"run": "berti all-taut, R3, ours (HC4 & tension filter & Newton on eqs 5, 6, 15-17, Smear)",
             "complete": res.complete, "cpu_s": cpu, "boxes": res.stats["boxes"],
             "r3_zeros": sub.solutions, "equilibria": len(res.equilibria),
             "certified": sum(e.certified for e in res.equilibria),
             "published_matched": _matched([(e.exist_lo, e.exist_hi) for e in res.equilibria], rows),
             "published_s": {"R1": 202, "R3": 101}}]


def run_codac(time_limit: float, ours_cpu: float | None) -> list[dict]:
    try:
        from codac_dgp import solve_with_codac
    except ImportError as exc:
        return [{"run": "berti all-taut, Codac", "skipped": f"codac not available ({exc}); pip install '.[bench]'"}]
    robot = load_robot("berti2012-ex1")
    form = build(robot, robot.lengths(), [0, 1, 2], (0, 2))
    r = solve_with_codac(form.system.equations, form.system.symbols, form.lo, form.hi, time_limit=time_limit)
    rows = _berti_rows()
    sols = [np.asarray(s, float) for s in r.get("solutions", [])]
    matched = None if rows is None else int(sum(any(np.max(np.abs(s - q)) < 1e-2 for s in sols) for q in rows))
    return [{"run": f"berti all-taut, Codac ({r.get('config', '')})", "complete": r["complete"],
             "cpu_s": r["cpu_s"], "boxes": r["boxes"], "equilibria": len(sols), "published_matched": matched,
             "codac_over_ours": (r["cpu_s"] / ours_cpu) if ours_cpu else None}]


def run_carricato(time_limit: float) -> list[dict]:
    robot = load_robot("carricato2012-4cable")
    t0 = time.process_time()
    res = solve_dgp(robot, taut="all", time_limit=time_limit)
    cpu = time.process_time() - t0
    subsets = [{"taut": [i + 1 for i in r.taut], "complete": r.complete, "boxes": r.boxes,
                "equilibria": r.accepted, "time_s": r.time} for r in res.subsets]
    return [{"run": "carricato 4-cable, all 15 taut sets", "complete": res.complete, "cpu_s": cpu,
             "boxes": res.stats["boxes"], "equilibria": len(res.equilibria),
             "certified": sum(bool(e.certified) for e in res.equilibria),
             "stable": sum(e.stable is True for e in res.equilibria),
             "taut_sets": [[i + 1 for i in e.taut] for e in res.equilibria],
             "published": "3 equilibria (2 all-taut unstable, {1,3} stable); Bertini 9 min for all-taut alone",
             "subsets": subsets}]


def _setting_runs(time_limit: float, name: str, values, label: str) -> list[dict]:
    """Berti and Carricato all-taut (tensions in [0, 2]) with the :class:`DgpSettings` field ``name``
    set to each value in turn (the other fields at their defaults), one after the other in this
    process; ``label`` formats a value for the run's name."""
    out = []
    # the first solve of a process pays one-time costs (sympy's caches, compiling float functions):
    # a small warm-up solve goes first so that every value is measured on the same terms
    solve_dgp(load_robot("carricato2012-4cable"), taut=[(1, 2)], tension=(0, 2), time_limit=time_limit)
    for robot_name, taut in (("berti2012-ex1", (0, 1, 2)), ("carricato2012-4cable", (0, 1, 2, 3))):
        robot = load_robot(robot_name)
        for v in values:
            settings = dataclasses.replace(DgpSettings(), **{name: v})
            t0 = time.process_time()
            res = solve_dgp(robot, taut=[taut], tension=(0, 2), time_limit=time_limit, settings=settings)
            out.append({"run": f"{robot_name} all-taut, tensions in [0, 2], {label.format(v)}",
                        "complete": res.complete, "cpu_s": time.process_time() - t0,
                        "boxes": res.stats["boxes"], "equilibria": len(res.equilibria),
                        "certified": sum(bool(e.certified) for e in res.equilibria)})
    return out


#: the ``--only`` runs that compare one DgpSettings field's values: name -> (field, values, label)
SETTING_RUNS = {
    "sweeps": ("hc4_passes", (DgpSettings().hc4_passes, 30), "{} HC4 sweeps per box"),
    "cid": ("cid_variables", (0, 1, 2), "CID on {} unknowns per box"),
    "batch": ("batch", (4096, 16384, 65536), "batches of {} boxes"),
    "newton": ("quadratic", (True, False), "quadratic Krawczyk as the last step (else interval Newton): {}"),
    "polytope": ("polytope_width", (0.0, 0.2), "polytope hull on boxes under {} of the domain (0: off)"),
    "multisect": ("multisect", (DgpSettings().multisect, 0),
                  "small batches cut into up to 16 pieces per box up to {} boxes (0: plain bisection)"),
    "certify": ("certify_width", (DgpSettings().certify_width, 0.05),
                "Krawczyk existence test on boxes under {} of the domain"),
    "gate": ("newton_width", (DgpSettings().newton_width, 0.2),
             "quadratic Krawczyk step on boxes whose points are under {} of the domain"),
}


def run_carricato_signfree(time_limit: float) -> list[dict]:
    robot = load_robot("carricato2012-4cable")
    t0 = time.process_time()
    res = solve_dgp(robot, taut=[(0, 1, 2, 3)], sign_free=True, time_limit=time_limit)
    cpu = time.process_time() - t0
    eqs = res.equilibria
    return [{"run": "carricato 4-cable, all taut, tension signs free", "complete": res.complete, "cpu_s": cpu,
             "boxes": res.stats["boxes"], "equilibria": len(eqs), "certified": sum(bool(e.certified) for e in eqs),
             "nonnegative": sum(bool(min(e.tensions) >= 0) for e in eqs),
             "undecided": len(res.undecided_boxes),
             "solutions": [{"com": list(map(float, e.com)), "tensions": list(map(float, e.tensions))} for e in eqs],
             "published": "8 real solutions (216 complex), 2 with nonnegative tensions"}]


#: the whole-process commands of ``--only versus`` (``intervalcdpr`` and its arguments)
VERSUS_COMMANDS = {
    "berti": ["dgp", "berti2012-ex1", "--taut", "1,2,3"],
    "carricato-signfree": ["dgp", "carricato2012-4cable", "--taut", "1,2,3,4", "--sign-free", "--backend", "serial"],
    "berti-batch": None,        # benchmarks/profile_dgp_batch.py: the contractor's parts on one batch
}


def _batch_process(tree: Path, out: Path) -> dict:
    """``profile_dgp_batch.py`` with the package of ``tree``: CPU per contractor part on Berti's
    largest batch, and the process's own CPU."""
    import resource
    import subprocess

    env = dict(os.environ, PYTHONPATH=str(tree))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.run([sys.executable, str(HERE / "profile_dgp_batch.py"), "--out", str(out)], cwd=tree, env=env,
                          capture_output=True, text=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        return {"tree": str(tree), "error": proc.stderr.strip().splitlines()[-1:]}
    doc = json.loads(out.read_text())
    return {"tree": str(tree), "cpu_s": doc["total_ms"] / 1e3, "boxes": doc["search_boxes"], "complete": True,
            "process_cpu_s": (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime),
            "largest_batch": doc["largest_batch"], "parts": doc["parts"],
            "solutions": [p["alive_after"] for p in doc["parts"]], "certified": None, "undecided": None,
            "equilibria": None}


def _cli_process(tree: Path, args: list[str], out: Path) -> dict:
    """One ``python -m intervalcdpr.cli ARGS --json OUT`` run with the package of ``tree``:
    whole-process CPU (user + sys of the child), wall time, and what the answer holds."""
    import resource
    import subprocess

    env = dict(os.environ, PYTHONPATH=str(tree))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "intervalcdpr.cli", *args, "--json", str(out)], cwd=tree, env=env,
                          capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        return {"tree": str(tree), "error": proc.stderr.strip().splitlines()[-1:]}
    doc = json.loads(out.read_text())
    eqs = doc["equilibria"]
    return {"tree": str(tree), "cpu_s": (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime),
            "wall_s": wall, "solve_s": doc["stats"]["time_s"], "boxes": doc["stats"]["boxes"],
            "complete": doc["complete"], "equilibria": len(eqs), "certified": sum(bool(e["certified"]) for e in eqs),
            "undecided": len(doc["undecided"]),
            "solutions": sorted([round(float(v), 6) for v in e["com"]] for e in eqs)}


def run_versus(baseline: Path, cases: list[str], rounds: int) -> list[dict]:
    """The CLI's whole process, this tree against ``baseline`` (e.g. ``git worktree add /tmp/base
    COMMIT``), interleaved for ``rounds`` rounds: CPU ratios this / baseline per round, and whether
    both found the same equilibria with the same boxes."""
    import tempfile

    this = HERE.parent
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for case in cases:
            runs = []
            for r in range(rounds):
                for label, tree in (("baseline", baseline), ("this", this)):
                    at = Path(tmp) / f"{case}-{label}-{r}.json"
                    rec = _batch_process(tree, at) if case == "berti-batch" else _cli_process(tree, VERSUS_COMMANDS[case], at)
                    runs.append({"round": r, "which": label, **rec})
            base = [x for x in runs if x["which"] == "baseline" and "cpu_s" in x]
            mine = [x for x in runs if x["which"] == "this" and "cpu_s" in x]
            ratios = [m["cpu_s"] / b["cpu_s"] for b, m in zip(base, mine)]
            same = bool(base and mine) and all(
                (m["boxes"], m["solutions"], m["certified"], m["complete"], m["undecided"])
                == (b["boxes"], b["solutions"], b["certified"], b["complete"], b["undecided"]) for b, m in zip(base, mine))
            what = ("the DGP contractor on Berti's largest batch (profile_dgp_batch.py), CPU of its parts"
                    if case == "berti-batch" else f"intervalcdpr {' '.join(VERSUS_COMMANDS[case])}, whole process")
            out.append({"run": f"versus {case}: {what}",
                        "baseline": str(baseline), "rounds": runs, "cpu_ratio_this_over_baseline": ratios,
                        "identical_results": same, "complete": all(x.get("complete") for x in runs),
                        "cpu_s": min(m["cpu_s"] for m in mine) if mine else None,
                        "boxes": mine[0]["boxes"] if mine else None,
                        "equilibria": mine[0]["equilibria"] if mine else None,
                        "certified": mine[0]["certified"] if mine else None})
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", default=["berti", "r3", "codac", "carricato"])
    ap.add_argument("--time-limit", type=float, default=900.0, help="per run (per taut set for carricato)")
    ap.add_argument("--out", default=str(HERE / "results" / "dgp.json"))
    ap.add_argument("--baseline", type=Path, help="versus: the tree of the previous version (a git worktree)")
    ap.add_argument("--cases", nargs="*", default=["berti"], choices=sorted(VERSUS_COMMANDS),
                    help="versus: the commands compared")
    ap.add_argument("--rounds", type=int, default=3, help="versus: interleaved rounds")
    args = ap.parse_args(argv)
    if "versus" in args.only and args.baseline is None:
        ap.error("--only versus needs --baseline DIR (e.g. git worktree add /tmp/base COMMIT)")
    probe_start = speed_probe()
    results = []
    ours = None
    if "berti" in args.only or "codac" in args.only:
        # the Codac ratio needs our time on the same problem in the same run
        results += run_berti(args.time_limit, generic="berti" in args.only)
        ours = results[0]["cpu_s"] if results[0]["complete"] else None
    if "r3" in args.only:
        results += run_berti_r3(args.time_limit)
    if "codac" in args.only:
        results += run_codac(args.time_limit, ours)
    if "carricato" in args.only:
        results += run_carricato(args.time_limit)
    for name, (field, values, label) in SETTING_RUNS.items():
        if name in args.only:
            results += _setting_runs(args.time_limit, field, values, label)
    if "carricato-signfree" in args.only:
        results += run_carricato_signfree(args.time_limit)
    if "versus" in args.only:
        results += run_versus(args.baseline.resolve(), args.cases, args.rounds)
    doc = {"environment": environment(["sympy", "flint", "codac"]), "time_limit_s": args.time_limit,
           "speed_probe_ms": {"start": probe_start, "end": speed_probe()}, "results": results}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(doc, indent=1, default=float))
    print("| run | complete | CPU s | boxes | equilibria (certified) | published rows matched |")
    print("|---|---|---|---|---|---|")
    for r in results:
        if "skipped" in r:
            print(f"| {r['run']} | skipped: {r['skipped']} | | | | |")
            continue
        print(f"| {r['run']} | {r['complete']} | {r['cpu_s']:.1f} | {r['boxes']} | "
              f"{r['equilibria']} ({r.get('certified', '-')}) | {r.get('published_matched', '-')} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
