"""The coupled vehicle–bridge system of one event: blocks, contact law, static counterpart.

Beam (eq 12, nodal FD form) and vehicles (eqs 13–14) are written at t_{n+θ}:

    μ ÿ + C_b ẏ + K_b y = −Σ_i F_i φ(x_i)/Δx
    M ü + C_s u̇ + K_s u = Wᵀ (F − P0)

with the force of each axle on the deck (eqs 15, 34; DESIGN §5), upward-positive displacements,

    F_i = P0_i + kt_i Δ_i + ct_i Δ̇_i + m_i a_i
    Δ_i = r(x_i) + y_b(x_i) − (W u)_i,   Δ̇_i = v_i r'(x_i) + ẏ_b(x_i) + v_i y_b'(x_i) − (W u̇)_i

v_i = dx_i/dt. A tyre (kt, ct) may lift off: F_i = max(0, ·) when ``uplift`` (the no-uplift
rule); without it F is linear. A rigid-contact axle follows the deck: without inertia it is a
moving force, F_i = P0_i (eq 3); with its mass m_i it adds the deck's acceleration at the load,

    a_i = ÿ_b(x_i)                                                  (eq 4, ``vertical``)
    a_i = ÿ_b + 2 v ẏ_b' + v² y_b'' + v̇ y_b'   at x_i                  (eq 5, ``convective``)

(the last term is the acceleration of the mass's own travel, zero at constant speed), and
never leaves the deck (its contact is bilateral; an F_i ≤ 0 is reported as a contact loss).
The deflection under a wheel uses the same interpolation weights φ as the load, so the coupling
is symmetric; y_b' is the element's slope and y_b'' the moment stencil's curvature D2 y/Δx²,
interpolated like y. v_i = dx_i/dt is the axle's velocity along x, signed (negative for a
vehicle travelling left): the rate at which its contact point moves.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np

from .bridge import Beam
from .events import Event
from .integrators import Scheme


def block_diagonal(blocks: list[np.ndarray]) -> np.ndarray:
    """Stack per-vehicle matrices into one block-diagonal matrix (empty blocks allowed)."""
    shapes = [b.shape for b in blocks]
    out = np.zeros((sum(s[0] for s in shapes), sum(s[1] for s in shapes)))
    r = c = 0
    for block, (n, m) in zip(blocks, shapes, strict=True):
        out[r:r + n, c:c + m] = block
        r, c = r + n, c + m
    return out


def _stacked(attribute: str) -> cached_property:
    """A cached attribute: one vehicle attribute of every crossing, stacked in event order
    (block-diagonal for matrices, concatenated for per-axle vectors)."""
    def stack(system):
        parts = [getattr(c.vehicle, attribute) for c in system.event.crossings]
        return block_diagonal(parts) if parts[0].ndim == 2 else np.concatenate(parts)

    return cached_property(stack)


class AxleKinematics(NamedTuple):
    """Where the axles are at one instant and what the deck and road are like there."""

    x_m: np.ndarray            # positions x, from the left support
    v_m_s: np.ndarray          # velocities dx/dt, signed (negative travelling left)
    weights: tuple             # (i, w_i, w_{i+1}): deflection under the wheel, load transfer
    road_m: np.ndarray         # r(x)
    road_slope: np.ndarray     # r'(x)
    slope_weights: tuple       # (i, w_i', w_{i+1}') in 1/m: deck slope y_b'(x)
    a_m_s2: np.ndarray         # accelerations d²x/dt² of the axles' travel


@dataclass(frozen=True)
class CoupledSystem:
    """Everything a solver needs for one event on one beam with one scheme and Δt."""

    beam: Beam
    event: Event
    scheme: Scheme
    dt_s: float
    uplift: bool = True  # tyres may lift off: F ≥ 0 (the no-uplift rule); False: F linear

    # -- vehicles, stacked -------------------------------------------------------------------

    vehicle_mass = _stacked("mass_matrix")
    vehicle_damping = _stacked("suspension_damping")
    vehicle_stiffness = _stacked("suspension_stiffness")
    wheel_map = _stacked("wheel_map")
    tyre_stiffness = _stacked("tyre_stiffness")
    tyre_damping = _stacked("tyre_damping")
    static_loads = _stacked("static_axle_loads_n")
    rigid_mass = _stacked("rigid_mass")
    convective = _stacked("convective")

    @cached_property
    def inertial(self) -> np.ndarray:
        """True for the axles that carry a moving mass (eqs 4–5): their contact is bilateral."""
        return self.rigid_mass > 0

    @property
    def n_dofs(self) -> int:
        return self.vehicle_mass.shape[0]

    @property
    def n_axles(self) -> int:
        return self.static_loads.shape[0]

    @cached_property
    def highest_frequency_rad_s(self) -> float:
        """ω_max of beam and vehicles, for the stability check of explicit schemes."""
        vehicles = [2 * np.pi * c.vehicle.natural_frequencies_hz.max(initial=0.0)
                    for c in self.event.crossings]
        return max(float(self.beam.frequencies_rad_s.max()), *vehicles)

    # -- effective matrices of one step: (M + γh C + βh² K), h = θΔt ------------------------

    @property
    def h_s(self) -> float:
        return self.scheme.theta * self.dt_s

    def with_step(self, dt_s: float) -> CoupledSystem:
        """This system with a step of ``dt_s`` (cached: an adaptive grid has a few steps)."""
        if dt_s == self.dt_s:
            return self
        if dt_s not in self._steps:
            self._steps[dt_s] = dataclasses.replace(self, dt_s=dt_s)
        return self._steps[dt_s]

    @cached_property
    def _steps(self) -> dict:
        return {}

    def _effective(self, mass, damping, stiffness) -> np.ndarray:
        h, s = self.h_s, self.scheme
        return mass + s.gamma * h * damping + s.beta * h * h * stiffness

    @cached_property
    def beam_damping(self) -> np.ndarray:
        return self.beam.damping_matrix()

    @cached_property
    def beam_stiffness(self) -> np.ndarray:
        return self.beam.stiffness_matrix()

    @cached_property
    def beam_factor(self):
        import scipy.linalg  # here: the batched runtime does not factorise the coupled system

        mass = np.diag(self.beam.mass_vector_kg_m)
        return scipy.linalg.cho_factor(self._effective(mass, self.beam_damping,
                                                       self.beam_stiffness))

    @cached_property
    def vehicle_factor(self):
        if not self.n_dofs:
            return None
        import scipy.linalg  # here: the batched runtime does not factorise the coupled system

        return scipy.linalg.cho_factor(self._effective(self.vehicle_mass, self.vehicle_damping,
                                                       self.vehicle_stiffness))

    # -- kinematics and contact law ----------------------------------------------------------

    def axles_at(self, t_s: float) -> AxleKinematics:
        x = self.event.axle_positions_m(t_s)
        road = self.event.road
        return AxleKinematics(x, self.event.axle_velocities_m_s(t_s),
                              self.beam.point_weights(x), road.elevation_m(x), road.slope(x),
                              self.beam.point_slope_weights(x),
                              self.event.axle_accelerations_m_s2(t_s))

    @staticmethod
    def sample(y, weights) -> np.ndarray:
        """Values of a nodal field under the axles with interpolation ``weights``."""
        i, wl, wr = weights
        return wl * y[i] + wr * y[i + 1]

    def contact_forces(self, y, ydot, u, udot, k: AxleKinematics, yddot=None) -> np.ndarray:
        """Axle forces F_i (N, pressing on the deck) from the two sides' states (eq 15, and
        eqs 4–5 with the deck's accelerations ``yddot`` where moving masses ride)."""
        compression = k.road_m + self.sample(y, k.weights) - self.wheel_map @ u
        rate = (k.v_m_s * (k.road_slope + self.sample(y, k.slope_weights))
                + self.sample(ydot, k.weights) - self.wheel_map @ udot)
        force = self.static_loads + self.tyre_stiffness * compression + self.tyre_damping * rate
        if self.inertial.any():
            force = force + self.rigid_mass * self.load_acceleration(y, ydot, yddot, k)
        return np.where(self.inertial | (not self.uplift), force, np.maximum(force, 0.0))

    # -- moving masses (eqs 4–5) -------------------------------------------------------------

    @cached_property
    def curvature_matrix(self) -> np.ndarray:
        """y'' = D2 y/Δx² at the unknown nodes (1/m per m of deflection): the moment
        stencil's, so that EI y'' is the reported moment."""
        return self.beam.curvature_matrix()

    def load_acceleration(self, y, ydot, yddot, k: AxleKinematics) -> np.ndarray:
        """The vertical acceleration a_i (m/s², upward) each axle's mass follows (module
        docstring): ÿ_b at the load, plus 2vẏ_b' + v²y_b'' + v̇y_b' where convective."""
        accel = self.sample(yddot, k.weights)
        travel = (2 * k.v_m_s * self.sample(ydot, k.slope_weights)
                  + k.v_m_s ** 2 * self.sample(self.curvature_matrix @ y, k.weights)
                  + k.a_m_s2 * self.sample(y, k.slope_weights))
        return accel + np.where(self.convective, travel, 0.0)

    def columns(self, weights) -> np.ndarray:
        """Interpolation weights as dense columns, (N−1, A): Φ with Φ[:, i]·y = sample(y)."""
        i, wl, wr = weights
        out = np.zeros((self.beam.n_unknowns, len(wl)))
        axles = np.arange(len(wl))
        np.add.at(out, (i, axles), wl)
        np.add.at(out, (i + 1, axles), wr)
        return out

    def acceleration_weights(self, k: AxleKinematics) -> np.ndarray:
        """G (N−1, A) with a = Gᵀÿ + a0 at t_{n+θ}, where y = ỹ + βh² ÿ and ẏ = ỹ' + γh ÿ
        (eqs 20–21): ``load_acceleration`` is affine in the step's ÿ, a0 its value at ÿ = 0."""
        s, h = self.scheme, self.h_s
        phi, slope = self.columns(k.weights), self.columns(k.slope_weights)
        travel = (2 * k.v_m_s * s.gamma * h * slope
                  + s.beta * h * h * (k.v_m_s ** 2 * (self.curvature_matrix.T @ phi)
                                      + k.a_m_s2 * slope))
        return phi + np.where(self.convective, travel, 0.0)

    def beam_load(self, forces, weights) -> np.ndarray:
        """Nodal load intensities (N/m, upward positive) of the axle forces."""
        i, wl, wr = weights
        load = np.zeros(self.beam.n_unknowns)
        np.add.at(load, i, -forces * wl / self.beam.dx_m)
        np.add.at(load, i + 1, -forces * wr / self.beam.dx_m)
        return load
