"""One worker's share of a search: one smooth objective for its starts (brackets or grid
cells), each maximised in turn, and their exact runs in one batch (package docstring, steps 3
and 4)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..results import Result
from .objective import SmoothObjective
from .variation import Varied, runs


@dataclass(frozen=True)
class Refinement:
    """What one worker refines: ``maximise(objective, *start, floor=…)`` from each of its
    ``starts``, best on the grid first, on one smooth objective (``SmoothObjective``'s
    arguments)."""

    varied: tuple[Varied, ...]
    objective: str
    theta_ref: tuple[float, ...]
    observe: tuple[int, ...]
    moment_ref_n_m: float
    modes: int | None
    maximise: Callable
    starts: tuple[tuple, ...]


def refine(case, task: Refinement) -> tuple[list[tuple[float, ...]], list[Result], int]:
    """In a worker: each start's maximising point θ, their exact runs in one batch, and the
    gradient evaluations spent. The first start sets the floor of the others: the least the
    maximum is at its point, J_p there less the most J_p exceeds the maximum."""
    smooth = SmoothObjective(case, task.varied, task.theta_ref, task.objective, task.observe,
                             task.moment_ref_n_m, modes=task.modes)
    sharpest = smooth.stages[-1].sharpness
    points, floor = [], None
    for start in task.starts:
        theta = np.atleast_1d(task.maximise(smooth, *start, floor=floor))
        points.append(tuple(map(float, theta)))
        if floor is None and len(points) < len(task.starts) \
                and smooth.excess(sharpest) is not None:
            floor = smooth(points[0], sharpest)[0] - smooth.excess(sharpest)
    return points, runs(case, (task.varied, points)), smooth.evaluations
