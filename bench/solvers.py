"""Time per simulation of each coupled solver on the same case, in one process.

    python bench/solvers.py [CASE.toml]     (default: examples/congestion-15m.toml)

Prints a table of wall time per simulation, iterations and DAF for every solver, with ratios
against the hand-coded reference run in the same process, then the batched runtime's time per
simulation when the last vehicle's speed is swept over 119 values (1–60 m/s by 0.5) at once.
"""

from __future__ import annotations

import dataclasses
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
from vbigen.runtime.case import METHODS, case_from_dict, load_case
from vbigen.runtime.simulate import simulate, simulate_many


def main(argv: list[str]) -> None:
    path = Path(argv[0]) if argv else Path(__file__).parents[1] / "examples/congestion-15m.toml"
    case = load_case(path)
    print(f"case {path}: {case.beam.elements} elements, Δt = {case.dt_s * 1e3:.4g} ms "
          f"({case.dt_rule}), scheme {case.scheme.name}")
    print(f"{'solver':<12} {'wall (s)':>9} {'ratio':>7} {'steps':>6} {'iter total':>10} "
          f"{'iter max':>8} {'daf':>8} {'daf_single':>10}")
    baseline = None
    for method in METHODS:
        start = time.perf_counter()
        result = simulate(dataclasses.replace(case, method=method))
        wall = time.perf_counter() - start
        baseline = baseline or wall
        print(f"{method:<12} {wall:>9.2f} {wall / baseline:>7.2f} {result.steps:>6} "
              f"{result.iterations_total:>10} {result.iterations_max:>8} {result.daf:>8.4f} "
              f"{result.daf_single:>10.4f}")
    raw = tomllib.loads(path.read_text())
    sweep = []
    for speed in np.arange(1.0, 60.01, 0.5):
        raw["vehicles"][-1]["speed"] = float(speed)
        sweep.append(case_from_dict(raw, path.parent))
    start = time.perf_counter()
    results = simulate_many(sweep)
    wall = time.perf_counter() - start
    steps = sum(r.steps for r in results)
    print(f"batched sweep of {len(sweep)} speeds of the last vehicle: {wall:.1f} s, "
          f"{wall / len(sweep):.3f} s per simulation, {steps / wall:,.0f} scenario-steps/s, "
          f"{wall / len(sweep) / baseline:.3f} of the reference's time per simulation")


if __name__ == "__main__":
    main(sys.argv[1:])
