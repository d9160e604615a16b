"""Road profiles: elevations, slopes, validation and the case file's [road] table."""

import numpy as np
import pytest
from vbigen.modelgen.errors import InputError
from vbigen.runtime.road import Ramp, Sine, Smooth, Step, Table, road_from_table

X = np.linspace(-10.0, 40.0, 2001)
EPS = np.finfo(float).eps
H = 1e-6


def central_slope(profile, x):
    return (profile.elevation_m(x + H) - profile.elevation_m(x - H)) / (2 * H)


def test_smooth_is_flat():
    assert np.all(Smooth().elevation_m(X) == 0) and np.all(Smooth().slope(X) == 0)
    assert Smooth().elevation_m(3.0).shape == ()


def test_sine_on_the_bridge_only():
    road = Sine(0.01, 5.0, 25.0)
    on = (X >= 0) & (X <= 25)
    np.testing.assert_allclose(road.elevation_m(X[on]), 0.01 * np.sin(2 * np.pi * X[on] / 5))
    assert np.all(road.elevation_m(X[~on]) == 0) and np.all(road.slope(X[~on]) == 0)
    assert road.elevation_m(1.25) == pytest.approx(0.01)           # a crest a quarter wave in
    rounding = 0.01 * (2 * np.pi * 25.0 / 5.0) * EPS                # A sin(2πL/λ), L/λ = 5
    np.testing.assert_allclose(road.elevation_m([0.0, 25.0]), 0.0, atol=rounding)


def test_sine_everywhere():
    road = Sine(0.02, 4.0, 25.0, extent="everywhere")
    np.testing.assert_allclose(road.elevation_m(X), 0.02 * np.sin(2 * np.pi * X / 4))


@pytest.mark.parametrize("road", [
    Sine(0.01, 5.0, 25.0), Sine(0.02, 4.0, 25.0, extent="everywhere"), Ramp(2.0, 7.0, 0.03),
    Table((0.0, 1.0, 3.0, 4.0), (0.0, 0.02, -0.01, 0.0)),
])
def test_slope_is_the_derivative_of_the_elevation(road):
    """Away from kinks, against a central difference: its error (h²/6) r''' ≈ 1e-14 is below
    the round-off ε |r|/h of the difference, bounded with |r| ≤ 0.03 m."""
    x = np.array([-3.0, 0.4, 1.7, 2.5, 3.6, 6.1, 12.3, 24.2, 30.0])
    np.testing.assert_allclose(road.slope(x), central_slope(road, x), atol=4 * EPS * 0.03 / H)


def test_ramp():
    road = Ramp(2.0, 7.0, 0.05)
    np.testing.assert_allclose(road.elevation_m([0.0, 2.0, 4.5, 7.0, 9.0]),
                               [0, 0, 0.025, 0.05, 0.05])
    np.testing.assert_allclose(road.slope([1.9, 2.0, 6.9, 7.0]), [0, 0.01, 0.01, 0])


def test_step_jumps_with_zero_slope():
    road = Step(3.0, -0.02)
    np.testing.assert_array_equal(road.elevation_m([2.99, 3.0, 5.0]), [0, -0.02, -0.02])
    assert np.all(road.slope(X) == 0)


def test_table_interpolates_and_holds_its_ends():
    road = Table([0.0, 2.0, 3.0], [0.01, 0.03, 0.0])
    np.testing.assert_allclose(road.elevation_m([-5.0, 0.0, 1.0, 2.5, 3.0, 8.0]),
                               [0.01, 0.01, 0.02, 0.015, 0.0, 0.0])
    np.testing.assert_allclose(road.slope([-1.0, 0.0, 1.0, 2.0, 2.5, 3.0, 4.0]),
                               [0, 0.01, 0.01, -0.03, -0.03, -0.03, 0])
    assert road.x_m == (0.0, 2.0, 3.0) and hash(road) == hash(Table((0, 2, 3), (0.01, 0.03, 0)))


@pytest.mark.parametrize("build, field", [
    (lambda: Sine(-0.01, 5.0, 25.0), "amplitude_m"),
    (lambda: Sine(0.01, 0.0, 25.0), "wavelength_m"),
    (lambda: Sine(0.01, 5.0, float("inf")), "span_m"),
    (lambda: Sine(0.01, 5.0, 25.0, extent="approach"), "extent"),
    (lambda: Ramp(2.0, 2.0, 0.01), "end_m"),
    (lambda: Ramp("a", 2.0, 0.01), "start_m"),
    (lambda: Step(1.0, None), "height_m"),
    (lambda: Table([0.0, 1.0, 1.0], [0, 0, 0]), "x_m"),
    (lambda: Table([0.0], [0.0]), "x_m"),
    (lambda: Table([0.0, 1.0], [0.0]), "r_m"),
    (lambda: Table([0.0, 1.0], [0.0, float("nan")]), "r_m"),
    (lambda: Table([0.0, "b"], [0.0, 1.0]), "x_m"),
])
def test_invalid_profiles_are_refused_naming_the_field(build, field):
    with pytest.raises(InputError) as refusal:
        build()
    assert refusal.value.field == field
    assert str(refusal.value).startswith(f"{field} = ")


def test_road_table_builds_each_profile():
    assert road_from_table({"profile": "smooth"}, 25.0) == Smooth()
    assert road_from_table({"profile": "sine"}, 25.0) == Sine(0.01, 5.0, 25.0, "bridge")
    assert road_from_table({"profile": "sine", "amplitude": 0.005, "extent": "everywhere"},
                           15.0) == Sine(0.005, 5.0, 15.0, "everywhere")
    assert road_from_table({"profile": "ramp", "start": -5, "end": 0, "height": 0.02}, 25.0) \
        == Ramp(-5, 0, 0.02)
    assert road_from_table({"profile": "step", "at": 10.0, "height": 0.01}, 25.0) \
        == Step(10.0, 0.01)
    assert road_from_table({"profile": "table", "x": [0, 1], "r": [0, 0.01]}, 25.0) \
        == Table((0.0, 1.0), (0.0, 0.01))


@pytest.mark.parametrize("table, field", [
    ({}, "road.profile"),
    ({"profile": "cobbles"}, "road.profile"),
    ({"profile": "smooth", "amplitude": 0.01}, "road.amplitude"),
    ({"profile": "sine", "height": 0.01}, "road.height"),
    ({"profile": "ramp", "start": 0.0, "end": 1.0}, "road.height"),
    ({"profile": "step", "height": 0.01}, "road.at"),
    ({"profile": "sine", "wavelength": -5.0}, "road.wavelength"),
    ({"profile": "ramp", "start": 1.0, "end": 0.0, "height": 0.01}, "road.end"),
    ({"profile": "table", "x": [1, 0], "r": [0, 0]}, "road.x"),
])
def test_road_table_refusals_name_the_key(table, field):
    with pytest.raises(InputError) as refusal:
        road_from_table(table, 25.0)
    assert refusal.value.field == field
    assert str(refusal.value).startswith(f"{field} = ")
