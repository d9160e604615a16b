"""The house rules the code can be held to: arrows one way (no import circle; only the studies
and the command line import a study), the public surface of ``import vbigen``, and what the
commands users wait for import."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = {"modelgen": "vbigen.modelgen", "runtime": "vbigen.runtime",
            "generated": "vbigen.generated", "vbigen": "vbigen"}


def modules() -> dict[str, Path]:
    found = {}
    for folder, package in PACKAGES.items():
        for path in (ROOT / folder).rglob("*.py"):
            parts = [p for p in path.relative_to(ROOT / folder).with_suffix("").parts
                     if p != "__init__"]
            found[".".join([package, *parts])] = path
    return found


def imports() -> dict[str, set[str]]:
    """Each module's imports of other modules of the project (from-imports, at any depth)."""
    known = modules()
    edges = {name: set() for name in known}
    for name, path in known.items():
        base = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                prefix = base[:len(base) - node.level + 1] if node.level else []
                target = ".".join([*prefix, *([node.module] if node.module else [])])
                for candidate in (target, *(f"{target}.{a.name}" for a in node.names)):
                    if candidate in known and candidate != name:
                        edges[name].add(candidate)
    return edges


def test_no_import_circle():
    edges, state, circles = imports(), {}, []

    def visit(node, path):
        state[node] = "open"
        for nxt in sorted(edges[node]):
            if state.get(nxt) == "open":
                circles.append(path[path.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt, [*path, nxt])
        state[node] = "done"

    for node in sorted(edges):
        if node not in state:
            visit(node, [node])
    assert not circles, circles


def test_only_studies_and_the_cli_import_a_study():
    offenders = [name for name, targets in imports().items()
                 if any(t.startswith("vbigen.runtime.studies") for t in targets)
                 and not name.startswith("vbigen.runtime.studies")
                 and name != "vbigen.runtime.cli"]
    assert not offenders, offenders


def test_modelgen_never_imports_runtime():
    offenders = [name for name, targets in imports().items() if name.startswith(
        "vbigen.modelgen") and any(t.startswith("vbigen.runtime") for t in targets)]
    assert not offenders, offenders


@pytest.mark.parametrize("name", ["simulate", "simulate_many", "sweep", "critical_speed",
                                  "worst_event", "Case", "Vehicle", "Result", "InputError",
                                  "__version__"])
def test_the_public_names(name):
    import vbigen

    assert name in vbigen.__all__ and getattr(vbigen, name) is not None


def test_importing_vbigen_loads_nothing_heavy(tmp_path):
    code = ("import sys, vbigen; print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "{'numpy', 'sympy', 'casadi', 'scipy', 'distributed'}))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=tmp_path, check=True)
    assert done.stdout.strip() == "[]"


def test_the_default_simulation_imports_neither_sympy_nor_casadi_nor_scipy(tmp_path):
    """`vbigen simulate` of the built-in case runs on the committed modules alone: SymPy is for
    deriving a description, CasADi for the critical-speed search, SciPy for the factorised
    solvers and the modes of beams other than the simple span (its sine basis needs none)."""
    code = ("import sys\nfrom vbigen.runtime import cli\ncli.main(['simulate'])\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "{'sympy', 'casadi', 'scipy'}))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=tmp_path, check=True)
    assert done.stdout.splitlines()[-1] == "[]"
