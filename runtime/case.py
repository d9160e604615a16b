"""Case files (TOML) → the objects of one simulation, validated before any work starts.

Tables: ``[bridge]`` (``preset`` or ``span``, ``E``, ``I``, ``mass``; ``damping_ratio``,
``damping``, ``elements``, ``stencil``, ``moment_stencil``, ``section_height``; keys beside a
preset override it), ``[road]`` (see ``road.road_from_table``), one ``[[vehicles]]`` table per
vehicle (``model``, ``speed``, ``x0``, ``acceleration``, ``params``) and ``[solver]``
(``scheme``, ``dt`` or ``steps_per_crossing`` or the automatic rule's ``travel_per_step``,
``uplift``, ``free_vibration``, ``method``).
SI units throughout: m, Pa, m⁴, kg/m, m/s, m/s², s.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

from ..modelgen.errors import InputError, require_keys, require_number
from .bridge import PRESETS, Beam, beam_from_preset
from .coupling import CoupledSystem
from .events import Crossing, Event
from .integrators import (
    AUTO_TRAVEL_PER_STEP_M,
    Scheme,
    check_stable,
    choose_time_step,
    scheme_named,
)
from .road import road_from_table
from .vehicles import load_vehicle

BRIDGE_KEYS = {"span": "span_m", "E": "youngs_modulus_pa", "I": "inertia_m4",
               "mass": "mass_per_length_kg_m", "damping_ratio": "damping_ratio",
               "damping": "damping", "elements": "elements", "stencil": "stencil",
               "moment_stencil": "moment_stencil", "section_height": "section_height_m"}
VEHICLE_KEYS = {"model", "speed", "x0", "acceleration", "params"}
SOLVER_KEYS = {"scheme", "dt", "steps_per_crossing", "travel_per_step", "uplift",
               "free_vibration", "method"}
METHODS = ("reference", "newton", "batched")


@dataclass(frozen=True)
class Case:
    """One simulation, ready to run."""

    beam: Beam
    event: Event
    scheme: Scheme
    dt_s: float
    dt_rule: str
    uplift: bool
    method: str


def beam_from_table(table: dict) -> Beam:
    require_keys("bridge", table, {"preset", *BRIDGE_KEYS})
    fields = {BRIDGE_KEYS[k]: v for k, v in table.items() if k != "preset"}
    if "preset" in table:
        if table["preset"] not in PRESETS:
            raise InputError("bridge.preset", table["preset"], f"one of {sorted(PRESETS)}")
    else:
        for key in ("span", "E", "I", "mass"):
            if key not in table:
                raise InputError(f"bridge.{key}", None, "a value (or give bridge.preset)")
    try:
        return beam_from_preset(table["preset"], **fields) if "preset" in table \
            else Beam(**fields)
    except InputError as error:  # name the case file's key, not the dataclass field
        key = next((k for k, f in BRIDGE_KEYS.items() if f == error.field), error.field)
        raise InputError(f"bridge.{key}", error.value, error.valid) from error


def crossing_from_table(i: int, table: dict, base: Path) -> Crossing:
    where = f"vehicles[{i}]"
    require_keys(where, table, VEHICLE_KEYS, {"model", "speed"})
    model = table["model"]
    if isinstance(model, str) and model.endswith(".toml") and not Path(model).is_absolute():
        model = str(base / model)
    params = table.get("params", {})
    if not isinstance(params, dict):
        raise InputError(f"{where}.params", params, "a table of parameter = value")
    vehicle = load_vehicle(model, field=f"{where}.model").with_parameters(params,
                                                                         f"{where}.params")
    return Crossing(vehicle, table["speed"], table.get("x0", 0.0), table.get("acceleration", 0.0))


def case_from_dict(raw: dict, base: Path = Path(".")) -> Case:
    """Validate a parsed case file; every refusal names the key, the value and the range."""
    require_keys("case", raw, {"bridge", "road", "vehicles", "solver"}, {"bridge", "vehicles"})
    beam = beam_from_table(raw["bridge"])
    road = road_from_table(raw.get("road", {"profile": "smooth"}), beam.span_m)
    vehicles = raw["vehicles"]
    if not isinstance(vehicles, list) or not vehicles:
        raise InputError("vehicles", vehicles, "one or more [[vehicles]] tables")
    solver = raw.get("solver", {})
    require_keys("solver", solver, SOLVER_KEYS)
    crossings = tuple(crossing_from_table(i, t, base) for i, t in enumerate(vehicles, start=1))
    event = Event(crossings, beam.span_m, road, solver.get("free_vibration", 0.0))
    scheme = scheme_named(solver.get("scheme", "wilson"))
    uplift = solver.get("uplift", True)
    if not isinstance(uplift, bool):
        raise InputError("solver.uplift", uplift, "true (tyres may lift off, F ≥ 0) or false")
    method = solver.get("method", "reference")
    if method not in METHODS:
        raise InputError("solver.method", method, f"one of {list(METHODS)}")
    highest_hz = max(float(c.vehicle.natural_frequencies_hz.max(initial=0.0)) for c in crossings)
    dt, rule = choose_time_step(
        dt_s=solver.get("dt"), steps_per_crossing=solver.get("steps_per_crossing"),
        crossing_times_s=[event.exit_time_of(c) - c.time_to_reach_m(0.0) for c in crossings],
        max_speed_m_s=event.max_speed_m_s, highest_vehicle_hz=highest_hz, element_m=beam.dx_m,
        travel_per_step_m=require_number("solver.travel_per_step",
                                         solver.get("travel_per_step", AUTO_TRAVEL_PER_STEP_M),
                                         low=0, low_open=True, high=beam.dx_m))
    check_stable(scheme, dt, CoupledSystem(beam, event, scheme, dt, uplift)
                 .highest_frequency_rad_s)
    return Case(beam, event, scheme, dt, rule, uplift, method)


def load_case(path: str | Path) -> Case:
    path = Path(path)
    if not path.is_file():
        raise InputError("CASE", str(path), "an existing case file (.toml)")
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as error:
        raise InputError("CASE", str(path), f"valid TOML ({error})") from error
    return case_from_dict(raw, path.parent)
