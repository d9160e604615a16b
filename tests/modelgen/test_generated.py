"""Emission: the intermediate form, its structure hash, and the generated NumPy modules.

(a) the committed modules in generated/ are exactly what the generator writes today;
(b) the IR survives JSON and its hash sees the structure, not the values;
(c) a rendered module of a drawn vehicle evaluates to the SymPy expressions, over batches;
(d) the header names its source and hash and nothing that changes from run to run;
(e) a generated module needs NumPy alone.
"""

import ast
import copy
import dataclasses
import functools
import importlib.util
import itertools
import json
import re
import subprocess
import sys
import tomllib
from importlib.resources import files
from pathlib import Path

import numpy as np
import pytest
import sympy
from strategies import derived, given_vehicles, random_values, symbol_values
from vbigen.modelgen.builtin_models import MOVING_FORCE_SUFFIX
from vbigen.modelgen.description import builtin_names, load_description, parse_description
from vbigen.modelgen.ir import MATRICES, VECTORS, ModelIR, to_ir
from vbigen.modelgen.mechanics import derive, numeric, static_axle_loads
from vbigen.modelgen.render import generator_version, module_name, render_vehicle, write_module

REPO = Path(__file__).parents[2]
GENERATED = REPO / "generated"
EXAMPLE = REPO / "examples" / "three-axle-truck.toml"

# The module and mechanics.numeric evaluate the same expanded polynomials in float64 (NumPy)
# and at 15 digits (SymPy evalf), in different orders: a few ulps of the largest term.
ENTRY_RTOL = 1e-13
# Static loads: one solve each side on the same matrix, condition ≲ 1e4: ≲ cond·ε.
SOLVE_RTOL = 1e-12

_counter = itertools.count()


def committed_description(name: str):
    """The description of a committed module: a built-in, or a built-in's moving-force
    variant (``<name>-as-forces``)."""
    if name.endswith(MOVING_FORCE_SUFFIX):
        return load_description(name.removesuffix(MOVING_FORCE_SUFFIX)).as_moving_forces()
    return load_description(name)


COMMITTED = [variant for name in builtin_names() for variant in
             [name] + ([name + MOVING_FORCE_SUFFIX] if load_description(name).has_moving_masses
                       else [])]
"""The models of the committed modules: every built-in, and the built-ins' moving-force
variants (what ``without_inertia`` runs them as)."""


@functools.cache
def builtin_model(name: str):
    return derive(committed_description(name))


def builtin_ir(name: str) -> ModelIR:
    return to_ir(builtin_model(name))


@functools.cache
def _rendered(key: str) -> str:
    return render_vehicle(to_ir(derived(json.loads(key))))


def rendered(raw: dict) -> str:
    """The module text of a drawn vehicle (rendering parses the IR: ~0.1–1 s; cached)."""
    return _rendered(json.dumps(raw, sort_keys=True))


def import_path(path: Path):
    spec = importlib.util.spec_from_file_location(f"vbigen_test_{next(_counter)}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def raw_toml(path: Path | str) -> dict:
    return tomllib.loads(Path(path).read_text())


def builtin_raw(name: str) -> dict:
    return tomllib.loads(files("vbigen.modelgen.vehicles").joinpath(f"{name}.toml").read_text())


# --- (a) the committed modules ------------------------------------------------------------------


@pytest.mark.parametrize("name", COMMITTED)
def test_committed_module_is_what_the_generator_writes(name):
    path = GENERATED / f"{module_name(name)}.py"
    assert path.is_file(), f"{path} is missing: run `vbigen generate --builtins`"
    assert render_vehicle(builtin_ir(name)) == path.read_text(), (
        f"{path.relative_to(REPO)} is stale (the description, the derivation or the template "
        "changed): run `vbigen generate --builtins`")


def test_every_committed_vehicle_module_is_a_builtin():
    """No stale vehicle module of a description that is gone (generated/ also holds modules
    of other generators)."""
    vehicles = {p.stem for p in GENERATED.glob("*.py")
                if (ast.get_docstring(ast.parse(p.read_text())) or "").startswith(
                    "Vehicle model `")}
    assert vehicles == {module_name(n) for n in COMMITTED}


# --- (b) intermediate form and structure hash ----------------------------------------------------


@pytest.mark.parametrize("name", builtin_names())
def test_ir_json_round_trip_keeps_the_hash(name):
    ir = builtin_ir(name)
    text = ir.to_json()
    back = ModelIR.from_json(text)
    assert back == ir
    assert back.structure_hash == ir.structure_hash == json.loads(text)["structure_hash"]
    assert back.to_json() == text
    assert render_vehicle(back) == render_vehicle(ir)


def test_an_altered_ir_is_refused():
    data = json.loads(builtin_ir("quarter-car").to_json())
    data["matrices"]["mass_matrix"][0][0] = "2*sprung_mass"
    with pytest.raises(ValueError, match="altered"):
        ModelIR.from_json(json.dumps(data))
    data = json.loads(builtin_ir("quarter-car").to_json())
    data["format"] += 1
    with pytest.raises(ValueError, match="format version"):
        ModelIR.from_json(json.dumps(data))


def _ir(raw: dict, source: str = "test.toml") -> ModelIR:
    return to_ir(derive(parse_description(raw, source)))


@pytest.fixture(scope="module")
def example_raw() -> dict:
    return raw_toml(EXAMPLE)


@pytest.fixture(scope="module")
def example_ir(example_raw) -> ModelIR:
    return _ir(example_raw)


def test_hash_ignores_parameter_values(example_raw, example_ir):
    """A new mass is not a new model: other values (declared or plain numbers), another
    summary, another source: the same hash, and the same module but for the defaults it
    lists."""
    raw = copy.deepcopy(example_raw)
    raw["parameters"] = {k: v * 1.1 for k, v in raw["parameters"].items()}
    raw["summary"] = "a heavier truck"
    raw["axles"][0]["tyre_damping"] = 500.0          # a plain number was a default 0 before
    ir = _ir(raw, "other.toml")
    assert ir.defaults != example_ir.defaults
    assert ir.structure_hash == example_ir.structure_hash
    assert ir.structure() == example_ir.structure()
    assert render_vehicle(ir) != render_vehicle(example_ir)
    assert render_vehicle(dataclasses.replace(ir, summary=example_ir.summary,
                                              source=example_ir.source,
                                              defaults=example_ir.defaults)) == \
        render_vehicle(example_ir)


@pytest.mark.parametrize("change", [
    "tandem on the steer spring", "one damper fewer", "another name", "a parameter fewer",
    "another axle kind"])
def test_hash_changes_with_the_structure(example_raw, example_ir, change):
    raw = copy.deepcopy(example_raw)
    if change == "tandem on the steer spring":
        raw["suspensions"][2]["stiffness"] = "k_1"
    elif change == "one damper fewer":
        del raw["suspensions"][0]["damping"]          # a parameter of its own, steer_damping
    elif change == "another name":
        raw["name"] = "three-axle-lorry"
    elif change == "a parameter fewer":
        raw["suspensions"][1]["position"] = 1.0       # a plain number: tandem1_position
        del raw["parameters"]["x_2"]
    else:
        table = raw["axles"][2]
        del table["suspension"], table["unsprung_mass"]
        table.update(body="body", position="x_3", unsprung_mass="m_axle")
        raw["suspensions"].pop()
    assert _ir(raw).structure_hash != example_ir.structure_hash


@given_vehicles
def test_drawn_ir_json_round_trip_keeps_the_hash(case):
    ir = to_ir(derived(case[0]))
    back = ModelIR.from_json(ir.to_json())
    assert back == ir and back.structure_hash == ir.structure_hash


# --- (c) rendered modules evaluate to the SymPy expressions -----------------------------------


def check_module_against_sympy(module, model, values: np.ndarray) -> None:
    """Every function of ``module`` on the batch ``values`` (..., n) against mechanics."""
    shape = values.shape[:-1]
    assert tuple(module.PARAMETERS) == model.parameters
    assert tuple(module.DOFS) == model.dofs
    outputs = {key: getattr(module, key)(values) for key in MATRICES}
    loads = module.static_axle_loads(values)
    total = module.total_mass(values)
    for key, out in outputs.items():
        matrix = getattr(model, key)
        expected_shape = (matrix.rows,) if key in VECTORS else matrix.shape
        assert out.shape == shape + expected_shape, key
    assert loads.shape == shape + (len(model.description.axles),)
    assert total.shape == shape
    bounds = model.description.bounds
    assert module.BOUNDS == tuple((where, low, low_open, tuple(sorted(map(str, e.free_symbols))))
                                  for where, e, low, low_open in bounds)
    fields = module.bounded_fields(values)
    assert fields.shape == shape + (len(bounds),)
    for index in np.ndindex(*shape):
        at = symbol_values(model, values[index])
        for key, out in outputs.items():
            expected = numeric(getattr(model, key), at).reshape(out[index].shape)
            np.testing.assert_allclose(out[index], expected, rtol=ENTRY_RTOL,
                                       atol=ENTRY_RTOL * abs(expected).max(initial=0.0),
                                       err_msg=f"{key} at {index}")
        expected = numeric(sympy.Matrix([e for _, e, _, _ in bounds]), at)[:, 0]
        np.testing.assert_allclose(fields[index], expected, rtol=ENTRY_RTOL,
                                   err_msg=f"bounded fields at {index}")
        weight = float(model.total_mass.xreplace(at)) * values[index][-1]
        assert total[index] == pytest.approx(float(model.total_mass.xreplace(at)),
                                             rel=ENTRY_RTOL)
        np.testing.assert_allclose(loads[index], static_axle_loads(model, at), rtol=0,
                                   atol=SOLVE_RTOL * weight, err_msg=f"static loads at {index}")


@given_vehicles
def test_rendered_module_matches_the_sympy_expressions(case, tmp_path_factory):
    raw, rng_seed = case
    model = derived(raw)
    path = tmp_path_factory.mktemp("rendered") / f"{module_name(raw['name'])}.py"
    path.write_text(rendered(raw))
    module = import_path(path)
    rng = np.random.default_rng(rng_seed)
    for shape in ((4,), (2, 3)):
        check_module_against_sympy(module, model, random_values(model, rng, shape))
    single = random_values(model, rng)                  # no batch axis: shape (n,)
    assert module.mass_matrix(single).shape == (len(model.dofs),) * 2
    with pytest.raises(ValueError, match="params must have shape"):
        module.stiffness_matrix(single[:-1])


@pytest.mark.parametrize("name", ["paper-truck", "quarter-car", "sprung-mass", "moving-mass",
                                  "moving-mass-as-forces"])
def test_committed_module_matches_the_sympy_expressions(name):
    model = builtin_model(name)
    module = import_path(GENERATED / f"{module_name(name)}.py")
    values = random_values(model, np.random.default_rng(7), (2, 3))
    check_module_against_sympy(module, model, values)


def test_odd_parameter_names_render_and_evaluate(tmp_path):
    """Parameter names that are SymPy constants, SymPy's printed spelling of a function or
    the derivation's coordinate names elsewhere, or names of the module's own functions, are
    plain local variables (and the intermediate form reads them back as parameters)."""
    names = ["q0", "qdot0", "I", "S", "E", "N", "beta", "Abs", "mass_matrix", "total_mass"]
    raw = {"name": "odd", "parameters": dict(zip(names, [
        5e5, 1e4, 3e4, 1.5, 2.5, 1e6, 3.5e6, 12000.0, 600.0, 900.0], strict=True)),
        "bodies": [{"name": "body", "mass": "Abs", "pitch_inertia": "I"}],
        "suspensions": [
            {"name": "s1", "body": "body", "position": "-S", "stiffness": "q0",
             "damping": "qdot0"},
            {"name": "s2", "body": "body", "position": "E", "stiffness": "N"}],
        "axles": [
            {"name": "a1", "suspension": "s1", "unsprung_mass": "mass_matrix",
             "tyre_stiffness": "beta"},
            {"name": "a2", "suspension": "s2", "unsprung_mass": "total_mass",
             "tyre_stiffness": "beta"}]}
    model = derive(parse_description(raw))
    assert model.stiffness_matrix[0, 0] == sympy.Symbol("q0", real=True) + sympy.Symbol(
        "N", real=True)
    module = import_path(write_module(to_ir(model), tmp_path))
    check_module_against_sympy(module, model,
                               random_values(model, np.random.default_rng(3), (2, 3)))


# --- (d) the header ------------------------------------------------------------------------------

TIMESTAMP = re.compile(r"\d{4}-\d{2}-\d{2}|\b\d{1,2}:\d{2}\b|\bUTC\b|\bGMT\b|"
                       r"generated (on|at)\b", re.IGNORECASE)


def check_header(text: str, ir: ModelIR) -> None:
    docstring = ast.get_docstring(ast.parse(text))
    first = docstring.splitlines()
    assert first[0].startswith(f"Vehicle model `{ir.name}`")
    assert f"Generated by vbigen from {ir.source}." in docstring
    assert f"Structure hash {ir.structure_hash}, generator {generator_version()}." in docstring
    assert not TIMESTAMP.search(docstring.replace(ir.summary, "")), docstring
    constants = {n.targets[0].id: ast.literal_eval(n.value)
                 for n in ast.parse(text).body if isinstance(n, ast.Assign)
                 and isinstance(n.targets[0], ast.Name) and n.targets[0].id.isupper()}
    assert constants["STRUCTURE_HASH"] == ir.structure_hash
    assert constants["GENERATOR"] == generator_version()
    assert constants["NAME"] == ir.name
    assert constants["SUMMARY"] == ir.summary
    assert constants["DESCRIPTION_DIGEST"] == ir.description_digest
    assert set(constants) == {"NAME", "SUMMARY", "STRUCTURE_HASH", "GENERATOR",
                              "DESCRIPTION_DIGEST", "PARAMETERS", "DOFS", "AXLES", "AXLE_KINDS",
                              "AXLE_INERTIA", "DEFAULTS", "UNITS", "BOUNDS"}
    assert constants["DEFAULTS"] == ir.defaults and list(constants["DEFAULTS"]) == \
        list(ir.parameters)
    assert set(constants["UNITS"]) == set(ir.parameters) and constants["UNITS"]["g"] == "m/s^2"


@pytest.mark.parametrize("name", COMMITTED)
def test_committed_header_names_source_and_hash(name):
    check_header((GENERATED / f"{module_name(name)}.py").read_text(), builtin_ir(name))


def test_rendering_is_reproducible(example_ir):
    """No timestamp nor anything else that changes between runs: the same text twice, and
    the timestamp pattern does catch a date or a clock time."""
    text = render_vehicle(example_ir)
    assert text == render_vehicle(ModelIR.from_json(example_ir.to_json()))
    check_header(text, example_ir)
    assert example_ir.source == "test.toml"
    assert TIMESTAMP.search("Generated on 2026-12-13") and TIMESTAMP.search("at 19:37")


# --- (e) NumPy alone ------------------------------------------------------------------------------


def imported_modules(text: str) -> set[str]:
    tree = ast.parse(text)
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            names.add("." * node.level + (node.module or ""))
        elif isinstance(node, ast.Name) and node.id in {"__import__", "importlib", "exec",
                                                         "eval"}:
            names.add(node.id)
    return names


@pytest.mark.parametrize("name", COMMITTED)
def test_committed_module_imports_only_numpy(name):
    assert imported_modules((GENERATED / f"{module_name(name)}.py").read_text()) == {"numpy"}


@given_vehicles
def test_rendered_module_imports_only_numpy(case):
    assert imported_modules(rendered(case[0])) == {"numpy"}


@given_vehicles
def test_rendered_header_names_source_and_hash(case):
    check_header(rendered(case[0]), to_ir(derived(case[0])))


def test_committed_modules_load_without_the_generator():
    """In a fresh interpreter, executing every committed module pulls in neither SymPy, Jinja2,
    SciPy nor vbigen itself."""
    paths = [str(GENERATED / f"{module_name(n)}.py") for n in COMMITTED]
    script = (
        "import importlib.util, sys\n"
        f"for i, path in enumerate({paths!r}):\n"
        "    spec = importlib.util.spec_from_file_location(f'm{i}', path)\n"
        "    spec.loader.exec_module(importlib.util.module_from_spec(spec))\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
        "{'sympy', 'jinja2', 'scipy', 'vbigen', 'mpmath', 'casadi'})\n"
        "print(bad)\n")
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                            check=True, cwd=REPO.parent)
    assert result.stdout.strip() == "[]"


def test_generated_modules_carry_defaults_and_units():
    """A generated module can be used without its TOML: every parameter's default and its unit,
    read off the fields it stands in alone (the paper truck's Table 1 values)."""
    from vbigen.generated import paper_truck

    assert paper_truck.DEFAULTS["m_T"] == 4500.0 and paper_truck.UNITS["m_T"] == "kg"
    assert paper_truck.UNITS["I_T"] == "kg*m^2" and paper_truck.UNITS["b_1"] == "m"
    assert paper_truck.UNITS["k_t1"] == "N/m" and paper_truck.UNITS["c_1"] == "N*s/m"
    assert paper_truck.DEFAULTS["g"] == 9.81
    values = [paper_truck.DEFAULTS[name] for name in paper_truck.PARAMETERS]
    assert paper_truck.static_axle_loads(values).sum() == pytest.approx(40_000 * 9.81)
