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

NOTEBOOKS = {
    "berti2012-ex1.ipynb": BERTI,
    "carricato2012-4cable.ipynb": CARRICATO,
    "ipanema-wfw.ipynb": WFW,
    "khalilpour2012-3rpr-sensitivity.ipynb": SENS,
}


def main() -> None:
    for name, cells in NOTEBOOKS.items():
        nbformat.write(notebook(cells), str(HERE / name))
        print(f"wrote {HERE / name}")


if __name__ == "__main__":
    main()
