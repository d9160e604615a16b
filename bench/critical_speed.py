"""The critical-speed optimiser against sweeps: CIS, objective, simulations and wall time.

    python bench/critical_speed.py [--full] [--only smooth,sine,congestion]

Cases: the paper truck alone on ``paper-15`` (Newmark, 4000 steps per crossing), smooth road
and the paper's sinusoid, its speed over 30–60 m/s (objective ``daf``); and
``examples/congestion-15m.toml`` with the follower's (vehicle 2) speed over 15–35 m/s
(objective ``daf_single``, Table 4's normalisation). For each, in one run: the optimiser
(``critical_speed``, on every core), the 0.5 m/s sweep of the paper's grid and a 0.1 m/s
sweep, both in one process through the batched runtime with every mode (``simulate_many``),
the reference solver's discrete model. The fine sweep covers ±1.5 m/s around the optimiser's
CIS and ±1 m/s around the 0.5 m/s sweep's best unless ``--full`` asks for the whole range.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time
from pathlib import Path

import numpy as np
from vbigen.runtime.critical.speed import critical_speed
from vbigen.runtime.critical.variation import Varied, case_at, exact_case
from vbigen.runtime.critical.workers import available_cores
from vbigen.runtime.simulate import as_case, simulate_many

ROOT = Path(__file__).resolve().parents[1]
TRUCK = {"bridge": {"preset": "paper-15"}, "vehicles": [{"model": "paper-truck", "speed": 45.0}],
         "solver": {"scheme": "newmark", "steps_per_crossing": 4000}}
SINE = {"profile": "sine", "amplitude": 0.01, "wavelength": 5.0, "extent": "bridge"}
CASES = {
    "smooth": ("paper-15 smooth, truck", {**TRUCK, "road": {"profile": "smooth"}}, 1,
               (30.0, 60.0), "daf"),
    "sine": ("paper-15 sine, truck", {**TRUCK, "road": SINE}, 1, (30.0, 60.0), "daf"),
    "congestion": ("congestion-15m, follower", str(ROOT / "examples/congestion-15m.toml"), 2,
                   (15.0, 35.0), "daf_single"),
}


@dataclasses.dataclass
class Row:
    method: str
    cis: float
    value: float
    simulations: int
    gradients: int | None
    wall_s: float
    note: str = ""


def run_sweep(case, vehicle: int, speeds, objective: str, method: str, note: str = "") -> Row:
    varied = (Varied("speed", vehicle - 1, float(speeds[0]), float(speeds[-1])),)
    start = time.perf_counter()
    results = simulate_many([case_at(exact_case(case), varied, [v]) for v in speeds])
    wall = time.perf_counter() - start
    values = np.array([getattr(r, objective) for r in results])
    best = int(np.argmax(values))
    return Row(method, float(speeds[best]), float(values[best]), len(speeds), None, wall, note)


def grid(low: float, high: float, step: float) -> np.ndarray:
    return low + step * np.arange(round((high - low) / step) + 1)


def bench(key: str, full: bool) -> list[Row]:
    label, raw, vehicle, (low, high), objective = CASES[key]
    case = as_case(raw)
    load = os.getloadavg()[0]  # what else runs here: the sweeps take one core, the search all
    found = critical_speed(case, vehicle, low, high, objective)
    rows = [Row("optimiser", found.cis, found.objective, found.simulations,
                found.gradient_evaluations, found.wall_s,
                "maxima " + ", ".join(f"{v:.2f}:{x:.4f}" for v, x in found.local_maxima))]
    coarse = run_sweep(case, vehicle, grid(low, high, 0.5), objective, "0.5 m/s sweep")
    rows.append(coarse)
    if full:
        fine = grid(low, high, 0.1)
        note = "whole range"
    else:
        windows = [(found.cis - 1.5, found.cis + 1.5), (coarse.cis - 1.0, coarse.cis + 1.0)]
        fine = np.unique(np.round(np.concatenate([
            grid(max(low, np.floor(a * 10) / 10), min(high, np.ceil(b * 10) / 10), 0.1)
            for a, b in windows]), 9))
        fine = fine[(fine >= low) & (fine <= high)]
        note = ("around the optimiser's CIS (±1.5) and the 0.5 m/s best (±1): "
                f"{fine.size} of the range's {round((high - low) / 0.1) + 1} speeds")
    rows.append(run_sweep(case, vehicle, fine, objective, "0.1 m/s sweep", note))
    print(f"\n{label}, vehicle {vehicle}, {low:g}-{high:g} m/s, objective {objective} (load "
          f"average {load:.2f} on {available_cores()} cores before the run)")
    print(f"{'method':<15} {'CIS (m/s)':>10} {objective:>11} {'sims':>5} {'grads':>6} "
          f"{'wall (s)':>9}  note")
    for r in rows:
        grads = "-" if r.gradients is None else str(r.gradients)
        print(f"{r.method:<15} {r.cis:>10.3f} {r.value:>11.6f} {r.simulations:>5} {grads:>6} "
              f"{r.wall_s:>9.1f}  {r.note}")
    fine_row = rows[-1]
    print(f"optimiser - 0.1 m/s sweep: CIS {rows[0].cis - fine_row.cis:+.3f} m/s, {objective} "
          f"{(rows[0].value / fine_row.value - 1) * 100:+.4f} %; optimiser - 0.5 m/s sweep: "
          f"{(rows[0].value / coarse.value - 1) * 100:+.4f} %, "
          f"{rows[0].simulations} against {coarse.simulations} simulations")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--full", action="store_true",
                        help="fine sweep over the whole range (slow)")
    parser.add_argument("--only", default=",".join(CASES),
                        help=f"comma-separated cases among {list(CASES)}")
    args = parser.parse_args()
    for key in args.only.split(","):
        bench(key.strip(), args.full)


if __name__ == "__main__":
    main()
