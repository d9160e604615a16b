"""Events: which vehicles cross, how they move, and where every axle is at every instant.

A vehicle travels right (``direction = "right"``, the default: towards larger x, entering at
x = 0) or left (entering at x = L). Its motion is written along its own travel: s, the distance
from its entry support, with x = s travelling right and x = L − s travelling left
(``travel_to_x_m``, the one map between the two). ``x0_m`` is the front axle's s at t = 0
(negative: still on the approach); speed and an optional constant acceleration, both along its
travel, set s_front(t) = x0 + v t + a t²/2 (DESIGN §7). Axles are listed from the vehicle's own
front, their offsets measured back along its travel. Positions handed to the solvers and the
results are x, from the left support; the axle velocity is dx/dt, signed. Each vehicle starts
in static equilibrium on a rigid road. The event ends when the last axle of the last vehicle
leaves the bridge, plus an optional free-vibration time. Vehicles in adjacent lanes may
overtake or meet: their loads superpose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..modelgen.errors import InputError, require_number
from .road import Smooth
from .vehicles import VehicleModel

DIRECTIONS = {"right": 1.0, "left": -1.0}
"""The directions of travel and their sign dx/ds."""


def travel_to_x_m(s_m, sign, span_m):
    """x (m, from the left support) of the travel coordinate s (m from a vehicle's entry support,
    along its travel): x = s travelling right (``sign`` +1), x = L − s travelling left (−1).

    The map is its own inverse (it also gives s of x). Numbers, arrays (broadcast) and CasADi
    expressions alike; travelling right it returns s exactly, travelling left L − s exactly.
    """
    return (1 - sign) / 2 * span_m + sign * s_m


@dataclass(frozen=True)
class Crossing:
    """One vehicle of an event and its motion along its own travel (m, m/s, m/s²): ``x0_m`` the
    front axle's travel coordinate s at t = 0, speed and acceleration along its travel."""

    vehicle: VehicleModel
    speed_m_s: float
    x0_m: float = 0.0
    acceleration_m_s2: float = 0.0
    direction: str = "right"  # "right": towards larger x, from x = 0; "left": from x = L

    @property
    def sign(self) -> float:
        """dx/ds: +1 travelling right, −1 travelling left."""
        return DIRECTIONS[self.direction]

    def front_travel_m(self, t_s):
        """The front axle's travel coordinate s(t) = x0 + v t + a t²/2 (m)."""
        return self.x0_m + self.speed_m_s * t_s + 0.5 * self.acceleration_m_s2 * t_s ** 2

    def speed_at_m_s(self, t_s):
        """ds/dt: the speed along its travel (m/s)."""
        return self.speed_m_s + self.acceleration_m_s2 * t_s

    def velocity_at_m_s(self, t_s):
        """dx/dt (m/s): the speed with the sign of the direction of travel."""
        return self.sign * self.speed_at_m_s(t_s)

    def time_to_reach_m(self, s_m: float) -> float:
        """When the front axle reaches the travel coordinate s (s); inf if it never does.

        The root of d = v t + a t²/2 as 2d/(v + √(v² + 2ad)): (−v + √(v² + 2ad))/a loses
        every digit for small a (it cancels to 0 once 2ad is below v²'s rounding).
        """
        a, v, d = self.acceleration_m_s2, self.speed_m_s, s_m - self.x0_m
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
            if not isinstance(c.direction, str) or c.direction not in DIRECTIONS:
                raise InputError(f"vehicles[{i}].direction", c.direction,
                                 "'right' (towards larger x, the default) or 'left'")
            try:
                require_number(f"vehicles[{i}].x0", c.x0_m, high=self.span_m, high_open=True)
            except InputError as error:
                entry = travel_to_x_m(0.0, c.sign, self.span_m)
                raise InputError(error.field, error.value, f"{error.valid}: the front axle's "
                                 f"position in m, measured from the entry support of a vehicle "
                                 f"travelling {c.direction} (x = {entry:g} m) along its travel"
                                 ) from error
            require_number(f"vehicles[{i}].acceleration", c.acceleration_m_s2)
            if not math.isfinite(self.exit_time_of(c)):
                reach = c.x0_m + c.speed_m_s ** 2 / (2 * -c.acceleration_m_s2)
                stop, leave = (travel_to_x_m(s, c.sign, self.span_m)
                               for s in (reach, self.span_m + c.vehicle.length_m))
                raise InputError(f"vehicles[{i}].acceleration", c.acceleration_m_s2,
                                 f"a deceleration that lets the vehicle cross the bridge (it stops"
                                 f" at x = {stop:.2f} m, the rear axle must pass "
                                 f"{leave:.2f} m)")

    def exit_time_of(self, crossing: Crossing) -> float:
        """When the rear axle of one vehicle leaves the bridge (s)."""
        return crossing.time_to_reach_m(self.span_m + crossing.vehicle.length_m)

    @property
    def duration_s(self) -> float:
        return max(self.exit_time_of(c) for c in self.crossings) + self.free_vibration_s

    @property
    def max_speed_m_s(self) -> float:
        """The highest speed any vehicle reaches before the event ends (m/s, unsigned)."""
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
        """Each axle's distance behind its vehicle's front axle, along its travel (m)."""
        return np.concatenate([c.vehicle.axle_offsets_m for c in self.crossings])

    @property
    def axle_signs(self) -> np.ndarray:
        """dx/ds of each axle's vehicle: +1 travelling right, −1 travelling left."""
        return np.array([c.sign for c in self.crossings])[self.axle_vehicle]

    def axle_positions_m(self, t_s) -> np.ndarray:
        """x of every axle (m, from the left support) at time(s) t: shape (..., n_axles)."""
        t = np.asarray(t_s, float)[..., None]
        fronts = np.stack([c.front_travel_m(t[..., 0]) for c in self.crossings], axis=-1)
        return travel_to_x_m(fronts[..., self.axle_vehicle] - self.axle_offsets_m,
                             self.axle_signs, self.span_m)

    def axle_velocities_m_s(self, t_s) -> np.ndarray:
        """dx/dt of every axle (m/s, negative travelling left): shape (..., n_axles)."""
        t = np.asarray(t_s, float)
        velocities = np.stack([np.broadcast_to(c.velocity_at_m_s(t), t.shape)
                               for c in self.crossings], axis=-1)
        return velocities[..., self.axle_vehicle]

    def axle_accelerations_m_s2(self, t_s) -> np.ndarray:
        """d²x/dt² of every axle (m/s², signed as the velocity): shape (..., n_axles)."""
        t = np.asarray(t_s, float)
        accelerations = np.stack([np.full(t.shape, c.sign * c.acceleration_m_s2)
                                  for c in self.crossings], axis=-1)
        return accelerations[..., self.axle_vehicle]
