"""The batched runtime against the hand-coded reference, scenario by scenario.

Tolerances come from the solvers' stopping rules (``tolerance``) and, for the static maxima,
which no iteration touches, from rounding (STATIC). Any modelling difference (a wrong sign, a
missing term) moves results by percent.
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from profiles import examples
from scenarios import MODELS, SCHEMES, cases, meshes
from vbigen.modelgen.errors import InputError
from vbigen.runtime import batched as batched_module
from vbigen.runtime import batched_step
from vbigen.runtime.batched import simulate_batch
from vbigen.runtime.batched_step import FIXED_POINT_RTOL
from vbigen.runtime.case import case_from_dict
from vbigen.runtime.integrators import step_lengths
from vbigen.runtime.reference import FORCE_TOLERANCE, ConvergenceError
from vbigen.runtime.simulate import simulate

STATIC = 1e-9
"""Static maxima: the FD static moment by running sums against the reference's solve, to the
solve's rounding (condition number of K ~ N⁴), as in test_static_moments_are_the_fd_beams."""


def tolerance(steps: int) -> float:
    """Largest relative difference the two solvers' stopping rules allow after n steps.

    Trial and error stops a step when an update changes no force by more than FORCE_TOLERANCE·P
    (P the largest static axle load), which leaves ρ/(1 − ρ) times that for a contraction ratio
    ρ: at most 20·FORCE_TOLERANCE·P while ρ < 0.95 (the drawn grids keep the vehicles' share
    below 0.8: scenarios.STEPS_PER_PERIOD). The batched fixed point stops once its error bound
    is below FIXED_POINT_RTOL of the largest force, and its active set is exact. The stable
    schemes carry these per-step errors forward without growth, so after n steps the forces,
    and the moments and deflections proportional to them, differ by at most
    n·(20·FORCE_TOLERANCE + FIXED_POINT_RTOL) of their scale.
    """
    return steps * (20 * FORCE_TOLERANCE + FIXED_POINT_RTOL)


@st.composite
def batches(draw):
    """2–4 cases of one structure (mesh, scheme, vehicle models slot by slot), each differing
    from the others in all a sweep may vary (``scenarios.cases``)."""
    mesh = draw(meshes(stencils=(5,)))  # the batched runtime needs D4 = D2²
    models = tuple(draw(st.lists(st.sampled_from(MODELS), min_size=1, max_size=2)))
    scheme = draw(st.sampled_from(SCHEMES))
    return [case_from_dict(draw(cases(mesh, models, scheme)))
            for _ in range(draw(st.integers(2, 4)))]


def assert_equals_reference(batch):
    """Each case of a batch as the reference solver runs it alone; returns both results of
    each case."""
    pairs = []
    for case, batched in zip(batch, simulate_batch(batch), strict=True):
        reference = simulate(case, keep_history=True)
        pairs.append((batched, reference))
        assert batched.steps == reference.steps
        relative, scale = tolerance(reference.steps), abs(reference.max_moment_n_m)
        assert abs(batched.max_moment_n_m - reference.max_moment_n_m) <= relative * scale
        for static in ("max_static_moment_n_m", "max_static_moment_single_n_m"):
            assert getattr(batched, static) == pytest.approx(getattr(reference, static),
                                                             rel=STATIC)
        assert batched.cop == reference.cop
        assert batched.midspan.keys() == reference.midspan.keys()  # none for an odd mesh
        if reference.midspan:
            deflection = reference.midspan["deflection"]
            assert np.allclose(batched.midspan["deflection"], deflection, rtol=0,
                               atol=relative * abs(deflection).max())
        assert_contact_losses_agree(case, batched, reference, relative)
        assert_responses_agree(case, batched, reference, relative)
    return pairs


def assert_contact_losses_agree(case, ours, theirs, relative):
    """The steps at which a tyre carried nothing are the same, except where the reference's
    force is within the stopping rules' ``relative`` error of the largest static axle load
    from 0 (there rounding decides whether F ≤ 0)."""
    history = theirs.history
    names = [(v + 1, a) for v, crossing in enumerate(case.event.crossings)
             for a in crossing.vehicle.axles]
    index = {name: i for i, name in enumerate(names)}
    off = {}
    for result in (ours, theirs):
        mask = np.zeros(history.contact_force_n.shape, bool)
        for loss in result.lost_contact:
            within = (history.t_s >= loss.t_start_s) & (history.t_s <= loss.t_end_s)
            mask[within, index[(loss.vehicle, loss.axle)]] = True
        off[id(result)] = mask
    differ = off[id(ours)] != off[id(theirs)]
    near_zero = np.abs(history.contact_force_n) <= relative * max(theirs.static_axle_load_n)
    assert np.all(near_zero[differ])


def assert_responses_agree(case, ours, theirs, relative):
    """Deflection, acceleration, shear and axle forces (DESIGN §1.8–§1.11), to the stopping
    rules' ``relative`` error of the loads (P the largest static axle load). Deflections are
    proportional to the loads; an error δF ≤ relative·P in a tyre force moves a node's
    acceleration by at most δF/(mΔx) (the step's effective mass per node is at least its mass
    mΔx, m the lightest node's mass per length) and a reaction by δF, and the inertia
    Σ m_q Δx ÿ_q of the N − 1 nodes by (N − 1) δF at most."""
    beam, P = case.beam, max(theirs.static_axle_load_n)
    assert abs(ours.max_deflection_m - theirs.max_deflection_m) <= \
        relative * abs(theirs.max_deflection_m)
    assert ours.max_static_deflection_m == pytest.approx(theirs.max_static_deflection_m,
                                                         rel=STATIC)
    acceleration = relative * P / (beam.mass_vector_kg_m.min() * beam.dx_m)
    assert abs(ours.max_acceleration_m_s2 - theirs.max_acceleration_m_s2) <= \
        relative * theirs.max_acceleration_m_s2 + acceleration
    if theirs.history is not None:  # where and when: the same, or a tie within the error
        step = int(np.searchsorted(theirs.history.t_s, ours.t_max_acceleration_s))
        node = round(ours.max_acceleration_x * beam.elements) - beam.layout.first
        there = abs(theirs.history.acceleration_m_s2[step, node])
        assert there >= theirs.max_acceleration_m_s2 - 2 * (
            relative * theirs.max_acceleration_m_s2 + acceleration)
    shear = relative * P * (len(theirs.static_axle_load_n) + beam.elements - 1)
    assert np.allclose(ours.max_shear_n, theirs.max_shear_n, rtol=relative, atol=shear)
    assert np.allclose(ours.max_static_shear_n, theirs.max_static_shear_n, rtol=1e-12)
    for mine, reference in ((ours.max_axle_force_n, theirs.max_axle_force_n),
                            (ours.min_axle_force_n, theirs.min_axle_force_n)):
        assert [m is None for m in mine] == [r is None for r in reference]
        assert all(abs(m - r) <= relative * P for m, r in zip(mine, reference, strict=True)
                   if r is not None)
    assert ours.static_axle_load_n == theirs.static_axle_load_n


@settings(max_examples=examples(8), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(batches())
def test_batched_equals_reference(batch):
    assert_equals_reference(batch)


@settings(max_examples=examples(6), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(batches())
def test_a_scenario_does_not_depend_on_its_batch(batch):
    """Bit for bit the same result alone as in any batch (each scenario's own fixed-point
    rounds, step lengths and active set): what makes a sweep's rows independent of its
    chunking and executor."""
    for case, together in zip(batch, simulate_batch(batch), strict=True):
        (alone,) = simulate_batch([case])
        assert together.summary() == alone.summary()
        assert all(np.array_equal(together.midspan[k], alone.midspan[k]) for k in alone.midspan)


def assert_same_results(ours, theirs):
    """Bit for bit: every summary field, the mid-span histories and the axle forces."""
    for a, b in zip(ours, theirs, strict=True):
        assert a.summary() == b.summary()
        assert all(np.array_equal(a.midspan[k], b.midspan[k]) for k in b.midspan)
        assert a.max_axle_force_n == b.max_axle_force_n
        assert a.min_axle_force_n == b.min_axle_force_n


@settings(max_examples=examples(4), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(batches())
def test_chunks_of_steps_are_the_step_by_step_solver(batch):
    """What a chunk computes for all its steps at once (kinematics, fixed-point rounds, the
    forces at the grid's times, the records) is bit for bit what chunks of one step give."""
    chunked = simulate_batch(batch)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(batched_module, "CHUNK_ROWS", 1)
        assert_same_results(chunked, simulate_batch(batch))


@settings(max_examples=examples(4), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(batches())
def test_static_peaks_only_prune_the_maxima_search(batch):
    """The vehicles' static peaks tighten the recorder's bounds, so fewer steps are evaluated
    exactly; without them (the per-axle bounds alone) the maxima are bit for bit the same."""
    pruned = simulate_batch(batch)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(batched_module._Recorder, "_static_peaks_bound",
                      lambda self, s, b: np.full((2, *s.shape), np.inf))
        assert_same_results(pruned, simulate_batch(batch))


def test_scenarios_keep_the_batchs_layout_when_others_finish():
    """Issue 16: a tyre damper in the first scenario only. It finishes first and is dropped;
    the second's adaptive step then changes, and its constants are prepared again, in the
    layout of the whole batch (with the rates the damper needs), not of the scenarios left."""
    solver = {"scheme": "newmark", "steps_per_crossing": 200, "uplift": False,
              "adaptive_step": True}
    bridge = {"preset": "paper-15", "elements": 20}
    batch = [case_from_dict({"bridge": bridge, "road": {"profile": "smooth"}, "solver": solver,
                             "vehicles": vehicles}) for vehicles in (
        [{"model": "sprung-mass", "speed": 8.0, "x0": 0.0, "params": {"damping": 4e5}},
         {"model": "sprung-mass", "speed": 8.0, "x0": -12.0}],
        [{"model": "sprung-mass", "speed": 22.0, "x0": 0.0},
         {"model": "sprung-mass", "speed": 8.0, "x0": -17.0}])]
    first_ends = len(batch[0].time_axis_s()) - 1
    assert np.any(np.diff(step_lengths(batch[1].time_axis_s())[first_ends:])), \
        "the second scenario's step is meant to change after the first has finished"
    assert_equals_reference(batch)


def test_contact_loss_is_found_by_both():
    """A rough deck throws the sprung mass off the road; both solvers see the same flights."""
    case = case_from_dict({
        "bridge": {"preset": "paper-15", "elements": 30},
        "road": {"profile": "sine", "amplitude": 0.03, "wavelength": 2.0},
        "vehicles": [{"model": "sprung-mass", "speed": 25.0}],
        "solver": {"scheme": "newmark", "steps_per_crossing": 400}})
    reference, (batched,) = simulate(case), simulate_batch([case])
    assert reference.lost_contact, "the case is meant to lose contact"
    assert len(batched.lost_contact) == len(reference.lost_contact)
    for a, b in zip(batched.lost_contact, reference.lost_contact, strict=True):
        assert a.t_start_s == b.t_start_s and a.t_end_s == b.t_end_s
    assert batched.iterations_max >= 2  # the contact set changed within some steps


def test_a_slow_crossing_agrees_to_what_its_steps_allow():
    """A light sprung mass crawling at 1 m/s over a soft, undamped 22 m deck: the reference's
    stopping errors add up over its steps to more than a bound that does not count them (the
    thorough profile found it against one), but stay within ``tolerance`` of the steps."""
    case = case_from_dict({
        "bridge": {"span": 22.0, "E": 3.5e10, "I": 0.3125, "mass": 12000.0, "elements": 20,
                   "damping": "none", "moment_stencil": 3},
        "vehicles": [{"model": "sprung-mass", "speed": 1.0,
                      "params": {"mass": 2000.0, "stiffness": 5e5}}],
        "solver": {"scheme": "newmark", "uplift": False, "steps_per_crossing": 448}})
    assert_equals_reference([case])


def test_a_failed_step_is_reported_as_in_the_scenario_alone(monkeypatch):
    """A contact set that does not settle is reported at the scenario's own time, also after a
    scenario with another step length has finished and been dropped from the batch."""

    monkeypatch.setattr(batched_step, "MAX_ACTIVE_SET_ITERATIONS", 1)

    def case(speed, x0, steps, road):
        return case_from_dict({"bridge": {"preset": "paper-15", "elements": 30}, "road": road,
                               "vehicles": [{"model": "sprung-mass", "speed": speed, "x0": x0}],
                               "solver": {"scheme": "newmark", "steps_per_crossing": steps}})

    short = case(60.0, 0.0, 100, {"profile": "smooth"})
    rough = case(25.0, -10.0, 400, {"profile": "sine", "amplitude": 0.03, "wavelength": 2.0})
    failures = []
    for batch in ([rough], [short, rough]):
        with pytest.raises(ConvergenceError) as failure:
            simulate_batch(batch)
        failures.append(str(failure.value))
    alone, second = failures
    assert "scenario 1 " in alone and second == alone.replace("scenario 1 ", "scenario 2 ")


def test_batches_must_share_a_structure():
    base = {"bridge": {"preset": "paper-15", "elements": 20},
            "vehicles": [{"model": "sprung-mass", "speed": 20.0}],
            "solver": {"steps_per_crossing": 100}}
    other = {**base, "vehicles": [{"model": "quarter-car", "speed": 20.0}]}
    with pytest.raises(InputError) as error:
        simulate_batch([case_from_dict(base), case_from_dict(other)])
    assert error.value.field == "cases[2].vehicles"


def paper_case(modes=None, **solver):
    """The paper truck on paper-15 at 40 elements, sine road, 30 m/s; batched."""
    return case_from_dict({
        "bridge": {"preset": "paper-15", "elements": 40},
        "road": {"profile": "sine", "amplitude": 0.01, "wavelength": 5.0},
        "vehicles": [{"model": "paper-truck", "speed": 30.0}],
        "solver": {"method": "batched", "steps_per_crossing": 400, **solver,
                   **({"modes": modes} if modes else {})}})


def test_all_modes_is_the_full_model():
    """solver.modes = N − 1 is the default: the same numbers to rounding."""
    (full,), (every,) = simulate_batch([paper_case()]), simulate_batch([paper_case(39)])
    assert every.max_moment_n_m == pytest.approx(full.max_moment_n_m, rel=1e-12)


def test_truncated_modes_converge_to_the_full_model():
    """The modes above J follow the forces statically; the DAF error is within 5e-4 by J = 4.

    The static part carries all modes exactly, so what is left is the dynamic response of modes
    whose frequency is far above the loading's. Leaving out the static correction instead would
    miss Σ_j>J 1/j² ≈ 1/J of the moment (percent).
    """
    (full,) = simulate_batch([paper_case()])
    errors = {J: abs(simulate_batch([paper_case(J)])[0].daf / full.daf - 1) for J in (4, 8)}
    assert errors[8] <= 5e-4 and errors[4] <= 5e-4, errors
    assert abs(simulate_batch([paper_case(1)])[0].cop - full.cop) <= 0.05


@pytest.mark.parametrize("moment_stencil", [3, 5])
def test_static_moments_are_the_fd_beams(moment_stencil):
    """The batched static moment of nodal forces equals EI D2 K⁻¹ f of the FD beam, on every
    node and at the loaded nodes (axles sharing nodes included); 1e-9 is the solve's rounding
    (condition number of K ~ N⁴)."""
    from vbigen.runtime.batched_deck import SineDeck
    from vbigen.runtime.bridge import beam_from_preset

    beam = beam_from_preset("paper-15", elements=60, moment_stencil=moment_stencil)
    deck = SineDeck(beam, 8)
    rng = np.random.default_rng(1)
    x = rng.uniform(-2.0, 17.0, (20, 6))
    x[:, 3] = x[:, 1]           # two axles on one point
    x[:, 4] = x[:, 1] + 0.05    # and a third within the same element
    forces = rng.uniform(0.0, 1e5, (20, 6))
    i, wl, wr = beam.point_weights(x)
    field = deck.static_moment(deck.nodal_forces(i, wl, wr, forces))
    solve = beam.moment_matrix() @ np.linalg.inv(beam.stiffness_matrix())
    for b in range(len(x)):
        exact = solve @ beam.load_vector(x[b], forces[b])
        assert np.allclose(field[b], exact, rtol=0, atol=1e-9 * np.abs(exact).max())
    nodes, at_loads = deck.static_moment_at_loads(i, wl, wr, forces[..., None])
    assert np.allclose(at_loads[..., 0], np.take_along_axis(field, nodes, axis=1), rtol=1e-12)
    assert np.allclose(np.maximum(at_loads[..., 0].max(axis=1), 0), field.max(axis=1))


@pytest.mark.parametrize("moment_stencil", [3, 5])
def test_vehicle_envelope_is_the_loaded_nodes_maximum(moment_stencil):
    """The envelope's lines give, at any front position, the largest FD static moment of the
    vehicle's loads (to rounding: the lines come from two points of each interval), also with
    the vehicle partly on the span and axles in one element."""
    from vbigen.runtime.batched_deck import SineDeck
    from vbigen.runtime.bridge import beam_from_preset

    beam = beam_from_preset("paper-15", elements=40, moment_stencil=moment_stencil)
    deck = SineDeck(beam, 4)
    offsets, loads = np.array([0.0, 0.2, 3.5, 4.8]), np.array([3e4, 5e4, 8e4, 8e4])
    front = np.random.default_rng(2).uniform(-1.0, 21.0, 400)
    i, wl, wr = beam.point_weights(front[:, None] - offsets)
    _, moments = deck.static_moment_at_loads(i, wl, wr, np.broadcast_to(loads, i.shape)[..., None])
    expected = np.maximum(moments[..., 0].max(axis=1), 0.0)
    found = deck.envelope_maximum(deck.vehicle_envelope(offsets, loads), front)
    assert np.allclose(found, expected, rtol=0, atol=1e-12 * expected.max())


def test_static_peaks_bound_the_static_maxima():
    """The recorder's cheap bounds of a vehicle's largest static moment and deflection, the
    peaks of the interval of breakpoints that holds the front axle, are at least the exact FD
    maxima (at the loaded nodes, over every node) wherever the vehicle is, to the recorder's
    rounding margin (1e-12 of the bound), and 0 off the deck."""
    from vbigen.runtime.batched_deck import SineDeck
    from vbigen.runtime.bridge import beam_from_preset

    beam = beam_from_preset("paper-15", elements=40)
    deck = SineDeck(beam, 4)
    offsets, loads = np.array([0.0, 0.2, 3.5, 4.8]), np.array([3e4, 5e4, 8e4, 8e4])
    front = np.r_[np.random.default_rng(3).uniform(-1.0, 21.0, 400),
                  deck.breakpoints(offsets)]
    i, wl, wr = beam.point_weights(front[:, None] - offsets)
    forces = np.broadcast_to(loads, i.shape)
    _, moments = deck.static_moment_at_loads(i, wl, wr, forces[..., None])
    exact = np.maximum(np.stack([moments[..., 0].max(axis=1),
                                 deck.deflection_field(i, wl, wr, forces).max(axis=1)]), 0.0)
    bound = deck.peaks_at(deck.static_peaks(offsets, loads), front)
    assert (bound * (1 + 1e-12) >= exact).all()
    assert (bound[:, (front < 0) | (front > 15.0 + offsets[-1])] == 0.0).all()


def test_batched_needs_the_five_point_beam_stencil():
    case = case_from_dict({"bridge": {"preset": "paper-15", "elements": 20, "stencil": 7},
                           "vehicles": [{"model": "sprung-mass", "speed": 20.0}],
                           "solver": {"method": "batched", "steps_per_crossing": 100}})
    with pytest.raises(InputError) as error:
        simulate_batch([case])
    assert error.value.field == "cases[1].bridge.stencil"


@pytest.mark.parametrize("solver, field", [
    ({"method": "batched", "modes": 0}, "solver.modes"),
    ({"method": "batched", "modes": 20}, "solver.modes"),
    ({"method": "batched", "modes": 2.5}, "solver.modes"),
    ({"method": "reference", "modes": 4}, "solver.modes"),
    ({"adaptive_step": "yes"}, "solver.adaptive_step"),
    ({"adaptive_step": True, "dt": 1e-3}, "solver.adaptive_step"),
])
def test_bad_solver_keys_are_refused(solver, field):
    with pytest.raises(InputError) as error:
        case_from_dict({"bridge": {"preset": "paper-15", "elements": 20},
                        "vehicles": [{"model": "sprung-mass", "speed": 20.0}],
                        "solver": solver})
    assert error.value.field == field


def test_backends_are_named_and_numba_is_refused_where_missing(monkeypatch):
    """Checked on every machine, with or without Numba (its absence is pretended)."""
    case = case_from_dict({"bridge": {"preset": "paper-15", "elements": 20},
                           "vehicles": [{"model": "sprung-mass", "speed": 20.0}],
                           "solver": {"steps_per_crossing": 100}})
    with pytest.raises(InputError) as error:
        simulate_batch([case], backend="fortran")
    assert error.value.field == "backend" and "numpy, numba" in str(error.value)
    monkeypatch.setattr(batched_module.importlib.util, "find_spec", lambda name: None)
    assert batched_module.compiled_backend() == "numpy"
    with pytest.raises(InputError) as error:
        simulate_batch([case], backend="numba")
    assert "vbigen[fast]" in str(error.value)
