"""The batched solver's cost per scenario-step, this checkout against another, and the
compiled step (Numba) against NumPy's.

    python bench/step_cost.py [--old CHECKOUT] [--repeats N]

Two batches: the study's (the largest chunk of congestion runs on the 25 m bridge, as
``vbigen study paper`` cuts it: 5 modes, adaptive steps) and the default case
(``runtime/default_case.toml``) on the batched runtime with every mode, a batch of one. Each is
timed in a fresh subprocess (CPU time of ``simulate_batch`` after a warm-up run of one
scenario; without mid-span histories for the study's, as its chunks run), this checkout and
``--old`` (a source checkout, e.g. ``git worktree add /tmp/old main``) alternately, and the
table gives the best of ``--repeats`` per scenario-step, the default case's whole time, the
ratio old/new of the bests and the median of the rounds' own ratios ("paired", ``paired``).
Where Numba is installed, this checkout's batches also run with the compiled step
(``backend`` "numba", its compilation cached by a first run), and a second table gives its
cost against the NumPy step's, in the same rounds; where ``--old`` has the compiled step too,
a third table gives the old compiled step's cost against this one's.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
import tomllib
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent
BATCHES = ("study", "default")


def study_cases() -> list:
    """The largest chunk of the paper study's congestion runs on the 25 m bridge."""
    from vbigen.runtime.case import case_from_dict
    from vbigen.runtime.studies.paper_plan import build_plan
    from vbigen.runtime.sweeps.chunking import chunks
    from vbigen.runtime.sweeps.engine import validate

    plan = build_plan()
    labels = dict(plan.entries)
    runs, items = list(plan), validate(plan)
    chosen = [i for i, run in enumerate(runs) if labels[run.run_id]["span_m"] == 25.0
              and labels[run.run_id]["v2_m_s"] > 0]
    largest = max(chunks([items[i] for i in chosen]), key=len)
    return [case_from_dict(runs[chosen[i]].case) for i in largest]


def default_cases() -> list:
    """The default case on the batched runtime with every mode."""
    from vbigen.runtime.case import case_from_dict

    case = tomllib.loads((HERE / "runtime" / "default_case.toml").read_text())
    case["solver"]["method"] = "batched"
    return [case_from_dict(case)]


def measure(which: str, backend: str) -> dict:
    """CPU time of one ``simulate_batch`` of a batch (s) and its scenario-steps."""
    from vbigen.runtime.batched import simulate_batch

    cases, midspan = (study_cases(), False) if which == "study" else (default_cases(), True)
    options = {} if backend == "numpy" else {"backend": backend}  # older trees have NumPy's
    simulate_batch(cases[:1], **options)
    start = time.process_time()
    results = simulate_batch(cases, midspan=midspan, **options)
    return {"seconds": time.process_time() - start, "B": len(cases),
            "scenario_steps": sum(result.steps for result in results)}


def per_step_us(m: dict) -> float:
    """A ``measure``'s CPU time per scenario-step (µs)."""
    return m["seconds"] / m["scenario_steps"] * 1e6


def paired(measured: dict, which: str, first: str, second: str) -> float:
    """The median over the rounds of ``first``'s time over ``second``'s on batch ``which``,
    the two measured one after the other in each round: the VM's drift between rounds, often
    tens of per cent, cancels, which the ratio of the two bests does not do."""
    return statistics.median(a["seconds"] / b["seconds"] for a, b in zip(
        measured[(which, first)], measured[(which, second)], strict=True))


def run(checkout: Path, which: str, backend: str = "numpy") -> dict:
    """``measure`` in a subprocess on ``checkout``'s sources."""
    env = {**os.environ, "PYTHONPATH": str(checkout)}
    out = subprocess.run([sys.executable, __file__, "--measure", which, "--backend", backend],
                         env=env, check=True, capture_output=True, text=True,
                         cwd=checkout).stdout
    return json.loads(out.splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", type=Path, default=None)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--measure", choices=BATCHES, help=argparse.SUPPRESS)
    parser.add_argument("--backend", default="numpy", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.measure:
        print(json.dumps(measure(args.measure, args.backend)))
        return
    from vbigen.runtime.batched import compiled_backend

    trees = {"new": HERE, **({"old": args.old.resolve()} if args.old else {})}
    runs = [(name, tree, "numpy") for name, tree in trees.items()]
    if compiled_backend() == "numba":
        runs.append(("compiled", HERE, "numba"))
        run(HERE, "default", "numba")  # compiles, or loads the cache
        if args.old and (args.old / "runtime" / "batched_step_kernel.py").exists():
            runs.append(("old compiled", args.old.resolve(), "numba"))
            run(args.old.resolve(), "default", "numba")
    measured: dict = {}
    for _ in range(args.repeats):
        for which in BATCHES:
            for name, tree, backend in runs:  # alternately: all see the same machine
                measured.setdefault((which, name), []).append(run(tree, which, backend))
    best = {key: min(ms, key=lambda m: m["seconds"]) for key, ms in measured.items()}
    print(f"{'batch':>8} {'B':>4} {'scenario-steps':>15} {'old (µs)':>9} {'new (µs)':>9} "
          f"{'old (s)':>8} {'new (s)':>8} {'old/new':>8} {'paired':>7}")
    for which in BATCHES:
        new = best[(which, "new")]
        old = best.get((which, "old"))
        steps = new["scenario_steps"]

        def per_step(m):
            return f"{per_step_us(m):>9.2f}" if m else f"{'':>9}"

        def whole(m):
            return f"{m['seconds']:>8.3f}" if m else f"{'':>8}"

        ratio = (f"{old['seconds'] / new['seconds']:>8.2f} "
                 f"{paired(measured, which, 'old', 'new'):>7.2f}" if old else "")
        print(f"{which:>8} {new['B']:>4} {steps:>15} {per_step(old)} {per_step(new)} "
              f"{whole(old)} {whole(new)} {ratio}")
    if ("study", "compiled") not in best:
        print("\nNumba is not installed: no compiled step to compare (pip install .[fast])")
        return
    compare(measured, best, ("new", "compiled"), ("NumPy", "Numba"))
    if ("study", "old compiled") in best:
        compare(measured, best, ("old compiled", "compiled"), ("old Numba", "new Numba"))


def compare(measured: dict, best: dict, runs: tuple[str, str], heads: tuple[str, str]) -> None:
    """A table of the first of ``runs`` against the second (their columns headed ``heads``),
    per batch: each one's best per scenario-step and whole, the ratio of the bests and the
    ``paired`` ratio."""
    (first, second), (a, b) = runs, heads
    print(f"\n{'batch':>8} {a + ' (µs)':>15} {b + ' (µs)':>15} {a + ' (s)':>14} "
          f"{b + ' (s)':>14} {a + '/' + b:>20} {'paired':>7}")
    for which in BATCHES:
        x, y = best[(which, first)], best[(which, second)]
        print(f"{which:>8} {per_step_us(x):>15.2f} {per_step_us(y):>15.2f} "
              f"{x['seconds']:>14.3f} {y['seconds']:>14.3f} {x['seconds'] / y['seconds']:>20.2f} "
              f"{paired(measured, which, first, second):>7.2f}")


if __name__ == "__main__":
    main()
