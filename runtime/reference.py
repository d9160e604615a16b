"""Hand-coded reference solver: the paper's algorithm (section 4, Fig 3), written for clarity.

At every step the tyre forces are found by trial and error: assume the forces, advance the FD
beam and the vehicles with them (Wilson-θ or Newmark, eqs 19–24), recompute the forces from the
contact law (eq 15) and repeat until they stop changing. Moving masses (eqs 4–5) ride on the
deck: their forces are affine in the deck's accelerations, so their inertia joins the beam's
equations of the step exactly (a low-rank update, solved by the Woodbury identity) and only
the tyre forces are iterated. It is kept as the yardstick for the Newton and batched solvers,
not for speed.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from .coupling import CoupledSystem
from .integrators import step_lengths, time_axis
from .stepping import PROGRESS_STEPS, ConvergenceError, History, describe_axle, initial_state

#: Forces agree when they change by less than this fraction of the largest static axle load.
FORCE_TOLERANCE = 1e-10
MAX_ITERATIONS = 200


def deck_solver(system: CoupledSystem, kinematics, y_p, yv_p):
    """ÿ at t_{n+θ} as a function of the tyre forces, the moving masses' forces included.

    The beam's step is A ÿ = b + load(F), A = μI + γhC + βh²K. A mass's force is
    F_m = P0 + m (Gᵀÿ + a0) (``CoupledSystem.acceleration_weights``), so with U = Φ_m m/Δx
    (A + U Gᵀ) ÿ = b + load(F_tyres) + load(P0 + m a0), solved with A's Cholesky factor:
    (A + U Gᵀ)⁻¹ = A⁻¹ − A⁻¹U (I + Gᵀ A⁻¹ U)⁻¹ Gᵀ A⁻¹.
    """
    beam_rhs = -system.beam_damping @ yv_p - system.beam_stiffness @ y_p
    masses = system.inertial
    weights = kinematics.weights
    if not masses.any():
        return lambda forces: scipy.linalg.cho_solve(
            system.beam_factor, beam_rhs + system.beam_load(forces, weights))
    zero = np.zeros_like(y_p)
    free = system.static_loads + system.rigid_mass * system.load_acceleration(
        y_p, yv_p, zero, kinematics)
    G = system.acceleration_weights(kinematics)[:, masses]
    U = system.columns(weights)[:, masses] * system.rigid_mass[masses] / system.beam.dx_m
    AU = scipy.linalg.cho_solve(system.beam_factor, U)
    capacitance = scipy.linalg.lu_factor(np.eye(masses.sum()) + G.T @ AU)

    def solve(forces):
        b = beam_rhs + system.beam_load(np.where(masses, free, forces), weights)
        x = scipy.linalg.cho_solve(system.beam_factor, b)
        return x - AU @ scipy.linalg.lu_solve(capacitance, G.T @ x)

    return solve


def trial_and_error(system: CoupledSystem, predictors, forces, kinematics, t_s: float):
    """Accelerations at t_{n+θ} and tyre forces by fixed-point iteration on the forces."""
    scheme, h = system.scheme, system.h_s
    y_p, yv_p, u_p, uv_p = predictors
    deck = deck_solver(system, kinematics, y_p, yv_p)
    vehicle_rhs = -system.vehicle_damping @ uv_p - system.vehicle_stiffness @ u_p
    scale = max(system.static_loads.max(), 1.0)
    for iteration in range(1, MAX_ITERATIONS + 1):
        ya = deck(forces)
        ua = (scipy.linalg.cho_solve(system.vehicle_factor, vehicle_rhs +
                                     system.wheel_map.T @ (forces - system.static_loads))
              if system.n_dofs else u_p)
        y, yv = scheme.correct(y_p, yv_p, ya, h)
        u, uv = scheme.correct(u_p, uv_p, ua, h)
        new = system.contact_forces(y, yv, u, uv, kinematics, ya)
        change = np.abs(new - forces)
        if change.max() <= FORCE_TOLERANCE * scale:
            return ya, ua, forces, iteration  # the forces these accelerations were found for
        forces = new
    axle = int(np.argmax(change))
    raise ConvergenceError(
        f"trial and error did not converge at t = {t_s:.6g} s ({describe_axle(system, axle)}, "
        f"x = {kinematics[0][axle]:.4g} m): the force still changed by {change[axle]:.3g} N "
        f"after {MAX_ITERATIONS} iterations")


def simulate_reference(system: CoupledSystem, times_s: np.ndarray | None = None,
                       progress=None) -> History:
    """March the coupled system through the event with trial-and-error tyre forces.

    ``progress``, if given, is called with the number of steps done since its last call.
    ``times_s``: the time grid (s), uniform steps of ``system.dt_s`` if not given.
    """
    scheme = system.scheme
    t = time_axis(system.event.duration_s, system.dt_s) if times_s is None else times_s
    (y, yv, ya), (u, uv, ua), forces = initial_state(system)
    rows = {"y": [y], "u": [u], "F": [forces], "it": [0], "a": [ya]}
    dts = step_lengths(t)
    for n in range(1, len(t)):
        dt = dts[n - 1]
        step = system.with_step(dt)
        h = step.h_s
        predictors = (*scheme.predict(y, yv, ya, h), *scheme.predict(u, uv, ua, h))
        ya_t, ua_t, forces, iterations = trial_and_error(
            step, predictors, forces, system.axles_at(t[n - 1] + h), t[n])
        y, yv, ya = scheme.advance(y, yv, ya, ya_t, dt)
        u, uv, ua = scheme.advance(u, uv, ua, ua_t, dt)
        rows["y"].append(y)
        rows["u"].append(u)
        rows["F"].append(system.contact_forces(y, yv, u, uv, system.axles_at(t[n]), ya))
        rows["it"].append(iterations)
        rows["a"].append(ya)
        if progress is not None and n % PROGRESS_STEPS == 0:
            progress(PROGRESS_STEPS)
    if progress is not None:
        progress((len(t) - 1) % PROGRESS_STEPS)
    return History(t, np.array(rows["y"]), np.array(rows["u"]).reshape(len(t), system.n_dofs),
                   np.array(rows["F"]), np.array(rows["it"]),
                   acceleration_m_s2=np.array(rows["a"]))
