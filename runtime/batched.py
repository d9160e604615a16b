"""Batched solver: many scenarios of one structure advanced together, vectorised with NumPy.

The scenarios share the beam's mesh (span, elements, stencils), the scheme and the vehicle
models slot by slot; they may differ in beam stiffness, mass and damping, vehicle parameters,
speeds, positions, accelerations, directions of travel, road profiles, uplift and Δt. On a beam
other than the paper's simple span they share the whole beam but its damping
(``shared_beam``): its numerical modes and static kernels are the batch's.

The step itself is ``batched_step.BatchStep``, laid out by the structure (the DOFs and axles of
each vehicle slot). It uses the structure of the problem rather than dense algebra: the beam in
its modal basis (the discrete sine basis of the hinged FD span, DESIGN §3, or the beam's
numerical modes), so that no beam matrix is factorised per step; ``solver.modes`` = J keeps
the first J modes dynamic and lets the rest follow the axle forces statically (mode
acceleration); with all modes it is the reference solver's discrete model. The deck
(``batched_deck``) gives the modes at the axles and the moment and deflection fields with
their bounds: on the simple span in closed form (running sums, maxima at the loaded nodes),
on any other beam from dense static kernels read at the loaded columns. Each step has a few
contact points, so the tyre forces solve an (axles × axles) system per scenario, exactly, by
an active set. The vehicle matrices come from the vehicles' generated modules evaluated on the
whole batch of parameter sets at once. Each scenario keeps its own time grid
(``solver.adaptive_step``); the step's constants are prepared again whenever a step length
changes.

This module prepares the inputs, asks the deck and the roads where the axles are, and records.
Its arithmetic runs on NumPy or compiled with Numba (``BACKENDS``), which agree to rounding.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
from collections.abc import Iterator
from dataclasses import dataclass, fields, replace
from functools import partial

import numpy as np

from ..modelgen.errors import InputError
from . import batched_step
from .batched_deck import Deck, SineDeck, deck_for, local_moment_factor
from .batched_step import BatchStep
from .blas import one_blas_thread
from .case import BRIDGE_KEYS, Case
from .coupling import CoupledSystem
from .events import travel_to_x_m
from .integrators import step_lengths
from .results import (
    Peaks,
    Result,
    SpanEffect,
    SupportEffect,
    assemble,
    axle_reactions,
    midspan_unknown,
)
from .road import Sine
from .stepping import ConvergenceError, describe_axle


@dataclass(frozen=True)
class _Stack:
    """Per-scenario constants, stacked along a leading batch axis (SI units)."""

    mu: np.ndarray          # (B, 1) kg/m
    k: np.ndarray           # (B, J) modal stiffness of the integrated modes
    c: np.ndarray           # (B, J) modal damping
    m: np.ndarray           # (B, J) the deck's moment factors (``Deck.moment_factors``)
    times: np.ndarray       # (B, S + 1) each scenario's time grid, continued past its end
    steps: np.ndarray       # (B,) steps of each scenario's own grid
    front0: np.ndarray      # (B, A) front-axle x0 of each axle's vehicle, along its travel
    speed0: np.ndarray      # (B, A) along its travel
    accel: np.ndarray       # (B, A) along its travel
    offset: np.ndarray      # (B, A) behind its vehicle's front axle, along its travel
    sign: np.ndarray        # (B, A) dx/ds of its vehicle: +1 travelling right, −1 left
    span: np.ndarray        # (B, 1) m
    P0: np.ndarray          # (B, A)
    kt: np.ndarray          # (B, A)
    ct: np.ndarray          # (B, A)
    vehicles: list          # per slot: (M, C_s, K_s, W), each with the batch axis first
    mass: np.ndarray        # (B, A) kg: the moving mass an axle carries (eqs 4–5), else 0
    uplift: np.ndarray      # (B, A) bool: a tyre that may lift off (never a moving mass)
    # of the whole batch, kept by ``rows``: they set the layout of the step's inputs
    vehicle: np.ndarray     # (A,) the vehicle (slot) of each axle
    rates: bool             # a tyre has a damper or a mass is convective: the kinematics and
    #                         constants carry rates
    masses: batched_step.Masses | None   # the moving masses of the structure

    def rows(self, keep: np.ndarray) -> _Stack:
        """The constants of scenarios ``keep`` only (the batch's layout unchanged)."""
        return replace(self, vehicles=_take(self.vehicles, keep), **{
            f.name: getattr(self, f.name)[keep] for f in fields(self)
            if f.name not in ("vehicle", "rates", "masses", "vehicles")})

    def fronts_m(self, t: np.ndarray, rows=slice(None), axles=slice(None)) -> np.ndarray:
        """The front axle's travel coordinate s (m from its entry support, along its travel; x
        travelling right) of each axle's vehicle at times t (s), broadcast against
        ``front0[rows, axles]``."""
        x = self.front0[rows, axles] + self.speed0[rows, axles] * t
        return x + 0.5 * self.accel[rows, axles] * t * t if self.accel.any() else x

    def positions_m(self, t: np.ndarray, rows=slice(None)) -> np.ndarray:
        """Every axle's x (m) at times t (s): t (..., B, 1) for all scenarios, or (..., 1) with
        ``rows`` (...) the scenario of each time."""
        return travel_to_x_m(self.fronts_m(t, rows) - self.offset[rows], self.sign[rows],
                             self.span[rows])

    def travel(self) -> tuple:
        """(front0, speed0, accel, offset, sign, span (B,)): the axles' motion as
        ``batched_deck_kernel.positions`` reads it."""
        return self.front0, self.speed0, self.accel, self.offset, self.sign, self.span[:, 0]

    def velocities_m_s(self, t: np.ndarray) -> np.ndarray:
        """Every axle's dx/dt (m/s, signed) at times t (..., B, 1)."""
        return self.sign * (self.speed0 + self.accel * t)


def _take(x, rows):
    """Rows ``rows`` of every array in a nest of lists, tuples and dicts of arrays (None where
    a part is absent)."""
    if x is None:
        return None
    if isinstance(x, dict):
        return {key: _take(value, rows) for key, value in x.items()}
    if isinstance(x, (list, tuple)):
        return type(x)(_take(value, rows) for value in x)
    return x[rows]


def _put(into, rows, part) -> None:
    """Write ``part`` into rows ``rows`` of every array of the nest ``into`` (as ``_take``)."""
    if isinstance(into, dict):
        for key, value in into.items():
            _put(value, rows, part[key])
    elif isinstance(into, (list, tuple)):
        for value, new in zip(into, part, strict=True):
            _put(value, rows, new)
    elif into is not None:
        into[rows] = part


PER_SCENARIO_BEAM_FIELDS = ("damping", "damping_ratio", "section_height_m")
"""What the scenarios of a batch on a beam other than the simple span may still vary: the modal
damping and the stress's section height; every other field sets its modes and kernels."""


def shared_beam(beam) -> tuple:
    """What the scenarios of one batch must share of the bridge, as (Beam field, value) pairs:
    the mesh (span, elements, stencils) of the simple span, whose sine modes and closed-form
    kernels depend on nothing else; of any other beam every field but
    PER_SCENARIO_BEAM_FIELDS (its numerical modes, moment shapes and static kernels)."""
    names = (("span_m", "elements", "stencil", "moment_stencil") if beam.is_simple else
             [f.name for f in dataclasses.fields(beam)
              if f.name not in PER_SCENARIO_BEAM_FIELDS])
    return tuple((name, getattr(beam, name)) for name in names)


def _check_structure(cases: list[Case]) -> None:
    first = cases[0]
    if local_moment_factor(first.beam.stencil, first.beam.moment_stencil) is None:
        raise InputError("cases[1].bridge.stencil", first.beam.stencil,
                         "5 for solver.method 'batched' (its moment fields use D4 = D2²); the "
                         "reference and newton solvers take the 7-point stencil too")
    keys = {field: key for key, field in BRIDGE_KEYS.items()}
    shared0 = shared_beam(first.beam)
    for i, case in enumerate(cases[1:], start=2):
        b, b0 = case.beam, first.beam
        mesh, mesh0 = ((x.span_m, x.elements, x.stencil, x.moment_stencil) for x in (b, b0))
        if mesh != mesh0:
            raise InputError(f"cases[{i}].bridge", mesh, f"the mesh of cases[1] {mesh0} (span, "
                             "elements, stencil, moment_stencil) within one batch")
        if shared_beam(b) != shared0:
            field = next(f.name for f in dataclasses.fields(b)
                         if f.name not in PER_SCENARIO_BEAM_FIELDS
                         and getattr(b, f.name) != getattr(b0, f.name))
            raise InputError(f"cases[{i}].bridge.{keys[field]}", getattr(b, field),
                             f"{getattr(b0, field)!r}, as in cases[1]: the scenarios of one "
                             "batch on a continuous, elastically supported, restrained or "
                             "varying beam share the whole beam (its modes) but its damping "
                             "and section height")
        if case.modes != first.modes:
            raise InputError(f"cases[{i}].solver.modes", case.modes,
                             f"the modes of cases[1] ({first.modes}) within one batch")
        if case.scheme != first.scheme:
            raise InputError(f"cases[{i}].solver.scheme", case.scheme.name,
                             f"the scheme of cases[1] ({first.scheme.name}) within one batch")
        models = [c.vehicle.module for c in case.event.crossings]
        if models != [c.vehicle.module for c in first.event.crossings]:
            raise InputError(f"cases[{i}].vehicles", [c.vehicle.name for c in
                                                      case.event.crossings],
                             "the vehicle models of cases[1], slot by slot, within one batch")


def _padded(grids: list[np.ndarray]) -> np.ndarray:
    """Time grids as rows of one array, each continued by its last step to the longest."""
    longest = max(len(t) for t in grids)
    rows = np.empty((len(grids), longest))
    for row, t in zip(rows, grids, strict=True):
        last = t[-1] - t[-2]
        row[:len(t)] = t
        row[len(t):] = t[-1] + last * np.arange(1, longest - len(t) + 1)
    return rows


def _stack(systems: list[CoupledSystem], grids: list[np.ndarray], deck: Deck) -> _Stack:
    modes = deck.modes

    def rows(f):
        return np.stack([f(s) for s in systems])

    def modal(f):
        return rows(f)[:, :modes]

    def per_axle(attribute):
        return rows(lambda s: [getattr(s.event.crossings[v], attribute)
                               for v in s.event.axle_vehicle])

    vehicles, loads, kt, ct, mass, inertia = [], [], [], [], [], []
    for slot in range(len(systems[0].event.crossings)):
        models = [s.event.crossings[slot].vehicle for s in systems]
        module = models[0].module
        params = np.array([m.parameter_values for m in models])     # (B, n_params)
        vehicles.append(tuple(getattr(module, f)(params) for f in
                              ("mass_matrix", "suspension_damping", "suspension_stiffness",
                               "wheel_map")))
        loads.append(module.static_axle_loads(params))
        kt.append(module.tyre_stiffness(params))
        ct.append(module.tyre_damping(params))
        mass.append(module.rigid_mass(params))
        inertia += list(module.AXLE_INERTIA)
    inertial = np.array([kind != "none" for kind in inertia])
    convective = np.array([kind == "convective" for kind in inertia])
    masses = None if not inertial.any() else batched_step.Masses(inertial, convective)
    return _Stack(
        mu=rows(lambda s: [s.beam.mass_per_length_kg_m]),
        k=modal(lambda s: s.beam.modal_stiffness_n_per_m2),
        c=modal(lambda s: s.beam.modal_damping),
        m=rows(lambda s: deck.moment_factors(s.beam)),
        times=_padded(grids), steps=np.array([len(t) - 1 for t in grids]),
        front0=per_axle("x0_m"), speed0=per_axle("speed_m_s"),
        accel=per_axle("acceleration_m_s2"), offset=rows(lambda s: s.event.axle_offsets_m),
        sign=rows(lambda s: s.event.axle_signs), span=rows(lambda s: [s.event.span_m]),
        P0=np.concatenate(loads, axis=1), kt=np.concatenate(kt, axis=1),
        ct=np.concatenate(ct, axis=1), vehicles=vehicles,
        mass=np.concatenate(mass, axis=1),
        uplift=np.array([[s.uplift] for s in systems]) & ~inertial,
        vehicle=np.array(systems[0].event.axle_vehicle),
        rates=any(c.any() for c in ct) or bool(convective.any()), masses=masses,
    )


def _level(road) -> bool:
    """Whether a profile is level everywhere: r = r' = 0."""
    return road.level_until_m == math.inf


class _Roads:
    """Road elevation and slope for every scenario, one evaluation per distinct profile."""

    def __init__(self, systems: list[CoupledSystem]):
        groups: dict = {}
        for b, s in enumerate(systems):
            groups.setdefault(s.event.road, []).append(b)
        self.groups = [(road, np.array(b)) for road, b in groups.items()]
        #: every profile level everywhere (r = r' = 0)
        self.level = all(_level(road) for road, _ in self.groups)
        #: what the compiled step reads the roads from (``batched_step_kernel.Motion``)
        self.sines = self._sines(len(systems))

    def _sines(self, B: int) -> np.ndarray | None:
        """Where every profile is a sine (``road.Sine``) or level, per scenario (B, 4) its
        amplitude and wavelength (m) and the x (m) from and to which it lies, (0, 4) where every
        one is level; else None."""
        if self.level:
            return np.zeros((0, 4))
        if not all(isinstance(road, Sine) or _level(road) for road, _ in self.groups):
            return None
        out = np.tile([0.0, 1.0, math.inf, -math.inf], (B, 1))  # a level one lies nowhere
        for road, b in self.groups:
            if not _level(road):
                out[b] = (road.amplitude_m, road.wavelength_m, *road.extent_m)
        return out

    def __call__(self, x: np.ndarray, slope: bool = True):
        """r and r' (None unless ``slope``) at positions x (..., B, A), the scenario axis second
        to last."""
        r, r_slope = np.zeros_like(x), np.zeros_like(x) if slope else None
        for road, b in self.groups:
            if _level(road):
                continue
            rows = slice(None) if len(b) == x.shape[-2] else b
            r[..., rows, :] = road.elevation_m(x[..., rows, :])
            if slope:
                r_slope[..., rows, :] = road.slope(x[..., rows, :])
        return r, r_slope


BACKENDS = ("numpy", "numba")
"""How the batched solver runs: NumPy calls over the batch, or the same arithmetic compiled
with Numba where it is installed: the step with the modes at the axles and the record
(``batched_step_kernel``), the axles' positions and point weights and, on the simple span, the
maxima search's pass over the steps and exact fields (``batched_deck_kernel``)."""


def compiled_backend() -> str:
    """The fastest backend this machine has: "numba" where Numba is installed, else "numpy"
    (Numba is not imported here)."""
    return "numba" if importlib.util.find_spec("numba") is not None else "numpy"


def resolve_backend(backend: str | None) -> str:
    """``backend``, checked (``check_backend``), or where None the fastest this machine has
    (``compiled_backend``)."""
    backend = compiled_backend() if backend is None else backend
    check_backend(backend)
    return backend


def check_backend(backend: str) -> None:
    """Refuse a backend that is not one of BACKENDS, or Numba where it is not installed."""
    if backend not in BACKENDS:
        raise InputError("backend", backend, f"one of {', '.join(BACKENDS)}")
    if backend == "numba" and compiled_backend() != "numba":
        raise InputError("backend", backend, "'numpy' on a machine without Numba (install "
                         "vbigen[fast] for the compiled step)")


def simulate_batch(cases: list[Case], *, midspan: bool = True, progress=None,
                   backend: str = "numpy") -> list[Result]:
    """Run many cases of one structure together; results in the order of ``cases``.

    ``midspan``: keep the mid-span histories (``Result.midspan``); ``progress``, if given, is
    called with the number of time steps the batch advanced since its last call; ``backend``
    one of BACKENDS (their results agree within rounding; each scenario's do not depend on
    its batch). BLAS runs on one thread (``blas``); SciPy is needed for the modes of a beam
    other than the simple span.
    """
    check_backend(backend)
    if not cases:
        return []
    with one_blas_thread(uses_scipy=not cases[0].beam.is_simple):
        return _simulate_batch(cases, midspan, progress, backend)


def _prepared(stepper, prepared, rows, scheme, h, dt, dx, st: _Stack, backend: str):
    """The step's constants with those of scenarios ``rows`` made for their new step lengths
    h = θΔt, Δt (the others kept), packed for the compiled step where ``backend`` is it; dx
    the element (m)."""
    compiled = backend == "numba"
    vehicles = _take(st.vehicles, rows)
    new = stepper.prepare(scheme, h[rows], dt[rows], dx, st.mu[rows], st.c[rows], st.k[rows],
                          st.kt[rows], st.ct[rows], vehicles, st.P0[rows], st.rates,
                          effective=compiled)
    if compiled:
        from .batched_step_kernel import pack

        new = pack(stepper, {**new, "h": h[rows, 0], "dt": dt[rows, 0]}, vehicles)
    if prepared is None:
        return new
    _put(prepared, rows, new)
    return prepared


COMPACT_FRACTION = 1 / 8
"""The batch drops its finished scenarios once they are this share of those running."""
CHUNK_ROWS = 2048
"""(Step, scenario) rows of a chunk: steps whose axle kinematics, fixed-point rounds, end
forces and records are computed in one vectorised call (they need no state, or only the
chunk's). About 8 steps of a few hundred scenarios keep the temporaries in cache (longer
chunks ran slower per step on this project's machine); small batches take longer chunks, up to
MAX_CHUNK_STEPS, as their calls cost more than their rows. A chunk also ends where a scenario's
step length changes, so that its steps share their constants."""
MAX_CHUNK_STEPS = 128
COMPILED_CHUNK_ROWS = 8192
"""CHUNK_ROWS of the compiled step, whose temporaries per row are the axles' positions and
roads only: longer chunks spread its per-call costs (packing the state, the positions' and
roads' calls) over more steps."""


def _chunk_stop(dts: np.ndarray, first: int, steps: int, rows: int) -> int:
    """The step after the chunk that starts at step ``first``: of ``rows`` (step, scenario)
    rows of the running scenarios (``dts`` (B, S): their step lengths), none past ``steps``,
    all of each scenario's step length at ``first``."""
    size = max(1, min(MAX_CHUNK_STEPS, rows // len(dts)))
    window = dts[:, first - 1:min(first - 1 + size, steps)]
    differs = (window != window[:, :1]).any(axis=0)
    return first + (int(np.argmax(differs)) if differs.any() else window.shape[1])


def _simulate_batch(cases: list[Case], midspan: bool, progress, backend: str
                    ) -> list[Result]:
    _check_structure(cases)
    systems = [CoupledSystem(c.beam, c.event, c.scheme, c.dt_s, c.uplift) for c in cases]
    scheme, beam = cases[0].scheme, cases[0].beam
    deck = deck_for(beam, cases[0].modes or beam.n_modes)
    st = _stack(systems, [c.time_axis_s() for c in cases], deck)
    stepper = BatchStep(tuple((c.vehicle.mass_matrix.shape[0], len(c.vehicle.axles))
                              for c in cases[0].event.crossings), st.masses)
    B = st.P0.shape[0]
    # the scenarios still running (rows of the full batch), their constants and roads
    alive, cur, roads = np.arange(B), st, _Roads(systems)
    curvatures = st.masses is not None and bool(st.masses.convective.any())

    if backend == "numba":
        from . import batched_deck_kernel

        at_points = partial(batched_deck_kernel.at_points, deck)
    else:
        at_points = deck.at_points

    def kinematics(t):
        """(ψ, ψ', v, r, r', κ) of every running axle at times t (K, B, 1), and x; ψ', v and
        r' None without rates (``_Stack.rates``), κ without convective masses."""
        x = cur.positions_m(t)
        psi, dpsi, kappa = at_points(x, slopes=st.rates, curvatures=curvatures)
        r, r_slope = roads(x, slope=st.rates)
        return (psi, dpsi, cur.velocities_m_s(t) if st.rates else None, r, r_slope, kappa), x

    def travel_accelerations(stack):  # d²x/dt² of the axles, which only moving masses read
        return stack.sign * stack.accel if stack.masses is not None else None

    travel = travel_accelerations(cur)

    def forces_now(state, k):
        return stepper.axle_forces(cur.P0, cur.kt, cur.ct, cur.uplift, cur.vehicles, k, state,
                                   cur.mass, travel)

    def at(chunk, j):
        return tuple(None if part is None else part[j] for part in chunk)

    def contact_set(state, chunk, j, known, rows):
        """F > 0 at a state in scenarios ``rows``: its forces if ``known``, else from the
        kinematics ``chunk`` at step j of it."""
        if known is not None:
            return known[rows] > 0
        return stepper.axle_forces(*_take((cur.P0, cur.kt, cur.ct, cur.uplift, cur.vehicles,
                                           at(chunk, j), state, cur.mass, travel), rows)) > 0

    # t = 0: beam at rest, vehicles in static equilibrium (as reference.initial_state)
    k0 = kinematics(st.times[None, :, :1])[0]
    state, forces = stepper.initial_state(beam.dx_m, st.mu, st.P0, st.kt, st.ct, st.uplift,
                                          st.vehicles, at(k0, 0), st.mass, travel)
    steps = int(st.steps.max())
    record = _Recorder(st, deck, beam, B, st.P0.shape[1], steps, midspan,
                       np.array([deck.deflection_scale(s.beam) for s in systems]),
                       compiled=backend == "numba")
    record(0, state[0][None], forces[None], modal_loads(forces[None], k0[0]),
           np.zeros((1, B), int))
    dts = np.stack([step_lengths(t) for t in st.times])
    dt, prepared = np.full((B, 1), np.nan), None
    first = 1
    while first <= steps:
        done = cur.steps < first
        if done.sum() >= max(1, len(alive) * COMPACT_FRACTION):  # leave the finished out
            keep = np.flatnonzero(~done)
            alive, cur = alive[keep], cur.rows(keep)
            travel = travel_accelerations(cur)
            roads = _Roads([systems[b] for b in alive])
            dts, dt, prepared, state, forces = _take((dts, dt, prepared, state, forces), keep)
            record.running(alive)
        changed = np.flatnonzero(dts[:, first - 1] != dt[:, 0])
        if len(changed):  # new step lengths: their scenarios' constants
            dt = dts[:, first - 1:first]
            prepared = _prepared(stepper, prepared, changed, scheme, scheme.theta * dt, dt,
                                 beam.dx_m, cur, backend)
        chunk = range(first, _chunk_stop(dts, first, steps, COMPILED_CHUNK_ROWS
                                         if backend == "numba" else CHUNK_ROWS))
        n = len(chunk)
        ahead_t = cur.times[:, first - 1:chunk.stop - 1] + scheme.theta * dt  # t_{n+θ}
        # at t_{n+θ} and at the grid's t_{n+1}, in one call
        both_t = np.concatenate([ahead_t, cur.times[:, first:chunk.stop]], axis=1).T[..., None]
        if backend == "numba":
            from .batched_step_kernel import Motion, advance

            both_x = batched_deck_kernel.positions(
                both_t.ravel(), np.tile(np.arange(len(alive)), 2 * n), *cur.travel()
            ).reshape(2 * n, len(alive), -1)
            sines = roads.sines
            if sines is not None:  # level or sines: the kernel reads them at the axles
                road = np.zeros((4, 0, *cur.P0.shape))
            else:
                r, r_slope = roads(both_x, slope=st.rates)
                r_slope = np.zeros_like(r) if r_slope is None else r_slope
                road, sines = (r[:n], r_slope[:n], r[n:], r_slope[n:]), np.zeros((0, 4))
            motion = Motion(cur.times[:, first - 1:chunk.stop], (both_x[:n], both_x[n:]),
                            cur.speed0, cur.accel, cur.sign,
                            (deck.interpolation, deck.curvature_interpolation),
                            batched_deck_kernel.geometry(beam), (*road, sines), st.rates)
            state, ahead_forces, kept_iterations = advance(
                stepper, scheme, prepared, state, motion, forces, cur.P0, cur.kt, cur.ct,
                beam.dx_m, cur.uplift, cur.mass, travel, record.kept_by_kernel(first, alive))
            if kept_iterations.max() > batched_step.MAX_ACTIVE_SET_ITERATIONS:
                for j in range(n):
                    _settled(kept_iterations[j], ahead_forces[j], both_x[j], ahead_t[:, j],
                             alive, systems)
            forces = record.forces[chunk.stop - 1, alive]
        else:
            both, both_x = kinematics(both_t)
            ahead, ends = at(both, slice(None, n)), at(both, slice(n, None))
            ahead_x = both_x[:n]
            rounds = batched_step.fixed_point_rounds(
                prepared, ahead, None if st.masses is None else (st.masses, cur.mass, travel))
            beams = np.empty((n, *state[0].shape))
            slots = [np.empty((n, *slot.shape)) for slot in state[1]]
            kept_iterations = np.empty((n, len(alive)), int)
            for j in range(n):
                contacts = partial(contact_set, state, ends, j - 1, forces if j == 0 else None)
                state, forces, iterations = stepper.step(
                    prepared, state, at(ahead, j), cur.P0, cur.kt, cur.ct, beam.dx_m,
                    cur.uplift, contacts, at(rounds, j), cur.mass, travel)
                _settled(iterations, forces, ahead_x[j], ahead_t[:, j], alive, systems)
                beams[j], kept_iterations[j] = state[0], iterations
                for kept, slot in zip(slots, state[1], strict=True):
                    kept[j] = slot
            kept_forces = forces_now((beams, slots), ends)  # at the grid's t_{n+1}, at once
            forces = kept_forces[-1]
            record(first, beams, kept_forces, modal_loads(kept_forces, ends[0]),
                   kept_iterations)
        first = chunk.stop
        if progress is not None:
            progress(len(chunk))
    return [assemble(system, peaks, dt_rule=case.dt_rule, solver="batched")
            for peaks, system, case in zip(record.peaks(), systems, cases, strict=True)]


def modal_loads(forces: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """Σ_a F_a ψ_aj (N) of the forces (..., A) with the modes at the axles ψ (..., A, J): the
    modal loads times Δx."""
    return np.matmul(forces[..., None, :], psi)[..., 0, :]


def _settled(iterations, forces, x, t, alive, systems) -> None:
    """Refuse the run where a scenario's contact set did not settle in a step: ``iterations``,
    the forces, the axles' positions x and the times t (s) of the step's t_{n+θ} of the running
    scenarios ``alive``."""
    if iterations.max() > batched_step.MAX_ACTIVE_SET_ITERATIONS:
        b = int(np.argmax(iterations))
        axle = int(np.argmax(forces[b] <= 0))
        raise ConvergenceError(
            f"the contact set did not settle at t = {t[b]:.6g} s in scenario {alive[b] + 1} "
            f"({describe_axle(systems[alive[b]], axle)}, x = {x[b, axle]:.4g} m): it kept "
            f"changing after {batched_step.MAX_ACTIVE_SET_ITERATIONS} iterations")


def _row_maximum(field: np.ndarray):
    """Each row's largest value and its column (node): (rows, n) → (rows,), (rows,)."""
    node = np.argmax(field, axis=1)
    return field[np.arange(len(field)), node], node


ROWS = 2048
"""(Step, scenario) rows per vectorised call when the maxima are sought: their temporaries
stay in cache (much longer calls ran slower per row on this project's machine)."""


class _Recorder:
    """What a run keeps per step, and the maxima, mid-span and contact records drawn from it.

    The dynamic moment is the deck's (MA), ``batched_deck``: Ψ_J (q_J − q_s,J) plus the static
    moment of the tyre forces (q_s,j = −p_j/k_j the static response of mode j to its modal load
    p_j), the first J modes' dynamic part over the static field of all modes; with every mode
    it is the reference's. Per step the run keeps r = m ⊙ (q − q_s) (the deck's moment
    factors m) and the forces (positions follow from the time); at the end (``peaks``) the
    maxima over the nodes of each span and the steps are found from bounds: per step the
    static part's column maxima (on the simple span also the vehicles' static peaks) and the
    dynamic part's mode maxima bound every load set's maximum, so only steps whose bound can
    beat the exact value at each scenario's most promising step are evaluated (where the
    static maximum lies: the loaded nodes of the simple span, the breakpoints of another
    beam's, ``Deck.loaded_maxima``), and only those whose bound there still can, on every
    node. The moments at mid-span and over the supports that are unknowns are kept every step
    (the modal part at the node plus the static influence row at the loaded nodes): the
    supports' extremes, with the spans' maxima the deck's.

    The other responses (``responses``, DESIGN §1.8–§1.10) come from the same record and the
    modal accelerations q̈ kept per step: the downward deflection −Σ_j≤J Φ_j (q_j − q_s,j)
    plus the FD static deflection of the tyre forces (all modes, as the moment), the deck
    acceleration Σ_j≤J Φ_j q̈_j (the modes above J follow the forces
    statically and carry no acceleration; with all modes it is the reference's discrete
    model) and the support reactions of the tyre forces and of the deck's inertia m_q Δx ÿ_q.
    Their maxima are sought as the moment's: bounds per step, exact fields only where a bound
    can beat the value found at the most promising step.
    """

    def __init__(self, st: _Stack, deck: Deck, beam, B: int, A: int, steps: int,
                 midspan: bool, scale: np.ndarray, compiled: bool = False):
        """``scale``: each scenario's ``Deck.deflection_scale``; ``compiled``: the axles'
        positions and point weights and the simple span's exact fields from
        ``batched_deck_kernel`` (Numba)."""
        self.st, self.deck, self.beam = st, deck, beam
        self.scale = scale
        self.kernel = self.fields = None
        if compiled:
            from . import batched_deck_kernel

            self.kernel = batched_deck_kernel
            if isinstance(deck, SineDeck):
                self.fields = batched_deck_kernel
        self.mid = midspan_unknown(beam) if midspan else None
        #: the supports that are unknowns (rigid interior ones, elastic ones), by index
        self.supports = [s for s, u in enumerate(beam.support_unknowns) if u is not None]
        #: unknowns whose moment is kept every step: mid-span (first, when kept), then those
        #: of ``supports``
        self.watch = np.array(([] if self.mid is None else [self.mid])
                              + [beam.support_unknowns[s] for s in self.supports], int)
        self.modal = np.zeros((steps + 1, B, deck.modes))
        self.forces = np.zeros((steps + 1, B, A))
        self.iterations = np.zeros((steps + 1, B), int)
        self.acceleration = np.zeros((steps + 1, B, deck.modes))
        self.deflection = np.zeros((steps + 1, B)) if self.mid is not None else None
        self.static_part = 1 / (deck.dx * st.k)  # q_j − q_s,j = q_j + Σ ψ_aj F_a/(Δx k_j)
        self.running(np.arange(B))
        several = bool(st.vehicle.any())
        #: load sets: the tyre forces, the static loads of every vehicle and, with several
        #: vehicles, those of the first alone, unless its envelope gives all that is needed
        self.load_sets = 3 if several and (self.supports or not deck.has_envelope) else 2
        #: the sets whose maxima are sought over the nodes and steps (the first vehicle's
        #: alone come from its envelope when the deck has one)
        self.sets = 1 + several if deck.has_envelope else self.load_sets
        #: per vehicle, ``_envelopes`` (when the deck has them)
        self.envelopes = ([self._envelopes(v) for v in range(int(st.vehicle.max()) + 1)]
                          if deck.has_envelope else [])

    def running(self, rows: np.ndarray) -> None:
        """The scenarios (indices of the batch) that the following steps come from."""
        self.rows = slice(None) if len(rows) == len(self.st.steps) else rows
        self.moment_factor, self.static_factor = self.st.m[rows], self.static_part[rows]

    def __call__(self, first, beam, forces, loads, iterations):
        """Keep the steps from ``first`` on of the running scenarios: ``beam`` their [q, q̇, q̈]
        (K, B, 3, J), ``forces`` (K, B, A) with their modal loads Σ_a F_a ψ_aj (K, B, J,
        ``modal_loads``), and ``iterations`` (K, B)."""
        steps, rows, q = slice(first, first + len(beam)), self.rows, beam[:, :, 0]
        self.acceleration[steps, rows] = beam[:, :, 2]
        self.modal[steps, rows] = self.moment_factor * (q + loads * self.static_factor)
        self.forces[steps, rows] = forces
        self.iterations[steps, rows] = iterations
        if self.deflection is not None:
            self.deflection[steps, rows] = self.deck.at_node(q, self.mid)

    def kept_by_kernel(self, first: int, rows: np.ndarray):
        """Where the compiled step (``batched_step_kernel.Record``) keeps the steps from
        ``first`` on of the running scenarios ``rows`` (indices of the batch), as
        ``__call__``."""
        from .batched_step_kernel import Record

        return Record(first, rows, self.modal, self.acceleration, self.forces,
                      self.iterations, self.deflection, self.moment_factor, self.static_factor,
                      None if self.mid is None else self.deck.shapes[self.mid])

    def _positions(self, s, b):
        """The axles' x (m) at steps s of scenarios b (arrays of one shape): (..., A)."""
        st = self.st
        if self.kernel is None:
            return st.positions_m(st.times[b, s][..., None], b)
        rows = np.broadcast_to(b, np.shape(s))
        return self.kernel.positions(
            np.ascontiguousarray(st.times[b, s]).ravel(), np.ascontiguousarray(rows).ravel(),
            *st.travel()).reshape(*np.shape(s), -1)

    def _weights(self, x):
        """``Beam.point_weights`` of the axles' positions x (..., A)."""
        if self.kernel is None:
            return self.beam.point_weights(x)
        return self.kernel.weights_of(self.beam, x)

    def _loads(self, s, b):
        """Positions (..., A) and the load sets (..., A, K) of steps s of scenarios b: the tyre
        forces, the static loads of every vehicle and, with several vehicles, of the first."""
        P0 = self.st.P0[b]
        sets = [self.forces[s, b], P0]
        if self.load_sets > 2:
            sets.append(np.where(self.st.vehicle == 0, P0, 0.0))
        return self._positions(s, b), np.stack(sets, axis=-1)

    def _bounds(self, steps: slice, x, loads, weights, peaks):
        """Cheap per step and scenario: an upper bound of each (span, load set)'s moment
        maximum (S, B, R·K), span-major, and the moments of every load set at the watched
        nodes (S, B, W, K), or None; at ``steps`` of all scenarios, with the axles' positions
        x, load sets and point weights (``_loads``, ``Beam.point_weights``) and, with
        envelopes, ``_static_peaks_bound`` (else None).

        A load set's static moment over a span is at most Σ_a F_a times the largest moment
        per unit force at the axle's point (``Deck.static_bound``). With envelopes, the static
        moment being linear in the loads, it is also at most the static loads' largest moment
        and that bound of the set's difference from them: the lesser of both is kept. The tyre
        forces' dynamic moment adds ``Deck.moment_bound``.
        """
        deck, modal = self.deck, self.modal[steps]
        i, wl, wr = weights
        sets = loads[..., :self.sets]
        upper = deck.static_bound(x, i, wl, wr, sets)
        if peaks is not None:
            np.minimum(upper, peaks[0][..., None, None]
                       + deck.static_bound(x, i, wl, wr, sets - loads[..., 1:2]), out=upper)
        upper[..., 0] += deck.moment_bound(modal)
        watched = (deck.moments_at(self.watch, modal, i, wl, wr, loads) if len(self.watch)
                   else None)
        return upper.reshape(*x.shape[:2], -1), watched

    def _at_loads(self, s: np.ndarray, b: np.ndarray):
        """Exactly, per span, at steps s of scenarios b (``Deck.loaded_maxima``): the dynamic
        moment's best value and node, its upper bound over every node, and each static set's
        maximum: (rows, R) each, (rows, R, K − 1)."""
        x, loads = self._loads(s, b)
        i, wl, wr = self._weights(x)
        deck, sets = self.deck, loads[..., :self.sets]
        if self.fields is not None:
            return self.fields.loaded_maxima(self.modal[s, b], i, wl, wr, sets,
                                             deck.moment_shapes, deck.x, deck.span,
                                             deck.local, deck.field_bound)
        return deck.loaded_maxima(self.modal[s, b], i, wl, wr, sets)

    @staticmethod
    def _first_largest(s, b, value, node, t, B):
        """Per scenario, the largest value among (step s, scenario b) rows, the earliest on a
        tie: value, node and time (−inf where a scenario has no row)."""
        best, where, when = np.full(B, -np.inf), np.zeros(B, int), np.zeros(B)
        order = np.lexsort((s, -value, b))
        first = order[np.r_[True, b[order][1:] != b[order][:-1]]] if len(order) else order
        best[b[first]], where[b[first]], when[b[first]] = value[first], node[first], \
            t[s[first], b[first]]
        return best, where, when

    def _first_largest_per_span(self, s, b, value, node, t, B):
        """``_first_largest`` of each span's column of value and node (rows, R): (B, R)."""
        return (np.stack(p, axis=1) for p in zip(*[
            self._first_largest(s, b, value[:, r], node[:, r], t, B)
            for r in range(value.shape[1])], strict=True))

    def _envelopes(self, vehicle: int) -> list:
        """The scenarios (columns) of each distinct axle layout and loads of one vehicle with
        their ``SineDeck.vehicle_envelope`` and ``SineDeck.static_peaks``."""
        st, deck = self.st, self.deck
        axles = st.vehicle == vehicle
        groups: dict = {}
        for b in range(len(st.steps)):
            groups.setdefault((tuple(st.offset[b, axles]), tuple(st.P0[b, axles])), []).append(b)
        return [(np.array(columns), deck.vehicle_envelope(np.array(offsets), np.array(loads)),
                 deck.static_peaks(np.array(offsets), np.array(loads)))
                for (offsets, loads), columns in groups.items()]

    def _front(self, vehicle: int, t: np.ndarray, rows=slice(None)) -> np.ndarray:
        """A vehicle's front-axle travel coordinate s (m) at times t of scenarios ``rows``.

        Its envelopes are read there whatever the direction: travelling left the axles are at
        L − (s − offset), the mirror image of the layout at s − offset, and on the uniform
        hinged mesh the FD static moment and deflection of a mirrored load at node p are those
        of the load at node N − p, so their largest over the nodes are the same."""
        return self.st.fronts_m(t, rows, axles=int(np.argmax(self.st.vehicle == vehicle)))

    def _first_vehicle_static(self, t: np.ndarray, live: np.ndarray) -> np.ndarray:
        """The first vehicle's largest static moment alone over each scenario's steps (B,), from
        its envelope (``SineDeck.vehicle_envelope``), one per distinct axle layout and loads."""
        deck = self.deck
        front = np.where(live, self._front(0, t), -np.inf)  # −∞: off the bridge, moment 0
        out = np.zeros(len(self.st.steps))
        size = max(1, 16 * ROWS // len(self.st.steps))
        for columns, envelope, _ in self.envelopes[0]:
            out[columns] = np.max([deck.envelope_maximum(envelope, front[a:a + size, columns])
                                   .max(axis=0) for a in range(0, len(front), size)], axis=0)
        return out

    def _static_peaks_bound(self, s: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Upper bounds of the static loads' largest moment and EI times their largest downward
        deflection at steps s of scenarios b (S, B), the sums of each vehicle's own
        (``SineDeck.static_peaks``): (2, S, B)."""
        t = self.st.times[b, s]
        out = np.zeros((2, *t.shape))
        for vehicle, envelopes in enumerate(self.envelopes):
            front = self._front(vehicle, t, b)
            for columns, _, peaks in envelopes:
                out[:, :, columns] += self.deck.peaks_at(peaks, front[:, columns])
        return out

    def _largest(self, bound: np.ndarray, exact, t: np.ndarray):
        """Per scenario the largest value of a field over nodes and steps, its node and time,
        from ``bound`` (S + 1, B), an upper bound of each step's maximum (−inf where a scenario
        has ended), and ``exact(s, b)``, each row's (maximum, node): exact at the step of the
        largest bound, then at the steps whose bound reaches that, the largest bounds first,
        each only while its bound still reaches its scenario's best value found (a step that
        ties with the maximum is never left out, so the earliest of them is found)."""
        B = bound.shape[1]
        top = np.argmax(bound, axis=0)
        best, _ = exact(top, np.arange(B))
        reach = bound + _rounding(bound)
        steps, scenarios = np.nonzero(reach >= best)
        order = np.argsort(-reach[steps, scenarios], kind="stable")
        steps, scenarios = steps[order], scenarios[order]
        size = ROWS // 4  # rows of N − 1 nodes each
        found = []
        for a in range(0, len(steps), size):
            s, b = steps[a:a + size], scenarios[a:a + size]
            may = reach[s, b] >= best[b]
            s, b = s[may], b[may]
            if len(s):
                value, node = exact(s, b)
                np.maximum.at(best, b, value)
                found.append((s, b, value, node))
        s, b, value, node = (np.concatenate(p) for p in zip(*found, strict=True))
        return self._first_largest(s, b, value, node, t, B)

    def _deflection_at(self, s, b):
        """The downward deflection field's maximum and node at steps s of scenarios b."""
        deck, forces = self.deck, self.forces[s, b]
        x = self._positions(s, b)
        dynamic = self.modal[s, b] / self.st.m[b]                 # q_j − q_s,j
        i, wl, wr = self._weights(x)
        if self.fields is not None:
            return self.fields.deflection_maxima(i, wl, wr, forces, dynamic, self.scale[b],
                                                 deck.shapes, deck.x, deck.span, deck.dx)
        field = (deck.deflection_field(i, wl, wr, forces) / self.scale[b][:, None]
                 - deck.modal_field(dynamic))
        return _row_maximum(field)

    def _static_deflection_at(self, s, b):
        """The static loads' downward deflection maximum and node at steps s of scenarios b."""
        deck = self.deck
        i, wl, wr = self._weights(self._positions(s, b))
        if self.fields is not None:
            return self.fields.deflection_maxima(i, wl, wr, self.st.P0[b],
                                                 np.zeros((len(b), deck.modes)),
                                                 self.scale[b], deck.shapes, deck.x,
                                                 deck.span, deck.dx)
        field = deck.deflection_field(i, wl, wr, self.st.P0[b]) / self.scale[b][:, None]
        return _row_maximum(field)

    def _acceleration_at(self, s, b):
        """The largest |Σ_j≤J Φ_j q̈_j| over the nodes and its node at steps s of scenarios b."""
        if self.fields is not None:
            return self.fields.modal_maxima(self.acceleration[s, b], self.deck.shapes)
        field = np.abs(self.deck.modal_field(self.acceleration[s, b]))
        return _row_maximum(field)

    def _response_bounds(self, steps: slice, x, loads, weights, peaks, live, out: dict
                         ) -> None:
        """Into ``out`` (``_sweep``'s): at ``steps`` of all scenarios, with the axles' positions
        x (S, B, A), the static loads, the point weights and ``_static_peaks_bound`` (or None),
        the bounds of the downward deflection, of the static loads' and of the |acceleration|
        (S, B), and the running largest |reaction|, reaction and static loads' reaction of the
        steps ``live``. The static deflection, linear in the loads, is bounded as the moment
        in ``_bounds``."""
        st, deck, beam = self.st, self.deck, self.beam
        forces, (i, wl, wr) = self.forces[steps], weights
        static = deck.deflection_bound(i, wl, wr, loads)
        dynamic = deck.deflection_bound(i, wl, wr, forces)
        if peaks is not None:
            np.minimum(static, peaks[1], out=static)
            np.minimum(dynamic, peaks[1] + deck.deflection_bound(i, wl, wr, forces - loads),
                       out=dynamic)
        out["dynamic"][steps] = (dynamic / self.scale
                                 + deck.dynamic_bound(self.modal[steps] / st.m))
        out["static"][steps] = static / self.scale
        out["moving"][steps] = deck.dynamic_bound(self.acceleration[steps])
        inertia = (st.mu * deck.dx)[None] * np.einsum("sbj,jk->sbk", self.acceleration[steps],
                                                      deck.reaction_shapes)
        both = axle_reactions(beam, x[..., None, :], np.stack([forces, loads], axis=-2))
        _track_reactions(out, live, both[..., 0, :] + inertia, both[..., 1, :])

    def _compiled_sweep(self):
        """``_sweep`` of the simple span without watched nodes in one compiled pass
        (``batched_deck_kernel.sweep``): the moment bounds and the responses' bounds and
        reactions."""
        st, deck = self.st, self.deck
        peaks = None
        if self.envelopes:  # each vehicle's static peaks, group by group side by side
            group = np.zeros((len(self.envelopes), len(st.steps)), np.int64)
            breaks, bounds = [], []
            for vehicle, envelopes in enumerate(self.envelopes):
                for columns, _, (own_breaks, own_bounds) in envelopes:
                    group[vehicle, columns] = len(breaks)
                    breaks.append(own_breaks)
                    bounds.append(own_bounds)
            fronts = np.array([np.argmax(st.vehicle == v) for v in range(len(group))],
                              np.int64)
            peaks = (fronts, group, np.cumsum([0] + [len(b) for b in breaks]),
                     np.concatenate(breaks), np.concatenate(bounds, axis=1))
        upper, dynamic, static, moving, shear, reaction, static_reaction = self.fields.sweep(
            deck, np.ascontiguousarray(st.times), st.steps, st.travel(), self.forces, st.P0,
            st.vehicle == 0, self.sets, peaks, self.modal, self.acceleration, st.m,
            self.scale, st.mu[:, 0] * deck.dx)
        return upper, {"dynamic": dynamic, "static": static, "moving": moving, "shear": shear,
                       "reaction": reaction, "static_reaction": static_reaction}

    def responses(self, bounds: dict, t: np.ndarray, live: np.ndarray) -> dict:
        """Per scenario (B,): the largest downward deflection and the static loads', the
        largest |acceleration| with its node and time, and per support (B, supports) the
        largest |reaction|, the largest reaction and the static loads' largest; from the
        bounds and reactions of ``_sweep``."""
        dynamic, static, moving = bounds["dynamic"], bounds["static"], bounds["moving"]
        dead = ~live
        dynamic[dead], static[dead], moving[dead] = -np.inf, -np.inf, -np.inf
        deflection, _, _ = self._largest(dynamic, self._deflection_at, t)
        static_deflection, _, _ = self._largest(static, self._static_deflection_at, t)
        acceleration, node, when = self._largest(moving, self._acceleration_at, t)
        return {"deflection": deflection, "static_deflection": static_deflection,
                "acceleration": acceleration, "acceleration_node": node,
                "t_acceleration": when, "shear": bounds["shear"],
                "reaction": bounds["reaction"], "static_reaction": bounds["static_reaction"]}

    def _sweep(self, live: np.ndarray):
        """One pass over the steps in row chunks whose axle positions, load sets and weights
        serve ``_bounds`` and ``_response_bounds`` (compiled in one call on the simple span
        without watched nodes, ``_compiled_sweep``): every step's moment bounds (S + 1, B, R·K,
        −inf once a scenario has ended), the mid-span moments of the tyre forces and static
        loads (S + 1, B, 2) or None, and over each of ``supports`` the largest and the most
        hogging moment of every load set, (2, B, H, K) with the steps of the tyre forces'
        (2, B, H), the earliest on a tie (the most hogging as the largest of −M); and the
        responses' bounds and reactions for ``responses``."""
        B, H, S = len(self.st.steps), len(self.supports), len(live)
        if self.fields is not None and not len(self.watch):
            upper, responses = self._compiled_sweep()
            return upper, None, np.full((2, B, 0, self.load_sets), -np.inf), \
                np.zeros((2, B, 0), int), responses
        size = max(1, ROWS // B)  # steps per chunk
        uppers, mids = [], []
        extremes = np.full((2, B, H, self.load_sets), -np.inf)
        when = np.zeros((2, B, H), int)
        supports = (B, len(self.beam.support_nodes))
        responses = {"dynamic": np.empty((S, B)), "static": np.empty((S, B)),
                     "moving": np.empty((S, B)), "shear": np.zeros(supports),
                     "reaction": np.full(supports, -np.inf),
                     "static_reaction": np.full(supports, -np.inf)}
        for a in range(0, S, size):
            steps = slice(a, a + size)
            n = min(size, S - a)
            s, b = np.broadcast_to(np.arange(a, a + n)[:, None], (n, B)), \
                np.broadcast_to(np.arange(B), (n, B))
            x, loads = self._loads(s, b)                                  # (S, B, A, ·)
            weights = self._weights(x)
            peaks = self._static_peaks_bound(s, b) if self.envelopes else None
            upper, watched = self._bounds(steps, x, loads, weights, peaks)
            self._response_bounds(steps, x, loads[..., 1], weights, peaks, live[steps],
                                  responses)
            uppers.append(upper)
            if self.mid is not None:
                mids.append(watched[:, :, 0, :2])
            if H:
                moments = watched[:, :, -H:]
                signed = np.where(live[steps, None, :, None, None],
                                  np.stack([moments, -moments], axis=1), -np.inf)
                step = np.argmax(signed[..., 0], axis=0) + a          # (2, B, H)
                higher = signed[..., 0].max(axis=0) > extremes[..., 0]
                when = np.where(higher, step, when)
                extremes = np.maximum(extremes, signed.max(axis=0))
        upper = np.where(live[..., None], np.concatenate(uppers), -np.inf)
        extremes[1] *= -1
        return upper, (np.concatenate(mids) if mids else None), extremes, when, responses

    def _moment_maxima(self, upper: np.ndarray, t: np.ndarray, live: np.ndarray):
        """Per scenario and span (B, R): the largest dynamic moment, its node and time, and
        the largest static moments of every vehicle and of the first alone, from the bounds
        ``upper`` (S + 1, B, R·K).

        Three passes: the bounds; exact values (``_at_loads``) at the steps whose bound of
        some (span, set) reaches its exact value at that one's most promising step, the
        largest bounds first, each only while some bound still reaches its target's best value
        found (a tie is never left out); every node for the steps whose loaded-node bound
        still exceeds the best found."""
        deck, B, T = self.deck, upper.shape[1], upper.shape[2]
        promising = np.argmax(upper, axis=0)                           # (B, T)
        value, _, _, statics = self._at_loads(promising.ravel(), np.repeat(np.arange(B), T))
        reached = np.concatenate([value[..., None], statics], axis=2).reshape(B, T, T).diagonal(
            axis1=1, axis2=2).copy()  # target k's exact maximum at its most promising step
        reach = upper + _rounding(upper)
        steps, scenarios = np.nonzero((reach >= reached[None]).any(axis=2))
        # the most promising rows first: the largest excess of a bound over its target's value
        # (N·m: the targets are moments of one deck)
        excess = (reach[steps, scenarios] - reached[scenarios]).max(axis=1)
        order = np.argsort(-excess, kind="stable")
        steps, scenarios = steps[order], scenarios[order]
        size = ROWS // 4 if deck.full_fields else ROWS
        parts = []
        for a in range(0, len(steps), size):
            s, b = steps[a:a + size], scenarios[a:a + size]
            may = (reach[s, b] >= reached[b]).any(axis=1)
            s, b = s[may], b[may]
            if len(s):
                part = self._at_loads(s, b)
                exact = np.concatenate([part[0][..., None], part[3]], axis=2).reshape(len(s), T)
                np.maximum.at(reached, b, exact)  # the best found so far of every target
                parts.append((s, b, *part))
        steps, scenarios, value, node_at, loaded_upper, statics = (
            np.concatenate(p) for p in zip(*parts, strict=True))
        best, node, t_max = self._first_largest_per_span(steps, scenarios, value, node_at,
                                                           t, B)
        static = np.full((B, len(deck.spans), self.sets - 1), -np.inf)
        np.maximum.at(static, scenarios, statics)
        single = (self._first_vehicle_static(t, live)[:, None] if deck.has_envelope
                  else static[..., -1])
        static = static[..., 0] if self.sets > 1 else single
        field_steps = (loaded_upper > best[scenarios]).any(axis=1)  # may beat it: every node
        s, b = steps[field_steps], scenarios[field_steps]
        found = []
        for start in range(0, len(s), ROWS // 4):  # rows of every node each
            ss, bb = s[start:start + ROWS // 4], b[start:start + ROWS // 4]
            i, wl, wr = self._weights(self._positions(ss, bb))
            found.append((ss, bb, *self._moment_field_maxima(ss, bb, i, wl, wr)))
        if found:
            ss, bb, peak, peak_node = (np.concatenate(p) for p in zip(*found, strict=True))
            value, node_at, t_at = self._first_largest_per_span(ss, bb, peak, peak_node, t, B)
            better = value > best
            best[better], node[better], t_max[better] = (value[better], node_at[better],
                                                         t_at[better])
        return best, node, t_max, static, single

    def _moment_field_maxima(self, s, b, i, wl, wr):
        """Each span's largest moment over its nodes and its node at steps s of scenarios b,
        the axles at (i, wl, wr): (rows, R) each."""
        deck, coordinates, forces = self.deck, self.modal[s, b], self.forces[s, b]
        if self.fields is not None:
            starts, stops = (np.array(ends, np.int64) for ends in zip(*[
                (r.start, r.stop) for r in deck.spans], strict=True))
            return self.fields.moment_maxima(coordinates, i, wl, wr, forces, deck.shapes,
                                             deck.x, deck.span, deck.local, starts, stops)
        return deck.span_maxima(deck.moment_field(coordinates, i, wl, wr, forces))

    def peaks(self) -> Iterator[Peaks]:
        """Maxima over nodes and steps, per scenario, with the records, the spans' sagging and
        the supports' reactions and hogging (``SpanEffect``, ``SupportEffect``); scenario by
        scenario, so that only one scenario's copy of its tyre-force record is held at once."""
        st, deck, beam, t = self.st, self.deck, self.beam, self.st.times.T  # (S + 1, B)
        live = np.arange(len(t))[:, None] <= st.steps
        upper, mid, extremes, when, bounds = self._sweep(live)
        best, node, t_max, static, single = self._moment_maxima(upper, t, live)
        more = self.responses(bounds, t, live)
        high, low = extremes
        nodes = self.watch[len(self.watch) - len(self.supports):]
        for b in range(len(best)):
            n = int(st.steps[b]) + 1
            midspan = {} if self.mid is None else {
                "t": t[:n, b], "deflection": self.deflection[:n, b], "moment": mid[:n, b, 0],
                "static_moment": mid[:n, b, 1]}
            spans = tuple(SpanEffect(k, float(best[b, k - 1]), float(static[b, k - 1]),
                                     float(single[b, k - 1]), float(deck.x[node[b, k - 1]]),
                                     float(t_max[b, k - 1]))
                          for k in range(1, len(deck.spans) + 1))
            hogging = {s: {"min_moment_n_m": float(low[b, h, 0]),
                           "min_static_moment_n_m": float(low[b, h, 1]),
                           "min_static_moment_single_n_m": float(low[b, h, -1]),
                           "t_s": float(t[when[1, b, h], b])}
                       for h, s in enumerate(self.supports) if s in beam.interior_supports}
            supports = tuple(SupportEffect(s + 1, float(beam.supports_m[s]),
                                           float(more["reaction"][b, s]),
                                           float(more["static_reaction"][b, s]),
                                           **hogging.get(s, {}))
                             for s in range(len(beam.supports_m)))
            value, t_value, node_value = _deck_maximum(
                np.r_[best[b], high[b, :, 0]], np.r_[t_max[b], t[when[0, b], b]],
                np.r_[node[b], nodes])
            yield Peaks(value, node_value, t_value,
                        float(np.r_[static[b], high[b, :, 1]].max()),
                        float(np.r_[single[b], high[b, :, -1]].max()),
                        t[:n, b], self.iterations[:n, b], midspan,
                        float(more["deflection"][b]), float(more["static_deflection"][b]),
                        float(more["acceleration"][b]), int(more["acceleration_node"][b]),
                        float(more["t_acceleration"][b]), tuple(more["shear"][b]),
                        tuple(more["static_reaction"][b]),
                        np.ascontiguousarray(self.forces[:n, b]), spans,
                        supports)


def _track_reactions(out: dict, live: np.ndarray, dynamic: np.ndarray, static: np.ndarray
                     ) -> None:
    """Into ``out`` (``_Recorder._sweep``'s): the running largest |reaction| ("shear"),
    reaction and static loads' reaction per scenario and support over the steps ``live``
    (S, B) of the reactions (S, B, supports) of the tyre forces with the deck's inertia and
    of the static loads."""
    ok = live[..., None]
    np.maximum(out["shear"], np.where(ok, np.abs(dynamic), 0.0).max(axis=0), out=out["shear"])
    for key, reactions in (("reaction", dynamic), ("static_reaction", static)):
        np.maximum(out[key], np.where(ok, reactions, -np.inf).max(axis=0), out=out[key])


def _deck_maximum(values, times, nodes) -> tuple[float, float, int]:
    """The deck's largest moment from the spans' and the supports' (value, time, node), the
    earliest and then the leftmost on a tie, as the reference's argmax over steps and nodes."""
    k = np.lexsort((nodes, times, -values))[0]
    return float(values[k]), float(times[k]), int(nodes[k])


def _rounding(bound: np.ndarray) -> np.ndarray:
    """A margin of rounding for the comparison of bounds with exact values (0 where a bound
    is not finite)."""
    return 1e-12 * np.abs(np.where(np.isfinite(bound), bound, 0.0))
