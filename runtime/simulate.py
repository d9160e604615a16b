"""The one call users make: a case (file, dict or Case) in, a Result out."""

from __future__ import annotations

from pathlib import Path

from .case import Case, case_from_dict, load_case
from .coupling import CoupledSystem
from .reference import simulate_reference
from .results import Result, evaluate


def simulate(case: Case | dict | str | Path, *, keep_history: bool = False) -> Result:
    """Run one vehicle–bridge simulation and return DAF, COP and the rest (SI units).

    ``case`` is a case file path, a dict shaped like a case file, or a validated ``Case``.
    """
    if isinstance(case, (str, Path)):
        case = load_case(case)
    elif isinstance(case, dict):
        case = case_from_dict(case)
    system = CoupledSystem(case.beam, case.event, case.scheme, case.dt_s, case.uplift)
    if case.method == "newton":
        from .newton import simulate_newton

        history = simulate_newton(system)
    else:
        history = simulate_reference(system)
    return evaluate(system, history, dt_rule=case.dt_rule, solver=case.method,
                    keep_history=keep_history)
