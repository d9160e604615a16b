"""Time integration: the Newmark family and Wilson-θ (eqs 19–24), and the choice of Δt.

Both schemes solve the equations of motion at t_{n+θ} = t_n + θΔt with the Newmark relations
over θΔt (eqs 20–21), then step to t_{n+1} (eqs 22–24):

    u_{n+θ} = u_n + θΔt u̇_n + (θΔt)² [(½ − β) ü_n + β ü_{n+θ}]
    u̇_{n+θ} = u̇_n + θΔt [(1 − γ) ü_n + γ ü_{n+θ}]
    ü_{n+1} = (1 − 1/θ) ü_n + ü_{n+θ}/θ,  then eqs 23–24 with Δt.

θ = 1 is plain Newmark: average acceleration (β = ¼, unconditionally stable, no numerical
dissipation), linear acceleration (β = ⅙) and central difference (β = 0, eq 18) are
conditionally stable; Wilson-θ (β = ⅙, θ = 1.42) is unconditionally stable for θ ≥ 1.37.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..modelgen.errors import InputError


@dataclass(frozen=True)
class Scheme:
    name: str
    theta: float
    beta: float
    gamma: float = 0.5

    @property
    def stability_limit(self) -> float:
        """Largest stable ω·Δt (inf when unconditionally stable)."""
        if self.theta >= 1.37 or 2 * self.beta >= self.gamma:
            return math.inf
        return 1.0 / math.sqrt(self.gamma / 2 - self.beta)

    def predict(self, u, v, a, h):
        """Displacement and velocity at t + h for ü(t + h) = 0: the explicit part of eqs 20–21."""
        return u + h * v + h * h * (0.5 - self.beta) * a, v + h * (1 - self.gamma) * a

    def correct(self, u_pred, v_pred, a_new, h):
        """Add the implicit part of eqs 20–21 (or 23–24) for the new acceleration."""
        return u_pred + self.beta * h * h * a_new, v_pred + self.gamma * h * a_new

    def advance(self, u, v, a, a_theta, dt):
        """From the state at t_n and ü at t_{n+θ} to the state at t_{n+1} (eqs 22–24)."""
        a_new = (1 - 1 / self.theta) * a + a_theta / self.theta
        u_pred, v_pred = self.predict(u, v, a, dt)
        u_new, v_new = self.correct(u_pred, v_pred, a_new, dt)
        return u_new, v_new, a_new

    def transition(self, M, C, K, h, dt):
        """The same step as matrices, for M ẍ + C ẋ + K x = f, batched (B, d, d), h and dt
        (B, 1, 1): Φ, Γ, the prediction Π and A⁻¹, A = M + γh C + βh² K.

        s = [x, ẋ, ẍ] at t_n goes to s' = Φ s + Γ f at t_{n+1}: ``predict`` over h, ẍ_θ =
        A⁻¹(f − C ẋ_p − K x_p) (eqs 19–21), then ``advance`` over Δt (eqs 22–24); Π s =
        [x_θ, ẋ_θ, ẍ_θ] under f = 0, to which f adds βh² A⁻¹ f, γh A⁻¹ f and A⁻¹ f.
        """
        B, d = M.shape[0], M.shape[1]
        inverse = np.linalg.inv(M + self.gamma * h * C + self.beta * h * h * K)
        eye = np.broadcast_to(np.eye(d), (B, d, d))
        zero = np.zeros((B, d, d))

        def explicit(step):  # predict's x + s ẋ + s²(½ − β) ẍ and ẋ + s(1 − γ) ẍ, as rows
            return (np.concatenate([eye, step * eye, step * step * (0.5 - self.beta) * eye],
                                   axis=2),
                    np.concatenate([zero, eye, step * (1 - self.gamma) * eye], axis=2))

        x_h, v_h = explicit(h)
        free = -(inverse @ K) @ x_h - (inverse @ C) @ v_h          # ẍ_θ under f = 0
        a_new = np.concatenate([zero, zero, (1 - 1 / self.theta) * eye], axis=2) \
            + free / self.theta
        x_dt, v_dt = explicit(dt)
        Phi = np.concatenate([x_dt + self.beta * dt * dt * a_new,
                              v_dt + self.gamma * dt * a_new, a_new], axis=1)
        Gamma = np.concatenate([self.beta * dt * dt * inverse, self.gamma * dt * inverse,
                                inverse], axis=1) / self.theta
        predict = np.concatenate([x_h + self.beta * h * h * free,
                                  v_h + self.gamma * h * free, free], axis=1)
        return Phi, Gamma, predict, inverse


SCHEMES = {
    "newmark": Scheme("newmark", 1.0, 0.25),
    "wilson": Scheme("wilson", 1.42, 1 / 6),
    "linear-acceleration": Scheme("linear-acceleration", 1.0, 1 / 6),
    "central-difference": Scheme("central-difference", 1.0, 0.0),
}

#: Travel per step that converges the DAF to about 0.1 % (DESIGN §6).
AUTO_TRAVEL_PER_STEP_M = 0.0075
#: Steps per period of the highest vehicle frequency the automatic rule resolves.
AUTO_STEPS_PER_PERIOD = 20


def scheme_named(name: str) -> Scheme:
    if name not in SCHEMES:
        raise InputError("solver.scheme", name, f"one of {sorted(SCHEMES)}")
    return SCHEMES[name]


def choose_time_step(*, dt_s, steps_per_crossing, crossing_times_s, max_speed_m_s,
                     highest_vehicle_hz, element_m,
                     travel_per_step_m=AUTO_TRAVEL_PER_STEP_M) -> tuple[float, str]:
    """Δt (s) and the rule that set it: a fixed Δt, steps per crossing, or automatic.

    The automatic rule keeps the fastest vehicle within ``travel_per_step_m`` (7.5 mm unless
    the case says otherwise) per step and resolves the highest vehicle frequency with 20 steps
    a period. Any Δt is refused if the fastest axle would skip an element in one step or the
    vehicle's highest mode gets fewer than 4 steps.
    """
    if dt_s is not None and steps_per_crossing is not None:
        raise InputError("solver.dt", dt_s, "absent when solver.steps_per_crossing is given")
    if dt_s is not None:
        if isinstance(dt_s, bool) or not isinstance(dt_s, (int, float)) or not dt_s > 0:
            raise InputError("solver.dt", dt_s, "a time step > 0 s")
        dt, rule, field = float(dt_s), "fixed", "solver.dt"
    elif steps_per_crossing is not None:
        if not isinstance(steps_per_crossing, int) or steps_per_crossing < 10:
            raise InputError("solver.steps_per_crossing", steps_per_crossing,
                             "an integer ≥ 10")
        dt = min(crossing_times_s) / steps_per_crossing
        rule, field = f"{steps_per_crossing} steps per crossing", "solver.steps_per_crossing"
    else:
        by_travel = travel_per_step_m / max_speed_m_s
        by_period = (1 / (AUTO_STEPS_PER_PERIOD * highest_vehicle_hz)
                     if highest_vehicle_hz > 0 else math.inf)
        dt = min(by_travel, by_period)
        rule = (f"auto: {travel_per_step_m * 1e3:.3g} mm travel per step"
                if by_travel <= by_period else
                f"auto: {AUTO_STEPS_PER_PERIOD} steps per {highest_vehicle_hz:.2f} Hz period")
        field = "solver.dt"
    by_element = element_m / max_speed_m_s
    by_mode = 1 / (4 * highest_vehicle_hz) if highest_vehicle_hz > 0 else math.inf
    if dt > min(by_element, by_mode):
        reason = (f"the fastest axle may cross at most one {element_m:.3g} m element per step"
                  if by_element <= by_mode else
                  f"the {highest_vehicle_hz:.2f} Hz vehicle mode needs 4 steps a period")
        raise InputError(field, dt_s if dt_s is not None else steps_per_crossing,
                         f"a step Δt ≤ {min(by_element, by_mode):.3g} s that resolves the model "
                         f"({reason}); this gives Δt = {dt:.3g} s")
    return dt, rule


def check_stable(scheme: Scheme, dt_s: float, highest_rad_s: float) -> None:
    """Refuse a conditionally stable scheme at a Δt above its limit."""
    if highest_rad_s * dt_s > scheme.stability_limit:
        raise InputError("solver.dt", dt_s,
                         f"Δt ≤ {scheme.stability_limit / highest_rad_s:.3g} s for the "
                         f"{scheme.name} scheme, stable only for ω·Δt ≤ "
                         f"{scheme.stability_limit:.3g} with ω_max = {highest_rad_s:.4g} rad/s "
                         f"(or use scheme 'newmark' or 'wilson')")


def time_axis(duration_s: float, dt_s: float) -> np.ndarray:
    """t_0 = 0 … t_n ≥ duration with a constant step (s)."""
    return np.arange(uniform_steps(duration_s, dt_s) + 1) * dt_s


def uniform_steps(duration_s: float, dt_s: float) -> int:
    """Steps of ``time_axis``: counted before anything is allocated."""
    return max(1, math.ceil(duration_s / dt_s - 1e-9))


def adaptive_pieces(windows: list[tuple[float, float, float]], duration_s: float,
                    free_step_s: float) -> list[tuple[float, float, int]]:
    """The pieces (start, end, steps) of ``adaptive_time_axis``, in order (s).

    ``windows`` holds (start, end, Δt) per vehicle: from just before it can be excited (it
    reaches the bridge, or an unevenness of the approach) until its last axle leaves the bridge,
    after which it no longer acts on the deck. Between window edges the step is the smallest Δt
    of the windows open there, or ``free_step_s`` when none is, shortened so that whole steps
    end on the edge (DESIGN §6: the step may grow once the fast vehicle has left).
    """
    edges = sorted({0.0, duration_s, *(min(max(edge, 0.0), duration_s)
                                       for start, end, _ in windows for edge in (start, end))})
    pieces = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        middle = 0.5 * (a + b)
        dt = min((step for start, end, step in windows if start <= middle <= end),
                 default=free_step_s)
        pieces.append((a, b, max(1, math.ceil((b - a) / dt - 1e-9))))
    return pieces


def adaptive_time_axis(pieces: list[tuple[float, float, int]]) -> np.ndarray:
    """t_0 = 0 … t_n = duration from ``adaptive_pieces``: a step that resolves the vehicles on
    the bridge (s)."""
    return np.concatenate([np.zeros(1)] + [a + (b - a) * np.arange(1, steps + 1) / steps
                                           for a, b, steps in pieces])


def step_lengths(times_s: np.ndarray) -> np.ndarray:
    """Δt of each step of a grid (s), equal within a run of equal steps.

    Differences of t = nΔt differ from Δt by rounding; each run of steps that agree to 1e-9
    takes the length of its first step, so that a solver prepares each step length once.
    """
    d = np.diff(np.asarray(times_s, float))
    new_run = np.r_[True, np.abs(d[1:] - d[:-1]) > 1e-9 * d[1:]]
    first = np.maximum.accumulate(np.where(new_run, np.arange(d.size), 0))
    return d[first]
