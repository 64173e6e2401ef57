"""The "Real crowds" section of the report as Markdown lines: its table and sentences
(:mod:`rho_bench.report.tables_real`) and its two figures (:mod:`rho_bench.report.figures_real`).

Kept apart from :mod:`rho_bench.report.build`, which calls :func:`real_crowds_section` in one line.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pandas as pd

from rho_bench.report import figures_real, tables_real
from rho_bench.report.table_kit import Table, to_markdown

__all__ = ["SECTION", "real_crowds_section"]

#: The section's heading.
SECTION = "Real crowds"

_FIGURES = (
    ("Real crowds: a planned path over the recorded people", figures_real.real_path_example, "real_path"),
    ("Real crowds: encounters per planner", figures_real.real_encounters, "real_encounters"),
)


def _plain(tables: list[Table], absent: str) -> list[str]:
    if not tables:
        return [absent, ""]
    lines: list[str] = []
    for t in tables:
        lines += [f"**{t.title}**", "", to_markdown(t.frame), ""] + ([t.note, ""] if t.note else [])
    return lines


def real_crowds_section(
    df: pd.DataFrame,
    out: Path,
    figures: bool = True,
    render: Callable[[list[Table], str], list[str]] | None = None,
) -> list[str]:
    """Markdown lines: the heading, the tables (through ``render(tables, absent_text)``, the report's
    table renderer with its captions; plain Markdown without one) and (``figures``) the figures saved
    in ``out`` as ``fig_real_path.png`` and ``fig_real_encounters.png``; a figure that fails says why."""
    lines = [f"## {SECTION}", ""]
    tables = tables_real.real_crowd_tables(df)
    lines += (render or _plain)(tables, "No plans on recorded scenes.")
    if not tables:
        return lines
    for title, fn, name in _FIGURES if figures else ():
        try:
            p = fn(df, out / f"fig_{name}.png")
        except Exception as exc:  # a figure must never stop the report
            lines += [f"{title}: not drawn ({type(exc).__name__}: {exc}).", ""]
            continue
        if p is not None:
            lines += [f"**{title}**", "", f"![{title}]({p.relative_to(out).as_posix()})", ""]
    return lines
