"""Throughput of the batched runtime against the reference, in one process.

    python bench/throughput.py [--sizes 1 16 119 1000] [--travel 0.015]

The paper truck alone on the paper's 25 m bridge, sinusoidal road, speeds spread over 25–35 m/s
(so that every scenario of a batch takes about as many steps as the reference's 30 m/s run),
Δt by the automatic rule at the given travel per step (the study's 15 mm by default). Prints
the time per simulation and simulations per second of the reference solver (one run) and of
the batched runtime at each batch size, with ratios against the reference.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from vbigen.runtime.batched import simulate_batch
from vbigen.runtime.case import case_from_dict
from vbigen.runtime.simulate import simulate


def cases(count: int, travel_m: float) -> list:
    speeds = np.linspace(25.0, 35.0, count) if count > 1 else [30.0]
    return [case_from_dict({
        "bridge": {"preset": "paper-25"}, "road": {"profile": "sine"},
        "vehicles": [{"model": "paper-truck", "speed": float(v)}],
        "solver": {"travel_per_step": travel_m}}) for v in speeds]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 16, 119, 1000])
    parser.add_argument("--travel", type=float, default=0.015, help="travel per step (m)")
    args = parser.parse_args()
    reference_case = cases(1, args.travel)[0]
    start = time.perf_counter()
    result = simulate(reference_case)
    baseline = time.perf_counter() - start
    print(f"paper truck, paper-25, sine, {args.travel * 1e3:g} mm per step "
          f"({result.steps} steps at {reference_case.event.crossings[0].speed_m_s:g} m/s)")
    print(f"{'solver':<10} {'batch':>6} {'s per sim':>10} {'sims/s':>8} {'speed-up':>9}")
    print(f"{'reference':<10} {1:>6} {baseline:>10.3f} {1 / baseline:>8.2f} {1.0:>9.2f}")
    for size in args.sizes:
        batch = cases(size, args.travel)
        start = time.perf_counter()
        simulate_batch(batch)
        per_sim = (time.perf_counter() - start) / size
        print(f"{'batched':<10} {size:>6} {per_sim:>10.3f} {1 / per_sim:>8.2f} "
              f"{baseline / per_sim:>9.2f}")


if __name__ == "__main__":
    main()
