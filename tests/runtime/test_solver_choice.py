"""``solver.method = "auto"``, the default: the batched runtime with every mode where it takes
the beam's stencils, the reference solver elsewhere and whenever the fields are kept."""

import pytest
from test_batched import STATIC, tolerance
from vbigen.modelgen.errors import InputError
from vbigen.runtime.case import case_from_dict
from vbigen.runtime.cli import main
from vbigen.runtime.simulate import simulate


def raw(**solver):
    return {"bridge": {"preset": "paper-15", "elements": 24},
            "road": {"profile": "sine", "amplitude": 0.01, "wavelength": 5.0},
            "vehicles": [{"model": "paper-truck", "speed": 22.0}],
            "solver": {"steps_per_crossing": 300, **solver}}


@pytest.mark.parametrize("solver", [{}, {"method": "auto"}])
def test_auto_runs_the_batched_runtime_with_every_mode(solver):
    case = case_from_dict(raw(**solver))
    assert (case.method, case.modes, case.method_chosen) == ("batched", None, True)
    chosen = simulate(case)
    reference = simulate(case_from_dict(raw(method="reference")))
    assert chosen.solver == "batched" and reference.solver == "reference"
    assert chosen.daf == pytest.approx(reference.daf, rel=tolerance(reference.steps))
    assert chosen.max_static_moment_n_m == pytest.approx(reference.max_static_moment_n_m,
                                                         rel=STATIC)
    assert chosen.cop == reference.cop


def test_auto_runs_the_reference_where_the_batched_runtime_cannot():
    seven = raw()
    seven["bridge"]["stencil"] = 7  # the batched moment fields need D4 = D2²
    assert case_from_dict(seven).method == "reference"


def test_auto_keeps_the_fields_on_the_reference_solver():
    result = simulate(raw(), keep_history=True)
    assert result.solver == "reference"
    assert result.history is not None and "moment_n_m" in result.fields


@pytest.mark.parametrize("method", ["reference", "newton", "batched"])
def test_a_named_solver_is_the_one_that_runs(method):
    case = case_from_dict(raw(method=method))
    assert (case.method, case.method_chosen) == (method, False)


def test_modes_without_the_batched_solver_named_are_refused():
    with pytest.raises(InputError) as refused:
        case_from_dict(raw(modes=5))
    assert refused.value.field == "solver.modes"


def test_the_command_says_the_solver_was_chosen(tmp_path, capsys):
    lines = ["[bridge]", 'preset = "paper-15"', "elements = 24", "[road]",
             'profile = "smooth"', "[[vehicles]]", 'model = "paper-truck"', "speed = 22.0",
             "[solver]", "steps_per_crossing = 300"]
    path = tmp_path / "case.toml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    assert main(["simulate", str(path)]) == 0
    assert "solver: batched with every mode (solver.method = auto" in capsys.readouterr().out


@pytest.mark.parametrize("method", ["batched", "reference"])
def test_progress_counts_every_step(method):
    done = []
    result = simulate(raw(method=method), progress=done.append)
    assert sum(done) == result.steps and len(done) > 1


def test_the_reference_runs_on_one_blas_thread_whether_or_not_scipy_was_loaded(tmp_path):
    """SciPy brings its own OpenBLAS and is imported lazily: a run in a fresh interpreter, where
    the reference solver loads it, gives the same numbers bit for bit as one after SciPy was
    loaded (the one-thread limit covers it; threaded BLAS sums in another order)."""
    import json
    import subprocess
    import sys

    import scipy.linalg  # noqa: F401  (loaded before the run here)

    case = raw(method="reference")
    case["bridge"] = {"preset": "paper-25"}
    code = ("import json, sys\nfrom vbigen.runtime.simulate import simulate\n"
            "assert 'scipy' not in sys.modules\n"
            f"r = simulate({case!r})\n"
            "print(json.dumps([r.max_moment_n_m, r.max_deflection_m]))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True, cwd=tmp_path)
    here = simulate(case)
    assert json.loads(done.stdout) == [here.max_moment_n_m, here.max_deflection_m]
