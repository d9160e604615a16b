"""Wall time and peak memory of ``vbigen study paper``, in a table.

    python bench/study.py [--quick] [--out DIR] [--workers N]

Runs the study (the full grid unless ``--quick``) into DIR (a temporary directory by default)
and prints its runs, scenario-steps, wall time, simulations per second and peak resident
memory of the main process and of the largest worker (getrusage).
"""

from __future__ import annotations

import argparse
import tempfile

from vbigen.runtime.studies.paper import WORKERS, run_study


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", default=None)
    parser.add_argument("--workers", type=int, default=WORKERS)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        result = run_study(args.out or scratch, quick=args.quick, workers=args.workers,
                           progress=False, echo=lambda _text: None)
    t = result.timing
    print(f"{'grid':<6} {'runs':>6} {'scenario-steps':>15} {'wall (s)':>9} {'simulate (s)':>13} "
          f"{'sims/s':>7} {'main (MB)':>10} {'worker (MB)':>12}")
    print(f"{'quick' if args.quick else 'full':<6} {t.runs_total:>6} {t.scenario_steps:>15} "
          f"{t.wall_s:>9.1f} {t.simulate_s:>13.1f} {t.runs_per_s:>7.1f} "
          f"{t.peak_rss_main_kb / 1024:>10.0f} {t.peak_rss_worker_kb / 1024:>12.0f}")


if __name__ == "__main__":
    main()
