"""The CasADi semi-smooth Newton solver against the hand-coded trial-and-error reference."""

import re
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from profiles import examples
from scenarios import MODELS, SCHEMES, cases, meshes
from test_batched import assert_responses_agree
from vbigen.runtime import newton, reference
from vbigen.runtime.case import case_from_dict
from vbigen.runtime.coupling import CoupledSystem
from vbigen.runtime.integrators import time_axis
from vbigen.runtime.newton import simulate_newton, step_parameters
from vbigen.runtime.reference import simulate_reference
from vbigen.runtime.results import evaluate
from vbigen.runtime.simulate import simulate
from vbigen.runtime.stepping import ConvergenceError, initial_state


def system_of(case) -> CoupledSystem:
    return CoupledSystem(case.beam, case.event, case.scheme, case.dt_s, case.uplift)


def tolerance(history) -> float:
    """Largest relative difference the two solvers' stopping rules allow after n steps.

    Trial and error stops a step when an update changes no force by more than
    FORCE_TOLERANCE·P (P the largest static axle load); the error it leaves is ρ/(1 − ρ) times
    that for a contraction ratio ρ, and ρ < 0.95 in any run that converges within its 200
    iterations, so ≤ 20·FORCE_TOLERANCE·P. Newton stops when every residual row and the next
    force correction are ≤ TOLERANCE·P (a row may keep its rounding where that is more, as the
    reference's own solve of those rows does). The stable schemes carry these per-step errors
    forward without growth, so after n steps the force histories differ by at most
    n·(20·FORCE_TOLERANCE + TOLERANCE)·P, and the deflections, proportional to the loads, by
    the same fraction of the largest deflection.
    """
    steps = len(history.t_s) - 1
    return steps * (20 * reference.FORCE_TOLERANCE + newton.TOLERANCE)


def assert_histories_agree(system, ours, theirs):
    rtol = tolerance(theirs)
    np.testing.assert_array_equal(ours.t_s, theirs.t_s)
    scale = system.static_loads.max()
    force_error = np.abs(ours.contact_force_n - theirs.contact_force_n).max() / scale
    assert force_error <= rtol, (force_error, rtol)
    deflection = np.abs(theirs.deflection_m).max()
    deflection_error = np.abs(ours.deflection_m - theirs.deflection_m).max() / deflection
    assert deflection_error <= rtol, (deflection_error, rtol)


# -- random small cases -----------------------------------------------------------------------

@st.composite
def small_cases(draw) -> dict:
    """One case of 1–2 vehicles of any models, all else drawn (``scenarios.cases``)."""
    models = tuple(draw(st.lists(st.sampled_from(MODELS), min_size=1, max_size=2)))
    return draw(cases(draw(meshes()), models, draw(st.sampled_from(SCHEMES))))


@settings(max_examples=examples(20), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(small_cases())
def test_newton_agrees_with_trial_and_error(raw):
    case = case_from_dict(raw)
    system = system_of(case)
    ours, theirs = simulate_newton(system, case.times_s), simulate_reference(system, case.times_s)
    assert_histories_agree(system, ours, theirs)
    # A force error δF moves a wheel by δF/kt: the displacement scale of the force tolerance is
    # the static tyre compression P0/kt, which can far exceed the motion itself (a stiff deck).
    compression = (system.static_loads / np.where(system.tyre_stiffness > 0,
                                                  system.tyre_stiffness, np.inf)).max()
    np.testing.assert_allclose(ours.vehicle_displacement, theirs.vehicle_displacement,
                               rtol=0, atol=tolerance(theirs)
                               * max(np.abs(theirs.vehicle_displacement).max(initial=0.0),
                                     compression))
    assert ours.iterations[0] == 0 and ours.iterations[1:].min() >= 1
    # the deck accelerations: δF ≤ tolerance·P moves ÿ by at most δF/(μΔx) (test_batched)
    beam = case.beam
    np.testing.assert_allclose(ours.acceleration_m_s2, theirs.acceleration_m_s2, rtol=0,
                               atol=tolerance(theirs) * (
                                   np.abs(theirs.acceleration_m_s2).max()
                                   + system.static_loads.max()
                                   / (beam.mass_per_length_kg_m * beam.dx_m)))
    assert_responses_agree(case, evaluate(system, ours, dt_rule="", solver="newton"),
                           evaluate(system, theirs, dt_rule="", solver="reference",
                                    keep_history=True),
                           tolerance(theirs))


def test_rounding_in_stiff_beam_rows_is_within_tolerance():
    """A stiff short deck at a long step: after the sudden start, the beam rows' terms are
    orders of magnitude above the axle loads, and rounding alone leaves more than TOLERANCE·P
    in them; Newton takes what rounding allows (``newton.ROUNDING``) instead of a stall."""
    raw = {"bridge": {"span": 10.0, "E": 3.5e10, "I": 1.0, "mass": 12000.0, "elements": 20,
                      "damping": "none"},
           "vehicles": [{"model": "moving-force", "params": {"mass": 2000.0}, "speed": 1.0,
                         "x0": 1.0}],
           "solver": {"scheme": "newmark", "steps_per_crossing": 60}}
    system = system_of(case_from_dict(raw))
    assert_histories_agree(system, simulate_newton(system), simulate_reference(system))


# -- the residual is the reference's contact law ----------------------------------------------

def test_contact_law_is_the_coupled_systems():
    """The CasADi contact rows evaluate Δ, Δ̇ as CoupledSystem.contact_forces does, with the
    predictors and accelerations combined by the scheme, everywhere along the bridge."""
    case = case_from_dict({
        "bridge": {"preset": "paper-15", "elements": 24},
        "road": {"profile": "sine", "amplitude": 0.02, "wavelength": 3.0, "extent": "everywhere"},
        "vehicles": [{"model": "sprung-mass", "speed": 20.0, "x0": -1.0,
                      "params": {"damping": 4e4}},
                     {"model": "quarter-car", "speed": 12.0, "x0": -3.0,
                      "params": {"tyre_damping": 3e3}}],
        "solver": {"scheme": "wilson", "steps_per_crossing": 100}})
    system = system_of(case)
    stepper = newton.NewtonStepper(system)
    fn, s, h = stepper.functions, system.scheme, system.h_s
    rng = np.random.default_rng(1)
    for t_s in np.linspace(0.0, case.event.duration_s, 60):
        kinematics = system.axles_at(t_s)
        predictors = [rng.normal(scale=1e-3, size=n)
                      for n in (fn.n_beam, fn.n_beam, fn.n_dofs, fn.n_dofs)]
        z = rng.normal(size=fn.size)
        z[fn.n_beam + fn.n_dofs:] = 0.0
        r, law = (np.asarray(v).ravel()
                  for v in fn.residual(z, step_parameters(system, predictors, kinematics)))
        y, yv = s.correct(*predictors[:2], z[:fn.n_beam], h)
        u, uv = s.correct(*predictors[2:], z[fn.n_beam:fn.n_beam + fn.n_dofs], h)
        expected = system.contact_forces(y, yv, u, uv, kinematics)
        np.testing.assert_allclose(np.maximum(law, 0.0), expected, rtol=1e-12,
                                   atol=1e-9 * system.static_loads.max())
        np.testing.assert_allclose(-r[fn.n_beam + fn.n_dofs:], expected, rtol=1e-12,
                                   atol=1e-9 * system.static_loads.max())


def test_semismooth_newton_switches_the_contact_set():
    """From a cold start (static axle loads, initial accelerations), each step reaches the
    trial-and-error solution of the same step, also where tyres are in the air."""
    case = case_from_dict({
        "bridge": {"preset": "paper-15", "elements": 30},
        "road": {"profile": "sine", "amplitude": 0.03, "wavelength": 2.0},
        "vehicles": [{"model": "paper-truck", "speed": 25.0}],
        "solver": {"scheme": "wilson", "steps_per_crossing": 150}})
    system = system_of(case)
    stepper = newton.NewtonStepper(system)
    s, dt, h, nb, nd = system.scheme, system.dt_s, system.h_s, case.beam.elements - 1, \
        system.n_dofs
    t = time_axis(case.event.duration_s, dt)
    (y, yv, ya), (u, uv, ua), forces = initial_state(system)
    cold = np.concatenate([ya, ua, system.static_loads])
    airborne, switched = 0, 0
    for n in range(1, len(t)):
        kinematics = system.axles_at(t[n - 1] + h)
        predictors = (*s.predict(y, yv, ya, h), *s.predict(u, uv, ua, h))
        ya_t, ua_t, forces, _ = reference.trial_and_error(system, predictors, forces,
                                                          kinematics, t[n])
        z, iterations = stepper.solve(cold, step_parameters(system, predictors, kinematics),
                                      t[n], kinematics)
        scale = system.static_loads.max()
        np.testing.assert_allclose(z[nb + nd:], forces, rtol=0, atol=1e-8 * scale)
        airborne += int(np.any(forces == 0))
        switched += int(np.any(forces == 0) and iterations > 2)
        y, yv, ya = s.advance(y, yv, ya, ya_t, dt)
        u, uv, ua = s.advance(u, uv, ua, ua_t, dt)
    assert airborne > 10 and switched > 0


# -- contact loss -------------------------------------------------------------------------------

@pytest.mark.parametrize("model", ["sprung-mass", "paper-truck"])
def test_contact_loss_agrees(model):
    raw = {"bridge": {"preset": "paper-15", "elements": 60},
           "road": {"profile": "sine", "amplitude": 0.03, "wavelength": 2.0},
           "vehicles": [{"model": model, "speed": 25.0}],
           "solver": {"scheme": "newmark", "steps_per_crossing": 400, "uplift": True}}
    results = {}
    for method in ("reference", "newton"):
        raw["solver"]["method"] = method
        results[method] = simulate(raw, keep_history=True)
    ours, theirs = results["newton"], results["reference"]
    assert ours.solver == "newton" and theirs.solver == "reference"
    system = system_of(case_from_dict(raw))
    assert_histories_agree(system, ours.history, theirs.history)
    assert theirs.lost_contact, "the case should make tyres leave the road"
    assert ours.lost_contact == theirs.lost_contact
    assert ours.daf == pytest.approx(theirs.daf, rel=tolerance(theirs.history))


# -- iterations ---------------------------------------------------------------------------------

def test_newton_needs_fewer_iterations_than_trial_and_error():
    """The paper truck at 20 m/s over the paper's 25 m bridge, 2000 steps per crossing."""
    raw = {"bridge": {"preset": "paper-25"}, "road": {"profile": "smooth"},
           "vehicles": [{"model": "paper-truck", "speed": 20.0}],
           "solver": {"scheme": "wilson", "steps_per_crossing": 2000}}
    system = system_of(case_from_dict(raw))
    start = time.perf_counter()
    ours = simulate_newton(system)
    middle = time.perf_counter()
    theirs = simulate_reference(system)
    end = time.perf_counter()
    print(f"\npaper truck, paper-25, 20 m/s, {len(ours.t_s) - 1} steps: Newton "
          f"{ours.iterations.sum()} iterations (max {ours.iterations.max()}) in "
          f"{middle - start:.2f} s, trial and error {theirs.iterations.sum()} (max "
          f"{theirs.iterations.max()}) in {end - middle:.2f} s")
    assert ours.iterations.sum() < theirs.iterations.sum()
    assert_histories_agree(system, ours, theirs)


# -- failure --------------------------------------------------------------------------------

def test_non_convergence_names_time_vehicle_and_axle(monkeypatch):
    case = case_from_dict({
        "bridge": {"preset": "paper-15", "elements": 30},
        "vehicles": [{"model": "sprung-mass", "speed": 20.0, "x0": -2.0},
                     {"model": "paper-truck", "speed": 15.0}],
        "solver": {"scheme": "wilson", "steps_per_crossing": 100}})
    system = system_of(case)
    monkeypatch.setattr(newton, "MAX_ITERATIONS", 1)
    monkeypatch.setattr(newton, "TOLERANCE", 1e-30)
    with pytest.raises(ConvergenceError) as failure:
        simulate_newton(system)
    message = str(failure.value)
    found = re.search(r"at t = (\S+) s \(vehicle (\d+), axle (\w+), x = \S+ m\): (.+)", message)
    assert found, message
    t_s, vehicle, axle, why = found.groups()
    assert float(t_s) == pytest.approx(case.dt_s, rel=1e-5)            # the first step
    assert axle in case.event.crossings[int(vehicle) - 1].vehicle.axles
    assert "after 1 iteration" in why and "tolerance" in why
