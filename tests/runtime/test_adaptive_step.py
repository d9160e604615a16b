"""The adaptive time grid (DESIGN §6): each vehicle resolved while it is on the bridge only."""

import numpy as np
import pytest
from vbigen.runtime.case import case_from_dict
from vbigen.runtime.integrators import adaptive_pieces, adaptive_time_axis, step_lengths
from vbigen.runtime.simulate import simulate

TRAVEL_M = 0.05


def congestion(adaptive=True, method="reference", road=None, travel_m=TRAVEL_M):
    """A 25 m/s leader and a 1.5 m/s follower 20 m behind on 15 m: the follower is slow."""
    return case_from_dict({
        "bridge": {"preset": "paper-15", "elements": 20},
        "road": road or {"profile": "sine", "amplitude": 0.01, "wavelength": 5.0},
        "vehicles": [{"model": "quarter-car", "speed": 25.0},
                     {"model": "quarter-car", "speed": 1.5, "x0": -20.0}],
        "solver": {"travel_per_step": travel_m, "adaptive_step": adaptive, "method": method}})


def test_grid_resolves_each_vehicle_on_the_bridge():
    case = congestion()
    t = case.time_axis_s()
    dt = np.diff(t)
    assert t[0] == 0 and t[-1] == pytest.approx(case.event.duration_s, rel=1e-12)
    assert np.all(dt > 0)
    middle = t[:-1] + dt / 2
    x = case.event.axle_positions_m(middle)
    for vehicle, crossing in enumerate(case.event.crossings):
        on = ((x[:, case.event.axle_vehicle == vehicle] >= 0)
              & (x[:, case.event.axle_vehicle == vehicle] <= case.event.span_m)).any(axis=1)
        limit = min(TRAVEL_M / crossing.speed_m_s,
                    1 / (20 * crossing.vehicle.natural_frequencies_hz.max()))
        assert dt[on].max() <= limit * (1 + 1e-9)
    assert case.dt_s == pytest.approx(dt.min(), rel=1e-12)
    assert len(t) < 0.6 * case.event.duration_s / case.dt_s  # the step grew


def test_a_road_uneven_before_the_bridge_is_resolved_from_the_start():
    """A ramp on the approach excites the follower long before it reaches the bridge."""
    case = congestion(road={"profile": "ramp", "start": -15.0, "end": -14.0, "height": 0.01})
    dt = np.diff(case.time_axis_s())
    assert dt.max() <= TRAVEL_M / 1.5 * (1 + 1e-9)


def test_solvers_agree_on_an_adaptive_grid():
    """Newton against the reference on the same variable grid (tolerance as test_newton)."""
    reference, newton = simulate(congestion()), simulate(congestion(method="newton"))
    assert newton.steps == reference.steps
    assert newton.max_moment_n_m == pytest.approx(reference.max_moment_n_m, rel=1e-8)


def test_adaptive_grid_changes_the_daf_little():
    """The step grows only while the fast vehicle is off the bridge, so the DAF moves far less
    than it does when the fixed grid's step is doubled (its first-order step error): at most a
    hundredth of that change, measured here on the same case."""
    adaptive, fixed = simulate(congestion()), simulate(congestion(adaptive=False))
    coarse = simulate(congestion(adaptive=False, travel_m=2 * TRAVEL_M))
    assert adaptive.steps < fixed.steps / 2
    step_error = abs(coarse.daf_single / fixed.daf_single - 1)
    assert step_error > 0
    assert abs(adaptive.daf_single / fixed.daf_single - 1) <= 0.01 * step_error


def test_step_lengths_are_constant_on_uniform_runs():
    t = np.arange(2001) * 3.17e-4
    assert set(step_lengths(t)) == {3.17e-4}
    t = adaptive_time_axis(adaptive_pieces([(0.0, 1.0, 0.01), (0.5, 2.0, 0.1)], 2.0, 0.2))
    assert len(set(step_lengths(t))) == 2


@pytest.mark.parametrize("scheme", ["newmark", "wilson", "linear-acceleration"])
def test_the_transition_matrices_are_the_stepwise_scheme(scheme):
    """Φ s + Γ f of Scheme.transition equals predict, the implicit solve and advance step by
    step (the reference's form), to rounding, for a random 3-DOF system and step."""
    from vbigen.runtime.integrators import SCHEMES

    s = SCHEMES[scheme]
    rng = np.random.default_rng(7)
    L = rng.standard_normal((3, 3))
    M, C, K = np.eye(3) * 2 + L @ L.T, 0.1 * np.eye(3), 50 * np.eye(3) + L @ L.T
    x, v, a, f = rng.standard_normal((4, 3))
    dt = 0.013
    h = s.theta * dt
    Phi, Gamma, predict, _ = s.transition(M[None], C[None], K[None], np.full((1, 1, 1), h),
                                          np.full((1, 1, 1), dt))
    x_p, v_p = s.predict(x, v, a, h)
    a_theta = np.linalg.solve(M + s.gamma * h * C + s.beta * h * h * K, f - C @ v_p - K @ x_p)
    stepwise = np.concatenate(s.advance(x, v, a, a_theta, dt))
    state = np.concatenate([x, v, a])
    assert np.allclose(Phi[0] @ state + Gamma[0] @ f, stepwise, rtol=1e-12, atol=1e-12)
    a_theta = np.linalg.solve(M + s.gamma * h * C + s.beta * h * h * K, -C @ v_p - K @ x_p)
    x_theta, v_theta = s.correct(x_p, v_p, a_theta, h)
    assert np.allclose(predict[0] @ state, np.concatenate([x_theta, v_theta, a_theta]),
                       rtol=1e-12, atol=1e-12)
