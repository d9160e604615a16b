"""The figures of the speed goals, in one run: critical speed against sweeps, one crossing,
the paper study and its cost per scenario-step.

    python bench/speed.py [--skip-study] [--workers N]

1. ``vbigen critical-speed``'s search on the paper truck, ``paper-15``, smooth road, Newmark,
   4000 steps per crossing, 30–60 m/s, against the 0.5 m/s sweep and a 0.1 m/s sweep
   (``bench/critical_speed.py``'s smooth case): wall time, simulations, CIS, objective.
2. ``vbigen simulate`` of the built-in default case as a user runs it: a new interpreter each
   time (wall time including its start and imports, best of ``REPEATS`` after one run that
   leaves the bytecode cache, as an installed package has it, written), and the DAF and time
   of the automatic solver choice against the reference solver's, in this process.
3. ``vbigen study paper`` (the full grid, into a temporary directory): wall time, runs,
   scenario-steps and the worker time per scenario-step (running phase × workers /
   scenario-steps), with the NumPy step and, where Numba is installed, with the compiled step
   (the default there), and the ratio of their wall times.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from importlib.resources import files
from pathlib import Path

from critical_speed import bench as critical_speed_bench
from vbigen.runtime.batched import compiled_backend
from vbigen.runtime.simulate import as_case, simulate, simulate_many
from vbigen.runtime.studies.paper import WORKERS, run_study

REPEATS = 3


def one_crossing() -> None:
    command = [Path(sys.executable).parent / "vbigen", "simulate"]
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    walls = []
    for _ in range(REPEATS + 1):
        start = time.perf_counter()
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL, env=env)
        walls.append(time.perf_counter() - start)
    walls = walls[1:]  # the first writes the bytecode cache
    chosen = as_case(files("vbigen.runtime").joinpath("default_case.toml"))
    (automatic, automatic_s), (reference, reference_s) = (
        timed(chosen), timed(chosen.with_method("reference")))
    print(f"\nvbigen simulate (default case, {automatic.steps} steps): wall "
          f"{min(walls):.2f} s best of {REPEATS} ({', '.join(f'{w:.2f}' for w in walls)}), "
          f"solver {automatic.solver}; DAF {automatic.daf:.10f} against the reference's "
          f"{reference.daf:.10f}: {automatic.daf / reference.daf - 1:+.2e} relative; in this "
          f"process {automatic_s:.2f} s against the reference solver's {reference_s:.2f} s")


def timed(case):
    """``simulate(case)`` and its wall time (s)."""
    start = time.perf_counter()
    result = simulate(case)
    return result, time.perf_counter() - start


def study(workers: int) -> None:
    backends = ["numpy"] + (["numba"] if compiled_backend() == "numba" else [])
    timings, dafs = {}, {}
    for backend in backends:
        with tempfile.TemporaryDirectory() as scratch:
            done = run_study(scratch, quick=False, workers=workers, progress=False,
                             echo=lambda _text: None, backend=backend)
        t = timings[backend] = done.timing
        dafs[backend] = {row["run_id"]: row["daf"] for row in done.rows}
        per_step_us = t.simulate_s * t.workers / t.scenario_steps * 1e6
        print(f"\nvbigen study paper (full grid, {t.workers} workers, {backend} step): wall "
              f"{t.wall_s:.1f} s, {t.runs_total} runs, {t.scenario_steps} scenario-steps, "
              f"{per_step_us:.2f} µs of worker time per scenario-step")
    if len(timings) == 2:
        numpy_, numba_ = dafs["numpy"], dafs["numba"]
        largest = max(abs(numba_[key] / numpy_[key] - 1) for key in numpy_)
        print(f"the compiled study against the NumPy one, this run: "
              f"{timings['numpy'].wall_s / timings['numba'].wall_s:.2f}× less wall time; "
              f"largest relative DAF difference over the {len(numpy_)} runs {largest:.1e}")


def warm_up() -> None:
    """Compile the Numba backend (or load its cache) before anything is timed."""
    if compiled_backend() == "numba":
        case = as_case(files("vbigen.runtime").joinpath("default_case.toml"))
        simulate_many([case.with_method("batched")], midspan=False)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-study", action="store_true", help="leave out the study")
    parser.add_argument("--workers", type=int, default=WORKERS, help="the study's workers")
    args = parser.parse_args()
    warm_up()
    critical_speed_bench("smooth", full=False)
    one_crossing()
    if not args.skip_study:
        study(args.workers)


if __name__ == "__main__":
    main()
