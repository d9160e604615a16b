"""Cutting a plan into chunks: runs of one structure and similar length per batch.

A batch of the batched runtime advances until its longest case ends, so runs of one structure
are sorted by their number of steps and cut where the estimated batch time — a time per step
plus a time per scenario-step times the batch size, times the longest case's steps
(``BATCH_COST_S``) — summed over the chunks is least, with at most ``CHUNK_CASES`` runs and
``CHUNK_SCENARIO_STEPS`` per chunk. Runs of the one-case solvers (reference, Newton) are chunks
of their own. The cut depends on the plan alone (NumPy's cost model), never on the executor or
the backend; the estimate printed before a run is the backend's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

CHUNK_CASES = 240
"""Cases of one structure per ``simulate_many`` call."""
CHUNK_SCENARIO_STEPS = 2_000_000
"""At most this many scenario-steps (cases × steps of the longest) per chunk: the batched
solver keeps about 150 bytes per scenario-step for the maxima at the end, so a chunk's records
stay near 300 MB."""
BATCH_COST_S = {"numpy": (1.3e-4, 7.3e-6), "numba": (1.7e-5, 4.1e-6)}
"""Cost model of a batch on each backend of the batched step: (s per step, s per
scenario-step), fitted by ``bench/batch_cost.py --backend B`` on one core (for "numba" the mean
of its two spans' fits). NumPy's cuts the chunks; each gives its backend's printed estimate."""
ONE_CASE_STEP_S = 1.5e-3
"""Time per step of the reference and Newton solvers at the paper's resolution, for the
estimate only."""


@dataclass(frozen=True)
class Item:
    """What chunking needs to know of a run."""

    run_id: str
    steps: int
    structure: tuple   # runs that may share a batch share it
    batched: bool      # the batched runtime runs it (else a one-case solver)


def chunks(items: list[Item]) -> list[list[int]]:
    """Indices of ``items`` cut into chunks, the most work first (so workers finish together),
    deterministic for a given list."""
    groups: dict[tuple, list[int]] = {}
    out = []
    for index, item in enumerate(items):
        if item.batched:
            groups.setdefault(item.structure, []).append(index)
        else:
            out.append([index])
    for members in groups.values():
        members.sort(key=lambda i: (items[i].steps, items[i].run_id))
        out += [members[a:b] for a, b in _cuts([items[i].steps for i in members])]
    return sorted(out, key=lambda c: (-estimated_time_s([items[i] for i in c]),
                                      items[c[0]].run_id))


def _cuts(steps: list[int]) -> list[tuple[int, int]]:
    """Least-time partition of runs sorted by steps into consecutive chunks (dynamic
    programming over the chunk ends): (start, stop) index pairs."""
    best = [0.0] + [math.inf] * len(steps)
    start = [0] * (len(steps) + 1)
    for stop in range(1, len(steps) + 1):
        longest = steps[stop - 1]
        for size in range(1, min(CHUNK_CASES, stop) + 1):
            if size > 1 and size * longest > CHUNK_SCENARIO_STEPS:
                break
            time_s = best[stop - size] + _batch_time_s(longest, size, "numpy")
            if time_s < best[stop]:
                best[stop], start[stop] = time_s, stop - size
    cuts, stop = [], len(steps)
    while stop:
        cuts.append((start[stop], stop))
        stop = start[stop]
    return cuts[::-1]


def estimated_time_s(chunk: list[Item], backend: str = "numpy") -> float:
    """The cost model's time of one chunk (s) on ``backend``, on an otherwise idle core."""
    if not chunk[0].batched:
        return sum(item.steps for item in chunk) * ONE_CASE_STEP_S
    return _batch_time_s(max(item.steps for item in chunk), len(chunk), backend)


def _batch_time_s(steps: int, cases: int, backend: str) -> float:
    """``BATCH_COST_S``'s time (s) of a batch of ``cases`` whose longest takes ``steps``."""
    per_step_s, per_scenario_step_s = BATCH_COST_S[backend]
    return steps * (per_step_s + per_scenario_step_s * cases)
