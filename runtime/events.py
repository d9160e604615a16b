"""Events: which vehicles cross, how they move, and where every axle is at every instant.

Vehicles travel left to right. ``x0_m`` is the initial position of a vehicle's front axle
(negative: still on the approach); speed and an optional constant acceleration set
x_front(t) = x0 + v t + a t²/2 (DESIGN §7). Each vehicle starts in static equilibrium on a rigid
road. The event ends when the last axle of the last vehicle leaves the bridge, plus an optional
free-vibration time. Vehicles in adjacent lanes may overtake: their loads superpose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..modelgen.errors import InputError, require_number
from .road import Smooth
from .vehicles import VehicleModel


@dataclass(frozen=True)
class Crossing:
    """One vehicle of an event and its motion (m, m/s, m/s²)."""

    vehicle: VehicleModel
    speed_m_s: float
    x0_m: float = 0.0
    acceleration_m_s2: float = 0.0

    def front_position_m(self, t_s):
        return self.x0_m + self.speed_m_s * t_s + 0.5 * self.acceleration_m_s2 * t_s ** 2

    def speed_at_m_s(self, t_s):
        return self.speed_m_s + self.acceleration_m_s2 * t_s

    def time_to_reach_m(self, x_m: float) -> float:
        """When the front axle reaches x (s); inf if it never does.

        The root of d = v t + a t²/2 as 2d/(v + √(v² + 2ad)): (−v + √(v² + 2ad))/a loses
        every digit for small a (it cancels to 0 once 2ad is below v²'s rounding).
        """
        a, v, d = self.acceleration_m_s2, self.speed_m_s, x_m - self.x0_m
        if d <= 0:
            return 0.0
        disc = v * v + 2 * a * d
        if disc < 0:
            return math.inf
        return 2 * d / (v + math.sqrt(disc))


@dataclass(frozen=True)
class Event:
    """Vehicles crossing one bridge of span ``span_m`` over a road profile."""

    crossings: tuple[Crossing, ...]
    span_m: float
    road: object = Smooth()
    free_vibration_s: float = 0.0

    def __post_init__(self):
        if not self.crossings:
            raise InputError("vehicles", [], "at least one [[vehicles]] table")
        require_number("solver.free_vibration", self.free_vibration_s, low=0)
        for i, c in enumerate(self.crossings, start=1):
            require_number(f"vehicles[{i}].speed", c.speed_m_s, low=0, low_open=True)
            require_number(f"vehicles[{i}].x0", c.x0_m, high=self.span_m, high_open=True)
            require_number(f"vehicles[{i}].acceleration", c.acceleration_m_s2)
            if not math.isfinite(self.exit_time_of(c)):
                reach = c.x0_m + c.speed_m_s ** 2 / (2 * -c.acceleration_m_s2)
                raise InputError(f"vehicles[{i}].acceleration", c.acceleration_m_s2,
                                 f"a deceleration that lets the vehicle cross the bridge (it stops"
                                 f" at x = {reach:.2f} m, the rear axle must pass "
                                 f"{self.span_m + c.vehicle.length_m:.2f} m)")

    def exit_time_of(self, crossing: Crossing) -> float:
        """When the rear axle of one vehicle leaves the bridge (s)."""
        return crossing.time_to_reach_m(self.span_m + crossing.vehicle.length_m)

    @property
    def duration_s(self) -> float:
        return max(self.exit_time_of(c) for c in self.crossings) + self.free_vibration_s

    @property
    def max_speed_m_s(self) -> float:
        """The highest speed any vehicle reaches before the event ends (m/s)."""
        t = self.duration_s
        return max(max(c.speed_m_s, c.speed_at_m_s(t)) for c in self.crossings)

    # -- all axles of all vehicles, stacked front to rear, vehicle by vehicle -----------------

    @property
    def axle_vehicle(self) -> np.ndarray:
        """Index of the vehicle each stacked axle belongs to."""
        return np.concatenate([np.full(len(c.vehicle.axles), i)
                               for i, c in enumerate(self.crossings)])

    @property
    def axle_offsets_m(self) -> np.ndarray:
        return np.concatenate([c.vehicle.axle_offsets_m for c in self.crossings])

    def axle_positions_m(self, t_s) -> np.ndarray:
        """Position of every axle at time(s) t: shape (..., n_axles)."""
        t = np.asarray(t_s, float)[..., None]
        fronts = np.stack([c.front_position_m(t[..., 0]) for c in self.crossings], axis=-1)
        return fronts[..., self.axle_vehicle] - self.axle_offsets_m

    def axle_speeds_m_s(self, t_s) -> np.ndarray:
        t = np.asarray(t_s, float)
        speeds = np.stack([np.broadcast_to(c.speed_at_m_s(t), t.shape)
                           for c in self.crossings], axis=-1)
        return speeds[..., self.axle_vehicle]

    def axle_accelerations_m_s2(self, t_s) -> np.ndarray:
        """d²x/dt² of every axle at time(s) t: shape (..., n_axles)."""
        t = np.asarray(t_s, float)
        accelerations = np.stack([np.full(t.shape, c.acceleration_m_s2)
                                  for c in self.crossings], axis=-1)
        return accelerations[..., self.axle_vehicle]
