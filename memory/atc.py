"""Loader for the ATC shopping-centre tracks (24 Oct 2012) → per-cell count series on a grid.

The files live in ``<data>/atc_20121024/atc-1024-H_{train,test}.csv`` (H = the hour, JST), where
``<data>`` is the crowd-data folder of :func:`memory.data_folder.data_root` (``$RHO_BENCH_DATA``, else
``<project root>/../shared/data/crowds`` if present, else the user's data folder). Each CSV has
no header and the columns ``time`` (Unix s), ``person_id``, ``x``, ``y`` (m, ATC frame),
``velocity`` (m/s), ``motion_angle`` (rad), sampled at about 1 Hz per person. ``_test`` holds a
random ~10 % of each hour's people and ``_train`` the other ~90 % (only for hours 13, 14, 15 here):
together they are the complete crowd.

:func:`atc_counts` turns them into the mean number of people present in each cell during each
time bin: every sample stands for the time until that person's next sample (capped at
``max_gap`` s; a track's last sample stands for ``last_sample_s``), so a person standing in a cell
for a whole bin counts 1.
"""

from __future__ import annotations

import datetime as _dt
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from memory import _checks as ck
from memory.data_folder import data_root
from memory.grid import Grid

__all__ = [
    "AtcDataMissing",
    "data_root",
    "atc_dir",
    "atc_files",
    "load_atc",
    "atc_grid",
    "atc_counts",
    "hour_start",
    "ATC_COLUMNS",
    "ATC_BOUNDS",
]

ATC_COLUMNS = ("time", "person_id", "x", "y", "velocity", "motion_angle")
ATC_FOLDER = "atc_20121024"
ATC_BOUNDS = (-42.0, 50.0, -30.0, 26.0)
"""(x_min, x_max, y_min, y_max) in m: a rectangle around all ATC samples (x ∈ [−41, 48], y ∈ [−28, 25])."""
_JST = _dt.timezone(_dt.timedelta(hours=9))
_PARTS = ("train", "test")


class AtcDataMissing(FileNotFoundError, ValueError):
    """The ATC files asked for are not where the loader looks (message says which and where)."""


def atc_dir(data_dir: str | os.PathLike | None = None) -> Path:
    """The ATC folder inside ``data_dir`` (default :func:`data_root`).

    Parameters
    ----------
    data_dir : str or os.PathLike, optional
        Folder holding ``atc_20121024/``.
    """
    if data_dir is None:
        return data_root() / ATC_FOLDER
    ck.instance(data_dir, (str, os.PathLike), "data_dir", "a path (str or os.PathLike) or None")
    return Path(data_dir) / ATC_FOLDER


def hour_start(hour: int) -> float:
    """Unix time (s) of ``hour``:00 JST on 2012-10-24; ``hour`` an integer in 0–23."""
    return _dt.datetime(2012, 10, 24, ck.integer(hour, "hour", ge=0, le=23), tzinfo=_JST).timestamp()


def _sequence(x: object, name: str, what: str) -> list:
    if isinstance(x, (str, bytes)) or not isinstance(x, (Sequence, np.ndarray)):
        raise ck.ArgumentTypeError(f"{name}: must be a sequence of {what}, got {ck.describe(x)}")
    if isinstance(x, np.ndarray) and x.ndim != 1:
        raise ValueError(f"{name}: must be a 1-D sequence of {what}, got {ck.describe(x)}")
    return list(x)


def _check_hours_parts(hours: Sequence[int], parts: Sequence[str]) -> tuple[list[int], list[str]]:
    hs = [ck.integer(h, "hours", ge=0, le=23) for h in _sequence(hours, "hours", "integer hours 0–23 (JST)")]
    if not hs:
        raise ValueError("hours: must be a non-empty list of integer hours 0–23 (JST), got an empty one")
    if len(set(hs)) != len(hs):
        raise ValueError(f"hours: must not repeat an hour, got {hs}")
    ps = _sequence(parts, "parts", f"names from {_PARTS}")
    if not ps or any(not isinstance(p, str) or p not in _PARTS for p in ps):
        raise ValueError(f"parts: must be a non-empty subset of {_PARTS}, got {ps}")
    return sorted(hs), ps


def atc_files(
    hours: Sequence[int], parts: Sequence[str] = _PARTS, data_dir: str | os.PathLike | None = None
) -> list[Path]:
    """Paths of the CSVs for ``hours`` × ``parts``; raises :class:`AtcDataMissing` naming any missing."""
    hs, ps = _check_hours_parts(hours, parts)
    folder = atc_dir(data_dir)
    files = [folder / f"atc-1024-{h}_{p}.csv" for h in hs for p in ps]
    missing = [f for f in files if not f.is_file()]
    if missing:
        names = ", ".join(f.name for f in missing)
        raise AtcDataMissing(
            f"data_dir: ATC data missing: put {names} (ATC 24 Oct 2012, 1 Hz, from test-bai-cpu/online-mod "
            f"dataset/atc/split_data_random/) into {folder}/ (`rho-bench data fetch {ATC_FOLDER}` does) — "
            f"or point $RHO_BENCH_DATA at a folder holding {ATC_FOLDER}/. Only hours 13, 14 and 15 have "
            "_train files."
        )
    return files


def load_atc(
    hours: Sequence[int], parts: Sequence[str] = _PARTS, data_dir: str | os.PathLike | None = None
) -> pd.DataFrame:
    """All samples of ``hours`` × ``parts`` in one frame, sorted by time.

    Returns
    -------
    pandas.DataFrame
        Columns ``time`` (Unix s), ``person_id``, ``x``, ``y`` (m), ``velocity`` (m/s),
        ``motion_angle`` (rad). Exact duplicates (a track crossing an hour is in both hours'
        files) are dropped.
    """
    frames = [pd.read_csv(f, header=None, names=list(ATC_COLUMNS)) for f in atc_files(hours, parts, data_dir)]
    df = pd.concat(frames, ignore_index=True).drop_duplicates(subset=["time", "person_id"])
    return df.sort_values("time", kind="stable").reset_index(drop=True)


def atc_grid(cell: float = 1.0) -> Grid:
    """A grid over the whole ATC area (:data:`ATC_BOUNDS`) with cells of ``cell`` m (> 0).

    Raises
    ------
    ValueError
        ``cell`` not a positive length, or so small that the grid would exceed
        :data:`memory.grid.MAX_GRID_CELLS` cells.
    """
    return Grid.from_bounds(*ATC_BOUNDS, cell=cell)


def atc_counts(
    grid: Grid,
    bin_s: float,
    hours: Sequence[int] = (13, 14),
    parts: Sequence[str] = _PARTS,
    data_dir: str | os.PathLike | None = None,
    max_gap: float = 2.0,
    last_sample_s: float = 1.0,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Mean people per cell in each time bin, for the chosen grid and bin width.

    Parameters
    ----------
    grid : Grid
        Cells in the ATC frame (m); samples outside the grid are left out.
    bin_s : float
        Bin width (s), > 0, dividing 3600 (so bins never straddle an hour).
    hours : sequence of int
        Hours (JST) to load; each contributes 3600 / bin_s bins starting at H:00.
    parts : sequence of {"train", "test"}
        Which files of each hour; both (the default) give the complete crowd.
    data_dir : path, optional
        Folder holding ``atc_20121024/`` (default :func:`data_root`).
    max_gap : float
        Longest time (s) a sample may stand for, > 0 (a gap in a track is not presence).
    last_sample_s : float
        Time (s) a track's last sample stands for, >= 0.

    Returns
    -------
    times : ndarray, shape (T,)
        Bin centres (Unix s).
    counts : ndarray, shape (T, ny, nx)
        Mean number of people present in each cell during each bin.
    """
    ck.instance(grid, Grid, "grid", "a memory.Grid")
    bin_s = ck.scalar(bin_s, "bin_s", "s, the bin width", gt=0.0)
    per_hour = 3600.0 / bin_s
    if not per_hour < np.inf or abs(per_hour - round(per_hour)) > 1e-9:
        raise ValueError(f"bin_s: must divide 3600 s exactly so bins align with hours, got {bin_s}")
    max_gap = ck.scalar(max_gap, "max_gap", "s", gt=0.0)
    last_sample_s = ck.scalar(last_sample_s, "last_sample_s", "s", ge=0.0)
    hs, _ = _check_hours_parts(hours, parts)
    ck.max_elements(per_hour * len(hs) * grid.ny * grid.nx, "bin_s", f"{per_hour:g} bins per hour × cells")
    df = load_atc(hs, parts, data_dir)
    nb = int(round(per_hour))
    starts = np.array([hour_start(h) for h in hs])
    edges_start = (starts[:, None] + bin_s * np.arange(nb)[None, :]).reshape(-1)
    times = edges_start + 0.5 * bin_s

    df = df.sort_values(["person_id", "time"], kind="stable")
    t = df["time"].to_numpy(float)
    pid = df["person_id"].to_numpy()
    dt = np.empty_like(t)
    dt[:-1] = np.diff(t)
    same_next = np.zeros(t.shape, bool)
    same_next[:-1] = pid[1:] == pid[:-1]
    dt = np.where(same_next, np.clip(dt, 0.0, max_gap), last_sample_s)

    pts = df[["x", "y"]].to_numpy(float)
    hour_of = np.floor((t - starts[0]) / 3600.0).astype(np.int64)
    offs = np.array(hs) - hs[0]
    pos = np.searchsorted(offs, hour_of)
    ok_hour = (pos < len(offs)) & (offs[np.minimum(pos, len(offs) - 1)] == hour_of)
    bin_in_hour = np.floor((t - starts[0] - hour_of * 3600.0) / bin_s).astype(np.int64)
    keep = ok_hour & grid.contains(pts) & (bin_in_hour >= 0) & (bin_in_hour < nb)
    idx = grid.world_to_index(pts[keep])
    b = pos[keep] * nb + bin_in_hour[keep]
    flat = (b * grid.ny + idx[:, 0]) * grid.nx + idx[:, 1]
    n_cells = grid.ny * grid.nx
    counts = np.bincount(flat, weights=dt[keep] / bin_s, minlength=len(times) * n_cells)
    return times, counts.reshape(len(times), grid.ny, grid.nx)
