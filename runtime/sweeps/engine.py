"""Running a plan into an output folder: validate every run, cut chunks, run them on an
executor, store each as it finishes, and hand back the rows in the plan's order.

1. Every run's case is validated before anything runs or any file is touched; a refusal names
   the run (its labels) and the field.
2. The output folder is claimed (``outdir``, checked before the validation, changed only
   after it); with ``resume`` the finished runs in ``DIR/.runs`` are kept and only the rest
   run.
3. The runs left are cut into chunks (``chunking``) and mapped over the executor; each chunk's
   rows are written at once, atomically (``store``), by this process only.
4. Ctrl-C stops the executor and raises ``Interrupted`` (finished chunks are kept); any other
   failure leaves the finished chunks too.

Results do not depend on the executor, the number of workers or the chunking: a scenario's
arithmetic in the batched runtime does not depend on the others of its batch.
"""

from __future__ import annotations

import json
import math
import resource
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ...modelgen.errors import InputError
from .chunking import Item, chunks, estimated_time_s
from .outdir import OutputFolder
from .plan import Plan
from .store import RunStore, remove_partials


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during a plan: finished chunks are kept, ``--resume`` continues."""


@dataclass
class Timing:
    """Time and memory of one session (s, runs, KB)."""

    wall_s: float = 0.0
    simulate_s: float = 0.0
    runs_total: int = 0
    runs_this_session: int = 0
    runs_reused: int = 0
    scenario_steps: int = 0
    compute_s_all_sessions: float = 0.0
    peak_rss_main_kb: int = 0
    peak_rss_worker_kb: int = 0
    workers: int = 1
    backend: str = "numpy"   # the batched step's (``batched.BACKENDS``)
    started: float = field(default_factory=time.perf_counter)

    @property
    def runs_per_s(self) -> float:
        """Simulations per second of the time spent running them."""
        return self.runs_this_session / self.simulate_s if self.simulate_s > 0 else math.nan

    def finish(self) -> Timing:
        """Wall time since ``started`` and the main process's peak memory, as of now."""
        self.wall_s = time.perf_counter() - self.started
        self.peak_rss_main_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        return self


@dataclass
class Finished:
    """A plan's rows (labels and results, one per entry, in order), its kept histories and
    timing."""

    rows: list[dict]
    histories: dict[str, dict[str, np.ndarray]]
    timing: Timing
    store: RunStore
    files: list = field(default_factory=list)


@dataclass
class ChunkOutput:
    """What a worker returns: one result row per run, mid-span histories where asked."""

    chunk_id: str
    rows: list[dict]
    histories: dict[str, dict[str, np.ndarray]]
    wall_s: float
    scenario_steps: int
    peak_rss_kb: int = 0


def result_row(run_id: str, result, wall_s: float) -> dict:
    """The ``store.RUN_COLUMNS`` of one result."""
    from ..results import SUMMARY_FIELDS, effect_row

    summary = result.summary()  # tuples as lists, as a parquet row reads back
    return {"run_id": run_id, **{name: summary[name] for name in SUMMARY_FIELDS},
            **effect_row(result),
            "contact_losses": len(result.lost_contact),
            "lost_contact": json.dumps([vars(c) for c in result.lost_contact]),
            "warnings": json.dumps(list(result.warnings)), "wall_s": wall_s}


def execute_chunk(task: tuple[str, list[tuple[str, dict, bool]], str]) -> ChunkOutput:
    """Build the cases of one chunk and run them in one ``simulate_many`` call, on the
    task's backend of the batched step."""
    from ..case import case_from_dict
    from ..simulate import simulate_many

    chunk_id, runs, backend = task
    start = time.perf_counter()
    cases = [case_from_dict(case) for _, case, _ in runs]
    results = simulate_many(cases, batch_size=len(cases),
                            midspan=any(history for _, _, history in runs), backend=backend)
    wall = time.perf_counter() - start
    rows = [result_row(key, result, wall / len(runs))
            for (key, _, _), result in zip(runs, results, strict=True)]
    histories = {key: {k: np.array(v, float) for k, v in result.midspan.items()}
                 for (key, _, history), result in zip(runs, results, strict=True) if history}
    return ChunkOutput(chunk_id, rows, histories, wall, sum(r.steps for r in results),
                       resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)


def validate(plan: Plan, progress: bool = False) -> list[Item]:
    """Every run's case checked (``case_from_dict``) and what chunking needs of it."""
    from tqdm import tqdm

    from ..case import case_from_dict
    from ..simulate import structure_key

    items = []
    for index, run in enumerate(tqdm(plan, desc="validating", unit="run", disable=not progress,
                                     leave=False), start=1):
        try:
            case = case_from_dict(run.case)
        except InputError as error:
            where = ", ".join(f"{k} = {v!r}" for k, v in plan.labels_of(run.run_id).items())
            raise InputError(f"run {index} ({where}): {error.field}", error.value,
                             error.valid) from error
        items.append(Item(run.run_id, case.steps, structure_key(case),
                          case.method == "batched"))
    return items


def chunk_id(run_ids: list[str]) -> str:
    import hashlib

    return hashlib.sha256(",".join(run_ids).encode()).hexdigest()[:16]


def run_plan(plan: Plan, folder: OutputFolder, executor, *, progress: bool = True,
             echo: Callable[[str], None] = print, resume_hint: str = "",
             backend: str | None = None) -> Finished:
    """Run every run of ``plan`` not yet finished in ``folder`` on ``executor`` (module
    docstring); ``resume_hint`` is the command that continues after an interruption;
    ``backend`` the batched step's (``batched.BACKENDS``; by default the compiled one where
    Numba is installed)."""
    from tqdm import tqdm

    from ..batched import resolve_backend

    backend = resolve_backend(backend)
    timing = Timing(started=time.perf_counter(), backend=backend)
    folder.check()
    items = validate(plan, progress)
    folder.claim()
    store = RunStore(folder.path / ".runs")
    remove_partials(folder.path)
    finished, compute_s = store.finished({folder.path / name for name in folder.files})
    runs = list(plan)
    done = {run.run_id: finished[run.run_id] for run in runs if run.run_id in finished
            and (not run.history or store.history_path(run.run_id).exists())}
    todo_items = [i for i, run in enumerate(runs) if run.run_id not in done]
    cut = chunks([items[i] for i in todo_items])
    tasks = []
    for members in cut:
        chosen = [runs[todo_items[i]] for i in members]
        tasks.append((chunk_id([r.run_id for r in chosen]),
                      [(r.run_id, r.case, r.history) for r in chosen], backend))
    timing.runs_total, timing.runs_reused = len(plan), len(done)
    timing.workers = executor.workers
    estimate = sum(estimated_time_s([items[todo_items[i]] for i in c], backend) for c in cut)
    echo(f"{plan.name}: {len(plan)} runs, {len(done)} already finished in {store.directory}, "
         f"{len(todo_items)} to run in {len(tasks)} chunks on {executor.workers} worker(s), "
         f"roughly {_duration(estimate / max(1, min(executor.workers, len(tasks))))} on idle "
         "cores")
    bar = tqdm(total=len(plan), initial=len(done), unit="run", disable=not progress,
               desc=plan.name, smoothing=0.1)
    running = time.perf_counter()
    try:
        for _, output in executor.map(execute_chunk, tasks):
            store.save(output.chunk_id, output.rows, output.histories, output.wall_s,
                       folder.record)
            for row in output.rows:
                done[row["run_id"]] = row
            timing.runs_this_session += len(output.rows)
            timing.scenario_steps += output.scenario_steps
            timing.peak_rss_worker_kb = max(timing.peak_rss_worker_kb, output.peak_rss_kb)
            compute_s += output.wall_s
            bar.update(len(output.rows))
    except KeyboardInterrupt as interrupt:
        raise Interrupted(f"interrupted with {len(done)} of {len(plan)} runs finished, kept in "
                          f"{store.directory}; continue with `{resume_hint}`") from interrupt
    finally:
        bar.close()
    timing.simulate_s = time.perf_counter() - running
    timing.compute_s_all_sessions = compute_s
    rows = [{**labels, **done[key]} for key, labels in plan.entries]
    histories = {run.run_id: store.history(run.run_id) for run in runs if run.history}
    timing.finish()
    return Finished(rows, histories, timing, store)


def _duration(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.0f} min"
