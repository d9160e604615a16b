"""`critical_speed` and `vbigen critical-speed`: against brute-force sweeps, the CasADi gradient
against finite differences of the same CasADi objective, the smooth objective against the
exact run it smooths, the search on several processes against one, refusals before any
simulation.

The known answers are fine sweeps (0.02 m/s) of coarse models (a 24-element 15 m beam, 200
steps per crossing) through the reference solver; the search checks its points by the batched
runtime with every mode, which agrees with it to 1e-8. The slow test is the paper's truck on
the paper's 15 m bridge against a 0.1 m/s sweep.
"""

import copy
import json
from types import SimpleNamespace

import numpy as np
import pytest
from vbigen.modelgen.errors import InputError
from vbigen.runtime.cli import main
from vbigen.runtime.critical import event, speed, variation
from vbigen.runtime.critical.objective import SmoothObjective, Stage
from vbigen.runtime.critical.variation import Varied
from vbigen.runtime.critical.workers import Workers, deal
from vbigen.runtime.simulate import as_case, simulate_many
from vbigen.runtime.studies.paper_compare import at_paper_point, table4_comparison

FINE_STEP_M_S = 0.02


def coarse_case(model="sprung-mass", road="smooth", congestion=False):
    vehicles = [{"model": model, "speed": 25.0}]
    if congestion:
        vehicles = [{"model": model, "speed": 10.0, "x0": 0.0},
                    {"model": model, "speed": 20.0, "x0": -20.0}]
    return {"bridge": {"preset": "paper-15", "elements": 24},
            "road": {"profile": road}, "vehicles": vehicles,
            "solver": {"scheme": "wilson", "steps_per_crossing": 200}}


def sweep(raw, vehicle, speeds, objective):
    cases = []
    for v in speeds:
        case = copy.deepcopy(raw)
        case["vehicles"][vehicle - 1]["speed"] = float(v)
        cases.append(case)
    return np.array([getattr(r, objective) for r in simulate_many(cases)])


# the two peaks of the sprung mass near 24.5 and 26.6 m/s; the truck's near 21.2 and 27.6 m/s
@pytest.mark.parametrize("model, road, v_min, v_max", [("sprung-mass", "smooth", 23.0, 28.0),
                                                       ("paper-truck", "sine", 20.0, 30.0)])
def test_critical_speed_matches_a_fine_sweep(model, road, v_min, v_max):
    raw = coarse_case(model, road)
    found = speed.critical_speed(raw, 1, v_min, v_max)
    speeds = np.arange(v_min, v_max + 1e-9, FINE_STEP_M_S)
    values = sweep(raw, 1, speeds, "daf")
    best = int(np.argmax(values))
    assert abs(found.cis - speeds[best]) <= FINE_STEP_M_S
    assert found.objective >= values[best] * (1 - 1e-3)
    # the sweep brackets the true maximum: between grid points it exceeds a grid value by at
    # most the curvature over half a step, far below 0.1 %
    assert found.objective <= values[best] * (1 + 1e-3)
    assert found.simulations < round((v_max - v_min) / 0.5) + 1
    assert len(found.local_maxima) >= 2  # both peaks bracketed
    assert found.gradient_evaluations > 0 and found.wall_s > 0
    assert 0 < found.cop < 1


@pytest.mark.parametrize("scheme, modes", [("wilson", None), ("wilson", 8), ("newmark", 8)])
def test_smooth_objective_is_the_batched_model(scheme, modes):
    """With the FD shapes J_p lies within log(nodes × steps)/p above the batched run's DAF at
    the same modes: every mode, or some and the others under the tyre forces of t_{n+1}."""
    raw = coarse_case("paper-truck", "sine")
    raw["solver"] |= {"scheme": scheme, "method": "batched"} | (
        {} if modes is None else {"modes": modes})
    case = as_case(raw)
    varied = (Varied("speed", 0, 20.0, 30.0),)
    for v in (21.3, 27.6):
        exact = variation.runs(case, (varied, [[v]]))[0]
        smooth = SmoothObjective(case, varied, [v], "daf", np.arange(23),
                                 exact.max_static_moment_n_m, modes=modes)
        sharpest = smooth.stages[-1].sharpness
        value, _ = smooth([v], sharpest)
        assert exact.daf * (1 - 1e-9) <= value <= exact.daf + smooth.excess(sharpest)


def test_the_exact_case_is_the_batched_runtime_with_every_mode():
    raw = coarse_case()
    raw["solver"] |= {"method": "batched", "modes": 5}
    case = variation.exact_case(as_case(raw))
    assert (case.method, case.modes) == ("batched", None)
    raw = coarse_case()
    raw["bridge"]["stencil"] = 7             # the batched runtime takes the 5-point stencil only
    case = as_case(raw)
    assert variation.exact_case(case) is case


class Peak:
    """A stand-in objective: J_p = 1 − (v − c_p)², its peak c_p moving as it sharpens; one
    evaluation gives every stage, as for ``SmoothObjective``."""

    stages = (Stage(1e3, 5, 1.0, 5e-2), Stage(1e4, 3, 0.25, 1e-2))
    peaks = {1e3: 24.0, 1e4: 24.1}

    def __init__(self):
        self.seen = set()

    def __call__(self, theta, sharpness):
        self.seen.add(float(theta[0]))
        peak = self.peaks[sharpness]
        return 1 - (theta[0] - peak) ** 2, np.array([-2 * (theta[0] - peak)])


def test_a_peak_below_the_floor_is_not_sharpened():
    free, floored = Peak(), Peak()
    assert speed.maximise_in_bracket(free, 23.0, 25.0, 23.3) == pytest.approx(24.1, abs=1e-3)
    assert speed.maximise_in_bracket(floored, 23.0, 25.0, 23.3,
                                     floor=1.5) == pytest.approx(24.0, abs=1e-3)
    assert len(floored.seen) < len(free.seen)


def label(shared, argument):
    if argument < 0:
        raise InputError("argument", argument, "a number ≥ 0")
    return f"{shared}:{argument}"


def test_workers_share_the_work_in_order():
    assert deal([0, 1, 2], 2) == [[0], [1, 2]]
    assert deal([0, 1, 2, 3], 3) == [[0], [1, 3], [2]]
    assert deal([0, 1, 2], 1) == [[0, 1, 2]]
    assert deal([0], 4) == [[0]]
    with Workers("case", 2) as pool:
        assert pool.map(label, list(range(5))) == [f"case:{i}" for i in range(5)]
        with pytest.raises(InputError) as refused:  # as raised in the worker
            pool.map(label, [1, -1])
        assert refused.value.field == "argument" and refused.value.value == -1


def test_the_search_on_two_processes_finds_what_one_finds():
    raw = coarse_case()
    one = speed.critical_speed(raw, 1, 23.0, 28.0, workers=1)
    two = speed.critical_speed(raw, 1, 23.0, 28.0, workers=2)
    assert two.cis == one.cis and two.objective == pytest.approx(one.objective, rel=1e-12)
    assert two.simulations == one.simulations


@pytest.mark.slow
def test_paper_truck_cis_is_as_good_as_a_fine_sweep():
    """The paper's truck on the paper's 15 m bridge, 30–60 m/s: within 0.01 % of the best of a
    0.1 m/s sweep around the CIS, with fewer simulations than the 0.5 m/s sweep."""
    raw = {"bridge": {"preset": "paper-15"}, "road": {"profile": "smooth"},
           "vehicles": [{"model": "paper-truck", "speed": 45.0}],
           "solver": {"scheme": "newmark", "steps_per_crossing": 4000, "method": "batched"}}
    found = speed.critical_speed(raw, 1, 30.0, 60.0)
    speeds = np.round(np.arange(round(found.cis, 1) - 1.5, round(found.cis, 1) + 1.51, 0.1), 9)
    values = sweep(raw, 1, speeds, "daf")
    assert found.objective >= values.max() * (1 - 1e-4)
    assert found.simulations < 61


def central_differences(objective, theta, sharpness, h):
    """(J(θ + h e_k) − J(θ − h e_k))/(2h) for each k."""
    out = []
    for k in range(len(theta)):
        step = np.zeros(len(theta))
        step[k] = h[k]
        plus, _ = objective(theta + step, sharpness)
        minus, _ = objective(theta - step, sharpness)
        out.append((plus - minus) / (2 * h[k]))
    return np.array(out)


@pytest.mark.parametrize("congestion", [False, True])
def test_casadi_gradient_matches_central_differences(congestion):
    raw = coarse_case("paper-truck", "sine", congestion)
    case = as_case(raw)
    if congestion:  # continuous shapes: the follower's speed and its spacing
        varied = (Varied("speed", 1, 15.0, 30.0), Varied("spacing", 1, 15.0, 25.0))
        theta, objective = np.array([21.3, 19.7]), "daf"
    else:           # the FD model's own shapes
        varied, theta, objective = (Varied("speed", 0, 20.0, 30.0),), np.array([24.3]), "daf"
    smooth = SmoothObjective(case, varied, theta, objective, np.arange(23), 1e6)
    assert smooth.exact_shapes is not congestion
    sharpness = smooth.stages[-1].sharpness
    value, gradient = smooth(theta, sharpness)
    h = np.full(len(theta), 1e-3)
    coarse = central_differences(smooth, theta, sharpness, 2 * h)
    fine = central_differences(smooth, theta, sharpness, h)
    # central differences err by (h²/6) J''' + ε|J|/h: the change between steps 2h and h
    # measures the first (3/4 of that at 2h, so 1/3 of it at h), ε = 1e-12 bounds the
    # rounding of a ~1000-step loop
    tolerance = np.abs(coarse - fine) + 1e-12 * abs(value) / h
    assert np.all(np.abs(gradient - fine) <= tolerance + 1e-9 * np.abs(gradient)), \
        (gradient, fine, tolerance)
    assert np.all(np.abs(gradient) > 10 * tolerance)  # a test that could fail


def no_simulation(*args, **kwargs):
    raise AssertionError("a simulation ran before the input was checked")


@pytest.mark.parametrize("vehicle, v_min, v_max, objective, field, words", [
    (0, 20.0, 25.0, "daf", "vehicle", ["[1, 1]"]),
    (2, 20.0, 25.0, "daf", "vehicle", ["[1, 1]"]),
    (True, 20.0, 25.0, "daf", "vehicle", ["[1, 1]"]),
    (1, 25.0, 25.0, "daf", "v_min, v_max", ["LOW < HIGH", "m/s"]),
    (1, 30.0, 20.0, "daf", "v_min, v_max", ["LOW < HIGH"]),
    (1, -5.0, 20.0, "daf", "v_min, v_max", ["positive"]),
    (1, 0.0, 20.0, "daf", "v_min, v_max", ["positive"]),
    (1, 20.0, float("inf"), "daf", "v_min, v_max", ["finite"]),
    (1, 20.0, 25.0, "max", "objective", ["daf_single"]),
])
def test_bad_bounds_are_refused_before_any_simulation(monkeypatch, vehicle, v_min, v_max,
                                                      objective, field, words):
    monkeypatch.setattr(variation, "simulate_many", no_simulation)
    with pytest.raises(InputError) as refused:
        speed.critical_speed(coarse_case(), vehicle, v_min, v_max, objective)
    assert refused.value.field == field
    message = str(refused.value)
    assert all(w in message for w in words), message
    assert repr(vehicle if field == "vehicle" else objective if field == "objective"
                else [v_min, v_max]) in message


def test_a_box_the_case_cannot_run_is_refused_before_any_simulation(monkeypatch):
    monkeypatch.setattr(variation, "simulate_many", no_simulation)
    raw = coarse_case(congestion=True)
    with pytest.raises(InputError) as refused:  # a follower starting beyond the 15 m span
        event.worst_event(raw, variation.parse_varied(as_case(raw), ["spacing:-20:10"]))
    assert refused.value.field == "varied" and "x0" in str(refused.value)
    with pytest.raises(InputError) as refused:
        variation.parse_varied(as_case(raw), ["spacing:1:5:10"])
    assert "vehicle ≥ 2" in str(refused.value)
    with pytest.raises(InputError) as refused:
        variation.parse_varied(as_case(raw), ["speed:3:5:10"])
    assert "[1, 2]" in str(refused.value)


def write_case(tmp_path, raw):
    lines = ["[bridge]", 'preset = "paper-15"', "elements = 24", "[road]", 'profile = "smooth"']
    for v in raw["vehicles"]:
        lines += ["[[vehicles]]", f'model = "{v["model"]}"', f'speed = {v["speed"]}',
                  f'x0 = {v.get("x0", 0.0)}']
    lines += ["[solver]", 'scheme = "wilson"', "steps_per_crossing = 200"]
    path = tmp_path / "case.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_cli_json_and_refusals(tmp_path, capsys):
    path = write_case(tmp_path, coarse_case())
    assert main(["critical-speed", str(path), "--vehicle", "1", "--range", "23", "28",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"cis", "objective", "cop", "local_maxima", "simulations", "gradient_evaluations",
            "wall_s"} <= set(out)
    assert 23 <= out["cis"] <= 28 and out["simulations"] < 11
    assert all(len(m) == 2 for m in out["local_maxima"])
    assert main(["critical-speed", str(path), "--vehicle", "1", "--range", "23", "28"]) == 0
    assert "CIS" in capsys.readouterr().out
    for argv, words in ((["--vehicle", "2", "--range", "23", "28"], ["--vehicle", "[1, 1]"]),
                        (["--vehicle", "1", "--range", "28", "23"], ["--range", "28.0"]),
                        (["--vehicle", "1"], ["--range"]),
                        (["--vary", "speed:1:20:30", "--vehicle", "1"], ["--vary"])):
        assert main(["critical-speed", str(path), *argv]) == 2
        err = capsys.readouterr().err
        assert all(w in err for w in words), err


def test_worst_event_in_a_box_beats_its_grid():
    raw = coarse_case(congestion=True)
    varied = variation.parse_varied(as_case(raw), ["speed:2:18:24", "spacing:16:24"])
    found = event.worst_event(raw, varied, points=4, starts=2)
    assert all(q.low <= x <= q.high for q, x in zip(varied, found.point, strict=True))
    assert found.objective >= found.grid_best[1]
    assert found.simulations == 16 + 2
    assert table4_comparison(as_case(raw), varied, found.point, found.result)[
        "comparable"] is False  # a 24-element beam is not a paper bridge
    summary = found.summary()
    assert set(summary["point"]) == {"speed:2", "spacing:2"}


def test_table4_comparison_reads_the_right_cell():
    case = as_case("examples/congestion-15m.toml")   # v2 = 10 m/s leads, follower 20 m behind
    fixed = table4_comparison(case, (Varied("speed", 1, 15.0, 35.0),), [23.5],
                              SimpleNamespace(daf_single=2.05))
    assert fixed["comparable"] and fixed["paper_daf_single"] == 2.027
    assert fixed["paper_v2"] == 10.0 and fixed["beats"]
    paper = at_paper_point(case, fixed).event.crossings
    assert [(c.speed_m_s, c.x0_m) for c in paper] == [(10.0, 0.0), (23.5, -20.0)]
    varied = (Varied("speed", 0, 5.0, 20.0), Varied("speed", 1, 15.0, 35.0))
    best_row = table4_comparison(case, varied, [12.0, 30.0], SimpleNamespace(daf_single=2.1))
    assert best_row["paper_daf_single"] == 2.208 and best_row["paper_v2"] == 20.0
    assert not best_row["beats"]
    off_grid = table4_comparison(case, (Varied("speed", 0, 11.0, 14.0),), [12.0],
                                 SimpleNamespace(daf_single=2.1))
    assert not off_grid["comparable"]


def test_cases_at_other_speeds_keep_the_case_rule():
    case = as_case({"bridge": {"preset": "paper-15"},
                    "vehicles": [{"model": "paper-truck", "speed": 20.0}]})
    moved = variation.with_motion(case, [40.0], [0.0])
    assert moved.dt_rule == case.dt_rule and moved.dt_s == pytest.approx(case.dt_s / 2)
    custom = as_case({"bridge": {"preset": "paper-15"}, "solver": {"travel_per_step": 0.015},
                      "vehicles": [{"model": "paper-truck", "speed": 20.0}]})
    moved = variation.with_motion(custom, [40.0], [0.0])
    assert moved.dt_s == pytest.approx(0.015 / 40.0) and moved.dt_rule == custom.dt_rule
    stepped = as_case(coarse_case())
    moved = variation.with_motion(stepped, [50.0], [0.0])
    assert moved.dt_rule == "200 steps per crossing"
    assert moved.dt_s == pytest.approx(stepped.dt_s * 25.0 / 50.0)
