"""Batched solver: many scenarios of one structure advanced together, vectorised with NumPy.

The scenarios share the beam's mesh (span, elements, stencils), the scheme and the vehicle
models slot by slot; they may differ in beam stiffness, mass and damping, vehicle parameters,
speeds, positions, accelerations, road profiles, uplift and Δt.

The step itself is emitted code: ``templates/batched.py.j2`` rendered for the structure (the
DOFs and axles of each vehicle slot) into ``vbigen.generated.batched_*`` or the cache. It uses
the structure of the problem rather than dense algebra: the hinged FD beam is diagonal in the
discrete sine basis (DESIGN §3), so no beam matrix is factorised and the moment field is
S (m_j q_j), one fast sine transform, with m_j the moment stencil's eigenvalues; each step
has a few contact points, so the tyre forces solve an (axles × axles) system per scenario,
exactly, by an active set. The
vehicle matrices come from the vehicles' generated modules evaluated on the whole batch of
parameter sets at once. With all N−1 modes it is the reference solver's discrete model.

This module prepares the inputs, asks the beam and the roads where the axles are, and records.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from types import ModuleType

import numpy as np
import scipy.fft
from threadpoolctl import threadpool_limits

from ..generated import fd_stencils
from ..modelgen.errors import InputError
from ..modelgen.stencils import MOMENT_STENCILS
from .case import Case
from .coupling import CoupledSystem
from .integrators import time_axis
from .reference import ConvergenceError, describe_axle
from .results import Peaks, Result, assemble, midspan_unknown
from .vehicles import cached_module


def step_module(slots: tuple[tuple[int, int], ...]) -> ModuleType:
    """The emitted batched step for vehicle slots of (DOFs, axles): committed or cached."""
    from ..modelgen.render import batched_module_name, generator_version, render_batched

    name = batched_module_name(slots)
    try:
        module = importlib.import_module(f"vbigen.generated.{name}")
        if module.GENERATOR == generator_version():
            return module
    except ModuleNotFoundError:
        pass
    return cached_module(f"{name}_{generator_version()}", lambda: render_batched(slots))


@dataclass(frozen=True)
class _Stack:
    """Per-scenario constants, stacked along a leading batch axis (SI units)."""

    mu: np.ndarray          # (B, 1) kg/m
    k: np.ndarray           # (B, n) modal stiffness
    c: np.ndarray           # (B, n) modal damping
    m: np.ndarray           # (B, n) modal moment factors: M field = S (m ⊙ q)
    h: np.ndarray           # (B, 1) θΔt
    dt: np.ndarray          # (B, 1)
    steps: np.ndarray       # (B,)
    front0: np.ndarray      # (B, A) front-axle x0 of each axle's vehicle
    speed0: np.ndarray      # (B, A)
    accel: np.ndarray       # (B, A)
    offset: np.ndarray      # (B, A)
    P0: np.ndarray          # (B, A)
    kt: np.ndarray          # (B, A)
    ct: np.ndarray          # (B, A)
    single: np.ndarray      # (A,) axles of the first vehicle
    vehicles: list          # per slot: (M, C_s, K_s, W), each with the batch axis first
    uplift: np.ndarray      # (B, 1) bool


def _check_structure(cases: list[Case]) -> None:
    first = cases[0]
    for i, case in enumerate(cases[1:], start=2):
        b, b0 = case.beam, first.beam
        mesh, mesh0 = ((x.span_m, x.elements, x.stencil, x.moment_stencil) for x in (b, b0))
        if mesh != mesh0:
            raise InputError(f"cases[{i}].bridge", mesh, f"the mesh of cases[1] {mesh0} (span, "
                             "elements, stencil, moment_stencil) within one batch")
        if case.scheme != first.scheme:
            raise InputError(f"cases[{i}].solver.scheme", case.scheme.name,
                             f"the scheme of cases[1] ({first.scheme.name}) within one batch")
        models = [c.vehicle.module for c in case.event.crossings]
        if models != [c.vehicle.module for c in first.event.crossings]:
            raise InputError(f"cases[{i}].vehicles", [c.vehicle.name for c in
                                                      case.event.crossings],
                             "the vehicle models of cases[1], slot by slot, within one batch")


def _stack(systems: list[CoupledSystem]) -> _Stack:
    beam0 = systems[0].beam
    theta = np.pi * np.arange(1, beam0.elements) / beam0.elements
    d2 = fd_stencils.SINE_SYMBOL[MOMENT_STENCILS[beam0.moment_stencil]](theta)

    def rows(f):
        return np.stack([f(s) for s in systems])

    def per_axle(attribute):
        return rows(lambda s: [getattr(s.event.crossings[v], attribute)
                               for v in s.event.axle_vehicle])

    vehicles, loads, kt, ct = [], [], [], []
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
    return _Stack(
        mu=rows(lambda s: [s.beam.mass_per_length_kg_m]),
        k=rows(lambda s: s.beam.modal_stiffness_n_per_m2),
        c=rows(lambda s: s.beam.modal_damping),
        m=rows(lambda s: s.beam.flexural_rigidity_n_m2 / s.beam.dx_m ** 2 * d2),
        h=rows(lambda s: [s.h_s]), dt=rows(lambda s: [s.dt_s]),
        steps=np.array([len(time_axis(s.event.duration_s, s.dt_s)) - 1 for s in systems]),
        front0=per_axle("x0_m"), speed0=per_axle("speed_m_s"),
        accel=per_axle("acceleration_m_s2"), offset=rows(lambda s: s.event.axle_offsets_m),
        P0=np.concatenate(loads, axis=1), kt=np.concatenate(kt, axis=1),
        ct=np.concatenate(ct, axis=1), single=systems[0].event.axle_vehicle == 0,
        vehicles=vehicles, uplift=np.array([[s.uplift] for s in systems]),
    )


class _Roads:
    """Road elevation and slope for every scenario, one evaluation per distinct profile."""

    def __init__(self, systems: list[CoupledSystem]):
        groups: dict = {}
        for b, s in enumerate(systems):
            groups.setdefault(s.event.road, []).append(b)
        self.groups = [(road, np.array(b)) for road, b in groups.items()]

    def __call__(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r, slope = np.empty_like(x), np.empty_like(x)
        for road, b in self.groups:
            r[b], slope[b] = road.elevation_m(x[b]), road.slope(x[b])
        return r, slope


def simulate_batch(cases: list[Case]) -> list[Result]:
    """Run many cases of one structure together; results in the order of ``cases``.

    BLAS runs on one thread here: the products are small, and threaded OpenBLAS spent 8 ms
    instead of 0.07 ms on a (16×199)·(199×199) product when the other core was busy (measured
    on this project's 2-core machine); parallelism belongs to whole batches instead.
    """
    if not cases:
        return []
    with threadpool_limits(limits=1, user_api="blas"):
        return _simulate_batch(cases)


def _simulate_batch(cases: list[Case]) -> list[Result]:
    _check_structure(cases)
    systems = [CoupledSystem(c.beam, c.event, c.scheme, c.dt_s, c.uplift) for c in cases]
    scheme, beam = cases[0].scheme, cases[0].beam
    st = _stack(systems)
    emitted = step_module(tuple((c.vehicle.mass_matrix.shape[0], len(c.vehicle.axles))
                                for c in cases[0].event.crossings))
    S = np.array(beam.modal_shapes)  # writeable: NumPy's matmul skips BLAS on read-only arrays
    roads = _Roads(systems)
    B, n = st.P0.shape[0], beam.elements - 1
    prepared = emitted.prepare(scheme.beta, scheme.gamma, st.h, st.mu, st.c, st.k, st.vehicles)

    def kinematics(t):
        """ψ, ψ' (modal load and slope vectors), v, r, r' of every axle at times t (B, 1)."""
        x = st.front0 + st.speed0 * t + 0.5 * st.accel * t * t - st.offset
        i, wl, wr = beam.point_weights(x)
        _, sl, sr = beam.point_slope_weights(x)
        left, right = S[i], S[i + 1]                                           # (B, A, n)
        r, r_slope = roads(x)
        return (wl[..., None] * left + wr[..., None] * right,
                sl[..., None] * left + sr[..., None] * right,
                st.speed0 + st.accel * t, r, r_slope), x

    def forces_now(state, k):
        q, qv, _, us, uvs, _ = state
        return emitted.tyre_forces(st.P0, st.kt, st.ct, st.uplift, k, q, qv,
                                   emitted.wheel_motion(st.vehicles, us),
                                   emitted.wheel_motion(st.vehicles, uvs))

    # t = 0: beam at rest, vehicles in static equilibrium (as reference.initial_state)
    zeros = [np.zeros((B, v[0].shape[1])) for v in st.vehicles]
    state = (np.zeros((B, n)), np.zeros((B, n)), None, zeros, [z.copy() for z in zeros], None)
    k0, _ = kinematics(np.zeros((B, 1)))
    forces = forces_now(state, k0)
    qa, uas = emitted.initial_accelerations(beam.dx_m, st.mu, st.P0, st.vehicles, k0, forces)
    state = (*state[:2], qa, *state[3:5], uas)
    steps = int(st.steps.max())
    record = _Recorder(st, S, beam, B, st.P0.shape[1], steps)
    record(0, np.zeros((B, 1)), state[0], forces, k0, np.zeros(B, int))
    theta_beta_gamma = (scheme.theta, scheme.beta, scheme.gamma)
    for step in range(1, steps + 1):
        t_theta = (step - 1) * st.dt + st.h
        k, x = kinematics(t_theta)
        state, forces, iterations = emitted.step(
            theta_beta_gamma, st.h, st.dt, beam.dx_m, st.c, st.k, st.P0, st.kt, st.ct,
            st.uplift, st.vehicles, prepared, state, k, forces > 0)
        if iterations.max() > emitted.MAX_ACTIVE_SET_ITERATIONS:
            b = int(np.argmax(iterations))
            axle = int(np.argmax(forces[b] <= 0))
            raise ConvergenceError(
                f"the contact set did not settle at t = {float(t_theta[b, 0]):.6g} s in "
                f"scenario {b + 1} ({describe_axle(systems[b], axle)}, x = {x[b, axle]:.4g} m):"
                f" it kept changing after {emitted.MAX_ACTIVE_SET_ITERATIONS} iterations")
        k1 = k if scheme.theta == 1 else kinematics(step * st.dt)[0]  # t_{n+θ} is t_{n+1}
        record(step, step * st.dt, state[0], forces_now(state, k1), k1, iterations)
    return [assemble(system, record.peaks(b, system), dt_rule=case.dt_rule, solver="batched")
            for b, (system, case) in enumerate(zip(systems, cases, strict=True))]


class _Recorder:
    """Running maxima of the dynamic and static moment fields, mid-span and contact records."""

    def __init__(self, st: _Stack, S: np.ndarray, beam, B: int, A: int, steps: int):
        self.st, self.S, self.dx = st, S, beam.dx_m
        self.mid = midspan_unknown(beam)
        self.best = np.full(B, -np.inf)
        self.node = np.zeros(B, int)
        self.t_max = np.zeros(B)
        self.static = np.full(B, -np.inf)
        self.single = np.full(B, -np.inf)
        self.off = np.zeros((steps + 1, B, A), bool)
        self.iterations = np.zeros((steps + 1, B), int)
        self.midspan = np.zeros((3, steps + 1, B))

    def __call__(self, step, t, q, forces, k, iterations):
        st = self.st
        live = step <= st.steps
        psi = k[0]
        fields = [q, -np.einsum("ban,ba->bn", psi, st.P0) / (self.dx * st.k)]  # + static
        if not st.single.all():  # the first vehicle alone, for daf_single
            fields.append(-np.einsum("ban,ba->bn", psi, st.P0 * st.single) / (self.dx * st.k))
        # S is the orthonormal DST-I: each moment field costs one O(n log n) transform
        moments, static, *single = np.split(scipy.fft.dst(
            np.concatenate(fields) * np.tile(st.m, (len(fields), 1)), type=1, norm="ortho",
            axis=1), len(fields))
        single = single[0] if single else static
        node = np.argmax(moments, axis=1)
        peak = moments[np.arange(len(node)), node]
        better = live & (peak > self.best)
        self.best = np.where(better, peak, self.best)
        self.node = np.where(better, node, self.node)
        self.t_max = np.where(better, t[:, 0], self.t_max)
        self.static = np.where(live, np.maximum(self.static, static.max(axis=1)), self.static)
        self.single = np.where(live, np.maximum(self.single, single.max(axis=1)), self.single)
        self.off[step] = forces <= 0.0
        self.iterations[step] = iterations
        if self.mid is not None:
            self.midspan[:, step] = (q @ self.S[self.mid], moments[:, self.mid],
                                     static[:, self.mid])

    def peaks(self, b: int, system: CoupledSystem) -> Peaks:
        n = int(self.st.steps[b]) + 1
        t = np.arange(n) * float(self.st.dt[b, 0])
        midspan = {} if self.mid is None else dict(zip(
            ("deflection", "moment", "static_moment"), self.midspan[:, :n, b], strict=True))
        if midspan:
            midspan = {"t": t, **midspan}
        return Peaks(float(self.best[b]), int(self.node[b]), float(self.t_max[b]),
                     float(self.static[b]), float(self.single[b]), t, self.off[:n, b],
                     self.iterations[:n, b], midspan)
