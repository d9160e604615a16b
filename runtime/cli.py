"""The ``vbigen`` command line."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

from ..modelgen.errors import InputError


def _generate(args) -> int:
    from ..modelgen.builtin_models import builtin_names
    from ..modelgen.description import load_description
    from ..modelgen.ir import to_ir
    from ..modelgen.mechanics import derive
    from ..modelgen.render import write_module, write_stencils

    sources = builtin_names() if args.builtins else [args.description]
    if not sources or sources == [None]:
        raise InputError("DESCRIPTION", None, "a description file, or --builtins")
    directory = Path(args.output) if args.output else (
        _checkout_generated() if args.builtins else Path("."))
    for source in sources:
        description = load_description(source)
        variants = [description] + ([description.as_moving_forces()] if args.builtins
                                    and description.has_moving_masses else [])
        for variant in variants:  # a built-in's moving-force variant is committed beside it
            ir = to_ir(derive(variant))
            path = write_module(ir, directory)
            print(f"{path}  ({ir.name}, {len(ir.dofs)} DOF, structure {ir.structure_hash})")
    if args.builtins:
        from ..modelgen.ir import stencil_irs

        print(f"{write_stencils(stencil_irs(), directory)}  (FD stencils)")
    return 0


def _checkout_generated() -> Path:
    """``generated/`` of the source checkout this vbigen runs from; refused when it is an
    installed package (regenerating would write into site-packages)."""
    root = Path(__file__).resolve().parents[1]
    if not ((root / "pyproject.toml").is_file() and (root / "templates").is_dir()):
        raise InputError("--builtins", str(root), "a vbigen run from a source checkout (`pip "
                         "install -e .`): the committed modules live in its generated/; this "
                         "one is installed, so give -o DIR to write elsewhere")
    return root / "generated"


def _describe(args) -> int:
    from .vehicles import load_vehicle

    vehicle = load_vehicle(args.model)
    report = {
        "dofs": list(vehicle.dofs),
        "natural_frequencies_hz": vehicle.natural_frequencies_hz.tolist(),
        "static_axle_loads_n": vehicle.static_axle_loads_n.tolist(),
        "total_weight_n": vehicle.total_weight_n,
        "axle_offsets_m": vehicle.axle_offsets_m.tolist(),
    }
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print(f"{vehicle.name}: {vehicle.summary}")
    print(f"degrees of freedom ({len(vehicle.dofs)}): {', '.join(vehicle.dofs) or 'none'}")
    print(f"total weight: {vehicle.total_weight_n / 1e3:.2f} kN")
    print(f"{'axle':<10} {'offset (m)':>10} {'static load (kN)':>17}")
    for name, x, p in zip(vehicle.axles, report["axle_offsets_m"],
                          report["static_axle_loads_n"], strict=True):
        print(f"{name:<10} {x:>10.3f} {p / 1e3:>17.3f}")
    if vehicle.dofs:
        print("natural frequencies on a rigid road (Hz): "
              + ", ".join(f"{f:.3f}" for f in report["natural_frequencies_hz"]))
    return 0


def _simulate(args) -> int:
    from importlib.resources import files

    from .case import load_case
    from .simulate import simulate

    if args.history and not args.json:
        raise InputError("--history", True, "--history together with --json (the histories "
                         "are arrays in the JSON object)")
    path = args.case or files("vbigen.runtime").joinpath("default_case.toml")
    case = load_case(Path(str(path)))
    if sys.stderr.isatty():  # a progress bar for a person watching (tqdm is slow to import)
        from tqdm import tqdm

        with tqdm(total=case.steps, unit="step", desc="simulate", delay=1.0,
                  leave=False) as bar:
            result = simulate(case, progress=bar.update)
    else:
        result = simulate(case)
    forces = simulate(case.with_moving_forces()) if case.has_moving_masses else None
    for warning in result.warnings:
        print(f"vbigen: warning: {warning}", file=sys.stderr)
    summary = result.summary()
    if args.history:
        summary["midspan"] = {key: list(map(float, value))
                              for key, value in result.midspan.items()}
        summary["units"] = {**summary["units"], "midspan": {
            "t": "s", "deflection": "m", "moment": "N*m", "static_moment": "N*m"}}
    if forces is not None:  # what the inertia of the moving masses adds
        summary["daf_moving_force"] = forces.daf
        summary["units"] = {**summary["units"], "daf_moving_force": "1"}
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    print(f"case: {path}")
    smallest = "at least " if case.times_s is not None else ""  # an adaptive grid
    print(f"solver: {_solver_words(case, result)}, {result.steps} steps of {smallest}"
          f"{result.dt_s * 1e3:.4g} ms ({result.dt_rule}), at most {result.iterations_max} "
          "iterations a step")
    print(f"DAF {result.daf:.4f} (one-vehicle normalisation {result.daf_single:.4f})")
    if forces is not None:
        print(f"moving-force DAF of the same loads {forces.daf:.4f}: the masses' inertia adds "
              f"{result.daf - forces.daf:+.4f}")
    print(f"max sagging moment {result.max_moment_n_m / 1e3:.1f} kN·m at x/L = {result.cop:.3f}, "
          f"t = {result.t_max_s:.3f} s; static max {result.max_static_moment_n_m / 1e3:.1f} kN·m")
    if result.max_stress_pa is not None:
        print(f"max extreme-fibre stress {result.max_stress_pa / 1e6:.2f} MPa")
    print(f"max deflection {result.max_deflection_m * 1e3:.3f} mm (static "
          f"{result.max_static_deflection_m * 1e3:.3f} mm, DAF {result.daf_deflection:.4f})")
    print(f"max deck acceleration {result.max_acceleration_m_s2:.4g} m/s² at x/L = "
          f"{result.max_acceleration_x:.3f}, t = {result.t_max_acceleration_s:.3f} s")
    print("max |reaction| at the supports from the left: " + ", ".join(
        f"{v / 1e3:.1f} kN (static {s / 1e3:.1f} kN, "
        f"{'no upward static reaction' if d is None else f'DAF {d:.4f}'})" for v, s, d in zip(
            result.max_shear_n, result.max_static_shear_n, result.daf_shear, strict=True)))
    if len(result.spans) > 1:
        _print_effects(result)
    names = [(v + 1, name) for v, c in enumerate(case.event.crossings) for name in c.vehicle.axles]
    for (vehicle, name), high, low, p0 in zip(names, result.max_axle_force_n,
                                              result.min_axle_force_n, result.static_axle_load_n,
                                              strict=True):
        span = ("never on the span" if high is None else
                f"{low / 1e3:.2f} to {high / 1e3:.2f} kN on the span")
        print(f"vehicle {vehicle} axle {name}: tyre force {span} (static {p0 / 1e3:.2f} kN)")
    for loss in result.lost_contact:
        print(f"vehicle {loss.vehicle} axle {loss.axle} lost contact from t = "
              f"{loss.t_start_s:.3f} s to {loss.t_end_s:.3f} s (x = {loss.x_start_m:.2f} to "
              f"{loss.x_end_m:.2f} m)")
    return 0


def _print_effects(result) -> None:
    """The sagging moment of each span and the hogging moment over each interior support."""
    for s in result.spans:
        daf = "no static sagging" if s.daf is None else f"DAF {s.daf:.4f}"
        print(f"span {s.span}: max sagging {s.max_moment_n_m / 1e3:.1f} kN·m at x = "
              f"{s.x_m:.3f} m, t = {s.t_s:.3f} s; static {s.max_static_moment_n_m / 1e3:.1f} "
              f"kN·m, {daf}")
    for s in result.supports:
        if s.min_moment_n_m is None:
            continue
        daf = "no static hogging" if s.daf is None else f"DAF {s.daf:.4f}"
        print(f"support {s.support} (x = {s.x_m:.3f} m): most hogging "
              f"{s.min_moment_n_m / 1e3:.1f} kN·m at t = {s.t_s:.3f} s; static "
              f"{s.min_static_moment_n_m / 1e3:.1f} kN·m, {daf}")


def _road(args) -> int:
    import numpy as np

    from .case import load_case
    from .road import describe, sample_positions

    case = load_case(args.case)
    road = case.event.road
    x = sample_positions(args.x_from, case.event.span_m if args.x_to is None else args.x_to,
                         args.dx)
    r = road.elevation_m(x)
    if args.csv:
        sys.stdout.write("x_m,r_m\n")
        sys.stdout.writelines(f"{a!r},{b!r}\n" for a, b in zip(x.tolist(), r.tolist(),
                                                                strict=True))
        return 0
    print(f"road: {describe(road)}")
    print(f"x from {x[0]:g} m to {x[-1]:g} m by {args.dx:g} m ({x.size:,} points)")
    print(f"r: RMS {np.sqrt(np.mean(r ** 2)) * 1e3:.4g} mm, min {r.min() * 1e3:.4g} mm at "
          f"x = {x[r.argmin()]:g} m, max {r.max() * 1e3:.4g} mm at x = {x[r.argmax()]:g} m")
    return 0


def _study(args) -> int:
    from .studies import STUDIES

    if args.name not in STUDIES:
        raise InputError("STUDY", args.name, f"one of {list(STUDIES)}")
    from .studies.paper import run_study
    from .sweeps.engine import Interrupted

    try:
        run_study(args.out, quick=args.quick, resume=args.resume, force=args.force,
                  workers=args.workers, backend=args.backend)
    except Interrupted as interrupted:
        print(f"vbigen: {interrupted}", file=sys.stderr)
        return 130
    return 0


def _sweep(args) -> int:
    from .sweeps.engine import Interrupted
    from .sweeps.run import sweep

    try:
        done = sweep(args.sweep, args.out, workers=args.workers, dask_local=args.dask_local,
                     scheduler=args.scheduler, resume=args.resume, force=args.force,
                     progress=sys.stderr.isatty(), backend=args.backend)
    except Interrupted as interrupted:
        print(f"vbigen: {interrupted}", file=sys.stderr)
        return 130
    t = done.timing
    best = max(done.rows, key=lambda r: r["daf"])
    where = ", ".join(f"{key} = {best[key]}" for key, _ in (*done.sweep.grid,
                                                            *done.sweep.variables))
    print(f"{len(done.rows)} rows ({t.runs_this_session} runs here, {t.runs_reused} reused) "
          f"in {t.wall_s:.1f} s on {t.workers} worker(s); largest daf {best['daf']:.4f} at "
          f"{where}; wrote {', '.join(f.name for f in done.files)} in {done.out}")
    return 0


_SEARCH_OPTIONS = {"vehicle": "--vehicle", "v_min, v_max": "--range", "objective": "--objective",
              "grid_step": "--grid-step", "brackets": "--brackets", "points": "--points",
              "starts": "--starts", "varied": "--vary", "workers": "--workers"}



def _solver_words(case, result) -> str:
    """The solver that ran, its modes, and whether it was the automatic choice."""
    words = result.solver
    if result.solver == "batched":
        words += f" with {case.modes} modes" if case.modes else " with every mode"
    if case.method_chosen:
        words += " (solver.method = auto: the fastest solver that matches the reference)"
    return words


def _critical_speed(args) -> int:
    """``vbigen critical-speed``: one vehicle's speed, or the worst event with --vary (then
    beside the paper's Table 4 where the case is one of its congestion events)."""
    from .critical.event import worst_event
    from .critical.speed import critical_speed
    from .critical.variation import parse_varied
    from .simulate import as_case, simulate_many
    from .studies.paper_compare import at_paper_point, table4_comparison

    if args.vary and (args.vehicle is not None or args.range is not None):
        raise InputError("--vary", args.vary, "either --vary or --vehicle with --range, "
                         "not both")
    if not args.vary and (args.vehicle is None or args.range is None):
        missing = "--vehicle" if args.vehicle is None else "--range"
        raise InputError(missing, None, "--vehicle N and --range VMIN VMAX (m/s), or --vary")
    case = as_case(args.case)
    try:
        if args.vary:
            found = worst_event(case, parse_varied(case, args.vary),
                                args.objective or "daf_single", points=args.points,
                                starts=args.starts, workers=args.workers)
        else:
            found = critical_speed(case, args.vehicle, *args.range, args.objective or "daf",
                                   grid_step_m_s=args.grid_step, brackets=args.brackets,
                                   workers=args.workers)
    except InputError as error:
        if error.field in _SEARCH_OPTIONS:
            raise InputError(_SEARCH_OPTIONS[error.field], error.value, error.valid) from error
        raise
    summary, table4 = found.summary(), None
    if args.vary:
        table4 = table4_comparison(case, found.varied, found.point, found.result)
        if table4["comparable"]:  # this model at the paper's grid point: model against search
            table4["daf_single_at_paper_point"] = simulate_many(
                [at_paper_point(case, table4)])[0].daf_single
        summary["table4"] = table4
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(_describe_search(args.case, found, case, table4))
    return 0


def _describe_search(path, found, case, table4: dict | None) -> str:
    """The text report of ``vbigen critical-speed``."""
    solver = (f"{found.result.solver} solver with every mode (the reference solver's discrete "
              f"model), Δt by the case's rule" if found.result.solver == "batched" else
              f"{found.result.solver} solver, Δt by the case's rule")
    if table4 is None:
        name = found.objective_name
        low, high = found.grid_m_s[0], found.grid_m_s[-1]
        sweep = math.floor((high - low) / 0.5 + 1e-9) + 1
        grid_step = found.grid_m_s[1] - found.grid_m_s[0]
        lines = [
            f"case: {path}; vehicle {found.vehicle} of {len(case.event.crossings)}, speed "
            f"{low:g}-{high:g} m/s, objective {name}",
            f"CIS {found.cis:.3f} m/s: {name} {found.objective:.5f} ({solver}), COP x/L = "
            f"{found.cop:.3f} at t = {found.t_max_s:.3f} s",
            f"local maxima (m/s: {name}): " + ", ".join(
                f"{v:.3f}: {x:.5f}{' (refined)' if r else ''}"
                for (v, x), r in zip(found.local_maxima, found.refined, strict=True)),
            f"cost: {found.simulations} simulations ({len(found.grid_m_s)} on the "
            f"{grid_step:.3g} m/s grid, {found.simulations - len(found.grid_m_s)} checks; a "
            f"0.5 m/s sweep takes {sweep}), {found.gradient_evaluations} gradient evaluations,"
            f" {found.wall_s:.1f} s",
        ]
        return "\n".join(lines)
    labels = [f"{q.label} = {{:.3f}} {q.unit}" for q in found.varied]

    def point(p):
        return ", ".join(label.format(x) for label, x in zip(labels, p, strict=True))

    name = found.objective_name
    table = table4
    lines = [
        f"case: {path}; varied " + ", ".join(f"{q.label} in [{q.low:g}, {q.high:g}] {q.unit}"
                                            for q in found.varied) + f", objective {name}",
        f"worst event: {point(found.point)}: {name} {found.objective:.5f} ({solver}); daf "
        f"{found.daf:.5f}, daf_single {found.daf_single:.5f}, COP x/L = {found.cop:.3f}",
        f"best grid point: {point(found.grid_best[0])}: {name} {found.grid_best[1]:.5f}",
        "local maxima: " + "; ".join(f"{point(p)}: {v:.5f}" for p, v in found.local_maxima),
    ]
    if table["comparable"]:
        verdict = "beats it" if table["beats"] else "does not beat it"
        lines.append(f"Table 4: compared {table['compared']}. Paper: "
                     f"{table['paper_daf_single']:.3f} (v2 = {table['paper_v2']:g} m/s, "
                     f"V1 = {table['paper_v1']:g} m/s); here "
                     f"{table['daf_single']:.4f}: {verdict} by {table['difference']:+.4f}. "
                     f"This model at the paper's grid point (v2, V1, 20 m): "
                     f"{table['daf_single_at_paper_point']:.4f}, so the search adds "
                     f"{table['daf_single'] - table['daf_single_at_paper_point']:+.4f}")
    else:
        lines.append(f"Table 4: not compared ({table['compared']})")
    lines.append(f"cost: {found.simulations} simulations, {found.gradient_evaluations} gradient "
                 f"evaluations, {found.wall_s:.1f} s")
    return "\n".join(lines)


def _backend_option(command) -> None:
    command.add_argument("--backend", metavar="numpy|numba", help="the batched step's backend "
                         "(default: numba where it is installed, the fast extra, else numpy)")


def parser() -> argparse.ArgumentParser:
    top = argparse.ArgumentParser(prog="vbigen", description="Vehicle-bridge interaction: "
                                  "trucks crossing finite-difference beams (SI units).")
    top.add_argument("--version", action=_Version, help="show the version and exit")
    commands = top.add_subparsers(dest="command", required=True)

    generate = commands.add_parser("generate", help="write the NumPy module of a vehicle")
    generate.add_argument("description", nargs="?", help="vehicle description (.toml)")
    generate.add_argument("-o", "--output", help="directory to write into (default: .)")
    generate.add_argument("--builtins", action="store_true",
                          help="regenerate the committed modules of the built-in models")
    generate.set_defaults(run=_generate)

    describe = commands.add_parser("describe", help="print a vehicle model")
    describe.add_argument("model", help="built-in model name or description file")
    describe.add_argument("--json", action="store_true", help="print one JSON object")
    describe.set_defaults(run=_describe)

    simulate = commands.add_parser("simulate", help="run one case file (default: the paper "
                                   "truck at 20 m/s on the 25 m bridge)")
    simulate.add_argument("case", nargs="?", help="case file (.toml)")
    simulate.add_argument("--json", action="store_true", help="print one JSON object")
    simulate.add_argument("--history", action="store_true",
                          help="add the mid-span histories to the JSON")
    simulate.set_defaults(run=_simulate)

    road = commands.add_parser("road", help="print a case's road profile r(x), for checking it "
                               "(its spectrum, its extent)")
    road.add_argument("case", help="case file (.toml)")
    road.add_argument("--from", dest="x_from", type=float, default=0.0,
                      help="first position (m, default 0: the left support)")
    road.add_argument("--to", dest="x_to", type=float,
                      help="last position (m, default the span)")
    road.add_argument("--dx", type=float, default=0.01, help="step (m, default 0.01)")
    road.add_argument("--csv", action="store_true",
                      help="print x_m,r_m lines (header first) instead of a summary")
    road.set_defaults(run=_road)

    study = commands.add_parser("study", help="run a study: `paper` reproduces the paper's "
                                "Figs 6-17 and Table 4")
    study.add_argument("name", help="study name: paper")
    study.add_argument("--out", default="results", help="output directory (default: results)")
    study.add_argument("--quick", action="store_true",
                       help="coarse grid, a few speeds per sweep (well under a minute)")
    study.add_argument("--resume", action="store_true",
                       help="keep the finished runs in OUT/.runs and run only the rest")
    study.add_argument("--workers", type=int, default=2, help="worker processes (default: 2)")
    study.add_argument("--force", action="store_true", help="write into a folder that holds "
                       "other files (they are never removed)")
    _backend_option(study)
    study.set_defaults(run=_study)

    sweep = commands.add_parser("sweep", help="run a sweep file: a base case and axes (grid, "
                                "random or Latin hypercube), locally or on Dask")
    sweep.add_argument("sweep", help="sweep file (.toml)")
    sweep.add_argument("--out", required=True, help="output directory")
    where = sweep.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="local worker processes (default: all "
                       "cores)")
    where.add_argument("--dask-local", type=int, metavar="N", help="a Dask LocalCluster of N "
                       "single-threaded worker processes")
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="an existing Dask "
                       "cluster (its workers need vbigen installed)")
    sweep.add_argument("--resume", action="store_true", help="keep the finished runs in "
                       "OUT/.runs and run only the rest")
    sweep.add_argument("--force", action="store_true", help="write into a folder that holds "
                       "other files (they are never removed)")
    _backend_option(sweep)
    sweep.set_defaults(run=_sweep)

    critical = commands.add_parser(
        "critical-speed", help="the speed of one vehicle (or the congestion event) that "
        "maximises the DAF: coarse batched sweep, CasADi-gradient refinement, exact check")
    critical.add_argument("case", help="case file (.toml)")
    critical.add_argument("--vehicle", type=int, help="the vehicle whose speed is varied "
                          "(1-based, case-file order; the others as given)")
    critical.add_argument("--range", nargs=2, type=float, metavar=("VMIN", "VMAX"),
                          help="its speed range (m/s)")
    critical.add_argument("--vary", nargs="+", metavar="SPEC",
                          help="instead: speed:N:LOW:HIGH (m/s) and spacing[:N]:LOW:HIGH (m, "
                          "vehicle N, default 2, behind vehicle 1), one to three")
    critical.add_argument("--objective", help="daf | daf_single (default: daf; daf_single "
                          "with --vary)")
    critical.add_argument("--grid-step", type=float,
                          help="coarse grid step (m/s, default 1, at most half the range)")
    critical.add_argument("--brackets", type=int, default=3,
                          help="local maxima of the grid to refine (default 3)")
    critical.add_argument("--points", type=int, help="with --vary: grid points per quantity "
                          "(default 9 for two, 5 for three)")
    critical.add_argument("--starts", type=int, default=3,
                          help="with --vary: grid maxima to refine (default 3)")
    critical.add_argument("--workers", type=int,
                          help="worker processes (default: one per core)")
    critical.add_argument("--json", action="store_true", help="print one JSON object")
    critical.set_defaults(run=_critical_speed)
    return top


class _Version(argparse.Action):
    """``--version``, looked up only when asked: importlib.metadata takes a noticeable part of
    a short command's start."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 help=None):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"vbigen {_version()}")
        parser.exit()


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("vbigen")
    except PackageNotFoundError:
        return "unknown (not installed)"


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        return args.run(args)
    except InputError as error:
        print(f"vbigen: error: {error}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader (e.g. `head`) stopped reading: not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except OSError as error:  # the file system refused: say which path and why
        where = error.filename or "a file"
        print(f"vbigen: error: cannot use {where}: {error.strerror or error}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
