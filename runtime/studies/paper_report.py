"""The paper study's outputs: runs.parquet, histories.parquet, Table 4 (CSV and Markdown),
figures and report.md, each written through a temporary file and ``os.replace``."""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..sweeps.store import RUN_COLUMNS, atomic_write, table
from .paper_data import (
    FOLLOWER_X0_M,
    MASS_70_SENSITIVITY_KG_M,
    MODES,
    PAPER_TABLE4,
    PROFILES,
    QUICK_COARSE_ELEMENTS,
    QUICK_COARSE_TOLERANCE,
    QUICK_COARSE_TRAVEL_PER_STEP_M,
    QUICK_FULL_RESOLUTION,
    SPANS_M,
    STEPS_PER_CROSSING,
    TABLE4_COLUMNS,
)
from .paper_figures import AASHTO_FATIGUE_IM, AASHTO_IM, write_figures
from .paper_plan import COLUMNS
from .paper_results import StudyResult, sweep, uses

AGREE_PCT = 0.5
"""A Table 4 cell agrees when our DAF_max is within 0.5 % of the paper's (the paper's own
claim for its validation, section 7.1) and the V1 within one speed step (0.5 m/s)."""
STUDY_ORDER = ("fig06", "fig07", "single", "congestion", "mass70")


def write_outputs(result: StudyResult, histories: dict,
                  record: Callable[[list[Path]], None]) -> list[Path]:
    """Every output of the study, each atomically and then ``record``-ed (the manifest)."""
    out, files = result.out, []

    def put(path: Path, write: Callable[[Path], None]) -> None:
        record([path])
        atomic_write(path, write)
        files.append(path)

    grid = "quick" if result.quick else "full"
    columns = (RUN_COLUMNS[0], *COLUMNS, *RUN_COLUMNS[1:])
    put(out / "runs.parquet", _parquet(table(result.rows, columns, {"study": "paper",
                                                                    "grid": grid})))
    put(out / "histories.parquet", _parquet(histories_table(result.rows, histories)))
    put(out / "table4.csv", _text(table4_csv(result.table4)))
    put(out / "table4.md", _text(table4_markdown(result)))
    write_figures(result.rows, histories, out / "figures", put, workers=result.timing.workers)
    result.timing.finish()
    put(out / "report.md", _text(report(result)))
    return files


def _parquet(arrow_table) -> Callable[[Path], None]:
    import pyarrow.parquet as pq

    return lambda path: pq.write_table(arrow_table, path)


def _text(text: str) -> Callable[[Path], None]:
    return lambda path: path.write_text(text)


def histories_table(rows: list[dict], histories: dict):
    """Fig 6's mid-span records, long format, with the NBM."""
    import pyarrow as pa

    columns = {"run_id": [], "profile": [], "t_s": [], "midspan_deflection_m": [],
               "midspan_moment_n_m": [], "midspan_static_moment_n_m": [], "nbm": []}
    for row in rows:
        if row["run_id"] not in histories:
            continue
        h = histories[row["run_id"]]
        n = len(h["t"])
        columns["run_id"] += [row["run_id"]] * n
        columns["profile"] += [row["profile"]] * n
        columns["t_s"] += h["t"].tolist()
        columns["midspan_deflection_m"] += h["deflection"].tolist()
        columns["midspan_moment_n_m"] += h["moment"].tolist()
        columns["midspan_static_moment_n_m"] += h["static_moment"].tolist()
        columns["nbm"] += (h["moment"] / h["static_moment"].max()).tolist()
    units = {"t_s": "s", "midspan_deflection_m": "m (upward positive)",
             "midspan_moment_n_m": "N*m (sagging positive)", "midspan_static_moment_n_m": "N*m",
             "nbm": "1: mid-span moment / max static mid-span moment"}
    table = pa.table(columns)
    return table.replace_schema_metadata({"units": json.dumps(units)})


def table4_csv(table: list[dict]) -> str:
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=TABLE4_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in table:
        writer.writerow({key: repr(row[key]) if isinstance(row[key], float) else row[key]
                         for key in TABLE4_COLUMNS})
    return text.getvalue()


# -- comparing a Table 4 cell with the paper --------------------------------------------------


def _pct(ours: float, theirs: float) -> float:
    return (ours / theirs - 1) * 100


CAUSES = {
    "quick": "quick grid: the cell is the largest of a few speeds, coarse mesh where noted "
             "(≤ 1.5 % from the coarsening)",
    "paper V1": "our DAF at the paper's V1; when it agrees, the curves agree there and ours "
                "peaks higher elsewhere",
    "sweep end": "both maxima at 60 m/s, the end of the sweep, where the DAF is still rising: "
                 "the cell compares edge values, sensitive to the slope there",
    "contact": "tyres lost contact in our run at the maximum: landings after a flight are "
               "sensitive to the contact law (F ≥ 0) and to the time step, and the paper's "
               "trial-and-error treatment of uplift is not described",
    "mass": "the lost 70 m mass (DESIGN §2): our cell with μ = "
            f"{MASS_70_SENSITIVITY_KG_M:g} kg/m instead of 31250",
    "reading": "the congestion reading (DESIGN §7: the leader at v2 enters at x = 0, the "
               f"swept truck follows {-FOLLOWER_X0_M:g} m behind) decides where the trucks "
               "meet; Table 4's labels name the roles the other way round",
    "sine": "the sinusoid's phase and extent (on the deck only, zero at the left support, "
            "DESIGN §5) are not stated by the paper and set the trucks' bounce at entry",
}
"""The likely causes a Table 4 cell may list, in the order they are tried."""


def cell_notes(cell: dict, rows: list[dict], quick: bool) -> tuple[str, list[str]]:
    """Verdict and likely causes (short forms of ``CAUSES``) of a cell's difference."""
    d = _pct(cell["daf_max"], cell["paper_daf_max"])
    dv = cell["v1_at_max"] - cell["paper_v1_at_max"]
    if abs(d) <= AGREE_PCT and abs(dv) <= 0.5:
        return "agrees", []
    runs = sweep(rows, span=cell["span"], profile=cell["profile"], v2=cell["v2"])
    best = next(r for r in runs if r["v1_m_s"] == cell["v1_at_max"])
    at_paper = next((r for r in runs if r["v1_m_s"] == cell["paper_v1_at_max"]), None)
    verdict = ("DAF agrees, V1 differs" if abs(d) <= AGREE_PCT
               else "close (≤ 2 %)" if abs(d) <= 2 else "differs")
    causes = []
    if quick:
        mesh = f", {best['elements']} el." if best["elements"] == QUICK_COARSE_ELEMENTS else ""
        causes.append(f"quick: {len(runs)} speed{'s' * (len(runs) > 1)}{mesh}")
    if at_paper is not None and at_paper is not best:
        causes.append(f"paper V1: {at_paper['daf_single']:.3f} "
                      f"({_pct(at_paper['daf_single'], cell['paper_daf_max']):+.1f} %)")
    if cell["v1_at_max"] == cell["paper_v1_at_max"] == 60.0:
        causes.append("sweep end")
    if best["contact_losses"]:
        causes.append(f"contact lost {best['contact_losses']}×")
    if cell["span"] == 70.0 and cell["v2"] == 0:
        heavy = [r for r in rows if uses(r, "mass70") and r["profile"] == cell["profile"]]
        if heavy:
            top = max(heavy, key=lambda r: r["daf_single"])
            causes.append(f"mass: {top['daf_single']:.3f} at {top['v1_m_s']:g} m/s "
                          f"({_pct(top['daf_single'], cell['paper_daf_max']):+.1f} %)")
    if abs(d) > AGREE_PCT and cell["v2"] > 0:
        causes.append("reading")
    if abs(d) > AGREE_PCT and cell["profile"] == "sine":
        causes.append("sine")
    return verdict, causes


def _fmt(x: float, spec: str) -> str:
    return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def table4_markdown(result: StudyResult) -> str:
    lines = ["# Table 4: ours beside the paper's", "",
             _grid_sentence(result), "",
             "DAF_max is the largest `daf_single` (dynamic maximum over one truck's static "
             "maximum, the paper's normalisation) over the V1 sweep; v2 = 0 is one truck. "
             "Δ = ours/paper − 1; ΔV1 = ours − paper (m/s).", "",
             "| v2 (m/s) | profile | L (m) | DAF_max ours | DAF_max paper | Δ (%) | "
             "V1 ours (m/s) | V1 paper (m/s) | ΔV1 (m/s) | COP ours (x/L) |",
             "|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for c in result.table4:
        lines.append(
            f"| {c['v2']:g} | {c['profile']} | {c['span']:g} | {_fmt(c['daf_max'], '.3f')} | "
            f"{c['paper_daf_max']:.3f} | {_pct(c['daf_max'], c['paper_daf_max']):+.2f} | "
            f"{_fmt(c['v1_at_max'], 'g')} | {c['paper_v1_at_max']:g} | "
            f"{c['v1_at_max'] - c['paper_v1_at_max']:+g} | {_fmt(c['cop'], '.3f')} |")
    lines += ["", _agreement_sentence(result.table4), ""]
    return "\n".join(lines)


def _grid_sentence(result: StudyResult) -> str:
    if not result.quick:
        return ("Full grid: V = 1…60 m/s by 0.5 m/s, the paper's meshes (200 elements for 15 and "
                "25 m, 300 for 35 and 70 m), " + _dt_sentence() + ".")
    coarse = (f"{QUICK_COARSE_ELEMENTS} elements and {QUICK_COARSE_TRAVEL_PER_STEP_M * 1e3:g} "
              "mm per step")
    full = ", ".join(f"{study} on {', '.join(f'{s:g}' for s in spans)} m"
                     for study, spans in QUICK_FULL_RESOLUTION.items())
    return ("**Quick grid**: a few speeds per sweep (10, 30, 50 m/s and the paper's critical "
            "speeds; for congestion only the paper's critical V1 of each cell), so each cell "
            f"is the largest of those few runs. Paper resolution for Fig 6 and {full}; "
            f"elsewhere {coarse}, which moves the DAF by at most "
            f"{QUICK_COARSE_TOLERANCE * 100:g} % (tested against the paper resolution).")


def _dt_sentence() -> str:
    return (f"each vehicle's crossing in {STEPS_PER_CROSSING} steps while it is on the "
            "bridge (at most 1/20 of the highest vehicle period), larger steps while none is, "
            f"and {MODES} integrated sine modes with the others static (`python "
            "bench/study_convergence.py` prints how far halving Δx and Δt, and integrating "
            "all modes, move the DAF)")


def _agreement_sentence(table: list[dict]) -> str:
    d = np.array([abs(_pct(c["daf_max"], c["paper_daf_max"])) for c in table])
    dv = np.array([abs(c["v1_at_max"] - c["paper_v1_at_max"]) for c in table])
    worst = table[int(np.nanargmax(d))]
    return (f"{int((d <= 0.5).sum())} of {len(table)} cells within 0.5 % of the paper's DAF, "
            f"{int((d <= 1).sum())} within 1 %, {int((d <= 2).sum())} within 2 %, "
            f"{int((d <= 5).sum())} within 5 %; mean |Δ| {np.nanmean(d):.2f} %, largest "
            f"{np.nanmax(d):.2f} % (v2 = {worst['v2']:g} m/s, {worst['profile']}, "
            f"L = {worst['span']:g} m). V1 within 0.5 m/s in {int((dv <= 0.5).sum())} cells, "
            f"within 2 m/s in {int((dv <= 2).sum())}.")


# -- report.md --------------------------------------------------------------------------------


def _runs(rows, study):
    return [r for r in rows if uses(r, study)]


def _single(rows, span, profile, mass_study="single"):
    return sorted((r for r in _runs(rows, mass_study) if r["span_m"] == span
                   and r["profile"] == profile and (mass_study != "single"
                                                    or r["damping_ratio"] == 0.03)),
                  key=lambda r: r["v1_m_s"])


def _peak(runs, key="daf"):
    return max(runs, key=lambda r: (r[key], -r["v1_m_s"]))


def report(result: StudyResult) -> str:
    rows, t = result.rows, result.timing
    out = ["# The paper study: what agrees with the paper and what does not", "",
           _grid_sentence(result) + " Bridge damping: mass-proportional, ξ = 3 % (DESIGN §2), "
           "Wilson-θ (θ = 1.42), tyres may lose contact (F ≥ 0). Each run's inputs and results "
           "are in `runs.parquet` (units in its schema).", ""]
    out += _table4_section(result)
    out += _single_section(rows)
    out += _damping_section(rows)
    out += _fig6_section(rows)
    out += _mass70_section(rows)
    out += _aashto_section(rows)
    out += ["## Timings", "",
            "| quantity | value |", "|---|---:|",
            f"| wall time of this session | {t.wall_s:.1f} s |",
            f"| simulations in the plan | {t.runs_total} |",
            f"| simulations run in this session | {t.runs_this_session} |",
            f"| simulations reused from `.runs/` | {t.runs_reused} |",
            f"| time running simulations (this session) | {t.simulate_s:.1f} s |",
            f"| simulations per second (while running them) | {t.runs_per_s:.2f} |",
            f"| scenario-steps per second (while running them) | "
            f"{t.scenario_steps / t.simulate_s if t.simulate_s else math.nan:,.0f} |",
            f"| compute time of all chunks, every session, summed over workers | "
            f"{t.compute_s_all_sessions:.1f} s |",
            f"| worker processes | {t.workers} |",
            f"| the batched step's backend | {t.backend} |",
            f"| peak memory, main process (getrusage) | {t.peak_rss_main_kb / 1024:.0f} MB |",
            f"| peak memory, largest worker (getrusage) | "
            f"{t.peak_rss_worker_kb / 1024:.0f} MB |", ""]
    return "\n".join(out)


def _table4_section(result: StudyResult) -> list[str]:
    lines = ["## Table 4", "", _agreement_sentence(result.table4), "",
             f"A cell agrees when our DAF_max is within {AGREE_PCT:g} % of the paper's and V1 "
             "within 0.5 m/s. Likely causes of a difference are inferred from the runs and "
             "from the readings the design had to make (DESIGN §2, §5, §7):", ""]
    lines += [f"- **{key}**: {text}" for key, text in CAUSES.items()]
    lines += ["", "| v2 (m/s) | profile | L (m) | ours | paper | Δ (%) | V1 ours / paper (m/s) "
              "| verdict | likely causes |", "|---:|---|---:|---:|---:|---:|---:|---|---|"]
    for c in result.table4:
        verdict, causes = cell_notes(c, result.rows, result.quick)
        lines.append(f"| {c['v2']:g} | {c['profile']} | {c['span']:g} | {c['daf_max']:.3f} | "
                     f"{c['paper_daf_max']:.3f} | "
                     f"{_pct(c['daf_max'], c['paper_daf_max']):+.2f} | "
                     f"{c['v1_at_max']:g} / {c['paper_v1_at_max']:g} | {verdict} | "
                     f"{'; '.join(causes)} |")
    return lines + [""]


def _single_section(rows) -> list[str]:
    lines = ["## One truck (Figs 8–13)", "",
             "| L (m) | profile | max DAF | at V (m/s) | paper | COP range (x/L) |",
             "|---:|---|---:|---:|---:|---|"]
    for span in SPANS_M:
        for profile in PROFILES:
            runs = _single(rows, span, profile)
            top = _peak(runs)
            cops = [r["cop"] for r in runs]
            daf, v = PAPER_TABLE4[(0.0, profile)][span]
            lines.append(f"| {span:g} | {profile} | {top['daf']:.3f} | {top['v1_m_s']:g} | "
                         f"{daf:.3f} at {v:g} m/s | {min(cops):.3f}–{max(cops):.3f} |")
    band = [r for r in _runs(rows, "single") if 30 <= r["v1_m_s"] <= 45
            and r["profile"] == "smooth" and r["damping_ratio"] == 0.03]
    by_span = {s: max((r["daf"] for r in band if r["span_m"] == s), default=math.nan)
               for s in SPANS_M}
    lines += ["", "The paper (section 8.2) finds the largest DAF for 30–45 m/s falls by 10 % "
              "from 15 to 70 m. Ours, smooth road: "
              + ", ".join(f"{by_span[s]:.3f} at {s:g} m" for s in SPANS_M)
              + f" ({_pct(by_span[70.0], by_span[15.0]):+.1f} % from 15 to 70 m). The paper "
              "places the COP between 0.35 and 0.65 of the span; ours is in that band in "
              f"{_in_band(_runs(rows, 'single'))} of the one-truck runs.", ""]
    return lines


def _in_band(runs) -> str:
    inside = sum(0.35 <= r["cop"] <= 0.65 for r in runs)
    return f"{inside} of {len(runs)}"


def _damping_section(rows) -> list[str]:
    ratios = sorted({r["damping_ratio"] for r in _runs(rows, "fig07")})
    curves = {x: sorted((r for r in _runs(rows, "fig07") if r["damping_ratio"] == x),
                        key=lambda r: r["v1_m_s"]) for x in ratios}
    lines = ["## Bridge damping (Fig 7)", "", "| ξ | max DAF | at V (m/s) |", "|---:|---:|---:|"]
    for x, runs in curves.items():
        top = _peak(runs)
        lines.append(f"| {x * 100:g} % | {top['daf']:.3f} | {top['v1_m_s']:g} |")
    stacked = np.array([[r["daf"] for r in runs] for runs in curves.values()])
    ordered = int(np.all(np.diff(stacked, axis=0) <= 1e-12, axis=0).sum())
    lines += ["", f"Lower damping gives the higher DAF at {ordered} of {stacked.shape[1]} "
              "speeds (the paper: 'the lower the damping ratio, the higher the dynamic "
              "response but in the same shape').", ""]
    return lines


def _fig6_section(rows) -> list[str]:
    lines = ["## The moving oscillator (Fig 6)", ""]
    runs = _runs(rows, "fig06")
    for r in runs:
        lines.append(f"- {r['profile']}: DAF (whole span) {r['daf']:.4f}, COP {r['cop']:.3f}, "
                     f"{r['contact_losses']} contact losses, {r['steps']} steps.")
    lines += ["", "The paper shows Fig 6 only as curves (no numbers), against Cantero et al.'s "
              "benchmark within 0.5 %; the mid-span NBM histories are in `histories.parquet` "
              "and `figures/fig06.png`.", ""]
    return lines


def _mass70_section(rows) -> list[str]:
    lines = ["## The 70 m bridge mass (DESIGN §2)", "",
             "| profile | μ (kg/m) | max DAF | at V (m/s) | paper | Δ (%) |",
             "|---|---:|---:|---:|---:|---:|"]
    for profile in PROFILES:
        daf, v = PAPER_TABLE4[(0.0, profile)][70.0]
        for study in ("single", "mass70"):
            runs = _single(rows, 70.0, profile, study)
            top = _peak(runs)
            lines.append(f"| {profile} | {top['mass_kg_m']:g} | {top['daf']:.3f} | "
                         f"{top['v1_m_s']:g} | {daf:.3f} at {v:g} | "
                         f"{_pct(top['daf'], daf):+.2f} |")
    return lines + ["", "The default 31250 kg/m is a decision (the paper's text lost the value); "
                    "the table shows how far the 70 m results move with the other candidate.",
                    ""]


def _ranges(runs: list[dict], test) -> str:
    """Speed ranges (m/s) of consecutive runs of a sweep that pass a test: "7, 44.5–60"."""
    spans, current = [], []
    for run in runs:
        if test(run):
            current.append(run["v1_m_s"])
        elif current:
            spans.append(current)
            current = []
    if current:
        spans.append(current)
    return ", ".join(f"{s[0]:g}" if len(s) == 1 else f"{s[0]:g}–{s[-1]:g}" for s in spans)


def _aashto_section(rows) -> list[str]:
    lines = ["## AASHTO dynamic load allowance", "",
             f"AASHTO LRFD multiplies static truck effects by {AASHTO_IM} (IM = 33 %; "
             f"{AASHTO_FATIGUE_IM} for fatigue). The check uses `daf`, the dynamic maximum over "
             "the static maximum of the same loads (DESIGN §1).", "",
             "One truck, runs with `daf` > 1.33:", "",
             "| L (m) | profile | runs > 1.33 | speeds (m/s) | max `daf` | runs > 1.15 |",
             "|---:|---|---:|---|---:|---:|"]
    for span in SPANS_M:
        for profile in PROFILES:
            runs = _single(rows, span, profile)
            over = [r for r in runs if r["daf"] > AASHTO_IM]
            speeds = _ranges(runs, lambda r: r["daf"] > AASHTO_IM) or "—"
            top = _peak(runs)
            fatigue = sum(r["daf"] > AASHTO_FATIGUE_IM for r in runs)
            lines.append(f"| {span:g} | {profile} | {len(over)} of {len(runs)} | {speeds} | "
                         f"{top['daf']:.3f} at {top['v1_m_s']:g} m/s | {fatigue} |")
    lines += ["", "Two trucks (congestion):", "",
              "| L (m) | profile | `daf` > 1.33 | max `daf` (v2, V1 in m/s) | "
              "`daf_single` > 1.33 |",
              "|---:|---|---:|---|---:|"]
    for span in SPANS_M:
        for profile in PROFILES:
            runs = [r for r in _runs(rows, "congestion") if r["span_m"] == span
                    and r["profile"] == profile]
            top = _peak(runs)
            lines.append(f"| {span:g} | {profile} | "
                         f"{sum(r['daf'] > AASHTO_IM for r in runs)} of {len(runs)} | "
                         f"{top['daf']:.3f} ({top['v2_m_s']:g}, {top['v1_m_s']:g}) | "
                         f"{sum(r['daf_single'] > AASHTO_IM for r in runs)} of {len(runs)} |")
    congestion, single = _runs(rows, "congestion"), _runs(rows, "single")
    two, one = _peak(congestion), _peak(single)
    by_single = sum(r["daf_single"] > AASHTO_IM for r in congestion)
    by_event = sum(r["daf"] > AASHTO_IM for r in congestion)
    lines += ["", f"{by_single} of {len(congestion)} congestion runs exceed 1.33 by "
              f"`daf_single`, {by_event} by `daf`. `daf_single` divides the two trucks' "
              "dynamic moment by one truck's static maximum, as the paper's Table 4 does: "
              "values near 2 say that two trucks are on the span, not that the dynamics "
              "amplify their load. The impact factor a code check compares with 1.33 is "
              "`daf`, the dynamic effect of both trucks over their own static effect. The "
              f"largest `daf` with two trucks is {two['daf']:.3f} (L = {two['span_m']:g} m, "
              f"{two['profile']}, v2 = {two['v2_m_s']:g} m/s, V1 = {two['v1_m_s']:g} m/s), "
              f"with one truck {one['daf']:.3f} (L = {one['span_m']:g} m, {one['profile']}, "
              f"{one['v1_m_s']:g} m/s).", ""]
    return lines


# -- console summary --------------------------------------------------------------------------


def summary(result: StudyResult) -> str:
    rows, t = result.rows, result.timing
    lines = ["", f"{'study':<11} {'runs':>5} {'max daf':>8} {'max daf_single':>15}  where"]
    for study in STUDY_ORDER:
        runs = _runs(rows, study)
        if not runs:
            continue
        top = _peak(runs)
        lines.append(f"{study:<11} {len(runs):>5} {top['daf']:>8.3f} "
                     f"{max(r['daf_single'] for r in runs):>15.3f}  L = {top['span_m']:g} m, "
                     f"{top['profile']}, V1 = {top['v1_m_s']:g} m/s, v2 = {top['v2_m_s']:g} m/s")
    lines += ["", "Table 4: " + _agreement_sentence(result.table4),
              (f"{t.runs_this_session} simulations in {t.simulate_s:.1f} s "
               f"({t.runs_per_s:.2f}/s, {t.backend} step)" if t.runs_this_session
               else "no simulation run")
              + f", {t.runs_reused} reused, {t.wall_s:.1f} s in all; peak memory "
              f"{t.peak_rss_main_kb / 1024:.0f} MB (main), "
              f"{t.peak_rss_worker_kb / 1024:.0f} MB (worker)",
              f"wrote {len(result.files)} files in {result.out}: runs.parquet, "
              "histories.parquet, table4.csv, table4.md, report.md, figures/*.png"]
    return "\n".join(lines)

