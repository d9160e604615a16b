"""The critical influential speed of one vehicle: a coarse batched grid brackets the peaks,
a safeguarded secant on the CasADi derivative refines each, the exact batched run checks it
(package docstring); the grid's chunks and the brackets run on every core."""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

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

DEFAULT_GRID_STEP_M_S = 1.0
DEFAULT_BRACKETS = 3


@dataclass(frozen=True)
class CriticalSpeed:
    """The speed of one vehicle that maximises the objective, with what it cost (SI units)."""

    vehicle: int                                   # 1-based, case-file order
    objective_name: str                            # "daf" or "daf_single"
    cis: float                                     # m/s
    objective: float                               # by ``simulate`` at the CIS
    cop: float                                     # x/L of the maximum at the CIS
    t_max_s: float
    local_maxima: tuple[tuple[float, float], ...]  # (speed m/s, objective), by speed
    refined: tuple[bool, ...]                      # which local maxima were refined
    simulations: int
    gradient_evaluations: int
    wall_s: float
    grid_m_s: tuple[float, ...] = dataclasses.field(repr=False, default=())
    grid_objective: tuple[float, ...] = dataclasses.field(repr=False, default=())
    result: Result | None = dataclasses.field(repr=False, default=None)

    def summary(self) -> dict:
        """The JSON object of ``vbigen critical-speed --json``."""
        return {
            "vehicle": self.vehicle, "objective_name": self.objective_name, "cis": self.cis,
            "objective": self.objective, "cop": self.cop, "t_max_s": self.t_max_s,
            "local_maxima": [list(m) for m in self.local_maxima],
            "local_maxima_refined": list(self.refined),
            "simulations": self.simulations,
            "gradient_evaluations": self.gradient_evaluations, "wall_s": self.wall_s,
            "units": {"cis": "m/s", "local_maxima": ["m/s", "objective"], "cop": "x/L",
                      "t_max_s": "s", "wall_s": "s"},
        }


def maximise_in_bracket(objective: SmoothObjective, low: float, high: float, start: float,
                        curvature: float | None = None, floor: float | None = None) -> float:
    """The speed in [low, high] where d J_p/dv = 0, by a safeguarded secant on the derivative.

    Each of ``objective.stages`` searches ``trust`` × (high − low)/2 around the last stage's
    speed (the whole bracket first): the smoothest objective locates the peak,
    the sharper ones only polish it, since at large p the maximum over nodes and steps has a
    kink wherever its argmax moves and the derivative jumps there. A stage keeps the interval
    [a, b] in which the derivative changes sign (a: positive, b: negative, once seen); a secant
    step that leaves it is replaced by bisection, or, towards an end whose sign is not known
    yet, by that end; a maximum at an end stops the stage there, as does a step of its own
    secant below ``tolerance``. ``curvature`` (d²J/dv² < 0) sizes the first step when known.
    ``floor``: a value of the maximum reached elsewhere; a peak whose J_p is below it after a
    stage is not sharpened further (J_p falls as p grows).
    """
    x = min(max(start, low), high)
    slope = curvature if curvature is not None and curvature < 0 else None
    half = 0.5 * (high - low)
    for stage in objective.stages:
        a, b = max(low, x - stage.trust * half), min(high, x + stage.trust * half)
        a_known = b_known = False
        previous = None
        for _ in range(stage.evaluations):
            _, (g,) = objective([x], stage.sharpness)
            if g > 0:
                a, a_known = x, True
            else:
                b, b_known = x, True
            if (x >= b and g >= 0) or (x <= a and g <= 0):
                break                                         # a maximum at an end
            if previous is not None and previous[0] != x:
                secant = (g - previous[1]) / (x - previous[0])
                if secant < 0:
                    slope = secant
            new = x - g / slope if slope is not None else x + math.copysign(half, g)
            if new >= b:
                new = 0.5 * (x + b) if b_known else b
            elif new <= a:
                new = 0.5 * (x + a) if a_known else a
            if previous is not None and abs(new - x) < stage.tolerance * half:
                break       # converged on this stage's own secant: stay where J_p is known
            previous, x = (x, g), new
        if floor is not None and objective([x], stage.sharpness)[0] < floor:
            break
    return x


def parabola(xs, ys) -> tuple[float | None, float | None]:
    """Vertex and second derivative of the parabola through three points (None if flat)."""
    (x0, x1, x2), (y0, y1, y2) = xs, ys
    d01, d12 = (y1 - y0) / (x1 - x0), (y2 - y1) / (x2 - x1)
    second = 2 * (d12 - d01) / (x2 - x0)
    if not second < 0:
        return None, None
    # the derivative of the parabola is d01 at (x0 + x1)/2 and has slope `second`
    vertex = 0.5 * (x0 + x1) - d01 / second
    return vertex, second


def bracket(speeds, values, i: int) -> tuple[float, float, float, float | None]:
    """The bracket of grid point i: its neighbours, and the vertex and curvature of the
    parabola through the three points where it has one (else the point itself)."""
    n = len(speeds)
    low, high = float(speeds[max(i - 1, 0)]), float(speeds[min(i + 1, n - 1)])
    begin, curvature = float(speeds[i]), None
    if 0 < i < n - 1:
        vertex, curvature = parabola(speeds[i - 1:i + 2], values[i - 1:i + 2])
        if vertex is not None:
            begin = float(vertex)
    return low, high, begin, None if curvature is None else float(curvature)


def critical_speed(case, vehicle: int, v_min: float, v_max: float, objective: str = "daf", *,
                   grid_step_m_s: float | None = None, brackets: int = DEFAULT_BRACKETS,
                   modes: int | None = None, workers: int | None = None) -> CriticalSpeed:
    """The speed of vehicle ``vehicle`` (1-based) in [v_min, v_max] maximising the objective.

    ``case`` is a case file path, a dict shaped like one or a ``Case``; the other vehicles keep
    their speeds and positions. A grid of ``grid_step_m_s`` (default 1 m/s, at most half the
    range) brackets the peaks; its best ``brackets`` local maxima are refined with CasADi
    derivatives and checked by the exact batched run (module docstring). ``modes``: dynamic
    modes of the smooth objective; ``workers``: processes (default: every core). Bad input
    is refused before any simulation.
    """
    start = time.perf_counter()
    case = as_case(case)
    check_modelled(case)
    check_uniform(case)
    objective = check_objective(objective)
    index = check_vehicle(case, vehicle)
    v_min, v_max = check_bounds("v_min, v_max", v_min, v_max, "m/s", positive=True)
    if grid_step_m_s is None:
        grid_step_m_s = min(DEFAULT_GRID_STEP_M_S, (v_max - v_min) / 2)
    if isinstance(grid_step_m_s, bool) or not isinstance(grid_step_m_s, (int, float)) \
            or not 0 < grid_step_m_s <= v_max - v_min:
        raise InputError("grid_step", grid_step_m_s, f"a step in (0, {v_max - v_min:g}] m/s")
    if isinstance(brackets, bool) or not isinstance(brackets, int) or brackets < 1:
        raise InputError("brackets", brackets, "an integer ≥ 1")
    check_modes(case, modes)
    check_workers(workers)
    varied = (Varied("speed", index, v_min, v_max),)
    check_corners(case, varied, "v_min, v_max")
    case = exact_case(case)

    with Workers(case, workers) as pool:
        # 1. coarse grid, batched
        n = max(3, math.ceil((v_max - v_min) / grid_step_m_s - 1e-9) + 1)
        speeds = np.linspace(v_min, v_max, n)
        grid = runs_at(pool, varied, [[v] for v in speeds])
        values = np.array([value_of(r, objective) for r in grid])
        peaks = [i for i in range(n) if values[i] >= values[max(i - 1, 0)]
                 and values[i] >= values[min(i + 1, n - 1)]]
        chosen = sorted(peaks, key=lambda i: -values[i])[:brackets]

        # 2. one smooth objective for every bracket, observing near the brackets' COPs,
        # built by each worker for the brackets dealt to it
        near = sorted({j for i in chosen for j in (i - 1, i, i + 1) if 0 <= j < n})
        best = int(np.argmax(values))
        denominator = (grid[best].max_static_moment_n_m if objective == "daf"
                       else grid[best].max_static_moment_single_n_m)
        observe = tuple(observation_window(case.beam, [grid[j].cop for j in near]))
        shares = deal(chosen, pool.count)
        tasks = [Refinement(varied, objective, (float(speeds[best]),), observe, denominator,
                            modes, maximise_in_bracket,
                            tuple(bracket(speeds, values, i) for i in mine))
                 for mine in shares]
        # 3. refine each bracket, 4. check by the exact run
        refined = pool.map(refine, tasks)

    maxima: dict[int, tuple[float, float, Result, bool]] = {}
    evaluations = 0
    for mine, (found, results, spent) in zip(shares, refined, strict=True):
        evaluations += spent
        for i, (v,), result in zip(mine, found, results, strict=True):
            kept = value_of(result, objective) >= values[i]
            maxima[i] = ((v, value_of(result, objective), result, True) if kept else
                         (float(speeds[i]), float(values[i]), grid[i], False))
    listed = sorted([(v, value, r) for v, value, _, r in maxima.values()]
                    + [(float(speeds[i]), float(values[i]), False) for i in peaks
                       if i not in maxima])
    cis, value, result, _ = max(maxima.values(), key=lambda m: m[1])
    return CriticalSpeed(
        vehicle=index + 1, objective_name=objective, cis=float(cis), objective=float(value),
        cop=result.cop, t_max_s=result.t_max_s,
        local_maxima=tuple((v, x) for v, x, _ in listed),
        refined=tuple(r for *_, r in listed), simulations=n + len(chosen),
        gradient_evaluations=evaluations, wall_s=time.perf_counter() - start,
        grid_m_s=tuple(float(v) for v in speeds), grid_objective=tuple(map(float, values)),
        result=result)
