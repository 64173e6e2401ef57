"""Write the Markdown + PNG report of a result table."""

from __future__ import annotations

import datetime as _dt
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pandas as pd

from rho_bench.experiments.scenarios import RANDOM_MAP
from rho_bench.experiments.store import read_results
from rho_bench.report import figures as F
from rho_bench.report.constraints import (
    CONSTRAINTS_FILE,
    ReportVersions,
    constraints_text,
    header_lines,
    report_versions,
)
from rho_bench.report.fidelity import fidelity_tables
from rho_bench.report.maps import map_scores
from rho_bench.report.paper import CASE2_SCENARIO, CASE3_CITY, CASE3_CORRIDOR
from rho_bench.report.section_real import real_crowds_section
from rho_bench.report.tables import (
    Table,
    benchmark_tables,
    case3_crowd_met,
    crowd_met,
    memory_tables,
    plan_runs,
    real_olm_tables,
    run_overview,
    solver_summary,
    table_i,
    table_ii,
    table_iii,
    table_iv,
    to_markdown,
)
from rho_bench.report.verdict import verdict_tables

__all__ = ["write_report", "SECTIONS"]

#: Section headings, in order; every report has all of them.
SECTIONS: tuple[str, ...] = (
    "Runs",
    "The verdict on the paper's Case 2 claim, on the paper's method",
    "Fidelity to the paper",
    "Solver comparison",
    "Paper Table I: Case 1 memory error",
    "Paper Table II: Case 2 travel time",
    "Crowd met: the rooms and the paths",
    "The map each planner got",
    "Paper Table III: Case 3.1 corridor",
    "Paper Table IV: Case 3.2 city",
    "Case 3: crowd met along the paths",
    "Memory error on other worlds",
    "Real crowds: the OLMs on long recordings",
    "Real crowds",
    "pytest-benchmark",
    "Figures",
)


def _meta(results: Path | None) -> list[dict[str, Any]]:
    if results is None or not (results / "meta").is_dir():
        return []
    out = []
    for p in sorted((results / "meta").glob("*.json")):
        try:
            out.append(json.loads(p.read_text(encoding="utf-8")))
        except (OSError, ValueError):
            continue
    return out


def _header(
    df: pd.DataFrame, command: str, meta: list[dict[str, Any]], now: _dt.datetime, rv: ReportVersions
) -> list[str]:
    lines = ["# rho-bench report", ""]
    lines.append(f"- Generated: {now.strftime('%Y-%m-%d %H:%M UTC')}")
    lines.append(f"- Report command: `{command}`")
    for m in meta:
        lines.append(
            f"- Results of `{m.get('command', '?')}` ({m.get('experiment')}: {m.get('runs')} runs, "
            f"executor {m.get('executor')} x {m.get('workers')}, last sweep {m.get('wall_time_s', 0):.1f} s)"
        )
    cpus = sorted(str(c) for c in df["cpu"].dropna().unique()) if "cpu" in df and len(df) else []
    lines.append(f"- CPU: {'; '.join(cpus) if cpus else 'unknown'}")
    pys = sorted(str(c) for c in df["python"].dropna().unique()) if "python" in df and len(df) else []
    lines.append(f"- Python: {', '.join(pys) if pys else 'unknown'}")
    vers: dict[str, set[str]] = {}
    for raw in df["versions"].dropna().unique() if "versions" in df and len(df) else []:
        try:
            for k, v in json.loads(raw).items():
                vers.setdefault(k, set()).add(v)
        except ValueError:
            continue
    if vers:
        lines.append(
            "- Versions: " + ", ".join(f"{k} {'/'.join(sorted(v))}" for k, v in sorted(vers.items()))
        )
    lines += header_lines(rv)
    lines.append("")
    return lines


def _tables(tables: list[Table], absent: str) -> list[str]:
    if not tables:
        return [absent, ""]
    out: list[str] = []
    for t in tables:
        out += [f"**{t.title}**", "", to_markdown(t.frame), ""]
        if t.note:
            out += [t.note, ""]
    return out


def write_report(
    results: str | Path | pd.DataFrame,
    out: str | Path = "reports",
    command: str | None = None,
    now: _dt.datetime | None = None,
    figures: bool = True,
) -> Path:
    """Write ``out/report.md``, its PNG figures, ``out/results.csv`` and ``out/constraints.txt``
    (the library versions, :mod:`rho_bench.report.constraints`); returns the Markdown path.

    Parameters
    ----------
    results : str, Path or DataFrame
        A result store directory, a ``.parquet``/``.csv`` table, or the table itself.
    out : str or Path
        Output directory (created).
    command : str, optional
        The command to print in the header (defaults to this process's command line).
    now : datetime, optional
        The report's date (UTC now by default).
    figures : bool
        Draw the figures (else the Figures section says they were skipped).
    """
    src = None
    if isinstance(results, pd.DataFrame):
        df = results.copy()
    else:
        src = Path(results)
        df = read_results(src)
        if src.is_dir():  # figures read the map snapshots stored beside the table
            df.attrs["results_root"] = str(src)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    now = now or _dt.datetime.now(_dt.UTC)
    command = command or "rho-bench " + " ".join(sys.argv[1:])
    meta = _meta(src if src is not None and src.is_dir() else None)

    rv = report_versions(df)
    lines = _header(df, command, meta, now, rv)
    lines += ["## Runs", ""] + _tables(run_overview(df), "No runs in these results.")
    lines += ["## The verdict on the paper's Case 2 claim, on the paper's method", ""] + _tables(
        verdict_tables(df), "No Case 2 plans on the robot-crowd yardstick."
    )
    lines += ["## Fidelity to the paper", ""] + _tables(fidelity_tables(df), "")
    lines += ["## Solver comparison", ""] + _tables(solver_summary(df), "No plan runs in these results.")
    lines += ["## Paper Table I: Case 1 memory error", ""] + _tables(
        table_i(df), "No Case 1 memory evaluations."
    )
    lines += ["## Paper Table II: Case 2 travel time", ""] + _tables(
        table_ii(df), "No Case 2 plans with travel times."
    )
    lines += ["## Crowd met: the rooms and the paths", ""] + _tables(
        crowd_met(df), "No Case 2 or Case 3 plans with room statistics."
    )
    lines += ["## The map each planner got", ""] + _tables(
        map_scores(df), "No stored Case 2 or Case 3 maps with a memory's estimate."
    )
    lines += ["## Paper Table III: Case 3.1 corridor", ""] + _tables(
        table_iii(df), "No Case 3.1 (case3-corridor) plans with travel times."
    )
    lines += ["## Paper Table IV: Case 3.2 city", ""] + _tables(
        table_iv(df), "No Case 3.2 (case3-city) plans with travel times."
    )
    lines += ["## Case 3: crowd met along the paths", ""] + _tables(
        case3_crowd_met(df), "No Case 3 plans with travel times."
    )
    lines += ["## Memory error on other worlds", ""] + _tables(
        memory_tables(df), "No memory evaluations outside Case 1."
    )
    lines += ["## Real crowds: the OLMs on long recordings", ""] + _tables(
        real_olm_tables(df), "No real-olm evaluations."
    )
    lines += real_crowds_section(df, out, figures)  # hook: rho_bench/report/section_real.py
    lines += ["## pytest-benchmark", ""] + _tables(benchmark_tables(df), "No pytest-benchmark results.")
    lines += ["## Figures", ""]
    lines += _figures(df, out) if figures else ["Figures skipped (--no-figures).", ""]
    path = out / "report.md"
    path.write_text("\n".join(lines).rstrip() + "\n", encoding="utf-8")
    df.drop(columns=[c for c in ("path",) if c in df.columns]).to_csv(out / "results.csv", index=False)
    (out / CONSTRAINTS_FILE).write_text(constraints_text(rv), encoding="utf-8")
    return path


def _figure(lines: list[str], title: str, fn: Callable[[], Path | None], absent: str, out: Path) -> None:
    try:
        p = fn()
    except Exception as exc:  # a figure must never stop the report
        lines += [f"{title}: not drawn ({type(exc).__name__}: {exc}).", ""]
        return
    if p is None:
        lines += [f"{title}: {absent}", ""]
    else:
        lines += [f"**{title}**", "", f"![{title}]({p.relative_to(out).as_posix()})", ""]


def _figures(df: pd.DataFrame, out: Path) -> list[str]:
    lines: list[str] = []
    _figure(
        lines, "Fig. 3: fusion surface", lambda: F.fusion_surface(out / "fig3_fusion_surface.png"), "", out
    )
    _figure(
        lines,
        "Fig. 4: fused memory map",
        lambda: F.memory_map_example(df, out / "fig4_memory_maps.png"),
        "the memory example is not available.",
        out,
    )
    _figure(
        lines,
        "Fig. 7: RHO planning example",
        lambda: (
            F.path_example(df, out / "fig7_rho_example.png", RANDOM_MAP, "RHO planning example")
            or F.path_example(df, out / "fig7_rho_example.png", CASE2_SCENARIO, "RHO planning example")
        ),
        "no stored random-map or Case 2 paths.",
        out,
    )
    _figure(
        lines,
        "Fig. 9: Case 1 error curves",
        lambda: F.case1_error_curves(df, out / "fig9_case1_errors.png"),
        "no Case 1 memory evaluations with error curves.",
        out,
    )
    _figure(
        lines,
        "Fig. 11: Case 2 example",
        lambda: (
            F.case2_example(df, out / "fig11_case2_example.png")
            or F.path_example(
                df, out / "fig11_case2_example.png", CASE2_SCENARIO, "Case 2 example", crowd=100
            )
        ),
        "no stored Case 2 paths.",
        out,
    )
    _figure(
        lines,
        "Case 3.1 example",
        lambda: F.path_example(
            df, out / "fig_case3_corridor_example.png", CASE3_CORRIDOR, "Case 3.1 example"
        ),
        "no stored Case 3.1 paths.",
        out,
    )
    _figure(
        lines,
        "Case 3.1 travel time over the 20 minutes",
        lambda: F.corridor_timeline(df, out / "fig_case3_corridor_timeline.png"),
        "no Case 3.1 travel times.",
        out,
    )
    _figure(
        lines,
        "Case 3.2 example (paper Fig. 12)",
        lambda: F.path_example(
            df,
            out / "fig_case3_city_example.png",
            CASE3_CITY,
            "Case 3.2 example",
            n_a=20,
            layer=("truth", "arrival"),
        ),
        "no stored Case 3.2 paths.",
        out,
    )
    runs = plan_runs(df)
    groups = (
        sorted(set(zip(runs["experiment"], runs["scenario"].fillna("-"), strict=True))) if len(runs) else []
    )
    if not groups:
        lines += ["Runtime performance profile: no plan runs.", ""]
    for exp, scen in groups:
        _figure(
            lines,
            f"Runtime performance profile: {exp} / {scen}",
            lambda e=exp, s=scen: F.performance_profile(df, out / f"profile_{e}_{s}.png", e, s),
            "no plan runs.",
            out,
        )
    return lines
