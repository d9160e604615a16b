"""The batched step (``batched_step.BatchStep.step``) compiled with Numba: the same arithmetic,
scenario by scenario and step by step over a chunk of steps in one call, so that no NumPy call
is paid per tiny matrix. Optional: it runs where Numba is installed
(``batched.compiled_backend``), and the NumPy step stays the reference it is tested against
(equal within rounding).

Per scenario and step, as ``BatchStep.step``: the modes at the axles (``Deck.at_points``, from
their positions, ``Motion``), the free steps of the modes (s' = Φ s) and the vehicles' state
at t_{n+θ} under f = 0, the tyre forces at t_{n+θ} by the fixed point preconditioned with the
vehicles' exact part (its rounds from its bound, ``batched_step.fixed_point_rounds``) or,
where it may not be used or a tyre that may lift off pulls, by the exact primal active set
from the contact set at t_n; then the modes' s' += Γ f, the vehicles' new state by the
scheme's formulas (their effective form, ``pack``), and the forces at t_{n+1}, recorded with
the state (``Record``). The vehicle slots are packed side by side:
each slot's matrices in the top-left corner of arrays of the largest slot's size. Forces in
N, displacements in m, SI units.
"""

from __future__ import annotations

import numba
import numpy as np

from . import batched_step
from .batched_deck_kernel import table_row
from .batched_step import FIXED_POINT_MAX_CONTRACTION, FIXED_POINT_RTOL

compiled = numba.njit(cache=True, nogil=True, fastmath={"reassoc", "contract"})
"""Compiled once and cached on disk; sums may be reassociated and multiply-adds fused
(rounding only: no assumption about NaN, infinities or signed zeros)."""
inlined = numba.njit(cache=True, nogil=True, fastmath={"reassoc", "contract"}, inline="always")
"""The small helpers, inlined where they are called (a call passing arrays costs more than
the helper's arithmetic)."""


def pack(stepper, prepared: dict, vehicles) -> dict:
    """``prepared`` (``BatchStep.prepare`` with ``effective``, and each scenario's h = θΔt and
    Δt (s) as "h" and "dt") with the vehicles' step in its effective form for the kernel, in
    place of the slots' transitions: per slot the accelerations at t_{n+θ} under f = 0,
    ẍ_θ = R s (d × 3d, ``Scheme.transition``'s prediction), and the response to the tyre
    forces A⁻¹ Wᵀ (d × axles) and the wheel map W (axles × d), each (B, slots, rows, columns)
    with slot s in the corner of its own size (zeros elsewhere). Displacements and velocities
    follow from ẍ_θ by the scheme's explicit formulas (eqs 20–24), d multiply-adds each, where
    the transition's product costs 3d."""
    B, S = prepared["a"].shape[0], len(stepper.slots)
    d = max(dofs for dofs, _ in stepper.slots)
    A = max(axles for _, axles in stepper.slots)
    free, transfer = np.zeros((B, S, d, 3 * d)), np.zeros((B, S, d, A))
    wheels = np.zeros((B, S, A, d))
    for s, ((dofs, axles), (*_, W), (accelerations, inverse)) in enumerate(zip(
            stepper.slots, vehicles, prepared["effective"], strict=True)):
        free[:, s, :dofs, :3 * dofs] = accelerations
        transfer[:, s, :dofs, :axles] = inverse @ np.swapaxes(W, 1, 2)
        wheels[:, s, :axles, :dofs] = W
    kept = {key: value for key, value in prepared.items() if key not in ("slots", "effective")}
    return {**kept, "slots": (free, transfer, wheels)}


def advance(stepper, scheme, prepared, state, motion, known, P0, kt, ct, dx, uplift,
            mass, accel, record: Record):
    """The chunk's steps of ``BatchStep.step``, each as that one, with the axles' kinematics
    at t_{n+θ} and at the grid's t_{n+1} and the fixed point's rounds
    (``batched_step.fixed_point_rounds``) computed in the kernel from ``motion`` (``Motion``),
    and every step recorded into ``record``; ``known`` the forces at the chunk's first t_n;
    ``prepared`` packed (``pack``) for ``scheme``, the rest as ``BatchStep.step``. Returns the
    state after the chunk, (B, 3, J) and per slot (B, 3d), and the forces at t_{n+θ}
    (n, B, A) with the contact set's iterations (n, B) of every step."""
    beam, slots = state
    n, B = motion.times.shape[1] - 1, beam.shape[0]
    A = stepper.n_axles
    dofs = np.array([dofs for dofs, _ in stepper.slots], np.int64)
    starts = np.array([part.start for part in stepper.axles], np.int64)
    widths = np.array([axles for _, axles in stepper.slots], np.int64)
    packed = np.zeros((B, len(slots), 3 * int(dofs.max())))
    for s, slot in enumerate(slots):
        packed[:, s, :slot.shape[1]] = slot
    beam = beam.copy()
    # what the structure lacks is passed as None: the compiled step is specialised to it
    masses = stepper.masses
    if masses is None:
        mass = accel = convective = None
    else:
        accel = np.zeros((B, A)) if accel is None else accel
        convective = masses.convective if masses.convective.any() else None
    operator, gamma = prepared["beam"]
    free, transfer, wheels = prepared["slots"]
    forces, iterations = np.empty((n, B, A)), np.empty((n, B), np.int64)
    inputs = (operator, gamma, free, transfer, wheels, dofs, starts, widths,
              prepared["h"], prepared["dt"],
              np.array([scheme.theta, scheme.beta, scheme.gamma]), prepared["rhs"],
              prepared["inverse"], prepared["inverse_norm"], prepared["flexibility"],
              prepared["scaled"], prepared["a"], prepared["b"], prepared["bh2"][:, 0],
              prepared["gh"][:, 0], P0, kt, ct if motion.rates else None, float(dx), uplift,
              mass, accel, convective,
              motion.arrays(), known, batched_step.MAX_ACTIVE_SET_ITERATIONS)
    # the state is advanced in place: beam and packed are this call's own contiguous arrays
    _chunk(beam, packed, *_contiguous(inputs), record.arrays(), forces, iterations)
    return (beam, [packed[:, s, :3 * d] for s, d in enumerate(dofs)]), forces, iterations


class Record:
    """Where the kernel keeps each step (``batched._Recorder``): from step ``first`` on, of
    the running scenarios (``rows`` (B,), their indices in the whole batch), r = m ⊙ (q −
    q_s) into ``modal`` with the running scenarios' moment ``factors`` m and static parts
    (``static``: 1/(Δx k), so that q − q_s = q + Σ_a ψ_aj F_a static_j), q̈ into
    ``acceleration``, the tyre forces at the grid's t_{n+1} and the contact set's
    iterations, and Σ_j q_j Φ_j at mid-span (``shape``, its modes' values there) into
    ``deflection`` where it is kept (else None)."""

    def __init__(self, first, rows, modal, acceleration, forces, iterations, deflection,
                 factors, static, shape):
        self.first, self.rows = first, rows
        self.into = (modal, acceleration, forces, iterations)
        self.deflection, self.factors, self.static, self.shape = (deflection, factors, static,
                                                                  shape)

    def arrays(self) -> tuple:
        """The kernel's ``record`` argument."""
        kept = self.deflection is not None
        return (self.first, np.ascontiguousarray(self.rows, np.int64), *self.into,
                self.deflection if kept else np.zeros((1, 1)), kept,
                np.ascontiguousarray(self.factors), np.ascontiguousarray(self.static),
                np.zeros(self.factors.shape[1]) if self.shape is None else self.shape)


class Motion:
    """What the kernel needs to read the deck and the road at the axles over a chunk of n
    steps: ``times`` (B, n + 1) each scenario's grid from the chunk's first t_n on, the axles'
    x (m) at t_{n+θ} and at t_{n+1} (n, B, A each, ``batched_deck_kernel.positions``: the
    element an axle is on decides its slope and curvature, so x is the NumPy path's to the
    bit), their speed0 and accel along their travel and their sign (B, A), the deck's
    interpolation tables (``Deck.interpolation``, ``Deck.curvature_interpolation``) and
    geometry (span, Δx, elements, the support rounding margin, m) and the road: its
    elevation and slope at t_{n+θ} and t_{n+1} (n, B, A each; (0, B, A) where the kernel
    reads it itself) and the sines it reads (``batched._Roads.sines``, (B, 4); (0, 4) where
    it is given or every profile is level); ``rates`` whether slopes and velocities are
    read."""

    def __init__(self, times, x, speed0, accel, sign, tables, geometry, roads, rates: bool):
        self.times, self.x, self.rates = times, x, rates
        self.travel = (speed0, accel, sign)
        self.tables, self.geometry, self.roads = tables, geometry, roads

    def arrays(self) -> tuple:
        """The kernel's ``motion`` argument."""
        return (self.times, *self.x, *self.travel, *self.tables,
                np.array(self.geometry, float), *self.roads)


def _contiguous(inputs):
    """The kernel's inputs with every array C-contiguous (one compiled signature)."""
    return tuple(_contiguous(x) if isinstance(x, tuple) else
                 np.ascontiguousarray(x) if isinstance(x, np.ndarray) else x for x in inputs)


@compiled
def _solve(matrix, rhs):
    """x of matrix x = rhs, by Gaussian elimination with partial pivoting (as LAPACK's)."""
    n = len(rhs)
    m, x = matrix.copy(), rhs.copy()
    for col in range(n):
        pivot = col
        for row in range(col + 1, n):
            if abs(m[row, col]) > abs(m[pivot, col]):
                pivot = row
        if pivot != col:
            for k in range(n):
                m[col, k], m[pivot, k] = m[pivot, k], m[col, k]
            x[col], x[pivot] = x[pivot], x[col]
        for row in range(col + 1, n):
            factor = m[row, col] / m[col, col]
            for k in range(col + 1, n):
                m[row, k] -= factor * m[col, k]
            x[row] -= factor * x[col]
    for col in range(n - 1, -1, -1):
        total = x[col]
        for k in range(col + 1, n):
            total -= m[col, k] * x[k]
        x[col] = total / m[col, col]
    return x


@inlined
def _rowdot(matrix, k, vector, n):
    """Σ_c matrix[k, c] vector[c], c < n."""
    total = 0.0
    for column in range(n):
        total += matrix[k, column] * vector[column]
    return total


@inlined
def _absdot(row, vector):
    """Σ_k |row_k| vector_k."""
    total = 0.0
    for k in range(len(vector)):
        total += abs(row[k]) * vector[k]
    return total


@inlined
def _dot(row, vector):
    """Σ_k row_k vector_k."""
    total = 0.0
    for k in range(len(vector)):
        total += row[k] * vector[k]
    return total


@inlined
def _mass_acceleration(psi, dpsi, kappa, v, accel, q, q_rate, q_acc, convective):
    """a of the axle's moving mass (``batched_step.Masses.acceleration``): ψ·q̈, plus
    2vψ'·q̇ + v²κ·q + v̇ψ'·q where ``convective``."""
    a = _dot(psi, q_acc)
    if convective:
        a += 2 * v * _dot(dpsi, q_rate) + v * v * _dot(kappa, q) + accel * _dot(dpsi, q)
    return a


@inlined
def _sine_road(x_m, sine, rates, r, r_slope):
    """``road.Sine`` at the axles' x (m): r = a sin(2πx/λ) and, where ``rates``, its slope
    r' = a k cos(kx), k = 2π/λ, where it lies (0 elsewhere), of ``sine`` (a, λ, and the x from
    and to which it lies, m); into (and returns) r and r'."""
    amplitude, wavelength, low, high = sine[0], sine[1], sine[2], sine[3]
    wavenumber = 2 * np.pi / wavelength
    for a in range(len(x_m)):
        x = x_m[a]
        lies = x >= low and x <= high
        r[a] = amplitude * np.sin(2 * np.pi * x / wavelength) if lies else 0.0
        if rates:
            r_slope[a] = amplitude * wavenumber * np.cos(wavenumber * x) if lies else 0.0
    return r, r_slope


@inlined
def _place(x_m, t, i, speed0, accel, sign, table, curvature_table, geometry, rates,
           curvatures, psi, dpsi, kappa, velocity):
    """Scenario i's axles at x (m) at time t (s): the modes ψ at them, their slopes ψ' (1/m)
    and the curvature table's κ (where ``rates``, ``curvatures``) and dx/dt (m/s), into the
    last four, as ``Deck.at_points`` and ``batched._Stack.velocities_m_s``."""
    deck_span, dx, elements, margin = geometry[0], geometry[1], int(geometry[2]), geometry[3]
    J = psi.shape[1]
    for x in range(len(velocity)):
        velocity[x] = sign[i, x] * (speed0[i, x] + accel[i, x] * t)
        row, xi = table_row(x_m[x], deck_span, dx, elements, margin)
        for m in range(J):
            rise = table[row, J + m]
            psi[x, m] = rise * xi + table[row, m]
            if rates:
                dpsi[x, m] = rise / dx
            if curvatures:
                kappa[x, m] = curvature_table[row, J + m] * xi + curvature_table[row, m]


@compiled
def _chunk(beam, slots, operator, gamma, free, transfer, wheels, dofs, starts, widths, h, dt,
           scheme, rhs0, inverse, inverse_norm, flexibility, scaled, a, b, bh2, gh, P0, kt, ct,
           dx, uplift, mass, accel, convective, motion, known, max_iterations, record,
           forces_out, iterations_out):
    """``advance``'s steps, scenario by scenario: the state after them into ``beam`` and
    ``slots``, each step into ``record`` (``Record``) and the forces at t_{n+θ} and
    iterations into the last two.

    What the structure lacks comes as None: ``ct`` where no rates are read (no damper, no
    convective mass), ``mass`` and ``accel`` without moving masses, ``convective`` where none
    is. None being a type of its own, each is a constant of the compiled step, which then has
    no code for what is absent."""
    has_rates, has_masses, has_convective = (ct is not None, mass is not None,
                                             convective is not None)
    theta, beta, gamma_ = scheme[0], scheme[1], scheme[2]
    (times, x_ahead, x_end, speed0, travel, sign, table, curvature_table, geometry,
     road_ahead, road_slope_ahead, road_end, road_slope_end, sines) = motion
    on_road = road_ahead.shape[0] > 0             # r and r' given at the axles
    on_sines = sines.shape[0] > 0                 # read here; else every profile is level
    (first_step, batch_rows, modal_rec, acceleration_rec, forces_rec, iterations_rec,
     deflection_rec, keep_deflection, factors, static, node_shape) = record
    n, B, J, A, S = times.shape[1] - 1, beam.shape[0], beam.shape[2], P0.shape[1], len(dofs)
    rows = operator.shape[1] - 3                  # the modes' predicted rows
    slot_of, within = np.empty(A, np.int64), np.empty(A, np.int64)
    for s in range(S):
        for w in range(widths[s]):
            slot_of[starts[s] + w], within[starts[s] + w] = s, w
    d_max = free.shape[2]
    q, modes = np.empty((3, J)), np.empty((rows + 3, J))
    u = np.empty(slots.shape[1:])
    free_acceleration = np.empty((S, d_max))                  # ẍ_θ under f = 0
    predicted, predicted_rate = np.empty((S, d_max)), np.empty((S, d_max))
    rhs, forces, deck, trial = np.empty(A), np.empty(A), np.empty(A), np.empty(A)
    c0, c1, c2, modal, column = np.empty(A), np.empty(A), np.empty(A), np.empty(J), np.empty(J)
    grid, level, sine, sine_slope = np.empty(A), np.zeros(A), np.zeros(A), np.zeros(A)
    # the axles at t_{n+θ} and at t_{n+1}: the modes, their slopes and curvatures, dx/dt
    psi, dpsi, kappa, v = np.empty((A, J)), np.zeros((A, J)), np.zeros((A, J)), np.empty(A)
    psi_end, dpsi_end, kappa_end = np.empty((A, J)), np.zeros((A, J)), np.zeros((A, J))
    v_end = np.empty(A)
    log_tolerance = np.log(FIXED_POINT_RTOL)
    for i in range(B):
        q[:], u[:], grid[:] = beam[i], slots[i], known[i]
        hi, dti = h[i], dt[i]
        for j in range(n):
            _place(x_ahead[j, i], times[i, j] + hi, i, speed0, travel, sign, table,
                   curvature_table, geometry, has_rates, has_convective, psi, dpsi, kappa, v)
            r, r_slope = level, level
            if on_road:
                r, r_slope = road_ahead[j, i], road_slope_ahead[j, i]
            elif on_sines:
                r, r_slope = _sine_road(x_ahead[j, i], sines[i], has_rates, sine, sine_slope)
            # the free steps of the modes (f = 0), and the vehicles' state at t_{n+θ} under
            # f = 0 (eqs 19–21: predicted, then corrected by βh² ẍ_θ and γh ẍ_θ)
            for k in range(rows + 3):
                for m in range(J):
                    modes[k, m] = (operator[i, k, 0, m] * q[0, m]
                                   + operator[i, k, 1, m] * q[1, m]
                                   + operator[i, k, 2, m] * q[2, m])
            for s in range(S):
                d = dofs[s]
                for k in range(d):
                    g = _rowdot(free[i, s], k, u[s], 3 * d)
                    x0, v0, a0 = u[s, k], u[s, d + k], u[s, 2 * d + k]
                    free_acceleration[s, k] = g
                    predicted[s, k] = (x0 + hi * v0 + hi * hi * (0.5 - beta) * a0
                                       + beta * hi * hi * g)
                    predicted_rate[s, k] = v0 + hi * (1 - gamma_) * a0 + gamma_ * hi * g
            # the contact system's right-hand side under F = P0 (eq 15)
            for x in range(A):
                s, w = slot_of[x], within[x]
                wheel = _rowdot(wheels[i, s], w, predicted[s], dofs[s])
                value = rhs0[i, x] + kt[i, x] * (r[x] + _dot(psi[x], modes[0]) - wheel)
                if has_rates:
                    wheel_rate = _rowdot(wheels[i, s], w, predicted_rate[s], dofs[s])
                    value += ct[i, x] * (v[x] * (r_slope[x] + _dot(dpsi[x], modes[0]))
                                         + _dot(psi[x], modes[1]) - wheel_rate)
                if has_masses:
                    value += mass[i, x] * _mass_acceleration(
                        psi[x], dpsi[x], kappa[x], v[x], accel[i, x], modes[0], modes[1],
                        modes[2], has_convective and convective[x])
                rhs[x] = value
                # the deck's part's coefficients (batched_step._deck_coefficients)
                c0[x], c1[x], c2[x] = a[i, x], b[i, x] * v[x] if has_rates else 0.0, 0.0
                if has_masses:
                    c0[x] = a[i, x] + mass[i, x]
                    if has_convective and convective[x]:
                        c1[x] += mass[i, x] * (2 * gh[i] * v[x] + bh2[i] * accel[i, x])
                        c2[x] = mass[i, x] * bh2[i] * v[x] * v[x]
            # the fixed point's rounds from its bound ρ (batched_step.fixed_point_rounds)
            for m in range(J):
                total = 0.0
                for x in range(A):
                    total += abs(psi[x, m])
                column[m] = total / scaled[i, m]
            largest = 0.0
            for x in range(A):
                bound = abs(c0[x]) * _absdot(psi[x], column)
                if has_rates:
                    bound += abs(c1[x]) * _absdot(dpsi[x], column)
                if has_convective:
                    bound += abs(c2[x]) * _absdot(kappa[x], column)
                largest = max(largest, bound)
            contraction = inverse_norm[i] * largest
            iterative = contraction <= FIXED_POINT_MAX_CONTRACTION
            rounds = (int(np.ceil(log_tolerance / np.log(contraction))) - 1
                      if iterative and contraction > 0.0 else 0)
            # the fixed point F ← V⁻¹ (rhs − D F) from F = V⁻¹ rhs
            inverse_i = inverse[i]
            for x in range(A):
                forces[x] = _rowdot(inverse_i, x, rhs, A)
            for _ in range(rounds):
                modal[:] = 0.0
                for x in range(A):
                    for m in range(J):
                        modal[m] += psi[x, m] * forces[x]
                for m in range(J):
                    modal[m] /= scaled[i, m]
                for x in range(A):
                    value = c0[x] * _dot(psi[x], modal)
                    if has_rates:
                        value += c1[x] * _dot(dpsi[x], modal)
                    if has_convective:
                        value += c2[x] * _dot(kappa[x], modal)
                    deck[x] = rhs[x] - value
                for x in range(A):
                    trial[x] = _rowdot(inverse_i, x, deck, A)
                forces[:] = trial
            iterations = 1
            exact = not iterative
            for x in range(A):
                exact = exact or (uplift[i, x] and forces[x] <= 0)
            if exact:
                iterations = _active_set(i, psi, dpsi, kappa, grid, scaled, flexibility, a,
                                         c0, c1, c2, rhs, uplift, has_rates, has_masses,
                                         has_convective, max_iterations, forces)
            # to t_{n+1} (eqs 22–24)
            for m in range(J):
                load = _dot(psi[:, m], forces) / dx
                for k in range(3):
                    q[k, m] = modes[rows + k, m] + gamma[i, k, m] * load
            for s in range(S):
                d, first = dofs[s], starts[s]
                for k in range(d):
                    accelerated = free_acceleration[s, k]
                    for w in range(widths[s]):
                        accelerated += transfer[i, s, k, w] * (forces[first + w]
                                                               - P0[i, first + w])
                    x0, v0, a0 = u[s, k], u[s, d + k], u[s, 2 * d + k]
                    a1 = (1 - 1 / theta) * a0 + accelerated / theta
                    u[s, k] = x0 + dti * v0 + dti * dti * (0.5 - beta) * a0 + beta * dti * dti * a1
                    u[s, d + k] = v0 + dti * (1 - gamma_) * a0 + gamma_ * dti * a1
                    u[s, 2 * d + k] = a1
            _place(x_end[j, i], times[i, j + 1], i, speed0, travel, sign, table,
                   curvature_table, geometry, has_rates, has_convective, psi_end, dpsi_end,
                   kappa_end, v_end)
            r, r_slope = level, level
            if on_road:
                r, r_slope = road_end[j, i], road_slope_end[j, i]
            elif on_sines:
                r, r_slope = _sine_road(x_end[j, i], sines[i], has_rates, sine, sine_slope)
            _axle_forces(i, psi_end, dpsi_end, kappa_end, v_end, r, r_slope, q, u, P0, kt, ct,
                         mass, accel, uplift, wheels, dofs, slot_of, within, convective, grid)
            step, row = first_step + j, batch_rows[i]
            for m in range(J):
                load = _dot(psi_end[:, m], grid)
                modal_rec[step, row, m] = factors[i, m] * (q[0, m] + load * static[i, m])
                acceleration_rec[step, row, m] = q[2, m]
            forces_rec[step, row], iterations_rec[step, row] = grid, iterations
            if keep_deflection:
                deflection_rec[step, row] = _dot(q[0], node_shape)
            forces_out[j, i], iterations_out[j, i] = forces, iterations
        beam[i], slots[i] = q, u


@inlined
def _axle_forces(i, psi, dpsi, kappa, v, r, r_slope, q, u, P0, kt, ct, mass, accel, uplift,
                 wheels, dofs, slot_of, within, convective, out):
    """``BatchStep.axle_forces`` of scenario i at the state (q, u) with the axles' kinematics
    (ψ, ψ', κ, dx/dt, road r and r'): into ``out``."""
    has_rates, has_masses, has_convective = (ct is not None, mass is not None,
                                             convective is not None)
    for x in range(len(out)):
        s, w, d = slot_of[x], within[x], dofs[slot_of[x]]
        wheel = wheels[i, s]
        force = P0[i, x] + kt[i, x] * (r[x] + _dot(psi[x], q[0]) - _rowdot(wheel, w, u[s], d))
        if has_rates:
            force += ct[i, x] * (v[x] * (r_slope[x] + _dot(dpsi[x], q[0])) + _dot(psi[x], q[1])
                                 - _rowdot(wheel, w, u[s, d:2 * d], d))
        if has_masses:
            force += mass[i, x] * _mass_acceleration(psi[x], dpsi[x], kappa[x], v[x],
                                                     accel[i, x], q[0], q[1], q[2],
                                                     has_convective and convective[x])
        out[x] = max(force, 0.0) if uplift[i, x] else force


@compiled
def _active_set(i, psi, dpsi, kappa, contact, scaled, flexibility, a, c0, c1, c2, rhs,
                uplift, has_rates, has_masses, has_convective, max_iterations, forces):
    """``batched_step.active_set`` for scenario i, from the contact set of the forces
    ``contact`` at t_n: the forces into ``forces``; returns the iterations."""
    A, J = len(rhs), len(scaled[i])
    active = np.empty(A, np.bool_)
    for x in range(A):
        active[x] = contact[x] > 0 or not uplift[i, x]
    # the contact system's matrix Z (batched_step.contact_forces)
    spread = np.empty((J, A))
    for m in range(J):
        for x in range(A):
            spread[m, x] = psi[x, m] / scaled[i, m]
    response = np.empty((A, A))
    for x in range(A):
        for k in range(A):
            deck_part = _dot(psi[x], spread[:, k])
            if has_masses:
                value = c0[x] * deck_part + a[i, x] * flexibility[i, x, k]
            else:
                value = a[i, x] * (deck_part + flexibility[i, x, k])
            if has_rates:
                value += c1[x] * _dot(dpsi[x], spread[:, k])
            if has_convective:
                value += c2[x] * _dot(kappa[x], spread[:, k])
            response[x, k] = value
    lifts = False
    for x in range(A):
        lifts = lifts or uplift[i, x]
    matrix, right = np.empty((A, A)), np.empty(A)
    iterations = 0
    while True:
        for x in range(A):
            for k in range(A):
                unit = 1.0 if x == k else 0.0
                matrix[x, k] = unit + response[x, k] if active[x] else unit
            right[x] = rhs[x] if active[x] else 0.0
        forces[:] = _solve(matrix, right)
        iterations += 1
        if not lifts:
            return iterations
        settled = True
        for x in range(A):
            if uplift[i, x]:
                if active[x]:
                    new = forces[x] > 0
                else:
                    new = rhs[x] - _dot(response[x], forces) > 0
            else:
                new = True
            settled = settled and new == active[x]
            active[x] = new
        if settled or iterations > max_iterations:
            return iterations
