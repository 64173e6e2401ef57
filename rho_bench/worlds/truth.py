"""Ground-truth crowd density on a scenario's grid.

Kernel (stated): each person inside the grid rectangle contributes one unit of mass spread by an
isotropic Gaussian of standard deviation ``sigma`` (m, default 0.5 m) **integrated over each cell**
(separable erf differences), truncated at 4σ, and renormalised to total 1 over the grid, so a person
near the border keeps their whole mass on the map. People outside the rectangle are dropped.
``sigma = 0`` gives plain counts per cell. Values are people/m² (mass / cell area), so
``DensityMap.total()`` equals the number of people inside the map.

The normalised variant (sum of cell values 1, Remark 1) is what RMSE against a memory's normalised
distribution is computed on. :func:`truth_function` builds ``truth(t)`` from a trajectory table,
using the **nearest sample in time** by default (``mode="linear"`` interpolates each person's
position linearly between the two bracketing samples).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray
from scipy.special import erf

from memory.grid import DensityMap, Grid, as_points
from rho_bench.worlds.trajectories import SampleIndex, check_table, positions_at

__all__ = ["density_from_points", "normalized", "truth_function", "count_series", "DEFAULT_SIGMA"]

#: Default kernel standard deviation (m).
DEFAULT_SIGMA = 0.5


def _axis_weights(coord: NDArray, edges0: float, cell: float, n: int, sigma: float) -> NDArray:
    """(N, n) mass of each person's 1-D Gaussian in each of ``n`` cells starting at ``edges0``."""
    e = edges0 + cell * np.arange(n + 1)  # (n+1,)
    if sigma <= 0:
        idx = np.clip(np.floor((coord - edges0) / cell).astype(int), 0, n - 1)
        w = np.zeros((coord.size, n))
        w[np.arange(coord.size), idx] = 1.0
        return w
    z = (e[None, :] - coord[:, None]) / (sigma * np.sqrt(2.0))
    cdf = 0.5 * (1.0 + erf(np.clip(z, -4.0 / np.sqrt(2.0), 4.0 / np.sqrt(2.0))))
    return np.diff(cdf, axis=1)


def density_from_points(
    points: ArrayLike, grid: Grid, sigma: float = DEFAULT_SIGMA, t: float | None = None
) -> DensityMap:
    """Density (people/m²) of the people at ``points`` (m, ``(N, 2)``) on ``grid``.

    See the module docstring for the kernel. ``total()`` of the result equals the number of points
    inside the grid rectangle.
    """
    if not (np.isfinite(sigma) and sigma >= 0):
        raise ValueError(f"sigma: must be a finite length >= 0 m, got {sigma}")
    p = as_points(points) if np.size(points) else np.zeros((0, 2))
    p = p[grid.contains(p)] if p.shape[0] else p
    if p.shape[0] == 0:
        return DensityMap(grid, grid.zeros(), t)
    wx = _axis_weights(p[:, 0], grid.origin[0], grid.cell, grid.nx, sigma)  # (N, nx)
    wy = _axis_weights(p[:, 1], grid.origin[1], grid.cell, grid.ny, sigma)  # (N, ny)
    sx = wx.sum(axis=1, keepdims=True)
    sy = wy.sum(axis=1, keepdims=True)
    wx = wx / np.where(sx > 0, sx, 1.0)
    wy = wy / np.where(sy > 0, sy, 1.0)
    mass = wy.T @ wx  # (ny, nx), sums to N
    return DensityMap(grid, np.maximum(mass, 0.0) / grid.cell_area, t)


def normalized(dm: DensityMap) -> DensityMap:
    """``dm`` divided by the sum of its cell values (sum 1, Remark 1); all zeros stays all zeros."""
    s = float(dm.values.sum())
    return dm if s <= 0 else dm.with_values(dm.values / s)


def truth_function(
    trajectories: pd.DataFrame,
    grid: Grid,
    sigma: float = DEFAULT_SIGMA,
    mode: str = "nearest",
    index: SampleIndex | None = None,
) -> Callable[[float], DensityMap]:
    """``truth(t) -> DensityMap`` (people/m²) of the true positions in ``trajectories`` at time t (s).

    ``mode``: ``"nearest"`` (the nearest sample time) or ``"linear"`` (per-person linear
    interpolation between the bracketing samples). ``index``: the table's
    :class:`~rho_bench.worlds.trajectories.SampleIndex`, built (and the table checked) by the
    caller, who keeps it for the table's many instances (``"nearest"`` only); default: built here.
    """
    if mode not in ("nearest", "linear"):
        raise ValueError(f"mode: must be 'nearest' or 'linear', got {mode!r}")
    if index is not None and mode == "nearest":
        return _nearest_truth(index, grid, sigma)
    check_table(trajectories)
    df = trajectories[["t", "id", "x", "y"]]
    if mode == "nearest":
        # the same rows in the same order as positions_at(df, t), without filtering the whole table
        # (and pandas deep-copying its attrs) on every call: a score asks for ~80 instants
        return _nearest_truth(SampleIndex(df), grid, sigma)

    def truth(t: float) -> DensityMap:
        return density_from_points(positions_at(df, float(t), mode), grid, sigma, float(t))

    return truth


def _nearest_truth(index: SampleIndex, grid: Grid, sigma: float) -> Callable[[float], DensityMap]:
    """``truth(t)`` at the nearest sample time of ``index``."""

    def truth(t: float) -> DensityMap:
        return density_from_points(index.nearest(float(t)), grid, sigma, float(t))

    return truth


def count_series(
    trajectories: pd.DataFrame, grid: Grid, bin_dt: float, t0: float = 0.0, t1: float | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Mean people per cell in consecutive time bins: the OLM's training series.

    Parameters
    ----------
    trajectories : DataFrame
        Columns ``t, id, x, y``.
    grid : Grid
    bin_dt : float
        Bin length (s).
    t0, t1 : float
        Time span (s); ``t1`` defaults to the last sample time.

    Returns
    -------
    times : ndarray, shape (T,)
        Bin centres (s).
    counts : ndarray, shape (T, ny, nx)
        Mean number of people in each cell over the samples of each bin (people, not per m²).
    """
    check_table(trajectories)
    if not bin_dt > 0:
        raise ValueError(f"bin_dt: must be > 0 s, got {bin_dt}")
    t = trajectories["t"].to_numpy(dtype=float)
    if t1 is None:
        t1 = float(t.max()) if t.size else t0
    nb = max(1, int(np.ceil((t1 - t0) / bin_dt - 1e-9)))
    counts = np.zeros((nb, grid.ny, grid.nx))
    inside = (t >= t0) & (t < t0 + nb * bin_dt)
    pts = trajectories[["x", "y"]].to_numpy(dtype=float)[inside]
    tb = t[inside]
    ing = grid.contains(pts) if pts.shape[0] else np.zeros(0, dtype=bool)
    pts, tb = pts[ing], tb[ing]
    k = np.clip(((tb - t0) // bin_dt).astype(int), 0, nb - 1)
    idx = grid.world_to_index(pts, clip=True) if pts.shape[0] else np.zeros((0, 2), dtype=int)
    np.add.at(counts, (k, idx[:, 0], idx[:, 1]), 1.0)
    # divide by the number of distinct sample times per bin
    all_t = np.unique(t[(t >= t0) & (t < t0 + nb * bin_dt)])
    per_bin = np.bincount(np.clip(((all_t - t0) // bin_dt).astype(int), 0, nb - 1), minlength=nb)
    counts /= np.maximum(per_bin, 1)[:, None, None]
    times = t0 + (np.arange(nb) + 0.5) * bin_dt
    return times, counts
