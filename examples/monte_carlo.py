"""Monte Carlo: DAF statistics of the paper truck over random ISO 8608 class B roads.

    python examples/monte_carlo.py [OUT]

Runs ``monte-carlo-iso-b.toml`` (100 random roads × 11 speeds on the paper's 25 m bridge, on
every core) into OUT (default ``mc-iso-b``) and prints its ``statistics.csv``: per speed the
mean, spread and 95th percentile of the DAF. ``OUT/figures/`` holds the DAF against speed with
its p05–p95 band.
"""

import sys
from pathlib import Path

import vbigen

if __name__ == "__main__":  # the worker processes import this script again
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "mc-iso-b")
    done = vbigen.sweep(Path(__file__).parent / "monte-carlo-iso-b.toml", out)
    print((out / "statistics.csv").read_text())
    print(f"{len(done.rows)} runs in {done.timing.wall_s:.0f} s; figures in {out / 'figures'}")
