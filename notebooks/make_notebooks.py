#!/usr/bin/env python
"""Write the research notebooks of this folder (without outputs) with nbformat.

The committed ``.ipynb`` files are what counts; this script only keeps them
consistent. Run it from anywhere::

    python notebooks/make_notebooks.py

Every notebook reads ``INTERVALCDPR_NB_FAST`` (``1``: coarse settings, short
time limits; used by ``tests/test_notebooks.py``), ``INTERVALCDPR_CASES`` (the
folder of the ``*.expected.json`` files, default ``../../shared/cases``
relative to this folder) and ``INTERVALCDPR_NB_OUT`` (where the figures are
written, default a fresh temporary folder).
"""
from __future__ import annotations

import pathlib

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

HERE = pathlib.Path(__file__).resolve().parent

SETTINGS = '''\
FAST = os.environ.get("INTERVALCDPR_NB_FAST", "0") not in ("", "0")
CASES = pathlib.Path(os.environ.get("INTERVALCDPR_CASES", "../../shared/cases"))
OUT = pathlib.Path(os.environ.get("INTERVALCDPR_NB_OUT") or tempfile.mkdtemp(prefix="intervalcdpr-nb-"))
'''

SWITCH = ("Settings: `INTERVALCDPR_NB_FAST=1` selects the small settings (used by the test "
          "`tests/test_notebooks.py`); unset, the notebook uses the real settings. "
          "`INTERVALCDPR_CASES` is the folder of the expected-result files (default `../../shared/cases`), "
          "`INTERVALCDPR_NB_OUT` the folder for the figures (default: a new temporary folder).")


def notebook(cells) -> nbformat.NotebookNode:
    nb = new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3 (ipykernel)", "language": "python"}
    nb.metadata["language_info"] = {"name": "python"}
    for k, (kind, text) in enumerate(cells):
        cell = new_markdown_cell(text) if kind == "md" else new_code_cell(text)
        cell["id"] = f"cell-{k:02d}"
        nb.cells.append(cell)
    nbformat.validate(nb)
    return nb


# ---------------------------------------------------------------------------
# 1. Berti, Merlet, Carricato 2012, Example 1
# ---------------------------------------------------------------------------

BERTI = [
    ("md", """\
# Berti, Merlet, Carricato (CableCon 2012), Example 1: every equilibrium of a 3-cable robot

A platform (equilateral triangle of side √2) hangs from 3 cables of given lengths (7.5, 10, 9.5);
the direct geometrico-static problem (DGP) asks for **every** equilibrium pose. The published
Table 1 lists 6 equilibria with all cables taut and tensions in [0, 2]; Table 3 and the expected
file say only one of them (row 4) is stable, and that no equilibrium has a slack cable.

This notebook prints the published table, re-certifies its rows with this package (Krawczyk
existence box and the stability verdict from the reduced Hessian), then runs the complete solver
`solvers.dgp.solve_dgp` over every taut set and prints what it proved. A run stopped by its time
limit says `complete: false`; nothing it did not prove is reported as proven.

""" + SWITCH),
    ("code", '''\
import json
import os
import pathlib
import tempfile

import numpy as np
from IPython.display import Image, display

from intervalcdpr.certificate import root_certificate, verify
from intervalcdpr.cli.dgp import format_dgp_table
from intervalcdpr.krawczyk import inflate, newton_polish
from intervalcdpr.plotting import plot_equilibria, plot_robot
from intervalcdpr.robot import load_robot
from solvers.dgp import solve_dgp
from solvers.formulation import build
from solvers.stability import stability

''' + SETTINGS + '''
# fast: 2 s per taut set (the all-taut and one 2-cable set then stop on time: complete: false);
# full: no time limit, 2 loky workers (the README measured > 1100 s for the all-taut set alone)
TIME_LIMIT = 2.0 if FAST else None
BACKEND, N_JOBS = ("serial", 1) if FAST else ("loky", 2)
EPS = 1e-8
print(f"fast mode: {FAST}; time limit per taut set: {TIME_LIMIT} s; backend {BACKEND} ({N_JOBS} jobs); "
      f"eps {EPS:g}; figures in {OUT}")'''),
    ("md", "## The robot"),
    ("code", '''\
robot = load_robot("berti2012-ex1")
print(robot.describe())
plot_robot(robot, str(OUT / "berti-robot.png"))
display(Image(str(OUT / "berti-robot.png")))'''),
    ("md", """\
## The published result (expected file)

Unknowns `x1 y1 z1 x2 y2 z2 x3 y3 z3` (platform anchors B_i in the base frame) and `tau1 tau2 tau3`;
rows as re-checked with the exact √2 geometry (4 decimals)."""),
    ("code", '''\
expected = json.loads((CASES / "berti2012-ex1.expected.json").read_text())
rows = np.array(expected["solutions_checked_exact_geometry_4_decimals"])
stable_rows = expected["stability_checked"]["stable_rows"]
print(expected["source"])
print(expected["problem"])
print()
print("row " + " ".join(f"{v:>8s}" for v in "x1 y1 z1 x2 y2 z2 x3 y3 z3 tau1 tau2 tau3".split()) + "  stability")
for k, row in enumerate(rows, 1):
    print(f"{k:3d} " + " ".join(f"{v:8.4f}" for v in row) + f"  {'stable' if k in stable_rows else 'unstable'}")
print()
print("complete enumeration (homotopy continuation):", expected["complete_enumeration_checked"])'''),
    ("md", """\
## The published rows, certified by this package

Each row is polished by Newton on the point formulation (`solvers.formulation.build`, tensions in
[0, 2]), enclosed in a Krawczyk existence box (`intervalcdpr.krawczyk.inflate`), and given the
certified stability verdict of `solvers.stability.stability` over that box (True / False only
when proven, None otherwise). This part does not depend on the fast switch."""),
    ("code", '''\
form = build(robot, tension=(0, 2))
print(f"variables {form.names}; search box lo {form.lo.tolist()}, hi {form.hi.tolist()}")
print()
print("row  max |x - published|  existence box width  stable (certified)  reduced-Hessian eigenvalues (float)")
for k, row in enumerate(rows, 1):
    root = inflate(form.system, newton_polish(form.system, row))[0]
    st = stability(form, root.exist_lo, root.exist_hi)
    print(f"{k:3d}  {np.max(np.abs(root.x - row)):19.2e}  {np.max(root.exist_hi - root.exist_lo):19.1e}  "
          f"{str(st.stable):18s}  {np.round(st.eigenvalues, 4).tolist()}")'''),
    ("md", """\
## The complete solve: every taut set

`solve_dgp(robot, taut="all")`: 7 taut sets (3 single-cable families in closed form, 3 pairs,
the all-taut set), tensions in [0, 2] from the robot file. Each taut set reports whether its
search finished (`complete`), the certified equilibria and the undecided boxes."""),
    ("code", '''\
res = solve_dgp(robot, taut="all", eps=EPS, backend=BACKEND, n_jobs=N_JOBS, time_limit=TIME_LIMIT)
print(format_dgp_table(res))'''),
    ("code", '''\
print(f"{'taut':10s} {'status':10s} {'complete':8s} {'solutions':>9s} {'equilibria':>10s} {'undecided':>9s} "
      f"{'boxes':>8s} {'time (s)':>9s}  tensions")
for s in res.subsets:
    d = s.to_dict()
    print(f"{','.join(map(str, d['taut'])):10s} {d['status']:10s} {str(d['complete']).lower():8s} "
          f"{d['solutions']:9d} {d['equilibria']:10d} {d['undecided']:9d} {d['boxes']:8d} {d['time_s']:9.2f}  "
          f"{d['tension_mode']}")'''),
    ("md", """\
### Equilibria found, in the variables of the published table

Compare with the published rows above (the order of the solver's output is not the table's)."""),
    ("code", '''\
print("taut  " + " ".join(f"{v:>8s}" for v in "x1 y1 z1 x2 y2 z2 x3 y3 z3 tau1 tau2 tau3".split())
      + "  stable  certified (arb)")
for e in res.equilibria:
    print(f"{','.join(str(i + 1) for i in e.taut):5s} " + " ".join(f"{v:8.4f}" for v in e.points.reshape(-1))
          + " " + " ".join(f"{v:8.4f}" for v in e.tensions) + f"  {str(e.stable):6s}  {e.certified}")
print()
print(f"equilibria found: {len(res.equilibria)} (published: {len(rows)}, stable: {len(stable_rows)}); "
      f"complete: {str(res.complete).lower()}; undecided boxes: {len(res.undecided_boxes)}; "
      f"boxes: {res.stats['boxes']}; time {res.stats['time_s']:.1f} s")'''),
    ("md", "### Picture (taut cables solid, slack dashed) and the arb re-check of the certificate"),
    ("code", '''\
plot_equilibria(robot, res, str(OUT / "berti-equilibria.png"))
display(Image(str(OUT / "berti-equilibria.png")))
check = verify(root_certificate(res.certificate_problems, {"robot": res.robot, "complete": res.complete}))
print("\\n".join(check.lines))'''),
]


# ---------------------------------------------------------------------------
# 2. Carricato & Abbasnejad 2012, 4 cables
# ---------------------------------------------------------------------------

CARRICATO = [
    ("md", """\
# Carricato & Abbasnejad (CableCon 2012): the 4-cable under-constrained robot

A rigid body hangs from 4 cables of lengths 6, 7, 8, 9 (Table 2 robot, unit load at the centre
of mass G). With all 4 cables taut the equations have 216 complex solutions, 8 real, 2 with
non-negative tensions, and both are unstable (Table 3). The only feasible rest pose has cables 1
and 3 taut and cables 2 and 4 slack, and it is stable. No single-cable family is admissible.

This notebook prints the published result and runs `solvers.dgp.solve_dgp`: closed-form
single-cable families, then the taut sets with the certified branch-and-prune solver (tensions
unbounded, in homogeneous coordinates), slack cables proven slack, stability from the reduced
Hessian. A run stopped by its time limit says `complete: false`.

""" + SWITCH),
    ("code", '''\
import json
import os
import pathlib
import tempfile

from IPython.display import Image, display

from intervalcdpr.certificate import root_certificate, verify
from intervalcdpr.cli.dgp import format_dgp_table
from intervalcdpr.plotting import plot_equilibria, plot_robot
from intervalcdpr.robot import load_robot
from solvers.dgp import solve_dgp

''' + SETTINGS + '''
# fast: the 4 single-cable families (closed form), the published rest pose's set {1, 3} and the
# all-taut set, 2 s each (the last two stop on time: complete: false); full: all 15 taut sets,
# no time limit, 2 loky workers
TAUT = [(0,), (1,), (2,), (3,), (0, 2), (0, 1, 2, 3)] if FAST else "all"
TIME_LIMIT = 2.0 if FAST else None
BACKEND, N_JOBS = ("serial", 1) if FAST else ("loky", 2)
EPS = 1e-8
print(f"fast mode: {FAST}; taut sets (0-based): {TAUT}; time limit per taut set: {TIME_LIMIT} s; "
      f"backend {BACKEND} ({N_JOBS} jobs); eps {EPS:g}; figures in {OUT}")'''),
    ("md", "## The robot"),
    ("code", '''\
robot = load_robot("carricato2012-4cable")
print(robot.describe())
plot_robot(robot, str(OUT / "carricato-robot.png"))
display(Image(str(OUT / "carricato-robot.png")))'''),
    ("md", """\
## The published result (expected file)

Pose: `x` = position of G in the base frame, `e` = Rodrigues parameters
(`R = I + 2 (S + S S) / (1 + |e|^2)`, `S = skew(e)`), z downward."""),
    ("code", '''\
expected = json.loads((CASES / "carricato2012-4cable.expected.json").read_text())
print(expected["source"])
print(f"all taut: {expected['complex_solutions_all_taut']} complex solutions, "
      f"{expected['real_solutions_all_taut']} real, "
      f"{expected['real_solutions_all_taut_with_nonnegative_tensions']} with non-negative tensions")
print()
print(f"{'taut':8s} {'x (G)':>30s} {'e (Rodrigues)':>33s} {'tau':>36s}  stable")
for q in expected["equilibria_with_nonnegative_tensions"]:
    print(f"{','.join(map(str, q['taut'])):8s} " + " ".join(f"{v:9.5f}" for v in q["x"]) + "  "
          + " ".join(f"{v:10.5f}" for v in q["e"]) + "  " + " ".join(f"{v:8.5f}" for v in q["tau"])
          + f"  {q['stable']}")
print()
print(expected["note"])
print()
for key, value in expected["complete_enumeration_checked"].items():
    print(f"{key}: {value}")'''),
    ("md", """\
## The solve

Single-cable families first (closed form: the platform hangs below or balances above the cable's
exit point and turns freely about the vertical; a family is reported only on the arcs of the
rotation angle where every other cable is proven slack), then the taut sets with 2 or more cables."""),
    ("code", '''\
res = solve_dgp(robot, taut=TAUT, eps=EPS, backend=BACKEND, n_jobs=N_JOBS, time_limit=TIME_LIMIT)
print(format_dgp_table(res))'''),
    ("code", '''\
print(f"{'taut':10s} {'status':10s} {'complete':8s} {'solutions':>9s} {'equilibria':>10s} {'undecided':>9s} "
      f"{'boxes':>8s} {'time (s)':>9s}  tensions")
for s in res.subsets:
    d = s.to_dict()
    print(f"{','.join(map(str, d['taut'])):10s} {d['status']:10s} {str(d['complete']).lower():8s} "
          f"{d['solutions']:9d} {d['equilibria']:10d} {d['undecided']:9d} {d['boxes']:8d} {d['time_s']:9.2f}  "
          f"{d['tension_mode']}")'''),
    ("md", """\
### Equilibria and families found

G and the tensions compare directly with the published `x` and `tau`; the orientation is printed
as the rotation matrix (the package gives no Rodrigues parameters)."""),
    ("code", '''\
for e in res.equilibria:
    d = e.to_dict()
    print(f"taut {d['taut']}{' (family)' if e.family else ''}: G = {[round(v, 6) for v in d['com']]}, "
          f"tau = {[round(v, 6) for v in d['tensions']]}, stable = {e.stable}, certified = {e.certified}")
    print(f"    rotation = {[[round(v, 5) for v in r] for r in d['rotation']]}")
    print(f"    {e.stability_note}; arcs (rad): {e.arcs}; "
          f"reduced-Hessian eigenvalues: {d.get('reduced_hessian_eigenvalues')}")
print()
print(f"equilibria found: {len(res.equilibria)} (published, tau >= 0 and slack cables slack: "
      f"{expected['complete_enumeration_checked']['equilibria_with_nonnegative_tensions_and_slack_cables_really_slack']}, "
      f"of which stable: {expected['complete_enumeration_checked']['stable']}); "
      f"complete: {str(res.complete).lower()}; undecided boxes: {len(res.undecided_boxes)}; "
      f"boxes: {res.stats['boxes']}; time {res.stats['time_s']:.1f} s")'''),
    ("md", "### Picture (taut cables solid, slack dashed) and the arb re-check of the certificate"),
    ("code", '''\
plot_equilibria(robot, res, str(OUT / "carricato-equilibria.png"))
display(Image(str(OUT / "carricato-equilibria.png")))
check = verify(root_certificate(res.certificate_problems, {"robot": res.robot, "complete": res.complete}))
print("\\n".join(check.lines))'''),
]


# ---------------------------------------------------------------------------
# 3. IPAnema workspaces
# ---------------------------------------------------------------------------

WFW = [
    ("md", """\
# Wrench-feasible workspaces: IPAnema 1 and a planar 4-cable robot

Certified pavings of the wrench-feasible workspace (WFW, `certify.wfw.wfw_paving`): **inner**
boxes are proven wrench-feasible at every pose (hyperplane test, rank of W certified), **outer**
boxes proven infeasible at every pose, **boundary** boxes undecided at the paving's eps.
Convention: the cables balance the external wrench, `W(x) tau + w_ext = 0`.

* IPAnema 1 (Pott et al., CableCon 2012, Table 1; 8 cables, 6 DOF): constant orientation R = I,
  tensions [1, 3000] N, a 3 kg payload (fz = -29.43 N) with fx, fy in [-2, 2] N and
  mz in [-0.1, 0.1] N m, on two blocks of positions (the setting of `benchmarks/bench_wfw.py`):
  a central block and a block that crosses the WFW boundary. The paper prints the geometry, not a
  workspace, so the check is a Monte-Carlo LP estimate of the feasible volume (`mc_volume`).
* `planar4-crossed` (this project's planar reference design, no published result): tensions
  [1, 20] N, external wrench box fx, fy in [-5, 5] N, mz in [-1, 1] N m; constant orientation
  phi = 0, then the total (every phi) and maximal (some phi) workspaces for phi in [-10, 10] deg.

""" + SWITCH),
    ("code", '''\
import os
import pathlib
import tempfile

from IPython.display import Image, display

from certify.plots import plot_paving
from certify.wfw import OrientationWFWClassifier, default_domain, wfw_paving, wrench_box_vertices
from certify.wfw_reference import mc_volume
from intervalcdpr.robot import load_robot

''' + SETTINGS + '''
# fast: coarse boxes, few Monte-Carlo samples, a coarse cover of the orientation interval;
# full: the benchmark's finest eps and the default orientation cover (1/64 of the interval)
EPS_IPANEMA = 0.1 if FAST else 0.025            # m
EPS_PLANAR = 0.1 if FAST else 0.02              # m
EPS_ORIENT = 0.25 if FAST else 0.05             # m
MIN_PIECE = 1 / 4 if FAST else 1 / 64           # finest piece of the orientation interval (fraction)
SAMPLES = 100 if FAST else 2000                 # Monte-Carlo LP samples
TIME_LIMIT = 30.0 if FAST else None             # s per paving (a paving stopped on time says complete: False)
print(f"fast mode: {FAST}; eps IPAnema {EPS_IPANEMA} m, planar {EPS_PLANAR} m, orientation sets {EPS_ORIENT} m "
      f"(pieces down to {MIN_PIECE:g}); Monte-Carlo samples {SAMPLES}; time limit {TIME_LIMIT}; figures in {OUT}")'''),
    ("md", "## IPAnema 1"),
    ("code", '''\
ipanema = load_robot("ipanema1")
print(ipanema.describe())
print("bounding box of the base anchors:", [a.tolist() for a in default_domain(ipanema)])
V6 = wrench_box_vertices([-2, -2, -9.81 * 3, 0, 0, -0.1], [2, 2, -9.81 * 3, 0, 0, 0.1])
print(f"{len(V6)} vertices of the required external wrench set (fx, fy, fz, mx, my, mz):")
print(V6)'''),
    ("md", "### Central block x, y in [0, 0.4] m, z in [0.8, 1.2] m"),
    ("code", '''\
BLOCK = ([0.0, 0.0, 0.8], [0.4, 0.4, 1.2])
pav = wfw_paving(ipanema, 1.0, 3000.0, V6, domain=BLOCK, eps=EPS_IPANEMA, time_limit=TIME_LIMIT)
mc = mc_volume(ipanema, BLOCK, V6, 1.0, 3000.0, n_samples=SAMPLES)
print(f"complete: {pav.complete}; boxes processed: {pav.stats.boxes}")
print(f"{'':12s} {'boxes':>6s} {'volume (m^3)':>13s}")
for kind in ("inner", "boundary", "outer", "unexplored"):
    print(f"{kind:12s} {pav.counts()[kind]:6d} {pav.volumes()[kind]:13.6f}")
print(f"Monte-Carlo LP estimate of the WFW volume: {mc['volume']:.6f} +- {mc['stderr']:.6f} m^3 "
      f"({mc['samples']} samples, {mc['time_s']:.1f} s)")
print(f"certified fraction of the estimate: {pav.volumes()['inner'] / mc['volume']:.3f}")'''),
    ("code", '''\
plot_paving(pav, ipanema, str(OUT / "ipanema1-block-z1.png"), slice_z=1.0)
display(Image(str(OUT / "ipanema1-block-z1.png")))
plot_paving(pav, ipanema, str(OUT / "ipanema1-block-xy.png"))
display(Image(str(OUT / "ipanema1-block-xy.png")))'''),
    ("md", """\
### Edge block x in [1.5, 1.9] m, y in [0, 0.4] m, z in [0.8, 1.2] m

This block crosses the WFW boundary (a cable would need less than its 1 N minimum)."""),
    ("code", '''\
EDGE = ([1.5, 0.0, 0.8], [1.9, 0.4, 1.2])
edge = wfw_paving(ipanema, 1.0, 3000.0, V6, domain=EDGE, eps=EPS_IPANEMA, time_limit=TIME_LIMIT)
mc_edge = mc_volume(ipanema, EDGE, V6, 1.0, 3000.0, n_samples=SAMPLES)
print(f"complete: {edge.complete}; boxes processed: {edge.stats.boxes}")
print(f"{'':12s} {'boxes':>6s} {'volume (m^3)':>13s}")
for kind in ("inner", "boundary", "outer", "unexplored"):
    print(f"{kind:12s} {edge.counts()[kind]:6d} {edge.volumes()[kind]:13.6f}")
print(f"Monte-Carlo LP estimate of the WFW volume: {mc_edge['volume']:.6f} +- {mc_edge['stderr']:.6f} m^3 "
      f"({mc_edge['samples']} samples)")
plot_paving(edge, ipanema, str(OUT / "ipanema1-edge-z1.png"), slice_z=1.0)
display(Image(str(OUT / "ipanema1-edge-z1.png")))'''),
    ("md", "## Planar robot `planar4-crossed`, constant orientation phi = 0"),
    ("code", '''\
planar = load_robot("planar4-crossed")
print(planar.describe())
V3 = wrench_box_vertices([-5, -5, -1], [5, 5, 1])
domain = default_domain(planar)
flat = wfw_paving(planar, 1.0, 20.0, V3, rotation=0.0, eps=EPS_PLANAR, time_limit=TIME_LIMIT)
mc_flat = mc_volume(planar, domain, V3, 1.0, 20.0, rotation=0.0, n_samples=SAMPLES)
print(f"domain {[d.tolist() for d in domain]}; complete: {flat.complete}; boxes processed: {flat.stats.boxes}")
print(f"{'':12s} {'boxes':>6s} {'area (m^2)':>11s}")
for kind in ("inner", "boundary", "outer", "unexplored"):
    print(f"{kind:12s} {flat.counts()[kind]:6d} {flat.volumes()[kind]:11.4f}")
print(f"Monte-Carlo LP estimate of the WFW area: {mc_flat['volume']:.3f} +- {mc_flat['stderr']:.3f} m^2 "
      f"({mc_flat['samples']} samples)")
plot_paving(flat, planar, str(OUT / "planar4-phi0.png"))
display(Image(str(OUT / "planar4-phi0.png")))'''),
    ("md", """\
## Planar robot, orientation interval phi in [-10, 10] deg

Total orientation workspace: positions wrench-feasible for **every** phi of the interval;
maximal: for **some** phi. The total workspace lies inside the phi = 0 workspace, which lies
inside the maximal one (up to the boundary boxes)."""),
    ("code", '''\
total = wfw_paving(planar, classifier=OrientationWFWClassifier(planar, 1.0, 20.0, V3, (-10, 10), mode="total",
                                                               min_piece=MIN_PIECE),
                   eps=EPS_ORIENT, time_limit=TIME_LIMIT)
maximal = wfw_paving(planar, classifier=OrientationWFWClassifier(planar, 1.0, 20.0, V3, (-10, 10), mode="maximal",
                                                                 min_piece=MIN_PIECE),
                     eps=EPS_ORIENT, time_limit=TIME_LIMIT)
print(f"{'workspace':22s} {'complete':8s} {'inner (m^2)':>11s} {'boundary (m^2)':>14s} {'outer (m^2)':>11s}")
print(f"{'total, phi in +-10':22s} {str(total.complete):8s} {total.volumes()['inner']:11.4f} "
      f"{total.volumes()['boundary']:14.4f} {total.volumes()['outer']:11.4f}")
print(f"{'constant, phi = 0':22s} {str(flat.complete):8s} {flat.volumes()['inner']:11.4f} "
      f"{flat.volumes()['boundary']:14.4f} {flat.volumes()['outer']:11.4f}")
print(f"{'maximal, phi in +-10':22s} {str(maximal.complete):8s} {maximal.volumes()['inner']:11.4f} "
      f"{maximal.volumes()['boundary']:14.4f} {maximal.volumes()['outer']:11.4f}")
plot_paving(total, planar, str(OUT / "planar4-total.png"), title="planar4-crossed: total orientation WFW, phi in [-10, 10] deg")
display(Image(str(OUT / "planar4-total.png")))
plot_paving(maximal, planar, str(OUT / "planar4-maximal.png"),
            title="planar4-crossed: maximal orientation WFW, phi in [-10, 10] deg")
display(Image(str(OUT / "planar4-maximal.png")))'''),
]


# ---------------------------------------------------------------------------
# 4. Khalilpour et al. 2012, kinematic sensitivity of the 3-RPR
# ---------------------------------------------------------------------------

SENS = [
    ("md", """\
# Khalilpour et al. (CableCon 2012): kinematic-sensitivity maps of the 3-RPR at phi = 45 deg

Planar 3-RPR, base triangle on a circle of radius 1, platform triangle on a circle of radius 5.
The paper maps the regions where the point-displacement sensitivity (f = inf and f = 2) and the
rotational sensitivity are at most sigma_d = 0.35, at phi = 45 deg, over the square
[-1.25, 1.25]^2 (eps 0.05, Table 5 times 418 - 1348 s in MATLAB + INTLAB), inside the
singularity circle of radius 4.3507.

`certify.sensitivity.sensitivity_map` paves the positions into **inner** boxes (sigma <= sigma_d
proven everywhere), **outer** (sigma > sigma_d proven everywhere) and **boundary** boxes, with
certified per-box bounds; non-normalized leg vectors, as the paper's figures need (see the
module's docstring).

""" + SWITCH),
    ("code", '''\
import json
import os
import pathlib
import tempfile

import numpy as np
from IPython.display import Image, display

from certify.plots import plot_map
from certify.sensitivity import (PlanarKinematics, default_domain, design_index, float_sensitivity,
                                 sensitivity_map, singularity_circle_radius)
from intervalcdpr.plotting import plot_robot
from intervalcdpr.robot import load_robot

''' + SETTINGS + '''
# fast: boxes of 0.1 on the paper's square, 0.25 on the square around the singularity circle;
# full: the paper's eps 0.05 on both
EPS = 0.1 if FAST else 0.05
EPS_WIDE = 0.25 if FAST else 0.05
DESIGN_EPS = 1e-2 if FAST else 1e-4
PHI, SIGMA_D = 45.0, 0.35
PAPER_DOMAIN = (np.array([-1.25, -1.25]), np.array([1.25, 1.25]))
print(f"fast mode: {FAST}; eps {EPS} (paper's square), {EPS_WIDE} (wide square); design-index eps {DESIGN_EPS}; "
      f"phi {PHI} deg; sigma_d {SIGMA_D}; figures in {OUT}")'''),
    ("code", '''\
robot = load_robot("khalilpour2012-3rpr")
print(robot.describe())
plot_robot(robot, str(OUT / "3rpr-robot.png"))
display(Image(str(OUT / "3rpr-robot.png")))
expected = json.loads((CASES / "khalilpour2012-3rpr.expected.json").read_text())
print(expected["source"])
print(expected["figures"])'''),
    ("md", "## Singularity circle and the sensitivities at the origin"),
    ("code", '''\
kin = PlanarKinematics(robot, PHI)
origin = np.zeros((1, 2))
at0 = expected["sensitivity_at_origin_phi_45deg_checked"]
print(f"singularity circle radius: {singularity_circle_radius(robot, PHI):.5f} "
      f"(expected {expected['singularity_circle']['radius']})")
print(f"sigma_p (f = inf) at the origin: {float_sensitivity(kin, origin, 'point', 'inf')[0]:.4f} "
      f"(expected {at0['sigma_p_inf_inf']})")
print(f"sigma_p (f = 2)   at the origin: {float_sensitivity(kin, origin, 'point', '2')[0]:.4f} "
      f"(expected {at0['sigma_p_inf_2']})")
print(f"sigma_r           at the origin: {float_sensitivity(kin, origin, 'rotation', 'inf')[0]:.4f} "
      f"(expected {at0['sigma_r_inf']})")
print(at0["note"])'''),
    ("md", "## Maps on the paper's square [-1.25, 1.25]^2 (Figs 2-4, Table 5)"),
    ("code", '''\
published = expected["published_times_s"]
print(f"published: {published}")
print()
point_inf = sensitivity_map(robot, PHI, "point", "inf", SIGMA_D, domain=PAPER_DOMAIN, eps=EPS)
print(f"point displacement, f = inf: complete {point_inf.paving.complete}; time {point_inf.elapsed:.2f} s "
      f"(published {published['point_displacement_inf']} s)")
print(f"  areas (m^2): {point_inf.paving.volumes()}; boxes: {point_inf.paving.counts()}")
print(f"  max sigma over the square in {point_inf.index_enclosure()} (from this paving)")
plot_map(point_inf, str(OUT / "3rpr-point-inf.png"), robot)
display(Image(str(OUT / "3rpr-point-inf.png")))'''),
    ("code", '''\
rotation_inf = sensitivity_map(robot, PHI, "rotation", "inf", SIGMA_D, domain=PAPER_DOMAIN, eps=EPS)
print(f"rotational, f = inf: complete {rotation_inf.paving.complete}; time {rotation_inf.elapsed:.2f} s "
      f"(published {published['rotational_inf']} s)")
print(f"  areas (m^2): {rotation_inf.paving.volumes()}; boxes: {rotation_inf.paving.counts()}")
print(f"  max sigma over the square in {rotation_inf.index_enclosure()} (from this paving)")
plot_map(rotation_inf, str(OUT / "3rpr-rotation-inf.png"), robot)
display(Image(str(OUT / "3rpr-rotation-inf.png")))'''),
    ("code", '''\
point_2 = sensitivity_map(robot, PHI, "point", "2", SIGMA_D, domain=PAPER_DOMAIN, eps=EPS)
print(f"point displacement, f = 2: complete {point_2.paving.complete}; time {point_2.elapsed:.2f} s "
      f"(published {published['point_displacement_2']} s)")
print(f"  areas (m^2): {point_2.paving.volumes()}; boxes: {point_2.paving.counts()}")
print(f"  max sigma over the square in {point_2.index_enclosure()} (from this paving)")
plot_map(point_2, str(OUT / "3rpr-point-2.png"), robot)
display(Image(str(OUT / "3rpr-point-2.png")))'''),
    ("md", """\
## Design index over the paper's square

`design_index`: a certified enclosure of sigma* = max of sigma_p (f = inf) over the square, the
smallest sigma_d whose criterion would hold on the whole square."""),
    ("code", '''\
di = design_index(robot, PHI, "point", "inf", domain=PAPER_DOMAIN, eps=DESIGN_EPS)
print(f"sigma* in [{di.lower:.6f}, {di.upper:.6f}]; reached in the box {di.argmax_lo.tolist()} - {di.argmax_hi.tolist()}; "
      f"boxes {di.boxes}; complete {di.complete}")'''),
    ("md", """\
## The whole square around the singularity circle

The default domain of `sensitivity_map` reaches 10 % beyond the base anchors and the zero-length
leg positions, so it contains the singularity circle (dashed): near it sigma is unbounded and the
boxes are outer or boundary."""),
    ("code", '''\
wide = sensitivity_map(robot, PHI, "point", "inf", SIGMA_D, eps=EPS_WIDE)
print(f"domain {[d.tolist() for d in wide.domain]}; complete {wide.paving.complete}; time {wide.elapsed:.2f} s")
print(f"  areas (m^2): {wide.paving.volumes()}; boxes: {wide.paving.counts()}")
plot_map(wide, str(OUT / "3rpr-point-inf-wide.png"), robot)
display(Image(str(OUT / "3rpr-point-inf-wide.png")))'''),
]


# ---------------------------------------------------------------------------
# 5. Dallej et al.: vision-based control of CoGiRo with sagging cables
# ---------------------------------------------------------------------------

SERVO = [
    ("md", """\
# Dallej et al.: 3D pose visual servoing of CoGiRo with sagging cables

The seed paper models each cable of a large robot as a parabola (its weight spread over the
horizontal span), derives the instantaneous inverse kinematics `l' = D_a tau_e` (eqs 8-34: it
depends on the pose, the tangents of the cables at the winches and the tensions, all measurable)
and closes a position-based visual-servoing loop with it (eqs 35-37) on a simulated CoGiRo.

This notebook checks `D_a` against finite differences of the quasi-static inverse kinematics,
encloses it over a pose box, runs the servo loop against a plant with *elastic catenary* cables
(not the controller's model), reproduces Figs 6-7 and Table III with the paper's noise, compares
with a massless-cable controller at the four robot sizes of Table II, and certifies the tension
feasibility (parabolic WFW) of boxes covering the trajectory. The model and its assumptions are
in `docs/control.md`.

""" + SWITCH),
    ("code", '''\
import os
import pathlib
import tempfile
from dataclasses import asdict, replace

import numpy as np
from IPython.display import Image, display

from control.experiments import (TABLE_II_SCALES, convergence_rates, line_deviation, model_comparison, noisy_runs,
                                 sag_angles)
from control.kinematics import (CableRobotData, instantaneous_ik, instantaneous_ik_enclosure,
                                mean_distribution_forces, nearest_equilibrium_forces, parabolic_lengths)
from control.plant import CatenaryPlant
from control.plots import plot_errors, plot_trajectories
from control.poses import cross, rotation_exp, rotation_zyx
from control.servo import (NO_NOISE, PAPER_DESIRED, PAPER_START, PAPER_TABLE_III, Noise, ServoSettings,
                           simulate_servo, trajectory_feasibility)
from intervalcdpr.robot import load_robot

''' + SETTINGS + '''
RUNS = 2 if FAST else 100            # noisy runs per controller (Table III)
SEED = 1
STIFFNESS = 1.0e6                    # EA of the plant's cables (N): an assumption, the robot file has none
SCALES = {k: v for k, v in TABLE_II_SCALES.items() if not FAST or v == 75 / 10.8}
SERVO_SETTINGS = ServoSettings(duration=5.0 if FAST else 15.0)   # fast: the transient only
print(f"fast mode: {FAST}; {RUNS} noisy runs per controller, seed {SEED}; plant EA {STIFFNESS:g} N; "
      f"{asdict(SERVO_SETTINGS)}; figures in {OUT}")'''),
    ("md", """\
## The robot and the poses

CoGiRo as in `intervalcdpr/robots/cogiro.toml` (8 cables, 91 kg platform, 0.1 kg/m cables: an
assumption of the file). The paper's base frame is at the platform's home pose, (0, 0, 2) m in
the file: its start (0, 0, 0) and goal (2, 1, 1) m, (0, 10, 20) deg are those poses here."""),
    ("code", '''\
robot = load_robot("cogiro")
data = CableRobotData.from_robot(robot)
print(robot.describe())
print(f"start {PAPER_START}, goal {PAPER_DESIRED} (m, deg; R = Rz Ry Rx)")'''),
    ("md", """\
## `D_a` against finite differences (eqs 8-34)

The paper's statics reduction (eq 33) takes the least-norm rate of the horizontal forces that
keeps the platform in equilibrium, with the external wrench about `E` constant (eq 21). That is
the derivative of the quasi-static IK whose tension distribution is *the equilibrium nearest the
present one*. Central differences of that IK (lengths of eq 7) along the six unit velocities
match `D_a` with an error falling as h^2. `load="exact"` also turns the load's moment with the
platform (CoGiRo's centre of mass is 0.26 m above `E`). The IK's `"mean"` distribution (chord
tensions nearest the middle of their limits) has another derivative: its tensions follow other
rates."""),
    ("code", '''\
def fd(p, R, H0, h, load, mean=False):
    moment = None if load == "exact" else cross(R @ data.load_point, data.load_force)
    def lengths(s, tau):
        pp, RR = p + s * tau[:3], rotation_exp(s * tau[3:]) @ R
        H = mean_distribution_forces(data, pp, RR) if mean else nearest_equilibrium_forces(data, pp, RR, H0, moment)
        return parabolic_lengths(data, pp, RR, H)
    return np.column_stack([(lengths(h, e) - lengths(-h, e)) / (2 * h) for e in np.eye(6)])

rng = np.random.default_rng(0)
poses = [(np.array(PAPER_DESIRED[0]), PAPER_DESIRED[1])] + [
    (np.array([0, 0, 2.0]) + rng.uniform(-1, 1, 3) * [3, 2, 0.8], tuple(rng.uniform(-12, 12, 3))) for _ in range(4)]
print(f"{'pose':38s} {'|D_a - D_L|':>11s} {'err h=1e-3':>11s} {'err h=1e-4':>11s} {'paper vs exact':>14s} "
      f"{'vs mean distr.':>14s}")
for p, ang in poses:
    R = rotation_zyx(ang)
    H0 = mean_distribution_forces(data, p, R)
    paper = instantaneous_ik(data, p, R, H0, load="paper")
    exact = instantaneous_ik(data, p, R, H0, load="exact").D_a
    scale = np.abs(paper.D_a).max()
    e3, e4 = (np.abs(fd(p, R, H0, h, "paper") - paper.D_a).max() / scale for h in (1e-3, 1e-4))
    dm = np.abs(fd(p, R, H0, 1e-4, "exact", mean=True) - exact).max() / scale
    label = f"{np.round(p, 2).tolist()} {np.round(ang, 1).tolist()}"
    print(f"{label:38s} {np.abs(paper.D_a - paper.D_L).max() / scale:11.2e} {e3:11.2e} {e4:11.2e} "
          f"{np.abs(paper.D_a - exact).max() / scale:14.2e} {dm:14.2e}")
print("(all relative to max |D_a|; D_L: the massless model)")'''),
    ("md", """\
## `D_a` over a pose box (interval version)

An outward-rounded enclosure of `D_a` for every pose of a box and every horizontal force in a
range, with the engine's interval kernels and a verified linear solve. It holds for every point;
its width grows quickly with the box (the statics' pseudo-inverse is evaluated naively)."""),
    ("code", '''\
p0, a0 = np.array([1.0, 0.5, 2.5]), np.array([0.0, 5.0, 10.0])
H0 = mean_distribution_forces(data, p0, rotation_zyx(a0))
D0 = instantaneous_ik(data, p0, rotation_zyx(a0), H0).D_a
for ep, ea, eh in ((0.0, 0.0, 0.0), (1e-4, 0.005, 1e-3), (1e-3, 0.02, 1e-2), (2e-3, 0.05, 1e-2)):
    try:
        lo, hi = instantaneous_ik_enclosure(data, p0 - ep, p0 + ep, np.column_stack([a0 - ea, a0 + ea]),
                                            H0 * (1 - eh), H0 * (1 + eh))
        print(f"box +-{ep} m, +-{ea} deg, H +-{100 * eh:g} %: max width {np.max(hi - lo):.3e} "
              f"(max |D_a| {np.abs(D0).max():.3f}); contains D_a at the centre: {bool(np.all((lo <= D0) & (D0 <= hi)))}")
    except ArithmeticError as exc:
        print(f"box +-{ep} m, +-{ea} deg: {exc}")'''),
    ("md", """\
## The servo loop without noise: exponential, decoupled convergence (Fig. 6) and the path (Fig. 7)

The sampled loop with gain lambda and period T decays as (1 - lambda T)^k, a rate
ln(1 - lambda T) / T. The paper's translation error `^m t_m*` (the goal seen from the platform) is
straight in the *platform* frame; in the fixed frame the path bends while the platform turns.
The error `t - t*` in the fixed frame (`translation="fixed"`) gives the straight line that
Fig. 7 shows."""),
    ("code", '''\
plant = CatenaryPlant(data, STIFFNESS)
clean = simulate_servo(plant, PAPER_START, PAPER_DESIRED, SERVO_SETTINGS, NO_NOISE, np.random.default_rng(0))
fixed = simulate_servo(plant, PAPER_START, PAPER_DESIRED, replace(SERVO_SETTINGS, translation="fixed"), NO_NOISE,
                       np.random.default_rng(0))
expected_rate = np.log(1 - SERVO_SETTINGS.gain * SERVO_SETTINGS.period) / SERVO_SETTINGS.period
for name, run in (("paper's s_t = ^m t_m*", clean), ("fixed-frame s_t = t - t*", fixed)):
    kt, ko = convergence_rates(run)
    print(f"{name}: rates {kt:.4f} (translation), {ko:.4f} (rotation) 1/s, expected {expected_rate:.4f}; "
          f"final errors {1000 * run.final_translation:.3f} mm, {run.final_rotation:.4f} deg; "
          f"largest distance from the straight line {line_deviation(run, PAPER_DESIRED[0]):.3f} m; "
          f"winch tensions {run.tension_a.min():.0f} - {run.tension_a.max():.0f} N")
plot_errors(clean, str(OUT / "servo-translation.png"), "translation", "translation error, no noise")
display(Image(str(OUT / "servo-translation.png")))
plot_errors(clean, str(OUT / "servo-rotation.png"), "rotation", "rotation error (theta u), no noise")
display(Image(str(OUT / "servo-rotation.png")))
plot_trajectories({"paper's error": clean, "fixed-frame error": fixed}, PAPER_DESIRED[0], str(OUT / "servo-path.png"))
display(Image(str(OUT / "servo-path.png")))'''),
    ("md", """\
## Table III: final errors over noisy runs

At every sample: each measured position coordinate off by up to 5 cm, each measured angle by up
to 2 deg, each measured tangent turned by up to 0.2 deg about a random axis (uniform draws);
tensions exact. The same runs with the massless controller (`D_L`, chords) for comparison."""),
    ("code", '''\
tables = {}
noisy_example = None
for controller in ("parabolic", "straight"):
    tables[controller], runs = noisy_runs(plant, PAPER_START, PAPER_DESIRED, replace(SERVO_SETTINGS, controller=controller),
                                          Noise(), RUNS, SEED)
    noisy_example = noisy_example or runs[0]
print(f"gain {SERVO_SETTINGS.gain} 1/s, period {SERVO_SETTINGS.period} s, {SERVO_SETTINGS.duration} s per run, {RUNS} runs, seed {SEED}")
print(f"{'':28s} {'translation (mm)':>20s} {'orientation (deg)':>20s}")
pt, po = PAPER_TABLE_III["translation_mm"], PAPER_TABLE_III["orientation_deg"]
print(f"{'paper (Table III)':28s} {pt[0]:>9.1f} +- {pt[1]:<7.1f} {po[0]:>9.3f} +- {po[1]:<7.3f}")
for controller, tab in tables.items():
    t, o = tab["translation_mm"], tab["orientation_deg"]
    print(f"{'this, ' + controller + ' D_a':28s} {t[0]:>9.1f} +- {t[1]:<7.1f} {o[0]:>9.3f} +- {o[1]:<7.3f}"
          f"   ({tab['completed']} of {tab['runs']} runs completed)")
print(f"noise-to-final-error ratios of the paper: translation {pt[0] / 50:.3f}, orientation {po[0] / 2:.4f}; "
      f"here: {tables['parabolic']['translation_mm'][0] / 50:.3f}, {tables['parabolic']['orientation_deg'][0] / 2:.4f}")
plot_errors(noisy_example, str(OUT / "servo-noisy-translation.png"), "translation", "translation error, one noisy run")
display(Image(str(OUT / "servo-noisy-translation.png")))
plot_errors(noisy_example, str(OUT / "servo-noisy-rotation.png"), "rotation", "rotation error, one noisy run")
display(Image(str(OUT / "servo-noisy-rotation.png")))'''),
    ("md", """\
## How much the sag model matters: the robot scaled as in Table II

The same loop without noise at the paper's four robot sizes (base anchors scaled about the
floor's centre; platform, load and 0.1 kg/m cables unchanged), with the parabolic controller and
with the massless one, against the elastic-catenary plant. `dbeta` is Table II's sag angle at the
goal (the paper gives neither its cable density nor its tension distribution: ours is the IK's
`"mean"`)."""),
    ("code", '''\
print(f"{'size (m)':15s} {'dbeta (deg)':>13s} | {'controller':10s} {'rate t':>8s} {'rate r':>8s} "
      f"{'final (mm)':>10s} {'final (deg)':>11s} {'tensions (N)':>14s}")
for name, s in SCALES.items():
    c = model_comparison(robot, s, PAPER_START, PAPER_DESIRED, SERVO_SETTINGS, STIFFNESS)
    db = f"{min(c['sag_angles_deg']):.2f}-{max(c['sag_angles_deg']):.2f}"
    for k, controller in enumerate(("parabolic", "straight")):
        r = c[controller]
        print(f"{name if k == 0 else '':15s} {db if k == 0 else '':>13s} | {controller:10s} {r['rate_translation']:8.4f} "
              f"{r['rate_rotation']:8.4f} {r['final_translation_mm']:10.3f} {r['final_rotation_deg']:11.4f} "
              f"{r['tension_min']:6.0f}-{r['tension_max']:<6.0f}")'''),
    ("md", """\
## Certified tension feasibility along the trajectory

Boxes covering the noiseless run's sampled poses (position and orientation intervals) are
classified by the certified parabolic WFW (`certify.wfw.WFWClassifier(cable_model="parabolic")`,
winch-end tensions in the file's [100, 5000] N, the load's wrench enclosed over each orientation
box): *feasible* means every pose of the box admits tensions within the limits that balance the
load. What is not proven is reported undecided, with its volume."""),
    ("code", '''\
boxes = trajectory_feasibility(robot, clean)
count = {v: sum(b.verdict == v for b in boxes) for v in ("feasible", "undecided", "infeasible")}
print(f"{len(boxes)} boxes cover the {len(clean.position)} samples: {count}; "
      f"position volume not proven feasible {sum(b.volume for b in boxes if b.verdict != 'feasible'):.3g} m^3")
for b in boxes[:3] + boxes[-2:]:
    print(f"  samples {b.first}-{b.last}: x in {np.round(b.lo, 3).tolist()} - {np.round(b.hi, 3).tolist()}, "
          f"angles {np.round(b.angles_lo, 3).tolist()} - {np.round(b.angles_hi, 3).tolist()}: {b.verdict}")'''),
]


# ---------------------------------------------------------------------------
# 6. CoGiRo with sagging cables: Dallej et al.'s Table II, the WFW with and without sag
# ---------------------------------------------------------------------------

SAG = [
    ("md", """\
# CoGiRo with sagging cables: Dallej et al.'s Table II and the workspace with and without sag

Large robots have heavy cables that sag. This notebook computes, with this package's inverse
kinematics (`solvers.ik.inverse_kinematics`, parabolic and elastic-catenary cables, tension
distribution of the 8 cables documented in `docs/sagging.md`), the sag angles
`dbeta_i = beta_i - beta0_i` of Dallej et al.'s Table II (the angle of the cable's tangent at the
platform anchor minus the chord's) at the seed's goal pose, for the paper's four robot sizes, side
by side with the published numbers. Then it paves CoGiRo's wrench-feasible workspace for its
platform weight with straight and with parabolic cables (`intervalcdpr wfw --cable-model`) and
shows where the straight model is wrong.

""" + SWITCH),
    ("code", '''\
import dataclasses
import json
import os
import pathlib
import tempfile

import numpy as np
import sympy
from IPython.display import Image, display

from intervalcdpr.cli import main as cli
from intervalcdpr.robot import load_robot
from solvers.ik import inverse_kinematics

''' + SETTINGS + '''
# fast: float IK (certify=False) and a coarse paving; full: every IK certified (Krawczyk in arb)
CERTIFY = not FAST
EPS = 0.2 if FAST else 0.1                     # m, smallest box of the pavings
OUT.mkdir(parents=True, exist_ok=True)
print(f"fast mode: {FAST}; IK certified: {CERTIFY}; paving eps {EPS} m; figures in {OUT}")'''),
    ("md", """\
## Table II: the assumptions

The seed paper gives the robot sizes and the sag angles, not the data behind them. What this
notebook takes:

* **robot**: `intervalcdpr/robots/cogiro.toml` (8 cables, 91.058 kg platform, tension limits
  [100, 5000] N at the winch end), the first row's size (10.8 x 14 x 5.5 m, the real CoGiRo);
* **the other sizes**: the base anchors scaled about the base frame's origin (the middle of the
  floor) by 1.5, 2.5 and 75 / 10.8 (the widths' ratios; the lengths' and heights' ratios differ
  by up to 6 %), the platform, its load and the cables unchanged (the same choice as the
  visual-servoing notebook);
* **the pose**: the paper's goal (2, 1, 1) m, (0, 10, 20) deg in its frame at the platform's
  home pose, which is (0, 0, 2) m in the file: (2, 1, 3) m here, at every size;
* **cable density**: 0.1 kg/m (the robot file's assumption), for every size;
* **tension distribution**: the IK's `"mean"` (chord tensions nearest the middle of their
  admissible ranges, limits enforced).

The sensitivity of the table to these choices is measured below. The paper does not say how
its cables are numbered; the file's numbering is CASPR's, so the columns may not be the same
cables (the sorted rows are compared too)."""),
    ("code", '''\
PAPER = {  # Dallej et al., Table II (degrees)
    "10.8x14x5.5": [0.7, 0.6, 1.8, 1.0, 0.4, 1.2, 1.0, 1.5],
    "16.2x22.2x8.3": [1.3, 1.3, 3.2, 1.5, 0.8, 3.15, 1.8, 2.2],
    "27x37.0x13.9": [2.5, 2.5, 5.3, 2.6, 1.6, 6.2, 3.3, 3.4],
    "75x98.0x38.9": [5.7, 5.4, 8.3, 5.5, 4.2, 9.4, 6.3, 6.9],
}
SCALE = {"10.8x14x5.5": 1, "16.2x22.2x8.3": sympy.Rational(3, 2), "27x37.0x13.9": sympy.Rational(5, 2),
         "75x98.0x38.9": sympy.Rational(75, 108) * 10}
POSE = [2, 1, 3, 0, 10, 20]
robot = load_robot("cogiro")


def variant(robot, scale=1, rho=None, axes=(1, 1, 1)):
    """CoGiRo with its base anchors scaled (per axis: ``scale * axes``) and the cable density ``rho`` (kg/m)."""
    cables = []
    for c in robot.cables:
        base = tuple(sympy.nsimplify(scale) * sympy.nsimplify(a) * v for a, v in zip(axes, c.base))
        mass = c.mass_per_length if rho is None else sympy.nsimplify(rho)
        cables.append(dataclasses.replace(c, base=base, mass_per_length=mass))
    return dataclasses.replace(robot, cables=tuple(cables))


def sag(robot, model, distribution="mean", certify=CERTIFY):
    res = inverse_kinematics(robot, POSE, model, distribution, certify=certify)
    sol = res.solutions[0]
    return np.array([c.sag_angle for c in sol.cables]), sol, res


ours = {}
for name, s in SCALE.items():
    for model in ("parabolic", "catenary"):
        ours[name, model] = sag(variant(robot, s), model)
print(f"{'size (m)':15s} {'':10s} " + " ".join(f"{'db' + str(i):>6s}" for i in range(1, 9)) + "  certified")
for name in SCALE:
    print(f"{name:15s} {'paper':10s} " + " ".join(f"{v:6.2f}" for v in PAPER[name]))
    for model in ("parabolic", "catenary"):
        d, sol, res = ours[name, model]
        print(f"{'':15s} {model:10s} " + " ".join(f"{v:6.2f}" for v in d) + f"  {sol.certified}"
              + ("  (limits not met)" if not all(c.within_limits for c in sol.cables) else ""))
par_cat = max(np.abs(ours[n, "parabolic"][0] - ours[n, "catenary"][0]).max() for n in SCALE)
ratio = {n: float(np.mean(ours[n, "parabolic"][0]) / np.mean(PAPER[n])) for n in SCALE}
print()
print(f"largest |parabolic - catenary| over the table: {par_cat:.3g} deg")
print("mean of ours / mean of the paper's, per size: " + ", ".join(f"{n}: {r:.2f}" for n, r in ratio.items()))
print("cable by cable, ours (parabolic) minus the paper's at the real size: "
      + " ".join(f"{v:+.2f}" for v in ours["10.8x14x5.5", "parabolic"][0] - np.array(PAPER["10.8x14x5.5"])))
print("sorted, ours (parabolic) and the paper's at the real size: "
      + " ".join(f"{v:.2f}" for v in np.sort(ours["10.8x14x5.5", "parabolic"][0])) + " | "
      + " ".join(f"{v:.2f}" for v in np.sort(PAPER["10.8x14x5.5"])))'''),
    ("md", """\
## How much the table depends on the assumptions

To first order the sag angle is half the sag ratio `r = w L / H` (`w` the cable weight per metre,
`L` the chord, `H` the horizontal force): it grows linearly with the density, and falls where the
distribution pulls harder. Measured here: three densities at the real size, the other tension
distribution, the sizes scaled per axis (width, length and height each by the paper's ratio,
with the file's frame taken as x = length, y = width), and the density that fits the paper's row
best at each size (least squares of the parabolic angles, which are nearly proportional to it)."""),
    ("code", '''\
base = ours["10.8x14x5.5", "parabolic"][0]
for rho in (0.05, 0.2):
    d = sag(variant(robot, 1, rho), "parabolic", certify=False)[0]
    print(f"rho0 = {rho} kg/m: dbeta / dbeta(0.1 kg/m) between {np.min(d / base):.3f} and {np.max(d / base):.3f}")
d = sag(robot, "parabolic", "min-norm", certify=False)[0]
print(f"min-norm distribution: dbeta from {d.min():.2f} to {d.max():.2f} deg (mean: {base.min():.2f} to {base.max():.2f})")
print()
print(f"{'size (m)':15s} {'per-axis':>9s} {'uniform':>9s} {'best rho0':>10s} {'rms, best':>10s}")
for name, s in SCALE.items():
    w_, l_, h_ = (float(v) for v in name.split("x"))
    axes = (l_ / 14 / float(s), w_ / 10.8 / float(s), h_ / 5.5 / float(s))
    per_axis = sag(variant(robot, s, axes=axes), "parabolic", certify=False)[0]
    uniform = ours[name, "parabolic"][0]
    paper = np.array(PAPER[name])
    rho_fit = 0.1 * float(paper @ uniform / (uniform @ uniform))
    fitted = sag(variant(robot, s, round(rho_fit, 4)), "parabolic", certify=False)[0]
    print(f"{name:15s} {np.mean(per_axis):9.2f} {np.mean(uniform):9.2f} {rho_fit:10.3f} "
          f"{np.sqrt(np.mean((fitted - paper) ** 2)):10.2f}   (mean dbeta in deg; rms of the fitted row vs the paper)")'''),
    ("md", """\
## The workspace with and without sag

The wrench-feasible workspace for the platform's weight (fz = -893.28 N, with fx, fy in
[-20, 20] N), tension limits [100, 5000] N, constant orientation, on the block of
`docs/sagging.md`: once with straight cables, once with parabolic ones (the limits then hold at
the winch end and the cables' own weight is included). INNER boxes are proven feasible for every
pose in them, OUTER ones infeasible; the rest is undecided (boundary). The pictures are the
slice z = 2.4 m."""),
    ("code", '''\
DOMAIN = "x=[-0.4,0.4],y=[-0.4,0.4],z=[2,2.8]"
WRENCH = "box: fx=[-20,20], fy=[-20,20], fz=-893.28"
pavings = {}
for model in ("straight", "parabolic", "catenary"):
    args = ["wfw", "cogiro", "--wrench", WRENCH, "--tension", "100,5000", "--domain", DOMAIN, "--eps", str(EPS),
            "--cable-model", model, "--out", str(OUT / f"wfw-{model}.npz"), "--plot", str(OUT / f"wfw-{model}.png"),
            "--slice-z", "2.4", "--quiet"]
    try:
        status = cli(args)
    except SystemExit as exc:        # argparse rejects a model it does not know
        status = exc.code
    if status != 0 and model == "catenary":
        print(f"{model}: not available yet (intervalcdpr wfw --cable-model {model} exits with status {status})")
        continue
    assert status == 0, f"intervalcdpr wfw --cable-model {model} failed with status {status}"
    pavings[model] = dict(np.load(OUT / f"wfw-{model}.npz"))
    side = json.loads((OUT / f"wfw-{model}.json").read_text())
    vol = {k: float(np.sum(np.prod(pavings[model][k + "_hi"] - pavings[model][k + "_lo"], axis=1)))
           for k in ("inner", "outer", "boundary", "unexplored")}
    print(f"{model}: complete {side.get('complete')}; volumes (m^3) inner {vol['inner']:.4f}, outer {vol['outer']:.4f}, "
          f"undecided {vol['boundary']:.4f}, unexplored {vol['unexplored']:.4f}")
    display(Image(str(OUT / f"wfw-{model}.png")))'''),
    ("md", """\
## Where the straight model is wrong

A point is *proven misjudged* by the straight model when it lies in a straight INNER box and in a
parabolic OUTER box (both verdicts are proofs, for their models), and *not confirmed* when it
lies in a straight INNER box that the parabolic paving does not prove INNER. Counted on a grid of
the domain (cell centres, spacing eps / 4)."""),
    ("code", '''\
def label(points, paving):
    out = np.full(len(points), "", dtype=object)
    for k in ("inner", "outer", "boundary"):
        lo, hi = paving[k + "_lo"], paving[k + "_hi"]
        for s in range(0, len(lo), 500):
            hit = np.any(np.all((points[:, None] >= lo[None, s:s + 500]) & (points[:, None] <= hi[None, s:s + 500]),
                                axis=2), axis=1)
            out[hit & (out == "")] = k
    return out


if {"straight", "parabolic"} <= set(pavings):
    h = EPS / 4
    axes = [np.arange(a + h / 2, b, h) for a, b in ((-0.4, 0.4), (-0.4, 0.4), (2.0, 2.8))]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    s, p = label(pts, pavings["straight"]), label(pts, pavings["parabolic"])
    cell = h ** 3
    print(f"grid of {len(pts)} points, cells of {cell:.2e} m^3")
    print(f"straight INNER: {np.sum(s == 'inner') * cell:.4f} m^3; of it parabolic OUTER (proven misjudged): "
          f"{np.sum((s == 'inner') & (p == 'outer')) * cell:.4f} m^3, parabolic not INNER (not confirmed): "
          f"{np.sum((s == 'inner') & (p != 'inner')) * cell:.4f} m^3")
    print(f"parabolic INNER but straight OUTER: {np.sum((p == 'inner') & (s == 'outer')) * cell:.4f} m^3")'''),
]


NOTEBOOKS = {
    "berti2012-ex1.ipynb": BERTI,
    "carricato2012-4cable.ipynb": CARRICATO,
    "ipanema-wfw.ipynb": WFW,
    "khalilpour2012-3rpr-sensitivity.ipynb": SENS,
    "cogiro-visual-servoing.ipynb": SERVO,
    "cogiro-sagging.ipynb": SAG,
}


def main() -> None:
    for name, cells in NOTEBOOKS.items():
        nbformat.write(notebook(cells), str(HERE / name))
        print(f"wrote {HERE / name}")


if __name__ == "__main__":
    main()
