"""Write the Markdown + PNG report of a result table.

The report opens with the generated findings (:mod:`rho_bench.report.findings`), then one section
per entry of :data:`SECTION_BUILDERS` (heading, builder ``df -> list[Table]``, what an empty section
says): registering a section is one entry there. Each table prints its title, its caption line
(rows, seeds, command, code commit: :mod:`rho_bench.report.provenance`), the table and its note.
"""

from __future__ import annotations

import datetime as _dt
import json
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pandas as pd

from rho_bench.experiments.scenarios import RANDOM_MAP
from rho_bench.experiments.store import read_results
from rho_bench.experiments.sweep_meta import read_sweeps
from rho_bench.report import figures as F
from rho_bench.report import figures_ts as FT
from rho_bench.report.constraints import (
    CONSTRAINTS_FILE,
    ReportVersions,
    constraints_text,
    header_lines,
    report_versions,
)
from rho_bench.report.crowd_throughput import SECTION as THROUGHPUT
from rho_bench.report.crowd_throughput import (
    read_throughput_json,
    throughput_header_line,
    throughput_section,
)
from rho_bench.report.fidelity import fidelity_tables
from rho_bench.report.findings import findings_section
from rho_bench.report.maps import map_scores
from rho_bench.report.paper import CASE2_SCENARIO, CASE3_CITY, CASE3_CORRIDOR
from rho_bench.report.provenance import UNKNOWN_COMMIT, caption, commit_column
from rho_bench.report.section_real import SECTION as REAL_CROWDS
from rho_bench.report.section_real import real_crowds_section
from rho_bench.report.sweep_cost import merged_from_line, sweep_cost_lines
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

__all__ = ["write_report", "SECTIONS", "SECTION_BUILDERS", "FINDINGS"]

#: The opening section: the generated findings list (:mod:`rho_bench.report.findings`).
FINDINGS = "What this benchmark found"


#: The table sections after the findings: (heading, builder of its tables, what it says when empty).
#: A new section is one entry here (and its heading in :data:`SECTIONS`).
SECTION_BUILDERS: list[tuple[str, Callable[[pd.DataFrame], list[Table]], str]] = [
    ("Runs", run_overview, "No runs in these results."),
    (
        "The verdict on the paper's Case 2 claim, on the paper's method",
        verdict_tables,
        "No Case 2 plans on the robot-crowd yardstick.",
    ),
    ("Fidelity to the paper", fidelity_tables, ""),
    ("Solver comparison", solver_summary, "No plan runs in these results."),
    ("Paper Table I: Case 1 memory error", table_i, "No Case 1 memory evaluations."),
    ("Paper Table II: Case 2 travel time", table_ii, "No Case 2 plans with travel times."),
    ("Crowd met: the rooms and the paths", crowd_met, "No Case 2 or Case 3 plans with room statistics."),
    ("The map each planner got", map_scores, "No stored Case 2 or Case 3 maps with a memory's estimate."),
    (
        "Paper Table III: Case 3.1 corridor",
        table_iii,
        "No Case 3.1 (case3-corridor) plans with travel times.",
    ),
    ("Paper Table IV: Case 3.2 city", table_iv, "No Case 3.2 (case3-city) plans with travel times."),
    ("Case 3: crowd met along the paths", case3_crowd_met, "No Case 3 plans with travel times."),
    ("Memory error on other worlds", memory_tables, "No memory evaluations outside Case 1."),
    ("Real crowds: the OLMs on long recordings", real_olm_tables, "No real-olm evaluations."),
]

#: The pytest-benchmark section, after the real-crowd section (:mod:`rho_bench.report.section_real`,
#: which draws its own figures beside its tables).
BENCHMARK = "pytest-benchmark"


#: Section headings, in order; every report has all of them.
SECTIONS: tuple[str, ...] = (
    FINDINGS,
    *(h for h, _, _ in SECTION_BUILDERS),
    REAL_CROWDS,
    THROUGHPUT,
    BENCHMARK,
    "Figures",
)


def _commands(meta: list[dict[str, Any]]) -> dict[str, str]:
    """The command of each experiment's last sweep (from the store's meta files)."""
    return {str(m["experiment"]): str(m.get("command", "")) for m in meta if m.get("experiment")}


def _meta(results: Path | None) -> list[dict[str, Any]]:
    """Each experiment's last sweep (``meta/<experiment>.json``), by experiment name."""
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
    df: pd.DataFrame,
    command: str,
    meta: list[dict[str, Any]],
    now: _dt.datetime,
    rv: ReportVersions,
    sweeps: list[dict[str, Any]] | None = None,
    benchmark_json: str | Path | None = None,
    store: Path | None = None,
) -> list[str]:
    lines = ["# rho-bench report", ""]
    lines.append(f"- Generated: {now.strftime('%Y-%m-%d %H:%M UTC')}")
    lines.append(f"- Report command: `{command}`")
    for m in meta:
        lines.append(
            f"- Results of `{m.get('command', '?')}` ({m.get('experiment')}: {m.get('runs')} runs, "
            f"executor {m.get('executor')} x {m.get('workers')}; what it cost: below)"
        )
    if merged := merged_from_line(store):
        lines.append(merged)
    lines.append(throughput_header_line(benchmark_json))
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
    return lines + sweep_cost_lines(sweeps or [])


def _tables(tables: list[Table], absent: str, commands: dict[str, str] | None = None) -> list[str]:
    if not tables:
        return [absent, ""]
    out: list[str] = []
    for t in tables:
        out += [f"**{t.title}**", ""]
        if t.source is not None:
            out += [caption(t.source, commands), ""]
        out += [to_markdown(t.frame), ""]
        if t.note:
            out += [t.note, ""]
    return out


def _findings(df: pd.DataFrame, commands: dict[str, str]) -> list[str]:
    lines, tables = findings_section(df)
    if not lines:
        return ["No comparison with the paper in these results.", ""]
    intro = (
        "Generated from the rows below (rho_bench/report/findings.py), nothing written by hand; each "
        "number stands in the table named in brackets. CIs: 95 % Student t over seeds, each seed's runs "
        "averaged first, per comparison; p-values: Holm-adjusted over the tested findings (the table "
        "under the list)."
    )
    return [intro, ""] + lines + [""] + _tables(tables, "", commands)


def _with_commits(df: pd.DataFrame) -> pd.DataFrame:
    """The rows with ``git_commit`` (``unknown`` where a row has none) and ``git_dirty`` columns."""
    out = df.copy()
    out["git_commit"] = commit_column(df).str.split(" ").str[0] if len(df) else pd.Series(dtype=object)
    if "git_commit" in df:  # the full hash where stored
        full = df["git_commit"].astype(object)
        out["git_commit"] = full.where(full.notna() & (full.astype(str).str.len() > 0), UNKNOWN_COMMIT)
    if "git_dirty" not in out:
        out["git_dirty"] = None
    return out


def write_report(
    results: str | Path | pd.DataFrame,
    out: str | Path = "reports",
    command: str | None = None,
    now: _dt.datetime | None = None,
    figures: bool = True,
    benchmark_json: str | Path | None = None,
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
    benchmark_json : str or Path, optional
        ``pytest --benchmark-json`` output of ``tests/benchmarks/test_bench_crowd.py`` for the
        section "Crowd simulator throughput" (:mod:`rho_bench.report.crowd_throughput`); read first,
        so a bad file stops the report before anything is written.
    """
    throughput = read_throughput_json(benchmark_json) if benchmark_json is not None else None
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
    commands = _commands(meta)
    store = src if src is not None and src.is_dir() else None
    lines = _header(df, command, meta, now, rv, read_sweeps(store), benchmark_json, store)
    lines += [f"## {FINDINGS}", ""] + _findings(df, commands)
    for heading, build, absent in SECTION_BUILDERS:
        lines += [f"## {heading}", ""] + _tables(build(df), absent, commands)
    lines += real_crowds_section(df, out, figures, render=lambda ts, absent: _tables(ts, absent, commands))
    lines += throughput_section(throughput, lambda ts, absent: _tables(ts, absent, commands))
    lines += [f"## {BENCHMARK}", ""] + _tables(benchmark_tables(df), "No pytest-benchmark results.", commands)
    lines += ["## Figures", ""]
    lines += _figures(df, out) if figures else ["Figures skipped (--no-figures).", ""]
    path = out / "report.md"
    path.write_text("\n".join(lines).rstrip() + "\n", encoding="utf-8")
    _with_commits(df).drop(columns=[c for c in ("path",) if c in df.columns]).to_csv(
        out / "results.csv", index=False
    )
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
    for table in FT.TS_TABLES:
        _figure(
            lines,
            f"Paper Table {table}: T_s with 95 % CIs beside the paper's (yardstick robot-crowd)",
            lambda t=table: FT.ts_figure(df, out / f"fig_ts_table_{t.lower()}.png", t),
            f"no robot-crowd comparisons for Table {table}.",
            out,
        )
    _figure(
        lines,
        "Case 2, per seed: CG1 + OLM vs RHO + PPUM travel time (yardstick robot-crowd)",
        lambda: FT.paired_scatter(df, out / "fig_paired_case2.png"),
        "no paired Case 2 seeds on robot-crowd.",
        out,
    )
    _figure(
        lines,
        "Plan time per planner (every experiment)",
        lambda: FT.plan_time_figure(df, out / "fig_plan_times.png"),
        "no plan runs.",
        out,
    )
    runs = plan_runs(df)
    groups = (
        sorted(set(zip(runs["experiment"], runs["scenario"].fillna("-"), strict=True))) if len(runs) else []
    )
    if not groups:
        lines += ["Runtime performance profile: no plan runs.", ""]
    recorded = [g for g in groups if str(g[1]).startswith("recorded:")]
    for exp, scen in (g for g in groups if g not in recorded):
        _figure(
            lines,
            f"Runtime performance profile: {exp} / {scen}",
            lambda e=exp, s=scen: F.performance_profile(
                df, out / f"profile_{_file_part(e)}_{_file_part(s)}.png", e, s
            ),
            "no plan runs.",
            out,
        )
    if recorded:  # one profile per recorded scene would be a dozen figures of the same planners
        lines += [
            f"Runtime performance profiles of the {len(recorded)} recorded scenes: not drawn (their plan "
            "times are in `results.csv` and the Real crowds section's runs).",
            "",
        ]
    return lines


def _file_part(name: str) -> str:
    """``name`` as one portable file-name part: every character outside ``[A-Za-z0-9._-]`` becomes ``-``."""
    return re.sub(r"[^A-Za-z0-9._-]", "-", str(name))
