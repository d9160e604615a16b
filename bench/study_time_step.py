"""How far the paper study's DAF moves with the time step: the evidence behind
``TRAVEL_PER_STEP_M`` and ``MEASURED_DT_DEVIATION_PCT`` in ``runtime/studies/paper.py``.

    python bench/study_time_step.py

Runs the sample cases at the paper's meshes with 3.75 mm of travel of the fastest vehicle per
step (the reference) and with 7.5, 15, 22.5 and 30 mm, through ``simulate_many``, and prints
the largest |DAF change| for each (about 10 minutes on two idle cores).
"""

from __future__ import annotations

import time

from vbigen.runtime.simulate import simulate_many
from vbigen.runtime.studies.paper import case_dict, make_run

REFERENCE_M = 0.00375
TRAVELS_M = (0.0075, 0.015, 0.0225, 0.03)
SINGLE_SPEEDS_M_S = (10.0, 24.0, 45.0, 60.0)
CONGESTION = {(15.0, 10.0): (13.0, 23.5, 50.0), (70.0, 20.0): (23.0, 43.5, 50.0)}


def sample() -> list[dict]:
    """Inputs of the sample cases without their time step: one truck, then congestion."""
    cases = [dict(span_m=span, profile=profile, v1_m_s=v) for span in (15.0, 25.0, 35.0, 70.0)
             for profile in ("smooth", "sine") for v in SINGLE_SPEEDS_M_S]
    cases += [dict(span_m=span, profile=profile, v1_m_s=v, v2_m_s=v2)
              for (span, v2), speeds in CONGESTION.items() for profile in ("smooth", "sine")
              for v in speeds]
    return cases


def daf(inputs: list[dict], travel_m: float) -> list[float]:
    cases = [case_dict(make_run(**x, travel_per_step_m=travel_m)) for x in inputs]
    return [r.daf_single for r in simulate_many(cases)]


def main() -> None:
    inputs = sample()
    start = time.perf_counter()
    reference = daf(inputs, REFERENCE_M)
    print(f"{len(inputs)} cases, reference {REFERENCE_M * 1e3:g} mm per step "
          f"({time.perf_counter() - start:.0f} s)")
    print(f"{'travel (mm)':>11} {'max |ΔDAF| (%)':>15}  worst case")
    for travel in TRAVELS_M:
        changes = [abs(d / r - 1) * 100 for d, r in zip(daf(inputs, travel), reference,
                                                         strict=True)]
        worst = max(range(len(changes)), key=changes.__getitem__)
        print(f"{travel * 1e3:>11g} {changes[worst]:>15.3f}  {inputs[worst]}")


if __name__ == "__main__":
    main()
