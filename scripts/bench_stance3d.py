#!/usr/bin/env python
"""How much faster than real time a 10 s controlled single-path stance3d rollout runs.

Usage: python scripts/bench_stance3d.py [--repeats 3] [--json out/bench_stance3d.json]

Cases (one process, one run, median of repeats): ``manifold_pd`` at the physics rate (dt = 1 ms)
with the constraint-solver method (default) and the explicit method, and the uncontrolled model
(``passive``: the cost of stepping alone).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np

import posture_mj as pm
from posture_mj.analytic.stance3d import manifold_state
from posture_mj.bench import machine_info
from posture_mj.models.stance3d import stance_geometry


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    model = pm.load_model("stance3d")
    x0 = manifold_state(np.radians(5), -np.radians(5), stance_geometry(model))
    duration = 10.0
    cases = {
        "manifold_pd (solver method)": lambda: pm.controllers.make("manifold_pd", model),
        "manifold_pd (explicit method)": lambda: pm.controllers.make(
            "manifold_pd", model, method="explicit"),
        "passive (stepping only, at home)": lambda: pm.controllers.make("passive", model),
    }
    results = {"machine": machine_info(), "dt": model.default_dt, "duration_s": duration,
               "cases": {}}
    print(f"stance3d, 1 path, {duration:g} s simulated at dt = {model.default_dt:g} s "
          f"(median of {args.repeats})")
    for name, make in cases.items():
        walls = []
        for _ in range(args.repeats):
            ctrl = make()
            start = time.perf_counter()
            start_state = None if name.startswith("passive") else x0
            pm.simulate(model, ctrl, duration=duration, initial_state=start_state,
                        progress=False)
            walls.append(time.perf_counter() - start)
        wall = statistics.median(walls)
        results["cases"][name] = {"wall_s": wall, "times_real_time": duration / wall}
        print(f"  {name:32s} {wall:6.3f} s  = {duration / wall:5.1f} x real time")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
        print("wrote", args.json)


if __name__ == "__main__":
    main()
