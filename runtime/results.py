"""What the engineer asks of a simulation: DAF, COP, maxima, contact loss (DESIGN §1).

- ``daf``: max over x and t of the dynamic sagging moment over the max of the static moment of
  the same event (all vehicles, the same static axle loads at the same positions);
- ``daf_single``: the same dynamic maximum over the static maximum of the first vehicle alone
  (the normalisation of the paper's Table 4);
- ``cop``: x/L where the dynamic maximum occurs, with its time ``t_max_s``;
- stresses |σ| = M (h/2)/I (eqs 25–27, eq 26 read as M = EI y'') when a section height is given;
- deflection, deck acceleration, support shear and axle-force extremes (DESIGN §1.8–§1.11).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .bridge import on_span
from .coupling import CoupledSystem
from .stepping import History


@dataclass(frozen=True)
class ContactLoss:
    """An interval in which one axle carried nothing (tyre off the road)."""

    vehicle: int
    axle: str
    t_start_s: float
    t_end_s: float
    x_start_m: float
    x_end_m: float


@dataclass(frozen=True)
class SpanEffect:
    """The sagging moment of one span (N·m): its largest dynamic value over the span's
    nodes and the steps, where (x, m from the left end) and when (t, s), and the largest
    static moment over the same span of all vehicles and of the first vehicle alone."""

    span: int                  # 1-based, from the left
    max_moment_n_m: float
    max_static_moment_n_m: float
    max_static_moment_single_n_m: float
    x_m: float
    t_s: float

    @property
    def daf(self) -> float | None:
        """max_moment/max_static_moment (None where the static loads never sag the span)."""
        return _ratio(self.max_moment_n_m, self.max_static_moment_n_m)

    @property
    def daf_single(self) -> float | None:
        return _ratio(self.max_moment_n_m, self.max_static_moment_single_n_m)

    def summary(self) -> dict:
        return {"span": self.span, "max_moment": self.max_moment_n_m,
                "max_static_moment": self.max_static_moment_n_m,
                "max_static_moment_single": self.max_static_moment_single_n_m,
                "daf": self.daf, "daf_single": self.daf_single, "x": self.x_m, "t": self.t_s}


@dataclass(frozen=True)
class SupportEffect:
    """One support (from the left): its largest reaction (N, upward) and the static loads',
    and over an interior support the most hogging moment (N·m, negative), when, and the most
    hogging static moments of all vehicles and of the first vehicle alone (None at the ends)."""

    support: int               # 1-based, from the left
    x_m: float
    max_reaction_n: float
    max_static_reaction_n: float
    min_moment_n_m: float | None = None
    min_static_moment_n_m: float | None = None
    min_static_moment_single_n_m: float | None = None
    t_s: float | None = None

    @property
    def daf(self) -> float | None:
        """min_moment/min_static_moment: the hogging DAF (None without hogging)."""
        return _hogging_ratio(self.min_moment_n_m, self.min_static_moment_n_m)

    @property
    def daf_single(self) -> float | None:
        return _hogging_ratio(self.min_moment_n_m, self.min_static_moment_single_n_m)

    def summary(self) -> dict:
        return {"support": self.support, "x": self.x_m, "min_moment": self.min_moment_n_m,
                "min_static_moment": self.min_static_moment_n_m,
                "min_static_moment_single": self.min_static_moment_single_n_m,
                "daf": self.daf, "daf_single": self.daf_single, "t": self.t_s,
                "max_reaction": self.max_reaction_n,
                "max_static_reaction": self.max_static_reaction_n}


def _ratio(dynamic, static) -> float | None:
    """dynamic/static where the static effect is positive, else None."""
    return None if static is None or not static > 0 else dynamic / static


def _hogging_ratio(dynamic, static) -> float | None:
    """dynamic/static where the static effect is hogging (negative), else None."""
    return None if dynamic is None or static is None else _ratio(-dynamic, -static)


SPAN_UNITS = {"span": "1", "max_moment": "N*m", "max_static_moment": "N*m",
              "max_static_moment_single": "N*m", "daf": "1", "daf_single": "1", "x": "m",
              "t": "s"}
SUPPORT_UNITS = {"support": "1", "x": "m", "min_moment": "N*m", "min_static_moment": "N*m",
                 "min_static_moment_single": "N*m", "daf": "1", "daf_single": "1", "t": "s",
                 "max_reaction": "N", "max_static_reaction": "N"}
"""Units of the ``spans`` and ``supports`` objects of ``Result.summary``."""


@dataclass(frozen=True)
class Result:
    """The quantities of one simulation, SI units (N·m, Pa, s, m, N, m/s²): moments sagging
    positive, deflections downward positive, shear per support from the left, axle forces per
    stacked axle (vehicle by vehicle, front to rear) over the steps it is on the span."""

    daf: float
    daf_single: float
    cop: float
    t_max_s: float
    max_moment_n_m: float
    max_static_moment_n_m: float
    max_static_moment_single_n_m: float
    max_stress_pa: float | None
    lost_contact: tuple[ContactLoss, ...]
    steps: int
    dt_s: float
    dt_rule: str
    iterations_max: int
    iterations_total: int
    solver: str
    max_deflection_m: float
    max_static_deflection_m: float
    daf_deflection: float
    max_acceleration_m_s2: float
    max_acceleration_x: float
    t_max_acceleration_s: float
    max_shear_n: tuple[float, ...]
    max_static_shear_n: tuple[float, ...]
    daf_shear: tuple[float | None, ...]    # None where the static reaction is never upward
    max_axle_force_n: tuple[float | None, ...]
    min_axle_force_n: tuple[float | None, ...]
    static_axle_load_n: tuple[float, ...]
    spans: tuple[SpanEffect, ...] = ()
    supports: tuple[SupportEffect, ...] = ()
    midspan: dict = field(repr=False, default_factory=dict)
    history: History | None = field(repr=False, default=None)
    #: on request (``keep_history``): ``x_m`` (interior nodes), ``deflection_m`` (upward) and
    #: ``moment_n_m`` fields of shape (n_t, N-1), ``static_moment_n_m``,
    #: ``static_deflection_m`` (downward) and ``acceleration_m_s2`` (upward) likewise
    fields: dict = field(repr=False, default_factory=dict)
    #: inputs outside their plausible range that ``solver.allow_unphysical`` let through
    warnings: tuple[str, ...] = ()

    def summary(self) -> dict:
        """The JSON object of ``vbigen simulate --json``: the scalar fields under their own
        names, contact losses as objects, and the unit of every number (README)."""
        return {
            **{name: (list(value) if isinstance(value := getattr(self, name), tuple) else value)
               for name in SUMMARY_FIELDS},
            "lost_contact": [vars(c) for c in self.lost_contact],
            "spans": [s.summary() for s in self.spans],
            "supports": [s.summary() for s in self.supports],
            "warnings": list(self.warnings),
            "units": {**UNITS, "spans": SPAN_UNITS, "supports": SUPPORT_UNITS},
        }


@dataclass(frozen=True)
class Column:
    """One column of a result table: arrow type name, SI unit, what it holds."""

    name: str
    kind: str          # float64 | int64 | string | bool | list<float64>
    unit: str
    description: str


RESULT_COLUMNS = (
    Column("daf", "float64", "1", "max dynamic moment / max static moment of the same event"),
    Column("daf_single", "float64", "1", "max dynamic moment / max static moment of the first "
           "vehicle alone (Table 4's normalisation)"),
    Column("cop", "float64", "x/L", "where the dynamic maximum occurs"),
    Column("t_max_s", "float64", "s", "when the dynamic maximum occurs"),
    Column("max_moment_n_m", "float64", "N*m", "max sagging moment over x and t"),
    Column("max_static_moment_n_m", "float64", "N*m", "max static moment of the event"),
    Column("max_static_moment_single_n_m", "float64", "N*m", "max static moment of the first "
           "vehicle alone"),
    Column("max_stress_pa", "float64", "Pa", "max extreme-fibre stress (null without a "
           "section height)"),
    Column("steps", "int64", "1", "time steps"),
    Column("dt_s", "float64", "s", "smallest time step"),
    Column("dt_rule", "string", "", "the rule that set the time step"),
    Column("iterations_max", "int64", "1", "solver iterations in one step, at most"),
    Column("iterations_total", "int64", "1", "solver iterations over the run"),
    Column("solver", "string", "", "the solver that ran the case"),
    Column("max_deflection_m", "float64", "m", "max downward deflection over x and t"),
    Column("max_static_deflection_m", "float64", "m", "max downward deflection of the static "
           "axle loads at the same positions"),
    Column("daf_deflection", "float64", "1", "max deflection / max static deflection"),
    Column("max_acceleration_m_s2", "float64", "m/s^2", "max |deck acceleration| over nodes "
           "and steps"),
    Column("max_acceleration_x", "float64", "x/L", "where the max |acceleration| occurs"),
    Column("t_max_acceleration_s", "float64", "s", "when the max |acceleration| occurs"),
    Column("max_shear_n", "list<float64>", "N", "max |reaction| at each support, from the "
           "left"),
    Column("max_static_shear_n", "list<float64>", "N", "max static reaction of the static axle "
           "loads at each support"),
    Column("daf_shear", "list<float64>", "1", "max |reaction| / max static reaction, per "
           "support (null where the static reaction is never upward)"),
    Column("max_axle_force_n", "list<float64>", "N", "largest tyre force of each axle while on "
           "the span (stacked axles, vehicle by vehicle, front to rear)"),
    Column("min_axle_force_n", "list<float64>", "N", "smallest tyre force of each axle while on "
           "the span"),
    Column("static_axle_load_n", "list<float64>", "N", "static axle load P0 of each axle"),
)
"""The scalar results of a run, as ``Result`` fields, JSON keys and table columns."""
SUMMARY_FIELDS = tuple(c.name for c in RESULT_COLUMNS)

EFFECT_COLUMNS = (
    Column("span_max_moment_n_m", "list<float64>", "N*m", "max sagging moment of each span, "
           "from the left"),
    Column("span_max_static_moment_n_m", "list<float64>", "N*m", "max static sagging moment "
           "of each span (all vehicles)"),
    Column("span_daf", "list<float64>", "1", "each span's max moment / its max static moment"),
    Column("span_x_m", "list<float64>", "m", "where each span's max moment occurs"),
    Column("span_t_s", "list<float64>", "s", "when each span's max moment occurs"),
    Column("support_min_moment_n_m", "list<float64>", "N*m", "most hogging moment over each "
           "support, from the left (null at the ends)"),
    Column("support_min_static_moment_n_m", "list<float64>", "N*m", "most hogging static "
           "moment over each support (all vehicles)"),
    Column("support_daf", "list<float64>", "1", "each interior support's min moment / its "
           "min static moment"),
    Column("support_max_reaction_n", "list<float64>", "N", "max reaction of each support"),
    Column("support_max_static_reaction_n", "list<float64>", "N", "max static reaction of "
           "each support"),
)
"""The effects per span and per support as table columns (lists from the left)."""


def effect_row(result: Result) -> dict:
    """The ``EFFECT_COLUMNS`` of one result."""
    spans, supports = result.spans, result.supports
    return {"span_max_moment_n_m": [s.max_moment_n_m for s in spans],
            "span_max_static_moment_n_m": [s.max_static_moment_n_m for s in spans],
            "span_daf": [s.daf for s in spans], "span_x_m": [s.x_m for s in spans],
            "span_t_s": [s.t_s for s in spans],
            "support_min_moment_n_m": [s.min_moment_n_m for s in supports],
            "support_min_static_moment_n_m": [s.min_static_moment_n_m for s in supports],
            "support_daf": [s.daf for s in supports],
            "support_max_reaction_n": [s.max_reaction_n for s in supports],
            "support_max_static_reaction_n": [s.max_static_reaction_n for s in supports]}
UNITS = {**{c.name: c.unit for c in RESULT_COLUMNS}, "t_start_s": "s", "t_end_s": "s",
         "x_start_m": "m", "x_end_m": "m"}
"""Units of the numbers of ``Result.summary`` (and of a contact loss's fields)."""


def contact_losses(system: CoupledSystem, t_s: np.ndarray, off: np.ndarray,
                   positions: np.ndarray) -> tuple[ContactLoss, ...]:
    """Every interval in which a tyre carried nothing; ``off`` is (n_t, n_axles) F ≤ 0 and
    ``positions`` the axles' x (m) at the times t."""
    losses = []
    for axle in range(system.n_axles):
        steps = np.flatnonzero(off[:, axle])
        if not steps.size:
            continue
        breaks = np.flatnonzero(np.diff(steps) > 1)
        vehicle = int(system.event.axle_vehicle[axle])
        first = int(np.flatnonzero(system.event.axle_vehicle == vehicle)[0])
        name = system.event.crossings[vehicle].vehicle.axles[axle - first]
        for run in np.split(steps, breaks + 1):
            a, b = run[0], run[-1]
            losses.append(ContactLoss(vehicle + 1, name, float(t_s[a]), float(t_s[b]),
                                      float(positions[a, axle]), float(positions[b, axle])))
    return tuple(losses)


def static_nodal_loads(system: CoupledSystem, t_s: np.ndarray, mask=None) -> np.ndarray:
    """Nodal load intensities (n_t, N-1), N/m upward, of the static axle loads at the times t."""
    loads = system.static_loads if mask is None else np.where(mask, system.static_loads, 0.0)
    index, wl, wr = system.beam.point_weights(system.event.axle_positions_m(t_s))
    nodal = np.zeros((len(t_s), system.beam.n_unknowns))
    rows = np.broadcast_to(np.arange(len(t_s))[:, None], index.shape)
    np.add.at(nodal, (rows, index), -loads * wl / system.beam.dx_m)
    np.add.at(nodal, (rows, index + 1), -loads * wr / system.beam.dx_m)
    return nodal


def static_moment_fields(system: CoupledSystem, t_s: np.ndarray, mask=None) -> np.ndarray:
    """Quasi-static moment fields (n_t, N-1) of the static axle loads at the times t."""
    return static_nodal_loads(system, t_s, mask) @ system.beam.moment_influence.T


def static_deflection_fields(system: CoupledSystem, t_s: np.ndarray) -> np.ndarray:
    """Quasi-static downward deflections (n_t, N-1), m, of the static axle loads at the times
    t: K⁻¹ applied to their nodal loads (DESIGN §1.8)."""
    import scipy.linalg  # here: the batched runtime's static fields come without SciPy

    loads = static_nodal_loads(system, t_s)
    return -scipy.linalg.cho_solve(system.beam.stiffness_factor, loads.T).T


def axle_reactions(beam, x_m: np.ndarray, forces_n: np.ndarray) -> np.ndarray:
    """(..., supports) reactions (N, upward) of point forces F_a (..., A) pressing down at
    x_a, those on the deck only (``Beam.reaction_weights``; the lever rule on one span)."""
    return np.einsum("...sa,...a->...s", beam.reaction_weights(x_m), forces_n)


def inertia_reactions(beam, acceleration_m_s2: np.ndarray) -> np.ndarray:
    """(..., supports) reactions (N, upward) that the deck's inertia needs: its nodal masses
    m_q Δx times ÿ_q (upward, (..., n)) through the reaction influence of each node."""
    nodes = np.arange(beam.n_unknowns) + beam.layout.first
    weights = beam.reaction_influence[:, nodes] * (beam.mass_vector_kg_m * beam.dx_m)
    return acceleration_m_s2 @ weights.T


def support_reactions(system: CoupledSystem, t_s: np.ndarray, forces_n: np.ndarray,
                      acceleration_m_s2: np.ndarray | None = None) -> np.ndarray:
    """Reactions (n_t, supports), N upward, at every support from the left (DESIGN §1.10).

    The reactions of the FD beam's static equilibrium under its effective load f − μÿ: the
    axle forces F_a (pressing down) on the deck through each support's reaction influence
    (on one span the lever rule Σ_a F_a (L − x_a)/L and Σ_a F_a x_a/L, which the linear
    spreading onto two nodes keeps exactly), plus the deck's inertia m_q Δx ÿ_q the same way
    (ÿ upward, (n_t, n); none if not given: the static reactions). The damping forces C ẏ are
    left out: the damping stands for the deck's own dissipation, so its forces act within the
    sections (internal, like the elastic K y) and load no support; the supports balance the
    external loads and the inertia.
    """
    beam = system.beam
    reactions = axle_reactions(beam, system.event.axle_positions_m(t_s), forces_n)
    if acceleration_m_s2 is None:
        return reactions
    return reactions + inertia_reactions(beam, acceleration_m_s2)


def axle_force_extremes(system: CoupledSystem, positions: np.ndarray, forces_n: np.ndarray):
    """Per stacked axle, the largest and smallest tyre force (N) over the steps when it is on
    the span (off it the force is the road's, not the bridge's), from the axles' x (m) and
    forces at each step; None for an axle that never is."""
    on = on_span(positions, system.beam.span_m)
    high = np.where(on, forces_n, -np.inf).max(axis=0)
    low = np.where(on, forces_n, np.inf).min(axis=0)
    seen = on.any(axis=0)
    return (tuple(float(v) if s else None for v, s in zip(high, seen, strict=True)),
            tuple(float(v) if s else None for v, s in zip(low, seen, strict=True)))


@dataclass(frozen=True)
class Peaks:
    """What a solver found, before normalisation: maxima, where and when, and the records."""

    max_moment_n_m: float
    node: int                      # interior unknown index of the maximum
    t_max_s: float
    max_static_moment_n_m: float
    max_static_moment_single_n_m: float
    t_s: np.ndarray
    iterations: np.ndarray         # (n_t,)
    midspan: dict
    max_deflection_m: float        # downward
    max_static_deflection_m: float
    max_acceleration_m_s2: float   # |ÿ|
    acceleration_node: int         # interior unknown index of the max |ÿ|
    t_max_acceleration_s: float
    max_shear_n: tuple             # |reaction| per support, from the left
    max_static_shear_n: tuple
    contact_force_n: np.ndarray    # (n_t, n_axles)
    spans: tuple = ()              # SpanEffect per span
    supports: tuple = ()           # SupportEffect per support


def assemble(system: CoupledSystem, peaks: Peaks, *, dt_rule: str, solver: str,
             history: History | None = None, fields: dict | None = None) -> Result:
    """Normalise the peaks into DAF and COP (DESIGN §1), refusing non-finite results."""
    beam = system.beam
    if not (np.isfinite(peaks.max_moment_n_m) and peaks.max_static_moment_n_m > 0):
        raise ArithmeticError(f"non-finite or zero moments (max {peaks.max_moment_n_m}, "
                              f"static {peaks.max_static_moment_n_m}): no load on the bridge?")
    positions = system.event.axle_positions_m(peaks.t_s)
    highest, lowest = axle_force_extremes(system, positions, peaks.contact_force_n)
    return Result(
        daf=peaks.max_moment_n_m / peaks.max_static_moment_n_m,
        daf_single=peaks.max_moment_n_m / peaks.max_static_moment_single_n_m,
        cop=float(beam.node_positions_m[peaks.node] / beam.span_m), t_max_s=peaks.t_max_s,
        max_moment_n_m=peaks.max_moment_n_m,
        max_static_moment_n_m=peaks.max_static_moment_n_m,
        max_static_moment_single_n_m=peaks.max_static_moment_single_n_m,
        max_stress_pa=(float(beam.extreme_fibre_stress_pa(peaks.max_moment_n_m))
                       if beam.section_height_m else None),
        lost_contact=contact_losses(system, peaks.t_s, peaks.contact_force_n <= 0.0,
                                    positions),
        steps=len(peaks.t_s) - 1, dt_s=system.dt_s, dt_rule=dt_rule,
        iterations_max=int(peaks.iterations.max()),
        iterations_total=int(peaks.iterations.sum()), solver=solver,
        max_deflection_m=peaks.max_deflection_m,
        max_static_deflection_m=peaks.max_static_deflection_m,
        daf_deflection=peaks.max_deflection_m / peaks.max_static_deflection_m,
        max_acceleration_m_s2=peaks.max_acceleration_m_s2,
        max_acceleration_x=float(beam.node_positions_m[peaks.acceleration_node] / beam.span_m),
        t_max_acceleration_s=peaks.t_max_acceleration_s,
        max_shear_n=tuple(map(float, peaks.max_shear_n)),
        max_static_shear_n=tuple(map(float, peaks.max_static_shear_n)),
        daf_shear=tuple(_ratio(float(a), float(b)) for a, b in zip(
            peaks.max_shear_n, peaks.max_static_shear_n, strict=True)),
        max_axle_force_n=highest, min_axle_force_n=lowest,
        static_axle_load_n=tuple(map(float, system.static_loads)),
        spans=peaks.spans, supports=peaks.supports, midspan=peaks.midspan, history=history,
        fields=fields or {})


def midspan_unknown(beam) -> int | None:
    """The unknown at the middle of the deck, when N is even (the presets are)."""
    return beam.elements // 2 - beam.layout.first if beam.elements % 2 == 0 else None


def span_effects(beam, t_s, moments, static, static_single) -> tuple[SpanEffect, ...]:
    """Each span's sagging maximum from moment fields (n_t, n): dynamic, static of all
    vehicles and of the first alone (``SpanEffect``), the earliest on a tie."""
    out = []
    for span, inside in enumerate(beam.span_unknowns, start=1):
        field = moments[:, inside]
        step, node = np.unravel_index(int(np.argmax(field)), field.shape)
        out.append(SpanEffect(span, float(field[step, node]), float(static[:, inside].max()),
                              float(static_single[:, inside].max()),
                              float(beam.node_positions_m[inside[node]]), float(t_s[step])))
    return tuple(out)


def support_effects(beam, t_s, moments, static, static_single, reactions,
                    static_reactions) -> tuple[SupportEffect, ...]:
    """Each support's largest reaction (dynamic and static, (n_t, supports) given) and over
    the interior ones the most hogging moment (``SupportEffect``)."""
    out = []
    for s, (x, unknown) in enumerate(zip(beam.supports_m, beam.support_unknowns,
                                         strict=True)):
        hogging = {}
        if s in beam.interior_supports:
            step = int(np.argmin(moments[:, unknown]))
            hogging = {"min_moment_n_m": float(moments[step, unknown]),
                       "min_static_moment_n_m": float(static[:, unknown].min()),
                       "min_static_moment_single_n_m": float(static_single[:, unknown].min()),
                       "t_s": float(t_s[step])}
        out.append(SupportEffect(s + 1, float(x), float(reactions[:, s].max()),
                                 float(static_reactions[:, s].max()), **hogging))
    return tuple(out)


def evaluate(system: CoupledSystem, history: History, *, dt_rule: str, solver: str,
             keep_history: bool = False) -> Result:
    """Reduce the state histories of a one-event solver to the quantities of DESIGN §1."""
    moments = history.deflection_m @ system.beam.moment_matrix().T
    static = static_moment_fields(system, history.t_s)
    first = system.event.axle_vehicle == 0
    static_single = (static if first.all() else
                     static_moment_fields(system, history.t_s, mask=first))
    step, node = np.unravel_index(int(np.argmax(moments)), moments.shape)
    mid = midspan_unknown(system.beam)
    midspan = {} if mid is None else {
        "t": history.t_s, "deflection": history.deflection_m[:, mid],
        "moment": moments[:, mid], "static_moment": static[:, mid]}
    t, forces, acceleration = history.t_s, history.contact_force_n, history.acceleration_m_s2
    static_deflection = static_deflection_fields(system, t)
    a_step, a_node = np.unravel_index(int(np.argmax(np.abs(acceleration))), acceleration.shape)
    reactions = support_reactions(system, t, forces, acceleration)
    static_reactions = support_reactions(system, t, np.broadcast_to(system.static_loads,
                                                                    forces.shape))
    shear, static_shear = np.abs(reactions).max(axis=0), static_reactions.max(axis=0)
    beam = system.beam
    peaks = Peaks(float(moments[step, node]), int(node), float(t[step]),
                  float(static.max()), float(static_single.max()), t, history.iterations,
                  midspan, float(-history.deflection_m.min()), float(static_deflection.max()),
                  float(abs(acceleration[a_step, a_node])), int(a_node), float(t[a_step]),
                  tuple(shear), tuple(static_shear), forces,
                  span_effects(beam, t, moments, static, static_single),
                  support_effects(beam, t, moments, static, static_single, reactions,
                                  static_reactions))
    if not keep_history:
        return assemble(system, peaks, dt_rule=dt_rule, solver=solver)
    fields = {"x_m": system.beam.node_positions_m, "deflection_m": history.deflection_m,
              "moment_n_m": moments, "static_moment_n_m": static,
              "static_deflection_m": static_deflection,
              "acceleration_m_s2": acceleration}
    return assemble(system, peaks, dt_rule=dt_rule, solver=solver, history=history,
                    fields=fields)
