"""The coupled vehicle–bridge system of one event: blocks, contact law, static counterpart.

Beam (eq 12, nodal FD form) and vehicles (eqs 13–14) are written at t_{n+θ}:

    μ ÿ + C_b ẏ + K_b y = −Σ_i F_i φ(x_i)/Δx
    M ü + C_s u̇ + K_s u = Wᵀ (F − P0)

with the tyre force of each axle (eqs 15, 34; DESIGN §5), upward-positive displacements,

    Δ_i = r(x_i) + y_b(x_i) − (W u)_i,   Δ̇_i = v_i r'(x_i) + ẏ_b(x_i) + v_i y_b'(x_i) − (W u̇)_i
    F_i = max(0, P0_i + kt_i Δ_i + ct_i Δ̇_i)      (no uplift; without the max when allowed)

The deflection under a wheel uses the same interpolation weights φ as the load, so the coupling
is symmetric. v_i = dx_i/dt is the axle's velocity along x, signed (negative for a vehicle
travelling left): the rate at which its contact point moves. Rigid-contact axles without
inertia (kt = ct = 0) are moving forces, F_i = P0_i.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np
import scipy.linalg

from ..modelgen.errors import InputError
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


@dataclass(frozen=True)
class CoupledSystem:
    """Everything a solver needs for one event on one beam with one scheme and Δt."""

    beam: Beam
    event: Event
    scheme: Scheme
    dt_s: float
    uplift: bool = True  # tyres may lift off: F ≥ 0 (the no-uplift rule); False: F linear

    def __post_init__(self):
        for i, c in enumerate(self.event.crossings, start=1):
            if np.any(c.vehicle.rigid_mass > 0):
                raise InputError(f"vehicles[{i}].model", c.vehicle.name,
                                 "a vehicle without rigid-contact inertia: moving masses (eqs "
                                 "4–5) are not supported by the coupled solvers yet")

    # -- vehicles, stacked -------------------------------------------------------------------

    vehicle_mass = _stacked("mass_matrix")
    vehicle_damping = _stacked("suspension_damping")
    vehicle_stiffness = _stacked("suspension_stiffness")
    wheel_map = _stacked("wheel_map")
    tyre_stiffness = _stacked("tyre_stiffness")
    tyre_damping = _stacked("tyre_damping")
    static_loads = _stacked("static_axle_loads_n")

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
        mass = self.beam.mass_per_length_kg_m * np.eye(self.beam.elements - 1)
        return scipy.linalg.cho_factor(self._effective(mass, self.beam_damping,
                                                       self.beam_stiffness))

    @cached_property
    def vehicle_factor(self):
        if not self.n_dofs:
            return None
        return scipy.linalg.cho_factor(self._effective(self.vehicle_mass, self.vehicle_damping,
                                                       self.vehicle_stiffness))

    # -- kinematics and contact law ----------------------------------------------------------

    def axles_at(self, t_s: float) -> AxleKinematics:
        x = self.event.axle_positions_m(t_s)
        road = self.event.road
        return AxleKinematics(x, self.event.axle_velocities_m_s(t_s),
                              self.beam.point_weights(x), road.elevation_m(x), road.slope(x),
                              self.beam.point_slope_weights(x))

    @staticmethod
    def sample(y, weights) -> np.ndarray:
        """Values of a nodal field under the axles with interpolation ``weights``."""
        i, wl, wr = weights
        return wl * y[i] + wr * y[i + 1]

    def contact_forces(self, y, ydot, u, udot, k: AxleKinematics) -> np.ndarray:
        """Tyre forces F_i (N, pressing on the deck) from the two sides' states (eq 15)."""
        compression = k.road_m + self.sample(y, k.weights) - self.wheel_map @ u
        rate = (k.v_m_s * (k.road_slope + self.sample(y, k.slope_weights))
                + self.sample(ydot, k.weights) - self.wheel_map @ udot)
        force = self.static_loads + self.tyre_stiffness * compression + self.tyre_damping * rate
        return np.maximum(force, 0.0) if self.uplift else force

    def beam_load(self, forces, weights) -> np.ndarray:
        """Nodal load intensities (N/m, upward positive) of the axle forces."""
        i, wl, wr = weights
        load = np.zeros(self.beam.elements - 1)
        np.add.at(load, i, -forces * wl / self.beam.dx_m)
        np.add.at(load, i + 1, -forces * wr / self.beam.dx_m)
        return load

    # -- static counterpart (DESIGN §1) ------------------------------------------------------

    @cached_property
    def static_moment_influence(self) -> np.ndarray:
        """Sagging moment at every interior node per unit nodal load: D2·K_b⁻¹ (m)."""
        return self.beam.moment_matrix() @ scipy.linalg.cho_solve(
            scipy.linalg.cho_factor(self.beam_stiffness), np.eye(self.beam.elements - 1))
