"""Case files (TOML) → the objects of one simulation, validated before any work starts.

Tables: ``[bridge]`` (``preset`` or ``span`` (one span) or ``spans`` (a continuous beam, span
lengths from the left), ``E``, ``I``, ``mass``; ``damping_ratio``, ``damping``, ``elements``,
``stencil``, ``moment_stencil``, ``section_height``, ``support_stiffness`` (one per support,
N/m, inf rigid), ``end_rotational_stiffness`` ([left, right], N·m/rad, 0 hinged, inf clamped)
and a ``[bridge.section]`` table of ``x`` with ``EI`` and/or ``mass`` along the deck; keys
beside a preset override it), ``[road]`` (see ``road.road_from_table``), one ``[[vehicles]]``
table per vehicle (``model``, ``speed``, ``x0``, ``acceleration``, ``direction``, ``params``;
``direction`` "right", the default, towards larger x, or "left", entering at x = L; ``x0``,
``speed`` and ``acceleration`` are along the vehicle's own travel, ``x0`` from its entry
support) and ``[solver]`` (``scheme``, ``dt`` or ``steps_per_crossing`` or the automatic rule's
``travel_per_step``, ``adaptive_step``: apply the Δt rule to the vehicles on the bridge only,
``uplift``, ``free_vibration``, ``method``, ``modes``: the batched solver's integrated modes, the
others following statically).
SI units throughout: m, Pa, m⁴, kg/m, m/s, m/s², s.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..modelgen.errors import InputError, require_keys, require_number
from ..modelgen.tomlfile import read_toml, require_table
from .bridge import PRESETS, Beam, Section, beam_from_preset, require_spans
from .coupling import CoupledSystem
from .events import Crossing, Event, travel_to_x_m
from .integrators import (
    AUTO_STEPS_PER_PERIOD,
    AUTO_TRAVEL_PER_STEP_M,
    Scheme,
    adaptive_pieces,
    adaptive_time_axis,
    check_stable,
    choose_time_step,
    scheme_named,
    time_axis,
    uniform_steps,
)
from .limits import (
    DEFAULT_MAX_MEMORY_GIB,
    DEFAULT_MAX_STEPS,
    MAX_CASE_FILE_BYTES,
    MAX_VEHICLES,
    PLAUSIBLE,
    Plausibility,
    check_budget,
    memory_bytes,
)
from .road import road_from_table
from .vehicles import VehicleModel, load_vehicle

BRIDGE_KEYS = {"span": "span_m", "E": "youngs_modulus_pa", "I": "inertia_m4",
               "mass": "mass_per_length_kg_m", "damping_ratio": "damping_ratio",
               "damping": "damping", "elements": "elements", "stencil": "stencil",
               "moment_stencil": "moment_stencil", "section_height": "section_height_m",
               "spans": "spans_m", "support_stiffness": "support_stiffness_n_m",
               "end_rotational_stiffness": "end_rotational_stiffness_n_m_rad",
               "section": "section"}
SECTION_KEYS = {"x": "x_m", "EI": "flexural_rigidity_n_m2", "mass": "mass_per_length_kg_m"}
VEHICLE_KEYS = {"model", "speed", "x0", "acceleration", "direction", "params"}
SOLVER_KEYS = {"scheme", "dt", "steps_per_crossing", "travel_per_step", "adaptive_step",
               "uplift", "free_vibration", "method", "modes", "allow_unphysical", "max_steps",
               "max_memory_gib"}
METHODS = ("auto", "reference", "newton", "batched")


@dataclass(frozen=True)
class Case:
    """One simulation, ready to run."""

    beam: Beam
    event: Event
    scheme: Scheme
    dt_s: float
    dt_rule: str
    times_s: np.ndarray | None  # the time grid when it is not uniform (adaptive_step)
    uplift: bool
    method: str
    modes: int | None = None  # integrated modes of the batched solver; None: all of them
    solver: dict = dataclasses.field(default_factory=dict)  # the [solver] table it came from
    #: inputs outside their plausible range, kept because of ``solver.allow_unphysical``
    warnings: tuple[str, ...] = ()

    @classmethod
    def from_toml(cls, path: str | Path) -> Case:
        """A case file, validated (``load_case``)."""
        return load_case(path)

    @classmethod
    def from_dict(cls, raw: dict, base: str | Path = ".") -> Case:
        """A dict shaped like a case file, validated; ``base`` resolves relative model paths.
        A vehicle's ``model`` may also be a ``Vehicle`` object."""
        return case_from_dict(raw, Path(base))

    def with_event(self, event: Event) -> Case:
        """The case for another event (speeds, positions), its time grid by the same rule."""
        return self._regridded(event, self.method, self.modes)

    def with_method(self, method: str) -> Case:
        """The same case on another solver with every mode (its budget counted again)."""
        return self._regridded(self.event, method, None)

    def _regridded(self, event: Event, method: str, modes: int | None) -> Case:
        return dataclasses.replace(self, event=event, method=method, modes=modes, **dict(zip(
            ("dt_s", "dt_rule", "times_s"),
            time_grid(self.beam, event, self.scheme, self.uplift, self.solver, method, modes),
            strict=True)))

    @property
    def method_chosen(self) -> bool:
        """Whether the tool chose the solver (``solver.method`` absent or "auto")."""
        return self.solver.get("method", "auto") == "auto"

    def with_moving_forces(self) -> Case:
        """The same case with every moving mass a moving force of the same weight (eq 3)."""
        crossings = tuple(dataclasses.replace(c, vehicle=c.vehicle.without_inertia())
                          for c in self.event.crossings)
        return self.with_event(dataclasses.replace(self.event, crossings=crossings))

    @property
    def has_moving_masses(self) -> bool:
        """Whether a vehicle carries a moving mass (eqs 4–5)."""
        return any(np.any(c.vehicle.rigid_mass > 0) for c in self.event.crossings)

    @property
    def steps(self) -> int:
        """Time steps of the run (counted, not allocated)."""
        return len(self.times_s) - 1 if self.times_s is not None else uniform_steps(
            self.event.duration_s, self.dt_s)

    def time_axis_s(self) -> np.ndarray:
        """t_0 = 0 … t_n (s): the adaptive grid, or steps of ``dt_s`` to the event's end."""
        return self.times_s if self.times_s is not None else time_axis(self.event.duration_s,
                                                                        self.dt_s)


def fastest_method(beam: Beam) -> str:
    """The solver ``solver.method = "auto"`` picks: the batched runtime with every mode, the
    reference solver's discrete model and the fastest of the three (README, "Solvers"), where it
    takes the beam's stencils; else the reference solver."""
    from .batched_deck import local_moment_factor

    return ("batched" if local_moment_factor(beam.stencil, beam.moment_stencil) is not None
            else "reference")


def beam_from_table(table: dict, plausibility: Plausibility | None = None) -> Beam:
    require_keys("bridge", table, {"preset", *BRIDGE_KEYS})
    fields = {BRIDGE_KEYS[k]: _sequence(k, v) for k, v in table.items()
              if k not in ("preset", "section")}
    if "section" in table:
        fields["section"] = _section(require_table("bridge.section", table["section"]))
    if "preset" in table:
        if table["preset"] not in PRESETS:
            raise InputError("bridge.preset", table["preset"], f"one of {sorted(PRESETS)}")
    else:
        for key in ("E", "I", "mass"):
            if key not in table:
                raise InputError(f"bridge.{key}", None, "a value (or give bridge.preset)")
    if "span" in table and "spans" in table:
        raise InputError("bridge.spans", table["spans"], "absent when bridge.span is given "
                         "(span: one simply supported span; spans: a continuous beam)")
    if "spans" in table:
        try:
            fields["span_m"] = sum(require_spans(fields["spans_m"]))
        except InputError as error:
            raise InputError("bridge.spans", error.value, error.valid) from error
    elif "span" in table:
        fields["spans_m"] = None
    elif "preset" not in table:
        raise InputError("bridge.span", None, "a value, or bridge.spans (or give "
                         "bridge.preset)")
    try:
        beam = beam_from_preset(table["preset"], **fields) if "preset" in table \
            else Beam(**fields)
    except InputError as error:  # name the case file's key, not the dataclass field
        raise InputError(f"bridge.{_key_of(error.field)}", error.value, error.valid) from error
    if plausibility is not None:
        for key, field in BRIDGE_KEYS.items():
            value = getattr(beam, field)
            if f"bridge.{key}" in PLAUSIBLE and value is not None \
                    and not (key == "span" and beam.spans_m is not None):
                plausibility.check(f"bridge.{key}", value)
        for i, span in enumerate(beam.spans if beam.spans_m is not None else (), start=1):
            plausibility.check(f"bridge.spans[{i}]", span, "bridge.span")
    return beam


def _sequence(key: str, value: object) -> object:
    """A TOML array as a tuple (a Beam is hashable); other values unchanged."""
    return tuple(value) if isinstance(value, list) else value


def _section(table: dict) -> Section:
    require_keys("bridge.section", table, set(SECTION_KEYS), {"x"})
    return Section(**{SECTION_KEYS[k]: _sequence(k, v) for k, v in table.items()})


def _key_of(field: str) -> str:
    """The case file's key of a Beam (or Section) field."""
    if field.startswith("section."):
        inner = field.removeprefix("section.")
        return "section." + next((k for k, f in SECTION_KEYS.items() if f == inner), inner)
    return next((k for k, f in BRIDGE_KEYS.items() if f == field), field)


def crossing_from_table(i: int, table: object, base: Path) -> Crossing:
    where = f"vehicles[{i}]"
    if not isinstance(table, dict):
        raise InputError(where, table, "a [[vehicles]] table of key = value pairs")
    require_keys(where, table, VEHICLE_KEYS, {"model", "speed"})
    model = table["model"]
    params = table.get("params", {})
    if not isinstance(params, dict):
        raise InputError(f"{where}.params", params, "a table of parameter = value")
    if not isinstance(model, VehicleModel):  # else the Python API's Vehicle object
        if not isinstance(model, str):
            raise InputError(f"{where}.model", model, "a built-in model name or the path of "
                                                      "a .toml description (a string)")
        if model.endswith(".toml") and not Path(model).is_absolute():
            model = str(base / model)
        model = load_vehicle(model, field=f"{where}.model")
    vehicle = model.with_parameters(params, f"{where}.params")
    return Crossing(vehicle, table["speed"], table.get("x0", 0.0), table.get("acceleration", 0.0),
                    table.get("direction", "right"))


def case_from_dict(raw: object, base: Path = Path(".")) -> Case:
    """Validate a parsed case file; every refusal names the key, the value and the range.

    Nothing is allocated before the case is known to fit its budgets (``limits``).
    """
    if not isinstance(raw, dict):
        raise InputError("case", raw, "a case: a table with [bridge], [[vehicles]] and "
                         "optional [road] and [solver]")
    require_keys("case", raw, {"bridge", "road", "vehicles", "solver"}, {"bridge", "vehicles"})
    solver = require_table("solver", raw.get("solver", {}))
    require_keys("solver", solver, SOLVER_KEYS)
    allow = solver.get("allow_unphysical", False)
    if not isinstance(allow, bool):
        raise InputError("solver.allow_unphysical", allow, "true (run inputs outside their "
                         "plausible ranges, with a warning) or false")
    plausibility = Plausibility(allow)
    beam = beam_from_table(require_table("bridge", raw["bridge"]), plausibility)
    road = road_from_table(require_table("road", raw.get("road", {"profile": "smooth"})),
                           beam.span_m, plausibility)
    vehicles = raw["vehicles"]
    if not isinstance(vehicles, list) or not vehicles:
        raise InputError("vehicles", vehicles, "one or more [[vehicles]] tables")
    if len(vehicles) > MAX_VEHICLES:
        raise InputError("vehicles", f"{len(vehicles)} tables",
                         f"at most {MAX_VEHICLES} [[vehicles]] tables")
    crossings = tuple(crossing_from_table(i, t, base) for i, t in enumerate(vehicles, start=1))
    event = Event(crossings, beam.span_m, road, solver.get("free_vibration", 0.0))
    for i, crossing in enumerate(crossings, start=1):
        for key, value in (("speed", crossing.speed_m_s), ("x0", crossing.x0_m),
                           ("acceleration", crossing.acceleration_m_s2)):
            plausibility.check(f"vehicles[{i}].{key}", value, f"vehicles.{key}")
    plausibility.check("solver.free_vibration", event.free_vibration_s)
    scheme = scheme_named(solver.get("scheme", "wilson"))
    uplift = solver.get("uplift", True)
    if not isinstance(uplift, bool):
        raise InputError("solver.uplift", uplift, "true (tyres may lift off, F ≥ 0) or false")
    method = solver.get("method", "auto")
    if method not in METHODS:
        raise InputError("solver.method", method, f"one of {list(METHODS)}")
    modes = solver.get("modes")
    if modes is not None:
        if method != "batched":
            raise InputError("solver.modes", modes, "absent unless solver.method = 'batched' "
                             "(the reference and newton solvers integrate every mode)")
        if isinstance(modes, bool) or not isinstance(modes, int) \
                or not 1 <= modes <= beam.n_modes:
            raise InputError("solver.modes", modes, f"an integer 1…{beam.n_modes} "
                             "(the beam's modes)")
    if method == "auto":
        method = fastest_method(beam)
    return Case(beam, event, scheme, *time_grid(beam, event, scheme, uplift, solver, method,
                                                modes), uplift, method, modes,
                solver=dict(solver), warnings=tuple(plausibility.warnings))


def time_grid(beam: Beam, event: Event, scheme: Scheme, uplift: bool, solver: dict,
              method: str = "reference", modes: int | None = None
              ) -> tuple[float, str, np.ndarray | None]:
    """Δt (the smallest step, s), the rule that set it and the adaptive grid (or None) of a
    ``[solver]`` table: ``dt``, ``steps_per_crossing``, ``travel_per_step``, ``adaptive_step``.

    The steps are counted and the run's memory estimated (``limits``) before the grid is built.
    """
    rule_inputs = step_rule(beam, solver)
    adaptive = solver.get("adaptive_step", False)
    if not isinstance(adaptive, bool):
        raise InputError("solver.adaptive_step", adaptive, "true (the step resolves the "
                         "vehicles on the bridge only) or false")
    if adaptive and rule_inputs["dt_s"] is not None:
        raise InputError("solver.adaptive_step", adaptive, "false when solver.dt is given (a "
                         "fixed step), or omit solver.dt")
    pieces = None
    if adaptive:
        pieces, rule = adaptive_plan(beam, event, rule_inputs)
        steps = sum(n for _, _, n in pieces)
        dt = min((b - a) / n for a, b, n in pieces)
        largest = max((b - a) / n for a, b, n in pieces)
    else:
        dt, rule = choose_time_step(
            crossing_times_s=[_crossing_time_s(event, c) for c in event.crossings],
            max_speed_m_s=event.max_speed_m_s, highest_vehicle_hz=max(
                _highest_hz(c) for c in event.crossings), **rule_inputs)
        steps, largest = uniform_steps(event.duration_s, dt), dt
    system = CoupledSystem(beam, event, scheme, dt, uplift)
    check_stable(scheme, largest, system.highest_frequency_rad_s)
    _check_budget(solver, event, steps, dt, memory_bytes(
        method, steps, beam.n_unknowns, system.n_dofs, system.n_axles,
        modes or beam.n_modes), beam.elements)
    if pieces is None:
        return dt, rule, None
    times = adaptive_time_axis(pieces)
    return float(np.diff(times).min()), rule, times


def _check_budget(solver: dict, event: Event, steps: int, dt_s: float,
                  memory: tuple[int, int], elements: int) -> None:
    """``limits.check_budget`` for one case, naming the input that makes the run costly."""
    max_steps = solver.get("max_steps", DEFAULT_MAX_STEPS)
    if isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1:
        raise InputError("solver.max_steps", max_steps, "an integer ≥ 1 (time steps of a run)")
    max_memory = require_number("solver.max_memory_gib",
                                solver.get("max_memory_gib", DEFAULT_MAX_MEMORY_GIB),
                                low=0, low_open=True)
    records, matrices = memory
    duration = event.duration_s
    approach = [c.time_to_reach_m(0.0) for c in event.crossings]
    first = int(np.argmax(approach))
    if matrices > records:
        cause = ("bridge.elements", elements)
    elif event.free_vibration_s > duration / 2:
        cause = ("solver.free_vibration", event.free_vibration_s)
    elif approach[first] > duration / 2:
        cause = (f"vehicles[{first + 1}].x0", event.crossings[first].x0_m)
    else:
        key = next((k for k in ("dt", "steps_per_crossing", "travel_per_step") if k in solver),
                   "max_steps")
        cause = (f"solver.{key}", solver.get(key, max_steps))
    check_budget(steps=steps, memory=records + matrices, max_steps=max_steps,
                 max_memory_gib=max_memory, cause=cause, duration_s=duration, dt_s=dt_s)


def _highest_hz(crossing: Crossing) -> float:
    return float(crossing.vehicle.natural_frequencies_hz.max(initial=0.0))


def _crossing_time_s(event: Event, crossing: Crossing) -> float:
    return event.exit_time_of(crossing) - crossing.time_to_reach_m(0.0)


def step_rule(beam: Beam, solver: dict) -> dict:
    """The ``choose_time_step`` arguments of a ``[solver]`` table, validated.

    Without ``travel_per_step`` the automatic rule's 7.5 mm, or one element if that is shorter.
    """
    travel = solver.get("travel_per_step")
    return {"dt_s": solver.get("dt"), "steps_per_crossing": solver.get("steps_per_crossing"),
            "element_m": beam.dx_m,
            "travel_per_step_m": min(AUTO_TRAVEL_PER_STEP_M, beam.dx_m) if travel is None
            else require_number("solver.travel_per_step", travel, low=0, low_open=True,
                                high=beam.dx_m)}


def adaptive_plan(beam: Beam, event: Event, rule_inputs: dict):
    """The time grid of ``solver.adaptive_step`` as ``adaptive_pieces``: each vehicle's step (by
    the case's rule, for that vehicle alone) while it can act on the bridge; otherwise the
    largest of those steps, at most 1/20 of the beam's first period. Returns the pieces and
    the rule.
    """
    windows, rules = [], []
    for crossing in event.crossings:
        exit_s = event.exit_time_of(crossing)
        dt, rule = choose_time_step(
            crossing_times_s=[_crossing_time_s(event, crossing)],
            max_speed_m_s=max(crossing.speed_m_s, crossing.speed_at_m_s(exit_s)),
            highest_vehicle_hz=_highest_hz(crossing), **rule_inputs)
        # the front axle may be excited from travel coordinate ``excited`` on: where the road
        # stops being level ahead of it (below x for a vehicle travelling right, above it left)
        road = event.road
        level_edge = road.level_until_m if crossing.sign > 0 else road.level_beyond_m
        excited = min(travel_to_x_m(level_edge, crossing.sign, event.span_m), 0.0)
        start = (crossing.time_to_reach_m(excited) - 2 * dt) if math.isfinite(excited) else 0.0
        windows.append((start, exit_s, dt))
        rules.append(rule)
    steps = [dt for _, _, dt in windows]
    first_period_s = 2 * math.pi / float(beam.frequencies_rad_s[0])
    free = min(max(steps), first_period_s / AUTO_STEPS_PER_PERIOD)
    pieces = adaptive_pieces(windows, event.duration_s, free)
    rule = rules[int(np.argmin(steps))]
    return pieces, f"adaptive: {rule} while a vehicle is on the bridge, larger " \
        f"steps otherwise ({sum(n for _, _, n in pieces)} steps)"


def load_case(path: str | Path) -> Case:
    path = Path(path)
    return case_from_dict(read_toml(path, "CASE", MAX_CASE_FILE_BYTES), path.parent)
