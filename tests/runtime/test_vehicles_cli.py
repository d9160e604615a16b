"""Vehicle models at run time (load_vehicle, parameter overrides, the description cache) and
the `vbigen generate` / `vbigen describe` commands."""

import importlib.util
import json
import shutil
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
import vbigen.modelgen.render
from vbigen.modelgen.builtin_models import builtin_text
from vbigen.modelgen.description import builtin_names, load_description
from vbigen.modelgen.errors import InputError
from vbigen.modelgen.mechanics import STANDARD_GRAVITY_M_S2
from vbigen.runtime import cli, vehicles
from vbigen.runtime.derived_vehicles import cache_directory, generated_module
from vbigen.runtime.vehicles import VehicleModel, load_vehicle

REPO = Path(__file__).parents[2]
EXAMPLE = REPO / "examples" / "three-axle-truck.toml"
# One linear solve per static-load vector on a matrix of condition ≲ 1e4: ≲ cond·ε ≈ 1e-12.
SOLVE_RTOL = 1e-12


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    """Every test gets an empty $VBIGEN_CACHE and forgets modules imported from a cache."""
    cache = tmp_path / "cache"
    monkeypatch.setenv("VBIGEN_CACHE", str(cache))
    for name in [m for m in sys.modules if m.startswith("vbigen_cache.")]:
        monkeypatch.delitem(sys.modules, name)
    return cache


# --- load_vehicle ---------------------------------------------------------------------------


@pytest.mark.parametrize("name", builtin_names())
def test_every_builtin_loads_from_its_committed_module(name, private_cache):
    vehicle = load_vehicle(name)
    assert vehicle.name == name
    assert vehicle.module.__name__ == f"vbigen.generated.{name.replace('-', '_')}"
    assert vehicle.module.NAME == name
    assert tuple(vehicle.parameters) == (*load_description(name).parameters, "g")
    assert vehicle.parameters["g"] == STANDARD_GRAVITY_M_S2
    loads = vehicle.static_axle_loads_n
    assert loads.shape == (len(vehicle.axles),) and np.all(loads > 0)
    assert loads.sum() == pytest.approx(vehicle.total_weight_n, rel=SOLVE_RTOL)
    assert vehicle.axle_offsets_m[0] == 0 and np.all(np.diff(vehicle.axle_offsets_m) >= 0)
    n = len(vehicle.dofs)
    assert vehicle.mass_matrix.shape == vehicle.stiffness_matrix.shape == (n, n)
    assert vehicle.wheel_map.shape == (len(vehicle.axles), n)
    frequencies = vehicle.natural_frequencies_hz
    assert frequencies.shape == (n,) and np.all(frequencies > 0)
    assert np.all(np.diff(frequencies) >= 0)
    assert not private_cache.exists()              # built-ins never touch the cache


@pytest.mark.parametrize("name", builtin_names())
def test_natural_frequencies_solve_the_generalised_eigenproblem(name):
    """ω² of K φ = ω² M φ, by the Cholesky reduction, as SciPy's generalised solver finds
    them: both backward stable, so they agree to rounding of the largest (M is well
    conditioned: its eigenvalues within a few decades)."""
    import scipy.linalg

    vehicle = load_vehicle(name)
    if not vehicle.dofs:
        return
    expected = np.sqrt(scipy.linalg.eigh(vehicle.stiffness_matrix, vehicle.mass_matrix,
                                         eigvals_only=True)) / (2 * np.pi)
    ours = vehicle.natural_frequencies_hz
    assert np.abs(ours - expected).max() <= 1e-9 * expected.max()


def test_rigid_contact_flags():
    assert load_vehicle("moving-force").rigid_contact.tolist() == [True]
    assert load_vehicle("moving-mass-convective").convective.tolist() == [True]
    assert load_vehicle("moving-mass").convective.tolist() == [False]
    assert load_vehicle("paper-truck").rigid_contact.tolist() == [False] * 5


def test_parameter_overrides_change_values_not_the_module():
    default = load_vehicle("paper-truck")
    lighter = load_vehicle("paper-truck", {"m_S": 20000.0, "k_t3": 3.0e6})
    assert lighter.module is default.module
    assert lighter.parameters["m_S"] == 20000.0 and default.parameters["m_S"] == 31450.0
    assert {k for k in default.parameters
            if default.parameters[k] != lighter.parameters[k]} == {"m_S", "k_t3"}
    assert lighter.mass_matrix[0, 0] == default.mass_matrix[0, 0] - 11450.0
    assert lighter.total_weight_n == pytest.approx(default.total_weight_n
                                                   - 11450.0 * STANDARD_GRAVITY_M_S2,
                                                   rel=1e-15)
    assert lighter.static_axle_loads_n.sum() == pytest.approx(lighter.total_weight_n,
                                                              rel=SOLVE_RTOL)
    again = default.with_parameters({"m_S": 20000.0, "k_t3": 3.0e6})
    np.testing.assert_array_equal(again.stiffness_matrix, lighter.stiffness_matrix)


def test_gravity_is_a_parameter_too():
    moon = load_vehicle("quarter-car", {"g": 1.62})
    assert moon.static_axle_loads_n.sum() == pytest.approx(4500.0 * 1.62, rel=SOLVE_RTOL)


@pytest.mark.parametrize(("params", "field", "words"), [
    ({"m_X": 1.0}, "model.params.m_X", "a parameter of paper-truck"),
    ({"m_S": "heavy"}, "model.params.m_S", "finite number"),
    ({"m_S": float("nan")}, "model.params.m_S", "finite number"),
    ({"g": 0.0}, "model.params.g", "(0, inf)"),
])
def test_bad_overrides_are_refused_naming_the_field(params, field, words):
    with pytest.raises(InputError) as refused:
        load_vehicle("paper-truck", params)
    assert refused.value.field == field
    assert words in refused.value.valid


def test_overrides_are_refused_under_the_field_the_caller_names():
    with pytest.raises(InputError) as refused:
        load_vehicle("quarter-car", {"spring": 1.0}, field="vehicles[1]")
    assert refused.value.field == "vehicles[1].params.spring"


@pytest.mark.parametrize(("model", "params", "words"), [
    # geometry has no range of its own: only the static loads catch a tipping truck
    ("paper-truck", {"b_5": 6.0}, "positive static load (axle axle1:"),   # behind the drive
    ("paper-truck", {"b_4": -1.0}, "positive static load (axle axle33:"),  # cg ahead of pin
])
def test_values_that_break_the_model_are_refused(model, params, words):
    with pytest.raises(InputError) as refused:
        load_vehicle(model, params, field="vehicles[0]")
    assert refused.value.field == "vehicles[0].params"     # the caller's key, and
    assert refused.value.value == params                    # the overrides that did it
    assert words in refused.value.valid


def test_overrides_keep_the_range_of_a_field_given_by_an_expression():
    """A field of several parameters: the refusal names the first overridden one by name."""
    vehicle = VehicleModel.from_dict({
        "name": "two-part", "parameters": {"m_total": 5000.0, "m_axle": 500.0},
        "bodies": [{"name": "body", "mass": "m_total - m_axle"}],
        "axles": [{"name": "axle", "body": "body", "position": 0.0, "unsprung_mass": "m_axle",
                   "tyre_stiffness": 1.0e6}]})
    assert vehicle.with_parameters({"m_total": 600.0}).mass_matrix.shape == (1, 1)
    for overrides, name in (({"m_total": 400.0}, "m_total"),
                            ({"m_total": 400.0, "m_axle": 500.0}, "m_axle")):
        with pytest.raises(InputError) as refused:
            vehicle.with_parameters(overrides)
        assert (refused.value.field, refused.value.value) == (f"params.{name}", overrides[name])
        assert refused.value.valid == "a value that keeps bodies[0].mass > 0 (it gives -100)"


def test_a_builtin_whose_description_changed_is_refused(monkeypatch):
    """A built-in runs on its committed module only while the module matches its text."""
    monkeypatch.setattr(vehicles, "builtin_text", lambda name: builtin_text(name) + "# edit\n")
    with pytest.raises(InputError) as refused:
        vehicles.committed_module("quarter-car")
    assert refused.value.field == "model quarter-car"
    assert refused.value.value == "vbigen.generated.quarter_car"
    assert "regenerate it with `vbigen generate`" in refused.value.valid


def test_unknown_models_are_refused():
    with pytest.raises(InputError) as refused:
        load_vehicle("paper-lorry")
    assert refused.value.field == "model"
    assert "a built-in model" in refused.value.valid


# --- description files and their cache --------------------------------------------------------


def _forget_cached_modules(monkeypatch):
    for name in [m for m in sys.modules if m.startswith("vbigen_cache.")]:
        monkeypatch.delitem(sys.modules, name)


def test_description_file_is_cached_by_its_intermediate_form(tmp_path, private_cache,
                                                             monkeypatch):
    """Rendered once per intermediate form (structure and values, which the module lists):
    found again in the cache by another process; another value is another module file of the
    same structure, another structure another structure hash."""
    renders = []
    render = vbigen.modelgen.render.render_vehicle
    monkeypatch.setattr(vbigen.modelgen.render, "render_vehicle",
                        lambda ir: renders.append((ir.structure_hash, ir.content_hash))
                        or render(ir))
    source = tmp_path / "truck.toml"
    shutil.copy(EXAMPLE, source)

    first = load_vehicle(source)
    assert len(renders) == 1
    assert cache_directory() == private_cache
    [cached] = private_cache.iterdir()
    structure, content = renders[0]
    assert cached.name.startswith(f"three_axle_truck_{content}") and cached.suffix == ".py"
    assert first.module.STRUCTURE_HASH == structure
    assert first.static_axle_loads_n.sum() == pytest.approx(first.total_weight_n,
                                                            rel=SOLVE_RTOL)
    text = cached.read_text()

    assert load_vehicle(source).module is first.module       # in one process: shared
    _forget_cached_modules(monkeypatch)                       # another process: only the file
    module = generated_module(load_description(source))
    assert len(renders) == 1                                  # not rendered again
    assert cached.read_text() == text and list(private_cache.iterdir()) == [cached]
    np.testing.assert_array_equal(module.stiffness_matrix(np.array(first.parameter_values)),
                                  first.stiffness_matrix)

    edited = source.read_text().replace("m_body = 20500.0", "m_body = 18000.0")
    assert edited != source.read_text()
    source.write_text(edited)                                 # another value, same structure
    lighter = load_vehicle(source)
    assert lighter.parameters["m_body"] == 18000.0 and lighter.module.DEFAULTS["m_body"] == 18000.0
    assert len(renders) == 2 and renders[1][0] == structure and renders[1][1] != content
    assert lighter.module.STRUCTURE_HASH == structure

    source.write_text(edited.replace('stiffness = "k_2"\ndamping = "c_s"\n\n[[axles]]',
                                     'stiffness = "k_1"\ndamping = "c_s"\n\n[[axles]]', 1))
    softer = load_vehicle(source)                             # another structure: new module
    assert len(renders) == 3 and renders[2][0] != structure
    assert len(list(private_cache.iterdir())) == 3
    assert softer.module.STRUCTURE_HASH == renders[2][0]
    assert softer.stiffness_matrix[0, 0] < lighter.stiffness_matrix[0, 0]   # k_1 < k_2


def test_the_same_file_name_elsewhere_is_another_vehicle(tmp_path, monkeypatch):
    """Two description files of one name in two directories, loaded by a relative path."""
    for directory, mass in (("a", "20500.0"), ("b", "15000.0")):
        (tmp_path / directory).mkdir()
        (tmp_path / directory / "truck.toml").write_text(
            EXAMPLE.read_text().replace("m_body = 20500.0", f"m_body = {mass}"))
    monkeypatch.chdir(tmp_path / "a")
    assert load_vehicle("truck.toml").parameters["m_body"] == 20500.0
    monkeypatch.chdir(tmp_path / "b")
    assert load_vehicle("truck.toml").parameters["m_body"] == 15000.0


def test_description_file_with_overrides(tmp_path):
    vehicle = load_vehicle(EXAMPLE, {"k_t": 3.0e6})
    assert vehicle.parameters["k_t"] == 3.0e6
    assert vehicle.static_axle_loads_n.sum() == pytest.approx(vehicle.total_weight_n,
                                                              rel=SOLVE_RTOL)


# --- the command line ---------------------------------------------------------------------------


def run(capsys, *argv) -> tuple[int, str, str]:
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_describe_json(capsys):
    code, out, err = run(capsys, "describe", "paper-truck", "--json")
    assert code == 0 and err == ""
    report = json.loads(out)
    assert set(report) == {"dofs", "natural_frequencies_hz", "static_axle_loads_n",
                           "total_weight_n", "axle_offsets_m"}
    assert report["dofs"] == ["tractor.y", "tractor.pitch", "semitrailer.pitch", "axle1.y",
                              "axle2.y", "axle31.y", "axle32.y", "axle33.y"]
    frequencies = report["natural_frequencies_hz"]
    assert len(frequencies) == 8 and frequencies == sorted(frequencies)
    np.testing.assert_allclose(frequencies[:2], [1.40, 1.60], rtol=0, atol=0.005)
    np.testing.assert_allclose(np.array(report["static_axle_loads_n"]) / 1e3,
                               [56.7, 117.0, 76.4, 72.9, 69.4], rtol=0, atol=0.05)
    assert report["total_weight_n"] == pytest.approx(40000 * STANDARD_GRAVITY_M_S2, rel=1e-15)
    assert sum(report["static_axle_loads_n"]) == pytest.approx(report["total_weight_n"],
                                                               rel=SOLVE_RTOL)
    np.testing.assert_allclose(report["axle_offsets_m"], [0.0, 3.0, 8.1, 9.2, 10.3], rtol=0,
                               atol=1e-12)


def test_describe_text(capsys):
    code, out, _ = run(capsys, "describe", "quarter-car")
    assert code == 0
    assert out.startswith("quarter-car: Quarter car")
    assert "degrees of freedom (2): body.y, wheel.y" in out
    assert "total weight: 44.15 kN" in out


def test_describe_a_rigid_contact_model(capsys):
    code, out, _ = run(capsys, "describe", "moving-force", "--json")
    assert code == 0
    report = json.loads(out)
    assert report["dofs"] == [] and report["natural_frequencies_hz"] == []
    assert report["static_axle_loads_n"] == [5750 * STANDARD_GRAVITY_M_S2]


def test_describe_an_unknown_model_fails_naming_it(capsys):
    code, out, err = run(capsys, "describe", "paper-lorry")
    assert code == 2 and out == ""
    assert err.startswith("vbigen: error: model = 'paper-lorry' is invalid")


def test_generate_writes_a_module_that_imports_and_evaluates(capsys, tmp_path):
    code, out, _ = run(capsys, "generate", str(EXAMPLE), "-o", str(tmp_path / "out"))
    assert code == 0
    path = tmp_path / "out" / "three_axle_truck.py"
    assert out.startswith(f"{path}  (three-axle-truck, 5 DOF, structure ")
    spec = importlib.util.spec_from_file_location("generated_three_axle_truck", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.NAME == "three-axle-truck"
    declared = tomllib.loads(EXAMPLE.read_text())["parameters"]
    defaults = {**declared, "axle1_tyre_damping": 0.0, "axle2_tyre_damping": 0.0,
                "axle3_tyre_damping": 0.0, "g": STANDARD_GRAVITY_M_S2}
    assert sorted(module.PARAMETERS) == sorted(defaults)
    values = [defaults[n] for n in module.PARAMETERS]
    loads = module.static_axle_loads(values)
    weight = module.total_mass(values) * STANDARD_GRAVITY_M_S2
    assert weight == pytest.approx((20500 + 3 * 900) * STANDARD_GRAVITY_M_S2, rel=1e-15)
    assert loads.shape == (3,) and np.all(loads > 0)
    assert loads.sum() == pytest.approx(weight, rel=SOLVE_RTOL)
    batch = module.static_axle_loads(np.array([values] * 4).reshape(2, 2, -1))
    assert batch.shape == (2, 2, 3)
    np.testing.assert_allclose(batch, np.broadcast_to(loads, (2, 2, 3)), rtol=SOLVE_RTOL)


def test_generate_needs_a_description(capsys):
    code, _, err = run(capsys, "generate")
    assert code == 2
    assert "DESCRIPTION = None is invalid" in err


def test_generate_refuses_an_invalid_description(capsys, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(EXAMPLE.read_text().replace('mass = "m_body"', 'mass = "m_bodyy"'))
    code, _, err = run(capsys, "generate", str(bad), "-o", str(tmp_path))
    assert code == 2
    assert "bodies[0].mass = 'm_bodyy' is invalid" in err
    assert not list(tmp_path.glob("*.py"))


@pytest.mark.parametrize("model, override, bound", [
    ("paper-truck", {"c_1": -1e4}, "suspensions[0].damping ≥ 0"),   # M, K stay definite
    ("paper-truck", {"I_S": -1.0}, "bodies[1].pitch_inertia > 0"),
    ("paper-truck", {"k_t3": 0.0}, "axles[2].tyre_stiffness > 0"),
    ("paper-truck", {"m_1": -1.0}, "axles[0].unsprung_mass > 0"),
    ("sprung-mass", {"stiffness": 0.0}, "axles[0].tyre_stiffness > 0"),
    ("quarter-car", {"sprung_mass": -10.0}, "bodies[0].mass > 0"),
    ("moving-force", {"mass": -1.0}, "axles[0].mass > 0"),
])
def test_overrides_keep_the_description_ranges(model, override, bound):
    """Overridden values are held to the ranges the description's fields were checked by."""
    with pytest.raises(InputError) as refusal:
        load_vehicle(model, override, field="vehicles[1].model")
    name = next(iter(override))
    assert refusal.value.field == f"vehicles[1].model.params.{name}"
    assert bound in refusal.value.valid
