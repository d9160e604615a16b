"""The compiled batched solver (``batched_step_kernel`` and ``batched_deck_kernel``, Numba)
against the NumPy one it compiles.

Both run the same arithmetic in another order (the kernel sums scenario by scenario, and its
sums may be reassociated and fused), so they differ by rounding: a few ulps per operation,
carried forward without growth by the stable schemes, amplified where a stiff integrated mode
meets a long step (``agreement``). That bound holds relative to the scale of each kind of
number (its unit) in the run; a modelling difference (a term left out, a wrong index) moves
results by far more. Each scenario's arithmetic is its own in both, so
a scenario's results do not depend on its batch, bit for bit, in each backend.
"""

import importlib.util
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from profiles import examples
from test_batched import assert_same_results, batches
from vbigen.runtime import batched as batched_module
from vbigen.runtime import batched_step
from vbigen.runtime.batched import simulate_batch
from vbigen.runtime.case import case_from_dict
from vbigen.runtime.integrators import step_lengths
from vbigen.runtime.reference import ConvergenceError
from vbigen.runtime.results import SPAN_UNITS, SUPPORT_UNITS, UNITS

pytestmark = pytest.mark.skipif(importlib.util.find_spec("numba") is None,
                                reason="Numba is not installed (vbigen[fast])")

AGREEMENT = 1e-12
"""The issue's bound for a compiled backend: far above the rounding of a few thousand steps
(about 1e-15 of a field's scale), far below any modelling difference."""


def agreement(batch) -> float:
    """AGREEMENT, or more where a stiff integrated mode amplifies rounding: a mode's state
    [q, q̇, q̈] carries q̈ ≈ −ω² q, and the step adds βh² q̈ to q, so a rounding of q̈ moves q
    by ε β (ωh)² of itself (h = θΔt). With every mode of a stiff beam under a step set by the
    vehicle, (ωh)² reaches 10⁷ and the two backends' different orders of summation differ by
    more than 1e-12 in the mid-span history, each as right as the other."""
    worst = 0.0
    for case in batch:
        k = np.array(case.beam.modal_stiffness_n_per_m2)[:case.modes or None]
        omega = np.sqrt(k.max() / case.beam.mass_per_length_kg_m)
        h = case.scheme.theta * step_lengths(case.time_axis_s()).max()
        worst = max(worst, case.scheme.beta * (omega * h) ** 2)
    return max(AGREEMENT, np.finfo(float).eps * worst)


WHERE_ACCELERATION = ("max_acceleration_x", "t_max_acceleration_s")
"""Where and when the largest |acceleration| is: checked as a tie where they differ
(``assert_acceleration_ties``)."""


def numbers(summary: dict, leave_out=()):
    """(unit, value) of every number of a ``Result.summary``, the spans' and supports' too,
    but those named in ``leave_out``."""
    for name, value in summary.items():
        if name in leave_out:
            continue
        if name in ("spans", "supports"):
            units = SPAN_UNITS if name == "spans" else SUPPORT_UNITS
            for effect in value:
                yield from ((units[k], v) for k, v in effect.items() if k in units)
        elif name == "lost_contact":
            for loss in value:
                yield from ((UNITS.get(k, "1"), v) for k, v in loss.items())
        elif name in UNITS:
            yield from ((UNITS[name], v) for v in (value if isinstance(value, list)
                                                   else [value]))


def assert_agree(ours, theirs, bound=AGREEMENT, leave_out=()):
    """Every number of the two summaries within ``bound`` of the largest of its unit in the
    NumPy run (the axle forces' among them), but those named in ``leave_out``; the mid-span
    histories likewise."""
    for a, b in zip(ours, theirs, strict=True):
        mine, reference = (list(numbers(a.summary(), leave_out)),
                           list(numbers(b.summary(), leave_out)))
        assert [u for u, _ in mine] == [u for u, _ in reference]
        scale: dict = {}
        for unit, value in reference:
            if isinstance(value, float) and math.isfinite(value):
                scale[unit] = max(scale.get(unit, 0.0), abs(value))
        for (unit, x), (_, y) in zip(mine, reference, strict=True):
            if isinstance(y, float) and math.isfinite(y):
                assert abs(x - y) <= bound * scale[unit], (unit, x, y)
            else:
                assert x == y
        for key, history in b.midspan.items():
            assert np.allclose(a.midspan[key], history, rtol=0,
                               atol=bound * np.abs(history).max())


def numpy_run(batch, midspan):
    """The NumPy backend's results of ``batch`` and the |acceleration| field its maxima were
    sought in: |Σ_j Φ_j q̈_j| at every step and node, (S + 1, B, N − 1), with the grid's
    times (S + 1, B)."""
    kept = {}
    responses = batched_module._Recorder.responses

    def keep(recorder, bounds, t, live):
        kept["field"] = np.abs(recorder.acceleration @ recorder.deck.shapes)
        kept["t"] = t
        return responses(recorder, bounds, t, live)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(batched_module._Recorder, "responses", keep)
        results = simulate_batch(batch, midspan=midspan)
    return results, kept["field"], kept["t"]


def assert_acceleration_ties(batch, ours, theirs, field, t, bound):
    """Where and when the largest |acceleration| is: the NumPy run's, or a tie within
    ``bound`` of it in the NumPy run's own field. Two nodes or steps can hold the largest
    value to the last bit (a load midway between two nodes, say), and then each backend's
    order of summation picks either."""
    for b, (case, a, r) in enumerate(zip(batch, ours, theirs, strict=True)):
        if (a.max_acceleration_x, a.t_max_acceleration_s) == (r.max_acceleration_x,
                                                               r.t_max_acceleration_s):
            continue
        step = int(np.argmin(np.abs(t[:, b] - a.t_max_acceleration_s)))
        node = round(a.max_acceleration_x * case.beam.elements) - case.beam.layout.first
        assert t[step, b] == a.t_max_acceleration_s
        assert field[step, b, node] >= r.max_acceleration_m_s2 * (1 - bound)


@settings(max_examples=examples(10), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(batches())
def test_compiled_step_equals_the_numpy_step(batch):
    """With the mid-span histories (a watched node: the NumPy bounds) and without (on the
    simple span the compiled bounds)."""
    for midspan in (True, False):
        ours = simulate_batch(batch, backend="numba", midspan=midspan)
        theirs, field, t = numpy_run(batch, midspan)
        assert_agree(ours, theirs, agreement(batch), leave_out=WHERE_ACCELERATION)
        assert_acceleration_ties(batch, ours, theirs, field, t, agreement(batch))


@settings(max_examples=examples(4), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(batches())
def test_a_scenario_does_not_depend_on_its_batch_when_compiled(batch):
    together = simulate_batch(batch, backend="numba")
    for case, result in zip(batch, together, strict=True):
        assert_same_results([result], simulate_batch([case], backend="numba"))


@settings(max_examples=examples(3), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(batches())
def test_compiled_chunks_are_the_step_by_step_solver(batch):
    chunked = simulate_batch(batch, backend="numba")
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(batched_module, "COMPILED_CHUNK_ROWS", 1)
        assert_same_results(chunked, simulate_batch(batch, backend="numba"))


@pytest.mark.parametrize("model, params, scheme", [
    ("quarter-car", {"tyre_damping": 2e3}, "wilson"),  # rates: r' enters the tyre damper
    ("sprung-mass", {"damping": 0.0}, "newmark"),      # no rates: r alone
])
def test_sine_roads_read_in_the_compiled_step_are_numpys(model, params, scheme):
    """Where every profile is a sine or level, the compiled step reads r and r' itself
    (``batched._Roads.sines``): on the deck only and everywhere, a level road beside them,
    the vehicles from the left and from the right, with and without a tyre damper, at
    t_{n+θ} and t_{n+1} (Wilson-θ: apart)."""
    roads = [{"profile": "sine", "amplitude": 0.02, "wavelength": 3.0},
             {"profile": "sine", "amplitude": 0.01, "wavelength": 5.0, "extent": "everywhere"},
             {"profile": "smooth"}]
    batch = [case_from_dict({
        "bridge": {"preset": "paper-15", "elements": 30}, "road": road,
        "vehicles": [{"model": model, "speed": speed, "x0": -4.0, "direction": direction,
                      "params": params}],
        "solver": {"scheme": scheme, "steps_per_crossing": 300}})
        for road in roads for speed, direction in ((20.0, "right"), (13.0, "left"))]
    assert len(batched_module._Roads(batch).sines) == len(batch)  # the kernel reads them
    assert_agree(simulate_batch(batch, backend="numba"), simulate_batch(batch), agreement(batch))


def test_a_failed_step_is_reported_as_by_the_numpy_step(monkeypatch):
    """The same refusal, at the same time, scenario and axle."""
    monkeypatch.setattr(batched_step, "MAX_ACTIVE_SET_ITERATIONS", 1)
    case = case_from_dict({"bridge": {"preset": "paper-15", "elements": 30},
                           "road": {"profile": "sine", "amplitude": 0.03, "wavelength": 2.0},
                           "vehicles": [{"model": "sprung-mass", "speed": 25.0, "x0": -10.0}],
                           "solver": {"scheme": "newmark", "steps_per_crossing": 400}})
    messages = []
    for backend in ("numpy", "numba"):
        with pytest.raises(ConvergenceError) as failure:
            simulate_batch([case], backend=backend)
        messages.append(str(failure.value))
    assert messages[0] == messages[1]


@pytest.mark.parametrize("preset", ["paper-25", "two-span-25"])
def test_the_modes_at_the_axles_are_the_numpy_decks_bit_for_bit(preset):
    """Interpolation is elementwise arithmetic in the same order: the same numbers, on and off
    the deck, at nodes, supports and within their rounding margin."""
    from vbigen.runtime import batched_deck_kernel
    from vbigen.runtime.batched_deck import deck_for

    case = case_from_dict({"bridge": {"preset": preset, "elements": 40},
                           "vehicles": [{"model": "sprung-mass", "speed": 20.0}]})
    deck, span = deck_for(case.beam, 8), case.beam.span_m
    x = np.concatenate([np.linspace(-3.0, span + 3.0, 997), np.arange(41) * span / 40,
                        [span * (1 + 1e-10), -1e-10 * span, span * (1 + 1e-8)]])
    x = x.reshape(-1, 3)[:, None, :].repeat(2, axis=1)   # (points, scenarios, axles)
    for ours, theirs in zip(batched_deck_kernel.at_points(deck, x, True, True),
                            deck.at_points(x, True, True), strict=True):
        assert ours.shape == theirs.shape and np.array_equal(ours, theirs)


@pytest.mark.parametrize("preset", ["paper-25", "two-span-25"])
def test_the_axles_positions_and_point_weights_are_numpys_bit_for_bit(preset):
    """Both are elementwise arithmetic in the NumPy path's order: the same numbers for
    vehicles travelling either way, accelerating or not, on and off the deck, at nodes,
    supports and within their rounding margin."""
    from vbigen.runtime import batched_deck_kernel
    from vbigen.runtime.batched import _stack
    from vbigen.runtime.batched_deck import deck_for
    from vbigen.runtime.coupling import CoupledSystem

    vehicles = [{"model": "paper-truck", "speed": 17.0, "x0": -12.0, "acceleration": 1.5},
                {"model": "paper-truck", "speed": 11.0, "x0": -3.0, "direction": "left"}]
    case = case_from_dict({"bridge": {"preset": preset, "elements": 40},
                           "vehicles": vehicles})
    system = CoupledSystem(case.beam, case.event, case.scheme, case.dt_s, case.uplift)
    st = _stack([system], [case.time_axis_s()], deck_for(case.beam, 4))
    t = np.linspace(0.0, 6.0, 2001)
    b = np.zeros(len(t), int)
    ours = batched_deck_kernel.positions(t, b, st.front0, st.speed0, st.accel, st.offset,
                                         st.sign, st.span[:, 0])
    theirs = st.positions_m(t[:, None], b)
    assert np.array_equal(ours, theirs)
    beam, span = case.beam, case.beam.span_m
    x = np.concatenate([theirs.ravel(), np.arange(41) * span / 40,
                        [span * (1 + 1e-10), -1e-10 * span, span * (1 + 1e-8), -span]])
    x = x[:len(x) // 4 * 4].reshape(-1, 4)
    for mine, numpy_ in zip(batched_deck_kernel.weights_of(beam, x), beam.point_weights(x),
                            strict=True):
        assert mine.shape == numpy_.shape and np.array_equal(mine, numpy_)
