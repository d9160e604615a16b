"""The worst event in a box of speeds and spacing: a batched grid, L-BFGS-B on the smooth
objective within the cells of its best points, the exact batched runs check them (package
docstring); the grid's chunks and the starts run on every core."""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from ...modelgen.errors import InputError
from ..results import Result
from ..simulate import as_case
from .objective import SmoothObjective, observation_window
from .refine import Refinement, refine
from .variation import (
    Varied,
    check_bounds,
    check_corners,
    check_modelled,
    check_modes,
    check_objective,
    check_uniform,
    check_vehicle,
    check_workers,
    exact_case,
    runs_at,
    value_of,
)
from .workers import Workers, deal


@dataclass(frozen=True)
class WorstEvent:
    """The worst event in a box of speeds and spacing, with the paper comparison (SI units)."""

    varied: tuple[Varied, ...]
    objective_name: str
    point: tuple[float, ...]                       # one value per varied quantity
    objective: float                               # by ``simulate`` at the point
    daf: float
    daf_single: float
    cop: float
    local_maxima: tuple[tuple[tuple[float, ...], float], ...]
    simulations: int
    gradient_evaluations: int
    wall_s: float
    grid_best: tuple[tuple[float, ...], float]
    result: Result | None = dataclasses.field(repr=False, default=None)

    def summary(self) -> dict:
        return {
            "varied": [v.label for v in self.varied],
            "point": {v.label: x for v, x in zip(self.varied, self.point, strict=True)},
            "objective_name": self.objective_name, "objective": self.objective,
            "daf": self.daf, "daf_single": self.daf_single, "cop": self.cop,
            "local_maxima": [[*p, value] for p, value in self.local_maxima],
            "grid_best": [*self.grid_best[0], self.grid_best[1]],
            "simulations": self.simulations,
            "gradient_evaluations": self.gradient_evaluations, "wall_s": self.wall_s,
            "units": {v.label: v.unit for v in self.varied} | {"cop": "x/L", "wall_s": "s"},
        }


#: Grid points per varied quantity by the number of quantities (a 1 m/s or 1 m grid for one).
DEFAULT_POINTS = {2: 9, 3: 5}
DEFAULT_STARTS = 3


def worst_event(case, varied: tuple[Varied, ...], objective: str = "daf_single", *,
                points: int | None = None, starts: int = DEFAULT_STARTS,
                modes: int | None = None, workers: int | None = None) -> WorstEvent:
    """The event in the box ``varied`` (speeds, spacing) that maximises the objective.

    A batched grid of ``points`` per quantity covers the box; its best ``starts`` local maxima
    are refined by L-BFGS-B on the smooth objective within their grid cells (module docstring)
    and checked by the exact batched run; ``workers``: processes (default: every core). Bad
    input is refused before any simulation.
    """
    begin = time.perf_counter()
    case = as_case(case)
    check_modelled(case)
    check_uniform(case)
    objective = check_objective(objective)
    varied = tuple(varied)
    if not 1 <= len(varied) <= 3:
        raise InputError("varied", varied, "one to three quantities")
    for q in varied:
        if q.kind not in ("speed", "spacing"):
            raise InputError("varied", q, "quantities of kind 'speed' or 'spacing'")
        check_vehicle(case, q.vehicle + 1 if isinstance(q.vehicle, int) else q.vehicle,
                       f"varied {q.label}")
        check_bounds(f"varied {q.label}", q.low, q.high, q.unit, positive=q.kind == "speed")
    if len({(q.kind, q.vehicle) for q in varied}) < len(varied):
        raise InputError("varied", [q.label for q in varied], "each quantity once")
    if points is None:
        points = DEFAULT_POINTS.get(len(varied))
    if points is not None and (isinstance(points, bool) or not isinstance(points, int)
                               or points < 3):
        raise InputError("points", points, "an integer ≥ 3 (grid points per quantity)")
    if isinstance(starts, bool) or not isinstance(starts, int) or starts < 1:
        raise InputError("starts", starts, "an integer ≥ 1")
    check_modes(case, modes)
    check_workers(workers)
    check_corners(case, varied, "varied")
    case = exact_case(case)

    axes = [np.linspace(q.low, q.high, points if points is not None else
                        max(3, math.ceil(q.high - q.low - 1e-9) + 1)) for q in varied]
    shape = tuple(len(a) for a in axes)
    cells = list(np.ndindex(*shape))
    grid_points = [tuple(float(axes[k][i]) for k, i in enumerate(cell)) for cell in cells]

    def neighbours(cell):
        for k in range(len(shape)):
            for step in (-1, 1):
                j = cell[k] + step
                if 0 <= j < shape[k]:
                    yield cell[:k] + (j,) + cell[k + 1:]

    with Workers(case, workers) as pool:
        grid = runs_at(pool, varied, grid_points)
        values = np.array([value_of(r, objective) for r in grid]).reshape(shape)
        peaks = [c for c in cells if all(values[c] >= values[n] for n in neighbours(c))]
        chosen = sorted(peaks, key=lambda c: -values[c])[:starts]
        flat = {c: i for i, c in enumerate(cells)}
        best_cell = chosen[0]
        best = grid[flat[best_cell]]
        denominator = (best.max_static_moment_n_m if objective == "daf"
                       else best.max_static_moment_single_n_m)
        spacing = np.array([a[1] - a[0] for a in axes])
        low_box, high_box = np.array([q.low for q in varied]), np.array([q.high for q in varied])
        near = {flat[c] for p in chosen for c in (p, *neighbours(p))}
        observe = tuple(observation_window(case.beam, [grid[i].cop for i in near]))

        def start_in(cell):  # the grid point and its cell, within the box
            theta = np.array(grid_points[flat[cell]])
            return (tuple(theta), tuple(np.maximum(low_box, theta - spacing)),
                    tuple(np.minimum(high_box, theta + spacing)))

        shares = deal(chosen, pool.count)
        tasks = [Refinement(varied, objective, grid_points[flat[best_cell]], observe,
                            denominator, modes, maximise_in_box,
                            tuple(start_in(cell) for cell in mine))
                 for mine in shares]
        refined = pool.map(refine, tasks)

    by_cell = {}
    evaluations = 0
    for mine, (found, results, spent) in zip(shares, refined, strict=True):
        evaluations += spent
        for cell, theta, result in zip(mine, found, results, strict=True):
            by_cell[cell] = ((theta, value_of(result, objective), result)
                             if value_of(result, objective) >= values[cell] else
                             (grid_points[flat[cell]], float(values[cell]), grid[flat[cell]]))
    maxima = [by_cell[cell] for cell in chosen]
    point, value, result = max(maxima, key=lambda m: m[1])
    return WorstEvent(
        varied=varied, objective_name=objective, point=point, objective=value,
        daf=result.daf, daf_single=result.daf_single, cop=result.cop,
        local_maxima=tuple((p, v) for p, v, _ in maxima), simulations=len(cells) + len(chosen),
        gradient_evaluations=evaluations, wall_s=time.perf_counter() - begin,
        grid_best=(grid_points[flat[best_cell]], float(values[best_cell])), result=result)


def maximise_in_box(objective: SmoothObjective, start, low, high,
                    floor: float | None = None) -> np.ndarray:
    """Maximise J_p over the box [low, high] from ``start``: L-BFGS-B (bounds by projection)
    at each of ``objective.stages``, each searching ``trust`` of the box around the last
    stage's point, in coordinates scaled to the box; the best point seen ends a stage. A
    start whose best J_p is below ``floor`` after a stage is not sharpened further."""
    low, high = np.asarray(low, float), np.asarray(high, float)
    scale = np.where(high > low, 0.5 * (high - low), 1.0)
    x = np.asarray(start, float)
    for stage in objective.stages:
        origin = x
        lower = np.maximum(low, origin - stage.trust * scale)
        upper = np.minimum(high, origin + stage.trust * scale)
        seen = []

        def negative(u, origin=origin, sharpness=stage.sharpness, seen=seen):
            value, gradient = objective(origin + u * scale, sharpness)
            seen.append((value, origin + u * scale))
            return -value, -gradient * scale

        scipy.optimize.minimize(negative, np.zeros_like(x), jac=True, method="L-BFGS-B",
                                bounds=list(zip((lower - origin) / scale,
                                                (upper - origin) / scale, strict=True)),
                                options={"maxfun": stage.evaluations, "ftol": 1e-12,
                                         "gtol": 1e-9})
        value, x = max(seen, key=lambda s: s[0])                    # the best point seen
        x = np.clip(x, low, high)
        if floor is not None and value < floor:
            break
    return x
