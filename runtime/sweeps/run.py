"""``sweep()``: a sweep file (or its dict) run into an output folder, from Python or the CLI."""

from __future__ import annotations

import multiprocessing
from dataclasses import dataclass
from pathlib import Path

from .engine import Timing, run_plan
from .executors import executor_named
from .outdir import OutputFolder
from .outputs import write_sweep_outputs
from .sweepfile import Sweep, load_sweep, parse_sweep


@dataclass
class SweepResult:
    """A finished sweep: its rows (labels and results, one per grid point and sample, SI
    units as in ``runs.parquet``), the files written and the timing."""

    sweep: Sweep
    rows: list[dict]
    files: list[Path]
    timing: Timing
    out: Path


def sweep(definition: str | Path | dict, out: str | Path, *, workers: int | None = None,
          dask_local: int | None = None, scheduler: str | None = None, resume: bool = False,
          force: bool = False, progress: bool = False, echo=print,
          backend: str | None = None) -> SweepResult:
    """Run a sweep: a sweep file's path, or its contents as a dict (relative paths then from
    the current directory). Local processes by default (``workers``: all cores), or a Dask
    ``LocalCluster`` of ``dask_local`` workers, or the cluster at ``scheduler``.

    Every run's case is checked before any runs; ``resume`` keeps the finished runs of an
    earlier call with the same sweep; ``force`` writes into a folder that holds other files
    (never removing them); ``backend`` is the batched step's (``batched.BACKENDS``; by default
    the compiled one where Numba is installed).

    Worker processes import the calling script again, so a script calls this under
    ``if __name__ == "__main__":``; called while a worker imports it, it says so.
    """
    if getattr(multiprocessing.current_process(), "_inheriting", False):
        raise RuntimeError('vbigen.sweep() was called while a worker process imported the '
                           'script that starts it: call it under `if __name__ == "__main__":`')
    parsed = parse_sweep(definition, Path("."), "<dict>") if isinstance(definition, dict) \
        else load_sweep(definition)
    plan = parsed.plan()
    folder = OutputFolder(out, "vbigen sweep", plan.options, resume=resume, force=force)
    hint = (f"vbigen sweep {definition} --out {out} --resume" if not isinstance(definition, dict)
            else "sweep(..., resume=True)")
    with executor_named(workers=workers, dask_local=dask_local,
                        scheduler=scheduler) as executor:
        finished = run_plan(plan, folder, executor, progress=progress, echo=echo,
                            resume_hint=hint, backend=backend)
    files = write_sweep_outputs(folder.path, parsed, plan, finished, folder.record)
    return SweepResult(parsed, finished.rows, files, finished.timing, folder.path)
