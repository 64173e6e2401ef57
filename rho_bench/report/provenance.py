"""Where a table's rows come from: their experiments, seeds and code commit(s).

Every report table built from stored rows carries a :class:`Source` (``Table.source``); the report
prints it under the table's title as one caption line, with the command of each experiment read
from the store's ``meta/`` files. A row stored before the ``git_commit`` column existed (or run
outside a git checkout) says ``unknown``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import pandas as pd

__all__ = ["UNKNOWN_COMMIT", "Source", "source_of", "seed_ranges", "caption", "commit_column"]

#: What a row without a stored commit says.
UNKNOWN_COMMIT = "unknown"
#: Digits of a commit hash shown in a caption.
_SHORT = 10


@dataclass(frozen=True)
class Source:
    """The provenance of a table.

    Attributes
    ----------
    experiments : tuple of str
        The experiments its rows belong to.
    seeds : tuple of int
        The distinct seeds of its rows.
    commits : tuple of str
        ``<commit>`` / ``<commit> (dirty)`` / ``unknown`` per distinct stored state, with row counts.
    rows : int
        Number of rows.
    """

    experiments: tuple[str, ...]
    seeds: tuple[int, ...]
    commits: tuple[str, ...]
    rows: int


def seed_ranges(seeds: Iterable[int]) -> str:
    """``"0–9, 12"`` for seeds 0..9 and 12; ``"–"`` for none."""
    s = sorted({int(v) for v in seeds})
    if not s:
        return "–"
    parts, start, prev = [], s[0], s[0]
    for v in [*s[1:], None]:
        if v is not None and v == prev + 1:
            prev = v
            continue
        parts.append(str(start) if start == prev else f"{start}–{prev}")
        if v is not None:
            start = prev = v
    return ", ".join(parts)


def commit_column(df: pd.DataFrame) -> pd.Series:
    """Per row: ``<commit>``, ``<commit> (dirty)`` or :data:`UNKNOWN_COMMIT` (no stored commit)."""
    if "git_commit" not in df:
        return pd.Series(UNKNOWN_COMMIT, index=df.index, dtype=object)
    c = df["git_commit"].astype(object).where(df["git_commit"].notna(), "").astype(str).str.strip()
    dirty = df["git_dirty"] if "git_dirty" in df else pd.Series(None, index=df.index, dtype=object)
    out = []
    for commit, d in zip(c, dirty, strict=True):
        if not commit or commit == UNKNOWN_COMMIT or commit == "nan":
            out.append(UNKNOWN_COMMIT)
        elif d is True or (isinstance(d, str) and d.lower() == "true"):
            out.append(f"{commit[:_SHORT]} (dirty)")
        elif d is False or (isinstance(d, str) and d.lower() == "false"):
            out.append(commit[:_SHORT])
        else:
            out.append(f"{commit[:_SHORT]} (dirty: unknown)")
    return pd.Series(out, index=df.index, dtype=object)


def source_of(rows: pd.DataFrame) -> Source | None:
    """The :class:`Source` of a table's rows (``None`` for no rows)."""
    if rows is None or not len(rows):
        return None
    exps = tuple(sorted(str(e) for e in rows["experiment"].dropna().unique())) if "experiment" in rows else ()
    seeds = (
        tuple(sorted(int(s) for s in pd.to_numeric(rows["seed"], errors="coerce").dropna().unique()))
        if "seed" in rows
        else ()
    )
    counts = commit_column(rows).value_counts()
    commits = tuple(f"{c} ({n} rows)" if len(counts) > 1 else c for c, n in sorted(counts.items()))
    return Source(exps, seeds, commits, len(rows))


def caption(src: Source | None, commands: Mapping[str, str] | None = None) -> str:
    """The caption line of a table: seeds, command(s) and code commit(s) of its rows."""
    if src is None:
        return ""
    commands = commands or {}
    cmds = []
    for e in src.experiments:
        cmd = commands.get(e)
        cmds.append(f"{e}: `{cmd}`" if cmd else f"{e} (command not stored)")
    return (
        f"*Rows: {src.rows}; seeds {seed_ranges(src.seeds)} ({len(src.seeds)}); "
        f"command {'; '.join(cmds) if cmds else 'unknown'}; code commit {', '.join(src.commits)}.*"
    )
