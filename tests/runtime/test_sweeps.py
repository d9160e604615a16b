"""`vbigen sweep`: sweep files, designs, executors (local pool, a real Dask LocalCluster on
loopback), killed workers and drivers, resume, and every row against `simulate` of its case.

Results must not depend on the executor, the number of workers or the chunking: a scenario's
arithmetic in the batched runtime does not depend on the other scenarios of its batch, so the
rows are compared bit for bit (every column but ``wall_s``, the timing).
"""

import json
import math
import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from processes import kill_group, start, wait_for_chunks
from vbigen.modelgen.errors import InputError
from vbigen.runtime.cli import main
from vbigen.runtime.simulate import simulate, simulate_many
from vbigen.runtime.sweeps import executors
from vbigen.runtime.sweeps.engine import run_plan
from vbigen.runtime.sweeps.outdir import OutputFolder
from vbigen.runtime.sweeps.sweepfile import load_sweep, parse_sweep

BASE = """[bridge]
preset = "paper-15"
elements = 20
[[vehicles]]
model = "sprung-mass"
speed = 20.0
[solver]
scheme = "newmark"
steps_per_crossing = 100
method = "batched"
"""

GRID = """name = "presets-and-speeds"
base = "base.toml"
[[axes]]
key = "bridge.preset"
values = ["paper-15", "paper-25"]
[[axes]]
key = "vehicles[1].speed"
range = [10.0, 30.0, 10.0]
"""


def write(folder: Path, sweep: str = GRID, base: str = BASE) -> Path:
    (folder / "base.toml").write_text(base)
    (folder / "sweep.toml").write_text(sweep)
    return folder / "sweep.toml"


def rows(out: Path) -> list[dict]:
    return pq.read_table(out / "runs.parquet").drop(["wall_s"]).to_pylist()


@pytest.fixture(scope="module")
def grid(tmp_path_factory):
    folder = tmp_path_factory.mktemp("grid")
    sweep = write(folder)
    assert main(["sweep", str(sweep), "--out", str(folder / "w1"), "--workers", "1"]) == 0
    return folder, sweep


def test_grid_rows_equal_simulate_of_their_case(grid):
    folder, sweep = grid
    table = rows(folder / "w1")
    plan = load_sweep(sweep).plan()
    assert len(table) == 6 and [r["run_id"] for r in table] == [k for k, _ in plan.entries]
    assert {(r["bridge.preset"], r["vehicles[1].speed"]) for r in table} == {
        (p, v) for p in ("paper-15", "paper-25") for v in (10.0, 20.0, 30.0)}
    for row in table:  # bit for bit the library's run (its backend the sweep's) ...
        (result,) = simulate_many([plan.runs[row["run_id"]].case])
        alone = simulate(plan.runs[row["run_id"]].case)  # ... and one crossing's, NumPy's
        assert math.isclose(alone.daf, result.daf, rel_tol=1e-12) and alone.cop == result.cop
        assert row["daf"] == result.daf and row["cop"] == result.cop
        assert row["max_moment_n_m"] == result.max_moment_n_m and row["steps"] == result.steps
        assert row["max_deflection_m"] == result.max_deflection_m
        assert row["max_shear_n"] == list(result.max_shear_n)  # list<float64>, per support
        assert row["max_axle_force_n"] == list(result.max_axle_force_n)
    schema = pq.read_table(folder / "w1" / "runs.parquet").schema
    units = json.loads(schema.metadata[b"units"])
    assert units["vehicles[1].speed"] == "m/s" and units["max_moment_n_m"] == "N*m"
    assert units["max_acceleration_m_s2"] == "m/s^2" and units["daf_shear"] == "1"
    shear = schema.field("max_shear_n").type
    assert pa.types.is_list(shear) and pa.types.is_float64(shear.value_type)
    copy = load_sweep(folder / "w1" / "sweep.toml")  # the sweep as run, base inlined
    assert copy.plan().entries == plan.entries


def test_the_numpy_step_gives_the_rows_to_rounding(grid):
    """``--backend numpy`` (the default where Numba is missing) against the default run: the
    same runs, every number within 1e-12 of the largest of its column."""
    folder, sweep = grid
    out = folder / "numpy"
    assert main(["sweep", str(sweep), "--out", str(out), "--workers", "1",
                 "--backend", "numpy"]) == 0
    ours, theirs = rows(out), rows(folder / "w1")
    assert [r["run_id"] for r in ours] == [r["run_id"] for r in theirs]
    for key in ("daf", "max_moment_n_m", "max_deflection_m", "max_acceleration_m_s2"):
        scale = max(abs(r[key]) for r in theirs)
        assert all(abs(a[key] - b[key]) <= 1e-12 * scale for a, b in zip(ours, theirs, strict=True))
    assert [r["cop"] for r in ours] == [r["cop"] for r in theirs]


def test_an_unknown_backend_is_refused_before_any_run(grid, capsys):
    folder, sweep = grid
    out = folder / "fortran"
    assert main(["sweep", str(sweep), "--out", str(out), "--backend", "fortran"]) == 2
    assert "backend" in capsys.readouterr().err and not out.exists()


def test_two_workers_and_dask_give_the_same_rows(grid):
    folder, sweep = grid
    for option in (["--workers", "2"], ["--dask-local", "2"]):
        out = folder / option[0].strip("-")
        assert main(["sweep", str(sweep), "--out", str(out), *option]) == 0
        assert rows(out) == rows(folder / "w1")


def test_resume_keeps_finished_runs_and_refuses_another_sweep(grid, capsys):
    folder, sweep = grid
    assert main(["sweep", str(sweep), "--out", str(folder / "w1"), "--workers", "1",
                 "--resume"]) == 0
    assert "6 reused" in capsys.readouterr().out
    other = write(folder / "w1", GRID.replace("30.0, 10.0", "40.0, 10.0"))
    other.rename(folder / "other.toml")
    assert main(["sweep", str(folder / "other.toml"), "--out", str(folder / "w1"),
                 "--resume"]) == 2
    assert "--resume" in capsys.readouterr().err


def _kill_when_busy(busy_pid, killed: list) -> None:
    """In the background: SIGKILL the first worker ``busy_pid()`` names while its task runs."""
    def watch():
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            pid = busy_pid()
            if pid is not None:
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)
                return
            time.sleep(0.01)

    threading.Thread(target=watch, daemon=True).start()


class _KillAWorker(executors.DaskCluster):
    """A LocalCluster whose first busy worker is killed while its task runs."""

    killed: list = []

    def map(self, function, tasks):
        def busy_pid():
            busy = [w for w, keys in self.client.processing().items() if keys]
            return next(iter(self.client.run(os.getpid, workers=busy[:1]).values())) \
                if busy else None

        _kill_when_busy(busy_pid, self.killed)
        return super().map(function, tasks)


def test_a_killed_dask_worker_is_rescheduled(grid):
    folder, sweep = grid
    plan = load_sweep(sweep).plan()
    out = folder / "killed-worker"
    with _KillAWorker(local=2) as cluster:
        finished = run_plan(plan, OutputFolder(out, "test", plan.options), cluster,
                            progress=False, echo=lambda _: None)
    assert _KillAWorker.killed
    reference = {r["run_id"]: r for r in rows(folder / "w1")}
    for row in finished.rows:
        row.pop("wall_s")
        assert row == reference[row["run_id"]]


class _KillALocalWorker(executors.LocalPool):
    """A local pool one of whose workers is killed while tasks run."""

    killed: list = []

    def map(self, function, tasks):
        def busy_pid():
            pool = self.pool
            processes = list(getattr(pool, "_processes", None) or {})
            if processes and getattr(pool, "_pending_work_items", None):
                time.sleep(0.3)  # into the task
                return processes[0]
            return None

        _kill_when_busy(busy_pid, self.killed)
        return super().map(function, tasks)


def test_a_killed_local_worker_is_rescheduled(tmp_path):
    """Reference runs of a few seconds each, so that the kill lands in a running task."""
    sweep = write(tmp_path, base=BASE.replace('method = "batched"', 'method = "reference"')
                  .replace("steps_per_crossing = 100", "steps_per_crossing = 1500"))
    plan = load_sweep(sweep).plan()
    with executors.InProcess() as here:
        reference = run_plan(plan, OutputFolder(tmp_path / "here", "test", plan.options), here,
                             progress=False, echo=lambda _: None)
    with _KillALocalWorker(2) as pool:
        finished = run_plan(plan, OutputFolder(tmp_path / "killed", "test", plan.options),
                            pool, progress=False, echo=lambda _: None)
    assert _KillALocalWorker.killed
    for row, expected in zip(finished.rows, reference.rows, strict=True):
        row.pop("wall_s"), expected.pop("wall_s")
        assert row == expected


def test_a_killed_driver_resumes_to_the_same_rows(tmp_path, grid):
    """`vbigen sweep --dask-local 2` killed with its process group after its first chunk;
    --resume completes it: no run missing, none twice, the rows of an uninterrupted run."""
    folder, _ = grid
    sweep = write(tmp_path, GRID.replace("[10.0, 30.0, 10.0]", "[10.0, 30.0, 2.0]"),
                  BASE.replace('method = "batched"', 'method = "reference"'))
    out = tmp_path / "out"
    process = start("sweep", str(sweep), "--out", str(out), "--dask-local", "2")
    wait_for_chunks(process, out, 2)
    kill_group(process)
    assert not (out / "runs.parquet").exists()
    assert main(["sweep", str(sweep), "--out", str(out), "--dask-local", "2", "--resume"]) == 0
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "whole"), "--workers", "1"]) == 0
    resumed, whole = rows(out), rows(tmp_path / "whole")
    assert len({r["run_id"] for r in resumed}) == len(resumed) == 22
    assert resumed == whole


def test_a_killed_study_leaves_no_process_behind(tmp_path):
    """kill -9 of the main process alone: its fork server, workers and resource tracker end."""
    psutil = pytest.importorskip("psutil")
    out = tmp_path / "study"
    process = start("study", "paper", "--quick", "--out", str(out), session=False)
    wait_for_chunks(process, out, 1)
    children = psutil.Process(process.pid).children(recursive=True)
    assert len(children) >= 3  # fork server, resource tracker, two workers
    process.kill()
    process.wait()
    gone, alive = psutil.wait_procs(children, timeout=15)
    assert not alive, [p.cmdline() for p in alive]


# -- Monte Carlo ----------------------------------------------------------------------------

MONTE_CARLO = """name = "mc"
base = "base.toml"
[[axes]]
key = "vehicles[1].speed"
values = [15.0, 25.0]
[random]
samples = 5
seed = 7
[[random.draws]]
key = "vehicles[1].params.mass"
distribution = "normal"
mean = 5750.0
std = 500.0
[[random.draws]]
key = "bridge.damping_ratio"
distribution = "uniform"
low = 0.01
high = 0.05
"""


def test_monte_carlo_statistics_and_figure(tmp_path):
    sweep = write(tmp_path, MONTE_CARLO)
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--out", str(out), "--workers", "1"]) == 0
    table = rows(out)
    assert len(table) == 10 and {r["sample"] for r in table} == set(range(5))
    masses = [r["vehicles[1].params.mass"] for r in table if r["vehicles[1].speed"] == 15.0]
    assert masses == [r["vehicles[1].params.mass"] for r in table
                      if r["vehicles[1].speed"] == 25.0]  # the same draws at every grid point
    lines = (out / "statistics.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert header[:2] == ["vehicles[1].speed", "count"]
    for line in lines[1:]:
        stats = dict(zip(header, line.split(","), strict=True))
        dafs = [r["daf"] for r in table if r["vehicles[1].speed"] == float(stats[header[0]])]
        assert int(stats["count"]) == 5
        assert float(stats["daf_mean"]) == pytest.approx(np.mean(dafs), rel=1e-12)
        assert float(stats["daf_std"]) == pytest.approx(np.std(dafs, ddof=1), rel=1e-12)
        assert float(stats["daf_p05"]) <= float(stats["daf_p50"]) <= float(stats["daf_p95"]) \
            <= float(stats["daf_max"]) == max(dafs)
    assert (out / "figures" / "daf_vs_vehicles_1_speed.png").read_bytes()[:4] == b"\x89PNG"


def test_latin_hypercube_fills_every_stratum(tmp_path):
    """n draws, one in each of the n equal-probability strata of every variable."""
    sweep = parse_sweep({"base": {"bridge": {"preset": "paper-15"}, "vehicles": [
        {"model": "sprung-mass", "speed": 20.0}]}, "design": "lhs", "axes": [
        {"key": "vehicles[1].speed", "distribution": "uniform", "low": 10.0, "high": 30.0}],
        "random": {"samples": 20, "seed": 3}}, Path("."))
    speeds = [labels["vehicles[1].speed"] for _, labels in sweep.plan().entries]
    strata = sorted(int((v - 10.0) / 20.0 * 20) for v in speeds)
    assert strata == list(range(20))


def test_the_monte_carlo_example_is_the_documented_sweep():
    """examples/monte-carlo-iso-b.toml: ISO class B, 100 seeds × 11 speeds on paper-25."""
    example = load_sweep(Path(__file__).parents[2] / "examples" / "monte-carlo-iso-b.toml")
    assert example.runs == 1100
    assert example.base["road"]["profile"] == "iso8608" and example.base["road"]["class"] == "B"
    assert example.base["bridge"]["preset"] == "paper-25"
    assert [k for k, _ in example.variables] == ["road.seed"]
    assert len(example.grid) == 1 and len(example.grid[0][1]) == 11


# -- refusals -------------------------------------------------------------------------------

def sweep_dict(**changes):
    raw = {"base": {"bridge": {"preset": "paper-15"}, "vehicles": [
        {"model": "sprung-mass", "speed": 20.0}]},
        "axes": [{"key": "vehicles[1].speed", "values": [10.0, 20.0]}]}
    raw.update(changes)
    return raw


@pytest.mark.parametrize("changes, field", [
    ({"axes": [{"key": "vehicles[1].colour", "values": [1]}]}, "axes[1].key"),
    ({"axes": [{"key": "vehicles[3].speed", "values": [1.0]}]}, "axes[1].key"),
    ({"axes": [{"key": "bridge.width", "values": [1.0]}]}, "axes[1].key"),
    ({"axes": [{"key": "road..seed", "values": [1]}]}, "axes[1].key"),
    ({"axes": [{"key": 5, "values": [1]}]}, "axes[1].key"),
    ({"axes": [{"key": "vehicles[1].speed", "values": []}]}, "axes[1].values"),
    ({"axes": [{"key": "vehicles[1].speed", "values": [1.0, 1.0]}]}, "axes[1].values"),
    ({"axes": [{"key": "vehicles[1].speed", "range": [10.0, 20.0, 0.0]}]}, "axes[1].range"),
    ({"axes": [{"key": "vehicles[1].speed", "range": [20.0, 10.0, 1.0]}]}, "axes[1].range"),
    ({"axes": [{"key": "vehicles[1].speed", "range": [10.0, 20.0]}]}, "axes[1].range"),
    ({"axes": [{"key": "vehicles[1].speed"}]}, "axes[1]"),
    ({"axes": [{"key": "vehicles[1].speed", "values": [1.0], "range": [1.0, 2.0, 1.0]}]},
     "axes[1]"),
    ({"axes": [{"key": "vehicles[1].speed", "distribution": "normal", "mean": 1.0,
                "std": 1.0}]}, "axes[1].distribution"),
    ({"axes": [{"key": "vehicles[1].speed", "range": [0.0, 1e9, 1.0]}]}, "axes[1].range"),
    ({"axes": [{"key": "vehicles[1].speed", "range": [0.0, 1e4, 1.0]},
               {"key": "vehicles[1].x0", "range": [0.0, 1e4, 1.0]}]}, "axes[2].range"),
    ({"random": {"samples": 3, "draws": [{"key": "vehicles[1].x0", "distribution": "normal",
                                          "mean": -5.0, "std": -1.0}]}}, "random.draws[1].std"),
    ({"random": {"samples": 3, "draws": [{"key": "bridge.mass", "distribution": "lognormal",
                                          "mean": -1.0, "std": 1.0}]}}, "random.draws[1].mean"),
    ({"random": {"samples": 3, "draws": [{"key": "bridge.mass", "distribution": "uniform",
                                          "low": 2.0, "high": 1.0}]}}, "random.draws[1].high"),
    ({"random": {"samples": 3, "draws": [{"key": "bridge.mass", "distribution": "weibull"}]}},
     "random.draws[1].distribution"),
    ({"random": {"samples": 3, "draws": [{"key": "bridge.preset", "distribution": "choice",
                                          "values": ["paper-15"], "weights": [-1.0]}]}},
     "random.draws[1].weights"),
    ({"random": {"samples": 0, "draws": [{"key": "road.seed", "distribution": "seed"}]}},
     "random.samples"),
    ({"random": {"samples": 3}}, "random.samples"),
    ({"random": {"samples": 2, "seed": -1, "draws": [{"key": "road.seed",
                                                       "distribution": "seed"}]}},
     "random.seed"),
    ({"random": {"samples": 2, "draws": [{"key": "vehicles[1].speed",
                                          "distribution": "seed"}]}}, "random.draws[1].key"),
    ({"design": "sobol"}, "design"), ({"colour": "red"}, "sweep.colour"),
    ({"base": 5}, "base"), ({"base": {"bridge": {}}}, "base.vehicles"),
])
def test_bad_sweeps_are_refused_with_the_key(changes, field):
    with pytest.raises(InputError) as refusal:
        parse_sweep(sweep_dict(**changes), Path("."))
    assert refusal.value.field == field, str(refusal.value)


def test_a_bad_run_is_refused_before_any_runs(tmp_path, capsys):
    """A case refusal names the run's labels; nothing is written."""
    sweep = write(tmp_path, GRID.replace('values = ["paper-15", "paper-25"]',
                                         'values = ["paper-15", "paper-99"]'))
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "bridge.preset = 'paper-99'" in err and "run 4" in err
    assert not (tmp_path / "out").exists()


def test_statistics_need_no_draws_for_a_grid(grid):
    folder, _ = grid
    assert not (folder / "w1" / "statistics.csv").exists()
    assert {p.name for p in (folder / "w1" / "figures").iterdir()} == {
        "daf_vs_vehicles_1_speed.png"}
    assert math.isfinite(max(r["daf"] for r in rows(folder / "w1")))
