"""Moving masses (eqs 4–5) in the coupled solvers: the crawl and light-mass limits, the
convective terms against an independent modal solution, the affine form the reference's step
uses, and `vbigen simulate`'s moving-force comparison."""

import json
import math

import numpy as np
import pytest
import scipy.integrate
from vbigen.runtime.bridge import PRESETS
from vbigen.runtime.case import case_from_dict
from vbigen.runtime.cli import main
from vbigen.runtime.coupling import CoupledSystem
from vbigen.runtime.simulate import simulate

MODELS = ("moving-mass", "moving-mass-convective")


def mass_case(model, mass_kg, speed_m_s, *, method="reference", elements=40, damping="mass",
              solver=None):
    return {"bridge": {"preset": "paper-15", "elements": elements, "damping": damping},
            "road": {"profile": "smooth"}, "solver": {"method": method, **(solver or {})},
            "vehicles": [{"model": model, "speed": speed_m_s, "params": {"mass": mass_kg}}]}


@pytest.mark.parametrize("model", MODELS)
def test_a_crawling_mass_gives_the_static_response(model):
    """At 0.5 m/s the response is quasi-static: what is dynamic is the free vibration the
    entry excites and the amplification of the load's own passage, both of the order of the
    speed parameter α = v/(2 f₁ L) against the static response (Frýba's moving-load series),
    so |DAF − 1| ≤ α; the mass's inertia adds nothing at a crawl (its acceleration vanishes
    with v)."""
    speed = 0.5
    beam = PRESETS["paper-15"]
    alpha = speed / (2 * beam.exact_frequencies_rad_s(1) / (2 * math.pi) * beam.span_m)
    result = simulate(mass_case(model, 150000.0, speed, method="newton"))
    assert abs(result.daf - 1) <= alpha


@pytest.mark.parametrize("model", MODELS)
def test_a_light_mass_is_a_moving_force(model):
    """A mass's inertia changes the response by about its share of the bridge's mass
    (m/μL = 2.4e-6 for 1 kg on paper-15), to first order: 1 kg gives the moving force's DAF
    within 1e-6 relative, and 100 kg a hundred times that difference (to 1 %: the second-order
    term is another m/μL smaller)."""
    force = simulate(mass_case("moving-force", 1.0, 40.0))
    light = simulate(mass_case(model, 1.0, 40.0))
    heavier = simulate(mass_case(model, 100.0, 40.0))
    difference = (light.daf - force.daf) / force.daf
    assert abs(difference) < 1e-6
    assert (heavier.daf - force.daf) / force.daf == pytest.approx(100 * difference, rel=1e-2)


def test_the_acceleration_at_a_load_is_affine_in_the_deck_accelerations():
    """``acceleration_weights`` G and a0 = a(ÿ = 0) give a = Gᵀÿ + a0 for any ÿ, with
    y = ỹ + βh²ÿ and ẏ = ỹ' + γhÿ (eqs 20–21), for an accelerating convective mass beside a
    vertical one (exact algebra: rounding only)."""
    raw = mass_case("moving-mass-convective", 5e4, 30.0, solver={"scheme": "wilson"})
    raw["vehicles"][0].update(x0=3.0, acceleration=2.0)
    raw["vehicles"].append({"model": "moving-mass", "speed": 20.0, "x0": 9.0})
    case = case_from_dict(raw)
    system = CoupledSystem(case.beam, case.event, case.scheme, case.dt_s, case.uplift)
    k = system.axles_at(0.17)
    rng = np.random.default_rng(4)
    y_p, yv_p, ya = rng.standard_normal((3, case.beam.elements - 1)) * 1e-3
    s, h = system.scheme, system.h_s
    direct = system.load_acceleration(y_p + s.beta * h * h * ya, yv_p + s.gamma * h * ya, ya, k)
    affine = system.acceleration_weights(k).T @ ya + system.load_acceleration(
        y_p, yv_p, np.zeros_like(ya), k)
    assert np.allclose(affine, direct, rtol=1e-12, atol=1e-12 * np.abs(direct).max())


def test_the_curvature_at_a_load_converges_with_the_mesh():
    """y'' at a point, from the moment stencil's nodal D2 y/Δx² interpolated like y, of
    y = sin(πx/L): −(π/L)² sin(πx/L) with an error O(Δx²), here the 3-point stencil's
    (πΔx/L)²/12 of it plus the interpolation's (1/8 of Δx² y'''' at worst), in the middle of
    an element on every mesh (so that both terms scale alike)."""
    errors = []
    for elements in (20, 40, 80):
        raw = mass_case("moving-mass-convective", 5e4, 30.0, elements=elements)
        case = case_from_dict(raw)
        system = CoupledSystem(case.beam, case.event, case.scheme, case.dt_s, case.uplift)
        L, x = case.beam.span_m, np.array([0.3 * case.beam.span_m + case.beam.dx_m / 2])
        y = np.sin(np.pi * case.beam.node_positions_m / L)
        curvature = system.sample(system.curvature_matrix @ y, case.beam.point_weights(x))
        exact = -(np.pi / L) ** 2 * np.sin(np.pi * x / L)
        errors.append(abs(curvature[0] - exact[0]) / abs(exact[0]))
        assert errors[-1] <= (np.pi / elements) ** 2 * (1 / 12 + 1 / 8)
    assert errors[1] / errors[0] == pytest.approx(0.25, abs=0.05)
    assert errors[2] / errors[1] == pytest.approx(0.25, abs=0.05)


def modal_midspan_deflection(mass_kg, speed_m_s, convective, modes, t_s):
    """An independent solution: the continuous simply supported beam (paper-15, undamped) in
    ``modes`` sine modes φ_j = sin(jπx/L), ω_j of eq 10, with a point mass at x = vt. With
    a = Σ_k φ_k q̈_k (+ 2v φ_k' q̇_k + v² φ_k'' q_k where convective),

        (μL/2)(q̈_j + ω_j² q_j) = −φ_j(x) m (g + a),

    the mass matrix (μL/2) I + m φφᵀ inverted by Sherman–Morrison, integrated by SciPy's
    DOP853; returns y(L/2) (m, upward) at the times t."""
    beam = PRESETS["paper-15"]
    L, mu, g = beam.span_m, beam.mass_per_length_kg_m, 9.81
    wave = np.arange(1, modes + 1) * np.pi / L
    omega2 = beam.exact_frequencies_rad_s(np.arange(1, modes + 1)) ** 2
    generalised = mu * L / 2

    def rhs(t, state):
        q, qv = state[:modes], state[modes:]
        x = speed_m_s * t
        phi = np.sin(wave * x) if x <= L else np.zeros(modes)
        force = -generalised * omega2 * q - mass_kg * g * phi
        if convective:
            force -= mass_kg * phi * (2 * speed_m_s * (wave * np.cos(wave * x)) @ qv
                                      - speed_m_s ** 2 * (wave ** 2 * phi) @ q)
        accel = (force - mass_kg * phi * (phi @ force) / (generalised + mass_kg * phi @ phi))
        return np.concatenate([qv, accel / generalised])

    solution = scipy.integrate.solve_ivp(rhs, (0.0, t_s[-1]), np.zeros(2 * modes),
                                         method="DOP853", t_eval=t_s, rtol=1e-10, atol=1e-14)
    return np.sin(wave * L / 2) @ solution.y[:modes]


def test_a_heavy_fast_mass_matches_the_modal_solution():
    """A 150 t mass (0.36 of the bridge's mass) at 60 m/s on paper-15, undamped: the FD
    mid-span deflection history against ``modal_midspan_deflection``, for both inertias, and
    the convective terms' share (convective − vertical) on its own.

    The tolerance is the discretisation's, measured: the FD solution on a mesh and step
    halved changes by d; with the curvature at the load only first order in Δx (y'' has a kink
    under a point load), the finer run's error is at most d (Richardson with order 1); the
    modal solution's truncation, first order in 1/modes for the vertical mass (its inertia
    couples every mode), is at most its change from 12 to 24 modes. Both are checked to be
    small against the response, so the comparison means something."""
    error, response = {}, {}
    for convective, model in ((False, "moving-mass"), (True, "moving-mass-convective")):
        runs = []
        for elements, steps in ((50, 1500), (100, 3000)):
            raw = mass_case(model, 150000.0, 60.0, elements=elements, damping="none",
                            method="newton", solver={"steps_per_crossing": steps,
                                                     "scheme": "newmark"})
            result = simulate(raw, keep_history=True)
            runs.append((result.history.t_s, result.midspan["deflection"]))
        t, fine = runs[1]
        modal, modal_coarse = (modal_midspan_deflection(150000.0, 60.0, convective, n, t)
                               for n in (24, 12))
        error[convective] = (np.abs(fine - np.interp(t, *runs[0])).max()
                             + np.abs(modal - modal_coarse).max())
        assert error[convective] < 0.01 * np.abs(fine).max()
        assert np.abs(fine - modal).max() <= error[convective]
        response[convective] = (fine, modal)
    extra_fd = response[True][0] - response[False][0]
    extra_modal = response[True][1] - response[False][1]
    assert np.abs(extra_modal).max() > 10 * (error[True] + error[False])  # to be seen
    assert np.abs(extra_fd - extra_modal).max() <= error[True] + error[False]


def test_simulate_prints_the_moving_force_daf_beside(tmp_path, capsys):
    """The issue's case: 150 t on paper-15 at 40 m/s from x0 = 0, smooth road."""
    path = tmp_path / "mass.toml"
    path.write_text('[bridge]\npreset = "paper-15"\n[road]\nprofile = "smooth"\n'
                    '[solver]\nmethod = "newton"\n[[vehicles]]\nmodel = "moving-mass"\n'
                    'speed = 40.0\nx0 = 0.0\nparams = { mass = 150000.0 }\n')
    assert main(["simulate", str(path)]) == 0
    text = capsys.readouterr().out
    assert "moving-force DAF of the same loads" in text
    assert main(["simulate", str(path), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    forces = simulate(case_from_dict({
        "bridge": {"preset": "paper-15"}, "road": {"profile": "smooth"},
        "solver": {"method": "newton"},
        "vehicles": [{"model": "moving-force", "speed": 40.0, "params": {"mass": 150000.0}}]}))
    assert summary["daf_moving_force"] == pytest.approx(forces.daf, rel=1e-12)
    assert summary["daf"] > summary["daf_moving_force"] + 0.05  # a heavy mass at speed
    assert summary["units"]["daf_moving_force"] == "1"


@pytest.mark.parametrize("model", MODELS)
def test_a_builtin_moving_mass_compares_with_its_committed_moving_force_variant(model):
    """The moving-force comparison of a built-in runs its committed variant (no SymPy in the
    run), which carries the built-in's parameters and its moving masses' weights."""
    import subprocess
    import sys

    code = ("import json, sys\nfrom vbigen.runtime.vehicles import load_vehicle\n"
            f"mass = load_vehicle({model!r}, {{'mass': 2e4}})\n"
            "forces = mass.without_inertia()\n"
            "print(json.dumps([forces.module.__name__, list(forces.static_axle_loads_n),"
            " list(mass.static_axle_loads_n), bool(forces.rigid_mass.any()),"
            " sorted({m.split('.')[0] for m in sys.modules} & {'sympy', 'casadi'})]))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True)
    module, forces, loads, inertial, heavy = json.loads(done.stdout)
    assert module == f"vbigen.generated.{model.replace('-', '_')}_as_forces"
    assert forces == loads and not inertial and heavy == []


def test_the_critical_speed_search_refuses_moving_masses():
    from vbigen.modelgen.errors import InputError
    from vbigen.runtime.critical.speed import critical_speed

    with pytest.raises(InputError, match=r"vehicles\[1\]\.model"):
        critical_speed(mass_case("moving-mass", 5e4, 30.0), 1, 20.0, 30.0)


@pytest.mark.parametrize("method", ["reference", "newton", "batched"])
def test_a_left_going_accelerating_mass_is_the_mirror_image(method):
    """A convective mass braking from the right support gives the mirror image of the same
    mass from the left: its velocity and acceleration change sign, the terms 2vẏ' and v̇y'
    with them (y' changes sign in the mirror), v²y'' not. The tolerance: x = L − s rounds to
    ulp(L), which moves the weights by about 1e-14 and the moments by far less than 1e-9."""
    results = {}
    for direction in ("right", "left"):
        raw = mass_case("moving-mass-convective", 80000.0, 25.0, method=method,
                        solver={"scheme": "newmark", "steps_per_crossing": 600})
        raw["vehicles"][0].update(x0=-3.0, acceleration=-4.0, direction=direction)
        results[direction] = simulate(raw)
    right, left = results["right"], results["left"]
    assert left.daf == pytest.approx(right.daf, rel=1e-9)
    assert left.cop == pytest.approx(1 - right.cop, abs=1e-12)
    assert left.t_max_s == right.t_max_s
