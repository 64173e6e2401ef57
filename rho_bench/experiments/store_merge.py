"""Merge finished result stores into one (``rho-bench merge TARGET SRC...``).

Each source store's rows become one part of the target, ``TARGET/parts/merged-<name>-<hash>.parquet``
(the hash is of the source's resolved path), written atomically; its map snapshots are copied where the
target lacks them (their names are their content's id); every sweep record of its ``meta/``
(:mod:`rho_bench.experiments.sweep_meta`) is kept under ``TARGET/meta/sweeps/``, and
``TARGET/meta/<experiment>.json`` names each experiment's latest sweep. ``TARGET/merged_from.json``
lists the sources, their row counts and when they were merged.

Merging again is safe: a source whose rows did not change leaves its part as it is; a source that
was swept further (or re-run) replaces its part, so a killed merge is finished by running it again.
A run key held by two sources keeps the row with the newest ``finished_at``, as the store does on read.
Every source is read and checked before anything is written.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
import re
import shutil
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from rho_bench.experiments.store import ResultStore, read_results, write_parquet_atomic
from rho_bench.experiments.sweep_meta import read_sweeps, write_sweep

__all__ = ["MERGED_FROM", "MergeSummary", "merge_stores", "merged_part_name"]

#: File in the target's root listing the merged sources.
MERGED_FROM = "merged_from.json"


@dataclass
class MergeSummary:
    """What a merge did.

    Attributes
    ----------
    written : dict
        Source path → rows written (its part was new or changed).
    unchanged : dict
        Source path → rows of a part already up to date.
    maps_copied : int
        Map snapshots copied.
    sweeps : int
        Sweep records in the target after the merge.
    rows : int
        Rows of the target after the merge (one per run key).
    duplicate_keys : int
        Run keys held by more than one source (the newest row is read).
    """

    written: dict[str, int] = field(default_factory=dict)
    unchanged: dict[str, int] = field(default_factory=dict)
    maps_copied: int = 0
    sweeps: int = 0
    rows: int = 0
    duplicate_keys: int = 0


def merged_part_name(source: Path) -> str:
    """``merged-<name>-<sha1 of the resolved path, 10 digits>.parquet``."""
    resolved = Path(source).resolve()
    name = re.sub(r"[^A-Za-z0-9._-]", "-", resolved.name) or "store"
    return f"merged-{name}-{hashlib.sha1(str(resolved).encode()).hexdigest()[:10]}.parquet"


def _fingerprint(df: pd.DataFrame) -> list[tuple[str, float]]:
    return sorted(zip(df["run_key"].astype(str), pd.to_numeric(df["finished_at"]).fillna(0.0), strict=True))


def _check(target: Path, sources: Sequence[Path]) -> dict[Path, pd.DataFrame]:
    if not sources:
        raise ValueError("SRC: give at least one source store")
    if target.exists() and not target.is_dir():
        raise ValueError(f"TARGET: {str(target)!r} is a file, not a store folder")
    tres = target.resolve()
    seen: set[Path] = set()
    tables: dict[Path, pd.DataFrame] = {}
    for src in sources:
        r = src.resolve()
        if r == tres:
            raise ValueError(f"SRC: {str(src)!r} is the target itself")
        if r in seen:
            raise ValueError(f"SRC: {str(src)!r} is given twice")
        seen.add(r)
        if not src.is_dir():
            raise ValueError(f"SRC: {str(src)!r} is not a store folder (written by `rho-bench run --out`)")
        store = ResultStore(src)
        if not store.compacted.is_file() and not store._part_files():
            raise ValueError(f"SRC: {str(src)!r} holds no results (no parts/ nor results.parquet)")
        try:
            tables[src] = read_results(src)
        except (OSError, pa.ArrowException) as exc:
            raise ValueError(f"SRC: {str(src)!r} cannot be read: {exc}") from None
    return tables


def _copy_maps(src: Path, target: Path) -> int:
    n = 0
    if not (src / "maps").is_dir():
        return 0
    for f in sorted((src / "maps").iterdir()):
        dest = target / "maps" / f.name
        if f.name.startswith(".") or not f.is_file() or dest.is_file():
            continue
        dest.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=f.suffix, dir=dest.parent)
        os.close(fd)
        try:
            shutil.copyfile(f, tmp)
            os.replace(tmp, dest)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        n += 1
    return n


def merge_stores(
    target: str | Path, sources: Sequence[str | Path], command: str | None = None
) -> MergeSummary:
    """Merge ``sources`` into the store ``target`` (created); see the module docstring.

    Parameters
    ----------
    target : str or Path
        The store folder to write (it may already hold rows: they are kept).
    sources : sequence of str or Path
        Store folders written by ``rho-bench run``.
    command : str, optional
        The command line to record in ``merged_from.json``.

    Raises
    ------
    ValueError
        No source, a source that is missing, empty, unreadable, given twice or the target itself, or a
        target that is a file: before anything is written.
    """
    target = Path(target)
    srcs = [Path(s) for s in sources]
    tables = _check(target, srcs)
    summary = MergeSummary()
    (target / "parts").mkdir(parents=True, exist_ok=True)
    log_path = target / MERGED_FROM
    try:
        log = json.loads(log_path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        log = {}
    entries = log.get("sources", {}) if isinstance(log, dict) else {}
    counts: dict[str, int] = {}
    for src, df in tables.items():
        part = target / "parts" / merged_part_name(src)
        old = pq.read_table(part, columns=["run_key", "finished_at"]).to_pandas() if part.is_file() else None
        key = str(src.resolve())
        if old is not None and _fingerprint(old) == _fingerprint(df):
            summary.unchanged[key] = len(df)
        else:
            write_parquet_atomic(part, df)
            summary.written[key] = len(df)
        summary.maps_copied += _copy_maps(src, target)
        for rec in read_sweeps(src):
            write_sweep(target, rec)
        for k in df["run_key"].astype(str):
            counts[k] = counts.get(k, 0) + 1
        entries[key] = {
            "rows": len(df),
            "part": part.name,
            "merged_at": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        }
    previous = log.get("command") if isinstance(log, dict) else None
    log = {"sources": entries, "command": command or previous}
    tmp = target / f".{MERGED_FROM}.tmp"
    tmp.write_text(json.dumps(log, indent=1, sort_keys=True), encoding="utf-8")
    os.replace(tmp, log_path)
    summary.duplicate_keys = sum(1 for v in counts.values() if v > 1)
    summary.rows = len(ResultStore(target).done_keys())
    summary.sweeps = len(read_sweeps(target))
    return summary
