"""What a critical-speed search varies — a vehicle's speed or its spacing behind vehicle 1 —
the cases those values make and their runs, and the checks made before any simulation."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ...modelgen.errors import InputError
from ..case import Case, fastest_method
from ..events import Event
from ..results import Result
from ..simulate import simulate_many
from .workers import Workers

OBJECTIVES = ("daf", "daf_single")


@dataclass(frozen=True)
class Varied:
    """One varied quantity: a vehicle's speed (m/s) or its spacing behind vehicle 1 (m).

    ``vehicle`` is 0-based. A spacing s places that vehicle's front axle at x0 = x0_1 − s.
    """

    kind: str          # "speed" | "spacing"
    vehicle: int
    low: float
    high: float

    @property
    def label(self) -> str:
        return f"{self.kind}:{self.vehicle + 1}"

    @property
    def unit(self) -> str:
        return "m/s" if self.kind == "speed" else "m"


def check_uniform(case: Case) -> None:
    if case.times_s is not None:
        raise InputError("solver.adaptive_step", True, "false for the critical-speed search (its "
                         "gradient model takes steps of one Δt)")


def with_motion(case: Case, speeds_m_s, x0s_m) -> Case:
    """The case with new vehicle speeds and initial positions, Δt by the case's own rule."""
    crossings = tuple(dataclasses.replace(c, speed_m_s=float(v), x0_m=float(x))
                      for c, v, x in zip(case.event.crossings, speeds_m_s, x0s_m, strict=True))
    return case.with_event(Event(crossings, case.event.span_m, case.event.road,
                                 case.event.free_vibration_s))


def motion(case: Case, varied: tuple[Varied, ...], theta) -> tuple[list, list]:
    """Speeds and x0 of every vehicle at the varied values θ (numbers or CasADi symbols)."""
    speeds = [c.speed_m_s for c in case.event.crossings]
    x0s = [c.x0_m for c in case.event.crossings]
    for quantity, value in zip(varied, [theta[i] for i in range(len(varied))], strict=True):
        if quantity.kind == "speed":
            speeds[quantity.vehicle] = value
    first = x0s[0]
    for quantity, value in zip(varied, [theta[i] for i in range(len(varied))], strict=True):
        if quantity.kind == "spacing":
            x0s[quantity.vehicle] = first - value
    return speeds, x0s


def case_at(case: Case, varied: tuple[Varied, ...], theta) -> Case:
    return with_motion(case, *motion(case, varied, [float(t) for t in theta]))


def exact_case(case: Case) -> Case:
    """The case on the batched runtime with every mode (``solver.method = "batched"``, ``modes``
    None), which is the reference solver's discrete model; the case itself where that runtime
    does not take its stencils."""
    return case.with_method("batched") if fastest_method(case.beam) == "batched" else case


def runs(case: Case, task: tuple[tuple[Varied, ...], list]) -> list[Result]:
    """The runs of the case at the points θ of ``task`` = (varied, points): one
    ``simulate_many`` batch."""
    varied, points = task
    return simulate_many([case_at(case, varied, theta) for theta in points])


def runs_at(workers: Workers, varied: tuple[Varied, ...], points: list) -> list[Result]:
    """The runs of the workers' case at the points θ, in order: one ``simulate_many`` batch
    per worker, every worker's points spread over the whole list (alike step counts)."""
    share = min(workers.count, len(points))
    done = workers.map(runs, [(varied, points[k::share]) for k in range(share)])
    results: list = [None] * len(points)
    for k, chunk in enumerate(done):
        results[k::share] = chunk
    return results


def value_of(result: Result, objective: str) -> float:
    return float(getattr(result, objective))


def check_modes(case: Case, modes: object) -> None:
    """``modes``: None or the dynamic modes of the smooth objective, 1 … N − 1."""
    n = case.beam.elements - 1
    if modes is not None and (isinstance(modes, bool) or not isinstance(modes, int)
                              or not 1 <= modes <= n):
        raise InputError("modes", modes, f"None or an integer in [1, {n}]")


def check_workers(workers: object) -> None:
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise InputError("workers", workers, "None (every core) or an integer ≥ 1 (processes)")


def check_objective(objective: object) -> str:
    if objective not in OBJECTIVES:
        raise InputError("objective", objective, f"one of {list(OBJECTIVES)}")
    return objective


def check_modelled(case: Case) -> None:
    """The smooth objective's step has tyres and moving forces on one uniform hinged span
    (the sine basis) only: refuse moving masses (eqs 4–5) and other bridges before any work,
    pointing to a sweep, whose runs include them."""
    if not case.beam.is_simple:
        raise InputError("bridge", f"{len(case.beam.spans)} span(s)", "one uniform simply "
                         "supported span with rigid supports: the critical-speed search does "
                         "not model continuous, elastically supported, restrained or varying "
                         "beams yet (`vbigen sweep` over the speed does)")
    for i, crossing in enumerate(case.event.crossings, start=1):
        if np.any(crossing.vehicle.rigid_mass > 0):
            raise InputError(f"vehicles[{i}].model", crossing.vehicle.name,
                             "a vehicle without moving-mass inertia: the critical-speed search "
                             "does not model moving masses yet (`vbigen sweep` over the speed "
                             "does)")


def check_vehicle(case: Case, vehicle: object, field: str = "vehicle") -> int:
    """1-based vehicle number in case-file order → 0-based index."""
    n = len(case.event.crossings)
    if isinstance(vehicle, bool) or not isinstance(vehicle, int) or not 1 <= vehicle <= n:
        raise InputError(field, vehicle, f"an integer in [1, {n}]: the case's vehicles in "
                         "file order")
    return vehicle - 1


def check_bounds(field: str, low: object, high: object, unit: str, *,
                  positive: bool) -> tuple[float, float]:
    for value in (low, high):
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value) or (positive and value <= 0):
            raise InputError(field, [low, high], f"two finite {'positive ' if positive else ''}"
                             f"bounds LOW < HIGH in {unit}")
    if not low < high:
        raise InputError(field, [low, high], f"LOW < HIGH in {unit} (a non-empty range)")
    return float(low), float(high)


def check_corners(case: Case, varied: tuple[Varied, ...], field: str) -> None:
    """Refuse a box whose corners the case cannot run (Δt rule, x0 on the bridge)."""
    for corner in np.ndindex(*(2,) * len(varied)):
        theta = [q.high if c else q.low for q, c in zip(varied, corner, strict=True)]
        try:
            case_at(case, varied, theta)
        except InputError as error:
            raise InputError(field, theta, f"values the case can run: {error}") from error


def parse_varied(case: Case, specs: list[str], field: str = "--vary") -> tuple[Varied, ...]:
    """``speed:N:LOW:HIGH`` (m/s) and ``spacing:LOW:HIGH`` or ``spacing:N:LOW:HIGH`` (m).

    A spacing s puts vehicle N's front axle (default: vehicle 2) s behind vehicle 1's at t = 0.
    """
    if not 1 <= len(specs) <= 3:
        raise InputError(field, specs, "one to three of speed:N:LOW:HIGH, spacing:LOW:HIGH")
    varied = []
    for spec in specs:
        parts = str(spec).split(":")
        try:
            if parts[0] == "speed" and len(parts) == 4:
                vehicle, low, high = int(parts[1]), float(parts[2]), float(parts[3])
            elif parts[0] == "spacing" and len(parts) in (3, 4):
                vehicle = int(parts[1]) if len(parts) == 4 else 2
                low, high = float(parts[-2]), float(parts[-1])
            else:
                raise ValueError(spec)
        except ValueError:
            raise InputError(field, spec, "speed:N:LOW:HIGH (m/s) or spacing[:N]:LOW:HIGH (m), "
                             "N the vehicle in case-file order") from None
        index = check_vehicle(case, vehicle, f"{field} {spec}")
        if parts[0] == "spacing" and index == 0:
            raise InputError(f"{field} {spec}", vehicle, "a vehicle ≥ 2: the spacing is "
                             "measured behind vehicle 1")
        low, high = check_bounds(f"{field} {spec}", low, high,
                                  "m/s" if parts[0] == "speed" else "m",
                                  positive=parts[0] == "speed")
        quantity = Varied(parts[0], index, low, high)
        if any((q.kind, q.vehicle) == (quantity.kind, quantity.vehicle) for q in varied):
            raise InputError(field, specs, f"each quantity once ({quantity.label} repeated)")
        varied.append(quantity)
    return tuple(varied)
