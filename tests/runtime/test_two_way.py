"""Two-way traffic: vehicles travelling left, alone, meeting others and in sweeps (DESIGN §7.1,
§10.4).

The hinged prismatic beam on a uniform mesh is symmetric about mid-span, so a vehicle travelling
left over a road symmetric about mid-span is the mirror image x ↦ L − x of the same vehicle
travelling right. Bit for bit is not expected: its axles are at x = L − s, rounded, where the
right-going one's are at s exactly (MIRROR).
"""

import math

import numpy as np
import pytest
from vbigen.modelgen.errors import InputError
from vbigen.runtime.batched import simulate_batch
from vbigen.runtime.case import adaptive_plan, case_from_dict, step_rule
from vbigen.runtime.critical.objective import SmoothObjective
from vbigen.runtime.critical.variation import Varied
from vbigen.runtime.events import travel_to_x_m
from vbigen.runtime.simulate import as_case, simulate, structure_key
from vbigen.runtime.sweeps.chunking import chunks
from vbigen.runtime.sweeps.engine import validate
from vbigen.runtime.sweeps.sweepfile import parse_sweep

MIRROR = 1e-9
"""Relative tolerance between mirror images. L − s rounds by at most ulp(L)/2 (1e-15 m on these
spans), which moves the interpolation weights by about 1e-15/Δx ≈ 1e-14 of a load: at most
~1e-11 of a moment after the ≤ 2000 steps of a stable scheme, which does not amplify it. The
solvers' force iterations stop when a round changes no force by more than 1e-10 of the largest
static load (FORCE_TOLERANCE, FIXED_POINT_RTOL); two mirrored runs whose iterations stop one
round apart differ by at most that, a few times 1e-10 at the contraction ratios of these
vehicles. 1e-9 bounds both; a position off by one element or a velocity of the wrong sign
moves the results by percent."""

SYMMETRIC_SINE = {"profile": "sine", "amplitude": 0.005, "wavelength": 6.0, "extent": "bridge"}
"""r = A sin(2πx/λ) on the deck with L = 2.5 λ: r(L − x) = A sin(5π − 2πx/λ) = r(x)."""
ROADS = {"smooth": {"profile": "smooth"}, "symmetric sine": SYMMETRIC_SINE}
TRUCK = {"model": "paper-truck", "params": {f"{axle}_tyre_damping": 3e3 for axle in
                                            ("axle1", "axle2", "axle31", "axle32", "axle33")}}
"""The paper's truck (five axles, unevenly spaced: its mirror image is another layout) with a
tyre damper on every axle, so that the signed velocity enters the contact law (v r', v y_b')."""


def case(vehicles, method, road, **solver):
    return case_from_dict({"bridge": {"preset": "paper-15", "elements": 40}, "road": road,
                           "vehicles": vehicles,
                           "solver": {"method": method, "steps_per_crossing": 500, **solver}})


def truck(direction, speed=17.3, x0=-4.0):
    return {**TRUCK, "speed": speed, "x0": x0, "direction": direction}


def mirrored(field):
    """A nodal field (..., N − 1 interior unknowns) read at x ↦ L − x."""
    return field[..., ::-1]


def close(a, b, rtol=MIRROR):
    a, b = np.asarray(a), np.asarray(b)
    return np.allclose(a, b, rtol=0, atol=rtol * max(np.abs(b).max(), 1e-300))


@pytest.mark.parametrize("road", sorted(ROADS))
@pytest.mark.parametrize("method", ["reference", "newton", "batched"])
def test_a_vehicle_travelling_left_is_the_mirror_image(method, road):
    right, left = (case([truck(d)], method, ROADS[road]) for d in ("right", "left"))
    if method == "batched":
        a, b = simulate_batch([right, left])
    else:
        a, b = (simulate(c, keep_history=True) for c in (right, left))
    assert b.daf == pytest.approx(a.daf, rel=MIRROR)
    assert b.max_static_moment_single_n_m == pytest.approx(a.max_static_moment_single_n_m,
                                                           rel=MIRROR)
    assert b.cop == pytest.approx(1 - a.cop, abs=1e-12)  # the mirrored node
    assert b.t_max_s == a.t_max_s and b.steps == a.steps
    for key in ("deflection", "moment", "static_moment"):  # mid-span is its own mirror
        assert close(b.midspan[key], a.midspan[key])
    assert [(c.vehicle, c.axle, c.t_start_s) for c in b.lost_contact] == \
           [(c.vehicle, c.axle, c.t_start_s) for c in a.lost_contact]
    for mine, theirs in zip(b.lost_contact, a.lost_contact, strict=True):
        assert mine.x_start_m == pytest.approx(15.0 - theirs.x_start_m, abs=1e-9)
    if method != "batched":
        for key in ("deflection_m", "moment_n_m", "static_moment_n_m"):
            assert close(b.fields[key], mirrored(a.fields[key])), key
        # the tyre forces, axle by axle: the same vehicle, front axle first
        assert close(b.history.contact_force_n, a.history.contact_force_n)


@pytest.mark.parametrize("road", sorted(ROADS))
@pytest.mark.parametrize("method", ["reference", "newton"])
def test_two_vehicles_meeting_give_a_symmetric_response(method, road):
    """Identical trucks entering from opposite ends at the same time and speed: y(x, t) =
    y(L − x, t) at every step."""
    result = simulate(case([truck("right"), truck("left")], method, ROADS[road]),
                      keep_history=True)
    for key in ("deflection_m", "moment_n_m", "static_moment_n_m"):
        field = result.fields[key]
        assert close(field, mirrored(field)), key
    forces = result.history.contact_force_n
    assert close(forces[:, :5], forces[:, 5:])
    assert np.abs(result.fields["deflection_m"]).max() > 0


def test_the_batched_solver_runs_the_meeting_as_the_reference():
    """The symmetric meeting on the batched solver, against the reference (test_batched's
    tolerance: each solver's stopping rule over the steps, and rounding for static maxima)."""
    vehicles = [truck("right"), truck("left")]
    reference = simulate(case(vehicles, "reference", SYMMETRIC_SINE))
    batched = simulate(case(vehicles, "batched", SYMMETRIC_SINE))
    relative = reference.steps * (20 * 1e-10 + 1e-10)
    assert batched.max_moment_n_m == pytest.approx(reference.max_moment_n_m, rel=relative)
    for key in ("max_static_moment_n_m", "max_static_moment_single_n_m"):
        assert getattr(batched, key) == pytest.approx(getattr(reference, key), rel=1e-9)
    assert close(batched.midspan["deflection"], reference.midspan["deflection"], relative)


def test_axles_of_a_vehicle_travelling_left():
    """x = L − s for every axle, offsets measured back along its travel (the rear axles at
    larger x), velocities dx/dt negative; the right-going one unchanged, x = s exactly."""
    event = case([truck("right", 10.0, -2.0), truck("left", 10.0, -2.0)], "reference",
                 ROADS["smooth"]).event
    offsets = event.crossings[0].vehicle.axle_offsets_m
    t = 0.75
    x = event.axle_positions_m(t)
    s = -2.0 + 10.0 * t - offsets
    assert np.array_equal(x[:5], s)
    assert np.allclose(x[5:], 15.0 - s, rtol=0, atol=1e-14)
    assert np.all(np.diff(x[5:]) > 0)
    assert np.array_equal(event.axle_velocities_m_s(t), np.r_[np.full(5, 10.0),
                                                              np.full(5, -10.0)])
    assert travel_to_x_m(travel_to_x_m(3.7, -1.0, 15.0), -1.0, 15.0) == pytest.approx(3.7,
                                                                                    abs=1e-14)


def test_vehicles_meeting_load_the_deck_together():
    """A truck travelling right and one travelling left whose fronts meet at mid-span: the
    static moment of the event exceeds each truck's alone, by a quarter or more (two trucks on
    a 15 m span, side by side near mid-span, carry far more than one; were the left-going
    one placed off the deck, the two would equal)."""
    both = [truck("right", 12.0, 0.0), {**truck("left", 12.0, 0.0), "params": {}}]
    for method in ("reference", "batched"):
        event = simulate(case(both, method, ROADS["smooth"]))
        alone = [simulate(case([v], method, ROADS["smooth"])) for v in both]
        largest = max(r.max_static_moment_n_m for r in alone)
        assert event.max_static_moment_single_n_m == pytest.approx(
            alone[0].max_static_moment_n_m, rel=1e-12)
        assert event.max_static_moment_n_m > 1.25 * largest


def test_the_first_vehicle_alone_travelling_left_matches_the_static_fields():
    """The batched solver's first-vehicle static maximum (its envelope read at the front axle's
    travel coordinate, the mirrored layout) against the reference's brute-force static fields
    of that vehicle's loads at its axles' positions, alone and with another vehicle."""
    for vehicles in ([truck("left", 14.1, -1.3)],
                     [truck("left", 14.1, -1.3), truck("right", 9.7, -6.0)],
                     [truck("right", 9.7, -6.0), truck("left", 14.1, -1.3)]):
        reference = simulate(case(vehicles, "reference", ROADS["smooth"]))
        batched = simulate(case(vehicles, "batched", ROADS["smooth"]))
        for key in ("max_static_moment_n_m", "max_static_moment_single_n_m"):
            assert getattr(batched, key) == pytest.approx(getattr(reference, key), rel=1e-9)


def congestion(direction, road):
    """A 25 m/s leader and a 1.5 m/s follower 20 m behind, both travelling ``direction``, on an
    adaptive grid resolving 5 cm of travel a step."""
    return case_from_dict({
        "bridge": {"preset": "paper-15", "elements": 20}, "road": road,
        "vehicles": [{"model": "quarter-car", "speed": 25.0, "direction": direction},
                     {"model": "quarter-car", "speed": 1.5, "x0": -20.0,
                      "direction": direction}],
        "solver": {"travel_per_step": 0.05, "adaptive_step": True}})


def test_the_adaptive_grid_of_vehicles_travelling_left():
    """Each window opens two steps before the front axle reaches the road's uneven part ahead of
    it: travelling left, an uneven stretch of the right-hand approach (x > L) opens it early.
    The mirror image of the road gives the right-going vehicles the same grid."""
    bump = {"profile": "table", "x": [25.0, 26.0, 27.0], "r": [0.0, 0.01, 0.0]}
    mirror = {"profile": "table", "x": [-12.0, -11.0, -10.0], "r": [0.0, 0.01, 0.0]}
    for road, reach_x in ((bump, 27.0), (SYMMETRIC_SINE, 15.0)):
        left = congestion("left", road)
        if road is bump:
            assert np.array_equal(left.time_axis_s(), congestion("right", mirror).time_axis_s())
        pieces, _ = adaptive_plan(left.beam, left.event, step_rule(left.beam, left.solver))
        follower = left.event.crossings[1]
        step = min(0.05 / 1.5, 1 / (20 * follower.vehicle.natural_frequencies_hz.max()))
        reach = (20.0 + (15.0 - reach_x)) / 1.5  # the front axle at x: s = L − x, from −20 m
        assert any(a == pytest.approx(reach - 2 * step, rel=1e-12) for a, _, _ in pieces)


@pytest.mark.parametrize("direction", ["up", "Left", 1, None])
def test_an_unknown_direction_is_refused(direction):
    with pytest.raises(InputError) as refusal:
        case([{**truck("right"), "direction": direction}], "reference", ROADS["smooth"])
    assert refusal.value.field == "vehicles[1].direction"
    assert refusal.value.valid == "'right' (towards larger x, the default) or 'left'"


def test_x0_on_the_far_side_is_refused_naming_the_entry_support():
    """x0 < L along the vehicle's travel: x0 = L travelling left puts its front axle on the left
    support, past the bridge."""
    for x0 in (15.0, 40.0):
        with pytest.raises(InputError) as refusal:
            case([truck("right"), truck("left", x0=x0)], "reference", ROADS["smooth"])
        assert refusal.value.field == "vehicles[2].x0"
        assert "(-inf, 15)" in refusal.value.valid
        assert "entry support of a vehicle travelling left" in refusal.value.valid
    case([truck("left", x0=14.9)], "reference", ROADS["smooth"])  # on the deck: accepted


def test_a_sweep_over_the_direction_runs_in_one_batch(tmp_path):
    """``vehicles[1].direction`` is a sweep axis; both directions share one structure, so one
    batch, and each scenario's result is the one it gives alone."""
    base = {"bridge": {"preset": "paper-15", "elements": 20},
            "vehicles": [{"model": "quarter-car", "speed": 20.0, "x0": -1.0,
                          "params": {"tyre_damping": 2e3}},
                         {"model": "sprung-mass", "speed": 11.0, "x0": -3.0}],
            "solver": {"scheme": "newmark", "steps_per_crossing": 100, "method": "batched"}}
    sweep = parse_sweep({"name": "directions", "base": base,
                         "axes": [{"key": "vehicles[1].direction",
                                   "values": ["right", "left"]},
                                  {"key": "vehicles[2].direction",
                                   "values": ["left", "right"]}]}, tmp_path)
    plan = sweep.plan()
    items = validate(plan)
    assert len(items) == 4 and len(chunks(items)) == 1
    cases = [case_from_dict(run.case) for run in plan]
    assert len({structure_key(c) for c in cases}) == 1
    assert {tuple(c.direction for c in c_.event.crossings) for c_ in cases} == {
        (a, b) for a in ("right", "left") for b in ("left", "right")}
    together = simulate_batch(cases)
    for c, result in zip(cases, together, strict=True):
        assert result.summary() == simulate_batch([c])[0].summary()
    assert len({r.max_moment_n_m for r in together}) == 4
    assert all(math.isfinite(r.daf) for r in together)


@pytest.mark.parametrize("congestion", [False, True])
def test_the_critical_speed_objective_of_vehicles_travelling_left(congestion):
    """The smooth objective of the critical-speed search (its own kinematics in CasADi: x by the
    same map, the signed velocity in the tyre dampers' rate) is the same for the mirrored
    event on a smooth road, value and gradient: the FD shapes of one vehicle whose speed is
    varied, and the continuous shapes of a follower's speed and spacing. Tolerance MIRROR on
    the value; the gradient, a difference of such values through the log-sum-exp, to 1e-7."""
    def raw(direction):
        vehicles = [{"model": "sprung-mass", "speed": 25.0, "direction": direction,
                     "params": {"damping": 2e4}}]
        if congestion:
            vehicles = [{**vehicles[0], "speed": 10.0, "x0": 0.0},
                        {**vehicles[0], "speed": 20.0, "x0": -20.0}]
        return {"bridge": {"preset": "paper-15", "elements": 24}, "vehicles": vehicles,
                "solver": {"scheme": "wilson", "steps_per_crossing": 200}}

    if congestion:
        varied = (Varied("speed", 1, 15.0, 30.0), Varied("spacing", 1, 15.0, 25.0))
        theta = np.array([21.3, 19.7])
    else:
        varied, theta = (Varied("speed", 0, 20.0, 30.0),), np.array([24.3])
    values = []
    for direction in ("right", "left"):
        smooth = SmoothObjective(as_case(raw(direction)), varied, theta, "daf", np.arange(23),
                                 1e6)
        assert smooth.exact_shapes is not congestion
        values.append(smooth(theta, smooth.stages[-1].sharpness))
    (right, right_gradient), (left, left_gradient) = values
    assert left == pytest.approx(right, rel=MIRROR)
    assert np.allclose(left_gradient, right_gradient, rtol=1e-7, atol=0)
    assert np.all(np.abs(right_gradient) > 0)
