"""``vbigen study paper``: the paper's plan (``paper_plan``) run by the sweep engine, then its
Table 4, figures and report (``paper_report``).

Every finished chunk is written at once to ``DIR/.runs/`` (temporary name, then
``os.replace``), so an interrupted study resumes where it stopped (``--resume``) and no file is
ever half written; the outputs are built, again through temporary files, once every run is
finished. The folder is vbigen's own (``sweeps.outdir``): a folder of other files is refused
unless ``force``, and a resume must be of the same grid.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from ..sweeps.engine import Interrupted, run_plan
from ..sweeps.executors import InProcess, LocalPool
from ..sweeps.outdir import OutputFolder
from . import paper_report
from .paper_plan import build_plan
from .paper_results import StudyResult, table4

WORKERS = 2


def run_study(out: str | Path = "results", *, quick: bool = False, resume: bool = False,
              force: bool = False, workers: int = WORKERS, progress: bool = True,
              echo: Callable[[str], None] = print, backend: str | None = None) -> StudyResult:
    """Run (or resume) the paper study into ``out`` and write every output file; ``backend``
    the batched step's (``batched.BACKENDS``; by default the compiled one where Numba is
    installed).

    Ctrl-C stops the workers, keeps every finished chunk and raises ``Interrupted``; any
    other failure leaves the finished chunks too.
    """
    plan = build_plan(quick)
    folder = OutputFolder(out, "vbigen study paper", plan.options, resume=resume, force=force)
    executor = LocalPool(workers) if workers != 1 else InProcess()
    hint = f"vbigen study paper --out {out} {'--quick ' if quick else ''}--resume"
    with executor:
        finished = run_plan(plan, folder, executor, progress=progress, echo=echo,
                            resume_hint=hint, backend=backend)
    finished.timing.workers = workers
    result = StudyResult(folder.path, quick, finished.rows, table4(finished.rows),
                         finished.timing)
    try:
        result.files = paper_report.write_outputs(result, finished.histories, folder.record)
    except KeyboardInterrupt as interrupt:
        raise Interrupted(f"interrupted while writing the outputs (every run is kept); "
                          f"continue with `{hint}`") from interrupt
    echo(paper_report.summary(result))
    return result
