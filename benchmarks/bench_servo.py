#!/usr/bin/env python
"""Dallej et al. §V on CoGiRo: the 3D pose visual servoing with sagging cables, measured.

* Table III: mean and standard deviation of the final translation and orientation errors over
  ``--runs`` noisy runs (the paper's noise: 5 cm per coordinate, 2 degrees per angle, tangents
  turned by up to 0.2 degrees, a new draw every sample), with the parabolic controller (the paper's
  D_a) and with the massless one, against the same plant (elastic catenary cables);
* the noiseless run: convergence rates, the deviation from the straight line, and the certified
  tension feasibility (parabolic WFW) of pose boxes covering its samples;
* Table II and the controller comparison at the paper's four robot scales, and Table III with both
  controllers at the largest one (``--large-runs``).

Settings: gain 0.6 1/s, sampling period 0.1 s, 15 s, drum radius 0.1 m, EA = 1e6 N for the plant
(an assumption; the robot file gives none). Run::

    python benchmarks/bench_servo.py                        # ~12 min; writes benchmarks/results/servo.json
    python benchmarks/bench_servo.py --runs 5 --out /tmp/servo.json
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np
from dataclasses import asdict

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from _env import environment  # noqa: E402

from control.experiments import (TABLE_II_SCALES, convergence_rates, line_deviation, model_comparison,  # noqa: E402
                                 noisy_runs)
from control.kinematics import CableRobotData  # noqa: E402
from control.plant import CatenaryPlant  # noqa: E402
from control.servo import (NO_NOISE, PAPER_DESIRED, PAPER_START, PAPER_TABLE_III, Noise, ServoSettings,  # noqa: E402
                           simulate_servo, trajectory_feasibility)
from intervalcdpr.atomic import atomic_write_text  # noqa: E402
from intervalcdpr.robot import load_robot  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--stiffness", type=float, default=1.0e6)
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results", "servo.json"))
    ap.add_argument("--large-runs", type=int, default=30,
                    help="noisy runs per controller at the largest Table II size (75 x 98 x 38.9 m)")
    a = ap.parse_args(argv)
    env = environment()
    t0 = time.perf_counter()
    robot = load_robot("cogiro")
    settings, noise = ServoSettings(), Noise()
    plant = CatenaryPlant(CableRobotData.from_robot(robot), a.stiffness)
    tables = {}
    for controller in ("parabolic", "straight"):
        st = ServoSettings(controller=controller)
        tables[controller], _ = noisy_runs(plant, PAPER_START, PAPER_DESIRED, st, noise, a.runs, a.seed)
        print(f"Table III, {controller} controller, {a.runs} runs: translation "
              f"{tables[controller]['translation_mm'][0]:.2f} +- {tables[controller]['translation_mm'][1]:.2f} mm, "
              f"orientation {tables[controller]['orientation_deg'][0]:.3f} +- "
              f"{tables[controller]['orientation_deg'][1]:.3f} deg")
    run = simulate_servo(plant, PAPER_START, PAPER_DESIRED, settings, NO_NOISE, np.random.default_rng(0))
    kt, ko = convergence_rates(run)
    boxes = trajectory_feasibility(robot, run)
    verdicts = {v: sum(b.verdict == v for b in boxes) for v in ("feasible", "undecided", "infeasible")}
    noiseless = {"final_translation_mm": 1000 * run.final_translation, "final_rotation_deg": run.final_rotation,
                 "rate_translation": kt, "rate_rotation": ko, "line_deviation_m": line_deviation(run, PAPER_DESIRED[0]),
                 "tension_min": float(run.tension_a.min()), "tension_max": float(run.tension_a.max()),
                 "wfw_boxes": len(boxes), "wfw_verdicts": verdicts,
                 "wfw_undecided_volume": sum(b.volume for b in boxes if b.verdict != "feasible")}
    print(f"noiseless: rates {kt:.4f} / {ko:.4f} 1/s, line deviation {noiseless['line_deviation_m']:.3f} m, "
          f"WFW boxes {verdicts}")
    large = max(TABLE_II_SCALES.values())
    large_plant = CatenaryPlant(CableRobotData.from_robot(robot, large), a.stiffness)
    large_tables = {}
    for controller in ("parabolic", "straight"):
        large_tables[controller], _ = noisy_runs(large_plant, PAPER_START, PAPER_DESIRED,
                                                 ServoSettings(controller=controller), noise, a.large_runs, a.seed)
        print(f"Table III at scale {large:.3f}, {controller} controller, {a.large_runs} runs: translation "
              f"{large_tables[controller]['translation_mm'][0]:.2f} +- {large_tables[controller]['translation_mm'][1]:.2f}"
              f" mm, orientation {large_tables[controller]['orientation_deg'][0]:.3f} +- "
              f"{large_tables[controller]['orientation_deg'][1]:.3f} deg")
    scales = {name: model_comparison(robot, s, PAPER_START, PAPER_DESIRED, settings, a.stiffness)
              for name, s in TABLE_II_SCALES.items()}
    for name, c in scales.items():
        print(f"{name}: dbeta {min(c['sag_angles_deg']):.2f}..{max(c['sag_angles_deg']):.2f} deg; final rotation "
              f"parabolic {c['parabolic']['final_rotation_deg']:.4f}, "
              f"straight {c['straight']['final_rotation_deg']:.4f} deg")
    meta = {"benchmark": "servo", "environment": env,
            "settings": asdict(settings), "noise": asdict(noise), "runs": a.runs, "seed": a.seed,
            "plant": {"model": "elastic catenary", "stiffness_N": a.stiffness, "robot": "cogiro"},
            "start": PAPER_START, "desired": PAPER_DESIRED,
            "paper_table_iii": PAPER_TABLE_III, "table_iii": tables,
            "table_iii_largest_scale": {"scale": large, "runs": a.large_runs, **large_tables}, "noiseless": noiseless, "scales": scales,
            "seconds": time.perf_counter() - t0}
    atomic_write_text(a.out, json.dumps(meta, indent=2))
    print(f"wrote {a.out} ({meta['seconds']:.0f} s)")


if __name__ == "__main__":
    main()
