"""The study's cost model: time per batch step against the batch size, fitted.

    python bench/batch_cost.py [--backend numpy|numba]

Runs the first 8, 32, 120 and 240 congestion runs of the largest chunk on 25 m and 70 m (the
study's resolution, one process, best CPU time of two) and fits time per step of the longest
case = overhead + B × time per scenario-step, the two constants of ``BATCH_COST_S`` in
``runtime/sweeps/chunking.py``, on the batched step's backend that
sweeps and studies use by default (``batched.compiled_backend``) or the one given.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from vbigen.runtime.batched import compiled_backend
from vbigen.runtime.studies.paper_plan import build_plan
from vbigen.runtime.sweeps.chunking import chunks
from vbigen.runtime.sweeps.engine import execute_chunk, validate

SIZES = (8, 32, 120, 240)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backend", default=compiled_backend())
    backend = parser.parse_args().backend
    plan = build_plan()
    labels = {key: labels for key, labels in plan.entries}
    runs, items = list(plan), validate(plan)
    print(f"{backend} step")
    print(f"{'span (m)':>8} {'B':>4} {'steps':>6} {'per step (µs)':>14}")
    for span in (25.0, 70.0):
        chosen = [i for i, run in enumerate(runs) if labels[run.run_id]["span_m"] == span
                  and labels[run.run_id]["v2_m_s"] > 0]
        largest = max(chunks([items[i] for i in chosen]), key=len)
        points = []
        for size in SIZES:
            batch = [runs[chosen[i]] for i in largest[:size]]
            task = ("bench", [(r.run_id, r.case, False) for r in batch], backend)
            best = np.inf
            for _ in range(2):
                start = time.process_time()
                output = execute_chunk(task)
                best = min(best, time.process_time() - start)
            steps = max(row["steps"] for row in output.rows)
            points.append((len(batch), best / steps))
            print(f"{span:>8.0f} {len(batch):>4} {steps:>6} {best / steps * 1e6:>14.0f}")
        slope, overhead = np.polyfit(*zip(*points, strict=True), 1)
        print(f"{span:>8.0f} fit: {overhead * 1e6:.0f} µs per step + {slope * 1e6:.2f} µs per "
              "scenario-step")


if __name__ == "__main__":
    main()
