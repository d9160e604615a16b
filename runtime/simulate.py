"""The calls users make: one case in, one Result out; or many cases, batched."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from ..modelgen.errors import InputError
from .blas import one_blas_thread
from .case import Case, case_from_dict, load_case
from .coupling import CoupledSystem
from .results import Result, evaluate


def as_case(case: Case | dict | str | Path) -> Case:
    """A case file path, a dict shaped like a case file, or a validated ``Case``."""
    if isinstance(case, (str, Path)):
        return load_case(case)
    if isinstance(case, dict):
        return case_from_dict(case)
    if not isinstance(case, Case):
        raise InputError("case", case, "a case file path, a dict shaped like a case file, "
                         "or a Case")
    return case


def simulate(case: Case | dict | str | Path, *, keep_history: bool = False,
             progress=None) -> Result:
    """Run one vehicle–bridge simulation and return DAF, COP and the rest (SI units).

    ``[solver] method`` picks the solver: ``reference`` (trial and error), ``newton`` (CasADi)
    or ``batched`` (the vectorised runtime, here with a batch of one); ``auto``, the default,
    the batched runtime with every mode where it takes the case (``case.fastest_method``).
    ``keep_history`` keeps the state histories and the deflection and moment fields
    (``Result.history``, ``Result.fields``) for the reference and Newton solvers, so it runs
    an ``auto`` case on the reference solver; the batched runtime keeps the mid-span
    histories only. ``progress``, if given, is called with the number of steps done
    since its last call (the CLI's progress bar).
    """
    case = as_case(case)
    if keep_history and case.method_chosen and case.method == "batched":
        case = case.with_method("reference")
    if case.method == "batched":  # a batch of one, which keeps BLAS on one thread itself
        from .batched import simulate_batch

        result = simulate_batch([case], progress=progress)[0]
    else:
        with one_blas_thread(uses_scipy=True):  # both factorise with SciPy
            result = _one_case(case, keep_history, progress)
    return dataclasses.replace(result, warnings=case.warnings)


def _one_case(case: Case, keep_history: bool, progress) -> Result:
    """The reference or Newton solver's run of one case."""
    system = CoupledSystem(case.beam, case.event, case.scheme, case.dt_s, case.uplift)
    if case.method == "newton":
        from .newton import simulate_newton

        history = simulate_newton(system, case.times_s, progress)
    else:
        from .reference import simulate_reference

        history = simulate_reference(system, case.times_s, progress)
    return evaluate(system, history, dt_rule=case.dt_rule, solver=case.method,
                    keep_history=keep_history)


def structure_key(case: Case) -> tuple:
    """What scenarios must share to run in one batch: solver, the bridge's shared part (the
    mesh of the simple span; any other beam whole but its damping, ``batched.shared_beam``),
    scheme, integrated modes and vehicle models."""
    from .batched import shared_beam

    return (case.method, shared_beam(case.beam), case.scheme, case.modes,
            tuple(c.vehicle.module.__name__ for c in case.event.crossings))


def simulate_many(cases: list[Case | dict | str | Path], *, batch_size: int = 128,
                  midspan: bool = True, backend: str | None = None) -> list[Result]:
    """Run many cases, each by its own ``solver.method``; results in the order given.

    Batched cases are grouped by structure, then sorted by their number of time steps and cut
    into batches of at most ``batch_size``, so that a batch does not keep stepping scenarios
    that have long finished while one slow crossing goes on; the others run one at a time.
    ``midspan``: keep the mid-span histories of the batched ones; ``backend``: their step's
    (``batched.BACKENDS``), by default the compiled one where Numba is installed
    (``batched.compiled_backend``). One crossing (``simulate``) keeps the NumPy step, as
    Numba's import costs more than it saves there.
    """
    from .batched import resolve_backend, simulate_batch

    backend = resolve_backend(backend)

    if not isinstance(cases, (list, tuple)):
        raise InputError("cases", cases, "a list of cases (paths, dicts or Case objects)")
    cases = [_indexed(i, c) for i, c in enumerate(cases, start=1)]
    groups: dict[tuple, list[int]] = {}
    results: list[Result | None] = [None] * len(cases)
    for i, case in enumerate(cases):
        if case.method == "batched":
            groups.setdefault(structure_key(case), []).append(i)
        else:
            results[i] = simulate(case)
    for members in groups.values():
        members.sort(key=lambda i: cases[i].steps)
        for start in range(0, len(members), batch_size):
            batch = members[start:start + batch_size]
            for i, result in zip(batch, simulate_batch([cases[i] for i in batch],
                                                       midspan=midspan, backend=backend),
                                 strict=True):
                results[i] = dataclasses.replace(result, warnings=cases[i].warnings)
    return results


def _indexed(i: int, case) -> Case:
    """``as_case`` of the i-th case (1-based), its refusals prefixed with ``cases[i].``."""
    try:
        return as_case(case)
    except InputError as error:
        raise InputError(f"cases[{i}].{error.field}", error.value, error.valid) from error
