"""`vbigen study paper --quick`: the files it writes, Table 4, resuming after an interruption,
and quick cells against a direct `simulate()` of the same case.

The quick study takes about 15 s on two idle cores; the module runs it twice (once whole, once
interrupted and resumed) and three direct simulations, about 45 s in all.
"""

import csv
import json
import math

import pyarrow.parquet as pq
import pytest
from processes import kill_group, start, wait_for_chunks
from vbigen.runtime.cli import main
from vbigen.runtime.simulate import simulate
from vbigen.runtime.studies import paper, paper_data, paper_plan
from vbigen.runtime.sweeps import engine, store
from vbigen.runtime.sweeps.chunking import CHUNK_CASES
from vbigen.runtime.sweeps.plan import run_id

FIGURES = {f"fig{n:02d}.png" for n in range(6, 18)} | {"daf_vs_speed_aashto.png"}
OUTPUTS = {"runs.parquet", "histories.parquet", "table4.csv", "table4.md", "report.md"}
# batched and reference solvers agree to ~1e-10 on these cases (tests/runtime/test_batched.py)
SAME_CASE_RTOL = 1e-8
# the study's batched runs integrate MODES sine modes and let the rest follow statically: over
# the 44 sample cases of bench/study_convergence.py that moved daf_single by less than 5e-4
# against all modes (its table; the README quotes it)
MODE_TRUNCATION_RTOL = 5e-4


def quiet(_text):
    pass


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("quick")
    assert main(["study", "paper", "--quick", "--out", str(out)]) == 0
    return out


def same_results(a, b) -> bool:
    """runs.parquet of two folders equal in every column but the timing (``wall_s``)."""
    tables = [pq.read_table(folder / "runs.parquet") for folder in (a, b)]
    return tables[0].drop(["wall_s"]).equals(tables[1].drop(["wall_s"]), check_metadata=True)


def read_table4(out):
    with open(out / "table4.csv", newline="") as handle:
        reader = csv.DictReader(handle)
        return reader.fieldnames, list(reader)


def cell(rows, v2, profile, span):
    return next(r for r in rows if float(r["v2"]) == v2 and r["profile"] == profile
                and float(r["span"]) == span)


def test_quick_writes_every_output_and_no_partial_file(quick):
    assert OUTPUTS <= {p.name for p in quick.iterdir()}
    assert {p.name for p in (quick / "figures").iterdir()} == FIGURES
    for name in FIGURES:
        assert (quick / "figures" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(quick.rglob(".*.tmp"))
    report = (quick / "report.md").read_text()
    for heading in ("## Table 4", "## The 70 m bridge mass", "## AASHTO", "## Timings"):
        assert heading in report
    assert "peak memory" in report


def test_table4_has_56_plausible_rows_with_the_paper_beside(quick):
    columns, rows = read_table4(quick)
    assert columns == ["v2", "profile", "span", "daf_max", "v1_at_max", "cop", "paper_daf_max",
                       "paper_v1_at_max"]
    assert len(rows) == 56
    cells = {(float(r["v2"]), r["profile"], float(r["span"])) for r in rows}
    assert cells == {(v2, p, s) for v2 in (0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0)
                     for p in ("smooth", "sine") for s in (15.0, 25.0, 35.0, 70.0)}
    for r in rows:
        daf, cop, v1 = float(r["daf_max"]), float(r["cop"]), float(r["v1_at_max"])
        assert math.isfinite(daf) and 0.9 < daf < 3
        assert 0 < cop < 1
        assert v1 in paper_data.SPEEDS_M_S
        theirs = paper_data.PAPER_TABLE4[(float(r["v2"]), r["profile"])][float(r["span"])]
        assert (float(r["paper_daf_max"]), float(r["paper_v1_at_max"])) == theirs
        # one truck near 1-1.6, two trucks near 2 (Table 4's one-truck normalisation): a mixup
        # of daf and daf_single or of the trucks' roles would miss by far more than 15 %
        assert abs(daf / theirs[0] - 1) < 0.15


def test_runs_parquet_has_every_run_with_units(quick):
    table = pq.read_table(quick / "runs.parquet")
    plan = paper_plan.build_plan(quick=True)
    assert table.num_rows == len(plan)
    assert table.column("run_id").to_pylist() == list(plan.runs)
    units = json.loads(table.schema.metadata[b"units"])
    assert units["v1_m_s"] == "m/s" and units["max_moment_n_m"] == "N*m"
    assert table.schema.field("dt_s").metadata[b"unit"] == b"s"
    rows = table.to_pylist()
    for row in rows:
        assert run_id(plan.runs[row["run_id"]].case) == row["run_id"]
        assert 0.9 < row["daf"] < 3 and 0 < row["cop"] < 1 and row["steps"] > 100
    two = [r for r in rows if r["n_vehicles"] == 2]
    assert two and all(r["x0s_m"] == [0.0, -20.0] for r in two)
    # the same event's static maximum (two trucks) exceeds one truck's
    assert all(r["daf_single"] > r["daf"] for r in two)
    assert {r["damping_ratio"] for r in rows if "fig07" in r["study"]} == {0.015, 0.03, 0.05,
                                                                            0.07}
    assert {r["mass_kg_m"] for r in rows if "mass70" in r["study"]} == {35752.0}
    history = pq.read_table(quick / "histories.parquet")
    assert set(history.column("profile").to_pylist()) == {"smooth", "sine"}
    assert max(history.column("nbm").to_pylist()) > 0.9


def test_resume_after_an_interruption_gives_the_same_runs(quick, tmp_path, monkeypatch):
    """Ctrl-C after three chunks (raised where the main process stores them, so the two
    workers are running), then --resume: the same runs.parquet as the uninterrupted study."""
    out = tmp_path / "interrupted"
    saved = []
    real_save = store.RunStore.save

    def interrupt_after_three(runs, chunk_id, rows, histories, wall_s, record):
        if len(saved) == 3:
            raise KeyboardInterrupt
        saved.append(len(rows))
        return real_save(runs, chunk_id, rows, histories, wall_s, record)

    monkeypatch.setattr(store.RunStore, "save", interrupt_after_three)
    with pytest.raises(engine.Interrupted, match="--resume"):
        paper.run_study(out, quick=True, workers=2, progress=False, echo=quiet)
    assert len(list((out / ".runs").glob("chunk-*.parquet"))) == 3
    assert not (out / "runs.parquet").exists() and not list(out.rglob(".*.tmp"))
    monkeypatch.undo()
    result = paper.run_study(out, quick=True, resume=True, workers=2, progress=False,
                             echo=quiet)
    assert result.timing.runs_reused == sum(saved)
    assert result.timing.runs_this_session == len(result.rows) - sum(saved)
    assert same_results(out, quick)


@pytest.mark.slow
def test_a_killed_study_resumes(quick, tmp_path):
    """The CLI killed (SIGKILL to its process group) mid-study leaves only finished chunks."""
    out = tmp_path / "killed"
    process = start("study", "paper", "--quick", "--out", str(out))
    wait_for_chunks(process, out, 2)
    kill_group(process)
    assert not (out / "runs.parquet").exists()
    kept = len(list((out / ".runs").glob("chunk-*.parquet")))
    from vbigen.runtime.sweeps.chunking import chunks

    assert 2 <= kept < len(chunks(engine.validate(paper_plan.build_plan(quick=True))))
    assert main(["study", "paper", "--quick", "--resume", "--out", str(out)]) == 0
    assert same_results(out, quick)


def test_a_folder_of_other_files_is_refused_and_left_alone(tmp_path, capsys):
    """Nothing runs and nothing of the user's is touched; --force writes beside them."""
    (tmp_path / "report.md").write_text("the user's own report")
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "a.txt").write_text("keep me")
    assert main(["study", "paper", "--quick", "--out", str(tmp_path)]) == 2
    assert "--force" in capsys.readouterr().err
    assert sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*")) == \
        ["notes", "notes/a.txt", "report.md"]


def test_resume_refuses_a_folder_of_another_grid(quick, capsys):
    assert main(["study", "paper", "--resume", "--out", str(quick)]) == 2
    err = capsys.readouterr().err
    assert "--resume" in err and '"grid": "quick"' in err and '"grid": "full"' in err


def test_without_resume_only_the_manifest_files_are_removed(tmp_path, monkeypatch):
    """An earlier run's files go, a file the user added (with --force) stays."""
    from vbigen.runtime.sweeps.outdir import OutputFolder

    plan = paper_plan.build_plan(quick=True)
    earlier = OutputFolder(tmp_path, "vbigen study paper", plan.options)
    earlier.claim()
    (tmp_path / ".runs").mkdir()
    (tmp_path / ".runs" / "chunk-0000000000000000.parquet").write_bytes(b"an old chunk")
    (tmp_path / "report.md").write_text("old report")
    earlier.record([tmp_path / ".runs" / "chunk-0000000000000000.parquet",
                    tmp_path / "report.md"])
    (tmp_path / "mine.txt").write_text("the user's")

    def refuse(task):
        raise RuntimeError("stop before running")

    monkeypatch.setattr(engine, "execute_chunk", refuse)
    with pytest.raises(RuntimeError, match="stop before running"):
        paper.run_study(tmp_path, quick=True, force=True, workers=1, progress=False,
                        echo=quiet)
    assert not (tmp_path / "report.md").exists()
    assert not list((tmp_path / ".runs").glob("chunk-*"))
    assert (tmp_path / "mine.txt").read_text() == "the user's"


def test_the_printed_estimate_is_the_backends(tmp_path, monkeypatch):
    """Each backend of the batched step has a cost model, and the estimate printed before the
    full study runs is the chosen backend's: the compiled step's is the lesser."""
    from vbigen.runtime.batched import BACKENDS, compiled_backend
    from vbigen.runtime.sweeps.chunking import BATCH_COST_S

    assert set(BATCH_COST_S) == set(BACKENDS)
    if compiled_backend() != "numba":
        pytest.skip("the compiled step needs Numba")

    def refuse(task):
        raise RuntimeError("stop before running")

    monkeypatch.setattr(engine, "execute_chunk", refuse)
    estimates = {}
    for backend in BACKENDS:
        said = []
        with pytest.raises(RuntimeError, match="stop before running"):
            paper.run_study(tmp_path / backend, workers=1, progress=False, echo=said.append,
                            backend=backend)
        (line,) = [text for text in said if "roughly" in text]
        number, unit = line.split("roughly ")[1].split()[:2]
        estimates[backend] = float(number) * (60 if unit == "min" else 1)
    assert estimates["numba"] < estimates["numpy"]


@pytest.mark.parametrize("profile", ["smooth", "sine"])
def test_full_resolution_cells_equal_a_direct_simulation(quick, profile):
    """Quick keeps the paper's resolution for one truck on 15 m: its cells are those runs."""
    assert 15.0 in paper_data.QUICK_FULL_RESOLUTION["single"]
    _, rows = read_table4(quick)
    c = cell(rows, 0.0, profile, 15.0)
    case, _ = paper_plan.make_run(span_m=15.0, profile=profile, v1_m_s=float(c["v1_at_max"]))
    assert case["bridge"]["elements"] == 200
    case["solver"]["method"] = "reference"  # an independent solver, every mode integrated
    del case["solver"]["modes"]
    result = simulate(case)
    assert result.daf_single == pytest.approx(float(c["daf_max"]), rel=MODE_TRUNCATION_RTOL)
    assert abs(result.cop - float(c["cop"])) <= 1 / 200 + 1e-12


def test_coarse_cell_is_within_the_stated_tolerance_of_full_resolution(quick):
    """Congestion on 15 m is coarse in the quick grid: within QUICK_COARSE_TOLERANCE."""
    assert 15.0 not in paper_data.QUICK_FULL_RESOLUTION.get("congestion", ())
    _, rows = read_table4(quick)
    c = cell(rows, 10.0, "smooth", 15.0)
    case, _ = paper_plan.make_run(span_m=15.0, profile="smooth", v2_m_s=10.0,
                                  v1_m_s=float(c["v1_at_max"]))
    case["solver"]["method"] = "reference"
    del case["solver"]["modes"]
    full = simulate(case)
    assert full.daf_single == pytest.approx(float(c["daf_max"]),
                                            rel=paper_data.QUICK_COARSE_TOLERANCE)
    assert full.daf_single != pytest.approx(float(c["daf_max"]), rel=SAME_CASE_RTOL)


@pytest.mark.parametrize("argv, field", [
    (["study", "nonsense"], "STUDY"),
    (["study", "paper", "--workers", "0"], "--workers"),
])
def test_bad_options_are_refused(argv, field, capsys):
    assert main(argv) == 2
    assert field in capsys.readouterr().err


def test_an_output_path_that_is_a_file_is_refused(tmp_path, capsys):
    target = tmp_path / "a-file"
    target.write_text("")
    assert main(["study", "paper", "--quick", "--out", str(target)]) == 2
    assert "--out" in capsys.readouterr().err


def test_plan_has_the_paper_counts():
    """6664 single-truck and congestion runs, plus Fig 6, Fig 7's other ratios and the 70 m
    mass sweeps; every run once, chunks of one structure."""
    from vbigen.runtime.sweeps.chunking import chunks

    plan = paper_plan.build_plan()
    labels = [labels for _, labels in plan.entries]
    count = {s: sum(s in row["study"].split("+") for row in labels)
             for s in ("fig06", "fig07", "single", "congestion", "mass70")}
    assert count == {"fig06": 2, "fig07": 4 * 119, "single": 8 * 119,
                     "congestion": 6 * 8 * 119, "mass70": 2 * 119}
    assert count["single"] + count["congestion"] == 6664
    assert len(plan) == len(plan.entries) == 6664 + 2 + 3 * 119 + 2 * 119
    items = engine.validate(plan)
    cut = chunks(items)
    assert sorted(i for c in cut for i in c) == list(range(len(items)))
    for c in cut:
        assert len({items[i].structure for i in c}) == 1
        assert len(c) <= CHUNK_CASES


def test_an_output_folder_that_cannot_be_made_is_refused_with_its_cause(tmp_path, capsys):
    """A path under a file cannot become a folder: the refusal names it and why."""
    (tmp_path / "a-file").write_text("")
    assert main(["study", "paper", "--quick", "--out", str(tmp_path / "a-file" / "out")]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "a-file" in err and "Not a directory" in err


def test_a_full_disk_is_reported_with_the_path_and_leaves_no_partial_file(tmp_path, capsys,
                                                                          monkeypatch):
    """The first chunk cannot be written (ENOSPC): the message names the file and the cause;
    nothing half written stays, and the folder resumes once there is room."""
    import errno
    import os

    from vbigen.runtime.sweeps import store

    real = store.atomic_write

    def full(path, write):
        if path.name.startswith("chunk-"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        real(path, write)

    monkeypatch.setattr(store, "atomic_write", full)
    out = tmp_path / "full"
    assert main(["study", "paper", "--quick", "--workers", "1", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "No space left on device" in err and "chunk-" in err
    assert not list(out.rglob("*.tmp")) and not (out / "runs.parquet").exists()
    monkeypatch.undo()
    assert main(["study", "paper", "--quick", "--workers", "1", "--resume", "--out",
                 str(out)]) == 0
