"""Batched solver: many scenarios of one structure advanced together, vectorised with NumPy.

The scenarios share the beam's mesh (span, elements, stencils), the scheme and the vehicle
models (one generated module per vehicle slot); they may differ in beam stiffness, mass and
damping, vehicle parameters, speeds, positions, accelerations, road profiles, uplift and Δt.

It uses the structure of the problem rather than dense algebra:

- the hinged FD beam is diagonal in the discrete sine basis y = S q (DESIGN §3), so its Newmark
  step is one division per mode, and the moment field is S (m_j q_j) with m_j the moment
  stencil's own eigenvalues — no beam matrix is ever factorised;
- each step has only a few contact points: the deck's response under axle i to the force of
  axle k is the modal sum G_ik = βh²/Δx Σ_j ψ_ij ψ_kj / e_j, and the vehicle's is a constant
  per-scenario matrix, so the tyre forces solve a small (axles × axles) system per scenario;
- the no-uplift rule F ≥ 0 is met by a primal active-set iteration on that small system (the
  semi-smooth Newton method on max(0, ·), exact once the contact set stops changing).

With all N−1 modes it is the same discrete model as the reference solver, to round-off.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

from ..generated import fd_stencils
from ..modelgen.errors import InputError
from ..modelgen.stencils import MOMENT_STENCILS
from .case import Case
from .coupling import CoupledSystem
from .integrators import time_axis
from .reference import ConvergenceError, describe_axle
from .results import Peaks, Result, assemble, midspan_unknown

MAX_ACTIVE_SET_ITERATIONS = 30


@dataclass(frozen=True)
class _Stack:
    """Per-scenario constants, stacked along a leading batch axis."""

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
    M: np.ndarray           # (B, d, d) vehicle blocks
    Cs: np.ndarray
    Ks: np.ndarray
    W: np.ndarray           # (B, A, d)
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

    crossings = [s.event.crossings for s in systems]
    per_axle = [s.event.axle_vehicle for s in systems]
    return _Stack(
        mu=rows(lambda s: [s.beam.mass_per_length_kg_m]),
        k=rows(lambda s: s.beam.modal_stiffness_n_per_m2),
        c=rows(lambda s: s.beam.modal_damping),
        m=rows(lambda s: s.beam.flexural_rigidity_n_m2 / s.beam.dx_m ** 2 * d2),
        h=rows(lambda s: [s.h_s]), dt=rows(lambda s: [s.dt_s]),
        steps=np.array([len(time_axis(s.event.duration_s, s.dt_s)) - 1 for s in systems]),
        front0=np.stack([[c[v].x0_m for v in a] for c, a in zip(crossings, per_axle,
                                                                   strict=True)]),
        speed0=np.stack([[c[v].speed_m_s for v in a] for c, a in zip(crossings, per_axle,
                                                                     strict=True)]),
        accel=np.stack([[c[v].acceleration_m_s2 for v in a] for c, a in zip(crossings, per_axle,
                                                                            strict=True)]),
        offset=rows(lambda s: s.event.axle_offsets_m), P0=rows(lambda s: s.static_loads),
        kt=rows(lambda s: s.tyre_stiffness), ct=rows(lambda s: s.tyre_damping),
        single=systems[0].event.axle_vehicle == 0,
        M=rows(lambda s: s.vehicle_mass), Cs=rows(lambda s: s.vehicle_damping),
        Ks=rows(lambda s: s.vehicle_stiffness), W=rows(lambda s: s.wheel_map),
        uplift=np.array([[s.uplift] for s in systems]),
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
    S = np.array(beam.modal_shapes)  # a writeable copy: NumPy's matmul is ~10x slower on
                                     # read-only operands (no BLAS), measured in bench/
    roads = _Roads(systems)
    B, A, d = st.P0.shape[0], st.P0.shape[1], st.M.shape[1]
    beta, gamma, h = scheme.beta, scheme.gamma, st.h
    dx = beam.dx_m
    effective = st.mu + gamma * h * st.c + beta * h * h * st.k              # e_j (B, n)
    vehicle_inverse = (np.linalg.inv(st.M + gamma * h[..., None] * st.Cs
                                     + beta * (h * h)[..., None] * st.Ks) if d else st.M)
    WA = st.W @ vehicle_inverse if d else np.zeros((B, A, 0))                 # (B, A, d)
    vehicle_flex = WA @ np.swapaxes(st.W, 1, 2)                                # W A⁻¹ Wᵀ

    def kinematics(t):                                                         # t (B, 1)
        x = st.front0 + st.speed0 * t + 0.5 * st.accel * t * t - st.offset
        v = st.speed0 + st.accel * t
        i, wl, wr = beam.point_weights(x)
        _, sl, sr = beam.point_slope_weights(x)
        left, right = S[i], S[i + 1]                                            # (B, A, n)
        psi = wl[..., None] * left + wr[..., None] * right
        dpsi = sl[..., None] * left + sr[..., None] * right
        r, r_slope = roads(x)
        return x, v, psi, dpsi, r, r_slope

    def tyre_forces(q, qv, u, uv, k):
        x, v, psi, dpsi, r, r_slope = k
        compression = r + np.einsum("ban,bn->ba", psi, q) - np.einsum("bad,bd->ba", st.W, u)
        rate = (v * (r_slope + np.einsum("ban,bn->ba", dpsi, q))
                + np.einsum("ban,bn->ba", psi, qv) - np.einsum("bad,bd->ba", st.W, uv))
        force = st.P0 + st.kt * compression + st.ct * rate
        return np.where(st.uplift, np.maximum(force, 0.0), force)

    # t = 0: beam at rest, vehicles in static equilibrium (as reference.initial_state)
    n = beam.elements - 1
    q, qv = np.zeros((B, n)), np.zeros((B, n))
    u, uv = np.zeros((B, d)), np.zeros((B, d))
    k0 = kinematics(np.zeros((B, 1)))
    forces = tyre_forces(q, qv, u, uv, k0)
    qa = -np.einsum("ban,ba->bn", k0[2], forces) / (dx * st.mu)
    ua = (np.linalg.solve(st.M, np.einsum("bad,ba->bd", st.W, forces - st.P0)[..., None])[..., 0]
          if d else u)

    steps = int(st.steps.max())
    record = _Recorder(st, S, beam, B, A, steps)
    record(0, np.zeros((B, 1)), q, forces, k0, np.zeros(B, int))
    for step in range(1, steps + 1):
        t_prev = (step - 1) * st.dt
        k = kinematics(t_prev + h)
        x, v, psi, dpsi, r, r_slope = k
        q_p, qv_p = scheme.predict(q, qv, qa, h)
        u_p, uv_p = scheme.predict(u, uv, ua, h)
        qa_free = (-st.c * qv_p - st.k * q_p) / effective
        ua_free = (np.einsum("bij,bj->bi", vehicle_inverse, -np.einsum("bij,bj->bi", st.Cs, uv_p)
                             - np.einsum("bij,bj->bi", st.Ks, u_p)) if d else u_p)
        # the state under the axles for F = 0, and its linear response to the forces
        q0, qv0 = scheme.correct(q_p, qv_p, qa_free, h)
        u0, uv0 = scheme.correct(u_p, uv_p, ua_free, h)
        deck = np.einsum("ban,bkn->bak", psi / effective[:, None, :], psi) / dx  # (B, A, A)
        deck_slope = np.einsum("ban,bkn->bak", dpsi / effective[:, None, :], psi) / dx
        compression0 = (r + np.einsum("ban,bn->ba", psi, q0)
                        - np.einsum("bad,bd->ba", st.W, u0))
        rate0 = (v * (r_slope + np.einsum("ban,bn->ba", dpsi, q0))
                 + np.einsum("ban,bn->ba", psi, qv0) - np.einsum("bad,bd->ba", st.W, uv0))
        # Δ = Δ0 − βh² G F − βh² H (F − P0),  Δ̇ = Δ̇0 − v βh² G' F − γh G F − γh H (F − P0):
        # F = P0 + kt Δ + ct Δ̇ is linear in F on the set of axles in contact
        bh2, gh = beta * h[..., None] * h[..., None], gamma * h[..., None]
        flexibility = deck + vehicle_flex
        response = (st.kt[..., None] * bh2 * flexibility
                    + st.ct[..., None] * (bh2 * v[..., None] * deck_slope + gh * flexibility))
        rhs = (st.P0 + st.kt * compression0 + st.ct * rate0
               + np.einsum("bak,bk->ba", (st.kt[..., None] * bh2 + st.ct[..., None] * gh)
                           * vehicle_flex, st.P0))
        forces, iterations = _contact_solve(response, rhs, st.uplift, forces > 0)
        if iterations.max() > MAX_ACTIVE_SET_ITERATIONS:
            b = int(np.argmax(iterations))
            raise ConvergenceError(
                f"the contact set did not settle at t = {float(t_prev[b, 0] + h[b, 0]):.6g} s "
                f"in scenario {b + 1}: it kept changing after {MAX_ACTIVE_SET_ITERATIONS} "
                f"iterations ({describe_axle(systems[b], int(np.argmax(forces[b] <= 0)))})")
        qa_t = qa_free - np.einsum("ban,ba->bn", psi, forces) / (dx * effective)
        ua_t = ua_free + np.einsum("bad,ba->bd", WA, forces - st.P0) if d else u_p
        q, qv, qa = scheme.advance(q, qv, qa, qa_t, st.dt)
        if d:
            u, uv, ua = scheme.advance(u, uv, ua, ua_t, st.dt)
        k1 = kinematics(step * st.dt)
        record(step, step * st.dt, q, tyre_forces(q, qv, u, uv, k1), k1, iterations)
    return [assemble(system, record.peaks(b, system), dt_rule=case.dt_rule, solver="batched")
            for b, (system, case) in enumerate(zip(systems, cases, strict=True))]


def _contact_solve(response, rhs, uplift, active):
    """Solve F = rhs − R F on the axles in contact, F = 0 on the others (primal active set).

    Without uplift every axle is in contact and one solve suffices. With it, the set of axles in
    contact is updated from the trial forces until it stops changing: the semi-smooth Newton
    iteration for F = max(0, rhs − R F), which ends exactly. Returns forces and iterations.
    """
    B, A = rhs.shape
    eye = np.eye(A)
    active = np.where(uplift, active, True)
    iterations = np.zeros(B, int)
    pending = np.ones(B, bool)
    forces = np.zeros_like(rhs)
    while pending.any():
        b = np.flatnonzero(pending)
        a = active[b]
        system = np.where(a[:, :, None], eye + response[b], eye)
        trial = np.linalg.solve(system, np.where(a, rhs[b], 0.0)[..., None])[..., 0]
        linear = rhs[b] - np.einsum("bak,bk->ba", response[b], trial)
        new = np.where(uplift[b], np.where(a, trial > 0, linear > 0), True)
        forces[b] = trial
        iterations[b] += 1
        settled = (new == a).all(axis=1) | (iterations[b] > MAX_ACTIVE_SET_ITERATIONS)
        active[b] = new
        pending[b] = ~settled
    return forces, iterations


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
        psi = k[2]
        static_q = -np.einsum("ban,ba->bn", psi, st.P0) / (self.dx * st.k)
        single_q = -np.einsum("ban,ba->bn", psi, st.P0 * st.single) / (self.dx * st.k)
        moments, static, single = np.split(
            (np.concatenate([q, static_q, single_q]) * np.tile(st.m, (3, 1))) @ self.S.T, 3)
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
