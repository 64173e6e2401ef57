"""The off-line memory of a simulated world: an OLM fitted on regular runs of the scenario.

- :func:`fit_olm` — simulate ``evaluation.train_runs`` **regular** runs (anomaly off) of the
  scenario with training seeds :func:`training_seed` (never an evaluated seed), count people per
  cell in ``evaluation.train_bin`` s bins (:func:`~rho_bench.worlds.truth.count_series`),
  concatenate the runs back to back (run k shifted by k × duration, so every run starts at the
  same phase) and fit the OLM model of kind ``olm`` (:data:`~rho_bench.memory_lineup.OLMS`; default
  ``fremen``: :class:`memory.FreMEn` order 3) with ``t_max = duration`` (candidate periods
  duration / i: the run's own trend and the flows' release periods). With ``sigma > 0`` each
  sample's people are spread by the ground truth's kernel (:func:`~rho_bench.worlds.truth.
  density_from_points`) before averaging, so the OLM predicts the same smoothed quantity the
  truth scores (Case 1 uses the truth's σ); the default 0 counts people per cell.
- Every kind's fit is cached on disk (:func:`~rho_bench.worlds.disk_cache.cached_olm`; no pickle:
  the model's ``to_arrays`` / ``from_arrays``), with the kind, its settings and the source of the
  fit functions (:data:`_FIT_CODE`) in the key.
- :func:`simulate_cached` — a simulated run, memoised and cached on disk;
  :func:`kernel_count_series` — per-cell people counts with each person spread by a kernel.

Which OLM kinds exist (the registry) is :mod:`rho_bench.memory_lineup`; this module is the world's
job of fitting one.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pandas as pd

from memory import CountModel, Grid, OfflineMemory
from rho_bench.memory_lineup import DEFAULT_OLM, FREMEN_ORDER, OLMS, make_olm_model
from rho_bench.worlds.crowd_sim import simulate
from rho_bench.worlds.disk_cache import cached_olm, cached_simulation
from rho_bench.worlds.scenario import Scenario
from rho_bench.worlds.truth import count_series, density_from_points

__all__ = ["training_seed", "fit_olm", "simulate_cached", "kernel_count_series"]


def training_seed(seed: int, k: int) -> int:
    """Seed of the k-th regular (training) run for evaluated seed ``seed``: ``1_000_003 + 1000·seed + k``.

    Evaluated seeds are expected below 1,000,000, so a training run never reuses an evaluated run.
    """
    return 1_000_003 + 1000 * int(seed) + int(k)


@lru_cache(maxsize=16)
def simulate_cached(
    scenario: Scenario, seed: int, duration: float | None, anomaly: bool, layout_seed: int | None
) -> pd.DataFrame:
    """:func:`~rho_bench.worlds.crowd_sim.simulate`, memoised (16 runs) and cached on disk
    (:func:`~rho_bench.worlds.disk_cache.cached_simulation`). Do not modify the result."""
    return cached_simulation(
        scenario,
        seed,
        duration,
        anomaly,
        layout_seed,
        lambda: simulate(scenario, seed, duration=duration, anomaly=anomaly, layout_seed=layout_seed),
    )


def fit_olm(
    scenario: Scenario,
    seed: int,
    grid: Grid | None = None,
    runs: int | None = None,
    duration: float | None = None,
    layout_seed: int | None = None,
    sigma: float = 0.0,
    olm: str = DEFAULT_OLM,
) -> OfflineMemory:
    """The OLM for evaluated seed ``seed``, fitted on regular runs only (see the module docstring).

    Parameters
    ----------
    scenario : Scenario
    seed : int
        The evaluated run's seed; training runs use :func:`training_seed` (seed, k).
    grid : Grid, optional
        Default ``scenario.make_grid()``.
    runs : int, optional
        Number of regular runs; default ``scenario.evaluation.train_runs``.
    duration : float, optional
        Length of each run (s); default ``scenario.duration``.
    layout_seed : int, optional
        Obstacle layout (Case 2): default ``seed`` — the training runs share the test's layout.
    sigma : float
        Kernel (m) spreading each person before the per-cell averages, >= 0; default 0 (plain
        counts per cell). Give the ground truth's σ to predict what the truth scores.
    olm : str
        The model's kind (:data:`OLMS`): ``fremen`` (default), ``whyte``, ``mean``.

    Raises
    ------
    ValueError
        Bad ``runs`` or ``sigma``, or an unknown ``olm`` (the message names the key ``olm``).
    """
    kind = OLMS.get(str(olm))
    g = scenario.make_grid() if grid is None else grid
    n = scenario.evaluation.train_runs if runs is None else int(runs)
    if n < 1:
        raise ValueError(f"runs: need at least 1 regular run, got {n}")
    T = float(scenario.duration if duration is None else duration)
    lseed = int(seed if layout_seed is None else layout_seed)
    if not (np.isfinite(sigma) and sigma >= 0):
        raise ValueError(f"sigma: must be a finite length >= 0 m, got {sigma}")
    bin_dt = scenario.evaluation.train_bin

    def fit() -> CountModel:
        times, counts = [], []
        for k in range(n):
            df = simulate_cached(scenario, training_seed(seed, k), T, False, lseed)
            tk, ck = kernel_count_series(df, g, bin_dt, 0.0, T, sigma)
            times.append(tk + k * T)
            counts.append(ck)
        model = kind.make(T, FREMEN_ORDER)
        return model.fit(np.concatenate(times), np.concatenate(counts))

    if kind.restore is None:
        return OfflineMemory(g, fit())
    settings = kind.settings(FREMEN_ORDER)
    model = cached_olm(
        scenario, seed, g, n, T, lseed, float(sigma), kind.name, settings, fit, kind.restore, _FIT_CODE
    )
    return OfflineMemory(g, model)


def kernel_count_series(
    trajectories: pd.DataFrame, grid: Grid, bin_dt: float, t0: float, t1: float, sigma: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`~rho_bench.worlds.truth.count_series` with each person spread by a Gaussian of ``sigma`` m.

    ``sigma = 0`` is exactly ``count_series``. Otherwise each sample time's people become
    :func:`~rho_bench.worlds.truth.density_from_points` (the ground truth's kernel) times the cell
    area, and each bin holds the mean over its sample times: expected people per cell,
    ``(T, ny, nx)``, at bin centres ``(T,)`` s.
    """
    if not (np.isfinite(sigma) and sigma >= 0):
        raise ValueError(f"sigma: must be a finite length >= 0 m, got {sigma}")
    if sigma == 0:
        return count_series(trajectories, grid, bin_dt, t0, t1)
    if not bin_dt > 0:
        raise ValueError(f"bin_dt: must be > 0 s, got {bin_dt}")
    nb = max(1, int(np.ceil((t1 - t0) / bin_dt - 1e-9)))
    counts = np.zeros((nb, grid.ny, grid.nx))
    per_bin = np.zeros(nb)
    df = trajectories[(trajectories["t"] >= t0) & (trajectories["t"] < t0 + nb * bin_dt)]
    for t, rows in df.groupby("t", sort=True):
        k = min(int((float(t) - t0) // bin_dt), nb - 1)
        counts[k] += density_from_points(rows[["x", "y"]].to_numpy(float), grid, sigma).values
        per_bin[k] += 1
    counts *= grid.cell_area / np.maximum(per_bin, 1)[:, None, None]
    return t0 + (np.arange(nb) + 0.5) * bin_dt, counts


#: The functions whose source is part of the OLM cache's code version.
_FIT_CODE = (training_seed, fit_olm, kernel_count_series, make_olm_model)
