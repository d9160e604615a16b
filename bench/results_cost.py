"""What the deflection, acceleration and shear results add to the batched solver's time.

    python bench/results_cost.py

64 scenarios of the paper truck (speeds 10–40 m/s, a sine road) on paper-25, 5 modes, 4000
steps per crossing, in one process: the solver as it is ("after") against the same solver with
the per-step recording of q and q̈ and the end-of-run ``_Recorder.responses`` pass switched off
("before": the moment, DAF, COP and contact results only). Best wall time of three of each,
interleaved; prints a table with the ratio.
"""

from __future__ import annotations

import time
from unittest import mock

import numpy as np
from vbigen.runtime import batched
from vbigen.runtime.batched import simulate_batch
from vbigen.runtime.case import case_from_dict

SCENARIOS, REPEATS = 64, 3


def cases():
    return [case_from_dict({
        "bridge": {"preset": "paper-25"},
        "road": {"profile": "sine", "amplitude": 0.005, "wavelength": 4.0 + 0.05 * i},
        "vehicles": [{"model": "paper-truck", "speed": v}],
        "solver": {"method": "batched", "modes": 5, "steps_per_crossing": 4000}})
        for i, v in enumerate(np.linspace(10.0, 40.0, SCENARIOS))]


def without_responses(t, live):
    """The ``responses`` pass left out: placeholder ones of the right shapes (timing only)."""
    B = live.shape[1]
    one = np.ones(B)
    return {"deflection": one, "static_deflection": one, "acceleration": one,
            "acceleration_node": np.zeros(B, int), "t_acceleration": one,
            "shear": np.ones((B, 2)), "static_shear": np.ones((B, 2))}


def timed(batch) -> float:
    start = time.perf_counter()
    simulate_batch(batch, midspan=False)
    return time.perf_counter() - start


def main() -> None:
    batch = cases()
    before, after = np.inf, np.inf
    for _ in range(REPEATS):
        with mock.patch.object(batched._Recorder, "_keep_responses", lambda *a: None), \
                mock.patch.object(batched._Recorder, "responses",
                                  lambda self, t, live: without_responses(t, live)):
            before = min(before, timed(batch))
        after = min(after, timed(batch))
    steps = max(c.steps for c in batch)
    print(f"{'scenarios':>9} {'steps':>6} {'before (s)':>11} {'after (s)':>10} {'ratio':>6}")
    print(f"{len(batch):>9} {steps:>6} {before:>11.3f} {after:>10.3f} {after / before:>6.3f}")


if __name__ == "__main__":
    main()
