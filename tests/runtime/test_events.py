"""Vehicle motion: where and when the axles are."""

import pytest
from vbigen.runtime.events import Crossing
from vbigen.runtime.vehicles import load_vehicle


@pytest.mark.parametrize("acceleration", [0.0, 2.0, -2.0, 1e-9, -1e-9, 1e-300])
def test_arrival_time_solves_the_motion(acceleration):
    """The front axle is at x at the time ``time_to_reach_m`` gives, to rounding, also for an
    acceleration too small to change the answer (the textbook root once cancelled to t = 0
    there, and a case's steps per crossing gave Δt = 0)."""
    crossing = Crossing(load_vehicle("sprung-mass"), 10.0, -5.0, acceleration)
    t = crossing.time_to_reach_m(15.0)
    assert crossing.front_travel_m(t) == pytest.approx(15.0, rel=1e-14)
