"""The result store: one long-format table, a row per run, kept as atomic Parquet parts.

Layout of a store directory::

    DIR/parts/<sha1 of run key>.parquet   one part per finished run (written to a temp name, then
                                          ``os.replace``: a part is either whole or absent)
    DIR/results.parquet                   compacted table (optional; :meth:`ResultStore.compact`)
    DIR/maps/<id>.npz                     map snapshots the figures draw (one per instance and memory)

The part name depends only on the run key, so a run appears at most once among the parts; a row in both
``results.parquet`` and a part (a crash during compaction, or a ``--rerun``) is resolved on read by
keeping the newest ``finished_at``. A sweep killed at any instant thus restarts with no lost and no
duplicated row.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from rho_bench.experiments.snapshots import write_snapshot

__all__ = ["COLUMNS", "ResultStore", "read_results", "HARNESS_STATUSES", "SUCCESS_STATUSES"]

#: Columns a result table must have for a report (every row the runner writes has them).
REQUIRED_COLUMNS: tuple[str, ...] = ("run_key", "experiment", "task", "status")
#: Statuses the harness itself sets (the others come from the run functions).
HARNESS_STATUSES = ("error", "timeout")
#: Statuses that count as success: a plan that reached the goal collision-free, an evaluation that ran.
SUCCESS_STATUSES = ("reached", "ok")

#: The fixed columns, in order, with their Arrow types. Run functions may add more numeric columns
#: (e.g. ``rmse_ppum``); those are kept too.
COLUMNS: dict[str, pa.DataType] = {
    "experiment": pa.string(),
    "run_key": pa.string(),
    "task": pa.string(),
    "scenario": pa.string(),
    "seed": pa.int64(),
    "crowd": pa.int64(),
    "n_a": pa.int64(),
    "t_plan_s": pa.float64(),
    "memory": pa.string(),
    "planner": pa.string(),
    "backend": pa.string(),
    "backend_form": pa.string(),
    "label": pa.string(),
    "status": pa.string(),
    "success": pa.bool_(),
    "message": pa.string(),
    "time_limit_s": pa.float64(),
    "wall_time_s": pa.float64(),
    "plan_time_s": pa.float64(),
    "build_time_s": pa.float64(),
    "solve_time_s": pa.float64(),
    "iterations": pa.int64(),
    "inner_iterations": pa.int64(),
    "rho_init": pa.string(),
    "init_samples": pa.int64(),
    "subproblem_solves": pa.int64(),
    "path_length_m": pa.float64(),
    "eq31_cost": pa.float64(),
    "weighted_length_m": pa.float64(),
    "yardstick": pa.string(),
    "travel_time_s": pa.float64(),
    "travel_time_static_s": pa.float64(),
    "closed_loop_time_s": pa.float64(),
    "min_clearance_m": pa.float64(),
    "path": pa.string(),
    "map_file": pa.string(),
    "options": pa.string(),
    "started_at": pa.float64(),
    "finished_at": pa.float64(),
    "host": pa.string(),
    "cpu": pa.string(),
    "python": pa.string(),
    "versions": pa.string(),
    "git_commit": pa.string(),
    "git_dirty": pa.bool_(),
}


def _key_hash(key: str) -> str:
    return hashlib.sha1(key.encode("utf-8")).hexdigest()[:20]


def _to_table(rows: list[dict[str, Any]]) -> pa.Table:
    extra: list[str] = []
    for r in rows:
        for k in r:
            if k not in COLUMNS and k not in extra:
                extra.append(k)
    arrays = []
    names = list(COLUMNS) + extra
    for name in names:
        values = [r.get(name) for r in rows]
        if name in COLUMNS:
            typ = COLUMNS[name]
        elif all(v is None for v in values):
            typ = pa.null()
        elif all(v is None or isinstance(v, bool) for v in values):
            typ = pa.bool_()
        elif all(v is None or (isinstance(v, int | float) and not isinstance(v, bool)) for v in values):
            typ = pa.float64()
            values = [None if v is None else float(v) for v in values]
        else:
            typ = pa.string()
            values = [None if v is None else (v if isinstance(v, str) else json.dumps(v)) for v in values]
        arrays.append(pa.array(values, type=typ))
    return pa.Table.from_arrays(arrays, names=names)


def _arrow_safe(df: pd.DataFrame) -> pd.DataFrame:
    """Columns mixing text and numbers (an extra column of a run function) become text."""
    out = df.copy()
    for c in out.columns:
        if out[c].dtype != object:
            continue
        kinds = {type(v) for v in out[c] if v is not None and not (isinstance(v, float) and v != v)}
        if str in kinds and len(kinds) > 1:
            out[c] = [None if v is None or (isinstance(v, float) and v != v) else str(v) for v in out[c]]
    return out


class ResultStore:
    """A directory of results (see the module docstring).

    Parameters
    ----------
    root : str or Path
        The store's directory; created on first write.
    """

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.parts = self.root / "parts"
        self.compacted = self.root / "results.parquet"

    def part_path(self, run_key: str) -> Path:
        """Where the part of ``run_key`` lives."""
        return self.parts / f"{_key_hash(run_key)}.parquet"

    def write(self, row: dict[str, Any]) -> Path:
        """Atomically write one finished run's row (replaces an earlier row of the same run key).

        A :class:`~rho_bench.experiments.snapshots.MapSnapshot` under ``"_snapshot"`` is written to
        ``maps/`` first and the row gets its ``map_file``.
        """
        key = row.get("run_key")
        if not isinstance(key, str) or not key:
            raise ValueError("row: needs a non-empty 'run_key'")
        snap = row.get("_snapshot")
        if snap is not None:  # the run's map, written once beside the table (rho_bench.experiments.snapshots)
            row = {k: v for k, v in row.items() if k != "_snapshot"}
            row["map_file"] = write_snapshot(self.root, snap)
        self.parts.mkdir(parents=True, exist_ok=True)
        target = self.part_path(key)
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".parquet", dir=self.parts)
        os.close(fd)
        try:
            pq.write_table(_to_table([row]), tmp)
            with open(tmp, "rb") as f:
                os.fsync(f.fileno())
            os.replace(tmp, target)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return target

    def _part_files(self) -> list[Path]:
        if not self.parts.is_dir():
            return []
        return sorted(p for p in self.parts.glob("*.parquet") if not p.name.startswith("."))

    def read(self) -> pd.DataFrame:
        """The whole table: one row per run key (newest wins), sorted by experiment and run key."""
        frames = []
        if self.compacted.is_file():
            frames.append(pq.read_table(self.compacted).to_pandas())
        # parts are read one by one into pandas: an extra column may hold numbers in one run and text
        # in another, which Arrow would refuse to concatenate
        frames += [pq.read_table(p).to_pandas() for p in self._part_files()]
        frames = [f for f in frames if len(f)]
        if not frames:
            return _to_table([]).to_pandas()
        df = pd.concat(frames, ignore_index=True)
        df = df.sort_values("finished_at", kind="stable").drop_duplicates("run_key", keep="last")
        return df.sort_values(["experiment", "run_key"], kind="stable").reset_index(drop=True)

    def done_keys(self) -> set[str]:
        """Run keys that already have a row."""
        keys: set[str] = set()
        if self.compacted.is_file():
            keys.update(pq.read_table(self.compacted, columns=["run_key"]).column("run_key").to_pylist())
        for p in self._part_files():
            keys.update(pq.read_table(p, columns=["run_key"]).column("run_key").to_pylist())
        return keys

    def keys_with_status(self, status: str) -> set[str]:
        """Run keys whose stored row has ``status`` (e.g. ``"error"``: the harness caught a crash)."""
        df = self.read() if (self.compacted.is_file() or self._part_files()) else None
        if df is None or not len(df) or "status" not in df:
            return set()
        return set(df.loc[df["status"] == status, "run_key"])

    def delete(self, run_keys: Iterable[str]) -> None:
        """Forget the rows of these runs (used by ``--rerun``)."""
        keys = set(run_keys)
        for k in keys:
            self.part_path(k).unlink(missing_ok=True)
        if self.compacted.is_file():
            df = pq.read_table(self.compacted).to_pandas()
            kept = df[~df["run_key"].isin(keys)]
            if len(kept) != len(df):
                self._write_compacted(kept)

    def _write_compacted(self, df: pd.DataFrame) -> None:
        write_parquet_atomic(self.compacted, df)

    def compact(self) -> pd.DataFrame:
        """Merge every part into ``results.parquet`` and remove the parts; returns the table."""
        files = self._part_files()
        df = self.read()
        if files:
            self._write_compacted(df)
            for p in files:
                p.unlink(missing_ok=True)
        for p in self.parts.glob(".tmp-*") if self.parts.is_dir() else []:
            p.unlink(missing_ok=True)
        return df

    def __len__(self) -> int:
        return len(self.done_keys())



def write_parquet_atomic(path: Path, df: pd.DataFrame) -> None:
    """Write ``df`` to ``path`` as Parquet all or nothing: a temporary file beside it, synced, then
    renamed over it, so a reader (or a killed writer) never sees half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".parquet", dir=path.parent)
    os.close(fd)
    try:
        table = pa.Table.from_pandas(_arrow_safe(df.reset_index(drop=True)), preserve_index=False)
        pq.write_table(table, tmp)
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise

def read_results(path: str | Path) -> pd.DataFrame:
    """Read results from a store directory, a Parquet file or a CSV file.

    Raises
    ------
    ValueError
        If ``path`` does not exist or holds no results.
    """
    p = Path(path)
    if p.is_dir():
        df = ResultStore(p).read()
    elif p.is_file() and p.suffix == ".parquet":
        df = pq.read_table(p).to_pandas()
    elif p.is_file() and p.suffix == ".csv":
        try:
            df = pd.read_csv(p)
        except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
            raise ValueError(f"results: {str(p)!r} is not a readable CSV table ({exc})") from None
    else:
        raise ValueError(f"results: {str(p)!r} is neither a result directory nor a .parquet/.csv file")
    missing = [c for c in REQUIRED_COLUMNS if c not in df.columns]
    if missing:
        raise ValueError(
            f"results: {str(p)!r} lacks the column(s) {', '.join(missing)}; not a rho-bench result table"
        )
    return df
