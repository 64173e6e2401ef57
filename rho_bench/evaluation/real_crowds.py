"""The ``real-atc`` world: an OLM fitted on earlier ATC hours, a simulated sensor watching a later one.

- Data: the complete 1 Hz ATC hours (``_train`` + ``_test`` files; 13–15 JST are complete),
  resampled to whole seconds by per-person linear interpolation (:func:`resample`; a track is
  kept between its first and last record, gaps over 3 s are not bridged).
- Grid: ``[-42, 50] × [-30, 26]`` m (the README's data extent, rounded out), 1 m cells.
- OLM: :class:`memory.FreMEn` (order 2, 24 candidate periods, ``t_max`` = the fitted span) on
  people-per-cell counts in 60 s bins of the fit hours (Unix time stamps).
- Sensor: a fixed robot at the centre of the cell with the most people in the fit hours, 360°,
  10 m range, σ = 0.1 m, miss 5 %, 0.2 false positives per scan, 1 scan/s, and **no occlusion**
  (the data come without a geometry). It watches the evaluated hour from its start; every memory of
  the line-up observes the same detections.
- Scores: every 10 s over the first ``minutes`` of the evaluated hour, RMSE between each memory's
  normalised distribution and the normalised ground truth of the real positions (Gaussian σ = 0.5 m).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from formulations.obstacles import Obstacles
from memory import FreMEn, Grid, OfflineMemory
from rho_bench.evaluation.memory_errors import MemoryErrors, score_memories
from rho_bench.worlds.datasets import load_atc_hours
from rho_bench.worlds.memories import MEMORY_NAMES, build_memories, scan_times
from rho_bench.worlds.scenario import SensorSpec
from rho_bench.worlds.sensor import Sensor
from rho_bench.worlds.trajectories import add_velocities
from rho_bench.worlds.truth import DEFAULT_SIGMA, count_series, truth_function

__all__ = ["ATC_BOUNDS", "atc_grid", "hour_start", "resample", "fit_atc_olm", "evaluate_real_atc_errors"]

ATC_BOUNDS = (-42.0, 50.0, -30.0, 26.0)
#: Unix time of 2012-10-24 00:00 JST.
_DAY0_JST = 1351004400.0
_MAX_GAP = 3.0


def hour_start(hour: int) -> float:
    """Unix time (s) of ``hour``:00 JST on 24 Oct 2012."""
    return _DAY0_JST + 3600.0 * int(hour)


def atc_grid(cell: float = 1.0) -> Grid:
    """The ATC grid over :data:`ATC_BOUNDS` (m)."""
    return Grid.from_bounds(*ATC_BOUNDS, cell)


def resample(df: pd.DataFrame, dt: float = 1.0) -> pd.DataFrame:
    """Per-person linear interpolation onto the times ``k·dt`` (s) inside each track.

    Samples falling in a gap longer than 3 s between two records are dropped. Returns a trajectory
    table (velocities by finite differences).
    """
    if not dt > 0:
        raise ValueError(f"dt: must be > 0 s, got {dt}")
    d = df[["t", "id", "x", "y"]].sort_values(["id", "t"], kind="stable")
    ids = d["id"].to_numpy()
    t = d["t"].to_numpy(dtype=float)
    x = d["x"].to_numpy(dtype=float)
    y = d["y"].to_numpy(dtype=float)
    starts = np.flatnonzero(np.r_[True, ids[1:] != ids[:-1]])
    ends = np.r_[starts[1:], len(d)]
    out_t, out_id, out_x, out_y = [], [], [], []
    for a, b in zip(starts, ends, strict=True):
        tt = t[a:b]
        if b - a < 2:
            continue
        grid_t = np.arange(np.ceil(tt[0] / dt), np.floor(tt[-1] / dt) + 1) * dt
        if grid_t.size == 0:
            continue
        k = np.clip(np.searchsorted(tt, grid_t, side="right"), 1, tt.size - 1)
        ok = (tt[k] - tt[k - 1]) <= _MAX_GAP
        grid_t = grid_t[ok]
        out_t.append(grid_t)
        out_id.append(np.full(grid_t.size, ids[a]))
        out_x.append(np.interp(grid_t, tt, x[a:b]))
        out_y.append(np.interp(grid_t, tt, y[a:b]))
    if not out_t:
        return add_velocities(pd.DataFrame({"t": [], "id": [], "x": [], "y": []}))
    r = pd.DataFrame(
        {
            "t": np.concatenate(out_t),
            "id": np.concatenate(out_id).astype(np.int64),
            "x": np.concatenate(out_x),
            "y": np.concatenate(out_y),
        }
    )
    return add_velocities(r)


def fit_atc_olm(
    fit_hours: Sequence[int], grid: Grid, bin_dt: float = 60.0
) -> tuple[OfflineMemory, np.ndarray]:
    """The OLM on ``fit_hours`` and the mean people per cell over them (``(ny, nx)``)."""
    if not fit_hours:
        raise ValueError("fit_hours: need at least one ATC hour")
    df = resample(load_atc_hours(fit_hours))
    t0 = hour_start(min(fit_hours))
    t1 = hour_start(max(fit_hours)) + 3600.0
    times, counts = count_series(df, grid, bin_dt, t0, t1)
    model = FreMEn(order=2, n_periods=24).fit(times, counts)
    return OfflineMemory(grid, model), counts.mean(axis=0)


def evaluate_real_atc_errors(
    seed: int = 0,
    fit_hours: Sequence[int] = (13, 14),
    eval_hour: int = 15,
    memories: Sequence[str] = MEMORY_NAMES,
    minutes: float = 20.0,
    step: float = 10.0,
    cell: float = 1.0,
    sigma: float = DEFAULT_SIGMA,
) -> MemoryErrors:
    """Score the memory line-up on the real ATC crowd (see the module docstring).

    Raises
    ------
    ValueError
        If ``eval_hour`` is one of ``fit_hours`` or precedes them, or ``minutes`` is not in (0, 60].
    FileNotFoundError
        If an ATC file is missing (the message says where to put it).
    """
    fit_hours = tuple(int(h) for h in fit_hours)
    if int(eval_hour) in fit_hours or int(eval_hour) < max(fit_hours):
        raise ValueError(f"eval_hour: must come after the fit hours {list(fit_hours)}, got {eval_hour}")
    if not 0 < minutes <= 60:
        raise ValueError(f"minutes: must be in (0, 60], got {minutes}")
    grid = atc_grid(cell)
    olm, mean_counts = fit_atc_olm(fit_hours, grid)
    mems = build_memories(olm, memories)
    iy, ix = np.unravel_index(int(np.argmax(mean_counts)), mean_counts.shape)
    pose = (float(grid.x_centers[ix]), float(grid.y_centers[iy]), 0.0)
    spec = SensorSpec(
        range=10.0, fov_deg=360.0, noise_sd=0.1, miss_prob=0.05, false_positive_rate=0.2, rate=1.0, pose=pose
    )
    sensor = Sensor(spec, Obstacles())
    t0 = hour_start(eval_hour)
    t1 = t0 + 60.0 * minutes
    df = resample(load_atc_hours([eval_hour]))
    df = df[(df["t"] >= t0) & (df["t"] <= t1)]
    truth = truth_function(df, grid, sigma=sigma)
    scans = scan_times(sensor, t0, t1)
    times = t0 + step * np.arange(int(np.floor((t1 - t0) / step + 1e-9)) + 1)
    errors = score_memories(
        mems, sensor, df, grid, truth, scans, times, np.random.default_rng([int(seed), 11])
    )
    return MemoryErrors(times, errors, t0, "real-atc", int(seed))
