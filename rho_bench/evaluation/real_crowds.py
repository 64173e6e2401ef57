"""The ``real-atc`` world: an OLM fitted on earlier ATC hours, a simulated sensor watching a later one.

- Data: the complete 1 Hz ATC hours (``_train`` + ``_test`` files; 13–15 JST are complete),
  resampled to whole seconds by per-person linear interpolation (:func:`resample`; a track is
  kept between its first and last record, gaps over 3 s are not bridged).
- Grid: ``[-42, 50] × [-30, 26]`` m (the README's data extent, rounded out), 1 m cells.
- OLM: :class:`memory.FreMEn` (order 2, 24 candidate periods, ``t_max`` = the fitted span) on
  people-per-cell counts in 60 s bins of the fit hours (Unix time stamps); ``olm`` picks another
  model of :data:`~rho_bench.memory_lineup.OLMS` (``whyte``, ``mean``) fitted on the same counts.
- Sensor: a fixed robot at the centre of the cell with the most people in the fit hours, 360°,
  10 m range, σ = 0.1 m, miss 5 %, 0.2 false positives per scan, 1 scan/s, and **no occlusion**
  (the data come without a geometry). It watches the evaluated hour from its start; every memory of
  the line-up observes the same detections.
- Scores: every 10 s over the first ``minutes`` of the evaluated hour, RMSE between each memory's
  normalised distribution and the normalised ground truth of the real positions (Gaussian σ = 0.5 m).

The ``recorded:<dataset>/<scene>`` worlds (:func:`evaluate_recorded_errors`): one recording, split
in time.

- Data: the scene's file, read by its dataset folder's loader
  (:func:`rho_bench.worlds.datasets.load_scene`), resampled to whole seconds as above.
- Split: the first ``fit_fraction`` (default 60 %) of the recording's span ``[t_first, t_last]``
  fits the OLM; the rest is observed and scored (all of it, or its first ``minutes``).
- Grid (:func:`recorded_grid`): the bounding box of every sample of the file, padded by 1 m on
  each side; cell side 0.5 m, or ``max(w, h) / 200`` rounded up to 0.05 m when the box is larger,
  so the grid stays ≤ 200 × 200 cells.
- OLM: :class:`memory.FreMEn` (order 2, 24 candidate periods of the fitted span) on the people
  per cell of the fit part, each person spread by the truth's kernel (σ = 0.5 m,
  :func:`~rho_bench.worlds.olm_fitting.kernel_count_series`), in bins of ``fit span / 30`` clipped to
  [5, 60] s (≥ 30 bins for short scenes, 1 min bins for long ones). The working memories spread a
  tracked person by the same σ (as in Case 1). ``fremen_order = 0`` gives the per-cell mean, as
  does ``olm = "mean"``; ``olm = "whyte"`` fits :class:`memory.WarpedHypertime` instead.
- Sensor: fixed at the centre of the cell with the most people in the fit part, facing the mean
  position of the fit part's people (heading 0 if they coincide); 180° field of view, 10 m range,
  σ = 0.1 m, miss 5 %, 0.2 false positives per scan, 1 scan/s; the four sides of the grid
  rectangle are walls that occlude (the scene's bounds; the files carry no other geometry).
- Scores: every ``step`` s (10 s) from the split on, RMSE as above.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd

from formulations.obstacles import Obstacles
from memory import Grid, OfflineMemory
from rho_bench.evaluation.memory_errors import MemoryErrors, score_memories
from rho_bench.memory_lineup import DEFAULT_OLM, MEMORY_NAMES, build_memories, make_olm_model
from rho_bench.worlds.datasets import load_atc_hours, load_scene
from rho_bench.worlds.feeds import scan_times
from rho_bench.worlds.olm_fitting import kernel_count_series
from rho_bench.worlds.scenario import SensorSpec
from rho_bench.worlds.sensor import Sensor
from rho_bench.worlds.trajectories import add_velocities
from rho_bench.worlds.truth import DEFAULT_SIGMA, count_series, truth_function

__all__ = [
    "ATC_BOUNDS",
    "atc_grid",
    "hour_start",
    "resample",
    "fit_atc_olm",
    "evaluate_real_atc_errors",
    "RECORDED_FIT_FRACTION",
    "recorded_grid",
    "evaluate_recorded_errors",
]

ATC_BOUNDS = (-42.0, 50.0, -30.0, 26.0)
#: Share of a recorded scene's time span that fits the OLM (the rest is evaluated).
RECORDED_FIT_FRACTION = 0.6
#: Padding (m) of a recorded scene's bounding box, largest grid side (cells), smallest cell (m).
_PAD_M = 1.0
_MAX_CELLS = 200
_MIN_CELL_M = 0.5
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
    fit_hours: Sequence[int], grid: Grid, bin_dt: float = 60.0, olm: str = DEFAULT_OLM
) -> tuple[OfflineMemory, np.ndarray]:
    """The OLM (model kind ``olm``, default ``fremen`` of order 2) on ``fit_hours`` and the mean
    people per cell over them (``(ny, nx)``)."""
    if not fit_hours:
        raise ValueError("fit_hours: need at least one ATC hour")
    model = make_olm_model(olm, None, 2)  # ValueError "olm: ..." before any data is read
    df = resample(load_atc_hours(fit_hours))
    t0 = hour_start(min(fit_hours))
    t1 = hour_start(max(fit_hours)) + 3600.0
    times, counts = count_series(df, grid, bin_dt, t0, t1)
    return OfflineMemory(grid, model.fit(times, counts)), counts.mean(axis=0)


def evaluate_real_atc_errors(
    seed: int = 0,
    fit_hours: Sequence[int] = (13, 14),
    eval_hour: int = 15,
    memories: Sequence[str] = MEMORY_NAMES,
    minutes: float = 20.0,
    step: float = 10.0,
    cell: float = 1.0,
    sigma: float = DEFAULT_SIGMA,
    olm: str = DEFAULT_OLM,
) -> MemoryErrors:
    """Score the memory line-up on the real ATC crowd (see the module docstring).

    ``olm`` is the OLM's model (:data:`~rho_bench.memory_lineup.OLMS`, default ``fremen``).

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
    offline, mean_counts = fit_atc_olm(fit_hours, grid, olm=olm)
    mems = build_memories(offline, memories)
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


def recorded_grid(trajectories: pd.DataFrame) -> Grid:
    """The grid of a recorded scene: the samples' bounding box padded by 1 m, cells by the rule above.

    Parameters
    ----------
    trajectories : DataFrame
        Columns ``x, y`` (m), at least one row.

    Returns
    -------
    Grid
        Cell side ``max(0.5, max(w, h) / 200)`` m rounded up to 0.05 m (``w, h`` the padded box's
        sides), so at most 200 × 200 cells.
    """
    if not len(trajectories):
        raise ValueError("trajectories: a recorded scene needs at least one sample")
    x = trajectories["x"].to_numpy(dtype=float)
    y = trajectories["y"].to_numpy(dtype=float)
    xmin, xmax = float(x.min()) - _PAD_M, float(x.max()) + _PAD_M
    ymin, ymax = float(y.min()) - _PAD_M, float(y.max()) + _PAD_M
    side = max(xmax - xmin, ymax - ymin)
    cell = max(_MIN_CELL_M, math.ceil(side / _MAX_CELLS / 0.05 - 1e-9) * 0.05)
    return Grid.from_bounds(xmin, xmax, ymin, ymax, round(cell, 6))


def _bounds_walls(grid: Grid) -> Obstacles:
    x0, y0 = float(grid.origin[0]), float(grid.origin[1])
    x1, y1 = x0 + grid.nx * grid.cell, y0 + grid.ny * grid.cell
    return Obstacles(segments=[[x0, y0, x1, y0], [x1, y0, x1, y1], [x1, y1, x0, y1], [x0, y1, x0, y0]])


def evaluate_recorded_errors(
    dataset: str,
    scene: str,
    seed: int = 0,
    memories: Sequence[str] = MEMORY_NAMES,
    fit_fraction: float = RECORDED_FIT_FRACTION,
    minutes: float | None = None,
    step: float = 10.0,
    sigma: float = DEFAULT_SIGMA,
    fremen_order: int = 2,
    sensor_range: float = 10.0,
    fov_deg: float = 180.0,
    olm: str = DEFAULT_OLM,
) -> MemoryErrors:
    """Score the memory line-up on one recorded scene ``recorded:<dataset>/<scene>`` (module docstring).

    Parameters
    ----------
    dataset, scene : str
        A folder of the data folder and a file stem in it (``"eth_ucy"``, ``"biwi_hotel"``).
    seed : int
        Seed of the sensor's noise, misses and false positives (``default_rng([seed, 11])``).
    memories : sequence of str
        Memory names (:data:`~rho_bench.memory_lineup.MEMORIES`, not ``truth``).
    fit_fraction : float
        Share of the recording's time span, from its start, that fits the OLM; in (0, 1).
    minutes : float, optional
        Evaluate only the first ``minutes`` (min) after the split; default the whole rest.
    step : float
        Scoring interval (s).
    sigma : float
        Truth kernel σ (m), also the OLM's and working memories' person extent.
    fremen_order : int
        FreMEn components per cell (0: the per-cell mean of the fit part).
    sensor_range, fov_deg : float
        Sensor range (m) and full field of view (degrees).
    olm : str
        The OLM's model (:data:`~rho_bench.memory_lineup.OLMS`): ``fremen`` (default, of order
        ``fremen_order``), ``whyte``, ``mean``.

    Returns
    -------
    MemoryErrors
        ``times`` (s, the recording's clock), ``observe_at`` = the split time (s).

    Raises
    ------
    ValueError
        On an unknown dataset folder or missing file (the message says what to put where), bad
        parameters, or a recording too short to split (fewer than 2 s on either side).
    """
    if not 0 < fit_fraction < 1:
        raise ValueError(f"fit_fraction: must be in (0, 1), got {fit_fraction}")
    if minutes is not None and not minutes > 0:
        raise ValueError(f"minutes: must be > 0, got {minutes}")
    if not step > 0:
        raise ValueError(f"step: must be > 0 s, got {step}")
    if not sensor_range > 0:
        raise ValueError(f"sensor_range: must be > 0 m, got {sensor_range}")
    if not 0 < fov_deg <= 360:
        raise ValueError(f"fov_deg: must be in (0, 360] degrees, got {fov_deg}")
    model = make_olm_model(olm, None, int(fremen_order))  # ValueError "olm: ..." before reading data
    name = f"recorded:{dataset}/{scene}"
    raw = load_scene(dataset, scene)
    grid = recorded_grid(raw)
    df = resample(raw)
    if df["t"].nunique() < 2:
        raise ValueError(f"{name}: the recording spans less than 2 s after resampling to 1 s")
    t_first, t_last = float(df["t"].min()), float(df["t"].max())
    t_split = t_first + fit_fraction * (t_last - t_first)
    if t_split - t_first < 2.0 or t_last - t_split < 2.0:
        raise ValueError(f"{name}: too short to split at {fit_fraction:.0%} ({t_last - t_first:.1f} s)")
    fit = df[df["t"] < t_split]
    bin_dt = float(np.clip((t_split - t_first) / 30.0, 5.0, 60.0))
    times_fit, counts = kernel_count_series(fit, grid, bin_dt, t_first, t_split, sigma)
    offline = OfflineMemory(grid, model.fit(times_fit, counts))
    mems = build_memories(offline, memories, person_sigma=sigma)
    mean_counts = counts.mean(axis=0)
    iy, ix = np.unravel_index(int(np.argmax(mean_counts)), mean_counts.shape)
    px, py = float(grid.x_centers[ix]), float(grid.y_centers[iy])
    cx, cy = float(fit["x"].mean()), float(fit["y"].mean())
    heading = math.degrees(math.atan2(cy - py, cx - px)) if math.hypot(cx - px, cy - py) > 1e-9 else 0.0
    spec = SensorSpec(
        range=float(sensor_range),
        fov_deg=float(fov_deg),
        noise_sd=0.1,
        miss_prob=0.05,
        false_positive_rate=0.2,
        rate=1.0,
        pose=(px, py, heading),
    )
    sensor = Sensor(spec, _bounds_walls(grid))
    t_end = t_last if minutes is None else min(t_last, t_split + 60.0 * float(minutes))
    ev = df[(df["t"] >= t_split - 1.0) & (df["t"] <= t_end + 1.0)]
    truth = truth_function(ev, grid, sigma=sigma)
    scans = scan_times(sensor, t_split, t_end)
    times = t_split + step * np.arange(int(np.floor((t_end - t_split) / step + 1e-9)) + 1)
    errors = score_memories(
        mems, sensor, ev, grid, truth, scans, times, np.random.default_rng([int(seed), 11])
    )
    return MemoryErrors(times, errors, t_split, name, int(seed))
