"""Time per simulation of each coupled solver on the same case, in one process.

    python bench/solvers.py [CASE.toml]     (default: examples/congestion-15m.toml)

Prints a table of wall time per simulation, iterations and DAF for every solver that is built,
with ratios against the hand-coded reference run in the same process.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

from vbigen.runtime.case import METHODS, load_case
from vbigen.runtime.simulate import simulate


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


if __name__ == "__main__":
    main(sys.argv[1:])
